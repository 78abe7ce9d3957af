// The real-time mode: the same tasks on a clock thread. Behaviour, not speed, is tested here:
// the same set points as virtual time when planning keeps up, and a continuous path that
// degrades to point-to-point when it does not. The clock runs 8x faster than the wall clock
// so the tests stay short; margins are hundreds of milliseconds.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

std::vector<rt::Command> run_listing1(bool realtime, bool continuous, std::vector<rt::SegmentReport>* report,
                                      rt::Controller::TimingStats* stats = nullptr) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  rt::Controller::Options opt;
  opt.realtime = realtime;
  opt.time_scale = 8;
  rt::Controller ctl(*robot, d, opt);
  std::vector<rt::Command> ticks;
  ctl.on_tick([&](const rt::Command& c, const kin::Vec&) { ticks.push_back(c); });
  for (const auto& c : test::listing1_commands(robot->info(), {continuous})) ctl.submit(c);
  ctl.sync();
  *report = ctl.report();
  if (stats) *stats = ctl.timing();
  return ticks;
}

}  // namespace

TEST(Realtime, SameSetPointsAsVirtualTime) {
  std::vector<rt::SegmentReport> rv, rr;
  rt::Controller::TimingStats stats;
  auto virt = run_listing1(false, true, &rv);
  auto real = run_listing1(true, true, &rr, &stats);
  ASSERT_EQ(rr.size(), 2u);
  EXPECT_EQ(rr[0].blend_ticks, 50);
  EXPECT_EQ(rr[1].end_tick, 245);
  ASSERT_GE(real.size(), virt.size());
  for (std::size_t k = 0; k < virt.size(); ++k) {
    ASSERT_EQ(real[k].tick, virt[k].tick);
    ASSERT_EQ(real[k].q, virt[k].q) << "tick " << k;
    ASSERT_EQ(real[k].qd, virt[k].qd) << "tick " << k;
  }
  // The clock thread ran 32 clock periods per trajectory tick.
  EXPECT_GE(stats.clock_periods, 32L * 245);
}

TEST(Realtime, LatePlanningDegradesTheContinuousPathToPointToPoint) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  rt::Controller::Options opt;
  opt.realtime = true;
  opt.time_scale = 8;
  rt::Controller ctl(*robot, d, opt);
  plan::Modal m = plan::Modal::defaults(robot->info());
  m.continuous = true;
  m.acceleration = 0.5;
  ctl.submit(test::single(kin::Space::Actuator, 2, 50.75, m));
  // Segment 1's slew ends at tick 112 = 3.58 s, 0.45 s at 8x; the planning task is late.
  std::this_thread::sleep_for(std::chrono::milliseconds(900));
  ctl.submit(test::single(kin::Space::Actuator, 2, 60, m));
  ctl.sync();
  const auto& r = ctl.report();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].blend_ticks, 0);
  EXPECT_GE(r[1].start_tick, r[0].end_tick);
  EXPECT_NEAR(ctl.here()[2], 60, 1e-12);
}

// The real-time mode: the same tasks on a clock thread. Behaviour, not speed, is tested here:
// the same set points as virtual time when planning keeps up, and a continuous path that
// degrades to point-to-point when it does not. The clock runs 8x faster than the wall clock
// so the tests stay short. Nothing waits for a duration: the tests synchronise on events
// (the arm held until the plan is queued, a tick reached).
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

// In real time the clock runs from the start: the arm is held (a feed hold at rest) until the
// whole plan is queued, so however slow the planning thread is, the blend is made, and the set
// points from the first of segment 1 on are those of virtual time.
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
  if (realtime) ctl.pause();
  for (const auto& c : test::listing1_commands(robot->info(), {continuous})) ctl.submit(c);
  if (realtime) {
    while (ctl.state().accepted < 2 || !ctl.paused()) std::this_thread::yield();
    ctl.resume();
  }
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
  // The ticks the arm was held before the plan was queued (the clock runs from the start).
  std::size_t held = 0;
  while (held < real.size() && real[held].segment == 0) ++held;
  ASSERT_GE(real.size(), virt.size() + held);
  for (std::size_t k = 0; k < virt.size(); ++k) {
    ASSERT_EQ(real[k + held].tick, virt[k].tick + static_cast<long>(held));
    ASSERT_EQ(real[k + held].q, virt[k].q) << "tick " << k;
    ASSERT_EQ(real[k + held].qd, virt[k].qd) << "tick " << k;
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
  // Segment 1's slew ends at tick 112; the planning task is late: it plans the next one only
  // once the core's timeline is past it (an event, not a duration).
  while (ctl.state().tau < 115) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ctl.submit(test::single(kin::Space::Actuator, 2, 60, m));
  ctl.sync();
  const auto& r = ctl.report();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].blend_ticks, 0);
  EXPECT_GE(r[1].start_tick, r[0].end_tick);
  EXPECT_NEAR(ctl.here()[2], 60, 1e-12);
}

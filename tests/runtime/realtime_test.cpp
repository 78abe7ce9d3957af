// The real-time mode: the same tasks on a clock thread. Behaviour, not speed, is tested here:
// the same set points as virtual time when planning keeps up, and a continuous path that
// degrades to point-to-point when it does not. The clock runs 8x faster than the wall clock
// so the tests stay short. Nothing waits for a duration: the tests synchronise on events
// (the arm held until the plan is queued, a tick reached). Below them, the language's I/O values
// on the controller in both times.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <string>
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
  // Segment 1's slew ends 112 ticks after its start (the clock runs from the start: the ticks
  // at rest before it depend on the machine); the planning task is late: it plans the next
  // one only once the core's timeline is past it (an event, not a duration).
  const long slew_end = ctl.report().at(0).start_tick + 112;
  while (ctl.state().tau < slew_end + 3) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ctl.submit(test::single(kin::Space::Actuator, 2, 60, m));
  ctl.sync();
  const auto& r = ctl.report();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].blend_ticks, 0);
  EXPECT_GE(r[1].start_tick, r[0].end_tick);
  EXPECT_NEAR(ctl.here()[2], 60, 1e-12);
}

namespace {

// ---- the language's I/O values on the controller: input(n) and output(n) after the arm has
// stopped, and wait_input with a timeout (whether the input came). In virtual time the
// planning side reads the port itself and idle time passes in one step to the next scheduled
// input change or the deadline; in real time it reads the core's snapshot, cycle by cycle,
// and the clock never waits for it.
const plan::SourceLoc kLoc{std::make_shared<const std::string>("io.ups"), 7, 1};

double seconds(const rt::Controller& ctl, const kin::Robot& robot) {
  return static_cast<double>(ctl.state().tick) * robot.info().timing.tick_ms / 1000.0;
}

}  // namespace

TEST(IoValues, VirtualTimeWaitsForAnInputAtMostItsTimeoutAndSkipsTheIdleTime) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  d.schedule_input(2, true, 10.0);
  rt::Controller ctl(*robot, d);
  long cycles_before = ctl.state().cycles;
  // Not within 4 s: false at the deadline, and the 4 s passed as idle time (a few cycles).
  EXPECT_FALSE(ctl.wait_input(2, true, 4.0, kLoc));
  EXPECT_NEAR(seconds(ctl, *robot), 4.0, 0.05);
  EXPECT_LT(ctl.state().cycles - cycles_before, 20);
  EXPECT_FALSE(ctl.input(2, kLoc));
  // Within 100 s: it comes at 10 s, and the wait ends there, not at the deadline.
  cycles_before = ctl.state().cycles;
  EXPECT_TRUE(ctl.wait_input(2, true, 100.0, kLoc));
  EXPECT_NEAR(seconds(ctl, *robot), 10.0, 0.05);
  EXPECT_LT(ctl.state().cycles - cycles_before, 20);
  EXPECT_TRUE(ctl.input(2, kLoc));
  // Already there: true at once; a timeout of 0 asks once.
  EXPECT_TRUE(ctl.wait_input(2, true, 0.0, kLoc));
  EXPECT_FALSE(ctl.wait_input(2, false, 0.0, kLoc));
  // Outputs as last set.
  EXPECT_FALSE(ctl.output(3, kLoc));
  ctl.set_output(3, true, kLoc);
  EXPECT_TRUE(ctl.output(3, kLoc));
  EXPECT_FALSE(ctl.output(4, kLoc));
  // Bad numbers and timeouts: errors at the line.
  EXPECT_THROW(ctl.input(33, kLoc), rt::RuntimeFault);
  EXPECT_THROW(ctl.output(0, kLoc), rt::RuntimeFault);
  EXPECT_THROW(ctl.wait_input(2, true, -1.0, kLoc), rt::RuntimeFault);
  EXPECT_THROW(ctl.wait_input(2, true, std::nan(""), kLoc), rt::RuntimeFault);
}

TEST(IoValues, AssumedInputsComeAtOnceAndReadOff) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  rt::Controller::Options opt;
  opt.assume_inputs = true;
  rt::Controller ctl(*robot, d, opt);
  EXPECT_TRUE(ctl.wait_input(5, true, 1e6, kLoc));
  EXPECT_FALSE(ctl.input(5, kLoc));
  EXPECT_LT(seconds(ctl, *robot), 0.1);
}

TEST(RealtimeIoValues, RealTimeReadsTheCoresSnapshot) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  d.set_loopback(true);   // output n drives input n, on the clock thread
  rt::Controller::Options opt;
  opt.realtime = true;
  opt.time_scale = 8;
  rt::Controller ctl(*robot, d, opt);
  ctl.start();
  EXPECT_FALSE(ctl.output(4, kLoc));
  EXPECT_FALSE(ctl.input(4, kLoc));
  ctl.set_output(4, true, kLoc);   // returns once the core applied it
  EXPECT_TRUE(ctl.output(4, kLoc));
  EXPECT_TRUE(ctl.wait_input(4, true, 1.0, kLoc));
  EXPECT_TRUE(ctl.input(4, kLoc));
  // An input nothing changes: false once 0.4 s of the clock's time has passed.
  const long from = ctl.state().tick;
  EXPECT_FALSE(ctl.wait_input(6, true, 0.4, kLoc));
  const double waited = static_cast<double>(ctl.state().tick - from) * robot->info().timing.tick_ms / 1000.0;
  EXPECT_GE(waited, 0.4 - 1e-9);
  ctl.set_output(4, false, kLoc);
  EXPECT_FALSE(ctl.output(4, kLoc));
  EXPECT_TRUE(ctl.wait_input(4, false, 1.0, kLoc));
  EXPECT_THROW(ctl.input(65, kLoc), rt::RuntimeFault);   // EmulatedIo's default count is 32
  EXPECT_FALSE(ctl.finish());   // no stop
}

// The language's I/O values on the controller: input(n) and output(n) after the arm has
// stopped, and wait_input with a timeout (whether the input came). In virtual time the
// planning side reads the port itself and idle time passes in one step to the next scheduled
// input change or the deadline; in real time it reads the core's snapshot, cycle by cycle,
// and the clock never waits for it. Nothing here waits for a duration of the wall clock.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>

#include "ups/kinematics.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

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

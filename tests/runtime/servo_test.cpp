// The servo emulator: cycle accounting, stability, tracking with and without feedforward.
#include <gtest/gtest.h>

#include <cmath>

#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

// Listing 1 on the emulator; returns the controller's final state through the callbacks.
struct EmulatedListing1 {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  rt::ServoEmulator servo{robot->info()};
  double max_err_q3 = 0;
  long ticks = 0;
  void run(bool with_feedforward, long settle_ticks = 40) {
    rt::Controller::Options opt;
    if (with_feedforward) opt.dynamics = servo.model();
    rt::Controller ctl(*robot, servo, opt);
    ctl.on_tick([&](const rt::Command& c, const kin::Vec& m) {
      max_err_q3 = std::max(max_err_q3, std::abs(c.q[2] - m[2]));
      ++ticks;
    });
    for (const auto& c : test::listing1_commands(robot->info(), {false, true})) ctl.submit(c);
    ctl.sync();
    ctl.dwell(settle_ticks * ctl.tick_seconds());
  }
};

}  // namespace

TEST(ServoEmulator, RunsThirtyTwoServoSamplesPerTrajectoryTick) {
  EmulatedListing1 l;
  l.run(true, 0);
  EXPECT_EQ(l.ticks, 270);
  EXPECT_EQ(l.servo.samples(), 270 * 32);
}

TEST(ServoEmulator, HoldsStillAtHomeAgainstGravity) {
  auto robot = kin::default_robot();
  rt::ServoEmulator servo(robot->info());
  rt::Controller::Options opt;
  opt.dynamics = servo.model();
  rt::Controller ctl(*robot, servo, opt);
  ctl.dwell(2.0);
  const kin::Vec m = servo.measured(), home = robot->home();
  for (int i = 0; i < home.size(); ++i) {
    const auto& a = robot->info().actuators[i];
    const double count = 1.0 / (a.unit == kin::Unit::Degree ? a.counts_per_unit * 180 / kin::kPi : a.counts_per_unit);
    EXPECT_LE(std::abs(m[i] - home[i]), 2 * count) << "actuator " << i + 1;
  }
}

TEST(ServoEmulator, TracksListing1AndSettlesOnTarget) {
  EmulatedListing1 l;
  l.run(true);
  // Within a few thousandths of an inch while moving at up to 11 in/s, on target after.
  EXPECT_LT(l.max_err_q3, 0.005) << l.max_err_q3;
  EXPECT_NEAR(l.servo.measured()[2], 73.3, 2.0 / 2000);
}

TEST(ServoEmulator, FeedforwardReducesTheFollowingError) {
  EmulatedListing1 with, without;
  with.run(true);
  without.run(false);
  EXPECT_LT(with.max_err_q3, 0.25 * without.max_err_q3)
      << "with " << with.max_err_q3 << " without " << without.max_err_q3;
  // PID alone still converges (the integral takes out gravity).
  EXPECT_NEAR(without.servo.measured()[2], 73.3, 0.01);
}

TEST(Feedforward, IsInertiaGravityAndCoulombFriction) {
  std::vector<rt::AxisDynamics> m(1);
  m[0].inertia = 2;
  m[0].gravity = 3;
  m[0].coulomb = 4;
  kin::Vec qd(1), qdd(1);
  qd << 1.0;
  qdd << 5.0;
  auto f = rt::feedforward(m, qd, qdd);
  EXPECT_DOUBLE_EQ(f[0], 2 * 5 + 3 + 4 * std::atan(1.0) * 2 / kin::kPi);   // = 15
  EXPECT_DOUBLE_EQ(f[0], 15.0);
}

TEST(ServoEmulator, AFollowingErrorBeyondTheLimitTripsTheServosAndStopsTheProgram) {
  // Actuator 3 told it may run at 1000 in/s and accelerate at 1e8 in/s²: far beyond what its
  // motor can do, so it falls behind; the servos must trip, not diverge silently (or go NaN).
  std::string text(kin::default_robot_toml());
  const std::string from = "vmax = 57.3\namax = 57.3";
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, from.size(), "vmax = 1000.0\namax = 1e8");
  auto robot = kin::parse_robot(text, "overdriven");
  // The motors are the real ones (force limits of the shipped description).
  rt::ServoEmulator servo(robot->info(), rt::default_dynamics(kin::default_robot()->info()));
  rt::Controller::Options opt;
  opt.dynamics = servo.model();
  rt::Controller ctl(*robot, servo, opt);
  try {
    for (const auto& c : test::listing1_commands(robot->info())) ctl.submit(c);
    ctl.sync();
    FAIL() << "expected a servo fault";
  } catch (const rt::Stopped& e) {
    EXPECT_EQ(e.report.reason, rt::StopReason::Fault);
    EXPECT_FALSE(e.report.controlled);   // a tripped servo takes no set point more
    EXPECT_NE(std::string(e.what()).find("servo fault: actuator 3 (q3) following error"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(servo.fault());
}

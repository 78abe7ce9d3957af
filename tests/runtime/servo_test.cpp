// The servo emulator: cycle accounting, stability, tracking with and without feedforward; a trip
// that holds. The controller's following-error monitor, for every driver.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <random>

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

namespace {
std::unique_ptr<kin::Robot> overdriven_q3() {
  std::string text(kin::default_robot_toml());
  const std::string from = "vmax = 57.3\namax = 57.3";
  text.replace(text.find(from), from.size(), "vmax = 1000.0\namax = 1e8");
  return kin::parse_robot(text, "overdriven");
}
}  // namespace

TEST(ServoEmulator, ATripIsTypedAndHoldsTheArmAndTheOutputsOffUntilAStart) {
  auto robot = overdriven_q3();
  rt::ServoEmulator servo(robot->info(), rt::default_dynamics(kin::default_robot()->info()));
  servo.io().set_loopback(true);
  rt::Controller::Options opt;
  opt.dynamics = servo.model();
  rt::Controller ctl(*robot, servo, opt);
  ctl.set_output(3, true, {});
  ASSERT_TRUE(servo.output(3));
  ASSERT_TRUE(servo.input(3));
  try {
    for (const auto& c : test::listing1_commands(robot->info())) ctl.submit(c);
    ctl.sync();
    FAIL() << "expected a servo fault";
  } catch (const rt::Stopped& s) {
    ASSERT_TRUE(s.report.fault) << s.what();
    const rt::DriverFault& e = *s.report.fault;
    EXPECT_EQ(e.kind, rt::DriverFault::Kind::BoardTripped) << e.what();
    EXPECT_FALSE(e.controlled_stop_possible());
    EXPECT_FALSE(s.report.controlled);
    EXPECT_GE(e.tick, 0);
    // Which axis, its error in counts and inches, the limit, the tick.
    const std::string what = e.what();
    EXPECT_NE(what.find("servo fault: actuator 3 (q3) following error "), std::string::npos) << what;
    EXPECT_NE(what.find(" in) exceeds 1000 counts (0.5 in) at tick " + std::to_string(e.tick) + ","),
              std::string::npos)
        << what;
  }
  EXPECT_TRUE(ctl.faulted());
  EXPECT_EQ(servo.fault_axis(), 2);
  // The outputs went off with the trip (and with them the loopback inputs), and stay off.
  EXPECT_FALSE(servo.output(3));
  EXPECT_FALSE(servo.input(3));
  servo.set_output(3, true);
  EXPECT_FALSE(servo.output(3));
  // The brakes hold the arm where it stopped, whatever set point comes, cycle after cycle.
  const kin::Vec held = servo.measured();
  kin::Vec far = robot->home();
  far[2] = 60;
  const int n = robot->num_actuators();
  for (int k = 0; k < 20; ++k) {
    servo.send({1000 + k, far, kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Constant(n, 50.0)});
    for (int s = 0; s < 32; ++s) servo.clock(0.001);
    ASSERT_EQ(servo.measured(), held) << "cycle " << k;
  }
  // The controller sends nothing more: a further wait rethrows the same stop.
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  // A start (a new session) re-seats the servos and clears the trip.
  servo.start(robot->home());
  EXPECT_FALSE(servo.fault());
  EXPECT_EQ(servo.fault_axis(), -1);
  servo.set_output(3, true);
  EXPECT_TRUE(servo.output(3));
}

// ---- the following-error monitor ----

namespace {
rt::Command at(long tick, const kin::Vec& q) {
  const int n = static_cast<int>(q.size());
  return {tick, q, kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
}
}  // namespace

TEST(FollowingErrorMonitor, FaultsExactlyWhenAnAxisIsBeyondItsLimit) {
  // Property: over random commanded and measured positions, a fault iff some axis is off by
  // more than its limit, and it names the first such axis.
  auto robot = kin::default_robot();
  const auto& acts = robot->info().actuators;
  rt::FollowingErrorMonitor mon(robot->info());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  int faults = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const kin::Vec q = robot->home();
    kin::Vec m = q;
    int first = -1;
    for (int i = 0; i < q.size(); ++i) {
      const double e = (trial % 3 == 0 ? u(rng) : 0.3 * u(rng)) * acts[i].following_error;
      m[i] += e;
      if (first < 0 && std::abs(e) > acts[i].following_error) first = i;
    }
    auto f = mon.check(at(trial, q), m);
    ASSERT_EQ(f.has_value(), first >= 0) << "trial " << trial;
    if (f) {
      ++faults;
      EXPECT_EQ(f->axis, first);
      EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError);
      EXPECT_EQ(f->tick, trial);
      EXPECT_TRUE(f->controlled_stop_possible());
    }
  }
  EXPECT_GT(faults, 100);
}

TEST(FollowingErrorMonitor, UsesEachAxisLimitAndSaysWhereInCountsAndUnits) {
  std::string text(kin::default_robot_toml());
  const std::string from = "counts_per_unit = 2000";
  text.replace(text.find(from), from.size(), "counts_per_unit = 2000\nfollowing_error = 0.25");   // q1
  auto robot = kin::parse_robot(text, "tight q1");
  rt::FollowingErrorMonitor mon(robot->info());
  const kin::Vec q = robot->home();
  kin::Vec m = q;
  m[0] += 0.2495;
  EXPECT_FALSE(mon.check(at(7, q), m));
  m[0] = q[0] + 0.2505;   // 501 counts: beyond q1's 500, well within the others' 1000
  auto f = mon.check(at(7, q), m);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->axis, 0);
  EXPECT_NE(std::string(f->what()).find("following error at tick 7: actuator 1 (q1) commanded 0 counts (0.0000 in), "
                                        "measured 501 counts (0.2505 in), off by 501 counts (0.2505 in); the limit "
                                        "is 500 counts (0.2500 in)"),
            std::string::npos)
      << f->what();
  // A rotary axis is reported in degrees; a measurement that is not a number is a fault.
  m = q;
  m[6] = std::nan("");
  f = mon.check(at(8, q), m);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->axis, 6);
  EXPECT_NE(std::string(f->what()).find("actuator 7 (q7) commanded 0 counts (0.000 deg), measured not a number"),
            std::string::npos)
      << f->what();
}

namespace {
/// A driver that follows exactly, except that actuator `axis` reads `offset` more from
/// tick `from` on.
class OffsetDriver : public rt::IdealDriver {
 public:
  OffsetDriver(int n, int axis, double offset, long from) : IdealDriver(n), axis_(axis), offset_(offset), from_(from) {}
  void send(const rt::Command& c) override {
    IdealDriver::send(c);
    tick_ = c.tick;
  }
  const kin::Vec& measured() const override {
    m_ = IdealDriver::measured();
    if (tick_ >= from_) m_[axis_] += offset_;
    return m_;
  }

 private:
  mutable kin::Vec m_;
  int axis_;
  double offset_;
  long from_, tick_ = -1;
};

std::optional<rt::DriverFault> run_listing1_on(rt::Driver& d, bool realtime, long* ticks) {
  auto robot = kin::default_robot();
  rt::Controller::Options opt;
  opt.realtime = realtime;
  opt.time_scale = 8;
  rt::Controller ctl(*robot, d, opt);
  ctl.on_tick([&](const rt::Command&, const kin::Vec&) { ++*ticks; });
  try {
    for (const auto& c : test::listing1_commands(robot->info(), {true})) ctl.submit(c);
    ctl.sync();
  } catch (const rt::Stopped& e) {   // a fault stops the arm; the report carries it, typed
    EXPECT_EQ(e.report.reason, rt::StopReason::Fault);
    EXPECT_TRUE(ctl.stop_report());
    return e.report.fault;
  }
  return std::nullopt;
}
}  // namespace

TEST(Controller, ChecksTheFollowingErrorOfEveryDriverAtEveryTick) {
  // 0.6 in on q5 from tick 100: beyond its 1000 counts (0.5 in), so the run stops there.
  OffsetDriver d(10, 4, 0.6, 100);
  long ticks = 0;
  auto f = run_listing1_on(d, false, &ticks);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError);
  EXPECT_EQ(f->axis, 4);
  EXPECT_EQ(f->tick, 100);
  EXPECT_EQ(ticks, 101);
  EXPECT_NE(std::string(f->what()).find("actuator 5 (q5)"), std::string::npos) << f->what();
  // Within the limit: the run goes to the end.
  OffsetDriver fine(10, 4, 0.4, 100);
  ticks = 0;
  EXPECT_FALSE(run_listing1_on(fine, false, &ticks));
  EXPECT_EQ(ticks, 246);
}

TEST(RealtimeController, TheFaultComesBackTypedToThePlanningTask) {
  OffsetDriver d(10, 4, 0.6, 100);
  long ticks = 0;
  auto f = run_listing1_on(d, true, &ticks);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError);
  EXPECT_EQ(f->tick, 100);
}

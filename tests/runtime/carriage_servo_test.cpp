// The servo emulator's carriage axis (ups/drivers.hpp, above ServoEmulator): the arm's PID law
// on one more axis with its own plant m·c̈ = u − m·g − C·sign(ċ). It holds its weight at rest,
// follows a carriage move closely with the controller's feedforward m·(c̈ + g) and visibly
// worse without it, settles to an exact fixed point (so idle time passes in one step), and
// trips on its error limit like an actuator.
#include <gtest/gtest.h>

#include <cmath>

#include "ups/runtime.hpp"

using namespace ups;

namespace {

struct Followed {
  double max_error = 0;      // |c − mc| at the ends of the ticks, in
  double end_measured = 0;   // where the encoder read it after the move
  bool settled = false;      // the emulator reached a fixed point after the move
  double stats_max = 0;      // ServoStats::carriage_max_error, at every servo sample
  long ticks_in_wait = 0;    // ticks run (traced) in a wait of 100 s after it: idle time in one step
};

Followed follow(const kin::Robot& robot, rt::FeedforwardMode mode, double target) {
  rt::ServoEmulator servo(robot);
  rt::Controller::Options opt;
  opt.feedforward = std::make_shared<const rt::Feedforward>(robot, mode);
  rt::Controller ctl(robot, servo, opt);
  Followed f;
  long ticks = 0;
  ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
    ++ticks;
    f.max_error = std::max(f.max_error, std::abs(c.carriage - c.carriage_measured));
  });
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Carriage;
  c.carriage = target;
  c.modal = plan::Modal::defaults(robot.info());
  c.modal.speed = c.modal.acceleration = c.modal.deceleration = 1;   // 2 in/s, 2 in/s²
  c.loc.line = 1;
  ctl.submit(c);
  ctl.dwell(2);
  f.end_measured = servo.measured_carriage();
  f.stats_max = servo.stats().carriage_max_error;
  f.settled = servo.settled();
  const long before = ticks;
  ctl.dwell(100);
  f.ticks_in_wait = ticks - before;
  ctl.finish();
  return f;
}

}  // namespace

TEST(CarriageServo, FollowsACarriageMoveWithTheFeedforwardAndHoldsItsWeight) {
  auto robot = kin::default_robot();
  ASSERT_TRUE(robot->info().carriage);
  const double count = 1 / robot->info().carriage->counts_per_unit;
  const Followed full = follow(*robot, rt::FeedforwardMode::Full, 6);
  const Followed off = follow(*robot, rt::FeedforwardMode::Off, 6);
  // With m·(c̈ + g) fed forward only the guides' friction (0.5 % of the weight, which the
  // feedforward does not know) is left to the PID: a few counts.
  EXPECT_LT(full.max_error, 5 * count) << full.max_error;   // (1.3 counts seen)
  EXPECT_LT(full.stats_max, 5 * count) << full.stats_max;   // (1 count seen)
  EXPECT_NEAR(full.end_measured, 6, 3 * count);
  EXPECT_TRUE(full.settled) << "a carriage at rest on a constant target is an exact fixed point";
  EXPECT_LT(full.ticks_in_wait, 5) << "the wait of 100 s after the move passed in one step";
  // Without it the PID carries 2000 lbf of weight: the carriage sags by about m·g/Kp before
  // the integral takes it over (m·g/(1.5·m·ω²) = 0.10 in at ω = 2π·8 Hz), within its limits.
  EXPECT_GT(off.stats_max, 20 * full.stats_max) << off.stats_max << " against " << full.stats_max;   // (164 counts seen)
  EXPECT_LT(off.max_error, robot->info().carriage->following_error);
  EXPECT_NEAR(off.end_measured, 6, 3 * count);
}

// A target 1 in away in one cycle (what no checked set point does): the error passes 1000
// counts and the servos trip, naming the carriage; the brakes hold it.
TEST(CarriageServo, TripsOnItsErrorLimitLikeAnActuator) {
  auto robot = kin::default_robot();
  rt::ServoEmulator servo(*robot);
  servo.start_carriage(0);
  servo.start(robot->home());
  rt::Command c;
  c.q = robot->home();
  c.qd = c.qdd = c.feedforward = kin::Vec::Zero(robot->num_actuators());
  c.carriage = 1;
  c.carriage_ff = robot->info().carriage->mass;
  for (int k = 0; k < 4 && !servo.fault(); ++k) {
    c.tick = k;
    servo.send(c);
    for (int s = 0; s < 32; ++s) servo.clock(0.001);
  }
  const auto f = servo.fault();
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::BoardTripped);
  EXPECT_EQ(servo.fault_axis(), robot->num_actuators());   // the axis after the actuators
  EXPECT_NE(std::string(f->what()).find("the carriage's following error"), std::string::npos) << f->what();
  const double held = servo.measured_carriage();
  for (int s = 0; s < 32; ++s) servo.clock(0.001);
  EXPECT_EQ(servo.measured_carriage(), held);
}

// plan::Limits: each limit at its edge (exact positions, velocities and accelerations to a
// relative 1e-12), the choice of acceleration or deceleration limit, the velocity step
// between ticks, joints through the direct map, the workspace and the chord through an
// obstacle, scaled limits, located and readable violations.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "gantry_robot.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

using namespace ups;
using K = plan::Violation::Kind;

namespace {

constexpr double kTick = 0.032;

// The gantry with unequal acceleration and deceleration on x (40 and 20 in/s²).
test::GantryRobot& gantry() {
  static test::GantryRobot* r = [] {
    kin::RobotInfo info = test::gantry_info();
    info.actuators[0].dmax = 20;
    info.workspace = kin::Box{"workspace", Eigen::Vector3d(-50, -50, -50), Eigen::Vector3d(50, 50, 60)};
    info.obstacles.push_back(kin::Box{"wall", Eigen::Vector3d(10, -5, -5), Eigen::Vector3d(10.01, 5, 5)});
    return new test::GantryRobot(std::move(info));
  }();
  return *r;
}

kin::Vec zero() { return kin::Vec::Zero(6); }
kin::Vec x_only(double x) {
  kin::Vec v = zero();
  v[0] = x;
  return v;
}

std::optional<plan::Violation> one(const plan::Limits& l, const kin::Vec& q, const kin::Vec& qd, const kin::Vec& qdd) {
  plan::Limits::Probe p;
  return l.check(q, qd, qdd, p);
}

}  // namespace

TEST(Limits, PositionsAreExact) {
  const plan::Limits l(gantry());
  kin::Vec q = zero();
  q[2] = 100;   // on the travel's limit (check_position looks at the travel only)
  EXPECT_TRUE(l.check_position(q) == std::nullopt);
  q[2] = std::nextafter(100.0, 200.0);
  auto v = l.check_position(q);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Position);
  EXPECT_EQ(v->axis, 2);
  EXPECT_EQ(v->limit, 100);
  EXPECT_EQ(v->value, q[2]);
  q[2] = -100;
  EXPECT_FALSE(l.check_position(q));
  q[2] = std::nextafter(-100.0, -200.0);
  ASSERT_TRUE(l.check_position(q));
  EXPECT_EQ(l.check_position(q)->limit, -100);
}

TEST(Limits, VelocitiesWithinARelativeTolerance) {
  const plan::Limits l(gantry());
  EXPECT_FALSE(one(l, zero(), x_only(20 * (1 + 0.5e-12)), zero()));
  auto v = one(l, zero(), x_only(-20 * (1 + 2e-12)), zero());
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Velocity);
  EXPECT_EQ(v->axis, 0);
  EXPECT_EQ(v->limit, 20);
}

TEST(Limits, AccelerationWhenSpeedingUpDecelerationWhenSlowingDown) {
  const plan::Limits l(gantry());
  // Speeding up (or from rest): amax = 40.
  EXPECT_FALSE(one(l, zero(), x_only(5), x_only(40)));
  EXPECT_FALSE(one(l, zero(), zero(), x_only(-40)));
  auto v = one(l, zero(), x_only(-5), x_only(-41));
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Acceleration);
  EXPECT_EQ(v->limit, 40);
  // Slowing down: dmax = 20.
  EXPECT_FALSE(one(l, zero(), x_only(5), x_only(-20)));
  v = one(l, zero(), x_only(5), x_only(-21));
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Deceleration);
  EXPECT_EQ(v->limit, 20);
}

TEST(Limits, TheChangeOfVelocityBetweenTwoTicks) {
  const plan::Limits l(gantry());
  const double A = 40, D = 20, T = kTick;
  auto step = [&](double v0, double v1) {
    plan::Limits::Probe p = plan::Limits::Probe::after(x_only(v0));
    return l.check(zero(), x_only(v1), zero(), p);   // the sampled acceleration is 0: only the step can fail
  };
  EXPECT_FALSE(step(1, 1 + A * T));                    // speeding up by A·T
  EXPECT_TRUE(step(1, 1 + A * T * (1 + 1e-9)));
  EXPECT_FALSE(step(-1, -1 - A * T));
  EXPECT_FALSE(step(3, 3 - D * T));                    // slowing down by D·T
  auto v = step(3, 3 - D * T * (1 + 1e-9));
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::VelocityStep);
  EXPECT_NEAR(v->limit, D, 1e-12);
  EXPECT_NEAR(v->value, D * (1 + 1e-9), 1e-9);
  // Through zero: slow down to rest at D, then speed up at A, within one tick.
  EXPECT_FALSE(step(D * T / 2, -A * T / 2));
  EXPECT_TRUE(step(D * T / 2, -A * T * 0.51));
  // Without a previous set point there is no step to check.
  plan::Limits::Probe fresh;
  EXPECT_FALSE(l.check(zero(), x_only(19), zero(), fresh));
  // The probe remembers: a second set point with a jump is caught, and located.
  v = l.check(zero(), x_only(-19), zero(), fresh);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::VelocityStep);
  EXPECT_EQ(v->index, 1);
}

TEST(Limits, ScaledLimitsAreTheProgrammedFractions) {
  const plan::Limits l = plan::Limits(gantry()).scaled(0.5, 0.25, 0.1);
  EXPECT_TRUE(l.is_scaled());
  EXPECT_DOUBLE_EQ(l.vmax()[0], 10);
  EXPECT_DOUBLE_EQ(l.amax()[0], 10);
  EXPECT_DOUBLE_EQ(l.dmax()[0], 2);
  EXPECT_FALSE(one(l, zero(), x_only(10), x_only(10)));
  EXPECT_EQ(one(l, zero(), x_only(10.1), zero())->kind, K::Velocity);
  EXPECT_EQ(one(l, zero(), x_only(1), x_only(-2.1))->kind, K::Deceleration);
  EXPECT_EQ(one(l, x_only(200), zero(), zero())->kind, K::Position);   // the travel is not scaled
  EXPECT_THROW(plan::Limits(gantry()).scaled(0, 1, 1), std::invalid_argument);
  EXPECT_THROW(plan::Limits(gantry()).scaled(1, 1.5, 1), std::invalid_argument);
  const std::string msg = l.describe(*one(l, zero(), x_only(10.1), zero()));
  EXPECT_NE(msg.find("actuator 1 (x) would move at 10.1 in/s, beyond its speed limit of 10 in/s (the programmed 0.5 of its maximum)"),
            std::string::npos)
      << msg;
}

TEST(Limits, JointsThroughTheDirectMap) {
  // The UPSarm's wrist: φ9 below its 50° with every actuator inside its travel.
  auto robot = kin::default_robot();
  const plan::Limits l(*robot);
  kin::Vec phi(10), q(10);
  ASSERT_TRUE(robot->direct(robot->home(), phi));
  phi[8] = kin::deg2rad(45);
  ASSERT_TRUE(robot->indirect(phi, q));
  ASSERT_LT(robot->actuator_out_of_limits(q, 0), 0) << "the example needs the actuators inside";
  plan::Limits::Probe p;
  auto v = l.check(q, kin::Vec::Zero(10), kin::Vec::Zero(10), p);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Joint);
  EXPECT_EQ(v->axis, 8);
  EXPECT_NEAR(kin::rad2deg(v->value), 45, 1e-9);
  EXPECT_NEAR(kin::rad2deg(v->limit), 50, 1e-12);
  const std::string msg = l.describe(*v);
  EXPECT_NE(msg.find("joint 9 (phi9) would be at 45 deg, outside [50 deg, 130 deg]"), std::string::npos) << msg;
  // Exactly on the joint limit passes (the direct map's round-off is within kJointTolerance).
  phi[8] = kin::deg2rad(50);
  ASSERT_TRUE(robot->indirect(phi, q));
  plan::Limits::Probe p2;
  EXPECT_FALSE(l.check(q, kin::Vec::Zero(10), kin::Vec::Zero(10), p2));
}

TEST(Limits, WorkspaceAndTheChordThroughAnObstacle) {
  const plan::Limits l(gantry());
  plan::Limits::Probe p;
  EXPECT_FALSE(l.check(x_only(9.9), zero(), zero(), p));
  auto v = l.check(x_only(10.5), zero(), zero(), p);   // jumped over the 0.01 in wall
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Obstacle);
  EXPECT_EQ(v->index, 1);
  EXPECT_NE(l.describe(*v).find("the TCP would enter obstacle 'wall' on the way to (10.5, 0, 0) in"), std::string::npos)
      << l.describe(*v);
  kin::Vec q = zero();
  q[2] = 61;
  plan::Limits::Probe p2;
  v = l.check(q, zero(), zero(), p2);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Workspace);
  EXPECT_NE(l.describe(*v).find("the TCP would leave the workspace: (0, 0, 61) in is outside x [-50, 50], y [-50, 50], z [-50, 60]"),
            std::string::npos)
      << l.describe(*v);
}

TEST(Limits, UsageIsTheStretchThatWouldBringASetPointWithinTheLimits) {
  const plan::Limits l(gantry());
  bool within = true;
  plan::Limits::Probe p;
  EXPECT_DOUBLE_EQ(l.usage(x_only(10), x_only(10), p, within), 0.5);   // half the speed, a quarter of the acceleration
  EXPECT_TRUE(within);
  plan::Limits::Probe p2;
  EXPECT_DOUBLE_EQ(l.usage(x_only(5), x_only(160), p2, within), 2.0);  // 4x the acceleration: twice as slow
  EXPECT_FALSE(within);
}

TEST(Limits, SnappingOntoALimitWithinOneNanounit) {
  const plan::Limits l(gantry());
  kin::Vec q = zero();
  q[0] = 100 + 0.5e-9;
  q[1] = -100 - 0.9e-9;
  EXPECT_EQ(l.snap_actuators(q), -1);
  EXPECT_EQ(q[0], 100);
  EXPECT_EQ(q[1], -100);
  q[2] = 100 + 2e-9;
  EXPECT_EQ(l.snap_actuators(q), 2);
  EXPECT_EQ(q[2], 100 + 2e-9);   // beyond kSnap: left alone, reported
}

TEST(Limits, EveryKindReadsInTheLanguagesUnits) {
  auto robot = kin::default_robot();
  const plan::Limits l(*robot);
  plan::Violation v;
  v.kind = K::VelocityStep;
  v.axis = 5;
  v.value = 32.9;
  v.limit = 32;
  EXPECT_EQ(l.describe(v), "actuator 6 (q6)'s velocity would change between two ticks at 32.9 in/s², beyond the 32 in/s² its acceleration and deceleration limits allow");
  v.kind = K::Position;
  v.value = -1.1e-5;
  v.limit = 0;
  EXPECT_EQ(l.describe(v), "actuator 6 (q6) would be at -1.1e-05 in, outside [0 in, 38.2 in]");
  v.kind = K::Velocity;
  v.axis = 6;
  v.value = kin::deg2rad(45.0005);
  v.limit = kin::deg2rad(45);
  EXPECT_EQ(l.describe(v), "actuator 7 (q7) would move at 45.0005 deg/s, beyond its speed limit of 45 deg/s");
  v.kind = K::Kinematics;
  v.status = kin::KinStatus::Unreachable;
  v.axis = 2;
  EXPECT_EQ(l.describe(v), "the actuator values would correspond to no configuration of the arm (unreachable, axis 3)");
}

TEST(Limits, AMalformedSetPointNeverPasses) {
  const plan::Limits l(gantry());
  plan::Limits::Probe p;
  auto v = l.check(kin::Vec::Zero(3), kin::Vec::Zero(3), kin::Vec::Zero(3), p);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->kind, K::Kinematics);
  EXPECT_NE(l.describe(*v).find("malformed"), std::string::npos) << l.describe(*v);
  kin::Vec q = zero();
  q[4] = std::nan("");
  EXPECT_EQ(one(l, q, zero(), zero())->kind, K::Position);
  EXPECT_EQ(one(l, zero(), x_only(std::nan("")), zero())->kind, K::Velocity);
  EXPECT_EQ(one(l, zero(), zero(), x_only(std::nan("")))->kind, K::Acceleration);
  bool within = true;
  EXPECT_FALSE(std::isfinite(l.usage(kin::Vec::Zero(2), kin::Vec::Zero(2), p, within)));
  EXPECT_FALSE(within);
}

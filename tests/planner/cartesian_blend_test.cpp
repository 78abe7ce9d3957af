// Corners between Cartesian paths blended in Cartesian space (`enable cartesianblend`, Cheng
// §7.2, Fig. 10): the TCP on a cubic in time, the orientation a cubic in its rotation vector,
// C1 in actuator space at both joins, every limit checked; a transition that fails its checks
// is not made; actuator-space blends stay the default.
#include <gtest/gtest.h>

#include <cmath>

#include "gantry_robot.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

kin::Pose trans(double a, double b, double c, double x, double y, double z) {
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(a), kin::deg2rad(b), kin::deg2rad(c));
  T.translation() << x, y, z;
  return T;
}

plan::MotionCommand line(const kin::Position& p, const plan::Modal& m, int line_no) {
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Line;
  c.points = {p};
  c.modal = m;
  c.loc.line = line_no;
  return c;
}

kin::Pose tcp(const kin::Robot& robot, const kin::Vec& q, kin::Vec& phi) {
  kin::Vec out;
  EXPECT_TRUE(robot.direct(q, out, phi.size() ? &phi : nullptr));
  phi = out;
  return robot.forward(phi);
}

// Largest distance of the samples y(τ_k) from the least-squares cubic in τ through them.
double cubic_residual(const std::vector<double>& tau, const std::vector<Eigen::Vector3d>& y) {
  Eigen::MatrixXd A(tau.size(), 4);
  Eigen::MatrixXd Y(tau.size(), 3);
  const double T = tau.back();
  for (std::size_t k = 0; k < tau.size(); ++k) {
    const double u = tau[k] / T;
    A.row(k) << 1, u, u * u, u * u * u;
    Y.row(k) = y[k].transpose();
  }
  const Eigen::MatrixXd C = A.colPivHouseholderQr().solve(Y);
  return (A * C - Y).rowwise().norm().maxCoeff();
}

struct CornerRun {
  std::vector<double> tau;
  std::vector<Eigen::Vector3d> p, theta;   // TCP, rotation vector of R_Aᵀ·R(τ)
  double worst_velocity_step = 0;          // |Δq̇| between consecutive ticks, over the whole timeline
};

// Samples the transition of segment `i` of the planner's timeline, tick by tick.
CornerRun sample_corner(const kin::Robot& robot, const plan::Planner& p, int i) {
  CornerRun r;
  const plan::Segment& s = p.segments()[i];
  const plan::BlendPiece& b = s.blend_out;
  kin::Vec phi;
  Eigen::Matrix3d RA = Eigen::Matrix3d::Identity();
  for (int k = 0; k <= b.ticks; ++k) {
    const plan::Setpoint sp = p.sample(b.start_tick + k);
    const kin::Pose T = tcp(robot, sp.q, phi);
    if (k == 0) RA = T.linear();
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(RA.transpose() * T.linear()));
    r.tau.push_back(k * 0.032);
    r.p.push_back(T.translation());
    r.theta.push_back(aa.angle() * aa.axis());
  }
  kin::Vec prev;
  for (long k = 0; k <= p.end_tick(); ++k) {
    const plan::Setpoint sp = p.sample(k);
    if (k > 0) r.worst_velocity_step = std::max(r.worst_velocity_step, (sp.qd - prev).cwiseAbs().maxCoeff());
    prev = sp.qd;
  }
  return r;
}

}  // namespace

// Listing 2's corner at F between the lines E -> F and F -> G, on the UPSarm: the transition
// lasts max(50, 25) = 50 ticks as the actuator-space blend does, and its TCP is a cubic in time
// (to 1e-9 in at every tick: the set points are exact solutions) and its orientation a cubic
// in the rotation vector; the actuator-space blend's TCP is not.
TEST(CartesianBlend, ListingTwoCornerIsACubicOfTheTcpAndTheOrientation) {
  auto robot = kin::default_robot();
  const kin::Vec E = (kin::Vec(10) << 5.0, 5.0, 64.5, 0, 0, 0, kin::deg2rad(1.2), kin::deg2rad(90), 9.8, 9.8).finished();
  kin::Vec F(10);
  F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
  double residual[2], orientation[2];
  long ends[2];
  for (bool cb : {false, true}) {
    plan::Planner p(*robot, E);
    plan::Modal m = plan::Modal::defaults(robot->info());
    m.continuous = true;
    m.cartesian_blend = cb;
    p.append(line(kin::Position::joint(F), m, 2));
    p.append(line(kin::Position::trans(trans(-10, -10, 62.6, 125, -2, 10)), m, 3));
    ASSERT_EQ(p.segments()[0].blend_ticks(), 50) << cb;
    EXPECT_EQ(p.segments()[0].blend_out.table != nullptr, cb);
    const CornerRun r = sample_corner(*robot, p, 0);
    residual[cb] = cubic_residual(r.tau, r.p);
    orientation[cb] = cubic_residual(r.tau, r.theta);
    ends[cb] = p.end_tick();
    // C1 at both joins: no velocity step beyond what the limits allow anywhere (the planner
    // checked them); here, bounded by the largest acceleration times a tick.
    EXPECT_LT(r.worst_velocity_step, 57.3 * 0.032 * (1 + 1e-9));
  }
  EXPECT_LT(residual[1], 1e-9);
  EXPECT_LT(orientation[1], 1e-9);
  EXPECT_GT(residual[0], 1e-4);   // the actuator-space blend's TCP is no cubic in space
  EXPECT_EQ(ends[0], ends[1]);    // the same timing (§4.2's rule)
}

// On the gantry (actuators = x, y, z and rxyz angles) a corner with a turn of the tool: the
// TCP and the rotation vector are cubics, the joins are C1, and the curve ends exactly on the
// second segment's set point.
TEST(CartesianBlend, GantryCornerWithATurn) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  m.continuous = true;
  m.cartesian_blend = true;
  p.append(line(kin::Position::trans(trans(0, 0, 30, 40, 0, 0)), m, 1));
  p.append(line(kin::Position::trans(trans(20, 0, 60, 40, 40, 10)), m, 2));
  const plan::Segment& s = p.segments()[0];
  ASSERT_GT(s.blend_ticks(), 0);
  ASSERT_TRUE(s.blend_out.table);
  const CornerRun r = sample_corner(robot, p, 0);
  EXPECT_LT(cubic_residual(r.tau, r.p), 1e-9);
  EXPECT_LT(cubic_residual(r.tau, r.theta), 1e-9);
  // The transition's first and last set points are the segments' own.
  const plan::Segment& n = p.segments()[1];
  kin::Vec q, qd, qdd;
  n.eval(n.law.accel_ticks * 0.032, q, qd, qdd);
  const plan::Setpoint end = p.sample(s.blend_out.start_tick + s.blend_ticks());
  EXPECT_LT((end.q - q).cwiseAbs().maxCoeff(), 1e-12);
  const plan::Setpoint before = p.sample(s.blend_out.start_tick + s.blend_ticks() - 1);
  EXPECT_LT((before.qd - qd).cwiseAbs().maxCoeff(), 0.032 * 40 * (1 + 1e-9));
}

// A transition that fails its checks is not made: the corner's cubic cuts inside the corner
// (through (39.6, 0.39): the slews end 1.57 in before and after it), where an obstacle stands; the arm stops at the corner instead (actuator-space blends do the
// same, and they cut the same corner on the gantry).
TEST(CartesianBlend, ATransitionThatFailsItsChecksIsNotMade) {
  kin::RobotInfo info = test::gantry_info();
  kin::Box box;
  box.name = "post";
  box.min << 39.0, 0.1, -5;   // inside the corner at (40, 0), clear of both lines
  box.max << 39.9, 1.0, 5;
  info.obstacles.push_back(box);
  test::GantryRobot robot(info);
  for (bool cb : {false, true}) {
    plan::Planner p(robot, robot.home());
    plan::Modal m;
    m.continuous = true;
    m.cartesian_blend = cb;
    p.append(line(kin::Position::trans(trans(0, 0, 0, 40, 0, 0)), m, 1));
    p.append(line(kin::Position::trans(trans(0, 0, 0, 40, 40, 0)), m, 2));
    EXPECT_EQ(p.segments()[0].blend_ticks(), 0) << cb;
    EXPECT_FALSE(p.segments()[1].blended_in) << cb;
    EXPECT_EQ(p.segments()[1].start_tick, p.segments()[0].end_tick()) << cb;
  }
  // Without the post both corners are rounded.
  test::GantryRobot open;
  plan::Planner p(open, open.home());
  plan::Modal m;
  m.continuous = m.cartesian_blend = true;
  p.append(line(kin::Position::trans(trans(0, 0, 0, 40, 0, 0)), m, 1));
  p.append(line(kin::Position::trans(trans(0, 0, 0, 40, 40, 0)), m, 2));
  EXPECT_GT(p.segments()[0].blend_ticks(), 0);
}

// A point-to-point segment's corners stay in actuator space even with the mode on (the mode
// is for corners between paths), and without the mode a path corner is the actuator cubic.
TEST(CartesianBlend, OnlyCornersBetweenTwoPaths) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  m.continuous = m.cartesian_blend = true;
  plan::MotionCommand c = line(kin::Position::trans(trans(0, 0, 0, 40, 0, 0)), m, 1);
  c.kind = plan::MotionKind::PointToPoint;
  p.append(c);
  p.append(line(kin::Position::trans(trans(0, 0, 0, 40, 40, 0)), m, 2));
  ASSERT_GT(p.segments()[0].blend_ticks(), 0);
  EXPECT_FALSE(p.segments()[0].blend_out.table);
}

// Combined Cartesian-joint paths (`enable cartesianjoint`, Cheng §4.2, §8) on the UPSarm: the
// TCP on the path at every tick (the set points are exact solutions), the wrist's joints on
// the segment's point-to-point law, every limit kept; an example that a plain `moves` refuses.
#include <gtest/gtest.h>

#include <cmath>

#include "gantry_robot.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

struct Arm {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  kin::Vec joints(std::initializer_list<double> ext) const {
    kin::Vec phi(10);
    int i = 0;
    for (double v : ext) phi[i] = kin::to_internal(robot->info().joints[i].unit, v), ++i;
    return phi;
  }
  kin::Vec actuators(const kin::Vec& phi) const {
    kin::Vec q;
    EXPECT_TRUE(robot->indirect(phi, q));
    return q;
  }
  kin::Vec joints_of(const kin::Vec& q, const kin::Vec* seed = nullptr) const {
    kin::Vec phi;
    EXPECT_TRUE(robot->direct(q, phi, seed));
    return phi;
  }
  plan::MotionCommand line(const kin::Position& target, bool cj) const {
    plan::MotionCommand c;
    c.kind = plan::MotionKind::Line;
    c.points = {target};
    c.modal = plan::Modal::defaults(robot->info());
    c.modal.cartesian_joint = cj;
    c.loc.line = 4;
    return c;
  }
};

kin::Pose trans(double a, double b, double c, double x, double y, double z) {
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(a), kin::deg2rad(b), kin::deg2rad(c));
  T.translation() << x, y, z;
  return T;
}

double distance_to_segment(const Eigen::Vector3d& x, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double t = std::clamp((x - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
  return (a + t * (b - a) - x).norm();
}

// Every tick of `seg`: the TCP within 1e-9 in of the line from its start to `to`, the wrist's
// joints on w0 + s(t)·(w1 − w0) to 1e-9 rad, every actuator inside its travel and within the
// programmed speed.
void expect_combined_motion(const Arm& arm, const plan::Segment& seg, const Eigen::Vector3d& to) {
  const kin::Vec phi0 = arm.joints_of(seg.q0), phi1 = arm.joints_of(seg.q1);
  const Eigen::Vector3d from = arm.robot->forward(phi0).translation();
  EXPECT_LT((arm.robot->forward(phi1).translation() - to).norm(), 1e-9);
  const auto& acts = arm.robot->info().actuators;
  kin::Vec q, qd, qdd, phi = phi0;
  for (int k = 0; k <= seg.law.total_ticks(); ++k) {
    seg.eval(k * seg.law.tick, q, qd, qdd);
    phi = arm.joints_of(q, &phi);
    const Eigen::Vector3d tcp = arm.robot->forward(phi).translation();
    ASSERT_LT(distance_to_segment(tcp, from, to), 1e-9) << "tick " << k;
    double s, sd, sdd;
    seg.law.eval(k * seg.law.tick, s, sd, sdd);
    for (int i = 7; i < 10; ++i) ASSERT_NEAR(phi[i], phi0[i] + s * (phi1[i] - phi0[i]), 1e-9) << "joint " << i + 1 << " tick " << k;
    for (int i = 0; i < 10; ++i) {
      ASSERT_GE(q[i], acts[i].min) << i;
      ASSERT_LE(q[i], acts[i].max) << i;
      ASSERT_LE(std::abs(qd[i]), 0.2 * acts[i].vmax * (1 + 1e-12)) << "actuator " << i + 1 << " tick " << k;
    }
  }
}

}  // namespace

// docs/planner.md's example: from a taught position with the wrist rolled to 102.5° to one
// rolled the other way (77°) and pitched from 62° to 125.5°. A plain `moves` interpolates the
// orientation by the two-rotation method, which takes joint 8 to 106.7° on the way, beyond its
// narrow 75–105°; combined motion moves the wrist straight from the start's joints to the
// target's, inside the joint box, while the TCP keeps the line.
TEST(CartesianJoint, RefusedAsAPlainLineButNotCombined) {
  Arm arm;
  const kin::Vec qF = arm.actuators(arm.joints({18, 0, 87, 13, 10, 27, 0, 102.5, 62, 63.5}));
  const kin::Vec target = arm.joints({2, 0, 41, 11.6, 9.3, 23.4, 0, 77, 125.5, 119});
  const kin::Pose T = arm.robot->forward(target);
  try {
    plan::plan(*arm.robot, arm.line(kin::Position::trans(T), false), qF);
    ADD_FAILURE() << "a plain moves was expected to be refused";
  } catch (const plan::PlanError& e) {
    EXPECT_NE(std::string(e.what()).find("leaves the reachable space at 10 %"), std::string::npos) << e.what();
  }
  const plan::Segment seg = plan::plan(*arm.robot, arm.line(kin::Position::trans(T), true), qF);
  expect_combined_motion(arm, seg, T.translation());
  // It ends in the target's configuration, orientation included.
  const kin::Pose end = arm.robot->forward(arm.joints_of(seg.q1));
  EXPECT_LT((end.linear() - T.linear()).norm(), 1e-9);
}

// Listing 2's lines with combined motion: from E (φ7 = 1.2°, the telescope in) to F and on to
// G, each TCP on its line at every tick.
TEST(CartesianJoint, ListingTwoLines) {
  Arm arm;
  const kin::Vec E = (kin::Vec(10) << 5.0, 5.0, 64.5, 0, 0, 0, kin::deg2rad(1.2), kin::deg2rad(90), 9.8, 9.8).finished();
  const kin::Vec F = arm.joints({0.0, 0.0, 72.3, 9.5, 7.6, 19.1, 0.0, 90.0, 90.0, 95.3});
  const kin::Pose G = trans(-10, -10, 62.6, 125, -2, 10);
  const plan::Segment ef = plan::plan(*arm.robot, arm.line(kin::Position::joint(F), true), E);
  expect_combined_motion(arm, ef, arm.robot->forward(F).translation());
  EXPECT_LT((ef.q1 - arm.actuators(F)).cwiseAbs().maxCoeff(), 1e-9);
  const plan::Segment fg = plan::plan(*arm.robot, arm.line(kin::Position::trans(G), true), ef.q1);
  expect_combined_motion(arm, fg, G.translation());
  const kin::Pose end = arm.robot->forward(arm.joints_of(fg.q1));
  EXPECT_LT((end.translation() - G.translation()).norm(), 1e-9);
  EXPECT_LT((end.linear() - G.linear()).norm(), 1e-9);
}

// The set points between ticks (a feed hold samples there) are on the C1 curve through the
// tick nodes: continuous, and near the line.
TEST(CartesianJoint, BetweenTicksTheCurveIsContinuousAndNearThePath) {
  Arm arm;
  const kin::Vec F = arm.joints({0.0, 0.0, 72.3, 9.5, 7.6, 19.1, 0.0, 90.0, 90.0, 95.3});
  const kin::Pose G = trans(-10, -10, 62.6, 125, -2, 10);
  const plan::Segment seg = plan::plan(*arm.robot, arm.line(kin::Position::trans(G), true), arm.actuators(F));
  const Eigen::Vector3d a = arm.robot->forward(F).translation(), b = G.translation();
  kin::Vec q, qd, qdd, prev, phi = F;
  seg.eval(0, prev, qd, qdd);
  const double dt = seg.law.tick / 8;
  for (double t = dt; t <= seg.law.duration(); t += dt) {
    seg.eval(t, q, qd, qdd);
    EXPECT_LT((q - prev).cwiseAbs().maxCoeff(), 0.05) << t;
    phi = arm.joints_of(q, &phi);
    EXPECT_LT(distance_to_segment(arm.robot->forward(phi).translation(), a, b), 1e-4) << t;
    prev = q;
  }
}

TEST(CartesianJoint, ARobotWithoutAGivenWristInverseIsRefused) {
  test::GantryRobot robot;
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Line;
  kin::Pose T = kin::Pose::Identity();
  T.translation() << 10, 0, 0;
  c.points = {kin::Position::trans(T)};
  c.modal.cartesian_joint = true;
  c.loc.line = 9;
  try {
    plan::plan(robot, c, robot.home());
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.loc.line, 9);
    EXPECT_NE(std::string(e.what()).find("cartesianjoint"), std::string::npos) << e.what();
  }
}

// A point-to-point move is not a path: the mode changes nothing there.
TEST(CartesianJoint, PointToPointMovesAreUnchanged) {
  Arm arm;
  plan::MotionCommand c = arm.line(kin::Position::trans(trans(0, 0, 77.6, 110, -15.9, 0)), false);
  c.kind = plan::MotionKind::PointToPoint;
  const plan::Segment a = plan::plan(*arm.robot, c, arm.robot->home());
  c.modal.cartesian_joint = true;
  const plan::Segment b = plan::plan(*arm.robot, c, arm.robot->home());
  EXPECT_EQ(a.law.total_ticks(), b.law.total_ticks());
  EXPECT_EQ(a.q1, b.q1);
}

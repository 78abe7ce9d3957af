// Blends (§4.2 / §7.1) and Cartesian paths, on the gantry test robot.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gantry_robot.hpp"
#include "ups/planner.hpp"

using namespace ups;
using plan::Profile;

namespace {
constexpr double kTick = 0.032;

plan::MotionCommand cmd(plan::MotionKind kind, std::vector<kin::Position> pts, plan::Modal m) {
  plan::MotionCommand c;
  c.kind = kind;
  c.points = std::move(pts);
  c.modal = m;
  return c;
}
kin::Vec vec6(double x, double y, double z, double a = 0, double b = 0, double c = 0) {
  kin::Vec v(6);
  v << x, y, z, kin::deg2rad(a), kin::deg2rad(b), kin::deg2rad(c);
  return v;
}
kin::Position act(const kin::Vec& q) { return kin::Position::actuator(q); }
kin::Position pose(double x, double y, double z, double a = 0, double b = 0, double c = 0) {
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(a), kin::deg2rad(b), kin::deg2rad(c));
  T.translation() << x, y, z;
  return kin::Position::trans(T);
}
}  // namespace

TEST(Blend, TransitionLastsTheLongerRampAndShortensTheTotal) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  m.continuous = true;
  m.acceleration = 0.5;
  const auto& s1 = p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(60, 0, 0))}, m));
  const int d1 = s1.law.decel_ticks;
  m.accel_profile = m.decel_profile = Profile::Square;
  m.acceleration = 0.2;
  m.speed = 0.15;
  const auto& s2 = p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(90, 0, 0))}, m));
  const auto& first = p.segments()[0];
  const int a2 = s2.law.accel_ticks;
  EXPECT_EQ(first.blend_ticks(), std::max(d1, a2));
  EXPECT_TRUE(s2.blended_in);
  const long unblended = first.law.total_ticks() + s2.law.total_ticks();
  EXPECT_EQ(p.end_tick(), unblended - std::min(d1, a2));
  EXPECT_EQ(s2.slew_begin_tick(), first.slew_end_tick() + first.blend_ticks());
}

TEST(Blend, PositionAndVelocityAreContinuousAtBothEnds) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  m.continuous = true;
  p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(40, 10, 0, 20))}, m));
  p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(10, 50, 20, -10))}, m));
  const auto& a = p.segments()[0];
  const auto& b = p.segments()[1];
  ASSERT_GT(a.blend_ticks(), 0);
  kin::Vec q, qd, qdd, bq, bqd, bqdd;
  // At the start of the transition: the first segment's end of slew.
  a.eval(a.law.accel_ticks * kTick + a.law.slew_ticks * kTick, q, qd, qdd);
  a.blend_out.eval(0, bq, bqd, bqdd);
  EXPECT_LT((q - bq).norm(), 1e-12);
  EXPECT_LT((qd - bqd).norm(), 1e-12);
  // At its end: the second segment's start of slew.
  b.eval(b.law.accel_ticks * kTick, q, qd, qdd);
  a.blend_out.eval(a.blend_ticks() * kTick, bq, bqd, bqdd);
  EXPECT_LT((q - bq).norm(), 1e-12);
  EXPECT_LT((qd - bqd).norm(), 1e-12);
  // Sampled: no jump anywhere.
  auto prev = p.sample(0);
  for (long k = 1; k <= p.end_tick(); ++k) {
    auto sp = p.sample(k);
    EXPECT_LT((sp.q - prev.q).cwiseAbs().maxCoeff(), 20 * kTick * 1.0001 + 1e-9) << k;
    prev = sp;
  }
  EXPECT_LT((p.sample(p.end_tick()).q - vec6(10, 50, 20, -10)).norm(), 1e-12);
}

TEST(Blend, QuinticTransitionIsContinuousInAccelerationToo) {
  test::GantryRobot robot;
  for (bool quintic : {false, true}) {
    plan::Planner p(robot, robot.home());
    plan::Modal m;
    m.continuous = true;
    m.quintic_blend = quintic;
    p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(40, 10, 0, 20))}, m));
    m.accel_profile = m.decel_profile = Profile::Square;   // a jump in acceleration at the slew
    p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(10, 50, 20, -10))}, m));
    const auto& a = p.segments()[0];
    const auto& b = p.segments()[1];
    ASSERT_GT(a.blend_ticks(), 0);
    EXPECT_EQ(a.blend_out.order, quintic ? 5 : 3);
    kin::Vec q, qd, qdd, bq, bqd, bqdd;
    a.eval((a.law.accel_ticks + a.law.slew_ticks) * kTick, q, qd, qdd);
    a.blend_out.eval(0, bq, bqd, bqdd);
    EXPECT_LT((q - bq).norm(), 1e-9);
    EXPECT_LT((qd - bqd).norm(), 1e-9);
    b.eval(b.law.accel_ticks * kTick, q, qd, qdd);
    a.blend_out.eval(a.blend_ticks() * kTick, bq, bqd, bqdd);
    EXPECT_LT((q - bq).norm(), 1e-9);
    EXPECT_LT((qd - bqd).norm(), 1e-9);
    // The acceleration of the second segment's slew is zero; only the quintic lands on it.
    if (quintic) EXPECT_LT(bqdd.norm(), 1e-9);
    else EXPECT_GT(bqdd.norm(), 1e-3);
    // Same timing either way.
    EXPECT_EQ(p.end_tick(), a.law.total_ticks() + b.law.total_ticks() - std::min(a.law.decel_ticks, b.law.accel_ticks));
  }
}

TEST(Blend, LatePlanningDegradesToPointToPoint) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  m.continuous = true;
  const auto& s1 = p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(40, 0, 0))}, m));
  const long late = s1.slew_end_tick() + 1;   // the arm is already decelerating
  const long s1_end = s1.end_tick();
  const auto& s2 = p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(40, 30, 0))}, m), late);
  EXPECT_EQ(p.segments()[0].blend_ticks(), 0);
  EXPECT_FALSE(s2.blended_in);
  EXPECT_EQ(s2.start_tick, s1_end);
}

TEST(Blend, WithoutContinuousPathTheArmStopsBetweenSegments) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(40, 0, 0))}, m));
  p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(0, 0, 0))}, m));
  const auto& a = p.segments()[0];
  EXPECT_EQ(a.blend_ticks(), 0);
  auto sp = p.sample(a.end_tick());
  EXPECT_EQ(sp.qd.norm(), 0.0);
  EXPECT_DOUBLE_EQ(sp.q[0], 40);
}

TEST(CartesianPath, LineKeepsTheTcpOnTheLine) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  const auto& s = p.append(cmd(plan::MotionKind::Line, {pose(30, 40, 10, 0, 0, 45)}, m));
  ASSERT_GT(s.law.total_ticks(), 0);
  const Eigen::Vector3d a(0, 0, 0), b(30, 40, 10);
  for (long k = 0; k <= s.end_tick(); ++k) {
    auto sp = p.sample(k);
    const Eigen::Vector3d x = robot.forward(sp.q).translation();
    const double t = (x - a).dot(b - a) / (b - a).squaredNorm();
    EXPECT_LT((a + t * (b - a) - x).norm(), 1e-6) << k;
  }
  auto end = p.sample(s.end_tick());
  EXPECT_LT((robot.forward(end.q).translation() - b).norm(), 1e-9);
  EXPECT_NEAR(end.q[5], kin::deg2rad(45), 1e-9);
}

TEST(CartesianPath, ArcPassesThroughItsViaPoint) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  const auto& s = p.append(cmd(plan::MotionKind::Arc, {pose(20, 20, 0), pose(40, 0, 0)}, m));
  const Eigen::Vector3d c(20, 0, 0);   // circle through (0,0), (20,20), (40,0): centre (20,0), r 20
  double closest = 1e9;
  for (long k = 0; k <= s.end_tick(); ++k) {
    const Eigen::Vector3d x = robot.forward(p.sample(k).q).translation();
    EXPECT_NEAR((x - c).norm(), 20, 1e-4) << k;
    closest = std::min(closest, (x - Eigen::Vector3d(20, 20, 0)).norm());
  }
  EXPECT_LT(closest, 0.5);
}

TEST(CartesianPath, CollinearArcIsAnError) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  EXPECT_THROW(p.append(cmd(plan::MotionKind::Arc, {pose(10, 0, 0), pose(20, 0, 0)}, {})), plan::PlanError);
}

TEST(CartesianPath, SplinePassesThroughEveryPoint) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  const std::vector<Eigen::Vector3d> pts{{10, 5, 0}, {20, -5, 5}, {30, 0, 0}};
  const auto& s = p.append(cmd(plan::MotionKind::Spline, {pose(10, 5, 0), pose(20, -5, 5), pose(30, 0, 0)}, {}));
  for (const auto& want : pts) {
    double best = 1e9;
    // Finer than ticks: evaluate the segment directly.
    for (int i = 0; i <= 20000; ++i) {
      kin::Vec q, qd, qdd;
      s.eval(s.law.duration() * i / 20000.0, q, qd, qdd);
      best = std::min(best, (robot.forward(q).translation() - want).norm());
    }
    EXPECT_LT(best, 1e-3);
  }
}

TEST(CartesianPath, OrientationFollowsTheTwoRotationMethod) {
  // Approach vector turns about the common normal; the end orientation is reached exactly.
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  const auto& s = p.append(cmd(plan::MotionKind::Line, {pose(10, 0, 0, 30, 0, 60)}, {}));
  auto end = p.sample(s.end_tick());
  const Eigen::Matrix3d want = kin::rxyz(kin::deg2rad(30), 0, kin::deg2rad(60));
  EXPECT_LT((robot.forward(end.q).linear() - want).norm(), 1e-9);
}

namespace {
test::GantryRobot* boxed_gantry() {
  static test::GantryRobot* r = [] {
    kin::RobotInfo info = test::gantry_info();
    info.workspace = kin::Box{"workspace", Eigen::Vector3d(-50, -50, 0), Eigen::Vector3d(50, 50, 60)};
    info.obstacles.push_back(kin::Box{"pallet", Eigen::Vector3d(20, -10, 0), Eigen::Vector3d(40, 10, 15)});
    return new test::GantryRobot(std::move(info));
  }();
  return r;
}
}  // namespace

TEST(Workspace, AMotionLeavingTheWorkspaceIsRefusedWithWhereAndWhen) {
  auto& robot = *boxed_gantry();
  plan::Planner p(robot, vec6(0, 0, 30));
  auto c = cmd(plan::MotionKind::PointToPoint, {act(vec6(0, 0, 70))}, {});
  c.loc.line = 12;
  try {
    p.append(c);
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    const std::string w = e.what();
    EXPECT_EQ(e.loc.line, 12);
    EXPECT_NE(w.find("move: the TCP would leave the workspace: (0, 0, 60"), std::string::npos) << w;
    EXPECT_NE(w.find("z [0, 60]"), std::string::npos) << w;
    EXPECT_NE(w.find("% of the motion"), std::string::npos) << w;
  }
  EXPECT_TRUE(p.segments().empty());
  EXPECT_NO_THROW(p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(0, 0, 55))}, {})));
}

TEST(Workspace, ALineThroughAnObstacleIsRefused) {
  auto& robot = *boxed_gantry();
  plan::Planner p(robot, vec6(0, 0, 5));
  try {
    p.append(cmd(plan::MotionKind::Line, {pose(45, 0, 5)}, {}));
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_NE(std::string(e.what()).find("moves: the TCP would enter obstacle 'pallet' on the way to (2"), std::string::npos)
        << e.what();
  }
  // Over it is fine.
  EXPECT_NO_THROW(p.append(cmd(plan::MotionKind::Line, {pose(0, 0, 20)}, {})));
  EXPECT_NO_THROW(p.append(cmd(plan::MotionKind::Line, {pose(45, 0, 20)}, {})));
}

TEST(Workspace, EveryTickOfAnAcceptedMotionIsInside) {
  auto& robot = *boxed_gantry();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> X(-50, 50), Z(0, 60);
  plan::Planner p(robot, vec6(0, 0, 30));
  int accepted = 0, refused = 0;
  for (int i = 0; i < 200; ++i) {
    plan::Modal m;
    m.continuous = i % 2 == 0;
    try {
      p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(X(rng) * 1.2, X(rng) * 1.2, Z(rng) * 1.1))}, m));
      ++accepted;
    } catch (const plan::PlanError&) {
      ++refused;
    }
  }
  EXPECT_GT(accepted, 50);
  EXPECT_GT(refused, 10);
  for (long k = 0; k <= p.end_tick(); ++k) {
    const Eigen::Vector3d x = robot.forward(p.sample(k).q).translation();
    ASSERT_TRUE(robot.info().workspace->contains(x, 1e-9)) << "tick " << k;
    ASSERT_FALSE(robot.info().obstacles[0].contains(x)) << "tick " << k;
  }
}

TEST(CartesianPath, CurvedPathsKeepTheProgrammedSpeedAndAcceleration) {
  // A tight arc: in actuator space (the gantry's slides) the path curves hard, so q''·ṡ²
  // matters; every tick must still respect the programmed limits.
  test::GantryRobot robot;
  for (double r : {2.0, 0.5}) {
    plan::Planner p(robot, robot.home());
    plan::Modal m;
    m.speed = 0.8;
    m.acceleration = m.deceleration = 0.1;
    const auto& s = p.append(cmd(plan::MotionKind::Arc, {pose(r, r, 0), pose(2 * r, 0, 0)}, m));
    const auto& acts = robot.info().actuators;
    for (long k = 0; k <= s.end_tick(); ++k) {
      auto sp = p.sample(k);
      for (int i = 0; i < 6; ++i) {
        ASSERT_LE(std::abs(sp.qd[i]), m.speed * acts[i].vmax * (1 + 1e-6)) << "r " << r << " tick " << k;
        ASSERT_LE(std::abs(sp.qdd[i]), m.acceleration * acts[i].amax * (1 + 1e-6)) << "r " << r << " tick " << k;
      }
    }
  }
}

TEST(Workspace, AThinWallBetweenTwoTicksIsNotJumpedOver) {
  // A 0.01 in wall; at full speed the TCP covers 0.64 in a tick, so no sample lands in it.
  kin::RobotInfo info = test::gantry_info();
  info.obstacles.push_back(kin::Box{"wall", Eigen::Vector3d(10, -5, -5), Eigen::Vector3d(10.01, 5, 5)});
  test::GantryRobot robot(std::move(info));
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  m.speed = m.acceleration = m.deceleration = 1.0;
  try {
    p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(40, 0, 0))}, m));
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_NE(std::string(e.what()).find("enter obstacle 'wall'"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(0, 0, 10))}, m)));   // around it
}

TEST(Blend, QuinticTransitionStartsWithTheAccelerationOfTheSlewItLeaves) {
  // A square-wave deceleration jumps from 0 to −V/Td where the slew ends; the transition
  // replaces the deceleration, so it must start with the slew's acceleration (0), not the
  // deceleration's: C2 at both ends.
  test::GantryRobot robot;
  int checked = 0;
  for (double x : {40.0, 55.5, 61.25, 77.0}) {
    plan::Planner p(robot, robot.home());
    plan::Modal m;
    m.continuous = true;
    m.quintic_blend = true;
    m.accel_profile = m.decel_profile = Profile::Square;
    p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(x, 10, 0, 20))}, m));
    p.append(cmd(plan::MotionKind::PointToPoint, {act(vec6(10, 50, 20, -10))}, m));
    const auto& a = p.segments()[0];
    ASSERT_GT(a.blend_ticks(), 0);
    ASSERT_GT(a.law.slew_ticks, 0);
    kin::Vec q, qd, qdd;
    a.blend_out.eval(0, q, qd, qdd);
    EXPECT_LT(qdd.norm(), 1e-9) << x;
    ++checked;
  }
  EXPECT_EQ(checked, 4);
}

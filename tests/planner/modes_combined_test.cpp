// How the modes combine: `enable timeoptimal` with a combined Cartesian-joint path (the paper's
// law kept) and with a Cartesian corner blend (made where the limits leave it room, the TCP a
// cubic, every set point within the limits; not made where they do not); a Cartesian corner
// blend inside a blend zone; `linearspeed` on a combined path.
#include <gtest/gtest.h>

#include <cmath>

#include "gantry_robot.hpp"
#include "path.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

struct Listing2 {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  kin::Vec E = kin::Vec(10), Fj = kin::Vec(10);
  kin::Pose G = kin::Pose::Identity();
  Listing2() {
    E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
    Fj << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
    G.linear() = kin::rxyz(kin::deg2rad(-10), kin::deg2rad(-10), kin::deg2rad(62.6));
    G.translation() << 125, -2, 10;
  }
  plan::MotionCommand line(const kin::Position& p, const plan::Modal& m, int line_no) const {
    plan::MotionCommand c;
    c.kind = plan::MotionKind::Line;
    c.points = {p};
    c.modal = m;
    c.loc.line = line_no;
    return c;
  }
  // E -> F -> G as two lines from E, on a Planner.
  void corner(plan::Planner& p, const plan::Modal& m) const {
    p.append(line(kin::Position::joint(Fj), m, 2));
    p.append(line(kin::Position::trans(G), m, 3));
  }
  Eigen::Vector3d tcp(const kin::Vec& q, kin::Vec& phi) const {
    kin::Vec out;
    EXPECT_TRUE(robot->direct(q, out, phi.size() ? &phi : nullptr));
    phi = out;
    return robot->forward(phi).translation();
  }
};

kin::Pose pose(double a, double b, double c, double x, double y, double z) {
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(a), kin::deg2rad(b), kin::deg2rad(c));
  T.translation() << x, y, z;
  return T;
}

Eigen::Vector3d tcp_of(const kin::Robot& robot, const kin::Vec& q, kin::Vec& phi) {
  kin::Vec out;
  EXPECT_TRUE(robot.direct(q, out, phi.size() ? &phi : nullptr));
  phi = out;
  return robot.forward(phi).translation();
}

// Every set point of the timeline, ticks 0..end, against the absolute limits (the arm at rest
// before tick 0), as a controller would send them.
void expect_timeline_within_limits(const kin::Robot& robot, const plan::Planner& p) {
  const plan::Limits limits(robot);
  plan::Limits::Probe probe = plan::Limits::Probe::after(kin::Vec::Zero(robot.num_actuators()));
  for (long k = 0; k <= p.end_tick(); ++k) {
    const plan::Setpoint sp = p.sample(k);
    const auto v = limits.check(sp.q, sp.qd, sp.qdd, probe);
    ASSERT_FALSE(v) << "tick " << k << ": " << limits.describe(*v);
  }
}

// Largest distance of the samples y_k (at τ_k) from the least-squares cubic in τ through them.
double cubic_residual(const std::vector<double>& tau, const std::vector<Eigen::Vector3d>& y) {
  Eigen::MatrixXd A(tau.size(), 4), Y(tau.size(), 3);
  for (std::size_t k = 0; k < tau.size(); ++k) {
    const double u = tau[k] / tau.back();
    A.row(k) << 1, u, u * u, u * u * u;
    Y.row(k) = y[k].transpose();
  }
  const Eigen::MatrixXd C = A.colPivHouseholderQr().solve(Y);
  return (A * C - Y).rowwise().norm().maxCoeff();
}

}  // namespace

// timeoptimal on a combined Cartesian-joint line keeps the paper's law (its nodes sit at that
// law's ticks): the same ticks as without timeoptimal and no optimal timing, while the plain
// line beside it is time-optimal and faster.
TEST(ModesCombined, TimeOptimalKeepsThePapersLawOnACartesianJointPath) {
  const Listing2 L;
  kin::Vec qF;
  ASSERT_TRUE(L.robot->indirect(L.Fj, qF));
  plan::Modal m = plan::Modal::defaults(L.robot->info());
  m.cartesian_joint = true;
  const plan::Segment paper = plan::plan(*L.robot, L.line(kin::Position::trans(L.G), m, 3), qF);
  m.time_optimal = true;
  const plan::Segment combined = plan::plan(*L.robot, L.line(kin::Position::trans(L.G), m, 3), qF);
  EXPECT_FALSE(combined.optimal);
  EXPECT_TRUE(combined.path && !combined.path->node_s.empty());   // nodes at the ticks
  EXPECT_EQ(combined.law.accel_ticks, paper.law.accel_ticks);
  EXPECT_EQ(combined.law.slew_ticks, paper.law.slew_ticks);
  EXPECT_EQ(combined.law.decel_ticks, paper.law.decel_ticks);
  m.cartesian_joint = false;
  const plan::Segment plain = plan::plan(*L.robot, L.line(kin::Position::trans(L.G), m, 3), qF);
  EXPECT_TRUE(plain.optimal);
  EXPECT_LT(plain.law.total_ticks(), paper.law.total_ticks());
}

// timeoptimal with cartesianblend. On the gantry, with acceleration and deceleration at half
// their limits, the corner between two time-optimal lines is blended in Cartesian space (the
// TCP a cubic in time at every tick of the transition) and every set point of the timeline is
// within the absolute limits. At Listing 2's corner F with the full fractions, the
// time-optimal paths leave only a short window at full deceleration, and the Cartesian
// transition over it would break an acceleration limit: it is not made (the arm stops at the
// corner, the rule for any transition that fails its checks), while an actuator-space blend
// fits.
TEST(ModesCombined, CartesianBlendBetweenTimeOptimalPaths) {
  {
    test::GantryRobot robot;
    plan::Planner p(robot, robot.home());
    plan::Modal m;
    m.continuous = m.cartesian_blend = m.time_optimal = true;
    m.acceleration = m.deceleration = 0.5;
    plan::MotionCommand c;
    c.kind = plan::MotionKind::Line;
    c.modal = m;
    c.points = {kin::Position::trans(pose(0, 0, 30, 40, 0, 0))};
    p.append(c);
    c.points = {kin::Position::trans(pose(20, 0, 60, 40, 40, 10))};
    p.append(c);
    const plan::Segment& s = p.segments()[0];
    ASSERT_TRUE(s.optimal);
    ASSERT_TRUE(p.segments()[1].optimal);
    ASSERT_GT(s.blend_ticks(), 1);
    ASSERT_TRUE(s.blend_out.table);
    EXPECT_TRUE(p.segments()[1].blended_in);
    std::vector<double> tau;
    std::vector<Eigen::Vector3d> x;
    kin::Vec phi;
    for (int k = 0; k <= s.blend_ticks(); ++k) {
      tau.push_back(k * robot.info().timing.tick_ms / 1000.0);
      x.push_back(tcp_of(robot, p.sample(s.blend_out.start_tick + k).q, phi));
    }
    EXPECT_LT(cubic_residual(tau, x), 1e-9);
    expect_timeline_within_limits(robot, p);
  }
  const Listing2 L;
  for (bool cb : {false, true}) {
    plan::Planner p(*L.robot, L.E);
    plan::Modal m = plan::Modal::defaults(L.robot->info());
    m.continuous = m.time_optimal = true;
    m.cartesian_blend = cb;
    L.corner(p, m);
    ASSERT_TRUE(p.segments()[0].optimal);
    if (cb) {
      EXPECT_EQ(p.segments()[0].blend_ticks(), 0);
      EXPECT_EQ(p.segments()[1].start_tick, p.segments()[0].end_tick());
    } else {
      EXPECT_GT(p.segments()[0].blend_ticks(), 0);
    }
    expect_timeline_within_limits(*L.robot, p);
  }
}

// cartesianblend inside a blend zone at Listing 2's corner F: the Cartesian transition starts
// and ends within the zone, every tick of it keeps the TCP within the zone of the corner, the
// TCP is still a cubic in time, and the corner is cut less than without the zone.
TEST(ModesCombined, CartesianBlendWithinABlendZone) {
  const Listing2 L;
  const Eigen::Vector3d corner = L.robot->forward(L.Fj).translation();
  double closest[2];
  for (bool zoned : {false, true}) {
    plan::Planner p(*L.robot, L.E);
    plan::Modal m = plan::Modal::defaults(L.robot->info());
    m.continuous = m.cartesian_blend = true;
    if (zoned) m.blend_zone = 1.0;
    L.corner(p, m);
    const plan::Segment& s = p.segments()[0];
    ASSERT_GT(s.blend_ticks(), 1) << zoned;
    ASSERT_TRUE(s.blend_out.table) << zoned;
    std::vector<double> tau;
    std::vector<Eigen::Vector3d> x;
    kin::Vec phi;
    closest[zoned] = 1e9;
    for (int k = 0; k <= s.blend_ticks(); ++k) {
      tau.push_back(k * 0.032);
      x.push_back(L.tcp(p.sample(s.blend_out.start_tick + k).q, phi));
      closest[zoned] = std::min(closest[zoned], (x.back() - corner).norm());
      if (zoned) {
        EXPECT_LE((x.back() - corner).norm(), 1.0 * (1 + 1e-9) + 1e-9) << "tick " << k;
      }
    }
    EXPECT_LT(cubic_residual(tau, x), 1e-9) << zoned;
    if (zoned) {
      EXPECT_LT(s.blend_ticks(), 50);   // the zone's window is shorter than max(Nd₁, Na₂)
      EXPECT_LT(p.segments()[1].blend_in_at, p.segments()[1].law.accel_ticks);
    }
    expect_timeline_within_limits(*L.robot, p);
  }
  EXPECT_LT(closest[1], closest[0]);
}

// linearspeed on a combined Cartesian-joint line: the TCP's speed between ticks stays within
// 1 % of the limit and reaches it.
TEST(ModesCombined, LinearSpeedOnACartesianJointLine) {
  const Listing2 L;
  kin::Vec qF;
  ASSERT_TRUE(L.robot->indirect(L.Fj, qF));
  plan::Modal m = plan::Modal::defaults(L.robot->info());
  m.cartesian_joint = true;
  m.linear_speed = 2.0;   // in/s
  const kin::Pose start = L.robot->forward(L.Fj);
  const plan::Segment seg =
      plan::plan(*L.robot, L.line(kin::Position::trans(Eigen::Translation3d(0, 10, 0) * start), m, 3), qF);
  double top = 0;
  kin::Vec q, qd, qdd, phi;
  seg.eval(0, q, qd, qdd);
  Eigen::Vector3d prev = L.tcp(q, phi);
  for (int k = 1; k <= seg.law.total_ticks(); ++k) {
    seg.eval(k * 0.032, q, qd, qdd);
    const Eigen::Vector3d x = L.tcp(q, phi);
    top = std::max(top, (x - prev).norm() / 0.032);
    prev = x;
  }
  EXPECT_LE(top, 2.0 * 1.01);
  EXPECT_GE(top, 2.0 * 0.99);
}

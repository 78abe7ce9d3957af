// Listing 2 (§7.2): move E (actuator space), moves F (joint space), moves G (Cartesian),
// with and without enable continuouspath. The TCP follows the straight lines, each segment
// ends on its target, every limit holds.
//
// Golden ticks (the project's regression numbers: the paper prints no tick counts for Listing
// 2 and leaves its start D open; here D is the calibrated home and the constants are those of
// examples/robots/upsarm.toml — docs/planner.md says which numbers follow from what):
//   D -> E (move, half-sine):  accel 50, slew 115, decel 50
//   E -> F (moves):            accel 50, slew 541, decel 50
//   F -> G (moves):            accel 25, slew 233, decel 25          total 1139 ticks
//   with enable continuouspath: blends of max(50, 50) = 50 and max(50, 25) = 50 ticks,
//   1139 − min(50, 50) − min(50, 25) = 1064 ticks.
#include <gtest/gtest.h>

#include <cmath>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

struct Listing2 {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  rt::IdealDriver driver{robot->num_actuators()};
  rt::Controller ctl{*robot, driver};
  std::vector<rt::Command> ticks;
  kin::Vec E = kin::Vec(10), F = kin::Vec(10);
  kin::Pose G = kin::Pose::Identity();

  Listing2() {
    E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
    F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
    G.linear() = kin::rxyz(kin::deg2rad(-10), kin::deg2rad(-10), kin::deg2rad(62.6));
    G.translation() << 125, -2, 10;
    ctl.on_tick([this](const rt::Command& c, const kin::Vec&) { ticks.push_back(c); });
  }
  void run(bool continuous) {
    plan::Modal m = plan::Modal::defaults(robot->info());
    m.continuous = continuous;
    run(m);
  }
  void run(const plan::Modal& m) {
    plan::MotionCommand c;
    c.modal = m;
    c.loc.line = 7;
    c.points = {kin::Position::actuator(E)};
    ctl.submit(c);   // move E
    c.kind = plan::MotionKind::Line;
    c.loc.line = 8;
    c.points = {kin::Position::joint(F)};
    ctl.submit(c);   // moves F
    c.loc.line = 9;
    c.points = {kin::Position::trans(G)};
    ctl.submit(c);   // moves G
    ctl.sync();
  }
  kin::Pose pose_at(const kin::Vec& q) const {
    kin::Pose T;
    EXPECT_TRUE(robot->to_pose(kin::Position::actuator(q), T));
    return T;
  }
};

double distance_to_segment(const Eigen::Vector3d& x, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double t = std::clamp((x - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
  return (a + t * (b - a) - x).norm();
}

}  // namespace

TEST(Listing2, PointToPointThenTwoStraightLines) {
  Listing2 l;
  ASSERT_NO_THROW(l.run(false));
  const auto& r = l.ctl.report();
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0].command, "move");
  EXPECT_EQ(r[1].command, "moves");
  EXPECT_EQ(r[2].command, "moves");
  for (const auto& s : r) EXPECT_EQ(s.blend_ticks, 0);
  const Eigen::Vector3d pE = l.pose_at(l.E).translation(), pF(110, -15.9, 0), pG = l.G.translation();
  // Each segment ends on its target.
  EXPECT_LT((l.ticks[r[0].end_tick].q - l.E).norm(), 1e-12);
  kin::Vec qF;
  ASSERT_TRUE(l.robot->indirect(l.F, qF));
  EXPECT_LT((l.ticks[r[1].end_tick].q - qF).cwiseAbs().maxCoeff(), 1e-6);
  const kin::Pose end = l.pose_at(l.ticks.back().q);
  EXPECT_LT((end.translation() - pG).norm(), 1e-6);
  EXPECT_LT((end.linear() - l.G.linear()).norm(), 1e-6);
  // On the lines in between (E -> F starts with φ7 = 1.2° faded to 0: a few thousandths).
  for (long k = r[1].start_tick; k <= r[1].end_tick; ++k)
    ASSERT_LT(distance_to_segment(l.pose_at(l.ticks[k].q).translation(), pE, pF), 0.01) << "tick " << k;
  for (long k = r[2].start_tick; k <= r[2].end_tick; ++k)
    ASSERT_LT(distance_to_segment(l.pose_at(l.ticks[k].q).translation(), pF, pG), 1e-4) << "tick " << k;
}

TEST(Listing2, GoldenTicks) {
  struct Row {
    int accel, slew, decel, blend;
    long start;
  };
  for (bool cp : {false, true}) {
    Listing2 l;
    l.run(cp);
    const auto& r = l.ctl.report();
    ASSERT_EQ(r.size(), 3u);
    const Row want[2][3] = {{{50, 115, 50, 0, 0}, {50, 541, 50, 0, 215}, {25, 233, 25, 0, 856}},
                            {{50, 115, 50, 50, 0}, {50, 541, 50, 50, 165}, {25, 233, 25, 0, 781}}};
    for (int i = 0; i < 3; ++i) {
      SCOPED_TRACE("segment " + std::to_string(i + 1) + (cp ? ", continuous path" : ""));
      EXPECT_EQ(r[i].accel_ticks, want[cp][i].accel);
      EXPECT_EQ(r[i].slew_ticks, want[cp][i].slew);
      EXPECT_EQ(r[i].decel_ticks, want[cp][i].decel);
      EXPECT_EQ(r[i].blend_ticks, want[cp][i].blend);
      EXPECT_EQ(r[i].start_tick, want[cp][i].start);
    }
    EXPECT_EQ(l.ctl.end_tick(), cp ? 1064 : 1139);
  }
}

TEST(Listing2, ContinuousPathBlendsEveryCornerAndIsShorter) {
  Listing2 a, b;
  a.run(false);
  b.run(true);
  const auto& r = b.ctl.report();
  ASSERT_EQ(r.size(), 3u);
  EXPECT_GT(r[0].blend_ticks, 0);   // D-E point-to-point into the line E-F
  EXPECT_GT(r[1].blend_ticks, 0);   // the line E-F into the line F-G
  EXPECT_LT(b.ctl.end_tick(), a.ctl.end_tick());
  EXPECT_EQ(a.ctl.end_tick() - b.ctl.end_tick(),
            std::min(a.ctl.report()[0].decel_ticks, a.ctl.report()[1].accel_ticks) +
                std::min(a.ctl.report()[1].decel_ticks, a.ctl.report()[2].accel_ticks));
  const kin::Pose end = b.pose_at(b.ticks.back().q);
  EXPECT_LT((end.translation() - b.G.translation()).norm(), 1e-6);
}

TEST(Listing2, EveryTickIsWithinTheActuatorLimits) {
  for (bool cp : {false, true}) {
    Listing2 l;
    l.run(cp);
    const auto& acts = l.robot->info().actuators;
    for (const auto& c : l.ticks)
      for (int i = 0; i < 10; ++i) {
        ASSERT_GE(c.q[i], acts[i].min - 1e-9) << c.tick;
        ASSERT_LE(c.q[i], acts[i].max + 1e-9) << c.tick;
        ASSERT_LE(std::abs(c.qd[i]), acts[i].vmax * (1 + 1e-6)) << c.tick << " actuator " << i + 1;
        ASSERT_LE(std::abs(c.qdd[i]), std::max(acts[i].amax, acts[i].dmax) * (1 + 1e-6)) << c.tick << " actuator " << i + 1;
      }
  }
}

TEST(Listing2, ALineThatLeavesTheWorkspaceIsRefusedBeforeMotion) {
  Listing2 l;
  plan::Modal m = plan::Modal::defaults(l.robot->info());
  plan::MotionCommand c;
  c.modal = m;
  c.points = {kin::Position::actuator(l.E)};
  l.ctl.submit(c);
  kin::Pose far = l.G;
  far.translation() << 400, 0, 10;   // beyond any reach
  c.kind = plan::MotionKind::Line;
  c.loc.line = 3;
  c.points = {kin::Position::trans(far)};
  try {
    l.ctl.submit(c);
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.loc.line, 3);
    EXPECT_NE(std::string(e.what()).find("moves"), std::string::npos) << e.what();
  }
  EXPECT_EQ(l.ctl.report().size(), 1u);
}

// The controller blends as the planner's Timeline does (one rule, plan::blend_into): with
// cartesianblend, a blend zone and both, every set point it sends is the Timeline's to 1e-12,
// the corners' transitions included (Cartesian ones where the mode asks for them).
TEST(Listing2, TheControllerBlendsAsThePlannersTimeline) {
  for (int variant = 0; variant < 3; ++variant) {
    SCOPED_TRACE(variant == 0 ? "cartesianblend" : variant == 1 ? "blendzone 1" : "cartesianblend, blendzone 1");
    Listing2 l;
    plan::Modal m = plan::Modal::defaults(l.robot->info());
    m.continuous = true;
    m.cartesian_blend = variant != 1;
    if (variant > 0) m.blend_zone = 1.0;
    l.run(m);
    plan::Planner p(*l.robot, l.robot->home());
    plan::MotionCommand c;
    c.modal = m;
    c.points = {kin::Position::actuator(l.E)};
    p.append(c);
    c.kind = plan::MotionKind::Line;
    c.points = {kin::Position::joint(l.F)};
    p.append(c);
    c.points = {kin::Position::trans(l.G)};
    p.append(c);
    ASSERT_EQ(l.ctl.end_tick(), p.end_tick());
    const auto& r = l.ctl.report();
    ASSERT_EQ(r.size(), 3u);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(r[i].blend_ticks, p.segments()[i].blend_ticks()) << "segment " << i + 1;
    EXPECT_EQ(p.segments()[1].blend_out.table != nullptr, m.cartesian_blend);
    ASSERT_GE(static_cast<long>(l.ticks.size()), p.end_tick() + 1);
    for (long k = 0; k <= p.end_tick(); ++k)
      ASSERT_LT((l.ticks[k].q - p.sample(k).q).cwiseAbs().maxCoeff(), 1e-12) << "tick " << k;
  }
}

// The moving carriage (Eq. 23's b_z as an axis, planner/src/carriage.cpp): `carriage Z`
// segments timed by §4.1 and checked at every tick, the arm at rest; world-frame targets that
// stay where they are in the trailer when the carriage rises; base-frame targets by default.
#include <gtest/gtest.h>

#include <cmath>

#include "gantry_robot.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

plan::MotionCommand carriage(double z, int line = 3) {
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Carriage;
  c.carriage = z;
  c.loc.line = line;
  return c;
}

plan::MotionCommand move_to(const kin::Pose& T, bool world, int line = 4) {
  plan::MotionCommand c;
  c.points = {kin::Position::trans(T)};
  c.modal.world_frame = world;
  c.loc.line = line;
  return c;
}

kin::Pose F_pose() {   // Listing 2's F, trans(rxyz(0, 0, 77.6), vect(110, -15.9, 0))
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(0, 0, kin::deg2rad(77.6));
  T.translation() << 110, -15.9, 0;
  return T;
}

std::string error_of(const kin::Robot& robot, const plan::MotionCommand& c, const kin::Vec& from, double at) {
  try {
    kin::Data data(robot);
    plan::plan(robot, data, c, from, at);
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.loc.line, c.loc.line);
    return e.what();
  }
  return "";
}

}  // namespace

// 24 in at the default 20 %: v = 0.4 in/s, a = d = 0.4 in/s², half-sine ramps of (π/2)·1 s =
// 49.09 → 50 ticks, a slew of 24/0.4 − π/2 = 58.43 s → 1826 ticks; the arm at rest throughout,
// the carriage on the law and exactly on its target at the end.
TEST(Carriage, TimedByThePointToPointLawWithTheArmAtRest) {
  auto robot = kin::default_robot();
  ASSERT_TRUE(robot->info().carriage);
  plan::Planner p(*robot, robot->home());
  const plan::Segment& s = p.append(carriage(24));
  EXPECT_EQ(s.kind, plan::MotionKind::Carriage);
  EXPECT_EQ(s.law.accel_ticks, 50);
  EXPECT_EQ(s.law.slew_ticks, 1826);
  EXPECT_EQ(s.law.decel_ticks, 50);
  EXPECT_EQ(p.timeline().end_carriage(), 24.0);
  double prev = 0;
  for (long k = 0; k <= p.end_tick(); ++k) {
    const plan::Setpoint sp = p.sample(k);
    EXPECT_EQ(sp.q, robot->home());
    EXPECT_EQ(sp.qd.cwiseAbs().maxCoeff(), 0.0);
    EXPECT_GE(sp.carriage, prev);
    EXPECT_LE(std::abs(sp.carriage_v), 0.4 * (1 + 1e-12));
    prev = sp.carriage;
  }
  EXPECT_EQ(p.sample(p.end_tick()).carriage, 24.0);
  EXPECT_EQ(p.sample(p.end_tick() + 100).carriage, 24.0);
}

// A world pose stays where it is in the trailer: after the carriage rises 20 in, the arm
// reaches the same world point 20 in lower in its own frame. A base-frame pose (the default)
// rides with the carriage: the same actuator values, the TCP 20 in higher in the world.
TEST(Carriage, AWorldPoseStaysPutWhenTheCarriageRises) {
  auto robot = kin::default_robot();
  kin::Pose W = F_pose();
  W.translation().z() = 30;   // world z 30 in
  plan::Planner p(*robot, robot->home());
  const kin::Vec q_low = p.append(move_to(W, true)).q1;
  p.append(carriage(20));
  const kin::Vec q_high = p.append(move_to(W, true)).q1;
  auto world_tcp = [&](const kin::Vec& q, double c) {
    kin::Pose T;
    EXPECT_TRUE(robot->to_pose(kin::Position::actuator(q), T));
    return Eigen::Vector3d(T.translation() + Eigen::Vector3d(0, 0, c));
  };
  EXPECT_LT((world_tcp(q_low, 0) - W.translation()).norm(), 1e-9);
  EXPECT_LT((world_tcp(q_high, 20) - W.translation()).norm(), 1e-9);
  EXPECT_NEAR(q_high[1], q_low[1] - 20, 1e-9);   // joint 1, the vertical slide, 20 in lower
  // The base frame: the same target gives the same actuator values whatever the carriage does.
  const kin::Vec q_base = p.append(move_to(W, false)).q1;
  EXPECT_LT((q_base - q_low).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((world_tcp(q_base, 20) - W.translation() - Eigen::Vector3d(0, 0, 20)).norm(), 1e-9);
}

TEST(Carriage, EveryLimitIsCheckedBeforeItMoves) {
  auto robot = kin::default_robot();
  const kin::Vec home = robot->home();
  std::string e = error_of(*robot, carriage(60), home, 0);
  EXPECT_NE(e.find("target beyond the limit of the carriage: 60 in is outside [0 in, 48 in]"), std::string::npos) << e;
  EXPECT_NE(error_of(*robot, carriage(-1), home, 0).find("outside [0 in, 48 in]"), std::string::npos);
  // The TCP rises with the carriage: F at base z 0 is fine up to the workspace's top (86 in);
  // an arm at base z 50 leaves it when the carriage passes 36 in.
  kin::Pose high = F_pose();
  high.translation().z() = 50;
  plan::Planner p(*robot, home);
  p.append(move_to(high, false));
  e = error_of(*robot, carriage(40), p.end_q(), 0);
  EXPECT_NE(e.find("carriage: the TCP would leave the workspace"), std::string::npos) << e;
  EXPECT_NE(e.find("(the TCP rises with the carriage)"), std::string::npos) << e;
  EXPECT_EQ(error_of(*robot, carriage(35), p.end_q(), 0), "");
  // A robot without a carriage.
  test::GantryRobot gantry;
  e = error_of(gantry, carriage(1), gantry.home(), 0);
  EXPECT_NE(e.find("the robot has no carriage"), std::string::npos) << e;
}

// The arm is at rest while the carriage moves: no blend into or out of a carriage move, even
// with continuouspath; a segment planned with the carriage elsewhere is refused by the timeline.
TEST(Carriage, NeverBlendsAndTheTimelineKnowsWhereItIs) {
  kin::RobotInfo info = test::gantry_info();
  info.carriage = kin::CarriageSpec{0, 30, 2, 4, 4, 0};
  test::GantryRobot lift(info);
  plan::Planner p(lift, lift.home());
  plan::MotionCommand m;
  m.modal.continuous = true;
  kin::Vec q = lift.home();
  q[0] = 30;
  m.points = {kin::Position::actuator(q)};
  p.append(m);
  plan::MotionCommand c = carriage(10);
  c.modal.continuous = true;
  p.append(c);
  q[0] = 0;
  m.points = {kin::Position::actuator(q)};
  p.append(m);
  const auto& s = p.segments();
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].blend_ticks(), 0);
  EXPECT_EQ(s[1].blend_ticks(), 0);
  EXPECT_EQ(s[1].start_tick, s[0].end_tick());
  EXPECT_EQ(s[2].start_tick, s[1].end_tick());
  EXPECT_EQ(s[2].c0, 10.0);
  EXPECT_EQ(p.sample(s[0].end_tick() - 1).carriage, 0.0);
  EXPECT_EQ(p.sample(s[2].start_tick + 1).carriage, 10.0);
  // Planned from the carriage's home although the timeline has it at 10: refused.
  const plan::Segment stale = plan::plan(lift, m, p.end_q());
  EXPECT_THROW(p.attach(stale, 0), plan::PlanError);
  // rest_at keeps where the carriage is unless told otherwise.
  p.timeline().rest_at(p.end_q(), p.end_tick());
  EXPECT_EQ(p.timeline().end_carriage(), 10.0);
  p.timeline().rest_at(p.end_q(), p.end_tick(), 5.0);
  EXPECT_EQ(p.timeline().end_carriage(), 5.0);
}

TEST(Carriage, DescriptionKeysAreCheckedByName) {
  const std::string base(kin::default_robot_toml());
  auto with = [&](const std::string& table) {
    std::string t = base;
    const auto at = t.find("[carriage]");
    const auto end = t.find("\n\n", at);
    t.replace(at, end - at, table);
    return t;
  };
  auto error = [&](const std::string& table) {
    try {
      kin::parse_robot(with(table), "upsarm.toml");
    } catch (const kin::DescriptionError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error("[carriage]\nmin = 0.0\nmax = 48.0\nvmax = -1.0\namax = 2.0\ndmax = 2.0").find("carriage.vmax: expected a positive number"),
            std::string::npos);
  EXPECT_NE(error("[carriage]\nmin = 0.0\nmax = 48.0\nvmax = 1.0\namax = 2.0\ndmax = 2.0\nhome = 50.0").find("carriage.home"),
            std::string::npos);
  EXPECT_NE(error("[carriage]\nmin = 10.0\nmax = 5.0\nvmax = 1.0\namax = 2.0\ndmax = 2.0").find("carriage.max"), std::string::npos);
  EXPECT_NE(error("[carriage]\nmin = 0.0\nmax = 48.0\nvmax = 1.0\namax = 2.0\ndmax = 2.0\nspeed = 3.0").find("carriage"),
            std::string::npos);
  EXPECT_NE(error("[carriage]\nmin = 0.0\nmax = 48.0\namax = 2.0\ndmax = 2.0").find("carriage.vmax"), std::string::npos);
  EXPECT_EQ(error("[carriage]\nmin = 0.0\nmax = 48.0\nvmax = 1.0\namax = 2.0\ndmax = 2.0"), "");
}

// The controller's check of a carriage set point (Limits::check_carriage): the actuator's rules
// for one more axis with the [carriage]'s limits, each violation worded as the carriage's.
TEST(Carriage, EveryCarriageSetPointIsCheckedByTheActuatorsRules) {
  auto robot = kin::default_robot();
  const plan::Limits limits(*robot);
  const double T = robot->info().timing.tick_ms / 1000.0;
  auto walk = [&](double c0, double v0) {
    plan::Limits::Probe p;
    p.has_carriage = true;
    p.carriage_prev = c0;
    p.carriage_v_prev = v0;
    return p;
  };
  auto kind_of = [&](double c, double v, double a, plan::Limits::Probe p) {
    const auto viol = limits.check_carriage(c, v, a, p);
    EXPECT_EQ(p.carriage, c);   // the arm's check of the same set point puts the TCP there
    if (viol) {
      EXPECT_TRUE(viol->carriage);
      EXPECT_NE(limits.describe(*viol).find("the carriage"), std::string::npos) << limits.describe(*viol);
    }
    return viol ? static_cast<int>(viol->kind) : -1;
  };
  using K = plan::Violation::Kind;
  // Within: 1 in/s, steady; a step of 2 in/s² · T from it.
  EXPECT_EQ(kind_of(10 + T, 1, 0, walk(10, 1)), -1);
  EXPECT_EQ(kind_of(10 + T * (1 + 1 + 2 * T) / 2, 1 + 2 * T, 2, walk(10, 1)), -1);
  EXPECT_EQ(kind_of(48.5, 0, 0, walk(48.5, 0)), static_cast<int>(K::Position));
  EXPECT_EQ(kind_of(-1e-12, 0, 0, walk(0, 0)), static_cast<int>(K::Position));
  EXPECT_EQ(kind_of(10 + 2.1 * T, 2.1, 0, walk(10, 2.1)), static_cast<int>(K::Velocity));
  EXPECT_EQ(kind_of(10 + T, 1, 2.5, walk(10, 1)), static_cast<int>(K::Acceleration));
  EXPECT_EQ(kind_of(10 + T, 1, -2.5, walk(10, 1)), static_cast<int>(K::Deceleration));
  EXPECT_EQ(kind_of(10 + T * 0.45, 0.5, 0, walk(10, 0.4)), static_cast<int>(K::VelocityStep));   // 3.1 in/s² of step
  EXPECT_EQ(kind_of(10 + T * 0.6, 0, 0, walk(10, 0)), static_cast<int>(K::PositionStep));      // a jump at rest
  plan::Limits::Probe p = walk(10, 1);
  const auto v = limits.check_carriage(10 + T, 1.0 + 0.1, 0, p);   // 3.125 in/s² of step
  ASSERT_TRUE(v);
  EXPECT_NE(limits.describe(*v).find("the carriage's velocity would change between two ticks"), std::string::npos)
      << limits.describe(*v);
  // A robot without a carriage: it stands at 0.
  test::GantryRobot gantry;
  const plan::Limits g(gantry);
  plan::Limits::Probe q;
  EXPECT_FALSE(g.check_carriage(0, 0, 0, q));
  const auto off = g.check_carriage(1, 0, 0, q);
  ASSERT_TRUE(off);
  EXPECT_NE(g.describe(*off).find("the robot has no [carriage]"), std::string::npos) << g.describe(*off);
}

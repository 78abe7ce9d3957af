// plan() and Timeline: pure planning, attaching (and refusing a stale segment), sampling at
// integer and fractional ticks, ending at rest after a stop, a blend refused for a limit, and
// a set point beyond a joint limit in the middle of a motion reported with where and when.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "gantry_robot.hpp"
#include "oracle.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

constexpr double kTick = 0.032;

const kin::Robot& upsarm() {
  static auto r = kin::default_robot();
  return *r;
}

kin::Vec E() {
  kin::Vec q(10);
  q << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
  return q;
}
kin::Vec F_joints() {
  kin::Vec phi(10);
  phi << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
  return phi;
}

plan::MotionCommand move(const kin::Position& p, plan::Modal m, plan::MotionKind k = plan::MotionKind::PointToPoint, int line = 1) {
  plan::MotionCommand c;
  c.kind = k;
  c.points = {p};
  c.modal = m;
  c.loc.line = line;
  return c;
}
plan::MotionCommand single(int axis, double value, plan::Modal m, int line = 1) {
  plan::MotionCommand c;
  c.single = plan::SingleAxis{kin::Space::Actuator, axis, value};
  c.modal = m;
  c.loc.line = line;
  return c;
}

bool same_samples(const plan::Segment& a, const plan::Segment& b) {
  if (a.law.accel_ticks != b.law.accel_ticks || a.law.slew_ticks != b.law.slew_ticks ||
      a.law.decel_ticks != b.law.decel_ticks || a.q1 != b.q1)
    return false;
  kin::Vec q, qd, qdd, r, rd, rdd;
  for (int k = 0; k <= a.law.total_ticks(); ++k) {
    a.eval(k * kTick, q, qd, qdd);
    b.eval(k * kTick, r, rd, rdd);
    if (q != r || qd != rd || qdd != rdd) return false;
  }
  return true;
}

}  // namespace

TEST(Plan, IsPure) {
  const kin::Robot& robot = upsarm();
  const plan::Modal m = plan::Modal::defaults(robot.info());
  const plan::Segment a = plan::plan(robot, move(kin::Position::actuator(E()), m), robot.home());
  const plan::Segment b = plan::plan(robot, move(kin::Position::actuator(E()), m), robot.home());
  EXPECT_TRUE(same_samples(a, b));
  EXPECT_EQ(a.index, 0);
  EXPECT_EQ(a.start_tick, 0);
  const auto line = move(kin::Position::joint(F_joints()), m, plan::MotionKind::Line);
  const plan::Segment c = plan::plan(robot, line, E());
  const plan::Segment d = plan::plan(robot, line, E());
  EXPECT_TRUE(same_samples(c, d));
  EXPECT_GT(c.law.total_ticks(), 0);
  // A timeline attaching them does not change what was planned.
  plan::Timeline tl(robot, robot.home());
  const plan::Segment& s = tl.attach(a, 0);
  EXPECT_EQ(s.index, 1);
  EXPECT_TRUE(same_samples(s, b));
}

TEST(Timeline, RefusesASegmentPlannedFromElsewhere) {
  const kin::Robot& robot = upsarm();
  const plan::Modal m = plan::Modal::defaults(robot.info());
  plan::Timeline tl(robot, robot.home());
  const plan::Segment first = plan::plan(robot, move(kin::Position::actuator(E()), m), robot.home());
  const plan::Segment stale = plan::plan(robot, single(2, 30, m, 4), robot.home());   // also from home
  tl.attach(first, 0);
  try {
    tl.attach(stale, 0);
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.loc.line, 4);
    EXPECT_NE(std::string(e.what()).find("planned from another position"), std::string::npos) << e.what();
  }
  EXPECT_EQ(tl.segments().size(), 1u);
  EXPECT_EQ(tl.end_q(), E());
}

TEST(Timeline, SamplesAtFractionalTicksAreTheTimelinesQAndItsDerivatives) {
  const kin::Robot& robot = upsarm();
  plan::Modal m = plan::Modal::defaults(robot.info());
  m.continuous = true;
  m.quintic_blend = true;   // C2: accelerations continuous too, so differences of q̇ give q̈ everywhere
  plan::Timeline tl(robot, robot.home());
  tl.attach(plan::plan(robot, move(kin::Position::actuator(E()), m), tl.end_q()), 0);
  tl.attach(plan::plan(robot, move(kin::Position::joint(F_joints()), m, plan::MotionKind::Line), tl.end_q()), 0);
  ASSERT_TRUE(tl.segments()[1].blended_in);
  const long n = tl.end_tick();
  for (long k = 0; k <= n + 1; ++k) {
    const plan::Setpoint a = tl.sample(k), b = tl.sample(static_cast<double>(k));
    ASSERT_EQ(a.q, b.q) << k;
    ASSERT_EQ(a.qd, b.qd) << k;
    ASSERT_EQ(a.qdd, b.qdd) << k;
    ASSERT_EQ(a.segment, b.segment);
    ASSERT_EQ(a.blending, b.blending);
  }
  // Between ticks: central differences of q give q̇, of q̇ give q̈ (the runtime slows the
  // motion down along its path by sampling it at such times).
  const double dt = 1e-5;   // in ticks
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(0.0, static_cast<double>(n));
  int checked = 0;
  for (int i = 0; i < 2000; ++i) {
    const double t = U(rng);
    const plan::Setpoint l = tl.sample(t - dt), c = tl.sample(t), r = tl.sample(t + dt);
    if (l.segment != r.segment || l.blending != r.blending) continue;   // straddles a boundary
    const kin::Vec qd = (r.q - l.q) / (2 * dt * kTick), qdd = (r.qd - l.qd) / (2 * dt * kTick);
    ASSERT_LT((qd - c.qd).cwiseAbs().maxCoeff(), 1e-5 * (1 + c.qd.cwiseAbs().maxCoeff())) << "t " << t;
    ASSERT_LT((qdd - c.qdd).cwiseAbs().maxCoeff(), 1e-3 * (1 + c.qdd.cwiseAbs().maxCoeff())) << "t " << t;
    EXPECT_EQ(c.tick, static_cast<long>(std::floor(t)));
    ++checked;
  }
  EXPECT_GT(checked, 1900);
  EXPECT_THROW(tl.sample(std::nan("")), std::invalid_argument);
}

TEST(Timeline, RestAtDropsWhatWasQueuedAndRestsWhereTheArmStopped) {
  const kin::Robot& robot = upsarm();
  const plan::Modal m = plan::Modal::defaults(robot.info());
  plan::Timeline tl(robot, robot.home());
  tl.attach(plan::plan(robot, move(kin::Position::actuator(E()), m), tl.end_q()), 0);
  const plan::Segment queued = plan::plan(robot, single(2, 30, m), tl.end_q());
  tl.attach(queued, 0);
  ASSERT_EQ(tl.segments().size(), 2u);
  // Stopped at tick 40, somewhere along the first segment (the runtime ramped it to rest).
  const kin::Vec stopped = tl.sample(40L).q;
  tl.rest_at(stopped, 47);
  EXPECT_TRUE(tl.segments().empty());
  EXPECT_EQ(tl.end_q(), stopped);
  EXPECT_EQ(tl.end_tick(), 47);
  for (long k : {0L, 47L, 100L, 5000L}) {
    const plan::Setpoint sp = tl.sample(k);
    EXPECT_EQ(sp.q, stopped);
    EXPECT_EQ(sp.qd.norm(), 0.0);
    EXPECT_EQ(sp.segment, 0);
  }
  // What was planned before the stop is refused; a new plan from where it rests starts at
  // the rest tick at the earliest.
  EXPECT_THROW(tl.attach(plan::plan(robot, single(2, 30, m), E()), 0), plan::PlanError);
  const plan::Segment& s = tl.attach(plan::plan(robot, single(2, 30, m), tl.end_q()), 40);
  EXPECT_EQ(s.start_tick, 47);
  EXPECT_EQ(s.index, 3);
  EXPECT_EQ(tl.sample(47L).q, stopped);
  EXPECT_THROW(tl.rest_at(kin::Vec::Zero(3), 0), std::invalid_argument);
}

TEST(Timeline, ABlendThatWouldLeaveTheTravelIsNotMade) {
  // q7 at full speed towards 185° with a long deceleration, then back: the transition would
  // carry q7 far past 190°. The segments stop and go instead, and every tick is inside.
  const kin::Robot& robot = upsarm();
  plan::Modal m1 = plan::Modal::defaults(robot.info()), m2 = m1;
  m1.continuous = m2.continuous = true;
  m1.speed = 1;
  m1.deceleration = 0.02;
  m2.acceleration = 1;
  plan::Timeline tl(robot, robot.home());
  tl.attach(plan::plan(robot, single(6, kin::deg2rad(185), m1), tl.end_q()), 0);
  const plan::Segment& s = tl.attach(plan::plan(robot, single(6, 0, m2), tl.end_q()), 0);
  EXPECT_FALSE(s.blended_in);
  EXPECT_EQ(tl.segments()[0].blend_ticks(), 0);
  EXPECT_EQ(s.start_tick, tl.segments()[0].end_tick());
  test::Oracle oracle(robot, kTick);
  oracle.modal[1] = m1;
  oracle.modal[2] = m2;
  auto v = oracle.run([&](long k) { return tl.sample(k); }, 0, tl.end_tick() + 1);
  EXPECT_FALSE(v) << v->text();
  // The same pair with room to pass the intermediate target is blended.
  plan::Timeline tl2(robot, robot.home());
  tl2.attach(plan::plan(robot, single(6, kin::deg2rad(100), m1), tl2.end_q()), 0);
  EXPECT_TRUE(tl2.attach(plan::plan(robot, single(6, 0, m2), tl2.end_q()), 0).blended_in);
}

TEST(Plan, ASetPointBeyondAJointLimitInTheMiddleOfAMoveIsAnErrorWithWhereAndWhen) {
  // A straight line in actuator space between two wrist poses inside the joint limits need
  // not stay inside them (φ9 and φ10 are not box limits in actuator space): random pairs near
  // φ9's lower limit until one crosses it on the way.
  const kin::Robot& robot = upsarm();
  const plan::Modal m = plan::Modal::defaults(robot.info());
  const auto& js = robot.info().joints;
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> U(0, 1);
  int found = 0, accepted = 0;
  for (int trial = 0; trial < 4000 && found < 3; ++trial) {
    kin::Vec a(10), b(10), qa(10), qb(10);
    ASSERT_TRUE(robot.direct(robot.home(), a));
    b = a;
    for (kin::Vec* p : {&a, &b}) {
      (*p)[7] = js[7].min + (js[7].max - js[7].min) * U(rng);
      (*p)[8] = js[8].min + kin::deg2rad(3) * U(rng);
      (*p)[9] = js[9].min + (js[9].max - js[9].min) * U(rng);
    }
    if (!robot.indirect(a, qa) || !robot.indirect(b, qb) || robot.actuator_out_of_limits(qa, 0) >= 0 ||
        robot.actuator_out_of_limits(qb, 0) >= 0)
      continue;
    plan::MotionCommand c = move(kin::Position::actuator(qb), m, plan::MotionKind::PointToPoint, 12);
    try {
      const plan::Segment s = plan::plan(robot, c, qa);
      ++accepted;
      // Accepted: every tick inside the joint limits.
      test::Oracle oracle(robot, kTick);
      plan::Timeline tl(robot, qa);
      tl.attach(s, 0);
      auto v = oracle.run([&](long k) { return tl.sample(k); }, 0, tl.end_tick());
      ASSERT_FALSE(v) << v->text();
    } catch (const plan::PlanError& e) {
      const std::string w = e.what();
      EXPECT_EQ(e.loc.line, 12);
      if (w.find("move: joint ") == 0) {
        if (++found == 1) std::cout << w << "\n";
        EXPECT_NE(w.find("would be at"), std::string::npos) << w;
        EXPECT_NE(w.find("% of the motion (tick "), std::string::npos) << w;
      }
    }
  }
  EXPECT_GE(found, 1);
  EXPECT_GT(accepted, 10);
}

TEST(Plan, ATargetWithinANanoinchOfALimitIsPlannedOntoItBeyondThatRefused) {
  const kin::Robot& robot = upsarm();
  const double max4 = robot.info().actuators[3].max;   // the first telescope stage: 19 in
  const plan::Modal m = plan::Modal::defaults(robot.info());
  const plan::Segment s = plan::plan(robot, single(3, max4 + 0.5e-9, m), robot.home());
  EXPECT_EQ(s.q1[3], max4);
  plan::Timeline tl(robot, robot.home());
  tl.attach(s, 0);
  double highest = 0;
  for (long k = 0; k <= tl.end_tick(); ++k) highest = std::max(highest, tl.sample(k).q[3]);
  EXPECT_EQ(highest, max4);   // reached exactly, never passed
  try {
    plan::plan(robot, single(3, max4 + 2e-9, m, 9), robot.home());
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.loc.line, 9);
    EXPECT_NE(std::string(e.what()).find("target beyond the limit of actuator 4 (q4)"), std::string::npos) << e.what();
  }
}

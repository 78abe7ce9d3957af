// The moving carriage: Eq. 23's b_z as a controlled axis of its own.
//
// The paper: "In the final design, a self-propelled carriage will support one or two UPSarms
// inside the trailer to stack packages wall by wall" (§1), and in Eq. 23's
//     T_b^w = [[−1, 0, 0, b_x], [0, 0, 1, b_y], [0, 1, 0, b_z], [0, 0, 0, 1]]
// "b_x, b_y, t_x, t_y, and t_z are constant values, and b_z is a variable which will be updated
// during operation" (§3.2). ups makes b_z the carriage's position c, an axis with its own travel,
// speed and acceleration ([carriage] in the robot description), moved while the arm is at rest:
//
//   T_b^w(c) = Tz(c)·T_b^w(0),   T_b^w(0) the description's [base] (the carriage at 0);
//
// the kinematics keep T_b^w(0) (a Robot never changes), and the planner carries c: every
// segment records the carriage's position (c0 = c1 while the arm moves), the timeline where
// it ends, and each set point where it is (Setpoint::carriage).
//
// A `carriage Z` segment moves c from c0 to Z on the law of §4.1 for one axis, with the
// carriage's vmax, amax, dmax times the modal speed, acceleration and deceleration fractions
// and the modal profiles (Ta = ka·v/a, Td = kd·v/d, Ts = D/v − (Ta + Td)/2, triangular when D is
// short; each phase rounded up to whole ticks, ceil((t/T_t)·(1 − 1e-12)); c(t) = c0 + (Z − c0)·s(t)),
// the arm at rest (q0 = q1). Every tick is checked by Limits::check_carriage, as Limits checks
// an actuator: travel exactly, speed, acceleration (speeding up) and deceleration (slowing
// down) to a relative 1e-12, the change of velocity between ticks and the position step
// between ticks (the rules of ups/planner.hpp) — the check the controller makes of every
// carriage set point it sends; and the arm's TCP, which rises with the carriage, against the
// workspace and the obstacles (world frame) at every tick. It never blends with its neighbours.
//
// Frames. A trans() target is by default in the frame the kinematics' forward map gives (the
// base frame for the shipped UPSarm, whose [base] is the identity), which rides with the
// carriage: the paper's example poses are base-frame poses (§7.2: E, F and G come out of Table
// 1 in the base frame). With `enable worldframe` it is in the world frame (the trailer's), and
// the planner resolves it with the carriage where it is when the segment starts:
// T_kin = Tz(−c)·T_world. A world pose therefore stays where it is in the trailer after the
// carriage moves: the arm reaches it lower down (CarriageTest.AWorldPoseStaysPutWhenTheCarriageRises).
#include "carriage.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace ups::plan {

namespace {

std::string inches(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v << " in";
  return o.str();
}

int ticks_of(double seconds, double tick) {
  if (!(seconds > 0)) return 0;
  return static_cast<int>(std::ceil(std::min(seconds, 3600.0) / tick * (1 - 1e-12)));
}

}  // namespace

double carriage_home(const kin::Robot& robot) { return robot.info().carriage ? robot.info().carriage->home : 0.0; }

MotionCommand in_carriage_frame(const MotionCommand& cmd, double carriage) {
  MotionCommand local = cmd;
  const Eigen::Translation3d down(0, 0, -carriage);
  for (kin::Position& p : local.points)
    if (p.space == kin::Space::Cartesian) p.pose = down * p.pose;
  return local;
}

Segment plan_carriage(const kin::Robot& robot, const MotionCommand& cmd, const Vec& from, double c0) {
  const auto& spec = robot.info().carriage;
  if (!spec)
    throw PlanError(PlanError::Kind::Command, cmd.loc, "carriage: the robot has no carriage (its description has no [carriage]; Eq. 23's b_z is then the constant of [base])");
  const Modal& m = cmd.modal;
  for (double f : {m.speed, m.acceleration, m.deceleration})
    if (!(f > 0 && f <= 1)) throw PlanError(PlanError::Kind::Command, cmd.loc, "speed, acceleration and deceleration must be in (0, 1]");
  if (from.size() != robot.num_actuators() || !from.allFinite())
    throw PlanError(PlanError::Kind::Command, cmd.loc, "the start position has " + std::to_string(from.size()) + " finite values; the robot has " +
                                 std::to_string(robot.num_actuators()) + " actuators");
  double c1 = cmd.carriage;
  if (c1 < spec->min && c1 >= spec->min - Limits::kSnap) c1 = spec->min;
  if (c1 > spec->max && c1 <= spec->max + Limits::kSnap) c1 = spec->max;
  if (!(c1 >= spec->min && c1 <= spec->max))
    throw PlanError(PlanError::Kind::Target, cmd.loc, "target beyond the limit of the carriage: " + inches(cmd.carriage) + " is outside [" + inches(spec->min) +
                                 ", " + inches(spec->max) + "]");
  if (!(c0 >= spec->min && c0 <= spec->max))
    throw PlanError(PlanError::Kind::Target, cmd.loc, "carriage: it stands at " + inches(c0) + ", outside its travel [" + inches(spec->min) + ", " +
                                 inches(spec->max) + "]");
  if (std::abs(c1 - c0) <= Limits::kSnap) c1 = c0;
  const double V = m.speed * spec->vmax, A = m.acceleration * spec->amax, D = m.deceleration * spec->dmax;
  Segment seg;
  seg.loc = cmd.loc;
  seg.kind = MotionKind::Carriage;
  seg.q0 = seg.q1 = from;
  seg.c0 = c0;
  seg.c1 = c1;
  seg.continuous = false;   // the arm is at rest while the carriage moves: no blend
  const double tick = robot.info().timing.tick_ms / 1000.0;
  seg.law.tick = tick;
  seg.law.accel_profile = m.accel_profile;
  seg.law.decel_profile = m.decel_profile;
  const double dist = std::abs(c1 - c0);
  if (dist > 1e-12) {
    const AxisTimes t = axis_times(dist, V, A, D, m.accel_profile, m.decel_profile);
    if (!(t.accel + t.slew + t.decel <= 3 * 3600.0))
      throw PlanError(PlanError::Kind::Command, cmd.loc, "carriage: the move would take more than an hour per phase; is the speed meant to be so small?");
    seg.law.accel_ticks = ticks_of(t.accel, tick);
    seg.law.slew_ticks = ticks_of(t.slew, tick);
    seg.law.decel_ticks = ticks_of(t.decel, tick);
  } else {
    seg.c1 = c0;
  }

  // Every tick by Limits::check_carriage — the actuator's rules (ups/planner.hpp) with the
  // carriage's limits times the modal fractions, the one check the controller makes of every
  // carriage set point too — the carriage at rest at c0 before tick 0 and after tick N; and the
  // arm's TCP, which rises with it, in the world frame (the same probe: check_carriage puts
  // the carriage where the arm's check puts the TCP).
  const Limits limits = Limits(robot).scaled(m.speed, m.acceleration, m.deceleration);
  Limits::Probe probe = Limits::Probe::after(Vec::Zero(from.size()));
  probe.has_carriage = true;
  probe.carriage_prev = c0;
  probe.carriage_v_prev = 0;
  const Vec zero = Vec::Zero(from.size());
  const int n = seg.law.total_ticks();
  for (int k = 0; k <= n; ++k) {
    double c, v, a;
    seg.carriage_at(k * tick, c, v, a);
    auto fail = [&](const std::string& what) {
      const int pct = n ? static_cast<int>(std::lround(100.0 * k / n)) : 100;
      throw PlanError(PlanError::Kind::Limit, cmd.loc, "carriage: " + what + " at " + std::to_string(pct) + " % of the motion (tick " + std::to_string(k) +
                                   " of " + std::to_string(n) + ")");
    };
    if (auto viol = limits.check_carriage(c, v, a, probe)) fail(limits.describe(*viol));
    if (auto viol = limits.check(from, zero, zero, probe)) fail(limits.describe(*viol) + " (the TCP rises with the carriage)");
  }
  seg.proven = true;   // every tick checked above
  return seg;
}

}  // namespace ups::plan

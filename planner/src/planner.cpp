// plan(): resolves targets, applies the timing law, checks every set point of the segment.
// BlendPiece and Segment evaluation. See ups/planner.hpp for the laws.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "path.hpp"
#include "text.hpp"
#include "ups/planner.hpp"

namespace ups::plan {

namespace {

// Phases are counted in ticks; a phase this long (one hour of 32 ms ticks) is refused
// before the count could overflow or the arm crawl for days (a `speed 1e-9` is a mistake).
constexpr double kMaxPhaseSeconds = 3600.0;

// ⌈t/T_t⌉, except that a phase within a relative 1e-12 of a whole number of ticks (0.8 s /
// 0.032 s = 25.000000000000004) is that number: rounding noise does not add a tick, and the
// speed and acceleration it gains are within Limits::kRelativeTolerance.
int ceil_ticks(double seconds, double tick) {
  if (!(seconds > 0)) return 0;
  const double n = std::min(seconds, kMaxPhaseSeconds) / tick;
  return static_cast<int>(std::ceil(n * (1 - 1e-12)));
}

}  // namespace

// ---- BlendPiece: Hermite polynomials in τ seconds. ----
void BlendPiece::fit(double T, const Vec& p0, const Vec& v0, const Vec& a0, const Vec& p1, const Vec& v1,
                     const Vec& a1, bool quintic) {
  const Vec d = p1 - p0;
  duration = T;
  c[0] = p0;
  c[1] = v0;
  if (!quintic) {   // cubic: q, q̇ at both ends
    order = 3;
    c[2] = (3 * d - (2 * v0 + v1) * T) / (T * T);
    c[3] = (-2 * d + (v0 + v1) * T) / (T * T * T);
    return;
  }
  order = 5;        // quintic: q, q̇, q̈ at both ends
  const double T2 = T * T, T3 = T2 * T;
  c[2] = a0 / 2;
  c[3] = (20 * d - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2) / (2 * T3);
  c[4] = (-30 * d + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2) / (2 * T3 * T);
  c[5] = (12 * d - 6 * (v1 + v0) * T - (a0 - a1) * T2) / (2 * T3 * T2);
}

void BlendPiece::eval(double tau, Vec& q, Vec& qd, Vec& qdd) const {
  tau = std::clamp(tau, 0.0, duration);
  q = c[order];
  qd = order * c[order];
  qdd = (order * (order - 1)) * c[order];
  for (int k = order - 1; k >= 0; --k) {   // Horner, for the value and both derivatives
    q = q * tau + c[k];
    if (k >= 1) qd = qd * tau + k * c[k];
    if (k >= 2) qdd = qdd * tau + (k * (k - 1)) * c[k];
  }
}

// ---- Segment ----
void Segment::eval(double t, Vec& q, Vec& qd, Vec& qdd, bool left) const {
  double s, sd, sdd;
  law.eval(t, s, sd, sdd, left);
  s = std::clamp(s, 0.0, 1.0);
  if (path) {
    path->eval(s, sd, sdd, q, qd, qdd);
    return;
  }
  const Vec dq = q1 - q0;
  qd = dq * sd;
  qdd = dq * sdd;
  if (s == 1.0) {   // on the target exactly, not q0 + (q1 − q0)
    q = q1;
    return;
  }
  q = q0 + dq * s;
  // q0 + (q1 − q0)·s lies between q0 and q1 for s in [0, 1]; keep round-off there too, so a
  // target exactly on a limit is never passed by an ulp.
  q = q.cwiseMax(q0.cwiseMin(q1)).cwiseMin(q0.cwiseMax(q1));
}


// ---- Targets ----

Vec resolve_target(const kin::Robot& robot, const MotionCommand& cmd, const Vec& from) {
  kin::Data data(robot);
  return resolve_target(robot, data, cmd, from);
}

Vec resolve_target(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from) {
  const auto& info = robot.info();
  const Limits limits(robot);
  kin::InverseOptions opt;
  opt.loading = cmd.modal.loading;
  opt.data = &data;
  Vec q(robot.num_actuators());
  auto checked = [&](Vec v) {   // snapped onto a limit within kSnap of it, exactly inside
    const int i = limits.snap_actuators(v);
    if (i >= 0) throw PlanError(cmd.loc, text::beyond_limit("actuator", i, info.actuators[i], v[i]));
    return v;
  };
  if (cmd.single) {
    const SingleAxis& a = *cmd.single;
    if (a.space == kin::Space::Actuator) {
      if (a.index < 0 || a.index >= robot.num_actuators())
        throw PlanError(cmd.loc, "actuator " + std::to_string(a.index + 1) + " does not exist (the robot has " +
                                     std::to_string(robot.num_actuators()) + ")");
      q = from;
      q[a.index] = a.value;
      return checked(q);
    }
    if (a.index < 0 || a.index >= robot.num_joints())
      throw PlanError(cmd.loc, "joint " + std::to_string(a.index + 1) + " does not exist (the robot has " +
                                   std::to_string(robot.num_joints()) + ")");
    Vec phi(robot.num_joints());
    kin::KinResult r = robot.direct(from, phi);
    if (!r)
      throw PlanError(cmd.loc, "cannot find the joint values of the current position (" +
                                   std::string(kin::status_name(r.status)) + ")");
    phi[a.index] = a.value;
    const auto& j = info.joints[a.index];
    if (phi[a.index] < j.min && phi[a.index] >= j.min - Limits::kSnap) phi[a.index] = j.min;
    if (phi[a.index] > j.max && phi[a.index] <= j.max + Limits::kSnap) phi[a.index] = j.max;
    if (!(phi[a.index] >= j.min && phi[a.index] <= j.max)) throw PlanError(cmd.loc, text::beyond_limit("joint", a.index, j, a.value));
    r = robot.indirect(phi, q);
    if (!r) throw PlanError(cmd.loc, "cannot convert joint values to actuator values (" + std::string(kin::status_name(r.status)) + ")");
    return checked(q);
  }
  if (cmd.points.empty()) throw PlanError(cmd.loc, "motion without a target");
  kin::KinResult r = robot.to_actuator(cmd.points.back(), from, opt, q);
  if (r.status == kin::KinStatus::ConfigurationChange && cmd.points.back().space == kin::Space::Cartesian) {
    // A point-to-point move may change configuration (e.g. the loading mode): solve without
    // the current configuration as the branch to keep.
    Vec phi(robot.num_joints());
    r = robot.inverse(cmd.points.back().pose, opt, phi);
    if (r) r = robot.indirect(phi, q);
  }
  if (!r) {
    std::string what = std::string(kin::status_name(r.status));
    if (!r.detail.empty()) what += ": " + std::string(r.detail);
    throw PlanError(cmd.loc, "target " + std::string(kin::space_name(cmd.points.back().space)) +
                                 " position cannot be reached (" + what + ")");
  }
  return checked(q);
}

namespace {

TimeLaw time_law(const kin::Robot& robot, const SourceLoc& loc, const Modal& m, const Vec& distance) {
  const auto& acts = robot.info().actuators;
  const double tick = robot.info().timing.tick_ms / 1000.0;
  TimeLaw law;
  law.tick = tick;
  law.accel_profile = m.accel_profile;
  law.decel_profile = m.decel_profile;
  double ta = 0, ts = 0, td = 0;
  for (int i = 0; i < distance.size(); ++i) {
    const double D = std::abs(distance[i]);
    if (!(D > 1e-12)) continue;
    const auto& a = acts[i];
    AxisTimes t = axis_times(D, m.speed * a.vmax, m.acceleration * a.amax, m.deceleration * a.dmax,
                             m.accel_profile, m.decel_profile);
    ta = std::max(ta, t.accel);
    ts = std::max(ts, t.slew);
    td = std::max(td, t.decel);
  }
  if (!(ta <= kMaxPhaseSeconds && ts <= kMaxPhaseSeconds && td <= kMaxPhaseSeconds)) {
    std::ostringstream o;
    o.precision(3);
    o << "the motion would take " << (ta + ts + td) / 3600.0
      << " hours (accel " << ta << " s, slew " << ts << " s, decel " << td
      << " s); a phase may last at most an hour — is the speed, acceleration or deceleration meant to be so small?";
    throw PlanError(loc, o.str());
  }
  law.accel_ticks = ceil_ticks(ta, tick);
  law.slew_ticks = ceil_ticks(ts, tick);
  law.decel_ticks = ceil_ticks(td, tick);
  return law;
}

// How far a path segment's set points are from the programmed limits: the largest
// Limits::usage over its ticks (the arm at rest before the first); `within` as there. The
// curve between the ticks counts too, at kSubTicks − 1 times inside each tick (speed and
// acceleration only: no set point is sent there, but a feed hold's ramps and the trim after
// it sample the curve between its ticks, ups/runtime.hpp). The nodes of a path lie closer
// than a tick (0.25 in or 0.5° apart) and its curvature term q''·ṡ² changes from node to node,
// so a curve whose ticks keep the limits can ask for more between them (15 % more was seen on
// the PUMA 560's wrist).
constexpr int kSubTicks = 4;
double path_usage(const Segment& seg, const Limits& limits, bool& within) {
  double worst = 0;
  Vec q, qd, qdd;
  Limits::Probe probe = Limits::Probe::after(Vec::Zero(seg.q0.size()));
  const int n = seg.law.total_ticks();
  for (int k = 0; k <= n; ++k) {
    seg.eval(k * seg.law.tick, q, qd, qdd);
    worst = std::max(worst, limits.usage(q, qd, qdd, probe, within));
    for (int j = 1; k < n && j < kSubTicks; ++j) {
      seg.eval((k + static_cast<double>(j) / kSubTicks) * seg.law.tick, q, qd, qdd);
      Limits::Probe alone;   // a time between ticks: no step from the tick before
      worst = std::max(worst, limits.usage(q, qd, qdd, alone, within));
    }
  }
  return worst;
}

// Every set point the segment would send, ticks 0..N, against `limits`; the arm is at rest
// before tick 0. A violation is a PlanError at the command's line: what, and how far in.
void check_ticks(const Segment& seg, const Limits& limits) {
  const int n = seg.law.total_ticks();
  Vec q, qd, qdd;
  Limits::Probe probe = Limits::Probe::after(Vec::Zero(seg.q0.size()));
  for (int k = 0; k <= n; ++k) {
    seg.eval(k * seg.law.tick, q, qd, qdd);
    if (auto v = limits.check(q, qd, qdd, probe)) {
      const int pct = n ? static_cast<int>(std::lround(100.0 * k / n)) : 100;
      throw PlanError(seg.loc, std::string(motion_word(seg.kind)) + ": " + limits.describe(*v) + " at " +
                                   std::to_string(pct) + " % of the motion (tick " + std::to_string(k) + " of " +
                                   std::to_string(n) + ")");
    }
  }
}

}  // namespace

Segment plan(const kin::Robot& robot, const MotionCommand& cmd, const Vec& from) {
  kin::Data data(robot);
  return plan(robot, data, cmd, from);
}

Segment plan(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from) {
  const Modal& m = cmd.modal;
  for (double f : {m.speed, m.acceleration, m.deceleration})
    if (!(f > 0 && f <= 1)) throw PlanError(cmd.loc, "speed, acceleration and deceleration must be in (0, 1]");
  if (from.size() != robot.num_actuators() || !from.allFinite())
    throw PlanError(cmd.loc, "the start position has " + std::to_string(from.size()) + " finite values; the robot has " +
                                 std::to_string(robot.num_actuators()) + " actuators");
  const Limits absolute(robot);
  const Limits programmed = absolute.scaled(m);
  Segment seg;
  seg.loc = cmd.loc;
  seg.kind = cmd.kind;
  seg.q0 = from;
  seg.continuous = m.continuous;
  seg.quintic_blend = m.quintic_blend;
  seg.payload = m.payload;
  if (cmd.kind == MotionKind::PointToPoint) {
    seg.q1 = resolve_target(robot, data, cmd, from);
    // A target that the maps' round trip puts within kSnap of where the arm stands (`move #6 0`
    // with joint 6 at 0 gave q3 = 4.6 − 1.4e-14) is where it stands: a move shorter than that
    // takes no tick, and the arm must not jump by the difference.
    for (int i = 0; i < seg.q1.size(); ++i)
      if (std::abs(seg.q1[i] - from[i]) <= Limits::kSnap) seg.q1[i] = from[i];
    Vec phi(robot.num_joints());
    kin::KinResult r = robot.direct(seg.q1, phi);
    if (!r)
      throw PlanError(cmd.loc, "the target's actuator values correspond to no configuration of the arm (" +
                                   std::string(kin::status_name(r.status)) + (r.detail.empty() ? "" : ": " + std::string(r.detail)) + ")");
    const int j = robot.joint_out_of_limits(phi, Limits::kJointTolerance);
    if (j >= 0) throw PlanError(cmd.loc, text::beyond_limit("joint", j, robot.info().joints[j], phi[j]));
    seg.law = time_law(robot, cmd.loc, m, seg.q1 - seg.q0);
  } else {
    auto table = plan_cartesian(robot, data, cmd, from, absolute);
    seg.q1 = table->end();
    Vec rate = table->max_rate();
    seg.path = std::move(table);
    // The law bounds q'·ṡ and q'·s̈ by the largest q' at the nodes; between them, and in the
    // curvature term q''·ṡ², a curved actuator path can ask for more. Measure every tick as
    // Limits will check it (speed, speeding up and slowing down, the velocity step between
    // ticks) and slow the whole segment down until it is within the programmed limits.
    for (int iter = 0;; ++iter) {
      seg.law = time_law(robot, cmd.loc, m, rate);
      bool within = true;
      const double over = path_usage(seg, programmed, within);
      if (within) break;
      if (iter == 40)
        throw PlanError(cmd.loc, std::string(motion_word(cmd.kind)) +
                                     ": cannot time the path within the programmed speed and acceleration");
      rate *= std::max(over, 1.0) * 1.01;
    }
  }
  // A segment of no ticks is no motion (every distance is below what the time law times,
  // 1e-12): it ends exactly where it starts, not on a target that differs from the start by
  // the round-off of resolving it (indirect(direct(q)) ≠ q by an ulp or so), which the arm
  // would otherwise jump by.
  if (seg.law.total_ticks() == 0) {
    seg.q1 = seg.q0;
    seg.path.reset();
  }
  check_ticks(seg, programmed);
  return seg;
}

}  // namespace ups::plan

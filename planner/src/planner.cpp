// plan(): resolves targets, applies the timing law, checks every set point of the segment.
// BlendPiece and Segment evaluation. See ups/planner.hpp for the laws.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "carriage.hpp"
#include "cartesian_joint.hpp"
#include "path.hpp"
#include "skip_check.hpp"
#include "text.hpp"
#include "topp.hpp"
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
  if (table) {   // a Cartesian transition (cartesian_blend.cpp): s = τ/T
    table->eval(tau / duration, 1 / duration, 0, q, qd, qdd);
    return;
  }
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
void Segment::carriage_at(double t, double& c, double& cd, double& cdd) const {
  if (kind != MotionKind::Carriage || c1 == c0) {
    c = c0;
    cd = cdd = 0;
    return;
  }
  double s, sd, sdd;
  law.eval(t, s, sd, sdd);
  s = std::clamp(s, 0.0, 1.0);
  c = s == 1.0 ? c1 : std::clamp(c0 + (c1 - c0) * s, std::min(c0, c1), std::max(c0, c1));
  cd = (c1 - c0) * sd;
  cdd = (c1 - c0) * sdd;
}

void Segment::eval(double t, Vec& q, Vec& qd, Vec& qdd, bool left) const {
  double s, sd, sdd;
  if (optimal && !optimal->axes.empty()) {   // time-optimal point-to-point: a law per actuator
    const int n = static_cast<int>(q0.size());
    q.resize(n);
    qd.resize(n);
    qdd.resize(n);
    for (int i = 0; i < n; ++i) {
      optimal->axes[i].eval(t, s, sd, sdd, left);
      const double d = q1[i] - q0[i];
      qd[i] = d * sd;
      qdd[i] = d * sdd;
      q[i] = s >= 1.0 ? q1[i] : std::clamp(q0[i] + d * s, std::min(q0[i], q1[i]), std::max(q0[i], q1[i]));
    }
    return;
  }
  if (optimal)
    optimal->eval(t, s, sd, sdd, left);
  else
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
    if (i >= 0) throw PlanError(PlanError::Kind::Target, cmd.loc, text::beyond_limit("actuator", i, info.actuators[i], v[i]));
    return v;
  };
  if (cmd.single) {
    const SingleAxis& a = *cmd.single;
    if (a.space == kin::Space::Actuator) {
      if (a.index < 0 || a.index >= robot.num_actuators())
        throw PlanError(PlanError::Kind::Target, cmd.loc, "actuator " + std::to_string(a.index + 1) + " does not exist (the robot has " +
                                     std::to_string(robot.num_actuators()) + ")");
      q = from;
      q[a.index] = a.value;
      return checked(q);
    }
    if (a.index < 0 || a.index >= robot.num_joints())
      throw PlanError(PlanError::Kind::Target, cmd.loc, "joint " + std::to_string(a.index + 1) + " does not exist (the robot has " +
                                   std::to_string(robot.num_joints()) + ")");
    Vec phi(robot.num_joints());
    kin::KinResult r = robot.direct(from, phi);
    if (!r)
      throw PlanError(PlanError::Kind::Target, cmd.loc, "cannot find the joint values of the current position (" +
                                   std::string(kin::status_name(r.status)) + ")");
    phi[a.index] = a.value;
    const auto& j = info.joints[a.index];
    if (phi[a.index] < j.min && phi[a.index] >= j.min - Limits::kSnap) phi[a.index] = j.min;
    if (phi[a.index] > j.max && phi[a.index] <= j.max + Limits::kSnap) phi[a.index] = j.max;
    if (!(phi[a.index] >= j.min && phi[a.index] <= j.max)) throw PlanError(PlanError::Kind::Target, cmd.loc, text::beyond_limit("joint", a.index, j, a.value));
    r = robot.indirect(phi, q);
    if (!r) throw PlanError(PlanError::Kind::Target, cmd.loc, "cannot convert joint values to actuator values (" + std::string(kin::status_name(r.status)) + ")");
    return checked(q);
  }
  if (cmd.points.empty()) throw PlanError(PlanError::Kind::Command, cmd.loc, "motion without a target");
  // A pose target of a `tool`'s TCP is the description's TCP at P·D⁻¹ (tool_offset).
  kin::Position target = cmd.points.back();
  if (const auto d = tool_offset(robot, cmd.modal); d && target.space == kin::Space::Cartesian)
    target.pose = target.pose * d->inverse(Eigen::Isometry);
  kin::KinResult r = robot.to_actuator(target, from, opt, q);
  if (r.status == kin::KinStatus::ConfigurationChange && target.space == kin::Space::Cartesian) {
    // A point-to-point move may change configuration (e.g. the loading mode): solve without
    // the current configuration as the branch to keep.
    Vec phi(robot.num_joints());
    r = robot.inverse(target.pose, opt, phi);
    if (r) r = robot.indirect(phi, q);
  }
  if (!r) {
    std::string what = std::string(kin::status_name(r.status));
    if (!r.detail.empty()) what += ": " + std::string(r.detail);
    throw PlanError(PlanError::Kind::Target, cmd.loc, "target " + std::string(kin::space_name(cmd.points.back().space)) +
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
    throw PlanError(PlanError::Kind::Command, loc, o.str());
  }
  law.accel_ticks = ceil_ticks(ta, tick);
  law.slew_ticks = ceil_ticks(ts, tick);
  law.decel_ticks = ceil_ticks(td, tick);
  return law;
}

// The tool-speed limits under the paper's law: the TCP moves at most `rate`·ṡ along the path
// (rate = the largest |dp/ds| or |dθ/ds| of the path), and ṡ is at most the slew rate
// 1/(T_t·(Na/2 + Ns + Nd/2)); lengthen the slew until rate·ṡ_peak ≤ the limit.
void limit_tool_speed(TimeLaw& law, double rate, double limit) {
  if (!(limit > 0) || !(rate > 0) || law.total_ticks() == 0) return;
  const double need = rate / (limit * law.tick) - (law.accel_ticks + law.decel_ticks) / 2.0;   // slew ticks
  const int ns = ceil_ticks(need * law.tick, law.tick);
  if (ns > law.slew_ticks) law.slew_ticks = ns;
}

// How far a path segment's set points are from the programmed limits: the largest
// Limits::usage over its ticks (the arm at rest before the first); `within` as there. The
// curve between the ticks counts too, at kSubTicks − 1 times inside each tick (speed and
// acceleration only: no set point is sent there, but a feed hold's ramps and the trim after
// it sample the curve between its ticks, ups/runtime.hpp). The nodes of a path lie closer
// than a tick (0.25 in or 0.5° apart) and its curvature term q''·ṡ² changes from node to node,
// so a curve whose ticks keep the limits can ask for more between them (15 % more was seen on
// the PUMA 560's wrist).
}  // namespace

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

namespace {

// Every set point the segment would send, ticks 0..N, against `limits`; the arm is at rest
// before tick 0. A violation is a PlanError at the command's line: what, and how far in. The
// walk evaluates only the ticks it cannot prove by the bounds of skip_check.hpp, and finds
// the same first violation as evaluating every tick.
void check_ticks(const Segment& seg, const Limits& limits) {
  const int n = seg.law.total_ticks();
  if (auto v = check_ticks_fast(seg, limits)) {
    const long k = v->index;
    const int pct = n ? static_cast<int>(std::lround(100.0 * k / n)) : 100;
    throw PlanError(PlanError::Kind::Limit, seg.loc, std::string(motion_word(seg.kind)) + ": " + limits.describe(*v) + " at " +
                                 std::to_string(pct) + " % of the motion (tick " + std::to_string(k) + " of " +
                                 std::to_string(n) + ")",
                    std::make_shared<const Violation>(*v));
  }
}

// The phases a time-optimal Cartesian profile shows: it speeds up until its first interval
// that does not (accel), slows down from the last that does not (decel); the blend rule of
// Timeline::attach uses them as it uses the paper's.
TimeLaw optimal_phases(const ToppSolution& sol, int ticks, const Modal& m, double tick) {
  TimeLaw law;
  law.tick = tick;
  law.accel_profile = m.accel_profile;
  law.decel_profile = m.decel_profile;
  const int M = static_cast<int>(sol.u.size());
  const double f = ticks * tick / sol.duration;
  int ja = 0;
  while (ja < M && sol.u[ja] > 0) ++ja;
  int jd = M;
  while (jd > 0 && sol.u[jd - 1] < 0) --jd;
  const int na = std::clamp(static_cast<int>(std::ceil(sol.t[ja] * f / tick - 1e-9)), 0, ticks);
  const int nd = std::clamp(ticks - static_cast<int>(std::floor(sol.t[jd] * f / tick + 1e-9)), 0, ticks - na);
  law.accel_ticks = na;
  law.decel_ticks = nd;
  law.slew_ticks = ticks - na - nd;
  return law;
}

// `enable timeoptimal` on a Cartesian path: reachability analysis on the path's grid
// (topp.hpp), stretched onto whole ticks. False when no profile was found (the caller keeps
// the paper's law).
bool time_optimal_path(Segment& seg, const Limits& programmed, const Modal& m) {
  const PathTable& table = *seg.path;
  const double tick = programmed.tick_seconds();
  const int nodes = static_cast<int>(table.q.size()) - 1;
  const int refine = nodes <= 512 ? 4 : nodes <= 1024 ? 2 : 1;
  for (double margin : {1 - 1e-9, 1 - 1e-6, 0.999}) {
    ToppProblem pb;
    const ToppSolution sol = topp_path(table, programmed, m.linear_speed, m.angular_speed, refine, margin, pb);
    if (!sol.ok || !(sol.duration > 0)) return false;
    const int ticks = std::max(1, ceil_ticks(sol.duration, tick));
    if (ticks * tick > kMaxPhaseSeconds) return false;
    seg.optimal = topp_timing(sol, pb, ticks, tick);
    seg.law = optimal_phases(sol, ticks, m, tick);
    bool within = true;
    path_usage(seg, programmed, within);
    if (within) return true;
  }
  seg.optimal.reset();
  return false;
}

}  // namespace

Segment plan(const kin::Robot& robot, const MotionCommand& cmd, const Vec& from) {
  kin::Data data(robot);
  return plan(robot, data, cmd, from);
}

Segment plan(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from) {
  return plan(robot, data, cmd, from, carriage_home(robot));
}

Segment plan(const kin::Robot& robot, kin::Data& data, const MotionCommand& given, const Vec& from, double carriage) {
  if (given.kind == MotionKind::Carriage) return plan_carriage(robot, given, from, carriage);
  // World-frame targets (enable worldframe) into the frame the kinematics works in, with the
  // carriage where it is when this segment starts (carriage.cpp).
  MotionCommand local;
  const bool world = given.modal.world_frame;
  if (world) local = in_carriage_frame(given, carriage);
  const MotionCommand& cmd = world ? local : given;
  const Modal& m = cmd.modal;
  for (double f : {m.speed, m.acceleration, m.deceleration})
    if (!(f > 0 && f <= 1)) throw PlanError(PlanError::Kind::Command, cmd.loc, "speed, acceleration and deceleration must be in (0, 1]");
  if (from.size() != robot.num_actuators() || !from.allFinite())
    throw PlanError(PlanError::Kind::Command, cmd.loc, "the start position has " + std::to_string(from.size()) + " finite values; the robot has " +
                                 std::to_string(robot.num_actuators()) + " actuators");
  const Limits absolute(robot);
  const Limits programmed = absolute.scaled(m);
  Segment seg;
  seg.loc = cmd.loc;
  seg.kind = cmd.kind;
  seg.q0 = from;
  seg.c0 = seg.c1 = carriage;   // at rest while the arm moves; check_ticks puts the TCP in the world with it
  seg.continuous = m.continuous;
  seg.quintic_blend = m.quintic_blend;
  seg.cartesian_blend = m.cartesian_blend;
  seg.payload = m.payload;
  bool checked = false;   // every tick already checked (a time-optimal move's)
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
      throw PlanError(PlanError::Kind::Target, cmd.loc, "the target's actuator values correspond to no configuration of the arm (" +
                                   std::string(kin::status_name(r.status)) + (r.detail.empty() ? "" : ": " + std::string(r.detail)) + ")");
    const int j = robot.joint_out_of_limits(phi, Limits::kJointTolerance);
    if (j >= 0) throw PlanError(PlanError::Kind::Target, cmd.loc, text::beyond_limit("joint", j, robot.info().joints[j], phi[j]));
    seg.law = time_law(robot, cmd.loc, m, seg.q1 - seg.q0);
    if (m.time_optimal && seg.law.total_ticks() > 0) {   // synchronized time-optimal (sync.cpp)
      auto timing = std::make_shared<OptimalTiming>();
      const int ticks = sync_laws(seg.q1 - seg.q0, programmed, m.accel_profile, m.decel_profile, timing->axes);
      if (ticks > 0) {
        // The phases the blend rule sees: the longest ramp of any actuator, in whole ticks.
        TimeLaw law = seg.law;
        double ta = 0, td = 0;
        for (const AxisLaw& a : timing->axes) {
          ta = std::max(ta, a.accel);
          td = std::max(td, a.decel);
        }
        law.accel_ticks = std::min(ceil_ticks(ta, law.tick), ticks);
        law.decel_ticks = std::min(ceil_ticks(td, law.tick), ticks - law.accel_ticks);
        law.slew_ticks = ticks - law.accel_ticks - law.decel_ticks;
        Segment fast = seg;
        fast.law = law;
        fast.optimal = std::move(timing);
        // The actuators no longer move in proportion: a tick that fails (a joint limit or the
        // workspace off the paper's straight line in actuator space) keeps the paper's law.
        try {
          check_ticks(fast, programmed);
          seg = std::move(fast);
          checked = true;
        } catch (const PlanError&) {
        }
      }
    }
  } else {
    auto table = m.cartesian_joint ? plan_cartesian_joint(robot, data, cmd, from, absolute)
                                   : plan_cartesian(robot, data, cmd, from, absolute);
    seg.q1 = table->end();
    Vec rate = table->max_rate();
    const double lin_rate = table->max_lin, ang_rate = table->max_ang;
    seg.path = std::move(table);
    // A combined Cartesian-joint path keeps the paper's law under timeoptimal: its nodes are
    // placed at the ticks of that law (cartesian_joint.hpp), which a time-optimal profile,
    // proven on the table before the nodes move, would not carry over to.
    bool optimal = m.time_optimal && !m.cartesian_joint && time_optimal_path(seg, programmed, m);
    if (optimal) {   // proven within the limits (topp.hpp); a tick that fails anyway keeps the paper's law
      try {
        check_ticks(seg, programmed);
        checked = true;
      } catch (const PlanError&) {
        seg.optimal.reset();
        optimal = false;
      }
    }
    // The law bounds q'·ṡ and q'·s̈ by the largest q' at the nodes; between them, and in the
    // curvature term q''·ṡ², a curved actuator path can ask for more. Measure every tick as
    // Limits will check it (speed, speeding up and slowing down, the velocity step between
    // ticks) and slow the whole segment down until it is within the programmed limits.
    for (int iter = 0; !optimal; ++iter) {
      seg.law = time_law(robot, cmd.loc, m, rate);
      limit_tool_speed(seg.law, lin_rate, m.linear_speed);
      limit_tool_speed(seg.law, ang_rate, m.angular_speed);
      bool within = true;
      const double over = path_usage(seg, programmed, within);
      if (within) break;
      if (iter == 40)
        throw PlanError(PlanError::Kind::Path, cmd.loc, std::string(motion_word(cmd.kind)) +
                                     ": cannot time the path within the programmed speed and acceleration");
      rate *= std::max(over, 1.0) * 1.01;
    }
    // Combined Cartesian-joint paths then put a node at every tick: exact set points.
    if (m.cartesian_joint && seg.law.total_ticks() > 0) place_nodes_at_ticks(robot, data, cmd, from, absolute, programmed, seg);
  }
  // A segment of no ticks is no motion (every distance is below what the time law times,
  // 1e-12): it ends exactly where it starts, not on a target that differs from the start by
  // the round-off of resolving it (indirect(direct(q)) ≠ q by an ulp or so), which the arm
  // would otherwise jump by.
  if (seg.law.total_ticks() == 0) {
    seg.q1 = seg.q0;
    seg.path.reset();
    seg.optimal.reset();
    checked = false;
  }
  if (!checked) check_ticks(seg, programmed);
  seg.proven = true;
  seg.blend_zone = m.blend_zone;
  return seg;
}

}  // namespace ups::plan

// Planner: resolves targets, applies the timing law, keeps the timeline with its blends,
// samples it. See ups/planner.hpp for the laws.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "path.hpp"
#include "ups/planner.hpp"

namespace ups::plan {

namespace {

std::string fmt_num(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

std::string axis_value(const kin::Unit u, double internal) {
  return fmt_num(kin::to_external(u, internal)) + " " + std::string(kin::unit_name(u));
}

// "target beyond the limit of joint 9 (phi9): 10 deg is outside [50 deg, 130 deg]"
template <class Spec>
std::string beyond_limit(const char* what, int index, const Spec& spec, double value) {
  return std::string("target beyond the limit of ") + what + " " + std::to_string(index + 1) + " (" + spec.name +
         "): " + axis_value(spec.unit, value) + " is outside [" + axis_value(spec.unit, spec.min) + ", " +
         axis_value(spec.unit, spec.max) + "]";
}

// Phases are counted in ticks; a phase this long (one hour of 32 ms ticks) is refused
// before the count could overflow or the arm crawl for days (a `speed 1e-9` is a mistake).
constexpr double kMaxPhaseSeconds = 3600.0;

int ceil_ticks(double seconds, double tick) {
  if (!(seconds > 0)) return 0;
  return static_cast<int>(std::ceil(std::min(seconds, kMaxPhaseSeconds) / tick - 1e-9));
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
void Segment::eval(double t, Vec& q, Vec& qd, Vec& qdd) const {
  double s, sd, sdd;
  law.eval(t, s, sd, sdd);
  if (path) {
    path->eval(s, sd, sdd, q, qd, qdd);
    return;
  }
  const Vec dq = q1 - q0;
  q = q0 + dq * s;
  qd = dq * sd;
  qdd = dq * sdd;
}

// ---- Planner ----
Planner::Planner(const kin::Robot& robot, const Vec& start_q)
    : robot_(robot), tick_(robot.info().timing.tick_ms / 1000.0), end_q_(start_q) {}

long Planner::end_tick() const { return segments_.empty() ? 0 : segments_.back().end_tick(); }

Vec Planner::resolve_target(const MotionCommand& cmd, const Vec& from) const {
  const auto& info = robot_.info();
  kin::InverseOptions opt;
  opt.loading = cmd.modal.loading;
  Vec q(robot_.num_actuators());
  if (cmd.single) {
    const SingleAxis& a = *cmd.single;
    if (a.space == kin::Space::Actuator) {
      if (a.index < 0 || a.index >= robot_.num_actuators())
        throw PlanError(cmd.loc, "actuator " + std::to_string(a.index + 1) + " does not exist (the robot has " +
                                     std::to_string(robot_.num_actuators()) + ")");
      q = from;
      q[a.index] = a.value;
      return q;
    }
    if (a.index < 0 || a.index >= robot_.num_joints())
      throw PlanError(cmd.loc, "joint " + std::to_string(a.index + 1) + " does not exist (the robot has " +
                                   std::to_string(robot_.num_joints()) + ")");
    Vec phi(robot_.num_joints());
    kin::KinResult r = robot_.direct(from, phi);
    if (!r)
      throw PlanError(cmd.loc, "cannot find the joint values of the current position (" +
                                   std::string(kin::status_name(r.status)) + ")");
    phi[a.index] = a.value;
    const auto& j = info.joints[a.index];
    if (phi[a.index] < j.min - 1e-9 || phi[a.index] > j.max + 1e-9)
      throw PlanError(cmd.loc, beyond_limit("joint", a.index, j, a.value));
    r = robot_.indirect(phi, q);
    if (!r) throw PlanError(cmd.loc, "cannot convert joint values to actuator values (" + std::string(kin::status_name(r.status)) + ")");
    return q;
  }
  if (cmd.points.empty()) throw PlanError(cmd.loc, "motion without a target");
  kin::KinResult r = robot_.to_actuator(cmd.points.back(), from, opt, q);
  if (r.status == kin::KinStatus::ConfigurationChange && cmd.points.back().space == kin::Space::Cartesian) {
    // A point-to-point move may change configuration (e.g. the loading mode): solve without
    // the current configuration as the branch to keep.
    Vec phi(robot_.num_joints());
    r = robot_.inverse(cmd.points.back().pose, opt, phi);
    if (r) r = robot_.indirect(phi, q);
  }
  if (!r) {
    std::string what = std::string(kin::status_name(r.status));
    if (!r.detail.empty()) what += ": " + std::string(r.detail);
    throw PlanError(cmd.loc, "target " + std::string(kin::space_name(cmd.points.back().space)) +
                                 " position cannot be reached (" + what + ")");
  }
  return q;
}

void Planner::check_limits(const SourceLoc& loc, const Vec& q) const {
  const auto& info = robot_.info();
  int i = robot_.actuator_out_of_limits(q);
  if (i >= 0) {
    throw PlanError(loc, beyond_limit("actuator", i, info.actuators[i], q[i]));
  }
}

TimeLaw Planner::time_law(const SourceLoc& loc, const Modal& m, const Vec& distance) const {
  const auto& acts = robot_.info().actuators;
  TimeLaw law;
  law.tick = tick_;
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
  law.accel_ticks = ceil_ticks(ta, tick_);
  law.slew_ticks = ceil_ticks(ts, tick_);
  law.decel_ticks = ceil_ticks(td, tick_);
  return law;
}

Segment Planner::plan_from(const MotionCommand& cmd, const Vec& from) const {
  const Modal& m = cmd.modal;
  for (double f : {m.speed, m.acceleration, m.deceleration})
    if (!(f > 0 && f <= 1)) throw PlanError(cmd.loc, "speed, acceleration and deceleration must be in (0, 1]");
  Segment seg;
  seg.loc = cmd.loc;
  seg.kind = cmd.kind;
  seg.q0 = from;
  seg.continuous = m.continuous;
  seg.quintic_blend = m.quintic_blend;
  if (cmd.kind == MotionKind::PointToPoint) {
    seg.q1 = resolve_target(cmd, from);
    check_limits(cmd.loc, seg.q1);
    Vec phi(robot_.num_joints());
    kin::KinResult r = robot_.direct(seg.q1, phi);
    if (!r)
      throw PlanError(cmd.loc, "the target's actuator values correspond to no configuration of the arm (" +
                                   std::string(kin::status_name(r.status)) + (r.detail.empty() ? "" : ": " + std::string(r.detail)) + ")");
    {
      int j = robot_.joint_out_of_limits(phi);
      if (j >= 0) throw PlanError(cmd.loc, beyond_limit("joint", j, robot_.info().joints[j], phi[j]));
    }
    seg.law = time_law(cmd.loc, m, seg.q1 - seg.q0);
  } else {
    auto table = plan_cartesian(robot_, cmd, from, [this](const SourceLoc& l, const Vec& q) { check_limits(l, q); });
    seg.q1 = table->end();
    Vec rate = table->max_rate();
    seg.path = std::move(table);
    // The law bounds q'·ṡ and q'·s̈; along a curved actuator path q̈ also has q''·ṡ². Check
    // every tick against the programmed limits and slow the whole segment down until they
    // hold (speeds scale with 1/T, accelerations with 1/T²).
    for (int iter = 0;; ++iter) {
      seg.law = time_law(cmd.loc, m, rate);
      const double over = path_overload(seg, m);
      if (over <= 1.0 + 1e-9) break;
      if (iter == 20)
        throw PlanError(cmd.loc, std::string(motion_word(cmd.kind)) +
                                     ": cannot time the path within the programmed speed and acceleration");
      rate *= over * 1.01;
    }
  }
  check_space(seg);
  return seg;
}

Segment Planner::plan(const MotionCommand& cmd) const { return plan_from(cmd, end_q_); }

namespace {
// Does the segment a–b meet the box? (slab method: clip the segment's parameter range
// against the three pairs of planes.)
bool segment_meets_box(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const kin::Box& box) {
  double t0 = 0, t1 = 1;
  const Eigen::Vector3d d = b - a;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-15) {
      if (a[i] < box.min[i] || a[i] > box.max[i]) return false;
      continue;
    }
    double lo = (box.min[i] - a[i]) / d[i], hi = (box.max[i] - a[i]) / d[i];
    if (lo > hi) std::swap(lo, hi);
    t0 = std::max(t0, lo);
    t1 = std::min(t1, hi);
    if (t0 > t1) return false;
  }
  return true;
}
}  // namespace

// The TCP at actuator values q against the workspace and the obstacles: empty when allowed,
// otherwise what is wrong. Between this sample and the probe's previous one the TCP is taken
// to move along the chord (the servos interpolate each 32 ms cycle linearly in actuator space,
// so over the ≤ 1 in a tick covers the path is all but straight): a thin obstacle between two
// ticks is met too. The workspace is a box, convex, so its check at the samples suffices.
std::string Planner::space_violation(const Vec& q, SpaceProbe& probe) const {
  const auto& info = robot_.info();
  Vec out(robot_.num_joints());
  kin::KinResult r = robot_.direct(q, out, probe.seeded ? &probe.phi : nullptr);
  if (!r) return "have no computable position (" + std::string(kin::status_name(r.status)) + ")";
  probe.phi = out;
  probe.seeded = true;
  const Eigen::Vector3d p = robot_.forward(out).translation();
  const Eigen::Vector3d from = probe.has_prev ? probe.prev : p;
  probe.prev = p;
  probe.has_prev = true;
  auto where = [&] {
    std::ostringstream o;
    o.precision(6);
    o << '(' << p.x() << ", " << p.y() << ", " << p.z() << ") in";
    return o.str();
  };
  if (info.workspace && !info.workspace->contains(p, 1e-9)) {
    const kin::Box& w = *info.workspace;
    return "leave the workspace: " + where() + " is outside x [" + fmt_num(w.min.x()) + ", " + fmt_num(w.max.x()) +
           "], y [" + fmt_num(w.min.y()) + ", " + fmt_num(w.max.y()) + "], z [" + fmt_num(w.min.z()) + ", " +
           fmt_num(w.max.z()) + "]";
  }
  for (const kin::Box& b : info.obstacles)
    if (segment_meets_box(from, p, b)) return "enter obstacle '" + b.name + "' on the way to " + where();
  return {};
}

void Planner::check_space(const Segment& seg) const {
  const auto& info = robot_.info();
  if (!info.workspace && info.obstacles.empty()) return;
  const int n = seg.law.total_ticks();
  Vec q, qd, qdd;
  SpaceProbe probe;
  for (int k = 0; k <= n; ++k) {   // every set point the trajectory task will send (and the chord between)
    seg.eval(k * tick_, q, qd, qdd);
    const std::string why = space_violation(q, probe);
    if (!why.empty())
      throw PlanError(seg.loc, std::string(motion_word(seg.kind)) + ": the TCP would " + why + " at " +
                                   std::to_string(n ? static_cast<int>(std::lround(100.0 * k / n)) : 100) +
                                   " % of the motion");
  }
}

bool Planner::blend_within_limits(const BlendPiece& b) const {
  // The cubic's speed and acceleration are extremal at its ends or where their derivative
  // vanishes; check a fine sampling against each actuator's absolute limits.
  const auto& acts = robot_.info().actuators;
  const double T = b.ticks * tick_;
  Vec q, qd, qdd;
  for (int k = 0; k <= 64; ++k) {
    b.eval(T * k / 64.0, q, qd, qdd);
    for (int i = 0; i < qd.size(); ++i) {
      if (std::abs(qd[i]) > acts[i].vmax * (1 + 1e-9)) return false;
      if (std::abs(qdd[i]) > std::min(acts[i].amax, acts[i].dmax) * (1 + 1e-9)) return false;
      if (q[i] < acts[i].min - 1e-9 || q[i] > acts[i].max + 1e-9) return false;
    }
  }
  // A blend that would take the TCP out of the workspace or into an obstacle is not made.
  const auto& info = robot_.info();
  if (info.workspace || !info.obstacles.empty()) {
    SpaceProbe probe;
    for (int k = 0; k <= b.ticks; ++k) {
      b.eval(k * tick_, q, qd, qdd);
      if (!space_violation(q, probe).empty()) return false;
    }
  }
  return true;
}

// How far a path segment's sampled speeds and accelerations exceed the programmed limits:
// max over ticks and actuators of |q̇|/v and sqrt(|q̈|/a) (1 or less: within them).
double Planner::path_overload(const Segment& seg, const Modal& m) const {
  const auto& acts = robot_.info().actuators;
  double over = 0;
  Vec q, qd, qdd;
  for (int k = 0; k <= seg.law.total_ticks(); ++k) {
    seg.eval(k * tick_, q, qd, qdd);
    for (int i = 0; i < qd.size(); ++i) {
      const double v = m.speed * acts[i].vmax;
      const double a = std::max(m.acceleration * acts[i].amax, m.deceleration * acts[i].dmax);
      over = std::max({over, std::abs(qd[i]) / v, std::sqrt(std::abs(qdd[i]) / a)});
    }
  }
  return over;
}

const Segment& Planner::append(const MotionCommand& cmd, long now_tick) { return attach(plan(cmd), now_tick); }

const Segment& Planner::attach(Segment seg, long now_tick) {
  seg.index = next_index_;
  seg.start_tick = std::max(now_tick, end_tick());
  if (!segments_.empty()) {
    Segment& prev = segments_.back();
    if (prev.continuous && now_tick <= prev.slew_end_tick() && prev.law.total_ticks() > 0 &&
        seg.law.total_ticks() > 0) {
      BlendPiece b;
      b.start_tick = prev.slew_end_tick();
      b.ticks = std::max(prev.law.decel_ticks, seg.law.accel_ticks);
      Vec p0, v0, a0, p1, v1, a1;
      prev.eval((prev.law.accel_ticks + prev.law.slew_ticks) * tick_, p0, v0, a0);
      seg.eval(seg.law.accel_ticks * tick_, p1, v1, a1);
      if (b.ticks > 0) b.fit(b.ticks * tick_, p0, v0, a0, p1, v1, a1, prev.quintic_blend);
      if (b.ticks > 0 && blend_within_limits(b)) {
        seg.start_tick = b.start_tick + b.ticks - seg.law.accel_ticks;
        seg.blended_in = true;
        prev.blend_out = b;
      }
    }
  }
  ++next_index_;
  end_q_ = seg.q1;
  segments_.push_back(std::move(seg));
  return segments_.back();
}

Setpoint Planner::sample(long k) const {
  Setpoint sp;
  sp.tick = k;
  const int n = robot_.num_actuators();
  sp.qd = Vec::Zero(n);
  sp.qdd = Vec::Zero(n);
  // The segment that owns tick k: the last whose own time has begun.
  auto own_begin = [](const Segment& s) { return s.blended_in ? s.slew_begin_tick() : s.start_tick; };
  auto it = std::upper_bound(segments_.begin(), segments_.end(), k,
                             [&](long kk, const Segment& s) { return kk < own_begin(s); });
  if (it == segments_.begin()) {
    sp.q = segments_.empty() ? end_q_ : segments_.front().q0;
    return sp;
  }
  const Segment& s = *std::prev(it);
  const long own_end = s.blend_out.ticks > 0 ? s.slew_end_tick() : s.end_tick();
  if (k < own_end) {
    s.eval((k - s.start_tick) * tick_, sp.q, sp.qd, sp.qdd);
    sp.segment = s.index;
    return sp;
  }
  if (s.blend_out.ticks > 0 && k < s.blend_out.start_tick + s.blend_out.ticks) {
    s.blend_out.eval((k - s.blend_out.start_tick) * tick_, sp.q, sp.qd, sp.qdd);
    sp.segment = s.index;
    sp.blending = true;
    return sp;
  }
  sp.q = s.q1;   // at rest after the segment, before the next one starts
  return sp;
}

void Planner::retire_before(long k) {
  // Keep the last segment always (it defines the rest position); a blended pair stays whole.
  while (segments_.size() > 1) {
    const Segment& s = segments_.front();
    const long done = s.blend_out.ticks > 0 ? s.blend_out.start_tick + s.blend_out.ticks : s.end_tick();
    if (done >= k) break;
    segments_.pop_front();
  }
}

}  // namespace ups::plan

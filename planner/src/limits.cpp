// Limits: the one check of every set point. The law is stated in ups/planner.hpp.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "text.hpp"
#include "ups/planner.hpp"

namespace ups::plan {

namespace {

// One axis's use of its dynamic limits at a set point. v, a: this set point's velocity and
// acceleration; v0: the previous set point's velocity (when `has_prev`). Returns the ratios
// value/limit of the velocity, the acceleration (sampled) and the velocity step, and which
// of them is worst with its value and limit for a report.
struct AxisUse {
  double rv = 0, ra = 0, rs = 0;   // velocity, acceleration, step ratios (≤ 1 within limits)
  bool slowing = false;            // the sampled acceleration is a deceleration
  double step_value = 0, step_limit = 0;
};

inline AxisUse axis_use(double V, double A, double D, double T, double v, double a, bool has_prev, double v0) {
  AxisUse u;
  u.rv = std::abs(v) / V;
  u.slowing = v * a < 0;
  u.ra = std::abs(a) / (u.slowing ? D : A);
  if (has_prev) {
    const double v1 = v;
    if (v0 * v1 >= 0) {   // same sign (or one of them zero)
      const double grow = std::abs(v1) - std::abs(v0);
      const double L = grow >= 0 ? A : D;
      u.step_value = std::abs(grow) / T;
      u.step_limit = L;
      u.rs = u.step_value / L;
    } else {              // through zero: slow down to rest, then speed up the other way
      const double need = std::abs(v0) / D + std::abs(v1) / A;   // seconds
      u.rs = need / T;
      u.step_value = (std::abs(v0) + std::abs(v1)) / T;
      u.step_limit = (std::abs(v0) + std::abs(v1)) / need;
    }
  }
  return u;
}

// One axis's position step from (p0, v0) to (p1, v1) over T, against M = max(A, D): the
// ratio |p1 − p0 − T(v0 + v1)/2| / (M·T²/4), and whether it passes with the tolerance of
// ups/planner.hpp (relative to the bound, plus the round-off of the difference).
struct StepUse {
  double ratio = 0;
  bool within = true;
  double implied = 0;   // 4·|p1 − p0 − T(v0 + v1)/2| / T², the acceleration it implies
};

inline StepUse position_step(double M, double T, double p0, double p1, double v0, double v1) {
  StepUse u;
  const double err = std::abs(p1 - p0 - T * (v0 + v1) / 2);
  const double bound = M * T * T / 4;
  const double roundoff = 4 * std::numeric_limits<double>::epsilon() *
                          (std::abs(p0) + std::abs(p1) + T * (std::abs(v0) + std::abs(v1)));
  u.ratio = err / bound;
  u.within = err <= bound * (1 + Limits::kRelativeTolerance) + roundoff;
  u.implied = 4 * err / (T * T);
  return u;
}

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

Limits::Limits(const kin::Robot& robot) : robot_(&robot), tick_(robot.info().timing.tick_ms / 1000.0) {
  const auto& acts = robot.info().actuators;
  const int n = robot.num_actuators();
  v_.resize(n);
  a_.resize(n);
  d_.resize(n);
  for (int i = 0; i < n; ++i) {
    v_[i] = acts[i].vmax;
    a_[i] = acts[i].amax;
    d_[i] = acts[i].dmax;
  }
}

Limits Limits::scaled(double speed, double acceleration, double deceleration) const {
  for (double f : {speed, acceleration, deceleration})
    if (!(f > 0 && f <= 1)) throw std::invalid_argument("Limits::scaled: fractions must be in (0, 1]");
  Limits l = *this;
  l.scaled_ = true;
  l.fv_ = fv_ * speed;
  l.fa_ = fa_ * acceleration;
  l.fd_ = fd_ * deceleration;
  l.v_ = v_ * speed;
  l.a_ = a_ * acceleration;
  l.d_ = d_ * deceleration;
  return l;
}

Limits Limits::scaled(const Modal& m) const {
  return scaled(m.speed, m.acceleration, m.deceleration).with_tcp(tool_offset(*robot_, m));
}

Limits Limits::with_tcp(const std::optional<kin::Pose>& offset) const {
  Limits l = *this;
  l.tcp_ = offset;
  return l;
}

std::optional<kin::Pose> tool_offset(const kin::Robot& robot, const Modal& m) {
  if (!m.tool) return std::nullopt;
  return kin::Pose(robot.info().tool.inverse(Eigen::Isometry) * *m.tool);
}

std::optional<Violation> Limits::check_position(const Vec& q) const {
  const auto& acts = robot_->info().actuators;
  for (int i = 0; i < q.size(); ++i) {
    if (!(q[i] >= acts[i].min && q[i] <= acts[i].max)) {
      Violation v;
      v.kind = Violation::Kind::Position;
      v.axis = i;
      v.value = q[i];
      v.limit = q[i] < acts[i].min ? acts[i].min : acts[i].max;
      return v;
    }
  }
  return std::nullopt;
}

std::optional<Violation> Limits::check_carriage(double c, double cd, double cdd, Probe& probe) const {
  const long index = probe.count;
  const auto& spec = robot_->info().carriage;
  std::optional<Violation> out;
  auto fail = [&](Violation::Kind k, double value, double limit) {
    Violation v;
    v.kind = k;
    v.axis = -1;
    v.carriage = true;
    v.value = value;
    v.limit = limit;
    v.index = index;
    out = v;
  };
  const bool has_prev = probe.has_carriage;
  if (!spec) {
    if (!(c == 0 && cd == 0 && cdd == 0)) fail(Violation::Kind::Position, c, 0);
  } else if (!(c >= spec->min && c <= spec->max)) {   // travel, exactly
    fail(Violation::Kind::Position, c, c < spec->min ? spec->min : spec->max);
  } else {
    const double V = spec->vmax * fv_, A = spec->amax * fa_, D = spec->dmax * fd_;
    const AxisUse u = axis_use(V, A, D, tick_, cd, cdd, has_prev, has_prev ? probe.carriage_v_prev : 0.0);
    const double lim = 1 + kRelativeTolerance;
    if (!(u.rv <= lim))
      fail(Violation::Kind::Velocity, std::abs(cd), V);
    else if (!(u.ra <= lim))
      fail(u.slowing ? Violation::Kind::Deceleration : Violation::Kind::Acceleration, std::abs(cdd), u.slowing ? D : A);
    else if (!(u.rs <= lim))
      fail(Violation::Kind::VelocityStep, u.step_value, u.step_limit);
    else if (has_prev) {
      const double M = std::max(A, D);
      const StepUse p = position_step(M, tick_, probe.carriage_prev, c, probe.carriage_v_prev, cd);
      if (!p.within) fail(Violation::Kind::PositionStep, p.implied, M);
    }
  }
  probe.has_carriage = true;
  probe.carriage_prev = c;
  probe.carriage_v_prev = cd;
  probe.carriage = c;
  return out;
}

std::optional<Violation> Limits::check(const Vec& q, const Vec& qd, const Vec& qdd, Probe& probe) const {
  const long index = probe.count++;
  const int n = robot_->num_actuators();
  std::optional<Violation> out;
  if (q.size() != n || qd.size() != n || qdd.size() != n) {   // malformed: never passes
    Violation v;
    v.kind = Violation::Kind::Kinematics;
    v.status = kin::KinStatus::InvalidInput;
    v.index = index;
    probe.has_prev = probe.has_q = probe.seeded = probe.has_tcp = false;
    return v;
  }
  const bool has_prev = probe.has_prev && probe.qd_prev.size() == n;
  const bool has_q = has_prev && probe.has_q && probe.q_prev.size() == n;
  auto fail = [&](Violation::Kind k, int axis, double value, double limit) {
    Violation v;
    v.kind = k;
    v.axis = axis;
    v.value = value;
    v.limit = limit;
    v.index = index;
    out = v;
  };
  // Travel, exactly.
  if (auto v = check_position(q)) {
    out = v;
    out->index = index;
  }
  // Speed, acceleration, and the step of velocity since the previous set point.
  for (int i = 0; !out && i < q.size(); ++i) {
    const AxisUse u = axis_use(v_[i], a_[i], d_[i], tick_, qd[i], qdd[i], has_prev, has_prev ? probe.qd_prev[i] : 0.0);
    const double lim = 1 + kRelativeTolerance;
    if (!(u.rv <= lim))
      fail(Violation::Kind::Velocity, i, std::abs(qd[i]), v_[i]);
    else if (!(u.ra <= lim))
      fail(u.slowing ? Violation::Kind::Deceleration : Violation::Kind::Acceleration, i, std::abs(qdd[i]),
           u.slowing ? d_[i] : a_[i]);
    else if (!(u.rs <= lim))
      fail(Violation::Kind::VelocityStep, i, u.step_value, u.step_limit);
    else if (has_q) {
      const double M = std::max(a_[i], d_[i]);
      const StepUse p = position_step(M, tick_, probe.q_prev[i], q[i], probe.qd_prev[i], qd[i]);
      if (!p.within) fail(Violation::Kind::PositionStep, i, p.implied, M);
    }
  }
  probe.has_prev = true;
  probe.qd_prev = qd;
  probe.has_q = true;
  probe.q_prev = q;
  if (out) return out;

  // Effective joints: the direct map, warm-started from the previous set point.
  const auto& info = robot_->info();
  Vec phi(robot_->num_joints());
  const kin::KinResult r = robot_->direct(q, phi, probe.seeded ? &probe.phi : nullptr);
  if (!r) {
    fail(Violation::Kind::Kinematics, r.axis, 0, 0);
    out->status = r.status;
    probe.seeded = false;
    return out;
  }
  probe.phi = phi;
  probe.seeded = true;
  for (int j = 0; j < phi.size(); ++j) {
    const auto& js = info.joints[j];
    if (!(phi[j] >= js.min - kJointTolerance && phi[j] <= js.max + kJointTolerance)) {
      fail(Violation::Kind::Joint, j, phi[j], phi[j] < js.min ? js.min : js.max);
      return out;
    }
  }

  // The TCP: inside the workspace at the set point (a box is convex: the chord stays in it
  // too), and the chord from the previous set point's TCP clear of every obstacle (the servos
  // interpolate each cycle linearly in actuator space; over the ≤ 1 in a tick covers the TCP's
  // path is all but straight), so a thin wall between two ticks is met too.
  if (!info.workspace && info.obstacles.empty()) return std::nullopt;
  // The TCP (a run-time tool's, forward(φ)·D) in the world: raised by the carriage, Tz(c).
  const Eigen::Vector3d p = (tcp_ ? Eigen::Vector3d((robot_->forward(phi) * *tcp_).translation())
                                  : Eigen::Vector3d(robot_->forward(phi).translation())) +
                            Eigen::Vector3d(0, 0, probe.carriage);
  const Eigen::Vector3d from = probe.has_tcp ? probe.tcp : p;
  probe.tcp = p;
  probe.has_tcp = true;
  if (info.workspace && !info.workspace->contains(p, kSpaceTolerance)) {
    fail(Violation::Kind::Workspace, -1, 0, 0);
    out->tcp = p;
    return out;
  }
  for (std::size_t b = 0; b < info.obstacles.size(); ++b)
    if (segment_meets_box(from, p, info.obstacles[b])) {
      fail(Violation::Kind::Obstacle, static_cast<int>(b), 0, 0);
      out->tcp = p;
      return out;
    }
  return std::nullopt;
}

double Limits::usage(const Vec& q, const Vec& qd, const Vec& qdd, Probe& probe, bool& within) const {
  double worst = 0;
  const double lim = 1 + kRelativeTolerance;
  const int n = robot_->num_actuators();
  if (q.size() != n || qd.size() != n || qdd.size() != n) {
    within = false;
    return std::numeric_limits<double>::infinity();
  }
  const bool has_prev = probe.has_prev && probe.qd_prev.size() == n;
  const bool has_q = has_prev && probe.has_q && probe.q_prev.size() == n;
  for (int i = 0; i < n; ++i) {
    const AxisUse u = axis_use(v_[i], a_[i], d_[i], tick_, qd[i], qdd[i], has_prev, has_prev ? probe.qd_prev[i] : 0.0);
    if (!(u.rv <= lim && u.ra <= lim && u.rs <= lim)) within = false;
    worst = std::max({worst, u.rv, std::sqrt(u.ra), std::sqrt(u.rs)});
    if (has_q) {
      const StepUse p = position_step(std::max(a_[i], d_[i]), tick_, probe.q_prev[i], q[i], probe.qd_prev[i], qd[i]);
      if (!p.within) within = false;
      worst = std::max(worst, std::sqrt(p.ratio));
    }
  }
  probe.has_prev = true;
  probe.qd_prev = qd;
  probe.has_q = true;
  probe.q_prev = q;
  ++probe.count;
  return worst;
}

int Limits::snap_actuators(Vec& q) const {
  const auto& acts = robot_->info().actuators;
  int bad = -1;
  for (int i = 0; i < q.size(); ++i) {
    if (q[i] < acts[i].min && q[i] >= acts[i].min - kSnap) q[i] = acts[i].min;
    if (q[i] > acts[i].max && q[i] <= acts[i].max + kSnap) q[i] = acts[i].max;
    if (bad < 0 && !(q[i] >= acts[i].min && q[i] <= acts[i].max)) bad = i;
  }
  return bad;
}

int Limits::snap_joints(Vec& phi) const {
  const auto& js = robot_->info().joints;
  int bad = -1;
  for (int i = 0; i < phi.size(); ++i) {
    if (phi[i] < js[i].min && phi[i] >= js[i].min - kSnap) phi[i] = js[i].min;
    if (phi[i] > js[i].max && phi[i] <= js[i].max + kSnap) phi[i] = js[i].max;
    if (bad < 0 && !(phi[i] >= js[i].min && phi[i] <= js[i].max)) bad = i;
  }
  return bad;
}

std::string Limits::describe(const Violation& v) const {
  using K = Violation::Kind;
  const auto& info = robot_->info();
  auto in_units = [](kin::Unit u, double x, const char* per) { return text::value(u, x, per); };
  using text::num;
  auto actuator = [&](int i) { return "actuator " + std::to_string(i + 1) + " (" + info.actuators[i].name + ")"; };
  auto programmed = [&](double f) { return scaled_ ? " (the programmed " + num(f) + " of its maximum)" : std::string(); };
  auto where = [&] {
    std::ostringstream o;
    o.precision(6);
    o << '(' << v.tcp.x() << ", " << v.tcp.y() << ", " << v.tcp.z() << ") in";
    return o.str();
  };
  if (v.carriage) {   // the carriage's axis (check_carriage), inches
    const auto& c = info.carriage;
    auto in = [](double x, const char* per) { return num(x) + " in" + per; };
    switch (v.kind) {
      case K::Position:
        return "the carriage would be at " + in(v.value, "") + ", outside " +
               (c ? "its travel [" + in(c->min, "") + ", " + in(c->max, "") + "]" : std::string("0 in (the robot has no [carriage])"));
      case K::Velocity:
        return "the carriage would move at " + in(v.value, "/s") + ", beyond its speed limit of " + in(v.limit, "/s") + programmed(fv_);
      case K::Acceleration:
      case K::Deceleration: {
        const bool dec = v.kind == K::Deceleration;
        return std::string("the carriage would ") + (dec ? "slow down at " : "speed up at ") + in(v.value, "/s²") + ", beyond its " +
               (dec ? "deceleration" : "acceleration") + " limit of " + in(v.limit, "/s²") + programmed(dec ? fd_ : fa_);
      }
      case K::VelocityStep:
        return "the carriage's velocity would change between two ticks at " + in(v.value, "/s²") + ", beyond the " +
               in(v.limit, "/s²") + " its acceleration and deceleration limits allow";
      case K::PositionStep:
        return "the carriage's position would change between two ticks as only an acceleration of " + in(v.value, "/s²") +
               " could make it (beyond the " + in(v.limit, "/s²") + " of its larger acceleration or deceleration limit)";
      default: break;
    }
    return "the carriage would break a limit";
  }
  switch (v.kind) {
    case K::Position: {
      const auto& a = info.actuators[v.axis];
      return actuator(v.axis) + " would be at " + in_units(a.unit, v.value, "") + ", outside [" +
             in_units(a.unit, a.min, "") + ", " + in_units(a.unit, a.max, "") + "]";
    }
    case K::Velocity: {
      const auto& a = info.actuators[v.axis];
      return actuator(v.axis) + " would move at " + in_units(a.unit, v.value, "/s") + ", beyond its speed limit of " +
             in_units(a.unit, v.limit, "/s") + programmed(fv_);
    }
    case K::Acceleration:
    case K::Deceleration: {
      const auto& a = info.actuators[v.axis];
      const bool dec = v.kind == K::Deceleration;
      return actuator(v.axis) + (dec ? " would slow down at " : " would speed up at ") + in_units(a.unit, v.value, "/s²") +
             ", beyond its " + (dec ? "deceleration" : "acceleration") + " limit of " + in_units(a.unit, v.limit, "/s²") +
             programmed(dec ? fd_ : fa_);
    }
    case K::VelocityStep: {
      const auto& a = info.actuators[v.axis];
      return actuator(v.axis) + "'s velocity would change between two ticks at " + in_units(a.unit, v.value, "/s²") +
             ", beyond the " + in_units(a.unit, v.limit, "/s²") + " its acceleration and deceleration limits allow" +
             (scaled_ ? " (the programmed fractions of its maxima)" : "");
    }
    case K::PositionStep: {
      const auto& a = info.actuators[v.axis];
      return actuator(v.axis) + "'s position would change between two ticks as only an acceleration of " +
             in_units(a.unit, v.value, "/s²") + " could make it, given the velocities at both (beyond the " +
             in_units(a.unit, v.limit, "/s²") + " of its larger acceleration or deceleration limit" +
             (scaled_ ? ", the programmed fraction of its maximum)" : ")");
    }
    case K::Joint: {
      const auto& j = info.joints[v.axis];
      return "joint " + std::to_string(v.axis + 1) + " (" + j.name + ") would be at " + in_units(j.unit, v.value, "") +
             ", outside [" + in_units(j.unit, j.min, "") + ", " + in_units(j.unit, j.max, "") + "]";
    }
    case K::Kinematics:
      if (v.status == kin::KinStatus::InvalidInput && v.axis < 0)
        return "the set point is malformed (it must have one position, velocity and acceleration per actuator, " +
               std::to_string(robot_->num_actuators()) + ")";
      return "the actuator values would correspond to no configuration of the arm (" + std::string(kin::status_name(v.status)) +
             (v.axis >= 0 ? ", axis " + std::to_string(v.axis + 1) : std::string()) + ")";
    case K::Workspace: {
      const kin::Box& w = *info.workspace;
      return "the TCP would leave the workspace: " + where() + " is outside x [" + num(w.min.x()) + ", " + num(w.max.x()) +
             "], y [" + num(w.min.y()) + ", " + num(w.max.y()) + "], z [" + num(w.min.z()) + ", " + num(w.max.z()) + "]";
    }
    case K::Obstacle:
      return "the TCP would enter obstacle '" + info.obstacles[v.axis].name + "' on the way to " + where();
  }
  return "a limit would be broken";
}

}  // namespace ups::plan

// The oracle: every set point against limits re-derived from the robot description. See oracle.hpp.
#include "oracle.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace ups::inv {

std::string Violation::text() const {
  std::ostringstream o;
  o.precision(17);
  o << what;
  if (axis >= 0) o << " of axis " << axis + 1;
  if (tick >= 0) o << " at tick " << tick;
  if (segment > 0) o << " (segment " << segment << ")";
  if (value != 0 || limit != 0) o << ": " << value << " against " << limit;
  if (!detail.empty()) o << "; " << detail;
  return o.str();
}

void Headroom::merge(const Headroom& o) {
  velocity = std::max(velocity, o.velocity);
  acceleration = std::max(acceleration, o.acceleration);
  step = std::max(step, o.step);
  trapezoid = std::max(trapezoid, o.trapezoid);
  joint_excess = std::max(joint_excess, o.joint_excess);
  space_excess = std::max(space_excess, o.space_excess);
  clearance = std::min(clearance, o.clearance);
}

bool chord_meets(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const kin::Box& box) {
  double t0 = 0, t1 = 1;
  for (int k = 0; k < 3; ++k) {
    const double d = b[k] - a[k];
    if (d == 0) {
      if (a[k] < box.min[k] || a[k] > box.max[k]) return false;
      continue;
    }
    double lo = (box.min[k] - a[k]) / d, hi = (box.max[k] - a[k]) / d;
    if (lo > hi) std::swap(lo, hi);
    t0 = std::max(t0, lo);
    t1 = std::min(t1, hi);
    if (t0 > t1) return false;
  }
  return true;
}

Oracle::Oracle(const kin::Robot& robot)
    : robot_(robot), info_(robot.info()), T_(robot.info().timing.tick_ms / 1000.0) {
  const int n = robot.num_actuators();
  abs_ = {kin::Vec(n), kin::Vec(n), kin::Vec(n)};
  m_ = kin::Vec(n);
  for (int i = 0; i < n; ++i) {
    const auto& a = info_.actuators[i];
    abs_.v[i] = a.vmax;
    abs_.a[i] = a.amax;
    abs_.d[i] = a.dmax;
    m_[i] = std::max(a.amax, a.dmax);
  }
  // The arm stands at home, at rest, before the first set point.
  prev_.tick = -1;
  prev_.q = robot.home();
  prev_.qd = kin::Vec::Zero(n);
  prev_.qdd = kin::Vec::Zero(n);
  phi_ = kin::Vec(robot.num_joints());
  if (const auto& cs = info_.carriage) {   // the carriage stands at home, at rest
    has_carriage_ = true;
    car_abs_ = {cs->vmax, cs->amax, cs->dmax};
    car_m_ = std::max(cs->amax, cs->dmax);
    prev_.carriage = cs->home;
  }
}

void Oracle::set_segment(int s, const Motion& m) {
  SegmentInfo& info = segments_[s];
  info.bounds = abs_;
  info.bounds.v *= m.modal.speed;
  info.bounds.a *= m.modal.acceleration;
  info.bounds.d *= m.modal.deceleration;
  info.single = m.target.kind;
  info.axis = m.target.axis;
  info.carriage = car_abs_;
  if (m.kind == plan::MotionKind::Carriage)
    info.carriage = {car_abs_.v * m.modal.speed, car_abs_.a * m.modal.acceleration, car_abs_.d * m.modal.deceleration};
}

void Oracle::absolute_from(long tick) {
  if (absolute_from_ < 0 || tick < absolute_from_) absolute_from_ = tick;
}

const kin::Vec* Oracle::start_phi(int s) const {
  auto it = start_phi_.find(s);
  return it == start_phi_.end() ? nullptr : &it->second;
}

void Oracle::add(Violation v) {
  ++count_;
  ++by_kind_[v.what];
  if (static_cast<int>(kept_.size()) < kKeep) kept_.push_back(std::move(v));
}

const Oracle::Bounds& Oracle::bounds_for(const rt::Command& c) const {
  if (c.segment <= 0 || c.blending || (absolute_from_ >= 0 && c.tick >= absolute_from_)) return abs_;
  auto it = segments_.find(c.segment);
  return it == segments_.end() ? abs_ : it->second.bounds;
}

void Oracle::one_axis(const rt::Command& c, int i, const Bounds& here, const Bounds& step, bool consecutive) {
  const auto& a = info_.actuators[i];
  const double q = c.q[i], v = c.qd[i], acc = c.qdd[i];
  if (!(q >= a.min && q <= a.max)) add({"position", c.tick, i, c.segment, q, q < a.min ? a.min : a.max, a.name});
  const double V = here.v[i];
  head_.velocity = std::max(head_.velocity, std::abs(v) / V);
  if (!(std::abs(v) <= V * (1 + kRelative))) add({"velocity", c.tick, i, c.segment, v, V, a.name});
  const double L = v * acc >= 0 ? here.a[i] : here.d[i];
  head_.acceleration = std::max(head_.acceleration, std::abs(acc) / L);
  if (!(std::abs(acc) <= L * (1 + kRelative)))
    add({v * acc >= 0 ? "acceleration" : "deceleration", c.tick, i, c.segment, acc, L, a.name});
  if (!consecutive) return;
  const double v0 = prev_.qd[i], v1 = v, A = step.a[i], D = step.d[i];
  double ratio;
  if (v0 * v1 >= 0) {
    const double grow = std::abs(v1) - std::abs(v0);
    ratio = std::abs(grow) / T_ / (grow >= 0 ? A : D);
  } else {
    ratio = (std::abs(v0) / D + std::abs(v1) / A) / T_;   // the fraction of the tick it needs
  }
  head_.step = std::max(head_.step, ratio);
  if (!(ratio <= 1 + kRelative))
    add({"velocity step", c.tick, i, c.segment, ratio, 1.0,
         a.name + ": from " + std::to_string(v0) + " to " + std::to_string(v1) + " (ratio to what the limits allow)"});
  if (prev_.tick < 0) return;   // the implicit rest before the first set point has no position step
  const double err = c.q[i] - prev_.q[i] - T_ * (v0 + v1) / 2;
  const double bound = m_[i] * T_ * T_ / 4;
  head_.trapezoid = std::max(head_.trapezoid, std::abs(err) / bound);
  if (!(std::abs(err) <= bound * (1 + 1e-9) + 1e-12))
    add({"position step", c.tick, i, c.segment, err, bound, a.name + ": q(k) − q(k−1) − T·(v0 + v1)/2"});
}

// The carriage's axis: the rules of one_axis with [carriage]'s limits (axis n in reports).
void Oracle::carriage_axis(const rt::Command& c, const CarriageBounds& here, const CarriageBounds& step, bool consecutive) {
  const kin::CarriageSpec& cs = *info_.carriage;
  const int axis = robot_.num_actuators();
  const double x = c.carriage, v = c.carriage_v, acc = c.carriage_a;
  if (!std::isfinite(x) || !std::isfinite(v) || !std::isfinite(acc)) {
    add({"carriage shape", c.tick, axis, c.segment, 0, 0, "the carriage's set point is not finite"});
    return;
  }
  if (!(x >= cs.min && x <= cs.max)) add({"carriage position", c.tick, axis, c.segment, x, x < cs.min ? cs.min : cs.max, "carriage"});
  head_.velocity = std::max(head_.velocity, std::abs(v) / here.v);
  if (!(std::abs(v) <= here.v * (1 + kRelative))) add({"carriage velocity", c.tick, axis, c.segment, v, here.v, "carriage"});
  const double L = v * acc >= 0 ? here.a : here.d;
  head_.acceleration = std::max(head_.acceleration, std::abs(acc) / L);
  if (!(std::abs(acc) <= L * (1 + kRelative)))
    add({v * acc >= 0 ? "carriage acceleration" : "carriage deceleration", c.tick, axis, c.segment, acc, L, "carriage"});
  if (!consecutive) return;
  const double v0 = prev_.carriage_v, v1 = v;
  double ratio;
  if (v0 * v1 >= 0) {
    const double grow = std::abs(v1) - std::abs(v0);
    ratio = std::abs(grow) / T_ / (grow >= 0 ? step.a : step.d);
  } else {
    ratio = (std::abs(v0) / step.d + std::abs(v1) / step.a) / T_;
  }
  head_.step = std::max(head_.step, ratio);
  if (!(ratio <= 1 + kRelative))
    add({"carriage velocity step", c.tick, axis, c.segment, ratio, 1.0,
         "carriage: from " + std::to_string(v0) + " to " + std::to_string(v1) + " (ratio to what the limits allow)"});
  if (prev_.tick >= 0) {
    const double err = x - prev_.carriage - T_ * (v0 + v1) / 2;
    const double bound = car_m_ * T_ * T_ / 4;
    head_.trapezoid = std::max(head_.trapezoid, std::abs(err) / bound);
    if (!(std::abs(err) <= bound * (1 + 1e-9) + 1e-12))
      add({"carriage position step", c.tick, axis, c.segment, err, bound, "carriage: c(k) − c(k−1) − T·(v0 + v1)/2"});
  }
  // Never both moving: the carriage moves with the arm at rest where it stood.
  if ((x != prev_.carriage || v != 0) && (c.q != prev_.q || !c.qd.isZero(0))) {
    if (absolute_from_ >= 0 && c.tick >= absolute_from_) {   // after an operator's request: a finding, counted
      if (overlaps_++ == 0) first_overlap_ = c.tick;
    } else {
      add({"carriage and arm", c.tick, axis, c.segment, x - prev_.carriage, 0, "the carriage moved while the arm moved"});
    }
  }
}

void Oracle::check(const rt::Command& c) {
  ++checked_;
  const int n = robot_.num_actuators();
  if (c.q.size() != n || c.qd.size() != n || c.qdd.size() != n || !c.q.allFinite() || !c.qd.allFinite() ||
      !c.qdd.allFinite()) {
    add({"shape", c.tick, -1, c.segment, 0, 0, "q, q̇, q̈ must have one finite value per actuator"});
    return;   // nothing else can be said of it; the previous set point stays the reference
  }
  // Ticks: consecutive, or a gap between two set points at rest at the same place.
  bool consecutive = true;
  if (c.tick != prev_.tick + 1) {
    const bool rest_gap = has_prev_ && c.tick > prev_.tick + 1 && prev_.qd.isZero(0) && c.qd.isZero(0) && c.q == prev_.q &&
                          prev_.carriage_v == 0 && c.carriage_v == 0 && c.carriage == prev_.carriage;
    if (!rest_gap)
      add({"ticks", c.tick, -1, c.segment, static_cast<double>(c.tick), static_cast<double>(prev_.tick + 1),
           has_prev_ ? "not the next tick, and not idle time at rest" : "the first set point is not tick 0"});
    consecutive = false;
    if (rest_gap) consecutive = true;   // the skipped ticks were at rest there: the step is from rest
  }

  const Bounds& here = bounds_for(c);
  // The step into c: the programmed limits when c is in a segment's own time and the previous
  // set point is in the same segment's own time or at rest.
  const bool prev_own = prev_.segment == c.segment && !prev_.blending;
  const bool from_rest = prev_.qd.isZero(0);
  const Bounds& step = (&here != &abs_ && (prev_own || from_rest) &&
                        !(absolute_from_ >= 0 && prev_.tick >= absolute_from_))
                           ? here
                           : abs_;
  for (int i = 0; i < n; ++i) one_axis(c, i, here, step, consecutive);
  if (has_carriage_) {   // the same choice of limits for the carriage's axis
    const auto own_seg = &here != &abs_ ? segments_.find(c.segment) : segments_.end();
    const CarriageBounds& ch = own_seg != segments_.end() ? own_seg->second.carriage : car_abs_;
    carriage_axis(c, ch, &step != &abs_ ? ch : car_abs_, consecutive);
  }

  // A single-actuator move moves one actuator.
  auto seg = segments_.find(c.segment);
  const bool own = c.segment > 0 && !c.blending;
  if (own && seg != segments_.end() && seg->second.single == Target::Kind::SingleActuator) {
    if (hold_segment_ != c.segment) {
      hold_segment_ = c.segment;
      hold_q_ = c.q;
    }
    for (int i = 0; i < n; ++i)
      if (i != seg->second.axis && (c.q[i] != hold_q_[i] || c.qd[i] != 0))
        add({"single axis", c.tick, i, c.segment, c.q[i], hold_q_[i],
             "move @" + std::to_string(seg->second.axis + 1) + " moved another actuator"});
  }

  // Where a single-joint move began: the set point at rest before its first own one — unless
  // an operator's request came first: a feed hold may bring the arm to rest short of the end of
  // the segment before (on its path), and the resumed run travels the rest of that path on its
  // way into this one, so the rest position is then not where this move began.
  if (own && seg != segments_.end() && seg->second.single == Target::Kind::SingleJoint && from_rest &&
      prev_.segment != c.segment && !start_phi_.count(c.segment) &&
      !(absolute_from_ >= 0 && prev_.tick >= absolute_from_)) {
    kin::Vec start(robot_.num_joints());
    if (seeded_) start_phi_[c.segment] = phi_;
    else if (robot_.direct(prev_.q, start)) start_phi_[c.segment] = start;
  }

  // Joints through the direct map.
  kin::Vec phi(robot_.num_joints());
  const kin::KinResult r = robot_.direct(c.q, phi, seeded_ ? &phi_ : nullptr);
  if (!r) {
    add({"direct kinematics", c.tick, r.axis, c.segment, 0, 0, std::string(kin::status_name(r.status))});
  } else {
    const auto& js = info_.joints;
    for (int j = 0; j < phi.size(); ++j) {
      const double excess = std::max(js[j].min - phi[j], phi[j] - js[j].max);
      head_.joint_excess = std::max(head_.joint_excess, excess);
      if (!(excess <= kJoint)) add({"joint", c.tick, j, c.segment, phi[j], phi[j] < js[j].min ? js[j].min : js[j].max, js[j].name});
    }
    phi_ = phi;
    seeded_ = true;
    // The TCP in the world: raised by the carriage (T_b^w(c) = Tz(c)·[base]).
    const Eigen::Vector3d tcp = robot_.forward(phi).translation() + Eigen::Vector3d(0, 0, has_carriage_ ? c.carriage : 0.0);
    if (info_.workspace) {
      const auto& w = *info_.workspace;
      double excess = -1e300;
      for (int k = 0; k < 3; ++k) excess = std::max({excess, w.min[k] - tcp[k], tcp[k] - w.max[k]});
      head_.space_excess = std::max(head_.space_excess, excess);
      if (!(excess <= kSpace)) {
        std::ostringstream o;
        o << "TCP (" << tcp.x() << ", " << tcp.y() << ", " << tcp.z() << ") in";
        add({"workspace", c.tick, -1, c.segment, excess, kSpace, o.str()});
      }
    }
    for (std::size_t b = 0; b < info_.obstacles.size(); ++b) {
      const auto& box = info_.obstacles[b];
      head_.clearance = std::min(head_.clearance, (tcp - tcp.cwiseMax(box.min).cwiseMin(box.max)).norm());
      if (has_tcp_ ? chord_meets(tcp_, tcp, box) : box.contains(tcp))
        add({"obstacle", c.tick, static_cast<int>(b), c.segment, 0, 0, "the TCP's chord meets " + box.name});
    }
    tcp_ = tcp;
    has_tcp_ = true;
  }
  prev_ = c;
  has_prev_ = true;
}

}  // namespace ups::inv

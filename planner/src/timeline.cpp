// Timeline: attach segments (blending them when allowed and within limits), sample, retire,
// end at rest. See ups/planner.hpp.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "carriage.hpp"
#include "cartesian_blend.hpp"
#include "ups/planner.hpp"

namespace ups::plan {

Timeline::Timeline(const kin::Robot& robot, const Vec& start_q)
    : limits_(robot), tick_(robot.info().timing.tick_ms / 1000.0), end_q_(start_q), end_carriage_(carriage_home(robot)) {}

long Timeline::end_tick() const {
  return std::max(rest_tick_, segments_.empty() ? 0L : segments_.back().end_tick());
}

namespace {

// The transition b from prev (ending its slew at tick B0 = b.start_tick) into next (starting
// its slew at B0 + Nb) against the absolute limits, at every tick it would replace and across
// both joins: the walk starts at tick B0 − 1 (the timeline as it is, so the velocity step into
// the transition is checked), covers the transition's ticks B0 .. B0 + Nb − 1 and ends at
// next's first own tick B0 + Nb (the step out of it). Everything after that is next's own
// set points, checked when it was planned.
bool blend_within_limits(const Limits& limits, const TimelineView& timeline, const BlendPiece& b, const Segment& next) {
  const double tick = limits.tick_seconds();
  Limits::Probe probe;
  probe.carriage = next.c0;
  Vec q, qd, qdd;
  const long b0 = b.start_tick;
  if (b0 >= 1) {
    const Setpoint before = timeline.at(b0 - 1);
    if (limits.check(before.q, before.qd, before.qdd, probe)) return false;
  }
  for (int k = 0; k < b.ticks; ++k) {
    b.eval(k * tick, q, qd, qdd);
    if (limits.check(q, qd, qdd, probe)) return false;
  }
  next.eval(next.blend_in_at * tick, q, qd, qdd);
  return !limits.check(q, qd, qdd, probe);
}

// The TCP at actuator values q (seeded by phi, which it updates); false if there is none.
bool tcp_at(const kin::Robot& robot, const Vec& q, Vec& phi, bool& seeded, Eigen::Vector3d& p) {
  Vec out(robot.num_joints());
  if (!robot.direct(q, out, seeded ? &phi : nullptr)) return false;
  phi = out;
  seeded = true;
  p = robot.forward(phi).translation();
  return true;
}

// The blend zone (modal `blendzone X` of the first segment): the transition may leave the
// programmed corner C (the TCP at the first segment's end) by at most X. It begins at the
// first tick of the first segment's deceleration (from the end of its slew on) whose TCP is
// within X of C, and ends at the last tick of the second segment's acceleration up to which
// every TCP is within X of C; it lasts the longer of the two pieces it replaces (the paper's
// max(Nd₁, Na₂) when both are whole phases), and every tick of it must keep its TCP within X
// of C, or there is no blend (the arm stops at the corner, as it does with X = 0).
bool zone_window(const Limits& limits, const Segment& prev, const Segment& next, int& from, int& to) {
  const double X = prev.blend_zone;
  const double tick = limits.tick_seconds();
  const kin::Robot& robot = limits.robot();
  Vec phi, q, qd, qdd;
  bool seeded = false;
  Eigen::Vector3d C, p;
  if (!tcp_at(robot, prev.q1, phi, seeded, C)) return false;
  const int np = prev.law.total_ticks();
  from = np;
  for (int k = prev.law.accel_ticks + prev.law.slew_ticks; k < np; ++k) {
    prev.eval(k * tick, q, qd, qdd, true);
    if (!tcp_at(robot, q, phi, seeded, p)) return false;
    if ((p - C).norm() <= X) {
      from = k;
      break;
    }
  }
  to = 0;
  seeded = false;
  for (int k = 1; k <= next.law.accel_ticks; ++k) {
    next.eval(k * tick, q, qd, qdd);
    if (!tcp_at(robot, q, phi, seeded, p)) return false;
    if ((p - C).norm() > X) break;
    to = k;
  }
  return from < np && to > 0;
}

bool blend_within_zone(const Limits& limits, const BlendPiece& b, const Segment& prev) {
  const double tick = limits.tick_seconds();
  const kin::Robot& robot = limits.robot();
  Vec phi, q, qd, qdd;
  bool seeded = false;
  Eigen::Vector3d C, p;
  if (!tcp_at(robot, prev.q1, phi, seeded, C)) return false;
  const double X = prev.blend_zone * (1 + 1e-9) + 1e-9;
  for (int k = 0; k < b.ticks; ++k) {
    b.eval(k * tick, q, qd, qdd);
    if (!tcp_at(robot, q, phi, seeded, p) || (p - C).norm() > X) return false;
  }
  return true;
}

// The timeline itself as the blending rule reads it.
struct SelfView final : TimelineView {
  explicit SelfView(const Timeline& t) : t(t) {}
  Setpoint at(long tick) const override { return t.sample(tick); }
  const Timeline& t;
};

}  // namespace

void blend_into(const Limits& limits, const TimelineView& timeline, Segment& prev, Segment& seg, long now_tick) {
  seg.blended_in = false;
  seg.blend_in_at = 0;
  // No blend into or out of a carriage move: the arm is at rest while the carriage moves.
  if (!(prev.continuous && prev.law.total_ticks() > 0 && seg.law.total_ticks() > 0 && prev.kind != MotionKind::Carriage &&
        seg.kind != MotionKind::Carriage))
    return;
  const double tick = limits.tick_seconds();
  // The paper's window: from the end of prev's slew to the start of seg's; a blend zone
  // moves both ends towards the corner.
  int from = prev.law.accel_ticks + prev.law.slew_ticks, to = seg.law.accel_ticks;
  const bool zoned = std::isfinite(prev.blend_zone);
  if (zoned && !zone_window(limits, prev, seg, from, to)) return;
  BlendPiece b;
  b.start_tick = prev.start_tick + from;
  b.ticks = std::max(prev.law.total_ticks() - from, to);
  if (now_tick > b.start_tick || b.ticks <= 0) return;
  // enable cartesianblend between two paths: the transition in Cartesian space over the same
  // window (cartesian_blend.cpp); if it cannot be solved, no blend, as when a check fails.
  const bool cartesian = prev.cartesian_blend && prev.path && seg.path && b.ticks >= 2;
  if (cartesian) {
    if (!cartesian_transition(limits.robot(), limits, prev, seg, from, to, b)) return;
  } else {
    Vec p0, v0, a0, p1, v1, a1;
    prev.eval(from * tick, p0, v0, a0, true);   // the side of the tick before
    seg.eval(to * tick, p1, v1, a1);
    b.fit(b.ticks * tick, p0, v0, a0, p1, v1, a1, prev.quintic_blend);
  }
  seg.blend_in_at = to;
  if (blend_within_limits(limits, timeline, b, seg) && (!zoned || blend_within_zone(limits, b, prev))) {
    seg.start_tick = b.start_tick + b.ticks - to;   // its own set points begin where the transition ends
    seg.blended_in = true;
    prev.blend_out = b;
  } else {
    seg.blend_in_at = 0;
  }
}

const Segment& Timeline::attach(Segment seg, long now_tick) {
  if (seg.q0.size() != end_q_.size() || seg.q0 != end_q_)
    throw PlanError(PlanError::Kind::Timeline, seg.loc, std::string(motion_word(seg.kind)) +
                                 ": the segment was planned from another position than where the timeline ends "
                                 "(it was stopped or changed since); plan it again");
  if (seg.c0 != end_carriage_)
    throw PlanError(PlanError::Kind::Timeline, seg.loc, std::string(motion_word(seg.kind)) +
                                 ": the segment was planned with the carriage elsewhere than where the timeline has it; "
                                 "plan it again");
  seg.index = next_index_;
  seg.start_tick = std::max(now_tick, end_tick());
  seg.blended_in = false;
  seg.blend_in_at = 0;
  seg.blend_out = BlendPiece{};
  if (!segments_.empty()) blend_into(limits_, SelfView(*this), segments_.back(), seg, now_tick);
  ++next_index_;
  end_q_ = seg.q1;
  end_carriage_ = seg.c1;
  segments_.push_back(std::move(seg));
  return segments_.back();
}

Setpoint Timeline::sample(long k) const {
  Setpoint sp = sample(static_cast<double>(k));
  sp.tick = k;
  return sp;
}

Setpoint Timeline::sample(double t) const {
  if (!std::isfinite(t)) throw std::invalid_argument("Timeline::sample: the time is not finite");
  Setpoint sp;
  sp.tick = static_cast<long>(std::floor(t));
  const int n = static_cast<int>(end_q_.size());
  sp.qd = Vec::Zero(n);
  sp.qdd = Vec::Zero(n);
  // The segment that owns time t: the last whose own time has begun.
  auto own_begin = [](const Segment& s) { return s.blended_in ? s.start_tick + s.blend_in_at : s.start_tick; };
  auto it = std::upper_bound(segments_.begin(), segments_.end(), t,
                             [&](double tt, const Segment& s) { return tt < static_cast<double>(own_begin(s)); });
  if (it == segments_.begin()) {
    sp.q = segments_.empty() ? end_q_ : segments_.front().q0;
    sp.carriage = segments_.empty() ? end_carriage_ : segments_.front().c0;
    return sp;
  }
  const Segment& s = *std::prev(it);
  const long own_end = s.blend_out.ticks > 0 ? s.blend_out.start_tick : s.end_tick();
  sp.carriage = s.c1;
  if (t < static_cast<double>(own_end)) {
    const double tau = (t - static_cast<double>(s.start_tick)) * tick_;
    s.eval(tau, sp.q, sp.qd, sp.qdd);
    s.carriage_at(tau, sp.carriage, sp.carriage_v, sp.carriage_a);
    sp.segment = s.index;
    return sp;
  }
  if (s.blend_out.ticks > 0 && t < static_cast<double>(s.blend_out.start_tick + s.blend_out.ticks)) {
    s.blend_out.eval((t - static_cast<double>(s.blend_out.start_tick)) * tick_, sp.q, sp.qd, sp.qdd);
    sp.segment = s.index;
    sp.blending = true;
    return sp;
  }
  sp.q = s.q1;   // at rest after the segment, before the next one starts
  return sp;
}

void Timeline::retire_before(long k) {
  // Keep the last segment always (it defines the rest position); a blended pair stays whole.
  while (segments_.size() > 1) {
    const Segment& s = segments_.front();
    const long done = s.blend_out.ticks > 0 ? s.blend_out.start_tick + s.blend_out.ticks : s.end_tick();
    if (done >= k) break;
    segments_.pop_front();
  }
}

void Timeline::rest_at(const Vec& q, long tick) { rest_at(q, tick, sample(tick).carriage); }

void Timeline::rest_at(const Vec& q, long tick, double carriage) {
  if (!std::isfinite(carriage)) throw std::invalid_argument("Timeline::rest_at: the carriage position must be finite");
  if (q.size() != limits_.robot().num_actuators() || !q.allFinite())
    throw std::invalid_argument("Timeline::rest_at: the rest position must have one finite value per actuator");
  segments_.clear();
  end_q_ = q;
  end_carriage_ = carriage;
  rest_tick_ = tick;
}

}  // namespace ups::plan

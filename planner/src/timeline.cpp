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

// The transition b from prev (ending its slew at tick B0 = b.start_tick) into next (starting
// its slew at B0 + Nb) against the absolute limits, at every tick it would replace and across
// both joins: the walk starts at tick B0 − 1 (the timeline as it is, so the velocity step into
// the transition is checked), covers the transition's ticks B0 .. B0 + Nb − 1 and ends at
// next's first own tick B0 + Nb (the step out of it). Everything after that is next's own
// set points, checked when it was planned.
bool Timeline::blend_within_limits(const BlendPiece& b, const Segment& next) const {
  Limits::Probe probe;
  probe.carriage = next.c0;
  Vec q, qd, qdd;
  const long b0 = b.start_tick;
  if (b0 >= 1) {
    const Setpoint before = sample(b0 - 1);
    if (limits_.check(before.q, before.qd, before.qdd, probe)) return false;
  }
  for (int k = 0; k < b.ticks; ++k) {
    b.eval(k * tick_, q, qd, qdd);
    if (limits_.check(q, qd, qdd, probe)) return false;
  }
  next.eval(next.law.accel_ticks * tick_, q, qd, qdd);
  return !limits_.check(q, qd, qdd, probe);
}

const Segment& Timeline::attach(Segment seg, long now_tick) {
  if (seg.q0.size() != end_q_.size() || seg.q0 != end_q_)
    throw PlanError(seg.loc, std::string(motion_word(seg.kind)) +
                                 ": the segment was planned from another position than where the timeline ends "
                                 "(it was stopped or changed since); plan it again");
  if (seg.c0 != end_carriage_)
    throw PlanError(seg.loc, std::string(motion_word(seg.kind)) +
                                 ": the segment was planned with the carriage elsewhere than where the timeline has it; "
                                 "plan it again");
  seg.index = next_index_;
  seg.start_tick = std::max(now_tick, end_tick());
  seg.blended_in = false;
  seg.blend_out = BlendPiece{};
  if (!segments_.empty()) {
    Segment& prev = segments_.back();
    // No blend into or out of a carriage move: the arm is at rest while the carriage moves.
    if (prev.continuous && now_tick <= prev.slew_end_tick() && prev.law.total_ticks() > 0 && seg.law.total_ticks() > 0 &&
        prev.kind != MotionKind::Carriage && seg.kind != MotionKind::Carriage) {
      BlendPiece b;
      b.start_tick = prev.slew_end_tick();
      b.ticks = std::max(prev.law.decel_ticks, seg.law.accel_ticks);
      Vec p0, v0, a0, p1, v1, a1;
      prev.eval((prev.law.accel_ticks + prev.law.slew_ticks) * tick_, p0, v0, a0, true);   // the slew's side
      seg.eval(seg.law.accel_ticks * tick_, p1, v1, a1);
      // enable cartesianblend between two paths: the transition in Cartesian space
      // (cartesian_blend.cpp); if it cannot be solved, no blend, as when a check fails.
      const bool cartesian = prev.cartesian_blend && prev.path && seg.path && b.ticks >= 2;
      if (b.ticks > 0 && !cartesian) b.fit(b.ticks * tick_, p0, v0, a0, p1, v1, a1, prev.quintic_blend);
      if (b.ticks > 0 && (!cartesian || cartesian_transition(limits_.robot(), limits_, prev, seg, b))) {
        if (blend_within_limits(b, seg)) {
          seg.start_tick = b.start_tick + b.ticks - seg.law.accel_ticks;   // its slew begins where the transition ends
          seg.blended_in = true;
          prev.blend_out = b;
        }
      }
    }
  }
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
  auto own_begin = [](const Segment& s) { return s.blended_in ? s.slew_begin_tick() : s.start_tick; };
  auto it = std::upper_bound(segments_.begin(), segments_.end(), t,
                             [&](double tt, const Segment& s) { return tt < static_cast<double>(own_begin(s)); });
  if (it == segments_.begin()) {
    sp.q = segments_.empty() ? end_q_ : segments_.front().q0;
    sp.carriage = segments_.empty() ? end_carriage_ : segments_.front().c0;
    return sp;
  }
  const Segment& s = *std::prev(it);
  const long own_end = s.blend_out.ticks > 0 ? s.slew_end_tick() : s.end_tick();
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

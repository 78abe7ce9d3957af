// Sampling a sequence of attached segments at a (fractional) tick: the rule of
// plan::Timeline::sample (ups/planner.hpp), over any random-access sequence of segments, so
// the motion core's fixed ring and the planning side's mirror sample exactly as the
// planner's Timeline does (the same arithmetic: set points bit for bit the same).
#pragma once

#include <cmath>
#include <cstddef>

#include "ups/drivers.hpp"
#include "ups/planner.hpp"

namespace ups::rt::detail {

// Blended in: its own set points begin where the transition ends (blend_in_at ticks after its
// start: the start of its slew for the paper's transition, earlier with a blend zone).
inline long own_begin(const plan::Segment& s) { return s.blended_in ? s.start_tick + s.blend_in_at : s.start_tick; }

/// `at(i)` gives the i-th segment (0 ≤ i < n), in time order; `end_q` and `end_c` are where
/// the sequence ends, the arm and the carriage (its rest position when empty). Fills q, q̇, q̈,
/// the carriage's c, ċ, c̈, the segment and the blending flag of c, as Timeline::sample does.
template <class At>
void sample_segments(std::size_t n, At at, const kin::Vec& end_q, double end_c, double tick, double t, Command& c) {
  const int axes = static_cast<int>(end_q.size());
  c.qd = kin::Vec::Zero(axes);
  c.qdd = kin::Vec::Zero(axes);
  c.segment = 0;
  c.blending = false;
  c.carriage = end_c;
  c.carriage_v = 0;
  c.carriage_a = 0;
  // The segment that owns time t: the last whose own time has begun (upper bound).
  std::size_t lo = 0, hi = n;
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (t < static_cast<double>(own_begin(at(mid)))) hi = mid;
    else lo = mid + 1;
  }
  if (lo == 0) {
    c.q = n == 0 ? end_q : at(0).q0;
    if (n > 0) c.carriage = at(0).c0;
    return;
  }
  const plan::Segment& s = at(lo - 1);
  const long own_end = s.blend_out.ticks > 0 ? s.blend_out.start_tick : s.end_tick();
  c.carriage = s.c1;
  if (t < static_cast<double>(own_end)) {
    const double tau = (t - static_cast<double>(s.start_tick)) * tick;
    s.eval(tau, c.q, c.qd, c.qdd);
    s.carriage_at(tau, c.carriage, c.carriage_v, c.carriage_a);
    c.segment = s.index;
    return;
  }
  if (s.blend_out.ticks > 0 && t < static_cast<double>(s.blend_out.start_tick + s.blend_out.ticks)) {
    s.blend_out.eval((t - static_cast<double>(s.blend_out.start_tick)) * tick, c.q, c.qd, c.qdd);
    c.segment = s.index;
    c.blending = true;
    return;
  }
  c.q = s.q1;   // at rest after the segment, before the next one starts
}

}  // namespace ups::rt::detail

// Shared by the fuzz targets: a checked abort, and the timeline check of planned motion.
//
// A fuzz target is one function, LLVMFuzzerTestOneInput(data, size), that must return for
// every input. It fails by crashing: a sanitizer report, an uncaught exception (std::terminate),
// or FUZZ_CHECK — a property of the result that must hold, whose failure prints what was
// wrong and aborts. The same function runs under libFuzzer (build-fuzz/) and under the replay
// driver of the normal suite (replay_main.cpp), which feeds it the seeds and regressions.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::fuzz {

[[noreturn]] inline void check_failed(const char* what, const std::string& detail, const char* file, int line) {
  std::fprintf(stderr, "%s:%d: FUZZ_CHECK failed: %s\n  %s\n", file, line, what, detail.c_str());
  std::abort();
}
#define FUZZ_CHECK(cond, detail)                                             \
  do {                                                                       \
    if (!(cond)) ::ups::fuzz::check_failed(#cond, (detail), __FILE__, __LINE__); \
  } while (0)

inline std::string vec_text(const kin::Vec& v) {
  std::string s = "(";
  for (int i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + ")";
}

inline bool finite(const kin::Vec& v) { return v.allFinite(); }

/// The law of every accepted motion (docs/architecture.md: one place decides what is out of
/// limits, and it accepted this timeline): at every sampled tick the set point is finite and
/// within the actuators' travel. Samples every segment's start, phase boundaries and end,
/// plus up to `per_segment` evenly spaced ticks inside it.
inline void check_timeline(const plan::Planner& planner, int per_segment = 48) {
  const kin::Robot& robot = planner.robot();
  std::vector<long> ticks;
  for (const auto& s : planner.segments()) {
    const long a = s.start_tick, b = s.end_tick();
    ticks.insert(ticks.end(), {a, s.slew_begin_tick(), s.slew_end_tick(), b, b + 1});
    const long n = std::max<long>(1, std::min<long>(per_segment, b - a));
    for (long k = 0; k <= n; ++k) ticks.push_back(a + (b - a) * k / n);
  }
  std::sort(ticks.begin(), ticks.end());
  ticks.erase(std::unique(ticks.begin(), ticks.end()), ticks.end());
  for (long k : ticks) {
    if (k < 0) continue;
    const plan::Setpoint sp = planner.sample(k);
    FUZZ_CHECK(finite(sp.q) && finite(sp.qd) && finite(sp.qdd),
               "tick " + std::to_string(k) + ": q " + vec_text(sp.q) + " qd " + vec_text(sp.qd));
    const int axis = robot.actuator_out_of_limits(sp.q, 1e-6);
    FUZZ_CHECK(axis < 0, "tick " + std::to_string(k) + ": actuator " + std::to_string(axis + 1) +
                             " beyond its travel in an accepted motion: q " + vec_text(sp.q));
  }
}

}  // namespace ups::fuzz

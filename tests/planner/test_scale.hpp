// The share of a randomized test's fixed seed range that a tree runs: all of it, or the first
// UPS_TEST_SCALE of it (0 < s < 1) where the test preset sets it (the sanitizer tree, whose
// code runs several times slower). The same programs, fewer of them; never fewer than one.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace ups::test {

inline double scale() {
  const char* env = std::getenv("UPS_TEST_SCALE");
  const double s = env ? std::atof(env) : 1.0;
  return s > 0 && s < 1 ? s : 1.0;
}
/// How many of a range of n seeds run.
inline unsigned scaled(unsigned n) { return std::max(1u, static_cast<unsigned>(std::ceil(n * scale()))); }
/// What a count over all n seeds must exceed, for the share of them that runs.
inline double share(double n) { return n * scale(); }

}  // namespace ups::test

// The actuator curve of Cartesian paths (path.hpp): Hermite cubics whose tangents pass the
// Fritsch–Carlson limiter stay, on every interval, between the interval's two node values —
// checked on the polynomial itself, without the round-off clamp PathTable::eval adds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "path.hpp"

using namespace ups;

namespace {

// The cubic Hermite of path.hpp on interval k at u ∈ [0, 1], written out again here.
double hermite(const std::vector<kin::Vec>& Q, const std::vector<kin::Vec>& m, int k, int i, double u) {
  const double h = 1.0 / (static_cast<double>(Q.size()) - 1);
  const double u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * Q[k][i] + (u3 - 2 * u2 + u) * h * m[k][i] + (-2 * u3 + 3 * u2) * Q[k + 1][i] +
         (u3 - u2) * h * m[k + 1][i];
}

// Node sequences of the kinds a path's inverse kinematics produces: smooth with extrema,
// resting on a limit for a while (a clamped redundancy), kinked, steep, and noisy.
std::vector<kin::Vec> nodes(std::mt19937& rng, int n) {
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<kin::Vec> Q(n + 1, kin::Vec(5));
  const double f = 1 + 6 * U(rng), ph = 6.3 * U(rng), lim = U(rng) - 0.5, kink = U(rng);
  for (int k = 0; k <= n; ++k) {
    const double s = static_cast<double>(k) / n;
    Q[k][0] = std::sin(f * s + ph);                                // extrema between nodes
    Q[k][1] = std::max(lim, std::sin(f * s + ph));                 // flat on a "limit", then leaves it
    Q[k][2] = std::abs(s - kink);                                   // a kink
    Q[k][3] = std::tanh(40 * (s - kink));                          // steep step
    Q[k][4] = std::sin(f * s) + 1e-3 * (U(rng) - 0.5);             // noisy
  }
  return Q;
}

}  // namespace

TEST(PathHull, EveryIntervalStaysBetweenItsNodeValues) {
  std::mt19937 rng(5);
  long intervals = 0, limited = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 2 + static_cast<int>(rng() % 120);
    const auto Q = nodes(rng, n);
    const auto m = plan::hull_tangents(Q);
    ASSERT_EQ(m.size(), Q.size());
    for (int k = 0; k < n; ++k)
      for (int i = 0; i < 5; ++i) {
        ++intervals;
        const double lo = std::min(Q[k][i], Q[k + 1][i]), hi = std::max(Q[k][i], Q[k + 1][i]);
        const double eps = 1e-14 * (1 + std::abs(lo) + std::abs(hi));
        for (int j = 0; j <= 64; ++j) {
          const double q = hermite(Q, m, k, i, j / 64.0);
          ASSERT_GE(q, lo - eps) << "trial " << trial << " interval " << k << " component " << i;
          ASSERT_LE(q, hi + eps) << "trial " << trial << " interval " << k << " component " << i;
        }
        if (m[k][i] == 0) ++limited;
      }
  }
  EXPECT_GT(limited, 1000);   // the limiter did act (extrema, flats, kinks)
  EXPECT_GT(intervals, 50000);
}

TEST(PathHull, MonotoneSmoothNodesKeepTheirFourthOrderTangents) {
  // Where nothing needs limiting the curve is the fourth-order one: tangents are the central
  // differences, and the curve follows a smooth monotone function to O(h⁴).
  for (int n : {40, 80, 160}) {
    std::vector<kin::Vec> Q(n + 1, kin::Vec(1));
    auto f = [](double s) { return s + 0.3 * std::sin(2 * s); };   // f' = 1 + 0.6 cos(2s) > 0
    for (int k = 0; k <= n; ++k) Q[k][0] = f(static_cast<double>(k) / n);
    const auto m = plan::hull_tangents(Q);
    const double h = 1.0 / n;
    for (int k = 2; k <= n - 2; ++k)
      EXPECT_DOUBLE_EQ(m[k][0], (-Q[k + 2][0] + 8 * Q[k + 1][0] - 8 * Q[k - 1][0] + Q[k - 2][0]) / (12 * h)) << k;
    double err = 0;
    for (int k = 2; k < n - 2; ++k)
      for (int j = 0; j <= 16; ++j) err = std::max(err, std::abs(hermite(Q, m, k, 0, j / 16.0) - f((k + j / 16.0) * h)));
    EXPECT_LT(err, 0.1 * std::pow(h, 4)) << n;
  }
}

TEST(PathHull, TheTableStartsAndEndsOnItsNodesExactly) {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 50; ++trial) {
    plan::PathTable t;
    t.q = nodes(rng, 33 + trial);
    t.dq = plan::hull_tangents(t.q);
    kin::Vec q, qd, qdd;
    t.eval(0.0, 1, 0, q, qd, qdd);
    EXPECT_EQ(q, t.q.front());
    t.eval(1.0, 1, 0, q, qd, qdd);
    EXPECT_EQ(q, t.q.back());
    const int n = static_cast<int>(t.q.size()) - 1;
    for (int k = 0; k <= n; ++k) {
      t.eval(static_cast<double>(k) / n, 1, 0, q, qd, qdd);
      EXPECT_LT((q - t.q[k]).cwiseAbs().maxCoeff(), 1e-14) << k;
    }
  }
}

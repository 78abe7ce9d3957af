// Time-optimal path parameterization by reachability analysis. The law and the proofs of the
// margins are in topp.hpp.
#include "topp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ups::plan {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The bounds on u of one interval at a given x: u ≤ P_k + R_k·x, u ≥ p_k + r_k·x, and x ≤ cap.
struct Lines {
  static constexpr int kMax = 2 * kin::kMaxAxes + 2;
  double P[kMax], R[kMax], p[kMax], r[kMax];
  int nu = 0, nl = 0;
  double cap = kInf;
  void upper(double a, double b) { P[nu] = a, R[nu] = b, ++nu; }
  void lower(double a, double b) { p[nl] = a, r[nl] = b, ++nl; }
  // B·x + C·u within [L, H].
  void add(double B, double C, double L, double H) {
    const double scale = std::abs(B) + std::abs(C);
    if (scale == 0) return;
    if (std::abs(C) <= 1e-13 * scale) {   // a bound on x alone (x ≥ 0: only B > 0 with H, B < 0 with L)
      if (B > 0) cap = std::min(cap, H / B);
      if (B < 0) cap = std::min(cap, L / B);
      return;
    }
    if (C > 0) {
      upper(H / C, -B / C);
      lower(L / C, -B / C);
    } else {
      upper(L / C, -B / C);
      lower(H / C, -B / C);
    }
  }
  void min_upper(double x, double& v, int& k) const {
    v = kInf, k = -1;
    for (int i = 0; i < nu; ++i) {
      const double y = P[i] + R[i] * x;
      if (y < v) v = y, k = i;
    }
  }
  void max_lower(double x, double& v, int& k) const {
    v = -kInf, k = -1;
    for (int i = 0; i < nl; ++i) {
      const double y = p[i] + r[i] * x;
      if (y > v) v = y, k = i;
    }
  }
  // The largest x in [0, cap] with max lower ≤ min upper (0 is feasible by construction).
  double max_x() const {
    double x = cap;
    if (!std::isfinite(x)) x = 1e30;
    for (int it = 0; it < 4 * kMax + 8; ++it) {
      double U, L;
      int ku, kl;
      min_upper(x, U, ku);
      max_lower(x, L, kl);
      if (U >= L - 1e-12 * (std::abs(U) + std::abs(L))) return x;
      if (ku < 0 || kl < 0) return x;
      const double slope = r[kl] - R[ku];   // > 0: the gap closes as x grows
      if (!(slope > 0)) return 0;
      const double root = (P[ku] - p[kl]) / slope;
      if (!(root < x)) return std::max(0.0, std::min(x, root));
      x = std::max(0.0, root);
      if (x == 0) return 0;
    }
    return x;
  }
};

// The constraints of interval j, with its end bound x + 2Δu ∈ [0, knext].
void interval_lines(const ToppProblem& pb, int j, double knext, Lines& L) {
  L.nu = L.nl = 0;
  L.cap = pb.xcap[j];
  const double d2 = 2 * pb.delta[j];
  const double kn = std::min(knext, pb.xcap[j]);
  L.upper(kn / d2, -1 / d2);   // x + 2Δu ≤ K_{j+1} (and the end speed)
  L.lower(0, -1 / d2);         // x + 2Δu ≥ 0
  for (int i = 0; i < pb.n; ++i) {
    const ToppProblem::Row& w = pb.rows[static_cast<std::size_t>(j) * pb.n + i];
    const double mu = pb.mu[static_cast<std::size_t>(j) * pb.n + i];
    if (w.a0 == 0 && w.b0 == 0 && w.a1 == 0 && w.b1 == 0) continue;
    L.add(w.b0, w.a0, w.lo0 + mu, w.hi0 - mu);                 // start: σ(q''·x + q'·u)
    L.add(w.b1, w.a1 + d2 * w.b1, w.lo1 + mu, w.hi1 - mu);     // end: σ(q''·(x + 2Δu) + q'·u)
  }
}

}  // namespace

bool ToppProblem::feasible(int j, double x, double u, double tol) const {
  const double x1 = x + 2 * delta[j] * u;
  if (x < -tol * xcap[j] || x1 < -tol * std::max(1.0, x)) return false;
  if (x > xcap[j] * (1 + tol) || x1 > xcap[j] * (1 + tol)) return false;
  for (int i = 0; i < n; ++i) {
    const Row& w = rows[static_cast<std::size_t>(j) * n + i];
    const double f0 = w.b0 * x + w.a0 * u, f1 = w.b1 * x1 + w.a1 * u;
    const double s = tol * std::max(w.hi, -w.lo);
    if (f0 > w.hi0 + s || f1 > w.hi1 + s || f0 < w.lo0 - s || f1 < w.lo1 - s) return false;
  }
  return true;
}

ToppProblem topp_problem(const PathTable& path, const Limits& limits, double linear_speed, double angular_speed,
                         int refine, double margin) {
  const int N = static_cast<int>(path.q.size()) - 1;
  const int n = static_cast<int>(path.q.front().size());
  const double h = 1.0 / N;
  refine = std::max(1, refine);
  std::vector<ToppProblem::Piece> pieces;
  pieces.reserve(static_cast<std::size_t>(N) * (refine + 2));
  std::vector<double> cut;
  for (int k = 0; k < N; ++k) {
    cut.clear();
    for (int l = 1; l < refine; ++l) cut.push_back(static_cast<double>(l) / refine);
    // The zeros of every q'_i inside the node interval (q' is a quadratic in w there).
    for (int i = 0; i < n; ++i) {
      const double p0 = path.q[k][i], p1 = path.q[k + 1][i], m0 = h * path.dq[k][i], m1 = h * path.dq[k + 1][i];
      const double c1 = m0, c2 = -3 * p0 - 2 * m0 + 3 * p1 - m1, c3 = 2 * p0 + m0 - 2 * p1 + m1;
      const double A = 3 * c3, B = 2 * c2, C = c1;   // A·w² + B·w + C
      if (std::abs(A) < 1e-300) {
        if (B != 0) cut.push_back(-C / B);
        continue;
      }
      const double disc = B * B - 4 * A * C;
      if (disc < 0) continue;
      const double q = -0.5 * (B + std::copysign(std::sqrt(disc), B));
      cut.push_back(q / A);
      if (q != 0) cut.push_back(C / q);
    }
    std::sort(cut.begin(), cut.end());
    double w0 = 0;
    for (double w : cut) {
      if (!(w > w0 + 1e-9 && w < 1 - 1e-9)) continue;
      pieces.push_back({k, w0, w});
      w0 = w;
    }
    pieces.push_back({k, w0, 1.0});
  }
  return topp_problem(path, limits, linear_speed, angular_speed, std::move(pieces), margin);
}

ToppProblem topp_problem(const PathTable& path, const Limits& limits, double linear_speed, double angular_speed,
                         std::vector<ToppProblem::Piece> pieces, double margin) {
  ToppProblem pb;
  const int N = static_cast<int>(path.q.size()) - 1;
  const int n = static_cast<int>(path.q.front().size());
  const double h = 1.0 / N;
  pb.n = n;
  pb.M = static_cast<int>(pieces.size());
  pb.pieces = std::move(pieces);
  pb.s.resize(pb.M + 1);
  pb.delta.resize(pb.M);
  for (int j = 0; j < pb.M; ++j) {
    const auto& p = pb.pieces[j];
    pb.s[j] = (p.cell + p.w0) * h;
    pb.delta[j] = (p.w1 - p.w0) * h;
  }
  pb.s[0] = 0;
  pb.s[pb.M] = 1;
  pb.rows.resize(static_cast<std::size_t>(pb.M) * n);
  pb.xcap.assign(pb.M, kInf);
  pb.mu.assign(pb.rows.size(), 0.0);
  const Vec V = limits.vmax() * margin, A = limits.amax() * margin, D = limits.dmax() * margin;
  for (int j = 0; j < pb.M; ++j) {
    const int k = pb.pieces[j].cell;
    const double w0 = pb.pieces[j].w0, w1 = pb.pieces[j].w1;
    // The tool: the larger node value over the node interval.
    if (linear_speed > 0 && !path.lin.empty()) {
      const double l = std::max(path.lin[k], path.lin[k + 1]);
      if (l > 0) pb.xcap[j] = std::min(pb.xcap[j], std::pow(linear_speed * margin / l, 2));
    }
    if (angular_speed > 0 && !path.ang.empty()) {
      const double a = std::max(path.ang[k], path.ang[k + 1]);
      if (a > 0) pb.xcap[j] = std::min(pb.xcap[j], std::pow(angular_speed * margin / a, 2));
    }
    for (int i = 0; i < n; ++i) {
      // q on the node interval as c0 + c1·w + c2·w² + c3·w³, w = (s − s_k)/h ∈ [0, 1].
      const double p0 = path.q[k][i], p1 = path.q[k + 1][i], m0 = h * path.dq[k][i], m1 = h * path.dq[k + 1][i];
      const double c1 = m0, c2 = -3 * p0 - 2 * m0 + 3 * p1 - m1, c3 = 2 * p0 + m0 - 2 * p1 + m1;
      auto d1 = [&](double w) { return (c1 + 2 * c2 * w + 3 * c3 * w * w) / h; };
      auto d2 = [&](double w) { return (2 * c2 + 6 * c3 * w) / (h * h); };
      const double a0 = d1(w0), a1 = d1(w1);
      // Extremes of q' on [w0, w1]: the ends and the vertex of the quadratic.
      double lo = std::min(a0, a1), hi = std::max(a0, a1);
      if (c3 != 0) {
        const double wv = -c2 / (3 * c3);
        if (wv > w0 && wv < w1) {
          const double av = d1(wv);
          lo = std::min(lo, av);
          hi = std::max(hi, av);
        }
      }
      const double peak = std::max(std::abs(lo), std::abs(hi));
      if (peak > 0) pb.xcap[j] = std::min(pb.xcap[j], V[i] * V[i] / (peak * peak));
      ToppProblem::Row& w = pb.rows[static_cast<std::size_t>(j) * n + i];
      // The sign of q' inside the interval (the grid has a point at every zero of q'); a
      // zero within round-off of an end counts as that end's.
      const double zero = 1e-9 * (std::abs(c1) + std::abs(c2) + std::abs(c3)) / h;
      const double mid = d1((w0 + w1) / 2);
      double sigma = 1;
      const double m = std::min(A[i], D[i]);
      if (lo > -zero && mid > 0) {
        w.lo = -D[i], w.hi = A[i];
      } else if (hi < zero && mid < 0) {
        sigma = -1;
        w.lo = -D[i], w.hi = A[i];
      } else {   // q' changes sign inside (not expected) or is flat: the smaller limit both ways
        w.lo = -m, w.hi = m;
      }
      w.lo0 = w.lo1 = w.lo, w.hi0 = w.hi1 = w.hi;
      if (std::abs(a0) <= zero) w.lo0 = -m, w.hi0 = m;   // at rest at this end
      if (std::abs(a1) <= zero) w.lo1 = -m, w.hi1 = m;
      w.a0 = sigma * a0, w.a1 = sigma * a1, w.b0 = sigma * d2(w0), w.b1 = sigma * d2(w1);
      w.jerk = std::abs(6 * c3) / (h * h * h);
    }
  }
  return pb;
}

std::vector<ToppProblem::Piece> topp_refine(const ToppProblem& pb, const ToppSolution& sol, double variation) {
  std::vector<ToppProblem::Piece> out;
  out.reserve(pb.pieces.size());
  std::vector<int> parts(pb.M, 1);
  long total = 0;
  for (int j = 0; j < pb.M; ++j) {
    const double x = sol.x[j], u = sol.u[j], x1 = x + 2 * pb.delta[j] * u;
    double worst = 0;
    for (int i = 0; i < pb.n; ++i) {
      const ToppProblem::Row& w = pb.rows[static_cast<std::size_t>(j) * pb.n + i];
      const double f0 = w.b0 * x + w.a0 * u, f1 = w.b1 * x1 + w.a1 * u;
      if (!(w.hi > 0) || !(w.lo < 0)) continue;
      // Only a bound that is (nearly) reached at one end counts: the fall-off to the other end,
      // as a share of that bound.
      if (std::max(f0, f1) > 0.98 * w.hi) worst = std::max(worst, std::abs(f1 - f0) / w.hi);
      if (std::min(f0, f1) < 0.98 * w.lo) worst = std::max(worst, std::abs(f1 - f0) / -w.lo);
    }
    parts[j] = std::clamp(static_cast<int>(std::ceil(worst / variation)), 1, 64);
    total += parts[j];
  }
  // A bounded problem: at most kMaxIntervals intervals (memory and planning time), the
  // splits scaled down to fit.
  constexpr long kMaxIntervals = 50000;
  const double scale = total > kMaxIntervals ? static_cast<double>(kMaxIntervals - pb.M) / (total - pb.M) : 1.0;
  for (int j = 0; j < pb.M; ++j) {
    const int k = scale < 1 ? 1 + static_cast<int>((parts[j] - 1) * std::max(0.0, scale)) : parts[j];
    const auto& p = pb.pieces[j];
    for (int l = 0; l < k; ++l)
      out.push_back({p.cell, p.w0 + (p.w1 - p.w0) * l / k, l + 1 == k ? p.w1 : p.w0 + (p.w1 - p.w0) * (l + 1) / k});
  }
  return out;
}

ToppSolution topp_path(const PathTable& path, const Limits& limits, double linear_speed, double angular_speed,
                       int refine, double margin, ToppProblem& pb) {
  pb = topp_problem(path, limits, linear_speed, angular_speed, refine, margin);
  for (int round = 0; round < 2; ++round) {
    const ToppSolution sol = topp_solve(pb);
    if (!sol.ok) return sol;
    std::vector<ToppProblem::Piece> finer = topp_refine(pb, sol, 0.01);
    if (finer.size() == pb.pieces.size()) break;
    pb = topp_problem(path, limits, linear_speed, angular_speed, std::move(finer), margin);
  }
  return topp_solve_proven(pb);
}

ToppSolution topp_solve(const ToppProblem& pb) {
  ToppSolution sol;
  const int M = pb.M;
  std::vector<double> K(M + 1, 0.0);
  Lines L;
  K[M] = 0;   // at rest at the end
  for (int j = M - 1; j >= 0; --j) {
    interval_lines(pb, j, K[j + 1], L);
    K[j] = L.max_x();
  }
  sol.x.assign(M + 1, 0.0);
  sol.u.assign(M, 0.0);
  sol.t.assign(M + 1, 0.0);
  for (int j = 0; j < M; ++j) {
    const double d2 = 2 * pb.delta[j];
    interval_lines(pb, j, K[j + 1], L);
    const double x = std::min(sol.x[j], K[j]);
    double U, Lo;
    int ku, kl;
    L.min_upper(x, U, ku);
    L.max_lower(x, Lo, kl);
    double u = std::max(U, Lo);   // U ≥ Lo for x in K_j; round-off only otherwise
    if (j == M - 1) u = -x / d2;  // land exactly at rest
    sol.u[j] = u;
    sol.x[j + 1] = j == M - 1 ? 0.0 : std::clamp(x + d2 * u, 0.0, K[j + 1]);
    sol.x[j] = x;
  }
  double t = 0;
  for (int j = 0; j < M; ++j) {
    const double v = std::sqrt(sol.x[j]) + std::sqrt(sol.x[j + 1]);
    if (!(v > 0)) return sol;   // stuck: no motion possible (ok = false)
    t += 2 * pb.delta[j] / v;
    sol.t[j + 1] = t;
  }
  sol.duration = t;
  sol.ok = std::isfinite(t);
  return sol;
}

ToppSolution topp_solve_proven(ToppProblem& pb) {
  ToppSolution sol;
  for (int round = 0; round < 8; ++round) {
    sol = topp_solve(pb);
    if (!sol.ok) return sol;
    bool again = false;
    for (int j = 0; j < pb.M; ++j) {
      const double x = sol.x[j], u = sol.u[j], x1 = x + 2 * pb.delta[j] * u;
      for (int i = 0; i < pb.n; ++i) {
        const std::size_t r = static_cast<std::size_t>(j) * pb.n + i;
        const ToppProblem::Row& w = pb.rows[r];
        const double need = 5 * std::abs(u) * w.jerk * pb.delta[j] * pb.delta[j] / 8;
        if (need <= pb.mu[r]) continue;   // imposed already
        const double f0 = w.b0 * x + w.a0 * u, f1 = w.b1 * x1 + w.a1 * u;
        if (f0 + need <= w.hi0 && f1 + need <= w.hi1 && f0 - need >= w.lo0 && f1 - need >= w.lo1) continue;   // leaves the margin anyway
        pb.mu[r] = std::min(1.5 * need, 0.5 * std::min({w.hi0, w.hi1, -w.lo0, -w.lo1}));
        again = true;
      }
    }
    if (!again) return sol;
  }
  sol.ok = false;   // the margins did not settle (not seen): the caller falls back
  return sol;
}

std::shared_ptr<const OptimalTiming> topp_timing(const ToppSolution& sol, const ToppProblem& pb, int ticks, double tick) {
  auto out = std::make_shared<OptimalTiming>();
  const int M = static_cast<int>(sol.u.size());
  const double T = ticks * tick;
  const double f = T / sol.duration;   // ≥ 1: whole ticks
  out->t.resize(M + 1);
  out->s.resize(M + 1);
  out->sd.resize(M + 1);
  out->sdd.resize(M);
  for (int j = 0; j <= M; ++j) {
    out->t[j] = sol.t[j] * f;
    out->s[j] = pb.s[j];
    out->sd[j] = std::sqrt(sol.x[j]) / f;
    if (j < M) out->sdd[j] = sol.u[j] / (f * f);
  }
  out->t[M] = T;
  out->stretch = f;
  out->switching.assign(M, 0);
  for (int j = 0; j < M; ++j) {
    const double x = sol.x[j], u = sol.u[j], x1 = sol.x[j + 1];
    // On the speed limit: at the cap at both ends (the end's cap is the smaller of the two
    // intervals' that meet there).
    const double cap1 = j + 1 < M ? std::min(pb.xcap[j], pb.xcap[j + 1]) : pb.xcap[j];
    bool active = x >= pb.xcap[j] * (1 - 1e-6) && x1 >= cap1 * (1 - 1e-6);
    for (int i = 0; !active && i < pb.n; ++i) {
      const std::size_t r = static_cast<std::size_t>(j) * pb.n + i;
      const ToppProblem::Row& w = pb.rows[r];
      const double f0 = w.b0 * x + w.a0 * u, f1 = w.b1 * (x + 2 * pb.delta[j] * u) + w.a1 * u;
      const double tol = 1e-6 * std::max(w.hi, -w.lo), mu = pb.mu[r];
      active = f0 >= w.hi0 - mu - tol || f1 >= w.hi1 - mu - tol || f0 <= w.lo0 + mu + tol || f1 <= w.lo1 + mu + tol;
    }
    out->switching[j] = !active;
  }
  return out;
}

void OptimalTiming::eval(double tt, double& s_, double& sd_, double& sdd_, bool left) const {
  const int M = static_cast<int>(sdd.size());
  const double T = t.back();
  if (tt > T || (tt == T && !left)) {
    s_ = 1.0, sd_ = sdd_ = 0;
    return;
  }
  if (tt <= 0) {
    s_ = sd_ = sdd_ = 0;
    return;
  }
  // The interval j with t_j ≤ tt < t_{j+1} (left: t_j < tt ≤ t_{j+1}).
  int j;
  if (left)
    j = static_cast<int>(std::lower_bound(t.begin(), t.end(), tt) - t.begin()) - 1;
  else
    j = static_cast<int>(std::upper_bound(t.begin(), t.end(), tt) - t.begin()) - 1;
  j = std::clamp(j, 0, M - 1);
  const double tau = tt - t[j];
  sdd_ = sdd[j];
  sd_ = std::max(0.0, sd[j] + sdd[j] * tau);
  s_ = std::clamp(s[j] + sd[j] * tau + sdd[j] * tau * tau / 2, s[j], s[j + 1]);
}

}  // namespace ups::plan

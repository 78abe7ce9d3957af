// Numeric inverse kinematics for a serial chain: damped Newton (Levenberg-Marquardt) with
// joint limits and restarts, then — only if it found nothing — NLopt SLSQP from the same
// starts. These are TRAC-IK's two solvers (Beeson & Ames, 2015), run one after the other on
// the caller's thread and bounded by iteration counts instead of a clock, so every call is a
// pure function of (pose, seed, settings): the same on a loaded machine as on an idle one,
// and whatever was called before.
//
// PROBLEM. Find φ within [φmin, φmax] with forward(φ) = T: the 6-vector error
// e(φ) = (p_T − p(φ), rotvec(R_T R(φ)ᵀ)) (world frame) must fall below the position and
// orientation tolerances (IkSettings, default 1e-10 in and 1e-10 rad).
//
// WEIGHTS AND SCALES. Position and orientation are made commensurate by W = diag(w,w,w,1,1,1),
// w = 1/L², L = 0.2 · (Σ|a| + Σ|d| + prismatic ranges + |tool offset|); E(φ) = ½ eᵀ W e.
// Joints are scaled by their ranges, D = diag(φmax − φmin) (revolute: at most 2π), so the
// damped step moves a narrow joint (the UPSarm's 30° wrist) proportionally less than a long
// slide. Weights and scales shape the path only; the tolerances above decide success.
//
// EVALUATION. One walk of the chain gives both the pose and the geometric Jacobian J
// (chain.hpp, chain_jacobian); nothing is allocated (fixed-capacity Eigen types).
//
// RANDOM NUMBERS. SplitMix64 (Steele, Lea & Flood, 2014): x ← x + 0x9e3779b97f4a7c15, output
// mix(x); a uniform value in [lo, hi] is lo + (hi − lo)·(out >> 11)·2⁻⁵³. Written out here
// (rather than std::uniform_real_distribution, whose algorithm the standard leaves to the
// library) so the sequence is fixed by this file alone.
//
// STARTS. When the robot is built, 256 configurations are drawn uniformly within the limits
// (stream seeded by [kinematics.ik] random_seed) and their poses stored: the start table,
// immutable afterwards. A call's starts, in order: its seed (clamped into the limits) when it
// has one; the 16 table entries nearest to T in w|Δp|² + (3 − tr(R_Tᵀ R)), best first; then
// uniform random configurations from a generator seeded afresh by every call from
// random_seed — never from state an earlier call left — so both solvers see the same starts
// and a call's result depends on nothing but its arguments.
//
// NEWTON (Levenberg-Marquardt with Sugihara's damping, 2011). With B = W^½ J D, ε = W^½ e:
//     Δφ = D Bᵀ (B Bᵀ + λ I₆)⁻¹ ε,   λ = E(φ) + λ̄,  λ̄ = 1e-12
// (the push-through form of D (BᵀB + λI)⁻¹ Bᵀ ε: a 6×6 Cholesky for any number of joints).
// λ is large far from the target (a short, gradient-like step) and vanishes near it
// (Gauss-Newton, quadratic convergence even close to a singularity such as the PUMA's
// stretched elbow). Joint limits: a joint on a limit whose step points outward is frozen (its
// column of B zeroed, the step recomputed, at most twice); after the step a revolute joint
// outside its range is wrapped by ±2π when that lands inside, otherwise every joint is
// clamped. Restart (KDL-RR's remedy for local minima, rather than iterating at one): when E
// has not fallen below 90 % of its best for 4 steps, or after 60 steps from one start, or
// when E is not finite. Budget: at most max_iterations steps per call, all starts together
// (default 2000), and as many starts.
//
// SLSQP (NLopt LD_SLSQP; solver "newton-slsqp" runs it only when Newton's budget is spent
// without a solution): minimise E(φ) within the bounds, gradient −Jᵀ W e (exact in position,
// first order in orientation, as in TRAC-IK), from the same starts as Newton, at most 200
// evaluations from each and max_evaluations for the call (default 1000). A candidate with
// |ε| < 1e-5 is polished by at most 6 Newton steps (λ = λ̄) to the full tolerance. Termination
// is by stopval (E < 5e-15), ftol_abs 1e-24, xtol_abs 1e-14 or the evaluation count: never
// by time.
//
// RESULT. The first configuration within the tolerances, else NoConvergence with nothing
// written. KinResult::iterations = Newton steps + SLSQP evaluations + polishing steps.
//
// STATE. The model (limits, weights, scales, start table) is immutable. What a call changes
// is on its stack, or in the caller's kin::Data: the IkWorkspace below (an NLopt object with
// its bounds, and the objective's context) and the counters. Without a Data, a call that
// needs SLSQP creates a temporary workspace. No thread, no lock, no clock. Newton allocates
// nothing; SLSQP reuses the Data's NLopt object, but NLopt itself mallocs its work arrays
// inside every nlopt_optimize.
#include "numeric_ik.hpp"

#include <nlopt.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include "chain.hpp"

namespace ups::kin::detail {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

namespace {

constexpr double kLambdaBar = 1e-12;  // λ̄
constexpr double kImprove = 0.9;      // progress = E below 90 % of the best so far
constexpr int kWindow = 4;            // restart after this many steps without progress
constexpr int kCap = 60;              // or after this many steps from one start
constexpr double kLscale = 0.2;       // L = kLscale · (Σ|a| + Σ|d| + prismatic ranges + |tool|)
constexpr int kTable = 256;
constexpr int kStarts = 16;
constexpr int kSlsqpPerStart = 200;   // SLSQP evaluations from one start
constexpr double kLoose = 1e-5;       // |ε| below which an SLSQP candidate is polished
constexpr int kPolish = 6;            // polishing Newton steps

constexpr double kTwoPi = 2 * kPi;

// SplitMix64 (header comment).
struct SplitMix64 {
  std::uint64_t x;
  explicit SplitMix64(std::uint64_t seed) : x(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (x += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform(double lo, double hi) { return lo + (hi - lo) * (static_cast<double>(next() >> 11) * 0x1.0p-53); }
};

// The two streams drawn from random_seed: the start table's, and every call's restarts'.
std::uint64_t table_stream(unsigned seed) { return 0x5deece66dull * seed + 0x0123456789abcdefull; }
std::uint64_t call_stream(unsigned seed) { return 0x2545f4914f6cdd1dull * seed + 0x0fedcba987654321ull; }

bool converged(const Vec6& e, const IkSettings& s) {
  return e.head<3>().norm() <= s.position_tolerance && e.tail<3>().norm() <= s.orientation_tolerance;
}

}  // namespace

// The chain and what the solvers precompute about it. Immutable once built.
struct NumericIk::Model {
  const Robot* robot = nullptr;
  const DhLink* links = nullptr;
  int n = 0;
  Pose base = Pose::Identity(), tool = Pose::Identity();
  Vec lo, hi;
  bool revolute[kMaxAxes] = {};
  double sw = 1;  // √w, the position weight's square root
  Vec scale;      // joint-space scaling of the step: each joint's range (revolute: ≤ 2π)
  // The start table: kTable configurations drawn uniformly within the limits, with their
  // poses stored column-wise (p, then R row-major) for a vectorizable nearest search.
  std::vector<Vec> table_q;
  std::vector<double> table_pose;  // 12 × kTable

  Model(const Robot& r, const DhLink* chain, unsigned seed) : robot(&r), links(chain), n(r.num_joints()) {
    const auto& J = r.info().joints;
    base = r.info().base;
    tool = r.info().tool;
    lo.resize(n), hi.resize(n), scale.resize(n);
    double len = tool.translation().norm();
    for (int i = 0; i < n; ++i) {
      lo[i] = J[i].min, hi[i] = J[i].max;
      revolute[i] = links ? !links[i].prismatic : J[i].unit != Unit::Inch;
      if (links) len += std::abs(links[i].a) + std::abs(links[i].d);
      if (!revolute[i]) len += hi[i] - lo[i];
    }
    sw = 1.0 / std::max(kLscale * len, 1e-3);
    for (int i = 0; i < n; ++i) {
      double range = hi[i] - lo[i];
      if (revolute[i]) range = std::min(range, kTwoPi);
      scale[i] = std::max(range, 1e-6);
    }
    SplitMix64 rng(table_stream(seed));
    table_q.resize(kTable);
    table_pose.assign(12 * kTable, 0.0);
    for (int k = 0; k < kTable; ++k) {
      random(rng, table_q[k]);
      Pose F = forward(table_q[k]);
      for (int row = 0; row < 3; ++row) table_pose[row * kTable + k] = sw * F.translation()[row];
      for (int row = 0; row < 3; ++row)
        for (int c = 0; c < 3; ++c) table_pose[(3 + 3 * row + c) * kTable + k] = F.linear()(row, c);
    }
  }

  // The kStarts table entries nearest to T in w|Δp|² + ½|ΔR|²_F (= 3 − tr(RᵀR_T)), best first
  // (ties: the lower index first).
  void nearest(const Pose& T, int* best) const {
    double score[kTable];
    double t[12];
    for (int r = 0; r < 3; ++r) t[r] = sw * T.translation()[r];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) t[3 + 3 * r + c] = T.linear()(r, c);
    for (int k = 0; k < kTable; ++k) score[k] = 3.0;
    for (int r = 0; r < 3; ++r) {
      const double* col = &table_pose[r * kTable];
      for (int k = 0; k < kTable; ++k) score[k] += (col[k] - t[r]) * (col[k] - t[r]);
    }
    for (int j = 3; j < 12; ++j) {
      const double* col = &table_pose[j * kTable];
      for (int k = 0; k < kTable; ++k) score[k] -= col[k] * t[j];
    }
    double bs[kStarts];
    for (int m = 0; m < kStarts; ++m) bs[m] = 1e300, best[m] = 0;
    for (int k = 0; k < kTable; ++k) {
      if (score[k] >= bs[kStarts - 1]) continue;
      int m = kStarts - 1;
      for (; m > 0 && bs[m - 1] > score[k]; --m) bs[m] = bs[m - 1], best[m] = best[m - 1];
      bs[m] = score[k], best[m] = k;
    }
  }

  Pose eval(const Vec& q, Jacobian& J) const {
    if (links) return chain_jacobian(links, n, q, base, tool, J);
    robot->jacobian(q, J);
    return robot->forward(q);
  }
  Pose forward(const Vec& q) const { return links ? chain_forward(links, n, q, base, tool) : robot->forward(q); }

  void random(SplitMix64& rng, Vec& q) const {
    q.resize(n);
    for (int i = 0; i < n; ++i) q[i] = rng.uniform(lo[i], hi[i]);
  }
  void clamp(Vec& q) const {
    for (int i = 0; i < n; ++i) q[i] = std::clamp(q[i], lo[i], hi[i]);
  }
  // Wrap revolute joints by ±2π into range where possible, clamp the rest.
  void limit(Vec& q) const {
    for (int i = 0; i < n; ++i) {
      double v = q[i];
      if (v > hi[i]) {
        if (revolute[i]) {
          double w = v - kTwoPi * std::ceil((v - hi[i]) / kTwoPi);
          if (w >= lo[i]) v = w;
        }
        q[i] = std::min(v, hi[i]);
      } else if (v < lo[i]) {
        if (revolute[i]) {
          double w = v + kTwoPi * std::ceil((lo[i] - v) / kTwoPi);
          if (w <= hi[i]) v = w;
        }
        q[i] = std::max(v, lo[i]);
      }
    }
  }
};

// The SLSQP objective's context: set once per workspace (NLopt keeps the pointer), filled
// per call.
struct SlsqpContext {
  const NumericIk::Model* M = nullptr;
  const Pose* T = nullptr;
  int evals = 0;
};

namespace {

using Model = NumericIk::Model;

// A call's sequence of starts (header comment): the seed, the nearest table entries, then
// random configurations from a generator seeded by the call. Each solver walks its own
// Starts, so both see the same sequence.
class Starts {
 public:
  Starts(const Model& M, const IkSettings& s, const Pose& T, const Vec* seed) : M_(M), s_(s), seed_(seed) {
    M.nearest(T, near_);
  }
  // The next start; false when none is left (the random ones never run out).
  void next(Vec& q) {
    if (seed_ && !seed_used_) {
      seed_used_ = true;
      q = *seed_;
      M_.clamp(q);
    } else if (next_near_ < kStarts) {
      q = M_.table_q[near_[next_near_++]];
    } else {
      if (!rng_) rng_.emplace(call_stream(s_.seed));
      M_.random(*rng_, q);
    }
    ++count_;
  }
  int count() const { return count_; }

 private:
  const Model& M_;
  const IkSettings& s_;
  const Vec* seed_;
  bool seed_used_ = false;
  int near_[kStarts];
  int next_near_ = 0;
  int count_ = 0;
  std::optional<SplitMix64> rng_;
};

// Weighted error ε = W^½ e and E = ½|ε|².
inline double weigh(const Model& M, const Vec6& e, Vec6& ew) {
  ew.head<3>() = M.sw * e.head<3>();
  ew.tail<3>() = e.tail<3>();
  return 0.5 * ew.squaredNorm();
}

// Solves A y = b for a symmetric positive definite 6×6 A (lower triangle used), in place:
// an unrolled-by-the-compiler Cholesky, cheaper than a general LLT object.
inline Vec6 spd_solve(Mat6& A, const Vec6& b) {
  for (int j = 0; j < 6; ++j) {
    double d = A(j, j);
    for (int k = 0; k < j; ++k) d -= A(j, k) * A(j, k);
    d = std::sqrt(std::max(d, 1e-300));
    A(j, j) = d;
    const double inv = 1.0 / d;
    for (int i = j + 1; i < 6; ++i) {
      double v = A(i, j);
      for (int k = 0; k < j; ++k) v -= A(i, k) * A(j, k);
      A(i, j) = v * inv;
    }
  }
  Vec6 y;
  for (int i = 0; i < 6; ++i) {
    double v = b[i];
    for (int k = 0; k < i; ++k) v -= A(i, k) * y[k];
    y[i] = v / A(i, i);
  }
  for (int i = 5; i >= 0; --i) {
    double v = y[i];
    for (int k = i + 1; k < 6; ++k) v -= A(k, i) * y[k];
    y[i] = v / A(i, i);
  }
  return y;
}

// One Levenberg-Marquardt step from q (whose Jacobian is J and weighted error ew) with
// damping lambda; freezes joints on a limit whose step points outward; applies the limits.
void lm_step(const Model& M, Jacobian& J, const Vec6& ew, double lambda, Vec& q) {
  const int n = M.n;
  J.topRows<3>() *= M.sw;
  for (int i = 0; i < n; ++i) J.col(i) *= M.scale[i];
  Vec dq(n);
  for (int pass = 0; pass < 3; ++pass) {
    Mat6 A = Mat6::Zero();
    for (int i = 0; i < n; ++i) {
      const Vec6 c = J.col(i);
      A.noalias() += c * c.transpose();
    }
    A.diagonal().array() += lambda;
    const Vec6 y = spd_solve(A, ew);
    for (int i = 0; i < n; ++i) dq[i] = J.col(i).dot(y);
    bool frozen = false;
    if (pass < 2)
      for (int i = 0; i < n; ++i)
        if ((q[i] <= M.lo[i] && dq[i] < 0 && !M.revolute[i]) || (q[i] >= M.hi[i] && dq[i] > 0 && !M.revolute[i]) ||
            (M.revolute[i] && ((q[i] <= M.lo[i] && dq[i] < 0 && q[i] + kTwoPi > M.hi[i]) ||
                               (q[i] >= M.hi[i] && dq[i] > 0 && q[i] - kTwoPi < M.lo[i])))) {
          if (J.col(i).squaredNorm() != 0) J.col(i).setZero(), frozen = true;
        }
    if (!frozen) break;
  }
  q += dq.cwiseProduct(M.scale);
  M.limit(q);
}

// What one solver did in one call.
struct Outcome {
  bool ok = false;
  Vec phi;
  int steps = 0;        // Newton steps (for SLSQP: the polishing steps)
  int evaluations = 0;  // SLSQP evaluations
  int starts = 0;
};

// Newton (LM) with joint limits and restarts, at most s.max_iterations steps (and starts).
Outcome run_newton(const Model& M, const IkSettings& s, const Pose& T, const Vec* seed) {
  Outcome out;
  Starts starts(M, s, T, seed);
  Vec q;
  starts.next(q);
  double best = 1e300;
  int since_best = 0, in_start = 0;
  Jacobian J;
  for (;;) {
    Pose F = M.eval(q, J);
    Vec6 e = pose_error(T, F);
    if (converged(e, s)) {
      out.ok = true;
      out.phi = q;
      break;
    }
    if (out.steps >= s.max_iterations) break;
    Vec6 ew;
    double E = weigh(M, e, ew);
    if (!(E < kImprove * best)) ++since_best;
    else since_best = 0;
    best = std::min(best, E);
    if (since_best > kWindow || in_start >= kCap || !std::isfinite(E)) {
      if (starts.count() > s.max_iterations) break;
      starts.next(q);
      best = 1e300;
      since_best = in_start = 0;
      continue;
    }
    lm_step(M, J, ew, E + kLambdaBar, q);
    ++out.steps;
    ++in_start;
  }
  out.starts = starts.count();
  return out;
}

double slsqp_objective(unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<SlsqpContext*>(data);
  ++d->evals;
  Vec q = Eigen::Map<const Eigen::VectorXd>(x, n);
  Jacobian J;
  Vec6 e = pose_error(*d->T, d->M->eval(q, J)), ew;
  double E = weigh(*d->M, e, ew);
  if (grad) {
    J.topRows<3>() *= d->M->sw;
    Vec g = -(J.transpose() * ew);
    for (unsigned i = 0; i < n; ++i) grad[i] = g[static_cast<int>(i)];
  }
  return E;
}

}  // namespace

// The SLSQP solver with its bounds and objective, created once per Data.
struct IkWorkspace final : Workspace {
  nlopt_opt opt = nullptr;
  SlsqpContext ctx;

  explicit IkWorkspace(const Model& M) {
    opt = nlopt_create(NLOPT_LD_SLSQP, static_cast<unsigned>(M.n));
    nlopt_set_lower_bounds(opt, M.lo.data());
    nlopt_set_upper_bounds(opt, M.hi.data());
    nlopt_set_min_objective(opt, slsqp_objective, &ctx);
    nlopt_set_stopval(opt, 0.5 * kLoose * kLoose * 1e-4);
    nlopt_set_ftol_abs(opt, 1e-24);
    nlopt_set_xtol_abs1(opt, 1e-14);
  }
  ~IkWorkspace() override { nlopt_destroy(opt); }
  IkWorkspace(const IkWorkspace&) = delete;
  IkWorkspace& operator=(const IkWorkspace&) = delete;
};

namespace {

// SLSQP from the call's starts, at most kSlsqpPerStart evaluations from each and
// s.max_evaluations in all; a near candidate is polished by Newton.
Outcome run_slsqp(const Model& M, const IkSettings& s, const Pose& T, const Vec* seed, IkWorkspace& ws) {
  Outcome out;
  const int n = M.n;
  double x[kMaxAxes];
  Starts starts(M, s, T, seed);
  ws.ctx = SlsqpContext{&M, &T, 0};
  Jacobian J;
  Vec q;
  while (ws.ctx.evals < s.max_evaluations && starts.count() <= s.max_evaluations) {
    starts.next(q);
    for (int i = 0; i < n; ++i) x[i] = q[i];
    nlopt_set_maxeval(ws.opt, std::min(kSlsqpPerStart, s.max_evaluations - ws.ctx.evals));
    double f = 0;
    nlopt_optimize(ws.opt, x, &f);  // any outcome: look at where it got to
    for (int i = 0; i < n; ++i) q[i] = x[i];
    if (!q.allFinite()) continue;
    Vec6 e = pose_error(T, M.eval(q, J)), ew;
    weigh(M, e, ew);
    if (ew.norm() < kLoose) {
      for (int k = 0; k < kPolish && !converged(e, s); ++k) {
        lm_step(M, J, ew, kLambdaBar, q);
        ++out.steps;
        e = pose_error(T, M.eval(q, J));
        weigh(M, e, ew);
      }
      if (converged(e, s)) {
        out.ok = true;
        out.phi = q;
        break;
      }
    }
  }
  out.evaluations = ws.ctx.evals;
  out.starts = starts.count();
  return out;
}

}  // namespace

NumericIk::NumericIk(const Robot& robot, IkSettings s, const DhLink* links)
    : s_(s), model_(std::make_unique<const Model>(robot, links, s.seed)) {}

NumericIk::~NumericIk() = default;

std::unique_ptr<Workspace> NumericIk::make_workspace() const { return std::make_unique<IkWorkspace>(*model_); }

KinResult NumericIk::solve(const Pose& T, const Vec* seed, Data* data, Vec& phi) const {
  const Model& M = *model_;
  const Vec* sd = seed && seed->size() == M.n && seed->allFinite() ? seed : nullptr;
  Outcome o, newton;
  bool slsqp_ran = false;
  if (s_.mode != IkMode::Slsqp) o = newton = run_newton(M, s_, T, sd);
  if (!o.ok && s_.mode != IkMode::Newton) {
    IkWorkspace* ws = data ? dynamic_cast<IkWorkspace*>(data->workspace()) : nullptr;
    std::optional<IkWorkspace> temporary;
    if (!ws) ws = &temporary.emplace(M);
    o = run_slsqp(M, s_, T, sd, *ws);
    o.steps += newton.steps;
    o.starts += newton.starts;
    slsqp_ran = true;
  }
  const int iterations = o.steps + o.evaluations;
  if (data) {
    IkCounters& c = data->counters;
    ++c.calls;
    c.solved += o.ok;
    c.iterations += o.steps;
    c.evaluations += o.evaluations;
    c.restarts += o.starts - (slsqp_ran && s_.mode == IkMode::NewtonSlsqp ? 2 : 1);
    c.slsqp_fallbacks += slsqp_ran;
  }
  if (!o.ok) return {KinStatus::NoConvergence, iterations, -1, "numeric inverse found no solution within its iteration budget"};
  phi = o.phi;
  return {KinStatus::Ok, iterations, -1, {}};
}

}  // namespace ups::kin::detail

// Numeric inverse kinematics for a serial chain: a Levenberg-Marquardt Newton with joint
// limits raced against NLopt SLSQP, the approach of TRAC-IK (Beeson & Ames, 2015).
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
// STARTS. At construction 256 configurations are drawn uniformly within the limits (seeded)
// and their poses stored. A call without a seed starts from the table entry nearest to T in
// w|Δp|² + (3 − tr(R_Tᵀ R)); the next 15 nearest are the first restarts, then uniform random
// configurations. A seeded call starts from the seed (clamped), then the same sequence.
//
// NEWTON (caller's thread; Levenberg-Marquardt with Sugihara's damping, 2011). With
// B = W^½ J D and ε = W^½ e:
//     Δφ = D Bᵀ (B Bᵀ + λ I₆)⁻¹ ε,   λ = E(φ) + λ̄,  λ̄ = 1e-12
// (the push-through form of D (BᵀB + λI)⁻¹ Bᵀ ε: a 6×6 Cholesky for any number of joints).
// λ is large far from the target (a short, gradient-like step) and vanishes near it
// (Gauss-Newton, quadratic convergence even close to a singularity such as the PUMA's
// stretched elbow). Joint limits: a joint on a limit whose step points outward is frozen (its
// column of B zeroed, the step recomputed, at most twice); after the step a revolute joint
// outside its range is wrapped by ±2π when that lands inside, otherwise every joint is
// clamped. Restart (KDL-RR's remedy for local minima, rather than iterating at one): when E
// has not fallen below 90 % of its best for 4 steps, or after 60 steps from one start.
//
// SLSQP (persistent worker; NLopt LD_SLSQP): minimise E(φ) within the bounds, gradient
// −Jᵀ W e (exact in position, first order in orientation, as in TRAC-IK), from the same
// starts, at most 200 evaluations each. A candidate with |ε| < 1e-5 is polished by at most 6
// Newton steps (λ = λ̄) to the full tolerance.
//
// RACE. Newton runs on the caller's thread. The SLSQP worker (created with the robot) is
// handed the call's target, seed and steady_clock deadline only if Newton has not succeeded
// within a head start (race_head_start_us, 100 µs): nearly every call ends before that and
// costs no thread hand-off (waking a worker costs tens of µs on a 2-core machine, and a
// running worker takes CPU from the caller on a loaded one), while hard calls get both
// solvers. Whoever succeeds first wins: the worker publishes its result tagged with the
// call's number, which Newton checks every iteration; when the call returns it withdraws its
// number, which stops SLSQP within one evaluation (nlopt force_stop), without waiting for
// it. A late result for an old call is ignored. Each solver draws its restarts from its own
// std::mt19937_64 seeded from [kinematics.ik] random_seed, so a single-solver run is
// reproducible. Calls are serialized by a mutex. Newton alone (solver "newton") and the
// caller's side of the race allocate nothing; SLSQP allocates inside NLopt. The deadline is
// checked every iteration / evaluation.
#include "numeric_ik.hpp"

#include <nlopt.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <random>
#include <thread>

#include "chain.hpp"

namespace ups::kin::detail {

using Clock = std::chrono::steady_clock;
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

constexpr double kTwoPi = 2 * kPi;

// The chain and what the solvers precompute about it.
struct Model {
  const Robot* robot = nullptr;
  const DhLink* links = nullptr;
  int n = 0;
  Pose base = Pose::Identity(), tool = Pose::Identity();
  Vec lo, hi;
  bool revolute[kMaxAxes] = {};
  double sw = 1;  // √w, the position weight's square root
  Vec scale;      // joint-space scaling of the step: each joint's range (revolute: ≤ 2π)

  Model(const Robot& r, const DhLink* chain) : robot(&r), links(chain), n(r.num_joints()) {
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
  }

  // The start table: kTable configurations drawn uniformly within the limits, with their
  // poses stored column-wise (p, then R row-major) for a vectorizable nearest search.
  std::vector<Vec> table_q;
  std::vector<double> table_pose;  // 12 × kTable

  void build_table(unsigned seed) {
    std::mt19937_64 rng(seed * 2654435761u + 3);
    table_q.resize(kTable);
    table_pose.assign(12 * kTable, 0.0);
    for (int k = 0; k < kTable; ++k) {
      random(rng, table_q[k]);
      Pose F = forward(table_q[k]);
      for (int r = 0; r < 3; ++r) table_pose[r * kTable + k] = sw * F.translation()[r];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) table_pose[(3 + 3 * r + c) * kTable + k] = F.linear()(r, c);
    }
  }

  // The kStarts table entries nearest to T in w|Δp|² + ½|ΔR|²_F (= 3 − tr(RᵀR_T)), best first.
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

  void random(std::mt19937_64& rng, Vec& q) const {
    q.resize(n);
    for (int i = 0; i < n; ++i) q[i] = std::uniform_real_distribution<double>(lo[i], hi[i])(rng);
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

bool converged(const Vec6& e, const IkSettings& s) {
  return e.head<3>().norm() <= s.position_tolerance && e.tail<3>().norm() <= s.orientation_tolerance;
}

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

struct Outcome {
  bool ok = false;
  Vec phi;
  int iterations = 0;
};

// Newton (LM) with joint limits and random restarts until success, the deadline or
// hook(now) returns true (the race: the other solver won). hook may also have side effects
// (waking the worker).
template <class Hook>
Outcome run_newton(const Model& M, const IkSettings& s, const Pose& T, const Vec* seed, Clock::time_point deadline,
                   std::mt19937_64& rng, Hook&& hook) {
  Outcome out;
  int near[kStarts];
  M.nearest(T, near);
  int next_start = 0;
  Vec q = seed ? *seed : M.table_q[near[next_start++]];
  M.clamp(q);
  double best = 1e300;
  int since_best = 0, in_start = 0, steps = 0;
  Jacobian J;
  for (;;) {
    Pose F = M.eval(q, J);
    Vec6 e = pose_error(T, F);
    if (converged(e, s)) {
      out.ok = true;
      out.phi = q;
      out.iterations = steps;
      return out;
    }
    Clock::time_point now = Clock::now();
    if (now > deadline || hook(now)) break;
    Vec6 ew;
    double E = weigh(M, e, ew);
    if (!(E < kImprove * best)) ++since_best;
    else since_best = 0;
    best = std::min(best, E);
    if (since_best > kWindow || in_start >= kCap || !std::isfinite(E)) {
      if (next_start < kStarts) q = M.table_q[near[next_start++]];
      else M.random(rng, q);
      best = 1e300;
      since_best = in_start = 0;
      continue;
    }
    lm_step(M, J, ew, E + kLambdaBar, q);
    ++steps;
    ++in_start;
  }
  out.iterations = steps;
  return out;
}

struct NoHook {
  bool operator()(Clock::time_point) const { return false; }
};

struct SlsqpData {
  const Model* M;
  const Pose* T;
  const std::atomic<std::uint64_t>* active;  // stop when != id (null: never)
  std::uint64_t id;
  Clock::time_point deadline;
  nlopt::opt* opt;
  int evals = 0;
  bool stopped = false;
};

double slsqp_objective(unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<SlsqpData*>(data);
  ++d->evals;
  if ((d->active && d->active->load(std::memory_order_relaxed) != d->id) || Clock::now() > d->deadline) {
    d->stopped = true;
    d->opt->force_stop();
  }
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

Outcome run_slsqp(const Model& M, const IkSettings& s, const Pose& T, const Vec* seed, Clock::time_point deadline,
                  std::mt19937_64& rng, const std::atomic<std::uint64_t>* active, std::uint64_t id,
                  nlopt::opt& opt) {
  Outcome out;
  const int n = M.n;
  std::vector<double> x(n);
  int near[kStarts];
  M.nearest(T, near);
  int next_start = 0;
  Vec q = seed ? *seed : M.table_q[near[next_start++]];
  M.clamp(q);
  SlsqpData data{&M, &T, active, id, deadline, &opt};
  opt.set_min_objective(slsqp_objective, &data);
  const double loose = 1e-5;
  opt.set_stopval(0.5 * loose * loose * 1e-4);
  opt.set_ftol_abs(1e-24);
  opt.set_xtol_abs(1e-14);
  opt.set_maxeval(200);
  Jacobian J;
  while (!data.stopped) {
    if (Clock::now() > deadline || (active && active->load(std::memory_order_relaxed) != id)) break;
    for (int i = 0; i < n; ++i) x[i] = q[i];
    double f = 0;
    try {
      opt.optimize(x, f);
    } catch (const std::exception&) {
      // roundoff-limited or forced stop: look at where it got to
    }
    for (int i = 0; i < n; ++i) q[i] = x[i];
    Vec6 e = pose_error(T, M.eval(q, J)), ew;
    weigh(M, e, ew);
    if (ew.norm() < loose) {
      for (int k = 0; k < 6 && !converged(e, s); ++k) {
        lm_step(M, J, ew, kLambdaBar, q);
        e = pose_error(T, M.eval(q, J));
        weigh(M, e, ew);
      }
      if (converged(e, s)) {
        out.ok = true;
        out.phi = q;
        out.iterations = data.evals;
        return out;
      }
    }
    if (next_start < kStarts) q = M.table_q[near[next_start++]];
    else M.random(rng, q);
  }
  out.iterations = data.evals;
  return out;
}

std::unique_ptr<nlopt::opt> make_slsqp(const Model& M) {
  auto opt = std::make_unique<nlopt::opt>(nlopt::LD_SLSQP, static_cast<unsigned>(M.n));
  std::vector<double> lo(M.lo.data(), M.lo.data() + M.n), hi(M.hi.data(), M.hi.data() + M.n);
  opt->set_lower_bounds(lo);
  opt->set_upper_bounds(hi);
  return opt;
}

}  // namespace

struct NumericIk::Impl {
  Model model;
  IkSettings s;
  std::mutex call;  // serializes solve()
  std::mt19937_64 rng_newton, rng_slsqp;
  std::unique_ptr<nlopt::opt> caller_slsqp;  // solver "slsqp" alone

  // The race's worker. `m` guards the job, the result and quit.
  std::mutex m;
  std::condition_variable cv;
  bool quit = false;
  std::uint64_t next_id = 0;
  std::uint64_t job_id = 0;  // last job handed over
  Pose job_target = Pose::Identity();
  Vec job_seed;
  bool job_has_seed = false;
  Clock::time_point job_deadline;
  std::atomic<std::uint64_t> active{0};     // the call still wanting an answer
  std::atomic<std::uint64_t> result_id{0};  // the call the worker's result belongs to
  Outcome result;
  std::thread worker;

  Impl(const Robot& r, IkSettings st, const DhLink* links) : model(r, links), s(st) {
    model.build_table(st.seed);
    reseed();
  }

  void reseed() {
    rng_newton.seed(s.seed * 2654435761u + 1);
    rng_slsqp.seed(s.seed * 2654435761u + 2);
  }

  void start_worker() {
    quit = false;
    worker = std::thread([this] { run_worker(); });
  }

  void stop_worker() {
    {
      std::lock_guard<std::mutex> lk(m);
      quit = true;
      active.store(0);
    }
    cv.notify_all();
    if (worker.joinable()) worker.join();
  }

  void run_worker() {
    std::unique_ptr<nlopt::opt> opt = make_slsqp(model);
    std::uint64_t seen = 0;
    for (;;) {
      Pose target;
      Vec seed;
      bool has_seed;
      Clock::time_point deadline;
      {
        std::unique_lock<std::mutex> lk(m);
        cv.wait(lk, [&] { return quit || job_id != seen; });
        if (quit) return;
        seen = job_id;
        target = job_target;
        seed = job_seed;
        has_seed = job_has_seed;
        deadline = job_deadline;
      }
      if (active.load() != seen) continue;  // withdrawn before we woke
      Outcome o = run_slsqp(model, s, target, has_seed ? &seed : nullptr, deadline, rng_slsqp, &active, seen, *opt);
      if (o.ok) {
        std::lock_guard<std::mutex> lk(m);
        if (active.load() == seen) {
          result = o;
          result_id.store(seen, std::memory_order_release);
        }
      }
    }
  }

  // Hands the call to the worker.
  void post(std::uint64_t id, const Pose& T, const Vec* seed, Clock::time_point deadline) {
    {
      std::lock_guard<std::mutex> lk(m);
      job_id = id;
      job_target = T;
      job_has_seed = seed != nullptr;
      if (seed) job_seed = *seed;
      job_deadline = deadline;
      active.store(id);
    }
    cv.notify_one();
  }
};

NumericIk::NumericIk(const Robot& robot, IkSettings s, const DhLink* links)
    : robot_(robot), s_(s), impl_(std::make_unique<Impl>(robot, s, links)) {
  if (s_.mode == IkMode::Race) impl_->start_worker();
}

NumericIk::~NumericIk() { impl_->stop_worker(); }

void NumericIk::set_settings(const IkSettings& s) {
  std::lock_guard<std::mutex> lock(impl_->call);
  impl_->stop_worker();
  if (s.seed != s_.seed) impl_->model.build_table(s.seed);
  s_ = s;
  impl_->s = s;
  impl_->reseed();
  if (s_.mode == IkMode::Race) impl_->start_worker();
}

KinResult NumericIk::solve(const Pose& T, const Vec* seed, Vec& phi) {
  std::lock_guard<std::mutex> lock(impl_->call);
  Impl& im = *impl_;
  const Vec* sd = seed && seed->size() == robot_.num_joints() && seed->allFinite() ? seed : nullptr;
  const Clock::time_point start = Clock::now();
  const Clock::time_point deadline = start + std::chrono::nanoseconds(static_cast<long long>(s_.timeout_ms * 1e6));
  Outcome o;
  ++stats_.calls;
  if (s_.mode == IkMode::Newton) {
    o = run_newton(im.model, s_, T, sd, deadline, im.rng_newton, NoHook{});
  } else if (s_.mode == IkMode::Slsqp) {
    if (!im.caller_slsqp) im.caller_slsqp = make_slsqp(im.model);
    o = run_slsqp(im.model, s_, T, sd, deadline, im.rng_slsqp, nullptr, 0, *im.caller_slsqp);
  } else {
    const std::uint64_t id = ++im.next_id;
    const Clock::time_point wake = start + std::chrono::nanoseconds(static_cast<long long>(s_.race_head_start_us * 1e3));
    bool posted = false;
    auto hook = [&](Clock::time_point now) {
      if (!posted) {
        if (now >= wake) im.post(id, T, sd, deadline), posted = true;
        return false;
      }
      return im.result_id.load(std::memory_order_acquire) == id;  // SLSQP won
    };
    o = run_newton(im.model, s_, T, sd, deadline, im.rng_newton, hook);
    if (posted) {
      ++stats_.handed_over;
      std::lock_guard<std::mutex> lk(im.m);
      im.active.store(0);  // withdraw: SLSQP stops within one evaluation
      if (!o.ok && im.result_id.load(std::memory_order_acquire) == id) o = im.result, ++stats_.slsqp_won;
    }
  }
  if (!o.ok) return {KinStatus::NoConvergence, o.iterations, -1, "numeric inverse found no solution before the deadline"};
  phi = o.phi;
  return {KinStatus::Ok, o.iterations, -1, {}};
}

}  // namespace ups::kin::detail

// Numeric inverse kinematics for a serial chain: damped Newton with joint limits raced
// against NLopt SLSQP, the approach of TRAC-IK (Beeson & Ames, 2015).
//
// PROBLEM. Find φ within [φmin, φmax] with forward(φ) = T: the 6-vector error
// e(φ) = (p_T − p(φ), rotvec(R_T R(φ)ᵀ)) must fall below the position and orientation
// tolerances.
//
// NEWTON (KDL's ChainIkSolverPos_NR_JL, damped): Δφ = Jᵀ (J Jᵀ + λ² I)⁻¹ e for a chain
// with n ≥ 6 joints (the minimum-norm step) or (JᵀJ + λ² I)⁻¹ Jᵀ e for n < 6, λ = 1e-6;
// then φ ← clamp(φ + Δφ, limits). When the error stops shrinking (less than 1 % over 10
// steps, or 100 steps) the solver restarts from a uniformly random φ within the limits.
//
// SLSQP (NLopt LD_SLSQP): minimise ½|e(φ)|² within the bounds, gradient −Jᵀe (exact in
// position, first order in orientation, as in TRAC-IK), from the seed and then from random
// restarts. A candidate below 1e-5 is polished by at most 6 Newton steps to full tolerance.
//
// RACE. Two persistent worker threads (created with the robot, one per solver) receive each
// call's target, seed and a steady_clock deadline; the first to succeed raises a shared flag,
// the other sees it within one iteration (SLSQP via nlopt force_stop) and both report back
// before solve() returns, so a call leaves no work running. Each worker draws its restarts
// from its own std::mt19937_64 seeded from the description's [kinematics.ik] random_seed.
// Calls are serialized by a mutex. Newton alone (mode "newton") runs on the caller's thread
// and allocates nothing; SLSQP allocates inside NLopt.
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

namespace {

struct Job {
  Pose target = Pose::Identity();
  Vec seed;
  bool has_seed = false;
  Clock::time_point deadline;
};

struct Outcome {
  bool ok = false;
  Vec phi;
  int iterations = 0;
};

bool converged(const Eigen::Matrix<double, 6, 1>& e, const IkSettings& s) {
  return e.head<3>().norm() <= s.position_tolerance && e.tail<3>().norm() <= s.orientation_tolerance;
}

void random_config(const Robot& r, std::mt19937_64& rng, Vec& q) {
  const auto& J = r.info().joints;
  q.resize(r.num_joints());
  for (int i = 0; i < r.num_joints(); ++i) {
    std::uniform_real_distribution<double> d(J[i].min, J[i].max);
    q[i] = d(rng);
  }
}

void clamp_to_limits(const Robot& r, Vec& q) {
  const auto& J = r.info().joints;
  for (int i = 0; i < r.num_joints(); ++i) q[i] = std::clamp(q[i], J[i].min, J[i].max);
}

// One damped Newton step; returns the error before the step.
Eigen::Matrix<double, 6, 1> newton_step(const Robot& r, const Pose& T, Vec& q, bool clamp) {
  Jacobian J;
  r.jacobian(q, J);
  Eigen::Matrix<double, 6, 1> e = pose_error(T, r.forward(q));
  const int n = r.num_joints();
  constexpr double lambda2 = 1e-12;
  Vec dq(n);
  if (n >= 6) {
    Eigen::Matrix<double, 6, 6> A = J * J.transpose();
    A.diagonal().array() += lambda2;
    Eigen::Matrix<double, 6, 1> y = A.ldlt().solve(e);
    dq.noalias() = J.transpose() * y;
  } else {
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxAxes, kMaxAxes> A = J.transpose() * J;
    A.diagonal().array() += lambda2;
    Vec g = J.transpose() * e;
    dq = A.ldlt().solve(g);
  }
  q += dq;
  if (clamp) clamp_to_limits(r, q);
  return e;
}

// Damped Newton with joint limits and random restarts, until success, deadline or stop.
Outcome run_newton(const Robot& r, const IkSettings& s, const Job& job, std::mt19937_64& rng,
                   const std::atomic<bool>* stop) {
  Outcome out;
  Vec q(r.num_joints());
  if (job.has_seed) q = job.seed, clamp_to_limits(r, q);
  else for (int i = 0; i < r.num_joints(); ++i) q[i] = 0.5 * (r.info().joints[i].min + r.info().joints[i].max);
  double best_recent = 1e300;
  int since_progress = 0, steps = 0;
  for (;;) {
    Eigen::Matrix<double, 6, 1> e = pose_error(job.target, r.forward(q));
    if (converged(e, s)) {
      out.ok = true;
      out.phi = q;
      out.iterations = steps;
      return out;
    }
    if ((steps & 7) == 0 && Clock::now() > job.deadline) break;
    if (stop && stop->load(std::memory_order_relaxed)) break;
    double err = e.norm();
    if (err < 0.99 * best_recent) best_recent = err, since_progress = 0;
    else ++since_progress;
    if (since_progress > 10) {
      random_config(r, rng, q);
      best_recent = 1e300;
      since_progress = 0;
    }
    newton_step(r, job.target, q, true);
    ++steps;
  }
  out.iterations = steps;
  return out;
}

struct SlsqpData {
  const Robot* r;
  const Pose* T;
  const std::atomic<bool>* stop;
  Clock::time_point deadline;
  nlopt::opt* opt;
  int evals = 0;
};

double slsqp_objective(unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<SlsqpData*>(data);
  ++d->evals;
  if ((d->stop && d->stop->load(std::memory_order_relaxed)) || ((d->evals & 7) == 0 && Clock::now() > d->deadline))
    d->opt->force_stop();
  Vec q = Eigen::Map<const Eigen::VectorXd>(x, n);
  Jacobian J;
  d->r->jacobian(q, J);
  Eigen::Matrix<double, 6, 1> e = pose_error(*d->T, d->r->forward(q));
  if (grad) {
    Vec g = -(J.transpose() * e);
    for (unsigned i = 0; i < n; ++i) grad[i] = g[static_cast<int>(i)];
  }
  return 0.5 * e.squaredNorm();
}

Outcome run_slsqp(const Robot& r, const IkSettings& s, const Job& job, std::mt19937_64& rng,
                  const std::atomic<bool>* stop, nlopt::opt& opt) {
  Outcome out;
  const int n = r.num_joints();
  std::vector<double> x(n);
  Vec q(n);
  if (job.has_seed) q = job.seed, clamp_to_limits(r, q);
  else for (int i = 0; i < n; ++i) q[i] = 0.5 * (r.info().joints[i].min + r.info().joints[i].max);
  SlsqpData data{&r, &job.target, stop, job.deadline, &opt};
  opt.set_min_objective(slsqp_objective, &data);
  const double loose = 1e-5;
  opt.set_stopval(0.5 * loose * loose * 1e-4);
  opt.set_ftol_abs(1e-24);
  opt.set_xtol_abs(1e-14);
  opt.set_maxeval(200);
  for (;;) {
    if (Clock::now() > job.deadline || (stop && stop->load(std::memory_order_relaxed))) break;
    for (int i = 0; i < n; ++i) x[i] = q[i];
    double f = 0;
    try {
      opt.optimize(x, f);
    } catch (const std::exception&) {
      // roundoff-limited or forced stop: look at where it got to
    }
    for (int i = 0; i < n; ++i) q[i] = x[i];
    Eigen::Matrix<double, 6, 1> e = pose_error(job.target, r.forward(q));
    if (e.norm() < loose) {
      // Polish with Newton (clamped) to the full tolerance.
      for (int k = 0; k < 6 && !converged(e, s); ++k) {
        newton_step(r, job.target, q, true);
        e = pose_error(job.target, r.forward(q));
      }
      if (converged(e, s)) {
        out.ok = true;
        out.phi = q;
        out.iterations = data.evals;
        return out;
      }
    }
    random_config(r, rng, q);
  }
  out.iterations = data.evals;
  return out;
}

}  // namespace

struct NumericIk::Impl {
  const Robot& robot;
  IkSettings s;
  std::mutex call;  // serializes solve()
  std::mt19937_64 rng_caller;

  // Race workers.
  std::mutex m;
  std::condition_variable cv_job, cv_done;
  Job job;
  std::uint64_t job_id = 0;
  int finished = 0;
  bool quit = false;
  std::atomic<bool> done{false};
  Outcome winner;
  int winner_worker = -1;
  std::thread workers[2];
  std::mt19937_64 rng[2];

  Impl(const Robot& r, IkSettings st) : robot(r), s(st), rng_caller(st.seed) {
    rng[0].seed(st.seed * 2654435761u + 1);
    rng[1].seed(st.seed * 2654435761u + 2);
  }

  void start_workers() {
    for (int w = 0; w < 2; ++w) workers[w] = std::thread([this, w] { worker(w); });
  }

  void stop_workers() {
    {
      std::lock_guard<std::mutex> lk(m);
      quit = true;
    }
    cv_job.notify_all();
    for (auto& t : workers)
      if (t.joinable()) t.join();
  }

  void worker(int w) {
    std::unique_ptr<nlopt::opt> opt;
    if (w == 1) opt = std::make_unique<nlopt::opt>(nlopt::LD_SLSQP, static_cast<unsigned>(robot.num_joints()));
    if (opt) {
      std::vector<double> lo, hi;
      for (const auto& j : robot.info().joints) lo.push_back(j.min), hi.push_back(j.max);
      opt->set_lower_bounds(lo);
      opt->set_upper_bounds(hi);
    }
    std::uint64_t seen = 0;
    for (;;) {
      Job local;
      {
        std::unique_lock<std::mutex> lk(m);
        cv_job.wait(lk, [&] { return quit || job_id != seen; });
        if (quit) return;
        seen = job_id;
        local = job;
      }
      Outcome o = w == 0 ? run_newton(robot, s, local, rng[0], &done) : run_slsqp(robot, s, local, rng[1], &done, *opt);
      {
        std::lock_guard<std::mutex> lk(m);
        if (o.ok && !done.exchange(true)) {
          winner = o;
          winner_worker = w;
        }
        ++finished;
      }
      cv_done.notify_all();
    }
  }
};

NumericIk::NumericIk(const Robot& robot, IkSettings s) : robot_(robot), s_(s), impl_(std::make_unique<Impl>(robot, s)) {
  if (s_.mode == IkMode::Race) impl_->start_workers();
}

NumericIk::~NumericIk() { impl_->stop_workers(); }

void NumericIk::set_settings(const IkSettings& s) {
  std::lock_guard<std::mutex> lock(impl_->call);
  bool had = s_.mode == IkMode::Race;
  if (had) impl_->stop_workers();
  s_ = s;
  IkSettings copy = s;
  impl_->s = copy;
  impl_->quit = false;
  impl_->rng_caller.seed(s.seed);
  impl_->rng[0].seed(s.seed * 2654435761u + 1);
  impl_->rng[1].seed(s.seed * 2654435761u + 2);
  if (s_.mode == IkMode::Race) impl_->start_workers();
}

KinResult NumericIk::solve(const Pose& T, const Vec* seed, Vec& phi) {
  std::lock_guard<std::mutex> lock(impl_->call);
  Job job;
  job.target = T;
  if (seed && seed->size() == robot_.num_joints() && seed->allFinite()) job.seed = *seed, job.has_seed = true;
  job.deadline = Clock::now() + std::chrono::nanoseconds(static_cast<long long>(s_.timeout_ms * 1e6));
  Outcome o;
  if (s_.mode == IkMode::Newton) {
    o = run_newton(robot_, s_, job, impl_->rng_caller, nullptr);
  } else if (s_.mode == IkMode::Slsqp) {
    nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(robot_.num_joints()));
    std::vector<double> lo, hi;
    for (const auto& j : robot_.info().joints) lo.push_back(j.min), hi.push_back(j.max);
    opt.set_lower_bounds(lo);
    opt.set_upper_bounds(hi);
    o = run_slsqp(robot_, s_, job, impl_->rng_caller, nullptr, opt);
  } else {
    Impl& im = *impl_;
    {
      std::lock_guard<std::mutex> lk(im.m);
      im.job = job;
      im.finished = 0;
      im.done = false;
      im.winner_worker = -1;
      ++im.job_id;
    }
    im.cv_job.notify_all();
    std::unique_lock<std::mutex> lk(im.m);
    im.cv_done.wait(lk, [&] { return im.finished == 2; });
    if (im.winner_worker >= 0) o = im.winner;
  }
  if (!o.ok) return {KinStatus::NoConvergence, o.iterations, -1, "numeric inverse found no solution before the deadline"};
  phi = o.phi;
  return {KinStatus::Ok, o.iterations, -1, {}};
}

}  // namespace ups::kin::detail

// Kinematics benchmarks. Run:
//   cmake --build build --target bench_kinematics && ./build/bench/bench_kinematics
// Figures and the machine they were measured on: docs/performance.md, "Kinematics".
//
// UPSarm: forward, inverse, indirect, direct (warm: seeded by the previous set point; cold:
// the look-up table), Jacobian, loading (the look-up table is built then). Generic robot:
// numeric inverse over 10,000 random reachable poses with the descriptions' iteration
// budgets, cold (no seed) and warm (a seed 0.02 rad/in away): success rate, time, work per
// call; and the cost of an unreachable pose (the whole budget). KDL (when found): ChainFkSolverPos_recursive and ChainIkSolverPos_NR_JL on
// the same effective chain (the UPSarm's Table 1 as loaded from upsarm-chain.toml).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <random>
#include <string>
#include <vector>

#include "../kinematics/src/dh_robot.hpp"
#include "../kinematics/src/upsarm.hpp"
#include "ups/kinematics.hpp"

#ifdef UPS_HAVE_KDL
#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_nr_jl.hpp>
#include <kdl/chainiksolvervel_pinv.hpp>
#endif

using namespace ups::kin;

namespace {


std::string robot_path(const char* name) {
  std::string here = __FILE__;
  return here.substr(0, here.rfind('/')) + "/../examples/robots/" + name;
}

const detail::UpsArm& arm() {
  static std::unique_ptr<Robot> r = default_robot();
  return dynamic_cast<const detail::UpsArm&>(*r);
}

Vec random_joints(const Robot& r, std::mt19937_64& rng, double margin = 0.01) {
  Vec q(r.num_joints());
  for (int i = 0; i < r.num_joints(); ++i) {
    const auto& j = r.info().joints[i];
    double m = margin * (j.max - j.min);
    q[i] = std::uniform_real_distribution<double>(j.min + m, j.max - m)(rng);
  }
  return q;
}

Vec rule_joints(const Robot& r, std::mt19937_64& rng) {
  Vec p = random_joints(r, rng);
  p[1] = 0;
  p[6] = 0;
  double sum = r.info().joints[3].max + r.info().joints[4].max + r.info().joints[5].max;
  double S = std::uniform_real_distribution<double>(0.5, sum - 0.5)(rng);
  for (int i = 3; i < 6; ++i) p[i] = S * r.info().joints[i].max / sum;
  return p;
}

std::vector<Vec> sample(int n, unsigned seed, bool rules) {
  std::mt19937_64 rng(seed);
  std::vector<Vec> v;
  for (int i = 0; i < n; ++i) v.push_back(rules ? rule_joints(arm(), rng) : random_joints(arm(), rng));
  return v;
}

void BM_UpsForward(benchmark::State& st) {
  auto phis = sample(1024, 1, false);
  std::size_t i = 0;
  for (auto _ : st) {
    Pose T = arm().forward(phis[i++ & 1023]);
    benchmark::DoNotOptimize(T);
  }
}
BENCHMARK(BM_UpsForward);

void BM_UpsInverse(benchmark::State& st) {
  auto phis = sample(1024, 2, true);
  std::vector<Pose> Ts;
  for (auto& p : phis) Ts.push_back(arm().forward(p));
  Vec out(10);
  InverseOptions o;
  std::size_t i = 0;
  for (auto _ : st) {
    KinResult r = arm().inverse(Ts[i++ & 1023], o, out);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_UpsInverse);

void BM_UpsIndirect(benchmark::State& st) {
  auto phis = sample(1024, 3, false);
  Vec q(10);
  std::size_t i = 0;
  for (auto _ : st) {
    KinResult r = arm().indirect(phis[i++ & 1023], q);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(q);
  }
}
BENCHMARK(BM_UpsIndirect);

// Warm: each q is one trajectory tick (32 ms at the wrist's maximum speeds) from the seed.
void BM_UpsDirectWarm(benchmark::State& st) {
  std::mt19937_64 rng(4);
  std::vector<Vec> seeds, qs;
  for (int k = 0; k < 1024; ++k) {
    Vec phi = random_joints(arm(), rng, 0.05), q;
    arm().indirect(phi, q);
    q[7] += deg2rad(std::uniform_real_distribution<double>(-1.44, 1.44)(rng));
    q[8] += std::uniform_real_distribution<double>(-0.128, 0.128)(rng);
    q[9] += std::uniform_real_distribution<double>(-0.128, 0.128)(rng);
    seeds.push_back(phi);
    qs.push_back(q);
  }
  Vec out(10);
  std::size_t i = 0;
  long iters = 0, calls = 0, maxit = 0;
  for (auto _ : st) {
    std::size_t k = i++ & 1023;
    KinResult r = arm().direct(qs[k], out, &seeds[k]);
    iters += r.iterations;
    maxit = std::max<long>(maxit, r.iterations);
    ++calls;
    benchmark::DoNotOptimize(out);
  }
  st.counters["newton_iterations_mean"] = static_cast<double>(iters) / calls;
  st.counters["newton_iterations_max"] = static_cast<double>(maxit);
}
BENCHMARK(BM_UpsDirectWarm);

void BM_UpsDirectCold(benchmark::State& st) {
  auto phis = sample(1024, 5, false);
  std::vector<Vec> qs;
  for (auto& p : phis) {
    Vec q;
    arm().indirect(p, q);
    qs.push_back(q);
  }
  Vec out(10);
  std::size_t i = 0;
  long iters = 0, calls = 0, maxit = 0;
  for (auto _ : st) {
    KinResult r = arm().direct(qs[i++ & 1023], out);
    iters += r.iterations;
    maxit = std::max<long>(maxit, r.iterations);
    ++calls;
    benchmark::DoNotOptimize(out);
  }
  st.counters["newton_iterations_mean"] = static_cast<double>(iters) / calls;
  st.counters["newton_iterations_max"] = static_cast<double>(maxit);
}
BENCHMARK(BM_UpsDirectCold);

// Loading the default robot: parse the description, build the model and its wrist look-up
// table (the constructor builds it, so no call ever does).
void BM_UpsLoad(benchmark::State& st) {
  for (auto _ : st) {
    auto r = default_robot();
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_UpsLoad)->Unit(benchmark::kMillisecond);

// The model's constructor alone (Table 1, the slider-crank constants, the look-up table).
void BM_UpsConstruct(benchmark::State& st) {
  for (auto _ : st) {
    detail::UpsArm r(arm().info(), arm().geometry());
    benchmark::DoNotOptimize(r.lut().data());
  }
}
BENCHMARK(BM_UpsConstruct)->Unit(benchmark::kMillisecond);

void BM_UpsJacobian(benchmark::State& st) {
  auto phis = sample(1024, 6, false);
  Jacobian J;
  std::size_t i = 0;
  for (auto _ : st) {
    arm().jacobian(phis[i++ & 1023], J);
    benchmark::DoNotOptimize(J);
  }
}
BENCHMARK(BM_UpsJacobian);

// Generic numeric inverse: 10,000 random reachable poses (forward of random joints within
// the limits), cold (no seed) or warm (a seed 0.02 rad/in away), with the description's
// iteration budgets and one kin::Data. Success = Ok and forward(φ) = T to 1e-9; also
// reported: the share solved within 1 ms (timed around the call, so it depends on the
// machine's load, unlike the result), time percentiles, and the machine-independent work
// per call from the Data's counters (Newton iterations, SLSQP fallbacks).
void generic_ik(benchmark::State& st, const char* file, bool warm, detail::IkMode mode) {
  auto loaded = load_robot_file(robot_path(file));
  detail::IkSettings s = dynamic_cast<const detail::DhRobot&>(*loaded).ik().settings();
  s.mode = mode;
  std::unique_ptr<Robot> robot = dynamic_cast<const detail::DhRobot&>(*loaded).with_settings(s);
  const int n = 10000;
  std::mt19937_64 rng(77);
  std::vector<Vec> phis;
  std::vector<Pose> Ts;
  for (int k = 0; k < n; ++k) {
    phis.push_back(random_joints(*robot, rng));
    Ts.push_back(robot->forward(phis.back()));
  }
  Data data(*robot);
  for (auto _ : st) {
    data.counters = {};
    int ok = 0, fast = 0;
    std::vector<double> us;
    std::vector<int> its;
    us.reserve(n);
    its.reserve(n);
    for (int k = 0; k < n; ++k) {
      Vec seed = phis[k], out;
      for (int i = 0; i < seed.size(); ++i) seed[i] += 0.02;
      InverseOptions o;
      o.data = &data;
      if (warm) o.seed = &seed;
      auto t0 = std::chrono::steady_clock::now();
      KinResult r = robot->inverse(Ts[k], o, out);
      auto t1 = std::chrono::steady_clock::now();
      double dt = std::chrono::duration<double, std::micro>(t1 - t0).count();
      us.push_back(dt);
      its.push_back(r.iterations);
      if (r && (robot->forward(out).matrix() - Ts[k].matrix()).cwiseAbs().maxCoeff() < 1e-9) {
        ++ok;
        fast += dt <= 1000.0;
      }
    }
    std::sort(us.begin(), us.end());
    std::sort(its.begin(), its.end());
    double sum = 0;
    for (double u : us) sum += u;
    st.counters["solved_pct"] = 100.0 * ok / n;
    st.counters["solved_in_1ms_pct"] = 100.0 * fast / n;
    st.counters["mean_us"] = sum / n;
    st.counters["median_us"] = us[n / 2];
    st.counters["p99_us"] = us[n * 99 / 100];
    st.counters["p999_us"] = us[n * 999 / 1000];
    st.counters["max_us"] = us.back();
    st.counters["iterations_median"] = its[n / 2];
    st.counters["iterations_p99"] = its[n * 99 / 100];
    st.counters["iterations_max"] = its.back();
    st.counters["slsqp_fallback_pct"] = 100.0 * data.counters.slsqp_fallbacks / n;
  }
}
BENCHMARK_CAPTURE(generic_ik, puma_cold, "puma560.toml", false, detail::IkMode::NewtonSlsqp)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik, puma_warm, "puma560.toml", true, detail::IkMode::NewtonSlsqp)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik, puma_cold_newton, "puma560.toml", false, detail::IkMode::Newton)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik, puma_cold_slsqp, "puma560.toml", false, detail::IkMode::Slsqp)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik, upsarm_chain_cold, "upsarm-chain.toml", false, detail::IkMode::NewtonSlsqp)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik, upsarm_chain_warm, "upsarm-chain.toml", true, detail::IkMode::NewtonSlsqp)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik, upsarm_chain_cold_newton, "upsarm-chain.toml", false, detail::IkMode::Newton)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik, upsarm_chain_cold_slsqp, "upsarm-chain.toml", false, detail::IkMode::Slsqp)->Iterations(1)->Unit(benchmark::kMillisecond);

// The most a call can cost: an unreachable pose spends the whole budget (Newton's
// max_iterations, then SLSQP's max_evaluations), with the Data's NLopt object or, without a
// Data, a temporary one per call.
void generic_ik_unreachable(benchmark::State& st, const char* file, bool with_data) {
  auto robot = load_robot_file(robot_path(file));
  Data data(*robot);
  InverseOptions o;
  if (with_data) o.data = &data;
  Pose far = Pose::Identity();
  far.translation() << 500, 0, 0;
  Vec out;
  int iterations = 0;
  for (auto _ : st) {
    KinResult r = robot->inverse(far, o, out);
    iterations = r.iterations;
    benchmark::DoNotOptimize(r);
  }
  st.counters["iterations"] = iterations;
}
BENCHMARK_CAPTURE(generic_ik_unreachable, puma_data, "puma560.toml", true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik_unreachable, puma_no_data, "puma560.toml", false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(generic_ik_unreachable, upsarm_chain_data, "upsarm-chain.toml", true)->Unit(benchmark::kMillisecond);

#ifdef UPS_HAVE_KDL
// The same effective chain in KDL: a fixed first segment with Rx(α0)Tx(a0), then per joint
// its RotZ/TransZ, with f_tip = [Rz(θ)Tz(d)] · Rx(α_next) Tx(a_next) (modified D-H split at
// the joint), the tool on the last segment.
struct KdlChain {
  KDL::Chain chain;
  KDL::JntArray qmin, qmax;
};

KDL::Frame to_kdl(const Pose& P) {
  KDL::Rotation R(P.linear()(0, 0), P.linear()(0, 1), P.linear()(0, 2), P.linear()(1, 0), P.linear()(1, 1),
                  P.linear()(1, 2), P.linear()(2, 0), P.linear()(2, 1), P.linear()(2, 2));
  return KDL::Frame(R, KDL::Vector(P.translation().x(), P.translation().y(), P.translation().z()));
}

KdlChain kdl_chain(const detail::DhRobot& r) {
  KdlChain k;
  const auto& L = r.links();
  const int n = static_cast<int>(L.size());
  auto pre = [&](int i) { return KDL::Frame(KDL::Rotation::RotX(L[i].alpha), KDL::Vector(0, 0, 0)) * KDL::Frame(KDL::Vector(L[i].a, 0, 0)); };
  k.chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::None), to_kdl(r.info().base) * pre(0)));
  for (int i = 0; i < n; ++i) {
    KDL::Frame tip = KDL::Frame(KDL::Rotation::RotZ(L[i].theta), KDL::Vector(0, 0, L[i].d));
    tip = tip * (i + 1 < n ? pre(i + 1) : to_kdl(r.info().tool));
    k.chain.addSegment(KDL::Segment(KDL::Joint(L[i].prismatic ? KDL::Joint::TransZ : KDL::Joint::RotZ), tip));
  }
  k.qmin.resize(n);
  k.qmax.resize(n);
  for (int i = 0; i < n; ++i) k.qmin(i) = r.info().joints[i].min, k.qmax(i) = r.info().joints[i].max;
  return k;
}

void BM_KdlForward(benchmark::State& st) {
  auto robot = load_robot_file(robot_path("upsarm-chain.toml"));
  KdlChain k = kdl_chain(dynamic_cast<detail::DhRobot&>(*robot));
  KDL::ChainFkSolverPos_recursive fk(k.chain);
  auto phis = sample(1024, 1, false);
  std::vector<KDL::JntArray> qs;
  for (auto& p : phis) {
    KDL::JntArray q(10);
    for (int i = 0; i < 10; ++i) q(i) = p[i];
    qs.push_back(q);
  }
  // Check it is the same map.
  KDL::Frame F;
  fk.JntToCart(qs[0], F);
  Pose T = arm().forward(phis[0]);
  double err = 0;
  for (int i = 0; i < 3; ++i) err = std::max(err, std::abs(F.p(i) - T.translation()(i)));
  st.counters["max_diff_vs_ups"] = err;
  std::size_t i = 0;
  for (auto _ : st) {
    fk.JntToCart(qs[i++ & 1023], F);
    benchmark::DoNotOptimize(F);
  }
}
BENCHMARK(BM_KdlForward);

void kdl_ik(benchmark::State& st, const char* file) {
  auto robot = load_robot_file(robot_path(file));
  const int nj = robot->num_joints();
  KdlChain k = kdl_chain(dynamic_cast<detail::DhRobot&>(*robot));
  KDL::ChainFkSolverPos_recursive fk(k.chain);
  KDL::ChainIkSolverVel_pinv vik(k.chain);
  KDL::ChainIkSolverPos_NR_JL ik(k.chain, k.qmin, k.qmax, fk, vik, 100, 1e-9);
  const int n = 2000;
  std::mt19937_64 rng(77);
  std::vector<KDL::Frame> Fs;
  for (int j = 0; j < n; ++j) {
    Vec p = random_joints(*robot, rng);
    Fs.push_back(to_kdl(robot->forward(p)));
  }
  KDL::JntArray q0(nj), out(nj);
  for (int i = 0; i < nj; ++i) q0(i) = 0.5 * (k.qmin(i) + k.qmax(i));
  for (auto _ : st) {
    int ok = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (int j = 0; j < n; ++j)
      if (ik.CartToJnt(q0, Fs[j], out) >= 0) ++ok;
    auto t1 = std::chrono::steady_clock::now();
    st.counters["solved_pct"] = 100.0 * ok / n;
    st.counters["mean_us"] = std::chrono::duration<double, std::micro>(t1 - t0).count() / n;
  }
}
BENCHMARK_CAPTURE(kdl_ik, puma_cold_nr_jl, "puma560.toml")->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(kdl_ik, upsarm_chain_cold_nr_jl, "upsarm-chain.toml")->Iterations(1)->Unit(benchmark::kMillisecond);
#endif

}  // namespace

BENCHMARK_MAIN();

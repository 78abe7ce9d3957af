// Cycle time: durations and planning times of the paper's law and of `enable timeoptimal`,
// side by side with the peers when they were found at configure time (UPS_PEERS_DIR, see
// docs/performance.md): Ruckig (Berscheid & Kröger 2021, acceleration-limited: max_jerk = ∞)
// for point-to-point moves, TOPP-RA (Pham & Pham 2018, its C++ library with the Seidel LP
// solver) for Cartesian paths, both on the UPSarm with the same programmed limits.
//
// BM_Durations/<set> runs once and reports durations (seconds) as counters: Listing 2, and
// seeded sets of random lines, arcs, splines and point-to-point moves. The other benchmarks
// time planning one segment.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "path.hpp"
#include "skip_check.hpp"
#include "topp.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "../tests/planner/programs.hpp"

#ifdef UPS_HAVE_RUCKIG
#include <ruckig/ruckig.hpp>
#endif
#ifdef UPS_HAVE_TOPPRA
#include <toppra/algorithm/toppra.hpp>
#include <toppra/constraint/linear_joint_acceleration.hpp>
#include <toppra/constraint/linear_joint_velocity.hpp>
#include <toppra/geometric_path/piecewise_poly_path.hpp>
#include <toppra/solver/seidel.hpp>
#endif

using namespace ups;

namespace {

constexpr double kTick = 0.032;

plan::Modal modal(const kin::Robot& r, bool optimal) {
  plan::Modal m = plan::Modal::defaults(r.info());
  m.accel_profile = m.decel_profile = plan::Profile::Square;
  m.time_optimal = optimal;
  return m;
}

struct Listing2 {
  kin::Vec E = kin::Vec(10), Fj = kin::Vec(10), F = kin::Vec(10);
  kin::Pose G = kin::Pose::Identity();
  explicit Listing2(const kin::Robot& r) {
    E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
    Fj << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
    G.linear() = kin::rxyz(kin::deg2rad(-10), kin::deg2rad(-10), kin::deg2rad(62.6));
    G.translation() << 125, -2, 10;
    r.indirect(Fj, F);
  }
  std::vector<plan::MotionCommand> commands(const kin::Robot& r, bool optimal) const {
    plan::MotionCommand c;
    c.modal = modal(r, optimal);
    c.points = {kin::Position::actuator(E)};
    std::vector<plan::MotionCommand> out{c};
    c.kind = plan::MotionKind::Line;
    c.points = {kin::Position::joint(Fj)};
    out.push_back(c);
    c.points = {kin::Position::trans(G)};
    out.push_back(c);
    return out;
  }
};

// A 10-actuator point-to-point move on the UPSarm, as bench_planner's.
plan::MotionCommand move_all(const kin::Robot& r, double f, bool optimal) {
  kin::Vec q(r.num_actuators());
  for (int i = 0; i < q.size(); ++i) {
    const auto& a = r.info().actuators[i];
    q[i] = a.home + f * (a.max - a.home) * 0.5;
  }
  plan::MotionCommand c;
  c.points.push_back(kin::Position::actuator(q));
  c.modal = modal(r, optimal);
  return c;
}

#ifdef UPS_HAVE_RUCKIG
// Ruckig's synchronized time-optimal duration, acceleration-limited, for the move from q0 to q1
// with the programmed limits (symmetric: acceleration = deceleration here).
double ruckig_duration(const kin::Robot& r, const plan::Modal& m, const kin::Vec& q0, const kin::Vec& q1) {
  ruckig::Ruckig<10> otg;
  ruckig::InputParameter<10> in;
  ruckig::Trajectory<10> traj;
  for (int i = 0; i < 10; ++i) {
    const auto& a = r.info().actuators[i];
    in.current_position[i] = q0[i];
    in.target_position[i] = q1[i];
    in.current_velocity[i] = in.current_acceleration[i] = in.target_velocity[i] = in.target_acceleration[i] = 0;
    in.max_velocity[i] = m.speed * a.vmax;
    in.max_acceleration[i] = m.acceleration * a.amax;
    in.max_jerk[i] = std::numeric_limits<double>::infinity();
  }
  if (otg.calculate(in, traj) != ruckig::Result::Working) return -1;
  return traj.get_duration();
}
#endif

#ifdef UPS_HAVE_TOPPRA
// TOPP-RA on ups's own actuator curve (the same cubic Hermite through the same nodes), with
// the programmed speed and acceleration limits (symmetric: acceleration = deceleration), rest
// to rest, on `grid` (uniform with that many intervals, or ups's own grid when given).
double toppra_duration(const plan::PathTable& t, const plan::Limits& lim, int intervals, const std::vector<double>* grid) {
  const int N = static_cast<int>(t.q.size()) - 1;
  toppra::Vectors pos, vel;
  std::vector<double> steps;
  for (int k = 0; k <= N; ++k) {
    pos.push_back(t.q[k]);
    vel.push_back(t.dq[k]);
    steps.push_back(static_cast<double>(k) / N);
  }
  auto path = std::make_shared<toppra::PiecewisePolyPath>(toppra::PiecewisePolyPath::CubicHermiteSpline(pos, vel, steps));
  const toppra::Vector V = lim.vmax(), A = lim.amax();
  auto ljv = std::make_shared<toppra::constraint::LinearJointVelocity>(-V, V);
  auto lja = std::make_shared<toppra::constraint::LinearJointAcceleration>(-A, A);
  lja->discretizationType(toppra::DiscretizationType::Interpolation);
  toppra::algorithm::TOPPRA algo({ljv, lja}, path);
  algo.solver(std::make_shared<toppra::solver::Seidel>());
  if (grid) {
    toppra::Vector g(grid->size());
    for (std::size_t i = 0; i < grid->size(); ++i) g[i] = (*grid)[i];
    algo.setGridpoints(g);
  } else {
    algo.setN(intervals);
  }
  if (algo.computePathParametrization(0, 0) != toppra::ReturnCode::OK) return -1;
  const auto& pd = algo.getParameterizationData();
  double T = 0;
  for (Eigen::Index i = 0; i + 1 < pd.gridpoints.size(); ++i) {
    const double v = std::sqrt(std::max(0.0, pd.parametrization[i])) + std::sqrt(std::max(0.0, pd.parametrization[i + 1]));
    if (!(v > 0)) return -1;
    T += 2 * (pd.gridpoints[i + 1] - pd.gridpoints[i]) / v;
  }
  return T;
}
#endif

// Durations of one set of commands, each planned from where the previous one ended (rest to
// rest, no blends), in seconds: the paper's law, timeoptimal, and the peers' optimum of the
// same move (Ruckig: point-to-point; TOPP-RA: paths, on ups's grid and on a uniform 2000).
struct Sums {
  double paper = 0, optimal = 0, continuous = 0, ruckig = 0, toppra = 0, toppra_uniform = 0;
  int segments = 0, peer_segments = 0;
  double worst_ratio = 0;   // largest optimal ticks / ceil(peer / T_t)
};

void durations(const kin::Robot& robot, const std::vector<plan::MotionCommand>& cmds, kin::Vec here, Sums& s) {
  const plan::Limits absolute(robot);
  for (plan::MotionCommand c : cmds) {
    plan::Segment fast, slow;
    try {
      c.modal.time_optimal = true;
      fast = plan::plan(robot, c, here);
      c.modal.time_optimal = false;
      slow = plan::plan(robot, c, here);
    } catch (const plan::PlanError&) {
      continue;
    }
    ++s.segments;
    s.paper += slow.law.duration();
    s.optimal += fast.law.duration();
    const plan::Limits lim = absolute.scaled(c.modal);
    double peer = -1;
    if (fast.path) {
      plan::ToppProblem pb;
      const plan::ToppSolution sol = plan::topp_path(*fast.path, lim, 0, 0, 4, 1 - 1e-9, pb);
      s.continuous += sol.duration;
#ifdef UPS_HAVE_TOPPRA
      peer = toppra_duration(*fast.path, lim, 0, &pb.s);
      const double uniform = toppra_duration(*fast.path, lim, 2000, nullptr);
      if (peer > 0 && uniform > 0) s.toppra += peer, s.toppra_uniform += uniform;
#endif
    } else {
      s.continuous += fast.law.duration();
#ifdef UPS_HAVE_RUCKIG
      peer = ruckig_duration(robot, c.modal, fast.q0, fast.q1);
      if (peer > 0) s.ruckig += peer;
#endif
    }
    if (peer > 0) {
      ++s.peer_segments;
      s.worst_ratio = std::max(s.worst_ratio, fast.law.total_ticks() / std::ceil(peer / kTick - 1e-9));
    }
    here = fast.q1;
  }
}

void report(benchmark::State& st, const Sums& s) {
  st.counters["segments"] = s.segments;
  st.counters["paper_s"] = s.paper;
  st.counters["topt_s"] = s.optimal;
  st.counters["topt_cont_s"] = s.continuous;
  st.counters["ruckig_s"] = s.ruckig;
  st.counters["toppra_s"] = s.toppra;
  st.counters["toppra2000_s"] = s.toppra_uniform;
  st.counters["peer_segments"] = s.peer_segments;
  st.counters["worst_vs_peer"] = s.worst_ratio;
}

// Arg 0: Listing 2 (square waves). 1: random lines, 2: arcs, 3: splines, 4: point-to-point
// (seeded, from Listing 2's F, each from where the previous ended), square waves and
// acceleration = deceleration, so that the peers' profiles and symmetric limits are the same.
void BM_Durations(benchmark::State& st) {
  auto robot = kin::default_robot();
  const Listing2 L(*robot);
  Sums s;
  for (auto _ : st) {
    s = Sums{};
    if (st.range(0) == 0) {
      durations(*robot, L.commands(*robot, false), robot->home(), s);
    } else {
      test::ProgramMix mix;
      mix.p2p = st.range(0) == 4, mix.single = 0, mix.line = st.range(0) == 1, mix.arc = st.range(0) == 2,
      mix.spline = st.range(0) == 3;
      test::ProgramGenerator gen(*robot, 1000 + static_cast<unsigned>(st.range(0)), mix);
      std::vector<plan::MotionCommand> cmds;
      kin::Vec here = L.F;
      for (int i = 0; i < 40; ++i) {
        plan::MotionCommand c = gen.next(here, i + 1);
        c.modal.deceleration = c.modal.acceleration;
        c.modal.accel_profile = c.modal.decel_profile = plan::Profile::Square;   // the peers' profiles
        c.modal.continuous = false;
        cmds.push_back(c);
        // Follow the arm where the paper's law would take it (the same end either way).
        try {
          here = plan::plan(*robot, c, here).q1;
        } catch (const plan::PlanError&) {
        }
      }
      durations(*robot, cmds, L.F, s);
    }
  }
  report(st, s);
}
BENCHMARK(BM_Durations)->DenseRange(0, 4)->Iterations(1)->Unit(benchmark::kMillisecond);

// Planning one segment with every check (the workspace box included), per mode.
void BM_PlanPointToPoint10(benchmark::State& st) {
  auto robot = kin::default_robot();
  const auto cmd = move_all(*robot, 0.7, st.range(0));
  for (auto _ : st) benchmark::DoNotOptimize(plan::plan(*robot, cmd, robot->home()));
  st.counters["ticks"] = plan::plan(*robot, cmd, robot->home()).law.total_ticks();
}
BENCHMARK(BM_PlanPointToPoint10)->Arg(0)->Arg(1);

// The checks of the same planned move alone (paper's law), Arg 0: with proven step bounds
// (planner/src/skip_check.hpp, what plan() runs), Arg 1: every tick through Limits::check.
void BM_CheckPointToPoint10(benchmark::State& st) {
  auto robot = kin::default_robot();
  const auto cmd = move_all(*robot, 0.7, false);
  const plan::Segment seg = plan::plan(*robot, cmd, robot->home());
  const plan::Limits lim = plan::Limits(*robot).scaled(cmd.modal);
  for (auto _ : st)
    benchmark::DoNotOptimize(st.range(0) == 0 ? plan::check_ticks_fast(seg, lim) : plan::check_ticks_dense(seg, lim));
  plan::SkipStats stats;
  plan::check_ticks_fast(seg, lim, &stats);
  st.counters["ticks"] = seg.law.total_ticks() + 1;
  st.counters["evaluated"] = st.range(0) == 0 ? stats.anchors : seg.law.total_ticks() + 1;
  if (st.range(0) == 0) st.counters["tries"] = stats.tries;
}
BENCHMARK(BM_CheckPointToPoint10)->Arg(0)->Arg(1);

// The synchronized time-optimal timing alone (sync_laws: Ruckig's two steps on whole ticks),
// without the checks: what Ruckig computes.
void BM_SyncLaws10(benchmark::State& st) {
  auto robot = kin::default_robot();
  const auto cmd = move_all(*robot, 0.7, true);
  const plan::Limits lim = plan::Limits(*robot).scaled(cmd.modal);
  const kin::Vec d = cmd.points[0].values - robot->home();
  std::vector<plan::AxisLaw> laws;
  for (auto _ : st) benchmark::DoNotOptimize(plan::sync_laws(d, lim, plan::Profile::Square, plan::Profile::Square, laws));
  st.counters["ticks"] = plan::sync_laws(d, lim, plan::Profile::Square, plan::Profile::Square, laws);
}
BENCHMARK(BM_SyncLaws10);

#ifdef UPS_HAVE_RUCKIG
void BM_Ruckig10(benchmark::State& st) {
  auto robot = kin::default_robot();
  const auto cmd = move_all(*robot, 0.7, true);
  const kin::Vec q0 = robot->home(), q1 = cmd.points[0].values;
  double T = 0;
  for (auto _ : st) {
    T = ruckig_duration(*robot, cmd.modal, q0, q1);
    benchmark::DoNotOptimize(T);
  }
  st.counters["ticks"] = std::ceil(T / kTick);
}
BENCHMARK(BM_Ruckig10);
#endif

// Listing 2's lines, planned with every check: Arg 0 = E→F, 1 = F→G; Arg 2: 0 paper, 1 timeoptimal.
void BM_PlanListing2Line(benchmark::State& st) {
  auto robot = kin::default_robot();
  const Listing2 L(*robot);
  const auto cmds = L.commands(*robot, st.range(1));
  const kin::Vec from = st.range(0) == 0 ? L.E : L.F;
  const plan::MotionCommand& c = cmds[1 + st.range(0)];
  for (auto _ : st) benchmark::DoNotOptimize(plan::plan(*robot, c, from));
  st.counters["ticks"] = plan::plan(*robot, c, from).law.total_ticks();
}
BENCHMARK(BM_PlanListing2Line)->Args({0, 0})->Args({0, 1})->Args({1, 0})->Args({1, 1})->Unit(benchmark::kMicrosecond);

#ifdef UPS_HAVE_TOPPRA
// TOPP-RA alone on E→F's actuator curve, on ups's grid (the same discretised problem).
void BM_ToppRaLineEtoF(benchmark::State& st) {
  auto robot = kin::default_robot();
  const Listing2 L(*robot);
  const auto cmds = L.commands(*robot, true);
  const plan::Segment seg = plan::plan(*robot, cmds[1], L.E);
  const plan::Limits lim = plan::Limits(*robot).scaled(cmds[1].modal);
  plan::ToppProblem pb;
  plan::topp_path(*seg.path, lim, 0, 0, 4, 1 - 1e-9, pb);
  double T = 0;
  for (auto _ : st) {
    T = toppra_duration(*seg.path, lim, 0, &pb.s);
    benchmark::DoNotOptimize(T);
  }
  st.counters["seconds"] = T;
  st.counters["intervals"] = pb.M;
}
BENCHMARK(BM_ToppRaLineEtoF)->Unit(benchmark::kMicrosecond);
#endif

// ups's reachability analysis alone on the same curve (grid, refinement, margins).
void BM_ToppLineEtoF(benchmark::State& st) {
  auto robot = kin::default_robot();
  const Listing2 L(*robot);
  const auto cmds = L.commands(*robot, true);
  const plan::Segment seg = plan::plan(*robot, cmds[1], L.E);
  const plan::Limits lim = plan::Limits(*robot).scaled(cmds[1].modal);
  plan::ToppProblem pb;
  double T = 0;
  for (auto _ : st) {
    T = plan::topp_path(*seg.path, lim, 0, 0, 4, 1 - 1e-9, pb).duration;
    benchmark::DoNotOptimize(T);
  }
  st.counters["seconds"] = T;
  st.counters["intervals"] = pb.M;
}
BENCHMARK(BM_ToppLineEtoF)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();

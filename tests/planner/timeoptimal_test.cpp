// enable timeoptimal, tool speeds and blend zones: Listing 2 against the paper's law, the
// reachability analysis against a dense dynamic-programming solution of the same discretised
// problem, point-to-point durations against the synchronized minimum computed apart, the limits at
// every tick (the oracle of oracle.hpp, not plan::Limits), how much of some limit every tick
// uses, the TCP's speed on a line, and a blended stroke's reach.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <algorithm>
#include <random>

#include "oracle.hpp"
#include "path.hpp"
#include "programs.hpp"
#include "topp.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

struct Listing2Points {
  kin::Vec E = kin::Vec(10), Fj = kin::Vec(10), F = kin::Vec(10);   // F: joint values Fj in actuator space
  kin::Pose G = kin::Pose::Identity();
  Listing2Points() {
    E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
    Fj << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
    G.linear() = kin::rxyz(kin::deg2rad(-10), kin::deg2rad(-10), kin::deg2rad(62.6));
    G.translation() << 125, -2, 10;
    auto robot = kin::default_robot();
    EXPECT_TRUE(robot->indirect(Fj, F));
  }
};

plan::Modal square(const kin::Robot& r, bool optimal) {
  plan::Modal m = plan::Modal::defaults(r.info());
  m.accel_profile = m.decel_profile = plan::Profile::Square;
  m.time_optimal = optimal;
  return m;
}

long listing2_ticks(const kin::Robot& robot, const plan::Modal& m) {
  const Listing2Points L;
  plan::Planner p(robot, robot.home());
  plan::MotionCommand c;
  c.modal = m;
  c.points = {kin::Position::actuator(L.E)};
  p.append(c);
  c.kind = plan::MotionKind::Line;
  c.points = {kin::Position::joint(L.Fj)};
  p.append(c);
  c.points = {kin::Position::trans(L.G)};
  p.append(c);
  return p.end_tick();
}

Eigen::Vector3d tcp(const kin::Robot& r, const kin::Vec& q) {
  kin::Vec phi(r.num_joints());
  EXPECT_TRUE(r.direct(q, phi));
  return r.forward(phi).translation();
}

// The largest share of its programmed limit any actuator uses at time t of a time-optimal
// Cartesian segment, with the stretch of rounding to ticks taken out (speeds × f, accelerations
// × f²).
double unstretched_usage(const plan::Segment& seg, const plan::Limits& lim, double t) {
  kin::Vec q, qd, qdd;
  seg.eval(t, q, qd, qdd);
  const double f = seg.optimal->stretch;
  double u = 0;
  for (int i = 0; i < q.size(); ++i) {
    u = std::max(u, std::abs(qd[i]) / lim.vmax()[i] * f);
    const double L = qd[i] * qdd[i] >= 0 ? lim.amax()[i] : lim.dmax()[i];
    u = std::max(u, std::abs(qdd[i]) / L * f * f);
  }
  return u;
}

}  // namespace

TEST(TimeOptimal, Listing2TakesAtMostTwoThirdsOfThePapersLaw) {
  auto robot = kin::default_robot();
  const long paper = listing2_ticks(*robot, square(*robot, false));
  const long fast = listing2_ticks(*robot, square(*robot, true));
  EXPECT_EQ(paper, 1090);
  EXPECT_LE(fast, 0.65 * paper) << fast << " ticks against " << paper;
  std::cout << "Listing 2, square waves: " << paper << " ticks under the paper's law, " << fast << " time-optimal\n";
}

TEST(TimeOptimal, ThePapersGoldenNumbersAreUnchangedWhenItIsOff) {
  auto robot = kin::default_robot();
  plan::Planner p(*robot, robot->home());
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(robot->info());
  c.modal.acceleration = 0.5;
  c.single = plan::SingleAxis{kin::Space::Actuator, 2, 50.75};
  const plan::Segment& a = p.append(c);
  EXPECT_EQ(a.law.accel_ticks, 20);
  EXPECT_EQ(a.law.slew_ticks, 92);
  EXPECT_EQ(a.law.decel_ticks, 50);
}

// The reachability analysis is optimal for the discretised problem: a dynamic programme over
// 250 levels of ṡ (x = ṡ² on a square-law grid) at every grid point, with every transition the problem allows, finds no
// faster profile, and comes within 1 % of it.
TEST(TimeOptimal, ReachabilityMatchesADenseDynamicProgramme) {
  auto robot = kin::default_robot();
  const Listing2Points L;
  test::ProgramGenerator gen(*robot, 11);
  std::vector<plan::MotionCommand> cmds;
  plan::MotionCommand c;
  c.modal = square(*robot, true);
  c.kind = plan::MotionKind::Line;
  c.points = {kin::Position::trans(robot->forward([&] {
    kin::Vec phi(10);
    robot->direct(L.F, phi);
    return phi;
  }()) * Eigen::Translation3d(3, -4, 2))};
  cmds.push_back(c);
  for (int i = 0; i < 3; ++i) {
    plan::MotionCommand r = gen.next(L.F, 1);
    r.modal = square(*robot, true);
    if (r.kind == plan::MotionKind::PointToPoint) continue;
    cmds.push_back(r);
  }
  int compared = 0;
  for (const auto& cmd : cmds) {
    plan::Segment seg;
    try {
      seg = plan::plan(*robot, cmd, L.F);
    } catch (const plan::PlanError&) {
      continue;
    }
    ASSERT_TRUE(seg.path);
    const plan::Limits lim = plan::Limits(*robot).scaled(cmd.modal);
    plan::ToppProblem pb = plan::topp_problem(*seg.path, lim, 0, 0, 1);
    const plan::ToppSolution sol = plan::topp_solve(pb);
    ASSERT_TRUE(sol.ok);
    const int M = pb.M, levels = 250;
    double xmax = 0;
    for (double x : sol.x) xmax = std::max(xmax, x);
    xmax *= 2;
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<double> best(levels + 1, inf), next(levels + 1);
    best[0] = 0;   // at rest at s = 0
    for (int j = 0; j < M; ++j) {
      std::fill(next.begin(), next.end(), inf);
      for (int a = 0; a <= levels; ++a) {
        if (best[a] == inf) continue;
        const double xa = xmax * (a * a) / (static_cast<double>(levels) * levels);
        for (int b = 0; b <= (j == M - 1 ? 0 : levels); ++b) {
          const double xb = xmax * (b * b) / (static_cast<double>(levels) * levels);
          const double u = (xb - xa) / (2 * pb.delta[j]);
          if (!pb.feasible(j, xa, u, 1e-12)) continue;
          const double v = std::sqrt(xa) + std::sqrt(xb);
          if (!(v > 0)) continue;
          next[b] = std::min(next[b], best[a] + 2 * pb.delta[j] / v);
        }
      }
      best.swap(next);
    }
    const double dp = best[0];
    ASSERT_TRUE(std::isfinite(dp));
    EXPECT_LE(sol.duration, dp * (1 + 1e-9)) << "the dynamic programme found a faster profile";
    EXPECT_LE(dp, sol.duration * 1.01) << "reachability " << sol.duration << " s, DP " << dp << " s";
    ++compared;
    std::cout << plan::motion_word(cmd.kind) << ": reachability " << sol.duration << " s on " << M << " intervals, DP " << dp
              << " s (" << (dp / sol.duration - 1) * 100 << " % longer)\n";
  }
  EXPECT_GE(compared, 2);
}

// Point-to-point: the duration is the synchronized minimum — the largest of the actuators'
// least times (the paper's law at full speed for each alone: for these rest-to-rest profiles
// every longer duration can be met too) — rounded up to whole ticks, never longer than the
// paper's law; every actuator starts and ends with the segment.
TEST(TimeOptimal, PointToPointTakesTheSynchronizedMinimum) {
  auto robot = kin::default_robot();
  test::ProgramGenerator gen(*robot, 5);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0.05, 1.0);
  const double T = 0.032;
  int optimal = 0, moves = 0;
  for (int trial = 0; trial < 60; ++trial) {
    plan::MotionCommand c;
    c.points = {gen.random_target()};
    c.modal = plan::Modal::defaults(robot->info());
    c.modal.speed = U(rng), c.modal.acceleration = U(rng), c.modal.deceleration = U(rng);
    c.modal.accel_profile = trial % 2 ? plan::Profile::Square : plan::Profile::Sinusoidal;
    c.modal.decel_profile = trial % 3 ? plan::Profile::Square : plan::Profile::Sinusoidal;
    c.modal.time_optimal = true;
    plan::Segment fast;
    try {
      fast = plan::plan(*robot, c, robot->home());
    } catch (const plan::PlanError&) {
      continue;
    }
    c.modal.time_optimal = false;
    const plan::Segment paper = plan::plan(*robot, c, robot->home());
    ++moves;
    EXPECT_LE(fast.law.total_ticks(), paper.law.total_ticks());
    if (!fast.optimal) continue;   // fell back to the paper's law (a tick off its straight line failed)
    ++optimal;
    double least = 0;
    for (int i = 0; i < 10; ++i) {
      const double D = std::abs(fast.q1[i] - fast.q0[i]);
      if (!(D > 1e-12)) continue;
      const auto& a = robot->info().actuators[i];
      const plan::AxisTimes t = plan::axis_times(D, a.vmax * c.modal.speed, a.amax * c.modal.acceleration,
                                                 a.dmax * c.modal.deceleration, c.modal.accel_profile, c.modal.decel_profile);
      least = std::max(least, t.accel + t.slew + t.decel);
    }
    EXPECT_EQ(fast.law.total_ticks(), static_cast<int>(std::ceil(least / T))) << "trial " << trial;
    // Every actuator moves over the whole segment: on its way at the last tick but one.
    kin::Vec q, qd, qdd;
    fast.eval((fast.law.total_ticks() - 1) * T, q, qd, qdd);
    for (int i = 0; i < 10; ++i) {
      if (std::abs(fast.q1[i] - fast.q0[i]) > 1e-3) {
        EXPECT_NE(q[i], fast.q1[i]) << "actuator " << i + 1 << ", trial " << trial;
      }
    }
  }
  EXPECT_GE(moves, 20);
  EXPECT_GE(optimal, moves * 8 / 10);
}

// Random Cartesian paths and moves with timeoptimal: every tick within every programmed limit
// (the oracle), and every tick of a path between its ends uses at least 97 % of some limit,
// the stretch of rounding to ticks taken out.
TEST(TimeOptimal, EveryTickWithinTheLimitsAndSomeLimitNearlyFullyUsed) {
  auto robot = kin::default_robot();
  const Listing2Points L;
  test::ProgramMix mix;
  mix.continuous = 0;
  mix.p2p = 0.15;
  mix.single = 0.05;
  test::ProgramGenerator gen(*robot, 23, mix);
  int paths = 0;
  double lowest = 1;
  kin::Vec here = L.F;
  int refused = 0;
  long counted = 0, excused = 0, below = 0;
  for (int trial = 0; trial < 40; ++trial) {
    plan::MotionCommand c = gen.next(here, trial + 1);
    c.modal.time_optimal = true;
    c.modal.continuous = false;
    plan::Segment seg;
    try {
      seg = plan::plan(*robot, c, here);
    } catch (const plan::PlanError&) {
      ++refused;
      continue;
    }
    test::Oracle oracle(*robot, 0.032);
    oracle.modal[1] = c.modal;
    plan::Timeline tl(*robot, here);
    tl.attach(seg, 0);
    auto v = oracle.run([&](long k) { return tl.sample(k); }, 0, tl.end_tick() + 1);
    EXPECT_FALSE(v) << v->text();
    if (seg.path && seg.optimal) {
      ++paths;
      const plan::Limits lim = plan::Limits(*robot).scaled(c.modal);
      const int n = seg.law.total_ticks();
      const auto& o = *seg.optimal;
      for (int k = 1; k < n; ++k) {
        ++counted;
        const double u = unstretched_usage(seg, lim, k * 0.032);
        if (u >= 0.97) continue;
        // A tick below 97 % is excused inside an interval where the profile switches between
        // arcs of the optimum (the discrete profile takes an interval to switch; the continuous
        // one switches at once).
        bool near_switch = false;
        for (std::size_t j = 0; j < o.switching.size() && !near_switch; ++j)
          near_switch = o.switching[j] && o.t[j] <= k * 0.032 && o.t[j + 1] >= k * 0.032;
        if (near_switch) {
          ++excused;
          continue;
        }
        lowest = std::min(lowest, u);
        EXPECT_GE(u, 0.85) << "tick " << k << " of " << n << ", trial " << trial;
        ++below;
      }
    }
    here = seg.q1;
  }
  EXPECT_GE(paths, 8);
  // Near a point where an actuator reverses on a sharply bent actuator curve (q'_i = 0, |q''_i|
  // large: TOPP's "dynamic singularity") the discrete profile keeps a few ticks below 97 %.
  EXPECT_LE(excused, counted / 20);
  EXPECT_LE(below, counted / 100);
  std::cout << paths << " time-optimal paths (" << refused << " commands refused), " << counted << " ticks: " << excused
            << " below 97 % of every limit inside a switch, " << below << " elsewhere (the least " << lowest << ")\n";
}

// linearspeed holds the TCP's speed on a line to 1 %, under the paper's law and time-optimal.
TEST(ToolSpeed, LinearSpeedHoldsTheTcpOnALine) {
  auto robot = kin::default_robot();
  const Listing2Points L;
  kin::Vec phi(10);
  ASSERT_TRUE(robot->direct(L.F, phi));
  const kin::Pose start = robot->forward(phi);
  for (bool optimal : {false, true}) {
    plan::MotionCommand c;
    c.kind = plan::MotionKind::Line;
    c.modal = square(*robot, optimal);
    c.modal.linear_speed = 2.0;   // in/s
    c.points = {kin::Position::trans(Eigen::Translation3d(0, 10, 0) * start)};
    const plan::Segment seg = plan::plan(*robot, c, L.F);
    double top = 0;
    kin::Vec q, qd, qdd;
    seg.eval(0, q, qd, qdd);
    Eigen::Vector3d prev = tcp(*robot, q);
    for (int k = 1; k <= seg.law.total_ticks(); ++k) {
      seg.eval(k * 0.032, q, qd, qdd);
      const Eigen::Vector3d p = tcp(*robot, q);
      top = std::max(top, (p - prev).norm() / 0.032);
      prev = p;
    }
    EXPECT_LE(top, 2.0 * 1.01) << (optimal ? "time-optimal" : "the paper's law");
    EXPECT_GE(top, 2.0 * 0.99) << (optimal ? "time-optimal" : "the paper's law");
    EXPECT_NEAR(seg.law.total_ticks() * 0.032, 10 / 2.0, optimal ? 1.0 : 2.0);
  }
}

// A short back-and-forth stroke with continuouspath: the paper's transition turns early; with
// blendzone X the arm comes within X of the stroke's end, and no tick of the transition is
// further than X from the corner.
TEST(BlendZone, ABlendedStrokeReachesItsEndWithinTheZone) {
  auto robot = kin::default_robot();
  const Listing2Points L;
  kin::Vec phi(10);
  ASSERT_TRUE(robot->direct(L.F, phi));
  const kin::Pose start = robot->forward(phi);
  const Eigen::Vector3d dir(0, 1, 0);
  const double stroke = 8.71;
  auto reach = [&](double zone, int& blend) {
    plan::Planner p(*robot, L.F);
    plan::MotionCommand c;
    c.kind = plan::MotionKind::Line;
    c.modal = plan::Modal::defaults(robot->info());
    c.modal.continuous = true;
    c.modal.blend_zone = zone;
    c.points = {kin::Position::trans(Eigen::Translation3d(stroke * dir) * start)};
    p.append(c);
    c.points = {kin::Position::trans(start)};
    p.append(c);
    blend = p.segments()[0].blend_ticks();
    const Eigen::Vector3d corner = start.translation() + stroke * dir;
    double far = 0, worst = 0;
    for (long k = 0; k <= p.end_tick(); ++k) {
      const plan::Setpoint sp = p.sample(k);
      const Eigen::Vector3d x = tcp(*robot, sp.q);
      far = std::max(far, (x - start.translation()).dot(dir));
      if (sp.blending) worst = std::max(worst, (x - corner).norm());
    }
    if (std::isfinite(zone)) {
      EXPECT_LE(worst, zone * (1 + 1e-9) + 1e-9);
    }
    return far;
  };
  int blend = 0;
  const double paper = reach(std::numeric_limits<double>::infinity(), blend);
  EXPECT_GT(blend, 0);
  EXPECT_LT(paper, stroke - 0.5);
  for (double zone : {1.0, 0.25}) {
    const double zoned = reach(zone, blend);
    EXPECT_GT(blend, 0) << "zone " << zone;
    EXPECT_GE(zoned, stroke - zone) << "zone " << zone;
    std::cout << "stroke " << stroke << " in: reaches " << paper << " in blended, " << zoned << " in with blendzone " << zone
              << " (blend of " << blend << " ticks)\n";
  }
  EXPECT_NEAR(reach(0.0, blend), stroke, 1e-6);
  EXPECT_EQ(blend, 0);
}

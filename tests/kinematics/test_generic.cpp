// The generic modified-D-H robot and its numeric inverse.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "common.hpp"
#include "dh_robot.hpp"

using namespace kt;

TEST(GenericRobot, UpsArmChainHasTheUpsArmsForwardMap) {
  auto chain = load_robot_file(robot_path("upsarm-chain.toml"));
  ASSERT_EQ(chain->num_joints(), 10);
  std::mt19937_64 rng(21);
  for (int t = 0; t < 1000; ++t) {
    Vec phi = random_joints(arm(), rng);
    ASSERT_LT(pose_distance(chain->forward(phi), arm().forward(phi)), 1e-12);
  }
}

TEST(GenericRobot, SecondIndependentInverseOfTheUpsArm) {
  // The chain's numeric inverse reaches what the UPSarm's closed form reaches (G, F, and
  // random rule configurations); they may pick different redundant solutions.
  auto chain = load_robot_file(robot_path("upsarm-chain.toml"));
  std::mt19937_64 rng(22);
  int solved = 0, trials = 150;
  for (int t = 0; t < trials; ++t) {
    Vec phi = random_rule_joints(arm(), rng);
    Pose T = arm().forward(phi);
    Vec a, b;
    ASSERT_TRUE(arm().inverse(T, InverseOptions{}, a));
    KinResult r = chain->inverse(T, InverseOptions{}, b);
    if (!r) continue;
    ++solved;
    EXPECT_LT(pose_distance(chain->forward(b), T), 1e-9);
    EXPECT_LT(pose_distance(arm().forward(a), chain->forward(b)), 1e-9);
    EXPECT_EQ(chain->joint_out_of_limits(b), -1);
  }
  EXPECT_GE(solved, trials - 1);
  Vec g;
  ASSERT_TRUE(chain->inverse(trans(-10, -10, 62.6, 125, -2, 10), InverseOptions{}, g));
  EXPECT_LT(pose_distance(chain->forward(g), trans(-10, -10, 62.6, 125, -2, 10)), 1e-9);
}

TEST(GenericRobot, PumaForwardOfInverseFromColdAndWarmSeeds) {
  auto puma = load_robot_file(robot_path("puma560.toml"));
  std::mt19937_64 rng(23);
  int cold = 0, warm = 0;
  const int n = 300;
  for (int t = 0; t < n; ++t) {
    Vec phi = random_joints(*puma, rng, 0.01), out;
    Pose T = puma->forward(phi);
    if (puma->inverse(T, InverseOptions{}, out)) {
      ++cold;
      EXPECT_LT(pose_distance(puma->forward(out), T), 1e-9);
      EXPECT_EQ(puma->joint_out_of_limits(out), -1);
    }
    Vec seed = phi;
    for (int i = 0; i < 6; ++i) seed[i] += 0.02;
    InverseOptions o;
    o.seed = &seed;
    if (puma->inverse(T, o, out)) {
      ++warm;
      EXPECT_LT(pose_distance(puma->forward(out), T), 1e-9);
    }
  }
  // Success is counted against the descriptions' iteration budgets; speed is measured in the
  // benchmark.
  EXPECT_GE(cold, n - 3);
  EXPECT_EQ(warm, n);
}

namespace {

// A generic robot with the given solver (and, when given, budgets); success is asserted,
// speed is the benchmark's business.
std::unique_ptr<Robot> generic(const char* file, detail::IkMode mode, int max_iterations = -1, int max_evaluations = -1) {
  auto r = load_robot_file(robot_path(file));
  auto& dh = dynamic_cast<detail::DhRobot&>(*r);
  detail::IkSettings s = dh.ik().settings();
  s.mode = mode;
  if (max_iterations > 0) s.max_iterations = max_iterations;
  if (max_evaluations > 0) s.max_evaluations = max_evaluations;
  return dh.with_settings(s);
}

// Cold inverses of random reachable poses (forward of random joints within the limits);
// returns how many were solved, each checked to 1e-9 and within the limits.
int solve_cold(const Robot& r, int n, unsigned seed, Data* data = nullptr) {
  std::mt19937_64 rng(seed);
  int ok = 0;
  InverseOptions o;
  o.data = data;
  for (int t = 0; t < n; ++t) {
    Vec phi = random_joints(r, rng, 0.01), out;
    Pose T = r.forward(phi);
    if (!r.inverse(T, o, out)) continue;
    EXPECT_LT(pose_distance(r.forward(out), T), 1e-9);
    EXPECT_EQ(r.joint_out_of_limits(out), -1);
    ++ok;
  }
  return ok;
}

}  // namespace

TEST(GenericRobot, EachSolverAloneAlsoSolves) {
  for (detail::IkMode m : {detail::IkMode::Newton, detail::IkMode::Slsqp}) {
    auto r = generic("puma560.toml", m);
    std::mt19937_64 rng(24);
    int ok = 0;
    for (int t = 0; t < 60; ++t) {
      Vec phi = random_joints(*r, rng, 0.01), out;
      Pose T = r->forward(phi);
      if (r->inverse(T, InverseOptions{}, out)) {
        ++ok;
        EXPECT_LT(pose_distance(r->forward(out), T), 1e-9);
      }
    }
    EXPECT_GE(ok, 57) << (m == detail::IkMode::Newton ? "newton" : "slsqp");
  }
}

TEST(GenericRobot, ColdInverseSolvesEveryRandomReachablePose) {
  // Both benchmark robots, the default sequence and Newton alone, with the descriptions'
  // budgets: each pose is solved (the benchmark reports rates over 10,000).
  for (const char* file : {"puma560.toml", "upsarm-chain.toml"}) {
    auto seq = load_robot_file(robot_path(file));
    Data data(*seq);
    EXPECT_EQ(solve_cold(*seq, 400, 31, &data), 400) << file << " newton-slsqp";
    EXPECT_EQ(data.counters.calls, 400) << file;
    EXPECT_EQ(data.counters.solved, 400) << file;
    auto newton = generic(file, detail::IkMode::Newton);
    EXPECT_EQ(solve_cold(*newton, 400, 32), 400) << file << " newton";
  }
}

TEST(GenericRobot, NewtonNeedsFewIterationsFromAColdStart) {
  // The start table and the restart rule keep the iteration count low: an iteration
  // budget, not a time one.
  for (const char* file : {"puma560.toml", "upsarm-chain.toml"}) {
    auto r = generic(file, detail::IkMode::Newton);
    std::mt19937_64 rng(33);
    std::vector<int> its;
    for (int t = 0; t < 400; ++t) {
      Vec phi = random_joints(*r, rng, 0.01), out;
      KinResult k = r->inverse(r->forward(phi), InverseOptions{}, out);
      ASSERT_TRUE(k) << file;
      its.push_back(k.iterations);
    }
    std::sort(its.begin(), its.end());
    EXPECT_LE(its[200], 12) << file << " median";
    EXPECT_LE(its[396], 200) << file << " 99th percentile";
  }
}

TEST(GenericRobot, SlsqpAloneSolvesTheUpsArmChain) {
  auto r = generic("upsarm-chain.toml", detail::IkMode::Slsqp);
  EXPECT_GE(solve_cold(*r, 60, 35), 57);
}

TEST(GenericRobot, RestartsAreSeeded) {
  // Same description (same random_seed), same calls: the same answers, bit for bit.
  auto a = generic("upsarm-chain.toml", detail::IkMode::Newton);
  auto b = generic("upsarm-chain.toml", detail::IkMode::Newton);
  std::mt19937_64 rng(36);
  for (int t = 0; t < 100; ++t) {
    Vec phi = random_joints(*a, rng, 0.01), x, y;
    Pose T = a->forward(phi);
    ASSERT_TRUE(a->inverse(T, InverseOptions{}, x));
    ASSERT_TRUE(b->inverse(T, InverseOptions{}, y));
    EXPECT_EQ(x, y);
  }
}

TEST(GenericRobot, UnreachablePoseFailsWhenTheBudgetIsSpent) {
  // Newton spends its steps, SLSQP its evaluations, exactly the budgets; nothing is written.
  auto puma = load_robot_file(robot_path("puma560.toml"));
  const auto& s = dynamic_cast<const detail::DhRobot&>(*puma).ik().settings();
  Data data(*puma);
  InverseOptions o;
  o.data = &data;
  Vec out = Vec::Constant(6, 42.0);
  KinResult r = puma->inverse(trans(0, 0, 0, 500, 0, 0), o, out);
  EXPECT_EQ(r.status, KinStatus::NoConvergence);
  EXPECT_EQ(out[0], 42.0);  // nothing written on failure
  EXPECT_EQ(data.counters.calls, 1);
  EXPECT_EQ(data.counters.solved, 0);
  EXPECT_EQ(data.counters.slsqp_fallbacks, 1);
  EXPECT_EQ(data.counters.iterations, s.max_iterations);
  EXPECT_EQ(data.counters.evaluations, s.max_evaluations);
  EXPECT_EQ(r.iterations, s.max_iterations + s.max_evaluations);
  EXPECT_GT(data.counters.restarts, 16);
}

TEST(GenericRobot, ActuatorIsJointByDefaultOrLinear) {
  auto puma = load_robot_file(robot_path("puma560.toml"));
  Vec phi = joints_ext(*puma, {10, -20, 30, 40, 50, 60}), q, back;
  ASSERT_TRUE(puma->indirect(phi, q));
  EXPECT_LT((q - phi).norm(), 1e-15);
  ASSERT_TRUE(puma->direct(q, back));
  EXPECT_LT((back - phi).norm(), 1e-15);
}

TEST(Description, ErrorsNameTheFileAndKey) {
  std::string text(default_robot_toml());
  auto bad = [&](const std::string& from, const std::string& to, const std::string& expect) {
    std::string t = text;
    auto p = t.find(from);
    ASSERT_NE(p, std::string::npos) << from;
    t.replace(p, from.size(), to);
    try {
      parse_robot(t, "x.toml");
      ADD_FAILURE() << "no error for " << to;
    } catch (const DescriptionError& e) {
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
  };
  bad("a2 = ", "a2 = \"far\" #", "x.toml: kinematics.a2: expected a number, found the string \"far\"");
  bad("type = \"upsarm\"", "type = \"delta\"", "kinematics.type: expected \"upsarm\" or \"dh\"");
  bad("p0 = [", "p0 = [1.0, ", "kinematics.slider_crank.p0: expected an array of 2 numbers");
  bad("l1 = 48.0", "l1 = -1.0", "kinematics.l1: expected a positive distance");
}

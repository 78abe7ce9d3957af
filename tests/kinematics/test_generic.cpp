// The generic modified-D-H robot and its numeric inverse (issue 4 §5).
#include <gtest/gtest.h>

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
  // The deadline is 5 ms; success is counted, speed is measured in the benchmark.
  EXPECT_GE(cold, n - 3);
  EXPECT_EQ(warm, n);
}

TEST(GenericRobot, EachSolverAloneAlsoSolves) {
  auto puma = load_robot_file(robot_path("puma560.toml"));
  auto& dh = dynamic_cast<detail::DhRobot&>(*puma);
  for (detail::IkMode m : {detail::IkMode::Newton, detail::IkMode::Slsqp}) {
    detail::IkSettings s = dh.ik().settings();
    s.mode = m;
    s.timeout_ms = 20;
    dh.ik().set_settings(s);
    std::mt19937_64 rng(24);
    int ok = 0;
    for (int t = 0; t < 60; ++t) {
      Vec phi = random_joints(*puma, rng, 0.01), out;
      Pose T = puma->forward(phi);
      if (puma->inverse(T, InverseOptions{}, out)) {
        ++ok;
        EXPECT_LT(pose_distance(puma->forward(out), T), 1e-9);
      }
    }
    EXPECT_GE(ok, 57) << (m == detail::IkMode::Newton ? "newton" : "slsqp");
  }
}

TEST(GenericRobot, UnreachablePoseFailsAtTheDeadline) {
  auto puma = load_robot_file(robot_path("puma560.toml"));
  Vec out = Vec::Constant(6, 42.0);
  KinResult r = puma->inverse(trans(0, 0, 0, 500, 0, 0), InverseOptions{}, out);
  EXPECT_EQ(r.status, KinStatus::NoConvergence);
  EXPECT_EQ(out[0], 42.0);  // nothing written on failure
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

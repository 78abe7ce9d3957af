// The UPSarm's inverse with a given wrist (InverseOptions::wrist, combined Cartesian-joint
// motion, Cheng §4.2): Eqs. 27–36 for the TCP as the point r of frame 7.
#include <gtest/gtest.h>

#include "common.hpp"

using namespace kt;

namespace {
InverseOptions given(const Vec& phi, bool top = false) {
  InverseOptions o;
  o.loading = top ? LoadingMode::Top : LoadingMode::Front;
  o.phi7 = phi[6];
  o.wrist = Eigen::Vector3d(phi[7], phi[8], phi[9]);
  return o;
}
}  // namespace

// A configuration on the paper's rules (joint 2 locked, Eq. 37's split) is recovered exactly
// from its TCP position and its wrist, whatever the TCP's orientation is said to be.
TEST(GivenWrist, RecoversRuleConfigurationsFromTheTcpPosition) {
  std::mt19937_64 rng(7);
  int solved = 0;
  for (int n = 0; n < 2000; ++n) {
    const bool top = n % 2;
    Vec phi = random_rule_joints(arm(), rng, top);
    Pose T = arm().forward(phi);
    T.linear() = rxyz(0.3, -0.2, 1.1);   // ignored
    Vec out;
    InverseOptions o = given(phi, top);
    o.seed = &phi;   // a TCP behind the wrist has two roots of Eq. 35 with S ≥ 0: the seed's
    KinResult r = arm().inverse(T, o, out);
    if (!r) continue;
    ++solved;
    EXPECT_LT((out - phi).cwiseAbs().maxCoeff(), 1e-9) << n;
  }
  EXPECT_GT(solved, 1500);
}

// Any configuration (joint 2 moved, φ7 off the loading rule): the solution puts the TCP where
// it was, with the given wrist and φ7, joint 2 locked when the height allows it.
TEST(GivenWrist, PlacesTheTcpForAnyWristAndRoll) {
  std::mt19937_64 rng(11);
  int solved = 0;
  for (int n = 0; n < 2000; ++n) {
    Vec phi = random_joints(arm(), rng, 0.01);
    phi[6] = std::uniform_real_distribution<double>(-0.1, 0.1)(rng);
    const Pose T = arm().forward(phi);
    Vec out;
    if (!arm().inverse(T, given(phi), out)) continue;
    ++solved;
    EXPECT_LT((arm().forward(out).translation() - T.translation()).norm(), 1e-9) << n;
    for (int i = 6; i < 10; ++i) EXPECT_EQ(out[i], phi[i]) << n;
    EXPECT_EQ(arm().joint_out_of_limits(out), -1);
    const double ay_height = T.translation().z() - out[0];   // Eq. 30 with φ2 = 0
    if (out[1] == 0.0) {
      EXPECT_NEAR(arm().forward(out).translation().z(), out[0] + ay_height, 1e-9);
    }
  }
  EXPECT_GT(solved, 1000);
}

// Listing 2's F: its wrist and its TCP give back F's joints (the same as the full inverse).
TEST(GivenWrist, ListingTwoF) {
  const Vec F = joints_ext(arm(), {0.0, 0.0, 72.3, 9.5, 7.6, 19.1, 0.0, 90.0, 90.0, 95.3});
  Vec out;
  ASSERT_TRUE(arm().inverse(arm().forward(F), given(F), out));
  EXPECT_LT((out - F).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(GivenWrist, ModelsWithoutItSaySo) {
  auto puma = load_robot_file(robot_path("puma560.toml"));
  EXPECT_EQ(puma->wrist_joint(), -1);
  EXPECT_EQ(arm().wrist_joint(), 7);
  InverseOptions o;
  o.wrist = Eigen::Vector3d(0, 0, 0);
  Vec out;
  EXPECT_EQ(puma->inverse(Pose::Identity(), o, out).status, KinStatus::InvalidInput);
  o.wrist = Eigen::Vector3d(std::nan(""), 0, 0);
  EXPECT_EQ(arm().inverse(Pose::Identity(), o, out).status, KinStatus::InvalidInput);
}

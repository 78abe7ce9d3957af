// Round trips over thousands of random configurations inside the limits.
#include <gtest/gtest.h>

#include "common.hpp"

using namespace kt;

TEST(UpsArmRoundTrip, DirectOfIndirectIsIdentity) {
  std::mt19937_64 rng(1);
  int n = 0;
  for (int t = 0; t < 5000; ++t) {
    Vec phi = random_joints(arm(), rng), q, back;
    ASSERT_TRUE(arm().indirect(phi, q));
    KinResult r = arm().direct(q, back);  // cold: the look-up table
    ASSERT_TRUE(r) << status_name(r.status);
    ASSERT_NEAR((back - phi).cwiseAbs().maxCoeff(), 0, 1e-9) << t;
    ++n;
  }
  EXPECT_EQ(n, 5000);
}

TEST(UpsArmRoundTrip, IndirectOfDirectIsIdentity) {
  // Random actuator values within the actuator limits; those whose image lies inside the
  // joint limits (the working space) must come back exactly.
  std::mt19937_64 rng(2);
  int ok = 0;
  for (int t = 0; t < 5000; ++t) {
    Vec q(10), phi, back;
    for (int i = 0; i < 10; ++i) {
      const auto& a = arm().info().actuators[i];
      q[i] = std::uniform_real_distribution<double>(a.min, a.max)(rng);
    }
    KinResult r = arm().direct(q, phi);
    if (!r) {
      EXPECT_NE(r.status, KinStatus::Ok);
      continue;
    }
    if (arm().joint_out_of_limits(phi) >= 0) continue;
    ASSERT_TRUE(arm().indirect(phi, back));
    ASSERT_NEAR((back - q).cwiseAbs().maxCoeff(), 0, 1e-9) << t;
    ++ok;
  }
  EXPECT_GT(ok, 1000);
}

TEST(UpsArmRoundTrip, ForwardOfInverseIsIdentity) {
  std::mt19937_64 rng(3);
  for (int t = 0; t < 5000; ++t) {
    bool top = (t % 5) == 4;
    Vec phi = random_rule_joints(arm(), rng, top);
    if (top) {  // φ7 = π is out of no limit; keep the rest inside
      ASSERT_EQ(arm().joint_out_of_limits(phi), -1);
    }
    Pose T = arm().forward(phi);
    InverseOptions o;
    o.loading = top ? LoadingMode::Top : LoadingMode::Front;
    Vec back;
    KinResult r = arm().inverse(T, o, back);
    ASSERT_TRUE(r) << status_name(r.status) << " axis " << r.axis;
    ASSERT_LT(pose_distance(arm().forward(back), T), 1e-9);
    ASSERT_NEAR((back - phi).cwiseAbs().maxCoeff(), 0, 1e-9);
  }
}

TEST(UpsArmInverse, JointTwoMovesOnlyBeyondJointOneLimits) {
  // Eqs. 31–32: P_z above φ1max → φ1 = φ1max and φ2 tilts; the pose is still reached.
  Vec phi = joints_ext(arm(), {80, 0, 60, 8, 6.4, 16.1, 0, 90, 90, 100});
  phi[1] = deg2rad(-6);  // tilt up: the wrist centre ends above φ1max
  Pose T = arm().forward(phi);
  Vec back;
  InverseOptions o;
  KinResult r = arm().inverse(T, o, back);
  ASSERT_TRUE(r) << status_name(r.status) << " " << r.axis;
  EXPECT_DOUBLE_EQ(back[0], arm().info().joints[0].max);
  EXPECT_LT(back[1], 0);
  EXPECT_LT(pose_distance(arm().forward(back), T), 1e-9);
}

TEST(UpsArmInverse, PathContextInterpolatesPhi1InPz) {
  // Eq. 33: φ1 linear in P_z between the segment's ends; the pose is still reached.
  Vec phi = joints_ext(arm(), {30, 0, 60, 8, 6.4, 16.1, 0, 90, 90, 100});
  Pose T = arm().forward(phi);
  InverseOptions o;
  o.path = InverseOptions::PathContext{20.0, 40.0, 10.0, 50.0};
  Vec back;
  ASSERT_TRUE(arm().inverse(T, o, back));
  double pz = 30.0;  // wrist centre height = φ1 with φ2 = 0, tz = 0
  EXPECT_NEAR(back[0], 20.0 + (40.0 - 20.0) / (50.0 - 10.0) * (pz - 10.0), 1e-9);
  EXPECT_LT(pose_distance(arm().forward(back), T), 1e-9);
}

TEST(UpsArmInverse, SingularUnreachableAndConfigurationChangeAreReported) {
  Vec phi = joints_ext(arm(), {10, 0, 60, 8, 6.4, 16.1, 0, 90, 90, 100});
  Vec out = Vec::Constant(10, 777.0);
  InverseOptions o;
  // φ9 = 0: the wrist singularity.
  Vec sing = phi;
  sing[8] = 0;
  KinResult r = arm().inverse(arm().forward(sing), o, out);
  EXPECT_EQ(r.status, KinStatus::Singular);
  // Far out of reach.
  r = arm().inverse(trans(0, 0, 0, 1000, 0, 0), o, out);
  EXPECT_FALSE(r);
  EXPECT_TRUE(r.status == KinStatus::OutOfLimits || r.status == KinStatus::Unreachable);
  // The seed is top-loading, the request front-loading.
  Vec seed = phi;
  seed[6] = kPi;
  o.seed = &seed;
  r = arm().inverse(arm().forward(phi), o, out);
  EXPECT_EQ(r.status, KinStatus::ConfigurationChange);
  EXPECT_EQ(r.axis, 6);
  // A wrist beyond its joint box.
  Vec wild = phi;
  wild[9] = deg2rad(175);
  o.seed = nullptr;
  r = arm().inverse(arm().forward(wild), o, out);
  EXPECT_EQ(r.status, KinStatus::OutOfLimits);
  EXPECT_EQ(r.axis, 9);
  // Bad input.
  Pose nan = Pose::Identity();
  nan.translation().x() = std::nan("");
  EXPECT_EQ(arm().inverse(nan, o, out).status, KinStatus::InvalidInput);
  Vec q5(5);
  EXPECT_EQ(arm().direct(q5, out).status, KinStatus::InvalidInput);
  EXPECT_EQ(arm().indirect(q5, out).status, KinStatus::InvalidInput);
}

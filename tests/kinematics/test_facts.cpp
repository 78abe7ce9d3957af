// The paper's facts (Cheng §7.1, §7.2) with the shipped constants. Residuals are printed
// as test properties and listed in docs/kinematics.md.
#include <gtest/gtest.h>

#include "common.hpp"

using namespace kt;

namespace {
Vec qE() { return actuators_ext(arm(), {5.0, 5.0, 64.5, 0.0, 0.0, 0.0, 1.2, 90.0, 9.8, 9.8}); }
Vec phiF() { return joints_ext(arm(), {0.0, 0.0, 72.3, 9.5, 7.6, 19.1, 0.0, 90.0, 90.0, 95.3}); }
Pose poseE() { return trans(0, 0, 77.6, 84.2, -14.1, 5); }
Pose poseF() { return trans(0, 0, 77.6, 110, -15.9, 0); }
Pose poseG() { return trans(-10, -10, 62.6, 125, -2, 10); }

// Rotation vector (deg) of Ra·Rbᵀ, world frame.
Eigen::Vector3d rot_err_deg(const Pose& a, const Pose& b) {
  Eigen::AngleAxisd aa(Eigen::Matrix3d(a.linear() * b.linear().transpose()));
  return rad2deg(aa.angle()) * aa.axis();
}

void expect_reachable(const Pose& T, const Vec* seed, const char* what, Vec* out = nullptr,
                      const InverseOptions::PathContext* path = nullptr, double phi7 = 0.0) {
  InverseOptions o;
  o.seed = seed;
  if (path) o.path = *path;
  if (phi7 != 0.0) o.phi7 = phi7;
  Vec phi, q;
  KinResult r = arm().inverse(T, o, phi);
  ASSERT_TRUE(r) << what << ": " << status_name(r.status) << " axis " << r.axis;
  EXPECT_EQ(arm().joint_out_of_limits(phi), -1) << what;
  ASSERT_TRUE(arm().indirect(phi, q)) << what;
  EXPECT_EQ(arm().actuator_out_of_limits(q), -1) << what;
  EXPECT_LT(pose_distance(arm().forward(phi), T), 1e-9) << what;
  if (out) *out = phi;
}

Pose lerp(const Pose& a, const Pose& b, double s) {
  Pose T = Pose::Identity();
  T.translation() = (1 - s) * a.translation() + s * b.translation();
  T.linear() = Eigen::Quaterniond(a.linear()).slerp(s, Eigen::Quaterniond(b.linear())).toRotationMatrix();
  return T;
}
}  // namespace

TEST(PaperFacts, Listing2_E) {
  Vec phi;
  ASSERT_TRUE(arm().direct(qE(), phi));
  Pose T = arm().forward(phi);
  Eigen::Vector3d dp = T.translation() - poseE().translation();
  EXPECT_LT(dp.cwiseAbs().maxCoeff(), 0.05) << dp.transpose();  // printed to 0.1 in
  Eigen::Vector3d dr = rot_err_deg(T, poseE());
  // The yaw is fitted; the 1.2° roll of q7 about the telescope axis is not in the paper.
  EXPECT_NEAR(dr.z(), 0.0, 0.05);
  EXPECT_NEAR(dr.norm(), 1.2, 0.01);
  Eigen::Vector3d axis = (arm().forward(phi).linear() * Eigen::Vector3d::UnitZ());
  (void)axis;
  RecordProperty("E_roll_deg", std::to_string(dr.norm()));
}

TEST(PaperFacts, Listing2_F) {
  Pose T = arm().forward(phiF());
  EXPECT_LT((T.translation() - poseF().translation()).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_LT(rot_err_deg(T, poseF()).norm(), 0.05);
  // Eq. 37 with the shipped maxima reproduces F's telescope split: inverse(F) = F.
  Vec back;
  ASSERT_TRUE(arm().inverse(T, InverseOptions{}, back));
  EXPECT_LT((back - phiF()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(PaperFacts, Listing1_MoveHash3_90EqualsMoveAt3_73_3) {
  double q3;
  ASSERT_TRUE(arm().slider_crank_indirect(deg2rad(90), q3));
  EXPECT_NEAR(q3, 73.3, 1e-4);
}

TEST(PaperFacts, Listing2_G_ReachableWithinAllLimits) {
  Vec phiG;
  expect_reachable(poseG(), nullptr, "G", &phiG);
}

TEST(PaperFacts, Listing2_StraightLinesEFG_StayReachable) {
  // E → F → G as the planner would track them: the TCP on the line, orientation slerped,
  // each set point seeded by the previous one; both with the planning rule (Eq. 31) and
  // with φ1 interpolated in P_z (Eq. 33).
  Vec phiE0;
  ASSERT_TRUE(arm().direct(qE(), phiE0));
  Pose E = arm().forward(phiE0);  // the actual E (with its roll), where the line starts
  Pose pts[3] = {E, poseF(), poseG()};
  // E is taught off the rule (φ7 = 1.2°, telescope fully in): the line from E interpolates
  // φ7 from 1.2° to F's 0 (InverseOptions::phi7); with φ7 = 0 at E the telescope would have
  // to be 0.02 in shorter than its stop.
  Vec prev = phiE0;
  const double p7[3] = {phiE0[6], 0.0, 0.0};
  {
    Vec back;
    expect_reachable(E, nullptr, "E itself", &back, nullptr, p7[0]);
    EXPECT_LT((back - phiE0).cwiseAbs().maxCoeff(), 1e-9);
    InverseOptions o;
    EXPECT_EQ(arm().inverse(E, o, back).status, KinStatus::OutOfLimits);
  }
  for (int seg = 0; seg < 2; ++seg) {
    Vec a, b;
    expect_reachable(pts[seg], nullptr, "segment start", &a, nullptr, p7[seg]);
    expect_reachable(pts[seg + 1], nullptr, "segment end", &b, nullptr, p7[seg + 1]);
    auto wrist_z = [&](const Vec& p) { return (arm().forward(p) * arm().info().tool.inverse()).translation().z(); };
    InverseOptions::PathContext ctx{a[0], b[0], wrist_z(a), wrist_z(b)};
    for (int k = 0; k <= 200; ++k) {
      double s = k / 200.0;
      Pose T = lerp(pts[seg], pts[seg + 1], s);
      double phi7 = (1 - s) * p7[seg] + s * p7[seg + 1];
      Vec phi;
      expect_reachable(T, &prev, "on the line (Eq. 31)", &phi, nullptr, phi7);
      expect_reachable(T, &prev, "on the line (Eq. 33)", nullptr, &ctx, phi7);
      if (HasFailure()) return;
      prev = phi;
    }
  }
}

TEST(PaperFacts, EAndFAreInsideTheLimits) {
  Vec phi, q;
  ASSERT_TRUE(arm().direct(qE(), phi));
  EXPECT_EQ(arm().actuator_out_of_limits(qE()), -1);
  EXPECT_EQ(arm().joint_out_of_limits(phi), -1);
  EXPECT_EQ(arm().joint_out_of_limits(phiF()), -1);
  ASSERT_TRUE(arm().indirect(phiF(), q));
  EXPECT_EQ(arm().actuator_out_of_limits(q), -1);
}

TEST(PaperFacts, PositionsConvertThroughTheRobot) {
  Vec q;
  Vec cur = arm().home();
  ASSERT_TRUE(arm().to_actuator(Position::trans(poseG()), cur, InverseOptions{}, q));
  Pose T;
  ASSERT_TRUE(arm().to_pose(Position::actuator(q), T));
  EXPECT_LT(pose_distance(T, poseG()), 1e-9);
}

// Shoulder and slider-crank of the UPSarm (Eqs. 3–7, 43–46).
#include <gtest/gtest.h>

#include "common.hpp"

using namespace kt;

TEST(UpsArmShoulder, Listing1_Phi3At90IsQ3At73_3) {
  double q3 = 0;
  ASSERT_TRUE(arm().slider_crank_indirect(deg2rad(90), q3));
  EXPECT_NEAR(q3, 73.3, 1e-4);
  double phi3 = 0;
  ASSERT_TRUE(arm().slider_crank_direct(73.3, phi3));
  EXPECT_NEAR(rad2deg(phi3), 90.0, 1e-3);
}

TEST(UpsArmShoulder, HomeInsideMechanismAndLimits) {
  Vec phi;
  KinResult r = arm().direct(arm().home(), phi);
  ASSERT_TRUE(r) << status_name(r.status);
  EXPECT_EQ(arm().joint_out_of_limits(phi), -1);
  EXPECT_EQ(arm().actuator_out_of_limits(arm().home()), -1);
  EXPECT_NEAR(arm().home()[2], 4.6, 1e-12);
}

TEST(UpsArmShoulder, ListingOneTargetsInsideLimits) {
  for (double q3 : {50.75, 73.3}) {
    Vec q = arm().home(), phi;
    q[2] = q3;
    EXPECT_EQ(arm().actuator_out_of_limits(q), -1) << q3;
    ASSERT_TRUE(arm().direct(q, phi)) << q3;
    EXPECT_EQ(arm().joint_out_of_limits(phi), -1) << q3;
  }
  // `move #3 90` from home: joint 3 to 90 deg, the others at home's joint values.
  Vec phi, q;
  ASSERT_TRUE(arm().direct(arm().home(), phi));
  phi[2] = deg2rad(90);
  ASSERT_TRUE(arm().indirect(phi, q));
  EXPECT_NEAR(q[2], 73.3, 1e-4);
  EXPECT_NEAR((q - [&] { Vec h = arm().home(); h[2] = q[2]; return h; }()).norm(), 0, 1e-9);
}

TEST(UpsArmShoulder, SlidesMatchEqs3to4And43to44) {
  Vec q = arm().home(), phi, q2;
  q[0] = 12.0;
  q[1] = 7.0;
  ASSERT_TRUE(arm().direct(q, phi));
  EXPECT_DOUBLE_EQ(phi[0], 7.0);
  EXPECT_NEAR(phi[1], std::atan(5.0 / arm().geometry().l1), 1e-15);
  ASSERT_TRUE(arm().indirect(phi, q2));
  EXPECT_NEAR((q - q2).norm(), 0, 1e-12);
}

TEST(UpsArmShoulder, SliderCrankMonotoneOverJointRange) {
  const auto& j = arm().info().joints[2];
  double prev = -1;
  for (int i = 0; i <= 1000; ++i) {
    double phi = j.min + (j.max - j.min) * i / 1000.0, q3 = 0, back = 0;
    ASSERT_TRUE(arm().slider_crank_indirect(phi, q3));
    EXPECT_GT(q3, prev);
    prev = q3;
    ASSERT_TRUE(arm().slider_crank_direct(q3, back));
    EXPECT_NEAR(back, phi, 1e-9);
  }
}

TEST(UpsArmShoulder, OutsideStrokeIsAnError) {
  double phi3 = 0;
  const auto& g = arm().geometry();
  double top = g.f.norm() + g.p0.norm();
  KinResult r = arm().slider_crank_direct(top + 0.01, phi3);
  EXPECT_EQ(r.status, KinStatus::Unreachable);
  EXPECT_EQ(r.axis, 2);
  double q3 = 0;
  EXPECT_EQ(arm().slider_crank_indirect(deg2rad(179), q3).status, KinStatus::Unreachable);
}

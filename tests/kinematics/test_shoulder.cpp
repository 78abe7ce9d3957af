// Shoulder, slider-crank and forward kinematics of the UPSarm (Eqs. 1, 3–7, 43–46).
#include <gtest/gtest.h>

#include "ups/kinematics.hpp"
#include "upsarm.hpp"

using namespace ups::kin;

namespace {
const detail::UpsArm& arm() {
  static std::unique_ptr<Robot> r = default_robot();
  return dynamic_cast<const detail::UpsArm&>(*r);
}
}  // namespace

TEST(UpsArmShoulder, F6_Phi3At90IsQ3At73_3) {
  double q3 = 0;
  ASSERT_TRUE(arm().slider_crank_indirect(deg2rad(90), q3));
  EXPECT_NEAR(q3, 73.3, 1e-4);
  double phi3 = 0;
  ASSERT_TRUE(arm().slider_crank_direct(73.3, phi3));
  EXPECT_NEAR(rad2deg(phi3), 90.0, 1e-3);
}

TEST(UpsArmShoulder, HomeInsideMechanismAndJointLimits) {
  double phi3 = 0;
  ASSERT_TRUE(arm().slider_crank_direct(arm().home()[2], phi3));
  EXPECT_EQ(arm().joint_out_of_limits([&] { Vec v = Vec::Zero(10); v[7] = deg2rad(90); v[8] = v[9] = deg2rad(90); v[2] = phi3; return v; }()), -1);
}

TEST(UpsArmShoulder, SlidesRoundTrip) {
  Vec q = arm().home(), phi, q2;
  q[0] = 12.0;
  q[1] = 7.0;
  ASSERT_TRUE(arm().direct(q, phi));
  EXPECT_DOUBLE_EQ(phi[0], 7.0);
  EXPECT_NEAR(phi[1], std::atan(5.0 / arm().geometry().l1), 1e-15);
  ASSERT_TRUE(arm().indirect(phi, q2));
  EXPECT_NEAR((q - q2).norm(), 0, 1e-12);
}

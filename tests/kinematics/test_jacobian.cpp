// The geometric Jacobian against central finite differences of the forward map.
#include <gtest/gtest.h>

#include "common.hpp"

using namespace kt;

namespace {
void check_jacobian(const Robot& r, int trials, unsigned seed) {
  std::mt19937_64 rng(seed);
  for (int t = 0; t < trials; ++t) {
    Vec phi = random_joints(r, rng, 0.02);
    Jacobian J;
    r.jacobian(phi, J);
    ASSERT_EQ(J.cols(), r.num_joints());
    const double h = 1e-6;
    for (int i = 0; i < r.num_joints(); ++i) {
      Vec a = phi, b = phi;
      a[i] -= h;
      b[i] += h;
      Pose Ta = r.forward(a), Tb = r.forward(b);
      Eigen::Vector3d dp = (Tb.translation() - Ta.translation()) / (2 * h);
      Eigen::AngleAxisd aa(Eigen::Matrix3d(Tb.linear() * Ta.linear().transpose()));
      Eigen::Vector3d dw = aa.angle() * aa.axis() / (2 * h);
      EXPECT_NEAR((J.col(i).head<3>() - dp).norm(), 0, 1e-6 * std::max(1.0, dp.norm())) << "joint " << i;
      EXPECT_NEAR((J.col(i).tail<3>() - dw).norm(), 0, 1e-6) << "joint " << i;
    }
  }
}
}  // namespace

TEST(Jacobian, UpsArmMatchesFiniteDifferences) { check_jacobian(arm(), 200, 5); }

TEST(Jacobian, GenericRobotMatchesFiniteDifferences) {
  auto puma = load_robot_file(robot_path("puma560.toml"));
  check_jacobian(*puma, 200, 6);
}

TEST(Jacobian, BaseAndToolAreIncluded) {
  std::string text = std::string(default_robot_toml());
  auto pos = text.find("[base]");
  ASSERT_NE(pos, std::string::npos);
  auto end = text.find("\n[", pos);  // the next table: replace the whole [base] table
  ASSERT_NE(end, std::string::npos);
  text.replace(pos, end + 1 - pos, "[base]\nrxyz = [10.0, 20.0, 30.0]\nvect = [1.0, 2.0, 3.0]\n");
  auto r = parse_robot(text, "moved base");
  check_jacobian(*r, 50, 7);
}

// The wrist's two extensible links (Eqs. 8–21): closed-form indirect, Newton-Raphson direct
// seeded from the look-up table (cold) or the previous set point (warm).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "common.hpp"
#include "models.hpp"

using namespace kt;

namespace {
struct WristBox {
  double lo[3], hi[3];
};
WristBox wrist_box() {
  const auto& J = arm().info().joints;
  return {{J[7].min, J[8].min, J[9].min}, {J[7].max, J[8].max, J[9].max}};
}
}  // namespace

// Every point of a dense grid over the wrist's joint box, mapped to actuator values by the
// closed-form indirect map, is recovered by the cold-start direct map: 100 % converged, to
// the right branch (the grid point itself), to 1e-9.
TEST(UpsArmWrist, ColdStartConvergesOnDenseGrid) {
  WristBox b = wrist_box();
  const int n8 = 31, n9 = 41, n10 = 41;
  int fails = 0, total = 0, max_it = 0;
  double worst = 0;
  for (int i = 0; i < n8; ++i)
    for (int j = 0; j < n9; ++j)
      for (int k = 0; k < n10; ++k) {
        double p8 = b.lo[0] + (b.hi[0] - b.lo[0]) * i / (n8 - 1);
        double p9 = b.lo[1] + (b.hi[1] - b.lo[1]) * j / (n9 - 1);
        double p10 = b.lo[2] + (b.hi[2] - b.lo[2]) * k / (n10 - 1);
        double q9, q10, f9 = 0, f10 = 0;
        arm().wrist_indirect(p8, p9, p10, q9, q10);
        KinResult r = arm().wrist_direct(p8, q9, q10, nullptr, nullptr, f9, f10);
        ++total;
        double err = std::max(std::abs(f9 - p9), std::abs(f10 - p10));
        if (!r || err > 1e-9) ++fails;
        worst = std::max(worst, r ? err : 1.0);
        max_it = std::max(max_it, r.iterations);
      }
  EXPECT_EQ(fails, 0) << "of " << total << ", worst error " << worst;
  EXPECT_LE(max_it, 8);
  RecordProperty("grid_points", total);
  RecordProperty("max_iterations", max_it);
}

// Along a trajectory (32 ms ticks at the wrist actuators' maximum speed, 4 in/s), the
// previous set point is a good seed: at most 3 iterations in 99 % of the steps, 4 at worst
// (near the corners of the joint box, φ10 > 128°, where the map is least well conditioned;
// docs/kinematics.md).
TEST(UpsArmWrist, WarmStartTakesAtMostThreeIterations) {
  std::mt19937_64 rng(11);
  const double dq = 4.0 * 0.032;  // in per tick at vmax
  int max_it = 0, over3 = 0;
  for (int t = 0; t < 2000; ++t) {
    Vec phi = random_joints(arm(), rng, 0.05), q;
    ASSERT_TRUE(arm().indirect(phi, q));
    Vec q2 = q;
    q2[8] += std::uniform_real_distribution<double>(-dq, dq)(rng);
    q2[9] += std::uniform_real_distribution<double>(-dq, dq)(rng);
    q2[7] += deg2rad(std::uniform_real_distribution<double>(-1.44, 1.44)(rng));  // 45 deg/s
    Vec phi2;
    KinResult r = arm().direct(q2, phi2, &phi);
    ASSERT_TRUE(r) << status_name(r.status);
    max_it = std::max(max_it, r.iterations);
    if (r.iterations > 3) ++over3;
    Vec back;
    ASSERT_TRUE(arm().indirect(phi2, back));
    EXPECT_NEAR((back - q2).norm(), 0, 1e-9);
  }
  EXPECT_LE(max_it, 4);
  EXPECT_LE(over3, 20);
  RecordProperty("steps_over_3_iterations", over3);
}

TEST(UpsArmWrist, EqualLinksAtRollNinetyMeanPitchNinety) {
  // Symmetric hinges: q9 = q10 at φ8 = 90° puts φ9 at 90° (E's wrist, docs/robot-description.md).
  double f9, f10;
  ASSERT_TRUE(arm().wrist_direct(deg2rad(90), 9.8, 9.8, nullptr, nullptr, f9, f10));
  EXPECT_NEAR(rad2deg(f9), 90.0, 1e-9);
}

TEST(UpsArmWrist, UnreachableLengthsAreReportedNotReturned) {
  Vec q = arm().home(), phi = Vec::Constant(10, 12345.0);
  q[8] = 5.0;
  q[9] = 19.5;  // one link fully in, the other fully out: no wrist pose in the joint box
  KinResult r = arm().direct(q, phi);
  EXPECT_FALSE(r);
  EXPECT_TRUE(r.status == KinStatus::OutOfLimits || r.status == KinStatus::NoConvergence ||
              r.status == KinStatus::Singular)
      << status_name(r.status);
  EXPECT_GE(r.axis, 8);
  q[8] = 1e3;  // absurd: no real solution at all
  r = arm().direct(q, phi);
  EXPECT_FALSE(r);
}

TEST(UpsArmWrist, PolynomialsVanishAtTheSolution) {
  // Eqs. 20–21 hold at x = tan(φ9/2), y = tan(φ10/2) of a known pose.
  double p8 = deg2rad(97), p9 = deg2rad(70), p10 = deg2rad(110), q9, q10;
  arm().wrist_indirect(p8, p9, p10, q9, q10);
  detail::WristPolys P = arm().wrist_polys(p8, q9, q10);
  double x = std::tan(p9 / 2), y = std::tan(p10 / 2);
  auto ev = [&](const double* c) {
    return c[0] * x * x * y * y + c[1] * x * x * y + c[2] * x * y * y + c[3] * x * x + c[4] * y * y + c[5] * x * y +
           c[6] * x + c[7] * y + c[8];
  };
  EXPECT_NEAR(ev(P.a), 0, 1e-10);
  EXPECT_NEAR(ev(P.b), 0, 1e-10);
}

// The look-up table is built with the robot; a robot rebuilt from a description with the
// same wrist (calibration's per-evaluation robots) shares it, one with another wrist builds
// its own, and sharing changes no result.
TEST(UpsArmWrist, TableIsBuiltAtLoadAndSharedOnlyByTheSameWrist) {
  const toml::table root = detail::parse_toml(default_robot_toml(), "upsarm");
  auto first = detail::build_robot(root, "upsarm");
  const auto& a = dynamic_cast<const detail::UpsArm&>(*first);
  ASSERT_EQ(a.lut().size(), 10u * 25 * 25 * 2);
  int filled = 0;
  for (std::size_t k = 0; k < a.lut().size(); k += 2) filled += !std::isnan(a.lut()[k]);
  EXPECT_GT(filled, 10 * 25 * 25 / 2);

  toml::table shoulder = root;
  shoulder["kinematics"].as_table()->insert_or_assign("a2", 71.0);
  auto second = detail::build_robot(shoulder, "upsarm", first.get());
  const auto& b = dynamic_cast<const detail::UpsArm&>(*second);
  EXPECT_TRUE(b.shares_lut_with(a));
  auto alone = detail::build_robot(shoulder, "upsarm");
  const auto& c = dynamic_cast<const detail::UpsArm&>(*alone);
  EXPECT_FALSE(c.shares_lut_with(a));
  EXPECT_EQ(c.lut().size(), b.lut().size());
  EXPECT_EQ(std::memcmp(c.lut().data(), b.lut().data(), c.lut().size() * sizeof(float)), 0);

  toml::table wrist = root;
  (*wrist["kinematics"]["wrist"].as_table())["r6"].as_array()->get(0)->as_floating_point()->get() = 5.6;
  auto third = detail::build_robot(wrist, "upsarm", first.get());
  EXPECT_FALSE(dynamic_cast<const detail::UpsArm&>(*third).shares_lut_with(a));
  toml::table limits = root;
  (*limits["joints"].as_array()->get(9)->as_table()).insert_or_assign("max", 139.0);
  auto fourth = detail::build_robot(limits, "upsarm", first.get());
  EXPECT_FALSE(dynamic_cast<const detail::UpsArm&>(*fourth).shares_lut_with(a));
}

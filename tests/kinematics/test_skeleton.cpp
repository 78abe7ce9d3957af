// The drawing of the arm (Robot::skeleton) agrees with the maps: the rods of the UPSarm are
// as long as their actuators say (q3, q9, q10), the last frame carries the TCP, and a generic
// D-H robot's frames are its chain's.
#include <gtest/gtest.h>

#include "common.hpp"

namespace {
using namespace kt;

TEST(Skeleton, UpsArmRodsAreTheActuatorLengths) {
  const auto& r = arm();
  std::mt19937 rng(7);
  int checked = 0;
  for (int k = 0; k < 200 && checked < 40; ++k) {
    Vec q(10);
    for (int i = 0; i < 10; ++i) {
      const auto& a = r.info().actuators[i];
      q[i] = std::uniform_real_distribution<double>(a.min, a.max)(rng);
    }
    Vec phi;
    if (!r.direct(q, phi)) continue;
    ++checked;
    const Skeleton s = r.skeleton(phi);
    ASSERT_EQ(s.frames.size(), 11u);
    ASSERT_EQ(s.prismatic.size(), 10u);
    EXPECT_TRUE(s.prismatic[0] && !s.prismatic[1] && !s.prismatic[2] && s.prismatic[3] && s.prismatic[5]);
    ASSERT_EQ(s.rods.size(), 3u);
    EXPECT_NEAR((s.rods[0].a - s.rods[0].b).norm(), q[2], 1e-9) << "q3";
    EXPECT_NEAR((s.rods[1].a - s.rods[1].b).norm(), q[8], 1e-7) << "q9";
    EXPECT_NEAR((s.rods[2].a - s.rods[2].b).norm(), q[9], 1e-7) << "q10";
    EXPECT_TRUE(s.tcp.isApprox(r.forward(phi), 1e-12));
    EXPECT_TRUE(s.frames[0].isApprox(r.info().base, 1e-12));
  }
  EXPECT_GE(checked, 20);
}

TEST(Skeleton, GenericRobotFramesEndAtTheTool) {
  auto r = load_robot_file(robot_path("puma560.toml"));
  Vec phi = Vec::Zero(r->num_joints());
  phi[1] = 0.3;
  phi[2] = -0.4;
  const Skeleton s = r->skeleton(phi);
  ASSERT_EQ(static_cast<int>(s.frames.size()), r->num_joints() + 1);
  const Pose tcp = s.frames.back() * r->info().tool;
  EXPECT_TRUE(tcp.isApprox(r->forward(phi), 1e-12));
  EXPECT_TRUE(s.rods.empty());
}

}  // namespace

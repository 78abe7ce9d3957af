// Listing 2 of the paper (§7.2) as the motion commands the language emits, for the runtime
// tests: `move E` (actuator space), `moves F` (a straight line to a joint-space position),
// `moves G` (a straight line to a Cartesian pose), with `payload LB` declared (0: none).
#pragma once

#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::test {

inline std::vector<plan::MotionCommand> listing2_commands(const kin::RobotInfo& robot, double declared_lb = 0) {
  kin::Vec E(10), F(10);
  E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
  F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
  kin::Pose G = kin::Pose::Identity();
  G.linear() = kin::rxyz(kin::deg2rad(-10), kin::deg2rad(-10), kin::deg2rad(62.6));
  G.translation() << 125, -2, 10;
  std::vector<plan::MotionCommand> out;
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(robot);
  c.modal.payload = declared_lb;
  c.points = {kin::Position::actuator(E)};
  out.push_back(c);
  c.kind = plan::MotionKind::Line;
  c.points = {kin::Position::joint(F)};
  out.push_back(c);
  c.points = {kin::Position::trans(G)};
  out.push_back(c);
  return out;
}

}  // namespace ups::test

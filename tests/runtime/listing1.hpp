// Listing 1 of the paper (§7.1) as the motion commands the language emits, for the runtime
// tests: `acceleration 0.5`, `move @3 50.75`, `speed 0.15`, `acceleration 0.2`, square-wave
// profiles, `move #3 90` (or `move @3 73.3`), optionally with `enable continuouspath` first.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::test {

inline plan::MotionCommand single(kin::Space space, int index, double value, const plan::Modal& m, int line = 0) {
  plan::MotionCommand c;
  c.loc = {std::make_shared<const std::string>("listing1.ups"), line, 1};
  c.single = plan::SingleAxis{space, index, value};
  c.modal = m;
  return c;
}

struct Listing1Options {
  bool continuous = false;                // enable continuouspath at the top
  bool second_in_actuator_space = false;  // move @3 73.3 instead of move #3 90
  bool quintic = false;                   // enable quinticblend at the top
};

inline std::vector<plan::MotionCommand> listing1_commands(const kin::RobotInfo& robot, Listing1Options o = {}) {
  plan::Modal m = plan::Modal::defaults(robot);
  m.continuous = o.continuous;
  m.quintic_blend = o.quintic;
  m.acceleration = 0.5;                                                      // acceleration 0.5
  std::vector<plan::MotionCommand> cmds;
  cmds.reserve(2);   // (not an initializer list: g++ 12 -O3 reports a false -Warray-bounds on one)
  cmds.push_back(single(kin::Space::Actuator, 2, 50.75, m, 2));   // move @3 50.75
  m.speed = 0.15;                                                            // speed 0.15
  m.acceleration = 0.2;                                                      // acceleration 0.2
  m.accel_profile = plan::Profile::Square;                                   // disable sinusoidalaccel
  m.decel_profile = plan::Profile::Square;                                   // disable sinusoidaldecel
  if (o.second_in_actuator_space)
    cmds.push_back(single(kin::Space::Actuator, 2, 73.3, m, 7));             // move @3 73.3
  else
    cmds.push_back(single(kin::Space::Joint, 2, kin::deg2rad(90), m, 7));    // move #3 90
  return cmds;
}

}  // namespace ups::test

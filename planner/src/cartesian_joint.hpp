// Combined Cartesian-joint paths (`enable cartesianjoint`, Cheng §4.2 and §8): the TCP follows
// the path while the wrist's joints move point-to-point. The law is in cartesian_joint.cpp.
#pragma once

#include <memory>
#include <vector>

#include "path.hpp"

namespace ups::plan {

/// The actuator table of a combined Cartesian-joint Line, Arc or Spline command from `from`,
/// with its nodes at the path parameters `nodes` (increasing from 0 to 1) or, when null, at
/// uniform ones (for timing). Throws PlanError (a robot whose inverse cannot take a given
/// wrist, unreachable, a configuration change, a node beyond `limits`' travel or joints).
std::shared_ptr<const PathTable> plan_cartesian_joint(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd,
                                                      const Vec& from, const Limits& limits,
                                                      const std::vector<double>* nodes = nullptr);

/// After `seg` (planned with a uniform table) is timed: rebuild its table with a node at the
/// path parameter of every tick, so every set point it sends is an exact solution, and
/// lengthen its slew if the new curve needs more of `programmed` than it may.
void place_nodes_at_ticks(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from,
                          const Limits& absolute, const Limits& programmed, Segment& seg);

/// Tangents of the curve through `q` at the non-uniform parameters `s` (three-point
/// differences, then the Fritsch–Carlson limiter, as hull_tangents for uniform nodes).
std::vector<Vec> hull_tangents(const std::vector<Vec>& q, const std::vector<double>& s);

}  // namespace ups::plan

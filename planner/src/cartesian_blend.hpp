// Corners between Cartesian paths blended in Cartesian space (`enable cartesianblend`, Cheng
// §7.2, Fig. 10). The law is in cartesian_blend.cpp.
#pragma once

#include "path.hpp"

namespace ups::plan {

/// The transition `b` (its start_tick and ticks already set by Timeline::attach) as a Cartesian
/// curve of the TCP and the orientation, from prev's set point at tick `from` (of prev) to
/// next's at tick `to` (of next) — the end of prev's slew and the start of next's, or the
/// blend zone's window (Timeline::attach) — solved into actuator space at every tick. Returns
/// false, leaving `b` without a table, when the curve cannot be tracked (unreachable, a
/// configuration change, a node beyond the travel or joint limits); the caller then checks the
/// table with Limits (and the blend zone) as for any transition.
bool cartesian_transition(const kin::Robot& robot, const Limits& limits, const Segment& prev, const Segment& next, int from,
                          int to, BlendPiece& b);

}  // namespace ups::plan

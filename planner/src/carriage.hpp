// The moving carriage (Eq. 23's b_z as a controlled axis): its segments and the world frame.
// The law is in carriage.cpp.
#pragma once

#include "ups/planner.hpp"

namespace ups::plan {

/// A Carriage command from `carriage` with the arm at rest at `from`: the time law of §4.1 on
/// the carriage's one axis, every tick checked (PlanError at the command's line otherwise).
Segment plan_carriage(const kin::Robot& robot, const MotionCommand& cmd, const Vec& from, double carriage);

/// The command with its world-frame poses (enable worldframe) put into the frame the
/// kinematics works in, with the carriage at `carriage`: T ↦ Tz(−c)·T.
MotionCommand in_carriage_frame(const MotionCommand& cmd, double carriage);

}  // namespace ups::plan

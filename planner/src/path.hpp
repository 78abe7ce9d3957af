// Cartesian paths (Cheng §4.2): straight line, circular arc, spline through points, with
// orientation interpolated by the two-rotation method (Paul 1979): a rotation about the
// common normal of the start and end approach vectors (tool z), and simultaneously a
// rotation about the approach vector itself,
//     R(s) = Rot(n, s·θ1) · R0 · Rz(s·θ2),
// n = z0 × z1 / |z0 × z1|, θ1 = ∠(z0, z1), Rz(θ2) = (Rot(n, θ1)·R0)ᵀ·R1.
//
// The planner turns the path into actuator space once, at plan time (the paper puts every
// computation it can in the planning task): inverse and indirect kinematics at N nodes of the
// path parameter s ∈ [0, 1], each seeded from the previous node and with φ1 interpolated in
// P_z (Eq. 33); a C1 Hermite curve through the nodes (tangents by fourth-order central differences) gives
// q(s), q'(s), q''(s); the trajectory then has q̇ = q'·ṡ, q̈ = q''·ṡ² + q'·s̈.
// The time law of the segment treats each actuator as moving max|q_i'| over unit s, so its
// speed never exceeds the programmed v; the curvature term q''ṡ² is not bounded by that, so
// the planner then samples every tick and slows the segment until speed and acceleration are
// within the programmed limits (Planner::path_overload).
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "ups/planner.hpp"

namespace ups::plan {

struct PathTable {
  std::vector<Vec> q;    // nodes at s = k/(N-1)
  std::vector<Vec> dq;   // dq/ds at the nodes
  Vec rate;              // max |dq_i/ds| over the nodes
  const Vec& end() const { return q.back(); }
  const Vec& max_rate() const { return rate; }
  void eval(double s, double sd, double sdd, Vec& qq, Vec& qd, Vec& qdd) const;
};

/// Orientation by the two-rotation method between R0 and R1, at s ∈ [0, 1].
Eigen::Matrix3d two_rotation(const Eigen::Matrix3d& R0, const Eigen::Matrix3d& R1, double s);

/// Plans the path of a Line, Arc or Spline command from actuator position `from`. Throws
/// PlanError (unreachable, singular, configuration change, limits via `check`).
std::shared_ptr<const PathTable> plan_cartesian(
    const kin::Robot& robot, const MotionCommand& cmd, const Vec& from,
    const std::function<void(const SourceLoc&, const Vec&)>& check);

}  // namespace ups::plan

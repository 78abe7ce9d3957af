// Cartesian paths (Cheng §4.2): straight line, circular arc, spline through points, with
// orientation interpolated by the two-rotation method (Paul 1979): a rotation about the
// common normal of the start and end approach vectors (tool z), and simultaneously a
// rotation about the approach vector itself,
//     R(s) = Rot(n, s·θ1) · R0 · Rz(s·θ2),
// n = z0 × z1 / |z0 × z1|, θ1 = ∠(z0, z1), Rz(θ2) = (Rot(n, θ1)·R0)ᵀ·R1.
//
// The planner turns the path into actuator space once, at plan time (the paper puts every
// computation it can in the planning task): inverse and indirect kinematics at N + 1 nodes
// s_k = k/N of the path parameter s ∈ [0, 1], each seeded from the previous node and with φ1
// interpolated in P_z (Eq. 33). Node values within Limits::kSnap of a joint or actuator limit
// are snapped onto it; every node is then exactly inside.
//
// The actuator curve q(s) is a C1 cubic Hermite per actuator through the nodes Q_k, with
// h = 1/N, secants δ_k = (Q_{k+1} − Q_k)/h and tangents m_k:
//
//   1. m_k by fourth-order central differences (−Q_{k+2} + 8Q_{k+1} − 8Q_{k−1} + Q_{k−2})/(12h),
//      second-order one-sided ones at the ends (Hermite error O(h⁴) where q is smooth);
//   2. the Fritsch–Carlson limiter (Fritsch & Carlson 1980, "Monotone piecewise cubic
//      interpolation"), per actuator:
//        m_k = 0 where the nodes have an extremum or a flat (δ_{k−1}·δ_k ≤ 0), or where m_k's
//        sign disagrees with the secants' (at the ends: with δ_0, δ_{N−1});
//        on each interval with δ_k ≠ 0, α = m_k/δ_k, β = m_{k+1}/δ_k ≥ 0; if α² + β² > 9,
//        both are scaled by 3/√(α² + β²);
//   3. on [s_k, s_{k+1}], with u = (s − s_k)/h,
//        q(s) = h00(u)·Q_k + h10(u)·h·m_k + h01(u)·Q_{k+1} + h11(u)·h·m_{k+1}
//      (h00 = 2u³ − 3u² + 1, h10 = u³ − 2u² + u, h01 = −2u³ + 3u², h11 = u³ − u²).
//
// With α, β ≥ 0 and α² + β² ≤ 9 the cubic is monotone on its interval, so every actuator
// stays between its two node values there, by construction: a curve whose nodes keep a limit
// keeps it everywhere (the last ulp of round-off is clamped into the same hull). The limiter
// changes tangents only next to an extremum of an actuator's node sequence (where the hull
// property itself forces a zero tangent) or where a tangent is more than 3 times the secant;
// elsewhere the curve is the fourth-order one. Near an actuator's extremum the curve departs
// from the exact inverse kinematics by O(h²·q'') instead of O(h⁴).
//
// The trajectory has q̇ = q'·ṡ, q̈ = q''·ṡ² + q'·s̈. The time law treats each actuator as
// moving max_k |m_k| over unit s; between the nodes, and through the curvature term q''·ṡ²,
// a curved path can ask for more, so plan() measures every tick with Limits::usage (speed,
// speeding up and slowing down, the velocity step between ticks) and slows the segment down
// until it is within the programmed limits.
#pragma once

#include <memory>
#include <vector>

#include "ups/planner.hpp"

namespace ups::plan {

struct PathTable {
  std::vector<Vec> q;    // nodes Q_k at s = k/N
  std::vector<Vec> dq;   // tangents m_k = dq/ds at the nodes (after the limiter)
  Vec rate;              // max |m_k| over the nodes, per actuator
  /// Node parameters s_k when they are not k/N (combined Cartesian-joint paths place their
  /// nodes at the ticks, cartesian_joint.hpp); empty for uniform nodes.
  std::vector<double> node_s;
  /// The TCP's rates along the programmed path at the nodes: |dp/ds| (in) and the rate of
  /// turn of its orientation |dθ/ds| (rad), for linearspeed and angularspeed.
  std::vector<double> lin, ang;
  double max_lin = 0, max_ang = 0;
  const Vec& end() const { return q.back(); }
  const Vec& max_rate() const { return rate; }
  void eval(double s, double sd, double sdd, Vec& qq, Vec& qd, Vec& qdd) const;
  void eval_nonuniform(double s, double sd, double sdd, Vec& qq, Vec& qd, Vec& qdd) const;
};

/// The geometry of a Cartesian path: the pose of the TCP at s ∈ [0, 1] (s = 0 the start).
struct PathGeometry {
  virtual ~PathGeometry() = default;
  virtual kin::Pose at(double s) const = 0;
  double length = 0;     // inches, for the node count
  double turn = 0;       // radians of orientation change, likewise
};

/// The geometry of a Line, Arc or Spline command from `start` (PlanError for a degenerate
/// arc or spline, or a point without a pose).
std::unique_ptr<const PathGeometry> path_geometry(const kin::Robot& robot, const MotionCommand& cmd, const kin::Pose& start);

/// How far a path segment's set points (and three times inside each tick) are from `limits`:
/// the largest Limits::usage (planner.cpp); `within` false if some sample is beyond them.
double path_usage(const Segment& seg, const Limits& limits, bool& within);

/// Orientation by the two-rotation method between R0 and R1, at s ∈ [0, 1].
Eigen::Matrix3d two_rotation(const Eigen::Matrix3d& R0, const Eigen::Matrix3d& R1, double s);

/// Tangents of the curve through `q` (N + 1 nodes, N ≥ 2): fourth-order differences, then
/// the Fritsch–Carlson limiter (steps 1 and 2 above).
std::vector<Vec> hull_tangents(const std::vector<Vec>& q);

/// Plans the path of a Line, Arc or Spline command from actuator position `from`. Throws
/// PlanError (unreachable, singular, configuration change, a node beyond `limits`' travel or
/// joint limits).
std::shared_ptr<const PathTable> plan_cartesian(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd,
                                                const Vec& from, const Limits& limits);

}  // namespace ups::plan

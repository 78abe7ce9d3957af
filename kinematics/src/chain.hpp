// Internal: a serial chain in modified Denavit-Hartenberg parameters (Craig 1989; Cheng
// Eq. 1), evaluated without allocation.
//
// Link i carries (α_{i-1}, a_{i-1}, d_i, θ_i). Its transform from frame i-1 to frame i is
//
//     T_{i-1}^i = Rx(α_{i-1}) · Tx(a_{i-1}) · Rz(θ_i) · Tz(d_i)                       (Eq. 1)
//
// A revolute joint adds its variable to θ_i, a prismatic one to d_i (Table 1: joints 1, 4,
// 5, 6 of the UPSarm are prismatic, the others revolute).
//
// Algorithm (forward): accumulate R and p link by link with column operations instead of
// 4×4 products: R·Rx(α) mixes columns 1 and 2, R·Rz(θ) mixes columns 0 and 1, and the
// translations add a·R.col(0) and d·R.col(2). cos/sin of the constant α are precomputed;
// α = 0 and θ = 0 skip their rotation. That is 12 multiplications per rotation, against 27
// for a general 3×3 product, and one sincos per revolute joint.
//
// Algorithm (Jacobian): the geometric Jacobian of the tool point, with the joint axis z_i
// and origin o_i of frame i taken from the same forward pass: revolute columns are
// [z_i × (p − o_i); z_i], prismatic ones [z_i; 0] (Craig §5.7, here for modified D-H, whose
// joint i moves about/along Z_i at O_i).
#pragma once

#include <algorithm>
#include <cmath>

#include "ups/kinematics.hpp"

namespace ups::kin::detail {

struct DhLink {
  double alpha = 0, a = 0, d = 0, theta = 0;  // α_{i-1}, a_{i-1}, d_i, θ_i (offsets)
  bool prismatic = false;
  double ca = 1, sa = 0;                      // cos α, sin α (set by prepare())
  void prepare() {
    ca = std::cos(alpha);
    sa = std::sin(alpha);
    if (std::abs(ca) < 1e-15) ca = 0;
    if (std::abs(sa) < 1e-15) sa = 0;
  }
};

/// Frame of the chain while it is being walked.
struct ChainFrame {
  Eigen::Matrix3d R;
  Eigen::Vector3d p;
};

/// Applies one link with joint value q to the frame (R, p), in place.
inline void apply_link(const DhLink& L, double q, Eigen::Matrix3d& R, Eigen::Vector3d& p) {
  if (L.ca == 0) {  // R ← R · Rx(±90°): a swap of columns 1 and 2 with a sign
    Eigen::Vector3d c1 = R.col(1);
    if (L.sa > 0) R.col(1) = R.col(2), R.col(2) = -c1;
    else R.col(1) = -R.col(2), R.col(2) = c1;
  } else if (L.sa != 0 || L.ca != 1) {  // R ← R · Rx(α)
    Eigen::Vector3d c1 = R.col(1), c2 = R.col(2);
    R.col(1) = L.ca * c1 + L.sa * c2;
    R.col(2) = L.ca * c2 - L.sa * c1;
  }
  if (L.a != 0) p.noalias() += L.a * R.col(0);
  double theta = L.theta, d = L.d;
  if (L.prismatic) d += q; else theta += q;
  if (theta != 0) {  // R ← R · Rz(θ)
    double c, s;
    ::sincos(theta, &s, &c);
    Eigen::Vector3d c0 = R.col(0), c1 = R.col(1);
    R.col(0) = c * c0 + s * c1;
    R.col(1) = c * c1 - s * c0;
  }
  if (d != 0) p.noalias() += d * R.col(2);
}

/// base · Π links(q) · tool. `q` has at least n values.
inline Pose chain_forward(const DhLink* links, int n, const Vec& q, const Pose& base, const Pose& tool,
                          bool tool_rotates = true) {
  Eigen::Matrix3d R = base.linear();
  Eigen::Vector3d p = base.translation();
  for (int i = 0; i < n; ++i) apply_link(links[i], q[i], R, p);
  Pose T;
  if (tool_rotates) T.linear() = R * tool.linear();
  else T.linear() = R;
  T.translation() = p + R * tool.translation();
  T.makeAffine();
  return T;
}

/// The world pose of every link frame (base, then frames 1..n) and the TCP, for drawing.
inline void chain_skeleton(const DhLink* links, int n, const Vec& q, const Pose& base, const Pose& tool,
                           Skeleton& s, bool tool_rotates = true) {
  Eigen::Matrix3d R = base.linear();
  Eigen::Vector3d p = base.translation();
  s.frames.assign(1, base);
  s.prismatic.clear();
  for (int i = 0; i < n; ++i) {
    apply_link(links[i], q[i], R, p);
    Pose F = Pose::Identity();
    F.linear() = R;
    F.translation() = p;
    s.frames.push_back(F);
    s.prismatic.push_back(links[i].prismatic);
  }
  s.tcp = chain_forward(links, n, q, base, tool, tool_rotates);
}

/// Geometric Jacobian (linear on top, world frame) of the tool point; also returns the pose.
inline Pose chain_jacobian(const DhLink* links, int n, const Vec& q, const Pose& base, const Pose& tool,
                           Jacobian& J) {
  Eigen::Matrix3d R = base.linear();
  Eigen::Vector3d p = base.translation();
  Eigen::Matrix<double, 3, kMaxAxes> z, o;
  for (int i = 0; i < n; ++i) {
    const DhLink& L = links[i];
    // Joint i acts about/along Z_i at O_i: the frame after Rx(α) Tx(a) (Rz, Tz keep Z).
    DhLink pre = L;
    pre.theta = 0;
    pre.d = 0;
    pre.prismatic = false;
    apply_link(pre, 0.0, R, p);
    z.col(i) = R.col(2);
    o.col(i) = p;
    DhLink post = L;
    post.alpha = 0;
    post.ca = 1;
    post.sa = 0;
    post.a = 0;
    apply_link(post, q[i], R, p);
  }
  Pose T;
  T.linear() = R * tool.linear();
  T.translation() = p + R * tool.translation();
  T.makeAffine();
  J.resize(6, n);
  const Eigen::Vector3d tcp = T.translation();
  for (int i = 0; i < n; ++i) {
    if (links[i].prismatic) {
      J.col(i).head<3>() = z.col(i);
      J.col(i).tail<3>().setZero();
    } else {
      J.col(i).head<3>() = z.col(i).cross(tcp - o.col(i));
      J.col(i).tail<3>() = z.col(i);
    }
  }
  return T;
}

/// Bounds r_i ≥ |∂p/∂q_i| of the tool point p for joint values in the box [lo, hi]
/// (Robot::tcp_rate_bounds). A prismatic joint moves p along Z_i at unit rate: r_i = 1. A
/// revolute joint turns p about the axis (Z_i through O_i, the frame after Rx(α_{i−1})
/// Tx(a_{i−1})): |∂p/∂q_i| = |Z_i × (p − O_i)|, and p − O_i = d_i Z_i + Σ_{k>i} (a_{k−1} X'_k +
/// (d_k + [k prismatic] q_k) Z_k) + R_n t (t the tool's translation; X'_k, Z_k, R_n unit
/// vectors and a rotation), so by the triangle inequality, d_i Z_i having no part across the
/// axis,
///     r_i = Σ_{k>i} (|a_{k−1}| + max over [lo_k, hi_k] of |d_k + [prismatic] q_k|) + |t|.
inline void chain_rate_bounds(const DhLink* links, int n, const Vec& lo, const Vec& hi, const Pose& tool, Vec& r) {
  r.resize(n);
  double tail = tool.translation().norm();
  for (int i = n - 1; i >= 0; --i) {
    r[i] = links[i].prismatic ? 1.0 : tail;
    const DhLink& L = links[i];
    const double d = L.prismatic ? std::max(std::abs(L.d + lo[i]), std::abs(L.d + hi[i])) : std::abs(L.d);
    tail += std::abs(L.a) + d;
  }
}

/// Pose error as a 6-vector (position, then rotation vector of R_target · R^T), world frame.
inline Eigen::Matrix<double, 6, 1> pose_error(const Pose& target, const Pose& T) {
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = target.translation() - T.translation();
  Eigen::AngleAxisd aa(Eigen::Matrix3d(target.linear() * T.linear().transpose()));
  e.tail<3>() = aa.angle() * aa.axis();
  return e;
}

}  // namespace ups::kin::detail

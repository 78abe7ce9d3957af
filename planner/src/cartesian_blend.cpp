// Corners between Cartesian paths blended in Cartesian space (`enable cartesianblend`).
//
// The paper: "The continuous-path also blends two straight-line segments EF and FG. The
// blending trajectories for both TCP and orientation of the end-effector are third order
// polynomials" (§7.2, Fig. 10's rounded corners). The default blend of ups (timeline.cpp) is a
// cubic per actuator in actuator space; this one is the paper's, in Cartesian space. Its
// timing is the paper's blending rule (§4.2): it starts at the end of the first path's slew
// (time 0, pose A, TCP velocity v_A, angular velocity ω_A) and ends at the start of the
// second's (time T = Nb·T_t, Nb = max(Nd₁, Na₂); B, v_B, ω_B). With a blend zone (`blendzone
// X`) the window is the zone's (timeline.cpp: it starts inside the first path's deceleration
// and ends inside the second's acceleration, both within X of the corner), A and B the
// segments' set points at its ends, and every tick of the transition must keep the TCP within
// X of the corner, as for an actuator-space blend. Then, with τ ∈ [0, T]:
//
//   TCP       p(τ) = the cubic Hermite with p(0) = p_A, p'(0) = v_A, p(T) = p_B, p'(T) = v_B
//   rotation  R(τ) = R_A·Exp(θ(τ)), θ(τ) the cubic Hermite in the rotation vector with
//             θ(0) = 0, θ'(0) = R_Aᵀ·ω_A, θ(T) = Θ = Log(R_Aᵀ·R_B), θ'(T) = J_r(Θ)⁻¹·R_Bᵀ·ω_B
//             (J_r the right Jacobian of SO(3): the body angular velocity of R_A·Exp(θ) is
//             J_r(θ)·θ̇), so the orientation is C1 at both joins, a third-order polynomial in
//             the rotation vector;
//             J_r(Θ)⁻¹ = I + ½[Θ]× + (1/|Θ|² − (1 + cos|Θ|)/(2|Θ| sin|Θ|))·[Θ]×².
//
// v and ω at the joins are central differences of the TCP pose along the segments' actuator
// velocities, X(q ± ε·q̇) (ε = 1e-6 s). The curve is solved into actuator space at every tick of
// the transition, τ_k = k·T_t, k = 0..Nb, by the inverse kinematics seeded node to node, under
// the redundancy rules of a path: φ7 linear in τ between its values at the joins, φ1 by Eq. 33
// between the joins' φ1 in P_z, Eq. 37; the arm's own configuration at each join may differ
// a little from that resolution (E's roll, a telescope split other than Eq. 37's): both
// differences are faded linearly over the transition (each at most 5° or 1 in), so the curve
// starts and ends exactly on the segments' set points. Node 0 is the first segment's set point
// where the window opens and node Nb the second's where it closes, exactly; the tangents at the nodes are hull_tangents'
// (path.hpp), except at the two ends, which are the segments' own velocities: the transition is
// C1 in actuator space at both joins. The set points at the ticks are exact solutions (the TCP
// on the cubic, the orientation on R(τ)); between ticks the hull-keeping Hermite of path.hpp.
//
// Every set point of the transition and both joins are then checked by Timeline::attach with
// Limits (the absolute limits, as for every transition); a transition that cannot be solved or
// fails a check is not made: the arm stops at the intermediate target, as when an actuator-space
// blend fails. (A transition of one tick, which rounds nothing, is the actuator-space cubic.)
#include "cartesian_blend.hpp"

#include <cmath>

namespace ups::plan {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d hat(const Vector3d& w) {
  Matrix3d m;
  m << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return m;
}

Vector3d log_so3(const Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

Matrix3d exp_so3(const Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-300) return Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// J_r(θ)⁻¹ (see the header comment); the series 1/12 + |θ|²/720 for small angles.
Matrix3d right_jacobian_inverse(const Vector3d& t) {
  const double a = t.norm();
  const Matrix3d H = hat(t);
  const double c = a < 1e-4 ? 1.0 / 12 + a * a / 720 : 1 / (a * a) - (1 + std::cos(a)) / (2 * a * std::sin(a));
  return Matrix3d::Identity() + 0.5 * H + c * H * H;
}

struct Join {
  Vec q, qd, phi;
  kin::Pose T;
  Vector3d v, w;   // TCP velocity, angular velocity (world frame)
};

bool make_join(const kin::Robot& robot, const Vec& q, const Vec& qd, Join& j) {
  j.q = q;
  j.qd = qd;
  if (!robot.direct(q, j.phi)) return false;
  j.T = robot.forward(j.phi);
  constexpr double eps = 1e-6;
  Vec a, b;
  if (!robot.direct(q + eps * qd, a, &j.phi) || !robot.direct(q - eps * qd, b, &j.phi)) return false;
  const kin::Pose Ta = robot.forward(a), Tb = robot.forward(b);
  j.v = (Ta.translation() - Tb.translation()) / (2 * eps);
  j.w = log_so3(Ta.linear() * Tb.linear().transpose()) / (2 * eps);
  return true;
}

// Cubic Hermite on [0, T] (value only).
template <class V>
V hermite(double tau, double T, const V& p0, const V& v0, const V& p1, const V& v1) {
  const double u = tau / T, u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * T * v0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * T * v1;
}

}  // namespace

bool cartesian_transition(const kin::Robot& robot, const Limits& limits, const Segment& prev, const Segment& next, int from,
                          int to, BlendPiece& b) {
  if (b.ticks < 2) return false;   // hull_tangents needs three nodes
  const double tick = limits.tick_seconds();
  const double T = b.ticks * tick;
  Join A, B;
  {
    Vec q, qd, qdd;
    prev.eval(from * tick, q, qd, qdd, true);   // the side of the tick before
    if (!make_join(robot, q, qd, A)) return false;
    next.eval(to * tick, q, qd, qdd);
    if (!make_join(robot, q, qd, B)) return false;
  }
  const Matrix3d RA = A.T.linear();
  const Vector3d Theta = log_so3(RA.transpose() * B.T.linear());
  const Vector3d th0 = RA.transpose() * A.w;
  const Vector3d th1 = right_jacobian_inverse(Theta) * (B.T.linear().transpose() * B.w);

  const auto& info = robot.info();
  const int roll = robot.loading_joint();
  kin::InverseOptions opt;
  if (roll >= 0) {
    if ((std::cos(A.phi[roll]) < 0) != (std::cos(B.phi[roll]) < 0)) return false;   // loading mode
    opt.loading = std::cos(A.phi[roll]) < 0 ? kin::LoadingMode::Top : kin::LoadingMode::Front;
  }
  auto pz = [&](const kin::Pose& P) {
    return (info.base.inverse(Eigen::Isometry) * P * info.tool.inverse(Eigen::Isometry)).translation().z();
  };
  opt.path = kin::InverseOptions::PathContext{A.phi[0], B.phi[0], pz(A.T), pz(B.T)};

  const int n = b.ticks;
  std::vector<Vec> sol(n + 1);
  Vec seed = A.phi;
  for (int k = 0; k <= n; ++k) {
    const double tau = k * tick, u = static_cast<double>(k) / n;
    kin::Pose P = kin::Pose::Identity();
    P.translation() = hermite<Vector3d>(tau, T, A.T.translation(), A.v, B.T.translation(), B.v);
    P.linear() = RA * exp_so3(hermite<Vector3d>(tau, T, Vector3d::Zero(), th0, Theta, th1));
    opt.seed = &seed;
    if (roll >= 0) opt.phi7 = A.phi[roll] + u * (B.phi[roll] - A.phi[roll]);
    if (!robot.inverse(P, opt, sol[k])) return false;
    if (k > 0)
      for (int i = 0; i < sol[k].size(); ++i)
        if (info.joints[i].unit == kin::Unit::Degree && std::abs(sol[k][i] - seed[i]) > kin::deg2rad(20.0)) return false;
    seed = sol[k];
  }
  const Vec off0 = A.phi - sol[0], off1 = B.phi - sol[n];
  for (int i = 0; i < off0.size(); ++i) {
    const double bound = info.joints[i].unit == kin::Unit::Degree ? kin::deg2rad(5.0) : 1.0;
    if (std::abs(off0[i]) > bound || std::abs(off1[i]) > bound) return false;
  }
  auto table = std::make_shared<PathTable>();
  table->q.resize(n + 1);
  for (int k = 0; k <= n; ++k) {
    const double u = static_cast<double>(k) / n;
    Vec phi = sol[k] + (1 - u) * off0 + u * off1;
    if (limits.snap_joints(phi) >= 0) return false;
    Vec q;
    if (!robot.indirect(phi, q)) return false;
    if (k == 0) q = A.q;        // exactly the first segment's set point
    else if (k == n) q = B.q;   // and the second's
    else if (limits.snap_actuators(q) >= 0) return false;
    table->q[k] = q;
  }
  table->dq = hull_tangents(table->q);
  table->dq.front() = A.qd * T;   // dq/ds with s = τ/T: the segments' own velocities at the joins
  table->dq.back() = B.qd * T;
  table->rate = Vec::Zero(robot.num_actuators());
  for (const Vec& m : table->dq) table->rate = table->rate.cwiseMax(m.cwiseAbs());
  b.duration = T;
  b.order = 3;
  b.table = std::move(table);
  return true;
}

}  // namespace ups::plan

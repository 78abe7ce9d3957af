// The UPSarm of H. H. Cheng's paper: actuator space q, effective joint space φ (the serial
// chain of Table 1) and Cartesian space T, with the four maps between them.
//
// DIRECT (q → φ), §3.1
//   φ_i = q_i for i = 4..8                                                        (Eq. 2)
//   Shoulder, two parallel slides l1 apart (Fig. 3):
//     φ1 = q2                                                                     (Eq. 3)
//     φ2 = atan((q1 − q2) / l1)                                                   (Eq. 4)
//   Joint 3, a planar slider-crank (Fig. 4): the screw length q3 = |P − F| between the
//   pivot F (fixed in the 3b frame) and the pin P (on body 3, P0 at φ3 = 0):
//     φ3 = β − β0                                                                 (Eq. 5)
//     β  = acos((|F|² + |P0|² − q3²) / (2 |F| |P0|))                              (Eq. 6)
//     β0 = ∠F O3 P0, here atan2(y_p0, x_p0) − atan2(y_f, x_f)                     (Eq. 7)
//   (Eq. 7 is printed with absolute values, i.e. for F and P0 in the fourth quadrant;
//   atan2 of the signed coordinates is the same angle there and right everywhere.)
//   The stroke is |F| − |P0| < q3 < |F| + |P0|; outside it the map fails (Unreachable).
//   Wrist (Fig. 5): q8 = φ8 rolls the ball joint; q9, q10 are the lengths of the links
//   R1–R6 and L1–L6 (Eqs. 15–16). With u = (T_8^8b Rx(90°))ᵀ R1 (a function of φ8 only)
//   and w(φ10) = Rx(90°) Rz(φ10) R6, Eq. 15 squared is uᵀ Rz(φ9) w(φ10) = K with
//   K = (|R1|² + |R6|² − q9²)/2, which expands to Eq. 17
//     A1 s9 + A2 c9 + A3 s10 + A4 c10 + A5 c9c10 + A6 c9s10 + A7 s9c10 + A8 s9s10 = A9
//     A1 = u_x R6_z, A2 = −u_y R6_z, A3 = u_z R6_x, A4 = u_z R6_y, A5 = u_x R6_x,
//     A6 = −u_x R6_y, A7 = u_y R6_x, A8 = −u_y R6_y, A9 = K
//   (the paper prints A7 twice; the last term is A8), and Eq. 18 likewise with L1, L6.
//   With x = tan(φ9/2), y = tan(φ10/2) (Eq. 19) and both sides times (1+x²)(1+y²) these are
//   the biquadratics of Eqs. 20–21, coefficients of x²y², x²y, xy², x², y², xy, x, y, 1:
//     −A2−A4+A5−A9, 2A3−2A6, 2A1−2A7, −A2+A4−A5−A9, A2−A4−A5−A9, 4A8, 2A1+2A7,
//     2A3+2A6, A2+A4+A5−A9.
//   They are solved by Newton-Raphson (damped by halving when the residual grows), seeded
//   from the previous set point's φ9, φ10 when the caller has them, else from a 3-D look-up
//   table over (q8, q9, q10) (§3.1). The table is built when the robot is loaded (by the
//   constructor, so no call ever pays for it and the model stays immutable) by continuation:
//   for every q8 node, a breadth-first walk over the (q9, q10) grid solves each node from
//   its already-solved neighbour, so every entry is on the branch that contains the
//   joint-limit box; entries whose solution leaves the box by more than 10° stay empty.
//   Seeds are interpolated trilinearly from the 8 corners of the cell (nearest filled
//   node if a corner is empty). Iterations are reported; no convergence, a singular
//   Jacobian or a root outside the box are errors, never returned as values.
//
// INDIRECT (φ → q), §3.4
//   q1 = l1 tan φ2 + q2, q2 = φ1                                               (Eqs. 43–44)
//   q3 = |P − F|, P = Rz(φ3) P0                                                (Eqs. 45–46)
//   q9, q10 from Eqs. 12–16 in closed form:
//     P_8b,R6 = T_8^8b T_9^8 T_10^9 P_10,R6, T_8^8b = Rz(φ8 − 90°)             (Eqs. 12, 14)
//
// FORWARD (φ → T), §3.2: T = T_b^w · Π T_{i-1}^i(φ_i) · T_t^10                (Eq. 22)
//   with the modified D-H rows of Table 1 (chain.hpp); T_b^w and T_t^10 come from the
//   description's [base] and [tool] (Eqs. 23–24 would give the paper's world frame, but the
//   paper's example poses are in the base frame, docs/robot-description.md).
//
// INVERSE (T → φ), §3.3, closed form under the paper's redundancy rules:
//   T_10^b = (T_b^w)⁻¹ T (T_t^10)⁻¹; P = its translation, the wrist centre     (Eq. 25–26)
//   φ7 = 0 (front-loading) or π (top-loading), or an explicit φ7 (InverseOptions::phi7,
//   for lines that start at a taught position off the rule, like E's φ7 = 1.2°).
//   φ1 = clamp(P_z − a7 s7, φ1min, φ1max), joint 2 locked (φ2 = 0) unless that is outside
//   φ1's limits (Eqs. 31–32; the paper has s7 = 0)
//   or, along a trajectory, φ1 linear in P_z between the segment's ends      (Eq. 33)
//   φ2 from Eq. 30: P_x s2 + (P_z − φ1) c2 = a7 s7 (= 0 for φ7 ∈ {0, π})      (Eq. 34)
//     solved as φ2 = atan2(−h, P_x) + asin(a7 s7 / √(P_x² + h²)), h = P_z − φ1.
//   φ3 from Eq. 28, k c3 + P_y s3 = a7 c7, k = P_x c2 − P_z s2 − a2 + φ1 s2   (Eq. 35)
//     φ3 = atan2(P_y, k) + acos(a7 c7 / √(k² + P_y²)) — the branch with S > 0.
//   S = √(k² + P_y² − a7² c7²) − d8                                          (Eq. 36)
//   φ_i = S φ_i,max / (φ4,max + φ5,max + φ6,max), i = 4, 5, 6                 (Eq. 37)
//   R_10^7 = (R_7^b)ᵀ R_10^b                                                   (Eq. 38)
//   and, from Table 1 (Eq. 39 is misprinted, docs/kinematics.md):
//     R_10^7 = [[c8c9c10+s8s10, −c8c9s10+s8c10, c8s9],
//               [s8c9c10−c8s10, −s8c9s10−c8c10, s8s9],
//               [s9c10,          −s9s10,         −c9 ]]
//   φ9 = atan2(√(r31² + r32²), −r33) ∈ (0, π),  φ8 = atan2(r23, r13),  φ10 = atan2(−r32, r31)
//   (Eqs. 40–42 in atan2 form). s9 → 0 is the wrist singularity: reported, never solved.
//   The result is checked against the joint limits (OutOfLimits) and, when a seed is
//   given, against the seed's configuration (loading mode of φ7, sign of φ9).
//
// INVERSE WITH A GIVEN WRIST (InverseOptions::wrist, combined Cartesian-joint motion, §4.2):
//   Eqs. 27–36 are written for a general point r = (r_x, r_y, r_z) of frame 7, of which the
//   wrist centre P_10^7 = (a7, 0, d8) above is one case. With φ8, φ9, φ10 given, the TCP is
//     r = P_10^7 + R_10^7(φ8, φ9, φ10)·t,  t the tool's translation in frame 10,
//   and P is the TCP in the base frame, P = ((T_b^w)⁻¹ T).translation (the tool not removed).
//   With a_y = r_x s7 + r_y c7, a_x = r_x c7 − r_y s7 the same solution reads
//     φ1 = clamp(P_z − a_y, φ1min, φ1max), φ2 = 0 when unclamped             (Eqs. 31–32)
//     φ2 = atan2(−h, P_x) + asin(a_y / √(P_x² + h²)), h = P_z − φ1, otherwise  (Eq. 30)
//     φ3 = atan2(P_y, k) + acos(a_x / √(k² + P_y²))                            (Eq. 35)
//     S  = √(k² + P_y² − a_x²) − r_z                                           (Eq. 36)
//   and Eq. 37; T's orientation is not used (the wrist and the arm determine it). Eq. 33
//   (opt.path) reads as above, with this P_z.
//
// JACOBIAN: geometric, of the TCP over the effective joints (chain.hpp).
//
// DIRECT ENCLOSURE (direct_enclosure: what a check that skips set points may rely on). For a
// box B = [lo, hi] of actuator values holding an anchor q_a with φ_a = direct(q_a), every φ =
// direct(q), q ∈ B, on the branch through φ_a lies in:
//   φ1 = q2 ∈ [lo2, hi2]; φ4..φ8 = q4..q8 ∈ [lo, hi]                     (Eqs. 2–3: identities)
//   φ2 ∈ [atan((lo1 − hi2)/l1), atan((hi1 − lo2)/l1)]  (Eq. 4: atan increasing, l1 > 0)
//   φ3 ∈ [φ3(lo3), φ3(hi3)]      (Eqs. 5–6: cos β falls with q3 > 0 and acos falls: φ3 rises)
//   widened by 1e-13 for libm's atan and acos (faithful to an ulp, values below 4).
//   φ9, φ10 by the Newton–Kantorovich theorem (Kantorovich & Akilov; Ortega & Rheinboldt
//   12.6.2) on F(x) = G(φ8, x) − (q9, q10), x = (φ9, φ10), G = the closed forms of Eqs. 15–16,
//   in the ∞-norm, at x0 = (φ9, φ10) of φ_a: with β ≥ ‖F'(x0)⁻¹‖, γ a Lipschitz constant of F'
//   and η ≥ ‖F'(x0)⁻¹ F(x0)‖, h = βγη ≤ 1/2 gives a root within (1 − √(1 − 2h))/(βγ) ≤ 2η of
//   x0, the only one within 1/(βγ). The constants, for a link from hinge h1 to h6 (R1–R6,
//   L1–L6) of length g = |v|, v = h1 − M(φ)·h6, M a product of rotations about unit axes:
//   every first and second partial of M·h6 in φ8, φ9, φ10 has length ≤ |h6| (a rotation's
//   derivative is K·R, |K y| ≤ |y|), so |∂g| ≤ |h6| and
//     ∂²g = (v_a·v_b − (v̂·v_a)(v̂·v_b) + v·v_ab)/g = (v_a⊥·v_b⊥)/g + v̂·v_ab  (⊥: across v),
//     |∂²g| ≤ |h6|(1 + |h6|/g),  and g ≥ ||h1| − |h6|| (the triangle inequality) everywhere,
//   with g ≥ ||h1| − |h6|| (the triangle inequality) everywhere. Sharper per entry: y_10 =
//   ∂y/∂φ10 is a rotation of K·Rz(φ10)·h6, of length r10 = |h6 across z| = √(h6x² + h6y²), and
//   so are y_9,10 and y_10,10; y_9, y_99 and y_8, y_8b are at most |h6|. A row of F' (one link)
//   then moves in φ9, φ10 by at most γ_l·‖Δx‖∞, γ_l = Σ_b Σ_c (|y_b||y_c|/g + |y_bc|) =
//   (|h6|² + 2|h6|r10 + r10²)/g + |h6| + 3·r10, and in φ8 by H_l·|Δφ8|, H_l = (|h6|/g + 1)(|h6| +
//   r10). γ = max γ_l over both links, with g over the ball of radius R = 2η about x0 where
//   the root is sought (φ8 within u8): g ≥ g(x0) − |h6|·(u8 + 2R) (each first partial at most
//   |h6|), when that exceeds ||h1| − |h6||. The anchor's own F'(x0) at
//   φ8 = q8_a gives β0 (its computed inverse, plus 1e-12 of each entry for round-off); over B,
//   φ8 is within u8 = max(hi8 − q8_a, q8_a − lo8), which changes F' by at most H·u8 (H = max
//   H_l with g ≥ ||h1| − |h6||), so β = β0/(1 − β0·(H·u8 + 2e)) (Banach's lemma; e the entries'
//   round-off); and ‖F(x0)‖ ≤ ρ +
//   max(|h6|·u8 + u9or10), ρ the anchor's residual |G(φ_a) − (q9_a, q10_a)| (plus 1e-13 of its
//   size), u9, u10 likewise the box's reach from the anchor. False when h > 1/2 (the box is too
//   large for the anchor: the caller takes a smaller one), the box leaves the slider-crank's
//   stroke or F'(x0) is singular. The one part not proven here is how far the Newton iteration
//   of direct() stops from the root: the ball is widened by 1e-9 rad for it (the iteration
//   agrees with the indirect map to 2.5e-11 rad in the worst of 200,000 configurations,
//   docs/kinematics.md), so the enclosure holds what direct() returns, not only the root.
//
// DIRECT ENCLOSURE ALONG A LINE (direct_enclosure_line: q(s) = q_a + s·d, s ∈ [0, 1], the set
// points of a point-to-point move under one law between two of its ticks). φ1, φ3..φ8 as over
// the segment's box; φ2 between its values at the ends (q1 − q2 is linear in s, atan
// increasing). The wrist by the same theorem on G_s = Y·F_s, Y the computed inverse of F'(x0)
// at the anchor, which keeps the motion's direction (equal changes of q9 and q10 barely turn
// the wrist, which a box cannot tell): G_s'(x0) = I + E with ‖E‖ ≤ ‖Y·F'(x0) − I‖ (computed)
// + ‖Y‖·(H·|d8| + 2e), so β = 1/(1 − ‖E‖); γ = ‖Y‖ times F''s constant above; and, Taylor in φ8
// at fixed x0 with |∂²g/∂φ8²| ≤ H88 = |h6|(1 + |h6|/||h1| − |h6||),
//   ‖G_s(x0)‖ ≤ ‖Y·r0‖ + s·‖Y·(∂g/∂φ8·d8 − (d9, d10))‖ + ‖Y‖·(H88·(s·d8)²/2 + round-off),
// r0 = G(φ_a) − (q9_a, q10_a), largest at s = 1; the rest as above.
//
// DIRECT ENCLOSURE BETWEEN TWO ENDS (direct_enclosure_between: q(s) = q_a + s·d, s ∈ [0, 1],
// with φ_a = direct(q_a) and φ_b = direct(q_b) both evaluated; what lets one proof cover a
// whole point-to-point move). φ1..φ8 are monotone along the segment (φ1, φ4..φ8 identities,
// φ2 = atan((q1 − q2)/l1) of a linear argument, φ3 rising with q3), so each lies between its
// values at the ends and varies by exactly their difference. The wrist, x = (φ9, φ10), solves
// F(φ8(s), x) = (q9(s), q10(s)), F the closed forms of Eqs. 15–16, so along its branch
//   dx/ds = F'⁻¹·((d9, d10) − ∂F/∂φ8·d8),  ‖dx/ds‖∞ ≤ L = β·(max(|d9|, |d10|) + |h6|max·|d8|)
// (each |∂q_l/∂φ8| ≤ |h6| of its link: a rotation's derivative), with β ≥ ‖F'⁻¹‖∞ over a
// region R, as long as the branch stays in R. Hence x_j(s) ≤ min(x_j(0) + L·s, x_j(1) +
// L·(1 − s)) ≤ (x_j(0) + x_j(1) + L)/2 and alike from below, and ∫|dx_j/ds| ≤ L. Two facts
// make this a proof, both certified once per wrist over R = [φ8 over q8's travel and its
// joint limits] × [φ9's limits] × [φ10's limits], each widened by 1°:
//   (1) β: R is covered by boxes C (centre c, half-widths r8, r9, r10); at c the links give
//       F'(c) (wrist_link), and over C each entry moves by at most Σ_a |∂²g/∂φ_j∂φ_a|·r_a,
//       with the second partials bounded as for the Kantorovich constants above (|y_a||y_b|/g
//       + |y_ab|, |y_10|, |y_a,10| ≤ r10, the others ≤ |h6|) and g ≥ max(||h1| − |h6||, g(c) −
//       |h6|·(r8 + r9 + r10)). With the entries as intervals, ‖F'⁻¹‖∞ ≤ (largest row sum of
//       |adj F'|)/(least |det F'|); β is the largest over the boxes (a box is halved along its
//       widest side until its bound is within 25 % of its centre's, at most 14 times).
//   (2) One to one: with a fixed 2 × 2 matrix M (tried: [[1, −1], [−1, −1]] — the difference
//       and the sum of the two link lengths, for the UPSarm's mirror-image links — and F'(c_R)⁻¹
//       at R's centre), M·F'(x) is a P-matrix on every box (both diagonal entries and the
//       determinant positive, as intervals). By Gale and Nikaido's theorem (1965, Thm. 4: a
//       differentiable map of a closed rectangle whose Jacobian is a P-matrix everywhere is
//       one to one), M∘F(φ8, ·), and so F(φ8, ·), is one to one on R's rectangle in (φ9, φ10)
//       at every φ8 of R. So the evaluated x(1) — whatever seed found it — is the end of the
//       branch through x(0) when both lie in R: there is no other root there.
// The branch stays in R: if the enclosure is inside R, the first s at which the branch would
// leave R would have it inside the enclosure, a contradiction. The ends are direct()'s
// values, within its Newton stopping error of the roots (the 1e-9 rad widening, as above).
// False when the certificate failed (another geometry), an end or the enclosure leaves R, or
// the ends are farther apart than L allows (a branch that the bound cannot connect).
#include "upsarm.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ups::kin::detail {

namespace {

constexpr double kHalfPi = kPi / 2;

bool finite(const Vec& v) { return v.allFinite(); }

// Rx(90°) v = (x, −z, y); its transpose (x, z, −y).
inline Eigen::Vector3d rx90(const Eigen::Vector3d& v) { return {v.x(), -v.z(), v.y()}; }
inline Eigen::Vector3d rx90t(const Eigen::Vector3d& v) { return {v.x(), v.z(), -v.y()}; }
inline Eigen::Vector3d rz(double c, double s, const Eigen::Vector3d& v) {
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z()};
}

// Eq. 17's coefficients → Eq. 20's.
void to_poly(const double A[9], double* p) {
  p[0] = -A[1] - A[3] + A[4] - A[8];
  p[1] = 2 * A[2] - 2 * A[5];
  p[2] = 2 * A[0] - 2 * A[6];
  p[3] = -A[1] + A[3] - A[4] - A[8];
  p[4] = A[1] - A[3] - A[4] - A[8];
  p[5] = 4 * A[7];
  p[6] = 2 * A[0] + 2 * A[6];
  p[7] = 2 * A[2] + 2 * A[5];
  p[8] = A[1] + A[3] + A[4] - A[8];
}

// Value and partial derivatives of a biquadratic of Eq. 20.
inline void poly_eval(const double* p, double x, double y, double& f, double& fx, double& fy) {
  double x2 = x * x, y2 = y * y;
  f = p[0] * x2 * y2 + p[1] * x2 * y + p[2] * x * y2 + p[3] * x2 + p[4] * y2 + p[5] * x * y + p[6] * x + p[7] * y + p[8];
  fx = 2 * p[0] * x * y2 + 2 * p[1] * x * y + p[2] * y2 + 2 * p[3] * x + p[5] * y + p[6];
  fy = 2 * p[0] * x2 * y + p[1] * x2 + 2 * p[2] * x * y + 2 * p[4] * y + p[5] * x + p[7];
}

}  // namespace

UpsArm::UpsArm(RobotInfo info, const UpsArmGeometry& g, const UpsArm* like) : Robot(std::move(info)), g_(g) {
  const double D90 = kHalfPi;
  // Table 1: (α_{i-1}, a_{i-1}, d_i, θ_i), prismatic joints 1, 4, 5, 6.
  links_[0] = {0, 0, 0, 0, true};
  links_[1] = {-D90, 0, 0, 0, false};
  links_[2] = {D90, g.a2, 0, 0, false};
  links_[3] = {D90, 0, 0, 0, true};
  links_[4] = {0, 0, 0, 0, true};
  links_[5] = {0, 0, 0, 0, true};
  links_[6] = {0, 0, 0, 0, false};
  links_[7] = {0, g.a7, g.d8, 0, false};
  links_[8] = {D90, 0, 0, 0, false};
  links_[9] = {D90, 0, 0, 0, false};
  for (auto& L : links_) L.prepare();
  f_len_ = g.f.norm();
  p_len_ = g.p0.norm();
  beta0_ = std::atan2(g.p0.y(), g.p0.x()) - std::atan2(g.f.y(), g.f.x());
  while (beta0_ <= -kPi) beta0_ += 2 * kPi;
  while (beta0_ > kPi) beta0_ -= 2 * kPi;
  r1sq_ = g.r1.squaredNorm();
  l1sq_ = g.l1w.squaredNorm();
  r6sq_ = g.r6.squaredNorm();
  l6sq_ = g.l6.squaredNorm();
  sum_tele_max_ = info_.joints[3].max + info_.joints[4].max + info_.joints[5].max;
  for (int k = 0; k < 3; ++k) lut_n_[k] = std::max(2, g.lut[k]);
  const ActuatorSpec* a[3] = {&info_.actuators[7], &info_.actuators[8], &info_.actuators[9]};
  for (int k = 0; k < 3; ++k) {
    lut_lo_[k] = a[k]->min;
    lut_step_[k] = (a[k]->max - a[k]->min) / (lut_n_[k] - 1);
  }
  lut_ = like && same_wrist(*like) ? like->lut_ : build_lut();
  // The wrist's certificate now, with the table, not on the first plan: a few ms once per
  // wrist geometry in the process (shared through a cache), which a planning thread running
  // beside the clock must not pay in the middle of a run.
  wrist_certificate();
}

bool UpsArm::same_wrist(const UpsArm& o) const {
  bool same = g_.r1 == o.g_.r1 && g_.l1w == o.g_.l1w && g_.r6 == o.g_.r6 && g_.l6 == o.g_.l6;
  for (int k = 0; k < 3; ++k) same = same && lut_n_[k] == o.lut_n_[k] && lut_lo_[k] == o.lut_lo_[k] && lut_step_[k] == o.lut_step_[k];
  for (int j : {8, 9})
    same = same && info_.joints[j].min == o.info_.joints[j].min && info_.joints[j].max == o.info_.joints[j].max;
  return same;
}

// ---- shoulder and slider-crank -----------------------------------------------------------

KinResult UpsArm::slider_crank_direct(double q3, double& phi3) const {
  double c = (f_len_ * f_len_ + p_len_ * p_len_ - q3 * q3) / (2 * f_len_ * p_len_);
  if (!(c >= -1.0 && c <= 1.0)) return {KinStatus::Unreachable, 0, 2, "q3 is outside the slider-crank's stroke"};
  phi3 = std::acos(c) - beta0_;  // Eqs. 5–6
  return {};
}

KinResult UpsArm::slider_crank_indirect(double phi3, double& q3) const {
  double beta = beta0_ + phi3;
  if (!(beta >= 0.0 && beta <= kPi))
    return {KinStatus::Unreachable, 0, 2, "phi3 is outside the slider-crank's range"};
  double c = std::cos(phi3), s = std::sin(phi3);
  Eigen::Vector2d P(c * g_.p0.x() - s * g_.p0.y(), s * g_.p0.x() + c * g_.p0.y());  // Eq. 46
  q3 = (P - g_.f).norm();                                                            // Eq. 45
  return {};
}

// ---- wrist --------------------------------------------------------------------------------

void UpsArm::wrist_indirect(double phi8, double phi9, double phi10, double& q9, double& q10) const {
  // T_8^8b = Rz(φ8 − 90°): cos = sin φ8, sin = −cos φ8 (Eq. 14).
  double c8 = std::sin(phi8), s8 = -std::cos(phi8);
  double c9 = std::cos(phi9), s9 = std::sin(phi9), c10 = std::cos(phi10), s10 = std::sin(phi10);
  auto place = [&](const Eigen::Vector3d& p) {  // Eqs. 12–13
    return rz(c8, s8, rx90(rz(c9, s9, rx90(rz(c10, s10, p)))));
  };
  q9 = (g_.r1 - place(g_.r6)).norm();    // Eq. 15
  q10 = (g_.l1w - place(g_.l6)).norm();  // Eq. 16
}

WristPolys UpsArm::wrist_polys(double q8, double q9, double q10) const {
  double c8 = std::sin(q8), s8 = -std::cos(q8);  // φ8 = q8, T_8^8b = Rz(φ8 − 90°)
  WristPolys P;
  auto one = [&](const Eigen::Vector3d& h1, double h1sq, const Eigen::Vector3d& h6, double h6sq, double len,
                 double* out) {
    Eigen::Vector3d u = rx90t(rz(c8, -s8, h1));  // (Rz(φ8') Rx(90))ᵀ h1
    double A[9] = {u.x() * h6.z(),  -u.y() * h6.z(), u.z() * h6.x(), u.z() * h6.y(), u.x() * h6.x(),
                   -u.x() * h6.y(), u.y() * h6.x(),  -u.y() * h6.y(), 0.5 * (h1sq + h6sq - len * len)};
    to_poly(A, out);
  };
  one(g_.r1, r1sq_, g_.r6, r6sq_, q9, P.a);
  one(g_.l1w, l1sq_, g_.l6, l6sq_, q10, P.b);
  return P;
}

KinResult UpsArm::wrist_newton(const WristPolys& P, double& phi9, double& phi10, int max_iter, double rel_tol,
                                bool give_up_on_stall) const {
  // Newton in x = tan(φ9/2), y = tan(φ10/2) (Eqs. 19–21).
  if (!(std::abs(phi9) < kPi * 0.999 && std::abs(phi10) < kPi * 0.999))
    return {KinStatus::InvalidInput, 0, -1, "wrist seed at +-180 degrees"};
  double x = std::tan(phi9 / 2), y = std::tan(phi10 / 2);
  double scale = 0;
  for (int k = 0; k < 9; ++k) scale = std::max({scale, std::abs(P.a[k]), std::abs(P.b[k])});
  const double tol = rel_tol * scale;
  double f, fx, fy, g, gx, gy;
  poly_eval(P.a, x, y, f, fx, fy);
  poly_eval(P.b, x, y, g, gx, gy);
  // Residuals compared squared: the same decisions as |(f, g)| without a hypot per step.
  const double tol2 = tol * tol;
  double norm = f * f + g * g;
  for (int it = 0; it <= max_iter; ++it) {
    if (norm <= tol2) {
      phi9 = 2 * std::atan(x);
      phi10 = 2 * std::atan(y);
      return {KinStatus::Ok, it, -1, {}};
    }
    if (it == max_iter) break;
    double det = fx * gy - fy * gx;
    double jscale = std::abs(fx * gy) + std::abs(fy * gx);
    if (!(std::abs(det) > 1e-12 * jscale) || jscale == 0)
      return {KinStatus::Singular, it, 8, "wrist Jacobian is singular"};
    double dx = (f * gy - g * fy) / det, dy = (g * fx - f * gx) / det;
    // Damping: halve the step while the residual grows (at most 20 halvings).
    double t = 1.0;
    for (int h = 0; h < 20; ++h) {
      double xn = x - t * dx, yn = y - t * dy;
      double fn, fxn, fyn, gn, gxn, gyn;
      poly_eval(P.a, xn, yn, fn, fxn, fyn);
      poly_eval(P.b, xn, yn, gn, gxn, gyn);
      double nn = fn * fn + gn * gn;
      if (h == 19 && !(nn < norm) && give_up_on_stall)
        return {KinStatus::NoConvergence, it, 8, "wrist direct kinematics made no progress"};
      if (nn < norm || h == 19) {
        x = xn, y = yn, f = fn, fx = fxn, fy = fyn, g = gn, gx = gxn, gy = gyn, norm = nn;
        break;
      }
      t *= 0.5;
    }
  }
  return {KinStatus::NoConvergence, max_iter, 8, "wrist direct kinematics did not converge"};
}

// The table holds seeds, stored as floats (7 digits): solving its nodes further than that
// buys nothing, and the table is built whenever a robot is loaded.
constexpr double kLutTolerance = 1e-8;

std::shared_ptr<const std::vector<float>> UpsArm::build_lut() const {
  const int n8 = lut_n_[0], n9 = lut_n_[1], n10 = lut_n_[2];
  auto table = std::make_shared<std::vector<float>>(static_cast<std::size_t>(n8) * n9 * n10 * 2,
                                                    std::numeric_limits<float>::quiet_NaN());
  std::vector<float>& lut = *table;
  const double margin = deg2rad(10);
  const JointSpec &j9 = info_.joints[8], &j10 = info_.joints[9];
  auto inside = [&](double p9, double p10) {
    return p9 > j9.min - margin && p9 < j9.max + margin && p10 > j10.min - margin && p10 < j10.max + margin;
  };
  std::vector<int> queue;
  std::vector<double> sol(static_cast<std::size_t>(n9) * n10 * 2);
  std::vector<char> seen(static_cast<std::size_t>(n9) * n10);
  for (int i8 = 0; i8 < n8; ++i8) {
    double q8 = lut_lo_[0] + i8 * lut_step_[0];
    std::fill(seen.begin(), seen.end(), 0);
    queue.clear();
    // Start at the node nearest the centre of the joint box, solved from the centre.
    double c9 = 0.5 * (j9.min + j9.max), c10 = 0.5 * (j10.min + j10.max), q9c, q10c;
    wrist_indirect(q8, c9, c10, q9c, q10c);
    int s9 = std::clamp(static_cast<int>(std::lround((q9c - lut_lo_[1]) / lut_step_[1])), 0, n9 - 1);
    int s10 = std::clamp(static_cast<int>(std::lround((q10c - lut_lo_[2]) / lut_step_[2])), 0, n10 - 1);
    double p9 = c9, p10 = c10;
    WristPolys P = wrist_polys(q8, lut_lo_[1] + s9 * lut_step_[1], lut_lo_[2] + s10 * lut_step_[2]);
    if (!wrist_newton(P, p9, p10, 60, kLutTolerance, true) || !inside(p9, p10)) continue;
    int start = s9 * n10 + s10;
    seen[start] = 1;
    sol[2 * start] = p9;
    sol[2 * start + 1] = p10;
    queue.push_back(start);
    for (std::size_t head = 0; head < queue.size(); ++head) {
      int node = queue[head];
      int i9 = node / n10, i10 = node % n10;
      float* cell = &lut[((static_cast<std::size_t>(i8) * n9 + i9) * n10 + i10) * 2];
      cell[0] = static_cast<float>(sol[2 * node]);
      cell[1] = static_cast<float>(sol[2 * node + 1]);
      const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        int a = i9 + di[k], b = i10 + dj[k];
        if (a < 0 || a >= n9 || b < 0 || b >= n10) continue;
        int nb = a * n10 + b;
        if (seen[nb]) continue;
        double x9 = sol[2 * node], x10 = sol[2 * node + 1];
        WristPolys Pn = wrist_polys(q8, lut_lo_[1] + a * lut_step_[1], lut_lo_[2] + b * lut_step_[2]);
        if (!wrist_newton(Pn, x9, x10, 12, kLutTolerance, true) || !inside(x9, x10)) continue;
        // Continuation: a small step of q must give a small step of φ (same branch).
        if (std::abs(x9 - sol[2 * node]) > 0.5 || std::abs(x10 - sol[2 * node + 1]) > 0.5) continue;
        seen[nb] = 1;
        sol[2 * nb] = x9;
        sol[2 * nb + 1] = x10;
        queue.push_back(nb);
      }
    }
  }
  return table;
}

void UpsArm::wrist_seed(double q8, double q9, double q10, double& phi9, double& phi10) const {
  const double q[3] = {q8, q9, q10};
  int i0[3];
  double t[3];
  for (int k = 0; k < 3; ++k) {
    double u = (q[k] - lut_lo_[k]) / lut_step_[k];
    u = std::clamp(u, 0.0, static_cast<double>(lut_n_[k] - 1));
    int i = std::min(static_cast<int>(u), lut_n_[k] - 2);
    i0[k] = i;
    t[k] = u - i;
  }
  auto at = [&](int a, int b, int c) -> const float* {
    return &(*lut_)[((static_cast<std::size_t>(a) * lut_n_[1] + b) * lut_n_[2] + c) * 2];
  };
  double s9 = 0, s10 = 0, wsum = 0, best = 1e9;
  const float* nearest = nullptr;
  bool all = true;
  for (int c = 0; c < 8; ++c) {
    int a = i0[0] + (c & 1), b = i0[1] + ((c >> 1) & 1), d = i0[2] + ((c >> 2) & 1);
    double w = ((c & 1) ? t[0] : 1 - t[0]) * (((c >> 1) & 1) ? t[1] : 1 - t[1]) * (((c >> 2) & 1) ? t[2] : 1 - t[2]);
    const float* e = at(a, b, d);
    if (std::isnan(e[0])) {
      all = false;
      continue;
    }
    s9 += w * e[0];
    s10 += w * e[1];
    wsum += w;
    double dist = 1 - w;
    if (dist < best) best = dist, nearest = e;
  }
  if (all && wsum > 0) {
    phi9 = s9 / wsum;
    phi10 = s10 / wsum;
    return;
  }
  if (nearest) {
    phi9 = nearest[0];
    phi10 = nearest[1];
    return;
  }
  // No filled corner: the nearest filled node in the q8 slice, else the joint box centre.
  int a = std::clamp(static_cast<int>(std::lround((q8 - lut_lo_[0]) / lut_step_[0])), 0, lut_n_[0] - 1);
  double bd = 1e300;
  for (int b = 0; b < lut_n_[1]; ++b)
    for (int d = 0; d < lut_n_[2]; ++d) {
      const float* e = at(a, b, d);
      if (std::isnan(e[0])) continue;
      double db = (lut_lo_[1] + b * lut_step_[1] - q9), dd = (lut_lo_[2] + d * lut_step_[2] - q10);
      double dist = db * db + dd * dd;
      if (dist < bd) bd = dist, nearest = e;
    }
  if (nearest) {
    phi9 = nearest[0];
    phi10 = nearest[1];
  } else {
    phi9 = 0.5 * (info_.joints[8].min + info_.joints[8].max);
    phi10 = 0.5 * (info_.joints[9].min + info_.joints[9].max);
  }
}

KinResult UpsArm::wrist_direct(double q8, double q9, double q10, const double* seed9, const double* seed10,
                               double& phi9, double& phi10) const {
  WristPolys P = wrist_polys(q8, q9, q10);
  double p9, p10;
  KinResult r;
  bool warm = seed9 && seed10 && std::isfinite(*seed9) && std::isfinite(*seed10);
  if (warm) {
    p9 = *seed9, p10 = *seed10;
    r = wrist_newton(P, p9, p10);
  }
  if (!warm || !r) {  // cold start, or a warm start that failed: the table
    int used = r.iterations;
    wrist_seed(q8, q9, q10, p9, p10);
    r = wrist_newton(P, p9, p10);
    r.iterations += used;
    if (!r) return r;
  }
  // The root must lie on the working branch: inside the joint box, with a small margin.
  const double margin = deg2rad(10);
  const JointSpec &j9 = info_.joints[8], &j10 = info_.joints[9];
  if (!(p9 > j9.min - margin && p9 < j9.max + margin && p10 > j10.min - margin && p10 < j10.max + margin))
    return {KinStatus::OutOfLimits, r.iterations, p9 > j9.min - margin && p9 < j9.max + margin ? 9 : 8,
            "wrist solution is outside the joint limits"};
  phi9 = p9;
  phi10 = p10;
  return r;
}

// ---- the four maps ------------------------------------------------------------------------

KinResult UpsArm::direct(const Vec& q, Vec& phi, const Vec* seed) const {
  if (q.size() != 10) return {KinStatus::InvalidInput, 0, -1, "expected 10 actuator values"};
  if (!finite(q)) return {KinStatus::InvalidInput, 0, -1, "actuator value is not finite"};
  phi.resize(10);
  phi[0] = q[1];                             // Eq. 3
  phi[1] = std::atan((q[0] - q[1]) / g_.l1);  // Eq. 4
  KinResult r = slider_crank_direct(q[2], phi[2]);
  if (!r) return r;
  for (int i = 3; i < 8; ++i) phi[i] = q[i];  // Eq. 2
  const double* s9 = nullptr;
  const double* s10 = nullptr;
  if (seed && seed->size() == 10) s9 = &(*seed)[8], s10 = &(*seed)[9];
  return wrist_direct(q[7], q[8], q[9], s9, s10, phi[8], phi[9]);
}

KinResult UpsArm::indirect(const Vec& phi, Vec& q) const {
  if (phi.size() != 10) return {KinStatus::InvalidInput, 0, -1, "expected 10 joint values"};
  if (!finite(phi)) return {KinStatus::InvalidInput, 0, -1, "joint value is not finite"};
  if (!(std::abs(phi[1]) < kHalfPi)) return {KinStatus::Unreachable, 0, 1, "phi2 must lie within +-90 degrees"};
  q.resize(10);
  q[1] = phi[0];                             // Eq. 44
  q[0] = g_.l1 * std::tan(phi[1]) + q[1];    // Eq. 43
  KinResult r = slider_crank_indirect(phi[2], q[2]);
  if (!r) return r;
  for (int i = 3; i < 8; ++i) q[i] = phi[i];
  wrist_indirect(phi[7], phi[8], phi[9], q[8], q[9]);
  return {};
}

std::vector<Robot::ChainRow> UpsArm::chain() const {
  std::vector<ChainRow> rows;
  for (const auto& L : links_) rows.push_back({L.alpha, L.a, L.d, L.theta, L.prismatic});
  return rows;
}

namespace {
// A point carried through a product of rotations while the angles move at constant rates:
// value y, first and second time derivatives. For y = Rz(θ)·x with rate θ̇ (K = [e_z]×, which
// commutes with Rz): ẏ = θ̇ K y + Rz ẋ, ÿ = θ̇ K ẏ + θ̇ K (Rz ẋ) + Rz ẍ.
struct Moving {
  Eigen::Vector3d y, yd, ydd;
};
inline Eigen::Vector3d kz(const Eigen::Vector3d& v) { return {-v.y(), v.x(), 0.0}; }

/// One wrist link at the anchor (φ8, φ9, φ10 given by their cosines and sines), for both
/// enclosures: |h1|, |h6|, their gap, |h6 across z| (a bound of |∂y/∂φ10|), the moving hinge
/// y = M·h6 (Eqs. 12–13), the link D = h1 − y, its length, and the link's row of the wrist's
/// Jacobian, ∂len/∂(φ9, φ10) = −D·(y9, y10)/len. False when the link has no length or the
/// hinges are equally far from the centre (no bound of its second partials).
struct WristLink {
  double n6 = 0, gap = 0, r10 = 0, len = 0, w9 = 0, w10 = 0;
  Eigen::Vector3d y, D;
};
inline bool wrist_link(const Eigen::Vector3d& h1, const Eigen::Vector3d& h6, double c8, double s8, double c9, double s9,
                       double c10, double s10, WristLink& k) {
  k.n6 = h6.norm();
  k.gap = std::abs(h1.norm() - k.n6);
  if (!(k.gap > 0)) return false;
  k.r10 = std::hypot(h6.x(), h6.y());
  // M·h6 = Rz(φ8')·Rx90·Rz(φ9)·Rx90·Rz(φ10)·h6 and its partials in φ9 (K after Rz(φ9)) and
  // φ10 (K after Rz(φ10)), K = [e_z]×.
  const Eigen::Vector3d a = rz(c10, s10, h6), a10 = kz(a);
  const Eigen::Vector3d c = rz(c9, s9, rx90(a));
  k.y = rz(c8, s8, rx90(c));
  const Eigen::Vector3d y9 = rz(c8, s8, rx90(kz(c)));
  const Eigen::Vector3d y10 = rz(c8, s8, rx90(rz(c9, s9, rx90(a10))));
  k.D = h1 - k.y;
  k.len = k.D.norm();
  if (!(k.len > 0)) return false;
  k.w9 = -k.D.dot(y9) / k.len;
  k.w10 = -k.D.dot(y10) / k.len;
  return true;
}
inline Moving rz_moving(double c, double s, double rate, const Moving& x) {
  Moving o;
  o.y = rz(c, s, x.y);
  const Eigen::Vector3d rxd = rz(c, s, x.yd);
  o.yd = rate * kz(o.y) + rxd;
  o.ydd = rate * kz(o.yd) + rate * kz(rxd) + rz(c, s, x.ydd);
  return o;
}
inline Moving rx90_moving(const Moving& x) { return {rx90(x.y), rx90(x.yd), rx90(x.ydd)}; }
}  // namespace

KinResult UpsArm::direct_rates(const Vec& q, const Vec& phi, const Vec& qd, Matrix& J, Vec& a) const {
  if (q.size() != 10 || phi.size() != 10 || qd.size() != 10)
    return {KinStatus::InvalidInput, 0, -1, "expected 10 actuator and joint values"};
  J = Matrix::Zero(10, 10);
  a = Vec::Zero(10);
  // Shoulder (Eqs. 3–4): φ1 = q2, φ2 = atan(d / l1), d = q1 − q2.
  const double d = q[0] - q[1], dd = qd[0] - qd[1], den = g_.l1 * g_.l1 + d * d;
  J(0, 1) = 1;
  J(1, 0) = g_.l1 / den;
  J(1, 1) = -g_.l1 / den;
  a[1] = -2 * g_.l1 * d * dd * dd / (den * den);
  // Slider-crank (Eqs. 5–6): cos β = (|F|² + |P0|² − q3²) / (2|F||P0|), so
  // ∂φ3/∂q3 = q3 / (|F||P0| sin β) — the factor of Eq. 48 — and its derivative along q3.
  const double fp = f_len_ * p_len_;
  const double cb = (f_len_ * f_len_ + p_len_ * p_len_ - q[2] * q[2]) / (2 * fp);
  const double sb = std::sqrt(std::max(0.0, 1 - cb * cb));
  if (!(sb > 1e-12)) return {KinStatus::Singular, 0, 2, "the slider-crank is at a dead centre"};
  const double j3 = q[2] / (fp * sb);
  J(2, 2) = j3;
  a[2] = (1 - q[2] * cb * j3 / sb) / (fp * sb) * qd[2] * qd[2];
  for (int i = 3; i < 8; ++i) J(i, i) = 1;   // Eq. 2
  // Wrist: (q9, q10) = G(φ8, φ9, φ10) in closed form (Eqs. 12–16), q8 = φ8. B = ∂(q8, q9,
  // q10)/∂(φ8, φ9, φ10) from the derivatives of the hinge points, J_w = B⁻¹; and
  // J̇q̇ = −B⁻¹·(φ̇ᵀ ∇²G φ̇), the second derivative of G along φ̇ = J_w q̇.
  const double c8 = std::sin(phi[7]), s8 = -std::cos(phi[7]);
  const double c9 = std::cos(phi[8]), s9 = std::sin(phi[8]), c10 = std::cos(phi[9]), s10 = std::sin(phi[9]);
  auto place = [&](const Eigen::Vector3d& p, const double* rate) {
    Moving m{p, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
    m = rz_moving(c10, s10, rate[2], m);
    m = rx90_moving(m);
    m = rz_moving(c9, s9, rate[1], m);
    m = rx90_moving(m);
    return rz_moving(c8, s8, rate[0], m);
  };
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
  B(0, 0) = 1;
  const Eigen::Vector3d* hinge1[2] = {&g_.r1, &g_.l1w};
  const Eigen::Vector3d* hinge6[2] = {&g_.r6, &g_.l6};
  for (int k = 0; k < 3; ++k) {
    double rate[3] = {0, 0, 0};
    rate[k] = 1;
    for (int l = 0; l < 2; ++l) {
      const Moving P = place(*hinge6[l], rate);
      const Eigen::Vector3d D = *hinge1[l] - P.y;
      B(1 + l, k) = -D.dot(P.yd) / D.norm();
    }
  }
  const double detB = B.determinant();
  if (!(std::abs(detB) > 1e-12)) return {KinStatus::Singular, 0, 8, "the wrist's link lengths do not determine its joints"};
  const Eigen::Matrix3d Jw = B.inverse();
  J.block<3, 3>(7, 7) = Jw;
  const Eigen::Vector3d phid_w = Jw * Eigen::Vector3d(qd[7], qd[8], qd[9]);
  const double rate[3] = {phid_w[0], phid_w[1], phid_w[2]};
  Eigen::Vector3d s2(0, 0, 0);
  for (int l = 0; l < 2; ++l) {
    const Moving P = place(*hinge6[l], rate);
    const Eigen::Vector3d D = *hinge1[l] - P.y;
    const double len = D.norm(), lend = -D.dot(P.yd) / len;
    s2[1 + l] = (P.yd.squaredNorm() - D.dot(P.ydd) - lend * lend) / len;
  }
  a.segment<3>(7) = -Jw * s2;
  return {};
}

Pose UpsArm::forward(const Vec& phi) const {
  return chain_forward(links_.data(), 10, phi, info_.base, info_.tool, !info_.tool.linear().isIdentity(0));
}

// The drawing: the chain's frames, and the rods whose lengths are the actuators q3, q9, q10.
// Joint 3's screw runs from the pivot F, fixed in the 3b frame (frame 3 before its rotation
// φ3), to the pin P on body 3 (P0 in frame 3; Eqs. 45–46). The wrist's links run from R1, L1
// on body 7, given in the 8b frame (frame 8 = 8b · Rz(φ8 − 90°), Eq. 14), to R6, L6 on body
// 10, given in frame 10 (Eqs. 12–16).
Skeleton UpsArm::skeleton(const Vec& phi) const {
  Skeleton s;
  chain_skeleton(links_.data(), 10, phi, info_.base, info_.tool, s, !info_.tool.linear().isIdentity(0));
  const Pose& F3 = s.frames[3];
  const Pose& F8 = s.frames[8];
  const Pose& F10 = s.frames[10];
  const Eigen::Matrix3d undo3 = Eigen::AngleAxisd(-phi[2], Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3d to8b = Eigen::AngleAxisd(kHalfPi - phi[7], Eigen::Vector3d::UnitZ()).toRotationMatrix();
  auto in = [](const Pose& F, const Eigen::Matrix3d& R, const Eigen::Vector3d& v) {
    return Eigen::Vector3d(F.translation() + F.linear() * (R * v));
  };
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  s.rods.push_back({"q3", in(F3, undo3, {g_.f.x(), g_.f.y(), 0}), in(F3, I, {g_.p0.x(), g_.p0.y(), 0})});
  s.rods.push_back({"q9", in(F8, to8b, g_.r1), in(F10, I, g_.r6)});
  s.rods.push_back({"q10", in(F8, to8b, g_.l1w), in(F10, I, g_.l6)});
  return s;
}

void UpsArm::jacobian(const Vec& phi, Jacobian& J) const {
  chain_jacobian(links_.data(), 10, phi, info_.base, info_.tool, J);
}

KinResult UpsArm::inverse(const Pose& T, const InverseOptions& opt, Vec& phi) const {
  if (!T.matrix().allFinite()) return {KinStatus::InvalidInput, 0, -1, "pose is not finite"};
  if (opt.data && &opt.data->robot() != this)
    return {KinStatus::InvalidInput, 0, -1, "the Data was made for another robot"};
  const JointSpec* J = info_.joints.data();
  Pose Tb = info_.base.inverse(Eigen::Isometry) * T * info_.tool.inverse(Eigen::Isometry);  // Eq. 25
  Eigen::Vector3d P = Tb.translation();
  Vec out(10);
  // The point of frame 7 that Eqs. 27–36 place at P: the wrist centre, or with a given wrist
  // the TCP (r = P_10^7 + R_10^7·t, P the TCP in the base frame).
  Eigen::Vector3d r(g_.a7, 0.0, g_.d8);
  if (opt.wrist) {
    const Eigen::Vector3d& w = *opt.wrist;
    if (!w.allFinite()) return {KinStatus::InvalidInput, 0, 7, "the given wrist joints are not finite"};
    Eigen::Matrix3d Rw = Eigen::Matrix3d::Identity();
    Eigen::Vector3d pw = Eigen::Vector3d::Zero();
    for (int i = 7; i < 10; ++i) apply_link(links_[i], w[i - 7], Rw, pw);
    r = pw + Rw * info_.tool.translation();
    P = (info_.base.inverse(Eigen::Isometry) * T).translation();
    for (int i = 7; i < 10; ++i) out[i] = w[i - 7];
  }
  double phi7 = opt.loading == LoadingMode::Front ? 0.0 : kPi;
  double c7 = opt.loading == LoadingMode::Front ? 1.0 : -1.0, s7 = 0.0;
  if (opt.phi7) {
    phi7 = *opt.phi7;
    c7 = std::cos(phi7);
    s7 = std::sin(phi7);
    if (!std::isfinite(phi7) || (c7 < 0) != (opt.loading == LoadingMode::Top))
      return {KinStatus::InvalidInput, 0, 6, "phi7 disagrees with the loading mode"};
  }
  out[6] = phi7;
  const double ay = r.x() * s7 + r.y() * c7;   // a7·s7 for the wrist centre
  const double ax = r.x() * c7 - r.y() * s7;   // a7·c7 for the wrist centre

  // Joints 1 and 2 (Eqs. 31–34).
  double phi1;
  if (opt.path) {
    const auto& c = *opt.path;
    double dz = c.pz_end - c.pz_begin;
    phi1 = std::abs(dz) > 1e-12 ? c.phi1_begin + (c.phi1_end - c.phi1_begin) / dz * (P.z() - c.pz_begin)  // Eq. 33
                                : c.phi1_begin;
  } else {
    phi1 = std::clamp(P.z() - ay, J[0].min, J[0].max);  // Eq. 31 (s7 = 0 and r_y = 0 in the paper)
  }
  double h = P.z() - phi1;
  double rho2 = std::hypot(P.x(), h);
  double phi2;
  if (!opt.path && std::abs(h - ay) < 1e-12) {
    phi2 = 0.0;  // joint 2 locked (Eq. 32)
  } else {
    if (!(rho2 > 1e-9)) return {KinStatus::Singular, 0, 1, "wrist centre on the joint 2 axis"};
    double sa = std::clamp(ay / rho2, -1.0, 1.0);
    phi2 = std::atan2(-h, P.x()) + std::asin(sa);  // Eq. 34
    if (phi2 > kHalfPi) phi2 -= kPi;
    if (phi2 < -kHalfPi) phi2 += kPi;
  }
  out[0] = phi1;
  out[1] = phi2;

  // Joint 3 and the telescope (Eqs. 35–37).
  double c2 = std::cos(phi2), s2 = std::sin(phi2);
  double k = P.x() * c2 - P.z() * s2 - g_.a2 + phi1 * s2;
  double rho = std::hypot(k, P.y());
  if (!(rho > std::abs(ax) + 1e-12))
    return {KinStatus::Unreachable, 0, 2, opt.wrist ? "TCP too close to the joint 3 axis" : "wrist centre too close to the joint 3 axis"};
  auto wrap = [](double a) {
    while (a > kPi) a -= 2 * kPi;
    while (a <= -kPi) a += 2 * kPi;
    return a;
  };
  double phi3 = wrap(std::atan2(P.y(), k) + std::acos(ax / rho));
  double S = std::sqrt(rho * rho - ax * ax) - r.z();  // Eq. 36
  if (opt.wrist) {
    // Eq. 35's other root, φ3 = atan2(P_y, k) − acos(a_x/ρ), has S = −√(ρ² − a_x²) − r_z: for
    // the wrist centre (r_z = d8 > 0) never a telescope length, but for a TCP behind the wrist
    // (r_z < 0) it can be one. Take the root nearer the seed's φ3 when both are lengths, the
    // first without a seed, the second when only it is one.
    const double phi3b = wrap(std::atan2(P.y(), k) - std::acos(ax / rho));
    const double Sb = -std::sqrt(rho * rho - ax * ax) - r.z();
    auto fits = [&](double s) { return s >= -1e-9 && s <= sum_tele_max_ + 1e-9; };
    bool second = fits(Sb) && !fits(S);
    if (fits(Sb) && fits(S) && opt.seed && opt.seed->size() == 10)
      second = std::abs(wrap(phi3b - (*opt.seed)[2])) < std::abs(wrap(phi3 - (*opt.seed)[2]));
    if (second) phi3 = phi3b, S = Sb;
  }
  out[2] = phi3;
  if (S < -1e-9 || S > sum_tele_max_ + 1e-9)
    return {KinStatus::OutOfLimits, 0, S < 0 ? 3 : 5,
            opt.wrist ? "telescope cannot reach the TCP with the given wrist" : "telescope cannot reach the wrist centre"};
  for (int i = 3; i < 6; ++i) out[i] = S * J[i].max / sum_tele_max_;  // Eq. 37

  // The wrist (Eqs. 38–42, R_10^7 derived from Table 1), unless it was given.
  if (opt.wrist) {
    phi = out;
    const int bad = joint_out_of_limits(out);
    if (bad >= 0) return {KinStatus::OutOfLimits, 0, bad, "joint limit"};
    if (opt.seed && opt.seed->size() == 10 && (std::cos((*opt.seed)[6]) < 0) != (opt.loading == LoadingMode::Top))
      return {KinStatus::ConfigurationChange, 0, 6, "solution is in another configuration than the seed"};
    return {};
  }
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int i = 0; i < 7; ++i) apply_link(links_[i], out[i], R, p);
  Eigen::Matrix3d R107 = R.transpose() * Tb.linear();
  double r13 = R107(0, 2), r23 = R107(1, 2), r31 = R107(2, 0), r32 = R107(2, 1), r33 = R107(2, 2);
  double s9 = std::hypot(r31, r32);
  if (s9 < 1e-6) return {KinStatus::Singular, 0, 8, "wrist singularity (phi9 = 0)"};
  out[8] = std::atan2(s9, -r33);
  out[7] = std::atan2(r23, r13);
  out[9] = std::atan2(-r32, r31);

  phi = out;
  int bad = joint_out_of_limits(out);
  if (bad >= 0) return {KinStatus::OutOfLimits, 0, bad, "joint limit"};
  if (opt.seed && opt.seed->size() == 10) {
    const Vec& sd = *opt.seed;
    bool seed_top = std::cos(sd[6]) < 0;
    if (seed_top != (opt.loading == LoadingMode::Top) || sd[8] <= 0)
      return {KinStatus::ConfigurationChange, 0, seed_top != (opt.loading == LoadingMode::Top) ? 6 : 8,
              "solution is in another configuration than the seed"};
  }
  return {};
}

// ---- description --------------------------------------------------------------------------

namespace {

Eigen::Vector2d vec2(const Fields& f, const char* key) {
  const toml::array& a = f.array(key);
  if (a.size() != 2) f.fail(key, "an array of 2 numbers", "an array of " + std::to_string(a.size()));
  Eigen::Vector2d v;
  for (int i = 0; i < 2; ++i) {
    const toml::node& e = *a.get(i);
    if (!(e.is_integer() || e.is_floating_point())) f.fail(key, "an array of 2 numbers", "an array holding " + describe(&e));
    v[i] = e.value<double>().value();
  }
  return v;
}

}  // namespace

std::unique_ptr<Robot> make_upsarm(RobotInfo info, const Fields& kin, const Robot* like) {
  if (info.actuators.size() != 10) kin.fail("type", "10 [[actuators]] for an upsarm", std::to_string(info.actuators.size()));
  if (info.joints.size() != 10) kin.fail("type", "10 [[joints]] for an upsarm", std::to_string(info.joints.size()));
  static constexpr int kAngles[] = {1, 2, 6, 7, 8, 9};
  for (int i = 0; i < 10; ++i) {
    bool angle = std::find(std::begin(kAngles), std::end(kAngles), i) != std::end(kAngles);
    if ((info.joints[i].unit == Unit::Degree) != angle)
      throw DescriptionError(kin.file() + ": joints[" + std::to_string(i + 1) + "].unit: expected \"" +
                             (angle ? "deg" : "in") + "\" for joint " + std::to_string(i + 1) + " of an upsarm, found \"" +
                             std::string(unit_name(info.joints[i].unit)) + "\"");
  }
  for (int i = 3; i < 6; ++i)
    if (!(info.joints[i].min >= 0 && info.joints[i].max > 0))
      throw DescriptionError(kin.file() + ": joints[" + std::to_string(i + 1) +
                             "].min: expected a telescope stage from 0 (Eq. 37), found " + std::to_string(info.joints[i].min));
  kin.only({"type", "l1", "a2", "a7", "d8", "slider_crank", "wrist"});
  UpsArmGeometry g;
  g.l1 = kin.number("l1");
  if (!(g.l1 > 0)) kin.fail("l1", "a positive distance", describe(kin.raw().get("l1")));
  g.a2 = kin.number("a2");
  g.a7 = kin.number("a7");
  g.d8 = kin.number("d8");
  Fields sc(kin.table("slider_crank"), kin.file(), kin.path("slider_crank"));
  sc.only({"f", "p0"});
  g.f = vec2(sc, "f");
  g.p0 = vec2(sc, "p0");
  if (!(g.f.norm() > 0)) sc.fail("f", "a point away from O3", "the origin");
  if (!(g.p0.norm() > 0)) sc.fail("p0", "a point away from O3", "the origin");
  Fields w(kin.table("wrist"), kin.file(), kin.path("wrist"));
  w.only({"r1", "l1", "r6", "l6", "lut"});
  g.r1 = w.vec3("r1");
  g.l1w = w.vec3("l1");
  g.r6 = w.vec3("r6");
  g.l6 = w.vec3("l6");
  if (w.has("lut")) {
    const toml::array& a = w.array("lut");
    if (a.size() != 3) w.fail("lut", "an array of 3 node counts", "an array of " + std::to_string(a.size()));
    for (int i = 0; i < 3; ++i) {
      const toml::node& e = *a.get(i);
      if (!e.is_integer() || e.as_integer()->get() < 2 || e.as_integer()->get() > 200)
        w.fail("lut", "3 node counts from 2 to 200", "an array holding " + describe(&e));
      g.lut[i] = static_cast<int>(e.as_integer()->get());
    }
  }
  return std::make_unique<UpsArm>(std::move(info), g, dynamic_cast<const UpsArm*>(like));
}

// ---- proven enclosures (DIRECT ENCLOSURE above) -----------------------------------------

// φ1..φ8 over a box [lo, hi] of actuator values (DIRECT ENCLOSURE above): identities, the
// atan of Eq. 4 at the box's corners, the slider-crank's monotone Eqs. 5–6 at its ends. Sizes
// plo and phi to 10; the wrist's entries are the caller's.
bool UpsArm::shoulder_enclosure(const Vec& lo, const Vec& hi, Vec& plo, Vec& phi) const {
  constexpr double w = 1e-13;   // libm's atan and acos, faithful to an ulp
  plo.resize(10);
  phi.resize(10);
  plo[0] = lo[1];
  phi[0] = hi[1];
  plo[1] = std::atan((lo[0] - hi[1]) / g_.l1) - w;
  phi[1] = std::atan((hi[0] - lo[1]) / g_.l1) + w;
  double a3 = 0, b3 = 0;
  if (!slider_crank_direct(lo[2], a3) || !slider_crank_direct(hi[2], b3) || !(lo[2] > 0)) return false;
  plo[2] = a3 - w;
  phi[2] = b3 + w;
  for (int i = 3; i < 8; ++i) plo[i] = lo[i], phi[i] = hi[i];
  return true;
}

bool UpsArm::direct_enclosure(const Vec& qa, const Vec& phia, const Vec& lo, const Vec& hi, Vec& plo,
                              Vec& phi) const {
  if (qa.size() != 10 || phia.size() != 10 || lo.size() != 10 || hi.size() != 10) return false;
  if (!qa.allFinite() || !phia.allFinite() || !lo.allFinite() || !hi.allFinite()) return false;
  for (int i = 0; i < 10; ++i)
    if (!(lo[i] <= qa[i] && qa[i] <= hi[i])) return false;
  if (!shoulder_enclosure(lo, hi, plo, phi)) return false;
  // The wrist: Newton–Kantorovich about x0 = (φ9, φ10) of the anchor, at φ8 = q8_a.
  const double p8 = phia[7], x9 = phia[8], x10 = phia[9];
  const double c8 = std::sin(p8), s8 = -std::cos(p8);
  const double c9 = std::cos(x9), s9 = std::sin(x9), c10 = std::cos(x10), s10 = std::sin(x10);
  const Eigen::Vector3d* hinge1[2] = {&g_.r1, &g_.l1w};
  const Eigen::Vector3d* hinge6[2] = {&g_.r6, &g_.l6};
  double W[2][2], H = 0, eW = 0, Fb = 0, len_at[2] = {0, 0}, n6_of[2] = {0, 0}, gap_of[2] = {0, 0},
         r10_of[2] = {0, 0};
  const double u8 = std::max(hi[7] - qa[7], qa[7] - lo[7]);
  for (int l = 0; l < 2; ++l) {
    WristLink k;
    if (!wrist_link(*hinge1[l], *hinge6[l], c8, s8, c9, s9, c10, s10, k)) return false;
    const double n6 = k.n6, gap = k.gap, r10 = k.r10, len = k.len;
    n6_of[l] = n6;
    gap_of[l] = gap;
    r10_of[l] = r10;   // |∂y/∂φ10| = |h6 across z|
    H = std::max(H, (n6 / gap + 1) * (n6 + r10));   // Σ_b |∂²g/∂φ8∂φ_b|: a row of F' moved by φ8
    eW = std::max(eW, 1e-12 * n6);
    W[l][0] = k.w9;
    W[l][1] = k.w10;
    len_at[l] = len;
    const double r = std::abs(len - qa[8 + l]) + 1e-13 * (1 + len);
    const double u = std::max(hi[8 + l] - qa[8 + l], qa[8 + l] - lo[8 + l]);
    Fb = std::max(Fb, r + n6 * u8 + u);
  }
  const double det = W[0][0] * W[1][1] - W[0][1] * W[1][0];
  const double dscale = std::abs(W[0][0] * W[1][1]) + std::abs(W[0][1] * W[1][0]);
  const double dlow = std::abs(det) - 8 * std::numeric_limits<double>::epsilon() * dscale;
  if (!(dlow > 0)) return false;
  const double beta0 =
      std::max(std::abs(W[1][1]) + std::abs(W[0][1]), std::abs(W[1][0]) + std::abs(W[0][0])) * (1 + 1e-12) / dlow;
  const double shrink = 1 - beta0 * (H * u8 + 2 * eW);
  if (!(shrink > 0)) return false;
  const double beta = beta0 / shrink;
  const double eta = beta * Fb;
  // γ over the ball of radius R = 2η about x0 (where the root lies, at φ8 within u8): there
  // the link lengths are at least g_low = len(x0) − |h6|·(u8 + 2R) (each partial at most |h6|).
  const double R = 2 * eta;
  double Hl = 0;
  for (int l = 0; l < 2; ++l) {
    const double low = std::max(gap_of[l], len_at[l] * (1 - 1e-12) - n6_of[l] * (u8 + 2 * R));
    const double n6 = n6_of[l], r10 = r10_of[l];
    // Σ over the 2 × 2 second partials in φ9, φ10 of |y_b||y_c|/g + |y_bc|, with |y_9|, |y_99|
    // ≤ |h6| and |y_10|, |y_9,10|, |y_10,10| ≤ r10: the row's Lipschitz constant in the ∞-norm.
    Hl = std::max(Hl, (n6 * n6 + 2 * n6 * r10 + r10 * r10) / low + n6 + 3 * r10);
  }
  const double gamma = Hl;
  if (!(beta * gamma * eta <= 0.5)) return false;
  const double r = 2 * eta * (1 + 1e-12) + 1e-9;
  plo[8] = x9 - r;
  phi[8] = x9 + r;
  plo[9] = x10 - r;
  phi[9] = x10 + r;
  return true;
}

bool UpsArm::direct_enclosure_line(const Vec& qa, const Vec& phia, const Vec& qb, Vec& plo, Vec& phi) const {
  if (qa.size() != 10 || phia.size() != 10 || qb.size() != 10) return false;
  if (!qa.allFinite() || !phia.allFinite() || !qb.allFinite()) return false;
  constexpr double w = 1e-13;   // libm's atan, faithful to an ulp; the samples' round-off off the line
  if (!shoulder_enclosure(qa.cwiseMin(qb), qa.cwiseMax(qb), plo, phi)) return false;
  // q1 − q2 is linear along the segment: φ2 lies between its values at the ends.
  const double da = std::atan((qa[0] - qa[1]) / g_.l1), db = std::atan((qb[0] - qb[1]) / g_.l1);
  plo[1] = std::min(da, db) - w;
  phi[1] = std::max(da, db) + w;
  // The wrist: Kantorovich on G_s(x) = Y·F_s(x), F_s(x) = G(φ8(s), x) − (q9(s), q10(s)), Y the
  // computed inverse of F'(x0) at the anchor (DIRECT ENCLOSURE ALONG A LINE, above).
  const double p8 = phia[7], x9 = phia[8], x10 = phia[9];
  const double c8 = std::sin(p8), s8 = -std::cos(p8);
  const double c9 = std::cos(x9), s9 = std::sin(x9), c10 = std::cos(x10), s10 = std::sin(x10);
  const Eigen::Vector3d* hinge1[2] = {&g_.r1, &g_.l1w};
  const Eigen::Vector3d* hinge6[2] = {&g_.r6, &g_.l6};
  const double d8 = qb[7] - qa[7], u8 = std::abs(d8);
  double W[2][2], g8[2], r0[2], len_at[2], n6_of[2], gap_of[2], r10_of[2], H = 0, H88 = 0, eW = 0, round = 0;
  for (int l = 0; l < 2; ++l) {
    WristLink k;
    if (!wrist_link(*hinge1[l], *hinge6[l], c8, s8, c9, s9, c10, s10, k)) return false;
    const double n6 = k.n6, gap = k.gap, r10 = k.r10, len = k.len;
    n6_of[l] = n6, gap_of[l] = gap, r10_of[l] = r10;
    H = std::max(H, (n6 / gap + 1) * (n6 + r10));
    H88 = std::max(H88, n6 * n6 / gap + n6);   // |∂²g/∂φ8²| ≤ |y_8|²/g + |y_88|, both ≤ |h6|
    eW = std::max(eW, 1e-12 * n6);
    W[l][0] = k.w9;
    W[l][1] = k.w10;
    g8[l] = -k.D.dot(kz(k.y)) / len;   // the outermost rotation is about z: ∂y/∂φ8 = K·y
    len_at[l] = len;
    r0[l] = len - qa[8 + l];
    round = std::max(round, 1e-13 * (1 + len) + 1e-12 * n6 * u8);
  }
  const double det = W[0][0] * W[1][1] - W[0][1] * W[1][0];
  if (!(std::abs(det) > 0) || !std::isfinite(det)) return false;
  const double Y[2][2] = {{W[1][1] / det, -W[0][1] / det}, {-W[1][0] / det, W[0][0] / det}};
  const double nY = std::max(std::abs(Y[0][0]) + std::abs(Y[0][1]), std::abs(Y[1][0]) + std::abs(Y[1][1]));
  // ‖Y·W̃ − I‖∞, computed (its round-off is a few ε; 1e-14 added).
  double E = 0;
  for (int i = 0; i < 2; ++i) {
    double row = 0;
    for (int j = 0; j < 2; ++j) row += std::abs(Y[i][0] * W[0][j] + Y[i][1] * W[1][j] - (i == j ? 1.0 : 0.0));
    E = std::max(E, row);
  }
  E += 1e-14 + nY * (H * u8 + 2 * eW);   // F' moved by φ8 along the segment, and W's round-off
  if (!(E < 1)) return false;
  const double beta = 1 / (1 - E);
  // ‖Y·F_s(x0)‖∞ ≤ ‖Y r0‖ + s‖Y(g8·d8 − d_w)‖ + ‖Y‖(H88·(s·d8)²/2 + round), largest at s = 1.
  const double dw[2] = {qb[8] - qa[8], qb[9] - qa[9]};
  double lin[2], res[2];
  for (int l = 0; l < 2; ++l) lin[l] = g8[l] * d8 - dw[l];
  double F = 0;
  for (int i = 0; i < 2; ++i) {
    res[i] = Y[i][0] * r0[0] + Y[i][1] * r0[1];
    F = std::max(F, std::abs(res[i]) + std::abs(Y[i][0] * lin[0] + Y[i][1] * lin[1]));
  }
  F = F * (1 + 1e-12) + nY * (H88 * d8 * d8 / 2 + round);
  const double eta = beta * F, R = 2 * eta;
  double Hl = 0;
  for (int l = 0; l < 2; ++l) {
    const double low = std::max(gap_of[l], len_at[l] * (1 - 1e-12) - n6_of[l] * (u8 + 2 * R));
    const double n6 = n6_of[l], r10 = r10_of[l];
    Hl = std::max(Hl, (n6 * n6 + 2 * n6 * r10 + r10 * r10) / low + n6 + 3 * r10);
  }
  const double gamma = nY * Hl;   // G' = Y·F': its Lipschitz constant in the ∞-norm
  if (!(beta * gamma * eta <= 0.5)) return false;
  const double r = 2 * eta * (1 + 1e-12) + 1e-9;
  plo[8] = x9 - r;
  phi[8] = x9 + r;
  plo[9] = x10 - r;
  phi[9] = x10 + r;
  return true;
}

namespace {

// A closed interval of doubles, for the certificate's boxes (widened by a relative 1e-15 at
// each product: far above the operations' round-off, far below the margins that matter).
struct Iv {
  double lo, hi;
};
inline Iv iv_mul(Iv a, Iv b) {
  const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
  const double lo = std::min(std::min(p[0], p[1]), std::min(p[2], p[3]));
  const double hi = std::max(std::max(p[0], p[1]), std::max(p[2], p[3]));
  return {lo - 1e-15 * std::abs(lo) - 1e-300, hi + 1e-15 * std::abs(hi) + 1e-300};
}
inline Iv iv_sub(Iv a, Iv b) {
  const double lo = a.lo - b.hi, hi = a.hi - b.lo;
  return {lo - 1e-15 * std::abs(lo), hi + 1e-15 * std::abs(hi)};
}
inline double iv_mag(Iv a) { return std::max(std::abs(a.lo), std::abs(a.hi)); }

struct CertKey {
  double v[18];
  bool operator==(const CertKey& o) const {
    for (int i = 0; i < 18; ++i)
      if (v[i] != o.v[i]) return false;
    return true;
  }
};

}  // namespace

constexpr double kTight = 2.0;   // a box is halved until its bound of ‖F'⁻¹‖ is within 2× of its centre's
const UpsArm::WristCertificate& UpsArm::wrist_certificate() const {
  std::call_once(cert_->once, [this] {
    CertKey key;
    const Eigen::Vector3d* h[4] = {&g_.r1, &g_.l1w, &g_.r6, &g_.l6};
    for (int i = 0; i < 4; ++i)
      for (int c = 0; c < 3; ++c) key.v[3 * i + c] = (*h[i])[c];
    const double m = kPi / 180;   // R's margin beyond the limits
    const auto& a8 = info_.actuators[7];
    const auto& js = info_.joints;
    key.v[12] = std::min(a8.min, js[7].min) - m;
    key.v[13] = std::max(a8.max, js[7].max) + m;
    key.v[14] = js[8].min - m;
    key.v[15] = js[8].max + m;
    key.v[16] = js[9].min - m;
    key.v[17] = js[9].max + m;
    static std::mutex mu;
    static std::vector<std::pair<CertKey, std::shared_ptr<const WristCertificate>>> cache;
    std::lock_guard<std::mutex> lock(mu);
    for (const auto& [k, c] : cache)
      if (k == key) {
        cert_->cert = c;
        return;
      }
    auto cert = std::make_shared<WristCertificate>();
    for (int k = 0; k < 3; ++k) cert->lo[k] = key.v[12 + 2 * k], cert->hi[k] = key.v[13 + 2 * k];
    cert->n6 = std::max(g_.r6.norm(), g_.l6.norm());
    const Eigen::Vector3d* hinge1[2] = {&g_.r1, &g_.l1w};
    const Eigen::Vector3d* hinge6[2] = {&g_.r6, &g_.l6};
    struct Box {
      double c[3], r[3];
      int depth;
      int root;
    };
    // F' at a box's centre and its entries' intervals over the box; false when no bound.
    auto entries = [&](const Box& b, Iv W[2][2], double Wc[2][2], Iv G8[2]) {
      const double c8 = std::sin(b.c[0]), s8 = -std::cos(b.c[0]);
      const double c9 = std::cos(b.c[1]), s9 = std::sin(b.c[1]), c10 = std::cos(b.c[2]), s10 = std::sin(b.c[2]);
      const double rs = b.r[0] + b.r[1] + b.r[2];
      for (int l = 0; l < 2; ++l) {
        WristLink k;
        if (!wrist_link(*hinge1[l], *hinge6[l], c8, s8, c9, s9, c10, s10, k)) return false;
        const double g = std::max(k.gap, k.len * (1 - 1e-12) - k.n6 * rs);
        if (!(g > 0)) return false;
        const double n6 = k.n6, r10 = k.r10;
        // Σ_a |∂²g/∂φ_j∂φ_a|·r_a for j = 9 (|y_9|, |y_9a| ≤ |h6| but |y_9,10| ≤ r10) and 10.
        const double d9 = (n6 * n6 / g + n6) * (b.r[0] + b.r[1]) + (n6 * r10 / g + r10) * b.r[2] + 1e-12 * n6;
        const double d10 = (r10 * n6 / g + r10) * (b.r[0] + b.r[1]) + (r10 * r10 / g + r10) * b.r[2] + 1e-12 * n6;
        Wc[l][0] = k.w9;
        Wc[l][1] = k.w10;
        W[l][0] = {k.w9 - d9, k.w9 + d9};
        W[l][1] = {k.w10 - d10, k.w10 + d10};
        // ∂q_l/∂φ8 (the outermost rotation is about z: ∂y/∂φ8 = K·y), moved over the box as
        // ∂q_l/∂φ9 is (|y_8|, |y_8a| ≤ |h6|, |y_8,10| ≤ r10).
        const double g8 = -k.D.dot(kz(k.y)) / k.len;
        G8[l] = {g8 - d9, g8 + d9};
      }
      return true;
    };
    std::vector<double> sum, diff, norm, tilt;
    auto certify = [&](const double M[2][2], double& beta, long& cells) {
      std::vector<Box> stack;
      const int n[3] = {std::max(1, static_cast<int>(std::ceil((cert->hi[0] - cert->lo[0]) / 0.1))),
                        std::max(1, static_cast<int>(std::ceil((cert->hi[1] - cert->lo[1]) / 0.1))),
                        std::max(1, static_cast<int>(std::ceil((cert->hi[2] - cert->lo[2]) / 0.1)))};
      const double w[3] = {(cert->hi[0] - cert->lo[0]) / n[0], (cert->hi[1] - cert->lo[1]) / n[1],
                           (cert->hi[2] - cert->lo[2]) / n[2]};
      for (int k = 0; k < 3; ++k) cert->n[k] = n[k], cert->w[k] = w[k];
      const int boxes = n[0] * n[1] * n[2];
      sum.assign(2 * boxes, 0.0);
      diff.assign(2 * boxes, 0.0);
      norm.assign(boxes, 0.0);
      tilt.assign(2 * boxes, 0.0);
      for (int i = 0; i < n[0]; ++i)
        for (int j = 0; j < n[1]; ++j)
          for (int k = 0; k < n[2]; ++k)
            stack.push_back({{cert->lo[0] + (i + 0.5) * w[0], cert->lo[1] + (j + 0.5) * w[1], cert->lo[2] + (k + 0.5) * w[2]},
                             {0.5 * w[0] * (1 + 1e-12), 0.5 * w[1] * (1 + 1e-12), 0.5 * w[2] * (1 + 1e-12)},
                             0,
                             (i * n[1] + j) * n[2] + k});
      beta = 0;
      cells = 0;
      const double detM = M[0][0] * M[1][1] - M[0][1] * M[1][0];
      while (!stack.empty()) {
        const Box b = stack.back();
        stack.pop_back();
        Iv W[2][2], G8[2];
        double Wc[2][2];
        bool ok = entries(b, W, Wc, G8);
        double bc = 0, bbox = 0, sdet = 0;
        if (ok) {
          // M·F' a P-matrix over the box: diagonal entries and det(M)·det F' positive.
          Iv P00 = iv_sub(iv_mul({M[0][0], M[0][0]}, W[0][0]), iv_mul({-M[0][1], -M[0][1]}, W[1][0]));
          Iv P11 = iv_sub(iv_mul({M[1][0], M[1][0]}, W[0][1]), iv_mul({-M[1][1], -M[1][1]}, W[1][1]));
          Iv det = iv_sub(iv_mul(W[0][0], W[1][1]), iv_mul(W[0][1], W[1][0]));
          sdet = detM > 0 ? det.lo : -det.hi;   // the least of sign(det M)·det F'
          ok = P00.lo > 0 && P11.lo > 0 && sdet > 0;
          if (ok) {
            const double dc = std::abs(Wc[0][0] * Wc[1][1] - Wc[0][1] * Wc[1][0]);
            bc = std::max(std::abs(Wc[1][1]) + std::abs(Wc[0][1]), std::abs(Wc[1][0]) + std::abs(Wc[0][0])) / dc;
            bbox = std::max(iv_mag(W[1][1]) + iv_mag(W[0][1]), iv_mag(W[1][0]) + iv_mag(W[0][0])) / sdet;
          }
        }
        if (ok && (bbox <= kTight * bc || b.depth >= 14)) {
          beta = std::max(beta, bbox);
          ++cells;
          // F'⁻¹ = adj F' / det F': its products with (1, 1) and (1, −1), over the box.
          const double s9 = iv_mag(iv_sub(W[1][1], W[0][1])) / sdet, s10 = iv_mag(iv_sub(W[0][0], W[1][0])) / sdet;
          const Iv a9{W[1][1].lo + W[0][1].lo, W[1][1].hi + W[0][1].hi}, a10{W[1][0].lo + W[0][0].lo, W[1][0].hi + W[0][0].hi};
          const double d9 = iv_mag(a9) * (1 + 1e-15) / sdet, d10 = iv_mag(a10) * (1 + 1e-15) / sdet;
          const int r = b.root;
          sum[2 * r] = std::max(sum[2 * r], s9 * (1 + 1e-12));
          sum[2 * r + 1] = std::max(sum[2 * r + 1], s10 * (1 + 1e-12));
          diff[2 * r] = std::max(diff[2 * r], d9 * (1 + 1e-12));
          diff[2 * r + 1] = std::max(diff[2 * r + 1], d10 * (1 + 1e-12));
          norm[r] = std::max(norm[r], bbox * (1 + 1e-12));
          const double t9 = iv_mag(iv_sub(iv_mul(W[1][1], G8[0]), iv_mul(W[0][1], G8[1]))) / sdet;
          const double t10 = iv_mag(iv_sub(iv_mul(W[0][0], G8[1]), iv_mul(W[1][0], G8[0]))) / sdet;
          tilt[2 * r] = std::max(tilt[2 * r], t9 * (1 + 1e-12));
          tilt[2 * r + 1] = std::max(tilt[2 * r + 1], t10 * (1 + 1e-12));
          continue;
        }
        // A wrist that needs far more boxes than the UPSarm's 12,000 is not certified (its
        // checks take the walk): loading a robot stays a matter of milliseconds.
        if (b.depth >= 14 || cells + static_cast<long>(stack.size()) > 60000) return false;
        int wide = 0;
        for (int d = 1; d < 3; ++d)
          if (b.r[d] > b.r[wide]) wide = d;
        Box lo = b, hi = b;
        lo.r[wide] = hi.r[wide] = 0.5 * b.r[wide] * (1 + 1e-12);
        lo.c[wide] = b.c[wide] - 0.5 * b.r[wide];
        hi.c[wide] = b.c[wide] + 0.5 * b.r[wide];
        lo.depth = hi.depth = b.depth + 1;
        stack.push_back(lo);
        stack.push_back(hi);
      }
      return beta > 0 && std::isfinite(beta);
    };
    // The candidates for M: the mirror-image links' difference and sum, and F'⁻¹ at R's centre.
    double cands[2][2][2] = {{{1, -1}, {-1, -1}}, {{0, 0}, {0, 0}}};
    {
      Box centre{{0.5 * (cert->lo[0] + cert->hi[0]), 0.5 * (cert->lo[1] + cert->hi[1]), 0.5 * (cert->lo[2] + cert->hi[2])},
                 {0, 0, 0},
                 0,
                 0};
      Iv W[2][2], G8[2];
      double Wc[2][2];
      if (entries(centre, W, Wc, G8)) {
        const double d = Wc[0][0] * Wc[1][1] - Wc[0][1] * Wc[1][0];
        if (std::abs(d) > 0) {
          cands[1][0][0] = Wc[1][1] / d, cands[1][0][1] = -Wc[0][1] / d;
          cands[1][1][0] = -Wc[1][0] / d, cands[1][1][1] = Wc[0][0] / d;
        }
      }
    }
    for (auto& M : cands) {
      double beta = 0;
      long cells = 0;
      if (certify(M, beta, cells)) {
        cert->ok = true;
        cert->beta = beta * (1 + 1e-12);
        cert->cells = cells;
        for (int i = 0; i < 2; ++i)
          for (int j = 0; j < 2; ++j) cert->M[i][j] = M[i][j];
        cert->sum = std::move(sum);
        cert->diff = std::move(diff);
        cert->norm = std::move(norm);
        cert->tilt = std::move(tilt);
        break;
      }
    }
    if (cache.size() >= 8) cache.erase(cache.begin());   // a handful of wrists per process, at most
    cache.emplace_back(key, cert);
    cert_->cert = std::move(cert);
  });
  return *cert_->cert;
}

bool UpsArm::direct_enclosure_between(const Vec& qa, const Vec& phia, const Vec& qb, const Vec& phib, Vec& plo,
                                      Vec& phi, Vec& tv) const {
  if (qa.size() != 10 || phia.size() != 10 || qb.size() != 10 || phib.size() != 10) return false;
  if (!qa.allFinite() || !phia.allFinite() || !qb.allFinite() || !phib.allFinite()) return false;
  const WristCertificate& c = wrist_certificate();
  if (!c.ok) return false;
  constexpr double w = 1e-13;   // libm's atan and acos, faithful to an ulp; the samples' round-off off the line
  plo.resize(10);
  phi.resize(10);
  tv.resize(10);
  for (int j = 0; j < 8; ++j) {   // monotone along the segment
    plo[j] = std::min(phia[j], phib[j]) - w;
    phi[j] = std::max(phia[j], phib[j]) + w;
    tv[j] = std::abs(phib[j] - phia[j]) + 2 * w;
  }
  // φ8 = q8 over the segment, and both ends' wrists, inside R.
  if (!(std::min(qa[7], qb[7]) > c.lo[0] && std::max(qa[7], qb[7]) < c.hi[0])) return false;
  for (int j = 8; j < 10; ++j)
    if (!(phia[j] > c.lo[j - 7] && phia[j] < c.hi[j - 7] && phib[j] > c.lo[j - 7] && phib[j] < c.hi[j - 7])) return false;
  // The wrist's rates from the table over a region E0 of (φ9, φ10) holding both ends, then
  // the enclosure E1 they give; E1 inside E0 proves the branch never leaves E0 (so the rates
  // held all along). Otherwise E0 grows to hold E1 and the rates are taken again.
  const double d8 = std::abs(qb[7] - qa[7]);
  const double sig = 0.5 * std::abs((qb[8] - qa[8]) + (qb[9] - qa[9]));
  const double del = 0.5 * std::abs((qb[8] - qa[8]) - (qb[9] - qa[9]));
  constexpr double newton = 2e-9 + 1e-12;   // direct()'s stopping error at the ends and at each sample
  auto index = [&](int d, double x) {
    const int i = static_cast<int>(std::floor((x - c.lo[d]) / c.w[d]));
    return std::clamp(i, 0, c.n[d] - 1);
  };
  const int i8a = index(0, std::min(qa[7], qb[7])), i8b = index(0, std::max(qa[7], qb[7]));
  double e0lo[2], e0hi[2];
  for (int j = 0; j < 2; ++j) {
    e0lo[j] = std::max(c.lo[j + 1], std::min(phia[8 + j], phib[8 + j]) - 0.02);
    e0hi[j] = std::min(c.hi[j + 1], std::max(phia[8 + j], phib[8 + j]) + 0.02);
  }
  for (int round = 0; round < 4; ++round) {
    double L[2] = {0, 0};
    const int i9a = index(1, e0lo[0]), i9b = index(1, e0hi[0]), i10a = index(2, e0lo[1]), i10b = index(2, e0hi[1]);
    for (int i8 = i8a; i8 <= i8b; ++i8)
      for (int i9 = i9a; i9 <= i9b; ++i9)
        for (int i10 = i10a; i10 <= i10b; ++i10) {
          const int r = (i8 * c.n[1] + i9) * c.n[2] + i10;
          for (int j = 0; j < 2; ++j)
            L[j] = std::max(L[j], sig * c.sum[2 * r + j] + del * c.diff[2 * r + j] + d8 * c.tilt[2 * r + j]);
        }
    bool inside = true;
    double e1lo[2], e1hi[2];
    for (int j = 0; j < 2; ++j) {
      const double Lj = L[j] * (1 + 1e-12) + 1e-12;
      const double a = phia[8 + j], b = phib[8 + j];
      if (!(std::abs(b - a) <= Lj + newton)) return false;   // the bound cannot connect these ends
      e1lo[j] = std::max(0.5 * (a + b - Lj), std::min(a, b) - Lj) - newton;
      e1hi[j] = std::min(0.5 * (a + b + Lj), std::max(a, b) + Lj) + newton;
      plo[8 + j] = e1lo[j];
      phi[8 + j] = e1hi[j];
      tv[8 + j] = Lj + newton;
      if (!(e1lo[j] > c.lo[j + 1] && e1hi[j] < c.hi[j + 1])) return false;   // the branch may leave R
      inside = inside && e1lo[j] > e0lo[j] && e1hi[j] < e0hi[j];
    }
    if (inside) return true;
    for (int j = 0; j < 2; ++j) {
      const double grow = 0.1 * (e1hi[j] - e1lo[j]) + 0.01;
      e0lo[j] = std::max(c.lo[j + 1], std::min(e0lo[j], e1lo[j] - grow));
      e0hi[j] = std::min(c.hi[j + 1], std::max(e0hi[j], e1hi[j] + grow));
    }
  }
  return false;
}

bool UpsArm::tcp_rate_bounds(const Vec& lo, const Vec& hi, Vec& r) const {
  if (lo.size() != 10 || hi.size() != 10) return false;
  chain_rate_bounds(links_.data(), 10, lo, hi, info_.tool, r);
  return true;
}

}  // namespace ups::kin::detail

// Internal: the UPSarm model (Cheng §2–3). See upsarm.cpp for the algorithms.
#pragma once

#include <array>
#include <memory>
#include <mutex>
#include <vector>

#include "chain.hpp"
#include "models.hpp"

namespace ups::kin::detail {

/// Geometry of the UPSarm, internal units (inches, radians).
struct UpsArmGeometry {
  double l1 = 48.0;                 // distance between the two shoulder slides (Eq. 4)
  double a2 = 0, a7 = 0, d8 = 0;    // Table 1
  // Slider-crank of joint 3 (Fig. 4): pivot F in the 3b frame, pin P0 in body 3.
  Eigen::Vector2d f{0, 0}, p0{0, 0};
  // Wrist (Fig. 5): hinge points R1, L1 on body 7 in the 8b frame (Eqs. 8–9); R6, L6 on
  // body 10 in frame 10 (Eqs. 10–11).
  Eigen::Vector3d r1{0, 0, 0}, l1w{0, 0, 0}, r6{0, 0, 0}, l6{0, 0, 0};
  std::array<int, 3> lut{9, 25, 25};   // look-up table nodes over (q8, q9, q10)
};

/// The two wrist equations (Eqs. 17–18) for given q8, q9, q10, as polynomials in
/// x = tan(φ9/2), y = tan(φ10/2) (Eqs. 19–21): c[k] multiplies
/// x²y², x²y, xy², x², y², xy, x, y, 1.
struct WristPolys {
  double a[9], b[9];
};

class UpsArm final : public Robot {
 public:
  /// Builds the model and its wrist look-up table. `like`: a robot whose table may be shared
  /// when its wrist (hinges, node counts, wrist actuator and joint limits) is the same —
  /// calibration rebuilds the robot at every evaluation with other shoulder constants.
  UpsArm(RobotInfo info, const UpsArmGeometry& g, const UpsArm* like = nullptr);

  KinResult direct(const Vec& q, Vec& phi, const Vec* seed = nullptr) const override;
  KinResult indirect(const Vec& phi, Vec& q) const override;
  Pose forward(const Vec& phi) const override;
  KinResult inverse(const Pose& T, const InverseOptions& opt, Vec& phi) const override;
  void jacobian(const Vec& phi, Jacobian& J) const override;
  Skeleton skeleton(const Vec& phi) const override;
  int loading_joint() const override { return 6; }
  int wrist_joint() const override { return 7; }
  std::vector<ChainRow> chain() const override;
  /// Closed forms: the shoulder (Eqs. 3–4), the slider-crank (∂φ3/∂q3 = q3 / (|F||P0| sin β),
  /// from Eqs. 5–6) and the wrist by implicit differentiation of Eqs. 12–16.
  KinResult direct_rates(const Vec& q, const Vec& phi, const Vec& qd, Matrix& J, Vec& jdot_qd) const override;
  /// Proven enclosures of the direct map over a box of actuator values (the law: DIRECT
  /// ENCLOSURE in upsarm.cpp): exact ranges of the monotone joints 1–8, a Newton–Kantorovich
  /// ball about the anchor for the wrist's φ9, φ10.
  bool direct_enclosure(const Vec& qa, const Vec& phia, const Vec& lo, const Vec& hi, Vec& phi_lo,
                        Vec& phi_hi) const override;
  /// Along a straight segment: φ2, φ3 between the ends' values, the wrist by Kantorovich with
  /// the motion's direction (DIRECT ENCLOSURE ALONG A LINE in upsarm.cpp).
  bool direct_enclosure_line(const Vec& qa, const Vec& phia, const Vec& qb, Vec& phi_lo, Vec& phi_hi) const override;
  bool tcp_rate_bounds(const Vec& lo, const Vec& hi, Vec& r) const override;
  /// Between two evaluated ends of a straight segment: joints 1–8 between the ends' values
  /// (monotone along it), the wrist by a bound of its rate over the certified region with
  /// both ends (DIRECT ENCLOSURE BETWEEN TWO ENDS in upsarm.cpp).
  bool direct_enclosure_between(const Vec& qa, const Vec& phia, const Vec& qb, const Vec& phib, Vec& phi_lo,
                                Vec& phi_hi, Vec& tv) const override;

  /// The wrist's certificate (DIRECT ENCLOSURE BETWEEN TWO ENDS in upsarm.cpp): over the
  /// region R (φ8 over its actuator's travel and joint limits, φ9 and φ10 over their joint
  /// limits, each widened by 1°), the wrist's Jacobian F' = ∂(q9, q10)/∂(φ9, φ10) is, after a
  /// fixed matrix M, a P-matrix (so that at each φ8 the map (φ9, φ10) → (q9, q10) is one to
  /// one on R), and ‖F'⁻¹‖∞ ≤ beta. Computed by the constructor (once per wrist geometry in
  /// the process: later robots with the same wrist take it from a cache).
  struct WristCertificate {
    bool ok = false;
    double beta = 0;        // rad/in
    double n6 = 0;          // the larger |h6| (in): |∂q_l/∂φ8| ≤ it
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};   // R over (φ8, φ9, φ10)
    double M[2][2] = {{0, 0}, {0, 0}};
    long cells = 0;
    /// The table of local bounds: R cut into n[0]·n[1]·n[2] boxes of width w (index (i8·n9 +
    /// i9)·n10 + i10), each with bounds over it of |(F'⁻¹·(1, 1))_j| (sum[2·box + j]: equal
    /// changes of the links), |(F'⁻¹·(1, −1))_j| (diff[...]: opposite changes) for j = φ9,
    /// φ10, |(F'⁻¹·∂F/∂φ8)_j| (tilt[...]: φ8's own turn), and of ‖F'⁻¹‖∞ (norm[box]).
    int n[3] = {0, 0, 0};
    double w[3] = {0, 0, 0};
    std::vector<double> sum, diff, norm, tilt;
  };
  const WristCertificate& wrist_certificate() const;

  const UpsArmGeometry& geometry() const { return g_; }

  // Pieces, public for tests and benchmarks (internal header).
  /// Eqs. 5–7: φ3 from q3. Fails when q3 is outside the mechanism's stroke.
  KinResult slider_crank_direct(double q3, double& phi3) const;
  /// Eqs. 45–46: q3 from φ3. Fails when β = β0 + φ3 is outside (0, π).
  KinResult slider_crank_indirect(double phi3, double& q3) const;
  /// Eqs. 12–16: (q9, q10) from (φ8, φ9, φ10), closed form.
  void wrist_indirect(double phi8, double phi9, double phi10, double& q9, double& q10) const;
  /// Eqs. 17–21: the two polynomials for known actuator values.
  WristPolys wrist_polys(double q8, double q9, double q10) const;
  /// Newton-Raphson on Eqs. 20–21 from (φ9, φ10); on success overwrites them.
  /// `rel_tol`: the residual, relative to the polynomials' largest coefficient, at which it
  /// stops (the look-up table, stored in floats, needs no more than 1e-8). `give_up_on_stall`:
  /// fail as soon as no damped step lowers the residual (the table's nodes with no solution:
  /// most of the box of link lengths is not reachable), instead of taking the step anyway.
  KinResult wrist_newton(const WristPolys& P, double& phi9, double& phi10, int max_iter = 30, double rel_tol = 1e-11,
                         bool give_up_on_stall = false) const;
  /// The cold-start seed from the 3-D look-up table (built by the constructor).
  void wrist_seed(double q8, double q9, double q10, double& phi9, double& phi10) const;
  /// Wrist direct kinematics: (φ9, φ10) from (q8, q9, q10); seeded or cold.
  KinResult wrist_direct(double q8, double q9, double q10, const double* seed9, const double* seed10,
                         double& phi9, double& phi10) const;
  /// Entries of the look-up table (pairs (φ9, φ10), NaN where the node is unreachable).
  const std::vector<float>& lut() const { return *lut_; }
  /// Whether this robot and `other` share one look-up table object.
  bool shares_lut_with(const UpsArm& other) const { return lut_ == other.lut_; }

 private:
  UpsArmGeometry g_;
  std::array<DhLink, 10> links_;
  double f_len_, p_len_, beta0_;      // |F|, |P0|, β0 (Eq. 7)
  double r1sq_, l1sq_, r6sq_, l6sq_;  // squared norms of the hinge vectors
  double sum_tele_max_;               // Σ φ_{i,max}, i = 4..6 (Eq. 37)

  // Look-up table over (q8, q9, q10): (φ9, φ10) as floats, NaN where unreachable. Built
  // once, by the constructor (build_lut), and never changed: the model is immutable, and
  // robots with the same wrist may share one table.
  std::shared_ptr<const std::vector<float>> build_lut() const;
  bool same_wrist(const UpsArm& other) const;
  std::shared_ptr<const std::vector<float>> lut_;
  bool shoulder_enclosure(const Vec& lo, const Vec& hi, Vec& plo, Vec& phi) const;
  struct CertificateSlot {
    std::once_flag once;
    std::shared_ptr<const WristCertificate> cert;
  };
  std::shared_ptr<CertificateSlot> cert_ = std::make_shared<CertificateSlot>();   // filled on first use
  double lut_lo_[3], lut_step_[3];
  int lut_n_[3];
};

}  // namespace ups::kin::detail

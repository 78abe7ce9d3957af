// Internal: the generic modified-D-H robot ([kinematics] type = "dh"). See dh_robot.cpp.
#pragma once

#include <memory>
#include <vector>

#include "chain.hpp"
#include "models.hpp"
#include "numeric_ik.hpp"

namespace ups::kin::detail {

class DhRobot final : public Robot {
 public:
  DhRobot(RobotInfo info, std::vector<DhLink> links, std::vector<double> scale, std::vector<double> offset,
          IkSettings ik);
  ~DhRobot() override;

  KinResult direct(const Vec& q, Vec& phi, const Vec* seed = nullptr) const override;
  KinResult indirect(const Vec& phi, Vec& q) const override;
  Pose forward(const Vec& phi) const override;
  KinResult inverse(const Pose& T, const InverseOptions& opt, Vec& phi) const override;
  void jacobian(const Vec& phi, Jacobian& J) const override;
  Skeleton skeleton(const Vec& phi) const override;
  std::vector<ChainRow> chain() const override;
  /// q = scale·φ + offset: J = diag(1/scale), J̇q̇ = 0.
  KinResult direct_rates(const Vec& q, const Vec& phi, const Vec& qd, Matrix& J, Vec& jdot_qd) const override;
  /// φ = (q − offset)/scale is affine per axis: the enclosure of a box is the box's image.
  bool direct_enclosure(const Vec& qa, const Vec& phia, const Vec& lo, const Vec& hi, Vec& phi_lo,
                        Vec& phi_hi) const override;
  bool tcp_rate_bounds(const Vec& lo, const Vec& hi, Vec& r) const override;

  const std::vector<DhLink>& links() const { return links_; }
  const NumericIk& ik() const { return *ik_; }
  /// The same robot with other [kinematics.ik] settings (a new, independent model).
  std::unique_ptr<DhRobot> with_settings(const IkSettings& ik) const;

 protected:
  std::unique_ptr<Workspace> make_workspace() const override { return ik_->make_workspace(); }

 private:
  std::vector<DhLink> links_;
  std::vector<double> scale_, offset_;
  std::unique_ptr<NumericIk> ik_;
};

}  // namespace ups::kin::detail

// Numeric inverse kinematics (placeholder: damped Newton only; the race comes next).
#include "numeric_ik.hpp"

#include <chrono>
#include <mutex>
#include <random>

#include "chain.hpp"

namespace ups::kin::detail {

struct NumericIk::Impl {
  std::mutex m;
};

NumericIk::NumericIk(const Robot& robot, IkSettings s) : robot_(robot), s_(s), impl_(std::make_unique<Impl>()) {}
NumericIk::~NumericIk() = default;
void NumericIk::set_settings(const IkSettings& s) {
  std::lock_guard<std::mutex> lock(impl_->m);
  s_ = s;
}

KinResult NumericIk::solve(const Pose& T, const Vec* seed, Vec& phi) {
  std::lock_guard<std::mutex> lock(impl_->m);
  const int n = robot_.num_joints();
  const auto& J = robot_.info().joints;
  Vec q(n);
  if (seed && seed->size() == n) q = *seed;
  else for (int i = 0; i < n; ++i) q[i] = 0.5 * (J[i].min + J[i].max);
  Jacobian Jm;
  int it = 0;
  for (; it < 200; ++it) {
    robot_.jacobian(q, Jm);
    Pose F = robot_.forward(q);
    auto e = pose_error(T, F);
    if (e.head<3>().norm() < s_.position_tolerance && e.tail<3>().norm() < s_.orientation_tolerance) {
      phi = q;
      return {KinStatus::Ok, it, -1, {}};
    }
    Eigen::Matrix<double, 6, 6> A = Jm * Jm.transpose();
    A.diagonal().array() += 1e-8;
    Eigen::Matrix<double, 6, 1> y = A.ldlt().solve(e);
    Vec dq = Jm.transpose() * y;
    q += dq;
    for (int i = 0; i < n; ++i) q[i] = std::clamp(q[i], J[i].min, J[i].max);
  }
  return {KinStatus::NoConvergence, it, -1, "numeric inverse did not converge"};
}

}  // namespace ups::kin::detail

// Shared helpers of the kinematics tests.
#pragma once

#include <random>
#include <string>

#include "ups/kinematics.hpp"
#include "upsarm.hpp"

namespace kt {

using namespace ups::kin;

inline std::string robot_path(const char* name) { return std::string(UPS_SOURCE_DIR) + "/examples/robots/" + name; }

inline const detail::UpsArm& arm() {
  static std::unique_ptr<Robot> r = default_robot();
  return dynamic_cast<const detail::UpsArm&>(*r);
}

inline Vec vec(std::initializer_list<double> v) {
  Vec out(static_cast<int>(v.size()));
  int i = 0;
  for (double x : v) out[i++] = x;
  return out;
}

/// Values in the robot file's units (in, deg) → internal.
inline Vec joints_ext(const Robot& r, std::initializer_list<double> v) {
  Vec out = vec(v);
  for (int i = 0; i < out.size(); ++i) out[i] = to_internal(r.info().joints[i].unit, out[i]);
  return out;
}
inline Vec actuators_ext(const Robot& r, std::initializer_list<double> v) {
  Vec out = vec(v);
  for (int i = 0; i < out.size(); ++i) out[i] = to_internal(r.info().actuators[i].unit, out[i]);
  return out;
}

inline Pose trans(double a, double b, double c, double x, double y, double z) {
  Pose T = Pose::Identity();
  T.linear() = rxyz(deg2rad(a), deg2rad(b), deg2rad(c));
  T.translation() << x, y, z;
  return T;
}

inline double pose_distance(const Pose& A, const Pose& B) { return (A.matrix() - B.matrix()).cwiseAbs().maxCoeff(); }

/// A random joint vector within the limits (margin as a fraction of each range).
inline Vec random_joints(const Robot& r, std::mt19937_64& rng, double margin = 0.0) {
  Vec q(r.num_joints());
  for (int i = 0; i < r.num_joints(); ++i) {
    const auto& j = r.info().joints[i];
    double m = margin * (j.max - j.min);
    q[i] = std::uniform_real_distribution<double>(j.min + m, j.max - m)(rng);
  }
  return q;
}

/// A random UPSarm configuration that obeys the paper's redundancy rules (what the inverse
/// returns): φ7 ∈ {0, π}, joint 2 locked, telescope shared by Eq. 37.
inline Vec random_rule_joints(const Robot& r, std::mt19937_64& rng, bool top = false) {
  Vec p = random_joints(r, rng, 0.01);
  p[1] = 0;
  p[6] = top ? kPi : 0.0;
  double sum = r.info().joints[3].max + r.info().joints[4].max + r.info().joints[5].max;
  double S = std::uniform_real_distribution<double>(0.5, sum - 0.5)(rng);
  for (int i = 3; i < 6; ++i) p[i] = S * r.info().joints[i].max / sum;
  return p;
}

}  // namespace kt

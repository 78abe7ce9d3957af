// A test robot with closed-form everything: three slides and three rotary axes, the pose is
// trans(rxyz(a, b, c), vect(x, y, z)). Actuators are the joints. Used to test the planner
// independently of the UPSarm's kinematics.
#pragma once

#include <cmath>

#include "ups/kinematics.hpp"

namespace ups::test {

inline kin::RobotInfo gantry_info() {
  kin::RobotInfo info;
  info.name = "gantry";
  info.source = "<test>";
  const char* names[] = {"x", "y", "z", "a", "b", "c"};
  for (int i = 0; i < 6; ++i) {
    kin::ActuatorSpec a;
    a.name = names[i];
    a.unit = i < 3 ? kin::Unit::Inch : kin::Unit::Degree;
    a.min = i < 3 ? -100 : kin::deg2rad(-170);
    a.max = i < 3 ? 100 : kin::deg2rad(170);
    a.vmax = i < 3 ? 20 : kin::deg2rad(90);
    a.amax = a.dmax = i < 3 ? 40 : kin::deg2rad(180);
    a.home = 0;
    info.actuators.push_back(a);
    info.joints.push_back({a.name, a.unit, a.min, a.max});
  }
  return info;
}

class GantryRobot : public kin::Robot {
 public:
  GantryRobot() : kin::Robot(gantry_info()) {}
  explicit GantryRobot(kin::RobotInfo info) : kin::Robot(std::move(info)) {}
  kin::KinResult direct(const kin::Vec& q, kin::Vec& phi, const kin::Vec* = nullptr) const override {
    phi = q;
    return {};
  }
  kin::KinResult indirect(const kin::Vec& phi, kin::Vec& q) const override {
    q = phi;
    return {};
  }
  kin::Pose forward(const kin::Vec& phi) const override {
    kin::Pose T = kin::Pose::Identity();
    T.linear() = kin::rxyz(phi[3], phi[4], phi[5]);
    T.translation() = phi.head<3>();
    return T;
  }
  kin::KinResult inverse(const kin::Pose& T, const kin::InverseOptions& opt, kin::Vec& phi) const override {
    phi.resize(6);
    phi.head<3>() = T.translation();
    Eigen::Vector3d r = kin::to_rxyz(T.linear());
    for (int i = 0; i < 3; ++i) {
      double v = r[i];
      if (opt.seed) {   // the branch nearest the seed (angles modulo 2π)
        const double s = (*opt.seed)[3 + i];
        v += 2 * kin::kPi * std::round((s - v) / (2 * kin::kPi));
      }
      phi[3 + i] = v;
    }
    return {};
  }
  void jacobian(const kin::Vec& phi, kin::Jacobian& J) const override {
    J.setZero(6, 6);
    const double h = 1e-7;
    for (int j = 0; j < 6; ++j) {
      kin::Vec p = phi, m = phi;
      p[j] += h;
      m[j] -= h;
      J.block<3, 1>(0, j) = (forward(p).translation() - forward(m).translation()) / (2 * h);
    }
  }
};

}  // namespace ups::test

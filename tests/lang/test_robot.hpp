// A small robot for the language's tests: the UPSarm's ten actuators and joints (same names,
// units and limits as examples/robots/upsarm.toml) with simple, exactly invertible maps, so
// the tests do not depend on the kinematics room's fitted constants.
//
//   direct:   φ = q, except φ2 = (q1 − q2)·1°/in, φ3 = (q3 − 4.6)·90°/68.7 in (so `move #3 90`
//             is `move @3 73.3`, as in the paper), φ9,10 = 90° + (q9,10 − 9.8)·10°/in
//   forward:  R = rxyz(φ8 − 90°, φ9 − 90°, φ10 − 90°), p = (50 + φ4 + φ5 + φ6, 2 in/°·φ2, φ1)
//   inverse:  φ4 = φ5 = 0, φ3 from the seed, φ7 = 0 (front) or 180° (top); Unreachable when
//             the telescope φ6 or another joint would leave its limits.
#pragma once

#include <cmath>

#include "ups/kinematics.hpp"

namespace ups::lang::test {

inline kin::RobotInfo test_robot_info() {
  using kin::Unit;
  kin::RobotInfo info;
  info.name = "test-arm";
  info.source = "<test robot>";
  struct A {
    const char* name;
    Unit u;
    double min, max, home;
  };
  const A acts[] = {{"q1", Unit::Inch, -5, 90, 0},   {"q2", Unit::Inch, -5, 90, 0},     {"q3", Unit::Inch, 4, 80, 4.6},
                    {"q4", Unit::Inch, 0, 30, 0},    {"q5", Unit::Inch, 0, 30, 0},      {"q6", Unit::Inch, 0, 40, 0},
                    {"q7", Unit::Degree, -10, 190, 0}, {"q8", Unit::Degree, 45, 135, 90}, {"q9", Unit::Inch, 6, 14, 9.8},
                    {"q10", Unit::Inch, 6, 14, 9.8}};
  for (const auto& a : acts) {
    kin::ActuatorSpec s;
    s.name = a.name;
    s.unit = a.u;
    s.min = kin::to_internal(a.u, a.min);
    s.max = kin::to_internal(a.u, a.max);
    s.home = kin::to_internal(a.u, a.home);
    s.vmax = s.amax = s.dmax = 1;
    info.actuators.push_back(s);
  }
  const A joints[] = {{"phi1", Unit::Inch, -5, 90, 0},     {"phi2", Unit::Degree, -30, 30, 0},
                      {"phi3", Unit::Degree, -10, 135, 0}, {"phi4", Unit::Inch, 0, 30, 0},
                      {"phi5", Unit::Inch, 0, 30, 0},      {"phi6", Unit::Inch, 0, 40, 0},
                      {"phi7", Unit::Degree, -10, 190, 0}, {"phi8", Unit::Degree, 45, 135, 0},
                      {"phi9", Unit::Degree, 30, 150, 0},  {"phi10", Unit::Degree, 30, 150, 0}};
  for (const auto& j : joints) {
    kin::JointSpec s;
    s.name = j.name;
    s.unit = j.u;
    s.min = kin::to_internal(j.u, j.min);
    s.max = kin::to_internal(j.u, j.max);
    info.joints.push_back(s);
  }
  return info;
}

class TestRobot final : public kin::Robot {
 public:
  TestRobot() : Robot(test_robot_info()) {}
  static constexpr double k3 = kin::kPi / 2 / 68.7;      // rad per inch of q3
  static constexpr double kw = kin::kPi / 18;            // 10 deg per inch of q9, q10
  static constexpr double k2 = kin::kPi / 180;           // 1 deg per inch of q1 - q2

  kin::KinResult direct(const kin::Vec& q, kin::Vec& phi, const kin::Vec* = nullptr) const override {
    if (q.size() != 10) return {kin::KinStatus::InvalidInput, 0, -1, "wrong size"};
    phi = q;
    phi[1] = (q[0] - q[1]) * k2;
    phi[0] = q[1];
    phi[2] = (q[2] - 4.6) * k3;
    phi[8] = kin::kPi / 2 + (q[8] - 9.8) * kw;
    phi[9] = kin::kPi / 2 + (q[9] - 9.8) * kw;
    return {};
  }
  kin::KinResult indirect(const kin::Vec& phi, kin::Vec& q) const override {
    if (phi.size() != 10) return {kin::KinStatus::InvalidInput, 0, -1, "wrong size"};
    q = phi;
    q[1] = phi[0];
    q[0] = phi[0] + phi[1] / k2;
    q[2] = 4.6 + phi[2] / k3;
    q[8] = 9.8 + (phi[8] - kin::kPi / 2) / kw;
    q[9] = 9.8 + (phi[9] - kin::kPi / 2) / kw;
    return {};
  }
  kin::Pose forward(const kin::Vec& phi) const override {
    kin::Pose T = kin::Pose::Identity();
    T.linear() = kin::rxyz(phi[7] - kin::kPi / 2, phi[8] - kin::kPi / 2, phi[9] - kin::kPi / 2);
    T.translation() = Eigen::Vector3d(50 + phi[3] + phi[4] + phi[5], 2 * kin::rad2deg(phi[1]), phi[0]);
    return T;
  }
  kin::KinResult inverse(const kin::Pose& T, const kin::InverseOptions& opt, kin::Vec& phi) const override {
    const Eigen::Vector3d a = kin::to_rxyz(T.linear());
    const Eigen::Vector3d p = T.translation();
    phi.setZero(10);
    phi[0] = p.z();
    phi[1] = kin::deg2rad(p.y() / 2);
    phi[2] = opt.seed && opt.seed->size() == 10 ? (*opt.seed)[2] : 0.0;
    phi[5] = p.x() - 50;
    phi[6] = opt.loading == kin::LoadingMode::Top ? kin::kPi : 0.0;
    phi[7] = a[0] + kin::kPi / 2;
    phi[8] = a[1] + kin::kPi / 2;
    phi[9] = a[2] + kin::kPi / 2;
    const int bad = joint_out_of_limits(phi);
    if (bad >= 0) return {kin::KinStatus::Unreachable, 0, bad, "beyond the reach of the test arm"};
    return {};
  }
  void jacobian(const kin::Vec&, kin::Jacobian& J) const override { J.setZero(6, 10); }
};

}  // namespace ups::lang::test

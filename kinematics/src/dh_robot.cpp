// A generic serial robot from a description file ([kinematics] type = "dh"): any number of
// prismatic or revolute joints in modified D-H (Craig; Cheng Eq. 1), one actuator per joint.
//
// DIRECT / INDIRECT: actuator = joint, optionally through a per-axis linear map
//   q_i = scale_i · φ_i + offset_i  (both from the link's table; identity by default).
// FORWARD: T = T_b^w · Π T_{i-1}^i(φ_i) · T_t^n (chain.hpp, Eq. 1).
// INVERSE: numeric, see numeric_ik.cpp (Levenberg-Marquardt Newton with joint limits raced
//   against NLopt SLSQP, TRAC-IK style); the solver walks this robot's links directly.
#include <cmath>

#include "chain.hpp"
#include "dh_robot.hpp"

namespace ups::kin::detail {

DhRobot::DhRobot(RobotInfo info, std::vector<DhLink> links, std::vector<double> scale, std::vector<double> offset,
                 IkSettings ik)
    : Robot(std::move(info)), links_(std::move(links)), scale_(std::move(scale)), offset_(std::move(offset)) {
  for (auto& L : links_) L.prepare();
  ik_ = std::make_unique<NumericIk>(*this, ik, links_.data());
}

DhRobot::~DhRobot() = default;

KinResult DhRobot::direct(const Vec& q, Vec& phi, const Vec*) const {
  const int n = num_joints();
  if (q.size() != n) return {KinStatus::InvalidInput, 0, -1, "wrong number of actuator values"};
  if (!q.allFinite()) return {KinStatus::InvalidInput, 0, -1, "actuator value is not finite"};
  phi.resize(n);
  for (int i = 0; i < n; ++i) phi[i] = (q[i] - offset_[i]) / scale_[i];
  return {};
}

KinResult DhRobot::indirect(const Vec& phi, Vec& q) const {
  const int n = num_joints();
  if (phi.size() != n) return {KinStatus::InvalidInput, 0, -1, "wrong number of joint values"};
  if (!phi.allFinite()) return {KinStatus::InvalidInput, 0, -1, "joint value is not finite"};
  q.resize(n);
  for (int i = 0; i < n; ++i) q[i] = scale_[i] * phi[i] + offset_[i];
  return {};
}

Pose DhRobot::forward(const Vec& phi) const {
  return chain_forward(links_.data(), num_joints(), phi, info_.base, info_.tool);
}

void DhRobot::jacobian(const Vec& phi, Jacobian& J) const {
  chain_jacobian(links_.data(), num_joints(), phi, info_.base, info_.tool, J);
}

KinResult DhRobot::inverse(const Pose& T, const InverseOptions& opt, Vec& phi) const {
  if (!T.matrix().allFinite()) return {KinStatus::InvalidInput, 0, -1, "pose is not finite"};
  return ik_->solve(T, opt.seed, phi);
}

std::unique_ptr<Robot> make_dh_robot(RobotInfo info, const Fields& kin) {
  const toml::array& arr = kin.array("links");
  if (arr.size() != info.joints.size())
    kin.fail("links", std::to_string(info.joints.size()) + " [[kinematics.links]] (one per joint)",
             std::to_string(arr.size()));
  if (info.actuators.size() != info.joints.size())
    kin.fail("links", "as many [[actuators]] as [[joints]] for a dh robot", std::to_string(info.actuators.size()));
  std::vector<DhLink> links;
  std::vector<double> scale, offset;
  for (std::size_t i = 0; i < arr.size(); ++i) {
    const toml::node* n = arr.get(i);
    std::string key = "links[" + std::to_string(i + 1) + "]";
    if (!n->is_table()) kin.fail(key, "a table", describe(n));
    Fields f(*n->as_table(), kin.file(), kin.path(key));
    DhLink L;
    std::string type = f.string("type");
    if (type == "revolute") L.prismatic = false;
    else if (type == "prismatic") L.prismatic = true;
    else f.fail("type", "\"revolute\" or \"prismatic\"", "\"" + type + "\"");
    Unit want = L.prismatic ? Unit::Inch : Unit::Degree;
    if (info.joints[i].unit != want)
      throw DescriptionError(kin.file() + ": joints[" + std::to_string(i + 1) + "].unit: expected \"" +
                             std::string(unit_name(want)) + "\" for a " + type + " joint, found \"" +
                             std::string(unit_name(info.joints[i].unit)) + "\"");
    L.alpha = deg2rad(f.number_or("alpha", 0));
    L.a = f.number_or("a", 0);
    L.d = f.number_or("d", 0);
    L.theta = deg2rad(f.number_or("theta", 0));
    double s = f.number_or("actuator_scale", 1.0);
    if (!(s != 0)) f.fail("actuator_scale", "a non-zero number", "0");
    double o = f.number_or("actuator_offset", 0.0);
    // Offsets are written in the actuator's external unit.
    o = to_internal(info.actuators[i].unit, o);
    links.push_back(L);
    scale.push_back(s);
    offset.push_back(o);
  }
  IkSettings ik;
  if (kin.has("ik")) {
    Fields f(kin.table("ik"), kin.file(), kin.path("ik"));
    ik.timeout_ms = f.number_or("timeout_ms", ik.timeout_ms);
    ik.position_tolerance = f.number_or("position_tolerance", ik.position_tolerance);
    ik.orientation_tolerance = deg2rad(f.number_or("orientation_tolerance_deg", rad2deg(ik.orientation_tolerance)));
    ik.seed = static_cast<unsigned>(f.number_or("random_seed", ik.seed));
    std::string mode = f.string_or("solver", "race");
    if (mode == "race") ik.mode = IkMode::Race;
    else if (mode == "newton") ik.mode = IkMode::Newton;
    else if (mode == "slsqp") ik.mode = IkMode::Slsqp;
    else f.fail("solver", "\"race\", \"newton\" or \"slsqp\"", "\"" + mode + "\"");
    if (!(ik.timeout_ms > 0)) f.fail("timeout_ms", "a positive number", describe(f.raw().get("timeout_ms")));
  }
  return std::make_unique<DhRobot>(std::move(info), std::move(links), std::move(scale), std::move(offset), ik);
}

}  // namespace ups::kin::detail

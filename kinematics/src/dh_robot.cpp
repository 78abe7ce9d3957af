// A generic serial robot from a description file ([kinematics] type = "dh"): any number of
// prismatic or revolute joints in modified D-H (Craig; Cheng Eq. 1), one actuator per joint.
//
// DIRECT / INDIRECT: actuator = joint, optionally through a per-axis linear map
//   q_i = scale_i · φ_i + offset_i  (both from the link's table; identity by default).
// FORWARD: T = T_b^w · Π T_{i-1}^i(φ_i) · T_t^n (chain.hpp, Eq. 1).
// INVERSE: numeric, see numeric_ik.cpp (Levenberg-Marquardt Newton with joint limits and
//   restarts, then NLopt SLSQP from the same starts, TRAC-IK's solvers one after the other,
//   bounded by iteration counts); the solver walks this robot's links directly. The
//   caller's kin::Data holds the SLSQP object and the counters.
#include <algorithm>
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

std::unique_ptr<DhRobot> DhRobot::with_settings(const IkSettings& ik) const {
  return std::make_unique<DhRobot>(info_, links_, scale_, offset_, ik);
}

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

std::vector<Robot::ChainRow> DhRobot::chain() const {
  std::vector<ChainRow> rows;
  for (const auto& L : links_) rows.push_back({L.alpha, L.a, L.d, L.theta, L.prismatic});
  return rows;
}

KinResult DhRobot::direct_rates(const Vec& q, const Vec&, const Vec&, Matrix& J, Vec& jdot_qd) const {
  const int n = num_joints();
  if (q.size() != n) return {KinStatus::InvalidInput, 0, -1, "wrong number of actuator values"};
  J = Matrix::Zero(n, n);
  for (int i = 0; i < n; ++i) J(i, i) = 1.0 / scale_[i];
  jdot_qd = Vec::Zero(n);
  return {};
}

// The direct map is affine per axis, φ_i = (q_i − offset_i)/scale_i, and IEEE subtraction and
// division by a constant are monotone (correctly rounded), so the computed φ of any q in a box
// lies between the computed φ of the box's ends: the enclosure is exact, no widening.
bool DhRobot::direct_enclosure(const Vec& qa, const Vec&, const Vec& lo, const Vec& hi, Vec& plo, Vec& phi) const {
  const int n = num_joints();
  if (qa.size() != n || lo.size() != n || hi.size() != n || !lo.allFinite() || !hi.allFinite()) return false;
  plo.resize(n);
  phi.resize(n);
  for (int i = 0; i < n; ++i) {
    const double a = (lo[i] - offset_[i]) / scale_[i], b = (hi[i] - offset_[i]) / scale_[i];
    plo[i] = std::min(a, b);
    phi[i] = std::max(a, b);
  }
  return true;
}

bool DhRobot::tcp_rate_bounds(const Vec& lo, const Vec& hi, Vec& r) const {
  if (lo.size() != num_joints() || hi.size() != num_joints()) return false;
  chain_rate_bounds(links_.data(), num_joints(), lo, hi, info_.tool, r);
  return true;
}

Pose DhRobot::forward(const Vec& phi) const {
  return chain_forward(links_.data(), num_joints(), phi, info_.base, info_.tool);
}

Skeleton DhRobot::skeleton(const Vec& phi) const {
  Skeleton s;
  chain_skeleton(links_.data(), num_joints(), phi, info_.base, info_.tool, s);
  return s;
}

void DhRobot::jacobian(const Vec& phi, Jacobian& J) const {
  chain_jacobian(links_.data(), num_joints(), phi, info_.base, info_.tool, J);
}

KinResult DhRobot::inverse(const Pose& T, const InverseOptions& opt, Vec& phi) const {
  if (!T.matrix().allFinite()) return {KinStatus::InvalidInput, 0, -1, "pose is not finite"};
  if (opt.data && &opt.data->robot() != this)
    return {KinStatus::InvalidInput, 0, -1, "the Data was made for another robot"};
  if (opt.wrist) return {KinStatus::InvalidInput, 0, -1, "this model cannot solve with a given wrist"};
  return ik_->solve(T, opt.seed, opt.data, phi);
}

std::unique_ptr<Robot> make_dh_robot(RobotInfo info, const Fields& kin) {
  kin.only({"type", "ik", "links"});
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
    f.only({"type", "alpha", "a", "d", "theta", "actuator_scale", "actuator_offset"});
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
    // Obsolete keys are errors that say what replaced them, never silently ignored.
    if (f.has("timeout_ms"))
      throw DescriptionError(kin.file() + ": " + f.path("timeout_ms") +
                             ": no longer exists: the numeric inverse is bounded by max_iterations (damped-Newton "
                             "steps) and max_evaluations (SLSQP evaluations), not by the clock");
    if (f.has("solver") && f.raw().get("solver")->is_string() && f.string("solver") == "race")
      throw DescriptionError(kin.file() + ": " + f.path("solver") +
                             ": \"race\" no longer exists: the solvers no longer race on a thread; use "
                             "\"newton-slsqp\" (damped Newton, then SLSQP if it fails, both on the caller's thread)");
    f.only({"solver", "max_iterations", "max_evaluations", "random_seed", "position_tolerance",
            "orientation_tolerance_deg"});
    auto count = [&](const char* key, int fallback) {
      double v = f.number_or(key, fallback);
      if (!(v >= 1 && v <= 1e7 && v == std::floor(v))) f.fail(key, "a whole number from 1 to 10000000", describe(f.raw().get(key)));
      return static_cast<int>(v);
    };
    ik.max_iterations = count("max_iterations", ik.max_iterations);
    ik.max_evaluations = count("max_evaluations", ik.max_evaluations);
    ik.position_tolerance = f.number_or("position_tolerance", ik.position_tolerance);
    ik.orientation_tolerance = deg2rad(f.number_or("orientation_tolerance_deg", rad2deg(ik.orientation_tolerance)));
    if (!(ik.position_tolerance > 0)) f.fail("position_tolerance", "a positive number", describe(f.raw().get("position_tolerance")));
    if (!(ik.orientation_tolerance > 0))
      f.fail("orientation_tolerance_deg", "a positive number", describe(f.raw().get("orientation_tolerance_deg")));
    double rs = f.number_or("random_seed", ik.seed);
    if (!(rs >= 0 && rs <= 4294967295.0 && rs == std::floor(rs)))
      f.fail("random_seed", "a whole number from 0 to 4294967295", describe(f.raw().get("random_seed")));
    ik.seed = static_cast<unsigned>(rs);
    std::string mode = f.string_or("solver", "newton-slsqp");
    if (mode == "newton-slsqp") ik.mode = IkMode::NewtonSlsqp;
    else if (mode == "newton") ik.mode = IkMode::Newton;
    else if (mode == "slsqp") ik.mode = IkMode::Slsqp;
    else f.fail("solver", "\"newton-slsqp\", \"newton\" or \"slsqp\"", "\"" + mode + "\"");
  }
  return std::make_unique<DhRobot>(std::move(info), std::move(links), std::move(scale), std::move(offset), ik);
}

}  // namespace ups::kin::detail

// Robot description loader: the parts every robot has (name, timing, defaults, actuators,
// joints, base and tool), then the model named by [kinematics].type.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "models.hpp"

namespace ups::kin {

namespace {
/// The largest encoder count an axis may need (its travel and following error, in counts):
/// below the board protocol's 32-bit overflow sentinel, 2^31 - 2^16 (docs/driver-protocol.md,
/// rt::PlausibilityCheck::kSentinel).
constexpr double kMaxAxisCounts = 2147483647.0 - 65535.0;
}  // namespace

namespace detail {

std::string describe(const toml::node* n) {
  if (!n) return "nothing";
  switch (n->type()) {
    case toml::node_type::string: return "the string \"" + std::string(*n->as_string()) + "\"";
    case toml::node_type::integer: return "the integer " + std::to_string(n->as_integer()->get());
    case toml::node_type::floating_point: {
      std::ostringstream o;
      o << "the number " << n->as_floating_point()->get();
      return o.str();
    }
    case toml::node_type::boolean: return n->as_boolean()->get() ? "true" : "false";
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    default: return "a date or time";
  }
}

void Fields::fail(const std::string& key, const std::string& expected,
                  const std::string& found) const {
  throw DescriptionError(file_ + ": " + path(key) + ": expected " + expected + ", found " + found);
}

void Fields::only(std::initializer_list<const char*> known) const {
  for (const auto& [k, v] : t_) {
    bool ok = false;
    for (const char* n : known) ok = ok || k.str() == n;
    if (ok) continue;
    std::string list;
    for (const char* n : known) list += (list.empty() ? "" : ", ") + std::string(n);
    throw DescriptionError(file_ + ": " + path(std::string(k.str())) + ": unknown key (expected one of " + list + ")");
  }
}

double Fields::number(const char* key) const {
  const toml::node* n = t_.get(key);
  if (!n || !(n->is_integer() || n->is_floating_point())) fail(key, "a number", describe(n));
  double v = n->value<double>().value();
  if (!std::isfinite(v)) fail(key, "a finite number", describe(n));
  return v;
}
double Fields::number_or(const char* key, double fallback) const {
  return t_.contains(key) ? number(key) : fallback;
}
std::string Fields::string(const char* key) const {
  const toml::node* n = t_.get(key);
  if (!n || !n->is_string()) fail(key, "a string", describe(n));
  return std::string(*n->as_string());
}
std::string Fields::string_or(const char* key, std::string fallback) const {
  return t_.contains(key) ? string(key) : fallback;
}
Eigen::Vector3d Fields::vec3(const char* key) const {
  const toml::node* n = t_.get(key);
  const toml::array* a = n ? n->as_array() : nullptr;
  if (!a || a->size() != 3) fail(key, "an array of 3 numbers", describe(n));
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    const toml::node& e = *a->get(i);
    if (!(e.is_integer() || e.is_floating_point())) fail(key, "an array of 3 numbers", "an array holding " + describe(&e));
    v[i] = e.value<double>().value();
    if (!std::isfinite(v[i])) fail(key, "an array of 3 finite numbers", "an array holding " + describe(&e));
  }
  return v;
}
Eigen::Vector3d Fields::vec3_or(const char* key, const Eigen::Vector3d& fallback) const {
  return t_.contains(key) ? vec3(key) : fallback;
}
const toml::table& Fields::table(const char* key) const {
  const toml::node* n = t_.get(key);
  if (!n || !n->is_table()) fail(key, "a table", describe(n));
  return *n->as_table();
}
const toml::array& Fields::array(const char* key) const {
  const toml::node* n = t_.get(key);
  if (!n || !n->is_array()) fail(key, "an array", describe(n));
  return *n->as_array();
}

}  // namespace detail

using detail::Fields;

std::string_view unit_name(Unit u) { return u == Unit::Degree ? "deg" : "in"; }

std::string_view space_name(Space s) {
  switch (s) {
    case Space::Actuator: return "actuator";
    case Space::Joint: return "joint";
    case Space::Cartesian: return "trans";
  }
  return "?";
}

std::string_view status_name(KinStatus s) {
  switch (s) {
    case KinStatus::Ok: return "ok";
    case KinStatus::Unreachable: return "unreachable";
    case KinStatus::Singular: return "singular";
    case KinStatus::NoConvergence: return "no convergence";
    case KinStatus::OutOfLimits: return "out of limits";
    case KinStatus::ConfigurationChange: return "configuration change";
    case KinStatus::InvalidInput: return "invalid input";
  }
  return "?";
}

Eigen::Matrix3d rxyz(double a, double b, double c) {
  return (Eigen::AngleAxisd(c, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d to_rxyz(const Eigen::Matrix3d& R) {
  // R = Rz(c) Ry(b) Rx(a): R(2,0) = -sin b.
  double sb = std::clamp(-R(2, 0), -1.0, 1.0);
  double b = std::asin(sb);
  double a, c;
  if (std::abs(sb) < 1.0 - 1e-12) {
    a = std::atan2(R(2, 1), R(2, 2));
    c = std::atan2(R(1, 0), R(0, 0));
  } else {  // gimbal lock (b = ±90°): only a ∓ c is defined; put it all in a, c = 0.
    c = 0.0;
    a = std::atan2(-R(1, 2), R(1, 1));
  }
  return {a, b, c};
}

Skeleton Robot::skeleton(const Vec& phi) const {
  Skeleton s;
  s.frames.push_back(info_.base);
  s.tcp = forward(phi);
  return s;
}

Vec Robot::home() const {
  Vec q(num_actuators());
  for (int i = 0; i < num_actuators(); ++i) q[i] = info_.actuators[i].home;
  return q;
}

int Robot::actuator_out_of_limits(const Vec& q, double tol) const {
  for (int i = 0; i < num_actuators(); ++i) {
    const auto& a = info_.actuators[i];
    if (!(q[i] >= a.min - tol && q[i] <= a.max + tol)) return i;
  }
  return -1;
}

int Robot::joint_out_of_limits(const Vec& phi, double tol) const {
  for (int i = 0; i < num_joints(); ++i) {
    const auto& j = info_.joints[i];
    if (!(phi[i] >= j.min - tol && phi[i] <= j.max + tol)) return i;
  }
  return -1;
}

KinResult Robot::to_actuator(const Position& p, const Vec& current_q, const InverseOptions& opt,
                             Vec& q) const {
  if (p.space == Space::Actuator) {
    if (p.values.size() != num_actuators()) return {KinStatus::InvalidInput, 0, -1, "wrong number of actuator values"};
    q = p.values;
    return {};
  }
  Vec phi(num_joints());
  KinResult r = to_joint(p, current_q, opt, phi);
  if (!r) return r;
  return indirect(phi, q);
}

KinResult Robot::to_joint(const Position& p, const Vec& current_q, const InverseOptions& opt,
                          Vec& phi) const {
  switch (p.space) {
    case Space::Actuator:
      if (p.values.size() != num_actuators()) return {KinStatus::InvalidInput, 0, -1, "wrong number of actuator values"};
      return direct(p.values, phi);
    case Space::Joint:
      if (p.values.size() != num_joints()) return {KinStatus::InvalidInput, 0, -1, "wrong number of joint values"};
      phi = p.values;
      return {};
    case Space::Cartesian: {
      Vec phi_now(num_joints());
      KinResult r = direct(current_q, phi_now);
      if (!r) return r;
      InverseOptions o = opt;
      if (!o.seed) o.seed = &phi_now;
      return inverse(p.pose, o, phi);
    }
  }
  return {KinStatus::InvalidInput, 0, -1, "unknown space"};
}

KinResult Robot::to_pose(const Position& p, Pose& T) const {
  if (p.space == Space::Cartesian) {
    T = p.pose;
    return {};
  }
  Vec phi(num_joints());
  if (p.space == Space::Actuator) {
    if (p.values.size() != num_actuators()) return {KinStatus::InvalidInput, 0, -1, "wrong number of actuator values"};
    KinResult r = direct(p.values, phi);
    if (!r) return r;
  } else {
    if (p.values.size() != num_joints()) return {KinStatus::InvalidInput, 0, -1, "wrong number of joint values"};
    phi = p.values;
  }
  T = forward(phi);
  return {};
}

namespace {

Unit parse_unit(const Fields& f) {
  std::string u = f.string("unit");
  if (u == "in") return Unit::Inch;
  if (u == "deg") return Unit::Degree;
  f.fail("unit", "\"in\" or \"deg\"", "\"" + u + "\"");
}

// Bounds a pose of the description must keep so that every layer can use it: angles within
// a turn each way, offsets within kMaxOffset inches (a robot cell, not a survey).
constexpr double kMaxAngleDeg = 360, kMaxOffset = 10000;

Pose parse_transform(const Fields& parent, const char* key) {
  if (!parent.has(key)) return Pose::Identity();
  Fields f(parent.table(key), parent.file(), parent.path(key));
  f.only({"rxyz", "vect"});
  Eigen::Vector3d r = f.vec3_or("rxyz", Eigen::Vector3d::Zero());
  Eigen::Vector3d t = f.vec3_or("vect", Eigen::Vector3d::Zero());
  if (!(r.cwiseAbs().maxCoeff() <= kMaxAngleDeg))
    f.fail("rxyz", "angles from -360 to 360 degrees", detail::describe(f.raw().get("rxyz")));
  if (!(t.cwiseAbs().maxCoeff() <= kMaxOffset))
    f.fail("vect", "offsets from -10000 to 10000 in", detail::describe(f.raw().get("vect")));
  Pose T = Pose::Identity();
  T.linear() = rxyz(deg2rad(r[0]), deg2rad(r[1]), deg2rad(r[2]));
  T.translation() = t;
  return T;
}

const toml::table& array_table(const Fields& f, const toml::array& arr, std::size_t i,
                               const char* key) {
  const toml::node* n = arr.get(i);
  if (!n->is_table())
    f.fail(std::string(key) + "[" + std::to_string(i + 1) + "]", "a table", detail::describe(n));
  return *n->as_table();
}

double fraction(const Fields& f, const char* key, double fallback) {
  double v = f.number_or(key, fallback);
  if (!(v > 0 && v <= 1)) f.fail(key, "a fraction in (0, 1]", detail::describe(f.raw().get(key)));
  return v;
}


// [dynamics]: gravity, the payload, one body per joint, one drive per actuator. Every number
// finite and in its range; errors name the key.
DynamicsSpec parse_dynamics(const Fields& top, const RobotInfo& info) {
  Fields d(top.table("dynamics"), top.file(), "dynamics");
  d.only({"gravity", "payload_max", "payload_size", "bodies", "drives"});
  DynamicsSpec spec;
  auto bad = [](const Fields& f, const char* key, const std::string& expected) {
    f.fail(key, expected, detail::describe(f.raw().get(key)));
  };
  auto in_range = [&](const Fields& f, const char* key, double lo, double hi, const std::string& what) {
    const double v = f.number(key);
    if (!(v >= lo && v <= hi)) bad(f, key, what);
    return v;
  };
  auto vec_in = [&](const Fields& f, const char* key, double lo, double hi, const std::string& what) {
    const Eigen::Vector3d v = f.vec3(key);
    for (int i = 0; i < 3; ++i)
      if (!(std::isfinite(v[i]) && v[i] >= lo && v[i] <= hi)) bad(f, key, what);
    return v;
  };
  if (d.has("gravity")) spec.gravity = vec_in(d, "gravity", -1e4, 1e4, "3 numbers in [-10000, 10000] in/s^2");
  spec.payload_max = d.has("payload_max") ? in_range(d, "payload_max", 0, 1e4, "a mass in [0, 10000] lb") : 0.0;
  if (d.has("payload_size"))
    spec.payload_size = vec_in(d, "payload_size", 0, 1e3, "3 lengths in [0, 1000] in");
  const toml::array& bodies = d.array("bodies");
  if (bodies.size() != info.joints.size())
    d.fail("bodies", std::to_string(info.joints.size()) + " [[dynamics.bodies]] tables (one per joint)",
           std::to_string(bodies.size()));
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    Fields f(array_table(d, bodies, i, "bodies"), top.file(), "dynamics.bodies[" + std::to_string(i + 1) + "]");
    f.only({"name", "mass", "com", "inertia"});
    BodySpec b;
    b.name = f.string_or("name", "body " + std::to_string(i + 1));
    b.mass = in_range(f, "mass", 0, 1e5, "a mass in [0, 100000] lb") / kGravityInches;
    b.com = f.has("com") ? vec_in(f, "com", -1e4, 1e4, "3 coordinates in [-10000, 10000] in") : Eigen::Vector3d::Zero();
    if (f.has("inertia")) {
      const Eigen::Vector3d I = vec_in(f, "inertia", 0, 1e9, "3 principal moments in [0, 1e9] lb*in^2");
      // Principal moments of a rigid body obey the triangle inequality.
      for (int k = 0; k < 3; ++k)
        if (I[k] > I[(k + 1) % 3] + I[(k + 2) % 3] + 1e-9 * I.sum())
          bad(f, "inertia", "principal moments each at most the sum of the other two");
      b.inertia = I / kGravityInches;
    }
    spec.bodies.push_back(std::move(b));
  }
  const toml::array& drives = d.array("drives");
  if (drives.size() != info.actuators.size())
    d.fail("drives", std::to_string(info.actuators.size()) + " [[dynamics.drives]] tables (one per actuator)",
           std::to_string(drives.size()));
  for (std::size_t i = 0; i < drives.size(); ++i) {
    Fields f(array_table(d, drives, i, "drives"), top.file(), "dynamics.drives[" + std::to_string(i + 1) + "]");
    f.only({"rotor", "coulomb", "viscous", "force_limit"});
    const bool rotary = info.actuators[i].unit == Unit::Degree;
    DriveSpec dr;
    dr.force_limit = in_range(f, "force_limit", 1e-6, 1e7, rotary ? "a torque in (0, 1e7] lbf*in" : "a force in (0, 1e7] lbf");
    dr.rotor = (f.has("rotor") ? in_range(f, "rotor", 0, 1e9, rotary ? "an inertia in [0, 1e9] lb*in^2" : "a mass in [0, 1e9] lb") : 0.0) /
               kGravityInches;
    dr.coulomb = f.has("coulomb") ? in_range(f, "coulomb", 0, dr.force_limit, "a friction force in [0, force_limit]") : 0.0;
    // The file gives viscous friction per in/s or per deg/s; inside, per rad/s.
    dr.viscous = f.has("viscous") ? in_range(f, "viscous", 0, 1e7, "a viscous coefficient in [0, 1e7]") : 0.0;
    if (rotary) dr.viscous *= 180.0 / kPi;
    spec.drives.push_back(dr);
  }
  return spec;
}

}  // namespace

std::unique_ptr<Robot> parse_robot(std::string_view text, const std::string& source) {
  return detail::build_robot(detail::parse_toml(text, source), source);
}

namespace detail {

toml::table parse_toml(std::string_view text, const std::string& source) {
  try {
    return toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw DescriptionError(source + ":" + std::to_string(b.line) + ":" + std::to_string(b.column) +
                           ": " + std::string(e.description()));
  }
}

std::unique_ptr<Robot> build_robot(const toml::table& root, const std::string& source, const Robot* like) {
  Fields top(root, source, "");
  top.only({"name", "timing", "defaults", "lookahead", "safety", "actuators", "joints", "base", "tool", "workspace", "obstacles",
            "carriage", "kinematics", "dynamics"});
  RobotInfo info;
  info.source = source;
  info.name = top.string("name");

  if (top.has("timing")) {
    Fields t(top.table("timing"), source, "timing");
    t.only({"clock_ms", "servo_ms", "tick_ms"});
    info.timing.clock_ms = t.number_or("clock_ms", 1.0);
    info.timing.servo_ms = t.number_or("servo_ms", 1.0);
    double tick = t.number_or("tick_ms", 32);
    if (!(tick >= 1 && tick == std::floor(tick) && tick <= 1000))
      t.fail("tick_ms", "a whole number of milliseconds from 1 to 1000", detail::describe(t.raw().get("tick_ms")));
    info.timing.tick_ms = static_cast<int>(tick);
    if (!(info.timing.clock_ms > 0)) t.fail("clock_ms", "a positive number", detail::describe(t.raw().get("clock_ms")));
    if (!(info.timing.servo_ms > 0)) t.fail("servo_ms", "a positive number", detail::describe(t.raw().get("servo_ms")));
    // The trajectory task runs every tick_ms/clock_ms clock periods (§6): a whole number.
    const double periods = info.timing.tick_ms / info.timing.clock_ms;
    if (std::abs(periods - std::round(periods)) > 1e-9)
      t.fail("clock_ms", "a divisor of tick_ms (" + std::to_string(info.timing.tick_ms) + ")",
             detail::describe(t.raw().get("clock_ms")));
    const double samples = info.timing.tick_ms / info.timing.servo_ms;
    if (std::abs(samples - std::round(samples)) > 1e-9)
      t.fail("servo_ms", "a divisor of tick_ms (" + std::to_string(info.timing.tick_ms) + ")",
             detail::describe(t.raw().get("servo_ms")));
  }
  if (top.has("defaults")) {
    Fields d(top.table("defaults"), source, "defaults");
    d.only({"speed", "acceleration", "deceleration"});
    info.defaults.speed = fraction(d, "speed", 0.2);
    info.defaults.acceleration = fraction(d, "acceleration", 0.2);
    info.defaults.deceleration = fraction(d, "deceleration", 0.2);
  }

  if (top.has("lookahead")) {
    Fields l(top.table("lookahead"), source, "lookahead");
    l.only({"segments", "seconds"});
    const double n = l.number_or("segments", 4);
    if (!(n >= 1 && n <= 64 && n == std::floor(n)))
      l.fail("segments", "a whole number from 1 to 64", detail::describe(l.raw().get("segments")));
    info.lookahead.segments = static_cast<int>(n);
    info.lookahead.seconds = l.number_or("seconds", 10.0);
    if (!(info.lookahead.seconds > 0 && info.lookahead.seconds <= 3600))
      l.fail("seconds", "a number of seconds in (0, 3600]", detail::describe(l.raw().get("seconds")));
  }
  if (top.has("safety")) {
    Fields s(top.table("safety"), source, "safety");
    s.only({"estop_input", "estop_active"});
    const double n = s.number_or("estop_input", 0);
    if (!(n >= 0 && n <= 1024 && n == std::floor(n)))
      s.fail("estop_input", "an input number from 1 (or 0 for none)", detail::describe(s.raw().get("estop_input")));
    info.safety.estop_input = static_cast<int>(n);
    const std::string active = s.string_or("estop_active", "on");
    if (active != "on" && active != "off") s.fail("estop_active", "\"on\" or \"off\"", "\"" + active + "\"");
    info.safety.estop_active = active == "on";
  }

  const toml::array& acts = top.array("actuators");
  if (acts.empty() || acts.size() > static_cast<std::size_t>(kMaxAxes))
    top.fail("actuators", "1 to " + std::to_string(kMaxAxes) + " [[actuators]] tables",
             std::to_string(acts.size()));
  for (std::size_t i = 0; i < acts.size(); ++i) {
    Fields f(array_table(top, acts, i, "actuators"), source, "actuators[" + std::to_string(i + 1) + "]");
    f.only({"name", "unit", "min", "max", "vmax", "amax", "dmax", "home", "counts_per_unit", "following_error"});
    ActuatorSpec a;
    a.name = f.string("name");
    a.unit = parse_unit(f);
    auto in = [&](const char* k) { return to_internal(a.unit, f.number(k)); };
    a.min = in("min");
    a.max = in("max");
    a.vmax = in("vmax");
    a.amax = in("amax");
    a.dmax = in("dmax");
    a.home = in("home");
    a.counts_per_unit = f.number_or("counts_per_unit", 1000.0);
    if (!(a.min < a.max)) f.fail("max", "a value above min", detail::describe(f.raw().get("max")));
    for (const char* k : {"vmax", "amax", "dmax"})
      if (!(f.number(k) > 0)) f.fail(k, "a positive number", detail::describe(f.raw().get(k)));
    if (!(a.counts_per_unit > 0)) f.fail("counts_per_unit", "a positive number", detail::describe(f.raw().get("counts_per_unit")));
    // Default: 1000 encoder counts, the servo boards' own error limit.
    const bool default_error = !f.has("following_error");
    const double error_ext = f.number_or("following_error", 1000.0 / a.counts_per_unit);
    a.following_error = to_internal(a.unit, error_ext);
    if (!(a.following_error > 0))
      f.fail("following_error", "a positive number", detail::describe(f.raw().get("following_error")));
    // The counts must carry the axis: its travel, and a following error beyond it, as the
    // board protocol's 32-bit counts (below their overflow sentinel, 2^31 - 2^16); and the
    // following-error limit must be at least one count and at most the travel, or the check
    // of every tick would be no check.
    const double travel_ext = f.number("max") - f.number("min");
    const double reach_counts = (std::max(std::abs(f.number("min")), std::abs(f.number("max"))) + error_ext) * a.counts_per_unit;
    if (!(reach_counts < kMaxAxisCounts))
      f.fail("counts_per_unit", "a count per " + std::string(unit_name(a.unit)) +
                                    " that puts the travel and its following error within the protocol's 32-bit counts (" +
                                    std::to_string(static_cast<long long>(kMaxAxisCounts)) + ")",
             detail::describe(f.raw().get("counts_per_unit")));
    if (!(error_ext * a.counts_per_unit >= 1))
      f.fail(default_error ? "counts_per_unit" : "following_error", "a following error of at least one encoder count",
             detail::describe(f.raw().get(default_error ? "counts_per_unit" : "following_error")));
    if (!(error_ext <= travel_ext))
      f.fail(default_error ? "counts_per_unit" : "following_error",
             default_error ? "a count per unit that makes the default following error (1000 counts) at most the travel"
                           : "a following error at most the travel (max - min)",
             detail::describe(f.raw().get(default_error ? "counts_per_unit" : "following_error")));
    if (a.home < a.min || a.home > a.max) f.fail("home", "a value within [min, max]", detail::describe(f.raw().get("home")));
    for (const auto& other : info.actuators)
      if (other.name == a.name) f.fail("name", "a name no other actuator has", "\"" + a.name + "\" again");
    info.actuators.push_back(std::move(a));
  }

  const toml::array& joints = top.array("joints");
  if (joints.empty() || joints.size() > static_cast<std::size_t>(kMaxAxes))
    top.fail("joints", "1 to " + std::to_string(kMaxAxes) + " [[joints]] tables", std::to_string(joints.size()));
  for (std::size_t i = 0; i < joints.size(); ++i) {
    Fields f(array_table(top, joints, i, "joints"), source, "joints[" + std::to_string(i + 1) + "]");
    f.only({"name", "unit", "min", "max"});
    JointSpec j;
    j.name = f.string("name");
    j.unit = parse_unit(f);
    j.min = to_internal(j.unit, f.number("min"));
    j.max = to_internal(j.unit, f.number("max"));
    if (!(j.min < j.max)) f.fail("max", "a value above min", detail::describe(f.raw().get("max")));
    for (const auto& other : info.joints)
      if (other.name == j.name) f.fail("name", "a name no other joint has", "\"" + j.name + "\" again");
    info.joints.push_back(std::move(j));
  }

  if (top.has("carriage")) {   // Eq. 23's b_z as an axis: inches, along the world's z
    Fields c(top.table("carriage"), source, "carriage");
    c.only({"min", "max", "vmax", "amax", "dmax", "home", "mass", "counts_per_unit", "following_error"});
    CarriageSpec k;
    k.min = c.number("min");
    k.max = c.number("max");
    if (!(k.min < k.max)) c.fail("max", "a value above min", detail::describe(c.raw().get("max")));
    k.vmax = c.number("vmax");
    k.amax = c.number("amax");
    k.dmax = c.number("dmax");
    for (const char* key : {"vmax", "amax", "dmax"})
      if (!(c.number(key) > 0)) c.fail(key, "a positive number", detail::describe(c.raw().get(key)));
    k.home = c.number_or("home", std::clamp(0.0, k.min, k.max));
    if (k.home < k.min || k.home > k.max) c.fail("home", "a value within [min, max]", detail::describe(c.raw().get("home")));
    // The drive (the servo emulator's plant, the feedforward, the following-error check).
    k.mass = c.number_or("mass", k.mass);
    if (!(k.mass > 0 && k.mass <= 1e6)) c.fail("mass", "a positive number of lb up to 1e6", detail::describe(c.raw().get("mass")));
    k.counts_per_unit = c.number_or("counts_per_unit", k.counts_per_unit);
    if (!(k.counts_per_unit > 0) ||
        (std::max(std::abs(k.min), std::abs(k.max)) + 1) * k.counts_per_unit > 2147483647.0 - 65535.0 || k.counts_per_unit < 1e-3)
      c.fail("counts_per_unit", "a positive count per in that keeps the travel within 32-bit counts",
             detail::describe(c.raw().get("counts_per_unit")));
    k.following_error = c.number_or("following_error", 1000.0 / k.counts_per_unit);
    if (!(k.following_error > 0 && k.following_error <= k.max - k.min))
      c.fail("following_error", "a positive number of in up to the travel", detail::describe(c.raw().get("following_error")));
    info.carriage = k;
  }
  info.base = parse_transform(top, "base");
  info.tool = parse_transform(top, "tool");
  auto parse_box = [&](const Fields& f, std::string name) {
    f.only({"name", "min", "max"});
    Box b;
    b.name = std::move(name);
    b.min = f.vec3("min");
    b.max = f.vec3("max");
    for (int i = 0; i < 3; ++i)
      if (!(b.min[i] < b.max[i])) f.fail("max", "each value above min's", detail::describe(f.raw().get("max")));
    return b;
  };
  if (top.has("workspace")) info.workspace = parse_box(Fields(top.table("workspace"), source, "workspace"), "workspace");
  if (top.has("obstacles")) {
    const toml::array& obs = top.array("obstacles");
    for (std::size_t i = 0; i < obs.size(); ++i) {
      Fields f(array_table(top, obs, i, "obstacles"), source, "obstacles[" + std::to_string(i + 1) + "]");
      info.obstacles.push_back(parse_box(f, f.string_or("name", "obstacle " + std::to_string(i + 1))));
    }
  }

  if (top.has("dynamics")) info.dynamics = parse_dynamics(top, info);

  Fields kin(top.table("kinematics"), source, "kinematics");
  std::string type = kin.string("type");
  if (type == "upsarm") return detail::make_upsarm(std::move(info), kin, like);
  if (type == "dh") return detail::make_dh_robot(std::move(info), kin);
  kin.fail("type", "\"upsarm\" or \"dh\"", "\"" + type + "\"");
}

}  // namespace detail

std::unique_ptr<Robot> load_robot_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw DescriptionFileError(path + ": cannot open the robot description (not a file)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DescriptionFileError(path + ": cannot open the robot description");
  std::ostringstream s;
  s << in.rdbuf();
  return parse_robot(s.str(), path);
}

std::unique_ptr<Robot> default_robot() { return parse_robot(default_robot_toml(), "<built-in upsarm>"); }

}  // namespace ups::kin

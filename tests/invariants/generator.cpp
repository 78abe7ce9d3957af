// Random motion programs in the language's text. See generator.hpp.
#include "generator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace ups::inv {

std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6f", v);
  std::string s = buf;
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  if (s == "-0") s = "0";
  return s;
}

double number_value(double v) { return std::stod(number(v)); }

std::string Motion::word() const {
  if (kind != plan::MotionKind::PointToPoint) return std::string(plan::motion_word(kind));
  if (world) return "move trans (world)";
  switch (target.kind) {
    case Target::Kind::Actuator: return "move actuator";
    case Target::Kind::Joint: return "move joint";
    case Target::Kind::Pose: return "move trans";
    case Target::Kind::SingleActuator: return "move @";
    case Target::Kind::SingleJoint: return "move #";
    case Target::Kind::Carriage: return "carriage";
  }
  return "move";
}

const Motion* Program::motion_at(int line) const {
  for (const auto& m : motions)
    if (m.line == line) return &m;
  return nullptr;
}

namespace {

using kin::Pose;
using kin::Vec;

// A configuration the generator believes the arm can stand in (or will stand in after a motion).
struct Config {
  Vec phi, q;
  Pose T = Pose::Identity();
  bool canonical = true;   // the inverse map of its pose gives it back: a Cartesian path may start here
};

class Generator {
 public:
  Generator(const kin::Robot& robot, std::uint64_t seed, const Mix& mix)
      : robot_(robot), info_(robot.info()), rng_(seed), mix_(mix), lj_(robot.loading_joint()) {
    modal_.speed = info_.defaults.speed;
    modal_.acceleration = info_.defaults.acceleration;
    modal_.deceleration = info_.defaults.deceleration;
    cur_.q = robot.home();
    cur_.phi = Vec(robot.num_joints());
    if (!robot.direct(cur_.q, cur_.phi)) cur_.phi.setZero();
    cur_.T = robot.forward(cur_.phi);
    cur_.canonical = is_canonical(cur_);
    prog_.seed = seed;
    if (info_.carriage) carriage_ = info_.carriage->home;
  }

  Program run() {
    emit("# motion invariants: robot " + info_.name + ", seed " + std::to_string(prog_.seed));
    for (int n = 0; n < mix_.motions; ++n) {
      modal_statements();
      others();
      // (the chance is drawn only on a robot with a carriage: the others' programs are as they were)
      if (info_.carriage && rng_.chance(mix_.carriage)) carriage_move();
      else motion();
    }
    emit("sync");
    prog_.print_here_line = emit("print here");
    std::ostringstream o;
    for (const auto& l : lines_) o << l << "\n";
    prog_.text = o.str();
    return prog_;
  }

 private:
  // ---- text ----
  int emit(std::string line) {
    lines_.push_back(std::move(line));
    return static_cast<int>(lines_.size());
  }

  // Values written in each axis's unit, rounded as the text rounds them; `out` gets the
  // internal values the text denotes.
  std::string values_text(const Vec& v, bool actuators, Vec& out) {
    std::string s;
    out = Vec(v.size());
    for (int i = 0; i < v.size(); ++i) {
      const kin::Unit u = actuators ? info_.actuators[i].unit : info_.joints[i].unit;
      const double e = number_value(kin::to_external(u, v[i]));
      out[i] = kin::to_internal(u, e);
      if (i) s += ", ";
      s += number(e);
    }
    return s;
  }

  std::string pose_text(const Pose& T, Pose& out) {
    const Eigen::Vector3d a = kin::to_rxyz(T.linear());
    double r[3], p[3];
    for (int i = 0; i < 3; ++i) {
      r[i] = number_value(kin::rad2deg(a[i]));
      p[i] = number_value(T.translation()[i]);
    }
    out = Pose::Identity();
    out.linear() = kin::rxyz(kin::deg2rad(r[0]), kin::deg2rad(r[1]), kin::deg2rad(r[2]));
    out.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
    return "trans(rxyz(" + number(r[0]) + ", " + number(r[1]) + ", " + number(r[2]) + "), vect(" + number(p[0]) + ", " +
           number(p[1]) + ", " + number(p[2]) + "))";
  }

  std::string fraction() {
    const double r = rng_.u();
    if (r < 0.10) return "1";
    if (r < 0.13) return "0.05";
    return number(std::round(rng_.u(0.1, 1.0) * 1000) / 1000);
  }

  // ---- kinematics (the robot's maps only) ----
  // The TCP p (the forward map's frame: [base] with the carriage at 0) in the space with the
  // carriage at c: the workspace and the obstacles are in the world, where p is c higher.
  bool in_space_at(const Eigen::Vector3d& p, double c) const {
    const Eigen::Vector3d w = p + Eigen::Vector3d(0, 0, c);
    if (info_.workspace && !info_.workspace->contains(w)) return false;
    for (const auto& b : info_.obstacles)
      if (b.contains(w)) return false;
    return true;
  }
  bool in_space(const Eigen::Vector3d& p) const { return in_space_at(p, carriage_); }

  // A configuration from joint values: actuator values by the indirect map, everything
  // inside its limits exactly, the TCP inside the workspace.
  bool complete(Config& c) const {
    c.q = Vec(robot_.num_actuators());
    if (!robot_.indirect(c.phi, c.q)) return false;
    if (robot_.actuator_out_of_limits(c.q, 0) >= 0 || robot_.joint_out_of_limits(c.phi, 0) >= 0) return false;
    c.T = robot_.forward(c.phi);
    return in_space(c.T.translation());
  }

  kin::InverseOptions inverse_options(const Vec* seed) const {
    kin::InverseOptions o;
    o.loading = loading_;
    o.seed = seed;
    return o;
  }

  // The configuration the inverse map gives for c's pose (the redundancy rule of the robot),
  // seeded by `seed` (null: none).
  bool canonicalize(Config& c, const Vec* seed) const {
    if (lj_ < 0) return complete(c);   // no redundancy rule: the joints as drawn
    Vec phi(robot_.num_joints());
    if (!robot_.inverse(robot_.forward(c.phi), inverse_options(seed), phi)) return false;
    c.phi = phi;
    c.canonical = true;
    return complete(c);
  }

  bool is_canonical(const Config& c) const {
    if (lj_ < 0) return true;
    Vec phi(robot_.num_joints());
    if (!robot_.inverse(c.T, inverse_options(&c.phi), phi)) return false;
    return (phi - c.phi).cwiseAbs().maxCoeff() < 1e-6;
  }

  double loading_value() const { return loading_ == kin::LoadingMode::Front ? 0.0 : kin::kPi; }

  // Random joints inside the limits (now and then on one), then the robot's rule.
  bool random_config(Config& c) {
    const auto& js = info_.joints;
    for (int attempt = 0; attempt < 400; ++attempt) {
      c.phi = Vec(robot_.num_joints());
      for (int i = 0; i < c.phi.size(); ++i) {
        c.phi[i] = js[i].min + (js[i].max - js[i].min) * rng_.u(0.02, 0.98);
        if (rng_.chance(mix_.at_limit)) c.phi[i] = rng_.chance(0.5) ? js[i].min : js[i].max;
      }
      if (lj_ >= 0) c.phi[lj_] = loading_value();
      if (canonicalize(c, nullptr)) return true;
    }
    return false;
  }

  // Joints near c's (scale 1: up to about 8 % of each joint's range), then the robot's rule
  // seeded by c (the branch the arm is on).
  bool near_config(const Config& from, double scale, Config& c) {
    const auto& js = info_.joints;
    for (int attempt = 0; attempt < 60; ++attempt) {
      c.phi = from.phi;
      for (int i = 0; i < c.phi.size(); ++i) {
        if (i == lj_) continue;
        const double w = std::min(0.08 * (js[i].max - js[i].min), js[i].unit == kin::Unit::Degree ? kin::deg2rad(12) : 8.0);
        c.phi[i] = std::clamp(from.phi[i] + scale * mix_.reach * w * rng_.u(-1, 1), js[i].min, js[i].max);
      }
      if (canonicalize(c, &from.phi)) return true;
    }
    return false;
  }

  // The inverse map finds a configuration within every limit at this pose, near `seed`.
  bool reachable(const Pose& T, Vec& seed) const {
    Vec phi(robot_.num_joints());
    if (!robot_.inverse(T, inverse_options(&seed), phi)) return false;
    Config c;
    c.phi = phi;
    if (!complete(c)) return false;
    seed = phi;
    return true;
  }

  // A point-to-point move is a straight line in actuator space: its joints (direct map) and
  // TCP at points along it inside their limits.
  bool line_in_space(const Config& a, const Config& b) const {
    Vec phi = a.phi, next(robot_.num_joints());
    for (int k = 1; k <= 24; ++k) {
      const Vec q = a.q + (b.q - a.q) * (k / 24.0);
      if (!robot_.direct(q, next, &phi) || robot_.joint_out_of_limits(next, 0) >= 0) return false;
      if (!in_space(robot_.forward(next).translation())) return false;
      phi = next;
    }
    return true;
  }

  static Pose interpolate(const Pose& a, const Pose& b, double s) {
    Pose p = Pose::Identity();
    p.translation() = a.translation() + s * (b.translation() - a.translation());
    p.linear() = Eigen::Quaterniond(a.linear()).slerp(s, Eigen::Quaterniond(b.linear())).toRotationMatrix();
    return p;
  }

  // Poses along a chain of straight pieces through `poses`, each checked with the inverse map
  // seeded by the one before; a rotary joint that turns by more than 20° between two of them is
  // a change of configuration (near a singularity, or another branch).
  bool chain_reachable(const std::vector<Pose>& poses) const {
    Vec seed = cur_.phi;
    for (std::size_t k = 0; k + 1 < poses.size(); ++k)
      for (int j = 1; j <= 12; ++j) {
        const Vec before = seed;
        if (!reachable(interpolate(poses[k], poses[k + 1], j / 12.0), seed)) return false;
        for (int i = 0; i < seed.size(); ++i)
          if (info_.joints[i].unit == kin::Unit::Degree && std::abs(seed[i] - before[i]) > kin::deg2rad(20)) return false;
      }
    return true;
  }

  // Points of the circle through a, b, c (positions), from a to c; false when nearly collinear.
  static bool arc_points(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                         std::vector<Eigen::Vector3d>& out) {
    const Eigen::Vector3d u = b - a, v = c - a, w = u.cross(v);
    const double w2 = w.squaredNorm();
    if (w2 < 1e-3 * u.squaredNorm() * v.squaredNorm()) return false;
    const Eigen::Vector3d centre = a + (v.squaredNorm() * w.cross(u) + u.squaredNorm() * v.cross(w)) / (2 * w2);
    const Eigen::Vector3d ra = a - centre, rc = c - centre, n = w.normalized();
    const double r = ra.norm();
    const Eigen::Vector3d e1 = ra / r, e2 = n.cross(e1);
    double end = std::atan2(rc.dot(e2), rc.dot(e1));
    if (end <= 0) end += 2 * kin::kPi;
    for (int k = 1; k <= 8; ++k) {
      const double t = end * k / 8;
      out.push_back(centre + r * (std::cos(t) * e1 + std::sin(t) * e2));
    }
    return true;
  }

  // ---- statements ----
  void modal_statements() {
    auto maybe = [&](double p) { return rng_.chance(p * mix_.modal_change / 0.35); };
    if (maybe(0.30)) {
      const std::string f = fraction();
      emit("speed " + f);
      modal_.speed = std::stod(f);
    }
    if (maybe(0.30)) {
      const std::string f = fraction();
      emit("acceleration " + f);
      modal_.acceleration = std::stod(f);
    }
    if (maybe(0.30)) {
      const std::string f = fraction();
      emit("deceleration " + f);
      modal_.deceleration = std::stod(f);
    }
    if (maybe(0.12)) emit(std::string(rng_.chance(0.5) ? "enable" : "disable") + " sinusoidalaccel");
    if (maybe(0.12)) emit(std::string(rng_.chance(0.5) ? "enable" : "disable") + " sinusoidaldecel");
    if (maybe(0.20)) {
      continuous_ = rng_.chance(mix_.continuous);
      emit(std::string(continuous_ ? "enable" : "disable") + " continuouspath");
    }
    if (maybe(0.10)) {
      quintic_ = rng_.chance(mix_.quintic);
      emit(std::string(quintic_ ? "enable" : "disable") + " quinticblend");
    }
  }

  void others() {
    if (rng_.chance(mix_.wait)) emit("wait " + number(std::round(rng_.u(0, 1.5) * 100) / 100));
    if (rng_.chance(mix_.sync)) emit("sync");
    if (rng_.chance(mix_.io)) emit("set output " + std::to_string(1 + rng_.pick(32)) + (rng_.chance(0.5) ? " on" : " off"));
    if (rng_.chance(mix_.here)) emit("print here");
  }

  // A position's text, or a variable holding it (assigned on a line of its own).
  std::string position(const std::string& text) {
    if (!rng_.chance(mix_.variable)) return text;
    const std::string name = "P" + std::to_string(++variables_);
    emit(name + " = " + text);
    return name;
  }

  void record(int line, plan::MotionKind kind, const Target& t) {
    Motion m;
    m.line = line;
    m.kind = kind;
    m.target = t;
    m.modal = modal_;
    m.continuous = continuous_;
    m.quintic = quintic_;
    prog_.motions.push_back(m);
  }

  void motion() {
    // A change of the loading mode is followed by a point-to-point move to a pose of the new
    // mode (a Cartesian path cannot change configuration).
    bool must_p2p = !cur_.canonical && !rng_.chance(0.05);
    if (lj_ >= 0 && rng_.chance(mix_.loading_switch)) {
      loading_ = loading_ == kin::LoadingMode::Front ? kin::LoadingMode::Top : kin::LoadingMode::Front;
      emit(std::string("loading ") + (loading_ == kin::LoadingMode::Front ? "front" : "top"));
      must_p2p = true;
    }
    const double total = mix_.p2p + mix_.single + mix_.line + mix_.arc + mix_.spline;
    double r = rng_.u() * total;
    if (must_p2p) r = rng_.u() * mix_.p2p;
    if ((r -= mix_.p2p) < 0) return point_to_point(must_p2p);
    if ((r -= mix_.single) < 0) return single_axis();
    if ((r -= mix_.line) < 0) return line();
    if ((r -= mix_.arc) < 0) return arc();
    return spline();
  }

  void point_to_point(bool full) {
    Config c;
    const bool near = !full && cur_.canonical && rng_.chance(0.3);
    if (!(near ? near_config(cur_, 3, c) : random_config(c))) return single_axis();
    // A point-to-point target that is not the inverse map's (random joints as they were
    // drawn) now and then: the arm may stand anywhere within its limits.
    const double r = rng_.u();
    Target t;
    std::string text;
    Config after = c;
    if (r < 0.35) {
      t.kind = Target::Kind::Actuator;
      text = "actuator(" + values_text(c.q, true, t.values) + ")";
      after.q = t.values;
      if (!robot_.direct(after.q, after.phi, &c.phi)) after.phi = c.phi;
    } else if (r < 0.65) {
      t.kind = Target::Kind::Joint;
      text = "joint(" + values_text(c.phi, false, t.values) + ")";
      after.phi = t.values;
      if (!robot_.indirect(after.phi, after.q)) after.q = c.q;
    } else {
      t.kind = Target::Kind::Pose;
      text = pose_text(c.T, t.pose);
      // Where the arm will stand: the pose's configuration as the robot's maps find it from
      // where the arm is (seeded there; the loading mode's branch when it changes).
      kin::InverseOptions o = inverse_options(nullptr);
      Vec q(robot_.num_actuators());
      kin::KinResult r = robot_.to_actuator(kin::Position::trans(t.pose), cur_.q, o, q);
      if (r.status == kin::KinStatus::ConfigurationChange) {
        Vec phi(robot_.num_joints());
        r = robot_.inverse(t.pose, o, phi);
        if (r) r = robot_.indirect(phi, q);
      }
      if (!r) {
        if (++p2p_retries_ < 20) return point_to_point(full);
      } else {
        after.q = q;
        if (!robot_.direct(after.q, after.phi, &c.phi)) after.phi = c.phi;
      }
    }
    if (!line_in_space(cur_, after)) {
      if (++p2p_retries_ < 20) return point_to_point(full);
    }
    p2p_retries_ = 0;
    after.T = robot_.forward(after.phi);
    after.canonical = is_canonical(after);
    const std::string p = position(text);
    record(emit("move " + p), plan::MotionKind::PointToPoint, t);
    cur_ = after;
  }

  void single_axis() {
    const bool joint = rng_.chance(0.5);
    const int n = joint ? robot_.num_joints() : robot_.num_actuators();
    for (int attempt = 0; attempt < 40; ++attempt) {
      const int i = rng_.pick(n);
      if (joint && i == lj_) continue;   // φ7 is the loading mode's
      const kin::Unit unit = joint ? info_.joints[i].unit : info_.actuators[i].unit;
      const double lo = joint ? info_.joints[i].min : info_.actuators[i].min;
      const double hi = joint ? info_.joints[i].max : info_.actuators[i].max;
      const double now = joint ? cur_.phi[i] : cur_.q[i];
      double v;
      const double w = rng_.u();
      if (w < mix_.at_limit) v = rng_.chance(0.5) ? lo : hi;
      else if (w < 0.6) v = std::clamp(now + 0.1 * (hi - lo) * rng_.u(-1, 1), lo, hi);
      else v = lo + (hi - lo) * rng_.u(0.02, 0.98);
      const double e = number_value(kin::to_external(unit, v));
      Config after = cur_;
      if (joint) {
        after.phi[i] = kin::to_internal(unit, e);
        if (!complete(after)) continue;
      } else {
        after.q[i] = kin::to_internal(unit, e);
        if (robot_.actuator_out_of_limits(after.q, 0) >= 0) continue;
        if (!robot_.direct(after.q, after.phi, &cur_.phi)) continue;
        if (robot_.joint_out_of_limits(after.phi, 0) >= 0) continue;
        after.T = robot_.forward(after.phi);
        if (!in_space(after.T.translation())) continue;
      }
      after.canonical = is_canonical(after);
      Target t;
      t.kind = joint ? Target::Kind::SingleJoint : Target::Kind::SingleActuator;
      t.axis = i;
      t.value = kin::to_internal(unit, e);
      record(emit(std::string("move ") + (joint ? "#" : "@") + std::to_string(i + 1) + " " + number(e)),
             plan::MotionKind::PointToPoint, t);
      cur_ = after;
      return;
    }
    emit("sync");   // nothing found: a statement that moves nothing
  }

  // The configuration after a Cartesian path to `T` (the inverse map, seeded by `seed`).
  Config after_path(const Pose& T, const Vec& seed) const {
    Config c;
    Vec s = seed;
    c.phi = seed;
    if (reachable(T, s)) c.phi = s;
    c.q = Vec(robot_.num_actuators());
    robot_.indirect(c.phi, c.q);
    c.T = T;
    c.canonical = true;
    return c;
  }

  void line() {
    for (int attempt = 0; attempt < 20; ++attempt) {
      Config c;
      if (!near_config(cur_, rng_.u(0.2, 1.0), c)) continue;
      Target t;
      t.kind = Target::Kind::Pose;
      const std::string text = pose_text(c.T, t.pose);
      if (!chain_reachable({cur_.T, t.pose})) continue;
      const std::string p = position(text);
      record(emit("moves " + p), plan::MotionKind::Line, t);
      cur_ = after_path(t.pose, c.phi);
      return;
    }
    point_to_point(true);
  }

  void arc() {
    for (int attempt = 0; attempt < 20; ++attempt) {
      Config v, e;
      if (!near_config(cur_, rng_.u(0.3, 0.7), v) || !near_config(v, rng_.u(0.3, 0.7), e)) continue;
      Pose via, end;
      const std::string vt = pose_text(v.T, via);
      Target t;
      t.kind = Target::Kind::Pose;
      const std::string et = pose_text(e.T, t.pose);
      end = t.pose;
      std::vector<Eigen::Vector3d> pts;
      if (!arc_points(cur_.T.translation(), via.translation(), end.translation(), pts)) continue;
      // The arc's poses: its points with the orientation turning from start to end.
      std::vector<Pose> poses{cur_.T};
      for (std::size_t k = 0; k < pts.size(); ++k) {
        Pose p = interpolate(cur_.T, end, static_cast<double>(k + 1) / pts.size());
        p.translation() = pts[k];
        poses.push_back(p);
      }
      if (!chain_reachable(poses)) continue;
      const std::string a = position(vt), b = position(et);
      record(emit("movec " + a + ", " + b), plan::MotionKind::Arc, t);
      cur_ = after_path(end, e.phi);
      return;
    }
    line();
  }

  void spline() {
    for (int attempt = 0; attempt < 20; ++attempt) {
      const int n = 2 + rng_.pick(4);
      std::vector<Pose> poses{cur_.T};
      std::vector<std::string> texts;
      Config c = cur_;
      bool ok = true;
      for (int k = 0; k < n && ok; ++k) {
        Config next;
        ok = near_config(c, rng_.u(0.2, 0.5), next);
        if (!ok) break;
        Pose p;
        texts.push_back(pose_text(next.T, p));
        poses.push_back(p);
        c = next;
      }
      if (!ok || !chain_reachable(poses)) continue;
      Target t;
      t.kind = Target::Kind::Pose;
      t.pose = poses.back();
      std::string args;
      for (std::size_t k = 0; k < texts.size(); ++k) args += (k ? ", " : "") + position(texts[k]);
      record(emit("movesp " + args), plan::MotionKind::Spline, t);
      cur_ = after_path(t.pose, c.phi);
      return;
    }
    line();
  }

  // A carriage move: to a height near where it is (within 6 in), now and then exactly on a
  // limit of its travel when that is as near; the TCP, which rises with it, in the space all the
  // way. Then, now and then, the TCP's world pose from before it, as a world-frame target.
  void carriage_move() {
    const kin::CarriageSpec& cs = *info_.carriage;
    const double c0 = carriage_;
    const Pose before = cur_.T;
    for (int attempt = 0; attempt < 20; ++attempt) {
      const double lo = std::max(cs.min, c0 - 6), hi = std::min(cs.max, c0 + 6);
      double z = rng_.u(lo, hi);
      if (rng_.chance(mix_.at_limit * 3)) z = rng_.chance(0.5) ? lo : hi;   // lo, hi: the travel's limits when that near
      z = number_value(z);
      if (z < cs.min || z > cs.max || z == c0) continue;
      bool ok = true;
      for (int k = 0; k <= 16 && ok; ++k) ok = in_space_at(before.translation(), c0 + (z - c0) * k / 16.0);
      if (!ok) continue;
      Target t;
      t.kind = Target::Kind::Carriage;
      t.value = z;
      record(emit("carriage " + number(z)), plan::MotionKind::Carriage, t);
      carriage_ = z;
      if (rng_.chance(mix_.world_repeat)) world_repeat(before, c0);
      return;
    }
    motion();   // no height found: another motion instead
  }

  // The pose `before` had in the world with the carriage at c0, now a world-frame target: the
  // arm reaches the same point of the trailer from where the carriage now is (a point-to-point
  // move, not blended into the next, so that it ends there).
  void world_repeat(const Pose& before, double c0) {
    if (!cur_.canonical) return;   // (a configuration the inverse map gives back: its pose is well solved)
    Pose world = before;
    world.translation().z() += c0;
    Pose w;
    const std::string text = pose_text(world, w);
    Pose local = w;   // Tz(−c)·w, as the planner resolves it
    local.translation().z() += -carriage_;
    kin::InverseOptions o = inverse_options(nullptr);
    Vec q(robot_.num_actuators());
    if (!robot_.to_actuator(kin::Position::trans(local), cur_.q, o, q)) return;
    Config after;
    after.q = q;
    after.phi = Vec(robot_.num_joints());
    if (!robot_.direct(after.q, after.phi, &cur_.phi)) return;
    if (robot_.actuator_out_of_limits(after.q, 0) >= 0 || robot_.joint_out_of_limits(after.phi, 0) >= 0) return;
    after.T = robot_.forward(after.phi);
    // Where the maps reach the pose to 1e-10 (in, rad) only: the end's check is 1e-9, and near
    // a singularity the inverse map lands further off than that.
    if ((after.T.translation() - local.translation()).norm() > 1e-10 ||
        Eigen::AngleAxisd(after.T.linear().transpose() * local.linear()).angle() > 1e-10)
      return;
    if (!in_space(after.T.translation()) || !line_in_space(cur_, after)) return;
    after.canonical = is_canonical(after);
    if (continuous_) {
      continuous_ = false;
      emit("disable continuouspath");
    }
    emit("enable worldframe");
    Target t;
    t.kind = Target::Kind::Pose;
    t.pose = local;
    record(emit("move " + text), plan::MotionKind::PointToPoint, t);
    prog_.motions.back().world = true;
    prog_.motions.back().world_pose = w;
    emit("disable worldframe");
    cur_ = after;
  }

  const kin::Robot& robot_;
  const kin::RobotInfo& info_;
  Rng rng_;
  Mix mix_;
  int lj_;
  kin::LoadingMode loading_ = kin::LoadingMode::Front;
  Fractions modal_;
  bool continuous_ = false, quintic_ = false;
  Config cur_;
  int variables_ = 0;
  int p2p_retries_ = 0;
  double carriage_ = 0;   // where the carriage is (in)
  std::vector<std::string> lines_;
  Program prog_;
};

}  // namespace

Program generate(const kin::Robot& robot, std::uint64_t seed, const Mix& mix) {
  return Generator(robot, seed, mix).run();
}

}  // namespace ups::inv

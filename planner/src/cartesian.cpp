// Cartesian paths: geometry, orientation interpolation, and the plan-time table in actuator
// space. See path.hpp.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "path.hpp"
#include "text.hpp"

namespace ups::plan {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d two_rotation(const Matrix3d& R0, const Matrix3d& R1, double s) {
  const Vector3d z0 = R0.col(2), z1 = R1.col(2);
  Vector3d n = z0.cross(z1);
  const double sn = n.norm(), cn = std::clamp(z0.dot(z1), -1.0, 1.0);
  double theta1 = std::atan2(sn, cn);
  if (sn < 1e-12) {
    if (cn > 0) {
      n = Vector3d::UnitX();   // approach unchanged: no first rotation
      theta1 = 0;
    } else {
      n = R0.col(0);           // approach reversed: turn about the tool's x
      theta1 = kin::kPi;
    }
  } else {
    n /= sn;
  }
  const Matrix3d Ra = Eigen::AngleAxisd(theta1, n).toRotationMatrix() * R0;
  const Matrix3d Rz = Ra.transpose() * R1;   // a rotation about the tool z
  const double theta2 = std::atan2(Rz(1, 0), Rz(0, 0));
  return Eigen::AngleAxisd(s * theta1, n).toRotationMatrix() * R0 *
         Eigen::AngleAxisd(s * theta2, Vector3d::UnitZ()).toRotationMatrix();
}

void PathTable::eval(double s, double sd, double sdd, Vec& qq, Vec& qd, Vec& qdd) const {
  if (!node_s.empty()) return eval_nonuniform(s, sd, sdd, qq, qd, qdd);   // cartesian_joint.cpp
  const int n = static_cast<int>(q.size()) - 1;
  s = std::clamp(s, 0.0, 1.0);
  const double x = s * n;   // exact at s = 0 and s = 1: the curve starts and ends on its nodes exactly
  const int k = std::min(static_cast<int>(x), n - 1);
  const double h = 1.0 / n;
  const double u = x - k;
  const double u2 = u * u, u3 = u2 * u;
  const Vec &p0 = q[k], &p1 = q[k + 1], &m0 = dq[k], &m1 = dq[k + 1];
  const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
  const double d00 = 6 * u2 - 6 * u, d10 = 3 * u2 - 4 * u + 1, d01 = -6 * u2 + 6 * u, d11 = 3 * u2 - 2 * u;
  const double e00 = 12 * u - 6, e10 = 6 * u - 4, e01 = -12 * u + 6, e11 = 6 * u - 2;
  qq = h00 * p0 + (h10 * h) * m0 + h01 * p1 + (h11 * h) * m1;
  qq = qq.cwiseMax(p0.cwiseMin(p1)).cwiseMin(p0.cwiseMax(p1));   // round-off stays in the hull too
  const Vec d1 = (d00 * p0 + (d10 * h) * m0 + d01 * p1 + (d11 * h) * m1) / h;          // dq/ds
  const Vec d2 = (e00 * p0 + (e10 * h) * m0 + e01 * p1 + (e11 * h) * m1) / (h * h);    // d²q/ds²
  qd = d1 * sd;
  qdd = d2 * (sd * sd) + d1 * sdd;
}

namespace {

using Geometry = PathGeometry;

kin::Pose make_pose(const Matrix3d& R, const Vector3d& p) {
  kin::Pose T = kin::Pose::Identity();
  T.linear() = R;
  T.translation() = p;
  return T;
}

double angle_between(const Matrix3d& A, const Matrix3d& B) {
  return Eigen::AngleAxisd(A.transpose() * B).angle();
}

struct Line : Geometry {
  kin::Pose a, b;
  Line(const kin::Pose& a_, const kin::Pose& b_) : a(a_), b(b_) {
    length = (b.translation() - a.translation()).norm();
    turn = angle_between(a.linear(), b.linear());
  }
  kin::Pose at(double s) const override {
    return make_pose(two_rotation(a.linear(), b.linear(), s),
                     a.translation() + s * (b.translation() - a.translation()));
  }
};

struct Arc : Geometry {
  kin::Pose a, b;
  Vector3d c, n, r0;
  double theta = 0;
  Arc(const kin::Pose& a_, const Vector3d& via, const kin::Pose& b_, const SourceLoc& loc) : a(a_), b(b_) {
    const Vector3d pa = a.translation(), pc = b.translation();
    const Vector3d u = via - pa, w = pc - pa;
    const Vector3d uw = u.cross(w);
    const double d = uw.squaredNorm();
    if (d < 1e-12 * std::max(1.0, u.squaredNorm() * w.squaredNorm()))
      throw PlanError(PlanError::Kind::Path, loc, "movec: the start, via and end points are on one line (or coincide); no circle passes through them");
    c = pa + (u.squaredNorm() * w.cross(uw) + w.squaredNorm() * uw.cross(u)) / (2 * d);
    n = uw.normalized();
    r0 = pa - c;
    const Vector3d r1 = pc - c;
    theta = std::atan2(n.dot(r0.cross(r1)), r0.dot(r1));
    if (theta <= 0) theta += 2 * kin::kPi;
    length = theta * r0.norm();
    turn = angle_between(a.linear(), b.linear());
  }
  kin::Pose at(double s) const override {
    return make_pose(two_rotation(a.linear(), b.linear(), s), c + Eigen::AngleAxisd(s * theta, n) * r0);
  }
};

// A C1 cubic through the knots (non-uniform Catmull-Rom tangents, chord-length parameter).
struct Spline : Geometry {
  std::vector<kin::Pose> k;
  std::vector<double> u;      // knot parameters in [0, 1]
  std::vector<Vector3d> m;    // tangents dp/du
  Spline(std::vector<kin::Pose> knots, const SourceLoc& loc) : k(std::move(knots)) {
    const int n = static_cast<int>(k.size());
    u.assign(n, 0.0);
    for (int i = 1; i < n; ++i) {
      const double chord = (k[i].translation() - k[i - 1].translation()).norm();
      if (chord < 1e-9)
        throw PlanError(PlanError::Kind::Path, loc, "movesp: points " + std::to_string(i) + " and " + std::to_string(i + 1) +
                                 " of the spline (counting the start) coincide");
      u[i] = u[i - 1] + chord;
      turn += angle_between(k[i - 1].linear(), k[i].linear());
    }
    length = u[n - 1];
    for (double& x : u) x /= length;
    m.resize(n);
    for (int i = 0; i < n; ++i) {
      const int lo = std::max(0, i - 1), hi = std::min(n - 1, i + 1);
      m[i] = (k[hi].translation() - k[lo].translation()) / (u[hi] - u[lo]);
    }
  }
  kin::Pose at(double s) const override {
    const int n = static_cast<int>(k.size());
    int i = static_cast<int>(std::upper_bound(u.begin(), u.end(), s) - u.begin()) - 1;
    i = std::clamp(i, 0, n - 2);
    const double h = u[i + 1] - u[i];
    const double t = std::clamp((s - u[i]) / h, 0.0, 1.0);
    const double t2 = t * t, t3 = t2 * t;
    const Vector3d p = (2 * t3 - 3 * t2 + 1) * k[i].translation() + (t3 - 2 * t2 + t) * h * m[i] +
                       (-2 * t3 + 3 * t2) * k[i + 1].translation() + (t3 - t2) * h * m[i + 1];
    return make_pose(two_rotation(k[i].linear(), k[i + 1].linear(), t), p);
  }
};

std::string deg(double rad) {
  std::ostringstream o;
  o.precision(4);
  o << kin::rad2deg(rad);
  return o.str();
}

}  // namespace

std::vector<Vec> hull_tangents(const std::vector<Vec>& Q) {
  const int n = static_cast<int>(Q.size()) - 1;
  const double h = 1.0 / n;
  std::vector<Vec> m(n + 1);
  for (int k = 0; k <= n; ++k) {
    if (k >= 2 && k <= n - 2) {   // fourth-order central difference: Hermite error O(h⁴)
      m[k] = (-Q[k + 2] + 8 * Q[k + 1] - 8 * Q[k - 1] + Q[k - 2]) / (12 * h);
    } else if (k == 0) {          // second-order one-sided at the ends
      m[k] = (-3 * Q[0] + 4 * Q[1] - Q[2]) / (2 * h);
    } else if (k == n) {
      m[k] = (3 * Q[n] - 4 * Q[n - 1] + Q[n - 2]) / (2 * h);
    } else {
      m[k] = (Q[k + 1] - Q[k - 1]) / (2 * h);
    }
  }
  // Fritsch–Carlson, per actuator.
  const int dims = static_cast<int>(Q.front().size());
  for (int i = 0; i < dims; ++i) {
    auto delta = [&](int k) { return (Q[k + 1][i] - Q[k][i]) / h; };
    for (int k = 0; k <= n; ++k) {
      const double left = k > 0 ? delta(k - 1) : delta(0);
      const double right = k < n ? delta(k) : delta(n - 1);
      if (left * right <= 0 || m[k][i] * right <= 0 || m[k][i] * left <= 0) m[k][i] = 0;
    }
    for (int k = 0; k < n; ++k) {
      const double d = delta(k);
      if (d == 0) continue;   // both tangents are already 0: the interval is constant
      const double a = m[k][i] / d, b = m[k + 1][i] / d, r2 = a * a + b * b;
      if (r2 > 9) {
        const double t = 3 / std::sqrt(r2);
        m[k][i] = t * a * d;
        m[k + 1][i] = t * b * d;
      }
    }
  }
  return m;
}

std::unique_ptr<const PathGeometry> path_geometry(const kin::Robot& robot, const MotionCommand& cmd, const kin::Pose& start) {
  const SourceLoc& loc = cmd.loc;
  const std::string word(motion_word(cmd.kind));
  // With a `tool` (Modal::tool) the path is one of its TCP, D = tool_offset: the geometry is
  // built from the tool's TCP poses (forward(φ)·D where the arm stands, a taught target's
  // pose·D) and each of its poses G is solved as the description's TCP at G·D⁻¹.
  const std::optional<kin::Pose> tcp = tool_offset(robot, cmd.modal);
  const kin::Pose D = tcp ? *tcp : kin::Pose::Identity();
  auto pose_of = [&](const kin::Position& p, const char* what) {
    kin::Pose T;
    kin::KinResult r = robot.to_pose(p, T);
    if (!r) throw PlanError(PlanError::Kind::Path, loc, word + ": cannot find the pose of the " + what + " (" + std::string(kin::status_name(r.status)) + ")");
    return p.space == kin::Space::Cartesian ? T : kin::Pose(T * D);
  };
  // `start` is the description's TCP where the arm stands (forward(φ)); the path's is start·D.
  const kin::Pose start_tool = start * D;
  if (cmd.points.empty()) throw PlanError(PlanError::Kind::Path, loc, word + " needs a target");
  std::unique_ptr<Geometry> g;
  switch (cmd.kind) {
    case MotionKind::Line:
      g = std::make_unique<Line>(start_tool, pose_of(cmd.points.back(), "target"));
      break;
    case MotionKind::Arc:
      if (cmd.points.size() != 2) throw PlanError(PlanError::Kind::Path, loc, "movec needs a via point and an end point");
      g = std::make_unique<Arc>(start_tool, pose_of(cmd.points[0], "via point").translation(),
                                pose_of(cmd.points[1], "end point"), loc);
      break;
    case MotionKind::Spline: {
      std::vector<kin::Pose> knots{start_tool};
      for (std::size_t i = 0; i < cmd.points.size(); ++i) knots.push_back(pose_of(cmd.points[i], "spline point"));
      g = std::make_unique<Spline>(std::move(knots), loc);
      break;
    }
    case MotionKind::PointToPoint:
    case MotionKind::Carriage:
      throw PlanError(PlanError::Kind::Path, loc, "internal: " + word + " is not a Cartesian path");
  }
  return g;
}

std::shared_ptr<const PathTable> plan_cartesian(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd,
                                                const Vec& from, const Limits& limits) {
  const SourceLoc& loc = cmd.loc;
  const std::string word(motion_word(cmd.kind));
  Vec phi0(robot.num_joints());
  {
    kin::KinResult r = robot.direct(from, phi0);
    if (!r) throw PlanError(PlanError::Kind::Path, loc, word + ": cannot find the joint values of the start (" + std::string(kin::status_name(r.status)) + ")");
  }
  const kin::Pose start = robot.forward(phi0);
  if (cmd.points.empty()) throw PlanError(PlanError::Kind::Path, loc, word + " needs a target");
  const std::unique_ptr<const Geometry> g = path_geometry(robot, cmd, start);
  // With a `tool` the geometry is of its TCP (D = tool_offset); each of its poses G is solved
  // as the description's TCP at G·D⁻¹.
  const std::optional<kin::Pose> tcp = tool_offset(robot, cmd.modal);
  const kin::Pose D_inv = tcp ? kin::Pose(tcp->inverse(Eigen::Isometry)) : kin::Pose::Identity();

  kin::InverseOptions opt;
  opt.loading = cmd.modal.loading;
  opt.data = &data;
  // The redundant roll φ7 (UPSarm, §3.3): the loading mode's 0 or π at a Cartesian target, the
  // target's own value at a taught (actuator or joint) one, interpolated along the path from
  // where the arm stands — so a line may start at a taught position such as Listing 2's E
  // (φ7 = 1.2°). A path cannot carry the arm from one loading mode to the other.
  const int roll = robot.loading_joint();
  const bool has_roll = roll >= 0;
  double roll0 = 0, roll1 = 0;
  if (has_roll) {
    roll0 = phi0[roll];
    roll1 = cmd.modal.loading == kin::LoadingMode::Top ? kin::kPi : 0.0;
    const kin::Position& target = cmd.points.back();
    if (target.space != kin::Space::Cartesian) {
      Vec pj(robot.num_joints());
      kin::InverseOptions o;
      o.loading = cmd.modal.loading;
      o.data = &data;
      if (robot.to_joint(target, from, o, pj)) roll1 = pj[roll];
    }
    if ((std::cos(roll0) < 0) != (std::cos(roll1) < 0) || (std::cos(roll0) < 0) != (cmd.modal.loading == kin::LoadingMode::Top))
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path would change the loading mode (joint " + std::to_string(roll + 1) + " from " + deg(roll0) + " to " + deg(roll1) +
                               " deg); a Cartesian path cannot change configuration — move there point-to-point");
    opt.phi7 = roll1;
  }
  // Plan-phase solution at the end (Eq. 31-32), then Eq. 33 along the path.
  const kin::Pose end = g->at(1.0) * D_inv;   // the description's TCP there
  Vec phi_end(robot.num_joints());
  {
    opt.seed = &phi0;
    kin::KinResult r = robot.inverse(end, opt, phi_end);
    if (!r) {
      std::string why(kin::status_name(r.status));
      if (!r.detail.empty()) why += ": " + std::string(r.detail);
      throw PlanError(PlanError::Kind::Path, loc, word + ": the end of the path cannot be reached (" + why + ")");
    }
  }
  // P_z of Eq. 25: the wrist point in the base frame.
  auto pz = [&](const kin::Pose& T) {
    return (robot.info().base.inverse(Eigen::Isometry) * T * robot.info().tool.inverse(Eigen::Isometry)).translation().z();
  };
  opt.path = kin::InverseOptions::PathContext{phi0[0], phi_end[0], pz(start), pz(end)};

  const int nodes = std::clamp(static_cast<int>(std::ceil(std::max(g->length / 0.25, g->turn / kin::deg2rad(0.5)))), 32, 4096) + 1;
  auto table = std::make_shared<PathTable>();
  table->q.reserve(nodes);
  Vec phi = phi0, offset;
  Vec q(robot.num_actuators());
  for (int k = 0; k < nodes; ++k) {
    const double s = static_cast<double>(k) / (nodes - 1);
    Vec sol(robot.num_joints());
    opt.seed = &phi;
    if (has_roll) opt.phi7 = roll0 + s * (roll1 - roll0);
    kin::KinResult r = robot.inverse(tcp ? kin::Pose(g->at(s) * D_inv) : g->at(s), opt, sol);
    if (!r) {
      std::string why(kin::status_name(r.status));
      if (!r.detail.empty()) why += ": " + std::string(r.detail);
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path leaves the reachable space at " + std::to_string(static_cast<int>(std::round(100 * s))) +
                               " % of its length (" + why + ")");
    }
    if (k == 0) {
      // The path's own redundancy resolution may differ from how the arm stands (e.g. φ7
      // not exactly 0): fade the difference out linearly along the path, if it is small.
      offset = phi0 - sol;
      for (int i = 0; i < offset.size(); ++i) {
        const bool angular = robot.info().joints[i].unit == kin::Unit::Degree;
        if (std::abs(offset[i]) > (angular ? kin::deg2rad(5.0) : 1.0))
          throw PlanError(PlanError::Kind::Path, loc, word + ": the arm's configuration at the start differs from the path's (joint " +
                                   std::to_string(i + 1) + " by " + (angular ? deg(offset[i]) + " deg" : std::to_string(offset[i]) + " in") +
                                   "); a straight-line path cannot change configuration — move there point-to-point first");
      }
    }
    // Branch continuity: a jump between neighbouring nodes is a configuration change.
    if (k > 0) {
      for (int i = 0; i < sol.size(); ++i) {
        const bool angular = robot.info().joints[i].unit == kin::Unit::Degree;
        if (angular && std::abs(sol[i] - phi[i]) > kin::deg2rad(20.0))
          throw PlanError(PlanError::Kind::Path, loc, word + ": the path needs a configuration change at " + std::to_string(static_cast<int>(std::round(100 * s))) +
                                   " % of its length (joint " + std::to_string(i + 1) + " jumps by " + deg(sol[i] - phi[i]) +
                                   " deg): it cannot be tracked; choose another path");
      }
    }
    phi = sol;
    Vec faded = sol + (1.0 - s) * offset;
    const int pct = static_cast<int>(std::round(100 * s));
    const int j = limits.snap_joints(faded);
    if (j >= 0)
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path leaves the limits of joint " + std::to_string(j + 1) + " (" + robot.info().joints[j].name +
                               ") at " + std::to_string(pct) + " % of its length");
    kin::KinResult ri = robot.indirect(faded, q);
    if (!ri) throw PlanError(PlanError::Kind::Path, loc, word + ": no actuator values for the path at " + std::to_string(pct) + " % (" + std::string(kin::status_name(ri.status)) + ")");
    if (k == 0) q = from;   // exactly where the arm is (not snapped: plan() checks it as tick 0)
    const int a = k == 0 ? -1 : limits.snap_actuators(q);
    if (a >= 0) {
      const auto& spec = robot.info().actuators[a];
      if (k == nodes - 1) throw PlanError(PlanError::Kind::Path, loc, text::beyond_limit("actuator", a, spec, q[a]));
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path leaves the limits of actuator " + std::to_string(a + 1) + " (" + spec.name + ") at " +
                               std::to_string(pct) + " % of its length: " + text::value(spec.unit, q[a]) + " is outside [" +
                               text::value(spec.unit, spec.min) + ", " + text::value(spec.unit, spec.max) + "]");
    }
    table->q.push_back(q);
    // The tool's rates here (central differences of the programmed path, one-sided at the ends).
    const double e = 1e-6, sa = std::max(0.0, s - e), sb = std::min(1.0, s + e);
    const kin::Pose Ta = g->at(sa), Tb = g->at(sb);
    table->lin.push_back((Tb.translation() - Ta.translation()).norm() / (sb - sa));
    table->ang.push_back(angle_between(Ta.linear(), Tb.linear()) / (sb - sa));
  }
  for (double v : table->lin) table->max_lin = std::max(table->max_lin, v);
  for (double v : table->ang) table->max_ang = std::max(table->max_ang, v);
  table->dq = hull_tangents(table->q);
  table->rate = Vec::Zero(robot.num_actuators());
  for (const Vec& m : table->dq) table->rate = table->rate.cwiseMax(m.cwiseAbs());
  return table;
}

}  // namespace ups::plan

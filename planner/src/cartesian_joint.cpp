// Combined Cartesian-joint paths (`enable cartesianjoint`; Cheng §4.2: "the path planning
// and trajectory generation for the wrist can be performed using the point-to-point motion
// scheme ... Once the wrist joint solutions for φ8, φ9, and φ10 are obtained, the effective
// joint values φ1, φ2, ..., φ7 then can be obtained according to the prescribed path for the
// TCP"; §8). The paper cites the solution (Cheng et al., 1991) without giving it; this is the
// project's derivation.
//
// With the segment's one normalised law s(t) ∈ [0, 1] (§4.1, ups/planner.hpp) and the path's
// geometry p(s) (line, arc, spline: the positions of cartesian.cpp's geometries; their
// orientations are not used):
//
//   wrist, point-to-point in joint space:  w(s) = w0 + s·(w1 − w0),  w = (φ8, φ9, φ10)
//     w0 from where the arm stands, w1 the target's (its joints for a taught target; for a
//     pose, the plan-phase inverse of §3.3 at the target with the target's roll below);
//   the roll φ7(s) = φ7,0 + s·(φ7,1 − φ7,0), φ7,1 the loading mode's 0 or π (or a taught
//     target's own φ7), as for every Cartesian path (cartesian.cpp); a path may not change the
//     loading mode;
//   the arm, φ1..φ6 from the TCP's position p(s) with the wrist w(s) given (kin::
//     InverseOptions::wrist): Eqs. 27–36 for the point r = P_10^7 + R_10^7(w(s))·t of frame 7,
//     Eq. 31 as φ1 = clamp(P_z − (r_x s7 + r_y c7)) — joint 2 locked wherever the TCP's height
//     allows — and Eq. 37's share of the telescope. (Eq. 33 is not used: it interpolates φ1 in
//     P_z, which is not what keeps joint 2 locked when the wrist moves the TCP relative to
//     frame 7; Eq. 31 at every node is continuous, a clamp of a continuous height.)
//
// So the TCP is on the path at every node, the wrist joints are on the point-to-point law, and
// the end of the path is the target's configuration. The orientation in between is whatever
// the arm and the wrist give: that is the point of the motion, which needs no orientation
// interpolation, so it cannot meet the wrist singularity φ9 = 0 unless the wrist's own
// straight line in joint space does, and it moves the wrist only from its start to its end.
//
// Nodes. The path is timed like any Cartesian path (plan(): the time law on the largest
// tangent of a table with uniform nodes, stretched until every tick and three times inside
// each are within the programmed limits, Limits::usage). Then the table is rebuilt with a
// node at s_k = s(k·T_t) for every tick k = 0..N of that law: every set point the segment
// sends is then an exact solution (the TCP on the path to the round-off of the kinematics),
// not an interpolation. Between ticks the curve is the C1 Hermite of path.hpp through the
// nodes, with tangents by three-point differences on the non-uniform nodes,
//   m_k = −h1/(h0(h0+h1))·Q_{k−1} + (h1−h0)/(h0·h1)·Q_k + h0/(h1(h0+h1))·Q_{k+1},
// (h0, h1 the intervals left and right; one-sided three-point ones at the ends), and the same
// Fritsch–Carlson limiter, so every actuator stays between its two node values on each
// interval. If the rebuilt curve uses more than the programmed limits anywhere (it is the same
// curve to the interpolation error, so this is rare), the slew is lengthened by the excess and
// the nodes are placed again. A segment may have at most kMaxTicks ticks.
//
// Tool speeds and time-optimal timing. `linearspeed` bounds the TCP by its rate along the
// geometry, |dp/ds| (as for every path); `angularspeed` by the rate of turn of the orientation
// the arm and the wrist give, |dθ/ds| from the nodes' orientations (neighbour to neighbour).
// Under `enable timeoptimal` a combined path keeps the paper's law (planner.cpp): its nodes
// are placed at the ticks of that law, and a time-optimal profile proven on the uniform table
// would not carry its proof over to the rebuilt curve.
#include "cartesian_joint.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "text.hpp"

namespace ups::plan {

namespace {

constexpr int kMaxTicks = 50000;   // 26.7 minutes of 32 ms ticks: the nodes' memory stays a few MB

std::string deg(double rad) {
  std::ostringstream o;
  o.precision(4);
  o << kin::rad2deg(rad);
  return o.str();
}

std::string why(const kin::KinResult& r, const kin::Robot& robot) {
  std::string w(kin::status_name(r.status));
  if (!r.detail.empty()) w += ": " + std::string(r.detail);
  if (r.status == kin::KinStatus::OutOfLimits && r.axis >= 0 && r.axis < robot.num_joints())
    w += " of joint " + std::to_string(r.axis + 1) + " (" + robot.info().joints[r.axis].name + ")";
  return w;
}

}  // namespace

void PathTable::eval_nonuniform(double s, double sd, double sdd, Vec& qq, Vec& qd, Vec& qdd) const {
  const int n = static_cast<int>(q.size()) - 1;
  s = std::clamp(s, 0.0, 1.0);
  int k = static_cast<int>(std::upper_bound(node_s.begin(), node_s.end(), s) - node_s.begin()) - 1;
  k = std::clamp(k, 0, n - 1);
  const double h = node_s[k + 1] - node_s[k];
  const double u = (s - node_s[k]) / h;   // 0 exactly on node k: the node's value exactly
  const double u2 = u * u, u3 = u2 * u;
  const Vec &p0 = q[k], &p1 = q[k + 1], &m0 = dq[k], &m1 = dq[k + 1];
  const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
  const double d00 = 6 * u2 - 6 * u, d10 = 3 * u2 - 4 * u + 1, d01 = -6 * u2 + 6 * u, d11 = 3 * u2 - 2 * u;
  const double e00 = 12 * u - 6, e10 = 6 * u - 4, e01 = -12 * u + 6, e11 = 6 * u - 2;
  qq = h00 * p0 + (h10 * h) * m0 + h01 * p1 + (h11 * h) * m1;
  qq = qq.cwiseMax(p0.cwiseMin(p1)).cwiseMin(p0.cwiseMax(p1));
  const Vec d1 = (d00 * p0 + (d10 * h) * m0 + d01 * p1 + (d11 * h) * m1) / h;
  const Vec d2 = (e00 * p0 + (e10 * h) * m0 + e01 * p1 + (e11 * h) * m1) / (h * h);
  qd = d1 * sd;
  qdd = d2 * (sd * sd) + d1 * sdd;
}

std::vector<Vec> hull_tangents(const std::vector<Vec>& Q, const std::vector<double>& s) {
  const int n = static_cast<int>(Q.size()) - 1;
  std::vector<Vec> m(n + 1);
  auto three_point = [&](int k, int a) {   // derivative at node k from nodes a, a+1, a+2
    const double x0 = s[a], x1 = s[a + 1], x2 = s[a + 2], x = s[k];
    // Derivative of the Lagrange parabola through the three nodes, at x.
    const double l0 = (2 * x - x1 - x2) / ((x0 - x1) * (x0 - x2));
    const double l1 = (2 * x - x0 - x2) / ((x1 - x0) * (x1 - x2));
    const double l2 = (2 * x - x0 - x1) / ((x2 - x0) * (x2 - x1));
    return Vec(l0 * Q[a] + l1 * Q[a + 1] + l2 * Q[a + 2]);
  };
  if (n == 1) {
    m[0] = m[1] = (Q[1] - Q[0]) / (s[1] - s[0]);
  } else {
    for (int k = 0; k <= n; ++k) m[k] = three_point(k, std::clamp(k - 1, 0, n - 2));
  }
  const int dims = static_cast<int>(Q.front().size());
  for (int i = 0; i < dims; ++i) {   // Fritsch–Carlson, as hull_tangents for uniform nodes
    auto delta = [&](int k) { return (Q[k + 1][i] - Q[k][i]) / (s[k + 1] - s[k]); };
    for (int k = 0; k <= n; ++k) {
      const double left = k > 0 ? delta(k - 1) : delta(0);
      const double right = k < n ? delta(k) : delta(n - 1);
      if (left * right <= 0 || m[k][i] * right <= 0 || m[k][i] * left <= 0) m[k][i] = 0;
    }
    for (int k = 0; k < n; ++k) {
      const double d = delta(k);
      if (d == 0) continue;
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

std::shared_ptr<const PathTable> plan_cartesian_joint(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd,
                                                      const Vec& from, const Limits& limits, const std::vector<double>* nodes) {
  const SourceLoc& loc = cmd.loc;
  const std::string word = std::string(motion_word(cmd.kind)) + " (cartesianjoint)";
  const int w = robot.wrist_joint();
  if (w < 0 || w + 3 > robot.num_joints())
    throw PlanError(PlanError::Kind::Path, loc, std::string(motion_word(cmd.kind)) +
                             ": enable cartesianjoint needs a robot whose inverse kinematics places the TCP with a given "
                             "wrist (the UPSarm's); this robot's cannot");
  if (cmd.modal.tool)
    throw PlanError(PlanError::Kind::Path, loc, word + ": a path with a run-time `tool` is not supported with "
                                                   "enable cartesianjoint (the combined solution places the description's "
                                                   "TCP); disable cartesianjoint or leave the tool to the description");
  Vec phi0(robot.num_joints());
  {
    kin::KinResult r = robot.direct(from, phi0);
    if (!r) throw PlanError(PlanError::Kind::Path, loc, word + ": cannot find the joint values of the start (" + why(r, robot) + ")");
  }
  const kin::Pose start = robot.forward(phi0);
  const std::unique_ptr<const PathGeometry> g = path_geometry(robot, cmd, start);

  // The roll φ7 (UPSarm, §3.3), as for every Cartesian path.
  kin::InverseOptions opt;
  opt.loading = cmd.modal.loading;
  opt.data = &data;
  const int roll = robot.loading_joint();
  const bool has_roll = roll >= 0;
  double roll0 = 0, roll1 = 0;
  const kin::Position& target = cmd.points.back();
  Vec phi_target(robot.num_joints());
  bool taught = false;
  if (target.space != kin::Space::Cartesian) {
    kin::InverseOptions o;
    o.loading = cmd.modal.loading;
    o.data = &data;
    kin::KinResult r = robot.to_joint(target, from, o, phi_target);
    if (!r) throw PlanError(PlanError::Kind::Path, loc, word + ": cannot find the joint values of the target (" + why(r, robot) + ")");
    taught = true;
  }
  if (has_roll) {
    roll0 = phi0[roll];
    roll1 = taught ? phi_target[roll] : cmd.modal.loading == kin::LoadingMode::Top ? kin::kPi : 0.0;
    if ((std::cos(roll0) < 0) != (std::cos(roll1) < 0) || (std::cos(roll0) < 0) != (cmd.modal.loading == kin::LoadingMode::Top))
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path would change the loading mode (joint " + std::to_string(roll + 1) + " from " + deg(roll0) +
                               " to " + deg(roll1) + " deg); a Cartesian path cannot change configuration — move there point-to-point");
  }
  // The wrist's target: a taught target's own joints; for a pose, the plan-phase inverse
  // (§3.3) at the end of the path. The wrist moves in joint space, so it may change its branch
  // (the sign of φ9) where its limits allow.
  const kin::Pose end = g->at(1.0);
  if (!taught) {
    kin::InverseOptions o = opt;
    o.seed = &phi0;
    if (has_roll) o.phi7 = roll1;
    kin::KinResult r = robot.inverse(end, o, phi_target);
    if (r.status == kin::KinStatus::ConfigurationChange && r.axis != roll) {
      o.seed = nullptr;
      r = robot.inverse(end, o, phi_target);
    }
    if (!r) throw PlanError(PlanError::Kind::Path, loc, word + ": the end of the path cannot be reached (" + why(r, robot) + ")");
  }
  const Eigen::Vector3d w0(phi0[w], phi0[w + 1], phi0[w + 2]);
  const Eigen::Vector3d w1(phi_target[w], phi_target[w + 1], phi_target[w + 2]);

  std::vector<double> uniform;
  if (!nodes) {
    const double turn = (w1 - w0).cwiseAbs().maxCoeff();
    const int n = std::clamp(static_cast<int>(std::ceil(std::max(g->length / 0.25, turn / kin::deg2rad(0.5)))), 32, 4096) + 1;
    uniform.resize(n);
    for (int k = 0; k < n; ++k) uniform[k] = static_cast<double>(k) / (n - 1);
    nodes = &uniform;
  }
  const int count = static_cast<int>(nodes->size());
  auto table = std::make_shared<PathTable>();
  table->q.reserve(count);
  std::vector<Eigen::Matrix3d> turn;   // the tool's orientation at the nodes (for angularspeed)
  turn.reserve(count);
  Vec phi = phi0, offset;
  Vec q(robot.num_actuators());
  for (int k = 0; k < count; ++k) {
    const double s = (*nodes)[k];
    const int pct = static_cast<int>(std::round(100 * s));
    Vec sol(robot.num_joints());
    opt.seed = &phi;
    opt.wrist = w0 + s * (w1 - w0);
    if (has_roll) opt.phi7 = roll0 + s * (roll1 - roll0);
    kin::KinResult r = robot.inverse(g->at(s), opt, sol);
    if (!r)
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path leaves the reachable space at " + std::to_string(pct) + " % of its length (" + why(r, robot) + ")");
    if (k == 0) {
      // Where the arm stands may differ a little from the path's redundancy resolution (Eq.
      // 37's share of the telescope, joint 2): faded out along the path as for every path.
      offset = phi0 - sol;
      for (int i = 0; i < offset.size(); ++i) {
        const bool angular = robot.info().joints[i].unit == kin::Unit::Degree;
        if (std::abs(offset[i]) > (angular ? kin::deg2rad(5.0) : 1.0))
          throw PlanError(PlanError::Kind::Path, loc, word + ": the arm's configuration at the start differs from the path's (joint " + std::to_string(i + 1) +
                                   " by " + (angular ? deg(offset[i]) + " deg" : std::to_string(offset[i]) + " in") +
                                   "); a Cartesian path cannot change configuration — move there point-to-point first");
      }
    } else {
      for (int i = 0; i < sol.size(); ++i) {
        const bool angular = robot.info().joints[i].unit == kin::Unit::Degree;
        if (angular && std::abs(sol[i] - phi[i]) > kin::deg2rad(20.0))
          throw PlanError(PlanError::Kind::Path, loc, word + ": the path needs a configuration change at " + std::to_string(pct) + " % of its length (joint " +
                                   std::to_string(i + 1) + " jumps by " + deg(sol[i] - phi[i]) + " deg): it cannot be tracked; choose another path");
      }
    }
    phi = sol;
    Vec faded = sol + (1.0 - s) * offset;
    const int j = limits.snap_joints(faded);
    if (j >= 0)
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path leaves the limits of joint " + std::to_string(j + 1) + " (" + robot.info().joints[j].name +
                               ") at " + std::to_string(pct) + " % of its length");
    kin::KinResult ri = robot.indirect(faded, q);
    if (!ri) throw PlanError(PlanError::Kind::Path, loc, word + ": no actuator values for the path at " + std::to_string(pct) + " % (" + why(ri, robot) + ")");
    if (k == 0) q = from;   // exactly where the arm is
    const int a = k == 0 ? -1 : limits.snap_actuators(q);
    if (a >= 0) {
      const auto& spec = robot.info().actuators[a];
      if (k == count - 1) throw PlanError(PlanError::Kind::Path, loc, text::beyond_limit("actuator", a, spec, q[a]));
      throw PlanError(PlanError::Kind::Path, loc, word + ": the path leaves the limits of actuator " + std::to_string(a + 1) + " (" + spec.name + ") at " +
                               std::to_string(pct) + " % of its length: " + text::value(spec.unit, q[a]) + " is outside [" +
                               text::value(spec.unit, spec.min) + ", " + text::value(spec.unit, spec.max) + "]");
    }
    table->q.push_back(q);
    // The tool's rates (linearspeed, angularspeed): |dp/ds| of the path's geometry (central
    // differences, one-sided at the ends); the orientation is what the arm and the wrist give.
    const double e = 1e-6, sa = std::max(0.0, s - e), sb = std::min(1.0, s + e);
    table->lin.push_back((g->at(sb).translation() - g->at(sa).translation()).norm() / (sb - sa));
    turn.push_back(robot.forward(faded).linear());
  }
  // |dθ/ds| at node k from its neighbours' orientations (one-sided at the ends).
  for (int k = 0; k < count; ++k) {
    const int a = std::max(0, k - 1), b = std::min(count - 1, k + 1);
    const double ds = (*nodes)[b] - (*nodes)[a];
    table->ang.push_back(ds > 0 ? Eigen::AngleAxisd(Eigen::Matrix3d(turn[a].transpose() * turn[b])).angle() / ds : 0.0);
  }
  for (double v : table->lin) table->max_lin = std::max(table->max_lin, v);
  for (double v : table->ang) table->max_ang = std::max(table->max_ang, v);
  if (nodes == &uniform) {
    table->dq = hull_tangents(table->q);
  } else {
    table->node_s = *nodes;
    table->dq = hull_tangents(table->q, table->node_s);
  }
  table->rate = Vec::Zero(robot.num_actuators());
  for (const Vec& m : table->dq) table->rate = table->rate.cwiseMax(m.cwiseAbs());
  return table;
}

void place_nodes_at_ticks(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from,
                          const Limits& absolute, const Limits& programmed, Segment& seg) {
  for (int iter = 0;; ++iter) {
    const int n = seg.law.total_ticks();
    if (n > kMaxTicks) {
      std::ostringstream o;
      o << motion_word(cmd.kind) << " (cartesianjoint): the motion would take " << n << " ticks (" << n * seg.law.tick
        << " s); a combined Cartesian-joint path may take at most " << kMaxTicks << " ticks";
      throw PlanError(PlanError::Kind::Path, cmd.loc, o.str());
    }
    std::vector<double> nodes(n + 1);
    for (int k = 0; k <= n; ++k) {
      double s, sd, sdd;
      seg.law.eval(k * seg.law.tick, s, sd, sdd);   // the very s each tick will be sampled at
      nodes[k] = std::clamp(s, 0.0, 1.0);
    }
    nodes.front() = 0.0;
    nodes.back() = 1.0;
    seg.path = plan_cartesian_joint(robot, data, cmd, from, absolute, &nodes);
    seg.q1 = seg.path->end();
    bool within = true;
    const double over = path_usage(seg, programmed, within);
    if (within) return;
    if (iter == 20)
      throw PlanError(PlanError::Kind::Path, cmd.loc, std::string(motion_word(cmd.kind)) +
                                   " (cartesianjoint): cannot time the path within the programmed speed and acceleration");
    // Lower the peak rate by the excess: ṡ_peak = 1/(T·(Na/2 + Ns + Nd/2)).
    const double half = seg.law.accel_ticks / 2.0 + seg.law.slew_ticks + seg.law.decel_ticks / 2.0;
    const double want = half * std::max(over, 1.0) * 1.01;
    seg.law.slew_ticks = std::max(seg.law.slew_ticks + 1,
                                  static_cast<int>(std::ceil(want - (seg.law.accel_ticks + seg.law.decel_ticks) / 2.0)));
  }
}

}  // namespace ups::plan

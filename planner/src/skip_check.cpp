// Checks of a point-to-point segment with proven step bounds. The laws, their proofs and
// where each applies: skip_check.hpp.
#include "skip_check.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ups::plan {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

// The set point at tick k: at rest before tick 0 (the probe of a walk from rest).
struct Sampler {
  const Segment& seg;
  void at(int k, Vec& q, Vec& qd, Vec& qdd) const { seg.eval(k * seg.law.tick, q, qd, qdd); }
};

// 1. The actuator-space rules at ticks 1..N−1, and the steps into them and into N, from the
// law's closed forms (skip_check.hpp). True when every rule holds with its margin.
bool actuators_proven(const Segment& seg, const Limits& limits) {
  const TimeLaw& law = seg.law;
  if (law.accel_ticks < 1 || law.decel_ticks < 1) return false;
  // Travel: the hull of q0 and q1 is inside it only if both ends are.
  if (limits.check_position(seg.q0) || limits.check_position(seg.q1)) return false;
  const double T = law.tick, V = law.peak_rate();
  const double ka = law.accel_profile == Profile::Sinusoidal ? kin::kPi / 2 : 1.0;
  const double kd = law.decel_profile == Profile::Sinusoidal ? kin::kPi / 2 : 1.0;
  const double Sa = ka * V / (law.accel_ticks * T), Sd = kd * V / (law.decel_ticks * T);
  const double lim = 1 + Limits::kRelativeTolerance;
  const Vec &Vm = limits.vmax(), &Am = limits.amax(), &Dm = limits.dmax();
  for (int i = 0; i < seg.q0.size(); ++i) {
    const double D = std::abs(seg.q1[i] - seg.q0[i]);
    if (D == 0) continue;
    const double v = D * V, a = D * Sa, d = D * Sd;
    if (!(v * (1 + 8 * kEps) <= Vm[i] * lim)) return false;
    if (!(a * (1 + 8 * kEps) <= Am[i] * lim)) return false;
    if (!(d * (1 + 8 * kEps) <= Dm[i] * lim)) return false;
    const double step_round = 16 * kEps * v / T;
    if (!(a + step_round <= Am[i] * lim) || !(d + step_round <= Dm[i] * lim)) return false;
    const double M = std::max(Am[i], Dm[i]);
    const double pos_round =
        64 * kEps * (std::abs(seg.q0[i]) + std::abs(seg.q1[i]) + D + T * v);
    if (!(std::max(a, d) * T * T / 8 + pos_round <= M * T * T / 4)) return false;
  }
  return true;
}

// The Euclidean distance from p to a box (0 inside).
double distance_to_box(const Eigen::Vector3d& p, const kin::Box& b) {
  const Eigen::Vector3d c = p.cwiseMax(b.min).cwiseMin(b.max);
  return (p - c).norm();
}


// The TCP of φ as Limits::check computes it: a run-time tool's, raised by the carriage.
Eigen::Vector3d tcp_of(const kin::Robot& robot, const Limits& limits, const Vec& phi, double carriage) {
  const auto& D = limits.tcp_offset();
  return (D ? Eigen::Vector3d((robot.forward(phi) * *D).translation()) : Eigen::Vector3d(robot.forward(phi).translation())) +
         Eigen::Vector3d(0, 0, carriage);
}

// 0. Between two evaluated ticks a and b of the segment (skip_check.hpp, step 0): the joints
// by the kinematics' enclosure between both ends, the TCP inside the ellipsoid of the points
// within a path length ℓ of both ends' TCPs. True when every tick strictly between a and b,
// and every chord between two of them, is proven.
struct End {
  int k;
  Vec q, phi;
  Eigen::Vector3d p;
};
bool proven_between(const kin::Robot& robot, const End& a, const End& b, bool space, double tool,
                    Vec& lo, Vec& hi, Vec& tv, Vec& rate) {
  if (!robot.direct_enclosure_between(a.q, a.phi, b.q, b.phi, lo, hi, tv)) return false;
  const auto& info = robot.info();
  const auto& joints = info.joints;
  for (int j = 0; j < lo.size(); ++j)
    if (!(lo[j] >= joints[j].min - Limits::kJointTolerance && hi[j] <= joints[j].max + Limits::kJointTolerance)) return false;
  if (!space) return true;
  if (!robot.tcp_rate_bounds(lo, hi, rate)) return false;
  // Every TCP between the ends lies on a path from a.p to b.p of length at most ℓ, so in
  // the ellipsoid |x − a.p| + |x − b.p| ≤ ℓ (convex: it holds every chord between two ticks).
  double ell = 1e-10;
  for (int j = 0; j < lo.size(); ++j) ell += (rate[j] + tool) * tv[j];
  const Eigen::Vector3d c = 0.5 * (a.p + b.p), f = 0.5 * (b.p - a.p);
  const double half = 0.5 * ell, fn = f.norm();
  if (!(half >= fn)) return false;   // the bound is below the chord itself: not a bound here
  if (info.workspace) {
    // The ellipsoid's reach along axis e: c·e ± √(half²·(u·e)² + minor²·(1 − (u·e)²)).
    const double minor2 = half * half - fn * fn;
    const kin::Box& w = *info.workspace;
    for (int k = 0; k < 3; ++k) {
      const double u = fn > 0 ? f[k] / fn : 0.0;
      const double ext = std::sqrt(half * half * u * u + minor2 * (1 - u * u)) * (1 + 1e-12) + 1e-12 * (1 + c.norm());
      if (!(c[k] - ext >= w.min[k] - Limits::kSpaceTolerance && c[k] + ext <= w.max[k] + Limits::kSpaceTolerance))
        return false;
    }
  }
  // An obstacle: the distance to a box is 1-Lipschitz, so along the path it is at least
  // (d(a) + d(b) − ℓ)/2.
  for (const kin::Box& o : info.obstacles)
    if (!(distance_to_box(a.p, o) + distance_to_box(b.p, o) > ell * (1 + 1e-12) + 1e-9)) return false;
  return true;
}
}  // namespace

std::optional<Violation> check_ticks_dense(const Segment& seg, const Limits& limits) {
  const int n = seg.law.total_ticks();
  Vec q, qd, qdd;
  Limits::Probe probe = Limits::Probe::after(Vec::Zero(seg.q0.size()));
  probe.carriage = seg.c0;   // the arm moves while the carriage is at rest
  for (int k = 0; k <= n; ++k) {
    seg.eval(k * seg.law.tick, q, qd, qdd);
    if (auto v = limits.check(q, qd, qdd, probe)) {
      v->index = k;
      return v;
    }
  }
  return std::nullopt;
}

std::optional<Violation> check_ticks_fast(const Segment& seg, const Limits& limits, SkipStats* stats) {
  SkipStats local;
  SkipStats& st = stats ? *stats : local;
  st.anchors = 0;
  st.tries = 0;
  st.dense = false;
  st.proven.clear();
  const kin::Robot& robot = limits.robot();
  const kin::RobotInfo& info = robot.info();
  const int n = seg.law.total_ticks();
  const bool space = info.workspace || !info.obstacles.empty();
  const int nj = robot.num_joints();
  Vec rate, jlo(nj), jhi(nj);   // |∂p/∂φ_j| bounds (over the joint limits here, to see there are some)
  for (int j = 0; j < nj; ++j) jlo[j] = info.joints[j].min, jhi[j] = info.joints[j].max;
  const bool applies = seg.kind == MotionKind::PointToPoint && !seg.optimal && !seg.path && n >= 2 &&
                       seg.c0 == seg.c1 && (!space || robot.tcp_rate_bounds(jlo, jhi, rate)) &&
                       actuators_proven(seg, limits);
  if (!applies) {
    st.dense = true;
    return check_ticks_dense(seg, limits);
  }
  // A run-time tool: its TCP is up to |D| farther from every axis (a prismatic joint's 1 needs
  // none: still a bound).
  const double tool = space && limits.tcp_offset() ? limits.tcp_offset()->translation().norm() : 0.0;
  const Sampler S{seg};
  Vec q, qd, qdd, qa, qm, plo, phi_hi;
  Limits::Probe probe = Limits::Probe::after(Vec::Zero(seg.q0.size()));
  probe.carriage = seg.c0;
  // Anchor 0: the check's own walk from rest.
  S.at(0, q, qd, qdd);
  ++st.anchors;
  if (auto v = limits.check(q, qd, qdd, probe)) {
    v->index = 0;
    return v;
  }
  if (!probe.seeded || (space && !probe.has_tcp)) {   // no joints or TCP to start from: dense
    st.dense = true;
    return check_ticks_dense(seg, limits);
  }
  qa = q;
  Vec phia = probe.phi;
  Eigen::Vector3d pa = probe.tcp;
  const auto& joints = info.joints;
  // 0. The whole segment from its two ends, bisected a few times where that falls short.
  {
    Limits::Probe pn = probe;
    S.at(n - 1, q, qd, qdd);
    pn.has_prev = pn.has_q = true;
    pn.qd_prev = qd;
    pn.q_prev = q;
    pn.has_tcp = false;   // the chord into tick N: proven below with the rest
    pn.count = n;
    S.at(n, qm, qd, qdd);
    ++st.anchors;
    const std::optional<Violation> at_n = limits.check(qm, qd, qdd, pn);
    if (!at_n && pn.seeded && (!space || pn.has_tcp)) {
      // Intervals to prove, left to right; each evaluated tick in between costs a direct and a
      // forward map.
      std::vector<End> ends;   // a stack: the next interval is [ends.back() of done, top]
      End first{0, qa, phia, pa}, last{n, qm, pn.phi, space ? pn.tcp : Eigen::Vector3d::Zero()};
      Vec lo, hi, tv, r;
      std::vector<std::pair<int, int>> done;
      std::vector<End> todo{last};
      End from = first;
      int evaluations = 0;
      bool ok = true;
      while (ok && !todo.empty()) {
        const End& to = todo.back();
        if (proven_between(robot, from, to, space, tool, lo, hi, tv, r)) {
          done.emplace_back(from.k, to.k);
          from = to;
          todo.pop_back();
          continue;
        }
        if (to.k - from.k < 2 || evaluations == 8) {
          ok = false;
          break;
        }
        End mid;
        mid.k = (from.k + to.k) / 2;
        S.at(mid.k, mid.q, qd, qdd);
        ++evaluations;
        ++st.anchors;
        if (!robot.direct(mid.q, mid.phi, &from.phi)) {
          ok = false;
          break;
        }
        if (space) mid.p = tcp_of(robot, limits, mid.phi, seg.c0);
        todo.push_back(std::move(mid));
      }
      if (ok) {
        st.tries += static_cast<int>(done.size());
        if (st.keep_intervals) st.proven = done;
        return std::nullopt;
      }
    }
    // Not proven this way (or tick N itself fails): the walk below finds the first violation.
  }
  int k = 0, step = n;
  while (k < n) {
    int m = k;   // the last tick proven from anchor k
    bool enclosed = false, first = true;
    for (int s = std::min(step, n - k); s >= 1; s = s > 4 ? s - (s + 3) / 4 : s / 2, first = false) {
      const int t = k + s;
      ++st.tries;
      S.at(t, qm, qd, qdd);
      // Ticks k..t lie on the straight segment from q(k) to q(t) (q = q0 + (q1 − q0)·s, s
      // non-decreasing; the hull clamp moves a sample off it by round-off only).
      if (!robot.direct_enclosure_line(qa, phia, qm, plo, phi_hi)) continue;
      bool ok = plo.size() == nj && phi_hi.size() == nj;
      for (int j = 0; ok && j < nj; ++j)
        ok = plo[j] >= joints[j].min - Limits::kJointTolerance && phi_hi[j] <= joints[j].max + Limits::kJointTolerance;
      if (ok && space) {
        double rho = 1e-10;
        if (!robot.tcp_rate_bounds(plo, phi_hi, rate)) continue;   // over the enclosure: valid there
        for (int j = 0; j < nj; ++j) rho += (rate[j] + tool) * std::max(phi_hi[j] - phia[j], phia[j] - plo[j]);
        if (info.workspace) {
          const kin::Box& w = *info.workspace;
          for (int c = 0; ok && c < 3; ++c)
            ok = pa[c] - rho >= w.min[c] - Limits::kSpaceTolerance && pa[c] + rho <= w.max[c] + Limits::kSpaceTolerance;
        }
        for (std::size_t b = 0; ok && b < info.obstacles.size(); ++b) ok = distance_to_box(pa, info.obstacles[b]) > rho;
      }
      if (!ok) continue;
      m = t;
      enclosed = true;
      break;
    }
    const int next = m > k ? m : k + 1;
    if (m > k) {
      if (st.keep_intervals) st.proven.emplace_back(k, m);
      // A quarter longer after a first try that held, the same length after one that had to
      // shrink: the bounds change slowly along a move.
      step = first ? (m - k) + (m - k + 3) / 4 : m - k;
    } else {
      step = 1;
    }
    // Anchor `next`: the check's own rules, with the previous tick's velocity and position,
    // seeded by the anchor before; its TCP for the chord only when that is the tick before.
    S.at(next - 1, q, qd, qdd);
    probe.has_prev = probe.has_q = true;
    probe.qd_prev = qd;
    probe.q_prev = q;
    probe.has_tcp = next - 1 == k;
    probe.tcp = pa;
    probe.phi = phia;
    probe.seeded = true;
    probe.count = next;
    S.at(next, q, qd, qdd);
    ++st.anchors;
    if (auto v = limits.check(q, qd, qdd, probe)) {
      v->index = next;
      return v;
    }
    if (enclosed) {   // the walk stayed on the branch the enclosure was proven for
      bool inside = true;
      for (int j = 0; inside && j < nj; ++j) inside = probe.phi[j] >= plo[j] && probe.phi[j] <= phi_hi[j];
      if (!inside) {
        st.dense = true;
        return check_ticks_dense(seg, limits);
      }
    }
    k = next;
    qa = q;
    phia = probe.phi;
    if (space) pa = probe.tcp;
  }
  return std::nullopt;
}

}  // namespace ups::plan

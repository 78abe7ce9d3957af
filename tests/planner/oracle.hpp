// An oracle for sampled trajectories, written apart from the planner's own checks (it does
// not call plan::Limits): it walks the set points a trajectory task would send, tick by tick,
// and reports the first that breaks a limit.
//
// At every tick k, for every actuator i (internal units, T = the trajectory tick):
//   position      min_i ≤ q_i ≤ max_i, exactly
//   velocity      |q̇_i| ≤ V_i
//   acceleration  |q̈_i| ≤ A_i when speeding up (q̇_i·q̈_i ≥ 0), D_i when slowing down
//   velocity step from tick k−1 to k, v0 = q̇_i(k−1), v1 = q̇_i(k) — what the servo sees:
//                 same sign, speeding up:  (|v1| − |v0|)/T ≤ A_i
//                 same sign, slowing down: (|v0| − |v1|)/T ≤ D_i
//                 through zero:            |v0|/D_i + |v1|/A_i ≤ T
//                 (each is implied by the acceleration bound holding at every instant)
//   position step |q_i(k) − q_i(k−1) − T·(v0 + v1)/2| ≤ max(A_i, D_i)·T²/4 (the trapezoid
//                 rule on the analytic velocity: positions and velocities agree)
//   joints        φ = direct(q) (seeded by the previous tick) within the joint limits to
//                 kJointTol, the direct map's own accuracy
// V, A, D are the actuator's absolute limits, or the segment's programmed fractions of them
// when the tick (and, for steps, the previous tick) lies in one segment's own time, not in a
// blend. Velocities and accelerations get a relative tolerance of 1e-12.
#pragma once

#include <cmath>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <string>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::test {

inline constexpr double kRelTol = 1e-12;
inline constexpr double kJointTol = 1e-10;

struct OracleViolation {
  std::string what;   // "position", "velocity", "acceleration", "velocity step", "position step", "joint", "end"
  long tick = 0;
  int axis = -1;      // 0-based
  double value = 0, limit = 0;
  std::string text() const {
    std::ostringstream o;
    o.precision(10);
    o << what << " of axis " << axis + 1 << " at tick " << tick << ": " << value << " against " << limit;
    return o.str();
  }
};

struct OracleLimits {
  kin::Vec v, a, d;
};

inline OracleLimits oracle_limits(const kin::Robot& robot, const plan::Modal* m) {
  const int n = robot.num_actuators();
  OracleLimits l{kin::Vec(n), kin::Vec(n), kin::Vec(n)};
  for (int i = 0; i < n; ++i) {
    const auto& s = robot.info().actuators[i];
    l.v[i] = s.vmax * (m ? m->speed : 1.0);
    l.a[i] = s.amax * (m ? m->acceleration : 1.0);
    l.d[i] = s.dmax * (m ? m->deceleration : 1.0);
  }
  return l;
}

/// Checks set points from `sample(k)` for k = first..last. `modal[i]` is the modal of the
/// segment with index i (programmed limits apply in its own time); empty: absolute only.
/// `what_to_check` filters (e.g. only positions); all by default.
class Oracle {
 public:
  Oracle(const kin::Robot& robot, double tick) : robot_(robot), tick_(tick), abs_(oracle_limits(robot, nullptr)) {}
  std::map<int, plan::Modal> modal;
  /// What to check (all by default); a finding's test may look at one kind only.
  struct Checks {
    bool position = true, velocity = true, acceleration = true, step = true, trapezoid = true, joints = true;
  } checks;
  double position_slack = 0;   // ignore position excursions up to this (searching for large ones)

  std::optional<OracleViolation> run(const std::function<plan::Setpoint(long)>& sample, long first, long last) {
    std::optional<plan::Setpoint> prev;
    kin::Vec phi(robot_.num_joints());
    bool seeded = false;
    for (long k = first; k <= last; ++k) {
      const plan::Setpoint sp = sample(k);
      ++checked_;
      if (auto v = one(sp, prev ? &*prev : nullptr, k)) return v;
      if (checks.joints) {
        kin::Vec out(robot_.num_joints());
        kin::KinResult r = robot_.direct(sp.q, out, seeded ? &phi : nullptr);
        if (!r) return OracleViolation{"direct kinematics", k, r.axis, 0, 0};
        phi = out;
        seeded = true;
        const auto& js = robot_.info().joints;
        for (int j = 0; j < phi.size(); ++j)
          if (phi[j] < js[j].min - kJointTol || phi[j] > js[j].max + kJointTol)
            return OracleViolation{"joint", k, j, phi[j], phi[j] < js[j].min ? js[j].min : js[j].max};
      }
      prev = sp;
    }
    return std::nullopt;
  }
  long checked() const { return checked_; }

 private:
  const OracleLimits& limits_for(int segment) {
    auto it = modal.find(segment);
    if (it == modal.end()) return abs_;
    auto c = cache_.find(segment);
    if (c == cache_.end()) c = cache_.emplace(segment, oracle_limits(robot_, &it->second)).first;
    return c->second;
  }

  std::optional<OracleViolation> one(const plan::Setpoint& sp, const plan::Setpoint* prev, long k) {
    const auto& acts = robot_.info().actuators;
    const bool own = sp.segment > 0 && !sp.blending;
    const bool own_step = own && prev && prev->segment == sp.segment && !prev->blending;
    const OracleLimits& here = own ? limits_for(sp.segment) : abs_;
    const OracleLimits& step = own_step ? limits_for(sp.segment) : abs_;
    const double T = tick_;
    for (int i = 0; i < sp.q.size(); ++i) {
      if (checks.position && !(sp.q[i] >= acts[i].min - position_slack && sp.q[i] <= acts[i].max + position_slack))
        return OracleViolation{"position", k, i, sp.q[i], sp.q[i] < acts[i].min ? acts[i].min : acts[i].max};
      const double v = sp.qd[i], a = sp.qdd[i];
      if (checks.velocity && !(std::abs(v) <= here.v[i] * (1 + kRelTol))) return OracleViolation{"velocity", k, i, v, here.v[i]};
      const double alim = v * a >= 0 ? here.a[i] : here.d[i];
      if (checks.acceleration && !(std::abs(a) <= alim * (1 + kRelTol))) return OracleViolation{"acceleration", k, i, a, alim};
      if (!prev) continue;
      const double v0 = prev->qd[i], v1 = v;
      const double A = step.a[i], D = step.d[i];
      bool ok;
      double value, limit;
      if (v0 * v1 >= 0) {
        const double grow = std::abs(v1) - std::abs(v0);
        value = std::abs(grow) / T;
        limit = grow >= 0 ? A : D;
        ok = value <= limit * (1 + kRelTol);
      } else {
        value = (std::abs(v0) / D + std::abs(v1) / A) / T;   // fraction of the tick needed
        limit = 1;
        ok = value <= 1 + kRelTol;
      }
      if (checks.step && !ok) return OracleViolation{"velocity step", k, i, value, limit};
      const double dq = sp.q[i] - prev->q[i], trap = T * (v0 + v1) / 2;
      const double bound = std::max(abs_.a[i], abs_.d[i]) * T * T / 4;
      if (checks.trapezoid && !(std::abs(dq - trap) <= bound * (1 + 1e-9) + 1e-12)) return OracleViolation{"position step", k, i, dq - trap, bound};
    }
    return std::nullopt;
  }

  const kin::Robot& robot_;
  double tick_;
  OracleLimits abs_;
  std::map<int, OracleLimits> cache_;
  long checked_ = 0;
};

}  // namespace ups::test

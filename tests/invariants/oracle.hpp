// The oracle of the motion-invariants tool: every set point a run sent, checked against limits
// re-derived from the robot description. It does not call plan::Limits or the planner; it reads
// the actuators' and joints' limits, the workspace box and the obstacles from kin::RobotInfo
// and uses only the robot's direct and forward maps.
//
// At every set point k (internal units; T = T_t, the trajectory tick; V_i, A_i, D_i the
// actuator's vmax, amax, dmax, or those times the programmed speed, acceleration and
// deceleration fractions where the programmed limits apply, see below; ε = 1e-12):
//
//   shape         q, q̇, q̈ have one finite value per actuator
//   ticks         tick_0 = 0; tick_k = tick_{k−1} + 1, or a longer gap (idle time passed in one
//                 step) only between two set points at rest (q̇ = 0) at the same q, bit for bit
//   position      min_i ≤ q_i ≤ max_i                                        exactly
//   velocity      |q̇_i| ≤ V_i·(1 + ε)
//   acceleration  |q̈_i| ≤ A_i·(1 + ε) when speeding up (q̇_i·q̈_i ≥ 0), D_i·(1 + ε) when slowing down
//   velocity step v0 = q̇_i(k−1), v1 = q̇_i(k) (v0 = 0 before the first set point: the arm
//                 starts at rest), each implied by the acceleration bound at every instant:
//                   same sign, |v1| ≥ |v0|:  (|v1| − |v0|)/T ≤ A_i·(1 + ε)
//                   same sign, |v1| < |v0|:  (|v0| − |v1|)/T ≤ D_i·(1 + ε)
//                   opposite signs:          |v0|/D_i + |v1|/A_i ≤ T·(1 + ε)
//   trapezoid     |q_i(k) − q_i(k−1) − T·(v0 + v1)/2| ≤ M_i·T²/4·(1 + 1e-9) + 1e-12,
//                 M_i = max(amax_i, dmax_i): the error of the trapezoid rule for a motion whose
//                 acceleration stays within M_i at every instant of the tick (sharp: the error
//                 is ∫(T/2 − t)·q̈ dt over the tick), so positions and velocities agree
//   joints        φ = direct(q), seeded with the previous set point's φ, succeeds, and
//                 min_j − 1e-10 ≤ φ_j ≤ max_j + 1e-10 (the direct map's accuracy)
//   workspace     the TCP, forward(φ), inside the [workspace] box to 1e-9 in
//   obstacles     the chord from the previous set point's TCP to this one meets no [[obstacles]]
//                 box (closed boxes, no tolerance)
//   carriage      (a robot with [carriage], Eq. 23's b_z: Command::carriage, carriage_v,
//                 carriage_a) one more axis under the rules of position, velocity,
//                 acceleration, velocity step and trapezoid above, with [carriage]'s travel,
//                 vmax, amax, dmax (times the fractions of its `carriage Z` in that segment's
//                 own time); and never both moving: a set point where the carriage moved or
//                 moves (c ≠ c(k−1) or ċ ≠ 0) has the arm where it was, at rest (q = q(k−1),
//                 q̇ = 0, bit for bit) — a violation until the first operator request; from
//                 it on counted apart (carriage_overlaps: after a feed hold in a carriage move
//                 the resumed carriage reaches its target in the first tick of the arm's next
//                 motion, a runtime finding, docs/motion-invariants.md). The TCP of the
//                 workspace and obstacle checks is the world's: forward(φ) raised by c.
//   single axis   in the own time of a segment made by `move @i v`, every other actuator holds
//                 its value exactly (==) with zero velocity (`move #i v` is a straight line in
//                 actuator space: the other joints agree only at its ends, which the harness checks)
//
// Which limits: a set point in the own time of segment s (Command::segment = s, not blending)
// is bounded by the programmed fractions of the statement that made s, and so is the step into
// it from a set point of the same segment's own time or from rest; everything else —
// transitions of blends, steps between segments, and every set point from the first operator
// request of the run on (stop and feed-hold ramps are bound by the absolute limits, and after
// a resume the time scale of the ramp cannot be seen from the set points) — by the absolute
// limits.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "generator.hpp"
#include "ups/kinematics.hpp"
#include "ups/runtime.hpp"

namespace ups::inv {

/// One broken invariant at one set point.
struct Violation {
  std::string what;    // "velocity", "position", "joint", "end", ...
  long tick = -1;
  int axis = -1;       // 0-based actuator or joint; −1 when not one axis's
  int segment = 0;
  double value = 0, limit = 0;
  std::string detail;
  std::string text() const;
};

/// The largest fraction of each limit a run used (how close the set points came).
struct Headroom {
  double velocity = 0, acceleration = 0, step = 0, trapezoid = 0;   // value / limit
  double joint_excess = 0;    // largest amount by which a joint went beyond a limit (in or rad; ≤ 1e-10 passes)
  double space_excess = 0;    // ... the TCP beyond the workspace box (in)
  double clearance = 1e300;   // the TCP's smallest distance to an obstacle box (in)
  void merge(const Headroom& o);
};

class Oracle {
 public:
  static constexpr double kRelative = 1e-12;
  static constexpr double kJoint = 1e-10;
  static constexpr double kSpace = 1e-9;
  static constexpr int kKeep = 20;   // violations kept per run (all are counted)

  explicit Oracle(const kin::Robot& robot);

  /// The statement that made segment s (1-based): its fractions and, for single-axis moves,
  /// the axis that alone may move.
  void set_segment(int s, const Motion& m);
  /// From this tick on, the absolute limits bound every set point (an operator request).
  void absolute_from(long tick);

  /// The next set point sent.
  void check(const rt::Command& c);

  long checked() const { return checked_; }
  long violations() const { return count_; }
  const std::vector<Violation>& kept() const { return kept_; }
  /// Every violation counted by its `what`.
  const std::map<std::string, long>& by_kind() const { return by_kind_; }
  const Headroom& headroom() const { return head_; }
  /// The joints of the last set point checked (valid when checked() > 0 and the map succeeded).
  const kin::Vec& last_phi() const { return phi_; }
  bool has_phi() const { return seeded_; }
  /// Set points from the first operator request on where the carriage moved in the tick the
  /// arm moved (counted, not a violation: see carriage_axis), and the first one's tick.
  long carriage_overlaps() const { return overlaps_; }
  long first_overlap_tick() const { return first_overlap_; }
  /// Record a violation found outside check() (the harness's end-of-run checks).
  void add(Violation v);
  /// For a single-joint move (segment s) that began at rest: the joints of the set point at
  /// rest before its first one (where it started); null otherwise.
  const kin::Vec* start_phi(int s) const;

 private:
  struct Bounds {
    kin::Vec v, a, d;
  };
  struct CarriageBounds {
    double v = 0, a = 0, d = 0;
  };
  struct SegmentInfo {
    Bounds bounds;
    CarriageBounds carriage;   // a `carriage Z`'s (else the absolute ones)
    Target::Kind single = Target::Kind::Actuator;   // Actuator: not a single-axis move
    int axis = -1;
  };
  const Bounds& bounds_for(const rt::Command& c) const;
  void one_axis(const rt::Command& c, int i, const Bounds& here, const Bounds& step, bool has_step);
  void carriage_axis(const rt::Command& c, const CarriageBounds& here, const CarriageBounds& step, bool consecutive);

  const kin::Robot& robot_;
  const kin::RobotInfo& info_;
  double T_;
  Bounds abs_;
  kin::Vec m_;   // max(amax, dmax) per actuator
  bool has_carriage_ = false;
  CarriageBounds car_abs_;
  double car_m_ = 0;
  std::map<int, SegmentInfo> segments_;
  long absolute_from_ = -1;

  bool has_prev_ = false;
  rt::Command prev_;
  kin::Vec phi_, prev_phi_;
  bool seeded_ = false;
  Eigen::Vector3d tcp_ = Eigen::Vector3d::Zero();
  bool has_tcp_ = false;
  // The values a single-axis segment's other axes must hold: its first own set point's.
  int hold_segment_ = 0;
  kin::Vec hold_q_;
  std::map<int, kin::Vec> start_phi_;

  long checked_ = 0, count_ = 0;
  long overlaps_ = 0, first_overlap_ = -1;
  std::vector<Violation> kept_;
  std::map<std::string, long> by_kind_;
  Headroom head_;
};

/// The segment from a to b meets the closed box.
bool chord_meets(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const kin::Box& box);

}  // namespace ups::inv

// ups/planner.hpp — from what the program asked (MotionCommand) to timed curves in actuator
// space (Segment), checked against the robot's limits before anything moves.
//
// The timing law (Cheng §4.1; PAPER-NOTES "The timing law"), for each actuator i that moves
// a distance D_i with v = speed·vmax_i, a = acceleration·amax_i, d = deceleration·dmax_i:
//
//     Ta_i = ka·v/a        Td_i = kd·v/d        ka, kd = π/2 (half-sine) or 1 (square wave)
//     Ts_i = D_i/v − (Ta_i + Td_i)/2                      accel and decel cover v·T/2 each
//     if D_i < v·(Ta_i + Td_i)/2 (too short to reach v): v ← sqrt(2·D_i/(ka/a + kd/d)),
//        Ta_i, Td_i recomputed with it, Ts_i = 0                          (triangular)
//
// The segment takes, phase by phase, the longest time of any actuator that moves ("very
// conservative ... ensures that all constraints ... will not be violated"), each phase
// rounded up to whole trajectory ticks: Na = ⌈max Ta_i / T_t − 1e-9⌉, likewise Ns, Nd. Every
// actuator then follows one normalised law s(t) from 0 to 1,
//
//     q_i(t) = q0_i + (q1_i − q0_i)·s(t),     ṡ_peak = 1 / (T_t·(Na/2 + Ns + Nd/2)),
//
// so the peak speed of each actuator is lowered just enough that it ends exactly on its
// target on the last tick, and no velocity or acceleration exceeds its programmed limit.
// Square wave: s̈ = ±ṡ_peak/T_a during a phase. Half-sine: s̈ = (π/2)(ṡ_peak/T_a)·sin(π·τ/T_a).
//
// Blending (§4.2, `enable continuouspath`): the transition starts at the end of the first
// segment's slew and ends at the start of the second's slew, lasts Nb = max(Nd₁, Na₂) ticks,
// and is a cubic per actuator matching position and velocity at both ends (C1); with
// `enable quinticblend`, a quintic that matches acceleration too (C2, the paper's upgrade). The second
// segment is shifted so its slew begins where the transition ends, which shortens the total
// by min(Nd₁, Na₂) per blend (Listing 1: 269 → 245 ticks).
#pragma once

#include <deque>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ups/kinematics.hpp"

namespace ups::plan {

using kin::Vec;

/// Where a command came from. `file` is shared by every command of a file.
struct SourceLoc {
  std::shared_ptr<const std::string> file;
  int line = 0, column = 0;
  std::string file_name() const { return file ? *file : std::string("<input>"); }
};

enum class Profile { Square, Sinusoidal };

/// The modal settings in force when a command was issued (they stay until changed, §7.1).
struct Modal {
  double speed = 0.2, acceleration = 0.2, deceleration = 0.2;   // fractions of each maximum
  Profile accel_profile = Profile::Sinusoidal;
  Profile decel_profile = Profile::Sinusoidal;
  bool continuous = false;                                      // enable continuouspath
  bool quintic_blend = false;   // enable quinticblend: C2 transitions instead of the paper's cubic
  kin::LoadingMode loading = kin::LoadingMode::Front;
  static Modal defaults(const kin::RobotInfo& r) {
    Modal m;
    m.speed = r.defaults.speed;
    m.acceleration = r.defaults.acceleration;
    m.deceleration = r.defaults.deceleration;
    return m;
  }
};

enum class MotionKind {
  PointToPoint,  // move: coordinated point-to-point in actuator space
  Line,          // moves: straight line of the TCP
  Arc,           // movec VIA, P
  Spline,        // movesp P1, ..., Pn
};
std::string_view motion_word(MotionKind k);   // "move", "moves", "movec", "movesp"

/// `move @i v` / `move #i v`: one axis moves, every other holds its commanded value.
struct SingleAxis {
  kin::Space space = kin::Space::Actuator;   // Actuator (@) or Joint (#)
  int index = 0;                             // 0-based
  double value = 0;                          // internal units
};

/// What the program asked for: the planner's whole input vocabulary.
struct MotionCommand {
  SourceLoc loc;
  MotionKind kind = MotionKind::PointToPoint;
  std::vector<kin::Position> points;    // 1 target (move, moves), via + end (movec), n (movesp)
  std::optional<SingleAxis> single;     // set instead of points for `move @i v` / `move #i v`
  Modal modal;
};

/// An error found while planning: a limit, an unreachable pose, a configuration change.
class PlanError : public std::runtime_error {
 public:
  PlanError(SourceLoc loc, const std::string& msg) : std::runtime_error(msg), loc(std::move(loc)) {}
  SourceLoc loc;
};

/// The normalised time law s(t) of one segment: 0 → 1 over Na + Ns + Nd ticks.
struct TimeLaw {
  int accel_ticks = 0, slew_ticks = 0, decel_ticks = 0;
  Profile accel_profile = Profile::Sinusoidal, decel_profile = Profile::Sinusoidal;
  double tick = 0.032;   // seconds
  double peak_rate() const;   // ṡ during the slew, 1/s
  int total_ticks() const { return accel_ticks + slew_ticks + decel_ticks; }
  double duration() const { return total_ticks() * tick; }
  /// s, ṡ, s̈ at time t seconds from the start (clamped to [0, duration]).
  void eval(double t, double& s, double& sd, double& sdd) const;
};

/// The per-actuator phase times of §4.1 before rounding (what the law gives one actuator).
struct AxisTimes {
  double accel = 0, slew = 0, decel = 0;   // seconds
  double peak_speed = 0;                   // reached speed (lowered when triangular)
  bool triangular = false;
};
AxisTimes axis_times(double distance, double v, double a, double d, Profile accel, Profile decel);

/// The transition of one blend: a polynomial per actuator in τ ∈ [0, T] (seconds from its
/// start), q(τ) = Σ c_k τ^k. Cubic (the paper's): position and velocity match both ends (C1).
/// Quintic (the paper's suggested upgrade, `enable quinticblend`): acceleration too (C2).
struct BlendPiece {
  long start_tick = 0;   // end of the first segment's slew
  int ticks = 0;         // Nb = max(Nd1, Na2); 0 = no blend
  int order = 3;         // 3 or 5
  double duration = 0;   // T = ticks · T_t, seconds
  Vec c[6];              // coefficients c_0 .. c_order
  /// Fit the polynomial to (p, v, a) at τ = 0 and τ = T (a used only by the quintic).
  void fit(double T, const Vec& p0, const Vec& v0, const Vec& a0, const Vec& p1, const Vec& v1, const Vec& a1,
           bool quintic);
  void eval(double tau, Vec& q, Vec& qd, Vec& qdd) const;
};

/// The actuator curve of a Cartesian path (defined in the planner's sources).
struct PathTable;

/// A planned segment: a curve in actuator space with its phase ticks in the open.
struct Segment {
  int index = 0;             // 1-based, in program order
  SourceLoc loc;
  MotionKind kind = MotionKind::PointToPoint;
  Vec q0, q1;                // start and end, actuator space
  TimeLaw law;
  long start_tick = 0;       // global tick at which its acceleration starts
  bool continuous = false;   // asked to blend into the next segment (modal continuouspath)
  bool quintic_blend = false;   // ... with a quintic (C2) rather than a cubic
  bool blended_in = false;   // the previous segment blends into this one
  BlendPiece blend_out;      // transition into the next segment (ticks 0: stops at its end)
  /// Cartesian paths: the actuator curve q(s), s in [0, 1], sampled at plan time (null for
  /// point-to-point, where q(s) = q0 + (q1 − q0)·s).
  std::shared_ptr<const PathTable> path;
  int blend_ticks() const { return blend_out.ticks; }
  long end_tick() const { return start_tick + law.total_ticks(); }
  long slew_begin_tick() const { return start_tick + law.accel_ticks; }
  long slew_end_tick() const { return start_tick + law.accel_ticks + law.slew_ticks; }
  /// Position, velocity and acceleration at time t seconds after start_tick (unblended).
  void eval(double t, Vec& q, Vec& qd, Vec& qdd) const;
};

/// A sampled set point in actuator space.
struct Setpoint {
  long tick = 0;
  Vec q, qd, qdd;
  int segment = 0;      // index of the segment it belongs to (0: at rest)
  bool blending = false;
};

/// Plans segments one after another from the end of the previous one, keeps the timeline
/// (start ticks, blends) and samples it. Planning is pure: the same commands and robot give
/// the same segments.
class Planner {
 public:
  Planner(const kin::Robot& robot, const Vec& start_q);

  /// Plan `cmd` from the current end of the timeline and append it. `now_tick` is the
  /// earliest tick the new segment may start at (the runtime passes the last tick whose set
  /// point it has sent). When the previous segment asked for a continuous path and its slew
  /// has not ended before `now_tick`, the two are blended; otherwise the new one starts when
  /// the previous one stops (or at now_tick, whichever is later): a continuous path degrades
  /// to point-to-point when planning is late. Throws PlanError, leaving the timeline unchanged.
  const Segment& append(const MotionCommand& cmd, long now_tick = 0);

  /// Plan without appending (what `append` would make, start_tick relative to 0).
  Segment plan(const MotionCommand& cmd) const;
  /// The second half of `append`: put a segment made by `plan` (from the current end) on
  /// the timeline, blending it in when allowed. Cheap: a real-time runtime plans outside its
  /// lock and attaches inside it.
  const Segment& attach(Segment seg, long now_tick);

  /// Resolve a command's target into actuator values from the current end `from`.
  Vec resolve_target(const MotionCommand& cmd, const Vec& from) const;

  /// The commanded position at the end of the timeline (where `here` is).
  const Vec& end_q() const { return end_q_; }
  /// Tick at which the arm stops after everything appended so far.
  long end_tick() const;
  const std::deque<Segment>& segments() const { return segments_; }

  /// Set point at global tick k (any order; fastest when k increases).
  Setpoint sample(long k) const;

  /// Forget segments that end before tick k (they can no longer affect sampling).
  void retire_before(long k);

  const kin::Robot& robot() const { return robot_; }
  double tick_seconds() const { return tick_; }

 private:
  Segment plan_from(const MotionCommand& cmd, const Vec& from) const;
  TimeLaw time_law(const SourceLoc& loc, const Modal& m, const Vec& distance) const;
  void check_limits(const SourceLoc& loc, const Vec& q) const;
  bool blend_within_limits(const BlendPiece& b) const;
  double path_overload(const Segment& seg, const Modal& m) const;
  struct SpaceProbe {   // state of a walk along a motion's TCP: the last sample
    Vec phi;
    bool seeded = false;
    Eigen::Vector3d prev = Eigen::Vector3d::Zero();
    bool has_prev = false;
  };
  std::string space_violation(const Vec& q, SpaceProbe& probe) const;
  void check_space(const Segment& seg) const;

  const kin::Robot& robot_;
  double tick_;
  Vec end_q_;
  std::deque<Segment> segments_;
  int next_index_ = 1;
};

}  // namespace ups::plan

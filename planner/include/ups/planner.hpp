// ups/planner.hpp — from what the program asked (MotionCommand) to timed curves in actuator
// space (Segment), checked against the robot's limits at every set point before anything
// moves. Three pieces, Ruckig-style:
//
//   plan(robot, command, from) → Segment   pure: resolve the target, time it, check every tick
//   Limits                                  the one place that decides "within limits"
//   Timeline                                attach (blend and check the blend), sample, retire
//
// and `Planner`, a thin facade (plan + a Timeline) for callers that want both in one.
//
// The timing law (Cheng §4.1), for each actuator i that moves
// a distance D_i with v = speed·vmax_i, a = acceleration·amax_i, d = deceleration·dmax_i:
//
//     Ta_i = ka·v/a        Td_i = kd·v/d        ka, kd = π/2 (half-sine) or 1 (square wave)
//     Ts_i = D_i/v − (Ta_i + Td_i)/2                      accel and decel cover v·T/2 each
//     if D_i < v·(Ta_i + Td_i)/2 (too short to reach v): v ← sqrt(2·D_i/(ka/a + kd/d)),
//        Ta_i, Td_i recomputed with it, Ts_i = 0                          (triangular)
//
// The segment takes, phase by phase, the longest time of any actuator that moves ("very
// conservative ... ensures that all constraints ... will not be violated"), each phase
// rounded up to whole trajectory ticks: Na = ⌈(max Ta_i / T_t)·(1 − 1e-12)⌉, likewise Ns, Nd (a
// phase within a relative 1e-12 of whole ticks is not lengthened by rounding noise). Every
// actuator then follows one normalised law s(t) from 0 to 1,
//
//     q_i(t) = q0_i + (q1_i − q0_i)·s(t),     ṡ_peak = 1 / (T_t·(Na/2 + Ns + Nd/2)),
//
// so the peak speed of each actuator is lowered just enough that it ends exactly on its
// target on the last tick, and no velocity or acceleration exceeds its programmed limit.
// (Round-off is kept inside the hull: q_i(t) is clamped to [min(q0_i, q1_i), max(q0_i, q1_i)],
// and equals q1_i exactly once s = 1.)
// Square wave: s̈ = ±ṡ_peak/T_a during a phase. Half-sine: s̈ = (π/2)(ṡ_peak/T_a)·sin(π·τ/T_a).
//
// Blending (§4.2, `enable continuouspath`): the transition starts at the end of the first
// segment's slew and ends at the start of the second's slew, lasts Nb = max(Nd₁, Na₂) ticks,
// and is a cubic per actuator matching position and velocity at both ends (C1); with
// `enable quinticblend`, a quintic that matches acceleration too (C2, the paper's upgrade). The second
// segment is shifted so its slew begins where the transition ends, which shortens the total
// by min(Nd₁, Na₂) per blend (Listing 1: 269 → 245 ticks). A transition is made only if every
// tick it covers, and the change of velocity across both of its joins, is within the
// absolute limits (Limits, unscaled); otherwise the segments stop and go. With a blend zone
// (`blendzone X`) the transition starts only within X of the corner and every tick of it stays
// within X (docs/planner.md).
//
// `enable timeoptimal` (off by default) replaces the law above by the fastest the programmed
// limits allow: a Cartesian path's s(t) by reachability analysis (Pham & Pham 2018), every
// limit proven between the ticks (planner/src/topp.hpp); a point-to-point move synchronized at
// the largest of the actuators' least times rounded up to ticks, each actuator with its own
// profile of the chosen shape (planner/src/sync.cpp). `linearspeed` and `angularspeed` bound
// the TCP on Cartesian paths under either law. Every tick is checked with Limits either way.
#pragma once

#include <deque>
#include <limits>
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
  /// enable cartesianjoint: a Cartesian path's TCP follows the path while the wrist's joints
  /// move point-to-point (combined Cartesian-joint motion, §4.2, planner/src/cartesian_joint.cpp)
  bool cartesian_joint = false;
  /// enable cartesianblend: a corner between two Cartesian paths is blended in Cartesian space
  /// (TCP and orientation by cubics, §7.2, planner/src/cartesian_blend.cpp), not per actuator
  bool cartesian_blend = false;
  /// enable worldframe: trans() targets are in the world frame, T_b^w(c) = Tz(c)·[base] with the
  /// carriage at c (Eq. 23's b_z), so they stay where they are in the trailer when the carriage
  /// moves; the default (disabled) is the base frame, which rides with the carriage: the
  /// paper's example poses (§7.2) are base-frame poses (planner/src/carriage.cpp)
  bool world_frame = false;
  /// enable timeoptimal: the fastest motion the programmed limits allow (planner/src/topp.hpp,
  /// planner/src/sync.cpp) instead of the paper's law (off by default).
  bool time_optimal = false;
  /// linearspeed / angularspeed: the TCP's speed along a Cartesian path, in/s and rad/s
  /// internally (the language: in/s, deg/s); 0 = no tool-speed limit (the default).
  double linear_speed = 0, angular_speed = 0;
  /// blendzone: how far (in) a blended path may leave the programmed corner at the end of
  /// this motion; infinity = no bound (the paper's transition, the default).
  double blend_zone = std::numeric_limits<double>::infinity();
  kin::LoadingMode loading = kin::LoadingMode::Front;
  /// `tool T` (the language): the TCP in the flange frame for this motion, in place of the
  /// robot description's [tool] (kin::RobotInfo::tool). Cartesian targets, Cartesian paths and
  /// the workspace and obstacle checks are then of this TCP. Empty: the description's.
  std::optional<kin::Pose> tool;
  double payload = 0;   // `payload LB`: the package the arm carries (lb), for the feedforward only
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
  Carriage,      // carriage Z: the carriage to Z (Eq. 23's b_z), the arm at rest
};
std::string_view motion_word(MotionKind k);   // "move", "moves", "movec", "movesp", "carriage"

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
  double carriage = 0;                  // Carriage: the carriage's target, inches
  Modal modal;
};

struct Violation;

/// An error found while planning: a limit, an unreachable pose, a configuration change. Typed:
/// its kind, and for a limit the Violation itself (which limit, axis, value, bound); what()
/// is its wording.
class PlanError : public std::runtime_error {
 public:
  enum class Kind {
    Command,    // the command itself: no target, fractions out of range, a motion too slow to time
    Target,     // the target: beyond an actuator's or a joint's travel, no such axis, no configuration
    Path,       // a Cartesian path: unreachable, singular, a configuration change, beyond a travel
    Limit,      // a set point of the motion would break a limit (violation says which)
    Timeline,   // planned from another position than where the timeline ends
    Runtime,    // the machine, at run time: an input that never comes, a driver (the session's)
  };
  PlanError(SourceLoc loc, const std::string& msg) : std::runtime_error(msg), loc(std::move(loc)) {}
  PlanError(Kind kind, SourceLoc loc, const std::string& msg, std::shared_ptr<const Violation> v = {})
      : std::runtime_error(msg), loc(std::move(loc)), kind(kind), violation(std::move(v)) {}
  SourceLoc loc;
  Kind kind = Kind::Command;
  std::shared_ptr<const Violation> violation;   // Kind::Limit: the set point's violation
};

/// The normalised time law s(t) of one segment: 0 → 1 over Na + Ns + Nd ticks.
struct TimeLaw {
  int accel_ticks = 0, slew_ticks = 0, decel_ticks = 0;
  Profile accel_profile = Profile::Sinusoidal, decel_profile = Profile::Sinusoidal;
  double tick = 0.032;   // seconds
  double peak_rate() const;   // ṡ during the slew, 1/s
  int total_ticks() const { return accel_ticks + slew_ticks + decel_ticks; }
  double duration() const { return total_ticks() * tick; }
  /// s, ṡ, s̈ at time t seconds from the start (clamped to [0, duration]). Phase k covers
  /// [start_k, end_k) with the boundaries at whole ticks (N·T_t); at a boundary, `left` takes
  /// the phase that ends there instead (the limit from the left: s̈ of a square ramp).
  void eval(double t, double& s, double& sd, double& sdd, bool left = false) const;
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
struct PathTable;
struct BlendPiece {
  long start_tick = 0;   // end of the first segment's slew
  int ticks = 0;         // Nb = max(Nd1, Na2); 0 = no blend
  int order = 3;         // 3 or 5
  double duration = 0;   // T = ticks · T_t, seconds
  Vec c[6];              // coefficients c_0 .. c_order
  /// `enable cartesianblend` between two paths: the transition is a Cartesian curve (TCP and
  /// orientation by cubics) solved at every tick, q(τ) = table(τ/T); the coefficients are unused.
  std::shared_ptr<const PathTable> table;
  /// Fit the polynomial to (p, v, a) at τ = 0 and τ = T (a used only by the quintic).
  void fit(double T, const Vec& p0, const Vec& v0, const Vec& a0, const Vec& p1, const Vec& v1, const Vec& a1,
           bool quintic);
  void eval(double tau, Vec& q, Vec& qd, Vec& qdd) const;
};

/// The timing of a time-optimal segment (`enable timeoptimal`; defined in the planner's
/// sources): s(t) of a Cartesian path, or one law per actuator of a point-to-point move.
struct OptimalTiming;

/// A planned segment: a curve in actuator space with its phase ticks in the open.
struct Segment {
  int index = 0;             // 1-based, in program order (0 until a Timeline attaches it)
  SourceLoc loc;
  MotionKind kind = MotionKind::PointToPoint;
  Vec q0, q1;                // start and end, actuator space
  TimeLaw law;
  long start_tick = 0;       // global tick at which its acceleration starts (0 from plan())
  bool continuous = false;   // asked to blend into the next segment (modal continuouspath)
  bool quintic_blend = false;   // ... with a quintic (C2) rather than a cubic
  bool cartesian_blend = false;   // ... in Cartesian space, when both are paths (cartesianblend)
  bool blended_in = false;   // the previous segment blends into this one
  double payload = 0;        // the modal payload (lb) in force during it: the feedforward's
  /// When blended in: the tick (from start_tick) at which its own set points begin, where
  /// the transition ends (the start of its slew for the paper's transition; earlier inside
  /// its acceleration with a blend zone).
  int blend_in_at = 0;
  BlendPiece blend_out;      // transition into the next segment (ticks 0: stops at its end)
  double blend_zone = std::numeric_limits<double>::infinity();   // modal blendzone, inches
  /// Every set point of the segment, ticks 0..N, was checked by plan() against the
  /// programmed limits (always true of a segment plan() returns). A controller may trust
  /// these ticks and check only the set points it makes itself (ramps, trims, stops), and
  /// the transitions, which Timeline::attach checks against the absolute limits.
  bool proven = false;
  /// enable timeoptimal: the segment's timing (null under the paper's law, where `law` is it).
  std::shared_ptr<const OptimalTiming> optimal;
  /// Cartesian paths: the actuator curve q(s), s in [0, 1], sampled at plan time (null for
  /// point-to-point, where q(s) = q0 + (q1 − q0)·s).
  std::shared_ptr<const PathTable> path;
  /// The carriage (Eq. 23's b_z): from c0 to c1 on the law for a Carriage segment (the arm at
  /// rest, q0 = q1), at c0 = c1 throughout any other (in).
  double c0 = 0, c1 = 0;
  /// The carriage's position, velocity and acceleration at time t after start_tick.
  void carriage_at(double t, double& c, double& cd, double& cdd) const;
  int blend_ticks() const { return blend_out.ticks; }
  long end_tick() const { return start_tick + law.total_ticks(); }
  long slew_begin_tick() const { return start_tick + law.accel_ticks; }
  long slew_end_tick() const { return start_tick + law.accel_ticks + law.slew_ticks; }
  /// Position, velocity and acceleration at time t seconds after start_tick (unblended);
  /// `left` as in TimeLaw::eval.
  void eval(double t, Vec& q, Vec& qd, Vec& qdd, bool left = false) const;
};

/// A sampled set point in actuator space.
struct Setpoint {
  long tick = 0;        // the tick sampled (⌊t⌋ when sampled at a fractional time)
  Vec q, qd, qdd;
  int segment = 0;      // index of the segment it belongs to (0: at rest)
  bool blending = false;
  double carriage = 0, carriage_v = 0, carriage_a = 0;   // the carriage (in, in/s, in/s²)
};

// ---- Limits ----------------------------------------------------------------------------
//
// The one place that decides whether a set point may be sent. Set points come tick by tick,
// T_t apart; for each, with V_i, A_i, D_i the actuator's vmax, amax, dmax (times the
// programmed speed, acceleration and deceleration fractions for a `scaled` Limits):
//
//   position      min_i ≤ q_i ≤ max_i                                  exactly (no tolerance)
//   velocity      |q̇_i| ≤ V_i
//   acceleration  |q̈_i| ≤ A_i when speeding up (q̇_i·q̈_i ≥ 0), ≤ D_i when slowing down
//   velocity step between the previous set point's v0 = q̇_i and this one's v1 (what the
//                 servo sees; each is implied by the acceleration bound at every instant):
//                   same sign, |v1| ≥ |v0|:  (|v1| − |v0|)/T_t ≤ A_i
//                   same sign, |v1| < |v0|:  (|v0| − |v1|)/T_t ≤ D_i
//                   opposite signs:          |v0|/D_i + |v1|/A_i ≤ T_t  (slow to zero, then speed up),
//                   reported as (|v0| + |v1|)/T_t against (|v0| + |v1|)/(|v0|/D_i + |v1|/A_i)
//   position step between the previous set point (p0, v0) and this one (p1, v1): the
//                 positions must be those of a motion within the limits between the ticks,
//                   |p1 − p0 − T_t·(v0 + v1)/2| ≤ M_i·T_t²/4,  M_i = max(A_i, D_i),
//                 since p1 − p0 − T(v0 + v1)/2 = ∫₀ᵀ (T/2 − t)·q̈(t) dt for any motion with
//                 these ends, and ∫₀ᵀ |T/2 − t| dt = T²/4 (the bound is sharp). It is what the
//                 samples show of the acceleration between them: a Cartesian path's actuator
//                 curve can bend sharply between two ticks (next to a node where its tangent
//                 was limited to keep the hull, planner/src/path.hpp) while q̇ and q̈ at the
//                 ticks look fine. Reported as the implied acceleration 4·|p1 − p0 − T(v0 +
//                 v1)/2|/T_t² against M_i. Tolerance: kRelativeTolerance of the bound plus
//                 the round-off of the difference, 4ε·(|p0| + |p1| + T_t·(|v0| + |v1|)).
//   joints        φ = direct(q), seeded by the previous set point's φ, within the joint
//                 limits to kJointTolerance
//   workspace     the TCP (forward(φ)) inside the [workspace] box to kSpaceTolerance
//   obstacles     the chord from the previous set point's TCP to this one meets no obstacle
//
// Velocities and accelerations pass up to a relative tolerance of kRelativeTolerance (1e-12):
// the round-off of the time law's rescaling, nothing more. Positions are exact; the planner
// snaps kinematics results that land within kSnap (1e-9) of a limit onto it when it plans
// targets and path nodes, so the exact check never rejects round-off. Joint values and the
// TCP are not commanded: they come from the direct map (the UPSarm wrist's Newton iteration
// agrees with the indirect map to 2.5e-11 rad in the worst of 200,000 random configurations),
// so they are compared with tolerances of that order.

/// A set point outside a limit: which limit, which axis, the value and the limit, where.
struct Violation {
  enum class Kind {
    Position,       // actuator travel
    Velocity,       // |q̇| beyond V
    Acceleration,   // |q̈| beyond A while speeding up
    Deceleration,   // |q̈| beyond D while slowing down
    VelocityStep,   // change of q̇ since the previous set point beyond what A, D allow in T_t
    PositionStep,   // change of q since the previous set point not that of a motion within A, D
    Joint,          // effective joint outside its limits
    Kinematics,     // the direct map found no configuration for these actuator values
    Workspace,      // the TCP outside the workspace box
    Obstacle,       // the TCP's chord since the previous set point meets an obstacle
  };
  Kind kind = Kind::Position;
  int axis = -1;             // 0-based actuator (joint for Joint, obstacle for Obstacle)
  double value = 0;          // internal units (in, rad; per s, per s²)
  double limit = 0;          // the bound it broke (for Position and Joint: the nearer end)
  long index = 0;            // which set point of the probe's walk (0: the first checked)
  Eigen::Vector3d tcp = Eigen::Vector3d::Zero();   // Workspace, Obstacle
  kin::KinStatus status = kin::KinStatus::Ok;      // Kinematics
  /// The carriage's axis broke it (Limits::check_carriage; axis −1): Position to
  /// PositionStep, in inches.
  bool carriage = false;
};

class Limits {
 public:
  static constexpr double kRelativeTolerance = 1e-12;
  static constexpr double kJointTolerance = 1e-10;   // in or rad
  static constexpr double kSpaceTolerance = 1e-9;    // in
  static constexpr double kSnap = 1e-9;              // in or rad

  /// The robot's absolute limits. The robot must outlive the Limits.
  explicit Limits(const kin::Robot& robot);
  /// The same limits with V, A, D scaled by the programmed fractions (positions, joints and
  /// the workspace unchanged). Throws std::invalid_argument unless each is in (0, 1].
  Limits scaled(double speed, double acceleration, double deceleration) const;
  Limits scaled(const Modal& m) const;
  /// The same limits for the TCP `offset` (the TCP in the frame of the description's TCP,
  /// tool_offset): the workspace and obstacle checks are of that point. nullopt: the
  /// description's TCP.
  Limits with_tcp(const std::optional<kin::Pose>& offset) const;

  /// The state of one walk along consecutive set points: the previous set point's velocity
  /// (for the velocity step) and position (for the position step; a walk that starts
  /// `after` a velocity alone has none for its first step), joints (to seed the direct map)
  /// and TCP (for the chord). Inline storage: checking allocates nothing.
  struct Probe {
    long count = 0;          // set points checked so far
    bool has_prev = false;
    Vec qd_prev;
    bool has_q = false;
    Vec q_prev;
    bool seeded = false;
    Vec phi;
    bool has_tcp = false;
    Eigen::Vector3d tcp = Eigen::Vector3d::Zero();
    /// The carriage's position during the walk: the workspace and the obstacles are in the
    /// world frame, the TCP of forward() rides with the carriage (its z is raised by this).
    double carriage = 0;
    /// The carriage's previous set point (check_carriage): its velocity and position.
    bool has_carriage = false;
    double carriage_prev = 0, carriage_v_prev = 0;
    /// A walk that continues from a set point with velocity qd that was already checked.
    static Probe after(const Vec& qd) {
      Probe p;
      p.has_prev = true;
      p.qd_prev = qd;
      return p;
    }
  };

  /// Check one set point, the next of the probe's walk (and advance the probe, whatever
  /// the outcome). Empty when every limit holds.
  std::optional<Violation> check(const Vec& q, const Vec& qd, const Vec& qdd, Probe& probe) const;
  /// The carriage's set point (c, ċ, c̈; in, in/s, in/s²), the next of the probe's walk, by
  /// the rules above for one more axis with the [carriage]'s travel, vmax, amax and dmax (times
  /// the programmed fractions for a `scaled` Limits): travel exactly, speed, acceleration and
  /// deceleration, the velocity step and the position step since the probe's previous carriage
  /// set point. It sets probe.carriage = c, so that the arm's check() of the same set point
  /// puts its TCP in the world with the carriage there. Without a [carriage] the carriage
  /// stands at 0: anything else is a Position violation. Allocates nothing.
  std::optional<Violation> check_carriage(double c, double cd, double cdd, Probe& probe) const;
  /// Only the actuator travel, exactly (a target, a rest position).
  std::optional<Violation> check_position(const Vec& q) const;

  /// How much of the velocity and acceleration limits the set point uses: the largest of
  /// |q̇_i|/V_i and the square roots of the acceleration, velocity-step and position-step
  /// ratios above (a motion stretched f times in time has speeds 1/f and accelerations 1/f²
  /// times as large, so this is the stretch that would bring it within them). Advances the
  /// probe's velocity and position only; the timing of Cartesian paths uses it, so the
  /// planner times with the measures it checks with. `within` is set to false if some ratio
  /// exceeds its tolerance (as check() would).
  double usage(const Vec& q, const Vec& qd, const Vec& qdd, Probe& probe, bool& within) const;

  /// Snap values within kSnap of an actuator (joint) limit onto it; return the first axis
  /// still outside (-1 if none).
  int snap_actuators(Vec& q) const;
  int snap_joints(Vec& phi) const;

  /// "actuator 6 (q6) would move at 16.3 in/s, beyond its speed limit of 16 in/s", "the TCP
  /// would leave the workspace: (…) in is outside x [...]...", in the language's units.
  std::string describe(const Violation& v) const;

  const kin::Robot& robot() const { return *robot_; }
  double tick_seconds() const { return tick_; }
  bool is_scaled() const { return scaled_; }
  double speed_fraction() const { return fv_; }
  double acceleration_fraction() const { return fa_; }
  double deceleration_fraction() const { return fd_; }
  const Vec& vmax() const { return v_; }
  const Vec& amax() const { return a_; }
  const Vec& dmax() const { return d_; }
  /// The TCP the workspace and obstacle checks are of, in the frame of the description's
  /// (with_tcp); nullopt: the description's own.
  const std::optional<kin::Pose>& tcp_offset() const { return tcp_; }

 private:
  const kin::Robot* robot_;
  double tick_;
  bool scaled_ = false;
  double fv_ = 1, fa_ = 1, fd_ = 1;
  Vec v_, a_, d_;
  std::optional<kin::Pose> tcp_;   // with_tcp
};

/// The TCP of Modal::tool in the frame of the robot description's TCP, D = T_tool⁻¹·T, so
/// the pose of the tool's TCP is forward(φ)·D and a target pose P of it is the description's
/// TCP at P·D⁻¹. nullopt when the modal has no tool.
std::optional<kin::Pose> tool_offset(const kin::Robot& robot, const Modal& m);

// ---- Planning --------------------------------------------------------------------------

/// Resolve a command's target into actuator values from `from` (snapped onto a limit it
/// lands within Limits::kSnap of; beyond that a PlanError naming the axis and its limits).
Vec resolve_target(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from);
Vec resolve_target(const kin::Robot& robot, const MotionCommand& cmd, const Vec& from);

/// Plan one segment from actuator position `from`: resolve the target, time it (§4.1), and
/// check every set point it would send, ticks 0 to N, against the programmed limits
/// (Limits::scaled by the command's modal fractions; the arm is at rest before tick 0 and
/// after tick N). Pure: the same robot, command and `from` give the same segment, with
/// index 0 and start_tick 0. Throws PlanError at the command's location, with the axis, the
/// value, the limit and how far into the motion. A segment of no ticks (every actuator's
/// distance within the time law's 1e-12 of zero) is no motion: q1 = q0 exactly, so the arm
/// never jumps by the round-off of a target where it already is. `data` is the caller's kinematics workspace
/// (solver scratch and counters; kin::Data): it changes no result, so one Robot may serve
/// several planning threads, each with its own. The overload without one makes a temporary.
Segment plan(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from);
Segment plan(const kin::Robot& robot, const MotionCommand& cmd, const Vec& from);
/// The same with the carriage at `carriage` when the segment starts (the overloads above take
/// the carriage's home, or 0 without one): world-frame targets are resolved with it, a
/// Carriage command moves it from there (planner/src/carriage.cpp).
Segment plan(const kin::Robot& robot, kin::Data& data, const MotionCommand& cmd, const Vec& from, double carriage);

/// The carriage's start-of-program position: [carriage] home, or 0 without a carriage.
double carriage_home(const kin::Robot& robot);

/// What the blending rule reads of the timeline a segment joins: its set point at a whole
/// tick, by Timeline::sample's rule (Timeline is one; a runtime's own copy of its timeline is
/// another).
class TimelineView {
 public:
  virtual Setpoint at(long tick) const = 0;

 protected:
  ~TimelineView() = default;
};

/// The blending rule of Timeline::attach (the header comment: §4.2's window, a blend zone,
/// `enable cartesianblend`'s Cartesian transition), one copy for every timeline: `seg`, to be
/// attached after `prev` with its start_tick already where it would start unblended, no
/// earlier than `now_tick`, is blended into when prev asked for it, the transition's window
/// has not begun before now_tick, and every tick of it and both joins are within `limits`
/// (the absolute limits; and within the blend zone). Then prev.blend_out, seg.blended_in,
/// seg.blend_in_at and seg.start_tick are set; otherwise seg is left unblended.
void blend_into(const Limits& limits, const TimelineView& timeline, Segment& prev, Segment& seg, long now_tick);

/// The segments attached so far, with their blends: what the trajectory task samples.
class Timeline {
 public:
  Timeline(const kin::Robot& robot, const Vec& start_q);

  /// Put a segment made by `plan` from end_q() on the timeline (cheap: a real-time runtime
  /// plans outside its lock and attaches inside it). `now_tick` is the earliest tick it may
  /// start at (the last tick whose set point was sent). When the previous segment asked for a
  /// continuous path and its slew has not ended before `now_tick`, the two are blended if
  /// every tick of the transition and both joins are within the absolute Limits; otherwise
  /// the new one starts when the previous one stops (or at now_tick, whichever is later).
  /// Throws PlanError (timeline unchanged) if the segment was not planned from end_q().
  const Segment& attach(Segment seg, long now_tick);

  /// Set point at global tick k (any order; fastest when k increases).
  Setpoint sample(long k) const;
  Setpoint sample(int k) const { return sample(static_cast<long>(k)); }
  /// q, q̇, q̈ of the timeline at a fractional tick t (seconds / T_t): a runtime that slows
  /// the current motion down along its path samples it at times between ticks.
  Setpoint sample(double t) const;

  /// Forget segments that end before tick k (they can no longer affect sampling).
  void retire_before(long k);
  /// End the timeline at rest at q from tick `tick` on: every segment is dropped (after a
  /// stop, what was queued is not run) and the next attached segment starts from q. The
  /// carriage rests at `carriage` (the overload without it: where the timeline has it at
  /// `tick`, exact unless a stop ramp slowed a carriage segment down).
  void rest_at(const Vec& q, long tick);
  void rest_at(const Vec& q, long tick, double carriage);

  /// Where the timeline ends (where `here` is) and the tick at which it is at rest there.
  const Vec& end_q() const { return end_q_; }
  /// Where the carriage is when the timeline ends.
  double end_carriage() const { return end_carriage_; }
  long end_tick() const;
  const std::deque<Segment>& segments() const { return segments_; }
  const Limits& limits() const { return limits_; }
  const kin::Robot& robot() const { return limits_.robot(); }
  double tick_seconds() const { return tick_; }

 private:
  Limits limits_;
  double tick_;
  Vec end_q_;
  double end_carriage_ = 0;
  long rest_tick_ = 0;
  std::deque<Segment> segments_;
  int next_index_ = 1;
};

/// plan + a Timeline in one object, for callers that plan and attach on one thread.
class Planner {
 public:
  Planner(const kin::Robot& robot, const Vec& start_q) : robot_(robot), timeline_(robot, start_q), data_(robot) {}

  /// Plan `cmd` from the end of the timeline and attach it (see Timeline::attach). Throws
  /// PlanError, leaving the timeline unchanged.
  const Segment& append(const MotionCommand& cmd, long now_tick = 0) { return timeline_.attach(plan(cmd), now_tick); }
  /// Plan without attaching: plan(robot, cmd, end_q()).
  Segment plan(const MotionCommand& cmd) const {
    return ups::plan::plan(robot_, data_, cmd, timeline_.end_q(), timeline_.end_carriage());
  }
  const Segment& attach(Segment seg, long now_tick) { return timeline_.attach(std::move(seg), now_tick); }
  Vec resolve_target(const MotionCommand& cmd, const Vec& from) const {
    return ups::plan::resolve_target(robot_, data_, cmd, from);
  }

  const Vec& end_q() const { return timeline_.end_q(); }
  long end_tick() const { return timeline_.end_tick(); }
  const std::deque<Segment>& segments() const { return timeline_.segments(); }
  Setpoint sample(long k) const { return timeline_.sample(k); }
  Setpoint sample(int k) const { return timeline_.sample(k); }
  Setpoint sample(double t) const { return timeline_.sample(t); }
  void retire_before(long k) { timeline_.retire_before(k); }

  Timeline& timeline() { return timeline_; }
  const Timeline& timeline() const { return timeline_; }
  const kin::Robot& robot() const { return robot_; }
  double tick_seconds() const { return timeline_.tick_seconds(); }

 private:
  const kin::Robot& robot_;
  Timeline timeline_;
  mutable kin::Data data_;   // the kinematics workspace: scratch that changes no result
};

}  // namespace ups::plan

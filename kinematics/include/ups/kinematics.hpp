// ups/kinematics.hpp — the leaf every other room may use.
//
// Three coordinate spaces (Cheng, §2): actuator q (what motors and encoders see), effective
// joint φ (a serial chain in modified D-H, Table 1 / Eq. 1) and Cartesian T (4×4 pose of the
// TCP in the world frame). Four maps between them (§3): direct q→φ, forward φ→T, inverse
// T→φ, indirect φ→q.
//
// Units inside the code: inches and radians. The robot file and the language speak inches
// and degrees; `Unit` records which an axis uses so the edges can convert.
//
// MODEL AND DATA (Pinocchio's split). A `Robot` is the model: built when the description is
// loaded — its tables too (the UPSarm's wrist look-up table, a generic robot's start table) —
// and never changed afterwards: no mutable member, no lazy initialisation, no lock, no
// thread. One Robot may therefore be shared by any number of threads, and a call's result
// depends only on its arguments. What a call may need to change lives in a `Data`, the
// caller's workspace: the numeric inverse's solver scratch (NLopt's SLSQP object, created
// with the Data so the hot path does not build one) and counters of what the calls did
// (calls, Newton iterations, restarts, fallbacks to SLSQP). A Data is made from its robot
// (`robot.make_data()` or `Data(robot)`), belongs to one thread at a time and is passed
// through `InverseOptions::data`; without one a call uses temporaries of its own and gives
// the same result. direct, indirect, forward and the Jacobian need no Data.
//
// Everything else that varies per call is passed in (seeds, options) or returned, and the
// hot path allocates nothing: vectors are `Vec`, Eigen vectors with inline storage for up to
// kMaxAxes values.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace ups::kin {

inline constexpr int kMaxAxes = 16;

/// A vector of actuator or joint values: dynamic size, fixed capacity, never on the heap.
using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxAxes, 1>;
/// Geometric Jacobian (6 × n, linear part on top), inline storage.
using Jacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, kMaxAxes>;
/// A pose of the TCP (or any frame): rotation and translation, inches.
using Pose = Eigen::Isometry3d;
/// A square matrix over the axes (inertia, ∂φ/∂q), inline storage.
using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxAxes, kMaxAxes>;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double deg2rad(double d) { return d * kPi / 180.0; }
inline constexpr double rad2deg(double r) { return r * 180.0 / kPi; }

/// The unit an axis is written in at the edges (robot file, language, trace).
enum class Unit { Inch, Degree };
std::string_view unit_name(Unit u);                  // "in" or "deg"
/// Internal value (in or rad) → external (in or deg), and back.
inline double to_external(Unit u, double v) { return u == Unit::Degree ? rad2deg(v) : v; }
inline double to_internal(Unit u, double v) { return u == Unit::Degree ? deg2rad(v) : v; }

/// One actuator: limits in internal units (in, in/s, in/s² or rad, rad/s, rad/s²).
struct ActuatorSpec {
  std::string name;
  Unit unit = Unit::Inch;
  double min = 0, max = 0;       // travel
  double vmax = 0, amax = 0, dmax = 0;
  double home = 0;               // calibrated home
  double counts_per_unit = 1;    // encoder counts per inch or per degree (external unit)
  /// The largest |commanded − measured| the controller accepts at a trajectory tick before
  /// it stops the arm (internal units; the file's `following_error`, default 1000 counts).
  double following_error = 0;
};

/// One effective joint: limits in internal units.
struct JointSpec {
  std::string name;
  Unit unit = Unit::Inch;
  double min = 0, max = 0;
};

/// Modal defaults of the language, per the robot (Cheng §7.1: 20 % of each maximum).
struct MotionDefaults {
  double speed = 0.2, acceleration = 0.2, deceleration = 0.2;
};

/// Timing of the controller (Cheng §6, §7.1: T_c = T_s = 1 ms, T_t = 32 ms).
struct Timing {
  double clock_ms = 1.0;   // T_c: real-time clock
  double servo_ms = 1.0;   // T_s: servo sample
  int tick_ms = 32;        // T_t: trajectory update, a whole number of clock periods
};

/// How far the planning task may run ahead of the arm (forward processing): at most
/// `segments` planned segments beyond the one moving, and none that would start more than
/// `seconds` after now. Every segment is checked before it is queued; after an error the arm
/// still finishes what is queued, so this also bounds how long it moves after one.
struct Lookahead {
  int segments = 4;
  double seconds = 10.0;
};

/// Safety inputs of the cell. `estop_input`: the digital input (from 1) of the emergency
/// stop chain, 0 when there is none; when it reads `estop_active`, the controller brings
/// the arm to a controlled stop and ends the program.
struct Safety {
  int estop_input = 0;
  bool estop_active = true;   // the input's state that means "stop" (on by default)
};

/// An axis-aligned box in the world frame (inches): the workspace the TCP must stay in, or an
/// obstacle it must stay out of.
struct Box {
  std::string name;
  Eigen::Vector3d min = Eigen::Vector3d::Zero(), max = Eigen::Vector3d::Zero();
  bool contains(const Eigen::Vector3d& p, double tol = 0) const {
    return (p.array() >= min.array() - tol).all() && (p.array() <= max.array() + tol).all();
  }
};

/// The self-propelled carriage that carries the arm up the stack (Cheng §1; Eq. 23's b_z, "a
/// variable which will be updated during operation"): one controlled axis along the world's
/// z, moved while the arm is at rest. Its position c adds to the base's world z:
/// T_b^w(c) = Tz(c)·T_b^w, T_b^w the description's [base] (the base at c = 0). Inches.
struct CarriageSpec {
  double min = 0, max = 0;           // travel
  double vmax = 0, amax = 0, dmax = 0;
  double home = 0;                   // where it is when the program starts
  /// What its drive lifts, the carriage and the arm on it (lb; the key `mass`, default 2000,
  /// chosen): the servo emulator's plant and the feedforward's m·(c̈ + g).
  double mass = 2000;
  double counts_per_unit = 2000;     // encoder counts per inch (default: the arm's slides')
  double following_error = 0.5;      // in (default 1000 counts)
};

/// Standard gravity in the project's units: 9.80665 m/s² = 386.0886 in/s². A mass of m lb
/// is m / kGravityInches internally (lbf·s²/in), so that mass × in/s² is a force in lbf.
inline constexpr double kGravityInches = 386.08858267716535;

/// One rigid body of the effective chain ([[dynamics.bodies]]): body i is moved by joint i and
/// fixed in frame i of the modified D-H chain (Table 1). Internal units: mass in lbf·s²/in,
/// centre of mass in inches (frame i), principal moments of inertia about the centre of mass
/// along frame i's axes in lbf·in·s².
struct BodySpec {
  std::string name;
  double mass = 0;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();
  Eigen::Vector3d inertia = Eigen::Vector3d::Zero();
};

/// The drive of one actuator ([[dynamics.drives]]), internal units (lbf and in, or lbf·in and
/// rad): the inertia of motor, gearing and screw reflected to the actuator (per in/s² or per
/// rad/s²), Coulomb friction C (the law C·atan(q̇)·2/π of Cheng Eq. 47), viscous friction V
/// (force per unit of q̇), and the force at the DAC's full scale (±32767 counts).
struct DriveSpec {
  double rotor = 0;
  double coulomb = 0;
  double viscous = 0;
  double force_limit = 0;
};

/// The rigid-body model of a robot ([dynamics]): gravity in the world frame (in/s²), the
/// bodies of the effective chain, the drives, and the package the arm may carry — a point
/// mass at the TCP with the inertia of a uniform box of `payload_size` (tool-frame axes).
struct DynamicsSpec {
  Eigen::Vector3d gravity{0, 0, -kGravityInches};
  double payload_max = 0;                                  // lb
  Eigen::Vector3d payload_size = Eigen::Vector3d::Zero();  // in
  std::vector<BodySpec> bodies;                            // one per joint
  std::vector<DriveSpec> drives;                           // one per actuator
};

/// What every robot description has, whatever its kinematics.
struct RobotInfo {
  std::string name;
  std::string source;              // file it came from ("<built-in>" for the default)
  Timing timing;
  MotionDefaults defaults;
  Lookahead lookahead;
  Safety safety;
  std::vector<ActuatorSpec> actuators;
  std::vector<JointSpec> joints;
  Pose base = Pose::Identity();    // T_b^w
  Pose tool = Pose::Identity();    // T_t^{last}
  /// Where the TCP may go ([workspace]: e.g. the trailer's interior) and what it must not
  /// enter ([[obstacles]]). The planner checks every planned motion against them.
  std::optional<Box> workspace;
  std::vector<Box> obstacles;
  /// [carriage]: the moving carriage, when the cell has one (b_z then varies); without it
  /// b_z is the constant of [base].
  std::optional<CarriageSpec> carriage;
  /// The rigid-body model ([dynamics]); absent when the description has none.
  std::optional<DynamicsSpec> dynamics;
};

/// The three spaces a position can be written in.
enum class Space { Actuator, Joint, Cartesian };
std::string_view space_name(Space s);   // "actuator", "joint", "trans"

/// A tagged position: values in one space (internal units), converted only through a Robot.
struct Position {
  Space space = Space::Actuator;
  Vec values;                       // actuator or joint values (unused for Cartesian)
  Pose pose = Pose::Identity();     // Cartesian pose in the world frame (unused otherwise)

  static Position actuator(const Vec& q) { return {Space::Actuator, q, Pose::Identity()}; }
  static Position joint(const Vec& phi) { return {Space::Joint, phi, Pose::Identity()}; }
  static Position trans(const Pose& T) { return {Space::Cartesian, Vec(), T}; }
};

/// rxyz(a, b, c): rotations about the fixed X, then Y, then Z axes, R = Rz(c)·Ry(b)·Rx(a)
/// (radians here; the language passes degrees through deg2rad).
Eigen::Matrix3d rxyz(double a, double b, double c);
/// The inverse of rxyz: angles (a, b, c) with b in [-π/2, π/2].
Eigen::Vector3d to_rxyz(const Eigen::Matrix3d& R);

/// Redundancy choice of the UPSarm (§3.3): φ7 = 0 (front) or π (top).
enum class LoadingMode { Front, Top };

enum class KinStatus {
  Ok,
  Unreachable,          // no configuration reaches the pose
  Singular,             // at or too near a singularity (UPSarm wrist: φ9 = 0)
  NoConvergence,        // an iterative solver spent its iteration budget without a solution
  OutOfLimits,          // a solution exists but violates a joint or actuator limit
  ConfigurationChange,  // the solution is on another branch than the seed / start
  InvalidInput,         // wrong size, NaN, ...
};
std::string_view status_name(KinStatus s);

/// The outcome of a kinematic map. `detail` names the axis or condition when it failed.
struct KinResult {
  KinStatus status = KinStatus::Ok;
  int iterations = 0;     // iterations of the numeric solver, when one ran
  int axis = -1;          // 0-based index of the offending axis, if any
  std::string_view detail;
  explicit operator bool() const { return status == KinStatus::Ok; }
};

class Data;
class Robot;

/// The arm drawn at φ, for views (the cell view's 3-D arm; not used by any computation of a
/// motion): the world pose of the base and of each link frame of the chain, the TCP, and the
/// rods of the parallel mechanisms — the UPSarm's slider-crank screw F–P of joint 3 (Fig. 4)
/// and its wrist's two extensible links R1–R6 and L1–L6 (Fig. 5), whose lengths are q3, q9
/// and q10. Allocates; not for the real-time path.
struct Skeleton {
  std::vector<Pose> frames;     // frames[0]: the base (T_b^w); frames[i]: link frame i (i = 1..n)
  std::vector<bool> prismatic;  // per joint (frame i + 1): slides rather than turns
  Pose tcp = Pose::Identity();
  struct Rod {
    std::string name;
    Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();   // ends, world frame
  };
  std::vector<Rod> rods;
};

/// Options of the inverse map.
struct InverseOptions {
  LoadingMode loading = LoadingMode::Front;
  /// Current (or previous set point's) joints: chooses the branch, seeds numeric solvers.
  const Vec* seed = nullptr;
  /// Eq. 33: along a trajectory φ1 is interpolated linearly in P_z between the values the
  /// planner found at the segment's ends. Unused when not set. P_z is the z of Eq. 25's
  /// P = (T_b^w)⁻¹·T·(T_t)⁻¹ (base frame, tool removed) at the path's ends; the model
  /// interpolates with the P_z of the pose it is solving, so φ1 equals phi1_begin and
  /// phi1_end exactly at the ends and varies linearly in P_z between them.
  struct PathContext {
    double phi1_begin, phi1_end, pz_begin, pz_end;
  };
  std::optional<PathContext> path;
  /// UPSarm: an explicit φ7 instead of the loading mode's 0 or π — e.g. interpolated along a
  /// straight line that starts at a taught position such as Listing 2's E (φ7 = 1.2°). Its
  /// cosine's sign must agree with `loading`. Eq. 31 then reads φ1 = P_z − a7·sin φ7.
  std::optional<double> phi7;
  /// Combined Cartesian-joint motion (Cheng §4.2, §8): the wrist's three joints are given
  /// (UPSarm: φ8, φ9, φ10, in radians; moved point-to-point by the planner) and the inverse
  /// places the TCP at T's position with them, T's orientation being ignored (the wrist and
  /// the arm determine it). Eqs. 27–36 hold for any point r of frame 7; with the TCP there,
  /// r = P_10^7 + R_10^7·t (t the tool's translation), they give φ1–φ6 (Eq. 31 becomes
  /// φ1 = P_z − (r_x·s7 + r_y·c7), P the TCP in the base frame). Only for models whose
  /// `wrist_joint()` is not -1; others return InvalidInput.
  std::optional<Eigen::Vector3d> wrist;
  /// The caller's workspace for this robot (solver scratch, counters), or null: the call then
  /// uses temporaries of its own. Either way the result is the same.
  Data* data = nullptr;
};

/// What the numeric inverse did in the calls made with one Data (for tests and benchmarks).
struct IkCounters {
  long calls = 0;            // inverse calls that ran the numeric solver
  long solved = 0;           // of which found a solution
  long iterations = 0;       // damped-Newton steps (SLSQP's polishing steps included)
  long evaluations = 0;      // SLSQP objective evaluations
  long restarts = 0;         // starts after a solver's first start in a call
  long slsqp_fallbacks = 0;  // calls in which SLSQP ran (Newton's budget spent, or SLSQP alone)
};

namespace detail {
/// Model-specific scratch kept in a Data (defined by the models in kinematics/src).
struct Workspace {
  virtual ~Workspace() = default;
};
}  // namespace detail

/// The kinematic model of one robot. Immutable after construction (tables included), so it
/// may be shared by threads; a call's mutable state is the caller's `Data`.
class Robot {
 public:
  explicit Robot(RobotInfo info) : info_(std::move(info)) {}
  virtual ~Robot() = default;
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;

  const RobotInfo& info() const { return info_; }
  int num_actuators() const { return static_cast<int>(info_.actuators.size()); }
  int num_joints() const { return static_cast<int>(info_.joints.size()); }
  /// The calibrated home in actuator space.
  Vec home() const;

  /// direct: q → φ. `seed` (joints of the previous set point) speeds numeric parts up;
  /// without it a model uses its cold-start method (UPSarm: the wrist look-up table).
  virtual KinResult direct(const Vec& q, Vec& phi, const Vec* seed = nullptr) const = 0;
  /// indirect: φ → q.
  virtual KinResult indirect(const Vec& phi, Vec& q) const = 0;
  /// forward: φ → T, the TCP in the world frame (T_b^w · chain · T_t).
  virtual Pose forward(const Vec& phi) const = 0;
  /// inverse: T → φ under the model's redundancy rules.
  virtual KinResult inverse(const Pose& T, const InverseOptions& opt, Vec& phi) const = 0;
  /// Geometric Jacobian of the TCP w.r.t. the effective joints, in the world frame.
  virtual void jacobian(const Vec& phi, Jacobian& J) const = 0;
  /// The joint whose value `InverseOptions::phi7` sets and whose sign of cosine is the
  /// loading mode (UPSarm: joint 7, index 6), or -1 when the model has no such redundancy.
  /// The planner interpolates it along Cartesian paths.
  virtual int loading_joint() const { return -1; }
  /// The first of the three wrist joints that `InverseOptions::wrist` gives (UPSarm: φ8,
  /// index 7), or -1 when the model's inverse cannot solve with a given wrist.
  virtual int wrist_joint() const { return -1; }
  /// The arm drawn at φ (Skeleton). By default only the base and the TCP.
  virtual Skeleton skeleton(const Vec& phi) const;

  /// One row of the effective chain in modified D-H (Craig): α_{i−1}, a_{i−1} (in), d_i (in),
  /// θ_i (offset), prismatic or revolute. The dynamics walk it (kin::Dynamics).
  struct ChainRow {
    double alpha = 0, a = 0, d = 0, theta = 0;
    bool prismatic = false;
  };
  /// The effective chain, one row per joint; empty when the model has none.
  virtual std::vector<ChainRow> chain() const { return {}; }
  /// The rates of the direct map at q (φ = direct(q)): J = ∂φ/∂q and the velocity-product
  /// term a = J̇·q̇, so that φ̇ = J·q̇ and φ̈ = J·q̈ + a. The virtual work of the actuators'
  /// forces F equals that of the joints' torques τ when F = Jᵀ·τ (Cheng Eq. 48 for joint 3).
  /// By default: central differences of direct (models override with closed forms).
  virtual KinResult direct_rates(const Vec& q, const Vec& phi, const Vec& qd, Matrix& J, Vec& jdot_qd) const;

  /// Proven bounds of the direct map, for checks that evaluate fewer set points than they
  /// prove (the planner's, planner/src/skip_check.hpp): for an anchor q_a with φ_a =
  /// direct(q_a) and a box [lo, hi] of actuator values that holds q_a, an enclosure
  /// [phi_lo, phi_hi] of direct(q) for every q in the box, on the branch through φ_a (the one a
  /// walk seeded set point to set point follows). False where the model has no proven bound
  /// (the default; also when the box leaves where the model's bound holds): the caller then
  /// evaluates every set point. Each model states its law and proof in its source
  /// (upsarm.cpp, dh_robot.cpp); docs/kinematics.md.
  virtual bool direct_enclosure(const Vec& qa, const Vec& phia, const Vec& lo, const Vec& hi, Vec& phi_lo,
                                Vec& phi_hi) const {
    (void)qa, (void)phia, (void)lo, (void)hi, (void)phi_lo, (void)phi_hi;
    return false;
  }
  /// The same for q on the straight segment q(s) = q_a + s·(q_b − q_a), s ∈ [0, 1] (what a
  /// point-to-point move under one law covers between two of its set points, Cheng §4.1):
  /// tighter where the motion's direction matters. By default the enclosure of the box that
  /// the segment spans.
  virtual bool direct_enclosure_line(const Vec& qa, const Vec& phia, const Vec& qb, Vec& phi_lo, Vec& phi_hi) const {
    return direct_enclosure(qa, phia, qa.cwiseMin(qb), qa.cwiseMax(qb), phi_lo, phi_hi);
  }
  /// The same for the straight segment from q_a to q_b when the direct map is known at both
  /// ends (φ_a = direct(q_a), φ_b = direct(q_b), one configuration): an enclosure [phi_lo,
  /// phi_hi] of direct(q(s)) for every s ∈ [0, 1] on the branch through both ends, and bounds
  /// tv_j ≥ ∫₀¹ |dφ_j/ds| ds of each joint's total variation along it (for a bound of the
  /// TCP's path length). Needs no evaluation between the ends, so one call can cover a whole
  /// move. False where the model has none (the default) or cannot prove one here.
  virtual bool direct_enclosure_between(const Vec& qa, const Vec& phia, const Vec& qb, const Vec& phib, Vec& phi_lo,
                                        Vec& phi_hi, Vec& tv) const {
    (void)qa, (void)phia, (void)qb, (void)phib, (void)phi_lo, (void)phi_hi, (void)tv;
    return false;
  }
  /// Upper bounds r_j ≥ |∂p/∂φ_j| of the rate of the TCP's position p (forward(φ)) with each
  /// joint, valid for every φ in the box [phi_lo, phi_hi] (a revolute joint: the farthest the
  /// TCP can be from its axis there; a prismatic one: 1). False where the model has none (the
  /// default).
  virtual bool tcp_rate_bounds(const Vec& phi_lo, const Vec& phi_hi, Vec& r) const {
    (void)phi_lo, (void)phi_hi, (void)r;
    return false;
  }

  /// Limit checks; return the first offending axis (0-based) or -1.
  int actuator_out_of_limits(const Vec& q, double tol = 1e-9) const;
  int joint_out_of_limits(const Vec& phi, double tol = 1e-9) const;

  /// Any position → actuator values. `current_q` is where the arm is (branch, seed).
  KinResult to_actuator(const Position& p, const Vec& current_q, const InverseOptions& opt,
                        Vec& q) const;
  /// Any position → joint values.
  KinResult to_joint(const Position& p, const Vec& current_q, const InverseOptions& opt,
                     Vec& phi) const;
  /// Any position → pose.
  KinResult to_pose(const Position& p, Pose& T) const;

  /// A workspace for calls on this robot (same as `Data(*this)`).
  Data make_data() const;

 protected:
  /// The scratch a call of this model keeps in a Data; none by default.
  virtual std::unique_ptr<detail::Workspace> make_workspace() const { return nullptr; }

  RobotInfo info_;
  friend class Data;
};

/// The caller's workspace for calls on one robot (Pinocchio's Data): solver scratch and
/// counters. Made from the robot it serves (which must outlive it), used by one thread at a
/// time, movable, not copyable. Passed through `InverseOptions::data`; a Data made for
/// another robot is refused (InvalidInput).
class Data {
 public:
  explicit Data(const Robot& robot) : robot_(&robot), workspace_(robot.make_workspace()) {}
  Data(Data&&) noexcept = default;
  Data& operator=(Data&&) noexcept = default;
  Data(const Data&) = delete;
  Data& operator=(const Data&) = delete;
  ~Data() = default;

  const Robot& robot() const { return *robot_; }
  /// What the calls made with this Data did; reset by assigning `{}`.
  IkCounters counters;
  /// The model's scratch (internal to kinematics/src); null for models that need none.
  detail::Workspace* workspace() const { return workspace_.get(); }

 private:
  const Robot* robot_;
  std::unique_ptr<detail::Workspace> workspace_;
};

inline Data Robot::make_data() const { return Data(*this); }

/// A bad or missing field in a robot description: what() reads
/// "FILE: KEY: expected ..., found ...".
class DescriptionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// A robot description or facts file that cannot be opened or read (an I/O error, not a bad
/// description: exit 74 rather than 65).
class DescriptionFileError : public DescriptionError {
 public:
  using DescriptionError::DescriptionError;
};

// ---- Calibration (kinematics/src/calibration.cpp) -----------------------------
//
// Fits chosen constants of a description to facts — pairs of a position in one space and its
// expected value in another — by bounded least squares with NLopt (LD_SLSQP with central-
// difference gradients, or LN_BOBYQA). File format: docs/robot-description.md.

/// One constant to fit: a TOML path into the description ("kinematics.a2", "tool.vect[0]",
/// "kinematics.slider_crank.f[1]"), with bounds and an optional start (else the file's value).
struct CalibrationParameter {
  std::string key;
  double min = 0, max = 0;
  std::optional<double> start;
};

/// A fact: `input` (actuator or joint values) must map to `output` in another space.
struct CalibrationFact {
  std::string name;
  Position input;                 // Space::Actuator or Space::Joint, internal units
  Space output = Space::Cartesian;
  Vec expected;                   // for an Actuator or Joint output, internal units
  Pose expected_pose = Pose::Identity();  // for a Cartesian output
  /// Per component. Cartesian: x, y, z (per inch), rx, ry, rz (per degree: the rotation
  /// vector of R·R_expectedᵀ in the world frame). Vectors: one per axis (per in or deg).
  std::vector<double> weights;
};

struct CalibrationProblem {
  std::string facts_source;        // the facts file
  std::string description_source;  // the description it starts from
  std::string description_text;
  std::vector<CalibrationParameter> parameters;
  std::vector<CalibrationFact> facts;
  std::string algorithm = "LD_SLSQP";  // or "LN_BOBYQA"
  double ftol_abs = 1e-20;
  double xtol_rel = 1e-12;
  int max_evaluations = 20000;
};

/// The residual of one fact, in external units (in, deg), unweighted, one per component.
struct FactResidual {
  std::string name;
  KinStatus status = KinStatus::Ok;  // the map failed if not Ok (residual then empty)
  std::vector<std::string> labels;   // "x", "rz", "q3", ...
  std::vector<std::string> units;    // "in" or "deg"
  std::vector<double> residual;      // actual − expected
  std::vector<double> weights;
  double weighted_norm = 0;
};

struct CalibrationResult {
  bool ok = false;
  std::string message;              // NLopt's outcome
  std::vector<double> start, values;  // per parameter
  double cost_start = 0, cost = 0;  // Σ (weight · residual)²
  int evaluations = 0;
  std::vector<FactResidual> residuals;   // after the fit
  std::string description;          // the fitted description (the input text, values replaced)
};

/// Reads a facts file (TOML). Throws DescriptionError.
CalibrationProblem load_calibration_problem(const std::string& facts_path);
/// Runs the fit.
CalibrationResult calibrate(const CalibrationProblem& problem);
/// Residuals of facts for a given robot (no fitting).
std::vector<FactResidual> evaluate_facts(const Robot& robot, const std::vector<CalibrationFact>& facts);


// ---- Dynamics (kinematics/src/dynamics.cpp) -------------------------------------------------

/// The rigid-body dynamics of a robot's effective chain and their image in actuator space.
/// The law (Cheng Eq. 47 without its friction terms, which belong to the drives):
///
///     τ = M(φ)·φ̈ + c(φ, φ̇) + g(φ)                          joint space, by recursive Newton–Euler
///     F = Jᵀ·τ(φ, J·q̇, J·q̈ + J̇·q̇) + R·q̈                    actuator space, by virtual work
///
/// with J = ∂φ/∂q the direct map's Jacobian (Robot::direct_rates; F₃ = T₃·∂φ₃/∂q₃ is Eq. 48,
/// the shoulder's two slides and the wrist's two links are the same principle through their
/// own rows of J), R the drives' reflected rotor inertias (diagonal). The actuator-space
/// inertia is M_q = Jᵀ·M·J + R and the bias b_q = Jᵀ·τ(φ, J·q̇, J̇·q̇), so F = M_q·q̈ + b_q.
///
/// Newton–Euler (Craig §6.5, here in the base frame for modified D-H): outward, for i = 1..n,
/// with z_i, O_i the axis and origin of frame i, r_i = O_i − O_{i−1}, ω₀ = α₀ = 0 and
/// a₀ = −g (gravity as an acceleration of the base):
///     revolute:  ω_i = ω_{i−1} + φ̇_i z_i,  α_i = α_{i−1} + φ̈_i z_i + ω_{i−1} × φ̇_i z_i,
///                a_i = a_{i−1} + α_{i−1} × r_i + ω_{i−1} × (ω_{i−1} × r_i)
///     prismatic: ω_i = ω_{i−1}, α_i = α_{i−1},
///                a_i = a_{i−1} + α_{i−1} × r_i + ω_{i−1} × (ω_{i−1} × r_i) + 2 ω_{i−1} × φ̇_i z_i + φ̈_i z_i
///     a_ci = a_i + α_i × p_i + ω_i × (ω_i × p_i)   (p_i = c_i − O_i, c_i the centre of mass)
///     F_i = m_i a_ci,  N_i = I_i α_i + ω_i × I_i ω_i
/// inward, for i = n..1: f_i = F_i + f_{i+1}, n_i = N_i + n_{i+1} + p_i × F_i + r_{i+1} × f_{i+1},
///     τ_i = z_i · n_i (revolute) or z_i · f_i (prismatic).
/// The inertia matrix by the composite-rigid-body method (Walker–Orin): bodies i..n as one
/// body of mass M_i, centre C_i and inertia I_Ci; a unit φ̈_j moves bodies j..n with the force
/// f = M_j z_j × (C_j − O_j), moment I_Cj z_j about C_j (revolute) or f = M_j z_j (prismatic),
/// and M_ij (i ≤ j) is that wrench's component on joint i's axis. Gravity likewise:
/// g_i = −z_i · M_i g (prismatic), −z_i · ((C_i − O_i) × M_i g) (revolute).
///
/// The payload (lb, up to the description's payload_max) is added to the last body as a point
/// mass at the TCP with a uniform box's inertia. Every call is a pure function of its
/// arguments; nothing allocates.
class Dynamics {
 public:
  /// The robot must have a [dynamics] table and a chain (DescriptionError otherwise). It must
  /// outlive the Dynamics.
  explicit Dynamics(const Robot& robot);
  const Robot& robot() const { return *robot_; }
  const DynamicsSpec& spec() const { return spec_; }

  /// τ = M(φ)φ̈ + c(φ, φ̇) + g(φ) (g left out when `with_gravity` is false).
  void joint_torques(const Vec& phi, const Vec& phid, const Vec& phidd, double payload_lb, Vec& tau,
                     bool with_gravity = true) const;
  /// g(φ): the joint torques that hold the arm still.
  void joint_gravity(const Vec& phi, double payload_lb, Vec& g) const;
  /// M(φ), composite rigid bodies.
  void joint_inertia(const Vec& phi, double payload_lb, Matrix& M) const;
  /// Energies, for checks: kinetic ½Σ(m v_c² + ωᵀIω) with the bodies' velocities taken by
  /// central differences of their poses (independent of the recursion), potential −Σ m g·c.
  double kinetic_energy(const Vec& phi, const Vec& phid, double payload_lb) const;
  double potential_energy(const Vec& phi, double payload_lb) const;
  /// The principal inertia of body i alone about its joint's axis (revolute) or its mass
  /// (prismatic): what Cheng §5 keeps for joint 3 ("only the inertia of the crank").
  double own_inertia(int joint) const;

  /// Actuator space at (q, q̇): M_q = JᵀMJ + R, b_q = Jᵀτ(φ, Jq̇, J̇q̇) (gravity and velocity
  /// terms), g_q = Jᵀg(φ), and J itself. `phi_seed`: joints near q (speeds the direct map).
  struct ActuatorModel {
    Vec phi;
    Matrix J;     // ∂φ/∂q
    Matrix M;     // M_q
    Vec bias;     // b_q
    Vec gravity;  // g_q
    Matrix Mphi;  // M(φ)
    Vec gphi;     // g(φ)
  };
  KinResult actuator_model(const Vec& q, const Vec& qd, double payload_lb, const Vec* phi_seed,
                           ActuatorModel& out) const;
  /// F = M_q q̈ + b_q: the actuator forces of a motion (no friction).
  KinResult actuator_forces(const Vec& q, const Vec& qd, const Vec& qdd, double payload_lb, Vec& F,
                            const Vec* phi_seed = nullptr) const;

 private:
  struct Frames;
  void frames(const Vec& phi, double payload_lb, Frames& f) const;
  void torques(const Frames& f, const Vec& phid, const Vec& phidd, bool with_gravity, Vec& tau) const;
  void inertia_and_gravity(const Frames& f, Matrix* M, Vec* g) const;
  const Robot* robot_;
  DynamicsSpec spec_;
  std::vector<Robot::ChainRow> chain_;
};

/// Load a robot description (TOML). Throws DescriptionError.
std::unique_ptr<Robot> load_robot_file(const std::string& path);
std::unique_ptr<Robot> parse_robot(std::string_view toml_text, const std::string& source_name);
/// The default robot, compiled in from examples/robots/upsarm.toml.
std::string_view default_robot_toml();
std::unique_ptr<Robot> default_robot();

}  // namespace ups::kin

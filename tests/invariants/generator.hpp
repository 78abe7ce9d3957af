// Random motion programs, written in the language's text, for the motion-invariants tool.
//
// A program is a straight sequence of statements (no loops: every motion statement runs once,
// in the order written, so the k-th segment the controller plans is the k-th motion statement
// that the planner accepted). What it holds, drawn from one seed:
//
//   - point-to-point moves to actuator(...), joint(...) and trans(rxyz(...), vect(...))
//     targets, and single-axis moves `move @i v` / `move #i v` (now and then exactly on a limit);
//   - straight lines `moves P`, arcs `movec VIA, P` and splines `movesp P1, ..., Pn` of the TCP
//     from where the arm is;
//   - modal settings between them: speed, acceleration and deceleration fractions in (0, 1],
//     square or half-sine ramps (enable/disable sinusoidalaccel, sinusoidaldecel), blending
//     (enable/disable continuouspath, quinticblend), the UPSarm's `loading front|top`;
//   - `wait T`, `sync`, `set output N on|off`, `print here`, positions held in variables;
//   - on a robot with a [carriage], carriage moves `carriage Z` (the arm at rest: the planner
//     never blends them), now and then exactly on the carriage's travel limit, the arm's TCP
//     (which rises with it) kept inside the workspace and out of the obstacles; after one, now
//     and then the pose the TCP had in the world before it, `move trans(...)` between
//     `enable worldframe` and `disable worldframe` (the arm reaching the same point of the
//     trailer lower or higher down: Eq. 23's b_z, T_b^w(c) = Tz(c)·[base]);
//   - and at the end `sync` and `print here`.
//
// Targets are drawn to be reachable, using the robot's kinematics only (never the planner):
// effective-joint configurations inside the joint limits whose actuator values (indirect map)
// are inside the actuator limits and whose TCP is inside the workspace box; on a robot with a
// redundancy rule (the UPSarm: φ7 from the loading mode, φ1 from the height, Cheng §3.3) each
// configuration is replaced by the one the inverse map gives for its pose, so a Cartesian path
// can start from it. Cartesian paths go to small perturbations of the configuration the arm is
// estimated to be in, and the generator checks a few poses along them with the inverse map.
// Nothing guarantees that the planner accepts every motion: a refusal (a limit between the
// checked points, a workspace excursion of a point-to-point move, a configuration change) is
// the planner doing its job; the tool counts them.
//
// Numbers are written with at most 6 decimals, as `print` writes positions, and every target
// is recorded as the value its text denotes (internal units), so the oracle knows exactly
// where each motion must end.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::inv {

/// A small deterministic generator (splitmix64): the same seed gives the same program on any
/// machine and any standard library (std::uniform_real_distribution is not specified bit for bit).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double u() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }   // [0, 1)
  double u(double a, double b) { return a + (b - a) * u(); }
  int pick(int n) { return static_cast<int>(next() % static_cast<std::uint64_t>(n)); }   // [0, n)
  bool chance(double p) { return u() < p; }

 private:
  std::uint64_t s_;
};

/// What a motion statement asks for, as its text says (internal units).
struct Target {
  enum class Kind { Actuator, Joint, Pose, SingleActuator, SingleJoint, Carriage };
  Kind kind = Kind::Actuator;
  kin::Vec values;                       // Actuator, Joint
  kin::Pose pose = kin::Pose::Identity();   // Pose
  int axis = -1;                         // Single*: 0-based
  double value = 0;                      // Single*; Carriage: the carriage's target (in)
};

/// The modal fractions a statement was issued with (the program's own bookkeeping).
struct Fractions {
  double speed = 0.2, acceleration = 0.2, deceleration = 0.2;
};

/// One motion statement of a generated program.
struct Motion {
  int line = 0;                          // 1-based line of the statement
  plan::MotionKind kind = plan::MotionKind::PointToPoint;
  Target target;                         // where it ends
  Fractions modal;
  bool continuous = false;               // issued with continuouspath enabled
  bool quintic = false;                  // ... and quinticblend
  /// A world-frame pose (`enable worldframe`) repeated after a carriage move: the pose the TCP
  /// had in the world when the carriage move began (world_pose, as its text denotes); the
  /// target (pose) is the same pose in the frame of the forward map with the carriage where it
  /// then is, Tz(−c)·world_pose. The motion is not blended into the next.
  bool world = false;
  kin::Pose world_pose = kin::Pose::Identity();
  /// The TCP stood at world_pose (to its text's rounding) before the carriage move: false once
  /// a statement before it was taken out of the program (a refusal, the minimizer).
  bool world_start_known = true;
  /// "move actuator", "move joint", "move trans", "move @", "move #", "moves", "movec", "movesp",
  /// "carriage", "move trans (world)".
  std::string word() const;
};

struct Program {
  std::uint64_t seed = 0;
  std::string text;
  std::vector<Motion> motions;           // in program order
  int print_here_line = 0;               // the final `print here` (its output is the last line printed)
  /// The motion statement on `line`, or null.
  const Motion* motion_at(int line) const;
};

/// The mix of a program (weights are relative).
struct Mix {
  int motions = 20;                      // motion statements per program
  double p2p = 0.40, single = 0.10, line = 0.25, arc = 0.12, spline = 0.13;
  double modal_change = 0.35;            // chance of each modal statement before a motion
  double continuous = 0.5;               // chance that a continuouspath switch turns it on
  double quintic = 0.4;
  double at_limit = 0.08;                // chance that a drawn joint (or a single-axis value) sits on a limit
  double wait = 0.05, sync = 0.04, io = 0.03, here = 0.02, variable = 0.25;
  double loading_switch = 0.06;          // robots with a loading joint
  double carriage = 0.08;                // robots with a [carriage]: chance of a carriage move before a motion
  double world_repeat = 0.6;             // ... followed by the TCP's world pose before it
  double reach = 1.0;                    // scale of Cartesian excursions
};

/// A random program for `robot` from `seed`.
Program generate(const kin::Robot& robot, std::uint64_t seed, const Mix& mix = {});

/// A number as the generator writes it: at most 6 decimals, trailing zeros dropped ("-0" as "0").
std::string number(double v);
/// The value a number's text denotes (what the compiler reads).
double number_value(double v);

}  // namespace ups::inv

// ups/lang.hpp — the robot language: lexer, parser, compiler to bytecode, VM.
//
// The VM knows nothing of planning or time. It talks to the arm only through `Machine`
// (LinuxCNC's canon.hh is the model): every call carries the source location of the
// statement that made it. Motion statements do not block the program (forward processing);
// the Machine decides when a statement that needs the arm settled returns.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::lang {

using plan::SourceLoc;

/// The arm as the program sees it. Implemented by the runtime's controller (through the app)
/// and by TraceMachine, which prints each call for --check and golden tests.
class Machine {
 public:
  virtual ~Machine() = default;
  /// Queue a motion; returns once it is accepted (the lookahead may make it wait).
  /// Throws plan::PlanError for a target beyond a limit, unreachable, etc.
  virtual void motion(const plan::MotionCommand& cmd) = 0;
  /// Return when the arm has stopped after everything queued.
  virtual void sync(const SourceLoc& loc) = 0;
  /// Let `seconds` pass after the arm has stopped.
  virtual void dwell(double seconds, const SourceLoc& loc) = 0;
  /// Digital I/O of the driver (emulated by default). wait_input returns when input n is `on`.
  virtual void set_output(int n, bool on, const SourceLoc& loc) = 0;
  virtual void wait_input(int n, bool on, const SourceLoc& loc) = 0;
  /// The commanded position at this point of the program (after everything queued), in
  /// actuator space.
  virtual kin::Vec here(const SourceLoc& loc) = 0;
};

}  // namespace ups::lang

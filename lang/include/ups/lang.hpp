// ups/lang.hpp — the robot language: lexer, parser, compiler to bytecode, VM.
//
// The VM knows nothing of planning or time. It talks to the arm only through `Machine`
// (LinuxCNC's canon.hh is the model): every call carries the source location of the
// statement that made it. Motion statements do not block the program (forward processing);
// the Machine decides when a statement that needs the arm settled returns.
#pragma once

#include <atomic>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <stdexcept>
#include <string_view>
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
  /// The same without waiting for the arm: where the queued motion will end. The VM seeds
  /// conversions between spaces (`joint(G)`, ...) with it, so they choose the branch the arm
  /// will be on when the converted position is used.
  virtual kin::Vec commanded(const SourceLoc& loc) = 0;

  // The I/O values and timed waits (`input(n)`, `output(n)`, `wait input n on timeout t`,
  // `pulse output n t`). The defaults let a Machine written before them still compile: the
  // first three refuse (a runtime error at the statement), the pulse is made of the calls
  // above.
  /// Whether input n is on, read after the arm has stopped.
  virtual bool input(int n, const SourceLoc& loc);
  /// Whether output n is on (as the program last set it).
  virtual bool output(int n, const SourceLoc& loc);
  /// After the arm has stopped, wait until input n is `on` or `timeout` seconds have passed;
  /// returns whether the input came (false: the time was up).
  virtual bool wait_input_for(int n, bool on, double timeout, const SourceLoc& loc);
  /// After the arm has stopped: output n on, `seconds` pass, output n off.
  virtual void pulse_output(int n, double seconds, const SourceLoc& loc);
};


/// A compile or runtime diagnostic. The CLI prints `format(d)`:
///   FILE:LINE:COL: error: message
///     <the source line>
///     <spaces>^~~~
/// followed, for runtime errors, by one line per active procedure call.
struct Diagnostic {
  std::string file;
  int line = 0, column = 0, length = 1;
  std::string message;
  std::string source_line;              // the text of that line, without its newline
  std::vector<std::string> call_stack;  // runtime errors: "in NAME called at FILE:LINE", innermost first
};
std::string format(const Diagnostic& d);

class Program;   // compiled bytecode, constants, line/column table; immutable

struct CompileResult {
  /// The errors kept as diagnostics: the first ones found (at most this many), sorted.
  static constexpr int kMaxErrors = 20;
  std::shared_ptr<const Program> program;   // null when there are errors
  std::vector<Diagnostic> errors;           // the first kMaxErrors errors of every file, in one run
  long more_errors = 0;                     // errors found beyond those (counted, not kept)
};
/// "and 12 more errors\n" for a result with more errors than it keeps ("" otherwise).
std::string format_more_errors(const CompileResult& r);

/// What a compilation may know beyond the program's text.
struct CompileOptions {
  /// Digital inputs and outputs the driver carries, each numbered 1 to io_count (the
  /// servo-board protocol carries 32 of each, docs/driver-protocol.md); a literal I/O number
  /// beyond it is a compile error. 0: unknown, any whole number from 1 is accepted (give the
  /// Vm the same count, Vm::set_io_count, so computed numbers are checked too).
  int io_count = 0;
  /// Allow calls to procedures and reads of globals this program does not define (the
  /// REPL: an earlier input defined them); checked at run time instead.
  bool allow_unresolved = false;
  /// Line number of the first line of the text (the REPL numbers lines across inputs).
  int first_line = 1;
};

/// Compile a file (and what it includes, relative to the including file). The robot checks
/// what can be known at compile time (value counts of actuator()/joint(), axis indices).
/// The program is produced only when there is no error; an inconsistency of the compiler
/// itself (its stack bookkeeping, the verifier of the bytecode) is reported as an error
/// "internal compiler error: ..." and produces no program either.
CompileResult compile_file(const std::string& path, const kin::Robot& robot);
CompileResult compile_file(const std::string& path, const kin::Robot& robot, const CompileOptions& opt);
CompileResult compile_source(std::string_view text, const std::string& name, const kin::Robot& robot);
CompileResult compile_source(std::string_view text, const std::string& name, const kin::Robot& robot,
                             const CompileOptions& opt);

/// The bytecode listing (`upsrun --disasm`).
void disassemble(const Program& p, std::ostream& out);

/// A runtime error: its diagnostic carries the statement's location and the call stack.
/// A plan::PlanError thrown by the Machine reaches the caller as a RuntimeError.
class RuntimeError : public std::runtime_error {
 public:
  explicit RuntimeError(Diagnostic d) : std::runtime_error(d.message), diag(std::move(d)) {}
  Diagnostic diag;
};

/// The running statement was interrupted (VmLimits::interrupt became true): the operator
/// stopped it. Not a RuntimeError: nothing is wrong with the program. `diag` names the
/// statement the program was at; the Vm keeps its globals and procedures.
class Interrupted : public std::runtime_error {
 public:
  explicit Interrupted(Diagnostic d) : std::runtime_error("interrupted"), diag(std::move(d)) {}
  Diagnostic diag;
};

/// Bounds on one run() of a Vm, so that no program can run without end, unnoticed, or take
/// the machine's memory. The steps are checked at every backward jump and procedure call
/// (the only ways a program can run for long), so a straight-line stretch between two checks
/// is at most a program's length; work that takes longer than a step counts as more:
///
///   a backward jump or a call                        1 step
///   a call into the Machine (motion, wait, I/O, here) kMachineCallSteps
///   making a string of n bytes                       n / kBytesPerStep steps
///
/// and the interrupt is polled at least every kPollSteps steps and every MiB of a long
/// copy, so no instruction delays a stop by more than a few milliseconds.
struct VmLimits {
  /// Steps a run may take; 0: no bound. With `progress` set, the steps counted are those
  /// since the last check (every kPollSteps steps with an interrupt, else when the budget is
  /// spent) that found `progress` changed: a program stalls, rather than runs long, when it
  /// takes so many steps without any motion or time passing. When spent, run() throws RuntimeError
  /// at the line the program was at ("... ran N steps ...").
  long max_steps = 0;
  /// Polled at the same points (every step when set); when true, run() throws Interrupted.
  const std::atomic<bool>* interrupt = nullptr;
  /// A count the Machine moves on whenever the program gets anywhere: a motion handed over
  /// that moves the arm, time passing. Null: every step counts.
  const std::atomic<std::uint64_t>* progress = nullptr;
  /// Bytes the program's values (strings, positions, and what holds them) may take at once;
  /// 0: no bound. A value that would take more is a RuntimeError at its line ("out of
  /// memory"), and nothing of it is made.
  std::size_t max_memory = 0;

  static constexpr long kMachineCallSteps = 1000;
  static constexpr std::size_t kBytesPerStep = 64;   // about the time of one loop iteration
  static constexpr long kPollSteps = 256;
};

/// Runs programs against a Machine; `print` goes to `out`. Globals persist across run()
/// calls (the REPL keeps one Vm).
class Vm {
 public:
  Vm(const kin::Robot& robot, Machine& machine, std::ostream& out);
  ~Vm();
  Vm(const Vm&) = delete;
  Vm& operator=(const Vm&) = delete;
  void set_limits(const VmLimits& limits);
  /// Digital I/O numbers the driver carries (CompileOptions::io_count): a computed I/O number
  /// beyond it is a runtime error at its line. 0 (the default): any whole number from 1.
  void set_io_count(int count);
  void run(const Program& p);   // throws RuntimeError or Interrupted
 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A Machine that prints every call, one line each once it has returned, to `out` and
/// forwards it to `inner`. Lines read `@FILE:LINE WHAT` (docs/language.md, "The
/// TraceMachine line format"), e.g. `@listing1.ups:3 move @3 50.75 | speed 0.2 accel 0.5 sin
/// decel 0.2 sin`. `inner` may be null: then each command is planned by a plan::Planner of
/// its own (the same target resolution and limit checks as a real run; a failure throws
/// plan::PlanError), `here` is the planner's last target, and `wait input` returns at once.
class TraceMachine : public Machine {
 public:
  TraceMachine(const kin::Robot& robot, Machine* inner, std::ostream& out);
  void motion(const plan::MotionCommand& cmd) override;
  void sync(const SourceLoc& loc) override;
  void dwell(double seconds, const SourceLoc& loc) override;
  void set_output(int n, bool on, const SourceLoc& loc) override;
  void wait_input(int n, bool on, const SourceLoc& loc) override;
  kin::Vec here(const SourceLoc& loc) override;
  kin::Vec commanded(const SourceLoc& loc) override;
  /// With no inner machine the I/O is a loopback plug: input n is on when output n was last
  /// set on (so `set output 2 on` then `wait input 2 on timeout 1` comes at once, and a wait
  /// for an input nothing sets times out after its time), except that `wait input` without
  /// a timeout returns at once.
  bool input(int n, const SourceLoc& loc) override;
  bool output(int n, const SourceLoc& loc) override;
  bool wait_input_for(int n, bool on, double timeout, const SourceLoc& loc) override;
  void pulse_output(int n, double seconds, const SourceLoc& loc) override;
 private:
  const kin::Robot& robot_;
  Machine* inner_;
  std::ostream& out_;
  std::unique_ptr<plan::Planner> planner_;   // only when there is no inner machine
  std::vector<bool> outputs_;                // only when there is no inner machine
};

/// The language side of an interactive session: lines in, each statement compiled and run
/// in one Vm as soon as it is complete (a block when its `end` arrives), with line numbers
/// counted across the inputs ("<repl>:LINE"). Globals and procedures persist; an input may
/// use what an earlier one defined. Reading a terminal, signals and what the arm does between
/// statements belong to the caller (ups::session's REPL).
class Repl {
 public:
  Repl(const kin::Robot& robot, Machine& machine, std::ostream& out, CompileOptions opt = {});
  struct Result {
    enum Kind { More, Ran, CompileError, RuntimeError, Interrupted } kind = Ran;
    std::vector<Diagnostic> diagnostics;   // the errors, or where an interruption found the program
  };
  /// One line of input (without its newline): More while a block is open.
  Result feed(const std::string& line);
  /// The end of the input: run what is pending (an unfinished block is a compile error).
  Result finish();
  /// Drop the pending lines (the operator cleared them).
  void clear();
  /// A block is open: the next line continues it.
  bool continuing() const { return !chunk_.empty(); }
  Vm& vm() { return vm_; }

 private:
  Result run_chunk();
  const kin::Robot& robot_;
  Vm vm_;
  CompileOptions opt_;
  std::string chunk_;
  int next_line_ = 1, chunk_line_ = 1;
};

}  // namespace ups::lang

// ups/session.hpp — running a program against a robot and a driver, as upsrun, the REPL and
// the cell view do: the one place that owns the policy of a run.
//
//   - One pass, checked ahead of motion: the program (the VM) is the planning task; it runs
//     ahead of the arm by the robot's bounded lookahead, and every segment is checked
//     (rt::Controller::submit, plan::Planner) before it is queued. After a program error the
//     queued, checked motion finishes and the arm rests at its end.
//   - Every interruption is a controlled stop (rt::Controller): SIGINT and SIGTERM, the run's
//     time (--stop-after), the emergency-stop input, driver faults.
//   - Outputs are opened before anything moves and every write is checked.
//   - Typed errors map to exit codes here and nowhere else (Exit).
// apps/ only parse options and call upsrun() (or the REPL).
#pragma once

#include <atomic>
#include <functional>
#include <iosfwd>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/lang.hpp"
#include "ups/runtime.hpp"

namespace ups::session {

/// Exit codes of every ups program (sysexits; 128 + the signal for an operator's stop; 3 a
/// check that stopped at its horizon: the program was checked only up to it). The same values
/// as apps/cli_exit.hpp's, which upscal and upsboard use.
enum class Exit : int { Ok = 0, Incomplete = 3, Usage = 64, Data = 65, Software = 70, Io = 74, Interrupt = 130, Terminate = 143 };
inline int code(Exit e) { return static_cast<int>(e); }

/// An error and the exit code it means: a usage error (64), a bad program or robot
/// description (65), a runtime error (70), an I/O error (74). what() is the whole message.
class Failure : public std::runtime_error {
 public:
  Failure(Exit c, const std::string& msg) : std::runtime_error(msg), exit(c) {}
  Exit exit;
};

// ---- robots, drivers and inputs -----------------------------------------------------------

/// The robot description at `path` (empty: the built-in UPSarm). A file that cannot be read
/// is Failure(Io), a bad description Failure(Data).
std::unique_ptr<kin::Robot> load_robot(const std::string& path);

/// An emulated input event, "N=on@T" or "N=off@T": input N changes at T seconds.
struct InputEvent {
  int n = 0;
  bool on = true;
  double t = 0;
};
/// Failure(Usage) when `spec` is not one.
InputEvent parse_input_event(const std::string& spec);

/// The driver a run goes to, with the model its feedforward comes from.
struct Drivers {
  std::unique_ptr<rt::Driver> driver;
  std::vector<rt::AxisDynamics> dynamics;       // empty: no feedforward
  std::shared_ptr<const rt::Feedforward> feedforward;   // the rigid-body feedforward (replaces dynamics)
  rt::ServoEmulator* emulator = nullptr;        // the emulator, when it is one (its report)
  bool external_inputs = false;                 // a real board: inputs cannot be known ahead
};
/// The feedforward and the emulated plant (`--feedforward`, `--package`).
struct DriverOptions {
  rt::FeedforwardMode feedforward = rt::FeedforwardMode::Full;
  double package_lb = 0;   // the emulator's plant carries it (the program may declare it or not)
  double time_scale = 1.0; // a board's requests carry T_t / time_scale of wall time
};
/// "emulator" (the cycle-accurate servo emulator, default), "ideal" (follows every set point
/// exactly) or "net:HOST:PORT" (a servo board over UDP; an absent board is Failure(Io)).
/// Emulated inputs follow `inputs`; with `loopback` each output drives the input of its number.
/// A board runs on the clock: its requests carry the trajectory period T_t / `time_scale` of
/// wall time, which must be the board's (`upsboard --time-scale`): `options.time_scale`.
Drivers make_drivers(const std::string& spec, const kin::Robot& robot, const std::vector<InputEvent>& inputs,
                     bool loopback, const DriverOptions& options = {});

// ---- writers --------------------------------------------------------------------------------

/// The robot as JSON (actuators and joints with their limits in external units, workspace
/// and obstacles).
void describe_robot(const kin::Robot& robot, std::ostream& out);
/// What ran, for the table and the JSON: the segments (the last ones of a long run), the
/// run's totals, and the stop if there was one.
struct RunSummary {
  std::vector<rt::SegmentReport> segments;
  rt::ReportTotals totals;
  std::optional<rt::StopReport> stop;
};
RunSummary summary(const rt::Controller& c);
/// The planned segments as JSON: {"tick_ms", "total_ticks", "segments": [...]}. After a stop,
/// total_ticks is the tick the arm came to rest at, each segment says whether it "ran",
/// was "stopped" or was "not run", and "stop" gives the tick and the line.
void plan_json(const kin::Robot& robot, const std::vector<rt::SegmentReport>& segments, std::ostream& out);
void plan_json(const kin::Robot& robot, const RunSummary& run, std::ostream& out);
/// The planned segments as a table, one line per segment and the total. After a stop, the
/// segment that was stopped and those planned and not run say so, and the total is what ran.
void segment_table(const kin::Robot& robot, const std::vector<rt::SegmentReport>& segments, std::ostream& out);
void segment_table(const kin::Robot& robot, const RunSummary& run, std::ostream& out);
/// The emulated servos' largest following error.
void servo_summary(const rt::ServoEmulator& servo, const kin::Robot& robot, std::ostream& out);
/// `--servo-report`: {"servo_hz", "feedforward", "package_lb", "axes": [{"name",
/// "max_following_error", "rms_following_error", "max_following_error_counts",
/// "saturated_ms"}], "faults": [...]}, errors in the axis's unit (in or deg); a robot's
/// [carriage] is one more entry, named "carriage" (in).
void servo_report(const rt::ServoEmulator& servo, const kin::Robot& robot, std::string_view feedforward,
                  const std::vector<std::string>& faults, std::ostream& out);
/// `--servo-trace`: one CSV row per servo sample, `t` (s), then per axis qN_cmd (the board's
/// reference), qN (its encoder), uN (the DAC's output, lbf or lbf·in); inches and degrees.
/// With a robot's [carriage] and the emulator that runs it (`servo`), three more columns:
/// c_cmd, c (the carriage's reference and encoder, in) and uc (its drive, lbf).
/// Virtual time only (rows come from the servo loop). The file is created by the constructor
/// (Failure(Io) when it cannot be); a failed write is remembered.
class ServoTraceWriter {
 public:
  ServoTraceWriter(const kin::Robot& robot, const std::string& path, const rt::ServoEmulator* servo = nullptr);
  ~ServoTraceWriter();
  ServoTraceWriter(const ServoTraceWriter&) = delete;
  ServoTraceWriter& operator=(const ServoTraceWriter&) = delete;
  void row(double t, const kin::Vec& cmd, const kin::Vec& measured, const kin::Vec& u);
  bool close();
  bool failed() const { return failed_; }
  const std::string& path() const { return path_; }

 private:
  void flush_pending();
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
  bool failed_ = false;
};

/// The trace: a CSV row per trajectory tick (set point, velocity, acceleration, measured
/// position, the set point's TCP), in external units; the file is created by the constructor
/// (Failure(Io) when it cannot be). Rows come from the controller's on_tick, on the clock
/// thread in real time: there they are copied into a preallocated ring (no allocation, no
/// lock, no wait) and written by a thread of the writer's own, so the trajectory task never
/// waits for the disk. A ring that is full when a row comes is a failed write (the run stops
/// under control and exits 74), never a silent loss or a growth. A failed write is
/// remembered (failed()) and every later row dropped.
class TraceWriter {
 public:
  static constexpr int kRingRows = 4096;   // 131 s of trajectory ticks at 32 ms
  /// The ring for a clock `time_scale` times faster than the wall clock: 10 s of wall time
  /// (the writer's thread may be kept from the CPU that long on a busy machine), at least
  /// kRingRows, at most 65536 rows (21 MB for the UPSarm).
  static int ring_rows(const kin::Robot& robot, double time_scale);
  TraceWriter(const kin::Robot& robot, const std::string& path, bool threaded, int ring_rows = kRingRows);
  ~TraceWriter();
  TraceWriter(const TraceWriter&) = delete;
  TraceWriter& operator=(const TraceWriter&) = delete;
  void row(const rt::Command& c, const kin::Vec& measured);
  /// Write what is queued and close the file; false when anything failed.
  bool close();
  bool failed() const { return failed_; }
  const std::string& path() const { return path_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
  std::atomic<bool> failed_{false};
};

// ---- signals --------------------------------------------------------------------------------

/// SIGINT and SIGTERM while the guard lives: the handler records the signal and sets the
/// interrupt flag of the run in progress (VmLimits::interrupt, polled by the VM) — nothing
/// else, as a handler must. SIGPIPE is ignored, so a closed pipe is a failed write (74),
/// not a kill in the middle of a motion.
class SignalGuard {
 public:
  SignalGuard();
  ~SignalGuard();
  SignalGuard(const SignalGuard&) = delete;
  SignalGuard& operator=(const SignalGuard&) = delete;
  /// The signal number that arrived (0: none), as rt::Controller::Options::operator_stop reads it.
  static const std::atomic<int>& signal();
  static void clear();
  /// The flag a signal also sets (the VM's interrupt); null: none.
  static void set_interrupt(std::atomic<bool>* flag);
};

// ---- running a program ----------------------------------------------------------------------

/// One thing to tell the operator: data, which each program words with its own name
/// (format). `where` is FILE:LINE (empty: none); a diagnostic is already whole
/// (FILE:LINE:COL: error: ..., with its source line).
struct Note {
  enum class Kind { Info, Error, Diagnostic };
  Kind kind = Kind::Info;
  std::string where;
  std::string text;
};
/// "PROGRAM: text" (no location), "FILE:LINE: error: text", a diagnostic as it is; each
/// ends with a newline. An empty program name leaves the prefix out.
std::string format(const Note& n, std::string_view program);
std::string format(const std::vector<Note>& notes, std::string_view program);

/// How a run ended: the exit code, what to tell (notes; message is their text without a
/// program's name), the stop if there was one.
struct Outcome {
  Exit exit = Exit::Ok;
  std::vector<Note> notes;
  std::string message;               // format(notes, ""): empty when there is nothing to say
  std::optional<rt::StopReport> stop;
  std::optional<lang::Diagnostic> error;   // the program's runtime error, if it had one
  bool horizon_reached = false;      // check: the program went on beyond the check's horizon
};
/// What a stop means for a run: its exit code and its note (T: the trajectory tick, s).
/// Every operator stop reads "stopped by the operator (SIGINT|SIGTERM|who) at FILE:LINE
/// (tick N, t s)", and the rest of the stop is told in ticks after that one.
Outcome stopped(const rt::StopReport& s, double T);

/// One program run on a robot and its driver, in one pass: the VM is the planning task,
/// rt::Controller owns time and the stops. The session is the Machine the VM talks to.
class Session {
 public:
  struct Config {
    bool realtime = false;
    double time_scale = 1.0;
    std::optional<double> stop_after;       // seconds: a controlled stop then, exit 0
    /// Check mode: `wait input` returns at once (a board's inputs cannot be known), the VM
    /// has a step budget, and the run ends once the planned motion reaches `horizon`
    /// seconds.
    bool check = false;
    /// VM steps the program may take without getting anywhere — without a motion that
    /// moves the arm or time passing (lang::VmLimits) — before it is stopped as an error at
    /// its line (0: unbounded). Real time needs none: the clock and --stop-after end a run.
    long max_steps = 0;
    /// Bytes the program's values may take at once (0: unbounded), lang::VmLimits::max_memory.
    std::size_t max_memory = 0;
    std::optional<double> horizon;          // seconds of planned motion
    const std::atomic<int>* signal = nullptr;   // SignalGuard::signal(), or a test's own
    /// Print each motion command as the VM gives it (TraceMachine lines), for --check.
    std::ostream* trace_commands = nullptr;
    /// The name the interactive session puts before what it tells (its stops, its errors).
    std::string program = "upsrun";
    /// How many of the last segments the table at the end keeps (rt::Controller::Options).
    int report_segments = 1000;
  };
  Session(const kin::Robot& robot, Drivers& drivers, Config cfg, std::ostream& prints);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  /// Called with every set point (rt::Controller::on_tick).
  void on_tick(std::function<void(const rt::Command&, const kin::Vec&)> f);
  /// Asked at every call of the program's into the machine and after every trajectory tick
  /// (on the clock thread in real time: keep it cheap and thread-safe): a non-empty answer
  /// stops the arm (a controlled stop) and ends the run with exit 74 and that message (an
  /// output that can no longer be written).
  void check_outputs(std::function<std::string()> f);
  /// The same check, cheap and lock-free, for the clock thread: true once an output failed
  /// (its wording comes from check_outputs' function, off the clock thread). Without it the
  /// tick asks check_outputs' function.
  void outputs_failed(std::function<bool()> f);

  /// Runs the whole program, and brings the arm to rest however it ends.
  Outcome run(const lang::Program& program);
  /// The same, but the clock keeps running and a stop is forgotten once the arm is at rest
  /// (rt::Controller::settle, clear_stop), so the next call starts where the arm came to
  /// rest: the cell view runs many programs and jogs on one session. After a fault that
  /// allowed no controlled stop the arm takes nothing more, and every later run says so.
  Outcome run_kept(const lang::Program& program);
  /// The interactive session on this robot and driver: statements run as they are complete;
  /// returns the exit code (0, or 65/70 when a statement failed and the input is not a terminal).
  int repl(std::istream& in, std::ostream& out, std::ostream& err, bool interactive);
  /// How the interactive session looks on a terminal.
  struct ReplOptions {
    bool interactive = false;   // a terminal: libedit (editing, Tab completion), prompts, a result after each motion
    std::string banner;         // printed first on a terminal
    std::string history;        // the file the history is read from and saved to ("": none)
  };
  /// The same with its looks. Besides statements it takes `:help`, `:quit` (also `quit`,
  /// `exit`), `:where` (the arm in the three spaces), `:load FILE` (its lines, as if typed),
  /// `:robot` (the robot's axes and limits).
  int repl(std::istream& in, std::ostream& out, std::ostream& err, const ReplOptions& opt);

  rt::Controller& controller();
  const kin::Robot& robot() const { return robot_; }
  /// The tick at which the motion submitted so far ends (lock-free: for a progress line).
  long planned_end_tick() const { return planned_end_.load(std::memory_order_relaxed); }

  // ---- for an interface beside the run (a cell view, a pendant): any thread, no lock ----
  /// The motion core's state as last published (tick, τ, mode, end tick, stop, line).
  rt::MotionState state() const { return ctl_->state(); }
  /// Feed hold and its resume; a controlled stop (`who` is told in the stop's message:
  /// "stopped by the operator (who) at FILE:LINE").
  void pause() { ctl_->pause(); }
  void resume() { ctl_->resume(); }
  void stop(std::string_view who) { ctl_->request_stop(rt::StopReason::Operator, who); }

 private:
  class Machine;
  lang::VmLimits vm_limits() const;
  std::optional<Outcome> estop_at_start();
  const kin::Robot& robot_;
  Drivers& drivers_;
  Config cfg_;
  std::ostream& prints_;
  std::unique_ptr<rt::Controller> ctl_;
  std::unique_ptr<Machine> machine_;
  std::function<void(const rt::Command&, const kin::Vec&)> tick_;
  std::function<std::string()> check_outputs_;
  std::function<bool()> outputs_failed_;
  void install_tick();
  Outcome run_program(const lang::Program& program, bool keep);
  std::atomic<bool> output_failed_{false};
  std::atomic<long> planned_end_{0};
  mutable std::mutex failure_mu_;
  std::string output_failure_;
  std::string output_failure() const;
};

/// The text of `loc` for messages: "FILE:LINE" ("" when unknown).
std::string where(const plan::SourceLoc& loc);

// ---- upsrun -------------------------------------------------------------------------------

/// upsrun's options, as the command line gives them.
struct Options {
  /// In virtual time, the steps a program may take without getting anywhere (Config::max_steps).
  static constexpr long kMaxIdleSteps = 100'000'000;
  /// The default budget of the program's values (--memory-limit, in MiB).
  static constexpr std::size_t kDefaultMemoryMiB = 256;
  std::string robot_file;                 // empty: the built-in UPSarm
  std::string driver = "emulator";
  std::vector<std::string> inputs;        // "N=on@T"
  bool loopback = false;
  bool realtime = false;
  double time_scale = 1.0;
  std::optional<double> stop_after;
  std::string trace_path, plan_json_path;
  std::string feedforward = "full";       // off, paper or full
  double package = 0;                     // lb: what the emulated plant carries
  std::string servo_report_path, servo_trace_path;
  bool check = false;
  std::optional<double> check_horizon;
  bool disasm = false, describe = false;
  /// The interactive session on a terminal runs in real time unless this is set.
  bool virtual_time = false;
  /// A line of progress on standard error for a run longer than two seconds (upsrun sets it
  /// when standard error is a terminal).
  bool progress = false;
  std::size_t memory_limit_mib = kDefaultMemoryMiB;   // 0: unbounded
  std::string script;                     // "-": standard input; empty: the interactive session
};

struct Streams {
  std::istream& in;
  std::ostream& out;
  std::ostream& err;
  bool interactive = false;   // standard input is a terminal (the REPL uses libedit)
};

/// Everything upsrun does; returns the exit code. Never throws.
int upsrun(const Options& options, Streams io);

}  // namespace ups::session

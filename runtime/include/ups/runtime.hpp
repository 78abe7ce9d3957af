// ups/runtime.hpp — owns time. The paper's real-time structure (§6), in virtual time:
//
//   clock interrupt, every T_c = 1 ms:   count; every T_t/T_c counts resume the trajectory task;
//                                        the driver's servo loop steps once (T_s = 1 ms)
//   trajectory task, every T_t = 32 ms:  send the set point (encoder counts + feedforward) to
//                                        the driver, then compute the next one from the plan
//   planning task, in the time left:     run the program (forward processing), plan the next
//                                        segment from the current and next targets
//
// In virtual time the planning task runs between trajectory ticks and the clock only moves
// when the program has to wait: when the lookahead queue is full, or a statement needs the
// arm settled (sync, wait, I/O, here). Runs are deterministic to the bit.
//
// In real time (Options::realtime) the same tasks run on threads as in the paper: a clock
// thread wakes every T_c (steady_clock, absolute deadlines, SCHED_FIFO when permitted) from the
// start of the run, steps the driver, and every T_t/T_c wakes runs the trajectory task; the
// caller's thread is the planning task.
//
// Two halves that share no lock. The motion core (one trajectory cycle per call: the
// timeline's segments, the rate state machine, the limits check of every set point, the
// driver) is single-threaded: virtual time calls it on the caller's thread, real time on the
// clock thread. The planning side (Controller's public calls) plans a segment, fits and checks
// its blend with the segment before it against what it knows the core will run, and hands the
// checked segment over through a fixed-capacity single-producer/single-consumer queue; the
// core publishes its state as a snapshot the other threads read without a lock, and gives
// each segment it is done with back through a second queue, to be freed on the planning
// thread. The core never waits for the planning side, never allocates and never frees: a
// segment that comes too late for its blend (the blend's start already passed) starts from
// rest instead — a continuous path degrades to point-to-point (§6), which needs no new check
// (every segment is checked from rest when it is planned).
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/drivers.hpp"
#include "ups/planner.hpp"

namespace ups::rt {

using kin::Vec;


/// A runtime error the program cannot go past (e.g. waiting for an input that never comes).
class RuntimeFault : public std::runtime_error {
 public:
  RuntimeFault(plan::SourceLoc loc, const std::string& msg) : std::runtime_error(msg), loc(std::move(loc)) {}
  plan::SourceLoc loc;
};

/// A summary of one planned segment, as the CLI and the golden tests read it.
struct SegmentReport {
  int index = 0;
  int line = 0;
  std::string command;
  long start_tick = 0;
  int accel_ticks = 0, slew_ticks = 0, decel_ticks = 0, blend_ticks = 0;
  long end_tick = 0;
  /// What became of it, once the run is over (Planned while it may still run).
  enum class Fate { Planned, Ran, Stopped, NotRun };
  Fate fate = Fate::Planned;
  /// Stopped: the timeline tick at which the arm came to rest on it.
  long rest_tick = 0;
};

/// The whole run's segments, of which report() keeps only the last ones (a bounded ring:
/// a run's memory does not grow with its length).
struct ReportTotals {
  long segments = 0;        // segments planned in all
  long shown = 0;           // of them kept in report()
  long planned_ticks = 0;   // the end tick of the last planned segment
};

/// Why the arm was stopped before the program asked it to.
enum class StopReason {
  Operator,        // SIGINT (Ctrl-C), or request_stop from an interface
  Terminate,       // SIGTERM
  StopAfter,       // Options::stop_after: the run's time is up
  EmergencyStop,   // the robot description's emergency-stop input
  Fault,           // the driver or the controller's own checks
  Internal,        // an internal error (an exception) in the trajectory task
  Output,          // an output of the run could no longer be written (request_stop by the session)
};
std::string_view stop_reason_name(StopReason r);

/// How a stop went. The typed fields are what the trajectory task recorded (without
/// allocating); `message` is their wording, made off the clock thread.
struct StopReport {
  StopReason reason = StopReason::Operator;
  std::string message;           // the fault's text, or what asked for the stop
  long tick = 0;                 // trajectory tick at which the stop began
  long rest_tick = 0;            // tick of the first set point at rest (== tick when at rest already)
  plan::SourceLoc loc;           // the motion in progress at the stop, or where the program was waiting
  int segment = 0;               // the segment in progress at the stop (0: none, the arm was at rest)
  bool controlled = true;        // a ramp within the deceleration limits brought the arm to rest
                                 // (false: the hardware allowed none; its brakes hold the arm)
  bool moving = true;            // the arm was moving when the stop began (false: already at rest)
  std::optional<DriverFault> fault;   // the fault that caused it (reason Fault)
  std::optional<plan::Violation> violation;   // a set point that would have broken a limit
  bool left_path = false;        // no rate along the path kept the limits: the arm stopped along its tangent
  int signal = 0;                // Operator/Terminate from a signal: its number
};

/// Thrown into the planning task (the program) once the arm has been stopped: the program
/// cannot go on. The session asks the controller for the report and ends the run.
class Stopped : public std::runtime_error {
 public:
  explicit Stopped(StopReport r) : std::runtime_error(r.message), report(std::move(r)) {}
  StopReport report;
};

/// The motion core's mode (the rate state machine's state).
enum class MotionMode : std::uint8_t { Run, Ramp, Hold, Resume, Trim, Coast, Halted, Dead };
std::string_view motion_mode_name(MotionMode m);

/// The motion core's state, as the core published it at the end of its last cycle: read by
/// any thread without a lock (Controller::state), e.g. a cell view's display.
struct MotionState {
  long tick = 0;            // trajectory ticks sent
  double tau = -1;          // timeline time (ticks) of the last set point made
  double done_tau = -1;     // ... of the last one whose cycle finished
  long end_tick = 0;        // where the core's timeline ends, at rest
  MotionMode mode = MotionMode::Run;
  bool started = false;     // the first set point has been sent
  bool stopping = false;    // a stop has begun (its report: Controller::stop_report)
  bool halted = false;      // ... and is complete: the arm rests
  bool paused = false;      // a feed hold is in force (ramping down or holding)
  int segment = 0;          // the segment of the last set point (0: at rest)
  int line = 0;             // the program line of the motion in progress (or of the program's last call)
  long accepted = 0;        // segments the core has taken from the queue (or dropped)
  long halts = 0;           // stops completed so far
  long cycles = 0;          // trajectory cycles run (with idle time skipped in one)
  bool have_last = false;   // a set point's cycle has finished
  long clears = 0;          // stops cleared (clear_stop) so far
  long outputs_applied = 0; // set_output requests carried out so far
  std::uint64_t inputs = 0; // real time: inputs 1 to 64 (bit n − 1), as the I/O port read them
  std::uint64_t outputs = 0;   // real time: outputs 1 to 64 (bit n − 1), as the port holds them
  bool has_next_event = false;   // a scheduled input change is due ...
  double next_event = 0;         // ... at this time (seconds from the start)
};

/// The controller: the paper's clock, trajectory task and planning queue (§6) over a
/// MotionDriver and an IoPort, owning the timeline of planned segments.
///
/// The carriage (`carriage Z`) runs on a driver that carries its axis
/// (MotionDriver::carries_carriage: the ideal driver, the servo emulator, the board driver); on another, submit
/// refuses a carriage move with a PlanError at its line before anything moves.
///
/// Forward processing and its bound. `submit` plans a command (plan::Planner: every set point
/// checked against every limit before it is queued) and queues it; it waits first while the
/// queue holds `lookahead.segments` segments beyond the one moving or its end lies more than
/// `lookahead.seconds` ahead, or while the segments handed to the core and not yet given back
/// fill the core's fixed capacity (2·lookahead.segments + 8). Nothing moves that has not been
/// checked; a command that fails its checks throws PlanError and nothing of it is queued, so
/// the arm comes to rest at the end of the last checked motion when the program ends there
/// (`finish`).
///
/// Stops. Every way a motion can end early — the operator (request_stop, or the signal flag of
/// Options::operator_stop, polled every tick), the run's time (stop_after), the emergency-stop
/// input, a driver fault that still allows one — runs a controlled stop along the current path:
/// the timeline is time-scaled, the set point at tick k+1 taken at timeline time
/// τ_{k+1} = τ_k + (ρ_k + ρ_{k+1})/2 with rate ρ (1 as planned, 0 at rest), so the set point is
/// q = Q(τ), q̇ = Q̇(τ)·ρ, q̈ = Q̈(τ)·ρ² + Q̇(τ)·(ρ_{k+1} − ρ_k)/T_t, where Q is the planned
/// timeline. Each tick lowers ρ by as much as every actuator's deceleration limit allows:
///     ρ_{k+1} = max(0, ρ_k − min_i (0.98·d_i − |Q̈_i|·ρ_k²)·T_t / |Q̇_i|),
/// i over the actuators and the carriage (Command::carriage: its c = C(τ), ċ = Ċ(τ)·ρ, c̈ as
/// q̈, and its own dmax), so a stop in the middle of a carriage move, the arm at rest, ramps
/// the carriage down within its deceleration limit;
/// then checks the set point with plan::Limits (the carriage's by check_carriage; position,
/// velocity, acceleration, the change of velocity since the last tick, effective joints,
/// workspace with the TCP raised by the carriage) and halves the step until it
/// passes, holding the rate (ρ_{k+1} = ρ_k: the path's own acceleration, scaled by ρ²) when no
/// step does, then ρ·(1 ∓ f) for f = 0.01, 0.03, 0.1 (a lower rate scales the path's own
/// acceleration by ρ², a change adds Q̇·Δρ/T_t). The arm thus comes to rest on the path it was
/// following (Cartesian motion stays on its line), within d_i = dmax of each actuator, the
/// absolute limits. What was queued after the stop point is dropped; the program gets Stopped
/// at its next call.
///
/// Feed hold. `pause` runs the same ramp down and holds; `resume` runs the mirror ramp up with
/// a_i = amax to the rate kTrimRate (0.9), then trims back onto the planned ticks: the timeline
/// time is fractional after a ramp, and set points sampled between the planned ticks were never
/// checked by the planner (a spline may slow down harder between its ticks than at them). The
/// trim holds the rate until one tick to ρ_a and a linear ramp of kTrimTicks (K = 64) ticks to
/// ρ = 1 land exactly on a whole tick N:  (ρ + ρ_a)/2 + K·(ρ_a + 1)/2 = N − τ, taken when
/// |ρ_a − ρ| ≤ (1 − ρ)/(K + 1) (within 1/(1 − ρ) = 10 ticks of holding; the rate 0.9 leaves
/// the path's accelerations 19 % of margin between its ticks). From N on the set points
/// are the planned ones, bit for bit, a whole number of ticks late. Every scaled set point is
/// checked like any other.
///
/// When no rate along the path gives a set point within the limits, the arm leaves the path
/// along its tangent, every actuator slowing down in proportion to stop together within dmax
/// (q̇' = q̇·(1 − T_t/t_s), t_s = max_i |q̇_i|/d_i, the carriage one more i), and the run ends
/// with a stop (reason Fault)
/// whose message says so; a tangent set point that would still break a limit is not sent (the
/// stop is then uncontrolled). docs/motion-invariants.md gives how often the randomized runs
/// needed the tangent stop.
///
/// Faults. A DriverFault (thrown by the driver, reported by its fault(), or found by the
/// controller: a measured position farther from its set point than the actuator's
/// following_error, or the carriage's beyond [carriage] following_error) ends the run: with a controlled stop when the fault is stoppable, with no
/// further set point otherwise. An exception of any other type in the trajectory task is an
/// internal error (StopReason::Internal): the arm stops along the tangent of its last set point
/// (the law above, which needs no timeline), as long as the driver takes set points.
/// Exceptions never leave the clock thread.
///
/// Idle time in virtual time passes in one step when nothing can change (the arm at rest, the
/// driver settled, only a dwell, a scheduled input or stop_after to wait for): the skipped
/// ticks call no on_tick, so a trace shows the gap in its tick column.
///
/// Threads. The planning calls (submit, sync, dwell, set_output, wait_input, here, commanded,
/// settle, finish, clear_stop, report) belong to one thread, the planning task. The operator's
/// calls (request_stop, pause, resume) and the readers (state, now, paused, faulted, timing,
/// stop_report) may come from any thread, on_tick included: they take no lock and never wait.
class Controller {
 public:
  /// Where a test may park the planning thread (Options::planning_hook), holding whatever it
  /// holds there, to show that the clock thread never waits for it.
  enum class PlanningPoint {
    Planned,    // a segment planned and fitted to its predecessor, not yet handed over
    MidPush,    // the segment written into the queue's slot, not yet published
    Waiting,    // inside a wait, between reading the core's state and waiting for the next tick
    Freeing,    // giving back the memory of segments the core is done with
  };
  struct Options {
    /// Bounds of forward processing; by default the robot description's [lookahead].
    std::optional<kin::Lookahead> lookahead;
    /// The model the trajectory task computes feedforward from (empty: none is sent).
    std::vector<AxisDynamics> dynamics;
    /// The rigid-body feedforward (rt::Feedforward: off, paper or full) with the payload of
    /// the segment each set point comes from; when set it replaces `dynamics`. The core calls
    /// it on the clock's path: it allocates nothing (its workspace is fixed-size).
    std::shared_ptr<const Feedforward> feedforward;
    /// Run the clock and trajectory task on a thread, in real time.
    bool realtime = false;
    /// Real time only: the clock runs this many times faster than the wall clock (tests).
    double time_scale = 1.0;
    /// `wait input` returns at once, as if the input had come (checking a program for a real
    /// board, whose inputs cannot be known in advance).
    bool assume_inputs = false;
    /// Stop the arm, as an operator would, this many seconds after the start.
    std::optional<double> stop_after;
    /// Polled every trajectory tick: a signal number (SIGINT, SIGTERM) set by a signal
    /// handler asks for an operator stop. Null: none.
    const std::atomic<int>* operator_stop = nullptr;
    /// How many of the last segments report() keeps (older ones are counted in totals()).
    int report_segments = 1000;
    /// Tests: called on the planning thread at each PlanningPoint.
    std::function<void(PlanningPoint)> planning_hook;
  };
  /// Real time only: how well the clock kept its deadlines.
  struct TimingStats {
    long clock_periods = 0;
    double max_lateness_us = 0;   // of a clock wake-up past its deadline (wall-clock µs)
    long late_periods = 0;        // wake-ups later than one whole clock period
    bool realtime_priority = false;   // SCHED_FIFO was granted
    /// Segments the program asked to blend (continuous path) that the core started at rest
    /// instead: they were handed over after their blend's first tick had passed (the planning
    /// task fell behind the clock). The first of them, for the warning.
    long missed_blends = 0;
    plan::SourceLoc first_missed_blend;
  };
  /// What the run holds in memory, and the most it held (a run's memory is bounded).
  struct MemoryStats {
    long segments_in_flight = 0, segments_in_flight_peak = 0;   // handed to the core, not yet freed
    long capacity = 0;                                          // the core's fixed capacity
    long report_records = 0, report_records_peak = 0;           // kept for report()
  };
  Controller(const kin::Robot& robot, MotionDriver& motion, IoPort& io, Options opt);
  Controller(const kin::Robot& robot, Driver& driver, Options opt) : Controller(robot, driver, driver, std::move(opt)) {}
  Controller(const kin::Robot& robot, Driver& driver) : Controller(robot, driver, driver, Options{}) {}
  ~Controller();
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  /// Real time: start the clock now (idempotent; every planning call starts it too). A run
  /// starts it before the program runs, so that the run's time passes and the operator's
  /// stops work whatever the program does. Set on_tick before.
  void start();

  // ---- the planning task (the program) ----------------------------------------------
  /// Plan and queue a motion (PlanError: nothing of it is queued). Throws Stopped after a stop.
  void submit(const plan::MotionCommand& cmd);
  /// Let time pass until the arm has stopped.
  void sync(const plan::SourceLoc& loc = {});
  /// Stop, then let `seconds` pass.
  void dwell(double seconds, const plan::SourceLoc& loc = {});
  void set_output(int n, bool on, const plan::SourceLoc& loc);
  void wait_input(int n, bool on, const plan::SourceLoc& loc);
  /// The same for at most `timeout` seconds: whether the input came (false: the time was up,
  /// also when nothing will ever change the input). With Options::assume_inputs: true at once.
  bool wait_input(int n, bool on, double timeout, const plan::SourceLoc& loc);
  /// Input n, read after the arm has stopped (assume_inputs: false, as nothing is known).
  bool input(int n, const plan::SourceLoc& loc);
  /// Output n as last set.
  bool output(int n, const plan::SourceLoc& loc) const;
  /// The commanded position after everything submitted (waits for the arm, as `here` does).
  Vec here(const plan::SourceLoc& loc = {});
  /// The same without waiting: where the submitted motion will end.
  Vec commanded();
  /// The program is at `loc` (busy computing, not calling the machine): a stop now names it.
  void at(const plan::SourceLoc& loc);

  // ---- the operator (any thread) --------------------------------------------------------
  /// Ask for a controlled stop (it begins at the next trajectory tick). Takes no lock and
  /// never allocates on the clock thread: callable from any thread, on_tick included. The
  /// message (who asked: "pendant") is kept to 120 bytes.
  void request_stop(StopReason reason, std::string_view message = {});
  /// Feed hold: ramp the motion down to rest on its path and hold there; resume ramps it up
  /// again and goes on as planned. Polled at the next tick, like request_stop.
  void pause();
  void resume();
  bool paused() const;

  /// End of the program (or of its run after an error or a stop): bring the arm to rest —
  /// let the queued motion finish, or finish the stop in progress (begun now if a stop was
  /// asked for and not yet begun) — then stop the clock thread. Returns how the arm was
  /// stopped, if it was. No on_tick call follows its return.
  std::optional<StopReport> finish();
  /// The same without stopping the clock (the REPL, between statements): the arm at rest,
  /// and how it was stopped, if it was.
  std::optional<StopReport> settle();
  /// After a stop (REPL): forget it; the arm stands where it stopped and takes new motions
  /// from there. Not after a fault that allowed no controlled stop.
  void clear_stop();
  /// Set once a stop has been asked for or has begun; the program's VM polls it
  /// (VmLimits::interrupt), and a signal handler may set it too (lock-free), so that a
  /// program busy without calling the machine still stops.
  std::atomic<bool>& interrupt_flag() { return stopping_; }
  std::optional<StopReport> stop_report() const;

  /// Called with each set point at the end of its cycle (so `measured` is where the driver
  /// got to while that set point was in force). In real time it runs on the clock thread:
  /// it must not block or allocate (session::TraceWriter queues rows in a preallocated ring).
  void on_tick(std::function<void(const Command&, const Vec& measured)> f) { on_tick_ = std::move(f); }

  /// The core's state as last published (any thread, no lock).
  MotionState state() const;
  /// Trajectory ticks sent so far.
  long now() const;
  TimingStats timing() const;
  MemoryStats memory() const;
  /// The driver has faulted and allows no further set point.
  bool faulted() const;
  double tick_seconds() const { return tick_; }
  /// The last Options::report_segments segments planned, each with what became of it.
  std::vector<SegmentReport> report() const;
  ReportTotals totals() const;
  /// Tick at which the arm stops after everything submitted so far (ticks of the timeline:
  /// equal to trajectory ticks until a pause or a stop scales time).
  long end_tick() const;

 private:
  class Core;
  struct Mirror;
  struct Records;
  template <class Pred, class Until>
  void wait_until(Pred done, const plan::SourceLoc& loc, Until idle_until);
  template <class Pred>
  void wait_until(Pred done, const plan::SourceLoc& loc);
  void drain();
  void resync_after_halt(const MotionState& s);
  void hook(PlanningPoint p) const;
  void stop_clock();
  void clock_thread();
  StopReport word_stop() const;
  [[noreturn]] void throw_stopped() const;
  void set_program_loc(const plan::SourceLoc& loc);

  const kin::Robot& robot_;
  IoPort& io_;                        // count() and external() only, but in virtual time
  Options opt_;
  kin::Lookahead lookahead_;
  double tick_;
  std::unique_ptr<Core> core_;        // the motion core (its thread only, but for its queues and snapshot)
  std::unique_ptr<Mirror> mirror_;    // the planning side's view of the timeline (planning thread)
  std::unique_ptr<Records> records_;  // the report's ring and totals (planning thread)
  kin::Data kin_data_;                // the planning task's kinematics workspace (its thread only)
  bool carriage_axis_ = false;        // the driver carries the carriage (MotionDriver::carries_carriage)
  std::string driver_name_;           // for the refusal of a carriage move on another
  plan::SourceLoc program_loc_;       // where the program last called (planning thread)
  std::atomic<bool> stopping_{false};
  std::thread clock_;
  std::atomic<bool> clock_started_{false};
  std::atomic<bool> stop_clock_{false};
  long halts_seen_ = 0;
  long pushed_ = 0, returned_ = 0, in_flight_peak_ = 0;
  long missed_blends_ = 0;          // blends the core could not make (drain)
  plan::SourceLoc first_missed_blend_;
  char ask_message_[128] = {};
  std::atomic<int> ask_state_{0};     // 0 none, 1 being written, 2 written
  std::function<void(const Command&, const Vec&)> on_tick_;
};

}  // namespace ups::rt

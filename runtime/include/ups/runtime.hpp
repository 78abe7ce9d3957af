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
// thread wakes every T_c (steady_clock, absolute deadlines, SCHED_FIFO when permitted), steps
// the driver, and every T_t/T_c wakes runs the trajectory task; the caller's thread is the
// planning task. It plans a segment outside the lock and attaches it inside (cheap), so the
// trajectory task never waits for planning; a segment attached after its predecessor's slew
// has ended is not blended (a continuous path degrades to point-to-point, §6).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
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
};

/// Why the arm was stopped before the program asked it to.
enum class StopReason {
  Operator,        // SIGINT (Ctrl-C), or request_stop from an interface
  Terminate,       // SIGTERM
  StopAfter,       // Options::stop_after: the run's time is up
  EmergencyStop,   // the robot description's emergency-stop input
  Fault,           // the driver or the controller's own checks
};
std::string_view stop_reason_name(StopReason r);

/// How a stop went.
struct StopReport {
  StopReason reason = StopReason::Operator;
  std::string message;           // the fault's text, or what asked for the stop
  long tick = 0;                 // trajectory tick at which the stop began
  long rest_tick = 0;            // tick of the first set point at rest (== tick when at rest already)
  plan::SourceLoc loc;           // the motion in progress at the stop, or where the program was waiting
  bool controlled = true;        // a ramp within the deceleration limits brought the arm to rest
                                 // (false: the hardware allowed none; its brakes hold the arm)
  std::optional<DriverFault> fault;   // the fault that caused it (reason Fault)
};

/// Thrown into the planning task (the program) once the arm has been stopped: the program
/// cannot go on. The session asks the controller for the report and ends the run.
class Stopped : public std::runtime_error {
 public:
  explicit Stopped(StopReport r) : std::runtime_error(r.message), report(std::move(r)) {}
  StopReport report;
};

/// The controller: the paper's clock, trajectory task and planning queue (§6) over a
/// MotionDriver and an IoPort, owning the timeline of planned segments.
///
/// Forward processing and its bound. `submit` plans a command (plan::Planner: every set point
/// checked against every limit before it is queued) and queues it; it waits first while the
/// queue holds `lookahead.segments` segments beyond the one moving or its end lies more than
/// `lookahead.seconds` ahead. Nothing moves that has not been checked; a command that fails its
/// checks throws PlanError and nothing of it is queued, so the arm comes to rest at the end of
/// the last checked motion when the program ends there (`finish`).
///
/// Stops. Every way a motion can end early — the operator (request_stop, or the signal flag of
/// Options::operator_stop, polled every tick), the run's time (stop_after), the emergency-stop
/// input, a driver fault that still allows one — runs a controlled stop along the current path:
/// the timeline is time-scaled, the set point at tick k+1 taken at timeline time
/// τ_{k+1} = τ_k + (ρ_k + ρ_{k+1})/2 with rate ρ (1 as planned, 0 at rest), so the set point is
/// q = Q(τ), q̇ = Q̇(τ)·ρ, q̈ = Q̈(τ)·ρ² + Q̇(τ)·(ρ_{k+1} − ρ_k)/T_t, where Q is the planned
/// timeline. Each tick lowers ρ by as much as every actuator's deceleration limit allows:
///     ρ_{k+1} = max(0, ρ_k − min_i (0.98·d_i − |Q̈_i|·ρ_k²)·T_t / |Q̇_i|),
/// then checks the set point with plan::Limits (position, velocity, acceleration, the change
/// of velocity since the last tick, effective joints, workspace) and halves the step until it
/// passes, holding the rate (ρ_{k+1} = ρ_k: the path's own acceleration, scaled by ρ²) when no
/// step does, then ρ·(1 ∓ f) for f = 0.01, 0.03, 0.1 (a lower rate scales the path's own
/// acceleration by ρ², a change adds Q̇·Δρ/T_t). The arm thus comes to rest on the path it was following (Cartesian motion stays on
/// its line), within d_i = dmax of each actuator, the absolute limits. What was queued after
/// the stop point is dropped; the program gets Stopped at its next call.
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
/// (q̇' = q̇·(1 − T_t/t_s), t_s = max_i |q̇_i|/d_i), and the run ends with a stop (reason Fault)
/// whose message says so; a tangent set point that would still break a limit is not sent (the
/// stop is then uncontrolled). docs/motion-invariants.md gives how often the randomized runs
/// needed the tangent stop.
///
/// Faults. A DriverFault (thrown by the driver, reported by its fault(), or found by the
/// controller: a measured position farther from its set point than the actuator's
/// following_error) ends the run: with a controlled stop when the fault is stoppable, with no
/// further set point otherwise. Exceptions never leave the clock thread.
///
/// Idle time in virtual time passes in one step when nothing can change (the arm at rest, the
/// driver settled, only a dwell, a scheduled input or stop_after to wait for): the skipped
/// ticks call no on_tick, so a trace shows the gap in its tick column.
class Controller {
 public:
  struct Options {
    /// Bounds of forward processing; by default the robot description's [lookahead].
    std::optional<kin::Lookahead> lookahead;
    /// The model the trajectory task computes feedforward from (empty: none is sent).
    std::vector<AxisDynamics> dynamics;
    /// The rigid-body feedforward (rt::Feedforward: off, paper or full), with the payload of
    /// the segment in force; when set it replaces `dynamics`.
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
  };
  /// Real time only: how well the clock kept its deadlines.
  struct TimingStats {
    long clock_periods = 0;
    double max_lateness_us = 0;   // of a clock wake-up past its deadline (wall-clock µs)
    long late_periods = 0;        // wake-ups later than one whole clock period
    bool realtime_priority = false;   // SCHED_FIFO was granted
  };
  Controller(const kin::Robot& robot, MotionDriver& motion, IoPort& io, Options opt);
  Controller(const kin::Robot& robot, Driver& driver, Options opt) : Controller(robot, driver, driver, std::move(opt)) {}
  Controller(const kin::Robot& robot, Driver& driver) : Controller(robot, driver, driver, Options{}) {}
  ~Controller();
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // ---- the planning task (the program) ----------------------------------------------
  /// Plan and queue a motion (PlanError: nothing of it is queued). Throws Stopped after a stop.
  void submit(const plan::MotionCommand& cmd);
  /// Let time pass until the arm has stopped.
  void sync(const plan::SourceLoc& loc = {});
  /// Stop, then let `seconds` pass.
  void dwell(double seconds, const plan::SourceLoc& loc = {});
  void set_output(int n, bool on, const plan::SourceLoc& loc);
  void wait_input(int n, bool on, const plan::SourceLoc& loc);
  /// The commanded position after everything submitted (waits for the arm, as `here` does).
  Vec here(const plan::SourceLoc& loc = {});
  /// The same without waiting: where the submitted motion will end.
  Vec commanded() const;

  // ---- the operator (any thread) --------------------------------------------------------
  /// Ask for a controlled stop (it begins at the next trajectory tick). Takes no lock of the
  /// controller: callable from any thread, on_tick included.
  void request_stop(StopReason reason, std::string message = {});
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
  /// keep it short and non-blocking.
  void on_tick(std::function<void(const Command&, const Vec& measured)> f) { on_tick_ = std::move(f); }

  /// Trajectory ticks sent so far.
  long now() const;
  TimingStats timing() const;
  /// The driver has faulted and allows no further set point.
  bool faulted() const;
  double tick_seconds() const { return tick_; }
  std::vector<SegmentReport> report() const;
  /// Tick at which the arm stops after everything submitted so far (ticks of the timeline:
  /// equal to trajectory ticks until a pause or a stop scales time).
  long end_tick() const;

 private:
  enum class Mode { Run, Ramp, Hold, Resume, Trim, Coast, Halted, Dead };
  static constexpr double kTrimRate = 0.9;    // Resume ramps up to this rate, then Trim
  static constexpr int kTrimTicks = 64;       // the trim's final ramp to the rate 1, in ticks
  void cycle();            // one trajectory cycle (virtual time)
  void tick_send();
  void tick_finish();
  Command next_setpoint();
  void poll_stop_sources();
  void begin_stop(StopReason reason, std::string message);
  void on_fault(const DriverFault& f);
  void halt();
  bool at_rest() const;
  int pending_segments() const;
  void record(const plan::Segment& s);
  plan::SourceLoc loc_now() const;
  void sample(double tau, Command& c) const;
  void add_feedforward(Command& c);
  double ramp_step(double rho, const Vec& qd, const Vec& qdd, bool down) const;
  void scaled_at(double rho, double tau, Command& c) const;
  bool trim_plan(double& rho_a, long& target) const;
  bool scaled_setpoint(Command& c);
  void coast(Command& c, bool begin);
  template <class Pred, class Until>
  void wait_until(Pred done, const plan::SourceLoc& loc, Until idle_until);
  template <class Pred>
  void wait_until(Pred done, const plan::SourceLoc& loc);
  bool idle_skip(long until_tick);
  void start_clock();
  void stop_clock();
  void clock_thread();
  [[noreturn]] void throw_stopped() const;

  const kin::Robot& robot_;
  MotionDriver& motion_;
  IoPort& io_;
  Options opt_;
  kin::Lookahead lookahead_;
  double tick_;
  int clocks_per_tick_;
  plan::Limits limits_;          // the absolute limits, for every set point before it is sent
  FollowingErrorMonitor monitor_;   // every measured position against its set point

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::thread clock_;
  std::atomic<bool> stop_clock_{false};
  std::atomic<bool> finishing_{false};   // finish(): the clock ends once the arm has settled
  bool settled_locked() const;
  std::atomic<bool> stopping_{false};
  TimingStats stats_;

  plan::Timeline timeline_;                  // the planned segments, from where the arm stands
  kin::Data kin_data_;                       // the planning task's kinematics workspace (its thread only)
  long now_ = 0;                             // trajectory ticks sent
  double tau_ = -1;                          // timeline time (ticks) of the last set point made
  double pending_tau_ = -1, done_tau_ = -1;  // ... of the one being sent, of the last one finished
  double rho_ = 1;                           // rate of timeline time per tick
  int trim_left_ = 0;                        // ticks left of the trim's plan (0: none)
  long trim_target_ = 0;                     // the whole tick the trim lands on
  double trim_first_ = 0;                    // the trim's first rate
  Mode mode_ = Mode::Run;
  bool started_ = false;
  bool have_last_ = false;
  bool halt_due_ = false;                    // the stop ramp reached rest: halt after this cycle
  bool halted_ = false;                      // the stop is complete
  plan::SourceLoc program_loc_;              // where the program last called
  Command last_;                             // the last set point sent
  plan::Limits::Probe probe_;                // the walk of the checks along the set points sent
  Command pending_;                          // the set point of the cycle in progress
  double payload_ = 0;                       // the payload of the last segment set points came from (lb)
  std::optional<StopReport> stop_;
  std::atomic<int> stop_asked_{0};           // request_stop: its reason + 1, polled every tick
  std::atomic<int> hold_asked_{0};           // 1 pause, 2 resume, polled every tick
  std::mutex ask_mu_;                        // guards ask_message_ only
  std::string ask_message_;
  std::vector<SegmentReport> report_;
  std::function<void(const Command&, const Vec&)> on_tick_;
};

}  // namespace ups::rt

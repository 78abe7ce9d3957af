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
#include <cstdint>
#include <condition_variable>
#include <functional>
#include <map>
#include <mutex>
#include <thread>
#include <string>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::rt {

using kin::Vec;

/// What goes to a driver at each trajectory tick.
struct Command {
  long tick = 0;
  Vec q, qd, qdd;     // actuator set point (internal units)
  Vec feedforward;    // feedforward force/torque per actuator (zero where none is modelled)
};

/// The boundary to the hardware: the servo boards (or their emulation).
class Driver {
 public:
  virtual ~Driver() = default;
  virtual std::string name() const = 0;
  /// The arm stands at q; nothing has been commanded yet.
  virtual void start(const Vec& q) = 0;
  /// A new set point, at the start of a trajectory cycle.
  virtual void send(const Command& c) = 0;
  /// One real-time clock period (T_c) passes.
  virtual void clock(double dt_seconds) = 0;
  /// Actuator positions as the encoders read them now.
  virtual Vec measured() const = 0;
  /// Digital I/O.
  virtual void set_output(int n, bool on) = 0;
  virtual bool output(int n) const = 0;
  virtual bool input(int n) const = 0;
  /// Virtual time only: the next time (seconds from start) an input may change by itself;
  /// negative when no input will ever change unless an output is set.
  virtual double next_input_event() const { return -1; }
  /// Non-empty when the servos have tripped (e.g. following error beyond its limit): the
  /// controller stops the program with this message.
  virtual std::string fault() const { return {}; }
};

/// Follows every set point exactly: measured = commanded. Inputs can be scheduled
/// (input n becomes `on` at time t) and outputs can loop back to inputs.
class IdealDriver : public Driver {
 public:
  explicit IdealDriver(int num_actuators) : q_(Vec::Zero(num_actuators)) {}
  std::string name() const override { return "ideal"; }
  void start(const Vec& q) override { q_ = q; }
  void send(const Command& c) override { q_ = c.q; }
  void clock(double dt) override;
  Vec measured() const override { return q_; }
  void set_output(int n, bool on) override;
  bool output(int n) const override;
  bool input(int n) const override;
  double next_input_event() const override;
  /// Input n changes to `on` at time t (seconds from start).
  void schedule_input(int n, bool on, double t) { schedule_.push_back({t, n, on}); }
  /// Output n drives input n (a loopback plug).
  void set_loopback(bool on) { loopback_ = on; }

 private:
  struct Event { double t; int n; bool on; };
  Vec q_;
  double now_ = 0;
  bool loopback_ = false;
  std::map<int, bool> outputs_, inputs_;
  std::vector<Event> schedule_;
};

/// The simplified dynamics of one actuator (Cheng §5, Eq. 47 reduced as the paper does):
/// principal inertia, gravity, Coulomb friction C·atan(q̇)·2/π, and — in the emulated plant
/// only — viscous friction, which the feedforward ignores. Force units are arbitrary but
/// consistent (force per unit of actuator acceleration = `inertia`).
struct AxisDynamics {
  double inertia = 1.0;    // reflected to the actuator (per in/s² or per rad/s²)
  double gravity = 0.0;    // constant load the actuator holds
  double coulomb = 0.0;    // C of C·atan(q̇)·2/π
  double viscous = 0.0;    // V of V·q̇ (plant only: the feedforward leaves it out, §5)
  double force_limit = 0;  // actuator saturation (0: none)
};

/// The feedforward the trajectory task sends with each set point (§5): for every actuator
/// f = M·q̈ + g + C·atan(q̇)·2/π. Coriolis, centrifugal and viscous terms are left out, as in
/// the paper.
Vec feedforward(const std::vector<AxisDynamics>& model, const Vec& qd, const Vec& qdd);

/// Default dynamics for a robot description: unit inertia, a force limit of 3× what the
/// axis's maximum acceleration needs, gravity on the vertical slides and the crank (q1–q3),
/// Coulomb friction of 5 % of the force limit.
std::vector<AxisDynamics> default_dynamics(const kin::RobotInfo& info);

/// The servo boards, emulated cycle by cycle. Each axis runs, at every servo sample T_s
/// (1 ms), the PID-with-feedforward law of the Galil boards (§5, §6):
///
///     r(t)  = set point interpolated linearly over the trajectory cycle from the previous
///             set point to the new one (contour mode), in encoder counts; the feedforward
///             f_ff is interpolated the same way, so it stays in phase with r
///     e_k   = r_k − y_k                           (y: quantised encoder reading, counts)
///     u_k   = Kp·e_k + Ki·T_s·Σe + Kd·(e_k − e_{k−1})/T_s + f_ff          (clamped to ±F)
///
/// u is held for the sample (zero-order hold) and drives the plant
///     m·q̈ = u − g − C·atan(q̇)·2/π − V·q̇
/// integrated with 8 semi-implicit Euler sub-steps per sample. The integrator is clamped
/// while the output saturates (anti-windup). Gains are set by pole placement for the model
/// inertia: a critically damped pair at ωn = 2π·8 Hz and an integral pole at ωn/4.
/// The plant's inertia is 10 % above the model's, and it has viscous friction the
/// feedforward does not know: tracking is good, not perfect, as on a real arm.
class ServoEmulator : public Driver {
 public:
  explicit ServoEmulator(const kin::RobotInfo& info);
  ServoEmulator(const kin::RobotInfo& info, std::vector<AxisDynamics> model);
  std::string name() const override { return "servo emulator"; }
  void start(const Vec& q) override;
  void send(const Command& c) override;
  void clock(double dt_seconds) override;
  Vec measured() const override;
  void set_output(int n, bool on) override { io_.set_output(n, on); }
  bool output(int n) const override { return io_.output(n); }
  bool input(int n) const override { return io_.input(n); }
  double next_input_event() const override { return io_.next_input_event(); }
  IdealDriver& io() { return io_; }
  /// Trips when an axis's following error exceeds `kFollowingErrorCounts` encoder counts or
  /// its state stops being finite, as a servo board's error limit does.
  std::string fault() const override { return fault_; }
  static constexpr double kFollowingErrorCounts = 1000;

  const std::vector<AxisDynamics>& model() const { return model_; }
  /// Largest |set point − measured| seen per axis since start (internal units).
  const Vec& max_following_error() const { return max_err_; }
  /// Servo samples run since start.
  long samples() const { return samples_; }

 private:
  struct Axis {
    double counts_per_internal = 1;   // encoder counts per inch or per radian
    double kp = 0, ki = 0, kd = 0;
    double q = 0, qd = 0;             // plant state
    double integral = 0, prev_err = 0;
    double r_from = 0, r_to = 0;      // set point interpolation over the cycle
    double ff_from = 0, ff_to = 0;   // feedforward, interpolated like the set point
    double u = 0;
  };
  const kin::RobotInfo& info_;
  std::vector<AxisDynamics> model_, plant_;
  std::vector<Axis> axes_;
  IdealDriver io_;
  void sample(double dt);
  double cycle_ = 0.032, phase_ = 0;
  double servo_dt_ = 0.001, due_ = 0;   // T_s, and the time since the last sample
  long samples_ = 0;
  Vec max_err_;
  Vec last_sp_;
  std::string fault_;
};

/// The set points over UDP to a servo board (docs/driver-protocol.md): one request per
/// trajectory cycle carrying each axis's target in encoder counts, its feedforward in DAC
/// counts (±32767 = ± the axis's force limit) and the digital outputs; the board answers with
/// the encoder counts it measured and its inputs. The driver waits for each answer (up to
/// `timeout_ms`, three tries), so a board that stops answering is a runtime error, not a
/// silent loss of control.
class NetDriver : public Driver {
 public:
  NetDriver(const kin::RobotInfo& info, std::vector<AxisDynamics> model, const std::string& host, int port,
            int timeout_ms = 200);
  ~NetDriver() override;
  NetDriver(const NetDriver&) = delete;
  NetDriver& operator=(const NetDriver&) = delete;
  std::string name() const override { return "board at " + where_; }
  void start(const Vec& q) override;
  void send(const Command& c) override;
  void clock(double) override {}   // the board keeps its own servo clock
  Vec measured() const override { return measured_; }
  void set_output(int n, bool on) override;
  bool output(int n) const override { return n >= 0 && n < 32 && (outputs_ >> n & 1u); }
  bool input(int n) const override { return n >= 0 && n < 32 && (inputs_ >> n & 1u); }
  /// A real board's inputs may change at any time.
  double next_input_event() const override { return 1e300; }

 private:
  void exchange(long tick, const Vec& q, const Vec* ff, bool start);
  const kin::RobotInfo& info_;
  std::vector<AxisDynamics> model_;
  std::string where_;
  int fd_ = -1;
  int timeout_ms_;
  std::uint32_t seq_ = 0, outputs_ = 0, inputs_ = 0;
  Vec measured_;
};

/// An emulated servo board on the other side of the protocol: a ServoEmulator behind a UDP
/// socket on the loopback interface. It is cycle-driven: each request's set point runs for
/// one trajectory cycle of servo samples, then the board answers. For tests and for
/// `upsboard`.
class ServoBoard {
 public:
  /// Binds 127.0.0.1:port (0: any free port; port() tells which).
  ServoBoard(const kin::RobotInfo& info, int port = 0);
  ~ServoBoard();
  ServoBoard(const ServoBoard&) = delete;
  ServoBoard& operator=(const ServoBoard&) = delete;
  int port() const { return port_; }
  /// Answers requests until stop() or until `idle_seconds` pass without one (≤ 0: never).
  void serve(double idle_seconds = 0);
  void stop() { stop_ = true; }
  long requests() const { return requests_; }
  ServoEmulator& servo() { return servo_; }

 private:
  const kin::RobotInfo& info_;
  ServoEmulator servo_;
  int fd_ = -1, port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<long> requests_{0};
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

/// A runtime error the program cannot go past (e.g. waiting for an input that never comes).
class RuntimeFault : public std::runtime_error {
 public:
  RuntimeFault(plan::SourceLoc loc, const std::string& msg) : std::runtime_error(msg), loc(std::move(loc)) {}
  plan::SourceLoc loc;
};

class Controller {
 public:
  struct Options {
    int lookahead = 4;   // segments planned ahead of the one moving (enough to blend)
    /// The model the trajectory task computes feedforward from (empty: none is sent).
    std::vector<AxisDynamics> dynamics;
    /// Run the clock and trajectory task on a thread, in real time.
    bool realtime = false;
    /// Real time only: the clock runs this many times faster than the wall clock (tests).
    double time_scale = 1.0;
    /// `wait input` returns at once, as if the input had come (a planning pass for a real
    /// board, whose inputs cannot be known in advance).
    bool assume_inputs = false;
  };
  /// Real time only: how well the clock kept its deadlines.
  struct TimingStats {
    long clock_periods = 0;
    double max_lateness_us = 0;   // of a clock wake-up past its deadline (wall-clock µs)
    long late_periods = 0;        // wake-ups later than one whole clock period
    bool realtime_priority = false;   // SCHED_FIFO was granted
  };
  Controller(const kin::Robot& robot, Driver& driver, Options opt);
  Controller(const kin::Robot& robot, Driver& driver) : Controller(robot, driver, Options{}) {}
  ~Controller();
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  /// Forward processing: plan the command now (PlanError propagates, nothing moves for it);
  /// if the lookahead is full, let time pass until a segment finishes first.
  void submit(const plan::MotionCommand& cmd);
  /// Let time pass until the arm has stopped.
  void sync();
  /// Stop, then let `seconds` pass.
  void dwell(double seconds);
  void set_output(int n, bool on, const plan::SourceLoc& loc);
  void wait_input(int n, bool on, const plan::SourceLoc& loc);
  /// The commanded position after everything submitted (waits for the arm, as `here` does).
  Vec here();
  /// The same without waiting: where the submitted motion will end.
  Vec commanded() const;

  /// Called with each set point, every trajectory tick, at the end of its cycle (so
  /// `measured` is where the driver got to while that set point was in force).
  void on_tick(std::function<void(const Command&, const Vec& measured)> f) { on_tick_ = std::move(f); }

  long now() const { return now_; }
  TimingStats timing() const;
  /// The driver has tripped (its fault() stopped the program); nothing more is sent.
  bool faulted() const {
    std::lock_guard<std::mutex> lock(mu_);
    return !fault_.empty();
  }
  double tick_seconds() const { return tick_; }
  const std::vector<SegmentReport>& report() const { return report_; }
  /// Tick at which the arm stops after everything submitted so far.
  long end_tick() const { return planner_.end_tick(); }
  const plan::Planner& planner() const { return planner_; }

 private:
  void trajectory_tick();
  void tick_send();
  void tick_finish();
  void record(const plan::Segment& s);
  int pending_segments() const;
  // Real time.
  void start_clock();
  void clock_thread();
  template <class Pred>
  void wait_for(Pred done);
  Command pending_;   // the set point of the cycle in progress

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::thread clock_;
  std::atomic<bool> stop_{false};
  TimingStats stats_;
  std::string fault_;   // the driver's fault, once it has tripped

  const kin::Robot& robot_;
  Driver& driver_;
  Options opt_;
  plan::Planner planner_;
  double tick_;
  int clocks_per_tick_;
  long now_ = 0;
  bool started_ = false;
  std::vector<SegmentReport> report_;
  std::function<void(const Command&, const Vec&)> on_tick_;
};

}  // namespace ups::rt

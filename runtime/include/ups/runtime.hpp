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
#pragma once

#include <functional>
#include <map>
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
  };
  Controller(const kin::Robot& robot, Driver& driver, Options opt);
  Controller(const kin::Robot& robot, Driver& driver) : Controller(robot, driver, Options{}) {}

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

  /// Called with each set point, every trajectory tick, after it was sent.
  void on_tick(std::function<void(const Command&, const Vec& measured)> f) { on_tick_ = std::move(f); }

  long now() const { return now_; }
  double tick_seconds() const { return tick_; }
  const std::vector<SegmentReport>& report() const { return report_; }
  /// Tick at which the arm stops after everything submitted so far.
  long end_tick() const { return planner_.end_tick(); }
  const plan::Planner& planner() const { return planner_; }

 private:
  void trajectory_tick();
  int pending_segments() const;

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

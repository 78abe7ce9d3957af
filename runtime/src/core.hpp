// The motion core (Controller::Core): one single-threaded object that owns the segments being
// run (a fixed ring), the rate state machine (run, ramp, hold, resume, trim, coast, halted,
// dead: the laws are stated in ups/runtime.hpp above Controller), the limits check of every
// set point it makes and the driver calls, with one entry point per trajectory cycle (cycle(),
// virtual time) or per clock period (period(), real time, on the clock thread).
//
// What it shares with the other threads, and how (none of it takes a lock or allocates):
//   in_        planning → core: checked segments (SPSC ring, capacity C)
//   out_       core → planning: segments it is done with, to be freed there (SPSC, C)
//   acks_      core → planning: where each segment it took really starts (SPSC, C)
//   outputs_   planning → core: digital outputs to set (SPSC)
//   snap_      core → anyone: MotionState (seqlock), published at the end of every cycle
//   stop_      core → anyone: the stop's typed record, written before the snapshot that says
//              a stop has begun, and appended to (events_, counted by an atomic) afterwards
//   requests   atomics: stop, feed hold, clear, finishing, the program's line
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>

#include "lockfree.hpp"
#include "ups/runtime.hpp"

namespace ups::rt {

class Controller::Core {
 public:
  /// A segment from the planning side: fitted to the segment before it (prev_*) as the
  /// planning side knew it; the core takes the blend only if that is still what it runs and
  /// the blend has not begun.
  struct Proposal {
    plan::Segment* seg = nullptr;     // owned by the core from the push until it gives it back
    plan::BlendPiece prev_blend;      // ticks > 0: seg blends in from the segment before
    int prev_index = 0;
    long prev_start = 0;
    bool prev_blended_in = false;
  };
  /// What became of a proposal.
  struct Ack {
    int index = 0;
    long start_tick = 0;
    bool blended_in = false;
    bool dropped = false;             // after a stop: not put on the timeline
  };
  struct OutputRequest {
    int n = 0;
    bool on = false;
  };

  /// A fault, typed, as the core records it (no allocation: the driver's text is copied into
  /// a fixed buffer; a following error keeps its set point and measurement for its wording).
  struct FaultRecord {
    DriverFault::Kind kind = DriverFault::Kind::LinkLost;
    long tick = -1;          // the fault's own tick (−1: none)
    long at = 0;             // the trajectory tick when it was seen
    int axis = -1;
    bool monitor = false;    // found by the following-error monitor: worded from q, m
    char text[512] = {};     // the longest driver message (a refused set point, worded) is ~330 chars
    long cmd_tick = 0;
    Vec q, m;
  };
  struct StopEvent {
    enum class Kind : std::uint8_t {
      Asked, Signal, StopAfter, EmergencyStop, Limit, Tangent, TangentBlocked, Fault, Internal,
    };
    Kind kind = Kind::Asked;
    long tick = 0;
    int number = 0;                  // the signal, the input
    plan::Violation violation;       // Limit, TangentBlocked
    FaultRecord fault;               // Fault
    char text[200] = {};             // Internal: the exception's what()
  };
  static constexpr int kMaxEvents = 6;
  struct StopSlot {
    StopReason reason = StopReason::Operator;
    long tick = 0;
    double tau = 0;
    int segment = 0, line = 0;
    bool moving = true;
    std::atomic<long> rest_tick{0};
    std::atomic<long> rest_timeline{0};   // the timeline tick the arm rests at (after the halt)
    std::atomic<bool> controlled{true};
    std::atomic<int> events{0};
    StopEvent event[kMaxEvents];
    Vec rest_q;                            // written before the snapshot that counts the halt
    double rest_c = 0;                     // ... and where the carriage rests
  };

  Core(const kin::Robot& robot, MotionDriver& motion, IoPort& io, const Options& opt, int capacity,
       const std::function<void(const Command&, const Vec&)>& on_tick, std::atomic<bool>& stopping);
  ~Core();
  Core(const Core&) = delete;
  Core& operator=(const Core&) = delete;

  // ---- the core's thread (virtual time: the planning thread) ----
  /// One trajectory cycle: send, the clock periods of the cycle, finish (virtual time).
  void cycle();
  /// One clock period (real time, the clock thread): the cycle's send at its first period,
  /// the driver's clock at every one, its finish at the last. True at the end of a cycle.
  bool period(double dt);
  /// Virtual time: let idle time pass in one step up to (not including) `until`.
  bool idle_skip(long until);
  /// Take what the planning side queued (segments, outputs, a clear): at the start of every
  /// cycle, and in virtual time right after each push.
  void accept();
  /// Poll the stop and hold requests now (virtual time: settle()).
  void poll();
  /// Virtual time: forget the stop now (clear_stop).
  void clear();
  /// The arm at rest for good: the queued motion done, or the stop complete, or nothing
  /// more can be sent (what settle() waits for).
  bool settled() const;
  void publish();

  // ---- any thread ----
  MotionState state() const { return snap_.read(); }
  /// Wait (planning thread, real time) until a cycle after the one `seen` has been published.
  void wait_next(long seen);

  detail::SpscQueue<Proposal> in_;
  detail::SpscQueue<plan::Segment*> out_;
  detail::SpscQueue<Ack> acks_;
  detail::SpscQueue<OutputRequest> outputs_;
  StopSlot stop_;
  std::atomic<int> stop_asked_{0};       // request_stop: its reason + 1
  std::atomic<int> hold_asked_{0};       // 1 pause, 2 resume
  std::atomic<long> clear_asked_{0};     // clear_stop requests (real time)
  std::atomic<long> pushed_{0};          // proposals pushed so far (the planning side)
  std::atomic<long> outputs_asked_{0};   // output requests pushed so far
  std::atomic<int> program_line_{0};
  std::atomic<bool> finishing_{false};
  // Real time: the clock's statistics.
  std::atomic<long> clock_periods_{0}, late_periods_{0};
  std::atomic<double> max_lateness_us_{0};
  std::atomic<bool> fifo_{false};
  std::atomic<long> internal_errors_{0};

 private:
  void tick_send();
  void tick_finish();
  void send_guarded();
  void clock_guarded(double dt);
  void finish_guarded();
  Command next_setpoint();
  void sample(double tau, Command& c) const;
  void poll_stop_sources();
  void begin_stop(StopReason reason, const StopEvent& ev);
  void append(const StopEvent& ev);
  void on_fault(const FaultRecord& f, bool controllable);
  void on_driver_fault(const DriverFault& f);
  void on_internal(const char* what);
  void halt();
  void retire_before(long k);
  void give_back(plan::Segment* s);
  bool at_rest() const;
  void loc_now(int& segment, int& line) const;
  double ramp_step(double rho, const Command& at, bool down) const;
  std::optional<plan::Violation> check(const Command& c, plan::Limits::Probe& p) const;
  void scaled_at(double rho, double tau, Command& c) const;
  bool trim_plan(double& rho_a, long& target) const;
  bool scaled_setpoint(Command& c);
  /// The first whole tick in (from, to) at which a carriage segment starts or ends, or −1:
  /// a ramp's fractional step must not cross it (the arm and the carriage never move in the
  /// same tick).
  double carriage_boundary(double from, double to) const;
  /// A set point on the planned ticks (whole timeline time) of a segment plan() proved or a
  /// transition Timeline::attach checked: trusted, only the absolute travel and speed guarded.
  bool planned_tick(double tau, const Command& c) const;
  std::optional<plan::Violation> guard(const Command& c) const;
  /// Before a whole check after trusted set points: the joints and TCP of the last one sent.
  void refresh_probe();
  void coast(Command& c, bool begin);
  bool check_following(const Vec& m);
  void add_feedforward(Command& c);
  long end_tick() const;
  plan::Segment& seg(std::size_t i) const { return *ring_[(head_ + i) % ring_.size()]; }

  const kin::Robot& robot_;
  MotionDriver& motion_;
  IoPort& io_;
  std::vector<AxisDynamics> dynamics_;
  std::shared_ptr<const Feedforward> ff_;    // the rigid-body feedforward (null: dynamics_'s)
  double payload_ = 0;                       // lb: the payload of the segment set points last came from
  bool realtime_;
  std::optional<double> stop_after_;
  const std::atomic<int>* operator_stop_;
  const std::function<void(const Command&, const Vec&)>& on_tick_;
  std::atomic<bool>& stopping_;
  double tick_;
  int clocks_per_tick_;
  plan::Limits limits_;
  std::vector<double> following_;            // each actuator's following_error

  // The timeline: a fixed ring of the segments being run, and where it ends.
  std::vector<plan::Segment*> ring_;
  std::size_t head_ = 0, count_ = 0;
  Vec end_q_;
  double end_c_ = 0;                         // where the carriage is when the timeline ends
  long rest_tick_ = 0;
  bool carriage_axis_ = false;               // the driver carries the carriage (its following error is checked)
  double carriage_weight_ = 0, carriage_mass_ = 0;   // lbf and lbf·s²/in: the carriage's feedforward

  long now_ = 0;                             // trajectory ticks sent
  double tau_ = -1;                          // timeline time (ticks) of the last set point made
  double pending_tau_ = -1, done_tau_ = -1;  // ... of the one being sent, of the last one finished
  double rho_ = 1;                           // rate of timeline time per tick
  int trim_left_ = 0;                        // ticks left of the trim's plan (0: none)
  long trim_target_ = 0;                     // the whole tick the trim lands on
  double trim_first_ = 0;                    // the trim's first rate
  MotionMode mode_ = MotionMode::Run;
  bool started_ = false;
  bool have_last_ = false;
  bool halt_due_ = false;                    // the stop ramp reached rest: halt after this cycle
  bool halted_ = false;                      // the stop is complete
  bool has_stop_ = false;
  Command last_;                             // the last set point sent
  plan::Limits::Probe probe_;                // the walk of the checks along the set points sent
  bool prev_planned_ = false;                // the last set point sent was a planned tick (next_setpoint)
  plan::Limits::Probe sent_probe_;           // ... as it was before this cycle's set point
  Command pending_;                          // the set point of the cycle in progress
  Vec measured_;
  int count_in_cycle_ = 0;                   // real time: clock periods into the cycle
  long accepted_ = 0, halts_ = 0, clears_ = 0, clear_done_ = 0, outputs_applied_ = 0;
  long cycles_published_ = 0;
  std::atomic<long> cycles_{0};
  std::atomic<int> waiters_{0};
  detail::Seqlock<MotionState> snap_;
};

}  // namespace ups::rt

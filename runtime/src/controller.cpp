// The controller: clock, trajectory task, planning queue, stops and faults. The laws are
// stated in ups/runtime.hpp above the class.
//
// Locking: every member below the mutex is guarded by mu_. In virtual time there is one
// thread and the lock is uncontended; in real time the clock thread runs the trajectory task
// under the lock and the planning task (the caller's thread) takes it to attach a segment it
// planned outside it, or to wait on cv_, which every trajectory tick notifies. Functions
// named *_locked and the private helpers expect the lock held.
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <sstream>

#include "ups/runtime.hpp"

namespace ups::rt {

std::string_view stop_reason_name(StopReason r) {
  switch (r) {
    case StopReason::Operator: return "stopped by the operator";
    case StopReason::Terminate: return "stopped by the operator (terminate)";
    case StopReason::StopAfter: return "stopped at the end of the run's time";
    case StopReason::EmergencyStop: return "emergency stop";
    case StopReason::Fault: return "fault";
  }
  return "stopped";
}

// ---- Controller ----
Controller::Controller(const kin::Robot& robot, MotionDriver& motion, IoPort& io, Options opt)
    : robot_(robot),
      motion_(motion),
      io_(io),
      opt_(std::move(opt)),
      lookahead_(opt_.lookahead.value_or(robot.info().lookahead)),
      tick_(robot.info().timing.tick_ms / 1000.0),
      clocks_per_tick_(std::max(1, static_cast<int>(std::lround(robot.info().timing.tick_ms / robot.info().timing.clock_ms)))),
      limits_(robot),
      monitor_(robot.info()),
      timeline_(robot, robot.home()),
      kin_data_(robot) {
  const int n = robot.num_actuators();
  last_ = Command{0, robot.home(), Vec::Zero(n), Vec::Zero(n), Vec::Zero(n)};
  probe_ = plan::Limits::Probe::after(Vec::Zero(n));   // at rest before the first set point
  tau_ = -1;   // the first set point is at timeline time 0
}

Controller::~Controller() { stop_clock(); }

// The timeline at timeline time tau (ticks, fractional allowed).
void Controller::sample(double tau, Command& c) const {
  plan::Setpoint sp = timeline_.sample(tau);
  c.q = sp.q;
  c.qd = sp.qd;
  c.qdd = sp.qdd;
  c.segment = sp.segment;
  c.blending = sp.blending;
}

// The feedforward of a set point: the rigid-body model's with the payload of the segment it
// comes from (the package stays declared after its segment, at rest, until another says
// otherwise), or the decoupled model's.
void Controller::add_feedforward(Command& c) {
  if (!opt_.feedforward) {
    c.feedforward = feedforward(opt_.dynamics, c.qd, c.qdd);
    return;
  }
  if (c.segment > 0)
    for (const auto& s : timeline_.segments())
      if (s.index == c.segment) payload_ = s.payload;
  opt_.feedforward->compute(c.q, c.qd, c.qdd, payload_, c.feedforward);
}

int Controller::pending_segments() const {
  int n = 0;
  for (const auto& s : timeline_.segments())
    if (s.end_tick() > tau_) ++n;
  return n;
}

bool Controller::at_rest() const {
  return mode_ == Mode::Halted || mode_ == Mode::Hold ||
         (have_last_ && tau_ >= timeline_.end_tick() && last_.qd.isZero(0));
}

plan::SourceLoc Controller::loc_now() const {
  const double t = std::max(tau_, 0.0);
  for (const auto& s : timeline_.segments()) {
    const long end = s.blend_out.ticks > 0 ? s.blend_out.start_tick + s.blend_out.ticks : s.end_tick();
    if (t >= s.start_tick && t < end) return s.loc;
  }
  return program_loc_;
}

// How far the rate ρ may move in one tick: as far as every actuator's deceleration (down) or
// acceleration (up) limit allows, less the part the path's own acceleration Q̈·ρ² takes.
double Controller::ramp_step(double rho, const Vec& qd, const Vec& qdd, bool down) const {
  const auto& acts = robot_.info().actuators;
  double step = down ? rho : 1 - rho;
  for (int i = 0; i < qd.size(); ++i) {
    const double v = std::abs(qd[i]);
    if (v < 1e-12) continue;
    const double lim = 0.98 * (down ? acts[i].dmax : acts[i].amax) - std::abs(qdd[i]) * rho * rho;
    step = std::min(step, std::max(0.0, lim) * tick_ / v);
  }
  return step;
}

// The set point at timeline time τ' = τ + (ρ + ρ')/2 with rate ρ' (see ups/runtime.hpp).
void Controller::scaled_at(double rho, double tau, Command& c) const {
  Command at;
  sample(tau, at);
  c.q = at.q;
  c.segment = at.segment;
  c.blending = at.blending;
  c.qd = at.qd * rho;
  c.qdd = at.qdd * (rho * rho) + at.qd * ((rho - rho_) / tick_);
}

// The trim's plan from (τ, ρ): one tick to ρ_a, then kTrimTicks ticks of a linear ramp to 1,
// landing on the whole tick N: (ρ + ρ_a)/2 + K·(ρ_a + 1)/2 = N − τ. N is the whole tick that
// makes ρ_a nearest ρ; the plan is taken only when |ρ_a − ρ| ≤ (1 − ρ)/(K + 1), which some tick
// within 1/(1 − ρ) of holding the rate always gives (each tick at ρ moves the offset by
// 2(1 − ρ)/(K + 1), modulo the spacing 2/(K + 1) of the N).
bool Controller::trim_plan(double& rho_a, long& target) const {
  constexpr int K = kTrimTicks;
  const double r = rho_;
  const double n_real = tau_ + (r * (K + 2) + K) / 2;
  const double n = std::round(n_real);
  rho_a = (2 * (n - tau_) - r - K) / (K + 1);
  target = static_cast<long>(n);
  return rho_a > 0 && rho_a < 1 && std::abs(rho_a - r) <= (1 - r) / (K + 1);
}

// Ramp (stop, feed hold), Resume (up to kTrimRate) and Trim (back onto the planned ticks):
// the rate ρ' this tick, the preferred one first, then gentler ones, then the rate held; the
// first whose set point passes every limit is taken. False: none does.
bool Controller::scaled_setpoint(Command& c) {
  const int n = robot_.num_actuators();
  if (mode_ == Mode::Resume && rho_ >= kTrimRate) mode_ = Mode::Trim;
  Command here;
  sample(tau_, here);
  double candidates[24];
  int count = 0;
  long target = -1;
  double trim_first = 0;
  if (mode_ == Mode::Ramp || mode_ == Mode::Resume || (mode_ == Mode::Trim && trim_left_ == 0 && rho_ > kTrimRate)) {
    const bool down = mode_ != Mode::Resume;
    double step = ramp_step(rho_, here.qd, here.qdd, down);
    const double floor_rate = mode_ == Mode::Trim ? kTrimRate : 0.0;
    for (int k = 0; k <= 12; ++k, step /= 2)
      candidates[count++] = down ? std::max(floor_rate, rho_ - step) : std::min(kTrimRate, rho_ + step);
  } else if (mode_ == Mode::Trim) {
    if (trim_left_ == 0 && trim_plan(trim_first, target)) {
      trim_left_ = kTrimTicks + 1;
      trim_target_ = target;
      trim_first_ = trim_first;
    }
    if (trim_left_ > 0) candidates[count++] = trim_left_ == kTrimTicks + 1 ? trim_first_ : rho_ + (1 - rho_) / trim_left_;
  }
  candidates[count++] = rho_;   // hold the rate: the path's own acceleration, scaled by ρ²
  // Then small changes of the rate either way: a lower rate scales the path's own acceleration
  // down by ρ², a change adds Q̇·Δρ/T_t; where the path asks too much between its planned ticks
  // one of them may do.
  for (double f : {0.01, 0.03, 0.1}) {
    candidates[count++] = rho_ * (1 - f);
    candidates[count++] = std::min(1.0, rho_ * (1 + f));
  }
  for (int k = 0; k < count; ++k) {
    const double rho = candidates[k];
    double tau = tau_ + (rho_ + rho) / 2;
    const bool planned = mode_ == Mode::Trim && trim_left_ > 0 && k == 0;
    const bool lands = planned && trim_left_ == 1;
    if (lands && std::abs(tau - static_cast<double>(trim_target_)) <= 1e-7) tau = static_cast<double>(trim_target_);
    scaled_at(rho, tau, c);
    if (mode_ == Mode::Ramp && rho == 0) c.qd = Vec::Zero(n);   // exactly at rest on the path
    plan::Limits::Probe p = probe_;
    if (limits_.check(c.q, c.qd, c.qdd, p)) continue;
    probe_ = p;
    tau_ = tau;
    rho_ = rho;
    if (mode_ == Mode::Trim) {
      if (planned) --trim_left_;
      else trim_left_ = 0;   // the plan did not hold (or none yet): plan again from here
      if (lands) mode_ = Mode::Run;   // on the planned ticks again (or, off by round-off beyond 1e-7, checked as before)
    }
    if (mode_ == Mode::Ramp && rho == 0) {
      if (stop_) halt_due_ = true;   // halt() at the end of this cycle, once the set point is sent
      else mode_ = Mode::Hold;
    }
    return true;
  }
  return false;
}

// No rate along the path keeps the limits: leave the path along its tangent, every actuator
// slowing down in proportion so that all reach rest together within dmax (the velocity
// q̇' = q̇·(1 − T_t/t_s), t_s = max_i |q̇_i|/dmax_i; at rest in one tick once t_s ≤ T_t), and
// make it a stop: the path cannot be resumed once the arm has left it. A coasting set point
// that still breaks a limit (the travel, a joint, the workspace) is not sent: the run ends
// uncontrolled, the driver holding the last set point.
void Controller::coast(Command& c, bool begin) {
  const int n = robot_.num_actuators();
  const auto& acts = robot_.info().actuators;
  if (begin) {
    std::ostringstream o;
    o << "no set point along the path keeps the limits at tick " << now_ << "; the arm left the path along its tangent to stop";
    if (!stop_) begin_stop(StopReason::Fault, o.str());
    else stop_->message += "; then " + o.str();
    trim_left_ = 0;
    if (halted_) {   // already at rest: nothing to leave
      c.q = last_.q;
      c.qd = Vec::Zero(n);
      c.qdd = Vec::Zero(n);
      return;
    }
    mode_ = Mode::Coast;
  }
  const Vec& v0 = last_.qd;
  double ts = 0;
  for (int i = 0; i < n; ++i) ts = std::max(ts, std::abs(v0[i]) / acts[i].dmax);
  c.qdd = ts <= tick_ ? Vec(-v0 / tick_) : Vec(-v0 / ts);
  c.qd = ts <= tick_ ? Vec(Vec::Zero(n)) : Vec(v0 + c.qdd * tick_);
  c.q = last_.q + (v0 + c.qd) * (tick_ / 2);
  c.segment = last_.segment;
  c.blending = false;
  plan::Limits::Probe p = probe_;
  if (const auto v = limits_.check(c.q, c.qd, c.qdd, p)) {
    stop_->message += "; the set point of tick " + std::to_string(now_) + " would break a limit: " + limits_.describe(*v) +
                      "; no further set point was sent";
    stop_->controlled = false;
    stop_->rest_tick = now_;
    mode_ = Mode::Dead;
    cv_.notify_all();
    return;
  }
  probe_ = p;
  if (c.qd.isZero(0)) halt_due_ = true;
}

// The set point of the next tick, by mode. Every one is checked with plan::Limits (the
// absolute limits) against the set points sent before it, so nothing outside a limit is
// ever sent: the planned ones were checked when planned, and pass again; one that does not
// (it would take a sample of the timeline between ticks, after a feed hold, beyond what
// the ticks showed) turns the motion into a controlled stop from the last good set point.
Command Controller::next_setpoint() {
  const int n = robot_.num_actuators();
  Command c;
  c.tick = now_;
  // Resumed, and at rest beyond the timeline's end: nothing moves, so the run goes on as
  // planned from the next whole tick.
  if ((mode_ == Mode::Resume || mode_ == Mode::Trim) && tau_ >= static_cast<double>(timeline_.end_tick()) &&
      last_.qd.isZero(0)) {
    tau_ = std::ceil(tau_ - 1e-9);
    rho_ = 1;
    trim_left_ = 0;
    mode_ = Mode::Run;
  }
  if (mode_ == Mode::Run) {
    sample(tau_ + 1, c);
    plan::Limits::Probe p = probe_;
    if (const auto v = limits_.check(c.q, c.qd, c.qdd, p)) {
      begin_stop(StopReason::Fault, "the set point of tick " + std::to_string(now_) + " would break a limit: " +
                                        limits_.describe(*v) + "; the arm was stopped instead");
    } else {
      tau_ += 1;
      probe_ = p;
      add_feedforward(c);
      return c;
    }
  }
  switch (mode_) {
    case Mode::Run: break;   // not reached: a Run tick returned above or became a Ramp
    case Mode::Ramp:
    case Mode::Resume:
    case Mode::Trim:
      if (!scaled_setpoint(c)) coast(c, true);
      break;
    case Mode::Coast:
      coast(c, false);
      break;
    case Mode::Hold:
      sample(tau_, c);
      c.qd = Vec::Zero(n);
      c.qdd = Vec::Zero(n);
      limits_.check(c.q, c.qd, c.qdd, probe_);
      break;
    case Mode::Halted:
    case Mode::Dead:
      c.q = last_.q;
      c.qd = Vec::Zero(n);
      c.qdd = Vec::Zero(n);
      limits_.check(c.q, c.qd, c.qdd, probe_);
      break;
  }
  add_feedforward(c);
  return c;
}

void Controller::poll_stop_sources() {
  // Feed hold first: a pause asked in the same tick as a stop is overtaken by the stop.
  switch (hold_asked_.exchange(0)) {
    case 1:
      if (!stop_ && (mode_ == Mode::Run || mode_ == Mode::Resume || mode_ == Mode::Trim)) {
        if (mode_ == Mode::Run) rho_ = 1;
        trim_left_ = 0;
        mode_ = at_rest() ? Mode::Hold : Mode::Ramp;
      }
      break;
    case 2:
      if (!stop_ && (mode_ == Mode::Hold || mode_ == Mode::Ramp)) mode_ = rho_ >= 1 ? Mode::Run : Mode::Resume;
      break;
    default: break;
  }
  if (stop_ || mode_ == Mode::Dead) return;
  if (const int r = stop_asked_.load(); r != 0) {
    std::string msg;
    {
      std::lock_guard<std::mutex> lock(ask_mu_);
      msg = ask_message_;
    }
    begin_stop(static_cast<StopReason>(r - 1), msg);
    return;
  }
  if (opt_.operator_stop) {
    const int sig = opt_.operator_stop->load(std::memory_order_relaxed);
    if (sig != 0) {
      begin_stop(sig == SIGTERM ? StopReason::Terminate : StopReason::Operator,
                 sig == SIGTERM ? "SIGTERM" : sig == SIGINT ? "SIGINT" : "signal " + std::to_string(sig));
      return;
    }
  }
  if (opt_.stop_after && now_ * tick_ >= *opt_.stop_after - 1e-9) {
    std::ostringstream o;
    o << "after " << *opt_.stop_after << " s";
    begin_stop(StopReason::StopAfter, o.str());
    return;
  }
  const auto& safety = robot_.info().safety;
  if (safety.estop_input > 0 && io_.input(safety.estop_input) == safety.estop_active) {
    begin_stop(StopReason::EmergencyStop, "input " + std::to_string(safety.estop_input) + " (emergency stop)");
  }
}

void Controller::begin_stop(StopReason reason, std::string message) {
  if (stop_) return;
  StopReport r;
  r.reason = reason;
  r.message = std::move(message);
  r.tick = now_;
  r.loc = loc_now();
  stop_ = r;
  stopping_ = true;
  if (mode_ == Mode::Dead) return;
  if (!have_last_ || at_rest()) {
    halt();
    return;
  }
  halt_due_ = false;
  if (mode_ == Mode::Run) rho_ = 1;
  trim_left_ = 0;
  if (mode_ != Mode::Coast) mode_ = Mode::Ramp;
}

// The stop is complete: the arm rests where it is; what was queued is dropped, and the
// timeline goes on from the rest position (its time and its segment numbers go on).
void Controller::halt() {
  const int n = robot_.num_actuators();
  timeline_.rest_at(last_.q, static_cast<long>(std::ceil(tau_ - 1e-9)));
  rho_ = 1;
  last_.qd = Vec::Zero(n);
  last_.qdd = Vec::Zero(n);
  halt_due_ = false;
  halted_ = true;
  if (mode_ != Mode::Dead) mode_ = Mode::Halted;
  if (stop_) stop_->rest_tick = have_last_ ? last_.tick : now_;
  cv_.notify_all();
}

void Controller::on_fault(const DriverFault& f) {
  std::ostringstream o;
  o << f.what();
  if (std::string(f.what()).find("tick") == std::string::npos) o << " (at tick " << (f.tick >= 0 ? f.tick : now_) << ")";
  if (f.controlled_stop_possible() && mode_ != Mode::Dead) {
    if (!stop_) {
      begin_stop(StopReason::Fault, o.str());
      stop_->fault = f;
    } else if (stop_->reason != StopReason::Fault) {
      stop_->message += "; then " + o.str();
    }
    return;
  }
  // Nothing more can be sent: the hardware's own brakes hold the arm.
  if (!stop_) {
    StopReport r;
    r.reason = StopReason::Fault;
    r.message = o.str();
    r.tick = now_;
    r.loc = loc_now();
    r.fault = f;
    stop_ = r;
  } else {
    stop_->message += "; then " + o.str();
  }
  stop_->controlled = false;
  stop_->rest_tick = now_;
  stopping_ = true;
  mode_ = Mode::Dead;
  cv_.notify_all();
}

// The trajectory task, in two halves around the clock periods of one trajectory cycle: at its
// start, send the set point; at its end, check and report it with where the driver got to.
void Controller::tick_send() {
  if (mode_ == Mode::Dead) return;
  poll_stop_sources();
  if (mode_ == Mode::Dead) return;
  try {
    if (!started_) {
      started_ = true;
      motion_.start(last_.q);
    }
    pending_ = next_setpoint();
    if (mode_ == Mode::Dead) return;   // nothing within the limits could be sent
    pending_tau_ = tau_;
    motion_.send(pending_);
  } catch (const DriverFault& f) {
    on_fault(f);
  }
}

void Controller::tick_finish() {
  if (mode_ == Mode::Dead) return;
  const Vec m = motion_.measured();
  if (auto f = motion_.fault()) {
    on_fault(*f);
  } else if (auto e = monitor_.check(pending_, m)) {
    on_fault(*e);
  }
  last_ = pending_;
  have_last_ = true;
  done_tau_ = pending_tau_;
  if (on_tick_) on_tick_(pending_, m);
  ++now_;
  if (halt_due_ && mode_ != Mode::Dead) halt();
  if (mode_ == Mode::Run) timeline_.retire_before(static_cast<long>(std::floor(tau_)) - 1);
}

void Controller::cycle() {
  tick_send();
  const double dt = tick_ / clocks_per_tick_;
  if (mode_ != Mode::Dead)
    for (int i = 0; i < clocks_per_tick_; ++i) {
      motion_.clock(dt);
      io_.advance(dt);
    }
  tick_finish();
}

// Virtual time: let idle time pass in one step, up to (not including) `until` (a trajectory
// tick) or the next tick at which something may change. True when it skipped anything.
bool Controller::idle_skip(long until) {
  if (opt_.realtime || !have_last_ || stop_ || stop_asked_ || hold_asked_ || io_.external()) return false;
  if (mode_ != Mode::Run && mode_ != Mode::Halted) return false;
  if (!at_rest() || !motion_.settled()) return false;
  if (opt_.operator_stop && opt_.operator_stop->load(std::memory_order_relaxed) != 0) return false;
  long target = until;
  if (auto t = io_.next_event()) target = std::min(target, static_cast<long>(std::floor(*t / tick_)));
  if (opt_.stop_after) target = std::min(target, static_cast<long>(std::floor(*opt_.stop_after / tick_)));
  const long n = target - now_ - 1;   // the last tick before the target runs as usual
  if (n < 2) return false;
  motion_.skip(n);
  io_.advance(n * tick_);
  now_ += n;
  if (mode_ == Mode::Run) tau_ = pending_tau_ = done_tau_ = tau_ + n;
  last_.tick = now_ - 1;
  return true;
}

void Controller::throw_stopped() const { throw Stopped(*stop_); }

// Let time pass until done() (evaluated under the lock). Virtual time runs the cycles here,
// letting idle time pass in one step up to idle_until() when nothing can change.
template <class Pred, class Until>
void Controller::wait_until(Pred done, const plan::SourceLoc& loc, Until idle_until) {
  std::unique_lock<std::mutex> lock(mu_);
  if (loc.line > 0) program_loc_ = loc;
  if (stop_) throw_stopped();
  if (opt_.realtime) {
    if (done()) return;   // no time needs to pass: the clock starts with the first segment
    lock.unlock();
    start_clock();
    lock.lock();
    cv_.wait(lock, [&] { return stop_.has_value() || done(); });
    if (stop_) throw_stopped();
    return;
  }
  while (!done()) {
    if (!idle_skip(idle_until())) cycle();
    if (stop_) throw_stopped();
  }
}

template <class Pred>
void Controller::wait_until(Pred done, const plan::SourceLoc& loc) {
  wait_until(done, loc, [] { return -1L; });
}

void Controller::submit(const plan::MotionCommand& cmd) {
  auto room = [&] {
    return pending_segments() < lookahead_.segments &&
           (timeline_.end_tick() - std::max(tau_, 0.0)) * tick_ <= lookahead_.seconds;
  };
  wait_until(room, cmd.loc);
  Vec from;
  {
    std::lock_guard<std::mutex> lock(mu_);
    from = timeline_.end_q();
  }
  // Plan outside the lock: only this thread attaches, so the timeline still ends at `from`
  // when the segment is attached, unless a stop ended it at rest meanwhile (then it is dropped).
  plan::Segment seg = plan::plan(robot_, kin_data_, cmd, from);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) throw_stopped();
    const long now_tick = have_last_ ? static_cast<long>(std::ceil(tau_ - 1e-9)) : 0;
    const plan::Segment& s = timeline_.attach(std::move(seg), std::max(now_tick, 0L));
    record(s);
  }
  if (opt_.realtime) start_clock();
}

void Controller::record(const plan::Segment& s) {
  // The previous segment's blend is only known now.
  const auto& segs = timeline_.segments();
  if (!report_.empty() && segs.size() >= 2) {
    const plan::Segment& prev = segs[segs.size() - 2];
    if (prev.index == report_.back().index) report_.back().blend_ticks = prev.blend_ticks();
  }
  report_.push_back({s.index, s.loc.line, std::string(plan::motion_word(s.kind)), s.start_tick,
                     s.law.accel_ticks, s.law.slew_ticks, s.law.decel_ticks, 0, s.end_tick()});
}

void Controller::sync(const plan::SourceLoc& loc) {
  // The tick at which the arm stops is itself a set point: send it, so the driver holds the
  // final target.
  wait_until([&] { return mode_ != Mode::Hold && mode_ != Mode::Resume && mode_ != Mode::Trim && done_tau_ >= timeline_.end_tick(); }, loc);
}

void Controller::dwell(double seconds, const plan::SourceLoc& loc) {
  if (!(seconds >= 0 && seconds <= 1e9))
    throw RuntimeFault(loc, "wait needs a time from 0 to 1e9 seconds, found " + std::to_string(seconds));
  sync(loc);
  long until;
  {
    std::lock_guard<std::mutex> lock(mu_);
    until = now_ + static_cast<long>(std::ceil(seconds / tick_ - 1e-9));
  }
  wait_until([&] { return now_ >= until; }, loc, [&] { return until; });
}

void Controller::set_output(int n, bool on, const plan::SourceLoc& loc) {
  if (io_.count() > 0 && (n < 1 || n > io_.count()))
    throw RuntimeFault(loc, "output " + std::to_string(n) + " is beyond the driver's outputs 1 to " + std::to_string(io_.count()));
  sync(loc);
  std::lock_guard<std::mutex> lock(mu_);
  io_.set_output(n, on);
}

void Controller::wait_input(int n, bool on, const plan::SourceLoc& loc) {
  if (io_.count() > 0 && (n < 1 || n > io_.count()))
    throw RuntimeFault(loc, "input " + std::to_string(n) + " is beyond the driver's inputs 1 to " + std::to_string(io_.count()));
  sync(loc);
  if (opt_.assume_inputs) return;
  bool never = false;
  auto done = [&] {
    if (io_.input(n) == on) return true;
    if (!io_.external() && !io_.next_event()) return never = true;
    return false;
  };
  // Idle time passes up to the tick after the next scheduled input change.
  auto until = [&] {
    const auto t = io_.next_event();
    return t ? static_cast<long>(std::floor(*t / tick_)) + 2 : -1L;
  };
  wait_until(done, loc, until);
  if (never)
    throw RuntimeFault(loc, "wait input " + std::to_string(n) + (on ? " on" : " off") +
                                ": nothing will ever change that input (no emulated input event is scheduled)");
}

Vec Controller::commanded() const {
  std::lock_guard<std::mutex> lock(mu_);
  return timeline_.end_q();
}

Vec Controller::here(const plan::SourceLoc& loc) {
  sync(loc);
  std::lock_guard<std::mutex> lock(mu_);
  return timeline_.end_q();
}

// ---- the operator ----
// The operator's requests take no lock of the controller's (an interface may call them from
// any thread, an on_tick callback included): they are polled at the next trajectory tick.
void Controller::request_stop(StopReason reason, std::string message) {
  {
    std::lock_guard<std::mutex> lock(ask_mu_);
    if (stop_asked_.load() == 0) ask_message_ = std::move(message);
  }
  int none = 0;
  stop_asked_.compare_exchange_strong(none, static_cast<int>(reason) + 1);
  stopping_ = true;
}

void Controller::pause() { hold_asked_ = 1; }
void Controller::resume() { hold_asked_ = 2; }

bool Controller::paused() const {
  std::lock_guard<std::mutex> lock(mu_);
  return (mode_ == Mode::Hold || mode_ == Mode::Ramp) && !stop_;
}

std::optional<StopReport> Controller::finish() {
  finishing_ = true;   // real time: the clock thread ends on the tick that settles the arm
  settle();
  stop_clock();
  std::lock_guard<std::mutex> lock(mu_);
  return stop_;
}

std::optional<StopReport> Controller::settle() {
  {
    std::unique_lock<std::mutex> lock(mu_);
    poll_stop_sources();
    // A paused run stays paused until the operator resumes it, even at the program's end.
    auto done = [&] { return settled_locked(); };
    if (started_ || timeline_.end_tick() > 0) {
      if (opt_.realtime) {
        lock.unlock();
        start_clock();
        lock.lock();
        cv_.wait(lock, done);
      } else {
        while (!done()) cycle();
      }
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  return stop_;
}

// The arm is at rest for good: the queued motion done, or the stop complete, or nothing
// more can be sent.
bool Controller::settled_locked() const {
  if (mode_ == Mode::Dead) return true;
  if (stop_) return halted_;
  return mode_ == Mode::Run && done_tau_ >= timeline_.end_tick();
}

void Controller::clear_stop() {
  std::lock_guard<std::mutex> lock(mu_);
  if (mode_ == Mode::Dead) return;
  stop_.reset();
  stop_asked_ = 0;
  stopping_ = false;
  halted_ = false;
  if (mode_ == Mode::Halted) mode_ = Mode::Run;
}

std::optional<StopReport> Controller::stop_report() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stop_;
}

long Controller::now() const {
  std::lock_guard<std::mutex> lock(mu_);
  return now_;
}

bool Controller::faulted() const {
  std::lock_guard<std::mutex> lock(mu_);
  return mode_ == Mode::Dead;
}

std::vector<SegmentReport> Controller::report() const {
  std::lock_guard<std::mutex> lock(mu_);
  return report_;
}

long Controller::end_tick() const {
  std::lock_guard<std::mutex> lock(mu_);
  return report_.empty() ? 0 : report_.back().end_tick;
}

Controller::TimingStats Controller::timing() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

// ---- real time ----
void Controller::start_clock() {
  if (!opt_.realtime || clock_.joinable() || stop_clock_) return;
  clock_ = std::thread([this] { clock_thread(); });
}

void Controller::stop_clock() {
  stop_clock_ = true;
  if (clock_.joinable()) clock_.join();
}

void Controller::clock_thread() {
  sched_param sp{};
  sp.sched_priority = sched_get_priority_min(SCHED_FIFO) + 10;
  const bool fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  using clk = std::chrono::steady_clock;
  const auto period = std::chrono::duration_cast<clk::duration>(
      std::chrono::duration<double>(robot_.info().timing.clock_ms / 1000.0 / opt_.time_scale));
  const double dt = tick_ / clocks_per_tick_;   // virtual seconds per clock period
  auto deadline = clk::now();
  int count = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    stats_.realtime_priority = fifo;
  }
  while (!stop_clock_) {
    deadline += period;
    std::this_thread::sleep_until(deadline);
    const double late = std::chrono::duration<double, std::micro>(clk::now() - deadline).count();
    std::unique_lock<std::mutex> lock(mu_);
    ++stats_.clock_periods;
    stats_.max_lateness_us = std::max(stats_.max_lateness_us, late);
    if (late > std::chrono::duration<double, std::micro>(period).count()) ++stats_.late_periods;
    // The clock interrupt: count; at T_t/T_c counts, the trajectory task (§6). The driver's
    // servo loop steps every period.
    try {
      if (count == 0) tick_send();
      if (mode_ != Mode::Dead) {
        motion_.clock(dt);
        io_.advance(dt);
      }
      if (++count == clocks_per_tick_) {
        count = 0;
        tick_finish();
        if (finishing_ && settled_locked()) stop_clock_ = true;   // no set point after the last
        lock.unlock();
        cv_.notify_all();
      }
    } catch (const std::exception& e) {
      // Nothing may leave this thread: whatever went wrong ends the run without a set point more.
      on_fault(DriverFault(DriverFault::Kind::LinkLost, now_, -1, std::string("controller: ") + e.what()));
      count = 0;
      if (lock.owns_lock()) lock.unlock();
      cv_.notify_all();
    }
  }
}

}  // namespace ups::rt

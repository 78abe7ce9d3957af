// The controller in virtual time: see ups/runtime.hpp.
#include <pthread.h>
#include <sched.h>

#include <chrono>
#include <cmath>

#include "ups/runtime.hpp"

namespace ups::rt {

// ---- IdealDriver ----
void IdealDriver::clock(double dt) {
  now_ += dt;
  for (const Event& e : schedule_)
    if (e.t <= now_ + 1e-12) inputs_[e.n] = e.on;
  std::erase_if(schedule_, [&](const Event& e) { return e.t <= now_ + 1e-12; });
}
void IdealDriver::set_output(int n, bool on) {
  outputs_[n] = on;
  if (loopback_) inputs_[n] = on;
}
bool IdealDriver::output(int n) const {
  auto it = outputs_.find(n);
  return it != outputs_.end() && it->second;
}
bool IdealDriver::input(int n) const {
  auto it = inputs_.find(n);
  return it != inputs_.end() && it->second;
}
double IdealDriver::next_input_event() const {
  double t = -1;
  for (const Event& e : schedule_)
    if (t < 0 || e.t < t) t = e.t;
  return t;
}

// ---- Controller ----
Controller::Controller(const kin::Robot& robot, Driver& driver, Options opt)
    : robot_(robot),
      driver_(driver),
      monitor_(robot.info()),
      opt_(opt),
      planner_(robot, robot.home()),
      tick_(robot.info().timing.tick_ms / 1000.0),
      clocks_per_tick_(static_cast<int>(std::lround(robot.info().timing.tick_ms / robot.info().timing.clock_ms))) {
  if (clocks_per_tick_ < 1) clocks_per_tick_ = 1;
}

int Controller::pending_segments() const {
  int n = 0;
  for (const auto& s : planner_.segments())
    if (s.end_tick() > now_) ++n;
  return n;
}

// The trajectory task, in two halves around the clock periods of one trajectory cycle: at
// its start, send the set point; at its end, report it (with where the driver got to) and
// move on to the next tick.
void Controller::tick_send() {
  if (!started_) {
    driver_.start(planner_.sample(now_).q);
    started_ = true;
  }
  const plan::Setpoint sp = planner_.sample(now_);
  pending_ = Command{now_, sp.q, sp.qd, sp.qdd, feedforward(opt_.dynamics, sp.qd, sp.qdd)};
  driver_.send(pending_);
}

void Controller::tick_finish() {
  const Vec measured = driver_.measured();
  if (on_tick_) on_tick_(pending_, measured);
  ++now_;
  planner_.retire_before(now_ - 1);
  // What came back: the driver's own trip first, then the following error of every axis.
  if (const std::string f = driver_.fault(); !f.empty())
    throw DriverFault(DriverFault::Kind::BoardTripped, pending_.tick, -1, f);
  if (auto f = monitor_.check(pending_, measured)) throw *f;
}

void Controller::trajectory_tick() {
  if (fault_) std::rethrow_exception(fault_);
  try {
    tick_send();
    const double dt = tick_ / clocks_per_tick_;
    for (int i = 0; i < clocks_per_tick_; ++i) driver_.clock(dt);
    tick_finish();
  } catch (const RuntimeFault&) {   // the driver failed, or what it measured did
    fault_ = std::current_exception();   // nothing more is sent
    throw;
  }
}

Controller::~Controller() {
  stop_ = true;
  if (clock_.joinable()) clock_.join();
}

Controller::TimingStats Controller::timing() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

// ---- real time ----

void Controller::start_clock() {
  if (clock_.joinable()) return;
  clock_ = std::thread([this] { clock_thread(); });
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
  while (!stop_) {
    deadline += period;
    std::this_thread::sleep_until(deadline);
    const double late = std::chrono::duration<double, std::micro>(clk::now() - deadline).count();
    std::unique_lock<std::mutex> lock(mu_);
    ++stats_.clock_periods;
    stats_.max_lateness_us = std::max(stats_.max_lateness_us, late);
    if (late > std::chrono::duration<double, std::micro>(period).count()) ++stats_.late_periods;
    // The clock interrupt: count; at T_t/T_c counts, the trajectory task (§6). The driver's
    // servo loop steps every period.
    if (fault_) {   // tripped: send nothing more, wake the planning task
      lock.unlock();
      cv_.notify_all();
      continue;
    }
    try {
      if (count == 0) tick_send();
      driver_.clock(dt);
      if (++count == clocks_per_tick_) {
        count = 0;
        tick_finish();
        lock.unlock();
        cv_.notify_all();
      }
    } catch (const RuntimeFault&) {
      fault_ = std::current_exception();   // the planning task rethrows it
      if (lock.owns_lock()) lock.unlock();
      cv_.notify_all();
    }
  }
}

void Controller::submit(const plan::MotionCommand& cmd) {
  if (opt_.realtime) {
    start_clock();
    wait_for([&] { return pending_segments() < opt_.lookahead; });
    // Plan outside the lock: only this thread changes the planner's end position.
    plan::Segment seg = planner_.plan(cmd);
    std::lock_guard<std::mutex> lock(mu_);
    const plan::Segment& s = planner_.attach(std::move(seg), now_ > 0 ? now_ - 1 : 0);
    record(s);
    return;
  }
  while (pending_segments() >= opt_.lookahead) trajectory_tick();
  // A new segment may start at the last tick already sent: its first set point is the rest
  // position that tick held.
  const plan::Segment& s = planner_.append(cmd, now_ > 0 ? now_ - 1 : 0);
  record(s);
}

void Controller::record(const plan::Segment& s) {
  // The previous segment's blend is only known now.
  if (!report_.empty() && planner_.segments().size() >= 2) {
    const plan::Segment& prev = planner_.segments()[planner_.segments().size() - 2];
    if (prev.index == report_.back().index) report_.back().blend_ticks = prev.blend_ticks();
  }
  report_.push_back({s.index, s.loc.line, std::string(plan::motion_word(s.kind)), s.start_tick, s.law.accel_ticks,
                     s.law.slew_ticks, s.law.decel_ticks, 0, s.end_tick()});
}

template <class Pred>
void Controller::wait_for(Pred done) {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait(lock, [&] { return fault_ != nullptr || done(); });
  if (fault_) std::rethrow_exception(fault_);
}

void Controller::sync() {
  // The tick at which the arm stops is itself a set point: send it, so the driver holds the
  // final target.
  if (opt_.realtime) {
    start_clock();
    wait_for([&] { return now_ > planner_.end_tick(); });
    return;
  }
  while (now_ <= planner_.end_tick()) trajectory_tick();
}

void Controller::dwell(double seconds) {
  sync();
  const long ticks = static_cast<long>(std::ceil(seconds / tick_ - 1e-9));
  if (opt_.realtime) {
    long until;
    {
      std::lock_guard<std::mutex> lock(mu_);
      until = now_ + ticks;
    }
    wait_for([&] { return now_ >= until; });
    return;
  }
  for (long i = 0; i < ticks; ++i) trajectory_tick();
}

void Controller::set_output(int n, bool on, const plan::SourceLoc&) {
  sync();
  std::lock_guard<std::mutex> lock(mu_);
  driver_.set_output(n, on);
}

void Controller::wait_input(int n, bool on, const plan::SourceLoc& loc) {
  sync();
  if (opt_.assume_inputs) return;
  auto never = [&] {
    return RuntimeFault(loc, "wait input " + std::to_string(n) + (on ? " on" : " off") +
                                 ": nothing will ever change that input (no emulated input event is scheduled)");
  };
  if (opt_.realtime) {
    bool ok = false;
    wait_for([&] {
      ok = driver_.input(n) == on;
      return ok || driver_.next_input_event() < 0;
    });
    if (!ok) throw never();
    return;
  }
  while (driver_.input(n) != on) {
    if (driver_.next_input_event() < 0) throw never();
    trajectory_tick();
  }
}

Vec Controller::commanded() const {
  std::lock_guard<std::mutex> lock(mu_);
  return planner_.end_q();
}

Vec Controller::here() {
  sync();
  std::lock_guard<std::mutex> lock(mu_);
  return planner_.end_q();
}

}  // namespace ups::rt

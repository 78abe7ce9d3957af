// The controller in virtual time: see ups/runtime.hpp.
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

void Controller::trajectory_tick() {
  if (!started_) {
    driver_.start(planner_.sample(now_).q);
    started_ = true;
  }
  const plan::Setpoint sp = planner_.sample(now_);
  Command c{now_, sp.q, sp.qd, sp.qdd, feedforward(opt_.dynamics, sp.qd, sp.qdd)};
  driver_.send(c);
  const double dt = tick_ / clocks_per_tick_;
  for (int i = 0; i < clocks_per_tick_; ++i) driver_.clock(dt);
  if (on_tick_) on_tick_(c, driver_.measured());
  ++now_;
  planner_.retire_before(now_ - 1);
}

void Controller::submit(const plan::MotionCommand& cmd) {
  while (pending_segments() >= opt_.lookahead) trajectory_tick();
  // A new segment may start at the last tick already sent: its first set point is the rest
  // position that tick held.
  const plan::Segment& s = planner_.append(cmd, now_ > 0 ? now_ - 1 : 0);
  // The previous segment's blend is only known now.
  if (!report_.empty() && planner_.segments().size() >= 2) {
    const plan::Segment& prev = planner_.segments()[planner_.segments().size() - 2];
    if (prev.index == report_.back().index) report_.back().blend_ticks = prev.blend_ticks();
  }
  report_.push_back({s.index, s.loc.line, std::string(plan::motion_word(s.kind)), s.start_tick, s.law.accel_ticks,
                     s.law.slew_ticks, s.law.decel_ticks, 0, s.end_tick()});
}

void Controller::sync() {
  // The tick at which the arm stops is itself a set point: send it, so the driver holds the
  // final target.
  while (now_ <= planner_.end_tick()) trajectory_tick();
}

void Controller::dwell(double seconds) {
  sync();
  const long ticks = static_cast<long>(std::ceil(seconds / tick_ - 1e-9));
  for (long i = 0; i < ticks; ++i) trajectory_tick();
}

void Controller::set_output(int n, bool on, const plan::SourceLoc&) {
  sync();
  driver_.set_output(n, on);
}

void Controller::wait_input(int n, bool on, const plan::SourceLoc& loc) {
  sync();
  while (driver_.input(n) != on) {
    if (driver_.next_input_event() < 0)
      throw RuntimeFault(loc, "wait input " + std::to_string(n) + (on ? " on" : " off") +
                                  ": nothing will ever change that input (no emulated input event is scheduled)");
    trajectory_tick();
  }
}

Vec Controller::here() {
  sync();
  return planner_.end_q();
}

}  // namespace ups::rt

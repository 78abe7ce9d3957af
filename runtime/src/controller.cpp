// The controller's planning side: forward processing (plan, fit the blend, check it, hand the
// segment to the motion core), the waits of the program's statements, the report's ring, and
// the wording of stops. The laws are stated in ups/runtime.hpp above the class; the motion
// core is core.hpp/core.cpp.
//
// No lock is shared with the clock thread. The planning side keeps a mirror of the timeline
// (the segments it handed over and has not got back, as the core acknowledged them) so that
// it can fit and check a blend with the segment before; it reads the core's state from the
// snapshot, waits for the next published cycle with std::atomic::wait, and frees what the core
// gives back. In virtual time it calls the core itself, on its own thread, so a run is
// deterministic to the bit.
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <deque>
#include <sstream>

#include "core.hpp"
#include "track.hpp"
#include "ups/runtime.hpp"

namespace ups::rt {

std::string_view stop_reason_name(StopReason r) {
  switch (r) {
    case StopReason::Operator: return "stopped by the operator";
    case StopReason::Terminate: return "stopped by the operator (terminate)";
    case StopReason::StopAfter: return "stopped at the end of the run's time";
    case StopReason::EmergencyStop: return "emergency stop";
    case StopReason::Fault: return "fault";
    case StopReason::Internal: return "internal error";
    case StopReason::Output: return "an output failed";
  }
  return "stopped";
}

std::string_view motion_mode_name(MotionMode m) {
  switch (m) {
    case MotionMode::Run: return "run";
    case MotionMode::Ramp: return "ramp";
    case MotionMode::Hold: return "hold";
    case MotionMode::Resume: return "resume";
    case MotionMode::Trim: return "trim";
    case MotionMode::Coast: return "coast";
    case MotionMode::Halted: return "halted";
    case MotionMode::Dead: return "dead";
  }
  return "?";
}

// ---- the planning side's mirror of the timeline ----
// The segments handed to the core and not yet given back, with the start ticks and blends
// the core acknowledged (or, until it has, proposed), and where the timeline ends: what the
// next segment is planned from and fitted to. Attaching blends by plan::blend_into, the very
// rule of plan::Timeline::attach (ups/planner.hpp: §4.2's window, blend zones, Cartesian
// corner blends), so the mirror cannot drift from the planner's timeline.
struct Controller::Mirror {
  explicit Mirror(const kin::Robot& robot)
      : limits(robot),
        monitor(robot.info()),
        tick(robot.info().timing.tick_ms / 1000.0),
        end_q(robot.home()),
        end_carriage(plan::carriage_home(robot)) {}
  plan::Limits limits;               // the absolute limits (blends; the wording of stops)
  FollowingErrorMonitor monitor;     // the wording of a following error
  double tick;
  std::deque<plan::Segment> segs;
  Vec end_q;
  double end_carriage;   // where the carriage is when the timeline ends
  long rest_tick = 0;
  int next_index = 1;

  long end_tick() const { return std::max(rest_tick, segs.empty() ? 0L : segs.back().end_tick()); }
  void sample(double t, Command& c) const {
    detail::sample_segments(segs.size(), [this](std::size_t i) -> const plan::Segment& { return segs[i]; }, end_q,
                            end_carriage, tick, t, c);
  }
  // What plan::blend_into reads: the mirror's set point at a tick.
  struct View final : plan::TimelineView {
    explicit View(const Mirror& m) : m(m) {}
    plan::Setpoint at(long k) const override {
      Command c;
      m.sample(static_cast<double>(k), c);
      plan::Setpoint sp;
      sp.tick = k;
      sp.q = c.q;
      sp.qd = c.qd;
      sp.qdd = c.qdd;
      sp.segment = c.segment;
      sp.blending = c.blending;
      sp.carriage = c.carriage;
      sp.carriage_v = c.carriage_v;
      sp.carriage_a = c.carriage_a;
      return sp;
    }
    const Mirror& m;
  };
  const plan::Segment& attach(plan::Segment seg, long now_tick) {
    if (seg.q0.size() != end_q.size() || seg.q0 != end_q)
      throw plan::PlanError(plan::PlanError::Kind::Timeline, seg.loc, std::string(plan::motion_word(seg.kind)) +
                                         ": the segment was planned from another position than where the timeline ends "
                                         "(it was stopped or changed since); plan it again");
    if (seg.c0 != end_carriage)
      throw plan::PlanError(plan::PlanError::Kind::Timeline, seg.loc, std::string(plan::motion_word(seg.kind)) +
                                         ": the segment was planned with the carriage elsewhere than where the timeline has it; "
                                         "plan it again");
    seg.index = next_index;
    seg.start_tick = std::max(now_tick, end_tick());
    seg.blended_in = false;
    seg.blend_in_at = 0;
    seg.blend_out = plan::BlendPiece{};
    if (!segs.empty()) plan::blend_into(limits, View(*this), segs.back(), seg, now_tick);   // plan::Timeline's rule
    ++next_index;
    end_q = seg.q1;
    end_carriage = seg.c1;
    segs.push_back(std::move(seg));
    return segs.back();
  }
  plan::Segment* find(int index) {
    for (auto it = segs.rbegin(); it != segs.rend(); ++it)
      if (it->index == index) return &*it;
    return nullptr;
  }
  void forget_upto(int index) {
    while (!segs.empty() && segs.front().index <= index) segs.pop_front();
  }
  void rest_at(const Vec& q, double c, long tick_at) {
    segs.clear();
    end_q = q;
    end_carriage = c;
    rest_tick = tick_at;
  }
};

// ---- the report: a ring of the last segments, and the totals of the run ----
struct Controller::Records {
  explicit Records(int cap) : capacity(static_cast<std::size_t>(std::max(1, cap))) {}
  struct Entry {
    SegmentReport r;
    plan::SourceLoc loc;
  };
  std::size_t capacity;
  std::deque<Entry> ring;
  long total = 0, peak = 0;
  Entry* find(int index) {
    for (auto it = ring.rbegin(); it != ring.rend(); ++it)
      if (it->r.index == index) return &*it;
    return nullptr;
  }
  void add(const plan::Segment& s, const plan::Segment* prev) {
    // The previous segment's blend is only known now.
    if (prev && !ring.empty() && ring.back().r.index == prev->index) ring.back().r.blend_ticks = prev->blend_ticks();
    Entry e;
    e.r = {s.index, s.loc.line, std::string(plan::motion_word(s.kind)), s.start_tick, s.law.accel_ticks, s.law.slew_ticks,
           s.law.decel_ticks, 0, s.end_tick()};
    e.loc = s.loc;
    ring.push_back(std::move(e));
    ++total;
    while (ring.size() > capacity) ring.pop_front();
    peak = std::max(peak, static_cast<long>(ring.size()));
  }
};

// ---- Controller ----
Controller::Controller(const kin::Robot& robot, MotionDriver& motion, IoPort& io, Options opt)
    : robot_(robot),
      io_(io),
      opt_(std::move(opt)),
      lookahead_(opt_.lookahead.value_or(robot.info().lookahead)),
      tick_(robot.info().timing.tick_ms / 1000.0),
      mirror_(std::make_unique<Mirror>(robot)),
      records_(std::make_unique<Records>(opt_.report_segments)),
      kin_data_(robot),
      carriage_axis_(motion.carries_carriage()),
      driver_name_(motion.name()) {
  const int capacity = 2 * std::max(1, lookahead_.segments) + 8;
  core_ = std::make_unique<Core>(robot, motion, io, opt_, capacity, on_tick_, stopping_);
}

Controller::~Controller() {
  stop_clock();
  drain();
}

void Controller::hook(PlanningPoint p) const {
  if (opt_.planning_hook) opt_.planning_hook(p);
}

void Controller::set_program_loc(const plan::SourceLoc& loc) {
  program_loc_ = loc;
  core_->program_line_.store(loc.line, std::memory_order_relaxed);
}

void Controller::at(const plan::SourceLoc& loc) {
  if (loc.line > 0) set_program_loc(loc);
}

// What the core acknowledged and gave back: the mirror and the report follow what it runs;
// the segments it is done with are freed here, on the planning thread.
void Controller::drain() {
  Core::Ack a;
  while (core_->acks_.pop(a)) {
    Records::Entry* e = records_->find(a.index);
    plan::Segment* m = mirror_->find(a.index);
    if (a.dropped) continue;   // after a stop: the report says it was not run
    if (m && (m->start_tick != a.start_tick || m->blended_in != a.blended_in)) {
      // The core started it otherwise than proposed (real time: it came after its blend's start).
      if (m->blended_in && !a.blended_in) {
        if (missed_blends_++ == 0) first_missed_blend_ = m->loc;
        if (plan::Segment* prev = mirror_->find(a.index - 1)) {
          prev->blend_out = plan::BlendPiece{};
          if (Records::Entry* pe = records_->find(a.index - 1)) pe->r.blend_ticks = 0;
        }
      }
      m->start_tick = a.start_tick;
      m->blended_in = a.blended_in;
      if (!a.blended_in) m->blend_in_at = 0;
      if (!a.blended_in) m->blend_out = plan::BlendPiece{};
    }
    if (e) {
      e->r.start_tick = a.start_tick;
      e->r.end_tick = a.start_tick + e->r.accel_ticks + e->r.slew_ticks + e->r.decel_ticks;
    }
  }
  plan::Segment* s = nullptr;
  bool hooked = false;
  while (core_->out_.pop(s)) {
    if (!hooked) {
      hook(PlanningPoint::Freeing);
      hooked = true;
    }
    mirror_->forget_upto(s->index);
    delete s;
    ++returned_;
  }
  const MotionState st = core_->state();
  if (st.halts > halts_seen_) resync_after_halt(st);
}

void Controller::resync_after_halt(const MotionState& s) {
  halts_seen_ = s.halts;
  mirror_->rest_at(core_->stop_.rest_q, core_->stop_.rest_c, core_->stop_.rest_timeline.load(std::memory_order_relaxed));
}

void Controller::throw_stopped() const { throw Stopped(word_stop()); }

// Let time pass until done(state). Virtual time runs the cycles here, letting idle time pass
// in one step up to idle_until() when nothing can change; real time waits for the clock
// thread's cycles.
template <class Pred, class Until>
void Controller::wait_until(Pred done, const plan::SourceLoc& loc, Until idle_until) {
  if (loc.line > 0) set_program_loc(loc);
  drain();
  MotionState s = core_->state();
  if (s.stopping) throw_stopped();
  if (opt_.realtime) {
    start();
    while (!done(s)) {
      hook(PlanningPoint::Waiting);
      core_->wait_next(s.cycles);
      drain();
      s = core_->state();
      if (s.stopping) throw_stopped();
    }
    return;
  }
  while (!done(s)) {
    if (!core_->idle_skip(idle_until())) core_->cycle();
    drain();
    s = core_->state();
    if (s.stopping) throw_stopped();
  }
}

template <class Pred>
void Controller::wait_until(Pred done, const plan::SourceLoc& loc) {
  wait_until(done, loc, [] { return -1L; });
}

void Controller::submit(const plan::MotionCommand& cmd) {
  const long capacity = static_cast<long>(core_->in_.capacity());
  auto room = [&](const MotionState& s) {
    int pending = 0;
    for (const auto& seg : mirror_->segs)
      if (seg.end_tick() > s.tau) ++pending;
    return pending < lookahead_.segments && (mirror_->end_tick() - std::max(s.tau, 0.0)) * tick_ <= lookahead_.seconds &&
           pushed_ - returned_ < capacity;
  };
  // The carriage (Eq. 23's b_z, `carriage Z`) moves only on a driver that carries its axis
  // (the ideal driver, the servo emulator, the board driver from protocol version 4); on
  // another the move is refused at its line before anything moves.
  if (cmd.kind == plan::MotionKind::Carriage && !carriage_axis_ && robot_.info().carriage)
    throw plan::PlanError(plan::PlanError::Kind::Command, cmd.loc, "carriage: the driver (" + driver_name_ + ") does not carry the carriage's axis; "
                                   "run carriage moves on the emulator or the ideal driver");
  wait_until(room, cmd.loc);
  // Plan on this thread: only it attaches, so the mirror still ends at `from` when the
  // segment is attached, unless a stop ended it at rest meanwhile (then Stopped).
  plan::Segment planned = plan::plan(robot_, kin_data_, cmd, mirror_->end_q, mirror_->end_carriage);
  drain();
  const MotionState s = core_->state();
  if (s.stopping) throw_stopped();
  const long now_tick = s.have_last ? static_cast<long>(std::ceil(s.tau - 1e-9)) : 0;
  const plan::Segment* prev = mirror_->segs.empty() ? nullptr : &mirror_->segs.back();
  const int prev_index = prev ? prev->index : 0;
  const long prev_start = prev ? prev->start_tick : 0;
  const bool prev_blended_in = prev && prev->blended_in;
  const plan::Segment& attached = mirror_->attach(std::move(planned), std::max(now_tick, 0L));
  const plan::Segment* before = mirror_->segs.size() >= 2 ? &mirror_->segs[mirror_->segs.size() - 2] : nullptr;
  records_->add(attached, before);
  Core::Proposal p;
  auto copy = std::make_unique<plan::Segment>(attached);
  if (attached.blended_in && before) {
    p.prev_blend = before->blend_out;
    p.prev_index = prev_index;
    p.prev_start = prev_start;
    p.prev_blended_in = prev_blended_in;
  }
  p.seg = copy.get();
  hook(PlanningPoint::Planned);
  Core::Proposal* slot = core_->in_.prepare();
  while (!slot) {   // not reached: the queue holds every segment in flight
    if (!opt_.realtime) throw std::logic_error("the motion core's queue is full");
    core_->wait_next(core_->state().cycles);
    slot = core_->in_.prepare();
  }
  *slot = p;
  hook(PlanningPoint::MidPush);
  core_->in_.commit();
  copy.release();
  ++pushed_;
  core_->pushed_.store(pushed_, std::memory_order_release);
  in_flight_peak_ = std::max(in_flight_peak_, pushed_ - returned_);
  if (opt_.realtime) {
    start();
  } else {
    core_->accept();
    core_->publish();
    drain();
  }
}

void Controller::sync(const plan::SourceLoc& loc) {
  // The tick at which the arm stops is itself a set point: send it, so the driver holds the
  // final target.
  wait_until(
      [&](const MotionState& s) {
        return s.accepted >= pushed_ && s.mode != MotionMode::Hold && s.mode != MotionMode::Resume &&
               s.mode != MotionMode::Trim && s.done_tau >= s.end_tick;
      },
      loc);
}

void Controller::dwell(double seconds, const plan::SourceLoc& loc) {
  if (!(seconds >= 0 && seconds <= 1e9))
    throw RuntimeFault(loc, "wait needs a time from 0 to 1e9 seconds, found " + std::to_string(seconds));
  sync(loc);
  const long until = core_->state().tick + static_cast<long>(std::ceil(seconds / tick_ - 1e-9));
  wait_until([&](const MotionState& s) { return s.tick >= until; }, loc, [&] { return until; });
}

void Controller::set_output(int n, bool on, const plan::SourceLoc& loc) {
  IoPort& io = io_;
  if (io.count() > 0 && (n < 1 || n > io.count()))
    throw RuntimeFault(loc, "output " + std::to_string(n) + " is beyond the driver's outputs 1 to " + std::to_string(io.count()));
  sync(loc);
  if (!opt_.realtime) {
    io.set_output(n, on);
    core_->publish();
    return;
  }
  while (!core_->outputs_.push({n, on})) core_->wait_next(core_->state().cycles);
  const long asked = core_->outputs_asked_.fetch_add(1) + 1;
  wait_until([&](const MotionState& s) { return s.outputs_applied >= asked; }, loc);
}

void Controller::wait_input(int n, bool on, const plan::SourceLoc& loc) {
  IoPort& io = io_;
  if (io.count() > 0 && (n < 1 || n > io.count()))
    throw RuntimeFault(loc, "input " + std::to_string(n) + " is beyond the driver's inputs 1 to " + std::to_string(io.count()));
  sync(loc);
  if (opt_.assume_inputs) return;
  if (opt_.realtime && n > 64)
    throw RuntimeFault(loc, "input " + std::to_string(n) + ": real time carries inputs 1 to 64");
  bool never = false;
  auto done = [&](const MotionState& s) {
    const bool value = opt_.realtime ? ((s.inputs >> (n - 1)) & 1u) != 0 : io.input(n);
    if (value == on) return true;
    const bool scheduled = opt_.realtime ? s.has_next_event : io.next_event().has_value();
    if (!io.external() && !scheduled) return never = true;
    return false;
  };
  // Idle time passes up to the tick after the next scheduled input change.
  auto until = [&] {
    const auto t = io.next_event();
    return t ? static_cast<long>(std::floor(*t / tick_)) + 2 : -1L;
  };
  wait_until(done, loc, until);
  if (never)
    throw RuntimeFault(loc, "wait input " + std::to_string(n) + (on ? " on" : " off") +
                                ": nothing will ever change that input (no emulated input event is scheduled)");
}

bool Controller::wait_input(int n, bool on, double timeout, const plan::SourceLoc& loc) {
  IoPort& io = io_;
  if (io.count() > 0 && (n < 1 || n > io.count()))
    throw RuntimeFault(loc, "input " + std::to_string(n) + " is beyond the driver's inputs 1 to " + std::to_string(io.count()));
  if (!(timeout >= 0 && timeout <= 1e9))
    throw RuntimeFault(loc, "a timeout from 0 to 1e9 seconds, found " + std::to_string(timeout));
  sync(loc);
  if (opt_.assume_inputs) return true;
  if (opt_.realtime && n > 64)
    throw RuntimeFault(loc, "input " + std::to_string(n) + ": real time carries inputs 1 to 64");
  const long until = core_->state().tick + static_cast<long>(std::ceil(timeout / tick_ - 1e-9));
  // Real time: the core's snapshot, waited for cycle by cycle (the clock never waits for this
  // thread). Virtual time: the port itself, and idle time passes in one step up to the next
  // scheduled input change (Core::idle_skip stops there) or the deadline.
  bool came = false;
  auto done = [&](const MotionState& s) {
    const bool value = opt_.realtime ? ((s.inputs >> (n - 1)) & 1u) != 0 : io.input(n);
    came = value == on;
    return came || s.tick >= until;
  };
  wait_until(done, loc, [&] { return until; });
  return came;
}

bool Controller::input(int n, const plan::SourceLoc& loc) {
  if (io_.count() > 0 && (n < 1 || n > io_.count()))
    throw RuntimeFault(loc, "input " + std::to_string(n) + " is beyond the driver's inputs 1 to " + std::to_string(io_.count()));
  sync(loc);
  if (opt_.assume_inputs) return false;
  if (!opt_.realtime) return io_.input(n);
  if (n > 64) throw RuntimeFault(loc, "input " + std::to_string(n) + ": real time carries inputs 1 to 64");
  return ((core_->state().inputs >> (n - 1)) & 1u) != 0;
}

bool Controller::output(int n, const plan::SourceLoc& loc) const {
  if (io_.count() > 0 && (n < 1 || n > io_.count()))
    throw RuntimeFault(loc, "output " + std::to_string(n) + " is beyond the driver's outputs 1 to " + std::to_string(io_.count()));
  if (!opt_.realtime) return io_.output(n);
  if (n > 64) throw RuntimeFault(loc, "output " + std::to_string(n) + ": real time carries outputs 1 to 64");
  // set_output returns once the core has applied it: the snapshot that says so holds it.
  return ((core_->state().outputs >> (n - 1)) & 1u) != 0;
}

Vec Controller::commanded() {
  drain();
  return mirror_->end_q;
}

Vec Controller::here(const plan::SourceLoc& loc) {
  sync(loc);
  drain();
  return mirror_->end_q;
}

// ---- the operator ----
// The operator's requests take no lock (an interface may call them from any thread, an
// on_tick callback included): they are polled at the next trajectory tick.
void Controller::request_stop(StopReason reason, std::string_view message) {
  int none = 0;
  if (ask_state_.compare_exchange_strong(none, 1)) {
    const std::size_t n = std::min(message.size(), sizeof ask_message_ - 8);
    if (n > 0) std::memcpy(ask_message_, message.data(), n);   // (an empty view may have no data)
    ask_message_[n] = '\0';
    ask_state_.store(2, std::memory_order_release);
  }
  int free = 0;
  core_->stop_asked_.compare_exchange_strong(free, static_cast<int>(reason) + 1);
  stopping_ = true;
}

void Controller::pause() { core_->hold_asked_ = 1; }
void Controller::resume() { core_->hold_asked_ = 2; }
bool Controller::paused() const { return core_->state().paused; }

std::optional<StopReport> Controller::finish() {
  core_->finishing_ = true;   // real time: the clock thread ends on the tick that settles the arm
  settle();
  stop_clock();
  drain();
  return stop_report();
}

std::optional<StopReport> Controller::settle() {
  drain();
  if (opt_.realtime) {
    start();
    // First a cycle that began after this call: it has polled every stop asked for before
    // (the operator, a signal, the run's time), so a stop asked and not yet begun has begun.
    MotionState s = core_->state();
    const long from = s.cycles;
    while (s.cycles < from + 2 && clock_.joinable() && !stop_clock_) {
      core_->wait_next(s.cycles);
      s = core_->state();
    }
    auto done = [&] {
      if (s.mode == MotionMode::Dead) return true;
      if (s.accepted < pushed_) return false;
      if (s.stopping) return s.halted;
      return s.mode == MotionMode::Run && s.done_tau >= s.end_tick;
    };
    while (!done() && clock_.joinable() && !stop_clock_) {
      core_->wait_next(s.cycles);
      drain();
      s = core_->state();
    }
  } else {
    core_->poll();
    // A paused run stays paused until the operator resumes it, even at the program's end.
    const MotionState s = core_->state();
    if (s.started || mirror_->end_tick() > 0)
      while (!core_->settled()) core_->cycle();
  }
  drain();
  return stop_report();
}

void Controller::clear_stop() {
  drain();
  const MotionState s = core_->state();
  if (s.mode == MotionMode::Dead) return;
  if (opt_.realtime && clock_.joinable() && !stop_clock_) {
    const long target = s.clears + 1;
    core_->clear_asked_.fetch_add(1, std::memory_order_release);
    MotionState t = core_->state();
    while (t.clears < target) {
      core_->wait_next(t.cycles);
      t = core_->state();
    }
  } else {
    core_->clear();
    core_->publish();
  }
  ask_state_.store(0);
  stopping_ = false;
  drain();
}

// The stop's wording, from what the core recorded (off the clock thread).
StopReport Controller::word_stop() const {
  const Core::StopSlot& slot = core_->stop_;
  StopReport r;
  r.reason = slot.reason;
  r.tick = slot.tick;
  r.rest_tick = slot.rest_tick.load(std::memory_order_relaxed);
  r.controlled = slot.controlled.load(std::memory_order_relaxed);
  r.segment = slot.segment;
  r.moving = slot.moving;
  if (slot.segment > 0) {
    if (const Records::Entry* e = records_->find(slot.segment)) r.loc = e->loc;
    r.loc.line = slot.line;
  } else if (program_loc_.line > 0) {
    // The arm was at rest: the line the program is at (the session tells the controller where
    // a stop found a program busy computing), or else where it last called.
    r.loc = program_loc_;
  } else if (slot.line > 0) {
    r.loc.line = slot.line;
  }
  const int n = slot.events.load(std::memory_order_acquire);
  const Mirror& m = *mirror_;
  for (int i = 0; i < n; ++i) {
    const Core::StopEvent& ev = slot.event[i];
    using K = Core::StopEvent::Kind;
    std::string text;
    switch (ev.kind) {
      case K::Asked:
        if (ask_state_.load(std::memory_order_acquire) == 2) text = ask_message_;
        break;
      case K::Signal:
        text = ev.number == SIGTERM ? "SIGTERM" : ev.number == SIGINT ? "SIGINT" : "signal " + std::to_string(ev.number);
        r.signal = ev.number;
        break;
      case K::StopAfter: {
        std::ostringstream o;
        o << "after " << opt_.stop_after.value_or(0) << " s";
        text = o.str();
        break;
      }
      case K::EmergencyStop: text = "input " + std::to_string(ev.number) + " (emergency stop)"; break;
      case K::Limit:
        text = "the set point of tick " + std::to_string(ev.tick) + " would break a limit: " + m.limits.describe(ev.violation) +
               "; the arm was stopped instead";
        if (!r.violation) r.violation = ev.violation;
        break;
      case K::Tangent:
        text = "no set point along the path keeps the limits at tick " + std::to_string(ev.tick) +
               "; the arm left the path along its tangent to stop";
        r.left_path = true;
        break;
      case K::TangentBlocked:
        text = "the set point of tick " + std::to_string(ev.tick) + " would break a limit: " + m.limits.describe(ev.violation) +
               "; no further set point was sent";
        if (!r.violation) r.violation = ev.violation;
        break;
      case K::Fault: {
        const Core::FaultRecord& f = ev.fault;
        std::optional<DriverFault> d;
        if (f.monitor) {
          Command c;
          c.tick = f.cmd_tick;
          c.q = f.q;
          d = m.monitor.check(c, f.m);
        }
        if (!d) d = DriverFault(f.kind, f.tick, f.axis, f.text);
        std::ostringstream o;
        o << d->what();
        if (std::string(d->what()).find("tick") == std::string::npos) o << " (at tick " << (f.tick >= 0 ? f.tick : f.at) << ")";
        text = o.str();
        if (i == 0) r.fault = *d;
        break;
      }
      case K::Internal:
        text = std::string("internal error in the trajectory task: ") + ev.text;
        break;
    }
    if (i == 0) r.message = text;
    else r.message += (ev.kind == K::TangentBlocked ? "; " : "; then ") + text;
  }
  return r;
}

std::optional<StopReport> Controller::stop_report() const {
  if (!core_->state().stopping) return std::nullopt;
  return word_stop();
}

MotionState Controller::state() const { return core_->state(); }
long Controller::now() const { return core_->state().tick; }
bool Controller::faulted() const { return core_->state().mode == MotionMode::Dead; }

std::vector<SegmentReport> Controller::report() const {
  std::vector<SegmentReport> out;
  out.reserve(records_->ring.size());
  const MotionState s = core_->state();
  const bool over = s.stopping && (s.halted || s.mode == MotionMode::Dead);
  const Core::StopSlot& slot = core_->stop_;
  for (const auto& e : records_->ring) {
    SegmentReport r = e.r;
    if (over) {
      const long stop_tick = static_cast<long>(std::ceil(slot.tau - 1e-9));
      if (slot.segment > 0) {
        r.fate = r.index < slot.segment ? SegmentReport::Fate::Ran
                 : r.index == slot.segment ? SegmentReport::Fate::Stopped
                                           : SegmentReport::Fate::NotRun;
      } else {
        r.fate = r.end_tick <= std::max(stop_tick, 0L) ? SegmentReport::Fate::Ran : SegmentReport::Fate::NotRun;
      }
      if (r.fate == SegmentReport::Fate::Stopped) r.rest_tick = slot.rest_timeline.load(std::memory_order_relaxed);
    } else {
      r.fate = r.end_tick <= s.done_tau ? SegmentReport::Fate::Ran : SegmentReport::Fate::Planned;
    }
    out.push_back(std::move(r));
  }
  return out;
}

ReportTotals Controller::totals() const {
  ReportTotals t;
  t.segments = records_->total;
  t.shown = static_cast<long>(records_->ring.size());
  t.planned_ticks = end_tick();
  return t;
}

long Controller::end_tick() const { return records_->ring.empty() ? 0 : records_->ring.back().r.end_tick; }

Controller::TimingStats Controller::timing() const {
  TimingStats t;
  t.clock_periods = core_->clock_periods_.load();
  t.max_lateness_us = core_->max_lateness_us_.load();
  t.late_periods = core_->late_periods_.load();
  t.realtime_priority = core_->fifo_.load();
  t.missed_blends = missed_blends_;
  t.first_missed_blend = first_missed_blend_;
  return t;
}

Controller::MemoryStats Controller::memory() const {
  MemoryStats m;
  m.segments_in_flight = pushed_ - returned_;
  m.segments_in_flight_peak = in_flight_peak_;
  m.capacity = static_cast<long>(core_->in_.capacity());
  m.report_records = static_cast<long>(records_->ring.size());
  m.report_records_peak = records_->peak;
  return m;
}

// ---- real time ----
void Controller::start() {
  if (!opt_.realtime || clock_started_.exchange(true)) return;
  clock_ = std::thread([this] { clock_thread(); });
}

void Controller::stop_clock() {
  stop_clock_ = true;
  if (!clock_.joinable()) return;
  clock_.join();
  core_->publish();   // the core's thread has ended: its last state, whatever period it ended in
}

void Controller::clock_thread() {
  sched_param sp{};
  sp.sched_priority = sched_get_priority_min(SCHED_FIFO) + 10;
  core_->fifo_ = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  using clk = std::chrono::steady_clock;
  const auto period = std::chrono::duration_cast<clk::duration>(
      std::chrono::duration<double>(robot_.info().timing.clock_ms / 1000.0 / opt_.time_scale));
  const double period_us = std::chrono::duration<double, std::micro>(period).count();
  // Virtual seconds per clock period: T_t over the clock periods of a trajectory cycle.
  const double dt = tick_ / std::max(1, static_cast<int>(std::lround(robot_.info().timing.tick_ms / robot_.info().timing.clock_ms)));
  auto deadline = clk::now();
  while (!stop_clock_.load(std::memory_order_relaxed)) {
    deadline += period;
    std::this_thread::sleep_until(deadline);
    const double late = std::chrono::duration<double, std::micro>(clk::now() - deadline).count();
    core_->clock_periods_.fetch_add(1, std::memory_order_relaxed);
    if (late > core_->max_lateness_us_.load(std::memory_order_relaxed)) core_->max_lateness_us_.store(late, std::memory_order_relaxed);
    if (late > period_us) core_->late_periods_.fetch_add(1, std::memory_order_relaxed);
    // The clock interrupt: count; at T_t/T_c counts, the trajectory task (§6). The driver's
    // servo loop steps every period.
    if (core_->period(dt) && core_->finishing_.load() && core_->settled())
      stop_clock_ = true;   // no set point after the last
  }
  // The clock has ended (stop_clock_ is set): one more publication wakes whoever waits for a
  // next cycle, which will not come; they find stop_clock_ set. Without it a planning thread
  // that read the state just before the settling cycle and checked stop_clock_ just before it
  // was set would wait for ever.
  core_->publish();
}

}  // namespace ups::rt

// The motion core: the trajectory task's state machine over a fixed ring of segments. The
// laws are stated in ups/runtime.hpp above Controller; what it shares with the other threads
// is listed in core.hpp. Nothing here allocates, frees or waits once the core is built: the
// ring and the queues are preallocated, segments go back to the planning thread to be freed,
// and a stop is recorded as typed data that the planning side words.
#include "core.hpp"

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>

#include "track.hpp"

namespace ups::rt {

namespace {
void copy_text(char* to, std::size_t size, const char* from) {
  std::size_t n = from ? std::strlen(from) : 0;
  if (n >= size) n = size - 1;
  if (n) std::memcpy(to, from, n);
  to[n] = '\0';
}
}  // namespace

Controller::Core::Core(const kin::Robot& robot, MotionDriver& motion, IoPort& io, const Options& opt, int capacity,
                       const std::function<void(const Command&, const Vec&)>& on_tick, std::atomic<bool>& stopping)
    : in_(static_cast<std::size_t>(capacity)),
      out_(static_cast<std::size_t>(capacity) + 8),
      acks_(static_cast<std::size_t>(capacity) + 8),
      outputs_(64),
      robot_(robot),
      motion_(motion),
      io_(io),
      dynamics_(opt.dynamics),
      ff_(opt.feedforward),
      realtime_(opt.realtime),
      stop_after_(opt.stop_after),
      operator_stop_(opt.operator_stop),
      on_tick_(on_tick),
      stopping_(stopping),
      tick_(robot.info().timing.tick_ms / 1000.0),
      clocks_per_tick_(std::max(1, static_cast<int>(std::lround(robot.info().timing.tick_ms / robot.info().timing.clock_ms)))),
      limits_(robot),
      ring_(static_cast<std::size_t>(capacity) + 1, nullptr),
      end_q_(robot.home()) {
  const int n = robot.num_actuators();
  for (const auto& a : robot.info().actuators) following_.push_back(a.following_error);
  last_ = Command{0, robot.home(), Vec::Zero(n), Vec::Zero(n), Vec::Zero(n)};
  end_c_ = plan::carriage_home(robot);
  last_.carriage = end_c_;
  pending_ = last_;
  measured_ = robot.home();
  probe_ = plan::Limits::Probe::after(Vec::Zero(n));   // at rest before the first set point
  probe_.carriage = end_c_;                              // the workspace in the world frame
  probe_.has_carriage = true;                            // the carriage at rest at its home
  probe_.carriage_prev = end_c_;
  stop_.rest_q = robot.home();
  stop_.rest_c = end_c_;
  carriage_axis_ = motion.carries_carriage();
  if (const auto& spec = robot.info().carriage) {
    carriage_weight_ = spec->mass;                       // lb of mass weigh as many lbf
    carriage_mass_ = spec->mass / kin::kGravityInches;
  }
  for (auto& e : stop_.event) {
    e.fault.q = Vec::Zero(n);
    e.fault.m = Vec::Zero(n);
  }
  publish();
}

// Whatever is left when the controller goes (the clock has stopped): freed here, on the
// thread that destroys the controller.
Controller::Core::~Core() {
  for (std::size_t i = 0; i < count_; ++i) delete &seg(i);
  Proposal p;
  while (in_.pop(p)) delete p.seg;
  plan::Segment* s = nullptr;
  while (out_.pop(s)) delete s;
}

void Controller::Core::wait_next(long seen) {
  waiters_.fetch_add(1);
  while (cycles_.load() == seen) cycles_.wait(seen);
  waiters_.fetch_sub(1);
}

long Controller::Core::end_tick() const { return std::max(rest_tick_, count_ ? seg(count_ - 1).end_tick() : 0L); }

void Controller::Core::sample(double tau, Command& c) const {
  if (!std::isfinite(tau)) throw std::invalid_argument("the timeline time is not finite");
  detail::sample_segments(count_, [this](std::size_t i) -> const plan::Segment& { return seg(i); }, end_q_, end_c_, tick_, tau,
                          c);
}

bool Controller::Core::at_rest() const {
  return mode_ == MotionMode::Halted || mode_ == MotionMode::Hold ||
         (have_last_ && tau_ >= end_tick() && last_.qd.isZero(0) && last_.carriage_v == 0);
}

void Controller::Core::loc_now(int& segment, int& line) const {
  const double t = std::max(tau_, 0.0);
  for (std::size_t i = 0; i < count_; ++i) {
    const plan::Segment& s = seg(i);
    const long end = s.blend_out.ticks > 0 ? s.blend_out.start_tick + s.blend_out.ticks : s.end_tick();
    if (t >= s.start_tick && t < end) {
      segment = s.index;
      line = s.loc.line;
      return;
    }
  }
  segment = 0;
  line = program_line_.load(std::memory_order_relaxed);
}

void Controller::Core::give_back(plan::Segment* s) {
  if (!out_.push(s)) internal_errors_.fetch_add(1);   // cannot happen: the ring holds every segment in flight
}

// Forget segments that end before tick k (they can no longer affect sampling): the last one
// stays (it defines the rest position), as plan::Timeline::retire_before.
void Controller::Core::retire_before(long k) {
  while (count_ > 1) {
    const plan::Segment& s = seg(0);
    const long done = s.blend_out.ticks > 0 ? s.blend_out.start_tick + s.blend_out.ticks : s.end_tick();
    if (done >= k) break;
    plan::Segment* p = ring_[head_];
    ring_[head_] = nullptr;
    head_ = (head_ + 1) % ring_.size();
    --count_;
    give_back(p);
  }
}

// Take what the planning side queued. A segment is put on the timeline as proposed when the
// timeline is still what the planning side fitted it to; a blend whose start has passed (or
// was fitted to a predecessor that did not start as proposed) is dropped, and the segment
// starts from rest, when the timeline is at rest at its start: it was checked from rest when
// it was planned. After a stop, what comes is dropped.
void Controller::Core::accept() {
  const long asked = clear_asked_.load(std::memory_order_acquire);
  if (asked > clear_done_) {
    clear_done_ = asked;
    clear();
  }
  OutputRequest o;
  while (outputs_.pop(o)) {
    io_.set_output(o.n, o.on);
    ++outputs_applied_;
  }
  Proposal p;
  while (count_ < ring_.size() && in_.pop(p)) {
    plan::Segment* s = p.seg;
    Ack ack;
    ack.index = s->index;
    ++accepted_;
    if (has_stop_ || mode_ == MotionMode::Dead || s->q0.size() != end_q_.size() || s->q0 != end_q_) {
      ack.dropped = true;
      if (!acks_.push(ack)) internal_errors_.fetch_add(1);
      give_back(s);
      continue;
    }
    const long now_tick = std::max(have_last_ ? static_cast<long>(std::ceil(tau_ - 1e-9)) : 0L, 0L);
    bool blended = false;
    if (s->blended_in && count_ > 0) {
      plan::Segment& prev = seg(count_ - 1);
      if (prev.index == p.prev_index && prev.start_tick == p.prev_start && prev.blended_in == p.prev_blended_in &&
          prev.blend_out.ticks == 0 && now_tick <= p.prev_blend.start_tick) {
        prev.blend_out = p.prev_blend;
        blended = true;
      }
    }
    if (!blended) {
      s->blended_in = false;
      s->blend_in_at = 0;
      s->blend_out = plan::BlendPiece{};
      s->start_tick = std::max({s->start_tick, now_tick, end_tick()});
    }
    ring_[(head_ + count_) % ring_.size()] = s;
    ++count_;
    end_q_ = s->q1;
    end_c_ = s->c1;
    ack.start_tick = s->start_tick;
    ack.blended_in = s->blended_in;
    if (!acks_.push(ack)) internal_errors_.fetch_add(1);
  }
}

// How far the rate ρ may move in one tick: as far as every actuator's deceleration (down) or
// acceleration (up) limit allows, less the part the path's own acceleration Q̈·ρ² takes.
double Controller::Core::ramp_step(double rho, const Command& at, bool down) const {
  const auto& acts = robot_.info().actuators;
  const Vec &qd = at.qd, &qdd = at.qdd;
  double step = down ? rho : 1 - rho;
  for (int i = 0; i < qd.size(); ++i) {
    const double v = std::abs(qd[i]);
    if (v < 1e-12) continue;
    const double lim = 0.98 * (down ? acts[i].dmax : acts[i].amax) - std::abs(qdd[i]) * rho * rho;
    step = std::min(step, std::max(0.0, lim) * tick_ / v);
  }
  // The carriage is one more axis of the ramp (its own dmax and amax): a stop in the middle of
  // a carriage move, the arm at rest, slows the carriage down within its deceleration limit.
  if (const auto& spec = robot_.info().carriage; spec && std::abs(at.carriage_v) >= 1e-12) {
    const double lim = 0.98 * (down ? spec->dmax : spec->amax) - std::abs(at.carriage_a) * rho * rho;
    step = std::min(step, std::max(0.0, lim) * tick_ / std::abs(at.carriage_v));
  }
  return step;
}

// Every set point the core makes: the carriage's (its travel, speed, acceleration, steps), then
// the arm's with its TCP in the world at the carriage's position; the first violation.
std::optional<plan::Violation> Controller::Core::check(const Command& c, plan::Limits::Probe& p) const {
  const auto vc = limits_.check_carriage(c.carriage, c.carriage_v, c.carriage_a, p);
  const auto va = limits_.check(c.q, c.qd, c.qdd, p);
  return vc ? vc : va;
}

// The set point at timeline time τ' = τ + (ρ + ρ')/2 with rate ρ' (see ups/runtime.hpp).
void Controller::Core::scaled_at(double rho, double tau, Command& c) const {
  Command at;
  sample(tau, at);
  c.q = at.q;
  c.segment = at.segment;
  c.blending = at.blending;
  c.qd = at.qd * rho;
  c.qdd = at.qdd * (rho * rho) + at.qd * ((rho - rho_) / tick_);
  c.carriage = at.carriage;
  c.carriage_v = at.carriage_v * rho;
  c.carriage_a = at.carriage_a * (rho * rho) + at.carriage_v * ((rho - rho_) / tick_);
}

// The trim's plan from (τ, ρ): one tick to ρ_a, then kTrimTicks ticks of a linear ramp to 1,
// landing on the whole tick N: (ρ + ρ_a)/2 + K·(ρ_a + 1)/2 = N − τ. N is the whole tick that
// makes ρ_a nearest ρ; the plan is taken only when |ρ_a − ρ| ≤ (1 − ρ)/(K + 1), which some tick
// within 1/(1 − ρ) of holding the rate always gives (each tick at ρ moves the offset by
// 2(1 − ρ)/(K + 1), modulo the spacing 2/(K + 1) of the N).
namespace {
constexpr double kTrimRate = 0.9;   // Resume ramps up to this rate, then Trim
constexpr int kTrimTicks = 64;      // the trim's final ramp to the rate 1, in ticks
}  // namespace

bool Controller::Core::trim_plan(double& rho_a, long& target) const {
  constexpr int K = kTrimTicks;
  const double r = rho_;
  const double n_real = tau_ + (r * (K + 2) + K) / 2;
  const double n = std::round(n_real);
  rho_a = (2 * (n - tau_) - r - K) / (K + 1);
  target = static_cast<long>(n);
  return rho_a > 0 && rho_a < 1 && std::abs(rho_a - r) <= (1 - r) / (K + 1);
}

double Controller::Core::carriage_boundary(double from, double to) const {
  double first = -1;
  for (std::size_t i = 0; i < count_; ++i) {
    const plan::Segment& s = seg(i);
    if (s.kind != plan::MotionKind::Carriage) continue;
    for (const long t : {s.start_tick, s.end_tick()}) {
      const double b = static_cast<double>(t);
      if (b > from + 1e-9 && b < to - 1e-9 && (first < 0 || b < first)) first = b;
    }
  }
  return first;
}

// Ramp (stop, feed hold), Resume (up to kTrimRate) and Trim (back onto the planned ticks):
// the rate ρ' this tick, the preferred one first, then gentler ones, then the rate held; the
// first whose set point passes every limit is taken. False: none does.
bool Controller::Core::scaled_setpoint(Command& c) {
  using M = MotionMode;
  const int n = robot_.num_actuators();
  if (mode_ == M::Resume && rho_ >= kTrimRate) mode_ = M::Trim;
  Command here;
  sample(tau_, here);
  double candidates[24];
  int count = 0;
  long target = -1;
  double trim_first = 0;
  if (mode_ == M::Ramp || mode_ == M::Resume || (mode_ == M::Trim && trim_left_ == 0 && rho_ > kTrimRate)) {
    const bool down = mode_ != M::Resume;
    double step = ramp_step(rho_, here, down);
    const double floor_rate = mode_ == M::Trim ? kTrimRate : 0.0;
    for (int k = 0; k <= 12; ++k, step /= 2)
      candidates[count++] = down ? std::max(floor_rate, rho_ - step) : std::min(kTrimRate, rho_ + step);
  } else if (mode_ == M::Trim) {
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
    const bool planned = mode_ == M::Trim && trim_left_ > 0 && k == 0;
    const bool lands = planned && trim_left_ == 1;
    if (lands && std::abs(tau - static_cast<double>(trim_target_)) <= 1e-7) tau = static_cast<double>(trim_target_);
    // A step across the start or the end of a carriage move would finish one motion and begin
    // the other in the same tick (the planned ticks never do: they meet at a whole tick, both
    // at rest). Land on that tick at rest instead, when its limits allow; then the planned
    // ticks go on from there (or, stopping, the arm is at rest).
    if (const double b = carriage_boundary(tau_, tau); b >= 0) {
      scaled_at(rho, b, c);
      c.qd = Vec::Zero(n);
      c.qdd = Vec::Zero(n);
      c.carriage_v = c.carriage_a = 0;
      plan::Limits::Probe p = probe_;
      if (!check(c, p)) {
        probe_ = p;
        tau_ = b;
        trim_left_ = 0;
        if (mode_ == M::Ramp) {
          rho_ = 0;
          if (has_stop_) halt_due_ = true;
          else mode_ = M::Hold;
        } else {
          rho_ = 1;
          mode_ = M::Run;
        }
        return true;
      }
    }
    scaled_at(rho, tau, c);
    if (mode_ == M::Ramp && rho == 0) {   // exactly at rest on the path
      c.qd = Vec::Zero(n);
      c.carriage_v = 0;
    }
    plan::Limits::Probe p = probe_;
    if (check(c, p)) continue;
    probe_ = p;
    tau_ = tau;
    rho_ = rho;
    if (mode_ == M::Trim) {
      if (planned) --trim_left_;
      else trim_left_ = 0;   // the plan did not hold (or none yet): plan again from here
      if (lands) mode_ = M::Run;   // on the planned ticks again (or, off by round-off beyond 1e-7, checked as before)
    }
    if (mode_ == M::Ramp && rho == 0) {
      if (has_stop_) halt_due_ = true;   // halt() at the end of this cycle, once the set point is sent
      else mode_ = M::Hold;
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
// uncontrolled, the driver holding the last set point. An internal error coasts the same way
// (it needs nothing of the timeline).
void Controller::Core::coast(Command& c, bool begin) {
  const int n = robot_.num_actuators();
  const auto& acts = robot_.info().actuators;
  if (begin) {
    StopEvent ev;
    ev.kind = StopEvent::Kind::Tangent;
    ev.tick = now_;
    if (!has_stop_) begin_stop(StopReason::Fault, ev);
    else append(ev);
    trim_left_ = 0;
    if (halted_) {   // already at rest: nothing to leave
      c.q = last_.q;
      c.qd = Vec::Zero(n);
      c.qdd = Vec::Zero(n);
      c.carriage = last_.carriage;
      c.carriage_v = c.carriage_a = 0;
      return;
    }
    mode_ = MotionMode::Coast;
  }
  const Vec& v0 = last_.qd;
  const double cv0 = last_.carriage_v;
  double ts = 0;
  for (int i = 0; i < n; ++i) ts = std::max(ts, std::abs(v0[i]) / acts[i].dmax);
  if (const auto& spec = robot_.info().carriage) ts = std::max(ts, std::abs(cv0) / spec->dmax);   // the carriage too
  c.qdd = ts <= tick_ ? Vec(-v0 / tick_) : Vec(-v0 / ts);
  c.qd = ts <= tick_ ? Vec(Vec::Zero(n)) : Vec(v0 + c.qdd * tick_);
  c.q = last_.q + (v0 + c.qd) * (tick_ / 2);
  c.carriage_a = ts <= tick_ ? -cv0 / tick_ : -cv0 / ts;
  c.carriage_v = ts <= tick_ ? 0.0 : cv0 + c.carriage_a * tick_;
  c.carriage = last_.carriage + (cv0 + c.carriage_v) * (tick_ / 2);
  c.segment = last_.segment;
  c.blending = false;
  plan::Limits::Probe p = probe_;
  if (const auto v = check(c, p)) {
    StopEvent ev;
    ev.kind = StopEvent::Kind::TangentBlocked;
    ev.tick = now_;
    ev.violation = *v;
    append(ev);
    stop_.controlled.store(false, std::memory_order_relaxed);
    stop_.rest_tick.store(now_, std::memory_order_relaxed);
    mode_ = MotionMode::Dead;
    return;
  }
  probe_ = p;
  if (c.qd.isZero(0) && c.carriage_v == 0) halt_due_ = true;
}

// The feedforward of a set point (Cheng §5, Eqs. 47–48): the rigid-body model's with the
// payload of the segment it comes from (a package stays declared after its segment, at rest,
// until another segment says otherwise), or the decoupled model's. A walk of the ring and
// fixed-size arithmetic: nothing allocates.
void Controller::Core::add_feedforward(Command& c) {
  // The carriage's drive lifts its mass (the carriage and the arm): f = m·(c̈ + g) — when a
  // feedforward is sent at all.
  const bool any = ff_ ? ff_->mode() != FeedforwardMode::Off : !dynamics_.empty();
  c.carriage_ff = any ? carriage_weight_ + carriage_mass_ * c.carriage_a : 0.0;
  if (!ff_) {
    c.feedforward = feedforward(dynamics_, c.qd, c.qdd);
    return;
  }
  if (c.segment > 0)
    for (std::size_t i = 0; i < count_; ++i)
      if (seg(i).index == c.segment) {
        payload_ = seg(i).payload;
        break;
      }
  ff_->compute(c.q, c.qd, c.qdd, payload_, c.feedforward);
}

// Which set points the core trusts (docs/planner.md, "What planning proves"): those of the
// planned ticks — the timeline at a whole tick, inside a segment that plan() proved
// (Segment::proven: every tick 0..N against the programmed limits, which are within the
// absolute ones) or a transition that Timeline::attach checked against the absolute limits.
// At rest (segment 0) and at any fractional time (ramps, trims, a resume that landed off a
// tick) the set point is the core's own and is checked whole.
bool Controller::Core::planned_tick(double tau, const Command& c) const {
  if (!(tau == std::floor(tau))) return false;
  if (c.blending) return true;
  if (c.segment <= 0) return false;
  for (std::size_t i = 0; i < count_; ++i)
    if (seg(i).index == c.segment) return seg(i).proven;
  return false;
}

// The always-on guard of a trusted set point: the absolute travel, exactly, and the absolute
// speed, to the relative tolerance of Limits (a few nanoseconds; no kinematics).
std::optional<plan::Violation> Controller::Core::guard(const Command& c) const {
  if (auto v = limits_.check_position(c.q)) return v;
  const Vec& vmax = limits_.vmax();
  for (int i = 0; i < c.qd.size(); ++i)
    if (!(std::abs(c.qd[i]) <= vmax[i] * (1 + plan::Limits::kRelativeTolerance))) {
      plan::Violation v;
      v.kind = plan::Violation::Kind::Velocity;
      v.axis = i;
      v.value = std::abs(c.qd[i]);
      v.limit = vmax[i];
      return v;
    }
  return std::nullopt;
}

// After trusted set points the walk's joints and TCP are those of an older one (a trusted
// tick leaves them unset): take them from the last set point sent, so the direct map is
// seeded and the obstacle chord drawn from where the arm is. No allocation (Limits::check).
void Controller::Core::refresh_probe() {
  if (probe_.seeded || !have_last_ || last_.q.size() != robot_.num_actuators()) return;
  plan::Limits::Probe p;
  p.carriage = probe_.carriage;
  const Vec zero = Vec::Zero(last_.q.size());
  limits_.check(last_.q, zero, zero, p);
  probe_.phi = p.phi;
  probe_.seeded = p.seeded;
  probe_.tcp = p.tcp;
  probe_.has_tcp = p.has_tcp;
}

// The set point of the next tick, by mode. Every one is checked with plan::Limits (the
// absolute limits) against the set points sent before it, so nothing outside a limit is
// ever sent: the planned ones were checked when planned, and pass again; one that does not
// (it would take a sample of the timeline between ticks, after a feed hold, beyond what
// the ticks showed) turns the motion into a controlled stop from the last good set point.
Command Controller::Core::next_setpoint() {
  using M = MotionMode;
  const int n = robot_.num_actuators();
  Command c;
  c.tick = now_;
  // Resumed, and at rest beyond the timeline's end: nothing moves, so the run goes on as
  // planned from the next whole tick.
  if ((mode_ == M::Resume || mode_ == M::Trim) && tau_ >= static_cast<double>(end_tick()) && last_.qd.isZero(0) &&
      last_.carriage_v == 0) {
    tau_ = std::ceil(tau_ - 1e-9);
    rho_ = 1;
    trim_left_ = 0;
    mode_ = M::Run;
  }
  if (mode_ == M::Run) {
    sample(tau_ + 1, c);
    // Trusted: a planned tick of a proven segment (or a checked blend) right after another
    // planned one. The first planned tick after a set point the core made itself (a trim's
    // last, a resume's) is checked whole, its steps from that set point too.
    const bool planned = planned_tick(tau_ + 1, c);
    const bool trusted = planned && prev_planned_;
    if (!trusted) refresh_probe();
    plan::Limits::Probe p = probe_;
    std::optional<plan::Violation> v;
    if (trusted) {   // proven when planned: the cheap guard (and the carriage's own check), and the walk's velocity and position go on
      v = limits_.check_carriage(c.carriage, c.carriage_v, c.carriage_a, p);
      if (!v) v = guard(c);
      p.has_prev = p.has_q = true;
      p.qd_prev = c.qd;
      p.q_prev = c.q;
      p.seeded = p.has_tcp = false;   // joints and TCP: refreshed before the next whole check
      ++p.count;
    } else {
      v = check(c, p);
    }
    if (v) {
      StopEvent ev;
      ev.kind = StopEvent::Kind::Limit;
      ev.tick = now_;
      ev.violation = *v;
      begin_stop(StopReason::Fault, ev);
    } else {
      tau_ += 1;
      probe_ = p;
      prev_planned_ = planned;
      add_feedforward(c);
      return c;
    }
  }
  prev_planned_ = false;
  refresh_probe();   // the set points below are the core's own: checked whole
  switch (mode_) {
    case M::Run: break;   // not reached: a Run tick returned above or became a Ramp
    case M::Ramp:
    case M::Resume:
    case M::Trim:
      if (!scaled_setpoint(c)) coast(c, true);
      break;
    case M::Coast:
      coast(c, false);
      break;
    case M::Hold:
      sample(tau_, c);
      c.qd = Vec::Zero(n);
      c.qdd = Vec::Zero(n);
      c.carriage_v = c.carriage_a = 0;
      check(c, probe_);
      break;
    case M::Halted:
    case M::Dead:
      c.q = last_.q;
      c.qd = Vec::Zero(n);
      c.qdd = Vec::Zero(n);
      c.carriage = last_.carriage;
      c.carriage_v = c.carriage_a = 0;
      check(c, probe_);
      break;
  }
  add_feedforward(c);
  return c;
}

void Controller::Core::poll() {
  poll_stop_sources();
  publish();
}

void Controller::Core::poll_stop_sources() {
  using M = MotionMode;
  // Feed hold first: a pause asked in the same tick as a stop is overtaken by the stop.
  switch (hold_asked_.exchange(0)) {
    case 1:
      if (!has_stop_ && (mode_ == M::Run || mode_ == M::Resume || mode_ == M::Trim)) {
        if (mode_ == M::Run) rho_ = 1;
        trim_left_ = 0;
        // Nothing sent yet: the arm is at rest where it stands.
        mode_ = !have_last_ || at_rest() ? M::Hold : M::Ramp;
      }
      break;
    case 2:
      if (!has_stop_ && (mode_ == M::Hold || mode_ == M::Ramp)) mode_ = rho_ >= 1 ? M::Run : M::Resume;
      break;
    default: break;
  }
  if (has_stop_ || mode_ == M::Dead) return;
  StopEvent ev;
  ev.tick = now_;
  if (const int r = stop_asked_.load(); r != 0) {
    ev.kind = StopEvent::Kind::Asked;
    begin_stop(static_cast<StopReason>(r - 1), ev);
    return;
  }
  if (operator_stop_) {
    const int sig = operator_stop_->load(std::memory_order_relaxed);
    if (sig != 0) {
      ev.kind = StopEvent::Kind::Signal;
      ev.number = sig;
      begin_stop(sig == SIGTERM ? StopReason::Terminate : StopReason::Operator, ev);
      return;
    }
  }
  if (stop_after_ && now_ * tick_ >= *stop_after_ - 1e-9) {
    ev.kind = StopEvent::Kind::StopAfter;
    begin_stop(StopReason::StopAfter, ev);
    return;
  }
  const auto& safety = robot_.info().safety;
  if (safety.estop_input > 0 && io_.input(safety.estop_input) == safety.estop_active) {
    ev.kind = StopEvent::Kind::EmergencyStop;
    ev.number = safety.estop_input;
    begin_stop(StopReason::EmergencyStop, ev);
  }
}

void Controller::Core::append(const StopEvent& ev) {
  const int k = stop_.events.load(std::memory_order_relaxed);
  if (k >= kMaxEvents) return;
  stop_.event[k] = ev;
  stop_.events.store(k + 1, std::memory_order_release);
}

void Controller::Core::begin_stop(StopReason reason, const StopEvent& ev) {
  if (has_stop_) return;
  stop_.reason = reason;
  stop_.tick = now_;
  stop_.tau = tau_;
  loc_now(stop_.segment, stop_.line);
  stop_.moving = have_last_ && !at_rest() && mode_ != MotionMode::Dead;
  stop_.rest_tick.store(now_, std::memory_order_relaxed);
  stop_.controlled.store(true, std::memory_order_relaxed);
  stop_.event[0] = ev;
  stop_.events.store(1, std::memory_order_release);
  has_stop_ = true;
  stopping_ = true;
  if (mode_ == MotionMode::Dead) return;
  if (!have_last_ || at_rest()) {
    halt();
    return;
  }
  halt_due_ = false;
  if (mode_ == MotionMode::Run) rho_ = 1;
  trim_left_ = 0;
  if (mode_ != MotionMode::Coast) mode_ = MotionMode::Ramp;
}

// The stop is complete: the arm rests where it is; what was queued is dropped (given back to
// the planning thread), and the timeline goes on from the rest position (its time and its
// segment numbers go on).
void Controller::Core::halt() {
  const int n = robot_.num_actuators();
  for (std::size_t i = 0; i < count_; ++i) {
    const std::size_t k = (head_ + i) % ring_.size();
    give_back(ring_[k]);
    ring_[k] = nullptr;
  }
  head_ = 0;
  count_ = 0;
  end_q_ = last_.q;
  end_c_ = last_.carriage;
  rest_tick_ = static_cast<long>(std::ceil(tau_ - 1e-9));
  rho_ = 1;
  last_.qd = Vec::Zero(n);
  last_.qdd = Vec::Zero(n);
  last_.carriage_v = last_.carriage_a = 0;
  halt_due_ = false;
  halted_ = true;
  if (mode_ != MotionMode::Dead) mode_ = MotionMode::Halted;
  if (has_stop_) {
    stop_.rest_tick.store(have_last_ ? last_.tick : now_, std::memory_order_relaxed);
    stop_.rest_timeline.store(rest_tick_, std::memory_order_relaxed);
    stop_.rest_q = last_.q;
    stop_.rest_c = last_.carriage;
  }
  ++halts_;
}

void Controller::Core::on_fault(const FaultRecord& f, bool controllable) {
  StopEvent ev;
  ev.kind = StopEvent::Kind::Fault;
  ev.tick = now_;
  ev.fault = f;
  if (controllable && mode_ != MotionMode::Dead) {
    if (!has_stop_) begin_stop(StopReason::Fault, ev);
    else if (stop_.reason != StopReason::Fault) append(ev);
    return;
  }
  // Nothing more can be sent: the hardware's own brakes hold the arm.
  if (!has_stop_) {
    stop_.reason = StopReason::Fault;
    stop_.tick = now_;
    stop_.tau = tau_;
    loc_now(stop_.segment, stop_.line);
    stop_.moving = have_last_ && !at_rest();
    stop_.event[0] = ev;
    stop_.events.store(1, std::memory_order_release);
    has_stop_ = true;
  } else {
    append(ev);
  }
  stop_.controlled.store(false, std::memory_order_relaxed);
  stop_.rest_tick.store(now_, std::memory_order_relaxed);
  stopping_ = true;
  mode_ = MotionMode::Dead;
}

void Controller::Core::on_driver_fault(const DriverFault& f) {
  FaultRecord r;
  r.kind = f.kind;
  r.tick = f.tick;
  r.at = now_;
  r.axis = f.axis;
  copy_text(r.text, sizeof r.text, f.what());
  on_fault(r, f.controlled_stop_possible());
}

// An exception of another type in the trajectory task: an internal error. The arm stops along
// the tangent of its last set point (coast: it needs nothing of the timeline) as long as the
// driver takes set points; a second one while it does ends the motion with no set point more.
void Controller::Core::on_internal(const char* what) {
  internal_errors_.fetch_add(1, std::memory_order_relaxed);
  StopEvent ev;
  ev.kind = StopEvent::Kind::Internal;
  ev.tick = now_;
  copy_text(ev.text, sizeof ev.text, what);
  const bool again = has_stop_ && (mode_ == MotionMode::Coast);
  if (!has_stop_) begin_stop(StopReason::Internal, ev);
  else append(ev);
  if (mode_ == MotionMode::Dead || halted_) return;
  if (again) {
    stop_.controlled.store(false, std::memory_order_relaxed);
    stop_.rest_tick.store(now_, std::memory_order_relaxed);
    mode_ = MotionMode::Dead;
    return;
  }
  trim_left_ = 0;
  mode_ = MotionMode::Coast;
}

// The following-error law of FollowingErrorMonitor (ups/drivers.hpp), typed: the monitor's own
// message is made from the recorded set point and measurement off the clock thread.
bool Controller::Core::check_following(const Vec& m) {
  const std::size_t n = std::min<std::size_t>(following_.size(), static_cast<std::size_t>(pending_.q.size()));
  int axis = -2;
  if (static_cast<std::size_t>(m.size()) < n) {
    axis = -1;
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      const double q = pending_.q[static_cast<int>(i)], v = m[static_cast<int>(i)];
      if (std::isfinite(v) && std::abs(q - v) <= following_[i]) continue;
      axis = static_cast<int>(i);
      break;
    }
  }
  if (axis == -2 && carriage_axis_) {   // the carriage, by the same law with its own limit
    const auto& spec = robot_.info().carriage;
    const double limit = spec ? spec->following_error : 0.0;
    const double c = pending_.carriage, mc = pending_.carriage_measured;
    if (!(std::isfinite(mc) && std::abs(c - mc) <= limit)) {
      FaultRecord r;
      r.kind = DriverFault::Kind::FollowingError;
      r.tick = pending_.tick;
      r.at = now_;
      r.axis = robot_.num_actuators();   // the carriage: the axis after the actuators
      std::snprintf(r.text, sizeof r.text,
                    "following error: the carriage measured at %.4f in, %.4f in from its command %.4f in, beyond its "
                    "following_error of %.4f in (tick %ld)",
                    mc, std::abs(c - mc), c, limit, pending_.tick);
      on_fault(r, true);
      return true;
    }
  }
  if (axis == -2) return false;
  FaultRecord r;
  r.kind = axis < 0 ? DriverFault::Kind::Implausible : DriverFault::Kind::FollowingError;
  r.tick = pending_.tick;
  r.at = now_;
  r.axis = axis;
  r.monitor = true;
  r.cmd_tick = pending_.tick;
  r.q = pending_.q;
  r.m = m;
  on_fault(r, true);
  return true;
}

// The trajectory task, in two halves around the clock periods of one trajectory cycle: at its
// start, send the set point; at its end, check and report it with where the driver got to.
void Controller::Core::tick_send() {
  sent_probe_ = probe_;
  accept();
  if (mode_ == MotionMode::Dead) return;
  poll_stop_sources();
  if (mode_ == MotionMode::Dead) return;
  try {
    if (!started_) {
      started_ = true;
      motion_.start_carriage(last_.carriage);
      motion_.start(last_.q);
    }
    pending_ = next_setpoint();
    if (mode_ == MotionMode::Dead) return;   // nothing within the limits could be sent
    pending_tau_ = tau_;
    motion_.send(pending_);
  } catch (const DriverFault& f) {
    on_driver_fault(f);
  }
}

void Controller::Core::tick_finish() {
  if (mode_ == MotionMode::Dead) return;
  measured_ = motion_.measured();
  pending_.carriage_measured = carriage_axis_ ? motion_.measured_carriage() : pending_.carriage;
  if (auto f = motion_.fault()) {
    on_driver_fault(*f);
  } else {
    check_following(measured_);
  }
  last_ = pending_;
  have_last_ = true;
  done_tau_ = pending_tau_;
  if (on_tick_) {
    try {
      on_tick_(pending_, measured_);
    } catch (const std::exception& e) {
      on_internal(e.what());
    } catch (...) {
      on_internal("an exception of unknown type");
    }
  }
  ++now_;
  if (halt_due_ && mode_ != MotionMode::Dead) halt();
  if (mode_ != MotionMode::Halted && mode_ != MotionMode::Dead) retire_before(static_cast<long>(std::floor(tau_)) - 1);
}

// The cycle's send, with whatever goes wrong in it caught: an internal error still sends a
// set point this cycle, the first of the tangent stop, unless that fails too.
void Controller::Core::send_guarded() {
  try {
    tick_send();
    return;
  } catch (const std::exception& e) {
    on_internal(e.what());
  } catch (...) {
    on_internal("an exception of unknown type");
  }
  if (mode_ == MotionMode::Dead) return;
  probe_ = sent_probe_;   // the checks go on from the last set point sent
  try {
    pending_ = next_setpoint();
    if (mode_ == MotionMode::Dead) return;
    pending_tau_ = tau_;
    motion_.send(pending_);
  } catch (const DriverFault& f) {
    on_driver_fault(f);
  } catch (const std::exception& e) {
    on_internal(e.what());
  } catch (...) {
    on_internal("an exception of unknown type");
  }
}

void Controller::Core::clock_guarded(double dt) {
  try {
    if (mode_ != MotionMode::Dead) {
      motion_.clock(dt);
      io_.advance(dt);
    }
  } catch (const DriverFault& f) {
    on_driver_fault(f);
  } catch (const std::exception& e) {
    on_internal(e.what());
  } catch (...) {
    on_internal("an exception of unknown type");
  }
}

void Controller::Core::finish_guarded() {
  try {
    tick_finish();
  } catch (const DriverFault& f) {
    on_driver_fault(f);
  } catch (const std::exception& e) {
    on_internal(e.what());
  } catch (...) {
    on_internal("an exception of unknown type");
  }
}

void Controller::Core::cycle() {
  send_guarded();
  const double dt = tick_ / clocks_per_tick_;
  if (mode_ != MotionMode::Dead)
    for (int i = 0; i < clocks_per_tick_; ++i) clock_guarded(dt);
  finish_guarded();
  publish();
}

bool Controller::Core::period(double dt) {
  if (count_in_cycle_ == 0) send_guarded();
  clock_guarded(dt);
  if (++count_in_cycle_ < clocks_per_tick_) return false;
  count_in_cycle_ = 0;
  finish_guarded();
  publish();
  return true;
}

// Virtual time: let idle time pass in one step, up to (not including) `until` (a trajectory
// tick) or the next tick at which something may change. True when it skipped anything.
bool Controller::Core::idle_skip(long until) {
  using M = MotionMode;
  if (realtime_ || !have_last_ || has_stop_ || stop_asked_ || hold_asked_ || io_.external()) return false;
  if (mode_ != M::Run && mode_ != M::Halted) return false;
  if (!at_rest() || !motion_.settled()) return false;
  if (operator_stop_ && operator_stop_->load(std::memory_order_relaxed) != 0) return false;
  long target = until;
  if (auto t = io_.next_event()) target = std::min(target, static_cast<long>(std::floor(*t / tick_)));
  if (stop_after_) target = std::min(target, static_cast<long>(std::floor(*stop_after_ / tick_)));
  const long n = target - now_ - 1;   // the last tick before the target runs as usual
  if (n < 2) return false;
  motion_.skip(n);
  io_.advance(n * tick_);
  now_ += n;
  if (mode_ == M::Run) tau_ = pending_tau_ = done_tau_ = tau_ + n;
  last_.tick = now_ - 1;
  publish();
  return true;
}

void Controller::Core::clear() {
  if (mode_ == MotionMode::Dead) return;
  has_stop_ = false;
  stop_.events.store(0, std::memory_order_relaxed);
  stop_asked_ = 0;
  halted_ = false;
  if (mode_ == MotionMode::Halted) mode_ = MotionMode::Run;
  ++clears_;
}

bool Controller::Core::settled() const {
  if (mode_ == MotionMode::Dead) return true;
  if (accepted_ < pushed_.load(std::memory_order_acquire)) return false;
  if (has_stop_) return halted_;
  return mode_ == MotionMode::Run && done_tau_ >= end_tick();
}

void Controller::Core::publish() {
  MotionState s;
  s.tick = now_;
  s.tau = tau_;
  s.done_tau = done_tau_;
  s.end_tick = end_tick();
  s.mode = mode_;
  s.started = started_;
  s.stopping = has_stop_;
  s.halted = halted_;
  s.paused = (mode_ == MotionMode::Hold || mode_ == MotionMode::Ramp) && !has_stop_;
  s.segment = last_.segment;
  {
    int segment = 0, line = 0;
    loc_now(segment, line);
    s.line = line;
  }
  s.accepted = accepted_;
  s.halts = halts_;
  s.cycles = ++cycles_published_;
  s.have_last = have_last_;
  s.clears = clears_;
  s.outputs_applied = outputs_applied_;
  if (realtime_) {   // virtual time: the planning side reads the I/O port itself, on this thread
    const int ios = io_.count() > 0 ? std::min(io_.count(), 64) : 64;
    for (int i = 1; i <= ios; ++i) {   // outputs as the port holds them (a driver's trip switches them off)
      if (io_.input(i)) s.inputs |= std::uint64_t{1} << (i - 1);
      if (io_.output(i)) s.outputs |= std::uint64_t{1} << (i - 1);
    }
    if (const auto t = io_.next_event()) {
      s.has_next_event = true;
      s.next_event = *t;
    }
  }
  snap_.write(s);
  cycles_.store(cycles_published_);
  if (waiters_.load() > 0) cycles_.notify_all();
}

}  // namespace ups::rt

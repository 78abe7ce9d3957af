// ServoBoard: an emulated servo board on the other side of the protocol (docs/driver-protocol.md,
// version 4: the arm's axes and the carriage's) — sessions, the checks of every set point, the pacing law, the watchdog and the
// board's own stop. The laws are stated in ups/drivers.hpp, above the declaration.
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "udp.hpp"
#include "ups/drivers.hpp"

namespace ups::rt {

ServoBoard::ServoBoard(const kin::RobotInfo& info, int port, double takeover_seconds)
    : ServoBoard(info, Options{port, takeover_seconds, 1.0, kWatchdogPeriods}) {}

ServoBoard::ServoBoard(const kin::RobotInfo& info, const Options& opt)
    : info_(info), servo_(info), ff_bound_(info, servo_.model()), opt_(opt) {
  open();
}

namespace {
ServoOptions plant(const ServoBoard::Options& opt) {
  if (!(opt.package_lb >= 0) || !std::isfinite(opt.package_lb))
    throw DriverError("board: a package must be a mass of 0 lb or more");
  ServoOptions so;
  so.package_lb = opt.package_lb;
  return so;
}
}  // namespace

ServoBoard::ServoBoard(const kin::Robot& robot, const Options& opt)
    : info_(robot.info()), servo_(robot, plant(opt)), ff_bound_(robot), opt_(opt) {
  if (robot.info().dynamics) own_ff_.emplace(robot, FeedforwardMode::Full);
  open();
}

void ServoBoard::open() {
  const Options& opt = opt_;
  const kin::RobotInfo& info = info_;
  if (!(opt.time_scale > 0) || !std::isfinite(opt.time_scale))
    throw DriverError("board: a time scale must be a positive number");
  if (opt.watchdog_periods < 1) throw DriverError("board: the watchdog needs at least one period");
  const double us = std::round(info.timing.tick_ms * 1000.0 / opt.time_scale);
  if (!(us >= 1 && us < 4e9)) throw DriverError("board: a trajectory period of " + std::to_string(us) + " us cannot be kept");
  period_us_ = static_cast<std::uint32_t>(us);
  fd_ = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) throw DriverError("board: cannot open a UDP socket: " + std::string(std::strerror(errno)));
  sockaddr_in a = udp::address_of("127.0.0.1", opt.port);
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    close(fd_);
    throw DriverError("board: cannot listen on 127.0.0.1:" + std::to_string(opt.port) + ": " + why);
  }
  socklen_t len = sizeof a;
  getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

ServoBoard::~ServoBoard() {
  if (fd_ >= 0) close(fd_);
}

ServoBoard::Stats ServoBoard::stats() const {
  Stats s;
  s.executed = stats_.executed;
  s.retransmitted = stats_.retransmitted;
  s.out_of_session = stats_.out_of_session;
  s.out_of_order = stats_.out_of_order;
  s.refused = stats_.refused;
  s.sessions = stats_.sessions;
  s.ended = stats_.ended;
  s.malformed = stats_.malformed;
  s.corrupt = stats_.corrupt;
  s.other_version = stats_.other_version;
  s.set_points_refused = stats_.set_points_refused;
  s.watchdog_stops = stats_.watchdog_stops;
  s.own_cycles = stats_.own_cycles;
  return s;
}

namespace {

/// What the board checks a set point against, per axis, in counts (and DAC counts).
struct AxisLimits {
  double c = 1;                  // counts per internal unit
  double lo = 0, hi = 0;         // travel, ± one count of rounding
  double step = 0;               // |t(k) − t(k−1)|
  double velocity = 0;           // |v(k)|, counts/s
  double accel = 0;              // |t(k) − 2t(k−1) + t(k−2)|
  double force = 0;              // the force at the DAC's full scale (the feedforward: FeedforwardBound)
  double dmax_step = 0;          // the own stop's change of velocity per cycle, counts/s
  // The carriage's feedforward (DAC counts), its own law (ups/drivers.hpp, above ServoBoard).
  double ff_lo = 0, ff_hi = 0;
};

/// An axis's motion limits in counts (cpu: counts per internal unit; Tt: the cycle's robot
/// time): its travel, step, velocity and change of step with the margin, and its own stop's
/// change of velocity per cycle. The force is the caller's.
template <class Spec>
AxisLimits motion_limits(const Spec& a, double cpu, double Tt, double margin) {
  AxisLimits L;
  L.c = cpu;
  L.lo = std::floor(a.min * L.c) - 1;
  L.hi = std::ceil(a.max * L.c) + 1;
  L.step = margin * a.vmax * Tt * L.c + 2;
  L.velocity = margin * a.vmax * L.c + 2;
  L.accel = margin * std::max(a.amax, a.dmax) * Tt * Tt * L.c + 2;
  L.dmax_step = a.dmax * L.c * Tt;
  return L;
}

/// The carriage's limits, as an axis's (c: counts per inch), and its feedforward's bound: the
/// hull [l, u] of m·g ± m·ā and of 0, centre z, half-width h; DAC counts f pass when
/// |f·F/32767 − z| ≤ 1.25·(h + C) + 2·F/32767 and −32767 ≤ f ≤ 32767.
AxisLimits carriage_limits(const kin::CarriageSpec& c, double Tt, double margin) {
  AxisLimits L = motion_limits(c, c.counts_per_unit, Tt, margin);
  const double abar = std::max(c.amax, c.dmax);
  const CarriageDrive d = carriage_drive(c);
  L.force = d.force_limit;
  const double l = std::min(0.0, d.weight - d.mass * abar), u = std::max(0.0, d.weight + d.mass * abar);
  const double z = (l + u) / 2, h = (u - l) / 2;
  const double w = margin * (h + d.coulomb) + 2 * d.force_limit / 32767.0;
  L.ff_lo = std::max(-32767.0, std::ceil((z - w) / d.force_limit * 32767.0 - 1e-9));
  L.ff_hi = std::min(32767.0, std::floor((z + w) / d.force_limit * 32767.0 + 1e-9));
  return L;
}

}  // namespace

void ServoBoard::serve(double idle_seconds) {
  {   // The board keeps time: real-time priority where it may (as the controller's clock does).
    sched_param sp{};
    sp.sched_priority = sched_get_priority_min(SCHED_FIFO) + 10;
    (void)pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  }
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  const int samples = std::max(1, static_cast<int>(std::lround(info_.timing.tick_ms / info_.timing.servo_ms)));
  const double dt = info_.timing.servo_ms / 1000.0;
  const double Tt = info_.timing.tick_ms / 1000.0;   // robot time of one cycle
  const double Tw = period_us_ / 1e6;                // wall time of one period
  const double watchdog = opt_.watchdog_periods * Tw;
  std::vector<AxisLimits> lim(n);
  for (int i = 0; i < n; ++i) {
    lim[i] = motion_limits(acts[i], counts_per_internal(acts[i]), Tt, kLimitMargin);
    lim[i].force = ff_bound_.axes()[i].force_limit;
  }
  // The carriage (a robot with [carriage]): axis n + 1 on the wire.
  const bool car = info_.carriage.has_value();
  const AxisLimits clim = car ? carriage_limits(*info_.carriage, Tt, kLimitMargin) : AxisLimits{};
  const CarriageDrive cdrive = car ? carriage_drive(*info_.carriage) : CarriageDrive{};
  const auto car_axis = static_cast<std::uint16_t>(n + 1);
  auto log = [&](const std::string& line) {
    if (log_) log_(line);
  };

  struct Session {
    bool live = false;
    std::uint64_t nonce = 0;
    sockaddr_in peer{};
    std::uint32_t last_seq = 0;
    std::array<unsigned char, wire::kMaxDatagram> answer{};   // the answer to last_seq, for a retransmission
    std::size_t answer_len = 0;
    double last = 0;         // the last request of the session (the takeover)
    double last_valid = 0;   // the last request it executed (the watchdog)
    bool following = false;  // a set point executed since the last start: the watchdog is armed
    bool paced = false;
    double tat = 0;          // the pacing law's theoretical arrival time
  } session;

  // The board's motion: the last two executed targets (counts), and its own stop.
  std::vector<std::int32_t> t1(n, 0), t2(n, 0), v1(n, 0);   // v1: t1's commanded velocity, counts/s
  enum class Own { None, Stopping, Stopped } own = Own::None;
  std::uint16_t own_status = 0, own_axis = 0;
  wire::Reason own_reason = wire::Reason::None;
  std::vector<double> ramp_v(n, 0.0), ramp_x(n, 0.0);
  int settle_left = 0;
  double next_ramp = 0;
  std::vector<std::int32_t> cycle_target(n, 0);   // the targets of the cycle in force
  std::vector<std::int16_t> cycle_ff(n, 0);        // and its feedforward (DAC counts)
  long cycle_tick = 0;
  Vec at_q = Vec::Zero(n), at_qd = Vec::Zero(n), at_qdd = Vec::Zero(n), own_f = Vec::Zero(n);   // the own stop's set point
  // The carriage's: the last two executed targets, t1's velocity, its own stop's ramp, the
  // cycle's target and feedforward.
  std::int32_t ct1 = 0, ct2 = 0, cv1 = 0, cycle_ct = 0;
  std::int16_t cycle_cff = 0;
  double ramp_cv = 0, ramp_cx = 0;

  wire::Request r;
  r.target.reserve(wire::kMaxAxes);
  r.feedforward.reserve(wire::kMaxAxes);
  wire::Answer ans;
  ans.measured.reserve(wire::kMaxAxes);

  auto reply = [&](const unsigned char* bytes, std::size_t len, const sockaddr_in& to) {
    sendto(fd_, bytes, len, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  };
  // One trajectory cycle of the servos on the cycle's targets and feedforward, as the wire
  // carried them: the in-process emulator's own entry point.
  auto run_cycle = [&](bool mine) {
    servo_.send_counts(cycle_tick, cycle_target.data(), cycle_ff.data());
    if (car) servo_.send_carriage_counts(cycle_ct, cycle_cff);
    for (int s = 0; s < samples; ++s) {
      servo_.clock(dt);
      if (sample_) sample_(cycle_target, servo_.measured(), mine);
    }
  };
  // An answer to `req` in `out`: the board's state now, with `status`, `reason` and `axis`.
  auto answer = [&](const wire::Request& req, std::uint16_t status, wire::Reason reason, std::uint16_t axis,
                    unsigned char* out, std::size_t cap) {
    ans.nonce = req.nonce;
    ans.seq = req.seq;
    ans.status = status;
    ans.reason = reason;
    ans.axis = axis;
    if (servo_.fault()) {
      ans.status |= wire::kTripped;
      ans.axis = static_cast<std::uint16_t>(servo_.fault_axis() + 1);
    }
    ans.inputs = ans.outputs = 0;
    for (int k = 0; k < 32; ++k) {
      if (servo_.input(k + 1)) ans.inputs |= 1u << k;
      if (servo_.output(k + 1)) ans.outputs |= 1u << k;
    }
    ans.period_us = period_us_;
    const Vec& m = servo_.measured();
    ans.measured.resize(n);
    for (int i = 0; i < n; ++i) ans.measured[i] = to_counts(acts[i], m[i]);
    ans.carriage = car;
    ans.carriage_measured = car ? to_counts(*info_.carriage, servo_.measured_carriage()) : 0;
    return wire::encode(ans, out, cap);
  };
  auto own_answer_status = [&] {
    return static_cast<std::uint16_t>(own_status | (own == Own::Stopping ? wire::kStopping : 0));
  };
  // The board's own stop, from the last executed target and velocity.
  auto begin_stop = [&](std::uint16_t status, wire::Reason reason, std::uint16_t axis, double now) {
    own_status = status;
    own_reason = reason;
    own_axis = axis;
    bool moving = false;
    for (int i = 0; i < n; ++i) {
      ramp_v[i] = v1[i];   // counts/s
      ramp_x[i] = t1[i];
      moving = moving || ramp_v[i] != 0;
    }
    ramp_cv = cv1;
    ramp_cx = ct1;
    moving = moving || ramp_cv != 0;
    settle_left = moving ? kSettleCycles : 0;
    own = moving ? Own::Stopping : Own::Stopped;
    next_ramp = now;   // the servos' time has not passed since the last cycle: the ramp follows it
    if (!moving) log("the axes were at rest: the board holds them there, as the brakes do");
  };
  auto ramp_cycle = [&] {
    if (servo_.fault()) {   // tripped meanwhile: the brakes hold it already
      own = Own::Stopped;
      return;
    }
    bool moved = false;
    for (int i = 0; i < n; ++i) {
      const double v0 = ramp_v[i];
      const double dv = lim[i].dmax_step;
      double vn = std::abs(v0) <= dv ? 0.0 : v0 - std::copysign(dv, v0);
      double x = ramp_x[i] + (v0 + vn) / 2 * Tt;
      if (x < lim[i].lo + 1 || x > lim[i].hi - 1) {   // never a target beyond travel
        x = std::clamp(x, lim[i].lo + 1, lim[i].hi - 1);
        vn = 0;
      }
      moved = moved || v0 != 0;
      ramp_x[i] = x;
      ramp_v[i] = vn;
      v1[i] = static_cast<std::int32_t>(std::lround(vn));
      cycle_target[i] = static_cast<std::int32_t>(std::lround(x));
      at_q[i] = cycle_target[i] / lim[i].c;   // internal units
      at_qd[i] = vn / lim[i].c;
      at_qdd[i] = (vn - v0) / Tt / lim[i].c;
    }
    // The board's own feedforward: its model's, with no payload (it is not told one).
    if (own_ff_) {
      own_ff_->compute(at_q, at_qd, at_qdd, 0.0, own_f);
    } else {
      const auto& model = servo_.model();
      for (int i = 0; i < n; ++i)
        own_f[i] = model[i].inertia * at_qdd[i] + model[i].gravity + model[i].coulomb * std::atan(at_qd[i]) * 2 / kin::kPi;
    }
    for (int i = 0; i < n; ++i) cycle_ff[i] = to_dac(own_f[i], lim[i].force);
    if (car) {   // the carriage by the same law, its own dmax; its feedforward m·(c̈ + g)
      const double v0 = ramp_cv, dv = clim.dmax_step;
      double vn = std::abs(v0) <= dv ? 0.0 : v0 - std::copysign(dv, v0);
      double x = ramp_cx + (v0 + vn) / 2 * Tt;
      if (x < clim.lo + 1 || x > clim.hi - 1) {
        x = std::clamp(x, clim.lo + 1, clim.hi - 1);
        vn = 0;
      }
      moved = moved || v0 != 0;
      ramp_cx = x;
      ramp_cv = vn;
      cv1 = static_cast<std::int32_t>(std::lround(vn));
      cycle_ct = static_cast<std::int32_t>(std::lround(x));
      cycle_cff = to_dac(cdrive.weight + cdrive.mass * (vn - v0) / Tt / clim.c, cdrive.force_limit);
      ct2 = ct1;
      ct1 = cycle_ct;
    }
    if (!moved) --settle_left;
    std::copy(t1.begin(), t1.end(), t2.begin());
    std::copy(cycle_target.begin(), cycle_target.end(), t1.begin());
    run_cycle(true);
    ++stats_.own_cycles;
    if (!moved && settle_left <= 0) {
      own = Own::Stopped;
      log("the axes are at rest after the board's own stop; the brakes hold them");
    }
  };
  // The checks of a set point: the reason it fails and the axis (from 1), or None.
  auto check = [&](const wire::Request& q, std::uint16_t& axis) {
    for (int i = 0; i < n; ++i) {   // the feedforward's law at the set point (FeedforwardBound)
      at_q[i] = q.target[i] / lim[i].c;
      at_qd[i] = q.velocity[i] / lim[i].c;
    }
    const int ff_axis = ff_bound_.check(at_q, at_qd, q.feedforward.data());
    for (int i = 0; i < n; ++i) {
      const AxisLimits& L = lim[i];
      const double t = q.target[i], a = t1[i], b = t2[i];
      axis = static_cast<std::uint16_t>(i + 1);
      if (t < L.lo || t > L.hi) return wire::Reason::Travel;
      if (std::abs(t - a) > L.step) return wire::Reason::Step;
      if (std::abs(static_cast<double>(q.velocity[i])) > L.velocity) return wire::Reason::Velocity;
      if (std::abs(t - 2 * a + b) > L.accel) return wire::Reason::Acceleration;
      if (i == ff_axis) return wire::Reason::Feedforward;
    }
    if (car) {   // the carriage, axis n + 1: its own limits, then never with the arm
      const AxisLimits& L = clim;
      const double t = q.carriage_target, a = ct1, b = ct2, f = q.carriage_feedforward;
      axis = car_axis;
      if (t < L.lo || t > L.hi) return wire::Reason::Travel;
      if (std::abs(t - a) > L.step) return wire::Reason::Step;
      if (std::abs(static_cast<double>(q.carriage_velocity)) > L.velocity) return wire::Reason::Velocity;
      if (std::abs(t - 2 * a + b) > L.accel) return wire::Reason::Acceleration;
      if (f < L.ff_lo || f > L.ff_hi) return wire::Reason::Feedforward;
      const bool carriage_moves = q.carriage_target != ct1 || q.carriage_velocity != 0;
      bool arm_moves = false;
      for (int i = 0; i < n; ++i) arm_moves = arm_moves || q.target[i] != t1[i] || q.velocity[i] != 0;
      if (carriage_moves && arm_moves) return wire::Reason::CarriageWithArm;
    }
    axis = 0;
    return wire::Reason::None;
  };
  auto within_travel = [&](const wire::Request& q, std::uint16_t& axis) {
    for (int i = 0; i < n; ++i)
      if (q.target[i] < lim[i].lo || q.target[i] > lim[i].hi) {
        axis = static_cast<std::uint16_t>(i + 1);
        return false;
      }
    if (car && (q.carriage_target < clim.lo || q.carriage_target > clim.hi)) {
      axis = car_axis;
      return false;
    }
    return true;
  };
  auto seat = [&](const wire::Request& q) {   // a start: re-seat the servos at its targets
    Vec at(n);
    for (int i = 0; i < n; ++i) {
      at[i] = q.target[i] / lim[i].c;
      t1[i] = t2[i] = cycle_target[i] = q.target[i];
      v1[i] = 0;
      cycle_ff[i] = 0;
    }
    if (car) {   // the carriage stands at the start's counts
      ct1 = ct2 = cycle_ct = q.carriage_target;
      cv1 = 0;
      cycle_cff = 0;
      servo_.start_carriage(q.carriage_target / clim.c);
    }
    servo_.start(at);   // (a new session clears a trip)
    for (int k = 0; k < 32; ++k) servo_.set_output(k + 1, q.outputs >> k & 1u);   // I/O n is bit n − 1
    session.following = false;
    session.paced = false;
  };

  // Runs one request of the live session, the next in sequence, and answers it into the
  // session's cache. `fresh`: the start that opened the session.
  auto execute = [&](const wire::Request& q, bool fresh, double now) {
    std::uint16_t status = 0, axis = 0;
    wire::Reason reason = wire::Reason::None;
    const bool tripped = servo_.fault().has_value();
    if (q.flags & wire::kEnd) {
      // The end of the session: nothing to follow, no cycle; the axes still moving are
      // brought to rest by the board.
      if (own == Own::None && !tripped && session.following) {
        begin_stop(wire::kLinkLostStop, wire::Reason::None, 0, now);
        if (own == Own::Stopping) log("the session ended while the axes moved: the board brings them to rest");
      }
    } else if (static_cast<int>(q.target.size()) != n || q.carriage != car) {
      status = wire::kBadRequest;   // a request it cannot follow
    } else if (tripped && !((q.flags & wire::kStart) && fresh)) {
      // Tripped: no set point is followed, no output driven, no cycle run.
    } else if (own != Own::None) {   // the board's own stop: nothing of the session is followed
      status = own_answer_status();
      reason = own_reason;
      axis = own_axis;
    } else if (q.flags & wire::kStart) {
      if (q.period_us != period_us_) {
        status = wire::kBadRequest;
        reason = wire::Reason::Period;
      } else if (!within_travel(q, axis)) {
        status = wire::kBadRequest;
        reason = wire::Reason::Travel;
      } else {
        seat(q);
        session.last_valid = now;
      }
    } else {
      // The pacing law, then the axes' limits.
      if (session.paced && now < session.tat - kBurstPeriods * (period_us_ / 1e6)) {
        reason = wire::Reason::Pacing;
      } else {
        session.tat = (session.paced ? std::max(now, session.tat) : now) + period_us_ / 1e6;
        session.paced = true;
        reason = check(q, axis);
      }
      if (reason != wire::Reason::None) {
        ++stats_.set_points_refused;
        char buf[200];
        std::snprintf(buf, sizeof buf, "set point of tick %lld refused: %s%s%s", static_cast<long long>(q.tick),
                      std::string(wire::reason_name(reason)).c_str(),
                      axis ? (axis == car_axis ? ", " : ", actuator ") : "",
                      axis ? (axis == car_axis ? std::string("the carriage")
                                               : std::to_string(axis) + " (" + acts[axis - 1].name + ")")
                                 .c_str()
                           : "");
        log(std::string(buf) + "; the board brings the axes to rest itself");
        begin_stop(wire::kSetPointRefused, reason, axis, now);
        status = own_answer_status();
      } else {
        for (int i = 0; i < n; ++i) {
          cycle_target[i] = q.target[i];
          cycle_ff[i] = q.feedforward[i];
        }
        cycle_tick = static_cast<long>(q.tick);
        for (int k = 0; k < 32; ++k) servo_.set_output(k + 1, q.outputs >> k & 1u);   // I/O n is bit n − 1
        std::copy(t1.begin(), t1.end(), t2.begin());
        std::copy(q.target.begin(), q.target.end(), t1.begin());
        std::copy(q.velocity.begin(), q.velocity.end(), v1.begin());
        if (car) {
          cycle_ct = q.carriage_target;
          cycle_cff = q.carriage_feedforward;
          ct2 = ct1;
          ct1 = q.carriage_target;
          cv1 = q.carriage_velocity;
        }
        run_cycle(false);   // one trajectory cycle
        session.following = true;
        session.last_valid = now;
        if (servo_.fault())
          log("servos tripped at tick " + std::to_string(q.tick) + ": " + servo_.fault()->what());
      }
    }
    if (!(q.flags & wire::kEnd)) ++stats_.executed;
    session.answer_len = answer(q, status, reason, axis, session.answer.data(), session.answer.size());
  };

  bool told_v1 = false;
  double last = udp::now();   // the last request of any session, for `idle_seconds`
  unsigned char buf[wire::kMaxDatagram + 64];
  unsigned char out[wire::kMaxDatagram];
  while (!stop_) {
    // What has come first: a board whose own thread was late must not blame the controller
    // for requests that are waiting in its socket.
    sockaddr_in from{};
    socklen_t flen = sizeof from;
    const ssize_t got = recvfrom(fd_, buf, sizeof buf, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &flen);
    double now = udp::now();
    if (got < 0) {
      // The watchdog: a session that follows set points and has sent none for W periods.
      if (session.live && session.following && own == Own::None && !servo_.fault() &&
          now - session.last_valid >= watchdog) {
        ++stats_.watchdog_stops;
        begin_stop(wire::kLinkLostStop, wire::Reason::None, 0, now);
        char line[160];
        std::snprintf(line, sizeof line, "no valid request for %d trajectory periods (%.1f ms): the link is lost; %s",
                      opt_.watchdog_periods, watchdog * 1000.0,
                      own == Own::Stopping ? "the board brings the axes to rest itself" : "the axes were at rest");
        log(line);
      }
      if (own == Own::Stopping && now >= next_ramp) {
        ramp_cycle();
        next_ramp = std::max(next_ramp + Tw, now);
      }
      double wait = 0.05;
      if (own == Own::Stopping) wait = std::min(wait, next_ramp - now);
      if (session.live && session.following && own == Own::None)
        wait = std::min(wait, session.last_valid + watchdog - now);
      pollfd p{fd_, POLLIN, 0};
      const int ms = static_cast<int>(std::ceil(std::max(0.0, wait) * 1000.0));
      if (poll(&p, 1, ms) <= 0 && idle_seconds > 0 && own != Own::Stopping && udp::now() - last > idle_seconds)
        return;
      continue;
    }
    if (got == 0 || flen != sizeof from || from.sin_family != AF_INET) continue;
    switch (wire::decode(buf, static_cast<std::size_t>(got), r)) {
      case wire::Decoded::Ok: break;
      case wire::Decoded::Version1:
        ++stats_.other_version;   // no answer: a version-1 controller would take it for its own
        if (!told_v1)
          log("a protocol version 1 request from " + udp::to_string(from) + ", ignored: this board speaks version " +
              std::to_string(wire::kVersion) + " (sessions, CRC-32C); update the controller");
        told_v1 = true;
        continue;
      case wire::Decoded::OtherVersion: {
        ++stats_.other_version;
        log("a protocol version " + std::to_string(r.version) + " request from " + udp::to_string(from) +
            ": this board speaks version " + std::to_string(wire::kVersion));
        wire::Answer bad;
        bad.status = wire::kBadVersion;
        bad.period_us = period_us_;
        const std::size_t len = wire::encode(bad, out, sizeof out);
        reply(out, len, from);
        continue;
      }
      case wire::Decoded::Corrupt: ++stats_.corrupt; continue;   // damaged: as if lost
      case wire::Decoded::NotOurs:
      case wire::Decoded::Malformed: ++stats_.malformed; continue;
    }
    if (session.live && r.nonce == session.nonce && udp::same_peer(from, session.peer)) {
      if (r.seq == session.last_seq) {   // the controller did not get the answer: the same again
        ++stats_.retransmitted;
        reply(session.answer.data(), session.answer_len, from);
      } else if (r.seq == session.last_seq + 1) {
        execute(r, false, now);
        session.last_seq = r.seq;
        reply(session.answer.data(), session.answer_len, from);
        if (r.flags & wire::kEnd) {
          session.live = false;
          ++stats_.ended;
          log("session of " + udp::to_string(from) + " ended");
        }
      } else {
        ++stats_.out_of_order;   // a replay, a duplicate of an older one, or from the future
        continue;
      }
      session.last = last = now;
      continue;
    }
    if (!(r.flags & wire::kStart) || (r.flags & wire::kEnd)) {
      ++stats_.out_of_session;
      continue;
    }
    // A start from outside the session.
    auto refuse = [&](std::uint16_t status, wire::Reason reason, std::uint16_t axis) {
      const std::size_t len = answer(r, status, reason, axis, out, sizeof out);
      reply(out, len, from);
    };
    const double idle = session.live ? now - session.last : 0.0;
    if (session.live && idle < opt_.takeover_seconds) {
      ++stats_.refused;
      log("a start from " + udp::to_string(from) + " refused: in session with " + udp::to_string(session.peer));
      refuse(wire::kRefused, wire::Reason::None, 0);
      continue;
    }
    if (own == Own::Stopping) {
      ++stats_.refused;
      log("a start from " + udp::to_string(from) + " refused: the board is still bringing the axes to rest");
      refuse(wire::kRefused, wire::Reason::Busy, 0);
      continue;
    }
    std::uint16_t axis = 0;
    if (static_cast<int>(r.target.size()) != n || r.carriage != car) {   // cannot be followed: no session
      ++stats_.malformed;
      wire::Answer bad;
      bad.status = wire::kBadRequest;
      bad.nonce = r.nonce;
      bad.seq = r.seq;
      bad.period_us = period_us_;
      bad.measured.assign(n, 0);
      bad.carriage = car;
      const std::size_t len = wire::encode(bad, out, sizeof out);
      reply(out, len, from);
      continue;
    }
    if (r.period_us != period_us_ || !within_travel(r, axis)) {
      ++stats_.refused;
      const bool period = r.period_us != period_us_;
      char line[200];
      std::snprintf(line, sizeof line, "a start from %s refused: %s", udp::to_string(from).c_str(),
                    period ? ("its trajectory period is " + std::to_string(r.period_us) + " us, the board's " +
                              std::to_string(period_us_) + " us (--time-scale)")
                                 .c_str()
                           : "its position is beyond the travel");
      log(line);
      refuse(wire::kBadRequest, period ? wire::Reason::Period : wire::Reason::Travel, period ? 0 : axis);
      continue;
    }
    log(session.live ? "session of " + udp::to_string(session.peer) + " taken over by " + udp::to_string(from) +
                           " after " + std::to_string(idle).substr(0, 4) + " s without a request"
                     : "session opened by " + udp::to_string(from));
    session.live = true;
    session.nonce = r.nonce;
    session.peer = from;
    session.last_seq = r.seq;
    own = Own::None;   // a new session clears the board's own stop (and, in seat(), a trip)
    own_status = 0;
    own_reason = wire::Reason::None;
    own_axis = 0;
    execute(r, true, now);
    session.last = last = now;
    ++stats_.sessions;
    reply(session.answer.data(), session.answer_len, from);
  }
}

}  // namespace ups::rt

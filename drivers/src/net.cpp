// NetDriver: the controller's side of the servo-board protocol (docs/driver-protocol.md,
// version 4: the arm's axes and the carriage's). Its law — one request per trajectory cycle, sent without waiting, answered
// within the cycle or a lost link; never faster than the period — is stated in
// ups/drivers.hpp, above the declaration. The cycle's path (send, clock and the answer's
// checks) allocates nothing; only a fault's message does.
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <random>

#include "udp.hpp"
#include "ups/drivers.hpp"

namespace ups::rt {

using udp::at_tick;

NetDriver::NetDriver(const kin::RobotInfo& info, std::vector<AxisDynamics> model, const std::string& host, int port,
                     int start_timeout_ms, double time_scale)
    : info_(info), model_(std::move(model)), where_(host + ":" + std::to_string(port)),
      start_timeout_ms_(start_timeout_ms), cycle_(info.timing.tick_ms / 1000.0), plausible_(info),
      measured_(Vec::Zero(static_cast<int>(info.actuators.size()))), carriage_(info.carriage) {
  if (!(time_scale > 0) || !std::isfinite(time_scale))
    throw DriverError("driver: a time scale must be a positive number");
  const double us = std::round(info.timing.tick_ms * 1000.0 / time_scale);
  if (!(us >= 1 && us < 4e9)) throw DriverError("driver: a trajectory period of " + std::to_string(us) + " us cannot be paced");
  period_us_ = static_cast<std::uint32_t>(us);
  period_wall_ = period_us_ / 1e6;
  const std::size_t n = info.actuators.size();
  if (n > wire::kMaxAxes)
    throw DriverError("driver: the protocol carries at most " + std::to_string(wire::kMaxAxes) + " axes");
  req_.target.assign(n, 0);
  req_.velocity.assign(n, 0);
  req_.feedforward.assign(n, 0);
  req_.carriage = carriage_.has_value();
  if (carriage_) {
    carriage_drive_ = carriage_drive(*carriage_);
    carriage_at_ = to_counts(*carriage_, carriage_->home);
    measured_carriage_ = carriage_at_ / carriage_->counts_per_unit;
  }
  ans_.measured.reserve(wire::kMaxAxes);   // decoding never allocates
  const sockaddr_in a = udp::address_of(host, port);
  if (a.sin_addr.s_addr == 0 || port <= 0 || port > 65535)
    throw DriverError("driver: '" + where_ + "' is not an IPv4 address and port");
  fd_ = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) throw DriverError("driver: cannot open a UDP socket: " + std::string(std::strerror(errno)));
  // Connected: the kernel delivers datagrams from the board's address and port only.
  if (connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    close(fd_);
    throw DriverError("driver: cannot reach " + where_ + ": " + why);
  }
}

NetDriver::~NetDriver() {
  if (fd_ < 0) return;
  if (nonce_ != 0) {   // end the session, so that the next controller need not wait for the takeover
    wire::Request bye;
    bye.flags = wire::kEnd;
    bye.nonce = nonce_;
    bye.seq = ++seq_;
    bye.outputs = outputs_;
    bye.period_us = period_us_;
    bye.carriage = req_.carriage;
    bye.carriage_target = req_.carriage_target;
    unsigned char buf[wire::kMaxDatagram];
    const std::size_t len = wire::encode(bye, buf, sizeof buf);
    (void)::send(fd_, buf, len, MSG_DONTWAIT);
  }
  close(fd_);
}

void NetDriver::set_output(int n, bool on) {
  if (n < 1 || n > 32) throw DriverError("output " + std::to_string(n) + " is beyond the board's outputs 1 to 32");
  if (on) outputs_ |= 1u << (n - 1);   // I/O n is bit n − 1
  else outputs_ &= ~(1u << (n - 1));
}

void NetDriver::fail(const DriverFault& f) {
  if (!fault_) fault_ = f;
  awaiting_ = false;
}

void NetDriver::transmit() {
  ++transmissions_;
  since_tx_ = 0;
  // Not waiting: a full socket buffer or a board that is not there loses this transmission,
  // which the next one (or the cycle's end) takes care of.
  if (::send(fd_, tx_, tx_len_, MSG_DONTWAIT) < 0 && errno != ECONNREFUSED && errno != EAGAIN &&
      errno != EWOULDBLOCK && errno != ENOBUFS)
  {
    const int err = errno;
    FaultText t;
    at_tick(t << "driver: sending to the board at " << where_ << " failed ", tick_) << ": " << std::strerror(err);
    fail(DriverFault(DriverFault::Kind::LinkLost, tick_, -1, t));
  }
}

void NetDriver::receive_all() {
  while (awaiting_) {
    const ssize_t got = recv(fd_, rx_, sizeof rx_, MSG_DONTWAIT);
    if (got < 0) {
      if (errno == EINTR) continue;
      return;   // nothing more now (EAGAIN), or nobody listens (ECONNREFUSED): the cycle goes on
    }
    take(static_cast<std::size_t>(got));
  }
}

bool NetDriver::take(std::size_t len) {
  using Kind = DriverFault::Kind;
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  const wire::Decoded d = wire::decode(rx_, len, ans_);
  auto drop = [&] {
    ++dropped_;
    ++dropped_in_cycle_;
    return false;
  };
  if (d == wire::Decoded::Corrupt) {
    ++corrupt_;
    ++corrupt_in_cycle_;
    return drop();
  }
  FaultText t;   // the clock thread's: worded without allocating
  auto board = [&]() -> FaultText& { return t << "driver: the board at " << where_; };
  // Another version can only be told at the session's first start: later, a datagram
  // without this request's nonce and seq is never believed.
  const bool first = starting_ && seq_ == 1;
  if (d == wire::Decoded::Version1 && first) {
    board() << " speaks protocol version 1 (no sessions); this controller speaks version " << wire::kVersion
            << ": update the board";
    fail(DriverFault(Kind::Protocol, tick_, -1, t));
    return true;
  }
  if (d == wire::Decoded::OtherVersion && first) {
    board() << " speaks protocol version " << ans_.version << "; this controller speaks version " << wire::kVersion;
    fail(DriverFault(Kind::Protocol, tick_, -1, t));
    return true;
  }
  if (d != wire::Decoded::Ok || ans_.nonce != nonce_) return drop();   // stray, or not this session's
  // The answer to the current request, or to the one before when its cycle was squeezed
  // (clock()): believed only after its checks.
  const bool late = late_ && ans_.seq == late_seq_;
  if (!late && ans_.seq != seq_) return drop();   // old, or late beyond the law
  const long tick = late ? late_tick_ : tick_;
  const std::uint32_t asked = late ? late_outputs_ : req_.outputs;
  if (late) {
    late_ = false;
  } else {
    awaiting_ = false;
    if (late_) {   // the answer before it never came: this one supersedes it, two cycles on
      late_ = false;
      plausible_.reset();
    }
  }
  const std::uint16_t s = ans_.status;
  const int axis = ans_.axis >= 1 && ans_.axis <= n ? ans_.axis - 1 : -1;
  // The axis after the actuators (n + 1 on the wire) is the carriage's; its DriverFault axis is n.
  const bool carriage_axis = carriage_ && ans_.axis == n + 1;
  const int fault_axis = carriage_axis ? n : axis;
  const double cpu = carriage_ ? carriage_->counts_per_unit : 1.0;
  if (s & wire::kBadVersion) {
    board() << " does not speak protocol version " << wire::kVersion;
    fail(DriverFault(Kind::Protocol, tick, -1, t));
    return true;
  }
  if (s & wire::kRefused) {
    board() << (ans_.reason == wire::Reason::Busy
                    ? " refused the session: it is still bringing the axes to rest after the last one; start again "
                      "when they are at rest"
                    : " refused the session: it is in another controller's session (a new one may start once that "
                      "one ends, or has had no request for the board's takeover time: upsboard --takeover, 2 s by "
                      "default)");
    fail(DriverFault(Kind::Refused, tick, -1, t));
    return true;
  }
  if (s & wire::kBadRequest) {
    char buf[200];
    if (ans_.reason == wire::Reason::Period)
      std::snprintf(buf, sizeof buf,
                    " runs a trajectory period of %.3f ms of wall time, this controller %.3f ms: start both with "
                    "the same --time-scale",
                    ans_.period_us / 1000.0, period_us_ / 1000.0);
    else if (ans_.reason == wire::Reason::Travel && axis >= 0)
      std::snprintf(buf, sizeof buf, " cannot start there: actuator %d (%s) is beyond its travel", axis + 1,
                    acts[axis].name.c_str());
    else if (ans_.reason == wire::Reason::Travel && carriage_axis)
      std::snprintf(buf, sizeof buf, " cannot start there: the carriage, at %d counts (%.4f in), is beyond its travel",
                    static_cast<int>(req_.carriage_target), req_.carriage_target / cpu);
    else
      std::snprintf(buf, sizeof buf,
                    " cannot follow the request: it has %zu axes and %s carriage, the robot %d axes and %s carriage",
                    ans_.measured.size(), ans_.carriage ? "a" : "no", n, carriage_ ? "a" : "no");
    board() << buf;
    fail(DriverFault(Kind::Protocol, tick, fault_axis, t));
    return true;
  }
  if (static_cast<int>(ans_.measured.size()) != n || ans_.carriage != carriage_.has_value()) {
    board() << " answers for " << ans_.measured.size() << " axes and " << (ans_.carriage ? "a" : "no")
            << " carriage, the robot has " << n << " axes and " << (carriage_ ? "a" : "no") << " carriage";
    fail(DriverFault(Kind::Protocol, tick, -1, t));
    return true;
  }
  if (ans_.period_us != period_us_) {
    board() << " answers with a trajectory period of " << ans_.period_us << " us, this controller's is " << period_us_
            << " us";
    fail(DriverFault(Kind::Protocol, tick, -1, t));
    return true;
  }
  inputs_ = ans_.inputs;
  board_outputs_ = ans_.outputs;
  auto target = [&](int i) { return req_.target[i] / counts_per_internal(acts[i]); };
  if (s & wire::kTripped) {
    at_tick(board() << " reports a servo trip ", tick);
    if (axis >= 0) {
      t << ": actuator " << axis + 1 << " (" << acts[axis].name << ") measured ";
      describe_counts(t, acts[axis], ans_.measured[axis] / counts_per_internal(acts[axis])) << ", commanded ";
      describe_counts(t, acts[axis], target(axis));
    } else if (carriage_axis) {
      t.format(": the carriage measured %d counts (%.4f in), commanded %d counts (%.4f in)",
               static_cast<int>(ans_.carriage_measured), ans_.carriage_measured / cpu,
               static_cast<int>(req_.carriage_target), req_.carriage_target / cpu);
    }
    t << "; its amplifiers are off and the brakes hold the arm until a new session";
    fail(DriverFault(Kind::BoardTripped, tick, fault_axis, t));
    return true;
  }
  if (s & wire::kLinkLostStop) {
    board() << " stopped the arm on a lost link before tick " << tick << ": it had no valid request for "
            << ServoBoard::kWatchdogPeriods
            << " trajectory periods and brought every axis to rest itself within its deceleration limits";
    fail(DriverFault(Kind::LostLinkStop, tick, -1, t));
    return true;
  }
  if (s & wire::kSetPointRefused) {
    at_tick(board() << " refused the set point ", tick);
    if (axis >= 0) {
      t << ": actuator " << axis + 1 << " (" << acts[axis].name << "), target ";
      describe_counts(t, acts[axis], target(axis)) << " feedforward " << int{req_.feedforward[axis]} << " DAC counts,";
    } else if (carriage_axis) {
      t.format(": the carriage, target %d counts (%.4f in) velocity %d counts/s feedforward %d DAC counts,",
               static_cast<int>(req_.carriage_target), req_.carriage_target / cpu, static_cast<int>(req_.carriage_velocity),
               int{req_.carriage_feedforward});
    }
    t << " " << wire::reason_name(ans_.reason)
      << "; it did not execute it and brings the axes to rest itself within their deceleration limits";
    fail(DriverFault(Kind::SetPointRefused, tick, fault_axis, t));
    return true;
  }
  constexpr std::uint16_t known = wire::kTripped | wire::kRefused | wire::kBadRequest | wire::kBadVersion |
                                  wire::kSetPointRefused | wire::kLinkLostStop | wire::kStopping;
  if ((s & ~known) || (s & wire::kStopping)) {   // stopping without a cause, or bits it does not know
    at_tick(board() << ": implausible answer ", tick) << ": status " << unsigned{s}
                                                      << " is no state a board of this version reports for a set point it executed";
    fail(DriverFault(Kind::Implausible, tick, -1, t));
    return true;
  }
  if (ans_.outputs != asked) {
    at_tick(board() << ": implausible answer ", tick) << ": it drives the outputs " << ans_.outputs
                                                      << " (bit k: output k + 1), the controller asked for " << asked;
    fail(DriverFault(Kind::Implausible, tick, -1, t));
    return true;
  }
  if (starting_) plausible_.reset();
  auto f = plausible_.check(tick, ans_.measured);
  if (!f && carriage_) f = plausible_.check_carriage(tick, ans_.carriage_measured);
  if (f) {
    board() << ": " << f->what();
    fail(DriverFault(f->kind, f->tick, f->axis, t));
    return true;
  }
  if (!late || awaiting_) {   // the newest answer the driver has
    for (int i = 0; i < n; ++i) measured_[i] = ans_.measured[i] / counts_per_internal(acts[i]);
    if (carriage_) measured_carriage_ = ans_.carriage_measured / cpu;
  }
  return true;
}

void NetDriver::start(const Vec& q) {
  using Kind = DriverFault::Kind;
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  fault_.reset();
  late_ = false;
  if (nonce_ == 0) {   // the session's nonce: random, never 0
    std::random_device rd;
    while (nonce_ == 0) nonce_ = static_cast<std::uint64_t>(rd()) << 32 ^ rd();
  }
  req_.flags = wire::kStart;
  req_.nonce = nonce_;
  req_.seq = ++seq_;
  req_.outputs = outputs_;
  req_.tick = 0;
  req_.period_us = period_us_;
  for (int i = 0; i < n; ++i) {
    req_.target[i] = to_counts(acts[i], q[i]);
    req_.velocity[i] = 0;
    req_.feedforward[i] = 0;
  }
  req_.carriage_target = carriage_at_;   // the carriage stands where start_carriage put it
  req_.carriage_velocity = 0;
  req_.carriage_feedforward = 0;
  // Seated there already, and nothing sent since: the board's servos stand where this start
  // would re-seat them, so it changes nothing — and a start on the clock thread costs no wait.
  if (seated_ && std::equal(req_.target.begin(), req_.target.end(), seated_at_.begin()) &&
      req_.carriage_target == seated_carriage_) {
    --seq_;
    return;
  }
  seated_ = false;
  tx_len_ = wire::encode(req_, tx_, sizeof tx_);
  tick_ = -1;
  starting_ = true;
  awaiting_ = true;
  transmissions_ = 0;
  dropped_in_cycle_ = corrupt_in_cycle_ = 0;
  // Not on the clock: wait for the answer, up to three tries.
  for (int attempt = 0; attempt < 3 && awaiting_; ++attempt) {
    if (attempt > 0) ++retransmissions_;   // the same request: the board answers it from its cache
    transmit();
    const double until = udp::now() + start_timeout_ms_ / 1000.0;
    while (awaiting_) {
      const int left = static_cast<int>(std::ceil((until - udp::now()) * 1000.0));
      if (left <= 0) break;
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, left) <= 0) break;
      const ssize_t got = recv(fd_, rx_, sizeof rx_, MSG_DONTWAIT);
      if (got < 0) {
        if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK) continue;
        break;   // e.g. ECONNREFUSED: nobody listens; try again, then give up
      }
      take(static_cast<std::size_t>(got));
    }
  }
  starting_ = false;
  paced_ = false;   // the pacing law starts again with the first set point
  if (awaiting_) {
    awaiting_ = false;
    FaultText t;
    t << "driver: no answer from the board at " << where_ << " to 3 requests (" << start_timeout_ms_
      << " ms each) at the start";
    if (dropped_in_cycle_ > 0) t << "; " << dropped_in_cycle_ << " datagrams that were not the answer were dropped";
    if (corrupt_in_cycle_ > 0) t << " (" << corrupt_in_cycle_ << " failed their CRC-32C)";
    if (seq_ == 1) t << " (is a board of protocol version " << wire::kVersion << " listening there?)";
    fail(DriverFault(Kind::LinkLost, -1, -1, t));
  }
  if (fault_) throw *fault_;
  seated_ = true;
  seated_at_.assign(req_.target.begin(), req_.target.end());
  seated_carriage_ = req_.carriage_target;
}

void NetDriver::start_carriage(double c) {
  if (carriage_) carriage_at_ = to_counts(*carriage_, c);
}

void NetDriver::send(const Command& c) {
  using Kind = DriverFault::Kind;
  if (fault_) return;   // nothing more after a fault
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  if (nonce_ == 0) {
    FaultText t;
    at_tick(t << "driver: the board at " << where_ << ": a set point ", c.tick) << " before the session's start";
    fail(DriverFault(Kind::Protocol, c.tick, -1, t));
    return;
  }
  if (awaiting_) {   // the cycle before did not run its clock periods to the end
    FaultText t;
    at_tick(t << "driver: no answer from the board at " << where_ << " to the set point ", tick_)
        << " before the next one was due";
    fail(DriverFault(Kind::LinkLost, tick_, -1, t));
    return;
  }
  // The pacing law (virtual scheduling): never more than kBurstPeriods periods ahead.
  const double now = udp::now();
  if (paced_ && now < tat_ - kBurstPeriods * period_wall_) {
    FaultText t;
    t.format("driver: the set point of tick %ld would go to the board at %s %.3f ms ahead of the trajectory "
             "period's schedule (%.3f ms a period, %d periods' tolerance): the controller's clock runs "
             "faster than its period; not sent",
             c.tick, where_.c_str(), (tat_ - now) * 1000.0, period_wall_ * 1000.0, kBurstPeriods);
    fail(DriverFault(Kind::Pacing, c.tick, -1, t));
    return;
  }
  tat_ = (paced_ ? std::max(now, tat_) : now) + period_wall_;
  paced_ = true;
  seated_ = false;
  req_.flags = 0;
  req_.nonce = nonce_;
  req_.seq = ++seq_;
  req_.outputs = outputs_;
  req_.tick = c.tick < 0 ? 0 : c.tick;
  req_.period_us = period_us_;
  const bool have_ff = c.feedforward.size() == n && !model_.empty();
  for (int i = 0; i < n; ++i) {
    req_.target[i] = to_counts(acts[i], c.q[i]);
    req_.velocity[i] = c.qd.size() == n ? to_counts(acts[i], c.qd[i]) : 0;   // counts/s
    req_.feedforward[i] = have_ff ? to_dac(c.feedforward[i], model_[i].force_limit) : std::int16_t{0};
  }
  if (carriage_) {   // the carriage's block: its set point, velocity and feedforward m·(c̈ + g), every cycle
    req_.carriage_target = to_counts(*carriage_, c.carriage);
    req_.carriage_velocity = to_counts(*carriage_, c.carriage_v);   // counts/s
    req_.carriage_feedforward = to_dac(c.carriage_ff, carriage_drive_.force_limit);
  }
  tx_len_ = wire::encode(req_, tx_, sizeof tx_);
  tick_ = c.tick;
  awaiting_ = true;
  elapsed_ = 0;
  transmissions_ = 0;
  dropped_in_cycle_ = corrupt_in_cycle_ = 0;
  sent_at_ = now;
  transmit();
}

void NetDriver::clock(double dt) {
  if (!awaiting_) return;   // the answer is in: what else comes waits for the next cycle
  receive_all();
  if (!awaiting_) return;
  elapsed_ += dt;
  since_tx_ += dt;
  if (elapsed_ >= cycle_ * (1 - 1e-9)) {   // the cycle is over
    const double wall = udp::now() - sent_at_;
    if (!late_ && wall < period_wall_ / 2) {
      // A cycle the controller's clock squeezed below half its wall period (it was catching
      // up): the answer may be on its way. It may still come within the next cycle, once;
      // measured() keeps the last answer's positions meanwhile.
      late_ = true;
      late_seq_ = seq_;
      late_tick_ = tick_;
      late_outputs_ = req_.outputs;
      std::memcpy(late_tx_, tx_, tx_len_);
      late_len_ = tx_len_;
      awaiting_ = false;
      ++late_cycles_;
      return;
    }
    FaultText t;
    t.format("driver: no answer from the board at %s to the set point at tick %ld within its trajectory cycle "
             "(%d transmissions in %.0f ms; %.3f ms of wall time passed)",
             where_.c_str(), tick_, transmissions_, cycle_ * 1000.0, wall * 1000.0);
    if (dropped_in_cycle_ > 0) t << "; " << dropped_in_cycle_ << " datagrams that were not the answer were dropped";
    if (corrupt_in_cycle_ > 0) t << " (" << corrupt_in_cycle_ << " failed their CRC-32C)";
    fail(DriverFault(DriverFault::Kind::LinkLost, tick_, -1, t));
    return;
  }
  if (since_tx_ >= cycle_ / kTransmissions * (1 - 1e-9) && transmissions_ < kTransmissions) {
    ++retransmissions_;   // the same request: the board answers it from its cache
    if (late_) (void)::send(fd_, late_tx_, late_len_, MSG_DONTWAIT);   // the one before first, in order
    transmit();
  }
}

}  // namespace ups::rt

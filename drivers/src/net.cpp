// The servo-board protocol over UDP (docs/driver-protocol.md, version 2): the wire format,
// NetDriver (the controller's side) and ServoBoard (an emulated board). The layouts, the
// session rules and the checks are stated in ups/runtime.hpp, above the declarations.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "ups/drivers.hpp"

namespace ups::rt {

// ---- the wire format: explicit little-endian, whatever the host ----

namespace {

class Writer {
 public:
  template <class T>
  void put(T v) {
    using U = std::make_unsigned_t<T>;
    U u = static_cast<U>(v);
    for (std::size_t k = 0; k < sizeof(T); ++k) buf.push_back(static_cast<unsigned char>(u >> (8 * k) & 0xffu));
  }
  std::vector<unsigned char> buf;
};

class Reader {
 public:
  Reader(const unsigned char* p, std::size_t n) : p_(p), n_(n) {}
  template <class T>
  bool get(T& v) {
    if (at_ + sizeof(T) > n_) return false;
    using U = std::make_unsigned_t<T>;
    U u = 0;
    for (std::size_t k = 0; k < sizeof(T); ++k) u = static_cast<U>(u | static_cast<U>(U{p_[at_ + k]} << (8 * k)));
    v = static_cast<T>(u);
    at_ += sizeof(T);
    return true;
  }
  std::size_t left() const { return n_ - at_; }

 private:
  const unsigned char* p_;
  std::size_t n_, at_ = 0;
};

/// The magic and the version, common to every version's header.
wire::Decoded decode_head(Reader& r, std::uint32_t magic, std::uint32_t v1_magic, std::uint16_t& version) {
  std::uint32_t m = 0;
  if (!r.get(m)) return wire::Decoded::NotOurs;
  if (m == v1_magic) return wire::Decoded::Version1;
  if (m != magic || !r.get(version)) return wire::Decoded::NotOurs;
  return version == wire::kVersion ? wire::Decoded::Ok : wire::Decoded::OtherVersion;
}

}  // namespace

namespace wire {

std::vector<unsigned char> encode(const Request& r) {
  Writer w;
  w.buf.reserve(kRequestHeader + 6 * r.target.size());
  w.put(kRequestMagic);
  w.put(r.version);
  w.put(r.flags);
  w.put(r.nonce);
  w.put(r.seq);
  w.put(r.outputs);
  w.put(r.tick);
  w.put(static_cast<std::uint16_t>(r.target.size()));
  w.put(std::uint16_t{0});
  for (std::size_t i = 0; i < r.target.size(); ++i) {
    w.put(r.target[i]);
    w.put(i < r.feedforward.size() ? r.feedforward[i] : std::int16_t{0});
  }
  return w.buf;
}

std::vector<unsigned char> encode(const Answer& a) {
  Writer w;
  w.buf.reserve(kAnswerHeader + 4 * a.measured.size());
  w.put(kAnswerMagic);
  w.put(a.version);
  w.put(a.status);
  w.put(a.nonce);
  w.put(a.seq);
  w.put(a.inputs);
  w.put(a.outputs);
  w.put(static_cast<std::uint16_t>(a.measured.size()));
  w.put(a.tripped_axis);
  for (std::int32_t m : a.measured) w.put(m);
  return w.buf;
}

Decoded decode(const unsigned char* p, std::size_t n, Request& r) {
  Reader in(p, n);
  const Decoded head = decode_head(in, kRequestMagic, kV1RequestMagic, r.version);
  if (head != Decoded::Ok) return head;
  std::uint16_t axes = 0, reserved = 0;
  if (!in.get(r.flags) || !in.get(r.nonce) || !in.get(r.seq) || !in.get(r.outputs) || !in.get(r.tick) ||
      !in.get(axes) || !in.get(reserved))
    return Decoded::Malformed;
  if (in.left() != 6u * axes) return Decoded::Malformed;
  r.target.resize(axes);
  r.feedforward.resize(axes);
  for (std::size_t i = 0; i < axes; ++i) {
    in.get(r.target[i]);
    in.get(r.feedforward[i]);
  }
  return Decoded::Ok;
}

Decoded decode(const unsigned char* p, std::size_t n, Answer& a) {
  Reader in(p, n);
  const Decoded head = decode_head(in, kAnswerMagic, kV1AnswerMagic, a.version);
  if (head != Decoded::Ok) return head;
  std::uint16_t axes = 0;
  if (!in.get(a.status) || !in.get(a.nonce) || !in.get(a.seq) || !in.get(a.inputs) || !in.get(a.outputs) ||
      !in.get(axes) || !in.get(a.tripped_axis))
    return Decoded::Malformed;
  if (in.left() != 4u * axes) return Decoded::Malformed;
  a.measured.resize(axes);
  for (auto& m : a.measured) in.get(m);
  return Decoded::Ok;
}

}  // namespace wire

namespace {

sockaddr_in loopback_or(const std::string& host, int port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) a.sin_addr.s_addr = 0;
  return a;
}

std::string address(const sockaddr_in& a) {
  char buf[INET_ADDRSTRLEN] = "?";
  inet_ntop(AF_INET, &a.sin_addr, buf, sizeof buf);
  return std::string(buf) + ":" + std::to_string(ntohs(a.sin_port));
}

bool same_peer(const sockaddr_in& a, const sockaddr_in& b) {
  return a.sin_addr.s_addr == b.sin_addr.s_addr && a.sin_port == b.sin_port;
}

std::string at_tick(long tick) { return tick < 0 ? "at the start" : "at tick " + std::to_string(tick); }

}  // namespace

// ---- NetDriver ----

NetDriver::NetDriver(const kin::RobotInfo& info, std::vector<AxisDynamics> model, const std::string& host, int port,
                     int timeout_ms)
    : info_(info), model_(std::move(model)), where_(host + ":" + std::to_string(port)), timeout_ms_(timeout_ms),
      plausible_(info), measured_(Vec::Zero(static_cast<int>(info.actuators.size()))) {
  const sockaddr_in a = loopback_or(host, port);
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
    const auto bytes = wire::encode(bye);
    (void)::send(fd_, bytes.data(), bytes.size(), 0);
  }
  close(fd_);
}

void NetDriver::set_output(int n, bool on) {
  if (n < 1 || n > 32) throw DriverError("output " + std::to_string(n) + " is beyond the board's outputs 1 to 32");
  if (on) outputs_ |= 1u << (n - 1);   // I/O n is bit n − 1
  else outputs_ &= ~(1u << (n - 1));
}

void NetDriver::start(const Vec& q) {
  if (nonce_ == 0) {   // the session's nonce: random, never 0
    std::random_device rd;
    while (nonce_ == 0) nonce_ = static_cast<std::uint64_t>(rd()) << 32 ^ rd();
  }
  exchange(-1, q, nullptr, true);
}

void NetDriver::send(const Command& c) { exchange(c.tick, c.q, &c.feedforward, false); }

void NetDriver::exchange(long tick, const Vec& q, const Vec* ff, bool start) {
  using Kind = DriverFault::Kind;
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  const std::string board = "driver: the board at " + where_;
  if (nonce_ == 0)
    throw DriverFault(Kind::Protocol, tick, -1, board + ": a set point " + at_tick(tick) + " before the session's start");
  wire::Request req;
  req.flags = start ? wire::kStart : 0;
  req.nonce = nonce_;
  req.seq = ++seq_;
  req.outputs = outputs_;
  req.tick = tick < 0 ? 0 : tick;
  req.target.resize(n);
  req.feedforward.resize(n);
  for (int i = 0; i < n; ++i) {
    req.target[i] = to_counts(acts[i], q[i]);
    const double f = ff && ff->size() == n ? (*ff)[i] : 0.0;
    req.feedforward[i] = to_dac(f, model_.empty() ? 0.0 : model_[i].force_limit);
  }
  const std::vector<unsigned char> bytes = wire::encode(req);
  const long dropped_before = dropped_;
  for (int attempt = 0; attempt < 3; ++attempt) {
    if (attempt > 0) ++retransmissions_;   // the same request: the board answers it from its cache
    if (::send(fd_, bytes.data(), bytes.size(), 0) < 0 && errno != ECONNREFUSED)
      throw DriverFault(Kind::LinkLost, tick, -1, board + ": sending failed: " + std::strerror(errno));
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms_);
    for (;;) {
      const int left = static_cast<int>(
          std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now()).count());
      if (left <= 0) break;
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, left) <= 0) break;
      unsigned char buf[2048];
      const ssize_t got = recv(fd_, buf, sizeof buf, 0);
      if (got < 0) break;   // e.g. ECONNREFUSED: nobody listens; try again, then give up
      wire::Answer ans;
      const wire::Decoded d = wire::decode(buf, static_cast<std::size_t>(got), ans);
      // Another version can only be told at the session's first start: later, a datagram
      // without this request's nonce and seq is never believed.
      const bool first = start && seq_ == 1;
      if (d == wire::Decoded::Version1 && first)
        throw DriverFault(Kind::Protocol, tick, -1,
                          board + " speaks protocol version 1 (no sessions); this controller speaks version " +
                              std::to_string(wire::kVersion) + ": update the board");
      if (d == wire::Decoded::OtherVersion && first)
        throw DriverFault(Kind::Protocol, tick, -1,
                          board + " speaks protocol version " + std::to_string(ans.version) +
                              "; this controller speaks version " + std::to_string(wire::kVersion));
      if (d != wire::Decoded::Ok || ans.nonce != nonce_ || ans.seq != req.seq) {
        ++dropped_;   // not the answer to this request: stray, out of the session, or late
        continue;
      }
      if (ans.status & wire::kBadVersion)
        throw DriverFault(Kind::Protocol, tick, -1, board + " does not speak protocol version " +
                                                        std::to_string(wire::kVersion));
      if (ans.status & wire::kRefused)
        throw DriverFault(Kind::Refused, tick, -1,
                          board + " refused the session: it is in another controller's session (a new one may "
                                  "start once that one ends, or has had no request for the board's takeover time: "
                                  "upsboard --takeover, 2 s by default)");
      if ((ans.status & wire::kBadRequest) || static_cast<int>(ans.measured.size()) != n)
        throw DriverFault(Kind::Protocol, tick, -1,
                          board + " cannot follow the request: it has " + std::to_string(ans.measured.size()) +
                              " axes, the robot " + std::to_string(n));
      inputs_ = ans.inputs;
      board_outputs_ = ans.outputs;
      if (ans.status & wire::kTripped) {
        std::string which;
        const int axis = ans.tripped_axis >= 1 && ans.tripped_axis <= n ? ans.tripped_axis - 1 : -1;
        if (axis >= 0)
          which = ": actuator " + std::to_string(axis + 1) + " (" + acts[axis].name + ") measured " +
                  describe_counts(acts[axis], ans.measured[axis] / counts_per_internal(acts[axis])) +
                  ", commanded " + describe_counts(acts[axis], q[axis]);
        throw DriverFault(Kind::BoardTripped, tick, axis,
                          board + " reports a servo trip " + at_tick(tick) + which +
                              "; its amplifiers are off and the brakes hold the arm until a new session");
      }
      if (start) plausible_.reset();
      if (auto f = plausible_.check(tick, ans.measured))
        throw DriverFault(f->kind, f->tick, f->axis, board + ": " + f->what());
      for (int i = 0; i < n; ++i) measured_[i] = ans.measured[i] / counts_per_internal(acts[i]);
      return;
    }
  }
  std::string msg = "driver: no answer from the board at " + where_ + " to 3 requests (" + std::to_string(timeout_ms_) +
                    " ms each) " + at_tick(tick);
  if (dropped_ > dropped_before)
    msg += "; " + std::to_string(dropped_ - dropped_before) + " datagrams that were not the answer were dropped";
  if (seq_ == 1) msg += " (is a board of protocol version " + std::to_string(wire::kVersion) + " listening there?)";
  throw DriverFault(Kind::LinkLost, tick, -1, msg);
}

// ---- ServoBoard ----

ServoBoard::ServoBoard(const kin::RobotInfo& info, int port, double takeover_seconds)
    : ServoBoard(info, nullptr, port, takeover_seconds) {}

ServoBoard::ServoBoard(const kin::Robot& robot, int port, double takeover_seconds)
    : ServoBoard(robot.info(), &robot, port, takeover_seconds) {}

ServoBoard::ServoBoard(const kin::RobotInfo& info, const kin::Robot* robot, int port, double takeover_seconds)
    : info_(info), servo_(robot ? ServoEmulator(*robot) : ServoEmulator(info)), takeover_(takeover_seconds) {
  fd_ = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) throw DriverError("board: cannot open a UDP socket: " + std::string(std::strerror(errno)));
  sockaddr_in a = loopback_or("127.0.0.1", port);
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    close(fd_);
    throw DriverError("board: cannot listen on 127.0.0.1:" + std::to_string(port) + ": " + why);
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
  s.other_version = stats_.other_version;
  return s;
}

void ServoBoard::serve(double idle_seconds) {
  using clk = std::chrono::steady_clock;
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  const int samples = std::max(1, static_cast<int>(std::lround(info_.timing.tick_ms / info_.timing.servo_ms)));
  const double dt = info_.timing.servo_ms / 1000.0;
  auto log = [&](const std::string& line) {
    if (log_) log_(line);
  };
  struct Session {
    bool live = false;
    std::uint64_t nonce = 0;
    sockaddr_in peer{};
    std::uint32_t last_seq = 0;
    std::vector<unsigned char> answer;   // the answer to last_seq, for a retransmission
    clk::time_point last;                // the last request of the session
  } session;
  bool told_v1 = false;
  auto last = clk::now();   // the last request of any session, for `idle_seconds`
  auto reply = [&](const std::vector<unsigned char>& bytes, const sockaddr_in& to) {
    sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  };
  // Runs one request of the session (`fresh`: the start that opened it) and answers it.
  auto execute = [&](const wire::Request& r, bool fresh) {
    wire::Answer ans;
    ans.nonce = r.nonce;
    ans.seq = r.seq;
    const bool was_tripped = servo_.fault().has_value();
    if (r.flags & wire::kEnd) {
      // The end of the session: nothing to follow, no cycle.
    } else if (static_cast<int>(r.target.size()) != n) {
      ans.status |= wire::kBadRequest;   // a request it cannot follow
    } else if ((r.flags & wire::kStart) && (fresh || !was_tripped)) {
      Vec q(n);
      for (int i = 0; i < n; ++i) q[i] = r.target[i] / counts_per_internal(acts[i]);
      servo_.start(q);   // re-seat the servos there (a new session clears a trip)
      for (int k = 0; k < 32; ++k) servo_.set_output(k + 1, r.outputs >> k & 1u);   // I/O n is bit n − 1
    } else if (!was_tripped && !(r.flags & wire::kStart)) {
      for (int k = 0; k < 32; ++k) servo_.set_output(k + 1, r.outputs >> k & 1u);   // I/O n is bit n − 1
      servo_.send_counts(r.tick, r.target.data(), r.feedforward.data());   // counts and DAC values as sent
      for (int s = 0; s < samples; ++s) servo_.clock(dt);   // one trajectory cycle
    }
    // (Tripped: no set point is followed, no output driven, no cycle run.)
    if (servo_.fault()) {
      ans.status |= wire::kTripped;
      ans.tripped_axis = static_cast<std::uint16_t>(servo_.fault_axis() + 1);
      if (!was_tripped) log("servos tripped at tick " + std::to_string(r.tick) + ": " + servo_.fault()->what());
    }
    for (int k = 0; k < 32; ++k) {
      if (servo_.input(k + 1)) ans.inputs |= 1u << k;
      if (servo_.output(k + 1)) ans.outputs |= 1u << k;
    }
    const Vec m = servo_.measured();
    ans.measured.resize(n);
    for (int i = 0; i < n; ++i) ans.measured[i] = to_counts(acts[i], m[i]);
    if (!(r.flags & wire::kEnd)) ++stats_.executed;
    return wire::encode(ans);
  };

  while (!stop_) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, 50) <= 0) {
      if (idle_seconds > 0 && std::chrono::duration<double>(clk::now() - last).count() > idle_seconds) return;
      continue;
    }
    unsigned char buf[2048];
    sockaddr_in from{};
    socklen_t flen = sizeof from;
    const ssize_t got = recvfrom(fd_, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&from), &flen);
    if (got <= 0 || flen != sizeof from || from.sin_family != AF_INET) continue;
    wire::Request r;
    switch (wire::decode(buf, static_cast<std::size_t>(got), r)) {
      case wire::Decoded::Ok: break;
      case wire::Decoded::Version1:
        ++stats_.other_version;   // no answer: a version-1 controller would take it for its own
        if (!told_v1)
          log("a protocol version 1 request from " + address(from) + ", ignored: this board speaks version " +
              std::to_string(wire::kVersion) + " (sessions); update the controller");
        told_v1 = true;
        continue;
      case wire::Decoded::OtherVersion: {
        ++stats_.other_version;
        log("a protocol version " + std::to_string(r.version) + " request from " + address(from) +
            ": this board speaks version " + std::to_string(wire::kVersion));
        wire::Answer ans;
        ans.status = wire::kBadVersion;
        reply(wire::encode(ans), from);
        continue;
      }
      case wire::Decoded::NotOurs:
      case wire::Decoded::Malformed: ++stats_.malformed; continue;
    }
    const auto now = clk::now();
    if (session.live && r.nonce == session.nonce && same_peer(from, session.peer)) {
      if (r.seq == session.last_seq) {   // the controller did not get the answer: the same again
        ++stats_.retransmitted;
        reply(session.answer, from);
      } else if (r.seq == session.last_seq + 1) {
        session.answer = execute(r, false);
        session.last_seq = r.seq;
        reply(session.answer, from);
        if (r.flags & wire::kEnd) {
          session.live = false;
          ++stats_.ended;
          log("session of " + address(from) + " ended");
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
    const double idle = session.live ? std::chrono::duration<double>(now - session.last).count() : 0.0;
    if (session.live && idle < takeover_) {
      ++stats_.refused;
      log("a start from " + address(from) + " refused: in session with " + address(session.peer));
      wire::Answer ans;
      ans.status = wire::kRefused;
      ans.nonce = r.nonce;
      ans.seq = r.seq;
      reply(wire::encode(ans), from);
      continue;
    }
    if (static_cast<int>(r.target.size()) != n) {   // cannot be followed: no session
      ++stats_.malformed;
      wire::Answer ans;
      ans.status = wire::kBadRequest;
      ans.nonce = r.nonce;
      ans.seq = r.seq;
      ans.measured.assign(n, 0);
      reply(wire::encode(ans), from);
      continue;
    }
    log(session.live ? "session of " + address(session.peer) + " taken over by " + address(from) + " after " +
                           std::to_string(idle).substr(0, 4) + " s without a request"
                     : "session opened by " + address(from));
    session.live = true;
    session.nonce = r.nonce;
    session.peer = from;
    session.last_seq = r.seq;
    session.answer = execute(r, true);
    session.last = last = now;
    ++stats_.sessions;
    reply(session.answer, from);
  }
}

}  // namespace ups::rt

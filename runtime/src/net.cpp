// The servo-board protocol over UDP (docs/driver-protocol.md): NetDriver, the controller's
// side, and ServoBoard, an emulated board. Little-endian; one request and one answer per
// trajectory cycle.
//
//   request  (controller → board): u32 magic "UPSq", u32 seq, i64 tick, u16 n, u16 flags
//            (bit 0: start — the arm stands here, reset the servos), u32 outputs,
//            n × { i32 target counts, i16 feedforward DAC counts }
//   answer   (board → controller): u32 magic "UPSa", u32 seq (echoed), u16 n, u16 status
//            (bit 0: fault), u32 inputs, n × i32 measured counts
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <vector>

#include "ups/runtime.hpp"

namespace ups::rt {

namespace {

constexpr std::uint32_t kRequest = 0x71535055;   // "UPSq"
constexpr std::uint32_t kAnswer = 0x61535055;    // "UPSa"
constexpr std::uint16_t kStart = 1;

class Writer {
 public:
  template <class T>
  void put(T v) {
    const std::size_t at = buf.size();
    buf.resize(at + sizeof(T));
    std::memcpy(buf.data() + at, &v, sizeof(T));   // the machines we target are little-endian
  }
  std::vector<unsigned char> buf;
};

class Reader {
 public:
  Reader(const unsigned char* p, std::size_t n) : p_(p), n_(n) {}
  template <class T>
  bool get(T& v) {
    if (at_ + sizeof(T) > n_) return false;
    std::memcpy(&v, p_ + at_, sizeof(T));
    at_ += sizeof(T);
    return true;
  }

 private:
  const unsigned char* p_;
  std::size_t n_, at_ = 0;
};

double counts_per_internal(const kin::ActuatorSpec& a) {
  return a.unit == kin::Unit::Degree ? a.counts_per_unit * 180.0 / kin::kPi : a.counts_per_unit;
}

std::int32_t to_counts(const kin::ActuatorSpec& a, double q) {
  return static_cast<std::int32_t>(std::lround(q * counts_per_internal(a)));
}

std::int16_t to_dac(double f, double limit) {
  if (!(limit > 0)) return 0;
  return static_cast<std::int16_t>(std::lround(std::clamp(f / limit, -1.0, 1.0) * 32767.0));
}

sockaddr_in loopback_or(const std::string& host, int port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) a.sin_addr.s_addr = 0;
  return a;
}

}  // namespace

// ---- NetDriver ----

NetDriver::NetDriver(const kin::RobotInfo& info, std::vector<AxisDynamics> model, const std::string& host, int port,
                     int timeout_ms)
    : info_(info), model_(std::move(model)), where_(host + ":" + std::to_string(port)), timeout_ms_(timeout_ms),
      measured_(Vec::Zero(static_cast<int>(info.actuators.size()))) {
  const sockaddr_in a = loopback_or(host, port);
  if (a.sin_addr.s_addr == 0 || port <= 0 || port > 65535)
    throw RuntimeFault({}, "driver: '" + where_ + "' is not an IPv4 address and port");
  fd_ = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) throw RuntimeFault({}, "driver: cannot open a UDP socket: " + std::string(std::strerror(errno)));
  if (connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    close(fd_);
    throw RuntimeFault({}, "driver: cannot reach " + where_ + ": " + why);
  }
}

NetDriver::~NetDriver() {
  if (fd_ >= 0) close(fd_);
}

void NetDriver::set_output(int n, bool on) {
  if (n < 1 || n > 32) throw RuntimeFault({}, "output " + std::to_string(n) + " is beyond the board's outputs 1 to 32");
  if (on) outputs_ |= 1u << (n - 1);
  else outputs_ &= ~(1u << (n - 1));
}

void NetDriver::start(const Vec& q) { exchange(0, q, nullptr, true); }

void NetDriver::send(const Command& c) { exchange(c.tick, c.q, &c.feedforward, false); }

void NetDriver::exchange(long tick, const Vec& q, const Vec* ff, bool start) {
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  Writer w;
  const std::uint32_t seq = ++seq_;
  w.put(kRequest);
  w.put(seq);
  w.put(static_cast<std::int64_t>(tick));
  w.put(static_cast<std::uint16_t>(n));
  w.put(static_cast<std::uint16_t>(start ? kStart : 0));
  w.put(outputs_);
  for (int i = 0; i < n; ++i) {
    w.put(to_counts(acts[i], q[i]));
    const double f = ff && ff->size() == n ? (*ff)[i] : 0.0;
    w.put(to_dac(f, model_.empty() ? 0.0 : model_[i].force_limit));
  }
  for (int attempt = 0; attempt < 3; ++attempt) {
    if (::send(fd_, w.buf.data(), w.buf.size(), 0) < 0 && errno != ECONNREFUSED)
      throw RuntimeFault({}, "driver: sending to " + where_ + " failed: " + std::strerror(errno));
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
      Reader r(buf, static_cast<std::size_t>(got));
      std::uint32_t magic, rseq, inputs;
      std::uint16_t rn, status;
      if (!r.get(magic) || magic != kAnswer || !r.get(rseq) || !r.get(rn) || !r.get(status) || !r.get(inputs)) continue;
      if (rseq != seq) continue;   // a late answer to an earlier request
      if (rn != n) throw RuntimeFault({}, "driver: the board at " + where_ + " has " + std::to_string(rn) +
                                              " axes, the robot " + std::to_string(n));
      Vec m(n);
      for (int i = 0; i < n; ++i) {
        std::int32_t c;
        if (!r.get(c)) throw RuntimeFault({}, "driver: a short answer from " + where_);
        m[i] = c / counts_per_internal(acts[i]);
      }
      if (status & 1u) throw DriverFault(DriverFault::Kind::Tripped, "driver: the board at " + where_ + " reports a fault");
      measured_ = m;
      inputs_ = inputs;
      return;
    }
  }
  throw DriverFault(DriverFault::Kind::Lost, "driver: no answer from the board at " + where_ + " to 3 requests (" +
                             std::to_string(timeout_ms_) + " ms each)");
}

// ---- ServoBoard ----

ServoBoard::ServoBoard(const kin::RobotInfo& info, int port) : info_(info), servo_(info) {
  fd_ = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) throw RuntimeFault({}, "board: cannot open a UDP socket: " + std::string(std::strerror(errno)));
  sockaddr_in a = loopback_or("127.0.0.1", port);
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    close(fd_);
    throw RuntimeFault({}, "board: cannot listen on 127.0.0.1:" + std::to_string(port) + ": " + why);
  }
  socklen_t len = sizeof a;
  getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

ServoBoard::~ServoBoard() {
  if (fd_ >= 0) close(fd_);
}

void ServoBoard::serve(double idle_seconds) {
  const auto& acts = info_.actuators;
  const int n = static_cast<int>(acts.size());
  const int samples = std::max(1, static_cast<int>(std::lround(info_.timing.tick_ms / info_.timing.servo_ms)));
  const double dt = info_.timing.servo_ms / 1000.0;
  auto last = std::chrono::steady_clock::now();
  while (!stop_) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, 50) <= 0) {
      if (idle_seconds > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - last).count() > idle_seconds)
        return;
      continue;
    }
    unsigned char buf[2048];
    sockaddr_in from{};
    socklen_t flen = sizeof from;
    const ssize_t got = recvfrom(fd_, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&from), &flen);
    if (got <= 0) continue;
    last = std::chrono::steady_clock::now();
    Reader r(buf, static_cast<std::size_t>(got));
    std::uint32_t magic, seq, outputs;
    std::int64_t tick;
    std::uint16_t rn, flags;
    if (!r.get(magic) || magic != kRequest || !r.get(seq) || !r.get(tick) || !r.get(rn) || !r.get(flags) ||
        !r.get(outputs))
      continue;   // not ours: ignore
    std::uint16_t status = 0;
    Command c;
    c.tick = tick;
    c.q = Vec::Zero(n);
    c.feedforward = Vec::Zero(n);
    bool ok = rn == n;
    for (int i = 0; ok && i < n; ++i) {
      std::int32_t counts;
      std::int16_t dac;
      ok = r.get(counts) && r.get(dac);
      if (!ok) break;
      c.q[i] = counts / counts_per_internal(acts[i]);
      c.feedforward[i] = dac / 32767.0 * servo_.model()[i].force_limit;
    }
    if (!ok) {
      status |= 1u;   // a request it cannot follow: report a fault
    } else {
      for (int k = 0; k < 32; ++k) servo_.set_output(k + 1, outputs >> k & 1u);   // I/O n is bit n − 1
      if (flags & kStart) {
        servo_.start(c.q);
      } else {
        servo_.send(c);
        for (int s = 0; s < samples; ++s) servo_.clock(dt);   // one trajectory cycle
      }
    }
    if (servo_.fault()) status |= 1u;   // the emulated servos have tripped
    ++requests_;
    Writer w;
    w.put(kAnswer);
    w.put(seq);
    w.put(static_cast<std::uint16_t>(n));
    w.put(status);
    std::uint32_t inputs = 0;
    for (int k = 0; k < 32; ++k)
      if (servo_.input(k + 1)) inputs |= 1u << k;
    w.put(inputs);
    const Vec m = servo_.measured();
    for (int i = 0; i < n; ++i) w.put(to_counts(acts[i], m[i]));
    sendto(fd_, w.buf.data(), w.buf.size(), 0, reinterpret_cast<const sockaddr*>(&from), flen);
  }
}

}  // namespace ups::rt

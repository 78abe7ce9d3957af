// Helpers of the board-protocol tests (tests/drivers and tests/runtime): a UDP socket on
// loopback, a board served on a thread, raw requests, a driver clocked by the test, and a
// fault-injecting UDP proxy between a driver and a board.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <string>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "ups/drivers.hpp"

namespace ups::test {

/// The time scale of the tests that run the controller on the clock against a board: 8 × the
/// wall clock, so a trajectory period is 4 ms of wall time — tens of times the loopback
/// round trip, and the same as the other real-time tests.
inline constexpr double kNetScale = 8.0;

/// This thread at the real-time priority the controller's clock and the board use, where
/// the user may (a proxy or a fake board in a test is part of the link: it must keep up).
inline void realtime_priority() {
  sched_param sp{};
  sp.sched_priority = sched_get_priority_min(SCHED_FIFO) + 10;
  (void)pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
}

/// Runs `f` on a thread of its own at a real-time priority just above every normal thread
/// and below the clock's, the board's and the link's, and waits for it. For the planning side
/// of a controller on the clock in a test: until the controller's clock thread no longer
/// waits on the planning thread's lock, a planning thread preempted by a busy machine's other
/// processes while it holds that lock makes the clock late, and a late clock squeezes a
/// cycle's wall time below a round trip to the board.
/// What `f` throws is thrown again here.
template <class F>
void on_planning_thread(F&& f) {
  std::exception_ptr thrown;
  std::thread t([&] {
    sched_param sp{};
    sp.sched_priority = sched_get_priority_min(SCHED_FIFO) + 1;
    (void)pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    try {
      f();
    } catch (...) {
      thrown = std::current_exception();
    }
  });
  t.join();
  if (thrown) std::rethrow_exception(thrown);
}

/// Runs `f` on a thread of its own at that priority, and waits for it: a test that clocks a
/// driver itself stands for the controller's clock thread, and must keep time as it does.
template <class F>
void on_clock_thread(F&& f) {
  std::thread t([&] {
    realtime_priority();
    f();
  });
  t.join();
}

/// A UDP socket on 127.0.0.1 for the tests: a second controller, an intruder, a fake board.
class Udp {
 public:
  Udp() {
    fd_ = socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~Udp() { close(fd_); }
  Udp(const Udp&) = delete;
  Udp& operator=(const Udp&) = delete;
  int port() const { return port_; }
  int fd() const { return fd_; }
  void send_to(int port, const std::vector<unsigned char>& bytes) const {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&a), sizeof a);
  }
  /// The next datagram and the port it came from, or nothing within `ms`.
  std::optional<std::vector<unsigned char>> receive(int ms = 10000, int* from_port = nullptr) const {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, ms) <= 0) return std::nullopt;
    std::vector<unsigned char> buf(2048);
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t got = recvfrom(fd_, buf.data(), buf.size(), 0, reinterpret_cast<sockaddr*>(&from), &len);
    if (got < 0) return std::nullopt;
    buf.resize(static_cast<std::size_t>(got));
    if (from_port) *from_port = ntohs(from.sin_port);
    return buf;
  }

 private:
  int fd_ = -1, port_ = 0;
};

/// A board served on a thread for the length of a test.
struct Served {
  explicit Served(const kin::RobotInfo& info, double takeover = rt::ServoBoard::kTakeoverSeconds,
                  bool loopback = false, double time_scale = 1.0, int watchdog = rt::ServoBoard::kWatchdogPeriods)
      : board(info, rt::ServoBoard::Options{0, takeover, time_scale, watchdog}), thread([this, loopback] {
          board.servo().io().set_loopback(loopback);   // on the board's thread, before it serves
          board.serve();
        }) {}
  /// A board with the robot's own plant (rigid-body with [dynamics]).
  Served(const kin::Robot& robot, const rt::ServoBoard::Options& opt)
      : board(robot, opt), thread([this] { board.serve(); }) {}
  ~Served() { join(); }
  void join() {
    board.stop();
    if (thread.joinable()) thread.join();
  }
  rt::ServoBoard board;
  std::thread thread;
};

/// A board on a thread, with what its servos did sample by sample and its operator lines.
struct Recorded {
  struct Sample {
    std::vector<std::int32_t> target;
    kin::Vec measured;
    bool own;
  };
  explicit Recorded(const kin::RobotInfo& info, double scale = 1.0, int watchdog = 1000, bool loopback = false)
      : board(info, rt::ServoBoard::Options{0, rt::ServoBoard::kTakeoverSeconds, scale, watchdog}) {
    begin(loopback);
  }
  /// A board with the robot's own plant (rigid-body with [dynamics]) carrying `package_lb`.
  Recorded(const kin::Robot& robot, double scale, int watchdog, double package_lb = 0, bool loopback = false)
      : board(robot, rt::ServoBoard::Options{0, rt::ServoBoard::kTakeoverSeconds, scale, watchdog, package_lb}) {
    begin(loopback);
  }
  void begin(bool loopback) {
    board.servo().io().set_loopback(loopback);
    samples.reserve(1 << 15);   // never a reallocation on the board's thread in the middle of a cycle
    board.on_sample([this](const std::vector<std::int32_t>& t, const kin::Vec& m, bool own) {
      std::lock_guard<std::mutex> lock(mu);
      samples.push_back({t, m, own});
    });
    board.on_event([this](const std::string& line) {
      std::lock_guard<std::mutex> lock(mu);
      events.push_back(line);
      cv.notify_all();
    });
    thread = std::thread([this] { board.serve(); });
  }
  ~Recorded() { join(); }
  void join() {
    board.stop();
    if (thread.joinable()) thread.join();
  }
  /// Waits (up to 10 s) for an operator line containing `text`.
  bool wait_for(const std::string& text) {
    std::unique_lock<std::mutex> lock(mu);
    return cv.wait_for(lock, std::chrono::seconds(10), [&] {
      return std::any_of(events.begin(), events.end(), [&](const std::string& e) { return e.find(text) != std::string::npos; });
    });
  }
  rt::ServoBoard board;
  std::mutex mu;
  std::condition_variable cv;
  std::vector<Sample> samples;
  std::vector<std::string> events;
  std::thread thread;
};

/// The wall-clock trajectory period of a robot at a time scale, in µs (what requests carry).
inline std::uint32_t period_us(const kin::RobotInfo& info, double time_scale = 1.0) {
  return static_cast<std::uint32_t>(std::lround(info.timing.tick_ms * 1000.0 / time_scale));
}

/// A request as a controller would send it (a board at time scale 1 by default), with the
/// carriage's block (the default robot's [carriage]) standing at `carriage` counts, or without
/// one.
inline rt::wire::Request request(std::uint64_t nonce, std::uint32_t seq, const std::vector<std::int32_t>& counts,
                                 bool start = false, std::uint32_t outputs = 0, std::uint32_t period = 32000,
                                 std::optional<std::int32_t> carriage = 0) {
  rt::wire::Request r;
  r.nonce = nonce;
  r.seq = seq;
  r.flags = start ? rt::wire::kStart : 0;
  r.outputs = outputs;
  r.tick = seq;
  r.period_us = period;
  r.target = counts;
  r.velocity.assign(counts.size(), 0);
  r.feedforward.assign(counts.size(), 0);
  r.carriage = carriage.has_value();
  r.carriage_target = carriage.value_or(0);
  return r;
}

inline std::vector<std::int32_t> counts_of(const kin::RobotInfo& info, const kin::Vec& q) {
  std::vector<std::int32_t> c;
  for (std::size_t i = 0; i < info.actuators.size(); ++i) c.push_back(rt::to_counts(info.actuators[i], q[static_cast<int>(i)]));
  return c;
}

inline rt::wire::Answer answer_of(const std::vector<unsigned char>& bytes) {
  rt::wire::Answer a;
  rt::wire::decode(bytes.data(), bytes.size(), a);
  return a;
}

/// One request to a board and its answer (a failure of the test when none comes).
inline rt::wire::Answer exchange(Udp& u, int port, const rt::wire::Request& r) {
  u.send_to(port, rt::wire::encode(r));
  const auto got = u.receive();
  EXPECT_TRUE(got);
  return got ? answer_of(*got) : rt::wire::Answer{};
}

/// Where the board seats the servos at a start: the start's counts, back in internal units.
inline kin::Vec seated(const kin::RobotInfo& info, const kin::Vec& q) {
  kin::Vec s(q.size());
  for (int i = 0; i < q.size(); ++i) {
    const auto& a = info.actuators[static_cast<std::size_t>(i)];
    s[i] = rt::to_counts(a, q[i]) / rt::counts_per_internal(a);
  }
  return s;
}

/// One trajectory cycle of a driver the test clocks itself, as the controller does: send,
/// T_t/T_c clock periods, each `period` of wall time apart (time scale 1 by default: 1 ms).
inline void clocked_cycle(rt::MotionDriver& d, const rt::Command& c, const kin::RobotInfo& info,
                          double time_scale = 1.0) {
  const int clocks = static_cast<int>(std::lround(info.timing.tick_ms / info.timing.clock_ms));
  const double dt = info.timing.clock_ms / 1000.0;
  const auto step = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(dt / time_scale));
  auto next = std::chrono::steady_clock::now();
  d.send(c);
  for (int k = 0; k < clocks; ++k) {
    next += step;
    std::this_thread::sleep_until(next);
    d.clock(dt);
  }
}

/// One trajectory cycle of a board driver the test clocks itself, as fast as the board
/// answers and no faster than its period: the set point goes out at `next` (which then moves
/// on by a wall period, or to now when the test is late: never a burst), and the cycle's
/// clock periods run, an eighth of the wall period apart, until the answer is in — or the
/// cycle's T_t/T_c periods end without one (the driver's lost link), four wall periods or more
/// after the send: the test's clock runs slower than the board's, never faster.
inline void answered_cycle(rt::NetDriver& d, const rt::Command& c, const kin::RobotInfo& info, double time_scale,
                           std::chrono::steady_clock::time_point& next) {
  using namespace std::chrono;
  const double Tt = info.timing.tick_ms / 1000.0, Tc = info.timing.clock_ms / 1000.0;
  const int clocks = static_cast<int>(std::lround(Tt / Tc));
  const auto period = duration_cast<steady_clock::duration>(duration<double>(Tt / time_scale));
  std::this_thread::sleep_until(next);
  next = std::max(next + period, steady_clock::now());
  d.send(c);
  for (int k = 0; k < clocks && !d.answered() && !d.fault(); ++k) {
    std::this_thread::sleep_for(period / 8);
    d.clock(Tc);
  }
}

/// Where the motion starts on the wire, for a proxy's or a fake board's fault injection: the
/// controller's clock runs from the start of a real-time run, so how many requests at rest
/// (the seated position's target) pass before the plan comes depends on the machine's load.
/// A fault injected at "the motion's n-th request" lands on the same set point in every run.
/// Fed every request (and answer) in the order its thread sees them.
class MotionStart {
 public:
  /// The request's index counted from the motion's first request (the first whose target
  /// differs from the session's start's, the seated position), or -1 before it (at rest, the
  /// start, or not a request of this protocol).
  long request(const std::vector<unsigned char>& bytes) {
    rt::wire::Request r;
    if (rt::wire::decode(bytes.data(), bytes.size(), r) != rt::wire::Decoded::Ok) return -1;
    return request(r);
  }
  long request(const rt::wire::Request& r) {
    if (r.flags & rt::wire::kStart) {
      seated_ = r.target;
      first_seq_ = 0;
      return -1;
    }
    if (first_seq_ == 0 && !seated_.empty() && r.target != seated_) first_seq_ = r.seq;
    return index(r.seq);
  }
  /// The answer's index in the same count (by its seq: the answer to the motion's n-th request).
  long answer(const std::vector<unsigned char>& bytes) const {
    rt::wire::Answer a;
    if (rt::wire::decode(bytes.data(), bytes.size(), a) != rt::wire::Decoded::Ok) return -1;
    return index(a.seq);
  }
  long index(std::uint32_t seq) const {
    return first_seq_ == 0 || seq < first_seq_ ? -1 : static_cast<long>(seq - first_seq_);
  }

 private:
  std::vector<std::int32_t> seated_;
  std::uint32_t first_seq_ = 0;
};

/// A lost link (the driver's: no answer within the cycle; or the board's: no request within
/// its watchdog's periods, and its own stop). At kNetScale a cycle is 4 ms of wall time: on a
/// machine whose processors are shared beyond their count (the host's other guests, other
/// real-time processes at the clock's priority) a thread of the link may not run for that
/// long, whatever its priority, and the link is lost. That is a legitimate, controlled
/// outcome (the safety tests prove it so); a test about something else checks that the lost
/// run was safe and runs again, up to kLinkAttempts times in all.
inline bool lost_link(const rt::DriverFault& f) {
  return f.kind == rt::DriverFault::Kind::LinkLost || f.kind == rt::DriverFault::Kind::LostLinkStop;
}
inline constexpr int kLinkAttempts = 8;

/// How far apart two positions are, in encoder counts (the largest over the axes).
inline double counts_apart(const kin::RobotInfo& info, const kin::Vec& a, const kin::Vec& b) {
  double worst = 0;
  for (std::size_t i = 0; i < info.actuators.size(); ++i)
    worst = std::max(worst, std::abs(a[static_cast<int>(i)] - b[static_cast<int>(i)]) * rt::counts_per_internal(info.actuators[i]));
  return worst;
}

/// Readings `a[k]` and `b[k]` of two runs, in counts apart; with `squeezed` (a run had cycles
/// the controller's clock squeezed catching up, whose answer came a cycle late: the
/// controller read the one before), the nearer of a reading and its neighbour a tick back.
inline double apart_reading(const kin::RobotInfo& info, const std::vector<kin::Vec>& a, const std::vector<kin::Vec>& b,
                            std::size_t k, bool squeezed) {
  double d = counts_apart(info, a[k], b[k]);
  if (squeezed && k > 0) d = std::min({d, counts_apart(info, a[k], b[k - 1]), counts_apart(info, a[k - 1], b[k])});
  return d;
}

/// Two real-time runs of one motion start it from the seated arm after a lead at rest whose
/// length depends on the machine: the servos, seated at the start, settle under gravity by
/// about a count in the meantime, so what they measure from the motion's first tick on may
/// differ by that much (and no more: a cycle run twice or skipped, or a set point changed,
/// moves an axis by many counts).
inline constexpr double kSettlingCounts = 2.0;

/// The cycles from the motion's first on: `targets` (one per board cycle for the controller)
/// without the leading ones at the seated position (the first's).
inline std::vector<std::vector<std::int32_t>> from_motion(const std::vector<std::vector<std::int32_t>>& targets) {
  std::size_t k = 0;
  while (k < targets.size() && targets[k] == targets.front()) ++k;
  return {targets.begin() + static_cast<long>(k), targets.end()};
}

/// A fault-injecting UDP proxy between a driver and a board, deterministic from its seed:
/// the driver talks to port(), the proxy to the board. Every datagram in either direction
/// goes through `fate`, which may flip bits, drop it, send it twice, hold it back for the
/// next datagram of that direction (reordering) or for a number of milliseconds (delay), or
/// send an earlier one again (replay). It runs at real-time priority, as the link it stands
/// for.
class Proxy {
 public:
  enum class Dir { Request, Answer };
  struct Action {
    std::vector<int> flip_bits;   // bit positions (from the datagram's first byte's bit 0) to flip
    bool drop = false;
    bool duplicate = false;
    bool hold = false;            // send after the next datagram of this direction
    int delay_ms = 0;
    int replay = 0;               // also send the datagram this many datagrams back (0: none)
    bool recompute_crc = false;   // after the flips, a valid CRC again (a peer that lies, not the wire)
  };
  /// Index: the datagram's number in its direction (from 0).
  using Fate = std::function<Action(Dir, long index, const std::vector<unsigned char>&)>;

  Proxy(int board_port, Fate fate) : board_(board_port), fate_(std::move(fate)), thread_([this] { loop(); }) {}
  ~Proxy() {
    done_ = true;
    thread_.join();
  }
  int port() const { return front_.port(); }
  long count(Dir d) const { return d == Dir::Request ? n_req_ : n_ans_; }

 private:
  struct Timed {
    std::chrono::steady_clock::time_point at;
    Dir dir;
    std::vector<unsigned char> bytes;
  };
  void out(Dir d, const std::vector<unsigned char>& b) {
    if (d == Dir::Request) back_.send_to(board_, b);
    else if (driver_port_) front_.send_to(driver_port_, b);
  }
  void handle(Dir d, std::vector<unsigned char> b) {
    const long index = d == Dir::Request ? n_req_++ : n_ans_++;
    auto& history = d == Dir::Request ? req_history_ : ans_history_;
    history.push_back(b);
    Action a = fate_(d, index, b);
    for (int bit : a.flip_bits)
      if (bit >= 0 && static_cast<std::size_t>(bit / 8) < b.size()) b[static_cast<std::size_t>(bit / 8)] ^= static_cast<unsigned char>(1u << (bit % 8));
    if (a.recompute_crc && b.size() >= 4) {
      const std::uint32_t c = rt::wire::crc32c(b.data(), b.size() - 4);
      for (int k = 0; k < 4; ++k) b[b.size() - 4 + k] = static_cast<unsigned char>(c >> (8 * k));
    }
    auto& held = d == Dir::Request ? held_req_ : held_ans_;
    if (a.drop) return;
    if (a.delay_ms > 0) {
      timed_.push_back({std::chrono::steady_clock::now() + std::chrono::milliseconds(a.delay_ms), d, b});
      return;
    }
    if (a.hold) {
      held.push_back(b);
      return;
    }
    out(d, b);
    if (a.duplicate) out(d, b);
    for (auto& h : held) out(d, h);
    held.clear();
    if (a.replay > 0 && static_cast<long>(history.size()) > a.replay) out(d, history[history.size() - 1 - a.replay]);
  }
  void loop() {
    realtime_priority();
    while (!done_) {
      pollfd p[2] = {{front_.fd(), POLLIN, 0}, {back_.fd(), POLLIN, 0}};
      int wait = 5;
      if (!timed_.empty()) wait = 1;
      if (poll(p, 2, wait) > 0) {
        int from = 0;
        if (p[0].revents & POLLIN)
          if (auto b = front_.receive(0, &from)) {
            driver_port_ = from;
            handle(Dir::Request, std::move(*b));
          }
        if (p[1].revents & POLLIN)
          if (auto b = back_.receive(0)) handle(Dir::Answer, std::move(*b));
      }
      const auto now = std::chrono::steady_clock::now();
      for (auto it = timed_.begin(); it != timed_.end();) {
        if (it->at <= now) {
          out(it->dir, it->bytes);
          it = timed_.erase(it);
        } else {
          ++it;
        }
      }
    }
  }
  Udp front_, back_;
  int board_;
  Fate fate_;
  std::atomic<bool> done_{false};
  std::atomic<long> n_req_{0}, n_ans_{0};
  int driver_port_ = 0;
  std::vector<std::vector<unsigned char>> req_history_, ans_history_, held_req_, held_ans_;
  std::deque<Timed> timed_;
  std::thread thread_;
};

}  // namespace ups::test

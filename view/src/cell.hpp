// Internal: the cell behind the cell view — one session on a robot and a driver, in real
// time, that runs the program and the pendant's jogs one at a time on a worker thread (the
// planning task), and hands every set point from the clock thread to the server through a
// lock-free ring. No HTTP, no JSON here: server.cpp is the only file that sees the wire.
//
// Threads. The worker is the session's planning thread: it alone calls the controller's
// planning calls (run_kept, commanded, report, clear_stop), and after each run it keeps what
// the server may ask for (where the arm rests, the run's segments) under the cell's lock. The
// server's thread and the clock thread touch the run only through the session's interface
// beside the run (Session::state, pause, resume, stop: no lock, no wait); the clock thread's
// on_tick copies the set point into the ring and nothing else.
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/session.hpp"

namespace ups::view {

/// One trajectory tick as the clock thread hands it over: plain arrays, no allocation.
struct TickSample {
  long tick = 0;
  int segment = 0;      // 1-based segment of the run it belongs to, 0 at rest
  bool blending = false;
  int run = 0;          // which run (program or jog) it belongs to, counted from 1
  int line = 0;         // the program line of the motion in progress (the core's snapshot)
  int n = 0;            // actuators
  double q[kin::kMaxAxes], qd[kin::kMaxAxes], qdd[kin::kMaxAxes], m[kin::kMaxAxes];
  /// The carriage (Eq. 23's b_z; a robot with [carriage]): its set point and where the driver
  /// measured it (in); the arm's base stands c above [base].
  double c = 0, mc = 0;
};

/// A single-producer single-consumer ring of fixed capacity, preallocated: push never blocks
/// or allocates (a full ring drops the sample and counts it), pop is the consumer's.
template <class T, std::size_t N>
class SpscRing {
  static_assert((N & (N - 1)) == 0, "N must be a power of two");

 public:
  bool push(const T& v) {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_.load(std::memory_order_acquire) == N) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    buf_[h & (N - 1)] = v;
    head_.store(h + 1, std::memory_order_release);
    return true;
  }
  bool pop(T& v) {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    if (head_.load(std::memory_order_acquire) == t) return false;
    v = buf_[t & (N - 1)];
    tail_.store(t + 1, std::memory_order_release);
    return true;
  }
  long dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  std::array<T, N> buf_{};
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
  std::atomic<long> dropped_{0};
};

enum class JogSpace { Actuator, Joint, Cartesian };

/// A jog of the pendant: one axis of one space (Cartesian: 0..5 = x, y, z, rx, ry, rz), one
/// direction, a step (external units: in or deg) or continuous until released, at a fraction
/// of the robot's speed.
struct JogRequest {
  JogSpace space = JogSpace::Actuator;
  int axis = 0;
  int dir = 1;
  bool continuous = false;
  double step = 1.0;
  double fraction = 0.2;
};

/// What the cell is doing, for the page's status line.
struct CellStatus {
  bool busy = false;
  std::string job;             // "run", "jog" or "" (idle)
  int run = 0;                 // the run in progress or the last one
  bool paused = false;
  bool faulted = false;
  std::string outcome;         // how the last run ended ("" while it runs)
  int exit = 0;                // its exit code (session::Exit)
  std::string stop;            // the stop's reason and program line, when it was stopped
  std::string output;          // the program's prints so far (the last 64 KiB)
  long dropped = 0;            // ticks the ring dropped (the server fell behind)
};

class Cell {
 public:
  struct Config {
    double time_scale = 1.0;
    std::string script;       // the program the page runs ("" : none)
    std::string positions;    // where `teach` writes
    std::size_t memory_limit_mib = session::Options::kDefaultMemoryMiB;   // the program's values (0: unbounded)
  };
  Cell(const kin::Robot& robot, session::Drivers& drivers, Config cfg, const std::atomic<int>* signal);
  ~Cell();
  Cell(const Cell&) = delete;
  Cell& operator=(const Cell&) = delete;

  /// The next tick the clock thread handed over (the server thread only).
  bool pop(TickSample& s) { return ring_.pop(s); }

  // Commands; each returns "" when accepted, else why not.
  std::string run_program();
  std::string jog(const JogRequest& j);
  /// Ends a continuous jog: a controlled stop (nothing when no jog runs).
  void jog_release();
  void stop();     // a controlled stop of whatever moves (any client may)
  void pause();    // feed hold
  void resume();
  std::string teach(const std::string& name);

  CellStatus status() const;
  /// Where the arm stands at rest: where the last run left it (while a run is in progress,
  /// where it started; its set points come through pop()).
  kin::Vec commanded() const;
  /// The segments of the last run that has ended (of the last 1000 the controller keeps).
  std::vector<rt::SegmentReport> segments() const;
  const Config& config() const { return cfg_; }
  const kin::Robot& robot() const { return robot_; }
  /// The program's text ("" without one).
  std::string program_text() const;
  /// Bring the arm to rest and end the worker (SIGINT, the server's end).
  void shutdown();

 private:
  std::string submit(const std::string& kind, std::function<session::Outcome()> job);
  std::string jog_program(const JogRequest& j) const;
  void worker();

  const kin::Robot& robot_;
  session::Drivers& drivers_;
  Config cfg_;
  struct Prints;
  std::unique_ptr<Prints> prints_;
  std::unique_ptr<std::ostream> prints_stream_;
  std::unique_ptr<session::Session> session_;
  SpscRing<TickSample, 4096> ring_;
  std::atomic<int> run_{0};

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::function<session::Outcome()> job_;
  std::string job_kind_;
  bool busy_ = false, quit_ = false;
  std::string outcome_, stop_;
  int exit_ = 0;
  kin::Vec rest_q_;                        // where the last run left the arm
  std::vector<rt::SegmentReport> segs_;    // the last run's segments
  std::thread worker_;
};

}  // namespace ups::view

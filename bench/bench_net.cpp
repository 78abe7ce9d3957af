// Servo-board protocol benchmarks: the checks the controller makes on every answer (the
// wire codec — into a new vector, as version 2 did, and into the driver's own buffer, as it
// does now — the CRC-32C, the plausibility check, the following-error monitor), and one whole
// exchange over loopback UDP with the emulated board (request, one trajectory cycle of 32
// servo samples on 10 axes, answer), which must fit the 32 ms trajectory cycle many times
// over. The exchange is measured as the controller's clock makes it: send(), then clock
// periods that poll without waiting (the thread sleeps between them, as the clock thread
// does), so its CPU time is the driver's own work; wall time includes the board's.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "ups/kinematics.hpp"
#include "ups/drivers.hpp"

using namespace ups;

namespace {

std::vector<std::int32_t> home_counts(const kin::Robot& r) {
  std::vector<std::int32_t> c;
  for (int i = 0; i < r.num_actuators(); ++i)
    c.push_back(static_cast<std::int32_t>(std::lround(r.home()[i] * rt::counts_per_internal(r.info().actuators[i]))));
  return c;
}

void BM_WireEncodeDecodeAnswer(benchmark::State& st) {
  auto robot = kin::default_robot();
  rt::wire::Answer a;
  a.nonce = 0x123456789abcdefULL;
  a.seq = 77;
  a.measured = home_counts(*robot);
  rt::wire::Answer back;
  for (auto _ : st) {
    const auto bytes = rt::wire::encode(a);
    benchmark::DoNotOptimize(rt::wire::decode(bytes.data(), bytes.size(), back));
  }
}
BENCHMARK(BM_WireEncodeDecodeAnswer);

void BM_WireEncodeDecodeAnswerInPlace(benchmark::State& st) {
  auto robot = kin::default_robot();
  rt::wire::Answer a;
  a.nonce = 0x123456789abcdefULL;
  a.seq = 77;
  a.measured = home_counts(*robot);
  rt::wire::Answer back;
  back.measured.reserve(rt::wire::kMaxAxes);
  unsigned char buf[rt::wire::kMaxDatagram];
  for (auto _ : st) {
    const std::size_t n = rt::wire::encode(a, buf, sizeof buf);
    benchmark::DoNotOptimize(rt::wire::decode(buf, n, back));
  }
}
BENCHMARK(BM_WireEncodeDecodeAnswerInPlace);

void BM_Crc32cRequest10(benchmark::State& st) {   // the 144 bytes of a 10-axis request
  unsigned char buf[rt::wire::request_size(10)];
  for (std::size_t i = 0; i < sizeof buf; ++i) buf[i] = static_cast<unsigned char>(i * 37);
  for (auto _ : st) benchmark::DoNotOptimize(rt::wire::crc32c(buf, sizeof buf));
  st.SetBytesProcessed(static_cast<std::int64_t>(st.iterations()) * static_cast<std::int64_t>(sizeof buf));
}
BENCHMARK(BM_Crc32cRequest10);

void BM_Crc32cRequest10Bytewise(benchmark::State& st) {   // the same with the portable table
  unsigned char buf[rt::wire::request_size(10)];
  for (std::size_t i = 0; i < sizeof buf; ++i) buf[i] = static_cast<unsigned char>(i * 37);
  for (auto _ : st) benchmark::DoNotOptimize(rt::wire::crc32c_bytewise(buf, sizeof buf));
  st.SetBytesProcessed(static_cast<std::int64_t>(st.iterations()) * static_cast<std::int64_t>(sizeof buf));
}
BENCHMARK(BM_Crc32cRequest10Bytewise);

void BM_PlausibilityCheck10(benchmark::State& st) {
  auto robot = kin::default_robot();
  rt::PlausibilityCheck check(robot->info());
  auto m = home_counts(*robot);
  long tick = 0;
  for (auto _ : st) {
    m[2] += (tick & 1) ? 10 : -10;
    benchmark::DoNotOptimize(check.check(tick++, m));
  }
}
BENCHMARK(BM_PlausibilityCheck10);

void BM_FollowingErrorMonitor10(benchmark::State& st) {
  auto robot = kin::default_robot();
  rt::FollowingErrorMonitor mon(robot->info());
  const int n = robot->num_actuators();
  rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
  kin::Vec m = robot->home();
  m[2] += 0.001;
  for (auto _ : st) benchmark::DoNotOptimize(mon.check(c, m));
}
BENCHMARK(BM_FollowingErrorMonitor10);

// The board's check of one set point's feedforward, 10 axes (rt::FeedforwardBound): the
// rigid-body model at the set point for the empty arm and payload_max (two actuator models),
// against the decoupled fallback's constant band.
void BM_FeedforwardBoundRigidBody10(benchmark::State& st) {
  auto robot = kin::default_robot();
  const rt::FeedforwardBound bound(*robot);
  const int n = robot->num_actuators();
  kin::Vec q = robot->home(), qd = kin::Vec::Constant(n, 0.1);
  std::vector<std::int16_t> f(static_cast<std::size_t>(n), 0);
  long k = 0;
  for (auto _ : st) {
    q[2] = robot->home()[2] + 1e-3 * static_cast<double>(k++ & 255);   // a new set point each time
    benchmark::DoNotOptimize(bound.check(q, qd, f.data()));
  }
}
BENCHMARK(BM_FeedforwardBoundRigidBody10);

void BM_FeedforwardBoundFallback10(benchmark::State& st) {
  auto robot = kin::default_robot();
  const rt::FeedforwardBound bound(robot->info(), rt::default_dynamics(robot->info()));
  const int n = robot->num_actuators();
  kin::Vec q = robot->home(), qd = kin::Vec::Zero(n);
  std::vector<std::int16_t> f(static_cast<std::size_t>(n), 0);
  for (auto _ : st) benchmark::DoNotOptimize(bound.check(q, qd, f.data()));
}
BENCHMARK(BM_FeedforwardBoundFallback10);

// One trajectory cycle through the protocol, as the clock makes it (the board and the driver
// at time scale 32, a 1 ms period, so that a cycle's wall time is its first clock period):
// NetDriver::send to a ServoBoard on another thread, which runs 32 servo samples of the
// 10-axis emulator and answers; a clock period (1 ms) later the first clock() takes the
// answer and checks it (on a busy machine a later one, 100 µs apart), then the rest of the
// cycle's clock periods, which have nothing left to do. CPU time: the driver's thread.
void BM_LoopbackExchange(benchmark::State& st) {
  auto robot = kin::default_robot();
  const double scale = 32;
  rt::ServoBoard board(robot->info(), rt::ServoBoard::Options{0, 2.0, scale, 1000000});
  std::thread server([&] { board.serve(); });
  {
    rt::NetDriver net(robot->info(), rt::default_dynamics(robot->info()), "127.0.0.1", board.port(), 2000, scale);
    net.start(robot->home());
    const int n = robot->num_actuators();
    rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
    c.feedforward = kin::Vec::Zero(n);
    for (auto _ : st) {
      net.send(c);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      net.clock(0.0);   // a clock period of no robot time: it polls, it never ends the cycle
      while (!net.answered()) {
        std::this_thread::sleep_for(std::chrono::microseconds(100));
        net.clock(0.0);
      }
      for (int k = 0; k < 32; ++k) net.clock(0.001);
      if (net.fault()) {
        st.SkipWithError(net.fault()->what());
        break;
      }
      ++c.tick;
    }
  }
  board.stop();
  server.join();
}
BENCHMARK(BM_LoopbackExchange)->UseRealTime();

// The same exchange with the clock's sleeps left out: the driver's thread polls without a
// pause until the answer is in (its CPU time then includes that spinning: an upper bound of
// the work, without the cost of falling asleep and waking up on a busy machine).
void BM_LoopbackExchangeSpinning(benchmark::State& st) {
  auto robot = kin::default_robot();
  const double scale = 16000;   // a 2 µs period: the pacing law lets any round trip through
  rt::ServoBoard board(robot->info(), rt::ServoBoard::Options{0, 2.0, scale, 1000000});
  std::thread server([&] { board.serve(); });
  long polls = 0;
  {
    rt::NetDriver net(robot->info(), rt::default_dynamics(robot->info()), "127.0.0.1", board.port(), 2000, scale);
    net.start(robot->home());
    const int n = robot->num_actuators();
    rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
    c.feedforward = kin::Vec::Zero(n);
    for (auto _ : st) {
      net.send(c);
      while (!net.answered()) {
        net.clock(0.0);
        ++polls;
      }
      for (int k = 0; k < 32; ++k) net.clock(0.001);
      if (net.fault()) {
        st.SkipWithError(net.fault()->what());
        break;
      }
      ++c.tick;
    }
  }
  st.counters["polls"] = benchmark::Counter(static_cast<double>(polls), benchmark::Counter::kAvgIterations);
  board.stop();
  server.join();
}
BENCHMARK(BM_LoopbackExchangeSpinning)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

// Servo-board protocol benchmarks: the checks the controller makes on every answer (the
// wire codec, the plausibility check, the following-error monitor), and one whole exchange
// over loopback UDP with the emulated board (request, one trajectory cycle of 32 servo
// samples on 10 axes, answer), which must fit the 32 ms trajectory cycle many times over.
#include <benchmark/benchmark.h>

#include <cmath>
#include <thread>

#include "ups/kinematics.hpp"
#include "ups/runtime.hpp"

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

// One trajectory cycle through the protocol: NetDriver::send to a ServoBoard on another
// thread, which runs 32 servo samples of the 10-axis emulator and answers; the driver checks
// the answer. Wall-clock time (the board's thread does the servo work).
void BM_LoopbackExchange(benchmark::State& st) {
  auto robot = kin::default_robot();
  rt::ServoBoard board(robot->info());
  std::thread server([&] { board.serve(); });
  {
    rt::NetDriver net(robot->info(), rt::default_dynamics(robot->info()), "127.0.0.1", board.port(), 2000);
    net.start(robot->home());
    const int n = robot->num_actuators();
    rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
    for (auto _ : st) {
      net.send(c);
      ++c.tick;
    }
  }
  board.stop();
  server.join();
}
BENCHMARK(BM_LoopbackExchange)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

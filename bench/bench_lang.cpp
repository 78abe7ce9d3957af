// Benchmarks of the robot language: compiling a 100,000-line program, the fixed cost of a
// run (a Vm, an empty program), running a recursive fib(30) and a 10^7-step arithmetic loop, and Lua 5.4 (/usr/bin/lua5.4) on the same two
// programs (bench/lua/*.lua) for comparison. Figures: docs/performance.md, "Language".
//
//   build-*/bench/bench_lang --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <sstream>
#include <string>

#include "ups/kinematics.hpp"
#include "ups/lang.hpp"

using namespace ups;

namespace {

/// A Machine that accepts everything and does nothing (the VM's cost alone).
class NullMachine : public lang::Machine {
 public:
  explicit NullMachine(kin::Vec q) : q_(std::move(q)) {}
  void motion(const plan::MotionCommand&) override { ++motions; }
  void sync(const lang::SourceLoc&) override {}
  void dwell(double, const lang::SourceLoc&) override {}
  void set_output(int, bool, const lang::SourceLoc&) override {}
  void wait_input(int, bool, const lang::SourceLoc&) override {}
  kin::Vec here(const lang::SourceLoc&) override { return q_; }
  kin::Vec commanded(const lang::SourceLoc&) override { return q_; }
  long motions = 0;

 private:
  kin::Vec q_;
};

const kin::Robot& robot() {
  static const auto r = kin::default_robot();
  return *r;
}

const char* const kFib =
    "def fib(n)\n"
    "  if n < 2 then return n end\n"
    "  return fib(n - 1) + fib(n - 2)\n"
    "end\n"
    "print fib(30)\n";

const char* const kLoop =
    "def loop(n)\n"
    "  s = 0\n"
    "  for i = 1 to n do\n"
    "    s = s + i * 2 - 1\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "print loop(10000000)\n";

/// 100,000 lines of a plausible robot program: procedures, loops, positions, motion,
/// modal settings, I/O, prints.
std::string big_program() {
  std::string s;
  s.reserve(3'500'000);
  int line = 0;
  for (int block = 0; line < 100'000; ++block) {
    const std::string b = std::to_string(block);
    const std::string blk[] = {
        "# block " + b,
        "def step" + b + "(a, b)",
        "  c = a * 2 + b / 3 - sin(a) * cos(b)",
        "  if c > 10 and not (c > 100) then",
        "    return c - 1",
        "  elif c < 0 then",
        "    return -c",
        "  end",
        "  return c",
        "end",
        "P" + b + " = actuator(5.0, 5.0, 64.5, 0.0, 0.0, 0.0, 1.2, 90.0, 9.8, 9.8)",
        "G" + b + " = trans(rxyz(-10.0, -10.0, 62.6), vect(125, -2, " + std::to_string(block % 50) + "))",
        "speed 0." + std::to_string(1 + block % 9),
        "for i = 1 to 3 step 1 do",
        "  x = step" + b + "(i, " + b + ")",
        "end",
        "move @3 " + std::to_string(10 + block % 60) + ".25",
        "move P" + b,
        "moves G" + b,
        "set output 1 on",
        "print \"block\", " + b + ", x",
    };
    for (const auto& l : blk) {
      if (line++ >= 100'000) break;
      s += l;
      s += '\n';
    }
  }
  return s;
}

void BM_Compile100kLines(benchmark::State& state) {
  const std::string src = big_program();
  for (auto _ : state) {
    auto r = lang::compile_source(src, "big.ups", robot());
    if (!r.program) {
      state.SkipWithError(lang::format(r.errors.front()).c_str());
      break;
    }
    benchmark::DoNotOptimize(r.program);
  }
  state.counters["lines/s"] = benchmark::Counter(100'000.0 * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Compile100kLines)->Unit(benchmark::kMillisecond);

void run_program(benchmark::State& state, const char* src) {
  auto r = lang::compile_source(src, "bench.ups", robot());
  if (!r.program) {
    state.SkipWithError(lang::format(r.errors.front()).c_str());
    return;
  }
  NullMachine m(robot().home());
  std::ostringstream out;
  for (auto _ : state) {
    lang::Vm vm(robot(), m, out);
    vm.run(*r.program);
  }
}

/// The fixed cost of running a program: construct a Vm, compile an empty program, run it.
void BM_EmptyProgram(benchmark::State& state) {
  NullMachine m(robot().home());
  std::ostringstream out;
  for (auto _ : state) {
    lang::Vm vm(robot(), m, out);
    auto r = lang::compile_source("", "empty.ups", robot());
    if (!r.program) {
      state.SkipWithError("the empty program does not compile");
      break;
    }
    vm.run(*r.program);
  }
}
BENCHMARK(BM_EmptyProgram)->Unit(benchmark::kMicrosecond);

void BM_Fib30(benchmark::State& state) { run_program(state, kFib); }
BENCHMARK(BM_Fib30)->Unit(benchmark::kMillisecond);

void BM_Loop1e7(benchmark::State& state) { run_program(state, kLoop); }
BENCHMARK(BM_Loop1e7)->Unit(benchmark::kMillisecond);

/// Lua 5.4 on the same program, timed as a whole process (start-up is about 1 ms).
void run_lua(benchmark::State& state, const char* script) {
  std::string dir = __FILE__;
  dir = dir.substr(0, dir.find_last_of('/'));
  const std::string cmd = "/usr/bin/lua5.4 " + dir + "/lua/" + script + " > /dev/null";
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = std::system(cmd.c_str());
    const auto t1 = std::chrono::steady_clock::now();
    if (rc != 0) {
      state.SkipWithError(("lua5.4 failed: " + cmd).c_str());
      break;
    }
    state.SetIterationTime(std::chrono::duration<double>(t1 - t0).count());
  }
}
void BM_Lua_Fib30(benchmark::State& state) { run_lua(state, "fib.lua"); }
BENCHMARK(BM_Lua_Fib30)->UseManualTime()->Unit(benchmark::kMillisecond);
void BM_Lua_Loop1e7(benchmark::State& state) { run_lua(state, "loop.lua"); }
BENCHMARK(BM_Lua_Loop1e7)->UseManualTime()->Unit(benchmark::kMillisecond);
void BM_Lua_Loop1e7_Float(benchmark::State& state) { run_lua(state, "loop_float.lua"); }
BENCHMARK(BM_Lua_Loop1e7_Float)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

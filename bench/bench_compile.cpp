// Compile time against program length: it must grow linearly, for good programs and for
// bad ones (the compiler keeps its first 20 errors and counts the rest). Each benchmark
// takes N lines as its argument; the time per line (the "per_line" counter) is what must stay
// flat from 10^4 to 10^6 lines. docs/performance.md has the figures.
#include <benchmark/benchmark.h>

#include <string>

#include "ups/kinematics.hpp"
#include "ups/lang.hpp"

namespace {

using namespace ups;

const kin::Robot& robot() {
  static const auto r = kin::default_robot();
  return *r;
}

// N lines of straight-line code: assignments with arithmetic on 50 globals, and numbers
// that are all different (so the constant table grows with the program, up to its limit of
// 65,535 per procedure: the lines are spread over procedures of 10^4 lines each).
std::string good_program(long lines) {
  std::string s;
  s.reserve(static_cast<std::size_t>(lines) * 24);
  for (long i = 0; i < lines; ++i) {
    if (i % 10'000 == 0) {
      if (i > 0) s += "end\n";
      s += "def p" + std::to_string(i / 10'000) + "()\n";
    }
    s += "  x" + std::to_string(i % 50) + " = " + std::to_string(i) + " * 2 + 1\n";
  }
  s += "end\n";
  return s;
}

// N lines, each an error of its own.
std::string bad_program(long lines) {
  std::string s;
  s.reserve(static_cast<std::size_t>(lines) * 12);
  for (long i = 0; i < lines; ++i) s += "x = = " + std::to_string(i) + "\n";
  return s;
}

// The time per line, in seconds (shown with an SI prefix: 500n is 500 ns).
void report(benchmark::State& state, long lines) {
  state.counters["per_line"] = benchmark::Counter(static_cast<double>(lines) * static_cast<double>(state.iterations()),
                                                  benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_CompileGoodLines(benchmark::State& state) {
  const long n = state.range(0);
  const std::string src = good_program(n);
  for (auto _ : state) {
    auto r = lang::compile_source(src, "good.ups", robot());
    if (!r.program) {
      state.SkipWithError(lang::format(r.errors.front()).c_str());
      break;
    }
    benchmark::DoNotOptimize(r.program);
  }
  report(state, n);
}
BENCHMARK(BM_CompileGoodLines)->Arg(10'000)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMillisecond);

void BM_CompileBadLines(benchmark::State& state) {
  const long n = state.range(0);
  const std::string src = bad_program(n);
  for (auto _ : state) {
    auto r = lang::compile_source(src, "bad.ups", robot());
    if (r.program || r.more_errors != n - lang::CompileResult::kMaxErrors) {
      state.SkipWithError("not every line was an error");
      break;
    }
    benchmark::DoNotOptimize(r.errors);
  }
  report(state, n);
}
BENCHMARK(BM_CompileBadLines)->Arg(10'000)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

// Benchmarks of the robot language: compiling a 100,000-line program, the fixed cost of a
// run (a Vm, an empty program), and programs run side by side with Lua 5.4, which is linked
// into this binary (Debian's liblua5.4-dev): the same program in both languages, each
// benchmark timed the same way — one iteration is a fresh interpreter (a lang::Vm; a
// lua_State with its libraries) running the already compiled program (ups: compiled once;
// Lua: the chunk loaded once per state, as luaL_loadstring must) — and compared in CPU time,
// the column Google Benchmark reports as "CPU". Figures and method: docs/performance.md,
// "Language".
//
//   build/bench/bench_lang --benchmark_min_time=1
//
// Pairs (BM_<name> ups, BM_Lua_<name> Lua): Fib30 (calls), Loop1e7 (a 10^7-step loop of
// float arithmetic; Lua's on floats, as ups numbers are doubles, and on integers, its
// fastest), ModIdiv1e6 (% and // in a loop), ListAppendSum1e6 (a list grown by append and
// summed by index and by `for x in`; Lua: a table, `t[#t + 1] = x`, ipairs), StringJoin1e6
// (`s = a + b + a` against `a .. b .. a`), ListIndex1e7 (reads of a list's items).
#include <benchmark/benchmark.h>

#include <sstream>
#include <string>

#include "ups/kinematics.hpp"
#include "ups/lang.hpp"

#ifdef UPS_HAVE_LUA
#include <lua5.4/lua.hpp>
#endif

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

/// One program in both languages; `expect` is what each prints (the check that they agree).
struct Pair {
  const char* ups;
  const char* lua;
  const char* expect;
};

const Pair kFib = {
    "def fib(n)\n"
    "  if n < 2 then return n end\n"
    "  return fib(n - 1) + fib(n - 2)\n"
    "end\n"
    "print fib(30)\n",
    "local function fib(n)\n"
    "  if n < 2 then return n end\n"
    "  return fib(n - 1) + fib(n - 2)\n"
    "end\n"
    "return fib(30.0)\n",
    "832040"};

const Pair kLoop = {
    "def loop(n)\n"
    "  s = 0\n"
    "  for i = 1 to n do\n"
    "    s = s + i * 2 - 1\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "print loop(10000000)\n",
    "local function loop(n)\n"
    "  local s = 0.0\n"
    "  for i = 1.0, n do\n"
    "    s = s + i * 2.0 - 1.0\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "return loop(10000000.0)\n",
    "100000000000000"};

const Pair kLoopInt = {nullptr,
                       "local function loop(n)\n"
                       "  local s = 0\n"
                       "  for i = 1, n do\n"
                       "    s = s + i * 2 - 1\n"
                       "  end\n"
                       "  return s\n"
                       "end\n"
                       "return loop(10000000)\n",
                       "100000000000000"};

const Pair kModIdiv = {
    "def f(n)\n"
    "  s = 0\n"
    "  for i = 1 to n do\n"
    "    s = s + i % 7 + i // 3\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "print f(1000000)\n",
    "local function f(n)\n"
    "  local s = 0.0\n"
    "  for i = 1.0, n do\n"
    "    s = s + i % 7.0 + i // 3.0\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "return f(1000000.0)\n",
    "166669499998"};

const Pair kList = {
    "def f(n)\n"
    "  L = []\n"
    "  for i = 1 to n do\n"
    "    append(L, i)\n"
    "  end\n"
    "  s = 0\n"
    "  for x in L do\n"
    "    s = s + x\n"
    "  end\n"
    "  for i = 1 to len(L) do\n"
    "    s = s + L[i]\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "print f(1000000)\n",
    "local function f(n)\n"
    "  local t = {}\n"
    "  for i = 1.0, n do\n"
    "    t[#t + 1] = i\n"
    "  end\n"
    "  local s = 0.0\n"
    "  for _, x in ipairs(t) do\n"
    "    s = s + x\n"
    "  end\n"
    "  for i = 1, #t do\n"
    "    s = s + t[i]\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "return f(1000000.0)\n",
    "1000001000000"};

const Pair kListIndex = {
    "def f(n)\n"
    "  L = [1, 2, 3, 4, 5, 6, 7, 8]\n"
    "  s = 0\n"
    "  for i = 1 to n do\n"
    "    s = s + L[i % 8 + 1]\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "print f(10000000)\n",
    "local function f(n)\n"
    "  local t = {1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0}\n"
    "  local s = 0.0\n"
    "  for i = 1.0, n do\n"
    "    s = s + t[i % 8.0 + 1.0]\n"
    "  end\n"
    "  return s\n"
    "end\n"
    "return f(10000000.0)\n",
    "45000000"};

const Pair kJoin = {
    "def f(n)\n"
    "  a = \"pallet\"\n"
    "  b = \"-\"\n"
    "  k = 0\n"
    "  for i = 1 to n do\n"
    "    s = a + b + a\n"
    "    k = k + len(s)\n"
    "  end\n"
    "  return k\n"
    "end\n"
    "print f(1000000)\n",
    "local function f(n)\n"
    "  local a, b = \"pallet\", \"-\"\n"
    "  local k = 0.0\n"
    "  for i = 1.0, n do\n"
    "    local s = a .. b .. a\n"
    "    k = k + #s\n"
    "  end\n"
    "  return k\n"
    "end\n"
    "return f(1000000.0)\n",
    "13000000"};

void BM_Compile100kLines(benchmark::State& state);

void run_ups(benchmark::State& state, const Pair& p) {
  auto r = lang::compile_source(p.ups, "bench.ups", robot());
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
  std::string first = out.str().substr(0, out.str().find('\n'));
  if (first != p.expect) state.SkipWithError(("ups printed " + first + ", expected " + p.expect).c_str());
}

#ifdef UPS_HAVE_LUA
void run_lua(benchmark::State& state, const Pair& p) {
  std::string got;
  for (auto _ : state) {
    lua_State* L = luaL_newstate();
    luaL_openlibs(L);
    if (luaL_loadstring(L, p.lua) != LUA_OK || lua_pcall(L, 0, 1, 0) != LUA_OK) {
      state.SkipWithError(lua_tostring(L, -1));
      lua_close(L);
      break;
    }
    const double v = lua_tonumber(L, -1);
    benchmark::DoNotOptimize(v);
    got = std::to_string(static_cast<long long>(v));
    lua_close(L);
  }
  if (!got.empty() && got != p.expect) state.SkipWithError(("Lua returned " + got + ", expected " + p.expect).c_str());
}
#endif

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

#ifdef UPS_HAVE_LUA
#define PAIR(name, pair)                                                     \
  void BM_##name(benchmark::State& state) { run_ups(state, pair); }         \
  BENCHMARK(BM_##name)->Unit(benchmark::kMillisecond);                       \
  void BM_Lua_##name(benchmark::State& state) { run_lua(state, pair); }     \
  BENCHMARK(BM_Lua_##name)->Unit(benchmark::kMillisecond);
#else
#define PAIR(name, pair)                                             \
  void BM_##name(benchmark::State& state) { run_ups(state, pair); } \
  BENCHMARK(BM_##name)->Unit(benchmark::kMillisecond);
#endif

PAIR(Fib30, kFib)
PAIR(Loop1e7, kLoop)
PAIR(ModIdiv1e6, kModIdiv)
PAIR(ListAppendSum1e6, kList)
PAIR(ListIndex1e7, kListIndex)
PAIR(StringJoin1e6, kJoin)
#ifdef UPS_HAVE_LUA
void BM_Lua_Loop1e7_Integer(benchmark::State& state) { run_lua(state, kLoopInt); }
BENCHMARK(BM_Lua_Loop1e7_Integer)->Unit(benchmark::kMillisecond);
#endif

}  // namespace

BENCHMARK_MAIN();

// The bounds every run of a program keeps (lang::VmLimits): steps without getting anywhere,
// the memory of its values, the latency of a stop; and the compiler's bound on what it
// reports. Each is a number the VM or the compiler promises, tested at its edge.
#include <gtest/gtest.h>

#include <atomic>
#include <sstream>

#include "recording_machine.hpp"
#include "test_robot.hpp"
#include "ups/lang.hpp"

using namespace ups;
using lang::test::RecordingMachine;
using lang::test::TestRobot;

namespace {

std::shared_ptr<const lang::Program> compile_ok(const std::string& src, const kin::Robot& robot) {
  auto r = lang::compile_source(src, "t.ups", robot);
  for (const auto& d : r.errors) ADD_FAILURE() << lang::format(d);
  return r.program;
}

/// The runtime error of `src` under `limits` ("" when it ends without one).
lang::Diagnostic error_of(const std::string& src, lang::VmLimits limits, lang::Machine* machine = nullptr) {
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, machine ? *machine : m, out);
  vm.set_limits(limits);
  auto p = compile_ok(src, robot);
  if (!p) return {};
  try {
    vm.run(*p);
  } catch (const lang::RuntimeError& e) {
    return e.diag;
  }
  return {};
}

/// A machine whose every motion moves the arm: it moves the progress count on.
class MovingMachine : public RecordingMachine {
 public:
  std::atomic<std::uint64_t> progress{0};
  void motion(const plan::MotionCommand& c) override {
    RecordingMachine::motion(c);
    progress.fetch_add(1);
  }
};

}  // namespace

TEST(LangBudget, StepsCountFromTheLastProgress) {
  // 300 steps and a motion (1,000 more) between two progresses, a budget of 2,000 steps
  // without progress: the loop runs on (5.2 million steps in all), because every motion
  // moves the count on.
  MovingMachine m;
  lang::VmLimits limits;
  limits.max_steps = 2000;
  limits.progress = &m.progress;
  const auto d = error_of("a = 0\nfor i = 1 to 4000 do\n  for j = 1 to 300 do\n  end\n  a = 0.1 - a\n  move @1 a\nend\n",
                          limits, &m);
  EXPECT_EQ(d.message, "") << d.message;
  EXPECT_EQ(m.motions.size(), 4000u);
  // Without the progress count, the same program is stopped by the same budget.
  limits.progress = nullptr;
  const auto e = error_of("a = 0\nfor i = 1 to 4000 do\n  for j = 1 to 300 do\n  end\n  a = 0.1 - a\n  move @1 a\nend\n",
                          limits);
  EXPECT_EQ(e.line, 6);
  EXPECT_NE(e.message.find("steps (loop iterations and procedure calls) without ending"), std::string::npos) << e.message;
}

TEST(LangBudget, AProgramThatGetsNowhereStopsAtItsLineAfterTheBudget) {
  MovingMachine m;   // the program never moves: the count never changes
  lang::VmLimits limits;
  limits.max_steps = 100000;
  limits.progress = &m.progress;
  const auto d = error_of("x = 0\nwhile true do\n  x = x + 1\nend\n", limits, &m);
  EXPECT_EQ(d.line, 2);
  EXPECT_NE(d.message.find("ran 100000 steps"), std::string::npos) << d.message;
  EXPECT_NE(d.message.find("without moving the arm or letting time pass"), std::string::npos) << d.message;
}

TEST(LangBudget, EveryCallThatMayWaitCountsAThousandSteps) {
  // `wait 0` and a move to where the arm is get nowhere: 10^6 steps are 1,000 such calls.
  class CountingMachine : public RecordingMachine {
   public:
    std::atomic<std::uint64_t> progress{0};
    long dwells = 0;
    void dwell(double, const lang::SourceLoc&) override { ++dwells; }
  } m;
  lang::VmLimits limits;
  limits.max_steps = 1'000'000;
  limits.progress = &m.progress;
  const auto d = error_of("while true do\n  wait 0\nend\n", limits, &m);
  EXPECT_EQ(d.line, 2);
  EXPECT_NE(d.message.find("steps"), std::string::npos) << d.message;
  const long per_call = lang::VmLimits::kMachineCallSteps + 1;   // the call and the loop's jump
  EXPECT_GE(m.dwells, limits.max_steps / per_call - 1);
  EXPECT_LE(m.dwells, limits.max_steps / lang::VmLimits::kMachineCallSteps + 1);
}

TEST(LangBudget, AValueBeyondTheMemoryBudgetIsAnErrorAtItsLineAndNothingOfItIsMade) {
  lang::VmLimits limits;
  limits.max_memory = std::size_t{1} << 20;   // 1 MiB
  const auto d = error_of("s = \"a\"\nn = 0\nwhile true do\n  s = s + s\n  n = n + 1\nend\n", limits);
  EXPECT_EQ(d.line, 4);
  EXPECT_NE(d.message.find("out of memory"), std::string::npos) << d.message;
  EXPECT_NE(d.message.find("1 MiB"), std::string::npos) << d.message;
}

TEST(LangBudget, FreedValuesGiveTheirMemoryBack) {
  // 200 KiB strings made and dropped 1,000 times (200 MB in all) within a 1 MiB budget.
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  lang::VmLimits limits;
  limits.max_memory = std::size_t{1} << 20;
  vm.set_limits(limits);
  auto p = compile_ok(
      "s = \"0123456789abcdef\"\nfor i = 1 to 13 do\n  s = s + s\nend\n"   // 128 KiB
      "for i = 1 to 1000 do\n  t = s + s\nend\nprint t == s + s\n",
      robot);
  ASSERT_TRUE(p);
  vm.run(*p);
  EXPECT_EQ(out.str(), "true\n");
  // The globals persist across runs (the REPL) and keep their memory charged: a second run
  // may add only what is left.
  lang::CompileOptions opt;
  opt.allow_unresolved = true;
  auto q = lang::compile_source_with("u = s + s + s + s + s + s + s + s\n", "t.ups", robot, opt);   // 8 x 128 KiB more
  ASSERT_TRUE(q.program);
  EXPECT_THROW(vm.run(*q.program), lang::RuntimeError);
}

TEST(LangBudget, ListsAreChargedAsTheyGrowAndGiveTheirMemoryBack) {
  lang::VmLimits limits;
  limits.max_memory = std::size_t{1} << 20;   // 1 MiB: 65,536 items of 16 bytes
  // A list grown by append: its room doubles, each growth charged, until the budget.
  auto d = error_of("L = []\nfor i = 1 to 100000 do\n  append(L, i)\nend\n", limits);
  EXPECT_EQ(d.line, 3);
  EXPECT_NE(d.message.find("out of memory"), std::string::npos) << d.message;
  // A list joined to itself, a copy on write: the same.
  d = error_of("L = [1, 2, 3, 4]\nfor i = 1 to 20 do\n  L = L + L\nend\n", limits);
  EXPECT_EQ(d.line, 3);
  EXPECT_NE(d.message.find("out of memory"), std::string::npos) << d.message;
  // Copies on write of a shared list: the list (32,768 items of room) and two copies of its
  // 30,000 items are beyond 1 MiB; the second copy is refused.
  d = error_of("L = []\nfor i = 1 to 30000 do append(L, i) end\nA = L\nB = L\nA[1] = 0\nB[1] = 0\n", limits);
  EXPECT_EQ(d.line, 6) << d.message;
  // Lists made and dropped 1,000 times (16 MB in all) within the budget.
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.set_limits(limits);
  auto p = compile_ok("for k = 1 to 1000 do\n  L = []\n  for i = 1 to 1000 do append(L, i) end\nend\nprint len(L)\n", robot);
  ASSERT_TRUE(p);
  vm.run(*p);
  EXPECT_EQ(out.str(), "1000\n");
}

TEST(LangBudget, TheTextOfAValueIsRefusedBeforeItIsMade) {
  lang::VmLimits limits;
  limits.max_memory = std::size_t{1} << 20;   // 1 MiB
  // A list holding one 256 KiB string 1000 times: 48 KB as a list, 256 MB as a text. print,
  // str, string + list and format's %s each refuse it at the line.
  const std::string make = "s = \"0123456789abcdef\"\nfor i = 1 to 14 do s = s + s end\nL = []\nfor i = 1 to 1000 do append(L, s) end\n";
  for (const char* use : {"print L\n", "t = str(L)\n", "t = \"x\" + L\n", "t = format(\"%s\", L)\n"}) {
    auto d = error_of(make + use, limits);
    EXPECT_EQ(d.line, 5) << use;
    EXPECT_NE(d.message.find("out of memory: a text of at least"), std::string::npos) << d.message;
  }
}

TEST(LangBudget, ComparingListsThatShareTheirItemsCountsItsWork) {
  // 40 levels of [a, a]: 80 lists in memory, 2^40 items to compare; the step budget ends the
  // comparison at its line.
  lang::VmLimits limits;
  limits.max_steps = 100000;
  const auto d = error_of("a = []\nb = []\nfor i = 1 to 40 do\n  a = [a, a]\n  b = [b, b]\nend\nprint a == b\n", limits);
  EXPECT_EQ(d.line, 7);
  EXPECT_NE(d.message.find("steps (loop iterations and procedure calls) without ending"), std::string::npos) << d.message;
  // Lists that differ, or are the same, compare as before.
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.set_limits(limits);
  auto p = compile_ok("a = [1, [2, 3]]\nprint a == [1, [2, 3]], a != [1, [2, 4]], a == [1, 2], [] == []\n", robot);
  ASSERT_TRUE(p);
  vm.run(*p);
  EXPECT_EQ(out.str(), "true true false true\n");
}

TEST(LangBudget, AStopReachesALongCopyBeforeItEnds) {
  // The interrupt is set before the copy starts: the statement is interrupted at its line,
  // whatever the budget allows (a copy is polled every MiB, a loop every 256 steps).
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  std::atomic<bool> stop{false};
  lang::VmLimits limits;
  limits.interrupt = &stop;
  vm.set_limits(limits);
  auto build = compile_ok("s = \"0123456789abcdef\"\nfor i = 1 to 18 do\n  s = s + s\nend\n", robot);   // 4 MiB
  ASSERT_TRUE(build);
  vm.run(*build);
  stop = true;
  lang::CompileOptions opt;
  opt.allow_unresolved = true;
  auto copy = lang::compile_source_with("x = 1\nt = s + s\n", "t.ups", robot, opt);
  ASSERT_TRUE(copy.program);
  try {
    vm.run(*copy.program);
    FAIL() << "the copy was not interrupted";
  } catch (const lang::Interrupted& e) {
    EXPECT_EQ(e.diag.line, 2);
  }
}

TEST(LangCompile, ReportsTheFirstTwentyErrorsAndCountsTheRest) {
  TestRobot robot;
  std::string src;
  for (int i = 0; i < 5000; ++i) src += "x = = " + std::to_string(i) + "\n";
  const auto r = lang::compile_source(src, "bad.ups", robot);
  EXPECT_FALSE(r.program);
  ASSERT_EQ(r.errors.size(), static_cast<std::size_t>(lang::CompileResult::kMaxErrors));
  for (int i = 0; i < lang::CompileResult::kMaxErrors; ++i) EXPECT_EQ(r.errors[static_cast<std::size_t>(i)].line, i + 1);
  EXPECT_EQ(r.more_errors, 5000 - lang::CompileResult::kMaxErrors);
  EXPECT_EQ(lang::format_more_errors(r), "and 4980 more errors (the first 20 are shown)\n");
  // One error is shown whole, with no count after it.
  const auto one = lang::compile_source("x = = 1\n", "bad.ups", robot);
  EXPECT_EQ(one.errors.size(), 1u);
  EXPECT_EQ(lang::format_more_errors(one), "");
}

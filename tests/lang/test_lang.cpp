// Unit and property tests of the language: API behaviour the golden corpus cannot show
// (Vm state across runs, Machine errors, forwarding), and properties that must always hold
// (random input never crashes the compiler; every error has a location).
#include <gtest/gtest.h>

#include <random>
#include <sstream>

#include "internal.hpp"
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

/// The output of `src`; a program that does not compile is a test failure (and "<no program>").
std::string run(const std::string& src) {
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  auto p = compile_ok(src, robot);
  if (!p) return "<no program>";
  vm.run(*p);
  return out.str();
}

}  // namespace

TEST(LangFormat, NumbersShortestFormSixDecimals) {
  EXPECT_EQ(lang::format_number(0.25), "0.25");
  EXPECT_EQ(lang::format_number(10.0 / 3), "3.333333");
  EXPECT_EQ(lang::format_number(45), "45");
  EXPECT_EQ(lang::format_number(std::sin(kin::deg2rad(30))), "0.5");
  EXPECT_EQ(lang::format_number(-0.0), "0");
  EXPECT_EQ(lang::format_number(-1e-9), "0");
  EXPECT_EQ(lang::format_number(1e20), "100000000000000000000");
  EXPECT_EQ(lang::format_number(-2.5), "-2.5");
  EXPECT_EQ(lang::format_number(1.0 / 0.0), "inf");
}

TEST(LangFormat, DiagnosticHasCaretUnderTheToken) {
  lang::Diagnostic d;
  d.file = "a.ups";
  d.line = 3;
  d.column = 7;
  d.length = 3;
  d.message = "expected a number after 'speed'";
  d.source_line = "speed  abc";
  EXPECT_EQ(lang::format(d), "a.ups:3:7: error: expected a number after 'speed'\n  speed  abc\n        ^~~\n");
  d.call_stack = {"in f called at a.ups:9"};
  EXPECT_NE(lang::format(d).find("\n  in f called at a.ups:9\n"), std::string::npos);
}

TEST(LangVm, GlobalsAndProceduresPersistAcrossRuns) {
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  lang::CompileOptions opt;
  opt.allow_unresolved = true;
  auto a = lang::compile_source_with("x = 41\ndef inc(v)\n  return v + 1\nend\n", "a", robot, opt);
  ASSERT_TRUE(a.program);
  vm.run(*a.program);
  auto b = lang::compile_source_with("print inc(x)\n", "b", robot, opt);
  ASSERT_TRUE(b.program);
  vm.run(*b.program);
  EXPECT_EQ(out.str(), "42\n");
  // The strict compiler (files) rejects the same text: nothing defines x or inc.
  EXPECT_FALSE(lang::compile_source("print inc(x)\n", "b", robot).program);
}

TEST(LangVm, ModalStateIsSnapshottedIntoEachCommand) {
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  auto p = compile_ok(
      "acceleration 0.5\nmove @3 50.75\nspeed 0.15\nacceleration 0.2\ndisable sinusoidalaccel\n"
      "disable sinusoidaldecel\nmove #3 90\nenable continuouspath\nloading top\nmoves here\n",
      robot);
  ASSERT_TRUE(p);
  vm.run(*p);
  ASSERT_EQ(m.motions.size(), 3u);
  const auto& a = m.motions[0];
  ASSERT_TRUE(a.single);
  EXPECT_EQ(a.single->space, kin::Space::Actuator);
  EXPECT_EQ(a.single->index, 2);
  EXPECT_DOUBLE_EQ(a.single->value, 50.75);
  EXPECT_DOUBLE_EQ(a.modal.acceleration, 0.5);
  EXPECT_DOUBLE_EQ(a.modal.speed, 0.2);
  EXPECT_EQ(a.modal.accel_profile, plan::Profile::Sinusoidal);
  EXPECT_EQ(a.loc.line, 2);
  EXPECT_EQ(a.loc.column, 1);
  ASSERT_TRUE(a.loc.file);
  EXPECT_EQ(*a.loc.file, "t.ups");
  const auto& b = m.motions[1];
  ASSERT_TRUE(b.single);
  EXPECT_EQ(b.single->space, kin::Space::Joint);
  EXPECT_NEAR(b.single->value, kin::kPi / 2, 1e-15);   // degrees in the language, radians inside
  EXPECT_DOUBLE_EQ(b.modal.speed, 0.15);
  EXPECT_EQ(b.modal.accel_profile, plan::Profile::Square);
  EXPECT_EQ(b.modal.decel_profile, plan::Profile::Square);
  EXPECT_FALSE(b.modal.continuous);
  const auto& c = m.motions[2];
  EXPECT_EQ(c.kind, plan::MotionKind::Line);
  EXPECT_TRUE(c.modal.continuous);
  EXPECT_EQ(c.modal.loading, kin::LoadingMode::Top);
  ASSERT_EQ(c.points.size(), 1u);
  EXPECT_EQ(c.points[0].space, kin::Space::Actuator);
  EXPECT_EQ(m.calls, (std::vector<std::string>{"motion", "motion", "here", "motion"}));
}

TEST(LangVm, PositionsAreStoredInInternalUnits) {
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  auto p = compile_ok("move joint(0, 0, 90, 0, 0, 0, 0, 90, 90, 90)\n", robot);
  ASSERT_TRUE(p);
  vm.run(*p);
  ASSERT_EQ(m.motions.size(), 1u);
  const auto& pos = m.motions[0].points[0];
  EXPECT_EQ(pos.space, kin::Space::Joint);
  EXPECT_NEAR(pos.values[2], kin::kPi / 2, 1e-15);
  EXPECT_NEAR(pos.values[7], kin::kPi / 2, 1e-15);
}

TEST(LangVm, PlanErrorBecomesRuntimeErrorWithCallStack) {
  TestRobot robot;
  RecordingMachine m;
  m.fail_motion = 1;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  auto p = compile_ok("def go(v)\n  move @3 v\nend\ngo(10)\ngo(20)\nprint 1\n", robot);
  ASSERT_TRUE(p);
  try {
    vm.run(*p);
    FAIL() << "no error";
  } catch (const lang::RuntimeError& e) {
    EXPECT_EQ(e.diag.line, 2);
    EXPECT_EQ(e.diag.file, "t.ups");
    EXPECT_EQ(e.diag.message, "beyond a limit (planner)");
    EXPECT_EQ(e.diag.source_line, "  move @3 v");
    ASSERT_EQ(e.diag.call_stack.size(), 1u);
    EXPECT_EQ(e.diag.call_stack[0], "in go called at t.ups:5");
  }
  EXPECT_EQ(out.str(), "");
  // The Vm survives the error: the next run works.
  auto q = compile_ok("print 7\n", robot);
  ASSERT_TRUE(q);
  vm.run(*q);
  EXPECT_EQ(out.str(), "7\n");
}

TEST(LangVm, IoAndWaitReachTheMachine) {
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  auto p = compile_ok("set output 2 on\nwait input 3 off\nwait 0.5\nsync\n", robot);
  ASSERT_TRUE(p);
  vm.run(*p);
  EXPECT_EQ(m.calls, (std::vector<std::string>{"out 2 on", "in 3 off", "dwell 0.5", "sync"}));
}

TEST(LangTrace, ForwardsToInnerAndPrintsOneLinePerCall) {
  TestRobot robot;
  RecordingMachine inner;
  inner.q[2] = 33;
  std::ostringstream out;
  lang::TraceMachine trace(robot, &inner, out);
  lang::Vm vm(robot, trace, out);
  auto p = compile_ok("move @3 20\nsync\nprint here[3]\n", robot);
  ASSERT_TRUE(p);
  vm.run(*p);
  EXPECT_EQ(inner.calls, (std::vector<std::string>{"motion", "sync", "here"}));
  EXPECT_EQ(out.str(),
            "@t.ups:1 move @3 20 | speed 0.2 accel 0.2 sin decel 0.2 sin\n@t.ups:2 sync\n"
            "@t.ups:3 here actuator(0, 0, 33, 0, 0, 0, 0, 90, 9.8, 9.8)\n33\n");
}

TEST(LangDisasm, ListsEveryFunctionWithLinesAndNames) {
  TestRobot robot;
  auto p = compile_ok("x = 1.5\ndef f(a)\n  return a * 2\nend\nprint f(x)\nmove @3 50.75\n", robot);
  ASSERT_TRUE(p);
  std::ostringstream out;
  lang::disassemble(*p, out);
  const std::string s = out.str();
  EXPECT_NE(s.find("== <main>"), std::string::npos);
  EXPECT_NE(s.find("== f(1 params, 1 locals)"), std::string::npos);
  EXPECT_NE(s.find("CONST          0    ; 1.5"), std::string::npos) << s;
  EXPECT_NE(s.find("SET_GLOBAL     0    ; x"), std::string::npos) << s;
  // `a * 2` is one instruction that reads local a (MUL_LK): its listing names the local and
  // the constant.
  EXPECT_NE(s.find("MUL_LK         0 0    ; a, 2"), std::string::npos) << s;
  EXPECT_NE(s.find("CALL           0 1    ; f"), std::string::npos) << s;
  EXPECT_NE(s.find("MOVE_AXIS      0    ; @"), std::string::npos) << s;
  EXPECT_NE(s.find("    6:1 "), std::string::npos) << s;
}

TEST(LangCompile, MissingFileIsAnError) {
  TestRobot robot;
  auto r = lang::compile_file("/nonexistent/dir/x.ups", robot);
  EXPECT_FALSE(r.program);
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(lang::format(r.errors[0]).find("/nonexistent/dir/x.ups: error: cannot open"), std::string::npos);
}

TEST(LangRepl, PipedSessionKeepsGoingAfterErrors) {
  TestRobot robot;
  RecordingMachine m;
  std::istringstream in("x = 1\nprint x +\nprint x + 1\nwhile x < 3 do\n  x = x + 1\nend\nprint x\n");
  std::ostringstream out, err;
  lang::Repl repl(robot, m, out);
  std::vector<lang::Repl::Result::Kind> kinds;
  for (std::string line; std::getline(in, line);) {
    auto r = repl.feed(line);
    kinds.push_back(r.kind);
    for (const auto& d : r.diagnostics) err << lang::format(d);
  }
  EXPECT_EQ(out.str(), "2\n3\n");
  using K = lang::Repl::Result::Kind;
  EXPECT_EQ(kinds, (std::vector<K>{K::Ran, K::CompileError, K::Ran, K::More, K::More, K::Ran, K::Ran}));
  EXPECT_NE(err.str().find("<repl>:2:10: error: expected a value after '+'"), std::string::npos) << err.str();
}

// ---- properties ----------------------------------------------------------------------

namespace {
const char* const kSoup[] = {
    "x", "y", "f", "(", ")", "[", "]", ",", "=", "==", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/",
    "@", "#", "#3", "@3", "1", "2.5", "0", "-1", "\"s\"", "\"unterminated", "and", "or", "not", "if",
    "then", "elif", "else", "end", "while", "do", "for", "to", "step", "def", "return", "print", "true",
    "false", "speed", "acceleration", "deceleration", "enable", "disable", "continuouspath",
    "sinusoidalaccel", "move", "moves", "movec", "movesp", "wait", "sync", "set", "output", "input",
    "on", "off", "include", "global", "loading", "top", "here", "actuator", "joint", "trans", "rxyz",
    "vect", "sin", "atan2", "min", "\n", "\n", "\n", "$", "!", "1e", ".", "\t", "# c\n"};
}

TEST(LangProperty, RandomTokenSoupNeverCrashesAndEveryErrorHasALocation) {
  TestRobot robot;
  std::mt19937 rng(12345);
  const int n_soup = static_cast<int>(sizeof kSoup / sizeof kSoup[0]);
  int with_errors = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string src;
    const int len = 1 + static_cast<int>(rng() % 60);
    for (int i = 0; i < len; ++i) {
      src += kSoup[rng() % n_soup];
      if (rng() % 3) src += ' ';
    }
    const auto r = lang::compile_source(src, "soup.ups", robot);
    if (r.program) {
      EXPECT_TRUE(r.errors.empty());
      continue;
    }
    ++with_errors;
    ASSERT_FALSE(r.errors.empty()) << src;
    int lines = 1;
    for (char c : src) lines += c == '\n';
    for (const auto& d : r.errors) {
      EXPECT_EQ(d.file, "soup.ups");
      EXPECT_GE(d.line, 1) << src << "\n" << lang::format(d);
      EXPECT_LE(d.line, lines) << src << "\n" << lang::format(d);
      EXPECT_GE(d.column, 1) << src << "\n" << lang::format(d);
      EXPECT_FALSE(d.message.empty());
      EXPECT_EQ(lang::format(d).rfind("soup.ups:" + std::to_string(d.line) + ":" + std::to_string(d.column) + ": error: ", 0), 0u);
    }
  }
  EXPECT_GT(with_errors, 2000);   // the soup is mostly wrong: the test exercises the error paths
}

TEST(LangProperty, RandomValidProgramsRunOrFailCleanly) {
  // Programs that compile may still fail at run time; they must do so with a RuntimeError
  // carrying a line, never a crash or another exception.
  TestRobot robot;
  std::mt19937 rng(777);
  const char* const stmts[] = {"x = x + 1\n", "x = x / (x - x)\n", "y = sin(x) * 2\n", "if x > 2 then x = 0 end\n",
                               "print x, y\n", "move @3 x + 10\n", "speed 0.5\n", "z = f(x)\n", "x = \"s\"\n",
                               "while x < 5 do x = x + 1 end\n", "P = here\n", "moves trans(P)\n", "print P[x]\n"};
  int failed = 0, ok = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string src = "x = 1\ny = 0\nP = here\ndef f(v)\n  return v * 2\nend\n";
    const int n = 1 + static_cast<int>(rng() % 12);
    for (int i = 0; i < n; ++i) src += stmts[rng() % (sizeof stmts / sizeof stmts[0])];
    auto r = lang::compile_source(src, "gen.ups", robot);
    if (!r.program) {
      // x / (x - x) is not a literal zero, so everything here must compile.
      for (const auto& d : r.errors) ADD_FAILURE() << src << lang::format(d);
      continue;
    }
    std::ostringstream out;
    lang::TraceMachine trace(robot, nullptr, out);
    lang::Vm vm(robot, trace, out);
    try {
      vm.run(*r.program);
      ++ok;
    } catch (const lang::RuntimeError& e) {
      ++failed;
      EXPECT_GE(e.diag.line, 5) << src;   // in f (line 5) or in the generated statements
      EXPECT_FALSE(e.diag.source_line.empty()) << src;
    }
  }
  EXPECT_GT(ok, 10);
  EXPECT_GT(failed, 10);
}

TEST(LangProperty, DeepNestingIsAnErrorNotAStackOverflow) {
  TestRobot robot;
  std::string deep = "x = " + std::string(5000, '(') + "1" + std::string(5000, ')') + "\n";
  auto r = lang::compile_source(deep, "deep.ups", robot);
  EXPECT_FALSE(r.program);
  ASSERT_FALSE(r.errors.empty());
  EXPECT_NE(r.errors[0].message.find("nested too deeply"), std::string::npos);
  std::string blocks;
  for (int i = 0; i < 1000; ++i) blocks += "if true then\n";
  auto b = lang::compile_source(blocks, "blocks.ups", robot);
  EXPECT_FALSE(b.program);
}

TEST(LangProperty, PrintedPositionsParseBackToTheSameValue) {
  // print writes source: compile what was printed and compare.
  TestRobot robot;
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 50; ++i) {
    char buf[256];
    double v[6];   // drawn in order (a call's arguments are evaluated in no specified order)
    for (int j = 0; j < 6; ++j) v[j] = (j < 2 ? 80 : j == 2 ? 170 : 100) * u(rng);
    std::snprintf(buf, sizeof buf, "P = trans(rxyz(%.3f, %.3f, %.3f), vect(%.3f, %.3f, %.3f))\nprint P\n", v[0], v[1], v[2],
                  v[3], v[4], v[5]);
    const std::string first = run(buf);
    const std::string again = run("P = " + first + "print P\n");
    EXPECT_EQ(first, again) << buf;
  }
}

TEST(LangVm, StepBudgetEndsAnEndlessLoopAtItsLine) {
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.set_limits({10000, nullptr});
  auto p = compile_ok("x = 1\nwhile true do\n  x = x + 1\nend\n", robot);
  ASSERT_TRUE(p);
  try {
    vm.run(*p);
    FAIL() << "the loop ended";
  } catch (const lang::RuntimeError& e) {
    EXPECT_EQ(e.diag.line, 2);
    EXPECT_NE(e.diag.message.find("ran 10000 steps"), std::string::npos) << e.diag.message;
  }
  // Procedure calls count too: unbounded recursion depth is its own error, so a loop of calls.
  auto q = compile_ok("def f()\n  return 1\nend\nfor i = 1 to 1000000 do\n  y = f()\nend\n", robot);
  ASSERT_TRUE(q);
  EXPECT_THROW(vm.run(*q), lang::RuntimeError);
  // A program inside the budget runs to its end.
  auto r = compile_ok("s = 0\nfor i = 1 to 100 do\n  s = s + i\nend\nprint s\n", robot);
  ASSERT_TRUE(r);
  vm.run(*r);
  EXPECT_EQ(out.str(), "5050\n");
}

TEST(LangVm, InterruptStopsTheRunningStatementAndKeepsTheGlobals) {
  TestRobot robot;
  std::atomic<bool> stop{false};
  // The operator's stop arrives while the program waits (here: inside a dwell).
  class StoppingMachine : public RecordingMachine {
   public:
    std::atomic<bool>* flag = nullptr;
    void dwell(double, const lang::SourceLoc&) override { flag->store(true); }
  } m;
  m.flag = &stop;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.set_limits({0, &stop});
  auto p = compile_ok("n = 0\nwhile true do\n  n = n + 1\n  if n == 5000 then\n    wait 0\n  end\nend\n", robot);
  ASSERT_TRUE(p);
  try {
    vm.run(*p);
    FAIL() << "not interrupted";
  } catch (const lang::Interrupted& e) {
    EXPECT_GE(e.diag.line, 2);
    EXPECT_LE(e.diag.line, 7);
  }
  // The Vm goes on with its globals, as the REPL does after Ctrl-C.
  stop = false;
  lang::CompileOptions opt;
  opt.allow_unresolved = true;
  auto r = lang::compile_source_with("print n >= 5000, n < 5000 + 300\n", "t.ups", robot, opt);
  ASSERT_TRUE(r.program);
  vm.run(*r.program);
  EXPECT_EQ(out.str(), "true true\n");
}

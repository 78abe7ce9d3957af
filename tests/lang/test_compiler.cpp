// Tests of the compiler's structure and of the VM's guards: the bytecode tables (opcodes.def)
// against what the compiler emits and the disassembler reads, the built-ins table
// (builtins.def) against what the compiler accepts, the VM does and the listing names, the
// stack-effect checks (code generator, verifier, VM), non-finite numbers, the driver's I/O
// count, and the stack that grows on demand.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "compiler.hpp"
#include "internal.hpp"
#include "recording_machine.hpp"
#include "test_robot.hpp"
#include "ups/lang.hpp"

using namespace ups;
using lang::test::RecordingMachine;
using lang::test::TestRobot;

namespace {


std::string errors_of(const lang::CompileResult& r) {
  std::string s;
  for (const auto& d : r.errors) s += lang::format(d);
  return s;
}

std::string listing(const lang::Program& p) {
  std::ostringstream out;
  lang::disassemble(p, out);
  return out.str();
}

/// Every function of a program: main and the procedures.
std::vector<const lang::Function*> functions_of(const lang::Program& p) {
  std::vector<const lang::Function*> fns{p.main.get()};
  for (const auto& f : p.procs)
    if (f) fns.push_back(f.get());
  return fns;
}

/// The mnemonic of each instruction line of a listing ("0004     3:1   CONST   0 ; 1.5").
std::vector<std::string> mnemonics(const std::string& list) {
  std::vector<std::string> names;
  std::istringstream in(list);
  for (std::string line; std::getline(in, line);) {
    if (line.size() < 16 || line.rfind("==", 0) == 0) continue;
    std::istringstream words(line.substr(15));
    std::string w;
    words >> w;
    names.push_back(w);
  }
  return names;
}

// A program that uses every opcode (HALT and RETURN_NIL are implicit).
const char* const kEveryOpcode = R"(x = 1
y = 2.5
s = "a" + "b"
def f(a, b)
  c = a + b - a * b / 2
  d = a + 1 - 2 * 3 / 4
  e = a + 1
  e = a - 1
  e = a * 2
  e = a / 2
  e = a - b
  e = a / b
  t = a - 1 < a * 2 or a / 2 > 0
  t = a < 1 or a <= 1 and a > 1 or a >= 1
  for i = 1 to 2 do
    c = c + i
  end
  if c == 0 then
    return
  end
  return -c
end
x = f(x, y)
z = x + y - x * y / y
w = z + 1
w = z - 1
w = z * 2
w = z / 2
q = true and false
b = z < 1 or z <= 1 and not (z > 1) or z >= 1
b = x == y or x != y or x < y or x <= y or x > y or x >= y
for j = 1 to 2 step 1 do
  print j
end
k = 0
while k < 2 do
  k = k + 1
end
if b then
  print 1
else
  print 2
end
sin(30)
P = actuator(0, 0, 30, 0, 0, 0, 0, 90, 9.8, 9.8)
J = joint(0, 0, 10, 0, 0, 0, 0, 90, 90, 90)
G = trans(rxyz(0, 0, 0), vect(60, 0, 10))
A = actuator(J)
J2 = joint(P)
T = trans(P)
print P[3], atan2(1, 1), min(1, 2), max(1, 2), sqrt(4)
H = here
speed 0.5
acceleration 0.5
deceleration 0.5
payload 0
linearspeed 10
enable continuouspath
carriage 10
loading top
loading front
move P
move @3 20
wait 0
sync
set output 1 on
wait input 1 on
m = x % 3 + x // 2 + 2 ^ x + x % y + x // y
def g(n)
  return n % 4 + n // 2
end
print g(7), m
L = [1, 2, 3]
L[2] = 5
append(L, 4)
for v in L do
  print v
end
def h(M)
  M[1] = 9
  append(M, 0)
  for u in M do
    print u
  end
  return len(M)
end
print h(L), L, len("abc"), str(1.5) + "x", format("%.2f|%5s", 2, "ab"), clamp(5, 0, 3)
s2 = s + s + s
print s2
G2 = inv(G) * G
G3 = offset(G, vect(1, 2, 3))
G4 = reltool(G, vect(0, 0, 1), rxyz(0, 0, 90))
print G3, G4
frame G
frame base
tool trans(rxyz(0, 0, 0), vect(0, 0, 1))
pulse output 2 0.5
ok = wait input 3 on timeout 1
wait input 3 on timeout 1
print input(1), output(2), ok
)";

}  // namespace

// ---- opcodes.def: one table, three readers ------------------------------------------

TEST(LangBytecode, EveryOpcodeIsEmittedDecodedByItsOperandsAndListedByName) {
  TestRobot robot;
  auto r = lang::compile_source(kEveryOpcode, "every.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  std::map<std::string, int> walked;
  for (const lang::Function* f : functions_of(*r.program)) {
    // Walk the code by the operand letters: every instruction decodes, the walk ends exactly
    // at the end of the code, and every jump lands on an instruction.
    std::set<std::size_t> starts;
    std::vector<std::size_t> targets;
    std::size_t pc = 0;
    while (pc < f->code.size()) {
      ASSERT_LT(f->code[pc], lang::kNumOps) << f->name << " at " << pc;
      const auto op = static_cast<lang::Op>(f->code[pc]);
      starts.insert(pc);
      ++walked[lang::op_name(op)];
      std::size_t at = pc + 1;
      for (const char* c = lang::op_operands(op); *c; ++c) {
        const bool byte = *c == 'n' || *c == 'm';
        const unsigned v = byte ? f->code[at] : static_cast<unsigned>(f->code[at] | (f->code[at + 1] << 8));
        at += byte ? 1 : 2;
        if (*c == 'j') targets.push_back(at + v);
        if (*c == 'b') targets.push_back(at - v);
        if (*c == 'k') {
          EXPECT_LT(v, f->constants.size()) << lang::op_name(op);
        }
        if (*c == 'l') {
          EXPECT_LT(static_cast<int>(v), f->num_locals) << lang::op_name(op);
        }
      }
      ASSERT_EQ(at - pc, static_cast<std::size_t>(lang::op_size(op))) << lang::op_name(op);
      pc = at;
    }
    EXPECT_EQ(pc, f->code.size()) << f->name;
    for (std::size_t t : targets) EXPECT_TRUE(starts.count(t)) << f->name << ": a jump to " << t;
  }
  // Every opcode is emitted somewhere by the compiler.
  for (int i = 0; i < lang::kNumOps; ++i)
    EXPECT_TRUE(walked.count(lang::op_name(static_cast<lang::Op>(i)))) << lang::op_name(static_cast<lang::Op>(i)) << " never emitted";
  // The disassembler lists the same instructions, by name, as often.
  std::map<std::string, int> listed;
  for (const auto& m : mnemonics(listing(*r.program))) ++listed[m];
  EXPECT_EQ(listed, walked);
  // And the program runs.
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.run(*r.program);
  EXPECT_EQ(out.str(),
            "1\n2\n1\n30 45 1 2 2\n6 -2.9737219870233216\n1\n5\n3\n4\n9\n5\n3\n4\n0\n5 [1, 5, 3, 4] 3 1.5x 2.00|   ab 3\n"
            "ababab\ntrans(rxyz(0, 0, 0), vect(61, 2, 13)) trans(rxyz(0, 0, 90), vect(60, 0, 11))\nfalse true true\n");
  EXPECT_EQ(m.calls, (std::vector<std::string>{"here", "motion", "motion", "motion", "dwell 0", "sync", "out 1 on", "in 1 on", "out 2 on",
                                               "dwell 0.5", "out 2 off", "in 3 on timeout 1", "in 3 on timeout 1", "input 1",
                                               "output 2"}));
}

// ---- builtins.def: one table for the compiler, the VM and the disassembler ----------

TEST(LangBuiltins, EveryMathFunctionIsAcceptedComputedAndListedByName) {
  // The expected values are written here, not taken from the table: a function added to
  // builtins.def without an expectation fails the first check.
  const std::map<std::string, std::pair<double, double>> expect = {
      {"sin", {30, 0.5}},           {"cos", {60, 0.5}},          {"tan", {45, 1}},  {"asin", {0.5, 30}},
      {"acos", {0.5, 60}},          {"sqrt", {6.25, 2.5}},       {"abs", {-3.5, 3.5}},
      {"floor", {-2.5, -3}},        {"ceil", {-2.5, -2}},        {"round", {-2.5, -3}}, {"int", {-2.5, -2}},
      {"sign", {-2.5, -1}},         {"exp", {0, 1}},             {"log", {1, 0}}};
  std::set<std::string> table;
  for (int i = 0; i < static_cast<int>(lang::Math1::COUNT_); ++i) table.insert(lang::math1_name(static_cast<lang::Math1>(i)));
  std::set<std::string> names;
  for (const auto& [n, v] : expect) names.insert(n);
  ASSERT_EQ(table, names);
  TestRobot robot;
  for (const auto& [name, io] : expect) {
    // to 9 decimals: sin(30) is 0.49999999999999994 (30 degrees in radians is not pi/6 exactly)
    const std::string src = "x = " + lang::format_number(io.first) + "\nprint round(" + name + "(x) * 1e9) / 1e9\n";
    auto r = lang::compile_source(src, "m.ups", robot);
    ASSERT_TRUE(r.program) << name << "\n" << errors_of(r);
    EXPECT_NE(listing(*r.program).find("; " + name + "\n"), std::string::npos) << listing(*r.program);
    RecordingMachine m;
    std::ostringstream out;
    lang::Vm vm(robot, m, out);
    vm.run(*r.program);
    EXPECT_EQ(out.str(), lang::format_number(io.second) + "\n") << name;
  }
}

TEST(LangBuiltins, EveryModeIsAcceptedAppliedAndListedByName) {
  // What each mode does to the modal snapshot of the next motion, written here.
  TestRobot robot;
  using Check = bool (*)(const plan::Modal&);
  struct Expect {
    Check on, off;
  };
  const std::map<std::string, Expect> expect = {
      {"sinusoidalaccel", {[](const plan::Modal& m) { return m.accel_profile == plan::Profile::Sinusoidal; },
                           [](const plan::Modal& m) { return m.accel_profile == plan::Profile::Square; }}},
      {"sinusoidaldecel", {[](const plan::Modal& m) { return m.decel_profile == plan::Profile::Sinusoidal; },
                           [](const plan::Modal& m) { return m.decel_profile == plan::Profile::Square; }}},
      {"continuouspath", {[](const plan::Modal& m) { return m.continuous; }, [](const plan::Modal& m) { return !m.continuous; }}},
      {"quinticblend", {[](const plan::Modal& m) { return m.quintic_blend; }, [](const plan::Modal& m) { return !m.quintic_blend; }}},
      {"cartesianjoint", {[](const plan::Modal& m) { return m.cartesian_joint; }, [](const plan::Modal& m) { return !m.cartesian_joint; }}},
      {"cartesianblend", {[](const plan::Modal& m) { return m.cartesian_blend; }, [](const plan::Modal& m) { return !m.cartesian_blend; }}},
      {"worldframe", {[](const plan::Modal& m) { return m.world_frame; }, [](const plan::Modal& m) { return !m.world_frame; }}},
      {"timeoptimal", {[](const plan::Modal& m) { return m.time_optimal; }, [](const plan::Modal& m) { return !m.time_optimal; }}},
  };
  std::set<std::string> table;
  for (int i = 0; i < static_cast<int>(lang::Mode::COUNT_); ++i) table.insert(lang::mode_name(static_cast<lang::Mode>(i)));
  std::set<std::string> names;
  for (const auto& [n, e] : expect) names.insert(n);
  ASSERT_EQ(table, names);
  for (const auto& [name, e] : expect) {
    auto r = lang::compile_source("disable " + name + "\nmove @1 1\nenable " + name + "\nmove @1 2\n", "m.ups", robot);
    ASSERT_TRUE(r.program) << name << "\n" << errors_of(r);
    RecordingMachine m;
    std::ostringstream out;
    lang::Vm vm(robot, m, out);
    vm.run(*r.program);
    ASSERT_EQ(m.motions.size(), 2u);
    EXPECT_TRUE(e.off(m.motions[0].modal)) << "disable " << name;
    EXPECT_TRUE(e.on(m.motions[1].modal)) << "enable " << name;
  }
}

// Uses only the public API, so it also runs against a compiler without builtins.def: there
// (a second copy of the mode names in the disassembler) `enable quinticblend` was listed as
// a bare `MODE 7`.
// `payload LB` is modal: each motion carries the payload in force when it was queued; a value
// beyond the robot's [dynamics] payload_max, or any on a robot without [dynamics], is a
// runtime error at its line; a negative constant a compile error at its line.
TEST(LangBuiltins, PayloadIsModalAndCheckedAgainstTheRobotsPayloadMax) {
  auto upsarm = kin::default_robot();
  ASSERT_TRUE(upsarm->info().dynamics);
  auto r = lang::compile_source("move @1 1\npayload 70\nmove @1 2\nmove @1 3\npayload 0\nmove @1 4\n", "p.ups", *upsarm);
  ASSERT_TRUE(r.program) << errors_of(r);
  {
    RecordingMachine m;
    std::ostringstream out;
    lang::Vm vm(*upsarm, m, out);
    vm.run(*r.program);
    ASSERT_EQ(m.motions.size(), 4u);
    EXPECT_EQ(m.motions[0].modal.payload, 0);
    EXPECT_EQ(m.motions[1].modal.payload, 70);
    EXPECT_EQ(m.motions[2].modal.payload, 70);
    EXPECT_EQ(m.motions[3].modal.payload, 0);
  }
  auto run_error = [](const kin::Robot& robot, const char* src) -> lang::Diagnostic {
    auto p = lang::compile_source(src, "e.ups", robot);
    EXPECT_TRUE(p.program) << errors_of(p);
    if (!p.program) return {};
    RecordingMachine m;
    std::ostringstream out;
    lang::Vm vm(robot, m, out);
    try {
      vm.run(*p.program);
    } catch (const lang::RuntimeError& e) {
      return e.diag;
    }
    ADD_FAILURE() << "ran: " << src;
    return {};
  };
  const auto beyond = run_error(*upsarm, "x = 71\npayload x\n");
  EXPECT_EQ(beyond.message, "payload must be a mass in [0, 70] lb (the robot's payload_max), found 71");
  EXPECT_EQ(beyond.line, 2);
  TestRobot generic;   // no [dynamics]
  const auto none = run_error(generic, "payload 5\n");
  EXPECT_NE(none.message.find("no [dynamics]"), std::string::npos) << none.message;
  EXPECT_EQ(none.line, 1);
  auto bad = lang::compile_source("x = 1\npayload -1\n", "b.ups", *upsarm);
  EXPECT_FALSE(bad.program);
  EXPECT_NE(errors_of(bad).find("b.ups:2:"), std::string::npos) << errors_of(bad);
  EXPECT_NE(errors_of(bad).find("payload must be a mass in lb"), std::string::npos) << errors_of(bad);
}

// linearspeed (in/s), angularspeed (deg/s, radians in the command) and blendzone (in) are
// modal: they stay until changed; negative values are errors at their line.
TEST(LangBuiltins, ToolSpeedsAndBlendZonesAreModal) {
  TestRobot robot;
  auto r = lang::compile_source("move @1 1\nlinearspeed 4\nangularspeed 30\nblendzone 0.5\nmove @1 2\nlinearspeed 0\nmove @1 3\n",
                                "t.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.run(*r.program);
  ASSERT_EQ(m.motions.size(), 3u);
  EXPECT_EQ(m.motions[0].modal.linear_speed, 0);
  EXPECT_FALSE(std::isfinite(m.motions[0].modal.blend_zone));
  EXPECT_EQ(m.motions[1].modal.linear_speed, 4);
  EXPECT_NEAR(m.motions[1].modal.angular_speed, kin::deg2rad(30), 1e-15);
  EXPECT_EQ(m.motions[1].modal.blend_zone, 0.5);
  EXPECT_EQ(m.motions[2].modal.linear_speed, 0);
  EXPECT_EQ(m.motions[2].modal.blend_zone, 0.5);
  auto bad = lang::compile_source("x = 1\nblendzone -1\n", "b.ups", robot);
  EXPECT_FALSE(bad.program);
  EXPECT_NE(errors_of(bad).find("b.ups:2:"), std::string::npos) << errors_of(bad);
  EXPECT_NE(errors_of(bad).find("blendzone"), std::string::npos) << errors_of(bad);
}

// Uses only the public API, so it also runs against a compiler without builtins.def: there
// (a second copy of the mode names in the disassembler) `enable quinticblend` was listed as
// a bare `MODE 7`.
TEST(LangBuiltins, ListingNamesEveryModeAndLoadingMode) {
  TestRobot robot;
  for (const char* mode : {"sinusoidalaccel", "sinusoidaldecel", "continuouspath", "quinticblend", "cartesianjoint",
                           "cartesianblend", "worldframe", "timeoptimal"}) {
    for (const char* word : {"enable", "disable"}) {
      const std::string stmt = std::string(word) + " " + mode;
      auto r = lang::compile_source(stmt + "\n", "m.ups", robot);
      ASSERT_TRUE(r.program) << errors_of(r);
      const std::string list = listing(*r.program);
      EXPECT_NE(list.find("; " + stmt + "\n"), std::string::npos) << list;
    }
  }
  for (const char* mode : {"front", "top"}) {
    auto r = lang::compile_source(std::string("loading ") + mode + "\n", "m.ups", robot);
    ASSERT_TRUE(r.program) << errors_of(r);
    const std::string list = listing(*r.program);
    EXPECT_NE(list.find(std::string("; ") + mode + "\n"), std::string::npos) << list;
  }
}

TEST(LangBuiltins, EveryLoadingModeIsAcceptedAndApplied) {
  TestRobot robot;
  const std::map<std::string, kin::LoadingMode> expect = {{"front", kin::LoadingMode::Front}, {"top", kin::LoadingMode::Top}};
  std::set<std::string> table, names;
  for (int i = 0; i < static_cast<int>(lang::Loading::COUNT_); ++i) table.insert(lang::loading_name(static_cast<lang::Loading>(i)));
  for (const auto& [n, v] : expect) names.insert(n);
  ASSERT_EQ(table, names);
  for (const auto& [name, mode] : expect) {
    auto r = lang::compile_source("loading top\nloading " + name + "\nmove @1 1\n", "l.ups", robot);
    ASSERT_TRUE(r.program) << errors_of(r);
    RecordingMachine m;
    std::ostringstream out;
    lang::Vm vm(robot, m, out);
    vm.run(*r.program);
    ASSERT_EQ(m.motions.size(), 1u);
    EXPECT_EQ(m.motions[0].modal.loading, mode) << name;
  }
}

TEST(LangBuiltins, BuiltinNamesCannotBeAssigned) {
  TestRobot robot;
  std::vector<std::string> all;
  for (int i = 0; i < static_cast<int>(lang::Math1::COUNT_); ++i) all.push_back(lang::math1_name(static_cast<lang::Math1>(i)));
  for (const char* n : {"actuator", "joint", "trans", "rxyz", "vect", "atan2", "min", "max", "here"}) all.push_back(n);
  for (const auto& n : all) {
    auto r = lang::compile_source(n + " = 1\n", "b.ups", robot);
    ASSERT_FALSE(r.program) << n;
    EXPECT_EQ(r.errors.at(0).message, "'" + n + "' is a built-in and cannot be assigned");
  }
}

// ---- stack effects: the code generator, the verifier, the VM ---------------------------

TEST(LangStack, StatementCallsDropTheirValue) {
  TestRobot robot;
  // Before the fix, each call as a statement left its value: the for loop's limit and step
  // moved, and the loop stopped after one iteration.
  auto r = lang::compile_source("def g()\n  move @3 50\nend\nfor i = 1 to 3 do\n  print i\n  g()\nend\n", "t.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.run(*r.program);
  EXPECT_EQ(out.str(), "1\n2\n3\n");
  EXPECT_EQ(m.motions.size(), 3u);
}

TEST(LangStack, ACodegenBookkeepingBugIsAnInternalCompilerErrorAndNoProgram) {
  TestRobot robot;
  lang::CodegenFaults faults;
  faults.keep_statement_call_values = true;   // the original bug, put back
  auto r = lang::compile_source_with_faults("def g()\n  return 1\nend\nx = 1\ng()\nprint x\n", "t.ups", robot, faults);
  EXPECT_FALSE(r.program);
  ASSERT_EQ(r.errors.size(), 1u) << errors_of(r);
  EXPECT_EQ(r.errors[0].line, 5);
  EXPECT_EQ(r.errors[0].message.rfind("internal compiler error: the statement leaves 1 value on the VM stack", 0), 0u)
      << r.errors[0].message;
  // Inside a procedure and inside a block, too.
  auto p = lang::compile_source_with_faults("def g()\nend\ndef h()\n  if true then\n    g()\n  end\nend\n", "t.ups", robot, faults);
  EXPECT_FALSE(p.program);
  ASSERT_FALSE(p.errors.empty());
  EXPECT_EQ(p.errors[0].line, 5);
  EXPECT_NE(p.errors[0].message.find("internal compiler error"), std::string::npos);
  // Without the fault the same programs compile.
  EXPECT_TRUE(lang::compile_source("def g()\n  return 1\nend\nx = 1\ng()\nprint x\n", "t.ups", robot).program);
}

namespace {
/// A function of hand-written bytecode (as if a compiler bug had produced it).
std::shared_ptr<lang::Function> hand_function(std::vector<std::uint8_t> code, int locals = 0, int constants = 1) {
  auto f = std::make_shared<lang::Function>();
  f->name = "<main>";
  f->num_locals = locals;
  f->code = std::move(code);
  for (int i = 0; i < constants; ++i) f->constants.push_back(lang::Value::num(1));
  f->lines.push_back({0, 0, 1, 1});
  return f;
}
std::uint8_t op(lang::Op o) { return static_cast<std::uint8_t>(o); }
}  // namespace

TEST(LangVerifier, RejectsInconsistentBytecode) {
  lang::Unit unit;
  unit.globals = {"g"};
  auto check = [&](std::vector<std::uint8_t> code, const std::string& want, std::vector<lang::Boundary> b = {}) {
    auto f = hand_function(std::move(code));
    const std::string why = lang::verify(*f, unit, b, false);
    EXPECT_NE(why.find(want), std::string::npos) << "got: " << why;
  };
  using lang::Op;
  check({op(Op::CONST), 0, 0, op(Op::HALT)}, "HALT at offset 3 runs at stack depth 1");
  check({op(Op::POP), op(Op::HALT)}, "POP at offset 0 pops 1 values from a stack of 0");
  check({op(Op::CONST), 0, 0}, "runs past the end of the code");
  check({op(Op::CONST), 5, 0, op(Op::POP), op(Op::HALT)}, "no constant 5");
  check({op(Op::GET_GLOBAL), 1, 0, op(Op::POP), op(Op::HALT)}, "no global 1");
  check({op(Op::JUMP), 1, 0, op(Op::CONST), 0, 0, op(Op::HALT)}, "lands inside an instruction");
  // A join reached with two depths: TRUE; JUMP_IF_FALSE -> (CONST) -> join.
  check({op(Op::TRUE), op(Op::JUMP_IF_FALSE), 3, 0, op(Op::CONST), 0, 0, op(Op::HALT)}, "is reached with stack depth");
  check({op(Op::CONST), 0, 0, op(Op::RETURN), 0, 0}, "RETURN at offset 3 records stack depth 0 but runs at 1");
  check({op(Op::CONST), 0, 0, op(Op::POP), op(Op::HALT)}, "starts at stack depth 1, the compiler recorded 0", {{3, 0}});
  check({op(Op::CONST), 0, 0, op(Op::POP), op(Op::HALT)}, "is not an instruction", {{1, 0}});
  check({200}, "unknown opcode 200");
  // And accepts consistent code, with its exact maximum depth.
  auto good = hand_function({op(Op::CONST), 0, 0, op(Op::CONST), 0, 0, op(Op::ADD), op(Op::POP), op(Op::HALT)});
  EXPECT_EQ(lang::verify(*good, unit, {{0, 0}, {8, 0}}, false), "");
  EXPECT_EQ(good->max_stack, 2);
}

TEST(LangVm, AStackHeightThatDisagreesWithTheCompilerStopsTheProgram) {
  // Bytecode no compiler produced (the verifier would refuse it): the VM's own check at
  // HALT and RETURN stops it with an error instead of running on a corrupted stack.
  TestRobot robot;
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  auto unit = std::make_shared<lang::Unit>();
  unit->file_names.push_back(std::make_shared<const std::string>("hand.ups"));
  unit->file_texts.push_back(std::make_shared<const std::string>("x\n"));
  unit->first_lines.push_back(1);
  using lang::Op;
  auto leaves_one = hand_function({op(Op::CONST), 0, 0, op(Op::HALT)});
  leaves_one->max_stack = 1;
  leaves_one->unit = unit;
  lang::Program p;
  p.unit = unit;
  p.main = leaves_one;
  try {
    vm.run(p);
    FAIL() << "ran";
  } catch (const lang::RuntimeError& e) {
    EXPECT_NE(e.diag.message.find("internal error: the stack holds 1 values above the locals here, the compiler recorded 0"),
              std::string::npos)
        << e.diag.message;
  }
  // A procedure whose RETURN_NIL records the wrong depth.
  unit->procs.push_back("p");
  auto proc = hand_function({op(Op::CONST), 0, 0, op(Op::RETURN_NIL), 0, 0});
  proc->name = "p";
  proc->max_stack = 1;
  proc->unit = unit;
  auto main = hand_function({op(Op::CALL), 0, 0, 0, op(Op::POP), op(Op::HALT)});
  main->max_stack = 1;
  main->unit = unit;
  lang::Program q;
  q.unit = unit;
  q.main = main;
  q.procs = {proc};
  EXPECT_THROW(vm.run(q), lang::RuntimeError);
  // The Vm goes on.
  auto ok = lang::compile_source("print 5\n", "t.ups", robot);
  ASSERT_TRUE(ok.program);
  vm.run(*ok.program);
  EXPECT_EQ(out.str(), "5\n");
}

TEST(LangStack, TheVerifierAcceptsEveryFunctionTheCompilerProduces) {
  // Random valid programs: each function verifies, with the max_stack the compiler recorded.
  TestRobot robot;
  std::mt19937 rng(4242);
  const char* const stmts[] = {"x = x + 1\n", "y = (x * 2 + 1) / 3 - x\n", "if x > 2 and y < 3 or x == 1 then x = 0 end\n",
                               "print x, y, \"s\"\n", "move @3 x + 10\n", "z = f(x, y)\n", "f(x, 1)\n", "sin(x)\n",
                               "while x < 5 do x = x + 1 end\n", "for i = 1 to 3 do y = y + i end\n", "P = here\n"};
  for (int trial = 0; trial < 200; ++trial) {
    std::string src = "x = 1\ny = 0\ndef f(a, b)\n  if a > b then\n    return a - 1\n  end\n  for j = 1 to 2 do\n    b = b * 2\n  end\n  return b\nend\n";
    const int n = 1 + static_cast<int>(rng() % 15);
    for (int i = 0; i < n; ++i) src += stmts[rng() % (sizeof stmts / sizeof stmts[0])];
    auto r = lang::compile_source(src, "gen.ups", robot);
    ASSERT_TRUE(r.program) << src << errors_of(r);
    for (const lang::Function* f : functions_of(*r.program)) {
      lang::Function copy = *f;
      EXPECT_EQ(lang::verify(copy, *r.program->unit, {}, false), "") << src;
      EXPECT_EQ(copy.max_stack, f->max_stack);
    }
  }
}

// ---- compiler state on every throwing path -------------------------------------------

TEST(LangCompile, TooDeepNestingLeavesNoStateBehind) {
  TestRobot robot;
  // Before the fix: a dangling pointer to a dead procedure state (SIGSEGV) and every later
  // expression "nested too deeply".
  const std::string deep = "print " + std::string(250, '(') + "\n";
  auto r = lang::compile_source(deep + "def f()\n  return (1)\nend\nx = f() + (2)\nprint x +\n", "n.ups", robot);
  EXPECT_FALSE(r.program);
  ASSERT_EQ(r.errors.size(), 2u) << errors_of(r);
  EXPECT_EQ(r.errors[0].message, "expression nested too deeply (more than 200 levels)");
  EXPECT_EQ(r.errors[1].line, 6);
  EXPECT_EQ(r.errors[1].message, "expected a value after '+', found end of line");
  // Many times over, in procedures and blocks: each deep line is one error, the rest compiles.
  std::string many;
  for (int i = 0; i < 20; ++i) many += "def p" + std::to_string(i) + "()\n  if true then\n    y = " + std::string(300, '(') + "\n  end\nend\n";
  many += "print p3()\n";
  auto m = lang::compile_source(many, "m.ups", robot);
  EXPECT_FALSE(m.program);
  EXPECT_EQ(m.errors.size(), 20u) << errors_of(m);
  for (const auto& d : m.errors) EXPECT_EQ(d.message, "expression nested too deeply (more than 200 levels)");
  // A program nested exactly as deep as allowed compiles and runs.
  auto ok = lang::compile_source("x = " + std::string(199, '(') + "1" + std::string(199, ')') + "\nprint x\n", "ok.ups", robot);
  EXPECT_TRUE(ok.program) << errors_of(ok);
}

TEST(LangCompile, LongLeftChainsCompileWithoutDeepRecursion) {
  // `1 + 1 + ... + 1` is a left-deep chain as long as the line: generated by a loop.
  TestRobot robot;
  std::string src = "x = 1";
  for (int i = 0; i < 200000; ++i) src += " + 1";
  src += "\nprint x\n";
  auto r = lang::compile_source(src, "chain.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.run(*r.program);
  EXPECT_EQ(out.str(), "200001\n");
}

TEST(LangCompile, AnErrorAboutAFusedVariableNamesTheVariable) {
  // `y * 2` is one instruction (MUL_LK); "used before it has a value" still points at y.
  TestRobot robot;
  auto r = lang::compile_source("def f(c)\n  if c then\n    y = 1\n  end\n  return y * 2\nend\nprint f(false)\n", "u.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  try {
    vm.run(*r.program);
    FAIL() << "ran";
  } catch (const lang::RuntimeError& e) {
    EXPECT_EQ(e.diag.message, "variable 'y' is used before it has a value");
    EXPECT_EQ(e.diag.line, 5);
    EXPECT_EQ(e.diag.column, 10);
  }
}

// ---- non-finite numbers ---------------------------------------------------------------

TEST(LangNumbers, NoValueIsEverInfiniteOrNaN) {
  // Random arithmetic on large and small numbers: every printed value is finite, or the run
  // stops with an overflow error at a line of the program.
  TestRobot robot;
  std::mt19937 rng(2718);
  const char* const atoms[] = {"1e308", "-1e308", "1.7e308", "1e-308", "2", "0.5", "x", "y", "-x"};
  const char* const ops[] = {" + ", " - ", " * ", " / "};
  int overflowed = 0, finished = 0;
  for (int trial = 0; trial < 500; ++trial) {
    std::string src = "x = 1e200\ny = -3e150\n";
    for (int line = 0; line < 4; ++line) {
      std::string e = atoms[rng() % 9];
      const int terms = 1 + static_cast<int>(rng() % 4);
      for (int t = 0; t < terms; ++t) e += std::string(ops[rng() % 4]) + atoms[rng() % 9];
      src += (rng() % 2 ? "x = " : "y = ") + e + "\nprint x, y\n";
    }
    auto r = lang::compile_source(src, "n.ups", robot);
    ASSERT_TRUE(r.program) << src << errors_of(r);
    RecordingMachine m;
    std::ostringstream out;
    lang::Vm vm(robot, m, out);
    try {
      vm.run(*r.program);
      ++finished;
    } catch (const lang::RuntimeError& e) {
      const bool expected = e.diag.message.rfind("arithmetic overflow: ", 0) == 0 || e.diag.message == "division by zero";
      EXPECT_TRUE(expected) << e.diag.message;
      overflowed += e.diag.message.rfind("arithmetic overflow: ", 0) == 0;
      EXPECT_GE(e.diag.line, 3);
    }
    EXPECT_EQ(out.str().find("inf"), std::string::npos) << src << out.str();
    EXPECT_EQ(out.str().find("nan"), std::string::npos) << src << out.str();
  }
  EXPECT_GT(overflowed, 50);
  EXPECT_GT(finished, 20);
}

TEST(LangNumbers, ALiteralTooLargeIsAnErrorAtTheLiteral) {
  TestRobot robot;
  auto r = lang::compile_source("speed 0.5\nwait 1e400\n", "w.ups", robot);
  EXPECT_FALSE(r.program);
  ASSERT_EQ(r.errors.size(), 1u) << errors_of(r);
  EXPECT_EQ(r.errors[0].line, 2);
  EXPECT_EQ(r.errors[0].column, 6);
  EXPECT_EQ(r.errors[0].length, 5);
  EXPECT_EQ(r.errors[0].message, "number 1e400 is too large: numbers are at most about 1.8e308");
  // Digits alone can overflow too; the axis index of `move @` is a literal as well.
  auto d = lang::compile_source("x = " + std::string(400, '9') + "\nmove @" + std::string(400, '9') + " 1\n", "d.ups", robot);
  EXPECT_EQ(d.errors.size(), 2u) << errors_of(d);
}

namespace {
/// A robot whose kinematics answers Ok with a NaN (a broken model).
class NanRobot final : public kin::Robot {
 public:
  NanRobot() : Robot(lang::test::test_robot_info()) {}
  kin::KinResult direct(const kin::Vec& q, kin::Vec& phi, const kin::Vec* = nullptr) const override {
    phi = q;
    phi[0] = std::nan("");
    return {};
  }
  kin::KinResult indirect(const kin::Vec& phi, kin::Vec& q) const override {
    q = phi;
    return {};
  }
  kin::Pose forward(const kin::Vec&) const override { return kin::Pose::Identity(); }
  kin::KinResult inverse(const kin::Pose&, const kin::InverseOptions&, kin::Vec& phi) const override {
    phi.setZero(10);
    return {};
  }
  void jacobian(const kin::Vec&, kin::Jacobian& J) const override { J.setZero(6, 10); }
};
}  // namespace

TEST(LangNumbers, AConversionThatGivesNaNIsAnErrorNotAPosition) {
  NanRobot robot;
  auto r = lang::compile_source("P = actuator(0, 0, 30, 0, 0, 0, 0, 90, 9.8, 9.8)\nJ = joint(P)\nmove J\n", "nan.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  try {
    vm.run(*r.program);
    FAIL() << "ran";
  } catch (const lang::RuntimeError& e) {
    EXPECT_EQ(e.diag.line, 2);
    EXPECT_NE(e.diag.message.find("not a finite number"), std::string::npos) << e.diag.message;
  }
  EXPECT_TRUE(m.motions.empty());
}

TEST(LangNumbers, AMachineThatReportsNaNIsAnErrorAtHere) {
  TestRobot robot;
  RecordingMachine m;
  m.q[3] = std::nan("");
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  auto r = lang::compile_source("x = 1\nP = here\n", "h.ups", robot);
  ASSERT_TRUE(r.program);
  try {
    vm.run(*r.program);
    FAIL() << "ran";
  } catch (const lang::RuntimeError& e) {
    EXPECT_EQ(e.diag.line, 2);
    EXPECT_EQ(e.diag.message, "here: the machine reported a position that is not a finite number");
  }
}

// ---- the driver's I/O count -------------------------------------------------------------

TEST(LangIo, TheIoCountBoundsLiteralAndComputedNumbers) {
  TestRobot robot;
  lang::CompileOptions opt;
  opt.io_count = 32;
  // A literal beyond the count: refused before anything runs.
  auto lit = lang::compile_source("move @3 20\nwait input 33 on\n", "io.ups", robot, opt);
  EXPECT_FALSE(lit.program);
  ASSERT_EQ(lit.errors.size(), 1u) << errors_of(lit);
  EXPECT_EQ(lit.errors[0].line, 2);
  EXPECT_EQ(lit.errors[0].column, 12);
  EXPECT_EQ(lit.errors[0].message, "input number 33 is out of range: the driver has 32 inputs (1 to 32)");
  // Unknown count (0, the default): any whole number from 1, as before.
  EXPECT_TRUE(lang::compile_source("wait input 33 on\nset output 1000 on\n", "io.ups", robot).program);
  // A computed number beyond it: a runtime error at its line, nothing sent.
  auto comp = lang::compile_source("n = 40\nset output 32 on\nset output n off\n", "io.ups", robot, opt);
  ASSERT_TRUE(comp.program) << errors_of(comp);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.set_io_count(32);
  try {
    vm.run(*comp.program);
    FAIL() << "ran";
  } catch (const lang::RuntimeError& e) {
    EXPECT_EQ(e.diag.line, 3);
    EXPECT_EQ(e.diag.message, "output number 40 is out of range: the driver has 32 outputs (1 to 32)");
  }
  EXPECT_EQ(m.calls, (std::vector<std::string>{"out 32 on"}));
  // A Vm without the count accepts it.
  RecordingMachine m2;
  lang::Vm free_vm(robot, m2, out);
  free_vm.run(*comp.program);
  EXPECT_EQ(m2.calls, (std::vector<std::string>{"out 32 on", "out 40 off"}));
  // compile_file takes the options too.
  auto file = lang::compile_file("/nonexistent/io.ups", robot, opt);
  EXPECT_FALSE(file.program);
}

// ---- the stack grows on demand -----------------------------------------------------------

TEST(LangStack, DeepRecursionGrowsTheStackAndKeepsEveryValue) {
  // 1900 nested calls, each with 60 locals, strings and positions among them: the stack grows
  // from its first 1024 slots many times over, and every frame's values survive each move.
  TestRobot robot;
  std::string body = "def deep(n, s)\n";
  for (int i = 0; i < 58; ++i) body += "  v" + std::to_string(i) + " = n + " + std::to_string(i) + "\n";
  body += "  P = actuator(0, 0, 30, 0, 0, 0, 0, 90, 9.8, 9.8)\n  if n == 0 then\n    return s\n  end\n";
  body += "  r = deep(n - 1, s + \"x\")\n";
  body += "  if v57 != n + 57 or P[3] != 30 then\n    return \"corrupted\"\n  end\n  return r\nend\n";
  auto r = lang::compile_source(body + "t = deep(1900, \"\")\nprint t == \"" + std::string(1900, 'x') + "\"\n", "deep.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  vm.run(*r.program);
  EXPECT_EQ(out.str(), "true\n");
}

TEST(LangStack, BeyondItsMaximumTheStackIsOutOfSpace) {
  // 1500 nested calls of a procedure with 200 locals need 300,000 slots: more than the
  // 262,144 the stack may grow to.
  TestRobot robot;
  std::string body = "def big(n)\n";
  for (int i = 0; i < 199; ++i) body += "  v" + std::to_string(i) + " = " + std::to_string(i) + "\n";
  body += "  if n == 0 then\n    return 0\n  end\n  return big(n - 1)\nend\nprint big(1500)\n";
  auto r = lang::compile_source(body, "big.ups", robot);
  ASSERT_TRUE(r.program) << errors_of(r);
  RecordingMachine m;
  std::ostringstream out;
  lang::Vm vm(robot, m, out);
  try {
    vm.run(*r.program);
    FAIL() << "ran";
  } catch (const lang::RuntimeError& e) {
    EXPECT_EQ(e.diag.message, "out of stack space");
    EXPECT_EQ(e.diag.line, 204);
  }
  // The Vm survives and runs the next program.
  auto ok = lang::compile_source("print 1\n", "t.ups", robot);
  ASSERT_TRUE(ok.program);
  vm.run(*ok.program);
  EXPECT_EQ(out.str(), "1\n");
}

// ---- property: deep nesting mixed with definitions and blocks --------------------------

TEST(LangProperty, DeepNestingMixedWithDefinitionsNeverCrashesAndLocatesEveryError) {
  // The shapes that once left the compiler pointing at a dead procedure state: expressions
  // nested past the limit inside and around `def`, blocks and calls, in random order. Every
  // compile must end, the same way twice, with every error inside the file; what compiles
  // runs (under a step budget) or fails with a located error.
  TestRobot robot;
  std::mt19937 rng(31337);
  auto parens = [&](int n) { return std::string(static_cast<std::size_t>(n), '('); };
  int with_errors = 0, compiled = 0;
  for (int trial = 0; trial < 400; ++trial) {
    std::string src;
    int lines = 0;
    const int n = 2 + static_cast<int>(rng() % 14);
    for (int i = 0; i < n; ++i) {
      switch (rng() % 10) {
        case 0: src += "print " + parens(150 + static_cast<int>(rng() % 150)) + "1\n"; break;
        case 1: src += "def f" + std::to_string(rng() % 4) + "(a)\n"; break;
        case 2: src += "end\n"; break;
        case 3: src += "if x > " + parens(static_cast<int>(rng() % 250)) + "1 then\n"; break;
        case 4: src += "x = (1 + (2 * (3)))\n"; break;
        case 5: src += "while false do\n"; break;
        case 6: src += "return " + parens(static_cast<int>(rng() % 300)) + "a\n"; break;
        case 7: src += "f" + std::to_string(rng() % 4) + "(" + parens(static_cast<int>(rng() % 220)) + "x\n"; break;
        case 8: src += "for i = 1 to " + parens(static_cast<int>(rng() % 230)) + "2 do\n"; break;
        default: src += "x = 1\n"; break;
      }
      ++lines;
    }
    const auto r = lang::compile_source(src, "mix.ups", robot);
    const auto again = lang::compile_source(src, "mix.ups", robot);
    ASSERT_EQ(r.errors.size(), again.errors.size()) << src;
    for (std::size_t i = 0; i < r.errors.size(); ++i) {
      EXPECT_EQ(lang::format(r.errors[i]), lang::format(again.errors[i]));
      EXPECT_GE(r.errors[i].line, 1) << src;
      EXPECT_LE(r.errors[i].line, lines + 1) << src << lang::format(r.errors[i]);
      EXPECT_EQ(r.errors[i].message.find("internal compiler error"), std::string::npos) << src << lang::format(r.errors[i]);
    }
    if (!r.program) {
      ++with_errors;
      continue;
    }
    ++compiled;
    RecordingMachine m;
    std::ostringstream out;
    lang::Vm vm(robot, m, out);
    vm.set_limits({100000, nullptr});
    try {
      vm.run(*r.program);
    } catch (const lang::RuntimeError& e) {
      EXPECT_GE(e.diag.line, 1);
    }
  }
  EXPECT_GT(with_errors, 300);   // the generator is mostly wrong: the error paths are exercised
  EXPECT_GE(compiled, 1);
}

// Fuzz target `run`: compile and run arbitrary bytes in the Vm, the motions planned by the real
// planner.
//
// The Vm runs with a step budget (VmLimits::max_steps = 20000: loops and recursion end with a
// RuntimeError) and its output is discarded; libFuzzer's -rss_limit_mb / -malloc_limit_mb
// bound memory. The machine is a TraceMachine (its formatting of every call runs) in front of
// a CheckingMachine that plans each motion with plan::Planner — the same call TraceMachine
// makes with no machine behind it — so the planner's checks run on fuzzed targets, and after
// the run every accepted motion is sampled: finite set points within the actuators' travel
// (check_timeline). A null machine would accept anything and test only the VM; a motion the
// planner accepts but the arm could not make is the failure that matters most.
//
// Must hold: run() returns or throws lang::RuntimeError with a line ≥ 1 (never another
// exception, never Interrupted: no interrupt is set); the timeline check above.
#include <cstddef>
#include <cstdint>
#include <ostream>
#include <streambuf>
#include <string_view>

#include "common.hpp"
#include "ups/lang.hpp"

namespace {

using namespace ups;

class NullBuf : public std::streambuf {
 protected:
  std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
  int_type overflow(int_type c) override { return traits_type::not_eof(c); }
};

class CheckingMachine : public lang::Machine {
 public:
  explicit CheckingMachine(const kin::Robot& robot) : planner(robot, robot.home()) {}
  void motion(const plan::MotionCommand& cmd) override {
    if (++motions > kMaxMotions) throw plan::PlanError(cmd.loc, "fuzz: more than 64 motions");
    planner.append(cmd);
  }
  void sync(const lang::SourceLoc&) override {}
  void dwell(double, const lang::SourceLoc&) override {}
  void set_output(int, bool, const lang::SourceLoc&) override {}
  void wait_input(int, bool, const lang::SourceLoc&) override {}
  kin::Vec here(const lang::SourceLoc&) override { return planner.end_q(); }
  kin::Vec commanded(const lang::SourceLoc&) override { return planner.end_q(); }

  static constexpr int kMaxMotions = 64;   // planning is the slow part; 64 is plenty to blend
  plan::Planner planner;
  int motions = 0;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto robot = kin::default_robot();
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const lang::CompileResult r = lang::compile_source(text, "fuzz.ups", *robot);
  if (!r.program) return 0;
  NullBuf buf;
  std::ostream out(&buf);
  CheckingMachine checking(*robot);
  lang::TraceMachine trace(*robot, &checking, out);
  lang::Vm vm(*robot, trace, out);
  vm.set_limits(lang::VmLimits{20000, nullptr});
  try {
    vm.run(*r.program);
  } catch (const lang::RuntimeError& e) {
    FUZZ_CHECK(e.diag.line >= 1 && !e.diag.message.empty(), lang::format(e.diag));
  }
  fuzz::check_timeline(checking.planner);
  return 0;
}

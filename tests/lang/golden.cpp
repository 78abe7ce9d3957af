// The golden-test driver of the language (Wren / craftinginterpreters style).
//
//   lang_golden FILE.ups      compile and run FILE against TraceMachine (null inner) and
//                             compare with the `# expect ...` comments of FILE; exit 0 = pass
//   lang_golden FILE.repl     feed FILE line by line to lang::Repl and compare the same way
//   lang_golden --run FILE    just run it: stdout, stderr and exit code as upsrun --check would
//   lang_golden --disasm FILE print the bytecode listing
//   lang_golden --cli UPSRUN FILE   run `UPSRUN --check FILE` as a process and compare: the
//                             expected stdout lines must appear in order (upsrun adds its
//                             plan table), stderr and the exit code exactly as above
//
// Expectations, one per comment, in the order the output appears:
//   # expect: TEXT                     a line printed by `print`
//   # expect motion: LINE TEXT         a TraceMachine line "@FILE:LINE TEXT" (motion, sync,
//                                      wait, set output, wait input, here)
//   # expect error [FILE:]L:C: MSG     a compile error (the program does not run; exit 65)
//   # expect runtime error [FILE:]L: MSG  the runtime error that stops the program (exit 70)
//   # expect stack: in F called at FILE:LINE   the runtime error's call stack, innermost first
//                                      (or `... N more calls ...` where a deep one is cut)
//   # expect stderr: TEXT              (REPL files) a diagnostic's first line, verbatim
//   # expect plan: TEXT                a line of upsrun's plan table (segment rows, total),
//                                      verbatim; checked by the --cli run only
// Directives: `# robot: upsarm` runs FILE against kin::default_robot() instead of the test
// robot (tests/lang/test_robot.hpp); `# io: N` compiles and runs FILE for a driver that
// carries N inputs and N outputs (CompileOptions::io_count, Vm::set_io_count); `# memory-limit:
// MIB` runs FILE with that memory budget (VmLimits::max_memory, upsrun's --memory-limit).
// Every output line must be expected and every expectation met; exit code must match.
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "test_robot.hpp"
#include "ups/lang.hpp"

namespace fs = std::filesystem;
using namespace ups;

namespace {

struct Outcome {
  std::string out, err;
  int code = 0;
};

std::string basename_of(const std::string& p) {
  const auto s = p.find_last_of('/');
  return s == std::string::npos ? p : p.substr(s + 1);
}

std::unique_ptr<kin::Robot> make_robot(const std::string& text) {
  if (text.find("# robot: upsarm") != std::string::npos) return kin::default_robot();
  return std::make_unique<lang::test::TestRobot>();
}

/// The `# io: N` directive's N, or 0.
int io_count_of(const std::string& text) {
  static const std::regex kIo(R"((^|\n)# io: (\d+))");
  std::smatch m;
  return std::regex_search(text, m, kIo) ? std::stoi(m[2].str()) : 0;
}

/// The `# memory-limit: MIB` directive's bytes, or 0 (no limit).
std::size_t memory_limit_of(const std::string& text) {
  static const std::regex kLimit(R"((^|\n)# memory-limit: (\d+))");
  std::smatch m;
  return std::regex_search(text, m, kLimit) ? std::stoul(m[2].str()) << 20 : 0;
}

Outcome run_file(const std::string& path, const kin::Robot& robot, int io_count, std::size_t memory_limit) {
  Outcome o;
  std::ostringstream out, err;
  lang::CompileOptions opt;
  opt.io_count = io_count;
  lang::CompileResult r = lang::compile_file(path, robot, opt);
  if (!r.program) {
    for (const auto& d : r.errors) err << lang::format(d);
    o.code = 65;
  } else {
    lang::TraceMachine trace(robot, nullptr, out);
    lang::Vm vm(robot, trace, out);
    vm.set_io_count(io_count);
    lang::VmLimits limits;
    limits.max_memory = memory_limit;
    vm.set_limits(limits);
    try {
      vm.run(*r.program);
    } catch (const lang::RuntimeError& e) {
      err << lang::format(e.diag);
      o.code = 70;
    }
  }
  o.out = out.str();
  o.err = err.str();
  return o;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

Outcome run_cli(const std::string& upsrun, const std::string& path) {
  Outcome o;
  const std::string base = (fs::temp_directory_path() / ("lang_golden_" + std::to_string(::getpid()))).string();
  const std::string cmd = "'" + upsrun + "' --check '" + path + "' >'" + base + ".out' 2>'" + base + ".err' </dev/null";
  const int status = std::system(cmd.c_str());
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
  o.out = slurp(base + ".out");
  o.err = slurp(base + ".err");
  fs::remove(base + ".out");
  fs::remove(base + ".err");
  return o;
}

Outcome run_repl_file(const std::string& path, const kin::Robot& robot) {
  Outcome o;
  std::ifstream in(path);
  std::ostringstream out, err;
  lang::TraceMachine trace(robot, nullptr, out);
  lang::Repl repl(robot, trace, out);
  auto report = [&](const lang::Repl::Result& r) {
    for (const auto& d : r.diagnostics) err << lang::format(d);
  };
  for (std::string line; std::getline(in, line);) report(repl.feed(line));
  report(repl.finish());
  o.code = 0;
  o.out = out.str();
  o.err = err.str();
  return o;
}

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> v;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

int check(const std::string& path, bool repl, const std::string& cli = "") {
  std::ifstream f(path);
  if (!f) {
    std::cerr << path << ": cannot open\n";
    return 2;
  }
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  auto robot = make_robot(text);
  const Outcome o = !cli.empty() ? run_cli(cli, path)
                    : repl         ? run_repl_file(path, *robot)
                                   : run_file(path, *robot, io_count_of(text), memory_limit_of(text));

  static const std::regex kPrint(R"(# expect: ?(.*)$)");
  static const std::regex kMotion(R"(# expect motion: (.*)$)");
  static const std::regex kError(R"(# expect error (?:([^ :]+):)?(\d+):(\d+): (.*)$)");
  static const std::regex kRuntime(R"(# expect runtime error (?:([^ :]+):)?(\d+): (.*)$)");
  static const std::regex kStack(R"(# expect stack: (.*)$)");
  static const std::regex kStderr(R"(# expect stderr: (.*)$)");
  static const std::regex kPlan(R"(# expect plan: (.*)$)");
  std::vector<std::string> want_out, want_err, want_stack;
  int want_code = 0;
  const std::string base = basename_of(path);
  int lineno = 0;
  for (const std::string& l : lines_of(text)) {
    ++lineno;
    std::smatch m;
    if (std::regex_search(l, m, kMotion)) want_out.push_back("@" + m[1].str());
    else if (std::regex_search(l, m, kError)) {
      want_err.push_back((m[1].matched ? m[1].str() : base) + ":" + m[2].str() + ":" + m[3].str() + ": error: " + m[4].str());
      want_code = 65;
    } else if (std::regex_search(l, m, kRuntime)) {
      want_err.push_back((m[1].matched ? m[1].str() : base) + ":" + m[2].str() + ": error: " + m[3].str());
      want_code = 70;
    } else if (std::regex_search(l, m, kStack)) want_stack.push_back(m[1].str());
    else if (std::regex_search(l, m, kStderr)) want_err.push_back(m[1].str());
    else if (std::regex_search(l, m, kPlan)) {
      if (!cli.empty()) want_out.push_back(m[1].str());   // only upsrun prints the plan table
    }
    else if (std::regex_search(l, m, kPrint)) want_out.push_back(m[1].str());
  }
  if (repl) want_code = 0;

  // Actual stdout: trace lines "@FILE:LINE TEXT" become "@LINE TEXT".
  static const std::regex kTrace(R"(^@[^ ]*:(\d+ .*)$)");
  std::vector<std::string> got_out;
  for (const auto& l : lines_of(o.out)) {
    std::smatch m;
    got_out.push_back(std::regex_match(l, m, kTrace) ? "@" + m[1].str() : l);
  }
  // Actual stderr: the first line of each diagnostic (basename of its file; runtime errors
  // lose the column), and the call-stack lines.
  static const std::regex kDiag(R"(^(\S+?):(\d+):(\d+): error: (.*)$)");
  static const std::regex kCall(R"(^  in (\S+) called at (\S+):(\d+)$)");
  std::vector<std::string> got_err, got_stack;
  for (const auto& l : lines_of(o.err)) {
    std::smatch m;
    if (std::regex_match(l, m, kDiag)) {
      if (repl) got_err.push_back(l);
      else if (o.code == 70) got_err.push_back(basename_of(m[1].str()) + ":" + m[2].str() + ": error: " + m[4].str());
      else got_err.push_back(basename_of(m[1].str()) + ":" + m[2].str() + ":" + m[3].str() + ": error: " + m[4].str());
    } else if (std::regex_match(l, m, kCall)) {
      got_stack.push_back("in " + m[1].str() + " called at " + basename_of(m[2].str()) + ":" + m[3].str());
    } else if (l.rfind("  ... ", 0) == 0) {   // the count of the calls a deep stack leaves out
      got_stack.push_back(l.substr(2));
    } else if (l.rfind("  ", 0) != 0 && !l.empty() && cli.empty()) {
      got_err.push_back(l);   // anything else on stderr is unexpected (and reported)
    }
  }

  int failures = 0;
  auto compare = [&](const char* what, const std::vector<std::string>& want, const std::vector<std::string>& got) {
    const std::size_t n = std::max(want.size(), got.size());
    for (std::size_t i = 0; i < n; ++i) {
      const std::string w = i < want.size() ? want[i] : "<nothing>";
      const std::string g = i < got.size() ? got[i] : "<nothing>";
      if (w != g) {
        if (failures++ < 10)
          std::cerr << path << ": " << what << " line " << i + 1 << ":\n  expected: " << w << "\n  got:      " << g << "\n";
      }
    }
  };
  if (!cli.empty()) {   // a subsequence: upsrun prints its plan table after the trace
    std::vector<std::string> kept;
    std::size_t w = 0;
    for (const auto& g : got_out)
      if (w < want_out.size() && g == want_out[w]) kept.push_back(g), ++w;
    got_out = kept;
  }
  compare("stdout", want_out, got_out);
  compare("stderr", want_err, got_err);
  compare("call stack", want_stack, got_stack);
  if (o.code != want_code) {
    ++failures;
    std::cerr << path << ": exit code " << o.code << ", expected " << want_code << "\n";
  }
  if (failures) {
    std::cerr << "--- stdout ---\n" << o.out << "--- stderr ---\n" << o.err;
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 3 && std::string(argv[1]) == "--run") {
    std::ifstream f(argv[2]);
    std::stringstream ss;
    ss << f.rdbuf();
    auto robot = make_robot(ss.str());
    const Outcome o = run_file(argv[2], *robot, io_count_of(ss.str()), memory_limit_of(ss.str()));
    std::cout << o.out;
    std::cerr << o.err;
    return o.code;
  }
  if (argc == 3 && std::string(argv[1]) == "--disasm") {
    std::ifstream f(argv[2]);
    std::stringstream ss;
    ss << f.rdbuf();
    auto robot = make_robot(ss.str());
    lang::CompileOptions opt;
    opt.io_count = io_count_of(ss.str());
    lang::CompileResult r = lang::compile_file(argv[2], *robot, opt);
    if (!r.program) {
      for (const auto& d : r.errors) std::cerr << lang::format(d);
      return 65;
    }
    lang::disassemble(*r.program, std::cout);
    return 0;
  }
  if (argc == 4 && std::string(argv[1]) == "--cli") return check(argv[3], false, argv[2]);
  if (argc != 2) {
    std::cerr << "usage: lang_golden FILE.ups|FILE.repl | --run FILE | --disasm FILE\n";
    return 2;
  }
  const std::string path = argv[1];
  return check(path, fs::path(path).extension() == ".repl");
}

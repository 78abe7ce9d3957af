// The oracle's two runners and its comparison.
//
// ups runs in-process: compile_source, then a Vm with a step budget against a Machine that no
// generated program calls (they do not move). Lua runs in one `lua5.4` subprocess per batch:
// the prelude's BATCH() reads the programs from a file, runs each in a fresh global table and
// ends each with the line "\1end" (after "\1error KIND" when it failed). Both outcomes are the
// printed lines plus the error's kind; the kinds of ups errors come from their messages
// (classify_ups_error), so both sides speak prelude.lua's words.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <fstream>
#include <sstream>

#include "oracle.hpp"
#include "ups/kinematics.hpp"
#include "ups/lang.hpp"

extern char** environ;

namespace ups::oracle {

extern const char* const kLuaPrelude;   // prelude.lua, embedded at build time

namespace {

constexpr std::size_t kOutputLimit = 1u << 18;   // generated programs print far less

/// The arm, for programs that never move: every call is accepted and nothing happens.
class NullMachine : public lang::Machine {
 public:
  explicit NullMachine(const kin::Robot& r) : home_(r.home()) {}
  void motion(const plan::MotionCommand&) override {}
  void sync(const lang::SourceLoc&) override {}
  void dwell(double, const lang::SourceLoc&) override {}
  void set_output(int, bool, const lang::SourceLoc&) override {}
  void wait_input(int, bool, const lang::SourceLoc&) override {}
  kin::Vec here(const lang::SourceLoc&) override { return home_; }
  kin::Vec commanded(const lang::SourceLoc&) override { return home_; }

 private:
  kin::Vec home_;
};

/// An output that refuses more than `limit` bytes: a program that runs away (a bug in the VM
/// can make a bounded loop endless) stops with an error instead of filling the memory.
class BoundedBuf : public std::stringbuf {
 public:
  explicit BoundedBuf(std::size_t limit) : limit_(limit) {}
  struct Full : std::runtime_error {
    Full() : std::runtime_error("output limit") {}
  };

 protected:
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    count_ += static_cast<std::size_t>(n);
    if (count_ > limit_) throw Full();
    return std::stringbuf::xsputn(s, n);
  }
  int_type overflow(int_type c) override {
    if (++count_ > limit_) throw Full();
    return std::stringbuf::overflow(c);
  }

 private:
  std::size_t limit_, count_ = 0;
};

std::vector<std::string> split_lines(const std::string& s) {
  std::vector<std::string> lines;
  std::size_t at = 0;
  while (at < s.size()) {
    const std::size_t nl = s.find('\n', at);
    if (nl == std::string::npos) {
      lines.push_back(s.substr(at));
      break;
    }
    lines.push_back(s.substr(at, nl - at));
    at = nl + 1;
  }
  return lines;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string numbered(const std::string& text) {
  std::string out;
  int n = 0;
  for (const auto& line : split_lines(text)) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "%4d  ", ++n);
    out += buf + line + "\n";
  }
  return out;
}

std::string ending(const Outcome& o) {
  if (o.error.empty()) return "ended normally";
  return "stopped with an error: " + o.error;
}

std::string show_line(const Outcome& o, std::size_t i) {
  if (i < o.lines.size()) return "\"" + o.lines[i] + "\"";
  return "(no line " + std::to_string(i + 1) + ": " + ending(o) + ")";
}

std::string output_block(const Outcome& o) {
  std::string s;
  for (const auto& l : o.lines) s += "  | " + l + "\n";
  s += "  " + ending(o) + "\n";
  if (!o.detail.empty()) {
    for (const auto& l : split_lines(o.detail)) s += "  " + l + "\n";
  }
  return s;
}

}  // namespace

const std::string& lua_prelude() {
  static const std::string text = kLuaPrelude;
  return text;
}

std::string lua_standalone(const Case& c) { return lua_prelude() + "\n" + c.lua; }

std::string classify_ups_error(const std::string& m) {
  auto has = [&](const char* s) { return m.find(s) != std::string::npos; };
  if (has("division by zero") || has("modulo by zero")) return "division by zero";
  if (has("is out of range") && (has("list") || has("index"))) return "index out of range";
  if (has("log() needs a number above 0")) return "log of a number not above 0";
  if (has("clamp(x, lo, hi) needs lo <= hi")) return "clamp bounds";
  if (has("not a real number")) return "non-finite number";
  if (has("sqrt() of a negative")) return "sqrt of a negative number";
  if ((has("asin()") || has("acos()")) && has("[-1, 1]")) return "asin or acos beyond [-1, 1]";
  if (has("returned no value")) return "returned no value";
  if (has("is used before it has a value")) return "used before it has a value";
  if (has("the program ran ") && has(" steps")) return "step budget";
  if (has("finite") || has("infinit") || has("overflow") || has("not a number") || has(" nan") || has(" inf"))
    return "non-finite number";
  return "ups: " + m;
}

Outcome run_ups(const std::string& program, long max_steps) {
  static const std::unique_ptr<kin::Robot> robot = kin::default_robot();
  Outcome o;
  lang::CompileResult cr = lang::compile_source(program, "oracle.ups", *robot);
  if (!cr.program) {
    o.error = "compile error";
    for (const auto& d : cr.errors) o.detail += lang::format(d);
    return o;
  }
  NullMachine machine(*robot);
  BoundedBuf buf(kOutputLimit);
  std::ostream out(&buf);
  out.exceptions(std::ios::badbit);   // let the limit's exception through
  {
    lang::Vm vm(*robot, machine, out);
    vm.set_limits(lang::VmLimits{max_steps, nullptr});
    try {
      vm.run(*cr.program);
    } catch (const lang::RuntimeError& e) {
      o.error = classify_ups_error(e.diag.message);
      o.detail = lang::format(e.diag);
    } catch (const lang::Interrupted& e) {
      o.error = "ups: interrupted";
      o.detail = lang::format(e.diag);
    } catch (const BoundedBuf::Full&) {
      o.error = "output limit";
    } catch (const std::ios::failure&) {
      o.error = "output limit";
    } catch (const std::exception& e) {
      o.error = std::string("ups: exception: ") + e.what();
    }
  }
  o.lines = split_lines(buf.str());
  return o;
}

std::vector<Outcome> run_lua(const std::vector<std::string>& programs, const std::string& lua) {
  std::vector<Outcome> outcomes(programs.size());
  char dir_template[] = "/tmp/ups-oracle-XXXXXX";
  const char* dir = mkdtemp(dir_template);
  auto fail_all = [&](const std::string& why) {
    for (auto& o : outcomes)
      if (o.error.empty() && o.lines.empty()) o.error = "lua process: " + why;
    return outcomes;
  };
  if (!dir) return fail_all(std::string("cannot make a temporary directory: ") + std::strerror(errno));
  const std::string d = dir;
  const std::string script = d + "/batch.lua", cases = d + "/cases", out_path = d + "/out", err_path = d + "/err";
  {
    std::ofstream s(script, std::ios::binary);
    s << lua_prelude() << "\nBATCH(arg[1])\n";
    std::ofstream c(cases, std::ios::binary);
    for (const auto& p : programs) c << '#' << p.size() << '\n' << p;
  }
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  std::vector<std::string> argv_s = {lua, script, cases};
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, lua.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  std::string why;
  if (rc != 0) {
    why = "cannot start '" + lua + "': " + std::strerror(rc);
  } else {
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      why = "'" + lua + "' " +
            (WIFEXITED(status) ? "exited with " + std::to_string(WEXITSTATUS(status)) : std::string("was killed")) + ": " +
            read_file(err_path);
    }
  }
  const std::string text = rc == 0 ? read_file(out_path) : "";
  std::size_t i = 0;
  for (const auto& line : split_lines(text)) {
    if (i >= outcomes.size()) break;
    if (line == "\1end") {
      ++i;
    } else if (line.rfind("\1error ", 0) == 0) {
      outcomes[i].error = line.substr(7);
    } else {
      outcomes[i].lines.push_back(line);
    }
  }
  if (i < outcomes.size()) {
    if (why.empty()) why = "its output ended after " + std::to_string(i) + " of " + std::to_string(outcomes.size()) + " programs";
    for (std::size_t k = i; k < outcomes.size(); ++k) outcomes[k].error = "lua process: " + why;
  }
  for (const auto& f : {script, cases, out_path, err_path}) std::remove(f.c_str());
  rmdir(d.c_str());
  return outcomes;
}

std::string difference_kind(const Outcome& u, const Outcome& l) {
  if (u.lines == l.lines && u.error == l.error) return "";
  const std::size_t n = std::min(u.lines.size(), l.lines.size());
  std::string where = "same lines";
  for (std::size_t i = 0; i < n && where == "same lines"; ++i)
    if (u.lines[i] != l.lines[i]) where = "a printed line differs";
  if (where == "same lines" && u.lines.size() != l.lines.size()) where = "one side printed more lines";
  auto end = [](const Outcome& o) { return o.error.empty() ? std::string("ended normally") : "error '" + o.error + "'"; };
  return where + "; ups " + end(u) + ", Lua " + end(l);
}

std::string compare(const Case& c, const Outcome& ups, const Outcome& lua, const std::string& reproduce,
                    const std::string& note) {
  if (ups.lines == lua.lines && ups.error == lua.error) return "";
  std::size_t first = 0;
  while (first < ups.lines.size() && first < lua.lines.size() && ups.lines[first] == lua.lines[first]) ++first;
  std::ostringstream r;
  r << "==== oracle: seed " << c.seed << ": ups and Lua differ ====\n";
  r << "reproduce: " << reproduce << "\n";
  if (!note.empty()) r << note << "\n";
  if (first < ups.lines.size() || first < lua.lines.size()) {
    r << "first difference at output line " << first + 1 << ":\n";
    r << "  ups: " << show_line(ups, first) << "\n";
    r << "  lua: " << show_line(lua, first) << "\n";
  } else {
    r << "the " << first << " printed lines agree; then ups " << ending(ups) << ", Lua " << ending(lua) << "\n";
  }
  r << "---- ups program ----\n" << numbered(c.ups);
  r << "---- Lua program (run after tests/oracle/prelude.lua) ----\n" << numbered(c.lua);
  r << "---- ups output ----\n" << output_block(ups);
  r << "---- Lua output ----\n" << output_block(lua);
  return r.str();
}

}  // namespace ups::oracle

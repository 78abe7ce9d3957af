// The session's half of the interactive session (the language's half is lang::Repl): the
// terminal (libedit: editing, Tab completion of keywords and defined names, history saved
// across sessions), the prompt, the REPL's own commands (:help, :quit, :where, :load,
// :robot), Ctrl-C (at the prompt it clears the line; during a statement it stops the arm and
// the statement and keeps every variable), and waiting for the arm between statements.
#include <editline/readline.h>

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "ups/session.hpp"
#include "machine.hpp"

namespace ups::session {

Outcome stopped(const rt::StopReport& s, double T);   // session.cpp

namespace {

const char* kKeywords[] = {"and", "or", "not", "if", "then", "elif", "else", "end", "while", "do", "for", "def",
                           "return", "print", "true", "false", "speed", "acceleration", "deceleration", "enable",
                           "disable", "move", "moves", "movec", "movesp", "wait", "sync", "set", "include", "global",
                           "loading", "to", "step", "on", "off", "output", "input", "front", "top", "actuator", "joint",
                           "trans", "rxyz", "vect", "sin", "cos", "tan", "asin", "acos", "atan2", "sqrt", "abs", "min",
                           "max", "here", "sinusoidalaccel", "sinusoidaldecel", "continuouspath", "quinticblend",
                           ":help", ":quit", ":where", ":load", ":robot"};

// What Tab completes: the keywords and every name the session has defined.
std::set<std::string>& words() {
  static std::set<std::string> w(std::begin(kKeywords), std::end(kKeywords));
  return w;
}
void learn(const std::string& line) {
  static const std::regex assign(R"(^\s*(?:global\s+)?([A-Za-z_][A-Za-z0-9_]*)\s*=[^=])"),
      def(R"(^\s*def\s+([A-Za-z_][A-Za-z0-9_]*))");
  std::smatch m;
  if (std::regex_search(line, m, assign) || std::regex_search(line, m, def)) words().insert(m[1]);
}
char* next_word(const char* text, int state) {
  static std::set<std::string>::const_iterator it;
  static std::string prefix;
  if (state == 0) {
    prefix = text;
    it = words().lower_bound(prefix);
  }
  if (it != words().end() && it->compare(0, prefix.size(), prefix) == 0) return strdup((it++)->c_str());
  return nullptr;
}
char** complete(const char* text, int, int) {
  rl_attempted_completion_over = 1;   // no file names
  return rl_completion_matches(text, next_word);
}

// One line from the terminal (libedit) or a pipe. Empty optional at the end of the input;
// `interrupted` when Ctrl-C cleared the line at the prompt.
std::optional<std::string> read_line(bool interactive, bool continuing, std::istream& in, bool& interrupted) {
  interrupted = false;
  if (!interactive) {
    std::string line;
    if (!std::getline(in, line)) return std::nullopt;
    return line;
  }
  char* s = readline(continuing ? "...  " : "ups> ");
  if (!s) {
    if (SignalGuard::signal() == SIGINT) interrupted = true;   // EINTR: the line is dropped
    return interrupted ? std::optional<std::string>("") : std::nullopt;
  }
  std::string line = s;
  if (!line.empty()) add_history(s);
  std::free(s);
  return line;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

std::string num(double v) {
  std::ostringstream o;
  o.precision(6);
  o << std::fixed << v;
  std::string s = o.str();
  while (s.find('.') != std::string::npos && (s.back() == '0' || s.back() == '.')) {
    const bool dot = s.back() == '.';
    s.pop_back();
    if (dot) break;
  }
  return s == "-0" ? "0" : s;
}

// A position in the language's syntax, in external units.
std::string actuator_text(const kin::Robot& r, const kin::Vec& q) {
  std::string s = "actuator(";
  for (int i = 0; i < r.num_actuators(); ++i) s += (i ? ", " : "") + num(kin::to_external(r.info().actuators[i].unit, q[i]));
  return s + ")";
}
std::string joint_text(const kin::Robot& r, const kin::Vec& phi) {
  std::string s = "joint(";
  for (int i = 0; i < r.num_joints(); ++i) s += (i ? ", " : "") + num(kin::to_external(r.info().joints[i].unit, phi[i]));
  return s + ")";
}
std::string trans_text(const kin::Pose& T) {
  const Eigen::Vector3d a = kin::to_rxyz(T.linear());
  return "trans(rxyz(" + num(kin::rad2deg(a[0])) + ", " + num(kin::rad2deg(a[1])) + ", " + num(kin::rad2deg(a[2])) +
         "), vect(" + num(T.translation().x()) + ", " + num(T.translation().y()) + ", " + num(T.translation().z()) + "))";
}

const char* kHelp =
    "Statements run as soon as they are complete (a block when its `end` arrives); the arm\n"
    "settles before the next prompt. The language: docs/language.md.\n"
    "  :where        the arm's commanded position in the three spaces\n"
    "  :load FILE    run FILE's lines as if typed (its names stay defined)\n"
    "  :robot        the robot: actuators and joints with their limits\n"
    "  :help         this text\n"
    "  :quit, quit, exit, Ctrl-D   leave (the arm comes to rest)\n"
    "Ctrl-C at the prompt clears the line; during a statement it stops the arm (a controlled stop)\n"
    "and the statement, and keeps every variable. Tab completes keywords and defined names.\n";

}  // namespace

int Session::repl(std::istream& in, std::ostream& out, std::ostream& err, bool interactive) {
  ReplOptions opt;
  opt.interactive = interactive;
  return repl(in, out, err, opt);
}

int Session::repl(std::istream& in, std::ostream& out, std::ostream& err, const ReplOptions& ro) {
  const bool interactive = ro.interactive;
  lang::CompileOptions copt;
  copt.io_count = drivers_.driver->count();
  out.setf(std::ios::unitbuf);
  lang::Repl repl(robot_, *machine_, out, copt);
  repl.vm().set_limits(vm_limits());
  if (auto refused = estop_at_start()) {
    err << format(refused->notes, cfg_.program);
    return code(refused->exit);
  }
  const bool own_signals = cfg_.signal == &SignalGuard::signal();
  if (own_signals) SignalGuard::set_interrupt(&ctl_->interrupt_flag());
  bool compile_errors = false, runtime_errors = false, terminated = false;
  const double T = ctl_->tick_seconds();
  ctl_->start();   // real time: the clock holds the arm from the start of the session
  if (interactive) {
    rl_attempted_completion_function = complete;
    if (!ro.history.empty()) {
      stifle_history(2000);
      read_history(ro.history.c_str());
    }
    if (!ro.banner.empty()) out << ro.banner;
  }

  // After every statement the arm settles before the next prompt: the statement's motion
  // finishes, or a stop in progress does. A stop ends the statement, not the session: the
  // variables stay, and the arm takes new motions from where it stopped.
  auto settle = [&] {
    std::optional<rt::StopReport> stop;
    try {
      stop = ctl_->settle();
    } catch (const std::exception& e) {
      err << format(Note{Note::Kind::Error, "", e.what()}, cfg_.program);
    }
    if (!stop) return;
    const Outcome o = stopped(*stop, T);
    err << format(o.notes, cfg_.program);
    if (stop->reason == rt::StopReason::Terminate) terminated = true;
    if (stop->reason != rt::StopReason::Operator && stop->reason != rt::StopReason::Terminate) runtime_errors = true;
    if (own_signals) SignalGuard::clear();
    ctl_->clear_stop();   // after a fault that allowed no stop, the stop stays: no motion more
  };
  // On a terminal, one line after a statement that moved the arm: its ticks and where it ended.
  auto result = [&](long ticks_before, long segs_before) {
    if (!interactive) return;
    const long segs = ctl_->totals().segments;   // report() keeps only the last ones
    if (segs == segs_before) return;
    const long ticks = ctl_->now() - ticks_before;
    out << "  moved: " << segs - segs_before << " segment" << (segs - segs_before == 1 ? "" : "s") << ", "
        << ticks << " ticks (" << num(ticks * T) << " s); at " << actuator_text(robot_, ctl_->commanded()) << "\n";
  };
  auto report = [&](const lang::Repl::Result& r) {
    switch (r.kind) {
      case lang::Repl::Result::More: return;
      case lang::Repl::Result::CompileError:
        compile_errors = true;
        for (const auto& d : r.diagnostics) err << lang::format(d);
        break;
      case lang::Repl::Result::RuntimeError:
        runtime_errors = true;
        for (const auto& d : r.diagnostics) err << lang::format(d);
        break;
      case lang::Repl::Result::Interrupted:
        // Where the statement was when it was stopped: the line a stop of an arm at rest names.
        if (!r.diagnostics.empty() && r.diagnostics.front().line > 0) ctl_->at(machine_location(r.diagnostics.front()));
        break;
      case lang::Repl::Result::Ran: break;
    }
    settle();
  };
  auto feed = [&](const std::string& line) {
    const long t0 = ctl_->now();
    const long s0 = ctl_->totals().segments;
    learn(line);
    const auto r = repl.feed(line);
    report(r);
    if (r.kind != lang::Repl::Result::More) result(t0, s0);
  };
  auto where = [&] {
    const kin::Vec q = ctl_->commanded();
    out << "  " << actuator_text(robot_, q) << "\n";
    kin::Vec phi;
    if (robot_.direct(q, phi)) {
      out << "  " << joint_text(robot_, phi) << "\n  " << trans_text(robot_.forward(phi)) << "\n";
    } else {
      out << "  (the joints and the pose are not known here: the direct kinematics failed)\n";
    }
  };
  auto robot_info = [&] {
    const auto& info = robot_.info();
    out << "  " << info.name << " (" << info.source << "): " << robot_.num_actuators() << " actuators, "
        << robot_.num_joints() << " joints, tick " << info.timing.tick_ms << " ms\n";
    for (const auto& a : info.actuators) {
      auto x = [&](double v) { return num(kin::to_external(a.unit, v)); };
      out << "  " << a.name << "  [" << x(a.min) << ", " << x(a.max) << "] " << kin::unit_name(a.unit) << "  vmax "
          << x(a.vmax) << "  amax " << x(a.amax) << "  dmax " << x(a.dmax) << "  home " << x(a.home) << "\n";
    }
    for (const auto& j : info.joints) {
      auto x = [&](double v) { return num(kin::to_external(j.unit, v)); };
      out << "  " << j.name << "  [" << x(j.min) << ", " << x(j.max) << "] " << kin::unit_name(j.unit) << "\n";
    }
  };
  // A line the REPL answers itself (only where a statement would start). True: handled.
  bool quit = false;
  auto own = [&](const std::string& raw) {
    if (repl.continuing()) return false;
    const std::string line = trim(raw);
    if (line == ":quit" || line == ":q" || line == "quit" || line == "exit") return quit = true;
    if (line.empty() || line[0] != ':') return false;
    const auto sp = line.find_first_of(" \t");
    const std::string cmd = line.substr(0, sp), arg = sp == std::string::npos ? "" : trim(line.substr(sp));
    if (cmd == ":help" || cmd == ":h" || cmd == ":?") out << kHelp;
    else if (cmd == ":where") where();
    else if (cmd == ":robot") robot_info();
    else if (cmd == ":load") {
      std::ifstream f(arg);
      if (arg.empty() || !f) {
        err << format(Note{Note::Kind::Error, "", ":load: cannot open '" + arg + "'"}, cfg_.program);
        runtime_errors = true;
      } else {
        std::string l;
        while (!terminated && std::getline(f, l)) feed(l);
        if (repl.continuing()) report(repl.finish());
      }
    } else {
      err << format(Note{Note::Kind::Error, "", "unknown command '" + cmd + "' (:help lists them)"}, cfg_.program);
      compile_errors = true;
    }
    return true;
  };
  while (!terminated && !quit) {
    bool cleared = false;
    auto line = read_line(interactive, repl.continuing(), in, cleared);
    if (!line) break;
    if (cleared) {   // Ctrl-C at the prompt: the line goes, the session stays
      repl.clear();
      SignalGuard::clear();
      ctl_->interrupt_flag() = false;
      out << "\n";
      continue;
    }
    if (SignalGuard::signal() == SIGTERM) break;
    if (own(*line)) continue;
    feed(*line);
  }
  if (!terminated) report(repl.finish());
  if (interactive) {
    out << '\n';
    if (!ro.history.empty()) write_history(ro.history.c_str());
  }
  const auto last = ctl_->finish();
  if (own_signals) SignalGuard::set_interrupt(nullptr);
  if (terminated || SignalGuard::signal() == SIGTERM) return code(Exit::Terminate);
  if (interactive) return code(Exit::Ok);
  if (runtime_errors) return code(Exit::Software);
  if (compile_errors) return code(Exit::Data);
  (void)last;
  return code(Exit::Ok);
}

}  // namespace ups::session

// Session: one program on a robot and its driver, in one pass. See ups/session.hpp.
#include <csignal>
#include <mutex>
#include <sstream>

#include "ups/session.hpp"

namespace ups::session {

std::string where(const plan::SourceLoc& loc) {
  if (loc.line <= 0) return {};
  return loc.file_name() + ":" + std::to_string(loc.line);
}

namespace {

lang::Diagnostic diagnostic(const plan::SourceLoc& loc, const std::string& msg) {
  lang::Diagnostic d;
  d.file = loc.file_name();
  d.line = loc.line;
  d.column = loc.column;
  d.message = msg;
  return d;
}

plan::SourceLoc location(const lang::Diagnostic& d) {
  plan::SourceLoc loc;
  loc.file = std::make_shared<const std::string>(d.file);
  loc.line = d.line;
  loc.column = d.column;
  return loc;
}

std::string seconds(double s) {
  std::ostringstream o;
  o.precision(6);
  o << s << " s";
  return o.str();
}

}  // namespace

std::string format(const Note& n, std::string_view program) {
  if (n.kind == Note::Kind::Diagnostic) return n.text;
  std::string out;
  if (!n.where.empty()) out = n.where + ": ";
  else if (!program.empty()) out = std::string(program) + ": ";
  if (n.kind == Note::Kind::Error) out += "error: ";
  out += n.text;
  out += '\n';
  return out;
}

std::string format(const std::vector<Note>& notes, std::string_view program) {
  std::string out;
  for (const auto& n : notes) out += format(n, program);
  return out;
}

// What a stop means for the run: its exit code and its note. One tick is named, the one the
// stop began at; the rest is told as ticks after it.
Outcome stopped(const rt::StopReport& s, double T) {
  Outcome out;
  out.stop = s;
  const std::string loc = where(s.loc);
  const std::string at = loc.empty() ? "" : " at " + loc;
  const std::string when = " (tick " + std::to_string(s.tick) + ", " + seconds(s.tick * T) + ")";
  std::string rest;
  if (!s.controlled) {
    rest = s.fault && s.fault->board_stops()
               ? "; the board brings the arm to rest itself within its deceleration limits"
               : "; no controlled stop was possible: the driver takes no set point more";
  } else if (!s.moving) {
    rest = "; the arm was at rest";
  } else if (s.rest_tick <= s.tick) {
    rest = "; the arm came to rest on that tick within its deceleration limits";
  } else {
    const long later = s.rest_tick - s.tick;
    rest = "; the arm came to rest " + std::to_string(later) + (later == 1 ? " tick" : " ticks") +
           " later within its deceleration limits";
  }
  Note n;
  switch (s.reason) {
    case rt::StopReason::Operator:
    case rt::StopReason::Terminate: {
      out.exit = s.reason == rt::StopReason::Terminate ? Exit::Terminate : Exit::Interrupt;
      const std::string who = s.signal == SIGINT    ? "SIGINT"
                              : s.signal == SIGTERM ? "SIGTERM"
                              : !s.message.empty()  ? s.message
                              : s.reason == rt::StopReason::Terminate ? "terminate" : "request";
      n.text = "stopped by the operator (" + who + ")" + at + when + rest;
      break;
    }
    case rt::StopReason::StopAfter:
      out.exit = Exit::Ok;
      n.text = "stopped " + s.message + ", as --stop-after asked," + at + when + rest;
      break;
    case rt::StopReason::EmergencyStop:
      out.exit = Exit::Software;
      n.kind = Note::Kind::Error;
      n.where = loc;
      n.text = "emergency stop: " + s.message + when + rest;
      break;
    case rt::StopReason::Fault:
    case rt::StopReason::Internal:
      out.exit = Exit::Software;
      n.kind = Note::Kind::Error;
      n.where = loc;
      n.text = s.message + when + rest;
      break;
    case rt::StopReason::Output:
      out.exit = Exit::Io;
      n.kind = Note::Kind::Error;
      n.text = s.message + "; the arm was stopped" + at + when + rest;
      break;
  }
  out.notes.push_back(n);
  out.message = format(out.notes, "");
  return out;
}

/// The VM's view of the arm: the controller, with the run's checks around every call.
class Session::Machine : public lang::Machine {
 public:
  Machine(Session& s, rt::Controller& c) : s_(s), c_(c) {}
  bool horizon_reached = false;
  /// Why the machine last interrupted the program (lang::Interrupted carries no reason): the
  /// run's outcome is decided from this and the controller's typed stop, not from the exception.
  enum class Interruption { None, Stop, Horizon, Output };
  Interruption interruption = Interruption::None;
  /// Moves on whenever the program gets somewhere: a motion that moves the arm (the planned
  /// end moves on) or time passing (lang::VmLimits::progress).
  std::atomic<std::uint64_t> progress{0};

  void motion(const plan::MotionCommand& cmd) override {
    call(cmd.loc, [&] { c_.submit(cmd); });
    if (s_.cfg_.horizon && c_.end_tick() * c_.tick_seconds() >= *s_.cfg_.horizon) {
      horizon_reached = true;
      interruption = Interruption::Horizon;
      throw lang::Interrupted(diagnostic(cmd.loc, "the check's horizon"));
    }
  }
  void sync(const plan::SourceLoc& loc) override {
    call(loc, [&] { c_.sync(loc); });
  }
  void dwell(double seconds, const plan::SourceLoc& loc) override {
    call(loc, [&] { c_.dwell(seconds, loc); });
  }
  void set_output(int n, bool on, const plan::SourceLoc& loc) override {
    call(loc, [&] { c_.set_output(n, on, loc); });
  }
  void wait_input(int n, bool on, const plan::SourceLoc& loc) override {
    call(loc, [&] { c_.wait_input(n, on, loc); });
  }
  kin::Vec here(const plan::SourceLoc& loc) override {
    return call(loc, [&] { return c_.here(loc); });
  }
  kin::Vec commanded(const plan::SourceLoc& loc) override {
    return call(loc, [&] { return c_.commanded(); });
  }

 private:
  // Every call: the outputs still work; a stop of the arm ends the program (Interrupted, which
  // the VM passes through); a runtime fault is an error at the statement's line.
  template <class F>
  auto call(const plan::SourceLoc& loc, F&& f) -> decltype(f()) {
    if (s_.check_outputs_ && !s_.output_failed_) {
      std::string why = s_.check_outputs_();
      if (!why.empty()) {
        s_.output_failed_ = true;
        std::lock_guard<std::mutex> lock(s_.failure_mu_);
        s_.output_failure_ = why;
        c_.request_stop(rt::StopReason::Output, why);
      }
    }
    if (s_.output_failed_) {
      interruption = Interruption::Output;
      throw lang::Interrupted(diagnostic(loc, s_.output_failure()));
    }
    c_.at(loc);
    struct Progress {   // after the call, however it ends
      Machine& m;
      ~Progress() {
        const auto p = static_cast<std::uint64_t>(m.c_.now()) + static_cast<std::uint64_t>(m.c_.end_tick());
        if (p != m.progress.load(std::memory_order_relaxed)) m.progress.store(p, std::memory_order_relaxed);
      }
    } progress_after{*this};
    try {
      return f();
    } catch (const rt::Stopped& e) {
      interruption = Interruption::Stop;
      throw lang::Interrupted(diagnostic(loc, e.what()));
    } catch (const plan::PlanError&) {
      throw;
    } catch (const rt::RuntimeFault& e) {
      throw plan::PlanError(plan::PlanError::Kind::Runtime, e.loc.line > 0 ? e.loc : loc, e.what());
    } catch (const rt::DriverError& e) {
      throw plan::PlanError(plan::PlanError::Kind::Runtime, loc, e.what());
    }
  }
  Session& s_;
  rt::Controller& c_;
};

Session::Session(const kin::Robot& robot, Drivers& drivers, Config cfg, std::ostream& prints)
    : robot_(robot), drivers_(drivers), cfg_(std::move(cfg)), prints_(prints) {
  rt::Controller::Options opt;
  opt.dynamics = drivers_.dynamics;
  opt.feedforward = drivers_.feedforward;
  opt.realtime = cfg_.realtime;
  opt.time_scale = cfg_.time_scale;
  opt.stop_after = cfg_.stop_after;
  opt.assume_inputs = cfg_.check && drivers_.external_inputs;
  opt.operator_stop = cfg_.signal;
  opt.report_segments = cfg_.report_segments;
  ctl_ = std::make_unique<rt::Controller>(robot_, *drivers_.driver, opt);
  machine_ = std::make_unique<Machine>(*this, *ctl_);
}

Session::~Session() = default;

// What bounds the program's VM: the steps without progress, the memory, the stop's flag.
lang::VmLimits Session::vm_limits() const {
  lang::VmLimits limits;
  limits.max_steps = cfg_.max_steps;
  limits.interrupt = &ctl_->interrupt_flag();
  limits.progress = &machine_->progress;
  limits.max_memory = cfg_.max_memory;
  return limits;
}

// A run does not start while the emergency-stop input is active: it would be stopped at its
// first tick, after whatever the program did before its first motion (outputs, prints).
std::optional<Outcome> Session::estop_at_start() {
  const auto& safety = robot_.info().safety;
  if (safety.estop_input <= 0) return std::nullopt;
  drivers_.driver->advance(0);   // emulated inputs due at the start
  if (drivers_.driver->input(safety.estop_input) != safety.estop_active) return std::nullopt;
  Outcome out;
  out.exit = Exit::Software;
  out.notes.push_back({Note::Kind::Error, "",
                       "the emergency-stop input " + std::to_string(safety.estop_input) + " is " +
                           (safety.estop_active ? "on" : "off") + " (active): the run does not start until it is released"});
  out.message = format(out.notes, "");
  return out;
}

rt::Controller& Session::controller() { return *ctl_; }

void Session::on_tick(std::function<void(const rt::Command&, const kin::Vec&)> f) {
  tick_ = std::move(f);
  install_tick();
}

void Session::check_outputs(std::function<std::string()> f) {
  check_outputs_ = std::move(f);
  install_tick();
}

void Session::outputs_failed(std::function<bool()> f) {
  outputs_failed_ = std::move(f);
  install_tick();
}

// The controller's on_tick: the caller's, then the check of the outputs, so a failure is
// seen within a tick even while the program waits. On the clock thread in real time: the
// check is the lock-free flag when there is one, and the stop request takes no lock; the
// failure is worded later, on the program's thread (output_failure).
void Session::install_tick() {
  ctl_->on_tick([this](const rt::Command& c, const kin::Vec& m) {
    if (tick_) tick_(c, m);
    if (output_failed_.load(std::memory_order_relaxed)) return;
    if (outputs_failed_) {
      if (outputs_failed_()) {
        output_failed_ = true;
        ctl_->request_stop(rt::StopReason::Output);
      }
    } else if (check_outputs_) {
      std::string why = check_outputs_();
      if (!why.empty()) {
        output_failed_ = true;
        {
          std::lock_guard<std::mutex> lock(failure_mu_);
          output_failure_ = why;
        }
        ctl_->request_stop(rt::StopReason::Output, why);
      }
    }
  });
}

std::string Session::output_failure() const {
  std::lock_guard<std::mutex> lock(failure_mu_);
  if (output_failure_.empty() && check_outputs_) return check_outputs_();
  return output_failure_;
}

Outcome Session::run(const lang::Program& program) {
  std::unique_ptr<lang::TraceMachine> traced;
  lang::Machine* m = machine_.get();
  if (cfg_.trace_commands) {
    traced = std::make_unique<lang::TraceMachine>(robot_, machine_.get(), *cfg_.trace_commands);
    m = traced.get();
  }
  if (auto refused = estop_at_start()) return *refused;
  lang::Vm vm(robot_, *m, prints_);
  vm.set_limits(vm_limits());
  vm.set_io_count(drivers_.driver->count());
  if (cfg_.signal == &SignalGuard::signal()) SignalGuard::set_interrupt(&ctl_->interrupt_flag());
  // Real time: the clock runs from the start of the run, whatever the program does, so the
  // run's time passes and a stop reaches a program that never calls the machine.
  ctl_->start();
  std::optional<lang::Diagnostic> error;
  try {
    vm.run(program);
  } catch (const lang::Interrupted& e) {
    // A stop (the controller has its report), the check's horizon, or a failed output. The
    // line the program was at is the one a stop of an arm at rest names.
    if (e.diag.line > 0) ctl_->at(location(e.diag));
  } catch (const lang::RuntimeError& e) {
    error = e.diag;
  }
  prints_.flush();
  Outcome out;
  out.stop = ctl_->finish();   // the arm comes to rest, however the program ended
  if (cfg_.signal == &SignalGuard::signal()) SignalGuard::set_interrupt(nullptr);

  const double T = ctl_->tick_seconds();
  auto done = [&](Outcome o) {
    o.message = format(o.notes, "");
    return o;
  };
  using I = Machine::Interruption;
  if (output_failed_ || machine_->interruption == I::Output) {
    out.exit = Exit::Io;
    out.notes.push_back({Note::Kind::Error, "", output_failure() + "; the arm was stopped"});
    return done(std::move(out));
  }
  if (error) {
    out.exit = Exit::Software;
    out.error = error;
    out.notes.push_back({Note::Kind::Diagnostic, "", lang::format(*error)});
    if (out.stop)
      out.notes.push_back({Note::Kind::Info, "", "then " + std::string(rt::stop_reason_name(out.stop->reason)) + " (" +
                                                    out.stop->message + ")"});
    return done(std::move(out));
  }
  if (machine_->interruption == I::Horizon && !out.stop) {
    out.exit = Exit::Incomplete;
    out.horizon_reached = true;
    out.notes.push_back({Note::Kind::Diagnostic, "",
                         "check: stopped at the horizon, " + seconds(*cfg_.horizon) +
                             " of planned motion; the program goes on beyond it, unchecked\n"});
    return done(std::move(out));
  }
  if (!out.stop) return out;
  Outcome o = stopped(*out.stop, T);
  out.exit = o.exit;
  out.notes = std::move(o.notes);
  return done(std::move(out));
}

}  // namespace ups::session


// ---- the interactive session ----
#include <editline/readline.h>

#include <csignal>
#include <cstdlib>

namespace ups::session {

namespace {
// One line from the terminal (libedit: editing, history) or a pipe. Empty optional at the
// end of the input; `interrupted` when Ctrl-C cleared the line at the prompt.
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
}  // namespace

int Session::repl(std::istream& in, std::ostream& out, std::ostream& err, bool interactive) {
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
        if (!r.diagnostics.empty() && r.diagnostics.front().line > 0) ctl_->at(location(r.diagnostics.front()));
        break;
      case lang::Repl::Result::Ran: break;
    }
    settle();
  };
  while (!terminated) {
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
    report(repl.feed(*line));
  }
  if (!terminated) report(repl.finish());
  if (interactive) out << '\n';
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

// Session: one program on a robot and its driver, in one pass. See ups/session.hpp.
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

std::string seconds(double s) {
  std::ostringstream o;
  o.precision(6);
  o << s << " s";
  return o.str();
}

}  // namespace

// What a stop means for the run: its exit code and its message.
Outcome stopped(const rt::StopReport& s, double T) {
  Outcome out;
  out.stop = s;
  const std::string at = where(s.loc).empty() ? "" : " at " + where(s.loc);
  const std::string when = " (tick " + std::to_string(s.tick) + ", " + seconds(s.tick * T) + ")";
  const std::string rest = s.controlled ? "; the arm came to rest at tick " + std::to_string(s.rest_tick) +
                                              " within its deceleration limits"
                                        : "; no controlled stop was possible: the driver takes no set point more";
  switch (s.reason) {
    case rt::StopReason::Operator:
      out.exit = Exit::Interrupt;
      out.message = "upsrun: stopped by the operator" + at + when + rest + "\n";
      break;
    case rt::StopReason::Terminate:
      out.exit = Exit::Terminate;
      out.message = "upsrun: stopped by the operator (SIGTERM)" + at + when + rest + "\n";
      break;
    case rt::StopReason::StopAfter:
      out.exit = Exit::Ok;
      out.message = "upsrun: stopped " + s.message + ", as --stop-after asked," + at + when + rest + "\n";
      break;
    case rt::StopReason::EmergencyStop:
      out.exit = Exit::Software;
      out.message = (at.empty() ? "upsrun" : where(s.loc)) + ": error: emergency stop: " + s.message + when + rest + "\n";
      break;
    case rt::StopReason::Fault:
      out.exit = Exit::Software;
      out.message = (at.empty() ? "upsrun" : where(s.loc)) + ": error: " + s.message + when + rest + "\n";
      break;
  }
  return out;
}

/// The VM's view of the arm: the controller, with the run's checks around every call.
class Session::Machine : public lang::Machine {
 public:
  Machine(Session& s, rt::Controller& c) : s_(s), c_(c) {}
  bool horizon_reached = false;

  void motion(const plan::MotionCommand& cmd) override {
    call(cmd.loc, [&] { c_.submit(cmd); });
    if (s_.cfg_.horizon && c_.end_tick() * c_.tick_seconds() >= *s_.cfg_.horizon) {
      horizon_reached = true;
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
        c_.request_stop(rt::StopReason::Fault, why);
      }
    }
    if (s_.output_failed_) throw lang::Interrupted(diagnostic(loc, s_.output_failure()));
    try {
      return f();
    } catch (const rt::Stopped& e) {
      throw lang::Interrupted(diagnostic(loc, e.what()));
    } catch (const plan::PlanError&) {
      throw;
    } catch (const rt::RuntimeFault& e) {
      throw plan::PlanError(e.loc.line > 0 ? e.loc : loc, e.what());
    } catch (const rt::DriverError& e) {
      throw plan::PlanError(loc, e.what());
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
  ctl_ = std::make_unique<rt::Controller>(robot_, *drivers_.driver, opt);
  machine_ = std::make_unique<Machine>(*this, *ctl_);
}

Session::~Session() = default;

rt::Controller& Session::controller() { return *ctl_; }

void Session::on_tick(std::function<void(const rt::Command&, const kin::Vec&)> f) {
  tick_ = std::move(f);
  install_tick();
}

void Session::check_outputs(std::function<std::string()> f) {
  check_outputs_ = std::move(f);
  install_tick();
}

// The controller's on_tick: the caller's, then the check of the outputs, so a failure is
// seen within a tick even while the program waits (a stop request takes no lock).
void Session::install_tick() {
  ctl_->on_tick([this](const rt::Command& c, const kin::Vec& m) {
    if (tick_) tick_(c, m);
    if (check_outputs_ && !output_failed_.load(std::memory_order_relaxed)) {
      std::string why = check_outputs_();
      if (!why.empty()) {
        output_failed_ = true;
        {
          std::lock_guard<std::mutex> lock(failure_mu_);
          output_failure_ = why;
        }
        ctl_->request_stop(rt::StopReason::Fault, why);
      }
    }
  });
}

std::string Session::output_failure() const {
  std::lock_guard<std::mutex> lock(failure_mu_);
  return output_failure_;
}

Outcome Session::run(const lang::Program& program) {
  std::unique_ptr<lang::TraceMachine> traced;
  lang::Machine* m = machine_.get();
  if (cfg_.trace_commands) {
    traced = std::make_unique<lang::TraceMachine>(robot_, machine_.get(), *cfg_.trace_commands);
    m = traced.get();
  }
  lang::Vm vm(robot_, *m, prints_);
  vm.set_limits({cfg_.max_steps, &ctl_->interrupt_flag()});
  vm.set_io_count(drivers_.driver->count());
  if (cfg_.signal == &SignalGuard::signal()) SignalGuard::set_interrupt(&ctl_->interrupt_flag());
  std::optional<lang::Diagnostic> error;
  try {
    vm.run(program);
  } catch (const lang::Interrupted&) {
    // A stop (the controller has its report), the check's horizon, or a failed output.
  } catch (const lang::RuntimeError& e) {
    error = e.diag;
  }
  prints_.flush();
  Outcome out;
  out.stop = ctl_->finish();   // the arm comes to rest, however the program ended
  if (cfg_.signal == &SignalGuard::signal()) SignalGuard::set_interrupt(nullptr);

  const double T = ctl_->tick_seconds();
  if (output_failed_) {
    out.exit = Exit::Io;
    out.message = "upsrun: error: " + output_failure() + "; the arm was stopped\n";
    return out;
  }
  if (error) {
    out.exit = Exit::Software;
    out.message = lang::format(*error);
    if (out.stop) out.message += "upsrun: then " + std::string(rt::stop_reason_name(out.stop->reason)) + " (" + out.stop->message + ")\n";
    return out;
  }
  if (machine_->horizon_reached && !out.stop) {
    out.horizon_reached = true;
    out.message = "check: stopped at the horizon, " + seconds(*cfg_.horizon) +
                  " of planned motion; the program goes on beyond it, unchecked\n";
    return out;
  }
  if (!out.stop) return out;
  const Outcome o = stopped(*out.stop, T);
  out.exit = o.exit;
  out.message = o.message;
  return out;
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
  repl.vm().set_limits({0, &ctl_->interrupt_flag()});
  const bool own_signals = cfg_.signal == &SignalGuard::signal();
  if (own_signals) SignalGuard::set_interrupt(&ctl_->interrupt_flag());
  bool compile_errors = false, runtime_errors = false, terminated = false;
  const double T = ctl_->tick_seconds();

  // After every statement the arm settles before the next prompt: the statement's motion
  // finishes, or a stop in progress does. A stop ends the statement, not the session: the
  // variables stay, and the arm takes new motions from where it stopped.
  auto settle = [&] {
    std::optional<rt::StopReport> stop;
    try {
      stop = ctl_->settle();
    } catch (const std::exception& e) {
      err << "upsrun: error: " << e.what() << "\n";
    }
    if (!stop) return;
    const Outcome o = stopped(*stop, T);
    err << o.message;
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

// Session: one program on a robot and its driver, in one pass. See ups/session.hpp.
#include <mutex>
#include <sstream>

#include "ups/session.hpp"
#include "machine.hpp"

namespace ups::session {

std::string where(const plan::SourceLoc& loc) {
  if (loc.line <= 0) return {};
  return loc.file_name() + ":" + std::to_string(loc.line);
}

namespace {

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

Session::Session(const kin::Robot& robot, Drivers& drivers, Config cfg, std::ostream& prints)
    : robot_(robot), drivers_(drivers), cfg_(std::move(cfg)), prints_(prints) {
  rt::Controller::Options opt;
  opt.dynamics = drivers_.dynamics;
  opt.realtime = cfg_.realtime;
  opt.time_scale = cfg_.time_scale;
  opt.stop_after = cfg_.stop_after;
  opt.assume_inputs = cfg_.check && drivers_.external_inputs;
  opt.operator_stop = cfg_.signal;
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
  out.message = "upsrun: error: the emergency-stop input " + std::to_string(safety.estop_input) + " is " +
                (safety.estop_active ? "on" : "off") + " (active): the run does not start until it is released\n";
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

Outcome Session::run(const lang::Program& program) { return run_program(program, false); }
Outcome Session::run_kept(const lang::Program& program) { return run_program(program, true); }

Outcome Session::run_program(const lang::Program& program, bool keep) {
  if (keep && ctl_->faulted()) {
    Outcome out;
    out.exit = Exit::Software;
    out.message = "upsrun: error: the driver has faulted and takes no set point more\n";
    return out;
  }
  std::unique_ptr<lang::TraceMachine> traced;
  lang::Machine* m = machine_.get();
  if (cfg_.trace_commands) {
    traced = std::make_unique<lang::TraceMachine>(robot_, machine_.get(), *cfg_.trace_commands);
    m = traced.get();
  }
  // A kept session's clock may be running: the driver is the clock thread's then, and the
  // controller's own check of the emergency-stop input stops a run at its first tick.
  if (!keep)
    if (auto refused = estop_at_start()) return *refused;
  lang::Vm vm(robot_, *m, prints_);
  vm.set_limits(vm_limits());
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
  out.stop = keep ? ctl_->settle() : ctl_->finish();   // the arm comes to rest, however the program ended
  if (keep && out.stop && !ctl_->faulted()) ctl_->clear_stop();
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



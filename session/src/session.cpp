// Session: one program on a robot and its driver, in one pass. See ups/session.hpp.
#include <csignal>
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

Outcome Session::run(const lang::Program& program) { return run_program(program, false); }
Outcome Session::run_kept(const lang::Program& program) { return run_program(program, true); }

Outcome Session::run_program(const lang::Program& program, bool keep) {
  if (keep && ctl_->faulted()) {
    Outcome out;
    out.exit = Exit::Software;
    out.message = "upsrun: error: the driver has faulted and takes no set point more\n";
    return out;
  }
  machine_->interruption = Machine::Interruption::None;   // a kept session: this run's own
  machine_->horizon_reached = false;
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
  // Real time: the clock runs from the start of the run, whatever the program does, so the
  // run's time passes and a stop reaches a program that never calls the machine.
  ctl_->start();
  std::optional<lang::Diagnostic> error;
  try {
    vm.run(program);
  } catch (const lang::Interrupted& e) {
    // A stop (the controller has its report), the check's horizon, or a failed output. The
    // line the program was at is the one a stop of an arm at rest names.
    if (e.diag.line > 0) ctl_->at(machine_location(e.diag));
  } catch (const lang::RuntimeError& e) {
    error = e.diag;
  }
  prints_.flush();
  Outcome out;
  out.stop = keep ? ctl_->settle() : ctl_->finish();   // the arm comes to rest, however the program ended
  if (keep && out.stop && !ctl_->faulted()) ctl_->clear_stop();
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



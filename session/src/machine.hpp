// Internal: the VM's view of the arm (lang::Machine over the controller, with the run's
// checks around every call), shared by the run (session.cpp) and the REPL (repl.cpp).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "ups/session.hpp"

namespace ups::session {

inline lang::Diagnostic machine_diagnostic(const plan::SourceLoc& loc, const std::string& msg) {
  lang::Diagnostic d;
  d.file = loc.file_name();
  d.line = loc.line;
  d.column = loc.column;
  d.message = msg;
  return d;
}

inline plan::SourceLoc machine_location(const lang::Diagnostic& d) {
  plan::SourceLoc loc;
  loc.file = std::make_shared<const std::string>(d.file);
  loc.line = d.line;
  loc.column = d.column;
  return loc;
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
    s_.planned_end_.store(c_.end_tick(), std::memory_order_relaxed);
    if (s_.cfg_.horizon && c_.end_tick() * c_.tick_seconds() >= *s_.cfg_.horizon) {
      horizon_reached = true;
      interruption = Interruption::Horizon;
      throw lang::Interrupted(machine_diagnostic(cmd.loc, "the check's horizon"));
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
  bool input(int n, const plan::SourceLoc& loc) override {
    return call(loc, [&] { return c_.input(n, loc); });
  }
  bool output(int n, const plan::SourceLoc& loc) override {
    return call(loc, [&] { return c_.output(n, loc); });
  }
  bool wait_input_for(int n, bool on, double timeout, const plan::SourceLoc& loc) override {
    return call(loc, [&] { return c_.wait_input(n, on, timeout, loc); });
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
      throw lang::Interrupted(machine_diagnostic(loc, s_.output_failure()));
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
      throw lang::Interrupted(machine_diagnostic(loc, e.what()));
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

}  // namespace ups::session

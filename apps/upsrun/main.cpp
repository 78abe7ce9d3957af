// upsrun — run a robot program on the UPSarm (or another robot description).
//
//   upsrun [--robot FILE] [--plan-json PATH|-] [--trace PATH] [--check] [--disasm]
//          [--describe-robot] [--driver emulator|ideal] [--input N=on@T ...] [--loopback]
//          [--realtime [--time-scale X]] [SCRIPT]
//
// Wiring only: options, the Machine adapter from the language to the controller, printing.
// Exit codes (sysexits): 0 ok, 64 usage, 65 compile error (or a bad robot description),
// 70 runtime error, 74 I/O error.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <unistd.h>

#include "../cli_exit.hpp"
#include "ups/kinematics.hpp"
#include "ups/lang.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

namespace {

constexpr int kOk = 0, kUsage = 64, kCompile = 65, kRuntime = 70, kIo = 74;

using ups::kin::Robot;

/// The language's view of the arm, over the runtime's controller.
class ControllerMachine : public ups::lang::Machine {
 public:
  explicit ControllerMachine(ups::rt::Controller& c) : c_(c) {}
  void motion(const ups::plan::MotionCommand& cmd) override { c_.submit(cmd); }
  void sync(const ups::plan::SourceLoc&) override { c_.sync(); }
  void dwell(double seconds, const ups::plan::SourceLoc&) override { c_.dwell(seconds); }
  void set_output(int n, bool on, const ups::plan::SourceLoc& loc) override { c_.set_output(n, on, loc); }
  void wait_input(int n, bool on, const ups::plan::SourceLoc& loc) override { c_.wait_input(n, on, loc); }
  ups::kin::Vec here(const ups::plan::SourceLoc&) override { return c_.here(); }
  ups::kin::Vec commanded(const ups::plan::SourceLoc&) override { return c_.commanded(); }

 private:
  ups::rt::Controller& c_;
};

std::string num(double v, int prec = 6) {
  std::ostringstream o;
  o << std::setprecision(prec) << v;
  return o.str();
}

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') o += '\\', o += ch;
    else if (static_cast<unsigned char>(ch) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", ch);
      o += b;
    } else o += ch;
  }
  return o + "\"";
}

void describe_robot(const Robot& r, std::ostream& out) {
  const auto& info = r.info();
  out << "{\"name\": " << json_string(info.name) << ", \"tick_ms\": " << info.timing.tick_ms << ", \"actuators\": [";
  for (std::size_t i = 0; i < info.actuators.size(); ++i) {
    const auto& a = info.actuators[i];
    auto x = [&](double v) { return num(ups::kin::to_external(a.unit, v), 10); };
    out << (i ? ", " : "") << "{\"name\": " << json_string(a.name) << ", \"unit\": \""
        << ups::kin::unit_name(a.unit) << "\", \"min\": " << x(a.min) << ", \"max\": " << x(a.max)
        << ", \"vmax\": " << x(a.vmax) << ", \"amax\": " << x(a.amax) << ", \"dmax\": " << x(a.dmax)
        << ", \"home\": " << x(a.home) << "}";
  }
  out << "], \"joints\": [";
  for (std::size_t i = 0; i < info.joints.size(); ++i) {
    const auto& j = info.joints[i];
    auto x = [&](double v) { return num(ups::kin::to_external(j.unit, v), 10); };
    out << (i ? ", " : "") << "{\"name\": " << json_string(j.name) << ", \"unit\": \"" << ups::kin::unit_name(j.unit)
        << "\", \"min\": " << x(j.min) << ", \"max\": " << x(j.max) << "}";
  }
  out << "]";
  auto box = [&](const ups::kin::Box& b) {
    out << "{\"name\": " << json_string(b.name) << ", \"min\": [" << num(b.min.x(), 10) << ", " << num(b.min.y(), 10)
        << ", " << num(b.min.z(), 10) << "], \"max\": [" << num(b.max.x(), 10) << ", " << num(b.max.y(), 10) << ", "
        << num(b.max.z(), 10) << "]}";
  };
  if (info.workspace) {   // beyond the keys: where the TCP may go
    out << ", \"workspace\": ";
    box(*info.workspace);
  }
  if (!info.obstacles.empty()) {
    out << ", \"obstacles\": [";
    for (std::size_t i = 0; i < info.obstacles.size(); ++i) {
      if (i) out << ", ";
      box(info.obstacles[i]);
    }
    out << "]";
  }
  out << "}\n";
}

long total_ticks(const ups::rt::Controller& c) {
  return c.report().empty() ? 0 : c.end_tick();
}

void plan_json(const ups::rt::Controller& c, int tick_ms, std::ostream& out) {
  out << "{\"tick_ms\": " << tick_ms << ", \"total_ticks\": " << total_ticks(c) << ", \"segments\": [";
  bool first = true;
  for (const auto& s : c.report()) {
    out << (first ? "" : ", ") << "{\"index\": " << s.index << ", \"line\": " << s.line << ", \"command\": "
        << json_string(s.command) << ", \"start_tick\": " << s.start_tick << ", \"accel_ticks\": " << s.accel_ticks
        << ", \"slew_ticks\": " << s.slew_ticks << ", \"decel_ticks\": " << s.decel_ticks
        << ", \"blend_ticks\": " << s.blend_ticks << "}";
    first = false;
  }
  out << "]}\n";
}

void segment_table(const ups::rt::Controller& c, std::ostream& out) {
  out << " seg  line  command   start  accel   slew  decel  blend     end\n";
  for (const auto& s : c.report()) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%4d  %4d  %-7s  %6ld  %5d  %5d  %5d  %5d  %6ld\n", s.index, s.line,
                  s.command.c_str(), s.start_tick, s.accel_ticks, s.slew_ticks, s.decel_ticks, s.blend_ticks,
                  s.end_tick);
    out << buf;
  }
  const long total = total_ticks(c);
  out << "total " << total << " ticks (" << num(total * c.tick_seconds(), 6) << " s)\n";
}

/// The trace: one row per trajectory tick, external units.
class TraceWriter {
 public:
  TraceWriter(std::ostream& out, const Robot& r) : out_(out), r_(r) {
    out_ << "tick,t";
    for (const char* p : {"q", "qd", "qdd"})
      for (int i = 1; i <= r.num_actuators(); ++i) out_ << ',' << p << i;
    for (int i = 1; i <= r.num_actuators(); ++i) out_ << ",m" << i;
    out_ << ",x,y,z,rx,ry,rz\n";   // the set point's TCP: vect (in) and rxyz (deg)
    out_ << std::setprecision(10);
  }
  void row(const ups::rt::Command& c, const ups::kin::Vec& measured, double tick_s) {
    out_ << c.tick << ',' << c.tick * tick_s;
    const auto& acts = r_.info().actuators;
    for (const ups::kin::Vec* v : {&c.q, &c.qd, &c.qdd, &measured})
      for (int i = 0; i < r_.num_actuators(); ++i) out_ << ',' << ups::kin::to_external(acts[i].unit, (*v)[i]);
    ups::kin::Vec phi(r_.num_joints());
    if (r_.direct(c.q, phi, seeded_ ? &phi_ : nullptr)) {
      phi_ = phi;
      seeded_ = true;
      const ups::kin::Pose T = r_.forward(phi);
      const Eigen::Vector3d a = ups::kin::to_rxyz(T.linear());
      out_ << ',' << T.translation().x() << ',' << T.translation().y() << ',' << T.translation().z() << ','
           << ups::kin::rad2deg(a[0]) << ',' << ups::kin::rad2deg(a[1]) << ',' << ups::kin::rad2deg(a[2]);
    } else {
      out_ << ",,,,,,";
    }
    out_ << '\n';
  }

 private:
  std::ostream& out_;
  const Robot& r_;
  ups::kin::Vec phi_;
  bool seeded_ = false;
};

/// An emulated input event: "N=on@T" or "N=off@T" (input N changes at T seconds).
struct InputEvent {
  int n = 0;
  bool on = true;
  double t = 0;
};

bool parse_input_event(const std::string& spec, InputEvent& ev) {
  const auto eq = spec.find('='), at = spec.find('@');
  if (eq == std::string::npos || at == std::string::npos || at < eq) return false;
  try {
    std::size_t used = 0;
    ev.n = std::stoi(spec.substr(0, eq), &used);
    if (used != eq || ev.n < 1) return false;   // I/O numbers start at 1
    const std::string state = spec.substr(eq + 1, at - eq - 1);
    if (state != "on" && state != "off") return false;
    ev.on = state == "on";
    const std::string t = spec.substr(at + 1);
    ev.t = std::stod(t, &used);
    return used == t.size() && ev.t >= 0;
  } catch (const std::exception&) {
    return false;
  }
}

/// Emulated I/O as the options ask: scheduled inputs, outputs looped back to inputs.
void configure_io(ups::rt::IdealDriver& io, const std::vector<InputEvent>& events, bool loopback) {
  for (const auto& e : events) io.schedule_input(e.n, e.on, e.t);
  io.set_loopback(loopback);
}

void print_diag(const ups::lang::Diagnostic& d) { std::cerr << ups::lang::format(d); }

std::string loc_prefix(const ups::plan::SourceLoc& loc) {
  if (loc.line <= 0) return "upsrun: error: ";   // not from a statement (e.g. the driver)
  return loc.file_name() + ":" + std::to_string(loc.line) + ":" + std::to_string(loc.column) + ": error: ";
}

/// After an error: let the queued, already checked motion come to its planned stop. If the
/// driver itself is what failed, there is nothing more to send; say so once.
void settle(ups::rt::Controller& c) {
  if (c.faulted()) return;   // the servos tripped: nothing more can be sent
  try {
    c.sync();
  } catch (const std::exception& e) {
    std::cerr << "upsrun: error: while bringing the arm to rest: " << e.what() << "\n";
  }
}

/// Runs `prog` on `ctl` through `machine` (the controller's adapter, traced or not), with
/// `print` output to `prints`. Errors are printed; returns the exit code. After an error in a
/// real run (`settle_after_error`), the queued — planned and checked — motion is let finish,
/// so the arm comes to rest on a planned stop rather than wherever the error found it.
int run_program(const Robot& robot, const ups::lang::Program& prog, ups::rt::Controller& ctl,
                ups::lang::Machine& machine, std::ostream& prints, bool settle_after_error, int io_count) {
  auto failed = [&](const auto& report) {
    prints.flush();
    std::cout.flush();
    report();
    if (settle_after_error) settle(ctl);
    return kRuntime;
  };
  try {
    ups::lang::Vm vm(robot, machine, prints);
    vm.set_io_count(io_count);
    vm.run(prog);
    ctl.sync();
  } catch (const ups::lang::RuntimeError& e) {
    return failed([&] { print_diag(e.diag); });
  } catch (const ups::plan::PlanError& e) {
    return failed([&] { std::cerr << loc_prefix(e.loc) << e.what() << "\n"; });
  } catch (const ups::rt::RuntimeFault& e) {
    return failed([&] { std::cerr << loc_prefix(e.loc) << e.what() << "\n"; });
  }
  return kOk;
}

/// The driver `name` asks for (emulator, ideal, net:HOST:PORT), with the feedforward model
/// the controller should use. Returns 0 or the exit code of the error it printed.
int make_driver(const std::string& name, const Robot& robot, const std::vector<InputEvent>& inputs, bool loopback,
                ups::rt::Controller::Options& opt, std::unique_ptr<ups::rt::Driver>& driver) {
  if (name.rfind("net:", 0) == 0) {
    const std::string spec = name.substr(4);
    const auto colon = spec.rfind(':');
    int port = -1;
    try {
      if (colon != std::string::npos) port = std::stoi(spec.substr(colon + 1));
    } catch (const std::exception&) {
    }
    if (colon == std::string::npos || port <= 0) {
      std::cerr << "upsrun: error: --driver " << name << ": expected net:HOST:PORT\n";
      return kUsage;
    }
    try {
      opt.dynamics = ups::rt::default_dynamics(robot.info());
      driver = std::make_unique<ups::rt::NetDriver>(robot.info(), opt.dynamics, spec.substr(0, colon), port);
      driver->start(robot.home());   // is the board there? (an I/O error, before anything runs)
    } catch (const ups::rt::RuntimeFault& e) {
      std::cerr << "upsrun: error: " << e.what() << "\n";
      return kIo;
    }
    return kOk;
  }
  if (name == "ideal") {
    auto ideal = std::make_unique<ups::rt::IdealDriver>(robot.num_actuators());
    configure_io(*ideal, inputs, loopback);
    driver = std::move(ideal);
    return kOk;
  }
  if (name == "emulator") {
    auto servo = std::make_unique<ups::rt::ServoEmulator>(robot.info());
    configure_io(servo->io(), inputs, loopback);
    opt.dynamics = servo->model();
    driver = std::move(servo);
    return kOk;
  }
  std::cerr << "upsrun: error: --driver " << name << ": expected emulator, ideal or net:HOST:PORT\n";
  return kUsage;
}

/// The worst following error of the emulated servos, in the axis's own unit and in counts.
void servo_summary(const ups::rt::ServoEmulator& servo, const Robot& robot, std::ostream& out) {
  int worst = 0;
  double worst_counts = -1;
  const auto& acts = robot.info().actuators;
  for (int i = 0; i < robot.num_actuators(); ++i) {
    const double counts = servo.max_following_error()[i] * acts[i].counts_per_unit *
                          (acts[i].unit == ups::kin::Unit::Degree ? 180.0 / ups::kin::kPi : 1.0);
    if (counts > worst_counts) worst_counts = counts, worst = i;
  }
  const auto& a = acts[worst];
  out << servo.name() << ": " << servo.samples() << " servo samples; largest following error "
      << num(ups::kin::to_external(a.unit, servo.max_following_error()[worst]), 3) << " "
      << ups::kin::unit_name(a.unit) << " (" << a.name << ", " << num(worst_counts, 3) << " counts)\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"upsrun: run a robot program (Cheng's UPSarm language) on the built-in emulator"};
  std::string robot_file, plan_json_path, trace_path, script;
  std::string driver_name = "emulator";
  bool check = false, describe = false, disasm = false;
  app.add_option("--robot", robot_file, "robot description (TOML); default: the built-in UPSarm");
  app.add_option("--plan-json", plan_json_path, "write the planned segments as JSON to PATH (- for stdout)");
  app.add_option("--trace", trace_path, "write one CSV row per trajectory tick to PATH");
  app.add_flag("--check", check, "compile and plan, move nothing; print each motion command");
  app.add_flag("--disasm", disasm, "print the bytecode listing and run nothing");
  app.add_flag("--describe-robot", describe, "print the loaded robot as JSON");
  std::vector<std::string> input_specs;
  bool loopback = false, realtime = false;
  double time_scale = 1.0;
  app.add_flag("--realtime", realtime, "run the clock and trajectory task on a thread in real time (default: virtual time)");
  auto* realtime_flag = app.get_option("--realtime");
  app.add_option("--time-scale", time_scale, "with --realtime: run the clock this many times faster than the wall clock")
      ->check(CLI::Range(0.01, 1000.0))
      ->needs(realtime_flag);
  app.add_option("--input", input_specs, "emulated input event N=on@T or N=off@T (seconds from start); repeatable")
      ->allow_extra_args(false);
  app.add_flag("--loopback", loopback, "emulated outputs drive the inputs of the same number");
  app.add_option("--driver", driver_name,
                 "emulator (PID servo emulation, default), ideal (follows exactly) or net:HOST:PORT (a servo "
                 "board over UDP, docs/driver-protocol.md)");
  app.add_option("SCRIPT", script, "program to run; without it, an interactive session");
  if (auto code = ups::apps::parse_or_exit(app, argc, argv)) return *code;

  std::vector<InputEvent> inputs;
  for (const auto& spec : input_specs) {
    InputEvent ev;
    if (!parse_input_event(spec, ev)) {
      std::cerr << "upsrun: error: --input " << spec << ": expected N=on@SECONDS or N=off@SECONDS\n";
      return kUsage;
    }
    inputs.push_back(ev);
  }

  std::unique_ptr<Robot> robot;
  try {
    robot = robot_file.empty() ? ups::kin::default_robot() : ups::kin::load_robot_file(robot_file);
  } catch (const ups::kin::DescriptionError& e) {
    std::cerr << "upsrun: error: " << e.what() << "\n";
    std::string w = e.what();
    return w.find("cannot open") != std::string::npos ? kIo : kCompile;
  }
  if (describe) {
    describe_robot(*robot, std::cout);
    if (script.empty()) return kOk;
  }

  std::unique_ptr<ups::rt::Driver> driver;
  ups::rt::Controller::Options ctl_opt;
  ctl_opt.realtime = realtime;
  ctl_opt.time_scale = time_scale;
  if (int rc = make_driver(driver_name, *robot, inputs, loopback, ctl_opt, driver); rc != kOk) return rc;
  if (script.empty()) {
    std::unique_ptr<ups::rt::Controller> owner = std::make_unique<ups::rt::Controller>(*robot, *driver, ctl_opt);
    ControllerMachine cm(*owner);
    return ups::lang::run_repl(*robot, cm, std::cin, std::cout, std::cerr, isatty(0) != 0);
  }
  {
    std::error_code ec;
    std::ifstream probe;
    if (std::filesystem::is_regular_file(script, ec)) probe.open(script);
    if (!probe.is_open() || !probe) {
      std::cerr << "upsrun: error: cannot open '" << script << "'"
                << (std::filesystem::exists(script, ec) ? " (not a program file)" : "") << "\n";
      return kIo;
    }
  }
  // The servo-board protocol carries 32 inputs and 32 outputs (docs/driver-protocol.md): the
  // language refuses I/O numbers beyond them (compile time for literals, run time otherwise).
  ups::lang::CompileOptions compile_opt;
  compile_opt.io_count = driver_name.rfind("net:", 0) == 0 ? 32 : 0;
  ups::lang::CompileResult compiled = ups::lang::compile_file(script, *robot, compile_opt);
  if (!compiled.program) {
    for (const auto& d : compiled.errors) print_diag(d);
    return kCompile;
  }
  if (disasm) {
    ups::lang::disassemble(*compiled.program, std::cout);
    return kOk;
  }

  // Planning pass: the whole program runs against the planner in virtual time, so that a
  // target beyond a limit (or any runtime error) is found before the arm moves at all.
  std::unique_ptr<ups::rt::Controller> ctl;
  {
    ups::rt::IdealDriver dry(robot->num_actuators());
    configure_io(dry, inputs, loopback);
    // A board's inputs cannot be known in advance: the planning pass assumes each awaited
    // input comes (the real run waits for it).
    ups::rt::Controller::Options dry_opt;
    dry_opt.assume_inputs = driver_name.rfind("net:", 0) == 0;
    ctl = std::make_unique<ups::rt::Controller>(*robot, dry, dry_opt);
    ControllerMachine cm(*ctl);
    std::ostringstream discard;
    if (check) {   // --check: show each motion command as it is planned
      ups::lang::TraceMachine traced(*robot, &cm, std::cout);
      if (int rc = run_program(*robot, *compiled.program, *ctl, traced, std::cout, false, compile_opt.io_count); rc != kOk) return rc;
    } else {
      if (int rc = run_program(*robot, *compiled.program, *ctl, cm, discard, false, compile_opt.io_count); rc != kOk) return rc;
    }
  }
  if (!check) {
    // The real run, on the driver.
    std::ofstream trace_file;
    std::unique_ptr<TraceWriter> trace;
    if (!trace_path.empty()) {
      trace_file.open(trace_path);
      if (!trace_file) {
        std::cerr << "upsrun: error: cannot write '" << trace_path << "'\n";
        return kIo;
      }
      trace = std::make_unique<TraceWriter>(trace_file, *robot);
    }
    ctl = std::make_unique<ups::rt::Controller>(*robot, *driver, ctl_opt);
    if (trace) {
      const double ts = ctl->tick_seconds();
      ctl->on_tick([&trace, ts](const ups::rt::Command& c, const ups::kin::Vec& m) { trace->row(c, m, ts); });
    }
    ControllerMachine cm(*ctl);
    // With the plan as JSON on standard output, the program's prints go to standard error
    // so the JSON stays parseable.
    std::ostream& prints = plan_json_path == "-" ? std::cerr : std::cout;
    if (int rc = run_program(*robot, *compiled.program, *ctl, cm, prints, true, compile_opt.io_count); rc != kOk) return rc;
    if (trace) {
      trace_file.flush();
      if (!trace_file) {
        std::cerr << "upsrun: error: writing '" << trace_path << "' failed\n";
        return kIo;
      }
    }
  }

  if (!plan_json_path.empty()) {
    if (plan_json_path == "-") {
      plan_json(*ctl, robot->info().timing.tick_ms, std::cout);
    } else {
      std::ofstream f(plan_json_path);
      if (!f) {
        std::cerr << "upsrun: error: cannot write '" << plan_json_path << "'\n";
        return kIo;
      }
      plan_json(*ctl, robot->info().timing.tick_ms, f);
    }
  }
  if (plan_json_path != "-") {
    segment_table(*ctl, std::cout);
    if (realtime && !check) {
      const auto st = ctl->timing();
      std::cout << "real time: " << st.clock_periods << " clock periods of " << num(1.0 / time_scale, 4)
                << " ms; largest wake-up lateness " << num(st.max_lateness_us, 3) << " us; " << st.late_periods
                << " later than a period; " << (st.realtime_priority ? "SCHED_FIFO" : "normal priority") << "\n";
    }
    if (const auto* servo = dynamic_cast<const ups::rt::ServoEmulator*>(driver.get()); servo && !check)
      servo_summary(*servo, *robot, std::cout);
  }
  return kOk;
}

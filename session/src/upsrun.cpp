// upsrun as a whole: options → robot, program, driver, outputs → one Session → exit code.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <thread>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "ups/session.hpp"

namespace ups::session {

namespace {

// The program's text: a file, or standard input for "-".
lang::CompileResult compile(const std::string& script, std::istream& in, const kin::Robot& robot,
                            const lang::CompileOptions& opt) {
  if (script == "-") {
    std::ostringstream text;
    text << in.rdbuf();
    return lang::compile_source(text.str(), "<stdin>", robot, opt);
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(script, ec)) {
    throw Failure(Exit::Io, "cannot open '" + script + "'" +
                                (std::filesystem::exists(script, ec) ? " (not a program file)" : " (no such file)"));
  }
  {
    std::ifstream probe(script);
    if (!probe) throw Failure(Exit::Io, "cannot open '" + script + "'");
  }
  return lang::compile_file(script, robot, opt);
}

// Options that only mean something with a program.
void needs_script(const Options& o) {
  const char* which = o.check ? "--check" : o.plan_json_path == "-" ? "--plan-json -"
                    : o.disasm ? "--disasm" : o.stop_after ? "--stop-after" : o.check_horizon ? "--check-horizon"
                    : !o.servo_report_path.empty() ? "--servo-report" : !o.servo_trace_path.empty() ? "--servo-trace" : nullptr;
  if (which) throw Failure(Exit::Usage, std::string(which) + " needs a program (SCRIPT, or - for standard input)");
}

// The program's prints go through this: every write reaches the real stream at once, and
// a failed one is remembered (lock-free, so the trajectory task may ask).
class CheckedBuf : public std::streambuf {
 public:
  explicit CheckedBuf(std::streambuf* to) : to_(to) {}
  bool failed() const { return failed_.load(std::memory_order_relaxed); }

 protected:
  int overflow(int c) override {
    if (c == traits_type::eof()) return 0;
    if (to_->sputc(static_cast<char>(c)) == traits_type::eof()) failed_ = true;
    return failed() ? traits_type::eof() : c;
  }
  std::streamsize xsputn(const char* p, std::streamsize n) override {
    const std::streamsize k = to_->sputn(p, n);
    if (k != n) failed_ = true;
    return k;
  }
  int sync() override {
    if (to_->pubsync() != 0) failed_ = true;
    return failed() ? -1 : 0;
  }

 private:
  std::streambuf* to_;
  std::atomic<bool> failed_{false};
};

struct Out {
  std::ostream& s;
  const char* what;
  void check() const {
    s.flush();
    if (!s) throw Failure(Exit::Io, std::string("writing ") + what + " failed");
  }
};

// A line of progress on standard error (a terminal) for a run longer than two seconds: the
// tick, the planned motion done, the segment, the motion left and the wall time left at the
// pace so far. Cleared at the end. Reads atomics only: the tick and segment the clock thread
// stores, and the planned end the program's thread stores (Session::planned_end_tick), so it
// never waits for the controller's lock.
class Progress {
 public:
  Progress(bool on, const Session& s, const std::atomic<long>& tick, const std::atomic<int>& seg, std::ostream& err)
      : s_(s), T_(s.robot().info().timing.tick_ms / 1000.0), tick_(tick), seg_(seg), err_(err) {
    if (on) thread_ = std::thread([this] { loop(); });
  }
  ~Progress() { end(); }
  void end() {
    if (!thread_.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(mu_);
      done_ = true;
    }
    cv_.notify_all();
    thread_.join();
    if (shown_) err_ << "\r\033[K" << std::flush;
  }

 private:
  void loop() {
    using clock = std::chrono::steady_clock;
    // After two seconds (UPS_PROGRESS_AFTER, seconds, for tests), then twice a second.
    double after = 2.0;
    if (const char* e = std::getenv("UPS_PROGRESS_AFTER")) after = std::atof(e);
    std::unique_lock<std::mutex> lock(mu_);
    if (cv_.wait_for(lock, std::chrono::duration<double>(after), [&] { return done_; })) return;
    const long k0 = tick_.load(std::memory_order_relaxed);
    const auto w0 = clock::now();
    do {
      const long end = s_.planned_end_tick();
      const long k = tick_.load(std::memory_order_relaxed);
      const double wall = std::chrono::duration<double>(clock::now() - w0).count();
      const double pace = wall > 0 ? (k - k0) / wall : 0;   // ticks per wall second
      char line[200];
      const long left = std::max(0L, end - k);
      int n = std::snprintf(line, sizeof line, "\r\033[K  tick %ld of %ld planned (%.0f %%), segment %d, %.1f s of motion left", k,
                            end, end > 0 ? 100.0 * k / end : 0.0, seg_.load(std::memory_order_relaxed), left * T_);
      if (pace > 0 && n > 0 && n < static_cast<int>(sizeof line))
        std::snprintf(line + n, sizeof line - n, ", about %.0f s to go", left / pace);
      err_ << line << std::flush;
      shown_ = true;
    } while (!cv_.wait_for(lock, std::chrono::milliseconds(500), [&] { return done_; }));
  }
  const Session& s_;
  double T_;
  const std::atomic<long>& tick_;
  const std::atomic<int>& seg_;
  std::ostream& err_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false, shown_ = false;
  std::thread thread_;
};

}  // namespace

int upsrun(const Options& o, Streams io) {
  try {
    if (o.script.empty()) needs_script(o);
    if (o.check_horizon && !o.check) throw Failure(Exit::Usage, "--check-horizon needs --check");
    if (o.check_horizon && !(*o.check_horizon > 0 && *o.check_horizon <= 1e7))
      throw Failure(Exit::Usage, "--check-horizon: expected a number of seconds in (0, 1e7]");
    if (o.stop_after && !(*o.stop_after >= 0 && *o.stop_after <= 1e9))
      throw Failure(Exit::Usage, "--stop-after: expected a number of seconds in [0, 1e9]");
    if (!(o.time_scale > 0 && o.time_scale <= 1000)) throw Failure(Exit::Usage, "--time-scale: expected a number in (0, 1000]");
    if (o.realtime && o.check) throw Failure(Exit::Usage, "--check moves nothing: it cannot run in --realtime");
    // An option the mode would ignore is a usage error, never silently dropped.
    if (o.check && !o.trace_path.empty()) throw Failure(Exit::Usage, "--check moves nothing: it has no trace (--trace)");
    if (o.disasm && !o.trace_path.empty()) throw Failure(Exit::Usage, "--disasm runs nothing: it has no trace (--trace)");
    if (o.describe && !o.script.empty())
      throw Failure(Exit::Usage, "--describe-robot prints the robot and runs nothing: give it no program");
    // A board runs on the clock: its set points go out one trajectory period apart, never
    // faster, so a run on one is a real-time run (--check moves nothing and sends nothing).
    if (o.driver.rfind("net:", 0) == 0 && !o.realtime && !o.check)
      throw Failure(Exit::Usage, "--driver " + o.driver +
                                     " runs the arm on the clock: add --realtime (and the board's --time-scale, if any, "
                                     "as --time-scale)");

    const auto ff_mode = rt::parse_feedforward_mode(o.feedforward);
    if (!ff_mode) throw Failure(Exit::Usage, "--feedforward " + o.feedforward + ": expected off, paper or full");
    const bool servo_outputs = !o.servo_report_path.empty() || !o.servo_trace_path.empty();
    if (servo_outputs && o.driver != "emulator")
      throw Failure(Exit::Usage, std::string(o.servo_report_path.empty() ? "--servo-trace" : "--servo-report") +
                                     " reports the servo emulator: it needs --driver emulator");
    if (!o.servo_trace_path.empty() && o.realtime)
      throw Failure(Exit::Usage, "--servo-trace writes every servo sample: it runs in virtual time, not with --realtime");
    DriverOptions dopt;
    dopt.feedforward = *ff_mode;
    dopt.package_lb = o.package;
    dopt.time_scale = o.time_scale;
    std::unique_ptr<kin::Robot> robot = load_robot(o.robot_file);
    if (o.describe) {
      describe_robot(*robot, io.out);
      Out{io.out, "standard output"}.check();
      if (o.script.empty()) return code(Exit::Ok);
    }
    std::vector<InputEvent> inputs;
    for (const auto& spec : o.inputs) inputs.push_back(parse_input_event(spec));

    if (o.script.empty()) {   // the interactive session
      Drivers drivers = make_drivers(o.driver, *robot, inputs, o.loopback, dopt);
      // On a terminal a typed motion takes the time it takes; a pipe runs in virtual time.
      const bool realtime = o.realtime || (io.interactive && !o.virtual_time);
      std::ofstream json_file;
      if (!o.plan_json_path.empty()) {
        json_file.open(o.plan_json_path, std::ios::binary | std::ios::trunc);
        if (!json_file) throw Failure(Exit::Io, "cannot write the plan '" + o.plan_json_path + "'");
      }
      std::unique_ptr<TraceWriter> trace;
      if (!o.trace_path.empty()) trace = std::make_unique<TraceWriter>(*robot, o.trace_path, realtime,
                                                                     TraceWriter::ring_rows(*robot, o.time_scale));
      SignalGuard guard;
      Session::Config cfg;
      cfg.realtime = realtime;
      cfg.time_scale = o.time_scale;
      cfg.signal = &SignalGuard::signal();
      if (!realtime) cfg.max_steps = Options::kMaxIdleSteps;
      cfg.max_memory = o.memory_limit_mib * 1024 * 1024;
      Session s(*robot, drivers, cfg, io.out);
      if (trace) {
        s.on_tick([&trace](const rt::Command& c, const kin::Vec& m) { trace->row(c, m); });
        s.check_outputs([&]() -> std::string {
          return trace->failed() ? "writing the trace '" + trace->path() + "' failed" : std::string();
        });
      }
      Session::ReplOptions ro;
      ro.interactive = io.interactive;
      if (io.interactive) {
        const char* driver = o.driver.c_str();
        std::ostringstream b;
        b << "ups " << UPS_SESSION_VERSION << " — " << robot->info().name << " ("
          << (o.robot_file.empty() ? "built-in" : o.robot_file) << "), driver " << driver << ", "
          << (realtime ? "real time" : "virtual time (a typed motion ends at once)");
        if (realtime && o.time_scale != 1) b << " x" << o.time_scale;
        if (realtime) b << " (a typed motion takes its time; --virtual-time ends it at once)";
        b << "\n:help for help, :quit or Ctrl-D to leave\n";
        ro.banner = b.str();
        if (const char* h = std::getenv("UPS_HISTORY")) ro.history = h;
        else if (const char* home = std::getenv("HOME")) ro.history = std::string(home) + "/.ups_history";
      }
      int rc = s.repl(io.in, io.out, io.err, ro);
      if (trace && !trace->close() && rc == 0) {
        io.err << "upsrun: error: writing the trace '" << o.trace_path << "' failed\n";
        rc = code(Exit::Io);
      }
      if (!o.plan_json_path.empty()) {
        plan_json(*robot, s.controller().report(), json_file);
        json_file.close();
        if (!json_file) throw Failure(Exit::Io, "writing the plan '" + o.plan_json_path + "' failed");
      }
      return rc;
    }

    // Every driver carries 32 inputs and 32 outputs (the servo-board protocol's; the emulated
    // I/O is the same): a literal I/O number beyond them is a compile error.
    lang::CompileOptions copt;
    copt.io_count = 32;
    lang::CompileResult compiled = compile(o.script, io.in, *robot, copt);
    if (!compiled.program) {
      for (const auto& d : compiled.errors) io.err << lang::format(d);
      io.err << lang::format_more_errors(compiled);
      return code(Exit::Data);
    }
    if (o.disasm) {
      lang::disassemble(*compiled.program, io.out);
      Out{io.out, "standard output"}.check();
      return code(Exit::Ok);
    }

    // Check mode moves nothing: an ideal driver with the same emulated inputs stands in for
    // the real one; a board's inputs cannot be known, so each awaited one is assumed to come.
    const bool board = o.driver.rfind("net:", 0) == 0;
    if (o.check) dopt.package_lb = 0;
    Drivers real = make_drivers(o.check ? "ideal" : o.driver, *robot, inputs, o.loopback, dopt);
    if (o.check && board) real.external_inputs = true;

    // Outputs are opened before anything moves.
    const bool json_stdout = o.plan_json_path == "-";
    std::ofstream json_file;
    if (!o.plan_json_path.empty() && !json_stdout) {
      json_file.open(o.plan_json_path, std::ios::binary | std::ios::trunc);
      if (!json_file) throw Failure(Exit::Io, "cannot write the plan '" + o.plan_json_path + "'");
    }
    std::unique_ptr<TraceWriter> trace;
    if (!o.trace_path.empty())
      trace = std::make_unique<TraceWriter>(*robot, o.trace_path, o.realtime, TraceWriter::ring_rows(*robot, o.time_scale));
    std::ofstream servo_report_file;
    if (!o.servo_report_path.empty() && !o.check) {
      servo_report_file.open(o.servo_report_path, std::ios::binary | std::ios::trunc);
      if (!servo_report_file) throw Failure(Exit::Io, "cannot write the servo report '" + o.servo_report_path + "'");
    }
    std::unique_ptr<ServoTraceWriter> servo_trace;
    if (!o.servo_trace_path.empty() && !o.check && real.emulator) {
      servo_trace = std::make_unique<ServoTraceWriter>(*robot, o.servo_trace_path, real.emulator);
      real.emulator->on_sample([w = servo_trace.get()](double t, const kin::Vec& c, const kin::Vec& m, const kin::Vec& u) {
        w->row(t, c, m, u);
      });
    }

    // With the plan as JSON on standard output, the program's prints go to standard error.
    CheckedBuf checked((json_stdout ? io.err : io.out).rdbuf());
    std::ostream prints(&checked);
    prints.setf(std::ios::unitbuf);   // prints appear as they happen, in order with the motion
    SignalGuard guard;
    Session::Config cfg;
    cfg.realtime = o.realtime;
    cfg.time_scale = o.time_scale;
    cfg.stop_after = o.stop_after;
    cfg.check = o.check;
    cfg.signal = &SignalGuard::signal();
    if (!o.realtime) cfg.max_steps = Options::kMaxIdleSteps;
    cfg.max_memory = o.memory_limit_mib * 1024 * 1024;
    if (o.check) {
      cfg.horizon = o.check_horizon.value_or(3600.0);
      cfg.trace_commands = &io.out;
    }
    Session session(*robot, real, cfg, prints);
    std::atomic<long> tick_now{0};
    std::atomic<int> segment_now{0};
    session.on_tick([&](const rt::Command& c, const kin::Vec& m) {
      if (trace) trace->row(c, m);
      tick_now.store(c.tick, std::memory_order_relaxed);
      segment_now.store(c.segment, std::memory_order_relaxed);
    });
    session.check_outputs([&]() -> std::string {
      if (trace && trace->failed()) return "writing the trace '" + trace->path() + "' failed";
      if (servo_trace && servo_trace->failed()) return "writing the servo trace '" + servo_trace->path() + "' failed";
      if (checked.failed()) return "writing the program's output failed";
      return {};
    });
    // The clock thread's check: two lock-free flags.
    session.outputs_failed([&] { return (trace && trace->failed()) || checked.failed(); });
    Progress progress(o.progress && !o.check, session, tick_now, segment_now, io.err);
    Outcome out = session.run(*compiled.program);
    progress.end();
    if (trace && !trace->close() && (out.exit == Exit::Ok || out.exit == Exit::Incomplete)) {
      out.exit = Exit::Io;
      out.notes.push_back({Note::Kind::Error, "", "writing the trace '" + o.trace_path + "' failed"});
    }
    if (servo_trace && !servo_trace->close() && out.exit == Exit::Ok) {
      out.exit = Exit::Io;
      out.message += "upsrun: error: writing the servo trace '" + o.servo_trace_path + "' failed\n";
    }
    if (servo_report_file.is_open() && real.emulator) {
      // Written however the run ended: a trip or a fault is what it reports.
      std::vector<std::string> faults;
      if (auto f = real.emulator->fault()) faults.push_back(f->what());
      if (out.stop && out.stop->fault && (faults.empty() || faults.front() != out.stop->fault->what()))
        faults.push_back(out.stop->fault->what());
      servo_report(*real.emulator, *robot, o.feedforward, faults, servo_report_file);
      servo_report_file.close();
      if (!servo_report_file && out.exit == Exit::Ok) {
        out.exit = Exit::Io;
        out.message += "upsrun: error: writing the servo report '" + o.servo_report_path + "' failed\n";
      }
    }
    prints.flush();
    if (checked.failed() && (out.exit == Exit::Ok || out.exit == Exit::Incomplete)) {
      out.exit = Exit::Io;
      out.notes.push_back({Note::Kind::Error, "", "writing the program's output failed"});
    }
    io.err << format(out.notes, "upsrun");
    io.err.flush();
    if (out.exit != Exit::Ok && out.exit != Exit::Incomplete) return code(out.exit);

    const RunSummary ran = summary(session.controller());
    if (!o.plan_json_path.empty()) {
      std::ostream& js = json_stdout ? io.out : json_file;
      plan_json(*robot, ran, js);
      Out{js, json_stdout ? "standard output" : "the plan"}.check();
      if (!json_stdout) {
        json_file.close();
        if (!json_file) throw Failure(Exit::Io, "writing the plan '" + o.plan_json_path + "' failed");
      }
    }
    if (o.realtime) {
      // A continuous path the program asked for but the clock could not wait for: said, as
      // KRL says "approximation not possible", with the line of the first segment it hit.
      const auto st = session.controller().timing();
      if (st.missed_blends > 0) {
        const plan::SourceLoc& l = st.first_missed_blend;
        io.err << l.file_name() << ":" << l.line << ":" << l.column
               << ": warning: not blended with the motion before: it was planned after its blend's start (the planning "
                  "task fell behind the clock), so the arm came to rest between them";
        if (st.missed_blends > 1) io.err << "; " << st.missed_blends << " such segments in all";
        io.err << "\n";
      }
    }
    if (!json_stdout) {
      segment_table(*robot, ran, io.out);
      if (o.realtime) {
        const auto st = session.controller().timing();
        std::ostringstream line;
        line << "real time: " << st.clock_periods << " clock periods of " << 1.0 / o.time_scale
             << " ms; largest wake-up lateness " << st.max_lateness_us << " us; " << st.late_periods
             << " later than a period; " << (st.realtime_priority ? "SCHED_FIFO" : "normal priority") << "\n";
        io.out << line.str();
      }
      if (real.emulator) servo_summary(*real.emulator, *robot, io.out);
      Out{io.out, "standard output"}.check();
    }
    return code(out.exit);
  } catch (const Failure& f) {
    io.err << "upsrun: error: " << f.what() << "\n";
    return code(f.exit);
  } catch (const std::exception& e) {
    io.err << "upsrun: internal error: " << e.what() << "\n";
    return code(Exit::Software);
  }
}

}  // namespace ups::session

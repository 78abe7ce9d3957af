// upsrun — run a robot program on the UPSarm (or another robot description), serve the cell
// view, or plot a run. Options and one call: a run is ups::session::upsrun (session/), the
// cell view ups::view::serve and the plot ups::view::plot (view/).
#include <CLI/CLI.hpp>

#include <iostream>
#include <regex>
#include <unistd.h>

#include "../cli_exit.hpp"
#include "ups/session.hpp"
#include "ups/view.hpp"

namespace {
const char* kSynopsis =
    "Usage: upsrun [--robot FILE] [--driver emulator|ideal|net:HOST:PORT] [--input N=on|off@T]...\n"
    "              [--loopback] [--realtime [--time-scale X]] [--stop-after SECONDS] [--trace PATH]\n"
    "              [--plan-json PATH|-] [--check [--check-horizon SECONDS]] [--memory-limit MIB] [--disasm]\n"
    "              [--feedforward off|paper|full] [--package LB] [--servo-report PATH] [--servo-trace PATH]\n"
    "              [--describe-robot] [--no-progress] [SCRIPT | -]\n"
    "       upsrun [--robot FILE] [--driver ...] [--input N=on|off@T]... [--virtual-time] [--trace PATH]\n"
    "              [--plan-json PATH]                         (no SCRIPT: the interactive session)\n"
    "       upsrun --serve [HOST:]PORT [--robot FILE] [--driver ...] [--input N=on|off@T]... [--loopback]\n"
    "              [--time-scale X] [--positions FILE] [SCRIPT]   (the cell view in a browser)\n"
    "       upsrun --plot FILE.svg|FILE.png [--robot FILE] [--driver ...] [--input ...]... SCRIPT\n"
    "       upsrun --version | --help\n";

class Formatter : public CLI::Formatter {
 public:
  std::string make_usage(const CLI::App*, std::string) const override { return kSynopsis; }
};

// `--input 3=on@1 4=on@2 cell.ups`: an event without its --input would become the SCRIPT.
bool looks_like_input(const std::string& a) { return std::regex_match(a, std::regex("[0-9]+=(on|off)@.*")); }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"upsrun: run a robot program (Cheng's UPSarm language) on the built-in servo emulator, a servo\n"
               "board, or in the cell view; exit codes 0, 64 usage, 65 program or robot, 70 runtime error or\n"
               "fault, 74 I/O, 130 SIGINT, 143 SIGTERM (man upsrun)"};
  app.formatter(std::make_shared<Formatter>());
  app.set_version_flag("--version", std::string("upsrun (ups) ") + UPS_VERSION);
  ups::session::Options o;
  app.add_option("--robot", o.robot_file, "robot description (TOML); default: the built-in UPSarm");
  app.add_option("--driver", o.driver,
                 "emulator (PID servo emulation, default), ideal (follows exactly) or net:HOST:PORT (a servo "
                 "board over UDP, docs/driver-protocol.md)");
  app.add_option("--input", o.inputs,
                 "emulated input event N=on@T or N=off@T (seconds from the start); one event per --input, "
                 "repeat it for more: --input 3=on@1 --input 4=on@2")
      ->allow_extra_args(false)
      ->type_name("N=on|off@T");
  app.add_flag("--loopback", o.loopback, "emulated outputs drive the inputs of the same number");
  auto* realtime = app.add_flag("--realtime", o.realtime,
                                "run the clock and trajectory task on a thread in real time (default: virtual time)");
  std::string serve, plot, page_dir, positions;
  auto* serve_opt = app.add_option("--serve", serve,
                                   "serve the cell view on [HOST:]PORT (127.0.0.1 unless HOST is given; PORT 0 "
                                   "picks one) in real time; the URL it prints carries the token that moves the arm")
                        ->type_name("[HOST:]PORT");
  auto* scale_opt = app.add_option("--time-scale", o.time_scale,
                 "with --realtime or --serve: run the clock this many times faster than the wall clock")
      ->check(CLI::Range(0.01, 1000.0));
  app.add_option("--positions", positions, "with --serve: the file the pendant's teach writes (default: taught.ups "
                                           "beside SCRIPT)");
  app.add_option("--page-dir", page_dir, "with --serve: the page's folder (default: the one built in)")->group("");
  auto* plot_opt = app.add_option("--plot", plot, "run SCRIPT (virtual time) and draw it like the paper's Figs. 8-10 "
                                                  "into FILE.svg or FILE.png (gnuplot)")
                       ->type_name("FILE");
  double stop_after = -1;
  auto* stop = app.add_option("--stop-after", stop_after,
                              "end the run with a controlled stop after SECONDS (virtual or real), exit 0")
                   ->check(CLI::Range(0.0, 1e9));
  app.add_option("--trace", o.trace_path, "write one CSV row per trajectory tick to PATH (a run or a session)");
  app.add_option("--feedforward", o.feedforward,
                 "feedforward sent with each set point: off, paper (Cheng §5: principal inertia and gravity of "
                 "joints 1-6) or full (the rigid-body model); default full");
  app.add_option("--package", o.package, "the emulated arm carries a package of LB pounds (declared by the program or not)");
  app.add_option("--servo-report", o.servo_report_path, "write the emulated servos' following errors as JSON to PATH");
  app.add_option("--servo-trace", o.servo_trace_path, "write one CSV row per servo sample to PATH (t, qN_cmd, qN, uN; c_cmd, c, uc: the carriage)");
  app.add_option("--plan-json", o.plan_json_path, "write the planned segments as JSON to PATH (- for stdout)");
  auto* check = app.add_flag("--check", o.check, "run the program against the planner only, move nothing; print each motion");
  double horizon = -1;
  auto* horizon_opt = app.add_option("--check-horizon", horizon,
                                     "with --check: stop checking once the planned motion reaches SECONDS (default 3600)")
                          ->check(CLI::Range(1e-3, 1e7))
                          ->needs(check);
  app.add_option("--memory-limit", o.memory_limit_mib,
                 "MiB the program's values (strings, positions) may take at once; 0: no limit")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{0}, std::size_t{1} << 20));
  app.add_flag("--disasm", o.disasm, "print the bytecode listing and run nothing");
  app.add_flag("--describe-robot", o.describe, "print the loaded robot as JSON");
  app.add_flag("--virtual-time", o.virtual_time,
               "the interactive session in virtual time (a typed motion ends at once); default on a terminal: real time");
  bool no_progress = false;
  app.add_flag("--no-progress", no_progress, "no progress line on standard error (shown only on a terminal, after 2 s)");
  app.add_option("SCRIPT", o.script, "program to run (- reads it from standard input); without it, an interactive session");
  serve_opt->excludes(plot_opt);
  for (auto* x : {static_cast<CLI::Option*>(check), stop, horizon_opt, realtime}) serve_opt->excludes(x);

  // An input event standing where a SCRIPT would: say how to write it.
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (looks_like_input(a) && (i == 1 || std::string(argv[i - 1]) != "--input")) {
      std::cerr << "upsrun: error: '" << a << "' is an input event: give each one its own --input (--input " << a
                << ")\n";
      return 64;
    }
  }
  if (auto code = ups::apps::parse_or_exit(app, argc, argv)) return *code;
  // One exit-code table for every ups program.
  using E = ups::session::Exit;
  using A = ups::apps::Exit;
  static_assert(int(E::Ok) == int(A::Ok) && int(E::Incomplete) == int(A::Incomplete) && int(E::Usage) == int(A::Usage) &&
                int(E::Data) == int(A::Data) && int(E::Software) == int(A::Software) && int(E::Io) == int(A::Io) &&
                int(E::Interrupt) == int(A::Interrupt) && int(E::Terminate) == int(A::Terminate));
  if (scale_opt->count() && !realtime->count() && !serve_opt->count()) {
    std::cerr << "upsrun: error: --time-scale needs --realtime or --serve\n";
    return int(E::Usage);
  }
  if (stop->count()) o.stop_after = stop_after;
  if (horizon_opt->count()) o.check_horizon = horizon;
  o.progress = !no_progress && isatty(2);
  if (serve_opt->count()) {
    ups::view::ServeOptions so;
    so.listen = serve;
    so.run = o;
    so.page_dir = page_dir;
    so.positions = positions;
    return ups::view::serve(so, {std::cin, std::cout, std::cerr, false});
  }
  if (plot_opt->count()) return ups::view::plot(plot, o, {std::cin, std::cout, std::cerr, false});
  return ups::session::upsrun(o, {std::cin, std::cout, std::cerr, isatty(0) != 0});
}

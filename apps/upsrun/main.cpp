// upsrun — run a robot program on the UPSarm (or another robot description).
//
//   upsrun [--robot FILE] [--driver emulator|ideal|net:HOST:PORT] [--input N=on@T ...]
//          [--loopback] [--realtime [--time-scale X]] [--stop-after SECONDS]
//          [--trace PATH] [--plan-json PATH|-] [--check [--check-horizon SECONDS]]
//          [--memory-limit MIB] [--disasm] [--describe-robot] [SCRIPT | -]
//
// Options and one call: everything a run does is ups::session::upsrun (session/).
#include <CLI/CLI.hpp>

#include <iostream>
#include <unistd.h>

#include "../cli_exit.hpp"
#include "ups/session.hpp"

int main(int argc, char** argv) {
  CLI::App app{"upsrun: run a robot program (Cheng's UPSarm language) on the built-in emulator"};
  ups::session::Options o;
  app.add_option("--robot", o.robot_file, "robot description (TOML); default: the built-in UPSarm");
  app.add_option("--driver", o.driver,
                 "emulator (PID servo emulation, default), ideal (follows exactly) or net:HOST:PORT (a servo "
                 "board over UDP, docs/driver-protocol.md)");
  app.add_option("--input", o.inputs, "emulated input event N=on@T or N=off@T (seconds from start); repeatable")
      ->allow_extra_args(false);
  app.add_flag("--loopback", o.loopback, "emulated outputs drive the inputs of the same number");
  auto* realtime = app.add_flag("--realtime", o.realtime,
                                "run the clock and trajectory task on a thread in real time (default: virtual time)");
  app.add_option("--time-scale", o.time_scale, "with --realtime: run the clock this many times faster than the wall clock")
      ->check(CLI::Range(0.01, 1000.0))
      ->needs(realtime);
  double stop_after = -1;
  auto* stop = app.add_option("--stop-after", stop_after,
                              "end the run with a controlled stop after SECONDS (virtual or real), exit 0")
                   ->check(CLI::Range(0.0, 1e9));
  app.add_option("--trace", o.trace_path, "write one CSV row per trajectory tick to PATH");
  app.add_option("--feedforward", o.feedforward,
                 "feedforward sent with each set point: off, paper (Cheng §5: principal inertia and gravity of "
                 "joints 1-6) or full (the rigid-body model); default full");
  app.add_option("--package", o.package, "the emulated arm carries a package of LB pounds (declared by the program or not)");
  app.add_option("--servo-report", o.servo_report_path, "write the emulated servos' following errors as JSON to PATH");
  app.add_option("--servo-trace", o.servo_trace_path, "write one CSV row per servo sample to PATH (t, qN_cmd, qN, uN)");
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
  app.add_option("SCRIPT", o.script, "program to run (- reads it from standard input); without it, an interactive session");
  if (auto code = ups::apps::parse_or_exit(app, argc, argv)) return *code;
  // One exit-code table for every ups program.
  using E = ups::session::Exit;
  using A = ups::apps::Exit;
  static_assert(int(E::Ok) == int(A::Ok) && int(E::Incomplete) == int(A::Incomplete) && int(E::Usage) == int(A::Usage) &&
                int(E::Data) == int(A::Data) && int(E::Software) == int(A::Software) && int(E::Io) == int(A::Io) &&
                int(E::Interrupt) == int(A::Interrupt) && int(E::Terminate) == int(A::Terminate));
  if (stop->count()) o.stop_after = stop_after;
  if (horizon_opt->count()) o.check_horizon = horizon;
  return ups::session::upsrun(o, {std::cin, std::cout, std::cerr, isatty(0) != 0});
}

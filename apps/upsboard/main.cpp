// upsboard — an emulated servo board on loopback UDP, for `upsrun --driver net:127.0.0.1:PORT`.
//
//   upsboard [--robot FILE] [--package LB] [--servo-report PATH] [--port N] [--idle SECONDS]
//            [--takeover SECONDS] [--loopback] [--time-scale X] [--watchdog PERIODS]
//
// Serves the servo-board protocol (docs/driver-protocol.md, version 4) with the cycle-accurate
// servo emulator behind it: the robot's own rigid-body plant when its description has
// [dynamics] (the shipped UPSarm's does), carrying --package LB that no controller is told
// of, else the decoupled fallback — the same plant and code as upsrun's --driver emulator.
// --servo-report PATH writes, when it stops, how closely its servos followed (upsrun
// --servo-report's format). It prints the port it listens on, then answers until it has been
// idle for --idle seconds (default 10; 0 = forever) or is interrupted. Its trajectory period
// is T_t / --time-scale of wall time (the controller's --time-scale must be the same); it
// refuses set points that break an axis's limits (the carriage's too, and the carriage moving
// while the arm moves) or come faster than that period, and brings the axes to rest itself
// when they do or when no valid request has come for --watchdog periods (default 3).
// Sessions opened or taken over, refused starts and set points, peers of another protocol
// version, lost links and servo trips are told on standard error as they happen; at the end
// (also when interrupted), what it did with every datagram.
#include <CLI/CLI.hpp>

#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "../cli_exit.hpp"
#include "ups/kinematics.hpp"
#include "ups/drivers.hpp"

namespace {
ups::rt::ServoBoard* g_board = nullptr;   // for the signal handler: stop() stores an atomic flag
extern "C" void on_signal(int) {
  if (g_board) g_board->stop();
}

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      o += buf;
    } else {
      o += c;
    }
  }
  return o + "\"";
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);   // shortest form that reads back exactly
  return std::string(buf, r.ptr);
}

/// upsrun --servo-report's format, from the board's servos: per axis the largest and RMS
/// following error (the axis's unit and counts) and the time saturated, over every servo
/// sample the board ran.
void servo_report(const ups::rt::ServoEmulator& servo, const ups::kin::RobotInfo& info, double package_lb,
                  std::ostream& out) {
  const ups::rt::ServoStats st = servo.stats();
  out << "{\n  \"servo_hz\": " << json_number(1000.0 / info.timing.servo_ms) << ",\n  \"source\": \"upsboard\",\n"
      << "  \"package_lb\": " << json_number(package_lb) << ",\n  \"samples\": " << st.samples << ",\n  \"axes\": [";
  for (std::size_t i = 0; i < info.actuators.size(); ++i) {
    const auto& a = info.actuators[i];
    const int k = static_cast<int>(i);
    const double rms = st.samples > 0 ? std::sqrt(st.sum_sq_error[k] / static_cast<double>(st.samples)) : 0.0;
    out << (i ? ",\n" : "\n") << "    {\"name\": " << json_string(a.name) << ", \"unit\": \"" << ups::kin::unit_name(a.unit)
        << "\", \"max_following_error\": " << json_number(ups::kin::to_external(a.unit, st.max_error[k]))
        << ", \"rms_following_error\": " << json_number(ups::kin::to_external(a.unit, rms))
        << ", \"max_following_error_counts\": " << json_number(st.max_error_counts[k])
        << ", \"saturated_ms\": " << json_number(st.saturated[k] * info.timing.servo_ms) << "}";
  }
  if (info.carriage) {   // the moving carriage (Eq. 23's b_z), version 4's axis n + 1: in inches
    const double rms = st.samples > 0 ? std::sqrt(st.carriage_sum_sq_error / static_cast<double>(st.samples)) : 0.0;
    out << ",\n    {\"name\": \"carriage\", \"unit\": \"in\", \"max_following_error\": " << json_number(st.carriage_max_error)
        << ", \"rms_following_error\": " << json_number(rms)
        << ", \"max_following_error_counts\": " << json_number(st.carriage_max_error_counts)
        << ", \"saturated_ms\": " << json_number(static_cast<double>(st.carriage_saturated) * info.timing.servo_ms) << "}";
  }
  out << "\n  ],\n  \"faults\": [";
  if (auto f = servo.fault()) out << json_string(f->what());
  out << "]\n}\n";
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"upsboard: an emulated servo board (PID with feedforward at 1 kHz) on 127.0.0.1"};
  app.set_version_flag("--version", std::string("upsboard (ups) ") + UPS_VERSION);
  std::string robot_file;
  int port = 0;
  double idle = 10;
  double takeover = ups::rt::ServoBoard::kTakeoverSeconds;
  bool loopback = false;
  double time_scale = 1;
  int watchdog = ups::rt::ServoBoard::kWatchdogPeriods;
  double package = 0;
  std::string report_path;
  app.add_option("--robot", robot_file, "robot description (TOML); default: the built-in UPSarm");
  app.add_option("--package", package,
                 "the emulated plant carries a package of LB at the TCP that the controller is not told of")
      ->check(CLI::Range(0.0, 1e4));
  app.add_option("--servo-report", report_path,
                 "when it stops, write how closely the servos followed (JSON, upsrun --servo-report's format)");
  app.add_option("--port", port, "UDP port on 127.0.0.1 (0: any free one)")->check(CLI::Range(0, 65535));
  app.add_option("--idle", idle, "stop after this many seconds without a request (0: never)")->check(CLI::Range(0.0, 1e6));
  app.add_option("--takeover", takeover,
                 "a new controller may take the board over after the session has had no request for this long")
      ->check(CLI::Range(0.0, 1e6));
  app.add_flag("--loopback", loopback, "each digital output drives the input of the same number");
  app.add_option("--time-scale", time_scale,
                 "the board's clock runs X times faster than the wall clock (the controller's --time-scale)")
      ->check(CLI::Range(0.001, 1000.0));
  app.add_option("--watchdog", watchdog,
                 "trajectory periods without a valid request after which the board brings the axes to rest")
      ->check(CLI::Range(1, 1000));
  if (auto code = ups::apps::parse_or_exit(app, argc, argv)) return *code;
  try {
    auto robot = robot_file.empty() ? ups::kin::default_robot() : ups::kin::load_robot_file(robot_file);
    ups::rt::ServoBoard::Options bopt;
    bopt.port = port;
    bopt.takeover_seconds = takeover;
    bopt.time_scale = time_scale;
    bopt.watchdog_periods = watchdog;
    bopt.package_lb = package;
    std::ofstream report;
    if (!report_path.empty()) {   // opened before anything is served: a path that cannot be written is an error now
      report.open(report_path, std::ios::binary | std::ios::trunc);
      if (!report) {
        std::cerr << "upsboard: error: cannot write the servo report '" << report_path << "'\n";
        return static_cast<int>(ups::apps::Exit::Io);
      }
    }
    ups::rt::ServoBoard board(*robot, bopt);
    board.servo().io().set_loopback(loopback);
    board.on_event([](const std::string& line) { std::cerr << "upsboard: " << line << std::endl; });
    std::cout << "upsboard: " << robot->info().name << " on 127.0.0.1:" << board.port() << std::endl;
    std::cerr << "upsboard: the servos run the " << (robot->info().dynamics ? "rigid-body plant" : "decoupled fallback plant");
    if (package > 0) std::cerr << " carrying an undeclared package of " << package << " lb";
    std::cerr << std::endl;
    // Interrupted or terminated: stop serving, and still give the report.
    g_board = &board;
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    board.serve(idle);
    g_board = nullptr;
    const auto st = board.stats();
    std::cout << "upsboard: " << board.requests() << " requests answered" << std::endl;
    std::cout << "upsboard: " << st.sessions << " sessions (" << st.ended << " ended by their controller); " << st.retransmitted << " retransmissions answered again; "
              << st.refused << " starts refused; dropped: " << st.out_of_session << " out of session, "
              << st.out_of_order << " out of sequence, " << st.malformed << " malformed, " << st.corrupt
              << " corrupt (CRC-32C), " << st.other_version << " of another protocol version" << std::endl;
    std::cout << "upsboard: " << st.set_points_refused << " set points refused; " << st.watchdog_stops
              << " lost links; " << st.own_cycles << " cycles of the board's own stops" << std::endl;
    if (report.is_open()) {
      servo_report(board.servo(), robot->info(), package, report);
      report.close();
      if (!report) {
        std::cerr << "upsboard: error: writing the servo report '" << report_path << "' failed\n";
        return static_cast<int>(ups::apps::Exit::Io);
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "upsboard: error: " << e.what() << "\n";
    return ups::apps::exit_code(e);   // by the error's type: a socket 74, a bad description 65
  }
  return static_cast<int>(ups::apps::Exit::Ok);
}

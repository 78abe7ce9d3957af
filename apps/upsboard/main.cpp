// upsboard — an emulated servo board on loopback UDP, for `upsrun --driver net:127.0.0.1:PORT`.
//
//   upsboard [--robot FILE] [--port N] [--idle SECONDS] [--takeover SECONDS] [--loopback]
//            [--time-scale X] [--watchdog PERIODS]
//
// Serves the servo-board protocol (docs/driver-protocol.md, version 3) with the cycle-accurate
// servo emulator behind it. It prints the port it listens on, then answers until it has been
// idle for --idle seconds (default 10; 0 = forever) or is interrupted. Its trajectory period
// is T_t / --time-scale of wall time (the controller's --time-scale must be the same); it
// refuses set points that break an axis's limits or come faster than that period, and brings
// the axes to rest itself when they do or when no valid request has come for --watchdog
// periods (default 3). Sessions opened or taken over, refused starts and set points, peers of
// another protocol version, lost links and servo trips are told on standard error as they
// happen; at the end (also when interrupted), what it did with every datagram.
#include <CLI/CLI.hpp>

#include <csignal>
#include <iostream>

#include "../cli_exit.hpp"
#include "ups/kinematics.hpp"
#include "ups/drivers.hpp"

namespace {
ups::rt::ServoBoard* g_board = nullptr;   // for the signal handler: stop() stores an atomic flag
extern "C" void on_signal(int) {
  if (g_board) g_board->stop();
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
  app.add_option("--robot", robot_file, "robot description (TOML); default: the built-in UPSarm");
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
    ups::rt::ServoBoard board(robot->info(), bopt);
    board.servo().io().set_loopback(loopback);
    board.on_event([](const std::string& line) { std::cerr << "upsboard: " << line << std::endl; });
    std::cout << "upsboard: " << robot->info().name << " on 127.0.0.1:" << board.port() << std::endl;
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
  } catch (const std::exception& e) {
    std::cerr << "upsboard: error: " << e.what() << "\n";
    return ups::apps::exit_code(e);   // by the error's type: a socket 74, a bad description 65
  }
  return static_cast<int>(ups::apps::Exit::Ok);
}

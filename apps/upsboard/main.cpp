// upsboard — an emulated servo board on loopback UDP, for `upsrun --driver net:127.0.0.1:PORT`.
//
//   upsboard [--robot FILE] [--port N] [--idle SECONDS] [--loopback]
//
// Serves the servo-board protocol (docs/driver-protocol.md) with the cycle-accurate servo
// emulator behind it. It prints the port it listens on, then answers until it has been idle
// for --idle seconds (default 10; 0 = forever) or is interrupted.
#include <CLI/CLI.hpp>

#include <iostream>

#include "../cli_exit.hpp"
#include "ups/kinematics.hpp"
#include "ups/runtime.hpp"

int main(int argc, char** argv) {
  CLI::App app{"upsboard: an emulated servo board (PID with feedforward at 1 kHz) on 127.0.0.1"};
  std::string robot_file;
  int port = 0;
  double idle = 10;
  bool loopback = false;
  app.add_option("--robot", robot_file, "robot description (TOML); default: the built-in UPSarm");
  app.add_option("--port", port, "UDP port on 127.0.0.1 (0: any free one)")->check(CLI::Range(0, 65535));
  app.add_option("--idle", idle, "stop after this many seconds without a request (0: never)")->check(CLI::Range(0.0, 1e6));
  app.add_flag("--loopback", loopback, "each digital output drives the input of the same number");
  if (auto code = ups::apps::parse_or_exit(app, argc, argv)) return *code;
  try {
    auto robot = robot_file.empty() ? ups::kin::default_robot() : ups::kin::load_robot_file(robot_file);
    ups::rt::ServoBoard board(robot->info(), port);
    board.servo().io().set_loopback(loopback);
    std::cout << "upsboard: " << robot->info().name << " on 127.0.0.1:" << board.port() << std::endl;
    board.serve(idle);
    std::cout << "upsboard: " << board.requests() << " requests answered" << std::endl;
  } catch (const ups::kin::DescriptionError& e) {
    std::cerr << "upsboard: error: " << e.what() << "\n";
    return 65;
  } catch (const std::exception& e) {
    std::cerr << "upsboard: error: " << e.what() << "\n";
    return 74;
  }
  return 0;
}

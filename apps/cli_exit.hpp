// The command-line parse and the exit codes every ups program uses the same way: --help and
// --version print and exit 0, a usage error prints and exits 64 (EX_USAGE), and an error maps to
// its exit code by its type, never by its text (README, "Exit codes"). upsrun, upscal and
// upsboard all use exit_code(); session::Exit has the same values (upsrun's main checks it at
// compile time).
#pragma once

#include <CLI/CLI.hpp>

#include <exception>
#include <filesystem>
#include <ios>
#include <new>
#include <optional>

#include "ups/drivers.hpp"
#include "ups/kinematics.hpp"

namespace ups::apps {

/// The exit codes (sysexits; 128 + the signal for an operator's stop; 3 a check that stopped
/// at its horizon).
enum class Exit : int { Ok = 0, Incomplete = 3, Usage = 64, Data = 65, Software = 70, Io = 74, Interrupt = 130, Terminate = 143 };

/// The exit code an error means, by its type: a file that cannot be opened or read, a socket,
/// an address (74); a bad robot description or facts file (65); a fault of the arm's hardware
/// (70); anything else is a software error (70).
inline int exit_code(const std::exception& e) {
  if (dynamic_cast<const CLI::ParseError*>(&e)) return static_cast<int>(Exit::Usage);
  if (dynamic_cast<const kin::DescriptionFileError*>(&e)) return static_cast<int>(Exit::Io);
  if (dynamic_cast<const kin::DescriptionError*>(&e)) return static_cast<int>(Exit::Data);
  if (dynamic_cast<const rt::DriverFault*>(&e)) return static_cast<int>(Exit::Software);
  if (dynamic_cast<const rt::DriverError*>(&e)) return static_cast<int>(Exit::Io);
  if (dynamic_cast<const std::ios_base::failure*>(&e) || dynamic_cast<const std::filesystem::filesystem_error*>(&e))
    return static_cast<int>(Exit::Io);
  return static_cast<int>(Exit::Software);
}

/// Parses argv; returns the exit code when the program should stop now, nothing otherwise.
inline std::optional<int> parse_or_exit(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return static_cast<int>(Exit::Usage);
  }
  return std::nullopt;
}

}  // namespace ups::apps

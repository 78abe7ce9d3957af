// The command-line parse every ups program does the same way: --help and --version print and exit 0, a
// usage error prints and exits 64 (EX_USAGE), as upsrun's exit codes promise.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>

namespace ups::apps {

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
    return 64;
  }
  return std::nullopt;
}

}  // namespace ups::apps

// ups/view.hpp — the cell view: `upsrun --serve [HOST:]PORT [SCRIPT]`.
//
// A web page, served on 127.0.0.1 by default, that shows the arm in 3-D (the robot
// description's chain, its rods, tool, workspace and obstacles) moving live with the set
// points and the measured positions and the TCP path of the run (Cheng, Fig. 10); live plots
// per actuator of position, velocity, acceleration and following error with the segment and
// blend boundaries marked (Figs. 8 and 9); the program with its running line; and a teach
// pendant (jog, here, teach, run, pause, resume, stop).
//
// The server is a client of the session library like upsrun: a served run is a
// session::Session in real time, and every jog is a program of a few lines run through the
// same session (planned and checked before it moves; docs/cell-view.md). Watching is open;
// every command that moves the arm or changes a run needs the session's token (printed in the
// URL), and one client at a time holds the pendant; stop is open to every client. The JSON
// API and the WebSocket stream are written down in docs/cell-view.md.
#pragma once

#include <string>
#include <utility>

#include "ups/session.hpp"

namespace ups::view {

struct ServeOptions {
  std::string listen;          // "[HOST:]PORT"; HOST defaults to 127.0.0.1, PORT 0 picks a free one
  session::Options run;        // robot, driver, inputs, loopback, time scale, the SCRIPT the page runs
  std::string page_dir;        // the page's files; empty: the built-in default (build tree or install)
  std::string positions;       // where `teach` writes; empty: taught.ups beside SCRIPT (or here)
};

/// "[HOST:]PORT" → (host, port); Failure(Usage) when it is not one.
std::pair<std::string, int> parse_listen(const std::string& spec);

/// upsrun --serve: prints the URL (with the token), serves until SIGINT or SIGTERM, brings the
/// arm to rest and returns the exit code (0; 64, 65, 74 for bad options, robot or address).
/// Never throws.
int serve(const ServeOptions& options, session::Streams io);

/// upsrun --plot FILE: runs the program in virtual time (as upsrun would, on the same driver)
/// and draws it with gnuplot like the paper's figures — per moving actuator its position,
/// velocity and acceleration against the trajectory ticks with the segment and blend
/// boundaries (Figs. 8 and 9), and the TCP path seen from above (Fig. 10) — into FILE, SVG or
/// PNG by its extension. Returns the exit code; never throws.
int plot(const std::string& file, const session::Options& run, session::Streams io);

/// The page's files as built into this program (the build tree's view/page, or the installed
/// share/ups/view).
std::string default_page_dir();

}  // namespace ups::view

// The motion-invariants harness: runs a generated program through the whole path — compiler,
// VM, planner, controller, driver — with ups::session::Session in virtual time, interrupts it
// as an operator would (feed hold, stop, a signal) at ticks drawn from the seed, checks every
// set point with the Oracle, then the end of the run, then runs it again and compares.
//
// End of a run (beyond the oracle's per-set-point checks):
//   at rest       the last set point has q̇ = 0 exactly
//   on target     a run that was not stopped ends on the target of the last motion statement
//                 the planner accepted, compared in the target's own space: actuator values to
//                 1e-9 (in or rad), joint values through the direct map to 1e-9, a pose through
//                 the direct and forward maps to 1e-9 in and 1e-9 rad, a single axis to 1e-9 (a
//                 single joint's other joints to 1e-9 of their values at the start when it began
//                 at rest); the program's final `print here` agrees with the last set point to
//                 the printed precision (5e-7 in the axis's unit)
//   segments      the controller's segments are the accepted motion statements, one each, in
//                 program order (rt::Controller::report: index k has the line of the k-th)
//   outcome       the run completed, or the planner refused a motion statement (a located
//                 error at a motion's line: every motion before it ran, none after it), or the
//                 schedule stopped the arm: the stop began at the tick after the request, was
//                 controlled, and every set point from the stop's rest tick on is at rest at
//                 one position (the rest tick is the stop's tick, or the one before when the arm
//                 stood already), and the exit code is the request's (130 for an operator stop
//                 and SIGINT, 143 for SIGTERM). Anything else — a stop by the controller's own
//                 checks in a run without operator requests, an error at another line, a
//                 program that does not compile — is a violation. (A stop by the controller's
//                 own checks after a feed hold is counted and reported with its reproducer:
//                 the controller found a set point it would not send, and stopped instead.)
//   determinism   the same program and schedule run again give the same set points bit for bit
//                 (tick, segment, blending, q, q̇, q̈), the same prints and the same outcome.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "generator.hpp"
#include "oracle.hpp"
#include "ups/kinematics.hpp"

namespace ups::inv {

/// What an operator does during a run, at ticks drawn from the seed.
struct Event {
  enum class Action { Pause, Resume, Stop, SigInt, SigTerm };
  Action action = Action::Pause;
  int after_segment = -1;   // armed once a set point of this segment (or a later one) is sent;
                            // −1: right after the previous event
  int delay = 0;            // set points after it is armed
};

struct Schedule {
  std::vector<Event> events;
  bool empty() const { return events.empty(); }
  bool stops() const;
  std::string text() const;
};

/// The operator's schedule for a program: none, feed holds, or a stop (after holds, now and then).
Schedule schedule_for(std::uint64_t seed, const Program& program, double holds, double stops);

struct RunOptions {
  std::string driver = "ideal";   // session::make_drivers: "ideal" or "emulator"
  bool determinism = true;        // run twice and compare
  /// Tests of the harness only: changes what the second run recorded (a difference the
  /// determinism check must find).
  std::function<void(rt::Command&)> tamper_second;
};

/// One program's run, checked.
struct RunResult {
  enum class End { Completed, Refused, Stopped, Other };
  End end = End::Other;
  std::string refusal;            // the planner's message (Refused)
  int refusal_line = 0;
  int motions = 0, run = 0, refused = 0, not_reached = 0;
  long set_points = 0;
  int pauses = 0, stops = 0, rests_in_hold = 0, fault_stops = 0;
  long violations = 0;
  std::vector<Violation> kept;
  std::map<std::string, long> violation_kinds;
  std::string fault;              // the message of a stop by the controller's own checks
  long carriage_overlaps = 0;     // Oracle::carriage_overlaps
  std::string overlap;            // where the first was: "tick T (segment S)"
  Headroom headroom;
  double end_error = 0;           // how far from its target the run ended (target's units)
  std::map<std::string, long> ran;   // motions that ran, by Motion::word()
  int blends = 0, quintic_blends = 0;   // segments whose transition into the next was sent
  long ramp_set_points = 0;       // set points from the first operator request on
  std::string requests;           // the operator's requests as fired: "pause@87 resume@97 ..."
  long last_tick = -1;            // the tick of the last set point sent (-1: none)
};

RunResult run_program(const kin::Robot& robot, const Program& program, const Schedule& schedule,
                      const RunOptions& options = {});

/// The program with the motion statement on `line` commented out (lines keep their numbers).
Program without_line(const Program& p, int line);

/// The program made of the given lines of `p` (1-based, increasing): motions renumbered.
Program keep_lines(const Program& p, const std::vector<int>& lines);

/// What a run found, as one word list: its violations' kinds, sorted, and "fault stop" when
/// the controller's own checks stopped the arm; with `refusals`, also "refused: KIND" when the
/// planner refused a statement. Empty: nothing.
std::string signature(const RunResult& r, bool refusals = false);

/// A smaller program whose run with the same schedule still finds `sig` (greedy removal of
/// chunks of lines, then of single lines, until no line can go): a reproducer to read.
/// `kept` (if not null) gets the line numbers of `program` that were kept. A signature with
/// "refused: " is matched with refusals counted.
Program minimize(const kin::Robot& robot, const Program& program, const Schedule& schedule, const RunOptions& options,
                 const std::string& sig, std::vector<int>* kept = nullptr);

/// A program checked in full: generated from the seed, run with the schedule drawn from the
/// seed; while the planner refuses a motion statement (at most `retries` times), that
/// statement is commented out and the program is run again from the start, so the motions
/// after a refusal run too. Every run is checked; the last one says which motions ran.
struct ProgramResult {
  std::vector<Program> programs;   // the program of each run: the generated one, then with refusals commented out
  Schedule schedule;
  std::vector<RunResult> runs;     // in order; all but the last ended by a refusal
  std::vector<std::string> refusals;   // kind of each refusal ("moves: the path leaves ...")
};
ProgramResult check_program(const kin::Robot& robot, std::uint64_t seed, const Mix& mix, double holds, double stops,
                            const RunOptions& options, int retries = 3);

/// "actuator N (qN) would be at #, beyond ..." → a kind: the message with numbers and the
/// motion word taken out.
std::string refusal_kind(const std::string& message);

/// Totals over many programs, and the reproducer of every program with a violation.
struct Summary {
  std::string robot;
  std::string command;   // the command line that runs one of its seeds, without --seed
  long programs = 0, motions = 0, run = 0, refused = 0, not_reached = 0, set_points = 0;
  long pauses = 0, stops = 0, rests_in_hold = 0, fault_stops = 0, violations = 0;
  long completed = 0, refused_runs = 0, stopped_runs = 0;
  std::map<std::string, long> refusals;   // by kind
  std::map<std::string, long> ran;        // motions run (last runs), by Motion::word()
  long blends = 0, quintic_blends = 0, ramp_set_points = 0;
  std::vector<std::string> reports;       // one per program with a violation
  std::map<std::string, long> violation_kinds;
  std::vector<std::string> faults;        // "seed S run R: message" of stops by the controller's own checks
  long carriage_overlaps = 0;             // set points (after a request) where the carriage moved with the arm
  std::vector<std::string> overlaps;      // "seed S run R (schedule): tick T" of each run with one
  Headroom headroom;
  double end_error = 0;
  long runs = 0, reruns = 0;
  void add(const ProgramResult& r);
  void merge(const Summary& o);
  std::string text(int max_reports = 20) const;
};

}  // namespace ups::inv

// The motion-invariants harness. See harness.hpp.
#include "harness.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <regex>
#include <sstream>

#include "ups/lang.hpp"
#include "ups/session.hpp"

namespace ups::inv {

namespace {

const char* action_name(Event::Action a) {
  switch (a) {
    case Event::Action::Pause: return "pause";
    case Event::Action::Resume: return "resume";
    case Event::Action::Stop: return "request_stop";
    case Event::Action::SigInt: return "SIGINT";
    case Event::Action::SigTerm: return "SIGTERM";
  }
  return "?";
}

bool is_stop(Event::Action a) {
  return a == Event::Action::Stop || a == Event::Action::SigInt || a == Event::Action::SigTerm;
}

}  // namespace

bool Schedule::stops() const {
  for (const auto& e : events)
    if (is_stop(e.action)) return true;
  return false;
}

std::string Schedule::text() const {
  if (events.empty()) return "none";
  std::string s;
  for (const auto& e : events) {
    if (!s.empty()) s += "; ";
    s += action_name(e.action);
    if (e.after_segment >= 0) s += " once segment " + std::to_string(e.after_segment) + " runs";
    else s += " after the previous";
    s += ", +" + std::to_string(e.delay) + " ticks";
  }
  return s;
}

Schedule schedule_for(std::uint64_t seed, const Program& program, double holds, double stops) {
  Rng r(seed * 0x2545F4914F6CDD1Dull + 0x5CA1AB1Eull);
  Schedule s;
  const int n = std::max<int>(1, static_cast<int>(program.motions.size()));
  const double x = r.u();
  const bool stop = x < stops, hold = !stop && x < stops + holds;
  const bool hold_first = stop && r.chance(0.3);
  if (hold || hold_first) {
    const int count = 1 + r.pick(3);
    for (int k = 0; k < count; ++k) {
      Event p{Event::Action::Pause, k == 0 ? 1 + r.pick(n) : -1, r.pick(k == 0 ? 100 : 250)};
      s.events.push_back(p);
      // While held, a stop now and then (the last hold of a stop run); otherwise a resume.
      if (stop && k == count - 1 && r.chance(0.5)) break;
      s.events.push_back({Event::Action::Resume, -1, r.pick(r.chance(0.2) ? 3 : 80)});
    }
  }
  if (stop) {
    const double w = r.u();
    const Event::Action a = w < 0.5 ? Event::Action::Stop : w < 0.8 ? Event::Action::SigInt : Event::Action::SigTerm;
    if (s.events.empty()) s.events.push_back({a, 1 + r.pick(n), r.pick(150)});
    else s.events.push_back({a, -1, r.pick(s.events.back().action == Event::Action::Pause ? 60 : 150)});
  }
  return s;
}

std::string refusal_kind(const std::string& message) {
  std::string m = message;
  // The motion word that starts a path's messages ("moves: ..."): the kind is the same for all.
  for (const char* w : {"movesp: ", "movec: ", "moves: ", "move: "})
    if (m.rfind(w, 0) == 0) m = m.substr(std::strlen(w));
  static const std::regex num(R"([-+]?[0-9]*\.?[0-9]+(e[-+]?[0-9]+)?)");
  m = std::regex_replace(m, num, "#");
  static const std::regex paren(R"(\([^()]*\))");
  m = std::regex_replace(m, paren, "(…)");
  // Where in the motion ("at # % of the motion (tick # of #)") is not the kind.
  if (auto at = m.find(" at # % of the motion"); at != std::string::npos) m = m.substr(0, at);
  return m;
}

namespace {

// How close a world-frame pose repeated after a carriage move must be reached (in, rad): the
// largest error seen in the quick mode is 2.9e-8 in and 1.1e-9 rad (the inverse map's accuracy
// at those poses); a frame mistake is the carriage's travel, inches.
constexpr double kWorldInches = 1e-6, kWorldRadians = 1e-7;

struct Recorded {
  std::vector<rt::Command> ticks;
  session::Outcome outcome;
  std::string prints;
  std::vector<rt::SegmentReport> report;
  std::vector<std::pair<Event::Action, long>> fired;   // each event and the tick it fired at
  std::string compile_errors;
};

Recorded run_once(const kin::Robot& robot, const Program& program, const Schedule& schedule, const RunOptions& opt,
                  bool second) {
  Recorded rec;
  const std::string name = "seed-" + std::to_string(program.seed) + ".ups";
  auto compiled = lang::compile_source(program.text, name, robot);
  if (!compiled.program) {
    for (const auto& d : compiled.errors) rec.compile_errors += lang::format(d);
    return rec;
  }
  session::Drivers drivers = session::make_drivers(opt.driver, robot, {}, /*loopback=*/true);
  std::atomic<int> signal{0};
  session::Session::Config cfg;
  cfg.signal = &signal;
  std::ostringstream prints;
  session::Session s(robot, drivers, cfg, prints);
  rt::Controller& ctl = s.controller();
  rec.ticks.reserve(4096);
  std::size_t next = 0;
  bool armed = false;
  int countdown = 0, max_segment = 0;
  s.on_tick([&](const rt::Command& c, const kin::Vec&) {
    rec.ticks.push_back(c);
    if (second && opt.tamper_second) opt.tamper_second(rec.ticks.back());
    max_segment = std::max(max_segment, c.segment);
    while (next < schedule.events.size()) {
      const Event& e = schedule.events[next];
      if (!armed) {
        if (e.after_segment >= 0 && max_segment < e.after_segment) return;
        armed = true;
        countdown = e.delay;
        if (e.after_segment < 0) return;   // relative: counted from the next set point
      }
      if (countdown-- > 0) return;
      switch (e.action) {
        case Event::Action::Pause: ctl.pause(); break;
        case Event::Action::Resume: ctl.resume(); break;
        case Event::Action::Stop: ctl.request_stop(rt::StopReason::Operator, "the invariants' operator"); break;
        case Event::Action::SigInt: signal = SIGINT; break;
        case Event::Action::SigTerm: signal = SIGTERM; break;
      }
      rec.fired.push_back({e.action, c.tick});
      ++next;
      armed = false;
      return;   // one request per tick
    }
  });
  rec.outcome = s.run(*compiled.program);
  rec.prints = prints.str();
  rec.report = ctl.report();
  return rec;
}

bool same_bits(const kin::Vec& a, const kin::Vec& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

std::string first_difference(const Recorded& a, const Recorded& b) {
  if (a.ticks.size() != b.ticks.size())
    return "set points: " + std::to_string(a.ticks.size()) + " then " + std::to_string(b.ticks.size());
  for (std::size_t k = 0; k < a.ticks.size(); ++k) {
    const rt::Command &x = a.ticks[k], &y = b.ticks[k];
    const double cx[3] = {x.carriage, x.carriage_v, x.carriage_a}, cy[3] = {y.carriage, y.carriage_v, y.carriage_a};
    if (x.tick != y.tick || x.segment != y.segment || x.blending != y.blending || !same_bits(x.q, y.q) ||
        !same_bits(x.qd, y.qd) || !same_bits(x.qdd, y.qdd) || std::memcmp(cx, cy, sizeof cx) != 0)
      return "set point " + std::to_string(k) + " (tick " + std::to_string(x.tick) + ") differs";
  }
  if (a.prints != b.prints) return "the prints differ";
  if (a.outcome.exit != b.outcome.exit || a.outcome.message != b.outcome.message) return "the outcome differs";
  return {};
}

// The first line of a runtime error's diagnostic: FILE:LINE:COL: error: MESSAGE.
bool parse_error(const std::string& message, int& line, std::string& text) {
  static const std::regex re(R"(^[^\n:]*:([0-9]+):([0-9]+): error: ([^\n]*))");
  std::smatch m;
  if (!std::regex_search(message, m, re)) return false;
  line = std::stoi(m[1]);
  text = m[3];
  return true;
}

// "actuator(1, 2.5, ...)" → the values.
bool parse_actuator(const std::string& s, std::vector<double>& out) {
  const auto open = s.find("actuator("), close = s.rfind(')');
  if (open == std::string::npos || close == std::string::npos) return false;
  std::stringstream in(s.substr(open + 9, close - open - 9));
  std::string item;
  while (std::getline(in, item, ',')) out.push_back(std::stod(item));
  return true;
}

std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

}  // namespace

RunResult run_program(const kin::Robot& robot, const Program& program, const Schedule& schedule, const RunOptions& opt) {
  RunResult res;
  res.motions = static_cast<int>(program.motions.size());
  Oracle oracle(robot);
  auto fail = [&](const std::string& what, long tick, const std::string& detail) {
    oracle.add({what, tick, -1, 0, 0, 0, detail});
  };
  const Recorded rec = run_once(robot, program, schedule, opt, false);
  if (!rec.compile_errors.empty()) {
    fail("compile", -1, rec.compile_errors);
    res.violations = oracle.violations();
    res.kept = oracle.kept();
    return res;
  }

  // Segment k is the k-th motion statement (straight-line programs: each runs once, in order).
  for (std::size_t k = 0; k < program.motions.size(); ++k) oracle.set_segment(static_cast<int>(k) + 1, program.motions[k]);
  long first_request = -1;
  if (!rec.ticks.empty()) res.last_tick = rec.ticks.back().tick;
  for (const auto& [a, t] : rec.fired) {
    static const char* const names[] = {"pause", "resume", "request_stop", "SIGINT", "SIGTERM"};
    res.requests += (res.requests.empty() ? "" : " ") + std::string(names[static_cast<int>(a)]) + "@" + std::to_string(t);
    if (first_request < 0) first_request = t;
    if (a == Event::Action::Pause) ++res.pauses;
    if (is_stop(a)) ++res.stops;
  }
  if (first_request >= 0) oracle.absolute_from(first_request + 1);   // polled at the next tick
  {
    int blending = 0;   // the segment whose transition the last set point was in
    for (const auto& c : rec.ticks) {
      oracle.check(c);
      if (first_request >= 0 && c.tick > first_request) ++res.ramp_set_points;
      if (c.blending && c.segment != blending && c.segment >= 1 && c.segment <= static_cast<int>(program.motions.size())) {
        ++res.blends;
        if (program.motions[c.segment - 1].quintic) ++res.quintic_blends;
      }
      if (c.blending) blending = c.segment;
    }
  }
  res.set_points = oracle.checked();

  // Feed holds that brought the arm to rest before the resume came.
  for (std::size_t e = 0; e < rec.fired.size(); ++e) {
    if (rec.fired[e].first != Event::Action::Pause) continue;
    const long from = rec.fired[e].second;
    const long to = e + 1 < rec.fired.size() ? rec.fired[e + 1].second : (rec.ticks.empty() ? 0 : rec.ticks.back().tick);
    for (const auto& c : rec.ticks)
      if (c.tick > from && c.tick <= to && c.qd.isZero(0)) {
        ++res.rests_in_hold;
        break;
      }
  }

  // How the run ended.
  const session::Outcome& out = rec.outcome;
  const rt::Command* last = rec.ticks.empty() ? nullptr : &rec.ticks.back();
  int last_line = 1 << 30;   // motions on lines before this one ran
  bool stopped = false;
  if (out.stop) {
    const rt::StopReport& st = *out.stop;
    if (st.reason == rt::StopReason::Fault) {
      ++res.fault_stops;
      res.fault = "line " + std::to_string(st.loc.line) + ", tick " + std::to_string(st.tick) + ": " + st.message;
      if (first_request < 0) fail("fault stop", st.tick, "a run without operator requests was stopped: " + st.message);
      if (!st.controlled) fail("stop", st.tick, "not a controlled stop: " + st.message);
    } else {
      // The schedule's stop: which request, and when.
      long asked = -1;
      Event::Action action = Event::Action::Stop;
      for (const auto& [a, t] : rec.fired)
        if (is_stop(a)) {
          asked = t;
          action = a;
        }
      const rt::StopReason want = action == Event::Action::SigTerm ? rt::StopReason::Terminate : rt::StopReason::Operator;
      if (asked < 0 || st.reason != want)
        fail("stop", st.tick, "a stop (" + std::string(rt::stop_reason_name(st.reason)) + ") the schedule did not ask for");
      else if (st.tick != asked + 1)
        fail("stop", st.tick, "the stop began at tick " + std::to_string(st.tick) + ", asked at tick " + std::to_string(asked));
      if (!st.controlled) fail("stop", st.tick, "not a controlled stop");
      // The arm rests from the stop's rest tick on: every set point from there is at rest at
      // one position. (When the arm stood already — held — the rest tick is that of the last
      // set point before the stop, one before the stop's tick.)
      if (last && (st.rest_tick > last->tick || st.rest_tick < st.tick - 1))
        fail("stop", st.rest_tick, "the stop's rest tick is outside [stop tick − 1, last set point " + std::to_string(last->tick) + "]");
      for (const auto& c : rec.ticks)
        if (c.tick >= st.rest_tick && (!c.qd.isZero(0) || c.q != last->q || c.carriage_v != 0 || c.carriage != last->carriage)) {
          fail("stop", c.tick, "the arm is not at rest at its final position after the stop's rest tick " + std::to_string(st.rest_tick));
          break;
        }
      const session::Exit code = want == rt::StopReason::Terminate ? session::Exit::Terminate : session::Exit::Interrupt;
      if (out.exit != code && out.exit != session::Exit::Software)
        fail("outcome", -1, "exit " + std::to_string(session::code(out.exit)) + " after a stop, not " +
                                std::to_string(session::code(code)));
    }
    stopped = true;
  }
  if (res.stops > 0 && !out.stop) {
    // A stop asked for with the last set point the run sends, the arm at rest there, finds
    // nothing left to stop: the run ends as it would have (the program's end or its error).
    long asked = -1;
    for (const auto& [a, t] : rec.fired)
      if (is_stop(a)) asked = t;
    if (!(last && asked >= last->tick && last->qd.isZero(0))) fail("stop", -1, "a stop was asked for and none was made");
  }
  const bool fault = out.stop && out.stop->reason == rt::StopReason::Fault;
  if (out.exit == session::Exit::Software && !fault) {
    // A runtime error: the planner refused a motion statement (its line and message).
    int line = 0;
    std::string text;
    if (parse_error(out.message, line, text) && program.motion_at(line)) {
      res.end = RunResult::End::Refused;
      res.refusal = text;
      res.refusal_line = line;
      last_line = line;
    } else {
      fail("outcome", -1, "an error that is not a refused motion: " + out.message);
    }
  } else if (out.exit != session::Exit::Ok && !stopped) {
    fail("outcome", -1, "exit " + std::to_string(session::code(out.exit)) + ": " + out.message);
  }
  if (res.end != RunResult::End::Refused)
    res.end = stopped ? RunResult::End::Stopped : out.exit == session::Exit::Ok ? RunResult::End::Completed : RunResult::End::Other;

  // Which motions ran: every one before the refused line; the controller's segments are they.
  const Motion* reached = nullptr;
  for (const auto& m : program.motions) {
    if (m.line < last_line) {
      ++res.run;
      ++res.ran[m.word()];
      reached = &m;
    } else if (m.line == last_line) {
      ++res.refused;
    } else {
      ++res.not_reached;
    }
  }
  if (stopped) {   // a stop drops what was queued: only the segments submitted count
    const int submitted = std::min<int>(res.run, static_cast<int>(rec.report.size()));
    res.not_reached += res.run - submitted;
    res.run = submitted;
    res.ran.clear();
    for (int k = 0; k < submitted; ++k) ++res.ran[program.motions[k].word()];
  }
  if (static_cast<int>(rec.report.size()) != res.run && !stopped)
    fail("segments", -1, std::to_string(rec.report.size()) + " segments for " + std::to_string(res.run) + " motions that ran");
  for (std::size_t k = 0; k < rec.report.size() && k < program.motions.size(); ++k)
    if (rec.report[k].line != program.motions[k].line || rec.report[k].index != static_cast<int>(k) + 1) {
      fail("segments", -1, "segment " + std::to_string(rec.report[k].index) + " is line " + std::to_string(rec.report[k].line) +
                               ", the motion statement is line " + std::to_string(program.motions[k].line));
      break;
    }

  // At rest, and (unless stopped) on the last target reached. A run that sent no set point
  // (the motions before a refusal moved nothing: `move @4 0` at home) left the arm at home.
  rt::Command home;
  home.tick = -1;
  home.q = robot.home();
  home.qd = home.qdd = kin::Vec::Zero(robot.num_actuators());
  home.carriage = plan::carriage_home(robot);
  if (!last) last = &home;
  // World poses kept across a carriage move: a world-frame pose repeated after `carriage Z`
  // ends with the TCP in the world (forward(φ) raised by c) on it, to kWorldInches and
  // kWorldRadians (the arm's own pose before the carriage move is not one the inverse map
  // drew: it solves it to about 3e-8 in, not the 1e-9 of the generator's drawn poses),
  // and where the TCP stood in the world before the carriage move began, to the text's
  // rounding (1e-6 in, 1e-7 rad), unless an operator's request came first. Checked when the
  // motion ran to its end: no stop asked for before its last set point.
  {
    long stop_asked = -1;
    for (const auto& [a, t] : rec.fired)
      if (is_stop(a) && stop_asked < 0) stop_asked = t;
    auto world_tcp = [&](const rt::Command& c, kin::Pose& T) {
      kin::Vec phi(robot.num_joints());
      if (!robot.direct(c.q, phi)) return false;
      T = robot.forward(phi);
      T.translation().z() += c.carriage;
      return true;
    };
    for (std::size_t k = 1; k < program.motions.size(); ++k) {
      const Motion& m = program.motions[k];
      if (!m.world || program.motions[k - 1].kind != plan::MotionKind::Carriage || m.line >= last_line) continue;
      const int s = static_cast<int>(k) + 1;
      const rt::Command *end = nullptr, *before = &home;
      bool began = false;
      // Before: the last set point before the carriage first moves. Its end: the last set point
      // before a later segment moves anything (it is not blended: the arm is at rest there; a
      // move of no ticks leaves the arm where the carriage move did). A segment's first set
      // point may be the rest the one before it ended in.
      for (const auto& c : rec.ticks) {
        const bool moves = !c.qd.isZero(0) || c.carriage_v != 0 || c.blending;
        if (c.segment == s - 1 && moves) began = true;
        if (!began) before = &c;
        if (c.segment > s && moves) break;
        end = &c;
      }
      if (!end || !end->qd.isZero(0) || end->carriage_v != 0 || (stop_asked >= 0 && stop_asked < end->tick)) continue;
      kin::Pose T;
      if (!world_tcp(*end, T)) {
        fail("world pose", end->tick, "the direct map fails at the end of line " + std::to_string(m.line));
        continue;
      }
      const double dp = (T.translation() - m.world_pose.translation()).norm(), da = rotation_angle(T.linear(), m.world_pose.linear());
      if (!(dp <= kWorldInches && da <= kWorldRadians))
        fail("world pose", end->tick, "line " + std::to_string(m.line) + " (enable worldframe) ended " + sci(dp) + " in, " +
                                          sci(da) + " rad from its world pose");
      kin::Pose B;
      // (not after an operator's request: a feed hold before the carriage move may leave the arm
      // short of the target before it, as for a single-joint move's start)
      if (m.world_start_known && before && !(first_request >= 0 && first_request <= before->tick) && world_tcp(*before, B)) {
        const double bp = (B.translation() - T.translation()).norm(), ba = rotation_angle(B.linear(), T.linear());
        if (!(bp <= 1e-6 && ba <= 1e-7))
          fail("world pose kept", end->tick, "the TCP in the world before the carriage move of line " +
                                                 std::to_string(program.motions[k - 1].line) + " and after line " + std::to_string(m.line) +
                                                 ": " + sci(bp) + " in, " + sci(ba) + " rad apart");
      }
    }
  }

  {
    if (!last->qd.isZero(0) || last->carriage_v != 0) fail("end", last->tick, "the last set point is not at rest");
    if (!stopped) {
      const double tol = reached && reached->world ? kWorldInches : 1e-9;
      double err = 0;
      std::string what;
      kin::Vec phi(robot.num_joints());
      const bool have_phi = static_cast<bool>(robot.direct(last->q, phi, oracle.has_phi() ? &oracle.last_phi() : nullptr));
      if (!reached) {
        err = std::max((last->q - robot.home()).cwiseAbs().maxCoeff(), std::abs(last->carriage - home.carriage));
        what = "home";
      } else {
        const Target& t = reached->target;
        switch (t.kind) {
          case Target::Kind::Actuator: err = (last->q - t.values).cwiseAbs().maxCoeff(); what = "actuator target"; break;
          case Target::Kind::Joint: err = have_phi ? (phi - t.values).cwiseAbs().maxCoeff() : 1e300; what = "joint target"; break;
          case Target::Kind::Pose: {
            if (!have_phi) { err = 1e300; break; }
            const kin::Pose T = robot.forward(phi);
            err = std::max((T.translation() - t.pose.translation()).norm(), rotation_angle(T.linear(), t.pose.linear()));
            what = "pose target";
            break;
          }
          case Target::Kind::SingleActuator: err = std::abs(last->q[t.axis] - t.value); what = "single actuator"; break;
          case Target::Kind::Carriage: err = std::abs(last->carriage - t.value); what = "carriage target"; break;
          case Target::Kind::SingleJoint: {
            if (!have_phi) { err = 1e300; break; }
            err = std::abs(phi[t.axis] - t.value);
            what = "single joint";
            const int seg = static_cast<int>(reached - program.motions.data()) + 1;
            if (const kin::Vec* start = oracle.start_phi(seg))
              for (int j = 0; j < phi.size(); ++j)
                if (j != t.axis) err = std::max(err, std::abs(phi[j] - (*start)[j]));
            break;
          }
        }
      }
      res.end_error = err;
      if (!(err <= tol))
        fail("end", last->tick, "the run ended " + sci(err) + " from its last " + what +
                                    (reached ? " (line " + std::to_string(reached->line) + ")" : ""));
      if (res.end == RunResult::End::Completed) {
        // The final `print here`: the last line printed.
        std::string tail = rec.prints;
        while (!tail.empty() && tail.back() == '\n') tail.pop_back();
        tail = tail.substr(tail.rfind('\n') == std::string::npos ? 0 : tail.rfind('\n') + 1);
        std::vector<double> printed;
        if (!parse_actuator(tail, printed) || static_cast<int>(printed.size()) != robot.num_actuators()) {
          fail("here", last->tick, "the final print here printed '" + tail + "'");
        } else {
          for (int i = 0; i < robot.num_actuators(); ++i) {
            const double e = kin::to_external(robot.info().actuators[i].unit, last->q[i]);
            if (!(std::abs(printed[i] - e) <= 5e-7 * (1 + 1e-9) + 1e-12 * std::abs(e)))
              fail("here", last->tick, "here printed " + std::to_string(printed[i]) + " for actuator " + std::to_string(i + 1) +
                                           ", the last set point is " + std::to_string(e));
          }
        }
      }
    }
  }

  if (opt.determinism) {
    const Recorded again = run_once(robot, program, schedule, opt, true);
    const std::string diff = first_difference(rec, again);
    if (!diff.empty()) fail("determinism", -1, "the second run differs: " + diff);
  }
  res.violations = oracle.violations();
  res.kept = oracle.kept();
  res.violation_kinds = oracle.by_kind();
  res.carriage_overlaps = oracle.carriage_overlaps();
  if (res.carriage_overlaps > 0) res.overlap = "tick " + std::to_string(oracle.first_overlap_tick());
  res.headroom = oracle.headroom();
  return res;
}

Program without_line(const Program& p, int line) {
  Program q = p;
  q.motions.erase(std::remove_if(q.motions.begin(), q.motions.end(), [&](const Motion& m) { return m.line == line; }),
                  q.motions.end());
  for (Motion& m : q.motions)
    if (m.line > line) m.world_start_known = false;   // the arm may stand elsewhere before its carriage move
  std::istringstream in(p.text);
  std::ostringstream out;
  std::string l;
  for (int n = 1; std::getline(in, l); ++n) out << (n == line ? "# refused by the planner: " : "") << l << "\n";
  q.text = out.str();
  return q;
}

Program keep_lines(const Program& p, const std::vector<int>& lines) {
  Program q;
  q.seed = p.seed;
  std::vector<std::string> text;
  {
    std::istringstream in(p.text);
    std::string l;
    while (std::getline(in, l)) text.push_back(l);
  }
  std::ostringstream out;
  for (std::size_t k = 0; k < lines.size(); ++k) {
    const int n = lines[k], now = static_cast<int>(k) + 1;
    if (n >= 1 && n <= static_cast<int>(text.size())) out << text[n - 1] << "\n";
    if (const Motion* m = p.motion_at(n)) {
      q.motions.push_back(*m);
      q.motions.back().line = now;
      if (n != now) q.motions.back().world_start_known = false;   // lines before it were dropped
    }
    if (n == p.print_here_line) q.print_here_line = now;
  }
  q.text = out.str();
  return q;
}

std::string signature(const RunResult& r, bool refusals) {
  std::string s;
  for (const auto& [k, n] : r.violation_kinds) s += (s.empty() ? "" : ", ") + k;
  if (r.fault_stops > 0) s += (s.empty() ? "" : ", ") + std::string("fault stop");
  if (refusals && r.end == RunResult::End::Refused) s += (s.empty() ? "" : ", ") + ("refused: " + refusal_kind(r.refusal));
  return s;
}

Program minimize(const kin::Robot& robot, const Program& program, const Schedule& schedule, const RunOptions& options,
                 const std::string& sig, std::vector<int>* kept) {
  RunOptions opt = options;
  opt.determinism = sig.find("determinism") != std::string::npos;
  const bool with_refusals = sig.find("refused: ") != std::string::npos;
  std::vector<int> lines;
  for (int n = 1, count = static_cast<int>(std::count(program.text.begin(), program.text.end(), '\n')); n <= count; ++n)
    lines.push_back(n);
  auto still = [&](const std::vector<int>& keep) {
    return signature(run_program(robot, keep_lines(program, keep), schedule, opt), with_refusals) == sig;
  };
  for (std::size_t chunk = std::max<std::size_t>(1, lines.size() / 2);; chunk = std::max<std::size_t>(1, chunk / 2)) {
    bool removed = false;
    for (std::size_t at = 0; at < lines.size();) {
      std::vector<int> keep(lines.begin(), lines.begin() + at);
      keep.insert(keep.end(), lines.begin() + std::min(lines.size(), at + chunk), lines.end());
      if (keep.size() < lines.size() && still(keep)) {
        lines = keep;
        removed = true;
      } else {
        at += chunk;
      }
    }
    if (chunk == 1 && !removed) break;
  }
  if (kept) *kept = lines;
  return keep_lines(program, lines);
}

ProgramResult check_program(const kin::Robot& robot, std::uint64_t seed, const Mix& mix, double holds, double stops,
                            const RunOptions& options, int retries) {
  ProgramResult r;
  r.programs.push_back(generate(robot, seed, mix));
  r.schedule = schedule_for(seed, r.programs.back(), holds, stops);
  for (int attempt = 0;; ++attempt) {
    r.runs.push_back(run_program(robot, r.programs.back(), r.schedule, options));
    const RunResult& last = r.runs.back();
    if (last.end != RunResult::End::Refused) break;
    const Motion* m = r.programs.back().motion_at(last.refusal_line);
    r.refusals.push_back(std::string(plan::motion_word(m ? m->kind : plan::MotionKind::PointToPoint)) + ": " +
                         refusal_kind(last.refusal));
    if (attempt == retries) break;
    r.programs.push_back(without_line(r.programs.back(), last.refusal_line));
  }
  return r;
}

// ---- totals ----

void Summary::add(const ProgramResult& pr) {
  ++programs;
  const RunResult& f = pr.runs.back();
  motions += f.motions + static_cast<long>(pr.runs.size()) - 1;   // the refused statements were dropped
  run += f.run;
  for (const auto& [k, n] : f.ran) ran[k] += n;
  refused += static_cast<long>(pr.runs.size()) - 1 + f.refused;
  not_reached += f.not_reached;
  runs += static_cast<long>(pr.runs.size());
  reruns += static_cast<long>(pr.runs.size()) - 1;
  for (const auto& k : pr.refusals) ++refusals[k];
  switch (f.end) {
    case RunResult::End::Completed: ++completed; break;
    case RunResult::End::Refused: ++refused_runs; break;
    case RunResult::End::Stopped: ++stopped_runs; break;
    case RunResult::End::Other: break;
  }
  for (std::size_t k = 0; k < pr.runs.size(); ++k) {
    const RunResult& r = pr.runs[k];
    set_points += r.set_points;
    ramp_set_points += r.ramp_set_points;
    blends += r.blends;
    quintic_blends += r.quintic_blends;
    pauses += r.pauses;
    stops += r.stops;
    rests_in_hold += r.rests_in_hold;
    fault_stops += r.fault_stops;
    violations += r.violations;
    headroom.merge(r.headroom);
    end_error = std::max(end_error, r.end_error);
    for (const auto& [kind, n] : r.violation_kinds) violation_kinds[kind] += n;
    if (!r.fault.empty())
      faults.push_back("seed " + std::to_string(pr.programs[k].seed) + " run " + std::to_string(k + 1) + " (schedule: " +
                       pr.schedule.text() + "): " + r.fault);
    carriage_overlaps += r.carriage_overlaps;
    if (!r.overlap.empty())
      overlaps.push_back("seed " + std::to_string(pr.programs[k].seed) + " run " + std::to_string(k + 1) + " (schedule: " +
                         pr.schedule.text() + "): " + r.overlap);
    if (r.violations == 0) continue;
    // The program of that run: the original with the refusals before it commented out.
    const Program& p = pr.programs[k];
    std::ostringstream o;
    o << "robot " << robot << ", seed " << p.seed << (k ? ", run " + std::to_string(k + 1) + " (after refusals)" : "")
      << ", schedule: " << pr.schedule.text() << "\n";
    o << "  reproduce: " << command << " --seed " << p.seed << " (add --minimize for a small program)\n";
    o << "  " << r.violations << " violation(s); the first " << r.kept.size() << ":\n";
    for (const auto& v : r.kept) o << "    " << v.text() << "\n";
    o << "  program:\n";
    std::istringstream in(p.text);
    std::string l;
    int n = 0;
    while (std::getline(in, l)) o << "    " << ++n << ": " << l << "\n";
    reports.push_back(o.str());
  }
}

void Summary::merge(const Summary& o) {
  programs += o.programs;
  runs += o.runs;
  reruns += o.reruns;
  motions += o.motions;
  run += o.run;
  refused += o.refused;
  not_reached += o.not_reached;
  set_points += o.set_points;
  pauses += o.pauses;
  stops += o.stops;
  rests_in_hold += o.rests_in_hold;
  fault_stops += o.fault_stops;
  violations += o.violations;
  completed += o.completed;
  refused_runs += o.refused_runs;
  stopped_runs += o.stopped_runs;
  for (const auto& [k, n] : o.refusals) refusals[k] += n;
  for (const auto& [k, n] : o.ran) ran[k] += n;
  blends += o.blends;
  quintic_blends += o.quintic_blends;
  ramp_set_points += o.ramp_set_points;
  reports.insert(reports.end(), o.reports.begin(), o.reports.end());
  faults.insert(faults.end(), o.faults.begin(), o.faults.end());
  carriage_overlaps += o.carriage_overlaps;
  overlaps.insert(overlaps.end(), o.overlaps.begin(), o.overlaps.end());
  for (const auto& [k, n] : o.violation_kinds) violation_kinds[k] += n;
  headroom.merge(o.headroom);
  end_error = std::max(end_error, o.end_error);
}

std::string Summary::text(int max_reports) const {
  std::ostringstream o;
  auto pct = [](long a, long b) {
    std::ostringstream p;
    p.setf(std::ios::fixed);
    p.precision(1);
    p << (b ? 100.0 * a / b : 0.0) << " %";
    return p.str();
  };
  o << "robot " << robot << ": " << programs << " programs, " << runs << " runs (" << reruns
    << " again without a refused statement); last runs: " << completed << " completed, " << refused_runs
    << " ended by a refusal, " << stopped_runs << " stopped\n";
  o << "  motion statements " << motions << ": run " << run << " (" << pct(run, motions) << "), refused by the planner "
    << refused << " (" << pct(refused, motions) << "), not reached (after a stop, or a refusal in a last run) "
    << not_reached << "\n";
  if (!refusals.empty()) {
    std::vector<std::pair<long, std::string>> kinds;
    for (const auto& [k, n] : refusals) kinds.push_back({n, k});
    std::sort(kinds.rbegin(), kinds.rend());
    o << "  refusals by kind:\n";
    for (const auto& [n, k] : kinds) o << "    " << n << "  " << k << "\n";
  }
  o << "  ran:";
  for (const auto& [k, n] : ran) o << " " << k << " " << n << ",";
  o << " blended into the next " << blends << " (" << quintic_blends << " quintic)\n";
  o << "  set points checked " << set_points << " (" << ramp_set_points << " from an operator's request on)\n";
  o << "  operator: " << pauses << " feed holds (" << rests_in_hold << " reached rest before the resume), " << stops
    << " stops; " << fault_stops << " stops by the controller's own checks\n";
  o.precision(6);
  o << "  closest to the limits: velocity " << headroom.velocity << ", acceleration " << headroom.acceleration
    << ", velocity step " << headroom.step << ", trapezoid " << headroom.trapezoid << " (of the bound); joints beyond by "
    << headroom.joint_excess << ", TCP beyond the workspace by " << headroom.space_excess;
  if (headroom.clearance < 1e300) o << ", closest to an obstacle " << headroom.clearance << " in";
  o << "; end error " << end_error << "\n";
  for (int k = 0; k < static_cast<int>(faults.size()) && k < max_reports; ++k) o << "    " << faults[k] << "\n";
  if (carriage_overlaps > 0) {   // counted, not violations (Oracle::carriage_overlaps)
    o << "  after a feed hold, set points where the carriage moved in a tick the arm moved: " << carriage_overlaps << " in "
      << overlaps.size() << " runs\n";
    for (int k = 0; k < static_cast<int>(overlaps.size()) && k < max_reports; ++k) o << "    " << overlaps[k] << "\n";
  }
  o << "  violations " << violations << " in " << reports.size() << " programs";
  for (const auto& [k, n] : violation_kinds) o << (k == violation_kinds.begin()->first ? ": " : ", ") << k << " " << n;
  o << "\n";
  for (int k = 0; k < static_cast<int>(reports.size()) && k < max_reports; ++k) o << reports[k];
  return o.str();
}

}  // namespace ups::inv

// The session's guarantees, tested without the command line: endless programs under a run
// time, prints in order with the motion, errors found ahead of the arm, every interruption a
// controlled stop with its line, check mode's bounds, outputs that fail, idle time.
#include <gtest/gtest.h>

#include <csignal>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmath>
#include <sstream>
#include <thread>

#include "../kinematics/busy.hpp"
#include "ups/session.hpp"

using namespace ups;

namespace {

struct Ran {
  session::Outcome outcome;
  std::vector<rt::Command> ticks;
  std::vector<std::size_t> printed_at;   // length of the prints at each tick
  std::string prints;
};

std::shared_ptr<const lang::Program> compile(const std::string& text, const kin::Robot& robot) {
  auto r = lang::compile_source(text, "p.ups", robot);
  for (const auto& d : r.errors) ADD_FAILURE() << lang::format(d);
  return r.program;
}

Ran run(const std::string& text, session::Session::Config cfg = {}, const std::string& driver = "ideal",
        std::function<void(const rt::Command&, rt::Controller&)> each = {}, const kin::Robot* robot_in = nullptr,
        std::vector<session::InputEvent> inputs = {}) {
  static auto default_robot = kin::default_robot();
  const kin::Robot& robot = robot_in ? *robot_in : *default_robot;
  Ran r;
  auto prog = compile(text, robot);
  if (!prog) return r;
  session::Drivers d = session::make_drivers(driver, robot, inputs, false);
  std::ostringstream prints;
  session::Session s(robot, d, cfg, prints);
  s.on_tick([&](const rt::Command& c, const kin::Vec&) {
    r.ticks.push_back(c);
    r.printed_at.push_back(prints.str().size());
    if (each) each(c, s.controller());
  });
  r.outcome = s.run(*prog);
  r.prints = prints.str();
  return r;
}

// Every set point within every absolute limit, the change of velocity included; at rest at the end.
void expect_within_limits(const kin::Robot& robot, const std::vector<rt::Command>& ticks) {
  const auto& acts = robot.info().actuators;
  const double T = robot.info().timing.tick_ms / 1000.0;
  ASSERT_FALSE(ticks.empty());
  for (std::size_t k = 1; k < ticks.size(); ++k)
    for (int i = 0; i < robot.num_actuators(); ++i) {
      const auto &c = ticks[k], &p = ticks[k - 1];
      ASSERT_GE(c.q[i], acts[i].min);
      ASSERT_LE(c.q[i], acts[i].max);
      ASSERT_LE(std::abs(c.qd[i]), acts[i].vmax * (1 + 1e-12)) << "tick " << c.tick;
      const double lim = std::abs(c.qd[i]) >= std::abs(p.qd[i]) ? acts[i].amax : acts[i].dmax;
      ASSERT_LE(std::abs(c.qd[i] - p.qd[i]) / T, lim * (1 + 1e-9)) << "tick " << c.tick << " axis " << i + 1;
    }
  ASSERT_EQ(ticks.back().qd.norm(), 0.0);
}

}  // namespace

TEST(Session, AnEndlessProgramRunsUntilItsTimeIsUpAndStopsWithinTheLimits) {
  session::Session::Config cfg;
  cfg.stop_after = 60;
  auto r = run("while true do\n  move @3 30\n  move @3 60\nend\n", cfg);
  EXPECT_EQ(r.outcome.exit, session::Exit::Ok) << r.outcome.message;
  ASSERT_TRUE(r.outcome.stop);
  EXPECT_EQ(r.outcome.stop->reason, rt::StopReason::StopAfter);
  EXPECT_NE(r.outcome.message.find("stopped after 60 s, as --stop-after asked, at p.ups:"), std::string::npos)
      << r.outcome.message;
  EXPECT_EQ(r.outcome.stop->tick, 1875);
  expect_within_limits(*kin::default_robot(), r.ticks);
}

TEST(Session, PrintsComeAsTheProgramRunsInOrderWithTheMotion) {
  auto r = run("print \"start\"\nmove @3 50\nsync\nprint \"arrived\"\nmove @3 20\nprint \"queued\"\n");
  EXPECT_EQ(r.outcome.exit, session::Exit::Ok) << r.outcome.message;
  EXPECT_EQ(r.prints, "start\narrived\nqueued\n");
  ASSERT_FALSE(r.ticks.empty());
  // "start" before the first set point; "arrived" only once the arm stood at 50.
  EXPECT_EQ(r.printed_at.front(), std::string("start\n").size());
  for (std::size_t k = 0; k < r.ticks.size(); ++k)
    if (r.printed_at[k] > std::string("start\n").size()) {
      EXPECT_NEAR(r.ticks[k - 1].q[2], 50, 1e-12);
      EXPECT_EQ(r.ticks[k - 1].qd[2], 0);
      break;
    }
}

TEST(Session, AnErrorFoundAheadLetsTheCheckedMotionFinishAndNamesItsLine) {
  auto r = run("print \"a\"\nmove @3 50\nmove @3 500\nprint \"b\"\n");
  EXPECT_EQ(r.outcome.exit, session::Exit::Software);
  EXPECT_NE(r.outcome.message.find("p.ups:3:1: error: target beyond the limit of actuator 3"), std::string::npos)
      << r.outcome.message;
  EXPECT_EQ(r.prints, "a\n");
  ASSERT_FALSE(r.ticks.empty());
  EXPECT_EQ(r.ticks.back().q[2], 50);
  expect_within_limits(*kin::default_robot(), r.ticks);
  for (const auto& c : r.ticks) ASSERT_LE(c.q[2], 50.0);
}

TEST(Session, TheOperatorsSignalsStopTheArmWithTheLineAndTheirExitCodes) {
  for (int sig : {SIGINT, SIGTERM}) {
    std::atomic<int> signal{0};
    session::Session::Config cfg;
    cfg.signal = &signal;
    auto r = run("move @3 50\nmove @3 20\n", cfg, "emulator", [&](const rt::Command& c, rt::Controller&) {
      if (c.tick == 60) signal = sig;
    });
    EXPECT_EQ(r.outcome.exit, sig == SIGINT ? session::Exit::Interrupt : session::Exit::Terminate);
    EXPECT_NE(r.outcome.message.find("stopped by the operator"), std::string::npos) << r.outcome.message;
    EXPECT_NE(r.outcome.message.find(" at p.ups:1 (tick 61"), std::string::npos) << r.outcome.message;
    EXPECT_NE(r.outcome.message.find("within its deceleration limits"), std::string::npos) << r.outcome.message;
    expect_within_limits(*kin::default_robot(), r.ticks);
  }
}

TEST(Session, ASignalReachesAProgramBusyWithoutMotion) {
  std::atomic<int> signal{0};
  session::Session::Config cfg;
  cfg.signal = &signal;
  // The program never calls the machine in its loop: the VM's interrupt is what stops it.
  // The signal handler sets it; here the test plays the handler from the first tick.
  auto robot = kin::default_robot();
  auto prog = compile("move @3 20\nsync\nx = 0\nwhile true do\n  x = x + 1\nend\n", *robot);
  ASSERT_TRUE(prog);
  session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
  std::ostringstream prints;
  session::Session s(*robot, d, cfg, prints);
  s.on_tick([&](const rt::Command& c, const kin::Vec&) {
    if (c.tick == 5) {
      signal = SIGINT;
      s.controller().interrupt_flag() = true;
    }
  });
  const auto out = s.run(*prog);
  EXPECT_EQ(out.exit, session::Exit::Interrupt) << out.message;
}

TEST(Session, TheEmergencyStopInputStopsTheArmAndIsAnError) {
  std::string text(kin::default_robot_toml());
  text += "\n[safety]\nestop_input = 12\n";
  auto robot = kin::parse_robot(text, "estop.toml");
  auto r = run("move @3 50\n", {}, "emulator", {}, robot.get(), {{12, true, 1.0}});
  EXPECT_EQ(r.outcome.exit, session::Exit::Software);
  EXPECT_NE(r.outcome.message.find("p.ups:1: error: emergency stop: input 12"), std::string::npos) << r.outcome.message;
  expect_within_limits(*robot, r.ticks);
}

TEST(Session, CheckStopsAtItsHorizonAndBoundsAProgramThatNeverWaits) {
  session::Session::Config cfg;
  cfg.check = true;
  cfg.horizon = 600;
  cfg.max_steps = 1'000'000;
  auto endless = run("while true do\n  move @3 30\n  move @3 60\nend\n", cfg);
  // Checked only up to the horizon: an exit code of its own, never 0.
  EXPECT_EQ(endless.outcome.exit, session::Exit::Incomplete) << endless.outcome.message;
  EXPECT_TRUE(endless.outcome.horizon_reached);
  EXPECT_NE(endless.outcome.message.find("check: stopped at the horizon, 600 s of planned motion"), std::string::npos);
  auto spin = run("x = 1\nwhile true do\nend\n", cfg);
  EXPECT_EQ(spin.outcome.exit, session::Exit::Software);
  EXPECT_NE(spin.outcome.message.find("p.ups:2:"), std::string::npos) << spin.outcome.message;
  EXPECT_NE(spin.outcome.message.find("ran 1000000 steps"), std::string::npos) << spin.outcome.message;
}

TEST(Session, AnOutputThatFailsStopsTheArmAndIsAnIoError) {
  auto robot = kin::default_robot();
  auto prog = compile("move @3 50\nmove @3 20\nmove @3 60\nsync\n", *robot);
  ASSERT_TRUE(prog);
  session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
  std::ostringstream prints;
  session::Session s(*robot, d, {}, prints);
  std::vector<rt::Command> ticks;
  s.on_tick([&](const rt::Command& c, const kin::Vec&) { ticks.push_back(c); });
  s.check_outputs([&]() -> std::string { return ticks.size() > 40 ? "writing the trace 't.csv' failed" : ""; });
  const auto out = s.run(*prog);
  EXPECT_EQ(out.exit, session::Exit::Io);
  EXPECT_NE(out.message.find("writing the trace 't.csv' failed; the arm was stopped"), std::string::npos) << out.message;
  expect_within_limits(*robot, ticks);
  EXPECT_LT(ticks.back().q[2], 50);   // stopped on the way, not after the queued motions
}

TEST(Session, AnIdleWaitPassesInAFewTicks) {
  auto r = run("move @3 30\nwait 100000\nprint \"done\"\n", {}, "emulator");
  EXPECT_EQ(r.outcome.exit, session::Exit::Ok) << r.outcome.message;
  EXPECT_EQ(r.prints, "done\n");
  EXPECT_LT(r.ticks.size(), 1000u);
  EXPECT_GT(r.ticks.back().tick, static_cast<long>(100000 / 0.032));
}

TEST(Session, RobotsAndOptionsFailWithTheirExitCodes) {
  auto code_of = [](auto f) {
    try {
      f();
    } catch (const session::Failure& e) {
      return e.exit;
    }
    return session::Exit::Ok;
  };
  EXPECT_EQ(code_of([] { session::load_robot("/nonexistent/robot.toml"); }), session::Exit::Io);
  EXPECT_EQ(code_of([] { session::parse_input_event("2=on@inf"); }), session::Exit::Usage);
  EXPECT_EQ(code_of([] { session::parse_input_event("0=on@1"); }), session::Exit::Usage);
  EXPECT_EQ(session::parse_input_event("3=off@2.5").t, 2.5);
  auto robot = kin::default_robot();
  EXPECT_EQ(code_of([&] { session::make_drivers("warp", *robot, {}, false); }), session::Exit::Usage);
  EXPECT_EQ(code_of([&] { session::make_drivers("ideal", *robot, {{33, true, 1}}, false); }), session::Exit::Usage);
}

TEST(SessionRepl, AStopEndsTheStatementNotTheSessionAndKeepsTheVariables) {
  auto robot = kin::default_robot();
  session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
  std::ostringstream prints, err;
  session::Session s(*robot, d, {}, prints);
  bool stopped_once = false;
  std::vector<rt::Command> ticks;
  s.on_tick([&](const rt::Command& c, const kin::Vec&) {
    ticks.push_back(c);
    if (c.tick == 40 && !stopped_once) {   // the operator stops the first motion
      stopped_once = true;
      s.controller().request_stop(rt::StopReason::Operator, "pendant");
    }
  });
  std::istringstream in("x = 42\nmove @3 70\nprint \"next\"\nprint x, here[3] < 70\nmove @3 10\nprint here[3]\n");
  const int rc = s.repl(in, prints, err, false);
  EXPECT_EQ(rc, 0) << err.str();   // an operator's stop is not an error
  EXPECT_EQ(prints.str(), "next\n42 true\n10\n");
  EXPECT_NE(err.str().find("upsrun: stopped by the operator (pendant) at <repl>:2 (tick 41, "), std::string::npos) << err.str();
  expect_within_limits(*robot, ticks);
}

TEST(SessionRepl, APipedSessionExitsWithItsWorstError) {
  auto robot = kin::default_robot();
  auto code_for = [&](const std::string& text) {
    session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
    std::ostringstream prints, err;
    session::Session s(*robot, d, {}, prints);
    std::istringstream in(text);
    return s.repl(in, prints, err, false);
  };
  EXPECT_EQ(code_for("x = 1\nprint x\n"), 0);
  EXPECT_EQ(code_for("x = 1\nprint x +\nprint x\n"), 65);
  EXPECT_EQ(code_for("print y\nprint 1 +\n"), 70);
  EXPECT_EQ(code_for("move @3 500\nprint 1\n"), 70);
  EXPECT_EQ(code_for("wait input 33 on\n"), 65);   // beyond the driver's 32 inputs
}

TEST(SessionDeterminism, TheSameProgramGivesTheSameTraceBitForBitOnALoadedMachine) {
  // A generic D-H robot (numeric inverse kinematics at every node of its lines) and the
  // UPSarm, each program run alone and then next to four busy processes: every set point of
  // every tick is the same, bit for bit.
  const std::string puma = std::string(UPS_SOURCE_DIR) + "/examples/robots/puma560.toml";
  struct Case {
    std::string robot, program;
  } cases[] = {
      {puma,
       "move joint(10, -80, 80, 10, 20, 30)\nP = trans(here)\nmoves trans(rxyz(P[1], P[2], P[3]), vect(P[4] + 3, P[5] - 2, P[6] + 1))\n"
       "enable continuouspath\nmoves trans(rxyz(P[1], P[2], P[3]), vect(P[4] - 2, P[5] + 2, P[6]))\nmove joint(0, -90, 90, 0, 0, 0)\n"},
      {"",   // Listing 2, blended
       "enable continuouspath\nmove actuator(5.0, 5.0, 64.5, 0.0, 0.0, 0.0, 1.2, 90.0, 9.8, 9.8)\n"
       "moves joint(0.0, 0.0, 72.3, 9.5, 7.6, 19.1, 0.0, 90.0, 90.0, 95.3)\n"
       "moves trans(rxyz(-10.0, -10.0, 62.6), vect(125, -2, 10.0))\n"},
  };
  for (const auto& c : cases) {
    auto robot = session::load_robot(c.robot);
    auto quiet = run(c.program, {}, "emulator", {}, robot.get());
    ASSERT_EQ(quiet.outcome.exit, session::Exit::Ok) << quiet.outcome.message;
    ASSERT_GT(quiet.ticks.size(), 50u);
    Ran loaded;
    {
      kt::BusyProcesses busy(4);
      ASSERT_EQ(busy.started(), 4);
      loaded = run(c.program, {}, "emulator", {}, robot.get());
    }
    ASSERT_EQ(loaded.ticks.size(), quiet.ticks.size()) << c.robot;
    for (std::size_t k = 0; k < quiet.ticks.size(); ++k) {
      ASSERT_EQ(loaded.ticks[k].q, quiet.ticks[k].q) << "tick " << k;
      ASSERT_EQ(loaded.ticks[k].qd, quiet.ticks[k].qd) << "tick " << k;
      ASSERT_EQ(loaded.ticks[k].qdd, quiet.ticks[k].qdd) << "tick " << k;
    }
  }
}

TEST(RealtimeSession, ASignalInARealTimeRunIsAControlledStopWithAWholeTrace) {
  std::atomic<int> signal{0};
  session::Session::Config cfg;
  cfg.realtime = true;
  cfg.time_scale = 8;
  cfg.signal = &signal;
  auto r = run("move @3 50\nmove @3 20\n", cfg, "emulator", [&](const rt::Command& c, rt::Controller&) {
    if (c.tick == 30) signal = SIGINT;
  });
  EXPECT_EQ(r.outcome.exit, session::Exit::Interrupt) << r.outcome.message;
  ASSERT_TRUE(r.outcome.stop);
  for (std::size_t k = 0; k < r.ticks.size(); ++k) ASSERT_EQ(r.ticks[k].tick, static_cast<long>(k));
  expect_within_limits(*kin::default_robot(), r.ticks);
}

// Found by the motion-invariants long run (UPSarm, seed 2002036, minimized): a feed hold in
// segment 6 and a resume 39 ticks later. The controller went on sampling the timeline between
// its ticks for the rest of the program; there the spline of segment 8 slows down at
// 20.18 in/s² against dmax 20 (the planner checks its own ticks only), the controller's check
// saw it and began a stop — and the stop's ramp, finding no gentler step, sent that very set
// point. A resume must bring the run back onto the planned set points, and no set point of a
// ramp may break a limit.
TEST(Session, AFeedHoldAndResumeGoOnAsPlannedAndNoRampBreaksALimit) {
  const std::string program =
      "disable sinusoidaldecel\n"
      "moves trans(rxyz(0.061374, -1.132732, -34.476346), vect(51.405335, -7.907514, 14.018241))\n"
      "speed 0.865\n"
      "moves trans(rxyz(-5.886112, 2.155243, -26.873527), vect(51.596105, -11.705385, 25.53017))\n"
      "P1 = actuator(49.395202, 49.395202, 67.781393, 9.421597, 7.537278, 18.942369, 0, 83.01689, 10.720876, 14.566486)\n"
      "move P1\n"
      "acceleration 0.857\n"
      "move joint(39.566523, 0, 15.695625, 15.741552, 12.593242, 31.648805, 0, 102.311686, 108.921946, 59.519753)\n"
      "move @7 -0.070317\n"
      "move actuator(10.428764, 10.428764, 67.491788, 8.445185, 6.756148, 16.979266, 0, 83.631748, 9.263353, 15.028035)\n"
      "move actuator(64.816635, 64.816635, 10.227971, 13.360403, 10.688323, 26.861443, 0, 85.141372, 13.780036, 7.834512)\n"
      "deceleration 1\n"
      "P4 = trans(rxyz(21.97622, 20.990211, -27.617747), vect(78.176079, -12.083989, 81.387566))\n"
      "P5 = trans(rxyz(24.519672, 19.832552, -25.466009), vect(77.303699, -13.558485, 83.721817))\n"
      "movesp trans(rxyz(20.568564, 19.296093, -28.041656), vect(76.831041, -12.089227, 75.617205)), P4, P5, "
      "trans(rxyz(24.89507, 18.868266, -25.976408), vect(76.858859, -13.021942, 83.667967))\n";
  // The same program without an interruption: the set points as planned.
  const Ran plain = run(program);
  ASSERT_EQ(plain.outcome.exit, session::Exit::Ok) << plain.outcome.message;
  long paused_at = -1, resumed_at = -1;
  const Ran held = run(program, {}, "ideal", [&](const rt::Command& c, rt::Controller& ctl) {
    if (paused_at < 0 && c.segment == 6) {
      paused_at = c.tick + 12;
    } else if (paused_at >= 0 && c.tick == paused_at) {
      ctl.pause();
      resumed_at = c.tick + 39;
    } else if (c.tick == resumed_at) {
      ctl.resume();
    }
  });
  EXPECT_EQ(held.outcome.exit, session::Exit::Ok) << held.outcome.message;
  EXPECT_FALSE(held.outcome.stop) << held.outcome.message;
  ASSERT_GT(resumed_at, 0);
  expect_within_limits(*kin::default_robot(), held.ticks);
  // Back on the plan: the last set points are the planned ones, bit for bit, a whole number
  // of ticks later.
  ASSERT_GT(held.ticks.size(), plain.ticks.size());
  const std::size_t lag = held.ticks.size() - plain.ticks.size();
  std::size_t same = 0;
  for (std::size_t k = plain.ticks.size(); k-- > 0;) {
    const rt::Command &a = plain.ticks[k], &b = held.ticks[k + lag];
    if (a.q != b.q || a.qd != b.qd || a.qdd != b.qdd) break;
    ++same;
  }
  std::size_t spline = 0;   // the set points of segment 8, the spline, and after it
  for (const auto& c : plain.ticks) spline += c.segment >= 8 || (spline > 0 && c.segment == 0);
  ASSERT_GT(spline, 0u);
  EXPECT_GE(same, spline) << "only the last " << same << " set points are the planned ones";
}

// The cell view's runs: one session, many programs; each starts where the last left the arm,
// and a stop ends its run, not the session.
TEST(SessionRunKept, EachRunStartsWhereTheLastLeftTheArm) {
  auto robot = kin::default_robot();
  session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
  std::ostringstream prints;
  session::Session s(*robot, d, {}, prints);
  bool stop_once = false;
  long stop_at = 0;
  s.on_tick([&](const rt::Command& c, const kin::Vec&) {
    if (stop_once && c.tick == stop_at) s.controller().request_stop(rt::StopReason::Operator, "pendant");
  });
  auto run = [&](const std::string& text) {
    auto c = lang::compile_source(text, "p", *robot);
    EXPECT_TRUE(c.program);
    return s.run_kept(*c.program);
  };
  EXPECT_EQ(run("move @3 30\n").exit, session::Exit::Ok);
  EXPECT_NEAR(s.controller().commanded()[2], 30, 1e-12);
  stop_once = true;
  stop_at = s.controller().now() + 20;
  const auto stopped = run("move @3 70\nsync\nprint \"never\"\n");
  EXPECT_EQ(stopped.exit, session::Exit::Interrupt);
  ASSERT_TRUE(stopped.stop);
  const double rest = s.controller().commanded()[2];
  EXPECT_GT(rest, 30);
  EXPECT_LT(rest, 70);
  stop_once = false;
  EXPECT_EQ(run("move @3 10\nprint here[3]\n").exit, session::Exit::Ok);
  EXPECT_EQ(prints.str(), "10\n");
}

// A run's memory does not grow with its length: the same endless cell program for 200 s and
// for ten times as long keeps as many records for its table (a ring of the last segments,
// here 20) and as many segments in flight (the core's fixed capacity), while its totals count
// every segment.
TEST(Session, AnEndlessProgramsMemoryDoesNotGrowWithItsRunTime) {
  auto robot = kin::default_robot();
  auto prog = compile("while true do\n  move @3 30\n  move @3 60\nend\n", *robot);
  ASSERT_TRUE(prog);
  struct Peak {
    rt::Controller::MemoryStats mem;
    rt::ReportTotals totals;
  };
  auto run_for = [&](double seconds) {
    session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
    std::ostringstream prints;
    session::Session::Config cfg;
    cfg.stop_after = seconds;
    cfg.report_segments = 20;
    session::Session s(*robot, d, cfg, prints);
    const auto out = s.run(*prog);
    EXPECT_EQ(out.exit, session::Exit::Ok) << out.message;
    return Peak{s.controller().memory(), s.controller().totals()};
  };
  const Peak a = run_for(200), b = run_for(2000);
  EXPECT_GT(a.totals.segments, 40);
  EXPECT_GT(b.totals.segments, 9 * a.totals.segments);
  EXPECT_EQ(a.mem.report_records_peak, 20);
  EXPECT_EQ(b.mem.report_records_peak, a.mem.report_records_peak);
  EXPECT_EQ(b.totals.shown, 20);
  EXPECT_LE(b.mem.segments_in_flight_peak, b.mem.capacity);
  EXPECT_EQ(b.mem.segments_in_flight_peak, a.mem.segments_in_flight_peak);
}

// After a stop the table says what ran: the segment stopped and what it ran of its ticks,
// the segments planned and not run, the total of what ran, not of the plan.
TEST(Session, AfterAStopTheTableShowsWhatRanAndWhatWasNotRun) {
  auto robot = kin::default_robot();
  for (double after : {0.0, 3.0}) {
    auto prog = compile("move @3 50\nmove @3 20\nmove @3 60\n", *robot);
    ASSERT_TRUE(prog);
    session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
    std::ostringstream prints, table;
    session::Session::Config cfg;
    cfg.stop_after = after;
    session::Session s(*robot, d, cfg, prints);
    const auto out = s.run(*prog);
    ASSERT_EQ(out.exit, session::Exit::Ok) << out.message;
    const session::RunSummary sum = session::summary(s.controller());
    ASSERT_TRUE(sum.stop);
    ASSERT_EQ(sum.segments.size(), 3u);
    EXPECT_EQ(sum.segments[0].fate, rt::SegmentReport::Fate::Stopped) << after;
    EXPECT_EQ(sum.segments[1].fate, rt::SegmentReport::Fate::NotRun);
    EXPECT_EQ(sum.segments[2].fate, rt::SegmentReport::Fate::NotRun);
    session::segment_table(*robot, sum, table);
    EXPECT_NE(table.str().find("planned, not run\n"), std::string::npos) << table.str();
    const std::string total = "total " + std::to_string(sum.stop->rest_tick) + " ticks (";
    EXPECT_NE(table.str().find(total), std::string::npos) << table.str();
    EXPECT_NE(table.str().find("; 2 segments planned and not run"), std::string::npos) << table.str();
    if (after == 0) {
      EXPECT_EQ(sum.stop->rest_tick, 0);
    } else {
      EXPECT_NE(table.str().find("stopped: ran "), std::string::npos) << table.str();
    }
  }
}

namespace {
// A stream buffer that raises a flag once anything is written to it (the program printed).
class FlagBuf : public std::stringbuf {
 public:
  explicit FlagBuf(std::atomic<bool>& f) : flag_(f) {}

 protected:
  std::streamsize xsputn(const char* p, std::streamsize n) override {
    const auto k = std::stringbuf::xsputn(p, n);
    flag_ = true;
    flag_.notify_all();
    return k;
  }
  int overflow(int c) override {
    const int k = std::stringbuf::overflow(c);
    flag_ = true;
    flag_.notify_all();
    return k;
  }

 private:
  std::atomic<bool>& flag_;
};
}  // namespace

// A stop names the line that was running, in the REPL too: the operator stops a statement
// that is busy computing (its loop, lines 5-7) after a motion (line 1): the stop names the
// loop's line, not the last line that called the machine.
TEST(SessionRepl, AStopOfABusyStatementNamesItsLine) {
  auto robot = kin::default_robot();
  session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
  std::atomic<bool> printed{false};
  FlagBuf buf(printed);
  std::ostream prints(&buf);
  std::ostringstream err;
  std::atomic<int> signal{0};
  session::Session::Config cfg;
  cfg.signal = &signal;
  session::Session s(*robot, d, cfg, prints);
  std::thread op([&] {
    printed.wait(false);   // the program is in its loop
    signal = SIGINT;
    s.controller().interrupt_flag() = true;
  });
  std::istringstream in("move @3 30\nx = 0\nif true then\n  print \"go\"\n  while x < 1e15 do\n    x = x + 1\n  end\nend\n");
  const int rc = s.repl(in, prints, err, false);
  op.join();
  EXPECT_EQ(rc, 0) << err.str();
  EXPECT_TRUE(err.str().find("upsrun: stopped by the operator (SIGINT) at <repl>:5 (tick ") != std::string::npos ||
              err.str().find("upsrun: stopped by the operator (SIGINT) at <repl>:6 (tick ") != std::string::npos)
      << err.str();
  EXPECT_NE(err.str().find("; the arm was at rest"), std::string::npos) << err.str();
}

// The real-time trace: a ring that is full when a row comes is a failed write, never a silent
// loss. The writer's file is a pipe nobody reads, so its thread blocks and the ring fills;
// then the reader goes (the writer's next write fails, SIGPIPE ignored) and the writer ends.
TEST(Trace, AFullRingIsAFailedWriteNeverASilentLoss) {
  auto robot = kin::default_robot();
  char dir[] = "/tmp/ups_fifo_XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string path = std::string(dir) + "/trace";
  ASSERT_EQ(mkfifo(path.c_str(), 0600), 0);
  const int reader = open(path.c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(reader, 0);
  auto old = std::signal(SIGPIPE, SIG_IGN);
  {
    session::TraceWriter trace(*robot, path, true, 64);
    rt::Command c{0, robot->home(), kin::Vec::Zero(10), kin::Vec::Zero(10), kin::Vec::Zero(10)};
    long k = 0;
    for (; k < 1000000 && !trace.failed(); ++k) {
      c.tick = k;
      trace.row(c, robot->home());
    }
    EXPECT_TRUE(trace.failed()) << k << " rows";
    close(reader);
    EXPECT_FALSE(trace.close());
  }
  std::signal(SIGPIPE, old);
  unlink(path.c_str());
  rmdir(dir);
}

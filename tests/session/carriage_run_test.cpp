// The moving carriage run end to end (`carriage Z`, Eq. 23's b_z as an axis the drivers carry):
// a world pose stays where it is in the trailer through a carriage move on the ideal driver,
// the servo emulator and a servo board over UDP (protocol version 4, in real time); a stop in the middle of a carriage move (the run's time in virtual
// time, SIGINT in real time) ramps the carriage down within its deceleration limit with the
// program's line; the carriage's limits are refused before anything moves; a driver without
// the carriage's axis refuses the move at its line.
#include <gtest/gtest.h>

#include <csignal>
#include <cmath>
#include <sstream>

#include <thread>

#include "ups/session.hpp"

using namespace ups;

namespace {

struct Ran {
  session::Outcome outcome;
  std::vector<rt::Command> ticks;   // carriage_measured filled in by the controller
  std::vector<kin::Vec> measured;
};

Ran run(const std::string& text, session::Session::Config cfg, const std::string& driver,
        std::function<void(const rt::Command&)> each = {}, const session::DriverOptions& dopt = {}) {
  static auto robot = kin::default_robot();
  Ran r;
  auto compiled = lang::compile_source(text, "p.ups", *robot);
  for (const auto& d : compiled.errors) ADD_FAILURE() << lang::format(d);
  if (!compiled.program) return r;
  session::Drivers d = session::make_drivers(driver, *robot, {}, false, dopt);
  std::ostringstream prints;
  session::Session s(*robot, d, cfg, prints);
  s.on_tick([&](const rt::Command& c, const kin::Vec& m) {
    r.ticks.push_back(c);
    r.measured.push_back(m);
    if (each) each(c);
  });
  r.outcome = s.run(*compiled.program);
  return r;
}

// The TCP in the world: the forward map of the actuator values (the base frame; the UPSarm's
// [base] is the identity) raised by the carriage, T_b^w(c) = Tz(c)·T_b^w(0).
Eigen::Vector3d world_tcp(const kin::Robot& robot, const kin::Vec& q, double c) {
  kin::Pose T;
  EXPECT_TRUE(robot.to_pose(kin::Position::actuator(q), T));
  return T.translation() + Eigen::Vector3d(0, 0, c);
}

// Every carriage set point within its absolute limits, tick to tick: travel, speed, and the
// change of velocity per tick within amax (speeding up) or dmax (slowing down).
void expect_carriage_within_limits(const kin::Robot& robot, const std::vector<rt::Command>& ticks) {
  const auto& c = *robot.info().carriage;
  const double T = robot.info().timing.tick_ms / 1000.0;
  for (std::size_t k = 0; k < ticks.size(); ++k) {
    const rt::Command& t = ticks[k];
    ASSERT_GE(t.carriage, c.min) << "tick " << t.tick;
    ASSERT_LE(t.carriage, c.max) << "tick " << t.tick;
    ASSERT_LE(std::abs(t.carriage_v), c.vmax * (1 + 1e-12)) << "tick " << t.tick;
    if (k == 0) continue;
    const rt::Command& p = ticks[k - 1];
    const double lim = std::abs(t.carriage_v) >= std::abs(p.carriage_v) ? c.amax : c.dmax;
    ASSERT_LE(std::abs(t.carriage_v - p.carriage_v) / T, lim * (1 + 1e-9)) << "tick " << t.tick;
  }
}

const char* kProgram =
    "W = trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\n"
    "enable worldframe\n"
    "move W\n"
    "wait 0.5\n"
    "carriage 24\n"
    "move W\n"
    "wait 0.5\n";

}  // namespace

// "A carriage move keeps every world pose of the program": the TCP reaches the same world
// point before and after `carriage 24`, the arm reaching it 24 in lower (joint 1, the vertical
// slide), on the ideal driver (set point = measurement) and on the servo emulator (measured
// positions, the carriage's encoder included, within a few counts once at rest).
TEST(CarriageRun, AWorldPoseStaysPutThroughACarriageMoveOnEveryDriver) {
  auto robot = kin::default_robot();
  const Eigen::Vector3d W(110, -15.9, 30);
  for (const char* driver : {"ideal", "emulator"}) {
    SCOPED_TRACE(driver);
    Ran r = run(kProgram, {}, driver);
    ASSERT_EQ(r.outcome.exit, session::Exit::Ok) << r.outcome.message;
    ASSERT_FALSE(r.ticks.empty());
    // The last tick before segment 2 (the carriage's; the arm at rest at W after the wait)
    // and the run's last tick (at rest at W again after the second wait).
    std::size_t first_end = 0;
    bool carriage_moved = false, in_carriage = false;
    for (std::size_t k = 0; k < r.ticks.size(); ++k) {
      const rt::Command& c = r.ticks[k];
      in_carriage = in_carriage || c.segment == 2;
      if (!in_carriage) first_end = k;
      if (c.segment == 2) {   // the carriage segment: the arm at rest, the carriage moving
        ASSERT_EQ(c.q, r.ticks[first_end].q) << "tick " << c.tick;
        ASSERT_EQ(c.qd.cwiseAbs().maxCoeff(), 0.0) << "tick " << c.tick;
        carriage_moved = carriage_moved || c.carriage_v > 0;
      }
    }
    EXPECT_TRUE(carriage_moved);
    const rt::Command &before = r.ticks[first_end], &after = r.ticks.back();
    EXPECT_EQ(before.carriage, 0.0);
    EXPECT_EQ(after.carriage, 24.0);
    EXPECT_EQ(after.carriage_v, 0.0);
    EXPECT_LT((world_tcp(*robot, before.q, before.carriage) - W).norm(), 1e-9);
    EXPECT_LT((world_tcp(*robot, after.q, after.carriage) - W).norm(), 1e-9);
    EXPECT_NEAR(after.q[1], before.q[1] - 24, 1e-9);   // the vertical slide, 24 in lower
    // Where the driver measured them: exact on the ideal driver; on the emulator, at rest,
    // within its servos' quantisation and static friction (the carriage within 10 counts; the
    // TCP, through the wrist's levers, within 0.02 in).
    const bool ideal = std::string(driver) == "ideal";
    EXPECT_LT((world_tcp(*robot, r.measured[first_end], r.ticks[first_end].carriage_measured) - W).norm(), ideal ? 1e-9 : 0.02);
    EXPECT_LT((world_tcp(*robot, r.measured.back(), after.carriage_measured) - W).norm(), ideal ? 1e-9 : 0.02);
    EXPECT_NEAR(r.ticks[first_end].carriage_measured, 0.0, ideal ? 0.0 : 5e-3);
    EXPECT_NEAR(after.carriage_measured, 24.0, ideal ? 0.0 : 5e-3);
    expect_carriage_within_limits(*robot, r.ticks);
  }
}

// The same through a servo board (NetDriver → UDP → ServoBoard, the emulator's plant): the
// program at full speed and acceleration with `carriage 2` (269 ticks, 8.6 s: 0.54 s of wall
// time), in real time at time scale 16 against a board at the same scale. The carriage's set points go on the wire and its encoder comes back:
// measured at its target at the end, the world pose the same before and after.
TEST(RealtimeBoardCarriage, AWorldPoseStaysPutThroughACarriageMoveOnTheBoard) {
  auto robot = kin::default_robot();
  const Eigen::Vector3d W(110, -15.9, 30);
  const std::string program =
      "W = trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\n"
      "speed 1\n"
      "acceleration 1\n"
      "deceleration 1\n"
      "enable worldframe\n"
      "move W\n"
      "wait 0.2\n"
      "carriage 2\n"
      "move W\n"
      "wait 0.2\n";
  constexpr double kScale = 16;
  for (int attempt = 1;; ++attempt) {
    rt::ServoBoard::Options bopt;
    bopt.time_scale = kScale;
    rt::ServoBoard board(*robot, bopt);
    std::thread serving([&] { board.serve(); });
    session::Session::Config cfg;
    cfg.realtime = true;
    cfg.time_scale = kScale;
    session::DriverOptions dopt;
    dopt.time_scale = kScale;
    Ran r = run(program, cfg, "net:127.0.0.1:" + std::to_string(board.port()), {}, dopt);
    board.stop();
    serving.join();
    // A lost link on a busy machine (a thread of the link not run for a period of 2 ms) is a
    // controlled outcome, not this test's subject: run again.
    const bool lost = r.outcome.message.find("no answer from the board") != std::string::npos ||
                      r.outcome.message.find("lost link") != std::string::npos ||
                      r.outcome.message.find("ahead of the trajectory period's schedule") != std::string::npos;
    if (r.outcome.exit != session::Exit::Ok && lost && attempt < 8) continue;
    ASSERT_EQ(r.outcome.exit, session::Exit::Ok) << r.outcome.message;
    ASSERT_FALSE(r.ticks.empty());
    EXPECT_EQ(board.stats().set_points_refused, 0);
    std::size_t first_end = 0;
    bool in_carriage = false, carriage_moved = false;
    for (std::size_t k = 0; k < r.ticks.size(); ++k) {
      in_carriage = in_carriage || r.ticks[k].segment == 2;
      if (!in_carriage) first_end = k;
      carriage_moved = carriage_moved || r.ticks[k].carriage_v > 0;
    }
    EXPECT_TRUE(carriage_moved);
    const rt::Command &before = r.ticks[first_end], &after = r.ticks.back();
    EXPECT_EQ(after.carriage, 2.0);
    EXPECT_LT((world_tcp(*robot, before.q, before.carriage) - W).norm(), 1e-9);
    EXPECT_LT((world_tcp(*robot, after.q, after.carriage) - W).norm(), 1e-9);
    // What the board's encoders read: the carriage at its target within a few counts, the TCP
    // at W within the servos' quantisation and static friction, as on the emulator.
    EXPECT_NEAR(r.ticks[first_end].carriage_measured, 0.0, 5e-3);
    EXPECT_NEAR(after.carriage_measured, 2.0, 5e-3);
    EXPECT_LT((world_tcp(*robot, r.measured.back(), after.carriage_measured) - W).norm(), 0.02);
    expect_carriage_within_limits(*robot, r.ticks);
    break;
  }
}

// --stop-after in the middle of `carriage 24` (at 10 s the carriage slews at 0.4 in/s): the
// carriage ramps down within its deceleration limit (2 in/s²: at least 0.4/(2·0.032) = 6.25
// ticks), not at once, and the message names the line.
TEST(CarriageRun, AStopInTheMiddleOfACarriageMoveRampsItDownWithinItsDeceleration) {
  auto robot = kin::default_robot();
  const double T = robot->info().timing.tick_ms / 1000.0;
  for (const char* driver : {"ideal", "emulator"}) {
    SCOPED_TRACE(driver);
    session::Session::Config cfg;
    cfg.stop_after = 10;
    Ran r = run("carriage 24\n", cfg, driver);
    EXPECT_EQ(r.outcome.exit, session::Exit::Ok) << r.outcome.message;
    ASSERT_TRUE(r.outcome.stop);
    EXPECT_EQ(r.outcome.stop->reason, rt::StopReason::StopAfter);
    EXPECT_TRUE(r.outcome.stop->controlled);
    EXPECT_NE(r.outcome.message.find("at p.ups:1"), std::string::npos) << r.outcome.message;
    ASSERT_FALSE(r.ticks.empty());
    const long stop = r.outcome.stop->tick;
    int ramp = 0;
    for (const auto& c : r.ticks)
      if (c.tick >= stop && c.carriage_v > 0) ++ramp;
    EXPECT_GE(ramp, 6) << "the carriage stopped within " << ramp << " ticks";
    const rt::Command& last = r.ticks.back();
    EXPECT_EQ(last.carriage_v, 0.0);
    EXPECT_GT(last.carriage, 3.0);   // ~10 s of motion at up to 0.4 in/s
    EXPECT_LT(last.carriage, 4.5);
    // The distance of the ramp is about v²/(2·0.98·dmax) = 0.041 in: the stop came within its limit.
    EXPECT_LE(last.carriage - r.ticks[static_cast<std::size_t>(stop) - 1].carriage, 0.4 * 0.4 / (2 * 0.9) + 0.4 * T);
    expect_carriage_within_limits(*robot, r.ticks);
    EXPECT_NEAR(last.carriage_measured, last.carriage, std::string(driver) == "ideal" ? 0.0 : 5e-3);
  }
}

// The carriage's travel is refused at plan time, at its line, before anything moves.
TEST(CarriageRun, ACarriageTargetBeyondItsTravelIsRefusedBeforeAnythingMoves) {
  Ran r = run("carriage 60\n", {}, "ideal");
  EXPECT_EQ(r.outcome.exit, session::Exit::Software);
  EXPECT_NE(r.outcome.message.find("p.ups:1:1: error: target beyond the limit of the carriage: 60 in is outside [0 in, 48 in]"),
            std::string::npos)
      << r.outcome.message;
  for (const auto& c : r.ticks) ASSERT_EQ(c.carriage, 0.0);
}

namespace {
// A driver without the carriage's axis (as the UDP board driver was before protocol version 4).
class NoCarriage : public rt::IdealDriver {
 public:
  using rt::IdealDriver::IdealDriver;
  bool carries_carriage() const override { return false; }
};
}  // namespace

TEST(CarriageRun, ADriverWithoutTheCarriagesAxisRefusesTheMoveAtItsLine) {
  auto robot = kin::default_robot();
  NoCarriage d(robot->num_actuators());
  rt::Controller ctl(*robot, d);
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Carriage;
  c.carriage = 10;
  c.modal = plan::Modal::defaults(robot->info());
  c.loc = {std::make_shared<const std::string>("p.ups"), 7, 1};
  try {
    ctl.submit(c);
    FAIL() << "a carriage move on a driver without its axis was queued";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.loc.line, 7);
    EXPECT_NE(std::string(e.what()).find("does not carry the carriage's axis"), std::string::npos) << e.what();
  }
  EXPECT_EQ(ctl.end_tick(), 0);
  ctl.finish();
}

// SIGINT in a real-time run in the middle of a carriage move: the same ramp, on the clock
// thread, with the line and exit 130.
TEST(RealtimeCarriage, ASignalInTheMiddleOfACarriageMoveRampsItDown) {
  auto robot = kin::default_robot();
  std::atomic<int> signal{0};
  session::Session::Config cfg;
  cfg.realtime = true;
  cfg.time_scale = 16;
  cfg.signal = &signal;
  // The clock runs from the start, so the move starts at the tick the program reached it:
  // the signal comes 80 ticks after its first moving tick, in the slew (the acceleration
  // takes 50 ticks).
  long started = -1, signalled = -1;
  Ran r = run("carriage 24\n", cfg, "emulator", [&](const rt::Command& c) {
    if (started < 0 && c.carriage_v > 0) started = c.tick;
    if (started >= 0 && signalled < 0 && c.tick == started + 79) {
      signalled = c.tick;
      signal = SIGINT;
    }
  });
  EXPECT_EQ(r.outcome.exit, session::Exit::Interrupt) << r.outcome.message;
  ASSERT_TRUE(r.outcome.stop);
  EXPECT_TRUE(r.outcome.stop->controlled);
  EXPECT_NE(r.outcome.message.find("stopped by the operator (SIGINT) at p.ups:1"), std::string::npos) << r.outcome.message;
  ASSERT_FALSE(r.ticks.empty());
  int ramp = 0;
  ASSERT_GE(signalled, 0);
  for (const auto& c : r.ticks)
    if (c.tick > signalled && c.carriage_v > 0) ++ramp;
  EXPECT_GE(ramp, 6);
  EXPECT_EQ(r.ticks.back().carriage_v, 0.0);
  EXPECT_LT(r.ticks.back().carriage, 1.0);
  expect_carriage_within_limits(*robot, r.ticks);
}

// A stop at every phase of a carriage move (its acceleration, slew, deceleration, the first and
// the last ticks), and a feed hold with its resume: every carriage set point within its
// absolute limits, the stop ending at rest, the resumed move ending exactly on its target.
TEST(CarriageRun, AStopOrAFeedHoldAtAnyTickOfACarriageMoveKeepsItsLimits) {
  auto robot = kin::default_robot();
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Carriage;
  c.carriage = 4;
  c.modal = plan::Modal::defaults(robot->info());
  c.modal.speed = c.modal.acceleration = c.modal.deceleration = 1;   // 2 in/s, 2 in/s²: 50 + 14 + 50 ticks
  c.loc = {std::make_shared<const std::string>("p.ups"), 2, 1};
  const long n = [&] {
    rt::IdealDriver d(robot->num_actuators());
    rt::Controller ctl(*robot, d);
    ctl.submit(c);
    return ctl.end_tick();
  }();
  ASSERT_GT(n, 100);
  for (long at : {1L, 10L, 30L, 49L, 50L, 60L, n / 2, n - 50, n - 30, n - 5, n - 1}) {
    for (bool hold : {false, true}) {
      SCOPED_TRACE((hold ? "feed hold at tick " : "stop at tick ") + std::to_string(at));
      rt::IdealDriver d(robot->num_actuators());
      rt::Controller ctl(*robot, d);
      std::vector<rt::Command> ticks;
      long held_at = -1;
      ctl.on_tick([&](const rt::Command& cmd, const kin::Vec&) {
        ticks.push_back(cmd);
        if (cmd.tick == at) {
          if (hold) ctl.pause();
          else ctl.request_stop(rt::StopReason::Operator, "pendant");
        }
        if (hold && ctl.paused() && held_at < 0 && cmd.carriage_v == 0) held_at = cmd.tick;
        if (hold && held_at >= 0 && cmd.tick == held_at + 20) ctl.resume();
      });
      ctl.submit(c);
      const auto rep = ctl.finish();
      expect_carriage_within_limits(*robot, ticks);
      ASSERT_FALSE(ticks.empty());
      EXPECT_EQ(ticks.back().carriage_v, 0.0);
      if (hold) {
        EXPECT_GE(held_at, at) << "the feed hold brought the carriage to rest";
        EXPECT_FALSE(rep) << rep->message;
        EXPECT_EQ(ticks.back().carriage, 4.0);   // resumed and trimmed onto the planned ticks
      } else {
        ASSERT_TRUE(rep);
        EXPECT_TRUE(rep->controlled);
        EXPECT_TRUE(rep->moving);
        EXPECT_EQ(rep->loc.line, 2);
        EXPECT_LE(ticks.back().carriage, 4.0);
      }
    }
  }
}

// The carriage moves with the arm at rest, through feed holds too: a hold at any tick of a
// carriage move between two arm moves, and its resume, never give a set point in which both
// move (a resume's fractional steps land on the whole tick where the carriage's segment ends,
// at rest, rather than finish the carriage and start the arm in the same tick).
TEST(CarriageRun, AFeedHoldInACarriageMoveBetweenArmMovesNeverMovesBothInOneTick) {
  auto robot = kin::default_robot();
  const auto modal = [&] {
    plan::Modal m = plan::Modal::defaults(robot->info());
    m.speed = m.acceleration = m.deceleration = 1;
    return m;
  }();
  kin::Vec q1 = robot->home();
  q1[0] += 2, q1[1] += 2;   // the shoulder slides up 2 in
  auto arm_to = [&](const kin::Vec& q, int line) {
    plan::MotionCommand m;
    m.points.push_back(kin::Position::actuator(q));
    m.modal = modal;
    m.loc = {std::make_shared<const std::string>("p.ups"), line, 1};
    return m;
  };
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Carriage;
  c.carriage = 4;
  c.modal = modal;
  c.loc = {std::make_shared<const std::string>("p.ups"), 2, 1};
  const std::vector<plan::MotionCommand> program = {arm_to(q1, 1), c, arm_to(robot->home(), 3)};
  long c_start = -1, c_end = -1;
  // Where the carriage's segment runs: from the ticks of a run without a hold.
  {
    rt::IdealDriver d(robot->num_actuators());
    rt::Controller ctl(*robot, d);
    std::vector<rt::Command> ticks;
    ctl.on_tick([&](const rt::Command& cmd, const kin::Vec&) { ticks.push_back(cmd); });
    for (const auto& m : program) ctl.submit(m);
    ASSERT_FALSE(ctl.finish());
    for (const auto& t : ticks)
      if (t.carriage_v != 0) {
        if (c_start < 0) c_start = t.tick;
        c_end = t.tick;
      }
    ASSERT_GT(c_end - c_start, 100);
  }
  int holds = 0;
  for (long at = c_start; at <= c_end; at += 7) {
    for (long rest : {0L, 20L}) {
      SCOPED_TRACE("feed hold at tick " + std::to_string(at) + ", resumed " + std::to_string(rest) + " ticks after rest");
      rt::IdealDriver d(robot->num_actuators());
      rt::Controller ctl(*robot, d);
      std::vector<rt::Command> ticks;
      long held_at = -1;
      ctl.on_tick([&](const rt::Command& cmd, const kin::Vec&) {
        ticks.push_back(cmd);
        if (cmd.tick == at) ctl.pause();
        if (ctl.paused() && held_at < 0 && cmd.carriage_v == 0 && cmd.qd.isZero(0)) held_at = cmd.tick;
        if (held_at >= 0 && cmd.tick == held_at + rest) ctl.resume();
      });
      for (const auto& m : program) ctl.submit(m);
      const auto rep = ctl.finish();
      EXPECT_FALSE(rep) << rep->message;
      ++holds;
      for (std::size_t k = 1; k < ticks.size(); ++k) {
        const rt::Command &t = ticks[k], &p = ticks[k - 1];
        const bool carriage_moves = t.carriage != p.carriage || t.carriage_v != 0;
        const bool arm_moves = t.q != p.q || !t.qd.isZero(0);
        ASSERT_FALSE(carriage_moves && arm_moves) << "tick " << t.tick << ": carriage " << p.carriage << " -> " << t.carriage;
      }
      EXPECT_EQ(ticks.back().carriage, 4.0);
      EXPECT_TRUE(ticks.back().q.isApprox(robot->home(), 1e-12));
    }
  }
  EXPECT_GT(holds, 20);
}

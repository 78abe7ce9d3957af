// Every way a motion can end early ends it within the deceleration limits, on its path, with
// a report naming the tick and the program line: the operator, the run's time, the emergency
// stop, driver faults; feed hold; the bound of forward processing; idle time in one step.
#include <gtest/gtest.h>

#include <csignal>
#include <cmath>

#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

/// An ideal driver that can misbehave at a given tick: throw a fault, or report measured
/// positions offset from what it was sent.
class FaultyDriver : public rt::IdealDriver {
 public:
  using rt::IdealDriver::IdealDriver;
  long throw_at = -1;
  rt::DriverFault::Kind kind = rt::DriverFault::Kind::LinkLost;
  long offset_from = -1;
  double offset = 0;
  long sent = 0;
  void send(const rt::Command& c) override {
    if (c.tick == throw_at) throw rt::DriverFault(kind, c.tick, -1, "driver: injected fault");
    last_tick_ = c.tick;
    ++sent;
    rt::IdealDriver::send(c);
  }
  const kin::Vec& measured() const override {
    m_ = rt::IdealDriver::measured();
    if (offset_from >= 0 && last_tick_ >= offset_from) m_[2] += offset;
    return m_;
  }

 private:
  long last_tick_ = -1;
  mutable kin::Vec m_;
};

struct Recording {
  std::unique_ptr<kin::Robot> robot;
  std::vector<rt::Command> ticks;
  explicit Recording(std::unique_ptr<kin::Robot> r = kin::default_robot()) : robot(std::move(r)) {}
  void record(rt::Controller& ctl) {
    ctl.on_tick([this](const rt::Command& c, const kin::Vec&) { ticks.push_back(c); });
  }
};

// Within every absolute limit, tick to tick, from `from` on: velocity, the change of velocity
// (accelerating: amax, slowing down: dmax), and ends at rest.
void expect_within_limits(const kin::Robot& robot, const std::vector<rt::Command>& ticks, std::size_t from,
                          const std::string& what) {
  const auto& acts = robot.info().actuators;
  const double T = robot.info().timing.tick_ms / 1000.0;
  ASSERT_LT(from, ticks.size()) << what;
  for (std::size_t k = std::max<std::size_t>(from, 1); k < ticks.size(); ++k) {
    const auto &c = ticks[k], &p = ticks[k - 1];
    for (int i = 0; i < robot.num_actuators(); ++i) {
      const auto& a = acts[i];
      ASSERT_GE(c.q[i], a.min) << what << " tick " << c.tick;
      ASSERT_LE(c.q[i], a.max) << what << " tick " << c.tick;
      ASSERT_LE(std::abs(c.qd[i]), a.vmax * (1 + 1e-12)) << what << " tick " << c.tick << " axis " << i + 1;
      const double lim = std::abs(c.qd[i]) >= std::abs(p.qd[i]) ? a.amax : a.dmax;
      ASSERT_LE(std::abs(c.qd[i] - p.qd[i]) / T, lim * (1 + 1e-9)) << what << " tick " << c.tick << " axis " << i + 1;
      // The positions agree with the velocities (the trapezoid rule over one tick).
      ASSERT_NEAR(c.q[i] - p.q[i], T * (c.qd[i] + p.qd[i]) / 2, lim * T * T / 2 + 1e-9)
          << what << " tick " << c.tick << " axis " << i + 1;
    }
  }
  ASSERT_EQ(ticks.back().qd.norm(), 0.0) << what << ": not at rest at the end";
}

}  // namespace

TEST(Stop, OperatorStopMidMotionRampsDownOnThePathWithinTheDecelerationLimits) {
  for (rt::StopReason reason : {rt::StopReason::Operator, rt::StopReason::Terminate}) {
    Recording r;
    rt::IdealDriver d(r.robot->num_actuators());
    std::atomic<int> sig{0};
    rt::Controller::Options opt;
    opt.operator_stop = &sig;
    rt::Controller ctl(*r.robot, d, opt);
    ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
      r.ticks.push_back(c);
      if (c.tick == 60) sig = reason == rt::StopReason::Operator ? SIGINT : SIGTERM;   // in the slew
    });
    const auto cmds = test::listing1_commands(r.robot->info());
    ctl.submit(cmds[0]);
    ctl.submit(cmds[1]);
    EXPECT_THROW(ctl.sync(), rt::Stopped);
    const auto rep = ctl.finish();
    ASSERT_TRUE(rep);
    EXPECT_EQ(rep->reason, reason);
    EXPECT_EQ(rep->tick, 61);
    EXPECT_TRUE(rep->controlled);
    EXPECT_EQ(rep->loc.line, 2);   // the motion in progress: listing1_commands' first, at "line 2"
    ASSERT_EQ(r.ticks.back().tick, rep->rest_tick);
    expect_within_limits(*r.robot, r.ticks, 55, "stop");
    // Actuator 3 was at its programmed speed, 0.2 · 57.3 in/s: at 0.98 · dmax = 56.2 in/s² it
    // needs about 0.2 s, 7 ticks; it never goes beyond the target and no other axis moves.
    EXPECT_GE(rep->rest_tick - rep->tick, 6);
    EXPECT_LE(rep->rest_tick - rep->tick, 9);
    for (const auto& c : r.ticks) {
      EXPECT_LE(c.q[2], 50.75);
      for (int i = 0; i < r.robot->num_actuators(); ++i) {
        if (i != 2) {
          EXPECT_EQ(c.q[i], r.robot->home()[i]);
        }
      }
    }
    // Nothing more can be queued after a stop, and the arm stands where it stopped.
    EXPECT_THROW(ctl.submit(cmds[1]), rt::Stopped);
    EXPECT_EQ(ctl.commanded(), r.ticks.back().q);
  }
}

TEST(Stop, AStopDuringABlendFollowsTheBlend) {
  Recording r;
  rt::IdealDriver d(r.robot->num_actuators());
  rt::Controller ctl(*r.robot, d);
  long stop_at = -1;
  ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
    r.ticks.push_back(c);
    if (c.blending && stop_at < 0) stop_at = c.tick + 10;
    if (c.tick == stop_at) ctl.request_stop(rt::StopReason::Operator, "pendant");
  });
  for (const auto& c : test::listing1_commands(r.robot->info(), {true})) ctl.submit(c);
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->message, "pendant");
  EXPECT_EQ(rep->tick, stop_at + 1);
  expect_within_limits(*r.robot, r.ticks, 0, "blend stop");
  EXPECT_LT(r.ticks.back().q[2], 73.3);
}

TEST(Stop, AStopAlongAStraightLineKeepsTheTcpOnTheLine) {
  Recording r;
  rt::IdealDriver d(r.robot->num_actuators());
  rt::Controller ctl(*r.robot, d);
  // Listing 2: to E point to point, then a straight line to F; stop in the middle of the line.
  plan::Modal m = plan::Modal::defaults(r.robot->info());
  kin::Vec e(10);
  e << 5.0, 5.0, 64.5, 0, 0, 0, kin::deg2rad(1.2), kin::deg2rad(90), 9.8, 9.8;
  plan::MotionCommand toE;
  toE.points = {kin::Position::actuator(e)};
  toE.modal = m;
  toE.loc.line = 1;
  kin::Vec f(10);
  f << 0, 0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0, kin::deg2rad(90), kin::deg2rad(90), kin::deg2rad(95.3);
  plan::MotionCommand toF;
  toF.kind = plan::MotionKind::Line;
  toF.points = {kin::Position::joint(f)};
  toF.modal = m;
  toF.loc.line = 2;
  ctl.submit(toE);
  ctl.sync();
  ctl.submit(toF);
  const long line_start = ctl.now();
  ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
    r.ticks.push_back(c);
    if (c.tick == line_start + 40) ctl.request_stop(rt::StopReason::Operator);
  });
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->loc.line, 2);
  expect_within_limits(*r.robot, r.ticks, 0, "line stop");
  // Every set point's TCP lies on the line E-F.
  kin::Pose pe, pf;
  ASSERT_TRUE(r.robot->to_pose(kin::Position::actuator(e), pe));
  ASSERT_TRUE(r.robot->to_pose(kin::Position::joint(f), pf));
  const Eigen::Vector3d a = pe.translation(), b = pf.translation(), u = (b - a).normalized();
  double worst = 0;
  for (const auto& c : r.ticks) {
    kin::Pose T;
    ASSERT_TRUE(r.robot->to_pose(kin::Position::actuator(c.q), T));
    const Eigen::Vector3d p = T.translation() - a;
    worst = std::max(worst, (p - p.dot(u) * u).norm());
  }
  EXPECT_LT(worst, 1e-3) << "inches off the line";
}

TEST(Stop, StopAfterEndsAnEndlessProgram) {
  Recording r;
  rt::IdealDriver d(r.robot->num_actuators());
  rt::Controller::Options opt;
  opt.stop_after = 60.0;
  rt::Controller ctl(*r.robot, d, opt);
  r.record(ctl);
  plan::Modal m = plan::Modal::defaults(r.robot->info());
  int moves = 0;
  try {
    for (;; ++moves) {   // while true do move @3 30; move @3 60 end
      ctl.submit(test::single(kin::Space::Actuator, 2, moves % 2 ? 60 : 30, m, moves % 2 ? 2 : 1));
    }
  } catch (const rt::Stopped& s) {
    EXPECT_EQ(s.report.reason, rt::StopReason::StopAfter);
  }
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->reason, rt::StopReason::StopAfter);
  EXPECT_EQ(rep->tick, 1875);   // ⌈60 s / 32 ms⌉
  EXPECT_GT(moves, 10);
  expect_within_limits(*r.robot, r.ticks, 0, "stop-after");
  EXPECT_LE(r.ticks.back().tick - rep->tick, 10);
}

TEST(Stop, EmergencyStopInputStopsTheArm) {
  std::string text(kin::default_robot_toml());
  text += "\n[safety]\nestop_input = 7\n";
  Recording r(kin::parse_robot(text, "estop.toml"));
  rt::IdealDriver d(r.robot->num_actuators());
  d.schedule_input(7, true, 2.0);
  rt::Controller ctl(*r.robot, d);
  r.record(ctl);
  for (const auto& c : test::listing1_commands(r.robot->info())) ctl.submit(c);
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->reason, rt::StopReason::EmergencyStop);
  EXPECT_EQ(rep->tick, 63);   // the input turns on at 2.0 s = tick 62.5: seen at the next tick
  EXPECT_NE(rep->message.find("input 7"), std::string::npos);
  expect_within_limits(*r.robot, r.ticks, 0, "e-stop");
}

TEST(Stop, AFollowingErrorStopsTheArmUnderControl) {
  Recording r;
  FaultyDriver d(r.robot->num_actuators());
  d.offset_from = 50;
  d.offset = 5000 / 2000.0;   // +5000 counts on actuator 3 (2000 counts/in)
  rt::Controller ctl(*r.robot, d);
  r.record(ctl);
  for (const auto& c : test::listing1_commands(r.robot->info())) ctl.submit(c);
  try {
    ctl.sync();
    FAIL() << "no fault";
  } catch (const rt::Stopped& s) {
    EXPECT_EQ(s.report.reason, rt::StopReason::Fault);
    EXPECT_NE(s.report.message.find("following error at tick 50: actuator 3 (q3)"), std::string::npos) << s.report.message;
    ASSERT_TRUE(s.report.fault);
    EXPECT_EQ(s.report.fault->axis, 2);
  }
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_TRUE(rep->controlled);
  expect_within_limits(*r.robot, r.ticks, 0, "following error");
}

TEST(Stop, ALostDriverGetsNoSetPointMoreAndTheRunEnds) {
  Recording r;
  FaultyDriver d(r.robot->num_actuators());
  d.throw_at = 50;
  rt::Controller ctl(*r.robot, d);
  r.record(ctl);
  for (const auto& c : test::listing1_commands(r.robot->info())) ctl.submit(c);
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_FALSE(rep->controlled);
  EXPECT_EQ(rep->tick, 50);
  EXPECT_EQ(d.sent, 50);
  EXPECT_EQ(r.ticks.size(), 50u);
  EXPECT_TRUE(ctl.faulted());
}

TEST(Stop, FeedHoldRampsDownHoldsAndResumesToTheSameEnd) {
  Recording r;
  rt::IdealDriver d(r.robot->num_actuators());
  rt::Controller ctl(*r.robot, d);
  long held = 0;
  ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
    r.ticks.push_back(c);
    if (c.tick == 40) ctl.pause();
    if (c.tick > 40 && c.qd.isZero(0) && ++held == 100) ctl.resume();
  });
  for (const auto& c : test::listing1_commands(r.robot->info())) ctl.submit(c);
  ctl.sync();
  EXPECT_FALSE(ctl.finish());
  expect_within_limits(*r.robot, r.ticks, 0, "feed hold");
  EXPECT_GE(held, 100);
  EXPECT_NEAR(r.ticks.back().q[2], 73.3, 5e-4);
  EXPECT_EQ(r.ticks.back().q, ctl.commanded());
  EXPECT_GT(r.ticks.size(), 270u + 100u);
}

// After a feed hold the run trims itself back onto the planned ticks (ups/runtime.hpp): for
// pauses at many ticks of Listing 1, blended and not, held for no tick to 50 ticks (a resume
// during the ramp down included), every set point keeps the limits, the arm ends on the
// target, and the last set points are the planned ones, bit for bit, a whole number of
// ticks late.
TEST(Stop, AfterAFeedHoldTheRunIsBackOnThePlannedSetPoints) {
  for (bool blended : {false, true}) {
    auto robot = kin::default_robot();
    auto commands = test::listing1_commands(robot->info());
    for (auto& c : commands) c.modal.continuous = blended;
    std::vector<rt::Command> plain;
    {
      rt::IdealDriver d(robot->num_actuators());
      rt::Controller ctl(*robot, d);
      ctl.on_tick([&](const rt::Command& c, const kin::Vec&) { plain.push_back(c); });
      for (const auto& c : commands) ctl.submit(c);
      ASSERT_FALSE(ctl.finish());
    }
    for (long pause_at = 3; pause_at < static_cast<long>(plain.size()) - 90; pause_at += 7)
      for (long hold : {0L, 1L, 2L, 5L, 50L}) {
        const std::string what = std::string(blended ? "blended" : "stopping") + ", pause at tick " +
                                 std::to_string(pause_at) + ", resume " + std::to_string(hold) + " ticks later";
        std::vector<rt::Command> ticks;
        rt::IdealDriver d(robot->num_actuators());
        rt::Controller ctl(*robot, d);
        ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
          ticks.push_back(c);
          if (c.tick == pause_at) ctl.pause();
          if (c.tick == pause_at + hold) ctl.resume();
        });
        for (const auto& c : commands) ctl.submit(c);
        ASSERT_FALSE(ctl.finish()) << what;
        expect_within_limits(*robot, ticks, 0, what);
        ASSERT_EQ(ticks.back().q, plain.back().q) << what;
        ASSERT_GE(ticks.size(), plain.size()) << what;
        const std::size_t lag = ticks.size() - plain.size();
        std::size_t same = 0;
        for (std::size_t k = plain.size(); k-- > 0 && ticks[k + lag].q == plain[k].q && ticks[k + lag].qd == plain[k].qd &&
                                           ticks[k + lag].qdd == plain[k].qdd;)
          ++same;
        // The ramps, at most ~34 ticks of holding the rate and the trim's 65 ticks: the plan is
        // back within 130 ticks of the resume (98 at most in these runs).
        EXPECT_GE(same + static_cast<std::size_t>(pause_at) + hold + 130, plain.size()) << what << ": " << same << " planned";
        EXPECT_GE(same, 1u) << what;
      }
  }
}

TEST(Lookahead, PlanningRunsAtMostTheGivenSecondsAhead) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  rt::Controller::Options opt;
  opt.lookahead = kin::Lookahead{4, 1.0};
  rt::Controller ctl(*robot, d, opt);
  plan::Modal m = plan::Modal::defaults(robot->info());
  m.speed = 0.05;   // long motions: 73 in at 2.9 in/s is about 25 s
  ctl.submit(test::single(kin::Space::Actuator, 2, 70, m));
  EXPECT_EQ(ctl.now(), 0);
  ctl.submit(test::single(kin::Space::Actuator, 2, 10, m));
  // The second could only be planned when the first's end was at most 1 s ahead.
  const auto rep = ctl.report();
  ASSERT_EQ(rep.size(), 2u);
  EXPECT_GE(ctl.now() + static_cast<long>(1.0 / ctl.tick_seconds()), rep[0].end_tick - 1);
  EXPECT_LE(ctl.now(), rep[0].end_tick);
}

TEST(IdleTime, ALongWaitCostsAFewTicksNotMillions) {
  for (bool emulator : {false, true}) {
    auto robot = kin::default_robot();
    std::unique_ptr<rt::Driver> d;
    if (emulator) d = std::make_unique<rt::ServoEmulator>(robot->info());
    else d = std::make_unique<rt::IdealDriver>(robot->num_actuators());
    rt::Controller ctl(*robot, *d);
    long calls = 0;
    ctl.on_tick([&](const rt::Command&, const kin::Vec&) { ++calls; });
    ctl.submit(test::single(kin::Space::Actuator, 2, 30, plan::Modal::defaults(robot->info())));
    const long after_motion = ctl.report()[0].end_tick;
    ctl.dwell(100000);
    EXPECT_EQ(ctl.now(), after_motion + 1 + static_cast<long>(std::ceil(100000 / ctl.tick_seconds() - 1e-9)));
    EXPECT_LT(calls, after_motion + 200) << (emulator ? "emulator" : "ideal");
    if (emulator) {
      auto& servo = dynamic_cast<rt::ServoEmulator&>(*d);
      EXPECT_EQ(servo.samples(), ctl.now() * 32);   // the skipped cycles are accounted
    }
  }
}

TEST(IdleTime, AScheduledInputStillComesOnTime) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  d.schedule_input(3, true, 5000.0);
  rt::Controller ctl(*robot, d);
  long calls = 0;
  ctl.on_tick([&](const rt::Command&, const kin::Vec&) { ++calls; });
  ctl.wait_input(3, true, {});
  // The input comes at 5000 s, the end of the cycle of tick 156249: the program goes on at
  // tick 156250, as it would had every tick run.
  EXPECT_EQ(ctl.now(), 156250);
  EXPECT_LT(calls, 10);
}

TEST(RealtimeStop, OperatorStopOnTheClockThreadEndsAtRestWithACompleteTrace) {
  Recording r;
  rt::IdealDriver d(r.robot->num_actuators());
  std::atomic<int> sig{0};
  rt::Controller::Options opt;
  opt.realtime = true;
  opt.time_scale = 8;
  opt.operator_stop = &sig;
  rt::Controller ctl(*r.robot, d, opt);
  ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
    r.ticks.push_back(c);
    if (c.tick == 60) sig = SIGINT;
  });
  for (const auto& c : test::listing1_commands(r.robot->info())) ctl.submit(c);
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->reason, rt::StopReason::Operator);
  ASSERT_FALSE(r.ticks.empty());
  for (std::size_t k = 0; k < r.ticks.size(); ++k) ASSERT_EQ(r.ticks[k].tick, static_cast<long>(k));
  // At rest from the rest tick on: the clock holds the arm there until finish() ends it
  // (a busy machine may let a few more ticks of holding pass first).
  ASSERT_GE(r.ticks.back().tick, rep->rest_tick);
  for (const auto& c : r.ticks) {
    if (c.tick >= rep->rest_tick) {
      ASSERT_EQ(c.q, r.ticks[rep->rest_tick].q);
    }
  }
  expect_within_limits(*r.robot, r.ticks, 0, "real-time stop");
}

TEST(RealtimeStop, ADriverFaultOnTheClockThreadNeverAborts) {
  Recording r;
  FaultyDriver d(r.robot->num_actuators());
  d.throw_at = 30;
  rt::Controller::Options opt;
  opt.realtime = true;
  opt.time_scale = 8;
  rt::Controller ctl(*r.robot, d, opt);
  r.record(ctl);
  for (const auto& c : test::listing1_commands(r.robot->info())) ctl.submit(c);
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  const auto rep = ctl.finish();
  ASSERT_TRUE(rep);
  EXPECT_FALSE(rep->controlled);
  EXPECT_EQ(r.ticks.size(), 30u);
}

namespace {
/// A driver with a bug: send() throws an exception that is no DriverFault from tick `at` on,
/// `times` times.
class BuggyDriver : public rt::IdealDriver {
 public:
  using rt::IdealDriver::IdealDriver;
  long at = -1;
  int times = 1;
  void send(const rt::Command& c) override {
    if (c.tick >= at && times > 0) {
      --times;
      throw std::runtime_error("boom");
    }
    rt::IdealDriver::send(c);
  }
};
}  // namespace

// An internal error in the trajectory task (any exception but a DriverFault) is a fault of its
// own kind, not a lost link, and the arm still stops under control, along the tangent of its
// last set point, while the driver takes set points; when it fails again, nothing more is sent.
TEST(Stop, AnInternalErrorInTheTrajectoryTaskStopsTheArmUnderControl) {
  for (int times : {1, 2}) {
    Recording r;
    BuggyDriver d(r.robot->num_actuators());
    d.at = 60;
    d.times = times;
    rt::Controller ctl(*r.robot, d);
    r.record(ctl);
    for (const auto& c : test::listing1_commands(r.robot->info())) ctl.submit(c);
    EXPECT_THROW(ctl.sync(), rt::Stopped);
    const auto rep = ctl.finish();
    ASSERT_TRUE(rep);
    EXPECT_EQ(rep->reason, rt::StopReason::Internal);
    EXPECT_NE(rep->message.find("internal error in the trajectory task: boom"), std::string::npos) << rep->message;
    EXPECT_FALSE(rep->fault);
    EXPECT_EQ(rep->tick, 60);
    EXPECT_EQ(rep->loc.line, 2);
    if (times == 1) {
      EXPECT_TRUE(rep->controlled) << rep->message;
      expect_within_limits(*r.robot, r.ticks, 0, "internal error");
    } else {
      EXPECT_FALSE(rep->controlled) << rep->message;
      EXPECT_TRUE(ctl.faulted());
    }
  }
}

// A plan's error keeps its type up to the caller: its kind, and for a limit the Violation.
TEST(Stop, APlanErrorKeepsItsKindAndItsViolation) {
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  rt::Controller ctl(*robot, d);
  plan::Modal m = plan::Modal::defaults(robot->info());
  try {
    ctl.submit(test::single(kin::Space::Actuator, 2, 500, m, 1));
    FAIL() << "no error";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.kind, plan::PlanError::Kind::Target) << e.what();
    EXPECT_FALSE(e.violation);
  }
  // Listing's G, then a line up through the trailer's ceiling (86 in): the workspace.
  auto pose = [](double z) {
    kin::Pose p = kin::Pose::Identity();
    p.linear() = kin::rxyz(kin::deg2rad(-10), kin::deg2rad(-10), kin::deg2rad(62.6));
    p.translation() = Eigen::Vector3d(125, -2, z);
    return kin::Position::trans(p);
  };
  plan::MotionCommand g;
  g.points = {pose(10)};
  g.modal = m;
  g.loc.line = 2;
  ctl.submit(g);
  plan::MotionCommand h = g;
  h.kind = plan::MotionKind::Line;
  h.points = {pose(95)};
  h.loc.line = 3;
  try {
    ctl.submit(h);
    FAIL() << "no error";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.kind, plan::PlanError::Kind::Limit) << e.what();
    ASSERT_TRUE(e.violation) << e.what();
    EXPECT_EQ(e.violation->kind, plan::Violation::Kind::Workspace);
    EXPECT_EQ(e.loc.line, 3);
  }
}

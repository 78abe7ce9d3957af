// The motion-invariants tool tested: the oracle finds each kind of broken set point (and
// passes what is within the limits exactly), the harness finds a run that ends off its target,
// segments that are not the program's, a second run that differs, and reads refusals and stops;
// the generator is deterministic and its programs compile and cover the language's motion
// statements.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>

#include "generator.hpp"
#include "harness.hpp"
#include "oracle.hpp"
#include "ups/kinematics.hpp"
#include "ups/lang.hpp"

using namespace ups;
using inv::Oracle;

namespace {

const kin::Robot& upsarm() {
  static auto r = kin::default_robot();
  return *r;
}
const kin::Robot& puma() {
  static auto r = kin::load_robot_file(std::string(UPS_SOURCE_DIR) + "/examples/robots/puma560.toml");
  return *r;
}
double tick(const kin::Robot& r) { return r.info().timing.tick_ms / 1000.0; }

rt::Command at(const kin::Robot& r, long t, const kin::Vec& q, int segment = 0, bool blending = false) {
  rt::Command c;
  c.tick = t;
  c.q = q;
  c.qd = kin::Vec::Zero(r.num_actuators());
  c.qdd = kin::Vec::Zero(r.num_actuators());
  c.segment = segment;
  c.blending = blending;
  return c;
}

// Axis i from home under piecewise-constant accelerations, one per tick (exact: the position
// follows the trapezoid rule, q̈ is the tick's acceleration).
std::vector<rt::Command> motion(const kin::Robot& r, int i, const std::vector<double>& accel, int segment = 0,
                                bool blending = false) {
  const double T = tick(r);
  std::vector<rt::Command> out{at(r, 0, r.home(), segment, blending)};
  for (std::size_t k = 1; k <= accel.size(); ++k) {
    rt::Command c = out.back();
    c.tick = static_cast<long>(k);
    c.qd[i] = out.back().qd[i] + accel[k - 1] * T;
    c.q[i] = out.back().q[i] + T * (out.back().qd[i] + c.qd[i]) / 2;
    c.qdd[i] = accel[k - 1];
    out.push_back(c);
  }
  return out;
}

std::set<std::string> kinds(const Oracle& o) {
  std::set<std::string> s;
  for (const auto& [k, n] : o.by_kind()) s.insert(k);
  return s;
}

Oracle run(const kin::Robot& r, const std::vector<rt::Command>& cs) {
  Oracle o(r);
  for (const auto& c : cs) o.check(c);
  return o;
}

inv::Motion p2p(int line, double speed, double accel, double decel) {
  inv::Motion m;
  m.line = line;
  m.modal = {speed, accel, decel};
  return m;
}

}  // namespace

// ---- the oracle ----

TEST(Oracle, AMotionExactlyAtTheLimitsPasses) {
  const auto& r = upsarm();
  const double A = r.info().actuators[2].amax, D = r.info().actuators[2].dmax;
  // q3 speeds up at amax for 20 ticks, slews, slows down at dmax to rest.
  std::vector<double> acc(20, A);
  acc.insert(acc.end(), 5, 0.0);
  acc.insert(acc.end(), 20, -D);
  const Oracle o = run(r, motion(r, 2, acc));
  EXPECT_EQ(o.violations(), 0) << (o.kept().empty() ? "" : o.kept()[0].text());
  EXPECT_EQ(o.checked(), 46);
  EXPECT_NEAR(o.headroom().acceleration, 1.0, 1e-15);
  EXPECT_NEAR(o.headroom().step, 1.0, 1e-12);
}

TEST(Oracle, AnAccelerationAboveTheLimitIsFound) {
  const auto& r = upsarm();
  const double A = r.info().actuators[2].amax;
  const Oracle o = run(r, motion(r, 2, {A, A * (1 + 1e-10)}));
  EXPECT_EQ(kinds(o), (std::set<std::string>{"acceleration", "velocity step"}));
  EXPECT_EQ(o.kept()[0].tick, 2);
  EXPECT_EQ(o.kept()[0].axis, 2);
  // Within the relative 1e-12: passes.
  EXPECT_EQ(run(r, motion(r, 2, {A, A * (1 + 1e-13)})).violations(), 0);
}

TEST(Oracle, ProgrammedFractionsBindTheSegmentsOwnTimeNotItsBlends) {
  const auto& r = upsarm();
  const double A = r.info().actuators[0].amax, D = r.info().actuators[0].dmax;
  // Segment 1 issued with acceleration 0.5 and deceleration 0.25: speeding up at 0.5·A is
  // fine, slowing down at 0.5·D is not.
  std::vector<double> acc(10, 0.5 * A);
  acc.insert(acc.end(), 3, -0.5 * D);
  Oracle o(r);
  o.set_segment(1, p2p(1, 1.0, 0.5, 0.25));
  for (const auto& c : motion(r, 0, acc, 1)) o.check(c);
  EXPECT_EQ(kinds(o), (std::set<std::string>{"deceleration", "velocity step"}));
  EXPECT_EQ(o.kept()[0].tick, 11);
  // The same set points in its transition into the next segment: the absolute limits.
  Oracle b(r);
  b.set_segment(1, p2p(1, 1.0, 0.5, 0.25));
  for (const auto& c : motion(r, 0, acc, 1, true)) b.check(c);
  EXPECT_EQ(b.violations(), 0);
  // And from an operator's request on (ramps are bound by the absolute limits).
  Oracle c(r);
  c.set_segment(1, p2p(1, 1.0, 0.5, 0.25));
  c.absolute_from(11);
  for (const auto& s : motion(r, 0, acc, 1)) c.check(s);
  EXPECT_EQ(c.violations(), 0);
}

TEST(Oracle, AProgrammedSpeedIsAVelocityLimit) {
  const auto& r = upsarm();
  const double A = r.info().actuators[2].amax, V = r.info().actuators[2].vmax;
  // 0.5·V reached after 16 ticks at 0.5·A·... : speed 0.5 then a bit beyond it.
  const int n = 16;
  const double a = 0.5 * V / (n * tick(r));
  ASSERT_LE(a, A);
  std::vector<double> acc(n, a);
  Oracle ok(r);
  ok.set_segment(1, p2p(1, 0.5, 1, 1));
  for (const auto& c : motion(r, 2, acc, 1)) ok.check(c);
  EXPECT_EQ(ok.violations(), 0) << (ok.kept().empty() ? "" : ok.kept()[0].text());
  acc.push_back(a * 0.01);
  Oracle over(r);
  over.set_segment(1, p2p(1, 0.5, 1, 1));
  for (const auto& c : motion(r, 2, acc, 1)) over.check(c);
  EXPECT_EQ(kinds(over), (std::set<std::string>{"velocity"}));
}

TEST(Oracle, AReversalFasterThanTheLimitsAllowIsAVelocityStep) {
  const auto& r = upsarm();
  const double T = tick(r), A = r.info().actuators[0].amax, D = r.info().actuators[0].dmax;
  const double V = 0.5 * r.info().actuators[0].vmax;
  auto cs = motion(r, 0, std::vector<double>(static_cast<std::size_t>(std::ceil(V / (A * T))), V / (std::ceil(V / (A * T)) * T)));
  // From +v0 to −v1 in one tick: needs |v0|/D + |v1|/A seconds; give it 1.5 ticks' worth.
  rt::Command c = cs.back();
  const double v0 = c.qd[0], v1 = -(1.5 * T - v0 / D) * A;
  c.tick += 1;
  c.qd[0] = v1;
  c.qdd[0] = 0;
  c.q[0] += T * (v0 + v1) / 2;
  cs.push_back(c);
  const Oracle o = run(r, cs);
  EXPECT_TRUE(kinds(o).count("velocity step")) << (o.kept().empty() ? "" : o.kept()[0].text());
  EXPECT_NEAR(o.kept()[0].value, 1.5, 1e-9);
}

TEST(Oracle, PositionsExactlyOnALimitPassAndAnUlpBeyondIsFound) {
  const auto& r = upsarm();
  kin::Vec q = r.home();
  q[3] = r.info().actuators[3].max;   // telescope stage 1 fully out (19 in): φ4 = q4
  EXPECT_EQ(run(r, {at(r, 0, q), at(r, 1, q)}).violations(), 0);
  kin::Vec beyond = q;
  beyond[3] = std::nextafter(q[3], 1e9);
  const Oracle o = run(r, {at(r, 0, q), at(r, 1, beyond)});
  EXPECT_EQ(kinds(o), (std::set<std::string>{"position"}));
  EXPECT_EQ(o.kept()[0].axis, 3);
}

TEST(Oracle, PositionsThatDisagreeWithTheVelocitiesAreFound) {
  const auto& r = upsarm();
  const double T = tick(r), M = std::max(r.info().actuators[2].amax, r.info().actuators[2].dmax);
  auto cs = motion(r, 2, std::vector<double>(10, r.info().actuators[2].amax * 0.5));
  EXPECT_EQ(run(r, cs).violations(), 0);
  cs[6].q[2] += M * T * T / 4 * 1.01;   // a jump the velocities do not explain
  const Oracle o = run(r, cs);
  EXPECT_EQ(kinds(o), (std::set<std::string>{"position step"}));
  EXPECT_EQ(o.kept()[0].tick, 6);
}

TEST(Oracle, TicksAreConsecutiveExceptIdleTimeAtRest) {
  const auto& r = upsarm();
  const kin::Vec q = r.home();
  EXPECT_EQ(run(r, {at(r, 0, q), at(r, 1, q), at(r, 900, q), at(r, 901, q)}).violations(), 0);
  EXPECT_EQ(kinds(run(r, {at(r, 1, q)})), (std::set<std::string>{"ticks"}));
  auto cs = motion(r, 2, {10, 10, 10});
  cs[2].tick = 7;   // a gap while moving
  for (std::size_t k = 3; k < cs.size(); ++k) cs[k].tick = 5 + static_cast<long>(k);
  EXPECT_TRUE(kinds(run(r, cs)).count("ticks"));
  rt::Command bad = at(r, 0, q);
  bad.qd[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(kinds(run(r, {bad})), (std::set<std::string>{"shape"}));
}

TEST(Oracle, ASingleActuatorMoveMovesOneActuator) {
  const auto& r = upsarm();
  inv::Motion m = p2p(1, 1, 1, 1);
  m.target.kind = inv::Target::Kind::SingleActuator;
  m.target.axis = 2;
  auto cs = motion(r, 2, std::vector<double>(5, 10.0), 1);
  Oracle ok(r);
  ok.set_segment(1, m);
  for (const auto& c : cs) ok.check(c);
  EXPECT_EQ(ok.violations(), 0);
  cs[3].q[5] += 1e-12;   // the telescope creeps
  Oracle o(r);
  o.set_segment(1, m);
  for (const auto& c : cs) o.check(c);
  EXPECT_TRUE(kinds(o).count("single axis"));
}

TEST(Oracle, AJointBeyondItsLimitInsideTheActuatorLimitsIsFound) {
  // The UPSarm's wrist: q8, q9, q10 inside their travel can put φ9 or φ10 outside its limits.
  const auto& r = upsarm();
  const auto& a = r.info().actuators;
  kin::Vec q = r.home(), phi(r.num_joints());
  bool found = false;
  for (int i = 0; i <= 40 && !found; ++i)
    for (int j = 0; j <= 40 && !found; ++j) {
      q[8] = a[8].min + (a[8].max - a[8].min) * i / 40;
      q[9] = a[9].min + (a[9].max - a[9].min) * j / 40;
      found = r.direct(q, phi) && r.joint_out_of_limits(phi, 1e-6) >= 0;
    }
  ASSERT_TRUE(found);
  const Oracle o = run(r, {at(r, 0, q)});
  EXPECT_TRUE(kinds(o).count("joint"));
  EXPECT_FALSE(kinds(o).count("position"));
}

TEST(Oracle, TheWorkspaceAndObstaclesOfTheDescriptionAreChecked) {
  std::string text(kin::default_robot_toml());
  const std::string box = "max = [150.0, 51.0, 86.0]";
  ASSERT_NE(text.find(box), std::string::npos);
  // Home's TCP is at x = 52.15 in: a box that ends at x = 50 leaves it outside.
  auto small = kin::parse_robot(std::string(text).replace(text.find(box), box.size(), "max = [50.0, 51.0, 86.0]"), "small.toml");
  const Oracle w = run(*small, {at(*small, 0, small->home())});
  EXPECT_EQ(kinds(w), (std::set<std::string>{"workspace"}));
  auto post = kin::parse_robot(text + "\n[[obstacles]]\nname = \"post\"\nmin = [50.0, -10.0, -5.0]\nmax = [55.0, 0.0, 5.0]\n", "post.toml");
  const Oracle o = run(*post, {at(*post, 0, post->home())});
  EXPECT_EQ(kinds(o), (std::set<std::string>{"obstacle"}));
  EXPECT_EQ(run(upsarm(), {at(upsarm(), 0, upsarm().home())}).violations(), 0);
}

TEST(Oracle, AChordMeetsABoxItCrossesEvenWithBothEndsOutside) {
  kin::Box b;
  b.min = {0, 0, 0};
  b.max = {1, 1, 1};
  EXPECT_TRUE(inv::chord_meets({-1, 0.5, 0.5}, {2, 0.5, 0.5}, b));    // through
  EXPECT_TRUE(inv::chord_meets({0.5, 0.5, 0.5}, {0.6, 0.5, 0.5}, b)); // inside
  EXPECT_TRUE(inv::chord_meets({-1, 0.5, 0.5}, {0, 0.5, 0.5}, b));    // touches a face
  EXPECT_FALSE(inv::chord_meets({-1, 1.5, 0.5}, {2, 1.5, 0.5}, b));   // beside it
  EXPECT_FALSE(inv::chord_meets({-1, -1, 0.5}, {-0.1, 2, 0.5}, b));   // past a corner
  EXPECT_FALSE(inv::chord_meets({-2, 0.5, 0.5}, {-1, 0.5, 0.5}, b));  // short of it
}

// ---- the harness ----

namespace {

inv::Program handmade(const std::string& text, std::vector<inv::Motion> motions) {
  inv::Program p;
  p.seed = 0;
  p.text = text;
  p.motions = std::move(motions);
  return p;
}

inv::Motion single(int line, int axis, double value) {
  inv::Motion m = p2p(line, 0.2, 0.2, 0.2);
  m.target.kind = inv::Target::Kind::SingleActuator;
  m.target.axis = axis;
  m.target.value = value;
  return m;
}

}  // namespace

TEST(Harness, ARunOnItsTargetPassesAndOneOffItIsFound) {
  const auto p = handmade("move @3 50\nmove @3 20\nsync\nprint here\n", {single(1, 2, 50), single(2, 2, 20)});
  const inv::RunResult ok = inv::run_program(upsarm(), p, {});
  EXPECT_EQ(ok.violations, 0) << (ok.kept.empty() ? "" : ok.kept[0].text());
  EXPECT_EQ(ok.end, inv::RunResult::End::Completed);
  EXPECT_EQ(ok.run, 2);
  EXPECT_GT(ok.set_points, 100);
  auto off = p;
  off.motions[1].target.value = 20 + 2e-9;
  const inv::RunResult bad = inv::run_program(upsarm(), off, {});
  ASSERT_EQ(bad.violations, 1);
  EXPECT_EQ(bad.kept[0].what, "end");
}

TEST(Harness, SegmentsThatAreNotTheProgramsMotionsAreFound) {
  // The program says its motion is on line 2; the controller's segment is line 1's.
  const auto p = handmade("move @3 50\nsync\nprint here\n", {single(2, 2, 50)});
  const inv::RunResult r = inv::run_program(upsarm(), p, {});
  EXPECT_TRUE(r.violation_kinds.count("segments"));
}

TEST(Harness, ARefusalIsCountedAndTheRunEndsOnTheLastAcceptedTarget) {
  const auto p = handmade("move @3 50\nmove @3 500\nmove @3 20\nsync\nprint here\n",
                          {single(1, 2, 50), single(2, 2, 500), single(3, 2, 20)});
  const inv::RunResult r = inv::run_program(upsarm(), p, {});
  EXPECT_EQ(r.violations, 0) << (r.kept.empty() ? "" : r.kept[0].text());
  EXPECT_EQ(r.end, inv::RunResult::End::Refused);
  EXPECT_EQ(r.refusal_line, 2);
  EXPECT_EQ(r.run, 1);
  EXPECT_EQ(r.refused, 1);
  EXPECT_EQ(r.not_reached, 1);
  EXPECT_NE(inv::refusal_kind(r.refusal).find("target beyond the limit of actuator #"), std::string::npos) << r.refusal;
  // Without the refused line, the rest runs; line numbers stay.
  const inv::Program q = inv::without_line(p, 2);
  EXPECT_NE(q.text.find("\n# refused by the planner: move @3 500\nmove @3 20\n"), std::string::npos) << q.text;
  const inv::RunResult again = inv::run_program(upsarm(), q, {});
  EXPECT_EQ(again.end, inv::RunResult::End::Completed);
  EXPECT_EQ(again.run, 2);
  EXPECT_EQ(again.violations, 0);
}

TEST(Harness, ARunThatMovesNothingBeforeARefusalLeavesTheArmAtHome) {
  // `move @4 0` at home is a motion of no ticks; the refusal ends the program before any set
  // point is sent (found by the long run, seed 1003213: once flagged as a run that sent nothing).
  const auto p = handmade("move @4 0\nmove @3 500\nsync\nprint here\n", {single(1, 3, 0), single(2, 2, 500)});
  const inv::RunResult r = inv::run_program(upsarm(), p, {});
  EXPECT_EQ(r.violations, 0) << (r.kept.empty() ? "" : r.kept[0].text());
  EXPECT_EQ(r.end, inv::RunResult::End::Refused);
  EXPECT_EQ(r.set_points, 0);
  EXPECT_EQ(r.run, 1);
}

TEST(Harness, AStopAskedForAtTheLastSetPointOfARunThatEndsIsNotMissing) {
  // The operator's stop comes with the last set point a refused program sends (the arm at
  // rest on its last accepted target): the run ends there, with nothing left to stop and the
  // program's error (found by the long run, seed 2006524: once flagged as a stop asked for
  // and none made).
  const auto p = handmade("move @3 50\nmove @3 500\nsync\nprint here\n", {single(1, 2, 50), single(2, 2, 500)});
  const inv::RunResult plain = inv::run_program(upsarm(), p, {});
  ASSERT_EQ(plain.end, inv::RunResult::End::Refused);
  ASSERT_GT(plain.last_tick, 10);
  inv::Schedule s;
  s.events = {{inv::Event::Action::Stop, 1, static_cast<int>(plain.last_tick)}};
  const inv::RunResult r = inv::run_program(upsarm(), p, s);
  EXPECT_EQ(r.requests, "request_stop@" + std::to_string(plain.last_tick));
  EXPECT_EQ(r.last_tick, plain.last_tick);
  EXPECT_EQ(r.stops, 1);
  EXPECT_EQ(r.violations, 0) << (r.kept.empty() ? "" : r.kept[0].text());
  EXPECT_EQ(r.end, inv::RunResult::End::Refused);
  // Earlier, while the arm moves, the stop is made (and checked); the refusal's error stays
  // the program's outcome.
  s.events = {{inv::Event::Action::Stop, 1, static_cast<int>(plain.last_tick / 2)}};
  const inv::RunResult early = inv::run_program(upsarm(), p, s);
  EXPECT_EQ(early.violations, 0) << (early.kept.empty() ? "" : early.kept[0].text());
  EXPECT_LT(early.last_tick, plain.last_tick);
}

TEST(Harness, StopsAndFeedHoldsOfTheScheduleHappenAndPass) {
  const auto p = handmade("move @3 70\nmove @3 10\nsync\nprint here\n", {single(1, 2, 70), single(2, 2, 10)});
  for (auto a : {inv::Event::Action::Stop, inv::Event::Action::SigInt, inv::Event::Action::SigTerm}) {
    inv::Schedule s;
    s.events = {{a, 1, 40}};
    const inv::RunResult r = inv::run_program(upsarm(), p, s);
    EXPECT_EQ(r.violations, 0) << (r.kept.empty() ? "" : r.kept[0].text());
    EXPECT_EQ(r.end, inv::RunResult::End::Stopped);
    EXPECT_EQ(r.stops, 1);
    EXPECT_GT(r.ramp_set_points, 5);
  }
  inv::Schedule hold;
  hold.events = {{inv::Event::Action::Pause, 1, 40}, {inv::Event::Action::Resume, -1, 60}};
  const inv::RunResult h = inv::run_program(upsarm(), p, hold);
  EXPECT_EQ(h.violations, 0) << (h.kept.empty() ? "" : h.kept[0].text());
  EXPECT_EQ(h.end, inv::RunResult::End::Completed);
  EXPECT_EQ(h.pauses, 1);
  EXPECT_EQ(h.rests_in_hold, 1);
}

TEST(Harness, ASecondRunThatDiffersIsFound) {
  const auto p = handmade("move @3 50\nsync\nprint here\n", {single(1, 2, 50)});
  inv::RunOptions opt;
  opt.tamper_second = [](rt::Command& c) {
    if (c.tick == 30) c.qd[2] = std::nextafter(c.qd[2], 1e9);   // one ulp, once
  };
  const inv::RunResult r = inv::run_program(upsarm(), p, {}, opt);
  ASSERT_EQ(r.violations, 1);
  EXPECT_EQ(r.kept[0].what, "determinism");
  EXPECT_NE(r.kept[0].detail.find("tick 30"), std::string::npos) << r.kept[0].detail;
}

// ---- the generator ----

TEST(Generator, TheSameSeedGivesTheSameProgram) {
  inv::Rng rng(0);
  EXPECT_EQ(rng.next(), 0xE220A8397B1DCDAFull);   // splitmix64's published first value from 0
  for (const kin::Robot* r : {&upsarm(), &puma()}) {
    EXPECT_EQ(inv::generate(*r, 7).text, inv::generate(*r, 7).text);
    EXPECT_NE(inv::generate(*r, 7).text, inv::generate(*r, 8).text);
  }
  EXPECT_EQ(inv::number(0.5), "0.5");
  EXPECT_EQ(inv::number(-1e-9), "0");
  EXPECT_EQ(inv::number(19.0), "19");
  EXPECT_EQ(inv::number(1.23456789), "1.234568");
}

TEST(Generator, ProgramsCompileAndCoverTheMotionStatements) {
  std::set<std::string> words;
  for (const kin::Robot* r : {&upsarm(), &puma()})
    for (std::uint64_t seed = 1; seed <= 30; ++seed) {
      const inv::Program p = inv::generate(*r, seed);
      const auto c = lang::compile_source(p.text, "p.ups", *r);
      ASSERT_TRUE(c.program) << (c.errors.empty() ? "" : lang::format(c.errors[0])) << p.text;
      std::size_t world = 0;   // a world-frame pose after a carriage move is one more motion
      for (const auto& m : p.motions) words.insert(m.word()), world += m.world ? 1 : 0;
      EXPECT_EQ(p.motions.size() - world, 20u);
      if (r == &puma()) {
        EXPECT_EQ(p.text.find("carriage"), std::string::npos);   // no [carriage]
      }
      for (const char* s : {"speed ", "acceleration ", "deceleration ", "enable continuouspath", "disable continuouspath",
                            "enable quinticblend", "sinusoidalaccel", "sinusoidaldecel", "wait ", "sync", "set output",
                            "print here"})
        if (p.text.find(s) != std::string::npos) words.insert(s);
      if (r == &upsarm() && p.text.find("loading top") != std::string::npos) words.insert("loading top");
    }
  for (const char* w : {"move actuator", "move joint", "move trans", "move @", "move #", "moves", "movec", "movesp",
                        "carriage", "move trans (world)", "speed ", "acceleration ", "deceleration ", "enable continuouspath", "disable continuouspath",
                        "enable quinticblend", "sinusoidalaccel", "sinusoidaldecel", "wait ", "sync", "set output",
                        "print here", "loading top"})
    EXPECT_TRUE(words.count(w)) << w;
}

TEST(Generator, SchedulesAreDrawnFromTheSeedAndEveryPauseEnds) {
  const inv::Program p = inv::generate(upsarm(), 3);
  int holds = 0, stops = 0;
  for (std::uint64_t seed = 1; seed <= 400; ++seed) {
    const inv::Schedule s = inv::schedule_for(seed, p, 0.25, 0.25);
    EXPECT_EQ(s.text(), inv::schedule_for(seed, p, 0.25, 0.25).text());
    holds += !s.empty() && !s.stops();
    stops += s.stops();
    // A pause is always followed by a resume or a stop: a run never stays held.
    for (std::size_t k = 0; k < s.events.size(); ++k)
      if (s.events[k].action == inv::Event::Action::Pause) {
        ASSERT_LT(k + 1, s.events.size()) << s.text();
        EXPECT_NE(s.events[k + 1].action, inv::Event::Action::Pause) << s.text();
      }
  }
  EXPECT_NEAR(holds, 100, 35);
  EXPECT_NEAR(stops, 100, 35);
}

// ---- findings ----

namespace {

kin::Pose pose(double a, double b, double c, double x, double y, double z) {
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(a), kin::deg2rad(b), kin::deg2rad(c));
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// The smallest program found (motion_invariants --robot upsarm --seed 1543 --minimize, then
// sync and print here), with its motions' targets and fractions.
inv::Program feed_hold_reproducer() {
  const auto& r = upsarm();
  inv::Program p;
  p.text =
      "speed 0.26\n"
      "deceleration 0.706\n"
      "moves trans(rxyz(-1.66255, 2.70444, -27.495824), vect(51.739228, -9.870023, -0.460518))\n"
      "P1 = actuator(6.426532, -5, 47.447335, 6.278216, 5.022572, 12.622518, 0, 82.135611, 11.766721, 15.77689)\n"
      "move P1\n"
      "acceleration 1\n"
      "P6 = joint(-5, 4.788979, -4.768678, 11.704385, 9.363508, 23.531974, 0, 85.908531, 123.30965, 73.769456)\n"
      "move P6\n"
      "P7 = trans(rxyz(28.563575, 18.282347, -21.463325), vect(64.34043, -43.405824, -1.240847))\n"
      "movesp trans(rxyz(27.334449, 18.744653, -20.441629), vect(68.307391, -41.136134, -4.693835)), "
      "trans(rxyz(29.667281, 19.002319, -20.665326), vect(68.826729, -42.641861, -2.434706)), "
      "trans(rxyz(27.534035, 17.606808, -19.781075), vect(67.389121, -41.876127, -2.950826)), P7, "
      "trans(rxyz(26.892471, 18.249281, -23.603247), vect(61.506118, -43.189623, -2.004595))\n"
      "sync\n"
      "print here\n";
  p.print_here_line = 12;
  auto values = [&](std::vector<double> v, bool actuators) {
    kin::Vec out(static_cast<int>(v.size()));
    for (int i = 0; i < out.size(); ++i)
      out[i] = kin::to_internal(actuators ? r.info().actuators[i].unit : r.info().joints[i].unit, v[i]);
    return out;
  };
  inv::Motion m = p2p(3, 0.26, 0.2, 0.706);
  m.kind = plan::MotionKind::Line;
  m.target.kind = inv::Target::Kind::Pose;
  m.target.pose = pose(-1.66255, 2.70444, -27.495824, 51.739228, -9.870023, -0.460518);
  p.motions.push_back(m);
  m = p2p(5, 0.26, 0.2, 0.706);
  m.target.kind = inv::Target::Kind::Actuator;
  m.target.values = values({6.426532, -5, 47.447335, 6.278216, 5.022572, 12.622518, 0, 82.135611, 11.766721, 15.77689}, true);
  p.motions.push_back(m);
  m = p2p(8, 0.26, 1, 0.706);
  m.target.kind = inv::Target::Kind::Joint;
  m.target.values = values({-5, 4.788979, -4.768678, 11.704385, 9.363508, 23.531974, 0, 85.908531, 123.30965, 73.769456}, false);
  p.motions.push_back(m);
  m = p2p(10, 0.26, 1, 0.706);
  m.kind = plan::MotionKind::Spline;
  m.target.kind = inv::Target::Kind::Pose;
  m.target.pose = pose(26.892471, 18.249281, -23.603247, 61.506118, -43.189623, -2.004595);
  p.motions.push_back(m);
  return p;
}

inv::Schedule feed_hold() {
  inv::Schedule s;
  s.events = {{inv::Event::Action::Pause, 1, 87}, {inv::Event::Action::Resume, -1, 9}};
  return s;
}

}  // namespace

TEST(Findings, TheFeedHoldReproducerRunsToItsEndWithoutTheHold) {
  const inv::RunResult r = inv::run_program(upsarm(), feed_hold_reproducer(), {});
  EXPECT_EQ(r.violations, 0) << (r.kept.empty() ? "" : r.kept[0].text());
  EXPECT_EQ(r.end, inv::RunResult::End::Completed);
  EXPECT_EQ(r.run, 4);
}

// Finding (found by the long run, fixed in the runtime: after a feed hold the run trims
// itself back onto the planned ticks). After a feed hold the rest of the run followed the
// timeline at times between its planned ticks (the resume ramp left the timeline time τ off
// the whole ticks the planner checked). Three segments later the spline of line 10 then
// asked actuator 9 for 8.08 in/s² at tick 566, beyond its absolute 8 in/s²; the controller's
// own check refused that set point and stopped the arm — safely — and the program ended with
// an error (exit 70) instead of going on as planned. It was kept disabled until the fix; it
// fails on the runtime before it.
TEST(Findings, AFeedHoldAndResumeLetTheProgramGoOnAsPlanned) {
  const inv::RunResult r = inv::run_program(upsarm(), feed_hold_reproducer(), feed_hold());
  EXPECT_EQ(r.violations, 0) << (r.kept.empty() ? "" : r.kept[0].text());
  EXPECT_EQ(r.pauses, 1);
  EXPECT_EQ(r.fault_stops, 0) << r.fault;
  EXPECT_EQ(r.end, inv::RunResult::End::Completed);
}

// ---- the carriage (Eq. 23's b_z) ----

namespace {

// The carriage from home (0) under piecewise-constant accelerations, one per tick, the arm at
// home at rest (exact, as motion() for an actuator).
std::vector<rt::Command> carriage_motion(const kin::Robot& r, const std::vector<double>& accel, int segment = 0) {
  const double T = tick(r);
  std::vector<rt::Command> out{at(r, 0, r.home(), segment)};
  for (std::size_t k = 1; k <= accel.size(); ++k) {
    rt::Command c = out.back();
    c.tick = static_cast<long>(k);
    c.carriage_v = out.back().carriage_v + accel[k - 1] * T;
    c.carriage = out.back().carriage + T * (out.back().carriage_v + c.carriage_v) / 2;
    c.carriage_a = accel[k - 1];
    out.push_back(c);
  }
  return out;
}

inv::Motion carriage_to(int line, double z, double speed = 1) {
  inv::Motion m = p2p(line, speed, 1, 1);
  m.kind = plan::MotionKind::Carriage;
  m.target.kind = inv::Target::Kind::Carriage;
  m.target.value = z;
  return m;
}

}  // namespace

TEST(Oracle, TheCarriageIsOneMoreAxisWithItsOwnLimits) {
  const kin::Robot& r = upsarm();
  const auto& cs = *r.info().carriage;
  // At amax up and dmax down: within the limits exactly.
  std::vector<double> acc(10, cs.amax);
  for (int k = 0; k < 10; ++k) acc.push_back(-cs.dmax);
  {
    Oracle o(r);
    for (const auto& c : carriage_motion(r, acc)) o.check(c);
    EXPECT_EQ(o.violations(), 0) << o.kept()[0].text();
  }
  // Faster than amax: an acceleration and a velocity step.
  {
    Oracle o(r);
    for (const auto& c : carriage_motion(r, std::vector<double>(5, cs.amax * 1.01))) o.check(c);
    EXPECT_TRUE(kinds(o).count("carriage acceleration"));
    EXPECT_TRUE(kinds(o).count("carriage velocity step"));
  }
  // Below its travel (home is its min): a position.
  {
    Oracle o(r);
    for (const auto& c : carriage_motion(r, std::vector<double>(3, -cs.amax))) o.check(c);
    EXPECT_TRUE(kinds(o).count("carriage position"));
  }
  // A programmed speed binds a carriage segment's own time.
  {
    Oracle o(r);
    o.set_segment(1, carriage_to(1, 10, 0.1));
    for (const auto& c : carriage_motion(r, std::vector<double>(10, cs.amax), 1)) o.check(c);
    EXPECT_TRUE(kinds(o).count("carriage velocity")) << o.violations();
  }
}

TEST(Oracle, TheCarriageNeverMovesWithTheArmAndRaisesTheTcp) {
  const kin::Robot& r = upsarm();
  auto ticks = carriage_motion(r, {r.info().carriage->amax, 0, 0});
  {   // the arm moves while the carriage does
    Oracle o(r);
    ticks[2].q[2] += 1e-9;
    for (const auto& c : ticks) o.check(c);
    EXPECT_TRUE(kinds(o).count("carriage and arm"));
  }
  {   // the TCP raised by the carriage leaves the workspace (its top is 86 in)
    Oracle o(r);
    kin::Vec phi(r.num_joints());
    ASSERT_TRUE(r.direct(r.home(), phi));
    const double z = r.forward(phi).translation().z();
    rt::Command c = at(r, 0, r.home());
    c.carriage = 86 - z + 1e-6;
    o.check(c);
    EXPECT_TRUE(kinds(o).count("workspace")) << z;
  }
}

TEST(Harness, ACarriageMoveAndAWorldPoseRepeatedAfterItPass) {
  // Line 1 stands the TCP at a pose; the carriage rises 2 in; line 4 asks for the same pose in
  // the world: the arm reaches 2 in lower, and the TCP is where it was in the trailer.
  const kin::Pose P = pose(0, 0, 77.6, 110, -15.9, 30);
  inv::Motion first = p2p(1, 0.2, 0.2, 0.2);
  first.target.kind = inv::Target::Kind::Pose;
  first.target.pose = P;
  inv::Motion world = first;
  world.line = 4;
  world.world = true;
  world.world_pose = P;
  world.target.pose.translation().z() -= 2;
  const auto p = handmade("move trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\ncarriage 2\nenable worldframe\n"
                          "move trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\nsync\nprint here\n",
                          {first, carriage_to(2, 2, 1), world});
  const inv::RunResult ok = inv::run_program(upsarm(), p, {});
  EXPECT_EQ(ok.violations, 0) << (ok.kept.empty() ? "" : ok.kept[0].text());
  EXPECT_EQ(ok.end, inv::RunResult::End::Completed);
  EXPECT_EQ(ok.ran.at("carriage"), 1);
  // The same program in the base frame: the TCP 2 in higher in the world than it was.
  auto base = p;
  base.text = "move trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\ncarriage 2\ndisable worldframe\n"
              "move trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\nsync\nprint here\n";
  base.motions[2].target.pose = P;
  const inv::RunResult moved = inv::run_program(upsarm(), base, {});
  EXPECT_TRUE(moved.violation_kinds.count("world pose")) << inv::signature(moved);
  EXPECT_TRUE(moved.violation_kinds.count("world pose kept")) << inv::signature(moved);
  EXPECT_FALSE(moved.violation_kinds.count("end")) << inv::signature(moved);
}

TEST(Harness, AStopInTheMiddleOfACarriageMoveRampsItDownWithinItsLimits) {
  const auto p = handmade("carriage 6\nsync\nprint here\n", {carriage_to(1, 6, 1)});
  inv::Schedule s;
  s.events.push_back({inv::Event::Action::Stop, 1, 40});   // 40 set points into the move: at speed
  const inv::RunResult r = inv::run_program(upsarm(), p, s);
  EXPECT_EQ(r.violations, 0) << (r.kept.empty() ? "" : r.kept[0].text());
  EXPECT_EQ(r.end, inv::RunResult::End::Stopped);
  EXPECT_GT(r.ramp_set_points, 5);
}

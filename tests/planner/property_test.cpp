// Property tests of the whole planner: random programs (point-to-point moves to random
// targets with random modal settings; lines, arcs and splines of the TCP; blended and not;
// square and sinusoidal ramps; cubic and quintic blends) on the UPSarm and on a D-H robot
// (the PUMA 560), every tick of each timeline checked by the oracle of oracle.hpp (not by
// plan::Limits), plus, at every boundary between pieces, continuity of position and velocity,
// and every segment that comes to rest ending exactly on its target.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>

#include "oracle.hpp"
#include "programs.hpp"
#include "test_scale.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

double tick_of(const kin::Robot& r) { return r.info().timing.tick_ms / 1000.0; }

// Where the target of a command says the arm must be, compared in the target's own space.
double distance_to_target(const kin::Robot& robot, const plan::MotionCommand& c, const kin::Vec& q) {
  kin::Vec phi(robot.num_joints());
  if (!robot.direct(q, phi)) return 1e9;
  if (c.single) {
    const plan::SingleAxis& a = *c.single;
    if (a.space == kin::Space::Actuator) return std::abs(q[a.index] - a.value);
    return std::abs(phi[a.index] - a.value);
  }
  const kin::Position& p = c.points.back();
  if (c.kind != plan::MotionKind::PointToPoint) {   // a path reaches the pose (its own redundancy resolution)
    kin::Pose want;
    if (!robot.to_pose(p, want)) return 1e9;
    const kin::Pose T = robot.forward(phi);
    return std::max((T.translation() - want.translation()).norm(), (T.linear() - want.linear()).norm());
  }
  switch (p.space) {
    case kin::Space::Actuator: return (q - p.values).cwiseAbs().maxCoeff();
    case kin::Space::Joint: return (phi - p.values).cwiseAbs().maxCoeff();
    case kin::Space::Cartesian: {
      const kin::Pose T = robot.forward(phi);
      return std::max((T.translation() - p.pose.translation()).norm(), (T.linear() - p.pose.linear()).norm());
    }
  }
  return 1e9;
}

struct Totals {
  long segments = 0, refused = 0, blends = 0, quintic = 0, cartesian = 0, ticks = 0, rests = 0;
  std::map<std::string, int> failures;
  std::vector<std::string> examples;
  void fail(const std::string& what, const std::string& detail) {
    if (failures[what]++ < 3) examples.push_back(what + ": " + detail);
  }
  std::string report() const {
    std::string s;
    for (const auto& [k, n] : failures) s += "\n  " + k + ": " + std::to_string(n);
    for (const auto& e : examples) s += "\n    " + e;
    return s;
  }
};

// Continuity of q and q̇ where one piece of the timeline hands over to the next: the end of
// a segment's own time and the start of its transition, the end of the transition and the
// start of the next segment's slew, or rest between two unblended segments.
void check_boundaries(const plan::Timeline& tl, Totals& t, const std::string& where) {
  const auto& segs = tl.segments();
  const double T = tl.tick_seconds();
  kin::Vec q, qd, qdd, bq, bqd, bqdd;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const plan::Segment& s = segs[i];
    if (s.blend_out.ticks > 0) {
      ASSERT_LT(i + 1, segs.size());
      const plan::Segment& n = segs[i + 1];
      ASSERT_TRUE(n.blended_in);
      // The transition starts at the end of s's slew (later inside its deceleration with a
      // blend zone) and ends at n's blend_in_at (the start of its slew, or earlier).
      s.eval(static_cast<double>(s.blend_out.start_tick - s.start_tick) * T, q, qd, qdd, true);
      s.blend_out.eval(0, bq, bqd, bqdd);
      if ((q - bq).cwiseAbs().maxCoeff() > 1e-9 || (qd - bqd).cwiseAbs().maxCoeff() > 1e-9)
        t.fail("discontinuity into a transition", where + " segment " + std::to_string(s.index));
      n.eval(n.blend_in_at * T, q, qd, qdd);
      s.blend_out.eval(s.blend_out.duration, bq, bqd, bqdd);
      if ((q - bq).cwiseAbs().maxCoeff() > 1e-9 || (qd - bqd).cwiseAbs().maxCoeff() > 1e-9)
        t.fail("discontinuity out of a transition", where + " segment " + std::to_string(n.index));
      // The timeline's own samples agree on both sides of each join (fractional times).
      for (double b : {static_cast<double>(s.blend_out.start_tick), static_cast<double>(n.start_tick + n.blend_in_at)}) {
        const plan::Setpoint l = tl.sample(b - 1e-7), r = tl.sample(b);
        if ((l.q - r.q).cwiseAbs().maxCoeff() > 1e-6 || (l.qd - r.qd).cwiseAbs().maxCoeff() > 1e-4)
          t.fail("sampled discontinuity at a join", where + " tick " + std::to_string(b));
      }
    } else {
      s.eval(s.law.duration(), q, qd, qdd);
      if (q != s.q1 || qd.norm() != 0)
        t.fail("segment does not end at rest on q1", where + " segment " + std::to_string(s.index) + " " +
                                                         std::string(plan::motion_word(s.kind)) + " |q - q1| " +
                                                         std::to_string((q - s.q1).norm()) + " |qd| " + std::to_string(qd.norm()));
      if (i + 1 < segs.size()) {
        const plan::Segment& n = segs[i + 1];
        if (n.blended_in) t.fail("blended in without a transition", where);
        if (n.q0 != s.q1) t.fail("next segment starts elsewhere", where + " segment " + std::to_string(n.index));
        if (n.start_tick < s.end_tick()) t.fail("segments overlap", where + " segment " + std::to_string(n.index));
        n.eval(0, q, qd, qdd);
        if (q != n.q0 || qd.norm() != 0) t.fail("segment does not start at rest on q0", where + " segment " + std::to_string(n.index));
      }
    }
  }
}

// One random program of `length` commands from `start`, checked entirely.
void run_program(const kin::Robot& robot, unsigned seed, int length, const test::ProgramMix& mix, const kin::Vec& start,
                 Totals& t) {
  test::ProgramGenerator gen(robot, seed, mix);
  plan::Timeline tl(robot, start);
  test::Oracle oracle(robot, tick_of(robot));
  struct Done {
    plan::MotionCommand cmd;
    int index;
  };
  std::vector<Done> done;
  for (int n = 0; n < length; ++n) {
    const plan::MotionCommand c = gen.next(tl.end_q(), n + 1);
    plan::Segment seg;
    try {
      seg = plan::plan(robot, c, tl.end_q());
    } catch (const plan::PlanError& e) {
      ++t.refused;
      if (std::getenv("UPS_PROPERTY_REASONS")) {   // set it to see why commands were refused
        std::string w = e.what();
        for (char& ch : w) if (ch >= '0' && ch <= '9') ch = '#';
        std::cerr << "REFUSED " << w.substr(0, 90) << "\n";
      }
      if (e.loc.line != n + 1) t.fail("error without its line", e.what());
      if (std::string(e.what()).empty()) t.fail("error without a message", "");
      continue;
    }
    const plan::Segment& s = tl.attach(std::move(seg), 0);
    oracle.modal[s.index] = c.modal;
    done.push_back({c, s.index});
    ++t.segments;
    if (s.blended_in) {
      ++t.blends;
      if (tl.segments()[tl.segments().size() - 2].blend_out.order == 5) ++t.quintic;
    }
    if (c.kind != plan::MotionKind::PointToPoint) ++t.cartesian;
  }
  const std::string where = "seed " + std::to_string(seed);
  const long end = tl.end_tick();
  t.ticks += end + 2;
  if (auto v = oracle.run([&](long k) { return tl.sample(k); }, 0, end + 1)) {
    const plan::Setpoint sp = tl.sample(v->tick);
    t.fail(v->what, where + ": " + v->text() + (sp.blending ? " (transition)" : "") + " segment " + std::to_string(sp.segment));
  }
  check_boundaries(tl, t, where);
  // A transition with a blend zone keeps every tick's TCP within the zone of the corner.
  for (const plan::Segment& s : tl.segments()) {
    if (s.blend_out.ticks == 0 || !std::isfinite(s.blend_zone)) continue;
    kin::Vec phi(robot.num_joints());
    if (!robot.direct(s.q1, phi)) continue;
    const Eigen::Vector3d corner = robot.forward(phi).translation();
    for (long k = s.blend_out.start_tick; k < s.blend_out.start_tick + s.blend_out.ticks; ++k) {
      if (!robot.direct(tl.sample(k).q, phi)) continue;
      const double d = (robot.forward(phi).translation() - corner).norm();
      if (d > s.blend_zone * (1 + 1e-9) + 1e-9)
        t.fail("transition leaves its blend zone", where + ": " + std::to_string(d) + " in against " + std::to_string(s.blend_zone));
    }
  }
  // Every segment that comes to rest ends on its target; the last one always does.
  for (const Done& d : done) {
    const auto& segs = tl.segments();
    const plan::Segment* s = nullptr;
    for (const auto& x : segs)
      if (x.index == d.index) s = &x;
    ASSERT_NE(s, nullptr);
    if (s->blend_out.ticks > 0) continue;
    ++t.rests;
    const plan::Setpoint sp = tl.sample(s->end_tick());
    if (sp.qd.norm() != 0) t.fail("not at rest at the end", where);
    const double miss = distance_to_target(robot, d.cmd, sp.q);
    if (!(miss <= 1e-9)) t.fail("end off the target", where + " segment " + std::to_string(d.index) + ": " + std::to_string(miss));
  }
  if (!done.empty() && tl.segments().back().blend_out.ticks != 0) t.fail("last segment blends out", where);
}

}  // namespace

TEST(Property, RandomProgramsOnTheUpsArm) {
  auto robot = kin::default_robot();
  test::ProgramMix mix;
  mix.trans_target = 0.5;
  mix.retracted = 0.2;
  Totals t;
  for (unsigned seed = 1, last = test::scaled(700); seed <= last; ++seed) run_program(*robot, seed, 6, mix, robot->home(), t);
  std::cout << "UPSarm: " << t.segments << " segments (" << t.cartesian << " Cartesian, " << t.blends << " blended, "
            << t.quintic << " quintic), " << t.refused << " refused, " << t.ticks << " ticks\n";
  EXPECT_TRUE(t.failures.empty()) << t.report();
  EXPECT_GT(t.segments, test::share(1400));
  EXPECT_GT(t.cartesian, test::share(450));
  EXPECT_GT(t.blends, test::share(350));
  EXPECT_GT(t.quintic, test::share(80));
}

TEST(Property, RandomLinesAroundListing2sF) {
  // Cartesian paths from a pose in the middle of the work (Listing 2's F), where most are
  // reachable: lines, arcs and splines, blended and not.
  auto robot = kin::default_robot();
  kin::Vec F(10), q(10);
  F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
  ASSERT_TRUE(robot->indirect(F, q));
  test::ProgramMix mix;
  mix.p2p = 0.1, mix.single = 0.05, mix.line = 0.45, mix.arc = 0.2, mix.spline = 0.2;
  mix.trans_target = 1;
  Totals t;
  for (unsigned seed = 1, last = test::scaled(200); seed <= last; ++seed) run_program(*robot, 1000 + seed, 5, mix, q, t);
  std::cout << "UPSarm from F: " << t.segments << " segments (" << t.cartesian << " Cartesian, " << t.blends
            << " blended), " << t.refused << " refused, " << t.ticks << " ticks\n";
  EXPECT_TRUE(t.failures.empty()) << t.report();
  EXPECT_GT(t.cartesian, test::share(300));
  EXPECT_GT(t.blends, test::share(100));
}

TEST(Property, RandomTimeOptimalProgramsAroundListing2sF) {
  // enable timeoptimal (most commands), tool speeds and blend zones mixed into random programs
  // of paths and moves from Listing 2's F: every tick within every limit (the oracle), the
  // boundaries continuous, every rest on its target, every zoned transition inside its zone.
  auto robot = kin::default_robot();
  kin::Vec F(10), q(10);
  F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
  ASSERT_TRUE(robot->indirect(F, q));
  test::ProgramMix mix;
  mix.p2p = 0.25, mix.single = 0.05, mix.line = 0.35, mix.arc = 0.15, mix.spline = 0.2;
  mix.trans_target = 1;
  mix.time_optimal = 0.8, mix.tool_speed = 0.3, mix.zone = 0.3;
  Totals t;
  const unsigned seeds = std::getenv("UPS_PROPERTY_LONG") ? 30000 : 25;
  for (unsigned seed = 1, last = test::scaled(seeds); seed <= last; ++seed) run_program(*robot, 5000 + seed, 5, mix, q, t);
  std::cout << "UPSarm from F, timeoptimal: " << t.segments << " segments (" << t.cartesian << " Cartesian, " << t.blends
            << " blended), " << t.refused << " refused, " << t.ticks << " ticks\n";
  EXPECT_TRUE(t.failures.empty()) << t.report();
  EXPECT_GT(t.cartesian, test::share(seeds));
  EXPECT_GT(t.blends, test::share(seeds / 4));
}

TEST(Property, RandomProgramsOnAPuma560) {
  // A generic D-H robot; its numeric inverse has a wall-clock deadline, so under load a pose
  // may be refused as not converged: refusals vary, every accepted motion must be right.
  auto robot = kin::load_robot_file(std::string(UPS_SOURCE_DIR) + "/examples/robots/puma560.toml");
  test::ProgramMix mix;
  mix.trans_target = 0.3;
  mix.reach = 6;
  Totals t;
  kin::Vec start = robot->home();
  for (unsigned seed = 1, last = test::scaled(200); seed <= last; ++seed) run_program(*robot, seed, 6, mix, start, t);
  std::cout << "PUMA 560: " << t.segments << " segments (" << t.cartesian << " Cartesian, " << t.blends << " blended), "
            << t.refused << " refused, " << t.ticks << " ticks\n";
  EXPECT_TRUE(t.failures.empty()) << t.report();
  EXPECT_GT(t.segments, test::share(300));
  EXPECT_GT(t.cartesian, test::share(50));
}

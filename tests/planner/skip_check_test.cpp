// The checks with proven step bounds (planner/src/skip_check.hpp) against the dense walk that
// evaluates every tick: on random segments that often hit a limit (targets at and beyond the
// joint limits, a workspace box and an obstacle placed across the arm's reach, programmed
// fractions checked against tighter ones), both must find the same first violation (tick,
// kind, axis) or none; and inside every interval of ticks the fast walk proved without
// evaluating it, points between the ticks keep the joint limits, the workspace and the
// obstacles too (the bounds are of the continuous motion, not only of its ticks).
//
// CTest runs a quick size (test::scaled of it under the sanitizer tree); UPS_SKIP_CHECK_LONG=N
// runs N segments per robot (the figure in docs/planner.md: 10⁵).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>
#include <random>
#include <string>

#include "skip_check.hpp"
#include "test_scale.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {

// The UPSarm with a tighter workspace box and an obstacle across its reach from home, so that
// random moves meet both often.
const kin::Robot& boxed_upsarm() {
  static const std::unique_ptr<kin::Robot> r = [] {
    std::string t(kin::default_robot_toml());
    const std::string from = "min = [-20.0, -51.0, -24.0]\nmax = [150.0, 51.0, 86.0]";
    const auto at = t.find(from);
    if (at == std::string::npos) throw std::runtime_error("the default robot's workspace moved");
    t.replace(at, from.size(), "min = [0.0, -45.0, -20.0]\nmax = [130.0, 45.0, 80.0]");
    t += "\n[[obstacles]]\nname = \"post\"\nmin = [55.0, -25.0, 0.0]\nmax = [75.0, -5.0, 30.0]\n";
    return kin::parse_robot(t, "boxed-upsarm");
  }();
  return *r;
}

const kin::Robot& puma() {
  static const std::unique_ptr<kin::Robot> r = [] {
    std::string t;
    {
      const std::string path = std::string(UPS_SOURCE_DIR) + "/examples/robots/puma560.toml";
      FILE* f = std::fopen(path.c_str(), "rb");
      if (!f) throw std::runtime_error("no " + path);
      char buf[4096];
      std::size_t n;
      while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) t.append(buf, n);
      std::fclose(f);
    }
    t += "\n[[obstacles]]\nname = \"post\"\nmin = [10.0, -6.0, -10.0]\nmax = [16.0, 6.0, 30.0]\n";
    return kin::parse_robot(t, "puma-post");
  }();
  return *r;
}

// §4.1's phases for the move (the planner's time_law, repeated: the test builds segments the
// planner would refuse).
plan::TimeLaw law_for(const kin::Robot& robot, const plan::Modal& m, const kin::Vec& d) {
  plan::TimeLaw law;
  law.tick = robot.info().timing.tick_ms / 1000.0;
  law.accel_profile = m.accel_profile;
  law.decel_profile = m.decel_profile;
  double ta = 0, ts = 0, td = 0;
  for (int i = 0; i < d.size(); ++i) {
    if (!(std::abs(d[i]) > 1e-12)) continue;
    const auto& a = robot.info().actuators[i];
    const plan::AxisTimes t = plan::axis_times(std::abs(d[i]), m.speed * a.vmax, m.acceleration * a.amax,
                                               m.deceleration * a.dmax, m.accel_profile, m.decel_profile);
    ta = std::max(ta, t.accel), ts = std::max(ts, t.slew), td = std::max(td, t.decel);
  }
  auto ticks = [&](double s) { return s > 0 ? static_cast<int>(std::ceil(s / law.tick * (1 - 1e-12))) : 0; };
  law.accel_ticks = ticks(ta), law.slew_ticks = ticks(ts), law.decel_ticks = ticks(td);
  return law;
}

struct Gen {
  const kin::Robot& robot;
  std::mt19937_64 rng;
  double u(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  bool coin(double p) { return u(0, 1) < p; }

  // A configuration: random joints, some of them at, near or just beyond a limit.
  kin::Vec configuration() {
    const auto& js = robot.info().joints;
    for (int tries = 0; tries < 20; ++tries) {
      kin::Vec phi(robot.num_joints());
      for (int j = 0; j < phi.size(); ++j) {
        const double lo = js[j].min, hi = js[j].max, w = hi - lo;
        if (coin(0.2)) {
          const double edge = coin(0.5) ? lo : hi, into = coin(0.5) ? 1 : -1;
          phi[j] = edge + (edge == lo ? into : -into) * (coin(0.3) ? 0.0 : u(0, 0.03) * w);
        } else {
          phi[j] = u(lo + 0.05 * w, hi - 0.05 * w);
        }
      }
      kin::Vec q;
      if (!robot.indirect(phi, q)) continue;
      robot.info();
      bool inside = true;
      for (int i = 0; i < q.size(); ++i) {
        const auto& a = robot.info().actuators[i];
        if (q[i] < a.min || q[i] > a.max) inside = coin(0.1) && inside;   // rarely beyond a travel
      }
      if (inside) return q;
    }
    return robot.home();
  }

  plan::Modal modal() {
    plan::Modal m = plan::Modal::defaults(robot.info());
    m.speed = coin(0.3) ? 1.0 : u(0.05, 1);
    m.acceleration = coin(0.3) ? 1.0 : u(0.05, 1);
    m.deceleration = coin(0.3) ? 1.0 : u(0.05, 1);
    m.accel_profile = coin(0.5) ? plan::Profile::Square : plan::Profile::Sinusoidal;
    m.decel_profile = coin(0.5) ? plan::Profile::Square : plan::Profile::Sinusoidal;
    return m;
  }

  plan::Segment point_to_point(plan::Modal& m) {
    plan::Segment s;
    s.kind = plan::MotionKind::PointToPoint;
    s.q0 = configuration();
    if (coin(0.3)) {   // a short move from there, or one axis only
      s.q1 = s.q0;
      const int n = static_cast<int>(s.q0.size());
      const int i = std::uniform_int_distribution<int>(0, n - 1)(rng);
      const auto& a = robot.info().actuators[i];
      s.q1[i] = std::clamp(s.q0[i] + u(-0.2, 0.2) * (a.max - a.min), a.min, a.max);
      if (coin(0.5))
        for (int j = 0; j < n; ++j) {
          const auto& b = robot.info().actuators[j];
          s.q1[j] = std::clamp(s.q1[j] + u(-0.03, 0.03) * (b.max - b.min), b.min, b.max);
        }
    } else {
      s.q1 = configuration();
    }
    s.law = law_for(robot, m, s.q1 - s.q0);
    s.c0 = s.c1 = plan::carriage_home(robot);
    return s;
  }
};

struct Tally {
  long segments = 0, violations = 0, dense = 0, anchors = 0, ticks = 0, between = 0, mismatches = 0;
  std::map<std::string, long> kinds;
  std::vector<std::string> examples;
};

const char* kind_name(plan::Violation::Kind k) {
  using K = plan::Violation::Kind;
  switch (k) {
    case K::Position: return "position";
    case K::Velocity: return "velocity";
    case K::Acceleration: return "acceleration";
    case K::Deceleration: return "deceleration";
    case K::VelocityStep: return "velocity step";
    case K::PositionStep: return "position step";
    case K::Joint: return "joint";
    case K::Kinematics: return "kinematics";
    case K::Workspace: return "workspace";
    case K::Obstacle: return "obstacle";
  }
  return "?";
}

// The fast walk against the dense one on one segment; and the points between the ticks of
// every interval it proved (`between` of them inside each tick).
void compare(const kin::Robot& robot, const plan::Segment& seg, const plan::Limits& limits, int between, Tally& t) {
  plan::SkipStats st;
  st.keep_intervals = true;
  const auto fast = plan::check_ticks_fast(seg, limits, &st);
  const auto dense = plan::check_ticks_dense(seg, limits);
  ++t.segments;
  t.anchors += st.anchors;
  t.ticks += seg.law.total_ticks() + 1;
  if (st.dense) ++t.dense;
  const bool same = fast.has_value() == dense.has_value() &&
                    (!fast || (fast->index == dense->index && fast->kind == dense->kind && fast->axis == dense->axis));
  if (!same) {
    ++t.mismatches;
    if (t.examples.size() < 5)
      t.examples.push_back("fast " + (fast ? std::string(kind_name(fast->kind)) + " at tick " + std::to_string(fast->index) + " axis " + std::to_string(fast->axis) : std::string("none")) +
                           ", dense " + (dense ? std::string(kind_name(dense->kind)) + " at tick " + std::to_string(dense->index) + " axis " + std::to_string(dense->axis) : std::string("none")) +
                           " (" + std::to_string(seg.law.total_ticks()) + " ticks)");
  }
  if (dense) {
    ++t.violations;
    ++t.kinds[kind_name(dense->kind)];
  }
  // Between the ticks of the proven intervals: joints, workspace, obstacles.
  const auto& info = robot.info();
  kin::Vec q, qd, qdd, phi, seed;
  for (const auto& interval : st.proven) {
    const auto k = interval.first, m = interval.second;   // (clang before 16 cannot capture a binding)
    bool seeded = false;
    for (int j = k * between; j <= m * between; ++j) {
      if (j % between == 0) continue;
      seg.eval(static_cast<double>(j) / between * seg.law.tick, q, qd, qdd);
      ++t.between;
      auto bad = [&](const std::string& what) {
        ++t.mismatches;
        if (t.examples.size() < 5)
          t.examples.push_back(what + " between the ticks of the proven interval [" + std::to_string(k) + ", " +
                               std::to_string(m) + "] at " + std::to_string(static_cast<double>(j) / between));
      };
      if (!robot.direct(q, phi, seeded ? &seed : nullptr)) {
        bad("no configuration");
        break;
      }
      seed = phi;
      seeded = true;
      if (robot.joint_out_of_limits(phi, plan::Limits::kJointTolerance) >= 0) bad("a joint limit");
      if (info.workspace || !info.obstacles.empty()) {
        Eigen::Vector3d p = robot.forward(phi).translation();
        p.z() += seg.c0;
        if (info.workspace && !info.workspace->contains(p, plan::Limits::kSpaceTolerance)) bad("the workspace");
        for (const auto& b : info.obstacles)
          if (b.contains(p)) bad("an obstacle");
      }
    }
  }
}

long long_mode() {
  const char* e = std::getenv("UPS_SKIP_CHECK_LONG");
  return e ? std::atol(e) : 0;
}

void run(const kin::Robot& robot, unsigned seed, long count, int between, Tally& t) {
  Gen g{robot, std::mt19937_64(seed)};
  const plan::Limits absolute(robot);
  for (long s = 0; s < count; ++s) {
    plan::Modal m = g.modal();
    const plan::Segment seg = g.point_to_point(m);
    if (seg.law.total_ticks() == 0) continue;
    // Mostly the fractions the law was timed with; sometimes tighter ones, so that the
    // actuator rules fail as well.
    const double f = g.coin(0.1) ? g.u(0.8, 1.0) : 1.0;
    compare(robot, seg, absolute.scaled(m.speed * f, m.acceleration * f, m.deceleration * (g.coin(0.5) ? f : 1.0)),
            between, t);
  }
}

void report(const char* name, const Tally& t) {
  std::cout << name << ": " << t.segments << " segments, " << t.violations << " with a violation (";
  for (const auto& [k, n] : t.kinds) std::cout << k << " " << n << ", ";
  std::cout << "), " << t.dense << " walked densely, " << t.anchors << " anchors for " << t.ticks << " ticks, "
            << t.between << " points between ticks checked\n";
  for (const auto& e : t.examples) std::cout << "  " << e << "\n";
}

}  // namespace

TEST(SkipCheck, FindsTheDenseWalksFirstViolationOnTheUpsArm) {
  const long n = long_mode() > 0 ? long_mode() : static_cast<long>(test::scaled(300));
  Tally t;
  run(boxed_upsarm(), 20261218, n, long_mode() > 0 ? 4 : 2, t);
  report("UPSarm, boxed", t);
  EXPECT_EQ(t.mismatches, 0);
  // The random segments hit the limits the bounds are about, often.
  EXPECT_GT(t.kinds["joint"], test::share(300) * 0.1);
  EXPECT_GT(t.kinds["workspace"], test::share(300) * 0.05);
  EXPECT_GT(t.kinds["obstacle"], 0);
  EXPECT_GT(t.between, 0);
  EXPECT_LT(t.anchors, t.ticks / 4);   // and the walk skips most ticks
}

TEST(SkipCheck, FindsTheDenseWalksFirstViolationOnTheShippedUpsArm) {
  const long n = long_mode() > 0 ? long_mode() : static_cast<long>(test::scaled(100));
  Tally t;
  run(*kin::default_robot(), 7, n, long_mode() > 0 ? 4 : 2, t);
  report("UPSarm", t);
  EXPECT_EQ(t.mismatches, 0);
  EXPECT_GT(t.kinds["joint"], 0);
}

TEST(SkipCheck, FindsTheDenseWalksFirstViolationOnThePuma) {
  const long n = long_mode() > 0 ? long_mode() : static_cast<long>(test::scaled(150));
  Tally t;
  run(puma(), 11, n, long_mode() > 0 ? 4 : 2, t);
  report("PUMA 560, post", t);
  EXPECT_EQ(t.mismatches, 0);
  EXPECT_GT(t.kinds["joint"] + t.kinds["position"], 0);
  EXPECT_GT(t.kinds["obstacle"] + t.kinds["workspace"], 0);
}

// What the bounds do not cover is walked tick by tick: Cartesian paths and time-optimal moves.
TEST(SkipCheck, PathsAndTimeOptimalMovesAreWalkedDensely) {
  auto robot = kin::default_robot();
  kin::Vec home(10);   // Listing 2's E
  home << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
  kin::Vec phi;
  ASSERT_TRUE(robot->direct(home, phi));
  kin::Pose T = robot->forward(phi);
  plan::MotionCommand line;
  line.kind = plan::MotionKind::Line;
  T.translation() += Eigen::Vector3d(0, 2, -2);
  line.points.push_back(kin::Position::trans(T));
  line.modal = plan::Modal::defaults(robot->info());
  plan::MotionCommand fast = line;
  fast.kind = plan::MotionKind::PointToPoint;
  kin::Vec q1(10);
  q1 << 8.0, 7.0, 58.5, 0.0, 0.0, 4.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
  fast.points[0] = kin::Position::actuator(q1);
  fast.modal.time_optimal = true;
  for (const plan::MotionCommand& c : {line, fast}) {
    const plan::Segment seg = plan::plan(*robot, c, home);
    const plan::Limits lim = plan::Limits(*robot).scaled(c.modal);
    plan::SkipStats st;
    EXPECT_FALSE(plan::check_ticks_fast(seg, lim, &st).has_value());
    EXPECT_TRUE(st.dense);
    // tighter limits: the same violation either way
    const plan::Limits tight = plan::Limits(*robot).scaled(c.modal.speed * 0.5, c.modal.acceleration, c.modal.deceleration);
    const auto a = plan::check_ticks_fast(seg, tight), b = plan::check_ticks_dense(seg, tight);
    ASSERT_TRUE(a && b);
    EXPECT_EQ(a->index, b->index);
    EXPECT_EQ(a->kind, b->kind);
  }
}

// Listing 1's segments are proven with a handful of evaluations, and their tick counts stay.
TEST(SkipCheck, AMoveFarFromEveryLimitNeedsFewEvaluations) {
  auto robot = kin::default_robot();
  kin::Vec q1 = robot->home();
  for (int i = 0; i < q1.size(); ++i) {
    const auto& a = robot->info().actuators[i];
    q1[i] = a.home + 0.35 * (a.max - a.home);
  }
  plan::MotionCommand c;
  c.points.push_back(kin::Position::actuator(q1));
  c.modal = plan::Modal::defaults(robot->info());
  const plan::Segment seg = plan::plan(*robot, c, robot->home());
  plan::SkipStats st;
  EXPECT_FALSE(plan::check_ticks_fast(seg, plan::Limits(*robot).scaled(c.modal), &st).has_value());
  EXPECT_FALSE(st.dense);
  std::cout << seg.law.total_ticks() + 1 << " ticks, " << st.anchors << " evaluated\n";
  EXPECT_LT(st.anchors, (seg.law.total_ticks() + 1) / 10);
}

// The kinematics' enclosures themselves (kin::Robot::direct_enclosure_line and the box's
// direct_enclosure): on random short segments of the UPSarm from random anchors, every point
// along the segment, solved by the direct map seeded point to point from the anchor, lies in
// the enclosure whenever one is given; and one is given often (the bound is not vacuous).
TEST(SkipCheck, TheEnclosuresHoldWhatTheDirectMapReturns) {
  auto robot = kin::default_robot();
  Gen g{*robot, std::mt19937_64(99)};
  const int n = static_cast<int>(test::scaled(1500));
  int given_line = 0, given_box = 0, outside = 0;
  kin::Vec phia, phi, plo, phh, seed;
  for (int s = 0; s < n; ++s) {
    const kin::Vec qa = g.configuration();
    kin::Vec qb = qa;
    const double f = g.u(0, 0.08);
    for (int i = 0; i < qb.size(); ++i) {
      const auto& a = robot->info().actuators[i];
      qb[i] = std::clamp(qa[i] + g.u(-f, f) * (a.max - a.min), a.min, a.max);
    }
    if (!robot->direct(qa, phia)) continue;
    for (int box = 0; box < 2; ++box) {
      const bool ok = box ? robot->direct_enclosure(qa, phia, qa.cwiseMin(qb), qa.cwiseMax(qb), plo, phh)
                          : robot->direct_enclosure_line(qa, phia, qb, plo, phh);
      if (!ok) continue;
      ++(box ? given_box : given_line);
      seed = phia;
      for (int k = 1; k <= 16; ++k) {
        const kin::Vec q = qa + (qb - qa) * (k / 16.0);
        ASSERT_TRUE(robot->direct(q, phi, &seed));
        seed = phi;
        for (int j = 0; j < phi.size(); ++j)
          if (!(phi[j] >= plo[j] && phi[j] <= phh[j])) ++outside;
      }
    }
  }
  std::cout << given_line << " line and " << given_box << " box enclosures of " << n << " segments\n";
  EXPECT_EQ(outside, 0);
  EXPECT_GT(given_line, n / 4);
  EXPECT_GT(given_box, n / 10);
}

// The enclosure between two evaluated ends (kin::Robot::direct_enclosure_between, the
// UPSarm's wrist by its certificate): on random segments of every length between random
// configurations, the direct map walked from one end to the other, seeded point to point,
// stays inside the enclosure and each joint varies along the walk by no more than its bound;
// the far end it reaches is the one evaluated on its own (no other branch in the region);
// and an enclosure is given often, also for long moves.
TEST(SkipCheck, TheEnclosureBetweenTwoEndsHoldsTheBranchAndItsVariation) {
  auto robot = kin::default_robot();
  Gen g{*robot, std::mt19937_64(4242)};
  const int n = static_cast<int>(test::scaled(400));
  int given = 0, given_long = 0, outside = 0, over = 0, other_end = 0;
  kin::Vec phia, phib, phi, seed, plo, phh, tv;
  // The direct map walked from qa to qb, seeded point to point, against the enclosure.
  auto walk = [&](const kin::Vec& qa, const kin::Vec& qb) {
    seed = phia;
    kin::Vec var = kin::Vec::Zero(10);
    for (int k = 1; k <= 256; ++k) {
      const kin::Vec q = qa + (qb - qa) * (k / 256.0);
      ASSERT_TRUE(robot->direct(q, phi, &seed));
      var += (phi - seed).cwiseAbs();
      seed = phi;
      for (int j = 0; j < phi.size(); ++j)
        if (!(phi[j] >= plo[j] && phi[j] <= phh[j])) ++outside;
    }
    for (int j = 0; j < 10; ++j)
      if (!(var[j] <= tv[j])) ++over;
    if ((phi - phib).cwiseAbs().maxCoeff() > 1e-8) ++other_end;
  };
  for (int s = 0; s < n; ++s) {
    const kin::Vec qa = g.configuration();
    kin::Vec qb = g.configuration();
    if (g.coin(0.5)) qb = qa + (qb - qa) * g.u(0, 0.3);   // shorter ones too
    if (!robot->direct(qa, phia) || !robot->direct(qb, phib)) continue;
    if (!robot->direct_enclosure_between(qa, phia, qb, phib, plo, phh, tv)) continue;
    ++given;
    if ((phib.tail(2) - phia.tail(2)).cwiseAbs().maxCoeff() > 0.12) ++given_long;
    walk(qa, qb);
  }
  // Long moves of the wrist from home: both links lengthened together (φ10 turns), one
  // against the other (φ9 turns), with φ8 turning too.
  const double moves[][3] = {{0.1, 1.2, 0.8}, {-0.1, -0.8, 0.8}, {0.15, 1.7, 1.7}, {0.05, -1.0, -0.5}};
  for (const auto& m : moves) {
    const kin::Vec qa = robot->home();
    kin::Vec qb = qa;
    qb[7] += m[0], qb[8] += m[1], qb[9] += m[2];
    ASSERT_TRUE(robot->direct(qa, phia) && robot->direct(qb, phib));
    ASSERT_TRUE(robot->direct_enclosure_between(qa, phia, qb, phib, plo, phh, tv)) << m[0] << " " << m[1] << " " << m[2];
    ++given;
    if ((phib.tail(2) - phia.tail(2)).cwiseAbs().maxCoeff() > 0.12) ++given_long;
    walk(qa, qb);
  }
  std::cout << given << " enclosures between two ends of " << n << " random segments and 4 long ones, " << given_long
            << " with the wrist turning more than 0.12 rad (7 degrees)\n";
  EXPECT_EQ(outside, 0);
  EXPECT_EQ(over, 0);
  EXPECT_EQ(other_end, 0);
  EXPECT_GT(given, n / 10);
  EXPECT_GE(given_long, 4);   // the four long moves at least
}

// Reproducers of a review's findings: set points outside a limit that the planner sent. Each
// failed on the planner before plan::Limits (the first literally as the review wrote it, the
// others by the randomized searches kept here with their seeds); the oracle is oracle.hpp's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include "oracle.hpp"
#include "test_scale.hpp"
#include "programs.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

using namespace ups;

namespace {
const kin::Robot& upsarm() {
  static auto r = kin::default_robot();
  return *r;
}
double tick_of(const kin::Robot& r) { return r.info().timing.tick_ms / 1000.0; }
/// trans(rxyz(a, b, c), vect(x, y, z)) as the language writes it: degrees and inches.
kin::Position pose(double a, double b, double c, double x, double y, double z) {
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(a), kin::deg2rad(b), kin::deg2rad(c));
  T.translation() << x, y, z;
  return kin::Position::trans(T);
}

kin::Vec E() {
  kin::Vec q(10);
  q << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
  return q;
}
}  // namespace

// Finding 1: the C1 Hermite curve between the inverse-kinematics nodes of a line dipped below
// q4, q5, q6 = 0 (to −6e-6, −5e-6, −1.1e-5 in), a limit every node keeps.
TEST(Findings, LineFromEStaysInsideTheTelescopeLimits) {
  const kin::Robot& robot = upsarm();
  plan::Planner p(robot, robot.home());
  plan::Modal m = plan::Modal::defaults(robot.info());
  plan::MotionCommand c;
  c.modal = m;
  c.loc.line = 1;
  c.points = {kin::Position::actuator(E())};
  p.append(c);   // move actuator(5, 5, 64.5, 0, 0, 0, 1.2, 90, 9.8, 9.8)
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(2.811604), kin::deg2rad(-1.919544), kin::deg2rad(80.84881));
  T.translation() << 82.310225, -8.466959, 3.354831;
  c.kind = plan::MotionKind::Line;
  c.loc.line = 2;
  c.points = {kin::Position::trans(T)};
  const plan::Segment& s = p.append(c);   // moves trans(rxyz(2.811604, -1.919544, 80.84881), vect(82.310225, -8.466959, 3.354831))
  const auto& acts = robot.info().actuators;
  int outside = 0;
  double lowest[3] = {1e9, 1e9, 1e9};
  for (long k = s.start_tick; k <= s.end_tick(); ++k) {
    const plan::Setpoint sp = p.sample(k);
    for (int i = 0; i < 10; ++i)
      if (!(sp.q[i] >= acts[i].min && sp.q[i] <= acts[i].max)) ++outside;
    for (int i = 0; i < 3; ++i) lowest[i] = std::min(lowest[i], sp.q[3 + i]);
  }
  EXPECT_EQ(outside, 0) << "lowest q4, q5, q6: " << lowest[0] << ", " << lowest[1] << ", " << lowest[2] << " in";
  EXPECT_EQ(lowest[0], 0.0);   // the line starts at E, fully retracted: exactly on the limit, never past it
  EXPECT_EQ(lowest[1], 0.0);
  EXPECT_EQ(lowest[2], 0.0);
}

// ---- The randomized searches that found the others, kept with their seeds. ----

namespace {

struct SearchResult {
  int programs = 0, accepted = 0, blends = 0;
  std::vector<std::string> violations;   // the first violation of each program that has one
  std::vector<double> excess;            // |value − limit| of each
};

// `programs` random programs of `length` commands each (seeds 1..programs), each planned
// command appended to a fresh planner; the oracle walks every tick of each timeline.
SearchResult search(const kin::Robot& robot, const test::ProgramMix& mix, unsigned programs, int length,
                    const test::Oracle::Checks& checks, bool programmed, double slack = 0,
                    const std::function<bool(const plan::MotionCommand&, int)>& keep = nullptr) {
  SearchResult res;
  for (unsigned seed = 1, last = test::scaled(programs); seed <= last; ++seed) {
    test::ProgramGenerator gen(robot, seed, mix);
    plan::Planner p(robot, robot.home());
    test::Oracle oracle(robot, tick_of(robot));
    oracle.checks = checks;
    oracle.position_slack = slack;
    for (int n = 0, tries = 0; n < length && tries < 100 * length; ++tries) {
      plan::MotionCommand c = gen.next(p.end_q(), n + 1);
      if (keep && !keep(c, n)) continue;
      ++n;
      try {
        const auto& s = p.append(c);
        if (programmed) oracle.modal[s.index] = c.modal;
        ++res.accepted;
        if (s.blended_in) ++res.blends;
      } catch (const plan::PlanError&) {
      }
    }
    ++res.programs;
    if (auto v = oracle.run([&](long k) { return p.sample(k); }, 0, p.end_tick() + 1)) {
      const plan::Setpoint sp = p.sample(v->tick);
      std::string where = "seed " + std::to_string(seed) + ": " + v->text() + (sp.blending ? " (in a blend)" : "");
      for (const auto& sg : p.segments())
        if (sg.index == sp.segment) where += std::string(", segment ") + std::to_string(sg.index) + " " + std::string(plan::motion_word(sg.kind));
      res.violations.push_back(where);
      res.excess.push_back(std::abs(v->value - v->limit));
    }
  }
  return res;
}

std::string first_few(const std::vector<std::string>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size() && i < 5; ++i) s += "\n  " + v[i];
  return s;
}
// The five largest excursions.
std::string worst_few(const SearchResult& r) {
  std::vector<std::size_t> order(r.violations.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return r.excess[a] > r.excess[b]; });
  std::string s;
  for (std::size_t i = 0; i < order.size() && i < 5; ++i) s += "\n  " + r.violations[order[i]];
  return s;
}

}  // namespace

// Finding 2: blends next to Cartesian paths took set points outside an actuator's travel
// (found: q2 at −5.0004 in against −5 in a blend out of a `moves`; the review saw q6 at
// −0.032 in a blend into one). The old check looked at 65 samples of the blend, not at its
// ticks, with a tolerance of 1e-9.
TEST(Findings, BlendsNextToCartesianPathsStayInsideTheTravel) {
  test::ProgramMix mix;
  mix.continuous = 1;
  mix.trans_target = 1;
  mix.retracted = 0.5;
  mix.extreme = 0.5;
  test::Oracle::Checks positions{true, false, false, false, false, false};
  const SearchResult r = search(upsarm(), mix, 1500, 6, positions, false);
  EXPECT_GT(r.blends, test::share(1000));
  EXPECT_TRUE(r.violations.empty()) << r.violations.size() << " of " << r.programs << " programs; the largest:" << worst_few(r);
}

// Finding 3: a point-to-point blend took |q̇7| to 45.0008 deg/s against vmax 45. A random
// reversing pair on actuator 7, its second target bisected to the edge of what the planner
// accepts as a blend: at that edge no tick may be beyond the speed limit.
TEST(Findings, PointToPointBlendsStayWithinTheSpeedLimitAtEveryTick) {
  const kin::Robot& robot = upsarm();
  const auto& acts = robot.info().actuators;
  const int ax = 6;
  std::vector<std::string> bad;
  int edges = 0;
  for (unsigned seed = 1, last = test::scaled(200); seed <= last; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> U(0, 1);
    plan::Modal m1 = plan::Modal::defaults(robot.info()), m2 = m1;
    m1.continuous = m2.continuous = true;
    m1.speed = 1;
    m1.acceleration = 0.2 + 0.8 * U(rng);
    m1.deceleration = 0.02 + 0.3 * U(rng);
    m2.speed = 0.1 + 0.9 * U(rng);
    m2.acceleration = 0.2 + 0.8 * U(rng);
    m2.deceleration = 0.2 + 0.8 * U(rng);
    m1.quintic_blend = U(rng) < 0.3;
    const double x1 = acts[ax].max - 0.1 * U(rng);
    auto run = [&](double x2, plan::Planner& p) {
      plan::MotionCommand c;
      c.modal = m1;
      c.single = plan::SingleAxis{kin::Space::Actuator, ax, x1};
      p.append(c);
      c.modal = m2;
      c.single = plan::SingleAxis{kin::Space::Actuator, ax, x2};
      return p.append(c).blended_in;
    };
    double lo = x1 - 1e-3, hi = acts[ax].min;   // blended at lo, not at hi
    {
      plan::Planner a(robot, robot.home()), b(robot, robot.home());
      if (!run(lo, a) || run(hi, b)) continue;
    }
    ++edges;
    for (int it = 0; it < 60; ++it) {
      const double mid = (lo + hi) / 2;
      plan::Planner p(robot, robot.home());
      (run(mid, p) ? lo : hi) = mid;
    }
    plan::Planner p(robot, robot.home());
    run(lo, p);
    for (long k = 0; k <= p.end_tick(); ++k) {
      const plan::Setpoint sp = p.sample(k);
      if (std::abs(sp.qd[ax]) > acts[ax].vmax * (1 + test::kRelTol)) {
        bad.push_back("seed " + std::to_string(seed) + ": |qd7| = " + std::to_string(kin::rad2deg(std::abs(sp.qd[ax]))) +
                      " deg/s at tick " + std::to_string(k));
        break;
      }
    }
  }
  EXPECT_GT(edges, test::share(50));
  EXPECT_TRUE(bad.empty()) << bad.size() << " of " << edges << ":" << first_few(bad);
}

// Finding 4: on a `moves` line the change of velocity between two ticks implied more than
// the acceleration limit (found: q6 32.19 in/s² against 32, q3 58.1 against 57.3) while the
// sampled q̈ stayed inside. Lines at mostly full speed and acceleration, absolute limits.
TEST(Findings, LinesKeepTheChangeOfVelocityBetweenTicksWithinTheLimits) {
  test::ProgramMix mix;
  mix.continuous = 0;
  mix.min_fraction = 0.5;
  mix.extreme = 0.9;
  mix.reach = 15;
  mix.p2p = 0, mix.single = 0, mix.line = 1, mix.arc = 0, mix.spline = 0;
  test::Oracle::Checks dynamics{false, true, true, true, false, false};
  const SearchResult r = search(upsarm(), mix, 1200, 4, dynamics, false);
  EXPECT_GT(r.accepted, test::share(2000));
  EXPECT_TRUE(r.violations.empty()) << r.violations.size() << " of " << r.programs << " programs:" << first_few(r.violations);
}

// Finding 5: blends were never checked against the effective-joint limits; the UPSarm's
// wrist joints φ9, φ10 are not box limits in actuator space (found: φ10 at 40.03° against
// 40°, φ9 at 130.01° against 130°, inside blends between point-to-point moves).
TEST(Findings, PointToPointBlendsKeepTheJointLimits) {
  test::ProgramMix mix;
  mix.continuous = 1;
  mix.extreme = 0.2;
  mix.p2p = 1, mix.single = 0.3, mix.line = 0, mix.arc = 0, mix.spline = 0;
  test::Oracle::Checks joints{false, false, false, false, false, true};
  const SearchResult r = search(upsarm(), mix, 150, 4, joints, false);
  EXPECT_GT(r.blends, test::share(100));
  EXPECT_TRUE(r.violations.empty()) << r.violations.size() << " of " << r.programs << " programs:" << first_few(r.violations);
}

// Finding (motion invariants, PUMA 560 seed 3013647, minimized): a short spline whose q5
// has an extremum at a node of the path table. The Fritsch–Carlson limiter puts a zero
// tangent there, so q'' of the Hermite curve is large in the node's neighbouring intervals —
// narrower than one tick. The set points sampled at the ticks were within every limit, but
// between ticks 13 and 14 of the segment q5 moved 0.16° while its velocities (−4.7 and
// 0 °/s) account for 0.076°: 1.37 of the most any motion whose |q̈| ≤ max(amax, dmax) could
// do. The rule: |q(k) − q(k−1) − T·(q̇(k−1) + q̇(k))/2| ≤ max(A, D)·T²/4 (ups/planner.hpp,
// Limits), with A, D the programmed limits.
TEST(Findings, ASplineThroughAnExtremumKeepsItsPositionsConsistentWithItsVelocities) {
  auto robot = kin::load_robot_file(std::string(UPS_SOURCE_DIR) + "/examples/robots/puma560.toml");
  kin::Vec from(6);
  from << -90.871165, -158.016294, 4.165544, 143.20795, 49.228768, -74.371661;   // move actuator(...)
  for (int i = 0; i < 6; ++i) from[i] = kin::deg2rad(from[i]);
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(robot->info());
  c.modal.deceleration = 0.92;
  c.modal.acceleration = 0.57;
  c.modal.accel_profile = plan::Profile::Square;   // disable sinusoidalaccel
  c.kind = plan::MotionKind::Spline;
  c.loc.line = 6;
  c.points = {pose(19.837422, -20.735358, 161.552629, 6.764515, 8.796829, 23.706774),
              pose(19.925399, -20.255062, 160.636497, 7.115549, 8.3714, 23.910194)};
  const plan::Segment s = plan::plan(*robot, c, from);
  const double T = tick_of(*robot);
  const auto& acts = robot->info().actuators;
  kin::Vec q0 = from, v0 = kin::Vec::Zero(6), q, qd, qdd;
  double worst = 0;
  int axis = -1;
  long at = -1;
  for (int k = 0; k <= s.law.total_ticks(); ++k) {
    s.eval(k * T, q, qd, qdd);
    for (int i = 0; i < 6; ++i) {
      const double M = std::max(c.modal.acceleration * acts[i].amax, c.modal.deceleration * acts[i].dmax);
      const double r = std::abs(q[i] - q0[i] - T * (v0[i] + qd[i]) / 2) / (M * T * T / 4);
      if (r > worst) worst = r, axis = i, at = k;
    }
    q0 = q;
    v0 = qd;
  }
  EXPECT_LE(worst, 1 + 1e-9) << "axis " << axis + 1 << ", tick " << at << " of " << s.law.total_ticks();
}

// Finding (motion invariants, the UPSarm, seed 5001769, minimized to `move #6 0` at home
// followed by a wait): joint 6 is 0 at home already, so the move has no ticks — but its
// target, the indirect map of the direct map of home, differs from home by round-off (q3, q9,
// q10 by 1.4e-14 in), and the arm jumped by that much across the idle time that followed. A
// segment of no ticks is no motion: it ends exactly where it starts.
TEST(Findings, AMoveOfNoTicksEndsWhereItStarts) {
  const kin::Robot& robot = upsarm();
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(robot.info());
  c.loc.line = 2;
  c.single = plan::SingleAxis{kin::Space::Joint, 5, 0.0};   // move #6 0
  const plan::Segment s = plan::plan(robot, c, robot.home());
  EXPECT_EQ(s.law.total_ticks(), 0);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(s.q1[i], robot.home()[i]) << "actuator " << i + 1;
  kin::Vec q, qd, qdd;
  for (double t : {0.0, 1.0}) {
    s.eval(t, q, qd, qdd);
    for (int i = 0; i < 10; ++i) EXPECT_EQ(q[i], robot.home()[i]) << "actuator " << i + 1 << " at t = " << t;
  }
  // The same for a straight line to where the TCP already is: no ticks, and its path's end
  // node is off the start by the same round-off (this part fails with the kSnap rule for
  // point-to-point targets alone).
  c.single.reset();
  c.kind = plan::MotionKind::Line;
  kin::Vec phi(robot.num_joints());
  ASSERT_TRUE(robot.direct(robot.home(), phi));
  c.points = {kin::Position::trans(robot.forward(phi))};
  try {
    const plan::Segment l = plan::plan(robot, c, robot.home());
    if (l.law.total_ticks() == 0) {
      for (int i = 0; i < 10; ++i) EXPECT_EQ(l.q1[i], robot.home()[i]) << "line: actuator " << i + 1;
      for (double t : {0.0, 1.0}) {
        l.eval(t, q, qd, qdd);
        for (int i = 0; i < 10; ++i) EXPECT_EQ(q[i], robot.home()[i]) << "line: actuator " << i + 1 << " at t = " << t;
      }
    }
  } catch (const plan::PlanError&) {
    // refusing a line of no length is fine too
  }
}

// Finding (motion invariants, PUMA 560 seed 4000540, a feed hold and its resume): a spline
// whose set points keep every limit at the ticks asked 15 % more deceleration of q6 between
// two of them (276 °/s² against the programmed 240). No set point is sent there — but a
// resumed run samples the curve between its ticks until it is back on them, and there no
// rate gave a set point within the limits. The rule: a Cartesian path is timed with its
// speed and acceleration at three times inside each tick as well (planner.cpp, path_usage).
TEST(Findings, ASplineKeepsItsSpeedAndAccelerationBetweenItsTicks) {
  auto robot = kin::load_robot_file(std::string(UPS_SOURCE_DIR) + "/examples/robots/puma560.toml");
  kin::Vec phi(6), from(6);
  phi << 150.824048, -60.315705, 195.018053, 116.008733, -22.324543, -177.742811;   // move joint(...)
  for (int i = 0; i < 6; ++i) phi[i] = kin::deg2rad(phi[i]);
  ASSERT_TRUE(robot->indirect(phi, from));
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(robot->info());
  c.modal.speed = 0.365;
  c.modal.acceleration = 0.735;
  c.modal.deceleration = 0.994;
  c.modal.decel_profile = plan::Profile::Square;   // disable sinusoidaldecel
  c.kind = plan::MotionKind::Spline;
  c.loc.line = 33;
  c.points = {pose(-37.920896, -6.325255, -89.621166, 0.732903, -6.367952, 28.09484),
              pose(-33.710966, -10.676058, -90.875592, -1.388319, -5.135328, 28.725644)};
  const plan::Segment s = plan::plan(*robot, c, from);
  const double T = tick_of(*robot);
  const auto& acts = robot->info().actuators;
  kin::Vec q, qd, qdd;
  double worst = 0;
  int axis = -1;
  double at = -1;
  // Eight times per tick: twice as fine as the planner measures.
  for (int k = 0; k < 8 * s.law.total_ticks(); ++k) {
    s.eval(k * T / 8, q, qd, qdd);
    for (int i = 0; i < 6; ++i) {
      const bool slowing = qd[i] * qdd[i] < 0;
      const double A = (slowing ? c.modal.deceleration * acts[i].dmax : c.modal.acceleration * acts[i].amax);
      const double r = std::max(std::abs(qdd[i]) / A, std::abs(qd[i]) / (c.modal.speed * acts[i].vmax));
      if (r > worst) worst = r, axis = i, at = k / 8.0;
    }
  }
  EXPECT_LE(worst, 1.02) << "axis " << axis + 1 << ", tick " << at << " of " << s.law.total_ticks();
}

// Finding (motion invariants, the UPSarm with an obstacle, seed 5001769, minimized to
// `move #6 0` from home): the joint move's target came back from the direct and indirect maps
// 1.4e-14 in from where the arm stood; the move took no tick, and the next set point stood
// there — a jump without a velocity. Targets within Limits::kSnap of the start are the start.
TEST(Findings, AMoveToWhereTheArmStandsIsExactlyNoMove) {
  const kin::Robot& robot = upsarm();
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(robot.info());
  c.kind = plan::MotionKind::PointToPoint;
  c.single = plan::SingleAxis{kin::Space::Joint, 5, 0.0};
  const plan::Segment s = plan::plan(robot, c, robot.home());
  EXPECT_EQ(s.law.total_ticks(), 0);
  EXPECT_EQ(s.q1, robot.home());
}

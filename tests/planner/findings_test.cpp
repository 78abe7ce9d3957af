// Reproducers of a review's findings: set points outside a limit that the planner sent. Each
// failed on the planner before plan::Limits (the first literally as the review wrote it, the
// others by the randomized searches kept here with their seeds); the oracle is oracle.hpp's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include "oracle.hpp"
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
  for (unsigned seed = 1; seed <= programs; ++seed) {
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
  EXPECT_GT(r.blends, 1000);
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
  for (unsigned seed = 1; seed <= 200; ++seed) {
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
  EXPECT_GT(edges, 50);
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
  EXPECT_GT(r.accepted, 2000);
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
  EXPECT_GT(r.blends, 100);
  EXPECT_TRUE(r.violations.empty()) << r.violations.size() << " of " << r.programs << " programs:" << first_few(r.violations);
}

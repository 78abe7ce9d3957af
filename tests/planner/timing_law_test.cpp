// The timing law of §4.1, tested on its own and through the planner.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gantry_robot.hpp"
#include "ups/planner.hpp"

using namespace ups;
using plan::Profile;

namespace {
constexpr double kTick = 0.032;

plan::MotionCommand move_to(const kin::Vec& q, plan::Modal m = {}) {
  plan::MotionCommand c;
  c.kind = plan::MotionKind::PointToPoint;
  c.points.push_back(kin::Position::actuator(q));
  c.modal = m;
  return c;
}
}  // namespace

TEST(AxisTimes, SinusoidalTakesHalfPiTimesTheSquareWave) {   // §4.1
  auto sq = plan::axis_times(100, 10, 20, 20, Profile::Square, Profile::Square);
  auto sn = plan::axis_times(100, 10, 20, 20, Profile::Sinusoidal, Profile::Sinusoidal);
  EXPECT_DOUBLE_EQ(sq.accel, 0.5);
  EXPECT_DOUBLE_EQ(sn.accel, kin::kPi / 2 * 0.5);
  EXPECT_DOUBLE_EQ(sn.decel / sq.decel, kin::kPi / 2);
  // Accel and decel each cover v·T/2; the slew covers the rest at v.
  EXPECT_DOUBLE_EQ(sq.slew, (100 - 10 * (0.5 + 0.5) / 2) / 10);
  EXPECT_FALSE(sq.triangular);
}

TEST(AxisTimes, TriangularWhenTooShortToReachSpeed) {
  // v = 10, a = d = 20, square: the ramps need v²/a = 5 in; ask for 2.
  auto t = plan::axis_times(2, 10, 20, 20, Profile::Square, Profile::Square);
  EXPECT_TRUE(t.triangular);
  EXPECT_DOUBLE_EQ(t.slew, 0);
  EXPECT_LT(t.peak_speed, 10);
  EXPECT_NEAR(t.peak_speed * (t.accel + t.decel) / 2, 2.0, 1e-12);   // still covers the distance
  EXPECT_NEAR(t.accel, t.peak_speed / 20, 1e-12);
  // Sinusoidal triangular: same law with the π/2 factor.
  auto s = plan::axis_times(2, 10, 20, 20, Profile::Sinusoidal, Profile::Sinusoidal);
  EXPECT_NEAR(s.peak_speed * (s.accel + s.decel) / 2, 2.0, 1e-12);
  EXPECT_NEAR(s.accel, kin::kPi / 2 * s.peak_speed / 20, 1e-12);
}

TEST(TimeLaw, EndsExactlyAtOneWithZeroSpeed) {
  for (Profile pa : {Profile::Square, Profile::Sinusoidal})
    for (Profile pd : {Profile::Square, Profile::Sinusoidal}) {
      plan::TimeLaw law{7, 13, 11, pa, pd, kTick};
      double s, sd, sdd;
      law.eval(law.duration(), s, sd, sdd);
      EXPECT_EQ(s, 1.0);
      EXPECT_EQ(sd, 0.0);
      law.eval(0, s, sd, sdd);
      EXPECT_EQ(s, 0.0);
      // Just before the end the law approaches 1 continuously.
      law.eval(law.duration() - 1e-9, s, sd, sdd);
      EXPECT_NEAR(s, 1.0, 1e-9);
    }
}

TEST(TimeLaw, DerivativesAreConsistent) {
  // ṡ integrates to s and s̈ integrates to ṡ, in every phase and profile.
  for (Profile pa : {Profile::Square, Profile::Sinusoidal})
    for (Profile pd : {Profile::Square, Profile::Sinusoidal}) {
      plan::TimeLaw law{20, 30, 50, pa, pd, kTick};
      const int n = 200000;
      const double dt = law.duration() / n;
      double s_int = 0, sd_int = 0, s, sd, sdd;
      for (int i = 0; i < n; ++i) {
        law.eval((i + 0.5) * dt, s, sd, sdd);
        s_int += sd * dt;
        sd_int += sdd * dt;
        if (i % 20000 == 0) {
          double s_now, sd_now, sdd_now;
          law.eval((i + 1) * dt, s_now, sd_now, sdd_now);
          EXPECT_NEAR(s_int, s_now, 1e-6);
          EXPECT_NEAR(sd_int, sd_now, 1e-6 * law.peak_rate() + 1e-9);
        }
      }
      EXPECT_NEAR(s_int, 1.0, 1e-6);
    }
}

TEST(TimeLaw, SinusoidalPeakAccelerationIsThePrograms) {
  // Half-sine: peak s̈ = (π/2)·ṡ_peak/Ta, i.e. (π/2)·v/Ta = a when Ta = (π/2)·v/a.
  plan::TimeLaw law{25, 10, 25, Profile::Sinusoidal, Profile::Sinusoidal, kTick};
  double s, sd, sdd;
  law.eval(law.accel_ticks * kTick / 2, s, sd, sdd);
  EXPECT_NEAR(sdd, kin::kPi / 2 * law.peak_rate() / (law.accel_ticks * kTick), 1e-9);
}

class PlannerTiming : public ::testing::Test {
 protected:
  test::GantryRobot robot;
  kin::Vec home() { return robot.home(); }
};

TEST_F(PlannerTiming, PhasesRoundUpToWholeTicks) {
  plan::Planner p(robot, home());
  plan::Modal m;
  m.speed = 0.5;   // v = 10 in/s on x
  m.acceleration = m.deceleration = 0.5;   // a = 20 in/s²
  m.accel_profile = m.decel_profile = Profile::Square;
  // Ta = 0.5 s = 15.625 ticks → 16.
  kin::Vec q = home();
  q[0] = 50;
  auto seg = p.plan(move_to(q, m));
  EXPECT_EQ(seg.law.accel_ticks, 16);
  EXPECT_EQ(seg.law.decel_ticks, 16);
  // Slew: 50/10 − 0.5 = 4.5 s = 140.625 → 141.
  EXPECT_EQ(seg.law.slew_ticks, 141);
}

TEST_F(PlannerTiming, ExactWholeTicksAreNotRoundedUp) {
  // Choose v/a so the accel is exactly 25 ticks (0.8 s): v = 16, a = 20.
  plan::Planner p(robot, home());
  plan::Modal m;
  m.speed = 0.8;
  m.acceleration = m.deceleration = 0.5;
  m.accel_profile = m.decel_profile = Profile::Square;
  kin::Vec q = home();
  q[1] = 80;
  auto seg = p.plan(move_to(q, m));
  EXPECT_EQ(seg.law.accel_ticks, 25);   // 0.8/0.032 = 25.000000000000004 in floating point
  EXPECT_EQ(seg.law.decel_ticks, 25);
}

TEST_F(PlannerTiming, CoordinatedMoveTakesTheLongestPhaseOfAnyActuator) {
  plan::Planner p(robot, home());
  plan::Modal m;
  m.accel_profile = m.decel_profile = Profile::Square;
  m.speed = 1.0;
  m.acceleration = m.deceleration = 1.0;
  kin::Vec q = home();
  q[0] = 90;                 // long x move: the longest slew
  q[3] = kin::deg2rad(20);   // short rotation: its ramps are (π/2 rad/s)/(π rad/s²) = 0.5 s
  auto seg = p.plan(move_to(q, m));
  auto tx = plan::axis_times(90, 20, 40, 40, Profile::Square, Profile::Square);
  auto ta = plan::axis_times(kin::deg2rad(20), kin::deg2rad(90), kin::deg2rad(180), kin::deg2rad(180),
                             Profile::Square, Profile::Square);
  EXPECT_EQ(seg.law.accel_ticks, static_cast<int>(std::ceil(std::max(tx.accel, ta.accel) / kTick - 1e-9)));
  EXPECT_EQ(seg.law.slew_ticks, static_cast<int>(std::ceil(std::max(tx.slew, ta.slew) / kTick - 1e-9)));
  // Both actuators start and end together and end exactly on target.
  p.append(move_to(q, m));
  auto sp = p.sample(seg.law.total_ticks());
  EXPECT_DOUBLE_EQ(sp.q[0], 90);
  EXPECT_DOUBLE_EQ(sp.q[3], kin::deg2rad(20));
  EXPECT_EQ(sp.qd.norm(), 0.0);
}

TEST_F(PlannerTiming, RescaledSpeedNeverExceedsTheProgrammedLimits) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1), F(0.05, 1.0);
  for (int trial = 0; trial < 300; ++trial) {
    plan::Planner p(robot, home());
    plan::Modal m;
    m.speed = F(rng);
    m.acceleration = F(rng);
    m.deceleration = F(rng);
    m.accel_profile = U(rng) > 0 ? Profile::Square : Profile::Sinusoidal;
    m.decel_profile = U(rng) > 0 ? Profile::Square : Profile::Sinusoidal;
    kin::Vec q(6);
    for (int i = 0; i < 6; ++i) q[i] = 0.9 * (i < 3 ? 100 : kin::deg2rad(170)) * U(rng) * (U(rng) > 0.3 ? 1 : 0.01);
    const auto& seg = p.append(move_to(q, m));
    const auto& acts = robot.info().actuators;
    for (long k = 0; k <= seg.end_tick(); ++k) {
      auto sp = p.sample(k);
      for (int i = 0; i < 6; ++i) {
        ASSERT_LE(std::abs(sp.qd[i]), m.speed * acts[i].vmax * (1 + 1e-9)) << "trial " << trial << " tick " << k;
        const double lim = std::max(m.acceleration * acts[i].amax, m.deceleration * acts[i].dmax);
        ASSERT_LE(std::abs(sp.qdd[i]), lim * (1 + 1e-9)) << "trial " << trial << " tick " << k;
      }
    }
    auto end = p.sample(seg.end_tick());
    for (int i = 0; i < 6; ++i) ASSERT_DOUBLE_EQ(end.q[i], q[i]);
  }
}

TEST_F(PlannerTiming, NoMotionIsAnEmptySegment) {
  plan::Planner p(robot, home());
  auto seg = p.plan(move_to(home()));
  EXPECT_EQ(seg.law.total_ticks(), 0);
}

TEST_F(PlannerTiming, TargetBeyondALimitIsAnErrorWithItsLocation) {
  plan::Planner p(robot, home());
  kin::Vec q = home();
  q[2] = 150;
  auto cmd = move_to(q);
  cmd.loc = {std::make_shared<const std::string>("prog.ups"), 4, 1};
  try {
    p.append(cmd);
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_EQ(e.loc.line, 4);
    EXPECT_NE(std::string(e.what()).find("actuator 3 (z)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("150 in"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(p.segments().empty());   // nothing planned, nothing lost
}

TEST_F(PlannerTiming, AMotionLongerThanAnHourIsRefusedNotWrapped) {
  // speed 1e-9 once overflowed the tick count and made the set point jump to the target.
  plan::Planner p(robot, home());
  plan::Modal m;
  m.speed = 1e-9;
  kin::Vec q = home();
  q[0] = 50;
  try {
    p.append(move_to(q, m));
    FAIL() << "expected a PlanError";
  } catch (const plan::PlanError& e) {
    EXPECT_NE(std::string(e.what()).find("would take"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(p.segments().empty());
  // Just under an hour is still planned, with whole ticks.
  m.speed = 50.0 / 3500.0 / 20.0;   // 50 in at v = 50/3500 in/s: a 3500 s slew
  const auto& seg = p.append(move_to(q, m));
  EXPECT_GT(seg.law.slew_ticks, 100000);
  EXPECT_DOUBLE_EQ(p.sample(seg.end_tick()).q[0], 50);
}

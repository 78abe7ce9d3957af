// Golden test: the paper's Listing 1 (§7.1), planned and run by the controller with the
// UPSarm description that ships in examples/robots/upsarm.toml (compiled in).
//   segment 1 (acceleration 0.5, move @3 50.75, half-sine):  accel 20, slew 92, decel 50
//   segment 2 (speed 0.15, acceleration 0.2, square, move #3 90): accel 24, slew 59, decel 24
//   total 269 ticks; with enable continuouspath 245, the transition max(50, 24) = 50 ticks.
#include <gtest/gtest.h>

#include <cmath>

#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

struct Listing1 {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  rt::IdealDriver driver{robot->num_actuators()};
  rt::Controller ctl{*robot, driver};

  // Runs Listing 1; `second` is either `move #3 90` or `move @3 73.3`.
  void run(bool continuous, bool second_in_actuator_space = false, bool quintic = false) {
    for (const auto& c : test::listing1_commands(robot->info(), {continuous, second_in_actuator_space, quintic}))
      ctl.submit(c);
    ctl.sync();
  }
};

}  // namespace

TEST(Listing1, PointToPointTicksAreThePapers) {
  Listing1 l;
  l.run(false);
  const auto& r = l.ctl.report();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].accel_ticks, 20);
  EXPECT_EQ(r[0].slew_ticks, 92);
  EXPECT_EQ(r[0].decel_ticks, 50);
  EXPECT_EQ(r[0].blend_ticks, 0);
  EXPECT_EQ(r[1].accel_ticks, 24);
  EXPECT_EQ(r[1].slew_ticks, 59);
  EXPECT_EQ(r[1].decel_ticks, 24);
  EXPECT_EQ(r[1].start_tick, 162);
  EXPECT_EQ(l.ctl.end_tick(), 269);
  EXPECT_EQ(r[0].line, 2);
  EXPECT_EQ(r[1].line, 7);
}

TEST(Listing1, ContinuousPathTakes245TicksWithA50TickTransition) {
  Listing1 l;
  l.run(true);
  const auto& r = l.ctl.report();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].blend_ticks, 50);   // max(decel 50, accel 24)
  EXPECT_EQ(r[1].start_tick, 20 + 92 + 50 - 24);
  EXPECT_EQ(l.ctl.end_tick(), 245);
  // The segments themselves keep their planned phases.
  EXPECT_EQ(r[0].accel_ticks, 20);
  EXPECT_EQ(r[0].slew_ticks, 92);
  EXPECT_EQ(r[1].slew_ticks, 59);
  EXPECT_EQ(r[1].decel_ticks, 24);
}

TEST(Listing1, QuinticBlendKeepsTheTimingAndIsC2) {
  // The transition runs from tick 112 (end of segment 1's slew) to 162 (start of segment
  // 2's slew), where both slews have zero acceleration: the quintic starts and ends with
  // zero acceleration, the paper's cubic does not (Fig. 9's jumps).
  for (bool quintic : {false, true}) {
    Listing1 l;
    std::vector<double> qdd3;
    l.ctl.on_tick([&](const rt::Command& c, const kin::Vec&) { qdd3.push_back(c.qdd[2]); });
    l.run(true, false, quintic);
    const auto& r = l.ctl.report();
    ASSERT_EQ(r.size(), 2u);
    EXPECT_EQ(r[0].blend_ticks, 50);
    EXPECT_EQ(l.ctl.end_tick(), 245);
    ASSERT_EQ(qdd3.size(), 246u);
    // Tick 112 is the transition's first sample; 161 its last (162 is segment 2's slew).
    // The acceleration the transition reaches at its end, extrapolated from its last two
    // samples (exact for the cubic's linear acceleration, O(T_t²) for the quintic).
    const double end_acc = 2 * qdd3[161] - qdd3[160];
    if (quintic) {
      EXPECT_NEAR(qdd3[112], 0.0, 1e-9);
      EXPECT_LT(std::abs(end_acc), 0.5) << end_acc;   // the cubic reaches about 6.5 in/s²
    } else {
      EXPECT_GT(std::abs(qdd3[112]), 1.0);
      EXPECT_GT(std::abs(end_acc), 3.0) << end_acc;
    }
  }
}

TEST(Listing1, Joint3At90DegreesIsActuator3At73Point3Inches) {   // §7.1
  Listing1 a, b;
  a.run(false, false);
  b.run(false, true);
  ASSERT_EQ(a.ctl.report().size(), 2u);
  ASSERT_EQ(b.ctl.report().size(), 2u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(a.ctl.report()[i].accel_ticks, b.ctl.report()[i].accel_ticks);
    EXPECT_EQ(a.ctl.report()[i].slew_ticks, b.ctl.report()[i].slew_ticks);
    EXPECT_EQ(a.ctl.report()[i].decel_ticks, b.ctl.report()[i].decel_ticks);
  }
  EXPECT_NEAR(a.ctl.here()[2], 73.3, 5e-4);
  EXPECT_NEAR(b.ctl.here()[2], 73.3, 1e-12);
}

TEST(Listing1, StartsFromTheCalibratedHomeAndEndsOnTarget) {
  Listing1 l;
  kin::Vec home = l.robot->home();
  l.run(false, true);
  kin::Vec end = l.ctl.here();
  for (int i = 0; i < home.size(); ++i)
    if (i != 2) {
      EXPECT_EQ(end[i], home[i]) << "actuator " << i + 1 << " must hold";
    }
  EXPECT_EQ(l.driver.measured()[2], 73.3);
}

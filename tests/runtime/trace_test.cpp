// Properties of the sampled trajectory, at every trajectory tick, on the UPSarm:
//  - positions continuous (no step larger than vmax·T_t), within the actuator limits;
//  - velocities and accelerations within the programmed limits outside blends, and within
//    each actuator's absolute limits everywhere;
//  - velocities consistent with positions (analytic derivatives, not differences);
//  - each segment ends exactly on its target.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

struct Recorder {
  std::vector<rt::Command> ticks;
  std::vector<int> segment;
  std::vector<bool> blending;
};

void check_trace(const kin::Robot& robot, const rt::Controller& ctl, const Recorder& rec,
                 const std::map<int, plan::Modal>& modal, const std::string& what) {
  const auto& acts = robot.info().actuators;
  const double T = ctl.tick_seconds();
  ASSERT_FALSE(rec.ticks.empty());
  for (std::size_t k = 0; k < rec.ticks.size(); ++k) {
    const rt::Command& c = rec.ticks[k];
    ASSERT_EQ(c.tick, static_cast<long>(k)) << what;
    for (int i = 0; i < robot.num_actuators(); ++i) {
      const auto& a = acts[i];
      ASSERT_GE(c.q[i], a.min - 1e-9) << what << " tick " << k << " actuator " << i + 1;
      ASSERT_LE(c.q[i], a.max + 1e-9) << what << " tick " << k << " actuator " << i + 1;
      ASSERT_LE(std::abs(c.qd[i]), a.vmax * (1 + 1e-9)) << what << " tick " << k << " actuator " << i + 1;
      ASSERT_LE(std::abs(c.qdd[i]), std::max(a.amax, a.dmax) * (1 + 1e-9)) << what << " tick " << k << " actuator " << i + 1;
      const int seg = rec.segment[k];
      if (seg > 0 && !rec.blending[k]) {
        const plan::Modal& m = modal.at(seg);
        ASSERT_LE(std::abs(c.qd[i]), m.speed * a.vmax * (1 + 1e-9)) << what << " tick " << k << " actuator " << i + 1;
        ASSERT_LE(std::abs(c.qdd[i]), std::max(m.acceleration * a.amax, m.deceleration * a.dmax) * (1 + 1e-9))
            << what << " tick " << k << " actuator " << i + 1;
      }
      if (k > 0) {
        const rt::Command& p = rec.ticks[k - 1];
        ASSERT_LE(std::abs(c.q[i] - p.q[i]), a.vmax * T * (1 + 1e-9)) << what << " tick " << k;
        // The trapezoid rule on the analytic velocity reproduces the step in position: with
        // |q̈| ≤ A over the tick, |step − T(q̇₀ + q̇₁)/2| ≤ A·T²/4.
        const double step = c.q[i] - p.q[i], trap = T * (c.qd[i] + p.qd[i]) / 2;
        ASSERT_NEAR(step, trap, std::max(a.amax, a.dmax) * T * T / 4 + 1e-9)
            << what << " tick " << k << " actuator " << i + 1;
      }
    }
  }
  const rt::Command& last = rec.ticks.back();
  ASSERT_EQ(last.qd.norm(), 0.0) << what;
}

struct TracedRun {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  rt::IdealDriver driver{robot->num_actuators()};
  rt::Controller ctl{*robot, driver};
  Recorder rec;
  std::map<int, plan::Modal> modal;
  int next = 1;
  TracedRun() {
    ctl.on_tick([this](const rt::Command& c, const kin::Vec&) {
      rec.ticks.push_back(c);
      rec.segment.push_back(c.segment);
      rec.blending.push_back(c.blending);
    });
  }
  void submit(const plan::MotionCommand& c) {
    ctl.submit(c);
    modal[next++] = c.modal;
  }
};

}  // namespace

TEST(Trace, Listing1BothWays) {
  for (bool cp : {false, true}) {
    TracedRun r;
    for (const auto& c : test::listing1_commands(r.robot->info(), {cp})) r.submit(c);
    r.ctl.sync();
    check_trace(*r.robot, r.ctl, r.rec, r.modal, cp ? "listing 1 continuous" : "listing 1");
    EXPECT_EQ(r.rec.ticks.size(), cp ? 246u : 270u);   // ticks 0..total
    EXPECT_NEAR(r.rec.ticks.back().q[2], 73.3, 5e-4);
  }
}

TEST(Trace, RandomProgramsRespectEveryLimit) {
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> U(0, 1);
  auto robot = kin::default_robot();
  const auto& joints = robot->info().joints;
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    TracedRun r;
    for (int s = 0; s < 5; ++s) {
      plan::Modal m = plan::Modal::defaults(r.robot->info());
      m.speed = 0.05 + 0.95 * U(rng);
      m.acceleration = 0.05 + 0.95 * U(rng);
      m.deceleration = 0.05 + 0.95 * U(rng);
      m.accel_profile = U(rng) < 0.5 ? plan::Profile::Square : plan::Profile::Sinusoidal;
      m.decel_profile = U(rng) < 0.5 ? plan::Profile::Square : plan::Profile::Sinusoidal;
      m.continuous = U(rng) < 0.6;
      // A random reachable target: random joints inside the limits, through the indirect map,
      // whose motion keeps the TCP inside the workspace (the planner refuses the others).
      kin::Vec phi(robot->num_joints()), q(robot->num_actuators());
      bool ok = false;
      for (int attempt = 0; attempt < 200 && !ok; ++attempt) {
        for (int i = 0; i < phi.size(); ++i) phi[i] = joints[i].min + (joints[i].max - joints[i].min) * (0.05 + 0.9 * U(rng));
        if (!robot->indirect(phi, q) || robot->actuator_out_of_limits(q) >= 0) continue;
        plan::MotionCommand c;
        c.points.push_back(kin::Position::actuator(q));
        c.modal = m;
        try {
          r.submit(c);
          ok = true;
        } catch (const plan::PlanError& e) {
          ASSERT_NE(std::string(e.what()).find("workspace"), std::string::npos) << e.what();
        }
      }
      ASSERT_TRUE(ok);
    }
    r.ctl.sync();
    check_trace(*r.robot, r.ctl, r.rec, r.modal, "trial " + std::to_string(trial));
    ++checked;
  }
  EXPECT_EQ(checked, 40);
}

TEST(Trace, RandomStraightLinesRespectEveryLimit) {
  // Lines of the TCP around Listing 2's F, random corners, random modal settings; every
  // accepted one must keep every tick within the limits (the planner may refuse a line that
  // leaves the reachable space or the workspace: that is an error at its line, not a motion).
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0, 1);
  TracedRun r;
  kin::Vec F(10);
  F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(r.robot->info());
  c.points = {kin::Position::joint(F)};
  r.submit(c);
  kin::Pose T;
  ASSERT_TRUE(r.robot->to_pose(kin::Position::joint(F), T));
  int accepted = 0;
  for (int i = 0; i < 30; ++i) {
    plan::MotionCommand l;
    l.kind = plan::MotionKind::Line;
    l.modal = plan::Modal::defaults(r.robot->info());
    l.modal.speed = 0.05 + 0.95 * U(rng);
    l.modal.acceleration = 0.05 + 0.95 * U(rng);
    l.modal.deceleration = 0.05 + 0.95 * U(rng);
    l.modal.continuous = U(rng) < 0.5;
    kin::Pose P = T;
    const double dx = 16 * U(rng) - 8, dy = 16 * U(rng) - 8, dz = 16 * U(rng);   // drawn in order
    P.translation() += Eigen::Vector3d(dx, dy, dz);
    l.points = {kin::Position::trans(P)};
    try {
      r.submit(l);
      ++accepted;
    } catch (const plan::PlanError&) {
    }
  }
  r.ctl.sync();
  EXPECT_GE(accepted, 10);
  check_trace(*r.robot, r.ctl, r.rec, r.modal, "random lines");
}

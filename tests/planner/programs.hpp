// Random motion programs for the planner's property tests: point-to-point moves to random
// reachable targets (all actuators, or one actuator or joint), straight lines, arcs and
// splines of the TCP from wherever the arm is, with random modal settings (speed,
// acceleration, deceleration in (0, 1], square or sinusoidal ramps, continuous path on or
// off, cubic or quintic blends).
#pragma once

#include <algorithm>
#include <random>
#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"

namespace ups::test {

struct ProgramMix {
  double p2p = 0.4, single = 0.1, line = 0.3, arc = 0.1, spline = 0.1;   // relative weights
  double continuous = 0.6;          // probability of continuouspath
  double quintic = 0.3;             // probability of quinticblend
  double min_fraction = 0.05;       // modal fractions drawn in [min_fraction, 1]
  double extreme = 0.2;             // probability that a fraction is min_fraction or 1 exactly
  double reach = 8;                 // in: size of Cartesian excursions
  double joint_margin = 0.02;       // random joint targets stay this fraction inside their limits
  double trans_target = 0.4;        // probability that a point-to-point target is a pose (solved by the planner)
  double retracted = 0;             // probability that a random target's telescope (joints 4-6) is fully retracted
  double at_limit = 0.1;            // probability that a joint of a random target sits on a limit
  // Drawn only when > 0 (so the other mixes keep their random streams):
  double time_optimal = 0;          // probability of enable timeoptimal
  double tool_speed = 0;            // probability of linearspeed and angularspeed limits
  double zone = 0;                  // probability of a blendzone (0 to 2 in)
};

class ProgramGenerator {
 public:
  ProgramGenerator(const kin::Robot& robot, unsigned seed, ProgramMix mix = {})
      : robot_(robot), rng_(seed), mix_(mix) {}

  double u() { return U_(rng_); }
  /// A point of [-1, 1]^3, its coordinates drawn in order (the order in which a constructor's
  /// arguments are evaluated is unspecified: g++ and clang++ differ, and so did the programs).
  Eigen::Vector3d unit_cube() {
    const double x = 2 * u() - 1, y = 2 * u() - 1, z = 2 * u() - 1;
    return {x, y, z};
  }

  plan::Modal modal() {
    plan::Modal m = plan::Modal::defaults(robot_.info());
    auto frac = [&] {
      if (u() < mix_.extreme) return u() < 0.5 ? mix_.min_fraction : 1.0;
      return mix_.min_fraction + (1 - mix_.min_fraction) * u();
    };
    m.speed = frac();
    m.acceleration = frac();
    m.deceleration = frac();
    m.accel_profile = u() < 0.5 ? plan::Profile::Square : plan::Profile::Sinusoidal;
    m.decel_profile = u() < 0.5 ? plan::Profile::Square : plan::Profile::Sinusoidal;
    m.continuous = u() < mix_.continuous;
    m.quintic_blend = u() < mix_.quintic;
    if (mix_.time_optimal > 0) m.time_optimal = u() < mix_.time_optimal;
    if (mix_.tool_speed > 0 && u() < mix_.tool_speed) {
      m.linear_speed = 0.5 + 8 * u();
      m.angular_speed = kin::deg2rad(2 + 40 * u());
    }
    if (mix_.zone > 0 && u() < mix_.zone) m.blend_zone = 2 * u();
    return m;
  }

  /// A random command from where the arm is (`here`, actuator space), with line number `line`.
  plan::MotionCommand next(const kin::Vec& here, int line) {
    plan::MotionCommand c;
    c.loc.line = line;
    c.modal = modal();
    const double total = mix_.p2p + mix_.single + mix_.line + mix_.arc + mix_.spline;
    double r = u() * total;
    if ((r -= mix_.p2p) < 0) {
      c.kind = plan::MotionKind::PointToPoint;
      c.points = {random_target()};
      return c;
    }
    if ((r -= mix_.single) < 0) {
      c.kind = plan::MotionKind::PointToPoint;
      const bool joint = u() < 0.5;
      const int n = joint ? robot_.num_joints() : robot_.num_actuators();
      const int i = std::min(n - 1, static_cast<int>(u() * n));
      double lo, hi;
      if (joint) {
        lo = robot_.info().joints[i].min;
        hi = robot_.info().joints[i].max;
      } else {
        lo = robot_.info().actuators[i].min;
        hi = robot_.info().actuators[i].max;
      }
      const double m = mix_.joint_margin;
      // Now and then exactly on a limit: the planner must accept it and never pass it.
      const double w = u();
      const double value = w < 0.05 ? lo : w < 0.1 ? hi : lo + (hi - lo) * (m + (1 - 2 * m) * u());
      c.single = plan::SingleAxis{joint ? kin::Space::Joint : kin::Space::Actuator, i, value};
      return c;
    }
    kin::Pose T;
    kin::Vec phi(robot_.num_joints());
    if (!robot_.direct(here, phi)) {
      c.kind = plan::MotionKind::PointToPoint;
      c.points = {random_target()};
      return c;
    }
    T = robot_.forward(phi);
    auto offset = [&](double scale) {
      kin::Pose P = T;
      P.translation() += scale * mix_.reach * unit_cube();
      const Eigen::Vector3d axis = unit_cube().normalized();
      P.linear() = Eigen::AngleAxisd(kin::deg2rad(10) * scale * (2 * u() - 1), axis).toRotationMatrix() * T.linear();
      return kin::Position::trans(P);
    };
    if ((r -= mix_.line) < 0) {
      c.kind = plan::MotionKind::Line;
      c.points = {offset(1)};
    } else if ((r -= mix_.arc) < 0) {
      c.kind = plan::MotionKind::Arc;
      c.points = {offset(0.5), offset(1)};
    } else {
      c.kind = plan::MotionKind::Spline;
      c.points = {offset(0.4), offset(0.7), offset(1)};
    }
    return c;
  }

  /// Random joints inside the limits, through the indirect map (retried until the actuators
  /// are inside theirs too).
  kin::Position random_target() {
    const auto& js = robot_.info().joints;
    kin::Vec phi(robot_.num_joints()), q(robot_.num_actuators());
    const double m = mix_.joint_margin;
    for (int attempt = 0; attempt < 1000; ++attempt) {
      for (int i = 0; i < phi.size(); ++i) {
        phi[i] = js[i].min + (js[i].max - js[i].min) * (m + (1 - 2 * m) * u());
        if (u() < mix_.at_limit) phi[i] = u() < 0.5 ? js[i].min : js[i].max;
      }
      if (phi.size() >= 6 && u() < mix_.retracted) phi[3] = phi[4] = phi[5] = 0;
      if (robot_.loading_joint() >= 0 && u() < 0.8) phi[robot_.loading_joint()] = u() < 0.8 ? 0.0 : kin::kPi;
      if (!robot_.indirect(phi, q) || robot_.actuator_out_of_limits(q, 0) >= 0) continue;
      if (u() < mix_.trans_target) return kin::Position::trans(robot_.forward(phi));
      return u() < 0.5 ? kin::Position::actuator(q) : kin::Position::joint(phi);
    }
    return kin::Position::actuator(robot_.home());
  }

 private:
  const kin::Robot& robot_;
  std::mt19937 rng_;
  std::uniform_real_distribution<double> U_{0.0, 1.0};
  ProgramMix mix_;
};

}  // namespace ups::test

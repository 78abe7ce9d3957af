// Internal: numeric inverse kinematics for a serial chain (see numeric_ik.cpp for the
// algorithm).
#pragma once

#include <memory>

#include "ups/kinematics.hpp"

namespace ups::kin::detail {

struct DhLink;

/// [kinematics.ik] solver: "newton-slsqp" (the default: damped Newton, then SLSQP if Newton
/// found nothing), "newton" or "slsqp" alone.
enum class IkMode { NewtonSlsqp, Newton, Slsqp };

/// [kinematics.ik]: what bounds and decides a call. No wall clock: each call is a pure
/// function of (pose, seed, settings).
struct IkSettings {
  double position_tolerance = 1e-10;     // in
  double orientation_tolerance = 1e-10;  // rad
  unsigned seed = 42;                    // random_seed: the start table and every call's restarts
  IkMode mode = IkMode::NewtonSlsqp;
  int max_iterations = 2000;             // damped-Newton steps per call, all starts together
  int max_evaluations = 1000;            // SLSQP objective evaluations per call, all starts together
};

/// The scratch a call needs that is worth keeping between calls: the NLopt SLSQP object
/// (created with its bounds and objective once, so a call does not build one). Held by a
/// kin::Data; defined in numeric_ik.cpp.
struct IkWorkspace;

class NumericIk {
 public:
  /// `links` (optional): the robot's modified-D-H chain, walked directly for pose and
  /// Jacobian in one pass; without it the solver calls robot.forward and robot.jacobian.
  /// Builds the start table. Immutable afterwards.
  NumericIk(const Robot& robot, IkSettings s, const DhLink* links = nullptr);
  ~NumericIk();
  NumericIk(const NumericIk&) = delete;
  NumericIk& operator=(const NumericIk&) = delete;

  /// Solves forward(φ) = T within the joint limits; writes φ only on success. `data`: the
  /// caller's workspace (its IkWorkspace and counters), or null for temporaries. Safe to call
  /// from several threads at once, each with its own Data (or none).
  KinResult solve(const Pose& T, const Vec* seed, Data* data, Vec& phi) const;
  const IkSettings& settings() const { return s_; }
  /// A new workspace for this solver (what kin::Data holds for a generic robot).
  std::unique_ptr<Workspace> make_workspace() const;

  struct Model;

 private:
  IkSettings s_;
  std::unique_ptr<const Model> model_;
};

}  // namespace ups::kin::detail

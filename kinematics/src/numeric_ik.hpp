// Internal: numeric inverse kinematics for a serial chain (see numeric_ik.cpp).
#pragma once

#include <memory>

#include "ups/kinematics.hpp"

namespace ups::kin::detail {

enum class IkMode { Race, Newton, Slsqp };

struct IkSettings {
  double timeout_ms = 5.0;                 // steady_clock deadline per call
  double position_tolerance = 1e-10;       // in
  double orientation_tolerance = 1e-10;    // rad
  unsigned seed = 42;                      // random restarts are seeded (reproducible per worker)
  IkMode mode = IkMode::Race;
};

class NumericIk {
 public:
  NumericIk(const Robot& robot, IkSettings s);
  ~NumericIk();
  NumericIk(const NumericIk&) = delete;
  NumericIk& operator=(const NumericIk&) = delete;

  /// Solves forward(φ) = T within the joint limits. Thread-safe (calls are serialized).
  KinResult solve(const Pose& T, const Vec* seed, Vec& phi);
  const IkSettings& settings() const { return s_; }
  void set_settings(const IkSettings& s);

  struct Impl;

 private:
  const Robot& robot_;
  IkSettings s_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ups::kin::detail

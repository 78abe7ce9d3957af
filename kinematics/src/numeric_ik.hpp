// Internal: numeric inverse kinematics for a serial chain (see numeric_ik.cpp for the
// algorithm).
#pragma once

#include <memory>

#include "ups/kinematics.hpp"

namespace ups::kin::detail {

struct DhLink;

enum class IkMode { Race, Newton, Slsqp };

struct IkSettings {
  double timeout_ms = 5.0;                 // steady_clock deadline per call
  double position_tolerance = 1e-10;       // in
  double orientation_tolerance = 1e-10;    // rad
  unsigned seed = 42;                      // random restarts are seeded (reproducible per solver)
  IkMode mode = IkMode::Race;
  // Race: the SLSQP worker is woken only when the caller's Newton has not succeeded within
  // this head start (µs). Most calls end before it, so they cost no thread hand-off.
  double race_head_start_us = 100.0;
};

/// Counters of the race since construction or the last reset (for tests and benchmarks).
struct IkStats {
  long calls = 0;        // solve() calls
  long handed_over = 0;  // race calls that woke the SLSQP worker (Newton not done in the head start)
  long slsqp_won = 0;    // race calls answered by SLSQP
};

class NumericIk {
 public:
  /// `links` (optional): the robot's modified-D-H chain, walked directly for pose and
  /// Jacobian in one pass; without it the solver calls robot.forward and robot.jacobian.
  NumericIk(const Robot& robot, IkSettings s, const DhLink* links = nullptr);
  ~NumericIk();
  NumericIk(const NumericIk&) = delete;
  NumericIk& operator=(const NumericIk&) = delete;

  /// Solves forward(φ) = T within the joint limits. Thread-safe (calls are serialized).
  KinResult solve(const Pose& T, const Vec* seed, Vec& phi);
  const IkSettings& settings() const { return s_; }
  void set_settings(const IkSettings& s);
  IkStats stats() const { return stats_; }
  void reset_stats() { stats_ = {}; }

  struct Impl;

 private:
  const Robot& robot_;
  IkSettings s_;
  IkStats stats_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ups::kin::detail

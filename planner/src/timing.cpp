// The timing law of Cheng §4.1 (see the header comment of ups/planner.hpp): per-axis phase
// times and the normalised law s(t) shared by every actuator of a segment.
#include <algorithm>
#include <cmath>

#include "ramp.hpp"
#include "ups/planner.hpp"

namespace ups::plan {

namespace {
constexpr double kPi = kin::kPi;
double factor(Profile p) { return p == Profile::Sinusoidal ? kPi / 2 : 1.0; }
}  // namespace

AxisTimes axis_times(double distance, double v, double a, double d, Profile accel, Profile decel) {
  AxisTimes t;
  distance = std::abs(distance);
  if (distance == 0) return t;
  const double ka = factor(accel), kd = factor(decel);
  t.peak_speed = v;
  t.accel = ka * v / a;
  t.decel = kd * v / d;
  const double ramps = v * (t.accel + t.decel) / 2;   // accel and decel cover v·T/2 each
  if (distance >= ramps) {
    t.slew = (distance - ramps) / v;
  } else {
    // Too short to reach v: the peak speed v' solves distance = v'²·(ka/a + kd/d)/2.
    t.triangular = true;
    t.peak_speed = std::sqrt(2 * distance / (ka / a + kd / d));
    t.accel = ka * t.peak_speed / a;
    t.decel = kd * t.peak_speed / d;
    t.slew = 0;
  }
  return t;
}

double TimeLaw::peak_rate() const {
  const double n = accel_ticks / 2.0 + slew_ticks + decel_ticks / 2.0;
  return n > 0 ? 1.0 / (n * tick) : 0.0;
}

// s(t) for unit distance. With V = ṡ_peak and phase lengths Ta, Ts, Td:
//   square accel:   s̈ = V/Ta,                     ṡ = V·τ/Ta,             s = V·τ²/(2Ta)
//   half-sine accel: s̈ = (π/2)(V/Ta)·sin(πτ/Ta),  ṡ = V(1 − cos(πτ/Ta))/2, s = V(τ − (Ta/π)sin(πτ/Ta))/2
//   slew:           ṡ = V
//   decel mirrors accel in time: s(T − τ) = 1 − s_accel-shape(τ) with Td.
void TimeLaw::eval(double t, double& s, double& sd, double& sdd, bool left) const {
  const double V = peak_rate();
  const int n = total_ticks();
  // Phase boundaries at whole ticks, each computed from its tick count (not by adding
  // phase lengths: the sum may miss N·T_t by an ulp, and s must be 1 exactly at the end).
  const double Ta = accel_ticks * tick, Te = (accel_ticks + slew_ticks) * tick, T = n * tick;
  const double Td = decel_ticks * tick;
  if (n <= 0 || t > T || (t == T && !left)) {
    s = 1.0;
    sd = sdd = 0;
    return;
  }
  if (t <= 0) {
    s = sd = sdd = 0;
    return;
  }
  // Shape of a ramp from rest to V over length L at time τ: distance, speed, acceleration.
  auto ramp = [V](Profile p, double L, double tau, double& x, double& v, double& a) {
    detail::ramp_shape(p, V, L, tau, x, v, a);
  };
  if (left ? t <= Ta : t < Ta) {
    ramp(accel_profile, Ta, t, s, sd, sdd);
  } else if (left ? t <= Te : t < Te) {
    s = V * Ta / 2 + V * (t - Ta);
    sd = V;
    sdd = 0;
  } else {
    double x, v, a;
    ramp(decel_profile, Td, T - t, x, v, a);   // time-reversed ramp: distance still to go
    s = 1.0 - x;
    sd = v;
    sdd = -a;
  }
}

std::string_view motion_word(MotionKind k) {
  switch (k) {
    case MotionKind::PointToPoint: return "move";
    case MotionKind::Line: return "moves";
    case MotionKind::Arc: return "movec";
    case MotionKind::Spline: return "movesp";
    case MotionKind::Carriage: return "carriage";
  }
  return "?";
}

}  // namespace ups::plan

// Synchronized time-optimal point-to-point moves (`enable timeoptimal`), Ruckig's two steps
// (Berscheid & Kröger 2021) for the paper's profiles, rest to rest.
//
// The profile family of one actuator moving a distance D with limits v, a, d (the programmed
// fractions of its maxima) is the paper's (§4.1): accelerate from rest to a peak speed w with
// the chosen shape (square wave, or half-sine of peak a), cruise at w, decelerate to rest:
//
//     T_a = k_a·w/a,  T_d = k_d·w/d,  T = D/w + w·c/2,   c = k_a/a + k_d/d
//                                            (k = 1 square wave, π/2 half-sine; ramps cover w·T/2)
//
// Step 1 (the least duration each actuator can meet): T_i = the paper's law at full speed,
// w = min(v, √(2D/c)) (axis_times). The common duration is N = ⌈max_i T_i / T_t⌉ whole ticks:
// the synchronized minimum rounded up to ticks.
//
// Blocked durations. Ruckig must mind durations an axis cannot meet: with a non-zero start
// velocity a profile may be able to finish in [T1, T2] and again from T3 on, not between. For
// these rest-to-rest profiles there are none: T(w) = D/w + w·c/2 decreases continuously from
// +∞ (w → 0) to T_i (at w = min(v, √(2D/c))), so every T ≥ T_i is met by exactly one
// w ≤ min(v, √(2D/c)); the least common duration is the largest of the least ones.
//
// Step 2 (each actuator fitted to the common duration T = N·T_t): the w of that branch,
//     (c/2)·w² − T·w + D = 0,   w = 2D / (T + √(T² − 2cD)),
// with its ramps at the full a and d (T_a = k_a·w/a, T_d = k_d·w/d) and the cruise between:
// the lowest peak speed that still ends on time. Each actuator follows its own law s_i(t)
// (AxisLaw, the paper's shapes; its phase boundaries fall between ticks, which no limit
// minds: every limit holds at every instant of the law, so the velocity-step and position-step
// rules of Limits hold between any two ticks) and q_i(t) = q0_i + D_i·s_i(t): every actuator
// starts and ends together on whole ticks, none beyond its programmed speed, acceleration or
// deceleration. (Keeping every actuator's phases on whole ticks too would cost up to two
// more ticks — 10 % on short moves — for nothing the checks need.) The actuators no longer
// move in proportion, so the actuator path is not the straight line of the paper's law: plan()
// checks every tick (joints, workspace, obstacles included) and keeps the paper's law if a
// tick fails. The paper's law is one member of the family lasting at least as long, so a
// time-optimal move is never longer.
#include <algorithm>
#include <cmath>

#include "topp.hpp"
#include "ramp.hpp"

namespace ups::plan {

namespace {
constexpr double kPi = kin::kPi;
double factor(Profile p) { return p == Profile::Sinusoidal ? kPi / 2 : 1.0; }
}  // namespace

AxisLaw axis_fit(double D, double v, double a, double d, Profile accel, Profile decel, double T) {
  AxisLaw law;
  law.accel_profile = accel;
  law.decel_profile = decel;
  D = std::abs(D);
  if (!(D > 0) || !(T > 0)) {   // holds still
    law.slew = std::max(T, 0.0);
    return law;
  }
  const double ka = factor(accel), kd = factor(decel), c = ka / a + kd / d;
  const double disc = std::max(0.0, T * T - 2 * c * D);   // ≥ 0 for T ≥ the least duration (round-off aside)
  const double w = std::min(v, 2 * D / (T + std::sqrt(disc)));
  law.accel = ka * w / a;
  law.decel = kd * w / d;
  law.slew = std::max(0.0, T - law.accel - law.decel);
  // The cruise rate that covers the whole distance (s = 1) exactly at T: w/D up to round-off.
  law.rate = 1.0 / (T - (law.accel + law.decel) / 2);
  law.total = T;
  return law;
}

double axis_min_time(double D, double v, double a, double d, Profile accel, Profile decel) {
  D = std::abs(D);
  if (!(D > 0)) return 0;
  const AxisTimes t = axis_times(D, v, a, d, accel, decel);
  return t.accel + t.slew + t.decel;
}

int sync_laws(const Vec& distance, const Limits& lim, Profile accel, Profile decel, std::vector<AxisLaw>& laws) {
  const double tick = lim.tick_seconds();
  const int n = static_cast<int>(distance.size());
  double T = 0;
  for (int i = 0; i < n; ++i) {
    const double D = std::abs(distance[i]);
    if (!(D > 1e-12)) continue;
    T = std::max(T, axis_min_time(D, lim.vmax()[i], lim.amax()[i], lim.dmax()[i], accel, decel));
  }
  // ⌈T/T_t⌉ without the paper's allowance for rounding noise: N·T_t ≥ T exactly, so no
  // actuator is asked to beat its least time by a round-off.
  const int N = static_cast<int>(std::ceil(T / tick));
  laws.assign(n, AxisLaw{});
  for (int i = 0; i < n; ++i) {
    const double D = std::abs(distance[i]) > 1e-12 ? std::abs(distance[i]) : 0.0;
    laws[i] = axis_fit(D, lim.vmax()[i], lim.amax()[i], lim.dmax()[i], accel, decel, N * tick);
  }
  return N;
}

// s(t) of one actuator's law, as TimeLaw::eval with real phase lengths: for unit distance, V =
// the cruise rate, the ramps of the paper's shapes, the deceleration the accel's mirror.
void AxisLaw::eval(double t, double& s, double& sd, double& sdd, bool left) const {
  const double V = rate;
  const double T = total;
  if (!(V > 0) || t > T || (t == T && !left)) {
    s = V > 0 ? 1.0 : 0.0;
    sd = sdd = 0;
    if (V > 0 || t <= 0) return;
    s = 0;
    return;
  }
  if (t <= 0) {
    s = sd = sdd = 0;
    return;
  }
  auto ramp = [V](Profile p, double L, double tau, double& x, double& v, double& a) {
    detail::ramp_shape(p, V, L, tau, x, v, a);
  };
  const double Te = accel + slew;
  if (accel > 0 && (left ? t <= accel : t < accel)) {
    ramp(accel_profile, accel, t, s, sd, sdd);
  } else if (left ? t <= Te : t < Te) {
    s = V * accel / 2 + V * (t - accel);
    sd = V;
    sdd = 0;
  } else {
    double x, v, a;
    ramp(decel_profile, decel, T - t, x, v, a);   // time-reversed: the distance still to go
    s = 1.0 - x;
    sd = v;
    sdd = -a;
  }
  s = std::clamp(s, 0.0, 1.0);
}

}  // namespace ups::plan

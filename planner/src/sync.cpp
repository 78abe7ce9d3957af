// Synchronized time-optimal point-to-point moves (`enable timeoptimal`), Ruckig's two steps
// (Berscheid & Kröger 2021) for the paper's profiles, rest to rest.
//
// The profile family of one actuator moving a distance D with limits v, a, d (the programmed
// fractions of its maxima) is the paper's (§4.1): accelerate from rest to a peak speed w with
// the chosen shape (square wave, or half-sine of peak a), cruise at w, decelerate to rest,
// the phases on whole ticks N_a, N_s, N_d, N = N_a + N_s + N_d. With m = N_a + N_d the ramps
// cover w·T_t·m/2, so
//
//     w = D / (T_t·(N − m/2)),   and the limits hold iff   w ≤ v,
//     N_a ≥ k_a·w/(a·T_t),   N_d ≥ k_d·w/(d·T_t)      (k = 1 square wave, π/2 half-sine).
//
// Step 1 (the least duration each actuator can meet): with continuous phases the least time
// is the paper's T_i = D/w + w·(k_a/a + k_d/d)/2 at w = min(v, √(2D/(k_a/a + k_d/d))); with
// whole-tick phases it is the least N ≥ ⌈T_i/T_t⌉ for which some m fits. Each N is tested by
// scanning m upwards from the least m the continuous law allows, m·(N − m/2) ≥ k_a·D/(a·T_t²)
// + k_d·D/(d·T_t²), to the largest w ≤ v allows, m ≤ 2(N − D/(v·T_t)), and at most N. The
// paper's own rounding of each phase (⌈T_a⌉, ⌈T_s⌉, ⌈T_d⌉) fits within ⌈T_i/T_t⌉ + 2 ticks, so
// the search ends within three counts.
//
// Blocked durations. Ruckig must mind durations an axis cannot meet: with a non-zero start
// velocity a profile may be able to finish in [T1, T2] and again from T3 on, not between. For
// these rest-to-rest profiles there are none: a fit at N is also a fit at N + 1 (the same N_a,
// N_d and one more cruise tick: w falls, the accelerations with it), so every N from the least
// one on can be met, and the least common duration is the largest of the actuators' least
// counts.
//
// Step 2 (each actuator fitted to that duration): the least m that fits at the common N —
// the lowest peak speed and the gentlest ramps that still end on time — N_a and N_d at their
// least, the rest of m added to N_d. Each actuator then follows its own law s_i(t) (TimeLaw,
// the paper's shapes) and q_i(t) = q0_i + D_i·s_i(t): every actuator starts and ends together,
// none beyond its programmed speed, acceleration or deceleration. The actuators no longer move
// in proportion, so the actuator path is not the straight line of the paper's law: plan()
// checks every tick (joints, workspace, obstacles included) and falls back to the paper's law
// if a tick fails.
#include <algorithm>
#include <cmath>

#include "topp.hpp"

namespace ups::plan {

namespace {
constexpr double kPi = kin::kPi;
double factor(Profile p) { return p == Profile::Sinusoidal ? kPi / 2 : 1.0; }
// ⌈x⌉ that does not add a tick for rounding noise (as plan()'s ceil_ticks).
int ceil_noise(double x) { return static_cast<int>(std::ceil(x * (1 - 1e-12))); }
}  // namespace

bool axis_fit(double D, double v, double a, double d, Profile accel, Profile decel, double T, int N, TimeLaw& law) {
  D = std::abs(D);
  law = TimeLaw{};
  law.accel_profile = accel;
  law.decel_profile = decel;
  law.tick = T;
  if (D == 0) {   // holds still: any law lasting N ticks
    law.accel_ticks = N > 0 ? 1 : 0;
    law.decel_ticks = N > 1 ? 1 : 0;
    law.slew_ticks = N - law.accel_ticks - law.decel_ticks;
    return true;
  }
  if (N < 2) return false;
  const double ka = factor(accel), kd = factor(decel);
  const double alpha = ka * D / (a * T * T), beta = kd * D / (d * T * T);
  const double disc = static_cast<double>(N) * N - 2 * (alpha + beta);
  if (disc < 0) return false;
  int m = std::max(2, static_cast<int>(std::floor(N - std::sqrt(disc))) - 1);
  const double mv = 2 * (N - D / (v * T));   // w ≤ v
  const int mmax = std::min(N, static_cast<int>(std::floor(mv * (1 + 1e-12) + 1e-9)));
  for (; m <= mmax; ++m) {
    const double rest = N - m / 2.0;
    const double w = D / (T * rest);
    if (w > v * (1 + 1e-13)) break;
    const int na = std::max(1, ceil_noise(ka * w / (a * T)));
    const int nd = std::max(1, ceil_noise(kd * w / (d * T)));
    if (na + nd > m) continue;
    law.accel_ticks = na;
    law.decel_ticks = m - na;
    law.slew_ticks = N - m;
    return true;
  }
  return false;
}

int axis_min_ticks(double D, double v, double a, double d, Profile accel, Profile decel, double T) {
  D = std::abs(D);
  if (D == 0) return 0;
  const AxisTimes t = axis_times(D, v, a, d, accel, decel);
  int N = std::max(2, ceil_noise((t.accel + t.slew + t.decel) / T));
  TimeLaw law;
  for (int k = 0; k < 64; ++k, ++N)
    if (axis_fit(D, v, a, d, accel, decel, T, N, law)) return N;
  return -1;   // not reached: the paper's rounding fits within three counts
}

int sync_laws(const Vec& distance, const Limits& lim, Profile accel, Profile decel, std::vector<TimeLaw>& laws) {
  const double T = lim.tick_seconds();
  const int n = static_cast<int>(distance.size());
  int N = 0;
  for (int i = 0; i < n; ++i) {
    const double D = std::abs(distance[i]);
    if (!(D > 1e-12)) continue;
    const int Ni = axis_min_ticks(D, lim.vmax()[i], lim.amax()[i], lim.dmax()[i], accel, decel, T);
    if (Ni < 0) return -1;
    N = std::max(N, Ni);
  }
  laws.assign(n, TimeLaw{});
  for (int i = 0; i < n; ++i) {
    const double D = std::abs(distance[i]) > 1e-12 ? std::abs(distance[i]) : 0.0;
    if (!axis_fit(D, lim.vmax()[i], lim.amax()[i], lim.dmax()[i], accel, decel, T, N, laws[i])) return -1;
  }
  return N;
}

}  // namespace ups::plan

// The shape of one acceleration or deceleration phase of Cheng's point-to-point law (§4.1),
// shared by the paper's timing (timing.cpp) and the synchronized timing (sync.cpp): from rest
// to speed V over a phase of length L, at time τ into it, the distance x, speed v and
// acceleration a. Square wave: a = V/L constant. Half-sine: a = (π/2)(V/L)·sin(πτ/L), so that
// v = V(1 − cos(πτ/L))/2 and x = V(τ − sin(πτ/L)·L/π)/2.
#pragma once

#include <cmath>

#include "ups/planner.hpp"

namespace ups::plan::detail {

inline void ramp_shape(Profile p, double V, double L, double tau, double& x, double& v, double& a) {
  if (p == Profile::Square) {
    a = V / L;
    v = a * tau;
    x = a * tau * tau / 2;
  } else {
    const double w = kin::kPi / L;
    a = (kin::kPi / 2) * (V / L) * std::sin(w * tau);
    v = V * (1 - std::cos(w * tau)) / 2;
    x = V * (tau - std::sin(w * tau) / w) / 2;
  }
}

}  // namespace ups::plan::detail

// How the planner writes numbers and limits in its messages: the language's units (in, deg),
// six significant digits.
#pragma once

#include <sstream>
#include <string>

#include "ups/kinematics.hpp"

namespace ups::plan::text {

inline std::string num(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

/// "12.5 in", "90 deg" (`per`: "/s", "/s²" for rates).
inline std::string value(kin::Unit u, double internal, const char* per = "") {
  return num(kin::to_external(u, internal)) + " " + std::string(kin::unit_name(u)) + per;
}

/// "target beyond the limit of joint 9 (phi9): 10 deg is outside [50 deg, 130 deg]"
template <class Spec>
std::string beyond_limit(const char* what, int index, const Spec& spec, double v) {
  return std::string("target beyond the limit of ") + what + " " + std::to_string(index + 1) + " (" + spec.name +
         "): " + value(spec.unit, v) + " is outside [" + value(spec.unit, spec.min) + ", " + value(spec.unit, spec.max) + "]";
}

}  // namespace ups::plan::text

// The feedforward model and the cycle-accurate servo emulator. The laws are stated in
// ups/runtime.hpp, above the declarations.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "ups/drivers.hpp"

namespace ups::rt {

namespace {
constexpr double kPi = kin::kPi;
double coulomb_term(double C, double qd) { return C * std::atan(qd) * 2 / kPi; }
// Static friction of the emulated plant, as a fraction of its Coulomb level C.
constexpr double kStiction = 0.1;
}  // namespace

Vec feedforward(const std::vector<AxisDynamics>& model, const Vec& qd, const Vec& qdd) {
  Vec f = Vec::Zero(qd.size());
  if (model.empty()) return f;
  for (int i = 0; i < qd.size(); ++i) {
    const AxisDynamics& m = model[i];
    f[i] = m.inertia * qdd[i] + m.gravity + coulomb_term(m.coulomb, qd[i]);
  }
  return f;
}

std::vector<AxisDynamics> default_dynamics(const kin::RobotInfo& info) {
  std::vector<AxisDynamics> d(info.actuators.size());
  for (std::size_t i = 0; i < d.size(); ++i) {
    const auto& a = info.actuators[i];
    d[i].inertia = 1.0;
    d[i].force_limit = 3.0 * std::max(a.amax, a.dmax) * d[i].inertia;
    d[i].gravity = i < 3 ? 0.25 * d[i].force_limit : 0.0;
    d[i].coulomb = 0.05 * d[i].force_limit;
    d[i].viscous = 0.0;
  }
  return d;
}

ServoEmulator::ServoEmulator(const kin::RobotInfo& info) : ServoEmulator(info, default_dynamics(info)) {}

ServoEmulator::ServoEmulator(const kin::RobotInfo& info, std::vector<AxisDynamics> model)
    : info_(info), model_(std::move(model)) {
  const int n = static_cast<int>(info.actuators.size());
  cycle_ = info.timing.tick_ms / 1000.0;
  servo_dt_ = info.timing.servo_ms / 1000.0;
  plant_ = model_;
  axes_.resize(n);
  for (int i = 0; i < n; ++i) {
    const auto& a = info.actuators[i];
    plant_[i].inertia = 1.1 * model_[i].inertia;                              // 10 % heavier than modelled
    plant_[i].viscous = 0.02 * model_[i].force_limit / std::max(a.vmax, 1e-9);  // 2 % of F at vmax
    Axis& ax = axes_[i];
    // Encoder counts per internal unit: the file gives counts per inch or per degree.
    ax.counts_per_internal = a.unit == kin::Unit::Degree ? a.counts_per_unit * 180.0 / kPi : a.counts_per_unit;
    const double wn = 2 * kPi * 8.0, m = model_[i].inertia;
    // PID in counts: u [force] = K·e [counts]; gains on the physical error divided by counts.
    const double k = 1.0 / ax.counts_per_internal;
    ax.kp = m * wn * wn * k;              // with kd: s² + 2ζωn s + ωn², ζ = 1
    ax.kd = 2.0 * m * wn * k;
    ax.ki = ax.kp * wn / 4.0;
  }
  max_err_ = Vec::Zero(n);
  last_sp_ = Vec::Zero(n);
}

void ServoEmulator::start(const Vec& q) {
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    Axis& ax = axes_[i];
    ax.q = q[i];
    ax.qd = 0;
    ax.integral = 0;
    ax.prev_err = 0;
    ax.r_from = ax.r_to = q[i] * ax.counts_per_internal;
    ax.y = std::round(ax.r_to);
    // Hold the arm against gravity from the first sample.
    ax.ff_from = ax.ff_to = model_[i].gravity;
  }
  last_sp_ = q;
  phase_ = 0;
  fault_.clear();   // a new session
  fault_axis_ = -1;
}

void ServoEmulator::send(const Command& c) {
  if (!fault_.empty()) return;   // tripped: set points are not followed
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    Axis& ax = axes_[i];
    ax.r_from = ax.r_to;
    ax.r_to = c.q[i] * ax.counts_per_internal;
    ax.ff_from = ax.ff_to;
    ax.ff_to = c.feedforward.size() == static_cast<int>(axes_.size()) ? c.feedforward[i] : 0.0;
  }
  last_sp_ = c.q;
  tick_ = c.tick;
  phase_ = 0;
  cycle_start_ = axes_;
}

// Settled: the cycle that just ran had the same set point (and feedforward) at both ends and
// brought every axis back to the state it started from, bit for bit: the next cycle on the
// same set point is the same computation on the same numbers, so it changes nothing either.
bool ServoEmulator::settled() const {
  if (!fault_.empty() || cycle_start_.size() != axes_.size()) return false;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    const Axis &a = axes_[i], &b = cycle_start_[i];
    if (a.r_from != a.r_to || a.ff_from != a.ff_to) return false;
    if (a.q != b.q || a.qd != b.qd || a.integral != b.integral || a.prev_err != b.prev_err || a.u != b.u) return false;
  }
  return true;
}

void ServoEmulator::skip(long cycles) {
  samples_ += cycles * std::max(1L, std::lround(cycle_ / servo_dt_));
}

void ServoEmulator::clock(double dt) {
  // The servo boards sample every T_s, whatever the host's clock period T_c is.
  due_ += dt;
  while (due_ > servo_dt_ * (1 - 1e-9)) {
    due_ -= servo_dt_;
    sample(servo_dt_);
  }
}

void ServoEmulator::sample(double dt) {
  if (!fault_.empty()) {   // tripped: amplifiers off, the brakes hold every axis
    ++samples_;
    return;
  }
  // The sample happens at the start of this servo period; the plant then runs to its end.
  const double f = std::min(phase_ / cycle_, 1.0);
  phase_ += dt;
  constexpr int kSub = 8;
  const double h = dt / kSub;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    Axis& ax = axes_[i];
    const AxisDynamics& p = plant_[i];
    // The servo sample: read the encoder, compute the law, hold u for the sample.
    const double r = ax.r_from + (ax.r_to - ax.r_from) * f;
    const double ff = ax.ff_from + (ax.ff_to - ax.ff_from) * f;
    const double y = std::round(ax.q * ax.counts_per_internal);
    ax.y = y;
    const double e = r - y;
    const double deriv = (e - ax.prev_err) / dt;
    double u = ax.kp * e + ax.ki * (ax.integral + e * dt) + ax.kd * deriv + ff;
    const double F = model_[i].force_limit;
    if (F > 0 && std::abs(u) > F) {
      u = std::clamp(u, -F, F);   // saturated: do not integrate (anti-windup)
    } else {
      ax.integral += e * dt;
    }
    ax.prev_err = e;
    ax.u = u;
    // The plant over the sample.
    for (int s = 0; s < kSub; ++s) {
      const double drive = u - p.gravity;
      if (ax.qd == 0 && std::abs(drive) <= kStiction * p.coulomb) continue;   // stuck: static friction holds it
      const double acc = (drive - coulomb_term(p.coulomb, ax.qd) - p.viscous * ax.qd) / p.inertia;
      const double qd = ax.qd + acc * h;
      ax.qd = ax.qd != 0 && (qd > 0) != (ax.qd > 0) ? 0.0 : qd;   // it comes to rest rather than reverse in a sub-step
      ax.q += ax.qd * h;
    }
  }
  ++samples_;
  for (std::size_t i = 0; i < axes_.size() && fault_.empty(); ++i) {
    const Axis& ax = axes_[i];
    const double err_counts = std::abs(ax.r_from + (ax.r_to - ax.r_from) * std::min(phase_ / cycle_, 1.0) -
                                       ax.q * ax.counts_per_internal);
    if (!std::isfinite(ax.q) || !std::isfinite(ax.qd) || !(err_counts <= kFollowingErrorCounts)) trip(i, err_counts);
  }
  // Following error against the set point in force at the end of the cycle.
  if (phase_ >= cycle_ - 1e-12)
    for (std::size_t i = 0; i < axes_.size(); ++i)
      max_err_[i] = std::max(max_err_[i], std::abs(last_sp_[i] - axes_[i].q));
}

void ServoEmulator::trip(std::size_t axis, double err_counts) {
  const auto& a = info_.actuators[axis];
  const double per_internal = axes_[axis].counts_per_internal;
  const double err = std::isfinite(err_counts) ? err_counts : std::numeric_limits<double>::infinity();
  std::ostringstream o;
  o.precision(4);
  o << "servo fault: actuator " << axis + 1 << " (" << a.name << ") following error " << err << " counts ("
    << kin::to_external(a.unit, err / per_internal) << (a.unit == kin::Unit::Degree ? " deg" : " in") << ") exceeds "
    << kFollowingErrorCounts << " counts (" << kin::to_external(a.unit, kFollowingErrorCounts / per_internal)
    << (a.unit == kin::Unit::Degree ? " deg" : " in") << ") at tick " << tick_ << ", after " << samples_
    << " servo samples; amplifiers off, brakes on";
  fault_ = o.str();
  fault_axis_ = static_cast<int>(axis);
  // The amplifiers are off and the brakes hold each axis where it stopped (a state that is
  // no longer finite is held at the last finite position the encoder read).
  for (Axis& ax : axes_) {
    if (!std::isfinite(ax.q)) ax.q = ax.y / ax.counts_per_internal;
    ax.qd = 0;
    ax.u = 0;
  }
  io_.outputs_off();
}

const Vec& ServoEmulator::measured() const {
  Vec& m = measured_;
  if (m.size() != static_cast<int>(axes_.size())) m.resize(static_cast<int>(axes_.size()));
  for (std::size_t i = 0; i < axes_.size(); ++i)
    m[i] = std::round(axes_[i].q * axes_[i].counts_per_internal) / axes_[i].counts_per_internal;
  return m;
}

}  // namespace ups::rt

namespace ups::rt {
std::optional<DriverFault> ServoEmulator::fault() const {
  if (fault_.empty()) return std::nullopt;
  return DriverFault(DriverFault::Kind::BoardTripped, tick_, fault_axis_, fault_);
}
}  // namespace ups::rt

// The feedforward models and the servo emulator. The laws are stated in ups/drivers.hpp,
// above the declarations.
#include <algorithm>
#include <cmath>
#include <limits>

#include "ups/drivers.hpp"

namespace ups::rt {

namespace {
constexpr double kPi = kin::kPi;
double coulomb_term(double C, double qd) { return C * std::atan(qd) * 2 / kPi; }
// Round to the nearest integer, ties to even, for |x| < 2^51 (encoder counts, DAC values):
// two additions, exact in IEEE double, the same bits on every machine, and no libm call in
// the servo sample. Not finite stays not finite.
inline double round_even(double x) {
  constexpr double k = 6755399441055744.0;   // 1.5 · 2^52
  return (x + k) - k;
}
double counts_per(const kin::ActuatorSpec& a) {
  return a.unit == kin::Unit::Degree ? a.counts_per_unit * 180.0 / kPi : a.counts_per_unit;
}
}  // namespace

// ---- quantisation: the board protocol's (to_counts and to_dac are wire.cpp's) -------------

double from_dac(std::int16_t dac, double limit) { return limit > 0 ? dac / 32767.0 * limit : 0.0; }

// ---- feedforward -----------------------------------------------------------------------------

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

std::vector<AxisDynamics> default_dynamics(const kin::Robot& robot) {
  const auto& info = robot.info();
  if (!info.dynamics) return default_dynamics(info);
  const kin::Dynamics dyn(robot);
  kin::Dynamics::ActuatorModel m;
  const Vec home = robot.home();
  if (!dyn.actuator_model(home, Vec::Zero(home.size()), 0, nullptr, m))
    throw DriverError(info.source + ": dynamics: the direct map fails at home");
  std::vector<AxisDynamics> d(info.actuators.size());
  for (std::size_t i = 0; i < d.size(); ++i) {
    const auto& dr = info.dynamics->drives[i];
    d[i].inertia = m.M(i, i);
    d[i].gravity = m.gravity[i];
    d[i].coulomb = dr.coulomb;
    d[i].viscous = dr.viscous;
    d[i].force_limit = dr.force_limit;
  }
  return d;
}

std::string_view feedforward_mode_name(FeedforwardMode m) {
  switch (m) {
    case FeedforwardMode::Off: return "off";
    case FeedforwardMode::Paper: return "paper";
    case FeedforwardMode::Full: return "full";
  }
  return "?";
}

std::optional<FeedforwardMode> parse_feedforward_mode(std::string_view s) {
  if (s == "off") return FeedforwardMode::Off;
  if (s == "paper") return FeedforwardMode::Paper;
  if (s == "full") return FeedforwardMode::Full;
  return std::nullopt;
}

Feedforward::Feedforward(const kin::Robot& robot, FeedforwardMode mode)
    : mode_(mode), axes_(default_dynamics(robot)) {
  if (robot.info().dynamics) dyn_.emplace(robot);
}

void Feedforward::compute(const Vec& q, const Vec& qd, const Vec& qdd, double payload_lb, Vec& f) const {
  const int n = static_cast<int>(q.size());
  f = Vec::Zero(n);
  if (mode_ == FeedforwardMode::Off) return;
  if (!dyn_) {
    f = feedforward(axes_, qd, qdd);
    return;
  }
  if (mode_ == FeedforwardMode::Full) {
    if (!dyn_->actuator_forces(q, qd, qdd, payload_lb, f)) f = Vec::Zero(n);   // (the set points are checked: not seen)
  } else {
    // §5: principal inertia and gravity of joints 1–6; joint 3's crank alone (Eq. 48).
    kin::Dynamics::ActuatorModel m;
    if (!dyn_->actuator_model(q, Vec::Zero(n), payload_lb, nullptr, m)) return;
    Vec g6 = m.gphi;
    for (int j = 6; j < g6.size(); ++j) g6[j] = 0;
    const Vec grav = m.J.transpose() * g6;
    for (int i = 0; i < std::min(n, 6); ++i) {
      double inertia = m.M(i, i);
      if (i == 2) {
        const double j3 = m.J(2, 2);
        inertia = dyn_->own_inertia(2) * j3 * j3 + dyn_->spec().drives[2].rotor;
      }
      f[i] = inertia * qdd[i] + grav[i];
    }
  }
  for (int i = 0; i < n; ++i) f[i] += coulomb_term(axes_[i].coulomb, qd[i]);
}

// ---- the servo emulator -----------------------------------------------------------------------

ServoEmulator::ServoEmulator(const kin::RobotInfo& info) : ServoEmulator(info, default_dynamics(info)) {}

ServoEmulator::ServoEmulator(const kin::RobotInfo& info, std::vector<AxisDynamics> model) : info_(info) {
  init(std::move(model));
}

ServoEmulator::ServoEmulator(const kin::Robot& robot, Options opt)
    : ServoEmulator(robot, default_dynamics(robot), std::move(opt)) {}

ServoEmulator::ServoEmulator(const kin::Robot& robot, std::vector<AxisDynamics> model, Options opt)
    : info_(robot.info()), opt_(std::move(opt)) {
  if (robot.info().dynamics) dyn_.emplace(robot);
  init(std::move(model));
}

void ServoEmulator::init(std::vector<AxisDynamics> model) {
  model_ = std::move(model);
  n_ = static_cast<int>(info_.actuators.size());
  servo_dt_ = info_.timing.servo_ms / 1000.0;
  per_cycle_ = std::max(1, static_cast<int>(std::lround(info_.timing.tick_ms / info_.timing.servo_ms)));
  const int n = n_;
  Axes& a = ax_;
  for (Vec* v : {&a.cpi, &a.icpi, &a.kp, &a.ki, &a.kd, &a.dac_force, &a.coulomb, &a.stiction, &a.viscous, &a.q, &a.qd,
                 &a.integral, &a.prev_e, &a.u, &a.c_prev, &a.c_from, &a.c_to, &a.r1, &a.r2, &a.d_from, &a.d_to, &a.y, &a.r})
    *v = Vec::Zero(n);
  const double T = servo_dt_;
  const double wn = 2 * kPi * 8.0;
  for (int i = 0; i < n; ++i) {
    const auto& act = info_.actuators[i];
    const AxisDynamics& m = model_[i];
    a.cpi[i] = counts_per(act);
    a.icpi[i] = 1.0 / a.cpi[i];
    const double F = m.force_limit > 0 ? m.force_limit : 1.0;
    a.dac_force[i] = F / 32767.0;
    // (s² + 2ωs + ω²)(s + ω/4) for the loop m s³ + Kd s² + Kp s + Ki; in DAC counts per count.
    const double to_dac_per_count = 32767.0 / (F * a.cpi[i]);
    a.kp[i] = 1.5 * m.inertia * wn * wn * to_dac_per_count;
    a.ki[i] = 0.25 * m.inertia * wn * wn * wn * T * to_dac_per_count;
    a.kd[i] = 2.25 * m.inertia * wn / T * to_dac_per_count;
    if (dyn_) {
      a.coulomb[i] = opt_.coulomb_scale * m.coulomb;
      a.viscous[i] = m.viscous;
    } else {
      a.coulomb[i] = m.coulomb;
      a.viscous[i] = 0.02 * m.force_limit / std::max(act.vmax, 1e-9);   // 2 % of F at vmax
    }
    // Break-away friction at least the Coulomb level (an axis that breaks away moves with the
    // drive, never against it).
    a.stiction[i] = std::max(dyn_ ? opt_.stiction_scale : 1.0, 1.0) * a.coulomb[i];
  }
  stats_.max_error = stats_.max_error_counts = stats_.sum_sq_error = Vec::Zero(n);
  stats_.saturated = Vec::Zero(n);
  // The carriage: one more axis of the same law with its own chosen numbers (the header).
  if (const auto& spec = info_.carriage) {
    CarriageAxis& c = car_;
    c.present = true;
    c.cpi = spec->counts_per_unit;
    const CarriageDrive drive = carriage_drive(*spec);   // (the board protocol's scale too)
    c.mass = drive.mass;        // lbf·s²/in
    c.weight = drive.weight;    // lbf
    c.force = drive.force_limit;
    c.dac_force = c.force / 32767.0;
    c.coulomb = drive.coulomb;
    c.stiction = 1.5 * c.coulomb;
    const double to_dac_per_count = 32767.0 / (c.force * c.cpi);
    c.kp = 1.5 * c.mass * wn * wn * to_dac_per_count;
    c.ki = 0.25 * c.mass * wn * wn * wn * T * to_dac_per_count;
    c.kd = 2.25 * c.mass * wn / T * to_dac_per_count;
    start_carriage(spec->home);
  }
  minv_ = kin::Matrix::Zero(n, n);
  bias_ = Vec::Zero(n);
  q_model_ = Vec::Zero(n);
}

void ServoEmulator::carriage_gains(double& kp, double& ki, double& kd, double& force_limit) const {
  kp = car_.kp;
  ki = car_.ki;
  kd = car_.kd;
  force_limit = car_.force;
}

namespace {
double carriage_counts(double cpi, double c) {
  const double x = std::round(c * cpi);
  return std::isfinite(x) ? std::clamp(x, -2147483647.0, 2147483647.0) : 0.0;
}
}  // namespace

// The carriage stands at c, held against its weight from the first sample.
void ServoEmulator::start_carriage(double c) {
  CarriageAxis& a = car_;
  if (!a.present) return;
  a.q = c;
  a.qd = a.integral = a.prev_e = 0;
  a.c_prev = a.c_from = a.c_to = a.y = a.r = carriage_counts(a.cpi, c);
  a.r1 = a.r2 = 0;
  a.d_from = a.d_to = a.u = to_dac(a.weight, a.force);
  a.idle = false;
  car_start_ = car_;
}

void ServoEmulator::carriage_sample(double& reference, double& encoder, double& drive) const {
  const CarriageAxis& a = car_;
  reference = a.present ? a.r / a.cpi : 0.0;
  encoder = a.present ? a.y / a.cpi : 0.0;
  drive = a.present ? a.u * a.dac_force : 0.0;
}

double ServoEmulator::measured_carriage() const { return car_.present ? std::round(car_.q * car_.cpi) / car_.cpi : 0.0; }

// One servo sample of the carriage: the law of the arm's axes (sample_axes), on one axis.
void ServoEmulator::sample_carriage() {
  CarriageAxis& a = car_;
  if (a.idle) {   // an exact fixed point (a carriage at rest on a constant target): nothing would change
    const double e = (a.r - a.y) / a.cpi;   // (its following error and saturation stay as they were)
    stats_.carriage_sum_sq_error += e * e;
    stats_.carriage_saturated += car_saturated_ ? 1 : 0;
    return;
  }
  const double q0 = a.q, qd0 = a.qd, i0 = a.integral, e0 = a.prev_e, u0 = a.u, y0 = a.y, r0 = a.r;
  const double T = servo_dt_;
  const double f = static_cast<double>(std::min(k_ - 1, per_cycle_)) / per_cycle_;   // k_ was advanced by the arm's sample
  const double y = round_even(a.q * a.cpi);
  const double r = round_even(a.c_from + f * (a.r1 + f * a.r2));
  const double e = r - y;
  a.y = y;
  a.r = r;
  const double ff = a.d_from + (a.d_to - a.d_from) * f;
  const double raw = round_even(a.kp * e + a.ki * (a.integral + e) + a.kd * (e - a.prev_e) + ff);
  const double u = std::clamp(raw, -32767.0, 32767.0);
  if (u == raw) a.integral += e;   // anti-windup: the integral holds while saturated
  a.prev_e = e;
  a.u = u;
  a.max_error_counts = std::max(a.max_error_counts, std::abs(e));
  car_saturated_ = u != raw;
  stats_.carriage_saturated += car_saturated_ ? 1 : 0;
  stats_.carriage_sum_sq_error += (e / a.cpi) * (e / a.cpi);
  const double drive = u * a.dac_force - a.weight;
  const double v = a.qd;
  if (v == 0 && std::abs(drive) <= a.stiction) {   // held by static friction
    a.idle = a.r1 == 0 && a.r2 == 0 && a.d_from == a.d_to && a.q == q0 && a.qd == qd0 && a.integral == i0 && a.prev_e == e0 &&
             a.u == u0 && a.y == y0 && a.r == r0;
    return;
  }
  const double fric = v == 0 ? (drive < 0 ? -a.coulomb : a.coulomb) : (v < 0 ? -a.coulomb : a.coulomb);
  const double acc = (drive - fric) / a.mass;
  const double v1 = v + T * acc;
  const bool stops = v != 0 && ((v1 > 0) != (v > 0));
  a.q += stops ? -0.5 * v * v / acc : T * v + 0.5 * T * T * acc;
  a.qd = stops ? 0.0 : v1;
  if (!(std::abs(r - y) <= kFollowingErrorCounts) || !std::isfinite(a.q) || !std::isfinite(a.qd)) {
    const double err = std::abs(r - y);
    fault_.clear();
    fault_.format("servo fault: the carriage's following error %.4g counts (%.4g in) exceeds %.4g counts (%.4g in)", err,
                  err / a.cpi, kFollowingErrorCounts, kFollowingErrorCounts / a.cpi);
    fault_ << " at tick " << tick_ << ", after " << samples_ << " servo samples; amplifiers off, brakes on";
    fault_axis_ = n_;
    if (!std::isfinite(a.q)) a.q = a.y / a.cpi;
    a.qd = 0;
    a.u = 0;
    for (int i = 0; i < n_; ++i) {
      ax_.qd[i] = 0;
      ax_.u[i] = 0;
    }
    io_.outputs_off();
  }
}

void ServoEmulator::gains(int i, double& kp, double& ki, double& kd) const {
  kp = ax_.kp[i];
  ki = ax_.ki[i];
  kd = ax_.kd[i];
}

void ServoEmulator::start(const Vec& q) {
  Axes& a = ax_;
  for (int i = 0; i < n_; ++i) {
    a.q[i] = q[i];
    a.qd[i] = 0;
    a.integral[i] = 0;
    a.prev_e[i] = 0;
    a.c_prev[i] = a.c_from[i] = a.c_to[i] = to_counts(info_.actuators[i], q[i]);
    a.r1[i] = a.r2[i] = 0;
    a.y[i] = a.r[i] = a.c_to[i];
  }
  have_model_ = false;
  update_model();
  // Hold the arm against gravity from the first sample: the feedforward of rest.
  for (int i = 0; i < n_; ++i) {
    a.d_from[i] = a.d_to[i] = to_dac(bias_[i], model_[i].force_limit);
    a.u[i] = a.d_to[i];
  }
  k_ = 0;
  have_cycle_start_ = false;
  fault_.clear();   // a new session
  fault_axis_ = -1;
}

void ServoEmulator::send(const Command& c) {
  std::int32_t target[kin::kMaxAxes];
  std::int16_t ff[kin::kMaxAxes];
  const bool with_ff = c.feedforward.size() == n_;
  for (int i = 0; i < n_; ++i) {
    target[i] = to_counts(info_.actuators[i], c.q[i]);
    ff[i] = with_ff ? to_dac(c.feedforward[i], model_[i].force_limit) : std::int16_t{0};
  }
  send_counts(c.tick, target, ff);
  if (car_.present)
    send_carriage_counts(static_cast<std::int32_t>(carriage_counts(car_.cpi, c.carriage)), to_dac(c.carriage_ff, car_.force));
}

// The carriage's target and feedforward, as the arm's (send_counts).
void ServoEmulator::send_carriage_counts(std::int32_t target, std::int16_t ff) {
  if (!car_.present || !fault_.empty()) return;
  CarriageAxis& a = car_;
  a.c_prev = a.c_from;
  a.c_from = a.c_to;
  a.c_to = target;
  a.r1 = 0.5 * (a.c_to - a.c_prev);
  a.r2 = 0.5 * (a.c_to + a.c_prev) - a.c_from;
  a.d_from = a.d_to;
  a.d_to = ff;
  a.idle = false;
  car_start_ = car_;
}

void ServoEmulator::send_counts(long tick, const std::int32_t* target, const std::int16_t* ff) {
  if (!fault_.empty()) return;   // tripped: set points are not followed
  Axes& a = ax_;
  for (int i = 0; i < n_; ++i) {
    a.c_prev[i] = a.c_from[i];
    a.c_from[i] = a.c_to[i];
    a.c_to[i] = target[i];
    // The parabola through the last three targets: r(τ) = c₁ + τ·r1 + τ²·r2.
    a.r1[i] = 0.5 * (a.c_to[i] - a.c_prev[i]);
    a.r2[i] = 0.5 * (a.c_to[i] + a.c_prev[i]) - a.c_from[i];
    a.d_from[i] = a.d_to[i];
    a.d_to[i] = ff[i];
  }
  tick_ = tick;
  k_ = 0;
  cycle_start_ = ax_;
  have_cycle_start_ = true;
  // The plant's configuration-dependent inertia and bias, once per trajectory cycle.
  update_model();
}

namespace {
// M⁻¹ of a symmetric positive definite matrix by Cholesky, M = L·Lᵀ, M⁻¹ = L⁻ᵀ·L⁻¹: plain
// loops for the 10 × 10 of the arm (Eigen's blocked solver is built for larger ones).
bool invert_spd(const kin::Matrix& M, kin::Matrix& inv) {
  const int n = static_cast<int>(M.rows());
  double L[kin::kMaxAxes][kin::kMaxAxes] = {}, Li[kin::kMaxAxes][kin::kMaxAxes] = {};
  for (int j = 0; j < n; ++j) {
    double d = M(j, j);
    for (int k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
    if (!(d > 0)) return false;
    L[j][j] = std::sqrt(d);
    for (int i = j + 1; i < n; ++i) {
      double s = M(i, j);
      for (int k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
      L[i][j] = s / L[j][j];
    }
  }
  for (int j = 0; j < n; ++j) {   // L⁻¹, lower triangular, column by column
    Li[j][j] = 1 / L[j][j];
    for (int i = j + 1; i < n; ++i) {
      double s = 0;
      for (int k = j; k < i; ++k) s -= L[i][k] * Li[k][j];
      Li[i][j] = s / L[i][i];
    }
  }
  inv.resize(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j <= i; ++j) {
      double s = 0;
      for (int k = i; k < n; ++k) s += Li[k][i] * Li[k][j];
      inv(i, j) = inv(j, i) = s;
    }
  return true;
}
}  // namespace

// The plant's model at its present state. At rest on the configuration of the last update
// nothing is recomputed, so that a servo at rest is at an exact fixed point.
void ServoEmulator::update_model() {
  if (!dyn_) {
    if (have_model_) return;
    for (int i = 0; i < n_; ++i) {
      minv_(i, i) = 1.0 / (1.1 * model_[i].inertia);   // 10 % heavier than modelled
      bias_[i] = model_[i].gravity;
    }
    have_model_ = true;
    return;
  }
  if (have_model_ && ax_.qd.isZero(0) && ax_.q == q_model_) return;
  const Vec* seed = have_model_ ? &phi_seed_ : nullptr;
  if (!dyn_->actuator_model(ax_.q, ax_.qd, opt_.package_lb, seed, am_)) {
    if (!have_model_) throw DriverError("servo emulator: the direct map fails at the arm's position");
    return;   // (keeps the last model: a configuration the planner would not send)
  }
  phi_seed_ = am_.phi;
  if (!invert_spd(am_.M, minv_)) {
    if (!have_model_) throw DriverError("servo emulator: the arm's inertia is not positive definite");
    return;
  }
  bias_ = am_.bias;
  q_model_ = ax_.q;
  have_model_ = true;
}

// The carriage's part of settled(): its targets constant and its state as the cycle found it
// (whether its samples found a fixed point, `idle`, is not its state).
bool ServoEmulator::carriage_settled() const {
  CarriageAxis now = car_;
  now.idle = car_start_.idle;
  return now.c_prev == now.c_from && now.c_from == now.c_to && now.d_from == now.d_to && now == car_start_;
}

bool ServoEmulator::settled() const {
  if (!fault_.empty() || !have_cycle_start_) return false;
  const Axes &a = ax_, &b = cycle_start_;
  return a.c_prev == a.c_from && a.c_from == a.c_to && a.d_from == a.d_to && a.q == b.q && a.qd == b.qd && a.integral == b.integral &&
         a.prev_e == b.prev_e && a.u == b.u &&
         (!car_.present || carriage_settled());
}

void ServoEmulator::skip(long cycles) {
  const long s = cycles * per_cycle_;
  samples_ += s;
  stats_.samples += s;
  for (int i = 0; i < n_; ++i) {
    const double e = (ax_.r[i] - ax_.y[i]) / ax_.cpi[i];
    stats_.sum_sq_error[i] += e * e * static_cast<double>(s);
  }
  if (car_.present) {   // settled: the carriage's error and saturation are its last sample's
    const double e = (car_.r - car_.y) / car_.cpi;
    stats_.carriage_sum_sq_error += e * e * static_cast<double>(s);
    stats_.carriage_saturated += car_saturated_ ? s : 0;
  }
}

void ServoEmulator::clock(double dt) {
  // The servo boards sample every T_s, whatever the host's clock period T_c is.
  due_ += dt;
  while (due_ > servo_dt_ * (1 - 1e-9)) {
    due_ -= servo_dt_;
    sample();
  }
}

ServoStats ServoEmulator::stats() const {
  ServoStats s = stats_;
  s.carriage_max_error = car_.present ? car_.max_error_counts / car_.cpi : 0.0;
  s.carriage_max_error_counts = car_.present ? car_.max_error_counts : 0.0;
  s.max_error = Vec(n_);
  for (int i = 0; i < n_; ++i) s.max_error[i] = s.max_error_counts[i] / ax_.cpi[i];
  return s;
}

// One servo sample of every axis. Written as straight loops over the axes without branches
// (selects instead), so that the compiler keeps them in vector registers: the emulator's
// budget is a fifth of a microsecond per sample for all ten axes.
void ServoEmulator::sample() {
  if (!fault_.empty()) {   // tripped: amplifiers off, the brakes hold every axis
    ++samples_;
    ++stats_.samples;
    return;
  }
  if (opt_.update_every_sample && k_ > 0) update_model();
  // The UPSarm's ten axes with the count known to the compiler (its loops unrolled into
  // vector operations); any other count the same code with a run-time bound.
  if (n_ == 10) sample_axes<10>();
  else sample_axes<0>();
  if (car_.present && fault_.empty()) sample_carriage();
}

template <int N>
void ServoEmulator::sample_axes() {
  Axes& a = ax_;
  const int n = N > 0 ? N : n_;
  const double T = servo_dt_, half_T2 = 0.5 * T * T;
  const double f = static_cast<double>(std::min(k_, per_cycle_)) / per_cycle_;
  double w[kin::kMaxAxes], stuck[kin::kMaxAxes];
  double* __restrict q = a.q.data();
  double* __restrict qd = a.qd.data();
  double* __restrict integ = a.integral.data();
  double* __restrict prev = a.prev_e.data();
  double* __restrict uo = a.u.data();
  double* __restrict yo = a.y.data();
  double* __restrict ro = a.r.data();
  double* __restrict emax = stats_.max_error_counts.data();
  double* __restrict esq = stats_.sum_sq_error.data();
  double* __restrict sat = stats_.saturated.data();
  const double *cpi = a.cpi.data(), *c1 = a.c_from.data(), *r1 = a.r1.data(), *r2 = a.r2.data(),
               *d0 = a.d_from.data(), *d1 = a.d_to.data(), *kp = a.kp.data(), *ki = a.ki.data(), *kd = a.kd.data(),
               *dac = a.dac_force.data(), *bias = bias_.data(), *coul = a.coulomb.data(), *stic = a.stiction.data(),
               *visc = a.viscous.data(), *icpi = a.icpi.data();
  for (int i = 0; i < n; ++i) {
    // The servo sample: read the encoder, compute the law, hold the DAC value for the sample.
    const double y = round_even(q[i] * cpi[i]);
    const double r = round_even(c1[i] + f * (r1[i] + f * r2[i]));
    const double e = r - y;
    yo[i] = y;
    ro[i] = r;
    const double ff = d0[i] + (d1[i] - d0[i]) * f;
    const double in = integ[i] + e;
    const double raw = round_even(kp[i] * e + ki[i] * in + kd[i] * (e - prev[i]) + ff);
    // Saturated at ±32767: clamp(x) = (|x + L| − |x − L|)/2, exact for whole numbers (and
    // no branch).
    const double u = 0.5 * (std::abs(raw + 32767.0) - std::abs(raw - 32767.0));
    const bool saturated = u != raw;   // the integral holds (anti-windup)
    integ[i] += saturated ? 0.0 : e;
    sat[i] += saturated ? 1.0 : 0.0;
    prev[i] = e;
    uo[i] = u;
    // Following error at this sample, the board's view: reference against encoder.
    const double ae = std::abs(e);
    emax[i] = 0.5 * (emax[i] + ae + std::abs(emax[i] - ae));   // max, exact for whole counts
    const double ei = e * icpi[i];
    esq[i] += ei * ei;
  }
  for (int i = 0; i < n; ++i) {
    // The plant's net force: the drive against bias and friction. At rest, static friction
    // holds an axis while |drive| ≤ its break-away level; moving, Coulomb and viscous.
    const double drive = uo[i] * dac[i] - bias[i];
    const double v = qd[i];
    const bool rest = v == 0;
    const bool held = rest & (drive <= stic[i]) & (drive >= -stic[i]);
    const double ci = coul[i], vi = visc[i];   // (loaded whatever the branch: no conditional load)
    const double fric = rest ? (drive < 0 ? -ci : ci) : (v < 0 ? -ci : ci) + vi * v;
    w[i] = held ? 0.0 : drive - fric;
    stuck[i] = held ? 1.0 : 0.0;
  }
  // a = M_q⁻¹ w, and the exact step of the double integrator under the held force.
  double acc[kin::kMaxAxes];
  for (int i = 0; i < n; ++i) acc[i] = 0;
  for (int j = 0; j < n; ++j) {
    const double wj = w[j];
    const double* col = &minv_(0, j);
    for (int i = 0; i < n; ++i) acc[i] += col[i] * wj;
  }
  for (int i = 0; i < n; ++i) {
    const double v = qd[i], ai = acc[i];
    const double v1 = v + T * ai;
    // Friction stops a moving axis within the sample: at rest where its velocity reaches zero.
    const bool stops = (v != 0) & ((v1 > 0) != (v > 0));
    const double dq = stops ? -0.5 * v * v / ai : T * v + half_T2 * ai;
    const bool held = stuck[i] != 0;   // held by static friction (its coupling force too)
    q[i] += held ? 0.0 : dq;
    qd[i] = (held || stops) ? 0.0 : v1;
  }
  ++samples_;
  ++stats_.samples;
  ++k_;
  if (opt_.on_sample) {
    Vec cmd(n), m(n), u(n);
    for (int i = 0; i < n; ++i) {
      cmd[i] = a.r[i] / a.cpi[i];
      m[i] = a.y[i] / a.cpi[i];
      u[i] = a.u[i] * a.dac_force[i];
    }
    opt_.on_sample((samples_ - 1) * servo_dt_, cmd, m, u);
  }
  // The board's error limit, and a state that is no longer a number (NaN compares false).
  bool beyond = false;
  for (int i = 0; i < n; ++i) beyond |= !(std::abs(ro[i] - yo[i]) <= kFollowingErrorCounts);
  if (beyond) {
    for (int i = 0; i < n; ++i)
      if (!(std::abs(a.r[i] - a.y[i]) <= kFollowingErrorCounts)) {
        trip(i, std::abs(a.r[i] - a.y[i]));
        return;
      }
  }
  double sum = 0;
  for (int i = 0; i < n; ++i) sum += q[i] * 0 + qd[i] * 0;   // NaN or ±inf in any state makes it NaN
  if (!(sum == 0))
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(q[i]) || !std::isfinite(qd[i])) {
        trip(i, std::numeric_limits<double>::infinity());
        return;
      }
}

void ServoEmulator::trip(int axis, double err_counts) {
  const auto& act = info_.actuators[axis];
  const double per_internal = ax_.cpi[axis];
  const double err = std::isfinite(err_counts) ? err_counts : std::numeric_limits<double>::infinity();
  const char* unit = act.unit == kin::Unit::Degree ? " deg" : " in";
  fault_.clear();
  fault_ << "servo fault: actuator " << axis + 1 << " (" << act.name << ") following error ";
  fault_.format("%.4g counts (%.4g%s) exceeds %.4g counts (%.4g%s)", err, kin::to_external(act.unit, err / per_internal), unit,
                kFollowingErrorCounts, kin::to_external(act.unit, kFollowingErrorCounts / per_internal), unit);
  fault_ << " at tick " << tick_ << ", after " << samples_ << " servo samples; amplifiers off, brakes on";
  fault_axis_ = axis;
  // The amplifiers are off and the brakes hold each axis where it stopped (a state that is
  // no longer finite is held at the last finite position the encoder read).
  for (int i = 0; i < n_; ++i) {
    if (!std::isfinite(ax_.q[i])) ax_.q[i] = ax_.y[i] / ax_.cpi[i];
    ax_.qd[i] = 0;
    ax_.u[i] = 0;
  }
  io_.outputs_off();
}

const Vec& ServoEmulator::measured() const {
  Vec& m = measured_;
  m.resize(n_);
  for (int i = 0; i < n_; ++i) m[i] = std::round(ax_.q[i] * ax_.cpi[i]) / ax_.cpi[i];
  return m;
}

std::optional<DriverFault> ServoEmulator::fault() const {
  if (fault_.empty()) return std::nullopt;
  return DriverFault(DriverFault::Kind::BoardTripped, tick_, fault_axis_, fault_);
}

}  // namespace ups::rt

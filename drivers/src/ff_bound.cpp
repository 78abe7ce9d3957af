// FeedforwardBound: the feedforward a board accepts with a set point. The law is stated in
// ups/drivers.hpp, above the declaration.
#include <algorithm>
#include <cmath>
#include <limits>

#include "ups/drivers.hpp"

namespace ups::rt {

struct FeedforwardBound::Work {
  std::optional<kin::Dynamics> dyn;
  double payload_max = 0;
  Vec abar;                                  // max(amax, dmax) per actuator
  mutable kin::Dynamics::ActuatorModel am;   // the model at the set point
  mutable Vec seed, g6;                      // joints near the last set point; γ's joint torques
  mutable bool have_seed = false;
};

FeedforwardBound::FeedforwardBound(const kin::Robot& robot)
    : info_(robot.info()), axes_(default_dynamics(robot)), work_(std::make_unique<Work>()) {
  const int n = static_cast<int>(info_.actuators.size());
  work_->abar = Vec(n);
  for (int i = 0; i < n; ++i) work_->abar[i] = std::max(info_.actuators[i].amax, info_.actuators[i].dmax);
  if (info_.dynamics) {
    work_->dyn.emplace(robot);
    work_->payload_max = std::max(0.0, info_.dynamics->payload_max);
  }
}

FeedforwardBound::FeedforwardBound(const kin::RobotInfo& info, std::vector<AxisDynamics> model)
    : info_(info), axes_(std::move(model)), work_(std::make_unique<Work>()) {
  const int n = static_cast<int>(info_.actuators.size());
  work_->abar = Vec(n);
  for (int i = 0; i < n; ++i) work_->abar[i] = std::max(info_.actuators[i].amax, info_.actuators[i].dmax);
}

FeedforwardBound::FeedforwardBound(FeedforwardBound&&) noexcept = default;
FeedforwardBound::~FeedforwardBound() = default;

bool FeedforwardBound::rigid_body() const { return work_->dyn.has_value(); }

bool FeedforwardBound::bounds(const Vec& q, const Vec& qd, Vec& lo, Vec& hi) const {
  const int n = static_cast<int>(info_.actuators.size());
  constexpr double inf = std::numeric_limits<double>::infinity();
  lo = Vec::Constant(n, -32767.0);
  hi = Vec::Constant(n, 32767.0);
  Work& w = *work_;
  if (!w.dyn) {   // the decoupled fallback: |f·F/32767 − g| ≤ 1.25·(M·ā + C) + 2·F/32767
    for (int i = 0; i < n && i < static_cast<int>(axes_.size()); ++i) {
      const AxisDynamics& m = axes_[i];
      if (!(m.force_limit > 0)) continue;   // no DAC scale: only the DAC's range
      const double centre = m.gravity / m.force_limit * 32767.0;
      const double half = kMargin * (m.inertia * w.abar[i] + m.coulomb) / m.force_limit * 32767.0 + kQuantisationDac;
      lo[i] = std::max(lo[i], centre - half);
      hi[i] = std::min(hi[i], centre + half);
    }
    return true;
  }
  // The rigid-body model: the hull of full's and paper's ranges at P = 0 and P_max, and of 0.
  Vec l = Vec::Zero(n), h = Vec::Zero(n);
  for (const double P : {0.0, w.payload_max}) {
    if (!w.dyn->actuator_model(q, qd, P, w.have_seed ? &w.seed : nullptr, w.am)) {
      w.have_seed = false;
      return false;
    }
    w.seed = w.am.phi;
    w.have_seed = true;
    w.g6 = w.am.gphi;
    for (int j = 6; j < w.g6.size(); ++j) w.g6[j] = 0;
    for (int i = 0; i < n; ++i) {
      double reach = 0;   // Σ_j |M_ij|·ā_j
      for (int j = 0; j < n; ++j) reach += std::abs(w.am.M(i, j)) * w.abar[j];
      const double b = w.am.bias[i];
      l[i] = std::min(l[i], b - reach);
      h[i] = std::max(h[i], b + reach);
      if (i < 6) {
        double gamma = 0;   // (Jᵀ·[g_1..g_6, 0..0])_i
        for (int j = 0; j < w.g6.size(); ++j) gamma += w.am.J(j, i) * w.g6[j];
        const double own = std::abs(w.am.M(i, i)) * w.abar[i];
        l[i] = std::min(l[i], gamma - own);
        h[i] = std::max(h[i], gamma + own);
      }
    }
    if (!(w.payload_max > 0)) break;
  }
  for (int i = 0; i < n; ++i) {
    const AxisDynamics& m = axes_[i];
    if (!(m.force_limit > 0)) continue;
    const double scale = 32767.0 / m.force_limit;
    const double centre = 0.5 * (l[i] + h[i]) * scale;
    const double half = (kMargin * (0.5 * (h[i] - l[i]) + m.coulomb)) * scale + kQuantisationDac;
    if (!std::isfinite(centre) || !std::isfinite(half)) {   // (not seen: the model is finite where it is defined)
      lo[i] = inf;
      hi[i] = -inf;
      continue;
    }
    lo[i] = std::max(lo[i], centre - half);
    hi[i] = std::min(hi[i], centre + half);
  }
  return true;
}

int FeedforwardBound::check(const Vec& q, const Vec& qd, const std::int16_t* f) const {
  Vec lo, hi;
  if (!bounds(q, qd, lo, hi)) return 0;
  for (int i = 0; i < lo.size(); ++i)
    if (!(f[i] >= lo[i] && f[i] <= hi[i])) return i;
  return -1;
}

}  // namespace ups::rt

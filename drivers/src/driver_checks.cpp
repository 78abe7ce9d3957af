// What the controller checks in what a driver reports: the typed DriverFault, the
// following-error monitor (every driver, every trajectory tick) and the plausibility of a
// board's encoder counts. The laws are stated in ups/runtime.hpp, above the declarations.
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "ups/drivers.hpp"

namespace ups::rt {

std::string_view fault_kind_name(DriverFault::Kind k) {
  switch (k) {
    case DriverFault::Kind::LinkLost: return "link lost";
    case DriverFault::Kind::BoardTripped: return "board tripped";
    case DriverFault::Kind::Implausible: return "implausible answer";
    case DriverFault::Kind::FollowingError: return "following error";
    case DriverFault::Kind::Refused: return "refused";
    case DriverFault::Kind::Protocol: return "protocol";
    case DriverFault::Kind::SetPointRefused: return "set point refused";
    case DriverFault::Kind::LostLinkStop: return "stopped on a lost link";
    case DriverFault::Kind::Pacing: return "pacing";
  }
  return "?";
}

double counts_per_internal(const kin::ActuatorSpec& a) {
  return a.unit == kin::Unit::Degree ? a.counts_per_unit * 180.0 / kin::kPi : a.counts_per_unit;
}

std::string describe_counts(const kin::ActuatorSpec& a, double internal) {
  char buf[96];
  const double counts = internal * counts_per_internal(a);
  const bool deg = a.unit == kin::Unit::Degree;
  std::snprintf(buf, sizeof buf, deg ? "%.0f counts (%.3f deg)" : "%.0f counts (%.4f in)", counts,
                kin::to_external(a.unit, internal));
  return buf;
}

namespace {

std::string axis_name(const std::vector<kin::ActuatorSpec>& axes, std::size_t i) {
  return "actuator " + std::to_string(i + 1) + " (" + axes[i].name + ")";
}

std::string at_tick(long tick) { return tick < 0 ? "at the start" : "at tick " + std::to_string(tick); }

}  // namespace

std::optional<DriverFault> FollowingErrorMonitor::check(const Command& c, const Vec& measured) const {
  const std::size_t n = std::min<std::size_t>(axes_.size(), static_cast<std::size_t>(c.q.size()));
  if (static_cast<std::size_t>(measured.size()) < n)
    return DriverFault(DriverFault::Kind::Implausible, c.tick, -1,
                       "following error " + at_tick(c.tick) + ": the driver measured " +
                           std::to_string(measured.size()) + " axes, the robot has " + std::to_string(n));
  for (std::size_t i = 0; i < n; ++i) {
    const auto& a = axes_[i];
    const double q = c.q[static_cast<int>(i)], m = measured[static_cast<int>(i)];
    const double e = std::abs(q - m);
    if (std::isfinite(m) && e <= a.following_error) continue;
    std::string msg = "following error " + at_tick(c.tick) + ": " + axis_name(axes_, i) + " commanded " +
                      describe_counts(a, q) + ", measured ";
    msg += std::isfinite(m) ? describe_counts(a, m) + ", off by " + describe_counts(a, e) : std::string("not a number");
    msg += "; the limit is " + describe_counts(a, a.following_error);
    return DriverFault(DriverFault::Kind::FollowingError, c.tick, static_cast<int>(i), msg);
  }
  return std::nullopt;
}

PlausibilityCheck::PlausibilityCheck(const kin::RobotInfo& info)
    : axes_(info.actuators), cycle_(info.timing.tick_ms / 1000.0) {}

std::optional<DriverFault> PlausibilityCheck::check(long tick, const std::vector<std::int32_t>& counts) {
  auto fault = [&](std::size_t i, const std::string& what) {
    return DriverFault(DriverFault::Kind::Implausible, tick, static_cast<int>(i),
                       "implausible answer " + at_tick(tick) + ": " + axis_name(axes_, i) + " " + what);
  };
  if (counts.size() != axes_.size())
    return DriverFault(DriverFault::Kind::Implausible, tick, -1,
                       "implausible answer " + at_tick(tick) + ": " + std::to_string(counts.size()) +
                           " axes measured, the robot has " + std::to_string(axes_.size()));
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    const auto& a = axes_[i];
    const double c = counts_per_internal(a);
    const std::int32_t m = counts[i];
    const double m_internal = m / c;
    if (m >= kSentinel || m <= -kSentinel)
      return fault(i, "measured " + describe_counts(a, m_internal) +
                          ": an encoder overflow or sentinel value, not a position");
    const double lo = (a.min - a.following_error) * c, hi = (a.max + a.following_error) * c;
    if (m < lo || m > hi)
      return fault(i, "measured " + describe_counts(a, m_internal) + ", beyond its travel " +
                          describe_counts(a, a.min) + " to " + describe_counts(a, a.max) +
                          " by more than the following-error limit " + describe_counts(a, a.following_error));
    if (have_previous_) {
      const double step = std::abs(static_cast<double>(m) - previous_[i]);
      const double most = kSpeedMargin * a.vmax * cycle_ * c + kQuantisationCounts;
      if (step > most)
        return fault(i, "measured " + describe_counts(a, m_internal) + " after " +
                            describe_counts(a, previous_[i] / c) + " one cycle before: a move of " +
                            describe_counts(a, step / c) + " in one cycle, where its vmax allows at most " +
                            describe_counts(a, most / c));
    }
  }
  previous_ = counts;
  have_previous_ = true;
  return std::nullopt;
}

}  // namespace ups::rt

// What the controller checks in what a driver reports: the typed DriverFault, the
// following-error monitor (every driver, every trajectory tick) and the plausibility of a
// board's encoder counts. The laws are stated in ups/runtime.hpp, above the declarations.
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>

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

namespace {
/// Copies `s` into buf[0 .. cap) after `len` chars, cut with "..." when it does not fit.
void put_text(char* buf, std::size_t cap, std::size_t& len, std::string_view s) {
  if (len + 1 >= cap) return;   // already full (and marked)
  const std::size_t room = cap - 1 - len;
  if (s.size() <= room) {
    std::memcpy(buf + len, s.data(), s.size());
    len += s.size();
  } else {
    std::memcpy(buf + len, s.data(), room);
    len = cap - 1;
    std::memcpy(buf + len - 3, "...", 3);
  }
  buf[len] = '\0';
}
}  // namespace

DriverError::DriverError(std::string_view msg) noexcept {
  std::size_t len = 0;
  text_[0] = '\0';
  put_text(text_, kCapacity, len, msg);
}

FaultText& FaultText::operator<<(std::string_view s) noexcept {
  put_text(buf_, sizeof buf_, len_, s);
  return *this;
}
FaultText& FaultText::operator<<(long long v) noexcept { return format("%lld", v); }
FaultText& FaultText::operator<<(unsigned long long v) noexcept { return format("%llu", v); }
FaultText& FaultText::format(const char* fmt, ...) noexcept {
  char tmp[DriverError::kCapacity];
  va_list ap;
  va_start(ap, fmt);
  const int n = std::vsnprintf(tmp, sizeof tmp, fmt, ap);
  va_end(ap);
  if (n > 0) *this << std::string_view(tmp, std::min<std::size_t>(static_cast<std::size_t>(n), sizeof tmp - 1));
  return *this;
}

double counts_per_internal(const kin::ActuatorSpec& a) {
  return a.unit == kin::Unit::Degree ? a.counts_per_unit * 180.0 / kin::kPi : a.counts_per_unit;
}

FaultText& describe_counts(FaultText& t, const kin::ActuatorSpec& a, double internal) {
  const double counts = internal * counts_per_internal(a);
  const bool deg = a.unit == kin::Unit::Degree;
  return t.format(deg ? "%.0f counts (%.3f deg)" : "%.0f counts (%.4f in)", counts, kin::to_external(a.unit, internal));
}

std::string describe_counts(const kin::ActuatorSpec& a, double internal) {
  FaultText t;
  return std::string(describe_counts(t, a, internal).view());
}

FaultText& at_tick(FaultText& t, long tick) { return tick < 0 ? t << "at the start" : t << "at tick " << tick; }

namespace {

FaultText& axis_name(FaultText& t, const std::vector<kin::ActuatorSpec>& axes, std::size_t i) {
  return t << "actuator " << i + 1 << " (" << axes[i].name << ")";
}

}  // namespace

std::optional<DriverFault> FollowingErrorMonitor::check(const Command& c, const Vec& measured) const {
  const std::size_t n = std::min<std::size_t>(axes_.size(), static_cast<std::size_t>(c.q.size()));
  FaultText t;
  if (static_cast<std::size_t>(measured.size()) < n) {
    at_tick(t << "following error ", c.tick) << ": the driver measured " << measured.size() << " axes, the robot has " << n;
    return DriverFault(DriverFault::Kind::Implausible, c.tick, -1, t);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const auto& a = axes_[i];
    const double q = c.q[static_cast<int>(i)], m = measured[static_cast<int>(i)];
    const double e = std::abs(q - m);
    if (std::isfinite(m) && e <= a.following_error) continue;
    at_tick(t << "following error ", c.tick) << ": ";
    describe_counts(axis_name(t, axes_, i) << " commanded ", a, q) << ", measured ";
    if (std::isfinite(m))
      describe_counts(describe_counts(t, a, m) << ", off by ", a, e);
    else
      t << "not a number";
    describe_counts(t << "; the limit is ", a, a.following_error);
    return DriverFault(DriverFault::Kind::FollowingError, c.tick, static_cast<int>(i), t);
  }
  return std::nullopt;
}

PlausibilityCheck::PlausibilityCheck(const kin::RobotInfo& info)
    : axes_(info.actuators), cycle_(info.timing.tick_ms / 1000.0), carriage_(info.carriage) {}

std::optional<DriverFault> PlausibilityCheck::check_carriage(long tick, std::int32_t m) {
  if (!carriage_) return std::nullopt;
  const kin::CarriageSpec& c = *carriage_;
  const double cpu = c.counts_per_unit;
  const int axis = static_cast<int>(axes_.size());   // the carriage: the axis after the actuators
  FaultText t;
  auto head = [&]() -> FaultText& {
    return at_tick(t << "implausible answer ", tick).format(": the carriage measured %d counts (%.4f in)", static_cast<int>(m), m / cpu);
  };
  if (m >= kSentinel || m <= -kSentinel) {
    head() << ": an encoder overflow or sentinel value, not a position";
    return DriverFault(DriverFault::Kind::Implausible, tick, axis, t);
  }
  const double lo = (c.min - c.following_error) * cpu, hi = (c.max + c.following_error) * cpu;
  if (m < lo || m > hi) {
    head().format(", beyond its travel %.4f in to %.4f in by more than the following-error limit %.4f in", c.min, c.max,
                  c.following_error);
    return DriverFault(DriverFault::Kind::Implausible, tick, axis, t);
  }
  if (have_previous_carriage_) {
    const double step = std::abs(static_cast<double>(m) - previous_carriage_);
    const double most = kSpeedMargin * c.vmax * cycle_ * cpu + kQuantisationCounts;
    if (step > most) {
      head().format(" after %d counts one cycle before: a move of %.0f counts (%.4f in) in one cycle, where its vmax allows "
                    "at most %.0f counts (%.4f in)",
                    static_cast<int>(previous_carriage_), step, step / cpu, most, most / cpu);
      return DriverFault(DriverFault::Kind::Implausible, tick, axis, t);
    }
  }
  previous_carriage_ = m;
  have_previous_carriage_ = true;
  return std::nullopt;
}

std::optional<DriverFault> PlausibilityCheck::check(long tick, const std::vector<std::int32_t>& counts) {
  // Worded into a FaultText: it runs on the clock thread, and so does a fault it finds.
  FaultText t;
  auto head = [&](std::size_t i) -> FaultText& { return axis_name(at_tick(t << "implausible answer ", tick) << ": ", axes_, i) << " "; };
  auto fault = [&](std::size_t i) { return DriverFault(DriverFault::Kind::Implausible, tick, static_cast<int>(i), t); };
  if (counts.size() != axes_.size()) {
    at_tick(t << "implausible answer ", tick) << ": " << counts.size() << " axes measured, the robot has " << axes_.size();
    return DriverFault(DriverFault::Kind::Implausible, tick, -1, t);
  }
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    const auto& a = axes_[i];
    const double c = counts_per_internal(a);
    const std::int32_t m = counts[i];
    const double m_internal = m / c;
    if (m >= kSentinel || m <= -kSentinel) {
      describe_counts(head(i) << "measured ", a, m_internal) << ": an encoder overflow or sentinel value, not a position";
      return fault(i);
    }
    const double lo = (a.min - a.following_error) * c, hi = (a.max + a.following_error) * c;
    if (m < lo || m > hi) {
      describe_counts(head(i) << "measured ", a, m_internal) << ", beyond its travel ";
      describe_counts(describe_counts(t, a, a.min) << " to ", a, a.max) << " by more than the following-error limit ";
      describe_counts(t, a, a.following_error);
      return fault(i);
    }
    if (have_previous_) {
      const double step = std::abs(static_cast<double>(m) - previous_[i]);
      const double most = kSpeedMargin * a.vmax * cycle_ * c + kQuantisationCounts;
      if (step > most) {
        describe_counts(head(i) << "measured ", a, m_internal) << " after ";
        describe_counts(t, a, previous_[i] / c) << " one cycle before: a move of ";
        describe_counts(t, a, step / c) << " in one cycle, where its vmax allows at most ";
        describe_counts(t, a, most / c);
        return fault(i);
      }
    }
  }
  previous_ = counts;
  have_previous_ = true;
  return std::nullopt;
}

}  // namespace ups::rt

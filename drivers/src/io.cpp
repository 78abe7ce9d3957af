// Emulated digital I/O: scheduled input changes and a loopback plug (ups/drivers.hpp).
#include <algorithm>

#include "ups/drivers.hpp"

namespace ups::rt {

void EmulatedIo::advance(double dt) {
  now_ += dt;
  for (const Event& e : schedule_)
    if (e.t <= now_ + 1e-12) inputs_[e.n] = e.on;
  std::erase_if(schedule_, [&](const Event& e) { return e.t <= now_ + 1e-12; });
}
void EmulatedIo::set_output(int n, bool on) {
  outputs_[n] = on;
  if (loopback_) inputs_[n] = on;
}
bool EmulatedIo::output(int n) const {
  auto it = outputs_.find(n);
  return it != outputs_.end() && it->second;
}
bool EmulatedIo::input(int n) const {
  auto it = inputs_.find(n);
  return it != inputs_.end() && it->second;
}
std::optional<double> EmulatedIo::next_event() const {
  std::optional<double> t;
  for (const Event& e : schedule_)
    if (!t || e.t < *t) t = e.t;
  return t;
}

}  // namespace ups::rt

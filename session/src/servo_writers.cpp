// The servo emulator's report (--servo-report) and its per-sample trace (--servo-trace).
#include <charconv>
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "ups/session.hpp"

namespace ups::session {

namespace {
void put(std::string& line, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);   // shortest form that reads back exactly
  line.append(buf, r.ptr);
}
}  // namespace

void servo_report(const rt::ServoEmulator& servo, const kin::Robot& robot, std::string_view feedforward,
                  const std::vector<std::string>& faults, std::ostream& out) {
  using nlohmann::json;
  const auto& info = robot.info();
  const rt::ServoStats& st = servo.stats();
  json axes = json::array();
  for (int i = 0; i < robot.num_actuators(); ++i) {
    const auto& a = info.actuators[i];
    const double rms = st.samples > 0 ? std::sqrt(st.sum_sq_error[i] / static_cast<double>(st.samples)) : 0.0;
    axes.push_back({{"name", a.name},
                    {"unit", kin::unit_name(a.unit)},
                    {"max_following_error", kin::to_external(a.unit, st.max_error[i])},
                    {"rms_following_error", kin::to_external(a.unit, rms)},
                    {"max_following_error_counts", st.max_error_counts[i]},
                    {"saturated_ms", st.saturated[i] * info.timing.servo_ms}});
  }
  if (info.carriage) {   // the moving carriage (Eq. 23's b_z): one more axis, in inches
    const double rms = st.samples > 0 ? std::sqrt(st.carriage_sum_sq_error / static_cast<double>(st.samples)) : 0.0;
    axes.push_back({{"name", "carriage"},
                    {"unit", "in"},
                    {"max_following_error", st.carriage_max_error},
                    {"rms_following_error", rms},
                    {"max_following_error_counts", st.carriage_max_error_counts},
                    {"saturated_ms", static_cast<double>(st.carriage_saturated) * info.timing.servo_ms}});
  }
  json j = {{"servo_hz", 1000.0 / info.timing.servo_ms},
            {"feedforward", std::string(feedforward)},
            {"package_lb", servo.options().package_lb},
            {"samples", st.samples},
            {"axes", axes},
            {"faults", faults}};
  out << j.dump(2) << "\n";
}

// With a carriage, a row is written when the next one comes (or at close): the emulator
// reports the arm's sample before it samples the carriage, so the carriage's columns of a
// row are read at the next sample's report, when that sample is the carriage's last.
struct ServoTraceWriter::Impl {
  const kin::Robot& robot;
  std::ofstream file;
  std::string line;
  const rt::ServoEmulator* carriage = nullptr;   // the carriage's columns from it
  bool pending = false;                          // `line` holds a row without its carriage columns
};

ServoTraceWriter::ServoTraceWriter(const kin::Robot& robot, const std::string& path, const rt::ServoEmulator* servo)
    : impl_(std::make_unique<Impl>(Impl{robot, std::ofstream(path, std::ios::binary | std::ios::trunc), {}, nullptr, false})), path_(path) {
  if (!impl_->file) throw Failure(Exit::Io, "cannot write the servo trace '" + path + "'");
  if (robot.info().carriage && servo && servo->carries_carriage()) impl_->carriage = servo;
  std::string& l = impl_->line;
  l = "t";
  for (const auto& a : robot.info().actuators) l += "," + a.name + "_cmd," + a.name + ",u" + a.name.substr(1);
  if (impl_->carriage) l += ",c_cmd,c,uc";   // the carriage: reference, encoder (in), drive (lbf)
  l += "\n";
  impl_->file << l;
  l.clear();
  if (!impl_->file) failed_ = true;
}

ServoTraceWriter::~ServoTraceWriter() = default;

void ServoTraceWriter::flush_pending() {
  Impl& m = *impl_;
  if (!m.pending) return;
  m.pending = false;
  double r = 0, y = 0, u = 0;
  m.carriage->carriage_sample(r, y, u);
  std::string& l = m.line;
  l += ',';
  put(l, r);
  l += ',';
  put(l, y);
  l += ',';
  put(l, u);
  l += '\n';
  m.file.write(l.data(), static_cast<std::streamsize>(l.size()));
  if (!m.file) failed_ = true;
}

void ServoTraceWriter::row(double t, const kin::Vec& cmd, const kin::Vec& measured, const kin::Vec& u) {
  if (failed_) return;
  flush_pending();
  if (failed_) return;
  std::string& l = impl_->line;
  l.clear();
  put(l, t);
  const auto& acts = impl_->robot.info().actuators;
  for (int i = 0; i < cmd.size(); ++i) {
    l += ',';
    put(l, kin::to_external(acts[i].unit, cmd[i]));
    l += ',';
    put(l, kin::to_external(acts[i].unit, measured[i]));
    l += ',';
    put(l, u[i]);
  }
  if (impl_->carriage) {
    impl_->pending = true;
    return;
  }
  l += '\n';
  impl_->file.write(l.data(), static_cast<std::streamsize>(l.size()));
  if (!impl_->file) failed_ = true;
}

bool ServoTraceWriter::close() {
  if (!failed_) flush_pending();
  impl_->file.close();
  if (!impl_->file) failed_ = true;
  return !failed_;
}

}  // namespace ups::session

// What a run writes: the robot and the plan as JSON (nlohmann-json), the segment table, the
// servo summary, and the trace (a CSV row per trajectory tick).
#include <charconv>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <mutex>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <thread>

#include "ups/session.hpp"

namespace ups::session {

using json = nlohmann::ordered_json;

namespace {

// The shortest text that reads back as the same double (std::to_chars).
void put_number(std::string& out, double v) {
  char buf[32];
  if (v == 0) v = 0;   // -0 prints as 0
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

std::string num(double v, int prec) {
  std::ostringstream o;
  o << std::setprecision(prec) << v;
  return o.str();
}

json box_json(const kin::Box& b) {
  return json{{"name", b.name}, {"min", {b.min.x(), b.min.y(), b.min.z()}}, {"max", {b.max.x(), b.max.y(), b.max.z()}}};
}

}  // namespace

void describe_robot(const kin::Robot& r, std::ostream& out) {
  const auto& info = r.info();
  json j;
  j["name"] = info.name;
  j["tick_ms"] = info.timing.tick_ms;
  json acts = json::array();
  for (const auto& a : info.actuators) {
    auto x = [&](double v) { return kin::to_external(a.unit, v); };
    acts.push_back({{"name", a.name}, {"unit", kin::unit_name(a.unit)}, {"min", x(a.min)}, {"max", x(a.max)},
                    {"vmax", x(a.vmax)}, {"amax", x(a.amax)}, {"dmax", x(a.dmax)}, {"home", x(a.home)},
                    {"following_error", x(a.following_error)}});
  }
  j["actuators"] = acts;
  json joints = json::array();
  for (const auto& jt : info.joints) {
    auto x = [&](double v) { return kin::to_external(jt.unit, v); };
    joints.push_back({{"name", jt.name}, {"unit", kin::unit_name(jt.unit)}, {"min", x(jt.min)}, {"max", x(jt.max)}});
  }
  j["joints"] = joints;
  j["lookahead"] = {{"segments", info.lookahead.segments}, {"seconds", info.lookahead.seconds}};
  if (info.safety.estop_input > 0)
    j["safety"] = {{"estop_input", info.safety.estop_input}, {"estop_active", info.safety.estop_active ? "on" : "off"}};
  if (info.workspace) j["workspace"] = box_json(*info.workspace);
  if (!info.obstacles.empty()) {
    json obs = json::array();
    for (const auto& b : info.obstacles) obs.push_back(box_json(b));
    j["obstacles"] = obs;
  }
  out << j.dump() << '\n';
}

void plan_json(const kin::Robot& robot, const std::vector<rt::SegmentReport>& segments, std::ostream& out) {
  json segs = json::array();
  for (const auto& s : segments)
    segs.push_back({{"index", s.index}, {"line", s.line}, {"command", s.command}, {"start_tick", s.start_tick},
                    {"accel_ticks", s.accel_ticks}, {"slew_ticks", s.slew_ticks}, {"decel_ticks", s.decel_ticks},
                    {"blend_ticks", s.blend_ticks}});
  json j;
  j["tick_ms"] = robot.info().timing.tick_ms;
  j["total_ticks"] = segments.empty() ? 0 : segments.back().end_tick;
  j["segments"] = segs;
  out << j.dump() << '\n';
}

void segment_table(const kin::Robot& robot, const std::vector<rt::SegmentReport>& segments, std::ostream& out) {
  out << " seg  line  command   start  accel   slew  decel  blend     end\n";
  for (const auto& s : segments) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%4d  %4d  %-7s  %6ld  %5d  %5d  %5d  %5d  %6ld\n", s.index, s.line,
                  s.command.c_str(), s.start_tick, s.accel_ticks, s.slew_ticks, s.decel_ticks, s.blend_ticks,
                  s.end_tick);
    out << buf;
  }
  const long total = segments.empty() ? 0 : segments.back().end_tick;
  out << "total " << total << " ticks (" << num(total * robot.info().timing.tick_ms / 1000.0, 6) << " s)\n";
}

void servo_summary(const rt::ServoEmulator& servo, const kin::Robot& robot, std::ostream& out) {
  int worst = 0;
  double worst_counts = -1;
  const auto& acts = robot.info().actuators;
  for (int i = 0; i < robot.num_actuators(); ++i) {
    const double counts = servo.max_following_error()[i] * acts[i].counts_per_unit *
                          (acts[i].unit == kin::Unit::Degree ? 180.0 / kin::kPi : 1.0);
    if (counts > worst_counts) worst_counts = counts, worst = i;
  }
  const auto& a = acts[worst];
  out << servo.name() << ": " << servo.samples() << " servo samples; largest following error "
      << num(kin::to_external(a.unit, servo.max_following_error()[worst]), 3) << " " << kin::unit_name(a.unit) << " ("
      << a.name << ", " << num(worst_counts, 3) << " counts)\n";
}

// ---- the trace ----
struct TraceWriter::Impl {
  const kin::Robot& robot;
  std::ofstream file;
  double tick;
  kin::Vec phi;
  bool seeded = false;
  std::string line;
  // Real time: rows queue here, written by the writer's thread.
  struct Row {
    rt::Command c;
    kin::Vec m;
  };
  bool threaded = false;
  std::mutex mu;
  std::condition_variable cv;
  std::vector<Row> queue, spare;
  bool closing = false;
  std::thread thread;

  Impl(const kin::Robot& r, bool t) : robot(r), tick(r.info().timing.tick_ms / 1000.0), threaded(t) {
    queue.reserve(1024);
    spare.reserve(1024);
  }

  bool header() {
    line = "tick,t";
    for (const char* p : {"q", "qd", "qdd"})
      for (int i = 1; i <= robot.num_actuators(); ++i) line += std::string(",") + p + std::to_string(i);
    for (int i = 1; i <= robot.num_actuators(); ++i) line += ",m" + std::to_string(i);
    line += ",x,y,z,rx,ry,rz\n";   // the set point's TCP: vect (in) and rxyz (deg)
    file << line;
    return static_cast<bool>(file);
  }

  bool write(const rt::Command& c, const kin::Vec& measured) {
    line.clear();
    line += std::to_string(c.tick);
    line += ',';
    put_number(line, c.tick * tick);
    const auto& acts = robot.info().actuators;
    for (const kin::Vec* v : {&c.q, &c.qd, &c.qdd, &measured})
      for (int i = 0; i < robot.num_actuators(); ++i) {
        line += ',';
        put_number(line, kin::to_external(acts[i].unit, (*v)[i]));
      }
    kin::Vec out(robot.num_joints());
    if (robot.direct(c.q, out, seeded ? &phi : nullptr)) {
      phi = out;
      seeded = true;
      const kin::Pose T = robot.forward(out);
      const Eigen::Vector3d a = kin::to_rxyz(T.linear());
      for (double v : {T.translation().x(), T.translation().y(), T.translation().z(), kin::rad2deg(a[0]),
                       kin::rad2deg(a[1]), kin::rad2deg(a[2])}) {
        line += ',';
        put_number(line, v);
      }
    } else {
      line += ",,,,,,";
    }
    line += '\n';
    file << line;
    return static_cast<bool>(file);
  }
};

TraceWriter::TraceWriter(const kin::Robot& robot, const std::string& path, bool threaded)
    : impl_(std::make_unique<Impl>(robot, threaded)), path_(path) {
  impl_->file.open(path, std::ios::binary | std::ios::trunc);
  if (!impl_->file) throw Failure(Exit::Io, "cannot write the trace '" + path + "'");
  if (!impl_->header()) throw Failure(Exit::Io, "writing the trace '" + path + "' failed");
  if (threaded) {
    impl_->thread = std::thread([this] {
      Impl& m = *impl_;
      std::unique_lock<std::mutex> lock(m.mu);
      for (;;) {
        m.cv.wait(lock, [&] { return m.closing || !m.queue.empty(); });
        if (m.queue.empty() && m.closing) return;
        m.spare.swap(m.queue);
        lock.unlock();
        for (const auto& r : m.spare)
          if (!failed_ && !m.write(r.c, r.m)) failed_ = true;
        m.spare.clear();
        lock.lock();
      }
    });
  }
}

TraceWriter::~TraceWriter() { close(); }

void TraceWriter::row(const rt::Command& c, const kin::Vec& measured) {
  if (failed_) return;
  if (!impl_->threaded) {
    if (!impl_->write(c, measured)) failed_ = true;
    return;
  }
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->queue.push_back({c, measured});
  }
  impl_->cv.notify_one();
}

bool TraceWriter::close() {
  if (impl_->thread.joinable()) {
    {
      std::lock_guard<std::mutex> lock(impl_->mu);
      impl_->closing = true;
    }
    impl_->cv.notify_one();
    impl_->thread.join();
  }
  if (impl_->file.is_open()) {
    impl_->file.flush();
    if (!impl_->file) failed_ = true;
    impl_->file.close();
    if (impl_->file.fail()) failed_ = true;
  }
  return !failed_;
}

}  // namespace ups::session

// What a run writes: the robot and the plan as JSON (nlohmann-json), the segment table, the
// servo summary, and the trace (a CSV row per trajectory tick).
#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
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
  if (const auto& c = info.carriage)   // the moving carriage (Eq. 23's b_z), inches and lb
    j["carriage"] = {{"min", c->min},   {"max", c->max},   {"vmax", c->vmax},
                     {"amax", c->amax}, {"dmax", c->dmax}, {"home", c->home},
                     {"mass", c->mass}, {"counts_per_unit", c->counts_per_unit}, {"following_error", c->following_error}};
  out << j.dump() << '\n';
}

RunSummary summary(const rt::Controller& c) {
  RunSummary r;
  r.segments = c.report();
  r.totals = c.totals();
  r.stop = c.stop_report();
  return r;
}

namespace {

const char* fate_word(rt::SegmentReport::Fate f) {
  switch (f) {
    case rt::SegmentReport::Fate::Stopped: return "stopped";
    case rt::SegmentReport::Fate::NotRun: return "not run";
    case rt::SegmentReport::Fate::Ran:
    case rt::SegmentReport::Fate::Planned: break;
  }
  return "ran";
}

long not_run(const RunSummary& run) {
  long n = 0;
  for (const auto& s : run.segments) n += s.fate == rt::SegmentReport::Fate::NotRun;
  return n;
}

}  // namespace

void plan_json(const kin::Robot& robot, const std::vector<rt::SegmentReport>& segments, std::ostream& out) {
  RunSummary run;
  run.segments = segments;
  run.totals.segments = run.totals.shown = static_cast<long>(segments.size());
  run.totals.planned_ticks = segments.empty() ? 0 : segments.back().end_tick;
  plan_json(robot, run, out);
}

void plan_json(const kin::Robot& robot, const RunSummary& run, std::ostream& out) {
  json segs = json::array();
  for (const auto& s : run.segments) {
    json j = {{"index", s.index}, {"line", s.line}, {"command", s.command}, {"start_tick", s.start_tick},
              {"accel_ticks", s.accel_ticks}, {"slew_ticks", s.slew_ticks}, {"decel_ticks", s.decel_ticks},
              {"blend_ticks", s.blend_ticks}};
    if (run.stop) j["run"] = fate_word(s.fate);
    segs.push_back(j);
  }
  json j;
  j["tick_ms"] = robot.info().timing.tick_ms;
  j["total_ticks"] = run.stop ? run.stop->rest_tick : run.totals.planned_ticks;
  if (run.totals.segments > run.totals.shown) j["segments_in_all"] = run.totals.segments;
  if (run.stop) {
    j["stop"] = {{"reason", std::string(rt::stop_reason_name(run.stop->reason))}, {"tick", run.stop->tick},
                 {"rest_tick", run.stop->rest_tick}, {"line", run.stop->loc.line}, {"planned_ticks", run.totals.planned_ticks},
                 {"not_run", not_run(run)}};
  }
  j["segments"] = segs;
  out << j.dump() << '\n';
}

void segment_table(const kin::Robot& robot, const std::vector<rt::SegmentReport>& segments, std::ostream& out) {
  RunSummary run;
  run.segments = segments;
  run.totals.segments = run.totals.shown = static_cast<long>(segments.size());
  run.totals.planned_ticks = segments.empty() ? 0 : segments.back().end_tick;
  segment_table(robot, run, out);
}

void segment_table(const kin::Robot& robot, const RunSummary& run, std::ostream& out) {
  const double T = robot.info().timing.tick_ms / 1000.0;
  out << " seg  line  command   start  accel   slew  decel  blend     end\n";
  if (run.totals.segments > run.totals.shown)
    out << "  ... " << run.totals.segments - run.totals.shown << " earlier segments (" << run.totals.segments
        << " in all; the last " << run.totals.shown << " are shown)\n";
  for (const auto& s : run.segments) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "%4d  %4d  %-7s  %6ld  %5d  %5d  %5d  %5d  %6ld", s.index, s.line, s.command.c_str(),
                  s.start_tick, s.accel_ticks, s.slew_ticks, s.decel_ticks, s.blend_ticks, s.end_tick);
    out << buf;
    if (run.stop && s.fate == rt::SegmentReport::Fate::Stopped) {
      const long total = s.accel_ticks + s.slew_ticks + s.decel_ticks;
      const long ran = std::clamp(s.rest_tick - s.start_tick, 0L, total);
      out << "  stopped: ran " << ran << " of its " << total << " ticks";
    } else if (run.stop && s.fate == rt::SegmentReport::Fate::NotRun) {
      out << "  planned, not run";
    }
    out << '\n';
  }
  if (!run.stop) {
    const long total = run.totals.planned_ticks;
    out << "total " << total << " ticks (" << num(total * T, 6) << " s)\n";
    return;
  }
  const rt::StopReport& st = *run.stop;
  const long total = st.rest_tick;
  out << "total " << total << " ticks (" << num(total * T, 6) << " s) run: " << rt::stop_reason_name(st.reason) << " at tick "
      << st.tick;
  if (st.loc.line > 0) out << ", line " << st.loc.line;
  const long left = not_run(run);
  if (run.totals.segments > 0)
    out << "; " << left << (left == 1 ? " segment" : " segments") << " planned and not run (the plan had "
        << run.totals.planned_ticks << " ticks)";
  out << '\n';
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
      << a.name << ", " << num(worst_counts, 3) << " counts)";
  if (robot.info().carriage && servo.carries_carriage()) {   // the carriage's axis (Eq. 23's b_z)
    const rt::ServoStats st = servo.stats();
    out << "; carriage " << num(st.carriage_max_error, 3) << " in (" << num(st.carriage_max_error_counts, 3) << " counts)";
  }
  out << '\n';
}

// ---- the trace ----
struct TraceWriter::Impl {
  const kin::Robot& robot;
  std::ofstream file;
  double tick;
  kin::Vec phi;
  bool seeded = false;
  std::string line;
  // Real time: rows are copied into a preallocated ring on the clock thread (single producer)
  // and written by the writer's thread (single consumer): tick, then q, q̇, q̈, measured, and the
  // carriage's set point and measured position.
  bool threaded = false;
  int axes = 0;
  std::size_t capacity = 0;
  std::vector<long> ticks;
  std::vector<double> values;   // capacity × (4·axes + 2)
  bool carriage = false;        // the robot has a [carriage]: its columns c, mc
  alignas(64) std::atomic<std::size_t> head{0};   // next row to write out (the writer's thread)
  alignas(64) std::atomic<std::size_t> tail{0};   // next free row (the clock thread)
  std::atomic<unsigned> posted{0};
  std::atomic<bool> closing{false};
  std::thread thread;

  Impl(const kin::Robot& r, bool t, int rows)
      : robot(r), tick(r.info().timing.tick_ms / 1000.0), threaded(t), axes(r.num_actuators()),
        carriage(r.info().carriage.has_value()) {
    if (threaded) {
      capacity = static_cast<std::size_t>(std::max(2, rows));
      ticks.resize(capacity);
      values.resize(capacity * stride());
    }
  }
  std::size_t stride() const { return 4 * static_cast<std::size_t>(axes) + 2; }

  // The clock thread: false when the ring is full (the row is not written: a failed write).
  bool push(const rt::Command& c, const kin::Vec& m) {
    const std::size_t t = tail.load(std::memory_order_relaxed);
    const std::size_t next = t + 1 == capacity ? 0 : t + 1;
    if (next == head.load(std::memory_order_acquire)) return false;
    ticks[t] = c.tick;
    double* v = &values[t * stride()];
    for (const kin::Vec* x : {&c.q, &c.qd, &c.qdd, &m})
      for (int i = 0; i < axes; ++i) *v++ = i < x->size() ? (*x)[i] : 0.0;
    *v++ = c.carriage;
    *v++ = c.carriage_measured;
    tail.store(next, std::memory_order_release);
    posted.fetch_add(1, std::memory_order_release);
    posted.notify_one();
    return true;
  }

  // The writer's thread: the next row, if there is one.
  bool pop(rt::Command& c, kin::Vec& m) {
    const std::size_t h = head.load(std::memory_order_relaxed);
    if (h == tail.load(std::memory_order_acquire)) return false;
    c.tick = ticks[h];
    const double* v = &values[h * stride()];
    for (kin::Vec* x : {&c.q, &c.qd, &c.qdd, &m}) {
      x->resize(axes);
      for (int i = 0; i < axes; ++i) (*x)[i] = *v++;
    }
    c.carriage = *v++;
    c.carriage_measured = *v++;
    head.store(h + 1 == capacity ? 0 : h + 1, std::memory_order_release);
    return true;
  }

  bool header() {
    line = "tick,t";
    for (const char* p : {"q", "qd", "qdd"})
      for (int i = 1; i <= robot.num_actuators(); ++i) line += std::string(",") + p + std::to_string(i);
    for (int i = 1; i <= robot.num_actuators(); ++i) line += ",m" + std::to_string(i);
    line += ",x,y,z,rx,ry,rz";   // the set point's TCP in the base frame: vect (in) and rxyz (deg)
    if (carriage) line += ",c,mc";   // the carriage: set point and measured (in); the world's z is z + c + [base]'s
    line += '\n';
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
    if (carriage) {
      line += ',';
      put_number(line, c.carriage);
      line += ',';
      put_number(line, c.carriage_measured);
    }
    line += '\n';
    file << line;
    return static_cast<bool>(file);
  }
};

int TraceWriter::ring_rows(const kin::Robot& robot, double time_scale) {
  const double per_second = time_scale / (robot.info().timing.tick_ms / 1000.0);
  return static_cast<int>(std::clamp(std::ceil(10 * per_second), static_cast<double>(kRingRows), 65536.0));
}

TraceWriter::TraceWriter(const kin::Robot& robot, const std::string& path, bool threaded, int ring_rows)
    : impl_(std::make_unique<Impl>(robot, threaded, ring_rows)), path_(path) {
  impl_->file.open(path, std::ios::binary | std::ios::trunc);
  if (!impl_->file) throw Failure(Exit::Io, "cannot write the trace '" + path + "'");
  if (!impl_->header()) throw Failure(Exit::Io, "writing the trace '" + path + "' failed");
  if (threaded) {
    impl_->thread = std::thread([this] {
      Impl& m = *impl_;
      rt::Command c;
      kin::Vec measured;
      for (;;) {
        const unsigned seen = m.posted.load(std::memory_order_acquire);
        while (m.pop(c, measured))
          if (!failed_ && !m.write(c, measured)) failed_ = true;
        if (m.closing.load(std::memory_order_acquire) && m.head.load() == m.tail.load()) return;
        m.posted.wait(seen, std::memory_order_acquire);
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
  if (!impl_->push(c, measured)) failed_ = true;   // the ring is full: the writer fell behind
}

bool TraceWriter::close() {
  if (impl_->thread.joinable()) {
    impl_->closing.store(true, std::memory_order_release);
    impl_->posted.fetch_add(1, std::memory_order_release);
    impl_->posted.notify_one();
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

// The cell behind the cell view. See cell.hpp.
//
// Jogs are programs. A jog is written as a few lines of the robot language and run through
// the same session as a program — VM, planner (every set point checked against every limit
// before it is queued), controller — so a jog can do nothing a program could not:
//   step, actuator i:       speed f; move @i v          v = q_i ± step, clamped to the travel
//   continuous, actuator i: speed f; move @i LIMIT      to the end of the travel, until released
//   step, joint i:          speed f; move #i v
//   step, Cartesian:        speed f; moves trans(rxyz(a, b, c), vect(x, y, z))   one component ± step
//   continuous, joint or Cartesian: the same in a loop of steps (continuouspath, so they
//                           blend), until released or until the next step is refused by the
//                           planner (a limit, the workspace, an unreachable pose): the arm
//                           then finishes the steps already checked and rests within limits.
// Release is a controlled stop (rt::Controller::request_stop), the same ramp as any stop.
#include "cell.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <streambuf>

namespace ups::view {

namespace {

// The shortest text that reads back as the same double, in the language's syntax.
std::string num(double v) {
  if (v == 0) v = 0;
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string num_ext(double v, int decimals = 6) {
  const double k = std::pow(10.0, decimals);
  return num(std::round(v * k) / k);
}

}  // namespace

// The program's prints, kept for the page (the last 64 KiB), written by the worker thread.
struct Cell::Prints : std::streambuf {
  mutable std::mutex mu;
  std::string text;
  void add(const char* p, std::size_t n) {
    std::lock_guard<std::mutex> lock(mu);
    text.append(p, n);
    if (text.size() > 65536) text.erase(0, text.size() - 65536);
  }
  int overflow(int c) override {
    if (c == traits_type::eof()) return 0;
    const char ch = static_cast<char>(c);
    add(&ch, 1);
    return c;
  }
  std::streamsize xsputn(const char* p, std::streamsize n) override {
    add(p, static_cast<std::size_t>(n));
    return n;
  }
  std::string get() const {
    std::lock_guard<std::mutex> lock(mu);
    return text;
  }
};

Cell::Cell(const kin::Robot& robot, session::Drivers& drivers, Config cfg, const std::atomic<int>* signal)
    : robot_(robot), drivers_(drivers), cfg_(std::move(cfg)), prints_(std::make_unique<Prints>()) {
  prints_stream_ = std::make_unique<std::ostream>(prints_.get());
  session::Session::Config sc;
  sc.realtime = true;   // a served run runs in real time, so a person can watch it
  sc.time_scale = cfg_.time_scale;
  sc.signal = signal;
  sc.max_memory = cfg_.memory_limit_mib * 1024 * 1024;
  session_ = std::make_unique<session::Session>(robot_, drivers_, sc, *prints_stream_);
  rest_q_ = session_->controller().commanded();   // before the worker: this thread plans until then
  // The clock thread: copy the set point into the ring, nothing else (no lock, no allocation).
  session_->on_tick([this](const rt::Command& c, const kin::Vec& m) {
    TickSample s;
    s.tick = c.tick;
    s.segment = c.segment;
    s.blending = c.blending;
    s.run = run_.load(std::memory_order_relaxed);
    s.line = session_->state().line;   // the core's snapshot: lock-free (it is this thread's own)
    s.n = static_cast<int>(c.q.size());
    for (int i = 0; i < s.n; ++i) {
      s.q[i] = c.q[i];
      s.qd[i] = c.qd.size() > i ? c.qd[i] : 0;
      s.qdd[i] = c.qdd.size() > i ? c.qdd[i] : 0;
      s.m[i] = m.size() > i ? m[i] : c.q[i];
    }
    s.c = c.carriage;
    s.mc = c.carriage_measured;
    ring_.push(s);
  });
  worker_ = std::thread([this] { worker(); });
}

Cell::~Cell() { shutdown(); }

void Cell::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (quit_ && !worker_.joinable()) return;
    quit_ = true;
    if (busy_) session_->stop("the cell view ended");
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
  session_->resume();   // a held arm must not keep finish() waiting
  session_->controller().finish();   // the worker has ended: this thread is the planning task now
}

void Cell::worker() {
  std::unique_lock<std::mutex> lock(mu_);
  for (;;) {
    cv_.wait(lock, [&] { return quit_ || job_; });
    if (!job_) return;
    auto job = std::move(job_);
    job_ = nullptr;
    lock.unlock();
    const long segs_before = session_->controller().totals().segments;
    session::Outcome out;
    try {
      out = job();
    } catch (const session::Failure& f) {
      out.exit = f.exit;
      out.message = std::string("error: ") + f.what() + "\n";
    } catch (const std::exception& e) {
      out.exit = session::Exit::Software;
      out.message = std::string("internal error: ") + e.what() + "\n";
    }
    // Still the planning thread: where the arm rests and what the run planned, for the server.
    kin::Vec rest;
    std::vector<rt::SegmentReport> segs;
    try {
      rest = session_->controller().commanded();
      for (auto& r : session_->controller().report())
        if (r.index > segs_before) segs.push_back(std::move(r));
    } catch (const std::exception&) {
      rest = rest_q_;
    }
    lock.lock();
    // A stop asked for after the run had ended (the window before busy_ falls) would stop the
    // next run at its first tick: clear it, under the lock that stop() takes.
    if (session_->controller().interrupt_flag() && !session_->controller().faulted()) session_->controller().clear_stop();
    rest_q_ = std::move(rest);
    segs_ = std::move(segs);
    busy_ = false;
    exit_ = session::code(out.exit);
    outcome_ = out.message.empty() ? "ended" : out.message;
    while (!outcome_.empty() && outcome_.back() == '\n') outcome_.pop_back();
    if (outcome_.rfind("upsrun: ", 0) == 0) outcome_.erase(0, 8);
    stop_.clear();
    if (out.stop) {
      stop_ = std::string(rt::stop_reason_name(out.stop->reason));
      if (!session::where(out.stop->loc).empty()) stop_ += " at " + session::where(out.stop->loc);
    }
    if (quit_) return;
  }
}

std::string Cell::submit(const std::string& kind, std::function<session::Outcome()> job) {
  std::lock_guard<std::mutex> lock(mu_);
  if (quit_) return "the cell view is ending";
  if (busy_) return "busy: a " + job_kind_ + " is in progress (stop it first)";
  if (session_->state().mode == rt::MotionMode::Dead) return "the driver has faulted and takes no set point more";
  // A hold asked for while nothing ran has nothing to act on: the new run starts clean (a stop
  // at rest is never asked for: stop() acts on a run in progress only, and the worker clears
  // what came after a run's end).
  session_->resume();
  busy_ = true;
  job_kind_ = kind;
  outcome_.clear();
  stop_.clear();
  run_.fetch_add(1);
  job_ = std::move(job);
  cv_.notify_all();
  return {};
}

std::string Cell::run_program() {
  if (cfg_.script.empty()) return "no program: start upsrun --serve with a SCRIPT";
  lang::CompileOptions copt;
  copt.io_count = drivers_.driver->count();
  auto compiled = std::make_shared<lang::CompileResult>(lang::compile_file(cfg_.script, robot_, copt));
  if (!compiled->program) {
    std::string why;
    for (const auto& d : compiled->errors) why += lang::format(d);
    std::lock_guard<std::mutex> lock(mu_);
    outcome_ = why;
    exit_ = session::code(session::Exit::Data);
    return why.empty() ? "the program does not compile" : why;
  }
  return submit("run", [this, compiled] { return session_->run_kept(*compiled->program); });
}

std::string Cell::jog_program(const JogRequest& j) const {
  const auto& info = robot_.info();
  const kin::Vec q = commanded();   // at rest (jog() refuses while a run is in progress)
  std::ostringstream p;
  p << "speed " << num(j.fraction) << "\n";
  const double dir = j.dir < 0 ? -1.0 : 1.0;
  if (j.space == JogSpace::Actuator) {
    if (j.axis < 0 || j.axis >= robot_.num_actuators()) throw std::invalid_argument("no such actuator");
    const auto& a = info.actuators[j.axis];
    const double lo = kin::to_external(a.unit, a.min), hi = kin::to_external(a.unit, a.max);
    const double now = kin::to_external(a.unit, q[j.axis]);
    double target = j.continuous ? (dir > 0 ? hi : lo) : now + dir * j.step;
    target = std::clamp(target, lo, hi);
    // The end of the travel may lie beyond what the rest of the arm allows (the UPSarm's
    // q3 = 73.6 in is joint 3 at 96.4 deg, beyond its 96): the farthest target whose joints
    // and pose are within the limits, by bisection from where the arm stands. The planner
    // still checks every set point of the move.
    kin::Vec phi_now;
    const bool known = static_cast<bool>(robot_.direct(q, phi_now));
    auto allowed = [&](double v) {
      kin::Vec qq = q, phi;
      qq[j.axis] = kin::to_internal(a.unit, v);
      if (!known || !robot_.direct(qq, phi) || robot_.joint_out_of_limits(phi) >= 0) return false;
      // the joints this move changes a little inside their limits (1e-6 rad or in), so the
      // planner's checks at its ticks pass at the target too
      for (int i = 0; i < robot_.num_joints(); ++i) {
        const auto& jt = info.joints[i];
        if (std::abs(phi[i] - phi_now[i]) > 1e-12 && (phi[i] < jt.min + 1e-6 || phi[i] > jt.max - 1e-6)) return false;
      }
      const Eigen::Vector3d p = robot_.forward(phi).translation();
      if (info.workspace && !info.workspace->contains(p)) return false;
      for (const auto& b : info.obstacles)
        if (b.contains(p)) return false;
      return true;
    };
    if (!allowed(target) && allowed(now)) {
      double in = now, out = target;
      for (int k = 0; k < 60; ++k) {
        const double mid = 0.5 * (in + out);
        (allowed(mid) ? in : out) = mid;
      }
      target = in;
    }
    p << "move @" << j.axis + 1 << " " << num(target) << "\n";
    return p.str();
  }
  kin::Vec phi;
  if (!robot_.direct(q, phi)) throw std::invalid_argument("the arm's joints are not known here (direct kinematics failed)");
  if (j.space == JogSpace::Joint) {
    if (j.axis < 0 || j.axis >= robot_.num_joints()) throw std::invalid_argument("no such joint");
    const auto& jt = info.joints[j.axis];
    const double now = kin::to_external(jt.unit, phi[j.axis]);
    const double lo = kin::to_external(jt.unit, jt.min), hi = kin::to_external(jt.unit, jt.max);
    if (!j.continuous) {
      p << "move #" << j.axis + 1 << " " << num(std::clamp(now + dir * j.step, lo, hi)) << "\n";
      return p.str();
    }
    p << "enable continuouspath\nv = " << num(now) << "\nwhile true do\n  v = v + " << num(dir * j.step)
      << "\n  if v > " << num(hi) << " then v = " << num(hi) << " end\n  if v < " << num(lo) << " then v = " << num(lo)
      << " end\n  move #" << j.axis + 1 << " v\nend\n";
    return p.str();
  }
  if (j.axis < 0 || j.axis > 5) throw std::invalid_argument("no such Cartesian axis (x, y, z, rx, ry, rz)");
  const kin::Pose T = robot_.forward(phi);
  const Eigen::Vector3d r = kin::to_rxyz(T.linear());
  double v[6] = {kin::rad2deg(r[0]), kin::rad2deg(r[1]), kin::rad2deg(r[2]), T.translation().x(), T.translation().y(),
                 T.translation().z()};
  const int k = j.axis < 3 ? j.axis + 3 : j.axis - 3;   // x, y, z, rx, ry, rz → the trans() order
  const int lj = robot_.loading_joint();
  if (lj >= 0 && std::cos(phi[lj]) < 0) p << "loading top\n";
  auto pose = [&](const std::string& comp) {
    std::string s = "trans(rxyz(";
    for (int i = 0; i < 6; ++i) {
      s += (i == k ? comp : num(v[i]));
      s += i == 2 ? "), vect(" : i == 5 ? "))" : ", ";
    }
    return s;
  };
  if (!j.continuous) {
    p << "moves " << pose(num(v[k] + dir * j.step)) << "\n";
    return p.str();
  }
  p << "enable continuouspath\nv = " << num(v[k]) << "\nwhile true do\n  v = v + " << num(dir * j.step)
    << "\n  moves " << pose("v") << "\nend\n";
  return p.str();
}

std::string Cell::jog(const JogRequest& j) {
  if (!(j.fraction > 0 && j.fraction <= 1)) return "jog: the fraction of speed must be in (0, 1]";
  if (!(j.step > 0 && j.step < 1e6)) return "jog: the step must be a positive number";
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (busy_) return "busy: a " + job_kind_ + " is in progress (stop it first)";
  }
  std::string text;
  try {
    text = jog_program(j);
  } catch (const std::exception& e) {
    return std::string("jog: ") + e.what();
  }
  lang::CompileOptions copt;
  copt.io_count = drivers_.driver->count();
  auto compiled = std::make_shared<lang::CompileResult>(lang::compile_source(text, "<jog>", robot_, copt));
  if (!compiled->program) {
    std::string why = "jog: internal error: ";
    for (const auto& d : compiled->errors) why += lang::format(d);
    return why;
  }
  return submit("jog", [this, compiled] { return session_->run_kept(*compiled->program); });
}

void Cell::jog_release() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!busy_ || job_kind_ != "jog") return;
  session_->stop("jog released");
  session_->resume();   // released in a hold: the arm is at rest already, the stop ends the jog
}

// A stop acts on the run in progress; at rest there is nothing to stop (and a request left
// pending would stop the next run at its first tick).
void Cell::stop() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!busy_) return;
  session_->stop("cell view");
  session_->resume();   // a held arm is at rest already; the stop ends the hold
}
void Cell::pause() { session_->pause(); }
void Cell::resume() { session_->resume(); }

std::string Cell::teach(const std::string& name) {
  if (cfg_.positions.empty()) return "teach: no positions file";
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (busy_) return "teach: the arm is moving (teach at rest)";
  }
  // A name the language takes as a variable: compile `NAME = 1` on its own.
  if (name.empty() || name.size() > 64 || !lang::compile_source(name + " = 1\n", "<teach>", robot_).program ||
      name.find_first_of(" \t#=\n") != std::string::npos)
    return "teach: '" + name + "' is not a name the language can assign";
  const kin::Vec q = commanded();
  std::string line = name + " = actuator(";
  for (int i = 0; i < robot_.num_actuators(); ++i) {
    if (i) line += ", ";
    line += num_ext(kin::to_external(robot_.info().actuators[i].unit, q[i]));
  }
  line += ")";
  std::vector<std::string> lines;
  {
    std::ifstream in(cfg_.positions);
    std::string l;
    while (std::getline(in, l)) lines.push_back(l);
  }
  if (lines.empty())
    lines.push_back("# Positions taught with the pendant of the cell view (upsrun --serve); include it in a program.");
  bool replaced = false;
  for (auto& l : lines) {
    const auto eq = l.find('=');
    if (eq == std::string::npos) continue;
    std::string lhs = l.substr(0, eq);
    while (!lhs.empty() && (lhs.back() == ' ' || lhs.back() == '\t')) lhs.pop_back();
    if (lhs == name) l = line, replaced = true;
  }
  if (!replaced) lines.push_back(line);
  const std::string tmp = cfg_.positions + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    for (const auto& l : lines) out << l << "\n";
    out.close();
    if (!out) return "teach: cannot write '" + cfg_.positions + "'";
  }
  std::error_code ec;
  std::filesystem::rename(tmp, cfg_.positions, ec);
  if (ec) return "teach: cannot write '" + cfg_.positions + "': " + ec.message();
  return {};
}

CellStatus Cell::status() const {
  CellStatus s;
  {
    std::lock_guard<std::mutex> lock(mu_);
    s.busy = busy_;
    s.job = busy_ ? job_kind_ : "";
    s.outcome = outcome_;
    s.exit = exit_;
    s.stop = stop_;
  }
  s.run = run_.load();
  const rt::MotionState m = session_->state();
  s.paused = m.paused;
  s.faulted = m.mode == rt::MotionMode::Dead;
  s.output = prints_->get();
  s.dropped = ring_.dropped();
  return s;
}

kin::Vec Cell::commanded() const {
  std::lock_guard<std::mutex> lock(mu_);
  return rest_q_;
}

std::vector<rt::SegmentReport> Cell::segments() const {
  std::lock_guard<std::mutex> lock(mu_);
  return segs_;
}

std::string Cell::program_text() const {
  if (cfg_.script.empty()) return {};
  std::ifstream in(cfg_.script, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace ups::view

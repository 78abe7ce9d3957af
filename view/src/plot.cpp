// upsrun --plot: a run drawn like the paper's figures, with gnuplot (see ups/view.hpp).
//
// The run is a session::Session in virtual time on the driver upsrun would use; its set
// points are collected from on_tick (the calling thread in virtual time) and written, with a
// gnuplot script, into a temporary folder; gnuplot draws them:
//   - one panel per moving actuator (at most six, the longest travels): position, velocity
//     and acceleration against the trajectory tick (Cheng, Figs. 8 and 9), with the segment
//     boundaries as solid lines and the start and end of each blend as dashed ones;
//   - when the TCP moved, its path seen from above, x against y (Fig. 10).
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "ups/view.hpp"

extern char** environ;

namespace ups::view {

namespace {

namespace fs = std::filesystem;

struct Row {
  long tick;
  int segment;
  bool blending;
  std::vector<double> q, qd, qdd;
  bool tcp_ok;
  double x, y, z;
};

std::string quoted(const std::string& s) {   // a gnuplot string literal
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}

int run_gnuplot(const fs::path& script, std::string& why) {
  pid_t pid;
  std::string s = script.string();
  char arg0[] = "gnuplot";
  char* argv[] = {arg0, s.data(), nullptr};
  if (posix_spawnp(&pid, "gnuplot", nullptr, nullptr, argv, environ) != 0) {
    why = "--plot needs gnuplot (Debian: apt-get install gnuplot-nox; scripts/setup.sh installs it)";
    return -1;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
    why = "--plot needs gnuplot (Debian: apt-get install gnuplot-nox; scripts/setup.sh installs it)";
    return -1;
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    why = "gnuplot failed";
    return -1;
  }
  return 0;
}

}  // namespace

int plot(const std::string& file, const session::Options& o, session::Streams io) {
  std::error_code ec;
  fs::path tmp;
  try {
    const std::string ext = fs::path(file).extension().string();
    if (ext != ".svg" && ext != ".png") throw session::Failure(session::Exit::Usage, "--plot " + file + ": expected FILE.svg or FILE.png");
    if (o.script.empty()) throw session::Failure(session::Exit::Usage, "--plot needs a program (SCRIPT, or - for standard input)");
    if (o.realtime || o.check || o.disasm || !o.trace_path.empty() || !o.plan_json_path.empty())
      throw session::Failure(session::Exit::Usage, "--plot runs the program in virtual time: it takes no --realtime, --check, --disasm, --trace or --plan-json");
    std::unique_ptr<kin::Robot> robot = session::load_robot(o.robot_file);
    std::vector<session::InputEvent> inputs;
    for (const auto& spec : o.inputs) inputs.push_back(session::parse_input_event(spec));
    lang::CompileOptions copt;
    copt.io_count = 32;
    lang::CompileResult compiled;
    if (o.script == "-") {
      std::ostringstream text;
      text << io.in.rdbuf();
      compiled = lang::compile_source(text.str(), "<stdin>", *robot, copt);
    } else {
      if (!fs::is_regular_file(o.script, ec)) throw session::Failure(session::Exit::Io, "cannot open '" + o.script + "'");
      compiled = lang::compile_file(o.script, *robot, copt);
    }
    if (!compiled.program) {
      for (const auto& d : compiled.errors) io.err << lang::format(d);
      io.err << lang::format_more_errors(compiled);
      return session::code(session::Exit::Data);
    }
    // The output must be writable before anything runs.
    {
      std::ofstream probe(file, std::ios::binary | std::ios::app);
      if (!probe) throw session::Failure(session::Exit::Io, "cannot write the plot '" + file + "'");
    }
    session::Drivers drivers = session::make_drivers(o.driver, *robot, inputs, o.loopback);
    session::SignalGuard guard;
    session::Session::Config cfg;
    cfg.stop_after = o.stop_after;
    cfg.signal = &session::SignalGuard::signal();
    cfg.max_steps = session::Options::kMaxIdleSteps;   // every run ends, as upsrun's do
    cfg.max_memory = o.memory_limit_mib * 1024 * 1024;
    std::ostringstream prints;
    session::Session s(*robot, drivers, cfg, prints);
    const int n = robot->num_actuators();
    const auto& acts = robot->info().actuators;
    std::vector<Row> rows;
    kin::Vec seed;
    bool seeded = false;
    s.on_tick([&](const rt::Command& c, const kin::Vec&) {
      Row r{c.tick, c.segment, c.blending, {}, {}, {}, false, 0, 0, 0};
      for (int i = 0; i < n; ++i) {
        r.q.push_back(kin::to_external(acts[i].unit, c.q[i]));
        r.qd.push_back(kin::to_external(acts[i].unit, c.qd[i]));
        r.qdd.push_back(kin::to_external(acts[i].unit, c.qdd[i]));
      }
      kin::Vec phi;
      if (robot->direct(c.q, phi, seeded ? &seed : nullptr)) {
        seed = phi;
        seeded = true;
        const kin::Pose T = robot->forward(phi);
        r.tcp_ok = true;
        r.x = T.translation().x(), r.y = T.translation().y(), r.z = T.translation().z();
      }
      rows.push_back(std::move(r));
    });
    session::Outcome out = s.run(*compiled.program);
    io.err << prints.str() << out.message;
    if (out.exit != session::Exit::Ok) return session::code(out.exit);
    if (rows.empty()) throw session::Failure(session::Exit::Data, "--plot: the program moves nothing");

    // Which actuators moved, longest travel first (at most six panels).
    std::vector<std::pair<double, int>> travel;
    for (int i = 0; i < n; ++i) {
      double lo = rows[0].q[i], hi = lo;
      for (const auto& r : rows) lo = std::min(lo, r.q[i]), hi = std::max(hi, r.q[i]);
      if (hi - lo > 1e-9) travel.push_back({hi - lo, i});
    }
    std::sort(travel.begin(), travel.end(), [](auto& a, auto& b) { return a.first > b.first; });
    if (travel.size() > 6) travel.resize(6);
    std::sort(travel.begin(), travel.end(), [](auto& a, auto& b) { return a.second < b.second; });
    double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
    for (const auto& r : rows)
      if (r.tcp_ok) xlo = std::min(xlo, r.x), xhi = std::max(xhi, r.x), ylo = std::min(ylo, r.y), yhi = std::max(yhi, r.y);
    const bool tcp_moved = xhi - xlo > 1e-6 || yhi - ylo > 1e-6;

    tmp = fs::temp_directory_path() / ("upsrun-plot-" + std::to_string(::getpid()));
    fs::create_directories(tmp);
    {
      std::ofstream d(tmp / "run.dat");
      d.precision(10);
      for (const auto& r : rows) {
        d << r.tick;
        for (int i = 0; i < n; ++i) d << ' ' << r.q[i] << ' ' << r.qd[i] << ' ' << r.qdd[i];
        if (r.tcp_ok) d << ' ' << r.x << ' ' << r.y << ' ' << r.z;
        else d << " NaN NaN NaN";
        d << '\n';
      }
      if (!d) throw session::Failure(session::Exit::Io, "cannot write the plot's data in " + tmp.string());
    }
    // Segment and blend boundaries, from the set points themselves.
    std::vector<std::pair<long, bool>> marks;   // tick, is a blend boundary
    for (std::size_t k = 1; k < rows.size(); ++k) {
      if (rows[k].segment != rows[k - 1].segment && rows[k].segment != 0) marks.push_back({rows[k].tick, false});
      if (rows[k].blending != rows[k - 1].blending) marks.push_back({rows[k].tick, true});
    }
    const int panels = static_cast<int>(travel.size()) + (tcp_moved ? 1 : 0);
    const int cols = panels > 1 ? 2 : 1, prow = (panels + cols - 1) / cols;
    const double T = robot->info().timing.tick_ms / 1000.0;
    std::ostringstream g;
    g << (ext == ".svg" ? "set terminal svg size " : "set terminal pngcairo size ") << 620 * cols << "," << 380 * prow
      << (ext == ".svg" ? " dynamic background '#ffffff' font 'sans,11'\n" : " font 'sans,10'\n");
    g << "set output " << quoted(file) << "\n";
    char title[256];
    std::snprintf(title, sizeof title, "%s: %ld ticks (%.3f s); segment boundaries solid, blends dashed",
                  o.script == "-" ? "<stdin>" : fs::path(o.script).filename().c_str(), rows.back().tick, rows.back().tick * T);
    g << "set multiplot layout " << prow << "," << cols << " title " << quoted(title) << "\n";
    g << "set grid\nset key top left box opaque\nset xlabel 'trajectory tick (" << robot->info().timing.tick_ms << " ms)'\n";
    for (const auto& [len, i] : travel) {
      (void)len;
      const std::string u(kin::unit_name(acts[i].unit));
      g << "unset arrow\n";
      for (const auto& [t, blend] : marks)
        g << "set arrow from " << t << ", graph 0 to " << t << ", graph 1 nohead lc rgb " << (blend ? "'#b5543f' dt 2" : "'#6a3fb5'") << " lw 1\n";
      g << "set title " << quoted(acts[i].name + ": position, velocity, acceleration") << "\n";
      g << "set ylabel " << quoted(u + ", " + u + "/s, " + u + "/s²") << "\n";
      const int c = 2 + 3 * i;
      g << "plot " << quoted((tmp / "run.dat").string()) << " using 1:" << c << " with lines lw 2 lc rgb '#2f6db5' title "
        << quoted(acts[i].name + " position (" + u + ")") << ", '' using 1:" << c + 1 << " with lines lw 2 dt 3 lc rgb '#17a34a' title "
        << quoted(acts[i].name + " velocity (" + u + "/s)") << ", '' using 1:" << c + 2 << " with lines lw 2 dt 2 lc rgb '#c8241b' title "
        << quoted(acts[i].name + " acceleration (" + u + "/s²)") << "\n";
    }
    if (tcp_moved) {
      g << "unset arrow\nset title 'the TCP seen from above (cf. Fig. 10)'\nset xlabel 'x (in)'\nset ylabel 'y (in)'\nset size ratio -1\n";
      const int c = 2 + 3 * n;
      g << "plot " << quoted((tmp / "run.dat").string()) << " using " << c << ":" << c + 1
        << " with lines lw 2 lc rgb '#17a34a' title 'TCP path'\n";
    }
    g << "unset multiplot\n";
    {
      std::ofstream gp(tmp / "plot.gp");
      gp << g.str();
      if (!gp) throw session::Failure(session::Exit::Io, "cannot write the plot's script in " + tmp.string());
    }
    std::string why;
    if (run_gnuplot(tmp / "plot.gp", why) != 0) throw session::Failure(session::Exit::Software, why);
    fs::remove_all(tmp, ec);
    io.out << "wrote " << file << ": " << rows.size() << " ticks, " << travel.size() << " actuator panel"
           << (travel.size() == 1 ? "" : "s") << (tcp_moved ? " and the TCP path" : "") << "\n";
    return session::code(session::Exit::Ok);
  } catch (const session::Failure& f) {
    if (!tmp.empty()) fs::remove_all(tmp, ec);
    io.err << "upsrun: error: " << f.what() << "\n";
    return session::code(f.exit);
  } catch (const std::exception& e) {
    if (!tmp.empty()) fs::remove_all(tmp, ec);
    io.err << "upsrun: internal error: " << e.what() << "\n";
    return session::code(session::Exit::Software);
  }
}

}  // namespace ups::view

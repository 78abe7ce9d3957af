// motion_invariants: random motion programs through the whole path, every set point checked.
//
//   motion_invariants --quick                       the CTest mode: fixed seeds, both robots
//   motion_invariants --robot upsarm --seeds 1:1000 --segments 20000
//   motion_invariants --robot puma --seed 17 --print   the program and schedule of one seed
//
// Exit 0 when no invariant was broken, 1 otherwise, 64 on a usage error.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>

#include "generator.hpp"
#include "harness.hpp"
#include "ups/kinematics.hpp"

#ifndef UPS_SOURCE_DIR
#error "UPS_SOURCE_DIR must name the source tree (examples/robots)"
#endif

using namespace ups;

namespace {

// The UPSarm in a trailer half loaded: a stack of packages the TCP must keep out of (the
// oracle checks the chord between consecutive set points against it).
std::string upsarm_stack_toml() {
  return std::string(kin::default_robot_toml()) +
         "\n[[obstacles]]\nname = \"stack\"\nmin = [70.0, 0.0, -24.0]\nmax = [150.0, 51.0, 15.0]\n";
}

std::unique_ptr<kin::Robot> load(const std::string& name) {
  if (name == "upsarm") return kin::default_robot();
  if (name == "upsarm-stack") return kin::parse_robot(upsarm_stack_toml(), "upsarm-stack (built in)");
  if (name == "puma") return kin::load_robot_file(std::string(UPS_SOURCE_DIR) + "/examples/robots/puma560.toml");
  return kin::load_robot_file(name);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"motion_invariants: random motion programs through compiler, VM, planner and controller; every set point checked"};
  std::string robot_name = "upsarm", seeds = "1:100", driver = "ideal";
  long segments = 0, seed = -1;
  int motions = 20, max_reports = 20, retries = 3;
  double holds = 0.25, stops = 0.25;
  bool quick = false, print = false, verbose = false, minimize_it = false, minimize_refusal = false, no_determinism = false, progress = false;
  auto* robot_opt = app.add_option("--robot", robot_name, "upsarm, upsarm-stack (the UPSarm with a stack of packages as an obstacle), puma, or a robot description file")->capture_default_str();
  app.add_option("--seeds", seeds, "seed range A:B (inclusive)")->capture_default_str();
  app.add_option("--seed", seed, "one seed");
  app.add_option("--segments", segments, "stop once this many motion statements were generated (0: the whole seed range)");
  app.add_option("--motions", motions, "motion statements per program")->capture_default_str()->check(CLI::Range(1, 10000));
  app.add_option("--holds", holds, "share of runs with feed holds")->capture_default_str()->check(CLI::Range(0.0, 1.0));
  app.add_option("--stops", stops, "share of runs with an operator stop")->capture_default_str()->check(CLI::Range(0.0, 1.0));
  app.add_option("--retries", retries, "runs again without a refused statement, at most this many times per program")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  app.add_option("--driver", driver, "ideal or emulator")->capture_default_str();
  app.add_option("--max-reports", max_reports, "programs with violations printed in full")->capture_default_str();
  app.add_flag("--quick", quick, "the CTest mode: seeds 1:200 on upsarm, 1:150 on puma, 1:50 on upsarm-stack (or only --robot's), 20 motions each");
  app.add_flag("--print", print, "print the program and schedule of --seed and run nothing");
  app.add_flag("--minimize", minimize_it,
               "for --seed: the first run that found something (a violation, a stop by the controller's own checks), "
               "with as few lines as still find it, and what it found");
  app.add_flag("--minimize-refusal", minimize_refusal, "for --seed: the same, a refusal by the planner counting as a finding");
  app.add_flag("--no-determinism", no_determinism, "run each program once (no bit-for-bit comparison)");
  app.add_flag("--verbose", verbose, "a line per run: how it ended, the planner's message when it refused");
  app.add_flag("--progress", progress, "a line on standard error every 100 programs");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 64;
  }
  if (holds + stops > 1) {
    std::cerr << "motion_invariants: --holds and --stops add up to more than 1\n";
    return 64;
  }

  struct Job {
    std::string robot;
    long first, last;
  };
  std::vector<Job> jobs;
  if (quick) {
    // Fixed seeds: about 4,000 motion statements on the UPSarm, 3,000 on the PUMA 560 and
    // 1,000 on the UPSarm with an obstacle.
    // UPS_TEST_SCALE (0 < s <= 1, set by the sanitizer trees' test presets, whose builds run
    // several times slower) runs the first s of each range: the same programs, fewer of them.
    std::vector<Job> all{{"upsarm", 1, 200}, {"puma", 1, 150}, {"upsarm-stack", 1, 50}};
    if (const char* env = std::getenv("UPS_TEST_SCALE")) {
      const double scale = std::atof(env);
      if (scale > 0 && scale < 1)
        for (Job& j : all) j.last = std::max(j.first, static_cast<long>(std::ceil(j.last * scale)));
    }
    for (const Job& j : all)
      if (!robot_opt->count() || j.robot == robot_name) jobs.push_back(j);
    if (jobs.empty()) {
      std::cerr << "motion_invariants: --quick runs the robots upsarm, puma and upsarm-stack\n";
      return 64;
    }
  } else if (seed >= 0) {
    jobs = {{robot_name, seed, seed}};
  } else {
    const auto colon = seeds.find(':');
    try {
      const long a = std::stol(seeds.substr(0, colon));
      const long b = colon == std::string::npos ? a : std::stol(seeds.substr(colon + 1));
      if (a < 0 || b < a) throw std::invalid_argument("range");
      jobs = {{robot_name, a, b}};
    } catch (const std::exception&) {
      std::cerr << "motion_invariants: --seeds wants A:B with 0 <= A <= B, found '" << seeds << "'\n";
      return 64;
    }
  }

  inv::RunOptions opt;
  opt.driver = driver;
  opt.determinism = !no_determinism;
  inv::Mix mix;
  mix.motions = motions;
  long violations = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (const Job& job : jobs) {
    std::unique_ptr<kin::Robot> robot;
    try {
      robot = load(job.robot);
    } catch (const std::exception& e) {
      std::cerr << "motion_invariants: " << e.what() << "\n";
      return 64;
    }
    if (minimize_it || minimize_refusal) {
      // The seed's first run that found something, made as small as it goes.
      const inv::ProgramResult pr = inv::check_program(*robot, job.first, mix, holds, stops, opt, retries);
      for (std::size_t k = 0; k < pr.runs.size(); ++k) {
        const std::string sig = inv::signature(pr.runs[k], minimize_refusal);
        if (sig.empty()) continue;
        std::vector<int> kept;
        const inv::Program small = inv::minimize(*robot, pr.programs[k], pr.schedule, opt, sig, &kept);
        const inv::RunResult r = inv::run_program(*robot, small, pr.schedule, opt);
        std::cout << "# robot " << job.robot << ", seed " << job.first << ", run " << k + 1 << ": " << sig << "\n"
                  << "# schedule: " << pr.schedule.text() << "\n# lines of that run's program kept:";
        for (int n : kept) std::cout << " " << n;
        std::cout << "\n" << small.text;
        for (const auto& v : r.kept) std::cout << "# " << v.text() << "\n";
        if (!r.fault.empty()) std::cout << "# " << r.fault << "\n";
        return 0;
      }
      std::cout << "# robot " << robot->info().name << ", seed " << job.first << ": nothing found\n";
      continue;
    }
    if (print) {
      const inv::Program p = inv::generate(*robot, job.first, mix);
      std::cout << p.text << "# schedule: " << inv::schedule_for(job.first, p, holds, stops).text() << "\n";
      continue;
    }
    inv::Summary sum;
    sum.robot = job.robot + " (" + robot->info().name + ")";
    {
      std::ostringstream c;
      c << "motion_invariants --robot " << job.robot << " --motions " << motions << " --holds " << holds << " --stops "
        << stops << " --driver " << driver << " --retries " << retries;
      sum.command = c.str();
    }
    for (long s = job.first; s <= job.last; ++s) {
      if (segments > 0 && sum.motions >= segments) break;
      const inv::ProgramResult pr = inv::check_program(*robot, static_cast<std::uint64_t>(s), mix, holds, stops, opt, retries);
      if (verbose)
        for (std::size_t k = 0; k < pr.runs.size(); ++k) {
          const inv::RunResult& r = pr.runs[k];
          std::cout << "seed " << s << " run " << k + 1 << ": " << r.set_points << " set points, " << r.violations
                    << " violations";
          if (r.end == inv::RunResult::End::Refused) std::cout << ", refused line " << r.refusal_line << ": " << r.refusal;
          std::cout << "; last set point at tick " << r.last_tick;
          if (!r.requests.empty()) std::cout << "; requests at ticks: " << r.requests;
          if (r.fault_stops) std::cout << "; stopped by the controller: " << r.fault;
          std::cout << "\n";
        }
      sum.add(pr);
      if (progress && sum.programs % 100 == 0)
        std::cerr << "  " << sum.robot << ": seed " << s << ", " << sum.motions << " motions, " << sum.violations
                  << " violations\n";
    }
    std::cout << sum.text(max_reports);
    violations += sum.violations;
  }
  if (print) return 0;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "wall time " << wall << " s; violations " << violations << "\n";
  return violations == 0 ? 0 : 1;
}

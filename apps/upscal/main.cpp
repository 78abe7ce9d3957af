// upscal — calibrate a robot description against facts.
//
//   upscal FACTS.toml [-o FITTED.toml] [--algorithm LD_SLSQP|LN_BOBYQA] [--check]
//
// Fits the [[parameters]] of FACTS.toml (TOML paths into the description it names) to its
// [[facts]] by bounded least squares (NLopt), prints the fitted values and the residual of
// every fact, and writes the fitted description (the input text with the values replaced)
// to FITTED.toml, or to stdout with -o -. With --check it fits nothing: it prints the
// residuals of the description as it is. Exit status (as upsrun's, apps/cli_exit.hpp): 0 fitted,
// 64 usage, 65 a bad facts file or description, 70 the fit did not converge, 74 I/O.
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "../cli_exit.hpp"
#include "ups/kinematics.hpp"

namespace {

void print_residuals(const std::vector<ups::kin::FactResidual>& rs) {
  std::printf("%-14s %-6s %12s %8s\n", "fact", "comp", "residual", "weight");
  for (const auto& r : rs) {
    if (r.status != ups::kin::KinStatus::Ok) {
      std::printf("%-14s  map failed: %s\n", r.name.c_str(), std::string(ups::kin::status_name(r.status)).c_str());
      continue;
    }
    for (std::size_t i = 0; i < r.residual.size(); ++i) {
      double w = i < r.weights.size() ? r.weights[i] : 1.0;
      bool pose = r.residual.size() == 6 && r.labels[0] == "x";
      if (w == 0 && (!pose || std::abs(r.residual[i]) < 5e-7)) continue;  // not a fact's component
      std::printf("%-14s %-6s %+12.6f %-3s %5g\n", r.name.c_str(), r.labels[i].c_str(), r.residual[i],
                  r.units[i].c_str(), w);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"upscal: fit robot description constants to facts (NLopt least squares)"};
  app.set_version_flag("--version", std::string("upscal (ups) ") + UPS_VERSION);
  std::string facts, out, algorithm;
  bool check = false;
  app.add_option("facts", facts, "facts file (TOML)")->required();
  app.add_option("-o,--output", out, "write the fitted description here ('-' for stdout)");
  app.add_option("--algorithm", algorithm, "LD_SLSQP (default) or LN_BOBYQA");
  app.add_flag("--check", check, "only print the residuals of the description as it is");
  if (auto code = ups::apps::parse_or_exit(app, argc, argv)) return *code;
  try {
    ups::kin::CalibrationProblem pb = ups::kin::load_calibration_problem(facts);
    if (!algorithm.empty()) {
      if (algorithm != "LD_SLSQP" && algorithm != "LN_BOBYQA") {
        std::fprintf(stderr, "upscal: --algorithm: expected LD_SLSQP or LN_BOBYQA, found %s\n", algorithm.c_str());
        return static_cast<int>(ups::apps::Exit::Usage);
      }
      pb.algorithm = algorithm;
    }
    if (check) {
      auto robot = ups::kin::parse_robot(pb.description_text, pb.description_source);
      print_residuals(ups::kin::evaluate_facts(*robot, pb.facts));
      return static_cast<int>(ups::apps::Exit::Ok);
    }
    ups::kin::CalibrationResult r = ups::kin::calibrate(pb);
    std::printf("%s: %s, %d evaluations, cost %.3g -> %.3g (%s)\n", pb.facts_source.c_str(), pb.algorithm.c_str(),
                r.evaluations, r.cost_start, r.cost, r.message.c_str());
    std::printf("%-32s %14s %14s\n", "parameter", "start", "fitted");
    for (std::size_t i = 0; i < pb.parameters.size(); ++i)
      std::printf("%-32s %14.6f %14.6f\n", pb.parameters[i].key.c_str(), r.start[i], r.values[i]);
    print_residuals(r.residuals);
    if (!out.empty()) {
      if (out == "-") {
        std::cout << r.description;
      } else {
        std::ofstream o(out, std::ios::binary);
        o << r.description;
        if (!o) {
          std::fprintf(stderr, "upscal: cannot write %s\n", out.c_str());
          return static_cast<int>(ups::apps::Exit::Io);
        }
      }
    }
    return static_cast<int>(r.ok ? ups::apps::Exit::Ok : ups::apps::Exit::Software);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "upscal: error: %s\n", e.what());
    return ups::apps::exit_code(e);   // by the error's type (a file that cannot be read: 74)
  }
}

// ups_oracle: runs the differential oracle over a range of seeds (docs/reliability.md).
//
//   ups_oracle [--from N] [--count N] [--without FEATURE]... [--lua PATH] [--max-reports N]
//   ups_oracle --seed N [--print | --write DIR] [--without FEATURE]...
//
// Exit status: 0 when every program agreed, 1 when one or more differed, 2 for a usage error.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>

#include "oracle.hpp"

using namespace ups::oracle;

namespace {

/// Runs programs in both languages.
long max_steps = 50'000;

std::vector<std::pair<Outcome, Outcome>> run_both(const std::vector<Case>& cases, const std::string& lua) {
  std::vector<std::string> lua_programs;
  for (const auto& c : cases) lua_programs.push_back(c.lua);
  const std::vector<Outcome> l = run_lua(lua_programs, lua);
  std::vector<std::pair<Outcome, Outcome>> out;
  for (std::size_t i = 0; i < cases.size(); ++i) out.emplace_back(run_ups(cases[i].ups, max_steps), l[i]);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ups_oracle: random programs run in ups and in Lua 5.4; every printed line must agree"};
  std::uint64_t from = 1, count = 1000, seed = 0;
  std::vector<std::string> without;
  const char* env_lua = std::getenv("UPS_LUA");
  std::string lua = env_lua && *env_lua ? env_lua : "lua5.4";
  int max_reports = 3;
  std::size_t batch = 250;
  bool print = false, no_reduce = false, list = false;
  std::string write_dir;
  app.add_option("--from", from, "first seed (default 1)");
  app.add_option("--count", count, "number of seeds (default 1000)");
  auto* seed_opt = app.add_option("--seed", seed, "one seed: its report, or that it agrees");
  app.add_flag("--print", print, "with --seed: print both programs, run nothing")->needs(seed_opt);
  app.add_option("--write", write_dir, "with --seed: write DIR/seed-N.ups and DIR/seed-N.lua (runs by itself)")
      ->needs(seed_opt);
  app.add_option("--without", without, "turn a construct off: " + [] {
    std::string s;
    for (const auto& n : feature_names()) s += (s.empty() ? "" : ", ") + n;
    return s;
  }());
  app.add_flag("--list", list, "print one line per differing seed: the seed and the kind of difference");
  app.add_flag("--no-reduce", no_reduce, "report the generated programs as they are, not reduced");
  app.add_option("--lua", lua, "the Lua 5.4 interpreter (default $UPS_LUA or lua5.4)");
  app.add_option("--max-steps", max_steps, "the ups step budget per program (default 50000)");
  app.add_option("--max-reports", max_reports, "full reports printed (default 3); the rest are counted");
  app.add_option("--batch", batch, "Lua programs per subprocess (default 250)")->check(CLI::Range(1, 100000));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  Features features;
  std::string flags;
  for (const auto& w : without) {
    if (!disable_feature(features, w)) {
      std::cerr << "ups_oracle: no feature '" << w << "' (see --help)\n";
      return 2;
    }
    flags += " --without " + w;
  }
  const std::string self = "ups_oracle";
  if (*seed_opt) {
    from = seed;
    count = 1;
  }
  if (*seed_opt && (print || !write_dir.empty())) {
    const Case c = generate(seed, features);
    if (print) std::cout << "---- ups ----\n" << c.ups << "---- Lua (after prelude.lua) ----\n" << c.lua;
    if (!write_dir.empty()) {
      const std::string base = write_dir + "/seed-" + std::to_string(seed);
      std::ofstream(base + ".ups") << c.ups;
      std::ofstream(base + ".lua") << lua_standalone(c);
      std::cout << "wrote " << base << ".ups and " << base << ".lua\n";
    }
    return 0;
  }

  std::uint64_t programs = 0, lines = 0, differences = 0;
  std::map<std::string, std::uint64_t> endings, kinds;
  std::vector<std::uint64_t> differing;
  for (std::uint64_t start = from; start < from + count; start += batch) {
    const std::uint64_t n = std::min<std::uint64_t>(batch, from + count - start);
    std::vector<Case> cases;
    std::vector<std::string> lua_programs;
    for (std::uint64_t s = start; s < start + n; ++s) {
      cases.push_back(generate(s, features));
      lua_programs.push_back(cases.back().lua);
    }
    const std::vector<Outcome> lua_out = run_lua(lua_programs, lua);
    for (std::size_t i = 0; i < cases.size(); ++i) {
      const Outcome u = run_ups(cases[i].ups, max_steps);
      ++programs;
      lines += u.lines.size();
      ++endings[u.error.empty() ? "ended normally" : "error: " + u.error];
      const std::string kind = difference_kind(u, lua_out[i]);
      if (kind.empty()) continue;
      ++differences;
      ++kinds[kind];
      if (differing.size() < 20) differing.push_back(cases[i].seed);
      if (list) std::cout << "seed " << cases[i].seed << ": " << kind << "\n";
      if (static_cast<int>(differences) > max_reports) continue;
      const std::string reproduce = self + " --seed " + std::to_string(cases[i].seed) + flags;
      if (no_reduce) {
        std::cout << compare(cases[i], u, lua_out[i], reproduce) << "\n";
        continue;
      }
      // Reduce: keep deleting statements while the same kind of difference remains.
      const Reduction r = reduce(cases[i].seed, features, [&](const std::vector<Case>& candidates) {
        std::vector<bool> still;
        for (const auto& [cu, cl] : run_both(candidates, lua)) still.push_back(difference_kind(cu, cl) == kind);
        return still;
      });
      const auto [ru, rl] = run_both({r.reduced}, lua)[0];
      const std::string note = "reduced from " + std::to_string(r.statements_before) + " to " +
                               std::to_string(r.statements_after) + " statements (" + reproduce +
                               " --no-reduce: the program as generated)";
      std::cout << compare(r.reduced, ru, rl, reproduce, note) << "\n";
    }
  }
  std::cout << "oracle: " << programs << " programs (seeds " << from << ".." << from + count - 1 << flags << "), "
            << lines << " printed lines compared; ";
  bool first = true;
  for (const auto& [k, v] : endings) {
    std::cout << (first ? "" : ", ") << v << " " << k;
    first = false;
  }
  std::cout << "\n";
  if (differences == 0) {
    std::cout << "oracle: no differences\n";
    return 0;
  }
  std::cout << "oracle: " << differences << " programs differ (by where the outputs part and how each side ended):";
  for (const auto& [k, v] : kinds) std::cout << "\n  " << v << " × " << k;
  std::cout << "\noracle: first differing seeds:";
  for (auto s : differing) std::cout << " " << s;
  std::cout << "\n";
  return 1;
}

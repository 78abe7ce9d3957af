// Tests of the oracle itself: its Lua formatting is lang::format_shortest, its generator is
// deterministic and writes programs both languages accept, its runners report what happened,
// and its comparison fails on a difference with a readable report.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <set>

#include "internal.hpp"   // lang::format_shortest, internal to ups_lang
#include "oracle.hpp"
#include "ups/kinematics.hpp"
#include "ups/lang.hpp"

using namespace ups;
using namespace ups::oracle;

namespace {

std::string lua() {
  const char* l = std::getenv("UPS_LUA");
  return l && *l ? l : "lua5.4";
}

std::uint64_t next(std::uint64_t& s) {   // splitmix64: the same values on every machine
  std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// The values the parity test prints: edges of the format, then random doubles of every size.
std::vector<double> parity_values() {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> v = {0.0, -0.0, 1.0, -1.0, 0.5, 0.25, 1.0 / 3, 2.0 / 3, 0.1 + 0.2, 45, 1e-6, 1e-7, -1e-7,
                           5e-7, -5e-7, 4.9999999e-7, 5.0000001e-7, 1.5e-6, 2.5e-6, 0.0000015, 0.1234565, 0.9999995,
                           -0.9999995, 123456.7890125, 1e15, 1e16, 1e20, 1e21, 1e300, -1e300, 9007199254740993.0,
                           std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(),
                           std::numeric_limits<double>::min(), std::numeric_limits<double>::denorm_min(),
                           std::nan(""), inf, -inf};
  std::uint64_t s = 12345;
  for (int i = 0; i < 6000; ++i) {   // any bit pattern that is a finite double
    const std::uint64_t bits = next(s);
    double d;
    std::memcpy(&d, &bits, sizeof d);
    if (std::isfinite(d)) v.push_back(d);
  }
  for (int i = 0; i < 6000; ++i) {   // decimals with up to 8 digits, from 1e-9 to 1e12
    const double m = static_cast<double>(next(s) % 100000000) / 1e8;
    const int e = static_cast<int>(next(s) % 22) - 9;
    v.push_back((next(s) & 1 ? -1 : 1) * m * std::pow(10.0, e));
  }
  for (int i = 0; i < 3000; ++i) {   // halfway cases of the sixth decimal: k.dddddd5
    const double k = static_cast<double>(next(s) % 2000000) - 1000000;
    v.push_back((k + 0.5) / 1e6);
  }
  for (int e = -1074; e <= 1023; e += 1) v.push_back(std::ldexp(1.0, e));   // every power of two:
  for (int e = -1022; e <= 1023; e += 7) v.push_back(-std::ldexp(1.0, e));  // their gaps are uneven
  for (int e = -7; e <= 22; ++e) {   // where the layout changes: 1e-6 and 1e21
    v.push_back(std::pow(10.0, e));
    v.push_back(1.5 * std::pow(10.0, e));
    v.push_back(std::nextafter(std::pow(10.0, e), 0.0));
  }
  return v;
}

std::string lua_literal(double d) {
  if (std::isnan(d)) return "(0.0/0.0)";
  if (std::isinf(d)) return d > 0 ? "(1.0/0.0)" : "(-1.0/0.0)";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%a", d);   // hexadecimal: exact, and Lua reads it
  return std::string("(") + buf + ")";
}

}  // namespace

// FMT in prelude.lua must print every double exactly as lang::format_shortest (print) does.
TEST(OracleFormat, LuaFormatIsFormatShortest) {
  const std::vector<double> values = parity_values();
  std::vector<std::string> programs;
  for (std::size_t at = 0; at < values.size(); at += 1000) {
    std::string p = "RUN(function()\n";
    for (std::size_t i = at; i < std::min(values.size(), at + 1000); ++i) p += "P(" + lua_literal(values[i]) + ")\n";
    programs.push_back(p + "end)\n");
  }
  const std::vector<Outcome> out = run_lua(programs, lua());
  std::size_t i = 0, mismatches = 0;
  for (const auto& o : out) {
    ASSERT_EQ(o.error, "");
    for (const auto& line : o.lines) {
      ASSERT_LT(i, values.size());
      const std::string want = lang::format_shortest(values[i]);
      if (line != want && ++mismatches <= 10) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%a", values[i]);
        ADD_FAILURE() << "value " << buf << ": format_shortest \"" << want << "\", Lua FMT \"" << line << "\"";
      }
      ++i;
    }
  }
  EXPECT_EQ(i, values.size());
  EXPECT_EQ(mismatches, 0u);
}

TEST(OracleFormat, KnownForms) {   // the parity test compares something: a few fixed points
  const auto out = run_lua({"RUN(function() P(1.0/3.0, -0.0, 45.0, 1e20, 0.0000016, 0.0000005, 2.5, -1e-9, 1.0/0.0, 1e21, "
                            "0.1 + 0.2, 1e-7, 123456789012.5) end)"}, lua());
  ASSERT_EQ(out.size(), 1u);
  ASSERT_EQ(out[0].lines.size(), 1u);
  EXPECT_EQ(out[0].lines[0], "0.3333333333333333 0 45 100000000000000000000 0.0000016 5e-7 2.5 -1e-9 inf 1e+21 "
                             "0.30000000000000004 1e-7 123456789012.5");
}

TEST(OracleGenerator, DeterministicPerSeed) {
  for (std::uint64_t s : {1ULL, 2ULL, 99ULL, 123456789ULL}) {
    const Case a = generate(s), b = generate(s);
    EXPECT_EQ(a.ups, b.ups);
    EXPECT_EQ(a.lua, b.lua);
  }
  std::set<std::string> distinct;
  for (std::uint64_t s = 1; s <= 50; ++s) distinct.insert(generate(s).ups);
  EXPECT_EQ(distinct.size(), 50u);
  Features f;
  ASSERT_TRUE(disable_feature(f, "strings"));
  EXPECT_FALSE(disable_feature(f, "no-such-feature"));
  bool any_differs = false;
  for (std::uint64_t s = 1; s <= 20; ++s) any_differs |= generate(s, f).ups != generate(s).ups;
  EXPECT_TRUE(any_differs);
}

// Every generated Lua program is valid Lua whose only errors are the ups errors the prelude
// raises on purpose: any other error would be a gap the generator failed to close.
TEST(OracleGenerator, LuaSideOnlyFailsTheUpsWay) {
  const std::set<std::string> kinds = {"",
                                       "division by zero",
                                       "non-finite number",
                                       "sqrt of a negative number",
                                       "asin or acos beyond [-1, 1]",
                                       "used before it has a value",
                                       "returned no value",
                                       "index out of range",
                                       "log of a number not above 0",
                                       "clamp bounds"};
  std::vector<std::string> programs;
  std::vector<std::uint64_t> seeds;
  for (std::uint64_t s = 1; s <= 1500; ++s) {
    programs.push_back(generate(s).lua);
    seeds.push_back(s);
  }
  const auto out = run_lua(programs, lua());
  ASSERT_EQ(out.size(), programs.size());
  int bad = 0;
  for (std::size_t i = 0; i < out.size(); ++i)
    if (!kinds.count(out[i].error) && ++bad <= 5) ADD_FAILURE() << "seed " << seeds[i] << ": Lua " << out[i].error;
  EXPECT_EQ(bad, 0);
}

// Every generated ups program compiles (`scoping` included: a read before a procedure's
// assignment is a runtime error, not a compile-time one).
TEST(OracleGenerator, UpsSideCompiles) {
  Features f;
  const auto robot = kin::default_robot();
  int bad = 0;
  for (std::uint64_t s = 1; s <= 1500; ++s) {
    const auto r = lang::compile_source(generate(s, f).ups, "oracle.ups", *robot);
    if (!r.program && ++bad <= 5) ADD_FAILURE() << "seed " << s << ":\n" << lang::format(r.errors.at(0));
  }
  EXPECT_EQ(bad, 0);
}

TEST(OracleRunners, UpsOutcomes) {
  Outcome o = run_ups("print 1 / 3, \"a\" + \"b\", 2 > 1\nprint\n");
  EXPECT_EQ(o.error, "");
  EXPECT_EQ(o.lines, (std::vector<std::string>{"0.3333333333333333 ab true", ""}));
  o = run_ups("x = 0\nprint 1\nprint 1 / x\nprint 2\n");
  EXPECT_EQ(o.error, "division by zero");
  EXPECT_EQ(o.lines, std::vector<std::string>{"1"});
  EXPECT_NE(o.detail.find("oracle.ups:3:"), std::string::npos) << o.detail;
  EXPECT_EQ(run_ups("def f()\nend\nprint f()\n").error, "returned no value");
  EXPECT_EQ(run_ups("print 1 +\n").error, "compile error");
  EXPECT_EQ(run_ups("while true do\nend\n", 1000).error, "step budget");
  EXPECT_EQ(run_ups("s = \"xxxxxxxxxxxxxxxx\"\nwhile true do\n  print s\nend\n", 10'000'000).error, "output limit");
}

TEST(OracleRunners, LuaOutcomes) {
  const auto out = run_lua({"RUN(function() P(1.0 / 3.0, \"a\" .. \"b\", 2.0 > 1.0) P() end)",
                            "RUN(function() P(1.0) P(D(1.0, 0.0)) P(2.0) end)",
                            "RUN(function() P(V(nil)) end)",
                            "RUN(function() P(nosuch + 1) end)",
                            "RUN(function() while true do end end)",
                            "this is not Lua"},
                           lua());
  ASSERT_EQ(out.size(), 6u);
  EXPECT_EQ(out[0].error, "");
  EXPECT_EQ(out[0].lines, (std::vector<std::string>{"0.3333333333333333 ab true", ""}));
  EXPECT_EQ(out[1].error, "division by zero");
  EXPECT_EQ(out[1].lines, std::vector<std::string>{"1"});
  EXPECT_EQ(out[2].error, "returned no value");
  EXPECT_EQ(out[3].error.rfind("lua: ", 0), 0u) << out[3].error;
  EXPECT_EQ(out[4].error, "instruction budget");
  EXPECT_EQ(out[5].error.rfind("lua syntax: ", 0), 0u) << out[5].error;
}

TEST(OracleRunners, LuaThatCannotStartIsAnErrorOfEveryProgram) {
  const auto out = run_lua({"RUN(function() P(1.0) end)", "RUN(function() end)"}, "/nonexistent/lua5.4");
  ASSERT_EQ(out.size(), 2u);
  for (const auto& o : out) EXPECT_EQ(o.error.rfind("lua process: ", 0), 0u) << o.error;
}

TEST(OracleRunners, ClassifiesUpsErrors) {
  EXPECT_EQ(classify_ups_error("division by zero"), "division by zero");
  EXPECT_EQ(classify_ups_error("sqrt() of a negative number (-2)"), "sqrt of a negative number");
  EXPECT_EQ(classify_ups_error("asin() needs a value in [-1, 1], found 2"), "asin or acos beyond [-1, 1]");
  EXPECT_EQ(classify_ups_error("variable 'x' is used before it has a value"), "used before it has a value");
  EXPECT_EQ(classify_ups_error("procedure 'f' returned no value (it ended without 'return VALUE')"), "returned no value");
  EXPECT_EQ(classify_ups_error("the result of '*' is not a finite number"), "non-finite number");
  EXPECT_EQ(classify_ups_error("something else"), "ups: something else");
}

// The comparison can fail, and says where.
TEST(OracleCompare, ReportsTheFirstDifferentLine) {
  Case c;
  c.seed = 7;
  c.ups = "print 1\nprint 2\n";
  c.lua = "RUN(function()\nP(1.0)\nP(3.0)\nend)\n";
  const Outcome u = run_ups(c.ups);
  const Outcome l = run_lua({c.lua}, lua())[0];
  const std::string r = compare(c, u, l, "ups_oracle --seed 7");
  ASSERT_FALSE(r.empty());
  EXPECT_NE(r.find("seed 7"), std::string::npos) << r;
  EXPECT_NE(r.find("reproduce: ups_oracle --seed 7"), std::string::npos) << r;
  EXPECT_NE(r.find("first difference at output line 2:\n  ups: \"2\"\n  lua: \"3\""), std::string::npos) << r;
  EXPECT_NE(r.find("   2  print 2"), std::string::npos) << r;   // both programs, numbered
  EXPECT_NE(r.find("   3  P(3.0)"), std::string::npos) << r;
  EXPECT_NE(r.find("  | 3\n"), std::string::npos) << r;         // both outputs
  EXPECT_EQ(compare(c, u, u, "x"), "");
}

TEST(OracleCompare, AnErrorOnOneSideOnlyIsADifference) {
  Case c;
  c.seed = 8;
  c.ups = "x = 0\nprint 1 / x\n";
  c.lua = "RUN(function()\nx = 0.0\nP(1.0 / x)\nend)\n";   // Lua without the D() helper: inf
  const Outcome u = run_ups(c.ups);
  const Outcome l = run_lua({c.lua}, lua())[0];
  const std::string r = compare(c, u, l, "r");
  EXPECT_NE(r.find("ups: (no line 1: stopped with an error: division by zero)"), std::string::npos) << r;
  EXPECT_NE(r.find("lua: \"inf\""), std::string::npos) << r;
  // Same lines, different endings.
  c.lua = "RUN(function()\nx = 0.0\nP(SQ(-1.0))\nend)\n";
  const std::string r2 = compare(c, u, run_lua({c.lua}, lua())[0], "r");
  EXPECT_NE(r2.find("the 0 printed lines agree; then ups stopped with an error: division by zero, Lua stopped with an "
                    "error: sqrt of a negative number"),
            std::string::npos)
      << r2;
}

// The reducer deletes statements from both versions at once: what it keeps is still one
// program in two languages (they agree), and it keeps only what the predicate needs.
TEST(OracleReduce, KeepsBothVersionsTheSameProgram) {
  Features f;
  for (const char* off : {"statement_calls", "scoping", "errors", "unset_reads"}) disable_feature(f, off);
  auto agree_and_print_two = [&](const std::vector<Case>& cands) {
    std::vector<std::string> lua_programs;
    for (const auto& k : cands) lua_programs.push_back(k.lua);
    const auto lo = run_lua(lua_programs, lua());
    std::vector<bool> keep;
    for (std::size_t i = 0; i < cands.size(); ++i) {
      const Outcome uo = run_ups(cands[i].ups);
      keep.push_back(difference_kind(uo, lo[i]).empty() && uo.error.empty() && uo.lines.size() >= 2);
    }
    return keep;
  };
  int reduced = 0;
  for (std::uint64_t seed = 1; seed <= 40 && reduced < 3; ++seed) {
    const Case c = generate(seed, f);
    if (!agree_and_print_two({c})[0]) continue;
    const Reduction r = reduce(seed, f, agree_and_print_two);
    ++reduced;
    EXPECT_LT(r.statements_after, r.statements_before) << "seed " << seed;
    EXPECT_TRUE(agree_and_print_two({r.reduced})[0]) << r.reduced.ups << r.reduced.lua;
  }
  EXPECT_EQ(reduced, 3);
}

TEST(OracleCompare, DifferenceKinds) {
  Outcome a, b;
  a.lines = {"1", "2"};
  b.lines = {"1", "2"};
  EXPECT_EQ(difference_kind(a, b), "");
  b.lines = {"1", "3"};
  EXPECT_EQ(difference_kind(a, b), "a printed line differs; ups ended normally, Lua ended normally");
  b.lines = {"1"};
  b.error = "division by zero";
  EXPECT_EQ(difference_kind(a, b), "one side printed more lines; ups ended normally, Lua error 'division by zero'");
  b.lines = a.lines;
  EXPECT_EQ(difference_kind(a, b), "same lines; ups ended normally, Lua error 'division by zero'");
}

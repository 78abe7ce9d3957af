// tests/oracle/oracle.hpp — a differential oracle for the robot language.
//
// The law: for every seed, `generate(seed)` writes one random well-formed program twice, in
// ups and in Lua 5.4, with the same meaning; `run_ups` runs the first in-process (compiler,
// Vm, a null Machine), `run_lua` the second in a `lua5.4` subprocess after the helpers of
// prelude.lua; the two must print the same lines and end the same way (both normally, or
// both with a runtime error of the same kind after the same lines). Any other outcome is a
// Difference, reported with the seed, both programs, both outputs and the first line where
// they part. The generator is a pure function of (seed, features): a report is reproduced by
// `ups_oracle --seed N`.
//
// The semantic gaps between the languages, and how the generator closes each one, are listed
// in docs/reliability.md ("The differential oracle").
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace ups::oracle {

/// The constructs the generator may use. All are on by default (and in the CTest run); a
/// switch turns one off to tell which construct a difference depends on (`ups_oracle
/// --without NAME`).
struct Features {
  bool procedures = true;       // def / return / calls
  bool statement_calls = true;  // a procedure called as a statement, its value dropped
  bool recursion = true;        // procedures that call themselves, bounded by a depth argument
  bool loops = true;            // for (any step) and while
  bool strings = true;          // string values, + on strings, string equality
  bool scoping = true;          // a procedure reads a name before its first assignment there
                                // (docs: the name is local for the whole call, so the read
                                // has no value yet; assignments that shadow a global without
                                // such a read are generated either way)
  bool unset_reads = true;      // reads that may come before any assignment (an error)
  bool errors = true;           // division by zero, sqrt(-x), overflow, a call without value
  bool layout = true;           // one-line blocks, comments, continued lists, redundant ( )
  bool arith = true;            // % // ^ floor ceil round int sign clamp exp log
  bool lists = true;            // list literals, L[i], L[i] = v, append, len, for x in L, print
  bool formatting = true;       // str(x), format(...), string + number
};
/// The names of the switches, for --without and for reports.
std::vector<std::string> feature_names();
/// Turns feature `name` off; false when there is no such feature.
bool disable_feature(Features& f, const std::string& name);

struct Case {
  std::uint64_t seed = 0;
  std::string ups;   // the ups program
  std::string lua;   // the Lua program: one RUN(function() ... end) call, run after the prelude
};

/// The program pair of `seed`. Deterministic: the same seed and features give the same text
/// on every machine (the generator has its own RNG, splitmix64).
Case generate(std::uint64_t seed, const Features& features = {});

/// Delta debugging: the statements of a program, in both languages at once.
/// `still_fails` gets candidate programs and says, for each, whether it still shows the
/// difference being reduced (the same kind of difference, see ups_oracle.cpp).
using StillFails = std::function<std::vector<bool>(const std::vector<Case>&)>;
struct Reduction {
  Case reduced;   // the smallest program reached: no single edit of it still fails
  std::size_t statements_before = 0, statements_after = 0;
  int rounds = 0;   // calls of still_fails
};
/// Reduces the program of `seed`: repeatedly deletes one statement (or replaces an if, for or
/// while by one of its blocks) while `still_fails` holds for the result. The edits come from
/// the generator's own statement tree, so both versions stay the same program.
Reduction reduce(std::uint64_t seed, const Features& features, const StillFails& still_fails);

/// prelude.lua: the helpers every Lua program runs after (FMT, P, N, D, ...).
const std::string& lua_prelude();
/// The prelude and the program: a file that `lua5.4 FILE` runs by itself.
std::string lua_standalone(const Case& c);

/// How a program ended: the lines it printed, and the kind of error that stopped it, if any.
struct Outcome {
  std::vector<std::string> lines;
  std::string error;    // "" when it ended normally; else the kind ("division by zero", ...)
  std::string detail;   // the full message, for the report
};

/// Compiles and runs an ups program in-process (the UPSarm robot, a Machine that no program
/// of the generator calls, a step budget of `max_steps` and 256 KiB of output: generated
/// programs need far less of both, so a runaway is a bug and stops with "step budget" or
/// "output limit"). A compile error is the error kind "compile error".
Outcome run_ups(const std::string& program, long max_steps = 50'000);

/// Runs Lua programs (Case::lua texts) in one `lua` subprocess, each in a fresh global table.
/// A process that cannot be started or that dies gives every unfinished program the error
/// kind "lua process: ...".
std::vector<Outcome> run_lua(const std::vector<std::string>& programs, const std::string& lua = "lua5.4");

/// The class of an ups runtime error message, in the words prelude.lua uses ("division by
/// zero", "non-finite number", ...), or "ups: MESSAGE" when it is none of them.
std::string classify_ups_error(const std::string& message);

/// "" when the outcomes agree; else the readable report of the difference: the seed, the
/// command that reproduces it, `note` (when not empty), the first line where the outputs part,
/// both programs and both outputs.
std::string compare(const Case& c, const Outcome& ups, const Outcome& lua, const std::string& reproduce,
                    const std::string& note = "");
/// The kind of a difference, for counting them and for reduction: where the outputs part
/// ("a printed line differs", "one side printed more lines", or the same lines) and how each
/// side ended. "" when they agree.
std::string difference_kind(const Outcome& ups, const Outcome& lua);

}  // namespace ups::oracle

// The oracle's program generator: one random program, written in ups and in Lua 5.4 at once.
//
// The law: every construct is emitted twice, side by side, with the same meaning; where the
// languages differ the Lua side calls a helper of prelude.lua (FMT, N, D, SQ, U, V, FIN) or
// uses a translation (ups `for` → a Lua `while` with ups's test and increment). The generator
// is typed (number, string, boolean), so `and`/`or`/`not`/conditions only see booleans and
// `+` sees two numbers or two strings, and it is bounded:
//   * every loop has a bounded trip count: `for` starts and limits are literals or clamped
//     with min/max against literals, steps are literals or at least 0.25 in size; `while` runs
//     on a counter only the loop changes; loop variables and counters are never assigned
//     otherwise, and procedures never touch the caller's;
//   * calls form a DAG (a procedure calls only procedures generated before it) plus bounded
//     self-recursion: a recursive procedure's first parameter is a depth d ≤ 4 at every
//     outside call, each self call passes d − 1, − 1.5 or − 2, at most two self calls per
//     invocation and none inside a loop, and d ≤ 0 returns: at most 63 invocations;
//   * a cost model (one unit per expression node and per loop trip, multiplied by the
//     enclosing loops' trip counts, and the callee's cost at a call) keeps every program
//     under a fixed budget of 30000 units, so it takes fewer VM steps than that;
//   * a string variable has a fixed capacity: only values that fit are stored in it (a read of
//     a variable counts its capacity), so strings cannot double their way out of memory;
//     accumulators (`acc = acc + "x"`) grow linearly and are only printed or compared.
// Definite assignment is tracked per block, so a read that may come before any assignment is
// emitted deliberately (Lua `U(x)`), never by accident.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "oracle.hpp"

namespace ups::oracle {

namespace {

struct Rng {
  std::uint64_t s;
  std::uint64_t next() {   // splitmix64
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  int below(int n) { return n <= 1 ? 0 : static_cast<int>(next() % static_cast<std::uint64_t>(n)); }
  int range(int lo, int hi) { return lo + below(hi - lo + 1); }
  bool chance(int percent) { return below(100) < percent; }
  template <class T>
  const T& pick(const std::vector<T>& v) { return v[static_cast<std::size_t>(below(static_cast<int>(v.size())))]; }
};

enum class Ty { Num, Str, Bool };
enum Prec { kOr = 1, kAnd, kNot, kCmp, kTerm, kFactor, kUnary, kPow, kPrimary };

/// An expression in both languages. `u` is minimally parenthesised by ups's precedence
/// (so the generator tests it); `l` is fully parenthesised (Lua's precedence differs: `not`
/// binds tighter there, `..` looser than `+`).
struct Ex {
  std::string u, l;
  int prec = kPrimary;
  bool literal = false;   // a number literal (perhaps negated): ups folds it into a constant
  double value = 0;
  int len = 0;            // strings: an upper bound of the length
};

enum class Role { Plain, Loop, Counter, Acc };
struct Var {
  Ty ty = Ty::Num;
  int cap = 0;   // strings: the longest value ever stored
  Role role = Role::Plain;
};

}  // namespace

// The program as a tree of statements, each written in both languages, so that the reducer
// can delete a statement (or replace a compound one by one of its blocks) from both at once.
struct Node;
using Block = std::vector<Node>;
struct Part {
  std::string text;          // a line; with `block` ≥ 0 and `inline_block`, "\x04" marks the block
  int block = -1;            // ≥ 0: that child block, `indent` deeper
  int indent = 0;
  bool inline_block = false; // ups one-line form: `if c then S end`
};
/// A procedure's header: rendered from what its body still holds, because after a reduction
/// the names it assigns (its Lua locals) may be fewer than when it was generated.
struct Def {
  std::string name;
  std::vector<std::string> params;
  std::set<std::string> declared;   // `global` names
  bool one_line = false;            // ups `def p(a) S end`, if the body is still one statement
};
struct Node {
  std::vector<Part> u, l;
  std::vector<Block> blocks;
  std::vector<std::string> assigns;   // names this statement assigns itself (not in its blocks)
  std::shared_ptr<const Def> def;     // a definition (the blocks[0] is its body): Lua hoists it
  bool compound = false;              // if / for / while: may be replaced by one of its blocks
  bool prologue = false;              // a prologue assignment: its global always has a value
};
struct Tree {
  Block top;
};

namespace {

Node simple(std::string u, std::string l) {
  Node n;
  n.u.push_back(Part{std::move(u)});
  n.l.push_back(Part{std::move(l)});
  return n;
}

bool is_simple(const Node& n) {
  return n.blocks.empty() && n.u.size() == 1 && n.l.size() == 1 && n.u[0].block < 0 && n.l[0].block < 0;
}

struct Proc {
  enum Kind { Value, MaybeVoid, Void };
  std::string name;
  std::vector<std::string> params;
  std::vector<Var> param_vars;
  Kind kind = Value;
  Ty ret = Ty::Num;
  int ret_cap = 0;
  bool recursive = false;
  long cost = 0;   // upper bound of the units one call costs
  Node def;        // the definition
};


struct Ctx {
  Proc* proc = nullptr;   // null: the top level
  std::map<std::string, Var> locals;          // parameters and assigned names (procedures)
  std::set<std::string> declared;             // `global` names of this procedure
  std::set<std::string> read_globals;         // undeclared globals read so far
  std::set<std::string> shadowed;             // ... and then assigned: locals for the whole call
  std::vector<std::set<std::string>> frames;  // definitely assigned, per open block
  std::set<std::string> maybe;                // assigned somewhere before this point
  std::set<std::string> fixed;                // loop variables and counters of open loops
  long mult = 1, cost = 0, budget = 0;
  int depth = 0, loop_depth = 0;
  int self_calls = 0;
  bool in_base = false;
  std::string depth_param;
};

std::string lua_num(const std::string& text) {   // a float literal in Lua
  if (text.find_first_of(".eE") == std::string::npos) return text + ".0";
  return text;
}

class Gen {
 public:
  Gen(std::uint64_t seed, const Features& f) : rng_{seed * 0x2545f4914f6cdd1dULL + 0x1234567ULL}, f_(f) {}
  Tree run();

 private:
  Rng rng_;
  Features f_;
  std::map<std::string, Var> globals_;
  std::set<std::string> prologue_;   // assigned before anything else: always have a value
  std::vector<Proc> procs_;
  int n_globals_ = 0, n_accs_ = 0, n_tmp_ = 0;
  /// List globals (`lists`): numbers only, assigned in the prologue, appended to only at the
  /// top level (where the multiplier of the cost model is exact), so `max_len` bounds the
  /// trips of a `for x in L`.
  struct ListVar {
    long max_len = 0;
  };
  std::map<std::string, ListVar> lists_;

  // ---- bookkeeping ----------------------------------------------------------------------
  bool afford(const Ctx& c, long units) const { return c.cost + units * c.mult <= c.budget; }
  void spend(Ctx& c, long units) { c.cost += units * c.mult; }
  bool rich(const Ctx& c) const { return afford(c, 60); }

  bool definite(const Ctx& c, const std::string& n) const {
    for (const auto& f : c.frames)
      if (f.count(n)) return true;
    return false;
  }
  void assigned(Ctx& c, const std::string& n) {
    c.frames.back().insert(n);
    c.maybe.insert(n);
  }
  bool is_local(const Ctx& c, const std::string& n) const { return c.proc && c.locals.count(n); }
  const Var* global_var(const std::string& n) const {
    auto it = globals_.find(n);
    return it == globals_.end() ? nullptr : &it->second;
  }

  // ---- literals -------------------------------------------------------------------------
  Ex num_lit(bool nonzero = false) {
    std::string t;
    for (;;) {
      const int k = rng_.below(100);
      if (k < 30) t = std::to_string(rng_.range(0, 10));
      else if (k < 45) t = std::to_string(rng_.range(11, 1000));
      else if (k < 65) {
        const int digits = rng_.range(1, 3);
        int frac = rng_.range(1, digits == 1 ? 9 : digits == 2 ? 99 : 999);
        std::string fs = std::to_string(frac);
        while (static_cast<int>(fs.size()) < digits) fs = "0" + fs;
        const int whole = rng_.chance(40) ? 0 : rng_.range(1, 99);
        t = (whole == 0 && rng_.chance(30) ? "" : std::to_string(whole)) + "." + fs;
      } else if (k < 75) {
        static const std::vector<std::string> sci = {"2.5e-1", "1e3", "1.5e2", "3e-4", "1e-3", "7.25e1", "1e0", "4E2"};
        t = rng_.pick(sci);
      } else if (k < 85) {   // near the sixth decimal, where printing rounds
        static const std::vector<std::string> fine = {"0.0000005", "0.0000004", "0.0000006", "1e-7", "0.1234565",
                                                      "2.0000005", "0.9999995", "0.3333333", "1.0000001", "0.0000015"};
        t = rng_.pick(fine);
      } else if (k < 93) {
        static const std::vector<std::string> big = {"1e15", "123456789012", "1e20", "65536", "4294967296",
                                                     "9007199254740993", "1e12", "2.5e17"};
        t = rng_.pick(big);
      } else if (k < 97 && f_.errors) {
        t = rng_.chance(50) ? "1e200" : "1e-200";   // overflow and underflow within reach
      } else {
        t = std::to_string(rng_.range(0, 3));
      }
      const double v = std::strtod(t.c_str(), nullptr);
      if (!(nonzero && v == 0)) {
        Ex e{t, lua_num(t), kPrimary, true, v, 0};
        return e;
      }
    }
  }

  Ex str_lit(int budget) {
    static const std::vector<std::string> parts = {"a", "b", "xy", "hello", "UPS", "arm", " ", "-", "1.5", "#",
                                                   "\\t", "\\\"", "\\\\", "\\n", "0", "z9", "end", "  ", ",", "top"};
    std::string t;
    int len = 0;
    const int n = rng_.range(0, 3);
    for (int i = 0; i < n; ++i) {
      const std::string& p = rng_.pick(parts);
      const int pl = p[0] == '\\' ? 1 : static_cast<int>(p.size());
      if (len + pl > budget) break;
      t += p;
      len += pl;
    }
    Ex e{"\"" + t + "\"", "\"" + t + "\"", kPrimary, false, 0, len};
    return e;
  }

  // ---- expressions ----------------------------------------------------------------------
  static std::string paren_u(const Ex& e, bool need) { return need ? "(" + e.u + ")" : e.u; }

  Ex binary(const Ex& a, const std::string& uop, const Ex& b, int prec, const std::string& lua) {
    Ex e;
    e.u = paren_u(a, a.prec < prec) + " " + uop + " " + paren_u(b, b.prec <= prec);
    e.l = lua;
    e.prec = prec;
    return e;
  }

  void maybe_paren(Ex& e) {
    if (f_.layout && e.prec != kPrimary && rng_.chance(6)) {
      e.u = "(" + e.u + ")";
      e.prec = kPrimary;
    }
  }

  /// A variable of type t that can be read here (for strings: capacity ≤ budget; accumulators
  /// only where `acc_ok`). Returns false when there is none.
  bool var_read(Ctx& c, Ty t, int budget, bool acc_ok, Ex& out) {
    struct Cand { std::string name; Var v; bool safe; bool placeholder; };
    std::vector<Cand> cands;
    auto fits = [&](const Var& v) {
      if (v.ty != t) return false;
      if (v.role == Role::Acc) return acc_ok;
      return t != Ty::Str || v.cap <= budget;
    };
    if (c.proc) {
      for (const auto& [n, v] : c.locals)
        if (fits(v)) cands.push_back({n, v, definite(c, n), false});
      for (const auto& [n, v] : globals_) {
        if (c.locals.count(n) || !fits(v)) continue;
        if (c.declared.count(n)) cands.push_back({n, v, prologue_.count(n) > 0 || definite(c, n), false});
        else cands.push_back({n, v, prologue_.count(n) > 0, true});
      }
    } else {
      for (const auto& [n, v] : globals_)
        if (fits(v)) cands.push_back({n, v, definite(c, n), false});
    }
    std::vector<const Cand*> safe, unsafe;
    for (const auto& k : cands) {
      // A local of a procedure that no earlier line assigns (being assigned now, or a loop
      // variable in its own start): the docs make it local for the whole call, so the read
      // has no value yet. That is the `scoping` feature; other unset reads are `unset_reads`.
      const bool fresh = c.proc && c.locals.count(k.name) && !k.safe && !c.maybe.count(k.name);
      if (k.safe) safe.push_back(&k);
      else if (fresh ? f_.scoping : f_.unset_reads) unsafe.push_back(&k);
    }
    const Cand* pick = nullptr;
    if (!unsafe.empty() && rng_.below(1000) < 8) pick = unsafe[static_cast<std::size_t>(rng_.below(static_cast<int>(unsafe.size())))];
    else if (!safe.empty()) pick = safe[static_cast<std::size_t>(rng_.below(static_cast<int>(safe.size())))];
    if (!pick) return false;
    out = Ex{pick->name, "", kPrimary, false, 0, pick->v.role == Role::Acc ? 0 : pick->v.cap};
    if (pick->placeholder) {   // resolved when the procedure is complete (scoping)
      c.read_globals.insert(pick->name);
      out.l = "\x02" + pick->name + "\x03";
    } else {
      out.l = pick->safe ? pick->name : "U(" + pick->name + ")";
    }
    spend(c, 1);
    return true;
  }

  Ex depth_arg(Ctx& c) {
    if (rng_.chance(70) || !rich(c)) {
      static const std::vector<std::string> d = {"0", "1", "2", "3", "4", "2.5", "-1", "3.5"};
      const std::string t = rng_.pick(d);
      Ex e{t, lua_num(t), t[0] == '-' ? kUnary : kPrimary, true, std::strtod(t.c_str(), nullptr), 0};
      if (t[0] == '-') e.l = "(" + e.l + ")";
      return e;
    }
    Ex x = num(c, 1);
    return Ex{"min(" + x.u + ", 3)", "math.min(" + x.l + ", 3.0)", kPrimary, false, 0, 0};
  }

  /// Arguments for p; `self` passes the decremented depth first.
  std::pair<std::string, std::string> args(Ctx& c, const Proc& p, bool self) {
    std::string u, l;
    const bool cont = f_.layout && rng_.chance(5);
    for (std::size_t i = 0; i < p.params.size(); ++i) {
      Ex a;
      if (p.recursive && i == 0) {
        if (self) {
          static const std::vector<std::string> dec = {"1", "1.5", "2"};
          const std::string d = rng_.pick(dec);
          a = Ex{c.depth_param + " - " + d, "N(" + c.depth_param + " - " + lua_num(d) + ")", kTerm, false, 0, 0};
        } else {
          a = depth_arg(c);
        }
      } else {
        a = any(c, 1, p.param_vars[i].ty, p.param_vars[i].cap, false);
      }
      if (i) {
        u += cont ? ",\n    " : ", ";
        l += ", ";
      }
      u += a.u;
      l += a.l;
    }
    return {u, l};
  }

  /// May the procedure being generated call itself here? Not in its base case, not inside a
  /// loop (or a loop's condition), at most twice per invocation.
  static bool self_ok(const Ctx& c) {
    return c.proc && c.proc->recursive && c.loop_depth == 0 && !c.in_base && c.self_calls < 2;
  }
  Ex self_call(Ctx& c) {
    ++c.self_calls;
    auto [u, l] = args(c, *c.proc, true);
    spend(c, 2);
    return Ex{c.proc->name + "(" + u + ")", c.proc->name + "(" + l + ")", kPrimary, false, 0, 0};
  }

  /// A call of a procedure with a value of type t, or false.
  bool call_expr(Ctx& c, Ty t, int budget, Ex& out) {
    if (!f_.procedures) return false;
    std::vector<int> cands;
    for (int i = 0; i < static_cast<int>(procs_.size()); ++i) {
      const Proc& p = procs_[static_cast<std::size_t>(i)];
      if (p.kind == Proc::Void || p.ret != t || (t == Ty::Str && p.ret_cap > budget)) continue;
      if (!afford(c, p.cost + 4)) continue;
      cands.push_back(i);
    }
    if (self_ok(c) && c.proc->kind != Proc::Void && c.proc->ret == t && (cands.empty() || rng_.chance(40))) {
      out = self_call(c);
      return true;
    }
    // A procedure that returns nothing, used as a value: an error in both.
    if (f_.errors && rng_.below(1000) < 5) {
      for (int i = 0; i < static_cast<int>(procs_.size()); ++i)
        if (procs_[static_cast<std::size_t>(i)].kind == Proc::Void && afford(c, procs_[static_cast<std::size_t>(i)].cost + 4)) {
          cands = {i};
          break;
        }
    }
    if (cands.empty()) return false;
    Proc& p = procs_[static_cast<std::size_t>(rng_.pick(cands))];
    spend(c, p.cost + 2);
    auto [u, l] = args(c, p, false);
    out = Ex{p.name + "(" + u + ")", p.name + "(" + l + ")", kPrimary, false, 0, p.ret_cap};
    if (p.kind != Proc::Value) out.l = "V(" + out.l + ")";
    return true;
  }

  Ex any(Ctx& c, int d, Ty t, int budget, bool acc_ok) {
    switch (t) {
      case Ty::Num: return num(c, d);
      case Ty::Str: return str(c, d, budget, acc_ok);
      case Ty::Bool: return boolean(c, d);
    }
    return num(c, d);
  }

  Ty random_type() {
    const int k = rng_.below(100);
    if (k < 50 || (!f_.strings && k < 75)) return Ty::Num;
    if (k < 75 && f_.strings) return Ty::Str;
    return Ty::Bool;
  }

  Ex num(Ctx& c, int d) {
    if (!rich(c)) d = 0;
    const int k = rng_.below(100);
    Ex e;
    if (d <= 0 || k < 25) {
      spend(c, 1);
      if (f_.lists && !lists_.empty() && rng_.chance(12)) return list_read(c);
      if (rng_.chance(55) && var_read(c, Ty::Num, 0, false, e)) return e;
      return num_lit();
    }
    spend(c, 1);
    if (k < 33) {   // unary minus
      Ex a = num(c, d - 1);
      e.prec = kUnary;
      e.literal = a.literal;
      e.value = -a.value;
      e.u = "-" + paren_u(a, a.prec < kUnary);
      if (e.u.rfind("--", 0) == 0) e.u = "- " + e.u.substr(1);
      e.l = "(-" + a.l + ")";
      return e;
    }
    if (k < 65 && f_.arith && rng_.chance(25)) return arith(c, d);
    if (k < 65) {
      Ex a = num(c, d - 1), b = num(c, d - 1);
      static const char* const ops[] = {"+", "-", "*"};
      const std::string op = ops[rng_.below(3)];
      e = binary(a, op, b, op == "*" ? kFactor : kTerm, "N(" + a.l + " " + op + " " + b.l + ")");
      maybe_paren(e);
      return e;
    }
    if (k < 73) {   // division: a literal divisor is never 0 (that is a compile error in ups)
      Ex a = num(c, d - 1);
      Ex b = rng_.chance(60) ? num_lit(true) : num(c, d - 1);
      if (b.literal && b.value == 0) b = num_lit(true);
      e = binary(a, "/", b, kFactor, "D(" + a.l + ", " + b.l + ")");
      maybe_paren(e);
      return e;
    }
    if (k < 83 && call_expr(c, Ty::Num, 0, e)) return e;
    if (k < 95 && f_.arith && rng_.chance(40)) return arith_builtin(c, d);
    if (k < 95) {   // built-ins
      const int b = rng_.below(9);
      Ex a = num(c, d - 1);
      switch (b) {
        case 6: return Ex{"tan(" + a.u + ")", "TAN(" + a.l + ")"};
        case 7: {   // asin, acos: mostly of a value in [-1, 1]
          const bool as = rng_.chance(50);
          const std::string f = as ? "asin" : "acos", F = as ? "ASIN" : "ACOS";
          if (!f_.errors || rng_.chance(92)) return Ex{f + "(cos(" + a.u + "))", F + "(COS(" + a.l + "))"};
          return Ex{f + "(" + a.u + ")", F + "(" + a.l + ")"};
        }
        case 8: {
          Ex x = num(c, d - 1);
          return Ex{"atan2(" + a.u + ", " + x.u + ")", "ATAN2(" + a.l + ", " + x.l + ")"};
        }
        case 0: return Ex{"abs(" + a.u + ")", "math.abs(" + a.l + ")"};
        case 1:
          if (!f_.errors || rng_.chance(80)) return Ex{"sqrt(abs(" + a.u + "))", "SQ(math.abs(" + a.l + "))"};
          return Ex{"sqrt(" + a.u + ")", "SQ(" + a.l + ")"};
        case 2: return Ex{"sin(" + a.u + ")", "SIN(" + a.l + ")"};
        case 3: return Ex{"cos(" + a.u + ")", "COS(" + a.l + ")"};
        default: {   // 4, 5
          const std::string name = b == 4 ? "min" : "max";
          std::string u = a.u, l = a.l;
          const int n = rng_.range(0, 2);
          for (int i = 0; i < n; ++i) {
            Ex x = num(c, d - 1);
            u += ", " + x.u;
            l += ", " + x.l;
          }
          return Ex{name + "(" + u + ")", "math." + name + "(" + l + ")"};
        }
      }
    }
    if (f_.layout && rng_.chance(50)) {
      Ex a = num(c, d - 1);
      return Ex{"(" + a.u + ")", a.l, kPrimary, a.literal, a.value, 0};
    }
    return num_lit();
  }

  /// a % b, a // b, a ^ b.
  Ex arith(Ctx& c, int d) {
    Ex a = num(c, d - 1);
    const int w = rng_.below(3);
    if (w == 2) {   // ^: right-associative, above unary minus
      static const std::vector<std::string> small = {"2", "0.5", "3", "1.5", "0", "1", "-1", "-2"};
      Ex b;
      if (rng_.chance(60)) {
        const std::string t = rng_.pick(small);
        b = Ex{t, lua_num(t), t[0] == '-' ? kUnary : kPrimary, true, std::strtod(t.c_str(), nullptr), 0};
        if (t[0] == '-') b.l = "(" + b.l + ")";
      } else {
        b = num(c, d - 1);
      }
      Ex e;
      e.u = paren_u(a, a.prec <= kPow) + " ^ " + paren_u(b, b.prec < kPow);
      e.l = "POW(" + a.l + ", " + b.l + ")";
      e.prec = kPow;
      maybe_paren(e);
      return e;
    }
    Ex b = rng_.chance(60) ? num_lit(true) : num(c, d - 1);
    if (b.literal && b.value == 0) b = num_lit(true);
    Ex e = w == 0 ? binary(a, "%", b, kFactor, "MOD(" + a.l + ", " + b.l + ")")
                  : binary(a, "//", b, kFactor, "IDIV(" + a.l + ", " + b.l + ")");
    maybe_paren(e);
    return e;
  }

  /// floor ceil round int sign clamp exp log
  Ex arith_builtin(Ctx& c, int d) {
    Ex a = num(c, d - 1);
    switch (rng_.below(8)) {
      case 0: return Ex{"floor(" + a.u + ")", "FLOOR(" + a.l + ")"};
      case 1: return Ex{"ceil(" + a.u + ")", "CEIL(" + a.l + ")"};
      case 2: return Ex{"round(" + a.u + ")", "ROUND(" + a.l + ")"};
      case 3: return Ex{"int(" + a.u + ")", "INT(" + a.l + ")"};
      case 4: return Ex{"sign(" + a.u + ")", "SIGN(" + a.l + ")"};
      case 5: {
        if (f_.errors && rng_.chance(10)) {
          Ex lo = num(c, 0), hi = num(c, 0);
          return Ex{"clamp(" + a.u + ", " + lo.u + ", " + hi.u + ")", "CLAMP(" + a.l + ", " + lo.l + ", " + hi.l + ")"};
        }
        const int lo = rng_.range(-50, 10), hi = lo + rng_.range(0, 60);
        Ex l = int_lit(lo), h = int_lit(hi);
        return Ex{"clamp(" + a.u + ", " + l.u + ", " + h.u + ")", "CLAMP(" + a.l + ", " + l.l + ", " + h.l + ")"};
      }
      case 6:
        if (!f_.errors || rng_.chance(70)) return Ex{"exp(min(" + a.u + ", 50))", "EXP(math.min(" + a.l + ", 50.0))"};
        return Ex{"exp(" + a.u + ")", "EXP(" + a.l + ")"};
      default:
        if (!f_.errors || rng_.chance(85)) return Ex{"log(abs(" + a.u + ") + 1)", "LOG(N(math.abs(" + a.l + ") + 1.0))"};
        return Ex{"log(" + a.u + ")", "LOG(" + a.l + ")"};
    }
  }
  static Ex int_lit(int v) {
    const std::string t = std::to_string(v);
    Ex e{t, lua_num(t), v < 0 ? kUnary : kPrimary, true, static_cast<double>(v), 0};
    if (v < 0) e.l = "(" + e.l + ")";
    return e;
  }

  /// An index of list L: mostly within it (1 + floor(abs(x)) % len(L)), sometimes anything.
  Ex list_index(Ctx& c, const std::string& L) {
    if (f_.errors && rng_.chance(6)) {
      Ex x = num(c, 0);
      return x;
    }
    if (rng_.chance(30)) return Ex{"1", "1.0", kPrimary, true, 1, 0};
    Ex x = num(c, 0);
    Ex e;
    e.u = "1 + floor(abs(" + x.u + ")) % len(" + L + ")";
    e.l = "(1.0 + MOD(FLOOR(math.abs(" + x.l + ")), LEN(" + L + ")))";
    e.prec = kTerm;
    return e;
  }
  Ex list_read(Ctx& c) {
    std::vector<std::string> names;
    for (const auto& [n, v] : lists_) names.push_back(n);
    const std::string L = rng_.pick(names);
    spend(c, 3);
    if (rng_.chance(25)) return Ex{"len(" + L + ")", "LEN(" + L + ")"};
    Ex i = list_index(c, L);
    return Ex{L + "[" + i.u + "]", "IX(" + L + ", " + i.l + ")"};
  }

  /// Statements on lists: append (top level only), L[i] = v, for x in L (top level only).
  void list_statement(Ctx& c, Block& out) {
    std::vector<std::string> names;
    for (const auto& [n, v] : lists_) names.push_back(n);
    const std::string L = rng_.pick(names);
    const int k = rng_.below(100);
    if (!c.proc && k < 40) {
      Ex x = num(c, rng_.range(0, 2));
      lists_[L].max_len += c.mult;
      spend(c, 2);
      out.push_back(simple("append(" + L + ", " + x.u + ")", L + "[#" + L + " + 1] = " + x.l));
      return;
    }
    // Not inside a loop: an append after it in the loop's body would lengthen the list
    // beyond max_len before the next time it runs.
    if (!c.proc && k < 70 && c.loop_depth == 0 && c.depth < 3 && rich(c) && f_.loops) return for_in(c, out, L);
    if (!c.proc && k < 80) {
      out.push_back(simple("print " + L, "P(" + L + ")"));
      return;
    }
    Ex i = list_index(c, L);
    Ex x = num(c, rng_.range(0, 2));
    spend(c, 3);
    out.push_back(simple(L + "[" + i.u + "] = " + x.u, "SETIX(" + L + ", " + i.l + ", " + x.l + ")"));
  }

  void for_in(Ctx& c, Block& out, const std::string& L) {
    const std::string v = "e" + std::to_string(++n_tmp_);
    globals_[v] = Var{Ty::Num, 0, Role::Loop};
    const long trips = lists_[L].max_len + 1;
    const int id = ++n_tmp_;
    const std::string T = "T" + std::to_string(id), K = "K" + std::to_string(id);
    Node n;
    n.compound = true;
    n.blocks.emplace_back();
    spend(c, trips);
    c.fixed.insert(v);
    c.mult *= trips;
    ++c.loop_depth;
    c.frames.emplace_back();   // v has a value inside the loop, not necessarily after it
    c.frames.back().insert(v);
    bool r = false;
    frame_after(c, rng_.range(1, 3), r, n.blocks[0]);
    c.frames.pop_back();
    --c.loop_depth;
    c.mult /= trips;
    c.fixed.erase(v);
    assigned(c, v);   // a list is never empty: the loop ran at least once
    n.l = {Part{"do"},
           Part{"  local " + T + " = CP(" + L + ")"},
           Part{"  local " + K + " = 0"},
           Part{"  while " + K + " < #" + T + " do"},
           Part{"    " + K + " = " + K + " + 1"},
           Part{"    " + v + " = " + T + "[" + K + "]"},
           Part{"", 0, 4},
           Part{"  end"},
           Part{"end"}};
    n.assigns = {v};
    const std::string head = "for " + v + " in " + L + " do";
    if (one_line(n.blocks[0])) n.u = {Part{head + " \x04 end", 0, 0, true}};
    else n.u = {Part{head}, Part{"", 0, 2}, Part{"end"}};
    out.push_back(std::move(n));
  }

  /// format(...) with a format string from a fixed list, its values of the kinds it needs.
  Ex format_call(Ctx& c, int d) {
    struct Spec { const char* f; const char* kinds; };   // N number, I whole number, S string
    static const Spec specs[] = {{"%.3f", "N"}, {"%5.1f", "N"}, {"%e", "G"}, {"%.2e", "G"}, {"%g", "G"},
                                 {"%10.4g", "G"}, {"%-8.2f|", "N"}, {"%+.1f", "N"}, {"%d", "I"}, {"%5d", "I"},
                                 {"%x", "I"}, {"%05d", "I"}, {"%s", "S"}, {"%-6s|", "S"}, {"%.2s", "S"},
                                 {"x=%.2f y=%d", "NI"}, {"%% %d", "I"}, {"[%s] %g", "SG"}, {"%#x", "I"}, {"% d", "I"}};
    const Spec& sp = specs[rng_.below(static_cast<int>(sizeof specs / sizeof specs[0]))];
    std::string u = std::string("format(\"") + sp.f + "\"", l = std::string("string.format(\"") + sp.f + "\"";
    for (const char* k = sp.kinds; *k; ++k) {
      u += ", ";
      l += ", ";
      if (*k == 'S') {
        Ex s = str(c, d - 1, 20, false);
        u += s.u;
        l += s.l;
      } else {
        Ex x = num(c, d - 1);
        if (*k == 'N') {
          u += "clamp(" + x.u + ", -1e9, 1e9)";
          l += "CLAMP(" + x.l + ", -1e9, 1e9)";
        } else if (*k == 'I') {
          u += "round(clamp(" + x.u + ", -1e6, 1e6))";
          l += "ROUND(CLAMP(" + x.l + ", -1e6, 1e6))";
        } else {
          u += x.u;
          l += x.l;
        }
      }
    }
    return Ex{u + ")", l + ")", kPrimary, false, 0, 60};
  }

  Ex str(Ctx& c, int d, int budget, bool acc_ok) {
    if (!rich(c)) d = 0;
    const int k = rng_.below(100);
    Ex e;
    spend(c, 1);
    if (d <= 0 || k < 35) {
      if (rng_.chance(55) && var_read(c, Ty::Str, budget, acc_ok, e)) return e;
      return str_lit(std::min(budget, 12));
    }
    if (f_.formatting && k < 50 && budget >= 60 && rng_.chance(30)) {
      const int w = rng_.below(4);
      if (w == 0) {
        Ex a = num(c, d - 1);
        return Ex{"str(" + a.u + ")", "STR(" + a.l + ")", kPrimary, false, 0, 24};
      }
      if (w == 1 && budget >= 80) return format_call(c, d);
      // a string and a number: the number joins as str() writes it
      Ex s = str(c, d - 1, budget - 24, acc_ok);
      Ex x = num(c, d - 1);
      if (w == 2) e = binary(s, "+", x, kTerm, "(" + s.l + " .. STR(" + x.l + "))");
      else e = binary(x, "+", s, kTerm, "(STR(" + x.l + ") .. " + s.l + ")");
      e.len = s.len + 24;
      maybe_paren(e);
      return e;
    }
    if (k < 75) {
      const int left = acc_ok ? budget : budget / 2;
      Ex a = str(c, d - 1, left, acc_ok);
      Ex b = str(c, d - 1, acc_ok ? budget : budget - a.len, acc_ok);
      e = binary(a, "+", b, kTerm, "(" + a.l + " .. " + b.l + ")");
      e.len = a.len + b.len;
      maybe_paren(e);
      return e;
    }
    if (call_expr(c, Ty::Str, budget, e)) return e;
    return str_lit(std::min(budget, 12));
  }

  Ex boolean(Ctx& c, int d) {
    if (!rich(c)) d = 0;
    const int k = rng_.below(100);
    Ex e;
    spend(c, 1);
    if (d <= 0 || k < 15) {
      if (rng_.chance(40) && var_read(c, Ty::Bool, 0, false, e)) return e;
      if (d > 0 || rng_.chance(50)) {
        Ex a = num(c, 0), b = num(c, 0);
        static const char* const ops[] = {"<", "<=", ">", ">=", "==", "!="};
        static const char* const lops[] = {"<", "<=", ">", ">=", "==", "~="};
        const int o = rng_.below(6);
        return binary(a, ops[o], b, kCmp, "(" + a.l + " " + lops[o] + " " + b.l + ")");
      }
      const bool v = rng_.chance(50);
      return Ex{v ? "true" : "false", v ? "true" : "false"};
    }
    if (k < 45) {   // comparisons of numbers
      Ex a = num(c, d - 1), b = num(c, d - 1);
      static const char* const ops[] = {"<", "<=", ">", ">=", "==", "!="};
      static const char* const lops[] = {"<", "<=", ">", ">=", "==", "~="};
      const int o = rng_.below(6);
      e = binary(a, ops[o], b, kCmp, "(" + a.l + " " + lops[o] + " " + b.l + ")");
      maybe_paren(e);
      return e;
    }
    if (k < 55) {   // equality of strings, booleans, or values of different types
      Ex a, b;
      const int w = rng_.below(10);
      if (w < 6 && f_.strings) {
        a = str(c, d - 1, 200, true);
        b = str(c, d - 1, 200, true);
      } else if (w < 8) {
        a = boolean(c, d - 1);
        b = boolean(c, d - 1);
      } else {
        a = any(c, d - 1, random_type(), 200, true);
        b = any(c, d - 1, random_type(), 200, true);
      }
      const bool eq = rng_.chance(50);
      e = binary(a, eq ? "==" : "!=", b, kCmp, "(" + a.l + (eq ? " == " : " ~= ") + b.l + ")");
      maybe_paren(e);
      return e;
    }
    if (k < 67) {
      Ex a = boolean(c, d - 1);
      e.u = "not " + paren_u(a, a.prec < kNot);
      e.l = "(not " + a.l + ")";
      e.prec = kNot;
      return e;
    }
    if (k < 90) {
      Ex a = boolean(c, d - 1), b = boolean(c, d - 1);
      const bool is_and = rng_.chance(50);
      e = binary(a, is_and ? "and" : "or", b, is_and ? kAnd : kOr, "(" + a.l + (is_and ? " and " : " or ") + b.l + ")");
      maybe_paren(e);
      return e;
    }
    if (call_expr(c, Ty::Bool, 0, e)) return e;
    const bool v = rng_.chance(50);
    return Ex{v ? "true" : "false", v ? "true" : "false"};
  }

  // ---- statements -----------------------------------------------------------------------
  std::string comment() {
    static const std::vector<std::string> words = {"note", "check the bound", "x", "# twice", "then end"};
    return rng_.pick(words);
  }

  /// A target for an assignment: an existing or new variable that may be assigned here.
  std::string target(Ctx& c, Var& v) {
    std::vector<std::string> cands;
    if (c.proc) {
      for (const auto& [n, x] : c.locals)
        if (x.role == Role::Plain && !c.fixed.count(n) && n != c.depth_param) cands.push_back(n);
      for (const auto& n : c.declared)
        if (globals_.at(n).role == Role::Plain) cands.push_back(n);
      const int k = rng_.below(100);
      if (k < 8) {   // declare an existing global and assign it
        std::vector<std::string> g;
        for (const auto& [n, x] : globals_)
          if (x.role == Role::Plain && !c.locals.count(n) && !c.declared.count(n)) g.push_back(n);
        if (!g.empty()) {
          const std::string n = rng_.pick(g);
          c.declared.insert(n);
          v = globals_.at(n);
          return n;
        }
      } else if (k < 12) {   // assign a global's name: a local for the whole call
        std::vector<std::string> g;
        for (const auto& [n, x] : globals_)
          if (x.role == Role::Plain && !c.locals.count(n) && !c.declared.count(n) &&
              (f_.scoping || !c.read_globals.count(n)))   // read before: `scoping`
            g.push_back(n);
        if (!g.empty()) {
          const std::string n = rng_.pick(g);
          if (c.read_globals.count(n)) c.shadowed.insert(n);
          c.locals[n] = globals_.at(n);
          v = globals_.at(n);
          return n;
        }
      }
      if (cands.empty() || rng_.chance(30)) {
        const std::string n = "l" + std::to_string(c.locals.size() + 1);
        if (!c.locals.count(n) && !globals_.count(n)) {
          Var x{random_type(), rng_.range(10, 80), Role::Plain};
          c.locals[n] = x;
          v = x;
          return n;
        }
      }
      if (cands.empty()) return "";
      const std::string n = rng_.pick(cands);
      v = c.locals.count(n) ? c.locals.at(n) : globals_.at(n);
      return n;
    }
    for (const auto& [n, x] : globals_)
      if (x.role == Role::Plain) cands.push_back(n);
    if (cands.empty() || rng_.chance(25)) {
      const std::string n = "g" + std::to_string(++n_globals_);
      Var x{random_type(), rng_.range(10, 80), Role::Plain};
      globals_[n] = x;
      v = x;
      return n;
    }
    const std::string n = rng_.pick(cands);
    v = globals_.at(n);
    return n;
  }

  void assign(Ctx& c, Block& out) {
    Var v;
    const std::string n = target(c, v);
    if (n.empty()) return print(c, out);
    Ex e = any(c, rng_.range(1, 3), v.ty, v.cap, false);
    assigned(c, n);
    out.push_back(simple(n + " = " + e.u, n + " = " + e.l));
    out.back().assigns = {n};
  }

  void accumulate(Ctx& c, Block& out) {
    std::vector<std::string> accs;
    for (const auto& [n, x] : globals_)
      if (x.role == Role::Acc && !c.locals.count(n)) accs.push_back(n);
    if (accs.empty()) return assign(c, out);
    const std::string n = rng_.pick(accs);
    if (c.proc) c.declared.insert(n);
    Ex e = str_lit(8);
    spend(c, 2);
    out.push_back(simple(n + " = " + n + " + " + e.u, n + " = " + n + " .. " + e.l));
    out.back().assigns = {n};
  }

  void print(Ctx& c, Block& out) {
    const int n = rng_.chance(5) ? 0 : rng_.range(1, 4);
    std::string u = "print", l = "P(";
    const bool cont = f_.layout && n > 1 && rng_.chance(8);
    for (int i = 0; i < n; ++i) {
      Ex e = any(c, rng_.range(0, 3), random_type(), 400, true);
      u += i == 0 ? " " : cont ? ",\n    " : ", ";
      l += i == 0 ? "" : ", ";
      u += e.u;
      l += e.l;
    }
    out.push_back(simple(u, l + ")"));
  }

  void call_statement(Ctx& c, Block& out) {
    std::vector<int> cands;
    for (int i = 0; i < static_cast<int>(procs_.size()); ++i)
      if (afford(c, procs_[static_cast<std::size_t>(i)].cost + 4)) cands.push_back(i);
    if (self_ok(c) && (cands.empty() || rng_.chance(40))) {
      Ex e = self_call(c);
      out.push_back(simple(e.u, e.l));
      return;
    }
    if (cands.empty()) return print(c, out);
    Proc& p = procs_[static_cast<std::size_t>(rng_.pick(cands))];
    spend(c, p.cost + 2);
    auto [u, l] = args(c, p, false);
    out.push_back(simple(p.name + "(" + u + ")", p.name + "(" + l + ")"));
  }

  void return_statement(Ctx& c, Block& out) {
    if (c.proc->kind == Proc::Void) {
      out.push_back(simple("return", "do return end"));
      return;
    }
    Ex e = any(c, rng_.range(0, 3), c.proc->ret, c.proc->ret_cap, false);
    out.push_back(simple("return " + e.u, "do return " + e.l + " end"));
  }

  /// Joins a one-statement block onto its header's line, when layout allows.
  bool one_line(const Block& body) {
    return f_.layout && body.size() == 1 && is_simple(body[0]) && body[0].u[0].text.find('\n') == std::string::npos &&
           body[0].u[0].text.find('#') == std::string::npos && rng_.chance(30);
  }

  /// A block's statements in a frame of their own; returns what they definitely assign.
  std::set<std::string> frame_after(Ctx& c, int n, bool& returned, Block& body) {
    c.frames.emplace_back();
    ++c.depth;
    returned = false;
    for (int i = 0; i < n && afford(c, 20); ++i)
      if (statement(c, body)) {
        returned = true;
        break;
      }
    --c.depth;
    std::set<std::string> s = std::move(c.frames.back());
    c.frames.pop_back();
    return s;
  }

  void if_statement(Ctx& c, Block& out) {
    Ex cond = boolean(c, rng_.range(1, 3));
    const int elifs = rng_.chance(30) ? rng_.range(1, 2) : 0;
    const bool has_else = rng_.chance(50);
    std::vector<std::set<std::string>> sets;
    bool r = false;
    Node n;
    n.compound = true;
    n.blocks.emplace_back();
    sets.push_back(frame_after(c, rng_.range(1, 3), r, n.blocks[0]));
    if (elifs == 0 && !has_else && one_line(n.blocks[0])) {
      n.u.push_back(Part{"if " + cond.u + " then \x04 end", 0, 0, true});
    } else {
      n.u.push_back(Part{"if " + cond.u + " then"});
      n.u.push_back(Part{"", 0, 2});
    }
    n.l.push_back(Part{"if " + cond.l + " then"});
    n.l.push_back(Part{"", 0, 2});
    for (int i = 0; i < elifs; ++i) {
      Ex ec = boolean(c, rng_.range(1, 2));
      n.blocks.emplace_back();
      const int b = static_cast<int>(n.blocks.size()) - 1;
      sets.push_back(frame_after(c, rng_.range(1, 3), r, n.blocks.back()));
      n.u.push_back(Part{"elif " + ec.u + " then"});
      n.u.push_back(Part{"", b, 2});
      n.l.push_back(Part{"elseif " + ec.l + " then"});
      n.l.push_back(Part{"", b, 2});
    }
    if (has_else) {
      n.blocks.emplace_back();
      const int b = static_cast<int>(n.blocks.size()) - 1;
      sets.push_back(frame_after(c, rng_.range(1, 3), r, n.blocks.back()));
      n.u.push_back(Part{"else"});
      n.u.push_back(Part{"", b, 2});
      n.l.push_back(Part{"else"});
      n.l.push_back(Part{"", b, 2});
      for (const auto& name : sets[0]) {   // assigned on every path: definite after the if
        bool all = true;
        for (const auto& set : sets)
          if (!set.count(name)) all = false;
        if (all) c.frames.back().insert(name);
      }
    }
    if (!(n.u[0].inline_block)) n.u.push_back(Part{"end"});
    n.l.push_back(Part{"end"});
    out.push_back(std::move(n));
  }

  std::string loop_name(Ctx& c, bool counter) {
    const std::string base = c.proc ? (counter ? "c" : "k") : (counter ? "w" : "i");
    for (int i = 1;; ++i) {
      const std::string n = base + std::to_string(i);
      if (c.fixed.count(n)) continue;
      if (i > 1 && rng_.chance(30)) continue;   // sometimes a fresh one
      return n;
    }
  }

  void register_loop_var(Ctx& c, const std::string& n) {
    if (c.proc && !c.declared.count(n)) c.locals[n] = Var{Ty::Num, 0, Role::Loop};
    else globals_[n] = Var{Ty::Num, 0, Role::Loop};
  }

  void for_statement(Ctx& c, Block& out) {
    std::string v;
    if (c.proc && !c.proc->recursive && rng_.chance(15)) {   // a global loop variable inside a procedure
      v = "j" + c.proc->name + "_" + std::to_string(++n_tmp_);
      c.declared.insert(v);
    } else {
      v = loop_name(c, false);
    }
    register_loop_var(c, v);
    const bool up = rng_.chance(60);
    static const std::vector<std::string> ups = {"1", "2", "0.5", "0.25", "1.5", "3", "0.1", "0.3"};
    static const std::vector<std::string> downs = {"-1", "-0.5", "-2", "-0.25", "-1.5", "-0.1"};
    Ex step;
    double min_step;
    bool default_step = false;
    if (rng_.chance(15) && rich(c)) {
      Ex x = num(c, 1);
      step.u = std::string(up ? "" : "-") + "(0.25 + min(abs(" + x.u + "), 2))";
      step.l = std::string(up ? "" : "-") + "(0.25 + math.min(math.abs(" + x.l + "), 2.0))";
      if (!up) step.l = "(" + step.l + ")";
      min_step = 0.25;
    } else {
      const std::string t = rng_.pick(up ? ups : downs);
      step = Ex{t, lua_num(t), t[0] == '-' ? kUnary : kPrimary, true, std::strtod(t.c_str(), nullptr), 0};
      if (t[0] == '-') step.l = "(" + step.l + ")";
      min_step = std::fabs(step.value);
      default_step = t == "1" && rng_.chance(50);
    }
    const int s = rng_.range(-3, 5);
    const int b = up ? s + rng_.range(-2, 6) : s - rng_.range(-2, 6);
    Ex start{std::to_string(s), lua_num(std::to_string(s)), s < 0 ? kUnary : kPrimary, true, double(s), 0};
    if (s < 0) start.l = "(" + start.l + ")";
    Ex bound{std::to_string(b), lua_num(std::to_string(b)), b < 0 ? kUnary : kPrimary, true, double(b), 0};
    if (b < 0) bound.l = "(" + bound.l + ")";
    if (rng_.chance(25) && rich(c)) {   // a computed start, clamped on the side that bounds the trips
      Ex x = num(c, 1);
      start = Ex{std::string(up ? "max(" : "min(") + x.u + ", " + start.u + ")",
                 std::string(up ? "math.max(" : "math.min(") + x.l + ", " + start.l + ")"};
    }
    // The loop variable already has its start when the limit is evaluated (ups evaluates
    // start, assigns it, then limit and step): a limit may read it.
    c.frames.back().insert(v);
    if (rng_.chance(30) && rich(c)) {
      Ex x = num(c, 1);
      bound = Ex{std::string(up ? "min(" : "max(") + x.u + ", " + bound.u + ")",
                 std::string(up ? "math.min(" : "math.max(") + x.l + ", " + bound.l + ")"};
    }
    const long trips = static_cast<long>(std::floor(std::abs(b - s) / min_step + 1e-9)) + 2;
    const int id = ++n_tmp_;
    const std::string L = "L" + std::to_string(id), S = "S" + std::to_string(id);
    Node n;
    n.compound = true;
    n.blocks.emplace_back();
    spend(c, trips);   // the loop's own test and step, once per trip: a step of the VM each
    c.fixed.insert(v);
    c.mult *= trips;
    ++c.loop_depth;
    bool r = false;
    frame_after(c, rng_.range(1, 4), r, n.blocks[0]);
    --c.loop_depth;
    c.mult /= trips;
    c.fixed.erase(v);
    assigned(c, v);
    std::string head = "for " + v + " = " + start.u + " to " + bound.u + (default_step ? "" : " step " + step.u) + " do";
    n.l = {Part{"do"},
           Part{"  " + v + " = " + start.l},
           Part{"  local " + L + " = " + bound.l},   // ups: start, then limit, then step
           Part{"  local " + S + " = " + step.l},
           Part{"  while FIN(" + v + ", " + L + ", " + S + ") do"},
           Part{"", 0, 4},
           Part{"    " + v + " = N(" + v + " + " + S + ")"},
           Part{"  end"},
           Part{"end"}};
    n.assigns = {v};
    if (one_line(n.blocks[0])) n.u = {Part{head + " \x04 end", 0, 0, true}};
    else n.u = {Part{head}, Part{"", 0, 2}, Part{"end"}};
    out.push_back(std::move(n));
  }

  void while_statement(Ctx& c, Block& out) {
    const std::string w = loop_name(c, true);
    if (c.proc) c.locals[w] = Var{Ty::Num, 0, Role::Counter};
    else globals_[w] = Var{Ty::Num, 0, Role::Counter};
    const int k = rng_.range(1, 5);
    const bool half = rng_.chance(25);
    const bool down = rng_.chance(35);
    const long trips = (half ? 2 * k : k) + 1;
    Node n;
    n.compound = true;
    n.assigns = {w};
    n.blocks.emplace_back();
    n.u.push_back(Part{down ? w + " = " + std::to_string(k) : w + " = 0"});
    n.l.push_back(Part{down ? w + " = " + lua_num(std::to_string(k)) : w + " = 0.0"});
    assigned(c, w);
    c.fixed.insert(w);
    spend(c, trips);   // the loop's own jump back, once per trip
    const std::string inc = half ? "0.5" : "1";
    Ex cond = down ? Ex{w + " > 0", "(" + w + " > 0.0)", kCmp}
                   : Ex{w + " < " + std::to_string(k), "(" + w + " < " + lua_num(std::to_string(k)) + ")", kCmp};
    // The condition runs once more than the body, and counts as inside the loop (no self calls).
    ++c.loop_depth;
    c.mult *= trips + 1;
    if (rng_.chance(60) && rich(c)) {
      Ex extra = boolean(c, rng_.range(0, 2));
      const Ex& a = rng_.chance(50) ? extra : cond;
      const Ex& b = &a == &extra ? cond : extra;
      cond = binary(a, "and", b, kAnd, "(" + a.l + " and " + b.l + ")");
    }
    c.mult /= trips + 1;
    c.mult *= trips;
    bool r = false;
    frame_after(c, rng_.range(1, 3), r, n.blocks[0]);
    --c.loop_depth;
    c.mult /= trips;
    c.fixed.erase(w);
    const std::string step_u = w + " = " + w + (down ? " - " : " + ") + inc;
    const std::string step_l = w + " = N(" + w + (down ? " - " : " + ") + lua_num(inc) + ")";
    n.u.insert(n.u.end(), {Part{"while " + cond.u + " do"}, Part{"", 0, 2}, Part{"  " + step_u}, Part{"end"}});
    n.l.insert(n.l.end(), {Part{"while " + cond.l + " do"}, Part{"", 0, 2}, Part{"  " + step_l}, Part{"end"}});
    out.push_back(std::move(n));
  }

  /// One statement; true when it was a return (the block ends there).
  bool statement(Ctx& c, Block& out) {
    const std::size_t before = out.size();
    const int k = rng_.below(100);
    bool ret = false;
    const bool nest = c.depth < 3 && rich(c);
    if (f_.lists && !lists_.empty() && rng_.chance(10)) list_statement(c, out);
    else if (k < 28) assign(c, out);
    else if (k < 50) print(c, out);
    else if (k < 60 && nest) if_statement(c, out);
    else if (k < 70 && nest && f_.loops) for_statement(c, out);
    else if (k < 75 && nest && f_.loops) while_statement(c, out);
    else if (k < 86 && f_.procedures && f_.statement_calls) call_statement(c, out);
    else if (k < 89 && f_.strings) accumulate(c, out);
    else if (k < 95 && c.proc && c.depth > 1) {
      return_statement(c, out);
      ret = true;
    } else assign(c, out);
    spend(c, 2);
    if (f_.layout && out.size() == before + 1 && is_simple(out.back()) &&
        out.back().u[0].text.find('\n') == std::string::npos && rng_.chance(5)) {
      const std::string note = comment();
      out.back().u[0].text += "   # " + note;
      out.back().l[0].text += "   -- " + note;
    }
    return ret;
  }

  // ---- procedures and the program -----------------------------------------------------
  void procedure(int index) {
    Proc p;
    p.name = "p" + std::to_string(index);
    const int k = rng_.below(100);
    p.recursive = f_.recursion && k < 20;
    if (p.recursive) p.kind = rng_.chance(75) ? Proc::Value : Proc::Void;
    else if (k < 60) p.kind = Proc::Value;
    else if (k < 64 && f_.errors) p.kind = Proc::MaybeVoid;
    else p.kind = f_.statement_calls ? Proc::Void : Proc::Value;
    p.ret = p.recursive ? (rng_.chance(70) ? Ty::Num : Ty::Bool) : random_type();
    p.ret_cap = rng_.range(10, 120);
    Ctx c;
    c.proc = &p;
    c.budget = p.recursive ? 100 : 2500;
    c.frames.emplace_back();
    const int np = p.recursive ? rng_.range(1, 3) : rng_.range(0, 3);
    for (int i = 0; i < np; ++i) {
      const std::string n = "a" + std::to_string(i + 1);
      Var v{p.recursive && i == 0 ? Ty::Num : random_type(), rng_.range(10, 40), Role::Plain};
      p.params.push_back(n);
      p.param_vars.push_back(v);
      c.locals[n] = v;
      c.frames.back().insert(n);
    }
    if (p.recursive) c.depth_param = "a1";
    if (rng_.chance(30)) {   // declare some globals up front
      for (const auto& [n, v] : globals_)
        if ((v.role == Role::Plain || v.role == Role::Acc) && rng_.chance(40)) c.declared.insert(n);
    }
    Node def;
    def.blocks.emplace_back();
    Block& body = def.blocks[0];
    c.depth = 1;
    if (p.recursive) {
      c.in_base = true;
      Node base;
      if (p.kind == Proc::Void) base = simple("return", "do return end");
      else {
        Ex e = any(c, 1, p.ret, p.ret_cap, false);
        base = simple("return " + e.u, "do return " + e.l + " end");
      }
      c.in_base = false;
      Node test;
      test.blocks.push_back({base});
      if (f_.layout && rng_.chance(50)) test.u.push_back(Part{"if " + c.depth_param + " <= 0 then \x04 end", 0, 0, true});
      else test.u = {Part{"if " + c.depth_param + " <= 0 then"}, Part{"", 0, 2}, Part{"end"}};
      test.l = {Part{"if " + c.depth_param + " <= 0.0 then"}, Part{"", 0, 2}, Part{"end"}};
      body.push_back(std::move(test));
    }
    const int n = rng_.range(1, p.recursive ? 2 : 6);
    bool returned = false;
    for (int i = 0; i < n && afford(c, 20); ++i)
      if (statement(c, body)) {
        returned = true;
        break;
      }
    if (!returned) {
      if (p.kind == Proc::Value) {
        Ex e;
        if (p.recursive && c.self_calls == 0) {
          Ex self = self_call(c);
          Ex other = any(c, 1, p.ret, p.ret_cap, false);
          if (p.ret == Ty::Num) e = binary(self, "+", other, kTerm, "N(" + self.l + " + " + other.l + ")");
          else e = binary(self, "or", other, kOr, "(" + self.l + " or " + other.l + ")");
        } else {
          e = any(c, rng_.range(0, 3), p.ret, p.ret_cap, false);
        }
        body.push_back(simple("return " + e.u, "do return " + e.l + " end"));
      } else if (p.recursive && c.self_calls == 0) {
        call_statement(c, body);
      } else if (p.kind == Proc::Void && rng_.chance(20)) {
        body.push_back(simple("return", "do return end"));
      }
    }
    p.cost = (c.cost + 4) * (p.recursive ? 63 : 1);

    // Reads of undeclared globals stay marked (\x02NAME\x03) until rendering, which knows
    // whether the body still assigns NAME (then it is a local for the whole call).
    auto d = std::make_shared<Def>();
    d->name = p.name;
    d->params = p.params;
    d->declared = c.declared;
    d->one_line = c.declared.empty() && one_line(body);
    def.def = d;
    p.def = std::move(def);
    procs_.push_back(std::move(p));
  }
};

Tree Gen::run() {
  Ctx top;
  top.budget = 30000;
  top.frames.emplace_back();
  Block chunks;   // top-level statements

  // Prologue: globals every procedure may read.
  const int ng = rng_.range(2, 4);
  for (int i = 0; i < ng; ++i) {
    const std::string n = std::string("g") + std::to_string(++n_globals_);   // (not "g" + ...: GCC 12 bug 105329)
    Var v{random_type(), rng_.range(20, 80), Role::Plain};
    globals_[n] = v;
    Ex e;
    if (v.ty == Ty::Num) e = num_lit();
    else if (v.ty == Ty::Str) e = str_lit(12);
    else e = rng_.chance(50) ? Ex{"true", "true"} : Ex{"false", "false"};
    chunks.push_back(simple(n + " = " + e.u, n + " = " + e.l));
    chunks.back().assigns = {n};
    chunks.back().prologue = true;
    prologue_.insert(n);
    top.frames.back().insert(n);
  }
  if (f_.strings && rng_.chance(60)) {
    const std::string n = std::string("acc") + std::to_string(++n_accs_);
    globals_[n] = Var{Ty::Str, 0, Role::Acc};
    Ex e = str_lit(4);
    chunks.push_back(simple(n + " = " + e.u, n + " = " + e.l));
    chunks.back().assigns = {n};
    chunks.back().prologue = true;
    prologue_.insert(n);
    top.frames.back().insert(n);
  }

  if (f_.lists && rng_.chance(60)) {
    const int nl = rng_.range(1, 2);
    for (int i = 1; i <= nl; ++i) {
      const std::string n = std::string("ls") + std::to_string(i);   // (the for loops use L1, L2, ... in Lua)
      const int items = rng_.range(1, 5);
      std::string u = n + " = [", l = n + " = {";
      for (int j = 0; j < items; ++j) {
        Ex x = num_lit();
        u += (j ? ", " : "") + x.u;
        l += (j ? ", " : "") + x.l;
      }
      lists_[n].max_len = items;
      chunks.push_back(simple(u + "]", l + "}"));
      chunks.back().assigns = {n};
      chunks.back().prologue = true;
      prologue_.insert(n);
    }
  }

  // Procedures: each may call those before it.
  const int np = f_.procedures ? rng_.range(0, 5) : 0;
  for (int i = 1; i <= np; ++i) procedure(i);

  // The main program.
  const int n = rng_.range(6, 18);
  for (int i = 0; i < n && afford(top, 20); ++i) statement(top, chunks);

  // ups: the definitions anywhere between top-level statements (a call may come before the
  // definition). Lua hoists them (render): they do nothing when run.
  std::vector<std::vector<int>> defs_at(chunks.size() + 1);
  for (int i = 0; i < np; ++i) defs_at[static_cast<std::size_t>(rng_.below(static_cast<int>(chunks.size()) + 1))].push_back(i);
  Tree t;
  for (std::size_t i = 0; i <= chunks.size(); ++i) {
    for (int d : defs_at[i]) t.top.push_back(std::move(procs_[static_cast<std::size_t>(d)].def));
    if (i < chunks.size()) t.top.push_back(std::move(chunks[i]));
  }
  return t;
}

// ---- rendering ----------------------------------------------------------------------------

struct RenderCtx {
  bool lua = false;
  const std::set<std::string>* prologue = nullptr;   // globals a prologue line still assigns
  const std::set<std::string>* locals = nullptr;     // the procedure being rendered: its locals
};

void render_block(const Block& b, int indent, const RenderCtx& rc, std::vector<std::string>& out);

void collect_assigns(const Block& b, std::set<std::string>& out) {
  for (const auto& n : b) {
    if (n.def) continue;
    out.insert(n.assigns.begin(), n.assigns.end());
    for (const auto& c : n.blocks) collect_assigns(c, out);
  }
}

/// A Lua line: a marked read of an undeclared global is the local of that name when the
/// procedure assigns it (U: it may have no value yet), else the global (U unless a prologue
/// line gives it a value before anything runs).
std::string resolve(std::string t, const RenderCtx& rc) {
  std::size_t at;
  while ((at = t.find('\x02')) != std::string::npos) {
    const std::size_t end = t.find('\x03', at);
    const std::string name = t.substr(at + 1, end - at - 1);
    const bool plain = !(rc.locals && rc.locals->count(name)) && rc.prologue->count(name);
    t.replace(at, end - at + 1, plain ? name : "U(" + name + ")");
  }
  return t;
}

void render_def(const Node& n, int indent, const RenderCtx& outer, std::vector<std::string>& out) {
  const Def& d = *n.def;
  const Block& body = n.blocks[0];
  std::string ps;
  for (std::size_t i = 0; i < d.params.size(); ++i) ps += (i ? ", " : "") + d.params[i];
  std::string decl;
  for (const auto& g : d.declared) decl += (decl.empty() ? "" : ", ") + g;
  std::set<std::string> locals;   // ups: names the procedure assigns, unless declared global
  collect_assigns(body, locals);
  for (const auto& x : d.params) locals.erase(x);
  for (const auto& g : d.declared) locals.erase(g);
  RenderCtx rc = outer;
  rc.locals = &locals;
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  std::vector<std::string> lines;
  render_block(body, indent + 2, rc, lines);
  if (!rc.lua) {
    if (d.one_line && lines.size() <= 1) {
      out.push_back(pad + "def " + d.name + "(" + ps + ") " + (lines.empty() ? "" : lines[0].substr(2 + indent)) + " end");
      return;
    }
    out.push_back(pad + "def " + d.name + "(" + ps + ")");
    if (!decl.empty()) out.push_back(pad + "  global " + decl);
  } else {
    out.push_back(pad + "function " + d.name + "(" + ps + ")");
    if (!decl.empty()) out.push_back(pad + "  -- global " + decl);
    std::string ls;
    for (const auto& x : locals) ls += (ls.empty() ? "" : ", ") + x;
    if (!ls.empty()) out.push_back(pad + "  local " + ls);
  }
  out.insert(out.end(), lines.begin(), lines.end());
  out.push_back(pad + "end");
}

void render_node(const Node& n, int indent, const RenderCtx& rc, std::vector<std::string>& out) {
  if (n.def) return render_def(n, indent, rc, out);
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  for (const Part& p : rc.lua ? n.l : n.u) {
    if (p.block < 0) {
      out.push_back(pad + (rc.lua ? resolve(p.text, rc) : p.text));
    } else if (p.inline_block) {
      std::vector<std::string> inner;
      render_block(n.blocks[static_cast<std::size_t>(p.block)], 0, rc, inner);
      std::string joined;
      for (const auto& line : inner) joined += (joined.empty() ? "" : " ") + line;
      std::string text = p.text;
      text.replace(text.find('\x04'), 1, joined);
      out.push_back(pad + text);
    } else {
      render_block(n.blocks[static_cast<std::size_t>(p.block)], indent + p.indent, rc, out);
    }
  }
}

void render_block(const Block& b, int indent, const RenderCtx& rc, std::vector<std::string>& out) {
  for (const auto& n : b) render_node(n, indent, rc, out);
}

Case render(const Tree& t, std::uint64_t seed) {
  Case c;
  c.seed = seed;
  std::set<std::string> prologue;
  for (const auto& n : t.top)
    if (n.prologue) prologue.insert(n.assigns.begin(), n.assigns.end());
  RenderCtx rc;
  rc.prologue = &prologue;
  std::vector<std::string> u, l;
  render_block(t.top, 0, rc, u);
  for (const auto& line : u) c.ups += line + "\n";
  rc.lua = true;
  l.push_back("RUN(function()");
  for (const auto& n : t.top)
    if (n.def) render_node(n, 0, rc, l);
  for (const auto& n : t.top)
    if (!n.def) render_node(n, 0, rc, l);
  l.push_back("end)");
  for (const auto& line : l) c.lua += line + "\n";
  return c;
}

std::size_t count_nodes(const Block& b) {
  std::size_t k = 0;
  for (const auto& n : b) {
    ++k;
    for (const auto& c : n.blocks) k += count_nodes(c);
  }
  return k;
}

// ---- reduction ----------------------------------------------------------------------------

/// One edit of the tree: at the node reached by `path` (block, node index pairs from the
/// top), remove it (unwrap < 0) or replace it by the statements of its block `unwrap`.
struct Edit {
  std::vector<std::pair<int, int>> path;
  int unwrap = -1;
};

void list_edits(const Block& b, std::vector<std::pair<int, int>>& path, int block, std::vector<Edit>& out) {
  for (int i = 0; i < static_cast<int>(b.size()); ++i) {
    path.emplace_back(block, i);
    const Node& n = b[static_cast<std::size_t>(i)];
    out.push_back(Edit{path, -1});
    if (n.compound)
      for (int k = 0; k < static_cast<int>(n.blocks.size()); ++k) out.push_back(Edit{path, k});
    for (int k = 0; k < static_cast<int>(n.blocks.size()); ++k) list_edits(n.blocks[static_cast<std::size_t>(k)], path, k, out);
    path.pop_back();
  }
}

Tree apply(const Tree& t, const Edit& e) {
  Tree r = t;
  Block* b = &r.top;
  for (std::size_t i = 0; i + 1 < e.path.size(); ++i)
    b = &(*b)[static_cast<std::size_t>(e.path[i].second)].blocks[static_cast<std::size_t>(e.path[i + 1].first)];
  const auto at = b->begin() + e.path.back().second;
  if (e.unwrap < 0) {
    b->erase(at);
  } else {
    Block inner = at->blocks[static_cast<std::size_t>(e.unwrap)];
    const auto pos = b->erase(at);
    b->insert(pos, inner.begin(), inner.end());
  }
  return r;
}

}  // namespace

Case generate(std::uint64_t seed, const Features& features) { return render(Gen(seed, features).run(), seed); }

Reduction reduce(std::uint64_t seed, const Features& features, const StillFails& still_fails) {
  Tree t = Gen(seed, features).run();
  Reduction r;
  r.statements_before = count_nodes(t.top);
  std::size_t from = 0;   // where the last successful edit was: likely more there
  for (;;) {
    std::vector<std::pair<int, int>> path;
    std::vector<Edit> edits;
    list_edits(t.top, path, 0, edits);
    bool changed = false;
    constexpr std::size_t kBatch = 48;
    for (std::size_t done = 0; done < edits.size() && !changed; done += kBatch) {
      std::vector<Tree> trees;
      std::vector<Case> cases;
      for (std::size_t k = done; k < std::min(edits.size(), done + kBatch); ++k) {
        trees.push_back(apply(t, edits[(from + k) % edits.size()]));
        cases.push_back(render(trees.back(), seed));
      }
      ++r.rounds;
      const std::vector<bool> ok = still_fails(cases);
      for (std::size_t k = 0; k < ok.size(); ++k)
        if (ok[k]) {
          t = std::move(trees[k]);
          from = (from + done + k) % edits.size();
          changed = true;
          break;
        }
    }
    if (!changed) break;
  }
  r.reduced = render(t, seed);
  r.statements_after = count_nodes(t.top);
  return r;
}

std::vector<std::string> feature_names() {
  return {"procedures", "statement_calls", "recursion", "loops", "strings", "scoping", "unset_reads", "errors", "layout",
          "arith", "lists", "formatting"};
}

bool disable_feature(Features& f, const std::string& name) {
  bool* const flags[] = {&f.procedures, &f.statement_calls, &f.recursion, &f.loops, &f.strings,
                         &f.scoping, &f.unset_reads, &f.errors, &f.layout, &f.arith, &f.lists, &f.formatting};
  const auto names = feature_names();
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) {
      *flags[i] = false;
      return true;
    }
  return false;
}


}  // namespace ups::oracle

// The stack VM: one dispatch loop (computed goto), values on a fixed stack, procedures in
// frames whose locals are stack slots. It talks to the arm only through the Machine.
#include <algorithm>
#include <cmath>
#include <limits>
#include <deque>
#include <sstream>
#include <unordered_map>

#include "internal.hpp"

namespace ups::lang {

namespace {

constexpr int kMaxFrames = 2000;
constexpr std::size_t kStackSlots = 1u << 18;

struct Link {
  std::shared_ptr<const Unit> unit;
  std::vector<std::uint32_t> gmap, pmap;   // program's global / procedure index -> VM slot
};

struct Proc {
  std::shared_ptr<const Function> fn;
  const Link* link = nullptr;
};

struct Frame {
  const Function* fn;
  const std::uint8_t* ip;
  Value* base;
  const Link* link;
};

// The stack invariant: every slot at or above sp holds no heap object (strings and
// positions are released when popped), so a push is a raw copy with no release check.
inline void push_copy(Value*& sp, const Value& v) {
  sp->tag = v.tag;
  sp->bits = v.bits;
  if (v.heap()) ++v.o->rc;
  ++sp;
}
inline void drop(Value* v) {
  if (v->heap()) v->release();
  v->tag = Tag::Undef;
}
inline void drop_range(Value* from, Value* to) {
  for (; from < to; ++from) drop(from);
}

bool values_equal(const Value& a, const Value& b) {
  if (a.tag != b.tag) return false;
  switch (a.tag) {
    case Tag::Num: return a.n == b.n;
    case Tag::Bool: return a.b == b.b;
    case Tag::Str: return a.as_str() == b.as_str();
    case Tag::Pos: {
      const auto &p = a.as_pos(), &q = b.as_pos();
      if (p.space != q.space) return false;
      if (p.space == kin::Space::Cartesian) return p.pose.matrix() == q.pose.matrix();
      return p.values.size() == q.values.size() && p.values == q.values;
    }
    default: return true;
  }
}

std::string what_of(const Value& a, const Value& b) { return describe(a) + " and " + describe(b); }

}  // namespace

struct Vm::Impl {
  Impl(const kin::Robot& r, Machine& m, std::ostream& o)
      : robot(r), machine(m), out(o), modal(plan::Modal::defaults(r.info())),
        stack(new Value[kStackSlots]) {}

  const kin::Robot& robot;
  Machine& machine;
  std::ostream& out;
  plan::Modal modal;

  std::vector<Value> globals;
  std::vector<std::string> global_names;
  std::unordered_map<std::string, std::uint32_t> global_ids;
  std::vector<Proc> procs;
  std::vector<std::string> proc_names;
  std::unordered_map<std::string, std::uint32_t> proc_ids;
  std::deque<Link> links;

  std::unique_ptr<Value[]> stack;
  Frame frames[kMaxFrames];
  int frame_count = 0;

  // Step budget and interrupt (VmLimits): `countdown` falls by one per backward jump or call;
  // at zero, step_check() accounts the chunk, polls the interrupt and the budget, reloads.
  VmLimits limits;
  long countdown = 0, chunk = 0, steps_done = 0;
  void reset_steps() {
    steps_done = 0;
    chunk = 0;
    reload_steps();
  }
  void reload_steps() {
    constexpr long kPoll = 256;   // interrupt latency: at most this many steps
    long c = limits.interrupt ? kPoll : std::numeric_limits<long>::max();
    if (limits.max_steps > 0) c = std::min(c, std::max(1L, limits.max_steps - steps_done));
    chunk = countdown = c;
  }
  void step_check();

  const Link& link(const Program& p);
  void run(const Program& p);
  void execute(const Function& main, const Link& link);

  // ---- errors ---------------------------------------------------------------------
  SourceLoc loc_of(const Frame& f, const std::uint8_t* ip) const {
    SourceLoc loc;
    const std::size_t pc = static_cast<std::size_t>(ip - f.fn->code.data());
    const LineEntry* e = f.fn->find_line(pc > 0 ? pc - 1 : 0);
    if (e) {
      loc.file = f.fn->unit->file_names[e->file];
      loc.line = e->line;
      loc.column = e->col;
    }
    return loc;
  }
  std::string text_of(const Function& fn, const SourceLoc& loc) const {
    const auto& names = fn.unit->file_names;
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == loc.file || (loc.file && *names[i] == *loc.file))
        return source_line(*fn.unit->file_texts[i], loc.line, fn.unit->first_lines[i]);
    return {};
  }
  [[noreturn]] void fail_at(const SourceLoc& loc, const std::string& msg) { throw RuntimeError(diagnostic(loc, msg)); }
  /// The diagnostic of an error (or interruption) at `loc`, with the call stack; the frames
  /// are unwound.
  Diagnostic diagnostic(const SourceLoc& loc, const std::string& msg) {
    Diagnostic d;
    d.file = loc.file_name();
    d.line = loc.line;
    d.column = loc.column;
    d.message = msg;
    if (frame_count > 0) {
      d.source_line = text_of(*frames[frame_count - 1].fn, loc);
    }
    const int shown = 20;
    for (int i = frame_count - 1; i >= 1; --i) {
      if (frame_count - 1 - i == shown) {
        d.call_stack.push_back("... " + std::to_string(i) + " more calls");
        break;
      }
      const SourceLoc call = loc_of(frames[i - 1], frames[i - 1].ip);
      d.call_stack.push_back("in " + frames[i].fn->name + " called at " + call.file_name() + ":" + std::to_string(call.line));
    }
    frame_count = 0;
    return d;
  }
  [[noreturn]] void fail(const std::string& msg) {
    const Frame& f = frames[frame_count - 1];
    fail_at(loc_of(f, f.ip), msg);
  }
  SourceLoc here_loc() const {
    const Frame& f = frames[frame_count - 1];
    return loc_of(f, f.ip);
  }

  // ---- helpers --------------------------------------------------------------------
  double number(const Value& v, const char* what) {
    if (v.tag != Tag::Num) fail(std::string(what) + " must be a number, found " + describe(v));
    return v.n;
  }
  int whole(const Value& v, const char* what, int lo, int hi, const char* range_hint) {
    const double x = number(v, what);
    if (x != std::floor(x) || x < lo || x > hi)
      fail(std::string(what) + " " + format_number(x) + " is out of range: " + range_hint);
    return static_cast<int>(x);
  }
  const kin::Position& position(const Value& v, const char* what) {
    if (v.tag != Tag::Pos) fail(std::string(what) + " needs a position (actuator, joint or trans), found " + describe(v));
    return v.as_pos();
  }
  kin::InverseOptions inverse_options() const {
    kin::InverseOptions o;
    o.loading = modal.loading;
    return o;
  }
  [[noreturn]] void conversion_failed(const kin::Position& p, const char* to, const kin::KinResult& r) {
    std::string msg = "cannot convert " + format_position(robot, p) + " to " + to + ": " + std::string(kin::status_name(r.status));
    if (!r.detail.empty()) msg += " (" + std::string(r.detail) + ")";
    if (r.axis >= 0) msg += ", axis " + std::to_string(r.axis + 1);
    fail(msg);
  }
  // actuator(P), joint(P), trans(P): through the robot's maps, never by hand.
  kin::Position convert(const Value& v, kin::Space to) {
    static const char* const kWhat[] = {"actuator(P)", "joint(P)", "trans(P)"};
    const kin::Position& p = position(v, kWhat[static_cast<int>(to)]);
    if (p.space == to) return p;
    kin::KinResult r;
    kin::Position out;
    out.space = to;
    if (to == kin::Space::Cartesian) {
      r = robot.to_pose(p, out.pose);
    } else {
      const kin::Vec from = conversion_seed();
      out.values.resize(to == kin::Space::Actuator ? robot.num_actuators() : robot.num_joints());
      r = to == kin::Space::Actuator ? robot.to_actuator(p, from, inverse_options(), out.values)
                                     : robot.to_joint(p, from, inverse_options(), out.values);
    }
    if (!r) conversion_failed(p, std::string(kin::space_name(to)).c_str(), r);
    return out;
  }
  // Where the queued motion ends: conversions between spaces choose their branch from it.
  kin::Vec conversion_seed() {
    const SourceLoc loc = here_loc();
    return machine_call([&] { return machine.commanded(loc); });
  }
  template <class F>
  auto machine_call(F&& f) -> decltype(f()) {
    try {
      return f();
    } catch (const RuntimeError&) {
      throw;
    } catch (const Interrupted&) {   // the arm was stopped: the program ends, not in error
      frame_count = 0;
      throw;
    } catch (const plan::PlanError& e) {
      SourceLoc loc = e.loc.line > 0 ? e.loc : here_loc();
      fail_at(loc, e.what());
    } catch (const std::exception& e) {
      fail(e.what());
    }
  }
};

const LineEntry* Function::find_line(std::size_t pc) const {
  if (lines.empty()) return nullptr;
  std::size_t lo = 0, hi = lines.size();
  while (hi - lo > 1) {
    const std::size_t mid = (lo + hi) / 2;
    if (lines[mid].pc <= pc) lo = mid;
    else hi = mid;
  }
  return &lines[lo];
}

const Link& Vm::Impl::link(const Program& p) {
  Link& l = links.emplace_back();
  l.unit = p.unit;
  l.gmap.reserve(p.unit->globals.size());
  for (const auto& name : p.unit->globals) {
    auto [it, fresh] = global_ids.emplace(name, static_cast<std::uint32_t>(globals.size()));
    if (fresh) {
      globals.emplace_back();
      global_names.push_back(name);
    }
    l.gmap.push_back(it->second);
  }
  for (const auto& name : p.unit->procs) {
    auto [it, fresh] = proc_ids.emplace(name, static_cast<std::uint32_t>(procs.size()));
    if (fresh) {
      procs.emplace_back();
      proc_names.push_back(name);
    }
    l.pmap.push_back(it->second);
  }
  for (std::size_t i = 0; i < p.procs.size(); ++i)
    if (p.procs[i]) procs[l.pmap[i]] = Proc{p.procs[i], &l};
  return l;
}

void Vm::Impl::step_check() {
  steps_done += chunk;
  if (limits.interrupt && limits.interrupt->load(std::memory_order_relaxed)) {
    const Frame& f = frames[frame_count - 1];
    throw Interrupted(diagnostic(loc_of(f, f.ip), "interrupted"));
  }
  if (limits.max_steps > 0 && steps_done >= limits.max_steps)
    fail("the program ran " + std::to_string(steps_done) +
         " steps (loop iterations and procedure calls) without ending, the most this run allows: an endless loop?");
  reload_steps();
}

void Vm::Impl::run(const Program& p) {
  reset_steps();
  const Link& l = link(p);
  try {
    execute(*p.main, l);
  } catch (...) {
    frame_count = 0;
    for (std::size_t i = 0; i < kStackSlots; ++i) stack[i] = Value();
    throw;
  }
}

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#endif

void Vm::Impl::execute(const Function& main, const Link& entry) {
  static void* const kLabels[] = {
#define OP(name, operands, doc) &&L_##name,
#include "opcodes.def"
#undef OP
  };

  Value* const stack_end = stack.get() + kStackSlots;
  frame_count = 1;
  Frame* frame = &frames[0];
  frame->fn = &main;
  frame->ip = main.code.data();
  frame->base = stack.get();
  frame->link = &entry;
  Value* sp = stack.get() + main.num_locals;
  if (sp + main.max_stack + 1 > stack_end) fail("program needs too much stack");

  const std::uint8_t* ip = frame->ip;
  Value* base = frame->base;
  const Value* k = main.constants.data();
  const std::uint32_t* gmap = entry.gmap.data();
  Value* G = globals.data();

#define READ8() (*ip++)
#define READ16() (ip += 2, static_cast<unsigned>(ip[-2] | (ip[-1] << 8)))
#define DISPATCH() goto* kLabels[*ip++]
#define SAVE() (frame->ip = ip)
// A backward jump or a call: the step budget and the interrupt (VmLimits).
#define STEP()                         \
  do {                                 \
    if (--countdown <= 0) [[unlikely]] { \
      SAVE();                          \
      step_check();                    \
    }                                  \
  } while (0)
#define FAIL(msg) \
  do {            \
    SAVE();       \
    fail(msg);    \
  } while (0)

  DISPATCH();

L_CONST : {
  const unsigned i = READ16();
  push_copy(sp, k[i]);
  DISPATCH();
}
L_TRUE:
  (sp++)->set_bool(true);
  DISPATCH();
L_FALSE:
  (sp++)->set_bool(false);
  DISPATCH();
L_POP:
  drop(--sp);
  DISPATCH();
L_POPN : {
  const int n = READ8();
  drop_range(sp - n, sp);
  sp -= n;
  DISPATCH();
}
L_GET_LOCAL : {
  const Value& v = base[READ16()];
  if (v.tag == Tag::Num) [[likely]] {   // one test for the common case
    sp->tag = Tag::Num;
    sp->bits = v.bits;
    ++sp;
    DISPATCH();
  }
  if (v.tag == Tag::Undef) [[unlikely]]
    FAIL("variable '" + frame->fn->local_names[static_cast<std::size_t>(&v - base)] + "' is used before it has a value");
  push_copy(sp, v);
  DISPATCH();
}
L_SET_LOCAL : {
  Value& v = base[READ16()];
  --sp;
  if (v.heap()) [[unlikely]]
    v.release();
  v.tag = sp->tag;   // the popped slot's reference moves into the variable
  v.bits = sp->bits;
  sp->tag = Tag::Undef;
  DISPATCH();
}
L_GET_GLOBAL : {
  const std::uint32_t g = gmap[READ16()];
  const Value& v = G[g];
  if (v.tag == Tag::Num) [[likely]] {
    sp->tag = Tag::Num;
    sp->bits = v.bits;
    ++sp;
    DISPATCH();
  }
  if (v.tag == Tag::Undef) [[unlikely]]
    FAIL("variable '" + global_names[g] + "' is used before it has a value");
  push_copy(sp, v);
  DISPATCH();
}
L_SET_GLOBAL : {
  Value& v = G[gmap[READ16()]];
  --sp;
  if (v.heap()) [[unlikely]]
    v.release();
  v.tag = sp->tag;
  v.bits = sp->bits;
  sp->tag = Tag::Undef;
  DISPATCH();
}

#define ARITH(label, op, word)                                                     \
  label : {                                                                        \
    Value& a = sp[-2];                                                             \
    const Value& b = sp[-1];                                                       \
    if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {                       \
      a.n = a.n op b.n;                                                            \
      --sp;                                                                        \
      DISPATCH();                                                                  \
    }                                                                              \
    FAIL("operands of '" word "' must be numbers, found " + what_of(a, b));        \
  }
L_ADD : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    a.n = a.n + b.n;
    --sp;
    DISPATCH();
  }
  if (a.tag == Tag::Str && b.tag == Tag::Str) {
    a = Value::str(a.as_str() + b.as_str());
    drop(--sp);
    DISPATCH();
  }
  FAIL("operands of '+' must be two numbers or two strings, found " + what_of(a, b));
}
  ARITH(L_SUB, -, "-")
  ARITH(L_MUL, *, "*")
L_DIV : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    if (b.n == 0) FAIL("division by zero");
    a.n = a.n / b.n;
    --sp;
    DISPATCH();
  }
  FAIL("operands of '/' must be numbers, found " + what_of(a, b));
}
L_NEG : {
  Value& a = sp[-1];
  if (a.tag != Tag::Num) FAIL("operand of unary '-' must be a number, found " + describe(a));
  a.n = -a.n;
  DISPATCH();
}
L_EQ : {
  const bool r = values_equal(sp[-2], sp[-1]);
  sp[-2].set_bool(r);
  drop(--sp);
  DISPATCH();
}
L_NE : {
  const bool r = !values_equal(sp[-2], sp[-1]);
  sp[-2].set_bool(r);
  drop(--sp);
  DISPATCH();
}
#define ARITH_K(label, op, word)                                                        \
  label : {                                                                             \
    Value& a = sp[-1];                                                                  \
    const double kv = k[READ16()].n;                                                    \
    if (a.tag == Tag::Num) [[likely]] {                                                 \
      a.n = a.n op kv;                                                                  \
      DISPATCH();                                                                       \
    }                                                                                   \
    FAIL("operands of '" word "' must be numbers, found " + describe(a) + " and a number"); \
  }
  ARITH_K(L_ADD_K, +, "+")
  ARITH_K(L_SUB_K, -, "-")
  ARITH_K(L_MUL_K, *, "*")
  ARITH_K(L_DIV_K, /, "/")
#define COMPARE_K(label, op, word)                                                      \
  label : {                                                                             \
    Value& a = sp[-1];                                                                  \
    const double kv = k[READ16()].n;                                                    \
    if (a.tag == Tag::Num) [[likely]] {                                                 \
      const bool r = a.n op kv;                                                         \
      a.tag = Tag::Bool;                                                                \
      a.bits = 0;                                                                       \
      a.b = r;                                                                          \
      DISPATCH();                                                                       \
    }                                                                                   \
    FAIL("operands of '" word "' must be numbers, found " + describe(a) + " and a number"); \
  }
  COMPARE_K(L_LT_K, <, "<")
  COMPARE_K(L_LE_K, <=, "<=")
  COMPARE_K(L_GT_K, >, ">")
  COMPARE_K(L_GE_K, >=, ">=")
#define COMPARE(label, op, word)                                               \
  label : {                                                                    \
    Value& a = sp[-2];                                                         \
    const Value& b = sp[-1];                                                   \
    if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {                   \
      const bool r = a.n op b.n;                                               \
      a.tag = Tag::Bool;                                                       \
      a.bits = 0;                                                              \
      a.b = r;                                                                 \
      --sp;                                                                    \
      DISPATCH();                                                              \
    }                                                                          \
    FAIL("operands of '" word "' must be numbers, found " + what_of(a, b));    \
  }
  COMPARE(L_LT, <, "<")
  COMPARE(L_LE, <=, "<=")
  COMPARE(L_GT, >, ">")
  COMPARE(L_GE, >=, ">=")
L_NOT : {
  Value& a = sp[-1];
  if (a.tag != Tag::Bool) FAIL("operand of 'not' must be true or false, found " + describe(a));
  a.b = !a.b;
  DISPATCH();
}
L_TEST_BOOL:
  if (sp[-1].tag != Tag::Bool) FAIL("operands of 'and' / 'or' must be true or false, found " + describe(sp[-1]));
  DISPATCH();
L_JUMP : {
  const unsigned off = READ16();
  ip += off;
  DISPATCH();
}
L_JUMP_IF_FALSE : {
  const unsigned off = READ16();
  --sp;
  if (sp->tag != Tag::Bool) [[unlikely]]
    FAIL("a condition must be true or false, found " + describe(*sp));
  if (!sp->b) ip += off;
  DISPATCH();
}
L_AND : {
  const unsigned off = READ16();
  if (sp[-1].tag != Tag::Bool) FAIL("operands of 'and' must be true or false, found " + describe(sp[-1]));
  if (!sp[-1].b) ip += off;
  else --sp;
  DISPATCH();
}
L_OR : {
  const unsigned off = READ16();
  if (sp[-1].tag != Tag::Bool) FAIL("operands of 'or' must be true or false, found " + describe(sp[-1]));
  if (sp[-1].b) ip += off;
  else --sp;
  DISPATCH();
}
L_LOOP : {
  const unsigned off = READ16();
  STEP();   // before the jump: an error names the loop's line
  ip -= off;
  DISPATCH();
}
L_FOR_PREP:
  if (sp[-2].tag != Tag::Num) FAIL("the limit of 'for' must be a number, found " + describe(sp[-2]));
  if (sp[-1].tag != Tag::Num) FAIL("the step of 'for' must be a number, found " + describe(sp[-1]));
  if (sp[-1].n == 0) FAIL("the step of 'for' must not be 0");
  DISPATCH();

#define FOR_IN(v) (sp[-1].n > 0 ? (v) <= sp[-2].n : (v) >= sp[-2].n)
L_FOR_TEST_L : {
  Value& v = base[READ16()];
  const unsigned off = READ16();
  if (v.tag != Tag::Num) FAIL("the loop variable must be a number, found " + describe(v));
  if (!FOR_IN(v.n)) ip += off;
  DISPATCH();
}
L_FOR_TEST_G : {
  Value& v = G[gmap[READ16()]];
  const unsigned off = READ16();
  if (v.tag != Tag::Num) FAIL("the loop variable must be a number, found " + describe(v));
  if (!FOR_IN(v.n)) ip += off;
  DISPATCH();
}
L_FOR_NEXT_L : {
  Value& v = base[READ16()];
  const unsigned off = READ16();
  if (v.tag != Tag::Num) [[unlikely]]
    FAIL("the loop variable was given " + describe(v) + " inside the loop");
  v.n += sp[-1].n;
  if (FOR_IN(v.n)) {
    STEP();
    ip -= off;
  }
  DISPATCH();
}
L_FOR_NEXT_G : {
  Value& v = G[gmap[READ16()]];
  const unsigned off = READ16();
  if (v.tag != Tag::Num) [[unlikely]]
    FAIL("the loop variable was given " + describe(v) + " inside the loop");
  v.n += sp[-1].n;
  if (FOR_IN(v.n)) {
    STEP();
    ip -= off;
  }
  DISPATCH();
}

L_CALL : {
  STEP();
  const unsigned p = READ16();
  const int argc = READ8();
  const std::uint32_t slot = frame->link->pmap[p];
  const Proc& pr = procs[slot];
  if (!pr.fn) [[unlikely]]
    FAIL("no procedure named '" + proc_names[slot] + "'");
  const Function* f = pr.fn.get();
  if (f->arity != argc) [[unlikely]]
    FAIL("procedure '" + f->name + "' takes " + std::to_string(f->arity) + " arguments, found " + std::to_string(argc));
  if (frame_count == kMaxFrames) [[unlikely]]
    FAIL("too many nested procedure calls (more than " + std::to_string(kMaxFrames) + "): runaway recursion?");
  Value* nb = sp - argc;
  if (nb + f->num_locals + f->max_stack + 1 > stack_end) [[unlikely]]
    FAIL("out of stack space");
  SAVE();
  for (Value* s = sp; s < nb + f->num_locals; ++s) s->tag = Tag::Undef;   // above sp: never heap
  sp = nb + f->num_locals;
  frame = &frames[frame_count++];
  frame->fn = f;
  frame->ip = ip = f->code.data();
  frame->base = base = nb;
  frame->link = pr.link;
  k = f->constants.data();
  gmap = pr.link->gmap.data();
  DISPATCH();
}
L_NEED_VALUE : {
  const unsigned p = READ16();
  if (sp[-1].tag == Tag::Nil) [[unlikely]]
    FAIL("procedure '" + proc_names[frame->link->pmap[p]] + "' returned no value (it ended without 'return VALUE')");
  DISPATCH();
}
L_RETURN : {
  Value* top = sp - 1;
  const Tag tag = top->tag;
  const std::uint64_t bits = top->bits;   // the result's reference moves to base
  top->tag = Tag::Undef;
  drop_range(base, top);
  base->tag = tag;
  base->bits = bits;
  sp = base + 1;
  goto do_return;
}
L_RETURN_NIL:
  drop_range(base, sp);
  base->tag = Tag::Nil;
  sp = base + 1;
do_return:
  --frame_count;
  frame = &frames[frame_count - 1];
  ip = frame->ip;
  base = frame->base;
  k = frame->fn->constants.data();
  gmap = frame->link->gmap.data();
  DISPATCH();
L_HALT:
  frame_count = 0;
  for (Value* s = stack.get(); s < sp; ++s) *s = Value();
  return;

L_PRINT : {
  {  // a scope of its own: computed goto runs no destructors
    const int n = READ8();
    SAVE();
    std::string line;
    for (int i = 0; i < n; ++i) {
      if (i) line += ' ';
      line += format_value(robot, sp[i - n]);
    }
    line += '\n';
    out << line;
    drop_range(sp - n, sp);
    sp -= n;
  }
  DISPATCH();
}
L_ACTUATOR:
L_JOINT : {
  {  // a scope of its own: computed goto runs no destructors
    const bool joint = ip[-1] == static_cast<std::uint8_t>(Op::JOINT);
    const int n = READ8();
    SAVE();
    kin::Vec v(n);
    const auto& info = robot.info();
    for (int i = 0; i < n; ++i) {
      const Value& x = sp[i - n];
      if (x.tag != Tag::Num)
        fail(std::string(joint ? "joint " : "actuator ") + std::to_string(i + 1) + " must be a number, found " + describe(x));
      v[i] = kin::to_internal(joint ? info.joints[i].unit : info.actuators[i].unit, x.n);
    }
    sp -= n;
    *sp++ = Value::pos(joint ? kin::Position::joint(v) : kin::Position::actuator(v));
  }
  DISPATCH();
}
L_TRANS6 : {
  SAVE();
  double x[6];
  for (int i = 0; i < 6; ++i) {
    const Value& a = sp[i - 6];
    if (a.tag != Tag::Num) fail("trans(rxyz(a, b, c), vect(x, y, z)) needs numbers, found " + describe(a));
    x[i] = a.n;
  }
  kin::Pose T = kin::Pose::Identity();
  T.linear() = kin::rxyz(kin::deg2rad(x[0]), kin::deg2rad(x[1]), kin::deg2rad(x[2]));
  T.translation() = Eigen::Vector3d(x[3], x[4], x[5]);
  sp -= 6;
  *sp++ = Value::pos(kin::Position::trans(T));
  DISPATCH();
}
L_TO_ACTUATOR : {
  SAVE();
  sp[-1] = Value::pos(convert(sp[-1], kin::Space::Actuator));
  DISPATCH();
}
L_TO_JOINT : {
  SAVE();
  sp[-1] = Value::pos(convert(sp[-1], kin::Space::Joint));
  DISPATCH();
}
L_TO_TRANS : {
  SAVE();
  sp[-1] = Value::pos(convert(sp[-1], kin::Space::Cartesian));
  DISPATCH();
}
L_INDEX : {
  {  // a scope of its own: computed goto runs no destructors
    SAVE();
    const kin::Position& p = position(sp[-2], "P[i]");
    const int n = p.space == kin::Space::Cartesian ? 6 : static_cast<int>(p.values.size());
    const std::string hint = describe(sp[-2]) + " has components 1 to " + std::to_string(n);
    const int i = whole(sp[-1], "index", 1, n, hint.c_str()) - 1;
    double r;
    if (p.space == kin::Space::Cartesian) {
      if (i < 3) r = kin::rad2deg(kin::to_rxyz(p.pose.linear())[i]);
      else r = p.pose.translation()[i - 3];
    } else {
      const auto& info = robot.info();
      const kin::Unit u = p.space == kin::Space::Joint ? info.joints[i].unit : info.actuators[i].unit;
      r = kin::to_external(u, p.values[i]);
    }
    sp[-2].set_num(r);
    --sp;
  }
  DISPATCH();
}
L_MATH1 : {
  {  // a scope of its own: computed goto runs no destructors
    const auto m = static_cast<Math1>(READ8());
    static const char* const kNames[] = {"sin", "cos", "tan", "asin", "acos", "sqrt", "abs"};
    Value& a = sp[-1];
    if (a.tag != Tag::Num) FAIL(std::string(kNames[static_cast<int>(m)]) + "() needs a number, found " + describe(a));
    const double x = a.n;
    switch (m) {
      case Math1::Sin: a.n = std::sin(kin::deg2rad(x)); break;
      case Math1::Cos: a.n = std::cos(kin::deg2rad(x)); break;
      case Math1::Tan: a.n = std::tan(kin::deg2rad(x)); break;
      case Math1::Asin:
        if (x < -1 || x > 1) FAIL("asin() needs a value in [-1, 1], found " + format_number(x));
        a.n = kin::rad2deg(std::asin(x));
        break;
      case Math1::Acos:
        if (x < -1 || x > 1) FAIL("acos() needs a value in [-1, 1], found " + format_number(x));
        a.n = kin::rad2deg(std::acos(x));
        break;
      case Math1::Sqrt:
        if (x < 0) FAIL("sqrt() of a negative number (" + format_number(x) + ")");
        a.n = std::sqrt(x);
        break;
      case Math1::Abs: a.n = std::fabs(x); break;
    }
  }
  DISPATCH();
}
L_ATAN2 : {
  Value& y = sp[-2];
  const Value& x = sp[-1];
  if (y.tag != Tag::Num || x.tag != Tag::Num) FAIL("atan2() needs two numbers, found " + what_of(y, x));
  y.n = kin::rad2deg(std::atan2(y.n, x.n));
  --sp;
  DISPATCH();
}
L_MIN:
L_MAX : {
  {  // a scope of its own: computed goto runs no destructors
    const bool is_min = ip[-1] == static_cast<std::uint8_t>(Op::MIN);
    const int n = READ8();
    double r = 0;
    for (int i = 0; i < n; ++i) {
      const Value& a = sp[i - n];
      if (a.tag != Tag::Num) FAIL(std::string(is_min ? "min" : "max") + "() needs numbers, found " + describe(a));
      if (i == 0 || (is_min ? a.n < r : a.n > r)) r = a.n;
    }
    sp -= n;
    (sp++)->set_num(r);
  }
  DISPATCH();
}
L_HERE : {
  {  // a scope of its own: computed goto runs no destructors
    SAVE();
    const SourceLoc loc = here_loc();
    kin::Vec q = machine_call([&] { return machine.here(loc); });
    *sp++ = Value::pos(kin::Position::actuator(q));
  }
  DISPATCH();
}
#define MODAL(label, field, word)                                                                      \
  label : {                                                                                            \
    const Value& a = sp[-1];                                                                           \
    if (a.tag != Tag::Num) FAIL(word " must be a number, found " + describe(a));                       \
    if (!(a.n > 0 && a.n <= 1))                                                                        \
      FAIL(word " must be a fraction of the maximum in (0, 1], found " + format_number(a.n));          \
    modal.field = a.n;                                                                                 \
    --sp;                                                                                              \
    DISPATCH();                                                                                        \
  }
  MODAL(L_SPEED, speed, "speed")
  MODAL(L_ACCEL, acceleration, "acceleration")
  MODAL(L_DECEL, deceleration, "deceleration")
L_MODE : {
  const int m = READ8();
  const bool on = m & 1;
  switch (static_cast<Mode>(m >> 1)) {
    case Mode::SinusoidalAccel: modal.accel_profile = on ? plan::Profile::Sinusoidal : plan::Profile::Square; break;
    case Mode::SinusoidalDecel: modal.decel_profile = on ? plan::Profile::Sinusoidal : plan::Profile::Square; break;
    case Mode::ContinuousPath: modal.continuous = on; break;
    case Mode::QuinticBlend: modal.quintic_blend = on; break;
  }
  DISPATCH();
}
L_LOADING:
  modal.loading = READ8() ? kin::LoadingMode::Top : kin::LoadingMode::Front;
  DISPATCH();
L_MOVE : {
  {  // a scope of its own: computed goto runs no destructors
    const auto kind = static_cast<plan::MotionKind>(READ8());
    const int n = READ8();
    SAVE();
    plan::MotionCommand cmd;
    cmd.loc = here_loc();
    cmd.kind = kind;
    cmd.modal = modal;
    cmd.points.reserve(static_cast<std::size_t>(n));
    const std::string word = "'" + std::string(plan::motion_word(kind)) + "'";
    for (int i = 0; i < n; ++i) cmd.points.push_back(position(sp[i - n], word.c_str()));
    drop_range(sp - n, sp);
    sp -= n;
    machine_call([&] { machine.motion(cmd); });
  }
  DISPATCH();
}
L_MOVE_AXIS : {
  {  // a scope of its own: computed goto runs no destructors
    const bool joint = READ8() != 0;
    SAVE();
    const int count = joint ? robot.num_joints() : robot.num_actuators();
    const std::string hint = "the robot has " + std::to_string(count) + (joint ? " joints" : " actuators") + " (1 to " +
                             std::to_string(count) + ")";
    const int i = whole(sp[-2], joint ? "joint index" : "actuator index", 1, count, hint.c_str()) - 1;
    const double v = number(sp[-1], "the axis target");
    plan::MotionCommand cmd;
    cmd.loc = here_loc();
    cmd.kind = plan::MotionKind::PointToPoint;
    cmd.modal = modal;
    const auto& info = robot.info();
    const kin::Unit u = joint ? info.joints[i].unit : info.actuators[i].unit;
    cmd.single = plan::SingleAxis{joint ? kin::Space::Joint : kin::Space::Actuator, i, kin::to_internal(u, v)};
    sp -= 2;
    machine_call([&] { machine.motion(cmd); });
  }
  DISPATCH();
}
L_WAIT : {
  {  // a scope of its own: computed goto runs no destructors
    SAVE();
    const double s = number(sp[-1], "the time of 'wait'");
    if (!(s >= 0)) fail("wait needs a time of 0 seconds or more, found " + format_number(s));
    --sp;
    const SourceLoc loc = here_loc();
    machine_call([&] { machine.dwell(s, loc); });
  }
  DISPATCH();
}
L_SYNC : {
  {  // a scope of its own: computed goto runs no destructors
    SAVE();
    const SourceLoc loc = here_loc();
    machine_call([&] { machine.sync(loc); });
  }
  DISPATCH();
}
L_SET_OUTPUT:
L_WAIT_INPUT : {
  {  // a scope of its own: computed goto runs no destructors
    const bool set = ip[-1] == static_cast<std::uint8_t>(Op::SET_OUTPUT);
    const bool on = READ8() != 0;
    SAVE();
    const int n = whole(sp[-1], set ? "output number" : "input number", 1, 1 << 30, "I/O numbers are whole numbers from 1");
    --sp;
    const SourceLoc loc = here_loc();
    if (set) machine_call([&] { machine.set_output(n, on, loc); });
    else machine_call([&] { machine.wait_input(n, on, loc); });
  }
  DISPATCH();
}

#undef READ8
#undef READ16
#undef DISPATCH
#undef SAVE
#undef STEP
#undef FAIL
#undef ARITH
#undef COMPARE
#undef ARITH_K
#undef COMPARE_K
#undef MODAL
#undef FOR_IN
}

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

Vm::Vm(const kin::Robot& robot, Machine& machine, std::ostream& out)
    : impl_(std::make_unique<Impl>(robot, machine, out)) {}
Vm::~Vm() = default;
void Vm::run(const Program& p) { impl_->run(p); }
void Vm::set_limits(const VmLimits& limits) { impl_->limits = limits; }

}  // namespace ups::lang

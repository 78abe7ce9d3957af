// The stack VM: one dispatch loop (computed goto), values on a stack that grows on demand,
// procedures in frames whose locals are stack slots. It talks to the arm only through the
// Machine.
//
// Rule of the dispatch loop (execute): it holds only trivially destructible locals — ints,
// doubles, pointers, references to Values. A computed goto (`goto *label`) leaves a scope
// without running destructors (GCC, "Labels as Values"), so a std::string, a kin::Position, a
// plan::MotionCommand or anything else with a destructor declared in a handler would leak, or
// be destroyed twice, depending on how the handler is left. Therefore:
//   - the fast paths (numbers, booleans, jumps, calls) are inline and use no such object;
//   - every handler that needs one (print, positions, conversions, indexing, motion, I/O,
//     strings) is an `op_*` member function called from the loop, which returns the new
//     stack top;
//   - every error is a `[[noreturn]]` cold `fail_*` member function that builds its message
//     there, after the loop has saved the instruction pointer (so it names the line).
//
// Numbers: no value in the VM is ever infinite or NaN. Literals are checked by the lexer;
// every arithmetic result (+ - * / and the for loop's step) that is not finite is a runtime
// error at its operation; positions are checked when they are built or converted, and where
// they are used (motion), as are modal values, wait times, axis indices and I/O numbers.
//
// The stack starts with kInitialSlots values and doubles when a call needs more (the frames'
// base pointers are rebased, as Lua's luaD_reallocstack does), up to kMaxSlots; beyond that,
// a call is the runtime error "out of stack space".
//
// Stack heights: the compiler records, in RETURN's and RETURN_NIL's operand, the stack depth
// above the locals at which they run; the VM checks it (one comparison per return) and HALT
// checks that the top level ends on an empty stack. With UPS_LANG_CHECK_STACK (debug builds),
// every instruction's depth is checked against the verifier's (Function::depth_at).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <sstream>
#include <unordered_map>

#include "internal.hpp"

namespace ups::lang {

namespace {

constexpr int kMaxFrames = 2000;
constexpr std::size_t kInitialSlots = 1024;      // 16 KiB
constexpr std::size_t kMaxSlots = 1u << 18;      // 4 MiB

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
/// Store a new value into a stack slot that may hold a heap object.
inline void put(Value& slot, Value v) { slot = std::move(v); }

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

/// A number in an overflow message: 6 significant digits (1e+300, not 301 of them).
std::string short_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

bool finite_position(const kin::Position& p) {
  if (p.space == kin::Space::Cartesian) return p.pose.matrix().allFinite();
  return p.values.allFinite();
}

}  // namespace

struct Vm::Impl {
  Impl(const kin::Robot& r, Machine& m, std::ostream& o)
      : robot(r), machine(m), out(o), modal(plan::Modal::defaults(r.info())),
        stack(new Value[kInitialSlots]), capacity(kInitialSlots) {}

  const kin::Robot& robot;
  Machine& machine;
  std::ostream& out;
  plan::Modal modal;
  int io_count = 0;
  // Declared before every member that holds values, so it outlives them (they credit it).
  MemoryAccount memory;

  std::vector<Value> globals;
  std::vector<std::string> global_names;
  std::unordered_map<std::string, std::uint32_t> global_ids;
  std::vector<Proc> procs;
  std::vector<std::string> proc_names;
  std::unordered_map<std::string, std::uint32_t> proc_ids;
  std::deque<Link> links;

  std::unique_ptr<Value[]> stack;
  std::size_t capacity;
  Frame frames[kMaxFrames];
  int frame_count = 0;

  // Step budget and interrupt (VmLimits): `countdown` falls by one per backward jump or call
  // (by more for the work of a machine call or a long string); at zero or below,
  // step_check() accounts the chunk, polls the interrupt, the progress and the budget, and
  // reloads.
  VmLimits limits;
  long countdown = 0, chunk = 0, steps_done = 0;
  std::uint64_t seen_progress = 0;
  void reset_steps() {
    steps_done = 0;
    chunk = 0;
    if (limits.progress) seen_progress = limits.progress->load(std::memory_order_relaxed);
    reload_steps();
  }
  void reload_steps() {
    long c = limits.interrupt ? VmLimits::kPollSteps : std::numeric_limits<long>::max();
    if (limits.max_steps > 0) c = std::min(c, std::max(1L, limits.max_steps - steps_done));
    chunk = countdown = c;
  }
  /// Work worth `n` steps; the caller has saved the instruction pointer (a heavy handler).
  void charge_steps(long n) {
    countdown -= n;
    if (countdown <= 0) step_check();
  }
  /// A new object of `bytes` for a value: within the memory budget, or an error at the line.
  template <class O>
  const O* account(O* obj, std::size_t bytes) {
    obj->account = &memory;
    obj->bytes = bytes;
    memory.used += bytes;
    return obj;
  }
  void reserve_memory(std::size_t bytes) {
    if (limits.max_memory > 0 && (bytes > limits.max_memory || memory.used > limits.max_memory - bytes))
      fail_memory(bytes);
  }
  /// A string value made by the program (charged to its memory and its steps).
  Value new_str(std::string s) {
    const std::size_t bytes = sizeof(StrObj) + s.capacity();
    reserve_memory(bytes);
    return Value::obj(Tag::Str, account(new StrObj(std::move(s)), bytes));
  }
  Value new_pos(kin::Position p) {
    reserve_memory(sizeof(PosObj));
    return Value::obj(Tag::Pos, account(new PosObj(std::move(p)), sizeof(PosObj)));
  }
  void step_check();

  const Link& link(const Program& p);
  void run(const Program& p);
  void execute(const Function& main, const Link& link);
  void grow_stack(std::size_t need, std::size_t live);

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
  /// An error at the current instruction (the loop saved its ip in the frame).
  [[noreturn]] [[gnu::cold]] [[gnu::noinline]] void fail(const std::string& msg) {
    const Frame& f = frames[frame_count - 1];
    fail_at(loc_of(f, f.ip), msg);
  }
  SourceLoc here_loc() const {
    const Frame& f = frames[frame_count - 1];
    return loc_of(f, f.ip);
  }

  // The loop's errors: each builds its message here, never in the loop.
#define UPS_COLD [[noreturn]] [[gnu::cold]] [[gnu::noinline]]
  UPS_COLD void fail_text(const char* msg) { fail(msg); }
  UPS_COLD void fail_memory(std::size_t bytes) {
    auto mib = [](std::size_t b) { return short_number(static_cast<double>(b) / (1024.0 * 1024.0)) + " MiB"; };
    fail("out of memory: a value of " + mib(bytes) + " would take the program's values beyond " +
         mib(limits.max_memory) + " (" + mib(memory.used) + " in use; the limit is --memory-limit)");
  }
  UPS_COLD void fail_operands(const char* op, const Value& a, const Value& b) {
    fail(std::string("operands of '") + op + "' must be numbers, found " + what_of(a, b));
  }
  UPS_COLD void fail_operand_k(const char* op, const Value& a) {
    fail(std::string("operands of '") + op + "' must be numbers, found " + describe(a) + " and a number");
  }
  UPS_COLD void fail_add(const Value& a, const Value& b) {
    fail("operands of '+' must be two numbers or two strings, found " + what_of(a, b));
  }
  UPS_COLD void fail_overflow(const char* op, double a, double b) {
    fail("arithmetic overflow: " + short_number(a) + " " + op + " " + short_number(b) +
         " is beyond the largest number (about 1.8e308)");
  }
  UPS_COLD void fail_unary(const char* what, const Value& a) { fail(std::string(what) + describe(a)); }
  UPS_COLD void fail_unset(const std::string& name) { fail("variable '" + name + "' is used before it has a value"); }
  UPS_COLD void fail_unset_local(const Value* v, const Value* base) {
    fail_unset(frames[frame_count - 1].fn->local_names[static_cast<std::size_t>(v - base)]);
  }
  /// The local operand of a fused instruction (ADD_LK, ...) starting at `instr`: unset (an
  /// error at the variable, Function::operand_lines) or not a number (at the operator).
  UPS_COLD void fail_local_operand(const char* op, const Value* v, const Value* base, const std::uint8_t* instr) {
    const Frame& f = frames[frame_count - 1];
    if (v->tag == Tag::Undef) {
      const std::string& name = f.fn->local_names[static_cast<std::size_t>(v - base)];
      SourceLoc loc = loc_of(f, f.ip);
      if (const LineEntry* e = f.fn->find_operand_line(static_cast<std::size_t>(instr - f.fn->code.data()))) {
        loc.file = f.fn->unit->file_names[e->file];
        loc.line = e->line;
        loc.column = e->col;
      }
      fail_at(loc, "variable '" + name + "' is used before it has a value");
    }
    fail_operand_k(op, *v);
  }
  UPS_COLD void fail_loop_variable(const Value& v, bool inside) {
    fail(inside ? "the loop variable was given " + describe(v) + " inside the loop"
                : "the loop variable must be a number, found " + describe(v));
  }
  UPS_COLD void fail_loop_overflow(double before, double step) {
    fail("arithmetic overflow: the loop variable " + short_number(before) + " + step " + short_number(step) +
         " is beyond the largest number (about 1.8e308)");
  }
  UPS_COLD void fail_no_proc(std::uint32_t slot) { fail("no procedure named '" + proc_names[slot] + "'"); }
  UPS_COLD void fail_arity(const Function* f, int argc) {
    fail("procedure '" + f->name + "' takes " + std::to_string(f->arity) + " arguments, found " + std::to_string(argc));
  }
  UPS_COLD void fail_frames() {
    fail("too many nested procedure calls (more than " + std::to_string(kMaxFrames) + "): runaway recursion?");
  }
  UPS_COLD void fail_no_value(std::uint32_t slot) {
    fail("procedure '" + proc_names[slot] + "' returned no value (it ended without 'return VALUE')");
  }
  UPS_COLD void fail_modal(const char* word, const Value& a) {
    if (a.tag != Tag::Num) fail(std::string(word) + " must be a number, found " + describe(a));
    fail(std::string(word) + " must be a fraction of the maximum in (0, 1], found " + format_number(a.n));
  }
  UPS_COLD void fail_payload(const Value& a, double max) {
    if (a.tag != Tag::Num) fail("payload must be a number, found " + describe(a));
    if (!robot.info().dynamics) fail("payload: the robot description has no [dynamics] model to carry a payload in");
    fail("payload must be a mass in [0, " + format_number(max) + "] lb (the robot's payload_max), found " + format_number(a.n));
  }
  UPS_COLD void fail_tool(unsigned m, const Value& a) {
    const char* word = m == 0 ? "linearspeed" : m == 1 ? "angularspeed" : "blendzone";
    if (a.tag != Tag::Num) fail(std::string(word) + " must be a number, found " + describe(a));
    fail(std::string(word) + " must be 0 or more, found " + format_number(a.n));
  }
  UPS_COLD void fail_numbers(const char* what, const Value& a) { fail(std::string(what) + describe(a)); }
  UPS_COLD void fail_stack(long got, long expected) {
    fail("internal error: the stack holds " + std::to_string(got) + " values above the locals here, the compiler "
         "recorded " + std::to_string(expected) + " (the program is stopped before it can go wrong)");
  }
#undef UPS_COLD

  // ---- helpers --------------------------------------------------------------------
  double number(const Value& v, const char* what) {
    if (v.tag != Tag::Num) fail(std::string(what) + " must be a number, found " + describe(v));
    return v.n;
  }
  int whole(const Value& v, const char* what, int lo, int hi, const std::string& range_hint) {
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
    static const char* const kWhat[] = {
#define POSITION(id, name, space, build, convert) name "(P)",
#include "builtins.def"
    };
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
    if (!finite_position(out))
      fail("cannot convert " + format_position(robot, p) + " to " + std::string(kin::space_name(to)) +
           ": the robot's kinematics gave a value that is not a finite number");
    return out;
  }
  // Where the queued motion ends: conversions between spaces choose their branch from it.
  kin::Vec conversion_seed() {
    const SourceLoc loc = here_loc();
    return machine_call([&] { return machine.commanded(loc); }, /*waits=*/false);
  }
  /// A call into the Machine. One that may wait for the arm or move it (every call but
  /// `commanded`) counts VmLimits::kMachineCallSteps steps: a loop of calls that get nowhere
  /// (`wait 0`, a move to where the arm is) stalls as quickly as a loop of arithmetic does.
  template <class F>
  auto machine_call(F&& f, bool waits = true) -> decltype(f()) {
    if (waits) charge_steps(VmLimits::kMachineCallSteps);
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
  std::string io_hint(const char* what) const {
    if (io_count <= 0) return "I/O numbers are whole numbers from 1";
    return "the driver has " + std::to_string(io_count) + " " + what + "s (1 to " + std::to_string(io_count) + ")";
  }

  // ---- heavy handlers: called from the loop, return the new stack top -------------------
  // Never inlined: the loop stays small and keeps its own state in registers.
#define UPS_HEAVY [[gnu::noinline]]
  UPS_HEAVY Value* op_concat(Value* sp) {
    const std::string &a = sp[-2].as_str(), &b = sp[-1].as_str();
    const std::size_t n = a.size() + b.size();
    reserve_memory(sizeof(StrObj) + n);   // nothing is made beyond the budget
    charge_steps(static_cast<long>(n / VmLimits::kBytesPerStep));   // a long copy counts as what it costs
    std::string joined;
    joined.reserve(n);
    append_polled(joined, a);
    append_polled(joined, b);
    put(sp[-2], new_str(std::move(joined)));
    drop(--sp);
    return sp;
  }
  /// Appends `from` to `to` in pieces, polling the interrupt between them, so that a stop
  /// waits for no copy longer than kCopyPiece bytes (a millisecond, or tens of them where the
  /// machine faults its pages in slowly), however long the strings the memory budget allows.
  void append_polled(std::string& to, const std::string& from) {
    constexpr std::size_t kCopyPiece = std::size_t{1} << 20;
    for (std::size_t at = 0; at < from.size(); at += kCopyPiece) {
      if (at > 0 && limits.interrupt && limits.interrupt->load(std::memory_order_relaxed)) step_check();
      to.append(from, at, kCopyPiece);
    }
  }
  UPS_HEAVY Value* op_print(Value* sp, int n) {
    std::string line;
    for (int i = 0; i < n; ++i) {
      if (i) line += ' ';
      line += format_value(robot, sp[i - n]);
    }
    line += '\n';
    out << line;
    drop_range(sp - n, sp);
    return sp - n;
  }
  UPS_HEAVY Value* op_position(Value* sp, bool joint, int n) {
    kin::Vec v(n);
    const auto& info = robot.info();
    for (int i = 0; i < n; ++i) {
      const Value& x = sp[i - n];
      const char* noun = joint ? "joint " : "actuator ";
      if (x.tag != Tag::Num) fail(noun + std::to_string(i + 1) + " must be a number, found " + describe(x));
      const kin::Unit u = joint ? info.joints[static_cast<std::size_t>(i)].unit : info.actuators[static_cast<std::size_t>(i)].unit;
      v[i] = kin::to_internal(u, x.n);
      if (!std::isfinite(v[i]))
        fail(noun + std::to_string(i + 1) + " is too large: " + short_number(x.n) + " " + std::string(kin::unit_name(u)) +
             " overflows when converted to " + (u == kin::Unit::Degree ? "radians" : "internal units"));
    }
    sp -= n;
    *sp++ = new_pos(joint ? kin::Position::joint(v) : kin::Position::actuator(v));
    return sp;
  }
  UPS_HEAVY Value* op_trans6(Value* sp) {
    double x[6];
    for (int i = 0; i < 6; ++i) {
      const Value& a = sp[i - 6];
      if (a.tag != Tag::Num) fail("trans(rxyz(a, b, c), vect(x, y, z)) needs numbers, found " + describe(a));
      x[i] = a.n;
    }
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(kin::deg2rad(x[i])))
        fail("trans(rxyz(a, b, c), vect(x, y, z)): angle " + short_number(x[i]) +
             " deg is too large (it overflows when converted to radians)");
    kin::Pose T = kin::Pose::Identity();
    T.linear() = kin::rxyz(kin::deg2rad(x[0]), kin::deg2rad(x[1]), kin::deg2rad(x[2]));
    T.translation() = Eigen::Vector3d(x[3], x[4], x[5]);
    sp -= 6;
    *sp++ = new_pos(kin::Position::trans(T));
    return sp;
  }
  UPS_HEAVY void op_convert(Value& top, kin::Space to) { put(top, new_pos(convert(top, to))); }
  UPS_HEAVY Value* op_index(Value* sp) {
    const kin::Position& p = position(sp[-2], "P[i]");
    const int n = p.space == kin::Space::Cartesian ? 6 : static_cast<int>(p.values.size());
    const std::string hint = describe(sp[-2]) + " has components 1 to " + std::to_string(n);
    const int i = whole(sp[-1], "index", 1, n, hint) - 1;
    double r;
    if (p.space == kin::Space::Cartesian) {
      if (i < 3) r = kin::rad2deg(kin::to_rxyz(p.pose.linear())[i]);
      else r = p.pose.translation()[i - 3];
    } else {
      const auto& info = robot.info();
      const kin::Unit u = p.space == kin::Space::Joint ? info.joints[static_cast<std::size_t>(i)].unit
                                                       : info.actuators[static_cast<std::size_t>(i)].unit;
      r = kin::to_external(u, p.values[i]);
    }
    if (!std::isfinite(r)) fail("component " + std::to_string(i + 1) + " of the position is not a finite number");
    sp[-2].set_num(r);
    --sp;
    return sp;
  }
  UPS_HEAVY void op_math1(Value& a, unsigned m) {
    if (a.tag != Tag::Num || m >= static_cast<unsigned>(Math1::COUNT_))
      fail(std::string(math1_name(static_cast<Math1>(m))) + "() needs a number, found " + describe(a));
    const double x = a.n;
    auto domain_error = [&](std::string msg) {
      const auto at = msg.find("%s");
      if (at != std::string::npos) msg.replace(at, 2, format_number(x));
      fail(msg);
    };
    switch (static_cast<Math1>(m)) {
#define MATH1(id, name, domain, value, error) \
  case Math1::id:                             \
    if (!(domain)) domain_error(error);       \
    a.n = value;                              \
    break;
#include "builtins.def"
      case Math1::COUNT_: break;
    }
    if (!std::isfinite(a.n)) fail(std::string(math1_name(static_cast<Math1>(m))) + "() of " + short_number(x) + " is not a finite number");
  }
  UPS_HEAVY Value* op_here(Value* sp) {
    const SourceLoc loc = here_loc();
    kin::Vec q = machine_call([&] { return machine.here(loc); });
    if (!q.allFinite()) fail("here: the machine reported a position that is not a finite number");
    *sp++ = new_pos(kin::Position::actuator(q));
    return sp;
  }
  UPS_HEAVY Value* op_move(Value* sp, plan::MotionKind kind, int n) {
    plan::MotionCommand cmd;
    cmd.loc = here_loc();
    cmd.kind = kind;
    cmd.modal = modal;
    cmd.points.reserve(static_cast<std::size_t>(n));
    const std::string word = "'" + std::string(plan::motion_word(kind)) + "'";
    for (int i = 0; i < n; ++i) {
      cmd.points.push_back(position(sp[i - n], word.c_str()));
      if (!finite_position(cmd.points.back())) fail(word + ": a target that is not a finite number");
    }
    drop_range(sp - n, sp);
    sp -= n;
    machine_call([&] { machine.motion(cmd); });
    return sp;
  }
  UPS_HEAVY Value* op_move_axis(Value* sp, bool joint) {
    const int count = joint ? robot.num_joints() : robot.num_actuators();
    const std::string hint = "the robot has " + std::to_string(count) + (joint ? " joints" : " actuators") + " (1 to " +
                             std::to_string(count) + ")";
    const int i = whole(sp[-2], joint ? "joint index" : "actuator index", 1, count, hint) - 1;
    const double v = number(sp[-1], "the axis target");
    const auto& info = robot.info();
    const kin::Unit u = joint ? info.joints[static_cast<std::size_t>(i)].unit : info.actuators[static_cast<std::size_t>(i)].unit;
    const double internal = kin::to_internal(u, v);
    if (!std::isfinite(internal))
      fail("the axis target " + short_number(v) + " " + std::string(kin::unit_name(u)) + " is too large");
    plan::MotionCommand cmd;
    cmd.loc = here_loc();
    cmd.kind = plan::MotionKind::PointToPoint;
    cmd.modal = modal;
    cmd.single = plan::SingleAxis{joint ? kin::Space::Joint : kin::Space::Actuator, i, internal};
    sp -= 2;
    machine_call([&] { machine.motion(cmd); });
    return sp;
  }
  UPS_HEAVY Value* op_carriage(Value* sp) {
    const double v = number(sp[-1], "the carriage's target");
    if (!std::isfinite(v)) fail("the carriage's target " + short_number(v) + " in is too large");
    plan::MotionCommand cmd;
    cmd.loc = here_loc();
    cmd.kind = plan::MotionKind::Carriage;
    cmd.modal = modal;
    cmd.carriage = v;
    --sp;
    machine_call([&] { machine.motion(cmd); });
    return sp;
  }
  UPS_HEAVY Value* op_wait(Value* sp) {
    const double s = number(sp[-1], "the time of 'wait'");
    if (!(s >= 0)) fail("wait needs a time of 0 seconds or more, found " + format_number(s));
    if (!std::isfinite(s)) fail("wait needs a finite time, found " + format_number(s));
    --sp;
    const SourceLoc loc = here_loc();
    machine_call([&] { machine.dwell(s, loc); });
    return sp;
  }
  UPS_HEAVY void op_sync() {
    const SourceLoc loc = here_loc();
    machine_call([&] { machine.sync(loc); });
  }
  UPS_HEAVY Value* op_io(Value* sp, bool set, bool on) {
    const char* what = set ? "output" : "input";
    const int hi = io_count > 0 ? io_count : 1 << 30;
    const int n = whole(sp[-1], set ? "output number" : "input number", 1, hi, io_hint(what));
    --sp;
    const SourceLoc loc = here_loc();
    if (set) machine_call([&] { machine.set_output(n, on, loc); });
    else machine_call([&] { machine.wait_input(n, on, loc); });
    return sp;
  }
#undef UPS_HEAVY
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

const LineEntry* Function::find_operand_line(std::size_t pc) const {
  auto it = std::lower_bound(operand_lines.begin(), operand_lines.end(), pc,
                             [](const LineEntry& e, std::size_t at) { return e.pc < at; });
  return it != operand_lines.end() && it->pc == pc ? &*it : nullptr;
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
  steps_done += chunk - countdown;
  if (limits.interrupt && limits.interrupt->load(std::memory_order_relaxed)) {
    const Frame& f = frames[frame_count - 1];
    throw Interrupted(diagnostic(loc_of(f, f.ip), "interrupted"));
  }
  if (limits.progress) {
    const std::uint64_t p = limits.progress->load(std::memory_order_relaxed);
    if (p != seen_progress) {   // the program got somewhere: its steps count from here
      seen_progress = p;
      steps_done = 0;
    }
  }
  if (limits.max_steps > 0 && steps_done >= limits.max_steps) {
    if (limits.progress)
      fail("the program ran " + std::to_string(steps_done) +
           " steps (loop iterations, procedure calls, calls to the arm) without moving the arm or letting time pass, "
           "the most a run allows: an endless loop?");
    fail("the program ran " + std::to_string(steps_done) +
         " steps (loop iterations and procedure calls) without ending, the most this run allows: an endless loop?");
  }
  reload_steps();
}

/// Make the stack hold at least `need` slots (doubling), keeping the `live` slots below the
/// top and rebasing every frame; beyond kMaxSlots, "out of stack space".
void Vm::Impl::grow_stack(std::size_t need, std::size_t live) {
  if (need > kMaxSlots) fail("out of stack space");
  std::size_t cap = capacity;
  while (cap < need) cap *= 2;
  cap = std::min(cap, kMaxSlots);
  std::unique_ptr<Value[]> bigger(new Value[cap]);
  Value* const old = stack.get();
  for (std::size_t i = 0; i < live; ++i) {   // a bitwise move: references stay counted once
    bigger[i].tag = old[i].tag;
    bigger[i].bits = old[i].bits;
    old[i].tag = Tag::Undef;
  }
  for (int i = 0; i < frame_count; ++i) frames[i].base = bigger.get() + (frames[i].base - old);
  stack = std::move(bigger);
  capacity = cap;
}

void Vm::Impl::run(const Program& p) {
  reset_steps();
  const Link& l = link(p);
  try {
    execute(*p.main, l);
  } catch (...) {
    frame_count = 0;
    for (std::size_t i = 0; i < capacity; ++i) stack[i] = Value();
    throw;
  }
}

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#endif

void Vm::Impl::execute(const Function& main, const Link& entry) {
  static void* const kLabels[] = {
#define OP(name, operands, pops, pushes, doc) &&L_##name,
#include "opcodes.def"
#undef OP
  };

  frame_count = 1;
  Frame* frame = &frames[0];
  frame->fn = &main;
  frame->ip = main.code.data();
  frame->base = stack.get();
  frame->link = &entry;
  if (static_cast<std::size_t>(main.num_locals + main.max_stack + 1) > capacity)
    grow_stack(static_cast<std::size_t>(main.num_locals + main.max_stack + 1), 0);
  frame->base = stack.get();
  Value* sp = stack.get() + main.num_locals;

  const std::uint8_t* ip = frame->ip;
  Value* base = frame->base;
  const Value* k = main.constants.data();
  const std::uint32_t* gmap = entry.gmap.data();
  Value* G = globals.data();

#define READ8() (*ip++)
#define READ16() (ip += 2, static_cast<unsigned>(ip[-2] | (ip[-1] << 8)))
#define SAVE() (frame->ip = ip)
#ifdef UPS_LANG_CHECK_STACK
  // Debug builds: before every instruction, the depth the verifier derived.
#define CHECK_DEPTH()                                                                          \
  do {                                                                                         \
    const Function* cf = frame->fn;                                                            \
    const long want = cf->depth_at.empty() ? -1 : cf->depth_at[static_cast<std::size_t>(ip - cf->code.data())]; \
    const long got = static_cast<long>(sp - base) - cf->num_locals;                            \
    if (want >= 0 && got != want) {                                                            \
      SAVE();                                                                                  \
      fail_stack(got, want);                                                                   \
    }                                                                                          \
  } while (0)
#else
#define CHECK_DEPTH() ((void)0)
#endif
#define DISPATCH()          \
  do {                      \
    CHECK_DEPTH();          \
    goto* kLabels[*ip++];   \
  } while (0)
// A backward jump or a call: the step budget and the interrupt (VmLimits).
#define STEP()                           \
  do {                                   \
    if (--countdown <= 0) [[unlikely]] { \
      SAVE();                            \
      step_check();                      \
    }                                    \
  } while (0)
// An error: save the instruction pointer (so it names the line), then a fail_* member.
#define FAIL(call) \
  do {             \
    SAVE();        \
    call;          \
  } while (0)
// A heavy handler: save the instruction pointer, call it.
#define HEAVY(call) \
  do {              \
    SAVE();         \
    call;           \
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
    FAIL(fail_unset_local(&v, base));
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
    FAIL(fail_unset(global_names[g]));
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

// a op b on two numbers; a result that is not finite is an error at the operator.
#define ARITH(label, op, word)                                   \
  label : {                                                      \
    Value& a = sp[-2];                                           \
    const Value& b = sp[-1];                                     \
    if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {     \
      const double r = a.n op b.n;                               \
      if (!std::isfinite(r)) [[unlikely]]                        \
        FAIL(fail_overflow(word, a.n, b.n));                     \
      a.n = r;                                                   \
      --sp;                                                      \
      DISPATCH();                                                \
    }                                                            \
    FAIL(fail_operands(word, a, b));                             \
  }
L_ADD : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    const double r = a.n + b.n;
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("+", a.n, b.n));
    a.n = r;
    --sp;
    DISPATCH();
  }
  if (a.tag == Tag::Str && b.tag == Tag::Str) {
    HEAVY(sp = op_concat(sp));
    DISPATCH();
  }
  FAIL(fail_add(a, b));
}
  ARITH(L_SUB, -, "-")
  ARITH(L_MUL, *, "*")
L_DIV : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    if (b.n == 0) FAIL(fail_text("division by zero"));
    const double r = a.n / b.n;
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("/", a.n, b.n));
    a.n = r;
    --sp;
    DISPATCH();
  }
  FAIL(fail_operands("/", a, b));
}
L_NEG : {
  Value& a = sp[-1];
  if (a.tag != Tag::Num) FAIL(fail_unary("operand of unary '-' must be a number, found ", a));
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
#define ARITH_K(label, op, word)                 \
  label : {                                      \
    Value& a = sp[-1];                           \
    const double kv = k[READ16()].n;             \
    if (a.tag == Tag::Num) [[likely]] {          \
      const double r = a.n op kv;                \
      if (!std::isfinite(r)) [[unlikely]]        \
        FAIL(fail_overflow(word, a.n, kv));      \
      a.n = r;                                   \
      DISPATCH();                                \
    }                                            \
    FAIL(fail_operand_k(word, a));               \
  }
  ARITH_K(L_ADD_K, +, "+")
  ARITH_K(L_SUB_K, -, "-")
  ARITH_K(L_MUL_K, *, "*")
  ARITH_K(L_DIV_K, /, "/")
#define COMPARE_K(label, op, word)               \
  label : {                                      \
    Value& a = sp[-1];                           \
    const double kv = k[READ16()].n;             \
    if (a.tag == Tag::Num) [[likely]] {          \
      const bool r = a.n op kv;                  \
      a.tag = Tag::Bool;                         \
      a.bits = 0;                                \
      a.b = r;                                   \
      DISPATCH();                                \
    }                                            \
    FAIL(fail_operand_k(word, a));               \
  }
  COMPARE_K(L_LT_K, <, "<")
  COMPARE_K(L_LE_K, <=, "<=")
  COMPARE_K(L_GT_K, >, ">")
  COMPARE_K(L_GE_K, >=, ">=")
// local op constant: the local is read in place (never Undef on the fast path: a Num tag).
#define ARITH_LK(label, op, word)                \
  label : {                                      \
    const Value& v = base[READ16()];             \
    const double kv = k[READ16()].n;             \
    if (v.tag == Tag::Num) [[likely]] {          \
      const double r = v.n op kv;                \
      if (!std::isfinite(r)) [[unlikely]]        \
        FAIL(fail_overflow(word, v.n, kv));      \
      sp->tag = Tag::Num;                        \
      sp->n = r;                                 \
      ++sp;                                      \
      DISPATCH();                                \
    }                                            \
    FAIL(fail_local_operand(word, &v, base, ip - 5)); \
  }
  ARITH_LK(L_ADD_LK, +, "+")
  ARITH_LK(L_SUB_LK, -, "-")
  ARITH_LK(L_MUL_LK, *, "*")
  ARITH_LK(L_DIV_LK, /, "/")
#define COMPARE_LK(label, op, word)              \
  label : {                                      \
    const Value& v = base[READ16()];             \
    const double kv = k[READ16()].n;             \
    if (v.tag == Tag::Num) [[likely]] {          \
      const bool r = v.n op kv;                  \
      sp->tag = Tag::Bool;                       \
      sp->bits = 0;                              \
      sp->b = r;                                 \
      ++sp;                                      \
      DISPATCH();                                \
    }                                            \
    FAIL(fail_local_operand(word, &v, base, ip - 5)); \
  }
  COMPARE_LK(L_LT_LK, <, "<")
  COMPARE_LK(L_LE_LK, <=, "<=")
  COMPARE_LK(L_GT_LK, >, ">")
  COMPARE_LK(L_GE_LK, >=, ">=")
#define COMPARE(label, op, word)                               \
  label : {                                                    \
    Value& a = sp[-2];                                         \
    const Value& b = sp[-1];                                   \
    if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {   \
      const bool r = a.n op b.n;                               \
      a.tag = Tag::Bool;                                       \
      a.bits = 0;                                              \
      a.b = r;                                                 \
      --sp;                                                    \
      DISPATCH();                                              \
    }                                                          \
    FAIL(fail_operands(word, a, b));                           \
  }
  COMPARE(L_LT, <, "<")
  COMPARE(L_LE, <=, "<=")
  COMPARE(L_GT, >, ">")
  COMPARE(L_GE, >=, ">=")
L_NOT : {
  Value& a = sp[-1];
  if (a.tag != Tag::Bool) FAIL(fail_unary("operand of 'not' must be true or false, found ", a));
  a.b = !a.b;
  DISPATCH();
}
L_TEST_BOOL:
  if (sp[-1].tag != Tag::Bool) FAIL(fail_unary("operands of 'and' / 'or' must be true or false, found ", sp[-1]));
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
    FAIL(fail_unary("a condition must be true or false, found ", *sp));
  if (!sp->b) ip += off;
  DISPATCH();
}
L_AND : {
  const unsigned off = READ16();
  if (sp[-1].tag != Tag::Bool) FAIL(fail_unary("operands of 'and' must be true or false, found ", sp[-1]));
  if (!sp[-1].b) ip += off;
  else --sp;
  DISPATCH();
}
L_OR : {
  const unsigned off = READ16();
  if (sp[-1].tag != Tag::Bool) FAIL(fail_unary("operands of 'or' must be true or false, found ", sp[-1]));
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
  if (sp[-2].tag != Tag::Num) FAIL(fail_unary("the limit of 'for' must be a number, found ", sp[-2]));
  if (sp[-1].tag != Tag::Num) FAIL(fail_unary("the step of 'for' must be a number, found ", sp[-1]));
  if (sp[-1].n == 0) FAIL(fail_text("the step of 'for' must not be 0"));
  DISPATCH();

// Whether v is within the limit for the step's sign. v never overflows unnoticed: an
// infinite v is never within a (finite) limit, so the check sits on the loop's exit path.
#define FOR_IN(v) (sp[-1].n > 0 ? (v) <= sp[-2].n : (v) >= sp[-2].n)
L_FOR_TEST_L : {
  Value& v = base[READ16()];
  const unsigned off = READ16();
  if (v.tag != Tag::Num) FAIL(fail_loop_variable(v, false));
  if (!FOR_IN(v.n)) ip += off;
  DISPATCH();
}
L_FOR_TEST_G : {
  Value& v = G[gmap[READ16()]];
  const unsigned off = READ16();
  if (v.tag != Tag::Num) FAIL(fail_loop_variable(v, false));
  if (!FOR_IN(v.n)) ip += off;
  DISPATCH();
}
#define FOR_NEXT(label, var)                                       \
  label : {                                                        \
    Value& v = var;                                                \
    const unsigned off = READ16();                                 \
    if (v.tag != Tag::Num) [[unlikely]]                            \
      FAIL(fail_loop_variable(v, true));                           \
    const double before = v.n;                                     \
    v.n += sp[-1].n;                                               \
    if (FOR_IN(v.n)) {                                             \
      STEP();                                                      \
      ip -= off;                                                   \
    } else if (!std::isfinite(v.n)) [[unlikely]] {                 \
      v.n = before;                                                \
      FAIL(fail_loop_overflow(before, sp[-1].n));                  \
    }                                                              \
    DISPATCH();                                                    \
  }
  FOR_NEXT(L_FOR_NEXT_L, base[READ16()])
  FOR_NEXT(L_FOR_NEXT_G, G[gmap[READ16()]])

L_CALL : {
  STEP();
  const unsigned p = READ16();
  const int argc = READ8();
  const std::uint32_t slot = frame->link->pmap[p];
  const Proc& pr = procs[slot];
  if (!pr.fn) [[unlikely]]
    FAIL(fail_no_proc(slot));
  const Function* f = pr.fn.get();
  if (f->arity != argc) [[unlikely]]
    FAIL(fail_arity(f, argc));
  if (frame_count == kMaxFrames) [[unlikely]]
    FAIL(fail_frames());
  Value* nb = sp - argc;
  if (static_cast<std::size_t>(nb - stack.get() + f->num_locals + f->max_stack + 1) > capacity) [[unlikely]] {
    SAVE();
    const auto live = static_cast<std::size_t>(sp - stack.get());
    grow_stack(live - static_cast<std::size_t>(argc) + static_cast<std::size_t>(f->num_locals + f->max_stack + 1), live);
    sp = stack.get() + live;
    base = frame->base;
    nb = sp - argc;
  }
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
    FAIL(fail_no_value(frame->link->pmap[p]));
  DISPATCH();
}
L_RETURN : {
  const long d = READ16();
  if (sp - base != frame->fn->num_locals + d) [[unlikely]]
    FAIL(fail_stack(static_cast<long>(sp - base) - frame->fn->num_locals, d));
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
L_RETURN_NIL : {
  const long d = READ16();
  if (sp - base != frame->fn->num_locals + d) [[unlikely]]
    FAIL(fail_stack(static_cast<long>(sp - base) - frame->fn->num_locals, d));
  drop_range(base, sp);
  base->tag = Tag::Nil;
  sp = base + 1;
}
do_return:
  --frame_count;
  frame = &frames[frame_count - 1];
  ip = frame->ip;
  base = frame->base;
  k = frame->fn->constants.data();
  gmap = frame->link->gmap.data();
  DISPATCH();
L_HALT:
  if (sp - base != frame->fn->num_locals) [[unlikely]]
    FAIL(fail_stack(static_cast<long>(sp - base) - frame->fn->num_locals, 0));
  frame_count = 0;
  drop_range(stack.get(), sp);
  return;

L_PRINT : {
  const int n = READ8();
  HEAVY(sp = op_print(sp, n));
  DISPATCH();
}
L_ACTUATOR : {
  const int n = READ8();
  HEAVY(sp = op_position(sp, false, n));
  DISPATCH();
}
L_JOINT : {
  const int n = READ8();
  HEAVY(sp = op_position(sp, true, n));
  DISPATCH();
}
L_TRANS6:
  HEAVY(sp = op_trans6(sp));
  DISPATCH();
L_TO_ACTUATOR:
  HEAVY(op_convert(sp[-1], kin::Space::Actuator));
  DISPATCH();
L_TO_JOINT:
  HEAVY(op_convert(sp[-1], kin::Space::Joint));
  DISPATCH();
L_TO_TRANS:
  HEAVY(op_convert(sp[-1], kin::Space::Cartesian));
  DISPATCH();
L_INDEX:
  HEAVY(sp = op_index(sp));
  DISPATCH();
L_MATH1 : {
  const unsigned m = READ8();
  HEAVY(op_math1(sp[-1], m));
  DISPATCH();
}
L_ATAN2 : {
  Value& y = sp[-2];
  const Value& x = sp[-1];
  if (y.tag != Tag::Num) FAIL(fail_numbers("atan2() needs two numbers, found ", y));
  if (x.tag != Tag::Num) FAIL(fail_numbers("atan2() needs two numbers, found ", x));
  y.n = kin::rad2deg(std::atan2(y.n, x.n));
  --sp;
  DISPATCH();
}
L_MIN:
L_MAX : {
  const bool is_min = ip[-1] == static_cast<std::uint8_t>(Op::MIN);
  const int n = READ8();
  double r = 0;
  for (int i = 0; i < n; ++i) {
    const Value& a = sp[i - n];
    if (a.tag != Tag::Num) FAIL(fail_numbers(is_min ? "min() needs numbers, found " : "max() needs numbers, found ", a));
    if (i == 0 || (is_min ? a.n < r : a.n > r)) r = a.n;
  }
  sp -= n;
  (sp++)->set_num(r);
  DISPATCH();
}
L_HERE:
  HEAVY(sp = op_here(sp));
  DISPATCH();
#define MODAL(label, field, word)                            \
  label : {                                                  \
    const Value& a = sp[-1];                                 \
    if (a.tag != Tag::Num || !(a.n > 0 && a.n <= 1))         \
      FAIL(fail_modal(word, a));                             \
    modal.field = a.n;                                       \
    --sp;                                                    \
    DISPATCH();                                              \
  }
  MODAL(L_SPEED, speed, "speed")
  MODAL(L_ACCEL, acceleration, "acceleration")
  MODAL(L_DECEL, deceleration, "deceleration")
L_PAYLOAD : {
  const Value& a = sp[-1];
  const double max = robot.info().dynamics ? robot.info().dynamics->payload_max : 0.0;
  if (a.tag != Tag::Num || !(a.n >= 0 && a.n <= max)) FAIL(fail_payload(a, max));
  modal.payload = a.n;
  --sp;
  DISPATCH();
}
L_TOOL : {
  const unsigned m = READ8();
  const Value& a = sp[-1];
  if (a.tag != Tag::Num || !(a.n >= 0)) FAIL(fail_tool(m, a));
  if (m == 0) modal.linear_speed = a.n;                     // in/s; 0: no limit
  else if (m == 1) modal.angular_speed = kin::deg2rad(a.n);  // deg/s → rad/s; 0: no limit
  else modal.blend_zone = a.n;                             // in
  --sp;
  DISPATCH();
}
L_MODE : {
  const unsigned m = READ8();
  const bool on = m & 1;
  switch (static_cast<Mode>(m >> 1)) {
#define MODE(id, name, apply) \
  case Mode::id:              \
    apply;                    \
    break;
#include "builtins.def"
    case Mode::COUNT_: break;
  }
  DISPATCH();
}
L_LOADING : {
  static constexpr kin::LoadingMode kModes[] = {
#define LOADING(id, name, value) value,
#include "builtins.def"
  };
  const unsigned m = READ8();
  if (m < sizeof kModes / sizeof kModes[0]) modal.loading = kModes[m];
  DISPATCH();
}
L_MOVE : {
  const auto kind = static_cast<plan::MotionKind>(READ8());
  const int n = READ8();
  HEAVY(sp = op_move(sp, kind, n));
  DISPATCH();
}
L_MOVE_AXIS : {
  const bool joint = READ8() != 0;
  HEAVY(sp = op_move_axis(sp, joint));
  DISPATCH();
}
L_WAIT:
  HEAVY(sp = op_wait(sp));
  DISPATCH();
L_CARRIAGE:
  HEAVY(sp = op_carriage(sp));
  DISPATCH();
L_SYNC:
  HEAVY(op_sync());
  DISPATCH();
L_SET_OUTPUT : {
  const bool on = READ8() != 0;
  HEAVY(sp = op_io(sp, true, on));
  DISPATCH();
}
L_WAIT_INPUT : {
  const bool on = READ8() != 0;
  HEAVY(sp = op_io(sp, false, on));
  DISPATCH();
}

#undef READ8
#undef READ16
#undef DISPATCH
#undef CHECK_DEPTH
#undef SAVE
#undef STEP
#undef FAIL
#undef HEAVY
#undef ARITH
#undef COMPARE
#undef ARITH_K
#undef COMPARE_K
#undef ARITH_LK
#undef COMPARE_LK
#undef MODAL
#undef FOR_IN
#undef FOR_NEXT
}

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

Vm::Vm(const kin::Robot& robot, Machine& machine, std::ostream& out)
    : impl_(std::make_unique<Impl>(robot, machine, out)) {}
Vm::~Vm() = default;
void Vm::run(const Program& p) { impl_->run(p); }
void Vm::set_limits(const VmLimits& limits) { impl_->limits = limits; }
void Vm::set_io_count(int count) { impl_->io_count = count > 0 ? count : 0; }

}  // namespace ups::lang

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
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <limits>
#include <optional>
#include <sstream>
#include <unordered_map>

#include "internal.hpp"

namespace ups::lang {

namespace {

constexpr int kMaxFrames = 2001;                 // the top level and 2000 nested calls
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
    case Tag::List: {   // item by item; nesting is bounded (kMaxListDepth)
      const auto &x = a.as_list().items, &y = b.as_list().items;
      if (x.size() != y.size()) return false;
      for (std::size_t i = 0; i < x.size(); ++i)
        if (!values_equal(x[i], y[i])) return false;
      return true;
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

/// Lua 5.4's float modulo (luai_nummod): fmod (a - trunc(a/b)*b, exact), then the divisor
/// added when the remainder is not 0 and its sign differs from the divisor's, so the result
/// is a - floor(a/b)*b with the sign of the divisor. (The signs are compared, not m * b < 0,
/// which underflows to -0 for tiny operands: the differential oracle found it.)
///
/// Integral operands below 2^53 (the common case: counters, indices) take the integer
/// remainder instead, which is the same number: both are exact, and a zero remainder keeps
/// fmod's sign, the dividend's. (libm's fmod was half of the time of a loop of `%`.)
inline double floored_mod(double a, double b) {
  if (std::fabs(a) < 0x1p53 && std::fabs(b) < 0x1p53) {
    const auto ia = static_cast<std::int64_t>(a), ib = static_cast<std::int64_t>(b);
    if (static_cast<double>(ia) == a && static_cast<double>(ib) == b && ib != 0) [[likely]] {
      std::int64_t r = ia % ib;
      if (r == 0) return std::copysign(0.0, a);
      if ((r < 0) != (ib < 0)) r += ib;
      return static_cast<double>(r);
    }
  }
  double m = std::fmod(a, b);
  if ((m > 0) ? b < 0 : (m < 0 && b > 0)) m += b;
  return m;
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
  std::optional<kin::Pose> user_frame;   // `frame F`: later Cartesian positions are given in F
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
  /// A string of n bytes made by the program, to be written (chars()): charged to its memory
  /// and, for a long one, to its steps (a long copy counts as what it costs).
  StrObj* make_str(std::size_t n) {
    const std::size_t bytes = sizeof(StrObj) + n + 1;
    reserve_memory(bytes);   // nothing is made beyond the budget
    charge_steps(static_cast<long>(n / VmLimits::kBytesPerStep));
    return const_cast<StrObj*>(account(StrObj::make(n), bytes));
  }
  Value new_str(std::string_view s) {
    StrObj* o = make_str(s.size());
    Value v = Value::obj(Tag::Str, o);   // owns o from here on, whatever fails
    copy_polled(o->chars(), s.data(), s.size());
    return v;
  }
  /// A list made by the program, with room for `capacity` items (charged to its memory).
  Value new_list(std::size_t capacity) {
    check_list_size(capacity);
    const std::size_t bytes = sizeof(ListObj) + capacity * sizeof(Value);
    reserve_memory(bytes);
    auto* l = new ListObj;
    Value v = Value::list(l);
    l->items.reserve(capacity);
    account(l, bytes);
    return v;
  }
  ListObj& list_of(Value& v) { return *const_cast<ListObj*>(&v.as_list()); }
  /// Room for `capacity` items in a list the program made (the growth charged to its memory).
  void grow_list(ListObj& l, std::size_t capacity) {
    if (capacity <= l.items.capacity()) return;
    check_list_size(capacity);
    const std::size_t extra = (capacity - l.items.capacity()) * sizeof(Value);
    reserve_memory(extra);
    l.items.reserve(capacity);
    l.bytes += extra;
    if (l.account) l.account->used += extra;
  }
  /// Copies `n` bytes in pieces, polling the interrupt between them, so that a stop waits
  /// for no copy longer than kCopyPiece bytes (a millisecond, or tens of them where the
  /// machine faults its pages in slowly), however long the strings the memory budget allows.
  void copy_polled(char* to, const char* from, std::size_t n) {
    constexpr std::size_t kCopyPiece = std::size_t{1} << 20;
    for (std::size_t at = 0; at < n; at += kCopyPiece) {
      if (at > 0 && limits.interrupt && limits.interrupt->load(std::memory_order_relaxed)) step_check();
      std::memcpy(to + at, from + at, std::min(kCopyPiece, n - at));
    }
  }
  /// The text of v (as str() writes it) at the end of s, refused as soon as s would hold more
  /// than the memory budget has left: the text is a value too, and a list may hold one long
  /// string many times over (its text far beyond the budget, and made before it is charged).
  void text_into(const Value& v, std::string& s) {
    if (limits.max_memory == 0) {
      append_text(robot, v, s);
      return;
    }
    const std::size_t left = limits.max_memory - std::min(limits.max_memory, memory.used + sizeof(StrObj) + 1);
    std::size_t reached = 0;
    if (!append_text_within(robot, v, s, left, reached)) [[unlikely]]
      fail_memory_text(reached);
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
    // Innermost first; of a deep stack the 10 innermost and the 10 outermost calls (the last
    // one names the top-level line that started it all), the ones between counted.
    constexpr int kEnds = 10;
    const int calls = frame_count - 1;
    for (int i = frame_count - 1; i >= 1; --i) {
      const int from_top = frame_count - 1 - i;   // 0: innermost
      if (calls > 2 * kEnds + 1 && from_top == kEnds) {
        const int skipped = calls - 2 * kEnds;
        d.call_stack.push_back("... " + std::to_string(skipped) + " more calls ...");
        i -= skipped - 1;
        continue;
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
  UPS_COLD void fail_memory_text(std::size_t bytes) {
    auto mib = [](std::size_t b) { return short_number(static_cast<double>(b) / (1024.0 * 1024.0)) + " MiB"; };
    fail("out of memory: a text of at least " + mib(bytes) + " would take the program's values beyond " +
         mib(limits.max_memory) + " (" + mib(memory.used) + " in use; the limit is --memory-limit)");
  }
  UPS_COLD void fail_operands(const char* op, const Value& a, const Value& b) {
    fail(std::string("operands of '") + op + "' must be numbers, found " + what_of(a, b));
  }
  UPS_COLD void fail_operand_k(const char* op, const Value& a) {
    fail(std::string("operands of '") + op + "' must be numbers, found " + describe(a) + " and a number");
  }
  UPS_COLD void fail_add(const Value& a, const Value& b) {
    fail("operands of '+' must be two numbers, a string and any value, or two lists, found " + what_of(a, b));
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
    fail("too many nested procedure calls (more than " + std::to_string(kMaxFrames - 1) + "): runaway recursion?");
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
  UPS_COLD void fail_clamp(double lo, double hi) {
    fail("clamp(x, lo, hi) needs lo <= hi, found " + format_shortest(lo) + " and " + format_shortest(hi));
  }
  UPS_COLD void fail_pow(double a, double b, double r) {
    if (std::isnan(r))
      fail("arithmetic error: " + short_number(a) + " ^ " + short_number(b) +
           " is not a real number (a negative number to a fractional power)");
    fail("arithmetic overflow: " + short_number(a) + " ^ " + short_number(b) + " is beyond the largest number (about 1.8e308)");
  }
  UPS_COLD void fail_stack(long got, long expected) {
    fail("internal error: the stack holds " + std::to_string(got) + " values above the locals here, the compiler "
         "recorded " + std::to_string(expected) + " (the program is stopped before it can go wrong)");
  }
#undef UPS_COLD

  // ---- helpers --------------------------------------------------------------------
  [[gnu::noinline]] void frame_reset() { user_frame.reset(); }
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
    // A pose of the program is of the tool's TCP (`tool`), given in the frame (`frame`):
    // the robot's maps are of the description's TCP in the base frame.
    const std::optional<kin::Pose> tcp = plan::tool_offset(robot, modal);
    if (to == kin::Space::Cartesian) {
      r = robot.to_pose(p, out.pose);
      if (tcp) out.pose = out.pose * *tcp;
      if (user_frame) out.pose = user_frame->inverse(Eigen::Isometry) * out.pose;
    } else {
      const kin::Vec from = conversion_seed();
      out.values.resize(to == kin::Space::Actuator ? robot.num_actuators() : robot.num_joints());
      kin::Position in = p;
      if (in.space == kin::Space::Cartesian) {
        if (user_frame) in.pose = *user_frame * in.pose;
        if (tcp) in.pose = in.pose * tcp->inverse(Eigen::Isometry);
      }
      r = to == kin::Space::Actuator ? robot.to_actuator(in, from, inverse_options(), out.values)
                                     : robot.to_joint(in, from, inverse_options(), out.values);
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
  // a + b when they are not two numbers: a string on either side joins the other's text
  // (str()), two lists join into one; anything else is an error.
  UPS_HEAVY Value* op_add(Value* sp) {
    Value& a = sp[-2];
    const Value& b = sp[-1];
    if (a.tag == Tag::Str && b.tag == Tag::Str) {   // two strings: one allocation
      const std::string_view x = a.as_str(), y = b.as_str();
      StrObj* o = make_str(x.size() + y.size());
      Value joined = Value::obj(Tag::Str, o);
      copy_polled(o->chars(), x.data(), x.size());
      copy_polled(o->chars() + x.size(), y.data(), y.size());
      put(a, std::move(joined));
    } else if (a.tag == Tag::Str || b.tag == Tag::Str) {
      std::string s;
      text_into(a, s);
      text_into(b, s);
      put(a, new_str(s));
    } else if (a.tag == Tag::List && b.tag == Tag::List) {
      join_lists(a, b);
    } else {
      fail_add(a, b);
    }
    drop(--sp);
    return sp;
  }
  /// a + constant number k, a not a number.
  UPS_HEAVY void op_add_k(Value& a, double k) {
    if (a.tag != Tag::Str) fail_operand_k("+", a);
    std::string s(a.as_str());
    s += format_shortest(k);
    put(a, new_str(s));
  }
  /// v1 + ... + vn, left to right, as a chain of ADDs would give it; once a string is in,
  /// the text of everything after it is joined in one buffer.
  UPS_HEAVY Value* op_addn(Value* sp, int n) {
    Value* v = sp - n;
    Value& acc = v[0];
    for (int i = 1; i < n; ++i) {
      Value& b = v[i];
      if (acc.tag == Tag::Num && b.tag == Tag::Num) {
        const double r = acc.n + b.n;
        if (!std::isfinite(r)) fail_overflow("+", acc.n, b.n);
        acc.n = r;
        continue;
      }
      if (acc.tag == Tag::Str || b.tag == Tag::Str) {
        if (acc.tag == Tag::Str) {   // strings only, the common case: one allocation, no copy
          std::size_t total = acc.as_str().size();
          int j = i;
          for (; j < n && v[j].tag == Tag::Str; ++j) total += v[j].as_str().size();
          if (j == n) {
            StrObj* o = make_str(total);
            Value joined = Value::obj(Tag::Str, o);
            char* at = o->chars();
            for (int q = 0; q < n; ++q) {   // (acc is a string only from the start: i is 1)
              const std::string_view piece = v[q].as_str();
              copy_polled(at, piece.data(), piece.size());
              at += piece.size();
            }
            put(acc, std::move(joined));
            break;
          }
        }
        std::size_t size = acc.tag == Tag::Str ? acc.as_str().size() : 24;
        for (int j = i; j < n; ++j) size += v[j].tag == Tag::Str ? v[j].as_str().size() : 24;
        std::string s;
        s.reserve(size);
        text_into(acc, s);
        for (int j = i; j < n; ++j) text_into(v[j], s);
        put(acc, new_str(s));
        break;
      }
      if (acc.tag == Tag::List && b.tag == Tag::List) {
        join_lists(acc, b);
        continue;
      }
      fail_add(acc, b);
    }
    drop_range(v + 1, sp);
    return v + 1;
  }
  void join_lists(Value& a, const Value& b) {
    const auto &x = a.as_list(), &y = b.as_list();
    Value made = new_list(x.items.size() + y.items.size());
    ListObj* l = &list_of(made);
    l->items.append(x.items.begin(), x.items.end());
    l->items.append(y.items.begin(), y.items.end());
    l->depth = std::max(x.depth, y.depth);
    put(a, std::move(made));
  }
  /// a OP constant into a local when a is not a number: a string + number joins, else the
  /// operator's error.
  UPS_HEAVY Value* op_ks(Value* sp, double kv, Value& dst, const char* word) {
    if (word[0] != '+') fail_operand_k(word, sp[-1]);
    op_add_k(sp[-1], kv);
    put(dst, std::move(sp[-1]));
    drop(--sp);
    return sp;
  }
  /// local OP top when they are not two numbers: the local goes below the top, then the
  /// operator's own slow path (strings and lists for +, poses for *, else the error).
  UPS_HEAVY Value* op_lx(Value* sp, const Value& local, Op op) {
    sp->tag = sp[-1].tag;   // the top moves up one slot (a bitwise move)
    sp->bits = sp[-1].bits;
    sp[-1].tag = Tag::Undef;
    push_copy(--sp, local);   // sp[-1] := local, sp back one above the moved top
    ++sp;
    switch (op) {
      case Op::ADD: return op_add(sp);
      case Op::MUL: return op_mul(sp);
      default: fail_operands(op == Op::SUB ? "-" : "/", sp[-2], sp[-1]);
    }
  }
  UPS_HEAVY Value* op_mul(Value* sp) {
    Value& a = sp[-2];
    const Value& b = sp[-1];
    if (a.tag == Tag::Pos && b.tag == Tag::Pos && a.as_pos().space == kin::Space::Cartesian &&
        b.as_pos().space == kin::Space::Cartesian) {
      const kin::Pose T = a.as_pos().pose * b.as_pos().pose;
      put(a, new_pos(kin::Position::trans(T)));
      drop(--sp);
      return sp;
    }
    if (a.tag == Tag::Pos || b.tag == Tag::Pos)
      fail("'*' of positions composes two trans positions (A * B), found " + what_of(a, b) +
           " (convert with trans(P) first)");
    fail_operands("*", a, b);
  }
  void check_list_size(std::size_t n) {
    if (n > kMaxListItems) [[unlikely]]
      fail_list_size(n);
  }
  UPS_HEAVY [[noreturn]] [[gnu::cold]] void fail_list_size(std::size_t n) {
    fail("a list of " + std::to_string(n) + " values: lists hold at most " + std::to_string(kMaxListItems) + " values");
  }
  static int depth_of(const Value& v) { return v.tag == Tag::List ? v.as_list().depth : 0; }
  UPS_HEAVY Value* op_list(Value* sp, int n) {
    Value made = new_list(static_cast<std::size_t>(n));   // owns the list from here on, whatever fails
    ListObj* l = &list_of(made);
    l->items.resize_empty(static_cast<std::size_t>(n));
    int depth = 0;
    for (int i = 0; i < n; ++i) depth = std::max(depth, depth_of(sp[i - n]));
    if (depth + 1 > kMaxListDepth)
      fail("lists nested more than " + std::to_string(kMaxListDepth) + " deep");
    l->depth = depth + 1;
    for (int i = 0; i < n; ++i) {   // a bitwise move off the stack
      Value& from = sp[i - n];
      l->items[static_cast<std::size_t>(i)].tag = from.tag;
      l->items[static_cast<std::size_t>(i)].bits = from.bits;
      from.tag = Tag::Undef;
    }
    sp -= n;
    sp->tag = made.tag;
    sp->bits = made.bits;
    made.tag = Tag::Undef;
    return sp + 1;
  }
  /// The list in variable `var`, ready to be changed: its own copy when anyone else holds it.
  ListObj& own_list(Value& var, const std::string& name, const char* what) {
    if (var.tag == Tag::Undef) fail_unset(name);
    if (var.tag == Tag::Pos)
      fail(std::string(what) + ": positions cannot be changed in place: build a new one (e.g. P = actuator(...))");
    if (var.tag != Tag::List) fail(std::string(what) + " needs a list, found " + describe(var) + " in '" + name + "'");
    if (var.o->rc > 1) {   // copy on write
      Value copy = new_list(var.as_list().items.size());
      ListObj* l = &list_of(copy);
      l->items.append(var.as_list().items.begin(), var.as_list().items.end());
      l->depth = var.as_list().depth;
      put(var, std::move(copy));
    }
    return *const_cast<ListObj*>(&var.as_list());
  }
  UPS_HEAVY Value* op_set_index(Value* sp, Value& var, const std::string& name) {
    ListObj& l = own_list(var, name, "NAME[i] = v");
    const int n = static_cast<int>(l.items.size());
    const int i = whole(sp[-2], "index", 1, std::max(n, 1),
                        "the list '" + name + "' has " + std::to_string(n) + (n == 1 ? " value" : " values") +
                            (n ? " (1 to " + std::to_string(n) + ")" : "") + "; append adds one") - 1;
    if (i >= n) fail("index 1 is out of range: the list '" + name + "' is empty; append adds a value");
    const int depth = depth_of(sp[-1]) + 1;
    if (depth > kMaxListDepth) fail("lists nested more than " + std::to_string(kMaxListDepth) + " deep");
    l.depth = std::max(l.depth, depth);
    l.items[static_cast<std::size_t>(i)] = std::move(sp[-1]);
    drop_range(sp - 2, sp);
    return sp - 2;
  }
  UPS_HEAVY Value* op_append(Value* sp, Value& var, const std::string& name) {
    ListObj& l = own_list(var, name, "append");
    check_list_size(l.items.size() + 1);
    if (l.items.size() == l.items.capacity())   // room for twice as many, charged to the program
      grow_list(l, std::min(kMaxListItems, std::max<std::size_t>(4, 2 * l.items.capacity())));
    const int depth = depth_of(sp[-1]) + 1;
    if (depth > kMaxListDepth) fail("lists nested more than " + std::to_string(kMaxListDepth) + " deep");
    l.depth = std::max(l.depth, depth);
    l.items.push_back(std::move(sp[-1]));
    drop(sp - 1);
    return sp - 1;
  }
  UPS_HEAVY void op_len(Value& a) {
    double n;
    if (a.tag == Tag::List) n = static_cast<double>(a.as_list().items.size());
    else if (a.tag == Tag::Str) n = static_cast<double>(a.as_str().size());
    else fail("len() needs a list or a string, found " + describe(a));
    put(a, Value::num(n));
  }
  UPS_HEAVY void op_str(Value& a) {
    if (a.tag == Tag::Str) return;
    std::string s;
    text_into(a, s);
    put(a, new_str(s));
  }
  UPS_HEAVY Value* op_format(Value* sp, int n);
  UPS_HEAVY void fail_for_in(const Value& v) { fail("'for ... in' goes through a list, found " + describe(v)); }
  const kin::Pose& pose(const Value& v, const char* what) {
    if (v.tag != Tag::Pos || v.as_pos().space != kin::Space::Cartesian)
      fail(std::string(what) + " needs a trans position, found " + describe(v) +
           (v.tag == Tag::Pos ? " (convert it with trans(P))" : ""));
    return v.as_pos().pose;
  }
  UPS_HEAVY void op_inv(Value& a) { put(a, new_pos(kin::Position::trans(pose(a, "inv()").inverse(Eigen::Isometry)))); }
  double coordinate(const Value& v, const char* what) {
    if (v.tag != Tag::Num) fail(std::string(what) + " needs numbers, found " + describe(v));
    return v.n;
  }
  UPS_HEAVY Value* op_offset(Value* sp, bool tool) {
    const int n = tool ? 7 : 4;
    Value* a = sp - n;
    const char* what = tool ? "reltool(P, vect(dx, dy, dz), rxyz(a, b, c))" : "offset(P, vect(dx, dy, dz))";
    kin::Pose T = pose(a[0], tool ? "reltool()" : "offset()");
    const Eigen::Vector3d d(coordinate(a[1], what), coordinate(a[2], what), coordinate(a[3], what));
    if (!tool) {
      T.translation() += d;   // in the base frame (of the frame the pose is given in)
    } else {
      double r[3];
      for (int i = 0; i < 3; ++i) {
        r[i] = kin::deg2rad(coordinate(a[4 + i], what));
        if (!std::isfinite(r[i])) fail(std::string(what) + ": an angle that overflows when converted to radians");
      }
      kin::Pose M = kin::Pose::Identity();   // in the pose's own frame: moved by d, then turned
      M.linear() = kin::rxyz(r[0], r[1], r[2]);
      M.translation() = d;
      T = T * M;
    }
    if (!T.matrix().allFinite()) fail(std::string(what) + ": the result is not a finite position");
    Value made = new_pos(kin::Position::trans(T));
    drop_range(a, sp);
    a[0] = std::move(made);
    return a + 1;
  }
  UPS_HEAVY Value* op_frame(Value* sp, bool tool) {
    const kin::Pose& T = pose(sp[-1], tool ? "tool" : "frame");
    if (!T.matrix().allFinite()) fail(std::string(tool ? "tool" : "frame") + ": a pose that is not finite");
    if (tool) modal.tool = T;
    else user_frame = T;
    drop(sp - 1);
    return sp - 1;
  }
  UPS_HEAVY Value* op_io_value(Value* sp, bool input) {
    const char* what = input ? "input" : "output";
    const int hi = io_count > 0 ? io_count : 1 << 30;
    const int n = whole(sp[-1], input ? "input number" : "output number", 1, hi, io_hint(what));
    const SourceLoc loc = here_loc();
    const bool on = input ? machine_call([&] { return machine.input(n, loc); })
                          : machine_call([&] { return machine.output(n, loc); });
    sp[-1].set_bool(on);
    return sp;
  }
  UPS_HEAVY Value* op_wait_input_t(Value* sp, unsigned m) {
    const int hi = io_count > 0 ? io_count : 1 << 30;
    const int n = whole(sp[-2], "input number", 1, hi, io_hint("input"));
    const double t = number(sp[-1], "the timeout");
    if (!(t >= 0)) fail("a timeout of 0 seconds or more, found " + format_number(t));
    const bool on = m & 1;
    const SourceLoc loc = here_loc();
    const bool came = machine_call([&] { return machine.wait_input_for(n, on, t, loc); });
    if (!came && (m & 2))
      fail("input " + std::to_string(n) + " did not turn " + (on ? "on" : "off") + " within " + format_shortest(t) +
           " s (wait input ... timeout)");
    drop(sp - 1);
    sp[-2].set_bool(came);
    return sp - 1;
  }
  UPS_HEAVY Value* op_pulse(Value* sp) {
    const int hi = io_count > 0 ? io_count : 1 << 30;
    const int n = whole(sp[-2], "output number", 1, hi, io_hint("output"));
    const double t = number(sp[-1], "the pulse's length");
    if (!(t >= 0)) fail("a pulse of 0 seconds or more, found " + format_number(t));
    const SourceLoc loc = here_loc();
    machine_call([&] { machine.pulse_output(n, t, loc); });
    sp -= 2;
    return sp;
  }
  /// a == b for two lists, item by item, its work counted as steps (16 items a step), so that
  /// comparing lists that share their items (64 levels of [a, a] hold 2^64 items) ends at the
  /// step budget or a stop, at its line, as a loop would.
  bool lists_equal(const Value& a, const Value& b, std::size_t& work) {
    const auto &x = a.as_list().items, &y = b.as_list().items;
    if (x.size() != y.size()) return false;
    for (std::size_t i = 0; i < x.size(); ++i) {
      if ((++work & 4095) == 0) charge_steps(256);
      const Value &p = x[i], &q = y[i];
      if (p.tag == Tag::List && q.tag == Tag::List) {
        if (!lists_equal(p, q, work)) return false;   // nesting is bounded (kMaxListDepth)
      } else if (!values_equal(p, q)) {
        return false;
      }
    }
    return true;
  }
  UPS_HEAVY bool op_lists_equal(const Value& a, const Value& b) {
    std::size_t work = 0;
    return lists_equal(a, b, work);
  }
  UPS_HEAVY Value* op_print(Value* sp, int n) {
    std::string line;
    for (int i = 0; i < n; ++i) {
      if (i) line += ' ';
      text_into(sp[i - n], line);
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
    if (sp[-2].tag == Tag::List) {
      const auto& items = sp[-2].as_list().items;
      const int n = static_cast<int>(items.size());
      if (n == 0 && sp[-1].tag == Tag::Num) fail("index " + format_shortest(sp[-1].n) + " is out of range: the list is empty");
      const int i = whole(sp[-1], "index", 1, n, "the list has " + std::to_string(n) + (n == 1 ? " value" : " values") +
                                                    " (1 to " + std::to_string(n) + ")") - 1;
      Value item = items[static_cast<std::size_t>(i)];
      put(sp[-2], std::move(item));
      drop(--sp);
      return sp;
    }
    if (sp[-2].tag != Tag::Pos)
      fail("[i] needs a list or a position, found " + describe(sp[-2]));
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
      kin::Position& p = cmd.points.back();
      if (user_frame && p.space == kin::Space::Cartesian) p.pose = *user_frame * p.pose;   // given in the frame
      if (!finite_position(p)) fail(word + ": a target that is not a finite number");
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

// format(f, v1, ...): the conversions of C's printf that Lua 5.4's string.format takes, with
// its rules, each checked before anything is formatted: %d %i (a whole number; flags -+0 and
// space), %o %x %X (a whole number; flags -#0), %e %E %f %F %g %G (flags -+ #0), %s (any
// value as str() writes it; flag -), %% — a width and a precision of at most two digits each.
// Anything else, a value of the wrong kind, or a count of values other than the format's, is
// an error at the call: snprintf only ever sees a format it can take.
Value* Vm::Impl::op_format(Value* sp, int n) {
  Value* a = sp - n;
  if (a[0].tag != Tag::Str) fail("format() needs a format string first, found " + describe(a[0]));
  const std::string f(a[0].as_str());
  auto quoted = [&] { return "\"" + (f.size() > 40 ? f.substr(0, 40) + "..." : f) + "\""; };
  std::string out;
  int next = 1;
  char buf[512];
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (f[i] != '%') {
      out += f[i];
      continue;
    }
    const std::size_t start = i++;
    if (i < f.size() && f[i] == '%') {
      out += '%';
      continue;
    }
    std::size_t j = i;
    while (j < f.size() && std::strchr("-+ #0", f[j]) && f[j] != '\0') ++j;
    const std::string flags = f.substr(i, j - i);
    auto two_digits = [&](std::size_t& k) {
      const std::size_t from = k;
      while (k < f.size() && k - from < 3 && f[k] >= '0' && f[k] <= '9') ++k;
      return k - from;
    };
    const std::size_t width = (j < f.size() && f[j] != '0') ? two_digits(j) : 0;
    bool has_precision = false;
    std::size_t precision = 0, precision_digits = 0;
    if (j < f.size() && f[j] == '.') {
      ++j;
      has_precision = true;
      const std::size_t from = j;
      precision_digits = two_digits(j);
      if (precision_digits > 0 && precision_digits <= 2) precision = static_cast<std::size_t>(std::stoi(f.substr(from, precision_digits)));
    }
    const std::string spec = f.substr(start, j + 1 - start);
    if (j >= f.size()) fail("format(): the conversion '" + f.substr(start) + "' in " + quoted() + " has no letter");
    const char conv = f[j];
    const char* allowed = nullptr;
    bool integer = false, floating = false;
    switch (conv) {
      case 'd': case 'i': allowed = "-+0 "; integer = true; break;
      case 'o': case 'x': case 'X': allowed = "-#0"; integer = true; break;
      case 'e': case 'E': case 'f': case 'F': case 'g': case 'G': allowed = "-+ #0"; floating = true; break;
      case 's': allowed = "-"; break;
      default: break;
    }
    bool ok = allowed && width <= 2 && precision_digits <= 2;
    for (char c : flags) ok = ok && std::strchr(allowed, c);
    if (!ok)
      fail("format(): '" + spec + "' in " + quoted() +
           " is not a conversion format() takes (%d %i %o %x %X %e %E %f %F %g %G %s %%, flags -+ #0, width and "
           "precision of at most 2 digits)");
    if (next >= n)
      fail("format(): " + quoted() + " needs a value for '" + spec + "', found " + std::to_string(n - 1) +
           (n - 1 == 1 ? " value" : " values"));
    const Value& v = a[next++];
    std::string c_spec = spec;
    int len = 0;
    if (integer) {
      if (v.tag != Tag::Num) fail("format(): '" + spec + "' needs a number, found " + describe(v));
      if (v.n != std::floor(v.n) || !(v.n >= -9223372036854775808.0 && v.n < 9223372036854775808.0))
        fail("format(): '" + spec + "' needs a whole number, found " + format_shortest(v.n));
      c_spec.insert(c_spec.size() - 1, "ll");
      len = std::snprintf(buf, sizeof buf, c_spec.c_str(), static_cast<long long>(v.n));
    } else if (floating) {
      if (v.tag != Tag::Num) fail("format(): '" + spec + "' needs a number, found " + describe(v));
      len = std::snprintf(buf, sizeof buf, c_spec.c_str(), v.n);
    } else {
      // %s by hand (a text may hold any byte): the precision cuts it, the width pads it
      std::string text;
      text_into(v, text);
      if (has_precision && text.size() > precision) text.resize(precision);
      const std::size_t w = width ? static_cast<std::size_t>(std::stoi(spec.substr(1 + flags.size(), width))) : 0;
      if (text.size() < w) {
        if (flags.find('-') != std::string::npos) text.append(w - text.size(), ' ');
        else text.insert(0, w - text.size(), ' ');
      }
      out += text;
      reserve_memory(out.size());
      i = j;
      continue;
    }
    if (len < 0 || static_cast<std::size_t>(len) >= sizeof buf) fail("format(): '" + spec + "' gives more than 511 characters");
    out.append(buf, static_cast<std::size_t>(len));
    reserve_memory(out.size());
    i = j;
  }
  if (next < n)
    fail("format(): " + quoted() + " has " + std::to_string(next - 1) + (next - 1 == 1 ? " conversion" : " conversions") +
         ", found " + std::to_string(n - 1) + (n - 1 == 1 ? " value" : " values"));
  Value made = new_str(out);
  drop_range(a, sp);
  a[0] = std::move(made);
  return a + 1;
}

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
  HEAVY(sp = op_add(sp));   // strings, lists, or an error
  DISPATCH();
}
L_ADDN : {
  const int n = READ8();
  {
    // Numbers only (a sum of terms): summed here. The operands are finite, so a partial sum
    // that overflows stays infinite to the end; then op_addn sums again and names the step.
    Value* v = sp - n;
    double r = -0.0;   // the additive identity of IEEE 754 (0.0 would turn a sum of -0s into +0)
    int i = 0;
    for (; i < n && v[i].tag == Tag::Num; ++i) r += v[i].n;
    if (i == n && std::isfinite(r)) [[likely]] {
      v[0].n = r;
      sp = v + 1;   // numbers hold nothing to drop
      DISPATCH();
    }
  }
  HEAVY(sp = op_addn(sp, n));
  DISPATCH();
}
  ARITH(L_SUB, -, "-")
L_MUL : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    const double r = a.n * b.n;
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("*", a.n, b.n));
    a.n = r;
    --sp;
    DISPATCH();
  }
  HEAVY(sp = op_mul(sp));   // poses, or an error
  DISPATCH();
}
// a % b (floored) and a // b, as Lua 5.4 computes them on floats; b = 0 is an error.
L_MOD : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    if (b.n == 0) [[unlikely]]
      FAIL(fail_text("modulo by zero"));
    a.n = floored_mod(a.n, b.n);
    --sp;
    DISPATCH();
  }
  FAIL(fail_operands("%", a, b));
}
L_IDIV : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    if (b.n == 0) [[unlikely]]
      FAIL(fail_text("division by zero"));
    const double r = std::floor(a.n / b.n);
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("//", a.n, b.n));
    a.n = r;
    --sp;
    DISPATCH();
  }
  FAIL(fail_operands("//", a, b));
}
L_POW : {
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    // x ^ 2 is x·x, as Lua 5.4 computes it (luai_numpow): libm's pow is within an ulp, not
    // correctly rounded, and 96.03 ^ 2 would print 9221.760900000001 against x·x's 9221.7609.
    const double r = b.n == 2 ? a.n * a.n : std::pow(a.n, b.n);
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_pow(a.n, b.n, r));
    a.n = r;
    --sp;
    DISPATCH();
  }
  FAIL(fail_operands("^", a, b));
}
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
// local OP top: the local is read in place as the left operand.
#define ARITH_LX(label, op, word, code)                              \
  label : {                                                          \
    const Value& v = base[READ16()];                                 \
    Value& b = sp[-1];                                               \
    if (v.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {         \
      const double r = v.n op b.n;                                   \
      if (!std::isfinite(r)) [[unlikely]]                            \
        FAIL(fail_overflow(word, v.n, b.n));                         \
      b.n = r;                                                       \
      DISPATCH();                                                    \
    }                                                                \
    if (v.tag == Tag::Undef) [[unlikely]]                            \
      FAIL(fail_local_operand(word, &v, base, ip - 3));              \
    HEAVY(sp = op_lx(sp, v, code));                                  \
    DISPATCH();                                                      \
  }
  ARITH_LX(L_ADD_LX, +, "+", Op::ADD)
  ARITH_LX(L_SUB_LX, -, "-", Op::SUB)
  ARITH_LX(L_MUL_LX, *, "*", Op::MUL)
L_DIV_LX : {
  const Value& v = base[READ16()];
  Value& b = sp[-1];
  if (v.tag == Tag::Num && b.tag == Tag::Num) [[likely]] {
    if (b.n == 0) FAIL(fail_text("division by zero"));
    const double r = v.n / b.n;
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("/", v.n, b.n));
    b.n = r;
    DISPATCH();
  }
  if (v.tag == Tag::Undef) [[unlikely]]
    FAIL(fail_local_operand("/", &v, base, ip - 3));
  HEAVY(sp = op_lx(sp, v, Op::DIV));
  DISPATCH();
}
#undef ARITH_LX
L_NEG : {
  Value& a = sp[-1];
  if (a.tag != Tag::Num) FAIL(fail_unary("operand of unary '-' must be a number, found ", a));
  a.n = -a.n;
  DISPATCH();
}
L_EQ : {
  bool r;
  if (sp[-2].tag == Tag::List && sp[-1].tag == Tag::List) [[unlikely]]
    HEAVY(r = op_lists_equal(sp[-2], sp[-1]));
  else
    r = values_equal(sp[-2], sp[-1]);
  sp[-2].set_bool(r);
  drop(--sp);
  DISPATCH();
}
L_NE : {
  bool r;
  if (sp[-2].tag == Tag::List && sp[-1].tag == Tag::List) [[unlikely]]
    HEAVY(r = !op_lists_equal(sp[-2], sp[-1]));
  else
    r = !values_equal(sp[-2], sp[-1]);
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
L_ADD_K : {
  Value& a = sp[-1];
  const double kv = k[READ16()].n;
  if (a.tag == Tag::Num) [[likely]] {
    const double r = a.n + kv;
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("+", a.n, kv));
    a.n = r;
    DISPATCH();
  }
  HEAVY(op_add_k(a, kv));   // a string, or an error
  DISPATCH();
}
// a OP constant into local l: the sum is stored, not pushed.
#define ARITH_KS(label, op, word)                \
  label : {                                      \
    Value& a = sp[-1];                           \
    const double kv = k[READ16()].n;             \
    Value& dst = base[READ16()];                 \
    if (a.tag == Tag::Num) [[likely]] {          \
      const double r = a.n op kv;                \
      if (!std::isfinite(r)) [[unlikely]]        \
        FAIL(fail_overflow(word, a.n, kv));      \
      if (dst.heap()) [[unlikely]]               \
        dst.release();                           \
      dst.tag = Tag::Num;                        \
      dst.n = r;                                 \
      --sp;                                      \
      DISPATCH();                                \
    }                                            \
    HEAVY(sp = op_ks(sp, kv, dst, word));        \
    DISPATCH();                                  \
  }
  ARITH_KS(L_ADD_KS, +, "+")
  ARITH_KS(L_SUB_KS, -, "-")
  ARITH_KS(L_MUL_KS, *, "*")
  ARITH_KS(L_DIV_KS, /, "/")
#undef ARITH_KS
  ARITH_K(L_SUB_K, -, "-")
  ARITH_K(L_MUL_K, *, "*")
  ARITH_K(L_DIV_K, /, "/")
L_MOD_K : {
  Value& a = sp[-1];
  const double kv = k[READ16()].n;
  if (a.tag == Tag::Num) [[likely]] {
    a.n = floored_mod(a.n, kv);
    DISPATCH();
  }
  FAIL(fail_operand_k("%", a));
}
L_IDIV_K : {
  Value& a = sp[-1];
  const double kv = k[READ16()].n;
  if (a.tag == Tag::Num) [[likely]] {
    const double r = std::floor(a.n / kv);
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("//", a.n, kv));
    a.n = r;
    DISPATCH();
  }
  FAIL(fail_operand_k("//", a));
}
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
L_ADD_LK : {
  const Value& v = base[READ16()];
  const double kv = k[READ16()].n;
  if (v.tag == Tag::Num) [[likely]] {
    const double r = v.n + kv;
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("+", v.n, kv));
    sp->tag = Tag::Num;
    sp->n = r;
    ++sp;
    DISPATCH();
  }
  if (v.tag == Tag::Str) {   // a string joins the number's text
    push_copy(sp, v);
    HEAVY(op_add_k(sp[-1], kv));
    DISPATCH();
  }
  FAIL(fail_local_operand("+", &v, base, ip - 5));
}
  ARITH_LK(L_SUB_LK, -, "-")
  ARITH_LK(L_MUL_LK, *, "*")
  ARITH_LK(L_DIV_LK, /, "/")
L_MOD_LK : {
  const Value& v = base[READ16()];
  const double kv = k[READ16()].n;
  if (v.tag == Tag::Num) [[likely]] {
    sp->tag = Tag::Num;
    sp->n = floored_mod(v.n, kv);
    ++sp;
    DISPATCH();
  }
  FAIL(fail_local_operand("%", &v, base, ip - 5));
}
L_IDIV_LK : {
  const Value& v = base[READ16()];
  const double kv = k[READ16()].n;
  if (v.tag == Tag::Num) [[likely]] {
    const double r = std::floor(v.n / kv);
    if (!std::isfinite(r)) [[unlikely]]
      FAIL(fail_overflow("//", v.n, kv));
    sp->tag = Tag::Num;
    sp->n = r;
    ++sp;
    DISPATCH();
  }
  FAIL(fail_local_operand("//", &v, base, ip - 5));
}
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

L_FOR_IN_PREP:
  if (sp[-1].tag != Tag::List) [[unlikely]]
    FAIL(fail_for_in(sp[-1]));
  (sp++)->set_num(0);
  DISPATCH();
// The hidden counter counts the items done; past the last, the loop ends.
#define FOR_ITER(label, var)                                          \
  label : {                                                           \
    Value& v = var;                                                   \
    const unsigned off = READ16();                                    \
    const auto& items = sp[-2].as_list().items;                       \
    const double i = sp[-1].n;                                        \
    if (i >= static_cast<double>(items.size())) {                     \
      ip += off;                                                      \
      DISPATCH();                                                     \
    }                                                                 \
    sp[-1].n = i + 1;                                                 \
    const Value& item = items[static_cast<std::size_t>(i)];          \
    if (item.heap()) ++item.o->rc;                                    \
    if (v.heap()) v.release();                                        \
    v.tag = item.tag;                                                 \
    v.bits = item.bits;                                               \
    DISPATCH();                                                       \
  }
  FOR_ITER(L_FOR_ITER_L, base[READ16()])
  FOR_ITER(L_FOR_ITER_G, G[gmap[READ16()]])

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
L_INDEX : {
  // A list's item at a whole index within it: inline (the item's reference moves into the
  // list's slot before the list's own reference is dropped). Everything else, errors too,
  // is op_index's.
  Value& a = sp[-2];
  const Value& b = sp[-1];
  if (a.tag == Tag::List && b.tag == Tag::Num) [[likely]] {
    const auto& items = static_cast<const ListObj*>(a.o)->items;
    const double x = b.n;
    if (x >= 1 && x <= static_cast<double>(items.size())) {
      const auto i = static_cast<std::size_t>(x);
      if (static_cast<double>(i) == x) {
        const Value& item = items[i - 1];
        const Tag tag = item.tag;
        const std::uint64_t bits = item.bits;
        if (item.heap()) ++item.o->rc;
        a.release();
        a.tag = tag;
        a.bits = bits;
        --sp;
        DISPATCH();
      }
    }
  }
  HEAVY(sp = op_index(sp));
  DISPATCH();
}
L_LIST : {
  const int n = READ8();
  HEAVY(sp = op_list(sp, n));
  DISPATCH();
}
L_SET_INDEX_L : {
  const unsigned l = READ16();
  HEAVY(sp = op_set_index(sp, base[l], frame->fn->local_names[l]));
  DISPATCH();
}
L_SET_INDEX_G : {
  const std::uint32_t g = gmap[READ16()];
  HEAVY(sp = op_set_index(sp, G[g], global_names[g]));
  DISPATCH();
}
// append: inline when the variable holds a list no one else holds and the value is not a
// list (its depth needs no check); the value's reference moves into the list.
#define APPEND_FAST(var)                                                                   \
  if (var.tag == Tag::List && var.o->rc == 1 && sp[-1].tag != Tag::List) [[likely]] {     \
    auto& items = const_cast<ListObj*>(static_cast<const ListObj*>(var.o))->items;         \
    if (items.size() < items.capacity()) [[likely]] { /* growth: op_append checks it */    \
      --sp;                                                                                \
      Value& dst = items.emplace_back();                                                   \
      dst.tag = sp->tag;                                                                   \
      dst.bits = sp->bits;                                                                 \
      sp->tag = Tag::Undef;                                                                \
      DISPATCH();                                                                          \
    }                                                                                      \
  }
L_APPEND_L : {
  const unsigned l = READ16();
  Value& var = base[l];
  APPEND_FAST(var)
  HEAVY(sp = op_append(sp, var, frame->fn->local_names[l]));
  DISPATCH();
}
L_APPEND_G : {
  const std::uint32_t g = gmap[READ16()];
  Value& var = G[g];
  APPEND_FAST(var)
  HEAVY(sp = op_append(sp, var, global_names[g]));
  DISPATCH();
}
#undef APPEND_FAST
L_LEN : {
  Value& a = sp[-1];
  if (a.tag == Tag::Str || a.tag == Tag::List) [[likely]] {
    const double n = a.tag == Tag::Str ? static_cast<double>(a.as_str().size())
                                       : static_cast<double>(a.as_list().items.size());
    a.release();
    a.tag = Tag::Num;
    a.n = n;
    DISPATCH();
  }
  HEAVY(op_len(a));   // an error
  DISPATCH();
}
L_STR:
  HEAVY(op_str(sp[-1]));
  DISPATCH();
L_FORMAT : {
  const int n = READ8();
  HEAVY(sp = op_format(sp, n));
  DISPATCH();
}
L_CLAMP : {
  Value& x = sp[-3];
  const Value& lo = sp[-2];
  const Value& hi = sp[-1];
  if (x.tag != Tag::Num || lo.tag != Tag::Num || hi.tag != Tag::Num) [[unlikely]]
    FAIL(fail_numbers("clamp() needs three numbers, found ",
                      x.tag != Tag::Num ? x : lo.tag != Tag::Num ? lo : hi));
  if (lo.n > hi.n) [[unlikely]]
    FAIL(fail_clamp(lo.n, hi.n));
  x.n = x.n < lo.n ? lo.n : x.n > hi.n ? hi.n : x.n;
  sp -= 2;
  DISPATCH();
}
L_INV:
  HEAVY(op_inv(sp[-1]));
  DISPATCH();
L_OFFSET:
  HEAVY(sp = op_offset(sp, false));
  DISPATCH();
L_RELTOOL:
  HEAVY(sp = op_offset(sp, true));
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
L_TOOL_LIMIT : {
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
L_FRAME:
  HEAVY(sp = op_frame(sp, false));
  DISPATCH();
L_FRAME_BASE:
  frame_reset();
  DISPATCH();
L_TOOL:
  HEAVY(sp = op_frame(sp, true));
  DISPATCH();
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
L_WAIT_INPUT_T : {
  const unsigned m = READ8();
  HEAVY(sp = op_wait_input_t(sp, m));
  DISPATCH();
}
L_PULSE:
  HEAVY(sp = op_pulse(sp));
  DISPATCH();
L_INPUT:
  HEAVY(sp = op_io_value(sp, true));
  DISPATCH();
L_OUTPUT:
  HEAVY(sp = op_io_value(sp, false));
  DISPATCH();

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
#undef FOR_ITER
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

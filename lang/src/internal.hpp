// Internal to ups_lang: values, bytecode, programs, shared by compiler, VM, disassembler.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <string_view>
#include <vector>

#include "ups/lang.hpp"

namespace ups::lang {

enum class Op : std::uint8_t {
#define OP(name, operands, pops, pushes, doc) name,
#include "opcodes.def"
#undef OP
  COUNT_
};
inline constexpr int kNumOps = static_cast<int>(Op::COUNT_);

/// One row of opcodes.def.
struct OpInfo {
  const char* name;
  const char* operands;   // the operand letters ("" for none)
  int pops, pushes;       // stack effect on the fall-through path (pops -1: the `n` operand)
  int size;               // bytes of the instruction: the opcode and its operands
};
constexpr int operand_bytes(const char* letters) {
  int n = 0;
  for (const char* c = letters; *c; ++c) n += (*c == 'n' || *c == 'm') ? 1 : 2;
  return n;
}
inline constexpr OpInfo kOpInfo[] = {
#define OP(name, operands, pops, pushes, doc) {#name, operands, pops, pushes, 1 + operand_bytes(operands)},
#include "opcodes.def"
#undef OP
};
static_assert(sizeof kOpInfo / sizeof kOpInfo[0] == kNumOps);

inline const OpInfo& op_info(Op op) {
  static constexpr OpInfo kUnknown{"?", "", 0, 0, 1};
  const int i = static_cast<int>(op);
  return i < kNumOps ? kOpInfo[i] : kUnknown;
}
inline const char* op_name(Op op) { return op_info(op).name; }
inline const char* op_operands(Op op) { return op_info(op).operands; }
inline int op_pops(Op op) { return op_info(op).pops; }
inline int op_pushes(Op op) { return op_info(op).pushes; }
inline int op_size(Op op) { return op_info(op).size; }

// The built-ins of builtins.def, as the enums their operands use.
/// One-argument math built-ins (operand of MATH1).
enum class Math1 : std::uint8_t {
#define MATH1(id, name, domain, value, error) id,
#include "builtins.def"
  COUNT_
};
/// enable/disable modes (operand of MODE is mode*2 + on).
enum class Mode : std::uint8_t {
#define MODE(id, name, apply) id,
#include "builtins.def"
  COUNT_
};
/// loading modes (operand of LOADING).
enum class Loading : std::uint8_t {
#define LOADING(id, name, value) id,
#include "builtins.def"
  COUNT_
};
const char* math1_name(Math1 m);
const char* mode_name(Mode m);
const char* loading_name(Loading l);

// ---- values ---------------------------------------------------------------------------

enum class Tag : std::uint8_t { Undef, Nil, Num, Bool, Str, Pos, List };

/// The bytes a Vm's values hold on the heap (VmLimits::max_memory): every object a running
/// program makes is charged to its Vm's account when made and credited back when freed.
/// Objects made by the compiler (constants) belong to no account.
struct MemoryAccount {
  std::size_t used = 0;
};

struct Obj {
  mutable int rc = 0;
  MemoryAccount* account = nullptr;   // charged `bytes` when made by a running program
  std::size_t bytes = 0;
  virtual ~Obj() {
    if (account) account->used -= bytes;
  }
};
/// A string: its bytes follow the object in the same allocation (one malloc per string, as
/// Lua's TString), made by StrObj::make and freed by `delete` through Obj's virtual
/// destructor and this class's operator delete. A running program makes its strings through
/// the Vm (Vm::Impl::make_str), which charges them to its MemoryAccount.
struct StrObj final : Obj {
  std::size_t size = 0;
  /// A string of n bytes, not yet written (chars() is where they go; a '\0' follows them).
  static StrObj* make(std::size_t n) {
    void* mem = ::operator new(sizeof(StrObj) + n + 1);
    auto* o = new (mem) StrObj();
    o->size = n;
    o->chars()[n] = '\0';
    return o;
  }
  static StrObj* make(std::string_view s) {
    StrObj* o = make(s.size());
    if (!s.empty()) std::memcpy(o->chars(), s.data(), s.size());
    return o;
  }
  char* chars() { return reinterpret_cast<char*>(this + 1); }
  const char* chars() const { return reinterpret_cast<const char*>(this + 1); }
  std::string_view view() const { return {chars(), size}; }
  static void operator delete(void* p) { ::operator delete(p); }

 private:
  StrObj() = default;
};
struct PosObj final : Obj {
  explicit PosObj(kin::Position v) : p(std::move(v)) {}
  kin::Position p;
};

struct ListObj;

/// A small tagged value. Numbers and booleans live inline; strings and positions are
/// immutable, reference-counted objects (copying a value never copies them).
struct Value {
  Tag tag = Tag::Undef;
  union {
    double n;
    bool b;
    const Obj* o;
    std::uint64_t bits;   // copied as a whole: the VM never cares which member is live
  };
  Value() : n(0) {}
  static Value num(double x) { Value v; v.tag = Tag::Num; v.n = x; return v; }
  static Value boolean(bool x) { Value v; v.tag = Tag::Bool; v.n = 0; v.b = x; return v; }
  static Value nil() { Value v; v.tag = Tag::Nil; return v; }
  static Value obj(Tag t, const Obj* p) { Value v; v.tag = t; v.o = p; ++p->rc; return v; }
  static Value str(std::string_view s) { return obj(Tag::Str, StrObj::make(s)); }
  static Value pos(kin::Position p) { return obj(Tag::Pos, new PosObj(std::move(p))); }
  static inline Value list(ListObj* l);

  Value(const Value& v) : tag(v.tag), bits(v.bits) {
    if (heap()) ++o->rc;
  }
  Value(Value&& v) noexcept : tag(v.tag), bits(v.bits) { v.tag = Tag::Undef; }
  Value& operator=(const Value& v) {
    if (v.heap()) ++v.o->rc;
    if (heap()) release();
    tag = v.tag;
    bits = v.bits;
    return *this;
  }
  Value& operator=(Value&& v) noexcept {
    if (this != &v) {
      if (heap()) release();
      tag = v.tag;
      bits = v.bits;
      v.tag = Tag::Undef;
    }
    return *this;
  }
  ~Value() {
    if (heap()) release();
  }
  void set_num(double x) {
    if (heap()) release();
    tag = Tag::Num;
    n = x;
  }
  void set_bool(bool x) {
    if (heap()) release();
    tag = Tag::Bool;
    n = 0;
    b = x;
  }
  bool heap() const { return tag >= Tag::Str; }
  std::string_view as_str() const { return static_cast<const StrObj*>(o)->view(); }
  const kin::Position& as_pos() const { return static_cast<const PosObj*>(o)->p; }
  inline const ListObj& as_list() const;

  /// Drop a reference (the caller then overwrites or forgets the tag).
  void release() {
    if (--o->rc == 0) delete o;
  }
};

/// A list: values, 1-based in the language. Lists are values, as numbers and positions are:
/// copying one copies a reference, and a change (L[i] = v, append) copies the items first
/// when anyone else holds them (copy on write), so no list can ever contain itself and
/// reference counting frees every list. Nesting is bounded (kMaxListDepth), so destroying,
/// printing and comparing a list recurse at most that deep.
/// The items of a list: a growable array of Values that grows with realloc (a Value holds no
/// pointer into itself, so moving its bytes moves it), so a large list grows in place or by
/// remapping its pages instead of copying them into fresh ones — std::vector's growth cost
/// twice Lua's (page faults and copies) in bench_lang's ListAppendSum.
class ValueArray {
 public:
  ValueArray() = default;
  ValueArray(const ValueArray&) = delete;
  ValueArray& operator=(const ValueArray&) = delete;
  ~ValueArray() {
    for (std::size_t i = 0; i < n_; ++i) p_[i].~Value();
    std::free(p_);
  }
  std::size_t size() const { return n_; }
  std::size_t capacity() const { return cap_; }
  bool empty() const { return n_ == 0; }
  Value& operator[](std::size_t i) { return p_[i]; }
  const Value& operator[](std::size_t i) const { return p_[i]; }
  Value* begin() { return p_; }
  Value* end() { return p_ + n_; }
  const Value* begin() const { return p_; }
  const Value* end() const { return p_ + n_; }
  void reserve(std::size_t n) {
    if (n <= cap_) return;
    void* q = std::realloc(static_cast<void*>(p_), n * sizeof(Value));
    if (!q) throw std::bad_alloc();
    p_ = static_cast<Value*>(q);
    cap_ = n;
  }
  /// A new last item, without a value (Undef).
  Value& emplace_back() {
    if (n_ == cap_) reserve(cap_ < 4 ? 4 : cap_ * 2);
    return *new (static_cast<void*>(p_ + n_++)) Value();
  }
  void push_back(Value v) { emplace_back() = std::move(v); }
  /// n items without a value.
  void resize_empty(std::size_t n) {
    reserve(n);
    while (n_ < n) new (static_cast<void*>(p_ + n_++)) Value();
  }
  /// Copies of [from, to) at the end (each holds one more reference).
  void append(const Value* from, const Value* to) {
    reserve(n_ + static_cast<std::size_t>(to - from));
    for (; from != to; ++from) new (static_cast<void*>(p_ + n_++)) Value(*from);
  }

 private:
  Value* p_ = nullptr;
  std::size_t n_ = 0, cap_ = 0;
};

struct ListObj final : Obj {
  ValueArray items;
  int depth = 1;   // 1 + the deepest list among the items (an upper bound after changes)
};
inline constexpr int kMaxListDepth = 64;
inline constexpr std::size_t kMaxListItems = 1u << 20;   // 1,048,576 values in one list
Value Value::list(ListObj* l) { return obj(Tag::List, l); }
const ListObj& Value::as_list() const { return *static_cast<const ListObj*>(o); }

/// "a number", "an actuator position", ... for messages.
std::string describe(const Value& v);
/// Shortest form with at most 6 decimals: 0.25, 3.333333, 45, -0 -> 0 (positions, traces).
std::string format_number(double x);
/// The shortest form that reads back to exactly x (print, str, string + number): digits as
/// few as round-trip needs, fixed notation for 1e-7 <= |x| < 1e21 and exponent notation
/// outside it (1e-8, 1.5e+21), as JavaScript writes numbers; -0 -> 0.
std::string format_shortest(double x);
/// A value as print and str() write it (numbers by format_shortest, lists as [a, b]).
void append_text(const kin::Robot& robot, const Value& v, std::string& out, bool quote_strings = false);
/// append_text within a bound: false as soon as `out` would hold more than max_size bytes
/// (it then holds a prefix of the text, and `reached` how long the text is at least), so that
/// the text of a list holding one long string many times is refused before it is made.
bool append_text_within(const kin::Robot& robot, const Value& v, std::string& out, std::size_t max_size,
                        std::size_t& reached);
/// A position in the language's syntax (external units), so it can be pasted back.
std::string format_position(const kin::Robot& robot, const kin::Position& p);
std::string format_value(const kin::Robot& robot, const Value& v);

// ---- programs -------------------------------------------------------------------------

/// What all functions of one compilation share: file names and texts (for locations and
/// diagnostics), and the names behind global and procedure indices (linked by the VM).
struct Unit {
  std::vector<std::shared_ptr<const std::string>> file_names;
  std::vector<std::shared_ptr<const std::string>> file_texts;
  std::vector<int> first_lines;   // line number of each text's first line (1, or more in the REPL)
  std::vector<std::string> globals;
  std::vector<std::string> procs;
};

/// Line/column table entry: from code offset `pc` on, code comes from (file, line, col).
struct LineEntry {
  std::uint32_t pc;
  std::uint16_t file;
  int line, col;
};

struct Function {
  std::string name;                 // "<main>" for the top level
  int arity = 0;
  int num_locals = 0;               // parameters included
  int max_stack = 0;                // temporaries above the locals, at most (from the verifier)
  std::vector<std::uint8_t> code;
  std::vector<Value> constants;
  std::vector<LineEntry> lines;
  /// For an instruction that fuses a variable read into its operator (ADD_LK, ...): where
  /// that read is, so an error about the variable names it rather than the operator. Sorted
  /// by pc (the instruction's offset).
  std::vector<LineEntry> operand_lines;
  std::vector<std::string> local_names;
  /// With UPS_LANG_CHECK_STACK (debug builds): the verified stack depth above the locals at
  /// each code offset where an instruction starts (-1 elsewhere and in unreachable code); the
  /// VM checks its own depth against it before every instruction. Empty otherwise.
  std::vector<std::int16_t> depth_at;
  int def_file = 0, def_line = 0;
  std::shared_ptr<const Unit> unit;
  const LineEntry* find_line(std::size_t pc) const;
  const LineEntry* find_operand_line(std::size_t pc) const;
};

}  // namespace ups::lang

namespace ups::lang {
class Program {
 public:
  std::shared_ptr<const Unit> unit;
  std::shared_ptr<const Function> main;
  /// For each unit->procs[i]: the function defined in this program, or null (REPL: a
  /// procedure defined by an earlier program of the same Vm).
  std::vector<std::shared_ptr<const Function>> procs;
};

/// The REPL's and the tests' name for compile_source with options (lang.hpp).
inline CompileResult compile_source_with(std::string_view text, const std::string& name, const kin::Robot& robot,
                                         const CompileOptions& opt) {
  return compile_source(text, name, robot, opt);
}

/// The text of line `line` of `text` (whose first line is numbered `first`), no newline.
std::string source_line(std::string_view text, int line, int first = 1);

}  // namespace ups::lang

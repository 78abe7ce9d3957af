// Internal to ups_lang: values, bytecode, programs, shared by compiler, VM, disassembler.
#pragma once

#include <cstdint>
#include <memory>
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

enum class Tag : std::uint8_t { Undef, Nil, Num, Bool, Str, Pos };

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
struct StrObj final : Obj {
  explicit StrObj(std::string v) : s(std::move(v)) {}
  std::string s;
};
struct PosObj final : Obj {
  explicit PosObj(kin::Position v) : p(std::move(v)) {}
  kin::Position p;
};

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
  static Value str(std::string s) { return obj(Tag::Str, new StrObj(std::move(s))); }
  static Value pos(kin::Position p) { return obj(Tag::Pos, new PosObj(std::move(p))); }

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
  const std::string& as_str() const { return static_cast<const StrObj*>(o)->s; }
  const kin::Position& as_pos() const { return static_cast<const PosObj*>(o)->p; }

  /// Drop a reference (the caller then overwrites or forgets the tag).
  void release() {
    if (--o->rc == 0) delete o;
  }
};

/// "a number", "an actuator position", ... for messages.
std::string describe(const Value& v);
/// Shortest form with at most 6 decimals: 0.25, 3.333333, 45, -0 -> 0.
std::string format_number(double x);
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

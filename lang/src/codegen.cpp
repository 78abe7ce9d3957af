// The code generator: syntax tree (ast.hpp) -> bytecode (opcodes.def), one Function per
// `def` and one for the top level.
//
// Emission is decided before it is done (Lua's lcode.c keeps an expression descriptor for
// the same purpose): a binary operator whose right operand is a number literal becomes one
// instruction with a constant operand (`x + 1` -> ADD_K), and one whose left operand is also
// a local variable becomes one instruction that reads the local itself (`n < 2` -> LT_LK,
// `i * 2` -> MUL_LK); the choice is made from the tree before anything is emitted, so nothing
// is emitted and then taken back. A fused instruction is located at its operator; the
// variable's own location goes into Function::operand_lines, so an error about the variable
// ("used before it has a value") still points at the variable.
//
// Stack effects. Every instruction goes through emit(), which writes its operands by the
// letters of opcodes.def and applies its stack effect from the same table (POPS, PUSHES; the
// `n` operand for counts), so the generator's depth is the table's, never a number written at
// a call site. The law it checks:
//   depth after a statement = depth before it      (every statement, every block)
//   depth at the end of a function = 0              (before its final RETURN_NIL / HALT)
//   RETURN's and RETURN_NIL's operand d = the depth when they run (the VM checks it)
// A statement leaves nothing behind: a call used as a statement is followed by POP. A
// violation is reported as "internal compiler error: ..." at the statement, and the
// compilation produces no program: a bookkeeping bug can never become a corrupted stack at
// run time. Then the verifier (verify.cpp) re-derives every depth from the bytecode alone,
// along every path, and checks it against the boundaries recorded here.
#include <cstring>
#include <unordered_map>

#include "compiler.hpp"

namespace ups::lang {

namespace {

using ast::Id;
using ast::kNone;

#ifdef UPS_LANG_CHECK_STACK
constexpr bool kKeepDepths = true;   // the VM checks every instruction's depth (debug builds)
#else
constexpr bool kKeepDepths = false;
#endif

/// The generator of one function at a time: begin(), then statements (or a whole body),
/// then end().
class Codegen {
 public:
  Codegen(const Unit& unit, Reporter& rep, const CodegenFaults& faults) : unit_(unit), rep_(rep), faults_(faults) {}

  void begin(const ast::Function& af) {
    f_ = std::make_shared<Function>();
    f_->name = af.name;
    f_->arity = af.arity;
    f_->def_file = af.def_file;
    f_->def_line = af.def_line;
    fn_ = f_.get();
    depth_ = max_ = 0;
    broken_ = false;
    num_consts_.clear();
    str_consts_.clear();
    boundaries_.clear();
    // Which locals surely hold a value (local OP expression fuses only on those): a
    // procedure's parameters from its start; the top level's locals never (a REPL line runs
    // after another one's error, and its names are complete only at the end).
    track_ = !af.is_main;
    set_.assign(track_ ? af.local_names.size() : 0, 0);
    for (int i = 0; i < af.arity && i < static_cast<int>(set_.size()); ++i) set_[static_cast<std::size_t>(i)] = 1;
    cur_ = af.is_main ? ast::Loc{af.def_file, 0, 0, 1} : af.start;
    where_ = af.is_main ? ast::Loc{af.def_file, 1, 1, 1} : af.start;
  }

  /// One statement of the function's body (the top level's, as the parser delivers them).
  void statement(const ast::Tree& t, Id id) {
    t_ = &t;
    statement(id);
  }

  /// The whole body of a procedure.
  void body(const ast::Tree& t, const ast::Function& af) {
    t_ = &t;
    block(af.body, where_);
  }

  std::shared_ptr<Function> end(const ast::Function& af) {
    f_->local_names = af.local_names;   // the top level's are complete only now
    f_->num_locals = static_cast<int>(af.local_names.size());
    if (depth_ != 0) {
      internal_error(where_, "the code of '" + af.name + "' ends with " + values(depth_) + " on the VM stack");
      depth_ = 0;
    }
    if (af.is_main) {
      emit(Op::HALT);
    } else {
      if (af.end.file >= 0) cur_ = af.end;
      emit(Op::RETURN_NIL, {depth_});
    }
    f_->max_stack = max_;
    if (!broken_) {
      const std::string why = verify(*f_, unit_, boundaries_, kKeepDepths);
      if (!why.empty()) internal_error(where_, "the bytecode of '" + af.name + "' fails verification: " + why);
    }
    fn_ = nullptr;
    t_ = nullptr;
    return std::move(f_);
  }

 private:
  static std::string values(int n) { return std::to_string(n) + (n == 1 || n == -1 ? " value" : " values"); }

  void internal_error(const ast::Loc& at, const std::string& what) {
    rep_.at(at, "internal compiler error: " + what + " (the program is not run; please report it)");
    broken_ = true;
  }

  // ---- emission -----------------------------------------------------------------------
  void mark_line() {
    auto& lines = fn_->lines;
    const auto pc = static_cast<std::uint32_t>(fn_->code.size());
    const auto file = static_cast<std::uint16_t>(cur_.file < 0 ? 0 : cur_.file);
    if (!lines.empty()) {
      auto& last = lines.back();
      if (last.file == file && last.line == cur_.line && last.col == cur_.col) return;
      if (last.pc == pc) {
        last.file = file;
        last.line = cur_.line;
        last.col = cur_.col;
        return;
      }
    }
    lines.push_back({pc, file, cur_.line, cur_.col});
  }
  void locate(const ast::Loc& l) { cur_ = l; }

  /// Emit `op` with its operands (by the letters of opcodes.def) and apply its stack effect.
  /// Returns the code offset of the opcode.
  int emit(Op op, std::initializer_list<int> operands = {}) {
    mark_line();
    auto& code = fn_->code;
    const int pc = static_cast<int>(code.size());
    code.push_back(static_cast<std::uint8_t>(op));
    const char* letters = op_operands(op);
    int count = 0;
    auto it = operands.begin();
    for (const char* c = letters; *c; ++c) {
      if (it == operands.end()) {
        internal_error(cur_, std::string(op_name(op)) + " emitted without its operand '" + *c + "'");
        return pc;
      }
      const int v = *it++;
      const bool byte = *c == 'n' || *c == 'm';
      if (v < 0 || v > (byte ? 0xff : 0xffff)) {
        internal_error(cur_, std::string(op_name(op)) + " operand '" + *c + "' out of range: " + std::to_string(v));
        return pc;
      }
      if (byte) {
        code.push_back(static_cast<std::uint8_t>(v));
        if (*c == 'n') count = v;
      } else {
        code.push_back(static_cast<std::uint8_t>(v & 0xff));
        code.push_back(static_cast<std::uint8_t>(v >> 8));
      }
    }
    if (it != operands.end()) internal_error(cur_, std::string(op_name(op)) + " emitted with too many operands");
    const int pops = op_pops(op) < 0 ? count : op_pops(op);
    depth_ -= pops;
    if (depth_ < 0) {
      internal_error(cur_, std::string(op_name(op)) + " pops below the stack's bottom");
      depth_ = 0;
    }
    depth_ += op_pushes(op);
    if (depth_ > max_) max_ = depth_;
    return pc;
  }

  /// Byte offset of operand `index` of the instruction at `pc`.
  int operand_at(int pc, int index) const {
    int at = pc + 1;
    const char* c = op_operands(static_cast<Op>(fn_->code[static_cast<std::size_t>(pc)]));
    for (int i = 0; i < index; ++i, ++c) at += (*c == 'n' || *c == 'm') ? 1 : 2;
    return at;
  }
  /// Point the forward jump operand `index` of the instruction at `pc` here.
  void patch_here(int pc, int index = 0) {
    const int at = operand_at(pc, index);
    const int off = static_cast<int>(fn_->code.size()) - (at + 2);
    if (off > 0xffff) {
      rep_.at(cur_.file, cur_.line, cur_.col, 1, "block too large: a jump may cover at most 65535 bytes of code");
      broken_ = true;
      return;
    }
    fn_->code[static_cast<std::size_t>(at)] = static_cast<std::uint8_t>(off & 0xff);
    fn_->code[static_cast<std::size_t>(at + 1)] = static_cast<std::uint8_t>(off >> 8);
  }
  /// The operand of a backward jump to `target` whose instruction starts here and whose `b`
  /// operand is the last, after `before` bytes of other operands.
  int back_to(int target, int before) {
    const int end = static_cast<int>(fn_->code.size()) + 1 + before + 2;
    const int off = end - target;
    if (off > 0xffff) {
      rep_.at(cur_.file, cur_.line, cur_.col, 1, "loop too large: a jump may cover at most 65535 bytes of code");
      broken_ = true;
      return 0;
    }
    return off;
  }
  int pc() const { return static_cast<int>(fn_->code.size()); }

  int add_constant(Value v, const ast::Loc& at) {
    auto& k = fn_->constants;
    if (k.size() >= 0xffff) {
      rep_.at(at, "too many constants in one procedure (at most 65535)");
      broken_ = true;
      return 0;
    }
    k.push_back(std::move(v));
    return static_cast<int>(k.size()) - 1;
  }
  int number_constant(double x, const ast::Loc& at) {
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    auto it = num_consts_.find(bits);
    if (it != num_consts_.end()) return it->second;
    const int idx = add_constant(Value::num(x), at);
    num_consts_.emplace(bits, idx);
    return idx;
  }
  int string_constant(const std::string& s, const ast::Loc& at) {
    auto it = str_consts_.find(s);
    if (it != str_consts_.end()) return it->second;
    const int idx = add_constant(Value::str(s), at);
    str_consts_.emplace(s, idx);
    return idx;
  }

  // ---- expressions ----------------------------------------------------------------------
  static bool chains_left(ast::Ex k) {
    return k == ast::Ex::Binary || k == ast::Ex::And || k == ast::Ex::Or || k == ast::Ex::Index;
  }

  /// Code that pushes the value of expression `id` (one more value on the stack). A left-deep
  /// chain of binary operators, and/or and indexing is walked by a loop: only right operands
  /// recurse, and their depth is bounded by the parser's nesting limit.
  void expr(Id id) {
    if (add_chain(id)) return;
    const std::size_t base = spine_.size();
    Id x = id;
    while (chains_left(t_->exprs[static_cast<std::size_t>(x)].kind)) {
      spine_.push_back(x);
      x = t_->exprs[static_cast<std::size_t>(x)].a;
    }
    // local OP constant (`n < 2`, `i * 2`): one instruction that reads the local itself.
    const ast::Expr& leftmost = t_->exprs[static_cast<std::size_t>(x)];
    if (spine_.size() > base && leftmost.kind == ast::Ex::Local) {
      const ast::Expr& e = t_->exprs[static_cast<std::size_t>(spine_.back())];
      const Op fused = e.kind == ast::Ex::Binary ? local_with_constant(e.op) : Op::HALT;
      if (fused != Op::HALT && constant_right(e)) {
        const ast::Expr& r = t_->exprs[static_cast<std::size_t>(e.b)];
        const int k = number_constant(r.number, r.loc);
        locate(e.loc);
        const int at = emit(fused, {leftmost.index, k});
        fn_->operand_lines.push_back({static_cast<std::uint32_t>(at), static_cast<std::uint16_t>(leftmost.loc.file),
                                      leftmost.loc.line, leftmost.loc.col});
        spine_.pop_back();
        x = kNone;
      }
    }
    // local OP expression (`s + i * 2`): the right operand first, then one instruction that
    // reads the local itself as the left operand. Nothing an expression does can change a
    // procedure's local, so only the time of the read moves, not its value; and only for a
    // local that surely has a value, or its error ("used before it has a value") would come
    // after whatever the right operand prints, moves or fails with (the oracle found it).
    if (x != kNone && spine_.size() > base && leftmost.kind == ast::Ex::Local && surely_set(leftmost.index)) {
      const ast::Expr& e = t_->exprs[static_cast<std::size_t>(spine_.back())];
      const Op fused = e.kind == ast::Ex::Binary ? local_with_operand(e.op) : Op::HALT;
      if (fused != Op::HALT) {
        expr(e.b);
        locate(e.loc);
        const int at = emit(fused, {leftmost.index});
        fn_->operand_lines.push_back({static_cast<std::uint32_t>(at), static_cast<std::uint16_t>(leftmost.loc.file),
                                      leftmost.loc.line, leftmost.loc.col});
        spine_.pop_back();
        x = kNone;
      }
    }
    if (x != kNone) leaf(x);
    while (spine_.size() > base) {
      const Id y = spine_.back();
      spine_.pop_back();
      rest_of_chain(t_->exprs[static_cast<std::size_t>(y)]);
    }
  }

  /// A chain of 3 to 255 `+` with no number literal among its operands (`a + b + a`, most
  /// likely strings being joined): every operand, then one ADDN, which joins strings with one
  /// allocation (Lua's OP_CONCAT does the same for `a .. b .. a`). Its value is that of the
  /// left-to-right chain of ADDs (numbers add until a string joins in).
  bool add_chain(Id id) {
    const ast::Expr* e = &t_->exprs[static_cast<std::size_t>(id)];
    if (e->kind != ast::Ex::Binary || e->op != Op::ADD) return false;
    const std::size_t base = chain_.size();
    Id x = id;
    while (true) {
      const ast::Expr& n = t_->exprs[static_cast<std::size_t>(x)];
      if (n.kind != ast::Ex::Binary || n.op != Op::ADD) break;
      chain_.push_back(n.b);
      x = n.a;
      if (chain_.size() - base > 254) break;
    }
    chain_.push_back(x);
    const std::size_t count = chain_.size() - base;
    bool ok = count >= 3 && count <= 255 && t_->exprs[static_cast<std::size_t>(x)].kind != ast::Ex::Binary;
    for (std::size_t i = base; ok && i < chain_.size(); ++i)
      if (t_->exprs[static_cast<std::size_t>(chain_[i])].kind == ast::Ex::Number) ok = false;
    if (!ok) {
      chain_.resize(base);
      return false;
    }
    const ast::Loc at = e->loc;
    for (std::size_t i = chain_.size(); i-- > base;) expr(chain_[i]);   // leftmost first
    chain_.resize(base);
    locate(at);
    emit(Op::ADDN, {static_cast<int>(count)});
    return true;
  }

  /// The storing form of a binary operator with a constant right operand, or HALT.
  static Op with_constant_stored(Op op) {
    switch (op) {
      case Op::ADD: return Op::ADD_KS;
      case Op::SUB: return Op::SUB_KS;
      case Op::MUL: return Op::MUL_KS;
      case Op::DIV: return Op::DIV_KS;
      default: return Op::HALT;
    }
  }
  /// The fused form of a binary operator with a local left operand and any right one, or HALT.
  static Op local_with_operand(Op op) {
    switch (op) {
      case Op::ADD: return Op::ADD_LX;
      case Op::SUB: return Op::SUB_LX;
      case Op::MUL: return Op::MUL_LX;
      case Op::DIV: return Op::DIV_LX;
      default: return Op::HALT;
    }
  }

  /// The fused form of a binary operator with a local left and a constant right operand, or
  /// HALT for none.
  static Op local_with_constant(Op op) {
    switch (op) {
      case Op::ADD: return Op::ADD_LK;
      case Op::SUB: return Op::SUB_LK;
      case Op::MUL: return Op::MUL_LK;
      case Op::DIV: return Op::DIV_LK;
      case Op::MOD: return Op::MOD_LK;
      case Op::IDIV: return Op::IDIV_LK;
      case Op::LT: return Op::LT_LK;
      case Op::LE: return Op::LE_LK;
      case Op::GT: return Op::GT_LK;
      case Op::GE: return Op::GE_LK;
      default: return Op::HALT;
    }
  }
  /// Whether binary node `e` has a number literal on its right that can be an operand
  /// (a literal 0 divisor stays a division, for its error).
  bool constant_right(const ast::Expr& e) const {
    const ast::Expr& r = t_->exprs[static_cast<std::size_t>(e.b)];
    return r.kind == ast::Ex::Number && !((e.op == Op::DIV || e.op == Op::MOD || e.op == Op::IDIV) && r.number == 0);
  }

  /// The fused form of a binary operator with a constant right operand, or HALT for none.
  static Op with_constant(Op op) {
    switch (op) {
      case Op::ADD: return Op::ADD_K;
      case Op::SUB: return Op::SUB_K;
      case Op::MUL: return Op::MUL_K;
      case Op::DIV: return Op::DIV_K;
      case Op::MOD: return Op::MOD_K;
      case Op::IDIV: return Op::IDIV_K;
      case Op::LT: return Op::LT_K;
      case Op::LE: return Op::LE_K;
      case Op::GT: return Op::GT_K;
      case Op::GE: return Op::GE_K;
      default: return Op::HALT;
    }
  }

  /// The part of a chain node after its left operand's code.
  void rest_of_chain(const ast::Expr& e) {
    switch (e.kind) {
      case ast::Ex::Binary: {
        const ast::Expr& r = t_->exprs[static_cast<std::size_t>(e.b)];
        const Op fused = with_constant(e.op);
        if (fused != Op::HALT && constant_right(e)) {
          const int k = number_constant(r.number, r.loc);
          locate(e.loc);
          emit(fused, {k});
          return;
        }
        expr(e.b);
        locate(e.loc);
        emit(e.op);
        return;
      }
      case ast::Ex::And:
      case ast::Ex::Or: {
        locate(e.loc);
        const int j = emit(e.kind == ast::Ex::And ? Op::AND : Op::OR, {0xffff});
        expr(e.b);
        locate(e.loc);
        emit(Op::TEST_BOOL);
        patch_here(j);
        return;
      }
      case ast::Ex::Index:
        expr(e.b);
        locate(e.loc);
        emit(Op::INDEX);
        return;
      default:
        internal_error(e.loc, "an expression that is not an operator in an operator chain");
    }
  }

  void args(ast::List l) {
    for (int i = 0; i < l.count; ++i) expr(t_->at(l, i));
  }

  void leaf(Id id) {
    const ast::Expr& e = t_->exprs[static_cast<std::size_t>(id)];
    switch (e.kind) {
      case ast::Ex::Number: emit(Op::CONST, {number_constant(e.number, e.loc)}); return;
      case ast::Ex::String:
        emit(Op::CONST, {string_constant(t_->strings[static_cast<std::size_t>(e.index)], e.loc)});
        return;
      case ast::Ex::True: emit(Op::TRUE); return;
      case ast::Ex::False: emit(Op::FALSE); return;
      case ast::Ex::Local:
        locate(e.loc);
        emit(Op::GET_LOCAL, {e.index});
        return;
      case ast::Ex::Global:
        locate(e.loc);
        emit(Op::GET_GLOBAL, {e.index});
        return;
      case ast::Ex::Unary:
        expr(e.a);
        locate(e.loc);
        emit(e.op);
        return;
      case ast::Ex::Call:
        args(e.args);
        locate(e.loc);
        emit(Op::CALL, {e.index, e.args.count});
        if (e.need_value) emit(Op::NEED_VALUE, {e.index});
        return;
      case ast::Ex::Builtin:
        args(e.args);
        locate(e.loc);
        switch (e.op) {
          case Op::MATH1: emit(Op::MATH1, {e.m}); return;
          case Op::ACTUATOR:
          case Op::JOINT:
          case Op::MIN:
          case Op::MAX:
          case Op::FORMAT: emit(e.op, {e.args.count}); return;
          default: emit(e.op); return;
        }
      case ast::Ex::List:
        args(e.args);
        locate(e.loc);
        emit(Op::LIST, {e.args.count});
        return;
      case ast::Ex::WaitInput:
        expr(e.a);
        expr(e.b);
        locate(e.loc);
        emit(Op::WAIT_INPUT_T, {e.m});
        return;
      case ast::Ex::Invalid:   // only in a program with errors: never run
        args(e.args);
        locate(e.loc);
        if (e.args.count > 0) emit(Op::POPN, {e.args.count});
        emit(Op::TRUE);
        return;
      default: chains_left(e.kind) ? expr(id) : internal_error(e.loc, "an unknown expression");
    }
  }

  /// A condition, or a placeholder when its header had an error (the program does not run).
  void condition(Id cond, const ast::Loc& at) {
    if (cond == kNone) {
      emit(Op::FALSE);
      return;
    }
    expr(cond);
    locate(at);
  }

  // ---- statements -----------------------------------------------------------------------
  void block(ast::List body, const ast::Loc& where) {
    const int before = depth_;
    const std::vector<char> set_before = set_;   // what a block assigns is known inside it only
    for (int i = 0; i < body.count; ++i) statement(t_->at(body, i));
    set_ = set_before;
    if (depth_ != before) {
      internal_error(where, "a block leaves " + values(depth_ - before) + " on the VM stack");
      depth_ = before;
    }
  }

  void statement(Id id) {
    const ast::Stmt& s = t_->stmts[static_cast<std::size_t>(id)];
    locate(s.loc);
    const int before = depth_;
    boundaries_.push_back({static_cast<std::uint32_t>(pc()), before});
    switch (s.kind) {
      case ast::St::Expr:
        expr(s.a);
        if (!faults_.keep_statement_call_values) emit(Op::POP);   // its value is not used
        break;
      case ast::St::Assign: {
        // local = a OP constant: the operator stores the result itself (ADD_KS, ...).
        const ast::Expr& e = t_->exprs[static_cast<std::size_t>(s.a)];
        const Op stored = s.local && e.kind == ast::Ex::Binary && constant_right(e) ? with_constant_stored(e.op) : Op::HALT;
        if (stored != Op::HALT) {
          expr(e.a);
          const ast::Expr& r = t_->exprs[static_cast<std::size_t>(e.b)];
          const int k = number_constant(r.number, r.loc);
          locate(e.loc);
          emit(stored, {k, s.index});
          if (s.local) mark_set(s.index);
          break;
        }
        expr(s.a);
        locate(s.at);
        emit(s.local ? Op::SET_LOCAL : Op::SET_GLOBAL, {s.index});
        if (s.local) mark_set(s.index);
        break;
      }
      case ast::St::Print:
        args(s.args);
        emit(Op::PRINT, {s.args.count});
        break;
      case ast::St::Modal:
        expr(s.a);
        locate(s.at);
        if (s.op == Op::TOOL_LIMIT)
          emit(s.op, {s.m});
        else
          emit(s.op);
        break;
      case ast::St::Mode: emit(Op::MODE, {s.m}); break;
      case ast::St::Loading: emit(Op::LOADING, {s.m}); break;
      case ast::St::Move:
        args(s.args);
        locate(s.at);
        emit(Op::MOVE, {s.m, s.args.count});
        break;
      case ast::St::MoveAxis:
        expr(s.a);
        expr(s.b);
        locate(s.at);
        emit(Op::MOVE_AXIS, {s.m});
        break;
      case ast::St::Wait:
        expr(s.a);
        locate(s.at);
        emit(Op::WAIT);
        break;
      case ast::St::Carriage:
        expr(s.a);
        locate(s.at);
        emit(Op::CARRIAGE);
        break;
      case ast::St::Sync: emit(Op::SYNC); break;
      case ast::St::SetOutput:
      case ast::St::WaitInput:
        expr(s.a);
        locate(s.at);
        emit(s.kind == ast::St::SetOutput ? Op::SET_OUTPUT : Op::WAIT_INPUT, {s.m});
        break;
      case ast::St::Return:
        if (s.a != kNone) {
          expr(s.a);
          locate(s.at);
          emit(Op::RETURN, {depth_});
        } else {
          emit(Op::RETURN_NIL, {depth_});
        }
        break;
      case ast::St::If: if_statement(s); break;
      case ast::St::While: {
        const int start = pc();
        condition(s.a, s.at);
        const int exit = emit(Op::JUMP_IF_FALSE, {0xffff});
        block(s.body, s.loc);
        locate(s.at2);
        emit(Op::LOOP, {back_to(start, 0)});
        patch_here(exit);
        break;
      }
      case ast::St::For: for_statement(s); break;
      case ast::St::ForIn: for_in_statement(s); break;
      case ast::St::SetIndex:
        expr(s.a);
        expr(s.b);
        locate(s.at);
        emit(s.local ? Op::SET_INDEX_L : Op::SET_INDEX_G, {s.index});
        break;
      case ast::St::Append:
        expr(s.a);
        locate(s.at);
        emit(s.local ? Op::APPEND_L : Op::APPEND_G, {s.index});
        break;
      case ast::St::Frame:
        if (s.a == kNone) {
          emit(Op::FRAME_BASE);
          break;
        }
        expr(s.a);
        if (s.b != kNone) {   // frame NAME = P: assign, then read it back as the frame
          locate(s.at2);
          emit(s.local ? Op::SET_LOCAL : Op::SET_GLOBAL, {s.index});
          emit(s.local ? Op::GET_LOCAL : Op::GET_GLOBAL, {s.index});
        }
        locate(s.at);
        emit(Op::FRAME);
        break;
      case ast::St::Tool:
        expr(s.a);
        locate(s.at);
        emit(Op::TOOL);
        break;
      case ast::St::Pulse:
        expr(s.a);
        expr(s.b);
        locate(s.at);
        emit(Op::PULSE);
        break;
      case ast::St::WaitInputT:
        expr(s.a);
        expr(s.b);
        locate(s.at);
        emit(Op::WAIT_INPUT_T, {s.m});
        emit(Op::POP);
        break;
      case ast::St::Dead: {
        const int skip = emit(Op::JUMP, {0xffff});
        block(s.body, s.loc);
        patch_here(skip);
        break;
      }
    }
    if (depth_ != before) {
      internal_error(s.loc, "the statement leaves " + values(depth_ - before) + " on the VM stack");
      depth_ = before;
    }
  }

  void if_statement(const ast::Stmt& s) {
    std::vector<int> exits;
    int next = -1;
    for (int i = 0; i < s.arms_count; ++i) {
      const ast::Arm& arm = t_->arms[static_cast<std::size_t>(s.arms_first + i)];
      if (i > 0) {
        locate(arm.kw);
        exits.push_back(emit(Op::JUMP, {0xffff}));
        patch_here(next);
      }
      condition(arm.cond, arm.cond_at);
      next = emit(Op::JUMP_IF_FALSE, {0xffff});
      block(arm.body, s.loc);
    }
    if (s.has_else) {
      exits.push_back(emit(Op::JUMP, {0xffff}));
      patch_here(next);
      next = -1;
      block(s.body, s.loc);
    }
    if (next >= 0) patch_here(next);
    for (int e : exits) patch_here(e);
  }

  // for v = start to limit step s: v = start; push limit, step; FOR_PREP checks them;
  // FOR_TEST jumps past the loop unless v is within the limit; FOR_NEXT adds the step and
  // jumps back to the body while v is within it; POPN 2 drops limit and step.
  void for_statement(const ast::Stmt& s) {
    expr(s.a);
    locate(s.at);
    emit(s.local ? Op::SET_LOCAL : Op::SET_GLOBAL, {s.index});
    expr(s.b);
    expr(s.c);
    locate(s.at2);
    emit(Op::FOR_PREP);
    const int test = emit(s.local ? Op::FOR_TEST_L : Op::FOR_TEST_G, {s.index, 0xffff});
    const int body = pc();
    const std::vector<char> set_before = set_;
    if (s.local) mark_set(s.index);   // the loop variable, in the body
    block(s.body, s.loc);
    set_ = set_before;
    locate(s.at2);
    emit(s.local ? Op::FOR_NEXT_L : Op::FOR_NEXT_G, {s.index, back_to(body, 2)});
    patch_here(test, 1);
    emit(Op::POPN, {2});
  }

  // for v in L: push L; FOR_IN_PREP checks it and pushes the counter; FOR_ITER steps the
  // counter and jumps past the loop at the list's end, else sets v to the item; the body;
  // LOOP back to FOR_ITER; POPN 2 drops the list and the counter. The loop holds its own
  // reference to the list: a change of the variable in the body does not change the items
  // the loop goes through.
  void for_in_statement(const ast::Stmt& s) {
    expr(s.a);
    locate(s.at2);
    emit(Op::FOR_IN_PREP);
    const int top = pc();
    locate(s.at);
    const int iter = emit(s.local ? Op::FOR_ITER_L : Op::FOR_ITER_G, {s.index, 0xffff});
    const std::vector<char> set_before = set_;
    if (s.local) mark_set(s.index);
    block(s.body, s.loc);
    set_ = set_before;
    locate(s.at2);
    emit(Op::LOOP, {back_to(top, 0)});
    patch_here(iter, 1);
    emit(Op::POPN, {2});
  }

  void mark_set(int slot) {
    if (track_ && slot >= 0 && static_cast<std::size_t>(slot) < set_.size()) set_[static_cast<std::size_t>(slot)] = 1;
  }
  bool surely_set(int slot) const {
    return track_ && slot >= 0 && static_cast<std::size_t>(slot) < set_.size() && set_[static_cast<std::size_t>(slot)];
  }

  const Unit& unit_;
  Reporter& rep_;
  const CodegenFaults& faults_;
  const ast::Tree* t_ = nullptr;
  std::shared_ptr<Function> f_;
  Function* fn_ = nullptr;
  ast::Loc where_;   // where an error about the whole function is reported
  int depth_ = 0, max_ = 0;
  bool track_ = false;       // a procedure: set_ says which locals surely have a value
  std::vector<char> set_;    // per local slot (the scope being generated)
  bool broken_ = false;   // an error was reported in this function: skip the verifier
  ast::Loc cur_;
  std::unordered_map<std::uint64_t, int> num_consts_;
  std::unordered_map<std::string, int> str_consts_;
  std::vector<Boundary> boundaries_;
  std::vector<Id> spine_;
  std::vector<Id> chain_;   // operands of `+` chains (add_chain), a stack of runs
};

}  // namespace

struct CodeGenerator::Impl {
  Impl(const Unit& unit, Reporter& rep, const CodegenFaults& faults)
      : faults(faults), main(unit, rep, this->faults), proc(unit, rep, this->faults) {}
  CodegenFaults faults;
  Codegen main, proc;
  ast::Function main_header;
};

CodeGenerator::CodeGenerator(const Unit& unit, Reporter& rep, const CodegenFaults& faults)
    : impl_(std::make_unique<Impl>(unit, rep, faults)) {}
CodeGenerator::~CodeGenerator() = default;

void CodeGenerator::begin_main(const ast::Function& main) {
  impl_->main_header = main;
  impl_->main.begin(main);
}

void CodeGenerator::main_statement(const ast::Tree& t, ast::Id stmt) { impl_->main.statement(t, stmt); }

void CodeGenerator::procedure(const ast::Tree& t, const ast::Function& f) {
  impl_->proc.begin(f);
  impl_->proc.body(t, f);
  auto fn = impl_->proc.end(f);
  if (f.proc >= 0) procedures.emplace_back(f.proc, std::move(fn));
}

std::shared_ptr<Function> CodeGenerator::finish_main() { return impl_->main.end(impl_->main_header); }

}  // namespace ups::lang

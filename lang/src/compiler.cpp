// The parser and code generator, in one pass (clox style): recursive descent for statements,
// Pratt for expressions, bytecode emitted as it goes. Errors are collected, never thrown to
// the caller: a statement that fails to parse is skipped up to its newline and parsing goes
// on, so every error of every file is reported in one run.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "internal.hpp"
#include "lexer.hpp"

namespace ups::lang {

namespace {

namespace fs = std::filesystem;

struct ParseAbort {};

enum Prec { P_NONE, P_OR, P_AND, P_NOT, P_CMP, P_TERM, P_FACTOR, P_UNARY, P_POSTFIX };

/// What the compiler knows about an expression it just compiled.
struct Ex {
  enum Kind { Unknown, Num, Str, Bool, Pos } kind = Unknown;
  bool constant = false;   // a literal number (value below)
  double value = 0;
};

constexpr int kMaxNesting = 200;

const char* const kBuiltins[] = {"actuator", "joint", "trans", "rxyz", "vect", "sin", "cos", "tan",
                                 "asin", "acos", "atan2", "sqrt", "abs", "min", "max", "here"};
bool is_builtin(std::string_view w) {
  for (const char* b : kBuiltins)
    if (w == b) return true;
  return false;
}

struct FnState {
  Function* fn = nullptr;
  bool is_proc = false;
  std::unordered_map<std::string, int> locals;
  std::unordered_set<std::string> declared_globals;
  int depth = 0;                               // current temporaries on the stack
  std::unordered_map<std::uint64_t, int> num_consts;
  std::unordered_map<std::string, int> str_consts;
};

struct SourceFile {
  int index = 0;            // into unit.file_names
  std::string text;
  fs::path dir;
  std::string canonical;    // for include cycles
};

struct CallSite {
  int proc;
  int argc;
  int file, line, col, length;
};
struct GlobalRead {
  int global;
  int file, line, col, length;
};

class Compiler {
 public:
  Compiler(const kin::Robot& robot, const CompileOptions& opt) : robot_(robot), opt_(opt) {
    unit_ = std::make_shared<Unit>();
    program_ = std::make_shared<Program>();
  }

  CompileResult compile_text(std::string text, const std::string& name, fs::path dir, std::string canonical) {
    auto main = std::make_shared<Function>();
    main->name = "<main>";
    FnState fs;
    fs.fn = main.get();
    fs_ = &fs;
    const int file = add_file(name, text, opt_.first_line);
    main->def_file = file;
    SourceFile src{file, std::move(text), std::move(dir), std::move(canonical)};
    parse_file(src);
    emit_op(Op::HALT, 0);
    fs_ = nullptr;
    finish_checks();
    main->num_locals = static_cast<int>(main->local_names.size());

    CompileResult r;
    sort_errors();
    r.errors = std::move(errors_);
    if (r.errors.empty()) {
      program_->unit = unit_;
      program_->main = main;
      for (auto& f : functions_) f->unit = unit_;
      main->unit = unit_;
      program_->procs.resize(unit_->procs.size());
      for (std::size_t i = 0; i < proc_fns_.size() && i < program_->procs.size(); ++i) program_->procs[i] = proc_fns_[i];
      r.program = program_;
    }
    return r;
  }

 private:
  // ---- files and errors ---------------------------------------------------------------
  int add_file(const std::string& name, const std::string& text, int first_line = 1) {
    unit_->file_names.push_back(std::make_shared<const std::string>(name));
    unit_->file_texts.push_back(std::make_shared<const std::string>(text));
    unit_->first_lines.push_back(first_line);
    return static_cast<int>(unit_->file_names.size()) - 1;
  }
  void sort_errors() {
    // Order: by file (in the order files were opened), then line, then column.
    std::unordered_map<std::string, int> order;
    for (std::size_t i = 0; i < unit_->file_names.size(); ++i) order.emplace(*unit_->file_names[i], static_cast<int>(i));
    std::stable_sort(errors_.begin(), errors_.end(), [&](const Diagnostic& a, const Diagnostic& b) {
      const int fa = order.count(a.file) ? order[a.file] : -1, fb = order.count(b.file) ? order[b.file] : -1;
      return std::tie(fa, a.line, a.column) < std::tie(fb, b.line, b.column);
    });
  }

  void report_at(int file, int line, int col, int length, const std::string& msg) {
    Diagnostic d;
    d.file = *unit_->file_names[file];
    d.line = line;
    d.column = col;
    d.length = std::max(1, length);
    d.message = msg;
    d.source_line = source_line(*unit_->file_texts[file], line, unit_->first_lines[file]);
    errors_.push_back(std::move(d));
  }
  /// An error that does not stop the statement (the parse can go on).
  void report(const Token& t, const std::string& msg) {
    if (t.type == Tok::Newline || t.type == Tok::Eof)
      report_at(src_->index, t.line, t.col, 1, msg);
    else
      report_at(src_->index, t.line, t.col, t.length(), msg);
  }
  /// An error that abandons the statement: skip to its end and go on.
  [[noreturn]] void fail(const Token& t, const std::string& msg) {
    report(t, msg);
    throw ParseAbort{};
  }
  [[noreturn]] void fail_expected(const std::string& what) {
    if (cur_.type == Tok::Error) fail(cur_, cur_.str);
    fail(cur_, "expected " + what + ", found " + describe(cur_));
  }

  // ---- tokens ---------------------------------------------------------------------------
  void advance() {
    prev_ = std::move(cur_);
    cur_ = lex_->next();
  }
  bool check(Tok t) const { return cur_.type == t; }
  bool match(Tok t) {
    if (!check(t)) return false;
    advance();
    return true;
  }
  void consume(Tok t, const std::string& what) {
    if (!check(t)) fail_expected(what);
    advance();
  }
  bool check_word(std::string_view w) const { return cur_.type == Tok::Ident && cur_.text == w; }
  void skip_newlines() {
    while (check(Tok::Newline)) advance();
  }
  bool at_statement_end() const {
    return check(Tok::Newline) || check(Tok::Eof) || check(Tok::End) || check(Tok::Elif) || check(Tok::Else);
  }
  void end_statement(const char* after) {
    if (check(Tok::Newline)) {
      advance();
      return;
    }
    if (at_statement_end()) return;
    fail_expected(std::string("end of line after ") + after);
  }
  void synchronize() {
    while (!check(Tok::Newline) && !check(Tok::Eof)) advance();
    if (check(Tok::Newline)) advance();
  }

  // ---- emission -------------------------------------------------------------------------
  Function& fn() { return *fs_->fn; }
  void set_loc(const Token& t) {
    loc_file_ = src_->index;
    loc_line_ = t.line;
    loc_col_ = t.col;
  }
  void mark_line() {
    auto& lines = fn().lines;
    const auto pc = static_cast<std::uint32_t>(fn().code.size());
    if (!lines.empty()) {
      auto& last = lines.back();
      if (last.file == loc_file_ && last.line == loc_line_ && last.col == loc_col_) return;
      if (last.pc == pc) {
        last.file = static_cast<std::uint16_t>(loc_file_);
        last.line = loc_line_;
        last.col = loc_col_;
        return;
      }
    }
    lines.push_back({pc, static_cast<std::uint16_t>(loc_file_), loc_line_, loc_col_});
  }
  void emit_op(Op op, int effect) {
    mark_line();
    fn().code.push_back(static_cast<std::uint8_t>(op));
    fs_->depth += effect;
    fn().max_stack = std::max(fn().max_stack, fs_->depth);
  }
  void emit8(int v) { fn().code.push_back(static_cast<std::uint8_t>(v)); }
  void emit16(int v) {
    fn().code.push_back(static_cast<std::uint8_t>(v & 0xff));
    fn().code.push_back(static_cast<std::uint8_t>((v >> 8) & 0xff));
  }
  void emit_op16(Op op, int effect, int operand) {
    emit_op(op, effect);
    emit16(operand);
  }
  void emit_op8(Op op, int effect, int operand) {
    emit_op(op, effect);
    emit8(operand);
  }
  int emit_jump(Op op, int effect) {
    emit_op(op, effect);
    emit16(0xffff);
    return static_cast<int>(fn().code.size()) - 2;
  }
  void patch_jump(int at) {
    const int off = static_cast<int>(fn().code.size()) - (at + 2);
    if (off > 0xffff) {
      report_at(loc_file_, loc_line_, loc_col_, 1, "block too large: a jump may cover at most 65535 bytes of code");
      return;
    }
    fn().code[at] = static_cast<std::uint8_t>(off & 0xff);
    fn().code[at + 1] = static_cast<std::uint8_t>(off >> 8);
  }
  void emit_back(int target) {   // the u16 after the opcode (and any other operands) jumps back to target
    const int off = static_cast<int>(fn().code.size()) + 2 - target;
    if (off > 0xffff) {
      report_at(loc_file_, loc_line_, loc_col_, 1, "loop too large: a jump may cover at most 65535 bytes of code");
      emit16(0);
      return;
    }
    emit16(off);
  }
  int here_pc() const { return static_cast<int>(fs_->fn->code.size()); }

  int add_constant(Value v, const Token& at) {
    auto& k = fn().constants;
    if (k.size() >= 0xffff) {
      report(at, "too many constants in one procedure (at most 65535)");
      return 0;
    }
    k.push_back(std::move(v));
    return static_cast<int>(k.size()) - 1;
  }
  void emit_number(double x, const Token& at) {
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    auto it = fs_->num_consts.find(bits);
    int idx;
    if (it != fs_->num_consts.end()) {
      idx = it->second;
    } else {
      idx = add_constant(Value::num(x), at);
      fs_->num_consts.emplace(bits, idx);
    }
    emit_op16(Op::CONST, 1, idx);
  }
  void emit_string(const std::string& s, const Token& at) {
    auto it = fs_->str_consts.find(s);
    int idx;
    if (it != fs_->str_consts.end()) {
      idx = it->second;
    } else {
      idx = add_constant(Value::str(s), at);
      fs_->str_consts.emplace(s, idx);
    }
    emit_op16(Op::CONST, 1, idx);
  }

  int global_index(const std::string& name) {
    auto it = global_ids_.find(name);
    if (it != global_ids_.end()) return it->second;
    const int id = static_cast<int>(unit_->globals.size());
    unit_->globals.push_back(name);
    global_ids_.emplace(name, id);
    return id;
  }
  int proc_index(const std::string& name) {
    auto it = proc_ids_.find(name);
    if (it != proc_ids_.end()) return it->second;
    const int id = static_cast<int>(unit_->procs.size());
    unit_->procs.push_back(name);
    proc_ids_.emplace(name, id);
    proc_fns_.emplace_back();
    proc_def_.push_back({});
    return id;
  }

  // ---- files ----------------------------------------------------------------------------
  void parse_file(SourceFile& src) {
    SourceFile* saved_src = src_;
    std::unique_ptr<Lexer> saved_lex = std::move(lex_);
    Token saved_cur = std::move(cur_), saved_prev = std::move(prev_);
    src_ = &src;
    lex_ = std::make_unique<Lexer>(src.text, unit_->first_lines[src.index]);
    include_stack_.push_back(src.canonical);
    advance();
    while (!check(Tok::Eof)) {
      skip_newlines();
      if (check(Tok::Eof)) break;
      if (check(Tok::End) || check(Tok::Elif) || check(Tok::Else)) {
        report(cur_, "'" + std::string(cur_.text) + "' without an open block (if, while, for or def) to close");
        advance();
        if (!check(Tok::Newline) && !check(Tok::Eof)) synchronize();
        continue;
      }
      statement();
    }
    include_stack_.pop_back();
    src_ = saved_src;
    lex_ = std::move(saved_lex);
    cur_ = std::move(saved_cur);
    prev_ = std::move(saved_prev);
  }

  void include_statement() {
    const Token kw = prev_;
    if (fs_->is_proc || block_depth_ > 0) fail(kw, "'include' is only allowed at the top level of a file, outside blocks");
    if (!check(Tok::String)) fail_expected("a file name in quotes after 'include'");
    const Token name = cur_;
    advance();
    end_statement("the file name");
    fs::path p(name.str);
    if (p.is_relative()) p = src_->dir / p;
    std::error_code ec;
    fs::path canon = fs::weakly_canonical(p, ec);
    if (ec) canon = p;
    const std::string key = canon.string();
    for (std::size_t i = 0; i < include_stack_.size(); ++i) {
      if (include_stack_[i] == key) {
        std::string chain;
        for (std::size_t j = i; j < include_stack_.size(); ++j)
          chain += fs::path(include_stack_[j]).filename().string() + " includes ";
        chain += fs::path(key).filename().string();
        report(name, "include cycle: " + chain);
        return;
      }
    }
    // Included once: a second include of the same file (two libraries that both include a
    // third) adds nothing; its procedures and top-level statements are already in.
    if (included_.count(key)) return;
    if (include_stack_.size() > 64) {
      report(name, "includes nested more than 64 deep");
      return;
    }
    std::error_code fec;
    if (fs::exists(p, fec) && !fs::is_regular_file(p, fec)) {
      report(name, "cannot include '" + p.string() + "': it is not a program file");
      return;
    }
    std::ifstream in(p, std::ios::binary);
    if (!in) {
      report(name, "cannot open included file '" + p.string() + "': " + std::strerror(errno));
      return;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    SourceFile sub{add_file(p.string(), ss.str()), ss.str(), p.parent_path(), key};
    const int saved_block = block_depth_;
    parse_file(sub);
    block_depth_ = saved_block;
    included_.insert(key);
  }

  // ---- statements -----------------------------------------------------------------------
  void statement() {
    const Token start = cur_;
    set_loc(start);
    const int depth_before = fs_->depth;
    try {
      simple_or_compound();
    } catch (ParseAbort&) {
      fs_->depth = depth_before;
      synchronize();
    }
  }

  /// Statements until one of `end`, `elif`, `else` or the end of the file.
  void block() {
    if (++nesting_ > kMaxNesting) {
      --nesting_;
      fail(cur_, "blocks nested too deeply (more than 200 levels)");
    }
    ++block_depth_;
    for (;;) {
      skip_newlines();
      if (check(Tok::Eof) || check(Tok::End) || check(Tok::Elif) || check(Tok::Else)) break;
      statement();
    }
    --block_depth_;
    --nesting_;
  }
  void close_block(const Token& opener) {
    if (check(Tok::End)) {
      advance();
      return;
    }
    report(cur_, "expected 'end' to close '" + std::string(opener.text) + "' (line " + std::to_string(opener.line) +
                     "), found " + describe(cur_));
  }

  /// Header of a compound statement: on error, skip to the end of the line and carry on
  /// with the body, so the block structure survives.
  template <class F>
  void header(F&& f) {
    const int depth_before = fs_->depth;
    try {
      f();
    } catch (ParseAbort&) {
      fs_->depth = depth_before;
      synchronize();
    }
  }

  void simple_or_compound() {
    switch (cur_.type) {
      case Tok::If: advance(); if_statement(); return;
      case Tok::While: advance(); while_statement(); return;
      case Tok::For: advance(); for_statement(); return;
      case Tok::Def: advance(); def_statement(); return;
      default: break;
    }
    const Token t = cur_;
    advance();
    switch (t.type) {
      case Tok::Print: print_statement(); break;
      case Tok::Speed: modal_statement(Op::SPEED, "speed"); break;
      case Tok::Acceleration: modal_statement(Op::ACCEL, "acceleration"); break;
      case Tok::Deceleration: modal_statement(Op::DECEL, "deceleration"); break;
      case Tok::Enable: mode_statement(true); break;
      case Tok::Disable: mode_statement(false); break;
      case Tok::Loading: loading_statement(); break;
      case Tok::Move: move_statement(); break;
      case Tok::Moves: motion_statement(plan::MotionKind::Line, "moves", 1, 1); break;
      case Tok::Movec: motion_statement(plan::MotionKind::Arc, "movec", 2, 2); break;
      case Tok::Movesp: motion_statement(plan::MotionKind::Spline, "movesp", 2, 255); break;
      case Tok::Wait: wait_statement(); break;
      case Tok::Sync: emit_op(Op::SYNC, 0); end_statement("'sync'"); break;
      case Tok::Set: set_statement(); break;
      case Tok::Include: include_statement(); break;
      case Tok::Global: global_statement(); break;
      case Tok::Return: return_statement(t); break;
      case Tok::Ident: ident_statement(t); break;
      case Tok::Error: fail(t, t.str);
      default:
        fail(t, "expected a statement, found " + describe(t));
    }
  }

  void print_statement() {
    int n = 0;
    if (!at_statement_end()) {
      do {
        if (n > 0) skip_newlines();
        expression();
        if (++n > 255) fail(prev_, "print takes at most 255 values");
      } while (match(Tok::Comma));
    }
    emit_op8(Op::PRINT, -n, n);
    end_statement("the values of 'print'");
  }

  void modal_statement(Op op, const char* word) {
    const Token at = cur_;
    if (at_statement_end()) fail_expected(std::string("a number after '") + word + "'");
    Ex e = expression();
    if (e.constant && !(e.value > 0 && e.value <= 1))
      report(at, std::string(word) + " must be a fraction of the maximum in (0, 1], found " + format_number(e.value));
    else if (e.kind != Ex::Unknown && e.kind != Ex::Num)
      report(at, std::string("expected a number after '") + word + "', found " + kind_name(e.kind));
    set_loc(at);
    emit_op(op, -1);
    end_statement((std::string("'") + word + "' and its value").c_str());
  }

  static const char* kind_name(Ex::Kind k) {
    switch (k) {
      case Ex::Num: return "a number";
      case Ex::Str: return "a string";
      case Ex::Bool: return "true/false";
      case Ex::Pos: return "a position";
      default: return "a value";
    }
  }

  void mode_statement(bool on) {
    const char* word = on ? "enable" : "disable";
    static const char* kValid = "sinusoidalaccel, sinusoidaldecel, continuouspath or quinticblend";
    if (cur_.type != Tok::Ident) {
      if (cur_.type == Tok::Error) fail(cur_, cur_.str);
      fail(cur_, std::string("expected a mode after '") + word + "' (" + kValid + "), found " + describe(cur_));
    }
    Mode m;
    if (cur_.text == "sinusoidalaccel") m = Mode::SinusoidalAccel;
    else if (cur_.text == "sinusoidaldecel") m = Mode::SinusoidalDecel;
    else if (cur_.text == "continuouspath") m = Mode::ContinuousPath;
    else if (cur_.text == "quinticblend") m = Mode::QuinticBlend;
    else fail(cur_, "unknown mode '" + std::string(cur_.text) + "' after '" + word + "': expected " + kValid);
    advance();
    emit_op8(Op::MODE, 0, static_cast<int>(m) * 2 + (on ? 1 : 0));
    end_statement("the mode");
  }

  void loading_statement() {
    if (check_word("front")) emit_op8(Op::LOADING, 0, 0);
    else if (check_word("top")) emit_op8(Op::LOADING, 0, 1);
    else fail_expected("'front' or 'top' after 'loading'");
    advance();
    end_statement("the loading mode");
  }

  /// `on` or `off` after an I/O statement.
  bool on_off(const char* what) {
    if (check_word("on")) {
      advance();
      return true;
    }
    if (check_word("off")) {
      advance();
      return false;
    }
    fail_expected(std::string("'on' or 'off' after the ") + what + " number");
  }

  void io_number(const char* what) {
    const Token at = cur_;
    if (at_statement_end()) fail_expected(std::string("an ") + what + " number");
    Ex e = expression();
    if (e.constant && !(e.value >= 1 && e.value == std::floor(e.value)))
      report(at, std::string(what) + " number must be a whole number from 1, found " + format_number(e.value));
  }

  void set_statement() {
    const Token kw = prev_;
    if (!check_word("output")) fail_expected("'output' after 'set'");
    advance();
    io_number("output");
    const bool on = on_off("output");
    set_loc(kw);
    emit_op8(Op::SET_OUTPUT, -1, on ? 1 : 0);
    end_statement("'on' or 'off'");
  }

  void wait_statement() {
    const Token kw = prev_;
    if (check_word("input")) {
      advance();
      io_number("input");
      const bool on = on_off("input");
      set_loc(kw);
      emit_op8(Op::WAIT_INPUT, -1, on ? 1 : 0);
      end_statement("'on' or 'off'");
      return;
    }
    const Token at = cur_;
    if (at_statement_end()) fail_expected("a number of seconds or 'input' after 'wait'");
    Ex e = expression();
    if (e.constant && !(e.value >= 0)) report(at, "wait needs a time of 0 seconds or more, found " + format_number(e.value));
    set_loc(kw);
    emit_op(Op::WAIT, -1);
    end_statement("the time of 'wait'");
  }

  void move_statement() {
    const Token kw = prev_;
    if (check(Tok::At) || check(Tok::Hash)) {
      const bool joint = check(Tok::Hash);
      const Token sigil = cur_;
      advance();
      const int count = joint ? robot_.num_joints() : robot_.num_actuators();
      const char* noun = joint ? "joint" : "actuator";
      if (check(Tok::Number)) {
        const Token it = cur_;
        advance();
        if (it.number != std::floor(it.number) || it.text.find_first_of(".eE") != std::string_view::npos)
          fail(it, std::string("expected a whole ") + noun + " number after '" + std::string(sigil.text) + "', found " +
                       describe(it) + " (write e.g. 'move " + std::string(sigil.text) + "3 " + std::string(it.text) + "')");
        if (it.number < 1 || it.number > count)
          report(it, std::string(noun) + " index " + std::string(it.text) + " is out of range: the robot has " +
                         std::to_string(count) + " " + noun + "s (1 to " + std::to_string(count) + ")");
        emit_number(it.number, it);
      } else if (check(Tok::LParen)) {
        advance();
        expression();
        consume(Tok::RParen, "')' after the axis expression");
      } else {
        fail_expected(std::string("a ") + noun + " number after '" + std::string(sigil.text) + "' (e.g. 'move " +
                      std::string(sigil.text) + "3 50')");
      }
      const Token vt = cur_;
      if (at_statement_end()) fail_expected(std::string("the target value of the ") + noun);
      Ex v = expression();
      if (v.kind != Ex::Unknown && v.kind != Ex::Num)
        report(vt, std::string("expected a number as the ") + noun + " target, found " + kind_name(v.kind));
      set_loc(kw);
      emit_op8(Op::MOVE_AXIS, -2, joint ? 1 : 0);
      end_statement("the target of 'move'");
      return;
    }
    motion_statement(plan::MotionKind::PointToPoint, "move", 1, 1);
  }

  void motion_statement(plan::MotionKind kind, const char* word, int min_n, int max_n) {
    const Token kw = prev_;
    int n = 0;
    if (at_statement_end()) fail_expected(std::string("a position after '") + word + "'");
    do {
      if (n > 0) skip_newlines();
      const Token at = cur_;
      Ex e = expression();
      if (e.kind != Ex::Unknown && e.kind != Ex::Pos)
        report(at, std::string("'") + word + "' needs a position (actuator, joint or trans), found " + kind_name(e.kind));
      ++n;
      if (n > max_n) break;
    } while (match(Tok::Comma));
    if (n < min_n || n > max_n) {
      std::string want = min_n == max_n ? std::to_string(min_n) : "at least " + std::to_string(min_n);
      if (n > max_n && max_n > min_n) want = "at most " + std::to_string(max_n);
      report(kw, std::string("'") + word + "' takes " + want + (min_n == 1 && max_n == 1 ? " position" : " positions") +
                     ", found " + std::to_string(n));
    }
    set_loc(kw);
    emit_op(Op::MOVE, -n);
    emit8(static_cast<int>(kind));
    emit8(n);
    end_statement("the positions");
  }

  void global_statement() {
    const Token kw = prev_;
    if (!fs_->is_proc) fail(kw, "'global' is only meaningful inside a procedure (top-level names are global)");
    do {
      if (!check(Tok::Ident)) fail_expected("a variable name after 'global'");
      const std::string name(cur_.text);
      if (is_builtin(name)) fail(cur_, "'" + name + "' is a built-in and cannot be a variable");
      if (fs_->locals.count(name)) fail(cur_, "'" + name + "' is already a local variable of this procedure");
      fs_->declared_globals.insert(name);
      global_index(name);
      advance();
    } while (match(Tok::Comma));
    end_statement("the names");
  }

  void return_statement(const Token& kw) {
    if (!fs_->is_proc) fail(kw, "'return' outside a procedure");
    if (at_statement_end()) {
      emit_op(Op::RETURN_NIL, 0);
    } else {
      expression();
      set_loc(kw);
      emit_op(Op::RETURN, -1);
    }
    end_statement("the value of 'return'");
  }

  void ident_statement(const Token& name) {
    const std::string n(name.text);
    if (check(Tok::Assign)) {
      if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be assigned");
      advance();
      if (at_statement_end()) fail_expected("a value after '='");
      expression();
      set_loc(name);
      store_variable(n);
      end_statement("the value");
      return;
    }
    if (check(Tok::LParen)) {
      if (is_builtin(n)) {
        builtin_call(name);   // a built-in used as a statement: evaluate and drop
        emit_op(Op::POP, -1);
      } else {
        proc_call(name, false);
      }
      end_statement("the call");
      return;
    }
    if (check(Tok::LBracket)) fail(cur_, "positions cannot be changed in place: build a new one (e.g. P = actuator(...))");
    if (check(Tok::Eq)) fail(cur_, "expected '=' to assign to '" + n + "', found '=='");
    if (name.text == "here" && at_statement_end()) fail(name, "'here' is a value: use it in an expression (e.g. P = here)");
    fail_expected("'=' or '(' after '" + n + "'");
  }

  void store_variable(const std::string& name) {
    if (fs_->is_proc && !fs_->declared_globals.count(name)) {
      auto it = fs_->locals.find(name);
      int slot;
      if (it == fs_->locals.end()) {
        slot = new_local(name);
      } else {
        slot = it->second;
      }
      emit_op16(Op::SET_LOCAL, -1, slot);
      return;
    }
    const int g = global_index(name);
    assigned_globals_.insert(g);
    emit_op16(Op::SET_GLOBAL, -1, g);
  }
  int new_local(const std::string& name) {
    const int slot = static_cast<int>(fn().local_names.size());
    if (slot >= 0xffff) fail(prev_, "too many local variables in one procedure");
    fs_->locals.emplace(name, slot);
    fn().local_names.push_back(name);
    return slot;
  }

  void if_statement() {
    const Token kw = prev_;
    std::vector<int> exits;
    int next = -1;
    header([&] {
      condition("if");
      consume(Tok::Then, "'then' after the condition of 'if'");
    });
    next = emit_jump(Op::JUMP_IF_FALSE, -1);
    block();
    while (check(Tok::Elif)) {
      const Token el = cur_;
      advance();
      set_loc(el);
      exits.push_back(emit_jump(Op::JUMP, 0));
      patch_jump(next);
      header([&] {
        condition("elif");
        consume(Tok::Then, "'then' after the condition of 'elif'");
      });
      next = emit_jump(Op::JUMP_IF_FALSE, -1);
      block();
    }
    if (check(Tok::Else)) {
      advance();
      exits.push_back(emit_jump(Op::JUMP, 0));
      patch_jump(next);
      next = -1;
      block();
      while (check(Tok::Else) || check(Tok::Elif)) {   // keep the if together; report once each
        report(cur_, "a second '" + std::string(cur_.text) + "' in the 'if' of line " + std::to_string(kw.line) +
                         " (elif comes before the one else)");
        synchronize();
        block();
      }
    }
    if (next >= 0) patch_jump(next);
    for (int e : exits) patch_jump(e);
    close_block(kw);
    if (!at_statement_end()) fail_expected("end of line after 'end'");
    if (check(Tok::Newline)) advance();
  }

  void condition(const char* word) {
    const Token at = cur_;
    if (check(Tok::Then) || check(Tok::Do) || at_statement_end())
      fail_expected(std::string("a condition after '") + word + "'");
    Ex e = expression();
    if (e.kind != Ex::Unknown && e.kind != Ex::Bool)
      report(at, std::string("the condition of '") + word + "' must be true or false, found " + kind_name(e.kind));
    set_loc(at);
  }

  void while_statement() {
    const Token kw = prev_;
    const int start = here_pc();
    header([&] {
      condition("while");
      consume(Tok::Do, "'do' after the condition of 'while'");
    });
    const int exit = emit_jump(Op::JUMP_IF_FALSE, -1);
    block();
    set_loc(kw);
    emit_op(Op::LOOP, 0);
    emit_back(start);
    patch_jump(exit);
    close_block(kw);
    if (!at_statement_end()) fail_expected("end of line after 'end'");
    if (check(Tok::Newline)) advance();
  }

  void for_statement() {
    const Token kw = prev_;
    bool ok = false;
    bool local = false;
    int var = 0;
    header([&] {
      if (!check(Tok::Ident)) fail_expected("a loop variable after 'for'");
      const Token name = cur_;
      const std::string n(name.text);
      if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be a loop variable");
      advance();
      consume(Tok::Assign, "'=' after the loop variable");
      if (check_word("to")) fail_expected("the start value of the loop");
      expression();
      set_loc(name);
      store_variable(n);
      local = fs_->is_proc && !fs_->declared_globals.count(n);
      var = local ? fs_->locals[n] : global_index(n);
      if (!check_word("to")) fail_expected("'to' after the start value");
      advance();
      expression();
      if (check_word("step")) {
        advance();
        const Token st = cur_;
        Ex s = expression();
        if (s.constant && s.value == 0) report(st, "the step of 'for' must not be 0");
      } else {
        emit_number(1, kw);
      }
      consume(Tok::Do, "'do' after the limit of 'for'");
      ok = true;
    });
    if (!ok) {   // keep the block structure: compile the body, never run it
      const int skip = emit_jump(Op::JUMP, 0);
      block();
      patch_jump(skip);
      close_block(kw);
      if (check(Tok::Newline)) advance();
      return;
    }
    set_loc(kw);
    emit_op(Op::FOR_PREP, 0);
    emit_op(local ? Op::FOR_TEST_L : Op::FOR_TEST_G, 0);
    emit16(var);
    const int exit = static_cast<int>(fn().code.size());
    emit16(0xffff);
    const int body = here_pc();
    block();
    set_loc(kw);
    emit_op(local ? Op::FOR_NEXT_L : Op::FOR_NEXT_G, 0);
    emit16(var);
    emit_back(body);
    patch_jump(exit);
    emit_op8(Op::POPN, -2, 2);
    close_block(kw);
    if (!at_statement_end()) fail_expected("end of line after 'end'");
    if (check(Tok::Newline)) advance();
  }

  void def_statement() {
    const Token kw = prev_;
    FnState* outer = fs_;
    auto f = std::make_shared<Function>();
    FnState state;
    state.fn = f.get();
    state.is_proc = true;
    int proc = -1;
    const bool nested = outer->is_proc || block_depth_ > 0;
    header([&] {
      if (nested) fail(kw, "procedures are defined only at the top level of a file, outside blocks");
      if (!check(Tok::Ident)) fail_expected("a procedure name after 'def'");
      const Token name = cur_;
      const std::string n(name.text);
      if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be redefined");
      advance();
      proc = proc_index(n);
      if (proc_fns_[proc]) {
        const auto& d = proc_def_[proc];
        report(name, "procedure '" + n + "' is already defined at " + *unit_->file_names[d.file] + ":" +
                         std::to_string(d.line));
      }
      f->name = n;
      f->def_file = src_->index;
      f->def_line = name.line;
      consume(Tok::LParen, "'(' after the procedure name");
      fs_ = &state;
      if (!check(Tok::RParen)) {
        do {
          if (!check(Tok::Ident)) fail_expected("a parameter name");
          const std::string p(cur_.text);
          if (is_builtin(p)) fail(cur_, "'" + p + "' is a built-in and cannot be a parameter");
          if (state.locals.count(p)) fail(cur_, "parameter '" + p + "' is given twice");
          new_local(p);
          advance();
        } while (match(Tok::Comma));
      }
      consume(Tok::RParen, "')' after the parameters");
    });
    fs_ = &state;
    f->arity = static_cast<int>(f->local_names.size());
    const int saved_block = block_depth_;
    block_depth_ = 0;
    set_loc(kw);
    block();
    block_depth_ = saved_block;
    set_loc(prev_);
    emit_op(Op::RETURN_NIL, 0);
    fs_ = outer;
    f->num_locals = static_cast<int>(f->local_names.size());
    close_block(kw);
    if (!at_statement_end()) fail_expected("end of line after 'end'");
    if (check(Tok::Newline)) advance();
    if (proc >= 0 && !proc_fns_[proc]) {   // even after a header error: no cascade of "no procedure" errors
      proc_fns_[proc] = f;
      proc_def_[proc] = {f->def_file, f->def_line, f->arity};
      functions_.push_back(f);
    }
  }

  // ---- expressions ----------------------------------------------------------------------
  Ex expression(int prec = P_OR) {
    if (++nesting_ > kMaxNesting) {
      --nesting_;
      fail(cur_, "expression nested too deeply (more than 200 levels)");
    }
    Ex left = prefix();
    for (;;) {
      const int p = infix_prec(cur_.type);
      if (p == P_NONE || p < prec) break;
      left = infix(left, p);
    }
    --nesting_;
    return left;
  }

  static int infix_prec(Tok t) {
    switch (t) {
      case Tok::Or: return P_OR;
      case Tok::And: return P_AND;
      case Tok::Eq: case Tok::Ne: case Tok::Lt: case Tok::Le: case Tok::Gt: case Tok::Ge: return P_CMP;
      case Tok::Plus: case Tok::Minus: return P_TERM;
      case Tok::Star: case Tok::Slash: return P_FACTOR;
      case Tok::LBracket: return P_POSTFIX;
      default: return P_NONE;
    }
  }

  Ex infix(Ex left, int prec) {
    const Token op = cur_;
    advance();
    if (op.type == Tok::LBracket) {
      expression();
      consume(Tok::RBracket, "']' after the index");
      set_loc(op);
      emit_op(Op::INDEX, -1);
      return Ex{Ex::Num};
    }
    if (op.type == Tok::And || op.type == Tok::Or) {
      set_loc(op);
      const int j = emit_jump(op.type == Tok::And ? Op::AND : Op::OR, 0);
      fs_->depth -= 1;   // the left value is popped unless the jump is taken
      if (at_statement_end()) fail_expected("a value after '" + std::string(op.text) + "'");
      expression(prec + 1);
      set_loc(op);
      emit_op(Op::TEST_BOOL, 0);
      patch_jump(j);
      return Ex{Ex::Bool};
    }
    if (at_statement_end() || check(Tok::Then) || check(Tok::Do))
      fail_expected("a value after '" + std::string(op.text) + "'");
    const std::size_t before_right = fn().code.size();
    Ex right = expression(prec + 1);
    set_loc(op);
    // A literal right operand: fuse its CONST into the operator (x + 1, n < 2, i * 2).
    if (right.constant && fn().code.size() == before_right + 3 &&
        fn().code[before_right] == static_cast<std::uint8_t>(Op::CONST) && !(op.type == Tok::Slash && right.value == 0)) {
      Op fused = Op::HALT;
      switch (op.type) {
        case Tok::Plus: fused = Op::ADD_K; break;
        case Tok::Minus: fused = Op::SUB_K; break;
        case Tok::Star: fused = Op::MUL_K; break;
        case Tok::Slash: fused = Op::DIV_K; break;
        case Tok::Lt: fused = Op::LT_K; break;
        case Tok::Le: fused = Op::LE_K; break;
        case Tok::Gt: fused = Op::GT_K; break;
        case Tok::Ge: fused = Op::GE_K; break;
        default: break;
      }
      if (fused != Op::HALT) {
        const int k = fn().code[before_right + 1] | (fn().code[before_right + 2] << 8);
        fn().code.resize(before_right);
        auto& lines = fn().lines;
        while (!lines.empty() && lines.back().pc >= before_right) lines.pop_back();
        fs_->depth -= 1;
        emit_op16(fused, 0, k);
        const bool cmp = fused == Op::LT_K || fused == Op::LE_K || fused == Op::GT_K || fused == Op::GE_K;
        return Ex{cmp ? Ex::Bool : Ex::Num};
      }
    }
    switch (op.type) {
      case Tok::Plus: emit_op(Op::ADD, -1); break;
      case Tok::Minus: emit_op(Op::SUB, -1); break;
      case Tok::Star: emit_op(Op::MUL, -1); break;
      case Tok::Slash:
        if (right.constant && right.value == 0) report(op, "division by zero");
        emit_op(Op::DIV, -1);
        break;
      case Tok::Eq: emit_op(Op::EQ, -1); return Ex{Ex::Bool};
      case Tok::Ne: emit_op(Op::NE, -1); return Ex{Ex::Bool};
      case Tok::Lt: emit_op(Op::LT, -1); return Ex{Ex::Bool};
      case Tok::Le: emit_op(Op::LE, -1); return Ex{Ex::Bool};
      case Tok::Gt: emit_op(Op::GT, -1); return Ex{Ex::Bool};
      case Tok::Ge: emit_op(Op::GE, -1); return Ex{Ex::Bool};
      default: break;
    }
    return Ex{(left.kind == Ex::Str && op.type == Tok::Plus) ? Ex::Str : Ex::Num};
  }

  Ex prefix() {
    const Token t = cur_;
    switch (t.type) {
      case Tok::Number:
        advance();
        emit_number(t.number, t);
        return Ex{Ex::Num, true, t.number};
      case Tok::String:
        advance();
        emit_string(t.str, t);
        return Ex{Ex::Str};
      case Tok::True: advance(); emit_op(Op::TRUE, 1); return Ex{Ex::Bool};
      case Tok::False: advance(); emit_op(Op::FALSE, 1); return Ex{Ex::Bool};
      case Tok::LParen: {
        advance();
        skip_newlines();
        Ex e = expression();
        skip_newlines();
        consume(Tok::RParen, "')' to close '(' at " + std::to_string(t.line) + ":" + std::to_string(t.col));
        return e;
      }
      case Tok::Minus: {
        advance();
        if (check(Tok::Number)) {   // a negative literal: fold it
          const Token n = cur_;
          advance();
          emit_number(-n.number, n);
          return Ex{Ex::Num, true, -n.number};
        }
        expression(P_UNARY);
        set_loc(t);
        emit_op(Op::NEG, 0);
        return Ex{Ex::Num};
      }
      case Tok::Not: {
        advance();
        expression(P_NOT);
        set_loc(t);
        emit_op(Op::NOT, 0);
        return Ex{Ex::Bool};
      }
      case Tok::Ident: {
        advance();
        const std::string n(t.text);
        if (is_builtin(n)) return builtin_call(t);
        if (check(Tok::LParen)) {
          proc_call(t, true);
          return Ex{};
        }
        load_variable(t);
        return Ex{};
      }
      case Tok::Error: fail(t, t.str);
      default: fail_expected("a value (number, string, name, position or '(')");
    }
  }

  void load_variable(const Token& t) {
    const std::string n(t.text);
    set_loc(t);
    if (fs_->is_proc && !fs_->declared_globals.count(n)) {
      auto it = fs_->locals.find(n);
      if (it != fs_->locals.end()) {
        emit_op16(Op::GET_LOCAL, 1, it->second);
        return;
      }
    }
    const int g = global_index(n);
    global_reads_.push_back({g, src_->index, t.line, t.col, t.length()});
    emit_op16(Op::GET_GLOBAL, 1, g);
  }

  /// Comma-separated expressions up to ')'; returns the count and the info of each.
  std::vector<std::pair<Token, Ex>> arguments(const Token& callee) {
    std::vector<std::pair<Token, Ex>> args;
    consume(Tok::LParen, "'(' after '" + std::string(callee.text) + "'");
    skip_newlines();
    if (!check(Tok::RParen)) {
      do {
        skip_newlines();
        const Token at = cur_;
        Ex e = expression();
        args.emplace_back(at, e);
        if (args.size() > 255) fail(at, "at most 255 arguments");
        skip_newlines();
      } while (match(Tok::Comma));
    }
    consume(Tok::RParen, "')' or ',' in the arguments of '" + std::string(callee.text) + "'");
    return args;
  }

  void proc_call(const Token& name, bool need_value) {
    auto args = arguments(name);
    const int n = static_cast<int>(args.size());
    const int p = proc_index(std::string(name.text));
    calls_.push_back({p, n, src_->index, name.line, name.col, name.length()});
    set_loc(name);
    emit_op(Op::CALL, 1 - n);
    emit16(p);
    emit8(n);
    if (need_value) emit_op16(Op::NEED_VALUE, 0, p);
  }

  void argc_error(const Token& name, const std::string& takes, std::size_t found) {
    report(name, std::string(name.text) + "() takes " + takes + ", found " + std::to_string(found));
  }

  Ex builtin_call(const Token& name) {
    const std::string n(name.text);
    if (n == "here") {
      if (check(Tok::LParen)) {
        advance();
        consume(Tok::RParen, "')' after 'here(' (here takes no values)");
      }
      set_loc(name);
      emit_op(Op::HERE, 1);
      return Ex{Ex::Pos};
    }
    if (n == "rxyz" || n == "vect")
      fail(name, n + "(...) is only valid inside trans(rxyz(a, b, c), vect(x, y, z))");
    if (!check(Tok::LParen)) fail_expected("'(' after the built-in '" + n + "'");
    if (n == "trans") return trans_call(name);
    auto args = arguments(name);
    const std::size_t argc = args.size();
    set_loc(name);
    if (n == "actuator" || n == "joint") {
      const bool joint = n == "joint";
      const int count = joint ? robot_.num_joints() : robot_.num_actuators();
      if (static_cast<int>(argc) == count && count > 1) {
        for (std::size_t i = 0; i < argc; ++i) {
          if (args[i].second.kind != Ex::Unknown && args[i].second.kind != Ex::Num)
            report(args[i].first, "expected a number for " + n + " " + std::to_string(i + 1) + ", found " +
                                      kind_name(args[i].second.kind));
        }
        emit_op8(joint ? Op::JOINT : Op::ACTUATOR, 1 - static_cast<int>(argc), static_cast<int>(argc));
      } else if (argc == 1) {
        if (args[0].second.kind != Ex::Unknown && args[0].second.kind != Ex::Pos)
          report(args[0].first, n + "(P) converts a position, found " + std::string(kind_name(args[0].second.kind)) +
                                    " (give " + std::to_string(count) + " values, one per " + n + ")");
        emit_op(joint ? Op::TO_JOINT : Op::TO_ACTUATOR, 0);
      } else {
        argc_error(name, std::to_string(count) + " values (one per " + n + ") or one position to convert", argc);
        emit_op8(Op::POPN, -static_cast<int>(argc), static_cast<int>(argc));
        emit_op(Op::TRUE, 1);   // placeholder, never run: the program has an error
      }
      return Ex{Ex::Pos};
    }
    struct M1 {
      const char* name;
      Math1 m;
    };
    static const M1 kMath[] = {{"sin", Math1::Sin},   {"cos", Math1::Cos},   {"tan", Math1::Tan}, {"asin", Math1::Asin},
                               {"acos", Math1::Acos}, {"sqrt", Math1::Sqrt}, {"abs", Math1::Abs}};
    for (const auto& m : kMath) {
      if (n == m.name) {
        if (argc != 1) {
          argc_error(name, "1 value", argc);
          emit_op8(Op::POPN, -static_cast<int>(argc), static_cast<int>(argc));
          emit_op(Op::TRUE, 1);
        } else {
          emit_op8(Op::MATH1, 0, static_cast<int>(m.m));
        }
        return Ex{Ex::Num};
      }
    }
    if (n == "atan2") {
      if (argc != 2) {
        argc_error(name, "2 values (y, x)", argc);
        emit_op8(Op::POPN, -static_cast<int>(argc), static_cast<int>(argc));
        emit_op(Op::TRUE, 1);
      } else {
        emit_op(Op::ATAN2, -1);
      }
      return Ex{Ex::Num};
    }
    // min, max
    if (argc < 1) {
      argc_error(name, "at least 1 value", argc);
      emit_op(Op::TRUE, 1);
    } else {
      emit_op8(n == "min" ? Op::MIN : Op::MAX, 1 - static_cast<int>(argc), static_cast<int>(argc));
    }
    return Ex{Ex::Num};
  }

  Ex trans_call(const Token& name) {
    advance();   // (
    skip_newlines();
    if (check_word("rxyz")) {
      const Token r = cur_;
      advance();
      auto ra = arguments(r);
      if (ra.size() != 3) argc_error(r, "3 angles (about X, Y, Z, in degrees)", ra.size());
      skip_newlines();
      consume(Tok::Comma, "',' then vect(x, y, z) after rxyz(...)");
      skip_newlines();
      if (!check_word("vect")) fail_expected("vect(x, y, z) after rxyz(...)");
      const Token v = cur_;
      advance();
      auto va = arguments(v);
      if (va.size() != 3) argc_error(v, "3 coordinates (x, y, z, in inches)", va.size());
      skip_newlines();
      consume(Tok::RParen, "')' to close trans(");
      for (auto* list : {&ra, &va})
        for (auto& [tok, e] : *list)
          if (e.kind != Ex::Unknown && e.kind != Ex::Num)
            report(tok, std::string("expected a number in trans(rxyz(...), vect(...)), found ") + kind_name(e.kind));
      set_loc(name);
      if (ra.size() == 3 && va.size() == 3) {
        emit_op(Op::TRANS6, -5);
      } else {
        const int k = static_cast<int>(ra.size() + va.size());
        emit_op8(Op::POPN, -k, k);
        emit_op(Op::TRUE, 1);
      }
      return Ex{Ex::Pos};
    }
    if (check(Tok::RParen)) fail(cur_, "trans() takes trans(rxyz(a, b, c), vect(x, y, z)) or one position to convert");
    const Token at = cur_;
    Ex e = expression();
    skip_newlines();
    if (check(Tok::Comma))
      fail(cur_, "trans() takes trans(rxyz(a, b, c), vect(x, y, z)) or one position to convert, found more values");
    consume(Tok::RParen, "')' to close trans(");
    if (e.kind != Ex::Unknown && e.kind != Ex::Pos)
      report(at, std::string("trans(P) converts a position, found ") + kind_name(e.kind));
    set_loc(name);
    emit_op(Op::TO_TRANS, 0);
    return Ex{Ex::Pos};
  }

  // ---- whole-program checks ---------------------------------------------------------
  void finish_checks() {
    for (const auto& c : calls_) {
      if (proc_fns_[c.proc]) {
        const auto& d = proc_def_[c.proc];
        if (d.arity != c.argc)
          report_at(c.file, c.line, c.col, c.length,
                    "procedure '" + unit_->procs[c.proc] + "' takes " + std::to_string(d.arity) +
                        (d.arity == 1 ? " argument" : " arguments") + ", found " + std::to_string(c.argc));
      } else if (!opt_.allow_unresolved) {
        report_at(c.file, c.line, c.col, c.length, "no procedure named '" + unit_->procs[c.proc] + "'");
      }
    }
    if (opt_.allow_unresolved) return;
    std::unordered_set<int> seen;
    for (const auto& r : global_reads_) {
      if (assigned_globals_.count(r.global) || !seen.insert(r.global).second) continue;
      report_at(r.file, r.line, r.col, r.length, "undefined variable '" + unit_->globals[r.global] + "'");
    }
  }

  const kin::Robot& robot_;
  CompileOptions opt_;
  std::shared_ptr<Unit> unit_;
  std::shared_ptr<Program> program_;
  std::vector<Diagnostic> errors_;
  std::vector<std::shared_ptr<Function>> functions_;
  struct ProcDef {
    int file = 0, line = 0, arity = 0;
  };
  std::vector<std::shared_ptr<const Function>> proc_fns_;
  std::vector<ProcDef> proc_def_;
  std::unordered_map<std::string, int> global_ids_, proc_ids_;
  std::unordered_set<int> assigned_globals_;
  std::vector<GlobalRead> global_reads_;
  std::vector<CallSite> calls_;
  std::vector<std::string> include_stack_;
  std::unordered_set<std::string> included_;   // canonical paths of files already included

  FnState* fs_ = nullptr;
  SourceFile* src_ = nullptr;
  std::unique_ptr<Lexer> lex_;
  Token cur_, prev_;
  int loc_file_ = 0, loc_line_ = 0, loc_col_ = 0;
  int nesting_ = 0;
  int block_depth_ = 0;
};

}  // namespace

std::string source_line(std::string_view text, int line, int first) {
  if (line < first) return {};
  std::size_t pos = 0;
  for (int l = first; l < line; ++l) {
    pos = text.find('\n', pos);
    if (pos == std::string_view::npos) return {};
    ++pos;
  }
  std::size_t end = text.find('\n', pos);
  std::string s(text.substr(pos, end == std::string_view::npos ? std::string_view::npos : end - pos));
  if (!s.empty() && s.back() == '\r') s.pop_back();
  return s;
}

CompileResult compile_source_with(std::string_view text, const std::string& name, const kin::Robot& robot,
                                  const CompileOptions& opt) {
  Compiler c(robot, opt);
  std::error_code ec;
  fs::path cwd = fs::current_path(ec);
  return c.compile_text(std::string(text), name, cwd, "<source:" + name + ">");
}

CompileResult compile_source(std::string_view text, const std::string& name, const kin::Robot& robot) {
  return compile_source_with(text, name, robot, CompileOptions{});
}

CompileResult compile_file(const std::string& path, const kin::Robot& robot) {
  std::error_code fec;
  const bool regular = fs::is_regular_file(path, fec);
  std::ifstream in;
  if (regular) in.open(path, std::ios::binary);
  if (!regular || !in) {
    CompileResult r;
    Diagnostic d;
    d.file = path;
    d.message = regular || !fs::exists(path, fec) ? std::string("cannot open '") + path + "': " + std::strerror(errno)
                                                  : std::string("'") + path + "' is not a program file";
    r.errors.push_back(std::move(d));
    return r;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  fs::path p(path);
  std::error_code ec;
  fs::path canon = fs::weakly_canonical(p, ec);
  Compiler c(robot, CompileOptions{});
  return c.compile_text(ss.str(), path, p.parent_path(), ec ? path : canon.string());
}

}  // namespace ups::lang

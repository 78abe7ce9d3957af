// The parser: tokens -> syntax tree (ast.hpp). Recursive descent for statements, Pratt
// (precedence climbing) for expressions; each rule's grammar, in EBNF, is in the comment
// above the function that parses it. Terminals are in quotes; NAME, NUMBER, STRING, NL (a
// newline) and EOF are tokens of lexer.cpp.
//
// Besides the syntax, the parser does what Lua's parser does beside it: it resolves each name
// as it is read (a local slot or a global index; a name assigned anywhere in a procedure is
// local to the whole call, predeclare_locals), and it checks what the text settles (value
// counts, literal values, the kinds of operands whose kind is known). It emits no code: each top-level
// statement, and each `def`, goes to the TreeSink (the code generator) as soon as it is
// complete, and the tree's storage is then reused.
//
// Errors are collected, never thrown to the caller: a statement that fails to parse is
// skipped up to its newline and parsing goes on, so every error of every file is reported in
// one run. A failure unwinds with ParseAbort to the statement (or the compound statement's
// header) that catches it; everything the parser changes on the way down — the current
// function, the nesting depth, the block depth, the current file — is restored by a guard on
// the way up, so the errors after the first are the real ones.
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "compiler.hpp"
#include "lexer.hpp"

namespace ups::lang {

namespace {

namespace fs = std::filesystem;
using ast::Id;
using ast::kNone;

struct ParseAbort {};

enum Prec { P_NONE, P_OR, P_AND, P_NOT, P_CMP, P_TERM, P_FACTOR, P_UNARY, P_POW, P_POSTFIX };

/// What the parser knows about an expression it just read: its node and its kind.
struct Ex {
  enum Kind { Unknown, Num, Str, Bool, Pos, List } kind = Unknown;
  bool constant = false;   // a literal number (value below)
  double value = 0;
  Id id = kNone;
};

constexpr int kMaxNesting = 200;

bool is_builtin(std::string_view w) {
  static const char* const kNames[] = {
#define MATH1(id, name, domain, value, error) name,
#define POSITION(id, name, space, build, convert) name,
#define FUNC(id, name) name,
#include "builtins.def"
  };
  for (const char* b : kNames)
    if (w == b) return true;
  return false;
}

/// "sinusoidalaccel, sinusoidaldecel, continuouspath or quinticblend", from builtins.def.
std::string mode_list() {
  static const char* const kNames[] = {
#define MODE(id, name, apply) name,
#include "builtins.def"
  };
  const std::size_t n = sizeof kNames / sizeof kNames[0];
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += (i == 0 ? "" : i + 1 == n ? " or " : ", ") + std::string(kNames[i]);
  return s;
}

/// "'front' or 'top'", from builtins.def.
std::string loading_list() {
  static const char* const kNames[] = {
#define LOADING(id, name, value) name,
#include "builtins.def"
  };
  const std::size_t n = sizeof kNames / sizeof kNames[0];
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += (i == 0 ? "" : i + 1 == n ? " or " : ", ") + ("'" + std::string(kNames[i]) + "'");
  return s;
}

/// Edit distance with transpositions (optimal string alignment), at most `limit + 1`.
int edit_distance(std::string_view a, std::string_view b, int limit) {
  const int n = static_cast<int>(a.size()), m = static_cast<int>(b.size());
  if (std::abs(n - m) > limit) return limit + 1;
  std::vector<int> prev2(static_cast<std::size_t>(m + 1)), prev(static_cast<std::size_t>(m + 1)), cur(static_cast<std::size_t>(m + 1));
  for (int j = 0; j <= m; ++j) prev[static_cast<std::size_t>(j)] = j;
  for (int i = 1; i <= n; ++i) {
    cur[0] = i;
    for (int j = 1; j <= m; ++j) {
      const auto J = static_cast<std::size_t>(j);
      const int cost = a[static_cast<std::size_t>(i - 1)] == b[J - 1] ? 0 : 1;
      cur[J] = std::min({prev[J] + 1, cur[J - 1] + 1, prev[J - 1] + cost});
      if (i > 1 && j > 1 && a[static_cast<std::size_t>(i - 1)] == b[J - 2] && a[static_cast<std::size_t>(i - 2)] == b[J - 1])
        cur[J] = std::min(cur[J], prev2[J - 2] + 1);
    }
    prev2.swap(prev);
    prev.swap(cur);
  }
  return prev[static_cast<std::size_t>(m)];
}

std::string lower(std::string_view w) {
  std::string s(w);
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// The candidate closest to `word` (the same but for case first, then within an edit
/// distance of 1 for words of 3 or 4 letters, 2 for longer ones), or "".
std::string closest(std::string_view word, const std::vector<std::string_view>& candidates) {
  const std::string lw = lower(word);
  for (std::string_view c : candidates)
    if (c != word && lower(c) == lw) return std::string(c);
  const int limit = word.size() <= 2 ? 0 : word.size() <= 4 ? 1 : 2;   // no guesses at x or P
  if (limit == 0) return {};
  std::string best;
  int best_d = limit + 1;
  for (std::string_view c : candidates) {
    if (c == word) continue;
    const int d = edit_distance(lw, lower(c), limit);
    if (d < best_d) {
      best_d = d;
      best = std::string(c);
    }
  }
  return best;
}

/// " (did you mean 'x'?)" or "".
std::string did_you_mean(const std::string& s) { return s.empty() ? "" : " (did you mean '" + s + "'?)"; }

std::vector<std::string_view> keyword_names() {
  std::size_t n = 0;
  const std::string_view* k = Lexer::keywords(n);
  return std::vector<std::string_view>(k, k + n);
}
std::vector<std::string_view> builtin_names() {
  static const char* const kNames[] = {
#define MATH1(id, name, domain, value, error) name,
#define POSITION(id, name, space, build, convert) name,
#define FUNC(id, name) name,
#include "builtins.def"
  };
  return std::vector<std::string_view>(std::begin(kNames), std::end(kNames));
}

/// Name resolution of the function being parsed.
struct Scope {
  ast::Function* fn = nullptr;
  bool is_proc = false;
  std::unordered_map<std::string, int> locals;
  std::unordered_set<std::string> declared_globals;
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
  ast::Loc loc;
};
struct GlobalRead {
  int global;
  ast::Loc loc;
};

/// Sets `var` to `value` and puts the old value back when the scope ends, however it ends.
template <class T>
class Restore {
 public:
  Restore(T& var, T value) : var_(var), old_(std::move(var)) { var_ = std::move(value); }
  ~Restore() { var_ = std::move(old_); }
  Restore(const Restore&) = delete;
  Restore& operator=(const Restore&) = delete;

 private:
  T& var_;
  T old_;
};

/// A run of items collected on one of the parser's stacks: a nested run (a block inside a
/// block, a call inside the arguments of a call) goes above it and is cut back before this
/// one goes on, and this one is cut back when its scope ends. No allocation per block or call.
template <class T>
class Run {
 public:
  explicit Run(std::vector<T>& stack) : s_(stack), base_(stack.size()) {}
  ~Run() { s_.resize(base_); }
  Run(const Run&) = delete;
  Run& operator=(const Run&) = delete;
  void push(T v) { s_.push_back(std::move(v)); }
  std::size_t size() const { return s_.size() - base_; }
  const T& operator[](std::size_t i) const { return s_[base_ + i]; }
  const T* data() const { return s_.data() + base_; }

 private:
  std::vector<T>& s_;
  std::size_t base_;
};

/// An argument as the checks need it: where it starts and what is known of it.
using Arg = std::pair<ast::Loc, Ex>;

class Parser {
 public:
  Parser(const kin::Robot& robot, const CompileOptions& opt, Unit& unit, Reporter& rep, TreeSink& sink)
      : robot_(robot), opt_(opt), unit_(unit), rep_(rep), sink_(sink) {}

  void parse_main(const SourceText& main) {
    main_.name = "<main>";
    main_.is_main = true;
    Scope scope;
    scope.fn = &main_;
    Restore<Scope*> in_main(scope_, &scope);
    const int file = add_file(main.name, main.text, opt_.first_line);
    main_.def_file = file;
    sink_.begin_main(main_);
    SourceFile src{file, main.text, main.dir, main.canonical};
    parse_file(src);
    finish_checks();
  }

 private:
  // ---- files and errors ---------------------------------------------------------------
  int add_file(const std::string& name, const std::string& text, int first_line = 1) {
    unit_.file_names.push_back(std::make_shared<const std::string>(name));
    unit_.file_texts.push_back(std::make_shared<const std::string>(text));
    unit_.first_lines.push_back(first_line);
    return static_cast<int>(unit_.file_names.size()) - 1;
  }

  ast::Loc loc_of(const Token& t) const {
    const bool point = t.type == Tok::Newline || t.type == Tok::Eof;
    return {src_->index, t.line, t.col, point ? 1 : t.length()};
  }
  /// An error that does not stop the statement (the parse can go on).
  void report(const Token& t, const std::string& msg) { rep_.at(loc_of(t), msg); }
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
  /// At a newline inside brackets: the next line continues them only when it starts with
  /// `a` or `b` (a closing bracket, a comma); then the newlines are skipped. Otherwise they
  /// stay, so an unclosed bracket is an error at the end of its own line and the next line
  /// is parsed as the statement it is.
  void continue_line_if(Tok a, Tok b = Tok::Eof) {
    if (!check(Tok::Newline)) return;
    Lexer ahead = *lex_;
    Token t = ahead.next();
    while (t.type == Tok::Newline) t = ahead.next();
    if (t.type == a || (b != Tok::Eof && t.type == b)) skip_newlines();
  }
  bool at_statement_end() const {
    return check(Tok::Newline) || check(Tok::Eof) || check(Tok::End) || check(Tok::Elif) || check(Tok::Else);
  }
  // end_of_statement = NL | EOF | (before) 'end' | 'elif' | 'else'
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

  // ---- nodes ----------------------------------------------------------------------------
  Id add(ast::Expr e) {
    t_.exprs.push_back(e);
    return static_cast<Id>(t_.exprs.size()) - 1;
  }
  Id add(ast::Stmt s) {
    t_.stmts.push_back(s);
    return static_cast<Id>(t_.stmts.size()) - 1;
  }
  /// A node whose own instruction is located at token `at`.
  ast::Expr located(ast::Ex kind, const Token& at) {
    ast::Expr e;
    e.kind = kind;
    e.located = true;
    e.loc = loc_of(at);
    return e;
  }
  Id number(double x, const Token& at) {
    ast::Expr e;
    e.kind = ast::Ex::Number;
    e.number = x;
    e.loc = loc_of(at);
    return add(e);
  }
  ast::Stmt stmt(ast::St kind) {
    ast::Stmt s;
    s.kind = kind;
    s.loc = stmt_loc_;
    return s;
  }
  /// The statement being parsed is `s`: statement() adds it to its block once every run of
  /// the statement's own parse is closed.
  void add_stmt(const ast::Stmt& s) { done_ = add(s); }

  int global_index(const std::string& name) {
    auto it = global_ids_.find(name);
    if (it != global_ids_.end()) return it->second;
    const int id = static_cast<int>(unit_.globals.size());
    unit_.globals.push_back(name);
    global_ids_.emplace(name, id);
    return id;
  }
  int proc_index(const std::string& name) {
    auto it = proc_ids_.find(name);
    if (it != proc_ids_.end()) return it->second;
    const int id = static_cast<int>(unit_.procs.size());
    unit_.procs.push_back(name);
    proc_ids_.emplace(name, id);
    proc_def_.push_back({});
    return id;
  }

  // ---- files ----------------------------------------------------------------------------
  // file = { NL | statement } EOF
  void parse_file(SourceFile& src) {
    Restore<SourceFile*> file(src_, &src);
    Restore<std::unique_ptr<Lexer>> lexer(lex_, std::make_unique<Lexer>(src.text, unit_.first_lines[src.index]));
    Restore<Token> cur(cur_, Token{}), prev(prev_, Token{});
    include_stack_.push_back(src.canonical);
    struct Pop {
      std::vector<std::string>& s;
      ~Pop() { s.pop_back(); }
    } pop{include_stack_};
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
      {
        Run<Id> top(ids_);   // a top-level statement (none for def, include, global)
        Restore<Run<Id>*> into(out_, &top);
        statement();
        for (std::size_t i = 0; i < top.size(); ++i) sink_.main_statement(t_, top[i]);
      }
      t_.clear();   // delivered: nothing refers to these nodes any more
    }
  }

  // include_stmt = 'include' STRING
  void include_statement() {
    const Token kw = prev_;
    if (scope_->is_proc || block_depth_ > 0) fail(kw, "'include' is only allowed at the top level of a file, outside blocks");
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
    parse_file(sub);   // the included file's statements come where the include is
    included_.insert(key);
  }

  // ---- statements -----------------------------------------------------------------------
  // statement = if_stmt | while_stmt | for_stmt | def_stmt | simple_stmt
  void statement() {
    const Token start = cur_;
    Restore<ast::Loc> at(stmt_loc_, loc_of(start));
    done_ = kNone;
    try {
      simple_or_compound();
    } catch (ParseAbort&) {
      synchronize();
    }
    const Id s = done_;   // a compound statement is kept even when its `end` line has an error
    done_ = kNone;
    if (s != kNone) out_->push(s);
  }

  /// Statements until one of `end`, `elif`, `else` or the end of the file.
  // block = { NL | statement }
  ast::List block() {
    if (nesting_ + 1 > kMaxNesting) fail(cur_, "blocks nested too deeply (more than 200 levels)");
    Restore<int> nest(nesting_, nesting_ + 1);
    Restore<int> depth(block_depth_, block_depth_ + 1);
    Run<Id> body(ids_);
    Restore<Run<Id>*> into(out_, &body);
    for (;;) {
      skip_newlines();
      if (check(Tok::Eof) || check(Tok::End) || check(Tok::Elif) || check(Tok::Else)) break;
      statement();
    }
    return t_.list(body.data(), body.size());
  }
  void close_block(const Token& opener) {
    if (check(Tok::End)) {
      advance();
      return;
    }
    report(cur_, "expected 'end' to close '" + std::string(opener.text) + "' (line " + std::to_string(opener.line) +
                     "), found " + describe(cur_));
  }
  /// After a compound statement's `end`: the end of its line.
  void end_compound() {
    if (!at_statement_end()) fail_expected("end of line after 'end'");
    if (check(Tok::Newline)) advance();
  }

  /// Header of a compound statement: on error, skip to the end of the line and carry on
  /// with the body, so the block structure survives. Returns whether the header parsed.
  template <class F>
  bool header(F&& f) {
    try {
      f();
      return true;
    } catch (ParseAbort&) {
      synchronize();
      return false;
    }
  }

  // simple_stmt = ( print_stmt | modal_stmt | mode_stmt | loading_stmt | move_stmt
  //               | motion_stmt | wait_stmt | 'sync' | set_stmt | include_stmt
  //               | global_stmt | return_stmt | name_stmt ) end_of_statement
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
      case Tok::Payload: payload_statement(); break;
      case Tok::Linearspeed: tool_statement(0, "linearspeed", "in/s"); break;
      case Tok::Angularspeed: tool_statement(1, "angularspeed", "deg/s"); break;
      case Tok::Blendzone: tool_statement(2, "blendzone", "in"); break;
      case Tok::Enable: mode_statement(true); break;
      case Tok::Disable: mode_statement(false); break;
      case Tok::Loading: loading_statement(); break;
      case Tok::Carriage: carriage_statement(); break;
      case Tok::Move: move_statement(); break;
      case Tok::Moves: motion_statement(plan::MotionKind::Line, "moves", 1, 1); break;
      case Tok::Movec: motion_statement(plan::MotionKind::Arc, "movec", 2, 2); break;
      case Tok::Movesp: motion_statement(plan::MotionKind::Spline, "movesp", 2, 255); break;
      case Tok::Wait: wait_statement(); break;
      case Tok::Sync:
        add_stmt(stmt(ast::St::Sync));
        end_statement("'sync'");
        break;
      case Tok::Set: set_statement(); break;
      case Tok::Include: include_statement(); break;
      case Tok::Global: global_statement(); break;
      case Tok::Return: return_statement(t); break;
      case Tok::Frame: frame_statement(t); break;
      case Tok::Tool: tool_statement(t); break;
      case Tok::Pulse: pulse_statement(t); break;
      case Tok::Ident: ident_statement(t); break;
      case Tok::Error: fail(t, t.str);
      default:
        fail(t, "expected a statement, found " + describe(t));
    }
  }

  // print_stmt = 'print' [ expr { ',' { NL } expr } ]
  void print_statement() {
    Run<Id> args(ids_);
    if (!at_statement_end()) {
      do {
        if (args.size() > 0) skip_newlines();
        args.push(expression().id);
        if (args.size() > 255) fail(prev_, "print takes at most 255 values");
      } while (match(Tok::Comma));
    }
    ast::Stmt s = stmt(ast::St::Print);
    s.args = t_.list(args.data(), args.size());
    end_statement("the values of 'print'");
    add_stmt(s);
  }

  // modal_stmt = ( 'speed' | 'acceleration' | 'deceleration' ) expr
  void modal_statement(Op op, const char* word) {
    const Token at = cur_;
    if (at_statement_end()) fail_expected(std::string("a number after '") + word + "'");
    Ex e = expression();
    if (e.constant && !(e.value > 0 && e.value <= 1))
      report(at, std::string(word) + " must be a fraction of the maximum in (0, 1], found " + format_number(e.value));
    else if (e.kind != Ex::Unknown && e.kind != Ex::Num)
      report(at, std::string("expected a number after '") + word + "', found " + kind_name(e.kind));
    ast::Stmt s = stmt(ast::St::Modal);
    s.op = op;
    s.a = e.id;
    s.at = loc_of(at);
    end_statement((std::string("'") + word + "' and its value").c_str());
    add_stmt(s);
  }

  // payload_stmt = 'payload' expr   (lb; the robot's payload_max is checked when it runs)
  void payload_statement() {
    const Token at = cur_;
    if (at_statement_end()) fail_expected("a mass in lb after 'payload'");
    Ex e = expression();
    if (e.constant && !(e.value >= 0))
      report(at, "payload must be a mass in lb from 0, found " + format_number(e.value));
    else if (e.kind != Ex::Unknown && e.kind != Ex::Num)
      report(at, std::string("expected a number after 'payload', found ") + kind_name(e.kind));
    ast::Stmt s = stmt(ast::St::Modal);
    s.op = Op::PAYLOAD;
    s.a = e.id;
    s.at = loc_of(at);
    end_statement("'payload' and its value");
    add_stmt(s);
  }

  // tool_stmt = ( 'linearspeed' | 'angularspeed' | 'blendzone' ) expr   (in/s, deg/s, in; ≥ 0)
  void tool_statement(int which, const char* word, const char* unit) {
    const Token at = cur_;
    if (at_statement_end()) fail_expected(std::string("a number after '") + word + "'");
    Ex e = expression();
    if (e.constant && !(e.value >= 0))
      report(at, std::string(word) + " must be a number of " + unit + " (0 or more), found " + format_number(e.value));
    else if (e.kind != Ex::Unknown && e.kind != Ex::Num)
      report(at, std::string("expected a number after '") + word + "', found " + kind_name(e.kind));
    ast::Stmt s = stmt(ast::St::Modal);
    s.op = Op::TOOL_LIMIT;
    s.m = which;
    s.a = e.id;
    s.at = loc_of(at);
    end_statement((std::string("'") + word + "' and its value").c_str());
    add_stmt(s);
  }

  static const char* kind_name(Ex::Kind k) {
    switch (k) {
      case Ex::Num: return "a number";
      case Ex::Str: return "a string";
      case Ex::Bool: return "true/false";
      case Ex::Pos: return "a position";
      case Ex::List: return "a list";
      default: return "a value";
    }
  }

  // mode_stmt = ( 'enable' | 'disable' ) MODE        MODE: a name of builtins.def
  void mode_statement(bool on) {
    const char* word = on ? "enable" : "disable";
    const std::string valid = mode_list();
    if (cur_.type != Tok::Ident) {
      if (cur_.type == Tok::Error) fail(cur_, cur_.str);
      fail(cur_, std::string("expected a mode after '") + word + "' (" + valid + "), found " + describe(cur_));
    }
    int m = -1;
    for (int i = 0; i < static_cast<int>(Mode::COUNT_); ++i)
      if (cur_.text == mode_name(static_cast<Mode>(i))) m = i;
    if (m < 0) {
      std::vector<std::string_view> modes;
      for (int i = 0; i < static_cast<int>(Mode::COUNT_); ++i) modes.push_back(mode_name(static_cast<Mode>(i)));
      const std::string near = closest(cur_.text, modes);
      fail(cur_, "unknown mode '" + std::string(cur_.text) + "' after '" + word + "'" + did_you_mean(near) + ": expected " + valid);
    }
    advance();
    ast::Stmt s = stmt(ast::St::Mode);
    s.m = static_cast<std::uint8_t>(m * 2 + (on ? 1 : 0));
    end_statement("the mode");
    add_stmt(s);
  }

  // loading_stmt = 'loading' LOADING                 LOADING: a name of builtins.def
  void loading_statement() {
    int m = -1;
    for (int i = 0; i < static_cast<int>(Loading::COUNT_); ++i)
      if (check_word(loading_name(static_cast<Loading>(i)))) m = i;
    if (m < 0) fail_expected(loading_list() + " after 'loading'");
    advance();
    ast::Stmt s = stmt(ast::St::Loading);
    s.m = static_cast<std::uint8_t>(m);
    end_statement("the loading mode");
    add_stmt(s);
  }

  // carriage_stmt = 'carriage' expr                  the carriage (Eq. 23's b_z) to expr inches
  void carriage_statement() {
    const Token kw = prev_;
    if (at_statement_end()) fail_expected("the carriage's target (inches) after 'carriage'");
    Ex e = expression();
    ast::Stmt s = stmt(ast::St::Carriage);
    s.a = e.id;
    s.at = loc_of(kw);
    end_statement("the carriage's target");
    add_stmt(s);
  }

  // on_off = 'on' | 'off'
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

  // io_number = expr
  Id io_number(const char* what) {
    const Token at = cur_;
    if (at_statement_end()) fail_expected(std::string("an ") + what + " number");
    Ex e = expression();
    if (e.constant && !(e.value >= 1 && e.value == std::floor(e.value)))
      report(at, std::string(what) + " number must be a whole number from 1, found " + format_number(e.value));
    else if (e.constant && opt_.io_count > 0 && e.value > opt_.io_count)
      report(at, std::string(what) + " number " + format_number(e.value) + " is out of range: the driver has " +
                     std::to_string(opt_.io_count) + " " + what + "s (1 to " + std::to_string(opt_.io_count) + ")");
    return e.id;
  }

  // set_stmt = 'set' 'output' io_number on_off
  void set_statement() {
    const Token kw = prev_;
    if (!check_word("output")) fail_expected("'output' after 'set'");
    advance();
    ast::Stmt s = stmt(ast::St::SetOutput);
    s.a = io_number("output");
    s.m = on_off("output") ? 1 : 0;
    s.at = loc_of(kw);
    end_statement("'on' or 'off'");
    add_stmt(s);
  }

  // wait_stmt = 'wait' ( 'input' io_number on_off | expr )
  void wait_statement() {
    const Token kw = prev_;
    if (check_word("input")) {
      advance();
      const Id n = io_number("input");
      const bool on = on_off("input");
      if (check_word("timeout")) {   // an error at this line when the time is up
        advance();
        ast::Stmt s = stmt(ast::St::WaitInputT);
        s.a = n;
        s.b = timeout_value();
        s.m = static_cast<std::uint8_t>((on ? 1 : 0) | 2);
        s.at = loc_of(kw);
        end_statement("the timeout");
        add_stmt(s);
        return;
      }
      ast::Stmt s = stmt(ast::St::WaitInput);
      s.a = n;
      s.m = on ? 1 : 0;
      s.at = loc_of(kw);
      end_statement("'on', 'off' or 'timeout SECONDS'");
      add_stmt(s);
      return;
    }
    const Token at = cur_;
    if (at_statement_end()) fail_expected("a number of seconds or 'input' after 'wait'");
    Ex e = expression();
    if (e.constant && !(e.value >= 0)) report(at, "wait needs a time of 0 seconds or more, found " + format_number(e.value));
    ast::Stmt s = stmt(ast::St::Wait);
    s.a = e.id;
    s.at = loc_of(kw);
    end_statement("the time of 'wait'");
    add_stmt(s);
  }

  // timeout = expr                      (seconds, 0 or more)
  Id timeout_value() {
    const Token at = cur_;
    if (at_statement_end() || check(Tok::Then) || check(Tok::Do)) fail_expected("a number of seconds after 'timeout'");
    Ex e = expression(P_TERM);
    if (e.constant && !(e.value >= 0)) report(at, "a timeout of 0 seconds or more, found " + format_number(e.value));
    else if (e.kind != Ex::Unknown && e.kind != Ex::Num)
      report(at, std::string("expected a number of seconds after 'timeout', found ") + kind_name(e.kind));
    return e.id;
  }

  // wait_expr = 'wait' 'input' io_number on_off 'timeout' timeout      (a value: whether it came)
  Ex wait_expression(const Token& kw) {
    if (!check_word("input")) fail_expected("'input' after 'wait' in a value (wait input N on timeout T)");
    advance();
    ast::Expr e = located(ast::Ex::WaitInput, kw);
    e.a = io_number("input");
    const bool on = on_off("input");
    if (!check_word("timeout"))
      fail_expected("'timeout SECONDS': as a value, 'wait input' gives whether the input came in time");
    advance();
    e.b = timeout_value();
    e.m = on ? 1 : 0;
    return Ex{Ex::Bool, false, 0, add(e)};
  }

  // pulse_stmt = 'pulse' 'output' io_number expr
  void pulse_statement(const Token& kw) {
    if (!check_word("output")) fail_expected("'output' after 'pulse'");
    advance();
    ast::Stmt s = stmt(ast::St::Pulse);
    s.a = io_number("output");
    const Token at = cur_;
    if (at_statement_end()) fail_expected("the pulse's length in seconds");
    Ex t = expression();
    if (t.constant && !(t.value >= 0)) report(at, "a pulse of 0 seconds or more, found " + format_number(t.value));
    s.b = t.id;
    s.at = loc_of(kw);
    end_statement("the pulse's length");
    add_stmt(s);
  }

  // frame_stmt = 'frame' ( 'base' | NAME '=' expr | expr )
  void frame_statement(const Token& kw) {
    ast::Stmt s = stmt(ast::St::Frame);
    s.at = loc_of(kw);
    if (check_word("base")) {
      advance();
      end_statement("'frame base'");
      add_stmt(s);
      return;
    }
    if (at_statement_end()) fail_expected("a trans position, 'NAME = trans(...)' or 'base' after 'frame'");
    if (check(Tok::Ident)) {   // frame NAME = expr: assign, then make it the frame
      Lexer ahead = *lex_;
      if (ahead.next().type == Tok::Assign) {
        const Token name = cur_;
        const std::string n(name.text);
        if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be assigned");
        advance();
        advance();   // =
        const Token at = cur_;
        if (at_statement_end()) fail_expected("a trans position after '='");
        Ex e = expression();
        check_pose(e, at, "frame");
        s.a = e.id;
        s.b = 1;
        s.at2 = loc_of(name);
        store_variable(n, s);
        end_statement("the frame");
        add_stmt(s);
        return;
      }
    }
    const Token at = cur_;
    Ex e = expression();
    check_pose(e, at, "frame");
    s.a = e.id;
    end_statement("the frame");
    add_stmt(s);
  }
  void check_pose(const Ex& e, const Token& at, const char* word) {
    if (e.kind != Ex::Unknown && e.kind != Ex::Pos)
      report(at, std::string("'") + word + "' needs a trans position, found " + kind_name(e.kind));
  }

  // tool_stmt = 'tool' expr
  void tool_statement(const Token& kw) {
    const Token at = cur_;
    if (at_statement_end()) fail_expected("the tool's pose after 'tool' (trans(rxyz(a, b, c), vect(x, y, z)))");
    Ex e = expression();
    check_pose(e, at, "tool");
    ast::Stmt s = stmt(ast::St::Tool);
    s.a = e.id;
    s.at = loc_of(kw);
    end_statement("the tool");
    add_stmt(s);
  }

  // move_stmt = 'move' ( ( '@' | '#' ) ( NUMBER | '(' expr ')' ) expr | expr )
  void move_statement() {
    const Token kw = prev_;
    if (check(Tok::At) || check(Tok::Hash)) {
      const bool joint = check(Tok::Hash);
      const Token sigil = cur_;
      advance();
      const int count = joint ? robot_.num_joints() : robot_.num_actuators();
      const char* noun = joint ? "joint" : "actuator";
      Id index = kNone;
      if (check(Tok::Number)) {
        const Token it = cur_;
        advance();
        if (it.too_large) fail(it, it.str);
        if (it.number != std::floor(it.number) || it.text.find_first_of(".eE") != std::string_view::npos)
          fail(it, std::string("expected a whole ") + noun + " number after '" + std::string(sigil.text) + "', found " +
                       describe(it) + " (write e.g. 'move " + std::string(sigil.text) + "3 " + std::string(it.text) + "')");
        if (it.number < 1 || it.number > count)
          report(it, std::string(noun) + " index " + std::string(it.text) + " is out of range: the robot has " +
                         std::to_string(count) + " " + noun + "s (1 to " + std::to_string(count) + ")");
        index = number(it.number, it);
      } else if (check(Tok::LParen)) {
        advance();
        index = expression().id;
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
      ast::Stmt s = stmt(ast::St::MoveAxis);
      s.m = joint ? 1 : 0;
      s.a = index;
      s.b = v.id;
      s.at = loc_of(kw);
      end_statement("the target of 'move'");
      add_stmt(s);
      return;
    }
    motion_statement(plan::MotionKind::PointToPoint, "move", 1, 1);
  }

  // motion_stmt = ( 'move' | 'moves' | 'movec' | 'movesp' ) expr { ',' { NL } expr }
  void motion_statement(plan::MotionKind kind, const char* word, int min_n, int max_n) {
    const Token kw = prev_;
    Run<Id> points(ids_);
    int n = 0;
    if (at_statement_end()) fail_expected(std::string("a position after '") + word + "'");
    do {
      if (n > 0) skip_newlines();
      const Token at = cur_;
      Ex e = expression();
      if (e.kind != Ex::Unknown && e.kind != Ex::Pos)
        report(at, std::string("'") + word + "' needs a position (actuator, joint or trans), found " + kind_name(e.kind));
      points.push(e.id);
      ++n;
      if (n > max_n) break;
    } while (match(Tok::Comma));
    if (n < min_n || n > max_n) {
      std::string want = min_n == max_n ? std::to_string(min_n) : "at least " + std::to_string(min_n);
      if (n > max_n && max_n > min_n) want = "at most " + std::to_string(max_n);
      report(kw, std::string("'") + word + "' takes " + want + (min_n == 1 && max_n == 1 ? " position" : " positions") +
                     ", found " + std::to_string(n));
    }
    ast::Stmt s = stmt(ast::St::Move);
    s.m = static_cast<std::uint8_t>(kind);
    s.args = t_.list(points.data(), points.size());
    s.at = loc_of(kw);
    end_statement("the positions");
    add_stmt(s);
  }

  // global_stmt = 'global' NAME { ',' NAME }
  void global_statement() {
    const Token kw = prev_;
    if (!scope_->is_proc) fail(kw, "'global' is only meaningful inside a procedure (top-level names are global)");
    do {
      if (!check(Tok::Ident)) fail_expected("a variable name after 'global'");
      const std::string name(cur_.text);
      if (is_builtin(name)) fail(cur_, "'" + name + "' is a built-in and cannot be a variable");
      if (scope_->locals.count(name)) fail(cur_, "'" + name + "' is already a local variable of this procedure");
      scope_->declared_globals.insert(name);
      global_index(name);
      advance();
    } while (match(Tok::Comma));
    end_statement("the names");
  }

  // return_stmt = 'return' [ expr ]
  void return_statement(const Token& kw) {
    if (!scope_->is_proc) fail(kw, "'return' outside a procedure");
    ast::Stmt s = stmt(ast::St::Return);
    if (!at_statement_end()) {
      s.a = expression().id;
      s.at = loc_of(kw);
    }
    end_statement("the value of 'return'");
    add_stmt(s);
  }

  // name_stmt = NAME ( '=' expr | arguments )
  void ident_statement(const Token& name) {
    const std::string n(name.text);
    if (check(Tok::Assign)) {
      if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be assigned");
      advance();
      ast::Stmt s = stmt(ast::St::Assign);
      s.at = loc_of(name);
      store_variable(n, s);   // first: a value with an error still defines the name (no cascade)
      if (at_statement_end()) fail_expected("a value after '='");
      Ex e = expression();
      s.a = e.id;
      end_statement("the value");
      add_stmt(s);
      return;
    }
    if (check(Tok::LParen)) {
      if (n == "append") return append_statement(name);
      ast::Stmt s = stmt(ast::St::Expr);
      // a built-in used as a statement is evaluated and its value dropped, like a call's
      s.a = is_builtin(n) ? builtin_call(name).id : proc_call(name, false);
      end_statement("the call");
      add_stmt(s);
      return;
    }
    if (check(Tok::LBracket)) return set_index_statement(name);
    if (check(Tok::Eq)) fail(cur_, "expected '=' to assign to '" + n + "', found '=='");
    if (name.text == "here" && at_statement_end()) fail(name, "'here' is a value: use it in an expression (e.g. P = here)");
    // A misspelt statement (`mvoe P`, `MOVE P`): the keyword it is closest to.
    const std::string kw = closest(n, keyword_names());
    if (!kw.empty()) {
      if (lower(n) == kw) fail(name, "unknown statement '" + n + "': keywords are lowercase (did you mean '" + kw + "'?)");
      fail(name, "unknown statement '" + n + "'" + did_you_mean(kw));
    }
    fail_expected("'=' or '(' after '" + n + "'");
  }

  // set_index_stmt = NAME '[' expr ']' '=' expr
  void set_index_statement(const Token& name) {
    const std::string n(name.text);
    if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be changed");
    const Token open = cur_;
    advance();
    ast::Stmt s = stmt(ast::St::SetIndex);
    s.a = expression().id;
    consume(Tok::RBracket, "']' after the index");
    if (check(Tok::LBracket))
      fail(cur_, "only one index may be assigned (NAME[i] = value): change a copy of the inner list, then put it back "
                 "(row = G[i]; row[j] = v; G[i] = row)");
    if (!check(Tok::Assign)) fail_expected("'=' after '" + n + "[...]' (an item is changed with NAME[i] = value)");
    advance();
    if (at_statement_end()) fail_expected("a value after '='");
    s.b = expression().id;
    s.at = loc_of(open);
    resolve_changed(name, s);
    end_statement("the value");
    add_stmt(s);
  }

  // append_stmt = 'append' '(' NAME ',' expr ')'
  void append_statement(const Token& kw) {
    advance();   // (
    skip_newlines();
    if (!check(Tok::Ident)) fail_expected("the name of a list variable as the first value of append (append(L, v))");
    const Token name = cur_;
    if (is_builtin(std::string(name.text))) fail(name, "append needs a list variable, found the built-in '" + std::string(name.text) + "'");
    advance();
    skip_newlines();
    if (check(Tok::LBracket) || check(Tok::LParen))
      fail(cur_, "append needs a list variable (append(L, v)); to add to a list in a list, change a copy and put it back");
    consume(Tok::Comma, "',' and the value to append (append(L, v))");
    skip_newlines();
    ast::Stmt s = stmt(ast::St::Append);
    s.a = expression().id;
    skip_newlines();
    if (check(Tok::Comma)) fail(cur_, "append takes a list variable and one value (append(L, v))");
    consume(Tok::RParen, "')' to close append(");
    s.at = loc_of(kw);
    resolve_changed(name, s);
    end_statement("append(...)");
    add_stmt(s);
  }

  /// The variable that `L[i] = v` or `append(L, v)` changes: where a read of L would find it
  /// (a local of the procedure, else the global), so a procedure may change a global list's
  /// items as it may read them; the list must exist (a read of a name never assigned is the
  /// "undefined variable" error).
  void resolve_changed(const Token& name, ast::Stmt& s) {
    const Id v = load_variable(name);
    const ast::Expr& e = t_.exprs[static_cast<std::size_t>(v)];
    s.local = e.kind == ast::Ex::Local;
    s.index = e.index;
  }

  /// A name assigned anywhere in a procedure is local to the whole call (docs/language.md,
  /// "Assignment"): a read before its first assignment is "used before it has a value", never
  /// the global of that name. So the body's tokens are read ahead with a copy of the lexer, up
  /// to the `end` that closes the `def` (`if`, `while`, `for` and `def` open a block, `end`
  /// closes one), for NAME '=' (`=` only ever assigns, equality is `==`; `for NAME =` too) and
  /// for `global` declarations; each name assigned and not declared global gets its slot now,
  /// in the order of its first assignment. Errors in the body are left to the parse itself.
  void predeclare_locals(Scope& scope) {
    Lexer ahead = *lex_;
    std::vector<std::string> assigned;
    std::unordered_set<std::string> globals;
    Token prev, t = cur_;
    for (int depth = 1;;) {
      switch (t.type) {
        case Tok::Eof: depth = 0; break;
        case Tok::If: case Tok::While: case Tok::For: case Tok::Def: ++depth; break;
        case Tok::End: --depth; break;
        case Tok::Assign:
          if (prev.type == Tok::Ident) assigned.emplace_back(prev.text);
          break;
        case Tok::Ident:
          if (prev.type == Tok::For) assigned.emplace_back(t.text);   // for NAME = / for NAME in
          break;
        case Tok::Global:
          for (Token g = ahead.next();; g = ahead.next()) {
            if (g.type == Tok::Ident) globals.emplace(g.text);
            else if (g.type != Tok::Comma) {
              t = std::move(g);
              break;
            }
          }
          prev = Token{};
          continue;
        default: break;
      }
      if (depth <= 0) break;
      prev = std::move(t);
      t = ahead.next();
    }
    for (const std::string& n : assigned)
      if (!globals.count(n) && !scope.locals.count(n) && !is_builtin(n)) new_local(n);
  }

  /// Resolve an assignment's target into `s` (local slot or global index).
  void store_variable(const std::string& name, ast::Stmt& s) {
    if (scope_->is_proc && !scope_->declared_globals.count(name)) {
      auto it = scope_->locals.find(name);
      s.local = true;
      s.index = it == scope_->locals.end() ? new_local(name) : it->second;
      return;
    }
    const int g = global_index(name);
    assigned_globals_.insert(g);
    s.local = false;
    s.index = g;
  }
  int new_local(const std::string& name) {
    const int slot = static_cast<int>(scope_->fn->local_names.size());
    if (slot >= 0xffff) fail(prev_, "too many local variables in one procedure");
    scope_->locals.emplace(name, slot);
    scope_->fn->local_names.push_back(name);
    return slot;
  }

  // if_stmt = 'if' expr 'then' block { 'elif' expr 'then' block } [ 'else' block ] 'end'
  void if_statement() {
    const Token kw = prev_;
    ast::Stmt s = stmt(ast::St::If);
    std::vector<ast::Arm> arms;
    ast::Arm first;
    header([&] {
      first.cond_at = loc_of(cur_);
      first.cond = condition("if");
      consume(Tok::Then, "'then' after the condition of 'if'");
    });
    first.body = block();
    arms.push_back(first);
    while (check(Tok::Elif)) {
      ast::Arm arm;
      arm.kw = loc_of(cur_);
      advance();
      header([&] {
        arm.cond_at = loc_of(cur_);
        arm.cond = condition("elif");
        consume(Tok::Then, "'then' after the condition of 'elif'");
      });
      arm.body = block();
      arms.push_back(arm);
    }
    if (check(Tok::Else)) {
      advance();
      s.has_else = true;
      Run<Id> orelse(ids_);
      const ast::List b = block();
      for (int i = 0; i < b.count; ++i) orelse.push(t_.at(b, i));
      while (check(Tok::Else) || check(Tok::Elif)) {   // keep the if together; report once each
        report(cur_, "a second '" + std::string(cur_.text) + "' in the 'if' of line " + std::to_string(kw.line) +
                         " (elif comes before the one else)");
        synchronize();
        const ast::List more = block();
        for (int i = 0; i < more.count; ++i) orelse.push(t_.at(more, i));
      }
      s.body = t_.list(orelse.data(), orelse.size());
    }
    s.arms_first = static_cast<std::int32_t>(t_.arms.size());
    s.arms_count = static_cast<std::int32_t>(arms.size());
    t_.arms.insert(t_.arms.end(), arms.begin(), arms.end());
    add_stmt(s);   // before the end of its line is checked: its code is the block's
    close_block(kw);
    end_compound();
  }

  // condition = expr                     (a value the text shows is not true/false is an error)
  Id condition(const char* word) {
    const Token at = cur_;
    if (check(Tok::Then) || check(Tok::Do) || at_statement_end())
      fail_expected(std::string("a condition after '") + word + "'");
    Ex e = expression();
    if (e.kind != Ex::Unknown && e.kind != Ex::Bool)
      report(at, std::string("the condition of '") + word + "' must be true or false, found " + kind_name(e.kind));
    return e.id;
  }

  // while_stmt = 'while' expr 'do' block 'end'
  void while_statement() {
    const Token kw = prev_;
    ast::Stmt s = stmt(ast::St::While);
    s.at2 = loc_of(kw);
    header([&] {
      s.at = loc_of(cur_);
      s.a = condition("while");
      consume(Tok::Do, "'do' after the condition of 'while'");
    });
    s.body = block();
    add_stmt(s);
    close_block(kw);
    end_compound();
  }

  // for_stmt = 'for' NAME ( '=' expr 'to' expr [ 'step' expr ] | 'in' expr ) 'do' block 'end'
  void for_statement() {
    const Token kw = prev_;
    ast::Stmt s = stmt(ast::St::For);
    s.at2 = loc_of(kw);
    const bool ok = header([&] {
      if (!check(Tok::Ident)) fail_expected("a loop variable after 'for'");
      const Token name = cur_;
      const std::string n(name.text);
      if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be a loop variable");
      advance();
      if (check_word("in")) {   // for NAME in LIST do
        advance();
        const Token at = cur_;
        if (check(Tok::Do) || at_statement_end()) fail_expected("a list after 'in'");
        Ex l = expression();
        if (l.kind != Ex::Unknown && l.kind != Ex::List)
          report(at, std::string("'for ... in' goes through a list, found ") + kind_name(l.kind));
        s.kind = ast::St::ForIn;
        s.a = l.id;
        s.at = loc_of(name);
        store_variable(n, s);
        consume(Tok::Do, "'do' after the list of 'for ... in'");
        return;
      }
      consume(Tok::Assign, "'=' or 'in' after the loop variable");
      if (check_word("to")) fail_expected("the start value of the loop");
      s.a = expression().id;
      s.at = loc_of(name);
      store_variable(n, s);
      if (!check_word("to")) fail_expected("'to' after the start value");
      advance();
      s.b = expression().id;
      if (check_word("step")) {
        advance();
        const Token st = cur_;
        Ex step = expression();
        if (step.constant && step.value == 0) report(st, "the step of 'for' must not be 0");
        s.c = step.id;
      } else {
        s.c = number(1, kw);
      }
      consume(Tok::Do, "'do' after the limit of 'for'");
    });
    if (!ok) s.kind = ast::St::Dead;   // keep the block structure: compile the body, never run it
    s.body = block();
    add_stmt(s);
    close_block(kw);
    if (!ok) {
      if (check(Tok::Newline)) advance();
      return;
    }
    end_compound();
  }

  // def_stmt = 'def' NAME '(' [ NAME { ',' NAME } ] ')' block 'end'
  void def_statement() {
    const Token kw = prev_;
    ast::Function f;
    Scope scope;
    scope.fn = &f;
    scope.is_proc = true;
    int proc = -1;
    const bool nested = scope_->is_proc || block_depth_ > 0;
    Scope* const outer = scope_;
    Restore<Scope*> in_proc(scope_, outer);   // puts the outer scope back however this ends
    header([&] {
      if (nested) fail(kw, "procedures are defined only at the top level of a file, outside blocks");
      if (!check(Tok::Ident)) fail_expected("a procedure name after 'def'");
      const Token name = cur_;
      const std::string n(name.text);
      if (is_builtin(n)) fail(name, "'" + n + "' is a built-in and cannot be redefined");
      advance();
      proc = proc_index(n);
      if (proc_def_[proc].defined) {
        const auto& d = proc_def_[proc];
        report(name, "procedure '" + n + "' is already defined at " + *unit_.file_names[d.file] + ":" +
                         std::to_string(d.line));
      }
      f.name = n;
      f.def_file = src_->index;
      f.def_line = name.line;
      consume(Tok::LParen, "'(' after the procedure name");
      scope_ = &scope;
      if (!check(Tok::RParen)) {
        do {
          if (!check(Tok::Ident)) fail_expected("a parameter name");
          const std::string p(cur_.text);
          if (is_builtin(p)) fail(cur_, "'" + p + "' is a built-in and cannot be a parameter");
          if (scope.locals.count(p)) fail(cur_, "parameter '" + p + "' is given twice");
          new_local(p);
          advance();
        } while (match(Tok::Comma));
      }
      consume(Tok::RParen, "')' after the parameters");
    });
    scope_ = &scope;
    f.arity = static_cast<int>(f.local_names.size());
    predeclare_locals(scope);
    f.start = loc_of(kw);
    {
      Restore<int> top(block_depth_, 0);
      f.body = block();
    }
    f.end = loc_of(prev_);
    scope_ = outer;
    close_block(kw);
    try {
      end_compound();
    } catch (ParseAbort&) {
      sink_.procedure(t_, f);   // generated for its errors, not registered
      throw;
    }
    if (proc >= 0 && !proc_def_[proc].defined) {   // even after a header error: no cascade of "no procedure" errors
      f.proc = proc;
      proc_def_[proc] = {true, f.def_file, f.def_line, f.arity};
    }
    sink_.procedure(t_, f);
  }

  // ---- expressions ----------------------------------------------------------------------
  // expr    = or_expr                       (precedence climbing, lowest first:)
  // or_expr = and_expr { 'or' and_expr }       and_expr = not_expr { 'and' not_expr }
  // not_expr = 'not' not_expr | cmp_expr       cmp_expr = term { CMP term }
  // term    = factor { ( '+' | '-' ) factor }  factor = unary { ( '*' | '/' ) unary }
  // unary   = '-' unary | postfix              postfix = primary { '[' expr ']' }
  // CMP     = '==' | '!=' | '<' | '<=' | '>' | '>='
  Ex expression(int prec = P_OR) {
    if (nesting_ + 1 > kMaxNesting) fail(cur_, "expression nested too deeply (more than 200 levels)");
    Restore<int> nest(nesting_, nesting_ + 1);
    Ex left = prefix();
    for (;;) {
      const int p = infix_prec(cur_.type);
      if (p == P_NONE || p < prec) break;
      left = infix(left, p);
    }
    return left;
  }

  static int infix_prec(Tok t) {
    switch (t) {
      case Tok::Or: return P_OR;
      case Tok::And: return P_AND;
      case Tok::Eq: case Tok::Ne: case Tok::Lt: case Tok::Le: case Tok::Gt: case Tok::Ge: return P_CMP;
      case Tok::Plus: case Tok::Minus: return P_TERM;
      case Tok::Star: case Tok::Slash: case Tok::SlashSlash: case Tok::Percent: return P_FACTOR;
      case Tok::Caret: return P_POW;
      case Tok::LBracket: return P_POSTFIX;
      default: return P_NONE;
    }
  }

  // The operator part of the rules above: postfix's '[' expr ']', or OP and the right
  // operand, parsed one precedence level up (so binary operators are left-associative).
  Ex infix(Ex left, int prec) {
    const Token op = cur_;
    advance();
    if (op.type == Tok::LBracket) {
      ast::Expr e = located(ast::Ex::Index, op);
      e.a = left.id;
      e.b = expression().id;
      consume(Tok::RBracket, "']' after the index");
      return Ex{left.kind == Ex::Pos ? Ex::Num : Ex::Unknown, false, 0, add(e)};   // a list's item: any value
    }
    if (op.type == Tok::And || op.type == Tok::Or) {
      ast::Expr e = located(op.type == Tok::And ? ast::Ex::And : ast::Ex::Or, op);
      e.a = left.id;
      if (at_statement_end()) fail_expected("a value after '" + std::string(op.text) + "'");
      e.b = expression(prec + 1).id;
      return Ex{Ex::Bool, false, 0, add(e)};
    }
    if (at_statement_end() || check(Tok::Then) || check(Tok::Do))
      fail_expected("a value after '" + std::string(op.text) + "'");
    // '^' is right-associative (2 ^ 3 ^ 2 is 2 ^ 9), as in Lua; the others left-associative.
    Ex right = expression(op.type == Tok::Caret ? prec : prec + 1);
    ast::Expr e = located(ast::Ex::Binary, op);
    e.a = left.id;
    e.b = right.id;
    Ex::Kind kind = Ex::Num;
    switch (op.type) {
      case Tok::Plus: e.op = Op::ADD; break;
      case Tok::Minus: e.op = Op::SUB; break;
      case Tok::Star: e.op = Op::MUL; break;
      case Tok::Slash:
        if (right.constant && right.value == 0) report(op, "division by zero");
        e.op = Op::DIV;
        break;
      case Tok::SlashSlash:
        if (right.constant && right.value == 0) report(op, "division by zero");
        e.op = Op::IDIV;
        break;
      case Tok::Percent:
        if (right.constant && right.value == 0) report(op, "modulo by zero");
        e.op = Op::MOD;
        break;
      case Tok::Caret: e.op = Op::POW; break;
      case Tok::Eq: e.op = Op::EQ; kind = Ex::Bool; break;
      case Tok::Ne: e.op = Op::NE; kind = Ex::Bool; break;
      case Tok::Lt: e.op = Op::LT; kind = Ex::Bool; break;
      case Tok::Le: e.op = Op::LE; kind = Ex::Bool; break;
      case Tok::Gt: e.op = Op::GT; kind = Ex::Bool; break;
      case Tok::Ge: e.op = Op::GE; kind = Ex::Bool; break;
      default: break;
    }
    if (e.op == Op::ADD && (left.kind == Ex::Str || right.kind == Ex::Str)) kind = Ex::Str;
    if (e.op == Op::ADD && left.kind == Ex::List && right.kind == Ex::List) kind = Ex::List;
    if (e.op == Op::MUL && left.kind == Ex::Pos && right.kind == Ex::Pos) kind = Ex::Pos;
    if (e.op == Op::ADD && (left.kind == Ex::Unknown || right.kind == Ex::Unknown) && kind == Ex::Num) kind = Ex::Unknown;
    if (e.op == Op::MUL && (left.kind == Ex::Unknown || right.kind == Ex::Unknown)) kind = Ex::Unknown;
    return Ex{kind, false, 0, add(e)};
  }

  // primary = NUMBER | STRING | 'true' | 'false' | '(' { NL } expr { NL } ')'
  //         | '-' unary | 'not' not_expr | NAME [ arguments ] | builtin
  Ex prefix() {
    const Token t = cur_;
    switch (t.type) {
      case Tok::Number:
        advance();
        if (t.too_large) report(t, t.str);   // and no value checks on it: they would cascade
        return Ex{Ex::Num, !t.too_large, t.number, number(t.number, t)};
      case Tok::String: {
        advance();
        ast::Expr e;
        e.kind = ast::Ex::String;
        e.loc = loc_of(t);
        e.index = static_cast<int>(t_.strings.size());
        t_.strings.push_back(t.str);
        return Ex{Ex::Str, false, 0, add(e)};
      }
      case Tok::True:
      case Tok::False: {
        advance();
        ast::Expr e;
        e.kind = t.type == Tok::True ? ast::Ex::True : ast::Ex::False;
        e.loc = loc_of(t);
        return Ex{Ex::Bool, false, 0, add(e)};
      }
      case Tok::LParen: {
        advance();
        skip_newlines();
        Ex e = expression();
        continue_line_if(Tok::RParen);
        consume(Tok::RParen, "')' to close '(' at " + std::to_string(t.line) + ":" + std::to_string(t.col));
        return e;
      }
      case Tok::Minus: {
        advance();
        if (check(Tok::Number)) {   // a negative literal: fold it (not in -2 ^ 2, which is -(2 ^ 2))
          Lexer ahead = *lex_;
          if (ahead.next().type == Tok::Caret) goto negate;
          const Token n = cur_;
          advance();
          if (n.too_large) report(n, n.str);
          return Ex{Ex::Num, !n.too_large, -n.number, number(-n.number, n)};
        }
      negate:
        ast::Expr e = located(ast::Ex::Unary, t);
        e.op = Op::NEG;
        e.a = expression(P_UNARY).id;
        return Ex{Ex::Num, false, 0, add(e)};
      }
      case Tok::Not: {
        advance();
        ast::Expr e = located(ast::Ex::Unary, t);
        e.op = Op::NOT;
        e.a = expression(P_NOT).id;
        return Ex{Ex::Bool, false, 0, add(e)};
      }
      case Tok::LBracket: {   // [a, b, c]
        advance();
        Run<Arg> items(args_);
        skip_newlines();
        if (!check(Tok::RBracket)) {
          do {
            skip_newlines();
            if (check(Tok::RBracket)) break;   // a trailing comma
            const Token at = cur_;
            Ex e = expression();
            items.push({loc_of(at), e});
            if (items.size() > 255) fail(at, "a list literal holds at most 255 values (append adds more)");
            continue_line_if(Tok::RBracket, Tok::Comma);
          } while (match(Tok::Comma));
        }
        consume(Tok::RBracket, "']' or ',' in the list that opens at " + std::to_string(t.line) + ":" + std::to_string(t.col));
        ast::Expr e = located(ast::Ex::List, t);
        e.args = ids_of(items);
        return Ex{Ex::List, false, 0, add(e)};
      }
      case Tok::Wait: advance(); return wait_expression(t);
      case Tok::Ident: {
        advance();
        const std::string n(t.text);
        if (is_builtin(n)) return builtin_call(t);
        if (check(Tok::LParen)) return Ex{Ex::Unknown, false, 0, proc_call(t, true)};
        return Ex{Ex::Unknown, false, 0, load_variable(t)};
      }
      case Tok::Error: fail(t, t.str);
      default: fail_expected("a value (number, string, name, position or '(')");
    }
  }

  Id load_variable(const Token& t) {
    const std::string n(t.text);
    if (scope_->is_proc && !scope_->declared_globals.count(n)) {
      auto it = scope_->locals.find(n);
      if (it != scope_->locals.end()) {
        ast::Expr e = located(ast::Ex::Local, t);
        e.index = it->second;
        return add(e);
      }
    }
    const int g = global_index(n);
    global_reads_.push_back({g, loc_of(t)});
    ast::Expr e = located(ast::Ex::Global, t);
    e.index = g;
    return add(e);
  }

  // arguments = '(' { NL } [ expr { NL } { ',' { NL } expr { NL } } ] ')'
  /// Pushes each argument onto `args` (a run of the argument stack).
  void arguments(const Token& callee, Run<Arg>& args) {
    consume(Tok::LParen, "'(' after '" + std::string(callee.text) + "'");
    skip_newlines();
    if (!check(Tok::RParen)) {
      do {
        skip_newlines();
        const Token at = cur_;
        Ex e = expression();
        args.push({loc_of(at), e});
        if (args.size() > 255) fail(at, "at most 255 arguments");
        continue_line_if(Tok::RParen, Tok::Comma);
      } while (match(Tok::Comma));
    }
    consume(Tok::RParen, "')' or ',' in the arguments of '" + std::string(callee.text) + "'");
  }
  ast::List ids_of(const Run<Arg>& args) {
    Run<Id> ids(ids_);
    for (std::size_t i = 0; i < args.size(); ++i) ids.push(args[i].second.id);
    return t_.list(ids.data(), ids.size());
  }

  // call = NAME arguments
  Id proc_call(const Token& name, bool need_value) {
    Run<Arg> args(args_);
    arguments(name, args);
    const int n = static_cast<int>(args.size());
    const int p = proc_index(std::string(name.text));
    calls_.push_back({p, n, loc_of(name)});
    ast::Expr e = located(ast::Ex::Call, name);
    e.index = p;
    e.need_value = need_value;
    e.args = ids_of(args);
    return add(e);
  }

  void argc_error(const Token& name, const std::string& takes, std::size_t found) {
    report(name, std::string(name.text) + "() takes " + takes + ", found " + std::to_string(found));
  }
  /// A built-in call with the wrong number of values: reported; a placeholder in the tree.
  Ex invalid(const Token& name, const Run<Arg>& args, Ex::Kind kind) {
    ast::Expr e = located(ast::Ex::Invalid, name);
    e.args = ids_of(args);
    return Ex{kind, false, 0, add(e)};
  }
  Ex builtin(const Token& name, Op op, const Run<Arg>& args, Ex::Kind kind, int m = 0) {
    ast::Expr e = located(ast::Ex::Builtin, name);
    e.op = op;
    e.m = static_cast<std::uint8_t>(m);
    e.args = ids_of(args);
    return Ex{kind, false, 0, add(e)};
  }

  // builtin = 'here' [ '(' ')' ] | trans_call | POSITION arguments | MATH1 arguments
  //         | ( 'atan2' | 'min' | 'max' ) arguments           (names: builtins.def)
  Ex builtin_call(const Token& name) {
    const std::string n(name.text);
    if (n == "here") {
      if (check(Tok::LParen)) {
        advance();
        consume(Tok::RParen, "')' after 'here(' (here takes no values)");
      }
      Run<Arg> none(args_);
      return builtin(name, Op::HERE, none, Ex::Pos);
    }
    if (n == "rxyz" || n == "vect")
      fail(name, n + "(...) is only valid inside trans(rxyz(a, b, c), vect(x, y, z))");
    if (!check(Tok::LParen)) fail_expected("'(' after the built-in '" + n + "'");
    if (n == "trans") return trans_call(name);
    if (n == "offset" || n == "reltool") return offset_call(name, n == "reltool");
    if (n == "append") fail(name, "append(L, v) is a statement (it changes the list L), not a value");
    Run<Arg> args(args_);
    arguments(name, args);
    const std::size_t argc = args.size();
    if (n == "actuator" || n == "joint") {
      const bool joint = n == "joint";
      const int count = joint ? robot_.num_joints() : robot_.num_actuators();
      if (static_cast<int>(argc) == count && count > 1) {
        for (std::size_t i = 0; i < argc; ++i) {
          if (args[i].second.kind != Ex::Unknown && args[i].second.kind != Ex::Num)
            rep_.at(args[i].first, "expected a number for " + n + " " + std::to_string(i + 1) + ", found " +
                                      kind_name(args[i].second.kind));
        }
        return builtin(name, joint ? Op::JOINT : Op::ACTUATOR, args, Ex::Pos);
      }
      if (argc == 1) {
        if (args[0].second.kind != Ex::Unknown && args[0].second.kind != Ex::Pos)
          rep_.at(args[0].first, n + "(P) converts a position, found " + std::string(kind_name(args[0].second.kind)) +
                                    " (give " + std::to_string(count) + " values, one per " + n + ")");
        return builtin(name, joint ? Op::TO_JOINT : Op::TO_ACTUATOR, args, Ex::Pos);
      }
      argc_error(name, std::to_string(count) + " values (one per " + n + ") or one position to convert", argc);
      return invalid(name, args, Ex::Pos);
    }
    for (int i = 0; i < static_cast<int>(Math1::COUNT_); ++i) {
      if (n == math1_name(static_cast<Math1>(i))) {
        if (argc != 1) {
          argc_error(name, "1 value", argc);
          return invalid(name, args, Ex::Num);
        }
        return builtin(name, Op::MATH1, args, Ex::Num, i);
      }
    }
    if (n == "atan2") {
      if (argc != 2) {
        argc_error(name, "2 values (y, x)", argc);
        return invalid(name, args, Ex::Num);
      }
      return builtin(name, Op::ATAN2, args, Ex::Num);
    }
    auto fixed = [&](std::size_t want, const char* takes, Op op, Ex::Kind kind) {
      if (argc != want) {
        argc_error(name, takes, argc);
        return invalid(name, args, kind);
      }
      return builtin(name, op, args, kind);
    };
    if (n == "clamp") return fixed(3, "3 values (x, lo, hi)", Op::CLAMP, Ex::Num);
    if (n == "len") {
      if (argc == 1 && args[0].second.kind != Ex::Unknown && args[0].second.kind != Ex::List &&
          args[0].second.kind != Ex::Str)
        rep_.at(args[0].first, std::string("len() needs a list or a string, found ") + kind_name(args[0].second.kind));
      return fixed(1, "1 value (a list or a string)", Op::LEN, Ex::Num);
    }
    if (n == "str") return fixed(1, "1 value", Op::STR, Ex::Str);
    if (n == "inv") {
      if (argc == 1) check_pose(args[0].second, args[0].first, "inv");
      return fixed(1, "1 trans position", Op::INV, Ex::Pos);
    }
    if (n == "input" || n == "output") {
      if (argc == 1) check_io_literal(args[0], n.c_str());
      return fixed(1, ("1 " + n + " number").c_str(), n == "input" ? Op::INPUT : Op::OUTPUT, Ex::Bool);
    }
    if (n == "format") {
      if (argc < 1) {
        argc_error(name, "a format string and its values", argc);
        return invalid(name, args, Ex::Str);
      }
      if (args[0].second.kind != Ex::Unknown && args[0].second.kind != Ex::Str)
        rep_.at(args[0].first, std::string("format() needs a format string first, found ") + kind_name(args[0].second.kind));
      ast::Expr e = located(ast::Ex::Builtin, name);
      e.op = Op::FORMAT;
      e.args = ids_of(args);
      return Ex{Ex::Str, false, 0, add(e)};
    }
    // min, max
    if (argc < 1) {
      argc_error(name, "at least 1 value", argc);
      return invalid(name, args, Ex::Num);
    }
    return builtin(name, n == "min" ? Op::MIN : Op::MAX, args, Ex::Num);
  }

  void check_pose(const Arg& a, const char* word) { check_pose(a.second, a.first, word); }
  void check_pose(const Ex& e, const ast::Loc& at, const char* word) {
    if (e.kind != Ex::Unknown && e.kind != Ex::Pos)
      rep_.at(at, std::string(word) + "() needs a trans position, found " + kind_name(e.kind));
  }
  void check_io_literal(const Arg& a, const char* what) {
    const Ex& e = a.second;
    if (e.constant && !(e.value >= 1 && e.value == std::floor(e.value)))
      rep_.at(a.first, std::string(what) + " number must be a whole number from 1, found " + format_number(e.value));
    else if (e.constant && opt_.io_count > 0 && e.value > opt_.io_count)
      rep_.at(a.first, std::string(what) + " number " + format_number(e.value) + " is out of range: the driver has " +
                           std::to_string(opt_.io_count) + " " + what + "s (1 to " + std::to_string(opt_.io_count) + ")");
  }

  // offset_call  = 'offset' '(' expr ',' 'vect' arguments ')'
  // reltool_call = 'reltool' '(' expr ',' 'vect' arguments [ ',' 'rxyz' arguments ] ')'
  Ex offset_call(const Token& name, bool tool) {
    const std::string n(name.text);
    const std::string usage = tool ? "reltool(P, vect(dx, dy, dz), rxyz(a, b, c))" : "offset(P, vect(dx, dy, dz))";
    advance();   // (
    skip_newlines();
    Run<Arg> all(args_);
    const Token at = cur_;
    if (check(Tok::RParen)) fail(cur_, n + "() takes " + usage);
    Ex p = expression();
    check_pose(p, loc_of(at), n.c_str());
    all.push({loc_of(at), p});
    skip_newlines();
    consume(Tok::Comma, "',' then vect(dx, dy, dz): " + usage);
    skip_newlines();
    if (!check_word("vect")) fail_expected("vect(dx, dy, dz) in " + usage);
    const Token v = cur_;
    advance();
    arguments(v, all);
    bool ok = all.size() == 4;
    if (!ok) argc_error(v, "3 distances (dx, dy, dz, in inches)", all.size() - 1);
    skip_newlines();
    if (tool) {
      const std::size_t before = all.size();
      if (match(Tok::Comma)) {
        skip_newlines();
        if (!check_word("rxyz")) fail_expected("rxyz(a, b, c) after vect(...) in " + usage);
        const Token r = cur_;
        advance();
        arguments(r, all);
        if (all.size() - before != 3) {
          argc_error(r, "3 angles (about X, Y, Z, in degrees)", all.size() - before);
          ok = false;
        }
        skip_newlines();
      } else {   // no turn
        for (int i = 0; i < 3; ++i) all.push({loc_of(name), Ex{Ex::Num, true, 0, number(0, name)}});
      }
    }
    consume(Tok::RParen, "')' to close " + n + "(");
    for (std::size_t i = 1; i < all.size(); ++i)
      if (all[i].second.kind != Ex::Unknown && all[i].second.kind != Ex::Num)
        rep_.at(all[i].first, "expected a number in " + usage + ", found " + kind_name(all[i].second.kind));
    if (!ok) return invalid(name, all, Ex::Pos);
    return builtin(name, tool ? Op::RELTOOL : Op::OFFSET, all, Ex::Pos);
  }

  // trans_call = 'trans' '(' { NL } ( 'rxyz' arguments { NL } ',' { NL } 'vect' arguments
  //                                   | expr ) { NL } ')'
  Ex trans_call(const Token& name) {
    advance();   // (
    skip_newlines();
    if (check_word("rxyz")) {
      const Token r = cur_;
      advance();
      Run<Arg> all(args_);   // rxyz's three, then vect's three
      arguments(r, all);
      const std::size_t nr = all.size();
      if (nr != 3) argc_error(r, "3 angles (about X, Y, Z, in degrees)", nr);
      skip_newlines();
      consume(Tok::Comma, "',' then vect(x, y, z) after rxyz(...)");
      skip_newlines();
      if (!check_word("vect")) fail_expected("vect(x, y, z) after rxyz(...)");
      const Token v = cur_;
      advance();
      arguments(v, all);
      const std::size_t nv = all.size() - nr;
      if (nv != 3) argc_error(v, "3 coordinates (x, y, z, in inches)", nv);
      skip_newlines();
      consume(Tok::RParen, "')' to close trans(");
      for (std::size_t i = 0; i < all.size(); ++i)
        if (all[i].second.kind != Ex::Unknown && all[i].second.kind != Ex::Num)
          rep_.at(all[i].first,
                  std::string("expected a number in trans(rxyz(...), vect(...)), found ") + kind_name(all[i].second.kind));
      if (nr == 3 && nv == 3) return builtin(name, Op::TRANS6, all, Ex::Pos);
      return invalid(name, all, Ex::Pos);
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
    Run<Arg> one(args_);
    one.push({loc_of(at), e});
    return builtin(name, Op::TO_TRANS, one, Ex::Pos);
  }

  // ---- whole-program checks ---------------------------------------------------------
  void finish_checks() {
    for (const auto& c : calls_) {
      const auto& d = proc_def_[c.proc];
      if (d.defined) {
        if (d.arity != c.argc)
          rep_.at(c.loc, "procedure '" + unit_.procs[c.proc] + "' takes " + std::to_string(d.arity) +
                             (d.arity == 1 ? " argument" : " arguments") + ", found " + std::to_string(c.argc));
      } else if (!opt_.allow_unresolved) {
        std::vector<std::string_view> names = builtin_names();
        for (std::size_t i = 0; i < proc_def_.size(); ++i)
          if (proc_def_[i].defined) names.push_back(unit_.procs[i]);
        rep_.at(c.loc, "no procedure named '" + unit_.procs[c.proc] + "'" + did_you_mean(closest(unit_.procs[c.proc], names)));
      }
    }
    if (opt_.allow_unresolved) return;
    std::unordered_set<int> seen;
    std::vector<std::string_view> defined;
    for (int g : assigned_globals_) defined.push_back(unit_.globals[static_cast<std::size_t>(g)]);
    std::sort(defined.begin(), defined.end());   // the same suggestion on every run
    for (const auto& r : global_reads_) {
      if (assigned_globals_.count(r.global) || !seen.insert(r.global).second) continue;
      const std::string& n = unit_.globals[r.global];
      std::string near = closest(n, defined);
      if (near.empty()) near = closest(n, builtin_names());
      if (near.empty()) near = closest(n, keyword_names());
      rep_.at(r.loc, "undefined variable '" + n + "'" + did_you_mean(near));
    }
  }

  const kin::Robot& robot_;
  const CompileOptions& opt_;
  Unit& unit_;
  Reporter& rep_;
  TreeSink& sink_;
  ast::Tree t_;
  ast::Function main_;
  struct ProcDef {
    bool defined = false;
    int file = 0, line = 0, arity = 0;
  };
  std::vector<ProcDef> proc_def_;
  std::unordered_map<std::string, int> global_ids_, proc_ids_;
  std::unordered_set<int> assigned_globals_;
  std::vector<GlobalRead> global_reads_;
  std::vector<CallSite> calls_;
  std::vector<std::string> include_stack_;
  std::unordered_set<std::string> included_;   // canonical paths of files already included

  Scope* scope_ = nullptr;
  SourceFile* src_ = nullptr;
  std::unique_ptr<Lexer> lex_;
  Token cur_, prev_;
  Run<Id>* out_ = nullptr;   // where the statements being parsed go
  Id done_ = kNone;          // the statement just parsed
  std::vector<Id> ids_;      // the stack of runs of ids (blocks, print values, points)
  std::vector<Arg> args_;    // the stack of runs of arguments
  ast::Loc stmt_loc_;                // the current statement's first token
  int nesting_ = 0;
  int block_depth_ = 0;
};

}  // namespace

void parse_program(const SourceText& main, const kin::Robot& robot, const CompileOptions& opt, Unit& unit,
                   Reporter& rep, TreeSink& sink) {
  Parser p(robot, opt, unit, rep, sink);
  p.parse_main(main);
}

}  // namespace ups::lang

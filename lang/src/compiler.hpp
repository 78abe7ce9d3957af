// Internal to ups_lang: the compiler's stages, split as Lua splits its compiler.
//
//   lexer.cpp    characters -> tokens (llex.c)
//   parser.cpp   tokens -> syntax tree (ast.hpp), names resolved, static checks (lparser.c)
//   codegen.cpp  syntax tree -> bytecode, stack effects tracked and checked (lcode.c)
//   verify.cpp   bytecode -> its stack depths re-derived, or what is inconsistent
//   compiler.cpp the driver: files, stages, the Program
//
// Every stage reports to one Reporter, so a run gives every error of every file, sorted.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "ast.hpp"
#include "internal.hpp"

namespace ups::lang {

/// The diagnostics of one compilation.
class Reporter {
 public:
  explicit Reporter(const Unit& unit) : unit_(unit) {}
  /// An error. Only the first CompileResult::kMaxErrors are kept as diagnostics (with their
  /// source lines); the rest are counted (more()), so a file of a million bad lines costs
  /// what its parse costs, not a million messages.
  void at(int file, int line, int col, int length, const std::string& msg);
  void at(const ast::Loc& l, const std::string& msg) { at(l.file, l.line, l.col, l.length, msg); }
  /// Sorted by file (in the order files were opened), then line, then column.
  std::vector<Diagnostic> take_sorted();
  bool any() const { return !errors_.empty(); }
  long more() const { return more_; }

 private:
  const Unit& unit_;
  std::vector<Diagnostic> errors_;
  long more_ = 0;
};

/// A text to compile and where it comes from (includes are relative to `dir`).
struct SourceText {
  std::string text;
  std::string name;
  std::filesystem::path dir;
  std::string canonical;   // identity for include cycles
};

/// Where the parser delivers the tree, piece by piece: each top-level statement when it is
/// complete, each `def` when its `end` is read. After a top-level piece is delivered the
/// parser reuses the tree's storage, so a long program is never held as one tree.
class TreeSink {
 public:
  virtual ~TreeSink() = default;
  /// The top level's function (name, file; no body yet), before any statement.
  virtual void begin_main(const ast::Function& main) = 0;
  /// A complete top-level statement of the main file or of a file it includes, in order.
  virtual void main_statement(const ast::Tree& t, ast::Id stmt) = 0;
  /// A complete procedure (proc < 0: a definition with errors, generated for its errors).
  virtual void procedure(const ast::Tree& t, const ast::Function& f) = 0;
};

/// Stage 2 (parser.cpp): parse `main` and what it includes into `sink`, add files, globals
/// and procedures to `unit`, and report every syntax and static error, then the
/// whole-program checks (calls against definitions, names never assigned).
void parse_program(const SourceText& main, const kin::Robot& robot, const CompileOptions& opt, Unit& unit,
                   Reporter& rep, TreeSink& sink);

/// A statement boundary recorded by the code generator: at code offset `pc` the stack holds
/// `depth` values above the locals.
struct Boundary {
  std::uint32_t pc;
  int depth;
};

/// Test hooks of the code generator: each recreates a known bug so that the tests can show
/// the checks that catch it. Never set outside tests.
struct CodegenFaults {
  bool keep_statement_call_values = false;   // a call as a statement leaves its value
};

/// compile_source with faults injected into the code generator (tests only).
CompileResult compile_source_with_faults(std::string_view text, const std::string& name, const kin::Robot& robot,
                                         const CodegenFaults& faults);

/// Stage 3 (codegen.cpp): bytecode for what the parser delivers. Each function is checked by
/// the verifier when it is complete; an inconsistency of the generator is reported as an
/// internal compiler error.
class CodeGenerator final : public TreeSink {
 public:
  CodeGenerator(const Unit& unit, Reporter& rep, const CodegenFaults& faults = {});
  ~CodeGenerator() override;
  void begin_main(const ast::Function& main) override;
  void main_statement(const ast::Tree& t, ast::Id stmt) override;
  void procedure(const ast::Tree& t, const ast::Function& f) override;
  /// After the parse: the top level's function, ended and verified.
  std::shared_ptr<Function> finish_main();
  /// Every valid procedure's function, by its index in Unit::procs.
  std::vector<std::pair<int, std::shared_ptr<Function>>> procedures;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The bytecode verifier (verify.cpp): walks every path of `f`'s code with the stack effects
/// of opcodes.def and checks that operands are in range, jumps land on instructions, every
/// instruction is reached with one stack depth, no path pops below the locals or falls off the
/// end, RETURN's recorded depth is the depth, and each boundary has its recorded depth. Sets
/// f.max_stack (and f.depth_at when `keep_depths`). Returns "" or what is wrong.
std::string verify(Function& f, const Unit& unit, const std::vector<Boundary>& boundaries, bool keep_depths);

}  // namespace ups::lang

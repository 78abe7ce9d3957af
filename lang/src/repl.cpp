// The language side of an interactive session: lines in, each statement compiled and run in
// one Vm as soon as it is complete (a block when its `end` arrives), line numbers counted
// across the inputs. Reading the terminal, signals and the arm's policy are the session's.
#include "internal.hpp"
#include "lexer.hpp"

namespace ups::lang {

namespace {
/// Whether `text` goes on at the next line: a def/if/while/for block without its `end`, an
/// unclosed `(` or `[` (a list or arguments written over several lines), or a last line that
/// ends with a comma (a `print` or `movesp` list continued).
int open_blocks(const std::string& text) {
  Lexer lex(text);
  int depth = 0, brackets = 0;
  Tok last = Tok::Newline;
  for (Token t = lex.next(); t.type != Tok::Eof; t = lex.next()) {
    switch (t.type) {
      case Tok::Def: case Tok::If: case Tok::While: case Tok::For: ++depth; break;
      case Tok::End: --depth; break;
      case Tok::LParen: case Tok::LBracket: ++brackets; break;
      case Tok::RParen: case Tok::RBracket: --brackets; break;
      default: break;
    }
    if (t.type != Tok::Newline) last = t.type;
  }
  return depth > 0 || brackets > 0 || last == Tok::Comma ? 1 : 0;
}
}  // namespace

Repl::Repl(const kin::Robot& robot, Machine& machine, std::ostream& out, CompileOptions opt)
    : robot_(robot), vm_(robot, machine, out), opt_(opt) {
  opt_.allow_unresolved = true;
  if (opt_.io_count > 0) vm_.set_io_count(opt_.io_count);
}

Repl::Result Repl::feed(const std::string& line) {
  chunk_ += line;
  chunk_ += '\n';
  ++next_line_;
  if (open_blocks(chunk_) > 0) return {Result::More, {}};
  return run_chunk();
}

Repl::Result Repl::finish() {
  if (chunk_.empty()) return {Result::Ran, {}};
  return run_chunk();   // an unfinished block: its compile error says so
}

void Repl::clear() {
  chunk_.clear();
  chunk_line_ = next_line_;
}

Repl::Result Repl::run_chunk() {
  CompileOptions o = opt_;
  o.first_line = chunk_line_;
  chunk_line_ = next_line_;
  CompileResult r = compile_source(chunk_, "<repl>", robot_, o);
  chunk_.clear();
  if (!r.program) return {Result::CompileError, std::move(r.errors)};
  try {
    vm_.run(*r.program);
  } catch (const RuntimeError& e) {
    return {Result::RuntimeError, {e.diag}};
  } catch (const Interrupted& e) {
    return {Result::Interrupted, {e.diag}};
  }
  return {Result::Ran, {}};
}

}  // namespace ups::lang

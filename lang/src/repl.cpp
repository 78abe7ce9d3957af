// The interactive loop: one Vm for the whole session, statements run as soon as they are
// complete (a block runs when its `end` arrives), errors reported and the session goes on.
#include <cstdio>
#include <cstdlib>
#include <istream>
#include <ostream>

#include <editline/readline.h>

#include "internal.hpp"
#include "lexer.hpp"

namespace ups::lang {

namespace {

/// Open blocks in `text`: def/if/while/for open one, `end` closes one.
int open_blocks(const std::string& text) {
  Lexer lex(text);
  int depth = 0;
  for (Token t = lex.next(); t.type != Tok::Eof; t = lex.next()) {
    switch (t.type) {
      case Tok::Def: case Tok::If: case Tok::While: case Tok::For: ++depth; break;
      case Tok::End: --depth; break;
      default: break;
    }
  }
  return depth;
}

bool read_line(bool interactive, bool continuing, std::istream& in, std::string& line) {
  if (interactive) {
    char* s = readline(continuing ? "...  " : "ups> ");
    if (!s) return false;
    line = s;
    if (!line.empty()) add_history(s);
    std::free(s);
    return true;
  }
  return static_cast<bool>(std::getline(in, line));
}

}  // namespace

int run_repl(const kin::Robot& robot, Machine& machine, std::istream& in, std::ostream& out, std::ostream& err,
             bool interactive) {
  Vm vm(robot, machine, out);
  CompileOptions opt;
  opt.allow_unresolved = true;
  std::string chunk, line;
  int next_line = 1, chunk_line = 1;
  auto run_chunk = [&] {
    opt.first_line = chunk_line;
    chunk_line = next_line;
    CompileResult r = compile_source_with(chunk, "<repl>", robot, opt);
    chunk.clear();
    if (!r.program) {
      for (const auto& d : r.errors) err << format(d);
      err.flush();
      return;
    }
    try {
      vm.run(*r.program);
    } catch (const RuntimeError& e) {
      out.flush();
      err << format(e.diag);
      err.flush();
    }
    out.flush();
  };
  while (read_line(interactive, !chunk.empty(), in, line)) {
    chunk += line;
    chunk += '\n';
    ++next_line;
    if (open_blocks(chunk) > 0) continue;
    run_chunk();
  }
  if (!chunk.empty()) run_chunk();   // an unfinished block: its compile error says so
  if (interactive) out << '\n';
  return 0;
}

}  // namespace ups::lang

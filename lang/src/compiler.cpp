// The compiler's driver: reads the file, runs the stages of compiler.hpp (parse, generate,
// verify) and assembles the Program. A program is produced only when no stage reported an
// error.
#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <tuple>
#include <unordered_map>

#include "compiler.hpp"

namespace ups::lang {

namespace fs = std::filesystem;

void Reporter::at(int file, int line, int col, int length, const std::string& msg) {
  if (errors_.size() >= static_cast<std::size_t>(CompileResult::kMaxErrors)) {
    ++more_;
    return;
  }
  Diagnostic d;
  if (file >= 0 && static_cast<std::size_t>(file) < unit_.file_names.size()) {
    d.file = *unit_.file_names[static_cast<std::size_t>(file)];
    d.source_line = source_line(*unit_.file_texts[static_cast<std::size_t>(file)], line,
                                unit_.first_lines[static_cast<std::size_t>(file)]);
  }
  d.line = line;
  d.column = col;
  d.length = std::max(1, length);
  d.message = msg;
  errors_.push_back(std::move(d));
}

std::vector<Diagnostic> Reporter::take_sorted() {
  // Order: by file (in the order files were opened), then line, then column.
  std::unordered_map<std::string, int> order;
  for (std::size_t i = 0; i < unit_.file_names.size(); ++i) order.emplace(*unit_.file_names[i], static_cast<int>(i));
  std::stable_sort(errors_.begin(), errors_.end(), [&](const Diagnostic& a, const Diagnostic& b) {
    const int fa = order.count(a.file) ? order[a.file] : -1, fb = order.count(b.file) ? order[b.file] : -1;
    return std::tie(fa, a.line, a.column) < std::tie(fb, b.line, b.column);
  });
  return std::move(errors_);
}

namespace {

CompileResult compile_text(const SourceText& src, const kin::Robot& robot, const CompileOptions& opt,
                           const CodegenFaults& faults = {}) {
  auto unit = std::make_shared<Unit>();
  Reporter rep(*unit);
  CodeGenerator gen(*unit, rep, faults);
  parse_program(src, robot, opt, *unit, rep, gen);   // the parser feeds the generator as it goes
  std::shared_ptr<Function> main = gen.finish_main();

  CompileResult r;
  r.errors = rep.take_sorted();
  r.more_errors = rep.more();
  if (!r.errors.empty()) return r;
  auto program = std::make_shared<Program>();
  program->unit = unit;
  main->unit = unit;
  program->main = std::move(main);
  program->procs.resize(unit->procs.size());
  for (auto& [index, fn] : gen.procedures) {
    fn->unit = unit;
    program->procs[static_cast<std::size_t>(index)] = std::move(fn);
  }
  r.program = std::move(program);
  return r;
}

CompileResult compile_path(const std::string& path, const kin::Robot& robot, const CompileOptions& opt) {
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
  return compile_text({ss.str(), path, p.parent_path(), ec ? path : canon.string()}, robot, opt);
}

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

CompileResult compile_source(std::string_view text, const std::string& name, const kin::Robot& robot,
                             const CompileOptions& opt) {
  std::error_code ec;
  fs::path cwd = fs::current_path(ec);
  return compile_text({std::string(text), name, cwd, "<source:" + name + ">"}, robot, opt);
}

CompileResult compile_source(std::string_view text, const std::string& name, const kin::Robot& robot) {
  return compile_source(text, name, robot, CompileOptions{});
}

CompileResult compile_file(const std::string& path, const kin::Robot& robot, const CompileOptions& opt) {
  return compile_path(path, robot, opt);
}

CompileResult compile_file(const std::string& path, const kin::Robot& robot) {
  return compile_path(path, robot, CompileOptions{});
}

CompileResult compile_source_with_faults(std::string_view text, const std::string& name, const kin::Robot& robot,
                                         const CodegenFaults& faults) {
  std::error_code ec;
  fs::path cwd = fs::current_path(ec);
  return compile_text({std::string(text), name, cwd, "<source:" + name + ">"}, robot, CompileOptions{}, faults);
}

}  // namespace ups::lang

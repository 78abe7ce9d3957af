// Fuzz target `compile`: the compiler on arbitrary bytes (lang::compile_source).
//
// Must hold for every input: the compiler returns (no crash, no exception, no sanitizer
// report); it gives a program or at least one error, never both; every error has a file, a
// message and a position (line ≥ 1, column ≥ 1) inside the text (line ≤ its lines + 1) when
// it is in the fuzzed file; a compiled program disassembles.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string_view>

#include "common.hpp"
#include "ups/lang.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace ups;
  static const auto robot = kin::default_robot();
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const lang::CompileResult r = lang::compile_source(text, "fuzz.ups", *robot);
  FUZZ_CHECK(!r.program || r.errors.empty(), "a program and " + std::to_string(r.errors.size()) + " errors");
  FUZZ_CHECK(r.program || !r.errors.empty(), "no program and no error");
  long lines = 1;
  for (char c : text) lines += c == '\n';
  for (const auto& d : r.errors) {
    const std::string f = lang::format(d);
    FUZZ_CHECK(!d.file.empty() && !d.message.empty(), f);
    if (d.file == "fuzz.ups") FUZZ_CHECK(d.line >= 1 && d.line <= lines + 1 && d.column >= 1, f);
  }
  if (r.program) {
    std::ostringstream listing;
    lang::disassemble(*r.program, listing);
    FUZZ_CHECK(!listing.str().empty(), "an empty listing");
  }
  return 0;
}

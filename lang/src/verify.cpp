// The bytecode verifier: what the VM may assume of a Function, checked from its code alone.
//
// Law (abstract interpretation of the stack depth, as the JVM's verifier does): the depth
// d(pc) above the locals is defined at every reachable instruction by
//   d(0) = 0
//   d(next) = d(pc) - pops(pc) + pushes(pc)         on the fall-through path (opcodes.def)
//   d(target) = d(pc)                               for the taken jump of AND, OR, FOR_TEST,
//                                                   FOR_NEXT, FOR_ITER, LOOP, JUMP (they pop nothing there)
//   d(target) = d(pc) - 1                           for JUMP_IF_FALSE (the condition is popped)
// and must be single-valued: two paths reaching one instruction agree on its depth. Checked
// with it: every opcode is known, every operand in range (constants, locals, globals,
// procedures), every jump lands on an instruction, no instruction pops below the locals, no
// path runs past the end, RETURN / RETURN_NIL carry the depth they run at and HALT runs at 0,
// and each statement boundary the generator recorded has its recorded depth. The largest d is
// the function's max_stack, which the VM reserves before running it.
#include <string>
#include <vector>

#include "compiler.hpp"

namespace ups::lang {

namespace {

std::string at(std::size_t pc) { return "at offset " + std::to_string(pc); }

}  // namespace

std::string verify(Function& f, const Unit& unit, const std::vector<Boundary>& boundaries, bool keep_depths) {
  const auto& code = f.code;
  const std::size_t n = code.size();
  if (n == 0) return "no code";
  // depth[pc]: kNotStart inside an instruction, kUnreached at an instruction not reached (yet).
  constexpr int kNotStart = -2, kUnreached = -1;
  thread_local std::vector<int> depth;   // scratch, reused: verifying allocates nothing per function
  thread_local std::vector<std::size_t> work;
  depth.assign(n, kNotStart);
  work.clear();
  for (std::size_t pc = 0; pc < n;) {
    if (code[pc] >= kNumOps) return "unknown opcode " + std::to_string(code[pc]) + " " + at(pc);
    depth[pc] = kUnreached;
    const std::size_t size = static_cast<std::size_t>(op_size(static_cast<Op>(code[pc])));
    if (pc + size > n) return std::string(op_name(static_cast<Op>(code[pc]))) + " " + at(pc) + " runs past the end";
    pc += size;
  }

  std::string error;
  auto reach = [&](long target, int d, std::size_t from) {
    if (!error.empty()) return;
    if (target < 0 || static_cast<std::size_t>(target) >= n) {
      error = "the path from " + at(from) + " runs past the end of the code";
      return;
    }
    const auto t = static_cast<std::size_t>(target);
    if (depth[t] == kNotStart) {
      error = "a jump " + at(from) + " lands inside an instruction (offset " + std::to_string(t) + ")";
      return;
    }
    if (depth[t] == kUnreached) {
      depth[t] = d;
      work.push_back(t);
    } else if (depth[t] != d) {
      error = "offset " + std::to_string(t) + " is reached with stack depth " + std::to_string(depth[t]) + " and " +
              std::to_string(d) + " (from " + std::to_string(from) + ")";
    }
  };

  int max_depth = 0;
  depth[0] = 0;
  work.push_back(0);
  while (!work.empty() && error.empty()) {
    std::size_t pc = work.back();
    work.pop_back();
    for (;;) {   // along the fall-through path; other successors go on the work list
      const Op op = static_cast<Op>(code[pc]);
      const OpInfo& info = kOpInfo[code[pc]];
      const int d = depth[pc];
      // Operands, by the letters of opcodes.def.
      std::size_t p = pc + 1;
      int count = 0;
      long jump = -1;
      int depth_operand = -1;
      for (const char* c = info.operands; *c; ++c) {
        unsigned v;
        if (*c == 'n' || *c == 'm') {
          v = code[p];
          p += 1;
        } else {
          v = static_cast<unsigned>(code[p] | (code[p + 1] << 8));
          p += 2;
        }
        switch (*c) {
          case 'k':
            if (v >= f.constants.size()) return std::string(info.name) + " " + at(pc) + ": no constant " + std::to_string(v);
            break;
          case 'l':
            if (static_cast<int>(v) >= f.num_locals) return std::string(info.name) + " " + at(pc) + ": no local " + std::to_string(v);
            break;
          case 'g':
            if (v >= unit.globals.size()) return std::string(info.name) + " " + at(pc) + ": no global " + std::to_string(v);
            break;
          case 'p':
            if (v >= unit.procs.size()) return std::string(info.name) + " " + at(pc) + ": no procedure " + std::to_string(v);
            break;
          case 'j': jump = static_cast<long>(p) + static_cast<long>(v); break;
          case 'b': jump = static_cast<long>(p) - static_cast<long>(v); break;
          case 'd': depth_operand = static_cast<int>(v); break;
          case 'n': count = static_cast<int>(v); break;
          default: break;
        }
      }
      const int pops = info.pops < 0 ? count : info.pops;
      if (d < pops)
        return std::string(info.name) + " " + at(pc) + " pops " + std::to_string(pops) + " values from a stack of " +
               std::to_string(d);
      const int nd = d - pops + info.pushes;
      if (nd > max_depth) max_depth = nd;
      if (d > max_depth) max_depth = d;
      bool falls = true;   // into the next instruction, at depth nd
      switch (op) {
        case Op::JUMP:
        case Op::LOOP:
          reach(jump, d, pc);
          falls = false;
          break;
        case Op::JUMP_IF_FALSE: reach(jump, nd, pc); break;
        case Op::AND:
        case Op::OR:
        case Op::FOR_TEST_L:
        case Op::FOR_TEST_G:
        case Op::FOR_NEXT_L:
        case Op::FOR_NEXT_G:
        case Op::FOR_ITER_L:
        case Op::FOR_ITER_G: reach(jump, d, pc); break;
        case Op::RETURN:
        case Op::RETURN_NIL:
          if (depth_operand != d)
            return std::string(info.name) + " " + at(pc) + " records stack depth " + std::to_string(depth_operand) +
                   " but runs at " + std::to_string(d);
          falls = false;
          break;
        case Op::HALT:
          if (d != 0) return "HALT " + at(pc) + " runs at stack depth " + std::to_string(d) + ", not 0";
          falls = false;
          break;
        default: break;
      }
      if (!falls || !error.empty()) break;
      if (p < n && depth[p] == kUnreached) {   // the common case: straight on
        depth[p] = nd;
        pc = p;
        continue;
      }
      reach(static_cast<long>(p), nd, pc);   // the end of the code, a join, or an error
      break;
    }
  }
  if (!error.empty()) return error;
  for (const auto& b : boundaries) {
    if (b.pc >= n || depth[b.pc] == kNotStart) return "a statement boundary " + at(b.pc) + " is not an instruction";
    if (depth[b.pc] >= 0 && depth[b.pc] != b.depth)
      return "the statement " + at(b.pc) + " starts at stack depth " + std::to_string(depth[b.pc]) +
             ", the compiler recorded " + std::to_string(b.depth);
  }
  f.max_stack = max_depth;
  if (keep_depths) {
    f.depth_at.resize(n);
    for (std::size_t i = 0; i < n; ++i) f.depth_at[i] = static_cast<std::int16_t>(depth[i] < 0 ? -1 : depth[i]);
  }
  return {};
}

}  // namespace ups::lang

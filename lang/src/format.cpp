// Printing: numbers, positions, diagnostics, the bytecode listing and TraceMachine.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>

#include "internal.hpp"

namespace ups::lang {

namespace {
const char* const kMath1Names[] = {
#define MATH1(id, name, domain, value, error) name,
#include "builtins.def"
};
const char* const kModeNames[] = {
#define MODE(id, name, apply) name,
#include "builtins.def"
};
const char* const kLoadingNames[] = {
#define LOADING(id, name, value) name,
#include "builtins.def"
};
}  // namespace

const char* math1_name(Math1 m) {
  const auto i = static_cast<std::size_t>(m);
  return i < sizeof kMath1Names / sizeof kMath1Names[0] ? kMath1Names[i] : "?";
}
const char* mode_name(Mode m) {
  const auto i = static_cast<std::size_t>(m);
  return i < sizeof kModeNames / sizeof kModeNames[0] ? kModeNames[i] : "?";
}
const char* loading_name(Loading l) {
  const auto i = static_cast<std::size_t>(l);
  return i < sizeof kLoadingNames / sizeof kLoadingNames[0] ? kLoadingNames[i] : "?";
}

std::string format_number(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buf[32];
  std::string s;
  const int n = std::snprintf(buf, sizeof buf, "%.6f", x);
  if (n >= static_cast<int>(sizeof buf)) {
    s.resize(static_cast<std::size_t>(n) + 1);
    std::snprintf(s.data(), s.size(), "%.6f", x);
    s.resize(static_cast<std::size_t>(n));
  } else {
    s.assign(buf, static_cast<std::size_t>(n));
  }
  const auto dot = s.find('.');
  if (dot != std::string::npos) {
    std::size_t end = s.size();
    while (end > dot + 1 && s[end - 1] == '0') --end;
    if (end == dot + 1) end = dot;
    s.resize(end);
  }
  if (s == "-0") s = "0";
  return s;
}

std::string format_shortest(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  if (x == 0) return "0";   // -0 too
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific);
  // buf: [-]d[.ddd]e(+|-)XX — the fewest digits that read back to x.
  std::string_view t(buf, static_cast<std::size_t>(r.ptr - buf));
  std::string out;
  if (t.front() == '-') {
    out += '-';
    t.remove_prefix(1);
  }
  const std::size_t e_at = t.find('e');
  std::string digits;
  for (char c : t.substr(0, e_at))
    if (c != '.') digits += c;
  int exp = 0;
  std::from_chars(t.data() + e_at + 1 + (t[e_at + 1] == '+'), t.data() + t.size(), exp);
  const int k = static_cast<int>(digits.size());
  const int n = exp + 1;   // x = 0.DIGITS * 10^n
  if (n > -6 && n <= 21) {
    if (k <= n) {
      out += digits;
      out.append(static_cast<std::size_t>(n - k), '0');
    } else if (n > 0) {
      out.append(digits, 0, static_cast<std::size_t>(n));
      out += '.';
      out.append(digits, static_cast<std::size_t>(n));
    } else {
      out += "0.";
      out.append(static_cast<std::size_t>(-n), '0');
      out += digits;
    }
    return out;
  }
  out += digits[0];
  if (k > 1) {
    out += '.';
    out.append(digits, 1);
  }
  out += exp < 0 ? "e-" : "e+";
  out += std::to_string(exp < 0 ? -exp : exp);
  return out;
}

namespace {
// append_text's work: false as soon as `out` would hold more than max_size bytes (it then
// holds a prefix of the text, at most max_size bytes plus one item's; `reached` is how long
// the text is known to be, at least).
bool text_into(const kin::Robot& robot, const Value& v, std::string& out, bool quote_strings, std::size_t max_size,
               std::size_t& reached) {
  switch (v.tag) {
    case Tag::Num: out += format_shortest(v.n); break;
    case Tag::Bool: out += v.b ? "true" : "false"; break;
    case Tag::Str:
      if (v.as_str().size() > max_size - std::min(max_size, out.size())) {
        reached = out.size() + v.as_str().size();
        return false;
      }
      if (!quote_strings) {
        out += v.as_str();
        return true;
      }
      out += '"';
      for (char c : v.as_str()) {
        switch (c) {
          case '"': out += "\\\""; break;
          case '\\': out += "\\\\"; break;
          case '\n': out += "\\n"; break;
          case '\t': out += "\\t"; break;
          default: out += c;
        }
      }
      out += '"';
      break;
    case Tag::Pos: out += format_position(robot, v.as_pos()); break;
    case Tag::List: {   // nesting is bounded (kMaxListDepth): so is this recursion
      out += '[';
      bool first = true;
      for (const Value& item : v.as_list().items) {
        if (!first) out += ", ";
        first = false;
        if (!text_into(robot, item, out, true, max_size, reached)) return false;
      }
      out += ']';
      break;
    }
    case Tag::Nil: out += "nothing"; break;
    case Tag::Undef: out += "undefined"; break;
  }
  reached = out.size();
  return out.size() <= max_size;
}
}  // namespace

void append_text(const kin::Robot& robot, const Value& v, std::string& out, bool quote_strings) {
  std::size_t reached = 0;
  text_into(robot, v, out, quote_strings, std::string::npos, reached);
}

bool append_text_within(const kin::Robot& robot, const Value& v, std::string& out, std::size_t max_size,
                        std::size_t& reached) {
  return text_into(robot, v, out, false, max_size, reached);
}

std::string format_position(const kin::Robot& robot, const kin::Position& p) {
  std::string s;
  const auto& info = robot.info();
  if (p.space == kin::Space::Cartesian) {
    const Eigen::Vector3d a = kin::to_rxyz(p.pose.linear());
    const Eigen::Vector3d t = p.pose.translation();
    s = "trans(rxyz(" + format_number(kin::rad2deg(a[0])) + ", " + format_number(kin::rad2deg(a[1])) + ", " +
        format_number(kin::rad2deg(a[2])) + "), vect(" + format_number(t[0]) + ", " + format_number(t[1]) + ", " +
        format_number(t[2]) + "))";
    return s;
  }
  const bool joint = p.space == kin::Space::Joint;
  s = joint ? "joint(" : "actuator(";
  for (int i = 0; i < p.values.size(); ++i) {
    if (i) s += ", ";
    kin::Unit u = kin::Unit::Inch;
    if (joint && i < static_cast<int>(info.joints.size())) u = info.joints[i].unit;
    if (!joint && i < static_cast<int>(info.actuators.size())) u = info.actuators[i].unit;
    s += format_number(kin::to_external(u, p.values[i]));
  }
  return s + ")";
}

std::string describe(const Value& v) {
  switch (v.tag) {
    case Tag::Undef: return "no value";
    case Tag::Nil: return "nothing";
    case Tag::Num: return "a number";
    case Tag::Bool: return v.b ? "true" : "false";
    case Tag::Str: return "a string";
    case Tag::Pos:
      switch (v.as_pos().space) {
        case kin::Space::Actuator: return "an actuator position";
        case kin::Space::Joint: return "a joint position";
        case kin::Space::Cartesian: return "a trans position";
      }
      break;
    case Tag::List: return "a list";
  }
  return "a value";
}

std::string format_value(const kin::Robot& robot, const Value& v) {
  std::string s;
  append_text(robot, v, s);
  return s;
}

std::string format(const Diagnostic& d) {
  std::string s = d.file;
  if (d.line > 0) s += ":" + std::to_string(d.line) + ":" + std::to_string(d.column);
  s += ": error: " + d.message + "\n";
  if (d.line > 0 && !d.source_line.empty()) {
    s += "  " + d.source_line + "\n  ";
    const std::size_t col = d.column > 0 ? static_cast<std::size_t>(d.column - 1) : 0;
    for (std::size_t i = 0; i < col && i < d.source_line.size(); ++i) s += d.source_line[i] == '\t' ? '\t' : ' ';
    s += '^';
    std::size_t len = static_cast<std::size_t>(std::max(1, d.length));
    if (col + len > d.source_line.size()) len = d.source_line.size() > col ? d.source_line.size() - col : 1;
    for (std::size_t i = 1; i < len; ++i) s += '~';
    s += '\n';
  }
  for (const auto& c : d.call_stack) s += "  " + c + "\n";
  return s;
}

// ---- disassembler ----------------------------------------------------------------------

namespace {

void disassemble_function(const kin::Robot* robot, const Function& f, std::ostream& out) {
  const Unit& u = *f.unit;
  out << "== " << f.name;
  if (f.name != "<main>") out << "(" << f.arity << " params, " << f.num_locals << " locals)";
  out << " " << *u.file_names[static_cast<std::size_t>(f.def_file)];
  if (f.def_line) out << ":" << f.def_line;
  out << " ==\n";
  const std::size_t n = f.code.size();
  std::size_t pc = 0;
  const LineEntry* last = nullptr;
  char buf[64];
  while (pc < n) {
    const Op op = static_cast<Op>(f.code[pc]);
    const LineEntry* e = f.find_line(pc);
    std::snprintf(buf, sizeof buf, "%04zu ", pc);
    out << buf;
    if (e && e != last && (!last || e->line != last->line || e->file != last->file)) {
      std::snprintf(buf, sizeof buf, "%5d:%-3d ", e->line, e->col);
    } else {
      std::snprintf(buf, sizeof buf, "%9s ", "|");
    }
    last = e;
    out << buf;
    if (*op_operands(op)) {
      std::snprintf(buf, sizeof buf, "%-14s", op_name(op));
      out << buf;
    } else {
      out << op_name(op);
    }
    std::size_t at = pc + 1;
    std::string comment;
    auto note = [&](const std::string& c) { comment += (comment.empty() ? "" : ", ") + c; };
    for (const char* c = op_operands(op); *c; ++c) {
      unsigned v;
      if (*c == 'n' || *c == 'm') {
        v = at < n ? f.code[at] : 0;
        at += 1;
      } else {
        v = at + 1 < n ? static_cast<unsigned>(f.code[at] | (f.code[at + 1] << 8)) : 0;
        at += 2;
      }
      out << ' ';
      switch (*c) {
        case 'k':
          out << v;
          if (v < f.constants.size()) {
            const Value& k = f.constants[v];
            note(k.tag == Tag::Str ? "\"" + std::string(k.as_str()) + "\"" : robot ? format_value(*robot, k) : format_number(k.n));
          }
          break;
        case 'g': out << v; if (v < u.globals.size()) note(u.globals[v]); break;
        case 'l': out << v; if (v < f.local_names.size()) note(f.local_names[v]); break;
        case 'p': out << v; if (v < u.procs.size()) note(u.procs[v]); break;
        case 'j': std::snprintf(buf, sizeof buf, "-> %04zu", at + v); out << buf; break;
        case 'b': std::snprintf(buf, sizeof buf, "-> %04zu", at - v); out << buf; break;
        case 'n': out << v; break;
        case 'd': out << v; break;
        case 'm':
          out << v;
          if (op == Op::MATH1 && v < static_cast<unsigned>(Math1::COUNT_)) comment = math1_name(static_cast<Math1>(v));
          else if (op == Op::MODE && (v >> 1) < static_cast<unsigned>(Mode::COUNT_))
            comment = std::string((v & 1) ? "enable " : "disable ") + mode_name(static_cast<Mode>(v >> 1));
          else if (op == Op::LOADING && v < static_cast<unsigned>(Loading::COUNT_)) comment = loading_name(static_cast<Loading>(v));
          else if (op == Op::MOVE) comment = std::string(plan::motion_word(static_cast<plan::MotionKind>(v)));
          else if (op == Op::MOVE_AXIS) comment = v ? "#" : "@";
          else if (op == Op::SET_OUTPUT || op == Op::WAIT_INPUT) comment = v ? "on" : "off";
          else if (op == Op::WAIT_INPUT_T) comment = std::string((v & 1) ? "on" : "off") + ((v & 2) ? ", error on timeout" : "");
          break;
      }
    }
    if (!comment.empty()) out << "    ; " << comment;
    out << '\n';
    pc = at;
  }
}

}  // namespace

void disassemble(const Program& p, std::ostream& out) {
  disassemble_function(nullptr, *p.main, out);
  for (const auto& f : p.procs)
    if (f) {
      out << '\n';
      disassemble_function(nullptr, *f, out);
    }
}

// ---- Machine: the defaults of the I/O calls added after the first ones -------------------

bool Machine::input(int n, const SourceLoc& loc) {
  throw plan::PlanError(loc, "input(" + std::to_string(n) + "): this machine cannot read an input as a value");
}
bool Machine::output(int n, const SourceLoc& loc) {
  throw plan::PlanError(loc, "output(" + std::to_string(n) + "): this machine cannot read an output as a value");
}
bool Machine::wait_input_for(int n, bool, double, const SourceLoc& loc) {
  throw plan::PlanError(loc, "wait input " + std::to_string(n) + " ... timeout: this machine has no timed wait");
}
void Machine::pulse_output(int n, double seconds, const SourceLoc& loc) {
  set_output(n, true, loc);
  dwell(seconds, loc);
  set_output(n, false, loc);
}

// ---- TraceMachine ----------------------------------------------------------------------

namespace {
std::string where(const SourceLoc& loc) {
  std::string f = loc.file_name();
  const auto slash = f.find_last_of('/');
  if (slash != std::string::npos) f = f.substr(slash + 1);
  return "@" + f + ":" + std::to_string(loc.line) + " ";
}
const char* profile_word(plan::Profile p) { return p == plan::Profile::Sinusoidal ? "sin" : "sq"; }
}  // namespace

TraceMachine::TraceMachine(const kin::Robot& robot, Machine* inner, std::ostream& out)
    : robot_(robot), inner_(inner), out_(out) {
  if (!inner_) planner_ = std::make_unique<plan::Planner>(robot, robot.home());
}

void TraceMachine::motion(const plan::MotionCommand& cmd) {
  const auto& info = robot_.info();
  std::string text(plan::motion_word(cmd.kind));
  if (cmd.kind == plan::MotionKind::Carriage) {
    text += " " + format_number(cmd.carriage);
  } else if (cmd.single) {
    const auto& s = *cmd.single;
    const bool joint = s.space == kin::Space::Joint;
    const kin::Unit u = joint ? info.joints[s.index].unit : info.actuators[s.index].unit;
    text += std::string(joint ? " #" : " @") + std::to_string(s.index + 1) + " " + format_number(kin::to_external(u, s.value));
  } else {
    for (std::size_t i = 0; i < cmd.points.size(); ++i)
      text += (i ? ", " : " ") + format_position(robot_, cmd.points[i]);
  }
  const auto& m = cmd.modal;
  text += " | speed " + format_number(m.speed) + " accel " + format_number(m.acceleration) + " " +
          profile_word(m.accel_profile) + " decel " + format_number(m.deceleration) + " " + profile_word(m.decel_profile);
  if (m.continuous) text += " cp";
  if (m.quintic_blend) text += " c2";
  if (m.cartesian_joint) text += " cj";
  if (m.cartesian_blend) text += " cb";
  if (m.world_frame) text += " world";
  if (m.time_optimal) text += " topt";
  if (m.linear_speed > 0) text += " tcp " + format_number(m.linear_speed) + " in/s";
  if (m.angular_speed > 0) text += " tcp " + format_number(kin::rad2deg(m.angular_speed)) + " deg/s";
  if (std::isfinite(m.blend_zone)) text += " zone " + format_number(m.blend_zone) + " in";
  if (m.loading == kin::LoadingMode::Top) text += " top";
  if (m.tool) text += " tool " + format_position(robot_, kin::Position::trans(*m.tool));
  if (m.payload != 0) text += " payload " + format_number(m.payload);

  if (inner_)
    inner_->motion(cmd);
  else
    planner_->append(cmd);   // the real planner: same resolution, checks and messages
  out_ << where(cmd.loc) << text << '\n';
}

void TraceMachine::sync(const SourceLoc& loc) {
  if (inner_) inner_->sync(loc);
  out_ << where(loc) << "sync\n";
}

void TraceMachine::dwell(double seconds, const SourceLoc& loc) {
  if (inner_) inner_->dwell(seconds, loc);
  out_ << where(loc) << "wait " << format_number(seconds) << '\n';
}

void TraceMachine::set_output(int n, bool on, const SourceLoc& loc) {
  if (inner_) {
    inner_->set_output(n, on, loc);
  } else if (n >= 1 && n <= (1 << 16)) {
    if (outputs_.size() <= static_cast<std::size_t>(n)) outputs_.resize(static_cast<std::size_t>(n) + 1);
    outputs_[static_cast<std::size_t>(n)] = on;
  }
  out_ << where(loc) << "set output " << n << (on ? " on" : " off") << '\n';
}

void TraceMachine::wait_input(int n, bool on, const SourceLoc& loc) {
  if (inner_) inner_->wait_input(n, on, loc);
  out_ << where(loc) << "wait input " << n << (on ? " on" : " off") << '\n';
}

bool TraceMachine::input(int n, const SourceLoc& loc) {
  const bool on = inner_ ? inner_->input(n, loc) : n >= 1 && static_cast<std::size_t>(n) < outputs_.size() && outputs_[n];
  out_ << where(loc) << "input " << n << (on ? " on" : " off") << '\n';
  return on;
}

bool TraceMachine::output(int n, const SourceLoc& loc) {
  return inner_ ? inner_->output(n, loc) : n >= 1 && static_cast<std::size_t>(n) < outputs_.size() && outputs_[n];
}

bool TraceMachine::wait_input_for(int n, bool on, double timeout, const SourceLoc& loc) {
  bool came;
  if (inner_) {
    came = inner_->wait_input_for(n, on, timeout, loc);
  } else {
    const bool now = n >= 1 && static_cast<std::size_t>(n) < outputs_.size() && outputs_[n];
    came = now == on;
  }
  out_ << where(loc) << "wait input " << n << (on ? " on" : " off") << " timeout " << format_number(timeout)
       << (came ? " came" : " timed out") << '\n';
  return came;
}

void TraceMachine::pulse_output(int n, double seconds, const SourceLoc& loc) {
  if (inner_) inner_->pulse_output(n, seconds, loc);
  out_ << where(loc) << "pulse output " << n << " " << format_number(seconds) << '\n';
}

kin::Vec TraceMachine::commanded(const SourceLoc& loc) {
  return inner_ ? inner_->commanded(loc) : planner_->end_q();   // not printed: it changes nothing
}

kin::Vec TraceMachine::here(const SourceLoc& loc) {
  kin::Vec q = inner_ ? inner_->here(loc) : planner_->end_q();
  out_ << where(loc) << "here " << format_position(robot_, kin::Position::actuator(q)) << '\n';
  return q;
}

std::string format_more_errors(const CompileResult& r) {
  if (r.more_errors <= 0) return {};
  return "and " + std::to_string(r.more_errors) + " more error" + (r.more_errors == 1 ? "" : "s") +
         " (the first " + std::to_string(CompileResult::kMaxErrors) + " are shown)\n";
}

}  // namespace ups::lang

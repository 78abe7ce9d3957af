// The lexer: characters -> tokens. Hand-written; each token carries its line, column and
// length for diagnostics. A malformed token is an Error token whose text is the message, so
// the parser reports it where it stands. A number literal too large for a double is a Number
// token marked too_large (value 0, message in `str`): the parser reports it at the literal
// and goes on, so no value in a program is ever infinite and the error does not cascade.
#include "lexer.hpp"

#include <array>
#include <cmath>
#include <cstdlib>
#include <utility>

namespace ups::lang {

namespace {

struct Keyword {
  std::string_view word;
  Tok tok;
};
constexpr Keyword kKeywords[] = {
    {"and", Tok::And},       {"or", Tok::Or},         {"not", Tok::Not},
    {"if", Tok::If},         {"then", Tok::Then},     {"elif", Tok::Elif},
    {"else", Tok::Else},     {"end", Tok::End},       {"while", Tok::While},
    {"do", Tok::Do},         {"for", Tok::For},       {"def", Tok::Def},
    {"return", Tok::Return}, {"print", Tok::Print},   {"true", Tok::True},
    {"false", Tok::False},   {"speed", Tok::Speed},   {"acceleration", Tok::Acceleration},
    {"deceleration", Tok::Deceleration},              {"enable", Tok::Enable},
    {"disable", Tok::Disable}, {"move", Tok::Move},   {"moves", Tok::Moves},
    {"movec", Tok::Movec},   {"movesp", Tok::Movesp}, {"wait", Tok::Wait},
    {"sync", Tok::Sync},     {"set", Tok::Set},       {"include", Tok::Include},
    {"global", Tok::Global}, {"loading", Tok::Loading}, {"frame", Tok::Frame},
    {"tool", Tok::Tool},     {"pulse", Tok::Pulse}, {"carriage", Tok::Carriage},
    {"linearspeed", Tok::Linearspeed}, {"angularspeed", Tok::Angularspeed}, {"blendzone", Tok::Blendzone},
    {"payload", Tok::Payload},
};
constexpr std::size_t kNumKeywords = sizeof kKeywords / sizeof kKeywords[0];

bool is_ident_start(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }

}  // namespace

const std::string_view* Lexer::keywords(std::size_t& count) {
  static const auto words = [] {
    std::array<std::string_view, kNumKeywords> w{};
    for (std::size_t i = 0; i < kNumKeywords; ++i) w[i] = kKeywords[i].word;
    return w;
  }();
  count = words.size();
  return words.data();
}

bool Lexer::is_keyword(std::string_view w) {
  for (const auto& k : kKeywords)
    if (k.word == w) return true;
  return false;
}

Token Lexer::make(Tok t, std::size_t start, int line, int col) {
  Token tok;
  tok.type = t;
  tok.text = src_.substr(start, pos_ - start);
  tok.line = line;
  tok.col = col;
  prev_ = t;
  return tok;
}

Token Lexer::next() {
  for (;;) {
    while (pos_ < src_.size() && (src_[pos_] == ' ' || src_[pos_] == '\t' || src_[pos_] == '\r')) ++pos_;
    if (pos_ >= src_.size()) break;
    const char c = src_[pos_];
    if (c == '#') {
      const char d = pos_ + 1 < src_.size() ? src_[pos_ + 1] : '\0';
      if (prev_ == Tok::Move && (is_digit(d) || d == '(')) break;   // move #3 / move #(i)
      while (pos_ < src_.size() && src_[pos_] != '\n') ++pos_;
      continue;
    }
    break;
  }
  const std::size_t start = pos_;
  const int line = line_;
  const int col = static_cast<int>(pos_ - line_start_) + 1;
  if (pos_ >= src_.size()) return make(Tok::Eof, start, line, col);

  const char c = src_[pos_++];
  auto two = [&](char second, Tok yes, Tok no) {
    if (pos_ < src_.size() && src_[pos_] == second) {
      ++pos_;
      return make(yes, start, line, col);
    }
    return make(no, start, line, col);
  };
  switch (c) {
    case '\n': {
      Token t = make(Tok::Newline, start, line, col);
      ++line_;
      line_start_ = pos_;
      return t;
    }
    case '(': return make(Tok::LParen, start, line, col);
    case ')': return make(Tok::RParen, start, line, col);
    case '[': return make(Tok::LBracket, start, line, col);
    case ']': return make(Tok::RBracket, start, line, col);
    case ',': return make(Tok::Comma, start, line, col);
    case '+': return make(Tok::Plus, start, line, col);
    case '-': return make(Tok::Minus, start, line, col);
    case '*': return make(Tok::Star, start, line, col);
    case '/': return two('/', Tok::SlashSlash, Tok::Slash);
    case '%': return make(Tok::Percent, start, line, col);
    case '^': return make(Tok::Caret, start, line, col);
    case '@': return make(Tok::At, start, line, col);
    case '#': return make(Tok::Hash, start, line, col);
    case '=': return two('=', Tok::Eq, Tok::Assign);
    case '<': return two('=', Tok::Le, Tok::Lt);
    case '>': return two('=', Tok::Ge, Tok::Gt);
    case '!':
      if (pos_ < src_.size() && src_[pos_] == '=') {
        ++pos_;
        return make(Tok::Ne, start, line, col);
      } else {
        Token t = make(Tok::Error, start, line, col);
        t.str = "unexpected character '!' (did you mean '!=' or 'not'?)";
        return t;
      }
    case '"': {
      std::string s;
      while (pos_ < src_.size() && src_[pos_] != '"' && src_[pos_] != '\n') {
        char ch = src_[pos_++];
        if (ch == '\\' && pos_ < src_.size() && src_[pos_] != '\n') {
          char e = src_[pos_++];
          switch (e) {
            case 'n': ch = '\n'; break;
            case 't': ch = '\t'; break;
            case '"': ch = '"'; break;
            case '\\': ch = '\\'; break;
            default: s += '\\'; ch = e; break;
          }
        }
        s += ch;
      }
      if (pos_ >= src_.size() || src_[pos_] != '"') {
        Token t = make(Tok::Error, start, line, col);
        t.str = "unterminated string: expected a closing '\"' before the end of the line";
        return t;
      }
      ++pos_;
      Token t = make(Tok::String, start, line, col);
      t.str = std::move(s);
      return t;
    }
    default: break;
  }
  if (is_digit(c) || (c == '.' && pos_ < src_.size() && is_digit(src_[pos_]))) {
    while (pos_ < src_.size() && is_digit(src_[pos_])) ++pos_;
    if (pos_ < src_.size() && src_[pos_] == '.') {
      ++pos_;
      while (pos_ < src_.size() && is_digit(src_[pos_])) ++pos_;
    }
    if (pos_ < src_.size() && (src_[pos_] == 'e' || src_[pos_] == 'E')) {
      std::size_t p = pos_ + 1;
      if (p < src_.size() && (src_[p] == '+' || src_[p] == '-')) ++p;
      if (p < src_.size() && is_digit(src_[p])) {
        pos_ = p;
        while (pos_ < src_.size() && is_digit(src_[pos_])) ++pos_;
      }
    }
    Token t = make(Tok::Number, start, line, col);
    t.number = std::strtod(std::string(t.text).c_str(), nullptr);
    if (pos_ < src_.size() && (is_ident_start(src_[pos_]) || src_[pos_] == '.')) {
      while (pos_ < src_.size() && (is_ident_start(src_[pos_]) || is_digit(src_[pos_]) || src_[pos_] == '.')) ++pos_;
      Token e = make(Tok::Error, start, line, col);
      e.str = "malformed number '" + std::string(e.text) + "'";
      return e;
    }
    if (!std::isfinite(t.number)) {   // the parser reports it: no value in a program is ever infinite
      t.too_large = true;
      t.number = 0;
      t.str = "number " + std::string(t.text) + " is too large: numbers are at most about 1.8e308";
    }
    return t;
  }
  if (is_ident_start(c)) {
    while (pos_ < src_.size() && (is_ident_start(src_[pos_]) || is_digit(src_[pos_]))) ++pos_;
    std::string_view w = src_.substr(start, pos_ - start);
    for (const auto& k : kKeywords)
      if (k.word == w) return make(k.tok, start, line, col);
    return make(Tok::Ident, start, line, col);
  }
  // Anything else: one UTF-8 sequence as a single bad character.
  while (pos_ < src_.size() && (static_cast<unsigned char>(src_[pos_]) & 0xC0) == 0x80) ++pos_;
  Token t = make(Tok::Error, start, line, col);
  t.str = "unexpected character '" + std::string(t.text) + "'";
  return t;
}

std::string describe(const Token& t) {
  switch (t.type) {
    case Tok::Eof: return "end of file";
    case Tok::Newline: return "end of line";
    case Tok::Number: return "number " + std::string(t.text);
    case Tok::String: return "string " + std::string(t.text);
    case Tok::Error: return "'" + std::string(t.text) + "'";
    default: return "'" + std::string(t.text) + "'";
  }
}

}  // namespace ups::lang

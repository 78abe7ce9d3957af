// Internal: the hand-written lexer. Tokens carry line, column (1-based, bytes) and length.
#pragma once

#include <string>
#include <string_view>

namespace ups::lang {

enum class Tok {
  Eof, Newline, Number, String, Ident, Error,
  LParen, RParen, LBracket, RBracket, Comma, Assign,
  Eq, Ne, Lt, Le, Gt, Ge, Plus, Minus, Star, Slash, SlashSlash, Percent, Caret, At, Hash,
  // keywords (lowercase)
  And, Or, Not, If, Then, Elif, Else, End, While, Do, For, Def, Return, Print, True, False,
  Speed, Acceleration, Deceleration, Enable, Disable, Move, Moves, Movec, Movesp, Wait, Sync,
  Set, Include, Global, Loading, Frame, Tool, Pulse, Carriage,
  Linearspeed, Angularspeed, Blendzone,   // tool speeds and blend zones (in/s, deg/s, in)
  Payload,                                // the package the arm carries (lb)
};

struct Token {
  Tok type = Tok::Eof;
  std::string_view text;   // the token's characters in the source
  int line = 1, col = 1;
  double number = 0;       // Number
  bool too_large = false;  // Number: beyond the largest double (number is 0, str the message)
  std::string str;         // String (escapes resolved); Error, too_large Number: the message
  int length() const { return text.empty() ? 1 : static_cast<int>(text.size()); }
};

/// `#` starts a comment, except right after `move` where `#3` / `#(i)` names a joint.
class Lexer {
 public:
  explicit Lexer(std::string_view src, int first_line = 1) : src_(src), line_(first_line) {}
  Token next();
  /// Whether `w` is a keyword (and so cannot name a variable or procedure).
  static bool is_keyword(std::string_view w);
  /// Every keyword, in the order of the Tok enum (for "did you mean" suggestions).
  static const std::string_view* keywords(std::size_t& count);

 private:
  Token make(Tok t, std::size_t start, int line, int col);
  std::string_view src_;
  std::size_t pos_ = 0;
  int line_;
  std::size_t line_start_ = 0;
  Tok prev_ = Tok::Newline;
};

/// How a token reads in a message: 'x', number 3, end of line, end of file, "text".
std::string describe(const Token& t);

}  // namespace ups::lang

#include "papilio/configfile/parse.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <memory>
#include <string>

namespace papilio::configfile {

namespace {

[[noreturn]] void refuse(const char* what, std::uint32_t line, std::string_view path) {
  throw toml::parse_error(what, toml::source_position{line, 1}, std::make_shared<const std::string>(path));
}

// The TOML lexer's states, as far as the screen needs them.
enum class In { code, comment, basic, literal, ml_basic, ml_literal };

bool starts(std::string_view s, std::size_t i, std::string_view with) { return s.substr(i, with.size()) == with; }

// What a string may follow: the start of a line, =, [, {, a comma, or the dot of a dotted key
// (not a number's: a digit before it, which also leaves out a bare key ending in a digit; and
// never after the = of its line, where a dot is part of a value the lexers read on through, e.g.
// `_ = 6guard.'µ'`).
// A dotted key's dot follows a key: a bare key's letter or a quoted key's quote. One right after
// `{`, `[`, `,`, `=`, another dot or a line's start (`x = 6c={.'µ'`) is no key's, and the lexers
// read on past it.
bool starts_token(char prev, char before, bool in_key) {
  const bool after_key = (before >= 'A' && before <= 'Z') || (before >= 'a' && before <= 'z') || before == '_' ||
                         before == '-' || before == '"' || before == '\'';
  return prev == '\n' || prev == '=' || prev == '[' || prev == '{' || prev == ',' ||
         (prev == '.' && in_key && after_key);
}

bool word_char(unsigned char c) {
  return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_' || c == '-' ||
         c == '+' || c == '.' || c == ':';
}

// What TOML's code may hold outside strings and comments: bare keys, numbers, dates and times,
// booleans, inf and nan, the punctuation of keys, tables, arrays and inline tables, and blanks.
bool code_char(unsigned char c) {
  return word_char(c) || c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '=' || c == '[' || c == ']' ||
         c == '{' || c == '}' || c == ',';
}

// A table header ends with its line, closed or not (toml++ names the unclosed one's line).
void close_headers(std::string& nest) {
  while (!nest.empty() && nest.back() == 'h') nest.pop_back();
}

}  // namespace

toml::table parse_toml(std::string_view text, std::string_view path) {
  In in = In::code;
  std::uint32_t line = 1;
  char prev = '\n';          // the last character of the code outside strings and comments, blanks aside
  char before = '\n';        // and the one before it
  bool in_key = true;        // a key may come here: since a new line, {, or a comma; not after =
  unsigned char raw = '\n';  // the code's last character, blanks included
  std::string nest;          // the open brackets: 'h' a table header's, 'a' an array's, 't' an inline table's
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c == '\n') ++line;
    switch (in) {
      case In::code:
        if (c == '"' || c == '\'') {
          // A string starts a token. toml++'s number, date and bare-word lexers read on past a
          // quote that follows them, into what the screen would take for a string's text.
          if (!starts_token(prev, before, in_key))
            refuse("a quote right after a value or a word (a string starts after =, [, {, a comma, a dot, "
                   "a space or a new line)",
                   line, path);
          if (starts(text, i, "\"\"\"")) in = In::ml_basic, i += 2;
          else if (starts(text, i, "'''")) in = In::ml_literal, i += 2;
          else in = c == '"' ? In::basic : In::literal;
        } else if (c == '#') {
          in = In::comment;
        } else if (c >= 0x80) {
          refuse("a non-ASCII character outside a string or a comment (TOML allows them only there: put it in "
                 "quotes, or remove it)",
                 line, path);
        } else if (!code_char(c)) {
          // No valid TOML has one there, and toml++ 3.3's value lexers read on through such bytes
          // into what the screen takes for a string.
          refuse("a character TOML does not allow outside a string or a comment (a control character, or one "
                 "of ()!@$%^&*;<>?/|~`\\: put it in quotes, or remove it)",
                 line, path);
        }
        // Where a key may come: at a line's start outside arrays, after a table's `{`, and after a
        // comma between an inline table's entries. An `=` anywhere else (`_ = 03 = ...`, a second
        // one on a line) is no valid TOML's, and toml++ 3.3's value lexers read on through it.
        if (c == '=') {
          if (!in_key) refuse("an = where no key comes before it (one key = value a line)", line, path);
          in_key = false;
        } else if ((c == '[' || c == '{') && word_char(raw)) {
          // Glued to a number or a word (`1723.50{`, `6Z{g{`): no valid TOML has one there, and
          // toml++ 3.3's lexer is still reading that value, on into what looks like strings.
          refuse("a { or [ right after a value or a word (put a space, an = or a comma before it)", line, path);
        } else if (c == '[') {
          nest.push_back(prev == '\n' || (prev == '[' && !nest.empty() && nest.back() == 'h') ? 'h' : 'a');
          in_key = nest.back() == 'h';
        } else if (c == '{') {
          nest.push_back('t');
          in_key = true;
        } else if (c == ']' || c == '}') {
          if (!nest.empty()) nest.pop_back();
          in_key = false;
        } else if (c == ',') {
          in_key = !nest.empty() && nest.back() == 't';
        } else if (c == '\n') {
          close_headers(nest);
          in_key = nest.empty();
        }
        if (c != ' ' && c != '\t' && c != '\r') before = prev, prev = static_cast<char>(c);
        raw = c;
        break;
      case In::comment:
        if (c == '\n') close_headers(nest), in = In::code, prev = '\n', in_key = nest.empty(), raw = '\n';
        break;
      case In::basic:
        if (c == '\\') ++i;  // an escape: the next character is not the string's end
        else if (c == '"' || c == '\n') in = In::code, prev = static_cast<char>(c);
        break;
      case In::literal:
        if (c == '\'' || c == '\n') in = In::code, prev = static_cast<char>(c);
        break;
      case In::ml_basic:
        if (starts(text, i, "\"\"\"")) {
          in = In::code, i += 2, prev = '"';
        } else if (c == '\\') {
          // After a backslash toml++ 3.3 looks for the whitespace of a line-ending backslash,
          // where it misreads a non-ASCII character: right after it (or after its spaces), and
          // first after the whitespace it trims. Any other escape skips the character it escapes.
          std::size_t j = i + 1;
          while (j < text.size() && (text[j] == ' ' || text[j] == '\t')) ++j;
          if (j < text.size() && static_cast<unsigned char>(text[j]) >= 0x80)
            refuse("a non-ASCII character right after a backslash in a multi-line string (escape it as \\uXXXX)", line,
                   path);
          if (j < text.size() && (text[j] == '\n' || text[j] == '\r')) {
            while (j < text.size() && (text[j] == ' ' || text[j] == '\t' || text[j] == '\r' || text[j] == '\n')) {
              if (text[j] == '\n') ++line;
              ++j;
            }
            if (j < text.size() && static_cast<unsigned char>(text[j]) >= 0x80)
              refuse("a non-ASCII character first after a line-ending backslash in a multi-line string (put an "
                     "ASCII character before it, or end the line without the backslash)",
                     line, path);
            i = j - 1;
          } else if (i + 1 < text.size()) {
            if (text[i + 1] == '\n') ++line;
            ++i;
          }
        }
        break;
      case In::ml_literal:
        if (starts(text, i, "'''")) in = In::code, i += 2, prev = '\'';
        break;
    }
  }
  return toml::parse(text, path);
}

std::string toml_key(std::string_view key) {
  const bool bare = !key.empty() && std::all_of(key.begin(), key.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
  std::string out;
  if (!bare) out += '"';
  out.append(key.data(), key.size());
  if (!bare) out += '"';
  return out;
}

}  // namespace papilio::configfile

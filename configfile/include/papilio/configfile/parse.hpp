#pragma once
// Parsing a TOML file's text: toml::parse behind a screen for what Debian 12's toml++ 3.3.0
// mishandles. A non-ASCII character where its parser checks for whitespace (anywhere outside a
// string or a comment; in a multi-line string right after a backslash, or first after the
// whitespace a line-ending backslash trims; after a quote that follows a number or a word, which
// its lexers read on into) reaches
// TOML_UNREACHABLE in is_non_ascii_horizontal_whitespace, undefined behaviour (found by fuzz/;
// upstream marzer/tomlplusplus#190). TOML 1.0 allows non-ASCII characters only inside strings and
// comments, and a string only where a token starts, so refusing these, with the line, loses no
// valid file.
#include <toml++/toml.h>

#include <string>
#include <string_view>

namespace papilio::configfile {

/// toml::parse(text, path), or toml::parse_error (with the line) for a document the screen refuses.
toml::table parse_toml(std::string_view text, std::string_view path);

/// `key` as a TOML key: bare when it is letters, digits, _ and - only, else quoted (a flock's
/// joint "b01.left_fore_flap" would otherwise read back as two nested tables). Names papilio
/// writes hold no quote or backslash, which it does not escape.
std::string toml_key(std::string_view key);

}  // namespace papilio::configfile

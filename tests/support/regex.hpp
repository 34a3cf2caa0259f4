#pragma once
// <regex> for the tests: include this instead. GCC 12 at -O1 under AddressSanitizer (the asan
// preset) warns -Wmaybe-uninitialized inside <regex> itself, a false positive (GCC PR 105616:
// std::function moved in regex_automaton.h), which -Werror makes an error. The pragma covers the
// library's code only, and only in that build; a warning in a test's own code still fails it.
// Every test takes <regex> through here: a plain #include <regex> seen first would win.
#if defined(__SANITIZE_ADDRESS__) && defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <regex>
#pragma GCC diagnostic pop
#else
#include <regex>
#endif

#pragma once
// Small text helpers shared by the parsers (CLI numbers, CSV fields).
#include <cstdio>
#include <string>
#include <string_view>

namespace cdacn {

// `s` without leading and trailing blanks (space, tab, CR, LF).
inline std::string_view trim(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

// A control character (a byte below 0x20, or DEL): a newline, tab or escape in a name.
inline bool is_control(char c) {
  const auto u = static_cast<unsigned char>(c);
  return u < 0x20 || u == 0x7f;
}

inline bool has_control_character(std::string_view s) {
  for (char c : s)
    if (is_control(c)) return true;
  return false;
}

// `s` with each control character written out (\n, \r, \t, else \xHH), for a message that
// must stay one line and show what the name holds.
inline std::string printable(std::string_view s) {
  std::string out;
  for (char c : s) {
    if (!is_control(c)) {
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else {
      char hex[5];
      std::snprintf(hex, sizeof hex, "\\x%02x", static_cast<unsigned char>(c));
      out += hex;
    }
  }
  return out;
}

}  // namespace cdacn

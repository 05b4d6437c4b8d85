#pragma once
// The text names of an enumerated choice (an actor rule, a routing, an exploration kind, ...),
// declared once beside the enum. Configuration parsing, help text, the recorded config.toml and
// variant names all read the same table, so a choice has exactly one spelling.
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/error.hpp"

namespace cdacn {

template <class E>
class Names {
 public:
  // `what` names the choice in errors ("actor rule"); `table` lists every value once.
  Names(std::string what, std::vector<std::pair<std::string, E>> table)
      : what_(std::move(what)), table_(std::move(table)) {}

  // Error "unknown <what> 'x' (known: a, b, c)" for a name not in the table.
  E parse(std::string_view name) const {
    for (const auto& [n, v] : table_)
      if (n == name) return v;
    throw Error("unknown " + what_ + " '" + std::string(name) + "' (known: " + known(", ") + ")");
  }
  const std::string& name(E value) const {
    for (const auto& [n, v] : table_)
      if (v == value) return n;
    throw Error("a " + what_ + " without a name");  // unreachable for a complete table
  }
  // Every value, in the table's order (e.g. a default "all of them").
  std::vector<E> values() const {
    std::vector<E> out;
    for (const auto& entry : table_) out.push_back(entry.second);
    return out;
  }
  std::vector<std::string> labels() const {
    std::vector<std::string> out;
    for (const auto& entry : table_) out.push_back(entry.first);
    return out;
  }
  std::string known(std::string_view separator) const {
    std::string s;
    for (const auto& entry : table_) s += (s.empty() ? "" : std::string(separator)) + entry.first;
    return s;
  }
  const std::string& what() const { return what_; }

 private:
  std::string what_;
  std::vector<std::pair<std::string, E>> table_;
};

}  // namespace cdacn

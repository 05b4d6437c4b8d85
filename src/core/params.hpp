#pragma once
// A table of named, typed, range-checked settings bound to the fields of a config struct.
// Every configurable value in cdacn (environment constants now, agent hyper-parameters later)
// is declared once in such a table, which gives `--set key=value` parsing, validation with a
// one-line error, documentation (`cdacn envs`) and JSON export from the same declaration.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/names.hpp"

namespace cdacn {

// key=value pairs in the order given on the command line.
using Overrides = std::vector<std::pair<std::string, std::string>>;

// Shortest text that reads back as exactly v ("0.05", not "0.050000000000000003").
std::string format_real(double v);

// Parses "key=value" (as given to --set); throws Error when there is no '=' or no key.
std::pair<std::string, std::string> parse_override(std::string_view text);

class ParamSet {
 public:
  // What a key holds, for readers of typed input (TOML) that must refuse a value of another
  // type: a real (an integer or a float is fine), an integer, a boolean, or one of a list of
  // names (a string).
  enum class Kind { Real, Integer, Boolean, Choice };
  // An enumerated field, read and written through its Names table (the value is checked
  // against `Param::choices` before `set` is called).
  struct Enum {
    std::function<std::string()> get;
    std::function<void(std::string_view)> set;
  };
  using Target = std::variant<double*, std::int64_t*, bool*, std::string*, Enum>;
  struct Param {
    std::string name;
    std::string doc;
    Target target;
    double min = 0, max = 0;           // inclusive bounds for Real and Integer
    std::vector<std::string> choices;  // for Choice
    // The value the key had before it existed (legacy()); none: the key has always existed.
    std::optional<std::string> legacy = std::nullopt;
  };

  explicit ParamSet(std::string owner) : owner_(std::move(owner)) {}

  ParamSet& real(std::string name, double& field, double min, double max, std::string doc);
  ParamSet& integer(std::string name, std::int64_t& field, std::int64_t min, std::int64_t max,
                    std::string doc);
  ParamSet& boolean(std::string name, bool& field, std::string doc);
  ParamSet& choice(std::string name, std::string& field, std::vector<std::string> choices,
                   std::string doc);
  // An enum field; its text values are the names in `names` (which must outlive the set).
  template <class E>
  ParamSet& choice(std::string name, E& field, const Names<E>& names, std::string doc) {
    const Names<E>* n = &names;
    params_.push_back({std::move(name), std::move(doc),
                       Enum{[&field, n] { return n->name(field); },
                            [&field, n](std::string_view v) { field = n->parse(v); }},
                       0, 0, names.labels()});
    return *this;
  }

  // Gives the key declared last its legacy value: the text of the value it had, in effect,
  // before it was added, which a config recorded without the key is read with (so an old run
  // resumes as it ran; train::legacy_values). Given explicitly, not taken from the default, so
  // that changing a default later does not change how older configs read.
  ParamSet& legacy(std::string value);

  // Parses and assigns; throws Error naming the key for an unknown key (listing the known
  // ones), an unparsable value, NaN/inf, or a value out of range.
  void set(std::string_view key, std::string_view value);
  void apply(const Overrides& overrides);

  bool has(std::string_view key) const;
  // The key's kind; Error naming the key (and listing the known ones) for an unknown key.
  Kind kind(std::string_view key) const;
  std::string get(std::string_view key) const;  // value as text
  nlohmann::json to_json() const;               // {"key": value, ...}
  const std::vector<Param>& params() const { return params_; }
  // "name (range, default): doc" lines, for help output.
  std::vector<std::string> describe() const;
  // The allowed values as text: "[0, 1]", "true|false", "S|TD|G|H".
  std::string range(std::string_view key) const;

 private:
  const Param& find(std::string_view key) const;
  std::string owner_;
  std::vector<Param> params_;
};

// "a real number", "an integer", "a boolean (true or false)", "a string" (what TOML calls them).
std::string kind_text(ParamSet::Kind kind);

}  // namespace cdacn

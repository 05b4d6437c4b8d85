#include "core/params.hpp"

#include <charconv>
#include <cmath>

#include "core/error.hpp"

namespace cdacn {

std::pair<std::string, std::string> parse_override(std::string_view text) {
  const auto eq = text.find('=');
  if (eq == std::string_view::npos || eq == 0)
    throw Error("expected key=value, got '" + std::string(text) + "'");
  return {std::string(text.substr(0, eq)), std::string(text.substr(eq + 1))};
}

ParamSet& ParamSet::real(std::string name, double& field, double min, double max, std::string doc) {
  params_.push_back({std::move(name), std::move(doc), &field, min, max, {}});
  return *this;
}

ParamSet& ParamSet::integer(std::string name, std::int64_t& field, std::int64_t min,
                            std::int64_t max, std::string doc) {
  params_.push_back({std::move(name),
                     std::move(doc),
                     &field,
                     static_cast<double>(min),
                     static_cast<double>(max),
                     {}});
  return *this;
}

ParamSet& ParamSet::boolean(std::string name, bool& field, std::string doc) {
  params_.push_back({std::move(name), std::move(doc), &field, 0, 1, {}});
  return *this;
}

ParamSet& ParamSet::choice(std::string name, std::string& field, std::vector<std::string> choices,
                           std::string doc) {
  params_.push_back({std::move(name), std::move(doc), &field, 0, 0, std::move(choices)});
  return *this;
}

ParamSet& ParamSet::legacy(std::string value) {
  if (params_.empty()) throw Error(owner_ + ": legacy value '" + value + "' before any key");
  params_.back().legacy = std::move(value);
  return *this;
}

bool ParamSet::has(std::string_view key) const {
  for (const auto& p : params_)
    if (p.name == key) return true;
  return false;
}

const ParamSet::Param& ParamSet::find(std::string_view key) const {
  for (const auto& p : params_)
    if (p.name == key) return p;
  std::string known;
  for (const auto& p : params_) known += (known.empty() ? "" : ", ") + p.name;
  throw Error("unknown " + owner_ + " setting '" + std::string(key) + "' (known: " + known + ")");
}

ParamSet::Kind ParamSet::kind(std::string_view key) const {
  return std::visit(
      [](const auto& field) {
        using T = std::remove_pointer_t<std::decay_t<decltype(field)>>;
        if constexpr (std::is_same_v<T, double>)
          return Kind::Real;
        else if constexpr (std::is_same_v<T, std::int64_t>)
          return Kind::Integer;
        else if constexpr (std::is_same_v<T, bool>)
          return Kind::Boolean;
        else
          return Kind::Choice;
      },
      find(key).target);
}

std::string kind_text(ParamSet::Kind kind) {
  switch (kind) {
    case ParamSet::Kind::Real: return "a number";
    case ParamSet::Kind::Integer: return "an integer";
    case ParamSet::Kind::Boolean: return "a boolean (true or false)";
    case ParamSet::Kind::Choice: return "a string";
  }
  return "?";
}

std::string format_real(double v) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : std::to_string(v);
}

namespace {

std::string range_text(const ParamSet::Param& p) {
  return std::visit(
      [&](const auto& field) -> std::string {
        using T = std::remove_pointer_t<std::decay_t<decltype(field)>>;
        if constexpr (std::is_same_v<T, double>)
          return "[" + format_real(p.min) + ", " + format_real(p.max) + "]";
        else if constexpr (std::is_same_v<T, std::int64_t>)
          return "[" + std::to_string(static_cast<std::int64_t>(p.min)) + ", " +
                 std::to_string(static_cast<std::int64_t>(p.max)) + "]";
        else if constexpr (std::is_same_v<T, bool>)
          return "true|false";
        else {
          std::string s;
          for (const auto& c : p.choices) s += (s.empty() ? "" : "|") + c;
          return s;
        }
      },
      p.target);
}

}  // namespace

void ParamSet::set(std::string_view key, std::string_view value) {
  const Param& p = find(key);
  const std::string where = owner_ + " setting '" + p.name + "'";
  const std::string val(value);
  std::visit(
      [&](const auto& field) {
        using T = std::remove_pointer_t<std::decay_t<decltype(field)>>;
        if constexpr (std::is_same_v<T, double>) {
          double v = 0;
          const auto [end, ec] = std::from_chars(val.data(), val.data() + val.size(), v);
          const bool whole = !val.empty() && end == val.data() + val.size();
          if (whole && ec == std::errc::result_out_of_range)
            throw Error(where + ": " + val + " is out of the range of a double (outside " +
                        range_text(p) + ")");
          if (!whole || ec != std::errc()) throw Error(where + ": '" + val + "' is not a number");
          if (!std::isfinite(v)) throw Error(where + ": value must be finite, got " + val);
          if (v < p.min || v > p.max)
            throw Error(where + ": " + val + " is outside " + range_text(p));
          *field = v;
        } else if constexpr (std::is_same_v<T, std::int64_t>) {
          std::int64_t v = 0;
          const auto [end, ec] = std::from_chars(val.data(), val.data() + val.size(), v);
          const bool whole = !val.empty() && end == val.data() + val.size();
          if (whole && ec == std::errc::result_out_of_range)
            throw Error(where + ": " + val + " is out of range (outside " + range_text(p) + ")");
          if (!whole || ec != std::errc()) throw Error(where + ": '" + val + "' is not an integer");
          if (v < p.min || v > p.max)
            throw Error(where + ": " + val + " is outside " + range_text(p));
          *field = v;
        } else if constexpr (std::is_same_v<T, bool>) {
          if (val == "true" || val == "1")
            *field = true;
          else if (val == "false" || val == "0")
            *field = false;
          else
            throw Error(where + ": '" + val + "' is not true or false");
        } else {
          for (const auto& c : p.choices)
            if (c == val) {
              if constexpr (std::is_same_v<T, Enum>)
                field.set(val);
              else
                *field = val;
              return;
            }
          throw Error(where + ": '" + val + "' is not one of " + range_text(p));
        }
      },
      p.target);
}

void ParamSet::apply(const Overrides& overrides) {
  for (const auto& [k, v] : overrides) set(k, v);
}

std::string ParamSet::get(std::string_view key) const {
  const Param& p = find(key);
  return std::visit(
      [](const auto& field) -> std::string {
        using T = std::remove_pointer_t<std::decay_t<decltype(field)>>;
        if constexpr (std::is_same_v<T, double>)
          return format_real(*field);
        else if constexpr (std::is_same_v<T, std::int64_t>)
          return std::to_string(*field);
        else if constexpr (std::is_same_v<T, bool>)
          return *field ? "true" : "false";
        else if constexpr (std::is_same_v<T, Enum>)
          return field.get();
        else
          return *field;
      },
      p.target);
}

nlohmann::json ParamSet::to_json() const {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& p : params_)
    std::visit(
        [&](const auto& field) {
          if constexpr (std::is_same_v<std::decay_t<decltype(field)>, Enum>)
            j[p.name] = field.get();
          else
            j[p.name] = *field;
        },
        p.target);
  return j;
}

std::string ParamSet::range(std::string_view key) const { return range_text(find(key)); }

std::vector<std::string> ParamSet::describe() const {
  std::vector<std::string> lines;
  for (const auto& p : params_)
    lines.push_back(p.name + " = " + get(p.name) + "  " + range_text(p) + "  " + p.doc);
  return lines;
}

}  // namespace cdacn

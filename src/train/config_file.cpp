#include "train/config_file.hpp"

#include <algorithm>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include <toml++/toml.h>

#include "core/error.hpp"
#include "env/registry.hpp"

namespace cdacn::train {

namespace {
namespace fs = std::filesystem;

// What a TOML value is, as TOML calls it: "a string", "an integer", "an array", ...
std::string toml_type(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

// A scalar TOML value as the text ParamSet::set parses (floats in their shortest exact form);
// nullopt for an array, a table or a date/time.
std::optional<std::string> toml_scalar_text(const toml::node& node) {
  if (auto s = node.as_string()) return s->get();
  if (auto i = node.as_integer()) return std::to_string(i->get());
  if (auto f = node.as_floating_point()) return format_real(f->get());
  if (auto b = node.as_boolean()) return std::string(b->get() ? "true" : "false");
  return std::nullopt;
}

// Whether a TOML value has the type a key of `kind` takes: an integer for an integer key, an
// integer or a float for a real key, a boolean for a boolean key, a string for the others.
bool type_fits(const toml::node& node, ParamSet::Kind kind) {
  switch (kind) {
    case ParamSet::Kind::Real: return node.is_integer() || node.is_floating_point();
    case ParamSet::Kind::Integer: return node.is_integer();
    case ParamSet::Kind::Boolean: return node.is_boolean();
    case ParamSet::Kind::Choice: return node.is_string();
  }
  return false;
}

// Whether the text of a string value would have been valid without its quotes.
bool would_fit_unquoted(const std::string& text, ParamSet::Kind kind) {
  if (kind == ParamSet::Kind::Boolean) return text == "true" || text == "false";
  const char* end = text.data() + text.size();
  if (kind == ParamSet::Kind::Integer) {
    std::int64_t v = 0;
    const auto r = std::from_chars(text.data(), end, v);
    return !text.empty() && r.ec == std::errc() && r.ptr == end;
  }
  if (kind == ParamSet::Kind::Real) {
    double v = 0;
    const auto r = std::from_chars(text.data(), end, v);
    return !text.empty() && r.ec == std::errc() && r.ptr == end;
  }
  return false;
}

// Throws Error "<where>: ..." unless the value has the key's type; `values` (such as
// "S|TD|G|H") is added to the expected type when given.
void check_type(const toml::node& node, ParamSet::Kind kind, const std::string& where,
                const std::string& values = "") {
  if (type_fits(node, kind)) return;
  const std::optional<std::string> text = toml_scalar_text(node);
  if (!text)
    throw Error(where + ": expected a number, string or boolean, got " + toml_type(node) +
                " (this key takes " + kind_text(kind) + ")");
  std::string shown = *text;
  if (node.is_string())
    shown = "\"" + shown + "\"";
  else if (node.is_floating_point() && shown.find_first_of(".ein") == std::string::npos)
    shown += ".0";  // as it was written: 3000.0, not 3000
  std::string msg = where + ": " + shown + " is " + toml_type(node) + ", not " + kind_text(kind) +
                    (values.empty() ? "" : " (one of " + values + ")");
  if (node.is_string() && would_fit_unquoted(*text, kind)) msg += " (drop the quotes)";
  throw Error(msg);
}

// The kind of each setting of environment `name`, from the types of its resolved config
// (ParamSet::to_json writes reals as floats, integers as integers). Empty if the environment
// cannot give its spec: its settings are then checked as text only, by the environment.
std::map<std::string, ParamSet::Kind> env_setting_kinds(const std::string& name) {
  std::map<std::string, ParamSet::Kind> kinds;
  try {
    const env::EnvSpec spec = env::env_spec(name);  // outlives the loop below
    for (const auto& [key, value] : spec.config.items()) {
      if (value.is_boolean())
        kinds[key] = ParamSet::Kind::Boolean;
      else if (value.is_number_integer())
        kinds[key] = ParamSet::Kind::Integer;
      else if (value.is_number())
        kinds[key] = ParamSet::Kind::Real;
      else if (value.is_string())
        kinds[key] = ParamSet::Kind::Choice;
    }
  } catch (const Error&) {
    kinds.clear();
  }
  return kinds;
}

// Applies every key of a parsed config (`path` names its source in errors). Each value must
// have its key's TOML type. [env] comes last, so its settings are typed by the environment
// that [run] chose.
void apply_toml(TrainConfig& base, const toml::table& root, const std::string& path) {
  for (const auto& [section_key, section] : root) {
    const std::string section_name(section_key.str());
    if (!section.is_table() ||
        (section_name != "run" && section_name != "agent" && section_name != "env"))
      throw Error("config " + path + ": unknown table '" + section_name +
                  "' (known: [run], [agent], [env])");
  }
  for (const char* section_name : {"run", "agent", "env"}) {
    const toml::table* table = root[section_name].as_table();
    if (!table) continue;
    const bool env_table = std::string_view(section_name) == "env";
    const auto env_kinds =
        env_table ? env_setting_kinds(base.run.env) : std::map<std::string, ParamSet::Kind>{};
    for (const auto& [key, value] : *table) {
      const std::string dotted = std::string(section_name) + "." + std::string(key.str());
      const std::string where = "config " + path + " line " +
                                std::to_string(value.source().begin.line) + " (" + dotted + ")";
      try {
        if (env_table) {
          const auto it = env_kinds.find(std::string(key.str()));
          // An unknown env key is left to the environment (TrainConfig::validate names it).
          if (it != env_kinds.end())
            check_type(value, it->second, where);
          else if (!toml_scalar_text(value))
            check_type(value, ParamSet::Kind::Choice, where);
        } else if (dotted == "run.demonstrations") {
          check_type(value, ParamSet::Kind::Choice, where);  // a path
        } else {
          const ParamSet params = base.params();
          const ParamSet::Kind kind = params.kind(dotted);  // Error for an unknown key
          check_type(value, kind, where,
                     kind == ParamSet::Kind::Choice ? params.range(dotted) : std::string());
        }
        base.set(dotted, *toml_scalar_text(value));
      } catch (const Error& e) {
        const std::string msg = e.what();
        throw Error(msg.rfind("config ", 0) == 0 ? msg : where + ": " + msg);
      }
    }
  }
}

template <class Parse>
toml::table parse_or_throw(Parse&& parse, const std::string& path) {
  try {
    return parse();
  } catch (const toml::parse_error& e) {
    const auto& src = e.source();
    std::string what(e.description());
    if (src.begin.line > 0)
      throw Error("config " + path + " line " + std::to_string(src.begin.line) + ": " + what);
    throw Error("config " + path + ": " + what);
  }
}

// The text of a config file, which must be a readable regular file (a directory, a device or
// a FIFO is an error, never read as an empty config).
std::string read_config_file(const std::string& path) {
  const std::string name = "config file '" + path + "'";
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::not_found) throw Error(name + " does not exist");
  if (ec) throw Error("cannot read " + name + ": " + ec.message());
  if (fs::is_directory(st)) throw Error(name + " is a directory, not a TOML file");
  if (!fs::is_regular_file(st)) throw Error(name + " is not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read " + name + ": " + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error("cannot read " + name + ": read error");
  return text.str();
}

toml::table parse_config_file(const std::string& path) {
  const std::string text = read_config_file(path);
  return parse_or_throw([&] { return toml::parse(text, path); }, path);
}

bool recorded(const toml::table& root, const std::string& dotted) {
  const auto dot = dotted.find('.');
  const auto* section = root[dotted.substr(0, dot)].as_table();
  return section && section->contains(dotted.substr(dot + 1));
}

// Sets the legacy value of every key the recorded config lacks, before its own keys apply.
void apply_legacy_values(TrainConfig& base, const toml::table& root) {
  for (const auto& [key, value] : legacy_values())
    if (!recorded(root, key)) base.set(key, value);
}
}  // namespace

void load_toml(TrainConfig& base, const std::string& path) {
  apply_toml(base, parse_config_file(path), path);
}

void load_toml_text(TrainConfig& base, const std::string& text, const std::string& name) {
  apply_toml(base, parse_or_throw([&] { return toml::parse(text, name); }, name), name);
}

namespace {
// A recorded config lists every key to_toml() writes: every [run] and [agent] key but those
// with a legacy value (and run.demonstrations, written only when set), and every setting of
// its environment. Anything less was not written by cdacn, or was cut short.
TrainConfig recorded_config(const toml::table& root, const std::string& name) {
  if (root.empty()) throw Error("config " + name + " is empty (not a recorded run configuration)");
  const auto missing = [&](const std::string& key) {
    return Error("config " + name + ": " + key + " is missing (a recorded run configuration " +
                 "lists every key; this one is incomplete)");
  };
  TrainConfig c;
  const ParamSet keys = c.params();  // outlives the loop below
  for (const auto& p : keys.params())
    if (!recorded(root, p.name) && !p.legacy) throw missing(p.name);
  apply_legacy_values(c, root);
  apply_toml(c, root, name);
  // An environment setting added after the config was recorded reads as its legacy value.
  Overrides legacy;
  try {
    legacy = env::env_info(c.run.env).legacy_settings();
  } catch (const Error&) {
    // An unknown environment: validate() names it.
  }
  for (const auto& [key, kind] : env_setting_kinds(c.run.env)) {
    if (recorded(root, "env." + key)) continue;
    const auto it = std::find_if(legacy.begin(), legacy.end(),
                                 [&key](const auto& kv) { return kv.first == key; });
    if (it == legacy.end()) throw missing("env." + key);
    c.set("env." + key, it->second);
  }
  return c;
}
}  // namespace

TrainConfig load_recorded_config(const std::string& path) {
  return recorded_config(parse_config_file(path), path);
}

TrainConfig load_recorded_config_text(const std::string& text, const std::string& name) {
  return recorded_config(parse_or_throw([&] { return toml::parse(text, name); }, name), name);
}

}  // namespace cdacn::train

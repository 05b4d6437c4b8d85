#include "cli/common.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/text.hpp"

namespace cdacn::cli {

void print_error(std::string_view message) {
  std::string line(message);
  std::replace(line.begin(), line.end(), '\n', ' ');
  std::replace(line.begin(), line.end(), '\r', ' ');
  while (!line.empty() && line.back() == ' ') line.pop_back();
  std::cerr << "cdacn: error: " << line << std::endl;
}

double parse_real(std::string_view token, const std::string& where) {
  const std::string_view t = trim(token);
  if (t.empty()) throw Error(where + ": empty value, expected a number");
  std::string_view digits = t;
  // from_chars rejects a leading '+', which people write; accept it before a digit or '.'.
  if (digits.size() > 1 && digits[0] == '+' && digits[1] != '-' && digits[1] != '+')
    digits.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  if (ec == std::errc::result_out_of_range)
    throw Error(where + ": '" + std::string(t) + "' is out of the range of a double");
  if (ec != std::errc() || end != digits.data() + digits.size())
    throw Error(where + ": '" + std::string(t) + "' is not a number");
  if (!std::isfinite(v))
    throw Error(where + ": '" + std::string(t) + "' is not finite (NaN and inf are not allowed)");
  return v;
}

std::vector<double> parse_reals(std::string_view text, const std::string& where) {
  std::vector<double> values;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string_view token = text.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    values.push_back(parse_real(token, where + " value " + std::to_string(values.size() + 1)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return values;
}

std::int64_t parse_integer(std::string_view text, const std::string& flag, std::int64_t min,
                           std::int64_t max) {
  const std::string_view t = trim(text);
  std::int64_t v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  const std::string range = "[" + std::to_string(min) + ", " + std::to_string(max) + "]";
  if (t.empty() || ec == std::errc::invalid_argument || end != t.data() + t.size())
    throw Error(flag + ": '" + std::string(t) + "' is not an integer");
  if (ec == std::errc::result_out_of_range || v < min || v > max)
    throw Error(flag + ": " + std::string(t) + " is outside " + range);
  return v;
}

std::uint64_t parse_seed(std::string_view text, const std::string& flag) {
  const std::string_view t = trim(text);
  std::uint64_t v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec == std::errc::invalid_argument || end != t.data() + t.size())
    throw Error(flag + ": '" + std::string(t) + "' is not a non-negative integer");
  if (ec == std::errc::result_out_of_range)
    throw Error(flag + ": " + std::string(t) + " does not fit in 64 bits");
  return v;
}

Overrides EnvOptions::overrides() const {
  Overrides out;
  for (const auto& s : set) {
    try {
      out.push_back(parse_override(s));
    } catch (const Error& e) {
      throw Error(std::string("--set: ") + e.what());
    }
  }
  return out;
}

void add_env_options(CLI::App& cmd, EnvOptions& o) {
  cmd.add_option("--env", o.env, "environment name (see 'cdacn envs')")
      ->type_name("NAME")
      ->required();
  cmd.add_option("--set", o.set, "override an environment setting (repeatable; see 'cdacn envs')")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
  cmd.add_option("--seed", o.seed, "seed of reset(seed) (default 0)")->type_name("N");
}

void check_output_file(const std::string& path, bool force) {
  std::error_code ec;
  const auto st = std::filesystem::symlink_status(path, ec);
  if (st.type() == std::filesystem::file_type::not_found) return;
  // --force replaces an earlier output, never a device, a folder or a link's target.
  require_replaceable(path);
  if (!force) throw Error("'" + path + "' already exists (use --force to overwrite it)");
}

void prepare_output_file(const std::string& path, bool force) {
  check_output_file(path, force);
  const auto parent = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  if (ec) throw Error("cannot create folder '" + parent.string() + "': " + ec.message());
}

}  // namespace cdacn::cli

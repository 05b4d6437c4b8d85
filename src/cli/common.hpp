#pragma once
// What the subcommands share: strict number parsing (every bad token is a one-line Error that
// says where it was), the --env/--set/--seed options and the output-file checks (--force).
// Everything works on the registry, so a new environment needs no CLI code.
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/params.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"

namespace cdacn::cli {

// Exit statuses (docs/cli.md): 0 success, 1 the command ran but found a failure (a failed
// env check, an environment demo could not build), 2 bad input or any other error.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;
inline constexpr int kExitError = 2;

// Prints "cdacn: error: <message>" as one line on stderr (newlines in it become spaces).
void print_error(std::string_view message);

// A finite double from one token (surrounding blanks allowed, a leading '+' allowed);
// nullopt-free: throws Error "<where>: ..." for an empty, non-numeric, out-of-range,
// NaN or infinite token.
double parse_real(std::string_view token, const std::string& where);
// Comma-separated finite doubles; `where` names the source ("--state", "file 'a.csv' line 3").
std::vector<double> parse_reals(std::string_view text, const std::string& where);
// A decimal integer in [min, max]; Error naming `flag` otherwise.
std::int64_t parse_integer(std::string_view text, const std::string& flag, std::int64_t min,
                           std::int64_t max);
std::uint64_t parse_seed(std::string_view text, const std::string& flag);

// --env NAME, --set key=value (repeatable), --seed N, as given on the command line.
struct EnvOptions {
  std::string env;
  std::vector<std::string> set;
  std::string seed = "0";

  Overrides overrides() const;  // Error for an entry without '='
  std::uint64_t seed_value() const { return parse_seed(seed, "--seed"); }
  // The registry entry (Error listing the known names if unknown) and a built instance
  // (Error for an unknown --set key or a bad value).
  const env::EnvInfo& info() const { return env::env_info(env); }
  std::unique_ptr<env::Env> make() const { return info().make(overrides()); }
};
// Adds --env (required), --set and --seed.
void add_env_options(CLI::App& cmd, EnvOptions& options);

// Refuses an existing file (Error "'FILE' already exists (use --force to overwrite it)")
// unless force, and anything at `path` that is not a regular file even with force (a device,
// a directory, a symbolic link: "'X' is a character device, not a regular file ..."). Creates
// nothing.
void check_output_file(const std::string& path, bool force);
// check_output_file, then creates the file's missing parent folders.
void prepare_output_file(const std::string& path, bool force);

}  // namespace cdacn::cli

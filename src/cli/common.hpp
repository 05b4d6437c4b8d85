#pragma once
// What the subcommands share: strict number parsing (every bad token is a one-line Error that
// says where it was), the --env/--set/--seed options, policies by name, and the frames a
// video is made of. Everything works on the registry, so a new environment needs no CLI code.
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/params.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"
#include "render/image.hpp"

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

// A policy writes the action for the env's current state.
using Policy = std::function<void(const env::Env&, std::span<double>)>;
inline const std::vector<std::string> kPolicies = {"scripted", "random", "zero"};
// scripted: the env's controller (privileged); random: uniform in [-1, 1]^N from an Rng
// seeded from `seed` (independent of the env's own stream); zero: all zeros.
Policy make_policy(const std::string& name, const env::EnvInfo& info, const env::Env& env,
                   std::uint64_t seed);

// What a video shows: the colour frame, or the agent's 84x84 observation scaled up.
enum class View { Rgb, Gray };
inline constexpr int kGrayScale = 4;  // 84x84 -> 336x336
View parse_view(const std::string& name);
render::RgbImage render_view(const env::Env& env, View view);
int view_width(const env::EnvSpec& spec, View view);
int view_height(const env::EnvSpec& spec, View view);

// The GIF frame delay for one step: the env's "dt" setting in centiseconds (real time),
// at least 2 cs (browsers play shorter delays at 10 cs); 5 cs if the env has no dt.
int frame_delay_cs(const env::EnvSpec& spec);

// Refuses an existing file (Error "'FILE' already exists (use --force to overwrite it)")
// unless force, and anything at `path` that is not a regular file even with force (a device,
// a directory, a symbolic link: "'X' is a character device, not a regular file ..."). Creates
// nothing.
void check_output_file(const std::string& path, bool force);
// check_output_file, then creates the file's missing parent folders.
void prepare_output_file(const std::string& path, bool force);

// Default episode length for videos: the env's time limit, at most 1000 steps.
std::int64_t default_video_steps(const env::EnvSpec& spec);

}  // namespace cdacn::cli

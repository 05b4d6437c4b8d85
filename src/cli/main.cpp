// cdacn command-line tool. Every failure is one line "cdacn: error: <message>" on stderr and
// a non-zero exit status (2 for bad input); nothing escapes as a crash or a stack trace
// (LibTorch's errors lose their backtrace, allocation failures say "out of memory": failure.hpp).
#include <exception>
#include <functional>
#include <iostream>

#include <CLI/CLI.hpp>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "cli/failure.hpp"
#include "core/error.hpp"

int main(int argc, char** argv) {
  using namespace cdacn::cli;
  std::ios::sync_with_stdio(false);  // rollout prints a line per step
  CLI::App app{"cdacn: Consolidated Deep Actor Critic Networks in C++ (see docs/cli.md)", "cdacn"};
  app.require_subcommand(1);
  int status = kExitOk;
  add_envs_command(app, status);
  add_rollout_command(app, status);
  add_render_command(app, status);
  add_demo_command(app, status);
  add_check_command(app, status);
  add_train_command(app, status);
  add_eval_command(app, status);
  add_grid_command(app, status);
  add_report_command(app, status);
  add_video_command(app, status);
  add_record_command(app, status);
  add_play_command(app, status);
  add_bench_command(app, status);
  // CLI11 would report an unknown command as "A subcommand is required"; name it instead.
  if (argc > 1 && argv[1][0] != '-') {
    std::string known;
    bool found = false;
    const CLI::App& const_app = app;
    for (const CLI::App* sub : const_app.get_subcommands(std::function<bool(const CLI::App*)>{})) {
      known += (known.empty() ? "" : ", ") + sub->get_name();
      found = found || sub->get_name() == argv[1];
    }
    if (!found) {
      print_error("unknown command '" + std::string(argv[1]) + "' (known: " + known + ")");
      return kExitError;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help: usage on stdout, exit 0
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    print_error(std::string(e.what()) + " (see 'cdacn --help')");
    return kExitError;
  } catch (const cdacn::Error& e) {
    print_error(e.what());
    return kExitError;
  } catch (const std::exception& e) {  // c10::Error, std::bad_alloc, ...: one short line
    std::cout.flush();
    print_error(failure_message(e));
    return kExitError;
  }
  std::cout.flush();
  if (!std::cout) {
    print_error("cannot write to standard output");
    return kExitError;
  }
  return status;
}

#pragma once
// The subcommands, one file each. Each adds itself to the app; its callback runs the command
// and stores the exit status in `status` (errors in bad input are thrown as cdacn::Error and
// reported by main).
#include <CLI/CLI.hpp>

namespace cdacn::cli {

void add_envs_command(CLI::App& app, int& status);     // envs.cpp
void add_rollout_command(CLI::App& app, int& status);  // rollout.cpp
void add_render_command(CLI::App& app, int& status);   // render.cpp
void add_demo_command(CLI::App& app, int& status);     // demo.cpp
void add_check_command(CLI::App& app, int& status);    // check.cpp
void add_train_command(CLI::App& app, int& status);    // train.cpp
void add_eval_command(CLI::App& app, int& status);     // train.cpp
void add_grid_command(CLI::App& app, int& status);     // grid.cpp
void add_report_command(CLI::App& app, int& status);   // report.cpp
void add_video_command(CLI::App& app, int& status);    // video_command.cpp
void add_record_command(CLI::App& app, int& status);   // record.cpp
void add_play_command(CLI::App& app, int& status);     // play.cpp
void add_bench_command(CLI::App& app, int& status);    // bench.cpp

}  // namespace cdacn::cli

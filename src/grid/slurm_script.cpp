#include "grid/slurm_script.hpp"

#include <fstream>
#include <sstream>

#include "core/error.hpp"
#include "core/text.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"
#include "grid/status.hpp"

namespace cdacn::grid {

std::int64_t run_memory_mb(const train::TrainConfig& config) {
  const std::int64_t frame_bytes =
      config.pixels()
          ? env::kPixelCount
          : 4 * static_cast<std::int64_t>(
                    env::env_spec(config.run.env, config.env_settings).observation.size());
  const std::int64_t replay = config.replay.capacity * frame_bytes;
  return (replay + replay / 4) / (1024 * 1024) + 1024;
}

std::int64_t slurm_time_seconds(const std::string& text) {
  const std::string bad = "--time: '" + text +
                          "' is not a Slurm time limit (MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or "
                          "D-HH:MM:SS, above zero)";
  auto number = [&](const std::string& t) {
    if (t.empty() || t.size() > 6 || t.find_first_not_of("0123456789") != std::string::npos)
      throw Error(bad);
    return std::stoll(t);
  };
  auto fields = [&](const std::string& t) {
    std::vector<std::int64_t> out;
    std::size_t start = 0;
    for (;;) {
      const auto colon = t.find(':', start);
      out.push_back(number(t.substr(start, colon == std::string::npos ? colon : colon - start)));
      if (colon == std::string::npos) break;
      start = colon + 1;
    }
    if (out.size() > 3) throw Error(bad);
    return out;
  };
  std::int64_t seconds = 0;
  const auto dash = text.find('-');
  if (dash != std::string::npos) {
    const auto f = fields(text.substr(dash + 1));  // HH[:MM[:SS]]
    seconds = number(text.substr(0, dash)) * 86400 + f[0] * 3600 + (f.size() > 1 ? f[1] * 60 : 0) +
              (f.size() > 2 ? f[2] : 0);
  } else {
    const auto f = fields(text);
    if (f.size() == 1)
      seconds = f[0] * 60;
    else if (f.size() == 2)
      seconds = f[0] * 60 + f[1];
    else
      seconds = f[0] * 3600 + f[1] * 60 + f[2];
  }
  if (seconds <= 0) throw Error(bad);
  return seconds;
}

std::int64_t signal_lead_seconds(std::int64_t limit_seconds) {
  return limit_seconds >= 240 ? 120 : limit_seconds / 2;
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

void require_slurm_path(const std::string& grid) {
  for (char c : grid) {
    const auto u = static_cast<unsigned char>(c);
    if (c == ' ' || c == '"' || c == '\'' || c == '\\' || u < 0x20 || u == 0x7f)
      throw Error("--backend slurm: the grid directory '" + printable(grid) +
                  "' holds a blank, quote, backslash or control character, which the batch "
                  "script's #SBATCH lines cannot carry; choose a --out without them");
  }
}

namespace {
// What task $SLURM_ARRAY_TASK_ID does with runs[i] (the array's lines before it set the traps'
// flags child, limit and stop, the traps, exe, script, record and runs): trains or resumes it,
// passes the time limit's SIGUSR1 and a SIGTERM on as SIGTERM, and at the limit submits itself
// again (docs/cluster.md).
void write_task(std::ostream& s) {
  s << R"(dir=${runs[$SLURM_ARRAY_TASK_ID]}
[ -f "$dir/model.pt" ] && exit 0
if [ -f "$dir/config.toml" ]; then args=(train --resume "$dir"); )"
       R"SH(else args=(train --config "$dir.toml" --out "$dir"); fi
"$exe" "${args[@]}" >> "$dir.log" 2>&1 &
child=$!
[ $stop = 0 ] || kill -TERM $child 2>/dev/null  # it came before $child was set
while :; do
  wait $child
  rc=$?
  kill -0 $child 2>/dev/null || break
done
[ -f "$dir/model.pt" ] && exit 0
if [ $stop = 0 ] && [ $rc -gt 128 ] && [ $rc != 130 ] && [ $rc != 143 ]; then
  # Killed by a signal nobody here sent (a crash; 130 and 143 are cdacn's own exits after a
  # SIGINT or SIGTERM stop): say so in its log, for grid status.
  sig=$((rc - 128))
)SH"
    << "  echo \"" << kKilledBySignal << R"SH($sig (SIG$(kill -l $sig 2>/dev/null))" >> "$dir.log"
fi
again() {  # the same task in a new job, recorded as the run's job
  next=$(sbatch --parsable --array="$SLURM_ARRAY_TASK_ID" "$script") || exit 1
  next=${next%%;*}_$SLURM_ARRAY_TASK_ID
  printf '%s\t%s\n' "$next" "$dir" >> "$record"
}
if [ $limit = 1 ] && [ -d "$dir/checkpoint" ]; then
  # The time limit is near and the checkpoint is written: the new job resumes from it.
  again
  exit 0
fi
if [ $limit = 1 ] && [ $rc = 143 ]; then
  # Slurm may send the signal up to a minute early (sbatch(1), --signal): it stopped the run
  # before its first checkpoint (as it started, or in the untrained evaluation, which keeps
  # nothing). The new job starts the run again; not forever, when the limit is too short.
  # Counted since the run last failed: a grid submitted again counts afresh.
  early=$(awk -v line=")SH"
    << kEarlySignal << R"SH(" \
    'index($0, "cdacn grid: FAILED") == 1 { n = 0 } index($0, line) == 1 { n++ } END { print n + 0 }' \
    "$dir.log")
  if [ "$early" -lt )SH"
    << kEarlySignalRestarts << R"SH( ]; then
    again
    echo ")SH"
    << kEarlySignal << R"SH( (restart $((early + 1)) of )SH" << kEarlySignalRestarts
    << R"SH(); it starts again in job $next" >> "$dir.log"
    exit 0
  fi
  echo "cdacn grid: FAILED: the time limit's signal came )SH"
    << kEarlySignalRestarts + 1
    << R"SH( times before the run's first checkpoint; give its jobs a longer --time" >> "$dir.log"
  exit 1
fi
exit $rc
)SH";
}
}  // namespace

std::string slurm_batch_script(const std::vector<std::string>& dirs, const std::string& exe,
                               const std::string& script, const std::string& output_dir,
                               int threads, std::int64_t memory_mb, const SlurmOptions& o) {
  if (dirs.empty()) throw Error("slurm: no run to submit");
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# Written by cdacn grid --backend slurm (docs/cluster.md): task i trains runs[i].\n"
    << "#SBATCH --job-name=cdacn-grid\n"
    << "#SBATCH --array=0-" << dirs.size() - 1 << "\n"
    << "#SBATCH --cpus-per-task=" << threads << "\n"
    << "#SBATCH --mem=" << memory_mb << "M\n"
    << "#SBATCH --requeue\n"
    << "#SBATCH --open-mode=append\n"
    << "#SBATCH --signal=B:USR1@" << o.signal_seconds << "\n"
    << "#SBATCH --output=" << output_dir << "/%A_%a.out\n"
    << "#SBATCH --comment=" << script << "\n";
  if (!o.partition.empty()) s << "#SBATCH --partition=" << o.partition << "\n";
  if (!o.time.empty()) s << "#SBATCH --time=" << o.time << "\n";
  if (!o.account.empty()) s << "#SBATCH --account=" << o.account << "\n";
  if (!o.qos.empty()) s << "#SBATCH --qos=" << o.qos << "\n";
  for (const auto& a : o.sbatch_args) s << "#SBATCH " << a << "\n";
  // The traps first, before any other command: a signal in the task's first moments (Slurm
  // may send the limit's USR1 early, sbatch(1)) is recorded, not bash's default end. What is
  // left unguarded is bash's own start-up, before it reads line one.
  s << "set -u\n"
    << "child=\n"
    << "limit=0\n"
    << "stop=0\n"
    << "trap 'limit=1; stop=1; [ -z \"$child\" ] || kill -TERM $child 2>/dev/null' USR1\n"
    << "trap 'stop=1; [ -z \"$child\" ] || kill -TERM $child 2>/dev/null' TERM\n"
    << "exe=" << shell_quote(exe) << "\n"
    << "script=" << shell_quote(script) << "\n"
    << "record=" << shell_quote(output_dir + "/jobs") << "\n"
    << "runs=(\n";
  for (const auto& d : dirs) s << "  " << shell_quote(d) << "\n";
  s << ")\n";
  write_task(s);
  return s.str();
}

std::string job_record_line(const std::string& job_id, const std::string& dir) {
  return job_id + "\t" + dir + "\n";
}

std::map<std::string, std::string> read_job_record(const std::string& path) {
  std::map<std::string, std::string> jobs;
  std::ifstream in(path);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    const auto tab = line.find('\t');
    if (tab == std::string::npos || tab == 0 || tab + 1 == line.size())
      throw Error(path + ":" + std::to_string(n) + ": not 'JOBID<TAB>RUN_DIR'");
    jobs[line.substr(tab + 1)] = line.substr(0, tab);
  }
  return jobs;
}

std::map<std::string, std::string> parse_squeue(const std::string& text) {
  std::map<std::string, std::string> states;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const auto bar = line.find('|');
    if (bar == std::string::npos) continue;
    states[line.substr(0, bar)] = line.substr(bar + 1);
  }
  return states;
}

std::vector<SlurmJob> parse_squeue_jobs(const std::string& text) {
  std::vector<SlurmJob> jobs;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const auto a = line.find('|');
    if (a == std::string::npos) continue;
    const auto b = line.find('|', a + 1);
    SlurmJob j;
    j.id = line.substr(0, a);
    j.state = line.substr(a + 1, b == std::string::npos ? std::string::npos : b - a - 1);
    if (b != std::string::npos) j.comment = line.substr(b + 1);
    jobs.push_back(std::move(j));
  }
  return jobs;
}

std::optional<std::size_t> array_index(const std::string& job_id) {
  const auto u = job_id.rfind('_');
  if (u == std::string::npos || u + 1 >= job_id.size()) return std::nullopt;
  std::size_t v = 0;
  for (std::size_t i = u + 1; i < job_id.size(); ++i) {
    if (job_id[i] < '0' || job_id[i] > '9' || v > 100'000'000) return std::nullopt;
    v = v * 10 + static_cast<std::size_t>(job_id[i] - '0');
  }
  return v;
}

std::string runs_file_of(const std::string& script) { return script + ".runs"; }

}  // namespace cdacn::grid

#include "report/grid.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <string_view>
#include <tuple>

#include "core/error.hpp"
#include "core/text.hpp"
#include "train/metrics_columns.hpp"

namespace cdacn::report {

namespace fs = std::filesystem;

namespace {

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(
        trim(line.substr(start, comma == std::string_view::npos ? comma : comma - start)));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

// std::from_chars over the whole token; nullopt if any character is left over.
template <typename T>
std::optional<T> parse_whole(std::string_view token) {
  T v{};
  std::string_view t = token;
  if (t.size() > 1 && t[0] == '+' && t[1] != '-' && t[1] != '+') t.remove_prefix(1);
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc() || end != t.data() + t.size()) return std::nullopt;
  return v;
}

// Whether the token is a number of T's syntax whose value T cannot hold (1e999, 2^63).
template <typename T>
bool beyond_range(std::string_view token) {
  T v{};
  std::string_view t = token;
  if (t.size() > 1 && t[0] == '+' && t[1] != '-' && t[1] != '+') t.remove_prefix(1);
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  return !t.empty() && ec == std::errc::result_out_of_range && end == t.data() + t.size();
}

bool is_hidden(const fs::path& p) {
  const std::string name = p.filename().string();
  return !name.empty() && name[0] == '.';
}

// seed<K>, K decimal: K; otherwise nullopt.
std::optional<int> seed_number(const std::string& name) {
  if (name.size() <= 4 || name.compare(0, 4, "seed") != 0) return std::nullopt;
  const std::string_view digits = std::string_view(name).substr(4);
  if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return std::nullopt;
  return parse_whole<int>(digits);
}

// Subdirectories of `dir`, sorted by name, without hidden ones and `exclude`.
std::vector<fs::path> subdirectories(const fs::path& dir, const fs::path& exclude) {
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw Error("cannot read directory '" + dir.string() + "': " + ec.message());
  std::vector<fs::path> out;
  for (const auto& entry : it) {
    if (is_hidden(entry.path())) continue;
    std::error_code type_ec;
    if (!entry.is_directory(type_ec)) continue;
    if (!exclude.empty() && fs::equivalent(entry.path(), exclude, type_ec)) continue;
    out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The thesis's order of the rules (section VII.A-D): S, TD, G, H.
int rule_rank(agent::ActorRule rule) {
  switch (rule) {
    case agent::ActorRule::Sample: return 0;
    case agent::ActorRule::TemporalDifference: return 1;
    case agent::ActorRule::Gradient: return 2;
    case agent::ActorRule::Hybrid: return 3;
  }
  return 4;
}

}  // namespace

namespace {

// The positions of the columns the report reads, found by name in metrics.csv's header (both
// layouts of train/metrics_columns.hpp, and any other order, have them).
struct ReportColumns {
  std::vector<std::string> header;
  std::size_t iteration = 0, score = 0, q = 0;
  std::string_view nan_reason;           // the metric's, for a NaN in its column
  std::optional<std::size_t> saturated;  // absent from runs written before it existed
};

ReportColumns report_columns(const std::string& header_line, const std::string& name,
                             const Metric& metric) {
  ReportColumns c;
  for (std::string_view f : split_fields(header_line)) c.header.emplace_back(f);
  const auto column = [&](std::string_view wanted) {
    const auto it = std::find(c.header.begin(), c.header.end(), wanted);
    if (it == c.header.end())
      throw Error(name + " line 1: the header has no column '" + std::string(wanted) + "'");
    return static_cast<std::size_t>(it - c.header.begin());
  };
  namespace col = train::metrics_column;  // names from metrics.csv's column table
  c.iteration = column(col::iteration);
  c.score = column(metric.column);
  c.nan_reason = metric.nan_reason;
  c.q = column(col::avg_q);
  const auto sat_at = std::find(c.header.begin(), c.header.end(), col::saturated_fraction);
  if (sat_at != c.header.end()) c.saturated = static_cast<std::size_t>(sat_at - c.header.begin());
  return c;
}

// One row into `curve`; an Error naming `where` and the column when a field is bad.
void add_metrics_row(const ReportColumns& c, const std::string& row, const std::string& where,
                     Curve& curve) {
  const std::vector<std::string_view> fields = split_fields(row);
  if (fields.size() != c.header.size())
    throw Error(where + ": " + std::to_string(fields.size()) + " fields, the header has " +
                std::to_string(c.header.size()));
  const auto real = [&](std::size_t i) {
    const std::string field = "column '" + c.header[i] + "'";
    const auto v = parse_whole<double>(fields[i]);
    if (!v && beyond_range<double>(fields[i]))
      throw Error(where + " " + field + ": '" + std::string(fields[i]) +
                  "' is out of the range of a double (not a number a double can hold)");
    if (!v) throw Error(where + " " + field + ": '" + std::string(fields[i]) + "' is not a number");
    if (!std::isfinite(*v))
      throw Error(where + " " + field + ": '" + std::string(fields[i]) +
                  "' is not finite (NaN and inf are not allowed)" +
                  (i == c.score && !c.nan_reason.empty() ? "; " + std::string(c.nan_reason)
                                                         : std::string()));
    return *v;
  };
  const std::string_view iter_text = fields[c.iteration];
  const std::string iter_field = " column '" + c.header[c.iteration] + "'";
  const auto iteration = parse_whole<std::int64_t>(iter_text);
  if (!iteration && beyond_range<std::int64_t>(iter_text))
    throw Error(where + iter_field + ": " + std::string(iter_text) +
                " is out of range (more than a 64-bit integer holds)");
  if (!iteration)
    throw Error(where + iter_field + ": '" + std::string(iter_text) + "' is not an integer");
  if (!curve.iteration.empty() && *iteration <= curve.iteration.back())
    throw Error(where + ": iteration " + std::to_string(*iteration) + " does not follow " +
                std::to_string(curve.iteration.back()) + " (iterations must increase)");
  const double score = real(c.score), q = real(c.q);
  if (c.saturated) {
    const double saturated = real(*c.saturated);
    if (saturated < 0 || saturated > 1)
      throw Error(where + " column '" + c.header[*c.saturated] +
                  "': " + std::string(fields[*c.saturated]) + " is not a share (outside [0, 1])");
    curve.saturated_fraction.push_back(saturated);
  }
  curve.iteration.push_back(*iteration);
  curve.score.push_back(score);
  curve.avg_q.push_back(q);
}

}  // namespace

Curve read_metrics(const fs::path& csv, std::vector<std::string>* notes, const Metric& metric) {
  const std::string name = "'" + printable(csv.string()) + "'";
  std::error_code ec;
  if (fs::is_directory(csv, ec)) throw Error(name + " is a directory, not a metrics file");
  if (fs::exists(csv, ec) && !fs::is_regular_file(csv, ec))
    throw Error(name + " is not a regular file");
  std::ifstream in(csv, std::ios::binary);
  if (!in) throw Error("cannot open " + name);
  std::string line;
  std::size_t line_no = 0;
  if (!std::getline(in, line)) throw Error(name + " is empty (expected a header line)");
  ++line_no;
  const ReportColumns columns = report_columns(line, name, metric);
  Curve curve;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const std::string where = name + " line " + std::to_string(line_no);
    try {
      add_metrics_row(columns, line, where, curve);
    } catch (const Error& e) {
      // A last line without its newline is one the trainer may be writing right now (a live
      // grid): leave it out rather than fail; a bad line anywhere else is an error.
      if (!in.eof()) throw;
      if (notes) notes->push_back(std::string(e.what()) + "; ignoring this unterminated last line");
    }
  }
  if (in.bad()) throw Error("cannot read " + name);
  return curve;
}

std::string read_learner(const fs::path& run_dir) {
  const fs::path file = run_dir / "learner.txt";
  std::error_code ec;
  if (!fs::exists(file, ec)) return "";
  std::ifstream in(file, std::ios::binary);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (!in && !in.eof()) throw Error("cannot read '" + printable(file.string()) + "'");
  // The names agent::implementation_names() writes (src/agent/learner.hpp; the report does
  // not link the learners).
  const std::string_view name = trim(text);
  if (name != "fused" && name != "libtorch")
    throw Error("'" + printable(file.string()) + "' holds '" + printable(std::string(name)) +
                "', not a learner's name (fused or libtorch)");
  return std::string(name);
}

Architecture architecture_of(const std::optional<agent::Variant>& variant) {
  if (!variant || variant->algorithm != agent::Algorithm::Thesis) return Architecture::Reference;
  return variant->consolidated ? Architecture::Consolidated : Architecture::Separate;
}

std::string architecture_name(Architecture a) {
  switch (a) {
    case Architecture::Consolidated: return "consolidated";
    case Architecture::Separate: return "separate";
    case Architecture::Reference: return "reference";
  }
  return "?";
}

bool display_before(const VariantRuns& a, const VariantRuns& b) {
  const auto key = [](const VariantRuns& v) {
    const Architecture architecture = architecture_of(v.variant);
    // References are ordered by name alone (after summed), whatever their rule.
    const int rank = architecture == Architecture::Reference ? 0 : rule_rank(v.variant->rule);
    return std::tuple(static_cast<int>(architecture), rank, v.variant && v.variant->summed, v.name);
  };
  return key(a) < key(b);
}

Grid scan_grid(const fs::path& dir, const fs::path& exclude, const Metric& metric) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw Error("grid directory '" + dir.string() + "' does not exist");
  if (!fs::is_directory(dir, ec)) throw Error("grid '" + dir.string() + "' is not a directory");
  Grid grid;
  grid.dir = dir;
  std::size_t seed_dirs = 0;
  // A name with a control character (a newline, say) cannot be shown in a figure, a table or a
  // one-line note, and a newline is where a script's next command would start: such a folder
  // is left out with a note that writes the character out (docs/report.md).
  const auto unshowable = [&](const fs::path& d) {
    if (!has_control_character(d.filename().string())) return false;
    grid.notes.push_back("skipping '" + printable(d.string()) +
                         "': its name has a control character (a newline, say), which no figure "
                         "or table can show");
    return true;
  };
  for (const fs::path& group_dir : subdirectories(dir, exclude)) {
    if (unshowable(group_dir)) continue;
    const std::string group = group_dir.filename().string();
    std::vector<VariantRuns> variants;
    for (const fs::path& variant_dir : subdirectories(group_dir, exclude)) {
      if (unshowable(variant_dir)) continue;
      VariantRuns v;
      v.group = group;
      v.name = variant_dir.filename().string();
      v.variant = agent::Variant::try_parse(v.name);
      for (const fs::path& run_dir : subdirectories(variant_dir, exclude)) {
        const auto number = seed_number(run_dir.filename().string());
        if (!number) {
          grid.notes.push_back("skipping '" + printable(run_dir.string()) +
                               "': not a seed<K> directory");
          continue;
        }
        ++seed_dirs;
        const fs::path csv = run_dir / "metrics.csv";
        if (!fs::exists(csv, ec)) {
          grid.notes.push_back("skipping '" + printable(run_dir.string()) +
                               "': no metrics.csv (not started?)");
          continue;
        }
        SeedRun run{run_dir.filename().string(), *number, run_dir,
                    read_metrics(csv, &grid.notes, metric), read_learner(run_dir)};
        if (run.curve.size() == 0) {
          grid.notes.push_back("skipping '" + printable(run_dir.string()) +
                               "': metrics.csv has no rows yet");
          continue;
        }
        v.runs.push_back(std::move(run));
      }
      if (v.runs.empty()) {
        grid.notes.push_back("skipping '" + printable(variant_dir.string()) +
                             "': no run with rows");
        continue;
      }
      std::sort(v.runs.begin(), v.runs.end(),
                [](const SeedRun& a, const SeedRun& b) { return a.seed_number < b.seed_number; });
      variants.push_back(std::move(v));
    }
    std::sort(variants.begin(), variants.end(), display_before);
    for (auto& v : variants) grid.variants.push_back(std::move(v));
  }
  if (grid.variants.empty())
    throw Error("grid '" + dir.string() + "' has no runs with results (expected " +
                (seed_dirs == 0 ? std::string("<group>/<variant>/seed<K>/metrics.csv")
                                : std::string("rows in some seed<K>/metrics.csv")) +
                ")" +
                (grid.notes.empty() ? std::string()
                                    : "; " + std::to_string(grid.notes.size()) +
                                          " left out, the first: " + grid.notes.front()));
  return grid;
}

Grid merge_grids(std::vector<Grid> grids) {
  if (grids.empty()) throw Error("report: no grid to read");
  if (grids.size() == 1) return std::move(grids.front());
  Grid merged;
  merged.dir = grids.front().dir;
  // (group, variant) -> its place in merged.variants; (group, variant, seed) -> its grid.
  std::map<std::pair<std::string, std::string>, std::size_t> index;
  std::map<std::tuple<std::string, std::string, int>, fs::path> seeds;
  for (Grid& g : grids) {
    for (VariantRuns& v : g.variants) {
      for (const SeedRun& run : v.runs) {
        const auto [it, fresh] = seeds.emplace(std::tuple{v.group, v.name, run.seed_number}, g.dir);
        if (!fresh)
          throw Error("report: " + printable(v.group + "/" + v.name + "/" + run.seed) +
                      " is in both '" + it->second.string() + "' and '" + g.dir.string() +
                      "'; a seed can be reported once");
      }
      const auto [at, fresh] = index.emplace(std::pair{v.group, v.name}, merged.variants.size());
      if (fresh) {
        merged.variants.push_back(std::move(v));
        continue;
      }
      std::vector<SeedRun>& runs = merged.variants[at->second].runs;
      for (SeedRun& run : v.runs) runs.push_back(std::move(run));
      std::sort(runs.begin(), runs.end(),
                [](const SeedRun& x, const SeedRun& y) { return x.seed_number < y.seed_number; });
    }
    for (std::string& n : g.notes) merged.notes.push_back(std::move(n));
  }
  std::stable_sort(merged.variants.begin(), merged.variants.end(),
                   [](const VariantRuns& a, const VariantRuns& b) {
                     return a.group != b.group ? a.group < b.group : display_before(a, b);
                   });
  return merged;
}

}  // namespace cdacn::report

// The report: Student's t quantiles against closed forms and tables, estimates and AUC on
// hand-computed numbers, metrics.csv parsing and every bad-input error, grid scanning on
// synthetic grids in a temp dir (unfinished runs, unequal seeds), the exact markdown table,
// figures drawn by the real gnuplot (valid PNG), refusing to overwrite, and `cdacn report` as a
// process (links only cdacn_core; the binary is CDACN_BINARY).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "agent/variant.hpp"
#include "core/error.hpp"
#include "report/grid.hpp"
#include "report/plot.hpp"
#include "report/report.hpp"
#include "report/stats.hpp"
#include "report/summary.hpp"
#include "report/table.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace cdacn::report;
using cdacn::Error;

namespace {

using cdacn::testing::TempDir;  // removed however the test ends

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// metrics.csv in the trainer's column order, with columns the report ignores around the
// ones it reads (train_return nan, as the trainer writes when no episode ended).
std::string metrics(const std::vector<std::vector<double>>& rows) {
  std::string t =
      "iteration,avg_reward,avg_q,epsilon,episodes,train_return,critic_loss,wall_seconds\n";
  for (const auto& r : rows) {
    char buf[256];
    std::snprintf(buf, sizeof buf, "%.0f,%.17g,%.17g,0.5,3,nan,0.01,1.5\n", r[0], r[1], r[2]);
    t += buf;
  }
  return t;
}

// Runs that give hand-computable tables: group g, C-DACN-S with 2 seeds, DACN-G with 1,
// DDPG with 1 (seed3).
void tiny_grid(const fs::path& grid) {
  write(grid / "g/C-DACN-S/seed0/metrics.csv", metrics({{10, 0.1, 1}, {20, 0.3, 2}}));
  write(grid / "g/C-DACN-S/seed1/metrics.csv", metrics({{10, 0.3, 3}, {20, 0.5, 4}}));
  write(grid / "g/DACN-G/seed0/metrics.csv", metrics({{10, -0.1, 0}, {20, 0.2, 0}, {30, 0.05, 0}}));
  write(grid / "g/DDPG/seed3/metrics.csv", metrics({{10, 1.5, 7}}));
  for (const char* run : {"g/C-DACN-S/seed0", "g/C-DACN-S/seed1", "g/DACN-G/seed0", "g/DDPG/seed3"})
    write(grid / run / "config.toml", "[run]\nseed = 0\n");
}

// Runs f, expects an Error whose message contains every one of `parts`.
template <typename F>
void expect_error(F f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no Error thrown; expected one containing '" << parts.front() << "'";
  } catch (const Error& e) {
    const std::string what = e.what();
    for (const auto& part : parts) EXPECT_NE(what.find(part), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << "one line: " << what;
  }
}

bool has_png_signature(const fs::path& p) {
  const std::string s = slurp(p);
  return s.size() > 8 && s.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

// One seed's curve without the optional saturated_fraction column.
struct Rows {
  std::vector<std::int64_t> iteration;
  std::vector<double> avg_reward, avg_q;
};

VariantRuns variant_of(const std::vector<Rows>& curves) {
  VariantRuns v;
  v.group = "g";
  v.name = "C-DACN-G";
  v.variant = cdacn::agent::Variant::parse(v.name);
  for (std::size_t i = 0; i < curves.size(); ++i) {
    Curve c;
    c.iteration = curves[i].iteration;
    c.score = curves[i].avg_reward;
    c.avg_q = curves[i].avg_q;
    v.runs.push_back({"seed" + std::to_string(i), static_cast<int>(i), {}, std::move(c), ""});
  }
  return v;
}

}  // namespace

// ---- statistics

TEST(StudentT, QuantilesMatchClosedFormsAndTables) {
  // df = 1 (Cauchy): t = tan(pi (p - 1/2)); df = 2: t = (2p - 1) / sqrt(2 p (1 - p)).
  for (double p : {0.6, 0.9, 0.975, 0.995, 0.9999}) {
    EXPECT_NEAR(student_t_quantile(p, 1), std::tan(M_PI * (p - 0.5)),
                1e-9 * std::tan(M_PI * (p - 0.5)));
    EXPECT_NEAR(student_t_quantile(p, 2), (2 * p - 1) / std::sqrt(2 * p * (1 - p)), 1e-9);
  }
  EXPECT_NEAR(student_t_quantile(0.975, 1), 12.706, 5e-4);
  EXPECT_NEAR(student_t_quantile(0.975, 2), 4.303, 5e-4);
  // Tabulated values (e.g. NIST/SEMATECH e-Handbook, table 1.3.6.7.2).
  EXPECT_NEAR(student_t_quantile(0.975, 3), 3.182446, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.975, 4), 2.776445, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.975, 10), 2.228139, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.975, 30), 2.042272, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.95, 5), 2.015048, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.995, 7), 3.499483, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.975, 1e7), 1.959964, 1e-5);  // -> the normal quantile
  // Symmetry, the median, and the CDF inverts the quantile.
  EXPECT_DOUBLE_EQ(student_t_quantile(0.025, 4), -student_t_quantile(0.975, 4));
  EXPECT_EQ(student_t_quantile(0.5, 3), 0.0);
  for (double df : {1.0, 2.5, 9.0, 100.0})
    for (double p : {0.01, 0.3, 0.8, 0.975})
      EXPECT_NEAR(student_t_cdf(student_t_quantile(p, df), df), p, 1e-12) << df << " " << p;
  EXPECT_DOUBLE_EQ(student_t_cdf(0, 5), 0.5);
  // Bad arguments are errors, not NaNs.
  expect_error([] { student_t_quantile(1.0, 3); }, {"probability"});
  expect_error([] { student_t_quantile(0.0, 3); }, {"probability"});
  expect_error([] { student_t_quantile(0.9, 0); }, {"degrees of freedom"});
  expect_error([] { student_t_quantile(NAN, 3); }, {"probability"});
}

TEST(Estimate, MeanSampleSdAndConfidenceIntervalByHand) {
  const std::vector<double> four = {1, 2, 3, 4};
  const Estimate e = estimate(four);
  EXPECT_EQ(e.n, 4);
  EXPECT_DOUBLE_EQ(e.mean, 2.5);
  ASSERT_TRUE(e.sd && e.ci);
  EXPECT_NEAR(*e.sd, std::sqrt(5.0 / 3.0), 1e-12);  // squares 2.25+0.25+0.25+2.25 = 5, / (n-1)
  EXPECT_NEAR(*e.ci, 3.182446 * std::sqrt(5.0 / 3.0) / 2.0, 1e-5);  // t(0.975, 3) sd / sqrt(4)
  EXPECT_NEAR(e.lower(), 2.5 - *e.ci, 1e-15);
  EXPECT_NEAR(e.upper(), 2.5 + *e.ci, 1e-15);

  const std::vector<double> two = {2, 4};  // sd sqrt(2); ci = t(0.975,1) sqrt(2)/sqrt(2)
  EXPECT_NEAR(*estimate(two).ci, std::tan(M_PI * 0.475), 1e-9);

  const std::vector<double> one = {0.7};  // one seed: a mean, no spread, no band
  const Estimate single = estimate(one);
  EXPECT_EQ(single.n, 1);
  EXPECT_DOUBLE_EQ(single.mean, 0.7);
  EXPECT_FALSE(single.sd);
  EXPECT_FALSE(single.ci);
  EXPECT_DOUBLE_EQ(single.lower(), 0.7);
  EXPECT_DOUBLE_EQ(single.upper(), 0.7);

  const std::vector<double> same = {3, 3, 3};
  EXPECT_EQ(*estimate(same).ci, 0.0);
  expect_error([] { estimate(std::vector<double>{}); }, {"no samples"});
  expect_error([] { estimate(std::vector<double>{1, NAN}); }, {"non-finite"});
  expect_error([] { estimate(std::vector<double>{1, INFINITY}); }, {"non-finite"});
}

TEST(AreaUnderCurve, IsTheMeanOverEvaluations) {
  EXPECT_DOUBLE_EQ(area_under_curve(std::vector<double>{1, 2, 6}), 3.0);
  EXPECT_DOUBLE_EQ(area_under_curve(std::vector<double>{-0.5}), -0.5);
  expect_error([] { area_under_curve(std::vector<double>{}); }, {"empty"});
}

// ---- metrics.csv

TEST(ReadMetrics, ReadsColumnsByNameInAnyOrderAndIgnoresTheRest) {
  TempDir dir;
  const fs::path csv = dir.path() / "metrics.csv";
  // Reordered columns, a nan in a column the report does not read, CRLF, blanks and blank lines.
  write(csv,
        "avg_q, train_return ,iteration,avg_reward\r\n"
        "-0.5,nan,2000,-0.04\r\n"
        "\r\n"
        " 1.25 ,inf, 4000 ,+2.5e-2\r\n"
        "\n");
  const Curve c = read_metrics(csv);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.iteration, (std::vector<std::int64_t>{2000, 4000}));
  EXPECT_EQ(c.score, (std::vector<double>{-0.04, 0.025}));
  EXPECT_EQ(c.avg_q, (std::vector<double>{-0.5, 1.25}));

  write(csv, "iteration,avg_reward,avg_q\n");  // an unfinished run: only the header
  EXPECT_EQ(read_metrics(csv).size(), 0u);
}

TEST(ReadMetrics, AnUnterminatedLastLineBeingWrittenIsLeftOutWithANote) {
  TempDir dir;
  const fs::path csv = dir.path() / "metrics.csv";
  std::vector<std::string> notes;
  write(csv, "iteration,avg_reward,avg_q\n2000,0.1,0.2\n4000,0.");  // the trainer mid-write
  const Curve c = read_metrics(csv, &notes);
  EXPECT_EQ(c.iteration, (std::vector<std::int64_t>{2000}));
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("line 3: 2 fields"), std::string::npos) << notes[0];
  EXPECT_NE(notes[0].find("ignoring this unterminated last line"), std::string::npos) << notes[0];
  // A complete last line without its newline is kept.
  write(csv, "iteration,avg_reward,avg_q\n2000,0.1,0.2\n4000,0.3,0.4");
  EXPECT_EQ(read_metrics(csv, &notes).avg_q, (std::vector<double>{0.2, 0.4}));
  EXPECT_EQ(notes.size(), 1u);
  // The same bad line with a newline, or before other lines, is an error.
  write(csv, "iteration,avg_reward,avg_q\n2000,0.1,0.2\n4000,0.\n");
  expect_error([&] { read_metrics(csv, &notes); }, {"line 3", "2 fields"});
  write(csv, "iteration,avg_reward,avg_q\n4000,0.\n6000,0.1,0.2");
  expect_error([&] { read_metrics(csv, &notes); }, {"line 2", "2 fields"});
}

TEST(ReadMetrics, EveryMalformedFileIsAnErrorNamingFileAndLine) {
  TempDir dir;
  const fs::path csv = dir.path() / "metrics.csv";
  const std::string f = csv.string();
  const std::string head = "iteration,avg_reward,avg_q,epsilon\n";
  struct Case {
    std::string text;
    std::vector<std::string> parts;
  };
  const std::vector<Case> cases = {
      {"", {f, "empty"}},
      {"iteration,avg_q\n2000,1\n", {f, "line 1", "no column 'avg_reward'"}},
      {"step,avg_reward,avg_q\n", {f, "line 1", "no column 'iteration'"}},
      {head + "2000,0.1,0.2,1\n4000,0.1,0.2\n", {f, "line 3", "3 fields, the header has 4"}},
      {head + "2000,0.1,0.2,1,9\n", {f, "line 2", "5 fields"}},
      {head + "2000,abc,0.2,1\n", {f, "line 2", "column 'avg_reward'", "'abc' is not a number"}},
      {head + "2000,,0.2,1\n", {f, "line 2", "column 'avg_reward'", "not a number"}},
      {head + "2000,0.1,0.2,1\n4000,nan,0.2,1\n",
       {f, "line 3", "column 'avg_reward'", "not finite"}},
      {head + "2000,0.1,inf,1\n", {f, "line 2", "column 'avg_q'", "not finite"}},
      {head + "2000,0.1,-inf,1\n", {f, "line 2", "column 'avg_q'", "not finite"}},
      {head + "2000,0.1,1e999,1\n", {f, "line 2", "column 'avg_q'", "not a number"}},
      {head + "2000,0.1,1e999,1\n", {"'1e999' is out of the range of a double"}},
      {head + "9223372036854775808,0.1,0.2,1\n",
       {f, "line 2", "column 'iteration': 9223372036854775808 is out of range"}},
      {head + "2000.5,0.1,0.2,1\n", {f, "line 2", "column 'iteration'", "not an integer"}},
      {head + "x,0.1,0.2,1\n", {f, "line 2", "column 'iteration'", "not an integer"}},
      {head + "4000,0.1,0.2,1\n2000,0.1,0.2,1\n",
       {f, "line 3", "iteration 2000 does not follow 4000"}},
      {head + "2000,0.1,0.2,1\n2000,0.1,0.2,1\n", {f, "line 3", "does not follow"}},
  };
  for (const Case& c : cases) {
    write(csv, c.text);
    SCOPED_TRACE(c.text);
    expect_error([&] { read_metrics(csv); }, c.parts);
  }
  expect_error([&] { read_metrics(dir.path() / "missing.csv"); }, {"cannot open", "missing.csv"});
}

// A metrics.csv that is a directory is said to be one (not "empty"); a FIFO is not read.
TEST(ReadMetrics, ADirectoryOrFifoIsNotAMetricsFile) {
  TempDir dir;
  const fs::path csv = dir.path() / "g/C-DACN-G/seed0/metrics.csv";
  fs::create_directories(csv);
  expect_error([&] { read_metrics(csv); },
               {"'" + csv.string() + "' is a directory, not a metrics file"});
  expect_error([&] { scan_grid(dir.path()); }, {csv.string(), "is a directory"});
  if (HasFailure()) return;  // a reader that opens FIFOs would block below
  const fs::path fifo = dir.path() / "fifo.csv";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  expect_error([&] { read_metrics(fifo); }, {fifo.string(), "is not a regular file"});
}

// ---- grid scanning

TEST(VariantNames, ArchitectureAndRuleFromTheThesisName) {
  using cdacn::agent::ActorRule;
  using cdacn::agent::Variant;
  const auto architecture = [](const char* name) {
    return architecture_of(Variant::try_parse(name));
  };
  EXPECT_EQ(architecture("C-DACN-TD"), Architecture::Consolidated);
  EXPECT_EQ(Variant::parse("C-DACN-TD").rule, ActorRule::TemporalDifference);
  EXPECT_EQ(architecture("DACN-G"), Architecture::Separate);
  EXPECT_EQ(Variant::parse("DACN-G").rule, ActorRule::Gradient);
  // The other algorithms, with any architecture and rule, are references.
  for (const char* reference : {"DDPG", "TD3", "C-DDPG", "C-TD3-S", "DDPG-H", "TD3-summed"})
    EXPECT_EQ(architecture(reference), Architecture::Reference) << reference;
  // Names that are no variant's name are read as references too.
  for (const char* other : {"DACN-", "C-DACN", "C-DACN-summed", "C-DACN-X", "A2C"}) {
    EXPECT_FALSE(Variant::try_parse(other).has_value()) << other;
    EXPECT_EQ(architecture(other), Architecture::Reference) << other;
  }
  // One Adam on the summed gradient: the same rule and architecture, marked.
  EXPECT_EQ(architecture("C-DACN-S-summed"), Architecture::Consolidated);
  EXPECT_EQ(Variant::parse("C-DACN-S-summed").rule, ActorRule::Sample);
  EXPECT_TRUE(Variant::parse("C-DACN-S-summed").summed);
  EXPECT_FALSE(Variant::parse("C-DACN-S").summed);
  EXPECT_EQ(architecture("DACN-H-summed"), Architecture::Separate);
}

TEST(ScanGrid, FindsRunsInThesisOrderAndNotesWhatItLeavesOut) {
  TempDir dir;
  const fs::path g = dir.path();
  const std::string rows = metrics({{10, 0, 0}});
  for (const char* v : {"DDPG", "DACN-H", "C-DACN-H", "DACN-S", "C-DACN-G", "C-DACN-S", "C-DACN-TD",
                        "C-DACN-X", "A2C", "C-DACN-G-summed", "DDPG-summed", "TD3", "C-TD3-S"})
    write(g / "b-state" / v / "seed0/metrics.csv", rows);
  write(g / "a-pixels/C-DACN-G/seed10/metrics.csv", rows);
  write(g / "a-pixels/C-DACN-G/seed2/metrics.csv", rows);
  write(g / "a-pixels/C-DACN-G/seed3/metrics.csv", "iteration,avg_reward,avg_q\n");  // no rows
  fs::create_directories(g / "a-pixels/C-DACN-G/seed4");                             // not started
  write(g / "a-pixels/C-DACN-G/logs/x.txt", "");                                     // not a seed
  write(g / "a-pixels/DACN-G/seed0/metrics.csv", "iteration,avg_reward,avg_q\n");    // nothing yet
  write(g / ".hidden/C-DACN-G/seed0/metrics.csv", "garbage");                        // ignored
  write(g / "report/data/x/seed0/metrics.csv", "garbage");                           // excluded
  write(g / "grid.toml", "");                                                        // a file

  const Grid grid = scan_grid(g, g / "report");
  std::vector<std::string> names;
  for (const auto& v : grid.variants) names.push_back(v.group + "/" + v.name);
  EXPECT_EQ(names,
            (std::vector<std::string>{
                "a-pixels/C-DACN-G", "b-state/C-DACN-S", "b-state/C-DACN-TD", "b-state/C-DACN-G",
                "b-state/C-DACN-G-summed", "b-state/C-DACN-H", "b-state/DACN-S", "b-state/DACN-H",
                // references: not summed first, then by name; C-DACN-X (no such rule)
                // and A2C are no variant's name, read as references
                "b-state/A2C", "b-state/C-DACN-X", "b-state/C-TD3-S", "b-state/DDPG", "b-state/TD3",
                "b-state/DDPG-summed"}));
  const VariantRuns& px = grid.variants[0];
  ASSERT_EQ(px.runs.size(), 2u);
  EXPECT_EQ(px.runs[0].seed, "seed2");  // by number, not by name
  EXPECT_EQ(px.runs[1].seed, "seed10");
  EXPECT_EQ(px.runs[1].seed_number, 10);

  std::string notes;
  for (const auto& n : grid.notes) notes += n + "\n";
  EXPECT_NE(notes.find("seed3': metrics.csv has no rows"), std::string::npos) << notes;
  EXPECT_NE(notes.find("seed4': no metrics.csv"), std::string::npos) << notes;
  EXPECT_NE(notes.find("logs': not a seed<K> directory"), std::string::npos) << notes;
  EXPECT_NE(notes.find("DACN-G': no run with rows"), std::string::npos) << notes;
  EXPECT_EQ(notes.find("hidden"), std::string::npos) << notes;
  EXPECT_EQ(notes.find((g / "report").string()), std::string::npos) << notes;
  EXPECT_EQ(grid.notes.size(), 5u) << notes;  // seed0 of DACN-G, seed3, seed4, logs, DACN-G
}

// `cdacn report A B`: the grids read as one, by group then in the thesis's order; a variant's
// seeds from several grids together; the same seed in two grids is an error naming both.
TEST(MergeGrids, VariantsAndSeedsOfSeveralGridsAndRefusesADuplicateSeed) {
  TempDir dir;
  const fs::path a = dir.path() / "a", b = dir.path() / "b";
  const std::string rows = metrics({{10, 0, 0}});
  write(a / "bounce-pixels/C-DACN-G/seed0/metrics.csv", rows);
  write(a / "acrobot-pixels/C-DACN-G/seed0/metrics.csv", rows);
  write(a / "acrobot-pixels/DACN-G/seed0/metrics.csv", rows);
  write(b / "acrobot-pixels/C-DACN-S/seed1/metrics.csv", rows);
  write(b / "acrobot-pixels/C-DACN-G/seed0/metrics.txt", "");  // not a run: a note
  const Grid grid = merge_grids({scan_grid(a), scan_grid(b)});
  std::vector<std::string> names;
  for (const auto& v : grid.variants) names.push_back(v.group + "/" + v.name);
  EXPECT_EQ(names, (std::vector<std::string>{"acrobot-pixels/C-DACN-S", "acrobot-pixels/C-DACN-G",
                                             "acrobot-pixels/DACN-G", "bounce-pixels/C-DACN-G"}));
  EXPECT_EQ(grid.dir, a);
  ASSERT_EQ(grid.notes.size(), 2u);  // b's seed0 without metrics.csv, and its variant
  EXPECT_NE(grid.notes[0].find("no metrics.csv"), std::string::npos) << grid.notes[0];

  // More seeds of a variant from other grids join it, in seed order.
  write(b / "bounce-pixels/C-DACN-G/seed1/metrics.csv", rows);
  write(dir.path() / "c/bounce-pixels/C-DACN-G/seed2/metrics.csv", rows);
  const Grid three = merge_grids({scan_grid(dir.path() / "c"), scan_grid(a), scan_grid(b)});
  ASSERT_EQ(three.variants.size(), 4u);
  const VariantRuns& bounce = three.variants[3];
  EXPECT_EQ(bounce.group + "/" + bounce.name, "bounce-pixels/C-DACN-G");
  ASSERT_EQ(bounce.runs.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(bounce.runs[k].seed_number, k);
  EXPECT_EQ(bounce.runs[1].dir, b / "bounce-pixels/C-DACN-G/seed1");

  write(b / "bounce-pixels/C-DACN-G/seed0/metrics.csv", rows);  // a's seed 0 again
  expect_error(
      [&] {
        merge_grids({scan_grid(a), scan_grid(b)});
      },
      {"bounce-pixels/C-DACN-G/seed0 is in both '" + a.string() + "' and '" + b.string() + "'"});
  expect_error([&] { merge_grids({}); }, {"no grid"});
  EXPECT_EQ(merge_grids({scan_grid(a)}).variants.size(), 3u);
}

TEST(ScanGrid, BadGridsAreErrors) {
  TempDir dir;
  const fs::path g = dir.path();
  expect_error([&] { scan_grid(g / "nope"); }, {"nope", "does not exist"});
  write(g / "file", "x");
  expect_error([&] { scan_grid(g / "file"); }, {"file", "not a directory"});
  fs::create_directories(g / "empty/acrobot-state/C-DACN-G");
  expect_error([&] { scan_grid(g / "empty"); }, {"has no runs", "seed<K>/metrics.csv"});
  write(g / "unstarted/acrobot-state/C-DACN-G/seed0/metrics.csv", "iteration,avg_reward,avg_q\n");
  expect_error([&] { scan_grid(g / "unstarted"); },
               {"has no runs", "rows", "; 2 left out, the first: skipping '",
                "metrics.csv has no rows yet"});
  // A grid whose only group cannot be shown says why it found nothing (one line).
  write(g / "hidden/a\nb/C-DACN-G/seed0/metrics.csv", "iteration,avg_reward,avg_q\n0,1,1\n");
  expect_error(
      [&] { scan_grid(g / "hidden"); },
      {"has no runs", "1 left out, the first: skipping '", "a\\nb': its name has a control"});
  write(g / "bad/acrobot-state/C-DACN-G/seed0/metrics.csv", "iteration,avg_reward,avg_q\n1,2\n");
  expect_error([&] { scan_grid(g / "bad"); }, {"seed0/metrics.csv", "line 2", "2 fields"});
  write(g / "nan/acrobot-state/C-DACN-G/seed1/metrics.csv",
        "iteration,avg_reward,avg_q\n1,2,nan\n");
  expect_error([&] { scan_grid(g / "nan"); },
               {"seed1/metrics.csv", "line 2", "avg_q", "not finite"});
}

// ---- combining seeds

TEST(SummarizeVariant, HandComputedScoresOverSeeds) {
  // Seed 0: rewards 0.1, 0.3, 0.2; seed 1: 0.3, 0.1, 0.4 at iterations 10, 20, 30.
  const VariantRuns v = variant_of(
      {{{10, 20, 30}, {0.1, 0.3, 0.2}, {1, 2, 3}}, {{10, 20, 30}, {0.3, 0.1, 0.4}, {3, 4, 5}}});
  std::vector<std::string> notes;
  const VariantSummary s = summarize_variant(v, notes);
  EXPECT_TRUE(notes.empty());
  EXPECT_EQ(s.seeds_used(), 2);
  EXPECT_EQ(s.iterations, (std::vector<std::int64_t>{10, 20, 30}));
  const double t1 = std::tan(M_PI * 0.475);  // t(0.975, 1); with 2 seeds ci = t1 |a - b| / 2
  EXPECT_NEAR(s.final_score.mean, 0.3, 1e-15);
  EXPECT_NEAR(*s.final_score.ci, t1 * 0.1, 1e-9);
  EXPECT_NEAR(s.best_score.mean, 0.35, 1e-15);  // best 0.3 and 0.4
  EXPECT_NEAR(*s.best_score.ci, t1 * 0.05, 1e-9);
  EXPECT_NEAR(s.auc.mean, (0.2 + 0.8 / 3) / 2, 1e-15);  // AUC 0.6/3 and 0.8/3
  EXPECT_NEAR(*s.auc.ci, t1 * (0.2 / 3) / 2, 1e-9);
  ASSERT_EQ(s.score.size(), 3u);
  EXPECT_NEAR(s.score[1].mean, 0.2, 1e-15);
  EXPECT_NEAR(s.q[2].mean, 4, 1e-15);
  EXPECT_NEAR(s.q[2].upper(), 4 + t1, 1e-9);
}

// The iteration-0 row (the untrained policy) starts the curve but is left out of best and AUC.
TEST(SummarizeVariant, TheUntrainedRowIsInTheCurveButNotInBestOrAuc) {
  const VariantRuns v = variant_of(
      {{{0, 10, 20}, {0.9, 0.1, 0.3}, {7, 1, 2}}, {{0, 10, 20}, {0.7, 0.3, 0.1}, {5, 3, 4}}});
  std::vector<std::string> notes;
  const VariantSummary s = summarize_variant(v, notes);
  EXPECT_EQ(s.iterations, (std::vector<std::int64_t>{0, 10, 20}));
  EXPECT_NEAR(s.score[0].mean, 0.8, 1e-15);         // in the curve
  EXPECT_NEAR(s.best_score.mean, 0.3, 1e-15);       // 0.3 and 0.3, not 0.9 and 0.7
  EXPECT_NEAR(s.auc.mean, (0.2 + 0.2) / 2, 1e-15);  // (0.1 + 0.3) / 2 and (0.3 + 0.1) / 2
  EXPECT_NEAR(s.final_score.mean, 0.2, 1e-15);
  // Only the untrained row: it is all there is.
  const VariantSummary only = summarize_variant(variant_of({{{0}, {0.5}, {1}}}), notes);
  EXPECT_NEAR(only.auc.mean, 0.5, 1e-15);
}

TEST(SummarizeVariant, UnequalSeedsUseTheEvaluationsAllHave) {
  // Seed 1 stopped after 2 evaluations; seed 2 lacks iteration 10 (resumed elsewhere).
  const VariantRuns v = variant_of({{{10, 20, 30, 40}, {1, 2, 3, 4}, {0, 0, 0, 0}},
                                    {{10, 20}, {3, 4}, {0, 0}},
                                    {{20, 30}, {5, 9}, {0, 0}}});
  std::vector<std::string> notes;
  const VariantSummary s = summarize_variant(v, notes);
  EXPECT_EQ(s.iterations, (std::vector<std::int64_t>{20}));
  EXPECT_EQ(s.seeds_used(), 3);
  EXPECT_DOUBLE_EQ(s.final_score.mean, (2 + 4 + 5) / 3.0);
  EXPECT_DOUBLE_EQ(s.auc.mean, (2 + 4 + 5) / 3.0);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("g/C-DACN-G: seeds differ"), std::string::npos) << notes[0];
  EXPECT_NE(notes[0].find("seed0 40, seed1 20, seed2 30"), std::string::npos) << notes[0];
  EXPECT_NE(notes[0].find("1 evaluations up to 20 that all 3 have"), std::string::npos) << notes[0];

  // A shorter seed: the prefix the two share, and the scores over it only.
  const VariantRuns prefix =
      variant_of({{{10, 20, 30}, {1, 2, 9}, {0, 0, 0}}, {{10, 20}, {3, 6}, {0, 0}}});
  const VariantSummary p = summarize_variant(prefix, notes);
  EXPECT_EQ(p.iterations, (std::vector<std::int64_t>{10, 20}));
  EXPECT_DOUBLE_EQ(p.final_score.mean, 4);  // 2 and 6
  EXPECT_DOUBLE_EQ(p.best_score.mean, 4);   // 2 and 6, not 9
  EXPECT_DOUBLE_EQ(p.auc.mean, (1.5 + 4.5) / 2);

  const VariantRuns disjoint = variant_of({{{10}, {1}, {0}}, {{20}, {1}, {0}}});
  expect_error([&] { summarize_variant(disjoint, notes); }, {"g/C-DACN-G", "no evaluation"});
}

// ---- the table

TEST(Table, MarkdownTextForATinyGrid) {
  TempDir dir;
  tiny_grid(dir.path());
  std::vector<std::string> notes;
  const auto summaries = summarize_grid(scan_grid(dir.path()), notes);
  // C-DACN-S: final 0.3 and 0.5 -> 0.4 +- t(0.975,1) 0.1 = 1.2706; AUC 0.2 and 0.4.
  // DACN-G (1 seed): final 0.05, best 0.2, AUC (-0.1 + 0.2 + 0.05) / 3 = 0.05.
  EXPECT_EQ(markdown_table(summaries),
            "| group | variant | seeds | iterations | final avg reward/step | best avg reward/step "
            "| AUC (mean avg reward/step) |\n"
            "|---|---|---:|---:|---:|---:|---:|\n"
            "| g | C-DACN-S | 2 | 20 | 0.4000 ± 1.2706 | 0.4000 ± 1.2706 | 0.3000 ± 1.2706 |\n"
            "| g | DACN-G | 1 | 30 | 0.0500 (no CI) | 0.2000 (no CI) | 0.0500 (no CI) |\n"
            "| g | DDPG | 1 | 10 | 1.5000 (no CI) | 1.5000 (no CI) | 1.5000 (no CI) |\n");
  EXPECT_EQ(format_estimate(Estimate{1, -0.00001, {}, {}}), "0.0000 (no CI)");  // no "-0.0000"
}

TEST(Table, TheShareOfActionsAtTheBoundWhereTheRunsLoggedIt) {
  TempDir dir;
  tiny_grid(dir.path());
  // C-DACN-S's seeds logged saturated_fraction (final 1 and 0.5); the others predate it.
  for (const auto& [seed, last] : {std::pair{"seed0", "1"}, std::pair{"seed1", "0.5"}})
    write(dir.path() / "g/C-DACN-S" / seed / "metrics.csv",
          std::string("iteration,avg_reward,avg_q,saturated_fraction\n10,0.1,1,0.25\n20,0.3,2,") +
              last + "\n");
  std::vector<std::string> notes;
  const auto summaries = summarize_grid(scan_grid(dir.path()), notes);
  ASSERT_TRUE(summaries[0].final_saturated);
  EXPECT_DOUBLE_EQ(summaries[0].final_saturated->mean, 0.75);
  EXPECT_FALSE(summaries[1].final_saturated);
  // 0.75 +- t(0.975, 1) * 0.25 = 3.1766.
  const std::string t = markdown_table(summaries);
  EXPECT_NE(t.find("| AUC (mean avg reward/step) | final share of actions at the bound |\n"
                   "|---|---|---:|---:|---:|---:|---:|---:|\n"),
            std::string::npos)
      << t;
  // Both seeds now have rewards 0.1 and 0.3: AUC 0.2 +- 0.
  EXPECT_NE(t.find("| 0.2000 ± 0.0000 | 0.7500 ± 3.1766 |\n"), std::string::npos) << t;
  EXPECT_NE(t.find("| 0.0500 (no CI) | - |\n"), std::string::npos) << t;  // DACN-G: not logged
  // A value that is not a share is a malformed file.
  write(dir.path() / "g/C-DACN-S/seed0/metrics.csv",
        "iteration,avg_reward,avg_q,saturated_fraction\n10,0.1,1,1.5\n20,0.3,2,1\n");
  expect_error([&] { read_metrics(dir.path() / "g/C-DACN-S/seed0/metrics.csv"); },
               {"line 2", "saturated_fraction", "1.5", "[0, 1]"});
}

TEST(Figures, OnePerGroupAndArchitectureWithReferencesInEach) {
  TempDir dir;
  tiny_grid(dir.path());
  write(dir.path() / "h/TD3/seed0/metrics.csv", metrics({{10, 1, 1}, {20, 2, 2}}));
  std::vector<std::string> notes;
  const auto summaries = summarize_grid(scan_grid(dir.path()), notes);
  const auto figures = plan_figures(summaries);
  ASSERT_EQ(figures.size(), 3u);
  EXPECT_EQ(figures[0].stem, "g-consolidated");
  EXPECT_EQ(figures[1].stem, "g-separate");
  EXPECT_EQ(figures[2].stem, "h-reference");  // a group of only references
  std::vector<std::string> lines;
  for (const auto* s : figures[0].lines) lines.push_back(s->name);
  EXPECT_EQ(lines, (std::vector<std::string>{"C-DACN-S", "DDPG"}));
  lines.clear();
  for (const auto* s : figures[1].lines) lines.push_back(s->name);
  EXPECT_EQ(lines, (std::vector<std::string>{"DACN-G", "DDPG"}));

  const std::string gp = gnuplot_script(figures[0]);
  // The band only where there are 2+ seeds; the reference dashed; the PNG next to the script.
  EXPECT_NE(gp.find("set output 'g-consolidated.png'"), std::string::npos) << gp;
  EXPECT_NE(gp.find("'data/g/C-DACN-S.dat' using 1:3:4 with filledcurves"), std::string::npos)
      << gp;
  EXPECT_EQ(gp.find("'data/g/DDPG.dat' using 1:3:4 with filledcurves"), std::string::npos) << gp;
  EXPECT_NE(gp.find("'data/g/DDPG.dat' using 1:2 with points"), std::string::npos)
      << gp;  // 1 point
  EXPECT_NE(gp.find("dt 2"), std::string::npos) << gp;
  EXPECT_NE(gp.find("title 'C-DACN-S (2 seeds)'"), std::string::npos) << gp;
  EXPECT_NE(gp.find("'data/g/C-DACN-S.dat' using 1:5 with lines"), std::string::npos) << gp;

  // Data: iteration, reward mean lower upper, q mean lower upper.
  const double t1 = std::tan(M_PI * 0.475);
  const std::string dat = data_text(summaries[0]);
  char expected[256];
  std::snprintf(expected, sizeof expected, "10 0.2 %.10g %.10g 2 %.10g %.10g\n", 0.2 - 0.1 * t1,
                0.2 + 0.1 * t1, 2 - t1, 2 + t1);
  EXPECT_NE(dat.find(expected), std::string::npos) << dat << "\nexpected " << expected;
  EXPECT_NE(data_text(summaries[2]).find("\n10 1.5 1.5 1.5 7 7 7\n"), std::string::npos);
}

TEST(Figures, ColoursPerRuleSummedDottedAndReferencesDashedWhateverTheirRule) {
  TempDir dir;
  const std::string rows = metrics({{10, 1, 1}, {20, 2, 2}});
  for (const char* v : {"C-DACN-S", "C-DACN-S-summed", "C-DACN-H", "C-TD3-S", "A2C"})
    write(dir.path() / "g" / v / "seed0/metrics.csv", rows);
  std::vector<std::string> notes;
  const auto summaries = summarize_grid(scan_grid(dir.path()), notes);
  const auto figures = plan_figures(summaries);
  ASSERT_EQ(figures.size(), 1u);
  EXPECT_EQ(figures[0].stem, "g-consolidated");
  const std::string gp = gnuplot_script(figures[0]);
  const auto line = [](const char* variant, const char* style) {
    return std::string("'data/g/") + variant + ".dat' using 1:2 with lines lw " + style +
           " lc rgb '";
  };
  EXPECT_NE(gp.find(line("C-DACN-S", "2") + "#1f77b4'"), std::string::npos) << gp;
  EXPECT_NE(gp.find(line("C-DACN-S-summed", "2 dt 3") + "#1f77b4'"), std::string::npos) << gp;
  EXPECT_NE(gp.find(line("C-DACN-H", "2") + "#9467bd'"), std::string::npos) << gp;
  // References in name order take the reference colours (C-TD3-S is not drawn as rule S).
  EXPECT_NE(gp.find(line("A2C", "2 dt 2") + "#000000'"), std::string::npos) << gp;
  EXPECT_NE(gp.find(line("C-TD3-S", "2 dt 2") + "#ff7f0e'"), std::string::npos) << gp;
}

// ---- the whole report, with the real gnuplot

TEST(MakeReport, WritesPngsScriptsDataAndTableAndRefusesToOverwrite) {
  TempDir dir;
  const fs::path grid = dir.path() / "grid";
  tiny_grid(grid);
  ReportOptions o;
  o.grids = {grid};
  const ReportResult r = make_report(o);
  const fs::path out = grid / "report";
  EXPECT_EQ(r.out, out);
  EXPECT_EQ(r.figures, 3u);  // consolidated, separate, and the aggregate statistics
  for (const char* png : {"g-consolidated.png", "g-separate.png", "aggregate.png"}) {
    EXPECT_TRUE(has_png_signature(out / png)) << png;
    EXPECT_GT(fs::file_size(out / png), 10000u) << png;  // a drawn figure, not an empty canvas
  }
  for (const char* f :
       {"g-consolidated.gp", "g-separate.gp", "data/g/C-DACN-S.dat", "data/g/DACN-G.dat",
        "data/g/DDPG.dat", "aggregate.gp", "data/aggregate.dat"})
    EXPECT_TRUE(fs::is_regular_file(out / f)) << f;
  EXPECT_EQ(slurp(out / "results.md"), r.markdown);
  EXPECT_EQ(r.markdown.rfind("# Results: " + grid.string() + "\n", 0), 0u) << r.markdown;
  EXPECT_NE(r.markdown.find("| g | C-DACN-S | 2 | 20 | 0.4000 ± 1.2706 |"), std::string::npos);
  EXPECT_NE(r.markdown.find("![g: consolidated networks (C-DACN)](g-consolidated.png)"),
            std::string::npos);
  EXPECT_NE(r.markdown.find("## Aggregate statistics"), std::string::npos);
  EXPECT_NE(r.markdown.find("![aggregate statistics over all groups](aggregate.png)"),
            std::string::npos);
  // Its data: the two thesis variants' IQM over all groups, one block (no C-DACN/DACN pair of
  // one rule here, so no P(improvement) block). Finals 0.3, 0.5 (C-DACN-S) and 0.05 (DACN-G)
  // normalised by [0.05, 0.5]: 5/9, 1 and 0; the mean of two is 7/9, resamples 5/9 to 1.
  const std::string agg = slurp(out / "data/aggregate.dat");
  EXPECT_NE(agg.find("\nC-DACN-S 0.777778 0.555556 1.000000 2\n"), std::string::npos) << agg;
  EXPECT_NE(agg.find("\nDACN-G 0.000000 0.000000 0.000000 1\n"), std::string::npos) << agg;
  EXPECT_EQ(agg.find("block 1"), std::string::npos) << agg;
  EXPECT_EQ(r.files.size(), 11u);
  for (const auto& f : fs::recursive_directory_iterator(out))
    EXPECT_NE(f.path().extension(), ".tmp") << f.path();
  EXPECT_TRUE(r.notes.empty()) << r.notes.front();

  // Again: every file exists -> refused, nothing changed.
  const auto before = fs::last_write_time(out / "results.md");
  expect_error([&] { make_report(o); }, {"'" + (out / "results.md").string() +
                                         "' already exists (use --force to overwrite it)"});
  EXPECT_EQ(fs::last_write_time(out / "results.md"), before);
  // Only some of the files exist (the others deleted): still refused.
  fs::remove_all(out / "data");
  fs::remove(out / "g-separate.png");
  fs::remove(out / "results.md");
  expect_error([&] { make_report(o); }, {"g-consolidated.png' already exists"});
  fs::remove(out / "g-consolidated.png");
  fs::remove(out / "g-consolidated.gp");
  fs::remove(out / "g-separate.gp");
  write(out / "data/g/DDPG.dat", "old");
  expect_error([&] { make_report(o); }, {"DDPG.dat' already exists"});
  EXPECT_EQ(slurp(out / "data/g/DDPG.dat"), "old");
  EXPECT_FALSE(fs::exists(out / "results.md"));
  // --force rewrites; the report folder inside the grid is not scanned as a group.
  o.force = true;
  const ReportResult again = make_report(o);
  EXPECT_TRUE(has_png_signature(out / "g-separate.png"));
  EXPECT_TRUE(again.notes.empty()) << again.notes.front();
  EXPECT_EQ(again.markdown, r.markdown);

  // A re-plot by hand from the folder draws the same figure (the data and script suffice).
  fs::remove(out / "g-separate.png");
  const std::string cmd = "cd '" + out.string() + "' && gnuplot g-separate.gp";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_TRUE(has_png_signature(out / "g-separate.png"));
}

TEST(MakeReport, MissingOrFailingGnuplotIsAnErrorAndWritesNothingBrokenUnderItsName) {
  TempDir dir;
  const fs::path grid = dir.path() / "grid";
  tiny_grid(grid);
  ReportOptions o;
  o.grids = {grid};
  o.out = dir.path() / "out";
  o.gnuplot = "cdacn-no-such-gnuplot";
  expect_error([&] { make_report(o); }, {"cdacn-no-such-gnuplot", "not found", "gnuplot-nox"});
  o.gnuplot = (dir.path() / "missing/gnuplot").string();
  expect_error([&] { make_report(o); }, {"not found", "gnuplot-nox"});
  EXPECT_FALSE(fs::exists(o.out)) << "checked before writing anything";

  // A gnuplot that fails: the error carries its message, no PNG or results.md is left.
  const fs::path fake = dir.path() / "fake-gnuplot";
  write(fake, "#!/bin/sh\necho '         ^' >&2\necho 'line 3: no such terminal' >&2\nexit 3\n");
  chmod(fake.c_str(), 0755);
  o.gnuplot = fake.string();
  expect_error([&] { make_report(o); },
               {"gnuplot on", "g-consolidated.gp", "exit 3", "line 3: no such terminal"});
  EXPECT_FALSE(fs::exists(o.out / "g-consolidated.png"));
  EXPECT_FALSE(fs::exists(o.out / "results.md"));

  // One that exits 0 but draws nothing is caught too.
  write(fake, "#!/bin/sh\nexit 0\n");
  o.force = true;
  expect_error([&] { make_report(o); }, {"wrote no", "g-consolidated.png"});
  // What a successful gnuplot says (warnings) becomes a note. It runs in the output folder.
  write(fake, "#!/bin/sh\necho 'warning: skipped' >&2\nprintf x > \"${1%.gp}.png\"\n");
  const ReportResult r = make_report(o);
  ASSERT_EQ(r.notes.size(), 3u);  // one per figure: consolidated, separate, aggregate
  EXPECT_NE(r.notes[0].find("g-consolidated.gp': warning: skipped"), std::string::npos)
      << r.notes[0];
}

// Folder names are data, never script (issue 28 item 1): a newline in a group's name once
// became a gnuplot command. Such names are left out with a note; quotes, backslashes, '|' and
// gnuplot's own words are drawn and tabled as text, and backquotes run nothing.
TEST(MakeReport, NamesAreDataNeverScript) {
  TempDir dir;
  const fs::path grid = dir.path() / "grid";
  const std::string run = metrics({{10, 0.1, 1}, {20, 0.3, 2}});
  write(grid / "acrobot-state\nsystem \"touch PWNED\"\n#" / "C-DACN-S/seed0/metrics.csv", run);
  write(grid / "g/C-DACN-\rG/seed0/metrics.csv", run);
  const std::string words = "set output 'x.png'; system 'touch PWNED2' # q'' \\";
  write(grid / words / "C-DACN-G/seed0/metrics.csv", run);
  write(grid / "g/C-DACN-S/seed0/metrics.csv", run);
  write(grid / "g/ref|x \\/seed0/metrics.csv", run);
  write(grid / "g/ref`touch PWNED3`/seed0/metrics.csv", run);  // a double-quoted string ran it
  ReportOptions o;
  o.grids = {grid};
  o.out = dir.path() / "out";
  const ReportResult r = make_report(o);
  for (const auto& f : fs::recursive_directory_iterator(dir.path())) {
    const std::string name = f.path().filename().string();
    EXPECT_TRUE(name != "PWNED" && name != "PWNED2" && name != "PWNED3") << f.path();
  }
  for (const char* made : {"PWNED", "PWNED2", "PWNED3"}) EXPECT_FALSE(fs::exists(made)) << made;
  ASSERT_EQ(r.notes.size(), 2u) << r.notes[0];
  EXPECT_EQ(r.notes[0], "skipping '" + grid.string() +
                            "/acrobot-state\\nsystem \"touch PWNED\"\\n#': its name has a control "
                            "character (a newline, say), which no figure or table can show");
  EXPECT_NE(r.notes[1].find("/g/C-DACN-\\rG': its name has a control character"), std::string::npos)
      << r.notes[1];
  for (const auto& n : r.notes) EXPECT_EQ(n.find_first_of("\n\r"), std::string::npos) << n;
  // The group of gnuplot words is drawn: its title is one quoted string in the script.
  // words' consolidated; g's consolidated, with ref|x as a reference. No aggregate figure: each
  // group holds one thesis variant (AggregateMarkdown.GroupsOfOneVariantLeftOutOfAllGroups).
  EXPECT_EQ(r.figures, 2u);
  EXPECT_FALSE(fs::exists(o.out / "aggregate.png"));
  const fs::path png = o.out / (words + "-consolidated.png");
  EXPECT_TRUE(has_png_signature(png)) << png;
  const std::string gp = slurp(o.out / (words + "-consolidated.gp"));
  EXPECT_NE(gp.find("title 'set output '.\"'\".'x.png'.\"'\".'; system '.\"'\".'touch PWNED2'."
                    "\"'\".' # q'.\"'\".''.\"'\".' \\: consolidated networks"),
            std::string::npos)
      << gp;
  EXPECT_EQ(gp.rfind("# set output 'x.png'; system 'touch PWNED2' # q'' \\: consolidated", 0), 0u)
      << gp;
  // The table's cells and the figure links stay Markdown text.
  EXPECT_NE(r.markdown.find("| g | ref\\|x \\\\ | 1 | 20 |"), std::string::npos) << r.markdown;
  EXPECT_NE(r.markdown.find("](<set output 'x.png'; system 'touch PWNED2' # q'' "
                            "\\\\-consolidated.png>)"),
            std::string::npos)
      << r.markdown;
}

// A gnuplot that hangs is killed after the time limit, and the error names the figure.
TEST(MakeReport, AHungGnuplotIsKilledAfterTheTimeLimit) {
  TempDir dir;
  const fs::path grid = dir.path() / "grid";
  tiny_grid(grid);
  const fs::path fake = dir.path() / "sleepy-gnuplot";
  write(fake, "#!/bin/sh\nexec sleep 30\n");
  chmod(fake.c_str(), 0755);
  ReportOptions o;
  o.grids = {grid};
  o.out = dir.path() / "out";
  o.gnuplot = fake.string();
  o.gnuplot_timeout = 0.5;
  const auto start = std::chrono::steady_clock::now();
  expect_error([&] { make_report(o); }, {"gnuplot did not finish figure 'g-consolidated'",
                                         "within 0.5 s", "killed", "CDACN_GNUPLOT_TIMEOUT"});
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10));
  EXPECT_FALSE(fs::exists(o.out / "g-consolidated.png"));
  EXPECT_FALSE(fs::exists(o.out / "results.md"));
  o.gnuplot_timeout = 0;
  expect_error([&] { make_report(o); }, {"time limit must be > 0"});
}

// ---- cdacn report, the process

namespace {

using Result = cdacn::testing::Process;

// `extra_env` ("NAME=value") is put before the inherited environment (so it wins).
Result run_cdacn(const std::vector<std::string>& args, const fs::path& scratch,
                 const std::vector<std::string>& extra_env = {}) {
  std::vector<std::string> argv = {CDACN_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  return cdacn::testing::run_process(std::move(argv), scratch, extra_env);
}

}  // namespace

TEST(ReportCli, BadGridExitsTwoGoodGridWritesFilesAndOverwriteIsRefused) {
  TempDir dir;
  const fs::path grid = dir.path() / "grid";
  tiny_grid(grid);
  write(grid / "g/C-DACN-S/seed2/metrics.csv", "iteration,avg_reward,avg_q\n");  // unfinished

  Result r = run_cdacn({"report", (dir.path() / "nope").string()}, dir.path());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, "cdacn: error: grid directory '" + (dir.path() / "nope").string() +
                       "' does not exist\n");

  const fs::path out = dir.path() / "rep";
  r = run_cdacn({"report", grid.string(), "--out", out.string()}, dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, slurp(out / "results.md"));
  EXPECT_NE(r.out.find("| g | C-DACN-S | 2 | 20 |"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("cdacn: note: skipping '" + (grid / "g/C-DACN-S/seed2").string() +
                       "': metrics.csv has no rows yet"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("wrote 3 figure(s) and results.md to " + out.string()), std::string::npos);
  EXPECT_TRUE(has_png_signature(out / "g-consolidated.png"));
  EXPECT_TRUE(has_png_signature(out / "g-separate.png"));

  r = run_cdacn({"report", grid.string(), "--out", out.string()}, dir.path());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err.rfind("cdacn: error: '", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("already exists (use --force to overwrite it)\n"), std::string::npos);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

  r = run_cdacn({"report", grid.string(), "--out", out.string(), "--force"}, dir.path());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, slurp(out / "results.md"));
}

// Two grids, one report: both groups in the aggregate statistics, a variant's seeds from both;
// without --out, an error.
TEST(ReportCli, TwoGridsMakeOneReportWithAnOutputFolder) {
  TempDir dir;
  const fs::path one = dir.path() / "one", two = dir.path() / "two";
  tiny_grid(one);
  write(two / "h/C-DACN-S/seed0/metrics.csv", metrics({{10, 0.5, 1}, {20, 0.7, 2}}));
  write(two / "h/DACN-S/seed0/metrics.csv", metrics({{10, 0.1, 1}, {20, 0.2, 2}}));
  write(two / "g/C-DACN-S/seed5/metrics.csv", metrics({{10, 0.2, 1}, {20, 0.4, 2}}));  // a 3rd seed

  Result r = run_cdacn({"report", one.string(), two.string()}, dir.path());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.err, "cdacn: error: report: with 2 grids, say where the report goes (--out DIR)\n");
  EXPECT_FALSE(fs::exists(one / "report"));

  const fs::path out = dir.path() / "rep";
  r = run_cdacn({"report", one.string(), two.string(), "--out", out.string()}, dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.rfind("# Results: " + one.string() + " + " + two.string() + "\n", 0), 0u)
      << r.out;
  EXPECT_NE(r.out.find("| variant | g | h | all groups (normalised) |"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("| h | C-DACN-S | 1 | 20 |"), std::string::npos) << r.out;
  // g's C-DACN-S: seeds 0 and 1 from one grid, 5 from the other; finals 0.3, 0.5, 0.4.
  EXPECT_NE(r.out.find("| g | C-DACN-S | 3 | 20 | 0.4000 ±"), std::string::npos) << r.out;
  for (const char* png : {"g-consolidated.png", "h-consolidated.png", "h-separate.png"})
    EXPECT_TRUE(has_png_signature(out / png)) << png;

  r = run_cdacn({"report", one.string(), one.string(), "--out", (dir.path() / "x").string()},
                dir.path());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("is in both"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "x"));
}

// --metric, --last, --threshold and --per-seed from the command line, and their bad values:
// each one error line, exit 2, nothing written.
TEST(ReportCli, TheMetricAndTheExtraColumnsFromTheCommandLine) {
  TempDir dir;
  const fs::path grid = dir.path() / "grid";
  const std::string head = "iteration,avg_reward,avg_q,eval_return\n";
  write(grid / "p/C-DACN-G/seed0/metrics.csv",
        head + "0,-1,0,-300\n10,-0.5,0,-150\n20,-0.2,0,-40\n");
  write(grid / "p/C-DACN-G/seed1/metrics.csv",
        head + "0,-1,0,-310\n10,-0.9,0,-250\n20,-0.4,0,-80\n");
  const fs::path out = dir.path() / "rep";
  Result r = run_cdacn({"report", grid.string(), "--out", out.string(), "--metric", "eval_return",
                        "--last", "2", "--threshold", "-200", "--per-seed"},
                       dir.path());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, slurp(out / "results.md"));
  // Final -40 and -80: -60; last 2: -95 and -165: -130; first >= -200 at 10 and 20.
  EXPECT_NE(r.out.find("| p | C-DACN-G | 2 | 20 | -60.0000 ± "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| -130.0000 ± "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| 10 20 (2 of 2) |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| p | C-DACN-G | seed1 | 20 | -80.0000 | -80.0000 | -165.0000 | -165.0000 "
                       "| 20 |"),
            std::string::npos)
      << r.out;
  EXPECT_NE(slurp(out / "p-consolidated.gp").find("set ylabel 'evaluation return'"),
            std::string::npos);
  EXPECT_TRUE(has_png_signature(out / "p-consolidated.png"));

  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"--metric", "return"}, "unknown metric 'return' (choose avg_reward or eval_return)"},
      {{"--last", "0"}, "--last: 0 is outside [1, 1000000]"},
      {{"--last", "two"}, "--last: 'two' is not an integer"},
      {{"--threshold", "nan"}, "--threshold"},
      {{"--threshold", "-1e999"}, "--threshold"},
  };
  for (const auto& [args, message] : bad) {
    std::vector<std::string> argv = {"report", grid.string(), "--out", (dir.path() / "x").string()};
    argv.insert(argv.end(), args.begin(), args.end());
    r = run_cdacn(argv, dir.path());
    EXPECT_EQ(r.status, 2) << args[0];
    EXPECT_EQ(r.err.rfind("cdacn: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir.path() / "x")) << args[0];
  }
  // A run whose evaluations had no whole episode: eval_return is nan, and the report says so.
  write(grid / "p/C-DACN-G/seed1/metrics.csv", head + "0,-1,0,nan\n");
  r = run_cdacn(
      {"report", grid.string(), "--out", (dir.path() / "y").string(), "--metric", "eval_return"},
      dir.path());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("no evaluation episode ended"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "y"));
}

// The gnuplot the report finds first in PATH hangs: `cdacn report` ends with one error line
// naming the figure once CDACN_GNUPLOT_TIMEOUT has passed; a malformed limit is an error
// before anything is written.
TEST(ReportCli, AHungGnuplotOnPathIsKilledAfterCdacnGnuplotTimeout) {
  TempDir dir;
  const fs::path grid = dir.path() / "grid";
  tiny_grid(grid);
  const fs::path bin = dir.path() / "bin";
  write(bin / "gnuplot", "#!/bin/sh\nexec sleep 30\n");
  chmod((bin / "gnuplot").c_str(), 0755);
  const char* path = std::getenv("PATH");
  const std::string env_path = "PATH=" + bin.string() + ":" + (path ? path : "/usr/bin:/bin");
  const fs::path out = dir.path() / "rep";
  const auto start = std::chrono::steady_clock::now();
  Result r = run_cdacn({"report", grid.string(), "--out", out.string()}, dir.path(),
                       {env_path, "CDACN_GNUPLOT_TIMEOUT=1"});
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(20));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(r.err.rfind("cdacn: error: gnuplot did not finish figure 'g-consolidated'", 0), 0u)
      << r.err;
  EXPECT_NE(r.err.find("within 1 s"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out / "results.md"));

  r = run_cdacn({"report", grid.string(), "--out", (dir.path() / "rep2").string()}, dir.path(),
                {env_path, "CDACN_GNUPLOT_TIMEOUT=soon"});
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.err, "cdacn: error: CDACN_GNUPLOT_TIMEOUT: 'soon' is not a number\n");
  EXPECT_FALSE(fs::exists(dir.path() / "rep2"));
}

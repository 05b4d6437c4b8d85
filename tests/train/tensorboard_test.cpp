// The TensorBoard event file (train/tensorboard.hpp): TFRecord framing and the Event encoding
// against bytes worked out by hand, the tags of every metrics column, and EventLog: one event
// per metrics.csv row after a torn file, rows cut back by a resume, a lost event, an edited
// file or none at all, and clear errors for a path it cannot write. (python/tests/
// test_tensorboard.py reads real runs' files back with TensorBoard itself.)
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "test_util.hpp"
#include "train/metrics_columns.hpp"
#include "train/tensorboard.hpp"

namespace cdacn::train {
namespace {

namespace fs = std::filesystem;
namespace tb = tensorboard;
using cdacn::testing::error_of;
using cdacn::testing::read_file;
using cdacn::testing::TempDir;

std::string bytes(std::initializer_list<int> b) {
  std::string s;
  for (const int c : b) s += static_cast<char>(c);
  return s;
}

// ---- Framing ----

// Length 0: eight zero bytes, mask(crc32c(8 zeros)) = 0x07980329, no data, mask(0) = 0xa282ead8.
TEST(TfRecord, FramesAnEmptyRecord) {
  EXPECT_EQ(tb::tfrecord(""),
            bytes({0, 0, 0, 0, 0, 0, 0, 0, 0x29, 0x03, 0x98, 0x07, 0xd8, 0xea, 0x82, 0xa2}));
}

TEST(TfRecord, FramesData) {
  EXPECT_EQ(tb::tfrecord("abc"), bytes({3, 0, 0, 0, 0, 0, 0, 0, 0xb0, 0x99, 0x49, 0x0e, 'a', 'b',
                                        'c', 0x6e, 0x57, 0xf1, 0x21}));
}

TEST(TfRecord, ReadsBackCompleteRecordsAndStopsAtATornOrCorruptOne) {
  const std::string file = tb::tfrecord("first") + tb::tfrecord("") + tb::tfrecord("third one");
  const auto all = tb::read_tfrecords(file);
  ASSERT_EQ(all.data.size(), 3u);
  EXPECT_EQ(all.data[0], "first");
  EXPECT_EQ(all.data[1], "");
  EXPECT_EQ(all.data[2], "third one");
  EXPECT_EQ(all.ends, (std::vector<std::size_t>{21, 37, 62}));
  // Cut anywhere: only the records wholly before the cut.
  for (std::size_t cut = 0; cut <= file.size(); ++cut) {
    const auto r = tb::read_tfrecords(std::string_view(file).substr(0, cut));
    const std::size_t whole = cut < 21 ? 0 : cut < 37 ? 1 : cut < 62 ? 2 : 3;
    EXPECT_EQ(r.data.size(), whole) << cut;
  }
  // A flipped byte in the second record's length, its CRC or its data's CRC, or in the third's
  // data or data CRC.
  for (const std::size_t at : {21u, 29u, 34u, 50u, 59u}) {
    std::string bad = file;
    bad[at] ^= 0x01;
    EXPECT_EQ(tb::read_tfrecords(bad).data.size(), at < 37 ? 1u : 2u) << at;
  }
  EXPECT_TRUE(tb::read_tfrecords("not an event file at all").data.empty());
}

// ---- Event encoding ----

// Value { tag "a" (0a 01 61), simple_value 1.0f (15, 00 00 80 3f) } in Summary { value (0a 08) }
// in Event { wall_time 1.5 (09, 1.5 as a little-endian double), step 3 (10 03), summary (2a 0a) }.
TEST(EventEncoding, OneValueByHand) {
  const std::vector<tb::Scalar> one{{"a", 1.0f}};
  const std::string expected =
      bytes({0x09, 0,    0,    0,    0,    0,   0,    0xf8, 0x3f, 0x10, 0x03, 0x2a,
             0x0a, 0x0a, 0x08, 0x0a, 0x01, 'a', 0x15, 0,    0,    0x80, 0x3f});
  EXPECT_EQ(tb::encode_event(1.5, 3, one), expected);
  EXPECT_EQ(tb::event_wall_time(expected), 1.5);
  EXPECT_FALSE(tb::event_wall_time("\x0a\x01"
                                   "a")
                   .has_value());
}

// Step 300 is the varint ac 02; two values follow one another in the summary; no values is an
// empty summary.
TEST(EventEncoding, VarintStepAndTwoValues) {
  const std::vector<tb::Scalar> two{{"e/x", 0.5f}, {"t", -2.0f}};
  const std::string expected =
      bytes({0x09, 0, 0, 0, 0, 0, 0, 0, 0, 0x10, 0xac, 0x02}) +
      bytes({0x2a, 0x16, 0x0a, 0x0a, 0x0a, 0x03, 'e', '/',  'x', 0x15, 0, 0,
             0,    0x3f, 0x0a, 0x08, 0x0a, 0x01, 't', 0x15, 0,   0,    0, 0xc0});
  EXPECT_EQ(tb::encode_event(0.0, 300, two), expected);
  EXPECT_EQ(tb::encode_event(0.0, 0, {}),
            bytes({0x09, 0, 0, 0, 0, 0, 0, 0, 0, 0x10, 0x00, 0x2a, 0x00}));
}

// The file's first event: wall_time 2.0 (09, then 40 00 .. 00 backwards: a little-endian
// double), file_version (1a 0d "brain.Event:2"), nothing else: file_version and summary are
// in one oneof, so the version is an event of its own.
TEST(EventEncoding, FileVersionEvent) {
  const std::string expected =
      bytes({0x09, 0, 0, 0, 0, 0, 0, 0, 0x40, 0x1a, 0x0d}) + "brain.Event:2";
  EXPECT_EQ(tb::encode_file_version_event(2.0), expected);
  EXPECT_EQ(tb::event_wall_time(expected), 2.0);
}

// ---- Tags and rows ----

TEST(EventTags, EveryMetricsColumnHasAGroupedTagOfItsOwn) {
  std::set<std::string> tags;
  for (const MetricsColumn& c : metrics_columns()) {
    const std::string tag = tb::tag_of(c.name);
    EXPECT_TRUE(tag == "eval/" + std::string(c.name) || tag == "train/" + std::string(c.name))
        << tag;
    tags.insert(tag);
  }
  EXPECT_EQ(tags.size(), metrics_columns().size());
  EXPECT_EQ(tb::tag_of("avg_reward"), "eval/avg_reward");
  EXPECT_EQ(tb::tag_of("avg_q"), "eval/avg_q");
  EXPECT_EQ(tb::tag_of("eval_return"), "eval/eval_return");
  EXPECT_EQ(tb::tag_of("saturated_fraction"), "eval/saturated_fraction");
  EXPECT_EQ(tb::tag_of("critic_loss"), "train/critic_loss");
  EXPECT_EQ(tb::tag_of("epsilon"), "train/epsilon");
  EXPECT_EQ(tb::tag_of("a_new_column"), "train/a_new_column");
}

std::vector<std::string> names(MetricsLayout layout) {
  std::vector<std::string> out;
  std::string header = metrics_header(layout) + ",";
  for (std::size_t at = 0, comma; (comma = header.find(',', at)) != std::string::npos;
       at = comma + 1)
    out.push_back(header.substr(at, comma - at));
  return out;
}

TEST(EventRows, EveryColumnButTheStepAsFloat32PlusTheSpeed) {
  const auto header = names(MetricsLayout::Current);
  const std::string before = "1000,10", now = "3000,14";
  const auto e = tb::row_event(header,
                               "3000,-0.5,0.3333333333,nan,0.1,7,-12.75,2e-07,3,0.125,42,"
                               "0.25,1,0.75",
                               &before, &now);
  EXPECT_EQ(e.step, 3000);
  ASSERT_EQ(e.values.size(), header.size() - 1 + 2);
  for (std::size_t i = 1; i < header.size(); ++i)
    EXPECT_EQ(e.values[i - 1].tag, tb::tag_of(header[i]));
  EXPECT_EQ(e.values[0].value, -0.5f);
  EXPECT_EQ(e.values[1].value, static_cast<float>(0.3333333333));
  EXPECT_TRUE(std::isnan(e.values[2].value));
  EXPECT_EQ(e.values[6].value, static_cast<float>(2e-07));
  EXPECT_EQ(e.values[9].value, 42.0f);
  EXPECT_EQ(e.values[12].tag, "train/better_sample_fraction");
  EXPECT_EQ(e.values[12].value, 0.75f);
  EXPECT_EQ(e.values[13].tag, kWallSecondsTag);
  EXPECT_EQ(e.values[13].value, 14.0f);
  EXPECT_EQ(e.values[14].tag, kSpeedTag);
  EXPECT_EQ(e.values[14].value, 500.0f);  // 2000 iterations in 4 s
  // The first row has no speed; a timing row of another iteration is not this row's.
  const std::string zero = "0,0.5", other = "2000,9";
  EXPECT_EQ(tb::row_event(header, "0,0,0,0,1,0,nan,0,0,0,0,0,0,nan", nullptr, &zero).values.size(),
            header.size());
  EXPECT_EQ(
      tb::row_event(header, "3000,0,0,0,1,0,nan,0,0,0,0,0,0,0", &before, &other).values.size(),
      header.size() - 1);
  EXPECT_NE(error_of([&] {
              tb::row_event(header, "3000,0,0", nullptr, nullptr);
            }).find("has 3 cells, its header 14"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              tb::row_event(header, "3000,x,0,0,1,0,nan,0,0,0,0,0,0,0", nullptr, nullptr);
            }).find("not a number in avg_reward"),
            std::string::npos);
}

// ---- EventLog and resume ----

// A hand-rolled reader of what EventLog wrote (independent of the encoders): each event's step,
// whether it has file_version, and its tags in order.
struct Decoded {
  std::int64_t step = -1;
  bool file_version = false;
  std::vector<std::string> tags;
};

std::uint64_t varint(std::string_view s, std::size_t& at) {
  std::uint64_t v = 0;
  for (int shift = 0;; shift += 7) {
    const auto b = static_cast<unsigned char>(s.at(at++));
    v |= static_cast<std::uint64_t>(b & 0x7f) << shift;
    if (!(b & 0x80)) return v;
  }
}

Decoded decode(std::string_view event) {
  Decoded d;
  for (std::size_t at = 0; at < event.size();) {
    const auto key = varint(event, at);
    if ((key & 7) == 1) at += 8;  // wall_time
    if (key == (2 << 3)) d.step = static_cast<std::int64_t>(varint(event, at));
    if ((key & 7) != 2) continue;
    const auto n = varint(event, at);
    const std::string_view field = event.substr(at, n);
    at += n;
    if (key >> 3 == 3) d.file_version = field == kEventFileVersion;
    for (std::size_t v = 0; key >> 3 == 5 && v < field.size();) {  // Summary: its Values
      varint(field, v);
      const auto len = varint(field, v);
      std::size_t t = v;
      varint(field, t);
      d.tags.emplace_back(field.substr(t + 1, field[t]));
      v += len;
    }
  }
  return d;
}

std::vector<Decoded> events_in(const fs::path& run) {
  const std::string file = read_file(run / kEventFileName);
  const auto r = tb::read_tfrecords(file);
  EXPECT_EQ(r.ends.empty() ? 0 : r.ends.back(), file.size()) << "a torn tail is left";
  std::vector<Decoded> out;
  for (const auto d : r.data) out.push_back(decode(d));
  return out;
}

MetricsRow row_at(std::int64_t iteration) {
  MetricsRow r;
  r.iteration = iteration;
  r.eval.avg_reward = -0.001 * static_cast<double>(iteration);
  r.eval.avg_q = 1.0 / 3.0 + static_cast<double>(iteration);
  r.eval.avg_return = std::numeric_limits<double>::quiet_NaN();
  r.epsilon = 1.0 / (1.0 + static_cast<double>(iteration));
  r.critic_loss = 0.1 * static_cast<double>(iteration);
  r.updates = iteration;
  r.wall_seconds = 0.002 * static_cast<double>(iteration) + 0.25;
  return r;
}

// A run directory with the logs RunLog writes for rows 0, 100, ..., 100 (n - 1), and the
// events of the first `events` of them.
void write_run(const fs::path& run, int n, int events) {
  std::ofstream metrics(run / "metrics.csv"), timing(run / "timing.csv");
  metrics << metrics_header(MetricsLayout::Current) << '\n';
  timing << "iteration,wall_seconds\n";
  EventLog log(run, false);
  for (int k = 0; k < n; ++k) {
    const MetricsRow r = row_at(100 * k);
    metrics << metrics_row_text(r, MetricsLayout::Current);
    timing << r.iteration << ',' << format_log_number(r.wall_seconds) << '\n';
    if (k < events) log.add(r);
  }
}

// The file_version event, then exactly one event per row, at the row's iteration.
void expect_one_event_per_row(const fs::path& run, int n) {
  const auto events = events_in(run);
  ASSERT_EQ(events.size(), static_cast<std::size_t>(n) + 1);
  EXPECT_TRUE(events[0].file_version);
  EXPECT_TRUE(events[0].tags.empty());
  for (int k = 0; k < n; ++k) {
    const Decoded& e = events[k + 1];
    EXPECT_EQ(e.step, 100 * k);
    EXPECT_FALSE(e.file_version) << k;
    ASSERT_FALSE(e.tags.empty());
    EXPECT_EQ(e.tags.front(), "eval/avg_reward");
    EXPECT_EQ(e.tags.size(), metrics_columns().size() - 1 + (k == 0 ? 1 : 2)) << k;
  }
}

TEST(EventLog, WritesOneEventPerRowWithEveryTag) {
  const TempDir dir("cdacn-tb");
  write_run(dir.path(), 4, 4);
  expect_one_event_per_row(dir.path(), 4);
  const auto tags = events_in(dir.path())[2].tags;  // row 1's
  for (const MetricsColumn& c : metrics_columns()) {
    if (c.name == metrics_column::iteration) continue;
    EXPECT_NE(std::find(tags.begin(), tags.end(), tb::tag_of(c.name)), tags.end()) << c.name;
  }
  EXPECT_EQ(tags[tags.size() - 2], kWallSecondsTag);
  EXPECT_EQ(tags.back(), kSpeedTag);
}

// Resuming with nothing to repair keeps the file byte for byte (the live events equal the ones
// metrics.csv implies, wall times included) and appends after it.
TEST(EventLog, ResumeKeepsAGoodFileAndAppends) {
  const TempDir dir("cdacn-tb");
  write_run(dir.path(), 3, 3);
  const std::string before = read_file(dir.path() / kEventFileName);
  {
    EventLog log(dir.path(), true);
    EXPECT_EQ(read_file(dir.path() / kEventFileName), before);
    std::ofstream(dir.path() / "metrics.csv", std::ios::app)
        << metrics_row_text(row_at(300), MetricsLayout::Current);
    std::ofstream(dir.path() / "timing.csv", std::ios::app) << "300,0.85\n";
    log.add(row_at(300));
  }
  EXPECT_EQ(read_file(dir.path() / kEventFileName).substr(0, before.size()), before);
  expect_one_event_per_row(dir.path(), 4);
  // And the appended event is the one a repair would have written from the CSVs.
  const std::string grown = read_file(dir.path() / kEventFileName);
  EventLog again(dir.path(), true);
  EXPECT_EQ(read_file(dir.path() / kEventFileName), grown);
}

// Killed mid-write: the last record is torn at every byte, or the file in its first records;
// the resume ends with one event per row, keeping the complete records as they were.
TEST(EventLog, TornRecordsAreRepaired) {
  const TempDir dir("cdacn-tb");
  write_run(dir.path(), 3, 3);
  const fs::path file = dir.path() / kEventFileName;
  const std::string whole = read_file(file);
  const auto records = tb::read_tfrecords(whole);  // the version event and rows 0, 1, 2
  ASSERT_EQ(records.data.size(), 4u);
  for (std::size_t cut = records.ends[2]; cut < whole.size(); cut += 7) {
    fs::resize_file(file, cut);
    { EventLog log(dir.path(), true); }
    expect_one_event_per_row(dir.path(), 3);
    EXPECT_EQ(read_file(file).substr(0, records.ends[2]), whole.substr(0, records.ends[2]));
  }
  for (const std::size_t cut : {std::size_t{0}, records.ends[0] - 1, records.ends[0]}) {
    fs::resize_file(file, cut);
    { EventLog log(dir.path(), true); }
    expect_one_event_per_row(dir.path(), 3);
  }
}

// Rows written after the checkpoint were cut from metrics.csv: their events go too. An event
// lost between its row and its own write, or no event file at all (a run from before them),
// is written from the CSVs.
TEST(EventLog, ExtraEventsGoAndMissingOnesAreRebuilt) {
  const TempDir dir("cdacn-tb");
  write_run(dir.path(), 5, 5);
  const std::string five = read_file(dir.path() / kEventFileName);
  write_run(dir.path(), 3, 0);  // metrics.csv cut back to 3 rows (and a new event file)
  std::ofstream(dir.path() / kEventFileName, std::ios::binary) << five;
  { EventLog log(dir.path(), true); }
  expect_one_event_per_row(dir.path(), 3);
  EXPECT_EQ(read_file(dir.path() / kEventFileName),
            five.substr(0, tb::read_tfrecords(five).ends[3]));  // the version event, 3 rows

  write_run(dir.path(), 4, 2);  // the last two events never written
  { EventLog log(dir.path(), true); }
  expect_one_event_per_row(dir.path(), 4);
  fs::remove(dir.path() / kEventFileName);
  { EventLog log(dir.path(), true); }
  expect_one_event_per_row(dir.path(), 4);
}

// An event that differs from its metrics row (an edited file, garbage, no version event) is
// rewritten from metrics.csv, and so is everything after it.
TEST(EventLog, EventsThatDisagreeWithMetricsAreRebuilt) {
  const TempDir dir("cdacn-tb");
  write_run(dir.path(), 4, 4);
  const fs::path file = dir.path() / kEventFileName;
  const std::string good = read_file(file);
  const auto records = tb::read_tfrecords(good);
  ASSERT_EQ(records.data.size(), 5u);
  std::ofstream(file, std::ios::binary) << tb::tfrecord("x") + good;  // another first record
  { EventLog log(dir.path(), true); }
  expect_one_event_per_row(dir.path(), 4);
  std::ofstream(file, std::ios::binary) << good.substr(records.ends[0]);  // no version event
  { EventLog log(dir.path(), true); }
  expect_one_event_per_row(dir.path(), 4);
  // Row 1's event with another avg_reward, framed again so that its checksums hold.
  std::string event = std::string(records.data[2]);
  event[event.find("eval/avg_reward") + 15 + 1] ^= 0x40;  // a byte of its float
  std::ofstream(file, std::ios::binary)
      << good.substr(0, records.ends[1]) + tb::tfrecord(event) + good.substr(records.ends[2]);
  ASSERT_EQ(tb::read_tfrecords(read_file(file)).data.size(), 5u);
  { EventLog log(dir.path(), true); }
  expect_one_event_per_row(dir.path(), 4);
  const std::string repaired = read_file(file);
  EXPECT_EQ(repaired.substr(0, records.ends[1]), good.substr(0, records.ends[1]));
  EXPECT_EQ(tb::read_tfrecords(repaired).data[2].find(event), std::string::npos);
}

// An older run's 11-column metrics.csv gets its own columns' tags.
TEST(EventLog, OlderLayoutKeepsItsColumns) {
  const TempDir dir("cdacn-tb");
  std::ofstream(dir.path() / "metrics.csv")
      << metrics_header(MetricsLayout::WithoutActions) << '\n'
      << metrics_row_text(row_at(0), MetricsLayout::WithoutActions);
  std::ofstream(dir.path() / "timing.csv") << "iteration,wall_seconds\n0,0.25\n";
  EventLog log(dir.path(), true);
  log.add(row_at(100));
  const auto events = events_in(dir.path());
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[2].tags.size(), 10u + 2u);
  EXPECT_EQ(std::count(events[2].tags.begin(), events[2].tags.end(), "eval/mean_abs_action"), 0);
}

// ---- Errors ----

TEST(EventLog, AFileItCannotWriteIsAClearError) {
  const TempDir dir("cdacn-tb");
  const fs::path missing = dir.path() / "no-such-dir";
  EXPECT_EQ(
      error_of([&] { EventLog log(missing, false); }),
      "cannot write '" + (missing / kEventFileName).string() + "': No such file or directory");
  fs::create_directory(dir.path() / kEventFileName);  // a directory where the file goes
  EXPECT_EQ(error_of([&] { EventLog log(dir.path(), false); }),
            "cannot write '" + (dir.path() / kEventFileName).string() + "': Is a directory");
  fs::create_directory(dir.path() / "run");
  write_run(dir.path() / "run", 2, 0);
  fs::remove(dir.path() / "run" / kEventFileName);
  fs::create_directory(dir.path() / "run" / kEventFileName);
  EXPECT_EQ(error_of([&] { EventLog log(dir.path() / "run", true); }),
            "event file '" + (dir.path() / "run" / kEventFileName).string() +
                "' is not a regular file (a directory)");
}

// A full disk: the write fails, and says so (here /dev/full behind the file's name).
TEST(EventLog, AFailedWriteIsAClearError) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  const TempDir dir("cdacn-tb");
  fs::create_symlink("/dev/full", dir.path() / kEventFileName);
  EXPECT_EQ(
      error_of([&] { EventLog log(dir.path(), false); }),
      "cannot write '" + (dir.path() / kEventFileName).string() + "': No space left on device");
}

}  // namespace
}  // namespace cdacn::train

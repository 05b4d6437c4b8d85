#pragma once
// The run's TensorBoard event file (docs/training.md, "TensorBoard"): one event per metrics.csv
// row, so `tensorboard --logdir runs/` (or a grid's directory) shows every run's curves. The CSV
// files stay the record; the event file is a view of metrics.csv and timing.csv, and on resume
// it is made to agree with them again (EventLog below).
//
// Debian has no TensorBoard writer for C++, so this is the small subset TensorBoard reads:
// TFRecord framing (tensorflow/core/lib/io/record_writer.cc) around hand-encoded protobuf
// messages (tensorflow/core/util/event.proto, tensorflow/core/framework/summary.proto):
//   Event   { double wall_time = 1; int64 step = 2; string file_version = 3; Summary summary = 5; }
//   Summary { repeated Value value = 1; }
//   Value   { string tag = 1; float simple_value = 2; }
// In cdacn_core (no LibTorch): it needs only the metrics column table and the checked writes.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/file_io.hpp"
#include "train/metrics_columns.hpp"

namespace cdacn::train {

// Any name that starts with "events.out.tfevents." is an event file to TensorBoard; a fixed one
// lets a resume find the file it continues.
inline constexpr const char* kEventFileName = "events.out.tfevents.cdacn";
// What the first event of a file says (TensorBoard's "brain.Event:2", the version whose restarts
// are marked by SessionLog events rather than guessed from steps that go back).
inline constexpr std::string_view kEventFileVersion = "brain.Event:2";
// The tags beside the metrics columns, from timing.csv.
inline constexpr std::string_view kSpeedTag = "speed/iterations_per_second";
inline constexpr std::string_view kWallSecondsTag = "speed/wall_seconds";

namespace tensorboard {

struct Scalar {
  std::string tag;
  float value = 0;
};

// One record as TFRecord frames it: the length as uint64 little-endian, the masked CRC-32C of
// those 8 bytes, the data, the masked CRC-32C of the data (core/crc32c.hpp).
std::string tfrecord(std::string_view data);

// The complete, checksum-valid records at the start of `bytes`, in order, with the offset just
// after each; reading stops at the first torn or corrupt one (a run killed mid-write).
struct Records {
  std::vector<std::string_view> data;
  std::vector<std::size_t> ends;
};
Records read_tfrecords(std::string_view bytes);

// An Event message with a Summary of simple values.
std::string encode_event(double wall_time, std::int64_t step, std::span<const Scalar> values);
// The Event that opens every event file: Event { wall_time, file_version }. It is an event of its
// own, as TensorFlow's writers make it: file_version and summary are members of one `oneof` in
// event.proto, so an event holding both is read as holding only the later one.
std::string encode_file_version_event(double wall_time);
// The wall_time of an event the encoders above wrote (its first field); nullopt otherwise.
std::optional<double> event_wall_time(std::string_view event);

// The tag of a metrics.csv column: "eval/<name>" for what the evaluation measures (its greedy
// steps), "train/<name>" for everything else (losses, epsilon, counters, training returns).
std::string tag_of(std::string_view column);

// The step and scalars of one metrics row: every column of `header` but the iteration (the
// step) under tag_of, each value the CSV cell's text read as float32, so an event rebuilt from
// metrics.csv equals the one written live; plus speed/wall_seconds (timing.csv's column) and
// speed/iterations_per_second (iterations over wall seconds since the previous timing row),
// when the timing rows are there. Error for a cell that is not a number.
struct RowEvent {
  std::int64_t step = 0;
  std::vector<Scalar> values;
};
RowEvent row_event(std::span<const std::string> header, std::string_view metrics_line,
                   const std::string* previous_timing, const std::string* timing);

}  // namespace tensorboard

// Writes RUN/events.out.tfevents.cdacn: the file_version event, then one event per metrics row,
// appended as the rows are written, through the same checked
// writes as the CSV logs (AppendFile: a failed write is Error "cannot write '<file>': <why>"),
// fsynced at every row.
//
// Kill -9 and resume: metrics.csv is the record and the checkpoint cuts it back (RunLog); the
// event file is not in the checkpoint. A continuing EventLog instead makes the event file agree
// with metrics.csv as it is after that cut: it keeps the longest run of leading records that are
// exactly the file_version event and then the events metrics.csv's rows imply (same step, tags
// and float32 values, each record complete and checksum-valid; their wall times are kept),
// truncates the file there, and writes the rest from metrics.csv and timing.csv. So a row
// written after the
// checkpoint (then cut), a torn last record, an event lost between its metrics row and its own
// write, an edited file, or a run from before event files all end as one event per row, no
// more, no fewer. Truncating in place (no temporary beside it) keeps TensorBoard from ever
// seeing a second file; a kill during the repair leaves a prefix the next resume repairs again.
// A rebuilt event's wall time is derived from timing.csv (after the last kept event, or ending
// now when none is kept).
class EventLog {
 public:
  // Fresh: creates (empties) the file. Continuing: repairs it against RUN/metrics.csv and
  // RUN/timing.csv as above. Error if the file is not a regular file or cannot be written.
  EventLog(const std::filesystem::path& run_dir, bool continuing);
  ~EventLog();
  EventLog(const EventLog&) = delete;
  EventLog& operator=(const EventLog&) = delete;

  // The event of the row RunLog::evaluation has just written; fsynced.
  void add(const MetricsRow& row);

  const std::filesystem::path& path() const { return path_; }

 private:
  void repair(const std::filesystem::path& run_dir);

  std::filesystem::path path_;
  MetricsLayout layout_ = MetricsLayout::Current;
  std::vector<std::string> header_;
  std::optional<std::string> last_timing_;  // the previous row's timing.csv line
  std::unique_ptr<AppendFile> file_;
};

}  // namespace cdacn::train

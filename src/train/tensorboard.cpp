#include "train/tensorboard.hpp"

#include <array>
#include <bit>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/crc32c.hpp"
#include "core/error.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

namespace tensorboard {

namespace {

// Little-endian bytes of an unsigned integer.
template <class U>
void put_le(std::string& out, U v) {
  for (std::size_t i = 0; i < sizeof(U); ++i) out += static_cast<char>((v >> (8 * i)) & 0xFFu);
}

template <class U>
U get_le(std::string_view bytes) {
  U v = 0;
  for (std::size_t i = 0; i < sizeof(U); ++i)
    v |= static_cast<U>(static_cast<unsigned char>(bytes[i])) << (8 * i);
  return v;
}

// Protobuf's base-128 varint.
void put_varint(std::string& out, std::uint64_t v) {
  while (v >= 0x80) {
    out += static_cast<char>((v & 0x7Fu) | 0x80u);
    v >>= 7;
  }
  out += static_cast<char>(v);
}

// A field's key: (number << 3) | wire type (0 varint, 1 64-bit, 2 length-delimited, 5 32-bit).
void put_key(std::string& out, int field, int wire_type) {
  put_varint(out, static_cast<std::uint64_t>(field) << 3 | static_cast<std::uint64_t>(wire_type));
}

void put_bytes_field(std::string& out, int field, std::string_view bytes) {
  put_key(out, field, 2);
  put_varint(out, bytes.size());
  out += bytes;
}

}  // namespace

std::string tfrecord(std::string_view data) {
  std::string out;
  put_le<std::uint64_t>(out, data.size());
  put_le<std::uint32_t>(out, masked_crc32c(crc32c(out)));
  out += data;
  put_le<std::uint32_t>(out, masked_crc32c(crc32c(data)));
  return out;
}

Records read_tfrecords(std::string_view bytes) {
  Records r;
  std::size_t at = 0;
  while (bytes.size() - at >= 12) {
    const std::string_view length = bytes.substr(at, 8);
    if (get_le<std::uint32_t>(bytes.substr(at + 8)) != masked_crc32c(crc32c(length))) break;
    const std::uint64_t n = get_le<std::uint64_t>(length);
    if (n > bytes.size() - at - 12 || bytes.size() - at - 12 - n < 4) break;  // torn
    const std::string_view data = bytes.substr(at + 12, n);
    if (get_le<std::uint32_t>(bytes.substr(at + 12 + n)) != masked_crc32c(crc32c(data))) break;
    at += 12 + n + 4;
    r.data.push_back(data);
    r.ends.push_back(at);
  }
  return r;
}

namespace {
void put_wall_time(std::string& event, double wall_time) {
  put_key(event, 1, 1);
  put_le<std::uint64_t>(event, std::bit_cast<std::uint64_t>(wall_time));
}
}  // namespace

std::string encode_file_version_event(double wall_time) {
  std::string event;
  put_wall_time(event, wall_time);
  put_bytes_field(event, 3, kEventFileVersion);
  return event;
}

std::string encode_event(double wall_time, std::int64_t step, std::span<const Scalar> values) {
  std::string summary;
  for (const Scalar& s : values) {
    std::string value;
    put_bytes_field(value, 1, s.tag);
    put_key(value, 2, 5);
    put_le<std::uint32_t>(value, std::bit_cast<std::uint32_t>(s.value));
    put_bytes_field(summary, 1, value);
  }
  std::string event;
  put_wall_time(event, wall_time);
  put_key(event, 2, 0);
  put_varint(event, static_cast<std::uint64_t>(step));  // int64: two's complement as varint
  put_bytes_field(event, 5, summary);
  return event;
}

std::optional<double> event_wall_time(std::string_view event) {
  if (event.size() < 9 || event[0] != 0x09) return std::nullopt;  // key of field 1, 64-bit
  return std::bit_cast<double>(get_le<std::uint64_t>(event.substr(1)));
}

std::string tag_of(std::string_view column) {
  // What each evaluation measures; every other column is about training.
  static constexpr std::array<std::string_view, 5> kEvaluation{
      metrics_column::avg_reward, metrics_column::avg_q, "eval_return", "mean_abs_action",
      metrics_column::saturated_fraction};
  for (const std::string_view e : kEvaluation)
    if (column == e) return "eval/" + std::string(column);
  return "train/" + std::string(column);
}

namespace {

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> cells;
  for (std::size_t at = 0;;) {
    const std::size_t comma = line.find(',', at);
    cells.push_back(line.substr(at, comma - at));
    if (comma == std::string_view::npos) return cells;
    at = comma + 1;
  }
}

std::optional<double> number(std::string_view text) {
  double v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty()) return std::nullopt;
  return v;
}

// (iteration, wall seconds) of a timing.csv line; nullopt if it is not one.
std::optional<std::pair<double, double>> timing_of(const std::string* line) {
  if (!line) return std::nullopt;
  const auto cells = split(*line);
  if (cells.size() != 2) return std::nullopt;
  const auto it = number(cells[0]), secs = number(cells[1]);
  if (!it || !secs) return std::nullopt;
  return std::pair{*it, *secs};
}

}  // namespace

RowEvent row_event(std::span<const std::string> header, std::string_view metrics_line,
                   const std::string* previous_timing, const std::string* timing) {
  const auto cells = split(metrics_line);
  if (cells.size() != header.size())
    throw Error("metrics row '" + std::string(metrics_line) + "' has " +
                std::to_string(cells.size()) + " cells, its header " +
                std::to_string(header.size()));
  RowEvent e;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const auto bad = [&] {
      return Error("metrics row '" + std::string(metrics_line) + "': not a number in " + header[i]);
    };
    if (header[i] == metrics_column::iteration) {
      const auto [end, ec] =
          std::from_chars(cells[i].data(), cells[i].data() + cells[i].size(), e.step);
      if (ec != std::errc() || end != cells[i].data() + cells[i].size()) throw bad();
      continue;
    }
    const auto v = number(cells[i]);
    if (!v) throw bad();
    e.values.push_back({tag_of(header[i]), static_cast<float>(*v)});
  }
  const auto now = timing_of(timing), before = timing_of(previous_timing);
  if (now && now->first == static_cast<double>(e.step)) {
    e.values.push_back({std::string(kWallSecondsTag), static_cast<float>(now->second)});
    if (before && now->second > before->second)
      e.values.push_back(
          {std::string(kSpeedTag),
           static_cast<float>((now->first - before->first) / (now->second - before->second))});
  }
  return e;
}

}  // namespace tensorboard

namespace {

std::string read_all(const fs::path& f) {
  std::ifstream is(f, std::ios::binary);
  if (!is) throw Error("cannot read " + f.string());
  std::ostringstream text;
  text << is.rdbuf();
  return text.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream is(text);
  for (std::string line; std::getline(is, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> header_names(MetricsLayout layout) {
  const std::string header = metrics_header(layout);
  std::vector<std::string> names;
  for (const std::string_view n : tensorboard::split(header)) names.emplace_back(n);
  return names;
}

double unix_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// timing.csv's line of a row, as RunLog::evaluation writes it.
std::string timing_line(const MetricsRow& row) {
  return std::to_string(row.iteration) + ',' + format_log_number(row.wall_seconds);
}

}  // namespace

EventLog::EventLog(const fs::path& run_dir, bool continuing)
    : path_(run_dir / kEventFileName), header_(header_names(layout_)) {
  if (continuing) {
    repair(run_dir);
    return;
  }
  file_ = std::make_unique<AppendFile>(path_, true);
  file_->write(tensorboard::tfrecord(tensorboard::encode_file_version_event(unix_seconds())));
  file_->sync();
}

EventLog::~EventLog() = default;

void EventLog::add(const MetricsRow& row) {
  std::string line = metrics_row_text(row, layout_);
  line.pop_back();  // its newline
  const std::string timing = timing_line(row);
  const auto e =
      tensorboard::row_event(header_, line, last_timing_ ? &*last_timing_ : nullptr, &timing);
  file_->write(tensorboard::tfrecord(tensorboard::encode_event(unix_seconds(), e.step, e.values)));
  file_->sync();
  last_timing_ = timing;
}

namespace {
// What the event file must hold after `kept` of its records agree: record 0 the file_version
// event, record k + 1 row k's event.
std::string expected_record(std::size_t index, double wall_time,
                            const std::vector<tensorboard::RowEvent>& rows) {
  if (index == 0) return tensorboard::encode_file_version_event(wall_time);
  const auto& row = rows[index - 1];
  return tensorboard::encode_event(wall_time, row.step, row.values);
}
}  // namespace

void EventLog::repair(const fs::path& run_dir) {
  const fs::path metrics_file = run_dir / "metrics.csv";
  const auto metrics = lines_of(read_all(metrics_file));
  const auto layout = metrics.empty() ? std::nullopt : metrics_layout_of(metrics[0]);
  if (!layout) throw Error(metrics_file.string() + " line 1: not a metrics.csv header");
  layout_ = *layout;
  header_ = header_names(layout_);
  const auto timing = lines_of(read_all(run_dir / "timing.csv"));
  const auto timing_at = [&](std::size_t line) -> const std::string* {
    return line < timing.size() ? &timing[line] : nullptr;
  };
  std::vector<tensorboard::RowEvent> rows;  // row k is line k + 1 of both files
  for (std::size_t k = 0; k + 1 < metrics.size(); ++k)
    rows.push_back(tensorboard::row_event(header_, metrics[k + 1], k > 0 ? timing_at(k) : nullptr,
                                          timing_at(k + 1)));

  require_regular_input(path_, "event file");
  std::string existing;
  if (fs::exists(path_)) existing = read_all(path_);
  const auto records = tensorboard::read_tfrecords(existing);
  std::size_t kept = 0, keep_bytes = 0;
  double last_wall = 0;
  for (; kept <= rows.size() && kept < records.data.size(); ++kept) {
    const auto wall = tensorboard::event_wall_time(records.data[kept]);
    if (!wall || expected_record(kept, *wall, rows) != records.data[kept]) break;
    last_wall = *wall;
    keep_bytes = records.ends[kept];
  }
  if (keep_bytes != existing.size() && fs::exists(path_)) fs::resize_file(path_, keep_bytes);
  file_ = std::make_unique<AppendFile>(path_, false);

  // Rebuilt events' wall times from timing.csv: after the last kept row's, or ending now.
  const auto seconds = [&](std::size_t record) {
    const auto t = tensorboard::timing_of(timing_at(record == 0 ? 1 : record));
    return t ? t->second : 0.0;
  };
  const double base =
      kept > 1 ? last_wall - seconds(kept - 1) : unix_seconds() - seconds(rows.size());
  for (std::size_t r = kept; r <= rows.size(); ++r)
    file_->write(tensorboard::tfrecord(expected_record(r, base + seconds(r), rows)));
  file_->sync();
  if (!rows.empty() && timing_at(rows.size())) last_timing_ = *timing_at(rows.size());
}

}  // namespace cdacn::train

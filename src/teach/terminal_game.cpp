#include "teach/terminal_game.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace cdacn::teach {

namespace {

constexpr char kEsc = '\x1b';
constexpr char kCtrlC = '\x03';

std::vector<Key> plain_key(char c) {
  switch (c) {
    case 'a':
    case 'A': return {Key::Left};
    case 'd':
    case 'D': return {Key::Right};
    case ' ':
    case 's':
    case 'S': return {Key::Stop};
    case 'q':
    case 'Q':
    case kCtrlC: return {Key::Quit};
    default: return {};
  }
}

// Length of the escape sequence at the start of s (s[0] == ESC): 0 if it is unfinished.
// CSI sequences (ESC [) end at a byte in 0x40-0x7e; SS3 (ESC O) take one more byte; an ESC
// before anything else is the Esc key alone (ignored), so Alt + d still moves right.
std::size_t sequence_length(std::string_view s) {
  if (s.size() < 2) return 0;
  if (s[1] == '[') {
    for (std::size_t i = 2; i < s.size(); ++i)
      if (s[i] >= 0x40 && s[i] <= 0x7e) return i + 1;
    return 0;
  }
  if (s[1] == 'O') return s.size() >= 3 ? 3 : 0;
  return 1;
}

std::vector<Key> sequence_key(std::string_view seq) {
  if (seq.size() >= 3 && (seq[1] == '[' || seq[1] == 'O')) {
    if (seq.back() == 'D') return {Key::Left};
    if (seq.back() == 'C') return {Key::Right};
  }
  return {};
}

}  // namespace

std::vector<Key> KeyParser::feed(std::string_view bytes) {
  std::string buf = pending_ + std::string(bytes);
  pending_.clear();
  std::vector<Key> keys;
  std::size_t i = 0;
  while (i < buf.size()) {
    if (buf[i] != kEsc) {
      for (Key k : plain_key(buf[i])) keys.push_back(k);
      ++i;
      continue;
    }
    const std::string_view rest(buf.data() + i, buf.size() - i);
    const std::size_t n = sequence_length(rest);
    if (n == 0) {  // unfinished: keep for the next feed (a bounded amount)
      if (rest.size() < 16) pending_ = std::string(rest);
      break;
    }
    for (Key k : sequence_key(rest.substr(0, n))) keys.push_back(k);
    i += n;
  }
  return keys;
}

double PaddleControls::next(const std::vector<Key>& keys) {
  for (Key k : keys) {
    if (k == Key::Left || k == Key::Right) {
      dir_ = k == Key::Left ? -1 : 1;
      left_ = hold_;
    } else if (k == Key::Stop) {
      dir_ = 0;
      left_ = 0;
    }
  }
  if (hold_ == 0) return dir_;  // sticky
  if (left_ <= 0) {
    dir_ = 0;
    return 0.0;
  }
  --left_;
  return dir_;
}

std::vector<double> actions_for_keys(const std::vector<std::vector<Key>>& keys_per_step,
                                     int hold_steps) {
  PaddleControls controls(hold_steps);
  std::vector<double> out;
  out.reserve(keys_per_step.size());
  for (const auto& keys : keys_per_step) out.push_back(controls.next(keys));
  return out;
}

int hold_steps_for(double hold_seconds, double fps) {
  if (hold_seconds <= 0) return 0;
  return std::max(1, static_cast<int>(std::lround(hold_seconds * fps)));
}

CellLayout fit_frame(int width, int height, int cols, int rows, int min_stride) {
  CellLayout l;
  for (l.stride = std::max(1, min_stride);; ++l.stride) {
    l.cols = (width + l.stride - 1) / l.stride;
    const int pixel_rows = (height + l.stride - 1) / l.stride;
    l.rows = (pixel_rows + 1) / 2;
    if ((l.cols <= cols && l.rows <= rows) || l.cols <= 1) return l;
  }
}

std::string frame_to_ansi(const render::RgbImage& frame, const CellLayout& layout, int top_row) {
  std::string out;
  out.reserve(static_cast<std::size_t>(layout.rows) * (layout.cols * 4 + 16));
  const int s = layout.stride;
  auto sample = [&](int cx, int py) -> render::Rgb {
    const int x = std::min(frame.width - 1, cx * s + s / 2);
    const int y = std::min(frame.height - 1, py * s + s / 2);
    return frame.at(x, y);
  };
  const int pixel_rows = (frame.height + s - 1) / s;
  char code[48];
  for (int row = 0; row < layout.rows; ++row) {
    std::snprintf(code, sizeof code, "\x1b[%d;1H", top_row + row);
    out += code;
    bool have_fg = false, have_bg = false;
    render::Rgb fg, bg;
    for (int col = 0; col < layout.cols; ++col) {
      const render::Rgb top = sample(col, 2 * row);
      // An odd number of pixel rows leaves the last cell's lower half empty: background black.
      const render::Rgb bottom =
          2 * row + 1 < pixel_rows ? sample(col, 2 * row + 1) : render::Rgb{0, 0, 0};
      if (!have_bg || !(bg == bottom)) {
        std::snprintf(code, sizeof code, "\x1b[48;2;%d;%d;%dm", bottom.r, bottom.g, bottom.b);
        out += code;
        bg = bottom;
        have_bg = true;
      }
      if (top == bottom) {
        out += ' ';
        continue;
      }
      if (!have_fg || !(fg == top)) {
        std::snprintf(code, sizeof code, "\x1b[38;2;%d;%d;%dm", top.r, top.g, top.b);
        out += code;
        fg = top;
        have_fg = true;
      }
      out += "\u2580";  // upper half block
    }
    out += "\x1b[0m";
  }
  return out;
}

std::string hud_line(const HudInfo& h) {
  char line[256];
  if (h.waiting) {
    std::snprintf(line, sizeof line,
                  "%s  episode %lld/%lld  seed %llu  press space to start  "
                  "(move: <- -> or a d, stop: space, quit: q)",
                  h.env.c_str(), static_cast<long long>(h.episode),
                  static_cast<long long>(h.episodes), static_cast<unsigned long long>(h.seed));
  } else {
    std::snprintf(line, sizeof line, "%s  episode %lld/%lld  step %lld/%lld  return %+.1f  %s",
                  h.env.c_str(), static_cast<long long>(h.episode),
                  static_cast<long long>(h.episodes), static_cast<long long>(h.step),
                  static_cast<long long>(h.max_steps), h.episode_return,
                  h.action < 0   ? "<<"
                  : h.action > 0 ? ">>"
                                 : "--");
  }
  return line;
}

}  // namespace cdacn::teach

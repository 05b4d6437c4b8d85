#pragma once
// The game logic of `cdacn play` (a person as the teacher), kept apart from the terminal I/O
// of src/cli/play.cpp so it can be tested without a terminal: bytes from the keyboard ->
// keys, keys -> one action per step, and a frame -> text with ANSI colours.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "render/image.hpp"

namespace cdacn::teach {

enum class Key { Left, Right, Stop, Quit };

// Turns the bytes a terminal in raw mode sends into keys: left/right arrows (ESC [ D / ESC [ C,
// also ESC O D / ESC O C and with modifiers, ESC [ 1 ; 5 D), a/d/A/D, space and s (stop),
// q/Q and Ctrl-C (quit). Everything else is ignored. An escape sequence split over two reads
// is completed by the next feed().
class KeyParser {
 public:
  std::vector<Key> feed(std::string_view bytes);

 private:
  std::string pending_;  // the start of an unfinished escape sequence
};

// Keys -> the action of each step. The action is -1 (left) or +1 (right) for `hold_steps`
// steps after the key, and 0 after that or after the stop key. A terminal sends no key-up
// events, only the key again while it is held (auto-repeat), so holding bridges the gaps
// between repeats. hold_steps = 0 means "sticky": a direction lasts until stop or the other
// direction.
class PaddleControls {
 public:
  explicit PaddleControls(int hold_steps) : hold_(hold_steps) {}
  // The action for the next step, given the keys pressed since the previous step (in order;
  // the last direction wins, a stop cancels what came before it). Quit keys are ignored here.
  double next(const std::vector<Key>& keys);
  void clear() { dir_ = 0, left_ = 0; }

 private:
  int hold_;
  int dir_ = 0;   // -1, 0, +1
  int left_ = 0;  // steps the direction still holds (when hold_ > 0)
};

// The actions a sequence of per-step key groups gives (PaddleControls over all of them).
std::vector<double> actions_for_keys(const std::vector<std::vector<Key>>& keys_per_step,
                                     int hold_steps);

// Steps a key is held at `fps` steps per second: round(hold_seconds * fps), at least 1;
// 0 (sticky) if hold_seconds is 0.
int hold_steps_for(double hold_seconds, double fps);

// How a frame maps onto terminal cells: each cell shows two pixels (upper half block, the
// top one in the foreground colour, the bottom one in the background colour), sampling one
// pixel every `stride` pixels.
struct CellLayout {
  int stride = 1;
  int cols = 0, rows = 0;
};
// The smallest stride >= min_stride that fits a width x height frame into cols x rows cells.
CellLayout fit_frame(int width, int height, int cols, int rows, int min_stride);

// The frame as `layout.rows` lines of `layout.cols` cells, 24-bit ANSI colours ("\e[38;2;r;g;bm"
// foreground, "\e[48;2;r;g;bm" background), each line starting with a cursor move to
// (top_row + i, 1) (1-based) and ending with a colour reset. Colour codes are emitted only when
// they change, and a cell whose two pixels are equal is a blank in the background colour.
std::string frame_to_ansi(const render::RgbImage& frame, const CellLayout& layout, int top_row);

// The status line above the picture.
struct HudInfo {
  std::string env;
  std::int64_t episode = 1, episodes = 1;  // 1-based
  std::uint64_t seed = 0;
  std::int64_t step = 0, max_steps = 0;
  double episode_return = 0;
  double action = 0;
  bool waiting = false;  // before the episode's first step: "press space to start" and the keys
};
std::string hud_line(const HudInfo& h);

}  // namespace cdacn::teach

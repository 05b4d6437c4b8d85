// The game logic of `cdacn play` (src/teach/terminal_game.hpp), without a terminal: keyboard
// bytes -> keys, keys -> actions (hold and sticky), the frame -> ANSI text renderer, and the
// layout that fits a frame into a terminal.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "env/registry.hpp"
#include "teach/terminal_game.hpp"

namespace cdacn::teach {
namespace {

using K = Key;

TEST(KeyParser, ArrowsLettersStopAndQuit) {
  KeyParser p;
  EXPECT_EQ(p.feed("\x1b[D\x1b[C"), (std::vector<Key>{K::Left, K::Right}));
  EXPECT_EQ(p.feed("\x1bOD\x1bOC"), (std::vector<Key>{K::Left, K::Right}));  // application mode
  EXPECT_EQ(p.feed("\x1b[1;5D\x1b[1;2C"), (std::vector<Key>{K::Left, K::Right}));  // modifiers
  EXPECT_EQ(p.feed("aAdD"), (std::vector<Key>{K::Left, K::Left, K::Right, K::Right}));
  EXPECT_EQ(p.feed(" sS"), (std::vector<Key>{K::Stop, K::Stop, K::Stop}));
  EXPECT_EQ(p.feed("q"), (std::vector<Key>{K::Quit}));
  EXPECT_EQ(p.feed("Q\x03"), (std::vector<Key>{K::Quit, K::Quit}));
  // Other keys and sequences (up/down arrows, F5, Enter, digits) are ignored.
  EXPECT_EQ(p.feed("\x1b[A\x1b[B\x1b[15~\r7x"), std::vector<Key>{});
  // Esc alone is ignored, and does not swallow the key after it.
  EXPECT_EQ(p.feed("\x1b"
                   "d"),
            (std::vector<Key>{K::Right}));
}

TEST(KeyParser, CompletesAnEscapeSequenceSplitOverReads) {
  KeyParser p;
  EXPECT_EQ(p.feed("a\x1b"), (std::vector<Key>{K::Left}));
  EXPECT_EQ(p.feed("["), std::vector<Key>{});
  EXPECT_EQ(p.feed("Cd"), (std::vector<Key>{K::Right, K::Right}));
  EXPECT_EQ(p.feed("\x1b[1;"), std::vector<Key>{});
  EXPECT_EQ(p.feed("5D"), (std::vector<Key>{K::Left}));
}

TEST(PaddleControls, AKeyHoldsForHoldStepsAndStopCancels) {
  // Hold 3: a press moves for 3 steps (its own and two more), a repeat re-arms it, the last
  // key of a step wins, stop ends it at once.
  const std::vector<std::vector<Key>> keys = {
      {},                   // 0
      {K::Right},           // +1
      {},                   // +1
      {},                   // +1
      {},                   // 0: hold ran out
      {K::Left},            // -1
      {K::Left},            // -1 (auto-repeat re-arms)
      {},                   // -1
      {K::Right, K::Left},  // -1: last wins
      {K::Stop},            // 0
      {},                   // 0
      {K::Left, K::Stop},   // 0: stop after the press
      {K::Stop, K::Right},  // +1: press after the stop
      {K::Quit},            // +1: quit is not a control key
  };
  EXPECT_EQ(actions_for_keys(keys, 3),
            (std::vector<double>{0, 1, 1, 1, 0, -1, -1, -1, -1, 0, 0, 0, 1, 1}));
}

TEST(PaddleControls, StickyKeepsADirectionUntilStopOrTheOtherOne) {
  const std::vector<std::vector<Key>> keys = {{K::Right}, {}, {}, {}, {K::Left}, {}, {K::Stop}, {}};
  EXPECT_EQ(actions_for_keys(keys, 0), (std::vector<double>{1, 1, 1, 1, -1, -1, 0, 0}));
}

TEST(PaddleControls, ClearForgetsTheDirection) {
  PaddleControls c(0);
  EXPECT_EQ(c.next({K::Left}), -1.0);
  c.clear();
  EXPECT_EQ(c.next({}), 0.0);
}

TEST(PaddleControls, HoldSecondsToSteps) {
  EXPECT_EQ(hold_steps_for(0.1, 25), 3);  // round(2.5) away from zero
  EXPECT_EQ(hold_steps_for(0.2, 25), 5);
  EXPECT_EQ(hold_steps_for(0.001, 25), 1);  // at least the step of the press
  EXPECT_EQ(hold_steps_for(0.0, 25), 0);    // sticky
}

TEST(Frame, FitPicksTheSmallestStrideThatFits) {
  // 336 x 336 at stride 4 is 84 columns x 42 rows.
  CellLayout l = fit_frame(336, 336, 200, 60, 4);
  EXPECT_EQ(l.stride, 4);
  EXPECT_EQ(l.cols, 84);
  EXPECT_EQ(l.rows, 42);
  // An 80 x 23 terminal: columns need stride 5 (68), rows need 336/(2*8) = 21 -> stride 8.
  l = fit_frame(336, 336, 80, 23, 4);
  EXPECT_EQ(l.stride, 8);
  EXPECT_EQ(l.cols, 42);
  EXPECT_EQ(l.rows, 21);
  // Odd pixel rows: 3 sampled rows need 2 cell rows.
  l = fit_frame(3, 3, 10, 10, 1);
  EXPECT_EQ(l.stride, 1);
  EXPECT_EQ(l.cols, 3);
  EXPECT_EQ(l.rows, 2);
  // A terminal too small for anything still gets a layout (one column).
  l = fit_frame(336, 336, 0, 0, 4);
  EXPECT_EQ(l.cols, 1);
}

TEST(Frame, HalfBlocksWithColourCodesOnlyWhenTheyChange) {
  // 3 x 3 pixels at stride 1: two cell rows, the second with only a top half.
  render::RgbImage img(3, 3);
  auto set = [&](int x, int y, render::Rgb c) {
    auto* p = &img.data[(static_cast<std::size_t>(y) * 3 + x) * 3];
    p[0] = c.r, p[1] = c.g, p[2] = c.b;
  };
  const render::Rgb red{255, 0, 0}, white{255, 255, 255};
  set(0, 0, red);  // cell (0,0): red over black -> half block
  set(1, 0, red);  // cell (1,0): red over red -> blank on red
  set(1, 1, red);
  set(2, 2, white);  // cell (2,1): white over (nothing) -> half block on black
  const std::string text = frame_to_ansi(img, fit_frame(3, 3, 10, 10, 1), 5);
  const std::string bg_black = "\x1b[48;2;0;0;0m", bg_red = "\x1b[48;2;255;0;0m";
  const std::string fg_red = "\x1b[38;2;255;0;0m", fg_white = "\x1b[38;2;255;255;255m";
  const std::string half = "\u2580", reset = "\x1b[0m";
  const std::string expected = "\x1b[5;1H" + bg_black + fg_red + half + bg_red + " " + bg_black +
                               " " + reset +  //
                               "\x1b[6;1H" + bg_black + "  " + fg_white + half + reset;
  EXPECT_EQ(text, expected);
}

TEST(Frame, TheBounceFrameFitsIn84By42CellsWithItsColours) {
  const auto env = env::make_env("bounce");
  env->reset(0);
  const CellLayout l = fit_frame(env->spec().rgb_width, env->spec().rgb_height, 100, 50, 4);
  const std::string text = frame_to_ansi(env->render_rgb(), l, 2);
  // 42 lines, each placed by a cursor move, 84 cells each (a cell is a blank or a half block).
  int lines = 0;
  std::size_t cells = 0;
  for (std::size_t i = 0; i < text.size();) {
    if (text[i] == '\x1b') {
      const std::size_t end = text.find_first_of("Hm", i);
      if (text[end] == 'H') ++lines;
      i = end + 1;
    } else if (text.compare(i, 3, "\u2580") == 0) {
      ++cells, i += 3;
    } else {
      ++cells, ++i;
    }
  }
  EXPECT_EQ(lines, 42);
  EXPECT_EQ(cells, 84u * 42u);
  // The palette's green blocks, red blocks, paddle and wall all appear.
  for (const char* colour : {"60;220;60m", "180;20;20m", "210;210;230m", "112;112;112m"})
    EXPECT_NE(text.find(colour), std::string::npos) << colour;
}

TEST(Hud, ShowsEpisodeStepReturnAndThePrompt) {
  HudInfo h{"bounce", 2, 3, 7, 120, 2000, 1.5, -1.0, false};
  EXPECT_EQ(hud_line(h), "bounce  episode 2/3  step 120/2000  return +1.5  <<");
  h.waiting = true;
  EXPECT_EQ(hud_line(h),
            "bounce  episode 2/3  seed 7  press space to start  "
            "(move: <- -> or a d, stop: space, quit: q)");
}

}  // namespace
}  // namespace cdacn::teach

#pragma once
// What a video of an environment shows (cdacn render, demo, video): the colour frame, or the
// agent's 84x84 observation scaled up, with the frame size and delay each environment's spec
// gives. Everything works on the registry, so a new environment needs no code here.
#include <cstdint>
#include <string>

#include "core/names.hpp"
#include "env/env.hpp"
#include "render/image.hpp"

namespace cdacn::video {

enum class View { Rgb, Gray };
const Names<View>& view_names();           // "rgb", "gray"
inline constexpr int kGrayScale = 4;       // 84x84 -> 336x336
View parse_view(const std::string& name);  // Error "unknown view 'x' (known: rgb, gray)"
render::RgbImage render_view(const env::Env& env, View view);
int view_width(const env::EnvSpec& spec, View view);
int view_height(const env::EnvSpec& spec, View view);

// The GIF frame delay for one step: the env's "dt" setting in centiseconds (real time),
// at least 2 cs (browsers play shorter delays at 10 cs); 5 cs if the env has no dt.
int frame_delay_cs(const env::EnvSpec& spec);

// Default episode length for videos: the env's time limit, at most 1000 steps.
std::int64_t default_video_steps(const env::EnvSpec& spec);

}  // namespace cdacn::video

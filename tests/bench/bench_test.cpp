// `cdacn bench` (src/bench/bench.cpp, src/cli/bench.cpp): variant names, the layer shapes the
// FLOP count reads (src/nn/layer_shapes.hpp) against a built network, the FLOP count by
// hand, replay bytes, the PyTorch-Python reference's protocol (a stand-in script and the real
// bench/reference.py), and the command's bad-input handling. Speed itself is never asserted.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "bench/bench.hpp"
#include "core/allocator.hpp"
#include "core/error.hpp"
#include "nn/layer_shapes.hpp"
#include "nn/networks.hpp"
#include "test_util.hpp"
#include "train/trainer.hpp"

namespace cdacn::bench {
namespace {

using cdacn::testing::TempDir;
namespace fs = std::filesystem;

struct Output {
  int status;
  std::string text;  // stdout and stderr
};

Output run_cdacn(const std::string& args) {
  std::FILE* p = popen((std::string(CDACN_BINARY) + " " + args + " 2>&1").c_str(), "r");
  Output o{-1, ""};
  if (!p) return o;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) o.text += buf;
  const int rc = pclose(p);
  o.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  return o;
}

const std::string kReference = std::string(CDACN_SOURCE_DIR) + "/bench/reference.py";

TEST(BenchVariants, NamesMapToTheLearnerSwitches) {
  auto c = variant_config("acrobot", "pixels", "C-DACN-S");
  EXPECT_TRUE(c.net.consolidated);
  EXPECT_EQ(c.learner.rule, agent::ActorRule::Sample);
  EXPECT_TRUE(c.pixels());
  EXPECT_EQ(c.variant().to_string(), "C-DACN-S");
  c = variant_config("bounce", "state", "DACN-TD");
  EXPECT_FALSE(c.net.consolidated);
  EXPECT_EQ(c.learner.rule, agent::ActorRule::TemporalDifference);
  EXPECT_EQ(c.run.env, "bounce");
  c = variant_config("pendulum", "state", "TD3");
  EXPECT_TRUE(c.net.twin_critics);
  EXPECT_FALSE(c.net.consolidated);
  EXPECT_EQ(c.variant().to_string(), "TD3");
  c = variant_config("pendulum", "state", "C-DDPG");
  EXPECT_GT(c.learner.tau, 0);
  EXPECT_TRUE(c.net.consolidated);
  EXPECT_EQ(c.variant().to_string(), "C-DDPG");
  c = variant_config("acrobot", "pixels", "C-DACN-H-summed");  // the one-Adam torso update
  EXPECT_EQ(c.learner.torso_update, agent::TorsoUpdate::Summed);
  EXPECT_EQ(c.learner.rule, agent::ActorRule::Hybrid);
  EXPECT_EQ(c.variant().to_string(), "C-DACN-H-summed");
  EXPECT_THROW(variant_config("acrobot", "pixels", "DACN-H-summed"), Error);  // no shared torso
}

TEST(BenchVariants, UnknownNamesAreErrors) {
  for (const char* bad : {"", "C-DACN-X", "dacn-g", "C-", "DACN-", "C-C-DACN-G", "SAC"}) {
    try {
      variant_config("acrobot", "pixels", bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("unknown variant"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(variant_config("acrobot", "rgb", "C-DACN-G"), Error);
  EXPECT_THROW(variant_config("no-such-env", "state", "C-DACN-G"), Error);
}

TEST(BenchStatistics, MedianOfOddAndEvenCounts) {
  EXPECT_DOUBLE_EQ(median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(median({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(median({7}), 7);
  EXPECT_THROW(median({}), Error);
}

TEST(BenchArithmetic, PixelIterationFlopsByHand) {
  // Multiply-adds per sample: torso Mt = conv1 20*20*64*256 (M1 = 6,553,600) + conv2
  // 9*9*64*1024 (5,308,416) + conv3 7*7*64*576 (1,806,336) + fc 3136*256 (802,816)
  // = 14,471,168; actor head Ma = 256*128 + 128 = 32,896; critic head Mc = 257*128 + 128
  // = 33,024. Per sample: target + online forward 2 (Mt + Ma + Mc) = 29,074,176; Q(s, pi) and
  // dQ/da 2 Mc = 66,048; head gradients 2 (Ma + Mc) = 131,840; torso gradients 2 Mt - M1 =
  // 22,388,736; total 51,660,800. Batch 32 plus the act (Mt + Ma), times 2 FLOP:
  // 2 * (51,660,800 * 32 + 14,504,064) = 3,335,299,328 with one torso backward (one Adam on
  // the summed gradient); the thesis's two Adam updates backpropagate the torso once per loss:
  // + 2 * 32 * 22,388,736 = 1,432,879,104, so 4,768,178,432.
  auto summed = variant_config("acrobot", "pixels", "C-DACN-G");
  summed.learner.torso_update = agent::TorsoUpdate::Summed;
  EXPECT_DOUBLE_EQ(iteration_flops(summed, 6, 1), 3'335'299'328.0);
  const auto c = variant_config("acrobot", "pixels", "C-DACN-G");
  EXPECT_EQ(c.learner.torso_update, agent::TorsoUpdate::TwoAdam);
  EXPECT_DOUBLE_EQ(iteration_flops(c, 6, 1), 4'768'178'432.0);
  // The S rule needs Q(s, pi) but no dQ/da: 33,024 fewer per sample.
  const auto s = variant_config("acrobot", "pixels", "C-DACN-S");
  EXPECT_DOUBLE_EQ(iteration_flops(s, 6, 1), 4'768'178'432.0 - 2.0 * 33'024 * 32);
  // Separate: a second torso in both forward passes, each torso backpropagated once.
  const auto d = variant_config("acrobot", "pixels", "DACN-G");
  EXPECT_DOUBLE_EQ(iteration_flops(d, 6, 1),
                   3'335'299'328.0 + 2.0 * 32 * (2 * 14'471'168.0 + 2 * 14'471'168.0 - 6'553'600));
}

// --- layer shapes (the FLOP count's source) ---------------------------------------------

using nn::LayerShape;
using nn::PartShape;

TEST(LayerShapes, PixelNetByHand) {
  nn::NetConfig c;
  c.pixels = true;
  const auto parts = nn::layer_shapes(c);
  ASSERT_EQ(parts.size(), 3u);  // consolidated, one critic: torso, actor, critic
  const PartShape& torso = nn::find_part(parts, "torso");
  ASSERT_EQ(torso.layers.size(), 4u);
  // Figure 5: 4x84x84 -> 64x20x20 -> 64x9x9 -> 64x7x7 -> 256.
  const std::int64_t sides[][2] = {{84, 20}, {20, 9}, {9, 7}};
  const std::int64_t kernels[][2] = {{8, 4}, {4, 2}, {3, 1}};
  for (int i = 0; i < 3; ++i) {
    const LayerShape& l = torso.layers[static_cast<std::size_t>(i)];
    EXPECT_EQ(l.kind, LayerShape::Kind::Conv2d) << i;
    EXPECT_EQ(l.in_channels, i == 0 ? 4 : 64) << i;
    EXPECT_EQ(l.out_channels, 64) << i;
    EXPECT_EQ(l.in_side, sides[i][0]) << i;
    EXPECT_EQ(l.out_side, sides[i][1]) << i;
    EXPECT_EQ(l.kernel, kernels[i][0]) << i;
    EXPECT_EQ(l.stride, kernels[i][1]) << i;
  }
  EXPECT_EQ(torso.layers[3].kind, LayerShape::Kind::Linear);
  EXPECT_EQ(torso.layers[3].in_size(), 3136);
  EXPECT_EQ(torso.layers[3].out_size(), 256);
  // Multiply-accumulates per sample: 20*20*64 outputs of 4*8*8 each, and so on.
  EXPECT_EQ(torso.layers[0].macs(), 6'553'600);
  EXPECT_EQ(torso.layers[1].macs(), 5'308'416);
  EXPECT_EQ(torso.layers[2].macs(), 1'806'336);
  EXPECT_EQ(torso.layers[3].macs(), 802'816);
  EXPECT_EQ(torso.macs(), 14'471'168);
  EXPECT_EQ(nn::find_part(parts, "actor").macs(), 256 * 128 + 128 * 1);
  EXPECT_EQ(nn::find_part(parts, "critic").macs(), (256 + 1) * 128 + 128);
  EXPECT_THROW(nn::find_part(parts, "critic_torso"), Error);
}

// Every part of a built ActorCritic, in registration order, against layer_shapes: the
// submodule names, each conv's and linear's options and parameter sizes, and each conv's
// output side from running the built conv itself.
void expect_shapes_match_the_network(const nn::NetConfig& c, const std::string& what) {
  SCOPED_TRACE(what);
  const auto parts = nn::layer_shapes(c);
  nn::ActorCritic net(c);
  const auto children = net->named_children();
  ASSERT_EQ(children.size(), parts.size());
  for (std::size_t p = 0; p < parts.size(); ++p) {
    const PartShape& part = parts[p];
    EXPECT_EQ(children[p].key(), part.name);
    std::vector<std::shared_ptr<torch::nn::Module>> layers;
    for (const auto& m : children[p].value()->modules(/*include_self=*/false))
      if (m->as<torch::nn::Conv2dImpl>() || m->as<torch::nn::LinearImpl>()) layers.push_back(m);
    ASSERT_EQ(layers.size(), part.layers.size()) << part.name;
    torch::NoGradGuard no_grad;
    torch::Tensor x;
    for (std::size_t i = 0; i < layers.size(); ++i) {
      const LayerShape& l = part.layers[i];
      SCOPED_TRACE(part.name + " layer " + std::to_string(i));
      if (auto* conv = layers[i]->as<torch::nn::Conv2dImpl>()) {
        ASSERT_EQ(l.kind, LayerShape::Kind::Conv2d);
        EXPECT_EQ(conv->options.in_channels(), l.in_channels);
        EXPECT_EQ(conv->options.out_channels(), l.out_channels);
        EXPECT_EQ((*conv->options.kernel_size())[0], l.kernel);
        EXPECT_EQ((*conv->options.kernel_size())[1], l.kernel);
        EXPECT_EQ((*conv->options.stride())[0], l.stride);
        EXPECT_EQ((*conv->options.stride())[1], l.stride);
        EXPECT_EQ(conv->weight.sizes().vec(), l.weight_sizes());
        EXPECT_EQ(conv->bias.sizes().vec(), std::vector<std::int64_t>{l.out_channels});
        if (i == 0) x = torch::zeros({1, l.in_channels, l.in_side, l.in_side});
        ASSERT_EQ(x.size(2), l.in_side);
        x = conv->forward(x);
        EXPECT_EQ(x.size(1), l.out_channels);
        EXPECT_EQ(x.size(2), l.out_side);
        EXPECT_EQ(x.size(3), l.out_side);
        EXPECT_EQ(x.numel(), l.out_size());
      } else {
        auto* fc = layers[i]->as<torch::nn::LinearImpl>();
        ASSERT_EQ(l.kind, LayerShape::Kind::Linear);
        EXPECT_EQ(fc->options.in_features(), l.in_size());
        EXPECT_EQ(fc->options.out_features(), l.out_size());
        EXPECT_EQ(fc->weight.sizes().vec(), l.weight_sizes());
        EXPECT_EQ(fc->bias.sizes().vec(), std::vector<std::int64_t>{l.out_channels});
        // A layer reads what the one before it wrote (the flatten after the convs).
        if (i > 0) {
          EXPECT_EQ(l.in_size(), part.layers[i - 1].out_size());
        }
      }
    }
  }
  // All trainable scalars are in the listed layers: weights plus one bias per output channel.
  std::int64_t scalars = 0;
  for (const auto& part : parts)
    for (const auto& l : part.layers) {
      std::int64_t w = 1;
      for (auto d : l.weight_sizes()) w *= d;
      scalars += w + l.out_channels;
    }
  EXPECT_EQ(scalars, nn::parameter_count(*net));
}

TEST(LayerShapes, MatchTheBuiltNetwork) {
  for (bool pixels : {true, false})
    for (bool consolidated : {true, false})
      for (int critics : {1, 2}) {
        nn::NetConfig c;
        c.pixels = pixels;
        c.obs_dim = 6;
        c.action_dim = pixels ? 1 : 3;
        c.consolidated = consolidated;
        c.twin_critics = critics == 2;
        expect_shapes_match_the_network(c, std::string(pixels ? "pixels" : "state") +
                                               (consolidated ? " consolidated" : " separate") +
                                               " critics " + std::to_string(critics));
      }
  nn::NetConfig deep;  // extra state-torso layers, other widths, two frames
  deep.obs_dim = 11;
  deep.state_hidden = {64, 32};
  deep.features = 48;
  deep.head_hidden = 20;
  deep.action_dim = 2;
  expect_shapes_match_the_network(deep, "state with hidden layers");
  nn::NetConfig two_frames;
  two_frames.pixels = true;
  two_frames.frames = 2;
  two_frames.consolidated = false;
  expect_shapes_match_the_network(two_frames, "pixels, 2 frames, separate");
}

TEST(LayerShapes, RefuseWhatTheNetworkRefusesWithItsMessage) {
  nn::NetConfig no_frames;
  no_frames.pixels = true;
  no_frames.frames = 0;
  nn::NetConfig no_obs;  // state, obs_dim 0
  nn::NetConfig no_action;
  no_action.obs_dim = 3;
  no_action.action_dim = 0;
  for (const auto& c : {no_frames, no_obs, no_action}) {
    const std::string from_shapes = cdacn::testing::error_of([&] { nn::layer_shapes(c); });
    EXPECT_FALSE(from_shapes.empty());
    EXPECT_EQ(from_shapes, cdacn::testing::error_of([&] { nn::ActorCritic net(c); }));
  }
}

TEST(BenchArithmetic, FlopsFollowTheLayerShapes) {
  // The count reads the shapes: wider torso features change it by exactly the extra
  // multiply-adds (state, consolidated, S rule, summed update: one torso backward).
  auto c = variant_config("acrobot", "state", "C-DACN-S");
  c.learner.torso_update = agent::TorsoUpdate::Summed;
  const double n = 1, b = static_cast<double>(c.replay.batch_size);
  const auto flops_at = [&](std::int64_t features) {
    auto d = c;
    d.net.features = features;
    return iteration_flops(d, 6, 1);
  };
  // Per sample, with torso M_t = 6 f, actor M_a = f h + h n, critic M_c = (f + n) h + h:
  // 2 (M_t + M_a + M_c) + M_c + 2 (M_a + M_c) + (2 M_t - M_t); plus the act M_t + M_a.
  const auto by_hand = [&](double f) {
    const double h = static_cast<double>(c.net.head_hidden);
    const double mt = 6 * f, ma = f * h + h * n, mc = (f + n) * h + h;
    return 2 * ((2 * (mt + ma + mc) + mc + 2 * (ma + mc) + mt) * b + mt + ma);
  };
  EXPECT_DOUBLE_EQ(flops_at(256), by_hand(256));
  EXPECT_DOUBLE_EQ(flops_at(100), by_hand(100));
}

TEST(BenchReplay, PixelTransitionsFitTheBudget) {
  const auto c = variant_config("acrobot", "pixels", "C-DACN-G");
  const double b = replay_bytes_per_transition(c, 100'000);
  // Each frame is stored once (84*84 bytes) plus history and episode-end slack, and per
  // transition its action, reward and flags: between one frame and the 0.8 GB / 100k bar.
  EXPECT_GT(b, 84.0 * 84);
  EXPECT_LT(b * 100'000, 0.8e9);
  const auto s = variant_config("acrobot", "state", "C-DACN-G");
  EXPECT_LT(replay_bytes_per_transition(s, 100'000), 100);
}

TEST(BenchReference, ParsesTheResultLine) {
  auto r = parse_reference_output(R"({"torch": "1.13.0a0", "iterations_per_second": [10, 12.5]})");
  ASSERT_TRUE(r.available) << r.why;
  EXPECT_EQ(r.rates, (std::vector<double>{10, 12.5}));
  EXPECT_EQ(r.version, "1.13.0a0");
  r = parse_reference_output(R"({"error": "cannot import torch"})");
  EXPECT_FALSE(r.available);
  EXPECT_EQ(r.why, "cannot import torch");
  for (const char* bad :
       {"", "Traceback (most recent call last):", "[1, 2]", "{}",
        R"({"iterations_per_second": []})", R"({"iterations_per_second": [1, -2]})",
        R"({"iterations_per_second": ["fast"]})"}) {
    r = parse_reference_output(bad);
    EXPECT_FALSE(r.available) << bad;
    EXPECT_FALSE(r.why.empty()) << bad;
    EXPECT_TRUE(r.rates.empty()) << bad;
  }
}

TEST(BenchReference, RunsAStandInScriptAndReportsFailures) {
  TempDir dir;
  const auto c = variant_config("acrobot", "state", "C-DACN-G");
  // The stand-in echoes its arguments into the result, so the command line is checked too.
  const std::string ok = dir.write("ok.py",
                                   "import json, sys\n"
                                   "print('a warning line')\n"
                                   "print(json.dumps({'torch': 'x', 'iterations_per_second': [1.5, "
                                   "2.5], 'argv': sys.argv[1:]}))\n");
  auto r = run_reference("/usr/bin/python3", ok, c, 4, 1, 7, 2);
  ASSERT_TRUE(r.available) << r.why;
  EXPECT_EQ(r.rates, (std::vector<double>{1.5, 2.5}));

  const std::string fails = dir.write("fails.py", "import sys\nprint('boom')\nsys.exit(1)\n");
  r = run_reference("/usr/bin/python3", fails, c, 4, 1, 7, 2);
  EXPECT_FALSE(r.available);
  EXPECT_EQ(r.why, "the reference failed: boom");

  r = run_reference("/no/such/python3", ok, c, 4, 1, 7, 2);
  EXPECT_FALSE(r.available);
  EXPECT_NE(r.why.find("no Python interpreter"), std::string::npos);
  r = run_reference("/usr/bin/python3", dir.file("missing.py"), c, 4, 1, 7, 2);
  EXPECT_NE(r.why.find("no reference script"), std::string::npos);
  r = run_reference("/usr/bin/python3", ok, variant_config("pendulum", "state", "TD3"), 3, 1, 7, 2);
  EXPECT_FALSE(r.available);
  EXPECT_NE(r.why.find("thesis's variants in fp32 only"), std::string::npos);
  auto low = c;
  low.learner.precision = agent::Precision::BF16;
  r = run_reference("/usr/bin/python3", ok, low, 4, 1, 7, 2);
  EXPECT_FALSE(r.available);
  EXPECT_NE(r.why.find("in bf16"), std::string::npos) << r.why;
}

TEST(BenchReference, TheRealReferenceRunsWithDebiansTorch) {
  // scripts/setup.sh installs python3-torch, so the reference must run, not be skipped.
  auto c = variant_config("acrobot", "state", "DACN-H");
  const auto r = run_reference("/usr/bin/python3", kReference, c, 4, 1, 20, 2);
  ASSERT_TRUE(r.available) << r.why;
  ASSERT_EQ(r.rates.size(), 2u);
  for (double x : r.rates) EXPECT_GT(x, 0);
}

// The per-layer accounting counts exactly what iteration_flops counts, less the act at batch 1:
// every layer's three passes, each with how often one iteration runs it.
TEST(BenchLayers, EveryPassOfEveryLayerAsOftenAsTheIterationRunsIt) {
  for (const std::string variant : {"C-DACN-G", "DACN-TD"}) {
    for (const std::string observation : {"state", "pixels"}) {
      auto c = variant_config("acrobot", observation, variant);
      train::configure_compute(c);
      const std::int64_t obs_dim = 6, actions = 1;
      const auto rows = layer_timings(c, obs_dim, actions, 1, 1);
      const std::size_t torso_layers = observation == "pixels" ? 4 : 1;
      ASSERT_EQ(rows.size(), 3 * (torso_layers + 2 + 2)) << variant << " " << observation;
      double flops = 0;
      for (const auto& r : rows) {
        EXPECT_GT(r.seconds, 0) << r.layer << " " << r.pass;
        EXPECT_GT(r.flops, 0);
        flops += r.flops * r.per_iteration;
      }
      const auto parts = nn::layer_shapes(c.net_config(obs_dim, actions));
      const double act = 2.0 * static_cast<double>(nn::find_part(parts, "torso").macs() +
                                                   nn::find_part(parts, "actor").macs());
      EXPECT_DOUBLE_EQ(flops, iteration_flops(c, obs_dim, actions) - act)
          << variant << " " << observation;
      // The first torso layer's input gradient is never taken (its input is the observation);
      // a two-Adam shared torso is backpropagated twice, separate torsos once each.
      EXPECT_EQ(rows[1].pass, "input gradient");
      EXPECT_EQ(rows[1].per_iteration, 0);
      EXPECT_EQ(rows[2].per_iteration, 2);
      EXPECT_EQ(rows[0].per_iteration, variant == "C-DACN-G" ? 2 : 4);  // target + online
    }
  }
  auto c = variant_config("acrobot", "state", "C-DACN-G");
  EXPECT_THROW(layer_timings(c, 6, 1, 0, 1), Error);
  EXPECT_THROW(layer_timings(c, 6, 1, 1, 0), Error);
}

TEST(BenchMeasurements, EveryMeasurementGivesOnePositiveSamplePerRepeat) {
  auto c = variant_config("acrobot", "state", "C-DACN-G");
  train::configure_compute(c);
  const auto all_positive = [](const std::vector<double>& v, std::size_t n) {
    if (v.size() != n) return false;
    for (double x : v)
      if (!(x > 0) || !std::isfinite(x)) return false;
    return true;
  };
  EXPECT_TRUE(all_positive(learner_rates(c, 20, 3), 3));
  EXPECT_TRUE(all_positive(act_latency_us(c, 20, 2), 2));
  EXPECT_TRUE(all_positive(env_rates("bounce", true, 1000, 2), 2));
  EXPECT_TRUE(all_positive(env_rates("acrobot", false, 1000, 1), 1));
  EXPECT_TRUE(all_positive(training_rates(c, 50, 2), 2));
  // Its temporary run directories (cdacn-bench-<pid>-<repeat>) are removed. Only this
  // process's names are checked: tests running in parallel make their own temporary dirs.
  const std::string mine = "cdacn-bench-" + std::to_string(::getpid()) + "-";
  for (const auto& entry : fs::directory_iterator(fs::temp_directory_path()))
    EXPECT_NE(entry.path().filename().string().rfind(mine, 0), 0u) << entry.path();
  EXPECT_THROW(learner_rates(c, 0, 1), Error);
  EXPECT_THROW(learner_rates(c, 10, 0), Error);
  EXPECT_THROW(SyntheticLearner(c, 8), Error);  // fewer transitions than a batch
  // Training is timed over the iterations that update: a run that never leaves the warm-up
  // (one batch, 32) has none.
  EXPECT_THROW(training_rates(c, 32, 1), Error);
  EXPECT_THROW(env_rates("nope", false, 10, 1), Error);
}

TEST(BenchAllocator, GlibcAcceptsTheSettings) { EXPECT_TRUE(keep_freed_memory()); }

TEST(BenchCommand, PrintsTheSectionsAndWritesJson) {
  TempDir dir;
  const std::string json = dir.file("bench.json");
  const auto o = run_cdacn(
      "bench --observation state --only learner,reference,replay "
      "--iterations 20 --repeats 2 --json " +
      json);
  ASSERT_EQ(o.status, 0) << o.text;
  EXPECT_NE(o.text.find("acrobot state C-DACN-G fp32, 1 thread(s)"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("learner iteration (synthetic, batch 32)"), std::string::npos);
  EXPECT_NE(o.text.find("C++ / Python (medians)"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("replay bytes per transition (state)"), std::string::npos);
  EXPECT_EQ(o.text.find("training iteration"), std::string::npos);  // not asked for
  const auto j = nlohmann::json::parse(cdacn::testing::read_file(json));
  EXPECT_EQ(j.at("learner_iterations_per_second").size(), 2u);
  EXPECT_EQ(j.at("reference_iterations_per_second").size(), 2u);
  EXPECT_GT(j.at("ratio_to_reference").get<double>(), 0);
  EXPECT_EQ(j.at("threads").get<int>(), 1);
}

TEST(BenchCommand, BadInputIsOneLineAndNothingIsOverwritten) {
  TempDir dir;
  const std::string existing = dir.write("old.json", "keep me\n");
  const struct {
    std::string args, message;
  } cases[] = {
      {"bench --variant C-DACN-X", "unknown variant 'C-DACN-X'"},
      {"bench --observation rgb", "unknown observation 'rgb'"},
      {"bench --env nowhere", "nowhere"},
      {"bench --only learner,speed", "--only: unknown section 'speed'"},
      {"bench --repeats 0", "--repeats"},
      {"bench --threads -1", "--threads"},
      {"bench --set agent.gamma=2", "agent.gamma"},
      {"bench --only replay --json " + existing, "already exists"},
      {"bench --only train --train-iterations 32", "must be more than agent.batch_size (32)"},
  };
  for (const auto& c : cases) {
    const auto o = run_cdacn(c.args);
    EXPECT_EQ(o.status, 2) << c.args << ": " << o.text;
    EXPECT_NE(o.text.find(c.message), std::string::npos) << c.args << ": " << o.text;
    EXPECT_EQ(std::count(o.text.begin(), o.text.end(), '\n'), 1) << c.args << ": " << o.text;
  }
  EXPECT_EQ(cdacn::testing::read_file(existing), "keep me\n");
}

TEST(BenchCommand, AMissingReferenceIsReportedNotFatal) {
  const auto o = run_cdacn(
      "bench --observation state --only reference --iterations 5 "
      "--repeats 1 --python /no/such/python3");
  EXPECT_EQ(o.status, 0) << o.text;
  EXPECT_NE(o.text.find("not available: no Python interpreter at /no/such/python3"),
            std::string::npos)
      << o.text;
}

}  // namespace
}  // namespace cdacn::bench

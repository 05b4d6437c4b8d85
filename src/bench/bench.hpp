#pragma once
// `cdacn bench` (docs/benchmarks.md): throughput of the learner, the training loop,
// the environments and acting, each measured `repeats` times so the median can be reported,
// plus replay memory bytes per stored transition and the PyTorch-Python reference
// (bench/reference.py) of the same learner iteration.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "train/train_config.hpp"

namespace cdacn::bench {

// The configuration of a named variant on an environment and observation kind:
// "C-DACN-<rule>" / "DACN-<rule>" (rule S, TD, G or H; thesis settings), "DDPG" or "TD3"
// (docs/baselines.md switches on the environment's preset). Error for an unknown name.
train::TrainConfig variant_config(const std::string& env, const std::string& observation,
                                  const std::string& variant);

double median(std::vector<double> samples);  // Error if empty

// One learner iteration on synthetic data (docs/benchmarks.md, "learner"): act once at
// batch 1, sample a minibatch from a replay memory filled with `memory` random transitions
// (uniform bytes or normal states, uniform actions, normal rewards), one critic + actor
// update, and the hard target copy every C iterations.
class SyntheticLearner {
 public:
  explicit SyntheticLearner(const train::TrainConfig& c, std::int64_t memory = 5'000);
  ~SyntheticLearner();
  void run(std::int64_t iterations);

  struct State;  // the memory and learner, for uint8 frames or float states

 private:
  std::unique_ptr<State> s_;
};

// Iterations/s of each repeat of `iterations` SyntheticLearner iterations (after 5 untimed
// warm-up iterations).
std::vector<double> learner_rates(const train::TrainConfig& c, std::int64_t iterations, int repeats,
                                  std::int64_t memory = 5'000);

// Full training iterations/s with the real environment: `cdacn train` for `iterations`
// iterations with epsilon 0 (every iteration acts with the network), updates from the 32nd
// transition on, one 1-step evaluation at the end, in a temporary directory. Timed over the
// iterations that update (after the warm-up of one batch); Error unless iterations > that.
std::vector<double> training_rates(const train::TrainConfig& c, std::int64_t iterations,
                                   int repeats);

// Microseconds per greedy action at batch 1 (inference mode), `calls` per repeat.
std::vector<double> act_latency_us(const train::TrainConfig& c, int calls, int repeats);

// Environment steps/s on one thread: step + observe() (render false) or step + the 84x84
// grayscale render (render true), actions from a fixed table of uniform random actions,
// finished episodes reset inside the timed loop.
std::vector<double> env_rates(const std::string& env, bool render, std::int64_t steps, int repeats);

// Replay memory bytes per stored transition at `capacity` (what ReplayMemory::bytes_for
// allocates, divided by capacity).
double replay_bytes_per_transition(const train::TrainConfig& c, std::int64_t capacity);

// The PyTorch-Python reference's result, or why it is not available.
struct Reference {
  bool available = false;
  std::string why;      // when not available
  std::string version;  // torch version it ran with
  std::vector<double> rates;
};
// Parses the reference's JSON line ({"iterations_per_second": [...], "torch": "..."} or
// {"error": "..."}); a malformed line gives available = false with the reason.
Reference parse_reference_output(const std::string& text);
// Runs `python script --observation ... --threads N --iterations N --repeats N`. A missing
// interpreter or script, a failed import or a failed run is reported in Reference::why.
Reference run_reference(const std::string& python, const std::string& script,
                        const train::TrainConfig& c, std::int64_t obs_dim, std::int64_t action_dim,
                        std::int64_t iterations, int repeats);
// The reference can only run the thesis's variants (one critic, hard target copies) in fp32.
bool reference_supports(const train::TrainConfig& c);

// Floating-point operations of one learner iteration (multiply-add = 2), counted from the
// layer shapes the network is built with (nn::layer_shapes): target and online forward
// passes, Q(s, pi(s)) (and dQ/da for G and H), weight gradients of every layer and input
// gradients of all but the first, and the act at batch 1. Elementwise work (activations,
// Adam) is left out: it is under 1% for pixels.
double iteration_flops(const train::TrainConfig& c, std::int64_t obs_dim, std::int64_t action_dim);

// One pass of one layer of the networks, run alone on random data at the minibatch size, in
// the run's layout (channels-last convolutions when run.channels_last), with the kernels
// LibTorch's learner calls: at::convolution / at::convolution_backward, at::linear and mm.
// per_iteration is how often one learner iteration runs that pass, counted as
// iteration_flops() counts (the act at batch 1 is left out), so sum(seconds * per_iteration)
// is the time the iteration would take if it were nothing but its layers, each as fast as
// alone (docs/benchmarks.md, "Per layer").
struct LayerTiming {
  std::string layer;   // "torso.0" (the first torso layer), "actor.1", "critic.0", ...
  std::string kind;    // "conv 8x8/4 4->64", "linear 3136->256"
  std::string pass;    // "forward", "input gradient", "weight gradient"
  double seconds = 0;  // per call: the median over repeats of the mean over `calls`
  double flops = 0;    // per call
  int per_iteration = 0;
};
// Error for calls or repeats < 1. A twin critic (TD3) is not counted, as in iteration_flops.
std::vector<LayerTiming> layer_timings(const train::TrainConfig& c, std::int64_t obs_dim,
                                       std::int64_t action_dim, int calls, int repeats);

// "AMD EPYC, 2 cores" from /proc/cpuinfo and the cores this process may use.
std::string machine_description();

}  // namespace cdacn::bench

// cdacn._learn: training and trained policies for Python (docs/python.md). cdacn.train() runs
// the trainer `cdacn train` runs (train::train / train::resume) with the GIL released; the
// Python callback gets each metrics row, and Ctrl-C (SIGINT, held while the run computes and
// seen through PyErr_CheckSignals between iterations) makes the run write its checkpoint before
// KeyboardInterrupt reaches the caller, as the CLI does. NativePolicy is a finished run's actor,
// pi(s), loaded with its checksum checked.
#include <pthread.h>
#include <signal.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <variant>

#include <pybind11/stl.h>
#include <torch/torch.h>

#include "cli/failure.hpp"
#include "core/error.hpp"
#include "env/registry.hpp"
#include "nn/openmp_signals.hpp"
#include "python/convert.hpp"
#include "train/metrics_columns.hpp"
#include "train/presets.hpp"
#include "train/trainer.hpp"

namespace cdacn::python {
namespace {

// The metrics.csv row as a dict with the file's column names, from its column table
// (train/metrics_columns.hpp), plus timing.csv's wall_seconds.
py::dict row_dict(const train::MetricsRow& r) {
  py::dict d;
  for (const train::MetricsColumn& c : train::metrics_columns())
    std::visit([&](auto v) { d[py::str(std::string(c.name))] = v; }, c.value(r));
  d["wall_seconds"] = r.wall_seconds;
  return d;
}

// SIGINT and SIGTERM held (blocked in this thread, and so in the worker threads it starts)
// while the networks compute, and let through only where none does: at the training loop's
// checks, around the Python callback, after a policy's forward pass. A signal delivered inside
// oneDNN's JIT gemm corrupts the heap (its kernels point rsp into the heap: oneDNN issue 4845;
// docs/training.md, "When a run crashes"); Python's handler sees it once let through. With
// `openmp_threads`, OpenMP's threads, which an earlier torch operation may have made with them
// unblocked, get them blocked for good (nn/openmp_signals.hpp; a parallel region, about 2 us
// with the pool awake): only this thread lets them through.
class StopSignalsHeld {
 public:
  explicit StopSignalsHeld(bool openmp_threads) : stops_(nn::stop_signals()) {
    pthread_sigmask(SIG_BLOCK, &stops_, &before_);
    if (openmp_threads) nn::block_in_openmp_threads(stops_);
  }
  ~StopSignalsHeld() { let_through(); }
  StopSignalsHeld(const StopSignalsHeld&) = delete;
  StopSignalsHeld& operator=(const StopSignalsHeld&) = delete;
  void let_through() const { pthread_sigmask(SIG_SETMASK, &before_, nullptr); }
  void hold() const { pthread_sigmask(SIG_BLOCK, &stops_, nullptr); }
  // A pending stop signal is delivered now, to Python's handler (or its default action).
  void deliver_pending() const {
    sigset_t pending;
    sigpending(&pending);
    if (sigismember(&pending, SIGINT) || sigismember(&pending, SIGTERM)) {
      let_through();
      hold();
    }
  }

 private:
  sigset_t stops_{}, before_{};
};

py::dict run_training(const std::string& preset, const std::string& config,
                      const Overrides& overrides, const std::string& out, const std::string& resume,
                      py::object callback) {
  // A Python exception raised inside the run (the callback's, or KeyboardInterrupt): the run
  // stops at the next iteration with a checkpoint, then the exception goes on to the caller.
  std::optional<py::error_already_set> raised;
  const StopSignalsHeld held(/*openmp_threads=*/true);
  train::TrainHooks hooks;
  hooks.on_eval = [&](const train::MetricsRow& r) {
    if (callback.is_none() || raised) return;
    py::gil_scoped_acquire gil;
    held.let_through();  // Ctrl-C interrupts a callback as it would any Python code
    try {
      callback(row_dict(r));
    } catch (py::error_already_set& e) {
      raised.emplace(std::move(e));
    }
    held.hold();
  };
  hooks.interrupt_requested = [&] {
    if (raised) return true;
    held.deliver_pending();
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() == 0) return false;
    raised.emplace();  // fetches the exception the signal handler raised
    return true;
  };
  hooks.stop_requested = [&](std::int64_t) { return hooks.interrupt_requested(); };
  train::TrainOutcome outcome;
  if (resume.empty()) {
    const train::TrainConfig cfg = train::resolve_config(preset, config, overrides);
    py::gil_scoped_release released;
    outcome = train::train(cfg, out, hooks);
  } else {
    py::gil_scoped_release released;
    outcome = train::resume(resume, hooks);
  }
  if (raised) throw std::move(*raised);
  py::dict d;
  d["finished"] = outcome.finished;
  d["iterations"] = outcome.iterations;
  d["already_finished"] = outcome.already_finished;
  return d;
}

// A finished run's greedy policy pi(s) and critic Q(s, pi(s)).
class NativePolicy {
 public:
  explicit NativePolicy(const std::string& run_dir) : run_(train::load_run(run_dir)) {
    spec_ = env::env_spec(run_.config.run.env, run_.config.env_settings);
  }
  const train::TrainConfig& config() const { return run_.config; }
  bool pixels() const { return run_.config.pixels(); }
  bool bf16() const { return run_.config.learner.precision == agent::Precision::BF16; }
  int frames() const { return static_cast<int>(run_.config.net.frames); }

  // obs: one observation (state (D,) or pixels (k, 84, 84) uint8) or a batch of them.
  // Returns the actions as float32, (A,) or (B, A), and the values, () or (B,).
  std::pair<py::array, py::array> evaluate(py::handle obs) {
    const std::vector<py::ssize_t> one =
        pixels() ? std::vector<py::ssize_t>{frames(), env::kPixelSize, env::kPixelSize}
                 : std::vector<py::ssize_t>{static_cast<py::ssize_t>(spec_.observation.size())};
    py::array a = py::array::ensure(obs);
    if (!a) {
      PyErr_Clear();
      throw Error("observation is not an array");
    }
    const std::vector<py::ssize_t> shape(a.shape(), a.shape() + a.ndim());
    const bool batched = shape.size() == one.size() + 1;
    std::vector<py::ssize_t> want = one;
    if (batched) want.insert(want.begin(), shape[0]);
    if (shape != want || (batched && shape[0] < 1))
      throw Error("observation has shape " + shape_text(shape) + ", expected " + shape_text(one) +
                  " or a batch of them, (B, ...)");
    const char kind = a.dtype().kind();
    torch::Tensor input;
    py::array keep;  // holds the buffer the tensor views
    std::vector<std::int64_t> sizes(want.begin(), want.end());
    if (!batched) sizes.insert(sizes.begin(), 1);
    if (pixels()) {
      if (kind != 'u' || a.dtype().itemsize() != 1)
        throw Error("pixel observations are uint8 frames (got dtype " +
                    std::string(py::str(a.dtype())) + ")");
      keep = py::array_t<std::uint8_t, py::array::c_style>::ensure(a);
      input = torch::from_blob(const_cast<void*>(keep.data()), sizes, torch::kUInt8);
    } else {
      if (kind != 'f' && kind != 'i' && kind != 'u')
        throw Error("observation has dtype " + std::string(py::str(a.dtype())) +
                    ", expected real numbers");
      keep = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
      const float* p = static_cast<const float*>(keep.data());
      for (py::ssize_t i = 0; i < keep.size(); ++i)
        if (!std::isfinite(p[i])) throw Error("observation holds a NaN or an infinity");
      input = torch::from_blob(const_cast<void*>(keep.data()), sizes, torch::kFloat32);
    }
    agent::Learner::Evaluation e;
    {
      // A Ctrl-C during the forward pass arrives after it. Only LibTorch's convolutions (pixels)
      // and bf16 products run oneDNN's JIT code here; a state fp32 network's forward is
      // OpenBLAS's and ATen's own kernels, so its calls skip the parallel region.
      const StopSignalsHeld held(/*openmp_threads=*/pixels() || bf16());
      py::gil_scoped_release released;
      e = run_.learner->act_and_value(input);
    }
    const torch::Tensor action = e.action.to(torch::kFloat32).contiguous();
    const torch::Tensor q = e.q.to(torch::kFloat32).reshape({-1}).contiguous();
    const auto a_dim = static_cast<py::ssize_t>(spec_.action_dim);
    const auto b = static_cast<py::ssize_t>(batched ? shape[0] : 1);
    py::array_t<float> actions =
        batched ? py::array_t<float>({b, a_dim}) : py::array_t<float>(a_dim);
    std::memcpy(actions.mutable_data(), action.data_ptr<float>(), sizeof(float) * b * a_dim);
    py::array_t<float> values =
        batched ? py::array_t<float>(b) : py::array_t<float>(std::vector<py::ssize_t>{});
    std::memcpy(values.mutable_data(), q.data_ptr<float>(), sizeof(float) * b);
    return {std::move(actions), std::move(values)};
  }

 private:
  train::LoadedRun run_;
  env::EnvSpec spec_;
};

}  // namespace

PYBIND11_MODULE(_learn, m) {
  m.doc() = "cdacn's trainer and policies (native part; use the cdacn package)";
  register_errors();
  // LibTorch's errors: one line, without the C++ backtrace (the CLI's wording).
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const c10::Error& e) {
      const std::string message = cli::failure_message(e);
      PyErr_SetString(
          message.rfind("out of memory", 0) == 0 ? PyExc_MemoryError : PyExc_RuntimeError,
          message.c_str());
    }
  });

  m.def("preset_names", &train::preset_names);
  m.def("resolved_config",
        [](const std::string& preset, const std::string& config, const Overrides& overrides) {
          return train::resolve_config(preset, config, overrides).to_toml();
        });
  m.def("train", &run_training, py::arg("preset"), py::arg("config"), py::arg("overrides"),
        py::arg("out"), py::arg("resume"), py::arg("callback"));

  py::class_<NativePolicy>(m, "NativePolicy")
      .def(py::init<const std::string&>(), py::arg("run_dir"))
      .def("evaluate", &NativePolicy::evaluate)
      .def_property_readonly("env", [](const NativePolicy& p) { return p.config().run.env; })
      .def_property_readonly("observation",
                             [](const NativePolicy& p) { return p.pixels() ? "pixels" : "state"; })
      .def_property_readonly("frames", &NativePolicy::frames)
      .def_property_readonly("env_settings",
                             [](const NativePolicy& p) { return p.config().env_settings; })
      .def_property_readonly("variant",
                             [](const NativePolicy& p) { return p.config().variant().to_string(); })
      .def_property_readonly("config_toml",
                             [](const NativePolicy& p) { return p.config().to_toml(); });
}

}  // namespace cdacn::python

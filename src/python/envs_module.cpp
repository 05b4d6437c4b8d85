// cdacn._envs: the environments for Python (docs/python.md). The Gymnasium-shaped classes are
// in python/cdacn/*.py; this module gives them the native objects: NativeEnv and VectorEnv,
// their specs as dicts, observations as fresh numpy arrays, and a timing loop for the bench.
#include <algorithm>
#include <chrono>
#include <cstring>
#include <variant>

#include <pybind11/stl.h>

#include "core/error.hpp"
#include "core/rng.hpp"
#include "env/registry.hpp"
#include "python/convert.hpp"
#include "python/native_env.hpp"
#include "python/vector_env.hpp"
#include "train/metrics_columns.hpp"

namespace cdacn::python {
namespace {

bool is_pixels(const std::string& observation) {
  if (observation == "pixels") return true;
  if (observation == "state") return false;
  throw Error("observation must be 'state' or 'pixels' (got '" + observation + "')");
}

py::dict spec_dict(const env::EnvSpec& s) {
  py::dict d;
  d["name"] = s.name;
  d["observation_low"] = s.observation.low;
  d["observation_high"] = s.observation.high;
  d["observation_names"] = s.observation_names;
  d["action_dim"] = s.action_dim;
  d["max_episode_steps"] = s.max_episode_steps;
  d["physical_state_names"] = s.physical_state_names;
  d["rgb_width"] = s.rgb_width;
  d["rgb_height"] = s.rgb_height;
  d["config"] = s.config.dump();
  return d;
}

// Shape of one observation: (frames, 84, 84) or (state size,).
std::vector<py::ssize_t> observation_shape(const NativeEnv& e) {
  if (e.pixels()) return {e.frames(), env::kPixelSize, env::kPixelSize};
  return {static_cast<py::ssize_t>(e.observation_size())};
}

py::array observation(const NativeEnv& e) {
  const std::size_t n = e.observation_size();
  if (e.pixels()) {
    py::array_t<std::uint8_t> a(observation_shape(e));
    e.observe(std::span<std::uint8_t>(a.mutable_data(), n));
    return a;
  }
  py::array_t<float> a(observation_shape(e));
  e.observe(std::span<float>(a.mutable_data(), n));
  return a;
}

template <class T>
py::array batch_copy(std::span<const T> data, std::vector<py::ssize_t> shape) {
  py::array_t<T> a(shape);
  std::memcpy(a.mutable_data(), data.data(), data.size_bytes());
  return a;
}

py::array bool_copy(std::span<const std::uint8_t> flags) {
  py::array_t<bool> a(static_cast<py::ssize_t>(flags.size()));
  bool* out = a.mutable_data();
  for (std::size_t i = 0; i < flags.size(); ++i) out[i] = flags[i] != 0;
  return a;
}

py::array image(const render::RgbImage& img) {
  py::array_t<std::uint8_t> a({img.height, img.width, 3});
  std::memcpy(a.mutable_data(), img.data.data(), img.data.size());
  return a;
}

// --- NativeEnv ---------------------------------------------------------------------------

py::tuple step(NativeEnv& e, py::handle action) {
  const auto a = real_array(action, {e.spec().action_dim}, "action");
  const env::StepResult r = e.step(std::span<const double>(a.data(), a.size()));
  return py::make_tuple(observation(e), r.reward, r.terminated, r.truncated, py::dict());
}

// The environment checks the length; any 1-D array-like of reals gets that far.
void set_state(NativeEnv& e, py::handle state) {
  const py::array a = py::array::ensure(state);
  const py::ssize_t n = a && a.ndim() == 1
                            ? a.shape(0)
                            : static_cast<py::ssize_t>(e.spec().physical_state_names.size());
  const auto values = real_array(state, {n}, "state");
  e.set_physical_state(std::span<const double>(values.data(), values.size()));
}

// pickle and copy.deepcopy: the constructor's arguments and NativeEnv::Snapshot, as plain
// Python values. A version first, so that a changed layout is refused with a message.
constexpr int kPickleVersion = 1;

py::tuple pickled(const NativeEnv& e) {
  const NativeEnv::Snapshot s = e.snapshot();
  py::list rng;
  for (const std::uint64_t w : s.rng) rng.append(w);
  const py::bytes frames(reinterpret_cast<const char*>(s.frames.data()), s.frames.size());
  return py::make_tuple(
      kPickleVersion, e.name(), e.pixels() ? "pixels" : "state", e.pixels() ? e.frames() : 4,
      e.settings(),
      py::make_tuple(s.started, s.seeded, s.closed, s.over, s.state_set_by_hand, s.elapsed,
                     s.time_limit, rng, s.physical_state, frames, s.head));
}

std::unique_ptr<NativeEnv> unpickled(const py::tuple& t) {
  if (t.size() != 6 || t[0].cast<int>() != kPickleVersion)
    throw Error("NativeEnv: not a pickled environment of this cdacn version");
  auto e =
      std::make_unique<NativeEnv>(t[1].cast<std::string>(), is_pixels(t[2].cast<std::string>()),
                                  t[3].cast<int>(), t[4].cast<Overrides>());
  const auto u = t[5].cast<py::tuple>();
  NativeEnv::Snapshot s;
  s.started = u[0].cast<bool>();
  s.seeded = u[1].cast<bool>();
  s.closed = u[2].cast<bool>();
  s.over = u[3].cast<bool>();
  s.state_set_by_hand = u[4].cast<bool>();
  s.elapsed = u[5].cast<std::int64_t>();
  s.time_limit = u[6].cast<std::int64_t>();
  const auto rng = u[7].cast<std::vector<std::uint64_t>>();
  if (rng.size() != s.rng.size()) throw Error("NativeEnv: a pickled RNG state has 4 words");
  std::copy(rng.begin(), rng.end(), s.rng.begin());
  s.physical_state = u[8].cast<std::vector<double>>();
  const std::string frames = u[9].cast<std::string>();
  s.frames.assign(frames.begin(), frames.end());
  s.head = u[10].cast<int>();
  e->restore(s);
  return e;
}

// --- VectorEnv ---------------------------------------------------------------------------

Autoreset autoreset_of(const std::string& mode) {
  if (mode == "next_step") return Autoreset::NextStep;
  if (mode == "same_step") return Autoreset::SameStep;
  if (mode == "disabled") return Autoreset::Disabled;
  throw Error("autoreset_mode must be 'next_step', 'same_step' or 'disabled' (got '" + mode + "')");
}

std::vector<py::ssize_t> batch_shape(const VectorEnv& v) {
  std::vector<py::ssize_t> shape = observation_shape(v.env(0));
  shape.insert(shape.begin(), v.size());
  return shape;
}

py::array batch_observations(const VectorEnv& v, bool final_rows) {
  if (v.pixels())
    return batch_copy(final_rows ? v.final_pixel_observations() : v.pixel_observations(),
                      batch_shape(v));
  return batch_copy(final_rows ? v.final_state_observations() : v.state_observations(),
                    batch_shape(v));
}

// reset(seed=None | int | sequence): an int s seeds environment i with s + i (Gymnasium's rule).
std::vector<std::optional<std::uint64_t>> vector_seeds(const VectorEnv& v, py::handle seed) {
  std::vector<std::optional<std::uint64_t>> seeds;
  if (seed.is_none()) return seeds;
  if (PyIndex_Check(seed.ptr()) || PyBool_Check(seed.ptr())) {
    const std::uint64_t s = *seed_from(seed);
    if (s > UINT64_MAX - static_cast<std::uint64_t>(v.size() - 1))
      throw Error("seed " + std::to_string(s) + " + " + std::to_string(v.size() - 1) +
                  " is beyond 2**64 - 1");
    for (int i = 0; i < v.size(); ++i) seeds.push_back(s + static_cast<std::uint64_t>(i));
    return seeds;
  }
  if (!py::isinstance<py::sequence>(seed) || py::isinstance<py::str>(seed))
    throw Error("seed must be None, an integer or a sequence of num_envs integers or None");
  int i = 0;
  for (py::handle s : py::reinterpret_borrow<py::sequence>(seed))
    seeds.push_back(seed_from(s, "seed[" + std::to_string(i++) + "]"));
  if (seeds.size() != static_cast<std::size_t>(v.size()))
    throw Error("seed holds " + std::to_string(seeds.size()) + " entries for " +
                std::to_string(v.size()) + " environments");
  return seeds;
}

// One call at a time per vector env (VectorEnv::calls): a second thread's call waits for the
// first. The wait happens with the GIL released, so the first call can take the GIL back to
// build its arrays while the second waits.
std::unique_lock<std::mutex> one_call_at_a_time(VectorEnv& v) {
  py::gil_scoped_release released;
  return std::unique_lock<std::mutex>(v.calls());
}

py::tuple vector_step(VectorEnv& v, py::handle actions) {
  const auto serialised = one_call_at_a_time(v);
  const auto a = real_array(actions, {v.size(), v.action_dim()}, "actions");
  {
    py::gil_scoped_release released;
    v.step(std::span<const double>(a.data(), a.size()));
  }
  py::dict infos;
  const auto ended = v.ended();
  if (std::find(ended.begin(), ended.end(), 1) != ended.end()) {
    // Gymnasium's same-step layout (VectorEnv._add_info): final_obs an object array holding
    // None where no episode ended; final_info the vector-info dict of the ending steps' infos,
    // which are empty, so a dict without keys; each with its mask.
    const py::array final_rows = batch_observations(v, true);
    const py::object numpy = py::module_::import("numpy");
    py::object final_obs = numpy.attr("full")(v.size(), py::none(), py::arg("dtype") = "O");
    for (int i = 0; i < v.size(); ++i)
      if (ended[static_cast<std::size_t>(i)])
        final_obs.attr("__setitem__")(i, final_rows[py::int_(i)].attr("copy")());
    infos["final_obs"] = final_obs;
    infos["_final_obs"] = bool_copy(ended);
    infos["final_info"] = py::dict();
    infos["_final_info"] = bool_copy(ended);
  }
  return py::make_tuple(batch_observations(v, false), batch_copy(v.rewards(), {v.size()}),
                        bool_copy(v.terminated()), bool_copy(v.truncated()), infos);
}

// Seconds for `steps` steps of one environment with uniform random actions, in C++ alone
// (the bench's "the environment itself" figure).
double time_steps(const std::string& name, const std::string& observation, std::int64_t steps,
                  std::uint64_t seed) {
  if (steps < 1) throw Error("steps must be at least 1");
  NativeEnv e(name, is_pixels(observation), 4, {});
  Rng rng(seed);
  std::vector<double> action(static_cast<std::size_t>(e.spec().action_dim));
  std::vector<float> state(e.pixels() ? 0 : e.observation_size());
  std::vector<std::uint8_t> frames(e.pixels() ? e.observation_size() : 0);
  e.reset(seed);
  const auto start = std::chrono::steady_clock::now();
  for (std::int64_t t = 0; t < steps; ++t) {
    if (e.episode_over()) e.reset(std::nullopt);
    for (auto& a : action) a = rng.uniform(-1, 1);
    e.step(action);
    if (e.pixels())
      e.observe(std::span<std::uint8_t>(frames));
    else
      e.observe(std::span<float>(state));
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The registry's environments: name, description and settings.
py::list registered_list() {
  py::list out;
  for (const auto& info : env::registered_envs()) {
    py::dict d;
    d["name"] = info.name;
    d["description"] = info.description;
    d["settings"] = info.describe_settings();
    out.append(d);
  }
  return out;
}

// metrics.csv's column table (train/metrics_columns.hpp): the names, in file order, that a
// training callback's dict and read_metrics use, with their meaning and kind.
py::list metrics_column_list() {
  py::list out;
  for (const train::MetricsColumn& c : train::metrics_columns()) {
    py::dict d;
    d["name"] = std::string(c.name);
    d["meaning"] = std::string(c.meaning);
    d["integer"] = std::holds_alternative<std::int64_t>(c.value(train::MetricsRow{}));
    d["since_layout"] = static_cast<int>(c.since);
    out.append(d);
  }
  return out;
}

void bind_native_env(py::module_& m) {
  py::class_<NativeEnv>(m, "NativeEnv")
      .def(py::init([](const std::string& name, const std::string& observation, int frames,
                       const Overrides& settings) {
             return std::make_unique<NativeEnv>(name, is_pixels(observation), frames, settings);
           }),
           py::arg("name"), py::arg("observation"), py::arg("frames"), py::arg("settings"))
      .def("spec", [](const NativeEnv& e) { return spec_dict(e.spec()); })
      .def_property_readonly("observation_shape", &observation_shape)
      .def(
          "reset",
          [](NativeEnv& e, py::handle seed) {
            e.reset(seed_from(seed));
            return observation(e);
          },
          py::arg("seed") = py::none())
      .def("step", &step)
      .def("observation", &observation)
      .def("physical_state", &NativeEnv::physical_state)
      .def("set_physical_state", &set_state)
      .def("render_rgb", [](const NativeEnv& e) { return image(e.render_rgb()); })
      .def_property_readonly("elapsed_steps", &NativeEnv::elapsed_steps)
      .def_property_readonly("episode_over", &NativeEnv::episode_over)
      .def_property_readonly("closed", &NativeEnv::closed)
      .def_property("time_limit", &NativeEnv::time_limit, &NativeEnv::set_time_limit)
      .def("close", &NativeEnv::close)
      .def(py::pickle(&pickled, &unpickled));
}

void bind_vector_env(py::module_& m) {
  py::class_<VectorEnv>(m, "NativeVectorEnv")
      .def(py::init([](const std::string& name, int num_envs, const std::string& observation,
                       int frames, const Overrides& settings, int threads,
                       const std::string& autoreset) {
             return std::make_unique<VectorEnv>(name, num_envs, is_pixels(observation), frames,
                                                settings, threads, autoreset_of(autoreset));
           }),
           py::arg("name"), py::arg("num_envs"), py::arg("observation"), py::arg("frames"),
           py::arg("settings"), py::arg("threads"), py::arg("autoreset_mode"))
      .def_property_readonly("num_envs", &VectorEnv::size)
      .def_property_readonly("threads", &VectorEnv::threads)
      .def("spec", [](const VectorEnv& v) { return spec_dict(v.env(0).spec()); })
      .def_property_readonly("observation_shape",
                             [](const VectorEnv& v) { return observation_shape(v.env(0)); })
      .def(
          "reset",
          [](VectorEnv& v, py::handle seed, const std::vector<bool>& mask) {
            const auto serialised = one_call_at_a_time(v);
            const auto seeds = vector_seeds(v, seed);
            const std::vector<std::uint8_t> flags(mask.begin(), mask.end());
            {
              py::gil_scoped_release released;
              v.reset(seeds, flags);
            }
            return batch_observations(v, false);
          },
          py::arg("seed") = py::none(), py::arg("mask") = std::vector<bool>())
      .def("step", &vector_step)
      .def("render_rgb",
           [](VectorEnv& v) {
             const auto serialised = one_call_at_a_time(v);
             py::list frames;
             for (int i = 0; i < v.size(); ++i) frames.append(image(v.env(i).render_rgb()));
             return py::tuple(frames);
           })
      .def("set_time_limit",
           [](VectorEnv& v, std::int64_t steps) {
             const auto serialised = one_call_at_a_time(v);
             v.set_time_limit(steps);
           })
      .def("close", [](VectorEnv& v) {
        const auto serialised = one_call_at_a_time(v);
        v.close();
      });
}

}  // namespace

PYBIND11_MODULE(_envs, m) {
  m.doc() = "cdacn's environments (native part; use the cdacn package)";
  register_errors();

  m.def("registered", &registered_list);
  m.def("spec", [](const std::string& name, const Overrides& settings) {
    return spec_dict(env::env_spec(name, settings));
  });
  m.def("metrics_columns", &metrics_column_list);
  m.def("time_steps", &time_steps, py::arg("name"), py::arg("observation"), py::arg("steps"),
        py::arg("seed") = 0);

  bind_native_env(m);
  bind_vector_env(m);
}

}  // namespace cdacn::python

#include "video/policy.hpp"

#include <algorithm>
#include <memory>

#include "core/error.hpp"
#include "core/rng.hpp"

namespace cdacn::video {

Policy make_policy(const std::string& name, const env::EnvInfo& info, const env::Env& env,
                   std::uint64_t seed) {
  if (name == "scripted") return info.make_controller(env);
  if (name == "zero")
    return [](const env::Env&, std::span<double> a) { std::fill(a.begin(), a.end(), 0.0); };
  if (name == "random") {
    // A separate stream (the constant decorrelates it from the env's reset(seed) stream).
    auto rng = std::make_shared<Rng>(seed ^ 0x6a09e667f3bcc909ULL);
    return [rng](const env::Env&, std::span<double> a) {
      for (auto& x : a) x = rng->uniform(-1.0, 1.0);
    };
  }
  throw Error("unknown policy '" + name + "' (known: scripted, random, zero)");
}

}  // namespace cdacn::video

// agent::Variant: the one text name of a run's variant (docs/report.md) and its exact inverse.
// Every combination round-trips, hand-written names for the thesis variants and the
// references, and every text that is not a name is rejected (links only cdacn_core).
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "agent/variant.hpp"
#include "core/error.hpp"

namespace cdacn::agent {
namespace {

std::vector<Variant> every_variant() {
  std::vector<Variant> out;
  for (Algorithm a : {Algorithm::Thesis, Algorithm::DDPG, Algorithm::TD3})
    for (bool consolidated : {false, true})
      for (ActorRule r : {ActorRule::Sample, ActorRule::TemporalDifference, ActorRule::Gradient,
                          ActorRule::Hybrid})
        for (bool summed : {false, true}) out.push_back({a, consolidated, r, summed});
  return out;
}

TEST(Variant, EveryCombinationRoundTripsUnderItsOwnName) {
  const std::vector<Variant> all = every_variant();
  ASSERT_EQ(all.size(), 3u * 2u * 4u * 2u);
  std::set<std::string> names;
  for (const Variant& v : all) {
    const std::string name = v.to_string();
    SCOPED_TRACE(name);
    EXPECT_EQ(Variant::parse(name), v);
    ASSERT_TRUE(Variant::try_parse(name).has_value());
    EXPECT_EQ(*Variant::try_parse(name), v);
    names.insert(name);
  }
  EXPECT_EQ(names.size(), all.size());  // no two variants share a name
}

TEST(Variant, DefaultIsTheThesisConsolidatedGradientRule) {
  EXPECT_EQ(Variant{}.to_string(), "C-DACN-G");
}

TEST(Variant, NamesFollowTheThesisAndThePapers) {
  const struct {
    Variant v;
    const char* name;
  } cases[] = {
      {{Algorithm::Thesis, true, ActorRule::Gradient, false}, "C-DACN-G"},
      {{Algorithm::Thesis, true, ActorRule::Sample, false}, "C-DACN-S"},
      {{Algorithm::Thesis, true, ActorRule::TemporalDifference, false}, "C-DACN-TD"},
      {{Algorithm::Thesis, false, ActorRule::TemporalDifference, false}, "DACN-TD"},
      {{Algorithm::Thesis, false, ActorRule::Hybrid, false}, "DACN-H"},
      {{Algorithm::Thesis, true, ActorRule::Hybrid, true}, "C-DACN-H-summed"},
      {{Algorithm::Thesis, false, ActorRule::Sample, true}, "DACN-S-summed"},
      {{Algorithm::DDPG, false, ActorRule::Gradient, false}, "DDPG"},
      {{Algorithm::TD3, false, ActorRule::Gradient, false}, "TD3"},
      {{Algorithm::DDPG, true, ActorRule::Gradient, false}, "C-DDPG"},
      {{Algorithm::TD3, true, ActorRule::Sample, false}, "C-TD3-S"},
      {{Algorithm::DDPG, false, ActorRule::Hybrid, false}, "DDPG-H"},
      {{Algorithm::TD3, false, ActorRule::TemporalDifference, true}, "TD3-TD-summed"},
      {{Algorithm::DDPG, true, ActorRule::Gradient, true}, "C-DDPG-summed"},
  };
  for (const auto& c : cases) {
    EXPECT_EQ(c.v.to_string(), c.name);
    EXPECT_EQ(Variant::parse(c.name), c.v) << c.name;
  }
}

TEST(Variant, TextThatIsNotANameIsRejected) {
  for (const char* bad : {"",
                          "C-DACN",
                          "DACN-",
                          "C-DACN-",
                          "C-DACN-summed",
                          "DACN-summed",
                          "C-DACN-X",
                          "DACN-g",
                          "c-dacn-g",
                          "C-DACN-G-",
                          "C-DACN-G-summed-summed",
                          "C-DACN-Gsummed",
                          "C-DACN-G ",
                          " C-DACN-G",
                          "C-C-DACN-G",
                          "C-",
                          "-summed",
                          "DACN-G-S",
                          "DDPG-G",
                          "TD3-G",
                          "C-TD3-G-summed",
                          "DDPG-",
                          "DDPG-X",
                          "DDPGS",
                          "DDPG-S-G",
                          "TD3-DACN-G",
                          "SAC",
                          "A2C",
                          "ddpg",
                          "DACN-DDPG",
                          "C-DACN-TD3"}) {
    SCOPED_TRACE(std::string("'") + bad + "'");
    EXPECT_FALSE(Variant::try_parse(bad).has_value());
    try {
      Variant::parse(bad);
      ADD_FAILURE() << "no Error";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(std::string("'") + bad + "'"), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
  }
}

}  // namespace
}  // namespace cdacn::agent

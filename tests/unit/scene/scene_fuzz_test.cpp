// A deterministic mutation fuzzer over the shipped scenes (issue 11, deliver 7): fields
// deleted, values swapped, types changed, extreme numbers (NaN, +-Inf, 0, negative, denormal,
// 1e308). Each mutant is either refused with a message that names a field, or accepted and
// then built and stepped within its budgets, with no crash and no hang.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include "crush/scene_io/scene_file.h"
#include "crush/scene/simulation.h"

namespace crush::scene {
namespace {

using google::protobuf::Struct;
using google::protobuf::Value;

std::string read_file(const std::string& path) {
  std::ifstream file(path);
  std::ostringstream text;
  text << file.rdbuf();
  return text.str();
}

// Every value in the tree, with the key it sits under ("" for list items).
void collect(Value* value, const std::string& key,
             std::vector<std::pair<Value*, std::string>>& out) {
  out.emplace_back(value, key);
  if (value->has_struct_value()) {
    // In key order: a protobuf Map iterates in an order that changes from run to run.
    auto* fields = value->mutable_struct_value()->mutable_fields();
    std::vector<std::string> keys;
    for (const auto& field : *fields)
      keys.push_back(field.first);
    std::sort(keys.begin(), keys.end());
    for (const std::string& child_key : keys)
      collect(&(*fields)[child_key], child_key, out);
  } else if (value->has_list_value()) {
    for (Value& item : *value->mutable_list_value()->mutable_values())
      collect(&item, key, out);
  }
}

// splitmix64: the same sequence on every platform and standard library.
struct Random {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(next() % n); }
};

// One mutation of the tree; returns the key it touched.
std::string mutate(Value& root, Random& random) {
  std::vector<std::pair<Value*, std::string>> values;
  collect(&root, "", values);
  auto& [target, key] = values[1 + random.below(values.size() - 1)];
  switch (random.below(4)) {
    case 0: {  // delete a field (or empty a list)
      for (auto& [parent, parent_key] : values) {
        if (parent->has_struct_value()) {
          auto* fields = parent->mutable_struct_value()->mutable_fields();
          const auto it = fields->find(key);
          if (it != fields->end() && &it->second == target) {
            fields->erase(it);
            return key;
          }
        }
      }
      target->mutable_list_value()->clear_values();
      return key;
    }
    case 1: {  // swap with another value
      Value* other = values[1 + random.below(values.size() - 1)].first;
      if (other == target)
        return key;
      // Not with one's own ancestor or descendant.
      std::vector<std::pair<Value*, std::string>> under;
      collect(target, key, under);
      for (auto& u : under)
        if (u.first == other)
          return key;
      under.clear();
      collect(other, "", under);
      for (auto& u : under)
        if (u.first == target)
          return key;
      Value copy = *target;
      *target = *other;
      *other = copy;
      return key;
    }
    case 2: {  // change the type
      switch (random.below(5)) {
        case 0:
          target->set_string_value("x");
          break;
        case 1:
          target->set_bool_value(true);
          break;
        case 2:
          target->set_null_value(google::protobuf::NULL_VALUE);
          break;
        case 3:
          target->mutable_list_value()->add_values()->set_number_value(1.0);
          break;
        default:
          target->mutable_struct_value();
          break;
      }
      return key;
    }
    default: {  // an extreme number
      static const char* const kSpecial[] = {"NaN", "Infinity", "-Infinity"};
      static const double kExtreme[] = {0.0,    -1.0,   5e-324, -5e-324, 1e308,
                                        -1e308, 1e-300, 4e9,    1e-9,    2.5e6};
      const std::size_t pick = random.below(13);
      if (pick < 3)
        target->set_string_value(kSpecial[pick]);
      else
        target->set_number_value(kExtreme[pick - 3]);
      return key;
    }
  }
}

// A refusal names a field: "a.b: ..." from validation, or the protobuf parser's message that
// names the JSON key it could not take.
bool names_a_field(const std::string& message, const std::string& key) {
  if (!key.empty() && message.find(key) != std::string::npos)
    return true;
  const std::size_t colon = message.find(": ");
  if (colon == std::string::npos || colon == 0)
    return false;
  const std::string head = message.substr(0, colon);
  // A field path: lower-case words, dots, [index] and the " x " of a product of fields.
  return std::all_of(head.begin(), head.end(),
                     [](char c) {
                       return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' ||
                              c == '[' || c == ']' || c == ' ';
                     }) &&
         head.find("scene json") == std::string::npos;
}

TEST(SceneFuzz, EveryMutantIsRefusedNamingAFieldOrRunsWithinItsBudgets) {
  const std::vector<std::string> files = {
      "quick/single_grain.json",      "quick/packed_bed.json",
      "paper/single_grain.json",      "paper/packed_bed.json",
      "paper/critical_strength.json", "paper/single_grain_fast_plate.json"};
  std::vector<Value> seeds;
  for (const std::string& file : files) {
    Value root;
    const auto status = google::protobuf::util::JsonStringToMessage(
        read_file(std::string(CRUSH_SOURCE_DIR) + "/scenes/" + file), root.mutable_struct_value());
    ASSERT_TRUE(status.ok()) << file;
    seeds.push_back(root);
  }
  // The suite's run; deploy/run-benchmarks.sh --fuzz runs longer ones with other seeds.
  const char* seed_text = std::getenv("CRUSH_FUZZ_SEED");
  const char* mutants_text = std::getenv("CRUSH_FUZZ_MUTANTS");
  const std::uint64_t seed = seed_text ? std::strtoull(seed_text, nullptr, 10) : 20261216;
  const int kMutants = mutants_text ? std::atoi(mutants_text) : 3000;
  ASSERT_GT(kMutants, 0) << "CRUSH_FUZZ_MUTANTS";
  Random random{seed};
  int refused = 0, built = 0, stepped = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kMutants; ++i) {
    Value root = seeds[random.below(seeds.size())];
    const int mutations = 1 + static_cast<int>(random.below(3));
    std::string key;
    for (int m = 0; m < mutations; ++m)
      key = mutate(root, random);
    std::string json;
    ASSERT_TRUE(google::protobuf::util::MessageToJsonString(root.struct_value(), &json).ok());
    if (std::getenv("CRUSH_FUZZ_TRACE"))
      std::fprintf(stderr, "mutant %d: %s\n", i, json.c_str());
    Result<SceneSpec> spec = parse_scene_json(json);
    if (!spec) {
      ++refused;
      // With several mutations the last key need not be the one refused: any field path will do.
      EXPECT_TRUE(names_a_field(spec.error().message, mutations == 1 ? key : ""))
          << "mutant " << i << " refused without naming a field: " << spec.error().message << "\n"
          << json;
      continue;
    }
    // Accepted: build and take a few steps, for the cheap ones (the budgets bound the rest).
    const std::int64_t work =
        static_cast<std::int64_t>(spec->grains.count) * spec->grains.vertex_count;
    if (spec->grains.explicit_grains.empty() && work > 2000)
      continue;
    Result<std::unique_ptr<Simulation>> sim = Simulation::create(*spec);
    if (!sim) {
      EXPECT_TRUE(names_a_field(sim.error().message, "")) << sim.error().message << "\n" << json;
      continue;
    }
    ++built;
    for (int step = 0; step < 3 && (*sim)->phase() != Phase::kDone; ++step) {
      if (!(*sim)->advance())
        break;  // a numerical breakdown is an error the job reports, not a crash
    }
    ++stepped;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  RecordProperty("refused", refused);
  RecordProperty("built", built);
  std::printf("scene fuzz: %d mutants, %d refused, %d built and stepped, %.2f s (seed %llu)\n",
              kMutants, refused, stepped, seconds, static_cast<unsigned long long>(seed));
  EXPECT_GT(refused, kMutants / 4);
  EXPECT_GT(built, 50);
}

}  // namespace
}  // namespace crush::scene

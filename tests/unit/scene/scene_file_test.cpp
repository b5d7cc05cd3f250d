// Scene files: every kind of bad input gets its own message naming the field.
#include "crush/scene_io/scene_file.h"

#include <string>

#include <gtest/gtest.h>

namespace crush::scene {
namespace {

constexpr const char* kValid = R"({
  "grains": {"count": 1, "radius": 0.025, "vertexCount": 20},
  "fracture": {},
  "container": {"cylinderRadius": 0.125},
  "loading": {"displacementRate": 0.01, "stop": {"strain": 0.5}}
})";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

void expect_rejected(const std::string& json, const std::string& needle) {
  Result<SceneSpec> scene = parse_scene_json(json);
  ASSERT_FALSE(scene.ok()) << "accepted: " << json;
  EXPECT_EQ(scene.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(scene.error().message.find(needle), std::string::npos)
      << "message: " << scene.error().message << "\nexpected to contain: " << needle;
}

TEST(SceneFile, AValidSceneGetsTheDocumentedDefaults) {
  Result<SceneSpec> scene = parse_scene_json(kValid);
  ASSERT_TRUE(scene.ok()) << scene.error().message;
  EXPECT_DOUBLE_EQ(scene->grains.ratio_b, 0.9);
  EXPECT_DOUBLE_EQ(scene->material.density, 2500.0);
  ASSERT_TRUE(scene->fracture.has_value());
  EXPECT_DOUBLE_EQ(scene->fracture->compressive_strength, 20e6);
  EXPECT_EQ(scene->fracture->branch_vector, fracture::BranchVector::kCentreToCentre);
  EXPECT_DOUBLE_EQ(scene->solver.time_step, 5e-5);
  EXPECT_EQ(scene->loading.mode, LoadMode::kDisplacement);
}

TEST(SceneFile, MalformedJsonIsRejected) {
  expect_rejected(R"({"grains": {"count": 1,)", "grains: expected a key in double quotes");
}

TEST(SceneFile, StrictJsonRefusesTrailingCommasSingleQuotesAndDuplicateKeys) {
  // Issue 11, observed 8: protobuf's JSON parser took all three.
  expect_rejected(replaced(kValid, R"("vertexCount": 20)", R"("vertexCount": 20,)"),
                  "grains: trailing comma before '}'");
  expect_rejected(replaced(kValid, R"("vertexCount": 20)", R"('vertexCount': 20)"),
                  "grains: single quotes are not JSON");
  expect_rejected(
      replaced(kValid, R"("vertexCount": 20)", R"("vertexCount": 20, "vertexCount": 30)"),
      "grains.vertexCount: duplicate key");
  expect_rejected(replaced(kValid, R"("strain": 0.5)", R"("strain": 0.5} ,)"),
                  "loading: trailing comma");
  std::string deep(200, '[');
  expect_rejected(R"({"name": )" + deep, "nested more than 64 deep");
}

TEST(SceneFile, UnknownFieldIsRejectedByName) {
  expect_rejected(replaced(kValid, R"("vertexCount": 20)", R"("vertexCount": 20, "colour": 3)"),
                  "colour");
}

TEST(SceneFile, WrongTypeIsRejected) {
  expect_rejected(replaced(kValid, R"("count": 1)", R"("count": "many")"), "grains.count: ");
}

TEST(SceneFile, NegativeRadiusNamesTheFieldAndRange) {
  expect_rejected(replaced(kValid, R"("radius": 0.025)", R"("radius": -0.01)"),
                  "grains.radius: must be in [1e-06, 1], got -0.01");
}

TEST(SceneFile, VertexCountBelowFourNamesTheFieldAndRange) {
  expect_rejected(replaced(kValid, R"("vertexCount": 20)", R"("vertexCount": 3)"),
                  "grains.vertex_count: must be in [4, 1000], got 3");
}

TEST(SceneFile, ZeroRatesAreRejected) {
  expect_rejected(replaced(kValid, R"("displacementRate": 0.01)", R"("displacementRate": 0)"),
                  "loading.displacement_rate: must be in [1e-09, 10], got 0");
  expect_rejected(replaced(kValid, R"("displacementRate": 0.01)", R"("forceRate": 0)"),
                  "loading.force_rate: must be in [1e-06, 1e+09], got 0");
  expect_rejected(replaced(kValid, R"("displacementRate": 0.01, )", ""),
                  "loading: one of displacement_rate");
}

TEST(SceneFile, StopConditionsThatCanNeverBeMetAreRejected) {
  expect_rejected(replaced(kValid, R"("stop": {"strain": 0.5})", R"("stop": {})"),
                  "loading.stop: at least one of height, load, strain, time is required");
  expect_rejected(replaced(kValid, R"("stop": {"strain": 0.5})", R"("stop": {"strain": 1.5})"),
                  "loading.stop.strain: must be in (0, 1)");
}

TEST(SceneFile, AStopHeightAboveTheStartingPlateIsRejected) {
  const std::string json =
      replaced(replaced(kValid, R"("container": {"cylinderRadius": 0.125})",
                        R"("container": {"cylinderRadius": 0.125, "plateHeight": 0.05})"),
               R"("stop": {"strain": 0.5})", R"("stop": {"height": 0.06})");
  expect_rejected(json, "loading.stop.height: must be below container.plate_height");
}

TEST(SceneFile, ACylinderNarrowerThanAGrainIsRejected) {
  expect_rejected(replaced(kValid, R"("cylinderRadius": 0.125)", R"("cylinderRadius": 0.02)"),
                  "container.cylinder_radius");
}

TEST(SceneFile, BadFractureValuesNameTheirField) {
  expect_rejected(replaced(kValid, R"("fracture": {})", R"("fracture": {"failureProbability": 1})"),
                  "fracture.failure_probability: must be in (0, 1)");
  expect_rejected(replaced(kValid, R"("fracture": {})", R"("fracture": {"weibullModulus": -3})"),
                  "fracture.weibull_modulus");
}

TEST(SceneFile, TheBranchVectorConventionIsReadByName) {
  Result<SceneSpec> scene = parse_scene_json(replaced(
      kValid, R"("fracture": {})", R"("fracture": {"branchVector": "CENTROID_TO_CONTACT"})"));
  ASSERT_TRUE(scene.ok()) << scene.error().message;
  EXPECT_EQ(scene->fracture->branch_vector, fracture::BranchVector::kCentroidToContact);
  expect_rejected(replaced(kValid, R"("fracture": {})", R"("fracture": {"branchVector": 7})"),
                  "fracture.branch_vector");
}

TEST(SceneFile, AMissingFileIsAnError) {
  Result<SceneSpec> scene = load_scene_file("/nonexistent/scene.json");
  ASSERT_FALSE(scene.ok());
  EXPECT_NE(scene.error().message.find("cannot open"), std::string::npos);
}

TEST(SceneFile, TheShippedScenesAreValid) {
  for (const char* path : {"scenes/paper/single_grain.json", "scenes/paper/packed_bed.json",
                           "scenes/paper/critical_strength.json", "scenes/quick/single_grain.json",
                           "scenes/quick/packed_bed.json"}) {
    Result<SceneSpec> scene = load_scene_file(std::string(CRUSH_SOURCE_DIR) + "/" + path);
    EXPECT_TRUE(scene.ok()) << path << ": " << (scene.ok() ? "" : scene.error().message);
  }
}

}  // namespace
}  // namespace crush::scene

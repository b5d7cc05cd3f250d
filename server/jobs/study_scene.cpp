#include "jobs/study_scene.h"

#include <cstdio>
#include <sstream>

#include <google/protobuf/util/json_util.h>

#include "crush/scene/scene_field.h"
#include "crush/scene/stage_plan.h"
#include "crush/scene_io/scene_proto.h"

namespace crush::jobs {
namespace {

// The scene with a number set at a dotted path ("material.grainFriction"), by the one
// set_scene_field (scene_field.h); the number is written so that it reads back exactly.
Result<crush::v1::Scene> with_field(const crush::v1::Scene& scene, const std::string& path,
                                    double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", value);
  crush::v1::Scene result = scene;
  if (Status set = scene::set_scene_field(result, path, text); !set)
    return Error::invalid_argument("sweep.field: " + set.error().message);
  return result;
}

}  // namespace

Result<StudyScene> validated_study_scene(const crush::v1::Scene& scene,
                                         const std::string& sweep_field,
                                         const std::vector<double>& sweep_values) {
  Result<scene::SceneSpec> spec = scene::from_proto(scene);
  if (!spec)
    return Error{spec.error().code, "scene." + spec.error().message};
  StudyScene study{scene, sweep_field, {}, {}};
  const scene::StagePlan base = scene::plan(*spec);
  study.stages = scene::describe(base);
  for (double value : sweep_values) {
    Result<crush::v1::Scene> swept = with_field(scene, sweep_field, value);
    if (!swept)
      return swept.error();
    Result<scene::SceneSpec> swept_spec = scene::from_proto(*swept);
    if (!swept_spec) {
      return Error{swept_spec.error().code, "sweep value " + std::to_string(value) + ": scene." +
                                                swept_spec.error().message};
    }
    if (const scene::StagePlan swept_plan = scene::plan(*swept_spec); !(swept_plan == base)) {
      std::ostringstream line;
      line << sweep_field << " = " << value << ": " << scene::describe_line(swept_plan);
      study.stages_by_sweep.push_back(line.str());
    }
  }
  return study;
}

Result<StudyScene> stored_study_scene(const storage::StudyRow& row) {
  crush::v1::Scene scene;
  if (const auto parsed = google::protobuf::util::JsonStringToMessage(row.scene_json, &scene);
      !parsed.ok()) {
    return Error::internal("study '" + row.id +
                           "': its stored scene does not parse: " + std::string(parsed.message()));
  }
  Result<StudyScene> validated = validated_study_scene(scene, row.sweep_field, row.sweep_values);
  if (!validated)  // see study_scene.h: it reads, its jobs fail when they run
    return StudyScene{std::move(scene), row.sweep_field, {}, {}};
  return validated;
}

Result<std::string> stored_scene_json(const crush::v1::Scene& scene) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = false;
  if (const auto printed = google::protobuf::util::MessageToJsonString(scene, &json, options);
      !printed.ok()) {
    return Error::internal("scene: cannot be stored as JSON: " + std::string(printed.message()));
  }
  return json;
}

Result<crush::v1::Scene> job_scene(const StudyScene& study, const storage::JobRow& job) {
  crush::v1::Scene scene = study.scene;
  scene.set_seed(job.seed);
  if (study.sweep_field.empty())
    return scene;
  return with_field(scene, study.sweep_field, job.sweep_value);
}

}  // namespace crush::jobs

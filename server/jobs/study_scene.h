// A study's scene, parsed and validated once and kept by the job service: at CreateStudy from
// the request, or the first time a stored study is read after a start. Every job of the study
// is built from it (its seed and sweep value applied), so the stored JSON is parsed once per
// study and process, not once per job or query.
#pragma once

#include <string>
#include <vector>

#include "crush/common/result.h"
#include "crush/v1/scene.pb.h"
#include "storage/store.h"

namespace crush::jobs {

struct StudyScene {
  crush::v1::Scene scene;  // as the caller sent it, without a job's seed or sweep value
  std::string sweep_field;
  // The stage plan (stage_plan.h) of the scene, and a line for each sweep value that
  // changes it ("field = value: ...").
  std::vector<std::string> stages;
  std::vector<std::string> stages_by_sweep;
};

// A new study's scene: the scene and each swept scene validated (errors name the field, and
// the sweep value), its stage lines filled in.
Result<StudyScene> validated_study_scene(const crush::v1::Scene& scene,
                                         const std::string& sweep_field,
                                         const std::vector<double>& sweep_values);
// A stored study's scene. kInternal naming the study when its stored JSON does not parse. A
// scene this build no longer validates still reads, without stage lines; its jobs fail with
// the validation's message when they run.
Result<StudyScene> stored_study_scene(const storage::StudyRow& row);

// The scene as the store keeps it (protobuf JSON); kInternal if it cannot be printed.
Result<std::string> stored_scene_json(const crush::v1::Scene& scene);

// The scene one job of the study runs: its seed, and its sweep value at sweep_field.
Result<crush::v1::Scene> job_scene(const StudyScene& study, const storage::JobRow& job);

}  // namespace crush::jobs

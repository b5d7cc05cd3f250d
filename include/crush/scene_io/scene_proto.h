// The one translation between crush.v1.Scene (the file and service schema) and the engine's
// SceneSpec (module scene_io, src/scene/scene_proto.cpp, which also reads scene files:
// scene_file.h). Only the service, the benchmarks and the tests include it: it brings in
// protobuf-generated code, which the engine modules never see.
#pragma once

#include "crush/common/result.h"
#include "crush/scene/scene_spec.h"
#include "crush/v1/scene.pb.h"

namespace crush::scene {

// Defaults filled in for absent fields; the result is validated.
Result<SceneSpec> from_proto(const crush::v1::Scene& scene);

}  // namespace crush::scene

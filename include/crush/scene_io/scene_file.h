// Scene files: the protobuf JSON form of crush.v1.Scene (proto/crush/v1/scene.proto), read into
// the engine's SceneSpec. Malformed JSON, unknown fields and wrong types are rejected by the
// JSON parser with its message; ranges by validate(SceneSpec), naming the field path.
#pragma once

#include <string>
#include <string_view>

#include "crush/common/result.h"
#include "crush/scene/scene_spec.h"

namespace crush::scene {

Result<SceneSpec> parse_scene_json(std::string_view json);
Result<SceneSpec> load_scene_file(const std::string& path);

}  // namespace crush::scene

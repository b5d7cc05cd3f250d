// Scene JSON text to a crush.v1.Scene message, strictly: the one parser of scene files, used by
// the engine's parse_scene_json (scene_file.h) and by the crush CLI, which never links the
// engine. RFC 8259 JSON with no trailing commas, single quotes, comments or duplicate keys,
// nesting at most 64 deep (protobuf's JSON parser is lenient on all of these; a scene file
// must mean one thing), then protobuf's JSON mapping with unknown fields refused. Errors lead
// with the field path ("grains.count: ..."); ranges are validate()'s business, not this one's.
#pragma once

#include <string_view>

#include "crush/common/result.h"
#include "crush/v1/scene.pb.h"

namespace crush::scene {

Result<crush::v1::Scene> parse_scene_message(std::string_view json);

}  // namespace crush::scene

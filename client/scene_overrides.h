// The scene of `crush submit`: a scene file (the protobuf JSON of crush.v1.Scene, unknown
// fields rejected) with `--set FIELD=VALUE` overrides applied by field path in the file's
// names, e.g. material.grainFriction=0.5 (snake_case names work too), by the one
// set_scene_field of crush/scene/scene_field.h (which says how VALUE is read). Only the JSON
// syntax, field names and value types are checked here; crushd checks ranges and names the
// field.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <grpcpp/support/status.h>

#include "crush/v1/scene.pb.h"

namespace crush::client {

// INVALID_ARGUMENT, prefixed with `origin: `, for malformed JSON, unknown fields, wrong types.
grpc::Status parse_scene_json(std::string_view json, const std::string& origin,
                              crush::v1::Scene* scene);

// INVALID_ARGUMENT "--set PATH: ..." for an unknown field or a value of the wrong type.
grpc::Status set_scene_field(std::string_view path, std::string_view value,
                             crush::v1::Scene* scene);

// assignment is FIELD=VALUE (split at the first '=').
grpc::Status apply_override(std::string_view assignment, crush::v1::Scene* scene);

// Reads path, parses it and applies the overrides in order.
grpc::Status load_scene(const std::string& path, const std::vector<std::string>& overrides,
                        crush::v1::Scene* scene);

}  // namespace crush::client

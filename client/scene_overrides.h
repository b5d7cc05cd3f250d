// The scene of `crush submit`: a scene file (the protobuf JSON of crush.v1.Scene, unknown
// fields rejected) with `--set FIELD=VALUE` overrides applied by field path in the file's
// names, e.g. material.grainFriction=0.5 (snake_case names work too). Only the JSON syntax,
// field names and value types are checked here; crushd checks ranges and names the field.
//
// VALUE is read by the field's type: a number, true/false, an enum name, or text for a string.
// A repeated number field takes 1,2,3 or [1,2,3]; a message field takes a JSON object
// (fracture={} turns fracture on with its defaults) and a repeated message field a JSON array;
// null clears a message, repeated or optional field (fracture=null turns fracture off).
// Setting one member of a oneof (loading.forceRate) clears the other.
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

// INVALID_ARGUMENT naming the path for an unknown field or a value of the wrong type.
grpc::Status set_scene_field(std::string_view path, std::string_view value,
                             crush::v1::Scene* scene);

// assignment is FIELD=VALUE (split at the first '=').
grpc::Status apply_override(std::string_view assignment, crush::v1::Scene* scene);

// Reads path, parses it and applies the overrides in order.
grpc::Status load_scene(const std::string& path, const std::vector<std::string>& overrides,
                        crush::v1::Scene* scene);

}  // namespace crush::client

// One field of a crush.v1.Scene set by its dotted path, from text: the CLI's `--set` and the
// service's sweeps both use this. Names are the file's (material.grainFriction) or the proto's
// (material.grain_friction). VALUE is read by the field's type: a number, true/false, an enum
// name, or text for a string. A repeated number field takes 1,2,3 or [1,2,3]; a message field
// takes a JSON object (fracture={} turns fracture on with its defaults) and a repeated message
// field a JSON array; null clears a message, repeated or optional field (fracture=null turns
// fracture off). Setting one member of a oneof (loading.forceRate) clears the other. Only names
// and types are checked here; ranges are validate()'s (scene_spec.h).
#pragma once

#include <string_view>

#include "crush/common/result.h"
#include "crush/v1/scene.pb.h"

namespace crush::scene {

// INVALID_ARGUMENT starting with the path for an unknown field or a value of the wrong type;
// the scene is then unchanged up to the messages on the path, which may have been created.
Status set_scene_field(crush::v1::Scene& scene, std::string_view path, std::string_view value);

// "FIELD=VALUE" (blanks around FIELD ignored), set as set_scene_field sets it; INVALID_ARGUMENT
// "expects FIELD=VALUE ..." when there is no '=' or no FIELD.
Status set_scene_assignment(crush::v1::Scene& scene, std::string_view assignment);

}  // namespace crush::scene

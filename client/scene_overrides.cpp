#include "client/scene_overrides.h"

#include <fstream>
#include <sstream>

#include "crush/scene/scene_field.h"
#include "crush/scene/scene_json.h"

namespace crush::client {
namespace {

grpc::Status invalid(std::string message) {
  return {grpc::StatusCode::INVALID_ARGUMENT, std::move(message)};
}

}  // namespace

grpc::Status parse_scene_json(std::string_view json, const std::string& origin,
                              crush::v1::Scene* scene) {
  Result<crush::v1::Scene> parsed = scene::parse_scene_message(json);
  if (!parsed) {
    scene->Clear();
    return invalid(origin + ": " + parsed.error().message);
  }
  *scene = std::move(parsed).value();
  return grpc::Status::OK;
}

grpc::Status set_scene_field(std::string_view path, std::string_view value,
                             crush::v1::Scene* scene) {
  if (Status set = scene::set_scene_field(*scene, path, value); !set)
    return invalid("--set " + set.error().message);
  return grpc::Status::OK;
}

grpc::Status apply_override(std::string_view assignment, crush::v1::Scene* scene) {
  if (Status set = scene::set_scene_assignment(*scene, assignment); !set)
    return invalid("--set " + set.error().message);
  return grpc::Status::OK;
}

grpc::Status load_scene(const std::string& path, const std::vector<std::string>& overrides,
                        crush::v1::Scene* scene) {
  std::ifstream file(path, std::ios::binary);
  if (!file.is_open())
    return invalid("cannot read scene file " + path);
  std::ostringstream json;
  json << file.rdbuf();
  if (grpc::Status status = parse_scene_json(json.str(), path, scene); !status.ok())
    return status;
  for (const std::string& assignment : overrides) {
    if (grpc::Status status = apply_override(assignment, scene); !status.ok())
      return status;
  }
  return grpc::Status::OK;
}

}  // namespace crush::client

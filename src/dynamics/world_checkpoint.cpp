// World::save and World::restore: the world's complete state (bodies and their shapes, the
// container, the clock, the warm starts) in one versioned layout.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "crush/dynamics/world.h"

namespace crush::dynamics {
namespace {

constexpr std::uint32_t kWorldCheckpointVersion = 2;  // 2: TopPlate gained machine_stiffness

void save_shape(ByteWriter& out, const GrainShape& shape) {
  out.put_vector(shape.polyhedron.vertices());
  out.put<std::uint64_t>(shape.polyhedron.faces().size());
  for (const auto& face : shape.polyhedron.faces())
    out.put_vector(face);
  out.put(shape.volume);
  out.put(shape.principal_moments);
  out.put(shape.bounding_radius);
  out.put(shape.diameter);
}

Result<std::shared_ptr<const GrainShape>> restore_shape(ByteReader& in) {
  std::vector<Vec3> vertices = in.get_vector<Vec3>();
  const auto face_count = in.get<std::uint64_t>();
  if (!in.ok() || face_count > 100000)
    return Error::invalid_argument("checkpoint: bad shape");
  std::vector<std::vector<int>> faces(face_count);
  for (auto& face : faces)
    face = in.get_vector<int>();
  if (!in.ok())
    return Error::invalid_argument("checkpoint: truncated shape");
  Result<geometry::ConvexPolyhedron> polyhedron =
      geometry::ConvexPolyhedron::from_faces(std::move(vertices), std::move(faces));
  if (!polyhedron)
    return Error::invalid_argument("checkpoint: " + polyhedron.error().message);
  auto shape = std::make_shared<GrainShape>(GrainShape{std::move(polyhedron).value()});
  shape->volume = in.get<double>();
  shape->principal_moments = in.get<Vec3>();
  shape->bounding_radius = in.get<double>();
  shape->diameter = in.get<double>();
  return std::shared_ptr<const GrainShape>(std::move(shape));
}

}  // namespace

void World::save(ByteWriter& out) const {
  out.put(kWorldCheckpointVersion);
  out.put(container_.bottom_height);
  out.put<std::uint8_t>(container_.top_plate.has_value());
  if (container_.top_plate)
    out.put(*container_.top_plate);
  out.put<std::uint8_t>(container_.side_wall.has_value());
  if (container_.side_wall)
    out.put(*container_.side_wall);
  out.put(time_);
  out.put(step_count_);
  out.put(top_height_);
  out.put(top_velocity_);
  out.put(top_placed_time_);
  out.put(next_body_id_);
  out.put<std::uint64_t>(bodies_.size());
  for (const Body& body : bodies_) {
    save_shape(out, *body.shape);
    out.put(body.id);
    out.put(body.kind);
    out.put(body.mass);
    out.put(body.principal_inertia);
    out.put(body.position);
    out.put(body.orientation.coeffs().eval());
    out.put(body.velocity);
    out.put(body.angular_velocity);
    out.put(body.applied_force);
  }
  // Warm starts, in a canonical order so that equal states write equal bytes.
  auto save_map = [&](const std::unordered_map<ContactKey, Vec3, ContactKeyHash>& map) {
    std::vector<std::pair<ContactKey, Vec3>> entries(map.begin(), map.end());
    std::sort(entries.begin(), entries.end(), [](const auto& x, const auto& y) {
      return std::tie(x.first.a, x.first.b, x.first.feature) <
             std::tie(y.first.a, y.first.b, y.first.feature);
    });
    out.put<std::uint64_t>(entries.size());
    for (const auto& [key, value] : entries) {
      out.put(key);
      out.put(value);
    }
  };
  save_map(warm_start_);
  save_map(previous_normals_);
}

Status World::restore(ByteReader& in) {
  if (in.get<std::uint32_t>() != kWorldCheckpointVersion) {
    return Error::invalid_argument("checkpoint: unknown world checkpoint version");
  }
  Container container;
  container.bottom_height = in.get<double>();
  if (in.get<std::uint8_t>())
    container.top_plate = in.get<TopPlate>();
  if (in.get<std::uint8_t>())
    container.side_wall = in.get<collision::CylinderWall>();
  const double time = in.get<double>();
  const auto step_count = in.get<std::int64_t>();
  const double top_height = in.get<double>();
  const double top_velocity = in.get<double>();
  const double top_placed_time = in.get<double>();
  const auto next_id = in.get<std::uint64_t>();
  const auto body_count = in.get<std::uint64_t>();
  if (!in.ok() || body_count > 10'000'000)
    return Error::invalid_argument("checkpoint: truncated");
  std::vector<Body> bodies(body_count);
  for (Body& body : bodies) {
    Result<std::shared_ptr<const GrainShape>> shape = restore_shape(in);
    if (!shape)
      return shape.error();
    body.shape = std::move(shape).value();
    body.id = in.get<std::uint64_t>();
    body.kind = in.get<BodyKind>();
    body.mass = in.get<double>();
    body.principal_inertia = in.get<Vec3>();
    body.position = in.get<Vec3>();
    body.orientation.coeffs() = in.get<Eigen::Vector4d>();
    body.velocity = in.get<Vec3>();
    body.angular_velocity = in.get<Vec3>();
    body.applied_force = in.get<Vec3>();
  }
  auto restore_map = [&](std::unordered_map<ContactKey, Vec3, ContactKeyHash>& map) {
    map.clear();
    const auto count = in.get<std::uint64_t>();
    if (!in.ok() || count > 100'000'000)
      return false;
    for (std::uint64_t i = 0; i < count && in.ok(); ++i) {
      const auto key = in.get<ContactKey>();
      map.emplace(key, in.get<Vec3>());
    }
    return in.ok();
  };
  std::unordered_map<ContactKey, Vec3, ContactKeyHash> warm, normals;
  if (!restore_map(warm) || !restore_map(normals)) {
    return Error::invalid_argument("checkpoint: truncated warm-start data");
  }
  container_ = container;
  time_ = time;
  step_count_ = step_count;
  top_height_ = top_height;
  top_velocity_ = top_velocity;
  top_placed_time_ = top_placed_time;
  next_body_id_ = next_id;
  bodies_ = std::move(bodies);
  warm_start_ = std::move(warm);
  previous_normals_ = std::move(normals);
  return Status::Ok();
}

}  // namespace crush::dynamics

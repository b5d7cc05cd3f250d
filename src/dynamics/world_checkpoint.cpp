// World::save and World::restore: the world's complete state (bodies and their shapes, the
// container, the clock, the warm starts) in one versioned layout, walked by one field list.
#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "crush/common/archive.h"
#include "crush/dynamics/world.h"

namespace crush::dynamics {
namespace {

constexpr std::uint32_t kWorldCheckpointVersion = 2;  // 2: TopPlate gained machine_stiffness
constexpr std::uint64_t kBodyLimit = 10'000'000;
constexpr std::uint64_t kFaceLimit = 100'000;
constexpr std::uint64_t kContactLimit = 100'000'000;

void save_shape(Saver& ar, const GrainShape& shape) {
  ar(shape.polyhedron.vertices());
  ar.sequence(shape.polyhedron.faces(), kFaceLimit, [&](const auto& face) { ar(face); });
  ar(shape.volume);
  ar(shape.principal_moments);
  ar(shape.bounding_radius);
  ar(shape.diameter);
}

std::shared_ptr<const GrainShape> load_shape(Loader& ar) {
  std::vector<Vec3> vertices;
  std::vector<std::vector<int>> faces;
  ar(vertices);
  ar.sequence(faces, kFaceLimit, [&](auto& face) { ar(face); });
  if (!ar.ok())
    return nullptr;
  Result<geometry::ConvexPolyhedron> polyhedron =
      geometry::ConvexPolyhedron::from_faces(std::move(vertices), std::move(faces));
  if (!polyhedron) {
    ar.fail("shape: " + polyhedron.error().message);
    return nullptr;
  }
  auto shape = std::make_shared<GrainShape>(GrainShape{std::move(polyhedron).value()});
  ar(shape->volume);
  ar(shape->principal_moments);
  ar(shape->bounding_radius);
  ar(shape->diameter);
  return shape;
}

template <typename Archive, typename B>
void body_fields(Archive& ar, B& body) {
  if constexpr (Archive::kLoading) {
    body.shape = load_shape(ar);
    if (!ar.ok())
      return;
  } else {
    save_shape(ar, *body.shape);
  }
  ar(body.id);
  ar(body.kind);
  ar(body.mass);
  ar(body.principal_inertia);
  ar(body.position);
  ar(body.orientation);
  ar(body.velocity);
  ar(body.angular_velocity);
  ar(body.applied_force);
}

// A warm-start table, written in a canonical order so that equal states write equal bytes.
template <typename Archive, typename Map>
void contact_table(Archive& ar, Map& map) {
  using Key = typename std::remove_const_t<Map>::key_type;
  std::vector<std::pair<Key, Vec3>> entries;
  if constexpr (!Archive::kLoading) {
    entries.assign(map.begin(), map.end());
    std::sort(entries.begin(), entries.end(), [](const auto& x, const auto& y) {
      return std::tie(x.first.a, x.first.b, x.first.feature) <
             std::tie(y.first.a, y.first.b, y.first.feature);
    });
  }
  ar.sequence(entries, kContactLimit, [&](auto& entry) {
    ar(entry.first);
    ar(entry.second);
  });
  if constexpr (Archive::kLoading) {
    map.clear();
    map.insert(entries.begin(), entries.end());
  }
}

}  // namespace

template <typename Archive, typename Self>
void World::checkpoint_fields(Archive& ar, Self& world) {
  ar(world.container_.bottom_height);
  ar(world.container_.top_plate);
  ar(world.container_.side_wall);
  ar(world.time_);
  ar(world.step_count_);
  ar(world.top_height_);
  ar(world.top_velocity_);
  ar(world.top_placed_time_);
  ar(world.next_body_id_);
  ar.sequence(world.bodies_, kBodyLimit, [&](auto& body) { body_fields(ar, body); });
  contact_table(ar, world.warm_start_);
  contact_table(ar, world.previous_normals_);
}

void World::save(ByteWriter& out) const {
  out.put(kWorldCheckpointVersion);
  Saver ar(out);
  checkpoint_fields(ar, *this);
}

Status World::restore(ByteReader& in) {
  if (in.get<std::uint32_t>() != kWorldCheckpointVersion) {
    return Error::invalid_argument("checkpoint: unknown world checkpoint version");
  }
  return restore_in_place(in, 0, "world state ",
                          [&](auto& ar) { checkpoint_fields(ar, *this); });
}

}  // namespace crush::dynamics

#include "crush/output/vtk_snapshot.h"

#include <cstdio>
#include <sstream>
#include <unordered_map>

#include "crush/fracture/fracture.h"
#include "crush/scene/units.h"

namespace crush::output {
namespace {

namespace units = scene::units;

// One <DataArray> of ASCII values.
template <typename T>
void data_array(std::ostream& out, const char* type, const char* name, int components,
                const std::vector<T>& values) {
  out << "        <DataArray type=\"" << type << "\" Name=\"" << name << "\" NumberOfComponents=\""
      << components << "\" format=\"ascii\">\n          ";
  for (std::size_t i = 0; i < values.size(); ++i)
    out << values[i] << ((i + 1) % 12 == 0 ? "\n          " : " ");
  out << "\n        </DataArray>\n";
}

std::string numbered(const char* stem, int index) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06d.vtp", stem, index);
  return name;
}

// A PolyData document with its points, cell data and either polygons or lines.
struct PolyData {
  std::vector<double> points;  // x y z
  std::vector<std::int64_t> connectivity, offsets;
  bool lines = false;
  std::ostringstream cell_data;

  std::string document() const {
    std::ostringstream out;
    out.precision(10);
    const std::size_t cells = offsets.size();
    out << "<?xml version=\"1.0\"?>\n"
           "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
           "header_type=\"UInt64\">\n  <PolyData>\n"
        << "    <Piece NumberOfPoints=\"" << points.size() / 3 << "\" NumberOfVerts=\"0\" "
        << "NumberOfLines=\"" << (lines ? cells : 0) << "\" NumberOfStrips=\"0\" "
        << "NumberOfPolys=\"" << (lines ? 0 : cells) << "\">\n      <Points>\n";
    data_array(out, "Float64", "points", 3, points);
    out << "      </Points>\n      <CellData>\n"
        << cell_data.str() << "      </CellData>\n"
        << (lines ? "      <Lines>\n" : "      <Polys>\n");
    data_array(out, "Int64", "connectivity", 1, connectivity);
    data_array(out, "Int64", "offsets", 1, offsets);
    out << (lines ? "      </Lines>\n" : "      </Polys>\n") << "    </Piece>\n  </PolyData>\n"
        << "</VTKFile>\n";
    return out.str();
  }
};

}  // namespace

VtkSnapshot vtk_snapshot(const scene::Simulation& simulation) {
  const dynamics::World& world = simulation.world();
  const scene::Progress now = simulation.current();
  VtkSnapshot snapshot;
  snapshot.time = now.time;
  snapshot.step = now.step;

  std::unordered_map<std::uint64_t, int> generation_of;
  for (const fracture::FragmentRecord& record : simulation.fragment_table())
    generation_of[record.id] = record.generation;
  const fracture::BranchVector convention = simulation.spec().fracture
                                                ? simulation.spec().fracture->branch_vector
                                                : fracture::kDefaultBranchVector;
  const std::vector<dynamics::Mat3> stresses = fracture::grain_stresses(world, convention);
  const double l3 = units::kLength * units::kLength * units::kLength;

  PolyData grains;
  std::vector<std::int64_t> ids;
  std::vector<int> generations;
  std::vector<double> diameters, volumes, velocities, principal;
  for (std::size_t g = 0; g < world.bodies().size(); ++g) {
    const dynamics::Body& body = world.bodies()[g];
    const geometry::ConvexPolyhedron& shape = body.shape->polyhedron;
    const Eigen::Isometry3d pose = body.pose();
    const auto first_point = static_cast<std::int64_t>(grains.points.size() / 3);
    for (const dynamics::Vec3& vertex : shape.vertices()) {
      const dynamics::Vec3 world_vertex = pose * vertex * units::kLength;
      grains.points.insert(grains.points.end(), world_vertex.data(), world_vertex.data() + 3);
    }
    const auto generation = generation_of.find(body.id);
    const fracture::PrincipalStresses stress = fracture::principal_stresses(stresses[g]);
    for (const std::vector<int>& face : shape.faces()) {
      for (int vertex : face)
        grains.connectivity.push_back(first_point + vertex);
      grains.offsets.push_back(static_cast<std::int64_t>(grains.connectivity.size()));
      ids.push_back(static_cast<std::int64_t>(body.id));
      generations.push_back(generation == generation_of.end() ? 0 : generation->second);
      diameters.push_back(body.shape->diameter * units::kLength);
      volumes.push_back(body.shape->volume * l3);
      for (int k = 0; k < 3; ++k) {
        velocities.push_back(body.velocity[k] * units::kVelocity);
        principal.push_back(stress.values[k] * units::kStress);
      }
    }
  }
  snapshot.grains = static_cast<int>(world.bodies().size());
  snapshot.polygons = static_cast<int>(grains.offsets.size());
  grains.cell_data.precision(10);
  data_array(grains.cell_data, "Int64", "id", 1, ids);
  data_array(grains.cell_data, "Int32", "generation", 1, generations);
  data_array(grains.cell_data, "Float64", "diameter", 1, diameters);
  data_array(grains.cell_data, "Float64", "volume", 1, volumes);
  data_array(grains.cell_data, "Float64", "velocity", 3, velocities);
  data_array(grains.cell_data, "Float64", "principal_stresses", 3, principal);
  snapshot.grains_vtp = grains.document();

  PolyData network;
  network.lines = true;
  std::vector<double> normal_forces;
  const double inverse_step = 1.0 / world.settings().time_step;
  for (const dynamics::ContactRecord& contact : world.contacts()) {
    const double normal_force = contact.impulse.dot(contact.normal) * inverse_step * units::kForce;
    if (normal_force <= 0.0)
      continue;
    const dynamics::Vec3 from =
        (contact.body_a >= 0 ? world.bodies()[contact.body_a].position : contact.point) *
        units::kLength;
    const dynamics::Vec3 to = world.bodies()[contact.body_b].position * units::kLength;
    const auto first_point = static_cast<std::int64_t>(network.points.size() / 3);
    network.points.insert(network.points.end(), from.data(), from.data() + 3);
    network.points.insert(network.points.end(), to.data(), to.data() + 3);
    network.connectivity.push_back(first_point);
    network.connectivity.push_back(first_point + 1);
    network.offsets.push_back(static_cast<std::int64_t>(network.connectivity.size()));
    normal_forces.push_back(normal_force);
  }
  snapshot.contacts = static_cast<int>(normal_forces.size());
  network.cell_data.precision(10);
  data_array(network.cell_data, "Float64", "normal_force", 1, normal_forces);
  snapshot.contacts_vtp = network.document();
  return snapshot;
}

bool snapshot_due(double interval, int taken, double time) {
  return interval > 0.0 && time >= static_cast<double>(taken) * interval;
}

std::string grains_file_name(int index) {
  return numbered("grains", index);
}

std::string contacts_file_name(int index) {
  return numbered("contacts", index);
}

std::string pvd_series(const std::vector<double>& times) {
  std::ostringstream out;
  out.precision(10);
  out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n"
         "  <Collection>\n";
  for (std::size_t k = 0; k < times.size(); ++k) {
    const int index = static_cast<int>(k);
    out << "    <DataSet timestep=\"" << times[k] << "\" part=\"0\" name=\"grains\" file=\""
        << grains_file_name(index) << "\"/>\n"
        << "    <DataSet timestep=\"" << times[k] << "\" part=\"1\" name=\"contacts\" file=\""
        << contacts_file_name(index) << "\"/>\n";
  }
  out << "  </Collection>\n</VTKFile>\n";
  return out.str();
}

}  // namespace crush::output

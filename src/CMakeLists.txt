crush_module(common
  SOURCES common/result.cpp common/random.cpp)

# CGAL is a private dependency: no public geometry header includes it.
crush_module(geometry
  SOURCES geometry/convex_polyhedron.cpp geometry/mass_properties.cpp
          geometry/enclosing_sphere.cpp geometry/plane_split.cpp geometry/grain_generator.cpp
  PUBLIC_DEPS crush::common Eigen3::Eigen
  PRIVATE_DEPS CGAL::CGAL)

crush_module(collision
  SOURCES collision/posed_polyhedron.cpp collision/wall_contact.cpp
          collision/polyhedron_contact.cpp collision/broad_phase.cpp
  PUBLIC_DEPS crush::geometry)

crush_module(dynamics
  SOURCES dynamics/body.cpp dynamics/contact_problem.cpp dynamics/light_body_blocks.cpp
          dynamics/nsgs.cpp
          dynamics/sweep_plan.cpp dynamics/thread_team.cpp dynamics/world.cpp
          dynamics/world_checkpoint.cpp
  PUBLIC_DEPS crush::collision)

crush_module(fracture
  SOURCES fracture/fracture.cpp
  PUBLIC_DEPS crush::dynamics)

crush_module(analysis
  SOURCES analysis/psd.cpp analysis/fits.cpp analysis/contact_statistics.cpp
          analysis/averages.cpp analysis/psd_recipe.cpp analysis/collapse_recipe.cpp
          analysis/network_recipe.cpp
  PUBLIC_DEPS crush::fracture)

crush_module(scene
  SOURCES scene/scene_spec.cpp scene/stage_plan.cpp scene/simulation.cpp
          scene/simulation_checkpoint.cpp scene/phases.cpp scene/run_report.cpp
  PUBLIC_DEPS crush::fracture)

# ParaView snapshots of a running scene (VTK XML), read-only on the simulation.
crush_module(output
  SOURCES output/vtk_snapshot.cpp
  PUBLIC_DEPS crush::scene)

# Scene JSON to the proto message, strictly: the one scene-file parser, shared with the crush
# CLI (which links this and crush::common, never the engine's physics).
crush_module(scene_json
  SOURCES scene/scene_json.cpp scene/scene_field.cpp
  PUBLIC_DEPS crush::common crush::proto)

# Scene files and the proto translation: the only engine-side code that sees protobuf.
crush_module(scene_io
  SOURCES scene/scene_proto.cpp
  PUBLIC_DEPS crush::scene crush::scene_json crush::proto)

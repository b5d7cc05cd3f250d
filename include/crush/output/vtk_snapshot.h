// ParaView snapshots (outputs.snapshot_interval): the state of a simulation as VTK XML PolyData,
// read-only on the simulation, in SI.
//
// Each snapshot is two documents:
//   grains_NNNNNN.vtp    every grain in the simulation as its polygons (world frame, m); cell
//                        data per polygon, repeated over a grain's faces: id (the fragment
//                        record's id), generation, diameter (m, of the minimal enclosing
//                        sphere), volume (m^3), velocity (m/s, of the centre of mass) and
//                        principal_stresses (Pa, s1 >= s2 >= s3, tension positive, the grain's
//                        mean stress from the last step's contacts as the fracture stage reads it)
//   contacts_NNNNNN.vtp  the contact force network: a line per contact point that carries a
//                        compressive force, from the centroid of grain A (or from the contact
//                        point for a wall) to the centroid of grain B; cell data normal_force (N)
// and series.pvd ties them together as a time series (two parts per time step, time in s).
// Snapshot k is taken at the first series sample at or after k * snapshot_interval (s of
// simulated time since the start), so snapshots are never closer than the series interval.
// The format is VTK's XML (ASCII), so any VTK 5.1+ reader opens it; no VTK library is needed.
#pragma once

#include <string>
#include <vector>

#include "crush/scene/simulation.h"

namespace crush::output {

struct VtkSnapshot {
  double time = 0.0;  // s since the start
  std::int64_t step = 0;
  int grains = 0;
  int polygons = 0;
  int contacts = 0;  // lines of the force network
  std::string grains_vtp;
  std::string contacts_vtp;
};

VtkSnapshot vtk_snapshot(const scene::Simulation& simulation);

// True when snapshot number `taken` (from 0) is due at simulated time `time` (s).
bool snapshot_due(double interval, int taken, double time);

std::string grains_file_name(int index);    // "grains_000012.vtp"
std::string contacts_file_name(int index);  // "contacts_000012.vtp"
// The .pvd collection of snapshots 0 .. times.size() - 1 taken at `times` (s).
std::string pvd_series(const std::vector<double>& times);

}  // namespace crush::output

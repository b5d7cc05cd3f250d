// Contact statistics of one solved step (the paper's sec. 3.2): force anisotropy <f_n>*(phi),
// coordination numbers against d / d_max, and force-network edges.
//
// A grain pair touches at up to a few contact points (dynamics::ContactRecord, one per point);
// the statistics are per pair, as in the paper's "contact c between particles": the pair's normal
// force is the sum over its points of f_n = impulse . normal / h (h the time step), its normal the
// normalised sum of the point normals, oriented from the lower grain index to the higher. Only
// grain-grain pairs count (the paper's N1 is "all contacts between all particles"); wall contacts
// are left out. Pairs whose summed normal force is not > 0 (anticipated contacts with an open gap,
// zero impulse) are not contacts and are dropped.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>

#include "crush/analysis/fits.h"
#include "crush/common/result.h"
#include "crush/dynamics/world.h"
#include "crush/fracture/fracture.h"

namespace crush::analysis {

using Vec3 = Eigen::Vector3d;

struct PairForce {
  int grain_a = 0;  // grain index (as World::bodies()), grain_a < grain_b
  int grain_b = 0;
  Vec3 normal = Vec3::UnitZ();  // unit, from grain_a to grain_b
  double normal_force = 0.0;    // sum of the points' impulse . normal / h (force), > 0
  int point_count = 0;
};

// Grain-grain pairs with a positive normal force, sorted by (grain_a, grain_b). Error unless
// time_step > 0.
Result<std::vector<PairForce>> pair_forces(std::span<const dynamics::ContactRecord> contacts,
                                           double time_step);
// The same from the last step of `world` (its contacts and time step).
Result<std::vector<PairForce>> pair_forces(const dynamics::World& world);

// The pairs whose two grains both have generation < generation_limit (the paper's N2 for 4).
// Error if a pair names a grain outside `generation`.
Result<std::vector<PairForce>> pairs_below_generation(std::span<const PairForce> pairs,
                                                      std::span<const int> generation,
                                                      int generation_limit);

// One bin of the zenith angle phi = acos(n_z) in [0, 180] degrees.
struct AngularBin {
  double phi_lo = 0.0;  // degrees
  double phi_hi = 0.0;
  double phi_centre = 0.0;
  int count = 0;                   // pair entries in the bin (each pair enters twice, see below)
  double mean_normal_force = 0.0;  // <f_n>(phi) (force); 0 for an empty bin
  double normalised = 0.0;         // <f_n>*(phi) = <f_n>(phi) / max_phi <f_n>(phi), max = 1
};

// <f_n>(phi) = (1 / |S(phi)|) sum_{c in S(phi)} f_n^c on bin_count equal bins over [0, 180] deg,
// and <f_n>* normalised by its largest bin (the paper's eqs. force_orient, force_orient_norm).
// The azimuth is ignored (axial symmetry). A pair's normal has no preferred sign (n and -n
// describe the same contact), so each pair enters the bin of phi and its mirror bin (that of
// 180 - phi): the result is symmetric about 90 degrees and independent of which grain is called
// A. Error unless bin_count >= 1 and some pair exists.
Result<std::vector<AngularBin>> normal_force_by_zenith(std::span<const PairForce> pairs,
                                                       int bin_count);

// z_i = number of distinct grains that grain i touches with a positive normal force (wall
// contacts excluded), for i in [0, grain_count). Error if a pair names a grain outside.
Result<std::vector<int>> coordination_numbers(std::span<const PairForce> pairs, int grain_count);

// Statistics of a per-grain value on equal bins of x = d / d_max over [0, 1] (d_max =
// reference_diameter if > 0, else the largest diameter; x = 1 falls in the last bin, x > 1 is
// left out).
struct SizeBin {
  double x_lo = 0.0;
  double x_hi = 0.0;
  double x_centre = 0.0;
  int count = 0;                    // grains in the bin
  double mean = 0.0;                // 0 for an empty bin
  double standard_deviation = 0.0;  // sample (1 / (n - 1)); 0 for fewer than 2 grains
};

// Error if lengths differ or are 0, a diameter is not > 0, or bin_count < 1.
Result<std::vector<SizeBin>> mean_by_size(std::span<const double> values,
                                          std::span<const double> diameters, int bin_count,
                                          double reference_diameter = 0.0);
// <z>(d / d_max): mean_by_size of the coordination numbers (grains without contact count as 0).
Result<std::vector<SizeBin>> coordination_by_size(std::span<const int> coordination,
                                                  std::span<const double> diameters, int bin_count,
                                                  double reference_diameter = 0.0);
// <z> = A exp(c x) through the non-empty bins with x_lo <= centre <= x_hi and mean > 0 (paper:
// [0.3, 1]). Errors as fit_exponential.
Result<ExponentialFit> fit_size_bins_exponential(std::span<const SizeBin> bins, double x_lo,
                                                 double x_hi);

// An edge of the force network: the segment between the two grain centres carrying the pair's
// normal force.
struct ForceEdge {
  int grain_a = 0;
  int grain_b = 0;
  Vec3 position_a = Vec3::Zero();  // centre of mass (length)
  Vec3 position_b = Vec3::Zero();
  double normal_force = 0.0;  // (force), > 0
};

// One edge per pair (filter the pairs first, e.g. by pairs_below_generation, for the paper's
// networks of grains crushed less than 4 times). Error if a pair names a grain outside
// `positions`.
Result<std::vector<ForceEdge>> force_network(std::span<const PairForce> pairs,
                                             std::span<const Vec3> positions);

// Adapters: per-grain data of `world`, indexed as World::bodies().
std::vector<double> grain_diameters(const dynamics::World& world);
std::vector<Vec3> grain_positions(const dynamics::World& world);
// Generations from the fragment record; error if a body has no record in `records`.
Result<std::vector<int>> grain_generations(const dynamics::World& world,
                                           std::span<const fracture::FragmentRecord> records);

}  // namespace crush::analysis

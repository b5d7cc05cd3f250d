// The one recipe from the contact network of a snapshot, in one or several realizations, to
// the reported anisotropy and coordination (the paper's sec. 3.2). crushd run (one
// realization) and the service's GetAnisotropy / GetCoordination both call it.
//
// Anisotropy: per realization <f_n>*(phi) on angle_bins zenith bins for all grain pairs (N1) and
// for pairs of grains of generation < young_generation_limit (N2), then the pointwise mean and
// standard deviation over the realizations (an empty N2 realization contributes zeros).
// Coordination: per grain z and x = d / d_max (d_max per realization), pooled over the
// realizations into size_bins equal bins over [0, 1]; <z> = A exp(c x) fitted on the bins with
// centre in [fit_x_lo, fit_x_hi].
#pragma once

#include <optional>
#include <span>
#include <vector>

#include "crush/analysis/contact_statistics.h"

namespace crush::analysis {

// One contact point of a recorded network: the grains it joins, its normal from a to b, and its
// normal force.
struct PointForce {
  int grain_a = 0;
  int grain_b = 0;
  Vec3 normal = Vec3::UnitZ();
  double normal_force = 0.0;
};

// The grain pairs of contact points, as pair_forces makes them from a solved step: per pair the
// summed normal force and the normalised sum of the normals, oriented from the lower grain index
// to the higher; pairs whose summed force is not > 0 are dropped. Sorted by (grain_a, grain_b).
std::vector<PairForce> pairs_of_points(std::span<const PointForce> points);

// One realization's network: its grain pairs and, per grain, diameter and generation.
struct NetworkSample {
  std::vector<PairForce> pairs;
  std::vector<double> diameters;  // per grain (length), > 0
  std::vector<int> generations;   // per grain
};

struct NetworkRecipe {
  int angle_bins = 18;             // zenith bins over [0, 180] deg, >= 1
  int size_bins = 10;              // bins of d / d_max over [0, 1], >= 1
  int young_generation_limit = 4;  // the paper's N2: both grains of generation < 4
  double fit_x_lo = 0.3;           // the paper fits <z> on [0.3, 1]
  double fit_x_hi = 1.0;
};

struct NetworkMeasurement {
  int realizations = 0;
  int contacts = 0;                // pairs over all realizations
  int young_contacts = 0;          // of them, N2
  std::vector<double> phi_centre;  // deg
  std::vector<double> fn_star_all, fn_star_all_sd;
  std::vector<double> fn_star_young, fn_star_young_sd;
  std::vector<SizeBin> coordination;  // pooled grains; the bin's mean and sd of z
  std::optional<ExponentialFit> coordination_fit;
};

// A realization without pairs contributes <f_n>* = 0 and z = 0 for its grains. Error if
// `realizations` is empty, a realization has no grains, a pair names a grain outside it, or the
// recipe is out of range.
Result<NetworkMeasurement> measure_network(std::span<const NetworkSample> realizations,
                                           const NetworkRecipe& recipe = {});

}  // namespace crush::analysis

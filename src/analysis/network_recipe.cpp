#include "crush/analysis/network_recipe.h"

#include <algorithm>
#include <map>
#include <string>

#include "crush/analysis/averages.h"

namespace crush::analysis {
namespace {

// <f_n>*(phi) of some pairs; zero everywhere without a pair (no contact carries force there).
std::vector<double> normalised_curve(std::span<const PairForce> pairs, int bin_count) {
  std::vector<double> values(static_cast<std::size_t>(bin_count), 0.0);
  if (Result<std::vector<AngularBin>> bins = normal_force_by_zenith(pairs, bin_count); bins) {
    for (std::size_t b = 0; b < bins->size(); ++b)
      values[b] = (*bins)[b].normalised;
  }
  return values;
}

}  // namespace

std::vector<PairForce> pairs_of_points(std::span<const PointForce> points) {
  std::map<std::pair<int, int>, PairForce> pairs;
  for (const PointForce& point : points) {
    const bool flip = point.grain_a > point.grain_b;
    const int a = flip ? point.grain_b : point.grain_a;
    const int b = flip ? point.grain_a : point.grain_b;
    PairForce& pair = pairs[{a, b}];
    if (pair.point_count == 0) {
      pair.grain_a = a;
      pair.grain_b = b;
      pair.normal = Vec3::Zero();
    }
    pair.normal += flip ? Vec3(-point.normal) : point.normal;
    pair.normal_force += point.normal_force;
    ++pair.point_count;
  }
  std::vector<PairForce> result;
  for (auto& [key, pair] : pairs) {
    if (!(pair.normal_force > 0.0) || pair.normal.norm() == 0.0)
      continue;
    pair.normal.normalize();
    result.push_back(pair);
  }
  return result;
}

Result<NetworkMeasurement> measure_network(std::span<const NetworkSample> realizations,
                                           const NetworkRecipe& recipe) {
  if (realizations.empty())
    return Error::invalid_argument("realizations: need at least one");
  if (recipe.angle_bins < 1 || recipe.size_bins < 1)
    return Error::invalid_argument("angle_bins and size_bins: must be >= 1");
  NetworkMeasurement m;
  m.realizations = static_cast<int>(realizations.size());
  for (int b = 0; b < recipe.angle_bins; ++b)  // the bin centres of normal_force_by_zenith
    m.phi_centre.push_back((b + 0.5) * 180.0 / recipe.angle_bins);
  std::vector<std::vector<double>> all_curves, young_curves;
  std::vector<double> pooled_z, pooled_x;
  for (const NetworkSample& sample : realizations) {
    if (sample.diameters.empty() || sample.generations.size() != sample.diameters.size())
      return Error::invalid_argument("network: every grain needs a diameter and a generation");
    Result<std::vector<PairForce>> young =
        pairs_below_generation(sample.pairs, sample.generations, recipe.young_generation_limit);
    if (!young)
      return young.error();
    m.contacts += static_cast<int>(sample.pairs.size());
    m.young_contacts += static_cast<int>(young->size());
    all_curves.push_back(normalised_curve(sample.pairs, recipe.angle_bins));
    young_curves.push_back(normalised_curve(*young, recipe.angle_bins));
    Result<std::vector<int>> z =
        coordination_numbers(sample.pairs, static_cast<int>(sample.diameters.size()));
    if (!z)
      return z.error();
    const double d_max = *std::max_element(sample.diameters.begin(), sample.diameters.end());
    for (std::size_t i = 0; i < z->size(); ++i) {
      pooled_z.push_back((*z)[i]);
      pooled_x.push_back(sample.diameters[i] / d_max);
    }
  }
  Result<PointwiseStatistics> all = pointwise_statistics(all_curves);
  Result<PointwiseStatistics> young = pointwise_statistics(young_curves);
  if (!all)
    return all.error();
  if (!young)
    return young.error();
  m.fn_star_all = std::move(all->mean);
  m.fn_star_all_sd = std::move(all->standard_deviation);
  m.fn_star_young = std::move(young->mean);
  m.fn_star_young_sd = std::move(young->standard_deviation);
  Result<std::vector<SizeBin>> bins = mean_by_size(pooled_z, pooled_x, recipe.size_bins, 1.0);
  if (!bins)
    return bins.error();
  m.coordination = std::move(*bins);
  if (Result<ExponentialFit> fit =
          fit_size_bins_exponential(m.coordination, recipe.fit_x_lo, recipe.fit_x_hi);
      fit) {
    m.coordination_fit = *fit;
  }
  return m;
}

}  // namespace crush::analysis

#include "crush/analysis/contact_statistics.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <unordered_map>

namespace crush::analysis {
namespace {

std::string pair_name(std::size_t i, const PairForce& pair) {
  return "pairs[" + std::to_string(i) + "] (grains " + std::to_string(pair.grain_a) + ", " +
         std::to_string(pair.grain_b) + ")";
}

Status check_pair_indices(std::span<const PairForce> pairs, std::size_t grain_count,
                          const char* per_grain_name) {
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const PairForce& pair = pairs[i];
    if (pair.grain_a < 0 || pair.grain_b < 0 ||
        static_cast<std::size_t>(pair.grain_a) >= grain_count ||
        static_cast<std::size_t>(pair.grain_b) >= grain_count)
      return Error::invalid_argument(pair_name(i, pair) + " names a grain outside " +
                                     per_grain_name + " (size " + std::to_string(grain_count) +
                                     ")");
  }
  return Status::Ok();
}

}  // namespace

Result<std::vector<PairForce>> pair_forces(std::span<const dynamics::ContactRecord> contacts,
                                           double time_step) {
  if (!(time_step > 0.0) || !std::isfinite(time_step))
    return Error::invalid_argument("time_step must be > 0, got " + std::to_string(time_step));
  struct PointForce {
    int a, b;
    Vec3 normal;  // from a to b
    double normal_force;
  };
  std::vector<PointForce> points;
  points.reserve(contacts.size());
  for (const dynamics::ContactRecord& contact : contacts) {
    if (contact.body_a < 0 || contact.body_b < 0 || contact.body_a == contact.body_b)
      continue;  // wall contact
    // Impulse on B along the A->B normal; unchanged by swapping A and B (both flip sign).
    const double force = contact.impulse.dot(contact.normal) / time_step;
    if (contact.body_a < contact.body_b)
      points.push_back({contact.body_a, contact.body_b, contact.normal, force});
    else
      points.push_back({contact.body_b, contact.body_a, -contact.normal, force});
  }
  std::stable_sort(points.begin(), points.end(), [](const PointForce& p, const PointForce& q) {
    return p.a != q.a ? p.a < q.a : p.b < q.b;
  });
  std::vector<PairForce> pairs;
  for (std::size_t i = 0; i < points.size();) {
    PairForce pair;
    pair.grain_a = points[i].a;
    pair.grain_b = points[i].b;
    Vec3 normal_sum = Vec3::Zero();
    for (; i < points.size() && points[i].a == pair.grain_a && points[i].b == pair.grain_b; ++i) {
      normal_sum += points[i].normal;
      pair.normal_force += points[i].normal_force;
      ++pair.point_count;
    }
    if (!(pair.normal_force > 0.0) || !(normal_sum.norm() > 0.0))
      continue;
    pair.normal = normal_sum.normalized();
    pairs.push_back(pair);
  }
  return pairs;
}

Result<std::vector<PairForce>> pair_forces(const dynamics::World& world) {
  return pair_forces(world.contacts(), world.settings().time_step);
}

Result<std::vector<PairForce>> pairs_below_generation(std::span<const PairForce> pairs,
                                                      std::span<const int> generation,
                                                      int generation_limit) {
  if (Status status = check_pair_indices(pairs, generation.size(), "generation"); !status)
    return status.error();
  std::vector<PairForce> kept;
  for (const PairForce& pair : pairs)
    if (generation[pair.grain_a] < generation_limit && generation[pair.grain_b] < generation_limit)
      kept.push_back(pair);
  return kept;
}

Result<std::vector<AngularBin>> normal_force_by_zenith(std::span<const PairForce> pairs,
                                                       int bin_count) {
  if (bin_count < 1)
    return Error::invalid_argument("bin_count must be >= 1, got " + std::to_string(bin_count));
  if (pairs.empty())
    return Error::invalid_argument("pairs: empty (no contact with a positive normal force)");
  const std::size_t n = static_cast<std::size_t>(bin_count);
  const double width = 180.0 / bin_count;
  std::vector<AngularBin> bins(n);
  std::vector<double> sums(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    bins[k].phi_lo = width * static_cast<double>(k);
    bins[k].phi_hi = width * static_cast<double>(k + 1);
    bins[k].phi_centre = width * (static_cast<double>(k) + 0.5);
  }
  bins.back().phi_hi = 180.0;
  auto bin_of = [&](double phi) {
    const double k = std::floor(phi / width);
    return std::min(static_cast<std::size_t>(std::max(k, 0.0)), n - 1);
  };
  for (const PairForce& pair : pairs) {
    const double n_z = std::clamp(pair.normal.z() / pair.normal.norm(), -1.0, 1.0);
    const double phi = std::acos(n_z) * 180.0 / std::numbers::pi;
    // The entry at 180 - phi goes to the mirror bin, so the result is symmetric exactly (phi on
    // a bin edge, e.g. 90 degrees for an even bin count, is split between the two mirror bins).
    const std::size_t k = bin_of(phi);
    for (const std::size_t bin : {k, n - 1 - k}) {
      ++bins[bin].count;
      sums[bin] += pair.normal_force;
    }
  }
  double largest = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    if (bins[k].count > 0)
      bins[k].mean_normal_force = sums[k] / bins[k].count;
    largest = std::max(largest, bins[k].mean_normal_force);
  }
  if (!(largest > 0.0))
    return Error::invalid_argument("pairs: no positive normal force");
  for (AngularBin& bin : bins)
    bin.normalised = bin.mean_normal_force / largest;
  return bins;
}

Result<std::vector<int>> coordination_numbers(std::span<const PairForce> pairs, int grain_count) {
  if (grain_count < 0)
    return Error::invalid_argument("grain_count must be >= 0, got " + std::to_string(grain_count));
  if (Status status =
          check_pair_indices(pairs, static_cast<std::size_t>(grain_count), "[0, grain_count)");
      !status)
    return status.error();
  // Pairs may come unmerged (e.g. concatenated from several sources): count distinct partners.
  std::vector<std::pair<int, int>> distinct;
  distinct.reserve(pairs.size());
  for (const PairForce& pair : pairs)
    if (pair.normal_force > 0.0 && pair.grain_a != pair.grain_b)
      distinct.emplace_back(std::min(pair.grain_a, pair.grain_b),
                            std::max(pair.grain_a, pair.grain_b));
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  std::vector<int> coordination(static_cast<std::size_t>(grain_count), 0);
  for (const auto& [a, b] : distinct) {
    ++coordination[a];
    ++coordination[b];
  }
  return coordination;
}

Result<std::vector<SizeBin>> mean_by_size(std::span<const double> values,
                                          std::span<const double> diameters, int bin_count,
                                          double reference_diameter) {
  if (diameters.empty())
    return Error::invalid_argument("diameters: empty");
  if (values.size() != diameters.size())
    return Error::invalid_argument("values has " + std::to_string(values.size()) +
                                   " entries, diameters has " + std::to_string(diameters.size()));
  if (bin_count < 1)
    return Error::invalid_argument("bin_count must be >= 1, got " + std::to_string(bin_count));
  if (!(reference_diameter >= 0.0) || !std::isfinite(reference_diameter))
    return Error::invalid_argument(
        "reference_diameter must be >= 0 (0: the largest diameter), got " +
        std::to_string(reference_diameter));
  double largest = 0.0;
  for (std::size_t i = 0; i < diameters.size(); ++i) {
    if (!(diameters[i] > 0.0) || !std::isfinite(diameters[i]))
      return Error::invalid_argument("diameters[" + std::to_string(i) + "] must be > 0, got " +
                                     std::to_string(diameters[i]));
    if (!std::isfinite(values[i]))
      return Error::invalid_argument("values[" + std::to_string(i) + "] is not finite");
    largest = std::max(largest, diameters[i]);
  }
  const double d_max = reference_diameter > 0.0 ? reference_diameter : largest;
  const std::size_t n = static_cast<std::size_t>(bin_count);
  const double width = 1.0 / bin_count;
  std::vector<SizeBin> bins(n);
  std::vector<double> sums(n, 0.0), squares(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    bins[k].x_lo = width * static_cast<double>(k);
    bins[k].x_hi = width * static_cast<double>(k + 1);
    bins[k].x_centre = width * (static_cast<double>(k) + 0.5);
  }
  bins.back().x_hi = 1.0;
  std::vector<std::size_t> bin_of(diameters.size(), n);
  for (std::size_t i = 0; i < diameters.size(); ++i) {
    const double x = diameters[i] / d_max;
    if (x > 1.0)
      continue;
    const std::size_t k = std::min(static_cast<std::size_t>(x / width), n - 1);
    bin_of[i] = k;
    ++bins[k].count;
    sums[k] += values[i];
  }
  for (std::size_t k = 0; k < n; ++k)
    if (bins[k].count > 0)
      bins[k].mean = sums[k] / bins[k].count;
  for (std::size_t i = 0; i < diameters.size(); ++i)
    if (bin_of[i] < n)
      squares[bin_of[i]] += (values[i] - bins[bin_of[i]].mean) * (values[i] - bins[bin_of[i]].mean);
  for (std::size_t k = 0; k < n; ++k)
    if (bins[k].count > 1)
      bins[k].standard_deviation = std::sqrt(squares[k] / (bins[k].count - 1));
  return bins;
}

Result<std::vector<SizeBin>> coordination_by_size(std::span<const int> coordination,
                                                  std::span<const double> diameters, int bin_count,
                                                  double reference_diameter) {
  const std::vector<double> values(coordination.begin(), coordination.end());
  return mean_by_size(values, diameters, bin_count, reference_diameter);
}

Result<ExponentialFit> fit_size_bins_exponential(std::span<const SizeBin> bins, double x_lo,
                                                 double x_hi) {
  std::vector<double> centres, means;
  for (const SizeBin& bin : bins) {
    if (bin.count > 0) {
      centres.push_back(bin.x_centre);
      means.push_back(bin.mean);
    }
  }
  return fit_exponential(centres, means, x_lo, x_hi);
}

Result<std::vector<ForceEdge>> force_network(std::span<const PairForce> pairs,
                                             std::span<const Vec3> positions) {
  if (Status status = check_pair_indices(pairs, positions.size(), "positions"); !status)
    return status.error();
  std::vector<ForceEdge> edges;
  edges.reserve(pairs.size());
  for (const PairForce& pair : pairs)
    edges.push_back({pair.grain_a, pair.grain_b, positions[pair.grain_a], positions[pair.grain_b],
                     pair.normal_force});
  return edges;
}

std::vector<double> grain_diameters(const dynamics::World& world) {
  std::vector<double> diameters;
  diameters.reserve(world.bodies().size());
  for (const dynamics::Body& body : world.bodies())
    diameters.push_back(body.shape ? body.shape->diameter : 0.0);
  return diameters;
}

std::vector<Vec3> grain_positions(const dynamics::World& world) {
  std::vector<Vec3> positions;
  positions.reserve(world.bodies().size());
  for (const dynamics::Body& body : world.bodies())
    positions.push_back(body.position);
  return positions;
}

Result<std::vector<int>> grain_generations(const dynamics::World& world,
                                           std::span<const fracture::FragmentRecord> records) {
  std::unordered_map<std::uint64_t, int> generation_of;
  generation_of.reserve(records.size());
  for (const fracture::FragmentRecord& record : records)
    generation_of[record.id] = record.generation;
  std::vector<int> generations;
  generations.reserve(world.bodies().size());
  for (std::size_t i = 0; i < world.bodies().size(); ++i) {
    const auto found = generation_of.find(world.bodies()[i].id);
    if (found == generation_of.end())
      return Error::invalid_argument("records: no record for body " + std::to_string(i) + " (id " +
                                     std::to_string(world.bodies()[i].id) + ")");
    generations.push_back(found->second);
  }
  return generations;
}

}  // namespace crush::analysis

#include "crush/analysis/psd.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

namespace crush::analysis {
namespace {

Status check_samples(std::span<const SizeSample> samples, double reference_diameter) {
  if (samples.empty())
    return Error::invalid_argument("samples: empty");
  if (!(reference_diameter >= 0.0) || !std::isfinite(reference_diameter))
    return Error::invalid_argument(
        "reference_diameter must be >= 0 (0: the largest diameter), got " +
        std::to_string(reference_diameter));
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!(samples[i].diameter > 0.0) || !std::isfinite(samples[i].diameter))
      return Error::invalid_argument("samples[" + std::to_string(i) +
                                     "].diameter must be > 0, got " +
                                     std::to_string(samples[i].diameter));
    if (!(samples[i].volume >= 0.0) || !std::isfinite(samples[i].volume))
      return Error::invalid_argument("samples[" + std::to_string(i) +
                                     "].volume must be >= 0, got " +
                                     std::to_string(samples[i].volume));
  }
  return Status::Ok();
}

double reference_of(std::span<const SizeSample> samples, double reference_diameter) {
  if (reference_diameter > 0.0)
    return reference_diameter;
  double largest = 0.0;
  for (const SizeSample& s : samples)
    largest = std::max(largest, s.diameter);
  return largest;
}

double measure_of(const fracture::LoadState& state, LoadMeasure measure) {
  return measure == LoadMeasure::kPlateDisplacement ? state.plate_displacement : state.plate_load;
}

}  // namespace

Result<std::vector<SizeSample>> population_at_step(
    std::span<const fracture::FragmentRecord> records, std::int64_t step) {
  std::vector<SizeSample> population;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const fracture::FragmentRecord& record = records[i];
    if (!(record.diameter > 0.0))
      return Error::invalid_argument("records[" + std::to_string(i) +
                                     "].diameter must be > 0, got " +
                                     std::to_string(record.diameter));
    if (!(record.volume >= 0.0))
      return Error::invalid_argument("records[" + std::to_string(i) +
                                     "].volume must be >= 0, got " + std::to_string(record.volume));
    if (record.birth.step > step)
      continue;
    if (record.death == fracture::DeathReason::kSplit && record.death_step <= step)
      continue;
    population.push_back({record.diameter, record.volume});
  }
  if (population.empty())
    return Error::invalid_argument("records: none born at or before step " + std::to_string(step));
  return population;
}

Result<std::int64_t> last_step_at_or_below(std::span<const fracture::LoadState> history,
                                           LoadMeasure measure, double threshold) {
  if (history.empty())
    return Error::invalid_argument("history: empty");
  bool found = false;
  std::int64_t best = 0;
  for (const fracture::LoadState& state : history) {
    if (measure_of(state, measure) <= threshold && (!found || state.step > best)) {
      best = state.step;
      found = true;
    }
  }
  if (!found)
    return Error::invalid_argument(
        std::string("threshold: every entry of history has a larger ") +
        (measure == LoadMeasure::kPlateDisplacement ? "plate_displacement" : "plate_load") +
        " than " + std::to_string(threshold));
  return best;
}

std::vector<fracture::LoadState> birth_load_history(
    std::span<const fracture::FragmentRecord> records) {
  std::vector<fracture::LoadState> history;
  history.reserve(records.size());
  for (const fracture::FragmentRecord& record : records)
    history.push_back(record.birth);
  std::stable_sort(
      history.begin(), history.end(),
      [](const fracture::LoadState& a, const fracture::LoadState& b) { return a.step < b.step; });
  history.erase(std::unique(history.begin(), history.end(),
                            [](const fracture::LoadState& a, const fracture::LoadState& b) {
                              return a.step == b.step;
                            }),
                history.end());
  return history;
}

Result<std::vector<SizeSample>> population_at(std::span<const fracture::FragmentRecord> records,
                                              LoadMeasure measure, double threshold) {
  if (records.empty())
    return Error::invalid_argument("records: empty");
  const std::vector<fracture::LoadState> history = birth_load_history(records);
  Result<std::int64_t> step = last_step_at_or_below(history, measure, threshold);
  if (!step)
    return step.error();
  return population_at_step(records, *step);
}

Result<std::vector<double>> normalised_diameters(std::span<const SizeSample> samples,
                                                 double reference_diameter) {
  if (Status status = check_samples(samples, reference_diameter); !status)
    return status.error();
  const double d_max = reference_of(samples, reference_diameter);
  std::vector<double> x(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i)
    x[i] = samples[i].diameter / d_max;
  return x;
}

Result<CumulativeVolumeFraction> cumulative_volume_fraction(std::span<const SizeSample> samples,
                                                            double reference_diameter) {
  if (Status status = check_samples(samples, reference_diameter); !status)
    return status.error();
  const double d_max = reference_of(samples, reference_diameter);
  std::vector<std::size_t> order(samples.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return samples[a].diameter < samples[b].diameter;
  });
  double total = 0.0;
  for (std::size_t i : order)
    total += samples[i].volume;
  if (!(total > 0.0))
    return Error::invalid_argument("samples: total volume must be > 0");
  CumulativeVolumeFraction cvf;
  cvf.reference_diameter = d_max;
  cvf.x.reserve(samples.size());
  cvf.fraction.reserve(samples.size());
  double running = 0.0;
  for (std::size_t i : order) {
    running += samples[i].volume;
    cvf.x.push_back(samples[i].diameter / d_max);
    cvf.fraction.push_back(std::min(running / total, 1.0));
  }
  cvf.fraction.back() = 1.0;  // exact, whatever the summation round-off
  return cvf;
}

Result<BinnedDensity> log_binned_density(std::span<const SizeSample> samples, const LogBins& bins,
                                         double reference_diameter) {
  if (!(bins.x_min > 0.0) || !(bins.x_max > bins.x_min) || !std::isfinite(bins.x_max))
    return Error::invalid_argument(
        "bins: need 0 < x_min < x_max, got x_min = " + std::to_string(bins.x_min) +
        ", x_max = " + std::to_string(bins.x_max));
  if (bins.bin_count < 1)
    return Error::invalid_argument("bins.bin_count must be >= 1, got " +
                                   std::to_string(bins.bin_count));
  Result<std::vector<double>> normalised = normalised_diameters(samples, reference_diameter);
  if (!normalised)
    return normalised.error();
  const std::size_t n = static_cast<std::size_t>(bins.bin_count);
  BinnedDensity density;
  density.reference_diameter = reference_of(samples, reference_diameter);
  density.edges.resize(n + 1);
  const double log_lo = std::log(bins.x_min);
  const double log_width = (std::log(bins.x_max) - log_lo) / static_cast<double>(n);
  for (std::size_t k = 0; k <= n; ++k)
    density.edges[k] = std::exp(log_lo + log_width * static_cast<double>(k));
  density.edges.front() = bins.x_min;
  density.edges.back() = bins.x_max;
  density.centres.resize(n);
  for (std::size_t k = 0; k < n; ++k)
    density.centres[k] = std::sqrt(density.edges[k] * density.edges[k + 1]);
  density.counts.assign(n, 0);
  std::vector<double> volume(n, 0.0);
  int inside = 0;
  double inside_volume = 0.0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const double x = (*normalised)[i];
    if (x < bins.x_min) {
      ++density.below;
      continue;
    }
    if (x > bins.x_max) {
      ++density.above;
      continue;
    }
    // First edge above x, less one; x = x_max belongs to the last bin.
    const auto upper = std::upper_bound(density.edges.begin(), density.edges.end(), x);
    std::size_t bin = static_cast<std::size_t>(upper - density.edges.begin());
    bin = bin == 0 ? 0 : std::min(bin - 1, n - 1);
    ++density.counts[bin];
    volume[bin] += samples[i].volume;
    ++inside;
    inside_volume += samples[i].volume;
  }
  if (inside == 0)
    return Error::invalid_argument("bins: no sample has x = d / d_max in [x_min, x_max]");
  density.number_density.resize(n);
  density.volume_density.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double width = density.edges[k + 1] - density.edges[k];
    density.number_density[k] = density.counts[k] / (static_cast<double>(inside) * width);
    density.volume_density[k] = inside_volume > 0.0 ? volume[k] / (inside_volume * width) : 0.0;
  }
  return density;
}

}  // namespace crush::analysis

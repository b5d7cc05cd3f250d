// Particle size distributions of x = d / d_max (the paper's secs. 3.1 and 3.2) and the fragment
// population they are measured on. Diameters are those of the minimal enclosing sphere
// (GrainShape::diameter); lengths and volumes in the caller's consistent units.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "crush/common/result.h"
#include "crush/fracture/fracture.h"

namespace crush::analysis {

// One grain or fragment of a sample.
struct SizeSample {
  double diameter = 0.0;  // d (length), > 0
  double volume = 0.0;    // (length^3), >= 0
};

// --- The population at a moment ---------------------------------------------------------------

// The fragments present just after the fracture pass of `step`: every record born at or before
// `step` that has not split at or before it. Fragments that left the simulation (generation limit,
// size cut-off) stay in the sample: they were produced and are part of the distribution; only
// split parents are replaced (by their children). Error if no record is born by `step` or a record
// has a non-positive diameter or a negative volume.
Result<std::vector<SizeSample>> population_at_step(
    std::span<const fracture::FragmentRecord> records, std::int64_t step);

enum class LoadMeasure {
  kPlateDisplacement,  // LoadState::plate_displacement, u_z (length)
  kPlateLoad,          // LoadState::plate_load, F (force)
};

// The step of the last entry of `history` (in step order) whose measure is <= threshold. Error if
// `history` is empty or every entry exceeds the threshold.
Result<std::int64_t> last_step_at_or_below(std::span<const fracture::LoadState> history,
                                           LoadMeasure measure, double threshold);

// The load states at which the population changed: the birth states of the records, sorted by
// step, one per step. Splits and departures happen only at births, so the population at the last
// of these with u_z <= u (or F <= F0) is the population at the last step of the run with u_z <= u,
// provided the measure grows with the step (loading).
std::vector<fracture::LoadState> birth_load_history(
    std::span<const fracture::FragmentRecord> records);

// population_at_step at last_step_at_or_below(birth_load_history(records), measure, threshold).
Result<std::vector<SizeSample>> population_at(std::span<const fracture::FragmentRecord> records,
                                              LoadMeasure measure, double threshold);

// --- Distributions ----------------------------------------------------------------------------

// x_i = d_i / d_max with d_max = reference_diameter if > 0, else the largest diameter of the
// sample. Error if the sample is empty, a diameter is not > 0, or the reference is negative.
Result<std::vector<double>> normalised_diameters(std::span<const SizeSample> samples,
                                                 double reference_diameter = 0.0);

// CVF(x_(k)) = sum_{i <= k} V_(i) / sum_i V_i over the sample sorted by x (ties kept, so x is
// non-decreasing); fraction runs from V_(1) / V > 0 to exactly 1 at the largest x.
struct CumulativeVolumeFraction {
  std::vector<double> x;            // sorted d / d_max
  std::vector<double> fraction;     // CVF at x, non-decreasing, last = 1
  double reference_diameter = 0.0;  // the d_max used (length)
};

// Error as normalised_diameters, or if the total volume is not > 0.
Result<CumulativeVolumeFraction> cumulative_volume_fraction(std::span<const SizeSample> samples,
                                                            double reference_diameter = 0.0);

// Logarithmic bins of x: edges x_min q^k, k = 0..bin_count, q = (x_max / x_min)^(1/bin_count).
struct LogBins {
  double x_min = 1e-2;  // lowest edge, in (0, x_max)
  double x_max = 1.0;   // highest edge (d / d_max = 1)
  int bin_count = 20;   // >= 1
};

// Number and volume densities on log bins, each normalised so that sum_b density_b w_b = 1,
// w_b = edge_{b+1} - edge_b, over the samples inside [x_min, x_max] (x = x_max in the last bin):
//   number_density_b = N_b / (N_in w_b),   volume_density_b = V_b / (V_in w_b).
struct BinnedDensity {
  std::vector<double> edges;           // bin_count + 1, geometric
  std::vector<double> centres;         // sqrt(edge_b edge_{b+1})
  std::vector<int> counts;             // N_b
  std::vector<double> number_density;  // per unit x
  std::vector<double> volume_density;  // per unit x (zero everywhere if V_in = 0)
  int below = 0;                       // samples with x < x_min (not in the densities)
  int above = 0;                       // samples with x > x_max
  double reference_diameter = 0.0;     // the d_max used (length)
};

// Error as normalised_diameters, for a bad LogBins, or if no sample falls inside the bins.
Result<BinnedDensity> log_binned_density(std::span<const SizeSample> samples, const LogBins& bins,
                                         double reference_diameter = 0.0);

}  // namespace crush::analysis

// `crush plot`: a data file, a gnuplot script and the PNG, side by side: for --out F.png the
// data goes to F.csv and the script to F.gp (rerun `gnuplot F.gp` after editing it).
//   series  F [kN] (left axis: the applied F(t) under force control, else the contact-force
//           peak per sample) and A [cm^2] (right axis) against u_z [cm] of one job,
//   psd     the cumulative volume fraction against d/d_max (log axis) where it changes, the
//           mean +- sd band over realizations and the log-normal fit; the title names the
//           scene and the snapshot;
//   density with --density: the number density of d/d_max on log-log axes and the power law
//           fitted above 0.2 d_max, the packed bed's figure.
#pragma once

#include <string>
#include <vector>

#include <grpcpp/support/status.h>

#include "crush/v1/crush_service.pb.h"

namespace crush::client {

struct PlotFiles {
  std::string png;
  std::string data;    // csv
  std::string script;  // gnuplot

  static PlotFiles for_png(const std::string& png);
};

// The force curve of a series plot: the applied F(t) under force control (the paper's F, and
// the load the run's stop compares), else the plate's contact-force peak per sample.
enum class ForceCurve { kPeakContactForce, kAppliedLoad };

// Draws u_z against the force and the fracture area from series_table's CSV (format.h), whose
// columns are looked up by their headers in `columns`.
std::string series_plot_script(const PlotFiles& files, const std::string& title,
                               const std::vector<std::string>& columns, ForceCurve force);
// x_low: the smallest d/d_max plotted.
std::string distribution_plot_script(const PlotFiles& files, const std::string& title,
                                     const crush::v1::Distribution& distribution, double x_low);
// The picture of a PSD that `crush plot --height/--load` draws.
enum class PsdPicture { kCumulativeVolume, kNumberDensity };
// The power law n(x) = a x^-alpha through the density's bins at and above the fit's own
// power_law_x_min, a by least squares in log n at the fitted alpha (the fit gives alpha alone).
// 0 without a fit or without a bin of positive density in its range.
double power_law_amplitude(const crush::v1::Distribution& distribution);
std::string density_plot_script(const PlotFiles& files, const std::string& title,
                                const crush::v1::Distribution& distribution);

// INVALID_ARGUMENT when a file cannot be written, FAILED_PRECONDITION when gnuplot is missing
// or fails (with its first line of output).
grpc::Status plot_series(const crush::v1::GetSeriesResponse& series, const std::string& title,
                         const PlotFiles& files);
grpc::Status plot_distribution(const crush::v1::Distribution& distribution,
                               const std::string& title, const PlotFiles& files,
                               PsdPicture picture);

}  // namespace crush::client

#include "jobs/distribution.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <set>

#include "crush/analysis/psd_recipe.h"

namespace crush::jobs {
namespace {

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

std::string list_of(const std::vector<double>& values) {
  std::string text;
  for (double v : values)
    text += (text.empty() ? "" : ", ") + number(v);
  return text;
}

// Sweep values are the doubles the caller sent at CreateStudy; a value typed again parses to
// the same double, and the tolerance only forgives a last-digit rounding elsewhere.
bool same_value(double a, double b) {
  return std::abs(a - b) <= 1e-12 * std::max({1.0, std::abs(a), std::abs(b)});
}

std::string job_name(const std::string& study_id, const std::string& job_id) {
  return "studies/" + study_id + "/jobs/" + job_id;
}

// The sweep value whose realizations are aggregated; nullopt: the study has no sweep.
Result<std::optional<double>> chosen_sweep_value(const crush::v1::GetDistributionRequest& request,
                                                 const DistributionSource& source) {
  if (source.sweep_field.empty() || source.sweep_values.empty()) {
    if (request.has_sweep_value()) {
      return Error::invalid_argument("sweep_value: studies/" + source.study_id +
                                     " has no sweep; leave sweep_value unset");
    }
    return std::optional<double>();
  }
  if (!request.has_sweep_value()) {
    if (source.sweep_values.size() == 1)
      return std::optional<double>(source.sweep_values.front());
    if (source.jobs.size() == 1)  // a job has exactly one value
      return std::optional<double>(source.jobs.front().sweep_value);
    return Error::invalid_argument(
        "sweep_value: studies/" + source.study_id + " sweeps " + source.sweep_field + " over " +
        list_of(source.sweep_values) +
        "; give one of them (realizations of different sweep values are never pooled)");
  }
  for (double value : source.sweep_values) {
    if (same_value(value, request.sweep_value()))
      return std::optional<double>(value);
  }
  return Error::invalid_argument("sweep_value: must be one of " + list_of(source.sweep_values) +
                                 " (" + source.sweep_field + "), got " +
                                 number(request.sweep_value()));
}

}  // namespace

Result<crush::v1::Distribution> distribution_of(const crush::v1::GetDistributionRequest& request,
                                                const DistributionSource& source) {
  if (request.at_case() == crush::v1::GetDistributionRequest::AT_NOT_SET) {
    return Error::invalid_argument("at: one of plate_height (m) or plate_load (N) is required");
  }
  const int bins = request.bins() == 0 ? 20 : request.bins();
  if (bins < 2 || bins > 200)
    return Error::invalid_argument("bins: must be in [2, 200], got " + std::to_string(bins));
  const bool by_height = request.at_case() == crush::v1::GetDistributionRequest::kPlateHeight;
  const std::string trigger = by_height ? "height" : "load";
  const char* unit = by_height ? " m" : " N";
  const double wanted = by_height ? request.plate_height() : request.plate_load();
  if (!std::isfinite(wanted) || wanted <= 0.0) {
    return Error::invalid_argument(
        std::string(by_height ? "plate_height: must be > 0 m" : "plate_load: must be > 0 N") +
        " and finite, got " + number(wanted));
  }
  Result<std::optional<double>> sweep_value = chosen_sweep_value(request, source);
  if (!sweep_value)
    return sweep_value.error();
  if (*sweep_value && source.jobs.size() == 1 &&
      !same_value(**sweep_value, source.jobs.front().sweep_value)) {
    return Error::invalid_argument(
        "sweep_value: " + job_name(source.study_id, source.jobs.front().id) + " has sweep value " +
        number(source.jobs.front().sweep_value) + ", got " + number(**sweep_value));
  }
  std::set<std::string> included_jobs;
  for (const storage::JobRow& job : source.jobs) {
    if (!*sweep_value || same_value(job.sweep_value, **sweep_value))
      included_jobs.insert(job.id);
  }

  // The recorded targets of this kind, and the one that answers the request.
  std::set<double> targets;
  for (const storage::PsdRow& row : source.snapshots) {
    if (row.trigger == trigger && included_jobs.count(row.job_id))
      targets.insert(row.target);
  }
  const std::string what = source.jobs.size() == 1
                               ? job_name(source.study_id, source.jobs.front().id)
                               : "studies/" + source.study_id;
  if (targets.empty()) {
    return Error{ErrorCode::kNotFound, "no PSD snapshot at a plate " + trigger + " for " + what +
                                           " (ask for outputs.psd_" + trigger + "s)"};
  }
  std::optional<double> target;
  if (by_height) {  // at or just below: the largest target <= h
    for (double t : targets) {
      if (t <= wanted)
        target = t;
    }
  } else {  // at or just above: the smallest target >= F
    for (auto t = targets.rbegin(); t != targets.rend(); ++t) {
      if (*t >= wanted)
        target = *t;
    }
  }
  if (!target) {
    return Error{ErrorCode::kNotFound,
                 "no PSD snapshot of " + what + " at or " +
                     (by_height ? "below plate_height " : "above plate_load ") + number(wanted) +
                     unit + ": the recorded " + trigger + "s are " +
                     list_of({targets.begin(), targets.end()}) + unit + " (from " +
                     number(*targets.begin()) + " to " + number(*targets.rbegin()) + unit + ")"};
  }

  crush::v1::Distribution distribution;
  distribution.set_name(request.name());
  distribution.set_sweep_field(*sweep_value ? source.sweep_field : "");
  distribution.set_sweep_value(sweep_value->value_or(0.0));
  std::vector<std::vector<analysis::SizeSample>> realizations;
  std::set<std::string> answered;
  for (const storage::PsdRow& row : source.snapshots) {
    if (row.trigger != trigger || row.target != *target || !included_jobs.count(row.job_id) ||
        !answered.insert(row.job_id).second)
      continue;
    std::vector<analysis::SizeSample> sample;
    for (std::size_t i = 0; i < row.diameters.size(); ++i)
      sample.push_back({row.diameters[i], row.volumes[i]});
    realizations.push_back(std::move(sample));
    crush::v1::SnapshotUsed* used = distribution.add_snapshots();
    used->set_job(job_name(source.study_id, row.job_id));
    used->set_trigger(row.trigger);
    used->set_target(row.target);
    used->set_plate_height(row.plate_height);
    used->set_plate_force(row.plate_force);
    used->set_step(row.step);
    used->set_fragments(static_cast<int>(row.diameters.size()));
    std::vector<double> same_step;
    for (const storage::PsdRow& other : source.snapshots) {
      if (other.job_id == row.job_id && other.index != row.index && other.step >= 0 &&
          other.step == row.step) {
        used->add_same_step_targets(other.target);
        same_step.push_back(other.target);
      }
    }
    if (!same_step.empty()) {
      distribution.add_warnings(used->job() + ": the snapshot for " + trigger + " " +
                                number(row.target) + unit + " was taken in step " +
                                std::to_string(row.step) + " with those for " + list_of(same_step) +
                                ": one state under several targets (h " + number(row.plate_height) +
                                " m, F " + number(row.plate_force) + " N)");
    }
  }
  for (const storage::JobRow& job : source.jobs) {
    if (included_jobs.count(job.id) && !answered.count(job.id)) {
      distribution.add_warnings(job_name(source.study_id, job.id) + " has no snapshot at " +
                                trigger + " " + number(*target) + unit + " (stop reason '" +
                                job.stop_reason + "'); it is not in the aggregate");
    }
  }

  analysis::PsdRecipe recipe;
  recipe.bin_count = bins;
  Result<analysis::PsdMeasurement> m = analysis::measure_psd(realizations, recipe);
  if (!m)
    return m.error();
  distribution.set_realizations(m->realizations);
  distribution.set_fragments(m->fragments);
  for (std::size_t i = 0; i < m->x.size(); ++i) {
    distribution.add_x(m->x[i]);
    distribution.add_cumulative_volume_fraction(m->cvf_mean[i]);
    distribution.add_cumulative_volume_fraction_sd(m->cvf_sd[i]);
  }
  if (m->density) {
    for (std::size_t b = 0; b < m->density->centres.size(); ++b) {
      distribution.add_bin_centres(m->density->centres[b]);
      distribution.add_number_density(m->density->number_density[b]);
      distribution.add_volume_density(m->density->volume_density[b]);
    }
  }
  if (m->log_normal) {
    distribution.set_log_normal_mu(m->log_normal->parameters.mu);
    distribution.set_log_normal_sigma(m->log_normal->parameters.sigma);
  }
  distribution.set_log_normal_fragments(m->log_normal_fragments);
  distribution.set_log_normal_meaningful(m->log_normal_meaningful);
  if (m->power_law) {
    distribution.set_power_law_alpha(m->power_law->alpha);
    distribution.set_power_law_alpha_error(m->power_law->standard_error);
  }
  distribution.set_power_law_fragments(m->power_law_fragments);
  distribution.set_power_law_meaningful(m->power_law_meaningful);
  for (const std::string& warning : analysis::fit_warnings(*m, recipe))
    distribution.add_warnings(warning);
  return distribution;
}

}  // namespace crush::jobs

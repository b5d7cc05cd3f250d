#include "jobs/snapshot_query.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <set>

#include "crush/analysis/network_recipe.h"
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

// The sweep value whose realizations are pooled; nullopt: the study has no sweep.
Result<std::optional<double>> chosen_sweep_value(const std::optional<double>& requested,
                                                 const StudyJobs& study) {
  if (study.sweep_field.empty() || study.sweep_values.empty()) {
    if (requested) {
      return Error::invalid_argument("sweep_value: studies/" + study.study_id +
                                     " has no sweep; leave sweep_value unset");
    }
    return std::optional<double>();
  }
  if (!requested) {
    if (study.sweep_values.size() == 1)
      return std::optional<double>(study.sweep_values.front());
    if (study.jobs.size() == 1)  // a job has exactly one value
      return std::optional<double>(study.jobs.front().sweep_value);
    return Error::invalid_argument(
        "sweep_value: studies/" + study.study_id + " sweeps " + study.sweep_field + " over " +
        list_of(study.sweep_values) +
        "; give one of them (realizations of different sweep values are never pooled)");
  }
  for (double value : study.sweep_values) {
    if (same_value(value, *requested))
      return std::optional<double>(value);
  }
  return Error::invalid_argument("sweep_value: must be one of " + list_of(study.sweep_values) +
                                 " (" + study.sweep_field + "), got " + number(*requested));
}

// A stored snapshot as the choice sees it.
struct Candidate {
  std::string job_id;
  int index = 0;
  double target = 0.0;
  std::int64_t step = -1;  // -1: not recorded
};

// The snapshots that answer a request: one per pooled job that has the chosen target.
struct Choice {
  std::optional<double> sweep_value;
  double target = 0.0;
  std::vector<std::size_t> chosen;             // indices into the candidates, in job order
  std::vector<std::vector<double>> same_step;  // per chosen: the job's other targets in its step
  std::vector<std::string> warnings;
};

// Why a job of the study has no snapshot at the asked target: how it ended, or that it has not.
std::string why_missing(const storage::JobRow& job) {
  switch (job.state) {
    case storage::JobState::kQueued:
      return "it has not started";
    case storage::JobState::kRunning:
    case storage::JobState::kCancelling:
      return "it is still running";
    case storage::JobState::kFailed:
      return "it failed";
    case storage::JobState::kCancelled:
      return "it was cancelled";
    case storage::JobState::kSucceeded:
      break;
  }
  return "it stopped on '" + job.stop_reason + "' before the target";
}

struct Ask {
  std::optional<double> sweep_value;
  double wanted = 0.0;
  bool at_or_below = false;  // heights: at or just below; loads: at or just above
  std::string kind;          // "PSD" or "network"
  std::string trigger;       // "height" or "load"
  const char* unit = " N";
  std::string outputs_field;  // where a scene asks for them, e.g. outputs.network_loads
};

// The recorded target nearest the one asked for: for heights the largest at or below it, for
// loads the smallest at or above it.
Result<double> nearest_target(const Ask& ask, const std::set<double>& targets,
                              const std::string& what) {
  std::optional<double> target;
  if (ask.at_or_below) {  // the largest target <= wanted
    for (double t : targets) {
      if (t <= ask.wanted)
        target = t;
    }
  } else {  // the smallest target >= wanted
    for (auto t = targets.rbegin(); t != targets.rend(); ++t) {
      if (*t >= ask.wanted)
        target = *t;
    }
  }
  if (!target) {
    return Error{ErrorCode::kNotFound,
                 "no " + ask.kind + " snapshot of " + what + " at or " +
                     (ask.at_or_below ? "below plate_height " : "above plate_load ") +
                     number(ask.wanted) + ask.unit + ": the recorded " + ask.trigger + "s are " +
                     list_of({targets.begin(), targets.end()}) + ask.unit + " (from " +
                     number(*targets.begin()) + " to " + number(*targets.rbegin()) + ask.unit +
                     ")"};
  }
  return *target;
}

Result<Choice> choose(const Ask& ask, const StudyJobs& study,
                      const std::vector<Candidate>& candidates) {
  Result<std::optional<double>> sweep_value = chosen_sweep_value(ask.sweep_value, study);
  if (!sweep_value)
    return sweep_value.error();
  if (*sweep_value && study.jobs.size() == 1 &&
      !same_value(**sweep_value, study.jobs.front().sweep_value)) {
    return Error::invalid_argument(
        "sweep_value: " + job_name(study.study_id, study.jobs.front().id) + " has sweep value " +
        number(study.jobs.front().sweep_value) + ", got " + number(**sweep_value));
  }
  std::set<std::string> pooled;
  for (const storage::JobRow& job : study.jobs) {
    if (!*sweep_value || same_value(job.sweep_value, **sweep_value))
      pooled.insert(job.id);
  }
  std::set<double> targets;
  for (const Candidate& c : candidates) {
    if (pooled.count(c.job_id))
      targets.insert(c.target);
  }
  const std::string what = study.jobs.size() == 1 ? job_name(study.study_id, study.jobs.front().id)
                                                  : "studies/" + study.study_id;
  if (targets.empty()) {
    return Error{ErrorCode::kNotFound, "no " + ask.kind + " snapshot at a plate " + ask.trigger +
                                           " for " + what + " (ask for " + ask.outputs_field + ")"};
  }
  Result<double> target = nearest_target(ask, targets, what);
  if (!target)
    return target.error();
  Choice choice;
  choice.sweep_value = *sweep_value;
  choice.target = *target;
  std::set<std::string> answered;
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const Candidate& c = candidates[i];
    if (c.target != *target || !pooled.count(c.job_id) || !answered.insert(c.job_id).second)
      continue;
    choice.chosen.push_back(i);
    std::vector<double> same;
    for (const Candidate& other : candidates) {
      if (other.job_id == c.job_id && other.index != c.index && c.step >= 0 && other.step == c.step)
        same.push_back(other.target);
    }
    if (!same.empty()) {
      choice.warnings.push_back(job_name(study.study_id, c.job_id) + ": the " + ask.kind +
                                " snapshot for " + ask.trigger + " " + number(c.target) + ask.unit +
                                " was taken in step " + std::to_string(c.step) +
                                " with those for " + list_of(same) +
                                ": one state under several targets");
    }
    choice.same_step.push_back(std::move(same));
  }
  for (const storage::JobRow& job : study.jobs) {
    if (pooled.count(job.id) && !answered.count(job.id)) {
      choice.warnings.push_back(job_name(study.study_id, job.id) + " has no " + ask.kind +
                                " snapshot at " + ask.trigger + " " + number(*target) + ask.unit +
                                " (" + why_missing(job) + "); it is not in the aggregate");
    }
  }
  return choice;
}

Result<double> checked_load(double load) {
  if (!std::isfinite(load) || load <= 0.0)
    return Error::invalid_argument("plate_load: must be > 0 N and finite, got " + number(load));
  return load;
}

// What a DistributionQuery asks for, its fields checked.
Result<Ask> psd_ask(const DistributionQuery& query) {
  if (!query.plate_height && !query.plate_load) {
    return Error::invalid_argument("at: one of plate_height (m) or plate_load (N) is required");
  }
  const int bins = query.bins == 0 ? 20 : query.bins;
  if (bins < 2 || bins > 200)
    return Error::invalid_argument("bins: must be in [2, 200], got " + std::to_string(bins));
  const bool by_height = query.plate_height.has_value();
  Ask ask;
  ask.wanted = by_height ? *query.plate_height : *query.plate_load;
  if (!std::isfinite(ask.wanted) || ask.wanted <= 0.0) {
    return Error::invalid_argument(
        std::string(by_height ? "plate_height: must be > 0 m" : "plate_load: must be > 0 N") +
        " and finite, got " + number(ask.wanted));
  }
  ask.sweep_value = query.sweep_value;
  ask.at_or_below = by_height;
  ask.kind = "PSD";
  ask.trigger = by_height ? "height" : "load";
  ask.unit = by_height ? " m" : " N";
  ask.outputs_field = by_height ? "outputs.psd_heights" : "outputs.psd_loads";
  return ask;
}

// The fields every answer has: its name, the pooled sweep value and the choice's warnings.
void describe_choice(const std::string& name, const StudyJobs& study, const Choice& choice,
                     SnapshotAnswer& answer) {
  answer.name = name;
  answer.sweep_field = choice.sweep_value ? study.sweep_field : "";
  answer.sweep_value = choice.sweep_value.value_or(0.0);
  answer.warnings = choice.warnings;
}

}  // namespace

Result<DistributionAnswer> distribution_of(const DistributionQuery& query, const StudyJobs& study,
                                           const std::vector<storage::PsdRow>& snapshots) {
  Result<Ask> asked = psd_ask(query);
  if (!asked)
    return asked.error();
  const Ask& ask = *asked;
  std::vector<Candidate> candidates;
  std::vector<const storage::PsdRow*> rows;
  for (const storage::PsdRow& row : snapshots) {
    if (row.trigger == ask.trigger) {
      candidates.push_back({row.job_id, row.index, row.target, row.step});
      rows.push_back(&row);
    }
  }
  Result<Choice> choice = choose(ask, study, candidates);
  if (!choice)
    return choice.error();

  DistributionAnswer distribution;
  describe_choice(query.name, study, *choice, distribution);
  std::vector<std::vector<analysis::SizeSample>> realizations;
  for (std::size_t k = 0; k < choice->chosen.size(); ++k) {
    const storage::PsdRow& row = *rows[choice->chosen[k]];
    std::vector<analysis::SizeSample> sample;
    for (std::size_t i = 0; i < row.diameters.size(); ++i)
      sample.push_back({row.diameters[i], row.volumes[i]});
    realizations.push_back(std::move(sample));
    SnapshotUsed& used = distribution.snapshots.emplace_back();
    used.job = job_name(study.study_id, row.job_id);
    used.trigger = row.trigger;
    used.target = row.target;
    used.plate_height = row.plate_height;
    used.plate_force = row.plate_force;
    used.step = row.step;
    used.fragments = static_cast<int>(row.diameters.size());
    used.same_step_targets = choice->same_step[k];
  }
  analysis::PsdRecipe recipe;
  recipe.bin_count = query.bins == 0 ? 20 : query.bins;
  Result<analysis::PsdMeasurement> m = analysis::measure_psd(realizations, recipe);
  if (!m)
    return m.error();
  for (std::string& warning : analysis::fit_warnings(*m, recipe))
    distribution.warnings.push_back(std::move(warning));
  distribution.measurement = std::move(*m);
  return distribution;
}

namespace {

// The network snapshots that answer a NetworkQuery, as the analysis reads them.
struct ChosenNetwork {
  Choice choice;
  std::vector<const storage::NetworkRow*> rows;  // the chosen ones, in job order
  std::vector<analysis::NetworkSample> samples;
};

Result<ChosenNetwork> chosen_network(const NetworkQuery& query, const StudyJobs& study,
                                     const std::vector<storage::NetworkRow>& snapshots) {
  Result<double> load = checked_load(query.plate_load);
  if (!load)
    return load.error();
  Ask ask;
  ask.wanted = *load;
  ask.sweep_value = query.sweep_value;
  ask.kind = "network";
  ask.trigger = "load";
  ask.outputs_field = "outputs.network_loads";
  std::vector<Candidate> candidates;
  for (const storage::NetworkRow& row : snapshots)
    candidates.push_back({row.job_id, row.index, row.target_load, row.step});
  Result<Choice> choice = choose(ask, study, candidates);
  if (!choice)
    return choice.error();
  ChosenNetwork chosen;
  for (std::size_t index : choice->chosen) {
    const storage::NetworkRow& row = snapshots[index];
    chosen.rows.push_back(&row);
    std::vector<analysis::PointForce> points;
    for (std::size_t p = 0; p + 6 <= row.pairs.size(); p += 6) {
      points.push_back({static_cast<int>(row.pairs[p]), static_cast<int>(row.pairs[p + 1]),
                        analysis::Vec3(row.pairs[p + 2], row.pairs[p + 3], row.pairs[p + 4]),
                        row.pairs[p + 5]});
    }
    analysis::NetworkSample sample;
    sample.pairs = analysis::pairs_of_points(points);
    sample.diameters = row.diameters;
    for (double g : row.generations)
      sample.generations.push_back(static_cast<int>(g));
    chosen.samples.push_back(std::move(sample));
  }
  chosen.choice = std::move(*choice);
  return chosen;
}

// The answer's snapshots and common fields.
void describe(const NetworkQuery& query, const StudyJobs& study, const ChosenNetwork& chosen,
              NetworkAnswer& answer) {
  describe_choice(query.name, study, chosen.choice, answer);
  for (std::size_t k = 0; k < chosen.rows.size(); ++k) {
    const storage::NetworkRow& row = *chosen.rows[k];
    SnapshotUsed& used = answer.snapshots.emplace_back();
    used.job = job_name(study.study_id, row.job_id);
    used.trigger = "load";
    used.target = row.target_load;
    used.plate_height = row.plate_height;
    used.plate_force = row.plate_force;
    used.step = row.step;
    used.contacts = static_cast<int>(chosen.samples[k].pairs.size());
    used.grains = static_cast<int>(row.diameters.size());
    used.same_step_targets = chosen.choice.same_step[k];
  }
}

Result<int> network_bins(int requested, int default_bins) {
  const int bins = requested == 0 ? default_bins : requested;
  if (bins < 2 || bins > 90)
    return Error::invalid_argument("bins: must be in [2, 90], got " + std::to_string(bins));
  return bins;
}

// The answering snapshots measured by the recipe, with `bins` (query.bins, checked) in the
// recipe's setting `bins_setting`.
Result<NetworkAnswer> measured(const NetworkQuery& query, const StudyJobs& study,
                               const std::vector<storage::NetworkRow>& snapshots,
                               int analysis::NetworkRecipe::*bins_setting) {
  analysis::NetworkRecipe recipe;
  Result<int> bins = network_bins(query.bins, recipe.*bins_setting);
  if (!bins)
    return bins.error();
  recipe.*bins_setting = *bins;
  Result<ChosenNetwork> chosen = chosen_network(query, study, snapshots);
  if (!chosen)
    return chosen.error();
  Result<analysis::NetworkMeasurement> m = analysis::measure_network(chosen->samples, recipe);
  if (!m)
    return m.error();
  NetworkAnswer answer;
  describe(query, study, *chosen, answer);
  answer.measurement = std::move(*m);
  return answer;
}

}  // namespace

Result<NetworkAnswer> anisotropy_of(const NetworkQuery& query, const StudyJobs& study,
                                    const std::vector<storage::NetworkRow>& snapshots) {
  return measured(query, study, snapshots, &analysis::NetworkRecipe::angle_bins);
}

Result<NetworkAnswer> coordination_of(const NetworkQuery& query, const StudyJobs& study,
                                      const std::vector<storage::NetworkRow>& snapshots) {
  Result<NetworkAnswer> answer =
      measured(query, study, snapshots, &analysis::NetworkRecipe::size_bins);
  if (answer && !answer->measurement.coordination_fit) {
    const analysis::NetworkRecipe recipe;
    answer->warnings.push_back("no exponential fit: fewer than 3 bins with d/d_max in [" +
                               number(recipe.fit_x_lo) + ", " + number(recipe.fit_x_hi) +
                               "] and a mean coordination > 0");
  }
  return answer;
}

}  // namespace crush::jobs

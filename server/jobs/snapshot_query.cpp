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

// The jobs whose realizations are pooled: those of the chosen sweep value.
struct Pool {
  std::optional<double> sweep_value;
  std::set<std::string> jobs;
};

Result<Pool> pool_of(const std::optional<double>& requested, const StudyJobs& study) {
  Result<std::optional<double>> sweep_value = chosen_sweep_value(requested, study);
  if (!sweep_value)
    return sweep_value.error();
  if (*sweep_value && study.jobs.size() == 1 &&
      !same_value(**sweep_value, study.jobs.front().sweep_value)) {
    return Error::invalid_argument(
        "sweep_value: " + job_name(study.study_id, study.jobs.front().id) + " has sweep value " +
        number(study.jobs.front().sweep_value) + ", got " + number(**sweep_value));
  }
  Pool pool;
  pool.sweep_value = *sweep_value;
  for (const storage::JobRow& job : study.jobs) {
    if (!pool.sweep_value || same_value(job.sweep_value, *pool.sweep_value))
      pool.jobs.insert(job.id);
  }
  return pool;
}

Result<Choice> choose(const Ask& ask, const StudyJobs& study,
                      const std::vector<Candidate>& candidates) {
  Result<Pool> pool = pool_of(ask.sweep_value, study);
  if (!pool)
    return pool.error();
  const std::set<std::string>& pooled = pool->jobs;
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
  choice.sweep_value = pool->sweep_value;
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

// A PSD snapshot asked for by plate height or by plate load.
Ask snapshot_ask(bool by_height, double wanted, const std::optional<double>& sweep_value) {
  Ask ask;
  ask.wanted = wanted;
  ask.sweep_value = sweep_value;
  ask.at_or_below = by_height;
  ask.kind = "PSD";
  ask.trigger = by_height ? "height" : "load";
  ask.unit = by_height ? " m" : " N";
  ask.outputs_field = by_height ? "outputs.psd_heights" : "outputs.psd_loads";
  return ask;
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
  const Ask ask = snapshot_ask(by_height, by_height ? *query.plate_height : *query.plate_load,
                               query.sweep_value);
  if (!std::isfinite(ask.wanted) || ask.wanted <= 0.0) {
    return Error::invalid_argument(
        std::string(by_height ? "plate_height: must be > 0 m" : "plate_load: must be > 0 N") +
        " and finite, got " + number(ask.wanted));
  }
  return ask;
}

// What an answer says of a PSD snapshot it used.
SnapshotUsed psd_used(const StudyJobs& study, const storage::PsdRow& row,
                      std::vector<double> same_step_targets) {
  SnapshotUsed used;
  used.job = job_name(study.study_id, row.job_id);
  used.trigger = row.trigger;
  used.target = row.target;
  used.plate_height = row.plate_height;
  used.plate_force = row.plate_force;
  used.step = row.step;
  used.fragments = static_cast<int>(row.diameters.size());
  used.same_step_targets = std::move(same_step_targets);
  return used;
}

std::vector<analysis::SizeSample> sizes_of(const storage::PsdRow& row) {
  std::vector<analysis::SizeSample> sample;
  for (std::size_t i = 0; i < row.diameters.size(); ++i)
    sample.push_back({row.diameters[i], row.volumes[i]});
  return sample;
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
    realizations.push_back(sizes_of(row));
    distribution.snapshots.push_back(psd_used(study, row, choice->same_step[k]));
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

constexpr std::size_t kMaxCollapseHeights = 1000;

// The heights a CollapseQuery collapses: its own, checked, or every recorded height target of
// the pooled jobs, highest first.
Result<std::vector<double>> collapse_heights(const CollapseQuery& query, const StudyJobs& study,
                                             const std::vector<Candidate>& candidates) {
  if (query.plate_heights.size() > kMaxCollapseHeights) {
    return Error::invalid_argument("plate_heights: at most " +
                                   std::to_string(kMaxCollapseHeights) + " heights, got " +
                                   std::to_string(query.plate_heights.size()));
  }
  for (std::size_t i = 0; i < query.plate_heights.size(); ++i) {
    const double h = query.plate_heights[i];
    if (!std::isfinite(h) || h <= 0.0) {
      return Error::invalid_argument("plate_heights[" + std::to_string(i) +
                                     "]: must be > 0 m and finite, got " + number(h));
    }
  }
  if (!query.plate_heights.empty())
    return query.plate_heights;
  Result<Pool> pool = pool_of(query.sweep_value, study);
  if (!pool)
    return pool.error();
  std::set<double> recorded;
  for (const Candidate& c : candidates) {
    if (pool->jobs.count(c.job_id))
      recorded.insert(c.target);
  }
  if (recorded.empty()) {  // choose() names what is missing
    Result<Choice> none = choose(snapshot_ask(true, 1.0, query.sweep_value), study, candidates);
    return none.error();
  }
  return std::vector<double>(recorded.rbegin(), recorded.rend());
}

}  // namespace

Result<CollapseAnswer> collapse_of(const CollapseQuery& query, const StudyJobs& study,
                                   const std::vector<storage::PsdRow>& snapshots) {
  std::vector<Candidate> candidates;
  std::vector<const storage::PsdRow*> rows;
  for (const storage::PsdRow& row : snapshots) {
    if (row.trigger == "height") {
      candidates.push_back({row.job_id, row.index, row.target, row.step});
      rows.push_back(&row);
    }
  }
  Result<std::vector<double>> heights = collapse_heights(query, study, candidates);
  if (!heights)
    return heights.error();

  CollapseAnswer answer;
  std::vector<Choice> choices;
  for (std::size_t i = 0; i < heights->size(); ++i) {
    Result<Choice> choice =
        choose(snapshot_ask(true, (*heights)[i], query.sweep_value), study, candidates);
    if (!choice)
      return choice.error();
    if (std::find(answer.targets.begin(), answer.targets.end(), choice->target) !=
        answer.targets.end()) {
      answer.warnings.push_back("plate_heights[" + std::to_string(i) + "] = " +
                                number((*heights)[i]) + " m chooses the recorded target " +
                                number(choice->target) +
                                " m, as an earlier height does; it is used once");
      continue;
    }
    answer.targets.push_back(choice->target);
    choices.push_back(std::move(*choice));
  }
  if (choices.size() < 2) {
    return Error::invalid_argument(
        "plate_heights: the collapse needs at least 2 distinct recorded height targets; " +
        query.name + " gives " + list_of(answer.targets) +
        " m (outputs.psd_heights records the targets)");
  }

  // Realizations in job order: every job with a snapshot at one of the targets.
  std::set<std::string> contributing;
  for (const Choice& choice : choices) {
    for (std::size_t k : choice.chosen)
      contributing.insert(rows[k]->job_id);
  }
  std::map<std::string, int> realization;
  for (const storage::JobRow& job : study.jobs) {
    if (contributing.count(job.id)) {
      realization[job.id] = static_cast<int>(answer.jobs.size());
      answer.jobs.push_back(job_name(study.study_id, job.id));
    }
  }
  answer.heights.assign(answer.jobs.size(), 0);
  std::vector<std::vector<analysis::CollapseSnapshot>> targets;
  std::vector<std::string> warnings = std::move(answer.warnings);
  for (const Choice& choice : choices) {
    std::vector<analysis::CollapseSnapshot>& target = targets.emplace_back();
    for (std::size_t k = 0; k < choice.chosen.size(); ++k) {
      const storage::PsdRow& row = *rows[choice.chosen[k]];
      const int r = realization.at(row.job_id);
      target.push_back({r, row.plate_height, sizes_of(row)});
      ++answer.heights[static_cast<std::size_t>(r)];
      answer.snapshots.push_back(psd_used(study, row, choice.same_step[k]));
    }
    warnings.insert(warnings.end(), choice.warnings.begin(), choice.warnings.end());
  }
  describe_choice(query.name, study, choices.front(), answer);
  answer.warnings = std::move(warnings);
  Result<analysis::CollapseMeasurement> m =
      analysis::measure_collapse(targets, static_cast<int>(answer.jobs.size()));
  if (!m)
    return m.error();
  for (std::size_t r = 0; r < answer.jobs.size(); ++r) {
    if (!m->gammas[r]) {
      answer.warnings.push_back(answer.jobs[r] + " has snapshots at " +
                                std::to_string(answer.heights[r]) +
                                " of the heights; it has no gamma of its own");
    }
  }
  answer.measurement = std::move(*m);
  return answer;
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

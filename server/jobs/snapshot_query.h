// The snapshot queries behind GetDistribution, GetAnisotropy and GetCoordination: which stored
// snapshot of each realization answers a request, and the aggregate over them (the analysis
// module's recipes, psd_recipe.h and network_recipe.h).
//
// Choosing the snapshot. A request names a plate height ("the snapshot at or just below this
// height": the largest recorded height target <= h) or a load ("at or just above": the smallest
// recorded load target >= F; network snapshots are by load only). The target is chosen once
// over the realizations, so all of them
// are measured at the same target; a request outside the recorded targets is NOT_FOUND with the
// recorded range, never the nearest snapshot. A realization without a snapshot at that target
// (it stopped earlier) is left out and named in a warning.
//
// Sweeps. Realizations of different sweep values are never pooled: a study with more than one
// sweep value needs the request's sweep_value, which must be one of the study's.
#pragma once

#include <string>
#include <vector>

#include "crush/common/result.h"
#include "jobs/service_types.h"
#include "storage/store.h"

namespace crush::jobs {

// What a query reads from the store: the study's sweep and the jobs asked for (one job, or
// every job of the study, in job order).
struct StudyJobs {
  std::string study_id;
  std::string sweep_field;
  std::vector<double> sweep_values;
  std::vector<storage::JobRow> jobs;
};

// The query's sweep_value, plate_height / plate_load and bins are checked here; the message of
// an error names the field (as the API spells it) and the allowed values.
Result<DistributionAnswer> distribution_of(const DistributionQuery& query, const StudyJobs& study,
                                           const std::vector<storage::PsdRow>& snapshots);
// The data collapse over the query's plate heights (each chosen as a DistributionQuery's
// plate_height is; none: every recorded height target), by analysis/collapse_recipe.h.
Result<CollapseAnswer> collapse_of(const CollapseQuery& query, const StudyJobs& study,
                                   const std::vector<storage::PsdRow>& snapshots);
// The network measured with the query's bins as angle bins (anisotropy) or as size bins
// (coordination, with a warning when there is no exponential fit).
Result<NetworkAnswer> anisotropy_of(const NetworkQuery& query, const StudyJobs& study,
                                    const std::vector<storage::NetworkRow>& snapshots);
Result<NetworkAnswer> coordination_of(const NetworkQuery& query, const StudyJobs& study,
                                      const std::vector<storage::NetworkRow>& snapshots);

}  // namespace crush::jobs

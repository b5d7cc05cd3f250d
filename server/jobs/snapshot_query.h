// The PSD query behind GetDistribution: which stored snapshot of each realization answers a
// request, and the aggregate over them (the analysis module's one recipe, psd_recipe.h).
//
// Choosing the snapshot. A request names a plate height ("the snapshot at or just below this
// height": the largest recorded height target <= h) or a load ("at or just above": the smallest
// recorded load target >= F). The target is chosen once over the realizations, so all of them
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
#include "crush/v1/crush_service.pb.h"
#include "storage/store.h"

namespace crush::jobs {

// What the query reads from the store: the study's sweep, the jobs asked for (one job, or every
// job of the study, in job order) and their PSD snapshots.
struct DistributionSource {
  std::string study_id;
  std::string sweep_field;
  std::vector<double> sweep_values;
  std::vector<storage::JobRow> jobs;
  std::vector<storage::PsdRow> snapshots;
};

// The request's sweep_value, plate_height / plate_load and bins are checked here; the message of
// an error names the field and the allowed values.
Result<crush::v1::Distribution> distribution_of(const crush::v1::GetDistributionRequest& request,
                                                const DistributionSource& source);

}  // namespace crush::jobs

// What JobService's client API takes and gives: plain structs over the store's rows, the study's
// parsed scene (study_scene.h) and the analysis module's measurements. The API's protobuf
// messages are made from them and read into them in one place, server/api_convert/, which
// both rpc/ and http/ use; the field names below follow the messages they become.
//
// Paging. A listing reply must stay below gRPC's 4 MiB message limit
// (ServiceLimits::max_reply_bytes), and only the transport knows how many bytes an item takes
// on the wire: a query carries that measure (ItemBytes), filled in by the conversion from the
// request. Without one a page is bounded by its page size alone.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "crush/analysis/collapse_recipe.h"
#include "crush/analysis/network_recipe.h"
#include "crush/analysis/psd_recipe.h"
#include "jobs/study_scene.h"
#include "storage/store.h"

namespace crush::jobs {

// The encoded size in bytes of one item of a listing reply.
template <typename Item>
using ItemBytes = std::function<std::size_t(const Item&)>;

// CreateStudy's request: the scene (crush.v1.Scene is the scene schema, translated by
// scene_io), and either explicit seeds or a number of realizations from the scene's seed on.
struct StudyRequest {
  crush::v1::Scene scene;
  int realizations = 0;  // 0: 1; ignored when seeds are given
  std::vector<std::uint64_t> seeds;
  std::string sweep_field;  // empty: no sweep
  std::vector<double> sweep_values;
  std::string request_id;  // empty: none; a repeat of a non-empty one answers the first study
};

// A study with the counts of its jobs' states. `state` is the study's: QUEUED until a job
// runs, RUNNING while any runs or waits after another started, then the worst final state.
struct StudyInfo {
  storage::StudyRow row;
  std::shared_ptr<const StudyScene> scene;  // its scene and stage lines
  std::vector<std::uint64_t> seeds;         // distinct, ascending
  int job_count = 0;
  int jobs_succeeded = 0;
  int jobs_failed = 0;
  int jobs_cancelled = 0;
  storage::JobState state = storage::JobState::kQueued;
  std::int64_t update_time_ms = 0;  // the latest of the study's and its jobs' updates
};

struct StudyListQuery {
  int page_size = 0;  // 0: 50; at most 1000
  std::string page_token;
  std::optional<storage::JobState> state_filter;  // nullopt: all
  ItemBytes<StudyInfo> encoded_bytes;
};
struct StudyPage {
  std::vector<StudyInfo> studies;
  std::string next_page_token;  // empty: the last page
};

struct JobInfo {
  storage::JobRow row;
  std::string slurm_job;  // the Slurm task of its worker; empty: none
};

struct JobListQuery {
  std::string parent;  // studies/{study}
  int page_size = 0;   // 0: 1000; at most 10000
  std::string page_token;
};
struct JobList {
  std::vector<JobInfo> jobs;
  std::string next_page_token;
};

// GetSeries and GetFragments: a job's stored rows from a page token on.
template <typename Row>
struct RowQuery {
  std::string job;    // studies/{study}/jobs/{job}
  int page_size = 0;  // 0: 1000; at most 10000
  std::string page_token;
  ItemBytes<Row> encoded_bytes;
};
template <typename Row>
struct RowPage {
  std::vector<Row> rows;
  std::string next_page_token;
};
using SeriesQuery = RowQuery<storage::SeriesRow>;
using SeriesPage = RowPage<storage::SeriesRow>;
using FragmentQuery = RowQuery<storage::FragmentRow>;
using FragmentPage = RowPage<storage::FragmentRow>;

// GetDistribution: at most one of plate_height (m) and plate_load (N); snapshot_query.h says
// how the snapshot is chosen.
struct DistributionQuery {
  std::string name;  // a study or a job
  std::optional<double> plate_height;
  std::optional<double> plate_load;
  int bins = 0;  // 0: 20; range [2, 200]
  std::optional<double> sweep_value;
};

// GetCollapse: the plate heights (m) to collapse, each choosing its snapshot as a
// DistributionQuery's plate_height does; empty: every recorded height target.
struct CollapseQuery {
  std::string name;  // a study or a job
  std::vector<double> plate_heights;
  std::optional<double> sweep_value;
};

// GetAnisotropy and GetCoordination.
struct NetworkQuery {
  std::string name;
  double plate_load = 0.0;  // N, > 0
  int bins = 0;             // 0: the recipe's default; range [2, 90]
  std::optional<double> sweep_value;
};

// The stored snapshot of one realization that an answer measured.
struct SnapshotUsed {
  std::string job;      // studies/{study}/jobs/{job}
  std::string trigger;  // "height" or "load" (networks: "load")
  double target = 0.0;  // m or N
  double plate_height = 0.0;
  double plate_force = 0.0;
  std::int64_t step = -1;
  int fragments = 0;  // PSDs: the sizes recorded
  int contacts = 0;   // networks: grain-grain pairs
  int grains = 0;     // networks
  std::vector<double> same_step_targets;
};

// What every snapshot answer holds besides its measurement.
struct SnapshotAnswer {
  std::string name;
  std::string sweep_field;  // empty when the study has no sweep
  double sweep_value = 0.0;
  std::vector<SnapshotUsed> snapshots;
  std::vector<std::string> warnings;  // the choice's, then the measurement's
};
struct DistributionAnswer : SnapshotAnswer {
  analysis::PsdMeasurement measurement;
};
struct CollapseAnswer : SnapshotAnswer {
  std::vector<double> targets;      // m, the recorded height targets used
  std::vector<std::string> jobs;    // per realization of the measurement, its job name
  std::vector<int> heights;         // per realization, its snapshots among the targets
  analysis::CollapseMeasurement measurement;
};
struct NetworkAnswer : SnapshotAnswer {
  analysis::NetworkMeasurement measurement;
};

// LeaseJob (worker_service.proto).
struct LeaseRequest {
  std::string request_id;  // required, at most 128 characters; a retry answers the same lease
  std::string worker;      // required, at most 256 characters
  std::string study;       // studies/{study}; empty: any
  std::string slurm_job;   // digits and '_', at most 64 characters; empty: not under Slurm
};
// A job leased to a worker: its scene (seed and sweep value applied), the checkpoint to resume
// from, and what its events hold so far, so that it emits only what is new.
struct LeaseGrant {
  std::string lease_id;
  std::string job;  // studies/{study}/jobs/{job}
  crush::v1::Scene scene;
  std::vector<std::uint8_t> checkpoint;  // empty: start from the beginning
  double lease_seconds = 0.0;
  double checkpoint_interval = 0.0;
  double job_wall_limit = 0.0;
  std::int64_t last_sample_step = -1;  // -1: none
  int psds = 0;
  int vtk_snapshots = 0;
};

}  // namespace crush::jobs

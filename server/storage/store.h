// crush::storage::Store: crushd's durable state in one SQLite file.
//
// What is stored. Studies (the scene as the caller's JSON, the sweep), their jobs (one
// realization each, with the state machine's fields), the per-study event log that WatchStudy /
// WatchJob replay, and the results of each job: its series, its PSD snapshots, its fragment table
// and its latest checkpoint. The store knows nothing of gRPC or protobuf: plain structs in and
// out; opaque bytes (event payloads, checkpoints) are the caller's serialisation. Deleting a study
// deletes everything below it (foreign keys with ON DELETE CASCADE).
//
// WAL. The file runs in write-ahead-log mode: readers never block the writer and the writer never
// blocks readers, each reader sees a consistent snapshot, and a commit is one append to the log.
// synchronous=FULL makes a commit durable (fsync) before it returns; with every multi-row change
// inside one transaction, kill -9 (or a power cut) at any instant leaves the last committed state.
// Tables are STRICT (a value of the wrong type is an error, not a silent conversion), foreign
// keys are ON, busy_timeout covers another process holding the lock.
//
// One writer thread. All writes go through a queue to a single thread that owns the only writing
// connection. It drains whatever is queued, runs it inside one BEGIN IMMEDIATE ... COMMIT (each
// call inside its own SAVEPOINT, so one failing call is rolled back alone and reported to its
// caller while the rest of the batch commits) and only then fulfils each caller's promise. A
// write call therefore returns after its data is committed, never before: events are persisted
// first and fanned out afterwards, so a watcher that reconnects from a sequence number misses
// nothing. Batching is group commit: while one fsync runs, new calls queue up and share the next
// one, so many concurrent writers cost few transactions (see stats()). If a COMMIT itself fails,
// the batch is rolled back and each call is retried in a transaction of its own so that the
// error reaches the call that caused it. Event sequences are assigned by the writer inside the
// transaction (studies.last_sequence), so they are gap-free and increasing per study.
//
// Readers. Reads use a small pool of connections (leased by the calling thread, returned after
// the call), each with its prepared-statement cache; every read runs in one read transaction, so
// a multi-statement read is a consistent snapshot. A read issued after a write call returned
// sees that write.
//
// Migrations. PRAGMA user_version is the schema version (1 = the schema in schema.cpp) and
// PRAGMA application_id marks the file as crush's. open() inspects the file before writing
// anything: not a database, another application's database, or a user_version newer than this
// build knows is refused with an error and the file is left untouched; an older version is
// migrated to the current one in one transaction (all or nothing).
//
// Errors are crush::Status / crush::Result values with messages (kNotFound for a missing study or
// job, kInvalidArgument for a malformed row, kFailedPrecondition for a refused file or a closed
// store); nothing throws across this API. All methods are thread-safe.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "crush/common/result.h"

namespace crush::storage {

// The same numbers as crush.v1.JobState.
enum class JobState {
  kQueued = 1,
  kRunning = 2,
  kSucceeded = 3,
  kFailed = 4,
  kCancelling = 5,
  kCancelled = 6
};

// A time field left at 0 is filled with the current time by the store.
struct StudyRow {
  std::string id;
  std::string scene_json;
  std::string request_id;  // empty: none; a non-empty one is unique across studies
  std::string sweep_field;
  std::vector<double> sweep_values;
  int64_t create_time_ms = 0;
  int64_t update_time_ms = 0;
  int64_t last_sequence = 0;  // read only: the highest event sequence of the study so far
};

struct JobRow {
  std::string study_id;  // may be left empty in create_study (filled with the study's id)
  std::string id;
  uint64_t seed = 0;
  double sweep_value = 0.0;
  JobState state = JobState::kQueued;
  std::string error;
  double progress = 0.0;
  int64_t step = 0;
  std::string stop_reason;
  int64_t create_time_ms = 0;
  int64_t update_time_ms = 0;
  std::vector<std::string> warnings;  // one sentence each, without newlines
  int64_t sweep_cap_steps = 0;        // steps that ended at solver.max_sweeps
};

struct JobCounts {
  int total = 0;
  int queued = 0;
  int running = 0;
  int succeeded = 0;
  int failed = 0;
  int cancelling = 0;
  int cancelled = 0;
};

struct EventRow {
  std::string study_id;
  int64_t sequence = 0;  // assigned by append_events; ignored on input
  std::string job_id;    // empty: a study-level event
  int64_t time_ms = 0;
  int kind = 0;         // the caller's discriminator
  std::string payload;  // opaque bytes (e.g. a serialized crush.v1.Event)
};

// One sample of a job's series (the fields of crush.v1.SeriesSample); step is the key.
struct SeriesRow {
  std::string study_id;
  std::string job_id;
  int64_t step = 0;
  double time = 0.0;                // s
  double plate_displacement = 0.0;  // u_z, m
  double plate_height = 0.0;        // h, m
  double plate_force = 0.0;         // N
  double plate_force_peak = 0.0;    // N
  double fracture_area = 0.0;       // m^2
  int64_t fragments = 0;
  double kinetic_energy = 0.0;  // J
  int64_t sweeps = 0;
  double residual = 0.0;  // may be NaN
  double steps_per_second = 0.0;
  int phase = 0;          // crush.v1.Phase; 0: not recorded (schema version 1)
  double progress = 0.0;  // [0, 1]; NaN: not recorded (schema version 1)
  double inertial_number = std::numeric_limits<double>::quiet_NaN();  // NaN: undefined or
                                                                      // not recorded (< 4)
  std::string stop_reason = {};  // the last sample's only; empty on the others
  double applied_load = std::numeric_limits<double>::quiet_NaN();  // N; NaN: displacement
                                                                   // control, before loading,
                                                                   // not recorded (< 7)
};

// One PSD snapshot of a job; (study_id, job_id, index) is the key.
struct PsdRow {
  std::string study_id;
  std::string job_id;
  int index = 0;
  std::string trigger;  // "height" or "load"
  double target = 0.0;
  double plate_height = 0.0;  // m, actual, when it was taken
  double plate_force = 0.0;   // N, actual, when it was taken
  std::vector<double> diameters;
  std::vector<double> volumes;
  int64_t step = -1;  // the step it was taken after; -1: not recorded (schema version 1)
};

// One contact-network snapshot of a job; (study_id, job_id, index) is the key.
struct NetworkRow {
  std::string study_id;
  std::string job_id;
  int index = 0;
  double target_load = 0.0;   // N, the requested outputs.network_loads entry
  double plate_height = 0.0;  // m, actual
  double plate_force = 0.0;   // N, actual
  int64_t step = 0;
  // Per grain-grain contact point: grain_a, grain_b, n_x, n_y, n_z, normal force (N), flat.
  std::vector<double> pairs;
  std::vector<double> diameters;    // m, per grain
  std::vector<double> generations;  // per grain (whole numbers)
};

struct FragmentRow {
  uint64_t id = 0;  // at most INT64_MAX
  uint64_t parent = 0;
  int generation = 0;
  int64_t birth_step = 0;
  double birth_u_z = 0.0;
  double birth_load = 0.0;
  double volume = 0.0;
  double diameter = 0.0;
  int64_t death_step = -1;  // -1: alive at the end
  std::string death;
};

// One ParaView snapshot of a job; (study_id, job_id, index) is the key.
struct VtkSnapshotRow {
  std::string study_id, job_id;
  int index = 0;
  int64_t step = 0;
  double time = 0.0;         // s since the start
  std::string grains_vtp;    // VTK XML PolyData (empty in vtk_snapshot_index)
  std::string contacts_vtp;  // VTK XML PolyData (empty in vtk_snapshot_index)
};

struct Checkpoint {
  int64_t step = 0;
  std::vector<uint8_t> bytes;
};

// The right to run one job until a deadline (schema version 6). Only the holder of a job's
// live lease runs it: a job whose lease expired (its holder died, hung or lost the network)
// may be leased again, and every later call with the old lease id is refused, so a job is
// never run by two holders at once.
struct JobLease {
  std::string study_id, job_id;
  std::string lease_id;   // unique per grant, chosen by the caller; '' means none
  std::string holder;     // who holds it, for messages: "crushd serve pid 12 on node1"
  bool remote = false;    // held by a `crushd work` process (false: the server's own workers)
  int64_t expiry_ms = 0;  // Unix ms; the lease is live while now <= expiry_ms
  int64_t count = 0;      // leases granted to the job so far, this one included (read only)
};

struct StoreStats {
  uint64_t write_calls = 0;    // write calls handed to the writer thread
  uint64_t transactions = 0;   // transactions the writer committed
  uint64_t largest_batch = 0;  // most calls committed in one transaction
  // Latency as a caller sees it, from the call until its commit (or failure) is known.
  uint64_t writes_completed = 0;
  double write_seconds = 0.0;  // summed over the completed writes, s
};

class Store {
 public:
  // Opens or creates the file, refuses a foreign or newer one, migrates an older one.
  static Result<std::unique_ptr<Store>> open(const std::string& path);
  ~Store();  // close()
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // --- Studies and jobs ---
  // Inserts the study and its jobs in one transaction. A non-empty request_id that an existing
  // study already has returns that study unchanged (idempotent retry). kFailedPrecondition if the
  // id exists; kInvalidArgument for an empty or duplicate id or a bad state.
  Result<StudyRow> create_study(StudyRow study, std::vector<JobRow> jobs);
  Result<StudyRow> get_study(const std::string& id);
  // At most page_size studies ordered by (create time, id), after the study after_id (empty:
  // from the start). kNotFound if after_id names no study.
  Result<std::vector<StudyRow>> list_studies(int page_size, const std::string& after_id);
  // The same order, after the position (create time, id), whether or not that study still
  // exists: a page token that survives the deletion of its study.
  Result<std::vector<StudyRow>> list_studies_after(int page_size, int64_t after_create_time_ms,
                                                   const std::string& after_id);
  // Deletes the study with its jobs, events, series, PSDs, fragments and checkpoints.
  Status delete_study(const std::string& id);
  // The study's jobs in creation order; kNotFound if the study does not exist.
  Result<std::vector<JobRow>> list_jobs(const std::string& study_id);
  Result<JobRow> get_job(const std::string& study_id, const std::string& job_id);
  Result<JobCounts> job_counts(const std::string& study_id);
  Result<JobCounts> all_job_counts();  // over every study
  // Updates state, error, progress, step, stop_reason, warnings and update time (and the
  // study's update time). kNotFound if the job does not exist.
  Status update_job(const JobRow& job);
  // Builds of a job that started and have not returned (the process died while building it:
  // the OOM killer, a crash). begin_build counts one more and returns the count, end_build
  // (the build returned, built or refused) sets it back to 0. kNotFound if the job does not
  // exist.
  Result<int64_t> begin_build(const std::string& study_id, const std::string& job_id);
  Status end_build(const std::string& study_id, const std::string& job_id);
  // Jobs of every study in any of the states (restart recovery: queued and running jobs), by
  // study creation then job order.
  Result<std::vector<JobRow>> jobs_in_states(const std::vector<JobState>& states);

  // --- Leases (see JobLease) ---
  // Grants `lease` (lease_id, holder, remote, expiry_ms) if the job is unfinished (queued,
  // running or cancelling) and holds no live lease at now_ms; granting the lease id the job
  // already holds again is a retried grant and succeeds. Returns the lease with its count.
  // kFailedPrecondition naming the holder and its deadline if another live lease holds the
  // job, or if the job is finished; kNotFound if it does not exist.
  Result<JobLease> claim_job(JobLease lease, int64_t now_ms);
  // Moves the deadline of the job's live lease lease_id to expiry_ms. kFailedPrecondition
  // ("lease lost") if the job holds another lease or none, or if this one expired at now_ms.
  Status renew_lease(const std::string& study_id, const std::string& job_id,
                     const std::string& lease_id, int64_t expiry_ms, int64_t now_ms);
  // Ends the lease if the job still holds it (a no-op otherwise: it was lost or ended before).
  Status release_lease(const std::string& study_id, const std::string& job_id,
                       const std::string& lease_id);
  // Every lease held, live or expired, by study creation then job order.
  Result<std::vector<JobLease>> leases();
  // Ends every lease held by a server's own workers (remote = false). A starting server calls
  // it once it holds the database lock (database_lock.h): no other server can hold them.
  Status release_local_leases();

  // --- Events ---
  // Appends events (of one or several studies) atomically and returns their sequences in input
  // order, after the commit. Sequences are gap-free and increasing per study, from 1.
  Result<std::vector<int64_t>> append_events(std::vector<EventRow> events);
  // Events of the study with sequence > after_sequence, ascending, at most limit.
  Result<std::vector<EventRow>> events_after(const std::string& study_id, int64_t after_sequence,
                                             int limit);
  Result<std::vector<EventRow>> job_events_after(const std::string& study_id,
                                                 const std::string& job_id, int64_t after_sequence,
                                                 int limit);

  // --- Results ---
  // Inserts samples; a sample with an existing (study, job, step) replaces it (a job resumed
  // from a checkpoint re-emits steps).
  Status append_series(std::vector<SeriesRow> rows);
  // Samples with step > after_step, ascending, at most limit.
  Result<std::vector<SeriesRow>> series(const std::string& study_id, const std::string& job_id,
                                        int64_t after_step, int limit);
  // Inserts or replaces the snapshot (study, job, index).
  Status save_psd(PsdRow row);
  Result<std::vector<PsdRow>> psds(const std::string& study_id, const std::string& job_id);
  Result<std::vector<PsdRow>> study_psds(const std::string& study_id);
  // Inserts or replaces the network snapshot (study, job, index).
  Status save_network(NetworkRow row);
  Result<std::vector<NetworkRow>> networks(const std::string& study_id, const std::string& job_id);
  Result<std::vector<NetworkRow>> study_networks(const std::string& study_id);
  // Replaces the job's whole fragment table in one transaction.
  Status save_fragments(const std::string& study_id, const std::string& job_id,
                        std::vector<FragmentRow> rows);
  // Fragments with id > after_id, ascending, at most limit.
  Result<std::vector<FragmentRow>> fragments(const std::string& study_id, const std::string& job_id,
                                             uint64_t after_id, int limit);
  // Inserts or replaces the ParaView snapshot (study, job, index).
  Status save_vtk_snapshot(VtkSnapshotRow row);
  // The job's snapshots by index, without their documents; kNotFound if the job does not exist.
  Result<std::vector<VtkSnapshotRow>> vtk_snapshot_index(const std::string& study_id,
                                                         const std::string& job_id);
  // One snapshot with its documents; kNotFound if there is none.
  Result<VtkSnapshotRow> vtk_snapshot(const std::string& study_id, const std::string& job_id,
                                      int index);
  // Keeps one checkpoint per job: the last one saved replaces the previous.
  Status save_checkpoint(const std::string& study_id, const std::string& job_id, int64_t step,
                         std::vector<uint8_t> bytes);
  // nullopt if the job has no checkpoint; kNotFound if the job does not exist.
  Result<std::optional<Checkpoint>> load_checkpoint(const std::string& study_id,
                                                    const std::string& job_id);

  // --- Operations ---
  Result<int> schema_version();  // PRAGMA user_version of the open file
  StoreStats stats() const;
  const std::string& path() const;
  // Commits everything queued, stops the writer, closes the connections. Later calls fail with
  // kFailedPrecondition. Idempotent; the destructor calls it.
  void close();

  class Impl;

 private:
  explicit Store(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace crush::storage

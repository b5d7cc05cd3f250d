#include "storage/schema.h"

#include <string>

#include "storage/reader_views.h"

namespace crush::storage {
namespace {

// Version 1. Conventions: times are Unix milliseconds; uint64 values (seeds, fragment parents) are
// stored as their int64 bit pattern; arrays of doubles are BLOBs of little-endian IEEE-754
// doubles; REAL columns that may legitimately hold NaN are nullable (SQLite stores NaN as NULL).
// Everything below a study goes with it (ON DELETE CASCADE through jobs).
constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE studies (
  id             TEXT NOT NULL PRIMARY KEY,
  scene_json     TEXT NOT NULL,
  request_id     TEXT UNIQUE,                    -- NULL when the caller gave none
  sweep_field    TEXT NOT NULL,
  sweep_values   BLOB NOT NULL,
  last_sequence  INTEGER NOT NULL DEFAULT 0,     -- highest event sequence handed out
  create_time_ms INTEGER NOT NULL,
  update_time_ms INTEGER NOT NULL
) STRICT;
CREATE INDEX studies_by_create_time ON studies (create_time_ms, id);

CREATE TABLE jobs (
  study_id       TEXT NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
  id             TEXT NOT NULL,
  ordinal        INTEGER NOT NULL,               -- position in the study, the listing order
  seed           INTEGER NOT NULL,
  sweep_value    REAL,
  state          INTEGER NOT NULL CHECK (state BETWEEN 1 AND 6),
  error          TEXT NOT NULL,
  progress       REAL,
  step           INTEGER NOT NULL,
  stop_reason    TEXT NOT NULL,
  create_time_ms INTEGER NOT NULL,
  update_time_ms INTEGER NOT NULL,
  PRIMARY KEY (study_id, id)
) STRICT;
CREATE INDEX jobs_by_state ON jobs (state);

CREATE TABLE events (
  study_id       TEXT NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
  sequence       INTEGER NOT NULL CHECK (sequence > 0),
  job_id         TEXT NOT NULL,                  -- '' for a study-level event
  time_ms        INTEGER NOT NULL,
  kind           INTEGER NOT NULL,
  payload        BLOB NOT NULL,
  PRIMARY KEY (study_id, sequence)
) STRICT, WITHOUT ROWID;
CREATE INDEX events_by_job ON events (study_id, job_id, sequence);

CREATE TABLE series (
  study_id         TEXT NOT NULL,
  job_id           TEXT NOT NULL,
  step             INTEGER NOT NULL,
  time             REAL,
  plate_displacement REAL,
  plate_height     REAL,
  plate_force      REAL,
  plate_force_peak REAL,
  fracture_area    REAL,
  fragments        INTEGER NOT NULL,
  kinetic_energy   REAL,
  sweeps           INTEGER NOT NULL,
  residual         REAL,
  steps_per_second REAL,
  PRIMARY KEY (study_id, job_id, step),
  FOREIGN KEY (study_id, job_id) REFERENCES jobs (study_id, id) ON DELETE CASCADE
) STRICT, WITHOUT ROWID;

CREATE TABLE psd_snapshots (
  study_id       TEXT NOT NULL,
  job_id         TEXT NOT NULL,
  snapshot       INTEGER NOT NULL,
  trigger        TEXT NOT NULL,
  target         REAL,
  plate_height   REAL,
  plate_force    REAL,
  diameters      BLOB NOT NULL,
  volumes        BLOB NOT NULL,
  PRIMARY KEY (study_id, job_id, snapshot),
  FOREIGN KEY (study_id, job_id) REFERENCES jobs (study_id, id) ON DELETE CASCADE
) STRICT;

CREATE TABLE fragments (
  study_id       TEXT NOT NULL,
  job_id         TEXT NOT NULL,
  id             INTEGER NOT NULL CHECK (id >= 0),
  parent         INTEGER NOT NULL,
  generation     INTEGER NOT NULL,
  birth_step     INTEGER NOT NULL,
  birth_u_z      REAL,
  birth_load     REAL,
  volume         REAL,
  diameter       REAL,
  death_step     INTEGER NOT NULL,
  death          TEXT NOT NULL,
  PRIMARY KEY (study_id, job_id, id),
  FOREIGN KEY (study_id, job_id) REFERENCES jobs (study_id, id) ON DELETE CASCADE
) STRICT, WITHOUT ROWID;

CREATE TABLE checkpoints (
  study_id       TEXT NOT NULL,
  job_id         TEXT NOT NULL,
  step           INTEGER NOT NULL,
  bytes          BLOB NOT NULL,
  save_time_ms   INTEGER NOT NULL,
  PRIMARY KEY (study_id, job_id),
  FOREIGN KEY (study_id, job_id) REFERENCES jobs (study_id, id) ON DELETE CASCADE
) STRICT;
)sql";

// Version 2: the step each PSD snapshot was taken after (-1 for snapshots stored by version 1,
// which did not record it), a job's warnings (overshoot, snapshots sharing a step), and each
// series sample's phase (0: not recorded) and progress (NULL: not recorded); the contact
// networks of outputs.network_loads (version 1 did not keep them).
constexpr const char* kSchemaV2 = R"sql(
ALTER TABLE psd_snapshots ADD COLUMN step INTEGER NOT NULL DEFAULT -1;
ALTER TABLE jobs ADD COLUMN warnings TEXT NOT NULL DEFAULT '';
ALTER TABLE series ADD COLUMN phase INTEGER NOT NULL DEFAULT 0;
ALTER TABLE series ADD COLUMN progress REAL;
CREATE TABLE network_snapshots (
  study_id       TEXT NOT NULL,
  job_id         TEXT NOT NULL,
  snapshot       INTEGER NOT NULL,
  target_load    REAL,
  plate_height   REAL,
  plate_force    REAL,
  step           INTEGER NOT NULL,
  pairs          BLOB NOT NULL,                  -- (a, b, nx, ny, nz, f_n) per contact point
  diameters      BLOB NOT NULL,
  generations    BLOB NOT NULL,
  PRIMARY KEY (study_id, job_id, snapshot),
  FOREIGN KEY (study_id, job_id) REFERENCES jobs (study_id, id) ON DELETE CASCADE
) STRICT;
)sql";

// Version 3: ParaView snapshots of each job (outputs.snapshot_interval), the VTK XML documents
// as text (include/crush/output/vtk_snapshot.h).
constexpr const char* kSchemaV3 = R"sql(
CREATE TABLE vtk_snapshots (
  study_id       TEXT NOT NULL,
  job_id         TEXT NOT NULL,
  snapshot       INTEGER NOT NULL CHECK (snapshot >= 0),
  step           INTEGER NOT NULL,
  time           REAL,                           -- s since the start
  grains         TEXT NOT NULL,                  -- VTK XML PolyData
  contacts       TEXT NOT NULL,                  -- VTK XML PolyData
  PRIMARY KEY (study_id, job_id, snapshot),
  FOREIGN KEY (study_id, job_id) REFERENCES jobs (study_id, id) ON DELETE CASCADE
) STRICT;
)sql";

// Version 4: each series sample's inertial number (NULL: undefined, e.g. before loading, or
// not recorded by version 3) and the run's stop reason on its last sample ('' on the others and
// on samples stored by version 3); each job's builds that started and never returned (the
// process died building it), so that such a job is failed instead of replayed for ever.
constexpr const char* kSchemaV4 = R"sql(
ALTER TABLE series ADD COLUMN inertial_number REAL;
ALTER TABLE series ADD COLUMN stop_reason TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN build_attempts INTEGER NOT NULL DEFAULT 0;
)sql";

// Version 5: each job's steps that ended at the solver's sweep cap (solver.max_sweeps) without
// reaching its tolerance, as summary.json of a local run reports them (0 for jobs stored by
// version 4).
constexpr const char* kSchemaV5 = R"sql(
ALTER TABLE jobs ADD COLUMN sweep_cap_steps INTEGER NOT NULL DEFAULT 0;
)sql";

// Version 6: the lease under which a job runs. A job is run only by the holder of its live
// lease: the server itself (lease_remote 0, for its in-process workers) or a `crushd work`
// process (lease_remote 1) that renews it by heartbeat. lease_id '' means no lease;
// lease_expiry_ms is the Unix-ms deadline; lease_count counts the leases granted to the job
// (its attempts). Jobs stored by version 5 start without a lease.
constexpr const char* kSchemaV6 = R"sql(
ALTER TABLE jobs ADD COLUMN lease_id TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN lease_holder TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN lease_remote INTEGER NOT NULL DEFAULT 0 CHECK (lease_remote IN (0, 1));
ALTER TABLE jobs ADD COLUMN lease_expiry_ms INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN lease_count INTEGER NOT NULL DEFAULT 0;
)sql";

// Version 7: each series sample's applied load under force control, F(t) of the ramp (NULL under
// displacement control, before loading, and on samples stored by version 6).
constexpr const char* kSchemaV7 = R"sql(
ALTER TABLE series ADD COLUMN applied_load REAL;
)sql";

struct Migration {
  int to_version;
  const char* sql;
};

// Append-only: a released migration is never edited; a schema change is a new entry.
constexpr Migration kMigrations[] = {
    {1, kSchemaV1},
    {2, kSchemaV2},
    {3, kSchemaV3},
    {4, kSchemaV4},
    {5, kSchemaV5},
    {6, kSchemaV6},
    {7, kSchemaV7},
};
static_assert(sizeof(kMigrations) / sizeof(kMigrations[0]) == kSchemaVersion);

std::string describe(const sql::Connection& c) {
  return "database '" + c.path() + "'";
}

Status check_known(const sql::Connection& c, int64_t version) {
  if (version > kSchemaVersion) {
    return Error{ErrorCode::kFailedPrecondition,
                 describe(c) + " has schema version " + std::to_string(version) +
                     ", newer than version " + std::to_string(kSchemaVersion) +
                     " that this build of crushd knows; refusing to open it (it was left "
                     "unchanged; use a newer crushd)"};
  }
  if (version < 0) {
    return Error{ErrorCode::kFailedPrecondition,
                 describe(c) + " has an invalid schema version " + std::to_string(version)};
  }
  return Status::Ok();
}

// Migrates an older file to kSchemaVersion in one IMMEDIATE transaction.
Status migrate(sql::Connection& c);

}  // namespace

const char* migration_sql(int to_version) {
  for (const Migration& m : kMigrations) {
    if (m.to_version == to_version)
      return m.sql;
  }
  return nullptr;
}

Status prepare_database(sql::Connection& c) {
  // Read-only inspection first: a refused file must stay byte-for-byte unchanged.
  Result<int64_t> version = c.query_int("PRAGMA user_version");
  if (!version.ok()) {
    return Error{
        ErrorCode::kFailedPrecondition,
        "cannot read " + describe(c) + " (is it a SQLite database?): " + version.error().message};
  }
  if (Status known = check_known(c, *version); !known) {
    return known;
  }
  Result<int64_t> application = c.query_int("PRAGMA application_id");
  if (!application.ok()) {
    return application.error();
  }
  Result<int64_t> objects = c.query_int("SELECT count(*) FROM sqlite_schema");
  if (!objects.ok()) {
    return objects.error();
  }
  const bool ours = *application == kApplicationId || (*application == 0 && *objects == 0);
  if (!ours) {
    return Error{ErrorCode::kFailedPrecondition,
                 describe(c) + " is a SQLite database of another application (application_id " +
                     std::to_string(*application) + ", user_version " + std::to_string(*version) +
                     ", " + std::to_string(*objects) +
                     " schema objects); refusing to use it as a crush store"};
  }

  // Persistent: WAL journal. Per connection: full fsync at commit (a returned write survives power
  // loss, not only kill -9), foreign keys for the cascades.
  std::string journal;
  {
    Result<sql::Statement> mode = c.prepare("PRAGMA journal_mode = WAL");
    if (!mode.ok()) {
      return mode.error();
    }
    Result<bool> row = mode->step();
    if (!row.ok()) {
      return row.error();
    }
    journal = *row ? mode->text(0) : std::string();
  }  // the statement resets here, before any transaction
  if (journal != "wal") {
    return Error{ErrorCode::kFailedPrecondition,
                 describe(c) + " cannot use the WAL journal (journal_mode is '" + journal + "')"};
  }
  if (Status s = c.exec("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;"); !s) {
    return s;
  }

  if (*version != kSchemaVersion) {
    if (Status s = migrate(c); !s) {
      return s;
    }
  }
  return install_reader_views(c);
}

namespace {
Status migrate(sql::Connection& c) {
  if (Status s = c.exec("BEGIN IMMEDIATE"); !s) {
    return s;
  }
  auto fail = [&c](Status s) {
    (void)c.exec("ROLLBACK");
    return s;
  };
  Result<int64_t> current = c.query_int("PRAGMA user_version");  // under the write lock now
  if (!current.ok()) {
    return fail(current.error());
  }
  if (Status known = check_known(c, *current); !known) {
    return fail(known);
  }
  if (Status s = drop_reader_views(c); !s) {  // re-created by prepare_database after
    return fail(s);
  }
  for (const Migration& m : kMigrations) {
    if (m.to_version <= *current) {
      continue;
    }
    if (Status s = c.exec(m.sql); !s) {
      return fail(Error{ErrorCode::kInternal, "migration of " + describe(c) + " to version " +
                                                  std::to_string(m.to_version) +
                                                  " failed: " + s.error().message});
    }
  }
  const std::string pragmas = "PRAGMA application_id = " + std::to_string(kApplicationId) +
                              "; PRAGMA user_version = " + std::to_string(kSchemaVersion) + ";";
  if (Status s = c.exec(pragmas.c_str()); !s) {
    return fail(s);
  }
  if (Status s = c.exec("COMMIT"); !s) {
    return fail(s);
  }
  return Status::Ok();
}
}  // namespace

Status prepare_reader(sql::Connection& reader) {
  return reader.exec("PRAGMA foreign_keys = ON; PRAGMA query_only = ON;");
}

}  // namespace crush::storage

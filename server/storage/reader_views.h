// Read-only views and lookup tables for people who open the store with sqlite3 or pandas.
//
// The tables keep what crushd needs: states and phases as the numbers of the proto enums, PSD
// arrays as BLOBs of little-endian doubles. These views put names on the numbers and one row on
// each PSD fragment, so that plain SQL answers "which jobs failed" or "the diameters of snapshot
// 3" without code of one's own (docs/storage.md lists them):
//
//   job_states, series_phases, event_kinds   lookup tables: number -> name
//   float64_exponents                        2^(e - 1023) for e in [0, 2046], see below
//   v_studies        one row per study, with its jobs counted by state
//   v_jobs           every column of jobs, id as job_id, the state's name, ISO-8601 UTC times
//   v_series         every column of series, the phase's name
//   v_events         the watch log with the payload's kind by name (the payload stays a BLOB)
//   v_psd_snapshots  one row per PSD snapshot: its step (NULL: not recorded) and fragment count
//   v_psd_fragments  one row per fragment of each PSD snapshot: diameter (m), volume (m^3)
//   v_sweep_values   one row per sweep value of each study
//
// Decoding doubles in plain SQL. SQLite has no function that reads 8 bytes as a double, and its
// math functions (pow) are a compile-time option that many builds (Python's among them) may
// lack. The views therefore decode IEEE-754 binary64 with what every SQLite has: hex() gives
// the bytes, instr() their values, integer shifts the sign, exponent and 52-bit mantissa, and
// the table float64_exponents the exact power of two for the exponent. The result is bit-exact
// (a 53-bit significand times a power of two is representable); Inf and NaN read as NULL, as
// SQLite stores NaN. No stored byte changes: the views only read the tables.
//
// They are created whenever the store opens (install_reader_views), dropped and re-created in
// one transaction, so they always match this build's tables and need no schema version of their
// own. Migrations run with the views dropped (drop_reader_views), so that a migration that
// rebuilds or alters a table is never refused because a view refers to it.
#pragma once

#include "crush/common/result.h"
#include "storage/sqlite_db.h"

namespace crush::storage {

// Drops and re-creates every view and refills the lookup tables, in one transaction of its own.
Status install_reader_views(sql::Connection& writer);

// Drops every view (inside the caller's transaction).
Status drop_reader_views(sql::Connection& writer);

}  // namespace crush::storage

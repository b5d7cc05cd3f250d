// The store's schema and its migrations, keyed by PRAGMA user_version.
#pragma once

#include <cstdint>

#include "crush/common/result.h"
#include "storage/sqlite_db.h"

namespace crush::storage {

// The newest schema this build knows. Version 0 is an empty file.
inline constexpr int kSchemaVersion = 7;
// PRAGMA application_id of a crush store ("CRSH"), so that another program's database is refused.
inline constexpr int64_t kApplicationId = 0x43525348;

// Readies the writer connection of a freshly opened file:
// 1. reads user_version / application_id / the schema size without writing anything, and refuses
//    a file that is not a database, belongs to another application or has a newer version;
// 2. sets the persistent and per-connection pragmas (WAL, synchronous=FULL, foreign keys);
// 3. migrates an older version to kSchemaVersion in one IMMEDIATE transaction (re-checking the
//    version inside it, in case another process migrated first), with the reader views dropped;
// 4. re-creates the reader views and lookup tables (reader_views.h), whatever the version was.
Status prepare_database(sql::Connection& writer);

// The SQL that migrates version to_version - 1 to to_version (nullptr for an unknown version);
// tests build files of older versions with it.
const char* migration_sql(int to_version);

// Per-connection settings of a reader (foreign keys, query_only).
Status prepare_reader(sql::Connection& reader);

}  // namespace crush::storage

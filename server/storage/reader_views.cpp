#include "storage/reader_views.h"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <iterator>
#include <map>
#include <string>
#include <string_view>
#include <utility>

namespace crush::storage {
namespace {

struct Name {
  int number;
  const char* name;
};

// The names of crush.v1.JobState, crush.v1.Phase and the fields of crush.v1.Event's payload
// (events.kind is the payload's field number). tests/service/storage_test.cpp checks them
// against the proto's descriptors, so a renamed enum value cannot leave a stale name here.
constexpr Name kJobStates[] = {{1, "QUEUED"}, {2, "RUNNING"},    {3, "SUCCEEDED"},
                               {4, "FAILED"}, {5, "CANCELLING"}, {6, "CANCELLED"}};
constexpr Name kSeriesPhases[] = {
    {0, "PHASE_UNSPECIFIED"}, {1, "PREPARATION"}, {2, "LOADING"}, {3, "DONE"}};
constexpr Name kEventKinds[] = {
    {4, "state"}, {5, "sample"}, {6, "psd"}, {7, "fracture_count"}, {8, "error"}};

constexpr const char* kViews[] = {"v_studies",       "v_jobs",          "v_series",      "v_events",
                                  "v_psd_snapshots", "v_psd_fragments", "v_sweep_values"};

constexpr const char* kLookupTables = R"sql(
CREATE TABLE IF NOT EXISTS job_states (
  state          INTEGER NOT NULL PRIMARY KEY,   -- jobs.state
  name           TEXT NOT NULL UNIQUE            -- crush.v1.JobState
) STRICT;
CREATE TABLE IF NOT EXISTS series_phases (
  phase          INTEGER NOT NULL PRIMARY KEY,   -- series.phase
  name           TEXT NOT NULL UNIQUE            -- crush.v1.Phase
) STRICT;
CREATE TABLE IF NOT EXISTS event_kinds (
  kind           INTEGER NOT NULL PRIMARY KEY,   -- events.kind
  name           TEXT NOT NULL UNIQUE            -- the field of crush.v1.Event's payload
) STRICT;
CREATE TABLE IF NOT EXISTS float64_exponents (
  exponent       INTEGER NOT NULL PRIMARY KEY,   -- the 11-bit exponent field, 0..2046
  scale          REAL NOT NULL                   -- 2^(max(exponent, 1) - 1023)
) STRICT;
)sql";

std::string iso_time(std::string_view milliseconds_column) {
  return "strftime('%Y-%m-%dT%H:%M:%fZ', " + std::string(milliseconds_column) +
         " / 1000.0, 'unixepoch')";
}

// The value of one hex digit at 1-based position `position` of the text column `hex`.
std::string nibble(std::string_view hex, int position) {
  return "(instr('0123456789ABCDEF', substr(" + std::string(hex) + ", " + std::to_string(position) +
         ", 1)) - 1)";
}

// Byte k (0: least significant) of a little-endian 8-byte value given as hex() text.
std::string byte_of(std::string_view hex, int k) {
  return "(" + nibble(hex, 2 * k + 1) + " * 16 + " + nibble(hex, 2 * k + 2) + ")";
}

// The top 16 bits (sign, 11-bit exponent, top 4 mantissa bits) of a binary64 given as hex().
std::string high16(std::string_view hex) {
  return "((" + byte_of(hex, 7) + " << 8) | " + byte_of(hex, 6) + ")";
}

// The low 48 bits of the mantissa. (SQLite's <<, >>, & and | share one precedence, left to
// right: every shift is parenthesised.)
std::string low48(std::string_view hex) {
  std::string sql = "(";
  for (int k = 5; k >= 0; --k) {
    sql += "(" + byte_of(hex, k) + " << " + std::to_string(8 * k) + ")" + (k > 0 ? " | " : ")");
  }
  return sql;
}

// The double of the IEEE-754 binary64 whose top 16 and low 48 bits are the integer columns
// `high` and `low`: (-1)^sign (implicit + mantissa / 2^52) 2^(max(e, 1) - 1023), the implicit
// bit 0 for subnormals (e = 0); NULL for Inf and NaN (e = 2047).
std::string binary64(std::string_view high, std::string_view low) {
  const std::string h(high);
  const std::string exponent = "((" + h + " >> 4) & 2047)";
  const std::string mantissa = "(((" + h + " & 15) << 48) | " + std::string(low) + ")";
  return "CASE WHEN " + exponent + " = 2047 THEN NULL ELSE (1 - 2 * (" + h + " >> 15)) * (" + "(" +
         exponent + " > 0) + " + mantissa + " / 4503599627370496.0) * " +
         "(SELECT scale FROM float64_exponents WHERE exponent = " + exponent + ") END";
}

// Elements per chunk in array_view: a BLOB is cut into chunks of this many doubles first.
constexpr int kChunkElements = 256;

// One row per element of an array of doubles: `blob_columns` of `table` decoded side by side,
// with `source_keys` (columns of the table, renamed as `keys`) and the element's 0-based index as
// `index_name`. The BLOBs of one row have the same length (the store checks it on write); the
// first one gives the count.
//
// Cost. SQLite reads a whole BLOB for every substr() of it, so cutting 8 bytes per element
// straight from a 30 000-element BLOB would read it 30 000 times. The view cuts each BLOB into
// chunks of kChunkElements first and the elements from the chunks. The chunks' SELECT DISTINCT
// (its rows are distinct anyway) keeps SQLite from flattening it into the join, which would
// bring back the per-element read of the whole BLOB, while a WHERE on the keys (study_id,
// job_id, snapshot) is still pushed down into it: a filtered query decodes only what it names.
std::string array_view(std::string_view view, std::string_view table, std::string_view source_keys,
                       std::string_view keys, std::string_view index_name,
                       std::initializer_list<std::pair<const char*, const char*>> blob_columns) {
  const std::string first = blob_columns.begin()->first;
  const std::string chunk = std::to_string(kChunkElements);
  const std::string chunk_bytes = std::to_string(8 * kChunkElements);
  const std::string longest =
      "(SELECT max(length(" + first + ")) / 8 FROM " + std::string(table) + ")";
  std::string chunk_fields;
  std::string hex_fields;
  std::string bit_fields;
  std::string decoded;
  for (const auto& [blob, as] : blob_columns) {
    const std::string hex = std::string(as) + "_hex";
    chunk_fields += ", substr(t." + std::string(blob) + ", " + chunk_bytes + " * c.chunk + 1, " +
                    chunk_bytes + ") AS " + as + "_chunk";
    hex_fields += ", hex(substr(" + std::string(as) + "_chunk, 8 * e.element + 1, 8)) AS " + hex;
    bit_fields += ", " + high16(hex) + " AS " + as + "_high, " + low48(hex) + " AS " + as + "_low";
    decoded += ", " + binary64(std::string(as) + "_high", std::string(as) + "_low") + " AS " + as;
  }
  const std::string first_chunk = std::string(blob_columns.begin()->second) + "_chunk";
  return "CREATE VIEW " + std::string(view) + " AS\nWITH RECURSIVE\n" +
         "chunk_index(chunk) AS (SELECT 0 WHERE " + longest + " > 0 UNION ALL SELECT chunk + 1 " +
         "FROM chunk_index WHERE (chunk + 1) * " + chunk + " < " + longest + "),\n" +
         "element_index(element) AS (SELECT 0 UNION ALL SELECT element + 1 FROM element_index " +
         "WHERE element + 1 < " + chunk + "),\n" + "chunks AS (SELECT DISTINCT " +
         std::string(source_keys) + ", c.chunk" + chunk_fields + " FROM " + std::string(table) +
         " AS t JOIN chunk_index AS c ON c.chunk * " + chunk + " < length(t." + first +
         ") / 8),\n" + "hex_rows AS (SELECT DISTINCT " + std::string(keys) + ", chunk * " + chunk +
         " + e.element AS element" + hex_fields + " FROM chunks JOIN element_index AS e ON " +
         "e.element < length(" + first_chunk + ") / 8),\n" + "bit_rows AS (SELECT *" + bit_fields +
         " FROM hex_rows)\n" + "SELECT " + std::string(keys) + ", element AS " +
         std::string(index_name) + decoded + " FROM bit_rows;\n";
}

// Every column of `table` (as the file has them: a newer schema's columns too), in their order,
// prefixed by `alias`, except those in `replaced`, which give their own expression.
Result<std::string> every_column(sql::Connection& c, const std::string& table,
                                 const std::string& alias,
                                 const std::map<std::string, std::string>& replaced) {
  Result<sql::Statement> info = c.prepare("SELECT name FROM pragma_table_info(?) ORDER BY cid");
  if (!info.ok())
    return info.error();
  info->bind_text(1, table);
  std::string list;
  for (;;) {
    Result<bool> row = info->step();
    if (!row.ok())
      return row.error();
    if (!*row)
      break;
    const std::string column = info->text(0);
    const auto replacement = replaced.find(column);
    list += (list.empty() ? "" : ", ") +
            (replacement == replaced.end() ? alias + "." + column : replacement->second);
  }
  if (list.empty())
    return Error::internal("reader views: the table " + table + " has no columns");
  return list;
}

// jobs_columns and series_columns: the select lists of v_jobs and v_series (every_column).
std::string views_sql(const std::string& jobs_columns, const std::string& series_columns) {
  std::string sql;
  sql += R"sql(
CREATE VIEW v_studies AS
SELECT s.id AS study_id, s.sweep_field, s.last_sequence,
       )sql" +
         iso_time("s.create_time_ms") + " AS create_time, " + iso_time("s.update_time_ms") +
         R"sql( AS update_time,
       count(j.id) AS jobs,
       count(*) FILTER (WHERE j.state = 1) AS queued,
       count(*) FILTER (WHERE j.state = 2) AS running,
       count(*) FILTER (WHERE j.state = 3) AS succeeded,
       count(*) FILTER (WHERE j.state = 4) AS failed,
       count(*) FILTER (WHERE j.state = 5) AS cancelling,
       count(*) FILTER (WHERE j.state = 6) AS cancelled
FROM studies AS s LEFT JOIN jobs AS j ON j.study_id = s.id
GROUP BY s.id;

CREATE VIEW v_jobs AS
SELECT )sql" +
         jobs_columns + ",\n       " + iso_time("j.create_time_ms") + " AS create_time, " +
         iso_time("j.update_time_ms") + R"sql( AS update_time
FROM jobs AS j LEFT JOIN job_states AS k ON k.state = j.state;

CREATE VIEW v_series AS
SELECT )sql" +
         series_columns +
         R"sql(
FROM series AS s LEFT JOIN series_phases AS p ON p.phase = s.phase;

CREATE VIEW v_events AS
SELECT e.study_id, e.sequence, e.job_id, )sql" +
         iso_time("e.time_ms") + R"sql( AS time, k.name AS kind, e.payload
FROM events AS e LEFT JOIN event_kinds AS k ON k.kind = e.kind;

CREATE VIEW v_psd_snapshots AS
SELECT study_id, job_id, snapshot, trigger, target, plate_height, plate_force,
       CASE WHEN step >= 0 THEN step END AS step, length(diameters) / 8 AS fragments
FROM psd_snapshots;
)sql";
  sql += array_view("v_psd_fragments", "psd_snapshots", "study_id, job_id, snapshot",
                    "study_id, job_id, snapshot", "fragment",
                    {{"diameters", "diameter"}, {"volumes", "volume"}});
  sql += array_view("v_sweep_values", "studies", "id AS study_id, sweep_field",
                    "study_id, sweep_field", "value_index", {{"sweep_values", "value"}});
  return sql;
}

Status fill(sql::Connection& c, const char* table, const char* key, const Name* names, int count) {
  Result<sql::Statement> insert = c.prepare("INSERT OR REPLACE INTO " + std::string(table) + " (" +
                                            key + ", name) VALUES (?, ?)");
  if (!insert.ok())
    return insert.error();
  for (int i = 0; i < count; ++i) {
    insert->bind_int(1, names[i].number).bind_text(2, names[i].name);
    if (Status s = insert->run(); !s)
      return s;
  }
  return Status::Ok();
}

Status install(sql::Connection& c) {
  if (Status s = drop_reader_views(c); !s)
    return s;
  if (Status s = c.exec(kLookupTables); !s)
    return s;
  // Rows of an older build whose names changed are replaced; no other rows are ever there.
  if (Status s = c.exec("DELETE FROM job_states; DELETE FROM series_phases; DELETE FROM "
                        "event_kinds; DELETE FROM float64_exponents;");
      !s)
    return s;
  if (Status s = fill(c, "job_states", "state", kJobStates, std::size(kJobStates)); !s)
    return s;
  if (Status s = fill(c, "series_phases", "phase", kSeriesPhases, std::size(kSeriesPhases)); !s)
    return s;
  if (Status s = fill(c, "event_kinds", "kind", kEventKinds, std::size(kEventKinds)); !s)
    return s;
  Result<sql::Statement> scale =
      c.prepare("INSERT INTO float64_exponents (exponent, scale) VALUES (?, ?)");
  if (!scale.ok())
    return scale.error();
  for (int exponent = 0; exponent <= 2046; ++exponent) {
    scale->bind_int(1, exponent).bind_real(2, std::ldexp(1.0, std::max(exponent, 1) - 1023));
    if (Status s = scale->run(); !s)
      return s;
  }
  // v_jobs and v_series follow their tables' columns, so a schema version that adds one needs
  // no change here; the numbers are replaced by their names.
  Result<std::string> jobs_columns =
      every_column(c, "jobs", "j", {{"id", "j.id AS job_id"}, {"state", "k.name AS state"}});
  if (!jobs_columns.ok())
    return jobs_columns.error();
  Result<std::string> series_columns =
      every_column(c, "series", "s", {{"phase", "p.name AS phase"}});
  if (!series_columns.ok())
    return series_columns.error();
  return c.exec(views_sql(*jobs_columns, *series_columns).c_str());
}

}  // namespace

Status drop_reader_views(sql::Connection& c) {
  for (const char* view : kViews) {
    if (Status s = c.exec(("DROP VIEW IF EXISTS " + std::string(view)).c_str()); !s)
      return s;
  }
  return Status::Ok();
}

Status install_reader_views(sql::Connection& c) {
  if (Status s = c.exec("BEGIN IMMEDIATE"); !s)
    return s;
  if (Status s = install(c); !s) {
    const Status rolled_back = c.exec("ROLLBACK");
    return Error{ErrorCode::kInternal, "cannot create the reader views of '" + c.path() +
                                           "': " + s.error().message +
                                           (rolled_back ? "" : " (and the rollback failed)")};
  }
  return c.exec("COMMIT");
}

}  // namespace crush::storage

// The row codec, private to the store (store.h is the interface): how each struct of store.h
// becomes a row of its table and back, with the one list of its columns, and the errors that
// name a row. A reader reads the columns in the order of its list; a SELECT of that list and an
// INSERT of it share the list, so a column is named in one place.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "crush/common/result.h"
#include "storage/sqlite_db.h"
#include "storage/store.h"

namespace crush::storage::detail {

int64_t now_ms();  // Unix time, ms

// A uint64 as SQLite's int64 and back, by bit pattern (C++20: modular).
inline int64_t to_i64(uint64_t v) {
  return static_cast<int64_t>(v);
}
inline uint64_t to_u64(int64_t v) {
  return static_cast<uint64_t>(v);
}

// Little-endian IEEE-754 doubles, independent of the host's byte order. `what` names the
// column in the error for a blob that is not a whole number of doubles.
std::string encode_doubles(const std::vector<double>& values);
Result<std::vector<double>> decode_doubles(std::string_view bytes, const char* what);

bool valid_state(JobState s);
Error not_found(const std::string& what);
Error invalid(const std::string& what);
// "job 'j' of study 's'", as every message about a job names it.
std::string job_name(const std::string& study_id, const std::string& job_id);
// kInvalidArgument unless limit > 0; `what` is the argument's name.
Status check_limit(int limit, const char* what);

// A column list with every column as <table_alias>.<column> ("a, b" -> "j.a, j.b").
std::string prefixed(const char* columns, const char* table_alias);

// --- Readers and writers, one per struct (column order fixed by the lists) ---

extern const char* const kStudyColumns;
Result<StudyRow> read_study(const sql::Statement& s);

extern const char* const kJobColumns;
JobRow read_job(const sql::Statement& s);
// A job's warnings are one TEXT cell: the sentences joined by newlines (they hold none).
std::string join_lines(const std::vector<std::string>& lines);

extern const char* const kLeaseColumns;  // as j.<column>; state is not among them
JobLease read_lease(const sql::Statement& s);

extern const char* const kEventColumns;
EventRow read_event(const sql::Statement& s);

extern const char* const kSeriesColumns;
SeriesRow read_series(const sql::Statement& s);
void bind_series(sql::Statement& s, const SeriesRow& row);  // ?1 .. ?18

extern const char* const kPsdColumns;
Result<PsdRow> read_psd(const sql::Statement& s);

extern const char* const kNetworkColumns;
Result<NetworkRow> read_network(const sql::Statement& s);

extern const char* const kFragmentColumns;  // without study_id and job_id
FragmentRow read_fragment(const sql::Statement& s);
// ?1 study_id, ?2 job_id, then kFragmentColumns as ?3 .. ?12.
void bind_fragment(sql::Statement& s, const std::string& study_id, const std::string& job_id,
                   const FragmentRow& row);

}  // namespace crush::storage::detail

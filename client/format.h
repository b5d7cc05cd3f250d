// Output of the query commands in three forms:
//   table  aligned columns for people (numbers to 6 significant digits, units in the headers),
//   csv    a header row, then one record per line; numbers in the shortest form that reads
//          back to the same double,
//   json   the protobuf JSON of the response message (lowerCamelCase names, every field
//          printed), so it parses back into the message.
#pragma once

#include <iosfwd>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <google/protobuf/message.h>

#include "crush/v1/crush_service.pb.h"

namespace crush::client {

enum class OutputFormat { kTable, kCsv, kJson };

std::optional<OutputFormat> parse_output_format(std::string_view name);

// Rows of cells under named columns; numeric columns are right-aligned in a table.
struct Table {
  struct Column {
    std::string csv_header;    // e.g. force_N
    std::string table_header;  // e.g. "F [N]"
    bool numeric = true;
  };
  std::vector<Column> columns;
  std::vector<std::vector<std::string>> rows;
};

void write_csv(const Table& table, std::ostream& out);
void write_aligned(const Table& table, std::ostream& out);
void write_json(const google::protobuf::Message& message, std::ostream& out);

// One sample per row; csv_precise selects the round-trip number form.
Table series_table(const crush::v1::GetSeriesResponse& series, bool csv_precise);
Table fragments_table(const crush::v1::GetFragmentsResponse& fragments, bool csv_precise);
Table studies_table(const crush::v1::ListStudiesResponse& studies);
Table jobs_table(const crush::v1::ListJobsResponse& jobs);

// A table of (quantity, x, value, sd) rows holding every number of the distribution: the
// cumulative volume fraction on its d/d_max grid (with its spread over realizations), the
// number and volume densities on the bin centres, then the fits, the fragments in each fit's
// range and whether it is meaningful (1 or 0), and the counts (x and sd empty where they do not
// apply). The snapshots used and the warnings are in the table and json forms.
Table distribution_table(const crush::v1::Distribution& distribution, bool csv_precise);

void write_series(const crush::v1::GetSeriesResponse& series, OutputFormat format,
                  std::ostream& out);
void write_fragments(const crush::v1::GetFragmentsResponse& fragments, OutputFormat format,
                     std::ostream& out);
// table: a summary (sweep value, realizations, fragments, fits with their fragment counts), the
// snapshot each realization contributed, the warnings, then the CVF where it changes and the
// non-empty density bins as aligned tables.
void write_distribution(const crush::v1::Distribution& distribution, OutputFormat format,
                        std::ostream& out);
// table: gamma pooled and per realization (mean, sd), the targets with their mean heights, each
// realization's own gamma, the warnings; csv: name, heights, gamma for the pooled collapse, then
// one row per realization; json: the message.
void write_collapse(const crush::v1::Collapse& collapse, OutputFormat format, std::ostream& out);
// table: a summary (sweep value, realizations, contacts), the snapshot each realization
// contributed, the warnings, then the data; csv: the data columns; json: the message.
// Anisotropy rows: phi and <f_n>* (mean, sd) for all pairs and for generation < 4.
void write_anisotropy(const crush::v1::Anisotropy& anisotropy, OutputFormat format,
                      std::ostream& out);
// Coordination rows: the bins of d/d_max with their grains and <z> (mean, sd), then the fit.
void write_coordination(const crush::v1::Coordination& coordination, OutputFormat format,
                        std::ostream& out);
void write_studies(const crush::v1::ListStudiesResponse& studies, OutputFormat format,
                   std::ostream& out);
// A study with its jobs; json: {"study": Study, "jobs": [Job, ...]}.
void write_study(const crush::v1::Study& study, const crush::v1::ListJobsResponse& jobs,
                 OutputFormat format, std::ostream& out);
void write_job(const crush::v1::Job& job, OutputFormat format, std::ostream& out);

// Cells: the shortest round-trip form (csv) or 6 significant digits (table).
std::string format_number(double value, bool csv_precise);
// ISO 8601 UTC, e.g. 2024-05-01T12:00:00Z; "-" for 0.
std::string format_unix_ms(std::int64_t unix_ms);
const char* job_state_name(crush::v1::JobState state);

// A CSV line split into cells (RFC 4180 quotes); the inverse of write_csv's rows.
std::vector<std::string> split_csv_line(std::string_view line);

}  // namespace crush::client

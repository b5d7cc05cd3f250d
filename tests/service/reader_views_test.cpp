// The store's reader views (server/storage/reader_views.h) as a sqlite3 or pandas user meets
// them: a second connection to the file, plain SQL, names instead of numbers, PSD arrays as rows.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <stdlib.h>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "crush/v1/crush_service.pb.h"
#include "storage/schema.h"
#include "storage/sqlite_db.h"
#include "storage/store.h"
#include "store_file_test.h"

namespace crush::storage {
namespace {

namespace fs = std::filesystem;

class ReaderViewsTest : public StoreFileTest {
 protected:
  // A connection as a user's sqlite3 would open it: read-only, nothing of crushd's.
  std::unique_ptr<sql::Connection> user_connection() {
    auto c = sql::Connection::open(path_, sql::Connection::Role::kReader);
    EXPECT_TRUE(c.ok()) << (c.ok() ? "" : c.error().message);
    return c.ok() ? std::move(c).value() : nullptr;
  }

  // Every row of a query, each column as text ("NULL" for NULL).
  static std::vector<std::vector<std::string>> rows(sql::Connection& c, const std::string& query,
                                                    int columns) {
    std::vector<std::vector<std::string>> out;
    Result<sql::Statement> statement = c.prepare(query);
    EXPECT_TRUE(statement.ok()) << query << ": "
                                << (statement.ok() ? "" : statement.error().message);
    if (!statement.ok())
      return out;
    for (;;) {
      Result<bool> row = statement->step();
      EXPECT_TRUE(row.ok()) << query;
      if (!row.ok() || !*row)
        break;
      std::vector<std::string> values;
      for (int i = 0; i < columns; ++i)
        values.push_back(statement->is_null(i) ? "NULL" : statement->text(i));
      out.push_back(values);
    }
    return out;
  }

  // A study with a job in each of three states, series samples in two phases, a PSD snapshot
  // of awkward doubles and one whose step was not recorded.
  void fill(Store& store) {
    StudyRow study;
    study.id = "s1";
    study.scene_json = "{}";
    study.sweep_field = "material.grainFriction";
    study.sweep_values = {0.3, -0.0, 1e-310};  // a subnormal too
    std::vector<JobRow> jobs(3);
    for (int i = 0; i < 3; ++i) {
      jobs[i].id = std::to_string(i);
      jobs[i].seed = 7 + static_cast<uint64_t>(i);
    }
    ASSERT_TRUE(store.create_study(study, jobs).ok());
    jobs[1].study_id = jobs[2].study_id = "s1";
    jobs[1].state = JobState::kRunning;
    jobs[2].state = JobState::kFailed;
    jobs[2].error = "solver broke down";
    ASSERT_TRUE(store.update_job(jobs[1]).ok());
    ASSERT_TRUE(store.update_job(jobs[2]).ok());

    std::vector<SeriesRow> samples(2);
    for (int i = 0; i < 2; ++i) {
      samples[i].study_id = "s1";
      samples[i].job_id = "1";
      samples[i].step = 10 * (i + 1);
      samples[i].phase = static_cast<int>(i == 0 ? v1::PREPARATION : v1::LOADING);
      samples[i].plate_force = 100.0 * i;
    }
    ASSERT_TRUE(store.append_series(samples).ok());

    PsdRow psd;
    psd.study_id = "s1";
    psd.job_id = "1";
    psd.index = 0;
    psd.trigger = "height";
    psd.target = 0.03;
    psd.plate_height = 0.0299;
    psd.plate_force = 1234.5;
    psd.step = 4200;
    psd.diameters = kDiameters;
    psd.volumes = kVolumes;
    ASSERT_TRUE(store.save_psd(psd).ok());
    PsdRow unknown_step = psd;
    unknown_step.index = 1;
    unknown_step.step = -1;
    unknown_step.diameters = {0.01};
    unknown_step.volumes = {1e-6};
    ASSERT_TRUE(store.save_psd(unknown_step).ok());
  }

  // Every kind of binary64 that decoding could get wrong: signs, zero and -0, subnormals, the
  // extremes, a value needing all 52 mantissa bits, Inf and NaN (read as NULL).
  inline static const std::vector<double> kDiameters = {0.05,
                                                        1.0 / 3.0,
                                                        -0.0,
                                                        0.0,
                                                        std::numeric_limits<double>::denorm_min(),
                                                        std::numeric_limits<double>::min(),
                                                        std::numeric_limits<double>::max(),
                                                        -2.5e-3,
                                                        std::nextafter(1.0, 2.0),
                                                        std::numeric_limits<double>::infinity(),
                                                        std::numeric_limits<double>::quiet_NaN()};
  inline static const std::vector<double> kVolumes = {6.5e-5, 1e-300, 2.0, 3.0, 4.0, 5.0,
                                                      6.0,    7.0,    8.0, 9.0, 10.0};

};

TEST_F(ReaderViewsTest, LookupTablesHoldTheProtoEnumsNames) {
  auto store = open_store();
  ASSERT_TRUE(store);
  auto c = user_connection();
  ASSERT_TRUE(c);
  const auto states = rows(*c, "SELECT state, name FROM job_states ORDER BY state", 2);
  const auto* state_enum = v1::JobState_descriptor();
  ASSERT_EQ(states.size(), static_cast<size_t>(state_enum->value_count() - 1));  // not 0
  for (const auto& row : states)
    EXPECT_EQ(row[1], v1::JobState_Name(static_cast<v1::JobState>(std::stoi(row[0]))));

  const auto phases = rows(*c, "SELECT phase, name FROM series_phases ORDER BY phase", 2);
  ASSERT_EQ(phases.size(), static_cast<size_t>(v1::Phase_descriptor()->value_count()));
  for (const auto& row : phases)
    EXPECT_EQ(row[1], v1::Phase_Name(static_cast<v1::Phase>(std::stoi(row[0]))));

  // events.kind is the number of the Event payload's field (job_service.cpp).
  const auto kinds = rows(*c, "SELECT kind, name FROM event_kinds ORDER BY kind", 2);
  const auto* payload = v1::Event::descriptor()->FindOneofByName("payload");
  ASSERT_NE(payload, nullptr);
  ASSERT_EQ(kinds.size(), static_cast<size_t>(payload->field_count()));
  for (const auto& row : kinds) {
    const auto* field = v1::Event::descriptor()->FindFieldByNumber(std::stoi(row[0]));
    ASSERT_NE(field, nullptr) << row[0];
    EXPECT_EQ(field->containing_oneof(), payload);
    EXPECT_EQ(row[1], field->name());
  }
}

TEST_F(ReaderViewsTest, ViewsShowNamesStepsAndEveryPsdFragmentBitForBit) {
  auto store = open_store();
  ASSERT_TRUE(store);
  fill(*store);
  auto c = user_connection();
  ASSERT_TRUE(c);

  EXPECT_EQ(rows(*c, "SELECT job_id, state, error FROM v_jobs ORDER BY ordinal", 3),
            (std::vector<std::vector<std::string>>{
                {"0", "QUEUED", ""}, {"1", "RUNNING", ""}, {"2", "FAILED", "solver broke down"}}));
  EXPECT_EQ(rows(*c, "SELECT jobs, queued, running, failed, succeeded FROM v_studies", 5),
            (std::vector<std::vector<std::string>>{{"3", "1", "1", "1", "0"}}));
  const auto times = rows(*c, "SELECT create_time FROM v_jobs", 1);
  ASSERT_FALSE(times.empty());
  EXPECT_EQ(times[0][0].size(), std::string("2026-12-16T18:56:40.041Z").size()) << times[0][0];
  EXPECT_EQ(rows(*c, "SELECT step, phase FROM v_series ORDER BY step", 2),
            (std::vector<std::vector<std::string>>{{"10", "PREPARATION"}, {"20", "LOADING"}}));
  EXPECT_EQ(rows(*c,
                 "SELECT snapshot, trigger, step, fragments FROM v_psd_snapshots "
                 "ORDER BY snapshot",
                 4),
            (std::vector<std::vector<std::string>>{{"0", "height", "4200", "11"},
                                                   {"1", "height", "NULL", "1"}}));

  // The decoded doubles, compared by their bits with what was stored.
  Result<sql::Statement> fragments = c->prepare(
      "SELECT fragment, diameter, volume FROM v_psd_fragments WHERE study_id = 's1' AND "
      "job_id = '1' AND snapshot = 0 ORDER BY fragment");
  ASSERT_TRUE(fragments.ok()) << fragments.error().message;
  size_t count = 0;
  while (fragments->step().value()) {
    const size_t i = static_cast<size_t>(fragments->integer(0));
    ASSERT_EQ(i, count++);
    if (std::isfinite(kDiameters[i])) {
      ASSERT_FALSE(fragments->is_null(1)) << i;
      const double diameter = fragments->real(1);
      EXPECT_EQ(std::memcmp(&diameter, &kDiameters[i], sizeof(double)), 0)
          << i << ": " << diameter << " for " << kDiameters[i];
    } else {
      EXPECT_TRUE(fragments->is_null(1)) << i;
    }
    const double volume = fragments->real(2);
    EXPECT_EQ(std::memcmp(&volume, &kVolumes[i], sizeof(double)), 0) << i;
  }
  EXPECT_EQ(count, kDiameters.size());
  EXPECT_EQ(rows(*c, "SELECT count(*) FROM v_psd_fragments WHERE snapshot = 1", 1)[0][0], "1");

  Result<sql::Statement> sweep =
      c->prepare("SELECT value_index, value FROM v_sweep_values ORDER BY value_index");
  ASSERT_TRUE(sweep.ok()) << sweep.error().message;
  const std::vector<double> values = {0.3, -0.0, 1e-310};  // as fill() stored them
  size_t value_count = 0;
  while (sweep->step().value()) {
    const double value = sweep->real(1);
    EXPECT_EQ(std::memcmp(&value, &values.at(value_count), sizeof(double)), 0) << value;
    ++value_count;
  }
  EXPECT_EQ(value_count, values.size());
}

TEST_F(ReaderViewsTest, LongArraysDecodeAcrossChunksAndFilterBySnapshot) {
  auto store = open_store();
  ASSERT_TRUE(store);
  fill(*store);
  // Lengths around the view's chunks of 256 doubles, values over the whole exponent range.
  std::vector<PsdRow> snapshots;
  uint64_t bits = 0x9e3779b97f4a7c15ull;
  for (const int length : {255, 256, 257, 1000}) {
    PsdRow psd;
    psd.study_id = "s1";
    psd.job_id = "2";
    psd.index = length;
    psd.trigger = "load";
    psd.step = length;
    for (int i = 0; i < length; ++i) {
      bits = bits * 6364136223846793005ull + 1442695040888963407ull;
      double value;  // any bit pattern: every sign, exponent and mantissa
      std::memcpy(&value, &bits, sizeof value);
      psd.diameters.push_back(std::isfinite(value) ? value : 1.5);
      psd.volumes.push_back(static_cast<double>(i));
    }
    ASSERT_TRUE(store->save_psd(psd).ok());
    snapshots.push_back(psd);
  }
  auto c = user_connection();
  ASSERT_TRUE(c);
  for (const PsdRow& psd : snapshots) {
    Result<sql::Statement> rows_of = c->prepare(
        "SELECT fragment, diameter, volume FROM v_psd_fragments WHERE study_id = 's1' AND "
        "job_id = '2' AND snapshot = ? ORDER BY fragment");
    ASSERT_TRUE(rows_of.ok()) << rows_of.error().message;
    rows_of->bind_int(1, psd.index);
    size_t count = 0;
    while (rows_of->step().value()) {
      ASSERT_EQ(rows_of->integer(0), static_cast<int64_t>(count));
      const double diameter = rows_of->real(1);
      EXPECT_EQ(std::memcmp(&diameter, &psd.diameters[count], sizeof(double)), 0)
          << "snapshot " << psd.index << " fragment " << count << ": " << diameter << " for "
          << psd.diameters[count];
      EXPECT_EQ(rows_of->real(2), psd.volumes[count]);
      ++count;
    }
    EXPECT_EQ(count, psd.diameters.size());
  }
}

TEST_F(ReaderViewsTest, ReopeningRecreatesThemOnceAndLeavesTheDataAsItWas) {
  {
    auto store = open_store();
    ASSERT_TRUE(store);
    fill(*store);
  }
  const auto dump = [this] {
    auto c = user_connection();
    return rows(*c,
                "SELECT study_id, job_id, snapshot, hex(diameters), hex(volumes), step FROM "
                "psd_snapshots ORDER BY 1, 2, 3",
                6);
  };
  const auto before = dump();
  for (int open = 0; open < 2; ++open) {
    auto store = open_store();
    ASSERT_TRUE(store);
    EXPECT_EQ(store->schema_version().value(), kSchemaVersion);  // no version of their own
  }
  EXPECT_EQ(dump(), before);
  auto c = user_connection();
  EXPECT_EQ(rows(*c, "SELECT count(*) FROM sqlite_schema WHERE type = 'view'", 1)[0][0], "7");
  EXPECT_EQ(rows(*c, "SELECT count(*) FROM job_states", 1)[0][0], "6");
  EXPECT_EQ(rows(*c, "SELECT count(*) FROM float64_exponents", 1)[0][0], "2047");
  EXPECT_EQ(rows(*c, "SELECT state FROM v_jobs WHERE job_id = '2'", 1)[0][0], "FAILED");
  EXPECT_EQ(rows(*c, "SELECT count(*) FROM v_psd_fragments", 1)[0][0], "12");
  // Read-only: a view takes no writes, even on a connection that may write.
  auto writer = sql::Connection::open(path_, sql::Connection::Role::kWriter);
  ASSERT_TRUE(writer.ok());
  EXPECT_FALSE((*writer)->exec("DELETE FROM v_jobs").ok());
  EXPECT_FALSE((*writer)->exec("UPDATE v_psd_fragments SET diameter = 1").ok());
}

TEST_F(ReaderViewsTest, JobsAndSeriesViewsFollowTheirTablesColumnsOnTheNextOpen) {
  const auto names = [this](const std::string& table) {
    auto c = user_connection();
    std::vector<std::string> out;
    for (const auto& row : rows(*c, "SELECT name FROM pragma_table_info('" + table + "')", 1))
      out.push_back(row[0]);
    return out;
  };
  { auto store = open_store(); }
  std::vector<std::string> series = names("series");
  EXPECT_EQ(names("v_series"), series);  // phase keeps its place, as a name
  std::vector<std::string> jobs = names("jobs");
  std::replace(jobs.begin(), jobs.end(), std::string("id"), std::string("job_id"));
  jobs.push_back("create_time");
  jobs.push_back("update_time");
  EXPECT_EQ(names("v_jobs"), jobs);

  // A later schema version adds a column (as a migration would): the next open shows it.
  {
    auto c = sql::Connection::open(path_, sql::Connection::Role::kWriter);
    ASSERT_TRUE(c.ok());
    ASSERT_TRUE((*c)->exec("ALTER TABLE series ADD COLUMN a_later_column REAL").ok());
  }
  { auto store = open_store(); }
  series.push_back("a_later_column");
  EXPECT_EQ(names("v_series"), series);
}

TEST_F(ReaderViewsTest, AMigratedVersionOneFileGetsThemToo) {
  {
    auto c = sql::Connection::open(path_, sql::Connection::Role::kWriter);
    ASSERT_TRUE(c.ok()) << c.error().message;
    ASSERT_TRUE((*c)->exec(migration_sql(1)).ok());
    ASSERT_TRUE((*c)->exec("PRAGMA application_id = 1129468744; PRAGMA user_version = 1;"
                           "INSERT INTO studies VALUES ('a', '{}', NULL, '', x'', 0, 1, 2);"
                           "INSERT INTO jobs VALUES ('a', '0', 0, 7, 0.0, 3, '', 1.0, 900, 'load',"
                           " 1, 2);"
                           "INSERT INTO psd_snapshots VALUES ('a', '0', 0, 'load', 2e4, 0.03, "
                           "2.1e4, x'000000000000f03f', x'0000000000000040');")
                    .ok());
  }
  auto store = open_store();
  ASSERT_TRUE(store);
  auto c = user_connection();
  EXPECT_EQ(rows(*c, "SELECT state FROM v_jobs", 1)[0][0], "SUCCEEDED");
  EXPECT_EQ(rows(*c, "SELECT step, fragments FROM v_psd_snapshots", 2),
            (std::vector<std::vector<std::string>>{{"NULL", "1"}}));
  EXPECT_EQ(rows(*c, "SELECT diameter, volume FROM v_psd_fragments", 2),
            (std::vector<std::vector<std::string>>{{"1.0", "2.0"}}));
  EXPECT_TRUE(rows(*c, "SELECT * FROM v_sweep_values", 1).empty());
}

}  // namespace
}  // namespace crush::storage

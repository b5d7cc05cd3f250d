// crush::storage::Store against real SQLite files in a fresh temporary directory.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <signal.h>
#include <stdlib.h>
#include <string>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>

#include "storage/database_lock.h"
#include "storage/schema.h"
#include "storage/sqlite_db.h"
#include "storage/store.h"
#include "store_file_test.h"

namespace crush::storage {
namespace {

namespace fs = std::filesystem;

FragmentRow fragment(uint64_t id, uint64_t parent = 0) {
  FragmentRow f;
  f.id = id;
  f.parent = parent;
  return f;
}

std::vector<char> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Overwrites a 4-byte big-endian field of the SQLite header (60: user_version, 68:
// application_id) of a closed database, the way a newer build or another program would leave it.
void patch_header(const fs::path& p, long offset, uint32_t value) {
  std::fstream f(p, std::ios::binary | std::ios::in | std::ios::out);
  ASSERT_TRUE(f.good());
  f.seekp(offset);
  const char bytes[4] = {static_cast<char>(value >> 24), static_cast<char>(value >> 16),
                         static_cast<char>(value >> 8), static_cast<char>(value)};
  f.write(bytes, 4);
}

uint32_t header_field(const fs::path& p, size_t offset) {
  const std::vector<char> b = read_bytes(p);
  if (b.size() < offset + 4) {
    return 0xffffffffu;
  }
  uint32_t v = 0;
  for (size_t i = 0; i < 4; ++i) {
    v = (v << 8) | static_cast<unsigned char>(b[offset + i]);
  }
  return v;
}

class StoreTest : public StoreFileTest {
 protected:
  static StudyRow study(const std::string& id, int64_t create_ms, const std::string& request = "") {
    StudyRow s;
    s.id = id;
    s.scene_json = R"({"name":")" + id + R"(","grains":{"count":3}})";
    s.request_id = request;
    s.sweep_field = "material.grainFriction";
    s.sweep_values = {0.3, 0.4};
    s.create_time_ms = create_ms;
    return s;
  }

  static std::vector<JobRow> jobs(int n, JobState state = JobState::kQueued) {
    std::vector<JobRow> out;
    for (int i = 0; i < n; ++i) {
      JobRow j;
      j.id = std::to_string(i);
      j.seed = 0xfedcba9876543210ull + static_cast<uint64_t>(i);  // above 2^63 on purpose
      j.sweep_value = 0.3 + 0.1 * i;
      j.state = state;
      out.push_back(j);
    }
    return out;
  }

};

TEST_F(StoreTest, CreateGetListPageAndDeleteCascades) {
  auto store = open_store();
  ASSERT_TRUE(store);
  for (int i = 0; i < 5; ++i) {
    // Two studies share a create time: the id breaks the tie.
    auto created = store->create_study(study("s" + std::to_string(i), 1000 + i / 2), jobs(3));
    ASSERT_TRUE(created.ok()) << created.error().message;
  }
  auto got = store->get_study("s3");
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->scene_json, R"({"name":"s3","grains":{"count":3}})");
  EXPECT_EQ(got->sweep_field, "material.grainFriction");
  EXPECT_EQ(got->sweep_values, (std::vector<double>{0.3, 0.4}));
  EXPECT_EQ(got->create_time_ms, 1001);
  EXPECT_EQ(store->get_study("nope").error().code, ErrorCode::kNotFound);

  // Paging: 2 + 2 + 1, in (create time, id) order, no repeats.
  std::vector<std::string> seen;
  std::string after;
  for (int page = 0; page < 4; ++page) {
    auto list = store->list_studies(2, after);
    ASSERT_TRUE(list.ok()) << list.error().message;
    if (list->empty()) {
      break;
    }
    EXPECT_LE(list->size(), 2u);
    for (const auto& s : *list) {
      seen.push_back(s.id);
    }
    after = list->back().id;
  }
  EXPECT_EQ(seen, (std::vector<std::string>{"s0", "s1", "s2", "s3", "s4"}));
  EXPECT_EQ(store->list_studies(0, "").error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(store->list_studies(2, "gone").error().code, ErrorCode::kNotFound);

  auto listed = store->list_jobs("s1");
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 3u);
  EXPECT_EQ((*listed)[2].id, "2");
  EXPECT_EQ((*listed)[2].seed, 0xfedcba9876543212ull);
  EXPECT_EQ((*listed)[2].study_id, "s1");
  EXPECT_DOUBLE_EQ((*listed)[2].sweep_value, 0.5);

  // Fill everything below s1 (and s2, which must survive).
  for (const std::string id : {"s1", "s2"}) {
    ASSERT_TRUE(store->append_events({{id, 0, "0", 0, 1, "a"}, {id, 0, "1", 0, 1, "b"}}).ok());
    ASSERT_TRUE(store->append_series({{id, "0", 10}, {id, "0", 20}}).ok());
    ASSERT_TRUE(store->save_fragments(id, "0", {fragment(1), fragment(2, 1)}).ok());
    ASSERT_TRUE(store->save_psd({id, "1", 0, "load", 1e3, 0.1, 1e3, {1.0}, {2.0}}).ok());
    ASSERT_TRUE(store->save_checkpoint(id, "2", 7, {1, 2, 3}).ok());
  }
  ASSERT_TRUE(store->delete_study("s1").ok());
  EXPECT_EQ(store->delete_study("s1").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->get_study("s1").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->list_jobs("s1").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->get_job("s1", "0").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->events_after("s1", 0, 10).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->series("s1", "0", -1, 10).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->fragments("s1", "0", 0, 10).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->load_checkpoint("s1", "2").error().code, ErrorCode::kNotFound);

  // The rows are gone, not hidden: a new study with the same ids starts empty.
  ASSERT_TRUE(store->create_study(study("s1", 5000), jobs(3)).ok());
  EXPECT_TRUE(store->events_after("s1", 0, 10)->empty());
  EXPECT_TRUE(store->series("s1", "0", -1, 10)->empty());
  EXPECT_TRUE(store->fragments("s1", "0", 0, 10)->empty());
  EXPECT_TRUE(store->psds("s1", "1")->empty());
  EXPECT_FALSE(store->load_checkpoint("s1", "2")->has_value());
  EXPECT_EQ(store->append_events({{"s1", 0, "", 0, 1, "x"}}).value(), (std::vector<int64_t>{1}));

  // s2 is untouched.
  EXPECT_EQ(store->events_after("s2", 0, 10)->size(), 2u);
  EXPECT_EQ(store->series("s2", "0", -1, 10)->size(), 2u);
  EXPECT_EQ(store->fragments("s2", "0", 0, 10)->size(), 2u);
  EXPECT_EQ(store->psds("s2", "1")->size(), 1u);
  EXPECT_EQ(store->load_checkpoint("s2", "2")->value().step, 7);
}

TEST_F(StoreTest, CreateIsIdempotentByRequestId) {
  auto store = open_store();
  ASSERT_TRUE(store);
  auto first = store->create_study(study("a", 100, "req-1"), jobs(2));
  ASSERT_TRUE(first.ok());
  auto again = store->create_study(study("b", 200, "req-1"), jobs(5));
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(again->id, "a");
  EXPECT_EQ(again->create_time_ms, 100);
  EXPECT_EQ(store->get_study("b").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->list_jobs("a")->size(), 2u);

  // Empty request ids never collide; a repeated id without a request id is refused.
  EXPECT_TRUE(store->create_study(study("c", 300), jobs(1)).ok());
  EXPECT_TRUE(store->create_study(study("d", 300), jobs(1)).ok());
  auto dup = store->create_study(study("c", 400), jobs(1));
  ASSERT_FALSE(dup.ok());
  EXPECT_EQ(dup.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(dup.error().message.find("'c'"), std::string::npos);

  // Bad input is refused before anything is written.
  auto twins = jobs(2);
  twins[1].id = "0";
  EXPECT_EQ(store->create_study(study("e", 1), twins).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(store->create_study(study("", 1), jobs(1)).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(store->get_study("e").error().code, ErrorCode::kNotFound);

  // Concurrent retries of one request create one study.
  std::vector<std::thread> threads;
  std::vector<std::string> ids(8);
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      auto r = store->create_study(study("r" + std::to_string(t), 10, "req-2"), jobs(1));
      ids[t] = r.ok() ? r->id : "error";
    });
  }
  for (auto& t : threads) {
    t.join();
  }
  EXPECT_EQ(std::set<std::string>(ids.begin(), ids.end()).size(), 1u) << ids[0];
}

TEST_F(StoreTest, ConcurrentEventAppendsAreGapFreeAndReplayExactly) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(4)).ok());
  ASSERT_TRUE(store->create_study(study("other", 2), jobs(1)).ok());
  constexpr int kThreads = 8;
  constexpr int kCalls = 60;
  std::vector<std::vector<int64_t>> got(kThreads);
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kCalls; ++i) {
        std::vector<EventRow> batch;
        const int n = 1 + (i % 3);
        for (int k = 0; k < n; ++k) {
          batch.push_back(
              {"s", 0, std::to_string(t % 4), 0, k,
               "t" + std::to_string(t) + "-" + std::to_string(i) + "-" + std::to_string(k)});
        }
        batch.push_back({"other", 0, "0", 0, 9, "o"});  // a second study in the same call
        auto seq = store->append_events(batch);
        if (!seq.ok() || seq->size() != batch.size()) {
          ++failures;
          continue;
        }
        // Within one call the study's sequences are consecutive.
        for (int k = 1; k < n; ++k) {
          if ((*seq)[k] != (*seq)[k - 1] + 1) {
            ++failures;
          }
        }
        got[t].insert(got[t].end(), seq->begin(), seq->begin() + n);
        // Persisted before the call returned: the last one is readable now.
        auto back = store->events_after("s", (*seq)[n - 1] - 1, 1);
        if (!back.ok() || back->size() != 1 || back->front().payload != batch[n - 1].payload) {
          ++failures;
        }
      }
    });
  }
  for (auto& t : threads) {
    t.join();
  }
  ASSERT_EQ(failures.load(), 0);
  std::vector<int64_t> all;
  for (const auto& g : got) {
    all.insert(all.end(), g.begin(), g.end());
  }
  std::sort(all.begin(), all.end());
  const auto total = static_cast<int64_t>(all.size());
  EXPECT_EQ(total, kThreads * (kCalls / 3) * (1 + 2 + 3));
  for (int64_t i = 0; i < total; ++i) {
    ASSERT_EQ(all[i], i + 1);
  }
  auto other = store->events_after("other", 0, 100000);
  ASSERT_TRUE(other.ok());
  EXPECT_EQ(static_cast<int>(other->size()), kThreads * kCalls);
  EXPECT_EQ(other->back().sequence, kThreads * kCalls);

  // events_after(k) returns exactly k+1..N; paging with any limit covers all once.
  for (int64_t k : {int64_t{0}, int64_t{1}, int64_t{17}, total - 1, total, total + 5}) {
    auto after = store->events_after("s", k, 1000000);
    ASSERT_TRUE(after.ok());
    ASSERT_EQ(static_cast<int64_t>(after->size()), std::max<int64_t>(0, total - k));
    for (size_t i = 0; i < after->size(); ++i) {
      ASSERT_EQ((*after)[i].sequence, k + 1 + static_cast<int64_t>(i));
    }
  }
  int64_t cursor = 0;
  std::set<std::string> payloads;
  for (;;) {
    auto page = store->events_after("s", cursor, 37);
    ASSERT_TRUE(page.ok());
    if (page->empty()) {
      break;
    }
    for (const auto& e : *page) {
      ASSERT_EQ(e.sequence, cursor + 1);
      cursor = e.sequence;
      payloads.insert(e.payload);
      EXPECT_GT(e.time_ms, 0);
    }
  }
  EXPECT_EQ(cursor, total);
  EXPECT_EQ(static_cast<int64_t>(payloads.size()), total);

  // Per job: increasing, no repeats, and the same events as the study log.
  int64_t job_total = 0;
  for (int j = 0; j < 4; ++j) {
    auto je = store->job_events_after("s", std::to_string(j), 0, 1000000);
    ASSERT_TRUE(je.ok());
    for (size_t i = 1; i < je->size(); ++i) {
      ASSERT_GT((*je)[i].sequence, (*je)[i - 1].sequence);
    }
    job_total += static_cast<int64_t>(je->size());
  }
  EXPECT_EQ(job_total, total);
  EXPECT_EQ(store->get_study("s")->last_sequence, total);
}

TEST_F(StoreTest, EventAppendIsAllOrNothing) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(1)).ok());
  auto bad = store->append_events({{"s", 0, "0", 0, 1, "kept?"}, {"missing", 0, "0", 0, 1, "x"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kNotFound);
  EXPECT_NE(bad.error().message.find("missing"), std::string::npos);
  EXPECT_TRUE(store->events_after("s", 0, 10)->empty());
  // The failed call consumed no sequence number.
  EXPECT_EQ(store->append_events({{"s", 0, "0", 0, 1, "y"}}).value(), (std::vector<int64_t>{1}));
  EXPECT_EQ(store->events_after("s", 0, 0).error().code, ErrorCode::kInvalidArgument);
}

TEST_F(StoreTest, ConcurrentWritesAreBatchedIntoFewerTransactions) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(16)).ok());
  const StoreStats before = store->stats();
  constexpr int kThreads = 16;
  constexpr int kCalls = 40;
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kCalls; ++i) {
        JobRow j;
        j.study_id = "s";
        j.id = std::to_string(t);
        j.state = JobState::kRunning;
        j.step = i;
        j.progress = i / double(kCalls);
        if (!store->update_job(j).ok() || !store->append_events({{"s", 0, j.id, 0, 1, "p"}}).ok()) {
          ++failures;
        }
      }
    });
  }
  for (auto& t : threads) {
    t.join();
  }
  ASSERT_EQ(failures.load(), 0);
  const StoreStats after = store->stats();
  const uint64_t calls = after.write_calls - before.write_calls;
  const uint64_t transactions = after.transactions - before.transactions;
  EXPECT_EQ(calls, uint64_t{2 * kThreads * kCalls});
  EXPECT_LT(transactions, calls);
  EXPECT_GT(after.largest_batch, 1u);
  std::cout << "[ stats    ] " << calls << " write calls in " << transactions
            << " transactions, largest batch " << after.largest_batch << "\n";
  EXPECT_EQ(store->get_job("s", "5")->step, kCalls - 1);
  EXPECT_EQ(store->events_after("s", 0, 100000)->size(), size_t{kThreads * kCalls});
}

TEST_F(StoreTest, ReopenKeepsEverythingAndFindsUnfinishedJobs) {
  {
    auto store = open_store();
    ASSERT_TRUE(store);
    auto js = jobs(4);
    js[1].state = JobState::kSucceeded;
    ASSERT_TRUE(store->create_study(study("a", 10), js).ok());
    ASSERT_TRUE(store->create_study(study("b", 20), jobs(2)).ok());
    JobRow running = store->get_job("a", "2").value();
    running.state = JobState::kRunning;
    running.step = 1234;
    running.progress = 0.25;
    running.stop_reason = "";
    running.sweep_cap_steps = 17;
    running.warnings = {"first", "second"};
    ASSERT_TRUE(store->update_job(running).ok());
    JobRow failed = store->get_job("b", "1").value();
    failed.state = JobState::kFailed;
    failed.error = "NaN in the solver";
    ASSERT_TRUE(store->update_job(failed).ok());
    ASSERT_TRUE(store->append_events({{"a", 0, "2", 0, 3, std::string("\0bin\xff", 5)}}).ok());
    ASSERT_TRUE(store->save_checkpoint("a", "2", 1200, {9, 8, 7}).ok());
    JobRow ghost;
    ghost.study_id = "a";
    ghost.id = "99";
    EXPECT_EQ(store->update_job(ghost).error().code, ErrorCode::kNotFound);
    EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  }
  EXPECT_EQ(header_field(path_, 60), static_cast<uint32_t>(kSchemaVersion));  // user_version
  EXPECT_EQ(header_field(path_, 68), 0x43525348u);  // application_id "CRSH"

  auto store = open_store();
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  auto a = store->get_study("a");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->sweep_values, (std::vector<double>{0.3, 0.4}));
  EXPECT_GE(a->update_time_ms, a->create_time_ms);
  auto job = store->get_job("a", "2");
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->state, JobState::kRunning);
  EXPECT_EQ(job->step, 1234);
  EXPECT_DOUBLE_EQ(job->progress, 0.25);
  EXPECT_EQ(store->get_job("b", "1")->error, "NaN in the solver");
  auto events = store->events_after("a", 0, 10);
  ASSERT_TRUE(events.ok());
  ASSERT_EQ(events->size(), 1u);
  EXPECT_EQ(events->front().payload, std::string("\0bin\xff", 5));
  EXPECT_EQ(events->front().kind, 3);
  EXPECT_EQ(store->load_checkpoint("a", "2")->value().bytes, (std::vector<uint8_t>{9, 8, 7}));

  auto unfinished = store->jobs_in_states({JobState::kQueued, JobState::kRunning});
  ASSERT_TRUE(unfinished.ok());
  std::vector<std::string> names;
  for (const auto& j : *unfinished) {
    names.push_back(j.study_id + "/" + j.id + ":" + std::to_string(static_cast<int>(j.state)));
  }
  EXPECT_EQ(names, (std::vector<std::string>{"a/0:1", "a/2:2", "a/3:1", "b/0:1"}));
  // A restart resumes these rows: every column of a job reads back as get_job reads it.
  const JobRow& resumed = (*unfinished)[1];
  EXPECT_EQ(resumed.step, 1234);
  EXPECT_EQ(resumed.sweep_cap_steps, 17);
  EXPECT_EQ(resumed.warnings, (std::vector<std::string>{"first", "second"}));
  EXPECT_TRUE(store->jobs_in_states({})->empty());
  EXPECT_EQ(store->jobs_in_states({static_cast<JobState>(42)}).error().code,
            ErrorCode::kInvalidArgument);
}

TEST_F(StoreTest, AVersionOneFileIsMigratedKeepingItsRowsAndMarkingStepsUnknown) {
  {  // A file as crushd with schema version 1 left it: one job, one PSD snapshot.
    auto c = sql::Connection::open(path_, sql::Connection::Role::kWriter);
    ASSERT_TRUE(c.ok()) << c.error().message;
    ASSERT_TRUE((*c)->exec(migration_sql(1)).ok());
    ASSERT_TRUE((*c)->exec("PRAGMA application_id = 1129468744; PRAGMA user_version = 1;").ok());
    ASSERT_TRUE((*c)->exec("INSERT INTO studies VALUES ('a', '{}', NULL, '', x'', 0, 1, 2);"
                           "INSERT INTO jobs VALUES ('a', '0', 0, 7, 0.0, 3, '', 1.0, 900, 'load',"
                           " 1, 2);"
                           "INSERT INTO psd_snapshots VALUES ('a', '0', 0, 'load', 2e4, 0.03, "
                           "2.1e4, x'000000000000f03f', x'0000000000000040');")
                    .ok());
  }
  auto store = open_store();
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  const JobRow job = store->get_job("a", "0").value();
  EXPECT_EQ(job.step, 900);
  EXPECT_EQ(job.stop_reason, "load");
  EXPECT_TRUE(job.warnings.empty());
  const std::vector<PsdRow> psds = store->psds("a", "0").value();
  ASSERT_EQ(psds.size(), 1u);
  EXPECT_EQ(psds[0].step, -1);  // not recorded by version 1
  EXPECT_DOUBLE_EQ(psds[0].plate_force, 2.1e4);
  EXPECT_EQ(psds[0].diameters, (std::vector<double>{1.0}));
  EXPECT_EQ(psds[0].volumes, (std::vector<double>{2.0}));
}

TEST_F(StoreTest, SnapshotStepsAndJobWarningsReadBackAsWritten) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(1)).ok());
  PsdRow row{"s", "0", 0, "load", 2e4, 0.03, 8.5e4, {1.0}, {2.0}, 4321};
  ASSERT_TRUE(store->save_psd(row).ok());
  EXPECT_EQ(store->psds("s", "0")->front().step, 4321);
  EXPECT_EQ(store->study_psds("s")->front().step, 4321);
  JobRow job = store->get_job("s", "0").value();
  job.warnings = {"loading.stop.load: overshot", "second: \"quoted\", with, commas"};
  ASSERT_TRUE(store->update_job(job).ok());
  EXPECT_EQ(store->get_job("s", "0")->warnings, job.warnings);
  EXPECT_EQ(store->list_jobs("s")->front().warnings, job.warnings);
  job.warnings.clear();
  ASSERT_TRUE(store->update_job(job).ok());
  EXPECT_TRUE(store->get_job("s", "0")->warnings.empty());
}

TEST_F(StoreTest, NetworkSnapshotsReadBackAsWrittenAndGoWithTheirStudy) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(2)).ok());
  NetworkRow row{"s", "1", 0, 25000, 0.04, 25600, 500, {0, 1, 0, 0, 1, 2.5}, {0.05, 0.04}, {0, 3}};
  ASSERT_TRUE(store->save_network(row).ok());
  NetworkRow first = row;
  first.job_id = "0";
  ASSERT_TRUE(store->save_network(first).ok());
  const std::vector<NetworkRow> back = store->networks("s", "1").value();
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].target_load, 25000);
  EXPECT_EQ(back[0].plate_force, 25600);
  EXPECT_EQ(back[0].step, 500);
  EXPECT_EQ(back[0].pairs, row.pairs);
  EXPECT_EQ(back[0].diameters, row.diameters);
  EXPECT_EQ(back[0].generations, row.generations);
  const std::vector<NetworkRow> all = store->study_networks("s").value();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].job_id, "0");  // job order
  NetworkRow malformed = row;
  malformed.pairs.push_back(1.0);
  EXPECT_EQ(store->save_network(malformed).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(store->networks("s", "9").error().code, ErrorCode::kNotFound);
  ASSERT_TRUE(store->delete_study("s").ok());
  EXPECT_EQ(store->study_networks("s").error().code, ErrorCode::kNotFound);
}

TEST_F(StoreTest, ParaViewSnapshotsRoundTripAndAVersionTwoFileIsMigratedKeepingItsData) {
  {
    auto store = open_store();
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->create_study(study("s", 1), jobs(2)).ok());
  }
  // A version-2 file: the same tables without vtk_snapshots and the columns of versions 4 to 7,
  // and without the reader views, which name those columns and which the old code never made
  // (made with Debian's sqlite3).
  const std::string downgrade =
      "sqlite3 " + path_ +
      " 'DROP VIEW v_series; DROP VIEW v_jobs; "
      "DROP TABLE vtk_snapshots; ALTER TABLE series DROP COLUMN inertial_number; "
      "ALTER TABLE series DROP COLUMN stop_reason; ALTER TABLE series DROP COLUMN applied_load; "
      "ALTER TABLE jobs DROP COLUMN build_attempts; "
      "ALTER TABLE jobs DROP COLUMN sweep_cap_steps; ALTER TABLE jobs DROP COLUMN lease_id; "
      "ALTER TABLE jobs DROP COLUMN lease_holder; ALTER TABLE jobs DROP COLUMN lease_remote; "
      "ALTER TABLE jobs DROP COLUMN lease_expiry_ms; ALTER TABLE jobs DROP COLUMN lease_count; "
      "PRAGMA user_version = 2;'";
  ASSERT_EQ(std::system(downgrade.c_str()), 0);
  ASSERT_EQ(header_field(path_, 60), 2u);
  auto store = open_store();
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  EXPECT_EQ(store->list_jobs("s")->size(), 2u) << "the migration keeps what was stored";
  EXPECT_TRUE(store->vtk_snapshot_index("s", "0")->empty());
  EXPECT_EQ(store->vtk_snapshot_index("s", "zz").error().code, ErrorCode::kNotFound);
  const std::string grains(200000, 'g');  // documents are large text
  ASSERT_TRUE(store->save_vtk_snapshot({"s", "0", 0, 10, 0.5, grains, "contacts 0"}).ok());
  ASSERT_TRUE(store->save_vtk_snapshot({"s", "0", 1, 20, 1.0, "grains 1", "contacts 1"}).ok());
  ASSERT_TRUE(store->save_vtk_snapshot({"s", "0", 1, 21, 1.05, "grains 1b", "contacts 1b"}).ok());
  EXPECT_EQ(store->save_vtk_snapshot({"s", "zz", 0, 1, 0.0, "", ""}).error().code,
            ErrorCode::kNotFound);
  auto index = store->vtk_snapshot_index("s", "0");
  ASSERT_TRUE(index.ok());
  ASSERT_EQ(index->size(), 2u);
  EXPECT_EQ((*index)[1].step, 21) << "the last save of an index replaces the earlier";
  EXPECT_DOUBLE_EQ((*index)[1].time, 1.05);
  EXPECT_TRUE((*index)[0].grains_vtp.empty()) << "the index carries no documents";
  auto first = store->vtk_snapshot("s", "0", 0);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->grains_vtp, grains);
  EXPECT_EQ(first->contacts_vtp, "contacts 0");
  EXPECT_EQ(store->vtk_snapshot("s", "0", 2).error().code, ErrorCode::kNotFound);
  ASSERT_TRUE(store->delete_study("s").ok());
  EXPECT_EQ(store->vtk_snapshot("s", "0", 0).error().code, ErrorCode::kNotFound);
}

TEST_F(StoreTest, AVersionThreeFileIsMigratedAndSeriesRowsCarryTheInertialNumberAndStopReason) {
  {  // A file as crushd with schema version 3 left it: one job with one series sample.
    auto c = sql::Connection::open(path_, sql::Connection::Role::kWriter);
    ASSERT_TRUE(c.ok()) << c.error().message;
    for (int version = 1; version <= 3; ++version)
      ASSERT_TRUE((*c)->exec(migration_sql(version)).ok()) << version;
    ASSERT_TRUE((*c)->exec("PRAGMA application_id = 1129468744; PRAGMA user_version = 3;").ok());
    ASSERT_TRUE((*c)->exec("INSERT INTO studies VALUES ('a', '{}', NULL, '', x'', 0, 1, 2);"
                           "INSERT INTO jobs VALUES ('a', '0', 0, 7, 0.0, 3, '', 1.0, 900, 'load',"
                           " 1, 2, '');"
                           "INSERT INTO series VALUES ('a', '0', 900, 0.045, 1e-3, 0.03, 2.1e4, "
                           "2.2e4, 1e-5, 3, 1e-6, 40, 1e-5, 500.0, 3, 1.0);")
                    .ok());
  }
  auto store = open_store();
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  std::vector<SeriesRow> old_rows = store->series("a", "0", -1, 10).value();
  ASSERT_EQ(old_rows.size(), 1u) << "the migration keeps the stored samples";
  EXPECT_EQ(old_rows[0].step, 900);
  EXPECT_DOUBLE_EQ(old_rows[0].plate_force, 2.1e4);
  EXPECT_TRUE(std::isnan(old_rows[0].inertial_number)) << "not recorded by version 3";
  EXPECT_EQ(old_rows[0].stop_reason, "") << "not recorded by version 3";

  SeriesRow loading = old_rows[0];
  loading.step = 1000;
  loading.inertial_number = 2.5e-4;
  SeriesRow done = loading;
  done.step = 1100;
  done.inertial_number = std::numeric_limits<double>::quiet_NaN();  // undefined: no force
  done.stop_reason = "no_grains";
  ASSERT_TRUE(store->append_series({loading, done}).ok());
  const std::vector<SeriesRow> rows = store->series("a", "0", 900, 10).value();
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].inertial_number, 2.5e-4);
  EXPECT_EQ(rows[0].stop_reason, "");
  EXPECT_TRUE(std::isnan(rows[1].inertial_number)) << "NaN is stored as NULL and read as NaN";
  EXPECT_EQ(rows[1].stop_reason, "no_grains");
}

TEST_F(StoreTest, AVersionFourFileIsMigratedAndJobsCarryTheirStepsAtTheSweepCap) {
  {  // A file as crushd with schema version 4 left it: one finished job.
    auto c = sql::Connection::open(path_, sql::Connection::Role::kWriter);
    ASSERT_TRUE(c.ok()) << c.error().message;
    for (int version = 1; version <= 4; ++version)
      ASSERT_TRUE((*c)->exec(migration_sql(version)).ok()) << version;
    ASSERT_TRUE((*c)->exec("PRAGMA application_id = 1129468744; PRAGMA user_version = 4;").ok());
    ASSERT_TRUE((*c)->exec("INSERT INTO studies VALUES ('a', '{}', NULL, '', x'', 0, 1, 2);"
                           "INSERT INTO jobs VALUES ('a', '0', 0, 7, 0.0, 3, '', 1.0, 900, 'load',"
                           " 1, 2, '', 0);")
                    .ok());
  }
  auto store = open_store();
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  JobRow job = store->get_job("a", "0").value();
  EXPECT_EQ(job.step, 900) << "the migration keeps the stored job";
  EXPECT_EQ(job.sweep_cap_steps, 0) << "not recorded by version 4";
  job.sweep_cap_steps = 17;
  ASSERT_TRUE(store->update_job(job).ok());
  EXPECT_EQ(store->get_job("a", "0").value().sweep_cap_steps, 17);
}

TEST_F(StoreTest, AVersionFiveFileIsMigratedAndItsJobsStartWithoutALease) {
  {  // A file as crushd with schema version 5 left it: one running job, one queued.
    auto c = sql::Connection::open(path_, sql::Connection::Role::kWriter);
    ASSERT_TRUE(c.ok()) << c.error().message;
    for (int version = 1; version <= 5; ++version)
      ASSERT_TRUE((*c)->exec(migration_sql(version)).ok()) << version;
    ASSERT_TRUE((*c)->exec("PRAGMA application_id = 1129468744; PRAGMA user_version = 5;").ok());
    ASSERT_TRUE((*c)->exec("INSERT INTO studies VALUES ('a', '{}', NULL, '', x'', 0, 1, 2);"
                           "INSERT INTO jobs VALUES ('a', '0', 0, 7, 0.0, 2, '', 0.5, 450, '',"
                           " 1, 2, '', 0, 3);"
                           "INSERT INTO jobs VALUES ('a', '1', 1, 8, 0.0, 1, '', 0.0, 0, '',"
                           " 1, 2, '', 0, 0);")
                    .ok());
  }
  auto store = open_store();
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  const JobRow job = store->get_job("a", "0").value();
  EXPECT_EQ(job.step, 450) << "the migration keeps the stored job";
  EXPECT_EQ(job.sweep_cap_steps, 3);
  EXPECT_TRUE(store->leases().value().empty()) << "version 5 held no leases";
  const JobLease lease = store->claim_job({"a", "0", "L1", "crushd serve", false, 100, 0}, 10).value();
  EXPECT_EQ(lease.count, 1) << "the first lease of a migrated job";
}

TEST_F(StoreTest, AVersionSixFileIsMigratedAndSeriesRowsCarryTheAppliedLoad) {
  {  // A file as crushd with schema version 6 left it: one job with one series sample.
    auto c = sql::Connection::open(path_, sql::Connection::Role::kWriter);
    ASSERT_TRUE(c.ok()) << c.error().message;
    for (int version = 1; version <= 6; ++version)
      ASSERT_TRUE((*c)->exec(migration_sql(version)).ok()) << version;
    ASSERT_TRUE((*c)->exec("PRAGMA application_id = 1129468744; PRAGMA user_version = 6;").ok());
    ASSERT_TRUE((*c)->exec("INSERT INTO studies VALUES ('a', '{}', NULL, '', x'', 0, 1, 2);"
                           "INSERT INTO jobs VALUES ('a', '0', 0, 7, 0.0, 3, '', 1.0, 900, 'load',"
                           " 1, 2, '', 0, 0, '', '', 0, 0, 0);"
                           "INSERT INTO series VALUES ('a', '0', 900, 0.045, 1e-3, 0.03, 2.1e4, "
                           "2.2e4, 1e-5, 3, 1e-6, 40, 1e-5, 500.0, 3, 1.0, 2e-4, 'load');")
                    .ok());
  }
  auto store = open_store();
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version().value(), kSchemaVersion);
  std::vector<SeriesRow> old_rows = store->series("a", "0", -1, 10).value();
  ASSERT_EQ(old_rows.size(), 1u) << "the migration keeps the stored samples";
  EXPECT_EQ(old_rows[0].stop_reason, "load");
  EXPECT_EQ(old_rows[0].inertial_number, 2e-4);
  EXPECT_TRUE(std::isnan(old_rows[0].applied_load)) << "not recorded by version 6";

  SeriesRow pushed = old_rows[0];
  pushed.step = 1000;
  pushed.applied_load = 1200.0 / 7.0;
  SeriesRow displaced = pushed;
  displaced.step = 1100;
  displaced.applied_load = std::numeric_limits<double>::quiet_NaN();  // displacement control
  ASSERT_TRUE(store->append_series({pushed, displaced}).ok());
  const std::vector<SeriesRow> rows = store->series("a", "0", 900, 10).value();
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].applied_load, 1200.0 / 7.0) << "bitwise";
  EXPECT_TRUE(std::isnan(rows[1].applied_load)) << "NaN is stored as NULL and read as NaN";
}

TEST_F(StoreTest, AJobIsLeasedToOneHolderUntilItsLeaseExpiresAndALostLeaseCannotBeRenewed) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(2)).ok());
  const JobLease first = store->claim_job({"s", "0", "A", "worker a", true, 1000, 0}, 500).value();
  EXPECT_EQ(first.count, 1);
  EXPECT_EQ(store->claim_job({"s", "0", "A", "worker a", true, 1000, 0}, 600).value().count, 1)
      << "a retried grant of the same lease id is the same lease";

  const Result<JobLease> taken = store->claim_job({"s", "0", "B", "worker b", true, 2000, 0}, 900);
  ASSERT_FALSE(taken.ok()) << "live until 1000";
  EXPECT_EQ(taken.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(taken.error().message.find("worker a"), std::string::npos) << taken.error().message;

  ASSERT_TRUE(store->renew_lease("s", "0", "A", 1500, 950).ok());
  EXPECT_FALSE(store->claim_job({"s", "0", "B", "worker b", true, 2000, 0}, 1200).ok())
      << "the heartbeat moved the deadline to 1500";

  const JobLease second = store->claim_job({"s", "0", "B", "worker b", true, 3000, 0}, 1501).value();
  EXPECT_EQ(second.count, 2) << "expired at 1500: leased again";
  const Status renewed = store->renew_lease("s", "0", "A", 4000, 1600);
  ASSERT_FALSE(renewed.ok()) << "the first holder lost the job";
  EXPECT_EQ(renewed.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(renewed.error().message.find("lease lost"), std::string::npos);
  EXPECT_EQ(store->renew_lease("s", "9", "A", 4000, 1600).error().code, ErrorCode::kNotFound);

  ASSERT_TRUE(store->release_lease("s", "0", "A").ok()) << "a stale release is a no-op";
  ASSERT_EQ(store->leases().value().size(), 1u);
  EXPECT_EQ(store->leases().value().front().holder, "worker b");
  ASSERT_TRUE(store->release_lease("s", "0", "B").ok());
  EXPECT_TRUE(store->leases().value().empty());

  JobRow done = store->get_job("s", "1").value();
  done.state = JobState::kSucceeded;
  ASSERT_TRUE(store->update_job(done).ok());
  EXPECT_EQ(store->claim_job({"s", "1", "C", "worker c", true, 9000, 0}, 1).error().code,
            ErrorCode::kFailedPrecondition)
      << "a finished job is not leased";
}

TEST_F(StoreTest, AStartingServerEndsTheLeasesOfItsOwnWorkersAndKeepsTheRemoteOnes) {
  {
    auto store = open_store();
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->create_study(study("s", 1), jobs(2)).ok());
    const int64_t forever = std::numeric_limits<int64_t>::max();
    ASSERT_TRUE(store->claim_job({"s", "0", "L", "crushd serve", false, forever, 0}, 1).ok());
    ASSERT_TRUE(store->claim_job({"s", "1", "R", "crushd work", true, 5000, 0}, 1).ok());
  }
  auto store = open_store();  // reopened: the leases survive the process
  ASSERT_TRUE(store);
  ASSERT_EQ(store->leases().value().size(), 2u);
  ASSERT_TRUE(store->release_local_leases().ok());
  const std::vector<JobLease> left = store->leases().value();
  ASSERT_EQ(left.size(), 1u);
  EXPECT_EQ(left.front().job_id, "1");
  EXPECT_TRUE(left.front().remote);
  EXPECT_EQ(left.front().expiry_ms, 5000);
}

TEST_F(StoreTest, ASecondDatabaseLockIsRefusedNamingTheHolderAndGrantedOnceReleased) {
  {
    auto first = DatabaseLock::acquire(path_, "crushd serve pid 1 on alpha");
    ASSERT_TRUE(first.ok()) << first.error().message;
    const auto second = DatabaseLock::acquire(path_, "crushd serve pid 2 on beta");
    ASSERT_FALSE(second.ok());
    EXPECT_EQ(second.error().code, ErrorCode::kFailedPrecondition);
    EXPECT_NE(second.error().message.find("crushd serve pid 1 on alpha"), std::string::npos)
        << second.error().message;
    EXPECT_NE(second.error().message.find(path_ + ".lock"), std::string::npos);
  }
  const auto again = DatabaseLock::acquire(path_, "crushd serve pid 3 on gamma");
  ASSERT_TRUE(again.ok()) << "released with the first holder";
  std::ifstream file(path_ + ".lock");
  std::string line;
  std::getline(file, line);
  EXPECT_EQ(line, "crushd serve pid 3 on gamma") << "the holder's line replaces the last one's";
}

TEST_F(StoreTest, BuildAttemptsCountTheBuildsThatNeverReturnedAndSurviveAReopen) {
  {
    auto store = open_store();
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->create_study(study("s", 1), jobs(2)).ok());
    EXPECT_EQ(store->begin_build("s", "0").value(), 1);
    EXPECT_EQ(store->begin_build("s", "0").value(), 2);
    EXPECT_EQ(store->begin_build("s", "1").value(), 1) << "per job";
    EXPECT_EQ(store->begin_build("s", "9").error().code, ErrorCode::kNotFound);
    EXPECT_EQ(store->end_build("s", "9").error().code, ErrorCode::kNotFound);
  }
  auto store = open_store();  // the count is in the file: a crash does not reset it
  ASSERT_TRUE(store);
  EXPECT_EQ(store->begin_build("s", "0").value(), 3);
  ASSERT_TRUE(store->end_build("s", "0").ok());
  EXPECT_EQ(store->begin_build("s", "0").value(), 1) << "a build that returned clears it";
}

TEST_F(StoreTest, NewerSchemaVersionIsRefusedAndLeftUnchanged) {
  {
    auto store = open_store();
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->create_study(study("a", 10), jobs(1)).ok());
  }
  ASSERT_FALSE(fs::exists(path_ + "-wal"));  // closed cleanly: everything is in the main file
  patch_header(path_, 60, 99);
  const std::vector<char> before = read_bytes(path_);
  auto refused = Store::open(path_);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(refused.error().message.find("99"), std::string::npos) << refused.error().message;
  EXPECT_NE(refused.error().message.find("version " + std::to_string(kSchemaVersion)),
            std::string::npos)
      << refused.error().message;
  EXPECT_EQ(read_bytes(path_), before);
  EXPECT_EQ(header_field(path_, 60), 99u);
}

TEST_F(StoreTest, ForeignAndBrokenFilesGiveErrorsNotCrashes) {
  // Not a database at all.
  const std::string junk_path = (dir_ / "junk.db").string();
  {
    std::ofstream out(junk_path, std::ios::binary);
    for (int i = 0; i < 4096; ++i) {
      out.put(static_cast<char>('a' + i % 26));
    }
  }
  const std::vector<char> junk = read_bytes(junk_path);
  auto bad = Store::open(junk_path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("not a database"), std::string::npos) << bad.error().message;
  EXPECT_EQ(read_bytes(junk_path), junk);

  // Another application's SQLite database.
  {
    auto store = open_store();
    ASSERT_TRUE(store);
  }
  patch_header(path_, 68, 0x12345678);
  auto foreign = Store::open(path_);
  ASSERT_FALSE(foreign.ok());
  EXPECT_NE(foreign.error().message.find("another application"), std::string::npos)
      << foreign.error().message;

  // A path that cannot be a database file.
  EXPECT_FALSE(Store::open(dir_.string()).ok());
  EXPECT_FALSE(Store::open((dir_ / "no" / "such" / "dir.db").string()).ok());

  // A truncated database.
  {
    auto store = Store::open((dir_ / "cut.db").string());
    ASSERT_TRUE(store.ok());
    ASSERT_TRUE((*store)->create_study(study("a", 10), jobs(50)).ok());
  }
  fs::resize_file(dir_ / "cut.db", 1500);
  auto cut = Store::open((dir_ / "cut.db").string());
  if (cut.ok()) {  // SQLite may only notice on first use: that must be an error too
    EXPECT_FALSE((*cut)->list_jobs("a").ok());
  }
}

TEST_F(StoreTest, CheckpointRoundTripsAndTheLatestReplacesTheEarlier) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(2)).ok());
  EXPECT_FALSE(store->load_checkpoint("s", "0")->has_value());
  EXPECT_EQ(store->load_checkpoint("s", "zz").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(store->save_checkpoint("s", "zz", 1, {1}).error().code, ErrorCode::kNotFound);

  std::vector<uint8_t> big(3 * 1024 * 1024 + 7);
  uint32_t x = 12345;
  for (auto& b : big) {
    x = x * 1664525u + 1013904223u;
    b = static_cast<uint8_t>(x >> 24);
  }
  big[0] = 0;
  big[1000] = 0;
  ASSERT_TRUE(store->save_checkpoint("s", "0", 100, big).ok());
  auto loaded = store->load_checkpoint("s", "0");
  ASSERT_TRUE(loaded.ok() && loaded->has_value());
  EXPECT_EQ((*loaded)->step, 100);
  EXPECT_TRUE((*loaded)->bytes == big);

  const std::vector<uint8_t> small = {0, 1, 2, 0, 255};
  ASSERT_TRUE(store->save_checkpoint("s", "0", 200, small).ok());
  loaded = store->load_checkpoint("s", "0");
  EXPECT_EQ((*loaded)->step, 200);
  EXPECT_EQ((*loaded)->bytes, small);

  ASSERT_TRUE(store->save_checkpoint("s", "1", 5, {}).ok());
  loaded = store->load_checkpoint("s", "1");
  ASSERT_TRUE(loaded.ok() && loaded->has_value());
  EXPECT_TRUE((*loaded)->bytes.empty());
}

TEST_F(StoreTest, LargePsdArraysRoundTripBitForBit) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(2)).ok());
  PsdRow row;
  row.study_id = "s";
  row.job_id = "0";
  row.index = 3;
  row.trigger = "height";
  row.target = 0.05;
  row.plate_height = 0.0499;
  row.plate_force = std::numeric_limits<double>::quiet_NaN();
  constexpr size_t kN = 100000;
  for (size_t i = 0; i < kN; ++i) {
    row.diameters.push_back(0.05 * std::pow(0.9999, static_cast<double>(i)));
    row.volumes.push_back(1e-300 * static_cast<double>(i) - 1e-310);
  }
  row.diameters[1] = -0.0;
  row.diameters[2] = std::numeric_limits<double>::infinity();
  row.diameters[3] = std::numeric_limits<double>::denorm_min();
  row.diameters[4] = std::numeric_limits<double>::quiet_NaN();
  ASSERT_TRUE(store->save_psd(row).ok());
  PsdRow early = row;
  early.index = 1;
  early.diameters = {1.0, 2.0};
  early.volumes = {3.0, 4.0};
  ASSERT_TRUE(store->save_psd(early).ok());
  PsdRow other = early;
  other.job_id = "1";
  ASSERT_TRUE(store->save_psd(other).ok());

  auto got = store->psds("s", "0");
  ASSERT_TRUE(got.ok());
  ASSERT_EQ(got->size(), 2u);
  EXPECT_EQ((*got)[0].index, 1);
  const PsdRow& back = (*got)[1];
  EXPECT_EQ(back.index, 3);
  EXPECT_EQ(back.trigger, "height");
  EXPECT_DOUBLE_EQ(back.plate_height, 0.0499);
  EXPECT_TRUE(std::isnan(back.plate_force));
  ASSERT_EQ(back.diameters.size(), kN);
  ASSERT_EQ(back.volumes.size(), kN);
  EXPECT_EQ(std::memcmp(back.diameters.data(), row.diameters.data(), kN * sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(back.volumes.data(), row.volumes.data(), kN * sizeof(double)), 0);

  // Same index replaces; the study view has every job's snapshots, in job order.
  early.diameters = {5.0};
  early.volumes = {6.0};
  ASSERT_TRUE(store->save_psd(early).ok());
  EXPECT_EQ(store->psds("s", "0")->front().diameters, (std::vector<double>{5.0}));
  auto all = store->study_psds("s");
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all->size(), 3u);
  EXPECT_EQ((*all)[2].job_id, "1");

  PsdRow mismatched = early;
  mismatched.volumes.clear();
  EXPECT_EQ(store->save_psd(mismatched).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(store->psds("s", "nope").error().code, ErrorCode::kNotFound);
}

TEST_F(StoreTest, SeriesAndFragmentsPageAndReplace) {
  auto store = open_store();
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->create_study(study("s", 1), jobs(1)).ok());
  std::vector<SeriesRow> rows;
  for (int i = 1; i <= 250; ++i) {
    SeriesRow r{"s", "0", i * 10};
    r.time = i * 5e-4;
    r.plate_force = 10.0 * i;
    r.fragments = i;
    r.sweeps = 3;
    r.residual = i == 7 ? std::numeric_limits<double>::quiet_NaN() : 1e-5;
    rows.push_back(r);
  }
  ASSERT_TRUE(store->append_series(rows).ok());
  // A resumed job re-emits a step: it replaces the old sample.
  SeriesRow again{"s", "0", 20};
  again.plate_force = -1.0;
  ASSERT_TRUE(store->append_series({again}).ok());
  int64_t after = -1;
  int count = 0;
  for (;;) {
    auto page = store->series("s", "0", after, 100);
    ASSERT_TRUE(page.ok());
    if (page->empty()) {
      break;
    }
    for (const auto& r : *page) {
      EXPECT_GT(r.step, after);
      after = r.step;
      ++count;
      if (r.step == 70) {
        EXPECT_TRUE(std::isnan(r.residual));
      }
      if (r.step == 20) {
        EXPECT_EQ(r.plate_force, -1.0);
      }
      if (r.step == 2500) {
        EXPECT_EQ(r.fragments, 250);
        EXPECT_DOUBLE_EQ(r.plate_force, 2500.0);
      }
    }
  }
  EXPECT_EQ(count, 250);
  EXPECT_EQ(store->append_series({{"s", "nope", 1}}).error().code, ErrorCode::kNotFound);

  std::vector<FragmentRow> frags;
  for (uint64_t id = 1; id <= 1000; ++id) {
    FragmentRow f = fragment(id, id / 2);
    f.generation = static_cast<int>(id % 10);
    f.birth_step = static_cast<int64_t>(id);
    f.volume = 1e-6;
    f.diameter = 0.02;
    f.death_step = id % 3 == 0 ? -1 : 5000;
    f.death = id % 3 == 0 ? "" : "size cut-off";
    frags.push_back(f);
  }
  ASSERT_TRUE(store->save_fragments("s", "0", frags).ok());
  uint64_t cursor = 0;
  size_t seen = 0;
  for (;;) {
    auto page = store->fragments("s", "0", cursor, 333);
    ASSERT_TRUE(page.ok());
    if (page->empty()) {
      break;
    }
    for (const auto& f : *page) {
      ASSERT_EQ(f.id, cursor + 1);
      cursor = f.id;
      ++seen;
    }
  }
  EXPECT_EQ(seen, 1000u);
  auto f3 = store->fragments("s", "0", 2, 1)->front();
  EXPECT_EQ(f3.parent, 1u);
  EXPECT_EQ(f3.death_step, -1);
  EXPECT_EQ(store->fragments("s", "0", 3, 1)->front().death, "size cut-off");
  ASSERT_TRUE(store->save_fragments("s", "0", {frags[0], frags[1]}).ok());
  EXPECT_EQ(store->fragments("s", "0", 0, 10000)->size(), 2u);
  EXPECT_TRUE(store->fragments("s", "0", ~uint64_t{0}, 10)->empty());
  EXPECT_EQ(store->save_fragments("s", "0", {fragment(~uint64_t{0})}).error().code,
            ErrorCode::kInvalidArgument);
}

TEST_F(StoreTest, JobCountsAndClosedStore) {
  auto store = open_store();
  ASSERT_TRUE(store);
  auto js = jobs(5);
  js[0].state = JobState::kSucceeded;
  js[1].state = JobState::kFailed;
  ASSERT_TRUE(store->create_study(study("s", 1), js).ok());
  auto counts = store->job_counts("s");
  ASSERT_TRUE(counts.ok());
  EXPECT_EQ(counts->total, 5);
  EXPECT_EQ(counts->queued, 3);
  EXPECT_EQ(counts->succeeded, 1);
  EXPECT_EQ(counts->failed, 1);
  EXPECT_EQ(store->job_counts("x").error().code, ErrorCode::kNotFound);
  store->close();
  store->close();
  EXPECT_EQ(store->get_study("s").error().code, ErrorCode::kFailedPrecondition);
  EXPECT_EQ(store->append_events({{"s", 0, "", 0, 1, ""}}).error().code,
            ErrorCode::kFailedPrecondition);
}

// A writer killed with SIGKILL mid-stream leaves a consistent file: every call is all or nothing.
TEST_F(StoreTest, KillNineLeavesAConsistentDatabase) {
  {
    auto store = open_store();
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->create_study(study("s", 1), jobs(1)).ok());
  }
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto opened = Store::open(path_);
    if (!opened.ok()) {
      _exit(2);
    }
    Store& store = **opened;
    for (uint64_t round = 1;; ++round) {
      std::vector<EventRow> five(5, EventRow{"s", 0, "0", 0, 1, std::to_string(round)});
      (void)store.append_events(five);
      std::vector<FragmentRow> table(50 + round % 50);
      for (size_t i = 0; i < table.size(); ++i) {
        table[i].id = i + 1;
        table[i].generation = static_cast<int>(round);
        table[i].death = std::to_string(table.size());
      }
      (void)store.save_fragments("s", "0", table);
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  ASSERT_EQ(kill(child, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status));

  auto store = open_store();
  ASSERT_TRUE(store);
  auto events = store->events_after("s", 0, 10000000);
  ASSERT_TRUE(events.ok());
  EXPECT_GT(events->size(), 0u);
  EXPECT_EQ(events->size() % 5, 0u);  // whole calls only
  for (size_t i = 0; i < events->size(); ++i) {
    ASSERT_EQ((*events)[i].sequence, static_cast<int64_t>(i + 1));
    ASSERT_EQ((*events)[i].payload, std::to_string(i / 5 + 1));
  }
  EXPECT_EQ(store->get_study("s")->last_sequence, static_cast<int64_t>(events->size()));
  std::cout << "[ killed   ] after " << events->size() / 5 << " committed event calls\n";
  auto table = store->fragments("s", "0", 0, 1000);
  ASSERT_TRUE(table.ok());
  if (!table->empty()) {  // one complete table from one round
    EXPECT_EQ(std::to_string(table->size()), table->front().death);
    for (const auto& f : *table) {
      ASSERT_EQ(f.generation, table->front().generation);
    }
  }
}

}  // namespace
}  // namespace crush::storage

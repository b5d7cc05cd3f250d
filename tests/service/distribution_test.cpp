// GetDistribution and GetCollapse over a store filled by hand (finished jobs and their PSD snapshots, no
// simulation): which snapshot answers a request, that the answer names it, that sweep values
// are never pooled, and that fits from few fragments are flagged.
#include <algorithm>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "api_convert/api_convert.h"
#include "jobs/job_service.h"
#include "storage/store.h"

namespace crush::jobs {
namespace {

namespace fs = std::filesystem;
using storage::JobRow;
using storage::JobState;
using storage::PsdRow;

// n fragments with diameters spread log-uniformly below d_max = 0.05 m (volumes ~ d^3).
PsdRow snapshot(const std::string& job, int index, const std::string& trigger, double target,
                double h, double force, std::int64_t step, int n) {
  PsdRow row;
  row.job_id = job;
  row.index = index;
  row.trigger = trigger;
  row.target = target;
  row.plate_height = h;
  row.plate_force = force;
  row.step = step;
  for (int i = 0; i < n; ++i) {
    const double d = 0.05 * std::pow(1e-3, static_cast<double>(i) / std::max(1, n - 1) * 0.5);
    row.diameters.push_back(d);
    row.volumes.push_back(0.4 * d * d * d);
  }
  return row;
}

class DistributionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::mt19937_64 random{std::random_device{}()};
    path_ =
        (fs::temp_directory_path() / ("crush-distribution-" + std::to_string(random()) + ".sqlite"))
            .string();
    auto store = storage::Store::open(path_);
    ASSERT_TRUE(store.ok()) << store.error().message;
    store_ = std::move(store).value();
  }
  void TearDown() override {
    service_.reset();
    store_.reset();
    for (const char* suffix : {"", "-wal", "-shm"})
      fs::remove(path_ + suffix);
  }

  // A finished study with one job per (sweep value, seed), then the service over the store.
  void make_study(const std::vector<double>& sweep_values, int seeds,
                  const std::vector<PsdRow>& snapshots, const std::string& stop_reason = "strain",
                  const std::vector<storage::NetworkRow>& networks = {}) {
    storage::StudyRow study;
    study.id = "s";
    study.scene_json = "{}";
    study.sweep_field = sweep_values.empty() ? "" : "loading.forceRate";
    study.sweep_values = sweep_values;
    std::vector<JobRow> jobs;
    for (std::size_t v = 0; v < std::max<std::size_t>(1, sweep_values.size()); ++v) {
      for (int seed = 0; seed < seeds; ++seed) {
        JobRow job;
        job.id = std::to_string(jobs.size());
        job.seed = static_cast<std::uint64_t>(seed);
        job.sweep_value = sweep_values.empty() ? 0.0 : sweep_values[v];
        job.state = JobState::kSucceeded;
        job.stop_reason = stop_reason;
        jobs.push_back(job);
      }
    }
    ASSERT_TRUE(store_->create_study(study, jobs).ok());
    for (PsdRow row : snapshots) {
      row.study_id = "s";
      ASSERT_TRUE(store_->save_psd(row).ok());
    }
    for (storage::NetworkRow row : networks) {
      row.study_id = "s";
      ASSERT_TRUE(store_->save_network(row).ok());
    }
    auto service = JobService::start(*store_, {});
    ASSERT_TRUE(service.ok()) << service.error().message;
    service_ = std::move(service).value();
  }

  Result<crush::v1::Distribution> at_height(const std::string& name, double h) {
    crush::v1::GetDistributionRequest request;
    request.set_name(name);
    request.set_plate_height(h);
    return distribution(request);
  }
  Result<crush::v1::Distribution> at_load(const std::string& name, double load,
                                          std::optional<double> sweep_value = std::nullopt) {
    crush::v1::GetDistributionRequest request;
    request.set_name(name);
    request.set_plate_load(load);
    if (sweep_value)
      request.set_sweep_value(*sweep_value);
    return distribution(request);
  }

  // The answers as the API gives them (api_convert.h), which these tests read.
  Result<crush::v1::Distribution> distribution(const crush::v1::GetDistributionRequest& request) {
    return api_convert::converted(
        service_->get_distribution(api_convert::distribution_query(request)),
        api_convert::distribution_message);
  }
  Result<crush::v1::Collapse> collapse(const std::string& name, std::vector<double> heights = {},
                                       std::optional<double> sweep_value = std::nullopt) {
    crush::v1::GetCollapseRequest request;
    request.set_name(name);
    request.mutable_plate_heights()->Add(heights.begin(), heights.end());
    if (sweep_value)
      request.set_sweep_value(*sweep_value);
    return api_convert::converted(service_->get_collapse(api_convert::collapse_query(request)),
                                  api_convert::collapse_message);
  }
  Result<crush::v1::Anisotropy> anisotropy_of(const crush::v1::GetNetworkRequest& request) {
    return api_convert::converted(service_->get_anisotropy(api_convert::network_query(request)),
                                  api_convert::anisotropy_message);
  }
  Result<crush::v1::Coordination> coordination_of(const crush::v1::GetNetworkRequest& request) {
    return api_convert::converted(service_->get_coordination(api_convert::network_query(request)),
                                  api_convert::coordination_message);
  }

  std::string path_;
  std::unique_ptr<storage::Store> store_;
  std::unique_ptr<JobService> service_;
};

// Heights 0.036, 0.032, 0.025 m recorded; the job stopped at h ~ 0.0171 m.
std::vector<PsdRow> three_heights(const std::string& job) {
  return {snapshot(job, 0, "height", 0.036, 0.03598, 1200, 400, 1),
          snapshot(job, 1, "height", 0.032, 0.03197, 5600, 900, 3),
          snapshot(job, 2, "height", 0.025, 0.02499, 9100, 1700, 9)};
}

TEST_F(DistributionTest, AHeightBelowEveryRecordedSnapshotIsNotFoundWithTheRecordedRange) {
  make_study({}, 1, three_heights("0"));
  Result<crush::v1::Distribution> below = at_height("studies/s", 0.01);
  ASSERT_FALSE(below.ok());
  EXPECT_EQ(below.error().code, ErrorCode::kNotFound);
  EXPECT_NE(below.error().message.find("0.025"), std::string::npos) << below.error().message;
  EXPECT_NE(below.error().message.find("0.036"), std::string::npos) << below.error().message;
  EXPECT_EQ(at_height("studies/s/jobs/0", 0.01).error().code, ErrorCode::kNotFound);
}

TEST_F(DistributionTest, TheSnapshotAtOrJustBelowAHeightAnswersAndIsNamed) {
  make_study({}, 1, three_heights("0"));
  for (const auto& [asked, expected] : std::vector<std::pair<double, double>>{
           {0.025, 0.025}, {0.03, 0.025}, {0.032, 0.032}, {0.0355, 0.032}, {0.05, 0.036}}) {
    Result<crush::v1::Distribution> d = at_height("studies/s", asked);
    ASSERT_TRUE(d.ok()) << d.error().message;
    ASSERT_EQ(d->snapshots_size(), 1) << asked;
    const crush::v1::SnapshotUsed& used = d->snapshots(0);
    EXPECT_EQ(used.target(), expected) << asked;
    EXPECT_LE(used.target(), asked);
    EXPECT_EQ(used.job(), "studies/s/jobs/0");
    EXPECT_EQ(used.trigger(), "height");
    // The actual state it was taken at, as stored.
    for (const PsdRow& row : three_heights("0")) {
      if (row.target == expected) {
        EXPECT_EQ(used.plate_height(), row.plate_height);
        EXPECT_EQ(used.plate_force(), row.plate_force);
        EXPECT_EQ(used.step(), row.step);
        EXPECT_EQ(used.fragments(), static_cast<int>(row.diameters.size()));
        EXPECT_EQ(d->fragments(), static_cast<int>(row.diameters.size()));
      }
    }
  }
}

TEST_F(DistributionTest, ALoadAboveEveryRecordedSnapshotIsNotFoundAndTheNextOneUpAnswers) {
  make_study({}, 1,
             {snapshot("0", 0, "load", 20000, 0.04, 20100, 500, 20),
              snapshot("0", 1, "load", 40000, 0.038, 40050, 800, 30)});
  Result<crush::v1::Distribution> above = at_load("studies/s", 50000);
  ASSERT_FALSE(above.ok());
  EXPECT_EQ(above.error().code, ErrorCode::kNotFound);
  EXPECT_NE(above.error().message.find("20000"), std::string::npos) << above.error().message;
  EXPECT_NE(above.error().message.find("40000"), std::string::npos) << above.error().message;
  Result<crush::v1::Distribution> between = at_load("studies/s", 30000);
  ASSERT_TRUE(between.ok()) << between.error().message;
  EXPECT_EQ(between->snapshots(0).target(), 40000);
  EXPECT_GE(between->snapshots(0).plate_force(), 30000);
  // A height query of a study that recorded only loads names what to ask for.
  EXPECT_EQ(at_height("studies/s", 0.03).error().code, ErrorCode::kNotFound);
}

TEST_F(DistributionTest, SnapshotsTakenInOneStepAreMarkedAsOneState) {
  // The force jumped from 14.6 to 85.4 kN in one step: three targets, one state.
  make_study({}, 1,
             {snapshot("0", 0, "load", 10000, 0.041, 10400, 300, 5),
              snapshot("0", 1, "load", 20000, 0.039, 85400, 777, 9),
              snapshot("0", 2, "load", 30000, 0.039, 85400, 777, 9),
              snapshot("0", 3, "load", 40000, 0.039, 85400, 777, 9)},
             "load");
  Result<crush::v1::Distribution> d = at_load("studies/s", 30000);
  ASSERT_TRUE(d.ok()) << d.error().message;
  const crush::v1::SnapshotUsed& used = d->snapshots(0);
  EXPECT_EQ(used.step(), 777);
  EXPECT_EQ(used.plate_force(), 85400);
  std::vector<double> same(used.same_step_targets().begin(), used.same_step_targets().end());
  std::sort(same.begin(), same.end());
  EXPECT_EQ(same, (std::vector<double>{20000, 40000}));
  const bool warned = std::any_of(d->warnings().begin(), d->warnings().end(),
                                  [](const std::string& w) { return w.find("777") != w.npos; });
  EXPECT_TRUE(warned);
  // The snapshot of its own step stands alone.
  Result<crush::v1::Distribution> alone = at_load("studies/s", 10000);
  ASSERT_TRUE(alone.ok());
  EXPECT_EQ(alone->snapshots(0).same_step_targets_size(), 0);
}

TEST_F(DistributionTest, RealizationsOfDifferentSweepValuesAreNeverPooled) {
  std::vector<PsdRow> rows;
  for (int job = 0; job < 4; ++job)  // jobs 0, 1: 30000 N/s; 2, 3: 60000 N/s
    rows.push_back(snapshot(std::to_string(job), 0, "load", 20000, 0.04, 20000, 100, 5 + job));
  make_study({30000, 60000}, 2, rows);
  Result<crush::v1::Distribution> pooled = at_load("studies/s", 20000);
  ASSERT_FALSE(pooled.ok());
  EXPECT_EQ(pooled.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(pooled.error().message.find("sweep_value"), std::string::npos);
  EXPECT_NE(pooled.error().message.find("30000, 60000"), std::string::npos)
      << pooled.error().message;

  for (const auto& [value, jobs] : std::vector<std::pair<double, std::vector<std::string>>>{
           {30000, {"0", "1"}}, {60000, {"2", "3"}}}) {
    Result<crush::v1::Distribution> d = at_load("studies/s", 20000, value);
    ASSERT_TRUE(d.ok()) << d.error().message;
    EXPECT_EQ(d->realizations(), 2);
    EXPECT_EQ(d->sweep_field(), "loading.forceRate");
    EXPECT_EQ(d->sweep_value(), value);
    ASSERT_EQ(d->snapshots_size(), 2);
    for (int i = 0; i < 2; ++i)
      EXPECT_EQ(d->snapshots(i).job(), "studies/s/jobs/" + jobs[static_cast<std::size_t>(i)]);
    // Fragments: 5 + job each.
    EXPECT_EQ(d->fragments(), 10 + std::stoi(jobs[0]) + std::stoi(jobs[1]));
  }
  Result<crush::v1::Distribution> unknown = at_load("studies/s", 20000, 45000);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(unknown.error().message.find("must be one of 30000, 60000"), std::string::npos)
      << unknown.error().message;
  // A job has one value: no sweep_value needed, and a different one is refused.
  EXPECT_EQ(at_load("studies/s/jobs/2", 20000)->sweep_value(), 60000);
  EXPECT_EQ(at_load("studies/s/jobs/2", 20000, 30000).error().code, ErrorCode::kInvalidArgument);
}

TEST_F(DistributionTest, FitsReportTheirFragmentCountsAndFewAreNotMeaningful) {
  make_study({}, 2,
             {snapshot("0", 0, "height", 0.03, 0.0299, 5000, 100, 3),
              snapshot("1", 0, "height", 0.03, 0.0299, 5000, 100, 400)});
  Result<crush::v1::Distribution> few = at_height("studies/s/jobs/0", 0.03);
  ASSERT_TRUE(few.ok()) << few.error().message;
  EXPECT_EQ(few->fragments(), 3);
  EXPECT_LE(few->power_law_fragments(), 3);
  EXPECT_FALSE(few->power_law_meaningful());
  EXPECT_FALSE(few->log_normal_meaningful());
  EXPECT_GE(few->warnings_size(), 2);

  Result<crush::v1::Distribution> many = at_height("studies/s/jobs/1", 0.03);
  ASSERT_TRUE(many.ok()) << many.error().message;
  EXPECT_EQ(many->log_normal_fragments(), 400);
  EXPECT_TRUE(many->log_normal_meaningful());
  EXPECT_GE(many->power_law_fragments(), 50);
  EXPECT_TRUE(many->power_law_meaningful());
  EXPECT_EQ(many->power_law_x_min(), 0.2);  // the recipe's tail, for clients that draw the law
  EXPECT_EQ(many->warnings_size(), 0);
}

TEST_F(DistributionTest, ARealizationWithoutTheSnapshotIsLeftOutAndNamed) {
  std::vector<PsdRow> rows = three_heights("0");
  rows.push_back(snapshot("1", 0, "height", 0.036, 0.0359, 1300, 410, 1));  // stopped early
  make_study({}, 2, rows, "plate_at_bottom");
  Result<crush::v1::Distribution> d = at_height("studies/s", 0.025);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_EQ(d->realizations(), 1);
  ASSERT_EQ(d->snapshots_size(), 1);
  EXPECT_EQ(d->snapshots(0).job(), "studies/s/jobs/0");
  const bool named = std::any_of(d->warnings().begin(), d->warnings().end(), [](const auto& w) {
    return w.find(
               "studies/s/jobs/1 has no PSD snapshot at height 0.025 m (it stopped on "
               "'plate_at_bottom' before the target)") != std::string::npos;
  });
  EXPECT_TRUE(named) << (d->warnings_size() > 0 ? d->warnings(0) : "no warning");
}

// Grains 0-1-2 in a column (normals along z), grain 3 alone; the force scales the pairs.
storage::NetworkRow network(const std::string& job, int index, double target, double force,
                            std::int64_t step) {
  storage::NetworkRow row;
  row.job_id = job;
  row.index = index;
  row.target_load = target;
  row.plate_height = 0.04;
  row.plate_force = force;
  row.step = step;
  row.pairs = {0, 1, 0, 0, 1, force / 10, 1, 2, 0, 0, 1, force / 5};
  row.diameters = {0.05, 0.04, 0.03, 0.02};
  row.generations = {0, 1, 4, 5};
  return row;
}

TEST_F(DistributionTest, NetworkAnswersUseTheSnapshotAtOrAboveTheLoadOfEveryRealization) {
  make_study({}, 2, {}, "load",
             {network("0", 0, 15000, 15100, 300), network("0", 1, 25000, 25600, 500),
              network("1", 0, 15000, 15050, 310), network("1", 1, 25000, 25020, 520)});
  crush::v1::GetNetworkRequest request;
  request.set_name("studies/s");
  request.set_plate_load(20000);
  Result<crush::v1::Anisotropy> anisotropy = anisotropy_of(request);
  ASSERT_TRUE(anisotropy.ok()) << anisotropy.error().message;
  EXPECT_EQ(anisotropy->realizations(), 2);
  ASSERT_EQ(anisotropy->snapshots_size(), 2);
  EXPECT_EQ(anisotropy->snapshots(0).target(), 25000);
  EXPECT_EQ(anisotropy->snapshots(0).step(), 500);
  EXPECT_EQ(anisotropy->snapshots(1).plate_force(), 25020);
  EXPECT_EQ(anisotropy->contacts(), 4);  // two pairs per realization
  ASSERT_EQ(anisotropy->phi_centre_size(), 18);
  // Normals along z: all the force is in the first and last zenith bins.
  EXPECT_DOUBLE_EQ(anisotropy->fn_star_all(0), 1.0);
  EXPECT_DOUBLE_EQ(anisotropy->fn_star_all(17), 1.0);
  EXPECT_DOUBLE_EQ(anisotropy->fn_star_all(9), 0.0);

  Result<crush::v1::Coordination> coordination = coordination_of(request);
  ASSERT_TRUE(coordination.ok()) << coordination.error().message;
  int grains = 0;
  double z_sum = 0.0;
  for (int b = 0; b < coordination->x_centre_size(); ++b) {
    grains += coordination->grains(b);
    z_sum += coordination->grains(b) * coordination->mean_coordination(b);
  }
  EXPECT_EQ(grains, 8);              // four grains in each realization, pooled
  EXPECT_DOUBLE_EQ(z_sum, 2 * 4.0);  // z = 1, 2, 1, 0 in each

  request.set_plate_load(30000);
  Result<crush::v1::Anisotropy> above = anisotropy_of(request);
  ASSERT_FALSE(above.ok());
  EXPECT_EQ(above.error().code, ErrorCode::kNotFound);
  EXPECT_NE(above.error().message.find("15000, 25000"), std::string::npos) << above.error().message;
  request.set_plate_load(20000);
  request.set_bins(1);
  EXPECT_EQ(coordination_of(request).error().code, ErrorCode::kInvalidArgument);
}

// Snapshots at the height targets 0.03, 0.025, 0.02, 0.015 m of `jobs` jobs whose sizes are those
// of `snapshot` scaled by h^gamma: d h^-gamma has one distribution at every height. Each job's
// plate is a little below the target, by an amount of its own.
std::vector<PsdRow> shrinking(int jobs, double gamma, int heights = 4) {
  std::vector<PsdRow> rows;
  for (int j = 0; j < jobs; ++j) {
    for (int k = 0; k < heights; ++k) {
      const double target = 0.03 - 0.005 * k;
      const double h = target * (1.0 - 0.003 * (j + 1));
      PsdRow row = snapshot(std::to_string(j), k, "height", target, h, 1000.0 * (k + 1),
                            100 * (k + 1), 200);
      const double scale = std::pow(h / 0.03, gamma);
      for (std::size_t i = 0; i < row.diameters.size(); ++i) {
        row.diameters[i] *= scale;
        row.volumes[i] *= scale * scale * scale;
      }
      rows.push_back(row);
    }
  }
  return rows;
}

TEST_F(DistributionTest, CollapseFindsTheExponentTheSizesShrinkByPooledAndPerRealization) {
  make_study({}, 3, shrinking(3, 0.7));
  Result<crush::v1::Collapse> c = collapse("studies/s");
  ASSERT_TRUE(c.ok()) << c.error().message;
  EXPECT_EQ(c->name(), "studies/s");
  EXPECT_EQ(c->realizations(), 3);
  EXPECT_NEAR(c->gamma(), 0.7, 0.02);
  EXPECT_EQ(c->realizations_fitted(), 3);
  EXPECT_NEAR(c->gamma_mean(), 0.7, 0.02);
  EXPECT_LT(c->gamma_sd(), 0.02);
  // Every recorded target, highest first, with its snapshots' mean height.
  ASSERT_EQ(c->targets_size(), 4);
  ASSERT_EQ(c->mean_plate_heights_size(), 4);
  for (int k = 0; k < 4; ++k) {
    EXPECT_DOUBLE_EQ(c->targets(k), 0.03 - 0.005 * k);
    EXPECT_NEAR(c->mean_plate_heights(k), c->targets(k) * (1.0 - 0.006), 1e-12);
  }
  EXPECT_EQ(c->snapshots_size(), 12);
  ASSERT_EQ(c->per_realization_size(), 3);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(c->per_realization(j).job(), "studies/s/jobs/" + std::to_string(j));
    EXPECT_EQ(c->per_realization(j).heights(), 4);
    ASSERT_TRUE(c->per_realization(j).has_gamma());
    EXPECT_NEAR(c->per_realization(j).gamma(), 0.7, 0.02);
  }
  // One job alone.
  Result<crush::v1::Collapse> one = collapse("studies/s/jobs/1");
  ASSERT_TRUE(one.ok()) << one.error().message;
  EXPECT_EQ(one->realizations(), 1);
  EXPECT_NEAR(one->gamma(), 0.7, 0.02);
}

TEST_F(DistributionTest, CollapseHeightsChooseTheirSnapshotsOnceAndBadOnesAreNamed) {
  make_study({}, 2, shrinking(2, 0.7));
  // 0.026 and 0.025 both choose the target 0.025: it is used once, with a warning.
  Result<crush::v1::Collapse> c = collapse("studies/s", {0.03, 0.026, 0.025, 0.016});
  ASSERT_TRUE(c.ok()) << c.error().message;
  ASSERT_EQ(c->targets_size(), 3);
  EXPECT_DOUBLE_EQ(c->targets(1), 0.025);
  EXPECT_DOUBLE_EQ(c->targets(2), 0.015);
  ASSERT_EQ(c->warnings_size(), 1);
  EXPECT_NE(c->warnings(0).find("plate_heights[2]"), std::string::npos) << c->warnings(0);

  Result<crush::v1::Collapse> bad = collapse("studies/s", {0.03, NAN});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(bad.error().message.find("plate_heights[1]"), std::string::npos);
  Result<crush::v1::Collapse> same = collapse("studies/s", {0.026, 0.025});
  ASSERT_FALSE(same.ok());
  EXPECT_EQ(same.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(same.error().message.find("at least 2 distinct"), std::string::npos);
  Result<crush::v1::Collapse> below = collapse("studies/s", {0.03, 0.01});
  ASSERT_FALSE(below.ok());
  EXPECT_EQ(below.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(collapse("studies/s", std::vector<double>(1001, 0.03)).error().code,
            ErrorCode::kInvalidArgument);
}

TEST_F(DistributionTest, CollapseOfARealizationWithOneHeightHasNoGammaOfItsOwn) {
  std::vector<PsdRow> rows = shrinking(2, 0.7);
  std::vector<PsdRow> short_run = shrinking(3, 0.7, 1);  // job 2: the first height only
  rows.push_back(short_run.back());
  make_study({}, 3, rows, "load");
  Result<crush::v1::Collapse> c = collapse("studies/s");
  ASSERT_TRUE(c.ok()) << c.error().message;
  ASSERT_EQ(c->per_realization_size(), 3);
  EXPECT_FALSE(c->per_realization(2).has_gamma());
  EXPECT_EQ(c->per_realization(2).heights(), 1);
  EXPECT_EQ(c->realizations_fitted(), 2);
  bool named = false;
  for (const std::string& w : c->warnings())
    named = named || w.find("studies/s/jobs/2 has snapshots at 1 of the heights") == 0;
  EXPECT_TRUE(named);
  // A single recorded height cannot collapse.
  EXPECT_EQ(collapse("studies/s/jobs/2").error().code, ErrorCode::kInvalidArgument);
}

TEST_F(DistributionTest, CollapseNeverPoolsSweepValues) {
  std::vector<PsdRow> rows = shrinking(4, 0.7);
  make_study({30000, 60000}, 2, rows);
  Result<crush::v1::Collapse> pooled = collapse("studies/s");
  ASSERT_FALSE(pooled.ok());
  EXPECT_NE(pooled.error().message.find("sweep_value"), std::string::npos);
  Result<crush::v1::Collapse> c = collapse("studies/s", {}, 60000);
  ASSERT_TRUE(c.ok()) << c.error().message;
  ASSERT_EQ(c->per_realization_size(), 2);
  EXPECT_EQ(c->per_realization(0).job(), "studies/s/jobs/2");
  EXPECT_EQ(c->sweep_value(), 60000);
}

}  // namespace
// Issue 11: GetSeries and GetFragments pages were bounded by count (10 000) only, not by bytes;
// no reply may exceed 4 MiB. With a small budget, each page stays within it and the pages
// together give every row once, in order.
TEST(ReplyPages, SeriesAndFragmentPagesStayWithinTheByteBudgetAndLoseNothing) {
  std::mt19937_64 random{std::random_device{}()};
  const std::string path =
      (fs::temp_directory_path() / ("crush-pages-" + std::to_string(random()) + ".sqlite"))
          .string();
  {
    auto store = storage::Store::open(path);
    ASSERT_TRUE(store.ok()) << store.error().message;
    storage::StudyRow study;
    study.id = "s";
    study.scene_json = "{}";
    JobRow job;
    job.id = "0";
    job.state = JobState::kSucceeded;
    ASSERT_TRUE((*store)->create_study(study, {job}).ok());
    std::vector<storage::SeriesRow> series;
    std::vector<storage::FragmentRow> fragments;
    for (int i = 0; i < 500; ++i) {
      storage::SeriesRow row;
      row.study_id = "s";
      row.job_id = "0";
      row.step = 100 * (i + 1);
      row.time = 0.005 * (i + 1);
      row.plate_force = 12.5 * i;
      row.phase = 2;
      row.inertial_number = 1e-4;
      series.push_back(row);
      storage::FragmentRow fragment;
      fragment.id = static_cast<std::uint64_t>(i + 1);  // body ids start at 1
      fragment.generation = i % 7;
      fragment.volume = 1e-6;
      fragment.diameter = 0.01;
      fragment.death = "alive";
      fragments.push_back(fragment);
    }
    ASSERT_TRUE((*store)->append_series(series).ok());
    ASSERT_TRUE((*store)->save_fragments("s", "0", fragments).ok());
    ServiceOptions options;
    options.limits.max_reply_bytes = 2000;  // a few dozen rows a page
    auto service = JobService::start(**store, options);
    ASSERT_TRUE(service.ok()) << service.error().message;

    std::vector<std::int64_t> steps;
    crush::v1::GetSeriesRequest series_request;
    series_request.set_job("studies/s/jobs/0");
    series_request.set_page_size(10000);
    int series_pages = 0;
    do {
      Result<crush::v1::GetSeriesResponse> page =
          api_convert::converted((*service)->get_series(api_convert::series_query(series_request)),
                                 api_convert::series_page_message);
      ASSERT_TRUE(page.ok()) << page.error().message;
      EXPECT_LE(page->ByteSizeLong(), options.limits.max_reply_bytes);
      ASSERT_GT(page->samples_size(), 0);
      for (const auto& sample : page->samples())
        steps.push_back(sample.step());
      series_request.set_page_token(page->next_page_token());
      ++series_pages;
    } while (!series_request.page_token().empty() && series_pages < 1000);
    EXPECT_GT(series_pages, 5) << "the byte budget, not the count, ended the pages";
    ASSERT_EQ(steps.size(), 500u);
    for (std::size_t i = 0; i < steps.size(); ++i)
      EXPECT_EQ(steps[i], static_cast<std::int64_t>(100 * (i + 1)));

    std::vector<std::uint64_t> ids;
    crush::v1::GetFragmentsRequest fragments_request;
    fragments_request.set_job("studies/s/jobs/0");
    fragments_request.set_page_size(10000);
    int fragment_pages = 0;
    do {
      Result<crush::v1::GetFragmentsResponse> page = api_convert::converted(
          (*service)->get_fragments(api_convert::fragment_query(fragments_request)),
          api_convert::fragment_page_message);
      ASSERT_TRUE(page.ok()) << page.error().message;
      EXPECT_LE(page->ByteSizeLong(), options.limits.max_reply_bytes);
      ASSERT_GT(page->fragments_size(), 0);
      for (const auto& fragment : page->fragments())
        ids.push_back(fragment.id());
      fragments_request.set_page_token(page->next_page_token());
      ++fragment_pages;
    } while (!fragments_request.page_token().empty() && fragment_pages < 1000);
    EXPECT_GT(fragment_pages, 5);
    ASSERT_EQ(ids.size(), 500u);
    for (std::size_t i = 0; i < ids.size(); ++i)
      EXPECT_EQ(ids[i], i + 1);
  }
  for (const char* suffix : {"", "-wal", "-shm"})
    fs::remove(path + suffix);
}

}  // namespace crush::jobs

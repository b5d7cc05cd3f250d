// crushd end to end: a real server on an ephemeral loopback port over a real SQLite file,
// driven through the generated stubs.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <random>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sstream>
#include <thread>
#include <unistd.h>

#include <google/protobuf/util/json_util.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "access/access.h"
#include "client/cli.h"
#include "crush/scene_io/scene_file.h"
#include "crush/scene/simulation.h"
#include "crush/v1/crush_service.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "jobs/job_service.h"
#include "rpc/grpc_service.h"
#include "run_outputs.h"
#include "service_test_support.h"
#include "storage/sqlite_db.h"
#include "storage/store.h"

namespace crush {
namespace {

using namespace std::chrono_literals;
using crush::v1::CrushService;

using test_scenes::kFastScene;
using test_scenes::kSlowScene;

crush::v1::Scene scene_from(const char* json) {
  crush::v1::Scene scene;
  EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(json, &scene).ok());
  return scene;
}

std::string temp_path(const std::string& stem) {
  static std::mt19937_64 random{std::random_device{}()};
  return (std::filesystem::temp_directory_path() /
          (stem + "-" + std::to_string(random()) + ".sqlite"))
      .string();
}

class ServiceFixture : public ::testing::Test {
 protected:
  void SetUp() override { start_server(); }
  void TearDown() override {
    stop_server();
    for (const char* suffix : {"", "-wal", "-shm"})
      std::filesystem::remove(database_ + suffix);
  }

  struct Tls {
    std::string certificate_file, key_file, certificate_pem;
  };
  void start_server(std::optional<std::string> token = std::nullopt,
                    std::optional<Tls> tls = std::nullopt) {
    auto store = storage::Store::open(database_);
    ASSERT_TRUE(store.ok()) << store.error().message;
    store_ = std::move(store).value();
    jobs::ServiceOptions options;
    options.workers = 2;
    options.limits.max_realizations = 20;
    options.limits.max_queued_jobs = 40;
    options.job_wall_limit = job_wall_limit_;
    options.logger = logger_;
    auto service = jobs::JobService::start(*store_, options);
    ASSERT_TRUE(service.ok()) << service.error().message;
    service_ = std::move(service).value();
    rpc::ServerOptions server_options;
    server_options.bearer_token = token;
    if (tls) {
      server_options.tls_certificate_file = tls->certificate_file;
      server_options.tls_key_file = tls->key_file;
    }
    auto server = rpc::Server::start(*service_, server_options);
    ASSERT_TRUE(server.ok()) << server.error().message;
    server_ = std::move(server).value();
    if (tls) {
      grpc::SslCredentialsOptions ssl;
      ssl.pem_root_certs = tls->certificate_pem;
      channel_ = grpc::CreateChannel("localhost:" + std::to_string(server_->port()),
                                     grpc::SslCredentials(ssl));
    } else {
      channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()),
                                     grpc::InsecureChannelCredentials());
    }
    stub_ = CrushService::NewStub(channel_);
  }

  void stop_server() {
    if (service_)
      service_->drain();
    server_.reset();
    service_.reset();
    if (store_)
      store_->close();
    store_.reset();
  }

  crush::v1::Study submit(const char* scene_json, int realizations) {
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(scene_json);
    request.set_realizations(realizations);
    crush::v1::Study study;
    grpc::ClientContext context;
    const grpc::Status status = stub_->CreateStudy(&context, request, &study);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return study;
  }

  // The job `name` (studies/S/jobs/J); a failed call fails the test.
  crush::v1::Job get_job(const std::string& name) {
    crush::v1::GetJobRequest request;
    request.set_name(name);
    crush::v1::Job job;
    grpc::ClientContext context;
    const grpc::Status status = stub_->GetJob(&context, request, &job);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return job;
  }

  // Reads a watch to its end; returns its events and the final status.
  std::pair<std::vector<crush::v1::Event>, grpc::Status> watch(const std::string& study,
                                                               std::int64_t after = 0) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + 120s);
    crush::v1::WatchStudyRequest request;
    request.set_name(study);
    request.set_after_sequence(after);
    auto reader = stub_->WatchStudy(&context, request);
    std::vector<crush::v1::Event> events;
    crush::v1::Event event;
    while (reader->Read(&event))
      events.push_back(event);
    return {events, reader->Finish()};
  }

  // Every sample of a job's series, all pages.
  std::vector<crush::v1::SeriesSample> series_of(const std::string& job) {
    std::vector<crush::v1::SeriesSample> samples;
    crush::v1::GetSeriesRequest request;
    request.set_job(job);
    do {
      crush::v1::GetSeriesResponse response;
      grpc::ClientContext context;
      const grpc::Status status = stub_->GetSeries(&context, request, &response);
      EXPECT_TRUE(status.ok()) << status.error_message();
      if (!status.ok())
        break;
      samples.insert(samples.end(), response.samples().begin(), response.samples().end());
      request.set_page_token(response.next_page_token());
    } while (!request.page_token().empty());
    return samples;
  }

  // A run the service ended from outside: its series ends with a sample of the step it
  // stopped at, carrying `stop_reason`, and no other sample has one.
  void expect_series_ends_where_the_job_stopped(const std::string& job_name,
                                                const std::string& stop_reason) {
    const crush::v1::Job job = get_job(job_name);
    const std::vector<crush::v1::SeriesSample> samples = series_of(job_name);
    ASSERT_FALSE(samples.empty());
    EXPECT_EQ(samples.back().stop_reason(), stop_reason);
    EXPECT_EQ(samples.back().step(), job.step());
    for (std::size_t i = 0; i + 1 < samples.size(); ++i)
      EXPECT_EQ(samples[i].stop_reason(), "") << "sample " << i;
  }

  crush::v1::Study get(const std::string& name) {
    crush::v1::GetStudyRequest request;
    request.set_name(name);
    crush::v1::Study study;
    grpc::ClientContext context;
    EXPECT_TRUE(stub_->GetStudy(&context, request, &study).ok());
    return study;
  }

  double job_wall_limit_ = 86400.0;         // s
  std::shared_ptr<spdlog::logger> logger_;  // null: spdlog's default
  std::string database_ = temp_path("crushd-test");
  std::unique_ptr<storage::Store> store_;
  std::unique_ptr<jobs::JobService> service_;
  std::unique_ptr<rpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<CrushService::Stub> stub_;
};

TEST_F(ServiceFixture, SubmitWatchToSucceededAndQueryTheDistribution) {
  const crush::v1::Study study = submit(kFastScene, 3);
  ASSERT_EQ(study.job_count(), 3);
  auto [events, status] = watch(study.name());
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(get(study.name()).state(), crush::v1::SUCCEEDED);
  int samples = 0, succeeded = 0, psds = 0;
  for (const auto& e : events) {
    samples += e.has_sample();
    psds += e.has_psd();
    succeeded += e.payload_case() == crush::v1::Event::kState && e.state() == crush::v1::SUCCEEDED;
  }
  EXPECT_GT(samples, 10);
  EXPECT_EQ(succeeded, 3);
  EXPECT_EQ(psds, 9);
  crush::v1::GetDistributionRequest request;
  request.set_name(study.name());
  request.set_plate_height(0.029);
  crush::v1::Distribution distribution;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->GetDistribution(&context, request, &distribution).ok());
  EXPECT_EQ(distribution.realizations(), 3);
  ASSERT_GT(distribution.cumulative_volume_fraction_size(), 10);
  EXPECT_DOUBLE_EQ(
      distribution.cumulative_volume_fraction(distribution.cumulative_volume_fraction_size() - 1),
      1.0);
  for (int i = 1; i < distribution.cumulative_volume_fraction_size(); ++i) {
    EXPECT_GE(distribution.cumulative_volume_fraction(i),
              distribution.cumulative_volume_fraction(i - 1));
  }
}

TEST_F(ServiceFixture, AHeightBelowTheRecordedSnapshotsIsNotFoundWithTheRecordedRange) {
  const crush::v1::Study study = submit(kFastScene, 1);
  ASSERT_TRUE(watch(study.name()).second.ok());
  crush::v1::GetDistributionRequest request;
  request.set_name(study.name());
  request.set_plate_height(0.01);  // the job stopped above it (strain 0.35)
  crush::v1::Distribution distribution;
  grpc::ClientContext context;
  const grpc::Status status = stub_->GetDistribution(&context, request, &distribution);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND) << status.error_message();
  EXPECT_NE(status.error_message().find("0.029"), std::string::npos) << status.error_message();
  EXPECT_NE(status.error_message().find("0.036"), std::string::npos) << status.error_message();
}

// One recipe: `crushd run` and GetDistribution of the same job measure a snapshot alike.
TEST_F(ServiceFixture, TheLocalRunAndTheServiceGiveTheSameFitsForTheSameSnapshot) {
  const crush::v1::Study study = submit(kFastScene, 1);
  ASSERT_TRUE(watch(study.name()).second.ok());
  crush::v1::GetDistributionRequest request;
  request.set_name(study.name() + "/jobs/0");
  request.set_plate_height(0.029);
  crush::v1::Distribution served;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->GetDistribution(&context, request, &served).ok());

  Result<scene::SceneSpec> spec = scene::parse_scene_json(kFastScene);
  ASSERT_TRUE(spec.ok()) << spec.error().message;
  spec->seed = study.seeds(0);
  auto sim = scene::Simulation::create(*spec);
  ASSERT_TRUE(sim.ok()) << sim.error().message;
  Result<scene::RunSummary> summary = (*sim)->run();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  const std::string dir = database_ + ".local";
  std::filesystem::create_directories(dir);
  std::ostringstream log;
  ASSERT_TRUE(server::write_run_outputs(**sim, *spec, dir, false, log, summary->stop_reason).ok());
  std::ifstream fits(dir + "/psd_fits.csv");
  std::string header, line;
  std::getline(fits, header);
  std::vector<std::string> row;
  while (std::getline(fits, line)) {
    std::vector<std::string> cells;
    std::stringstream cells_in(line);
    for (std::string cell; std::getline(cells_in, cell, ',');)
      cells.push_back(cell);
    if (cells.size() > 2 && std::stod(cells[2]) == 0.029)
      row = cells;
  }
  std::filesystem::remove_all(dir);
  // snapshot,trigger,target,step,h_m,force_N,fragments,log_normal_mu,log_normal_sigma,cdf_rms,
  // log_normal_fragments,log_normal_meaningful,power_law_alpha,power_law_alpha_se,
  // power_law_fragments,power_law_meaningful
  ASSERT_EQ(row.size(), 16u) << header;
  ASSERT_EQ(served.snapshots_size(), 1);
  EXPECT_EQ(std::stoll(row[3]), served.snapshots(0).step());
  EXPECT_EQ(std::stoi(row[6]), served.fragments());
  const auto same = [](const std::string& local, double remote) {
    EXPECT_NEAR(std::stod(local), remote, 1e-8 * std::max(1.0, std::abs(remote)));
  };
  if (row[7].empty()) {  // no log-normal fit (too few distinct sizes) on either side
    EXPECT_EQ(served.log_normal_mu(), 0.0);
    EXPECT_EQ(served.log_normal_sigma(), 0.0);
  } else {
    same(row[7], served.log_normal_mu());
    same(row[8], served.log_normal_sigma());
  }
  EXPECT_EQ(std::stoi(row[10]), served.log_normal_fragments());
  EXPECT_EQ(row[11] == "1", served.log_normal_meaningful());
  if (row[12].empty()) {
    EXPECT_EQ(served.power_law_alpha(), 0.0);
  } else {
    same(row[12], served.power_law_alpha());
    same(row[13], served.power_law_alpha_error());
  }
  EXPECT_EQ(std::stoi(row[14]), served.power_law_fragments());
  EXPECT_EQ(row[15] == "1", served.power_law_meaningful());
}

// The network snapshots a job records are stored and served (they used to be dropped).
TEST_F(ServiceFixture, ANetworkSnapshotOfAJobIsStoredAndServed) {
  std::string scene = kFastScene;
  const std::string outputs = R"("outputs": {)";
  scene.replace(scene.find(outputs), outputs.size(), outputs + R"("networkLoads": [50, 100], )");
  const crush::v1::Study study = submit(scene.c_str(), 1);
  ASSERT_TRUE(watch(study.name()).second.ok());
  crush::v1::GetNetworkRequest request;
  request.set_name(study.name());
  request.set_plate_load(60);
  crush::v1::Anisotropy anisotropy;
  {
    grpc::ClientContext context;
    const grpc::Status status = stub_->GetAnisotropy(&context, request, &anisotropy);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  EXPECT_EQ(anisotropy.realizations(), 1);
  ASSERT_EQ(anisotropy.snapshots_size(), 1);
  EXPECT_EQ(anisotropy.snapshots(0).target(), 100);
  EXPECT_GE(anisotropy.snapshots(0).plate_force(), 100);
  EXPECT_GT(anisotropy.snapshots(0).step(), 0);
  EXPECT_EQ(anisotropy.phi_centre_size(), 18);
  crush::v1::Coordination coordination;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->GetCoordination(&context, request, &coordination).ok());
  }
  int grains = 0;
  for (int b = 0; b < coordination.grains_size(); ++b)
    grains += coordination.grains(b);
  EXPECT_EQ(grains, anisotropy.snapshots(0).grains());
  request.set_plate_load(1e9);
  grpc::ClientContext context;
  EXPECT_EQ(stub_->GetAnisotropy(&context, request, &anisotropy).error_code(),
            grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServiceFixture, TheLogHasOneLinePerStudyAndJobTransitionWithTiming) {
  std::ostringstream log_text;
  logger_ = std::make_shared<spdlog::logger>(
      "test", std::make_shared<spdlog::sinks::ostream_sink_mt>(log_text, true));
  logger_->set_pattern("%l %v");
  stop_server();
  start_server();
  const crush::v1::Study study = submit(kFastScene, 2);
  ASSERT_TRUE(watch(study.name()).second.ok());
  std::vector<std::string> lines;
  std::istringstream in(log_text.str());
  for (std::string line; std::getline(in, line);)
    lines.push_back(line);
  const auto count = [&](const std::string& text) {
    return std::count_if(lines.begin(), lines.end(),
                         [&](const std::string& l) { return l.find(text) != std::string::npos; });
  };
  EXPECT_EQ(count("study " + study.name() + " created: 2 jobs"), 1) << log_text.str();
  for (const char* job : {"/jobs/0", "/jobs/1"}) {
    const std::string name = study.name() + job;
    EXPECT_EQ(count("info job " + name + " RUNNING after "), 1) << log_text.str();
    EXPECT_EQ(count("info job " + name + " SUCCEEDED after "), 1) << log_text.str();
    const auto done = std::find_if(lines.begin(), lines.end(), [&](const std::string& l) {
      return l.find(name + " SUCCEEDED after ") != std::string::npos;
    });
    ASSERT_NE(done, lines.end());
    const double seconds = std::stod(done->substr(done->find("after ") + 6));
    EXPECT_GE(seconds, 0.0);
    EXPECT_LT(seconds, 60.0);
    EXPECT_NE(done->find("stop reason strain"), std::string::npos) << *done;
  }
  EXPECT_EQ(static_cast<std::size_t>(count(study.name())), lines.size());  // nothing else
  // Above the level nothing is said.
  log_text.str("");
  logger_->set_level(spdlog::level::warn);
  ASSERT_TRUE(watch(submit(kFastScene, 1).name()).second.ok());
  EXPECT_EQ(log_text.str(), "");
}

TEST_F(ServiceFixture, ReconnectingFromSequenceKYieldsExactlyTheEventsAfterK) {
  const crush::v1::Study study = submit(kFastScene, 2);
  auto [all, status] = watch(study.name());
  ASSERT_TRUE(status.ok());
  ASSERT_GT(all.size(), 20u);
  for (std::size_t i = 0; i < all.size(); ++i) {
    ASSERT_EQ(all[i].sequence(), static_cast<std::int64_t>(i + 1)) << "gap or repeat";
  }
  for (const std::size_t k : {std::size_t{1}, all.size() / 2, all.size() - 1}) {
    auto [rest, rest_status] = watch(study.name(), static_cast<std::int64_t>(k));
    ASSERT_TRUE(rest_status.ok());
    ASSERT_EQ(rest.size(), all.size() - k);
    for (std::size_t i = 0; i < rest.size(); ++i) {
      EXPECT_EQ(rest[i].SerializeAsString(), all[k + i].SerializeAsString());
    }
  }
}

TEST_F(ServiceFixture, CancelMidRunEndsWithinASecondAndNothingFollows) {
  const crush::v1::Study study = submit(kSlowScene, 1);
  // Wait until it runs.
  for (int i = 0; i < 200 && get(study.name()).state() != crush::v1::RUNNING; ++i) {
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_EQ(get(study.name()).state(), crush::v1::RUNNING);
  std::this_thread::sleep_for(300ms);
  crush::v1::CancelStudyRequest cancel;
  cancel.set_name(study.name());
  crush::v1::Study response;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->CancelStudy(&context, cancel, &response).ok());
  const auto start = std::chrono::steady_clock::now();
  while (get(study.name()).state() != crush::v1::CANCELLED &&
         std::chrono::steady_clock::now() - start < 5s) {
    std::this_thread::sleep_for(10ms);
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, 1s);
  EXPECT_EQ(get(study.name()).state(), crush::v1::CANCELLED);
  auto [events, status] = watch(study.name());
  ASSERT_TRUE(status.ok());
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().state(), crush::v1::CANCELLED);  // nothing after it
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(watch(study.name(), events.back().sequence()).first.size(), 0u);
  expect_series_ends_where_the_job_stopped(study.name() + "/jobs/0", "cancelled");
  // Cancelling a finished study is a failed precondition.
  grpc::ClientContext again;
  EXPECT_EQ(stub_->CancelStudy(&again, cancel, &response).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
}

// Issue 11, observed 1: in range, yet its placement grid took the server down with bad_alloc.
TEST_F(ServiceFixture, AnOverBudgetSceneIsRefusedAtCreateStudyWithResourceExhausted) {
  crush::v1::CreateStudyRequest request;
  *request.mutable_scene() = scene_from(kFastScene);
  request.mutable_scene()->mutable_grains()->set_radius(1e-6);
  crush::v1::Study study;
  grpc::ClientContext context;
  const grpc::Status status = stub_->CreateStudy(&context, request, &study);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(status.error_message().find("scene.grains.radius"), std::string::npos)
      << status.error_message();
  // The server is still there.
  EXPECT_EQ(submit(kFastScene, 1).job_count(), 1);
}

// Issue 11, observed 7: accepted here, refused by `crushd run` at once.
TEST_F(ServiceFixture, ADegenerateExplicitGrainIsRefusedAtCreateStudy) {
  crush::v1::CreateStudyRequest request;
  *request.mutable_scene() = scene_from(kFastScene);
  auto* grain = request.mutable_scene()->mutable_grains()->add_explicit_grains();
  for (double x : {0.0, 0.0, 0.01, 0.01, 0.0, 0.01, 0.0, 0.01, 0.01, 0.01, 0.01, 0.01})
    grain->add_xyz(x);  // four coplanar points
  request.mutable_scene()->clear_fracture();
  request.mutable_scene()->mutable_outputs()->clear_psd_heights();
  crush::v1::Study study;
  grpc::ClientContext context;
  const grpc::Status status = stub_->CreateStudy(&context, request, &study);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("scene.grains.explicit_grains[0]"), std::string::npos)
      << status.error_message();
}

// Issue 11, observed 7: a 400 000-value sweep cost 110 s before the job limit refused it.
TEST_F(ServiceFixture, TheJobLimitIsCheckedBeforeTheSweepIsExpanded) {
  crush::v1::CreateStudyRequest request;
  *request.mutable_scene() = scene_from(kFastScene);
  request.mutable_sweep()->set_field("material.grainFriction");
  for (int v = 0; v < 40000; ++v)
    request.mutable_sweep()->add_values(0.3);
  crush::v1::Study study;
  grpc::ClientContext context;
  const auto start = std::chrono::steady_clock::now();
  const grpc::Status status = stub_->CreateStudy(&context, request, &study);
  EXPECT_LT(std::chrono::steady_clock::now() - start, 500ms);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("jobs per study: at most 10000"), std::string::npos)
      << status.error_message();
}

// Issue 11, observed 2: cancellation was checked only between steps, never while building.
TEST_F(ServiceFixture, CancelWhileTheGrainsAreBuiltEndsWithinASecond) {
  constexpr const char* kHugeBuild = R"({
    "grains": {"count": 100000, "radius": 0.025},
    "container": {"cylinderRadius": 0},
    "loading": {"displacementRate": 0.03, "stop": {"strain": 0.35}}
  })";
  const crush::v1::Study study = submit(kHugeBuild, 1);
  for (int i = 0; i < 200 && get(study.name()).state() != crush::v1::RUNNING; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_EQ(get(study.name()).state(), crush::v1::RUNNING);  // RUNNING while it builds
  std::this_thread::sleep_for(200ms);
  crush::v1::CancelStudyRequest cancel;
  cancel.set_name(study.name());
  crush::v1::Study response;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->CancelStudy(&context, cancel, &response).ok());
  const auto start = std::chrono::steady_clock::now();
  while (get(study.name()).state() != crush::v1::CANCELLED &&
         std::chrono::steady_clock::now() - start < 10s) {
    std::this_thread::sleep_for(10ms);
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, 1s);
  EXPECT_EQ(get(study.name()).state(), crush::v1::CANCELLED);
}

// Issue 11, deliver 1: the server has a wall-clock limit per job.
TEST_F(ServiceFixture, AJobPastTheWallClockLimitFailsWithItsOwnStopReason) {
  stop_server();
  job_wall_limit_ = 0.3;
  start_server();
  const crush::v1::Study study = submit(kSlowScene, 1);
  auto [events, status] = watch(study.name());
  ASSERT_TRUE(status.ok()) << status.error_message();
  const crush::v1::Job job = get_job(study.name() + "/jobs/0");
  EXPECT_EQ(job.state(), crush::v1::FAILED);
  EXPECT_EQ(job.stop_reason(), "wall_time_limit");
  EXPECT_NE(job.error().find("--job-wall-limit"), std::string::npos) << job.error();
  expect_series_ends_where_the_job_stopped(study.name() + "/jobs/0", "wall_time_limit");
}

// The Job reports the steps that ended at the sweep cap, as many as the same run counts alone
// (a cap of 5 sweeps makes the jammed grain's steps end there).
TEST_F(ServiceFixture, AJobReportsItsStepsAtTheSweepCapAsTheRunItselfCountsThem) {
  std::string scene = kFastScene;
  scene.insert(1, R"("solver": {"maxSweeps": 5},)");
  const crush::v1::Study study = submit(scene.c_str(), 1);
  auto [events, status] = watch(study.name());
  ASSERT_TRUE(status.ok()) << status.error_message();
  const crush::v1::Job job = get_job(study.name() + "/jobs/0");
  ASSERT_EQ(job.state(), crush::v1::SUCCEEDED) << job.error();

  Result<scene::SceneSpec> spec = scene::parse_scene_json(scene);
  ASSERT_TRUE(spec.ok()) << spec.error().message;
  spec->seed = job.seed();
  auto sim = scene::Simulation::create(*spec);
  ASSERT_TRUE(sim.ok()) << sim.error().message;
  ASSERT_TRUE((*sim)->run().ok());
  EXPECT_GT((*sim)->sweep_cap_steps(), 0);
  EXPECT_EQ(job.sweep_cap_steps(), (*sim)->sweep_cap_steps());
  EXPECT_EQ(job.step(), (*sim)->current().step);
}

// Issue 15: sweeps set their field through the CLI's set_scene_field (scene_field.h), not a
// JSON Struct round trip: an integer field takes whole numbers and refuses others by name.
TEST_F(ServiceFixture, ASweepOverAnIntegerFieldTakesWholeNumbersAndNamesTheFieldOtherwise) {
  const auto create = [&](std::vector<double> values, crush::v1::Study* study) {
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(kFastScene);
    request.mutable_sweep()->set_field("grains.vertexCount");
    for (double v : values)
      request.mutable_sweep()->add_values(v);
    grpc::ClientContext context;
    return stub_->CreateStudy(&context, request, study);
  };
  crush::v1::Study study;
  ASSERT_TRUE(create({12, 20}, &study).ok());
  EXPECT_EQ(study.job_count(), 2);
  const grpc::Status refused = create({12, 20.5}, &study);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(refused.error_message(),
            "sweep.field: grains.vertexCount: '20.5' is not a non-negative 32-bit integer");
}

// Issue 15: every study shows the stage plan its jobs run, and each sweep value that changes it.
TEST_F(ServiceFixture, AStudyShowsItsStagePlanAndTheSweepValueThatSwitchesFrictionOff) {
  crush::v1::CreateStudyRequest request;
  *request.mutable_scene() = scene_from(kFastScene);
  request.mutable_sweep()->set_field("material.grainFriction");
  request.mutable_sweep()->add_values(0.3);
  request.mutable_sweep()->add_values(0.0);
  crush::v1::Study created;
  grpc::ClientContext context;
  ASSERT_TRUE(stub_->CreateStudy(&context, request, &created).ok());
  const crush::v1::Study study = get(created.name());
  const std::vector<std::string> stages(study.stages().begin(), study.stages().end());
  EXPECT_EQ(stages, (std::vector<std::string>{"gravity 9.8 m/s^2", "side wall",
                                              "displacement-driven plate", "friction", "fracture",
                                              "psd", "fragment table",
                                              "off: deposition, network, snapshots"}));
  ASSERT_EQ(study.stages_by_sweep_size(), 1);  // 0.3 is the scene's plan
  EXPECT_EQ(study.stages_by_sweep(0),
            "material.grainFriction = 0: gravity 9.8 m/s^2, side wall, displacement-driven "
            "plate, fracture, psd, fragment table, off: deposition, friction, network, snapshots");
}

// Issue 15: outputs.fragment_table was honoured by the local runner only; crushd kept the table
// of every job. Now it keeps none, and GetFragments says why instead of an empty table.
TEST_F(ServiceFixture, AJobWhoseSceneAsksForNoFragmentTableStoresNoneAndSaysSo) {
  std::string without = kFastScene;
  const std::string outputs = R"("outputs": {)";
  without.insert(without.find(outputs) + outputs.size(), R"("fragmentTable": false, )");
  const crush::v1::Study with_table = submit(kFastScene, 1);
  const crush::v1::Study without_table = submit(without.c_str(), 1);
  for (const crush::v1::Study* study : {&with_table, &without_table}) {
    auto [events, status] = watch(study->name());
    ASSERT_TRUE(status.ok()) << status.error_message();
    ASSERT_EQ(get_job(study->name() + "/jobs/0").state(), crush::v1::SUCCEEDED);
  }
  crush::v1::GetFragmentsResponse response;
  const auto fragments_of = [&](const crush::v1::Study& study) {
    crush::v1::GetFragmentsRequest request;
    request.set_job(study.name() + "/jobs/0");
    response.Clear();
    grpc::ClientContext context;
    return stub_->GetFragments(&context, request, &response);
  };
  ASSERT_TRUE(fragments_of(with_table).ok());
  EXPECT_GT(response.fragments_size(), 1);
  const grpc::Status refused = fragments_of(without_table);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(refused.error_message(), without_table.name() +
                                         "/jobs/0 keeps no fragment table: its scene sets "
                                         "outputs.fragment_table to false");
  Result<std::vector<storage::FragmentRow>> stored = store_->fragments(
      without_table.name().substr(std::string("studies/").size()), "0", 0, 10);
  ASSERT_TRUE(stored.ok());
  EXPECT_TRUE(stored->empty());
}

TEST_F(ServiceFixture, FiftyWatchersOfEightStudiesAllFinishAndAStalledOneBlocksNobody) {
  std::vector<crush::v1::Study> studies;
  for (int s = 0; s < 8; ++s)
    studies.push_back(submit(kFastScene, 1));
  // A watcher that never reads: its stream fills up and stalls.
  grpc::ClientContext stalled_context;
  crush::v1::WatchStudyRequest stalled_request;
  stalled_request.set_name(studies[0].name());
  auto stalled = stub_->WatchStudy(&stalled_context, stalled_request);
  std::vector<std::thread> watchers;
  std::atomic<int> finished_ok{0};
  for (int w = 0; w < 50; ++w) {
    watchers.emplace_back([&, w] {
      auto [events, status] = watch(studies[w % 8].name());
      if (status.ok() && !events.empty() && events.back().state() == crush::v1::SUCCEEDED) {
        ++finished_ok;
      }
    });
  }
  for (std::thread& t : watchers)
    t.join();
  EXPECT_EQ(finished_ok.load(), 50);
  for (const auto& study : studies)
    EXPECT_EQ(get(study.name()).state(), crush::v1::SUCCEEDED);
  stalled_context.TryCancel();
}

TEST_F(ServiceFixture, BadRequestsGetTheRightCodesAndMessages) {
  {  // invalid scene: the field is named
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(kFastScene);
    request.mutable_scene()->mutable_grains()->set_vertex_count(3);
    crush::v1::Study study;
    grpc::ClientContext context;
    const grpc::Status status = stub_->CreateStudy(&context, request, &study);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("grains.vertex_count"), std::string::npos)
        << status.error_message();
  }
  {  // too many realizations: the limit is named
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(kFastScene);
    request.set_realizations(21);
    crush::v1::Study study;
    grpc::ClientContext context;
    const grpc::Status status = stub_->CreateStudy(&context, request, &study);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("realizations: must be in [1, 20]"), std::string::npos)
        << status.error_message();
  }
  {  // queue full
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(kSlowScene);
    request.set_realizations(20);
    crush::v1::Study study;
    for (int i = 0; i < 2; ++i) {
      grpc::ClientContext context;
      ASSERT_TRUE(stub_->CreateStudy(&context, request, &study).ok());
    }
    grpc::ClientContext context;
    const grpc::Status status = stub_->CreateStudy(&context, request, &study);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(status.error_message().find("queue: at most 40"), std::string::npos)
        << status.error_message();
  }
  {  // page tokens that this server did not hand out
    crush::v1::GetSeriesRequest series;
    series.set_job("studies/x/jobs/0");
    crush::v1::GetSeriesResponse series_response;
    grpc::ClientContext c1;
    EXPECT_EQ(stub_->GetSeries(&c1, series, &series_response).error_code(),
              grpc::StatusCode::NOT_FOUND);
    const crush::v1::Study study = submit(kFastScene, 1);
    series.set_job(study.name() + "/jobs/0");
    series.set_page_token("not-a-number");
    grpc::ClientContext c2;
    const grpc::Status status = stub_->GetSeries(&c2, series, &series_response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("page_token"), std::string::npos);
    crush::v1::ListStudiesRequest list;
    list.set_page_token("no-such-study");
    crush::v1::ListStudiesResponse list_response;
    grpc::ClientContext c3;
    EXPECT_EQ(stub_->ListStudies(&c3, list, &list_response).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
    list.set_page_token("");
    list.set_page_size(5000);
    grpc::ClientContext c4;
    EXPECT_EQ(stub_->ListStudies(&c4, list, &list_response).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
  {  // unknown names
    crush::v1::GetStudyRequest request;
    request.set_name("studies/doesnotexist");
    crush::v1::Study study;
    grpc::ClientContext context;
    EXPECT_EQ(stub_->GetStudy(&context, request, &study).error_code(), grpc::StatusCode::NOT_FOUND);
    crush::v1::GetJobRequest job_request;
    job_request.set_name("studies/doesnotexist/jobs/0");
    crush::v1::Job job;
    grpc::ClientContext job_context;
    EXPECT_EQ(stub_->GetJob(&job_context, job_request, &job).error_code(),
              grpc::StatusCode::NOT_FOUND);
    request.set_name("nonsense");
    grpc::ClientContext bad_context;
    EXPECT_EQ(stub_->GetStudy(&bad_context, request, &study).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
}

// Issue 11, observed 8: the smaller defects.
TEST_F(ServiceFixture, SmallerRequestDefectsAreRefusedWithTheirField) {
  const crush::v1::Study study = submit(kFastScene, 1);
  {  // GetDistribution with plate_height = NaN
    crush::v1::GetDistributionRequest request;
    request.set_name(study.name());
    request.set_plate_height(std::nan(""));
    crush::v1::Distribution distribution;
    grpc::ClientContext context;
    const grpc::Status status = stub_->GetDistribution(&context, request, &distribution);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("plate_height"), std::string::npos);
  }
  {  // ListJobs with a job as its parent
    crush::v1::ListJobsRequest request;
    request.set_parent(study.name() + "/jobs/999");
    crush::v1::ListJobsResponse response;
    grpc::ClientContext context;
    const grpc::Status status = stub_->ListJobs(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("parent"), std::string::npos);
  }
  {  // a 100 KB name is not echoed whole
    crush::v1::GetStudyRequest request;
    request.set_name(std::string(100000, 'x'));
    crush::v1::Study response;
    grpc::ClientContext context;
    const grpc::Status status = stub_->GetStudy(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_LT(status.error_message().size(), 300u);
  }
  for (int i = 0; i < 20; ++i) {  // study ids are 12 hex digits, always
    const std::string name = submit(kFastScene, 1).name();
    EXPECT_EQ(name.size(), std::string("studies/").size() + 12) << name;
  }
}

// Issue 11, observed 6 and 8: two studies with 2.5 MB names broke every ListStudies
// (5000592 > 4194304), and a page token died with its study.
TEST_F(ServiceFixture, NoListingPageExceedsTheMessageLimitAndPageTokensSurviveDeletes) {
  {  // names are bounded
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(kFastScene);
    request.mutable_scene()->set_name(std::string(2'500'000, 'n'));
    crush::v1::Study study;
    grpc::ClientContext context;
    const grpc::Status status = stub_->CreateStudy(&context, request, &study);
    EXPECT_NE(status.error_code(), grpc::StatusCode::OK);
    EXPECT_NE(status.error_message().find("scene"), std::string::npos) << status.error_message();
  }
  // Five studies of ~0.9 MB each (loads never reached): 4.5 MB in all.
  std::vector<std::string> names;
  for (int i = 0; i < 5; ++i) {
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(kFastScene);
    for (int v = 0; v < 100'000; ++v)
      request.mutable_scene()->mutable_outputs()->add_network_loads(1e9);
    crush::v1::Study study;
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->CreateStudy(&context, request, &study).ok());
    names.push_back(study.name());
    crush::v1::CancelStudyRequest cancel;  // only the listing matters here; keep the test short
    cancel.set_name(study.name());
    crush::v1::Study cancelled;
    grpc::ClientContext cancel_context;
    ASSERT_TRUE(stub_->CancelStudy(&cancel_context, cancel, &cancelled).ok());
  }
  std::vector<std::string> listed;
  std::string token;
  for (int page = 0; page < 10; ++page) {
    crush::v1::ListStudiesRequest request;
    request.set_page_token(token);
    crush::v1::ListStudiesResponse response;
    grpc::ClientContext context;
    const grpc::Status status = stub_->ListStudies(&context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_LE(response.ByteSizeLong(), 4u * 1024 * 1024);
    for (const auto& study : response.studies())
      listed.push_back(study.name());
    token = response.next_page_token();
    if (token.empty())
      break;
  }
  ASSERT_EQ(listed.size(), names.size());  // in (create time, id) order: same ms, any order
  EXPECT_TRUE(std::is_permutation(listed.begin(), listed.end(), names.begin()));
  // A token whose study is deleted still continues after it.
  for (const std::string& name : names)
    watch(name);  // until CANCELLED

  crush::v1::ListStudiesRequest first;
  first.set_page_size(2);
  crush::v1::ListStudiesResponse first_page;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->ListStudies(&context, first, &first_page).ok());
  }
  ASSERT_EQ(first_page.studies_size(), 2);
  {
    crush::v1::DeleteStudyRequest request;
    request.set_name(first_page.studies(1).name());
    crush::v1::DeleteStudyResponse deleted;
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->DeleteStudy(&context, request, &deleted).ok());
  }
  crush::v1::ListStudiesRequest next;
  next.set_page_size(2);
  next.set_page_token(first_page.next_page_token());
  crush::v1::ListStudiesResponse next_page;
  grpc::ClientContext context;
  const grpc::Status status = stub_->ListStudies(&context, next, &next_page);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(next_page.studies_size(), 2);
  EXPECT_EQ(next_page.studies(0).name(), listed[2]);
}

TEST_F(ServiceFixture, CreateStudyIsIdempotentByRequestId) {
  crush::v1::CreateStudyRequest request;
  *request.mutable_scene() = scene_from(kFastScene);
  request.set_request_id("same-request");
  crush::v1::Study first, second;
  grpc::ClientContext c1, c2;
  ASSERT_TRUE(stub_->CreateStudy(&c1, request, &first).ok());
  ASSERT_TRUE(stub_->CreateStudy(&c2, request, &second).ok());
  EXPECT_EQ(first.name(), second.name());
  EXPECT_EQ(second.job_count(), 1);
}

TEST_F(ServiceFixture, WithATokenOnlyTheRightTokenIsServed) {
  stop_server();
  start_server("s3cret-token");
  crush::v1::ListStudiesRequest request;
  crush::v1::ListStudiesResponse response;
  {
    grpc::ClientContext context;
    EXPECT_EQ(stub_->ListStudies(&context, request, &response).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer wrong");
    const grpc::Status status = stub_->ListStudies(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(status.error_message().find("s3cret"), std::string::npos);  // never echoed
  }
  {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer s3cret-token");
    EXPECT_TRUE(stub_->ListStudies(&context, request, &response).ok());
  }
}

TEST_F(ServiceFixture, OverTlsWithATokenTheServiceWorksAndPlaintextIsRefused) {
  const std::string certificate = database_ + ".crt", key = database_ + ".key";
  ASSERT_TRUE(test_scenes::make_self_signed_certificate(certificate, key)) << "openssl failed";
  std::ifstream pem_file(certificate);
  const std::string pem((std::istreambuf_iterator<char>(pem_file)),
                        std::istreambuf_iterator<char>());
  stop_server();
  start_server("tls-token", Tls{certificate, key, pem});
  crush::v1::ListStudiesRequest request;
  crush::v1::ListStudiesResponse response;
  {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer tls-token");
    const grpc::Status status = stub_->ListStudies(&context, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
  }
  {  // the same call without TLS does not get through
    auto plaintext = CrushService::NewStub(grpc::CreateChannel(
        "127.0.0.1:" + std::to_string(server_->port()), grpc::InsecureChannelCredentials()));
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer tls-token");
    context.set_deadline(std::chrono::system_clock::now() + 2s);
    EXPECT_FALSE(plaintext->ListStudies(&context, request, &response).ok());
  }
  std::filesystem::remove(certificate);
  std::filesystem::remove(key);
}

TEST_F(ServiceFixture, HealthIsServingAndTurnsNotServingOnShutdown) {
  auto health = grpc::health::v1::Health::NewStub(channel_);
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(health->Check(&context, request, &response).ok());
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  grpc::ClientContext watch_context;
  watch_context.set_deadline(std::chrono::system_clock::now() + 10s);
  auto watch = health->Watch(&watch_context, request);
  ASSERT_TRUE(watch->Read(&response));
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  std::thread stopper([&] { server_->shutdown(); });
  bool saw_not_serving = false;
  while (watch->Read(&response)) {
    if (response.status() == grpc::health::v1::HealthCheckResponse::NOT_SERVING) {
      saw_not_serving = true;
      watch_context.TryCancel();  // let the shutdown finish without waiting for this stream
    }
  }
  stopper.join();
  EXPECT_TRUE(saw_not_serving);
}

// Issue 11, observed 4: with the database on a full tmpfs a job stayed RUNNING with no worker,
// no event, no log line, and health stayed SERVING; freeing space did not revive it.
TEST_F(ServiceFixture, AFullDiskPausesJobsReportsNotServingAndTheyResumeWhenSpaceReturns) {
  stop_server();
  const std::filesystem::path mount_point =
      std::filesystem::temp_directory_path() / ("crushd-tmpfs-" + std::to_string(::getpid()));
  std::filesystem::create_directories(mount_point);
  const std::string mount = "mount -t tmpfs -o size=3m tmpfs " + mount_point.string();
  ASSERT_EQ(std::system(mount.c_str()), 0) << "this test mounts a 3 MB tmpfs (needs root)";
  database_ = (mount_point / "crushd.sqlite").string();
  start_server();
  auto health = grpc::health::v1::Health::NewStub(channel_);
  const auto health_status = [&] {
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext context;
    EXPECT_TRUE(health->Check(&context, request, &response).ok());
    return response.status();
  };
  const auto job_step = [&](const std::string& study) { return get_job(study + "/jobs/0"); };
  const crush::v1::Study study = submit(kSlowScene, 1);
  for (int i = 0; i < 500 && job_step(study.name()).step() == 0; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_GT(job_step(study.name()).step(), 0);

  // Fill the disk.
  const std::filesystem::path filler = mount_point / "filler";
  {
    std::ofstream out(filler, std::ios::binary);
    const std::string block(4096, '\0');
    while (out.write(block.data(), static_cast<std::streamsize>(block.size())) && out.flush()) {
    }
  }
  bool not_serving = false;
  for (int i = 0; i < 500 && !not_serving; ++i) {
    not_serving = health_status() == grpc::health::v1::HealthCheckResponse::NOT_SERVING;
    if (!not_serving)
      std::this_thread::sleep_for(10ms);
  }
  EXPECT_TRUE(not_serving) << "health stayed SERVING on a full disk";
  {  // a call that must write fails with its cause
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene_from(kFastScene);
    crush::v1::Study created;
    grpc::ClientContext context;
    const grpc::Status status = stub_->CreateStudy(&context, request, &created);
    EXPECT_FALSE(status.ok());
    EXPECT_NE(status.error_message().find("full"), std::string::npos) << status.error_message();
  }
  const crush::v1::Job paused = job_step(study.name());
  EXPECT_EQ(paused.state(), crush::v1::RUNNING);

  // Space returns: the job goes on by itself and health is SERVING again.
  std::filesystem::remove(filler);
  bool serving = false;
  for (int i = 0; i < 500 && !serving; ++i) {
    serving = health_status() == grpc::health::v1::HealthCheckResponse::SERVING;
    if (!serving)
      std::this_thread::sleep_for(10ms);
  }
  EXPECT_TRUE(serving);
  bool advanced = false;
  for (int i = 0; i < 500 && !advanced; ++i) {
    const crush::v1::Job now = job_step(study.name());
    advanced = now.step() > paused.step() || now.state() == crush::v1::SUCCEEDED;
    if (!advanced)
      std::this_thread::sleep_for(10ms);
  }
  EXPECT_TRUE(advanced) << "the job did not resume once space returned";
  crush::v1::CancelStudyRequest cancel;
  cancel.set_name(study.name());
  crush::v1::Study response;
  grpc::ClientContext context;
  (void)stub_->CancelStudy(&context, cancel, &response);  // ends the test quickly either way
  stop_server();
  const std::string unmount = "umount " + mount_point.string();
  EXPECT_EQ(std::system(unmount.c_str()), 0);
  std::filesystem::remove(mount_point);
}

// Issue 15: a store read that fails is not taken for "nothing there". A study whose stored scene
// no longer parses and a job whose stored events are corrupt fail with errors that name what
// failed, instead of running from a half-read scene or resuming as if the events did not exist.
class StoreFaultFixture : public ServiceFixture {
 protected:
  // Submits a slow job, stops the server once it has stepped, runs `sql` on the file (?1: the
  // study id) and starts the server again; returns the study's id.
  std::string interrupt_and_corrupt(const char* sql) {
    const crush::v1::Study study = submit(kSlowScene, 1);
    const std::string job = study.name() + "/jobs/0";
    for (int i = 0; i < 500 && get_job(job).step() == 0; ++i)
      std::this_thread::sleep_for(10ms);
    EXPECT_GT(get_job(job).step(), 0);
    stop_server();
    const std::string study_id = study.name().substr(std::string("studies/").size());
    {
      auto c = storage::sql::Connection::open(database_, storage::sql::Connection::Role::kWriter);
      EXPECT_TRUE(c.ok()) << c.error().message;
      Result<storage::sql::Statement> corrupt = (*c)->prepare(sql);
      EXPECT_TRUE(corrupt.ok()) << corrupt.error().message;
      corrupt->bind_text(1, study_id);
      const Status ran = corrupt->run();
      EXPECT_TRUE(ran.ok()) << ran.error().message;
    }
    start_server();
    return study_id;
  }

  // The job once it is final (FAILED is expected), or as it stands after 10 s.
  crush::v1::Job final_job(const std::string& name) {
    crush::v1::Job job = get_job(name);
    for (int i = 0; i < 1000 && job.state() != crush::v1::FAILED &&
                    job.state() != crush::v1::SUCCEEDED && job.state() != crush::v1::CANCELLED;
         ++i) {
      std::this_thread::sleep_for(10ms);
      job = get_job(name);
    }
    return job;
  }
};

TEST_F(StoreFaultFixture, AStoredSceneThatNoLongerParsesFailsTheJobAndTheCallNamingTheStudy) {
  const std::string study_id =
      interrupt_and_corrupt("UPDATE studies SET scene_json = '{\"grains\": ' WHERE id = ?1");
  const crush::v1::Job job = final_job("studies/" + study_id + "/jobs/0");
  EXPECT_EQ(job.state(), crush::v1::FAILED);
  EXPECT_NE(job.error().find("study '" + study_id + "': its stored scene does not parse"),
            std::string::npos)
      << job.error();
  crush::v1::GetStudyRequest request;
  request.set_name("studies/" + study_id);
  crush::v1::Study study;
  grpc::ClientContext context;
  const grpc::Status status = stub_->GetStudy(&context, request, &study);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INTERNAL);
  EXPECT_NE(status.error_message().find("its stored scene does not parse"), std::string::npos)
      << status.error_message();
}

TEST_F(StoreFaultFixture, ACorruptStoredEventFailsTheResumeNamingTheEvent) {
  const std::string study_id = interrupt_and_corrupt(
      "UPDATE events SET payload = x'ff01' WHERE study_id = ?1 AND sequence = "
      "(SELECT max(sequence) FROM events WHERE study_id = ?1)");
  const crush::v1::Job job = final_job("studies/" + study_id + "/jobs/0");
  EXPECT_EQ(job.state(), crush::v1::FAILED);
  EXPECT_NE(job.error().find("resume: its stored event "), std::string::npos) << job.error();
  EXPECT_NE(job.error().find(" is corrupt"), std::string::npos) << job.error();
}

// Issue 11, observed 5: the Bearer scheme was case-sensitive.
TEST_F(ServiceFixture, TheBearerSchemeIsCaseInsensitiveAndTheTokenFileIsTrimmed) {
  stop_server();
  start_server(std::string("s3cret\r\n"));  // as read from a CRLF token file
  for (const char* scheme : {"Bearer ", "bearer ", "BEARER  "}) {
    crush::v1::ListStudiesRequest request;
    crush::v1::ListStudiesResponse response;
    grpc::ClientContext context;
    context.AddMetadata("authorization", std::string(scheme) + "s3cret");
    EXPECT_TRUE(stub_->ListStudies(&context, request, &response).ok()) << scheme;
  }
  crush::v1::ListStudiesRequest request;
  crush::v1::ListStudiesResponse response;
  grpc::ClientContext context;
  context.AddMetadata("authorization", "Basic s3cret");
  const grpc::Status status = stub_->ListStudies(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(status.error_message().find("s3cret"), std::string::npos);
}

// Issue 11, observed 5: `--listen 0.0.0.0:0` without TLS or a token started without a word.
TEST_F(ServiceFixture, ANonLoopbackListenerNeedsTlsAndATokenOrAnExplicitInsecure) {
  rpc::ServerOptions options;
  options.listen_address = "0.0.0.0:0";
  auto refused = rpc::Server::start(*service_, options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("--insecure"), std::string::npos)
      << refused.error().message;
  options.bearer_token = "tok";
  EXPECT_FALSE(rpc::Server::start(*service_, options).ok());  // a token alone travels in plain
  options.insecure = true;
  auto allowed = rpc::Server::start(*service_, options);
  EXPECT_TRUE(allowed.ok()) << allowed.error().message;
  EXPECT_TRUE(access::is_loopback_address("127.0.0.1:50051"));
  EXPECT_TRUE(access::is_loopback_address("[::1]:7"));
  EXPECT_TRUE(access::is_loopback_address("localhost:1"));
  EXPECT_FALSE(access::is_loopback_address("[::]:7"));
  EXPECT_FALSE(access::is_loopback_address("10.0.0.1:7"));
  EXPECT_EQ(access::normalized_token(" tok\r\n"), std::optional<std::string>("tok"));
  EXPECT_FALSE(access::normalized_token("to k").has_value());
  EXPECT_FALSE(access::normalized_token("\r\n").has_value());
}

// Issue 11, deliver 7: random and mutated request bytes against the real server: every call
// ends with a status, and the server serves on.
// A unary call with raw request bytes, whatever they are; 10 s deadline.
grpc::Status raw_unary_call(grpc::GenericStub& generic, const std::string& method,
                            const std::string& bytes, grpc::ByteBuffer* reply = nullptr) {
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1);
  grpc::ByteBuffer own_reply;
  grpc::ByteBuffer& response = reply ? *reply : own_reply;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + 10s);
  std::promise<grpc::Status> done;
  generic.UnaryCall(&context, method, grpc::StubOptions(), &request, &response,
                    [&done](grpc::Status status) { done.set_value(status); });
  return done.get_future().get();
}

TEST_F(ServiceFixture, RandomAndMutatedRequestBytesNeverTakeTheServerDown) {
  grpc::GenericStub generic(channel_);
  const std::vector<std::string> methods = {"CreateStudy", "GetStudy",        "ListStudies",
                                            "CancelStudy", "GetJob",          "ListJobs",
                                            "GetSeries",   "GetDistribution", "GetFragments"};
  crush::v1::CreateStudyRequest valid;
  *valid.mutable_scene() = scene_from(kFastScene);
  valid.set_realizations(2);
  const std::string valid_bytes = valid.SerializeAsString();
  // The suite's run; deploy/run-benchmarks.sh --fuzz runs longer ones with other seeds.
  const char* seed_text = std::getenv("CRUSH_FUZZ_SEED");
  const char* requests_text = std::getenv("CRUSH_FUZZ_REQUESTS");
  std::uint64_t state = seed_text ? std::strtoull(seed_text, nullptr, 10) : 11;
  const int requests = requests_text ? std::atoi(requests_text) : 400;
  ASSERT_GT(requests, 0) << "CRUSH_FUZZ_REQUESTS";
  const auto start = std::chrono::steady_clock::now();
  const auto next = [&state] {  // splitmix64
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  int answered = 0;
  std::map<grpc::StatusCode, int> codes;
  for (int i = 0; i < requests; ++i) {
    std::string bytes;
    if (i % 2 == 0) {  // random bytes
      bytes.resize(next() % 200);
      for (char& c : bytes)
        c = static_cast<char>(next());
    } else {  // a valid CreateStudy with a few bytes changed, or cut short
      bytes = valid_bytes;
      for (int k = 0; k < 3; ++k)
        bytes[next() % bytes.size()] = static_cast<char>(next());
      if (next() % 4 == 0)
        bytes.resize(next() % bytes.size());
    }
    const std::string method = "/crush.v1.CrushService/" + methods[next() % methods.size()];
    grpc::ByteBuffer reply;
    const grpc::Status status = raw_unary_call(generic, method, bytes, &reply);
    EXPECT_NE(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << method;
    EXPECT_NE(status.error_code(), grpc::StatusCode::UNAVAILABLE) << method;
    crush::v1::Study created;
    if (status.ok() && method.ends_with("/CreateStudy") &&
        grpc::SerializationTraits<crush::v1::Study>::Deserialize(&reply, &created).ok()) {
      // Cancelled again, so that a long run (deploy/run-fuzz.sh) does not fill the job queue.
      crush::v1::CancelStudyRequest cancel;
      cancel.set_name(created.name());
      crush::v1::Study cancelled;
      grpc::ClientContext cancel_context;
      EXPECT_TRUE(stub_->CancelStudy(&cancel_context, cancel, &cancelled).ok()) << created.name();
    }
    ++codes[status.error_code()];
    ++answered;
  }
  EXPECT_EQ(answered, requests);
  std::printf("request fuzz: %d requests, %d OK, %d INVALID_ARGUMENT, %d NOT_FOUND, %d other, "
              "%.2f s\n",
              requests, codes[grpc::StatusCode::OK], codes[grpc::StatusCode::INVALID_ARGUMENT],
              codes[grpc::StatusCode::NOT_FOUND],
              requests - codes[grpc::StatusCode::OK] - codes[grpc::StatusCode::INVALID_ARGUMENT] -
                  codes[grpc::StatusCode::NOT_FOUND],
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  auto health = grpc::health::v1::Health::NewStub(channel_);
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  grpc::ClientContext context;
  ASSERT_TRUE(health->Check(&context, request, &response).ok());
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ(submit(kFastScene, 1).job_count(), 1);
}

TEST_F(ServiceFixture, AMalformedRequestIsInvalidArgumentNamingTheRequestType) {
  // Issue 11, observed 8: gRPC's typed handler answered a request that does not parse with
  // UNIMPLEMENTED and no message, which reads as "no such method".
  grpc::GenericStub generic(channel_);
  const std::string bytes = "\xff\xff\xff";  // a field tag whose varint never ends
  for (const auto& [method, type] : std::vector<std::pair<std::string, std::string>>{
           {"CreateStudy", "crush.v1.CreateStudyRequest"},
           {"GetSeries", "crush.v1.GetSeriesRequest"},
           {"GetCoordination", "crush.v1.GetNetworkRequest"}}) {
    const grpc::Status status = raw_unary_call(generic, "/crush.v1.CrushService/" + method, bytes);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << method;
    EXPECT_NE(status.error_message().find("3 bytes that do not parse as " + type),
              std::string::npos)
        << method << ": " << status.error_message();
  }
  // A string field with invalid UTF-8 fails to parse too, and leaves no line on stderr (protobuf
  // wrote one per request: a client could fill the server's log).
  testing::internal::CaptureStderr();
  const grpc::Status utf8 =
      raw_unary_call(generic, "/crush.v1.CrushService/GetStudy", std::string("\x0a\x02\xff\xfe", 4));
  const std::string printed = testing::internal::GetCapturedStderr();
  EXPECT_EQ(utf8.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << utf8.error_message();
  EXPECT_EQ(printed.find("invalid UTF-8"), std::string::npos) << printed;
  // A method that does not exist is still UNIMPLEMENTED.
  EXPECT_EQ(raw_unary_call(generic, "/crush.v1.CrushService/NoSuchMethod", "").error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
}

// Runs the crush CLI in process against this server.
int crush_cli(const std::vector<std::string>& args, std::string* out_text, std::string* err_text) {
  std::vector<std::string> storage{"crush"};
  storage.insert(storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : storage)
    argv.push_back(a.data());
  std::ostringstream out, err;
  const int code = client::run_cli(static_cast<int>(argv.size()), argv.data(), out, err);
  if (out_text)
    *out_text = out.str();
  if (err_text)
    *err_text = err.str();
  return code;
}

TEST_F(ServiceFixture, TheCliSubmitsWatchesAndReadsTheDistributionAsCsvAndJson) {
  const std::string scene_file = database_ + ".scene.json";
  std::ofstream(scene_file) << kFastScene;
  const std::string server = "127.0.0.1:" + std::to_string(server_->port());
  std::string out, err;
  ASSERT_EQ(crush_cli({"submit", scene_file, "--realizations", "2", "--watch", "--server", server},
                      &out, &err),
            0)
      << err;
  const std::string study = out.substr(0, out.find('\n'));
  ASSERT_EQ(study.rfind("studies/", 0), 0u) << out;
  EXPECT_EQ(get(study).state(), crush::v1::SUCCEEDED);

  ASSERT_EQ(crush_cli({"psd", study, "--height", "0.029", "--format", "csv", "--server", server},
                      &out, &err),
            0)
      << err;
  // The CVF rows end at 1.
  double last_cvf = -1.0;
  std::istringstream rows(out);
  std::string line;
  while (std::getline(rows, line)) {
    if (line.rfind("cumulative_volume_fraction,", 0) == 0) {
      const auto second = line.find(',', line.find(',') + 1);
      last_cvf = std::stod(line.substr(second + 1));
    }
  }
  EXPECT_DOUBLE_EQ(last_cvf, 1.0) << out;

  ASSERT_EQ(crush_cli({"psd", study, "--height", "0.029", "--format", "json", "--server", server},
                      &out, &err),
            0)
      << err;
  crush::v1::Distribution distribution;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(out, &distribution).ok()) << out;
  EXPECT_EQ(distribution.realizations(), 2);

  // The table says which snapshot each realization contributed, and prints the CVF only where
  // it changes: at most one row at 0 and one at 1.
  ASSERT_EQ(crush_cli({"psd", study, "--height", "0.029", "--server", server}, &out, &err), 0)
      << err;
  for (const crush::v1::SnapshotUsed& used : distribution.snapshots()) {
    const std::string job_line = out.substr(out.find(used.job()), 200);
    EXPECT_NE(job_line.find(std::to_string(used.step())), std::string::npos) << out;
  }
  EXPECT_NE(out.find("fragments with d/d_max >= 0.2"), std::string::npos) << out;
  {
    std::istringstream table(out.substr(out.find("cumulative volume fraction, where")));
    std::getline(table, line);  // the caption
    std::getline(table, line);  // the header
    int zeros = 0, ones = 0, rows_shown = 0;
    while (std::getline(table, line) && !line.empty()) {
      std::istringstream cells(line);
      double x = 0, cvf = 0;
      cells >> x >> cvf;
      zeros += cvf == 0.0;
      ones += cvf == 1.0;
      ++rows_shown;
    }
    EXPECT_LE(zeros, 1) << out;
    EXPECT_LE(ones, 1) << out;
    EXPECT_GT(rows_shown, 1) << out;
  }

  // A bad scene field gets exit code 2 and the server's message naming it.
  EXPECT_EQ(crush_cli({"submit", scene_file, "--set", "grains.vertexCount=3", "--server", server},
                      &out, &err),
            2);
  EXPECT_NE(err.find("grains.vertex_count"), std::string::npos) << err;
  // An unknown study: exit code 4.
  EXPECT_EQ(crush_cli({"show", "studies/none", "--server", server}, &out, &err), 4);
  std::filesystem::remove(scene_file);
}

}  // namespace
}  // namespace crush

// `crushd work`: jobs leased to workers end as they would have run in process. In-process
// servers and workers on loopback for the protocol, real crushd processes for kill -9.
#include "worker/worker.h"

#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <set>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/message_differencer.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "crush/v1/crush_service.grpc.pb.h"
#include "crush/v1/worker_service.grpc.pb.h"
#include "jobs/job_service.h"
#include "rpc/grpc_service.h"
#include "rpc/worker_client.h"
#include "service_test_support.h"
#include "storage/store.h"

namespace crush {
namespace {

using namespace std::chrono_literals;
using crush::v1::CrushService;
using crush::v1::WorkerService;

std::string temp_path(const std::string& stem) {
  return (std::filesystem::temp_directory_path() /
          (stem + "-" + std::to_string(std::random_device{}()) + ".sqlite"))
      .string();
}

void remove_database(const std::string& path) {
  for (const char* suffix : {"", "-wal", "-shm", ".lock", ".port"})
    std::filesystem::remove(path + suffix);
}

// A store, a job service and its gRPC server in this process: `remote` leases the jobs to
// workers (crushd serve --executor workers), otherwise two in-process workers run them.
class InProcessServer {
 public:
  InProcessServer(bool remote, std::optional<std::string> token = std::nullopt,
                  double lease_seconds = 30.0)
      : database_(temp_path(remote ? "crushd-workers" : "crushd-local")) {
    store_ = storage::Store::open(database_).value();
    jobs::ServiceOptions options;
    options.remote_workers = remote;
    options.workers = remote ? 0 : 2;
    options.lease_seconds = lease_seconds;
    options.checkpoint_interval = 0.2;
    service_ = jobs::JobService::start(*store_, options).value();
    rpc::ServerOptions server_options;
    server_options.bearer_token = token;
    server_ = rpc::Server::start(*service_, server_options).value();
    channel_ = grpc::CreateChannel(address(), grpc::InsecureChannelCredentials());
    stub_ = CrushService::NewStub(channel_);
    worker_stub_ = WorkerService::NewStub(channel_);
    token_ = token;
  }
  ~InProcessServer() {
    service_->drain();
    server_.reset();
    service_.reset();
    store_->close();
    store_.reset();
    remove_database(database_);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(server_->port()); }
  CrushService::Stub& stub() { return *stub_; }
  WorkerService::Stub& worker_stub() { return *worker_stub_; }
  void authorize(grpc::ClientContext& context) const {
    if (token_)
      context.AddMetadata("authorization", "Bearer " + *token_);
  }

 private:
  std::string database_;
  std::optional<std::string> token_;
  std::unique_ptr<storage::Store> store_;
  std::unique_ptr<jobs::JobService> service_;
  std::unique_ptr<rpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<CrushService::Stub> stub_;
  std::unique_ptr<WorkerService::Stub> worker_stub_;
};

crush::v1::Study submit(CrushService::Stub& stub, const char* scene_json, int realizations) {
  crush::v1::CreateStudyRequest request;
  EXPECT_TRUE(
      google::protobuf::util::JsonStringToMessage(scene_json, request.mutable_scene()).ok());
  request.set_realizations(realizations);
  crush::v1::Study study;
  grpc::ClientContext context;
  const grpc::Status status = stub.CreateStudy(&context, request, &study);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return study;
}

crush::v1::Job get_job(CrushService::Stub& stub, const std::string& name) {
  crush::v1::GetJobRequest request;
  request.set_name(name);
  crush::v1::Job job;
  grpc::ClientContext context;
  (void)stub.GetJob(&context, request, &job);  // an empty Job (state unspecified) if it failed
  return job;
}

bool is_final(crush::v1::JobState state) {
  return state == crush::v1::SUCCEEDED || state == crush::v1::FAILED ||
         state == crush::v1::CANCELLED;
}

// Polls until every job of the study is final, at most `limit`; returns the jobs.
std::vector<crush::v1::Job> wait_final(CrushService::Stub& stub, const crush::v1::Study& study,
                                       std::chrono::seconds limit) {
  const auto give_up = std::chrono::steady_clock::now() + limit;
  std::vector<crush::v1::Job> jobs;
  while (true) {
    jobs.clear();
    bool all = true;
    for (int j = 0; j < study.job_count(); ++j) {
      jobs.push_back(get_job(stub, study.name() + "/jobs/" + std::to_string(j)));
      all = all && is_final(jobs.back().state());
    }
    if (all || std::chrono::steady_clock::now() > give_up)
      return jobs;
    std::this_thread::sleep_for(50ms);
  }
}

// What a job left in the store, as the API serves it: its series (steps_per_second, a wall
// clock measure, cleared), its fragment table and its row's run fields.
struct JobResult {
  std::vector<crush::v1::SeriesSample> series;
  std::vector<crush::v1::Fragment> fragments;
  std::int64_t step = 0, sweep_cap_steps = 0;
  std::string stop_reason;
};

JobResult job_result(CrushService::Stub& stub, const std::string& job) {
  JobResult result;
  crush::v1::GetSeriesRequest series_request;
  series_request.set_job(job);
  series_request.set_page_size(10000);
  crush::v1::GetSeriesResponse series;
  grpc::ClientContext series_context;
  EXPECT_TRUE(stub.GetSeries(&series_context, series_request, &series).ok());
  for (crush::v1::SeriesSample sample : series.samples()) {
    sample.clear_steps_per_second();
    result.series.push_back(sample);
  }
  crush::v1::GetFragmentsRequest fragments_request;
  fragments_request.set_job(job);
  fragments_request.set_page_size(10000);
  crush::v1::GetFragmentsResponse fragments;
  grpc::ClientContext fragments_context;
  EXPECT_TRUE(stub.GetFragments(&fragments_context, fragments_request, &fragments).ok());
  result.fragments.assign(fragments.fragments().begin(), fragments.fragments().end());
  const crush::v1::Job row = get_job(stub, job);
  result.step = row.step();
  result.sweep_cap_steps = row.sweep_cap_steps();
  result.stop_reason = row.stop_reason();
  return result;
}

// Bitwise: MessageDifferencer compares doubles exactly unless told otherwise.
void expect_equal(const JobResult& expected, const JobResult& actual, const std::string& job) {
  ASSERT_FALSE(expected.series.empty()) << job;
  ASSERT_EQ(actual.series.size(), expected.series.size()) << job;
  for (std::size_t i = 0; i < expected.series.size(); ++i) {
    EXPECT_TRUE(
        google::protobuf::util::MessageDifferencer::Equals(expected.series[i], actual.series[i]))
        << job << " sample " << i << ":\n"
        << expected.series[i].DebugString() << "vs\n"
        << actual.series[i].DebugString();
  }
  ASSERT_EQ(actual.fragments.size(), expected.fragments.size()) << job;
  for (std::size_t i = 0; i < expected.fragments.size(); ++i) {
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(expected.fragments[i],
                                                                   actual.fragments[i]))
        << job << " fragment " << i;
  }
  EXPECT_EQ(actual.step, expected.step) << job;
  EXPECT_EQ(actual.sweep_cap_steps, expected.sweep_cap_steps) << job;
  EXPECT_EQ(actual.stop_reason, expected.stop_reason) << job;
}

// The study run by a local server: the reference every worker run must equal.
std::vector<JobResult> local_results(const char* scene_json, int realizations) {
  InProcessServer local(false);
  const crush::v1::Study study = submit(local.stub(), scene_json, realizations);
  for (const crush::v1::Job& job : wait_final(local.stub(), study, 240s))
    EXPECT_EQ(job.state(), crush::v1::SUCCEEDED) << job.name() << ": " << job.error();
  std::vector<JobResult> results;
  for (int j = 0; j < realizations; ++j)
    results.push_back(job_result(local.stub(), study.name() + "/jobs/" + std::to_string(j)));
  return results;
}

// A worker run inside the test's process: it polls often and gives up after a minute idle,
// which bounds the test if a job never comes.
worker::WorkerOptions in_test_worker_options(const std::string& name, int max_jobs) {
  worker::WorkerOptions options;
  options.name = name;
  options.max_jobs = max_jobs;
  options.idle_exit = 60.0;
  options.poll_interval = 0.05;
  return options;
}

TEST(Worker, AStudyRunByWorkersEndsSucceededWithTheResultsOfALocalRun) {
  const std::vector<JobResult> expected = local_results(test_scenes::kFastScene, 3);
  InProcessServer server(true);
  const crush::v1::Study study = submit(server.stub(), test_scenes::kFastScene, 3);
  rpc::WorkerClient client({server.address(), std::nullopt, std::nullopt, 30.0, 10.0});
  const worker::WorkerOptions options = in_test_worker_options("worker test", 3);
  std::atomic<bool> stop{false};
  Result<worker::WorkerSummary> summary = worker::run_worker(client, options, stop);
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  EXPECT_EQ(summary->succeeded, 3);
  for (const crush::v1::Job& job : wait_final(server.stub(), study, 10s))
    EXPECT_EQ(job.state(), crush::v1::SUCCEEDED) << job.name() << ": " << job.error();
  for (int j = 0; j < 3; ++j) {
    const std::string job = study.name() + "/jobs/" + std::to_string(j);
    expect_equal(expected[j], job_result(server.stub(), job), job);
  }
}

// A job a worker runs, cancelled mid-run: the worker learns it at its next lease renewal,
// ends after its current step and sends a last sample of that step carrying why, as an
// in-process run does (service_test.cpp, CancelMidRun...).
TEST(Worker, ACancelledJobEndsItsSeriesWhereTheWorkerStoppedWithWhy) {
  InProcessServer server(true, std::nullopt, 1.5);  // renewed every 0.5 s
  const crush::v1::Study study = submit(server.stub(), test_scenes::kLongLoadingScene, 1);
  const std::string job = study.name() + "/jobs/0";
  rpc::WorkerClient client({server.address(), std::nullopt, std::nullopt, 30.0, 10.0});
  worker::WorkerOptions options = in_test_worker_options("cancel test", 1);
  options.report_interval = 0.1;
  std::atomic<bool> stop{false};
  Result<worker::WorkerSummary> summary = Error::internal("not run");
  std::thread worker_thread([&] { summary = worker::run_worker(client, options, stop); });
  for (int i = 0; i < 600 && get_job(server.stub(), job).step() == 0; ++i)
    std::this_thread::sleep_for(25ms);
  ASSERT_GT(get_job(server.stub(), job).step(), 0);
  crush::v1::CancelStudyRequest cancel;
  cancel.set_name(study.name());
  crush::v1::Study cancelled;
  grpc::ClientContext context;
  ASSERT_TRUE(server.stub().CancelStudy(&context, cancel, &cancelled).ok());
  const std::vector<crush::v1::Job> jobs = wait_final(server.stub(), study, 30s);
  stop = true;
  worker_thread.join();
  ASSERT_TRUE(summary.ok()) << summary.error().message;
  ASSERT_EQ(jobs.size(), 1u);
  EXPECT_EQ(jobs[0].state(), crush::v1::CANCELLED) << jobs[0].error();
  const JobResult result = job_result(server.stub(), job);
  ASSERT_FALSE(result.series.empty());
  EXPECT_EQ(result.series.back().stop_reason(), "cancelled");
  EXPECT_EQ(result.series.back().step(), result.step);
  for (std::size_t i = 0; i + 1 < result.series.size(); ++i)
    EXPECT_EQ(result.series[i].stop_reason(), "") << "sample " << i;
}

TEST(Worker, ARetriedCallMeansTheSameAndIsAppliedOnce) {
  InProcessServer server(true);
  const crush::v1::Study study = submit(server.stub(), test_scenes::kFastScene, 1);
  auto lease = [&](const std::string& request_id) {
    crush::v1::LeaseJobRequest request;
    request.set_worker("test");
    request.set_request_id(request_id);
    crush::v1::LeaseJobResponse response;
    grpc::ClientContext context;
    EXPECT_TRUE(server.worker_stub().LeaseJob(&context, request, &response).ok());
    return response;
  };
  const crush::v1::LeaseJobResponse first = lease("request-1");
  ASSERT_FALSE(first.lease_id().empty());
  const crush::v1::LeaseJobResponse again = lease("request-1");
  EXPECT_EQ(again.lease_id(), first.lease_id()) << "a retried LeaseJob returns the same lease";
  EXPECT_EQ(again.job(), first.job());
  EXPECT_TRUE(lease("request-2").lease_id().empty()) << "the only job is leased already";

  crush::v1::ReportProgressRequest progress;
  progress.set_lease_id(first.lease_id());
  progress.set_sequence(1);
  crush::v1::ReportedSample* sample = progress.add_samples();
  sample->mutable_sample()->set_step(100);
  sample->mutable_sample()->set_time(0.005);
  sample->set_fracture_count(0);
  progress.set_step(100);
  for (int attempt = 0; attempt < 2; ++attempt) {
    crush::v1::ReportResponse response;
    grpc::ClientContext context;
    const grpc::Status status = server.worker_stub().ReportProgress(&context, progress, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
  }
  crush::v1::UploadCheckpointRequest checkpoint;
  checkpoint.set_lease_id(first.lease_id());
  checkpoint.set_sequence(2);
  checkpoint.set_step(100);
  checkpoint.set_checkpoint("not a real checkpoint");
  for (int attempt = 0; attempt < 2; ++attempt) {
    crush::v1::ReportResponse response;
    grpc::ClientContext context;
    EXPECT_TRUE(server.worker_stub().UploadCheckpoint(&context, checkpoint, &response).ok());
  }
  crush::v1::ReportResultRequest result;
  result.set_lease_id(first.lease_id());
  result.set_sequence(3);
  result.set_state(crush::v1::SUCCEEDED);
  result.set_step(100);
  result.set_stop_reason("strain");
  for (int attempt = 0; attempt < 2; ++attempt) {
    crush::v1::ReportResponse response;
    grpc::ClientContext context;
    const grpc::Status status = server.worker_stub().ReportResult(&context, result, &response);
    EXPECT_TRUE(status.ok()) << "attempt " << attempt << ": " << status.error_message();
  }
  // Applied once: one sample, one SUCCEEDED event.
  const JobResult stored = job_result(server.stub(), first.job());
  EXPECT_EQ(stored.series.size(), 1u);
  EXPECT_EQ(get_job(server.stub(), first.job()).state(), crush::v1::SUCCEEDED);
  crush::v1::WatchStudyRequest watch;
  watch.set_name(study.name());
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + 10s);
  auto reader = server.stub().WatchStudy(&context, watch);
  int samples = 0, succeeded = 0;
  crush::v1::Event event;
  while (reader->Read(&event)) {
    samples += event.has_sample() ? 1 : 0;
    succeeded += event.state() == crush::v1::SUCCEEDED ? 1 : 0;
  }
  EXPECT_TRUE(reader->Finish().ok());
  EXPECT_EQ(samples, 1);
  EXPECT_EQ(succeeded, 1);
  // A report under the ended lease is refused: the job is no longer the worker's.
  crush::v1::ReportResponse response;
  grpc::ClientContext late;
  progress.set_sequence(4);
  const grpc::Status refused = server.worker_stub().ReportProgress(&late, progress, &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(refused.error_message().find("lease lost"), std::string::npos)
      << refused.error_message();
}

TEST(Worker, AWrongTokenIsRefusedAndTheWorkerSaysSo) {
  InProcessServer server(true, "the-right-token");
  rpc::WorkerClient wrong({server.address(), "a-wrong-token", std::nullopt, 10.0, 2.0});
  worker::WorkerOptions options;
  options.name = "worker test";
  options.idle_exit = 5.0;
  std::atomic<bool> stop{false};
  Result<worker::WorkerSummary> summary = worker::run_worker(wrong, options, stop);
  ASSERT_FALSE(summary.ok());
  EXPECT_EQ(summary.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(summary.error().message.find("--token-file"), std::string::npos)
      << summary.error().message;
  EXPECT_EQ(summary.error().message.find("the-right-token"), std::string::npos);
  EXPECT_EQ(summary.error().message.find("a-wrong-token"), std::string::npos);
  rpc::WorkerClient none({server.address(), std::nullopt, std::nullopt, 10.0, 2.0});
  EXPECT_EQ(none.lease_job({}).error().code, ErrorCode::kInvalidArgument) << "no token either";
}

TEST(Worker, ALocalServerLeasesNoJobs) {
  InProcessServer server(false);
  rpc::WorkerClient client({server.address(), std::nullopt, std::nullopt, 10.0, 2.0});
  crush::v1::LeaseJobRequest request;
  request.set_worker("test");
  request.set_request_id("1");
  Result<crush::v1::LeaseJobResponse> lease = client.lease_job(request);
  ASSERT_FALSE(lease.ok());
  EXPECT_NE(lease.error().message.find("--executor workers"), std::string::npos)
      << lease.error().message;
}

// A scene whose build kills every worker that builds it: each lease expires without a report.
// After 3 such builds the job is FAILED rather than leased for ever.
TEST(Worker, AJobWhoseBuildKeepsKillingWorkersIsFailedAfterThreeAttempts) {
  InProcessServer server(true, std::nullopt, 0.3);
  const crush::v1::Study study = submit(server.stub(), test_scenes::kFastScene, 1);
  const std::string job = study.name() + "/jobs/0";
  int leases = 0;
  const auto give_up = std::chrono::steady_clock::now() + 30s;
  while (get_job(server.stub(), job).state() != crush::v1::FAILED &&
         std::chrono::steady_clock::now() < give_up) {
    crush::v1::LeaseJobRequest request;
    request.set_worker("a worker that dies while building");
    request.set_request_id("attempt-" + std::to_string(leases) + "-" +
                           std::to_string(std::random_device{}()));
    crush::v1::LeaseJobResponse response;
    grpc::ClientContext context;
    ASSERT_TRUE(server.worker_stub().LeaseJob(&context, request, &response).ok());
    if (!response.lease_id().empty())
      ++leases;  // and never reports: its lease expires, the reaper queues the job again
    std::this_thread::sleep_for(50ms);
  }
  const crush::v1::Job failed = get_job(server.stub(), job);
  EXPECT_EQ(failed.state(), crush::v1::FAILED);
  EXPECT_EQ(leases, 3) << "three builds that never returned, then FAILED without a fourth";
  EXPECT_NE(failed.error().find("died while building this job 3 times"), std::string::npos)
      << failed.error();
}

// --- Real processes: crushd serve --executor workers and crushd work, killed with -9 ---

class Process {
 public:
  Process(std::vector<std::string> args, const std::string& log) {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 1);
      dup2(fd, 2);
      std::vector<char*> argv;
      for (std::string& a : args)
        argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(CRUSHD_PATH, argv.data());
      _exit(127);
    }
  }
  ~Process() { signal(SIGKILL); }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  // Sends `sig` and waits (SIGKILL makes the wait certain); returns the exit status or -1.
  int signal(int sig) {
    if (pid_ <= 0)
      return -1;
    ::kill(pid_, sig);
    int status = 0;
    for (int i = 0; i < 600 && waitpid(pid_, &status, WNOHANG) == 0; ++i)  // at most 30 s
      std::this_thread::sleep_for(50ms);
    if (waitpid(pid_, &status, WNOHANG) == 0) {
      ::kill(pid_, SIGKILL);
      waitpid(pid_, &status, 0);
    }
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // Waits for the process to end by itself, at most `limit`; its exit status or -1.
  int wait(std::chrono::seconds limit) {
    const auto give_up = std::chrono::steady_clock::now() + limit;
    int status = 0;
    while (std::chrono::steady_clock::now() < give_up) {
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(50ms);
    }
    return signal(SIGKILL);
  }

 private:
  pid_t pid_ = -1;
};

std::string read_file(const std::string& path) {
  std::ifstream file(path);
  return {std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
}

// crushd serve --executor workers in a process of its own, on loopback port 0.
class WorkersServer {
 public:
  WorkersServer(const std::string& database, std::vector<std::string> flags)
      : log_(database + ".serve.log") {
    const std::string port_file = database + ".port";
    std::vector<std::string> args = {CRUSHD_PATH,   "serve",       "--executor", "workers",
                                     "--listen",    "127.0.0.1:0", "--db",       database,
                                     "--port-file", port_file};
    args.insert(args.end(), flags.begin(), flags.end());
    process_ = std::make_unique<Process>(args, log_);
    int port = 0;
    for (int i = 0; i < 200 && port == 0; ++i) {  // at most 10 s
      std::this_thread::sleep_for(50ms);
      std::ifstream(port_file) >> port;
    }
    if (port > 0) {
      address_ = "127.0.0.1:" + std::to_string(port);
      stub_ =
          CrushService::NewStub(grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
    }
  }
  bool started() const { return stub_ != nullptr; }
  const std::string& address() const { return address_; }
  CrushService::Stub& stub() { return *stub_; }
  std::string log() const { return read_file(log_); }
  int terminate() { return process_->signal(SIGTERM); }

 private:
  std::string log_;
  std::unique_ptr<Process> process_;
  std::string address_;
  std::unique_ptr<CrushService::Stub> stub_;
};

TEST(Worker, AWorkerKilledMidJobLosesItsLeaseAndAnotherFinishesItAsAnUninterruptedRun) {
  const std::vector<JobResult> expected = local_results(test_scenes::kBedScene, 1);
  const std::string database = temp_path("crushd-kill-worker");
  WorkersServer server(database, {"--lease-seconds", "1.5", "--checkpoint-interval", "0.3"});
  ASSERT_TRUE(server.started()) << server.log();
  const std::string address = server.address();
  CrushService::Stub* stub = &server.stub();
  const crush::v1::Study study = submit(*stub, test_scenes::kBedScene, 1);
  const std::string job = study.name() + "/jobs/0";
  {
    Process first({CRUSHD_PATH, "work", "--server", address, "--once"}, database + ".first.log");
    for (int i = 0; i < 400 && get_job(*stub, job).state() != crush::v1::RUNNING; ++i)
      std::this_thread::sleep_for(25ms);
    ASSERT_EQ(get_job(*stub, job).state(), crush::v1::RUNNING);
    std::this_thread::sleep_for(1500ms);  // several checkpoints uploaded
    ASSERT_EQ(get_job(*stub, job).state(), crush::v1::RUNNING) << "finished too soon";
    first.signal(SIGKILL);
  }
  // The second worker waits for the lease to expire (1.5 s) and the job to be queued again.
  Process second({CRUSHD_PATH, "work", "--server", address, "--once", "--poll-interval", "0.1"},
                 database + ".second.log");
  EXPECT_EQ(second.wait(240s), 0) << read_file(database + ".second.log");
  EXPECT_NE(read_file(database + ".second.log").find("resumes from its checkpoint"),
            std::string::npos)
      << read_file(database + ".second.log");
  EXPECT_NE(server.log().find("expired; queued again"), std::string::npos) << server.log();
  const crush::v1::Job finished = get_job(*stub, job);
  EXPECT_EQ(finished.state(), crush::v1::SUCCEEDED) << finished.error();
  expect_equal(expected[0], job_result(*stub, job), job);
  // The events have no gap and no sample twice.
  crush::v1::WatchStudyRequest watch;
  watch.set_name(study.name());
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + 20s);
  auto reader = stub->WatchStudy(&context, watch);
  std::set<std::int64_t> sample_steps;
  std::int64_t sequence = 0;
  crush::v1::Event event;
  while (reader->Read(&event)) {
    EXPECT_EQ(event.sequence(), ++sequence) << "gap in the events";
    if (event.has_sample()) {
      EXPECT_TRUE(sample_steps.insert(event.sample().step()).second)
          << "sample of step " << event.sample().step() << " twice";
    }
  }
  EXPECT_TRUE(reader->Finish().ok());
  EXPECT_EQ(server.terminate(), 0) << server.log();
  for (const char* log : {".serve.log", ".first.log", ".second.log"})
    std::filesystem::remove(database + log);
  remove_database(database);
}

TEST(Worker, OnSigtermAWorkerGivesItsJobBackAndExitsCleanly) {
  const std::string database = temp_path("crushd-term-worker");
  WorkersServer server(database, {"--checkpoint-interval", "0.3"});
  ASSERT_TRUE(server.started()) << server.log();
  const std::string address = server.address();
  CrushService::Stub* stub = &server.stub();
  const crush::v1::Study study = submit(*stub, test_scenes::kBedScene, 1);
  const std::string job = study.name() + "/jobs/0";
  Process worker({CRUSHD_PATH, "work", "--server", address}, database + ".work.log");
  for (int i = 0; i < 400 && get_job(*stub, job).state() != crush::v1::RUNNING; ++i)
    std::this_thread::sleep_for(25ms);
  ASSERT_EQ(get_job(*stub, job).state(), crush::v1::RUNNING);
  std::this_thread::sleep_for(700ms);
  EXPECT_EQ(worker.signal(SIGTERM), 0) << read_file(database + ".work.log");
  EXPECT_NE(read_file(database + ".work.log").find("1 given back"), std::string::npos)
      << read_file(database + ".work.log");
  EXPECT_NE(server.log().find("queued again"), std::string::npos) << server.log();
  // Given back at once, not after a lease deadline: the next worker resumes it.
  Process next({CRUSHD_PATH, "work", "--server", address, "--once"}, database + ".next.log");
  EXPECT_EQ(next.wait(240s), 0) << read_file(database + ".next.log");
  EXPECT_NE(read_file(database + ".next.log").find("resumes from its checkpoint"),
            std::string::npos);
  EXPECT_EQ(get_job(*stub, job).state(), crush::v1::SUCCEEDED);
  EXPECT_EQ(server.terminate(), 0);
  for (const char* log : {".serve.log", ".work.log", ".next.log"})
    std::filesystem::remove(database + log);
  remove_database(database);
}

}  // namespace
}  // namespace crush

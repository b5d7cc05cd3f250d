// The leasing path's limits (docs/cluster.md): how many jobs per second crushd hands out and
// records through the worker protocol, and how many events per second its store takes.
//
// An in-process crushd (store on a real SQLite file, job service with remote workers, gRPC
// server on loopback) and `workers` client threads, each a worker that leases a job, reports
// `samples` series samples in one ReportProgress (one event each) and ends it with ReportResult
// SUCCEEDED, without simulating anything: what is measured is crushd's side only.
//   lease_bench [--jobs N] [--workers W] [--samples S] [--out FILE]
// Prints one JSON object (and writes it to FILE):
//   {"benchmark": "lease_bench", "jobs": N, "workers": W, "samples_per_job": S,
//    "seconds": ..., "jobs_per_second": ..., "events_per_second": ..., ...}
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "crush/v1/crush_service.grpc.pb.h"
#include "jobs/job_service.h"
#include "rpc/grpc_service.h"
#include "rpc/worker_client.h"
#include "storage/store.h"

namespace {

constexpr const char* kScene = R"({
  "grains": {"count": 1, "radius": 0.025},
  "container": {"cylinderRadius": 0.125},
  "preparation": {"deposit": false, "maxTime": 0.05},
  "loading": {"displacementRate": 0.03, "stop": {"strain": 0.35}}
})";

struct Settings {
  int jobs = 2000;
  int workers = 8;
  int samples = 20;
  std::string out;
};

Settings parse(int argc, char** argv) {
  Settings s;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    const std::string value = argv[i + 1];
    if (flag == "--jobs")
      s.jobs = std::stoi(value);
    else if (flag == "--workers")
      s.workers = std::stoi(value);
    else if (flag == "--samples")
      s.samples = std::stoi(value);
    else if (flag == "--out")
      s.out = value;
    else
      throw std::invalid_argument("unknown flag " + flag);
  }
  if (s.jobs < 1 || s.jobs > 10000)
    throw std::invalid_argument("--jobs: must be in [1, 10000] (a study's job limit)");
  if (s.workers < 1 || s.workers > 256)
    throw std::invalid_argument("--workers: must be in [1, 256]");
  if (s.samples < 0 || s.samples > 10000)
    throw std::invalid_argument("--samples: must be in [0, 10000]");
  return s;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  using namespace crush;
  Settings settings;
  try {
    settings = parse(argc, argv);
  } catch (const std::exception& error) {
    std::cerr << "lease_bench: " << error.what() << '\n';
    return 2;
  }
  const std::string database =
      (std::filesystem::temp_directory_path() /
       ("lease-bench-" + std::to_string(std::random_device{}()) + ".sqlite"))
          .string();
  auto store = storage::Store::open(database).value();
  jobs::ServiceOptions options;
  options.remote_workers = true;
  options.workers = 0;
  options.limits.max_realizations = settings.jobs;
  options.logger = spdlog::default_logger();
  spdlog::set_level(spdlog::level::warn);  // one info line per job would be the benchmark
  auto service = jobs::JobService::start(*store, options).value();
  auto server = rpc::Server::start(*service, {}).value();
  const std::string address = "127.0.0.1:" + std::to_string(server->port());

  crush::v1::CreateStudyRequest create;
  (void)google::protobuf::util::JsonStringToMessage(kScene, create.mutable_scene());
  create.set_realizations(settings.jobs);
  auto stub = crush::v1::CrushService::NewStub(
      grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  crush::v1::Study study;
  grpc::ClientContext context;
  if (const grpc::Status created = stub->CreateStudy(&context, create, &study); !created.ok()) {
    std::cerr << "lease_bench: CreateStudy: " << created.error_message() << '\n';
    return 1;
  }

  std::atomic<int> done{0}, errors{0};
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::thread> workers;
  for (int w = 0; w < settings.workers; ++w) {
    workers.emplace_back([&, w] {
      rpc::WorkerClient client({address, std::nullopt, std::nullopt, 30.0, 10.0});
      for (int n = 0;; ++n) {
        crush::v1::LeaseJobRequest lease_request;
        lease_request.set_worker("lease_bench worker " + std::to_string(w));
        lease_request.set_request_id(std::to_string(w) + "-" + std::to_string(n));
        Result<crush::v1::LeaseJobResponse> lease = client.lease_job(lease_request);
        if (!lease || lease->lease_id().empty()) {
          if (!lease)
            ++errors;
          return;  // every job is leased
        }
        crush::v1::ReportProgressRequest progress;
        progress.set_lease_id(lease->lease_id());
        progress.set_sequence(1);
        for (int i = 0; i < settings.samples; ++i) {
          crush::v1::ReportedSample* sample = progress.add_samples();
          sample->mutable_sample()->set_step(100 * (i + 1));
          sample->mutable_sample()->set_time(0.005 * (i + 1));
          sample->set_fracture_count(0);
        }
        progress.set_step(100 * settings.samples);
        crush::v1::ReportResultRequest result;
        result.set_lease_id(lease->lease_id());
        result.set_sequence(2);
        result.set_state(crush::v1::SUCCEEDED);
        result.set_step(100 * settings.samples);
        if (!client.report_progress(progress) || !client.report_result(result))
          ++errors;
        else
          ++done;
      }
    });
  }
  for (std::thread& worker : workers)
    worker.join();
  const double seconds = seconds_since(start);
  // Per job: RUNNING, one per sample, SUCCEEDED.
  const double events = static_cast<double>(done) * (settings.samples + 2);
  const storage::StoreStats stats = store->stats();

  std::ostringstream json;
  json << "{\"benchmark\": \"lease_bench\", \"jobs\": " << settings.jobs
       << ", \"workers\": " << settings.workers << ", \"samples_per_job\": " << settings.samples
       << ", \"jobs_done\": " << done << ", \"errors\": " << errors << ", \"seconds\": " << seconds
       << ", \"jobs_per_second\": " << done / seconds
       << ", \"events_per_second\": " << events / seconds
       << ", \"store_transactions\": " << stats.transactions
       << ", \"store_write_calls\": " << stats.write_calls
       << ", \"store_largest_batch\": " << stats.largest_batch << "}";
  std::cout << json.str() << std::endl;
  if (!settings.out.empty())
    std::ofstream(settings.out) << json.str() << '\n';
  service->drain();
  server.reset();
  service.reset();
  store->close();
  for (const char* suffix : {"", "-wal", "-shm"})
    std::filesystem::remove(database + suffix);
  return errors == 0 && done == settings.jobs ? 0 : 1;
}

// crushd killed with SIGKILL in the middle of a job and started again on the same file: the job
// resumes from its checkpoint and completes, its events have no gap, and its result equals an
// uninterrupted run's. SIGTERM drains and exits cleanly. Runs the real crushd binary.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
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
#include <vector>

#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "crush/scene_io/scene_proto.h"
#include "crush/scene/simulation.h"
#include "crush/v1/crush_service.grpc.pb.h"
#include "service_test_support.h"

// After the engine's headers: httplib.h includes <resolv.h>, whose macro _res breaks Eigen's.
#include <httplib.h>

namespace crush {
namespace {

using namespace std::chrono_literals;

constexpr const char* kScene = test_scenes::kBedScene;

class Crushd {
 public:
  explicit Crushd(const std::string& database) : database_(database) {}
  ~Crushd() { kill_now(); }

  void start() {
    std::filesystem::remove(port_file_);
    pid_ = fork();
    if (pid_ == 0) {
      const std::string db = database_;
      execl(CRUSHD_PATH, CRUSHD_PATH, "serve", "--listen", "127.0.0.1:0", "--db", db.c_str(),
            "--workers", "1", "--port-file", port_file_.c_str(), "--checkpoint-interval", "0.3",
            "--http-listen", "127.0.0.1:0", "--http-port-file", http_port_file_.c_str(),
            static_cast<char*>(nullptr));
      _exit(127);
    }
    for (int i = 0; i < 200 && port() == 0; ++i)
      std::this_thread::sleep_for(25ms);
    ASSERT_GT(port(), 0) << "crushd did not start";
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port()),
                                   grpc::InsecureChannelCredentials());
    stub_ = crush::v1::CrushService::NewStub(channel_);
  }
  int port() const { return read_port(port_file_); }
  int http_port() const { return read_port(http_port_file_); }
  static int read_port(const std::string& path) {
    std::ifstream file(path);
    int port = 0;
    file >> port;
    return port;
  }
  void kill_now() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
      pid_ = -1;
    }
  }
  int terminate() {  // SIGTERM; returns the exit status
    int status = -1;
    ::kill(pid_, SIGTERM);
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  crush::v1::CrushService::Stub& stub() { return *stub_; }
  pid_t pid() const { return pid_; }

 private:
  std::string database_;
  std::string port_file_ = database_ + ".port";
  std::string http_port_file_ = database_ + ".http-port";
  pid_t pid_ = -1;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<crush::v1::CrushService::Stub> stub_;
};

crush::v1::JobState job_state(crush::v1::CrushService::Stub& stub, const std::string& job) {
  crush::v1::GetJobRequest request;
  request.set_name(job);
  crush::v1::Job response;
  grpc::ClientContext context;
  if (!stub.GetJob(&context, request, &response).ok())
    return crush::v1::JOB_STATE_UNSPECIFIED;
  return response.state();
}

TEST(Restart, KilledMidRunTheJobResumesAndEndsAsAnUninterruptedRun) {
  const std::string database =
      (std::filesystem::temp_directory_path() /
       ("crushd-restart-" + std::to_string(std::random_device{}()) + ".sqlite"))
          .string();
  crush::v1::Scene scene;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(kScene, &scene).ok());
  std::string job_name;
  std::string study_name;
  {
    Crushd server(database);
    server.start();
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = scene;
    crush::v1::Study study;
    grpc::ClientContext context;
    ASSERT_TRUE(server.stub().CreateStudy(&context, request, &study).ok());
    study_name = study.name();
    job_name = study.name() + "/jobs/0";
    for (int i = 0; i < 400 && job_state(server.stub(), job_name) != crush::v1::RUNNING; ++i) {
      std::this_thread::sleep_for(10ms);
    }
    ASSERT_EQ(job_state(server.stub(), job_name), crush::v1::RUNNING);
    std::this_thread::sleep_for(1500ms);  // several checkpoints
    ASSERT_EQ(job_state(server.stub(), job_name), crush::v1::RUNNING) << "finished too soon";
    server.kill_now();
  }
  Crushd server(database);
  server.start();
  // Watch from the beginning to the end.
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + 300s);
  crush::v1::WatchStudyRequest watch;
  watch.set_name(study_name);
  auto reader = server.stub().WatchStudy(&context, watch);
  std::vector<crush::v1::Event> events;
  crush::v1::Event event;
  while (reader->Read(&event))
    events.push_back(event);
  ASSERT_TRUE(reader->Finish().ok());
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().state(), crush::v1::SUCCEEDED);
  for (std::size_t i = 0; i < events.size(); ++i) {
    ASSERT_EQ(events[i].sequence(), static_cast<std::int64_t>(i + 1)) << "gap in the events";
  }
  std::set<std::int64_t> sample_steps;  // no sample twice
  int fracture_counts = 0, previous_count = -1;
  for (const auto& e : events) {
    // Issue 11, observed 8: fracture_count events were sent again after a resume.
    if (e.payload_case() == crush::v1::Event::kFractureCount) {
      EXPECT_NE(e.fracture_count(), previous_count)
          << "fracture count repeated, event " << e.sequence();
      previous_count = e.fracture_count();
      ++fracture_counts;
    }
    if (e.has_sample()) {
      EXPECT_TRUE(sample_steps.insert(e.sample().step()).second)
          << "sample of step " << e.sample().step() << " twice, event " << e.sequence();
    }
  }
  EXPECT_GT(fracture_counts, 0);
  // Samples every 200 steps (0.01 s at 5e-5 s), none missing, up to the final one.
  std::vector<std::int64_t> steps(sample_steps.begin(), sample_steps.end());
  for (std::size_t i = 1; i + 1 < steps.size(); ++i) {
    EXPECT_EQ(steps[i] - steps[i - 1], 200) << "missing sample after step " << steps[i - 1];
  }
  // The uninterrupted run, in process.
  Result<scene::SceneSpec> spec = scene::from_proto(scene);
  ASSERT_TRUE(spec.ok());
  auto simulation = scene::Simulation::create(*spec).value();
  ASSERT_TRUE(simulation->run().ok());
  const scene::Progress expected = simulation->current();
  crush::v1::GetSeriesRequest series_request;
  series_request.set_job(job_name);
  series_request.set_page_size(10000);
  crush::v1::GetSeriesResponse series;
  grpc::ClientContext series_context;
  ASSERT_TRUE(server.stub().GetSeries(&series_context, series_request, &series).ok());
  ASSERT_GT(series.samples_size(), 0);
  const auto& last = series.samples(series.samples_size() - 1);
  EXPECT_EQ(last.step(), expected.step);
  EXPECT_EQ(last.fracture_area(), expected.fracture_area);  // bitwise
  EXPECT_EQ(last.fragments(), expected.fragments);
  EXPECT_EQ(last.plate_displacement(), expected.plate_displacement);
  // The stop reason and the inertial number reach the series through the store (schema 4).
  EXPECT_EQ(last.phase(), crush::v1::DONE);
  EXPECT_FALSE(expected.stop_reason.empty());
  EXPECT_EQ(last.stop_reason(), expected.stop_reason);
  EXPECT_EQ(last.has_inertial_number(), !std::isnan(expected.inertial_number));
  if (last.has_inertial_number()) {
    EXPECT_EQ(last.inertial_number(), expected.inertial_number);  // bitwise
  }
  EXPECT_TRUE(last.has_applied_load()) << "the bed is force-controlled";  // schema 7
  EXPECT_FALSE(std::isnan(expected.applied_load));
  if (last.has_applied_load()) {
    EXPECT_EQ(last.applied_load(), expected.applied_load);  // bitwise
  }
  for (int i = 0; i + 1 < series.samples_size(); ++i)
    EXPECT_EQ(series.samples(i).stop_reason(), "") << "only the last sample has a stop reason";
  EXPECT_EQ(server.terminate(), 0);  // SIGTERM: clean exit
  for (const char* suffix : {"", "-wal", "-shm", ".port"}) {
    std::filesystem::remove(database + suffix);
  }
}

crush::v1::Job get_job(crush::v1::CrushService::Stub& stub, const std::string& job) {
  crush::v1::GetJobRequest request;
  request.set_name(job);
  crush::v1::Job response;
  grpc::ClientContext context;
  (void)stub.GetJob(&context, request, &response);  // an empty Job if the call failed
  return response;
}

// Issue 11, observed 1: a scene whose build killed crushd (std::bad_alloc) was picked up again
// on every restart and killed it again (3 of 3). A build that never returns is counted in the
// store; after 3 of them the job is FAILED instead of built again. kill -9 during the build
// stands in for the crash.
TEST(Restart, AJobWhoseBuildKillsTheServerIsFailedAfterThreeAttemptsNotReplayedForever) {
  const std::string database =
      (std::filesystem::temp_directory_path() /
       ("crushd-build-" + std::to_string(std::random_device{}()) + ".sqlite"))
          .string();
  // 50 000 hulls of 20 vertices: seconds of building, well past the kill below.
  constexpr const char* kSlowBuild = R"({
    "grains": {"count": 50000, "vertexCount": 20, "radius": 0.001},
    "container": {"cylinderRadius": 0}, "preparation": {"deposit": false},
    "loading": {"displacementRate": 0.01, "stop": {"strain": 0.5}}})";
  std::string job_name;
  int kills = 0;
  crush::v1::Job job;
  for (int start = 0; start < 7; ++start) {
    Crushd server(database);
    server.start();
    if (start == 0) {
      crush::v1::CreateStudyRequest request;
      ASSERT_TRUE(
          google::protobuf::util::JsonStringToMessage(kSlowBuild, request.mutable_scene()).ok());
      crush::v1::Study study;
      grpc::ClientContext context;
      ASSERT_TRUE(server.stub().CreateStudy(&context, request, &study).ok());
      job_name = study.name() + "/jobs/0";
    }
    std::this_thread::sleep_for(1000ms);  // the worker is building (RUNNING)
    job = get_job(server.stub(), job_name);
    if (job.state() == crush::v1::FAILED) {
      EXPECT_EQ(server.terminate(), 0);
      break;
    }
    ASSERT_EQ(job.state(), crush::v1::RUNNING) << "start " << start << ": " << job.error();
    server.kill_now();
    ++kills;
  }
  EXPECT_EQ(job.state(), crush::v1::FAILED);
  EXPECT_EQ(kills, 3) << "three builds that never returned, then FAILED without a fourth";
  EXPECT_NE(job.error().find("died while building this job 3 times"), std::string::npos)
      << job.error();
  for (const char* suffix : {"", "-wal", "-shm", ".port", ".http-port"})
    std::filesystem::remove(database + suffix);
}

// Issue 11, observed 8: on SIGTERM, 4 of 6 watchers got "Cancelling all calls" instead of the
// documented "reconnect from sequence k". Every watcher, whether it is reading or waiting for
// the next event, must be told where to resume.
// `crushd serve ARGS` that is expected to refuse to start: its exit code and stderr, or
// exited == false (the process killed) if it still ran after 10 s.
struct Refusal {
  bool exited = false;
  int exit_code = -1;
  std::string stderr_text;
};

Refusal refused_serve(const std::vector<std::string>& args) {
  const std::string stderr_file = (std::filesystem::temp_directory_path() /
                                   ("crushd-refusal-" + std::to_string(std::random_device{}())))
                                      .string();
  const pid_t child = fork();
  if (child == 0) {
    const int fd = open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 2);
    std::vector<char*> argv = {const_cast<char*>(CRUSHD_PATH), const_cast<char*>("serve")};
    for (const std::string& arg : args)
      argv.push_back(const_cast<char*>(arg.c_str()));
    argv.push_back(nullptr);
    execv(CRUSHD_PATH, argv.data());
    _exit(127);
  }
  Refusal refusal;
  int status = 0;
  pid_t ended = 0;
  for (int i = 0; i < 400 && ended == 0; ++i) {  // at most 10 s
    ended = waitpid(child, &status, WNOHANG);
    if (ended == 0)
      std::this_thread::sleep_for(25ms);
  }
  if (ended == 0) {
    ::kill(child, SIGKILL);
    waitpid(child, nullptr, 0);
  } else {
    refusal.exited = WIFEXITED(status);
    refusal.exit_code = refusal.exited ? WEXITSTATUS(status) : -1;
  }
  std::ifstream file(stderr_file);
  refusal.stderr_text.assign(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
  std::filesystem::remove(stderr_file);
  return refusal;
}

// A port file that cannot be written used to pass in silence: a client polling for it waited
// for ever. Now the server refuses to go on, naming the flag. (It is written whole, renamed
// into place, so a poller never reads half a number.)
TEST(Serve, APortFileThatCannotBeWrittenStopsTheServerNamingTheFlag) {
  const std::string database =
      (std::filesystem::temp_directory_path() /
       ("crushd-portfile-" + std::to_string(std::random_device{}()) + ".sqlite"))
          .string();
  const Refusal refusal = refused_serve({"--listen", "127.0.0.1:0", "--db", database,
                                         "--port-file", "/nonexistent-dir/crushd.port"});
  ASSERT_TRUE(refusal.exited) << "crushd went on serving";
  EXPECT_EQ(refusal.exit_code, 2);
  EXPECT_NE(refusal.stderr_text.find("--port-file: cannot write /nonexistent-dir/crushd.port"),
            std::string::npos)
      << refusal.stderr_text;
  for (const char* suffix : {"", "-wal", "-shm", ".lock"})
    std::filesystem::remove(database + suffix);
}

TEST(Serve, ASecondServerOnTheSameDatabaseRefusesToStartNamingTheFirst) {
  const std::string database =
      (std::filesystem::temp_directory_path() /
       ("crushd-second-" + std::to_string(std::random_device{}()) + ".sqlite"))
          .string();
  Crushd first(database);
  first.start();
  const Refusal refusal = refused_serve({"--listen", "127.0.0.1:0", "--db", database});
  ASSERT_TRUE(refusal.exited) << "the second crushd did not refuse to start";
  EXPECT_EQ(refusal.exit_code, 2);
  const std::string& message = refusal.stderr_text;
  EXPECT_NE(message.find("in use by another server"), std::string::npos) << message;
  EXPECT_NE(message.find("crushd serve pid " + std::to_string(first.pid())), std::string::npos)
      << "names the holder: " << message;
  {
    grpc::ClientContext context;
    crush::v1::ListStudiesResponse studies;
    EXPECT_TRUE(first.stub().ListStudies(&context, {}, &studies).ok()) << "the first still serves";
  }
  EXPECT_EQ(first.terminate(), 0) << "the first server is untouched and stops cleanly";

  Crushd after(database);  // the lock went with the first server
  after.start();
  EXPECT_EQ(after.terminate(), 0);
}

TEST(Serve, OnSigtermEveryWatcherIsToldToReconnectFromItsLastSequence) {
  const std::string database =
      (std::filesystem::temp_directory_path() /
       ("crushd-watchers-" + std::to_string(std::random_device{}()) + ".sqlite"))
          .string();
  Crushd server(database);
  server.start();
  crush::v1::CreateStudyRequest request;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(kScene, request.mutable_scene()).ok());
  crush::v1::Study study;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(server.stub().CreateStudy(&context, request, &study).ok());
  }
  const std::string job_name = study.name() + "/jobs/0";
  for (int i = 0; i < 400 && job_state(server.stub(), job_name) != crush::v1::RUNNING; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_EQ(job_state(server.stub(), job_name), crush::v1::RUNNING);

  struct Watcher {
    std::thread thread;
    std::atomic<int> events{0};
    std::int64_t last_sequence = 0;
    grpc::Status status;
  };
  constexpr int kWatchers = 8;
  std::vector<std::unique_ptr<Watcher>> watchers;
  const std::string target = "127.0.0.1:" + std::to_string(server.port());
  for (int i = 0; i < kWatchers; ++i) {
    auto watcher = std::make_unique<Watcher>();
    Watcher* w = watcher.get();
    // Half watch the study, half the job; each on its own connection, as separate clients.
    w->thread = std::thread([w, i, &study, &job_name, target] {
      auto channel = grpc::CreateChannel(target, grpc::InsecureChannelCredentials());
      auto stub = crush::v1::CrushService::NewStub(channel);
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + 60s);
      std::unique_ptr<grpc::ClientReader<crush::v1::Event>> reader;
      crush::v1::WatchStudyRequest study_request;
      crush::v1::WatchJobRequest job_request;
      if (i % 2 == 0) {
        study_request.set_name(study.name());
        reader = stub->WatchStudy(&context, study_request);
      } else {
        job_request.set_name(job_name);
        reader = stub->WatchJob(&context, job_request);
      }
      crush::v1::Event event;
      while (reader->Read(&event)) {
        w->last_sequence = event.sequence();
        ++w->events;
      }
      w->status = reader->Finish();
    });
    watchers.push_back(std::move(watcher));
  }
  const auto all_reading = [&] {
    return std::all_of(watchers.begin(), watchers.end(),
                       [](const auto& w) { return w->events.load() > 0; });
  };
  for (int i = 0; i < 500 && !all_reading(); ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(all_reading()) << "every watcher gets the events so far";
  std::this_thread::sleep_for(300ms);  // caught up: most now wait for the next event
  ASSERT_EQ(job_state(server.stub(), job_name), crush::v1::RUNNING) << "finished too soon";
  EXPECT_EQ(server.terminate(), 0);
  for (int i = 0; i < kWatchers; ++i) {
    Watcher& w = *watchers[static_cast<std::size_t>(i)];
    w.thread.join();
    EXPECT_EQ(w.status.error_code(), grpc::StatusCode::UNAVAILABLE)
        << "watcher " << i << ": " << w.status.error_message();
    EXPECT_NE(w.status.error_message().find("reconnect from sequence " +
                                            std::to_string(w.last_sequence)),
              std::string::npos)
        << "watcher " << i << ": " << w.status.error_message();
  }
  for (const char* suffix : {"", "-wal", "-shm", ".port", ".http-port"})
    std::filesystem::remove(database + suffix);
}

// The local runner: a quick scene to files, and a bad scene to exit code 2 naming the field.
TEST(Serve, TheHttpGatewayAnswersAndAnOpenEventStreamEndsOnSigterm) {
  const std::string database =
      (std::filesystem::temp_directory_path() /
       ("crushd-http-" + std::to_string(std::random_device{}()) + ".sqlite"))
          .string();
  Crushd server(database);
  server.start();
  ASSERT_GT(server.http_port(), 0) << "--http-port-file was not written";
  crush::v1::CreateStudyRequest request;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(kScene, request.mutable_scene()).ok());
  crush::v1::Study study;
  grpc::ClientContext context;
  ASSERT_TRUE(server.stub().CreateStudy(&context, request, &study).ok());
  httplib::Client http("127.0.0.1", server.http_port());
  http.set_connection_timeout(5, 0);
  http.set_read_timeout(30, 0);
  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->body.find("\ncrush_queue_length "), std::string::npos) << metrics->body;
  // A stream open on the running study ends when the server drains; crushd exits 0.
  std::atomic<bool> streaming{false};
  std::thread reader([&] {
    httplib::Client events("127.0.0.1", server.http_port());
    events.set_read_timeout(30, 0);
    auto response =
        events.Get(("/v1/" + study.name() + "/events").c_str(), [&](const char*, std::size_t) {
          streaming = true;
          return true;
        });
    EXPECT_TRUE(response) << "the stream ends cleanly: " << httplib::to_string(response.error());
  });
  for (int i = 0; i < 500 && !streaming; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(streaming);
  const auto asked = std::chrono::steady_clock::now();
  EXPECT_EQ(server.terminate(), 0);
  reader.join();
  EXPECT_LT(std::chrono::steady_clock::now() - asked, 15s);
  for (const char* suffix : {"", "-wal", "-shm", ".port", ".http-port"})
    std::filesystem::remove(database + suffix);
}

TEST(LocalRunner, RunsAQuickSceneToItsOutputFilesAndRejectsABadScene) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("crushd-run-" + std::to_string(std::random_device{}()));
  const std::string command = std::string(CRUSHD_PATH) + " run " + CRUSH_SOURCE_DIR +
                              "/scenes/quick/single_grain.json --out " + dir.string() +
                              " --no-progress --no-plots > " + dir.string() + ".log 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0);
  for (const char* file : {"series.csv", "psd.csv", "psd_density.csv", "psd_fits.csv",
                           "fragments.csv", "summary.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / file)) << file;
  }
  std::ifstream summary(dir / "summary.json");
  const std::string text((std::istreambuf_iterator<char>(summary)),
                         std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"stop_reason\": \"strain\""), std::string::npos) << text;
  std::ifstream fragments(dir / "fragments.csv");
  int rows = 0;
  for (std::string line; std::getline(fragments, line);)
    ++rows;
  EXPECT_GT(rows, 3);  // header, the grain and its pieces

  const auto bad = dir.string() + "-bad.json";
  std::ofstream(bad) << R"({"grains": {"vertexCount": 3}, "loading": {"displacementRate": 0.01,
                           "stop": {"strain": 0.5}}})";
  const std::string bad_command = std::string(CRUSHD_PATH) + " run " + bad + " --out " +
                                  dir.string() + " 2> " + dir.string() + ".err";
  const int status = std::system(bad_command.c_str());
  EXPECT_EQ(WEXITSTATUS(status), 2);
  std::ifstream err(dir.string() + ".err");
  const std::string message((std::istreambuf_iterator<char>(err)),
                            std::istreambuf_iterator<char>());
  EXPECT_NE(message.find("grains.vertex_count: must be in [4, 1000], got 3"), std::string::npos)
      << message;
  std::filesystem::remove_all(dir);
  for (const std::string& f : {bad, dir.string() + ".log", dir.string() + ".err"}) {
    std::filesystem::remove(f);
  }
}

// Issue 11, observed 8 / deliver 9: Ctrl-C on `crushd run` wrote no output at all.
TEST(LocalRunner, SigintOrSigtermWritesEverythingSoFarMarkedInterrupted) {
  for (const int signal_number : {SIGINT, SIGTERM}) {
    const auto dir = std::filesystem::temp_directory_path() /
                     ("crushd-interrupt-" + std::to_string(std::random_device{}()));
    const std::string scene = std::string(CRUSH_SOURCE_DIR) + "/scenes/paper/single_grain.json";
    const std::string log = dir.string() + ".log";
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      execl(CRUSHD_PATH, CRUSHD_PATH, "run", scene.c_str(), "--out", dir.c_str(), "--no-progress",
            "--no-plots", static_cast<char*>(nullptr));
      _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // a minute-long run
    ::kill(pid, signal_number);
    int status = 0;
    const auto start = std::chrono::steady_clock::now();
    while (::waitpid(pid, &status, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now() - start > std::chrono::seconds(20)) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &status, 0);
        FAIL() << "crushd run did not end after signal " << signal_number;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_TRUE(WIFEXITED(status)) << "signal " << signal_number << " killed it";
    EXPECT_EQ(WEXITSTATUS(status), 130);
    std::ifstream summary(dir / "summary.json");
    const std::string text((std::istreambuf_iterator<char>(summary)),
                           std::istreambuf_iterator<char>());
    EXPECT_NE(text.find("\"stop_reason\": \"interrupted\""), std::string::npos) << text;
    EXPECT_NE(text.find("\"interrupted\": true"), std::string::npos) << text;
    std::ifstream series(dir / "series.csv");
    int rows = 0;
    for (std::string line; std::getline(series, line);)
      ++rows;
    EXPECT_GT(rows, 2);  // header and the samples so far
    std::filesystem::remove_all(dir);
    std::filesystem::remove(log);
  }
}

// Issue 11, observed 1: the same scene as CreateStudy's RESOURCE_EXHAUSTED, refused at once.
TEST(LocalRunner, AnOverBudgetSceneIsRefusedAtOnceNamingTheField) {
  const auto base = std::filesystem::temp_directory_path() /
                    ("crushd-budget-" + std::to_string(std::random_device{}()));
  const std::string scene = base.string() + ".json";
  std::ofstream(scene) << R"({"grains": {"radius": 1e-6}, "container": {"cylinderRadius": 0.125},
                             "loading": {"displacementRate": 0.01, "stop": {"strain": 0.5}}})";
  const std::string command = std::string(CRUSHD_PATH) + " run " + scene + " --out " +
                              base.string() + " 2> " + base.string() + ".err";
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(command.c_str());
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_EQ(WEXITSTATUS(status), 2);
  std::ifstream err(base.string() + ".err");
  const std::string message((std::istreambuf_iterator<char>(err)),
                            std::istreambuf_iterator<char>());
  EXPECT_NE(message.find("grains.radius"), std::string::npos) << message;
  for (const std::string& f : {scene, base.string() + ".err"})
    std::filesystem::remove(f);
}

}  // namespace
}  // namespace crush

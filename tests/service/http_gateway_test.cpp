// The HTTP gateway end to end: a real job service over a real SQLite file, the gateway on an
// ephemeral loopback port, driven by cpp-httplib's client and by a raw socket that never reads.
#include "http/http_gateway.h"

#include <arpa/inet.h>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <httplib.h>
#include <netinet/in.h>
#include <random>
#include <regex>
#include <sstream>
#include <sys/socket.h>
#include <thread>
#include <unistd.h>

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include "api_convert/api_convert.h"
#include "jobs/job_service.h"
#include "service_test_support.h"
#include "storage/store.h"

namespace crush {
namespace {

using namespace std::chrono_literals;
using google::protobuf::util::MessageDifferencer;

using test_scenes::kFastScene;
using test_scenes::kLongLoadingScene;
using test_scenes::kSlowScene;

template <typename Message>
Message from_json(const std::string& json) {
  Message message;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &message);
  EXPECT_TRUE(status.ok()) << status.message() << " in " << json.substr(0, 200);
  return message;
}

// The message of a JSON error body {"error": {"code", "status", "message"}}.
std::string error_message(const std::string& body) {
  google::protobuf::Struct parsed;
  if (!google::protobuf::util::JsonStringToMessage(body, &parsed).ok())
    return "(not JSON: " + body + ")";
  return parsed.fields().at("error").struct_value().fields().at("message").string_value();
}

// One Server-Sent Event as the wire carries it.
struct SseEvent {
  std::string id, type, data;
};

std::vector<SseEvent> parse_sse(const std::string& text) {
  std::vector<SseEvent> events;
  std::istringstream lines(text);
  SseEvent current;
  for (std::string line; std::getline(lines, line);) {
    if (line.empty()) {
      if (!current.data.empty() || !current.type.empty())
        events.push_back(current);
      current = {};
    } else if (line.rfind("id: ", 0) == 0) {
      current.id = line.substr(4);
    } else if (line.rfind("event: ", 0) == 0) {
      current.type = line.substr(7);
    } else if (line.rfind("data: ", 0) == 0) {
      current.data = line.substr(6);
    }
  }
  return events;
}

class GatewayFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    database_ = (std::filesystem::temp_directory_path() /
                 ("crushd-http-" + std::to_string(std::random_device{}()) + ".sqlite"))
                    .string();
    auto store = storage::Store::open(database_);
    ASSERT_TRUE(store.ok()) << store.error().message;
    store_ = std::move(store).value();
    jobs::ServiceOptions options;
    options.workers = 2;
    auto service = jobs::JobService::start(*store_, options);
    ASSERT_TRUE(service.ok()) << service.error().message;
    service_ = std::move(service).value();
  }
  void TearDown() override {
    if (service_)
      service_->drain();
    gateway_.reset();
    service_.reset();
    store_->close();
    for (const char* suffix : {"", "-wal", "-shm"})
      std::filesystem::remove(database_ + suffix);
  }

  void start_gateway(http::GatewayOptions options = {}) {
    auto gateway = http::Gateway::start(*service_, *store_, options);
    ASSERT_TRUE(gateway.ok()) << gateway.error().message;
    gateway_ = std::move(gateway).value();
  }

  httplib::Client client() {
    httplib::Client c("127.0.0.1", gateway_->port());
    c.set_connection_timeout(5, 0);
    c.set_read_timeout(30, 0);
    return c;
  }

  std::string submit(const char* scene_json, int realizations) {
    crush::v1::CreateStudyRequest request;
    *request.mutable_scene() = from_json<crush::v1::Scene>(scene_json);
    request.set_realizations(realizations);
    Result<jobs::StudyInfo> study = service_->create_study(api_convert::study_request(request));
    EXPECT_TRUE(study.ok()) << study.error().message;
    return "studies/" + study->row.id;
  }

  void wait_until_finished(const std::string& name, std::chrono::seconds limit = 120s) {
    const auto target = service_->watch_target(name);
    ASSERT_TRUE(target.ok());
    const auto until = std::chrono::steady_clock::now() + limit;
    while (!service_->finished(*target)) {
      ASSERT_LT(std::chrono::steady_clock::now(), until) << name << " did not finish";
      std::this_thread::sleep_for(50ms);
    }
  }

  // The whole SSE stream of `path` until the server ends it.
  std::string read_events(const std::string& path, const httplib::Headers& headers = {}) {
    std::string text;
    httplib::Client c = client();
    auto response = c.Get(path.c_str(), headers, [&](const char* data, std::size_t length) {
      text.append(data, length);
      return true;
    });
    EXPECT_TRUE(response) << httplib::to_string(response.error());
    if (response) {
      EXPECT_EQ(response->status, 200) << text;
    }
    return text;
  }

  std::string database_;
  std::unique_ptr<storage::Store> store_;
  std::unique_ptr<jobs::JobService> service_;
  std::unique_ptr<http::Gateway> gateway_;
};

// The value of a sample line "name{labels} value" of the exposition text, or NaN.
double metric_value(const std::string& text, const std::string& name_and_labels) {
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind(name_and_labels + " ", 0) == 0)
      return std::stod(line.substr(name_and_labels.size() + 1));
  }
  return std::nan("");
}

TEST_F(GatewayFixture, MetricsShowTheRunningJobsTheQueueAndTheStoreWithTheCrushPrefix) {
  start_gateway();
  // Two run on the two workers, one waits; none ends by itself while the test looks.
  const std::string slow = submit(kLongLoadingScene, 3);
  const std::string study_id = slow.substr(std::string("studies/").size());
  std::string text;
  std::string loaded_job;
  const auto until = std::chrono::steady_clock::now() + 60s;
  // Wait until a running job (either: they share the cores unevenly) has reported a sample
  // with a force on the plate.
  while (loaded_job.empty()) {
    auto response = client().Get("/metrics");
    ASSERT_TRUE(response);
    ASSERT_EQ(response->status, 200);
    EXPECT_EQ(response->get_header_value("Content-Type"), "text/plain; version=0.0.4");
    text = response->body;
    for (const char* job : {"0", "1"}) {
      const double force = metric_value(
          text, "crush_job_plate_force_newtons{study=\"" + study_id + "\",job=\"" + job + "\"}");
      if (force > 0.0 && loaded_job.empty())
        loaded_job = job;
    }
    if (!loaded_job.empty())
      break;
    ASSERT_LT(std::chrono::steady_clock::now(), until) << text;
    std::this_thread::sleep_for(100ms);
  }
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty() && line[0] != '#') {
      EXPECT_EQ(line.rfind("crush_", 0), 0u) << line;
    }
  }
  const std::string labels = "{study=\"" + study_id + "\",job=\"" + loaded_job + "\"}";
  for (const char* name :
       {"crush_job_progress_ratio", "crush_job_plate_displacement_meters",
        "crush_job_fracture_area_square_meters", "crush_job_fragments",
        "crush_job_steps_per_second", "crush_job_solver_sweeps", "crush_job_solver_residual"}) {
    EXPECT_FALSE(std::isnan(metric_value(text, name + labels))) << name << " missing:\n" << text;
  }
  EXPECT_GT(metric_value(text, "crush_job_fragments" + labels), 0.0);
  EXPECT_GT(metric_value(text, "crush_job_steps_per_second" + labels), 0.0);
  EXPECT_EQ(metric_value(text, "crush_queue_length"), 1.0);
  EXPECT_EQ(metric_value(text, "crush_jobs{state=\"RUNNING\"}"), 2.0);
  EXPECT_EQ(metric_value(text, "crush_jobs{state=\"QUEUED\"}"), 1.0);
  EXPECT_EQ(metric_value(text, "crush_jobs{state=\"SUCCEEDED\"}"), 0.0);
  EXPECT_GT(metric_value(text, "crush_store_write_seconds_count"), 0.0);
  EXPECT_GT(metric_value(text, "crush_store_write_seconds_sum"), 0.0);
  EXPECT_GT(metric_value(text, "crush_store_transactions_total"), 0.0);
  EXPECT_EQ(metric_value(text, "crush_watchers"), 0.0);
  EXPECT_NE(text.find("# TYPE crush_store_write_seconds summary"), std::string::npos);
  ASSERT_TRUE(service_->cancel_study(slow).ok());
  wait_until_finished(slow);
  auto after = client().Get("/metrics");
  ASSERT_TRUE(after);
  EXPECT_TRUE(std::isnan(metric_value(after->body, "crush_job_fragments" + labels)))
      << "a finished job is no longer reported";
  EXPECT_EQ(metric_value(after->body, "crush_jobs{state=\"CANCELLED\"}"), 3.0);
}

TEST_F(GatewayFixture, JsonRoutesAnswerInTheProto3JsonMappingAndErrorsNameTheField) {
  start_gateway();
  const std::string study = submit(kFastScene, 2);
  wait_until_finished(study);
  httplib::Client c = client();

  auto got = c.Get(("/v1/" + study).c_str());
  ASSERT_TRUE(got);
  ASSERT_EQ(got->status, 200) << got->body;
  EXPECT_EQ(got->get_header_value("Content-Type"), "application/json");
  EXPECT_NE(got->body.find("\"jobsSucceeded\":2"), std::string::npos) << "lowerCamelCase names";
  EXPECT_TRUE(MessageDifferencer::Equals(from_json<crush::v1::Study>(got->body),
                                         api_convert::study_message(*service_->get_study(study))));

  auto listed = c.Get("/v1/studies?pageSize=10&stateFilter=SUCCEEDED");
  ASSERT_TRUE(listed);
  ASSERT_EQ(listed->status, 200) << listed->body;
  EXPECT_EQ(from_json<crush::v1::ListStudiesResponse>(listed->body).studies_size(), 1);

  auto jobs = c.Get(("/v1/" + study + "/jobs").c_str());
  ASSERT_TRUE(jobs);
  EXPECT_EQ(from_json<crush::v1::ListJobsResponse>(jobs->body).jobs_size(), 2);

  auto series = c.Get(("/v1/" + study + "/jobs/1/series").c_str());
  ASSERT_TRUE(series);
  ASSERT_EQ(series->status, 200) << series->body;
  crush::v1::GetSeriesRequest series_request;
  series_request.set_job(study + "/jobs/1");
  const auto expected_series =
      api_convert::converted(service_->get_series(api_convert::series_query(series_request)),
                             api_convert::series_page_message);
  const auto served_series = from_json<crush::v1::GetSeriesResponse>(series->body);
  EXPECT_GT(served_series.samples_size(), 10);
  EXPECT_TRUE(MessageDifferencer::Equals(served_series, *expected_series));
  // The proto3 JSON mapping names the schema-4 fields in lowerCamelCase.
  EXPECT_NE(series->body.find("\"inertialNumber\":"), std::string::npos);
  EXPECT_NE(series->body.find("\"stopReason\":"), std::string::npos);
  auto paged = c.Get(("/v1/" + study + "/jobs/1/series?pageSize=5").c_str());
  ASSERT_TRUE(paged);
  const auto first_page = from_json<crush::v1::GetSeriesResponse>(paged->body);
  EXPECT_EQ(first_page.samples_size(), 5);
  EXPECT_FALSE(first_page.next_page_token().empty());

  auto fragments = c.Get(("/v1/" + study + "/jobs/0/fragments").c_str());
  ASSERT_TRUE(fragments);
  EXPECT_GT(from_json<crush::v1::GetFragmentsResponse>(fragments->body).fragments_size(), 1);

  auto distribution = c.Get(("/v1/" + study + "/distribution?height=0.029").c_str());
  ASSERT_TRUE(distribution);
  ASSERT_EQ(distribution->status, 200) << distribution->body;
  crush::v1::GetDistributionRequest distribution_request;
  distribution_request.set_name(study);
  distribution_request.set_plate_height(0.029);
  EXPECT_TRUE(MessageDifferencer::ApproximatelyEquals(
      from_json<crush::v1::Distribution>(distribution->body),
      *api_convert::converted(
          service_->get_distribution(api_convert::distribution_query(distribution_request)),
          api_convert::distribution_message)));
  EXPECT_EQ(from_json<crush::v1::Distribution>(distribution->body).realizations(), 2);

  // GetCollapse: repeated plate heights as a comma-separated list (or the key repeated).
  crush::v1::GetCollapseRequest collapse_request;
  collapse_request.set_name(study);
  collapse_request.add_plate_heights(0.036);
  collapse_request.add_plate_heights(0.029);
  const auto expected_collapse =
      api_convert::converted(service_->get_collapse(api_convert::collapse_query(collapse_request)),
                             api_convert::collapse_message);
  ASSERT_TRUE(expected_collapse.ok()) << expected_collapse.error().message;
  for (const char* query : {"heights=0.036,0.029", "heights=0.036&heights=0.029"}) {
    auto collapse = c.Get(("/v1/" + study + "/collapse?" + query).c_str());
    ASSERT_TRUE(collapse);
    ASSERT_EQ(collapse->status, 200) << collapse->body;
    const auto served = from_json<crush::v1::Collapse>(collapse->body);
    EXPECT_EQ(served.targets_size(), 2) << query;
    EXPECT_TRUE(MessageDifferencer::ApproximatelyEquals(served, *expected_collapse)) << query;
  }
  auto every_height = c.Get(("/v1/" + study + "/jobs/0/collapse").c_str());
  ASSERT_TRUE(every_height);
  ASSERT_EQ(every_height->status, 200) << every_height->body;
  EXPECT_EQ(from_json<crush::v1::Collapse>(every_height->body).targets_size(), 3);

  struct Refusal {
    std::string path;
    int status;
    std::string message_part;
  };
  const std::vector<Refusal> refusals = {
      {"/v1/studies/000000000000", 404, "000000000000"},
      {"/v1/" + study + "/distribution?height=-1", 400, "plate_height: must be > 0 m"},
      {"/v1/" + study + "/distribution", 400, "plate_height (m) or plate_load (N)"},
      {"/v1/" + study + "/distribution?heigth=0.03", 400, "heigth"},
      {"/v1/" + study + "/distribution?load=20000", 404, "no PSD snapshot at a plate load"},
      {"/v1/" + study + "/collapse?heights=0.03,low", 400, "plate_heights"},
      {"/v1/" + study + "/collapse?heights=0.036,-1", 400, "plate_heights[1]: must be > 0 m"},
      {"/v1/studies?pageSize=many", 400, "query: (page_size): invalid value \"many\""},
      {"/v1/studies?pageSize=5000", 400, "page_size: must be in [0, 1000]"},
      {"/v1/" + study + "/jobs/7/series", 404, "7"},
  };
  for (const Refusal& refusal : refusals) {
    auto response = c.Get(refusal.path.c_str());
    ASSERT_TRUE(response) << refusal.path;
    EXPECT_EQ(response->status, refusal.status) << refusal.path << ": " << response->body;
    EXPECT_EQ(response->get_header_value("Content-Type"), "application/json");
    EXPECT_NE(error_message(response->body).find(refusal.message_part), std::string::npos)
        << refusal.path << ": " << response->body;
    EXPECT_NE(response->body.find("\"error\""), std::string::npos) << response->body;
  }
  auto unknown = c.Get("/v2/nothing");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);
}

TEST_F(GatewayFixture, EventsAreWatchStudysEventsAndResumeFromLastEventId) {
  start_gateway();
  const std::string study = submit(kFastScene, 2);
  // Read live, while the jobs run, to the end of the study.
  const std::string text = read_events("/v1/" + study + "/events");
  const std::vector<SseEvent> events = parse_sse(text);
  ASSERT_GE(events.size(), 3u) << text;
  EXPECT_EQ(events.back().type, "end") << "a finished study's stream ends with an end event";
  const auto target = service_->watch_target(study);
  const auto stored_rows = service_->events_after(*target, 0, 100000);
  ASSERT_TRUE(stored_rows.ok());
  const auto stored = api_convert::events(*stored_rows);
  ASSERT_TRUE(stored.ok());
  ASSERT_EQ(events.size(), stored->size() + 1) << "every event once, then end";
  for (std::size_t i = 0; i < stored->size(); ++i) {
    EXPECT_EQ(events[i].id, std::to_string(i + 1)) << "gap-free sequence";
    MessageDifferencer differencer;  // EQUIVALENT: a plate force of -0 is not "set" in JSON
    differencer.set_message_field_comparison(MessageDifferencer::EQUIVALENT);
    std::string differences;
    differencer.ReportDifferencesToString(&differences);
    EXPECT_TRUE(differencer.Compare(from_json<crush::v1::Event>(events[i].data), (*stored)[i]))
        << differences;
  }
  EXPECT_EQ(from_json<crush::v1::Event>(events[stored->size() - 1].data).state(),
            crush::v1::SUCCEEDED);

  // Resuming from k gives exactly the events after k, by header or by query parameter.
  const std::size_t k = stored->size() / 2;
  for (const auto& [path, headers] : std::vector<std::pair<std::string, httplib::Headers>>{
           {"/v1/" + study + "/events", {{"Last-Event-ID", std::to_string(k)}}},
           {"/v1/" + study + "/events?after=" + std::to_string(k), {}}}) {
    const std::vector<SseEvent> resumed = parse_sse(read_events(path, headers));
    ASSERT_EQ(resumed.size(), stored->size() - k + 1) << path;
    EXPECT_EQ(resumed.front().id, std::to_string(k + 1)) << path;
    EXPECT_EQ(resumed[resumed.size() - 2].id, std::to_string(stored->size())) << path;
  }

  // One job's events only.
  const std::vector<SseEvent> job_events =
      parse_sse(read_events("/v1/" + study + "/jobs/1/events"));
  ASSERT_GE(job_events.size(), 2u);
  for (std::size_t i = 0; i + 1 < job_events.size(); ++i) {
    EXPECT_EQ(from_json<crush::v1::Event>(job_events[i].data).job(), study + "/jobs/1");
  }

  httplib::Client c = client();
  auto bad = c.Get(("/v1/" + study + "/events").c_str(), {{"Last-Event-ID", "-3"}});
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_EQ(error_message(bad->body), "Last-Event-ID: must be an event sequence number >= 0");
  auto missing = c.Get("/v1/studies/000000000000/events");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
}

TEST_F(GatewayFixture, AJobsParaViewSnapshotsAreKeptAndServedUnderTheSeriesFileNames) {
  start_gateway();
  std::string scene = kFastScene;
  scene.replace(scene.find("\"seriesInterval\""), 0, "\"snapshotInterval\": 0.1, ");
  const std::string study = submit(scene.c_str(), 1);
  wait_until_finished(study);
  ASSERT_EQ(service_->get_study(study)->state, storage::JobState::kSucceeded);
  httplib::Client c = client();
  const std::string base = "/v1/" + study + "/jobs/0/snapshots";
  auto listing = c.Get(base.c_str());
  ASSERT_TRUE(listing);
  ASSERT_EQ(listing->status, 200) << listing->body;
  google::protobuf::Struct parsed;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(listing->body, &parsed).ok());
  const auto& snapshots = parsed.fields().at("snapshots").list_value();
  // The run lasts about 0.51 s of simulated time: snapshots at 0, 0.1, ..., 0.5.
  ASSERT_EQ(snapshots.values_size(), 6) << listing->body;
  auto series = c.Get((base + "/series.pvd").c_str());
  ASSERT_TRUE(series);
  ASSERT_EQ(series->status, 200);
  double previous_time = -1.0;
  for (const auto& value : snapshots.values()) {
    const auto& fields = value.struct_value().fields();
    const double time = fields.at("time").number_value();
    EXPECT_GT(time, previous_time);
    previous_time = time;
    for (const char* part : {"grains", "contacts"}) {
      const std::string file = fields.at(part).string_value();
      EXPECT_NE(series->body.find("file=\"" + file + "\""), std::string::npos) << file;
      auto document = c.Get((base + "/" + file).c_str());
      ASSERT_TRUE(document);
      ASSERT_EQ(document->status, 200) << file;
      EXPECT_EQ(document->body.rfind("<?xml", 0), 0u);
      EXPECT_NE(document->body.find("<VTKFile type=\"PolyData\""), std::string::npos);
      if (std::string(part) == "grains") {
        EXPECT_NE(document->body.find("Name=\"principal_stresses\""), std::string::npos);
        EXPECT_EQ(document->body.find("NumberOfPolys=\"0\""), std::string::npos) << file;
      } else {
        EXPECT_NE(document->body.find("Name=\"normal_force\""), std::string::npos);
      }
    }
  }
  auto missing = c.Get((base + "/grains_000006.vtp").c_str());
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  EXPECT_EQ(error_message(missing->body),
            "snapshot: " + study + "/jobs/0 has 6 snapshots (indices from 0), not 6")
      << missing->body;
  auto no_job = c.Get(("/v1/" + study + "/jobs/9/snapshots").c_str());
  ASSERT_TRUE(no_job);
  EXPECT_EQ(no_job->status, 404);
}

TEST_F(GatewayFixture, AStalledEventReaderHoldsUpNoJobAndNoOtherClientAndIsDropped) {
  http::GatewayOptions options;
  options.write_timeout_seconds = 4;
  options.max_event_streams = 2;
  start_gateway(options);
  // A finished study whose replay is far more than any socket buffer holds: its own events
  // and 20 000 more samples appended to its log (8 MB of SSE).
  const std::string big = submit(kFastScene, 1);
  wait_until_finished(big);
  {
    crush::v1::Event sample;
    sample.set_job(big + "/jobs/0");
    sample.mutable_sample()->set_plate_force(123.0);
    std::vector<storage::EventRow> rows(20000);
    for (storage::EventRow& row : rows) {
      row.study_id = big.substr(std::string("studies/").size());
      row.job_id = "0";
      row.kind = static_cast<int>(crush::v1::Event::kSample);
      row.payload = sample.SerializeAsString();
    }
    ASSERT_TRUE(store_->append_events(std::move(rows)).ok());
  }

  // The stalled reader: a tiny receive buffer, a request, and never a read.
  const int stalled = ::socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(stalled, 0);
  const int small = 2048;
  ::setsockopt(stalled, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(gateway_->port()));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::connect(stalled, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
  const std::string request = "GET /v1/" + big + "/events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  ASSERT_EQ(::send(stalled, request.data(), request.size(), 0),
            static_cast<ssize_t>(request.size()));

  // The stream opens and stalls: it is still open after more than the write timeout.
  const auto opened = std::chrono::steady_clock::now() + 10s;
  while (service_->status().watchers != 1)
    ASSERT_LT(std::chrono::steady_clock::now(), opened) << "the stalled stream did not open";

  // Meanwhile a new study runs to the end, its live stream is read, and every scrape answers.
  const auto started = std::chrono::steady_clock::now();
  const std::string fast = submit(kFastScene, 2);
  const std::vector<SseEvent> live = parse_sse(read_events("/v1/" + fast + "/events"));
  ASSERT_FALSE(live.empty());
  EXPECT_EQ(live.back().type, "end");
  EXPECT_EQ(service_->get_study(fast)->state, storage::JobState::kSucceeded);
  EXPECT_LT(std::chrono::steady_clock::now() - started, 60s);
  for (int scrape = 0; scrape < 5; ++scrape) {
    const auto asked = std::chrono::steady_clock::now();
    auto response = client().Get("/metrics");
    ASSERT_TRUE(response);
    EXPECT_EQ(response->status, 200);
    EXPECT_LT(std::chrono::steady_clock::now() - asked, 1s);
  }
  // The live stream's handler leaves the count a moment after its client read "end"; on a
  // loaded machine that moment is visible here (a clean-clone CI run saw 2).
  const auto live_gone = std::chrono::steady_clock::now() + 2s;
  while (service_->status().watchers > 1 && std::chrono::steady_clock::now() < live_gone)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(service_->status().watchers, 1) << "the replay fit in the socket buffers: no stall";
  // The stalled stream's writes time out and it is dropped: no watcher is left.
  const auto until = std::chrono::steady_clock::now() + 20s;
  while (service_->status().watchers != 0) {
    ASSERT_LT(std::chrono::steady_clock::now(), until) << "the stalled stream was not dropped";
    std::this_thread::sleep_for(100ms);
  }
  ::close(stalled);
}

TEST_F(GatewayFixture, EventStreamsBeyondTheLimitAreRefusedWith503) {
  http::GatewayOptions options;
  options.max_event_streams = 1;
  start_gateway(options);
  const std::string slow = submit(kSlowScene, 1);
  std::atomic<bool> first_open{false};
  std::thread first([&] {
    httplib::Client c = client();
    auto response = c.Get(("/v1/" + slow + "/events").c_str(), [&](const char*, std::size_t) {
      first_open = true;
      return true;
    });
    EXPECT_TRUE(response) << "the first stream ends with its study";
  });
  const auto until = std::chrono::steady_clock::now() + 20s;
  while (!first_open)
    ASSERT_LT(std::chrono::steady_clock::now(), until);
  auto second = client().Get(("/v1/" + slow + "/events").c_str());
  ASSERT_TRUE(second);
  EXPECT_EQ(second->status, 503);
  EXPECT_EQ(error_message(second->body), "events: at most 1 event streams at once; retry later");
  EXPECT_EQ(second->get_header_value("Retry-After"), "5");
  ASSERT_TRUE(service_->cancel_study(slow).ok());
  first.join();  // the first stream ends with the study
}

TEST_F(GatewayFixture, WithATokenEveryRouteNeedsTheBearerToken) {
  http::GatewayOptions options;
  options.bearer_token = "s3cret-token";
  start_gateway(options);
  httplib::Client c = client();
  for (const char* path : {"/metrics", "/v1/studies", "/v1/studies/x/events"}) {
    auto none = c.Get(path);
    ASSERT_TRUE(none);
    EXPECT_EQ(none->status, 401) << path;
    EXPECT_EQ(none->get_header_value("WWW-Authenticate"), "Bearer");
    auto wrong = c.Get(path, {{"Authorization", "Bearer not-it"}});
    ASSERT_TRUE(wrong);
    EXPECT_EQ(wrong->status, 401) << path;
    EXPECT_EQ(error_message(wrong->body), "invalid bearer token");
    EXPECT_EQ(wrong->body.find("s3cret"), std::string::npos) << "the token is never echoed";
  }
  auto right = c.Get("/metrics", {{"Authorization", "bearer s3cret-token"}});
  ASSERT_TRUE(right);
  EXPECT_EQ(right->status, 200);
}

TEST_F(GatewayFixture, TheLivePagesFilesAreServedWithoutTheTokenAndNothingElseIs) {
  http::GatewayOptions options;
  options.bearer_token = "s3cret-token";
  start_gateway(options);
  httplib::Client c = client();
  const std::pair<const char*, const char*> files[] = {
      {"/", "text/html; charset=utf-8"},
      {"/web/index.html", "text/html; charset=utf-8"},
      {"/web/app.js", "text/javascript; charset=utf-8"},
      {"/web/style.css", "text/css; charset=utf-8"}};
  for (const auto& [path, type] : files) {
    auto page = c.Get(path);
    ASSERT_TRUE(page);
    EXPECT_EQ(page->status, 200) << path;
    EXPECT_EQ(page->get_header_value("Content-Type"), type) << path;
    EXPECT_EQ(page->get_header_value("Content-Security-Policy").rfind("default-src 'self'", 0), 0u);
    EXPECT_GT(page->body.size(), 500u) << path;
  }
  EXPECT_NE(c.Get("/")->body.find("<script src=\"/web/app.js\">"), std::string::npos);
  // Only those exact paths: the regular expressions of the routes match nothing else.
  for (const char* path : {"/web/appXjs", "/web/", "/web/../metrics", "/index.html", "/v1/"}) {
    auto other = c.Get(path);
    ASSERT_TRUE(other);
    EXPECT_EQ(other->status, 401) << path;
  }
}

TEST_F(GatewayFixture, OverTlsTheGatewayServesHttpsOnly) {
  const std::string certificate = database_ + ".crt", key = database_ + ".key";
  ASSERT_TRUE(test_scenes::make_self_signed_certificate(certificate, key)) << "openssl failed";
  http::GatewayOptions options;
  options.tls_certificate_file = certificate;
  options.tls_key_file = key;
  start_gateway(options);
  httplib::SSLClient secure("localhost", gateway_->port());
  secure.set_ca_cert_path(certificate.c_str());
  secure.enable_server_certificate_verification(true);
  secure.set_connection_timeout(5, 0);
  auto response = secure.Get("/metrics");
  ASSERT_TRUE(response) << httplib::to_string(response.error());
  EXPECT_EQ(response->status, 200);
  auto plaintext = client().Get("/metrics");
  EXPECT_FALSE(plaintext && plaintext->status == 200);
  std::filesystem::remove(certificate);
  std::filesystem::remove(key);
}

TEST_F(GatewayFixture, ANonLoopbackAddressNeedsTlsAndATokenAndBadAddressesAreNamed) {
  http::GatewayOptions options;
  options.listen_address = "0.0.0.0:0";
  auto refused = http::Gateway::start(*service_, *store_, options);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(refused.error().message.find("http-listen: 0.0.0.0:0 is not a loopback address"),
            std::string::npos);
  options.insecure = true;
  EXPECT_TRUE(http::Gateway::start(*service_, *store_, options).ok());
  for (const char* bad : {"127.0.0.1", "127.0.0.1:99999", "127.0.0.1:x", ":80"}) {
    options.listen_address = bad;
    auto result = http::Gateway::start(*service_, *store_, options);
    ASSERT_FALSE(result.ok()) << bad;
    EXPECT_NE(result.error().message.find("http-listen: must be host:port"), std::string::npos)
        << result.error().message;
  }
}

}  // namespace
}  // namespace crush

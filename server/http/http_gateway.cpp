#include "http/http_gateway.h"

// clang-format off
// Before httplib.h: it includes <resolv.h>, whose macro _res breaks Eigen's headers (this one
// brings in the engine's).
#include "crush/output/vtk_snapshot.h"
// clang-format on

#include <charconv>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <httplib.h>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <utility>

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>

#include "access/access.h"
#include "api_convert/api_convert.h"
#include "http/metrics.h"
#include "http/web_files.h"

namespace crush::http {
namespace {

namespace convert = crush::api_convert;

// The HTTP status of each kind of error (Google's mapping of the gRPC codes), and the gRPC
// code's name that the JSON error carries.
std::pair<int, const char*> http_status(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument:
    case ErrorCode::kDegenerate:
      return {400, "INVALID_ARGUMENT"};
    case ErrorCode::kNotFound:
      return {404, "NOT_FOUND"};
    case ErrorCode::kFailedPrecondition:
      return {400, "FAILED_PRECONDITION"};
    case ErrorCode::kResourceExhausted:
      return {429, "RESOURCE_EXHAUSTED"};
    case ErrorCode::kInternal:
      return {500, "INTERNAL"};
  }
  return {500, "UNKNOWN"};
}

// The Content-Type of one of the page's files, by its extension.
const char* content_type_of(std::string_view path) {
  if (path.ends_with(".html"))
    return "text/html; charset=utf-8";
  if (path.ends_with(".js"))
    return "text/javascript; charset=utf-8";
  if (path.ends_with(".css"))
    return "text/css; charset=utf-8";
  return "application/octet-stream";
}

std::string json_of(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;  // a dashboard reads 0 as 0, not as absent
  std::string json;
  if (!google::protobuf::util::MessageToJsonString(message, &json, options).ok())
    return "{}";
  return json;
}

void send_error(httplib::Response& response, int status, const std::string& status_name,
                const std::string& message) {
  google::protobuf::Struct error;
  auto& fields = *error.mutable_fields();
  fields["code"].set_number_value(status);
  fields["status"].set_string_value(status_name);
  fields["message"].set_string_value(message);
  google::protobuf::Struct body;
  *(*body.mutable_fields())["error"].mutable_struct_value() = error;
  response.status = status;
  response.set_content(json_of(body), "application/json");
}

void send_error(httplib::Response& response, const Error& error) {
  const auto [status, name] = http_status(error.code);
  send_error(response, status, name, error.message);
}

// The request message from the query string: each parameter is a field in its JSON name
// (`aliases` renames short ones), parsed by protobuf, so a bad name or value is refused with
// protobuf's message naming it.
template <typename Request>
Result<Request> request_from_query(const httplib::Request& http_request,
                                   const std::map<std::string, std::string>& aliases = {},
                                   const std::set<std::string>& lists = {}) {
  google::protobuf::Struct query;
  for (const auto& [key, value] : http_request.params) {
    const auto alias = aliases.find(key);
    const std::string field = alias == aliases.end() ? key : alias->second;
    google::protobuf::Value& slot = (*query.mutable_fields())[field];
    if (!lists.count(field)) {
      slot.set_string_value(value);
      continue;
    }
    std::stringstream items(value);  // a repeated field: comma-separated, or the key repeated
    for (std::string item; std::getline(items, item, ',');)
      slot.mutable_list_value()->add_values()->set_string_value(item);
  }
  std::string json;
  if (!google::protobuf::util::MessageToJsonString(query, &json).ok())
    return Error::invalid_argument("query: not readable as the request's fields");
  Request request;
  const auto parsed = google::protobuf::util::JsonStringToMessage(json, &request);
  if (!parsed.ok()) {
    return Error::invalid_argument("query: " + std::string(parsed.message()));
  }
  return request;
}

std::string study_name(const httplib::Request& request) {
  return "studies/" + request.matches[1].str();
}
std::string job_name(const httplib::Request& request) {
  return study_name(request) + "/jobs/" + request.matches[2].str();
}

struct HostPort {
  std::string host;
  int port = 0;
};

Result<HostPort> parse_listen(const std::string& address) {
  const std::size_t colon = address.rfind(':');
  const auto refuse = [&] {
    return Error::invalid_argument(
        "http-listen: must be host:port with a port in [0, 65535], got '" + address + "'");
  };
  if (colon == std::string::npos || colon == 0)
    return refuse();
  std::string host = address.substr(0, colon);
  if (host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  int port = -1;
  const char* begin = address.data() + colon + 1;
  const char* end = address.data() + address.size();
  const auto [stop, error] = std::from_chars(begin, end, port);
  if (error != std::errc() || stop != end || port < 0 || port > 65535)
    return refuse();
  return HostPort{host, port};
}

}  // namespace

class Gateway::Impl {
 public:
  Impl(jobs::JobService& service, storage::Store& store, GatewayOptions options,
       std::unique_ptr<httplib::Server> server)
      : service_(service), store_(store), options_(std::move(options)), server_(std::move(server)) {
    server_->new_task_queue = [threads = options_.max_event_streams + 8] {
      return new httplib::ThreadPool(static_cast<std::size_t>(threads));
    };
    server_->set_write_timeout(options_.write_timeout_seconds, 0);
    server_->set_read_timeout(5, 0);
    server_->set_keep_alive_timeout(2);
    authenticate_every_route();
    add_web_routes();
    add_routes();
  }

  httplib::Server& server() { return *server_; }

  void stop() {
    if (stopping_.exchange(true))
      return;
    {
      std::lock_guard lock(streams_mutex_);
      for (auto& [id, stream] : streams_)
        stream->nudge();
    }
    // Let the streams finish their responses (a clean end, not a reset connection) before the
    // sockets close; a stalled one is given 2 s at most.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (std::chrono::steady_clock::now() < until) {
      {
        std::lock_guard lock(streams_mutex_);
        if (streams_.empty())
          break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    server_->stop();
  }

 private:
  // One SSE stream: the next events are read from the store after each write, or when the job
  // service announces new ones (nudge, called from a worker thread: it only sets a flag).
  struct Stream {
    jobs::JobService::WatchTarget target;
    std::int64_t last_sent = 0;
    std::uint64_t subscription = 0;
    std::mutex mutex;
    std::condition_variable wake;
    bool nudged = false;
    void nudge() {
      {
        std::lock_guard lock(mutex);
        nudged = true;
      }
      wake.notify_all();
    }
  };

  // The live page: "/" is index.html, and every file is also at /web/<file>. Its files hold no
  // data, only code that asks the /v1/ routes (with the user's token), so they are served
  // without a token: a browser must load the page before the user can type one in.
  void add_web_routes() {
    for (const EmbeddedFile& file : web_files()) {
      const std::string path = "/web/" + std::string(file.path);
      std::vector<std::string> paths = {path};
      if (file.path == "index.html")
        paths.push_back("/");
      for (const std::string& route : paths) {
        public_paths_.insert(route);
        std::string pattern;  // the path as a regular expression: escape its dots
        for (const char c : route)
          pattern += c == '.' ? std::string("\\.") : std::string(1, c);
        server_->Get(pattern, [file](const httplib::Request&, httplib::Response& response) {
          response.set_header("Cache-Control", "no-cache");
          response.set_header("X-Content-Type-Options", "nosniff");
          response.set_header("Content-Security-Policy",
                              "default-src 'self'; frame-ancestors 'none'; base-uri 'none'");
          response.set_content(file.bytes.data(), file.bytes.size(), content_type_of(file.path));
        });
      }
    }
  }

  void authenticate_every_route() {
    if (!options_.bearer_token)
      return;
    server_->set_pre_routing_handler(
        [this](const httplib::Request& request, httplib::Response& response) {
          if (public_paths_.contains(request.path))
            return httplib::Server::HandlerResponse::Unhandled;
          const std::string header = request.get_header_value("Authorization");
          const std::optional<std::string> refusal = access::bearer_refusal(
              request.has_header("Authorization") ? std::optional<std::string_view>(header)
                                                  : std::nullopt,
              *options_.bearer_token);
          if (!refusal)
            return httplib::Server::HandlerResponse::Unhandled;
          response.set_header("WWW-Authenticate", "Bearer");
          send_error(response, 401, "UNAUTHENTICATED", *refusal);
          return httplib::Server::HandlerResponse::Handled;
        });
  }

  // A JSON route: the handler turns the HTTP request into a Result<message>.
  template <typename Handler>
  void json_route(const std::string& pattern, Handler handler) {
    server_->Get(pattern, [handler](const httplib::Request& request, httplib::Response& response) {
      auto result = handler(request);
      if (!result) {
        send_error(response, result.error());
        return;
      }
      response.set_content(json_of(*result), "application/json");
    });
  }

  void add_routes() {
    server_->Get("/metrics", [this](const httplib::Request&, httplib::Response& response) {
      Result<std::string> text = metrics_text(service_, store_);
      if (!text) {
        send_error(response, text.error());
        return;
      }
      response.set_content(*text, "text/plain; version=0.0.4");
    });
    const std::string study = "/v1/studies/([^/]+)";
    const std::string job = study + "/jobs/([^/]+)";
    json_route("/v1/studies", [this](const httplib::Request& r) -> Result<v1::ListStudiesResponse> {
      Result<v1::ListStudiesRequest> request = request_from_query<v1::ListStudiesRequest>(r);
      if (!request)
        return request.error();
      return convert::converted(service_.list_studies(convert::study_list_query(*request)),
                                convert::study_page_message);
    });
    json_route(study, [this](const httplib::Request& r) {
      return convert::converted(service_.get_study(study_name(r)), convert::study_message);
    });
    json_route(study + "/jobs", [this](const httplib::Request& r) -> Result<v1::ListJobsResponse> {
      Result<v1::ListJobsRequest> request = request_from_query<v1::ListJobsRequest>(r);
      if (!request)
        return request.error();
      request->set_parent(study_name(r));
      return convert::converted(service_.list_jobs(convert::job_list_query(*request)),
                                convert::job_list_message);
    });
    json_route(job, [this](const httplib::Request& r) {
      return convert::converted(service_.get_job(job_name(r)), convert::job_message);
    });
    json_route(job + "/series", [this](const httplib::Request& r) -> Result<v1::GetSeriesResponse> {
      Result<v1::GetSeriesRequest> request = request_from_query<v1::GetSeriesRequest>(r);
      if (!request)
        return request.error();
      request->set_job(job_name(r));
      return convert::converted(service_.get_series(convert::series_query(*request)),
                                convert::series_page_message);
    });
    json_route(
        job + "/fragments", [this](const httplib::Request& r) -> Result<v1::GetFragmentsResponse> {
          Result<v1::GetFragmentsRequest> request = request_from_query<v1::GetFragmentsRequest>(r);
          if (!request)
            return request.error();
          request->set_job(job_name(r));
          return convert::converted(service_.get_fragments(convert::fragment_query(*request)),
                                    convert::fragment_page_message);
        });
    const auto distribution = [this](const std::string& name,
                                     const httplib::Request& r) -> Result<v1::Distribution> {
      Result<v1::GetDistributionRequest> request = request_from_query<v1::GetDistributionRequest>(
          r, {{"height", "plateHeight"}, {"load", "plateLoad"}});
      if (!request)
        return request.error();
      request->set_name(name);
      return convert::converted(service_.get_distribution(convert::distribution_query(*request)),
                                convert::distribution_message);
    };
    json_route(study + "/distribution", [distribution](const httplib::Request& r) {
      return distribution(study_name(r), r);
    });
    json_route(job + "/distribution",
               [distribution](const httplib::Request& r) { return distribution(job_name(r), r); });
    const auto collapse = [this](const std::string& name,
                                 const httplib::Request& r) -> Result<v1::Collapse> {
      Result<v1::GetCollapseRequest> request = request_from_query<v1::GetCollapseRequest>(
          r, {{"heights", "plateHeights"}}, {"plateHeights"});
      if (!request)
        return request.error();
      request->set_name(name);
      return convert::converted(service_.get_collapse(convert::collapse_query(*request)),
                                convert::collapse_message);
    };
    json_route(study + "/collapse",
               [collapse](const httplib::Request& r) { return collapse(study_name(r), r); });
    json_route(job + "/collapse",
               [collapse](const httplib::Request& r) { return collapse(job_name(r), r); });
    add_snapshot_routes(job);
    server_->Get(study + "/events", [this](const httplib::Request& r, httplib::Response& response) {
      events(study_name(r), r, response);
    });
    server_->Get(job + "/events", [this](const httplib::Request& r, httplib::Response& response) {
      events(job_name(r), r, response);
    });
  }

  // A job's ParaView snapshots: the listing (JSON), the series and each snapshot's documents
  // under the file names the series refers to, so that the files saved side by side open.
  void add_snapshot_routes(const std::string& job) {
    server_->Get(job + "/snapshots", [this](const httplib::Request& r, httplib::Response& res) {
      Result<std::vector<storage::VtkSnapshotRow>> index = service_.vtk_snapshot_index(job_name(r));
      if (!index)
        return send_error(res, index.error());
      google::protobuf::Struct listing;
      auto& snapshots = *(*listing.mutable_fields())["snapshots"].mutable_list_value();
      for (const storage::VtkSnapshotRow& row : *index) {
        google::protobuf::Struct entry;
        auto& fields = *entry.mutable_fields();
        fields["index"].set_number_value(row.index);
        fields["step"].set_number_value(static_cast<double>(row.step));
        fields["time"].set_number_value(row.time);
        fields["grains"].set_string_value(output::grains_file_name(row.index));
        fields["contacts"].set_string_value(output::contacts_file_name(row.index));
        *snapshots.add_values()->mutable_struct_value() = entry;
      }
      (*listing.mutable_fields())["series"].set_string_value("series.pvd");
      res.set_content(json_of(listing), "application/json");
    });
    server_->Get(job + "/snapshots/series.pvd", [this](const httplib::Request& r,
                                                       httplib::Response& res) {
      Result<std::vector<storage::VtkSnapshotRow>> index = service_.vtk_snapshot_index(job_name(r));
      if (!index)
        return send_error(res, index.error());
      std::vector<double> times;
      for (const storage::VtkSnapshotRow& row : *index)
        times.push_back(row.time);
      res.set_content(output::pvd_series(times), "application/xml");
    });
    server_->Get(job + "/snapshots/(grains|contacts)_([0-9]{6})\\.vtp",
                 [this](const httplib::Request& r, httplib::Response& res) {
                   Result<storage::VtkSnapshotRow> snapshot =
                       service_.vtk_snapshot(job_name(r), std::stoi(r.matches[4].str()));
                   if (!snapshot)
                     return send_error(res, snapshot.error());
                   res.set_content(
                       r.matches[3] == "grains" ? snapshot->grains_vtp : snapshot->contacts_vtp,
                       "application/xml");
                 });
  }

  // GET .../events: checks the target and the resume point, then streams.
  void events(const std::string& name, const httplib::Request& request,
              httplib::Response& response) {
    std::string after_text = "0";
    const char* after_field = "after";
    if (request.has_header("Last-Event-ID")) {
      after_text = request.get_header_value("Last-Event-ID");
      after_field = "Last-Event-ID";
    } else if (request.has_param("after")) {
      after_text = request.get_param_value("after");
    }
    std::int64_t after = -1;
    const char* end = after_text.data() + after_text.size();
    if (const auto [stop, error] = std::from_chars(after_text.data(), end, after);
        error != std::errc() || stop != end || after < 0) {
      send_error(response, Error::invalid_argument(std::string(after_field) +
                                                   ": must be an event sequence number >= 0"));
      return;
    }
    Result<jobs::JobService::WatchTarget> target = service_.watch_target(name);
    if (!target) {
      send_error(response, target.error());
      return;
    }
    if (streams_open_.fetch_add(1) >= options_.max_event_streams) {
      streams_open_.fetch_sub(1);
      response.set_header("Retry-After", "5");
      send_error(response, 503, "UNAVAILABLE",
                 "events: at most " + std::to_string(options_.max_event_streams) +
                     " event streams at once; retry later");
      return;
    }
    auto stream = std::make_shared<Stream>();
    stream->target = *target;
    stream->last_sent = after;
    std::uint64_t id = 0;
    {
      std::lock_guard lock(streams_mutex_);
      id = next_stream_++;
      streams_[id] = stream;
    }
    stream->subscription =
        service_.subscribe(target->study_id, [weak = std::weak_ptr<Stream>(stream)] {
          if (auto live = weak.lock())
            live->nudge();
        });
    response.set_header("Cache-Control", "no-cache");
    response.set_header("X-Accel-Buffering", "no");
    response.set_chunked_content_provider(
        "text/event-stream",
        [this, stream](std::size_t, httplib::DataSink& sink) { return pump(*stream, sink); },
        [this, stream, id](bool) {
          service_.unsubscribe(stream->subscription);
          {
            std::lock_guard lock(streams_mutex_);
            streams_.erase(id);
          }
          streams_open_.fetch_sub(1);
        });
  }

  // One round of a stream: send what the store has after last_sent, or end it, or wait for a
  // nudge (sending a keep-alive comment when none comes). False drops the connection.
  bool pump(Stream& stream, httplib::DataSink& sink) {
    if (stopping_) {
      sink.done();
      return true;
    }
    {
      std::lock_guard lock(stream.mutex);
      stream.nudged = false;  // what is announced from now on is read below or wakes the wait
    }
    const bool finished_before_read = service_.finished(stream.target);
    Result<std::vector<storage::EventRow>> rows =
        service_.events_after(stream.target, stream.last_sent, 64);
    Result<std::vector<v1::Event>> events =
        rows ? convert::events(*rows) : Result<std::vector<v1::Event>>(rows.error());
    if (!events) {
      const std::string text = "event: error\ndata: " + events.error().message + "\n\n";
      if (!sink.write(text.data(), text.size()))
        return false;
      sink.done();
      return true;
    }
    if (!events->empty()) {
      for (const v1::Event& event : *events) {
        const std::string text =
            "id: " + std::to_string(event.sequence()) + "\ndata: " + json_of(event) + "\n\n";
        if (!sink.write(text.data(), text.size()))
          return false;  // the client is gone or stalled past the write timeout
        stream.last_sent = event.sequence();
      }
      return true;
    }
    if (finished_before_read) {
      const std::string text = "event: end\ndata: {}\n\n";
      if (!sink.write(text.data(), text.size()))
        return false;
      sink.done();
      return true;
    }
    if (service_.draining()) {  // the client reconnects with Last-Event-ID after a restart
      sink.done();
      return true;
    }
    std::unique_lock lock(stream.mutex);
    const bool nudged = stream.wake.wait_for(lock, std::chrono::seconds(options_.keepalive_seconds),
                                             [&] { return stream.nudged || stopping_.load(); });
    lock.unlock();
    if (!nudged) {
      const std::string comment = ": keep-alive\n\n";
      return sink.write(comment.data(), comment.size());
    }
    return true;
  }

  jobs::JobService& service_;
  storage::Store& store_;
  GatewayOptions options_;
  std::unique_ptr<httplib::Server> server_;
  std::atomic<bool> stopping_{false};
  std::atomic<int> streams_open_{0};
  std::mutex streams_mutex_;
  std::uint64_t next_stream_ = 1;
  std::map<std::uint64_t, std::shared_ptr<Stream>> streams_;
  std::set<std::string> public_paths_;  // the page's files, served without a token
};

Result<std::unique_ptr<Gateway>> Gateway::start(jobs::JobService& service, storage::Store& store,
                                                const GatewayOptions& options) {
  Result<HostPort> address = parse_listen(options.listen_address);
  if (!address)
    return address.error();
  const bool tls = options.tls_certificate_file || options.tls_key_file;
  if (!access::is_loopback_address(options.listen_address) && !(tls && options.bearer_token) &&
      !options.insecure) {
    return Error{ErrorCode::kFailedPrecondition,
                 "http-listen: " + options.listen_address +
                     " is not a loopback address; serving it needs TLS (--tls-cert, --tls-key) "
                     "and a token (--token-file), or --insecure to accept the risk"};
  }
  if (options.max_event_streams < 1 || options.write_timeout_seconds < 1 ||
      options.keepalive_seconds < 1) {
    return Error::invalid_argument(
        "http: max_event_streams, write_timeout_seconds and keepalive_seconds must be >= 1");
  }
  std::unique_ptr<httplib::Server> server;
  if (tls) {
    if (!options.tls_certificate_file || !options.tls_key_file)
      return Error::invalid_argument("tls: both --tls-cert and --tls-key are required");
    auto secure = std::make_unique<httplib::SSLServer>(options.tls_certificate_file->c_str(),
                                                       options.tls_key_file->c_str());
    if (!secure->is_valid()) {
      return Error::invalid_argument("tls: cannot load the certificate " +
                                     *options.tls_certificate_file + " and key " +
                                     *options.tls_key_file);
    }
    server = std::move(secure);
  } else {
    server = std::make_unique<httplib::Server>();
  }
  std::unique_ptr<Gateway> gateway(new Gateway());
  gateway->impl_ = std::make_unique<Impl>(service, store, options, std::move(server));
  httplib::Server& http = gateway->impl_->server();
  if (address->port == 0) {
    gateway->port_ = http.bind_to_any_port(address->host);
  } else if (http.bind_to_port(address->host, address->port)) {
    gateway->port_ = address->port;
  }
  if (gateway->port_ <= 0)
    return Error::invalid_argument("http-listen: cannot bind " + options.listen_address);
  gateway->thread_ = std::thread([&http] { http.listen_after_bind(); });
  // httplib's stop() does nothing before the accept loop runs: wait for it, so that a stop()
  // right after start() cannot leave the loop blocked in accept().
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!http.is_running()) {
    if (std::chrono::steady_clock::now() > until) {
      gateway->stop();
      return Error::internal("http-listen: the server did not start on " + options.listen_address);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return gateway;
}

void Gateway::stop() {
  if (impl_)
    impl_->stop();
  if (thread_.joinable())
    thread_.join();
}

Gateway::~Gateway() {
  stop();
}

}  // namespace crush::http

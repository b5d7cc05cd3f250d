#include "client/commands.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <ostream>

#include "client/exit_code.h"
#include "client/plot.h"
#include "client/scene_overrides.h"
#include "client/watch.h"

namespace crush::client {
namespace {

namespace v1 = crush::v1;

int usage(const std::string& message, const Io& io) {
  return report({grpc::StatusCode::INVALID_ARGUMENT, message}, io.err);
}

// Checks that name is of the kind the command takes; reports a usage error otherwise.
bool check_name(const std::string& name, bool study_ok, bool job_ok, const Io& io) {
  const NameKind kind = classify_name(name);
  if ((kind == NameKind::kStudy && study_ok) || (kind == NameKind::kJob && job_ok))
    return true;
  const char* expected = study_ok && job_ok ? "a study (studies/S) or job (studies/S/jobs/J)"
                         : study_ok         ? "a study (studies/S)"
                                            : "a job (studies/S/jobs/J)";
  usage("'" + name + "' is not " + std::string(expected) + " name", io);
  return false;
}

int exit_code_for_final(v1::JobState state, int jobs_failed) {
  if (state == v1::FAILED || jobs_failed > 0)
    return kExitFailed;
  if (state == v1::CANCELLED)
    return kExitCancelled;
  return kExitOk;
}

// After the stream ended: the final state decides the exit code.
int finish_watch(Client& client, const std::string& name, const Io& io) {
  v1::JobState state = v1::JOB_STATE_UNSPECIFIED;
  int jobs_failed = 0;
  std::string summary;
  if (classify_name(name) == NameKind::kStudy) {
    v1::Study study;
    if (grpc::Status status = client.get_study(name, &study); !status.ok())
      return report(status, io.err);
    state = study.state();
    jobs_failed = study.jobs_failed();
    summary = name + " " + job_state_name(state) + ": " + std::to_string(study.job_count()) +
              " jobs, " + std::to_string(study.jobs_succeeded()) + " succeeded, " +
              std::to_string(study.jobs_failed()) + " failed, " +
              std::to_string(study.jobs_cancelled()) + " cancelled";
  } else {
    v1::Job job;
    if (grpc::Status status = client.get_job(name, &job); !status.ok())
      return report(status, io.err);
    state = job.state();
    summary = name + " " + job_state_name(state) +
              (job.error().empty() ? std::string() : ": " + job.error());
  }
  if (!is_final(state)) {
    return report({grpc::StatusCode::UNKNOWN,
                   "the event stream of " + name + " ended while it is " + job_state_name(state)},
                  io.err);
  }
  const int code = exit_code_for_final(state, jobs_failed);
  if (code != kExitOk) {
    io.err << "crush: " << summary << '\n';
  } else if (io.progress_on_terminal) {
    io.err << summary << '\n';
  }
  return code;
}

std::string upper(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return text;
}

}  // namespace

std::string expand_name(const std::string& name) {
  if (!name.empty() && name.find('/') == std::string::npos)
    return "studies/" + name;
  return name;
}

grpc::Status parse_sweep(const std::string& text, v1::Sweep* sweep) {
  const std::size_t equals = text.find('=');
  const grpc::Status invalid{grpc::StatusCode::INVALID_ARGUMENT,
                             "--sweep expects FIELD=V1,V2,... (e.g. material.grainFriction=0.2,"
                             "0.4), got '" +
                                 text + "'"};
  if (equals == std::string::npos || equals == 0)
    return invalid;
  sweep->Clear();
  sweep->set_field(text.substr(0, equals));
  const std::string_view values = std::string_view(text).substr(equals + 1);
  for (std::size_t begin = 0; begin <= values.size();) {
    std::size_t comma = values.find(',', begin);
    if (comma == std::string_view::npos)
      comma = values.size();
    const std::string_view item = values.substr(begin, comma - begin);
    double value = 0;
    const auto [end, error] = std::from_chars(item.data(), item.data() + item.size(), value);
    if (item.empty() || error != std::errc() || end != item.data() + item.size())
      return invalid;
    sweep->add_values(value);
    begin = comma + 1;
  }
  return grpc::Status::OK;
}

int submit(Client& client, const SubmitArgs& args, const Io& io,
           const WatchSettings& watch_settings) {
  v1::CreateStudyRequest request;
  if (grpc::Status status = load_scene(args.scene_path, args.overrides, request.mutable_scene());
      !status.ok())
    return report(status, io.err);
  if (args.seed)
    request.mutable_scene()->set_seed(*args.seed);
  if (args.realizations)
    request.set_realizations(*args.realizations);
  if (!args.sweep.empty()) {
    if (grpc::Status status = parse_sweep(args.sweep, request.mutable_sweep()); !status.ok())
      return report(status, io.err);
    v1::Scene probe = request.scene();  // the sweep field must exist and take a number
    const std::string first_value = format_number(request.sweep().values(0), true);
    if (grpc::Status status = set_scene_field(request.sweep().field(), first_value, &probe);
        !status.ok())
      return report(status, io.err);
  }
  request.set_request_id(args.request_id);
  v1::Study study;
  if (grpc::Status status = client.create_study(request, &study); !status.ok())
    return report(status, io.err);
  io.out << study.name() << std::endl;
  if (!args.watch)
    return kExitOk;
  return watch(client, {study.name(), 0, false}, io, watch_settings);
}

int watch(Client& client, const WatchArgs& args, const Io& io,
          const WatchSettings& watch_settings) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, true, io))
    return kExitUsage;
  int job_count = 1;
  if (classify_name(name) == NameKind::kStudy) {
    v1::Study study;  // fails fast (NOT_FOUND, UNAVAILABLE) before the stream
    if (grpc::Status status = client.get_study(name, &study); !status.ok())
      return report(status, io.err);
    job_count = study.job_count();
  } else {
    v1::Job job;
    if (grpc::Status status = client.get_job(name, &job); !status.ok())
      return report(status, io.err);
  }
  ProgressDisplay display(io.err, job_count, io.terminal_width);
  WatchSettings settings = watch_settings;
  settings.after_sequence = args.after_sequence;
  const bool draw = io.progress_on_terminal && !args.jsonl;
  const grpc::Status status = client.watch(name, settings, [&](const v1::Event& event) {
    if (args.jsonl) {
      io.out << event_json(event) << std::endl;
    } else if (draw) {
      display.on_event(event);
    } else {
      io.out << event_line(event) << std::endl;
    }
  });
  if (draw)
    display.finish();
  if (!status.ok())
    return report(status, io.err);
  return finish_watch(client, name, io);
}

int list(Client& client, const ListArgs& args, const Io& io) {
  v1::JobState state = v1::JOB_STATE_UNSPECIFIED;
  if (!args.state.empty() &&
      (!v1::JobState_Parse(upper(args.state), &state) || state == v1::JOB_STATE_UNSPECIFIED)) {
    return usage("unknown state '" + args.state +
                     "' (QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLING, CANCELLED)",
                 io);
  }
  if (args.page_size < 0)
    return usage("--page-size must be positive", io);
  v1::ListStudiesResponse studies;
  if (grpc::Status status = client.list_studies(state, args.page_size, &studies); !status.ok())
    return report(status, io.err);
  write_studies(studies, args.format, io.out);
  return kExitOk;
}

int show(Client& client, const NameArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, true, io))
    return kExitUsage;
  if (classify_name(name) == NameKind::kJob) {
    v1::Job job;
    if (grpc::Status status = client.get_job(name, &job); !status.ok())
      return report(status, io.err);
    write_job(job, args.format, io.out);
    return kExitOk;
  }
  v1::Study study;
  if (grpc::Status status = client.get_study(name, &study); !status.ok())
    return report(status, io.err);
  v1::ListJobsResponse jobs;
  if (grpc::Status status = client.list_jobs(name, &jobs); !status.ok())
    return report(status, io.err);
  write_study(study, jobs, args.format, io.out);
  return kExitOk;
}

int cancel(Client& client, const NameArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, false, io))
    return kExitUsage;
  v1::Study study;
  if (grpc::Status status = client.cancel_study(name, &study); !status.ok())
    return report(status, io.err);
  io.out << study.name() << ' ' << job_state_name(study.state()) << '\n';
  return kExitOk;
}

int remove(Client& client, const NameArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, false, io))
    return kExitUsage;
  if (grpc::Status status = client.delete_study(name); !status.ok())
    return report(status, io.err);
  io.out << "deleted " << name << '\n';
  return kExitOk;
}

int series(Client& client, const NameArgs& args, const Io& io) {
  if (!check_name(args.name, false, true, io))
    return kExitUsage;
  v1::GetSeriesResponse response;
  if (grpc::Status status = client.get_series(args.name, &response); !status.ok())
    return report(status, io.err);
  write_series(response, args.format, io.out);
  return kExitOk;
}

int fragments(Client& client, const NameArgs& args, const Io& io) {
  if (!check_name(args.name, false, true, io))
    return kExitUsage;
  v1::GetFragmentsResponse response;
  if (grpc::Status status = client.get_fragments(args.name, &response); !status.ok())
    return report(status, io.err);
  write_fragments(response, args.format, io.out);
  return kExitOk;
}

namespace {

// The request for psd and plot: exactly one of height and load.
bool distribution_request(const std::string& name, const std::optional<double>& height,
                          const std::optional<double>& load,
                          const std::optional<double>& sweep_value, int bins, const Io& io,
                          v1::GetDistributionRequest* request) {
  if (height.has_value() == load.has_value()) {
    usage("give exactly one of --height M and --load N", io);
    return false;
  }
  request->set_name(name);
  if (height)
    request->set_plate_height(*height);
  if (load)
    request->set_plate_load(*load);
  if (sweep_value)
    request->set_sweep_value(*sweep_value);
  request->set_bins(bins);
  return true;
}

}  // namespace

int collapse(Client& client, const CollapseArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, true, io))
    return kExitUsage;
  v1::GetCollapseRequest request;
  request.set_name(name);
  request.mutable_plate_heights()->Add(args.heights.begin(), args.heights.end());
  if (args.sweep_value)
    request.set_sweep_value(*args.sweep_value);
  v1::Collapse answer;
  if (grpc::Status status = client.get_collapse(request, &answer); !status.ok())
    return report(status, io.err);
  write_collapse(answer, args.format, io.out);
  return kExitOk;
}

int psd(Client& client, const DistributionArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, true, io))
    return kExitUsage;
  v1::GetDistributionRequest request;
  if (!distribution_request(name, args.height, args.load, args.sweep_value, args.bins, io,
                            &request))
    return kExitUsage;
  v1::Distribution distribution;
  if (grpc::Status status = client.get_distribution(request, &distribution); !status.ok())
    return report(status, io.err);
  write_distribution(distribution, args.format, io.out);
  return kExitOk;
}

namespace {

v1::GetNetworkRequest network_request(const std::string& name, const NetworkArgs& args) {
  v1::GetNetworkRequest request;
  request.set_name(name);
  request.set_plate_load(args.load);
  request.set_bins(args.bins);
  if (args.sweep_value)
    request.set_sweep_value(*args.sweep_value);
  return request;
}

}  // namespace

int anisotropy(Client& client, const NetworkArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, true, io))
    return kExitUsage;
  v1::Anisotropy answer;
  if (grpc::Status status = client.get_anisotropy(network_request(name, args), &answer);
      !status.ok())
    return report(status, io.err);
  write_anisotropy(answer, args.format, io.out);
  return kExitOk;
}

int coordination(Client& client, const NetworkArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, true, io))
    return kExitUsage;
  v1::Coordination answer;
  if (grpc::Status status = client.get_coordination(network_request(name, args), &answer);
      !status.ok())
    return report(status, io.err);
  write_coordination(answer, args.format, io.out);
  return kExitOk;
}

int plot(Client& client, const PlotArgs& args, const Io& io) {
  const std::string name = expand_name(args.name);
  if (!check_name(name, true, true, io))
    return kExitUsage;
  const PlotFiles files = PlotFiles::for_png(args.out_png);
  if (!args.height && !args.load) {
    if (args.density)
      return usage("plot --density needs --height M or --load N (the density of a PSD)", io);
    if (classify_name(name) != NameKind::kJob)
      return usage("plot of a study needs --height M or --load N (the series is per job)", io);
    v1::GetSeriesResponse response;
    if (grpc::Status status = client.get_series(name, &response); !status.ok())
      return report(status, io.err);
    return report(plot_series(response, name + ": force and fracture area", files), io.err);
  }
  v1::GetDistributionRequest request;
  if (!distribution_request(name, args.height, args.load, args.sweep_value, 0, io, &request))
    return kExitUsage;
  v1::Distribution distribution;
  if (grpc::Status status = client.get_distribution(request, &distribution); !status.ok())
    return report(status, io.err);
  // The title: the scene, and the snapshot (its target and where it was actually taken).
  std::string scene_name = name;
  v1::Study study;
  if (client.get_study("studies/" + name.substr(8, name.find('/', 8) - 8), &study).ok() &&
      !study.scene().name().empty())
    scene_name = study.scene().name().size() <= 50 ? study.scene().name()
                                                   : study.scene().name().substr(0, 47) + "...";
  std::string at = args.height ? "h = " + format_number(*args.height, false) + " m"
                               : "F = " + format_number(*args.load, false) + " N";
  if (distribution.snapshots_size() > 0) {
    const v1::SnapshotUsed& s = distribution.snapshots(0);
    at = (s.trigger() == "height" ? "h " : "F ") + format_number(s.target(), false) +
         (s.trigger() == "height" ? " m" : " N");
    if (distribution.snapshots_size() == 1) {
      at += " (taken at h " + format_number(s.plate_height(), false) + " m, F " +
            format_number(s.plate_force() / 1000.0, false) + " kN, step " +
            std::to_string(s.step()) + ")";
    }
  }
  const std::string sweep = distribution.sweep_field().empty()
                                ? std::string()
                                : ", " + distribution.sweep_field() + " = " +
                                      format_number(distribution.sweep_value(), false);
  const std::string title = scene_name + ": PSD at " + at + sweep + " (" +
                            std::to_string(distribution.realizations()) + " realizations)";
  return report(plot_distribution(distribution, title, files,
                                  args.density ? PsdPicture::kNumberDensity
                                               : PsdPicture::kCumulativeVolume),
                io.err);
}

}  // namespace crush::client

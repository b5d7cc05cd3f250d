// The commands of `crush`, one function each: check the arguments, build the request, call
// crushd, format the answer. Each returns the process exit code (client/exit_code.h) and
// prints errors as one `crush: <message>` line on io.err.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "client/client.h"
#include "client/format.h"

namespace crush::client {

struct Io {
  std::ostream& out;
  std::ostream& err;
  bool progress_on_terminal = false;  // watch: redraw one progress line on err
  int terminal_width = 80;
};

struct SubmitArgs {
  std::string scene_path;
  std::optional<int> realizations;     // absent: the server's default (1)
  std::optional<std::uint64_t> seed;   // overrides scene.seed, the first realization's seed
  std::vector<std::string> overrides;  // FIELD=VALUE
  std::string sweep;                   // FIELD=V1,V2,...; empty: none
  std::string request_id;
  bool watch = false;
};

struct WatchArgs {
  std::string name;  // studies/S or studies/S/jobs/J
  std::int64_t after_sequence = 0;
  // One JSON event per line on stdout, on a terminal too; otherwise a progress display on a
  // terminal and one text line per event elsewhere.
  bool jsonl = false;
};

struct ListArgs {
  std::string state;  // a JobState name, case-insensitive; empty: all
  int page_size = 0;  // 0: the server's default
  OutputFormat format = OutputFormat::kTable;
};

struct NameArgs {
  std::string name;
  OutputFormat format = OutputFormat::kTable;
};

struct DistributionArgs {
  std::string name;                   // a study (aggregated) or a job
  std::optional<double> height;       // m
  std::optional<double> load;         // N
  int bins = 0;                       // 0: the server's default (20)
  std::optional<double> sweep_value;  // of a study with a sweep: whose realizations to pool
  OutputFormat format = OutputFormat::kTable;
};

struct CollapseArgs {
  std::string name;                  // a study (pooled) or a job
  std::vector<double> heights;       // m; empty: every recorded height target
  std::optional<double> sweep_value;
  OutputFormat format = OutputFormat::kTable;
};

struct NetworkArgs {
  std::string name;   // a study (over its realizations) or a job
  double load = 0.0;  // N
  int bins = 0;       // 0: the server's default (18 zenith bins, 10 size bins)
  std::optional<double> sweep_value;
  OutputFormat format = OutputFormat::kTable;
};

struct PlotArgs {
  std::string name;
  std::string out_png;
  std::optional<double> height;  // m; with load absent too: the series plot of a job
  std::optional<double> load;    // N
  std::optional<double> sweep_value;
  bool density = false;  // the number density on log-log axes, not the CVF
};

int submit(Client& client, const SubmitArgs& args, const Io& io,
           const WatchSettings& watch_settings = {});
// 0 when the study or job SUCCEEDED, 1 when a job FAILED, 3 when CANCELLED.
int watch(Client& client, const WatchArgs& args, const Io& io,
          const WatchSettings& watch_settings = {});
int list(Client& client, const ListArgs& args, const Io& io);
int show(Client& client, const NameArgs& args, const Io& io);
int cancel(Client& client, const NameArgs& args, const Io& io);
int remove(Client& client, const NameArgs& args, const Io& io);
int series(Client& client, const NameArgs& args, const Io& io);
int fragments(Client& client, const NameArgs& args, const Io& io);
int psd(Client& client, const DistributionArgs& args, const Io& io);
int collapse(Client& client, const CollapseArgs& args, const Io& io);
int anisotropy(Client& client, const NetworkArgs& args, const Io& io);
int coordination(Client& client, const NetworkArgs& args, const Io& io);
int plot(Client& client, const PlotArgs& args, const Io& io);

// A bare study id S stands for studies/S; other names are kept as they are.
std::string expand_name(const std::string& name);

// FIELD=V1,V2,... into a Sweep; INVALID_ARGUMENT otherwise (the field is checked by crushd).
grpc::Status parse_sweep(const std::string& text, crush::v1::Sweep* sweep);

}  // namespace crush::client

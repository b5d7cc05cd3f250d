#include "client/cli.h"

#include <iostream>
#include <string>
#include <sys/ioctl.h>
#include <tuple>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include "client/commands.h"
#include "client/connection.h"
#include "client/exit_code.h"

namespace crush::client {
namespace {

const char* const kFormats[] = {"table", "csv", "json"};

std::string footer() {
  return std::string(
             "Environment:\n"
             "  CRUSH_SERVER  default of --server (else ") +
         kDefaultServer +
         ")\n"
         "  CRUSH_TOKEN   default of --token\n\n" +
         exit_code_help();
}

int terminal_width() {
  winsize size{};
  if (ioctl(STDERR_FILENO, TIOCGWINSZ, &size) == 0 && size.ws_col > 0)
    return size.ws_col;
  return 80;
}

void add_format_option(CLI::App* command, std::string* format) {
  command->add_option("--format", *format, "table, csv or json")
      ->check(CLI::IsMember({kFormats[0], kFormats[1], kFormats[2]}))
      ->capture_default_str();
}

OutputFormat output_format(const std::string& name) {
  return parse_output_format(name).value_or(OutputFormat::kTable);
}

}  // namespace

int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err) {
  CLI::App app{"crush: submit crushing studies to crushd and follow their progress and results"};
  app.require_subcommand(1);
  app.fallthrough();  // global options may follow the command
  app.footer(footer());
  app.option_defaults()->always_capture_default();
  app.set_version_flag("--version", std::string("crush ") + CRUSH_VERSION);

  GlobalFlags flags;
  app.add_option("--server", flags.server, "crushd address host:port (env CRUSH_SERVER)");
  app.add_option("--token", flags.token, "bearer token (env CRUSH_TOKEN)");
  app.add_option("--tls-ca", flags.tls_ca_path,
                 "root certificate (PEM) for TLS; without it the channel is insecure");
  app.add_option("--timeout", flags.timeout_seconds, "deadline of each unary call, s")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();

  SubmitArgs submit_args;
  CLI::App* submit_command = app.add_subcommand("submit", "create a study from a scene file");
  submit_command->add_option("scene", submit_args.scene_path, "scene file (JSON of crush.v1.Scene)")
      ->required();
  submit_command
      ->add_option("--realizations", submit_args.realizations,
                   "realizations, seeds scene.seed, scene.seed + 1, ... (default 1)")
      ->check(CLI::Range(1, 1000));
  submit_command->add_option("--seed", submit_args.seed, "override scene.seed");
  submit_command
      ->add_option("--set", submit_args.overrides,
                   "FIELD=VALUE override by JSON path, e.g. material.grainFriction=0.4")
      ->allow_extra_args(false);  // one FIELD=VALUE per --set, so SCENE may follow
  submit_command->add_option("--sweep", submit_args.sweep,
                             "FIELD=V1,V2,...: one job per value and seed");
  submit_command->add_option("--request-id", submit_args.request_id,
                             "idempotency key: a repeated id returns the study it created");
  submit_command->add_flag("--watch", submit_args.watch, "then watch the study");

  WatchArgs watch_args;
  CLI::App* watch_command =
      app.add_subcommand("watch", "follow the events of a study or job until it ends");
  watch_command->add_option("name", watch_args.name, "studies/S or studies/S/jobs/J")->required();
  watch_command->add_option("--after", watch_args.after_sequence,
                            "only events after this sequence number");
  std::string watch_format = "text";
  watch_command
      ->add_option("--format", watch_format,
                   "text: a progress bar per job on a terminal, one line per event elsewhere; "
                   "jsonl: one JSON event per line")
      ->check(CLI::IsMember({"text", "jsonl"}));

  ListArgs list_args;
  std::string list_format = "table";
  CLI::App* list_command = app.add_subcommand("list", "list studies");
  list_command->add_option("--state", list_args.state, "only studies in this state");
  list_command->add_option("--page-size", list_args.page_size, "studies per request")
      ->check(CLI::Range(1, 1000));
  add_format_option(list_command, &list_format);

  NameArgs show_args;
  std::string show_format = "table";
  CLI::App* show_command = app.add_subcommand("show", "a study with its jobs, or one job");
  show_command->add_option("name", show_args.name, "studies/S or studies/S/jobs/J")->required();
  add_format_option(show_command, &show_format);

  NameArgs cancel_args;
  CLI::App* cancel_command = app.add_subcommand("cancel", "cancel the unfinished jobs of a study");
  cancel_command->add_option("name", cancel_args.name, "studies/S")->required();

  NameArgs delete_args;
  CLI::App* delete_command =
      app.add_subcommand("delete", "delete a finished study and everything stored for it");
  delete_command->add_option("name", delete_args.name, "studies/S")->required();

  NameArgs series_args;
  std::string series_format = "table";
  CLI::App* series_command =
      app.add_subcommand("series", "the series of a job (t, u_z, h, F, A, fragments, ...)");
  series_command->add_option("job", series_args.name, "studies/S/jobs/J")->required();
  add_format_option(series_command, &series_format);

  DistributionArgs psd_args;
  std::string psd_format = "table";
  CLI::App* psd_command = app.add_subcommand(
      "psd", "particle size distribution of a job, or of a study over its realizations");
  psd_command->add_option("name", psd_args.name, "studies/S or studies/S/jobs/J")->required();
  CLI::Option* psd_height =
      psd_command->add_option("--height", psd_args.height, "at this plate height, m");
  CLI::Option* psd_load = psd_command->add_option("--load", psd_args.load, "at this load, N");
  psd_height->excludes(psd_load);
  psd_command->add_option("--bins", psd_args.bins, "log bins of the densities (default 20)")
      ->check(CLI::Range(2, 200));
  psd_command->add_option("--sweep-value", psd_args.sweep_value,
                          "of a study with a sweep: pool the realizations of this value "
                          "(required with more than one value)");
  add_format_option(psd_command, &psd_format);

  CollapseArgs collapse_args;
  std::string collapse_format = "table";
  CLI::App* collapse_command = app.add_subcommand(
      "collapse",
      "data collapse of the PSDs over plate heights: gamma pooled and per realization");
  collapse_command->add_option("name", collapse_args.name, "studies/S or studies/S/jobs/J")
      ->required();
  collapse_command
      ->add_option("--heights", collapse_args.heights,
                   "plate heights, m, each choosing the snapshot at or just below it (default: "
                   "every recorded outputs.psdHeights target)")
      ->delimiter(',');
  collapse_command->add_option("--sweep-value", collapse_args.sweep_value,
                               "of a study with a sweep: pool the realizations of this value "
                               "(required with more than one value)");
  add_format_option(collapse_command, &collapse_format);

  NetworkArgs anisotropy_args;
  std::string anisotropy_format = "table";
  CLI::App* anisotropy_command = app.add_subcommand(
      "anisotropy",
      "contact-force anisotropy <f_n>*(phi) at a load, of a job or over a study's realizations");
  NetworkArgs coordination_args;
  std::string coordination_format = "table";
  CLI::App* coordination_command = app.add_subcommand(
      "coordination",
      "mean coordination number against d/d_max at a load, with its exponential fit");
  for (auto [command, args, format] :
       {std::tuple{anisotropy_command, &anisotropy_args, &anisotropy_format},
        std::tuple{coordination_command, &coordination_args, &coordination_format}}) {
    command->add_option("name", args->name, "studies/S or studies/S/jobs/J")->required();
    command
        ->add_option("--load", args->load,
                     "the network snapshot at or just above this load, N (outputs.networkLoads)")
        ->required()
        ->check(CLI::PositiveNumber);
    command
        ->add_option("--bins", args->bins,
                     command == anisotropy_command
                         ? "zenith-angle bins over [0, 180] deg (default 18)"
                         : "bins of d/d_max over [0, 1] (default 10)")
        ->check(CLI::Range(2, 90));
    command->add_option("--sweep-value", args->sweep_value,
                        "of a study with a sweep: this value's realizations "
                        "(required with more than one value)");
    add_format_option(command, format);
  }

  NameArgs fragments_args;
  std::string fragments_format = "table";
  CLI::App* fragments_command = app.add_subcommand("fragments", "the fragment table of a job");
  fragments_command->add_option("job", fragments_args.name, "studies/S/jobs/J")->required();
  add_format_option(fragments_command, &fragments_format);

  PlotArgs plot_args;
  CLI::App* plot_command = app.add_subcommand(
      "plot",
      "draw a PNG with gnuplot: F and A against u_z of a job, or the PSD at --height/"
      "--load");
  plot_command->add_option("name", plot_args.name, "studies/S or studies/S/jobs/J")->required();
  plot_command
      ->add_option("--out", plot_args.out_png,
                   "PNG file (data in FILE.csv, script in "
                   "FILE.gp)")
      ->required();
  CLI::Option* plot_height =
      plot_command->add_option("--height", plot_args.height, "PSD at this plate height, m");
  CLI::Option* plot_load =
      plot_command->add_option("--load", plot_args.load, "PSD at this load, N");
  plot_height->excludes(plot_load);
  plot_command->add_option("--sweep-value", plot_args.sweep_value,
                           "of a study with a sweep: the PSD of this value's realizations");
  plot_command
      ->add_flag("--density", plot_args.density,
                 "with --height/--load: the number density on log-log axes with the power law "
                 "fitted above 0.2 d_max (the packed bed's figure), not the cumulative volume "
                 "fraction");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    if (error.get_exit_code() == 0)
      return app.exit(error, out, err);  // --help
    if (app.get_subcommands().empty() && !app.remaining().empty()) {
      err << "crush: unknown command '" << app.remaining().front() << "' (see crush --help)\n";
    } else {
      err << "crush: " << error.what() << " (see crush --help)\n";
    }
    return kExitUsage;
  }

  std::shared_ptr<grpc::Channel> channel;
  const ConnectionSettings settings = resolve_connection(flags, Environment::from_process());
  if (grpc::Status status = make_channel(settings, &channel); !status.ok())
    return report(status, err);
  Client client(channel, {settings.token, settings.timeout});

  const bool on_terminal = &err == &std::cerr && isatty(STDERR_FILENO) == 1;
  const Io io{out, err, on_terminal, on_terminal ? terminal_width() : 80};

  watch_args.jsonl = watch_format == "jsonl";
  show_args.format = output_format(show_format);
  list_args.format = output_format(list_format);
  series_args.format = output_format(series_format);
  psd_args.format = output_format(psd_format);
  collapse_args.format = output_format(collapse_format);
  fragments_args.format = output_format(fragments_format);
  anisotropy_args.format = output_format(anisotropy_format);
  coordination_args.format = output_format(coordination_format);

  if (submit_command->parsed())
    return submit(client, submit_args, io);
  if (watch_command->parsed())
    return watch(client, watch_args, io);
  if (list_command->parsed())
    return list(client, list_args, io);
  if (show_command->parsed())
    return show(client, show_args, io);
  if (cancel_command->parsed())
    return cancel(client, cancel_args, io);
  if (delete_command->parsed())
    return remove(client, delete_args, io);
  if (series_command->parsed())
    return series(client, series_args, io);
  if (psd_command->parsed())
    return psd(client, psd_args, io);
  if (collapse_command->parsed())
    return collapse(client, collapse_args, io);
  if (anisotropy_command->parsed())
    return anisotropy(client, anisotropy_args, io);
  if (coordination_command->parsed())
    return coordination(client, coordination_args, io);
  if (fragments_command->parsed())
    return fragments(client, fragments_args, io);
  if (plot_command->parsed())
    return plot(client, plot_args, io);
  return kExitUsage;
}

}  // namespace crush::client

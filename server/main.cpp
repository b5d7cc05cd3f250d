// crushd: composition root of the crush service.
#include <iostream>

#include <CLI/CLI.hpp>

#include "demo.h"
#include "run_command.h"
#include "serve_command.h"
#include "work_command.h"

// Exit codes of crushd (also in --help):
//   0  done (serve: stopped by SIGTERM after draining; work: stopped, its job given back)
//   1  the run failed (the solver broke down, an output could not be written)
//   2  usage error, bad scene or bad option (the message names it)
//   130 crushd run was interrupted by SIGINT or SIGTERM (the outputs so far are written)
constexpr int kExitUsage = 2;

int main(int argc, char** argv) {
  CLI::App app{"crushd: crushing simulations of breakable convex polyhedral grains"};
  app.require_subcommand(1);
  app.option_defaults()->always_capture_default();
  app.set_version_flag("--version", std::string("crushd ") + CRUSH_VERSION);
  app.footer(
      "Exit codes:\n"
      "  0    done (serve: stopped by SIGTERM after draining; work: stopped, its job given "
      "back)\n"
      "  1    the run failed (the solver broke down, an output could not be written)\n"
      "  2    usage error, bad scene or bad option\n"
      "  130  crushd run was interrupted by SIGINT or SIGTERM (outputs so far are written)");

  crush::server::DemoSettings demo;
  CLI::App* demo_command =
      app.add_subcommand("demo", "generate grains, split them through the centroid, print sizes");
  demo_command->add_option("--grains", demo.grains, "grains to generate")
      ->check(CLI::Range(1, 1000));
  demo_command->add_option("--generations", demo.generations, "split generations")
      ->check(CLI::Range(0, 14));
  demo_command->add_option("--vertices", demo.vertex_count, "points per grain")
      ->check(CLI::Range(4, 1000));
  demo_command->add_option("--radius", demo.radius, "largest half-axis a in metres")
      ->check(CLI::Range(1e-6, 10.0));
  demo_command->add_option("--seed", demo.seed, "random seed");

  crush::server::RunOptions run;
  CLI::App* run_command =
      app.add_subcommand("run", "run one scene locally (no server) and write its outputs");
  run_command->add_option("scene", run.scene_path, "scene file (protobuf JSON of crush.v1.Scene)")
      ->required()
      ->check(CLI::ExistingFile);
  run_command->add_option("--out", run.out_dir, "output directory")->required();
  run_command->add_option("--seed", run.seed, "override the scene's seed");
  run_command->add_flag("!--no-plots", run.plots, "do not draw PNG plots");
  run_command->add_flag("!--no-progress", run.progress_bar, "no progress bar");

  crush::server::ServeOptions serve;
  CLI::App* serve_command = app.add_subcommand("serve", "run the job service until SIGTERM");
  serve_command->add_option("--listen", serve.listen, "address:port (loopback by default)");
  serve_command->add_option("--db", serve.database, "SQLite file (created if absent)");
  serve_command->add_option("--workers", serve.workers, "simulations at once (0: one per core)")
      ->check(CLI::Range(0, 256));
  serve_command
      ->add_option("--executor", serve.executor,
                   "who runs the jobs: local (in-process --workers) or workers (crushd work "
                   "processes lease them)")
      ->check(CLI::IsMember({"local", "workers", "slurm"}));
  serve_command->add_option("--slurm-partition", serve.slurm.partition,
                            "--executor slurm: sbatch --partition (default: the cluster's)");
  serve_command->add_option("--slurm-account", serve.slurm.account,
                            "--executor slurm: sbatch --account (default: the user's)");
  serve_command->add_option("--slurm-time", serve.slurm.time_limit,
                            "--executor slurm: time limit per array task, minutes or "
                            "[D-]HH:MM:SS");
  serve_command
      ->add_option("--slurm-cpus-per-task", serve.slurm.cpus_per_task,
                   "--executor slurm: sbatch --cpus-per-task")
      ->check(CLI::Range(1, 1024));
  serve_command
      ->add_option("--slurm-max-parallel", serve.slurm.max_parallel,
                   "--executor slurm: array tasks of a study running at once (0: no limit)")
      ->check(CLI::Range(0, 100000));
  serve_command
      ->add_option("--slurm-jobs-per-task", serve.slurm.jobs_per_task,
                   "--executor slurm: jobs one array task runs before it ends")
      ->check(CLI::Range(1, 10000));
  serve_command
      ->add_option("--slurm-idle-exit", serve.slurm.idle_exit,
                   "--executor slurm: seconds a task waits for another job of its study")
      ->check(CLI::Range(0.1, 3600.0));
  serve_command
      ->add_option("--slurm-poll-interval", serve.slurm.poll_interval,
                   "--executor slurm: seconds between squeue polls and submissions")
      ->check(CLI::Range(0.05, 600.0));
  serve_command->add_option("--slurm-server-address", serve.slurm.server_address,
                            "--executor slurm: host:port the compute nodes reach this crushd on "
                            "(default: the --listen host, or this host's name, and its port)");
  serve_command->add_option("--slurm-work-dir", serve.slurm.work_dir,
                            "--executor slurm: batch scripts and task logs, on a file system "
                            "the nodes share (default: <db>.slurm)");
  serve_command->add_option("--slurm-bin-dir", serve.slurm.slurm_bin_dir,
                            "--executor slurm: directory of sbatch, squeue and scancel "
                            "(default: PATH)");
  serve_command
      ->add_option("--lease-seconds", serve.lease_seconds,
                   "seconds a worker's lease lasts past each heartbeat (--executor workers)")
      ->check(CLI::Range(0.5, 3600.0));
  serve_command->add_option("--tls-cert", serve.tls_certificate, "PEM server certificate");
  serve_command->add_option("--tls-key", serve.tls_key, "PEM private key");
  serve_command->add_option("--token-file", serve.token_file,
                            "file holding the bearer token clients must send");
  serve_command->add_flag("--insecure", serve.insecure,
                          "serve a non-loopback --listen without TLS and a token (logged)");
  serve_command->add_option("--port-file", serve.port_file, "write the bound port to this file");
  serve_command->add_option("--http-listen", serve.http_listen,
                            "serve metrics, JSON and events over HTTP on address:port (or a "
                            "port on loopback); same TLS and token as --listen");
  serve_command->add_option("--http-port-file", serve.http_port_file,
                            "write the HTTP gateway's bound port to this file");
  serve_command
      ->add_option("--checkpoint-interval", serve.checkpoint_interval,
                   "seconds between checkpoints of a running job")
      ->check(CLI::Range(0.05, 3600.0));
  serve_command
      ->add_option("--log-level", serve.log_level,
                   "of the log on stderr: one line per study and job transition, with timing")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  serve_command
      ->add_option("--job-wall-limit", serve.job_wall_limit,
                   "seconds of wall clock a job may run before it is FAILED (default one day)")
      ->check(CLI::Range(1.0, 1e8));

  crush::server::WorkOptions work;
  CLI::App* work_command = app.add_subcommand(
      "work", "lease jobs from a crushd (serve --executor workers) and run them until SIGTERM");
  work_command->add_option("--server", work.server, "crushd's address host:port")->required();
  work_command->add_option("--token-file", work.token_file,
                           "file holding the server's bearer token");
  work_command->add_option("--tls-ca", work.tls_ca_file,
                           "PEM certificates to verify crushd's TLS certificate (enables TLS)");
  work_command->add_option("--study", work.study,
                           "lease only jobs of this study (studies/S); default any study");
  work_command->add_flag("--once", work.once, "run one job, then exit (same as --max-jobs 1)");
  work_command->add_option("--max-jobs", work.max_jobs, "jobs to run, then exit (0: no limit)")
      ->check(CLI::Range(0, 1000000));
  work_command
      ->add_option("--idle-exit", work.idle_exit,
                   "exit after this many seconds with no job queued (0: never)")
      ->check(CLI::Range(0.0, 1e6));
  work_command
      ->add_option("--poll-interval", work.poll_interval,
                   "seconds between lease requests while no job is queued")
      ->check(CLI::Range(0.05, 600.0));
  work_command->add_option("--log-level", work.log_level, "of the log on stderr")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    if (error.get_exit_code() == 0)
      return app.exit(error);  // --help, --version
    std::cerr << "crushd: " << error.what() << " (see crushd --help)\n";
    return kExitUsage;
  }
  if (serve_command->parsed())
    return crush::server::serve(serve, std::cout, std::cerr);
  if (work_command->parsed())
    return crush::server::work(work, std::cout, std::cerr);
  if (demo_command->parsed())
    return crush::server::run_demo(demo, std::cout, std::cerr);
  if (run_command->parsed())
    return crush::server::run_scene(run, std::cout, std::cerr);
  return 0;
}

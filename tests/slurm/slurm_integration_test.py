#!/usr/bin/env python3
"""crushd serve --executor slurm on a real one-node Slurm (deploy/slurm/start.sh).

Starts the cluster, runs a quick study of 6 realizations on a local crushd (the reference) and
on a crushd with the Slurm executor, scancels one array task while its job runs, and checks
that every job ends SUCCEEDED with the reference's results (series but steps_per_second, the
fragment table, step, stop reason). Stops everything it started. Exit 77 (skipped, with the
reason) when Slurm is not installed or cannot start here; every wait is bounded.

usage: slurm_integration_test.py CRUSHD CRUSH SCENE WORK_DIR DEPLOY_SLURM_DIR
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time

SKIP = 77
REALIZATIONS = 6


def log(message):
    print(f"slurm_integration_test: {message}", flush=True)


class Crushd:
    """crushd serve on loopback port 0, stopped with SIGTERM (SIGKILL after 30 s)."""

    def __init__(self, crushd, crush, work_dir, name, args, env):
        self.crush = crush
        self.port_file = os.path.join(work_dir, name + ".port")
        self.log_path = os.path.join(work_dir, name + ".log")
        self.log_file = open(self.log_path, "w")
        self.process = subprocess.Popen(
            [crushd, "serve", "--listen", "127.0.0.1:0", "--db",
             os.path.join(work_dir, name + ".sqlite"), "--port-file", self.port_file] + args,
            stdout=self.log_file, stderr=subprocess.STDOUT, env=env)
        self.server = None
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and self.server is None:
            if self.process.poll() is not None:
                raise RuntimeError(f"crushd {name} exited: {self.log()}")
            if os.path.exists(self.port_file) and open(self.port_file).read().strip():
                self.server = "127.0.0.1:" + open(self.port_file).read().strip()
            time.sleep(0.05)
        if self.server is None:
            raise RuntimeError(f"crushd {name} did not start: {self.log()}")

    def log(self):
        with open(self.log_path) as f:
            return f.read()

    def cli(self, *args):
        done = subprocess.run([self.crush, "--server", self.server] + list(args),
                              capture_output=True, text=True, timeout=60)
        if done.returncode != 0:
            raise RuntimeError(f"crush {' '.join(args)}: {done.returncode} {done.stderr}")
        return done.stdout

    def cli_json(self, *args):
        return json.loads(self.cli(*args, "--format", "json"))

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.log_file.close()


def submit(crushd, scene):
    # The quick single grain takes about 1 s; at a quarter of its plate speed a job runs long
    # enough (~4 s) for a scancel to land mid-job.
    out = crushd.cli("submit", scene, "--realizations", str(REALIZATIONS),
                     "--set", "loading.displacementRate=0.0025")
    for word in out.split():
        if word.startswith("studies/"):
            return word.rstrip(".,:")
    raise RuntimeError(f"no study name in: {out}")


def jobs_of(crushd, study):
    shown = crushd.cli_json("show", study)
    return shown.get("jobs", [])


def wait_final(crushd, study, limit):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        jobs = jobs_of(crushd, study)
        if len(jobs) == REALIZATIONS and all(
                j.get("state") in ("SUCCEEDED", "FAILED", "CANCELLED") for j in jobs):
            return jobs
        time.sleep(0.5)
    raise RuntimeError(f"{study}: not every job ended within {limit} s: {jobs_of(crushd, study)}")


def result_of(crushd, job):
    series = crushd.cli_json("series", job["name"])
    samples = series.get("samples", [])
    for sample in samples:
        sample.pop("stepsPerSecond", None)  # wall clock, not a result
    fragments = crushd.cli_json("fragments", job["name"]).get("fragments", [])
    return {"samples": samples, "fragments": fragments, "step": job.get("step"),
            "stop_reason": job.get("stopReason")}


def main():
    crushd_path, crush_path, scene, work_dir, deploy = sys.argv[1:6]
    if os.geteuid() != 0:
        log("SKIPPED: needs root to start slurmd (run as root, as CI does)")
        return SKIP
    missing = [t for t in ("slurmctld", "slurmd", "munged", "sbatch")
               if not shutil.which(t) and not os.path.exists("/usr/sbin/" + t)]
    if missing:
        log(f"SKIPPED: {', '.join(missing)} not installed (deploy/bootstrap.sh installs "
            "slurm-wlm and munge)")
        return SKIP
    shutil.rmtree(work_dir, ignore_errors=True)
    os.makedirs(work_dir)
    env = dict(os.environ)
    env["CRUSH_SLURM_RUN"] = os.path.join(work_dir, "cluster")
    env["SLURM_CONF"] = os.path.join(env["CRUSH_SLURM_RUN"], "etc", "slurm.conf")
    started = subprocess.run(["bash", os.path.join(deploy, "start.sh")], env=env,
                             capture_output=True, text=True, timeout=120)
    servers = []
    try:
        if started.returncode != 0:
            log(f"SKIPPED: Slurm cannot start here: {started.stderr.strip()}")
            return SKIP
        log(started.stdout.strip())

        local = Crushd(crushd_path, crush_path, work_dir, "local", ["--workers", "2"], env)
        servers.append(local)
        reference_study = submit(local, scene)
        reference = [result_of(local, j) for j in wait_final(local, reference_study, 120)]
        local.stop()

        slurm = Crushd(crushd_path, crush_path, work_dir, "slurm",
                       ["--executor", "slurm", "--lease-seconds", "10",
                        "--checkpoint-interval", "0.2", "--slurm-jobs-per-task", "2",
                        "--slurm-poll-interval", "0.5", "--slurm-idle-exit", "2",
                        "--slurm-time", "10"], env)
        servers.append(slurm)
        study = submit(slurm, scene)
        # One array task, caught while its job runs, is scancelled.
        victim = None
        deadline = time.monotonic() + 90
        while victim is None and time.monotonic() < deadline:
            for job in jobs_of(slurm, study):
                if job.get("state") == "RUNNING" and job.get("slurmJob") and \
                        int(job.get("step", 0)) > 0:
                    victim = job
                    break
            else:
                time.sleep(0.1)
        if victim is None:
            raise RuntimeError(f"no job ran in a Slurm task within 90 s: {slurm.log()}")
        log(f"scancel {victim['slurmJob']} while {victim['name']} is at step {victim['step']}")
        subprocess.run(["scancel", victim["slurmJob"]], env=env, check=True, timeout=30)

        jobs = wait_final(slurm, study, 150)
        failures = []
        for job in jobs:
            if job.get("state") != "SUCCEEDED":
                failures.append(f"{job['name']}: {job.get('state')} {job.get('error', '')}")
        for index, job in enumerate(sorted(jobs, key=lambda j: int(j["name"].rsplit("/", 1)[1]))):
            if result_of(slurm, job) != reference[index]:
                failures.append(f"{job['name']}: results differ from the local run")
        text = slurm.log()
        victim_id = victim["name"].split("/", 1)[1]
        if f"{victim_id} given back" not in text and \
                f"{victim_id}: the lease" not in text:
            failures.append(f"{victim['name']}: crushd logged neither a give-back nor an "
                            "expired lease after the scancel")
        if failures:
            log("FAILED:\n  " + "\n  ".join(failures) + "\n--- crushd log ---\n" + text)
            return 1
        log(f"all {REALIZATIONS} jobs SUCCEEDED, equal to the local run, "
            f"{victim['name']} resumed after scancel {victim['slurmJob']}")
        return 0
    finally:
        for server in servers:
            server.stop()
        stopped = subprocess.run(["bash", os.path.join(deploy, "stop.sh")], env=env,
                                 capture_output=True, text=True, timeout=120)
        log(stopped.stdout.strip().replace("\n", "; "))


if __name__ == "__main__":
    sys.exit(main())

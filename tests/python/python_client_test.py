#!/usr/bin/python3
"""The Python client (client/python, package `crush`) against a real crushd on loopback.

Submits the quick single-grain scene, watches the study to its end and reads the series, the
fragments and a distribution; each is checked against what the crush CLI prints for the same
study (the same messages through the C++ stubs), and the events against the study's counts.
Also: the token, TLS with a self-signed certificate, errors that name the field, pandas frames.

usage: python_client_test.py CRUSHD CRUSH SCENE WORK_DIR   (PYTHONPATH: the built package)
"""
import csv
import json
import os
import shutil
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "support"))
from crushd_server import CrushdServer  # noqa: E402

import crush  # noqa: E402
from crush.v1 import crush_service_pb2 as pb  # noqa: E402
from google.protobuf import json_format  # noqa: E402

REALIZATIONS = 2


def load_json(path):
    with open(path) as f:
        return json.load(f)


class PythonClientTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.crushd, cls.crush_cli, cls.scene, cls.work = sys.argv[1:5]
        shutil.rmtree(cls.work, ignore_errors=True)
        os.makedirs(cls.work)
        cls.server = CrushdServer(cls.crushd, os.path.join(cls.work, "server"))
        cls.server.start()
        cls.client = crush.connect(cls.server.grpc_address)
        cls.study = cls.client.submit(cls.scene, realizations=REALIZATIONS)
        cls.events = list(cls.client.watch(cls.study))

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        cls.server.stop()

    def cli(self, *arguments):
        """The crush CLI's JSON for the same server."""
        result = subprocess.run([self.crush_cli, "--server", self.server.grpc_address,
                                 *arguments, "--format", "json"],
                                check=True, capture_output=True, text=True, timeout=30)
        return json.loads(result.stdout)

    def test_watch_sees_every_event_to_the_end(self):
        sequences = [e["sequence"] for e in self.events]
        self.assertEqual(sequences, list(range(1, len(sequences) + 1)))  # gap-free, in order
        kinds = {e["kind"] for e in self.events}
        self.assertTrue({"state", "sample", "psd"} <= kinds, kinds)
        finals = [e for e in self.events if e["kind"] == "state" and e["state"] == "SUCCEEDED"]
        self.assertEqual(len(finals), REALIZATIONS)
        study = self.client.study(self.study)
        self.assertEqual(study["state"], "SUCCEEDED")
        self.assertEqual(study["jobs_succeeded"], REALIZATIONS)
        preparing = [e["sample"] for e in self.events
                     if e["kind"] == "sample" and e["sample"]["phase"] == "PREPARATION"]
        self.assertTrue(all(s["plate_force"] is None for s in preparing))
        # Resuming after the 10th event gives the rest, nothing twice.
        rest = list(self.client.watch(self.study, after=10))
        self.assertEqual([e["sequence"] for e in rest], sequences[10:])

    def test_watch_reconnects_by_itself_across_a_server_restart(self):
        server = CrushdServer(self.crushd, os.path.join(self.work, "restarted"))
        server.start()
        try:
            with crush.connect(server.grpc_address) as client:
                study = client.submit(self.scene, realizations=3)
                events = client.watch(study, first_backoff=0.2)
                first = next(events)
                # Not finished: what follows the restart must come from the new process.
                self.assertIn(client.study(study)["state"], ("QUEUED", "RUNNING"))
                server.restart()  # the jobs resume from their checkpoints on the new process
                rest = list(events)
                sequences = [first["sequence"]] + [e["sequence"] for e in rest]
                self.assertEqual(sequences, list(range(1, len(sequences) + 1)))  # no gap, no twice
                finals = [e for e in rest if e["kind"] == "state" and e["state"] == "SUCCEEDED"]
                self.assertEqual(len(finals), 3)
                self.assertEqual(client.study(study)["state"], "SUCCEEDED")
                # Without reconnections the watch fails at once, naming the status.
                server.stop()
                with self.assertRaises(crush.CrushError) as refused:
                    list(client.watch(study, reconnects=0))
                self.assertEqual(refused.exception.code, "UNAVAILABLE")
        finally:
            server.stop()

    def test_series_and_fragments_equal_the_clis(self):
        for job in self.client.jobs(self.study):
            self.assertEqual(job["state"], "SUCCEEDED")
            series = self.client.series(job, frame=False)
            raw = self.cli("series", job["name"])
            cli = json_format.ParseDict(raw, pb.GetSeriesResponse())
            self.assertEqual(series, [crush.to_python(s) for s in cli.samples])
            # The same, read from the CLI's JSON without crush.to_python.
            self.assertEqual(len(series), len(raw["samples"]))
            for mine, theirs in zip(series, raw["samples"]):
                self.assertEqual(mine["step"], int(theirs["step"]))
                self.assertEqual(mine["plate_force"], theirs.get("plateForce"))
                self.assertEqual(mine["fracture_area"], theirs["fractureArea"])
                self.assertEqual(mine["phase"], theirs["phase"])
            self.assertGreater(len(series), 10)
            loading = [s for s in series if s["phase"] in ("LOADING", "DONE")]
            self.assertTrue(loading and all(s["plate_force"] is not None for s in loading))
            self.assertEqual(series[-1]["phase"], "DONE")
            # A sample the watch carried is the stored one.
            watched = [e["sample"] for e in self.events
                       if e["kind"] == "sample" and e["job"] == job["name"]]
            self.assertEqual(watched[-1], series[-1])

            # Page by page, the same rows.
            self.assertEqual(self.client.series(job, frame=False, page_size=7), series)
            fragments = self.client.fragments(job, frame=False)
            self.assertEqual(self.client.fragments(job, frame=False, page_size=3), fragments)
            cli = json_format.ParseDict(self.cli("fragments", job["name"]),
                                        pb.GetFragmentsResponse())
            self.assertEqual(fragments, [crush.to_python(f) for f in cli.fragments])
            self.assertGreater(len(fragments), 1)

    def test_distribution_equals_the_clis(self):
        targets = load_json(self.scene)["outputs"]["psdHeights"]
        height = min(targets)
        psd = self.client.distribution(self.study, height=height, frame=False)
        cli = json_format.ParseDict(self.cli("psd", self.study["name"], "--height", str(height)),
                                    pb.Distribution())
        self.assertEqual(psd, crush.to_python(cli))
        self.assertEqual(psd["realizations"], REALIZATIONS)
        self.assertEqual(len(psd["x"]), len(psd["cumulative_volume_fraction"]))
        self.assertAlmostEqual(psd["cumulative_volume_fraction"][-1], 1.0, places=12)
        self.assertEqual([s["job"] for s in psd["snapshots"]],
                         [j["name"] for j in self.client.jobs(self.study)])
        job_psd = self.client.distribution(self.study["name"] + "/jobs/0", height=height,
                                           frame=False)
        self.assertEqual(job_psd["realizations"], 1)

    def test_collapse_equals_the_clis(self):
        targets = load_json(self.scene)["outputs"]["psdHeights"]
        collapse = self.client.collapse(self.study)
        cli = json_format.ParseDict(self.cli("collapse", self.study["name"]), pb.Collapse())
        self.assertEqual(collapse, crush.to_python(cli))
        self.assertEqual(sorted(collapse["targets"], reverse=True), collapse["targets"])
        self.assertEqual(len(collapse["targets"]), len(set(targets)))
        self.assertEqual([r["job"] for r in collapse["per_realization"]],
                         [j["name"] for j in self.client.jobs(self.study)])
        two = self.client.collapse(self.study, heights=sorted(targets)[-2:])
        self.assertEqual(len(two["targets"]), 2)
        with self.assertRaises(crush.CrushError) as bad:
            self.client.collapse(self.study, heights=[max(targets), -1.0])
        self.assertEqual(bad.exception.code, "INVALID_ARGUMENT")
        self.assertIn("plate_heights[1]", bad.exception.message)

    def test_errors_name_the_field(self):
        with self.assertRaises(crush.CrushError) as outside:
            self.client.distribution(self.study, height=1e-4)
        self.assertEqual(outside.exception.code, "NOT_FOUND")
        self.assertIn("recorded heights", outside.exception.message)
        scene = load_json(self.scene)
        scene["grains"]["vertexCount"] = 3
        with self.assertRaises(crush.CrushError) as bad:
            self.client.submit(scene)
        self.assertEqual(bad.exception.code, "INVALID_ARGUMENT")
        self.assertIn("vertex_count", bad.exception.message)
        with self.assertRaises(crush.CrushError) as unknown:
            self.client.submit({"grains": {"cont": 3}})
        self.assertEqual(unknown.exception.code, "INVALID_ARGUMENT")
        self.assertIn("cont", unknown.exception.message)
        with self.assertRaises(ValueError):
            self.client.distribution(self.study)
        with self.assertRaises(crush.CrushError) as missing:
            self.client.study("studies/nosuchstudy")
        self.assertEqual(missing.exception.code, "NOT_FOUND")

    def test_cancel_wait_and_delete(self):
        study = self.client.submit(self.scene, realizations=1, request_id="cancel-me")
        self.assertEqual(self.client.submit(self.scene, request_id="cancel-me")["name"],
                         study["name"])  # the same request is the same study
        self.client.cancel(study)
        finished = self.client.wait(study)
        self.assertIn(finished["state"], ("CANCELLED", "SUCCEEDED"))  # it may have been quick
        self.client.delete(study)
        with self.assertRaises(crush.CrushError) as gone:
            self.client.study(study)
        self.assertEqual(gone.exception.code, "NOT_FOUND")
        self.assertEqual([s["name"] for s in self.client.studies()], [self.study["name"]])

    def test_frames_when_pandas_is_installed(self):
        try:
            import pandas  # noqa: F401
        except ImportError:
            self.skipTest("pandas is not installed (python3-pandas)")
        job = self.study["name"] + "/jobs/0"
        frame = self.client.series(job)  # a DataFrame by default, as the issue asks
        self.assertEqual(len(frame), len(self.client.series(job, frame=False)))
        self.assertIn("plate_force", frame.columns)
        grid = self.client.distribution(self.study, height=0.025)
        self.assertEqual(len(self.client.fragments(job)), len(self.client.fragments(job, frame=False)))
        self.assertEqual(list(grid.columns), ["x", "cvf", "cvf_sd"])
        self.assertEqual(grid.attrs["realizations"], REALIZATIONS)
        self.assertEqual(list(self.client.studies(frame=True)["name"]), [self.study["name"]])

    def test_the_example_writes_the_single_grain_figures_tables(self):
        example = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                               "client", "python", "examples", "single_grain_figures.py")
        out = os.path.join(self.work, "figures")
        result = subprocess.run([sys.executable, example, self.study["name"], out,
                                 "--server", self.server.grpc_address],
                                check=True, capture_output=True, text=True, timeout=60)
        summary = json.loads(result.stdout)
        self.assertEqual(summary["realizations"], REALIZATIONS)
        with open(os.path.join(out, "force_displacement.csv")) as f:
            rows = list(csv.DictReader(f))
        loading = sum(1 for job in self.client.jobs(self.study) for s in self.client.series(job, frame=False)
                      if s["plate_displacement"] is not None)
        self.assertEqual(len(rows), loading)
        with open(os.path.join(out, "psd_fits.csv")) as f:
            fits = list(csv.DictReader(f))
        self.assertEqual(len(fits), len(load_json(self.scene)["outputs"]["psdHeights"]))

    def test_token_and_tls(self):
        work = os.path.join(self.work, "tls")
        os.makedirs(work, exist_ok=True)
        cert, key = os.path.join(work, "server.pem"), os.path.join(work, "server.key")
        subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout",
                        key, "-out", cert, "-days", "1", "-subj", "/CN=localhost",
                        "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1"],
                       check=True, capture_output=True, timeout=30)
        token = "client-test-token-42"
        with CrushdServer(self.crushd, os.path.join(work, "server"), token=token,
                          extra_arguments=["--tls-cert", cert, "--tls-key", key]) as server:
            with crush.connect(server.grpc_address, token=token,
                               root_certificates=cert) as client:
                self.assertEqual(client.studies(), [])
            with crush.connect(server.grpc_address, token="wrong-token",
                               root_certificates=cert) as client:
                with self.assertRaises(crush.CrushError) as refused:
                    client.studies()
                self.assertEqual(refused.exception.code, "UNAUTHENTICATED")
            with crush.connect(server.grpc_address, token=token, timeout=5) as client:
                with self.assertRaises(crush.CrushError) as plain:  # TLS is not optional
                    client.studies()
                self.assertEqual(plain.exception.code, "UNAVAILABLE")


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    result = unittest.main(argv=[sys.argv[0]], exit=False, verbosity=2).result
    sys.exit(0 if result.wasSuccessful() else 1)

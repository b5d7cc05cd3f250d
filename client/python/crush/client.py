"""The crushd client: gRPC calls of crush.v1.CrushService with plain Python results.

Every result is made of dicts, lists, numbers and strings (messages.to_python), except the
results users analyse: series, fragments and the distribution's grid are pandas DataFrames
(python3-pandas), or a list of dicts, one per row, with frame=False. studies and jobs are lists
of dicts, or DataFrames with frame=True. A study or job
argument is its name ("studies/3bc99cf7ed9c", "studies/3bc99cf7ed9c/jobs/0") or the dict a
method returned for it. Errors are CrushError, with the gRPC status name and the server's
message (which names the field at fault).
"""
import json
import os
import time

import grpc
from google.protobuf import json_format

from crush.messages import to_python
from crush.v1 import crush_service_pb2 as pb
from crush.v1 import crush_service_pb2_grpc as pb_grpc
from crush.v1 import scene_pb2

DEFAULT_ADDRESS = "127.0.0.1:50051"


class CrushError(Exception):
    """A refused or failed call: `code` is the gRPC status name (e.g. "NOT_FOUND")."""

    def __init__(self, code, message):
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message


def connect(address=None, token=None, tls=False, root_certificates=None, timeout=30.0):
    """A Client of the crushd at address (host:port; default $CRUSH_SERVER or 127.0.0.1:50051).

    token: the bearer token of a server started with --token-file (default $CRUSH_TOKEN), sent
    as "authorization: Bearer <token>". tls: use TLS; root_certificates: a PEM file (path or
    bytes) to trust instead of the system's, e.g. a self-signed server.pem. timeout: seconds
    for each unary call (watch() has none: it lasts as long as the study runs).
    """
    address = address or os.environ.get("CRUSH_SERVER") or DEFAULT_ADDRESS
    token = token if token is not None else os.environ.get("CRUSH_TOKEN")
    if tls or root_certificates is not None:
        if isinstance(root_certificates, str):
            with open(root_certificates, "rb") as f:
                root_certificates = f.read()
        credentials = grpc.ssl_channel_credentials(root_certificates=root_certificates)
        channel = grpc.secure_channel(address, credentials)
    else:
        channel = grpc.insecure_channel(address)
    return Client(channel, token, timeout)


class Client:
    """Made by connect(). Usable as a context manager, which closes the channel."""

    def __init__(self, channel, token, timeout):
        self._channel = channel
        self._stub = pb_grpc.CrushServiceStub(channel)
        self._metadata = [("authorization", "Bearer " + token)] if token else []
        self._timeout = timeout

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self._channel.close()

    # --- Studies ------------------------------------------------------------------------------

    def submit(self, scene, realizations=1, seeds=None, sweep=None, request_id=None):
        """Creates a study and returns it (a dict; its "name" names it).

        scene: a scene file's path, its JSON text, or a dict of it (the protobuf JSON form of
        crush.v1.Scene, as in scenes/). realizations: the number of seeds scene.seed,
        scene.seed + 1, ... in [1, 1000]; or seeds: an explicit list. sweep: {"field":
        "material.grainFriction", "values": [0.3, 0.4]}. request_id: repeating it returns the
        study it created instead of a second one.
        """
        request = pb.CreateStudyRequest(realizations=realizations, seeds=seeds or [],
                                        request_id=request_id or "")
        request.scene.CopyFrom(_scene(scene))
        if sweep:
            request.sweep.field = sweep["field"]
            request.sweep.values.extend(sweep["values"])
        return to_python(self._call(self._stub.CreateStudy, request))

    def study(self, study):
        return to_python(self._call(self._stub.GetStudy, pb.GetStudyRequest(name=_name(study))))

    def studies(self, state=None, frame=False):
        """Every study, oldest first; state: only those in this state (e.g. "RUNNING")."""
        request = pb.ListStudiesRequest(page_size=1000, state_filter=state or 0)
        return _table(self._all_pages(self._stub.ListStudies, request, "studies"), frame)

    def jobs(self, study, frame=False):
        request = pb.ListJobsRequest(parent=_name(study), page_size=1000)
        return _table(self._all_pages(self._stub.ListJobs, request, "jobs"), frame)

    def job(self, job):
        return to_python(self._call(self._stub.GetJob, pb.GetJobRequest(name=_name(job))))

    def cancel(self, study):
        return to_python(self._call(self._stub.CancelStudy,
                                    pb.CancelStudyRequest(name=_name(study))))

    def delete(self, study):
        self._call(self._stub.DeleteStudy, pb.DeleteStudyRequest(name=_name(study)))

    # --- Events -------------------------------------------------------------------------------

    def watch(self, target, after=0, reconnects=5, first_backoff=0.5, max_backoff=8.0):
        """The events of a study or a job, as an iterator of dicts, from sequence after + 1 on:
        first the stored ones, then live ones; it ends when the study (or job) is finished.

        Each event has "sequence", "job", "time_unix_ms", "kind" (state, sample, psd,
        fracture_count or error) and that member, e.g. {"kind": "sample", "sample": {"step":
        120, "plate_force": 812.5, ...}}. When the server goes away (UNAVAILABLE: a restart,
        a dropped connection) the watch reconnects by itself from the last sequence it gave,
        as `crush watch` does, so nothing is missed and nothing comes twice: up to
        `reconnects` times in a row without an event in between, waiting first_backoff
        seconds and doubling up to max_backoff. reconnects=0 raises at once.
        """
        name = _name(target)
        last = after
        failures = 0
        backoff = first_backoff
        while True:
            if "/jobs/" in name:
                stream = self._stub.WatchJob(pb.WatchJobRequest(name=name, after_sequence=last),
                                             metadata=self._metadata)
            else:
                stream = self._stub.WatchStudy(
                    pb.WatchStudyRequest(name=name, after_sequence=last), metadata=self._metadata)
            try:
                for event in stream:
                    if event.sequence <= last:
                        continue  # a replay after a reconnection
                    last = event.sequence
                    failures = 0
                    backoff = first_backoff
                    out = to_python(event)
                    out["kind"] = event.WhichOneof("payload")
                    yield out
                return
            except grpc.RpcError as error:
                if error.code() != grpc.StatusCode.UNAVAILABLE or failures >= reconnects:
                    raise CrushError(error.code().name, error.details()) from None
            finally:
                stream.cancel()
            failures += 1
            time.sleep(backoff)
            backoff = min(2 * backoff, max_backoff)

    def wait(self, study):
        """Watches the study to its end and returns the finished study."""
        for _ in self.watch(study):
            pass
        return self.study(study)

    # --- Results ------------------------------------------------------------------------------

    def series(self, job, frame=True, page_size=10000):
        """The job's samples in step order: step, time (s), plate_displacement u_z (m),
        plate_height h (m), plate_force F (N), plate_force_peak (N), fracture_area A (m^2),
        fragments, kinetic_energy (J), sweeps, residual, steps_per_second, phase, progress,
        inertial_number, stop_reason and applied_load (N: F(t) of the ramp under force
        control, the paper's F; None under displacement control). While the bed is prepared
        there is no top plate: u_z, h and F are None. Every page is read (page_size samples a
        call, at most 10000)."""
        request = pb.GetSeriesRequest(job=_name(job), page_size=page_size)
        return _table(self._all_pages(self._stub.GetSeries, request, "samples"), frame)

    def fragments(self, job, frame=True, page_size=10000):
        """The job's fragment table: every grain that ever existed, with its parent, generation,
        birth and death (docs/api.md). Every page is read (page_size rows a call, at most
        10000)."""
        request = pb.GetFragmentsRequest(job=_name(job), page_size=page_size)
        return _table(self._all_pages(self._stub.GetFragments, request, "fragments"), frame)

    def distribution(self, target, height=None, load=None, bins=None, sweep_value=None,
                     frame=True):
        """The PSD of a job, or aggregated over a study's realizations, at the snapshot at or
        just below plate height `height` (m) or at or just above plate load `load` (N); the
        recipe and the fits are those of docs/api.md, "Distributions".

        A DataFrame of the grid (x = d / d_max, cvf the mean cumulative volume fraction,
        cvf_sd its standard deviation) with the rest of the Distribution message (the density
        bins, the fits, the snapshots used) in its .attrs. frame=False: the whole message as a
        dict, with the grid as x, cumulative_volume_fraction and cumulative_volume_fraction_sd.
        """
        if (height is None) == (load is None):
            raise ValueError("distribution: give exactly one of height (m) or load (N)")
        request = pb.GetDistributionRequest(name=_name(target), bins=bins or 0)
        if height is not None:
            request.plate_height = height
        else:
            request.plate_load = load
        if sweep_value is not None:
            request.sweep_value = sweep_value
        result = to_python(self._call(self._stub.GetDistribution, request))
        if not frame:
            return result
        grid = {"x": result.pop("x"), "cvf": result.pop("cumulative_volume_fraction"),
                "cvf_sd": result.pop("cumulative_volume_fraction_sd")}
        table = _pandas().DataFrame(grid)
        table.attrs.update(result)
        return table

    def collapse(self, target, heights=None, sweep_value=None):
        """The data collapse of a job's, or a study's pooled, PSDs over plate heights: the gamma
        for which the CVFs of d h^-gamma fall onto one curve (the paper: about 0.7), pooled and
        for each realization on its own (docs/api.md, "Data collapse"). `heights` (m) each
        choose the snapshot at or just below them; None: every recorded height target. A dict
        of the Collapse message (gamma, spread, gamma_mean, gamma_sd, per_realization, ...)."""
        request = pb.GetCollapseRequest(name=_name(target), plate_heights=list(heights or []))
        if sweep_value is not None:
            request.sweep_value = sweep_value
        return to_python(self._call(self._stub.GetCollapse, request))

    def _all_pages(self, method, request, field):
        """Every item of a paged list: the request is sent again with each next_page_token."""
        rows = []
        while True:
            answer = self._call(method, request)
            rows += [to_python(item) for item in getattr(answer, field)]
            if not answer.next_page_token:
                return rows
            request.page_token = answer.next_page_token

    def _call(self, method, request):
        try:
            return method(request, timeout=self._timeout, metadata=self._metadata)
        except grpc.RpcError as error:
            raise CrushError(error.code().name, error.details()) from None


def _name(target):
    if isinstance(target, dict):
        return target["name"]
    if isinstance(target, str):
        return target
    raise TypeError(f"expected a study or job name, or its dict; got {type(target).__name__}")


def _scene(scene):
    if isinstance(scene, dict):
        text = json.dumps(scene)
    elif isinstance(scene, str) and scene.lstrip().startswith("{"):
        text = scene
    elif isinstance(scene, (str, os.PathLike)):
        with open(scene) as f:
            text = f.read()
    else:
        raise TypeError("scene: expected a path, JSON text or a dict")
    message = scene_pb2.Scene()
    try:
        json_format.Parse(text, message)
    except json_format.ParseError as error:
        raise CrushError("INVALID_ARGUMENT", f"scene: {error}") from None
    return message


def _table(rows, frame):
    return _pandas().DataFrame(rows) if frame else rows


def _pandas():
    try:
        import pandas
    except ImportError:
        raise ImportError("a DataFrame needs pandas (Debian: python3-pandas); with frame=False "
                          "the rows come as a list of dicts") from None
    return pandas

"""A real `crushd serve` on loopback for the Python tests: a fresh SQLite file in a work
directory, ports chosen by the kernel (port 0) and read back from --port-file, stopped with
SIGTERM (SIGKILL after a grace period) so that a test never leaves it behind. restart() stops
it and starts it again on the same database and the same ports, as an operator's restart.

    with CrushdServer(crushd, work_dir, token="secret") as server:
        server.grpc_address       # "127.0.0.1:PORT"
        server.http_url           # "http://127.0.0.1:PORT"
"""
import os
import shutil
import signal
import subprocess
import time


class CrushdServer:
    def __init__(self, crushd, work_dir, token=None, workers=1, extra_arguments=(),
                 start_timeout=20.0):
        self.crushd = crushd
        self.work_dir = work_dir
        self.token = token
        self.workers = workers
        self.extra_arguments = list(extra_arguments)
        self.start_timeout = start_timeout
        self.process = None
        self.grpc_port = 0
        self.http_port = 0

    @property
    def grpc_address(self):
        return f"127.0.0.1:{self.grpc_port}"

    @property
    def http_url(self):
        return f"http://127.0.0.1:{self.http_port}"

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    def restart(self):
        self.stop()
        self.start(fresh=False)

    def start(self, fresh=True):
        if fresh:
            shutil.rmtree(self.work_dir, ignore_errors=True)
            os.makedirs(self.work_dir)
            self.grpc_port = self.http_port = 0
        port_file = os.path.join(self.work_dir, "grpc.port")
        http_port_file = os.path.join(self.work_dir, "http.port")
        for path in (port_file, http_port_file):
            if os.path.exists(path):
                os.remove(path)
        command = [self.crushd, "serve", "--listen", f"127.0.0.1:{self.grpc_port}",
                   "--db", os.path.join(self.work_dir, "crushd.sqlite"),
                   "--workers", str(self.workers), "--port-file", port_file,
                   "--http-listen", f"127.0.0.1:{self.http_port}",
                   "--http-port-file", http_port_file, "--log-level", "warn"]
        if self.token is not None:
            token_file = os.path.join(self.work_dir, "token.txt")
            with open(token_file, "w") as f:
                f.write(self.token + "\n")
            command += ["--token-file", token_file]
        command += self.extra_arguments
        self.log = open(os.path.join(self.work_dir, "crushd.log"), "a")
        self.process = subprocess.Popen(command, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + self.start_timeout
        # The HTTP port file is written before the gRPC one: both are there once the second is.
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"crushd exited with {self.process.returncode}; see "
                                   f"{self.log.name}")
            self.grpc_port = _read_port(port_file)
            self.http_port = _read_port(http_port_file)
            if self.grpc_port and self.http_port:
                return
            time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"crushd did not write its ports in {self.start_timeout} s")

    def stop(self, grace=10.0):
        if self.process is None:
            return
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)
        self.process = None
        self.log.close()


def _read_port(path):
    try:
        with open(path) as f:
            text = f.read().strip()
        return int(text) if text else 0
    except (FileNotFoundError, ValueError):
        return 0

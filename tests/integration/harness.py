"""Shared pieces of the meshae integration tests (loopback, real binaries).

Environment (set by tests/integration/CMakeLists.txt; the defaults let a script run by hand from the repo root):
  MESHAE_SERVER    meshae-server binary
  MESHAE_CLI       meshae (client CLI) binary
  MESHAE_LAB       meshae-lab binary (synthetic data, mesh conversion)
  MESHAE_PY_STUBS  directory holding meshae/v1/meshae_pb2.py and meshae_pb2_grpc.py (generated when unset)
"""

import contextlib
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _binary(var, default):
    path = os.environ.get(var) or os.path.join(REPO, default)
    if not os.path.isfile(path):
        sys.exit(f"{var}: no binary at {path}")
    return path


SERVER = _binary("MESHAE_SERVER", "build-server/bin/meshae-server")
CLI = _binary("MESHAE_CLI", "build-client/bin/meshae")
LAB = _binary("MESHAE_LAB", "build/bin/meshae-lab")


_tempdirs = []  # removed when a script passes


def _stubs_dir():
    stubs = os.environ.get("MESHAE_PY_STUBS")
    if stubs:
        return stubs
    stubs = tempfile.mkdtemp(prefix="meshae-stubs-")
    _tempdirs.append(stubs)
    subprocess.run(["protoc", "-I" + os.path.join(REPO, "proto"), "--python_out=" + stubs,
                    "--grpc_python_out=" + stubs,
                    "--plugin=protoc-gen-grpc_python=" + shutil.which("grpc_python_plugin"),
                    "meshae/v1/meshae.proto"], check=True)
    return stubs


sys.path.insert(0, _stubs_dir())
import grpc  # noqa: E402
from meshae.v1 import meshae_pb2 as pb  # noqa: E402,F401
from meshae.v1 import meshae_pb2_grpc as pb_grpc  # noqa: E402,F401


# ---------------------------------------------------------------------------------------------------------------
# Checks: every script prints what it checked and exits non-zero on the first failure.

_checks = 0


def check(condition, what):
    global _checks
    if not condition:
        print(f"FAIL: {what}", flush=True)
        raise AssertionError(what)
    _checks += 1
    print(f"ok   {what}", flush=True)


def run_main(main):
    start = time.monotonic()
    name = os.path.basename(sys.argv[0])
    try:
        main()
    except Exception as e:  # noqa: BLE001
        import traceback
        traceback.print_exc()
        print(f"{name}: FAILED after {_checks} checks, {time.monotonic() - start:.1f} s: {e}", flush=True)
        sys.exit(1)
    print(f"{name}: PASSED, {_checks} checks, {time.monotonic() - start:.1f} s", flush=True)
    if not os.environ.get("MESHAE_KEEP_TMP"):  # kept on failure, for a look at the store and logs
        for d in _tempdirs:
            shutil.rmtree(d, ignore_errors=True)


# ---------------------------------------------------------------------------------------------------------------
# Health: grpc_health is not packaged with Debian's python3-grpcio, so /grpc.health.v1.Health/Check is called as a
# raw unary call: an empty HealthCheckRequest (service "") is b"", the response's field 1 is the status varint.

SERVING = 1


def _parse_health(data):
    i, status = 0, 0
    while i < len(data):
        key = data[i]
        i += 1
        if key == 0x08:  # field 1, varint
            shift, value = 0, 0
            while True:
                b = data[i]
                i += 1
                value |= (b & 0x7F) << shift
                shift += 7
                if not b & 0x80:
                    break
            status = value
        else:
            raise ValueError(f"unexpected health response bytes {data!r}")
    return status


# The server's health names (server/health_reporter.h): "" is the whole server (every model included),
# SERVING_SERVICE only whether it takes calls, model_health_service(name) one model.
SERVING_SERVICE = "meshae.v1.Meshae"


def model_health_service(name):
    return f"{SERVING_SERVICE}/{name}"


def _health_request(service):
    data = service.encode()
    return b"" if not data else b"\x0a" + bytes([len(data)]) + data  # field 1 (string); names here are < 128 bytes


def health_status(channel, timeout=5.0, service=""):
    call = channel.unary_unary("/grpc.health.v1.Health/Check", request_serializer=lambda b: b,
                               response_deserializer=_parse_health)
    return call(_health_request(service), timeout=timeout)


# ---------------------------------------------------------------------------------------------------------------
# Data.

def make_synth(data_root, shapes_per_category=4):
    """The small synthetic collection as DATA_ROOT/synth; returns its shapes directory."""
    subprocess.run([LAB, "synth", os.path.join(data_root, "synth"), "--shapes-per-category",
                    str(shapes_per_category), "--min-vertices", "500", "--max-vertices", "700"],
                   check=True, stdout=subprocess.DEVNULL)
    return os.path.join(data_root, "synth", "shapes")


def to_draco(path, out_dir=None):
    """Draco bytes of a mesh file (meshae-lab convert; edgebreaker may reorder vertices)."""
    out_dir = out_dir or tempdir("meshae-drc-")
    out = os.path.join(out_dir, os.path.splitext(os.path.basename(path))[0] + ".drc")
    if not os.path.exists(out):
        subprocess.run([LAB, "convert", path, out], check=True, stdout=subprocess.DEVNULL)
    with open(out, "rb") as f:
        return f.read()


def write_off(path, vertices, faces):
    with open(path, "w") as f:
        f.write(f"OFF\n{len(vertices)} {len(faces)} 0\n")
        for v in vertices:
            f.write(" ".join(repr(float(x)) for x in v) + "\n")
        for t in faces:
            f.write("3 " + " ".join(str(i) for i in t) + "\n")


def tetrahedron_draco(tmp):
    path = os.path.join(tmp, "tetra.off")
    write_off(path, [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)], [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)])
    return to_draco(path, tmp)


def ply_vertex_count(path):
    with open(path, "rb") as f:
        for raw in f:
            line = raw.decode("ascii", "replace").strip()
            if line.startswith("element vertex"):
                return int(line.split()[2])
            if line == "end_header":
                break
    raise ValueError(f"{path}: no vertex element")


# ---------------------------------------------------------------------------------------------------------------
# The server.

class Server:
    def __init__(self, store, data_root=None, workers=None, queue=None, token_file=None, rescan_seconds=None,
                 max_message_bytes=None, extra=()):
        self.store = store
        args = [SERVER, "--listen", "127.0.0.1:0", "--model-store", store]
        if data_root:
            args += ["--data-root", data_root]
        if workers is not None:
            args += ["--workers", str(workers)]
        if queue is not None:
            args += ["--queue", str(queue)]
        if token_file:
            args += ["--token-file", token_file]
        if rescan_seconds is not None:
            args += ["--rescan-seconds", str(rescan_seconds)]
        if max_message_bytes is not None:
            args += ["--max-message-bytes", str(max_message_bytes)]
        args += list(extra)
        self.args = args
        self.log_path = os.path.join(tempdir("meshae-log-"), "server.log")
        self.proc = None
        self.address = None
        self.channel = None
        self._log_lines = []

    def start(self, timeout=60.0):
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     bufsize=1)
        found = threading.Event()
        pattern = re.compile(r"meshae-server listening on (\S+):(\d+)")

        def pump():
            with open(self.log_path, "w") as log:
                for line in self.proc.stdout:
                    log.write(line)
                    log.flush()
                    self._log_lines.append(line)
                    m = pattern.search(line)
                    if m and not found.is_set():
                        self.address = f"{m.group(1)}:{m.group(2)}"
                        found.set()

        self._pump = threading.Thread(target=pump, daemon=True)
        self._pump.start()
        deadline = time.monotonic() + timeout
        while not found.wait(0.1):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"server did not start (rc {self.proc.poll()}):\n{self.log()}")
        self.channel = grpc.insecure_channel(self.address)
        while True:
            try:
                if health_status(self.channel, timeout=2.0, service=SERVING_SERVICE) == SERVING:
                    break
            except grpc.RpcError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"server not SERVING in {timeout} s:\n{self.log()}")
            time.sleep(0.1)
        return self

    def log(self):
        return "".join(self._log_lines)

    def stub(self):
        return pb_grpc.MeshaeStub(self.channel)

    def cli(self, *args, check_rc=0, timeout=300, token_file=None):
        cmd = [CLI, "--server", self.address] + (["--token-file", token_file] if token_file else []) + list(args)
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
        if check_rc is not None and p.returncode != check_rc:
            raise AssertionError(f"{' '.join(cmd)}: exit {p.returncode}, expected {check_rc}\n"
                                 f"stdout: {p.stdout}\nstderr: {p.stderr[-3000:]}")
        return p

    def healthy(self, service=""):
        try:
            return health_status(self.channel, service=service) == SERVING
        except grpc.RpcError:
            return False

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout=60.0):
        """SIGTERM; returns the exit status."""
        if self.channel is not None:
            self.channel.close()
            self.channel = None
        if self.proc is None or self.proc.poll() is not None:
            return self.proc.returncode if self.proc else None
        self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"server did not stop within {timeout} s of SIGTERM")
        self._pump.join(5)
        return rc

    def kill9(self):
        if self.channel is not None:
            self.channel.close()
            self.channel = None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self._pump.join(5)


@contextlib.contextmanager
def running_server(store, **kwargs):
    """A started server; on exit, SIGTERM and assert a clean exit 0."""
    server = Server(store, **kwargs).start()
    try:
        yield server
    except BaseException:
        print("---- server log (tail) ----\n" + server.log()[-4000:], flush=True)
        if server.alive():
            server.stop()
        raise
    rc = server.stop()
    check(rc == 0, f"server exits 0 on SIGTERM (got {rc})")


def wait_operation(stub, op_id, timeout=300.0):
    deadline = time.monotonic() + timeout
    while True:
        op = stub.GetOperation(pb.GetOperationRequest(id=op_id), timeout=10)
        if op.done:
            return op
        if time.monotonic() > deadline:
            raise AssertionError(f"operation {op_id} not done in {timeout} s (state {op.state})")
        time.sleep(0.2)


def train(stub, name, dataset="synth", k1=12, k2=10, timeout=300.0):
    op = stub.Train(pb.TrainRequest(name=name, server_dataset=dataset, k1=k1, k2=k2), timeout=30)
    op = wait_operation(stub, op.id, timeout)
    check(op.state == pb.Operation.SUCCEEDED,
          f"training {name} on {dataset} succeeded (state {op.state}, {op.error_message})")
    return op.result


def tempdir(prefix):
    d = tempfile.mkdtemp(prefix=prefix)
    _tempdirs.append(d)
    return d

"""Soak (opt-in: ctest -L soak, or scripts/soak): for MESHAE_SOAK_SECONDS (default 180), 8 clients mix valid,
hostile and cancelled calls against one server, with a new version published at a third of the time and the server
restarted (SIGTERM, then a new one on the same store) at two thirds. Asserts: no call is answered INTERNAL or
UNKNOWN (nor UNAVAILABLE outside the restart), the server's resident memory stays within a bound of what it held
after warming up, and every published version loads and serves at the end. Prints the figures docs/benchmarks.md
records ("Soak")."""

import collections
import os
import random
import re
import threading
import time
import urllib.request

import grpc

import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check, pb  # noqa: E402

SECONDS = float(os.environ.get("MESHAE_SOAK_SECONDS", "180"))
CLIENTS = 8
# After warming up (operators of every mesh cached, both models loaded), resident memory may grow by this much:
# allocator slack and gRPC's buffers, not a leak that grows with the number of calls.
RSS_SLACK_FACTOR = 1.25
RSS_SLACK_BYTES = 96 << 20


def rss_bytes(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


class Load:
    """The mixed calls, each judged by the codes it may end with."""

    def __init__(self, meshes, tetra, code):
        self.meshes, self.tetra, self.code = meshes, tetra, code
        self.lock = threading.Lock()
        self.counts = collections.Counter()
        self.bad = []
        self.latencies = []
        self.restarting = threading.Event()

    def calls(self, stub):
        mesh = random.choice(self.meshes)
        m = pb.ModelRef(name="m")
        good = {grpc.StatusCode.OK, grpc.StatusCode.RESOURCE_EXHAUSTED}
        return [
            ("encode", good, lambda: stub.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=mesh)), timeout=60)),
            ("decode", good, lambda: stub.Decode(pb.DecodeRequest(code=self.code), timeout=60)),
            ("encode-deadline", good | {grpc.StatusCode.DEADLINE_EXCEEDED},
             lambda: stub.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=mesh)), timeout=0.02)),
            ("garbage-draco", {grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.RESOURCE_EXHAUSTED},
             lambda: stub.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=os.urandom(random.randint(1, 4096)))),
                                 timeout=60)),
            ("truncated-draco", {grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.RESOURCE_EXHAUSTED},
             lambda: stub.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=mesh[: len(mesh) // 2])), timeout=60)),
            ("trailing-bytes", {grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.RESOURCE_EXHAUSTED},
             lambda: stub.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=mesh + b"\0" * 1000)), timeout=60)),
            ("tetrahedron", {grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.RESOURCE_EXHAUSTED},
             lambda: stub.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=self.tetra)), timeout=60)),
            ("unknown-model", {grpc.StatusCode.NOT_FOUND, grpc.StatusCode.RESOURCE_EXHAUSTED},
             lambda: stub.Encode(pb.EncodeRequest(model=pb.ModelRef(name="nope" + "x" * random.randint(0, 5000)),
                                                  mesh=pb.Mesh(draco=mesh)), timeout=60)),
            ("bad-code", {grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.RESOURCE_EXHAUSTED},
             lambda: stub.Decode(pb.DecodeRequest(code=pb.LatentCode(model="m", model_version=self.code.model_version,
                                                                     rows=3, cols=2, values=[1.0] * 5)), timeout=60)),
            ("huge-weights", {grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.RESOURCE_EXHAUSTED},
             lambda: list(stub.Combine(pb.CombineRequest(
                 model=m, inputs=[pb.LatentInput(code=self.code)] * 2,
                 combinations=[pb.CombineRequest.Combination(weights=[1e300, 1e300])]), timeout=60))),
            ("unknown-operation", {grpc.StatusCode.NOT_FOUND},
             lambda: stub.GetOperation(pb.GetOperationRequest(id="op-" + "%08x" % random.getrandbits(32)), timeout=10)),
        ]

    def run(self, address_of, stop):
        channel, address = None, None
        while not stop.is_set():
            if address != address_of():
                if channel is not None:
                    channel.close()
                address = address_of()
                channel = grpc.insecure_channel(address)
                stub = harness.pb_grpc.MeshaeStub(channel)
            name, allowed, call = random.choice(self.calls(stub))
            t0 = time.monotonic()
            try:
                call()
                code = grpc.StatusCode.OK
            except grpc.RpcError as e:
                code, details = e.code(), e.details()
            seconds = time.monotonic() - t0
            if code in (grpc.StatusCode.RESOURCE_EXHAUSTED, grpc.StatusCode.UNAVAILABLE):
                time.sleep(random.uniform(0.02, 0.08))  # as a client should: the server asked it to wait
            with self.lock:
                self.counts[(name, code.name)] += 1
                if name == "encode" and code == grpc.StatusCode.OK:
                    self.latencies.append(seconds)
                restart_window = self.restarting.is_set()
                if code not in allowed and not (restart_window and code in (grpc.StatusCode.UNAVAILABLE,
                                                                           grpc.StatusCode.CANCELLED)):
                    self.bad.append(f"{name}: {code.name}: {details if code != grpc.StatusCode.OK else ''}"[:300])
        if channel is not None:
            channel.close()


def scrape(log):
    m = re.search(r"meshae-server metrics on (\S+):(\d+)", log)
    if not m:
        return ""
    with urllib.request.urlopen(f"http://127.0.0.1:{m.group(2)}/metrics", timeout=10) as r:
        return r.read().decode()


def main():
    tmp = harness.tempdir("meshae-soak-")
    data_root = os.path.join(tmp, "data")
    shapes = harness.make_synth(data_root)
    store = os.path.join(tmp, "store")
    meshes = [harness.to_draco(os.path.join(shapes, n), tmp)
              for n in ("star_003.off", "worm_003.off", "quadruped_003.off", "star_002.off")]
    tetra = harness.tetrahedron_draco(tmp)
    extra = ["--metrics-listen", "127.0.0.1:0", "--shutdown-grace-seconds", "3"]

    server = harness.Server(store, data_root=data_root, workers=2, queue=4, rescan_seconds=1, extra=extra).start()
    current = {"server": server}
    try:
        harness.train(server.stub(), "m")
        code = server.stub().Encode(pb.EncodeRequest(model=pb.ModelRef(name="m"), mesh=pb.Mesh(draco=meshes[0])),
                                    timeout=120).code
        load = Load(meshes, tetra, code)
        stop = threading.Event()
        clients = [threading.Thread(target=load.run, args=(lambda: current["server"].address, stop))
                   for _ in range(CLIENTS)]
        t0 = time.monotonic()
        for c in clients:
            c.start()
        rss = []  # (seconds, bytes, which server)
        published = restarted = False
        warm = None
        while time.monotonic() - t0 < SECONDS:
            time.sleep(2)
            elapsed = time.monotonic() - t0
            rss.append((elapsed, rss_bytes(current["server"].proc.pid), id(current["server"])))
            if warm is None and elapsed > min(30, SECONDS / 6):
                warm = rss[-1][1]
            if not published and elapsed > SECONDS / 3:
                published = True
                v = harness.train(current["server"].stub(), "m", timeout=SECONDS)  # under load
                print(f"{elapsed:.0f} s: published m version {v.version} under load", flush=True)
            if not restarted and elapsed > 2 * SECONDS / 3:
                restarted = True
                metrics = scrape(current["server"].log())
                load.restarting.set()
                rc = current["server"].stop(timeout=60)
                check(rc == 0, f"the first server stopped cleanly under load (exit {rc})")
                current["server"] = harness.Server(store, data_root=data_root, workers=2, queue=4, rescan_seconds=1,
                                                   extra=extra).start()
                time.sleep(2)
                load.restarting.clear()
                warm_second = rss_bytes(current["server"].proc.pid)
                print(f"{elapsed:.0f} s: restarted on the same store", flush=True)
        stop.set()
        for c in clients:
            c.join()
        final_metrics = scrape(current["server"].log())

        total = sum(load.counts.values())
        print(f"{total} calls in {SECONDS:.0f} s by {CLIENTS} clients:", flush=True)
        for (name, code_name), n in sorted(load.counts.items()):
            print(f"  {name:18s} {code_name:20s} {n}", flush=True)
        lat = sorted(load.latencies)
        if lat:
            print(f"valid Encode OK: {len(lat)}, p50 {lat[len(lat) // 2] * 1000:.0f} ms, "
                  f"p99 {lat[int(len(lat) * 0.99)] * 1000:.0f} ms", flush=True)
        first = [b for _, b, s in rss if s == id(server)]
        second = [b for _, b, s in rss if s != id(server)]
        print(f"server RSS: first {warm / 2**20:.0f} MiB after warm-up, max {max(first) / 2**20:.0f} MiB; "
              f"second {warm_second / 2**20:.0f} MiB at start, max {max(second or [0]) / 2**20:.0f} MiB", flush=True)
        print("requests_total lines of the first server: " +
              str(len([ln for ln in metrics.splitlines() if ln.startswith("meshae_requests_total")])), flush=True)

        check(not load.bad, f"no call answered outside its allowed codes ({len(load.bad)}: {load.bad[:5]})")
        check(not any(c in ("INTERNAL", "UNKNOWN") for (_, c) in load.counts), "no INTERNAL or UNKNOWN answer")
        check(load.counts[("encode", "OK")] > 0 and load.counts[("decode", "OK")] > 0, "valid calls were served")
        check(max(first) <= warm * RSS_SLACK_FACTOR + RSS_SLACK_BYTES,
              f"the first server's memory stayed within the bound ({max(first) / 2**20:.0f} MiB vs "
              f"{warm / 2**20:.0f} MiB after warm-up)")
        check('code="INTERNAL"' not in final_metrics and 'code="UNKNOWN"' not in final_metrics,
              "the metrics agree: no INTERNAL or UNKNOWN")
        check("meshae_requests_total" in metrics, "the metrics endpoint answered under load")
    finally:
        if current["server"].alive():
            current["server"].stop(timeout=60)

    # Every published version is intact: a fresh server loads every one, refuses none, and each serves.
    with harness.running_server(store, data_root=data_root) as fresh:
        s = fresh.stub()
        versions = list(s.GetModel(pb.ModelRef(name="m"), timeout=30).versions)
        check(versions == [1, 2], f"both published versions load ({versions})")
        check(fresh.healthy(), "the whole server is SERVING: no version refused")
        for v in versions:
            r = s.Encode(pb.EncodeRequest(model=pb.ModelRef(name="m", version=v), mesh=pb.Mesh(draco=meshes[0])),
                         timeout=120)
            s.Decode(pb.DecodeRequest(code=r.code), timeout=120)
        print(f"versions {versions} verified, loaded and served by a fresh server", flush=True)


if __name__ == "__main__":
    harness.run_main(main)

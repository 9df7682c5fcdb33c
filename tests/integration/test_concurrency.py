"""16 Python clients x 20 Encode calls against a worker pool of 2 with a queue of 2: every call either succeeds or
gets RESOURCE_EXHAUSTED at once, nothing else, and the server survives healthy."""

import collections
import os
import re
import threading
import time
import urllib.request

import grpc

import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check, pb  # noqa: E402

CLIENTS = 16
CALLS = 20


def main():
    tmp = harness.tempdir("meshae-conc-")
    data_root = os.path.join(tmp, "data")
    shapes = harness.make_synth(data_root)
    store = os.path.join(tmp, "store")
    meshes = [harness.to_draco(os.path.join(shapes, n), tmp) for n in ("star_003.off", "worm_003.off")]

    with harness.running_server(store, data_root=data_root, workers=2, queue=2,
                                extra=["--metrics-listen", "127.0.0.1:0"]) as server:
        harness.train(server.stub(), "m")
        counts = collections.Counter()
        others = []
        rejected_latency = []
        lock = threading.Lock()
        start = threading.Barrier(CLIENTS)

        def client(i):
            channel = grpc.insecure_channel(server.address)  # one connection per client
            stub = harness.pb_grpc.MeshaeStub(channel)
            start.wait()
            for j in range(CALLS):
                req = pb.EncodeRequest(model=pb.ModelRef(name="m"), mesh=pb.Mesh(draco=meshes[(i + j) % 2]),
                                       template_category=("star", "worm")[(i + j) % 2])
                t0 = time.monotonic()
                try:
                    r = stub.Encode(req, timeout=300)
                    ok = r.code.rows == 10 and len(r.code.values) == 30
                    with lock:
                        counts["OK" if ok else "OK-but-bad-code"] += 1
                except grpc.RpcError as e:
                    with lock:
                        counts[e.code().name] += 1
                        if e.code() == grpc.StatusCode.RESOURCE_EXHAUSTED:
                            rejected_latency.append(time.monotonic() - t0)
                        else:
                            others.append(f"client {i} call {j}: {e.code().name}: {e.details()}")
            channel.close()

        t0 = time.monotonic()
        threads = [threading.Thread(target=client, args=(i,)) for i in range(CLIENTS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.monotonic() - t0
        total = sum(counts.values())
        print(f"{total} calls in {wall:.1f} s: {dict(counts)}", flush=True)
        if rejected_latency:
            rejected_latency.sort()
            print(f"RESOURCE_EXHAUSTED latency: median {rejected_latency[len(rejected_latency) // 2] * 1e3:.1f} ms, "
                  f"max {rejected_latency[-1] * 1e3:.1f} ms", flush=True)
        check(total == CLIENTS * CALLS, f"all {CLIENTS * CALLS} calls answered ({total})")
        check(not others, "no code other than OK or RESOURCE_EXHAUSTED:\n  " + "\n  ".join(others[:20]))
        check(counts["OK-but-bad-code"] == 0, "every OK answer carries a 10 x 3 code")
        check(counts["OK"] > 0, f"some calls succeeded ({counts['OK']})")
        check(server.alive(), "the server did not crash")
        check(server.healthy(), "health SERVING after the load")
        r = server.stub().Encode(pb.EncodeRequest(model=pb.ModelRef(name="m"), mesh=pb.Mesh(draco=meshes[0])),
                                 timeout=120)
        check(r.code.rows == 10, "a normal Encode works after the load")

        # The metrics endpoint, scraped as Prometheus would, counts exactly what the clients saw.
        text = scrape_metrics(server)
        def sample(line_start):
            for line in text.splitlines():
                if line.startswith(line_start):
                    return float(line.rsplit(" ", 1)[1])
            return 0.0
        ok_count = sample('meshae_requests_total{code="OK",method="Encode"}')
        busy_count = sample('meshae_requests_total{code="RESOURCE_EXHAUSTED",method="Encode"}')
        print(f"metrics: Encode OK {ok_count:.0f}, RESOURCE_EXHAUSTED {busy_count:.0f}", flush=True)
        check(ok_count == counts["OK"] + 1 and busy_count == counts["RESOURCE_EXHAUSTED"],
              f"the metrics count the calls: OK {ok_count} (clients {counts['OK']} + 1 more), busy {busy_count} "
              f"(clients {counts['RESOURCE_EXHAUSTED']})")
        check(sample('meshae_request_duration_seconds_count{method="Encode"}') == ok_count + busy_count,
              "every Encode is in the latency histogram")
        check(sample('meshae_pool_workers{pool="latent"}') == 2 and sample('meshae_pool_capacity_units{pool="latent"}') == 2,
              "the pool gauges describe the server's pool")
        check(sample("meshae_operator_cache_misses_total") >= 2 and
              sample('meshae_operator_cache_hits_total{tier="memory"}') > 0, "the operator cache is counted")
        check(sample("meshae_store_models") == 1 and sample("meshae_store_refused_versions") == 0,
              "the store gauges")
        check(sample('meshae_training_operations{state="succeeded"}') == 1, "the training operation is counted")


def scrape_metrics(server):
    m = re.search(r"meshae-server metrics on (\S+):(\d+)", server.log())
    check(m is not None, "the server printed its metrics address")
    with urllib.request.urlopen(f"http://{m.group(1)}:{m.group(2)}/metrics", timeout=10) as r:
        check(r.status == 200 and "text/plain" in r.headers.get("Content-Type", ""), "GET /metrics: 200, text")
        return r.read().decode()


if __name__ == "__main__":
    harness.run_main(main)

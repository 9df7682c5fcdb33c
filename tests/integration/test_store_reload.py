"""Model store publish/reload: a new version appears while clients run with no failed call; a corrupted version is
refused and the previous one keeps serving; kill -9 during Train leaves the store loadable and unchanged."""

import json
import os
import shutil
import threading
import time

import grpc

import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check, pb  # noqa: E402


def served_versions(stub, name):
    return list(stub.GetModel(pb.ModelRef(name=name), timeout=30).versions)


def version_dirs(store, name):
    d = os.path.join(store, name)
    return sorted(e for e in os.listdir(d) if not e.startswith("."))


class EncodeLoop:
    """4 client threads looping Encode on model m, version 0 (the newest)."""

    def __init__(self, address, draco, threads=4):
        self.address, self.draco = address, draco
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.ok = 0
        self.busy = 0
        self.failures = []
        self.versions = {}
        self.threads = [threading.Thread(target=self.run) for _ in range(threads)]

    def run(self):
        channel = grpc.insecure_channel(self.address)
        stub = harness.pb_grpc.MeshaeStub(channel)
        while not self.stop.is_set():
            try:
                r = stub.Encode(pb.EncodeRequest(model=pb.ModelRef(name="m", version=0), mesh=pb.Mesh(draco=self.draco),
                                                 template_category="star"), timeout=120)
                with self.lock:
                    self.ok += 1
                    self.versions[r.code.model_version] = self.versions.get(r.code.model_version, 0) + 1
            except grpc.RpcError as e:
                with self.lock:
                    if e.code() == grpc.StatusCode.RESOURCE_EXHAUSTED:
                        self.busy += 1
                    else:
                        self.failures.append(f"{e.code().name}: {e.details()}")
        channel.close()

    def __enter__(self):
        for t in self.threads:
            t.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        for t in self.threads:
            t.join()


def main():
    tmp = harness.tempdir("meshae-store-")
    data_root = os.path.join(tmp, "data")
    shapes = harness.make_synth(data_root)
    store = os.path.join(tmp, "store")
    star = harness.to_draco(os.path.join(shapes, "star_003.off"), tmp)

    with harness.running_server(store, data_root=data_root, workers=2, queue=64, rescan_seconds=1) as server:
        s = server.stub()
        harness.train(s, "m")
        check(served_versions(s, "m") == [1], "m version 1 served")

        # 1. Publish v2 while 4 clients encode on the newest version.
        with EncodeLoop(server.address, star) as loop:
            time.sleep(2)
            harness.train(s, "m")
            deadline = time.monotonic() + 10
            while s.GetModel(pb.ModelRef(name="m"), timeout=30).version != 2 and time.monotonic() < deadline:
                time.sleep(0.2)
            # Keep encoding until some calls have seen v2.
            deadline = time.monotonic() + 60
            while loop.versions.get(2, 0) < 4 and time.monotonic() < deadline:
                time.sleep(0.2)
        print(f"encode loop during publish: {loop.ok} ok, {loop.busy} busy, versions {loop.versions}", flush=True)
        check(not loop.failures, f"no Encode failed while v2 was published ({loop.failures[:5]})")
        info = s.GetModel(pb.ModelRef(name="m"), timeout=30)
        check(info.version == 2 and list(info.versions) == [1, 2], f"GetModel: version 2, versions [1, 2] ({info.version}, {list(info.versions)})")
        check(loop.versions.get(1, 0) > 0 and loop.versions.get(2, 0) > 0,
              f"the clients got codes of v1 and then v2 ({loop.versions})")

        # 2. A corrupt copy of v2 as v3 (manifest says version 3; one byte of a data file flipped): refused.
        staging = os.path.join(store, "m", ".copy-3")
        shutil.copytree(os.path.join(store, "m", "2"), staging)
        manifest_path = os.path.join(staging, "manifest.json")
        with open(manifest_path) as f:
            manifest = json.load(f)
        manifest["version"] = 3
        with open(manifest_path, "w") as f:
            json.dump(manifest, f, indent=2)
        victim = os.path.join(staging, "basis", "template-0.bin")
        with open(victim, "r+b") as f:
            f.seek(1000)
            b = f.read(1)
            f.seek(1000)
            f.write(bytes([b[0] ^ 0xFF]))
        os.rename(staging, os.path.join(store, "m", "3"))
        with EncodeLoop(server.address, star) as loop:
            time.sleep(3.5)  # > 3 rescans
        print(f"encode loop with the corrupt v3: {loop.ok} ok, {loop.busy} busy, versions {loop.versions}", flush=True)
        info = s.GetModel(pb.ModelRef(name="m"), timeout=30)
        check(info.version == 2 and 3 not in info.versions, f"the corrupt v3 is refused: GetModel newest 2 ({list(info.versions)})")
        listed = {x.name: x.version for x in s.ListModels(pb.ListModelsRequest(), timeout=30).models}
        check(listed.get("m") == 2, f"ListModels: m newest version 2 ({listed})")
        check(not loop.failures and loop.ok > 0 and set(loop.versions) == {2},
              f"Encode keeps working on v2 ({loop.ok} ok, versions {loop.versions}, failures {loop.failures[:3]})")
        try:
            s.GetModel(pb.ModelRef(name="m", version=3), timeout=30)
            got = grpc.StatusCode.OK
        except grpc.RpcError as e:
            got = e.code()
        check(got == grpc.StatusCode.NOT_FOUND, f"GetModel m v3: NOT_FOUND ({got.name})")
        refused = [ln for ln in server.log().splitlines() if "refus" in ln.lower() and "3" in ln]
        print("server log on v3: " + (refused[0] if refused else "(nothing)"), flush=True)
        check(bool(refused), "the server logged why it refused v3")
        check(not server.healthy(), "health of the whole server is NOT_SERVING while m's newest version is refused")
        check(not server.healthy(harness.model_health_service("m")), "health of model m is NOT_SERVING")
        check(server.healthy(harness.SERVING_SERVICE), "health of meshae.v1.Meshae (the probes') stays SERVING")

        # 2b. The refused v3 removed: m serves its newest version again and health says so.
        shutil.rmtree(os.path.join(store, "m", "3"))
        deadline = time.monotonic() + 30
        while not server.healthy() and time.monotonic() < deadline:
            time.sleep(0.2)
        check(server.healthy() and server.healthy(harness.model_health_service("m")),
              "health SERVING again once the refused v3 is gone")

    # 3. kill -9 during Train, early (first RUNNING) and late (the basis / publish stage); a restart on the same
    # store serves exactly what was there before.
    for when in ("early", "late"):
        kill_during_train(store, data_root, star, when)

    with harness.running_server(store, data_root=data_root, rescan_seconds=1) as server:
        s = server.stub()
        before = served_versions(s, "m")
        res = harness.train(s, "m")
        check(res.version == max(int(d) for d in version_dirs(store, "m")) and res.version > max(before),
              f"a new Train after the crashes publishes a fresh version ({res.version}; before {before})")
        check(served_versions(s, "m") == before + [res.version], f"served versions now {before + [res.version]}")


def kill_during_train(store, data_root, star, when):
    server = harness.Server(store, data_root=data_root, rescan_seconds=1).start()
    try:
        s = server.stub()
        before_versions = served_versions(s, "m")
        before_dirs = version_dirs(store, "m")
        check(before_versions == [1, 2], f"[{when}] the server serves m versions [1, 2] ({before_versions})")
        op = s.Train(pb.TrainRequest(name="m", server_dataset="synth", k1=12, k2=10), timeout=30)
        wanted = ("basis", "publish") if when == "late" else None
        deadline = time.monotonic() + 120
        while True:
            op = s.GetOperation(pb.GetOperationRequest(id=op.id), timeout=10)
            if op.done or time.monotonic() > deadline:
                break
            if op.state == pb.Operation.RUNNING and (wanted is None or op.stage in wanted):
                break
            time.sleep(0.005)
        check(op.state == pb.Operation.RUNNING and not op.done,
              f"[{when}] the Train operation is RUNNING at the kill (stage {op.stage!r}, step {op.step}/{op.total_steps})")
        if when == "early":
            time.sleep(0.5)  # into the job's work
        server.kill9()
        print(f"[{when}] SIGKILL at stage {op.stage!r}; store/m now holds {sorted(os.listdir(os.path.join(store, 'm')))}",
              flush=True)
    except BaseException:
        print("---- server log (tail) ----\n" + server.log()[-4000:], flush=True)
        if server.alive():
            server.kill9()
        raise

    with harness.running_server(store, data_root=data_root, rescan_seconds=1) as server:
        s = server.stub()
        check(server.healthy(), f"[{when}] the server restarted on the killed store is SERVING")
        after = served_versions(s, "m")
        check(after == before_versions, f"[{when}] it serves the same versions as before the Train ({after})")
        leftover = version_dirs(store, "m")
        check(leftover == before_dirs, f"[{when}] no new version directory (non-staging) appeared ({leftover} vs {before_dirs})")
        r = s.Encode(pb.EncodeRequest(model=pb.ModelRef(name="m"), mesh=pb.Mesh(draco=star), template_category="star"),
                     timeout=120)
        check(r.code.model_version == 2, f"[{when}] Encode on the restarted server uses v2 ({r.code.model_version})")
        # The killed Train is known to the restarted server, as interrupted, not NOT_FOUND like a mistyped id.
        got = s.GetOperation(pb.GetOperationRequest(id=op.id), timeout=10)
        check(got.state == pb.Operation.INTERRUPTED and got.done and got.model_name == "m",
              f"[{when}] GetOperation {op.id} after the restart: INTERRUPTED ({pb.Operation.State.Name(got.state)})")
        check(f"resume_operation {op.id}" in got.error_message,
              f"[{when}] its error says how to resume it ({got.error_message!r})")
        if when == "late":
            # Resumed with the CLI: the same operation, its own request, to a published version.
            p = server.cli("train", "--resume", op.id, "--wait", timeout=300)
            done = s.GetOperation(pb.GetOperationRequest(id=op.id), timeout=10)
            check(done.state == pb.Operation.SUCCEEDED and done.resumptions == 1 and
                  done.result.version > max(before_versions),
                  f"[{when}] meshae train --resume {op.id}: SUCCEEDED as version {done.result.version} "
                  f"after {done.resumptions} resumption ({p.stdout.strip()})")
            check(served_versions(s, "m") == before_versions + [done.result.version],
                  f"[{when}] the resumed operation's version is served")

if __name__ == "__main__":
    harness.run_main(main)

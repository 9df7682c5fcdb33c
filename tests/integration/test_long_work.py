"""Long work is interruptible: an Encode of a large mesh whose client gave up (deadline) frees its worker within a
fraction of the time the whole Encode takes, so a normal Encode behind it is answered; and SIGTERM during a large
Encode ends the server within its grace period plus a little, not after the Encode."""

import math
import os
import threading
import time

import grpc

import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check, pb  # noqa: E402


def lumpy_sphere(subdivisions, seed):
    """An icosphere with a seeded bump field: a different mesh (and operators) for every seed."""
    t = (1 + 5 ** 0.5) / 2
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
             (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [tuple(c / math.sqrt(sum(x * x for x in v)) for c in v) for v in verts]
    for _ in range(subdivisions):
        mid = {}

        def midpoint(a, b):
            key = (a, b) if a < b else (b, a)
            if key not in mid:
                p = [(verts[a][i] + verts[b][i]) / 2 for i in range(3)]
                n = math.sqrt(sum(x * x for x in p))
                verts.append(tuple(x / n for x in p))
                mid[key] = len(verts) - 1
            return mid[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    out = []
    for x, y, z in verts:
        r = 1 + 0.08 * math.sin(3 * x + seed) * math.cos(2 * y - seed) + 0.05 * math.sin(5 * z + 2 * seed)
        out.append((x * r, y * r * 1.3, z * r * 0.8))
    return out, faces


def big_draco(tmp, seed, subdivisions=6):
    path = os.path.join(tmp, f"big_{seed}.off")
    harness.write_off(path, *lumpy_sphere(subdivisions, seed))
    return harness.to_draco(path, tmp)


def encode(stub, draco, timeout):
    return stub.Encode(pb.EncodeRequest(model=pb.ModelRef(name="m"), mesh=pb.Mesh(draco=draco)), timeout=timeout)


def main():
    tmp = harness.tempdir("meshae-long-")
    data_root = os.path.join(tmp, "data")
    shapes = harness.make_synth(data_root)
    store = os.path.join(tmp, "store")
    small = harness.to_draco(os.path.join(shapes, "star_003.off"), tmp)
    bigs = [big_draco(tmp, seed) for seed in range(4)]  # 40962 vertices each, every one a new eigensolve

    with harness.running_server(store, data_root=data_root, workers=2, queue=8) as server:
        s = server.stub()
        harness.train(s, "m")
        encode(s, small, 120)  # the small mesh's operators are cached from here on

        t0 = time.monotonic()
        r = encode(s, bigs[0], 600)
        full = time.monotonic() - t0
        print(f"a whole Encode of the {r.vertices}-vertex mesh: {full:.1f} s", flush=True)
        check(full > 2.0, f"the large Encode takes long enough to test its cancellation ({full:.1f} s)")

        # Two clients give up after a fraction of that; a normal Encode sent just after them must not wait for the
        # whole of their work.
        deadline = full / 5
        codes = []

        def give_up(draco):
            try:
                encode(s, draco, deadline)
                codes.append("OK")
            except grpc.RpcError as e:
                codes.append(e.code().name)

        threads = [threading.Thread(target=give_up, args=(d,)) for d in bigs[1:3]]
        for th in threads:
            th.start()
        time.sleep(0.2)
        t1 = time.monotonic()
        encode(s, small, 600)
        waited = time.monotonic() - t1
        for th in threads:
            th.join()
        print(f"deadline {deadline:.1f} s: {codes}; the normal Encode behind them took {waited:.1f} s", flush=True)
        check(codes == ["DEADLINE_EXCEEDED"] * 2, f"both large Encodes ended at their deadline ({codes})")
        check(waited < deadline + full / 2,
              f"the normal Encode was answered {waited:.1f} s later, not after the abandoned work ({full:.1f} s)")

    # SIGTERM while a large Encode runs: the grace ends it (its call is cancelled, the eigensolve stops), and the
    # server exits 0 within the grace plus a little, not after the Encode.
    grace = 1.0
    server = harness.Server(store, data_root=data_root, workers=1,
                            extra=["--shutdown-grace-seconds", str(grace)]).start()
    try:
        # Its own channel: the harness's stop() closes the server's, which would cancel the call from this side.
        channel = grpc.insecure_channel(server.address)
        s = harness.pb_grpc.MeshaeStub(channel)
        result = []
        th = threading.Thread(target=lambda: result.append(_code(lambda: encode(s, bigs[3], 600))))
        th.start()
        time.sleep(min(1.0, full / 4))
        t2 = time.monotonic()
        rc = server.stop(timeout=grace + full)
        stopped = time.monotonic() - t2
        th.join()
        print(f"SIGTERM during a large Encode: exit {rc} after {stopped:.1f} s (grace {grace} s); the call: {result}",
              flush=True)
        channel.close()
        check(rc == 0, f"the server exited 0 ({rc})")
        check(stopped >= grace * 0.8, f"it gave the running call its grace ({stopped:.1f} s of {grace} s)")
        check(stopped < grace + full / 2, f"it stopped in {stopped:.1f} s, not after the Encode ({full:.1f} s)")
        check(result and result[0] != "OK", f"the abandoned Encode was not answered OK ({result})")
    finally:
        if server.alive():
            server.kill9()


def _code(call):
    try:
        call()
        return "OK"
    except grpc.RpcError as e:
        return e.code().name


if __name__ == "__main__":
    harness.run_main(main)

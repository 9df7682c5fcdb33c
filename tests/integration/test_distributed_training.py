"""Data-parallel training through meshae-lab as real processes on loopback (issue 24): two ranks of batch 1 train
like one process of batch 2 (the same epoch losses); rank 0 alone writes the model, which records the world size;
a rank killed mid-training makes the other exit non-zero within the collective timeout, naming it, with nothing
written; ranks whose operator caches are not shared still train the same; the unsupervised pipeline (a matcher, then
the autoencoder on its maps) trains on 2 ranks as on 1; and the group started again with --resume continues from
rank 0's last checkpoint and writes the model."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check  # noqa: E402


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def common(data, epochs):
    return [harness.LAB, "train", "--dataset", data, "--model", "autoencoder", "--epochs", str(epochs),
            "--width", "16", "--blocks", "1", "--k1", "10", "--k2", "8", "--features", "6", "--seed", "3",
            "--lr-step", "100", "--torch-threads", "1", "--checkpoint-every", "1", "--json"]


def ranks(data, out, epochs, port, extra=(), per_rank=lambda r: []):
    procs = []
    for r in (0, 1):
        cmd = common(data, epochs) + ["--out", out, "--batch", "1", "--world-size", "2", "--rank", str(r),
                                      "--master", f"127.0.0.1:{port}", "--collective-timeout", "20", *extra,
                                      *per_rank(r)]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    return procs


def main():
    tmp = harness.tempdir("meshae-dist-")
    data = os.path.join(tmp, "synth")
    subprocess.run([harness.LAB, "synth", data, "--shapes-per-category", "3", "--min-vertices", "300",
                    "--max-vertices", "380"], check=True, stdout=subprocess.DEVNULL)

    # One process with batch 2, then two ranks with batch 1 each.
    single = subprocess.run(common(data, 4) + ["--out", os.path.join(tmp, "single"), "--batch", "2"],
                            capture_output=True, text=True)
    check(single.returncode == 0, f"one process trains (batch 2): {single.stderr[-400:]}")
    single_losses = json.loads(single.stdout)["training"]["epoch_losses"]

    out = os.path.join(tmp, "dist")
    procs = ranks(data, out, 4, free_port())
    results = [p.communicate(timeout=240) for p in procs]
    check(all(p.returncode == 0 for p in procs), f"both ranks finish: {results[0][1][-300:]} | {results[1][1][-300:]}")
    rank0, rank1 = json.loads(results[0][0]), json.loads(results[1][0])
    check(rank1["wrote"] is None and rank1["rank"] == 1, "rank 1 writes nothing")
    training = rank0["training"]
    check(training["world_size"] == 2 and training["examples_per_step"] == 2,
          "the model records 2 ranks and 2 examples per step")
    losses = training["epoch_losses"]
    worst = max(abs(a - b) / b for a, b in zip(losses, single_losses))
    check(len(losses) == len(single_losses) and worst < 1e-4,
          f"2 ranks of batch 1 train like 1 process of batch 2 (epoch losses within {worst:.2e} relative)")
    with open(os.path.join(out, "manifest.json")) as f:
        check(json.load(f)["training"]["world_size"] == 2, "rank 0 wrote the model directory")
    check("[epoch" not in results[1][1] and "[epoch" in results[0][1], "only rank 0 shows progress")

    # Operator cache directories that are not shared (one per rank): each rank computes the operators the other's
    # directory has, and the training is the same.
    own = os.path.join(tmp, "own-caches")
    procs = ranks(data, own, 4, free_port(),
                  per_rank=lambda r: ["--operator-cache", os.path.join(tmp, f"rank{r}-operators")])
    results = [p.communicate(timeout=240) for p in procs]
    check(all(p.returncode == 0 for p in procs),
          f"ranks with their own operator caches finish: {results[0][1][-300:]} | {results[1][1][-300:]}")
    own_losses = json.loads(results[0][0])["training"]["epoch_losses"]
    worst = max(abs(a - b) / b for a, b in zip(own_losses, single_losses))
    check(worst < 1e-4, f"... and train like 1 process of batch 2 (epoch losses within {worst:.2e} relative)")
    check(all("do not share the operator cache directory" in err for _, err in results),
          "each rank warns that the operator cache directories are not shared")

    # The unsupervised pipeline (--maps learned: a matcher trained first, the basis built on its maps): 2 ranks of
    # batch 1 train both stages like 1 process of batch 2.
    learned = ["--maps", "learned", "--matcher-epochs", "3"]
    single = subprocess.run(common(data, 3) + ["--out", os.path.join(tmp, "learned-single"), "--batch", "2", *learned],
                            capture_output=True, text=True)
    check(single.returncode == 0, f"one process trains the unsupervised pipeline: {single.stderr[-400:]}")
    procs = ranks(data, os.path.join(tmp, "learned-dist"), 3, free_port(), extra=learned)
    results = [p.communicate(timeout=240) for p in procs]
    check(all(p.returncode == 0 for p in procs),
          f"both ranks train the unsupervised pipeline: {results[0][1][-300:]} | {results[1][1][-300:]}")
    one, two = json.loads(single.stdout)["training"], json.loads(results[0][0])["training"]
    for stage, a, b in (("matcher", one["matcher"]["epoch_losses"], two["matcher"]["epoch_losses"]),
                        ("autoencoder", one["epoch_losses"], two["epoch_losses"])):
        worst = max(abs(x - y) / abs(x) for x, y in zip(a, b))
        check(len(a) == len(b) and worst < 1e-4,
              f"... its {stage} stage as 1 process of batch 2 (epoch losses within {worst:.2e} relative)")
    check(two["matcher"]["world_size"] == 2, "the matcher stage trained on both ranks")

    # A rank killed mid-training: the other fails within the timeout, naming it; nothing is written.
    killed_out = os.path.join(tmp, "killed")
    checkpoint = killed_out + ".checkpoints/checkpoint.pt"
    port = free_port()
    procs = ranks(data, killed_out, 25, port)
    deadline = time.monotonic() + 180
    while not os.path.exists(checkpoint) and time.monotonic() < deadline and procs[0].poll() is None:
        time.sleep(0.2)
    check(os.path.exists(checkpoint), "rank 0 wrote a checkpoint")
    procs[1].send_signal(signal.SIGKILL)
    killed_at = time.monotonic()
    _, err0 = procs[0].communicate(timeout=60)
    procs[1].communicate()
    waited = time.monotonic() - killed_at
    check(procs[0].returncode != 0, f"rank 0 exits non-zero after rank 1 is killed (status {procs[0].returncode})")
    check(waited < 20 + 10, f"... within the collective timeout (after {waited:.1f} s)")
    check("rank 1 vanished" in err0, f"... naming rank 1: {err0.strip().splitlines()[-1][:300]}")
    check(not os.path.exists(killed_out), "nothing was written")

    # The group again, with --resume: it continues after rank 0's last checkpoint and writes the model.
    procs = ranks(data, killed_out, 25, free_port(), extra=["--resume"])
    results = [p.communicate(timeout=240) for p in procs]
    check(all(p.returncode == 0 for p in procs), f"the resumed group finishes: {results[0][1][-300:]}")
    resumed = json.loads(results[0][0])["training"]
    check(resumed["resumed_from_epoch"] >= 1 and resumed["epochs_run"] == 25 - resumed["resumed_from_epoch"],
          f"it resumed after epoch {resumed['resumed_from_epoch']} and ran the rest")
    check(os.path.exists(os.path.join(killed_out, "manifest.json")), "and rank 0 wrote the model")

    # A rank started with other settings is refused by both.
    procs = []
    port = free_port()
    for r, epochs in ((0, 3), (1, 4)):
        cmd = common(data, epochs) + ["--out", os.path.join(tmp, "mismatch"), "--world-size", "2", "--rank", str(r),
                                      "--master", f"127.0.0.1:{port}", "--collective-timeout", "20"]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results = [p.communicate(timeout=120) for p in procs]
    check(all(p.returncode != 0 for p in procs) and all("disagrees with rank 0" in e for _, e in results),
          "ranks started with different epochs are refused on both, naming the one that differs")


if __name__ == "__main__":
    harness.run_main(main)

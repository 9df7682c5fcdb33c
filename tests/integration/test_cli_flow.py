"""The main job through the C++ CLI on loopback: health, models, train --wait, encode, decode, interpolate, match,
batch encode with a failing input."""

import json
import os
import shutil

import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check  # noqa: E402


def main():
    tmp = harness.tempdir("meshae-cli-")
    data_root = os.path.join(tmp, "data")
    shapes = harness.make_synth(data_root)
    store = os.path.join(tmp, "store")
    work = os.path.join(tmp, "work")
    os.makedirs(work)

    with harness.running_server(store, data_root=data_root) as server:
        p = server.cli("health")
        check("SERVING" in p.stdout, "meshae health: exit 0, SERVING")

        p = server.cli("models", "--json")
        check(json.loads(p.stdout) == [], "meshae models --json on an empty store: []")
        p = server.cli("models")
        check(p.returncode == 0, "meshae models on an empty store: exit 0")

        server.cli("train", "--name", "m", "--server-dataset", "synth", "--k1", "12", "--k2", "10", "--wait",
                   timeout=600)
        check(True, "meshae train --server-dataset synth --wait: exit 0")

        models = json.loads(server.cli("models", "--json").stdout)
        check(len(models) == 1 and models[0]["name"] == "m", f"models --json lists model m ({[x['name'] for x in models]})")
        m = models[0]
        check(m["kind"] == "linear" and m["version"] == 1, f"model m: kind linear, version 1 ({m['kind']}, {m['version']})")
        check(m["latent_rows"] == 10 and m["latent_cols"] == 3, "model m: latent 10 x 3")
        templates = {t["category"]: t for t in m["templates"]}
        check(set(templates) == {"worm", "star", "quadruped"}, f"model m: one template per category ({sorted(templates)})")

        # Held out of the default split: the last shape of each category.
        mesh_a = os.path.join(shapes, "star_003.off")
        mesh_b = os.path.join(shapes, "worm_003.off")
        code_path = os.path.join(work, "code.json")
        server.cli("encode", mesh_a, "--model", "m", "--out", code_path)
        with open(code_path) as f:
            code = json.load(f)
        check(code["model"] == "m" and code["model_version"] == 1, "encode: CODE.json names model m version 1")
        check(code["rows"] == 10 and code["cols"] == 3 and len(code["values"]) == 30, "encode: 10 x 3 values")
        check(code["template_category"] == "star", f"encode: star_003 matched to template star ({code['template_category']})")

        out_ply = os.path.join(work, "decoded.ply")
        server.cli("decode", code_path, "--out", out_ply)
        check(os.path.isfile(out_ply), "decode: the .ply exists")
        n = harness.ply_vertex_count(out_ply)
        check(n == templates["star"]["vertices"], f"decode: {n} vertices = the star template's {templates['star']['vertices']}")

        interp_dir = os.path.join(work, "interp")
        server.cli("interpolate", mesh_a, mesh_b, "--model", "m", "--steps", "5", "--out-dir", interp_dir)
        files = sorted(os.listdir(interp_dir))
        check(len(files) == 5, f"interpolate --steps 5: 5 files ({files})")

        map_path = os.path.join(work, "map.txt")
        src = os.path.join(shapes, "star_001.off")
        server.cli("match", src, mesh_a, "--out", map_path)
        with open(mesh_a) as f:
            f.readline()
            n_target = int(f.readline().split()[0])
        with open(src) as f:
            f.readline()
            n_source = int(f.readline().split()[0])
        with open(map_path) as f:
            lines = [ln for ln in f.read().splitlines() if ln.strip()]
        check(len(lines) == n_target, f"match: MAP.txt has one line per target vertex ({len(lines)} = {n_target})")
        check(all(0 <= int(ln) < n_source for ln in lines), "match: every line is a source vertex id")

        batch_dir = os.path.join(work, "batch")
        os.makedirs(batch_dir)
        for name in ("star_003.off", "worm_003.off", "quadruped_003.off"):
            shutil.copy(os.path.join(shapes, name), batch_dir)
        with open(os.path.join(batch_dir, "corrupt.off"), "w") as f:
            f.write("OFF\n100 100 0\n1 2 3\nnot a mesh\n")
        results = os.path.join(work, "results.jsonl")
        p = server.cli("batch", "encode", batch_dir, "--model", "m", "--jobs", "2", "--out", results, check_rc=None,
                       timeout=600)
        check(p.returncode == 1, f"batch encode with a corrupt input: exit 1 (got {p.returncode})")
        with open(results) as f:
            rows = [json.loads(ln) for ln in f if ln.strip()]
        check(len(rows) == 4, f"batch encode: one JSON line per input ({len(rows)})")
        by_input = {os.path.basename(r["input"]): r for r in rows}
        bad = by_input.get("corrupt.off", {})
        check(bad.get("status") not in (None, "ok") and bad.get("error"),
              f"batch encode: the corrupt file is reported as failed ({bad})")
        good = [r for k, r in by_input.items() if k != "corrupt.off"]
        check(all(r["status"] == "ok" for r in good), "batch encode: the other 3 inputs are ok (the batch continued)")

        p = server.cli("health")
        check("SERVING" in p.stdout, "health still SERVING at the end")


if __name__ == "__main__":
    harness.run_main(main)

"""The unsupervised pipeline end to end through the real server (issue 23): a synthetic collection with every label
taken out (no corres/, no canonical/, the manifest names neither) is a server dataset; one Train with maps
"learned" and no matcher_model trains the matcher, builds the basis on its maps and trains the autoencoder with the
distance loss, its stages and epoch losses watched; the loss falls; the published model encodes a shape it never
saw through the matcher it carries and decodes it back closer to the input (Chamfer distance: no label is needed
to score it either) than the same network untrained (same seed, learning rate 1e-12, built on the same matcher's
maps, lent by the first model); Interpolate works through it; and a request that sets both a matcher to reuse and
options for a new one is refused."""

import json
import math
import os
import shutil
import subprocess
import sys

import grpc

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check, pb  # noqa: E402

K1, K2, F = 12, 8, 6


def unlabelled_collection(root):
    """A synthetic collection (5 shapes of each category, the last held out) with every correspondence file
    removed."""
    subprocess.run([harness.LAB, "synth", root, "--shapes-per-category", "5", "--min-vertices", "300",
                    "--max-vertices", "380"], check=True, stdout=subprocess.DEVNULL)
    shutil.rmtree(os.path.join(root, "corres"))
    shutil.rmtree(os.path.join(root, "canonical"))
    path = os.path.join(root, "collection.json")
    with open(path) as f:
        manifest = json.load(f)
    for shape in manifest["shapes"]:
        shape.pop("correspondences", None)
        shape.pop("canonical", None)
    with open(path, "w") as f:
        json.dump(manifest, f)
    return manifest


def read_off(path):
    with open(path) as f:
        tokens = f.read().split()
    assert tokens[0] == "OFF", path
    n = int(tokens[1])
    return [tuple(float(x) for x in tokens[4 + 3 * i: 7 + 3 * i]) for i in range(n)]


def decoded_vertices(draco, tmp, name):
    drc = os.path.join(tmp, name + ".drc")
    off = os.path.join(tmp, name + ".off")
    with open(drc, "wb") as f:
        f.write(draco)
    subprocess.run([harness.LAB, "convert", drc, off], check=True, stdout=subprocess.DEVNULL)
    return read_off(off)


def chamfer(a, b):
    def one_way(src, dst):
        return sum(math.sqrt(min((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2 for q in dst))
                   for p in src) / len(src)
    return 0.5 * (one_way(a, b) + one_way(b, a))


def autoencoder_options(**kw):
    o = dict(latent_features=F, width=16, blocks=2, epochs=12, k_eig=32, seed=3, learning_rate=0.003,
             lr_step_epochs=1000)
    o.update(kw)
    return pb.AutoencoderOptions(**o)


def main():
    tmp = harness.tempdir("meshae-unsup-")
    data_root = os.path.join(tmp, "data")
    manifest = unlabelled_collection(os.path.join(data_root, "unlabelled"))
    held_out = [s["name"] for s in manifest["shapes"] if s["name"] in ("worm_004", "quadruped_004")]
    check(len(held_out) == 2, f"the collection has the held-out shapes ({held_out})")
    shapes = os.path.join(data_root, "unlabelled", "shapes")
    drc_dir = os.path.join(tmp, "drc")
    os.makedirs(drc_dir)
    store = os.path.join(tmp, "store")

    with harness.running_server(store, data_root=data_root, extra=["--torch-threads", "1"]) as server:
        s = server.stub()
        matcher = pb.MatcherOptions(k=12, width=16, blocks=1, features=16, epochs=4, shapes_per_step=3, seed=2)
        op = s.Train(pb.TrainRequest(name="unsup", server_dataset="unlabelled", kind="autoencoder", maps="learned",
                                     k1=K1, k2=K2, matcher=matcher, autoencoder=autoencoder_options()), timeout=30)
        seen = list(s.WatchOperation(pb.GetOperationRequest(id=op.id), timeout=280))
        last = seen[-1]
        check(last.done and last.state == pb.Operation.SUCCEEDED,
              f"the unsupervised job succeeded (state {last.state}, {last.error_message!r})")
        stages = []
        for u in seen:
            if not stages or stages[-1] != u.stage:
                stages.append(u.stage)
        check("matcher-training" in stages and "training" in stages
              and stages.index("matcher-training") < stages.index("training"),
              f"the matcher trained before the autoencoder ({stages})")
        check(all(u.epochs == 4 for u in seen if u.stage == "matcher-training"),
              "matcher-training updates carry the matcher's epochs")

        info = s.GetModel(pb.ModelRef(name="unsup"), timeout=30)
        training = json.loads(info.training_json)
        config = json.loads(info.config_json)
        check(config.get("maps") == "learned" and isinstance(config.get("matcher"), dict),
              "the model records learned maps and carries its matcher")
        check(training.get("ground_truth_edges") == 0 and training.get("learned_edges", 0) > 0,
              f"no ground truth was read ({training.get('ground_truth_edges')} gt, "
              f"{training.get('learned_edges')} learned edges)")
        check(training["matcher"].get("labels_read") is False and training["matcher"].get("trained_with_this_model"),
              "the matcher was trained in this job, without labels")
        check(training["options"].get("distance_loss_weight") == 10.0,
              "the distance loss is on at the paper's lambda = 10")
        losses = training["epoch_losses"]
        check(len(losses) == 12 and losses[-1] < 0.7 * losses[0],
              f"the autoencoder's loss falls ({losses[0]:.4g} -> {losses[-1]:.4g})")

        # The same network untrained (learning rate 1e-12: the initial weights), on the first model's matcher.
        op = s.Train(pb.TrainRequest(name="untrained", server_dataset="unlabelled", kind="autoencoder",
                                     maps="learned", matcher_model="unsup", k1=K1, k2=K2,
                                     autoencoder=autoencoder_options(epochs=1, learning_rate=1e-12)), timeout=30)
        op = harness.wait_operation(s, op.id, timeout=200)
        check(op.state == pb.Operation.SUCCEEDED, f"the untrained twin was published ({op.error_message!r})")

        errors = {"unsup": 0.0, "untrained": 0.0}
        for name in held_out:
            path = os.path.join(shapes, name + ".off")
            mesh = harness.to_draco(path, drc_dir)
            truth = read_off(path)
            for model in errors:
                enc = s.Encode(pb.EncodeRequest(model=pb.ModelRef(name=model), mesh=pb.Mesh(draco=mesh)), timeout=120)
                check(enc.template_category == name.split("_")[0],
                      f"{model}: {name} is matched to its category's template ({enc.template_category})")
                dec = s.Decode(pb.DecodeRequest(code=enc.code, template_category=enc.template_category,
                                                denormalize=enc.normalization), timeout=120)
                errors[model] += chamfer(decoded_vertices(dec.mesh.draco, tmp, f"{model}-{name}"), truth)
        check(errors["unsup"] < 0.8 * errors["untrained"],
              f"the trained model reconstructs unseen shapes better than untrained (Chamfer {errors['unsup']:.4g} "
              f"against {errors['untrained']:.4g})")

        worm4 = harness.to_draco(os.path.join(shapes, "worm_004.off"), drc_dir)
        worm1 = harness.to_draco(os.path.join(shapes, "worm_001.off"), drc_dir)
        items = list(s.Interpolate(pb.InterpolateRequest(
            model=pb.ModelRef(name="unsup"), a=pb.LatentInput(mesh=pb.Mesh(draco=worm4)),
            b=pb.LatentInput(mesh=pb.Mesh(draco=worm1)), steps=3), timeout=180))
        check(len(items) == 3 and all(len(i.mesh.draco) > 0 for i in items), "Interpolate through it streams 3 meshes")

        try:
            s.Train(pb.TrainRequest(name="both", server_dataset="unlabelled", kind="autoencoder", maps="learned",
                                    matcher_model="unsup", matcher=matcher), timeout=30)
            code, message = grpc.StatusCode.OK, ""
        except grpc.RpcError as e:
            code, message = e.code(), e.details()
        check(code == grpc.StatusCode.INVALID_ARGUMENT and "matcher_model" in message,
              f"a matcher to reuse and options for a new one: INVALID_ARGUMENT ({message!r})")


if __name__ == "__main__":
    harness.run_main(main)

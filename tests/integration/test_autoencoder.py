"""A tiny autoencoder through the real server: Train kind "autoencoder" with small options over grpcio, its
progress watched (WatchOperation: stage "training" with epoch / epochs / loss), then Encode, Decode and
Interpolate with it, ListModels / GetModel showing its kind, latent shape and metrics; the same through the CLI
(`meshae train --kind autoencoder --pooling global ... --wait`, `meshae models`); and refusals of bad options."""

import json
import os
import subprocess

import grpc

import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check, pb  # noqa: E402

K1, K2, F = 8, 6, 4
EPOCHS = 3


def small_options(**kw):
    o = dict(latent_features=F, width=16, blocks=1, epochs=EPOCHS, k_eig=32, seed=3)
    o.update(kw)
    return pb.AutoencoderOptions(**o)


def main():
    tmp = harness.tempdir("meshae-ae-")
    data_root = os.path.join(tmp, "data")
    # A small collection: 3 shapes per category, few vertices (the network trains on every train shape).
    subprocess.run([harness.LAB, "synth", os.path.join(data_root, "synth"), "--shapes-per-category", "3",
                    "--min-vertices", "300", "--max-vertices", "380"], check=True, stdout=subprocess.DEVNULL)
    shapes = os.path.join(data_root, "synth", "shapes")
    store = os.path.join(tmp, "store")
    drc_dir = os.path.join(tmp, "drc")
    os.makedirs(drc_dir)
    worm = harness.to_draco(os.path.join(shapes, "worm_002.off"), drc_dir)
    worm1 = harness.to_draco(os.path.join(shapes, "worm_001.off"), drc_dir)

    with harness.running_server(store, data_root=data_root, extra=["--torch-threads", "1"]) as server:
        check("LibTorch" in server.log(), "the server logs its LibTorch runtime at start")
        s = server.stub()
        op = s.Train(pb.TrainRequest(name="ae", server_dataset="synth", kind="autoencoder", k1=K1, k2=K2,
                                     autoencoder=small_options()), timeout=30)
        check(op.model_name == "ae" and not op.done, f"Train kind autoencoder started ({op.id})")
        seen = []
        for update in s.WatchOperation(pb.GetOperationRequest(id=op.id), timeout=300):
            seen.append(update)
        last = seen[-1]
        check(last.done and last.state == pb.Operation.SUCCEEDED,
              f"the autoencoder job succeeded (state {last.state}, {last.error_message!r})")
        stages = [u.stage for u in seen]
        check("examples" in stages, f"WatchOperation showed stage 'examples' ({sorted(set(stages))})")
        training = [u for u in seen if u.stage == "training"]
        check(training, "WatchOperation showed stage 'training'")
        check(all(u.epochs == EPOCHS and 1 <= u.epoch <= EPOCHS for u in training),
              f"training updates carry epoch 1..{EPOCHS} of {EPOCHS} "
              f"({sorted(set(u.epoch for u in training))})")
        check(all(u.loss >= 0 for u in training), "training updates carry the epoch's loss (>= 0)")
        check(all(u.step <= u.total_steps for u in training) and training[-1].total_steps > 0,
              f"training steps within total ({training[-1].step}/{training[-1].total_steps})")
        check(any(u.eta_seconds >= 0 for u in training), "some training update has an ETA")
        check(all(u.epoch == 0 and u.epochs == 0 for u in seen if u.stage in ("operators", "maps", "basis")),
              "stages before training carry no epoch")
        check(last.result.name == "ae" and last.result.version == 1, "published ae version 1")

        # Serving it.
        m = pb.ModelRef(name="ae")
        enc = s.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=worm), template_category="worm"), timeout=120)
        check(enc.code.rows == K2 and enc.code.cols == F and len(enc.code.values) == K2 * F,
              f"Encode gives a {K2} x {F} code ({enc.code.rows} x {enc.code.cols})")
        info = s.GetModel(m, timeout=30)
        template_vertices = {t.category: t.vertices for t in info.templates}
        dec = s.Decode(pb.DecodeRequest(code=enc.code, template_category="worm"), timeout=120)
        check(dec.vertices == template_vertices["worm"] and len(dec.mesh.draco) > 0,
              f"Decode gives the worm template's {template_vertices['worm']} vertices ({dec.vertices})")
        items = list(s.Interpolate(pb.InterpolateRequest(
            model=m, a=pb.LatentInput(mesh=pb.Mesh(draco=worm)), b=pb.LatentInput(mesh=pb.Mesh(draco=worm1)),
            steps=3, template_category="worm"), timeout=180))
        check(len(items) == 3 and [i.index for i in items] == [0, 1, 2], "Interpolate streams 3 items in order")
        check(all(i.code.rows == K2 and i.code.cols == F and len(i.mesh.draco) > 0 for i in items),
              "every interpolated item has a code of the model's shape and a mesh")

        # What ListModels says about it.
        listed = {x.name: x for x in s.ListModels(pb.ListModelsRequest(), timeout=30).models}
        ae = listed.get("ae")
        check(ae is not None and ae.kind == "autoencoder", "ListModels shows ae of kind autoencoder")
        check(ae.latent_rows == K2 and ae.latent_cols == F, f"ListModels shows its latent shape {K2} x {F}")
        metrics = json.loads(ae.metrics_json)
        check("final_training_loss" in metrics, f"its metrics hold the final training loss ({metrics})")
        config = json.loads(ae.config_json)
        check(config.get("pooling") == "spectral" and config.get("width") == 16,
              f"its config records the network ({config.get('pooling')}, width {config.get('width')})")

        # The CLI: train a global-pooling autoencoder with flags, follow it, list it.
        p = server.cli("train", "--name", "ae-global", "--server-dataset", "synth", "--kind", "autoencoder",
                       "--pooling", "global", "--k1", str(K1), "--k2", str(K2), "--epochs", "2",
                       "--latent-features", str(F), "--width", "16", "--blocks", "1", "--lr", "0.002",
                       "--seed", "5", "--k-eig", "32", "--dropout-probability", "0.25",
                       "--augment-rotation", "y", "--augment-scale", "0.1", "--weight-average", "0.9", "--wait")
        check("model ae-global version 1" in p.stdout, "meshae train --kind autoencoder --pooling global --wait")
        check("epoch " in p.stderr and "loss " in p.stderr,
              f"the CLI's progress shows epoch and loss ({p.stderr.strip().splitlines()[-1:]})")
        g = s.GetModel(pb.ModelRef(name="ae-global"), timeout=30)
        check(g.kind == "autoencoder" and g.latent_rows == 1 and g.latent_cols == F,
              f"global pooling: latent 1 x {F} ({g.latent_rows} x {g.latent_cols})")
        gtrain = json.loads(g.training_json)
        check(gtrain.get("options", {}).get("epochs") == 2 and abs(gtrain["options"]["learning_rate"] - 0.002) < 1e-12,
              "the CLI's --epochs and --lr reached the training")
        gconfig = json.loads(g.config_json)
        check(gconfig.get("dropout") is True and abs(gconfig.get("dropout_probability", 0) - 0.25) < 1e-12
              and gtrain["options"].get("augment_rotation_axis") == 1,
              "the CLI's --dropout-probability and --augment-rotation reached the training "
              f"({gconfig.get('dropout')}, {gconfig.get('dropout_probability')}, "
              f"{gtrain['options'].get('augment_rotation_axis')})")
        check(abs(gtrain["options"].get("augment_scale", 0) - 0.1) < 1e-12
              and abs(gtrain["options"].get("weight_average_decay", 0) - 0.9) < 1e-12,
              f"the CLI's --augment-scale and --weight-average reached the training ({gtrain['options']})")
        genc = s.Encode(pb.EncodeRequest(model=pb.ModelRef(name="ae-global"), mesh=pb.Mesh(draco=worm)), timeout=120)
        check(genc.code.rows == 1 and genc.code.cols == F, "a global-pooling code is 1 x F")
        table = server.cli("models").stdout
        row = [line for line in table.splitlines() if line.startswith("ae-global ")]
        check(row and "autoencoder" in row[0] and "1x4" in row[0] and "final_training_loss=" in row[0],
              f"meshae models shows kind, latent shape and metrics ({row[:1]})")

        # Refusals (more in test_bad_requests.py).
        INV = grpc.StatusCode.INVALID_ARGUMENT
        for what, options in [("negative epochs", small_options(epochs=-1)),
                              ("negative width", small_options(width=-16)),
                              ("unknown pooling", small_options(pooling="average"))]:
            try:
                s.Train(pb.TrainRequest(name="bad", server_dataset="synth", kind="autoencoder", k1=K1, k2=K2,
                                        autoencoder=options), timeout=30)
                code, message = grpc.StatusCode.OK, ""
            except grpc.RpcError as e:
                code, message = e.code(), e.details()
            check(code == INV and "autoencoder." in message, f"Train with {what}: INVALID_ARGUMENT ({message!r})")
        check("bad" not in [x.name for x in s.ListModels(pb.ListModelsRequest(), timeout=30).models],
              "nothing was published for the refused requests")

        # Cancel during training: nothing is published.
        op = s.Train(pb.TrainRequest(name="ae-cancel", server_dataset="synth", kind="autoencoder", k1=K1, k2=K2,
                                     autoencoder=small_options(epochs=100000)), timeout=30)
        for update in s.WatchOperation(pb.GetOperationRequest(id=op.id), timeout=300):
            if update.stage == "training" or update.done:
                break
        s.CancelOperation(pb.GetOperationRequest(id=op.id), timeout=30)
        done = harness.wait_operation(s, op.id, timeout=60)
        check(done.state == pb.Operation.CANCELLED, f"a cancelled training ends CANCELLED ({done.state})")
        check("ae-cancel" not in [x.name for x in s.ListModels(pb.ListModelsRequest(), timeout=30).models],
              "a cancelled training publishes nothing")


if __name__ == "__main__":
    harness.run_main(main)

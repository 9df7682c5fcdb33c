"""Bad requests over the Python grpcio client: each one must get the exact status code the API names
(proto/meshae/v1/meshae.proto), and the server must stay healthy and keep serving afterwards."""

import math
import os
import time

import grpc

import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import harness  # noqa: E402
from harness import check, pb  # noqa: E402

failures = []
cases = 0


def expect(what, code, call):
    """Runs call(); it must fail with exactly `code` (a message naming the problem is printed)."""
    global cases
    cases += 1
    try:
        result = call()
        if hasattr(result, "__iter__") and not isinstance(result, (bytes, str)) and not hasattr(result, "ListFields"):
            for _ in result:  # server streams fail on iteration
                pass
        got, message = grpc.StatusCode.OK, ""
    except grpc.RpcError as e:
        got, message = e.code(), e.details()
    ok = got == code
    print(f"{'ok  ' if ok else 'FAIL'} [{cases:2d}] {what}: expected {code.name}, got {got.name}: {message!r}", flush=True)
    if not ok:
        failures.append(f"{what}: expected {code.name}, got {got.name}: {message!r}")


def code_msg(model, version, rows, cols, values):
    return pb.LatentCode(model=model, model_version=version, rows=rows, cols=cols, values=values)


def main():
    tmp = harness.tempdir("meshae-bad-")
    data_root = os.path.join(tmp, "data")
    shapes = harness.make_synth(data_root)
    os.makedirs(os.path.join(data_root, "emptyset"))  # a dataset directory with nothing in it
    store = os.path.join(tmp, "store")
    drc_dir = os.path.join(tmp, "drc")
    os.makedirs(drc_dir)
    star = harness.to_draco(os.path.join(shapes, "star_003.off"), drc_dir)
    worm = harness.to_draco(os.path.join(shapes, "worm_003.off"), drc_dir)
    quad = harness.to_draco(os.path.join(shapes, "quadruped_003.off"), drc_dir)
    tetra = harness.tetrahedron_draco(drc_dir)

    with harness.running_server(store, data_root=data_root) as server:
        s = server.stub()
        harness.train(s, "m")
        harness.train(s, "m2", k1=10, k2=8)
        m = pb.ModelRef(name="m")
        good = s.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=star)), timeout=120)
        check(good.code.rows == 10 and good.code.cols == 3, "a normal Encode works (code 10 x 3)")
        code = good.code
        code2 = s.Encode(pb.EncodeRequest(model=pb.ModelRef(name="m2"), mesh=pb.Mesh(draco=worm),
                                          template_category="worm"), timeout=120).code
        check(code2.model == "m2" and code2.rows == 8, "a code of model m2 (8 x 3)")
        T = 60
        INV, NF, FP = grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.NOT_FOUND, grpc.StatusCode.FAILED_PRECONDITION

        def enc(model, draco, template="", timeout=T):
            return lambda: s.Encode(pb.EncodeRequest(model=model, mesh=pb.Mesh(draco=draco),
                                                     template_category=template), timeout=timeout)

        # Encode.
        expect("Encode without a model name", INV, enc(pb.ModelRef(), star))
        expect("Encode with an unknown model", NF, enc(pb.ModelRef(name="nope"), star))
        expect("Encode with an unknown version", NF, enc(pb.ModelRef(name="m", version=99), star))
        expect("Encode with a negative version", INV, enc(pb.ModelRef(name="m", version=-1), star))
        expect("Encode with an unknown template category", NF, enc(m, star, "dragon"))
        # Lookups are by name in the loaded store (no path is built from it): a name no model can have is unknown.
        expect("Encode with a model name holding '/'", NF, enc(pb.ModelRef(name="../m"), star))
        expect("Encode with empty Draco bytes", INV, enc(m, b""))
        expect("Encode with garbage Draco bytes", INV, enc(m, b"this is not a draco file" * 10))
        expect("Encode with truncated Draco bytes", INV, enc(m, star[: len(star) // 2]))
        expect("Encode with a Draco header only", INV, enc(m, star[:12]))
        expect("Encode with a tetrahedron (fewer vertices than the eigenbasis)", INV, enc(m, tetra))

        # Decode.
        def dec(c, template=""):
            return lambda: s.Decode(pb.DecodeRequest(code=c, template_category=template), timeout=T)

        vals = list(code.values)
        expect("Decode without a code", INV, dec(pb.LatentCode()))
        expect("Decode a code naming an unknown model", NF, dec(code_msg("nope", 1, 10, 3, vals)))
        expect("Decode a code naming an unknown version", NF, dec(code_msg("m", 99, 10, 3, vals)))
        expect("Decode a code with version 0", INV, dec(code_msg("m", 0, 10, 3, vals)))
        expect("Decode a code with rows*cols != len(values)", INV, dec(code_msg("m", 1, 10, 3, vals[:-1])))
        expect("Decode a code with the wrong rows for the model", INV, dec(code_msg("m", 1, 5, 3, vals[:15])))
        expect("Decode a code with the wrong cols for the model", INV, dec(code_msg("m", 1, 15, 2, vals)))
        expect("Decode a code holding NaN", INV, dec(code_msg("m", 1, 10, 3, [math.nan] + vals[1:])))
        expect("Decode a code holding +inf", INV, dec(code_msg("m", 1, 10, 3, [math.inf] + vals[1:])))
        expect("Decode onto an unknown template category", NF, dec(code, "dragon"))
        expect("Decode with denormalize.scale 0", INV,
               lambda: s.Decode(pb.DecodeRequest(code=code, denormalize=pb.Normalization(scale=0.0)), timeout=T))
        expect("Decode with draco.position_bits 99", INV,
               lambda: s.Decode(pb.DecodeRequest(code=code, draco=pb.DracoOptions(position_bits=99)), timeout=T))

        # Interpolate and Combine.
        def interp(a, b, steps, model=m):
            return lambda: s.Interpolate(pb.InterpolateRequest(model=model, a=a, b=b, steps=steps, codes_only=True),
                                         timeout=T)

        ca, cb = pb.LatentInput(code=code), pb.LatentInput(code=code)
        expect("Interpolate with steps 1", INV, interp(ca, cb, 1))
        expect("Interpolate with steps 100000", INV, interp(ca, cb, 100000))
        expect("Interpolate without input b", INV, interp(ca, pb.LatentInput(), 3))
        expect("Interpolate with a code of model m2 under model m", FP, interp(ca, pb.LatentInput(code=code2), 3))
        expect("Interpolate with garbage Draco as input a", INV,
               interp(pb.LatentInput(mesh=pb.Mesh(draco=b"garbage" * 20)), cb, 3))

        expect("Interpolate onto an unknown template category", NF,
               lambda: s.Interpolate(pb.InterpolateRequest(model=m, a=ca, b=cb, steps=2, template_category="dragon"),
                                     timeout=T))
        expect("Interpolate with draco.position_bits 99", INV,
               lambda: s.Interpolate(pb.InterpolateRequest(model=m, a=ca, b=cb, steps=2,
                                                           draco=pb.DracoOptions(position_bits=99)), timeout=T))
        # Code inputs must be checked against the request's model and the store even when no mesh is decoded
        # (codes_only): the proto promises FAILED_PRECONDITION for a code of another model.
        expect("Interpolate under model m2 with two codes of model m", FP,
               interp(ca, cb, 2, model=pb.ModelRef(name="m2")))
        expect("Interpolate (codes_only) with codes of an unknown model", NF,
               interp(pb.LatentInput(code=code_msg("nope", 1, 10, 3, vals)),
                      pb.LatentInput(code=code_msg("nope", 1, 10, 3, vals)), 2, model=pb.ModelRef()))
        expect("Interpolate (codes_only) with codes of an unknown version", NF,
               interp(pb.LatentInput(code=code_msg("m", 99, 10, 3, vals)),
                      pb.LatentInput(code=code_msg("m", 99, 10, 3, vals)), 2))
        expect("Interpolate (codes_only) with codes of the wrong shape for the model", INV,
               interp(pb.LatentInput(code=code_msg("m", 1, 5, 3, vals[:15])),
                      pb.LatentInput(code=code_msg("m", 1, 5, 3, vals[:15])), 2))
        expect("Interpolate (codes_only) with codes of version 0", INV,
               interp(pb.LatentInput(code=code_msg("m", 0, 10, 3, vals)),
                      pb.LatentInput(code=code_msg("m", 0, 10, 3, vals)), 2))

        def combine(inputs, weights, model=m):
            return lambda: s.Combine(pb.CombineRequest(
                model=model, inputs=inputs, codes_only=True,
                combinations=[pb.CombineRequest.Combination(weights=w) for w in weights]), timeout=T)

        expect("Combine with a weights count mismatch", INV, combine([ca, cb], [[1.0, 0.5, 0.5]]))
        expect("Combine with codes of two different models", FP,
               combine([ca, pb.LatentInput(code=code2)], [[0.5, 0.5]]))
        expect("Combine without inputs", INV, combine([], [[]]))
        expect("Combine with a NaN weight", INV, combine([ca, cb], [[math.nan, 1.0]]))
        expect("Combine without combinations", INV, combine([ca, cb], []))
        expect("Combine under model m2 with codes of model m", FP, combine([ca, cb], [[1.0, 0.0]], pb.ModelRef(name="m2")))
        expect("Combine (codes_only) with a code of an unknown model", NF,
               combine([pb.LatentInput(code=code_msg("nope", 1, 10, 3, vals))], [[1.0]], pb.ModelRef()))

        # Match.
        def match(src, tgt):
            return lambda: s.Match(pb.MatchRequest(source=pb.Mesh(draco=src), target=pb.Mesh(draco=tgt)), timeout=T)

        expect("Match with an empty target", INV, match(star, b""))
        expect("Match with a garbage source", INV, match(b"\x00\x01garbage" * 30, quad))
        expect("Match with an unknown model", NF,
               lambda: s.Match(pb.MatchRequest(source=pb.Mesh(draco=star), target=pb.Mesh(draco=quad),
                                               model=pb.ModelRef(name="nope")), timeout=T))

        # Train.
        def tr(**kw):
            kw.setdefault("k1", 12)
            kw.setdefault("k2", 10)
            return lambda: s.Train(pb.TrainRequest(**kw), timeout=T)

        expect("Train with a name holding '/'", INV, tr(name="a/b", server_dataset="synth"))
        expect("Train without a name", INV, tr(name="", server_dataset="synth"))
        expect("Train with a name starting with '.'", INV, tr(name=".hidden", server_dataset="synth"))
        expect("Train with a 65-character name", INV, tr(name="a" * 65, server_dataset="synth"))
        # The server treats a dataset name that leaves the data root as malformed input (INVALID_ARGUMENT), not as
        # a missing dataset.
        expect("Train server_dataset '../etc'", INV, tr(name="x", server_dataset="../etc"))
        expect("Train server_dataset '/etc' (absolute)", INV, tr(name="x", server_dataset="/etc"))
        expect("Train server_dataset of a missing directory", NF, tr(name="x", server_dataset="no_such_set"))
        expect("Train without training data", INV, tr(name="x"))
        expect("Train with k2 > k1", INV, tr(name="x", server_dataset="synth", k1=10, k2=12))
        expect("Train with a negative k1", INV, tr(name="x", server_dataset="synth", k1=-5, k2=0))
        expect("Train with an unknown kind", INV, tr(name="x", server_dataset="synth", kind="transformer"))
        expect("Train with unknown maps", INV, tr(name="x", server_dataset="synth", maps="magic"))
        # Autoencoder options: 0 is every number's default, negative values and unknown names are refused.
        def ae(**options):
            return tr(name="x", server_dataset="synth", kind="autoencoder", autoencoder=pb.AutoencoderOptions(**options))

        expect("Train autoencoder with negative epochs", INV, ae(epochs=-1))
        expect("Train autoencoder with epochs over the cap", INV, ae(epochs=100001))
        expect("Train autoencoder with a negative width", INV, ae(width=-8))
        expect("Train autoencoder with a width over the cap", INV, ae(width=100000))
        expect("Train autoencoder with negative latent_features", INV, ae(latent_features=-4))
        expect("Train autoencoder with negative blocks", INV, ae(blocks=-1))
        expect("Train autoencoder with a negative learning rate", INV, ae(learning_rate=-0.1))
        expect("Train autoencoder with a NaN learning rate", INV, ae(learning_rate=math.nan))
        expect("Train autoencoder with a negative lr_gamma", INV, ae(lr_gamma=-0.5))
        expect("Train autoencoder with a negative lr_step_epochs", INV, ae(lr_step_epochs=-2))
        expect("Train autoencoder with a negative distance_loss_weight", INV, ae(distance_loss_weight=-1.0))
        expect("Train autoencoder with pooling 'average'", INV, ae(pooling="average"))
        expect("Train autoencoder with a negative k_eig", INV, ae(k_eig=-1))
        expect("Train autoencoder with dropout probability 1", INV, ae(dropout=True, dropout_probability=1.0))
        expect("Train autoencoder with rotation axis 'w'", INV, ae(augment_rotation_axis="w"))
        expect("Train autoencoder with augment_scale 2", INV, ae(augment_scale=2.0))
        expect("Train autoencoder with a NaN augment_scale", INV, ae(augment_scale=math.nan))
        expect("Train autoencoder with weight_average_decay 1", INV, ae(weight_average_decay=1.0))
        expect("Train autoencoder with xyz_in_code and only 3 latent features", INV,
               ae(xyz_in_code=True, latent_features=3))
        expect("Train autoencoder with xyz_in_code and global pooling", INV, ae(xyz_in_code=True, pooling="global"))
        expect("Train autoencoder with a linear decoder detail", INV,
               tr(name="x", server_dataset="synth", kind="autoencoder", detail="template"))
        expect("Train linear with autoencoder options", INV,
               tr(name="x", server_dataset="synth", kind="linear", autoencoder=pb.AutoencoderOptions(epochs=3)))
        # An unknown split is refused by Train itself (the request is resolved before the job is queued).
        expect("Train with an unknown split", INV,
               tr(name="x", server_dataset="synth", k1=12, k2=10, split="nosplit"))
        expect("Train with an uploaded dataset of garbage meshes", INV,
               tr(name="x", uploaded=pb.UploadedDataset(ground_truth="none", shapes=[
                   pb.UploadedShape(name="a", category="c", mesh=pb.Mesh(draco=b"garbage" * 10)),
                   pb.UploadedShape(name="b", category="c", mesh=pb.Mesh(draco=b"garbage" * 10))])))

        # Operations and models.
        op_req = pb.GetOperationRequest(id="op-does-not-exist")
        expect("GetOperation with an unknown id", NF, lambda: s.GetOperation(op_req, timeout=T))
        expect("CancelOperation with an unknown id", NF, lambda: s.CancelOperation(op_req, timeout=T))
        expect("WatchOperation with an unknown id", NF, lambda: s.WatchOperation(op_req, timeout=T))
        expect("GetOperation with an empty id", INV, lambda: s.GetOperation(pb.GetOperationRequest(), timeout=T))
        expect("GetModel of an unknown model", NF, lambda: s.GetModel(pb.ModelRef(name="nope"), timeout=T))
        expect("GetModel of an unknown version", NF, lambda: s.GetModel(pb.ModelRef(name="m", version=7), timeout=T))
        expect("GetModel without a name", INV, lambda: s.GetModel(pb.ModelRef(), timeout=T))

        # Deadline: an unseen mesh (operators not cached) cannot be encoded in 1 ms.
        expect("Encode with a 1 ms deadline on an unseen mesh", grpc.StatusCode.DEADLINE_EXCEEDED,
               enc(m, quad, timeout=0.001))

        # Over --max-message-bytes and --max-vertices: a second server on the same store with a 1 MiB message limit
        # and a 600-vertex cap (star_003 has 667 vertices, worm_003 513).
        with harness.running_server(store, max_message_bytes=1 << 20, extra=["--max-vertices", "600"]) as small:
            ss = small.stub()
            big = b"\x00" * (2 << 20)
            expect("Encode with a 2 MiB message to a 1 MiB server", grpc.StatusCode.RESOURCE_EXHAUSTED,
                   lambda: ss.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=big)), timeout=T))
            expect("Encode of a mesh over --max-vertices", grpc.StatusCode.RESOURCE_EXHAUSTED,
                   lambda: ss.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=star)), timeout=T))
            expect("Match with a target over --max-vertices", grpc.StatusCode.RESOURCE_EXHAUSTED,
                   lambda: ss.Match(pb.MatchRequest(source=pb.Mesh(draco=worm), target=pb.Mesh(draco=star)), timeout=T))
            r = ss.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=worm), template_category="worm"), timeout=120)
            check(r.code.rows == 10, "the capped server encodes a small mesh")

        # Bearer tokens.
        token_file = os.path.join(tmp, "token")
        with open(token_file, "w") as f:
            f.write("s3cret-token\n")
        with harness.running_server(store, token_file=token_file) as secured:
            ts = secured.stub()
            lm = lambda md: (lambda: ts.ListModels(pb.ListModelsRequest(), timeout=T, metadata=md))  # noqa: E731
            expect("ListModels without a token", grpc.StatusCode.UNAUTHENTICATED, lm(None))
            expect("ListModels with a wrong token", grpc.StatusCode.UNAUTHENTICATED,
                   lm([("authorization", "Bearer wrong")]))
            expect("ListModels with the token but no 'Bearer '", grpc.StatusCode.UNAUTHENTICATED,
                   lm([("authorization", "s3cret-token")]))
            expect("Encode without a token", grpc.StatusCode.UNAUTHENTICATED,
                   (lambda: ts.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=star)), timeout=T)))
            models = ts.ListModels(pb.ListModelsRequest(), timeout=T,
                                   metadata=[("authorization", "Bearer s3cret-token")])
            check(sorted(x.name for x in models.models) == ["m", "m2"], "ListModels with the right token: OK")
            p = secured.cli("models", token_file=token_file)
            check(p.returncode == 0, "meshae --token-file models: OK")

        print(f"{cases} bad requests, {len(failures)} with the wrong code", flush=True)
        check(cases >= 25, f"at least 25 bad requests ({cases})")
        check(server.healthy(), "health still SERVING after the bad requests")
        t0 = time.monotonic()
        r = s.Encode(pb.EncodeRequest(model=m, mesh=pb.Mesh(draco=worm)), timeout=120)
        check(r.code.rows == 10 and r.template_category == "worm",
              f"a normal Encode still works after all ({time.monotonic() - t0:.2f} s)")
        check(not failures, "every bad request got the expected code:\n  " + "\n  ".join(failures))


if __name__ == "__main__":
    harness.run_main(main)

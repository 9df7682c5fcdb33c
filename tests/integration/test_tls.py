"""TLS and mutual TLS: a server started with --tls-cert/--tls-key/--tls-client-ca (certificates made here with the
openssl CLI) answers a client that presents a certificate signed by the client CA, through Python grpcio and the
meshae CLI, and refuses a client without one and a plaintext client."""

import os
import re
import signal
import subprocess
import threading
import time

import harness
from harness import check, grpc, pb

SERVING = 1


def openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def make_certificates(d):
    """A CA, a server certificate for 127.0.0.1/localhost and a client certificate, all signed by the CA."""
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=meshae-test-ca",
            "-keyout", "ca.key", "-out", "ca.crt", cwd=d)
    with open(os.path.join(d, "server.ext"), "w") as f:
        f.write("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    for name, ext in (("server", ["-extfile", "server.ext"]), ("client", [])):
        openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN=meshae-test-{name}",
                "-keyout", f"{name}.key", "-out", f"{name}.csr", cwd=d)
        openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.crt", "-CAkey", "ca.key", "-CAcreateserial",
                "-days", "2", "-out", f"{name}.crt", *ext, cwd=d)
    return {n: os.path.join(d, n) for n in ("ca.crt", "server.crt", "server.key", "client.crt", "client.key")}


def read(path):
    with open(path, "rb") as f:
        return f.read()


def main():
    tmp = harness.tempdir("meshae-tls-")
    certs = make_certificates(tmp)
    store = os.path.join(tmp, "store")
    proc = subprocess.Popen([harness.SERVER, "--listen", "127.0.0.1:0", "--model-store", store,
                             "--tls-cert", certs["server.crt"], "--tls-key", certs["server.key"],
                             "--tls-client-ca", certs["ca.crt"]],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    lines, found = [], threading.Event()
    address = {}

    def pump():
        for line in proc.stdout:
            lines.append(line)
            m = re.search(r"meshae-server listening on (\S+):(\d+)", line)
            if m and not found.is_set():
                address["port"] = m.group(2)
                found.set()

    threading.Thread(target=pump, daemon=True).start()
    try:
        check(found.wait(60), "the TLS server starts and prints its port")
        target = f"127.0.0.1:{address['port']}"
        mutual = grpc.ssl_channel_credentials(root_certificates=read(certs["ca.crt"]),
                                              private_key=read(certs["client.key"]),
                                              certificate_chain=read(certs["client.crt"]))
        channel = grpc.secure_channel(target, mutual)
        deadline = time.monotonic() + 60
        while True:
            try:
                if harness.health_status(channel, timeout=2.0) == SERVING:
                    break
            except grpc.RpcError:
                pass
            check(time.monotonic() < deadline, "the TLS server becomes SERVING")
            time.sleep(0.2)
        stub = harness.pb_grpc.MeshaeStub(channel)
        stub.ListModels(pb.ListModelsRequest(), timeout=10)
        check(True, "mutual TLS: ListModels with a client certificate succeeds")

        # Server-authenticated TLS only (no client certificate): the server requires one.
        one_way = grpc.secure_channel(target, grpc.ssl_channel_credentials(root_certificates=read(certs["ca.crt"])))
        try:
            harness.pb_grpc.MeshaeStub(one_way).ListModels(pb.ListModelsRequest(), timeout=5)
            check(False, "a client without a certificate is refused")
        except grpc.RpcError as e:
            check(e.code() == grpc.StatusCode.UNAVAILABLE, f"no client certificate: UNAVAILABLE (got {e.code()})")
        # Plaintext against the TLS port.
        try:
            harness.pb_grpc.MeshaeStub(grpc.insecure_channel(target)).ListModels(pb.ListModelsRequest(), timeout=5)
            check(False, "a plaintext client is refused")
        except grpc.RpcError as e:
            check(e.code() == grpc.StatusCode.UNAVAILABLE, f"plaintext: UNAVAILABLE (got {e.code()})")

        # The C++ CLI with and without its certificate.
        base = [harness.CLI, "--server", target, "--tls", "--tls-ca", certs["ca.crt"]]
        ok = subprocess.run(base + ["--tls-cert", certs["client.crt"], "--tls-key", certs["client.key"], "models"],
                            capture_output=True, text=True, timeout=60)
        check(ok.returncode == 0, f"CLI with a client certificate lists models (exit {ok.returncode}: {ok.stderr})")
        refused = subprocess.run(base + ["--max-attempts", "1", "models"], capture_output=True, text=True,
                                 timeout=60)
        check(refused.returncode != 0, "CLI without a client certificate is refused")
    finally:
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(60)
    check(rc == 0, f"TLS server exits 0 on SIGTERM (got {rc})")


if __name__ == "__main__":
    harness.run_main(main)

# syntax=docker/dockerfile:1
# meshae: gRPC server (meshae-server), client CLI (meshae) and offline tool (meshae-lab) on Debian 12.
#
#   docker build -t meshae .            # or: podman build --isolation=chroot -t meshae .
#   docker run -p 50051:50051 -v meshae-models:/var/lib/meshae/models meshae
#
# The opt-in scripts/container-test builds this image with podman and exercises it end to end.

############################ build stage ############################
FROM debian:bookworm-slim AS build

# scripts/setup installs every build dependency (it needs no sudo as root).
COPY scripts/setup /src/scripts/setup
RUN /src/scripts/setup && rm -rf /var/lib/apt/lists/*

COPY . /src
WORKDIR /src
# Configure without tests and benchmarks (the cache keeps these options when scripts/build configures again),
# then build the three binaries with the same script developers use (Release, Ninja).
RUN rm -rf build \
 && cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DMESHAE_BUILD_TESTS=OFF -DMESHAE_BUILD_BENCHMARKS=OFF -DMESHAE_ASAN_TESTS=OFF >/dev/null \
 && MESHAE_BUILD_DIR=build scripts/build --target meshae-server meshae meshae-lab \
 && strip build/bin/meshae-server build/bin/meshae build/bin/meshae-lab

############################ runtime stage ############################
FROM debian:bookworm-slim AS runtime

# Only the shared libraries the three binaries load (from `ldd` + `dpkg -S`); libopenblas0-pthread provides
# libblas.so.3 / liblapack.so.3 through Debian's alternatives.
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libabsl20220623 \
      libamd2 libcamd2 libccolamd2 libcolamd2 libcholmod3 libsuitesparseconfig5 libmetis5 \
      libc-ares2 \
      libdraco7 \
      libfmt9 libspdlog1.10 \
      libgcc-s1 libstdc++6 libgfortran5 libgomp1 libquadmath0 \
      libgrpc++1.51 libgrpc29 libprotobuf32 libre2-9 libssl3 zlib1g \
      libopenblas0-pthread \
      libqhull-r8.0 \
      libxxhash0 \
      libprometheus-cpp-core1.0 \
      libtorch1.13 \
 && rm -rf /var/lib/apt/lists/*

RUN groupadd --system --gid 10001 meshae \
 && useradd --system --uid 10001 --gid meshae --home-dir /var/lib/meshae --shell /usr/sbin/nologin meshae \
 && mkdir -p /var/lib/meshae/models /var/lib/meshae/data \
 && chown -R meshae:meshae /var/lib/meshae

COPY --from=build /src/build/bin/meshae-server /src/build/bin/meshae /src/build/bin/meshae-lab /usr/local/bin/

# OpenBLAS 0.3.21 falls back to slow SSE3 kernels on some recent Xeons (README.md, "Performance note"): pass
# `-e OPENBLAS_CORETYPE=SkylakeX` (or Haswell) where the host CPU supports it; not forced here, since a wrong
# value crashes on older CPUs.

USER meshae
WORKDIR /var/lib/meshae
VOLUME /var/lib/meshae/models
EXPOSE 50051
# Prometheus metrics, when the server is given --metrics-listen 0.0.0.0:9090 (deploy/kubernetes does).
EXPOSE 9090

# Exit 0 only when the server takes calls (the store is loaded, not draining); a model whose newest version was
# refused shows in a plain `meshae health`, not here.
HEALTHCHECK --interval=15s --timeout=5s --start-period=20s --retries=3 \
  CMD ["meshae", "--server", "127.0.0.1:50051", "--deadline-seconds", "3", "health", "--service", "meshae.v1.Meshae"]

# SIGTERM drains in-flight calls (--shutdown-grace-seconds) and exits 0. Extra `docker run` arguments are
# appended as further server flags (e.g. --workers 4 --token-file /run/secrets/meshae-token).
STOPSIGNAL SIGTERM
ENTRYPOINT ["meshae-server", "--listen", "0.0.0.0:50051", "--model-store", "/var/lib/meshae/models", "--data-root", "/var/lib/meshae/data"]

############################ smoke test stage ############################
# Starts the server inside the runtime image and calls it with the CLI (health, train, encode, decode, SIGTERM);
# the final image depends on its marker file, so an image whose server cannot serve is never produced.
FROM runtime AS smoke-test
COPY --chown=meshae:meshae scripts/smoke-test-inside-image /usr/local/bin/meshae-smoke-test
RUN meshae-smoke-test /tmp/meshae-smoke && rm -rf /tmp/meshae-smoke && touch /tmp/meshae-smoke-test-passed

############################ final image ############################
FROM runtime
COPY --from=smoke-test /tmp/meshae-smoke-test-passed /usr/share/meshae/smoke-test-passed

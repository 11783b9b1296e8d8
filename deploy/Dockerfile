# sphd's container image: built from source on Debian bookworm, run as a non-root user.
#
#   podman build --format docker -f deploy/Dockerfile -t sphd .     (from the repository root)
#   docker build -f deploy/Dockerfile -t sphd .
#   podman run --rm -p 127.0.0.1:50051:50051 sphd [more sphd flags]
#
# (podman needs --format docker to keep the HEALTHCHECK; OCI images have no such field.)
# The arguments after the image name are appended to the entrypoint's, so any sphd flag can be
# given there; a repeated --listen wins over the one below. .ci/container.sh builds and tests it.

# ---- build: the same dependency script and build commands as CI (.ci/run) ----
FROM docker.io/library/debian:bookworm-slim AS build
WORKDIR /src
COPY deploy/install_deps.sh deploy/install_deps.sh
RUN bash deploy/install_deps.sh build && apt-get clean && rm -rf /var/lib/apt/lists/*
COPY . .
# CI's configure line; only the two shipped programs are built (tests run in CI, not here).
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release \
    && cmake --build build -j2 --target sphd sphctl \
    && strip build/bin/sphd build/bin/sphctl

# ---- runtime: the shared libraries the two programs load, nothing else ----
FROM docker.io/library/debian:bookworm-slim
COPY deploy/install_deps.sh /tmp/install_deps.sh
RUN bash /tmp/install_deps.sh runtime \
    && apt-get clean && rm -rf /var/lib/apt/lists/* /tmp/install_deps.sh \
    && groupadd --system --gid 10001 sphd \
    && useradd --system --uid 10001 --gid 10001 --no-create-home --home-dir /nonexistent \
       --shell /usr/sbin/nologin sphd \
    && install -d -o 10001 -g 10001 -m 0700 /var/lib/sphd
COPY --from=build /src/build/bin/sphd /src/build/bin/sphctl /usr/local/bin/
COPY scenes/*.json /usr/local/share/sphd/scenes/
# Fail the build if a shared library is missing from the runtime package list.
RUN ! ldd /usr/local/bin/sphd /usr/local/bin/sphctl | grep 'not found'

USER 10001:10001
# The sessions' checkpoints (--state_dir below): a volume, so that they outlive the container.
# A fresh named volume takes this directory's owner (uid 10001); mount one here (compose and the
# Kubernetes manifests do) to keep the sessions across `run`s, not only across restarts.
VOLUME ["/var/lib/sphd"]
EXPOSE 50051
# sphd blocks SIGTERM/SIGINT and takes them with sigwait(), so as PID 1 it still gets them:
# health turns NOT_SERVING, streams end, every session is written to /var/lib/sphd, and it exits
# 0 within --shutdown_grace (default 5 s) plus the time those writes take.
STOPSIGNAL SIGTERM
# sphctl talks to 127.0.0.1:50051 by default; a deployment that serves TLS or another port
# overrides this check (deploy/docker-compose.yml does).
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=3 \
    CMD ["/usr/local/bin/sphctl", "--timeout", "3", "health"]
ENTRYPOINT ["/usr/local/bin/sphd", "--listen=0.0.0.0:50051", "--state_dir=/var/lib/sphd"]
CMD []

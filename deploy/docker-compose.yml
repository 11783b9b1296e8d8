# sphd in a container, and a one-shot job that runs an example scene through it with sphctl and
# writes the frames (VTK .vtp + frames.pvd for ParaView) to ./frames. From the repository root:
#
#   bash deploy/dev_secrets.sh && mkdir -p frames         # once: token + self-signed certificate
#   SPH_UID=$(id -u) SPH_GID=$(id -g) docker compose -f deploy/docker-compose.yml up --build --exit-code-from example
#   docker compose -f deploy/docker-compose.yml down
#
# (podman-compose takes the same file.) The token and the TLS files are compose secrets, mounted
# at /run/secrets/<name>; none of them is in the image. tests/deploy/check_deploy_yaml.py checks
# this file against sphd's real flags, and .ci/container.sh runs the image with sphd's command,
# secrets and health check from here.
name: sphd

services:
  sphd:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: localhost/sphd:latest
    # Appended to the image's entrypoint (sphd --listen=0.0.0.0:50051 --state_dir=/var/lib/sphd).
    command:
      - --core_budget=2
      - --threads_per_session=2
      - --auth_token_file=/run/secrets/sphd_token
      - --tls_cert_file=/run/secrets/sphd_tls_cert
      - --tls_key_file=/run/secrets/sphd_tls_key
      - --shutdown_grace=5
      - --state_dir=/var/lib/sphd  # the named volume below: sessions survive restarts and `down`
    cpus: 2
    ports:
      - "127.0.0.1:50051:50051"
    secrets:
      - sphd_token
      - sphd_tls_cert
      - sphd_tls_key
      - sphd_tls_ca
    volumes:
      - sphd_state:/var/lib/sphd
    # The image's check speaks plaintext; this server speaks TLS, with a certificate for
    # "localhost" (and "sphd", the name the example job dials).
    healthcheck:
      test: ["CMD", "/usr/local/bin/sphctl", "--server", "localhost:50051", "--tls-ca",
             "/run/secrets/sphd_tls_ca", "--timeout", "3", "health"]
      interval: 5s
      timeout: 5s
      retries: 3
      start_period: 10s
    # Longer than --shutdown_grace: SIGTERM ends the server with exit 0 before SIGKILL.
    stop_grace_period: 15s
    read_only: true
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    restart: unless-stopped

  example:
    image: localhost/sphd:latest
    pull_policy: never
    depends_on:
      sphd:
        condition: service_healthy
    # Runs as the invoking user so that the frames it writes to ./frames are theirs.
    user: "${SPH_UID:-10001}:${SPH_GID:-10001}"
    entrypoint: ["/usr/local/bin/sphctl"]
    command:
      - --server=sphd:50051
      - --tls-ca=/run/secrets/sphd_tls_ca
      - --token-file=/run/secrets/sphd_token
      - run
      - /usr/local/share/sphd/scenes/dam_break_2d.json
      - --until=1.0
      - --every=0.05
      - --format=vtp
      - --fields=position,velocity,density,pressure
      - --out=/frames
    volumes:
      - ../frames:/frames
    secrets:
      - sphd_token
      - sphd_tls_ca
    read_only: true
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    restart: "no"

# The sessions' checkpoints; `docker compose down -v` deletes them.
volumes:
  sphd_state: {}

# Files written by deploy/dev_secrets.sh (paths relative to this file).
secrets:
  sphd_token:
    file: ./secrets/sphd_token
  sphd_tls_cert:
    file: ./secrets/sphd_tls_cert
  sphd_tls_key:
    file: ./secrets/sphd_tls_key
  sphd_tls_ca:
    file: ./secrets/sphd_tls_ca

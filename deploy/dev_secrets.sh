#!/usr/bin/env bash
# Development secrets for the container examples: a bearer token and a self-signed TLS
# certificate, in the files deploy/docker-compose.yml and .ci/container.sh name.
#
#   deploy/dev_secrets.sh [DIR] [EXTRA_SAN...]     (default DIR: deploy/secrets, git-ignored)
#
#   DIR/sphd_token      the token sphd requires (--auth_token_file) and sphctl sends (--token-file)
#   DIR/sphd_tls_cert   certificate for DNS:sphd, DNS:localhost, IP:127.0.0.1 (+ EXTRA_SAN, e.g.
#                       DNS:sphd.example.org); self-signed, so it is also the CA clients trust
#   DIR/sphd_tls_key    its private key
#   DIR/sphd_tls_ca     the CA clients pass to sphctl --tls-ca (a copy of the certificate)
#
# Existing files are kept. The folder is 0700; the files are 0644 because compose and podman
# bind-mount secret files with their host permissions and sphd runs as uid 10001 in the
# container. These are for a development machine: in production the token and certificate come
# from your secret store (Kubernetes Secrets: the commands at the top of
# deploy/k8s/deployment.yaml; docs/deployment.md).
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-deploy/secrets}
shift || true
sans="DNS:sphd,DNS:localhost,IP:127.0.0.1"
for s in "$@"; do sans+=",$s"; done

mkdir -p "$dir"
chmod 0700 "$dir"
umask 022
if [ ! -s "$dir/sphd_token" ]; then
  openssl rand -hex 32 > "$dir/sphd_token"
fi
if [ ! -s "$dir/sphd_tls_cert" ] || [ ! -s "$dir/sphd_tls_key" ]; then
  openssl req -x509 -newkey rsa:2048 -nodes -days 365 -subj /CN=sphd \
    -addext "subjectAltName=$sans" \
    -keyout "$dir/sphd_tls_key" -out "$dir/sphd_tls_cert" 2> /dev/null
  chmod 0644 "$dir/sphd_tls_key"
fi
cp "$dir/sphd_tls_cert" "$dir/sphd_tls_ca"
echo "dev_secrets: $dir/{sphd_token,sphd_tls_cert,sphd_tls_key,sphd_tls_ca}"

#!/usr/bin/env bash
# A federation's link CA (ECDSA P-256, openssl): the one issuer of the certificates its
# nodes and routers present on every Zenoh link (mutual TLS). It signs no record: record
# authority stays with the ed25519 root keys. Keep ca.key offline, like a root key.
#
#   deploy/tls/link-ca.sh DIR [DAYS]     writes DIR/ca.pem (publish it) and DIR/ca.key
set -euo pipefail
dir=${1:?usage: link-ca.sh DIR [DAYS]}
days=${2:-1825}
mkdir -p "$dir"
umask 077
if [ -e "$dir/ca.key" ]; then
  echo "link-ca.sh: $dir/ca.key exists; refusing to overwrite a CA" >&2
  exit 1
fi
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
  -keyout "$dir/ca.key" -out "$dir/ca.pem" -days "$days" \
  -subj "/CN=rb2 federation link CA" \
  -addext "basicConstraints=critical,CA:TRUE,pathlen:0" \
  -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
chmod 644 "$dir/ca.pem"
echo "$dir/ca.pem"

#!/usr/bin/env bash
# A link certificate for one node or router, from the federation's link CA: the same
# certificate serves both sides of a link (client and server authentication), and its
# subject alternative names must cover every address other nodes dial it by.
#
#   deploy/tls/link-cert.sh CA_DIR OUT_DIR NAME SAN [SAN...] [--days N]
#   e.g. deploy/tls/link-cert.sh ca/ lab-a/tls lab-a DNS:rb2.lab-a.example IP:192.0.2.10
#
# writes OUT_DIR/NAME.pem and OUT_DIR/NAME.key (PKCS#8). To rotate, issue a new pair, point
# [zenoh.tls] at it and restart the node; the old one expires (links close when it does).
set -euo pipefail
ca=${1:?usage: link-cert.sh CA_DIR OUT_DIR NAME SAN...}
out=${2:?usage: link-cert.sh CA_DIR OUT_DIR NAME SAN...}
name=${3:?usage: link-cert.sh CA_DIR OUT_DIR NAME SAN...}
shift 3
days=397
sans=()
while [ $# -gt 0 ]; do
  case "$1" in
    --days) days="$2"; shift ;;
    DNS:*|IP:*) sans+=("$1") ;;
    *) echo "link-cert.sh: a SAN is DNS:name or IP:address, not $1" >&2; exit 2 ;;
  esac
  shift
done
[ ${#sans[@]} -gt 0 ] || { echo "link-cert.sh: give at least one SAN" >&2; exit 2; }
mkdir -p "$out"
umask 077
san=$(IFS=,; echo "${sans[*]}")
ext=$(mktemp)
trap 'rm -f "$ext" "$out/$name.csr"' EXIT
printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=%s\n' "$san" > "$ext"
openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
  -keyout "$out/$name.key" -out "$out/$name.csr" -subj "/CN=$name" 2>/dev/null
openssl x509 -req -in "$out/$name.csr" -CA "$ca/ca.pem" -CAkey "$ca/ca.key" \
  -CAcreateserial -CAserial "$ca/ca.srl" -out "$out/$name.pem" -days "$days" \
  -extfile "$ext" 2>/dev/null
chmod 644 "$out/$name.pem"
echo "$out/$name.pem"

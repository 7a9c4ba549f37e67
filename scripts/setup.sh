# Sourced by scripts/test and scripts/demo: installs what a fresh machine lacks, idempotently.
# Everything the project needs beyond a Rust toolchain is installed from here, so the README's
# two commands work on a new machine.

set -euo pipefail

if ! command -v cargo >/dev/null 2>&1; then
  echo "rb2: cargo not found; install a Rust toolchain (1.95 or newer) first" >&2
  exit 1
fi

# rustfmt and clippy are part of the lint gate.
if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
  rustup component add rustfmt clippy
fi

# One target directory for every crate and tool invocation.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"

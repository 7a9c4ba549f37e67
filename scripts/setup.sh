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

# libtorch for the baselines (tch 0.24 needs libtorch 2.11): the PyPI wheel torch==2.11.0 in
# a project-local virtualenv (~4.6 GB with its CUDA libraries; libtorch_cpu itself links the
# CUDA runtime, so CPU-only machines need the full wheel too). Nothing is downloaded at build
# or run time beyond this pip install; binaries find libtorch through the rpath their
# build.rs sets (baselines/build.rs, rb2/build.rs).
RB2_VENV="$PWD/.venv"
if ! "$RB2_VENV/bin/python" -c 'import sys, torch; sys.exit(0 if torch.__version__.split("+")[0] == "2.11.0" else 1)' >/dev/null 2>&1; then
  echo "rb2: installing torch==2.11.0 into $RB2_VENV (once; about 4.6 GB)" >&2
  python3 -m venv "$RB2_VENV"
  "$RB2_VENV/bin/pip" install --quiet --disable-pip-version-check torch==2.11.0
fi
# torch-sys asks the virtualenv's `python` where libtorch lives.
export LIBTORCH_USE_PYTORCH=1
export VIRTUAL_ENV="$RB2_VENV"
export PATH="$RB2_VENV/bin:$PATH"


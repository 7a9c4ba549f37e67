# Sourced by scripts/test: a separate virtualenv `.venv-lerobot` with the real `lerobot`
# package, for the tests that load rb2's LeRobot export with it (rb2/tests/cli_datasets.rs)
# and read the trials parquet back with pyarrow. Idempotent: a venv that already imports
# lerobot at the pinned version is left alone.
#
# Where a fresh machine builds it: about 40 s and 580 MB (pip, PyPI wheels); afterwards the
# check below takes well under a second.
#
# lerobot==0.4.4 pins torch<2.11 while the baselines need libtorch 2.11 (.venv). Rather than a
# second 4.6 GB torch, lerobot is installed without its dependencies, plus exactly what its
# dataset loader imports, and a .pth file lets this venv import .venv's torch (appended after
# its own site-packages, so its own fsspec etc. win). Nothing here touches .venv.
RB2_LEROBOT_VENV="$PWD/.venv-lerobot"
RB2_LEROBOT_VERSION=0.4.4
if [ ! -f "$RB2_LEROBOT_VENV/rb2-ready" ] || ! "$RB2_LEROBOT_VENV/bin/python" -c "import sys, importlib.metadata as m; sys.exit(0 if m.version('lerobot') == '$RB2_LEROBOT_VERSION' else 1)" >/dev/null 2>&1; then
  echo "rb2: installing lerobot==$RB2_LEROBOT_VERSION into $RB2_LEROBOT_VENV (once)" >&2
  rm -f "$RB2_LEROBOT_VENV/rb2-ready"
  # The .pth first, so pip sees torch 2.11 as installed and installs no torch of its own.
  if python3 -m venv "$RB2_LEROBOT_VENV" \
    && site=$("$RB2_LEROBOT_VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])') \
    && "$PWD/.venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])' > "$site/rb2-torch.pth" \
    && "$RB2_LEROBOT_VENV/bin/pip" install --quiet --disable-pip-version-check --no-deps \
      "lerobot==$RB2_LEROBOT_VERSION" \
    && "$RB2_LEROBOT_VENV/bin/pip" install --quiet --disable-pip-version-check \
      -r scripts/lerobot-requirements.txt \
    && "$RB2_LEROBOT_VENV/bin/python" -c 'import lerobot.datasets.lerobot_dataset' >/dev/null 2>&1; then
    # What rb2/build.rs looks for: without it the LeRobot tests are compiled as ignored.
    touch "$RB2_LEROBOT_VENV/rb2-ready"
  else
    echo "rb2: installing lerobot failed; the LeRobot tests will be skipped" >&2
  fi
fi
if [ -f "$RB2_LEROBOT_VENV/rb2-ready" ]; then
  export RB2_LEROBOT_PYTHON="$RB2_LEROBOT_VENV/bin/python"
fi

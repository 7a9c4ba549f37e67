# Sourced by scripts/test: a separate virtualenv `.venv-lerobot` with the real `lerobot`
# package, for the tests that load rb2's LeRobot export with it (tests/tests/it/lerobot.rs)
# and read the trials parquet back with pyarrow. Idempotent: a venv that already imports
# lerobot at the pinned version is left alone.
#
# lerobot==0.4.4 pins torch<2.11 while the baselines need libtorch 2.11 (.venv). Rather than a
# second 4.6 GB torch, lerobot is installed without its dependencies, plus exactly what its
# dataset loader imports, and a .pth file lets this venv import .venv's torch (appended after
# its own site-packages, so its own fsspec etc. win). Nothing here touches .venv.
RB2_LEROBOT_VENV="$PWD/.venv-lerobot"
RB2_LEROBOT_VERSION=0.4.4
if ! "$RB2_LEROBOT_VENV/bin/python" -c "import sys, lerobot.datasets.lerobot_dataset, importlib.metadata as m; sys.exit(0 if m.version('lerobot') == '$RB2_LEROBOT_VERSION' else 1)" >/dev/null 2>&1; then
  echo "rb2: installing lerobot==$RB2_LEROBOT_VERSION into $RB2_LEROBOT_VENV (once)" >&2
  if python3 -m venv "$RB2_LEROBOT_VENV" \
    && "$RB2_LEROBOT_VENV/bin/pip" install --quiet --disable-pip-version-check --no-deps \
      "lerobot==$RB2_LEROBOT_VERSION" \
    && "$RB2_LEROBOT_VENV/bin/pip" install --quiet --disable-pip-version-check \
      -r scripts/lerobot-requirements.txt; then
    site=$("$RB2_LEROBOT_VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    torch_site=$("$PWD/.venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    echo "$torch_site" > "$site/rb2-torch.pth"
  else
    echo "rb2: installing lerobot failed; the LeRobot tests will be skipped" >&2
  fi
fi

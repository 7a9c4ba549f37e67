# Sourced by scripts/test: a separate virtualenv `.venv-franka-sim` with PyPI's franka-sim (a
# MuJoCo simulator that speaks the Franka network protocol, FCI v10), the robot the FCI
# backend's tests connect to on 127.0.0.1 (franka/tests/fci_sim.rs). Idempotent: a venv that
# already has the pinned version is left alone. Its own venv: it pins numpy==1.26.4, which
# must not reach .venv. About 10 s and 170 MB on a fresh machine; the model it would fetch
# from GitHub on first start is replaced by one rb2 writes (FR3_MJCF), so it runs offline.
RB2_FRANKA_SIM_VENV="$PWD/.venv-franka-sim"
RB2_FRANKA_SIM_VERSION=1.1.7
if [ ! -f "$RB2_FRANKA_SIM_VENV/rb2-ready" ] || ! "$RB2_FRANKA_SIM_VENV/bin/python" -c "import sys, importlib.metadata as m; sys.exit(0 if m.version('franka-sim') == '$RB2_FRANKA_SIM_VERSION' else 1)" >/dev/null 2>&1; then
  echo "rb2: installing franka-sim==$RB2_FRANKA_SIM_VERSION into $RB2_FRANKA_SIM_VENV (once)" >&2
  rm -f "$RB2_FRANKA_SIM_VENV/rb2-ready"
  if python3 -m venv "$RB2_FRANKA_SIM_VENV" \
    && "$RB2_FRANKA_SIM_VENV/bin/pip" install --quiet --disable-pip-version-check \
      "franka-sim==$RB2_FRANKA_SIM_VERSION" \
    && "$RB2_FRANKA_SIM_VENV/bin/python" -c 'from franka_sim import FrankaSimServer' >/dev/null 2>&1; then
    # What franka/build.rs looks for: without it the FCI tests are compiled as ignored.
    touch "$RB2_FRANKA_SIM_VENV/rb2-ready"
  else
    echo "rb2: installing franka-sim failed; the FCI backend's tests will be skipped" >&2
  fi
fi
if [ -f "$RB2_FRANKA_SIM_VENV/rb2-ready" ]; then
  export RB2_FRANKA_SIM_PYTHON="$RB2_FRANKA_SIM_VENV/bin/python"
fi

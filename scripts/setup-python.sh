#!/usr/bin/env bash
# Create .venv/ with NEURON 9.0.2 and MuJoCo 3.17.0 from PyPI: the oracle for the tests and the peer benchmark.
# Idempotent; git-ignored.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c 'import neuron, mujoco, numpy' 2>/dev/null; then
  exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check neuron==9.0.2 mujoco==3.17.0 numpy
echo "Python venv with NEURON 9.0.2 and MuJoCo 3.17.0 in $venv" >&2

"""Check that the harness's comparison passes identical results and catches small differences,
using fake_sinew.py (NEURON's own output, optionally perturbed) in place of sinew.

    NEURON_MODULE_OPTIONS=-nogui .venv/bin/python tests/neuron/selftest.py
"""

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODEL = HERE.parents[1] / "models" / "validation" / "hh_soma"

CASES = [
    ("identical results pass", {}, 0),
    ("a 1e-5 mV error in v fails", {"SINEW_FAKE_PERTURB": "1e-5"}, 1),
    ("a 1e-7 mV error in v passes", {"SINEW_FAKE_PERTURB": "1e-7"}, 0),
    ("a missing spike fails", {"SINEW_FAKE_DROP_SPIKE": "1"}, 1),
]


def main():
    failed = 0
    for title, env, expected in CASES:
        result = subprocess.run(
            [sys.executable, str(HERE / "harness.py"), str(MODEL), "--sinew", str(HERE / "fake_sinew.py")],
            env={**os.environ, **env},
            capture_output=True,
            text=True,
        )
        # a failed comparison must be reported as one, not be a crash that also exits non-zero
        verdict = "PASS" if expected == 0 else "FAIL"
        good = result.returncode == expected and verdict in result.stdout.splitlines()[-1:]
        failed += not good
        print(f"{'ok  ' if good else 'FAIL'} {title} (exit {result.returncode}, expected {expected})")
        if not good:
            print(result.stdout + result.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

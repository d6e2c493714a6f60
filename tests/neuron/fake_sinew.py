#!/usr/bin/env python3
"""A stand-in for `sinew run MODEL --out DIR --quiet` that writes NEURON's own results, for testing
the harness's comparison (tests/neuron/selftest.py). SINEW_FAKE_PERTURB=X adds X to every value of
the first trace column; SINEW_FAKE_DROP_SPIKE=1 drops the last spike."""

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# run by the harness as an executable, so possibly under a Python without NEURON: use the venv's
VENV_PYTHON = HERE.parents[1] / ".venv" / "bin" / "python"


def main(argv):
    if len(argv) < 4 or argv[0] != "run" or "--out" not in argv:
        print("usage: fake_sinew.py run MODEL --out DIR [--quiet]", file=sys.stderr)
        return 2
    model = argv[1]
    out = Path(argv[argv.index("--out") + 1])
    subprocess.run(
        [str(VENV_PYTHON), str(HERE / "harness.py"), model, "--neuron-only", "--out", str(out)],
        check=True,
        stderr=subprocess.DEVNULL,
    )
    perturb = float(os.environ.get("SINEW_FAKE_PERTURB", "0"))
    if perturb:
        lines = (out / "traces.csv").read_text().splitlines()
        changed = [lines[0]]
        for line in lines[1:]:
            fields = line.split(",")
            fields[1] = repr(float(fields[1]) + perturb)
            changed.append(",".join(fields))
        (out / "traces.csv").write_text("\n".join(changed) + "\n")
    if os.environ.get("SINEW_FAKE_DROP_SPIKE"):
        lines = (out / "spikes.csv").read_text().splitlines()
        (out / "spikes.csv").write_text("\n".join(lines[:-1]) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

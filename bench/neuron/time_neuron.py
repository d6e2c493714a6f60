#!/usr/bin/env python3
"""Time NEURON 9.0.2 on a sinew model file: simulation time only, NEURON's fast fixed-step path.

    .venv/bin/python bench/neuron/time_neuron.py MODEL [--reps N] [--tstop T] [--serve]

MODEL is a model folder (holding model.toml) or a model file (docs/model-format.md). The model is
built in NEURON by the differential harness (tests/neuron/harness.py, class NeuronModel), so the
NEURON model is the one the harness checks against sinew. The harness always records t every step;
that recording is removed here, so only the model's own [[record]]/[[spikes]] cost anything.

One repetition is what `sinew bench` times on its side:

    pc = h.ParallelContext(); pc.set_maxstep(10)
    h.finitialize(v_init); pc.psolve(tstop)

Without --serve: runs N repetitions (default 3) and prints one JSON object (seconds of each, the
median, the build time, spike counts). With --serve (how `sinew bench` drives it, so repetitions of
sinew and NEURON can be interleaved): prints `ready <build seconds>`, then answers every line `run`
on stdin with `<seconds> <spike count>` and stops at `quit` or end of input.
"""

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("NEURON_MODULE_OPTIONS", "-nogui")

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "neuron"))

import harness  # noqa: E402  (the model builder shared with the differential tests)


class Timed:
    """A model built once in NEURON, run as often as asked."""

    def __init__(self, model_path, tstop):
        from neuron import h

        started = time.perf_counter()
        h.load_file("stdrun.hoc")
        file, data = harness.load_model(model_path)
        self.model = harness.NeuronModel(h, file, data)
        # the harness records t at every step for its comparison; a benchmark does not need it
        self.model.t_vec.play_remove()
        self.h = h
        self.tstop = self.model.settings.tstop if tstop is None else tstop
        self.model.apply_settings()
        self.pc = h.ParallelContext()
        self.pc.set_maxstep(10)
        self.build_seconds = time.perf_counter() - started

    def run_once(self):
        """Seconds of finitialize + psolve, and the number of spikes recorded."""
        h = self.h
        started = time.perf_counter()
        h.finitialize(self.model.settings.v_init)
        self.pc.psolve(self.tstop)
        seconds = time.perf_counter() - started
        spikes = sum(len(times) for times in self.model.spikes().values())
        return seconds, spikes


def main(argv=None):
    parser = argparse.ArgumentParser(description="Time NEURON on a sinew model file.")
    parser.add_argument("model", help="a model folder (with model.toml) or a model .toml file")
    parser.add_argument("--reps", type=int, default=3, help="repetitions without --serve (default 3)")
    parser.add_argument("--tstop", type=float, default=None, help="ms (default: the model's tstop)")
    parser.add_argument("--serve", action="store_true", help="answer `run` lines on stdin (for sinew bench)")
    args = parser.parse_args(argv)
    try:
        timed = Timed(args.model, args.tstop)
    except harness.ModelError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.serve:
        print(f"ready {timed.build_seconds:.6f}", flush=True)
        for line in sys.stdin:
            command = line.strip()
            if command == "quit":
                break
            if command != "run":
                print(f"error: unknown command {command!r} (expected `run` or `quit`)", flush=True)
                continue
            seconds, spikes = timed.run_once()
            print(f"{seconds:.9f} {spikes}", flush=True)
        return 0
    runs = [timed.run_once() for _ in range(max(1, args.reps))]
    seconds = [s for s, _ in runs]
    report = dict(
        model=str(args.model),
        tstop=timed.tstop,
        neuron=timed.h.nrnversion(),
        build_seconds=timed.build_seconds,
        seconds=seconds,
        median_seconds=statistics.median(seconds),
        spikes=runs[-1][1],
    )
    json.dump(report, sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

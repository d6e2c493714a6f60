#!/usr/bin/env python3
"""Compare run_peer.py summaries with tests/data/paper_reference.json (the reference tolerances of docs/paper-models.md).

Usage: check_reference.py SUMMARY.json [SUMMARY.json ...]   (the JSON printed by run_peer.py)
Prints one line per quantity and exits non-zero if any is outside its tolerance.
"""

import json
import pathlib
import sys

REF = json.loads((pathlib.Path(__file__).resolve().parents[2] / "tests/data/paper_reference.json").read_text())


def main():
    bad = 0

    def check(name, got, want, tol):
        nonlocal bad
        ok = abs(got - want) <= tol
        bad += not ok
        print(f"{'ok ' if ok else 'BAD'} {name}: {got:.6g} vs {want:.6g} (tol {tol:.3g})")

    for path in sys.argv[1:]:
        s = json.loads(pathlib.Path(path).read_text())
        ref = REF["models"][s["model"]]
        m = s["model"]
        if m != "closedloop_cpg":
            for n, r in ref["spikes"].items():
                got = s["spikes"][n]
                if len(got) != r["count"]:
                    bad += 1
                    print(f"BAD {m} {n} spike count {len(got)} vs {r['count']}")
                    continue
                for i, (g, w) in enumerate(zip(got, r["times_ms"])):
                    check(f"{m} {n} spike {i}", g, w, r["tol_ms"])
            for k, r in ref["peak_force"].items():
                check(f"{m} {k} peak N", s["peak_force_N"][k]["value"], r["peak_N"], r["rel_tol"] * r["peak_N"])
                check(f"{m} {k} peak t", s["peak_force_N"][k]["t"], r["t_ms"], r["t_tol_ms"])
            for k, r in ref["hip"].items():
                check(f"{m} hip {k}", s["hip_rad"][k]["value"], r["rad"], abs(r["rel_tol"] * r["rad"]))
                check(f"{m} hip {k} t", s["hip_rad"][k]["t"], r["t_ms"], r["t_tol_ms"])
        else:
            c = s["cpg"]
            p = ref["period"]
            check(f"{m} period", c["period"], p["ms"], p["rel_tol"] * p["ms"])
            check(f"{m} cv", c["cv"], 0.0, p["cv_max"])
            u = ref["v1_upcrossings"]
            if len(c["v1_upcrossings"]) != u["count"]:
                bad += 1
                print(f"BAD {m} V1 crossing count {len(c['v1_upcrossings'])} vs {u['count']}")
            for i, (g, w) in enumerate(zip(c["v1_upcrossings"], u["times_ms"])):
                check(f"{m} V1 crossing {i}", g, w, u["tol_rel_period"] * p["ms"])
            for k, r in ref["peak_pull"].items():
                check(f"{m} {k} peak pull mN", s["peak_pull"][k]["mN"], r["mN"], r["rel_tol"] * r["mN"])
            for k in ("max", "min"):
                r = ref["hip"][k]
                check(f"{m} hip {k}", s["hip_rad"][k]["value"], r["rad"], abs(r["rel_tol"] * r["rad"]))
            fl = ref["feedback_length"]
            for k in ("L1", "L2"):
                for j in (0, 1):
                    check(f"{m} {k} {'min' if j == 0 else 'max'}", s["feedback_length"][k][j], fl[k][j],
                          fl["abs_tol"])
    print("all within tolerance" if bad == 0 else f"{bad} outside tolerance")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Compare real-world mechanisms (not in the repository) between sinew and NEURON.

    .venv/bin/python scripts/realworld-diff.py [--only NAME ...] [--out /tmp/rw] [--jobs 2] [--table]

For every entry of MODELS below, builds a model folder OUT/<name>/ (default /tmp/rw) from the corpus in
target/realworld/src (see scripts/realworld-corpus.md; the files keep their authors' licences and are
never committed): the .mod files (with their INCLUDEs) are copied into OUT/<name>/mods/, and a
model.toml puts them on a 20 x 20 um soma with pas (plus hh, or the partner mechanisms the entry
names), driven by an IClamp (density mechanisms) or a NetStim -> NetCon (point processes), recording v
and the first STATE of the mechanism. Then it runs tests/neuron/harness.py on each and prints one
Markdown table row per model: source, file, kind, result (the largest |dv| in mV, or the failure).
"""

import argparse
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO / "target" / "realworld" / "src"
DBBS = "dbbs_catalogue-6.0.1-py2.py3-none-any/dbbs_catalogue/mods/neuron"
BMTK = "bmtk-1.2.0-py2.py3-none-any/bmtk/utils/scripts/bionet/mechanisms/modfiles"
PYNN = "pynn-0.13.0-py3-none-any/pyNN/neuron/nmodl"
HNN = "hnn_core-0.6.1/hnn_core-0.6.1/hnn_core/mod"
SEARCH = "search-ids"
GITHUB = "github"

# Partner mechanisms: a calcium source for pools, a calcium pool for calcium-dependent channels.
CA_SOURCE = [f"{BMTK}/Ca_HVA.mod"]
CA_POOL = [f"{BMTK}/Ca_HVA.mod", f"{BMTK}/CaDynamics.mod"]

# name, main .mod (relative to CORPUS), kind, partner .mods, extra settings
#   kind: "channel" (density, with hh), "lone" (density without hh), "point" (NetStim -> it),
#         "artificial" (an artificial cell, its spikes recorded)
#   extra: params (dict for the main mechanism), amp (IClamp nA), weight (NetCon), tstop, record (vars)
MODELS = [
    ("bmtk_NaTs", f"{BMTK}/NaTs.mod", "channel", [], {}),
    ("bmtk_Nap", f"{BMTK}/Nap.mod", "channel", [], {}),
    ("bmtk_Kv3_1", f"{BMTK}/Kv3_1.mod", "channel", [], {}),
    ("bmtk_Im", f"{BMTK}/Im.mod", "channel", [], {}),
    ("bmtk_Ih", f"{BMTK}/Ih.mod", "channel", [], {}),
    ("bmtk_Ca_LVA", f"{BMTK}/Ca_LVA.mod", "channel", [], {}),
    ("bmtk_CaDynamics", f"{BMTK}/CaDynamics.mod", "channel", CA_SOURCE, {"record": ["soma(0.5).cai"]}),
    ("bmtk_SK", f"{BMTK}/SK.mod", "channel", CA_POOL, {}),
    ("bmtk_NaV", f"{BMTK}/NaV.mod", "channel", [], {}),
    ("bmtk_Kd", f"{BMTK}/Kd.mod", "channel", [], {}),
    ("hnn_hh2", f"{HNN}/hh2.mod", "lone", [], {}),
    ("hnn_km", f"{HNN}/km.mod", "channel", [], {}),
    ("hnn_cat", f"{HNN}/cat.mod", "channel", [], {}),
    ("hnn_ar", f"{HNN}/ar.mod", "channel", [], {}),
    ("hnn_kca_cad", f"{HNN}/kca.mod", "channel", [f"{BMTK}/Ca_HVA.mod", f"{HNN}/cad.mod"], {}),
    ("dbbs_Nav1_6", f"{DBBS}/Nav1_6__0.mod", "channel", [], {}),
    ("dbbs_Na_granule", f"{DBBS}/Na__granule_cell.mod", "channel", [], {}),
    ("dbbs_Kv4_3", f"{DBBS}/Kv4_3__0.mod", "channel", [], {}),
    ("dbbs_Kir2_3", f"{DBBS}/Kir2_3__0.mod", "channel", [], {}),
    ("dbbs_Km_granule", f"{DBBS}/Km__granule_cell.mod", "channel", [], {}),
    ("dbbs_HCN1", f"{DBBS}/HCN1__0.mod", "channel", [], {}),
    ("dbbs_Cav2_1_ghk", f"{DBBS}/Cav2_1__0.mod", "channel", [], {}),
    ("dbbs_Cav3_1_ghk", f"{DBBS}/Cav3_1__0.mod", "channel", [], {}),
    ("dbbs_Ca_granule", f"{DBBS}/Ca__granule_cell.mod", "channel", [], {}),
    ("dbbs_Kca1_1_BK", f"{DBBS}/Kca1_1__0.mod", "channel", CA_POOL, {}),
    ("dbbs_Kca2_2_SK", f"{DBBS}/Kca2_2__0.mod", "channel", CA_POOL, {}),
    ("dbbs_Kca3_1", f"{DBBS}/Kca3_1__0.mod", "channel", CA_POOL, {}),
    ("dbbs_cdp5_CR", f"{DBBS}/cdp5__CR.mod", "channel", CA_SOURCE, {"record": ["soma(0.5).cai"]}),
    ("dbbs_AMPA_granule", f"{DBBS}/AMPA__granule.mod", "point", [], {}),
    ("dbbs_NMDA_granule", f"{DBBS}/NMDA__granule.mod", "point", [], {}),
    ("dbbs_GABA_biexp", f"{DBBS}/GABA__biexp.mod", "point", [], {}),
    ("search_cad", f"{SEARCH}/cad_1439927483.mod", "channel", CA_SOURCE, {"record": ["soma(0.5).cai"]}),
    ("search_cadyn_euler", f"{SEARCH}/cadyn_new_3340291038.mod", "channel", CA_SOURCE,
     {"record": ["soma(0.5).cai"]}),
    ("search_Ca_L_sparse", f"{SEARCH}/Ca_L_2911111639.mod", "channel", [], {}),
    ("search_IA", f"{SEARCH}/IA_3228321898.mod", "channel", [], {}),
    ("search_skahp", f"{SEARCH}/skahp_3026958328.mod", "channel", CA_POOL, {}),
    ("search_ghkampa", f"{SEARCH}/ghkampa_2739677819.mod", "point", [], {}),
    ("search_ExpSynSTDP", f"{SEARCH}/ExpSynSTDP_2693710732.mod", "point", [], {}),
    ("search_mySTDP", f"{SEARCH}/mySTDP_3098401945.mod", "point", [], {}),
    ("github_buff_Ca", f"{GITHUB}/soltesz-lab_ca1/buff_Ca.mod", "channel", CA_SOURCE,
     {"record": ["soma(0.5).cai"]}),
    ("github_CadepK", f"{GITHUB}/neurosutras_CA1Sim/Aradi_CadepK.mod", "channel", CA_SOURCE, {}),
    ("github_ampa_kin", f"{GITHUB}/neurosutras_CA1Sim/ampa_kin.mod", "point", [], {}),
    ("github_gabab", f"{GITHUB}/neurosutras_CA1Sim/gabab.mod", "point", [], {}),
    ("pynn_hh_traub", f"{PYNN}/hh_traub.mod", "lone", [], {}),
    ("pynn_tmgsyn", f"{PYNN}/tmgsyn.mod", "point", [], {}),
    # Weight adjusters write a POINTER to the NetCon weight in PyNN; here it points to the `del` of
    # an IClamp of amplitude 0 (harmless, and recorded as `wsyn`).
    ("pynn_tsodyksmarkram", f"{PYNN}/tsodyksmarkram.mod", "point", [], {"pointer": "wsyn"}),
    ("pynn_stdwa_songabbott", f"{PYNN}/stdwa_songabbott.mod", "point", [], {"pointer": "wsyn"}),
    ("pynn_gsfa_grr", f"{PYNN}/gsfa_grr.mod", "point", [], {}),
    ("pynn_tmisyn", f"{PYNN}/tmisyn.mod", "point", [], {"weight": 0.05}),
    ("pynn_alphasyn", f"{PYNN}/alphasyn.mod", "point", [], {}),
    ("search_rel_exp", f"{SEARCH}/rel_exp_34645769879.mod", "point", [], {}),
    ("search_Log_E2Syn2", f"{SEARCH}/Log_E2Syn2_7094484175.mod", "point", [], {}),
    ("search_kca_nomethod", f"{SEARCH}/kca_2675233243.mod", "channel", CA_POOL, {}),
    ("search_Ca_conc_nca", f"{SEARCH}/Ca_conc_69746691624.mod", "channel", CA_SOURCE,
     {"record": ["soma(0.5).cai", "soma(0.5).eca"]}),
    ("dbbs_Kv1_5", f"{DBBS}/Kv1_5__0.mod", "channel", [], {}),
    ("dbbs_Cav1_2_lca", f"{DBBS}/Cav1_2__0.mod", "channel", CA_POOL, {}),
    ("dbbs_HCN2", f"{DBBS}/HCN2__0.mod", "channel", [], {}),
    ("bmtk_Ca_HVA", f"{BMTK}/Ca_HVA.mod", "channel", [], {}),
    ("pynn_izhikevich", f"{PYNN}/izhikevich.mod", "point", [], {"weight": 0.0}),
    ("pynn_adexp", f"{PYNN}/adexp.mod", "point", [], {"weight": 0.0}),
    ("pynn_gammastim", f"{PYNN}/gammastim.mod", "artificial", [], {}),
    ("pynn_poisson_refractory", f"{PYNN}/poisson_stim_refractory.mod", "artificial", [], {}),
    ("lfpy_expsyni", "lfpy-2.3.7/lfpy-2.3.7/LFPy/test/expsyni.mod", "point", [], {}),
]

NAME = re.compile(r"\b(SUFFIX|POINT_PROCESS|ARTIFICIAL_CELL)\s+(\w+)")
INCLUDE = re.compile(r'^\s*INCLUDE\s+"([^"]+)"', re.MULTILINE)
STATE_BLOCK = re.compile(r"\bSTATE\s*\{([^}]*)\}", re.DOTALL)


def strip_comments(text):
    text = re.sub(r"\bCOMMENT\b.*?\bENDCOMMENT\b", "", text, flags=re.DOTALL)
    return re.sub(r"[:?][^\n]*", "", text)


def mod_info(path):
    """(kind keyword, mechanism name, first scalar STATE or None) of a .mod file."""
    text = strip_comments(path.read_text(errors="replace"))
    found = NAME.search(text)
    if not found:
        raise SystemExit(f"{path}: no SUFFIX/POINT_PROCESS/ARTIFICIAL_CELL")
    state = None
    block = STATE_BLOCK.search(text)
    if block:
        for token in re.findall(r"[A-Za-z_]\w*(?:\s*\[[^\]]*\])?", block.group(1)):
            if "[" not in token and token not in ("FROM", "TO"):
                state = token
                break
    return found.group(1), found.group(2), state


def copy_mod(src, folder):
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(src, folder / src.name)
    for inc in INCLUDE.findall(src.read_text(errors="replace")):
        shutil.copy(src.parent / inc, folder / Path(inc).name)


def build_model(out, name, main, kind, partners, extra):
    folder = out / name
    if folder.exists():
        shutil.rmtree(folder)
    mods = folder / "mods"
    for rel in [main] + partners:
        copy_mod(CORPUS / rel, mods)
    keyword, mech, state = mod_info(CORPUS / main)
    tstop = extra.get("tstop", 60 if kind != "artificial" else 200)
    lines = [
        f"# Built by scripts/realworld-diff.py from target/realworld/src/{main}",
        "[simulation]",
        f"tstop = {tstop}",
        "celsius = 34" if name.startswith(("bmtk", "dbbs", "github", "search")) else "celsius = 6.3",
        f'mechanisms = ["{mods}"]',
        "",
        "[[section]]",
        'name = "soma"',
        "L = 20",
        "diam = 20",
        "[section.insert.pas]",
        "g = 1e-4",
        "e = -65",
    ]
    if kind in ("channel", "point"):
        lines.append("[section.insert.hh]")
    for rel in partners:
        lines.append(f"[section.insert.{mod_info(CORPUS / rel)[1]}]")
    if kind in ("channel", "lone"):
        lines.append(f"[section.insert.{mech}]")
        for key, value in extra.get("params", {}).items():
            lines.append(f"{key} = {value}")
    lines += [
        "",
        "[[point]]",
        'name = "stim"',
        'mechanism = "IClamp"',
        'at = "soma(0.5)"',
        f"params = {{ del = 5, dur = 40, amp = {extra.get('amp', 0.3)} }}",
    ]
    records = [("v", "soma(0.5).v")]
    if kind == "point":
        lines += ["", "[[point]]", 'name = "syn"', f'mechanism = "{mech}"', 'at = "soma(0.5)"']
        lines += [
            "",
            "[[artificial]]",
            'name = "ns"',
            'mechanism = "NetStim"',
            "params = { start = 3, interval = 7, number = 6, noise = 0 }",
            "",
            "[[netcon]]",
            'source = "ns"',
            'target = "syn"',
            "delay = 1",
            f"weight = [{extra.get('weight', 0.002)}]",
        ]
        if state:
            records.append((state, f"syn.{state}"))
        if "pointer" in extra:
            lines += ["", "[[point]]", 'name = "holder"', 'mechanism = "IClamp"', 'at = "soma(0.5)"',
                      "params = { del = 0, dur = 0, amp = 0 }"]
            lines += ["", "[[pointer]]", 'owner = "syn"', f'pointer = "{extra["pointer"]}"',
                      'target = "holder.del"']
            records.append((extra["pointer"], "holder.del"))
    elif kind == "artificial":
        lines += ["", "[[artificial]]", 'name = "cell"', f'mechanism = "{mech}"']
        lines += ["", "[[spikes]]", 'name = "cell"', 'source = "cell"']
    elif state and not extra.get("record"):
        # (a pool's STATE is often cai itself: those entries record the ion variable instead)
        records.append((state, f"soma(0.5).{mech}.{state}"))
    for var in extra.get("record", []):
        records.append((var.split(".")[-1], var))
    for label, var in records:
        lines += ["", "[[record]]", f'name = "{label}"', f'var = "{var}"']
    lines += ["", "[[spikes]]", 'name = "soma"', 'source = "soma(0.5)"', "threshold = 0"]
    (folder / "model.toml").write_text("\n".join(lines) + "\n")
    return folder


def run_harness(folder):
    proc = subprocess.run(
        [str(REPO / ".venv/bin/python"), str(REPO / "tests/neuron/harness.py"), str(folder)],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    return proc.returncode, proc.stdout + proc.stderr


def summary(code, output):
    """The largest |dv| (mV) and the worst other recording of the harness output, or the first error."""
    dv = None
    bad = []
    for line in output.splitlines():
        m = re.match(r"(ok|FAIL|BAD|\S+)\s+(\S+)\s+([-+0-9.eE]+|nan|inf)\b", line)
        if not m or m.group(2) in ("|diff|",):
            continue
        if m.group(2) == "v":
            dv = m.group(3)
        if m.group(1) != "ok" and m.group(2) != "spikes":
            bad.append(f"{m.group(2)} {m.group(3)}")
    for line in output.splitlines():
        if line.startswith("FAIL spikes"):
            bad.append(line[len("FAIL "):].strip())
    if code == 2 or dv is None:
        lines = [l.strip() for l in output.splitlines() if l.strip()]
        # The innermost error (sinew's own message comes after the harness's "... failed" line).
        errors = [l for l in lines if l.lower().startswith("error") or "failed" in l.lower()]
        return "fails: " + (errors[-1] if errors else lines[-1] if lines else "?")[:160]
    if code == 0:
        return f"ok: max\\|dv\\| = {dv} mV"
    return f"MISMATCH: max\\|dv\\| = {dv} mV; " + ", ".join(bad)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", nargs="*")
    parser.add_argument("--out", default="/tmp/rw")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--build-only", action="store_true")
    args = parser.parse_args()
    out = Path(args.out)
    chosen = [m for m in MODELS if not args.only or m[0] in args.only]
    folders = [(m, build_model(out, *m)) for m in chosen]
    if args.build_only:
        return
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda mf: run_harness(mf[1]), folders))
    print("| model | source file | kind | result |")
    print("|---|---|---|---|")
    for ((name, main, kind, partners, _), folder), (code, output) in zip(folders, results):
        (folder / "harness.log").write_text(output)
        source = main.split("/")[0].split("-")[0]
        print(f"| {name} | {source} `{Path(main).name}` | {kind} | {summary(code, output)} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())

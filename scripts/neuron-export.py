#!/usr/bin/env python3
"""Export a model built in NEURON (hoc, Python or a morphology file) as a sinew model.toml.

Run it with the project's venv (NEURON 9.0.2):

    .venv/bin/python scripts/neuron-export.py --hoc cell.hoc --out cell/model.toml
    .venv/bin/python scripts/neuron-export.py --python cell.py --mod-dir mods --out cell/model.toml
    .venv/bin/python scripts/neuron-export.py --swc cell.swc --insert "soma*:hh" \\
        --insert "dend*,apic*,axon*:pas" --python setup.py --out cell/model.toml

The model is built in NEURON exactly as given (`--hoc`: h.load_file; `--python`: the file is run with
`h` defined; `--swc`: NEURON's Import3d), then `--insert` puts mechanisms into the sections whose
names match, then a `--python` file given together with `--swc` runs (to set nseg, parameters, …).
Every section of h.allsec() is written: name, nseg, Ra, cm, the 3-D points or L and diam, the parent
and the density mechanisms with every PARAMETER that differs from its default somewhere (one number,
or one per segment), and ion values that differ from NEURON's defaults; then every point process
([[point]], at its segment), artificial cell ([[artificial]]) and NetCon ([[netcon]]; one without a
target is also a [[spikes]] record), and the GLOBAL parameters that the model changed ([globals]).
Recordings are not exported. `--check` then runs the exported file in sinew and the model in NEURON
with one IClamp added and compares v in every section and the spike times (docs/model-format.md,
"From a NEURON model or a morphology file").
"""

import argparse
import atexit
import fnmatch
import os
import re
import shutil
import subprocess
import struct
import sys
import tempfile
import traceback


class ExportError(Exception):
    """An expected problem: printed as one message, without a traceback."""


SECTION_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?$")
# Mechanisms that are part of every section or are not mechanisms a model inserts.
SKIPPED = {"morphology", "capacitance"}
UNSUPPORTED = {
    "extracellular": "extracellular is not supported by sinew",
}


def fail(message):
    raise ExportError(message)


def number(value, where):
    """A float as TOML text (shortest round-trip form), refusing NaN and infinities."""
    value = float(value)
    if value != value or value in (float("inf"), float("-inf")):
        fail(f"{where}: the value {value} is not a finite number (sinew refuses it)")
    text = repr(value)
    if text.endswith(".0"):
        text = text[:-2]
    return text


def single(value, where):
    """A coordinate NEURON keeps in single precision: the shortest text that reads back (as a
    double, then rounded to single precision, as sinew reads it) as the same single-precision value."""
    value = float(value)
    number(value, where)
    f32 = struct.unpack("f", struct.pack("f", value))[0]
    for digits in range(1, 18):
        text = f"{value:.{digits}g}"
        if struct.unpack("f", struct.pack("f", float(text)))[0] == f32:
            return number(float(text), where)
    return number(value, where)


def values_text(values, where):
    """One number when all are equal, else a list (one per segment)."""
    if all(v == values[0] for v in values):
        return number(values[0], where)
    return "[" + ", ".join(number(v, f"{where}[{i}]") for i, v in enumerate(values)) + "]"


def load_neuron():
    try:
        from neuron import h  # noqa: F401
    except ImportError as e:
        fail(f"cannot import NEURON ({e}): run this script with the project's .venv/bin/python")
    from neuron import h

    h.load_file("stdrun.hoc")
    return h


def nrnivmodl_path():
    here = os.path.dirname(sys.executable)
    candidate = os.path.join(here, "nrnivmodl")
    if os.path.isfile(candidate):
        return candidate
    found = shutil.which("nrnivmodl")
    if not found:
        fail("nrnivmodl not found next to the Python interpreter or on PATH")
    return found


def load_mechanisms(h, mod_dir):
    """Loads the compiled mechanisms of `mod_dir`, compiling its .mod files first if needed."""
    if not os.path.isdir(mod_dir):
        fail(f"{mod_dir}: --mod-dir is not a folder")
    for arch in ("x86_64", "arm64", "aarch64"):
        for lib in (".libs/libnrnmech.so", "libnrnmech.so"):
            path = os.path.join(mod_dir, arch, lib)
            if os.path.isfile(path):
                if not h.nrn_load_dll(path):
                    fail(f"{path}: NEURON could not load the compiled mechanisms")
                return
    mods = sorted(f for f in os.listdir(mod_dir) if f.endswith(".mod"))
    if not mods:
        fail(f"{mod_dir}: no .mod files and no compiled mechanisms (x86_64/libnrnmech.so)")
    build = tempfile.mkdtemp(prefix="neuron-export-")
    atexit.register(shutil.rmtree, build, True)
    for f in mods:
        shutil.copy(os.path.join(mod_dir, f), build)
    result = subprocess.run(
        [nrnivmodl_path()], cwd=build, capture_output=True, text=True
    )
    if result.returncode != 0:
        tail = "\n".join((result.stdout + result.stderr).strip().splitlines()[-20:])
        fail(f"{mod_dir}: nrnivmodl failed to compile the .mod files:\n{tail}")
    for arch in ("x86_64", "arm64", "aarch64"):
        path = os.path.join(build, arch, ".libs", "libnrnmech.so")
        if not os.path.isfile(path):
            path = os.path.join(build, arch, "libnrnmech.so")
        if os.path.isfile(path):
            if not h.nrn_load_dll(path):
                fail(f"{path}: NEURON could not load the mechanisms compiled from {mod_dir}")
            return
    fail(f"{mod_dir}: nrnivmodl ran but no libnrnmech.so was made in {build}")


def density_mechanisms(h):
    """The names of NEURON's density mechanisms, in NEURON's type order."""
    mt = h.MechanismType(0)
    name = h.ref("")
    names = []
    for i in range(int(mt.count())):
        mt.select(i)
        mt.selected(name)
        names.append(name[0])
    return names


def parameters(h, mech):
    """The PARAMETER RANGE variables of `mech`: (name with suffix, base name, size, defaults)."""
    ms = h.MechanismStandard(mech, 1)
    name = h.ref("")
    out = []
    for i in range(int(ms.count())):
        size = int(ms.name(name, i))
        full = name[0]
        suffix = "_" + mech
        base = full[: -len(suffix)] if full.endswith(suffix) else full
        defaults = [ms.get(full, j) for j in range(size)]
        out.append((full, base, size, defaults))
    return out


def point_mechanisms(h):
    """NEURON's POINT_PROCESS and ARTIFICIAL_CELL types: (name, is artificial), in type order."""
    mt = h.MechanismType(1)
    name = h.ref("")
    out = []
    for i in range(int(mt.count())):
        mt.select(i)
        mt.selected(name)
        out.append((name[0], bool(mt.is_artificial(i))))
    return out


def point_parameters(h, mech):
    """The PARAMETER RANGE variables of a point process or artificial cell: (name, size, defaults)."""
    ms = h.MechanismStandard(mech, 1)
    name = h.ref("")
    out = []
    for i in range(int(ms.count())):
        size = int(ms.name(name, i))
        out.append((name[0], size, [ms.get(name[0], j) for j in range(size)]))
    return out


def global_parameters(h, mech):
    """The GLOBAL PARAMETERs of `mech` (NEURON's names, `name_suffix`) with their values now."""
    out = []
    if mech.endswith("_ion"):
        return out  # ion values: [ions.*]
    ms = h.MechanismStandard(mech, -1)
    name = h.ref("")
    for i in range(int(ms.count())):
        size = int(ms.name(name, i))
        value = global_value(h, name[0], size)
        if value is not None:
            out.append((name[0], size, value))
    return out


def global_value(h, name, size):
    """A GLOBAL's value (a list of `size` numbers), or None when hoc cannot give it."""
    try:
        raw = getattr(h, name)
        return [float(raw[j]) for j in range(size)] if size > 1 else [float(raw)]
    except Exception:  # not readable from Python (NEURON's message is printed): not exported
        return None


class Defaults:
    """Each mechanism's parameter defaults, taken before the model's code runs when possible."""

    def __init__(self, h):
        self.h = h
        self.known = {m: parameters(h, m) for m in density_mechanisms(h)}
        self.points = {m: point_parameters(h, m) for m, _ in point_mechanisms(h)}
        self.globals = {}
        for m in density_mechanisms(h) + [m for m, _ in point_mechanisms(h)]:
            self.globals[m] = global_parameters(h, m)

    def point(self, mech):
        if mech not in self.points:
            self.points[mech] = point_parameters(self.h, mech)
        return self.points[mech]

    def get(self, mech):
        if mech not in self.known:
            self.known[mech] = parameters(self.h, mech)
        return self.known[mech]


# The namespaces of the Python files run: kept, since a section lives only as long as a reference.
KEEP = []


def run_python(h, path):
    source = read_text(path)
    env = {"__name__": "__main__", "__file__": path, "h": h}
    KEEP.append(env)
    try:
        code = compile(source, path, "exec")
    except SyntaxError as e:
        fail(f"{path}:{e.lineno}: syntax error: {e.msg}")
    try:
        exec(code, env)
    except SystemExit as e:
        if e.code not in (None, 0):
            fail(f"{path}: the script exited with status {e.code}")
    except Exception as e:  # the user's code: report where it failed, without a traceback
        line = ""
        for frame in traceback.extract_tb(e.__traceback__):
            if os.path.abspath(frame.filename) == os.path.abspath(path):
                line = f":{frame.lineno}"
        fail(f"{path}{line}: {type(e).__name__}: {e}")


def read_text(path):
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        fail(f"{path}: no such file")
    except (OSError, UnicodeDecodeError) as e:
        fail(f"{path}: cannot read it ({e})")


def run_hoc(h, path):
    read_text(path)  # a clear error for a missing or unreadable file
    try:
        ok = h.load_file(1, path)
    except RuntimeError:
        fail(f"{path}: NEURON could not load it (its hoc error is above)")
    if not ok:
        fail(f"{path}: NEURON could not load it (hoc error above)")


def import_swc(h, path):
    read_text(path)
    h.load_file("import3d.hoc")
    try:
        reader = h.Import3d_SWC_read()
        reader.input(path)
    except RuntimeError:
        fail(f"{path}: NEURON's Import3d could not read it (its messages are above)")
    # Import3d also raises `err` for files it builds without complaint (a single-point soma, a
    # branch off a dendrite's first point) and NEURON instantiates them anyway: so does this
    if reader.err:
        print(
            f"note: {path}: Import3d flagged the file (as it does for a single-point soma); "
            "the sections are built as NEURON builds them",
            file=sys.stderr,
        )
    try:
        gui = h.Import3d_GUI(reader, False)
        gui.instantiate(None)
    except RuntimeError:
        fail(f"{path}: NEURON's Import3d could not make the sections (its messages are above)")
    if not any(True for _ in h.allsec()):
        fail(f"{path}: Import3d made no sections (is it an SWC file?)")


def insert(h, rules, mechs):
    """`--insert PATTERNS:MECHS`, e.g. "soma*:hh" or "dend*,apic*:pas,hh"."""
    for rule in rules:
        if ":" not in rule:
            fail(f"--insert {rule!r}: expected PATTERN:MECHANISM (e.g. \"dend*:pas\")")
        patterns, names = rule.rsplit(":", 1)
        patterns = [p for p in patterns.split(",") if p]
        names = [n for n in names.split(",") if n]
        for n in names:
            if n in SKIPPED or n.endswith("_ion"):
                fail(
                    f"--insert {rule!r}: `{n}` is not a mechanism to insert (ions come with the "
                    "mechanisms that use them)"
                )
            if n not in mechs:
                close = [
                    m for m in mechs
                    if m.lower().startswith(n[:2].lower()) and m not in SKIPPED
                    and not m.endswith("_ion")
                ]
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                fail(
                    f"--insert {rule!r}: unknown density mechanism `{n}`{hint}; load its .mod "
                    f"files with --mod-dir"
                )
        # `*` and `?` are wildcards; brackets are literal, as in NEURON's names (`dend[0]`)
        literal = [p.replace("[", "\0").replace("]", "[]]").replace("\0", "[[]") for p in patterns]
        matched = 0
        for sec in h.allsec():
            if any(fnmatch.fnmatchcase(sec.name(), p) for p in literal):
                matched += 1
                for n in names:
                    sec.insert(n)
        if matched == 0:
            fail(f"--insert {rule!r}: no section's name matches {', '.join(patterns)}")


def names_of(h):
    return sinew_names(h)[0]


def sinew_names(h):
    """NEURON's section names, mapped to names sinew accepts where needed."""
    names = {}
    used = set()
    mapped = []
    # a Python cell without __repr__ names its sections by memory address, which changes from run
    # to run: number the objects in the order they first appear instead
    objects = {}

    def stable(name):
        return re.sub(
            r"<([\w.]+) object at 0x[0-9a-fA-F]+>",
            lambda m: f"{m.group(1).split('.')[-1]}_{objects.setdefault(m.group(0), len(objects))}",
            name,
        )

    for sec in h.allsec():
        neuron_name = sec.name()
        if SECTION_NAME.match(neuron_name) and neuron_name not in used:
            name = neuron_name
        else:
            m = re.match(r"^(.*?)(\[[0-9]+\])?$", stable(neuron_name))
            stem, index = m.group(1), m.group(2) or ""
            stem = re.sub(r"[^A-Za-z0-9_]+", "_", stem).strip("_") or "sec"
            if stem[0].isdigit():
                stem = "s_" + stem
            name = stem + index
            k = 2
            while name in used:
                name = f"{stem}_{k}{index}"
                k += 1
            mapped.append((neuron_name, name))
        used.add(name)
        names[sec] = name
    return names, mapped


def export(h, args, defaults, source):
    mechs = density_mechanisms(h)
    names, mapped = sinew_names(h)
    if int(h.secondorder) == 1:
        fail(f"{source}: secondorder = 1 is not supported by sinew (0 or 2 are)")
    network = Network(h, names, defaults)
    used = set(network.used_mechs)
    for sec in h.allsec():
        used.update(m for m in mechs if sec.has_membrane(m))
    for mech, what in sorted(mod_features(args.mod_dir).items()):
        if mech in used:
            for item in what:
                if item.startswith("the ids"):
                    network.notes.append(f"{mech}: not exported: {item}")
                else:
                    network.left.append(f"{mech}'s {item}")
    if not names and not network.lines:
        fail(f"{source}: the model has no sections, artificial cells or NetCons")
    lines = [
        f"# Exported from {source} by scripts/neuron-export.py (NEURON {h.nrnversion(5)}).",
        "# Sections, density mechanisms, point processes, artificial cells, NetCons and changed",
        "# GLOBAL parameters are exported; recordings are not (add [[record]] tables by hand). Ion",
        "# values that differ from NEURON's defaults are in [ions.*]. A NetCon without a target is",
        "# also a [[spikes]] record (spikes_0, ...).",
    ]
    if network.left:
        lines.append(f"# Not exported from this model: {', '.join(network.left)}.")
    for note in network.notes:
        lines.append(f"# {note}")
    if h.CVode().active():
        lines.append("# NEURON ran this model with CVode; sinew's integration is fixed step (dt).")
    for old, new in mapped:
        lines.append(f"# section {old} is named {new} here")
    lines += ["", "[simulation]"]
    lines.append(f"tstop = {number(h.tstop, 'tstop')}")
    lines.append(f"dt = {number(h.dt, 'dt')}")
    lines.append(f"celsius = {number(h.celsius, 'celsius')}")
    lines.append(f"v_init = {number(args.v_init, '--v-init')}")
    if int(h.secondorder) == 2:
        lines.append("secondorder = 2")
    gix = int(h.Random().Random123_globalindex())
    if gix:
        lines.append(f"random123_globalindex = {gix}")
    if args.mod_dir:
        out_dir = os.path.dirname(os.path.abspath(args.out))
        rel = os.path.relpath(args.mod_dir, out_dir)
        if rel.startswith(".."):
            rel = args.mod_dir  # outside the model's folder: an absolute path
        lines.append(f"mechanisms = [{toml_string(rel)}]")

    lines += globals_text(h, defaults, used)
    refuse_hand_set_ion_styles(h, mechs)
    lines += ions_text(h, mechs, names)

    for sec in h.allsec():
        name = names[sec]
        where = f"section {sec.name()}"
        if sec.rallbranch != 1:
            fail(f"{where}: rallbranch = {sec.rallbranch} is not supported by sinew")
        segs = list(sec)
        lines += ["", "[[section]]", f'name = "{name}"']
        parent = sec.parentseg()
        if parent is not None:
            if sec.orientation() != 0:
                fail(
                    f"{where}: connected to {parent.sec.name()}({parent.x:g}) by its 1 end; "
                    f"sinew connects a child by its 0 end only (connect {sec.name()}(0), …)"
                )
            px = number(parent.x, f"{where}: parent x")
            lines.append(f'parent = "{names[parent.sec]}({px})"')
        lines.append(f"nseg = {sec.nseg}")
        lines.append(f"Ra = {number(sec.Ra, where + ': Ra')}")
        lines.append(f"cm = {values_text([s.cm for s in segs], where + ': cm')}")
        n3d = int(h.n3d(sec=sec))
        if n3d > 0:
            points = []
            for i in range(n3d):
                p = [h.x3d(i, sec=sec), h.y3d(i, sec=sec), h.z3d(i, sec=sec), h.diam3d(i, sec=sec)]
                points.append(
                    "[" + ", ".join(single(v, f"{where}: 3-D point {i}") for v in p) + "]"
                )
            lines.append("pt3d = [")
            lines += [f"    {p}," for p in points]
            lines.append("]")
        else:
            lines.append(f"L = {number(sec.L, where + ': L')}")
            lines.append(f"diam = {values_text([s.diam for s in segs], where + ': diam')}")
        for mech in mechs:
            if mech in SKIPPED or mech.endswith("_ion") or not sec.has_membrane(mech):
                continue
            if mech in UNSUPPORTED:
                fail(f"{where}: {UNSUPPORTED[mech]}")
            lines.append(f"[section.insert.{mech}]")
            for full, base, size, dflt in defaults.get(mech):
                mwhere = f"{where}: {full}"
                per_seg = []
                for s in segs:
                    obj = getattr(s, mech)
                    if size == 1:
                        per_seg.append([getattr(obj, base)])
                    else:
                        arr = getattr(obj, base)
                        per_seg.append([arr[j] for j in range(size)])
                if all(v == dflt for v in per_seg):
                    continue
                if size == 1:
                    text = values_text([v[0] for v in per_seg], mwhere)
                else:
                    if any(v != per_seg[0] for v in per_seg):
                        fail(
                            f"{mwhere}: the array parameter differs between segments; sinew "
                            f"sets an array parameter the same in every segment"
                        )
                    text = "[" + ", ".join(number(x, mwhere) for x in per_seg[0]) + "]"
                lines.append(f"{base} = {text}")
    lines += network.lines
    return "\n".join(lines) + "\n", mapped, network


# NEURON's (and sinew's) defaults of each ion: inside and outside concentration (mM), reversal
# potential (mV); other ions 1 mM, 1 mM, 0 mV.
ION_DEFAULTS = {
    "na": (10.0, 140.0, 50.0),
    "k": (54.4, 2.5, -77.0),
    "ca": (5e-05, 2.0, 132.4579341637009),
}


def point_processes_in(h):
    """The sections that hold a point process (of any type)."""
    holding = set()
    for pname, artificial in point_mechanisms(h):
        if artificial:
            continue
        for pp in h.List(pname):
            seg = pp.get_segment()
            if seg is not None:
                holding.add(seg.sec)
    return holding


def refuse_hand_set_ion_styles(h, mechs):
    """Refuses a section whose ion style is not the one NEURON derives from its mechanisms (an
    ion_style() call): sinew derives it from the mechanisms too. A fresh section with the same
    density mechanisms shows the derived style; sections with point processes (which take part in
    the style too) are not compared."""
    holding = point_processes_in(h)
    ions = [m for m in mechs if m.endswith("_ion")]
    density = [m for m in mechs if not m.endswith("_ion") and m not in SKIPPED]
    for sec in list(h.allsec()):
        present = [ion for ion in ions if sec.has_membrane(ion)]
        if not present or sec in holding:
            continue
        fresh = h.Section(name="neuron_export_fresh")
        try:
            for m in density:
                if sec.has_membrane(m):
                    fresh.insert(m)
            for ion in present:
                style = int(h.ion_style(ion, sec=sec))
                derived = int(h.ion_style(ion, sec=fresh))
                if style != derived:
                    fail(
                        f"section {sec.name()}: the ion style of {ion} was set by hand "
                        f"(ion_style() gives {style}, its mechanisms {derived}); sinew takes the "
                        "ion style from the mechanisms, as NEURON does unless told otherwise"
                    )
        finally:
            h.delete_section(sec=fresh)


def ions_text(h, mechs, names):
    """[ions.X] tables for ion values that differ from NEURON's defaults where they matter.

    Per section, NEURON's ion style (h.ion_style) tells what a value does: concentrations are reset
    to the global <ion>i0_<ion>_ion / <ion>o0_<ion>_ion at finitialize when cinit is set, else each
    segment keeps its own; the reversal potential is each segment's own unless it is computed
    (Nernst at finitialize or every step) or written by a mechanism. sinew has one value per ion for
    the whole model, so values that differ between places are an error."""
    lines = []
    for mech in mechs:
        if not mech.endswith("_ion"):
            continue
        ion = mech[: -len("_ion")]
        found = {"ci0": {}, "co0": {}, "e": {}}
        for sec in h.allsec():
            if not sec.has_membrane(mech):
                continue
            style = int(h.ion_style(mech, sec=sec))
            c_style, cinit = style & 3, (style >> 2) & 1
            e_style, einit, eadvance = (style >> 3) & 3, (style >> 5) & 1, (style >> 6) & 1
            for seg in sec:
                if c_style:
                    if cinit:
                        ci = getattr(h, f"{ion}i0_{ion}_ion")
                        co = getattr(h, f"{ion}o0_{ion}_ion")
                    else:
                        ci, co = getattr(seg, f"{ion}i"), getattr(seg, f"{ion}o")
                    found["ci0"].setdefault(ci, sec.name())
                    found["co0"].setdefault(co, sec.name())
                if e_style in (1, 2) and not einit and not eadvance:
                    found["e"].setdefault(getattr(seg, f"e{ion}"), sec.name())
        defaults = dict(zip(("ci0", "co0", "e"), ION_DEFAULTS.get(ion, (1.0, 1.0, 0.0))))
        table = []
        for key in ("ci0", "co0", "e"):
            values = found[key]
            if len(values) > 1:
                shown = ", ".join(f"{v:g} in {where}" for v, where in list(values.items())[:4])
                fail(
                    f"ion {ion}: the {key if key != 'e' else 'reversal potential'} differs between "
                    f"places ({shown}); sinew takes one value per ion ([ions.{ion}] {key})"
                )
            if values:
                (value,) = values
                if value != defaults[key]:
                    table.append(f"{key} = {number(value, f'ion {ion}: {key}')}")
        if table:
            lines += ["", f"[ions.{ion}]"] + table
    return lines


# NEURON built-ins that sinew's mechanisms/ folder does not have.
NOT_IN_SINEW = {
    "OClamp": "OClamp (NEURON's built-in) is not among sinew's mechanisms",
    "PointProcessMark": "PointProcessMark (a NEURON GUI helper) is not among sinew's mechanisms",
    "PatternStim": "PatternStim is not among sinew's mechanisms (use NetStims or [[play]])",
}
IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def object_name(hname, used):
    """A sinew name for a hoc object (`IClamp[0]` -> `IClamp_0`), unique among `used`."""
    stem = re.sub(r"[^A-Za-z0-9_]+", "_", hname).strip("_") or "obj"
    if stem[0].isdigit():
        stem = "p_" + stem
    name, k = stem, 2
    while name in used:
        name = f"{stem}_{k}"
        k += 1
    used.add(name)
    return name


def random_ids(obj):
    """The RANDOM variables of a point process or artificial cell: (name, [id1, id2, id3])."""
    out = []
    for attr in dir(obj):
        if attr.startswith("_"):
            continue
        try:
            value = getattr(obj, attr)
        except Exception:  # an attribute NEURON cannot give outside a run: not a RANDOM variable
            continue
        if type(value).__name__ == "NMODLRandom":
            try:
                ids = [int(i) for i in value.get_ids()]
            except Exception:
                continue
            out.append((attr, ids))
    return out


def mod_features(mod_dir):
    """What the .mod files of `mod_dir` declare that the export cannot carry: {mechanism: [what]}
    for POINTER (bindings are not exported), FUNCTION_TABLE (values are not exported) and, for a
    density mechanism, RANDOM (its streams take sinew's default ids)."""
    out = {}
    if not mod_dir or not os.path.isdir(mod_dir):
        return out
    for f in sorted(os.listdir(mod_dir)):
        if not f.endswith(".mod"):
            continue
        try:
            with open(os.path.join(mod_dir, f), encoding="utf-8", errors="replace") as fh:
                text = re.sub(r"(?m):.*$", "", fh.read())  # comments
        except OSError:
            continue
        text = re.sub(r"(?s)\bCOMMENT\b.*?\bENDCOMMENT\b", "", text)
        m = re.search(r"\b(SUFFIX|POINT_PROCESS|ARTIFICIAL_CELL)\s+([A-Za-z_][A-Za-z0-9_]*)", text)
        if not m:
            continue
        kind, name = m.group(1), m.group(2)
        what = []
        if re.search(r"\b(BBCORE)?POINTER\b", text):
            what.append("POINTER bindings (add [[pointer]] tables)")
        if re.search(r"\bFUNCTION_TABLE\b", text):
            what.append("FUNCTION_TABLE values (add [function_tables] tables)")
        if kind == "SUFFIX" and re.search(r"\bRANDOM\b", text):
            what.append("the ids of its RANDOM streams (sinew numbers them by its own default order)")
        if what:
            out[name] = what
    return out


class Network:
    """The model's point processes, artificial cells and NetCons as sinew entries, and what cannot
    be exported (`left`, one text each)."""

    def __init__(self, h, names, defaults):
        self.h = h
        self.lines = []
        self.left = []
        self.notes = []
        self.used_mechs = set()
        used = set(names.values())
        self.names = used
        by_hname = {}
        points, cells = [], []
        for mech, artificial in point_mechanisms(h):
            objects = list(h.List(mech))
            if not objects:
                continue
            if mech in NOT_IN_SINEW:
                self.left.append(f"{len(objects)} {mech} ({NOT_IN_SINEW[mech]})")
                continue
            for obj in objects:
                where = obj.hname()
                if artificial:
                    entry = ["", "[[artificial]]"]
                else:
                    seg = obj.get_segment() if obj.has_loc() else None
                    if seg is None:
                        self.left.append(f"{where} (not placed in a section)")
                        continue
                    entry = ["", "[[point]]"]
                name = object_name(where, used)
                by_hname[where] = name
                self.used_mechs.add(mech)
                entry += [f'name = "{name}"', f'mechanism = "{mech}"']
                if not artificial:
                    x = number(seg.x, f"{where}: x")
                    entry.append(f'at = "{names[seg.sec]}({x})"')
                params = []
                for pname, size, dflt in defaults.point(mech):
                    pwhere = f"{where}: {pname}"
                    try:
                        raw = getattr(obj, pname)
                        value = [raw[j] for j in range(size)] if size > 1 else [float(raw)]
                    except Exception as e:
                        fail(f"{pwhere}: cannot read it ({e})")
                    if value == dflt:
                        continue
                    if size > 1:
                        text = "[" + ", ".join(number(v, pwhere) for v in value) + "]"
                    else:
                        text = number(value[0], pwhere)
                    params.append(f"{pname} = {text}")
                if params:
                    entry.append("params = { " + ", ".join(params) + " }")
                ids = random_ids(obj)
                if ids:
                    entry.append(
                        "random = { "
                        + ", ".join(f"{n} = [{', '.join(str(i) for i in v)}]" for n, v in ids)
                        + " }"
                    )
                    if mech == "NetStim" and getattr(obj, "noise", 0) > 0:
                        self.notes.append(
                            f"{name} ({where}) has noise > 0: its stream's ids as NEURON has them "
                            f"({', '.join(str(i) for i in ids[0][1])}: the defaults, or those of "
                            f"noiseFromRandom123) are written as `random`, so sinew draws NEURON's "
                            f"numbers"
                        )
                (cells if artificial else points).append(entry)
        for entry in points + cells:
            self.lines += entry
        n_netcons = 0

        spikes = 0
        for i, nc in enumerate(h.List("NetCon")):
            where = nc.hname()
            pre, preseg, syn = nc.pre(), nc.preseg(), nc.syn()
            if syn is not None and not nc.active():
                self.notes.append(f"{where} is inactive (active(0)): left out, as it delivers nothing")
                continue
            entry = ["", "[[netcon]]"]
            if pre is not None:
                if pre.hname() not in by_hname:
                    self.left.append(f"{where} (its source {pre.hname()} is not exported)")
                    continue
                source = f'"{by_hname[pre.hname()]}"'
                voltage = False
            elif preseg is not None:
                x = number(preseg.x, f"{where}: source x")
                source = f'"{names[preseg.sec]}({x})"'
                voltage = True
            else:
                self.left.append(
                    f"{where} (no source, or a source variable other than a voltage; events sent "
                    f"by NetCon.event are not exported)"
                )
                continue
            entry.append(f"source = {source}")
            if syn is not None:
                if syn.hname() not in by_hname:
                    self.left.append(f"{where} (its target {syn.hname()} is not exported)")
                    continue
                entry.append(f'target = "{by_hname[syn.hname()]}"')
            if voltage:
                entry.append(f"threshold = {number(nc.threshold, where + ': threshold')}")
            entry.append(f"delay = {number(nc.delay, where + ': delay')}")
            weights = [number(nc.weight[j], f"{where}: weight[{j}]") for j in range(int(nc.wcnt()))]
            entry.append(f"weight = [{', '.join(weights) or '0'}]")
            if syn is None:
                entry += ["", "[[spikes]]", f'name = "spikes_{spikes}"', f"source = {source}"]
                spikes += 1
            n_netcons += 1
            self.lines += entry
        self.counts = ", ".join(
            f"{n} {what}{'' if n == 1 else plural}"
            for n, what, plural in (
                (len(points), "point process", "es"),
                (len(cells), "artificial cell", "s"),
                (n_netcons, "NetCon", "s"),
            )
        )


def globals_text(h, defaults, used):
    """[globals] for the GLOBAL PARAMETERs of the mechanisms the model uses that differ from their
    values before the model was built."""
    table = []
    for mech in sorted(used):
        for gname, size, before in defaults.globals.get(mech, []):
            now = global_value(h, gname, size)
            if now is None or now == before:
                continue
            if size > 1:
                text = "[" + ", ".join(number(v, f"global {gname}") for v in now) + "]"
            else:
                text = number(now[0], f"global {gname}")
            table.append(f"{gname} = {text}")
    return ["", "[globals]"] + table if table else []


def toml_string(s):
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def find_sinew(given):
    if given:
        if not os.path.isfile(given):
            fail(f"{given}: no such file (--sinew)")
        return given
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    built = os.path.join(here, "target", "release", "sinew")
    if os.path.isfile(built):
        return built
    found = shutil.which("sinew")
    if not found:
        fail("--check: sinew not found (build it with `cargo build --release` or give --sinew PATH)")
    return found


def check(h, args, names, text, network):
    """Runs the exported model in sinew and the model as NEURON built it, with one IClamp in the
    middle of the first root section added to both, and compares v in the middle of every section
    and the spike times of the NetCons without a target."""
    if network.left:
        fail(
            f"--check: the model has {', '.join(network.left)}, which the export leaves out, so "
            f"NEURON's run and sinew's would differ; check a model without them"
        )
    sections = list(h.allsec())
    root = next((sec for sec in sections if sec.parentseg() is None), None)
    extra = []
    if root is not None:
        stim = h.IClamp(root(0.5))
        stim.delay, stim.dur, stim.amp = 1.0, 1e9, args.check_amp
        extra = [
            "",
            "[[point]]",
            f'name = "{object_name("export_check", set(names.values()) | network.names)}"',
            'mechanism = "IClamp"',
            f'at = "{names[root]}(0.5)"',
            f"params = {{ del = 1, dur = 1e9, amp = {number(args.check_amp, '--check-amp')} }}",
        ]
    spike_vectors = []
    for nc in h.List("NetCon"):
        if nc.syn() is None and (nc.pre() is not None or nc.preseg() is not None):
            vec = h.Vector()
            nc.record(vec)
            spike_vectors.append(vec)
    t_vec = []  # the sample times, as the runs record them (a Vector cannot record t without a section)
    vectors = []
    for i, sec in enumerate(sections):
        extra += ["", "[[record]]", f'name = "v{i}"', f'var = "{names[sec]}(0.5).v"']
        vectors.append(h.Vector().record(sec(0.5)._ref_v))
    folder = os.path.dirname(args.out)
    work = tempfile.mkdtemp(prefix="neuron-export-check-")
    atexit.register(shutil.rmtree, work, True)
    fd, model = tempfile.mkstemp(prefix=".check-", suffix=".toml", dir=folder)
    atexit.register(lambda: os.path.exists(model) and os.unlink(model))
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text + "\n".join(extra) + "\n")
    result = subprocess.run(
        [find_sinew(args.sinew), "run", model, "--out", work, "-q"], capture_output=True, text=True
    )
    if result.returncode != 0:
        fail(f"--check: sinew refused or failed on the exported model:\n{result.stderr.strip()}")
    with open(os.path.join(work, "traces.csv"), encoding="utf-8") as f:
        rows = [line.split(",") for line in f.read().splitlines() if line.strip()]
    header, rows = rows[0], [[float(c) for c in r] for r in rows[1:]]

    h.CVode().active(0)
    h.finitialize(args.v_init)
    t_vec.append(h.t)
    while h.t < h.tstop - h.dt / 2:
        h.fadvance()
        t_vec.append(h.t)
    if len(rows) != len(t_vec):
        fail(f"--check: sinew gave {len(rows)} samples, NEURON {len(t_vec)}")
    sinew_spikes = {}
    spikes_csv = os.path.join(work, "spikes.csv")
    if os.path.isfile(spikes_csv):
        with open(spikes_csv, encoding="utf-8") as f:
            for line in f.read().splitlines()[1:]:
                if line.strip():
                    src, t = line.rsplit(",", 1)
                    sinew_spikes.setdefault(src, []).append(float(t))
    worst_spike, n_spikes = 0.0, 0
    for k, vec in enumerate(spike_vectors):
        ours = sorted(sinew_spikes.get(f"spikes_{k}", []))
        theirs = list(vec)
        n_spikes += len(theirs)
        if len(ours) != len(theirs):
            fail(
                f"--check: spikes_{k}: sinew has {len(ours)} spikes, NEURON {len(theirs)} "
                f"(sinew {ours[:5]}, NEURON {theirs[:5]})"
            )
        for a, b in zip(ours, theirs):
            worst_spike = max(worst_spike, abs(a - b))
    worst = (0.0, 0.0, "")
    # columns looked up once and NEURON's vectors read as Python lists: thousands of sections
    # compare in seconds
    for j, vec in enumerate(vectors):
        column = header.index(f"v{j}")
        theirs = vec.to_python()
        for k, row in enumerate(rows):
            d = abs(row[column] - theirs[k])
            if d > worst[0] or (d != d):
                worst = (d, t_vec[k], sections[j].name())
    clamp = f", IClamp {args.check_amp:g} nA at {root.name()}(0.5) from t = 1 ms" if root else ""
    print(
        f"check: {len(sections)} sections{clamp}, {len(rows)} samples: max |dv| = {worst[0]:.3g} mV"
        + (f" (at t = {worst[1]:g} ms in {worst[2]}(0.5))" if worst[0] else "")
        + (
            f"; {n_spikes} spike times of {len(spike_vectors)} NetCons without a target: "
            f"max |dt| = {worst_spike:.3g} ms"
            if spike_vectors
            else ""
        )
    )
    if not worst[0] <= args.check_tolerance:
        fail(f"--check: sinew and NEURON differ by {worst[0]:.3g} mV (> {args.check_tolerance:g})")
    if not worst_spike <= args.check_spike_tolerance:
        fail(
            f"--check: spike times differ by {worst_spike:.3g} ms "
            f"(> {args.check_spike_tolerance:g})"
        )


def write_atomically(path, text):
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        fail(f"{path}: the folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=".model-", suffix=".toml.tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        fail(f"{path}: cannot write it ({e})")


def main(argv):
    p = argparse.ArgumentParser(
        description="Export a NEURON model (hoc, Python or SWC morphology) as a sinew model.toml."
    )
    p.add_argument("--hoc", help="a hoc file that builds the model (h.load_file)")
    p.add_argument(
        "--python",
        help="a Python file that builds the model (run with `h` defined); with --swc or --hoc it "
        "runs after them and after --insert, to set nseg, parameters, …",
    )
    p.add_argument("--swc", help="an SWC morphology, read by NEURON's Import3d")
    p.add_argument("--mod-dir", help="a folder of .mod files (compiled with nrnivmodl if needed)")
    p.add_argument(
        "--insert",
        action="append",
        default=[],
        metavar="PATTERNS:MECHS",
        help='insert mechanisms into the sections whose NEURON names match (shell patterns, '
        'comma-separated): --insert "soma*:hh" --insert "dend*,axon*:pas"',
    )
    p.add_argument(
        "--v-init",
        type=float,
        help="v_init in mV (default: NEURON's v_init after the model is built, -65 unless it sets it)",
    )
    p.add_argument("--out", required=True, help="the model.toml to write")
    p.add_argument(
        "--check",
        action="store_true",
        help="after writing, run the exported model in sinew and the model in NEURON with an IClamp "
        "in the middle of the first root section, and compare v in the middle of every section",
    )
    p.add_argument("--check-amp", type=float, default=0.5, help="--check's IClamp (nA, default 0.5)")
    p.add_argument(
        "--check-tolerance", type=float, default=1e-6, help="--check's largest |dv| (mV, default 1e-6)"
    )
    p.add_argument(
        "--check-spike-tolerance",
        type=float,
        default=1e-6,
        help="--check's largest difference of a spike time (ms, default 1e-6)",
    )
    p.add_argument("--sinew", help="the sinew binary for --check (default: target/release/sinew)")
    args = p.parse_args(argv)

    if not (args.hoc or args.python or args.swc):
        fail("give the model with --hoc FILE, --python FILE or --swc FILE")
    if args.hoc and args.swc:
        fail("give either --hoc or --swc, not both")
    for flag in ("hoc", "python", "swc", "mod_dir"):
        value = getattr(args, flag)
        if value is not None:
            if not os.path.exists(value):
                fail(f"{value}: no such file (--{flag.replace('_', '-')})")
            setattr(args, flag, os.path.abspath(value))
    args.out = os.path.abspath(args.out)
    if not os.path.isdir(os.path.dirname(args.out)):
        fail(f"{args.out}: the folder {os.path.dirname(args.out)} does not exist (--out)")

    h = load_neuron()
    if args.mod_dir:
        load_mechanisms(h, args.mod_dir)
    defaults = Defaults(h)
    first = args.hoc or args.swc or args.python
    cwd = os.getcwd()
    os.chdir(os.path.dirname(first))  # the model's own relative paths are relative to its folder
    try:
        if args.hoc:
            run_hoc(h, args.hoc)
        elif args.swc:
            import_swc(h, args.swc)
        else:
            run_python(h, args.python)
        insert(h, args.insert, density_mechanisms(h))
        if args.python and (args.hoc or args.swc):
            run_python(h, args.python)
    finally:
        os.chdir(cwd)
    given = [f for f in (args.hoc, args.swc, args.python) if f]
    if args.v_init is None:
        args.v_init = float(h.v_init)
    text, mapped, network = export(
        h, args, defaults, " and ".join(os.path.basename(f) for f in given)
    )
    write_atomically(args.out, text)
    for old, new in mapped:
        print(f"section {old} -> {new}")
    if network.left:
        print(f"note: not exported: {', '.join(network.left)}", file=sys.stderr)
    for note in network.notes:
        print(f"note: {note}", file=sys.stderr)
    if h.CVode().active():
        print("note: the model uses CVode; sinew integrates with a fixed step (dt)", file=sys.stderr)
    count = sum(1 for _ in h.allsec())
    print(
        f"wrote {args.out}: {count} sections, {network.counts}",
        flush=True,
    )
    if args.check:
        check(h, args, names_of(h), text, network)


if __name__ == "__main__":
    os.environ.setdefault("NEURON_MODULE_OPTIONS", "-nogui")
    try:
        main(sys.argv[1:])
    except ExportError as e:
        print(f"neuron-export: error: {e}", file=sys.stderr)
        sys.exit(1)
    except RuntimeError as e:  # a hoc error in NEURON (its own message is printed above)
        print(f"neuron-export: error: NEURON refused a step of the export: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("neuron-export: interrupted", file=sys.stderr)
        sys.exit(130)
    except Exception as e:  # a bug of this script: one line, not a traceback
        print(
            f"neuron-export: internal error: {type(e).__name__}: {e} (please report it with the model)",
            file=sys.stderr,
        )
        sys.exit(2)

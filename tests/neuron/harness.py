"""The NEURON differential harness: run one sinew model in NEURON 9.0.2 and in sinew, compare.

    .venv/bin/python tests/neuron/harness.py MODEL [options]

MODEL is a model folder (holding model.toml) or a model file, in the format of docs/model-format.md.
The harness builds the same model in NEURON (sections, density mechanisms with their overrides,
point processes, artificial cells, NetCons, POINTER bindings, globals, ions, recordings), runs it with
NEURON's fixed step (cvode off, h.finitialize(v_init), h.continuerun(tstop)), runs
`sinew run MODEL --out DIR --quiet`, and prints the largest |difference| per recording and per spike
train. The exit status is 0 when everything is within tolerance, 1 when something is not, 2 when the
model or one of the runs failed.

The model's mechanisms are found as sinew finds them: in the folders of [simulation] mechanisms, then
sinew's mechanisms/. A mechanism whose name NEURON already has built in (hh, pas, IClamp, ExpSyn, ...)
is NEURON's own in the NEURON run - that is the point of the comparison - and every other one is
compiled from its .mod file with nrnivmodl into target/neuron-harness/<content hash>/ (reused while the
files are unchanged).

Options:
  --sinew PATH        the sinew binary (default target/release/sinew)
  --tolerance X       largest allowed |difference| of a membrane potential, mV (default 1e-6)
  --rel-tolerance X   other variables: largest allowed |difference| / max(|NEURON's trace|, 1e-300)
                      (default 1e-6)
  --spike-tolerance X largest allowed |difference| of a spike time, ms (default 1e-6)
  --neuron-only       only run NEURON and print its traces as CSV (t, then one column per [[record]])
  --out DIR           with --neuron-only: write DIR/traces.csv and DIR/spikes.csv like sinew does
  --time              also time the simulation on both sides (NEURON: ParallelContext.psolve)
"""

import argparse
import csv
import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("NEURON_MODULE_OPTIONS", "-nogui")

REPO = Path(__file__).resolve().parents[2]
SINEW_MECHANISMS = REPO / "mechanisms"
BUILD_CACHE = REPO / "target" / "neuron-harness"

SEGMENT_REF = re.compile(r"^(?P<sec>[A-Za-z_]\w*(?:\[\d+\])?)\((?P<x>[^)]*)\)(?:\.(?P<a>\w+))?(?:\.(?P<b>\w+))?$")
NAMED_REF = re.compile(r"^(?P<obj>[A-Za-z_]\w*)\.(?P<var>\w+)$")
MOD_NAME = re.compile(r"\b(SUFFIX|POINT_PROCESS|ARTIFICIAL_CELL)\s+(\w+)")
MOD_INCLUDE = re.compile(r'^\s*INCLUDE\s+"([^"]+)"', re.MULTILINE)


class ModelError(Exception):
    """A mistake in the model file or something NEURON refused; the message names file and key."""


# ---------------------------------------------------------------------------------------------
# The model file


def load_model(path):
    """Read the model file; returns (file path, parsed dict)."""
    path = Path(path)
    file = path / "model.toml" if path.is_dir() else path
    if not file.exists():
        raise ModelError(f"{file}: no such model file (give a model folder holding model.toml, or a .toml file)")
    try:
        with open(file, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as err:
        raise ModelError(f"{file}: not valid TOML: {err}") from err
    return file, data


def table(data, key, file):
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ModelError(f"{file}: [{key}] must be a table")
    return value


def spike_times_from_trace(t, v, threshold):
    """The spikes NEURON's PreSyn would report for this voltage, sampled after finitialize and after
    every step: at the start of each step (time t[k]) a v[k] above the threshold after one at or
    below it is a spike, dated t[k] + 1e-10 ms (NEURON's teps); the state after finitialize is the
    first "previous" value, and the last sample is never checked (no step follows it)."""
    times = []
    above = v[0] > threshold
    for k in range(len(v) - 1):
        now = v[k] > threshold
        if now and not above:
            times.append(t[k] + 1e-10)
        above = now
    return times


def array_of_tables(data, key, file):
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ModelError(f"{file}: [[{key}]] must be an array of tables")
    return value


def number(entry, key, where, default=None):
    value = entry.get(key, default)
    if value is None:
        raise ModelError(f"{where}: key '{key}' is required (a number)")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f"{where}: key '{key}' must be a number, not {value!r}")
    return float(value)


def is_array(obj, name):
    """Whether `name` of a mechanism instance is an array (PARAMETER { w[3] })."""
    try:
        value = getattr(obj, name)
    except (AttributeError, LookupError, TypeError):
        return False
    return not isinstance(value, (int, float))


def per_segment(entry, key, where, default, nseg):
    """The value under `key` for each of nseg segments: one number for all, or a list of nseg."""
    value = entry.get(key, default)
    if isinstance(value, list):
        if len(value) != nseg:
            raise ModelError(f"{where}: key '{key}' has {len(value)} values for {nseg} segments")
        return [number({key: v}, key, where) for v in value]
    return [number(entry, key, where, default)] * nseg


def optional_number(entry, key, where):
    """The number under `key`, or None when the entry has none."""
    return None if entry.get(key) is None else number(entry, key, where)


def text(entry, key, where, default=None):
    value = entry.get(key, default)
    if value is None:
        raise ModelError(f"{where}: key '{key}' is required (a string)")
    if not isinstance(value, str):
        raise ModelError(f"{where}: key '{key}' must be a string, not {value!r}")
    return value


class Settings:
    """[simulation] with NEURON's defaults."""

    def __init__(self, file, data):
        sim = table(data, "simulation", file)
        where = f"{file}: [simulation]"
        self.tstop = number(sim, "tstop", where)
        self.dt = number(sim, "dt", where, 0.025)
        self.celsius = number(sim, "celsius", where, 6.3)
        self.v_init = number(sim, "v_init", where, -65.0)
        self.secondorder = int(number(sim, "secondorder", where, 0))
        if self.secondorder not in (0, 1, 2):
            raise ModelError(f"{where}: key 'secondorder' must be 0 or 2, not {self.secondorder}")
        self.record_interval = number(sim, "record_interval", where, self.dt)
        steps = self.record_interval / self.dt
        if self.record_interval <= 0 or abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise ModelError(f"{where}: key 'record_interval' must be a positive multiple of dt ({self.dt})")
        self.record_every = max(1, round(steps))
        folders = sim.get("mechanisms", [])
        if not isinstance(folders, list) or not all(isinstance(f, str) for f in folders):
            raise ModelError(f"{where}: key 'mechanisms' must be a list of folder names")
        self.mechanism_folders = [(file.parent / f).resolve() for f in folders] + [SINEW_MECHANISMS]
        self.random123_globalindex = int(number(sim, "random123_globalindex", where, 0))


# ---------------------------------------------------------------------------------------------
# Mechanisms: which .mod file defines which name; compiling the ones NEURON lacks


def strip_mod_comments(source):
    source = re.sub(r"^\s*COMMENT\b.*?^\s*ENDCOMMENT\b", "", source, flags=re.MULTILINE | re.DOTALL)
    source = re.sub(r"^\s*VERBATIM\b.*?^\s*ENDVERBATIM\b", "", source, flags=re.MULTILINE | re.DOTALL)
    return re.sub(r":.*", "", source)


def mod_defined_name(mod):
    """The name a .mod file defines: its SUFFIX / POINT_PROCESS / ARTIFICIAL_CELL, else the file name."""
    found = MOD_NAME.search(strip_mod_comments(mod.read_text(errors="replace")))
    if found is None or found.group(2) == "nothing":
        return mod.stem
    return found.group(2)


def mechanism_files(folders):
    """{mechanism name: .mod path}; an earlier folder wins, as in sinew."""
    files = {}
    for folder in folders:
        if not folder.is_dir():
            continue
        for mod in sorted(folder.glob("*.mod")):
            files.setdefault(mod_defined_name(mod), mod)
    return files


def neuron_builtin_mechanisms(h):
    """Names of the density mechanisms and point processes NEURON has before any library is loaded."""
    names = set()
    holder = h.ref("")
    for kind in (0, 1):
        types = h.MechanismType(kind)
        for i in range(int(types.count())):
            types.select(i)
            types.selected(holder)
            names.add(holder[0])
    return names


def included_files(mod):
    """Files a .mod INCLUDEs, found next to it."""
    result = []
    for name in MOD_INCLUDE.findall(mod.read_text(errors="replace")):
        candidate = mod.parent / name
        if candidate.exists():
            result.append(candidate)
    return result


def compiled_library(mods):
    """Compile `mods` with nrnivmodl into a cache folder keyed by their contents; the library path."""
    files = sorted({m.resolve() for m in mods} | {i.resolve() for m in mods for i in included_files(m)})
    digest = hashlib.sha256()
    for f in files:
        digest.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    folder = BUILD_CACHE / digest.hexdigest()[:20]
    library = folder / "x86_64" / "libnrnmech.so"
    if library.exists():
        return library
    BUILD_CACHE.mkdir(parents=True, exist_ok=True)
    # build beside the cache and move into place, so two harnesses never see a half-built folder
    staging = Path(tempfile.mkdtemp(prefix="build-", dir=BUILD_CACHE))
    names = [f.name for f in files]
    if len(set(names)) != len(names):
        raise ModelError(f"two mechanism files share a file name: {[str(f) for f in files]}")
    for f in files:
        shutil.copy(f, staging / f.name)
    nrnivmodl = Path(sys.executable).parent / "nrnivmodl"
    result = subprocess.run(
        [str(nrnivmodl) if nrnivmodl.exists() else "nrnivmodl"], cwd=staging, capture_output=True, text=True
    )
    if result.returncode != 0 or not (staging / "x86_64" / "libnrnmech.so").exists():
        shutil.rmtree(staging, ignore_errors=True)
        raise ModelError(
            f"nrnivmodl failed for {', '.join(names)} (in {staging}):\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
        )
    try:
        staging.rename(folder)
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)  # another harness finished first
    return library


# ---------------------------------------------------------------------------------------------
# Building the model in NEURON


class NeuronModel:
    """The model built in NEURON, with its recordings."""

    def __init__(self, h, file, data):
        self.h = h
        self.file = file
        self.data = data
        self.settings = Settings(file, data)
        self.sections = {}
        self.cells = {}  # point processes and artificial cells by name
        self.artificial = set()
        self.netcons = []
        self.records = []  # (name, Vector)
        self.spike_trains = []  # (name, Vector)
        self.keep = []  # NEURON objects that must stay alive
        self.load_mechanisms()
        # the key of every RANDOM stream (h.Random() makes no Random123 stream, so the streams'
        # default ids still count from 1)
        h.Random().Random123_globalindex(self.settings.random123_globalindex)
        self.build_sections()
        self.set_globals_and_ions()
        self.fill_function_tables()
        self.build_points()
        self.build_netcons()
        self.bind_pointers()
        self.build_recordings()
        self.build_plays()

    # -- mechanisms

    def used_mechanisms(self):
        used = {}
        for i, sec in enumerate(array_of_tables(self.data, "section", self.file)):
            for mech in table(sec, "insert", self.file):
                used.setdefault(mech, f"[[section]] #{i + 1} insert")
        for key in ("point", "artificial"):
            for i, entry in enumerate(array_of_tables(self.data, key, self.file)):
                mech = text(entry, "mechanism", f"{self.file}: [[{key}]] #{i + 1}")
                used.setdefault(mech, f"[[{key}]] #{i + 1}")
        return used

    def load_mechanisms(self):
        h = self.h
        builtin = neuron_builtin_mechanisms(h)
        files = mechanism_files(self.settings.mechanism_folders)
        to_compile = []
        for mech, where in self.used_mechanisms().items():
            if mech in builtin:
                continue
            if mech not in files:
                known = ", ".join(sorted(set(files) | builtin))
                raise ModelError(f"{self.file}: {where}: unknown mechanism '{mech}' (known: {known})")
            to_compile.append(files[mech])
        self.compiled = sorted(str(m) for m in to_compile)
        if to_compile:
            library = compiled_library(to_compile)
            if not h.nrn_load_dll(str(library)):
                raise ModelError(f"NEURON could not load {library}")

    # -- sections

    def build_sections(self):
        h = self.h
        entries = array_of_tables(self.data, "section", self.file)
        for i, entry in enumerate(entries):
            where = f"{self.file}: [[section]] #{i + 1}"
            name = text(entry, "name", where)
            if name in self.sections:
                raise ModelError(f"{where}: section '{name}' is defined twice")
            sec = h.Section(name=name)
            points = entry.get("pt3d")
            if points is None:
                sec.L = number(entry, "L", where, 100.0)
            else:
                # 3-D points [x, y, z, diam]: L and the diameters come from them
                for point in points:
                    sec.pt3dadd(*(float(v) for v in point))
            nseg = number(entry, "nseg", where, 1)
            if nseg < 1 or nseg != int(nseg):
                raise ModelError(f"{where}: key 'nseg' must be a positive integer, not {nseg}")
            sec.nseg = int(nseg)
            sec.Ra = number(entry, "Ra", where, 35.4)
            # diam and cm: one number for the section, or one per segment (seg.diam = ...)
            for key, default in (("cm", 1.0),) if points is not None else (("diam", 500.0), ("cm", 1.0)):
                for seg, value in zip(sec, per_segment(entry, key, where, default, sec.nseg)):
                    setattr(seg, key, value)
            self.sections[name] = sec
        for i, entry in enumerate(entries):
            where = f"{self.file}: [[section]] #{i + 1}"
            parent = entry.get("parent")
            if parent is None:
                continue
            if not isinstance(parent, str):
                raise ModelError(f"{where}: key 'parent' must be a string like \"dend(1)\"")
            psec, x = self.section_and_x(parent if "(" in parent else f"{parent}(1)", f"{where}: key 'parent'")
            self.sections[entry["name"]].connect(psec(x), 0)
        for i, entry in enumerate(entries):
            where = f"{self.file}: [[section]] #{i + 1}"
            sec = self.sections[entry["name"]]
            for mech, params in table(entry, "insert", self.file).items():
                if not isinstance(params, dict):
                    raise ModelError(f"{where}: [section.insert.{mech}] must be a table of parameters")
                try:
                    sec.insert(mech)
                except ValueError as err:
                    raise ModelError(f"{where}: NEURON cannot insert '{mech}': {err}") from err
                for param, value in params.items():
                    place = f"{where}: [section.insert.{mech}]"
                    # a list is one value per segment, or an array parameter's elements
                    if not is_array(getattr(sec(0.5), mech), param):
                        value = per_segment(params, param, place, None, sec.nseg)
                    else:
                        value = [value] * sec.nseg
                    for seg, v in zip(sec, value):
                        self.set_value(getattr(seg, mech), param, v, place)

    def section_and_x(self, ref, where):
        found = SEGMENT_REF.match(ref.strip())
        if not found or found.group("a") is not None:
            raise ModelError(f"{where}: expected a location like \"soma(0.5)\", not {ref!r}")
        name = found.group("sec")
        if name not in self.sections:
            raise ModelError(f"{where}: unknown section '{name}' (sections: {', '.join(self.sections)})")
        try:
            x = float(found.group("x"))
        except ValueError:
            raise ModelError(f"{where}: {ref!r}: the position must be a number in [0, 1]") from None
        if not 0.0 <= x <= 1.0:
            raise ModelError(f"{where}: {ref!r}: the position must be in [0, 1]")
        return self.sections[name], x

    @staticmethod
    def set_value(obj, name, value, where):
        if isinstance(value, list):
            try:
                target = getattr(obj, name)
                for i, v in enumerate(value):
                    target[i] = float(v)
            except (AttributeError, IndexError, TypeError) as err:
                raise ModelError(f"{where}: cannot set array '{name}': {err}") from err
            return
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelError(f"{where}: '{name}' must be a number, not {value!r}")
        try:
            setattr(obj, name, float(value))
        except (AttributeError, LookupError, TypeError, ValueError) as err:
            raise ModelError(f"{where}: no parameter '{name}' ({err})") from err

    # -- globals and ions

    def set_globals_and_ions(self):
        h = self.h
        for name, value in table(self.data, "globals", self.file).items():
            where = f"{self.file}: [globals] {name}"
            try:
                getattr(h, name)
            except (AttributeError, LookupError):
                raise ModelError(f"{where}: NEURON has no global '{name}' (expected `<name>_<suffix>`)") from None
            self.set_value(h, name, value, f"{self.file}: [globals]")
        for ion, spec in table(self.data, "ions", self.file).items():
            where = f"{self.file}: [ions.{ion}]"
            if not isinstance(spec, dict):
                raise ModelError(f"{where}: must be a table")
            unknown = set(spec) - {"valence", "ci0", "co0", "e"}
            if unknown:
                raise ModelError(f"{where}: unknown key(s) {sorted(unknown)} (expected valence, ci0, co0, e)")
            if "valence" in spec:
                valence = number(spec, "valence", where)
                known = h.ion_charge(f"{ion}_ion") if self.ion_exists(ion) else None
                if known is None:
                    h.ion_register(ion, valence)
                elif known != valence:
                    raise ModelError(f"{where}: valence {valence} but the mechanisms declare {known}")
            if "ci0" in spec:
                setattr(h, f"{ion}i0_{ion}_ion", number(spec, "ci0", where))
            if "co0" in spec:
                setattr(h, f"{ion}o0_{ion}_ion", number(spec, "co0", where))
            if "e" in spec:
                e = number(spec, "e", where)
                for sec in self.sections.values():
                    if h.ismembrane(f"{ion}_ion", sec=sec):
                        for seg in sec:
                            setattr(seg, f"e{ion}", e)

    def fill_function_tables(self):
        """[function_tables.<mechanism>.<f>]: `value`, `x`/`y` or `csv` (one-argument tables), the way
        a NEURON user calls table_<f>_<suffix>(value) or table_<f>_<suffix>(yvec, xvec)."""
        h = self.h
        for mech, tables in table(self.data, "function_tables", self.file).items():
            for name, spec in tables.items():
                where = f"{self.file}: [function_tables.{mech}.{name}]"
                try:
                    fill = getattr(h, f"table_{name}_{mech}")
                except AttributeError:
                    raise ModelError(f"{where}: NEURON has no table_{name}_{mech}") from None
                if "value" in spec:
                    fill(number(spec, "value", where))
                    continue
                if "csv" in spec:
                    rows = []
                    for line in (self.file.parent / text(spec, "csv", where)).read_text().splitlines():
                        cells = [c.strip() for c in line.split("#")[0].split(",") if c.strip()]
                        try:
                            rows.append([float(c) for c in cells])
                        except ValueError:
                            continue  # the header
                    xs, ys = [r[0] for r in rows], [r[1] for r in rows]
                elif "x" in spec and "y" in spec:
                    xs, ys = spec["x"], spec["y"]
                else:
                    raise ModelError(f"{where}: the harness fills one-argument tables (value, x/y or csv)")
                yvec, xvec = h.Vector(ys), h.Vector(xs)
                self.keep.extend([yvec, xvec])
                fill(yvec, xvec)

    def ion_exists(self, ion):
        try:
            self.h.ion_charge(f"{ion}_ion")
            return True
        except RuntimeError:
            return False

    # -- point processes and artificial cells

    def build_points(self):
        h = self.h
        for key in ("point", "artificial"):
            for i, entry in enumerate(array_of_tables(self.data, key, self.file)):
                where = f"{self.file}: [[{key}]] #{i + 1}"
                name = text(entry, "name", where)
                mech = text(entry, "mechanism", where)
                if name in self.cells or name in self.sections:
                    raise ModelError(f"{where}: the name '{name}' is already used")
                try:
                    cls = getattr(h, mech)
                except AttributeError:
                    raise ModelError(f"{where}: NEURON has no point process '{mech}'") from None
                if key == "point":
                    sec, x = self.section_and_x(text(entry, "at", where), f"{where}: key 'at'")
                    obj = cls(sec(x))
                else:
                    obj = cls()
                    self.artificial.add(name)
                params = entry.get("params", {})
                if not isinstance(params, dict):
                    raise ModelError(f"{where}: key 'params' must be a table")
                for param, value in params.items():
                    self.set_value(obj, param, value, f"{where} params")
                random = entry.get("random", {})
                if not isinstance(random, dict):
                    raise ModelError(f"{where}: key 'random' must be a table like {{ ranvar = [1, 2, 3] }}")
                for var, ids in random.items():
                    if not (isinstance(ids, list) and len(ids) == 3 and all(isinstance(i, int) for i in ids)):
                        raise ModelError(f"{where}: random.{var} must be three integers [id1, id2, id3]")
                    # as NetStim's noiseFromRandom123(id1, id2, id3): the ids, then sequence 0
                    getattr(obj, var).set_ids(*ids)
                    getattr(obj, var).set_seq(0)
                self.cells[name] = obj

    # -- NetCons

    def voltage_source(self, ref, where):
        """(pointer to v, section) for a source like "soma(0.5)" or "soma(0.5).v"."""
        found = SEGMENT_REF.match(ref.strip())
        if not found or found.group("b") is not None or found.group("a") not in (None, "v"):
            raise ModelError(f"{where}: expected a cell name or a location like \"soma(0.5)\", not {ref!r}")
        sec, x = self.section_and_x(f"{found.group('sec')}({found.group('x')})", where)
        return sec(x)._ref_v, sec

    def source_node(self, source):
        """(section, node index) of a voltage source, or None for a cell or a bad reference."""
        if source in self.cells:
            return None
        found = SEGMENT_REF.match(source.strip())
        if not found or found.group("sec") not in self.sections:
            return None
        try:
            x = float(found.group("x"))
        except ValueError:
            return None
        if not 0.0 <= x <= 1.0:
            return None
        # the node NEURON takes for x: the section's ends for 0 and 1, else the segment holding x
        nseg = self.sections[found.group("sec")].nseg
        node = "0" if x == 0.0 else "1" if x == 1.0 else min(int(x * nseg), nseg - 1)
        return (found.group("sec"), node)

    def make_netcon(self, source, target, threshold, where):
        h = self.h
        try:
            if source in self.cells:
                return h.NetCon(self.cells[source], target)
            ref, sec = self.voltage_source(source, where)
            nc = h.NetCon(ref, target, sec=sec)
        except RuntimeError as err:
            raise ModelError(f"{where}: NEURON refused the NetCon: {err}") from None
        # NEURON keeps one threshold per source (its PreSyn, 10 mV when new): a NetCon without
        # one leaves it as an earlier NetCon of the source set it
        if threshold is not None:
            nc.threshold = threshold
        return nc

    def build_netcons(self):
        for i, entry in enumerate(array_of_tables(self.data, "netcon", self.file)):
            where = f"{self.file}: [[netcon]] #{i + 1}"
            source = text(entry, "source", where)
            target_name = entry.get("target")
            target = None
            if target_name is not None:
                if target_name not in self.cells:
                    raise ModelError(f"{where}: key 'target': no point process or cell '{target_name}'")
                target = self.cells[target_name]
            nc = self.make_netcon(source, target, optional_number(entry, "threshold", where), where)
            nc.delay = number(entry, "delay", where, 1.0)
            weights = entry.get("weight", [0.0])
            if not isinstance(weights, list):
                weights = [weights]
            if len(weights) > int(nc.wcnt()):
                raise ModelError(f"{where}: {len(weights)} weights but the target takes {int(nc.wcnt())}")
            for k, w in enumerate(weights):
                nc.weight[k] = float(w)
            self.netcons.append(nc)

    # -- POINTER bindings

    def variable_ref(self, ref, where):
        """A NEURON pointer for a variable reference (docs/model-format.md, "Names of places")."""
        h = self.h
        ref = ref.strip()
        if ref == "t":
            return h._ref_t
        found = SEGMENT_REF.match(ref)
        if found:
            sec, x = self.section_and_x(f"{found.group('sec')}({found.group('x')})", where)
            seg = sec(x)
            a, b = found.group("a"), found.group("b")
            if a is None:
                raise ModelError(f"{where}: {ref!r} names a place, not a variable (e.g. \"{ref}.v\")")
            try:
                if b is None:
                    return getattr(seg, f"_ref_{a}")
                return getattr(getattr(seg, a), f"_ref_{b}")
            except (AttributeError, NameError, TypeError) as err:
                raise ModelError(f"{where}: NEURON has no variable {ref!r} ({err})") from None
        found = NAMED_REF.match(ref)
        if found and found.group("obj") in self.cells:
            try:
                return getattr(self.cells[found.group("obj")], f"_ref_{found.group('var')}")
            except (AttributeError, NameError) as err:
                raise ModelError(f"{where}: NEURON has no variable {ref!r} ({err})") from None
        raise ModelError(f"{where}: cannot resolve {ref!r} (expected t, sec(x).v, sec(x).mech.var, cell.var)")

    def bind_pointers(self):
        h = self.h
        for i, entry in enumerate(array_of_tables(self.data, "pointer", self.file)):
            where = f"{self.file}: [[pointer]] #{i + 1}"
            owner_ref = text(entry, "owner", where)
            pointer = text(entry, "pointer", where)
            target = self.variable_ref(text(entry, "target", where), f"{where}: key 'target'")
            if owner_ref in self.cells:
                owner = self.cells[owner_ref]
            else:
                found = SEGMENT_REF.match(owner_ref)
                if not found or found.group("a") is None or found.group("b") is not None:
                    raise ModelError(f"{where}: key 'owner' must be a point process name or sec(x).mech")
                sec, x = self.section_and_x(f"{found.group('sec')}({found.group('x')})", f"{where}: key 'owner'")
                try:
                    owner = getattr(sec(x), found.group("a"))
                except AttributeError:
                    raise ModelError(f"{where}: no mechanism '{found.group('a')}' at {owner_ref}") from None
            try:
                h.setpointer(target, pointer, owner)
            except (RuntimeError, LookupError, AttributeError, TypeError) as err:
                raise ModelError(f"{where}: NEURON refused setpointer({pointer!r}): {err}") from err

    # -- recordings

    def build_recordings(self):
        h = self.h
        if not self.sections:
            # NEURON's Vector.record samples only while a section exists; an empty one changes nothing
            self.keep.append(h.Section(name="harness_clock"))
        self.t_vec = h.Vector()
        self.t_vec.record(h._ref_t)
        names = set()
        for i, entry in enumerate(array_of_tables(self.data, "record", self.file)):
            where = f"{self.file}: [[record]] #{i + 1}"
            name = text(entry, "name", where)
            if name in names or name == "t":
                raise ModelError(f"{where}: the record name '{name}' is used twice (or is 't')")
            names.add(name)
            vec = h.Vector()
            vec.record(self.variable_ref(text(entry, "var", where), f"{where}: key 'var'"))
            self.records.append((name, text(entry, "var", where), vec))
        # A spike record with a threshold of its own observes that threshold without changing the
        # NetCons' (sinew's rule). In NEURON a NetCon.record shares the source's PreSyn, whose
        # threshold is the last one set: where that would not be the record's own (a NetCon or
        # another record on the same node gives another), the crossings are found in the voltage,
        # sampled every step with t, by the PreSyn's rule instead (spike_times_from_trace).
        netcon_threshold = {}  # node -> the NetCons' threshold: the last given, else 10 mV
        for i, entry in enumerate(array_of_tables(self.data, "netcon", self.file)):
            key = self.source_node(text(entry, "source", f"{self.file}: [[netcon]] #{i + 1}"))
            if key is not None:
                threshold = entry.get("threshold")
                if threshold is not None:
                    netcon_threshold[key] = float(threshold)
                else:
                    netcon_threshold.setdefault(key, 10.0)
        given = {k: {t} for k, t in netcon_threshold.items()}  # node -> every threshold it has
        for i, entry in enumerate(array_of_tables(self.data, "spikes", self.file)):
            key = self.source_node(text(entry, "source", f"{self.file}: [[spikes]] #{i + 1}"))
            if key is not None and entry.get("threshold") is not None:
                given.setdefault(key, set()).add(float(entry["threshold"]))
        for i, entry in enumerate(array_of_tables(self.data, "spikes", self.file)):
            where = f"{self.file}: [[spikes]] #{i + 1}"
            name = text(entry, "name", where)
            source = text(entry, "source", where)
            threshold = optional_number(entry, "threshold", where)
            if threshold is not None and given.get(self.source_node(source), set()) != {threshold}:
                ref, _ = self.voltage_source(source, where)
                vec, t = h.Vector(), h.Vector()
                vec.record(ref)
                t.record(h._ref_t)
                self.spike_trains.append((name, ("trace", vec, threshold, t)))
                continue
            nc = self.make_netcon(source, None, threshold, where)
            vec = h.Vector()
            nc.record(vec)
            self.netcons.append(nc)
            self.spike_trains.append((name, ("netcon", vec)))

    # -- Vector.play

    def build_plays(self):
        """[[play]]: `vec.play(ref, tvec)`, `vec.play(ref, tvec, 1)` (continuous) or
        `vec.play(ref, interval)`, with the values inline or from a CSV file's named columns."""
        h = self.h
        for i, entry in enumerate(array_of_tables(self.data, "play", self.file)):
            where = f"{self.file}: [[play]] #{i + 1}"
            ref = self.variable_ref(text(entry, "var", where), f"{where}: key 'var'")
            interval = optional_number(entry, "interval", where)
            if "csv" in entry:
                rows = []
                for line in (self.file.parent / text(entry, "csv", where)).read_text().splitlines():
                    line = line.split("#")[0].strip()
                    if line:
                        rows.append([c.strip() for c in line.split(",")])
                head, body = rows[0], rows[1:]
                values = [float(r[head.index(text(entry, "value_column", where))]) for r in body]
                times = None
                if interval is None:
                    column = head.index(text(entry, "t_column", where, "t"))
                    times = [float(r[column]) for r in body]
            else:
                values = [float(v) for v in entry["values"]]
                times = None if interval is not None else [float(v) for v in entry["t"]]
            vec = h.Vector(values)
            self.keep.append(vec)
            if interval is not None:
                vec.play(ref, interval)
            else:
                tvec = h.Vector(times)
                self.keep.append(tvec)
                vec.play(ref, tvec, 1 if entry.get("continuous", False) else 0)

    # -- running

    def apply_settings(self):
        h = self.h
        s = self.settings
        h.dt = s.dt
        h.celsius = s.celsius
        h.secondorder = s.secondorder
        h.tstop = s.tstop
        h.cvode_active(0)

    def run(self):
        self.apply_settings()
        self.h.finitialize(self.settings.v_init)
        self.h.continuerun(self.settings.tstop)

    def time_run(self):
        """Seconds of simulation only (after finitialize), the way NEURON's parallel runs go."""
        h = self.h
        self.apply_settings()
        pc = h.ParallelContext()
        pc.set_maxstep(10)
        h.finitialize(self.settings.v_init)
        start = time.perf_counter()
        pc.psolve(self.settings.tstop)
        return time.perf_counter() - start

    def traces(self):
        """(times, {name: values}) sampled every record_interval."""
        every = self.settings.record_every
        times = list(self.t_vec)[::every]
        return times, {name: list(vec)[::every] for name, _, vec in self.records}

    def spikes(self):
        trains = {}
        for name, how in self.spike_trains:
            if how[0] == "netcon":
                trains[name] = list(how[1])
            else:
                trains[name] = spike_times_from_trace(list(how[3]), list(how[1]), how[2])
        return trains


# ---------------------------------------------------------------------------------------------
# Output files (the same format as `sinew run`)


def write_traces(stream, times, traces):
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(["t", *traces])
    columns = list(traces.values())
    for i, t in enumerate(times):
        writer.writerow([repr(t), *(repr(col[i]) for col in columns)])


def write_spikes(stream, spikes):
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(["source", "t"])
    rows = sorted((t, name) for name, ts in spikes.items() for t in ts)
    for t, name in rows:
        writer.writerow([name, repr(t)])


def read_traces(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0][0] != "t":
        raise ModelError(f"{path}: expected a header starting with 't'")
    header = rows[0]
    columns = {name: [] for name in header}
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ModelError(f"{path}:{line}: {len(row)} fields, expected {len(header)}")
        for name, value in zip(header, row):
            columns[name].append(float(value))
    times = columns.pop("t")
    return times, columns


def read_spikes(path):
    spikes = {}
    if not path.exists():
        return spikes
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != 2:
            raise ModelError(f"{path}:{line}: expected 'source,t'")
        spikes.setdefault(row[0], []).append(float(row[1]))
    return spikes


# ---------------------------------------------------------------------------------------------
# Comparison


def is_voltage(var):
    var = var.strip()
    return var.endswith(".v") or var == "v"


def compare(model, n_times, n_traces, s_times, s_traces, n_spikes, s_spikes, args):
    """Print the differences; True when all are within tolerance."""
    ok = True
    dt = model.settings.dt
    # sinew's rows matched to NEURON's by time (sampling the same steps, so to well within dt)
    index = {round(t / dt): i for i, t in enumerate(n_times)}
    pairs = []
    for j, t in enumerate(s_times):
        i = index.get(round(t / dt))
        if i is None or abs(n_times[i] - t) > 1e-6 * dt:
            print(f"FAIL sinew's sample at t={t!r} has no NEURON sample")
            return False
        pairs.append((i, j))
    covered = max(s_times, default=-math.inf)
    expected_last = n_times[-1] if n_times else 0.0
    if covered < expected_last - model.settings.record_interval * 1.001:
        print(f"FAIL sinew's traces end at t={covered}, NEURON's at t={expected_last}")
        ok = False
    print(f"{'recording':28} {'max |diff|':>12} {'at t':>10} {'limit':>10}  ({len(pairs)} samples)")
    for name, var, _ in model.records:
        if name not in s_traces:
            print(f"FAIL {name}: not in sinew's traces.csv (columns: {', '.join(s_traces)})")
            ok = False
            continue
        a = n_traces[name]
        b = s_traces[name]
        worst, worst_t = 0.0, None
        for i, j in pairs:
            d = abs(a[i] - b[j])
            if math.isnan(d):  # a NaN on either side is the worst difference there is
                worst, worst_t = math.nan, n_times[i]
                break
            if d > worst:
                worst, worst_t = d, n_times[i]
        if is_voltage(var):
            limit = args.tolerance
        else:
            scale = max((abs(x) for x in a), default=0.0)
            limit = args.rel_tolerance * max(scale, 1e-300)
        good = worst <= limit
        ok &= good
        at = f"{worst_t:10.3f}" if worst_t is not None else " " * 10
        print(f"{'ok  ' if good else 'FAIL'} {name:23} {worst:12.3e} {at} {limit:10.1e}")
    for name in sorted(set(s_spikes) - set(n_spikes)):
        print(f"FAIL spikes {name}: in sinew's spikes.csv but not a [[spikes]] name")
        ok = False
    for name, times in n_spikes.items():
        theirs = s_spikes.get(name, [])
        if len(theirs) != len(times):
            print(f"FAIL spikes {name}: NEURON {len(times)} spikes, sinew {len(theirs)}")
            print(f"       NEURON: {[round(x, 4) for x in times][:20]}")
            print(f"       sinew:  {[round(x, 4) for x in theirs][:20]}")
            ok = False
            continue
        worst = max((abs(x - y) for x, y in zip(times, sorted(theirs))), default=0.0)
        good = worst <= args.spike_tolerance
        ok &= good
        print(f"{'ok  ' if good else 'FAIL'} spikes {name:16} {worst:12.3e} {'':10} {args.spike_tolerance:10.1e}  ({len(times)} spikes)")
    return ok


def run_sinew(args, model_path, out_dir):
    sinew = Path(args.sinew)
    if not sinew.exists():
        raise ModelError(f"no sinew binary at {sinew} (build it with `cargo build --release`, or pass --sinew)")
    command = [str(sinew), "run", str(model_path), "--out", str(out_dir), "--quiet"]
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if result.returncode != 0:
        raise ModelError(
            f"`{' '.join(command)}` failed with status {result.returncode}:\n{result.stdout[-4000:]}{result.stderr[-4000:]}"
        )
    return elapsed


def parse_args(argv):
    parser = argparse.ArgumentParser(description="Run a sinew model in NEURON and in sinew and compare.")
    parser.add_argument("model", help="a model folder (with model.toml) or a model .toml file")
    parser.add_argument("--sinew", default=str(REPO / "target" / "release" / "sinew"), help="the sinew binary")
    parser.add_argument("--tolerance", type=float, default=1e-6, help="mV, for membrane potentials")
    parser.add_argument("--rel-tolerance", type=float, default=1e-6, help="relative, for other variables")
    parser.add_argument("--spike-tolerance", type=float, default=1e-6, help="ms")
    parser.add_argument("--neuron-only", action="store_true", help="print NEURON's traces as CSV and stop")
    parser.add_argument("--out", help="with --neuron-only: write traces.csv and spikes.csv into this folder")
    parser.add_argument("--time", action="store_true", help="time the simulation on both sides")
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    try:
        file, data = load_model(Path(args.model).resolve())
        args.sinew = str(Path(args.sinew).resolve())
        if args.out:
            args.out = str(Path(args.out).resolve())
        # `import neuron` loads x86_64/libnrnmech.so from the working directory if there is one,
        # which would make compiled mechanisms look built in: import from a folder without one
        BUILD_CACHE.mkdir(parents=True, exist_ok=True)
        os.chdir(BUILD_CACHE)
        from neuron import h

        h.load_file("stdrun.hoc")
        model = NeuronModel(h, file, data)
        model.run()
        n_times, n_traces = model.traces()
        n_spikes = model.spikes()
        neuron_seconds = model.time_run() if args.time else None

        if args.neuron_only:
            if args.out:
                out = Path(args.out)
                out.mkdir(parents=True, exist_ok=True)
                with open(out / "traces.csv", "w") as f:
                    write_traces(f, n_times, n_traces)
                with open(out / "spikes.csv", "w") as f:
                    write_spikes(f, n_spikes)
            else:
                write_traces(sys.stdout, n_times, n_traces)
            for name, times in n_spikes.items():
                print(f"spikes {name}: {len(times)} {[round(x, 4) for x in times][:10]}", file=sys.stderr)
            if neuron_seconds is not None:
                print(f"NEURON simulation: {neuron_seconds:.4f} s", file=sys.stderr)
            return 0

        with tempfile.TemporaryDirectory(prefix="sinew-harness-") as tmp:
            out = Path(tmp)
            run_sinew(args, file, out)
            s_times, s_traces = read_traces(out / "traces.csv")
            s_spikes = read_spikes(out / "spikes.csv")
        print(f"model {file}")
        if model.compiled:
            print(f"compiled for NEURON: {', '.join(Path(m).name for m in model.compiled)}")
        ok = compare(model, n_times, n_traces, s_times, s_traces, n_spikes, s_spikes, args)
        if args.time:
            # a second run, so that both sides are timed warm (files cached, NEURON's library loaded)
            with tempfile.TemporaryDirectory(prefix="sinew-harness-time-") as tmp:
                sinew_seconds_timed = run_sinew(args, file, Path(tmp))
            print(
                f"time: NEURON psolve {neuron_seconds:.4f} s; sinew run (whole process) {sinew_seconds_timed:.4f} s;"
                f" ratio NEURON/sinew {neuron_seconds / sinew_seconds_timed:.2f}"
            )
        print("PASS" if ok else "FAIL")
        return 0 if ok else 1
    except ModelError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except RuntimeError as err:  # NEURON's hoc errors arrive as RuntimeError
        print(f"error: {args.model}: NEURON failed: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

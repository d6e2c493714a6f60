//! Model file → cells: mechanisms found and compiled, sections laid out, instances created with their
//! parameters, ions with their styles, NetCons, pointers and recordings bound. Also the reference
//! resolver (`Simulation::resolve`).

use super::cable::{Cable, SectionGeometry};
use super::events::{NetCon, Source, Target};
use super::ions::{self, Ion, IonUsage};
use super::model::{self, ModelError, ModelFile, NumberOrList, parse_location, unknown};
use super::record::Recorder;
use super::step::{self, EventState};
use super::{Backend, Library, MechSet, SimOptions, Simulation, SpikeRecord, VarRef};
use crate::mech::Executable;
use crate::mech::ir::{IonField, KernelKind, MechanismKind, VarClass};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// sinew's own `mechanisms/` folders: next to the crate, and next to (or one or two levels above) the
/// binary.
pub fn builtin_mechanism_dirs() -> Vec<PathBuf> {
    let mut dirs = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("mechanisms")];
    if let Ok(exe) = std::env::current_exe() {
        let mut dir = exe.parent().map(Path::to_path_buf);
        for _ in 0..3 {
            if let Some(d) = dir {
                dirs.push(d.join("mechanisms"));
                dir = d.parent().map(Path::to_path_buf);
            }
        }
    }
    let mut seen = BTreeSet::new();
    dirs.retain(|d| d.is_dir() && seen.insert(d.canonicalize().unwrap_or(d.clone())));
    dirs
}

/// Compiles one `.mod` file with the chosen back end; the error is the rendered diagnostics.
/// INCLUDE files are searched in the file's folder, then in `include_paths`.
pub fn compile_mod_file(
    path: &Path,
    include_paths: &[PathBuf],
    backend: Backend,
    conductance: crate::mech::lower::Conductance,
    second_order: bool,
) -> Result<Box<dyn Executable>, String> {
    let options = crate::mech::compile::CompileOptions {
        lower: crate::mech::lower::LowerOptions {
            conductance,
            second_order,
            ..Default::default()
        },
        optimize: true,
    };
    let loaded =
        crate::mech::compile::load_mechanism_with(path, include_paths, &options).map_err(|f| {
            format!(
                "`{}` does not compile:\n{}",
                path.display(),
                crate::nmodl::diag::render(&f.sources, &f.diagnostics, false)
            )
        })?;
    // Warnings as `sinew compile` shows them (a cnexp that falls back to derivimplicit, a symbolic
    // conductance the mechanism cannot have, ...): a run must not hide them.
    if !loaded.diagnostics.is_empty() {
        eprint!(
            "{}",
            crate::nmodl::diag::render(&loaded.sources, &loaded.diagnostics, false)
        );
    }
    match backend {
        Backend::Interp => Ok(Box::new(crate::mech::interp::Interpreted::new(
            loaded.mechanism,
        ))),
        Backend::Jit => {
            let options = crate::jit::JitOptions::default();
            let compiled = crate::jit::compile(&loaded.mechanism, &options)
                .map_err(|e| format!("`{}`: the JIT failed: {e}", path.display()))?;
            Ok(Box::new(compiled))
        }
    }
}

/// The mechanism names a .mod file defines (SUFFIX, POINT_PROCESS or ARTIFICIAL_CELL), found by a
/// quick scan of its NEURON block, so that files need only be compiled when used.
fn declared_names(text: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut in_comment = false;
    let mut words = Vec::new();
    for line in text.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("COMMENT") {
            in_comment = true;
            continue;
        }
        if trimmed.starts_with("ENDCOMMENT") {
            in_comment = false;
            continue;
        }
        if in_comment {
            continue;
        }
        let code = line.split(':').next().unwrap_or("");
        words.extend(
            code.split(|c: char| !(c.is_alphanumeric() || c == '_'))
                .filter(|w| !w.is_empty()),
        );
    }
    for w in words.windows(2) {
        if matches!(w[0], "SUFFIX" | "POINT_PROCESS" | "ARTIFICIAL_CELL") && w[1] != "nothing" {
            names.push(w[1].to_string());
        }
    }
    names
}

/// Finds the .mod files of the search path: name → its files (the first folder that has the name
/// wins; more than one file when that folder has two).
fn scan_mod_files(dirs: &[PathBuf]) -> BTreeMap<String, Vec<PathBuf>> {
    let mut found: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
    for dir in dirs {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "mod"))
            .collect();
        files.sort();
        // a folder earlier in the search shadows a later one; within one folder two files of one
        // name are both kept (using that name is then an error, as nrnivmodl refuses it)
        let mut in_this_dir: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
        for f in files {
            let Ok(bytes) = std::fs::read(&f) else {
                continue;
            };
            // Latin-1 bytes (an author's name, µ) must not hide the file: the names are ASCII
            let text = String::from_utf8_lossy(&bytes);
            let mut names = declared_names(&text);
            if names.is_empty()
                && let Some(stem) = f.file_stem().and_then(|s| s.to_str())
            {
                names.push(stem.to_string());
            }
            for n in names {
                in_this_dir.entry(n).or_default().push(f.clone());
            }
        }
        for (n, paths) in in_this_dir {
            found.entry(n).or_insert(paths);
        }
    }
    found
}

impl Simulation {
    /// Reads `path` (a model.toml, or a folder holding one) and builds the simulation with the JIT.
    pub fn from_model_file(path: &Path) -> Result<Simulation, ModelError> {
        Simulation::from_model_file_with(path, SimOptions::default())
    }

    pub fn from_model_file_with(
        path: &Path,
        options: SimOptions,
    ) -> Result<Simulation, ModelError> {
        let file = if path.is_dir() {
            path.join("model.toml")
        } else {
            path.to_path_buf()
        };
        let text = model::read(&file)?;
        let model = model::parse(&file, &text)?;
        // errors found while building name a key of the file: with its line and column
        Simulation::from_model(&file, &model, options).map_err(|e| e.at_key_in(&text))
    }

    /// Builds from a parsed model; `file` names it in errors and anchors relative paths.
    pub fn from_model(
        file: &Path,
        model: &ModelFile,
        mut options: SimOptions,
    ) -> Result<Simulation, ModelError> {
        let err = |key: String, msg: String| ModelError::new(file, key, msg);
        let base = file.parent().unwrap_or(Path::new("."));
        let mut dirs: Vec<PathBuf> = model
            .simulation
            .mechanisms
            .iter()
            .map(|d| base.join(d))
            .collect();
        for (i, d) in dirs.iter().enumerate() {
            if !d.is_dir() {
                return Err(err(
                    format!("simulation.mechanisms[{i}]"),
                    format!("`{}` is not a folder", d.display()),
                ));
            }
        }
        dirs.extend(options.mechanism_dirs.iter().cloned());
        dirs.extend(builtin_mechanism_dirs());

        // Which mechanisms are needed, and where each is first used (for errors).
        let mut wanted: BTreeMap<String, String> = BTreeMap::new();
        for (i, s) in model.sections.iter().enumerate() {
            for name in s.insert.keys() {
                wanted
                    .entry(name.clone())
                    .or_insert(format!("section[{i}].insert.{name}"));
            }
        }
        for (i, p) in model.points.iter().enumerate() {
            wanted
                .entry(p.mechanism.clone())
                .or_insert(format!("point[{i}].mechanism"));
        }
        for (i, a) in model.artificials.iter().enumerate() {
            wanted
                .entry(a.mechanism.clone())
                .or_insert(format!("artificial[{i}].mechanism"));
        }
        let mut files: Option<BTreeMap<String, Vec<PathBuf>>> = None;
        // Each mechanism with the name of its .mod file (NEURON registers user mechanisms in file
        // name order).
        let mut loaded: Vec<(Box<dyn Executable>, String)> = Vec::new();
        let mut kinds: HashMap<String, MechanismKind> = HashMap::new();
        for (name, key) in &wanted {
            let (exe, file_name) = match options.library.take(name) {
                Some(exe) => (exe, format!("{name}.mod")),
                None => {
                    let files = files.get_or_insert_with(|| scan_mod_files(&dirs));
                    let Some(paths) = files.get(name) else {
                        let mut known: Vec<String> = files.keys().cloned().collect();
                        known.extend(options.library.names().cloned());
                        known.sort();
                        let searched: Vec<String> =
                            dirs.iter().map(|d| d.display().to_string()).collect();
                        return Err(err(
                            key.clone(),
                            format!(
                                "{}; searched {}",
                                unknown("mechanism", name, &known),
                                if searched.is_empty() {
                                    "no folders".into()
                                } else {
                                    searched.join(", ")
                                }
                            ),
                        ));
                    };
                    if let [first, second, ..] = paths.as_slice() {
                        return Err(err(
                            key.clone(),
                            format!(
                                "mechanism `{name}` is declared by two files, {} and {}: rename one (nrnivmodl refuses two mechanisms of one name)",
                                first.display(),
                                second.display()
                            ),
                        ));
                    }
                    let path = &paths[0];
                    let conductance = match model.simulation.conductance {
                        model::ConductanceSpec::Difference => {
                            crate::mech::lower::Conductance::Difference
                        }
                        model::ConductanceSpec::Symbolic => {
                            crate::mech::lower::Conductance::Symbolic
                        }
                    };
                    let exe = compile_mod_file(
                        path,
                        &dirs,
                        options.backend,
                        conductance,
                        model.simulation.secondorder == 2,
                    )
                    .map_err(|e| err(key.clone(), e))?;
                    let file_name = path.file_name().map(|f| f.to_string_lossy().into_owned());
                    (exe, file_name.unwrap_or_default())
                }
            };
            if exe.ir().name != *name {
                // a file that declares two names (two SUFFIX statements) is lowered under one
                return Err(err(
                    key.clone(),
                    format!(
                        "`{file_name}` declares mechanism `{}`, not `{name}` (a .mod file declares one SUFFIX, POINT_PROCESS or ARTIFICIAL_CELL): use `{}`",
                        exe.ir().name,
                        exe.ir().name
                    ),
                ));
            }
            kinds.insert(name.clone(), exe.ir().kind);
            loaded.push((exe, file_name));
        }
        // every use of a mechanism must be of its kind (hh inserted in a section and also named
        // by a [[point]] is refused at the point)
        let uses = (model.sections.iter().enumerate())
            .flat_map(|(i, s)| {
                (s.insert.keys()).map(move |n| {
                    (
                        n,
                        format!("section[{i}].insert.{n}"),
                        MechanismKind::Density,
                    )
                })
            })
            .chain((model.points.iter().enumerate()).map(|(i, p)| {
                (
                    &p.mechanism,
                    format!("point[{i}].mechanism"),
                    MechanismKind::PointProcess,
                )
            }))
            .chain((model.artificials.iter().enumerate()).map(|(i, a)| {
                (
                    &a.mechanism,
                    format!("artificial[{i}].mechanism"),
                    MechanismKind::ArtificialCell,
                )
            }));
        for (name, key, expected) in uses {
            match kinds.get(name) {
                Some(&kind) if kind != expected => {
                    return Err(err(
                        key,
                        format!(
                            "`{name}` is {}, but here {} is expected",
                            kind_name(kind),
                            kind_name(expected)
                        ),
                    ));
                }
                _ => {}
            }
        }
        // Mechanism order, as NEURON's: its built-in mechanisms in their type order, then the others
        // by .mod file name (nrnivmodl's order); mechanisms that write a concentration are moved
        // to just after pas (NEURON's nrn_writes_conc), so they run before the others.
        loaded.sort_by_key(|(exe, file_name)| {
            let ir = exe.ir();
            let writes_conc = ir.ions.iter().any(|u| {
                u.writes
                    .iter()
                    .any(|f| matches!(f, IonField::Ci | IonField::Co))
            });
            let group = if ir.name == "pas" {
                0
            } else if writes_conc {
                1
            } else {
                2
            };
            match neuron_type_order(&ir.name) {
                Some(rank) => (group, rank, String::new(), ir.name.clone()),
                None => (group, u32::MAX, file_name.clone(), ir.name.clone()),
            }
        });
        let loaded: Vec<Box<dyn Executable>> = loaded.into_iter().map(|(exe, _)| exe).collect();
        let mech_index: HashMap<String, usize> = loaded
            .iter()
            .enumerate()
            .map(|(i, e)| (e.ir().name.clone(), i))
            .collect();

        // Sections.
        let section_index: HashMap<&str, usize> = model
            .sections
            .iter()
            .enumerate()
            .map(|(i, s)| (s.name.as_str(), i))
            .collect();
        let section_names: Vec<String> = model.sections.iter().map(|s| s.name.clone()).collect();
        let mut geometry = Vec::new();
        for (i, s) in model.sections.iter().enumerate() {
            let parent = match &s.parent {
                None => None,
                Some(p) => {
                    let key = format!("section[{i}].parent");
                    let loc = match parse_location(p) {
                        Some(Ok(loc)) => loc,
                        Some(Err(e)) => return Err(err(key, e)),
                        None => {
                            return Err(err(
                                key,
                                format!("expected `section(x)`, e.g. `soma(1)`, got `{p}`"),
                            ));
                        }
                    };
                    let Some(&pi) = section_index.get(loc.section.as_str()) else {
                        return Err(err(key, unknown("section", &loc.section, &section_names)));
                    };
                    if pi == i {
                        return Err(err(key, "a section cannot be its own parent".into()));
                    }
                    Some((pi, loc.x))
                }
            };
            let segments = s
                .segments()
                .map_err(|(k, why)| err(format!("section[{i}].{k}"), why))?;
            geometry.push(SectionGeometry {
                name: s.name.clone(),
                nseg: s.nseg,
                segments,
                cm: (s.cm.per_segment(s.nseg)).map_err(|w| err(format!("section[{i}].cm"), w))?,
                parent,
            });
        }
        let cable = Cable::build(&geometry).map_err(|i| {
            err(
                format!("section[{i}].parent"),
                "the parent links form a loop; a cell must be a tree".into(),
            )
        })?;

        // Instances.
        let mut sets: Vec<MechSet> = loaded
            .into_iter()
            .map(|exe| {
                let ir = exe.ir();
                let ncols = ir.columns.len();
                let nslots = ir.ions.len();
                let nptr = ir.pointers.len();
                let globals = ir.globals.iter().map(|g| g.value).collect();
                let scratch = vec![0.0; ir.net_receive_args.max(1) as usize];
                MechSet {
                    exe,
                    count: 0,
                    columns: vec![Vec::new(); ncols],
                    globals,
                    node_index: Vec::new(),
                    ion_of_slot: Vec::new(),
                    ion_index: vec![Vec::new(); nslots],
                    pointers: vec![Vec::new(); nptr],
                    labels: Vec::new(),
                    scratch_args: scratch,
                    abi: Default::default(),
                }
            })
            .collect();
        let add_instance = |set: &mut MechSet,
                            node: Option<u32>,
                            label: String,
                            params: &BTreeMap<String, NumberOrList>,
                            segment: Option<(usize, u32)>,
                            key: &str|
         -> Result<u32, ModelError> {
            let ir = set.exe.ir();
            for (c, col) in ir.columns.iter().enumerate() {
                set.columns[c].push(col.default);
            }
            let instance = set.count as u32;
            for (pname, value) in params {
                // an array is set whole (`dur = [..]`), not by its elements' columns (`dur[1]`)
                let settable = |c: &crate::mech::ir::Column| {
                    c.class != VarClass::Internal && c.range && !c.name.contains('[')
                };
                match ir
                    .columns
                    .iter()
                    .position(|c| &c.name == pname && settable(c))
                {
                    Some(c) => {
                        let col = &ir.columns[c];
                        let values =
                            parameter_values(value, &col.name, col.array_len, &ir.name, segment)
                                .map_err(|why| {
                                    ModelError::new(file, format!("{key}.{pname}"), why)
                                })?;
                        // an array's elements are consecutive columns
                        for (k, v) in values.into_iter().enumerate() {
                            set.columns[c + k][instance as usize] = v;
                        }
                    }
                    None => {
                        let known: Vec<String> = ir
                            .columns
                            .iter()
                            .filter(|c| settable(c))
                            .map(|c| c.name.clone())
                            .collect();
                        let array = pname.split_once('[').map(|(a, _)| a);
                        let hint = if ir.globals.iter().any(|g| &g.name == pname) {
                            format!(
                                "; `{pname}` is a GLOBAL of `{}`: set it under [globals] as `{pname}_{}`",
                                ir.name, ir.name
                            )
                        } else if let Some(a) = array.filter(|a| ir.column(a).is_some()) {
                            format!("; set the whole array `{a}` with a list: `{a} = [v1, v2, …]`")
                        } else {
                            String::new()
                        };
                        return Err(ModelError::new(
                            file,
                            format!("{key}.{pname}"),
                            format!(
                                "{}{hint}",
                                unknown(&format!("parameter of `{}`", ir.name), pname, &known)
                            ),
                        ));
                    }
                }
            }
            if let Some(n) = node {
                set.node_index.push(n);
            }
            set.labels.push(label);
            set.count += 1;
            Ok(instance)
        };
        for (si, s) in model.sections.iter().enumerate() {
            let sec = &cable.sections[si];
            for (name, params) in &s.insert {
                let m = mech_index[name];
                for (j, node) in sec.segment_nodes().enumerate() {
                    let x = (j as f64 + 0.5) / sec.nseg as f64;
                    let label = format!("{}({})", sec.name, x);
                    add_instance(
                        &mut sets[m],
                        Some(node),
                        label,
                        params,
                        Some((j, sec.nseg)),
                        &format!("section[{si}].insert.{name}"),
                    )?;
                }
            }
        }
        let mut named: BTreeMap<String, Target> = BTreeMap::new();
        for (i, p) in model.points.iter().enumerate() {
            let key = format!("point[{i}].at");
            let (_, node) = locate(file, &key, &p.at, &cable)?;
            let m = mech_index[&p.mechanism];
            if !cable.membrane[node as usize]
                && let Some(needs) = needs_a_segment(sets[m].exe.ir())
            {
                return Err(ModelError::new(
                    file,
                    key,
                    format!(
                        "`{}` {needs}, which a section's end (x = 0 or 1) does not have: NEURON \
                         refuses it there (\"… can't be inserted in this node\"); place it inside \
                         the section",
                        p.mechanism
                    ),
                ));
            }
            let instance = add_instance(
                &mut sets[m],
                Some(node),
                p.name.clone(),
                &p.params,
                None,
                &format!("point[{i}].params"),
            )?;
            named.insert(
                p.name.clone(),
                Target {
                    mech: m as u32,
                    instance,
                },
            );
        }
        for (i, a) in model.artificials.iter().enumerate() {
            let m = mech_index[&a.mechanism];
            let instance = add_instance(
                &mut sets[m],
                None,
                a.name.clone(),
                &a.params,
                None,
                &format!("artificial[{i}].params"),
            )?;
            named.insert(
                a.name.clone(),
                Target {
                    mech: m as u32,
                    instance,
                },
            );
        }

        // Ions: an entry wherever a mechanism instance uses the ion; styles per section.
        let mut ions: Vec<Ion> = Vec::new();
        let mut ion_index: HashMap<String, usize> = HashMap::new();
        let mut usage: HashMap<(usize, u32), IonUsage> = HashMap::new();
        for set in &mut sets {
            let ir = set.exe.ir();
            for (slot, u) in ir.ions.iter().enumerate() {
                let ii = *ion_index.entry(u.ion.clone()).or_insert_with(|| {
                    let spec = model.ions.get(&u.ion).cloned().unwrap_or_default();
                    let (z, ci0, co0, e0) =
                        ions::defaults(&u.ion).unwrap_or((u.valence, 1.0, 1.0, 0.0));
                    let z = spec.valence.unwrap_or(z);
                    let ci0 = spec.ci0.unwrap_or(ci0);
                    let co0 = spec.co0.unwrap_or(co0);
                    // NEURON's default e is a constant: its eca stays 12.5·ln(2/5e-5) where it
                    // is a parameter, whatever ci0 and co0 are (measured on NEURON 9.0.2)
                    let e0 = spec.e.unwrap_or(e0);
                    ions.push(Ion::new(&u.ion, z, ci0, co0, e0));
                    ions.len() - 1
                });
                set.ion_of_slot.push(ii as u32);
                for &node in &set.node_index {
                    let entry = ions[ii].entry(node);
                    set.ion_index[slot].push(entry);
                    let section = cable.section_of[node as usize];
                    usage
                        .entry((ii, section))
                        .or_default()
                        .add(&u.reads, &u.writes);
                }
            }
        }
        for name in model.ions.keys() {
            if !ion_index.contains_key(name) {
                let used: Vec<String> = ion_index.keys().cloned().collect();
                return Err(err(
                    format!("ions.{name}"),
                    format!(
                        "{} (an ion exists only where a mechanism uses it)",
                        unknown("ion", name, &used)
                    ),
                ));
            }
        }
        for (ii, ion) in ions.iter_mut().enumerate() {
            for k in 0..ion.node.len() {
                let section = cable.section_of[ion.node[k] as usize];
                let u = usage.get(&(ii, section)).copied().unwrap_or_default();
                ion.style[k] = u.style();
                ion.conc_written[k] = u.conc_written;
            }
        }

        // Globals, by NEURON's name `<name>_<mechanism>` (or the IR's own name).
        for (gname, value) in &model.globals {
            let mut hit = None;
            for (m, set) in sets.iter().enumerate() {
                let ir = set.exe.ir();
                let suffix = format!("_{}", ir.name);
                let bare = gname.strip_suffix(&suffix);
                let found = ir
                    .globals
                    .iter()
                    .position(|g| g.class != VarClass::Internal && &g.name == gname)
                    .or_else(|| {
                        bare.and_then(|b| {
                            ir.globals
                                .iter()
                                .position(|g| g.name == b || g.name == *gname)
                        })
                    });
                if let Some(g) = found {
                    hit = Some((m, g));
                    break;
                }
            }
            match hit {
                Some((m, g)) => {
                    let global = &sets[m].exe.ir().globals[g];
                    let (name, len) = (global.name.clone(), global.array_len);
                    let mech = sets[m].exe.ir().name.clone();
                    let values = parameter_values(value, &name, len, &mech, None)
                        .map_err(|why| err(format!("globals.{gname}"), why))?;
                    // an array's elements are consecutive globals
                    for (k, v) in values.into_iter().enumerate() {
                        sets[m].globals[g + k] = v;
                    }
                }
                None => {
                    let mut known = Vec::new();
                    for set in &sets {
                        let ir = set.exe.ir();
                        for g in &ir.globals {
                            if g.class == VarClass::Internal {
                                continue;
                            }
                            if g.name.ends_with(&format!("_{}", ir.name)) {
                                known.push(g.name.clone());
                            } else {
                                known.push(format!("{}_{}", g.name, ir.name));
                            }
                        }
                    }
                    return Err(err(
                        format!("globals.{gname}"),
                        unknown("global", gname, &known),
                    ));
                }
            }
        }

        super::function_tables::fill(file, &model.function_tables, &mut sets)?;

        let randoms = {
            let vars: Vec<Vec<String>> = sets.iter().map(|s| s.exe.ir().randoms.clone()).collect();
            let counts: Vec<usize> = sets.iter().map(|s| s.count).collect();
            let used_at_load = (sets.iter())
                .map(|s| super::random::streams_used_at_load(s.exe.ir()))
                .sum();
            super::random::streams(file, model, &vars, &counts, &mech_index, used_at_load)?
        };
        let every = match model.simulation.record_interval {
            None => 1,
            Some(ri) => {
                let k = (ri / model.simulation.dt).round();
                if k < 1.0 || ((k * model.simulation.dt) - ri).abs() > 1e-9 * ri.max(1.0) {
                    return Err(err(
                        "simulation.record_interval".into(),
                        format!(
                            "expected a whole multiple of dt = {} ms, got {ri}",
                            model.simulation.dt
                        ),
                    ));
                }
                k as u64
            }
        };
        second_order_matches(&sets, model.simulation.secondorder == 2)
            .map_err(|msg| err("simulation.secondorder".into(), msg))?;
        let mut sim = Simulation {
            file: file.to_path_buf(),
            dt: model.simulation.dt,
            tstop: model.simulation.tstop,
            celsius: model.simulation.celsius,
            v_init: model.simulation.v_init,
            secondorder: model.simulation.secondorder,
            t: 0.0,
            cable,
            ions,
            mechs: sets,
            named,
            events: EventState {
                randoms,
                ..EventState::default()
            },
            netcon_args: Vec::new(),
            recorder: Recorder::new(every),
            counters: Default::default(),
            plan: Default::default(),
            initialized: false,
            for_netcons: Default::default(),
            diffusion: Default::default(),
            plays: Default::default(),
        };
        sim.cable.v.fill(sim.v_init);

        // One threshold per voltage source for its NetCons, as NEURON keeps one per source (its
        // PreSyn): the last one a NetCon watching it gives; 10 mV where none gives one. A spike
        // record only observes: with a threshold of its own it counts the crossings of that
        // threshold (its own detector when the NetCons' differs) and never changes when the
        // NetCons fire; without one it reports the NetCons' detector.
        let mut threshold_of_node: HashMap<u32, f64> = HashMap::new();
        for (i, nc) in model.netcons.iter().enumerate() {
            let key = format!("netcon[{i}].source");
            let source = sim.source(file, &key, &nc.source, nc.threshold)?;
            if let (Source::Voltage { node, .. }, Some(t)) = (source, nc.threshold) {
                threshold_of_node.insert(node, t);
            }
        }
        let shared = |source: Source, own: Option<f64>| match source {
            Source::Voltage { node, threshold } => Source::Voltage {
                node,
                threshold: own
                    .or(threshold_of_node.get(&node).copied())
                    .unwrap_or(threshold),
            },
            cell => cell,
        };

        // NetCons.
        for (i, nc) in model.netcons.iter().enumerate() {
            let key = format!("netcon[{i}]");
            let source = shared(
                sim.source(file, &format!("{key}.source"), &nc.source, nc.threshold)?,
                None,
            );
            let target = match &nc.target {
                None => None,
                Some(t) => {
                    let Some(&target) = sim.named.get(t) else {
                        let known: Vec<String> = sim.named.keys().cloned().collect();
                        return Err(err(
                            format!("{key}.target"),
                            unknown("point process or artificial cell", t, &known),
                        ));
                    };
                    let ir = sim.mechs[target.mech as usize].exe.ir();
                    if ir.kernel(KernelKind::NetReceive).is_none() {
                        return Err(err(
                            format!("{key}.target"),
                            format!(
                                "`{t}` ({}) has no NET_RECEIVE block, so it cannot receive events",
                                ir.name
                            ),
                        ));
                    }
                    Some(target)
                }
            };
            let nargs = match target {
                Some(tg) => sim.mechs[tg.mech as usize].exe.ir().net_receive_args as usize,
                None => nc.weight.len(),
            };
            if nc.weight.len() > nargs.max(1) {
                return Err(err(
                    format!("{key}.weight"),
                    format!(
                        "expected at most {nargs} values (the NET_RECEIVE arguments), got {}",
                        nc.weight.len()
                    ),
                ));
            }
            let mut args = vec![0.0; nargs.max(1)];
            args[..nc.weight.len()].copy_from_slice(&nc.weight);
            let detector = step::source_detector(&mut sim.events, source);
            let index = sim.events.netcons.len() as u32;
            match (source, detector) {
                (_, Some(d)) => sim.events.netcons_of_detector[d as usize].push(index),
                (Source::Cell(cell), None) => sim
                    .events
                    .netcons_of_cell
                    .entry(cell)
                    .or_default()
                    .push(index),
                _ => {}
            }
            sim.events.netcons.push(NetCon {
                source,
                target,
                delay: nc.delay,
                args: args.clone(),
                initial_args: args.clone(),
                detector,
            });
            sim.netcon_args.push(args);
        }

        sim.for_netcons = super::fornetcons::ForNetcons::new(&sim.mechs, &sim.events.netcons);
        sim.diffusion = super::diffusion::Diffusion::new(&sim.cable, &sim.mechs);

        // Spike records.
        for (i, s) in model.spikes.iter().enumerate() {
            let key = format!("spikes[{i}].source");
            let source = shared(sim.source(file, &key, &s.source, s.threshold)?, s.threshold);
            let r = sim.events.spike_records.len() as u32;
            sim.events.spike_records.push(SpikeRecord {
                name: s.name.clone(),
                times: Vec::new(),
            });
            match source {
                Source::Voltage { .. } => {
                    let d = step::source_detector(&mut sim.events, source).unwrap_or(0);
                    sim.events.records_of_detector[d as usize].push(r);
                }
                Source::Cell(cell) => sim.events.records_of_cell.entry(cell).or_default().push(r),
            }
        }

        // POINTER bindings; unbound pointers see a shared 0 (NEURON would fail when one is used).
        let mut bound: Vec<Vec<Vec<bool>>> = sim
            .mechs
            .iter()
            .map(|s| s.pointers.iter().map(|_| vec![false; s.count]).collect())
            .collect();
        for set in &mut sim.mechs {
            let count = set.count;
            for p in &mut set.pointers {
                *p = vec![std::ptr::null_mut(); count];
            }
        }
        for (i, p) in model.pointers.iter().enumerate() {
            let key = format!("pointer[{i}]");
            let owner = sim.pointer_owner(file, &format!("{key}.owner"), &p.owner)?;
            let ir = sim.mechs[owner.mech as usize].exe.ir();
            let Some(slot) = ir.pointers.iter().position(|s| s.name == p.pointer) else {
                let known: Vec<String> = ir.pointers.iter().map(|s| s.name.clone()).collect();
                return Err(err(
                    format!("{key}.pointer"),
                    unknown(&format!("POINTER of `{}`", ir.name), &p.pointer, &known),
                ));
            };
            let target = sim
                .resolve(&p.target)
                .map_err(|e| err(format!("{key}.target"), e))?;
            if target == VarRef::Time {
                return Err(err(
                    format!("{key}.target"),
                    "a POINTER cannot point to `t`".into(),
                ));
            }
            let addr: *mut f64 = sim.slot(target);
            sim.mechs[owner.mech as usize].pointers[slot][owner.instance as usize] = addr;
            bound[owner.mech as usize][slot][owner.instance as usize] = true;
        }
        let zero: *mut f64 = Box::leak(Box::new(0.0f64));
        for set in &mut sim.mechs {
            for p in &mut set.pointers {
                for a in p.iter_mut().filter(|a| a.is_null()) {
                    *a = zero;
                }
            }
        }

        // Recordings.
        for (i, r) in model.records.iter().enumerate() {
            let v = sim
                .resolve(&r.var)
                .map_err(|e| err(format!("record[{i}].var"), e))?;
            sim.recorder.add(r.name.clone(), v);
        }
        super::play::build(file, model, &mut sim)?;
        sim.plan = step::KernelPlan::new(&sim.mechs);
        Ok(sim)
    }

    fn source(
        &self,
        file: &Path,
        key: &str,
        text: &str,
        threshold: Option<f64>,
    ) -> Result<Source, ModelError> {
        if parse_location(text).is_some() {
            let (_, node) = locate(file, key, text, &self.cable)?;
            return Ok(Source::Voltage {
                node,
                threshold: threshold.unwrap_or(10.0),
            });
        }
        match self.named.get(text) {
            Some(&cell) => {
                if threshold.is_some() {
                    return Err(ModelError::new(
                        file,
                        key.replace("source", "threshold"),
                        format!(
                            "`{text}` is a cell that calls net_event; a threshold applies only to a voltage `sec(x)`"
                        ),
                    ));
                }
                Ok(Source::Cell(cell))
            }
            None => {
                let mut known: Vec<String> = self.named.keys().cloned().collect();
                known.extend(
                    self.cable
                        .sections
                        .iter()
                        .map(|s| format!("{}(0.5)", s.name)),
                );
                Err(ModelError::new(
                    file,
                    key,
                    unknown("spike source (a cell name or `sec(x)`)", text, &known),
                ))
            }
        }
    }

    fn pointer_owner(&self, file: &Path, key: &str, text: &str) -> Result<Target, ModelError> {
        if let Some(&t) = self.named.get(text) {
            return Ok(t);
        }
        if let Some(close) = text.find(')')
            && let Some(mech) = text[close + 1..].strip_prefix('.')
        {
            let (si, _) = locate(file, key, &text[..=close], &self.cable)?;
            let loc = parse_location(&text[..=close])
                .and_then(Result::ok)
                .map(|l| l.x)
                .unwrap_or(0.5);
            let node = self.cable.sections[si].segment_node(loc);
            return self
                .density_instance(si, node, mech)
                .map_err(|e| ModelError::new(file, key, e));
        }
        let known: Vec<String> = self.named.keys().cloned().collect();
        Err(ModelError::new(
            file,
            key,
            unknown(
                "pointer owner (a point process name or `sec(x).mech`)",
                text,
                &known,
            ),
        ))
    }

    fn density_instance(&self, section: usize, node: u32, mech: &str) -> Result<Target, String> {
        let here: Vec<String> = self
            .mechs
            .iter()
            .filter(|s| s.kind() == MechanismKind::Density && s.node_index.contains(&node))
            .map(|s| s.name().to_string())
            .collect();
        for (m, set) in self.mechs.iter().enumerate() {
            if set.name() == mech
                && set.kind() == MechanismKind::Density
                && let Some(i) = set.node_index.iter().position(|&n| n == node)
            {
                return Ok(Target {
                    mech: m as u32,
                    instance: i as u32,
                });
            }
        }
        Err(format!(
            "{} in section `{}`",
            unknown("mechanism", mech, &here),
            self.cable.sections[section].name
        ))
    }

    /// Resolves a reference (`t`, `soma(0.5).v`, `soma(0.5).hh.m`, `soma(0.5).ina`, `stim.i`, or a
    /// global `usetable_hh`); the error lists what exists and suggests the closest.
    pub fn resolve(&self, reference: &str) -> Result<VarRef, String> {
        let r = reference.trim();
        if r == "t" {
            return Ok(VarRef::Time);
        }
        if let Some(close) = r.find(')') {
            let loc_text = &r[..=close];
            let rest = r[close + 1..].strip_prefix('.').ok_or_else(|| {
                format!("expected `{loc_text}.<variable>` (e.g. `{loc_text}.v`), got `{r}`")
            })?;
            let loc = match parse_location(loc_text) {
                Some(Ok(l)) => l,
                Some(Err(e)) => return Err(e),
                None => return Err(format!("expected `section(x)` before `.{rest}` in `{r}`")),
            };
            let Some(si) = self.cable.section_named(&loc.section) else {
                let names: Vec<String> =
                    self.cable.sections.iter().map(|s| s.name.clone()).collect();
                return Err(unknown("section", &loc.section, &names));
            };
            let sec = &self.cable.sections[si];
            if rest == "v" {
                return Ok(VarRef::V(sec.node_at(loc.x)));
            }
            let seg = sec.segment_node(loc.x);
            if let Some((mech, var)) = rest.split_once('.') {
                let target = self.density_instance(si, seg, mech)?;
                return self.column_ref(target, var);
            }
            // An ion variable at this place, or NEURON's `var_mech` spelling.
            for node in [sec.node_at(loc.x), seg] {
                for (ii, ion) in self.ions.iter().enumerate() {
                    for f in [IonField::E, IonField::Ci, IonField::Co, IonField::I] {
                        if ion.field_name(f) == rest
                            && let Some(&entry) = ion.entry_of_node.get(&node)
                        {
                            return Ok(VarRef::Ion {
                                ion: ii as u32,
                                entry,
                                field: f,
                            });
                        }
                    }
                }
            }
            // `Lslope_stretch_receptor`: the mechanism's name may hold underscores too
            for (i, _) in rest.match_indices('_') {
                let (var, mech) = (&rest[..i], &rest[i + 1..]);
                if let Ok(target) = self.density_instance(si, seg, mech) {
                    return self.column_ref(target, var);
                }
            }
            let mut known = vec!["v".to_string()];
            for set in &self.mechs {
                if set.kind() == MechanismKind::Density && set.node_index.contains(&seg) {
                    for c in set
                        .exe
                        .ir()
                        .columns
                        .iter()
                        .filter(|c| c.range && c.class != VarClass::Internal)
                    {
                        known.push(format!("{}.{}", set.name(), c.name));
                    }
                }
            }
            for ion in &self.ions {
                if ion.entry_of_node.contains_key(&seg) {
                    for f in [IonField::E, IonField::Ci, IonField::Co, IonField::I] {
                        known.push(ion.field_name(f));
                    }
                }
            }
            return Err(unknown(&format!("variable at {loc_text}"), rest, &known));
        }
        if let Some((name, var)) = r.split_once('.') {
            if let Some(&target) = self.named.get(name) {
                return self.column_ref(target, var);
            }
            let mut known: Vec<String> = self.named.keys().cloned().collect();
            known.extend(
                self.cable
                    .sections
                    .iter()
                    .map(|s| format!("{}(0.5)", s.name)),
            );
            return Err(unknown(
                "point process, artificial cell or location `sec(x)`",
                name,
                &known,
            ));
        }
        // A global, by NEURON's name.
        let mut known = vec!["t".to_string()];
        for (m, set) in self.mechs.iter().enumerate() {
            let ir = set.exe.ir();
            for (g, gl) in ir.globals.iter().enumerate() {
                if gl.class == VarClass::Internal {
                    continue;
                }
                let full = if gl.name.ends_with(&format!("_{}", ir.name)) {
                    gl.name.clone()
                } else {
                    format!("{}_{}", gl.name, ir.name)
                };
                if full == r {
                    return Ok(VarRef::Global {
                        mech: m as u32,
                        global: g as u32,
                    });
                }
                known.push(full);
            }
        }
        known.extend(self.named.keys().map(|n| format!("{n}.<variable>")));
        known.extend(
            self.cable
                .sections
                .iter()
                .map(|s| format!("{}(0.5).v", s.name)),
        );
        Err(unknown("variable", r, &known))
    }

    fn column_ref(&self, target: Target, var: &str) -> Result<VarRef, String> {
        let ir = self.mechs[target.mech as usize].exe.ir();
        let visible = |c: &crate::mech::ir::Column| c.class != VarClass::Internal;
        // an array's first element is the column of the array's name
        let name = var.strip_suffix("[0]").unwrap_or(var);
        let named = |c: &crate::mech::ir::Column| {
            visible(c) && (c.name == var || (c.name == name && c.array_len >= 1))
        };
        if let Some(c) = ir.columns.iter().position(named) {
            let len = ir.columns[c].array_len;
            if len > 1 && name == var {
                return Err(format!(
                    "`{var}` is an array of {len} elements in `{}`: name one, `{var}[0]` to `{var}[{}]`",
                    ir.name,
                    len - 1
                ));
            }
            return Ok(VarRef::Column {
                mech: target.mech,
                column: c as u32,
                instance: target.instance,
            });
        }
        if let Some(g) = ir
            .globals
            .iter()
            .position(|g| g.name == var && g.class != VarClass::Internal)
        {
            return Ok(VarRef::Global {
                mech: target.mech,
                global: g as u32,
            });
        }
        if ir.pointers.iter().any(|p| p.name == var) {
            return Err(format!(
                "`{var}` is a POINTER of `{}`: it has no value of its own; name the variable it points to (its [[pointer]] target)",
                ir.name
            ));
        }
        let known: Vec<String> = ir
            .columns
            .iter()
            .filter(|c| visible(c))
            .map(|c| c.name.clone())
            .collect();
        Err(unknown(&format!("variable of `{}`", ir.name), var, &known))
    }
}

/// `sec(x)` → (section index, node) for a point process or a voltage.
fn locate(file: &Path, key: &str, text: &str, cable: &Cable) -> Result<(usize, u32), ModelError> {
    let loc = match parse_location(text) {
        Some(Ok(l)) => l,
        Some(Err(e)) => return Err(ModelError::new(file, key, e)),
        None => {
            return Err(ModelError::new(
                file,
                key,
                format!("expected `section(x)`, e.g. `soma(0.5)`, got `{text}`"),
            ));
        }
    };
    let Some(si) = cable.section_named(&loc.section) else {
        let names: Vec<String> = cable.sections.iter().map(|s| s.name.clone()).collect();
        return Err(ModelError::new(
            file,
            key,
            unknown("section", &loc.section, &names),
        ));
    };
    Ok((si, cable.sections[si].node_at(loc.x)))
}

/// NEURON 9's type numbers of its built-in mechanisms (`MechanismType.internal_type()`), which fix
/// the order it runs them in.
fn neuron_type_order(name: &str) -> Option<u32> {
    const BUILTIN: [(&str, u32); 16] = [
        ("pas", 4),
        ("IClamp", 7),
        ("AlphaSynapse", 8),
        ("ExpSyn", 9),
        ("Exp2Syn", 10),
        ("SEClamp", 11),
        ("VClamp", 12),
        ("OClamp", 13),
        ("APCount", 14),
        ("hh", 17),
        ("NetStim", 18),
        ("IntFire1", 19),
        ("IntFire2", 20),
        ("IntFire4", 21),
        ("PointProcessMark", 22),
        ("PatternStim", 23),
    ];
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, r)| *r)
}

fn kind_name(k: MechanismKind) -> &'static str {
    match k {
        MechanismKind::Density => "a density mechanism (SUFFIX; goes under [section.insert])",
        MechanismKind::PointProcess => "a point process (POINT_PROCESS; goes under [[point]])",
        MechanismKind::ArtificialCell => {
            "an artificial cell (ARTIFICIAL_CELL; goes under [[artificial]])"
        }
    }
}

impl Library {
    /// Whether the library has a mechanism of this name.
    pub fn contains(&self, name: &str) -> bool {
        self.names().any(|n| n == name)
    }
}

/// A mechanism whose solve NEURON extrapolates under secondorder (derivimplicit, KINETIC, euler,
/// runge) gives NEURON's numbers only when it was lowered for the simulation's secondorder
/// (`LowerOptions::second_order`). The .mod files a model names are compiled so; a mechanism handed
/// in already compiled (`BuildOptions::library`) may not have been.
fn second_order_matches(sets: &[MechSet], second_order: bool) -> Result<(), String> {
    let used = sets.iter().filter(|set| set.count > 0);
    let Some((name, how)) = used
        .filter_map(|set| {
            let ir = set.exe.ir();
            let how = ir.second_order_extrapolated_by.clone()?;
            (ir.second_order_extrapolation != second_order).then(|| (ir.name.clone(), how))
        })
        .next()
    else {
        return Ok(());
    };
    let (compiled, wanted) = if second_order { ("0", "2") } else { ("2", "0") };
    Err(format!(
        "mechanism `{name}` ({how}) was compiled for secondorder = {compiled}, but the model runs with secondorder = {wanted}: under secondorder NEURON follows that solve with an extrapolation of the states, so the mechanism must be compiled for the model's secondorder"
    ))
}

/// What a point process needs of a segment that the zero-area node at a section's end lacks: an
/// ion (NEURON has no ion variables there) or the diameter.
fn needs_a_segment(ir: &crate::mech::ir::Mechanism) -> Option<String> {
    use crate::mech::ir::{NodeField, Place};
    if let Some(u) = ir.ions.first() {
        return Some(format!("uses the ion {}", u.ion));
    }
    ir.uses_place(&Place::Node(NodeField::Diam))
        .then(|| "reads diam".to_string())
}

/// The values a model-file parameter `name` (of mechanism `mech`; `array_len` 0 for a scalar)
/// gives one instance's column or a global: an array's elements from a list as long as the array
/// (the same in every segment); otherwise one number, from a list of one per segment for the
/// instance in segment `j` of `nseg` (`segment`), or the number itself.
fn parameter_values(
    value: &NumberOrList,
    name: &str,
    array_len: u32,
    mech: &str,
    segment: Option<(usize, u32)>,
) -> Result<Vec<f64>, String> {
    // 0 for a scalar; an array of one is still an array (`obj.a[0]` in NEURON)
    let len = array_len as usize;
    match (value, segment) {
        (NumberOrList::List(list), _) if len > 0 && list.len() == len => Ok(list.clone()),
        _ if len > 0 => Err(format!(
            "`{name}` is an array of {len} in `{mech}`: expected a list of {len} numbers (its \
             elements{}), got {}",
            if segment.is_some() {
                ", the same in every segment"
            } else {
                ""
            },
            match value {
                NumberOrList::Number(v) => format!("the number {v}"),
                NumberOrList::List(l) => format!("{} numbers", l.len()),
            }
        )),
        (NumberOrList::Number(v), _) => Ok(vec![*v]),
        (NumberOrList::List(_), Some((j, nseg))) => Ok(vec![value.per_segment(nseg)?[j]]),
        (NumberOrList::List(l), None) => Err(format!(
            "`{name}` of `{mech}` is one number, got a list of {}",
            l.len()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::declared_names;

    #[test]
    fn declared_names_skip_comments() {
        let text = "COMMENT\nSUFFIX fake\nENDCOMMENT\n: POINT_PROCESS alsofake\nNEURON {\n  POINT_PROCESS KimForce\n  POINTER a\n}\n";
        assert_eq!(declared_names(text), vec!["KimForce".to_string()]);
        assert_eq!(
            declared_names("NEURON { SUFFIX nothing }"),
            Vec::<String>::new()
        );
        assert_eq!(
            declared_names("NEURON { SUFFIX hh : the squid\n}"),
            vec!["hh".to_string()]
        );
    }
}

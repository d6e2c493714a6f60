//! The front end: parse + check over the .mod corpus (NEURON 9.0.2's own files in target/neuron-mods,
//! fetched by scripts/fetch-neuron-mods.sh, plus mechanisms/ and models/**), in files/s and MB/s.
//! For scale, NEURON's translator nocmodl runs on the same files; it also writes C++ and starts a
//! process per file, so its ratio is context, not a like-for-like target.

use super::timing::{interleave, time};
use super::{Options, Row, seconds};
use crate::nmodl::bench::bench_frontend;
use crate::nmodl::check::{CheckOptions, check};
use crate::nmodl::parse::{ParseOptions, parse};
use crate::nmodl::source::SourceMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Every .mod file under `dir`, recursively, sorted.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|x| x == "mod") {
            out.push(p);
        }
    }
}

/// The corpus: target/neuron-mods, mechanisms/, models/.
pub fn corpus(opts: &Options) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for dir in ["target/neuron-mods", "mechanisms", "models"] {
        let mut found = Vec::new();
        walk(&opts.path(dir), &mut found);
        found.sort();
        files.extend(found);
    }
    files
}

/// How many of the files parse and check without errors (as `sinew check` would accept them).
pub fn accepted(files: &[(PathBuf, String)]) -> usize {
    files
        .iter()
        .filter(|(path, text)| {
            let mut sources = SourceMap::new();
            let id = sources.add(path.clone(), text.clone());
            let Ok(module) = parse(&mut sources, id, &ParseOptions::default()) else {
                return false;
            };
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            let options = CheckOptions {
                default_name: stem,
                ..Default::default()
            };
            !check(&sources, &module, &options).has_errors()
        })
        .count()
}

fn nocmodl(opts: &Options) -> Option<PathBuf> {
    let venv = opts.python.parent()?.parent()?;
    let lib = std::fs::read_dir(venv.join("lib")).ok()?;
    for e in lib.flatten() {
        let candidate = e.path().join("site-packages/neuron/.data/bin/nocmodl");
        if candidate.exists() {
            return Some(candidate);
        }
    }
    None
}

/// Seconds of nocmodl translating every file (one process each), and how many it accepted.
fn time_nocmodl(
    nocmodl: &Path,
    files: &[(PathBuf, String)],
    out: &Path,
) -> Result<(f64, usize), String> {
    let (accepted, s) = time(|| {
        let mut accepted = 0;
        for (path, _) in files {
            let status = Command::new(nocmodl)
                .arg("-o")
                .arg(out)
                .arg(path)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status();
            match status {
                Ok(st) if st.success() => accepted += 1,
                Ok(_) => {}
                Err(e) => return Err(format!("cannot run {}: {e}", nocmodl.display())),
            }
        }
        Ok(accepted)
    });
    Ok((s, accepted?))
}

pub fn run(opts: &Options) -> Result<Vec<Row>, String> {
    let mut paths = corpus(opts);
    if paths.is_empty() {
        return Err("no .mod files found (run scripts/fetch-neuron-mods.sh for NEURON's)".into());
    }
    if opts.quick {
        paths.truncate(12);
    }
    let from_neuron = paths
        .iter()
        .filter(|p| p.to_string_lossy().contains("neuron-mods"))
        .count();
    let files: Vec<(PathBuf, String)> = paths
        .iter()
        .filter_map(|p| std::fs::read_to_string(p).ok().map(|t| (p.clone(), t)))
        .collect();
    let reps = opts.reps(5, 1);
    let mb = files.iter().map(|(_, t)| t.len()).sum::<usize>() as f64 / 1e6;
    let n = files.len() as f64;
    let ok = accepted(&files);
    let corpus_note = format!(
        "{} files ({from_neuron} from NEURON 9.0.2's wheel), {mb:.3} MB",
        files.len()
    );
    // sinew's side is the checker's own measurement: each call repeats the pass for ≥ 0.2 s and
    // reports the mean per pass
    let sinew_side = || Ok(bench_frontend(&paths).seconds);
    let rate = |s: f64| format!("{:.0} files/s, {:.2} MB/s ({})", n / s, mb / s, seconds(s));
    let Some(nocmodl) = nocmodl(opts) else {
        let mut samples = Vec::new();
        for _ in 0..reps {
            samples.push(sinew_side()?);
        }
        return Ok(vec![
            Row::new("frontend", "parse + check, whole corpus")
                .sinew(rate(super::median(&samples)))
                .note(format!(
                    "{corpus_note}; accepted {ok}; nocmodl not found next to --python"
                )),
        ]);
    };
    let out_dir = std::env::temp_dir().join(format!("sinew-bench-nocmodl-{}", std::process::id()));
    std::fs::create_dir_all(&out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let mut peer_accepted = 0;
    let paired = interleave(reps, usize::from(!opts.quick), sinew_side, || {
        let (s, a) = time_nocmodl(&nocmodl, &files, &out_dir)?;
        peer_accepted = a;
        Ok(s)
    });
    let _ = std::fs::remove_dir_all(&out_dir);
    let paired = paired?;
    let (s, p) = (paired.median_a(), paired.median_b());
    Ok(vec![
        Row::new("frontend", "parse + check, whole corpus")
            .sinew(rate(s))
            .peer(format!("nocmodl {}", rate(p)))
            .ratio(p / s, "nocmodl/sinew")
            .note(format!(
                "{corpus_note}; accepted: sinew {ok}, nocmodl {peer_accepted}; nocmodl also writes C++ and is one process per file; median of {reps}"
            )),
    ])
}

//! Real-world corpus report: how many .mod files NEURON's nocmodl accepts, how many use VERBATIM, and
//! how many sinew compiles (parse → check → lower → JIT), with the failures grouped by error message.
//! With `--check` it compares `sinew check` (parse + check only) with nocmodl instead: agree-accept,
//! agree-reject, false-reject (with sinew's first error), false-accept (with nocmodl's message), panics.
//!
//! ```text
//! cargo run --release --example corpus_report -- [DIR ...] [--list] [--check]
//! ```
//! Default folders: `target/realworld/src` and `target/neuron-mods` (see scripts/realworld-corpus.md
//! for how they are filled), plus `target/realworld/src2` with `--check` (docs/diagnostics.md). Every file is compiled inside `catch_unwind` on a thread with a large
//! stack, so a panic is reported as a failure of its own kind instead of ending the run. nocmodl runs
//! in a temporary folder holding a copy of the file's folder (INCLUDEd files resolve as for NEURON);
//! its verdicts are cached in `target/realworld/nocmodl-cache.tsv` by content hash.

use sinew::mech::compile::load_mechanism;
use sinew::nmodl::diag::render;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;

const NOCMODL: &str = ".venv/lib/python3.11/site-packages/neuron/.data/bin/nocmodl";
const CACHE: &str = "target/realworld/nocmodl-cache.tsv";
/// `--check` mode's cache: content hash, verdict (1 = translated without error), nocmodl's error line.
const VERDICTS: &str = "target/realworld/nocmodl-verdicts.tsv";

fn mod_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            mod_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "mod") {
            out.push(p);
        }
    }
}

fn content_hash(text: &str) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    text.hash(&mut h);
    h.finish()
}

/// Whether the file has a VERBATIM block outside comments (`:` lines and COMMENT … ENDCOMMENT).
fn has_verbatim(text: &str) -> bool {
    let mut in_comment = false;
    for line in text.lines() {
        let t = line.trim_start();
        if in_comment {
            if t.starts_with("ENDCOMMENT") {
                in_comment = false;
            }
            continue;
        }
        if t.starts_with("COMMENT") {
            in_comment = true;
            continue;
        }
        let code = t.split(':').next().unwrap_or("");
        if code.split_whitespace().any(|w| w == "VERBATIM") {
            return true;
        }
    }
    false
}

/// nocmodl's verdict: the file and its folder's other text files copied to a fresh temp folder.
fn nocmodl_accepts(path: &Path) -> bool {
    let Ok(tmp) = tempfile::tempdir() else {
        return false;
    };
    if let Some(dir) = path.parent()
        && let Ok(entries) = std::fs::read_dir(dir)
    {
        for e in entries.flatten() {
            let p = e.path();
            if p.is_file() && p.metadata().map(|m| m.len() < 1 << 20).unwrap_or(false) {
                let _ = std::fs::copy(&p, tmp.path().join(e.file_name()));
            }
        }
    }
    let name = path.file_name().unwrap();
    Command::new(Path::new(env!("CARGO_MANIFEST_DIR")).join(NOCMODL))
        .arg(name)
        .current_dir(tmp.path())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// nocmodl's verdict with its first error line: accepted only when it exits 0 and prints no `Error`.
/// Runs like [`nocmodl_accepts`], in a temp copy of the file's folder.
fn nocmodl_verdict(path: &Path) -> (bool, String) {
    let Ok(tmp) = tempfile::tempdir() else {
        return (false, "(no temp folder)".into());
    };
    if let Some(dir) = path.parent()
        && let Ok(entries) = std::fs::read_dir(dir)
    {
        for e in entries.flatten() {
            let p = e.path();
            if p.is_file() && p.metadata().map(|m| m.len() < 1 << 20).unwrap_or(false) {
                let _ = std::fs::copy(&p, tmp.path().join(e.file_name()));
            }
        }
    }
    let name = path.file_name().unwrap();
    let output = Command::new(Path::new(env!("CARGO_MANIFEST_DIR")).join(NOCMODL))
        .arg(name)
        .current_dir(tmp.path())
        .output();
    let Ok(output) = output else {
        return (false, "(nocmodl did not run)".into());
    };
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    let error = text
        .lines()
        .find(|l| l.contains("Error") || l.contains("error:"))
        .map(|l| l.trim().replace('\t', " "));
    match (output.status.success(), error) {
        (true, None) => (true, String::new()),
        (_, Some(e)) => (false, e),
        (false, None) => (false, format!("exit status {}", output.status)),
    }
}

/// What `sinew check` says of one file: `Ok(None)` valid, `Ok(Some(first error))`, `Err(panic)`.
fn sinew_check(path: &Path) -> Result<Option<String>, String> {
    let path = path.to_path_buf();
    let worker = std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(move || {
            std::panic::catch_unwind(|| match sinew::cli::check::check_file(&path, false) {
                Ok(report) => report.diagnostics.iter().find(|d| d.is_error()).map(|d| {
                    let line = d.labels.first().map_or(0, |l| {
                        let file = report.sources.file(l.span.file);
                        file.line_col(l.span.start as usize).0
                    });
                    format!("[{}] line {line}: {}", d.code, d.message)
                }),
                Err(msg) => Some(format!("(I/O) {msg}")),
            })
        })
        .expect("spawning the check thread");
    match worker.join() {
        Ok(Ok(o)) => Ok(o),
        Ok(Err(p)) | Err(p) => Err(p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "(non-string panic)".into())),
    }
}

/// `--check`: `sinew check` against nocmodl over every distinct file.
fn check_mode(root: &Path, files: &[PathBuf], list: bool) {
    let cache_path = root.join(VERDICTS);
    let mut cache: HashMap<u64, (bool, String)> = std::fs::read_to_string(&cache_path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            let mut parts = l.splitn(3, '\t');
            let h = parts.next()?.parse().ok()?;
            let v = parts.next()? == "1";
            Some((h, (v, parts.next().unwrap_or("").to_string())))
        })
        .collect();
    let mut seen = HashSet::new();
    let (mut total, mut agree_accept, mut agree_reject) = (0usize, 0usize, 0usize);
    let (mut false_reject, mut false_accept, mut panics) = (vec![], vec![], vec![]);
    let mut agree_reject_list = vec![];
    for path in files {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue;
        };
        let hash = content_hash(&text);
        if !seen.insert(hash) {
            continue;
        }
        total += 1;
        let (ok_nocmodl, why) = cache
            .entry(hash)
            .or_insert_with(|| nocmodl_verdict(path))
            .clone();
        let shown = path
            .strip_prefix(root)
            .unwrap_or(path)
            .display()
            .to_string();
        match (sinew_check(path), ok_nocmodl) {
            (Err(p), _) => panics.push(format!("{shown}: {p}")),
            (Ok(None), true) => agree_accept += 1,
            (Ok(Some(e)), false) => {
                agree_reject += 1;
                agree_reject_list.push(format!(
                    "{shown}\n        sinew:   {e}\n        nocmodl: {why}"
                ));
            }
            (Ok(Some(e)), true) => false_reject.push(format!("{shown}\n        {e}")),
            (Ok(None), false) => false_accept.push(format!("{shown}\n        nocmodl: {why}")),
        }
    }
    let text: String = cache
        .iter()
        .map(|(h, (v, m))| format!("{h}\t{}\t{m}\n", *v as u8))
        .collect();
    let _ = std::fs::write(&cache_path, text);
    let accepted = agree_accept + false_reject.len();
    println!("files (distinct contents): {total}");
    println!("nocmodl accepts:           {accepted}");
    println!(
        "agree-accept:              {agree_accept} ({:.1}% of nocmodl-accepted)",
        100.0 * agree_accept as f64 / accepted.max(1) as f64
    );
    println!("agree-reject:              {agree_reject}");
    println!("false-reject:              {}", false_reject.len());
    for f in &false_reject {
        println!("  {f}");
    }
    println!("false-accept:              {}", false_accept.len());
    for f in &false_accept {
        println!("  {f}");
    }
    println!("panics:                    {}", panics.len());
    for p in &panics {
        println!("  PANIC {p}");
    }
    if list {
        println!("\nagree-reject:");
        for f in &agree_reject_list {
            println!("  {f}");
        }
    }
}

enum Outcome {
    Compiled,
    Failed(String),
    Panicked(String),
}

/// The first error, with the names in backticks elided so that equal problems group together.
fn group_key(code: &str, message: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for ch in message.chars() {
        if ch == '`' {
            if !inside {
                out.push_str("`…`");
            }
            inside = !inside;
        } else if !inside {
            out.push(ch);
        }
    }
    format!("[{code}] {out}")
}

fn compile(path: &Path) -> Outcome {
    let path = path.to_path_buf();
    let worker = std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(move || {
            std::panic::catch_unwind(|| match load_mechanism(&path, &[]) {
                Ok(l) => {
                    match sinew::jit::compile(&l.mechanism, &sinew::jit::JitOptions::default()) {
                        Ok(_) => Outcome::Compiled,
                        Err(e) => Outcome::Failed(format!("[jit] {e}")),
                    }
                }
                Err(f) => {
                    let first = f.diagnostics.iter().find(|d| d.is_error());
                    Outcome::Failed(match first {
                        Some(d) => group_key(d.code, &d.message),
                        None => "(failed without an error diagnostic)".into(),
                    })
                }
            })
        })
        .expect("spawning the compile thread");
    match worker.join() {
        Ok(Ok(o)) => o,
        Ok(Err(p)) | Err(p) => Outcome::Panicked(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "(non-string panic)".into()),
        ),
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let args: Vec<String> = std::env::args().skip(1).collect();
    let list = args.iter().any(|a| a == "--list");
    if args.iter().any(|a| a == "--show") {
        // Print every diagnostic of the named files (for working down the failure list).
        for f in args.iter().filter(|a| !a.starts_with("--")) {
            match load_mechanism(Path::new(f), &[]) {
                Ok(l) => println!("{f}: ok\n{}", render(&l.sources, &l.diagnostics, false)),
                Err(e) => println!("{}", render(&e.sources, &e.diagnostics, false)),
            }
        }
        return;
    }
    let mut dirs: Vec<PathBuf> = args
        .iter()
        .filter(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .collect();
    if dirs.is_empty() {
        dirs = vec![
            root.join("target/realworld/src"),
            root.join("target/neuron-mods"),
        ];
    }
    let mut files = vec![];
    for d in &dirs {
        mod_files(d, &mut files);
    }
    std::panic::set_hook(Box::new(|_| {}));
    let check = args.iter().any(|a| a == "--check");
    if check && args.iter().all(|a| a.starts_with("--")) {
        // The check calibration also reads the extra packages listed in docs/diagnostics.md.
        mod_files(&root.join("target/realworld/src2"), &mut files);
    }
    if check {
        check_mode(root, &files, list);
        return;
    }

    let cache_path = root.join(CACHE);
    let mut cache: HashMap<u64, bool> = std::fs::read_to_string(&cache_path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            let (h, v) = l.split_once('\t')?;
            Some((h.parse().ok()?, v == "1"))
        })
        .collect();

    let mut seen = HashSet::new();
    let (mut total, mut accepted, mut verbatim, mut target, mut target_ok) = (0, 0, 0, 0, 0);
    let mut other_ok = vec![];
    let mut groups: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut panics = vec![];
    for path in &files {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue;
        };
        let hash = content_hash(&text);
        if !seen.insert(hash) {
            continue;
        }
        total += 1;
        let ok_nocmodl = *cache.entry(hash).or_insert_with(|| nocmodl_accepts(path));
        let verb = has_verbatim(&text);
        accepted += ok_nocmodl as usize;
        verbatim += verb as usize;
        let is_target = ok_nocmodl && !verb;
        target += is_target as usize;
        let shown = path
            .strip_prefix(root)
            .unwrap_or(path)
            .display()
            .to_string();
        match compile(path) {
            Outcome::Compiled => {
                if is_target {
                    target_ok += 1
                } else {
                    let why = if ok_nocmodl {
                        "has VERBATIM"
                    } else {
                        "nocmodl rejects"
                    };
                    other_ok.push(format!("{shown} ({why})"));
                }
            }
            Outcome::Failed(key) => {
                let tag = if is_target {
                    ""
                } else {
                    " (not in target set)"
                };
                groups.entry(key).or_default().push(format!("{shown}{tag}"));
            }
            Outcome::Panicked(msg) => panics.push(format!("{shown}: {msg}")),
        }
    }
    let text: String = cache
        .iter()
        .map(|(h, v)| format!("{h}\t{}\n", *v as u8))
        .collect();
    let _ = std::fs::write(&cache_path, text);

    println!("files (distinct contents):          {total}");
    println!("nocmodl accepts:                    {accepted}");
    println!("have VERBATIM:                      {verbatim}");
    println!("target set (nocmodl ok, no VERBATIM): {target}");
    println!(
        "sinew compiles (lower + JIT), target: {target_ok} ({:.1}%)",
        100.0 * target_ok as f64 / target.max(1) as f64
    );
    println!("sinew compiles, outside target:     {}", other_ok.len());
    for p in &other_ok {
        println!("  {p}");
    }
    println!("panics:                             {}", panics.len());
    for p in &panics {
        println!("  PANIC {p}");
    }
    let mut by_count: Vec<(&String, &Vec<String>)> = groups.iter().collect();
    by_count.sort_by_key(|(k, v)| (std::cmp::Reverse(v.len()), (*k).clone()));
    println!("\nfailures by first error:");
    for (key, paths) in by_count {
        let in_target = paths.iter().filter(|p| !p.ends_with("target set)")).count();
        println!("{:4} ({in_target} in target)  {key}", paths.len());
        if list {
            for p in paths {
                println!("        {p}");
            }
        }
    }
}

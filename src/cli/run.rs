//! `sinew run MODEL --out DIR`: a folder with model.toml (and link.toml for a MuJoCo body, handed to
//! `crate::body`), or a model file (`--link FILE` couples any model file to a body).

use crate::out;
use crate::sim::{Backend, SimOptions, Simulation};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct RunArgs {
    /// A model folder (model.toml, and link.toml for a body) or a model file (model.toml, or any
    /// other .toml file such as a variant of it).
    pub model: PathBuf,
    /// The linking file that couples the model to a MuJoCo body (default: link.toml beside the
    /// model when the model is a folder or a file named model.toml; a model file of another name
    /// is linked only with this option).
    #[arg(long, value_name = "FILE")]
    pub link: Option<PathBuf>,
    /// Output folder for traces.csv, traces.npy, spikes.csv, summary.json and figure.svg/.png
    /// (created if needed; earlier outputs in it are replaced, with a note; a run that would replace
    /// one of the model's input files there is refused).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Run the mechanisms with the reference interpreter instead of the JIT.
    #[arg(long)]
    pub interp: bool,
    /// Stop time in ms (overrides the model file's tstop). A run whose traces would not fit in the
    /// memory available is refused before it starts, and one whose traces.csv would exceed 1 GB
    /// gets a note with the estimate (docs/outputs.md).
    #[arg(long)]
    pub tstop: Option<f64>,
    /// No progress bar, timing line or notes (warnings and the note on large outputs are still
    /// shown).
    #[arg(long, short)]
    pub quiet: bool,
    /// With a MuJoCo body: 2 runs the neural side on a thread of its own while MuJoCo steps, 1 keeps
    /// both on one thread; the numbers are the same. Overrides link.toml's `[coupling] threads`
    /// (default: 2 when the machine has more than one CPU).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub threads: Option<u8>,
}

pub fn run(args: RunArgs) -> ExitCode {
    match run_model(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
    }
}

fn run_model(args: &RunArgs) -> Result<(), String> {
    let (dir, file) = if args.model.is_dir() {
        (args.model.clone(), args.model.join("model.toml"))
    } else {
        (
            args.model.parent().unwrap_or(Path::new(".")).to_path_buf(),
            args.model.clone(),
        )
    };
    if !file.is_file() {
        return Err(format!(
            "`{}` not found (expected a model folder with model.toml, or a model file)",
            file.display()
        ));
    }
    if is_xml(&file) {
        return Err(format!(
            "{} is an MJCF file: sinew run takes a model folder or a model.toml; name the MJCF in link.toml's `mjcf`",
            file.display()
        ));
    }
    let options = SimOptions {
        backend: if args.interp {
            Backend::Interp
        } else {
            Backend::Jit
        },
        ..SimOptions::default()
    };
    let build_start = Instant::now();
    let mut sim = Simulation::from_model_file_with(&file, options).map_err(|e| e.to_string())?;
    let build_s = build_start.elapsed().as_secs_f64();
    if let Some(t) = args.tstop {
        sim.set_tstop(t);
    }
    // the stop time's key, for errors about it: `--tstop 1e7`, or model.toml's with its place
    let tstop_error =
        |message: &str| crate::sim::model::stop_time_error(&file, args.tstop, message);
    if sim.tstop().is_nan() || sim.tstop() <= 0.0 || sim.tstop().is_infinite() {
        return Err(tstop_error(match args.tstop {
            Some(_) => "expected a finite stop time > 0 ms",
            None => "expected a finite stop time > 0 ms (or pass --tstop)",
        }));
    }
    if let Some(why) = crate::sim::model::shorter_than_one_step(sim.tstop(), sim.dt()) {
        return Err(tstop_error(&why));
    }
    let link = linking_file(args, &dir, &file)?;
    let key = if args.tstop.is_some() {
        "--tstop"
    } else {
        "simulation.tstop"
    };
    // the traces are kept in memory until the end: a run whose traces cannot fit is refused now
    // (a linked run is checked once its body's columns are known, in body::cosim)
    if link.is_none() {
        let (every, recordings) = (sim.recorder.every, sim.recorder.names.len());
        let estimate = |steps| out::limits::Estimate::of_run(steps, every, recordings);
        out::limits::check_run_size(sim.tstop() / sim.dt(), estimate, args.tstop.is_some())
            .map_err(|e| tstop_error(&e))?;
    }
    // before the run, not after it: a long run must not end in "cannot create output folder"
    out::atomic::check_output_folder(&args.out).map_err(|e| format!("--out: {e}"))?;
    check_not_an_input(&args.out, &file, link.as_deref())?;
    let stale = out::atomic::remove_stale_temporaries(&args.out);
    if !stale.is_empty() && !args.quiet {
        eprintln!(
            "note: removed {} temporary file{} left in {} by an earlier run that was killed",
            stale.len(),
            if stale.len() == 1 { "" } else { "s" },
            args.out.display()
        );
    }
    let earlier = out::atomic::existing_outputs(&args.out, &out::RUN_FILES);
    if !earlier.is_empty() && !args.quiet {
        eprintln!(
            "note: replacing the outputs of an earlier run in {} ({})",
            args.out.display(),
            earlier.join(", ")
        );
    }
    if let Some(link) = link {
        let opts = crate::body::RunOptions {
            quiet: args.quiet,
            tstop: args.tstop,
            figure: sim.figure_spec(),
            threads: args.threads.map(usize::from),
        };
        // the loop reports its own time split
        sim.set_kernel_timing(false);
        crate::body::cosim::run_linked_with(&mut sim, &file, &link, Some(&args.out), &opts)
            .map_err(|e| e.to_string())?;
        return Ok(());
    }
    out::interrupt::install();
    let start = Instant::now();
    sim.finitialize().map_err(|e| e.to_string())?;
    let total = (sim.tstop() / sim.dt()).round() as u64;
    let progress = out::progress::Progress::new(total, args.quiet);
    let mut done = 0u64;
    while sim.t() < sim.tstop() - 0.5 * sim.dt() {
        if out::interrupt::requested() {
            progress.finish();
            return Err(format!(
                "{} at t = {} ms; no output was written",
                out::interrupt::what(),
                sim.t()
            ));
        }
        sim.step().map_err(|e| e.to_string())?;
        if let Some(why) = sim.recorder.out_of_memory() {
            progress.finish();
            return Err(format!(
                "{why}; {}; no output was written",
                out::limits::how_to_record_less(key)
            ));
        }
        done += 1;
        progress.update(done);
    }
    progress.finish();
    let wall_s = start.elapsed().as_secs_f64();
    let spike_counts: serde_json::Map<String, serde_json::Value> = sim
        .spike_records()
        .iter()
        .map(|r| (r.name.clone(), r.times.len().into()))
        .collect();
    let mut summary = serde_json::json!({
        "model": file.display().to_string(),
        "backend": if args.interp { "interp" } else { "jit" },
        "steps": done,
        "dt_ms": sim.dt(),
        "tstop_ms": sim.tstop(),
        "t_end_ms": sim.t(),
        "wall_s": wall_s,
        "build_s": build_s,
        "kernel_s": sim.time_in_kernels().as_secs_f64(),
        "events_delivered": sim.counters().events_delivered,
        "spike_counts": spike_counts,
    });
    let figure = sim.figure_spec();
    // moved out, not copied: a long recording is not held twice while the files are written
    let traces = sim.recorder.take_traces();
    if let Some(map) = summary.as_object_mut() {
        out::units::describe_columns(map, &traces.names, &out::units::of_recordings(&sim));
    }
    out::write_run(&args.out, &traces, &sim.spikes(), &summary, &figure).map_err(|e| {
        if e.kind() == std::io::ErrorKind::OutOfMemory {
            format!(
                "writing {}: {e}; no output was written; {}",
                args.out.display(),
                out::limits::how_to_record_less(key)
            )
        } else {
            format!("writing {}: {e}", args.out.display())
        }
    })?;
    if !args.quiet {
        eprintln!(
            "{} steps in {:.3} s ({:.3} s in kernels); wrote {}",
            done,
            wall_s,
            sim.time_in_kernels().as_secs_f64(),
            args.out.display()
        );
    }
    Ok(())
}

/// The linking file of the run, if any: `--link`, else link.toml beside a model.toml. A link.toml
/// beside a model file of another name is not used, with a note saying how to use it.
fn linking_file(args: &RunArgs, dir: &Path, file: &Path) -> Result<Option<PathBuf>, String> {
    if let Some(link) = &args.link {
        if link.is_dir() {
            return Err(format!(
                "--link {}: is a folder; name the linking file (link.toml) in it",
                link.display()
            ));
        }
        if !link.is_file() {
            return Err(format!("--link {}: no such file", link.display()));
        }
        if is_xml(link) {
            return Err(format!(
                "--link {}: is an MJCF file; --link takes a linking file (link.toml) whose `mjcf` names the MJCF",
                link.display()
            ));
        }
        return Ok(Some(link.clone()));
    }
    let beside = dir.join("link.toml");
    if !beside.is_file() {
        return Ok(None);
    }
    if file.file_name().is_some_and(|n| n == "model.toml") {
        return Ok(Some(beside));
    }
    if !args.quiet {
        eprintln!(
            "note: {} is not used: a link.toml beside a model file is used only for a file named model.toml; pass --link {} to couple {} to its body",
            beside.display(),
            beside.display(),
            file.display()
        );
    }
    Ok(None)
}

/// Whether `file` is an XML file (an MJCF model, say): named `.xml`, or starting with `<` after any
/// byte-order mark and white space.
fn is_xml(file: &Path) -> bool {
    if file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
    {
        return true;
    }
    let mut head = [0u8; 256];
    let n = std::fs::File::open(file)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    let head = &head[..n];
    let head = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    head.iter()
        .find(|b| !b.is_ascii_whitespace())
        .is_some_and(|&b| b == b'<')
}

/// Refuses an output folder in which a file of the run would replace one of the model's inputs:
/// the model file, the linking file, or a file that either of them (or an MJCF file the linking
/// file names) names in a quoted string, such as a function table's `csv = "traces.csv"`. Only
/// files that exist and have the name of an output are looked at.
fn check_not_an_input(out_dir: &Path, model: &Path, link: Option<&Path>) -> Result<(), String> {
    let in_the_way: Vec<(PathBuf, &str)> = (out::RUN_FILES.iter())
        .filter_map(|name| Some((out_dir.join(name).canonicalize().ok()?, *name)))
        .collect();
    if in_the_way.is_empty() {
        return Ok(());
    }
    let refuse = |name: &str, why: String| {
        Err(format!(
            "--out {}: the run would replace {name} there, which is {why}; choose another output folder",
            out_dir.display()
        ))
    };
    let mut files: Vec<PathBuf> = std::iter::once(model)
        .chain(link)
        .map(Path::to_path_buf)
        .collect();
    let mut k = 0;
    while k < files.len() {
        let file = files[k].clone();
        k += 1;
        let same = |p: &Path| p.canonicalize().ok();
        if let Some(me) = same(&file)
            && let Some((_, name)) = in_the_way.iter().find(|(p, _)| *p == me)
        {
            return refuse(name, format!("the model's input {}", file.display()));
        }
        let Ok(text) = std::fs::read_to_string(&file) else {
            continue;
        };
        let base = file.parent().unwrap_or(Path::new("."));
        for quoted in quoted_strings(&text) {
            let named = base.join(quoted);
            let Some(named_c) = same(&named) else {
                continue;
            };
            if let Some((_, name)) = in_the_way.iter().find(|(p, _)| *p == named_c) {
                return refuse(
                    name,
                    format!("named by {} as an input (\"{quoted}\")", file.display()),
                );
            }
            // an MJCF file the linking file names: its own files (textures, meshes) too
            let xml = named
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("xml"));
            if xml && files.len() < 16 && !files.iter().any(|f| same(f) == Some(named_c.clone())) {
                files.push(named);
            }
        }
    }
    Ok(())
}

/// The contents of the strings quoted with `"` or `'` in `text`, each on one line (no escapes are
/// read: only file names are looked for).
fn quoted_strings(text: &str) -> Vec<&str> {
    let mut found = Vec::new();
    for line in text.lines() {
        let mut rest = line;
        while let Some(open) = rest.find(['"', '\'']) {
            let quote = rest[open..].chars().next().unwrap_or('"');
            let after = &rest[open + 1..];
            let Some(close) = after.find(quote) else {
                break;
            };
            if close > 0 {
                found.push(&after[..close]);
            }
            rest = &after[close + 1..];
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_strings_are_found() {
        let text = "csv = \"t.csv\" # a\n<texture file='figure.png'/> x = \"\"\n\"open";
        assert_eq!(quoted_strings(text), ["t.csv", "figure.png"]);
    }
}

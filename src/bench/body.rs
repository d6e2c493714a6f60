//! Neuromechanics: the closed-loop model models/closedloop_cpg (CPG half-centre, muscles, stretch
//! receptors and the rat hind limb) for 10 000 ms = 400 000 steps of 0.025 ms, six ways, interleaved:
//!
//! 1. sinew in lockstep (one `mj_step` per neural step), the neural side on its own thread (the
//!    default on a machine with more than one CPU);
//! 2. sinew in lockstep on one thread (`[coupling] threads = 1`: the same numbers, for comparison);
//! 3. sinew multi-rate: MuJoCo every 10 neural steps with a 0.25 ms timestep (the same MJCF with its
//!    timestep changed, `[coupling] mujoco_every = 10`), two threads;
//! 4. MuJoCo alone: the same MJCF as MuJoCo compiles it, stepped 400 000 times with nothing else
//!    (the baseline of the target for 1.);
//! 5. MuJoCo alone as sinew loads it: the same, with collision detection and friction-loss
//!    constraints skipped because the leg's geoms cannot collide and nothing has friction loss, and
//!    the constraint stage skipped while the hip is clear of its limits (`Body::load`; the same
//!    numbers, see tests/body_mujoco.rs);
//! 6. the Python re-creation of the paper's loop, bench/peer/run_peer.py (NEURON 9.0.2 + MuJoCo 3.17.0).
//!
//! All six report loop time only (no start-up, no file output). The multi-rate run's hip angle is
//! compared with the lockstep run's: RMS difference as a fraction of the lockstep peak-to-peak range.

use super::timing::{Paired, interleave_many, time};
use super::{Options, Row, Target, median, seconds};
use crate::body::link::LinkFile;
use crate::body::{Body, NeuralSide, RunOptions, TimeSplit, cosim::cosimulate};
use crate::out::Traces;
use std::path::Path;
use std::process::Command;

const MODEL: &str = "models/closedloop_cpg";
/// Neural steps per MuJoCo step in the multi-rate run.
const EVERY: usize = 10;

/// The MJCF text with `<option timestep="…">` multiplied by `factor`.
pub fn scale_timestep(xml: &str, factor: f64) -> Result<String, String> {
    let option = xml
        .find("<option")
        .ok_or("the MJCF has no <option> element")?;
    let attr = "timestep=\"";
    let rel = xml[option..]
        .find(attr)
        .ok_or("the MJCF's <option> has no timestep attribute")?;
    let start = option + rel + attr.len();
    let end = start
        + xml[start..]
            .find('"')
            .ok_or("unterminated timestep attribute")?;
    let old: f64 = xml[start..end]
        .trim()
        .parse()
        .map_err(|_| format!("timestep \"{}\" is not a number", &xml[start..end]))?;
    Ok(format!(
        "{}{:e}{}",
        &xml[..start],
        old * factor,
        &xml[end..]
    ))
}

/// RMS of `a - b` over their common samples, divided by the peak-to-peak range of `a`.
pub fn rms_fraction_of_range(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return f64::NAN;
    }
    let ms = a
        .iter()
        .zip(b)
        .take(n)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        / n as f64;
    let (lo, hi) = a[..n]
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    ms.sqrt() / (hi - lo)
}

/// The hip joint's column: `hip`, or the only column whose name contains "hip".
fn hip_column(traces: &Traces) -> Result<&[f64], String> {
    if let Some(k) = traces.names.iter().position(|n| n == "hip") {
        return Ok(&traces.columns[k]);
    }
    let matches: Vec<usize> = traces
        .names
        .iter()
        .enumerate()
        .filter(|(_, n)| n.contains("hip"))
        .map(|(k, _)| k)
        .collect();
    match matches[..] {
        [k] => Ok(&traces.columns[k]),
        _ => Err(format!(
            "no single hip-angle recording among {:?}",
            traces.names
        )),
    }
}

/// "MuJoCo 0.9 s, neural 1.2 s, coupling 0.2 s" from the loop's own clock (on two threads also the
/// wait for the neural thread, and whether the run fell back to one thread).
fn split_text(s: &TimeSplit, steps: u64) -> String {
    if s.threads < 2 {
        return format!(
            "MuJoCo {}, neural {}, coupling {}",
            seconds(s.mujoco_s),
            seconds(s.neural_s),
            seconds(s.coupling_s)
        );
    }
    let fallback = if s.steps_on_two_threads < steps {
        format!(
            ", STALLED: the last {} steps ran on one thread",
            steps - s.steps_on_two_threads
        )
    } else {
        String::new()
    };
    format!(
        "MuJoCo {}, coupling {}, waiting for the neural thread {}; neural {} alongside{fallback}",
        seconds(s.mujoco_s),
        seconds(s.coupling_s),
        seconds(s.wait_s),
        seconds(s.neural_s)
    )
}

/// One co-simulation run: loop seconds and the traces.
struct Coupled<N: NeuralSide> {
    neural: N,
    body: Body,
    link: crate::body::Link<N::Var>,
    threads: usize,
}

impl<N: NeuralSide> Coupled<N> {
    fn new(model: &Path, neural: N, every: usize, threads: usize) -> Result<Coupled<N>, String> {
        let mut parsed = LinkFile::load(&model.join("link.toml")).map_err(|e| e.to_string())?;
        let mjcf = parsed.mjcf_path();
        let mut body = if every == 1 {
            Body::load(&mjcf).map_err(|e| e.to_string())?
        } else {
            let xml =
                std::fs::read_to_string(&mjcf).map_err(|e| format!("{}: {e}", mjcf.display()))?;
            let label = format!("{} (timestep × {every})", mjcf.display());
            Body::from_xml_string(&scale_timestep(&xml, every as f64)?, &label)
                .map_err(|e| e.to_string())?
        };
        // keep the place of the file's own mujoco_every (if any) for errors
        let span = (parsed.file.coupling.mujoco_every.as_ref()).map_or(0..0, |k| k.span());
        parsed.file.coupling.mujoco_every = Some(toml::Spanned::new(span, every));
        let link = parsed
            .resolve(&mut body, &neural)
            .map_err(|e| e.to_string())?;
        Ok(Coupled {
            neural,
            body,
            link,
            threads,
        })
    }

    fn run(&mut self, tstop: f64) -> Result<(f64, Traces, TimeSplit), String> {
        let opts = RunOptions {
            quiet: true,
            tstop: Some(tstop),
            threads: Some(self.threads),
            ..Default::default()
        };
        let r = cosimulate(&mut self.neural, &mut self.body, &self.link, &opts)
            .map_err(|e| e.to_string())?;
        Ok((r.summary.wall_s, r.traces, r.summary.time_split))
    }
}

/// Seconds of `mj_step` alone for `steps` steps of the model's MJCF.
fn mujoco_alone(body: &mut Body, steps: u64) -> f64 {
    body.reset();
    body.forward();
    let (_, s) = time(|| {
        for _ in 0..steps {
            body.step();
        }
    });
    s
}

/// Loop seconds of bench/peer/run_peer.py closedloop_cpg (its `timing.loop_wall_s`).
fn python_loop(opts: &Options, tstop: f64) -> Result<f64, String> {
    let script = opts.path("bench/peer/run_peer.py");
    let out = Command::new(&opts.python)
        .arg(&script)
        .arg("closedloop_cpg")
        .arg("--tstop")
        .arg(format!("{tstop}"))
        .env("NEURON_MODULE_OPTIONS", "-nogui")
        .output()
        .map_err(|e| format!("cannot run {}: {e}", opts.python.display()))?;
    if !out.status.success() {
        return Err(format!(
            "{} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    // NEURON may print lines before the JSON object
    let json = &text[text.find('{').ok_or("run_peer.py printed no JSON")?..];
    let v: serde_json::Value =
        serde_json::from_str(json).map_err(|e| format!("run_peer.py output: {e}"))?;
    v.pointer("/timing/loop_wall_s")
        .and_then(|x| x.as_f64())
        .ok_or_else(|| "run_peer.py gave no timing.loop_wall_s".into())
}

/// The benchmark, for any neural side (`make` builds a fresh one from the model folder).
pub fn closed_loop<N: NeuralSide>(
    opts: &Options,
    make: impl Fn(&Path) -> Result<N, String>,
) -> Result<Vec<Row>, String> {
    let model = opts.path(MODEL);
    if !model.join("link.toml").exists() {
        return Err(format!("{} has no link.toml yet", model.display()));
    }
    // run_peer.py analyses the cycle after 640 ms, so even a quick run must pass that
    let tstop = if opts.quick { 700.0 } else { 10_000.0 };
    let reps = opts.reps(5, 1);
    let mut lockstep = Coupled::new(&model, make(&model)?, 1, 2)?;
    let mut one_thread = Coupled::new(&model, make(&model)?, 1, 1)?;
    let mut multirate = Coupled::new(&model, make(&model)?, EVERY, 2)?;
    let steps = (tstop / lockstep.neural.dt()).round() as u64;
    let mut alone = Body::load_as_compiled(&lockstep.link.mjcf).map_err(|e| e.to_string())?;
    let mut alone_skip = Body::load(&lockstep.link.mjcf).map_err(|e| e.to_string())?;

    let (mut lock_traces, mut lock_split) = (Traces::default(), TimeSplit::default());
    // repetitions whose threads stalled, so that some steps ran on one thread (a busy machine)
    let (mut lock_fell_back, mut multi_fell_back) = (0usize, 0usize);
    let (mut one_traces, mut one_split) = (Traces::default(), TimeSplit::default());
    let (mut multi_traces, mut multi_split) = (Traces::default(), TimeSplit::default());
    let mut run_lock = || {
        let (s, tr, split) = lockstep.run(tstop)?;
        lock_fell_back += usize::from(split.steps_on_two_threads < steps);
        lock_traces = tr;
        lock_split = split;
        Ok(s)
    };
    let mut run_one = || {
        let (s, tr, split) = one_thread.run(tstop)?;
        one_traces = tr;
        one_split = split;
        Ok(s)
    };
    let mut run_multi = || {
        let (s, tr, split) = multirate.run(tstop)?;
        multi_fell_back += usize::from(split.steps_on_two_threads < steps);
        multi_traces = tr;
        multi_split = split;
        Ok(s)
    };
    let mut run_alone = || Ok(mujoco_alone(&mut alone, steps));
    let mut run_alone_skip = || Ok(mujoco_alone(&mut alone_skip, steps));
    let mut run_python = || python_loop(opts, tstop);
    opts.note(format!("body: {steps} steps, {reps} repetitions of 6 sides (the Python loop takes a few seconds each)"));
    let t = interleave_many(
        reps,
        0,
        &mut [
            &mut run_lock,
            &mut run_one,
            &mut run_multi,
            &mut run_alone,
            &mut run_alone_skip,
            &mut run_python,
        ],
    )?;
    let (lock, one, multi, mj, mj_skip, py) = (
        median(&t[0]),
        median(&t[1]),
        median(&t[2]),
        median(&t[3]),
        median(&t[4]),
        median(&t[5]),
    );
    let skipped = match alone_skip.skipped_stages().as_slice() {
        [] => "MuJoCo's every stage on".to_string(),
        stages => format!(
            "sinew skips MuJoCo's {} here (same numbers)",
            stages.join(", ")
        ),
    };
    // how far single repetitions went (round r of each side), and any that fell back to one thread
    let spread = |sinew: &[f64], peer: &[f64], inverse: bool, fell_back: usize| {
        let paired = Paired {
            a: peer.to_vec(),
            b: sinew.to_vec(),
        };
        let stalled = match fell_back {
            0 => String::new(),
            n => format!("; in {n} of {reps} the threads stalled and some steps ran on one"),
        };
        format!("{}{stalled}", paired.spread(inverse))
    };
    let lock_vs_mj = spread(&t[0], &t[3], false, lock_fell_back);
    let lock_vs_py = spread(&t[0], &t[5], true, lock_fell_back);
    let multi_vs_py = spread(&t[2], &t[5], true, multi_fell_back);
    let hip = hip_column(&lock_traces)?;
    if hip != hip_column(&one_traces)? {
        return Err("the lockstep run on one thread gave another hip angle than on two".into());
    }
    let rms = rms_fraction_of_range(hip, hip_column(&multi_traces)?);
    let what = |s: &str| format!("closedloop_cpg {tstop} ms ({steps} steps): {s}");
    let per_step = |x: f64| seconds(x / steps as f64);
    let note = format!("loop time only, median of {reps}");
    let inside = |split: &TimeSplit| {
        format!(
            "inside sinew's loop (its own clock, last repetition): {}",
            split_text(split, steps)
        )
    };
    Ok(vec![
        Row::new("body-closedloop", what("lockstep vs MuJoCo alone"))
            .sinew(format!("{} ({}/step)", seconds(lock), per_step(lock)))
            .peer(format!(
                "mj_step alone {} ({}/step)",
                seconds(mj),
                per_step(mj)
            ))
            .ratio(lock / mj, "sinew/MuJoCo")
            .target(Target::AtMost(1.25))
            .note(format!(
                "{note} ({lock_vs_mj}); the neural side on its own thread; {skipped}; the loop {:.2}× mj_step alone as sinew loads it; {}; MuJoCo inside the loop {:.2}× mj_step alone as sinew loads it",
                lock / mj_skip,
                inside(&lock_split),
                lock_split.mujoco_s / mj_skip
            )),
        Row::new(
            "body-closedloop",
            what("mj_step alone, as sinew loads the MJCF vs as MuJoCo compiles it"),
        )
        .sinew(format!("{} ({}/step)", seconds(mj_skip), per_step(mj_skip)))
        .peer(format!("{} ({}/step)", seconds(mj), per_step(mj)))
        .ratio(mj_skip / mj, "sinew's/plain")
        .note(format!("{note}; {skipped}")),
        Row::new(
            "body-closedloop",
            what("lockstep on one thread vs MuJoCo alone"),
        )
        .sinew(format!("{} ({}/step)", seconds(one), per_step(one)))
        .peer(format!("mj_step alone {}", seconds(mj)))
        .ratio(one / mj, "sinew/MuJoCo")
        .note(format!(
            "{note}; `[coupling] threads = 1`, the same numbers bit for bit (checked); {}",
            inside(&one_split)
        )),
        Row::new("body-closedloop", what("lockstep vs Python loop"))
            .sinew(seconds(lock))
            .peer(format!("NEURON+MuJoCo in Python {}", seconds(py)))
            .ratio(py / lock, "Python/sinew")
            .target(Target::AtLeast(10.0))
            .note(format!(
                "{note} ({lock_vs_py}); MuJoCo alone caps this ratio at {:.1}× (Python / mj_step alone as MuJoCo compiles it), at {:.1}× as sinew loads it",
                py / mj,
                py / mj_skip
            )),
        Row::new(
            "body-closedloop",
            what(&format!(
                "multi-rate (MuJoCo every {EVERY} steps) vs Python loop"
            )),
        )
        .sinew(format!("{} ({}/step)", seconds(multi), per_step(multi)))
        .peer(format!(
            "NEURON+MuJoCo in Python {} (lockstep)",
            seconds(py)
        ))
        .ratio(py / multi, "Python/sinew")
        .target(Target::AtLeast(50.0))
        .note(format!("{note} ({multi_vs_py}); {}", inside(&multi_split))),
        Row::new("body-closedloop", what("hip angle, multi-rate vs lockstep"))
            .sinew(format!(
                "RMS difference {:.3} % of the peak-to-peak range",
                100.0 * rms
            ))
            .note(if rms < 0.01 {
                "target: < 1 % (met)"
            } else {
                "target: < 1 % (MISSED)"
            }),
    ])
}

pub fn run(opts: &Options) -> Result<Vec<Row>, String> {
    closed_loop(opts, |dir| {
        let mut sim = crate::sim::Simulation::from_model_file(&dir.join("model.toml"))
            .map_err(|e| e.to_string())?;
        // as `sinew run` does with a body: the loop reports its own time split
        sim.set_kernel_timing(false);
        Ok(sim)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timestep_attribute_is_scaled_in_place() {
        let xml = r#"<mujoco><option timestep="2.5e-5" gravity="0 0 -9.81"/><worldbody/></mujoco>"#;
        let out = scale_timestep(xml, 10.0).unwrap();
        assert!(out.contains(r#"timestep="2.5e-4""#), "{out}");
        assert!(out.contains(r#"gravity="0 0 -9.81""#));
        assert!(scale_timestep("<mujoco/>", 2.0).is_err());
    }

    #[test]
    fn rms_is_relative_to_the_range_of_the_reference() {
        let a = [0.0, 1.0, 0.0, 1.0];
        let b = [0.0, 1.0, 0.0, 0.9];
        assert!((rms_fraction_of_range(&a, &b) - 0.05).abs() < 1e-12);
        assert_eq!(rms_fraction_of_range(&a, &a), 0.0);
    }
}

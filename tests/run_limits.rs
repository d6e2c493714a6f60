//! `sinew run` at its limits: runs too long or too large to record, interruption by signals (also
//! while the files are written), left-over temporary files, and output folders that hold earlier
//! outputs or the model's own inputs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/golden")
        .join(name)
}

fn sinew_run(model: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["run", "--out"])
        .arg(out)
        .arg(model)
        .args(extra)
        .output()
        .unwrap()
}

/// `sinew run` under `ulimit -v kib` (the address-space limit of a shell started for it).
fn sinew_run_limited(kib: u64, model: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_sinew"))
        .args(["run", "--out"])
        .arg(out)
        .arg(model)
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn an_absurd_stop_time_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = sinew_run(&golden("pas_expsyn"), &out, &["--tstop", "1e300"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--tstop 1e300: that is 4.000e301 steps of dt, more than 2^52"),
        "{e}"
    );
    assert!(!out.exists());
    // in the model file: its key and place
    let model = dir.path().join("model.toml");
    let text = std::fs::read_to_string(golden("pas_expsyn").join("model.toml")).unwrap();
    std::fs::write(&model, text.replace("tstop = 40", "tstop = 1e300")).unwrap();
    let o = sinew_run(&model, &out, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("model.toml:5:9: `simulation.tstop`: that is 4.000e301 steps"),
        "{e}"
    );
}

#[test]
fn traces_that_cannot_fit_in_memory_are_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // 4e10 samples of t, v and g: 960 GB
    let o = sinew_run(&golden("pas_expsyn"), &out, &["--tstop", "1e9", "-q"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("--tstop 1000000000: the run would need about ")
            && e.contains("(40000000001 samples × 3 columns: 960.0 GB of traces, and "),
        "{e}"
    );
    assert!(e.contains("simulation.record_interval"), "{e}");
    assert!(!out.exists());
    // under an address-space limit, that is the limit: 4e7 samples × 3 columns = 960 MB
    let o = sinew_run_limited(800_000, &golden("pas_expsyn"), &out, &["--tstop", "1e6"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("(40000001 samples × 3 columns: 960.0 MB of traces, and ")
            && e.contains("more than the address-space limit (ulimit -v), 819.2 MB"),
        "{e}"
    );
}

/// A model of one passive soma recording its voltage `columns` times.
fn many_records(dir: &Path, columns: usize, tstop: f64) -> PathBuf {
    let mut text = format!(
        "[simulation]\ntstop = {tstop}\ndt = 0.025\n[[section]]\nname = \"soma\"\n[section.insert.pas]\n"
    );
    for k in 0..columns {
        text.push_str(&format!(
            "[[record]]\nname = \"v{k}\"\nvar = \"soma(0.5).v\"\n"
        ));
    }
    let file = dir.join("model.toml");
    std::fs::write(&file, text).unwrap();
    file
}

#[test]
fn running_out_of_memory_while_recording_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // t and 16 columns of 5e6 samples: 680 MB kept in memory, below the limit of 1 GB, but 2^22
    // samples are reserved at the start and the columns then double (to 2^23 samples, 1.1 GB),
    // and traces.csv's text alone would be about 2 GB
    let model = many_records(dir.path(), 16, 125_000.0);
    let o = sinew_run_limited(1_000_000, &model, &out, &["-q"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    // the check before the run counts the peak at the end (traces, and the text of traces.csv and
    // the bytes of traces.npy while writing), so this run is refused before it starts; were it
    // not, the recorder's columns could not grow and the run would end with the same clean error
    assert!(
        (e.contains("of memory at its end") && e.contains("(5000001 samples × 17 columns"))
            || (e.contains("error: out of memory while recording at t = ")
                && e.contains("no output was written")),
        "{e}"
    );
    assert!(
        e.contains("record less often (simulation.record_interval)"),
        "{e}"
    );
    assert!(!e.contains("memory allocation of"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(!out.exists());
}

/// `sinew run -q --out out model extra…`, sent SIGTERM 1.5 s after it started: its output and
/// stderr.
fn sigterm_after_1500_ms(model: &Path, out: &Path, extra: &[&str]) -> (Output, String) {
    let child = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["run", "-q", "--out"])
        .arg(out)
        .arg(model)
        .args(extra)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    (o, e)
}

#[test]
fn sigterm_stops_the_run_like_ctrl_c() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // nothing recorded: a long run that keeps nothing in memory
    let model = many_records(dir.path(), 0, 1e7);
    let (o, e) = sigterm_after_1500_ms(&model, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("error: terminated (SIGTERM) at t = "), "{e}");
    assert!(e.contains("no output was written"), "{e}");
    assert!(!out.exists());
}

#[test]
fn an_interrupt_while_writing_leaves_no_file_and_no_new_folder() {
    use sinew::out;
    let dir = tempfile::tempdir().unwrap();
    let new = dir.path().join("a/b");
    let tr = out::Traces {
        names: vec!["v".into()],
        t: vec![0.0, 1.0],
        columns: vec![vec![-65.0, -64.0]],
    };
    let summary = serde_json::json!({});
    // the only test of this file that sets the process's interrupt flag
    out::interrupt::request();
    let err = out::write_run(&new, &tr, &[], &summary, &Default::default()).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::Interrupted);
    assert!(!dir.path().join("a").exists(), "no empty folder is left");
    out::interrupt::clear();
    // part-way: the files written so far and the folders made for them are removed
    let mut staged = out::atomic::Staging::new(&new).unwrap();
    staged.write("traces.csv", b"t\n").unwrap();
    out::interrupt::request();
    let err = staged.write("traces.npy", b"x").unwrap_err();
    assert_eq!(err.to_string(), "interrupted: no output was written");
    drop(staged);
    out::interrupt::clear();
    assert!(!dir.path().join("a").exists());
    // a folder that was there stays, with what it held
    std::fs::create_dir(dir.path().join("kept")).unwrap();
    let mut staged = out::atomic::Staging::new(&dir.path().join("kept")).unwrap();
    staged.write("traces.csv", b"t\n").unwrap();
    drop(staged);
    let left: Vec<_> = std::fs::read_dir(dir.path().join("kept"))
        .unwrap()
        .collect();
    assert!(left.is_empty());
}

#[test]
fn temporary_files_of_a_killed_run_are_removed_by_the_next() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    // a process id that is no longer in use
    let mut gone = Command::new("true").spawn().unwrap();
    gone.wait().unwrap();
    let dead = gone.id();
    let stale = out.join(format!(".traces.csv.tmp-{dead}"));
    std::fs::write(&stale, "t,v\n").unwrap();
    let two_hours_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(7200);
    let file = std::fs::File::options().write(true).open(&stale).unwrap();
    file.set_modified(two_hours_ago).unwrap();
    drop(file);
    // of a dead pid but modified a moment ago (perhaps a run on another machine sharing the
    // folder): kept
    let recent = out.join(format!(".traces.npy.tmp-{dead}"));
    std::fs::write(&recent, "x").unwrap();
    // not sinew's, or of a live process: kept
    let foreign = out.join(format!(".notes.txt.tmp-{dead}"));
    std::fs::write(&foreign, "mine").unwrap();
    let live = out.join(format!(".summary.json.tmp-{}", std::process::id()));
    std::fs::write(&live, "{}").unwrap();
    let o = sinew_run(&golden("pas_expsyn"), &out, &[]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(!stale.exists());
    assert!(foreign.exists() && live.exists() && recent.exists());
    assert!(
        e.contains("note: removed 1 temporary file left in")
            && e.contains("by an earlier run that was killed"),
        "{e}"
    );
}

#[test]
fn replacing_earlier_outputs_is_noted() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let first = sinew_run(&golden("pas_expsyn"), &out, &[]);
    assert!(first.status.success());
    assert!(!stderr(&first).contains("replacing"), "{}", stderr(&first));
    let again = sinew_run(&golden("pas_expsyn"), &out, &[]);
    let e = stderr(&again);
    assert!(again.status.success(), "{e}");
    assert!(
        e.contains(&format!(
            "note: replacing the outputs of an earlier run in {} (traces.csv, traces.npy, spikes.csv, summary.json, figure.svg, figure.png)",
            out.display()
        )),
        "{e}"
    );
    let quiet = sinew_run(&golden("pas_expsyn"), &out, &["-q"]);
    assert!(stderr(&quiet).is_empty(), "{}", stderr(&quiet));
}

#[test]
fn outputs_may_not_replace_the_model_inputs() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("mechs")).unwrap();
    std::fs::write(
        dir.path().join("mechs/leak.mod"),
        "NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g }\nPARAMETER { g = 0.001 }\nASSIGNED { v i }\nFUNCTION_TABLE tau(x)\nBREAKPOINT { i = g*tau(v)*(v+70) }\n",
    )
    .unwrap();
    let table = "x,y\n-100,1\n100,1\n";
    std::fs::write(dir.path().join("traces.csv"), table).unwrap();
    std::fs::write(
        dir.path().join("model.toml"),
        "[simulation]\ntstop = 1\nmechanisms = [\"mechs\"]\n[[section]]\nname = \"soma\"\n[section.insert.leak]\n[[record]]\nname = \"v\"\nvar = \"soma(0.5).v\"\n[function_tables.leak.tau]\ncsv = \"traces.csv\"\n",
    )
    .unwrap();
    let o = sinew_run(dir.path(), dir.path(), &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("the run would replace traces.csv there, which is named by")
            && e.contains("as an input (\"traces.csv\"); choose another output folder"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("traces.csv")).unwrap(),
        table
    );
    // the model's folder is fine when no output has an input's name
    std::fs::rename(dir.path().join("traces.csv"), dir.path().join("t.csv")).unwrap();
    let text = std::fs::read_to_string(dir.path().join("model.toml")).unwrap();
    std::fs::write(
        dir.path().join("model.toml"),
        text.replace("traces.csv", "t.csv"),
    )
    .unwrap();
    let o = sinew_run(dir.path(), dir.path(), &["-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("traces.csv").is_file());
}

#[test]
fn an_mjcf_file_is_not_a_model() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let arm = dir.path().join("arm.xml");
    std::fs::write(&arm, "<mujoco model=\"arm\"/>\n").unwrap();
    let o = sinew_run(&arm, &out, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains(&format!(
            "{} is an MJCF file: sinew run takes a model folder or a model.toml; name the MJCF in link.toml's `mjcf`",
            arm.display()
        )),
        "{e}"
    );
    // by its contents too (a byte-order mark and white space before the `<`)
    let other = dir.path().join("arm.model");
    std::fs::write(&other, "\u{feff}\n  <mujoco/>\n").unwrap();
    let e = stderr(&sinew_run(&other, &out, &[]));
    assert!(e.contains("is an MJCF file"), "{e}");
}

/// A second SIGTERM ends the process at once, as without the handler: here the run is inside a
/// mechanism's long loop in INITIAL, where the interrupt flag is not looked at.
#[test]
fn a_second_sigterm_ends_a_run_stuck_where_the_flag_is_not_polled() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("busy.mod"),
        "NEURON { SUFFIX busy RANGE x }\nASSIGNED { x }\nINITIAL { LOCAL i, j\n x = 0\n FROM i = 0 TO 100000 { FROM j = 0 TO 100000 { x = x + 1 } } }\n",
    )
    .unwrap();
    let model = dir.path().join("model.toml");
    std::fs::write(
        &model,
        "[simulation]\ntstop = 1\nmechanisms = [\".\"]\n[[section]]\nname = \"soma\"\n[section.insert.busy]\n",
    )
    .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["run", "-q", "--out"])
        .arg(dir.path().join("out"))
        .arg(&model)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    for _ in 0..2 {
        std::thread::sleep(std::time::Duration::from_millis(700));
        let sent = Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.signal(), Some(15), "{}", stderr(&o));
}

/// models/closedloop_cpg copied into `dir` (its mechanisms and leg named by absolute paths) with
/// `record_interval` (ms) in its [simulation].
fn closed_loop_recording_every(dir: &Path, record_interval: f64) -> PathBuf {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let read = |name: &str| std::fs::read_to_string(models.join("closedloop_cpg").join(name));
    let model = read("model.toml").unwrap().replace(
        "mechanisms = [\"../mechanisms\"]",
        &format!(
            "mechanisms = [{:?}]\nrecord_interval = {record_interval}",
            models.join("mechanisms")
        ),
    );
    let link = read("link.toml").unwrap().replace(
        "\"../rat_hindlimb/",
        &format!("\"{}/", models.join("rat_hindlimb").display()),
    );
    let folder = dir.join("cpg");
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::write(folder.join("model.toml"), model).unwrap();
    std::fs::write(folder.join("link.toml"), link).unwrap();
    folder
}

#[test]
fn a_linked_run_is_sized_by_its_record_interval_and_all_its_columns() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // 11 columns besides t: 4 neural records, hip, L1, L2, two controls, two derived pulls
    let every_step = closed_loop_recording_every(dir.path(), 0.025);
    let o = sinew_run_limited(3_000_000, &every_step, &out, &["--tstop", "1e6", "-q"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("--tstop 1000000: the run would need about ")
            && e.contains("(40000001 samples × 12 columns: 3.8 GB of traces, and "),
        "{e}"
    );
    assert!(!out.exists());
    // sampled every ms: 40 times fewer samples, and the run fits
    let every_ms = closed_loop_recording_every(dir.path(), 1.0);
    let o = sinew_run_limited(3_000_000, &every_ms, &out, &["--tstop", "2000", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"steps\": 80000"), "{summary}");
    let csv = std::fs::read_to_string(out.join("traces.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2001);
    // and a run of 4e7 samples at 1 ms would not fit: its own numbers in the message
    let o = sinew_run_limited(3_000_000, &every_ms, &out, &["--tstop", "4e7", "-q"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("(40000001 samples × 12 columns: 3.8 GB of traces, and "),
        "{e}"
    );
}

#[test]
fn sigterm_stops_a_linked_run_and_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // 4e7 steps, hardly anything recorded
    let model = closed_loop_recording_every(dir.path(), 1000.0);
    let (o, e) = sigterm_after_1500_ms(&model, &out, &["--tstop", "1e6"]);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("error: terminated (SIGTERM) at t = "), "{e}");
    assert!(
        e.contains("no output was written") && !e.contains("NaN"),
        "{e}"
    );
    assert!(!out.exists());
}

//! `sinew run` on mechanisms whose FUNCTIONs recurse: an endless recursion (directly, through another
//! function, from INITIAL, BREAKPOINT, NET_RECEIVE or a TABLE's construction) ends the run with an
//! error naming the function and where it is defined, on both back ends, and leaves no output;
//! a recursion that ends gives its value (src/mech/recursion.rs).

use std::path::Path;
use std::process::{Command, Output};

const REC_MOD: &str = r#"NEURON {
    SUFFIX rec
    RANGE y, mode
}
PARAMETER {
    mode = 0
}
ASSIGNED {
    y
}
INITIAL {
    y = fact(10)
    if (mode == 1) {
        y = f(1)
    }
    if (mode == 2) {
        y = g(1)
    }
    if (mode == 3) {
        y = twice(1)
    }
    if (mode == 5) {
        y = tab(1)
    }
    if (mode == 6) {
        y = sumto(9999)
    }
}
BREAKPOINT {
    if (mode == 4) {
        y = down(2.5)
    }
}
FUNCTION fact(n) {
    if (n <= 1) {
        fact = 1
    } else {
        fact = n * fact(n - 1)
    }
}
FUNCTION f(x) {
    f = f(x + 1)
}
FUNCTION g(x) {
    g = h(x) + 1
}
FUNCTION h(x) {
    h = g(x)
}
FUNCTION twice(x) {
    twice = twice(x + 1) + twice(x + 2)
}
FUNCTION down(n) {
    if (n == 0) {
        down = 0
    } else {
        down = down(n - 1)
    }
}
FUNCTION sumto(n) {
    if (n == 0) {
        sumto = 0
    } else {
        sumto = n + sumto(n - 1)
    }
}
FUNCTION tab(x) {
    TABLE DEPEND mode FROM 0 TO 1 WITH 4
    if (mode == 5) {
        tab = tab(x + 1)
    } else {
        tab = x
    }
}
"#;

const KICK_MOD: &str = r#"NEURON {
    POINT_PROCESS Kick
    RANGE y
}
ASSIGNED {
    y
}
INITIAL {
    y = 0
}
NET_RECEIVE(w) {
    y = spin(w)
}
FUNCTION spin(x) {
    if (x > 1e9) {
        spin = x
    } else {
        spin = spin(x * 1)
    }
}
"#;

/// A folder with the two .mod files and a model inserting `rec` with `mode`.
fn model(dir: &Path, mode: u32) -> std::path::PathBuf {
    std::fs::write(dir.join("rec.mod"), REC_MOD).unwrap();
    std::fs::write(dir.join("kick.mod"), KICK_MOD).unwrap();
    let file = dir.join(format!("model{mode}.toml"));
    std::fs::write(
        &file,
        format!(
            "[simulation]\nmechanisms = [\".\"]\ntstop = 1\ndt = 0.025\n\
             [[section]]\nname = \"soma\"\n[section.insert.rec]\nmode = {mode}\n\
             [[record]]\nname = \"y\"\nvar = \"soma(0.5).y_rec\"\n"
        ),
    )
    .unwrap();
    file
}

fn sinew_run(model: &Path, out: &Path, interp: bool) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sinew"));
    cmd.args(["run", "--quiet", "--out"]).arg(out).arg(model);
    if interp {
        cmd.arg("--interp");
    }
    cmd.output().unwrap()
}

/// Runs `model` on both back ends, expecting the run to fail with `expected` in its message.
fn fails_with(model: &Path, expected: &[&str]) {
    for interp in [false, true] {
        let out = model.parent().unwrap().join(format!("out_{interp}"));
        let output = sinew_run(model, &out, interp);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "interp {interp}: {stderr}");
        for e in expected {
            assert!(stderr.contains(e), "interp {interp}: no `{e}` in {stderr}");
        }
        assert!(
            !stderr.contains("overflowed its stack"),
            "interp {interp}: {stderr}"
        );
        assert!(!out.exists(), "interp {interp}: output left behind");
    }
}

#[test]
fn a_bounded_recursion_gives_its_value_on_both_back_ends() {
    let dir = tempfile::tempdir().unwrap();
    // 10!, and 9999 + 9998 + … + 1 through 10 000 calls under way at once (within the limit)
    for (mode, value) in [(0, "3628800"), (6, "49995000")] {
        let file = model(dir.path(), mode);
        for interp in [false, true] {
            let out = dir.path().join(format!("out_{mode}_{interp}"));
            let output = sinew_run(&file, &out, interp);
            assert!(
                output.status.success(),
                "{}",
                String::from_utf8_lossy(&output.stderr)
            );
            let csv = std::fs::read_to_string(out.join("traces.csv")).unwrap();
            let mut lines = csv.lines();
            assert_eq!(lines.next(), Some("t,y"));
            assert_eq!(
                lines.next(),
                Some(format!("0,{value}").as_str()),
                "mode {mode}, interp {interp}"
            );
        }
    }
}

#[test]
fn an_endless_recursion_stops_the_run_with_the_function_and_its_line() {
    let dir = tempfile::tempdir().unwrap();
    fails_with(
        &model(dir.path(), 1),
        &[
            "mechanism `rec`",
            "Init kernel",
            "FUNCTION f recursed deeper than 10000 calls",
            "rec.mod:41:10",
            "a recursion without a reachable base case?",
        ],
    );
}

#[test]
fn a_mutual_recursion_is_stopped_too() {
    let dir = tempfile::tempdir().unwrap();
    fails_with(
        &model(dir.path(), 2),
        &["recursed deeper than 10000 calls", ", through "],
    );
}

#[test]
fn a_function_calling_itself_twice_stops_at_once() {
    // Without stopping every later call, 2^10000 calls would follow the first failure.
    let dir = tempfile::tempdir().unwrap();
    fails_with(
        &model(dir.path(), 3),
        &["FUNCTION twice recursed deeper than 10000 calls"],
    );
}

#[test]
fn a_base_case_the_values_never_reach_is_stopped_in_breakpoint() {
    let dir = tempfile::tempdir().unwrap();
    fails_with(
        &model(dir.path(), 4),
        &[
            "FUNCTION down recursed deeper than 10000 calls",
            "rec.mod:53:10",
        ],
    );
}

#[test]
fn a_recursion_while_a_table_is_built_is_stopped() {
    let dir = tempfile::tempdir().unwrap();
    fails_with(
        &model(dir.path(), 5),
        &[
            "FUNCTION tab recursed deeper than 10000 calls",
            "rec.mod:67:10",
        ],
    );
}

#[test]
fn a_recursion_in_net_receive_is_stopped() {
    let dir = tempfile::tempdir().unwrap();
    model(dir.path(), 0);
    let file = dir.path().join("kick.toml");
    std::fs::write(
        &file,
        "[simulation]\nmechanisms = [\".\"]\ntstop = 2\ndt = 0.025\n\
         [[section]]\nname = \"soma\"\n\
         [[point]]\nname = \"k\"\nmechanism = \"Kick\"\nat = \"soma(0.5)\"\n\
         [[artificial]]\nname = \"ns\"\nmechanism = \"NetStim\"\n\
         params = { start = 1, interval = 10, number = 1, noise = 0 }\n\
         [[netcon]]\nsource = \"ns\"\ntarget = \"k\"\ndelay = 0\nweight = [1]\n\
         [[record]]\nname = \"y\"\nvar = \"k.y\"\n",
    )
    .unwrap();
    fails_with(
        &file,
        &[
            "mechanism `Kick`",
            "NetReceive kernel",
            "FUNCTION spin recursed deeper than 10000 calls",
            "kick.mod:14:10",
        ],
    );
}

#[test]
fn an_endless_recursion_on_the_neural_thread_of_a_linked_run_is_stopped_too() {
    let dir = tempfile::tempdir().unwrap();
    let file = model(dir.path(), 4);
    let leg = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/rat_hindlimb/rat_hindlimb_closedloop.xml");
    let link = dir.path().join("link.toml");
    std::fs::write(
        &link,
        format!(
            "mjcf = {:?}\n[coupling]\nthreads = 2\n[[drive]]\nfrom = \"soma(0.5).y_rec\"\nactuator = \"extensor_m\"\n",
            leg.display().to_string()
        ),
    )
    .unwrap();
    for interp in [false, true] {
        let out = dir.path().join(format!("linked_{interp}"));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_sinew"));
        cmd.args(["run", "--quiet", "--link"]).arg(&link);
        cmd.arg("--out").arg(&out).arg(&file);
        if interp {
            cmd.arg("--interp");
        }
        let output = cmd.output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "interp {interp}: {stderr}");
        assert!(
            stderr.contains("FUNCTION down recursed deeper than 10000 calls"),
            "interp {interp}: {stderr}"
        );
        assert!(!out.exists(), "interp {interp}: output left behind");
    }
}

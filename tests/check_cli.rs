//! `sinew check` / `sinew parse` through the built binary: exit codes, summary, JSON.

use std::process::Command;

fn sinew() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sinew"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

const GOOD: &str = "tests/data/bad/verbatim_notice.mod";
const BAD: &str = "tests/data/bad/undefined_variable.mod";

#[test]
fn valid_file_exits_0() {
    let out = sinew().args(["check", GOOD]).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("checked 1 file: all valid"), "{stdout}");
}

#[test]
fn invalid_file_exits_1() {
    let out = sinew().args(["check", GOOD, BAD]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("error[undefined-name]: undefined variable `gnbar`"),
        "{stderr}"
    );
    assert!(stderr.contains("undefined_variable.mod:7:18"), "{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("checked 2 files: 1 with errors"));
}

#[test]
fn missing_file_exits_2() {
    let out = sinew()
        .args(["check", "tests/data/bad/no_such_file.mod"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.trim(), "checked no file: 1 could not be read");
    let out = sinew()
        .args([
            "check",
            "mechanisms/hh.mod",
            "tests/data/bad/no_such_file.mod",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        stdout.trim(),
        "checked 1 file: all valid; 1 more could not be read"
    );
    let out = sinew().args(["check"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "no files is a usage error");
}

#[test]
fn json_lines() {
    let out = sinew()
        .args(["check", "--format", "json", BAD])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "{stdout}");
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(v["severity"], "error");
    assert_eq!(v["code"], "undefined-name");
    assert_eq!(v["line"], 7);
    assert_eq!(v["column"], 18);
    assert!(
        v["file"]
            .as_str()
            .unwrap()
            .ends_with("undefined_variable.mod")
    );
    assert_eq!(v["help"][0], "did you mean `gnabar`?");
}

#[test]
fn parse_emits_ast_and_nmodl() {
    let out = sinew()
        .args(["parse", BAD, "--emit", "ast"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["items"].is_array());
    let out = sinew()
        .args(["parse", BAD, "--emit", "nmodl"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("BREAKPOINT"));
    let out = sinew()
        .args(["parse", "tests/data/bad/missing_brace.mod"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn bench_flag() {
    let out = sinew()
        .args(["check", "--bench", GOOD, BAD])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("files/s"));
}

#[test]
fn a_verbatim_block_before_a_self_call_may_return_so_no_recursion_warning() {
    let out = sinew()
        .args(["check", "tests/data/mod/recursion_after_verbatim.mod"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("unconditional-recursion"), "{stderr}");
    assert!(stderr.contains("note[verbatim]"), "{stderr}");
}

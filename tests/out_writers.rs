//! The output writers: CSV and .npy contents, spikes, summary, figures, and all-or-nothing writing.

use sinew::out::{self, FigureSpec, PanelSpec, Spike, Traces};
use std::path::Path;
use std::process::Command;

fn sample_traces(n: usize) -> Traces {
    let dt = 0.025;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let v: Vec<f64> = t
        .iter()
        .map(|t| -65.0 + 80.0 * (t / 3.0).sin().max(0.0).powi(8))
        .collect();
    let f: Vec<f64> = t.iter().map(|t| 1e-7 * t + 0.1 / 3.0).collect();
    let mut tr = Traces {
        names: vec![],
        t,
        columns: vec![],
    };
    tr.push("v", v);
    tr.push("F", f);
    tr
}

fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn csv_round_trips_every_value_exactly() {
    let mut tr = sample_traces(500);
    // awkward magnitudes: exponent notation must round-trip too
    tr.columns[1][3] = 1.234_567_890_123_456_7e-300;
    tr.columns[1][4] = -6.02e23;
    tr.columns[1][5] = 0.1 + 0.2;
    let text = out::traces_csv(&tr).unwrap();
    let (header, rows) = parse_csv(&text);
    assert_eq!(header, ["t", "v", "F"]);
    assert_eq!(rows.len(), tr.t.len());
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[0].to_bits(), tr.t[i].to_bits(), "t at row {i}");
        assert_eq!(row[1].to_bits(), tr.columns[0][i].to_bits(), "v at row {i}");
        assert_eq!(row[2].to_bits(), tr.columns[1][i].to_bits(), "F at row {i}");
    }
}

#[test]
fn mismatched_or_duplicate_columns_are_rejected() {
    let mut tr = sample_traces(10);
    tr.columns[0].pop();
    let err = out::traces_csv(&tr).unwrap_err().to_string();
    assert!(
        err.contains("`v` has 9 samples but the time axis has 10"),
        "{err}"
    );
    let mut tr = sample_traces(10);
    tr.names[1] = "v".into();
    let err = tr.validate().unwrap_err().to_string();
    assert!(err.contains("two traces are named `v`"), "{err}");
}

#[test]
fn npy_header_is_aligned_and_data_is_little_endian_c_order() {
    let tr = sample_traces(7);
    let bytes = out::npy::encode_traces(&tr);
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + hlen) % 64, 0);
    let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
    assert!(header.contains("'shape': (7, 3)"), "{header}");
    assert!(header.ends_with('\n'));
    let data = &bytes[10 + hlen..];
    assert_eq!(data.len(), 7 * 3 * 8);
    let at = |k: usize| f64::from_le_bytes(data[8 * k..8 * k + 8].try_into().unwrap());
    // row 2 = (t, v, F)
    assert_eq!(at(6), tr.t[2]);
    assert_eq!(at(7), tr.columns[0][2]);
    assert_eq!(at(8), tr.columns[1][2]);
}

fn python() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python")
}

#[test]
fn numpy_loads_traces_npy_equal_to_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let tr = sample_traces(1234);
    let spikes = vec![
        Spike {
            source: "n1".into(),
            t: 1.5,
        },
        Spike {
            source: "n2".into(),
            t: 2.25,
        },
    ];
    let summary = serde_json::json!({"steps": 1233, "spike_counts": {"n1": 1, "n2": 1}});
    out::write_run(dir.path(), &tr, &spikes, &summary, &FigureSpec::default()).unwrap();
    let script = r#"
import sys, numpy
a = numpy.load(sys.argv[1] + '/traces.npy')
b = numpy.loadtxt(sys.argv[1] + '/traces.csv', delimiter=',', skiprows=1)
assert a.dtype == numpy.float64 and a.flags['C_CONTIGUOUS'], a.dtype
assert a.shape == (1234, 3), a.shape
assert (a == b).all()
print(repr(float(a[5, 1])))
"#;
    let output = Command::new(python())
        .args(["-c", script, dir.path().to_str().unwrap()])
        .output()
        .expect("the project's .venv (scripts/setup-python.sh) is needed for this test");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let printed: f64 = String::from_utf8_lossy(&output.stdout)
        .trim()
        .parse()
        .unwrap();
    assert_eq!(printed, tr.columns[0][5]);
}

#[test]
fn write_run_writes_every_file_and_no_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let tr = sample_traces(4000);
    let spikes = vec![Spike {
        source: "soma".into(),
        t: 52.551,
    }];
    let summary = serde_json::json!({"steps": 3999, "wall_s": 0.5, "spike_counts": {"soma": 1}});
    let spec = FigureSpec {
        title: "sample".into(),
        panels: vec![
            PanelSpec {
                y_label: "v (mV)".into(),
                columns: vec!["v".into()],
            },
            PanelSpec {
                y_label: "F (N)".into(),
                columns: vec!["F".into(), "missing".into()],
            },
        ],
    };
    out::write_run(dir.path(), &tr, &spikes, &summary, &spec).unwrap();
    // a copy to look at: target/tmp/out_writers/figure.png
    out::write_run(
        &Path::new(env!("CARGO_TARGET_TMPDIR")).join("out_writers"),
        &tr,
        &spikes,
        &summary,
        &spec,
    )
    .unwrap();
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    let mut expected: Vec<String> = out::RUN_FILES.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(names, expected);
    let spikes_csv = std::fs::read_to_string(dir.path().join("spikes.csv")).unwrap();
    assert_eq!(spikes_csv, "source,t\nsoma,52.551\n");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(json, summary);
    // the PNG decodes, with the figure's size
    let decoder = png::Decoder::new(std::fs::File::open(dir.path().join("figure.png")).unwrap());
    let reader = decoder.read_info().unwrap();
    let fig = out::Figure::from_traces(&tr, &spec);
    assert_eq!(reader.info().width as usize, fig.width);
    assert_eq!(reader.info().height as usize, fig.height());
    assert_eq!(fig.panels.len(), 2);
    let svg = std::fs::read_to_string(dir.path().join("figure.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(
        svg.contains(">v (mV)</text>")
            && svg.contains(">F (N)</text>")
            && svg.contains(">t (ms)</text>")
    );
}

#[test]
fn a_failed_write_leaves_the_previous_outputs_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let tr = sample_traces(100);
    let summary = serde_json::json!({"run": 1});
    out::write_run(dir.path(), &tr, &[], &summary, &FigureSpec::default()).unwrap();
    let before = std::fs::read(dir.path().join("summary.json")).unwrap();
    // the spikes file cannot be written (a comma in the source name), after traces were staged
    let bad = vec![Spike {
        source: "a,b".into(),
        t: 1.0,
    }];
    let err = out::write_run(
        dir.path(),
        &sample_traces(50),
        &bad,
        &serde_json::json!({"run": 2}),
        &FigureSpec::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("comma"), "{err}");
    assert_eq!(
        std::fs::read(dir.path().join("summary.json")).unwrap(),
        before
    );
    let csv = std::fs::read_to_string(dir.path().join("traces.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        101,
        "traces.csv must still be the first run's"
    );
    let stray: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(stray.is_empty(), "temporary files left: {stray:?}");
}

#[test]
fn figure_ticks_are_round_and_inside_the_range() {
    let ticks = out::figure::nice_ticks(-0.1041, 0.0511, 5);
    assert_eq!(ticks, vec![-0.1, -0.05, 0.0, 0.05]);
    assert!(ticks.iter().all(|t| (-0.1041..=0.0511).contains(t)));
    let ticks = out::figure::nice_ticks(0.0, 700.0, 8);
    assert_eq!(
        ticks,
        vec![0.0, 100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0]
    );
    assert_eq!(out::figure::tick_label(0.025, &[0.0, 0.025]), "0.025");
    assert_eq!(out::figure::tick_label(300.0, &[0.0, 100.0]), "300");
}

#[test]
fn envelope_keeps_extremes_of_long_series() {
    // 100 000 points over 800 pixel columns with one narrow spike
    let pts: Vec<(f64, f64)> = (0..100_000)
        .map(|i| {
            (
                i as f64 * 0.008,
                if i == 54_321 {
                    -500.0
                } else {
                    (i as f64 * 0.01).sin()
                },
            )
        })
        .collect();
    let env = out::figure::envelope(&pts);
    assert!(env.len() <= 4 * 801, "{}", env.len());
    assert!(env.contains(&pts[54_321]));
    assert_eq!(env.first(), pts.first());
    assert_eq!(env.last(), pts.last());
}

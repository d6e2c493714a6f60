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
    // t ends a rounding error short of tstop (as NEURON's does): the last tick stays
    let ticks = out::figure::nice_ticks(0.0, 299.9999999998641, 6);
    assert_eq!(ticks.last(), Some(&300.0));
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

/// The text traces.csv had before its formatter was made faster: std's `Display` for moderate
/// magnitudes, `LowerExp` otherwise. `out::format_f64` must give exactly this for every f64.
fn std_text(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-5..1e15).contains(&a) {
        format!("{x}")
    } else if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:e}")
    }
}

fn assert_std_text(x: f64) {
    assert_eq!(
        out::format_f64(x),
        std_text(x),
        "bits {:#018x}",
        x.to_bits()
    );
}

/// A small deterministic generator (splitmix64), so failures can be replayed.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// x, its neighbours up to `k` ulps away on both sides, and their negatives.
fn around(x: f64, k: usize, mut f: impl FnMut(f64)) {
    let (mut up, mut down) = (x, x);
    f(x);
    f(-x);
    for _ in 0..k {
        up = up.next_up();
        down = down.next_down();
        for v in [up, down] {
            f(v);
            f(-v);
        }
    }
}

#[test]
#[allow(clippy::excessive_precision)] // the literals stand for their nearest f64
fn format_f64_is_std_text_at_edge_cases() {
    let specials = [
        0.0,
        -0.0,
        f64::NAN,
        -f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MIN_POSITIVE,
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        f64::from_bits(1),                     // smallest subnormal
        f64::from_bits(0x000f_ffff_ffff_ffff), // largest subnormal
        0.1 + 0.2,
        1.234_567_890_123_456_7e-300,
        -6.02e23,
        9007199254740992.0,
        9007199254740993.0,
        123456789012345.6,
        999999999999999.9,
        5e-324,
        679832252654164.25, // ties: std rounds these up, zmij to an even digit
        257060266427844.125,
        123456789012345.625,
        0.5,
        2.5,
        9.5,
        1e15 + 0.5,
    ];
    for x in specials {
        around(x, 3, assert_std_text);
    }
    // the layout boundaries (1e-5, 1e15) and every power of ten, with neighbours
    for p in -324..=308 {
        let x: f64 = format!("1e{p}").parse().unwrap();
        around(x, 4, assert_std_text);
        for m in [2.5, 5.0, 9.999_999_999_999_999] {
            let y: f64 = format!("{m}e{p}").parse().unwrap();
            around(y, 1, assert_std_text);
        }
    }
    // powers of two (exact binary values, often long decimals), subnormal ones included
    for e in -1074..=1023 {
        around(2f64.powi(e), 2, assert_std_text);
    }
    // integers, and sums of the time step as a run makes them
    for i in 0..100_000 {
        assert_std_text(i as f64);
        assert_std_text(i as f64 * 0.025);
    }
    let mut t = 0.0;
    for _ in 0..100_000 {
        t += 0.025;
        assert_std_text(t);
    }
    for k in 0..2000u64 {
        around((1u64 << 53) as f64 - k as f64, 0, assert_std_text);
        around(1e15 + k as f64 * 0.125, 0, assert_std_text);
    }
}

#[test]
fn format_f64_is_std_text_for_random_values() {
    let mut rng = Mix(0x5eed_f64f_0a7a);
    for _ in 0..2_000_000 {
        // every bit pattern is equally likely: all exponents, NaNs, subnormals
        assert_std_text(f64::from_bits(rng.next()));
    }
    for _ in 0..1_000_000 {
        // short decimals (1 to 17 digits) at any exponent, and their neighbours, where the
        // shortest text is shorter than 17 digits and rounding ties are possible
        let digits = 1 + rng.next() % 17;
        let m = rng.next() % 10u64.pow(digits as u32);
        let e = (rng.next() % 660) as i32 - 340;
        let x: f64 = format!("{m}e{e}").parse().unwrap();
        around(x, 1, assert_std_text);
    }
    for _ in 0..1_000_000 {
        // m · 2^q with few significant bits: exact short decimals, among them the ties (x exactly
        // halfway between two shortest candidates, e.g. 679832252654164.25) that std rounds up
        let bits = 1 + rng.next() % 53;
        let m = (rng.next() >> (64 - bits)) | 1;
        let q = (rng.next() % 80) as i32 - 40;
        assert_std_text(m as f64 * 2f64.powi(q));
    }
    for _ in 0..1_000_000 {
        // moderate magnitudes, as in traces: uniform in [-1000, 1000) and in [0, 1e-3)
        let u = (rng.next() >> 11) as f64 / (1u64 << 53) as f64;
        assert_std_text(2000.0 * u - 1000.0);
        assert_std_text(1e-3 * u);
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(20_000))]
    #[test]
    fn format_f64_is_std_text(x in proptest::num::f64::ANY) {
        proptest::prop_assert_eq!(out::format_f64(x), std_text(x));
    }
}

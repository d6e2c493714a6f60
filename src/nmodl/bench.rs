//! Front-end throughput: parse + check over a corpus of .mod files (`sinew check --bench`).

use super::check::{CheckOptions, check};
use super::parse::{ParseOptions, parse};
use super::source::SourceMap;
use std::path::PathBuf;
use std::time::Instant;

/// What [`bench_frontend`] measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrontendBench {
    /// Files read (unreadable ones are skipped).
    pub files: usize,
    /// Bytes of the files named (INCLUDEd files not counted).
    pub bytes: usize,
    /// Wall-clock seconds of parse + check, summed over the repetitions, divided by their number.
    pub seconds: f64,
    pub files_per_s: f64,
    pub mb_per_s: f64,
}

/// Parses and checks every file in `corpus` (files read into memory first; INCLUDEs are read during
/// parsing, as `sinew check` does). Repeats the pass until at least 0.2 s has passed (at most 50 times)
/// and reports the mean per pass.
pub fn bench_frontend(corpus: &[PathBuf]) -> FrontendBench {
    let texts: Vec<(PathBuf, String)> = corpus
        .iter()
        .filter_map(|p| {
            std::fs::read(p)
                .ok()
                .map(|b| (p.clone(), String::from_utf8_lossy(&b).into_owned()))
        })
        .collect();
    let bytes: usize = texts.iter().map(|(_, t)| t.len()).sum();
    let options = ParseOptions::default();
    let mut reps = 0u32;
    let start = Instant::now();
    loop {
        for (path, text) in &texts {
            let mut sources = SourceMap::new();
            let id = sources.add(path.clone(), text.clone());
            if let Ok(module) = parse(&mut sources, id, &options) {
                let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
                let checked = check(
                    &sources,
                    &module,
                    &CheckOptions {
                        units: false,
                        default_name: stem,
                    },
                );
                std::hint::black_box(checked);
            }
        }
        reps += 1;
        if reps >= 50 || start.elapsed().as_secs_f64() >= 0.2 {
            break;
        }
    }
    let seconds = start.elapsed().as_secs_f64() / f64::from(reps);
    let per = |x: f64| if seconds > 0.0 { x / seconds } else { 0.0 };
    FrontendBench {
        files: texts.len(),
        bytes,
        seconds,
        files_per_s: per(texts.len() as f64),
        mb_per_s: per(bytes as f64 / 1e6),
    }
}

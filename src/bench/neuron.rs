//! NEURON 9.0.2 as a timing peer: `bench/neuron/time_neuron.py MODEL --serve` builds the model once
//! in NEURON and then answers each `run` line with the seconds of one `finitialize` + `psolve`, so
//! that its repetitions can alternate with sinew's inside one benchmark.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use super::Options;

/// Numbers the stderr files of timers started by this process.
static STARTED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// A running `time_neuron.py --serve`.
pub struct NeuronTimer {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    stderr_file: PathBuf,
    /// Seconds NEURON took to build the model (Python, after `import neuron`).
    pub build_seconds: f64,
}

/// One repetition on the NEURON side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeuronRun {
    pub seconds: f64,
    /// Spikes recorded by the model's `[[spikes]]`.
    pub spikes: u64,
}

impl NeuronTimer {
    /// Starts the script for `model` (a model folder or file); `tstop` overrides the model's.
    pub fn start(opts: &Options, model: &Path, tstop: Option<f64>) -> Result<NeuronTimer, String> {
        let script = opts.path("bench/neuron/time_neuron.py");
        if !opts.python.exists() {
            return Err(format!(
                "no Python at {} (run scripts/setup-python.sh, or pass --python)",
                opts.python.display()
            ));
        }
        let serial = STARTED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let stderr_file = std::env::temp_dir().join(format!(
            "sinew-bench-neuron-{}-{serial}.err",
            std::process::id()
        ));
        let stderr = std::fs::File::create(&stderr_file)
            .map_err(|e| format!("cannot create {}: {e}", stderr_file.display()))?;
        let mut cmd = Command::new(&opts.python);
        cmd.arg(&script).arg(model).arg("--serve");
        if let Some(t) = tstop {
            cmd.arg("--tstop").arg(format!("{t}"));
        }
        cmd.env("NEURON_MODULE_OPTIONS", "-nogui")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(stderr));
        let mut child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", opts.python.display()))?;
        let stdin = child.stdin.take();
        let stdout = BufReader::new(
            child
                .stdout
                .take()
                .ok_or("no stdout from the NEURON timer")?,
        );
        let mut timer = NeuronTimer {
            child,
            stdin,
            stdout,
            stderr_file,
            build_seconds: f64::NAN,
        };
        // NEURON may print other lines first ("loading membrane mechanisms …")
        loop {
            let line = timer.read_line()?;
            if let Some(rest) = line.strip_prefix("ready ") {
                timer.build_seconds = rest
                    .trim()
                    .parse()
                    .map_err(|_| format!("unexpected `{line}`"))?;
                return Ok(timer);
            }
        }
    }

    fn read_line(&mut self) -> Result<String, String> {
        let mut line = String::new();
        let n = self
            .stdout
            .read_line(&mut line)
            .map_err(|e| format!("reading from the NEURON timer: {e}"))?;
        if n == 0 {
            let _ = self.child.wait();
            let err = std::fs::read_to_string(&self.stderr_file).unwrap_or_default();
            let tail: String = err
                .lines()
                .rev()
                .take(15)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect::<Vec<_>>()
                .join("\n");
            return Err(format!("bench/neuron/time_neuron.py stopped:\n{tail}"));
        }
        Ok(line.trim_end().to_string())
    }

    /// One `finitialize` + `psolve` in NEURON.
    pub fn run(&mut self) -> Result<NeuronRun, String> {
        let stdin = self.stdin.as_mut().ok_or("the NEURON timer was closed")?;
        stdin
            .write_all(b"run\n")
            .and_then(|_| stdin.flush())
            .map_err(|e| format!("writing to the NEURON timer: {e}"))?;
        loop {
            let line = self.read_line()?;
            let mut words = line.split_whitespace();
            let (Some(s), Some(n), None) = (words.next(), words.next(), words.next()) else {
                continue;
            };
            if let (Ok(seconds), Ok(spikes)) = (s.parse::<f64>(), n.parse::<u64>()) {
                return Ok(NeuronRun { seconds, spikes });
            }
            if line.starts_with("error") {
                return Err(format!("the NEURON timer said: {line}"));
            }
        }
    }
}

impl Drop for NeuronTimer {
    fn drop(&mut self) {
        if let Some(mut stdin) = self.stdin.take() {
            let _ = stdin.write_all(b"quit\n");
        }
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.stderr_file);
    }
}

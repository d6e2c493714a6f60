//! `[[play]]` (docs/model-format.md): NEURON's `Vector.play`, a waveform written into a variable
//! during the run, with NEURON 9's fixed-step semantics (measured, docs/model-format.md).
//!
//! Discrete (`continuous = false`, NEURON's `VecPlayStep`): value k is written when the event at
//! time k is delivered from the event queue, like a NetCon event (at finitialize, events due at
//! t ≤ 0 before v_init and INITIAL; in a step, at its start those due by t + dt/2, and after its
//! sample those due by the new t + dt/2). Each delivered event sends the next one: at the next
//! time, or with `interval` at the delivered event's time + interval. The last value stays.
//!
//! Continuous (NEURON's `VecPlayContinuous`): the value interpolated at t is written at the middle
//! of each step (before the currents) and at its end (before the states), and when an event at a
//! table time is delivered. Events at the table times move the upper end of the segment used:
//! before the first time the first value, past the last time the last segment extrapolated.

use super::events::Target;
use super::model::{ModelError, ModelFile};
use super::{Simulation, VarRef};
use serde::Deserialize;
use std::path::Path;

/// The `mech` of a play event's [`Target`] (its `instance` is the play's index).
pub const PLAY_MECH: u32 = u32::MAX;

/// One `[[play]]` table of the model file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaySpec {
    /// The variable played into (a reference as in `[[record]]`).
    pub var: String,
    /// Times (ms, not decreasing), one per value.
    pub t: Option<Vec<f64>>,
    pub values: Option<Vec<f64>>,
    /// ms between values, the first at t = 0 (NEURON's `play(var, Dt)`), instead of `t`.
    pub interval: Option<f64>,
    /// A CSV file with a header naming its columns (relative to the model file).
    pub csv: Option<String>,
    /// The CSV column of the times (default `t`).
    pub t_column: Option<String>,
    /// The CSV column of the values.
    pub value_column: Option<String>,
    /// Linear interpolation between the points (NEURON's `play(var, tvec, 1)`).
    #[serde(default)]
    pub continuous: bool,
}

/// A waveform bound to its variable, with where it has got to.
#[derive(Debug, Clone)]
pub struct Play {
    pub var: VarRef,
    /// Empty with an interval.
    times: Vec<f64>,
    interval: f64,
    values: Vec<f64>,
    continuous: bool,
    /// Discrete: the next value to write. Continuous: NEURON's `last_index_`.
    next: usize,
    /// Continuous: NEURON's `ubound_index_`, the last time whose event has been sent.
    ubound: usize,
}

impl Play {
    /// The value at `tt` of a continuous play, moving `next` as NEURON's `interpolate` moves its
    /// `last_index_`.
    fn interpolate(&mut self, tt: f64) -> f64 {
        let (t, y) = (&self.times, &self.values);
        let (Some(&t_first), Some(&y_first)) = (t.first(), y.first()) else {
            return f64::NAN;
        };
        let t_ubound = t.get(self.ubound).copied().unwrap_or(t_first);
        if tt >= t_ubound {
            self.next = self.ubound;
            if self.next == 0 {
                return y_first;
            }
        } else if tt <= t_first {
            self.next = 0;
            return y_first;
        } else {
            // t[0] < tt < t[ubound]: the first time past tt
            while self.next > 0 && tt < t[self.next] {
                self.next -= 1;
            }
            while self.next < self.ubound && tt >= t[self.next] {
                self.next += 1;
            }
        }
        let i = self.next.max(1);
        let (t0, t1, x0, x1) = (t[i - 1], t[i], y[i - 1], y[i]);
        if t0 == t1 {
            return (x0 + x1) / 2.0;
        }
        x0 + (x1 - x0) * ((tt - t0) / (t1 - t0))
    }
}

/// The plays of a simulation.
#[derive(Debug, Default)]
pub struct Plays {
    pub items: Vec<Play>,
    /// The indices of the continuous ones.
    continuous: Vec<u32>,
}

impl Plays {
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

impl Simulation {
    /// At finitialize, after the queue was emptied: the first event of every play.
    pub(super) fn play_init(&mut self) {
        for (k, p) in self.plays.items.iter_mut().enumerate() {
            p.next = 0;
            p.ubound = 0;
            let first = match (p.times.first(), p.values.is_empty()) {
                (_, true) => None,
                (Some(&t), false) => Some(t),
                // `interval`: the first value at 0
                (None, false) => Some(0.0),
            };
            if let Some(t) = first {
                let target = Target {
                    mech: PLAY_MECH,
                    instance: k as u32,
                };
                self.events.queue.push(t, target, 0.0, None, false);
            }
        }
    }

    /// The play event of play `k` at `tt`: its value written and the next event sent.
    pub(super) fn play_deliver(&mut self, k: u32, tt: f64) {
        let Some(p) = self.plays.items.get_mut(k as usize) else {
            return;
        };
        let target = Target {
            mech: PLAY_MECH,
            instance: k,
        };
        let (value, send) = if p.continuous {
            p.next = p.ubound;
            let mut send = None;
            if p.ubound + 1 < p.times.len() {
                p.ubound += 1;
                send = Some(p.times[p.ubound]);
            }
            (p.interpolate(tt), send)
        } else {
            let value = p.values.get(p.next).copied().unwrap_or(f64::NAN);
            p.next += 1;
            let send = if p.next >= p.values.len() {
                None
            } else if p.times.is_empty() {
                Some(tt + p.interval)
            } else {
                p.times.get(p.next).copied()
            };
            (value, send)
        };
        let var = p.var;
        if let Some(t) = send {
            self.events.queue.push(t, target, 0.0, None, false);
        }
        self.set(var, value);
    }

    /// The continuous plays' values at `tt` (the middle and the end of a step).
    #[inline]
    pub(super) fn play_continuous(&mut self, tt: f64) {
        if self.plays.continuous.is_empty() {
            return;
        }
        self.play_continuous_all(tt);
    }

    #[inline(never)]
    fn play_continuous_all(&mut self, tt: f64) {
        for i in 0..self.plays.continuous.len() {
            let k = self.plays.continuous[i] as usize;
            let p = &mut self.plays.items[k];
            let value = p.interpolate(tt);
            let var = p.var;
            self.set(var, value);
        }
    }
}

/// Binds the model's `[[play]]` tables to their variables (after the recordings are bound).
pub(crate) fn build(
    file: &Path,
    model: &ModelFile,
    sim: &mut Simulation,
) -> Result<(), ModelError> {
    let mut warnings = Vec::new();
    for (i, spec) in model.plays.iter().enumerate() {
        let key = |k: &str| format!("play[{i}].{k}");
        let err = |k: &str, msg: String| ModelError::new(file, key(k), msg);
        let var = sim.resolve(&spec.var).map_err(|e| err("var", e))?;
        if var == VarRef::Time {
            return Err(err(
                "var",
                "`t` is the clock and cannot be played; play into a parameter".into(),
            ));
        }
        if sim.slot_address(var).is_none() {
            return Err(err(
                "var",
                format!("`{}` has no storage of its own to play into", spec.var),
            ));
        }
        if let Some(w) = overwritten(sim, var, &spec.var).map_err(|m| err("var", m))? {
            warnings.push(err("var", w));
        }
        let (times, values) = waveform(file, i, spec)?;
        let k = sim.plays.items.len() as u32;
        if spec.continuous {
            sim.plays.continuous.push(k);
        }
        sim.plays.items.push(Play {
            var,
            times,
            interval: spec.interval.unwrap_or(0.0),
            values,
            continuous: spec.continuous,
            next: 0,
            ubound: 0,
        });
    }
    if !warnings.is_empty() {
        let text = super::model::read(file).unwrap_or_default();
        for w in warnings {
            eprintln!("warning: {}", w.at_key_in(&text));
        }
    }
    Ok(())
}

/// Why playing into `var` would not act as meant: an error for a summed ion current, a warning
/// for a variable the simulation replaces within every step (as link.toml senses are checked).
fn overwritten(sim: &Simulation, var: VarRef, name: &str) -> Result<Option<String>, String> {
    use crate::body::NeuralSide;
    use crate::body::cosim::Overwritten;
    Ok(match sim.overwritten_each_step(var) {
        None => None,
        Some(Overwritten::IonCurrent { ion }) => {
            return Err(format!(
                "`{name}` is the total {ion} current there, which the simulator sums afresh from \
                 the mechanisms that write i{ion} every step, so a played value would be \
                 overwritten before anything reads it; play into a mechanism's PARAMETER (an \
                 IClamp's amp, or a RANGE parameter a mechanism uses) instead"
            ));
        }
        Some(Overwritten::ByMechanism { mechanism, block }) => Some(format!(
            "`{name}` is assigned by {mechanism}'s {block} every step, so the played value is \
             overwritten within each step (only statements that run before that assignment see \
             it); play into a PARAMETER (declared RANGE) instead"
        )),
        Some(Overwritten::ParameterByMechanism { mechanism, block }) => Some(format!(
            "`{name}` is a PARAMETER, but {mechanism}'s {block} assigns it every step, so the \
             played value is overwritten within each step; play into a PARAMETER no block \
             assigns instead"
        )),
        Some(Overwritten::State { mechanism }) => Some(format!(
            "`{name}` is a STATE of {mechanism}, which integrates it every step: a played value \
             only becomes the starting point of the next update and is replaced by its result; \
             play into a PARAMETER (declared RANGE) that the mechanism uses instead"
        )),
        Some(Overwritten::MembranePotential) => Some(format!(
            "`{name}` is a membrane potential: a played value replaces it (no current is \
             injected or recorded) and the cable solve changes it again within the step; to \
             drive the potential, play into a current source's parameter (an IClamp's amp) or \
             use an SEClamp"
        )),
    })
}

/// The times (empty with `interval`) and values of `play[i]`, checked.
fn waveform(file: &Path, i: usize, spec: &PlaySpec) -> Result<(Vec<f64>, Vec<f64>), ModelError> {
    let key = |k: &str| format!("play[{i}].{k}");
    let err = |k: &str, msg: String| Err(ModelError::new(file, key(k), msg));
    let table = format!("play[{i}]");
    let forms = "`t = […]` and `values = […]`, `interval = …` and `values = […]`, or `csv = \
                 \"file.csv\"` with `value_column` (and `t_column`, or `interval`)";
    if spec.t.is_some() && spec.interval.is_some() {
        return err(
            "interval",
            "give either `t` (the times) or `interval` (a fixed interval from t = 0), not both"
                .into(),
        );
    }
    if let Some(dt) = spec.interval {
        if !(dt > 0.0 && dt.is_finite()) {
            return err(
                "interval",
                format!("expected a positive interval in ms, got {dt}"),
            );
        }
        if spec.continuous {
            return err(
                "continuous",
                "`continuous = true` needs the times (`t`, or `t_column` of a CSV file): NEURON's \
                 Vector.play interpolates only with a time vector"
                    .into(),
            );
        }
    }
    let (times, values) = if let Some(csv) = &spec.csv {
        if let Some(k) = [("t", spec.t.is_some()), ("values", spec.values.is_some())]
            .iter()
            .find(|(_, given)| *given)
            .map(|(k, _)| *k)
        {
            return err(
                k,
                format!("`csv` supplies the waveform; remove `{k}` (expected {forms})"),
            );
        }
        let Some(value_column) = &spec.value_column else {
            return Err(ModelError::new(
                file,
                table,
                "a `csv` file needs `value_column = \"…\"`, the name of the column of values \
                 (and `t_column`, default \"t\", for the times)",
            ));
        };
        if spec.interval.is_some() && spec.t_column.is_some() {
            return err(
                "t_column",
                "give either `t_column` (the times) or `interval`, not both".into(),
            );
        }
        let base = file.parent().unwrap_or(Path::new("."));
        let path = base.join(csv);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            ModelError::new(
                file,
                key("csv"),
                format!("cannot read `{}`: {e}", path.display()),
            )
        })?;
        let t_column = match spec.interval {
            Some(_) => None,
            None => Some(spec.t_column.as_deref().unwrap_or("t")),
        };
        read_csv(&text, t_column, value_column)
            .map_err(|m| ModelError::new(file, key("csv"), format!("`{}`: {m}", path.display())))?
    } else {
        if let Some(k) = [
            ("t_column", spec.t_column.is_some()),
            ("value_column", spec.value_column.is_some()),
        ]
        .iter()
        .find(|(_, given)| *given)
        .map(|(k, _)| *k)
        {
            return err(
                k,
                format!("`{k}` names a column of a `csv` file; add `csv = \"…\"`"),
            );
        }
        let Some(values) = &spec.values else {
            return Err(ModelError::new(file, table, format!("expected {forms}")));
        };
        if let Some(j) = values.iter().position(|v| !v.is_finite()) {
            return err(
                &format!("values[{j}]"),
                format!("expected a finite number, got {}", values[j]),
            );
        }
        let times = match (&spec.t, spec.interval) {
            (Some(t), _) => {
                if let Some(j) = t.iter().position(|v| !v.is_finite()) {
                    return err(
                        &format!("t[{j}]"),
                        format!("expected a finite time in ms, got {}", t[j]),
                    );
                }
                if let Some(j) = (1..t.len()).find(|&j| t[j] < t[j - 1]) {
                    return err(
                        &format!("t[{j}]"),
                        format!(
                            "the times must not decrease, but t[{j}] = {} follows {}",
                            t[j],
                            t[j - 1]
                        ),
                    );
                }
                if t.len() != values.len() {
                    return err(
                        "values",
                        format!(
                            "{} values for {} times; expected one value per time",
                            values.len(),
                            t.len()
                        ),
                    );
                }
                t.clone()
            }
            (None, Some(_)) => Vec::new(),
            (None, None) => {
                return Err(ModelError::new(
                    file,
                    table,
                    format!("`values` need their times: expected {forms}"),
                ));
            }
        };
        (times, values.clone())
    };
    if values.is_empty() {
        return err(
            if spec.csv.is_some() { "csv" } else { "values" },
            "expected at least one value".into(),
        );
    }
    Ok((times, values))
}

/// The times (none without `t_column`) and values of a play's CSV text: a header line naming the
/// columns, then one row of numbers per point; `#` comments and blank lines are skipped. Errors
/// name the line.
fn read_csv(
    text: &str,
    t_column: Option<&str>,
    value_column: &str,
) -> Result<(Vec<f64>, Vec<f64>), String> {
    use super::function_tables::{csv_number, csv_rows};
    let rows = csv_rows(text);
    let Some(((head_line, head), body)) = rows.split_first() else {
        return Err(
            "empty file; expected a header line naming the columns, then rows of numbers".into(),
        );
    };
    if head.iter().all(|c| c.parse::<f64>().is_ok()) {
        return Err(format!(
            "line {head_line}: expected a header line naming the columns (e.g. `t,{value_column}`), got numbers"
        ));
    }
    let names: Vec<String> = head.iter().map(|c| c.to_string()).collect();
    let column = |name: &str| {
        names.iter().position(|c| c == name).ok_or_else(|| {
            format!(
                "line {head_line}: {}",
                super::model::unknown("column", name, &names)
            )
        })
    };
    let tc = t_column.map(column).transpose()?;
    let vc = column(value_column)?;
    let (mut times, mut values) = (Vec::new(), Vec::new());
    for (line, cells) in body {
        if cells.len() != names.len() {
            return Err(format!(
                "line {line}: expected {} columns (as the header), got {}",
                names.len(),
                cells.len()
            ));
        }
        if let Some(tc) = tc {
            let t = csv_number(*line, cells[tc])?;
            if let Some(&before) = times.last()
                && t < before
            {
                return Err(format!(
                    "line {line}: the times must not decrease, but {t} follows {before}"
                ));
            }
            times.push(t);
        }
        values.push(csv_number(*line, cells[vc])?);
    }
    if values.is_empty() {
        return Err(format!(
            "no rows of numbers after the header (line {head_line}): expected at least one value"
        ));
    }
    Ok((times, values))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn play(times: &[f64], values: &[f64]) -> Play {
        Play {
            var: VarRef::Time,
            times: times.to_vec(),
            interval: 0.0,
            values: values.to_vec(),
            continuous: true,
            next: 0,
            ubound: times.len() - 1,
        }
    }

    #[test]
    fn continuous_holds_the_first_value_and_extrapolates_the_last_segment() {
        let mut p = play(&[1.0, 2.0, 4.0], &[10.0, 20.0, 0.0]);
        assert_eq!(p.interpolate(0.0), 10.0);
        assert_eq!(p.interpolate(1.5), 15.0);
        assert_eq!(p.interpolate(3.0), 10.0);
        assert_eq!(p.interpolate(1.0), 10.0);
        // past the end: the last segment goes on
        assert_eq!(p.interpolate(5.0), -10.0);
        // equal times: the mean of the two values there
        let mut q = play(&[1.0, 1.0], &[2.0, 4.0]);
        assert_eq!(q.interpolate(3.0), 3.0);
    }

    #[test]
    fn csv_columns_by_name_with_errors_at_their_line() {
        let (t, v) = read_csv(
            "# wave\nt, amp, other\n0, 1, 9\n0.5,2,9\n",
            Some("t"),
            "amp",
        )
        .unwrap();
        assert_eq!((t, v), (vec![0.0, 0.5], vec![1.0, 2.0]));
        let (t, v) = read_csv("amp\n1\n2\n", None, "amp").unwrap();
        assert_eq!((t, v), (vec![], vec![1.0, 2.0]));
        let e = read_csv("t,amp\n0,1\n1,nan\n", Some("t"), "amp").unwrap_err();
        assert!(e.contains("line 3") && e.contains("finite"), "{e}");
        let e = read_csv("t,amp\n0,1\n1,x\n", Some("t"), "amp").unwrap_err();
        assert!(e.contains("line 3: expected a number, got `x`"), "{e}");
        let e = read_csv("t,amp\n1,1\n0,2\n", Some("t"), "amp").unwrap_err();
        assert!(
            e.contains("line 3") && e.contains("must not decrease"),
            "{e}"
        );
        let e = read_csv("t,amps\n1,1\n", Some("t"), "amp").unwrap_err();
        assert!(
            e.contains("line 1") && e.contains("did you mean `amps`"),
            "{e}"
        );
        let e = read_csv("0,1\n1,1\n", Some("t"), "amp").unwrap_err();
        assert!(e.contains("header"), "{e}");
        let e = read_csv("t,amp\n1\n", Some("t"), "amp").unwrap_err();
        assert!(e.contains("line 2: expected 2 columns"), "{e}");
    }

    #[test]
    fn csv_byte_order_mark_and_quoted_cells() {
        for text in [
            "\u{feff}t,amp\n0,1\n0.5,2\n",
            "\"t\",\"amp\"\n\"0\",\"1\"\n0.5,\"2\"\n",
            "\u{feff}\"t\", \"amp\"\r\n0,1\r\n0.5,2\r\n",
        ] {
            let (t, v) = read_csv(text, Some("t"), "amp").unwrap();
            assert_eq!((t, v), (vec![0.0, 0.5], vec![1.0, 2.0]), "{text:?}");
        }
        let e = read_csv("\u{feff}t,amp\n# later\n\n", Some("t"), "amp").unwrap_err();
        assert!(
            e.contains("no rows of numbers after the header (line 1)")
                && e.contains("expected at least one value"),
            "{e}"
        );
    }
}

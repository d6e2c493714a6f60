//! The model-level summary of a linked run, declared in the `[analysis]` section of link.toml
//! (docs/link-format.md, docs/paper-models.md): which trace columns are neuron voltages, muscle
//! forces and joint angles, and how the cycle of an oscillating model is measured. From the traces
//! of a run it computes spike counts, peak muscle forces, joint extrema, the cycle period and its
//! variation, and the panels of the figure (voltages on top, forces in the middle, joints below), as
//! in Fig. 2/3 of Fietkiewicz et al. (2025).
//!
//! Nothing here knows a model by name: a user's model gets the same summary by declaring it.

use std::path::Path;

use serde::Deserialize;
use serde_json::{Value, json};
use toml::Spanned;

use super::link::{LinkError, error_at, finite, number};
use crate::out::{FigureSpec, PanelSpec, Traces};

/// `[analysis]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Peaks, extrema and ranges use the samples with t > start_ms (ms, ≥ 0); omitted: the whole
    /// run.
    #[serde(default)]
    pub start_ms: Option<Spanned<f64>>,
    /// The level (mV) whose upward crossings count as spikes (default 0).
    #[serde(default)]
    pub spike_level: Option<Spanned<f64>>,
    #[serde(default, rename = "neuron")]
    pub neurons: Vec<NeuronSpec>,
    #[serde(default, rename = "muscle")]
    pub muscles: Vec<MuscleSpec>,
    #[serde(default, rename = "joint")]
    pub joints: Vec<JointSpec>,
    #[serde(default)]
    pub cycle: Option<CycleSpec>,
    /// Further trace columns whose minimum and maximum (over the window) go into `ranges`.
    #[serde(default)]
    pub ranges: Vec<Spanned<String>>,
}

/// `[[analysis.neuron]]`: a neuron and the trace column of its voltage (mV).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeuronSpec {
    pub name: Spanned<String>,
    pub trace: Spanned<String>,
}

/// `[[analysis.muscle]]`: a muscle and the trace column of its force; `scale` converts the column to
/// the pulling tension in N (1 for a force in N that is positive while pulling; −3e-3 for a force
/// in mN that is negative while pulling). With a scale other than 1 the run gains the column
/// `<name>_pull` (the tension in N).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleSpec {
    pub name: Spanned<String>,
    pub force: Spanned<String>,
    /// Default 1.
    #[serde(default)]
    pub scale: Option<Spanned<f64>>,
}

impl MuscleSpec {
    pub fn scale(&self) -> f64 {
        number(&self.scale, 1.0)
    }
}

/// `[[analysis.joint]]`: a joint and the trace column of its angle (rad).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    pub name: Spanned<String>,
    pub trace: Spanned<String>,
}

/// `[analysis.cycle]`: the cycle is measured from the upward crossings of `level` (mV, default 0) of
/// `neuron`'s voltage after `after_ms` (default 0).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CycleSpec {
    pub neuron: Spanned<String>,
    #[serde(default)]
    pub after_ms: Option<Spanned<f64>>,
    #[serde(default)]
    pub level: Option<Spanned<f64>>,
}

/// The analysis with its names checked against the run's trace columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    start_ms: Option<f64>,
    spike_level: f64,
    /// (name, column)
    neurons: Vec<(String, String)>,
    /// (name, column, scale)
    muscles: Vec<(String, String, f64)>,
    joints: Vec<(String, String)>,
    /// (neuron column, after, level)
    cycle: Option<(String, f64, f64)>,
    ranges: Vec<String>,
}

impl AnalysisSpec {
    /// Checks what needs no trace columns: every number is finite, `start_ms` is not negative, a
    /// muscle's `scale` is not 0, and no name is given twice in a list. Errors name the linking
    /// file, line and column.
    pub fn check_shape(&self, file: &Path, text: &str) -> Result<(), LinkError> {
        let err = |span, message| Err(error_at(file, text, span, message));
        let finite = |what: &str, x: &Option<Spanned<f64>>| finite(file, text, what, x);
        finite("[analysis] start_ms", &self.start_ms)?;
        if let Some(s) = &self.start_ms
            && *s.get_ref() < 0.0
        {
            return err(
                s.span(),
                format!(
                    "[analysis] start_ms must be 0 or more (ms from the run's start), not {}",
                    s.get_ref()
                ),
            );
        }
        finite("[analysis] spike_level", &self.spike_level)?;
        if let Some(c) = &self.cycle {
            finite("[analysis.cycle] after_ms", &c.after_ms)?;
            finite("[analysis.cycle] level", &c.level)?;
        }
        for (i, m) in self.muscles.iter().enumerate() {
            if let Some(s) = &m.scale
                && (!s.get_ref().is_finite() || *s.get_ref() == 0.0)
            {
                return err(
                    s.span(),
                    format!(
                        "[[analysis.muscle]] #{}: scale must be a finite number other than 0, not {}",
                        i + 1,
                        s.get_ref()
                    ),
                );
            }
        }
        // each list's names key the summary's entries: a second one would replace the first
        let lists: [(&str, Vec<&Spanned<String>>); 4] = [
            (
                "[[analysis.neuron]]",
                self.neurons.iter().map(|n| &n.name).collect(),
            ),
            (
                "[[analysis.muscle]]",
                self.muscles.iter().map(|m| &m.name).collect(),
            ),
            (
                "[[analysis.joint]]",
                self.joints.iter().map(|j| &j.name).collect(),
            ),
            ("[analysis] ranges", self.ranges.iter().collect()),
        ];
        for (list, names) in lists {
            for (i, n) in names.iter().enumerate() {
                if let Some(j) = names[..i].iter().position(|m| m.get_ref() == n.get_ref()) {
                    let (entry, noun) = if list.starts_with("[[") {
                        (format!("{list} #{}", i + 1), format!("{list} #{}", j + 1))
                    } else {
                        (list.to_string(), format!("entry {}", j + 1))
                    };
                    return err(
                        n.span(),
                        format!(
                            "{entry}: `{}` is already named by {noun}; each name may appear once (the summary keys its entries by name)",
                            n.get_ref()
                        ),
                    );
                }
            }
        }
        Ok(())
    }

    /// Checks every name against `columns` (the trace columns the run will write); errors name the
    /// linking file, line and column and list the columns that exist.
    pub fn resolve(
        &self,
        file: &Path,
        text: &str,
        columns: &[String],
    ) -> Result<Analysis, LinkError> {
        // a spec that did not come through LinkFile::parse is checked here too
        self.check_shape(file, text)?;
        let err = |span, message| error_at(file, text, span, message);
        let column = |what: &str, c: &Spanned<String>| -> Result<String, LinkError> {
            let name = c.get_ref();
            if columns.iter().any(|x| x == name) {
                return Ok(name.clone());
            }
            let mut msg = format!("{what}: no trace column `{name}`");
            if let Some(s) = super::names::closest(name, columns.iter().map(String::as_str)) {
                msg.push_str(&format!("; did you mean `{s}`?"));
            }
            msg.push_str(&format!(
                " (the run records: {}; neural columns are the model's [[record]] names, body columns the link's [[record]] names)",
                columns.join(", ")
            ));
            Err(err(c.span(), msg))
        };
        let mut neurons = Vec::new();
        for (i, n) in self.neurons.iter().enumerate() {
            let name = n.name.get_ref();
            let what = format!("[[analysis.neuron]] #{} (`{name}`) trace", i + 1);
            neurons.push((name.clone(), column(&what, &n.trace)?));
        }
        let mut muscles = Vec::new();
        for (i, m) in self.muscles.iter().enumerate() {
            let name = m.name.get_ref();
            let what = format!("[[analysis.muscle]] #{} (`{name}`) force", i + 1);
            let scale = m.scale();
            if scale != 1.0 {
                let derived = Analysis::tension_column(name);
                if columns.contains(&derived) {
                    return Err(err(
                        m.name.span(),
                        format!(
                            "[[analysis.muscle]] #{} (`{name}`): with scale = {scale} the run gains the column `{derived}` (the pulling tension in N), but a trace column of that name exists already (a [[record]] of link.toml or model.toml, or a default body record); rename the muscle or that record",
                            i + 1
                        ),
                    ));
                }
            }
            muscles.push((name.clone(), column(&what, &m.force)?, scale));
        }
        let mut joints = Vec::new();
        for (i, j) in self.joints.iter().enumerate() {
            let name = j.name.get_ref();
            let what = format!("[[analysis.joint]] #{} (`{name}`) trace", i + 1);
            joints.push((name.clone(), column(&what, &j.trace)?));
        }
        let cycle = match &self.cycle {
            None => None,
            Some(c) => {
                let Some((_, col)) = neurons.iter().find(|(n, _)| n == c.neuron.get_ref()) else {
                    let known: Vec<&str> = neurons.iter().map(|(n, _)| n.as_str()).collect();
                    return Err(err(
                        c.neuron.span(),
                        format!(
                            "[analysis.cycle] neuron: `{}` is not one of the [[analysis.neuron]] names ({})",
                            c.neuron.get_ref(),
                            if known.is_empty() {
                                "none declared".to_string()
                            } else {
                                known.join(", ")
                            }
                        ),
                    ));
                };
                Some((col.clone(), number(&c.after_ms, 0.0), number(&c.level, 0.0)))
            }
        };
        let mut ranges = Vec::new();
        for r in &self.ranges {
            ranges.push(column("[analysis] ranges", r)?);
        }
        Ok(Analysis {
            start_ms: self.start_ms.as_ref().map(|s| *s.get_ref()),
            spike_level: number(&self.spike_level, 0.0),
            neurons,
            muscles,
            joints,
            cycle,
            ranges,
        })
    }
}

/// Times of the upward crossings of `level` (x[i] < level ≤ x[i+1]), linearly interpolated between
/// the samples.
pub fn upward_crossings(t: &[f64], x: &[f64], level: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..x.len().min(t.len()) {
        let (a, b) = (x[i - 1], x[i]);
        if a < level && b >= level {
            out.push(t[i - 1] + (level - a) * (t[i] - t[i - 1]) / (b - a));
        }
    }
    out
}

/// Index of the first sample that `keep` accepts and no other accepted sample is `better` than.
fn arg_best(
    x: &[f64],
    keep: impl Fn(usize) -> bool,
    better: impl Fn(f64, f64) -> bool,
) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &v) in x.iter().enumerate() {
        if keep(i) && !v.is_nan() && best.is_none_or(|b| better(v, x[b])) {
            best = Some(i);
        }
    }
    best
}

/// Mean and coefficient of variation (population standard deviation / mean) of the intervals
/// between successive times.
pub fn period_stats(times: &[f64]) -> (Option<f64>, Option<f64>) {
    let periods: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if periods.is_empty() {
        return (None, None);
    }
    let n = periods.len() as f64;
    let mean = periods.iter().sum::<f64>() / n;
    if periods.len() < 2 {
        return (Some(mean), None);
    }
    let var = periods.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / n;
    (Some(mean), Some(var.sqrt() / mean))
}

impl Analysis {
    /// The column of the pulling tension in N of a muscle whose force column needs a scale.
    fn tension_column(muscle: &str) -> String {
        format!("{muscle}_pull")
    }

    /// Adds the derived trace columns (the pulling tension in N of every muscle whose force column
    /// has a scale other than 1), so the figure shows forces in N.
    pub fn add_derived_traces(&self, traces: &mut Traces) {
        let names = traces.names.clone();
        for (derived, col, scale) in self.derived_columns(&names) {
            if let Some(f) = traces.column(col) {
                // `+ 0.0`: no force gives 0, not the -0 of a negative scale
                let values = f.iter().map(|x| scale * x + 0.0).collect();
                traces.push(derived, values);
            }
        }
    }

    /// The derived columns [`Analysis::add_derived_traces`] adds to traces with the columns
    /// `names`: (its name, the force column, the scale).
    pub fn derived_columns<'a>(
        &'a self,
        names: &'a [String],
    ) -> impl Iterator<Item = (String, &'a str, f64)> + 'a {
        self.muscles.iter().filter_map(move |(name, col, scale)| {
            let derived = Analysis::tension_column(name);
            let wanted = *scale != 1.0 && names.contains(col) && !names.contains(&derived);
            wanted.then_some((derived, col.as_str(), *scale))
        })
    }

    /// The figure: neuron voltages on top, muscle tensions (N) in the middle, joint angles below.
    pub fn figure_spec(&self, title: &str) -> FigureSpec {
        let mut panels = Vec::new();
        if !self.neurons.is_empty() {
            panels.push(PanelSpec {
                y_label: "V (mV)".into(),
                columns: self.neurons.iter().map(|(_, c)| c.clone()).collect(),
            });
        }
        if !self.muscles.is_empty() {
            panels.push(PanelSpec {
                y_label: "force (N)".into(),
                columns: self
                    .muscles
                    .iter()
                    .map(|(n, c, s)| {
                        if *s == 1.0 {
                            c.clone()
                        } else {
                            Analysis::tension_column(n)
                        }
                    })
                    .collect(),
            });
        }
        for (name, col) in &self.joints {
            panels.push(PanelSpec {
                y_label: format!("{name} (rad)"),
                columns: vec![col.clone()],
            });
        }
        FigureSpec {
            title: title.to_string(),
            panels,
        }
    }

    /// The summary entries (`spikes`, `spike_times_ms`, `muscles`, `joint`, `cycle`, `ranges`,
    /// `analysis_window_ms`) computed from the traces of a run. Columns missing from `traces` give
    /// `null` values.
    pub fn summarize(&self, traces: &Traces) -> serde_json::Map<String, Value> {
        let t = &traces.t;
        let start = self.start_ms;
        let in_window = |i: usize| start.is_none_or(|s| t[i] > s);
        let at = |i: Option<usize>| i.map(|i| t[i]);
        let mut out = serde_json::Map::new();

        if !self.neurons.is_empty() {
            let mut counts = serde_json::Map::new();
            let mut times = serde_json::Map::new();
            for (name, col) in &self.neurons {
                let up = traces
                    .column(col)
                    .map(|v| upward_crossings(t, v, self.spike_level))
                    .unwrap_or_default();
                counts.insert(name.clone(), json!(up.len()));
                times.insert(name.clone(), json!(up));
            }
            out.insert("spikes".into(), Value::Object(counts));
            out.insert("spike_times_ms".into(), Value::Object(times));
        }
        if !self.muscles.is_empty() {
            let mut m = serde_json::Map::new();
            for (name, col, scale) in &self.muscles {
                let entry = match traces.column(col) {
                    Some(f) => {
                        let tension: Vec<f64> = f.iter().map(|x| scale * x).collect();
                        let i = arg_best(&tension, in_window, |a, b| a > b);
                        json!({
                            "peak_force_N": i.map(|i| tension[i]),
                            "peak_time_ms": at(i),
                            "trace": col,
                            "scale": scale,
                        })
                    }
                    None => json!({ "peak_force_N": null, "peak_time_ms": null, "trace": col }),
                };
                m.insert(name.clone(), entry);
            }
            out.insert("muscles".into(), Value::Object(m));
        }
        if !self.joints.is_empty() {
            let mut j = serde_json::Map::new();
            for (name, col) in &self.joints {
                let (lo, hi) = match traces.column(col) {
                    Some(q) => (
                        arg_best(q, in_window, |a, b| a < b).map(|i| (q[i], t[i])),
                        arg_best(q, in_window, |a, b| a > b).map(|i| (q[i], t[i])),
                    ),
                    None => (None, None),
                };
                j.insert(
                    name.clone(),
                    json!({
                        "min_rad": lo.map(|x| x.0),
                        "min_time_ms": lo.map(|x| x.1),
                        "max_rad": hi.map(|x| x.0),
                        "max_time_ms": hi.map(|x| x.1),
                        "trace": col,
                    }),
                );
            }
            out.insert("joint".into(), Value::Object(j));
        }
        if let Some((col, after, level)) = &self.cycle {
            let up: Vec<f64> = traces
                .column(col)
                .map(|v| upward_crossings(t, v, *level))
                .unwrap_or_default()
                .into_iter()
                .filter(|&x| x > *after)
                .collect();
            let (period, cv) = period_stats(&up);
            let periods: Vec<f64> = up.windows(2).map(|w| w[1] - w[0]).collect();
            out.insert(
                "cycle".into(),
                json!({
                    "period_ms": period,
                    "cv": cv,
                    "count": up.len(),
                    "crossings_ms": up,
                    "periods_ms": periods,
                    "trace": col,
                    "after_ms": after,
                    "level": level,
                }),
            );
        }
        if !self.ranges.is_empty() {
            let mut r = serde_json::Map::new();
            for col in &self.ranges {
                let (lo, hi) = match traces.column(col) {
                    Some(q) => (
                        arg_best(q, in_window, |a, b| a < b).map(|i| q[i]),
                        arg_best(q, in_window, |a, b| a > b).map(|i| q[i]),
                    ),
                    None => (None, None),
                };
                r.insert(col.clone(), json!({ "min": lo, "max": hi }));
            }
            out.insert("ranges".into(), Value::Object(r));
        }
        let end = t.last().copied();
        out.insert(
            "analysis_window_ms".into(),
            json!([
                start.unwrap_or_else(|| t.first().copied().unwrap_or(0.0)),
                end
            ]),
        );
        out
    }
}

/// A value for the terminal: 3 decimals, or 3 significant digits where those would show 0.000.
fn value(x: f64) -> String {
    if x != 0.0 && x.abs() < 0.0005 {
        format!("{x:.2e}")
    } else {
        format!("{:.3}", x + 0.0)
    }
}

/// A time for the terminal: to 0.001 ms, without trailing zeros beyond the first decimal
/// (`6511.2`, `640.0`, `0.025`).
fn time_ms(t: f64) -> String {
    let text = format!("{t:.3}");
    let trimmed = text.trim_end_matches('0');
    if trimmed.ends_with('.') {
        format!("{trimmed}0")
    } else {
        trimmed.to_string()
    }
}

/// The results of [`Analysis::summarize`] in lines for the terminal, e.g.
/// `spikes: n1 3, n2 3` / `extensor peak 0.229 N at 6511.2 ms; flexor peak 0.375 N at 8430.3 ms` /
/// `hip -0.384 rad (8504.5 ms) … 0.121 rad (6589.6 ms)` / `cycle 3554.769 ms, CV 0.023 %, 3 crossings`.
/// Entries the summary lacks (or without a value) are left out.
pub fn results_lines(summary: &serde_json::Map<String, Value>) -> Vec<String> {
    let num = |v: &Value, key: &str| v.get(key).and_then(Value::as_f64);
    let mut lines = Vec::new();
    if let Some([Some(start), Some(end)]) = summary
        .get("analysis_window_ms")
        .and_then(Value::as_array)
        .map(|w| {
            [
                w.first().and_then(Value::as_f64),
                w.get(1).and_then(Value::as_f64),
            ]
        })
        && start >= end
    {
        lines.push(format!(
            "the analysis starts at {} ms, after the run's end ({} ms): no peaks or ranges",
            time_ms(start),
            time_ms(end)
        ));
    }
    if let Some(Value::Object(spikes)) = summary.get("spikes") {
        let each: Vec<String> = spikes.iter().map(|(n, c)| format!("{n} {c}")).collect();
        lines.push(format!("spikes: {}", each.join(", ")));
    }
    if let Some(Value::Object(muscles)) = summary.get("muscles") {
        let each: Vec<String> = (muscles.iter())
            .filter_map(|(n, m)| {
                let (f, t) = (num(m, "peak_force_N")?, num(m, "peak_time_ms")?);
                Some(format!("{n} peak {} N at {} ms", value(f), time_ms(t)))
            })
            .collect();
        if !each.is_empty() {
            lines.push(each.join("; "));
        }
    }
    if let Some(Value::Object(joints)) = summary.get("joint") {
        for (n, j) in joints {
            let (Some(lo), Some(tlo), Some(hi), Some(thi)) = (
                num(j, "min_rad"),
                num(j, "min_time_ms"),
                num(j, "max_rad"),
                num(j, "max_time_ms"),
            ) else {
                continue;
            };
            lines.push(format!(
                "{n} {} rad ({} ms) … {} rad ({} ms)",
                value(lo),
                time_ms(tlo),
                value(hi),
                time_ms(thi)
            ));
        }
    }
    if let Some(c) = summary.get("cycle") {
        let count = c.get("count").and_then(Value::as_u64).unwrap_or(0);
        match (num(c, "period_ms"), num(c, "cv")) {
            (Some(p), Some(cv)) => lines.push(format!(
                "cycle {} ms, CV {:.3} %, {count} crossings",
                time_ms(p),
                100.0 * cv
            )),
            _ => lines.push(format!("cycle: {count} crossings, too few for a period")),
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_lines_read_the_summary() {
        let s = json!({
            "spikes": {"n1": 3, "n2": 2},
            "muscles": {"extensor": {"peak_force_N": 0.2289, "peak_time_ms": 6511.2},
                        "flexor": {"peak_force_N": null, "peak_time_ms": null}},
            "joint": {"hip": {"min_rad": -0.3839, "min_time_ms": 8504.5,
                              "max_rad": 0.1211, "max_time_ms": 6589.6}},
            "cycle": {"period_ms": 3554.77, "cv": 0.000233, "count": 3},
        });
        let lines = results_lines(s.as_object().unwrap());
        assert_eq!(
            lines,
            [
                "spikes: n1 3, n2 2",
                "extensor peak 0.229 N at 6511.2 ms",
                "hip -0.384 rad (8504.5 ms) … 0.121 rad (6589.6 ms)",
                "cycle 3554.77 ms, CV 0.023 %, 3 crossings",
            ]
        );
        // a joint that hardly moves, a run of one step
        let still = json!({
            "joint": {"hip": {"min_rad": -1.2e-5, "min_time_ms": 0.025,
                              "max_rad": 0.0, "max_time_ms": 0.0}},
            "analysis_window_ms": [640.0, 0.025],
        });
        assert_eq!(
            results_lines(still.as_object().unwrap()),
            [
                "the analysis starts at 640.0 ms, after the run's end (0.025 ms): no peaks or ranges",
                "hip -1.20e-5 rad (0.025 ms) … 0.000 rad (0.0 ms)",
            ]
        );
        let none = json!({"cycle": {"period_ms": null, "cv": null, "count": 1}});
        assert_eq!(
            results_lines(none.as_object().unwrap()),
            ["cycle: 1 crossings, too few for a period"]
        );
        let short = json!({"analysis_window_ms": [640.0, 300.0]});
        assert_eq!(
            results_lines(short.as_object().unwrap()),
            ["the analysis starts at 640.0 ms, after the run's end (300.0 ms): no peaks or ranges"]
        );
    }

    #[test]
    fn crossings_are_interpolated_and_only_upward() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let x = [-1.0, 1.0, 3.0, -3.0, 0.0];
        assert_eq!(upward_crossings(&t, &x, 0.0), vec![0.5, 4.0]);
        assert_eq!(upward_crossings(&t, &x, 2.0), vec![1.5]);
    }

    #[test]
    fn period_and_cv() {
        assert_eq!(period_stats(&[1.0]), (None, None));
        assert_eq!(period_stats(&[1.0, 3.0]), (Some(2.0), None));
        let (p, cv) = period_stats(&[0.0, 9.0, 20.0]);
        assert_eq!(p, Some(10.0));
        assert!((cv.unwrap() - 0.1).abs() < 1e-12);
    }

    fn spec(text: &str) -> AnalysisSpec {
        #[derive(Deserialize)]
        struct W {
            analysis: AnalysisSpec,
        }
        toml::from_str::<W>(text).unwrap().analysis
    }

    #[test]
    fn summary_of_a_small_run() {
        let text = r#"
[analysis]
start_ms = 0.5
[[analysis.neuron]]
name = "a"
trace = "va"
[[analysis.muscle]]
name = "m"
force = "F"
scale = -2
[[analysis.joint]]
name = "hip"
trace = "q"
[analysis.cycle]
neuron = "a"
after_ms = 0.1
"#;
        let cols: Vec<String> = ["va", "F", "q"].iter().map(|s| s.to_string()).collect();
        let a = spec(text)
            .resolve(Path::new("link.toml"), text, &cols)
            .unwrap();
        let mut tr = Traces {
            names: cols.clone(),
            t: vec![0.0, 1.0, 2.0, 3.0, 4.0],
            columns: vec![
                vec![-1.0, 1.0, -1.0, 1.0, -1.0],
                vec![-9.0, -1.0, -3.0, -2.0, 0.0],
                vec![5.0, 0.1, -0.2, 0.3, 0.0],
            ],
        };
        let s = a.summarize(&tr);
        assert_eq!(s["spikes"]["a"], json!(2));
        // the t = 0 sample is outside the window: its larger pull (18 N) does not count
        assert_eq!(s["muscles"]["m"]["peak_force_N"], json!(6.0));
        assert_eq!(s["muscles"]["m"]["peak_time_ms"], json!(2.0));
        assert_eq!(s["joint"]["hip"]["max_rad"], json!(0.3));
        assert_eq!(s["joint"]["hip"]["max_time_ms"], json!(3.0));
        assert_eq!(s["joint"]["hip"]["min_rad"], json!(-0.2));
        assert_eq!(s["cycle"]["count"], json!(2));
        assert_eq!(s["cycle"]["period_ms"], json!(2.0));
        a.add_derived_traces(&mut tr);
        assert_eq!(tr.column("m_pull").unwrap()[0], 18.0);
        // no force, no pull: 0 (not -0, which traces.csv would write as "-0")
        assert!(tr.column("m_pull").unwrap()[4].is_sign_positive());
        let fig = a.figure_spec("x");
        assert_eq!(fig.panels.len(), 3);
        assert_eq!(fig.panels[1].columns, vec!["m_pull".to_string()]);
    }

    #[test]
    fn unknown_columns_are_named_with_a_suggestion() {
        let text = "[analysis]\n[[analysis.neuron]]\nname = \"a\"\ntrace = \"n1_vv\"\n";
        let cols = vec!["n1_v".to_string(), "hip".to_string()];
        let e = spec(text)
            .resolve(Path::new("link.toml"), text, &cols)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("link.toml:4:9:"), "{e}");
        assert!(e.contains("did you mean `n1_v`"), "{e}");
        let text = "[analysis]\n[analysis.cycle]\nneuron = \"n9\"\n";
        let e = spec(text)
            .resolve(Path::new("link.toml"), text, &cols)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("not one of the [[analysis.neuron]] names"),
            "{e}"
        );
    }
}

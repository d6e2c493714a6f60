//! FUNCTION_TABLE values from the model file (`[function_tables.<mechanism>.<function>]`,
//! docs/model-format.md), written into the globals the lowering reserved for them
//! (`crate::mech::ftable`: `_ft_<f>_n`, `_ft_<f>_x`, `_ft_<f>_y` for one argument; `_ft_<f>_n1`,
//! `_ft_<f>_n2`, `_ft_<f>_x1`, `_ft_<f>_x2`, `_ft_<f>_y` row-major for two). NEURON users fill the
//! same tables from hoc/Python with `table_<f>_<suffix>(…)` before running; here it happens while
//! the model is built, so the values are in place before INITIAL. A table a mechanism in use
//! declares but the model file does not supply is an error, because every call of it would fail.

use super::MechSet;
use super::model::{ModelError, unknown};
use crate::mech::ftable::{CAP_1D, CAP_2D};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One table: exactly one of `value` (a constant function), `x`+`y` / `x1`+`x2`+`y` (the points),
/// or `csv` (a file with the points).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    pub value: Option<f64>,
    /// Abscissae of a one-argument table, strictly increasing.
    pub x: Option<Vec<f64>>,
    /// Abscissae of the first / second argument of a two-argument table.
    pub x1: Option<Vec<f64>>,
    pub x2: Option<Vec<f64>>,
    /// Values: a list for one argument, a list of rows (one per `x1`, each with one value per
    /// `x2`) for two.
    pub y: Option<TableValues>,
    /// A CSV file (relative to the model file): `x,y` lines for one argument; for two, a first
    /// row `<anything>,x2…` and then one row `x1,y…` per first-argument point.
    pub csv: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum TableValues {
    List(Vec<f64>),
    Rows(Vec<Vec<f64>>),
}

/// A table's points, checked and ready to be written.
#[derive(Debug)]
enum Points {
    One {
        x: Vec<f64>,
        y: Vec<f64>,
    },
    Two {
        x1: Vec<f64>,
        x2: Vec<f64>,
        y: Vec<f64>,
    },
}

/// The FUNCTION_TABLEs of a mechanism: name and number of arguments, from its globals.
fn declared_tables(set: &MechSet) -> Vec<(String, u32)> {
    let ir = set.exe.ir();
    let has = |name: &str| ir.global(name).is_some();
    let mut out = Vec::new();
    for g in &ir.globals {
        let Some(rest) = g.name.strip_prefix("_ft_") else {
            continue;
        };
        if let Some(f) = rest.strip_suffix("_n1")
            && has(&format!("_ft_{f}_x1"))
            && has(&format!("_ft_{f}_y"))
        {
            out.push((f.to_string(), 2));
        } else if let Some(f) = rest.strip_suffix("_n")
            && has(&format!("_ft_{f}_x"))
            && has(&format!("_ft_{f}_y"))
        {
            out.push((f.to_string(), 1));
        }
    }
    out
}

/// Fills every FUNCTION_TABLE of the mechanisms in use from `specs`; errors name the key.
pub(crate) fn fill(
    file: &Path,
    specs: &BTreeMap<String, BTreeMap<String, TableSpec>>,
    sets: &mut [MechSet],
) -> Result<(), ModelError> {
    for (mech, tables) in specs {
        let Some(set) = sets.iter_mut().find(|s| s.name() == mech) else {
            let with_tables: Vec<String> = sets
                .iter()
                .filter(|s| !declared_tables(s).is_empty())
                .map(|s| s.name().to_string())
                .collect();
            return Err(ModelError::new(
                file,
                format!("function_tables.{mech}"),
                format!(
                    "{} (only mechanisms the model uses can have tables)",
                    unknown("mechanism with a FUNCTION_TABLE", mech, &with_tables)
                ),
            ));
        };
        let declared = declared_tables(set);
        for (f, spec) in tables {
            let key = format!("function_tables.{mech}.{f}");
            let Some(&(_, args)) = declared.iter().find(|(name, _)| name == f) else {
                let names: Vec<String> = declared.iter().map(|(n, _)| n.clone()).collect();
                return Err(ModelError::new(
                    file,
                    key,
                    unknown(&format!("FUNCTION_TABLE of `{mech}`"), f, &names),
                ));
            };
            let points = points(file, &key, spec, args)?;
            write(set, f, &points);
        }
    }
    for set in sets.iter() {
        let mech = set.name();
        for (f, _) in declared_tables(set) {
            if !specs.get(mech).is_some_and(|t| t.contains_key(&f)) {
                return Err(ModelError::new(
                    file,
                    format!("function_tables.{mech}.{f}"),
                    format!(
                        "FUNCTION_TABLE {f} of mechanism {mech} has no values: add \
                         [function_tables.{mech}.{f}] with `value = …`, `x`/`y` lists or `csv = \"file.csv\"`"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The checked points of one table.
fn points(file: &Path, key: &str, spec: &TableSpec, args: u32) -> Result<Points, ModelError> {
    let error = |k: &str, msg: String| {
        let full = if k.is_empty() {
            key.to_string()
        } else {
            format!("{key}.{k}")
        };
        ModelError::new(file, full, msg)
    };
    let err = |k: &str, msg: String| Err(error(k, msg));
    let given: Vec<&str> = [
        ("value", spec.value.is_some()),
        ("x", spec.x.is_some()),
        ("x1", spec.x1.is_some()),
        ("x2", spec.x2.is_some()),
        ("y", spec.y.is_some()),
        ("csv", spec.csv.is_some()),
    ]
    .iter()
    .filter(|(_, g)| *g)
    .map(|(k, _)| *k)
    .collect();
    let expected = if args == 1 {
        "`value = …`, or `x = […]` and `y = […]`, or `csv = \"file.csv\"`"
    } else {
        "`value = …`, or `x1 = […]`, `x2 = […]` and `y = [[…], …]` (one row per x1), or `csv = \"file.csv\"`"
    };
    let points = if let Some(value) = spec.value {
        if given.len() > 1 {
            return err(
                "",
                format!(
                    "`value` makes a constant function; it cannot be combined with {}",
                    given
                        .iter()
                        .filter(|k| **k != "value")
                        .map(|k| format!("`{k}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            );
        }
        if !value.is_finite() {
            return err("value", format!("expected a finite number, got {value}"));
        }
        if args == 1 {
            Points::One {
                x: vec![0.0],
                y: vec![value],
            }
        } else {
            Points::Two {
                x1: vec![0.0],
                x2: vec![0.0],
                y: vec![value],
            }
        }
    } else if let Some(csv) = &spec.csv {
        if given.len() > 1 {
            return err(
                "",
                format!("`csv` supplies the whole table; remove the other keys ({expected})"),
            );
        }
        let base = file.parent().unwrap_or(Path::new("."));
        let path = base.join(csv);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| error("csv", format!("cannot read `{}`: {e}", path.display())))?;
        read_csv(&text, args).map_err(|m| error("csv", format!("`{}`: {m}", path.display())))?
    } else if args == 1 {
        if spec.x1.is_some() || spec.x2.is_some() {
            return err(
                "",
                format!("this FUNCTION_TABLE has one argument: expected {expected}"),
            );
        }
        let (Some(x), Some(y)) = (&spec.x, &spec.y) else {
            return err("", format!("expected {expected}"));
        };
        let TableValues::List(y) = y else {
            return err(
                "y",
                "expected a list of numbers (one argument: one value per x)".into(),
            );
        };
        Points::One {
            x: x.clone(),
            y: y.clone(),
        }
    } else {
        if spec.x.is_some() {
            return err(
                "x",
                format!("this FUNCTION_TABLE has two arguments: expected {expected}"),
            );
        }
        let (Some(x1), Some(x2), Some(y)) = (&spec.x1, &spec.x2, &spec.y) else {
            return err("", format!("expected {expected}"));
        };
        let TableValues::Rows(rows) = y else {
            return err(
                "y",
                "expected a list of rows (two arguments: one row per x1, each with one value per x2)"
                    .into(),
            );
        };
        if rows.len() != x1.len() {
            return err(
                "y",
                format!(
                    "expected {} rows (one per x1 point), got {}",
                    x1.len(),
                    rows.len()
                ),
            );
        }
        if let Some((i, row)) = rows.iter().enumerate().find(|(_, r)| r.len() != x2.len()) {
            return err(
                &format!("y[{i}]"),
                format!(
                    "expected {} values (one per x2 point), got {}",
                    x2.len(),
                    row.len()
                ),
            );
        }
        Points::Two {
            x1: x1.clone(),
            x2: x2.clone(),
            y: rows.concat(),
        }
    };
    check(&points).map_err(|(k, m)| error(k, m))?;
    Ok(points)
}

/// Lengths, limits, finiteness and increasing abscissae.
fn check(points: &Points) -> Result<(), (&'static str, String)> {
    let axis = |k: &'static str, x: &[f64], cap: u32| -> Result<(), (&'static str, String)> {
        if x.is_empty() {
            return Err((k, "expected at least one point".into()));
        }
        if x.len() > cap as usize {
            return Err((
                k,
                format!(
                    "{} points, but a table holds at most {cap} per argument",
                    x.len()
                ),
            ));
        }
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err((k, format!("expected finite numbers, got {v}")));
        }
        if let Some(i) = (1..x.len()).find(|&i| x[i] <= x[i - 1]) {
            return Err((
                k,
                format!(
                    "the points must increase strictly, but {k}[{i}] = {} follows {}",
                    x[i],
                    x[i - 1]
                ),
            ));
        }
        Ok(())
    };
    let values = |y: &[f64]| -> Result<(), (&'static str, String)> {
        match y.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(("y", format!("expected finite numbers, got {v}"))),
            None => Ok(()),
        }
    };
    match points {
        Points::One { x, y } => {
            axis("x", x, CAP_1D)?;
            if y.len() != x.len() {
                return Err((
                    "y",
                    format!(
                        "{} values for {} x points; expected one value per point",
                        y.len(),
                        x.len()
                    ),
                ));
            }
            values(y)
        }
        Points::Two { x1, x2, y } => {
            axis("x1", x1, CAP_2D)?;
            axis("x2", x2, CAP_2D)?;
            values(y)
        }
    }
}

/// Parses a table's CSV text (comma-separated, `#` comments, blank lines ignored; a first line
/// that is not numeric is a header in the one-argument form).
fn read_csv(text: &str, args: u32) -> Result<Points, String> {
    let mut rows = csv_rows(text);
    let number = csv_number;
    if args == 1 {
        if let Some((_, first)) = rows.first()
            && first.iter().any(|c| c.parse::<f64>().is_err())
        {
            rows.remove(0);
        }
        if rows.is_empty() {
            return Err(
                "no rows of numbers (only a header, comments or blank lines): expected at least \
                 one point `x,y`"
                    .into(),
            );
        }
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (line, cells) in &rows {
            if cells.len() != 2 {
                return Err(format!(
                    "line {line}: expected two columns `x,y`, got {}",
                    cells.len()
                ));
            }
            x.push(number(*line, cells[0])?);
            y.push(number(*line, cells[1])?);
        }
        return Ok(Points::One { x, y });
    }
    let Some(((_, head), body)) = rows.split_first() else {
        return Err("empty file; expected a row `<corner>,x2…` and rows `x1,y…`".into());
    };
    let head_line = rows[0].0;
    if body.is_empty() {
        return Err(format!(
            "line {head_line} is the only row: expected rows `x1,y…` after it, at least one"
        ));
    }
    let x2: Vec<f64> = head[1..]
        .iter()
        .map(|c| number(head_line, c))
        .collect::<Result<_, _>>()?;
    let (mut x1, mut y) = (Vec::new(), Vec::new());
    for (line, cells) in body {
        if cells.len() != x2.len() + 1 {
            return Err(format!(
                "line {line}: expected {} columns (x1 and one value per x2), got {}",
                x2.len() + 1,
                cells.len()
            ));
        }
        x1.push(number(*line, cells[0])?);
        for c in &cells[1..] {
            y.push(number(*line, c)?);
        }
    }
    Ok(Points::Two { x1, x2, y })
}

/// The lines of CSV text that hold something (comma-separated cells, trimmed; `#` starts a
/// comment; blank lines skipped), each with its line number (from 1). Also read by `super::play`.
/// A byte-order mark before the first line (Excel's "CSV UTF-8") is dropped, and so are double
/// quotes around a cell (`"t","amp"`, `"1.5"`); quotes cannot protect a comma inside a cell.
pub(crate) fn csv_rows(text: &str) -> Vec<(usize, Vec<&str>)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    fn unquote(cell: &str) -> &str {
        let cell = cell.trim();
        match cell.strip_prefix('"').and_then(|c| c.strip_suffix('"')) {
            Some(inner) => inner.trim(),
            None => cell,
        }
    }
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if !line.is_empty() {
            rows.push((i + 1, line.split(',').map(unquote).collect()));
        }
    }
    rows
}

/// A CSV cell as a finite number, or the error naming its line.
pub(crate) fn csv_number(line: usize, cell: &str) -> Result<f64, String> {
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!(
            "line {line}: expected a finite number, got `{cell}`"
        )),
        Err(_) => Err(format!("line {line}: expected a number, got `{cell}`")),
    }
}

/// Writes the points into the mechanism's table globals.
fn write(set: &mut MechSet, f: &str, points: &Points) {
    let ir = set.exe.ir();
    let slot = |suffix: &str| {
        ir.global(&format!("_ft_{f}_{suffix}"))
            .map(|g| g as usize)
            .expect("declared_tables found this global")
    };
    match points {
        Points::One { x, y } => {
            let (n, gx, gy) = (slot("n"), slot("x"), slot("y"));
            set.globals[n] = x.len() as f64;
            set.globals[gx..gx + x.len()].copy_from_slice(x);
            set.globals[gy..gy + y.len()].copy_from_slice(y);
        }
        Points::Two { x1, x2, y } => {
            let (n1, n2, g1, g2, gy) = (slot("n1"), slot("n2"), slot("x1"), slot("x2"), slot("y"));
            set.globals[n1] = x1.len() as f64;
            set.globals[n2] = x2.len() as f64;
            set.globals[g1..g1 + x1.len()].copy_from_slice(x1);
            set.globals[g2..g2 + x2.len()].copy_from_slice(x2);
            set.globals[gy..gy + y.len()].copy_from_slice(y);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Points, read_csv};

    #[test]
    fn csv_one_argument_skips_header_and_comments() {
        let p = read_csv("v,tau\n# comment\n-80, 1.5\n\n0,2\n", 1).unwrap();
        let Points::One { x, y } = p else {
            panic!("one-argument table expected")
        };
        assert_eq!(x, vec![-80.0, 0.0]);
        assert_eq!(y, vec![1.5, 2.0]);
        assert!(read_csv("1,2,3\n", 1).unwrap_err().contains("line 1"));
    }

    #[test]
    fn csv_nan_and_infinity_are_refused_at_their_line() {
        for bad in ["nan", "inf", "-inf", "NaN"] {
            let e = read_csv(&format!("x,y\n1,2\n3,{bad}\n"), 1).unwrap_err();
            assert!(e.contains("line 3") && e.contains("finite"), "{bad}: {e}");
            let e = read_csv(&format!("c,0\n{bad},1\n"), 2).unwrap_err();
            assert!(e.contains("line 2") && e.contains("finite"), "{bad}: {e}");
        }
    }

    #[test]
    fn csv_byte_order_mark_and_quotes_are_dropped() {
        for text in [
            "\u{feff}v,tau\n-80,1.5\n0,2\n",
            "\"v\",\"tau\"\n\"-80\",\"1.5\"\n0, \" 2 \"\n",
            "\u{feff}\"v\",\"tau\"\n-80,1.5\n0,2\n",
        ] {
            let Points::One { x, y } = read_csv(text, 1).unwrap() else {
                panic!("one-argument table expected")
            };
            assert_eq!((x, y), (vec![-80.0, 0.0], vec![1.5, 2.0]), "{text:?}");
        }
        let Points::Two { x2, .. } = read_csv("\u{feff}\"c\",\"0\",10\n-1,1,2\n", 2).unwrap()
        else {
            panic!("two-argument table expected")
        };
        assert_eq!(x2, vec![0.0, 10.0]);
    }

    #[test]
    fn csv_with_only_a_header_says_so() {
        let e = read_csv("\u{feff}v,tau\n# none yet\n", 1).unwrap_err();
        assert!(e.contains("expected at least one point"), "{e}");
        let e = read_csv("c,0,10\n", 2).unwrap_err();
        assert!(e.contains("line 1 is the only row"), "{e}");
    }

    #[test]
    fn csv_two_arguments_are_row_major() {
        let p = read_csv("x1\\x2,0,10\n-1,1,2\n1,3,4\n", 2).unwrap();
        let Points::Two { x1, x2, y } = p else {
            panic!("two-argument table expected")
        };
        assert_eq!(x1, vec![-1.0, 1.0]);
        assert_eq!(x2, vec![0.0, 10.0]);
        assert_eq!(y, vec![1.0, 2.0, 3.0, 4.0]);
        assert!(
            read_csv("c,0,10\n-1,1\n", 2)
                .unwrap_err()
                .contains("line 2")
        );
    }
}

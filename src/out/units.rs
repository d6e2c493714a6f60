//! The traces' column names and units, for summary.json's `columns` and `units` (traces.npy has
//! no header of its own). A unit is a string, or `null` where sinew does not know one.

use crate::mech::ir::IonField;
use crate::sim::{Simulation, VarRef};
use serde_json::{Map, Value};

/// The unit of the time column `t`.
pub const TIME: &str = "ms";

/// The unit of a neural variable, NEURON's: `t` ms; a membrane potential mV; an ion's reversal
/// potential mV, concentrations mM and summed current mA/cm2; a mechanism's variable the unit its
/// .mod file declares for it (a current's is NEURON's, mA/cm2 or nA, whatever the declaration
/// says: see the lowering), or `None` when it declares none.
pub fn of_var(sim: &Simulation, r: VarRef) -> Option<String> {
    let ir = |mech: u32| sim.mechs.get(mech as usize).map(|m| m.exe.ir());
    match r {
        VarRef::Time => Some(TIME.into()),
        VarRef::V(_) => Some("mV".into()),
        VarRef::Column { mech, column, .. } => ir(mech)?.columns.get(column as usize)?.unit.clone(),
        VarRef::Global { mech, global } => ir(mech)?.globals.get(global as usize)?.unit.clone(),
        VarRef::Ion { field, .. } => Some(
            match field {
                IonField::E => "mV",
                IonField::Ci | IonField::Co => "mM",
                IonField::I => "mA/cm2",
                IonField::Didv => "S/cm2",
            }
            .into(),
        ),
    }
    .map(|u| u.trim().to_string())
    .filter(|u| !u.is_empty())
}

/// The units of the simulation's recordings (model.toml `[[record]]`), in their order.
pub fn of_recordings(sim: &Simulation) -> Vec<Option<String>> {
    (sim.recorder.refs.iter())
        .map(|&r| of_var(sim, r))
        .collect()
}

/// Adds `columns` (`t`, then `names`: the columns of traces.csv and traces.npy, in order) and
/// `units` (each column's unit, or `null`; `units[k]` is that of `names[k]`, missing ones `null`)
/// to a summary. Existing keys of those names are replaced.
pub fn describe_columns(
    summary: &mut Map<String, Value>,
    names: &[String],
    units: &[Option<String>],
) {
    let mut columns = vec![Value::String("t".into())];
    let mut by_name = Map::new();
    by_name.insert("t".into(), Value::String(TIME.into()));
    for (k, name) in names.iter().enumerate() {
        columns.push(Value::String(name.clone()));
        let unit = units.get(k).cloned().flatten();
        by_name.insert(name.clone(), unit.map_or(Value::Null, Value::String));
    }
    summary.insert("columns".into(), Value::Array(columns));
    summary.insert("units".into(), Value::Object(by_name));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_start_with_t_and_units_default_to_null() {
        let mut s = Map::new();
        let names = ["v".to_string(), "x".to_string()];
        describe_columns(&mut s, &names, &[Some("mV".into())]);
        assert_eq!(s["columns"], serde_json::json!(["t", "v", "x"]));
        assert_eq!(
            s["units"],
            serde_json::json!({"t": "ms", "v": "mV", "x": null})
        );
    }
}

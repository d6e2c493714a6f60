//! The RANDOM streams of a model's instances (NEURON 9's `RANDOM` variables,
//! `crate::mech::random123`), with the ids NEURON gives them when it builds the model as
//! tests/neuron/harness.py does.
//!
//! NEURON makes a stream for every RANDOM variable of an instance when it allocates the instance
//! (`nrn_alloc`), in the order the variables are declared, and numbers them (1, 0, n) with one
//! counter for the whole process, n = 1, 2, …. The harness (like a NEURON script that builds the
//! model in the file's order) inserts the density mechanisms section by section, each section's
//! mechanisms in the order `[section.insert]` lists them, and NEURON allocates a section's
//! segments from the last to the first; then it makes the `[[point]]` entries in order, then the
//! `[[artificial]]` ones. A `random = { var = [id1, id2, id3] }` key of a point or artificial cell
//! then sets that variable's ids and restarts its sequence at 0 (`set_ids` and `set_seq(0)`).

use super::model::{ModelError, ModelFile};
use crate::mech::random123::Random123;
use std::collections::HashMap;
use std::path::Path;

/// How many stream numbers of the process's counter NEURON 9.0.2 uses up when it loads the
/// mechanism (measured: one per RANDOM variable of a mechanism with a STATE, whether a density
/// mechanism, point process or artificial cell; none for one without a STATE), so that the first
/// instance's streams are numbered after those of every such mechanism loaded
/// (models/validation/random123_state, random123_state_vars). Counted over the model's
/// mechanisms, as the harness loads them; a NEURON library compiled from a folder that also holds
/// unused such mechanisms numbers every stream later (docs/model-format.md, Random numbers).
pub fn streams_used_at_load(ir: &crate::mech::ir::Mechanism) -> u32 {
    use crate::mech::ir::VarClass;
    let has_state = ir.columns.iter().any(|c| c.class == VarClass::State);
    if has_state {
        ir.randoms.len() as u32
    } else {
        0
    }
}

/// `streams[mech][instance][variable]` for the mechanisms in simulation order: `randoms[m]` are
/// mechanism m's RANDOM variables, `counts[m]` its number of instances, `mech_index` the
/// mechanisms by name, `used_at_load` the stream numbers NEURON used up loading them
/// ([`streams_used_at_load`]). sinew's instances of a density mechanism follow the sections in order and
/// each section's segments in order; those of a point process or artificial cell, the entries.
pub fn streams(
    file: &Path,
    model: &ModelFile,
    randoms: &[Vec<String>],
    counts: &[usize],
    mech_index: &HashMap<String, usize>,
    used_at_load: u32,
) -> Result<Vec<Vec<Vec<Random123>>>, ModelError> {
    let gix = model.simulation.random123_globalindex;
    let mut out: Vec<Vec<Vec<Random123>>> = (counts.iter().zip(randoms))
        .map(|(&n, vars)| vec![Vec::with_capacity(vars.len()); n])
        .collect();
    let mut made: u32 = used_at_load;
    let mut make = |out: &mut Vec<Vec<Vec<Random123>>>, m: usize, instance: usize| {
        let n = randoms.get(m).map_or(0, Vec::len);
        if let Some(slot) = out.get_mut(m).and_then(|s| s.get_mut(instance)) {
            for _ in 0..n {
                made = made.wrapping_add(1);
                slot.push(Random123::new([1, 0, made], gix));
            }
        }
    };
    let mut first = vec![0usize; counts.len()];
    for s in &model.sections {
        let in_file_order = s.insert_order.len() == s.insert.len()
            && s.insert_order.iter().all(|n| s.insert.contains_key(n));
        let order: Vec<&String> = if in_file_order {
            s.insert_order.iter().collect()
        } else {
            s.insert.keys().collect()
        };
        let nseg = s.nseg as usize;
        for name in order {
            let Some(&m) = mech_index.get(name) else {
                continue;
            };
            for j in (0..nseg).rev() {
                make(&mut out, m, first[m] + j);
            }
            first[m] += nseg;
        }
    }
    let entries = (model.points.iter().enumerate())
        .map(|(i, p)| (format!("point[{i}]"), &p.mechanism, &p.random))
        .chain(
            (model.artificials.iter().enumerate())
                .map(|(i, a)| (format!("artificial[{i}]"), &a.mechanism, &a.random)),
        );
    let mut chosen = Vec::new();
    for (key, mech, random) in entries {
        let Some(&m) = mech_index.get(mech) else {
            continue;
        };
        let instance = first[m];
        first[m] += 1;
        make(&mut out, m, instance);
        for (var, &ids) in random {
            let vars = randoms.get(m).map(Vec::as_slice).unwrap_or(&[]);
            let Some(v) = vars.iter().position(|r| r == var) else {
                let have = if vars.is_empty() {
                    "it has none".to_string()
                } else {
                    format!("it has {}", vars.join(", "))
                };
                return Err(ModelError::new(
                    file,
                    format!("{key}.random.{var}"),
                    format!("`{mech}` has no RANDOM variable `{var}` ({have})"),
                ));
            };
            chosen.push((m, instance, v, ids));
        }
    }
    for (m, instance, v, ids) in chosen {
        if let Some(r) = (out.get_mut(m))
            .and_then(|s| s.get_mut(instance))
            .and_then(|s| s.get_mut(v))
        {
            r.set_ids(ids);
            r.set_seq(0.0);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ids NEURON 9.0.2 gave this build (printed with `get_ids` after the harness built it):
    /// soma ranrec 1, 2; dend(5/6) ranrec 3, 4, (1/2) 5, 6, (1/6) 7, 8; aran 9, 10, 11 likewise;
    /// the RanPP 12 (b set to 3, 1, 4), the NetStims 14 and 15 (13 was RanPP's b).
    #[test]
    fn default_ids_follow_neurons_allocation_order() {
        let text = "\
[[section]]\nname = \"soma\"\n[section.insert.hh]\n[section.insert.ranrec]\n\
[[section]]\nname = \"dend\"\nnseg = 3\n[section.insert.ranrec]\n[section.insert.aran]\n\
[[point]]\nname = \"pp\"\nmechanism = \"RanPP\"\nat = \"dend(0.5)\"\nrandom = { b = [3, 1, 4] }\n\
[[artificial]]\nname = \"a\"\nmechanism = \"NetStim\"\n\
[[artificial]]\nname = \"b\"\nmechanism = \"NetStim\"\n";
        let file = Path::new("m.toml");
        let model = match super::super::model::parse(file, text) {
            Ok(m) => m,
            Err(e) => panic!("{e}"),
        };
        // simulation order: aran, hh, ranrec, RanPP, NetStim (any order works)
        let names = ["aran", "hh", "ranrec", "RanPP", "NetStim"];
        let mech_index: HashMap<String, usize> = (names.iter().enumerate())
            .map(|(i, n)| (n.to_string(), i))
            .collect();
        let vars: [&[&str]; 5] = [&["q"], &[], &["r1", "r2"], &["a", "b"], &["ranvar"]];
        let randoms: Vec<Vec<String>> = (vars.iter())
            .map(|v| v.iter().map(|s| s.to_string()).collect())
            .collect();
        let counts = [3, 1, 4, 1, 2];
        let s = match streams(file, &model, &randoms, &counts, &mech_index, 0) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        let id3 = |m: usize, i: usize| -> Vec<u32> { s[m][i].iter().map(|r| r.ids()[2]).collect() };
        assert_eq!(id3(2, 0), [1, 2]); // soma
        assert_eq!([id3(2, 1), id3(2, 2), id3(2, 3)], [[7, 8], [5, 6], [3, 4]]); // dend 1/6, 1/2, 5/6
        assert_eq!([id3(0, 0), id3(0, 1), id3(0, 2)], [[11], [10], [9]]);
        assert_eq!(s[3][0][0].ids(), [1, 0, 12]);
        assert_eq!(s[3][0][1].ids(), [3, 1, 4]);
        assert_eq!([id3(4, 0), id3(4, 1)], [[14], [15]]);
        assert!(id3(1, 0).is_empty());
        // two loaded mechanisms with RANDOM and a STATE used up 1 and 2 (NEURON 9.0.2 printed
        // 3 for the first NetStim after loading two such mechanisms)
        let later = match streams(file, &model, &randoms, &counts, &mech_index, 2) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(later[2][0][0].ids(), [1, 0, 3]);
        assert_eq!(later[4][1][0].ids(), [1, 0, 17]);
    }
}

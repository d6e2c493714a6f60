//! "Did you mean …?" suggestions for unknown names, shared by every part that reports one (the
//! checker, the model file, the linking file, the `[analysis]` section), and the wording of the two
//! TOML files' type errors.

/// Edit distance with adjacent transpositions (optimal string alignment): insertions, deletions,
/// substitutions and swaps of two neighbouring chars cost 1, so `hpi` is one edit from `hip`.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    // rows i - 2, i - 1 and i of the distance table
    let mut before: Vec<usize> = vec![0; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let subst = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            let mut d = subst.min(prev[j] + 1).min(cur[j - 1] + 1);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d = d.min(before[j - 2] + 1);
            }
            cur[j] = d;
        }
        std::mem::swap(&mut before, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidate `name` was most likely meant to be, if any is plausible:
///
/// 1. the same name in another case (`Hip` for `hip`);
/// 2. else the name with a component put before its last one (`soma(0.5).hh.gnabar` for
///    `soma(0.5).gnabar`, `stretch_receptor.x10` for `x10`): a variable named without its
///    mechanism;
/// 3. else the closest by [`edit_distance`] (case ignored) when at most a third of the name's chars
///    (and at least 1) are edited and not every char is (`a0` is no typo of `xm`);
/// 4. else the shortest candidate that starts with the name (`xm_init` for `xm`), for names of two
///    chars or more.
///
/// Ties go to the earlier candidate; a candidate equal to `name` is skipped.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let candidates: Vec<&'a str> = candidates.into_iter().collect();
    if let Some(c) = closest_first(name, &candidates) {
        return Some(c);
    }
    let lower = name.to_lowercase();
    let chars = name.chars().count();
    let limit = (chars / 3).max(1);
    let mut best: Option<(usize, &str)> = None;
    let mut prefixed: Option<&str> = None;
    for c in candidates {
        if c == name {
            continue;
        }
        let c_lower = c.to_lowercase();
        let d = edit_distance(&lower, &c_lower);
        if d <= limit && d < chars && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
        if chars >= 2
            && c_lower.starts_with(&lower)
            && prefixed.is_none_or(|p| c.chars().count() < p.chars().count())
        {
            prefixed = Some(c);
        }
    }
    best.map(|(_, c)| c).or(prefixed)
}

/// Rules 1 and 2 of [`closest`] before the others.
fn closest_first<'a>(name: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let lower = name.to_lowercase();
    if let Some(c) = candidates
        .iter()
        .find(|c| **c != name && c.to_lowercase() == lower)
    {
        return Some(c);
    }
    let (head, last) = match name.rsplit_once('.') {
        Some((head, last)) => (Some(head), last),
        None => (None, name),
    };
    candidates.iter().copied().find(|c| {
        let Some(rest) = c.strip_suffix(last).and_then(|r| r.strip_suffix('.')) else {
            return false;
        };
        match head {
            // `head.` + one component
            Some(head) => rest
                .strip_prefix(head)
                .and_then(|r| r.strip_prefix('.'))
                .is_some_and(|m| !m.is_empty() && !m.contains('.')),
            None => !rest.is_empty() && !rest.contains('.'),
        }
    })
}

/// A TOML deserialisation message in the file's words rather than Rust's: serde says `expected
/// f64` or `expected u32` for a value of the wrong type.
pub fn toml_message(message: &str) -> String {
    let words = [
        ("expected f64", "expected a number"),
        ("expected usize", "expected a whole number (0 or more)"),
        ("expected u64", "expected a whole number (0 or more)"),
        ("expected u32", "expected a whole number (0 or more)"),
        ("expected u8", "expected a whole number (0 or more)"),
        ("expected i64", "expected a whole number"),
        ("expected i32", "expected a whole number"),
    ];
    let mut out = message.trim().to_string();
    for (rust, file) in words {
        out = out.replace(rust, file);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_counts_a_swap_of_neighbours_as_one_edit() {
        assert_eq!(edit_distance("gnabar", "gnbar"), 1);
        assert_eq!(edit_distance("hpi", "hip"), 1);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("abc", ""), 3);
    }

    #[test]
    fn closest_prefers_case_then_typos_then_prefixes() {
        assert_eq!(closest("Hip", ["knee", "hip"]), Some("hip"));
        assert_eq!(closest("gnabr", ["gkbar", "gnabar", "el"]), Some("gnabar"));
        assert_eq!(closest("flexr", ["extensor", "flexor"]), Some("flexor"));
        assert_eq!(closest("xm", ["a0", "b0", "xm_init", "xm_i"]), Some("xm_i"));
        assert_eq!(closest("x", ["abc", "xy"]), None);
        assert_eq!(closest("x", ["y"]), None);
        assert_eq!(closest("hip", ["hip"]), None);
    }

    #[test]
    fn a_variable_named_without_its_mechanism_gets_the_mechanism() {
        let known = [
            "v",
            "stretch_receptor.L",
            "stretch_receptor.x10",
            "yt_muscle.L",
        ];
        assert_eq!(closest("x10", known), Some("stretch_receptor.x10"));
        let at = [
            "m(0.5).v",
            "m(0.5).stretch_receptor.L",
            "m(0.5).stretch_receptor.x10",
        ];
        assert_eq!(
            closest("m(0.5).x10", at),
            Some("m(0.5).stretch_receptor.x10")
        );
        // only one component in between, and only before the last one
        assert_eq!(closest("x10", ["a.b.x10"]), None);
        assert_eq!(closest("m(0.5).x10", ["n(0.5).sr.x10"]), None);
    }
}

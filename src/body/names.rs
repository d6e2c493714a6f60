//! "Did you mean …?" for unknown names: the closest known name by edit distance.

pub use crate::names::edit_distance;

/// The known name closest to `name`, if it is close enough to be a plausible typo (at most a third of
/// the name's length, and at least 2, edits away; case differences count as half).
pub fn closest<'a>(name: &str, known: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(2);
    let mut best: Option<(usize, &str)> = None;
    for k in known {
        let d =
            edit_distance(name, k).min(edit_distance(&name.to_lowercase(), &k.to_lowercase()) + 1);
        if d <= limit && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, k));
        }
    }
    best.map(|(_, k)| k)
}

/// "unknown tendon `flexr`; did you mean `flexor`? (the model has: extensor, flexor)".
pub fn unknown(what: &str, name: &str, known: &[String]) -> String {
    let mut msg = format!("unknown {what} `{name}`");
    if let Some(c) = closest(name, known.iter().map(String::as_str)) {
        msg.push_str(&format!("; did you mean `{c}`?"));
    }
    if known.is_empty() {
        msg.push_str(&format!(" (the model has no {what}s)"));
    } else {
        msg.push_str(&format!(" (the model has: {})", known.join(", ")));
    }
    msg
}

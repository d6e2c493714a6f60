//! "Did you mean …?" messages for unknown body and link names (the rule: [`crate::names::closest`]).

pub use crate::names::closest;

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

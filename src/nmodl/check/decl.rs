//! The form of a PARAMETER, ASSIGNED or STATE declaration as nocmodl 9.0.2 reads it: which parts a
//! block's declarations may have, and in which order (measured on nocmodl; sinew's grammar accepts
//! the parts in any order so that a misplaced one gets this message instead of a syntax error).
//!
//! ```text
//! PARAMETER  name[n] = value (unit) <lo, hi>        (no `= value` for an array)
//! ASSIGNED   name[n] FROM lo TO hi (unit)
//! STATE      name[n] FROM lo TO hi START s (unit) <tol>
//! ```

use super::*;

/// One part of a declaration after its name (and array size).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Part {
    Value,
    FromTo,
    Start,
    Unit,
    Limits,
    Tolerance,
}

impl Part {
    fn written(self) -> &'static str {
        match self {
            Part::Value => "`= value`",
            Part::FromTo => "`FROM lo TO hi`",
            Part::Start => "`START value`",
            Part::Unit => "the unit `(…)`",
            Part::Limits => "limits `<lo, hi>`",
            Part::Tolerance => "a tolerance `<tol>`",
        }
    }

    /// What a declaration in a block other than the one that takes this part should do instead.
    fn instead(self, class: VarClass) -> &'static str {
        match (self, class) {
            (Part::Value, VarClass::State) => {
                "give the initial value in INITIAL (or with `START value`)"
            }
            (Part::Value, _) => "give the value in INITIAL, or declare it a PARAMETER",
            (Part::Start, VarClass::Parameter) => {
                "START gives a STATE's initial value; a PARAMETER's is `= value`"
            }
            (Part::Start, _) => "START gives a STATE's initial value; set this one in INITIAL",
            (Part::Tolerance, _) => "an absolute tolerance is only for a STATE (CVODE's)",
            (Part::Limits, _) => "limits `<lo, hi>` (a GUI hint) are only for a PARAMETER",
            (Part::FromTo, _) => "FROM … TO … is only for ASSIGNED and STATE",
            (Part::Unit, _) => "",
        }
    }
}

/// The parts a block's declarations may have, in nocmodl's order.
fn parts_of(class: VarClass) -> &'static [Part] {
    match class {
        VarClass::Parameter => &[Part::Value, Part::Unit, Part::Limits],
        VarClass::Assigned => &[Part::FromTo, Part::Unit],
        VarClass::State => &[Part::FromTo, Part::Start, Part::Unit, Part::Tolerance],
        _ => &[],
    }
}

/// "a PARAMETER", "an ASSIGNED".
fn a(block: &str) -> String {
    let article = if block.starts_with('A') { "an" } else { "a" };
    format!("{article} {block}")
}

fn block_name(class: VarClass) -> &'static str {
    match class {
        VarClass::Parameter => "PARAMETER",
        VarClass::Assigned => "ASSIGNED",
        _ => "STATE",
    }
}

impl Checker<'_> {
    /// Errors for a declaration with a part its block does not take, an array PARAMETER with a
    /// value, or parts out of nocmodl's order (all syntax errors of nocmodl's, but for START and
    /// a tolerance in ASSIGNED, which it refuses with messages of its own).
    pub(super) fn declaration_form(&mut self, d: &VarDecl, class: VarClass) {
        let mut parts: Vec<(Part, Span)> = Vec::new();
        parts.extend(d.value.as_ref().map(|n| (Part::Value, n.span)));
        parts.extend(d.from_to.as_ref().map(|(lo, _)| (Part::FromTo, lo.span)));
        parts.extend(d.start.as_ref().map(|n| (Part::Start, n.span)));
        parts.extend(d.unit.as_ref().map(|u| (Part::Unit, u.span)));
        parts.extend(d.limits.as_ref().map(|(lo, _)| (Part::Limits, lo.span)));
        parts.extend(d.abstol.as_ref().map(|n| (Part::Tolerance, n.span)));
        let allowed = parts_of(class);
        let block = block_name(class);
        let name = &d.name.name;
        for &(part, span) in &parts {
            if !allowed.contains(&part) {
                self.emit(
                    Diagnostic::error(
                        "declaration-form",
                        format!(
                            "{} is not allowed in {} declaration",
                            part.written(),
                            a(block)
                        ),
                    )
                    .with_label(span, format!("in the declaration of `{name}`"))
                    .with_help(format!("nocmodl refuses it too; {}", part.instead(class))),
                );
                return;
            }
        }
        if let (Some(size), Some(value)) = (&d.array, &d.value) {
            self.emit(
                Diagnostic::error(
                    "declaration-form",
                    format!(
                        "the array PARAMETER `{name}[{}]` cannot have a value",
                        size.text
                    ),
                )
                .with_label(value.span, "a value for every element is not allowed")
                .with_help(
                    "nocmodl refuses it too; the elements start at 0: set them in INITIAL, or \
                     give them in the model file (`name = [v1, v2, …]`)",
                ),
            );
            return;
        }
        parts.sort_by_key(|(_, span)| span.start);
        let rank = |p: Part| allowed.iter().position(|&a| a == p);
        for w in parts.windows(2) {
            let ((first, _), (second, span)) = (w[0], w[1]);
            if rank(second) < rank(first) {
                let order: Vec<&str> = allowed.iter().map(|p| p.written()).collect();
                self.emit(
                    Diagnostic::error(
                        "declaration-form",
                        format!(
                            "{} must come before {} in {} declaration",
                            second.written(),
                            first.written(),
                            a(block)
                        ),
                    )
                    .with_label(span, format!("in the declaration of `{name}`"))
                    .with_help(format!(
                        "nocmodl reads the parts in one order: the name, then {}",
                        order.join(", then ")
                    )),
                );
                return;
            }
        }
    }
}

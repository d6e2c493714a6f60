//! .mod text → AST. The pest grammar (`grammar/nmodl.pest`) recognises the file; this module turns the
//! pest tree into [`ast`](super::ast) nodes with spans, resolves INCLUDE (loading the included files into
//! the [`SourceMap`]), substitutes DEFINEs, and turns pest's failures into diagnostics worded for the
//! people who write .mod files.
//!
//! What the tree keeps and drops (consumers can rely on this):
//! - `INCLUDE "f"` becomes [`ItemKind::Include`] holding the included file's items (spans in that file);
//!   they are not also spliced into the module: use [`Module::flat_items`]. Lookup: the including file's
//!   folder, then [`ParseOptions::include_paths`] in order. Cycles and missing files are diagnostics.
//! - `DEFINE N 4`: later uses of `N` in array sizes and expressions are replaced by the number (a
//!   negative value becomes unary minus applied to the number); the `Define` item stays.
//! - COMMENT blocks become `Comment` items/statements at top level and in statement blocks (a COMMENT
//!   inside a statement is moved after it); inside NEURON/PARAMETER/… blocks they are dropped. `:` and `?`
//!   comments are dropped. UNITSON/UNITSOFF are items at top level and dropped inside blocks.
//! - `else if` is an `If` whose `otherwise` block holds exactly one `If`.
//! - A UNITS constant with a plain number (`FARADAY = 96485.3 (coulomb)`) stores the number as the text
//!   of `UnitDef::Constant::value` (it means the same as the unit `(96485.3)`).
//! - Unary `+` is dropped. Reaction `->` may have an empty right-hand side (`~ A -> (k)`, nocmodl's form).
//!
//! Limits (each reported as a diagnostic, never a crash): brackets nested deeper than 100, expression
//! trees taller than 400, blocks nested deeper than 100, `else if` chains longer than 1000, INCLUDEs
//! nested deeper than 32.

use super::ast::*;
use super::diag::Diagnostic;
use super::source::{FileId, SourceMap, Span};
use pest::Parser as _;
use pest::iterators::Pair;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/nmodl.pest"]
struct NmodlParser;

/// Where INCLUDE looks after the including file's folder (in order): the folders of `MODL_INCLUDES`.
#[derive(Clone, Debug, Default)]
pub struct ParseOptions {
    pub include_paths: Vec<PathBuf>,
}

impl ParseOptions {
    /// The include folders named by a colon-separated list such as the `MODL_INCLUDES` variable.
    pub fn from_modl_includes(value: &str) -> ParseOptions {
        let include_paths = value
            .split(':')
            .filter(|s| !s.is_empty())
            .map(PathBuf::from)
            .collect();
        ParseOptions { include_paths }
    }
}

/// Brackets (`(`, `[`, `{`) may nest this deep; deeper input is refused before pest sees it.
const MAX_NESTING: usize = 100;
/// Expression trees may be this deep (long operator chains count too). The passes recurse on the
/// tree: a 990-term chain parses, lowers and runs in the interpreter on a 2 MB test thread
/// (tests/lower_constructs.rs), and `sinew check` / `sinew run` (JIT and --interp) handled chains of
/// 4400 terms of `+ - ^` and unary `-` under the main thread's 8 MB when tried at a larger limit.
const MAX_EXPR_DEPTH: usize = 1000;
/// The largest array a declaration (PARAMETER, ASSIGNED, STATE, LOCAL) may have: a larger one would
/// make every instance (or the LOCAL's storage) absurdly large — `x[2000000000]` asked for 16 GB per
/// instance and hung. NEURON has no such limit; no real model comes near it.
pub const MAX_ARRAY_SIZE: usize = 1_000_000;
/// Statement blocks (and `else if` chains) may nest this deep.
const MAX_BLOCK_DEPTH: usize = 100;
/// `if … else if …` chains may be this long (real files have chains of 70 and more).
const MAX_ELSE_CHAIN: usize = 1000;
/// INCLUDEs may nest this deep.
const MAX_INCLUDE_DEPTH: usize = 32;

/// Parses one loaded file. Included files are loaded into `sources` too.
pub fn parse(
    sources: &mut SourceMap,
    file: FileId,
    options: &ParseOptions,
) -> Result<Module, Vec<Diagnostic>> {
    if file.0 as usize >= sources.files().len() {
        return Err(vec![Diagnostic::error(
            "internal",
            format!("no file with id {} was loaded", file.0),
        )]);
    }
    let mut ctx = Ctx {
        sources,
        options,
        defines: HashMap::new(),
        stack: Vec::new(),
        diags: Vec::new(),
        file,
        block_depth: 0,
        expr_too_deep: false,
    };
    let items = ctx.parse_file(file, None);
    if ctx.diags.iter().any(|d| d.is_error()) {
        return Err(ctx.diags);
    }
    match items {
        Some(items) => Ok(Module { items }),
        None => Err(ctx.diags),
    }
}

/// Parses a string as a .mod file in a fresh [`SourceMap`]: a convenience for tests and tools.
pub fn parse_str(name: &str, text: &str) -> Result<Module, Vec<Diagnostic>> {
    let mut sources = SourceMap::new();
    let file = sources.add(name, text);
    parse(&mut sources, file, &ParseOptions::default())
}

struct Ctx<'a> {
    sources: &'a mut SourceMap,
    options: &'a ParseOptions,
    defines: HashMap<String, Number>,
    /// Canonical paths of the files being parsed, outermost first (include cycle guard).
    stack: Vec<PathBuf>,
    diags: Vec<Diagnostic>,
    file: FileId,
    block_depth: usize,
    expr_too_deep: bool,
}

type P<'i> = Pair<'i, Rule>;

fn is_keyword(rule: Rule) -> bool {
    // The keyword rules are named `kw_*`; they carry no information beyond their presence.
    let name = format!("{rule:?}");
    name.starts_with("kw_")
}

/// The children of a pair without keywords and COMMENT blocks.
fn kids<'i>(p: &P<'i>) -> Vec<P<'i>> {
    p.clone()
        .into_inner()
        .filter(|c| c.as_rule() != Rule::comment_block && !is_keyword(c.as_rule()))
        .collect()
}

/// COMMENT blocks inside a statement or item (not inside its nested `{ }` blocks, which keep their own).
fn collect_comments(p: &P<'_>, out: &mut Vec<(String, Span, usize)>, file: FileId) {
    // A worklist, not recursion: the pairs of a long `else if` chain nest thousands deep.
    let mut pending: Vec<P<'_>> = p.clone().into_inner().rev().collect();
    while let Some(c) = pending.pop() {
        match c.as_rule() {
            Rule::comment_block => {
                let text = c
                    .clone()
                    .into_inner()
                    .find(|x| x.as_rule() == Rule::comment_text);
                let text = text.map(|t| t.as_str().to_string()).unwrap_or_default();
                let s = c.as_span();
                out.push((text, Span::new(file, s.start(), s.end()), s.start()));
            }
            Rule::block => {}
            _ => pending.extend(c.into_inner().rev()),
        }
    }
}

impl Ctx<'_> {
    fn span(&self, p: &P<'_>) -> Span {
        let s = p.as_span();
        Span::new(self.file, s.start(), s.end())
    }

    /// The span of a pair without the whitespace and comments it may end in (for underlining).
    fn text_span(&self, p: &P<'_>) -> Span {
        let s = p.as_span();
        let text = s.as_str();
        let mut end = text.trim_end().len();
        // A statement pair can swallow a trailing `: comment`; stop at the last line's code.
        if let Some(nl) = text[..end].rfind('\n')
            && text[nl..end].trim_start().starts_with([':', '?'])
        {
            end = text[..nl].trim_end().len();
        }
        Span::new(self.file, s.start(), s.start() + end)
    }

    fn error(&mut self, span: Span, message: impl Into<String>, label: impl Into<String>) {
        self.diags
            .push(Diagnostic::error("syntax", message).with_label(span, label));
    }

    /// Reads, checks and builds one file (the top-level one or an included one).
    fn parse_file(&mut self, file: FileId, include_site: Option<Span>) -> Option<Vec<Item>> {
        let text = self.sources.file(file).text.clone();
        let path = self.sources.file(file).path.clone();
        let key = std::fs::canonicalize(&path).unwrap_or(path);
        if self.stack.contains(&key) {
            let chain: Vec<String> = self.stack.iter().map(|p| p.display().to_string()).collect();
            let mut d = Diagnostic::error(
                "include-cycle",
                format!("{} includes itself", key.display()),
            )
            .with_help(format!(
                "include chain: {} → {}",
                chain.join(" → "),
                key.display()
            ));
            if let Some(site) = include_site {
                d = d.with_label(site, "this INCLUDE closes the cycle");
            }
            self.diags.push(d);
            return None;
        }
        let saved_file = self.file;
        self.file = file;
        self.stack.push(key);
        let result = self.parse_text(&text);
        self.stack.pop();
        self.file = saved_file;
        result
    }

    fn parse_text(&mut self, text: &str) -> Option<Vec<Item>> {
        let scan = scan(text);
        if let Some(d) = self.scan_problem(text, &scan) {
            self.diags.push(d);
            return None;
        }
        let pairs = match NmodlParser::parse(Rule::file, text) {
            Ok(p) => p,
            Err(e) => {
                let d = self.syntax_error(text, e, &scan);
                self.diags.push(d);
                return None;
            }
        };
        let file_pair = pairs.into_iter().next()?;
        Some(self.items(&file_pair))
    }

    // ------------------------------------------------------------------------------------------------
    // Items

    fn items(&mut self, file_pair: &P<'_>) -> Vec<Item> {
        let mut items = Vec::new();
        for p in file_pair.clone().into_inner() {
            match p.as_rule() {
                Rule::EOI => {}
                Rule::comment_block => {
                    let text = p
                        .clone()
                        .into_inner()
                        .find(|x| x.as_rule() == Rule::comment_text);
                    let text = text.map(|t| t.as_str().to_string()).unwrap_or_default();
                    items.push(Item {
                        kind: ItemKind::Comment(text),
                        span: self.span(&p),
                    });
                }
                _ if is_keyword(p.as_rule()) => {}
                _ => {
                    let span = self.span(&p);
                    if let Some(kind) = self.item(&p) {
                        items.push(Item { kind, span });
                    }
                    let declarative = matches!(
                        p.as_rule(),
                        Rule::neuron_block
                            | Rule::units_block
                            | Rule::constant_block
                            | Rule::parameter_block
                            | Rule::assigned_block
                            | Rule::state_block
                            | Rule::independent_block
                    );
                    if !declarative {
                        let mut found = Vec::new();
                        collect_comments(&p, &mut found, self.file);
                        for (text, span, _) in found {
                            items.push(Item {
                                kind: ItemKind::Comment(text),
                                span,
                            });
                        }
                    }
                }
            }
        }
        items
    }

    fn item(&mut self, p: &P<'_>) -> Option<ItemKind> {
        let k = kids(p);
        Some(match p.as_rule() {
            Rule::title => {
                let text = p
                    .clone()
                    .into_inner()
                    .find(|x| x.as_rule() == Rule::title_text);
                ItemKind::Title(
                    text.map(|t| t.as_str().trim().to_string())
                        .unwrap_or_default(),
                )
            }
            Rule::verbatim => ItemKind::Verbatim(verbatim_text(p)),
            Rule::unitson => ItemKind::UnitsOn,
            Rule::unitsoff => ItemKind::UnitsOff,
            Rule::include_item => return self.include(p),
            Rule::define_item => {
                let name = self.ident(k.first()?);
                let value = self.signed_number(k.get(1)?);
                self.defines.insert(name.name.clone(), value.clone());
                ItemKind::Define { name, value }
            }
            Rule::local_stmt => ItemKind::Local(self.local_decls(p)),
            Rule::neuron_block => {
                ItemKind::Neuron(k.iter().filter_map(|s| self.neuron_stmt(s)).collect())
            }
            Rule::units_block => {
                ItemKind::Units(k.iter().filter_map(|s| self.unit_def(s)).collect())
            }
            Rule::constant_block => {
                ItemKind::Constant(k.iter().filter_map(|s| self.constant_decl(s)).collect())
            }
            Rule::parameter_block => {
                ItemKind::Parameter(k.iter().filter_map(|s| self.var_decl(s)).collect())
            }
            Rule::assigned_block => {
                ItemKind::Assigned(k.iter().filter_map(|s| self.var_decl(s)).collect())
            }
            Rule::state_block => {
                ItemKind::State(k.iter().filter_map(|s| self.var_decl(s)).collect())
            }
            Rule::independent_block => {
                ItemKind::Independent(k.iter().filter_map(|s| self.indep_decl(s)).collect())
            }
            Rule::initial_block => ItemKind::Initial(self.block(k.first()?)),
            Rule::breakpoint_block => ItemKind::Breakpoint {
                body: self.block(k.first()?),
                equation_keyword: p.as_str().starts_with("EQUATION"),
            },
            Rule::derivative_block => ItemKind::Derivative(self.named_block(&k)?),
            Rule::kinetic_block => ItemKind::Kinetic(self.named_block(&k)?),
            Rule::linear_block => ItemKind::Linear(self.named_block(&k)?),
            Rule::nonlinear_block => ItemKind::NonLinear(self.named_block(&k)?),
            Rule::discrete_block => ItemKind::Discrete(self.named_block(&k)?),
            Rule::function_def => ItemKind::Function(self.function(&k)?),
            Rule::procedure_def => ItemKind::Procedure(self.function(&k)?),
            Rule::function_table => {
                let name = self.ident(k.first()?);
                let params = self.params(k.get(1)?);
                let unit = k.get(2).map(|u| self.unit(u));
                ItemKind::FunctionTable(FunctionTable { name, params, unit })
            }
            Rule::net_receive => {
                let mut params = Vec::new();
                let mut body = None;
                for c in &k {
                    match c.as_rule() {
                        Rule::params => params = self.params(c),
                        Rule::block => body = Some(self.block(c)),
                        _ => {}
                    }
                }
                ItemKind::NetReceive(NetReceive {
                    params,
                    body: body?,
                })
            }
            Rule::before_block | Rule::after_block => {
                let when = Ident {
                    name: k.first()?.as_str().to_string(),
                    span: self.span(k.first()?),
                };
                let body = self.block(k.get(1)?);
                if p.as_rule() == Rule::before_block {
                    ItemKind::Before { when, body }
                } else {
                    ItemKind::After { when, body }
                }
            }
            Rule::constructor_block => ItemKind::Constructor(self.block(k.first()?)),
            Rule::destructor_block => ItemKind::Destructor(self.block(k.first()?)),
            _ => return None,
        })
    }

    fn include(&mut self, p: &P<'_>) -> Option<ItemKind> {
        let span = self.span(p);
        let name = string_text(kids(p).first()?);
        if self.stack.len() >= MAX_INCLUDE_DEPTH {
            self.diags.push(
                Diagnostic::error(
                    "include",
                    format!("INCLUDEs nest more than {MAX_INCLUDE_DEPTH} deep"),
                )
                .with_label(span, "this INCLUDE is too deep"),
            );
            return None;
        }
        let here = self.sources.file(self.file).path.clone();
        let mut places: Vec<PathBuf> = Vec::new();
        let wanted = Path::new(&name);
        if wanted.is_absolute() {
            places.push(wanted.to_path_buf());
        } else {
            let dir = here.parent().map(Path::to_path_buf).unwrap_or_default();
            places.push(dir.join(wanted));
            for inc in &self.options.include_paths {
                places.push(inc.join(wanted));
            }
        }
        let Some(found) = places.iter().find(|p| p.is_file()).cloned() else {
            let looked: Vec<String> = places.iter().map(|p| p.display().to_string()).collect();
            self.diags.push(
                Diagnostic::error(
                    "include-not-found",
                    format!("cannot find the included file \"{name}\""),
                )
                .with_label(span, "included here")
                .with_help(format!("looked in: {}", looked.join(", ")))
                .with_help(
                    "add its folder to MODL_INCLUDES (colon-separated) or put it next to this file",
                ),
            );
            return None;
        };
        let id = match self.sources.load(&found) {
            Ok(id) => id,
            Err(e) => {
                self.diags.push(
                    Diagnostic::error("include-not-found", e).with_label(span, "included here"),
                );
                return None;
            }
        };
        let items = self.parse_file(id, Some(span))?;
        Some(ItemKind::Include { file: name, items })
    }

    fn named_block(&mut self, k: &[P<'_>]) -> Option<NamedBlock> {
        let name = self.ident(k.first()?);
        let mut solvefor = Vec::new();
        let mut body = None;
        for c in &k[1..] {
            match c.as_rule() {
                Rule::solvefor => solvefor = self.ident_list(kids(c).first()?),
                Rule::block => body = Some(self.block(c)),
                _ => {}
            }
        }
        Some(NamedBlock {
            name,
            solvefor,
            body: body?,
        })
    }

    fn function(&mut self, k: &[P<'_>]) -> Option<Function> {
        let name = self.ident(k.first()?);
        let params = self.params(k.get(1)?);
        let mut unit = None;
        let mut body = None;
        for c in &k[2..] {
            match c.as_rule() {
                Rule::unit => unit = Some(self.unit(c)),
                Rule::block => body = Some(self.block(c)),
                _ => {}
            }
        }
        Some(Function {
            name,
            params,
            unit,
            body: body?,
        })
    }

    fn params(&mut self, p: &P<'_>) -> Vec<Param> {
        kids(p)
            .iter()
            .filter(|c| c.as_rule() == Rule::param)
            .filter_map(|c| {
                let k = kids(c);
                let name = self.ident(k.first()?);
                let unit = k.get(1).map(|u| self.unit(u));
                Some(Param { name, unit })
            })
            .collect()
    }

    // ------------------------------------------------------------------------------------------------
    // NEURON, UNITS, declarations

    fn neuron_stmt(&mut self, p: &P<'_>) -> Option<NeuronStmt> {
        let span = self.span(p);
        let k = kids(p);
        let list = |ctx: &mut Self| k.first().map(|l| ctx.ident_list(l)).unwrap_or_default();
        let kind = match p.as_rule() {
            Rule::mechanism => {
                let text = p.as_str();
                let kind = if text.starts_with("SUFFIX") {
                    MechanismKind::Suffix
                } else if text.starts_with("POINT_PROCESS") {
                    MechanismKind::PointProcess
                } else {
                    MechanismKind::ArtificialCell
                };
                NeuronStmtKind::Mechanism {
                    kind,
                    name: self.ident(k.first()?),
                }
            }
            Rule::useion => {
                let mut u = UseIon {
                    ion: self.ident(k.first()?),
                    read: vec![],
                    write: vec![],
                    valence: None,
                    represents: None,
                };
                for c in &k[1..] {
                    let ck = kids(c);
                    match c.as_rule() {
                        Rule::useion_read => u.read.extend(self.ident_list(ck.first()?)),
                        Rule::useion_write => u.write.extend(self.ident_list(ck.first()?)),
                        Rule::useion_valence => u.valence = Some(self.signed_number(ck.first()?)),
                        Rule::useion_represents => {
                            u.represents = Some(ck.first()?.as_str().to_string())
                        }
                        _ => {}
                    }
                }
                NeuronStmtKind::UseIon(u)
            }
            Rule::range_stmt => NeuronStmtKind::Range(list(self)),
            Rule::global_stmt => NeuronStmtKind::Global(list(self)),
            Rule::nonspecific_stmt => NeuronStmtKind::NonspecificCurrent(list(self)),
            Rule::electrode_stmt => NeuronStmtKind::ElectrodeCurrent(list(self)),
            Rule::pointer_stmt => NeuronStmtKind::Pointer(list(self)),
            Rule::bbcorepointer_stmt => NeuronStmtKind::BbcorePointer(list(self)),
            Rule::external_stmt => NeuronStmtKind::External(list(self)),
            Rule::threadsafe_stmt => NeuronStmtKind::ThreadSafe(list(self)),
            Rule::random_stmt => NeuronStmtKind::Random(list(self)),
            Rule::represents_stmt => NeuronStmtKind::Represents(k.first()?.as_str().to_string()),
            _ => return None,
        };
        Some(NeuronStmt { kind, span })
    }

    fn unit_def(&mut self, p: &P<'_>) -> Option<UnitDef> {
        let span = self.span(p);
        let k = kids(p);
        match p.as_rule() {
            Rule::unit_alias => Some(UnitDef::Alias {
                name: self.unit(k.first()?),
                definition: self.unit(k.get(1)?),
                span,
            }),
            Rule::unit_const => Some(UnitDef::Constant {
                name: self.ident(k.first()?),
                value: {
                    let v = k.get(1)?;
                    if v.as_rule() == Rule::unit {
                        self.unit(v)
                    } else {
                        // A plain number stands for the unit `(number)`, which means the same.
                        let n = self.signed_number(v);
                        Unit {
                            text: n.text,
                            span: n.span,
                        }
                    }
                },
                unit: self.unit(k.get(2)?),
                span,
            }),
            _ => None,
        }
    }

    fn constant_decl(&mut self, p: &P<'_>) -> Option<ConstantDecl> {
        let k = kids(p);
        Some(ConstantDecl {
            name: self.ident(k.first()?),
            value: self.signed_number(k.get(1)?),
            unit: k.get(2).map(|u| self.unit(u)),
            span: self.span(p),
        })
    }

    fn var_decl(&mut self, p: &P<'_>) -> Option<VarDecl> {
        let k = kids(p);
        let mut d = VarDecl {
            name: self.ident(k.first()?),
            array: None,
            value: None,
            unit: None,
            limits: None,
            from_to: None,
            start: None,
            abstol: None,
            span: self.span(p),
        };
        for c in &k[1..] {
            let ck = kids(c);
            match c.as_rule() {
                Rule::array_size => d.array = self.array_size(c),
                Rule::decl_value => d.value = Some(self.signed_number(ck.first()?)),
                Rule::unit => d.unit = Some(self.unit(c)),
                Rule::limits => {
                    d.limits = Some((
                        self.signed_number(ck.first()?),
                        self.signed_number(ck.get(1)?),
                    ))
                }
                Rule::abstol => d.abstol = Some(self.signed_number(ck.first()?)),
                Rule::from_to => {
                    d.from_to = Some((
                        self.signed_number(ck.first()?),
                        self.signed_number(ck.get(1)?),
                    ))
                }
                Rule::start_value => d.start = Some(self.signed_number(ck.first()?)),
                _ => {}
            }
        }
        Some(d)
    }

    fn indep_decl(&mut self, p: &P<'_>) -> Option<IndependentDecl> {
        let k = kids(p);
        let mut start = None;
        let mut unit = None;
        for c in &k[4.min(k.len())..] {
            match c.as_rule() {
                Rule::start_value => start = Some(self.signed_number(kids(c).first()?)),
                Rule::unit => unit = Some(self.unit(c)),
                _ => {}
            }
        }
        Some(IndependentDecl {
            name: self.ident(k.first()?),
            from: self.signed_number(k.get(1)?),
            to: self.signed_number(k.get(2)?),
            with: self.signed_number(k.get(3)?),
            start,
            unit,
            sweep: p.as_str().starts_with("SWEEP"),
            span: self.span(p),
        })
    }

    /// `[N]` with a literal or a DEFINE'd name, 1 ≤ N ≤ [`MAX_ARRAY_SIZE`].
    fn array_size(&mut self, p: &P<'_>) -> Option<Number> {
        let n = self.array_size_number(p)?;
        let problem = if n.value < 1.0 {
            Some((
                "array size must be at least 1 (nocmodl: \"Array index must be > 0\")",
                "must be at least 1",
            ))
        } else if n.value > MAX_ARRAY_SIZE as f64 {
            Some((
                "sinew refuses arrays of more than 1000000 elements: every instance would hold them all",
                "more than 1000000 elements",
            ))
        } else {
            None
        };
        if let Some((help, label)) = problem {
            self.diags.push(
                Diagnostic::error(
                    "array-size",
                    format!("array size {} is out of range", n.text),
                )
                .with_label(n.span, label)
                .with_help(help),
            );
            return None;
        }
        Some(n)
    }

    fn array_size_number(&mut self, p: &P<'_>) -> Option<Number> {
        let c = kids(p).into_iter().next()?;
        match c.as_rule() {
            Rule::integer => Some(self.number(&c)),
            _ => {
                let name = c.as_str();
                match self.defines.get(name) {
                    Some(n) => Some(Number {
                        span: self.span(&c),
                        ..n.clone()
                    }),
                    None => {
                        let span = self.span(&c);
                        self.diags.push(
                            Diagnostic::error(
                                "syntax",
                                format!("array size `{name}` is not a number"),
                            )
                            .with_label(span, "expected a whole number or a name given by DEFINE")
                            .with_help(format!(
                                "write the size as a number, or define it first: DEFINE {name} 10"
                            )),
                        );
                        None
                    }
                }
            }
        }
    }

    fn local_decls(&mut self, p: &P<'_>) -> Vec<LocalDecl> {
        kids(p)
            .iter()
            .filter(|c| c.as_rule() == Rule::local_decl)
            .filter_map(|c| {
                let k = kids(c);
                let name = self.ident(k.first()?);
                let array = match k.get(1) {
                    Some(a) => self.array_size(a),
                    None => None,
                };
                Some(LocalDecl { name, array })
            })
            .collect()
    }

    // ------------------------------------------------------------------------------------------------
    // Statements

    /// nocmodl's grammar takes one LOCAL statement, and only as the first statement of a `{ }` list;
    /// a later one is its "Illegal block" syntax error. `:` comments do not count, but a COMMENT …
    /// ENDCOMMENT block does (nocmodl lexes it as a statement). Kept out of `block` so that the
    /// recursion through nested blocks keeps a small stack frame.
    #[inline(never)]
    fn check_local_placement(&mut self, p: &P<'_>) {
        let mut first_stmt: Option<Span> = None;
        for c in p.clone().into_inner() {
            let rule = c.as_rule();
            if rule == Rule::local_stmt
                && let Some(before) = first_stmt
            {
                let span = self.text_span(&c);
                self.diags.push(
                    Diagnostic::error(
                        "local-not-first",
                        "LOCAL must be the first statement of its block",
                    )
                    .with_label(span, "LOCAL after other statements")
                    .with_label(before, "the block's first statement")
                    .with_help(
                        "move the names into one LOCAL statement at the top of the block (nocmodl: \"Illegal block\")",
                    ),
                );
            }
            if !is_keyword(rule) && first_stmt.is_none() {
                first_stmt = Some(self.text_span(&c));
            }
        }
    }

    fn block(&mut self, p: &P<'_>) -> Block {
        let span = self.span(p);
        self.block_depth += 1;
        if self.block_depth > MAX_BLOCK_DEPTH {
            self.block_depth -= 1;
            self.error(
                span,
                format!("blocks are nested more than {MAX_BLOCK_DEPTH} deep"),
                "too deeply nested",
            );
            return Block {
                stmts: vec![],
                span,
            };
        }
        let mut stmts = Vec::new();
        self.check_local_placement(p);
        for c in p.clone().into_inner() {
            let rule = c.as_rule();
            if rule == Rule::comment_block {
                let text = c
                    .clone()
                    .into_inner()
                    .find(|x| x.as_rule() == Rule::comment_text);
                let text = text.map(|t| t.as_str().to_string()).unwrap_or_default();
                stmts.push(Stmt {
                    kind: StmtKind::Comment(text),
                    span: self.span(&c),
                });
                continue;
            }
            if is_keyword(rule) || rule == Rule::unitson || rule == Rule::unitsoff {
                continue;
            }
            if let Some(s) = self.stmt(&c) {
                stmts.push(s);
            }
            let mut found = Vec::new();
            collect_comments(&c, &mut found, self.file);
            for (text, span, _) in found {
                stmts.push(Stmt {
                    kind: StmtKind::Comment(text),
                    span,
                });
            }
        }
        self.block_depth -= 1;
        Block { stmts, span }
    }

    fn stmt(&mut self, p: &P<'_>) -> Option<Stmt> {
        let span = self.span(p);
        let k = kids(p);
        let kind = match p.as_rule() {
            Rule::verbatim => StmtKind::Verbatim(verbatim_text(p)),
            Rule::local_stmt => StmtKind::Local(self.local_decls(p)),
            Rule::solve_stmt => {
                let block = self.ident(k.first()?);
                let mut kind = None;
                let mut if_error = None;
                for c in &k[1..] {
                    match c.as_rule() {
                        Rule::solve_how => {
                            let m = self.ident(kids(c).first()?);
                            kind = Some(if c.as_str().starts_with("STEADYSTATE") {
                                SolveKind::SteadyState(m)
                            } else {
                                SolveKind::Method(m)
                            });
                        }
                        Rule::iferror => if_error = Some(self.block(kids(c).first()?)),
                        _ => {}
                    }
                }
                StmtKind::Solve {
                    block,
                    kind,
                    if_error,
                }
            }
            Rule::table_stmt => {
                let mut vars = Vec::new();
                let mut depend = Vec::new();
                let mut exprs = Vec::new();
                for c in &k {
                    match c.as_rule() {
                        Rule::table_vars => vars = self.ident_list(kids(c).first()?),
                        Rule::table_depend => depend = self.ident_list(kids(c).first()?),
                        Rule::expr => exprs.push(self.expr(c)),
                        _ => {}
                    }
                }
                let mut exprs = exprs.into_iter();
                StmtKind::Table {
                    vars,
                    depend,
                    from: exprs.next()?,
                    to: exprs.next()?,
                    with: exprs.next()?,
                }
            }
            Rule::if_stmt => {
                // `if … else if … else if … else …` is built without recursion: collect the arms, then
                // nest them from the last one outwards.
                let mut arms: Vec<(Expr, Block, Span)> = Vec::new();
                let mut cur = p.clone();
                let mut last_else = None;
                loop {
                    let ck = kids(&cur);
                    let cond = self.expr(ck.first()?);
                    let then = self.block(ck.get(1)?);
                    arms.push((cond, then, self.span(&cur)));
                    let Some(e) = ck.get(2) else { break };
                    let inner = kids(e).into_iter().next()?;
                    if inner.as_rule() != Rule::if_stmt {
                        last_else = Some(self.block(&inner));
                        break;
                    }
                    if arms.len() >= MAX_ELSE_CHAIN {
                        let ispan = self.span(&inner);
                        self.error(
                            ispan,
                            format!("`else if` chain longer than {MAX_ELSE_CHAIN}"),
                            "too long",
                        );
                        break;
                    }
                    cur = inner;
                }
                let mut otherwise = last_else;
                let (cond, then, _) = arms.remove(0);
                while let Some((c, t, sp)) = arms.pop() {
                    let stmt = Stmt {
                        kind: StmtKind::If {
                            cond: c,
                            then: t,
                            otherwise,
                        },
                        span: sp,
                    };
                    otherwise = Some(Block {
                        stmts: vec![stmt],
                        span: sp,
                    });
                }
                StmtKind::If {
                    cond,
                    then,
                    otherwise,
                }
            }
            Rule::while_stmt => StmtKind::While {
                cond: self.expr(k.first()?),
                body: self.block(k.get(1)?),
            },
            Rule::from_stmt => {
                let var = self.ident(k.first()?);
                let lo = self.expr(k.get(1)?);
                let hi = self.expr(k.get(2)?);
                let (by, body) = match k.get(3)?.as_rule() {
                    Rule::by_part => (
                        Some(self.expr(kids(k.get(3)?).first()?)),
                        self.block(k.get(4)?),
                    ),
                    _ => (None, self.block(k.get(3)?)),
                };
                StmtKind::From {
                    var,
                    lo,
                    hi,
                    by,
                    body,
                }
            }
            Rule::conserve_stmt => StmtKind::Conserve {
                lhs: self.react_terms(k.first()?),
                rhs: self.expr(k.get(1)?),
            },
            Rule::compartment_stmt | Rule::longdiff_stmt => {
                let mut index = None;
                let mut value = None;
                let mut states = Vec::new();
                for c in &k {
                    match c.as_rule() {
                        Rule::comp_index => index = Some(self.ident(kids(c).first()?)),
                        Rule::expr => value = Some(self.expr(c)),
                        Rule::comp_state => states.push(self.ident(kids(c).first()?)),
                        _ => {}
                    }
                }
                let value = value?;
                if p.as_rule() == Rule::compartment_stmt {
                    StmtKind::Compartment {
                        index,
                        volume: value,
                        states,
                    }
                } else {
                    StmtKind::LongitudinalDiffusion {
                        index,
                        flux: value,
                        states,
                    }
                }
            }
            Rule::lag_stmt => StmtKind::Lag {
                var: self.ident(k.first()?),
                by: self.ident(k.get(1)?),
            },
            Rule::watch_stmt => {
                let mut items = Vec::new();
                for w in &k {
                    let wk = kids(w);
                    items.push((self.expr(wk.first()?), self.expr(wk.get(1)?)));
                }
                StmtKind::Watch(items)
            }
            Rule::for_netcons => StmtKind::ForNetcons {
                params: self.params(k.first()?),
                body: self.block(k.get(1)?),
            },
            Rule::initial_stmt => StmtKind::Initial(self.block(k.first()?)),
            Rule::protect_stmt => StmtKind::Protect(Box::new(self.stmt(k.first()?)?)),
            Rule::mutexlock_stmt => StmtKind::MutexLock,
            Rule::mutexunlock_stmt => StmtKind::MutexUnlock,
            Rule::conductance_stmt => StmtKind::Conductance {
                name: self.ident(k.first()?),
                ion: k.get(1).map(|i| self.ident(i)),
            },
            Rule::reaction => {
                let lhs = self.react_terms(k.first()?);
                let part = k.get(1)?;
                let pk = kids(part);
                match part.as_rule() {
                    Rule::react_rev => StmtKind::Reaction {
                        lhs,
                        op: ReactionOp::Reversible,
                        rhs: self.react_terms(pk.first()?),
                        rates: vec![self.expr(pk.get(1)?), self.expr(pk.get(2)?)],
                    },
                    Rule::react_fwd => {
                        let (rhs, rate) = if pk.first()?.as_rule() == Rule::react_terms {
                            (self.react_terms(pk.first()?), self.expr(pk.get(1)?))
                        } else {
                            (Vec::new(), self.expr(pk.first()?))
                        };
                        StmtKind::Reaction {
                            lhs,
                            op: ReactionOp::Forward,
                            rhs,
                            rates: vec![rate],
                        }
                    }
                    _ => StmtKind::Reaction {
                        lhs,
                        op: ReactionOp::Flux,
                        rhs: vec![],
                        rates: vec![self.expr(pk.first()?)],
                    },
                }
            }
            Rule::equation => StmtKind::Equation {
                lhs: self.expr(k.first()?),
                rhs: self.expr(k.get(1)?),
            },
            Rule::derivative_stmt => {
                let name = self.ident(k.first()?);
                let order = k.get(1)?.as_str().len().min(255) as u8;
                let (index, value) = match k.get(2)?.as_rule() {
                    Rule::index => (
                        Some(self.expr(kids(k.get(2)?).first()?)),
                        self.expr(k.get(3)?),
                    ),
                    _ => (None, self.expr(k.get(2)?)),
                };
                StmtKind::Derivative {
                    state: Target { name, index },
                    order,
                    value,
                }
            }
            Rule::assign_stmt => {
                let name = self.ident(k.first()?);
                let (index, value) = match k.get(1)?.as_rule() {
                    Rule::index => (
                        Some(self.expr(kids(k.get(1)?).first()?)),
                        self.expr(k.get(2)?),
                    ),
                    _ => (None, self.expr(k.get(1)?)),
                };
                StmtKind::Assign {
                    target: Target { name, index },
                    value,
                }
            }
            Rule::call_stmt => StmtKind::Expr(self.primary(k.first()?, 0)),
            Rule::block => StmtKind::Block(self.block(p)),
            _ => return None,
        };
        Some(Stmt { kind, span })
    }

    fn react_terms(&mut self, p: &P<'_>) -> Vec<ReactTerm> {
        kids(p)
            .iter()
            .filter_map(|t| {
                let span = self.span(t);
                let mut coefficient = None;
                let mut name = None;
                let mut index = None;
                for c in kids(t) {
                    match c.as_rule() {
                        Rule::integer => coefficient = Some(self.number(&c)),
                        Rule::ident => name = Some(self.ident(&c)),
                        Rule::expr => index = Some(self.expr(&c)),
                        _ => {}
                    }
                }
                Some(ReactTerm {
                    coefficient,
                    name: name?,
                    index,
                    span,
                })
            })
            .collect()
    }

    // ------------------------------------------------------------------------------------------------
    // Expressions

    fn expr(&mut self, p: &P<'_>) -> Expr {
        self.expr_at(p, 0)
    }

    fn placeholder(&self, span: Span) -> Expr {
        Expr {
            kind: ExprKind::Number {
                value: Number {
                    value: 0.0,
                    text: "0".into(),
                    span,
                },
                unit: None,
            },
            span,
        }
    }

    fn too_deep(&mut self, span: Span) -> Expr {
        if !self.expr_too_deep {
            self.expr_too_deep = true;
            self.diags.push(
                Diagnostic::error(
                    "syntax",
                    format!("expression is nested more than {MAX_EXPR_DEPTH} levels deep"),
                )
                .with_label(span, "this expression is too long or too deeply nested")
                .with_help("split it into several assignments to LOCAL variables"),
            );
        }
        self.placeholder(span)
    }

    /// An `expr` pair at nesting `depth`, with the height of the tree built: operands and operators come
    /// in a flat list and are combined here by precedence climbing.
    fn expr_at(&mut self, p: &P<'_>, depth: usize) -> Expr {
        self.expr_h(p, depth).0
    }

    fn expr_h(&mut self, p: &P<'_>, depth: usize) -> (Expr, usize) {
        let span = self.span(p);
        if depth > MAX_EXPR_DEPTH {
            return (self.too_deep(span), 1);
        }
        let mut toks = Vec::new();
        for c in kids(p) {
            match c.as_rule() {
                Rule::prefix => match c.as_str() {
                    "-" => toks.push(Tok::Prefix(UnaryOp::Neg, self.span(&c))),
                    "!" => toks.push(Tok::Prefix(UnaryOp::Not, self.span(&c))),
                    _ => {} // unary `+` changes nothing
                },
                Rule::infix => {
                    let op = match c.as_str() {
                        "||" => BinaryOp::Or,
                        "&&" => BinaryOp::And,
                        "<=" => BinaryOp::Le,
                        ">=" => BinaryOp::Ge,
                        "==" => BinaryOp::Eq,
                        "!=" => BinaryOp::Ne,
                        "<" => BinaryOp::Lt,
                        ">" => BinaryOp::Gt,
                        "+" => BinaryOp::Add,
                        "-" => BinaryOp::Sub,
                        "*" => BinaryOp::Mul,
                        "/" => BinaryOp::Div,
                        _ => BinaryOp::Pow,
                    };
                    toks.push(Tok::Infix(op));
                }
                _ => {
                    if toks.len() > 4 * MAX_EXPR_DEPTH {
                        return (self.too_deep(span), 1);
                    }
                    let (e, h) = self.primary_h(&c, depth + 1);
                    toks.push(Tok::Operand(Box::new(e), h));
                }
            }
        }
        if toks.len() > 4 * MAX_EXPR_DEPTH {
            return (self.too_deep(span), 1);
        }
        let mut climb = Climb {
            toks,
            pos: 0,
            calls: 0,
            base: depth,
            span,
        };
        match climb.expr(0, self) {
            Some(eh) => eh,
            None => (self.placeholder(span), 1),
        }
    }

    fn primary(&mut self, p: &P<'_>, depth: usize) -> Expr {
        self.primary_h(p, depth).0
    }

    /// An operand and the height of its tree.
    fn primary_h(&mut self, p: &P<'_>, depth: usize) -> (Expr, usize) {
        let span = self.span(p);
        if depth > MAX_EXPR_DEPTH {
            return (self.too_deep(span), 1);
        }
        let k = kids(p);
        let mut height = 1;
        let kind = match p.as_rule() {
            Rule::expr => return self.expr_h(p, depth + 1),
            Rule::number_lit => {
                let Some(n) = k.first() else {
                    return (self.placeholder(span), 1);
                };
                ExprKind::Number {
                    value: self.number(n),
                    unit: k.get(1).map(|u| self.unit(u)),
                }
            }
            Rule::string => ExprKind::String(string_text(p)),
            Rule::call => {
                let Some(n) = k.first() else {
                    return (self.placeholder(span), 1);
                };
                let name = self.ident(n);
                let mut args = Vec::new();
                for a in &k[1..] {
                    let (e, h) = self.primary_h(a, depth + 1);
                    height = height.max(h + 1);
                    args.push(e);
                }
                ExprKind::Call { name, args }
            }
            Rule::index_expr => {
                let (Some(n), Some(i)) = (k.first(), k.get(1)) else {
                    return (self.placeholder(span), 1);
                };
                let name = self.ident(n);
                let (index, h) = self.expr_h(i, depth + 1);
                height = h + 1;
                ExprKind::Index {
                    name,
                    index: Box::new(index),
                }
            }
            Rule::name => {
                let Some(n) = k.first() else {
                    return (self.placeholder(span), 1);
                };
                let name = self.ident(n);
                if let Some(def) = self.defines.get(&name.name) {
                    let def = def.clone();
                    return (define_expr(&def, span), 2);
                }
                ExprKind::Name(name)
            }
            _ => return (self.placeholder(span), 1),
        };
        (Expr { kind, span }, height)
    }

    // ------------------------------------------------------------------------------------------------
    // Leaves

    fn ident(&self, p: &P<'_>) -> Ident {
        Ident {
            name: p.as_str().to_string(),
            span: self.span(p),
        }
    }

    fn ident_list(&self, p: &P<'_>) -> Vec<Ident> {
        kids(p)
            .iter()
            .filter(|c| c.as_rule() == Rule::ident)
            .map(|c| self.ident(c))
            .collect()
    }

    fn number(&mut self, p: &P<'_>) -> Number {
        let text = p.as_str().to_string();
        let span = self.span(p);
        let value = parse_f64(&text).unwrap_or_else(|| {
            self.error(
                span,
                format!("`{text}` is not a number"),
                "expected a number",
            );
            0.0
        });
        Number { value, text, span }
    }

    fn signed_number(&mut self, p: &P<'_>) -> Number {
        let span = self.span(p);
        let mut negative = false;
        let mut num = None;
        for c in kids(p) {
            match c.as_rule() {
                Rule::sign => negative = c.as_str() == "-",
                Rule::number | Rule::integer => num = Some(self.number(&c)),
                _ => {}
            }
        }
        let mut n = num.unwrap_or(Number {
            value: 0.0,
            text: "0".into(),
            span,
        });
        if negative {
            n.value = -n.value;
            n.text = format!("-{}", n.text);
        }
        n.span = span;
        n
    }

    fn unit(&self, p: &P<'_>) -> Unit {
        let text = p
            .clone()
            .into_inner()
            .find(|x| x.as_rule() == Rule::unit_text);
        Unit {
            text: text
                .map(|t| t.as_str().trim().to_string())
                .unwrap_or_default(),
            span: self.span(p),
        }
    }
}

/// The expression a DEFINE'd name stands for (a negative value becomes `-(value)`, as it would print).
fn define_expr(def: &Number, span: Span) -> Expr {
    match def.text.strip_prefix('-') {
        Some(abs) => {
            let n = Number {
                value: -def.value,
                text: abs.to_string(),
                span,
            };
            let operand = Expr {
                kind: ExprKind::Number {
                    value: n,
                    unit: None,
                },
                span,
            };
            Expr {
                kind: ExprKind::Unary {
                    op: UnaryOp::Neg,
                    operand: Box::new(operand),
                },
                span,
            }
        }
        None => Expr {
            kind: ExprKind::Number {
                value: Number {
                    span,
                    ..def.clone()
                },
                unit: None,
            },
            span,
        },
    }
}

fn parse_f64(text: &str) -> Option<f64> {
    let t = text.strip_prefix('+').unwrap_or(text);
    t.parse::<f64>().ok().or_else(|| {
        // Rust does not read `1.e3`; NMODL does.
        let fixed = t.replacen(".e", ".0e", 1).replacen(".E", ".0E", 1);
        fixed.parse::<f64>().ok()
    })
}

fn verbatim_text(p: &P<'_>) -> String {
    p.clone()
        .into_inner()
        .find(|x| x.as_rule() == Rule::verbatim_text)
        .map(|t| t.as_str().to_string())
        .unwrap_or_default()
}

fn string_text(p: &P<'_>) -> String {
    p.clone()
        .into_inner()
        .find(|x| x.as_rule() == Rule::string_inner)
        .map(|t| t.as_str().to_string())
        .unwrap_or_default()
}

enum Tok {
    Prefix(UnaryOp, Span),
    Infix(BinaryOp),
    /// An operand and the height of its tree.
    Operand(Box<Expr>, usize),
}

/// Precedence climbing over a flat operand/operator list (`||` loosest … `^` tightest, `^` right-assoc,
/// unary `-`/`!` between `*` and `^`). Trees taller than [`MAX_EXPR_DEPTH`] are refused, so that
/// everything walking the AST recursively (including dropping it) stays within the stack.
struct Climb {
    toks: Vec<Tok>,
    pos: usize,
    /// Current recursion depth of `expr`.
    calls: usize,
    /// Depth of this expression inside enclosing ones.
    base: usize,
    span: Span,
}

impl Climb {
    fn expr(&mut self, min: u8, ctx: &mut Ctx<'_>) -> Option<(Expr, usize)> {
        self.calls += 1;
        let result = self.expr_inner(min, ctx);
        self.calls -= 1;
        result
    }

    fn expr_inner(&mut self, min: u8, ctx: &mut Ctx<'_>) -> Option<(Expr, usize)> {
        if self.base + self.calls > MAX_EXPR_DEPTH {
            return Some((ctx.too_deep(self.span), 1));
        }
        let (mut lhs, mut height) = self.unary(ctx)?;
        while let Some(Tok::Infix(op)) = self.toks.get(self.pos) {
            let op = *op;
            let prec = op.precedence();
            if prec < min {
                break;
            }
            self.pos += 1;
            let next_min = if op == BinaryOp::Pow { prec } else { prec + 1 };
            let (rhs, rh) = self.expr(next_min, ctx)?;
            height = height.max(rh) + 1;
            if self.base + height > MAX_EXPR_DEPTH {
                return Some((ctx.too_deep(self.span), 1));
            }
            let span = lhs.span.to(rhs.span);
            lhs = Expr {
                kind: ExprKind::Binary {
                    op,
                    lhs: Box::new(lhs),
                    rhs: Box::new(rhs),
                },
                span,
            };
        }
        Some((lhs, height))
    }

    fn unary(&mut self, ctx: &mut Ctx<'_>) -> Option<(Expr, usize)> {
        match self.toks.get_mut(self.pos) {
            Some(Tok::Prefix(op, span)) => {
                let (op, span) = (*op, *span);
                self.pos += 1;
                let (operand, h) = self.expr(UNARY_PRECEDENCE, ctx)?;
                let span = span.to(operand.span);
                Some((
                    Expr {
                        kind: ExprKind::Unary {
                            op,
                            operand: Box::new(operand),
                        },
                        span,
                    },
                    h + 1,
                ))
            }
            Some(Tok::Operand(e, h)) => {
                let h = *h;
                let e = std::mem::replace(e.as_mut(), ctx.placeholder(self.span));
                self.pos += 1;
                Some((e, h))
            }
            _ => None,
        }
    }
}

// ----------------------------------------------------------------------------------------------------
// Pre-scan: unterminated COMMENT/VERBATIM, nesting depth, unbalanced braces

#[derive(Default)]
struct Scan {
    /// Byte offset of a COMMENT or VERBATIM keyword that is never closed, and which keyword.
    unterminated: Option<(usize, &'static str)>,
    /// Where nesting first went deeper than [`MAX_NESTING`].
    too_deep: Option<usize>,
    /// `{` never closed (offsets), outermost first.
    unclosed: Vec<usize>,
    /// First `}` with nothing to close.
    stray_close: Option<usize>,
}

fn is_ident_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

fn word_at(bytes: &[u8], i: usize, word: &str) -> bool {
    let w = word.as_bytes();
    bytes.len() >= i + w.len()
        && &bytes[i..i + w.len()] == w
        && (i == 0 || !is_ident_byte(bytes[i - 1]))
        && bytes.get(i + w.len()).is_none_or(|&b| !is_ident_byte(b))
}

/// The end of the first line after the one holding `from` that starts (after blanks) with `keyword`.
fn closing_line(text: &str, from: usize, keyword: &str) -> Option<usize> {
    let mut at = from + text[from..].find('\n')? + 1;
    loop {
        let line_end = text[at..].find('\n').map_or(text.len(), |n| at + n);
        if text[at..line_end]
            .trim_start_matches([' ', '\t'])
            .starts_with(keyword)
        {
            return Some(line_end);
        }
        if line_end >= text.len() {
            return None;
        }
        at = line_end + 1;
    }
}

/// The `{` still open at `pos` (offsets, outermost first).
fn scan_prefix(text: &str, pos: usize) -> Vec<usize> {
    let pos = floor_char(text, pos.min(text.len()));
    scan(&text[..pos]).unclosed
}

fn scan(text: &str) -> Scan {
    let bytes = text.as_bytes();
    let mut s = Scan::default();
    let mut stack: Vec<(u8, usize)> = Vec::new();
    let mut i = 0;
    let skip_line = |i: usize| {
        bytes[i..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |n| i + n)
    };
    while i < bytes.len() {
        let b = bytes[i];
        match b {
            b':' | b'?' => i = skip_line(i),
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
            }
            b'C' if word_at(bytes, i, "COMMENT") => match closing_line(text, i, "ENDCOMMENT") {
                Some(end) => i = end,
                None => {
                    s.unterminated.get_or_insert((i, "COMMENT"));
                    break;
                }
            },
            b'V' if word_at(bytes, i, "VERBATIM") => match closing_line(text, i, "ENDVERBATIM") {
                Some(end) => i = end,
                None => {
                    s.unterminated.get_or_insert((i, "VERBATIM"));
                    break;
                }
            },
            b'T' if word_at(bytes, i, "TITLE") => i = skip_line(i),
            b'(' | b'[' | b'{' => {
                stack.push((b, i));
                if stack.len() > MAX_NESTING && s.too_deep.is_none() {
                    s.too_deep = Some(i);
                }
                i += 1;
            }
            b')' | b']' | b'}' => {
                let open = match b {
                    b')' => b'(',
                    b']' => b'[',
                    _ => b'{',
                };
                // Pop to the matching opener if there is one (unbalanced round brackets are left to pest).
                if let Some(k) = stack.iter().rposition(|&(o, _)| o == open) {
                    stack.truncate(k);
                } else if b == b'}' && s.stray_close.is_none() {
                    s.stray_close = Some(i);
                }
                i += 1;
            }
            _ => i += 1,
        }
    }
    s.unclosed = stack
        .iter()
        .filter(|&&(o, _)| o == b'{')
        .map(|&(_, at)| at)
        .collect();
    s
}

// ----------------------------------------------------------------------------------------------------
// Error messages

impl Ctx<'_> {
    fn at(&self, text: &str, pos: usize) -> Span {
        let pos = floor_char(text, pos.min(text.len()));
        let len = token_len(text, pos);
        Span::new(self.file, pos, pos + len)
    }

    fn scan_problem(&self, text: &str, scan: &Scan) -> Option<Diagnostic> {
        if let Some((at, kw)) = scan.unterminated {
            let end = if kw == "COMMENT" {
                "ENDCOMMENT"
            } else {
                "ENDVERBATIM"
            };
            return Some(
                Diagnostic::error("syntax", format!("{kw} block is never closed"))
                    .with_label(
                        Span::new(self.file, at, at + kw.len()),
                        format!("{kw} opened here is never closed by {end}"),
                    )
                    .with_help(format!(
                        "add {end} on a line of its own where the {} ends",
                        kw.to_lowercase()
                    )),
            );
        }
        if let Some(at) = scan.too_deep {
            return Some(
                Diagnostic::error(
                    "syntax",
                    format!("brackets are nested more than {MAX_NESTING} deep"),
                )
                .with_label(self.at(text, at), "too deeply nested"),
            );
        }
        None
    }

    fn syntax_error(&self, text: &str, err: pest::error::Error<Rule>, scan: &Scan) -> Diagnostic {
        use pest::error::{ErrorVariant, InputLocation};
        let pos = match err.location {
            InputLocation::Pos(p) => p,
            InputLocation::Span((s, _)) => s,
        };
        let mut rules: Vec<Rule> = match &err.variant {
            ErrorVariant::ParsingError { positives, .. } => positives.clone(),
            ErrorVariant::CustomError { message } => {
                let span = self.at(text, pos);
                return Diagnostic::error("syntax", format!("cannot read this file: {message}"))
                    .with_label(span, "here")
                    .with_help("the file may be too large or too deeply nested for the parser");
            }
        };
        // A second, slower run collects the literal tokens pest wanted (such as `}` or `=`).
        let mut literals: Vec<String> = Vec::new();
        pest::set_error_detail(true);
        let detailed = NmodlParser::parse(Rule::file, text).err();
        pest::set_error_detail(false);
        if let Some(e) = detailed
            && let Some(attempts) = e.parse_attempts()
            && attempts.max_position == pos
        {
            for t in attempts.expected_tokens() {
                let token = t.to_string();
                if PUNCTUATION.contains(&token.as_str()) {
                    literals.push(token);
                }
            }
        }
        rules.dedup();
        let expected = describe_expected(&rules, &literals);
        let span = self.at(text, pos);
        let found = found_text(text, span);
        let message = if expected.is_empty() {
            format!("unexpected {found}")
        } else {
            format!("expected {expected}, found {found}")
        };
        let mut d = Diagnostic::error("syntax", message).with_label(span, label_for(&expected));
        let found_word = text.get(span.range()).unwrap_or("");
        let wants_close = literals.iter().any(|l| l == "}");
        let at_end = pos >= text.trim_end().len();
        // The `{` still open where the error is: the innermost one is most likely the one missing its `}`.
        let open_here = scan_prefix(text, pos);
        let block_head = |open: usize| {
            let line_start = text[..open].rfind('\n').map_or(0, |n| n + 1);
            let head = text[line_start..open].trim_start();
            Span::new(self.file, open - head.len(), open + 1)
        };
        if at_end && let Some(&open) = scan.unclosed.first() {
            d = d
                .with_label(block_head(open), "this block is never closed")
                .with_help("add the missing `}` that closes the block opened here");
        } else if TOP_KEYWORDS.contains(&found_word)
            && let Some(&open) = open_here.last()
        {
            d = d
                .with_label(
                    block_head(open),
                    "this block is not closed before the next block starts",
                )
                .with_help(format!(
                    "{found_word} starts a new block: add the missing `}}` before it"
                ));
        } else if wants_close && let Some(&open) = scan.unclosed.first() {
            d = d
                .with_label(block_head(open), "this block is never closed")
                .with_help("add the missing `}` that closes the block opened here");
        } else if let Some(at) = scan.stray_close.filter(|&at| at <= pos) {
            d = d
                .with_label(
                    Span::new(self.file, at, at + 1),
                    "this `}` has no matching `{`",
                )
                .with_help("remove the extra `}` or add the `{` it should close");
        } else if TOP_KEYWORDS.contains(&found_word) && wants_close {
            d = d.with_help(format!(
                "{found_word} starts a new block: is a `}}` missing before it?"
            ));
        } else if found_word == "ENDCOMMENT" {
            d = d.with_help("this ENDCOMMENT has no COMMENT before it");
        } else if found_word == "ENDVERBATIM" {
            d = d.with_help("this ENDVERBATIM has no VERBATIM before it");
        } else if found_word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_')
            && found_word
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
            && is_reserved(found_word)
            && rules.contains(&Rule::ident)
        {
            d = d.with_help(format!(
                "`{found_word}` is an NMODL keyword and cannot be used as a name"
            ));
        }
        d
    }
}

/// Literal tokens worth naming in "expected …" messages.
const PUNCTUATION: &[&str] = &[
    "}", "{", "(", ")", "[", "]", "=", ",", "<", ">", "~", "<->", "->", "<<", "\"", "'",
];

const TOP_KEYWORDS: &[&str] = &[
    "NEURON",
    "UNITS",
    "CONSTANT",
    "PARAMETER",
    "ASSIGNED",
    "STATE",
    "INDEPENDENT",
    "INITIAL",
    "BREAKPOINT",
    "DERIVATIVE",
    "KINETIC",
    "LINEAR",
    "NONLINEAR",
    "DISCRETE",
    "FUNCTION",
    "FUNCTION_TABLE",
    "PROCEDURE",
    "NET_RECEIVE",
    "BEFORE",
    "AFTER",
    "CONSTRUCTOR",
    "DESTRUCTOR",
    "TITLE",
    "INCLUDE",
    "DEFINE",
];

fn is_reserved(word: &str) -> bool {
    NmodlParser::parse(Rule::reserved, word).is_ok_and(|p| p.as_str().len() == word.len())
}

fn floor_char(text: &str, mut pos: usize) -> usize {
    while pos > 0 && !text.is_char_boundary(pos) {
        pos -= 1;
    }
    pos
}

/// Length in bytes of the token starting at `pos` (a word, a number, an operator or one character).
fn token_len(text: &str, pos: usize) -> usize {
    let rest = &text[pos..];
    let mut chars = rest.char_indices();
    let Some((_, c)) = chars.next() else { return 0 };
    if c.is_ascii_alphanumeric() || c == '_' || c == '.' {
        return rest
            .find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_' || ch == '.'))
            .unwrap_or(rest.len());
    }
    for op in ["<->", "->", "<<", "||", "&&", "<=", ">=", "==", "!="] {
        if rest.starts_with(op) {
            return op.len();
        }
    }
    c.len_utf8()
}

fn found_text(text: &str, span: Span) -> String {
    let s = text.get(span.range()).unwrap_or("");
    match s {
        "" => "the end of the file".to_string(),
        "\n" | "\r" => "the end of the line".to_string(),
        _ => format!("`{}`", s.escape_debug()),
    }
}

fn label_for(expected: &str) -> String {
    if expected.is_empty() {
        "not expected here".to_string()
    } else {
        format!("expected {expected}")
    }
}

/// pest's rule names and literal tokens as words.
fn describe_expected(rules: &[Rule], literals: &[String]) -> String {
    use Rule::*;
    let mut out: Vec<String> = Vec::new();
    let mut push = |s: &str| {
        if !out.iter().any(|o| o == s) {
            out.push(s.to_string());
        }
    };
    for &r in rules {
        let words = match r {
            title | verbatim | neuron_block | units_block | constant_block | parameter_block
            | assigned_block | state_block | independent_block | initial_block
            | breakpoint_block | derivative_block | kinetic_block | linear_block
            | nonlinear_block | discrete_block | function_table | function_def | procedure_def
            | net_receive | before_block | after_block | constructor_block | destructor_block
            | include_item | define_item => "a block such as NEURON, PARAMETER or BREAKPOINT",
            EOI => "the end of the file",
            local_stmt | solve_stmt | table_stmt | if_stmt | while_stmt | from_stmt
            | conserve_stmt | compartment_stmt | longdiff_stmt | lag_stmt | watch_stmt
            | for_netcons | initial_stmt | protect_stmt | mutexlock_stmt | mutexunlock_stmt
            | conductance_stmt | reaction | equation | derivative_stmt | assign_stmt
            | call_stmt | block => "a statement",
            unitson | unitsoff => continue,
            mechanism | useion | range_stmt | global_stmt | nonspecific_stmt | electrode_stmt
            | pointer_stmt | bbcorepointer_stmt | external_stmt | threadsafe_stmt | random_stmt
            | represents_stmt => "a NEURON statement (SUFFIX, USEION, RANGE, GLOBAL, …)",
            useion_read | useion_write | useion_valence | useion_represents => {
                "READ, WRITE or VALENCE"
            }
            unit_alias | unit_const => "a unit definition such as (mV) = (millivolt)",
            constant_decl | var_decl | indep_decl => "a declaration such as `x = 1 (mV)`",
            decl_value => "`=`",
            limits | abstol => "`<lo, hi>` limits",
            from_to => "FROM",
            start_value => "START",
            array_size => "`[size]`",
            expr | prefix | number_lit | call | index_expr | name => "an expression",
            infix => "an operator",
            ident | ident_list | table_vars => "a name",
            number | signed_number | integer | sign => "a number",
            unit => "a unit in parentheses such as (mV)",
            string => "a quoted string",
            params => "`(` and the argument list",
            param => "an argument name",
            solvefor => "SOLVEFOR",
            solve_how => "METHOD or STEADYSTATE",
            iferror => "IFERROR",
            table_depend => "DEPEND",
            else_part => "else",
            by_part => "BY",
            comp_index | comp_state => "a name",
            watch_item => "`(condition) flag`",
            react_terms | react_term => "a reaction term such as `2 A`",
            react_rev | react_fwd | react_flux => "`<->`, `->` or `<<`",
            index => "`[index]`",
            primes => "`'`",
            when => "INITIAL, BREAKPOINT, STEP or SOLVE",
            ontology => "an ontology id such as CHEBI:29101",
            _ => continue,
        };
        push(words);
    }
    for l in literals {
        push(&format!("`{l}`"));
    }
    // Drop the parts that a broader word already covers.
    let has = |out: &[String], w: &str| out.iter().any(|o| o == w);
    if has(&out, "an expression") {
        out.retain(|o| !matches!(o.as_str(), "a name" | "a number" | "`(`"));
    }
    if has(&out, "a statement") {
        out.retain(|o| o != "a name" && o != "`~`" && o != "`{`");
    }
    if has(&out, "a unit in parentheses such as (mV)") || has(&out, "`(` and the argument list") {
        out.retain(|o| o != "`(`");
    }
    if has(&out, "a quoted string") {
        out.retain(|o| o != "`\"`");
    }
    if has(&out, "an operator") || has(&out, "`<lo, hi>` limits") {
        out.retain(|o| o != "`<`" && o != "`>`");
    }
    if has(&out, "an operator") {
        out.retain(|o| o != "a unit in parentheses such as (mV)" && o != "`[index]`" && o != "`(`");
    }
    match out.len() {
        0 => String::new(),
        1 => out.remove(0),
        _ => {
            let last = out.pop().unwrap_or_default();
            format!("{} or {last}", out.join(", "))
        }
    }
}

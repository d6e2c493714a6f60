//! The Cranelift back end: kernel IR → machine code.
//!
//! [`compile`] turns a [`Mechanism`] into a [`JitMechanism`]: each kernel one
//! `extern "C" fn(*mut KernelData)` looping over the instances (`codegen`), with an f64x2 loop in front
//! when the kernel's instances cannot interfere (`vector`, `math` for its exp), each IR function a
//! real Cranelift function (recursion works) that small non-recursive calls are inlined in place of.
//! The scalar path is bit-identical to the reference
//! interpreter; the f64x2 path differs only where its vector `exp` is used (≤ 1e-15 relative).

pub mod codegen;
pub mod harness;
pub mod math;
pub mod module;
pub mod vector;

use crate::mech::ir::{BinaryOp, Expr, KernelKind, Mechanism, Place, RuntimeFn, Stmt};
use crate::mech::runtime::{Executable, KernelData, KernelFn};
use codegen::{Shared, build_function, build_kernel, function_signature};
use cranelift_codegen::Context;
use cranelift_codegen::ir::UserFuncName;
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::JITModule;
use cranelift_module::{FuncId, Linkage, Module};
use std::fmt;
use std::time::{Duration, Instant};

#[derive(Clone, Debug, PartialEq)]
pub enum JitError {
    /// The host target or the JIT module could not be set up.
    Setup(String),
    /// The IR uses something this back end cannot compile (malformed IR, mostly).
    Unsupported(String),
    /// Cranelift rejected the generated code (a back-end bug).
    Cranelift(String),
}

impl fmt::Display for JitError {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            JitError::Setup(m) => write!(f, "JIT set-up failed: {m}"),
            JitError::Unsupported(m) => write!(f, "cannot compile {m}"),
            JitError::Cranelift(m) => write!(f, "code generation failed: {m}"),
        }
    }
}

impl std::error::Error for JitError {}

/// Whether kernels may use the f64x2 path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum VectorMode {
    /// f64x2 for every kernel that qualifies ([`vector::eligible`]).
    #[default]
    Auto,
    /// Scalar code only (bit-identical to the interpreter everywhere).
    ScalarOnly,
}

#[derive(Clone, Debug, Default)]
pub struct JitOptions {
    pub vector: VectorMode,
    /// Keep the CLIF text of every function ([`JitMechanism::clif`]).
    pub emit_clif: bool,
}

impl JitOptions {
    pub fn scalar() -> JitOptions {
        JitOptions {
            vector: VectorMode::ScalarOnly,
            emit_clif: false,
        }
    }
}

/// A mechanism compiled to machine code. Keeps the JIT module (the code's memory) alive.
pub struct JitMechanism {
    ir: Mechanism,
    module: Option<JITModule>,
    kernels: Vec<(KernelKind, KernelFn)>,
    /// The kernels that got the f64x2 loop.
    pub vectorised: Vec<KernelKind>,
    /// CLIF of every function and kernel, before optimisation (with `JitOptions::emit_clif`).
    pub clif: String,
    /// Wall time of [`compile`].
    pub compile_time: Duration,
}

impl JitMechanism {
    pub fn kernel_count(&self) -> usize {
        self.kernels.len()
    }

    pub fn function_count(&self) -> usize {
        self.ir.functions.len()
    }
}

impl Executable for JitMechanism {
    fn ir(&self) -> &Mechanism {
        &self.ir
    }

    unsafe fn run(&self, kind: KernelKind, data: &mut KernelData) {
        if let Some((_, f)) = self.kernels.iter().find(|(k, _)| *k == kind) {
            // SAFETY: the caller guarantees `data` matches the mechanism's layout; the code lives as
            // long as `self.module`.
            unsafe { f(data as *mut KernelData) }
        }
    }

    /// The compiled function itself (`run` only finds and calls it); it lives as long as `self`,
    /// which keeps the module with the code.
    fn kernel_fn(&self, kind: KernelKind) -> Option<KernelFn> {
        self.kernels
            .iter()
            .find(|(k, _)| *k == kind)
            .map(|&(_, f)| f)
    }
}

impl Drop for JitMechanism {
    fn drop(&mut self) {
        if let Some(m) = self.module.take() {
            // SAFETY: the kernel pointers die with `self`; nothing else refers to this module's code.
            unsafe { m.free_memory() };
        }
    }
}

impl fmt::Debug for JitMechanism {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.debug_struct("JitMechanism")
            .field("name", &self.ir.name)
            .field(
                "kernels",
                &self.kernels.iter().map(|(k, _)| *k).collect::<Vec<_>>(),
            )
            .field("vectorised", &self.vectorised)
            .finish()
    }
}

fn kernel_symbol(kind: KernelKind) -> String {
    format!("kernel_{kind:?}").to_lowercase()
}

/// `ir` with every `at_time(te)` computed in place: under the fixed step it is the pure expression
/// `te − 1e-11 ≤ t && te − 1e-11 > t − dt` (NEURON's rule; `runtime::at_time_fixed_step`, which the
/// interpreter uses), so it needs no call into the simulator, and a kernel that uses it can take the
/// f64x2 path. A statement that only evaluates it (IClamp's `at_time(del)`, which tells a variable-step
/// integrator about a discontinuity) has no effect at all and is dropped.
fn at_time_in_place(ir: &Mechanism) -> Mechanism {
    fn pure(e: &Expr) -> bool {
        match e {
            Expr::Const(_) => true,
            Expr::Load(p) => {
                !matches!(p, Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. })
            }
            Expr::Unary(_, a) => pure(a),
            Expr::Binary(_, a, b) => pure(a) && pure(b),
            Expr::Math(_, args) => args.iter().all(pure),
            Expr::Select(c, a, b) => pure(c) && pure(a) && pure(b),
            Expr::Call(..) | Expr::Runtime(..) => false,
        }
    }
    fn expr(e: &mut Expr) {
        match e {
            Expr::Const(_) => {}
            Expr::Load(p) => place(p),
            Expr::Unary(_, a) => expr(a),
            Expr::Binary(_, a, b) => {
                expr(a);
                expr(b);
            }
            Expr::Math(_, args) | Expr::Call(_, args) => args.iter_mut().for_each(expr),
            Expr::Select(c, a, b) => {
                expr(c);
                expr(a);
                expr(b);
            }
            Expr::Runtime(f, args) => {
                args.iter_mut().for_each(expr);
                if *f == RuntimeFn::AtTime && args.len() == 1 {
                    let bin = |op, a: Expr, b: Expr| Expr::Binary(op, Box::new(a), Box::new(b));
                    let x = bin(BinaryOp::Sub, args[0].clone(), Expr::Const(1e-11));
                    let t = Expr::Load(Place::Time);
                    let t_minus_dt = bin(BinaryOp::Sub, t.clone(), Expr::Load(Place::Dt));
                    *e = bin(
                        BinaryOp::And,
                        bin(BinaryOp::Le, x.clone(), t),
                        bin(BinaryOp::Gt, x, t_minus_dt),
                    );
                }
            }
        }
    }
    fn place(p: &mut Place) {
        if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } = p {
            expr(index);
        }
    }
    fn stmts(body: &mut Vec<Stmt>) {
        body.retain(|s| {
            !matches!(s, Stmt::Eval(Expr::Runtime(RuntimeFn::AtTime, args)) if args.iter().all(pure))
        });
        for s in body {
            match s {
                Stmt::Assign(p, e) => {
                    place(p);
                    expr(e);
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    expr(cond);
                    stmts(then);
                    stmts(otherwise);
                }
                Stmt::While { cond, body } => {
                    expr(cond);
                    stmts(body);
                }
                Stmt::Eval(e) => expr(e),
                Stmt::SolveDense { a, b, .. } => a.iter_mut().chain(b).for_each(expr),
                Stmt::Return => {}
            }
        }
    }
    let mut out = ir.clone();
    for f in &mut out.functions {
        stmts(&mut f.body);
    }
    for (_, k) in &mut out.kernels {
        stmts(&mut k.body);
    }
    out
}

/// Compiles every function and kernel of `ir` to machine code.
pub fn compile(ir: &Mechanism, options: &JitOptions) -> Result<JitMechanism, JitError> {
    let started = Instant::now();
    let original = ir;
    let lowered = at_time_in_place(ir);
    let ir = &lowered;
    let mut env = module::new_env()?;
    let ptr = env.module.target_config().pointer_type();
    let mut function_ids = Vec::with_capacity(ir.functions.len());
    for (k, f) in ir.functions.iter().enumerate() {
        let sig = function_signature(&env.module, f.params);
        let id = env
            .module
            .declare_function(&format!("f{k}_{}", f.name), Linkage::Local, &sig)
            .map_err(|e| JitError::Cranelift(format!("declaring {}: {e}", f.name)))?;
        function_ids.push(id);
    }
    let mut kernel_sig = env.module.make_signature();
    kernel_sig
        .params
        .push(cranelift_codegen::ir::AbiParam::new(ptr));
    let mut kernel_ids: Vec<(KernelKind, FuncId)> = Vec::new();
    for (kind, _) in &ir.kernels {
        if kernel_ids.iter().any(|(k, _)| k == kind) {
            return Err(JitError::Unsupported(format!(
                "mechanism {}: two {kind:?} kernels",
                ir.name
            )));
        }
        let id = env
            .module
            .declare_function(&kernel_symbol(*kind), Linkage::Export, &kernel_sig)
            .map_err(|e| JitError::Cranelift(format!("declaring kernel {kind:?}: {e}")))?;
        kernel_ids.push((*kind, id));
    }

    let mut ctx = env.module.make_context();
    let mut fctx = FunctionBuilderContext::new();
    let mut clif = String::new();
    let imports = std::mem::take(&mut env.imports);
    let has_fma = env.has_fma;
    let frontend = env.module.isa().frontend_config();

    for (k, f) in ir.functions.iter().enumerate() {
        ctx.func.signature = function_signature(&env.module, f.params);
        ctx.func.name = UserFuncName::user(0, function_ids[k].as_u32());
        let mut sh = Shared {
            module: &mut env.module,
            imports: &imports,
            functions: &function_ids,
            mech: ir,
            refs: Default::default(),
            ptr,
            what: format!("function {}", f.name),
        };
        let mut b = FunctionBuilder::new(&mut ctx.func, &mut fctx);
        build_function(&mut sh, &mut b, f)?;
        b.finalize(frontend);
        define(
            &mut env.module,
            &mut ctx,
            function_ids[k],
            &mut clif,
            options,
            &format!("function {}", f.name),
        )?;
    }

    let mut vectorised = Vec::new();
    for (kind, kernel) in &ir.kernels {
        let id = kernel_ids.iter().find(|(k, _)| k == kind).unwrap().1;
        let want_vector =
            options.vector == VectorMode::Auto && vector::eligible(ir, *kind, kernel).is_ok();
        let mut done = false;
        for vector in [true, false] {
            if vector && !want_vector {
                continue;
            }
            ctx.func.signature = kernel_sig.clone();
            ctx.func.name = UserFuncName::user(0, id.as_u32());
            let mut sh = Shared {
                module: &mut env.module,
                imports: &imports,
                functions: &function_ids,
                mech: ir,
                refs: Default::default(),
                ptr,
                what: format!("kernel {kind:?}"),
            };
            let mut b = FunctionBuilder::new(&mut ctx.func, &mut fctx);
            let built = build_kernel(&mut sh, &mut b, *kind, kernel, vector, has_fma);
            if let Err(e) = built {
                // The half-built function is thrown away; the contexts start afresh.
                env.module.clear_context(&mut ctx);
                fctx = FunctionBuilderContext::new();
                if vector {
                    continue;
                }
                return Err(e);
            }
            b.finalize(frontend);
            let label = format!("kernel {kind:?}{}", if vector { " (f64x2)" } else { "" });
            match define(&mut env.module, &mut ctx, id, &mut clif, options, &label) {
                Ok(()) => {
                    if vector {
                        vectorised.push(*kind);
                    }
                    done = true;
                    break;
                }
                // A vector instruction the host lacks: fall back to the scalar loop.
                Err(_) if vector => continue,
                Err(e) => return Err(e),
            }
        }
        debug_assert!(done);
    }

    env.module
        .finalize_definitions()
        .map_err(|e| JitError::Cranelift(format!("finalising: {e}")))?;
    let kernels = kernel_ids
        .iter()
        .map(|&(kind, id)| {
            let code = env.module.get_finalized_function(id);
            // SAFETY: the function was defined with the kernel signature `fn(*mut KernelData)`.
            let f: KernelFn = unsafe { std::mem::transmute::<*const u8, KernelFn>(code) };
            (kind, f)
        })
        .collect();
    Ok(JitMechanism {
        ir: original.clone(),
        module: Some(env.module),
        kernels,
        vectorised,
        clif,
        compile_time: started.elapsed(),
    })
}

fn define(
    module: &mut JITModule,
    ctx: &mut Context,
    id: FuncId,
    clif: &mut String,
    options: &JitOptions,
    label: &str,
) -> Result<(), JitError> {
    let text = options.emit_clif.then(|| ctx.func.display().to_string());
    // SINEW_JIT_DISASM=1 prints the machine code (a debugging aid for code-generation work).
    let disasm = std::env::var_os("SINEW_JIT_DISASM").is_some();
    ctx.set_disasm(disasm);
    let r = module
        .define_function(id, ctx)
        .map_err(|e| JitError::Cranelift(format!("{label}: {e:?}")));
    if disasm && let Some(code) = ctx.compiled_code().and_then(|c| c.vcode.clone()) {
        eprintln!("; {label} (machine code)\n{code}");
    }
    module.clear_context(ctx);
    r?;
    if let Some(text) = text {
        clif.push_str(&format!("; {label}\n{text}\n"));
    }
    Ok(())
}

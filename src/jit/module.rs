//! The Cranelift JIT module a mechanism is compiled into: target flags, and the symbols compiled code
//! imports (libm and the `sinew_*` runtime trampolines), registered by address so the JIT calls the
//! very functions the interpreter reaches through `f64` methods.

use super::JitError;
use crate::mech::ir::{MathFn, RuntimeFn};
use crate::mech::runtime as rt;
use cranelift_codegen::ir::{AbiParam, Signature, types};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{FuncId, Linkage, Module};
use std::collections::HashMap;

/// The C math library, as Rust's `f64` methods reach it on this platform (`f64::exp` calls `exp`,
/// `f64::ln` calls `log`, `%` on f64 calls `fmod`, …).
mod libm {
    unsafe extern "C" {
        pub safe fn exp(x: f64) -> f64;
        pub safe fn log(x: f64) -> f64;
        pub safe fn log10(x: f64) -> f64;
        pub safe fn sin(x: f64) -> f64;
        pub safe fn cos(x: f64) -> f64;
        pub safe fn tan(x: f64) -> f64;
        pub safe fn asin(x: f64) -> f64;
        pub safe fn acos(x: f64) -> f64;
        pub safe fn atan(x: f64) -> f64;
        pub safe fn sinh(x: f64) -> f64;
        pub safe fn cosh(x: f64) -> f64;
        pub safe fn tanh(x: f64) -> f64;
        pub safe fn erf(x: f64) -> f64;
        pub safe fn pow(x: f64, y: f64) -> f64;
        pub safe fn atan2(y: f64, x: f64) -> f64;
        pub safe fn fmod(x: f64, y: f64) -> f64;
    }
}

/// The libm symbol behind a [`MathFn`], or `None` when Cranelift has an exact instruction for it.
pub fn libm_symbol(f: MathFn) -> Option<&'static str> {
    Some(match f {
        MathFn::Exp => "exp",
        MathFn::Log => "log",
        MathFn::Log10 => "log10",
        MathFn::Sin => "sin",
        MathFn::Cos => "cos",
        MathFn::Tan => "tan",
        MathFn::Asin => "asin",
        MathFn::Acos => "acos",
        MathFn::Atan => "atan",
        MathFn::Sinh => "sinh",
        MathFn::Cosh => "cosh",
        MathFn::Tanh => "tanh",
        MathFn::Erf => "erf",
        MathFn::Pow => "pow",
        MathFn::Atan2 => "atan2",
        MathFn::Fmod => "fmod",
        MathFn::Sqrt | MathFn::Fabs | MathFn::Floor | MathFn::Ceil => return None,
    })
}

/// Number of arguments a [`MathFn`] takes.
pub fn math_arity(f: MathFn) -> usize {
    match f {
        MathFn::Pow | MathFn::Atan2 | MathFn::Fmod => 2,
        _ => 1,
    }
}

/// Evaluates a [`MathFn`] at compile time (constant folding) through the same libm the compiled
/// code calls, so a folded constant equals what the call would have returned.
pub fn fold_math(f: MathFn, a: &[f64]) -> f64 {
    match f {
        MathFn::Exp => libm::exp(a[0]),
        MathFn::Log => libm::log(a[0]),
        MathFn::Log10 => libm::log10(a[0]),
        MathFn::Sqrt => a[0].sqrt(),
        MathFn::Fabs => a[0].abs(),
        MathFn::Floor => a[0].floor(),
        MathFn::Ceil => a[0].ceil(),
        MathFn::Sin => libm::sin(a[0]),
        MathFn::Cos => libm::cos(a[0]),
        MathFn::Tan => libm::tan(a[0]),
        MathFn::Asin => libm::asin(a[0]),
        MathFn::Acos => libm::acos(a[0]),
        MathFn::Atan => libm::atan(a[0]),
        MathFn::Sinh => libm::sinh(a[0]),
        MathFn::Cosh => libm::cosh(a[0]),
        MathFn::Tanh => libm::tanh(a[0]),
        MathFn::Erf => libm::erf(a[0]),
        MathFn::Pow => libm::pow(a[0], a[1]),
        MathFn::Atan2 => libm::atan2(a[0], a[1]),
        MathFn::Fmod => libm::fmod(a[0], a[1]),
    }
}

/// `pow` as compiled code calls it (for folding `BinaryOp::Pow`).
pub fn fold_pow(a: f64, b: f64) -> f64 {
    libm::pow(a, b)
}

/// The trampoline symbol behind a [`RuntimeFn`] and its number of f64 arguments (after the runtime
/// pointer and the instance).
pub fn runtime_symbol(f: RuntimeFn) -> (&'static str, usize) {
    match f {
        RuntimeFn::NetSend => ("sinew_net_send", 2),
        RuntimeFn::NetEvent => ("sinew_net_event", 1),
        RuntimeFn::NetMove => ("sinew_net_move", 1),
        RuntimeFn::Uniform => ("sinew_uniform", 0),
        RuntimeFn::Normal => ("sinew_normal", 2),
        RuntimeFn::Exponential => ("sinew_exponential", 1),
        RuntimeFn::Poisson => ("sinew_poisson", 1),
        RuntimeFn::SetSeed => ("sinew_set_seed", 1),
        RuntimeFn::AtTime => ("sinew_at_time", 1),
        RuntimeFn::Fail => ("sinew_fail", 2),
        RuntimeFn::Random => ("sinew_random", 5),
    }
}

const RUNTIME_FNS: [RuntimeFn; 11] = [
    RuntimeFn::NetSend,
    RuntimeFn::NetEvent,
    RuntimeFn::NetMove,
    RuntimeFn::Uniform,
    RuntimeFn::Normal,
    RuntimeFn::Exponential,
    RuntimeFn::Poisson,
    RuntimeFn::SetSeed,
    RuntimeFn::AtTime,
    RuntimeFn::Fail,
    RuntimeFn::Random,
];

fn libm_address(name: &str) -> *const u8 {
    match name {
        "exp" => libm::exp as *const u8,
        "log" => libm::log as *const u8,
        "log10" => libm::log10 as *const u8,
        "sin" => libm::sin as *const u8,
        "cos" => libm::cos as *const u8,
        "tan" => libm::tan as *const u8,
        "asin" => libm::asin as *const u8,
        "acos" => libm::acos as *const u8,
        "atan" => libm::atan as *const u8,
        "sinh" => libm::sinh as *const u8,
        "cosh" => libm::cosh as *const u8,
        "tanh" => libm::tanh as *const u8,
        "erf" => libm::erf as *const u8,
        "pow" => libm::pow as *const u8,
        "atan2" => libm::atan2 as *const u8,
        _ => libm::fmod as *const u8,
    }
}

/// The libm functions compiled code may import.
pub const LIBM_NAMES: [&str; 16] = [
    "exp", "log", "log10", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh",
    "erf", "pow", "atan2", "fmod",
];

/// A fresh JIT module for the host, with every import registered and declared.
pub struct JitEnv {
    pub module: JITModule,
    /// Declared imports by symbol name.
    pub imports: HashMap<&'static str, FuncId>,
    /// Whether the host has FMA (used only inside the vector exp, never for IR arithmetic).
    pub has_fma: bool,
}

pub fn new_env() -> Result<JitEnv, JitError> {
    let mut flags = settings::builder();
    let set = |flags: &mut settings::Builder, k: &str, v: &str| {
        flags
            .set(k, v)
            .map_err(|e| JitError::Setup(format!("cranelift flag {k}={v}: {e}")))
    };
    set(&mut flags, "opt_level", "speed")?;
    set(&mut flags, "use_colocated_libcalls", "false")?;
    set(&mut flags, "is_pic", "false")?;
    // The IR verifier is a large share of compile time; debug builds (and so the tests) keep it.
    let verify = if cfg!(debug_assertions) {
        "true"
    } else {
        "false"
    };
    set(&mut flags, "enable_verifier", verify)?;
    let isa_builder =
        cranelift_native::builder().map_err(|e| JitError::Setup(format!("host target: {e}")))?;
    let isa = isa_builder
        .finish(settings::Flags::new(flags))
        .map_err(|e| JitError::Setup(format!("host target: {e}")))?;
    let has_fma = host_has_fma();
    let mut jb = JITBuilder::with_isa(isa, cranelift_module::default_libcall_names());
    for name in LIBM_NAMES {
        jb.symbol(name, libm_address(name));
    }
    jb.symbol("sinew_net_send", rt::sinew_net_send as *const u8);
    jb.symbol("sinew_net_event", rt::sinew_net_event as *const u8);
    jb.symbol("sinew_net_move", rt::sinew_net_move as *const u8);
    jb.symbol("sinew_uniform", rt::sinew_uniform as *const u8);
    jb.symbol("sinew_normal", rt::sinew_normal as *const u8);
    jb.symbol("sinew_exponential", rt::sinew_exponential as *const u8);
    jb.symbol("sinew_poisson", rt::sinew_poisson as *const u8);
    jb.symbol("sinew_set_seed", rt::sinew_set_seed as *const u8);
    jb.symbol("sinew_at_time", rt::sinew_at_time as *const u8);
    jb.symbol("sinew_fail", rt::sinew_fail as *const u8);
    jb.symbol("sinew_random", rt::sinew_random as *const u8);
    jb.symbol("sinew_solve_dense", rt::sinew_solve_dense as *const u8);
    let mut module = JITModule::new(jb);
    let mut imports = HashMap::new();
    let ptr = module.target_config().pointer_type();
    let f64_sig = |module: &JITModule, n: usize| {
        let mut s = module.make_signature();
        s.params.extend((0..n).map(|_| AbiParam::new(types::F64)));
        s.returns.push(AbiParam::new(types::F64));
        s
    };
    for name in LIBM_NAMES {
        let n = if matches!(name, "pow" | "atan2" | "fmod") {
            2
        } else {
            1
        };
        let sig = f64_sig(&module, n);
        imports.insert(name, declare(&mut module, name, &sig)?);
    }
    for f in RUNTIME_FNS {
        let (name, n) = runtime_symbol(f);
        let mut sig = module.make_signature();
        sig.params.push(AbiParam::new(ptr));
        sig.params.push(AbiParam::new(types::I64));
        sig.params.extend((0..n).map(|_| AbiParam::new(types::F64)));
        sig.returns.push(AbiParam::new(types::F64));
        imports.insert(name, declare(&mut module, name, &sig)?);
    }
    let mut sig = module.make_signature();
    sig.params.push(AbiParam::new(types::I64));
    sig.params.push(AbiParam::new(ptr));
    sig.params.push(AbiParam::new(ptr));
    sig.returns.push(AbiParam::new(types::I64));
    imports.insert(
        "sinew_solve_dense",
        declare(&mut module, "sinew_solve_dense", &sig)?,
    );
    Ok(JitEnv {
        module,
        imports,
        has_fma,
    })
}

fn declare(module: &mut JITModule, name: &str, sig: &Signature) -> Result<FuncId, JitError> {
    module
        .declare_function(name, Linkage::Import, sig)
        .map_err(|e| JitError::Setup(format!("importing {name}: {e}")))
}

fn host_has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

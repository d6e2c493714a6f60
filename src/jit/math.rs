//! Vector math the f64x2 path needs and Cranelift lacks: `exp` on two lanes.
//!
//! exp(x) = 2^k · exp(r) with k = round(x / ln 2) and r = x − k·ln 2 (Cody–Waite: ln 2 split in a
//! high part with trailing zero bits, so k·ln2_hi is exact), exp(r) by a degree-13 Taylor polynomial
//! on |r| ≤ ln2/2 (truncation error below 1e-17), and 2^k built from exponent bits. 2^k is applied as
//! two factors 2^k1 · 2^k2, so results that overflow to ∞ or underflow into subnormals or 0 come out
//! right; x is clamped to [-746, 710] first so that k stays in range (exp is ∞ above ~709.8 and 0
//! below ~-745.2 anyway). NaN propagates through the clamp. Relative error is a few ulp (≤ 1e-15).

use cranelift_codegen::ir::Endianness;
use cranelift_codegen::ir::{InstBuilder, MemFlagsData, Value, types};
use cranelift_frontend::FunctionBuilder;

/// 1.5 · 2^52: adding it rounds a double of magnitude < 2^51 to an integer held in the low mantissa
/// bits.
const ROUND_MAGIC: f64 = 6755399441055744.0;
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// `k` in both lanes, as one 16-byte constant (a single load, foldable into the arithmetic) rather
/// than a scalar constant and a shuffle.
pub fn splat(b: &mut FunctionBuilder, k: f64) -> Value {
    let mut bytes = k.to_le_bytes().to_vec();
    bytes.extend_from_slice(&k.to_le_bytes());
    let c = b.func.dfg.constants.insert(bytes.into());
    b.ins().vconst(types::F64X2, c)
}

fn lanes_le() -> MemFlagsData {
    MemFlagsData::new().with_endianness(Endianness::Little)
}

/// `a * b + c`, fused when the host has FMA.
fn mul_add(b: &mut FunctionBuilder, fma: bool, x: Value, y: Value, z: Value) -> Value {
    if fma {
        b.ins().fma(x, y, z)
    } else {
        let p = b.ins().fmul(x, y);
        b.ins().fadd(p, z)
    }
}

/// 2^k for integral `kf` (|k| ≤ 1023) as f64x2, from exponent bits.
fn pow2(b: &mut FunctionBuilder, kf: Value) -> Value {
    let magic = splat(b, ROUND_MAGIC);
    let t = b.ins().fadd(kf, magic);
    let bits = b.ins().bitcast(types::I64X2, lanes_le(), t);
    let bias = b
        .ins()
        .iconst(types::I64, 1023 - ROUND_MAGIC.to_bits() as i64);
    let bias = b.ins().splat(types::I64X2, bias);
    let e = b.ins().iadd(bits, bias);
    let shift = b.ins().iconst(types::I32, 52);
    let e = b.ins().ishl(e, shift);
    b.ins().bitcast(types::F64X2, lanes_le(), e)
}

/// Round to nearest integer (ties to even) for |x| < 2^51.
fn round(b: &mut FunctionBuilder, x: Value) -> Value {
    let magic = splat(b, ROUND_MAGIC);
    let t = b.ins().fadd(x, magic);
    b.ins().fsub(t, magic)
}

/// Emits exp of both lanes of an f64x2.
pub fn vector_exp(b: &mut FunctionBuilder, fma: bool, x: Value) -> Value {
    let lo = splat(b, -746.0);
    let hi = splat(b, 710.0);
    let x = b.ins().fmax(x, lo);
    let x = b.ins().fmin(x, hi);
    let log2e = splat(b, std::f64::consts::LOG2_E);
    let scaled = b.ins().fmul(x, log2e);
    let kf = round(b, scaled);
    let minus_kf = b.ins().fneg(kf);
    let ln2_hi = splat(b, LN2_HI);
    let ln2_lo = splat(b, LN2_LO);
    let r = mul_add(b, fma, minus_kf, ln2_hi, x);
    let r = mul_add(b, fma, minus_kf, ln2_lo, r);
    // Horner: 1 + r(1 + r/2(1 + r/3(…))) written with the coefficients 1/n!.
    let mut fact = [1.0f64; 14];
    for n in 1..14 {
        fact[n] = fact[n - 1] * n as f64;
    }
    let mut p = splat(b, 1.0 / fact[13]);
    for n in (0..13).rev() {
        let c = splat(b, 1.0 / fact[n]);
        p = mul_add(b, fma, p, r, c);
    }
    let half = splat(b, 0.5);
    let k_half = b.ins().fmul(kf, half);
    let k1 = round(b, k_half);
    let k2 = b.ins().fsub(kf, k1);
    let s1 = pow2(b, k1);
    let s2 = pow2(b, k2);
    let y = b.ins().fmul(p, s1);
    b.ins().fmul(y, s2)
}

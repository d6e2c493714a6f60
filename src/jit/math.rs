//! Vector math the f64x2 path needs and Cranelift lacks: `exp` on two lanes.
//!
//! exp(x) = 2^k · exp(r) with k = round(x / ln 2) and r = x − k·ln 2 (Cody–Waite: ln 2 split in a
//! high part with trailing zero bits, so k·ln2_hi is exact), exp(r) by a degree-10 near-minimax polynomial
//! on |r| ≤ ln2/2 (approximation error below 2.2e-16) evaluated by Estrin's scheme (short dependency
//! chains), and 2^k built from exponent bits. 2^k is applied as
//! two factors 2^k1 · 2^k2, so results that overflow to ∞ or underflow into subnormals or 0 come out
//! right; x is clamped to [-746, 710] first so that k stays in range (exp is ∞ above ~709.8 and 0
//! below ~-745.2 anyway). NaN propagates through the clamp. Relative error is a few ulp (≤ 1e-15).

use cranelift_codegen::ir::Endianness;
use cranelift_codegen::ir::condcodes::FloatCC;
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

/// Coefficients c0…c10 (ascending) of a degree-10 polynomial close to the minimax approximation of
/// exp on [-ln2/2, ln2/2] (widened by 0.05 %): error below 2.2e-16 there, so rounding in the
/// evaluation dominates. Fitted by Chebyshev interpolation in 50-digit arithmetic.
const EXP_POLY: [f64; 11] = [
    f64::from_bits(0x3ff0_0000_0000_0000),
    f64::from_bits(0x3ff0_0000_0000_001f),
    f64::from_bits(0x3fe0_0000_0000_0005),
    f64::from_bits(0x3fc5_5555_5554_b6b4),
    f64::from_bits(0x3fa5_5555_5555_2079),
    f64::from_bits(0x3f81_1111_12de_c9fc),
    f64::from_bits(0x3f56_c16c_17f5_2666),
    f64::from_bits(0x3f2a_0197_8808_c6ba),
    f64::from_bits(0x3efa_019a_63bb_0bc2),
    f64::from_bits(0x3ec7_2fb3_9255_33b7),
    f64::from_bits(0x3e92_8a2f_14d6_7e43),
];

/// `x < bound ? bound : x` (or `>` with `above`), lane by lane; NaN lanes stay NaN. A compare and
/// a blend, where Cranelift's `fmin`/`fmax` take a NaN-propagating sequence several times longer.
fn clamp_one(b: &mut FunctionBuilder, x: Value, bound: f64, above: bool) -> Value {
    let k = splat(b, bound);
    let cc = if above {
        FloatCC::GreaterThan
    } else {
        FloatCC::LessThan
    };
    let m = b.ins().fcmp(cc, x, k);
    let m = b.ins().bitcast(types::F64X2, lanes_le(), m);
    b.ins().bitselect(m, k, x)
}

/// Emits exp of both lanes of an f64x2.
pub fn vector_exp(b: &mut FunctionBuilder, fma: bool, x: Value) -> Value {
    let x = clamp_one(b, x, -746.0, false);
    let x = clamp_one(b, x, 710.0, true);
    let log2e = splat(b, std::f64::consts::LOG2_E);
    let scaled = b.ins().fmul(x, log2e);
    // t holds k = round(x / ln 2) in its low mantissa bits; kf is k as a double.
    let magic = splat(b, ROUND_MAGIC);
    let t = b.ins().fadd(scaled, magic);
    let kf = b.ins().fsub(t, magic);
    let minus_kf = b.ins().fneg(kf);
    let ln2_hi = splat(b, LN2_HI);
    let ln2_lo = splat(b, LN2_LO);
    let r = mul_add(b, fma, minus_kf, ln2_hi, x);
    let r = mul_add(b, fma, minus_kf, ln2_lo, r);
    // Estrin's scheme: pairs, then pairs of pairs, so the dependency chain is 4 deep, not 10.
    let c: Vec<Value> = EXP_POLY.iter().map(|&k| splat(b, k)).collect();
    let r2 = b.ins().fmul(r, r);
    let r4 = b.ins().fmul(r2, r2);
    let r8 = b.ins().fmul(r4, r4);
    let p01 = mul_add(b, fma, c[1], r, c[0]);
    let p23 = mul_add(b, fma, c[3], r, c[2]);
    let p45 = mul_add(b, fma, c[5], r, c[4]);
    let p67 = mul_add(b, fma, c[7], r, c[6]);
    let p89 = mul_add(b, fma, c[9], r, c[8]);
    let q0 = mul_add(b, fma, p23, r2, p01);
    let q1 = mul_add(b, fma, p67, r2, p45);
    let q2 = mul_add(b, fma, c[10], r2, p89);
    let s0 = mul_add(b, fma, q1, r4, q0);
    let p = mul_add(b, fma, q2, r8, s0);
    // 2^k as 2^k1 · 2^k2 with k1 = floor(k/2), k2 = k - k1, straight from t's bits: u = k + 2046
    // (≥ 0 for the clamped x) gives the biased exponents k1 + 1023 = u >> 1 and k2 + 1023 = u - (u >> 1).
    let bits = b.ins().bitcast(types::I64X2, lanes_le(), t);
    let bias = b
        .ins()
        .iconst(types::I64, 2046 - ROUND_MAGIC.to_bits() as i64);
    let bias = b.ins().splat(types::I64X2, bias);
    let u = b.ins().iadd(bits, bias);
    let one = b.ins().iconst(types::I32, 1);
    let e1 = b.ins().ushr(u, one);
    let e2 = b.ins().isub(u, e1);
    let shift = b.ins().iconst(types::I32, 52);
    let e1 = b.ins().ishl(e1, shift);
    let e2 = b.ins().ishl(e2, shift);
    let s1 = b.ins().bitcast(types::F64X2, lanes_le(), e1);
    let s2 = b.ins().bitcast(types::F64X2, lanes_le(), e2);
    let y = b.ins().fmul(p, s1);
    b.ins().fmul(y, s2)
}

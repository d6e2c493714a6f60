//! NEURON 9's `RANDOM` streams: Philox4x32-10 (Salmon, Moraes, Dror and Shaw, "Parallel random
//! numbers: as easy as 1, 2, 3", SC 2011) with the stream layout and conversions NEURON 9.0.2's
//! `nrnran123_*` functions use, so a `RANDOM` variable draws NEURON's numbers bit for bit.
//!
//! What NEURON 9.0.2 does, as measured from its Python API (`NMODLRandom` `get_ids`, `set_ids`,
//! `get_seq`, `set_seq`, `uniform`) and a test mechanism recording `random_uniform`,
//! `random_normal` and `random_negexp` every step (docs/language-support.md has the summary):
//!
//! - A stream is a 128-bit counter `[seq, id3, id1, id2]` and a key `[global index, 0]`; one
//!   Philox block gives four 32-bit words, drawn in order (`which` = 0..3). The block is computed
//!   when the stream is made, by `setseq`, and right after its fourth word is drawn, when the
//!   counter is incremented (with carry: past seq = 2³² − 1 it carries into id3).
//!   `setids` changes the counter but not the block already computed.
//! - A new stream (each RANDOM variable of each instance, when NEURON allocates the instance) has
//!   ids (1, 0, n), n = 1, 2, … counting every stream the process made so far.
//! - uniform: word w ↦ (w + 1) · (1 / 4294967297), in (0, 1) (both ends excluded).
//! - negexp: −log(uniform); with a mean, mean · that.
//! - normal: Marsaglia's polar method on pairs of uniforms, v = 2u − 1, s = v₁² + v₂², pairs with
//!   s ≥ 1 rejected, result v₁ · √(−2 log s / s) (v₂'s partner value is not kept); with mean and
//!   sd, mean + sd · that.
//! - setseq(x) (`random_setseq`, `set_seq`): x is seq · 4 + which; x < 0, NaN and x > 2⁴⁰ − 1
//!   give 0; otherwise x is truncated, seq = (x / 4) mod 2³², which = x mod 4.

/// Philox4x32 round multipliers and Weyl key increments (the published constants).
const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// One Philox4x32-10 block: ten rounds of the counter under the key, the key bumped by the Weyl
/// constants between rounds.
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k = [k[0].wrapping_add(W0), k[1].wrapping_add(W1)];
        }
        let p0 = u64::from(M0) * u64::from(c[0]);
        let p1 = u64::from(M1) * u64::from(c[2]);
        let (hi0, lo0) = ((p0 >> 32) as u32, p0 as u32);
        let (hi1, lo1) = ((p1 >> 32) as u32, p1 as u32);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// What a `RuntimeFn::Random` call does (its first argument).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum RandomOp {
    /// `random_uniform(r)`, `random_dpick(r)`: in (0, 1).
    Uniform = 0,
    /// `random_negexp(r)`: mean 1.
    Negexp = 1,
    /// `random_normal(r)`: mean 0, sd 1.
    Normal = 2,
    /// `random_ipick(r)`: the next 32-bit word, as a number.
    Ipick = 3,
    /// `random_setseq(r, x)`.
    SetSeq = 4,
    /// `random_setids(r, id1, id2, id3)`.
    SetIds = 5,
}

impl RandomOp {
    pub fn from_code(code: f64) -> Option<RandomOp> {
        Some(match code as i64 {
            0 => RandomOp::Uniform,
            1 => RandomOp::Negexp,
            2 => RandomOp::Normal,
            3 => RandomOp::Ipick,
            4 => RandomOp::SetSeq,
            5 => RandomOp::SetIds,
            _ => return None,
        })
    }
}

/// `(uint32_t)x` for a double as NEURON's x86-64 build converts one (through a 64-bit signed
/// conversion that gives 2⁶³ for NaN and values out of range): the low 32 bits of trunc(x).
pub fn c_u32(x: f64) -> u32 {
    if (-9_223_372_036_854_775_808.0..9_223_372_036_854_775_808.0).contains(&x) {
        (x as i64) as u32
    } else {
        0
    }
}

/// One RANDOM variable's stream (NEURON's `nrnran123_State`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Random123 {
    counter: [u32; 4],
    key: [u32; 2],
    block: [u32; 4],
    which: u8,
}

impl Random123 {
    /// A stream with ids (id1, id2, id3) at sequence 0, under `global_index`
    /// (`Random123_globalindex`, 0 by default).
    pub fn new(ids: [u32; 3], global_index: u32) -> Random123 {
        let counter = [0, ids[2], ids[0], ids[1]];
        let key = [global_index, 0];
        Random123 {
            counter,
            key,
            block: philox4x32_10(counter, key),
            which: 0,
        }
    }

    /// The ids (id1, id2, id3), as NEURON's `get_ids` reports them.
    pub fn ids(&self) -> [u32; 3] {
        [self.counter[2], self.counter[3], self.counter[1]]
    }

    /// seq · 4 + which, as NEURON's `get_seq` reports it.
    pub fn seq(&self) -> f64 {
        f64::from(self.counter[0]) * 4.0 + f64::from(self.which)
    }

    /// `setids`: the block already computed is kept (NEURON's behaviour), so up to four more
    /// words may come from the old ids before the next block; call [`Random123::set_seq`] after.
    pub fn set_ids(&mut self, ids: [u32; 3]) {
        self.counter[1] = ids[2];
        self.counter[2] = ids[0];
        self.counter[3] = ids[1];
    }

    /// `setseq(x)` with x = seq · 4 + which (see the module comment for out-of-range x).
    pub fn set_seq(&mut self, x: f64) {
        let x = if (0.0..=1_099_511_627_775.0).contains(&x) {
            x as u64
        } else {
            0
        };
        self.counter[0] = (x >> 2) as u32;
        self.which = (x & 3) as u8;
        self.block = philox4x32_10(self.counter, self.key);
    }

    /// The next 32-bit word.
    pub fn ipick(&mut self) -> u32 {
        let w = self.block[usize::from(self.which & 3)];
        self.which += 1;
        if self.which >= 4 {
            self.which = 0;
            for word in &mut self.counter {
                *word = word.wrapping_add(1);
                if *word != 0 {
                    break;
                }
            }
            self.block = philox4x32_10(self.counter, self.key);
        }
        w
    }

    /// In (0, 1): (w + 1) / (2³² + 1), as NEURON computes it (a product with the reciprocal).
    pub fn uniform(&mut self) -> f64 {
        (f64::from(self.ipick()) + 1.0) * (1.0 / 4_294_967_297.0)
    }

    /// Exponential with mean 1.
    pub fn negexp(&mut self) -> f64 {
        -self.uniform().ln()
    }

    /// Standard normal, by the polar method: pairs are drawn again while s > 1 (s = 1 is kept, as
    /// NEURON's loop keeps it; s = 0 cannot occur, as 2u − 1 is never 0 for these u).
    pub fn normal(&mut self) -> f64 {
        loop {
            let v1 = 2.0 * self.uniform() - 1.0;
            let v2 = 2.0 * self.uniform() - 1.0;
            let s = v1 * v1 + v2 * v2;
            if s <= 1.0 {
                return v1 * (-2.0 * s.ln() / s).sqrt();
            }
        }
    }

    /// One `RuntimeFn::Random` call: a draw, or a change of the stream (returning 0).
    pub fn apply(&mut self, op: RandomOp, args: [f64; 3]) -> f64 {
        match op {
            RandomOp::Uniform => self.uniform(),
            RandomOp::Negexp => self.negexp(),
            RandomOp::Normal => self.normal(),
            RandomOp::Ipick => f64::from(self.ipick()),
            RandomOp::SetSeq => {
                self.set_seq(args[0]);
                0.0
            }
            RandomOp::SetIds => {
                self.set_ids([c_u32(args[0]), c_u32(args[1]), c_u32(args[2])]);
                0.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn philox_known_answers() {
        // Random123's published known-answer vectors for philox4x32-10.
        assert_eq!(
            philox4x32_10([0, 0, 0, 0], [0, 0]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    /// Numbers printed by NEURON 9.0.2 (`h.NetStim().ranvar`, the first stream of a process).
    #[test]
    fn neuron_first_stream() {
        let mut r = Random123::new([1, 0, 1], 0);
        assert_eq!(r.uniform(), 0.47589958122095566);
        assert_eq!(r.uniform(), 0.3583531143706401);
        assert_eq!(r.uniform(), 0.3984944342173416);
        assert_eq!(r.seq(), 3.0);
        r.set_ids([5, 7, 11]);
        r.set_seq(10.0);
        assert_eq!(r.uniform(), 0.06245714331454198);
        assert_eq!(r.uniform(), 0.5724235338688773);
        r.set_seq(0.0);
        assert_eq!(r.uniform(), 0.9881096042254685);
        let mut g = Random123::new([5, 7, 11], 3);
        assert_eq!(g.uniform(), 0.7934185686070895);
        assert_eq!(g.uniform(), 0.13650316089938785);
    }

    #[test]
    fn set_seq_edges_and_carry() {
        let mut r = Random123::new([1, 0, 1], 0);
        for (x, seq) in [
            (10.7, 10.0),
            (-1.0, 0.0),
            (f64::NAN, 0.0),
            (17179869189.0, 5.0),
            (1099511627775.0, 17179869183.0),
            (1099511627775.5, 0.0),
            (1e20, 0.0),
        ] {
            r.set_seq(x);
            assert_eq!(r.seq(), seq, "{x}");
        }
        // past seq 2^32 - 1 the counter carries into id3: NEURON's next numbers are those of
        // the stream (1, 0, 2)
        r.set_seq(4.0 * 4294967295.0 + 2.0);
        assert_eq!(r.uniform(), 0.6619061558363246);
        assert_eq!(r.uniform(), 0.1696679370548418);
        assert_eq!(r.ids(), [1, 0, 2]);
        assert_eq!(r.uniform(), 0.8373038575897683);
        // setids keeps the block already computed
        let mut s = Random123::new([1, 0, 1], 0);
        s.set_ids([5, 7, 11]);
        assert_eq!(s.uniform(), 0.47589958122095566);
    }

    #[test]
    fn conversions() {
        assert_eq!(c_u32(5.9), 5);
        assert_eq!(c_u32(-1.0), u32::MAX);
        assert_eq!(c_u32(f64::NAN), 0);
        assert_eq!(c_u32(1e30), 0);
        assert_eq!(c_u32(4294967296.0 + 3.0), 3);
    }
}

//! "Is this my watermark?": the check value carried with the payload, the score of a
//! detection and the model of its false-alarm probability. Beyond the paper, which reads bits
//! but never says whether a mesh carries a mark at all.
//!
//! Two questions, two tests:
//! - *Is there a mark where this key looks?* The score: how many carrier patches have a ratio
//!   λ1/λ3 where embedding puts a 0, near 1 (eqs. 18-19 with K = 1: a spherical cloud).
//!   Unmarked patches land there rarely and at a rate that varies from mesh to mesh, so the
//!   count over M patches is modelled as beta-binomial (a binomial whose rate is itself
//!   Beta-distributed across meshes and keys), fitted to the unmarked meshes of
//!   `bench/calibration`.
//! - *Is it this key's mark?* The check value: the last `check_bits` = c of the M carried bits
//!   are the top c bits of a CRC-32 of the payload. Any other key unscrambles other bits
//!   (`key::scramble`), which match with probability 2^-c exactly (the truncated CRC is linear
//!   and onto, so uniform bits give a uniform check value). The score cannot do this: a wrong
//!   key whose α equals the right one's reads the same, marked patches.

use crate::params::Params;

/// Most check bits: a CRC-32 truncated to c bits.
pub const MAX_CHECK_BITS: usize = 32;

/// Rate at which carrier patches of unmarked meshes look embedded, and the overdispersion
/// ρ = 1 / (a + b + 1) of its Beta law across meshes and keys: the fit of
/// `spectralmark calibrate` on every shared mesh and the generated ones
/// (bench/calibration/summary.md), paper preset.
pub const UNMARKED_RATE: f64 = 0.0083;
pub const UNMARKED_OVERDISPERSION: f64 = 0.03;

/// A detection is significant when an unmarked mesh reaches its score with at most this
/// probability (the beta-binomial tail).
pub const SCORE_GATE: f64 = 1e-4;

/// The answer of a detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Verdict {
    /// A watermark of this key: the score is significant and, with a check value, it matches.
    Found,
    /// No watermark of this key (unmarked mesh, another key, or erased by an attack); the bits
    /// are a best guess.
    NotFound,
}

/// The verdict with the numbers behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judgement {
    pub verdict: Verdict,
    /// Fraction of the M carrier patches whose ratio sits where embedding puts a 0, near 1
    /// (`score_count`); about 1/2 for a mark, near 0 for unmarked meshes.
    pub score: f64,
    /// Probability that an unmarked mesh scores at least this high (modelled).
    pub p_score: f64,
    /// `Some(matches)` when the parameters carry a check value, `None` in raw mode.
    pub check: Option<bool>,
    /// Probability that a mesh without this key's watermark is reported `Found` (see `judge`);
    /// 1 when the verdict is `NotFound`.
    pub p_false: f64,
}

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320) of the bit count (u32, little
/// endian) followed by the bits packed most significant first.
pub fn crc32_bits(bits: &[bool]) -> u32 {
    let mut bytes = (bits.len() as u32).to_le_bytes().to_vec();
    bytes.extend(bits.chunks(8).map(|c| {
        c.iter()
            .enumerate()
            .fold(0u8, |a, (i, &b)| a | (b as u8) << (7 - i))
    }));
    let mut crc = !0u32;
    for byte in bytes {
        crc ^= byte as u32;
        for _ in 0..8 {
            crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
        }
    }
    !crc
}

/// The c check bits of a payload: the top c bits of its CRC-32, most significant first.
pub fn check_value(payload: &[bool], c: usize) -> Vec<bool> {
    let crc = crc32_bits(payload);
    (0..c.min(MAX_CHECK_BITS))
        .map(|i| (crc >> (31 - i)) & 1 == 1)
        .collect()
}

/// Where a ratio sits: `Some(false)` where embedding puts a 0 (within √T of 1), `Some(true)`
/// where it puts a 1 (within √(K/T) of K: geometric halves of the gaps to T, so a mark keeps
/// counting after mild attacks that leave every bit on its side of T), `None` elsewhere.
/// Cho: the statistic at least α/2 from neutral, on either side.
pub fn embedded_like(ratio: f64, p: &Params) -> Option<bool> {
    if p.cho().is_some() {
        let clear = ratio.max(1.0 / ratio) >= 1.0 + p.cho_strength / 2.0;
        return clear.then_some(ratio > 1.0);
    }
    if ratio < p.threshold.sqrt() {
        Some(false)
    } else if (ratio / p.strength).ln().abs() < (p.strength / p.threshold).sqrt().ln() {
        Some(true)
    } else {
        None
    }
}

/// (k0, k1): carriers whose ratio sits where embedding puts a 0, and a 1.
pub fn counts(ratios: &[f64], p: &Params) -> (usize, usize) {
    ratios
        .iter()
        .fold((0, 0), |(k0, k1), &r| match embedded_like(r, p) {
            Some(false) => (k0 + 1, k1),
            Some(true) => (k0, k1 + 1),
            None => (k0, k1),
        })
}

/// The count the score model is about: k0, the carriers near 1. A cloud of high-frequency
/// coefficients that is nearly a sphere is rare without embedding (bench/calibration: 0 to 3
/// of 64 carriers on the shared and generated meshes, where 20 to 56 sit near K by nature:
/// the high band of a surface is flat, so λ3 is small), while the scrambling makes about half
/// of a mark's bits zeros whatever the payload (Binomial(M, 1/2)).
pub fn score_count(ratios: &[f64], p: &Params) -> usize {
    score_of_counts(counts(ratios, p))
}

/// `score_count` from (k0, k1).
pub fn score_of_counts((k0, _k1): (usize, usize)) -> usize {
    k0
}

/// ln P(X = j), j = 0..=n, for X beta-binomial over n trials with mean `q` and
/// overdispersion `rho` (ρ = 0 is the binomial), from the pmf recurrence
/// f(j+1)/f(j) = (n-j)/(j+1) · (j+a)/(n-j-1+b), a = q(1/ρ - 1), b = (1-q)(1/ρ - 1).
pub fn beta_binomial_ln_pmf(n: usize, q: f64, rho: f64) -> Vec<f64> {
    let mut logf = vec![0.0f64; n + 1];
    let nf = n as f64;
    if rho <= 0.0 {
        logf[0] = nf * (1.0 - q).ln();
        for j in 0..n {
            let jf = j as f64;
            logf[j + 1] = logf[j] + ((nf - jf) / (jf + 1.0)).ln() + (q / (1.0 - q)).ln();
        }
    } else {
        let s = 1.0 / rho - 1.0;
        let (a, b) = (q * s, (1.0 - q) * s);
        // f(0) = B(a, n+b) / B(a, b) = prod_j (b+j) / (a+b+j).
        logf[0] = (0..n)
            .map(|j| ((b + j as f64) / (a + b + j as f64)).ln())
            .sum();
        for j in 0..n {
            let jf = j as f64;
            logf[j + 1] =
                logf[j] + ((nf - jf) / (jf + 1.0)).ln() + ((jf + a) / (nf - jf - 1.0 + b)).ln();
        }
    }
    logf
}

/// P(X >= k) for X beta-binomial as in `beta_binomial_ln_pmf`, summed in the log domain.
pub fn beta_binomial_tail(k: usize, n: usize, q: f64, rho: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n {
        return 0.0;
    }
    let logf = beta_binomial_ln_pmf(n, q, rho);
    let top = logf[k..].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = logf[k..].iter().map(|&l| (l - top).exp()).sum();
    (top + sum.ln()).exp().min(1.0)
}

/// The verdict on one detection: `ratios` of the M carriers and the unscrambled `bits`.
///
/// - Spectral, raw mode (c = 0): `Found` when the score is significant; `p_false` = p_score,
///   the false-alarm probability against unmarked meshes. A wrong key with the right key's α
///   reads the same marked patches and is found too: raw mode cannot tell keys apart.
/// - With a check value: `Found` when the check matches and the score is significant;
///   `p_false` = 2^-c: a mesh marked with another key passes the score and then the check
///   with probability 2^-c (an unmarked mesh with 2^-c · p_score, smaller).
/// - Cho (bins and therefore the score do not depend on the key, and the score has no
///   calibrated model): only the check value can answer, `Found` when it matches, p_false =
///   2^-c; in raw mode a Cho detection is never `Found`.
pub fn judge(ratios: &[f64], bits: &[bool], p: &Params) -> Judgement {
    let m = ratios.len();
    let k = score_count(ratios, p);
    let score = k as f64 / m.max(1) as f64;
    let cho = p.cho().is_some();
    let p_score = if cho {
        1.0
    } else {
        beta_binomial_tail(k, m, UNMARKED_RATE, UNMARKED_OVERDISPERSION)
    };
    let c = p.check_bits;
    let check = (c > 0 && bits.len() > c).then(|| {
        let (payload, carried) = bits.split_at(bits.len() - c);
        check_value(payload, c) == carried
    });
    let p_check = 0.5f64.powi(c as i32);
    let (found, p_false) = match (cho, check) {
        (false, None) => (p_score <= SCORE_GATE, p_score),
        (false, Some(ok)) => (ok && p_score <= SCORE_GATE, p_check),
        (true, Some(ok)) => (ok, p_check),
        (true, None) => (false, 1.0),
    };
    Judgement {
        verdict: if found {
            Verdict::Found
        } else {
            Verdict::NotFound
        },
        score,
        p_score,
        check,
        p_false: if found { p_false } else { 1.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        // CRC-32/ISO-HDLC of "123456789" is 0xCBF43926; here the length prefix comes first,
        // so check the plain algorithm on the same bytes through the bit packing.
        let mut crc = !0u32;
        for &byte in b"123456789" {
            crc ^= byte as u32;
            for _ in 0..8 {
                crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
            }
        }
        assert_eq!(!crc, 0xCBF4_3926);
        // The packing: 8 bits of 0x31 = '1' after the length prefix.
        let bits: Vec<bool> = (0..8).map(|i| (0x31u8 >> (7 - i)) & 1 == 1).collect();
        let mut crc = !0u32;
        for byte in [8u8, 0, 0, 0, 0x31] {
            crc ^= byte as u32;
            for _ in 0..8 {
                crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
            }
        }
        assert_eq!(crc32_bits(&bits), !crc);
    }

    #[test]
    fn random_bits_pass_a_c_bit_check_with_probability_two_to_minus_c() {
        // SplitMix64 stream: 64-bit words as 56 payload + 8 check bits.
        let mut z = 7u64;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        let trials = 64_000;
        let mut pass = 0;
        for _ in 0..trials {
            let w = next();
            let bits: Vec<bool> = (0..64).map(|i| (w >> i) & 1 == 1).collect();
            if check_value(&bits[..56], 8) == bits[56..] {
                pass += 1;
            }
        }
        // Expected 250, standard deviation 15.8: a 5-sigma band.
        assert!((171..=329).contains(&pass), "{pass} passes of {trials}");
    }

    #[test]
    fn the_check_value_catches_every_single_bit_error() {
        let payload: Vec<bool> = (0..48).map(|i| (i * 7) % 3 == 0).collect();
        let c = check_value(&payload, 16);
        for i in 0..48 {
            let mut flipped = payload.clone();
            flipped[i] = !flipped[i];
            assert_ne!(check_value(&flipped, 16), c, "bit {i}");
        }
    }

    #[test]
    fn beta_binomial_tail_matches_closed_forms() {
        // Binomial: P(X >= n) = q^n, P(X >= 1) = 1 - (1-q)^n.
        assert!((beta_binomial_tail(10, 10, 0.3, 0.0) / 0.3f64.powi(10) - 1.0).abs() < 1e-12);
        assert!((beta_binomial_tail(1, 10, 0.3, 0.0) - (1.0 - 0.7f64.powi(10))).abs() < 1e-12);
        // Beta-binomial with a = b = 1 (q = 1/2, rho = 1/3) is uniform on 0..=n.
        for k in 0..=20 {
            let want = (21 - k) as f64 / 21.0;
            assert!((beta_binomial_tail(k, 20, 0.5, 1.0 / 3.0) - want).abs() < 1e-12);
        }
        assert_eq!(beta_binomial_tail(0, 5, 0.2, 0.1), 1.0);
        assert_eq!(beta_binomial_tail(6, 5, 0.2, 0.1), 0.0);
    }
}

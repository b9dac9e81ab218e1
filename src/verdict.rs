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
//! - With several patches per bit (`repeats` > 1) the first question is asked of this key's
//!   grouping instead: do each bit's patches agree more than a random grouping makes them
//!   (one-way analysis of variance of their ln ratios, Fisher's F)? Another key groups the
//!   same patches at random, so this test does tell keys apart.
//!
//! Nothing here knows the methods: each method gives its `Score` (the count by its own rule of
//! where a soft value sits, `WatermarkMethod::embedded_like`, and which `Model` judges it), and
//! `judge` answers from that and the check value.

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
#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    pub verdict: Verdict,
    /// Fraction of the M carrier patches whose ratio sits where embedding puts a 0, near 1
    /// (`score_count`); about 1/2 for a mark, near 0 for unmarked meshes. With `Model::Tail`
    /// the method's own score instead (the surface method: S / M).
    pub score: f64,
    /// Probability that an unmarked mesh scores at least this high (modelled); with `repeats`
    /// > 1 that another grouping's patches agree as much (the F test of `judge`).
    pub p_score: f64,
    /// `Some(matches)` when the parameters carry a check value, `None` in raw mode.
    pub check: Option<bool>,
    /// Probability that a mesh without this key's watermark is reported `Found` (see `judge`);
    /// 1 when the verdict is `NotFound`.
    pub p_false: f64,
    /// L, the payload's length: the one whose check value matched (`unseal`), else M - c.
    pub payload_bits: usize,
    /// The M bits: as read, or when found after soft-decision decoding (`unseal_soft`) with
    /// the weak bits it flipped corrected.
    pub bits: Vec<bool>,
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

/// Check bits of the defaults (issue 21): a wrong key passes one reading's check with
/// probability 2^-32 (and with the zero padding of a shorter payload, less), so that the
/// readings key-only detection tries (`crate::detect_any`, a few dozen) still leave a
/// false-alarm probability near 1e-8. 16 check bits would give about 1e-3 over those
/// readings: too weak a figure to show in a dispute.
pub const DEFAULT_CHECK_BITS: usize = 32;

/// Carrier counts M of the defaults (`params::carriers_for`): a payload is carried in the
/// smallest that holds it and its check bits, so that detection with only the key tries these
/// few (`crate::detect_any`) instead of every M. 64 holds the paper preset's 32-bit payloads
/// with 32 check bits (its N = 70 patches leave about 68 usable), 80 a 48-bit payload, 96 a
/// 64-bit one.
pub const CARRIER_COUNTS: [usize; 3] = [64, 80, 96];

/// The M carried bits of a payload of L <= M - c bits (issue 21): the payload, its c check
/// bits (`check_value`) and M - L - c zeros. L = M - c is the layout without padding that
/// explicit parameters have always used, bit for bit; a shorter payload is carried with
/// zeros so that detection can read it without being told L (`unseal`). Raw mode (c = 0)
/// carries exactly M payload bits.
pub fn seal(payload: &[bool], bits: usize, check_bits: usize) -> Vec<bool> {
    let mut carried = payload.to_vec();
    carried.extend(check_value(payload, check_bits));
    carried.resize(bits.max(carried.len()), false);
    carried
}

/// The payload length L whose check value and zero padding `bits` carry (`seal`), longest
/// first; `None` when none does or in raw mode. The check value covers L itself
/// (`crc32_bits` starts with the bit count), so each L is a hypothesis of its own.
pub fn unseal(bits: &[bool], check_bits: usize) -> Option<usize> {
    let (m, c) = (bits.len(), check_bits);
    if c == 0 || m <= c {
        return None;
    }
    (1..=m - c).rev().find(|&l| {
        bits[l + c..].iter().all(|&b| !b) && check_value(&bits[..l], c) == bits[l..l + c]
    })
}

/// Probability that M uniform bits pass `unseal` (a reading of a mesh without this key's
/// mark: another key unscrambles other bits, `key::scramble`): length L passes with 2^-(M-L)
/// (c check bits, each uniform since the truncated CRC is linear and onto, and M - L - c
/// zeros), so the union over L = 1..=M-c is 2^-c (2 - 2^-(M-c-1)) < 2^-(c-1): trying every
/// length costs one check bit.
pub fn p_unseal(bits: usize, check_bits: usize) -> f64 {
    if check_bits == 0 || bits <= check_bits {
        return 1.0;
    }
    (1..=bits - check_bits)
        .map(|l| 0.5f64.powi((bits - l) as i32))
        .sum::<f64>()
        .min(1.0)
}

/// Soft-decision decoding: with c check bits, reading also tries the `decoding_patterns(c)`
/// most likely error patterns of the M bits, most likely first: the flip sets of least total
/// reliability (Σ |ln(ratio / threshold)| of the bits flipped), which a soft detector's
/// errors follow (an attack leaves wrong the bits it weakened). Each pattern is one more
/// hypothesis for a wrong key, so p_false is multiplied by their number, and the number
/// grows only with check bits beyond 22: every reading keeps a false-alarm probability of
/// at most 2^-21 (4.8e-7) after decoding, so that key-only detection's 16 readings stay near
/// 1e-5 (7.6e-6, up to twice that where a nearly symmetric frame adds an orientation to each
/// reading in the frame): 1024 patterns at the default 32 check bits, none for c <= 22, where a check keeps
/// its exact 2^-c meaning. Measured against 128 patterns (2^-24 per reading) on the same
/// 120 reads: found with the key alone 40/40, 39/40, 33/40 (fandisk, rocker-arm, homer
/// mirrored) with 128, 40/40, 40/40, 37/40 with 1024.
///
/// Why the most likely patterns and not every flip of the few weakest bits (Chase, this
/// decoder until issue 27): on mirrored fandisk, rocker-arm and homer after smoothing 5
/// iterations (10 keys each, 64 carriers), 9 reads were left with 1 to 4 wrong bits and not
/// found; the wrong bits sat at ranks 0-6 of reliability in 5 of them but at 13, 25, 10 and
/// 12/24/53 in the others, beyond Chase's 4 weakest, while a single wrong bit of rank 13 costs
/// less than most pairs among the weakest 8.
pub fn decoding_patterns(check_bits: usize) -> usize {
    1 << check_bits.saturating_sub(22).min(10)
}

/// Patterns `unseal_soft` tries on M bits with c check bits: `decoding_patterns(c)`, or
/// every subset of the M bits when there are fewer.
pub fn patterns_tried(bits: usize, check_bits: usize) -> usize {
    let all = if bits >= 63 {
        usize::MAX
    } else {
        1usize << bits
    };
    decoding_patterns(check_bits).min(all)
}

/// The `count` flip sets of least total cost, in ascending order of (cost, indices), as
/// lists of indices into `cost` (non-negative). The empty set first. Each set S with largest
/// element j (in the order of ascending cost) has exactly one parent, S without j if j - 1 is
/// in S, else S with j - 1 in place of j, whose cost is no larger; so a heap that expands
/// each popped set by "add j + 1" and "replace j by j + 1" pops every set in order, and only
/// `count` of them are ever expanded.
fn least_cost_sets(cost: &[f64], count: usize) -> Vec<Vec<usize>> {
    use std::cmp::Ordering;
    use std::collections::BinaryHeap;
    let mut order: Vec<usize> = (0..cost.len()).collect();
    order.sort_by(|&a, &b| cost[a].total_cmp(&cost[b]).then(a.cmp(&b)));
    let w: Vec<f64> = order.iter().map(|&i| cost[i].max(0.0)).collect();
    // Ranks into `order`; the heap is a min-heap on (cost, ranks).
    struct Entry(f64, Vec<usize>);
    impl PartialEq for Entry {
        fn eq(&self, o: &Self) -> bool {
            self.cmp(o) == Ordering::Equal
        }
    }
    impl Eq for Entry {}
    impl PartialOrd for Entry {
        fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Entry {
        fn cmp(&self, o: &Self) -> Ordering {
            o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
        }
    }
    let mut out = vec![Vec::new()];
    let mut heap = BinaryHeap::new();
    if !w.is_empty() {
        heap.push(Entry(w[0], vec![0]));
    }
    while out.len() < count {
        let Some(Entry(c, set)) = heap.pop() else {
            break;
        };
        let j = *set.last().expect("non-empty");
        if j + 1 < w.len() {
            let mut add = set.clone();
            add.push(j + 1);
            heap.push(Entry(c + w[j + 1], add));
            let mut replace = set.clone();
            *replace.last_mut().expect("non-empty") = j + 1;
            heap.push(Entry(c - w[j] + w[j + 1], replace));
        }
        out.push(set.iter().map(|&r| order[r]).collect());
    }
    out
}

/// `unseal` with soft-decision decoding: the first of the `patterns_tried` most likely error
/// patterns (by `reliability`, one per bit; see `decoding_patterns`) whose bits unseal, with
/// the payload length and the corrected bits.
pub fn unseal_soft(
    bits: &[bool],
    reliability: &[f64],
    check_bits: usize,
) -> Option<(usize, Vec<bool>)> {
    let cost: Vec<f64> = (0..bits.len())
        .map(|i| {
            let r = reliability.get(i).copied().unwrap_or(f64::INFINITY);
            if r.is_nan() { 0.0 } else { r.abs() }
        })
        .collect();
    for set in least_cost_sets(&cost, patterns_tried(bits.len(), check_bits)) {
        let mut b = bits.to_vec();
        for &i in &set {
            b[i] = !b[i];
        }
        if let Some(l) = unseal(&b, check_bits) {
            return Some((l, b));
        }
    }
    None
}

/// A method's answer to the first question: how many of the M carriers have a soft value where
/// embedding puts a 0 (the method's own rule, `WatermarkMethod::embedded_like`), and which
/// model says how likely that count is on a mesh without this mark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// k0, the carriers whose soft value sits where embedding puts a 0 (`score_count`).
    pub count: usize,
    /// M, the carriers read.
    pub carriers: usize,
    pub model: Model,
}

/// How a method's count is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Model {
    /// No calibrated model of unmarked meshes (Cho's statistics, the surface method's
    /// correlations): only the check value can answer, and raw mode is never `Found`.
    None,
    /// The beta-binomial fit of unmarked meshes (`UNMARKED_RATE`, `UNMARKED_OVERDISPERSION`):
    /// the paper's patch spectra, one patch per bit.
    Unmarked,
    /// The agreement test's probability that another grouping of the patches agrees as much
    /// (`repeats` > 1: one-way analysis of variance, `f_tail`), in place of the count's tail.
    Agreement(f64),
    /// A statistic the method normalises by decoys and models itself (the surface method:
    /// S = Σ z_j², its correlation with the key's pattern over those with public decoy
    /// patterns, `decoy_tail`): `score` is reported in place of the count's fraction (S / M)
    /// and `p` is P(S ≥ s) on a mesh without this key's mark. Like `None`, only the check value
    /// answers: the score is not required (attacks lower it while the bits still read), and raw
    /// mode is never `Found` (it carries p for the caller to read).
    Tail { score: f64, p: f64 },
}

impl Score {
    /// The score of the soft values `ratios` of the M carriers under a method's rule `like`
    /// (`embedded_like`) and `model`.
    pub fn of(ratios: &[f64], like: impl Fn(f64) -> Option<bool>, model: Model) -> Score {
        Score {
            count: score_count(ratios, like),
            carriers: ratios.len(),
            model,
        }
    }
}

/// (k0, k1): carriers whose ratio sits where embedding puts a 0, and a 1, by the method's
/// rule `like` (`Some(false)`: where it puts a 0, `Some(true)`: a 1, `None`: elsewhere).
pub fn counts(ratios: &[f64], like: impl Fn(f64) -> Option<bool>) -> (usize, usize) {
    ratios.iter().fold((0, 0), |(k0, k1), &r| match like(r) {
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
pub fn score_count(ratios: &[f64], like: impl Fn(f64) -> Option<bool>) -> usize {
    score_of_counts(counts(ratios, like))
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

/// ln Γ(x) for x > 0: Lanczos (g = 7, 9 coefficients), relative error ~1e-15.
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 - x) = π / sin(π x).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = G[1..]
        .iter()
        .enumerate()
        .fold(G[0], |a, (i, &g)| a + g / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The continued fraction of I_x(a, b) (modified Lentz), for x < (a + 1) / (a + b + 2).
fn beta_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    d = 1.0 / if d.abs() < TINY { TINY } else { d };
    let mut h = d;
    for m in 1..=100_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        for aa in [
            m * (b - m) * x / ((qam + m2) * (a + m2)),
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
        ] {
            d = 1.0 + aa * d;
            d = 1.0 / if d.abs() < TINY { TINY } else { d };
            c = 1.0 + aa / c;
            if c.abs() < TINY {
                c = TINY;
            }
            h *= d * c;
        }
        if (d * c - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// I_x(a, b), the regularised incomplete beta function, a, b > 0, 0 <= x <= 1.
pub fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(x, a, b) / a
    } else {
        1.0 - front * beta_fraction(1.0 - x, b, a) / b
    }
}

/// P(F >= f) for F distributed as Fisher's F with (d1, d2) degrees of freedom.
pub fn f_tail(f: f64, d1: f64, d2: f64) -> f64 {
    if f.is_nan() || f <= 0.0 {
        return 1.0;
    }
    if f.is_infinite() {
        return 0.0;
    }
    incomplete_beta(d2 / (d2 + d1 * f), d2 / 2.0, d1 / 2.0).clamp(0.0, 1.0)
}

/// P(S ≥ s) for S the sum of `terms` independent F(1, `nu`) variables: the surface method's
/// decoy-normalised score on a mesh without this key's mark. With D decoys and Gaussian
/// correlations of one variance each region's z² = C² / mean of the decoys' C² is Student's
/// t² with D degrees of freedom, F(1, D); the measured null is heavier, and the surface
/// method calls this with the fitted `SURFACE_NULL_DF` instead of D = 16.
///
/// Computed, not approximated by moments: F(1, ν) has a polynomial tail (P(F ≥ x) ~
/// x^-ν/2), so a normal or gamma fitted to the sum's mean and variance is too light where one
/// region's z² alone makes the score (P(S ≥ s) ≥ M P(F ≥ s - (M - 1) μ), which a gamma's
/// exponential tail falls below far out). The one term's law is put on a grid (each bin's
/// mass split between its two ends so as to keep its mean: `f_tail` of F(3, ν - 2) gives
/// E[F; bin]) and convolved `terms` times by squaring; the grid reaches Mμ + 40σ + 300 (951
/// at M = 64, ν = 16; 1038 at ν = 11) and beyond it the answer is P(S ≥ end of grid), an
/// upper bound. The grid's step, a quarter of one term's standard deviation, widens each
/// term's variance by at most 1.6 % (up to about 1300 terms; then the grid's 4096 points set
/// the step, wider: conservative). The unit tests check it against a Monte Carlo of the sum.
/// Cached per (terms, ν).
pub fn decoy_tail(s: f64, terms: usize, nu: usize) -> f64 {
    if terms == 0 || s.is_nan() {
        return if s > 0.0 { 0.0 } else { 1.0 };
    }
    if !(s > 0.0) {
        return 1.0;
    }
    let law = sum_of_f_law(terms, nu);
    // A lattice point's mass stands for the half steps either side of it (the split is a
    // linear interpolation of the density), so the continuous law's P(S ≥ k step) is halfway
    // between the lattice's P(S ≥ k step) and P(S ≥ (k + 1) step).
    let x = s / law.step + 0.5;
    if x >= (law.tail.len() - 1) as f64 {
        return *law.tail.last().expect("a grid");
    }
    // Log-linear between the lattice points: the tail of a continuous law between them.
    let k = x.floor() as usize;
    let (a, b) = (law.tail[k], law.tail[k + 1]);
    let w = x - k as f64;
    if a > 0.0 && b > 0.0 {
        (a.ln() * (1.0 - w) + b.ln() * w).exp().min(1.0)
    } else {
        a * (1.0 - w) + b * w
    }
}

/// The sum's tail on the lattice: `tail[k]` = P(S ≥ k · step); the last entry is the mass
/// beyond the grid.
struct SumLaw {
    step: f64,
    tail: Vec<f64>,
}

fn sum_of_f_law(terms: usize, nu: usize) -> std::sync::Arc<SumLaw> {
    use std::sync::{Arc, Mutex};
    static CACHE: Mutex<Vec<(usize, usize, Arc<SumLaw>)>> = Mutex::new(Vec::new());
    if let Some(hit) = CACHE
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
        .find(|c| c.0 == terms && c.1 == nu)
    {
        return hit.2.clone();
    }
    // ν ≥ 5: one term's variance is finite.
    let law = Arc::new(compute_sum_of_f(terms, nu.max(5)));
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if cache.len() > 16 {
        cache.remove(0);
    }
    cache.push((terms, nu, law.clone()));
    law
}

/// A lattice law: mass at k · step for k < len, and `over`, the mass at or beyond the end.
struct Lattice {
    mass: Vec<f64>,
    over: f64,
}

/// The law of the sum of two independent lattice variables, cut at the same end.
fn convolve(a: &Lattice, b: &Lattice) -> Lattice {
    let n = a.mass.len();
    let mut mass = vec![0.0; n];
    for (i, &ai) in a.mass.iter().enumerate() {
        if ai == 0.0 {
            continue;
        }
        for (c, &bj) in mass[i..].iter_mut().zip(&b.mass) {
            *c += ai * bj;
        }
    }
    // What leaves the grid, summed from positive terms (no cancellation, so the far tail
    // keeps its relative accuracy): a beyond it, or b beyond it, or both inside with the
    // sum beyond.
    let mut suffix = vec![0.0; n + 1];
    for j in (0..n).rev() {
        suffix[j] = suffix[j + 1] + b.mass[j];
    }
    let (sum_a, sum_b) = (a.mass.iter().sum::<f64>(), suffix[0]);
    let inside_over: f64 = (1..n).map(|i| a.mass[i] * suffix[n - i]).sum();
    Lattice {
        mass,
        over: a.over * (sum_b + b.over) + b.over * sum_a + inside_over,
    }
}

fn compute_sum_of_f(terms: usize, d: usize) -> SumLaw {
    let df = d as f64;
    let mean = df / (df - 2.0);
    let var = 2.0 * df * df * (df - 1.0) / ((df - 2.0).powi(2) * (df - 4.0));
    let m = terms as f64;
    let end = m * mean + 40.0 * (m * var).sqrt() + 300.0;
    let step = (0.25 * var.sqrt()).max(end / 4096.0);
    let n = (end / step).ceil() as usize + 1;
    // One term: bin [k h, (k+1) h) has mass w and first moment e = E[F; bin], which
    // x f(x) of F(1, d) being μ times the density of F(3, d - 2) at x (d - 2) / (3 d) gives;
    // split between k and k + 1 so that the mean is kept.
    let y = (df - 2.0) / (3.0 * df);
    let upper = |x: f64| f_tail(x, 1.0, df);
    let moment = |x: f64| mean * f_tail(x * y, 3.0, df - 2.0);
    let mut one = Lattice {
        mass: vec![0.0; n],
        over: 0.0,
    };
    for k in 0..n {
        let (lo, hi) = (k as f64 * step, (k + 1) as f64 * step);
        let w = (if k == 0 { 1.0 } else { upper(lo) }) - upper(hi);
        let e = (if k == 0 { mean } else { moment(lo) }) - moment(hi);
        let up = ((e - lo * w) / step).clamp(0.0, w.max(0.0));
        one.mass[k] += w.max(0.0) - up;
        if k + 1 < n {
            one.mass[k + 1] += up;
        } else {
            one.over += up;
        }
    }
    one.over += upper(n as f64 * step);
    // Squaring: the sum of `terms` copies.
    let mut result: Option<Lattice> = None;
    let mut power = one;
    let mut left = terms;
    while left > 0 {
        if left & 1 == 1 {
            result = Some(match result {
                None => Lattice {
                    mass: power.mass.clone(),
                    over: power.over,
                },
                Some(r) => convolve(&r, &power),
            });
        }
        left >>= 1;
        if left > 0 {
            power = convolve(&power, &power);
        }
    }
    let law = result.expect("terms > 0");
    let mut tail = vec![0.0; n + 1];
    tail[n] = law.over.clamp(0.0, 1.0);
    for k in (0..n).rev() {
        tail[k] = (tail[k + 1] + law.mass[k]).min(1.0);
    }
    SumLaw { step, tail }
}

/// Degrees of freedom ν of the surface method's null model: S is judged as a sum of M
/// F(1, ν), not F(1, 16) as 16 decoys and Gaussian correlations would give. Measured
/// (bench/calibration/surface, 22,000 readings of 11 meshes unmarked and marked with another
/// key): mean 75.7 and standard deviation 16.9 at M = 64, against 73.1 and 14.5 for F(1, 16),
/// and a tail 7 times the F(1, 16) sum's at S = 130; the ν that keeps the modelled tail
/// within the smallest factor of the measured one wherever 100 or more readings were seen
/// (the summary's scan).
pub const SURFACE_NULL_DF: usize = 11;

/// The verdict on one detection: the method's `score` of its M carriers and the unscrambled
/// `bits`, which carry a payload of some length L, its `check_bits` = c check bits and zero
/// padding (`seal`).
///
/// - With a check value: `Found` when some length L unseals the bits (`unseal`) and, for a
///   method with a calibrated score (`Model::Unmarked`, `Model::Agreement`), the score is
///   significant; `p_false` = `p_unseal`(M, c) < 2^-(c-1): a mesh marked with another key
///   passes the check of some length with that probability (an unmarked mesh's chance is
///   smaller still).
/// - Raw mode (c = 0) is never `Found` (issue 21): without a check value nothing tells this
///   key's bits from another key's, or from bits an attack flipped, so the bits are reported
///   unverified. `p_score` still answers "is there a mark of this kind at all?" where the
///   method has a calibrated score (`Model::Unmarked`: a wrong key whose α equals the right
///   one's reads the same marked patches and scores alike, so it is no statement about the
///   key).
/// - `Model::None` (Cho: bins and therefore the score do not depend on the key, and the score
///   has no calibrated model): only the check value answers.
///
/// - `Model::Tail` (the surface method's decoy-normalised score): as `Model::None`, with
///   p_score the modelled tail of the score (`decoy_tail`) and the score itself (S / M) in
///   place of the count's fraction.
///
/// `Model::Agreement` (with `repeats` > 1): the probability that a grouping of the patches
/// which is not this key's makes each bit's patches agree as much (`patches::agreement`), and
/// p_score is that instead of the count's tail. It asks for this key's structure and
/// survives attacks that move the bits' ratios away from 1 and K (smoothing: every bit 0 at
/// 3.7-4.3 at 2.2M vertices) and empty the count.
pub fn judge(score: &Score, bits: &[bool], check_bits: usize) -> Judgement {
    judge_soft(score, bits, &[], check_bits)
}

/// `judge` with the bits' reliabilities for soft-decision decoding (`unseal_soft`): a reading
/// whose check passes after flipping some of its weakest bits is found with the corrected bits
/// (`Judgement::bits`), and p_false counts every pattern tried.
pub fn judge_soft(
    score: &Score,
    bits: &[bool],
    reliability: &[f64],
    check_bits: usize,
) -> Judgement {
    let (k, m) = (score.count, score.carriers);
    let mut fraction = k as f64 / m.max(1) as f64;
    let (modelled, p_score) = match score.model {
        Model::None => (false, 1.0),
        Model::Unmarked => (
            true,
            beta_binomial_tail(k, m, UNMARKED_RATE, UNMARKED_OVERDISPERSION),
        ),
        Model::Agreement(p) => (true, p),
        Model::Tail { score, p } => {
            fraction = score;
            (false, p)
        }
    };
    let c = check_bits;
    // Soft decoding only with a reliability per bit; without, the bits as read (one
    // pattern, so that p_false counts exactly the hypotheses tried).
    let soft = reliability.len() == bits.len();
    let decoded = (c > 0 && bits.len() > c).then(|| {
        if soft {
            unseal_soft(bits, reliability, c)
        } else {
            unseal(bits, c).map(|l| (l, bits.to_vec()))
        }
    });
    let check = decoded.as_ref().map(|l| l.is_some());
    let patterns = if soft {
        patterns_tried(bits.len(), c) as f64
    } else {
        1.0
    };
    let found = match check {
        Some(ok) => ok && (!modelled || p_score <= SCORE_GATE),
        None => false,
    };
    Judgement {
        verdict: if found {
            Verdict::Found
        } else {
            Verdict::NotFound
        },
        score: fraction,
        p_score,
        check,
        p_false: if found {
            (patterns * p_unseal(bits.len(), c)).min(1.0)
        } else {
            1.0
        },
        payload_bits: decoded
            .as_ref()
            .and_then(|d| d.as_ref().map(|(l, _)| *l))
            .unwrap_or(bits.len().saturating_sub(c)),
        bits: match decoded {
            Some(Some((_, b))) if found => b,
            _ => bits.to_vec(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_cost_sets_are_the_cheapest_subsets_in_order() {
        // Distinct costs (a few powers of two apart, so no two subsets tie).
        let cost: Vec<f64> = (0..10)
            .map(|i| ((i * 7) % 10) as f64 + 0.001 * (1 << i) as f64)
            .collect();
        let mut all: Vec<(f64, Vec<usize>)> = (0..1u32 << 10)
            .map(|m| {
                let set: Vec<usize> = (0..10).filter(|&i| m >> i & 1 == 1).collect();
                (set.iter().map(|&i| cost[i]).sum(), set)
            })
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let got = least_cost_sets(&cost, 300);
        assert_eq!(got.len(), 300);
        for (k, set) in got.iter().enumerate() {
            let mut s = set.clone();
            s.sort();
            assert_eq!(s, all[k].1, "set {k}");
        }
        // Every subset once when asked for more than there are.
        let every = least_cost_sets(&cost[..4], 100);
        assert_eq!(every.len(), 16);
        let mut masks: Vec<u32> = every
            .iter()
            .map(|s| s.iter().map(|&i| 1u32 << i).sum())
            .collect();
        masks.sort();
        masks.dedup();
        assert_eq!(masks.len(), 16);
    }

    #[test]
    fn f_tail_matches_closed_forms() {
        // ln Γ: Γ(1/2) = √π, Γ(10) = 9!, Γ(0.1) by reflection.
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.1) - 9.513_507_698_668_732f64.ln()).abs() < 1e-12);
        // d1 = 2: P(F >= f) = (1 + 2f/d2)^(-d2/2).
        for d2 in [10.0f64, 61.0, 4032.0] {
            for f in [0.5, 1.0, 3.0, 30.0] {
                let exact = (1.0 + 2.0 * f / d2).powf(-d2 / 2.0);
                let got = f_tail(f, 2.0, d2);
                // ln Γ of ~2000 carries ~1e-12 absolute: 1e-10 relative at d2 = 4032.
                assert!(
                    (got - exact).abs() <= 1e-10 * exact,
                    "{d2} {f} {got:e} {exact:e}"
                );
            }
        }
        // d1 = d2 = 1: P(F >= f) = 1 - (2/π) atan √f; d1 = d2: P(F >= 1) = 1/2.
        for f in [0.2f64, 1.0, 3.0, 100.0] {
            let exact = 1.0 - 2.0 / std::f64::consts::PI * f.sqrt().atan();
            assert!((f_tail(f, 1.0, 1.0) - exact).abs() < 1e-13, "{f}");
        }
        for d in [3.0, 63.0, 4000.0] {
            assert!((f_tail(1.0, d, d) - 0.5).abs() < 1e-12, "{d}");
        }
        assert_eq!(f_tail(0.0, 63.0, 4000.0), 1.0);
        assert_eq!(f_tail(f64::INFINITY, 63.0, 4000.0), 0.0);
        // Far tail: no underflow to a wrong 1, monotone.
        let (a, b) = (f_tail(5.0, 63.0, 4032.0), f_tail(50.0, 63.0, 4032.0));
        assert!(a > 0.0 && a < 1e-30 && b < a, "{a} {b}");
    }

    #[test]
    fn decoy_tail_matches_a_monte_carlo_of_sums_of_f() {
        // 100,000 sums of 64 independent F(1, 16) = Z² / (χ²₁₆ / 16), normals by Box-Muller
        // from a SplitMix64 stream.
        let mut z = 21u64;
        let mut uniform = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((x ^ (x >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut normal = || {
            let (u, v) = (uniform(), uniform());
            (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        };
        let (trials, terms, d) = (100_000usize, 64usize, 16usize);
        let mut sums: Vec<f64> = (0..trials)
            .map(|_| {
                (0..terms)
                    .map(|_| {
                        let num = normal().powi(2);
                        let den = (0..d).map(|_| normal().powi(2)).sum::<f64>() / d as f64;
                        num / den
                    })
                    .sum()
            })
            .collect();
        sums.sort_by(f64::total_cmp);
        let mean = sums.iter().sum::<f64>() / trials as f64;
        assert!((mean - 64.0 * 16.0 / 14.0).abs() < 0.3, "mean {mean}");
        // From the median to the 1e-3 tail (100 events): within 15 % where 1,000 or more
        // events were seen, 35 % where 100 (their binomial error is 3 % and 10 %).
        for q in [0.5, 0.2, 0.1, 0.03, 0.01, 0.003, 0.001] {
            let events = (q * trials as f64) as usize;
            let s = sums[trials - events];
            let model = decoy_tail(s, terms, d);
            let tolerance = if events >= 1000 { 0.15 } else { 0.35 };
            assert!(
                (model / q - 1.0).abs() < tolerance,
                "P(S ≥ {s:.1}): model {model:.3e}, Monte Carlo {q:.0e}"
            );
        }
        // The far tail: at least one term alone (64 P(F ≥ s) is the first-order tail of a
        // sum of subexponential terms), and falling.
        let (a, b) = (decoy_tail(300.0, 64, 16), decoy_tail(600.0, 64, 16));
        assert!(
            a >= 64.0 * f_tail(300.0 - 63.0 * 16.0 / 14.0, 1.0, 16.0),
            "{a:e}"
        );
        assert!(b < a && a < 1e-6, "{a:e} {b:e}");
        assert_eq!(decoy_tail(0.0, 64, 16), 1.0);
        assert_eq!(decoy_tail(-3.0, 64, 16), 1.0);
        // One term is F(1, 16) itself, up to the grid (0.45 wide).
        for x in [2.0, 8.0, 30.0] {
            let (got, want) = (decoy_tail(x, 1, 16), f_tail(x, 1.0, 16.0));
            assert!((got / want - 1.0).abs() < 0.05, "{x}: {got:e} vs {want:e}");
        }
    }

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

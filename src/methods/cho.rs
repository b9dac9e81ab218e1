//! The baselines of the paper's comparison: Cho, Prost, Jung (2007), blind watermarking by the
//! histogram of vertex norms, "ChoMean" (method I) and "ChoVar" (method II).
//!
//! Every vertex moves only along the ray from the object centre. The norms ρ_i = |v_i − c| are
//! split into `bins` bins of equal width over [ρ_min, ρ_max]; inside a bin they are normalised
//! to u ∈ [0, 1]. One bit per bin is carried by the mean of u (ChoMean: 1/2 for a uniform bin,
//! bit 1 pushes it to >= 1/2 + α, bit 0 to <= 1/2 − α) or by the second moment of û = 2u − 1
//! (ChoVar: 1/3 for a uniform bin, bit 1 pushes it to >= (1 + α)/3, bit 0 to <= (1 − α)/3).
//! The push is the histogram mapping u ↦ u^k (û ↦ sign(û)|û|^k), with one exponent k per bin
//! found iteratively (bisection; the statistic is monotone in k). A bin that already meets its
//! target is left unchanged.
//!
//! Differences from the paper, both for invariance and self-consistency:
//! - the centre is the volume centroid of section 2 of the spectral method (`align`), not the
//!   vertex mean, so it does not depend on the sampling density; it is invariant under
//!   similarity transforms and re-ordering like the mean;
//! - the key decides which bin carries which bit (a permutation) and scrambles the bits (XOR),
//!   so a wrong key reads noise;
//! - moving vertices moves the centroid a little, so embedding is a closed loop on its own
//!   output (re-centre, re-bin, re-map the bins that miss their target) until every carrier
//!   bin meets its target as `detect` will see it.

use super::interface::{Common, WatermarkMethod};
use crate::align;
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::progress::Control;
use crate::report::{Detection, EmbedReport, Embedding};
use crate::verdict::{Model, Score};
use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use sha2::{Digest, Sha256};

/// Which statistic of the normalised norms carries a bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ChoVariant {
    /// Method I: the mean of u ∈ [0, 1].
    Mean,
    /// Method II: the second moment of û = 2u − 1 ∈ [−1, 1].
    Var,
}

/// The baselines' own parameters, shared by embedding and detection; the bits are
/// `Params::bits`, one bin each. The closed loop takes at most 12 rounds (`MAX_ROUNDS`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChoParams {
    pub variant: ChoVariant,
    /// α: the shift of the statistic away from its neutral value (0.05 in the paper's
    /// comparison).
    pub strength: f64,
    /// Number of bins of the norm histogram (64 in the paper), at least the bits.
    pub bins: usize,
}

impl Default for ChoParams {
    fn default() -> Self {
        ChoParams {
            variant: ChoVariant::Mean,
            strength: 0.05,
            bins: 64,
        }
    }
}

impl ChoParams {
    /// The paper's ChoMean preset (α = 0.05, 64 bins; with the default 64 bits).
    pub fn mean() -> Self {
        Self::default()
    }

    /// The paper's ChoVar preset (α = 0.05, 64 bins; with the default 64 bits).
    pub fn var() -> Self {
        ChoParams {
            variant: ChoVariant::Var,
            ..Self::default()
        }
    }

    /// The checks of these parameters for `bits` bits, in the order they are reported.
    fn check(&self, bits: usize) -> Result<()> {
        let bad = Error::InvalidParameter;
        if self.bins == 0 || self.bins > 1 << 20 {
            return Err(bad("bins must be between 1 and 2^20"));
        }
        if bits == 0 {
            return Err(bad("bits must be at least 1"));
        }
        let limit = match self.variant {
            ChoVariant::Mean => 0.5,
            ChoVariant::Var => 1.0,
        };
        if !(self.strength > 0.0 && self.strength < limit) {
            return Err(bad(
                "strength alpha must lie in (0, 0.5) for ChoMean and in (0, 1) for ChoVar",
            ));
        }
        if bits > self.bins {
            return Err(Error::Capacity {
                requested: bits,
                available: self.bins,
            });
        }
        Ok(())
    }

    /// Neutral value of the statistic for a uniform bin: the decision boundary.
    fn neutral(&self) -> f64 {
        match self.variant {
            ChoVariant::Mean => 0.5,
            ChoVariant::Var => 1.0 / 3.0,
        }
    }

    /// The value a bin must reach (bit 1: at least, bit 0: at most).
    fn target(&self, bit: bool) -> f64 {
        let s = if bit { 1.0 } else { -1.0 };
        match self.variant {
            ChoVariant::Mean => 0.5 + s * self.strength,
            ChoVariant::Var => (1.0 + s * self.strength) / 3.0,
        }
    }
}

/// Keyed choices: bin of each bit and the scrambling keystream.
struct ChoKey {
    /// `carrier[i]`: the bin carrying bit i.
    carrier: Vec<usize>,
    scramble: Vec<bool>,
}

impl ChoKey {
    fn new(key: &[u8], p: &ChoParams, bits: usize) -> ChoKey {
        let mut h = Sha256::new();
        h.update(b"spectralmark/v1/cho/key");
        h.update((key.len() as u64).to_le_bytes());
        h.update(key);
        let seed: [u8; 32] = h.finalize().into();
        let sub_seed = |label: &[u8]| -> [u8; 32] {
            let mut h = Sha256::new();
            h.update(b"spectralmark/v1/cho/");
            h.update(label);
            h.update(seed);
            h.update((p.bins as u64).to_le_bytes());
            h.finalize().into()
        };
        let mut rng = ChaCha20Rng::from_seed(sub_seed(b"bins"));
        let mut perm: Vec<usize> = (0..p.bins).collect();
        for i in (1..perm.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            perm.swap(i, j);
        }
        perm.truncate(bits);
        let mut rng = ChaCha20Rng::from_seed(sub_seed(b"scramble"));
        let mut scramble = Vec::with_capacity(bits);
        while scramble.len() < bits {
            let w = rng.next_u64();
            for b in 0..64 {
                if scramble.len() < bits {
                    scramble.push((w >> b) & 1 == 1);
                }
            }
        }
        ChoKey {
            carrier: perm,
            scramble,
        }
    }

    fn xor(&self, bits: &[bool]) -> Vec<bool> {
        bits.iter()
            .zip(&self.scramble)
            .map(|(a, b)| a ^ b)
            .collect()
    }
}

/// The histogram of norms of one set of positions.
struct Histogram {
    centre: [f64; 3],
    rho: Vec<f64>,
    rho_min: f64,
    width: f64,
    /// Vertices of each bin.
    members: Vec<Vec<u32>>,
}

impl Histogram {
    /// The histogram of `mesh` (its own positions) around its volume centroid.
    fn new(mesh: &Mesh, bins: usize) -> Result<Histogram> {
        let centre = align::volume_moments(mesh)?.centre;
        let rho: Vec<f64> = mesh
            .positions()
            .iter()
            .map(|v| {
                let d = [0, 1, 2].map(|k| v[k] - centre[k]);
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            })
            .collect();
        let (lo, hi) = rho
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &r| {
                (a.min(r), b.max(r))
            });
        let width = (hi - lo) / bins as f64;
        if !(width > 0.0) {
            return Err(Error::InvalidParameter(
                "every vertex lies at the same distance from the centre",
            ));
        }
        let mut members = vec![Vec::new(); bins];
        for (i, &r) in rho.iter().enumerate() {
            members[bin_of(r, lo, width, bins)].push(i as u32);
        }
        Ok(Histogram {
            centre,
            rho,
            rho_min: lo,
            width,
            members,
        })
    }

    fn u(&self, n: usize) -> Vec<f64> {
        let base = self.rho_min + n as f64 * self.width;
        self.members[n]
            .iter()
            .map(|&i| ((self.rho[i as usize] - base) / self.width).clamp(0.0, 1.0))
            .collect()
    }
}

fn bin_of(r: f64, lo: f64, width: f64, bins: usize) -> usize {
    (((r - lo) / width).floor().max(0.0) as usize).min(bins - 1)
}

/// The histogram mapping with exponent k, on u ∈ [0, 1].
#[inline]
fn map(variant: ChoVariant, u: f64, k: f64) -> f64 {
    match variant {
        ChoVariant::Mean => u.powf(k),
        ChoVariant::Var => {
            let h = 2.0 * u - 1.0;
            let m = h.signum() * h.abs().powf(k);
            0.5 * (m + 1.0)
        }
    }
}

/// The statistic of a bin after the mapping with exponent k (k = 1: as it is).
fn statistic(variant: ChoVariant, u: &[f64], k: f64) -> f64 {
    if u.is_empty() {
        return f64::NAN;
    }
    let s: f64 = match variant {
        ChoVariant::Mean => u.iter().map(|&x| x.powf(k)).sum(),
        ChoVariant::Var => u.iter().map(|&x| (2.0 * x - 1.0).abs().powf(2.0 * k)).sum(),
    };
    s / u.len() as f64
}

fn meets(bit: bool, stat: f64, target: f64) -> bool {
    if bit { stat >= target } else { stat <= target }
}

/// Soft value: the statistic over the neutral value (bit = ratio > 1), and its margin.
fn soft(stat: f64, neutral: f64) -> (f64, f64) {
    if !stat.is_finite() || stat <= 0.0 {
        return (if stat.is_finite() { 0.0 } else { 1.0 }, 1.0);
    }
    let r = stat / neutral;
    (r, r.max(1.0 / r))
}

/// Step 5 for one bin: the exponent k that brings the statistic to `aim`. Both statistics
/// decrease as k grows, so bit 1 needs k < 1 and bit 0 needs k > 1; bisection (60 halvings, far
/// below the paper's Δk = 0.001) on the side that meets the aim. Returns (k, halvings).
fn solve_k(variant: ChoVariant, u: &[f64], bit: bool, aim: f64) -> (f64, usize) {
    let (mut good, mut bad) = if bit {
        // Smallest k that can be reached: statistics tend to their maximum as k -> 0.
        let mut lo = 0.5;
        while !meets(bit, statistic(variant, u, lo), aim) && lo > 1e-6 {
            lo *= 0.5;
        }
        (lo, 1.0)
    } else {
        let mut hi = 2.0;
        while !meets(bit, statistic(variant, u, hi), aim) && hi < 1e6 {
            hi *= 2.0;
        }
        (hi, 1.0)
    };
    let mut steps = 0;
    for _ in 0..60 {
        if (good - bad).abs() < 1e-12 {
            break;
        }
        let mid = 0.5 * (good + bad);
        steps += 1;
        if meets(bit, statistic(variant, u, mid), aim) {
            good = mid;
        } else {
            bad = mid;
        }
    }
    (good, steps)
}

fn check_common(mesh: &Mesh, key: &[u8], p: &ChoParams, bits: usize) -> Result<()> {
    p.check(bits)?;
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    if mesh.vertex_count() < p.bins.max(4) {
        return Err(Error::TooFewVertices {
            vertices: mesh.vertex_count(),
            required: p.bins.max(4),
        });
    }
    Ok(())
}

/// Reads the carried (scrambled) bits' statistics from positions, in bit order.
fn read(hist: &Histogram, ck: &ChoKey, p: &ChoParams) -> Vec<f64> {
    ck.carrier
        .iter()
        .map(|&n| statistic(p.variant, &hist.u(n), 1.0))
        .collect()
}

/// Most bits `key` can carry on `hist`: the key orders the bins (`ChoKey::carrier`, the same
/// order for any number of bits) and bit i goes to the i-th, so b bits need the first b bins of
/// that order to hold a vertex. Not the count of non-empty bins: with 48 bits on a mesh with 2
/// empty bins of 64, a key that puts one of them among its first 48 carries fewer than the 62
/// non-empty bins, and the refusal used to say "can carry 62 bits, but 48 were requested"
/// (issue 21). This count is what embedding accepts: exactly it embeds, one more is refused.
fn capacity(hist: &Histogram, key: &[u8], p: &ChoParams) -> usize {
    ChoKey::new(key, p, p.bins)
        .carrier
        .iter()
        .take_while(|&&n| !hist.members[n].is_empty())
        .count()
}

/// Most rounds of the closed loop (re-centre, re-bin, re-map).
const MAX_ROUNDS: usize = 12;

/// Embeds `payload` (one bit per carrier bin) with `key`; connectivity is untouched.
///
/// `report.ratios` are the detector's soft values on the output (statistic / neutral value,
/// bit = ratio > 1), `min_margin` the smallest max(ratio, 1/ratio) (1 + α for ChoMean bits of
/// 1 at the target), `iterations` the rounds of the closed loop and `converged` whether every
/// carrier bin meets its target α on the output.
fn embed(mesh: &Mesh, key: &[u8], payload: &[bool], p: &ChoParams) -> Result<Embedding> {
    let bits = payload.len();
    check_common(mesh, key, p, bits)?;
    let ck = ChoKey::new(key, p, bits);
    let carried = ck.xor(payload);
    let tris = mesh.triangles();
    let mut current = mesh.positions().to_vec();
    let neutral = p.neutral();
    // Aim a hair beyond the target so that the centroid drift of the next round rarely pulls
    // a bin back below it.
    let overshoot = 1e-3 * p.strength * neutral;
    let mut best: Option<(f64, Vec<[f64; 3]>, Vec<f64>, usize, bool)> = None;
    for round in 0..=MAX_ROUNDS {
        let hist = Histogram::new(&Mesh::new(&current, tris)?, p.bins)?;
        // A carrier bin without a vertex cannot carry its bit: refused before anything moves.
        if round == 0 && ck.carrier.iter().any(|&n| hist.members[n].is_empty()) {
            return Err(Error::Capacity {
                requested: bits,
                available: capacity(&hist, key, p),
            });
        }
        let stats = read(&hist, &ck, p);
        let ok: Vec<bool> = stats
            .iter()
            .zip(&carried)
            .map(|(&s, &b)| s.is_finite() && meets(b, s, p.target(b)))
            .collect();
        if round > 0 {
            let correct = stats
                .iter()
                .zip(&carried)
                .all(|(&s, &b)| s.is_finite() && (s > neutral) == b);
            let ratios: Vec<f64> = stats.iter().map(|&s| soft(s, neutral).0).collect();
            let m = if correct {
                stats
                    .iter()
                    .map(|&s| soft(s, neutral).1)
                    .fold(f64::INFINITY, f64::min)
            } else {
                0.0
            };
            let all = ok.iter().all(|&x| x);
            if best.as_ref().is_none_or(|b| (all, m) > (b.4, b.0)) {
                best = Some((m, current.clone(), ratios, round, all));
            }
            if all || round == MAX_ROUNDS {
                let (min_margin, positions, ratios, iterations, converged) =
                    best.expect("set above");
                // As the spectral method: never hand out a mesh whose payload does not read
                // back (min_margin 0 marks a round where some bit did not).
                if min_margin < 1.0 {
                    let hist = Histogram::new(&Mesh::new(&positions, tris)?, p.bins)?;
                    let wrong = read(&hist, &ck, p)
                        .iter()
                        .zip(&carried)
                        .filter(|&(&s, &b)| !(s.is_finite() && (s > neutral) == b))
                        .count();
                    return Err(Error::Unstable {
                        wrong: wrong.max(1),
                        bits,
                    });
                }
                return Ok(Embedding {
                    positions,
                    report: EmbedReport {
                        bits,
                        patches_used: bits,
                        capacity: p.bins,
                        ratios,
                        min_margin,
                        iterations,
                        converged,
                    },
                });
            }
        }
        let mut next = current.clone();
        for (i, (&n, &bit)) in ck.carrier.iter().zip(&carried).enumerate() {
            if ok[i] {
                continue; // already meets its target: left unchanged
            }
            let members = &hist.members[n];
            if members.is_empty() {
                // Emptied by the loop's own moves (the centre drifts): counted as above.
                return Err(Error::Capacity {
                    requested: bits,
                    available: capacity(&hist, key, p),
                });
            }
            let u = hist.u(n);
            let aim = if bit {
                p.target(bit) + overshoot
            } else {
                p.target(bit) - overshoot
            };
            let (k, _) = solve_k(p.variant, &u, bit, aim);
            let base = hist.rho_min + n as f64 * hist.width;
            for (&v, &x) in members.iter().zip(&u) {
                let r = hist.rho[v as usize];
                if r <= 0.0 {
                    continue;
                }
                let r_new = base + map(p.variant, x, k) * hist.width;
                let s = r_new / r;
                let c = hist.centre;
                let old = current[v as usize];
                next[v as usize] = [0, 1, 2].map(|a| c[a] + (old[a] - c[a]) * s);
            }
        }
        current = next;
    }
    unreachable!("the loop returns at round MAX_ROUNDS")
}

/// Blind detection: reads `bits` bits with `key`, without the original; judged by the caller.
///
/// `ratios` are statistic / neutral value per bit (bit = ratio > 1; 0.5 and 1/3 are the
/// neutral values of ChoMean and ChoVar), `min_margin` the smallest max(ratio, 1/ratio).
/// An empty bin reads as ratio 1 (bit 0 before unscrambling).
fn detect(mesh: &Mesh, key: &[u8], bits: usize, p: &ChoParams) -> Result<Detection> {
    check_common(mesh, key, p, bits)?;
    let ck = ChoKey::new(key, p, bits);
    let hist = Histogram::new(mesh, p.bins)?;
    let stats = read(&hist, &ck, p);
    let neutral = p.neutral();
    let soft: Vec<(f64, f64)> = stats.iter().map(|&s| soft(s, neutral)).collect();
    let raw: Vec<bool> = soft.iter().map(|&(r, _)| r > 1.0).collect();
    Ok(Detection::read(
        ck.xor(&raw),
        soft.iter().map(|s| s.0).collect(),
        1.0,
        soft.iter().map(|s| s.1).fold(f64::INFINITY, f64::min),
        p.bins,
    ))
}

impl WatermarkMethod for ChoParams {
    fn validate(&self, common: &Common) -> Result<()> {
        self.check(common.bits)
    }

    fn embed(
        &self,
        _common: &Common,
        mesh: &Mesh,
        key: &[u8],
        bits: &[bool],
        _ctl: &Control,
    ) -> Result<Embedding> {
        embed(mesh, key, bits, self)
    }

    fn detect(&self, common: &Common, mesh: &Mesh, key: &[u8], ctl: &Control) -> Result<Detection> {
        ctl.check()?;
        let d = detect(mesh, key, common.bits, self)?;
        // The bins and so the score do not depend on the key, and the score has no
        // calibrated model: only the check value answers (`verdict::judge`).
        let score = Score::of(&d.ratios, |r| self.embedded_like(r), Model::None);
        Ok(d.judged(&score, common.check_bits))
    }

    /// The statistic at least α/2 from neutral, on either side.
    fn embedded_like(&self, ratio: f64) -> Option<bool> {
        let clear = ratio.max(1.0 / ratio) >= 1.0 + self.strength / 2.0;
        clear.then_some(ratio > 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_uniform_bin() {
        let u: Vec<f64> = (0..10001).map(|i| i as f64 / 10000.0).collect();
        assert!((statistic(ChoVariant::Mean, &u, 1.0) - 0.5).abs() < 1e-6);
        assert!((statistic(ChoVariant::Var, &u, 1.0) - 1.0 / 3.0).abs() < 1e-4);
        for v in [ChoVariant::Mean, ChoVariant::Var] {
            for bit in [false, true] {
                let p = ChoParams {
                    variant: v,
                    ..ChoParams::default()
                };
                let (k, _) = solve_k(v, &u, bit, p.target(bit));
                let s = statistic(v, &u, k);
                assert!(meets(bit, s, p.target(bit)));
                assert!((s - p.target(bit)).abs() < 1e-9, "{v:?} {bit} {s}");
                assert_eq!(k < 1.0, bit);
                // The mapping moves the statistic exactly as `statistic` predicts.
                let mapped: Vec<f64> = u.iter().map(|&x| map(v, x, k)).collect();
                assert!((statistic(v, &mapped, 1.0) - s).abs() < 1e-9);
            }
        }
    }
}

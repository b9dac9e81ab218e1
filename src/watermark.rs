//! Section 5: one bit per patch in the shape of its cloud of high-frequency coefficients.
//!
//! Embedding and detection share `analyse` and `measure`, so they cannot disagree about the
//! frame, the patches or the bases. The cloud is summarised by its second moment about the
//! origin, C_h^T C_h = V^T P_h V, instead of the mean-centred covariance of eq. 15: Laplacian
//! eigenvectors have arbitrary signs, and the mean over coefficients changes with them, while
//! V^T P_h V depends on the spectral subspace alone.

use crate::align::{self, Frame};
use crate::decoupled::{self, DirichletBand};
use crate::error::{Error, Result};
use crate::key::KeySchedule;
use crate::mesh::Mesh;
use crate::params::{Method, Params};
use crate::progress::{Control, Stage};
use crate::segment::{self, SegmentParams, Segmentation};
use crate::spectral::{self, Band};
use crate::verdict::{self, Verdict};
use faer::Mat;
use nalgebra::{Matrix3, SymmetricEigen};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;

/// The shared analysis of a mesh: alignment, segmentation and the patches that carry bits.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub frame: Frame,
    pub segmentation: Segmentation,
    /// Index (into `segmentation.patches`) of the patch carrying bit i, for i < M.
    pub carriers: Vec<usize>,
    /// Usable patches: the capacity in bits.
    pub capacity: usize,
}

/// What embedding did.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbedReport {
    pub bits: usize,
    /// Patches modified (one per bit).
    pub patches_used: usize,
    /// Usable patches found: the capacity.
    pub capacity: usize,
    /// Blind detection on the output, as `detect` will see it: λ1/λ3 per bit.
    pub ratios: Vec<f64>,
    /// Smallest margin left: over bit-1 patches min ratio/T, over bit-0 patches min T/ratio.
    /// Above 1 every bit reads back correctly.
    pub min_margin: f64,
    /// Embed-analyse rounds of the closed loop.
    pub iterations: usize,
    /// True when the last round left every carrier patch unchanged (an exact fixed point).
    pub converged: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Embedding {
    /// Watermarked positions, same order as the input; connectivity is untouched.
    pub positions: Vec<[f64; 3]>,
    pub report: EmbedReport,
}

/// What blind detection read, and whether it is this key's watermark (`verdict`).
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The M carried bits, unscrambled: the payload, then the check value if any.
    pub bits: Vec<bool>,
    /// λ1/λ3 of each bit's patch (eq. 21), or the geometric mean over its patches when
    /// `repeats` > 1: the soft value; bit = ratio > `threshold`.
    pub ratios: Vec<f64>,
    /// The threshold the bits were read with: T (eq. 21), or with `repeats` > 1 and at least
    /// [`SPLIT_MIN_BITS`] bits the mesh's own split of the two clusters of ratios
    /// (`bit_threshold`). Cho: 1.
    pub threshold: f64,
    /// Smallest distance of a ratio from `threshold`, as max(ratio/t, t/ratio) >= 1.
    pub min_margin: f64,
    pub capacity: usize,
    /// Found only when the score is significant and the check value (if any) matches.
    pub verdict: Verdict,
    /// Fraction of the carrier patches whose ratio sits where embedding puts it.
    pub score: f64,
    /// Modelled probability that an unmarked mesh scores at least `score`; with `repeats` > 1
    /// the agreement test's instead (`verdict::judge`).
    pub p_score: f64,
    /// Whether the check value matches; `None` in raw mode (`Params::check_bits` = 0).
    pub check: Option<bool>,
    /// Probability that a mesh without this key's watermark is reported found (see
    /// `verdict::judge`); 1 when not found.
    pub p_false: f64,
    /// Length of the payload at the front of `bits`.
    pub payload_bits: usize,
}

impl Detection {
    /// The payload: `bits` without the check value.
    pub fn payload(&self) -> &[bool] {
        &self.bits[..self.payload_bits.min(self.bits.len())]
    }

    /// Fills the verdict fields from `ratios` and `bits` (method and check bits of `params`).
    pub(crate) fn judge(mut self, params: &Params, p_agree: Option<f64>) -> Detection {
        let j = verdict::judge(&self.ratios, &self.bits, params, p_agree);
        self.verdict = j.verdict;
        self.score = j.score;
        self.p_score = j.p_score;
        self.check = j.check;
        self.p_false = j.p_false;
        self.payload_bits = params.payload_bits();
        self
    }
}

/// The PCA of one patch's high-band cloud (eqs. 15-16 with the second moment about 0).
struct PatchMeasure {
    /// The vertices that move, in the row order of `high`: the whole patch for the paper's
    /// method, the interior for the decoupled one.
    rows: Vec<u32>,
    /// P_h V, n × 3 (P_h R for the decoupled method).
    high: Mat<f64>,
    /// λ1 >= λ2 >= λ3.
    lambda: [f64; 3],
    /// Columns: the principal axes, in the order of `lambda`.
    axes: Matrix3<f64>,
    /// The soft value of the bit: λ1/λ3 (eq. 21), or ρ of `decoupled::soft_ratio`.
    ratio: f64,
}

impl PatchMeasure {
    fn ratio(&self) -> f64 {
        self.ratio
    }
}

fn check_common(mesh: &Mesh, key: &[u8], params: &Params) -> Result<()> {
    params.validate()?;
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    let per_bit = if params.method == Method::Surface {
        1
    } else {
        params.repeats
    };
    let required = (params.bits * per_bit * params.min_patch_vertices).max(4);
    if mesh.vertex_count() < required {
        return Err(Error::TooFewVertices {
            vertices: mesh.vertex_count(),
            required,
        });
    }
    Ok(())
}

/// `check_common` for the surface method (no patches: one region per bit whatever
/// `repeats`) and the memory of its O(n) analysis.
fn check_surface(mesh: &Mesh, key: &[u8], params: &Params) -> Result<()> {
    check_common(mesh, key, params)?;
    params.check_surface_budget(mesh.vertex_count(), mesh.triangle_count())
}

/// Sections 2-3 on the given positions, and the keyed choice of carrier patches.
pub fn analyse(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    key: &[u8],
    params: &Params,
) -> Result<Analysis> {
    params.validate()?;
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    analyse_with(
        mesh,
        positions,
        &KeySchedule::new(key),
        params,
        &Control::default(),
        0,
    )
}

fn analyse_with(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    ks: &KeySchedule,
    params: &Params,
    ctl: &Control,
    round: usize,
) -> Result<Analysis> {
    ctl.begin(Stage::Segment, round, 1)?;
    let (frame, segmentation) =
        segment_at(mesh, positions, params.alpha.unwrap_or(ks.alpha), params)?;
    ctl.step()?;
    let (carriers, capacity) = carriers_of(&segmentation, ks, params)?;
    Ok(Analysis {
        frame,
        segmentation,
        carriers,
        capacity,
    })
}

/// Sections 2-3 for one α: everything of the analysis the key decides through α alone.
fn segment_at(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    alpha: f64,
    params: &Params,
) -> Result<(Frame, Segmentation)> {
    let frame = align::frame_of(mesh, positions)?;
    let sp = SegmentParams {
        alpha,
        layers: params.layers,
        patches: params.patches,
        min_patch_vertices: params.min_patch_vertices,
        min_piece_fraction: params.min_piece_fraction,
        smoothing: params.segment_smoothing,
    };
    let segmentation = segment::segment(mesh, positions, &frame, &sp);
    Ok((frame, segmentation))
}

/// The keyed choice of carriers among the usable patches, and the capacity.
fn carriers_of(
    segmentation: &Segmentation,
    ks: &KeySchedule,
    params: &Params,
) -> Result<(Vec<usize>, usize)> {
    let mut usable: Vec<(u64, usize)> = segmentation
        .patches
        .iter()
        .enumerate()
        .filter(|(_, p)| p.usable)
        .map(|(i, p)| (ks.patch_rank(p.layer, p.index_in_layer), i))
        .collect();
    usable.sort_unstable();
    let capacity = usable.len();
    let needed = params.bits * params.repeats;
    if capacity < needed {
        return Err(Error::Capacity {
            requested: needed,
            available: capacity,
        });
    }
    // Carrier j holds bit j / repeats: consecutive keyed ranks, so spatially random.
    let carriers = usable[..needed].iter().map(|&(_, i)| i).collect();
    Ok((carriers, capacity))
}

/// What a patch's analysis keeps between rounds: it depends on connectivity only.
enum PatchBand {
    Paper(Band),
    Decoupled(DirichletBand),
}

/// The bands of the patches seen so far, by vertex set, with the last projection of each:
/// between two rounds of the embedding loop a carrier's vertices move only by its own
/// high-band change P_h V (M - I), and P_h is a projector, so P_h V' = P_h V + (V' - V)
/// without another solve (the rational path would otherwise refactorise every round).
#[derive(Default)]
struct BandCache {
    bands: HashMap<Vec<u32>, Arc<PatchBand>>,
    /// vertex set -> (round, centred V, P_h V) of the last measurement (paper bands).
    last: HashMap<Vec<u32>, (usize, Mat<f64>, Mat<f64>)>,
}

/// Section 4 and the PCA of section 5 for every carrier, in parallel; results in bit order.
/// `round` is the embedding round (None for a one-off measurement such as detection).
fn measure(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    an: &Analysis,
    params: &Params,
    cache: &mut BandCache,
    round: Option<usize>,
    ctl: &Control,
) -> Result<Vec<PatchMeasure>> {
    let patches = &an.segmentation.patches;
    // Keep only the bands of this round's carriers: memory stays the mesh's plus the
    // carriers' bands, however many rounds the embedding loop takes.
    {
        let current: std::collections::HashSet<&Vec<u32>> =
            an.carriers.iter().map(|&c| &patches[c].vertices).collect();
        cache.bands.retain(|k, _| current.contains(k));
        cache.last.retain(|k, _| current.contains(k));
    }
    let mut missing: Vec<&Vec<u32>> = an
        .carriers
        .iter()
        .map(|&c| &patches[c].vertices)
        .filter(|v| !cache.bands.contains_key(*v))
        .collect();
    missing.sort_unstable();
    missing.dedup();
    let (_, _, high_band) = params.bit_rule();
    params.check_spectral_budget(
        mesh.vertex_count(),
        mesh.triangle_count(),
        an.carriers.iter().map(|&c| patches[c].vertices.len()),
        high_band,
    )?;
    ctl.begin(
        Stage::Patches,
        round.unwrap_or(0),
        missing.len() + an.carriers.len(),
    )?;
    let fresh: Vec<Result<PatchBand>> = missing
        .par_iter()
        .map(|v| {
            ctl.check()?;
            let band = match params.method {
                // A patch too thin to have an interior cloud of full rank is read whole, as
                // the paper does, with the decoupled bit rule. Deciding per patch (by
                // connectivity) keeps the carriers and their order the paper's: an attack
                // that thins a patch changes how that one bit is read, never which patch
                // carries the others.
                Method::Decoupled
                    if decoupled::interior_count(mesh, v) >= decoupled::MIN_INTERIOR =>
                {
                    decoupled::band(mesh, v, high_band).map(PatchBand::Decoupled)
                }
                _ => spectral::band(mesh, v, high_band).map(PatchBand::Paper),
            }?;
            ctl.step()?;
            Ok(band)
        })
        .collect();
    for (v, band) in missing.into_iter().zip(fresh) {
        cache.bands.insert(v.clone(), Arc::new(band?));
    }
    let shared = &*cache;
    let out: Vec<Result<(PatchMeasure, Option<Mat<f64>>)>> = an
        .carriers
        .par_iter()
        .map(|&c| {
            ctl.check()?;
            let verts = &patches[c].vertices;
            let (rows, high, v) = match &*shared.bands[verts] {
                PatchBand::Paper(band) => {
                    let n = verts.len();
                    // Centre first: P_h removes constants anyway, but small numbers keep
                    // precision.
                    let mut mean = [0.0; 3];
                    for &v in verts {
                        for k in 0..3 {
                            mean[k] += positions[v as usize][k];
                        }
                    }
                    let mean = mean.map(|m| m / n as f64);
                    let v =
                        Mat::<f64>::from_fn(n, 3, |i, k| positions[verts[i] as usize][k] - mean[k]);
                    let high = match (round, shared.last.get(verts)) {
                        (Some(r), Some((lr, lv, lh))) if lr + 1 == r => lh + (&v - lv),
                        _ => spectral::high_part(band, &v)?,
                    };
                    (verts.clone(), high, Some(v))
                }
                PatchBand::Decoupled(band) => {
                    let r = decoupled::residual(band, positions);
                    (band.interior.clone(), decoupled::high_part(band, &r), None)
                }
            };
            let n = rows.len();
            let s =
                Matrix3::from_fn(|a, b| (0..n).map(|i| high[(i, a)] * high[(i, b)]).sum::<f64>());
            let eig = SymmetricEigen::new(s);
            let mut order = [0usize, 1, 2];
            order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
            let lambda = order.map(|k| eig.eigenvalues[k].max(0.0));
            let axes =
                Matrix3::from_columns(&order.map(|k| eig.eigenvectors.column(k).into_owned()));
            let ratio = match params.method {
                Method::Decoupled => decoupled::soft_ratio(lambda),
                _ => lambda[0] / lambda[2],
            };
            ctl.step()?;
            Ok((
                PatchMeasure {
                    rows,
                    high,
                    lambda,
                    axes,
                    ratio,
                },
                v,
            ))
        })
        .collect();
    let mut measures = Vec::with_capacity(out.len());
    for (&c, m) in an.carriers.iter().zip(out) {
        let (m, v) = m?;
        if let (Some(r), Some(v)) = (round, v) {
            let verts = &patches[c].vertices;
            cache.last.insert(verts.clone(), (r, v, m.high.clone()));
        }
        measures.push(m);
    }
    Ok(measures)
}

/// The soft value of each bit from the ratios of its `repeats` patches: their geometric mean,
/// so that the bit is 1 when Σ ln(ratio / T) > 0 (each patch a vote weighted by how far it
/// is from the threshold). With one patch per bit it is that patch's ratio (the paper).
fn combine(patch_ratios: &[f64], params: &Params) -> Vec<f64> {
    if params.repeats == 1 {
        return patch_ratios.to_vec();
    }
    let cap = vote_cap(params);
    patch_ratios
        .chunks(params.repeats)
        .map(|c| (c.iter().map(|&r| vote(r, cap)).sum::<f64>() / c.len() as f64).exp())
        .collect()
}

/// Largest ln ratio one patch votes with: 2 ln K, twice an embedded 1. A patch the attack
/// flattened (λ3 = 0 after quantisation: ratio +inf) would otherwise outvote every other
/// patch of its bit, and poison the statistics of `level_z` and `bit_threshold`.
fn vote_cap(params: &Params) -> f64 {
    2.0 * params.bit_rule().0.ln()
}

fn vote(ratio: f64, cap: f64) -> f64 {
    // NaN (never produced by `measure`, but cheap to rule out) votes like a sphere.
    if ratio.is_nan() {
        0.0
    } else {
        ratio.max(1e-300).ln().min(cap)
    }
}

/// Fewest bits for which [`bit_threshold`] reads a mesh's own threshold: the key scrambles
/// the carried bits, so both values are present with probability 1 - 2^(1-M), and each
/// cluster holds at least M/8 of them except with probability below 3e-6 at M = 32.
pub const SPLIT_MIN_BITS: usize = 32;
/// Smallest difference of the two clusters' mean ln ratio for a split to be believed:
/// exactly embedded bits of one value are equal to rounding and must not be cut apart.
const SPLIT_MIN_LOG_GAP: f64 = 0.05;

/// The threshold the carried bits are read with (embedding checks its output with the same
/// rule). The paper's fixed T for one patch per bit. Beyond the paper, with `repeats` > 1
/// each bit's ratio is a mean over many patches, so the bits form two tight clusters, and an
/// attack moves a cluster as a whole: smoothing and quantisation lengthen every bit-0 cloud
/// alike (2.2M vertices, 10 iterations of smoothing: bit-0 ratios 3.7-4.3, past T), noise
/// rounds every bit-1 cloud (0.1 % noise: bit-1 ratios 1.4-1.6, under T), and a fixed T then
/// misreads whole clusters although they stay apart. The mesh's own threshold is the best
/// two-cluster split of the ln ratios (Otsu's: largest between-cluster variance, each
/// cluster at least M/8 bits), halfway between the clusters' facing members; T when the
/// clusters are not apart (`SPLIT_MIN_LOG_GAP`) or M < [`SPLIT_MIN_BITS`].
pub fn bit_threshold(ratios: &[f64], params: &Params) -> f64 {
    let (_, t, _) = params.bit_rule();
    if params.repeats < 2 || ratios.len() < SPLIT_MIN_BITS {
        return t;
    }
    let cap = vote_cap(params);
    let mut logs: Vec<f64> = ratios.iter().map(|&r| vote(r, cap)).collect();
    logs.sort_by(f64::total_cmp);
    let n = logs.len();
    let least = n.div_ceil(8);
    let total: f64 = logs.iter().sum();
    let mut below = 0.0;
    let mut best: Option<(f64, usize, f64)> = None;
    for i in 1..n {
        below += logs[i - 1];
        if i < least || n - i < least {
            continue;
        }
        let (a, b) = (i as f64, (n - i) as f64);
        let d = (total - below) / b - below / a;
        let between = a * b * d * d;
        if best.is_none_or(|(v, _, _)| between > v) {
            best = Some((between, i, d));
        }
    }
    match best {
        Some((_, i, d)) if d >= SPLIT_MIN_LOG_GAP => ((logs[i - 1] + logs[i]) / 2.0).exp(),
        _ => t,
    }
}

fn margin(bit: bool, ratio: f64, t: f64) -> f64 {
    if bit { ratio / t } else { t / ratio }
}

fn carried_bits(ks: &KeySchedule, payload: &[bool]) -> Vec<bool> {
    ks.scramble(payload.len())
        .iter()
        .zip(payload)
        .map(|(s, b)| s ^ b)
        .collect()
}

/// Eq. 19: s_k = sqrt(λ1 / (K λk)), s_1 = 1 (K = 1 for a bit of 0).
fn paper_scales(m: &PatchMeasure, k: f64) -> [f64; 3] {
    let l1 = m.lambda[0];
    let floor = l1 * 1e-12; // a flat high band cannot be inflated without bound
    [
        1.0,
        (l1 / (k * m.lambda[1].max(floor))).sqrt(),
        (l1 / (k * m.lambda[2].max(floor))).sqrt(),
    ]
}

/// Eqs. 17-20 in closed form: V' = V + P_h V (M - I), M = U diag(s1, s2, s3) U^T.
fn apply(positions: &mut [[f64; 3]], m: &PatchMeasure, s: [f64; 3]) {
    let u = &m.axes;
    let mut dm = Matrix3::<f64>::zeros();
    for a in 0..3 {
        for b in 0..3 {
            dm[(a, b)] = (0..3).map(|j| u[(a, j)] * (s[j] - 1.0) * u[(b, j)]).sum();
        }
    }
    for (i, &v) in m.rows.iter().enumerate() {
        let p = &mut positions[v as usize];
        for b in 0..3 {
            p[b] += (0..3).map(|a| m.high[(i, a)] * dm[(a, b)]).sum::<f64>();
        }
    }
}

/// Embeds `payload` (length M = `params.bits`) with `key`, by `params.method`.
///
/// A straight implementation does not read its own output back: moving the vertices changes
/// the areas the segmentation sweeps, so the re-segmented watermarked mesh has other patches.
/// The embedding is therefore a closed loop on the output: analyse the current positions,
/// embed into the patches found, and repeat until a round finds the same carrier patches as
/// the previous one (a fixed point: detection then sees exactly the enforced ratios). The
/// Laplacian bases depend on connectivity only, so a patch that keeps its vertices reuses its
/// decomposition. The report comes from the same analysis `detect` runs.
///
/// With `params.check_bits` = c > 0 the payload has M - c bits and the check value of
/// `verdict::check_value` fills the last c carriers.
pub fn embed(mesh: &Mesh, key: &[u8], payload: &[bool], params: &Params) -> Result<Embedding> {
    embed_with(mesh, key, payload, params, &Control::default())
}

/// [`embed`] with progress reports and cancellation through `ctl` (the output does not
/// depend on it).
pub fn embed_with(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    params: &Params,
    ctl: &Control,
) -> Result<Embedding> {
    params.validate()?;
    if payload.len() != params.payload_bits() {
        return Err(Error::PayloadLength {
            expected: params.payload_bits(),
            got: payload.len(),
        });
    }
    let mut full = payload.to_vec();
    full.extend(verdict::check_value(payload, params.check_bits));
    let payload = &full[..];
    params.check_mesh_budget(mesh.vertex_count(), mesh.triangle_count())?;
    if let Some(cho) = params.cho() {
        return crate::cho::embed(mesh, key, payload, &cho);
    }
    if let Some(sp) = params.surface() {
        check_surface(mesh, key, params)?;
        let ks = KeySchedule::new(key);
        return crate::surface::embed(mesh, &ks, &carried_bits(&ks, payload), &sp, ctl);
    }
    check_common(mesh, key, params)?;
    let ks = KeySchedule::new(key);
    let (strength, _, _) = params.bit_rule();
    let carried = carried_bits(&ks, payload);
    let mut cache = BandCache::default();
    let mut current = mesh.positions().to_vec();
    let mut previous: Option<Vec<Vec<u32>>> = None;
    let mut best: Option<(f64, Vec<[f64; 3]>, Vec<f64>, f64, usize)> = None;
    let mut capacity = 0;
    for round in 0..=params.max_iterations {
        let an = analyse_with(mesh, &current, &ks, params, ctl, round)?;
        capacity = an.capacity;
        let measures = measure(mesh, &current, &an, params, &mut cache, Some(round), ctl)?;
        let sets: Vec<Vec<u32>> = an
            .carriers
            .iter()
            .map(|&c| an.segmentation.patches[c].vertices.clone())
            .collect();
        if round > 0 {
            let patch_ratios: Vec<f64> = measures.iter().map(PatchMeasure::ratio).collect();
            let ratios = combine(&patch_ratios, params);
            let threshold = bit_threshold(&ratios, params);
            let m = carried
                .iter()
                .zip(&ratios)
                .map(|(&b, &r)| margin(b, r, threshold))
                .fold(f64::INFINITY, f64::min);
            let fixed = previous.as_ref() == Some(&sets);
            if best.as_ref().is_none_or(|b| m > b.0) {
                best = Some((m, current.clone(), ratios, threshold, round));
            }
            if fixed || round == params.max_iterations {
                let (min_margin, positions, ratios, threshold, iterations) =
                    best.expect("set above");
                // Never a silent wrong answer: if even the best round does not read back,
                // refuse rather than hand out a mesh whose payload is lost.
                let wrong = carried
                    .iter()
                    .zip(&ratios)
                    .filter(|&(&b, &r)| b != (r > threshold))
                    .count();
                if wrong > 0 {
                    return Err(Error::Unstable {
                        wrong,
                        bits: params.bits,
                    });
                }
                return Ok(Embedding {
                    positions,
                    report: EmbedReport {
                        bits: params.bits,
                        patches_used: params.bits * params.repeats,
                        capacity,
                        ratios,
                        min_margin,
                        iterations,
                        converged: fixed && iterations == round,
                    },
                });
            }
        }
        for (j, m) in measures.iter().enumerate() {
            let bit = carried[j / params.repeats];
            let s = match params.method {
                Method::Decoupled => {
                    decoupled::scales(m.lambda, bit, strength, params.decoupled_gain)
                }
                _ => paper_scales(m, if bit { strength } else { 1.0 }),
            };
            apply(&mut current, m, s);
        }
        mesh.sync_welded(&mut current);
        previous = Some(sets);
    }
    unreachable!("the loop returns at round max_iterations (capacity {capacity})")
}

/// Blind detection (section 5.2): reads `params.bits` bits with `key`, without the original,
/// by `params.method`, and judges whether they are this key's watermark (`verdict::judge`).
pub fn detect(mesh: &Mesh, key: &[u8], params: &Params) -> Result<Detection> {
    detect_with(mesh, key, params, &Control::default())
}

/// [`detect`] with progress reports and cancellation through `ctl`.
pub fn detect_with(mesh: &Mesh, key: &[u8], params: &Params, ctl: &Control) -> Result<Detection> {
    params.check_mesh_budget(mesh.vertex_count(), mesh.triangle_count())?;
    if let Some(cho) = params.cho() {
        params.validate()?;
        ctl.check()?;
        return Ok(crate::cho::detect(mesh, key, &cho)?.judge(params, None));
    }
    if let Some(sp) = params.surface() {
        check_surface(mesh, key, params)?;
        let ks = KeySchedule::new(key);
        let mut d = crate::surface::detect(mesh, &ks, &sp, ctl)?;
        d.bits = carried_bits(&ks, &d.bits);
        return Ok(d.judge(params, None));
    }
    detect_patches(mesh, key, params, ctl).map(|(d, _)| d)
}

/// [`detect`] for the spectral method, with the ratio of every carrier patch.
fn detect_patches(
    mesh: &Mesh,
    key: &[u8],
    params: &Params,
    ctl: &Control,
) -> Result<(Detection, Vec<f64>)> {
    check_common(mesh, key, params)?;
    let ks = KeySchedule::new(key);
    let an = analyse_with(mesh, mesh.positions(), &ks, params, ctl, 0)?;
    let measures = measure(
        mesh,
        mesh.positions(),
        &an,
        params,
        &mut BandCache::default(),
        None,
        ctl,
    )?;
    let patch_ratios: Vec<f64> = measures.iter().map(PatchMeasure::ratio).collect();
    Ok((read(&ks, &patch_ratios, an.capacity, params), patch_ratios))
}

/// The bits, margin and verdict from the carriers' patch ratios, in carrier order (with
/// `repeats` > 1 each bit's patches combined first).
fn read(ks: &KeySchedule, patch_ratios: &[f64], capacity: usize, params: &Params) -> Detection {
    let ratios = combine(patch_ratios, params);
    let threshold = bit_threshold(&ratios, params);
    let raw: Vec<bool> = ratios.iter().map(|&r| r > threshold).collect();
    let bits = carried_bits(ks, &raw);
    let min_margin = ratios
        .iter()
        .map(|&r| margin(r > threshold, r, threshold))
        .fold(f64::INFINITY, f64::min);
    Detection {
        bits,
        ratios,
        threshold,
        min_margin,
        capacity,
        verdict: Verdict::NotFound,
        score: 0.0,
        p_score: 1.0,
        check: None,
        p_false: 1.0,
        payload_bits: 0,
    }
    .judge(params, agreement(patch_ratios, params))
}

/// How many standard deviations above its null mean the F statistic of a ladder level must
/// be for [`detect_auto`] to take it, and to stop trying other levels.
const ACCEPT_LEVEL_Z: f64 = 5.0;
const CERTAIN_LEVEL_Z: f64 = 20.0;
/// A level without that structure is taken when its score's p-value (`verdict`) is at most
/// this and the smallest of the levels tried. It only picks which bits are read: the verdict
/// keeps its own gate, so trying 4 levels at most quadruples its false-alarm probability.
const LEVEL_P_SCORE: f64 = 1e-2;

/// One-way analysis of variance of the patches' ln ratios (votes) grouped by bit: the F
/// statistic, between-bit over within-bit mean squares, with its d1 = bits - 1 and
/// d2 = patches - bits degrees of freedom. At the embedding's level with its key the patches
/// of a bit agree (all near K or all near 1) and F is large; with another grouping (another
/// level, another key, an unmarked mesh) the groups are arbitrary patches and F is about 1,
/// whatever the mesh's own elongation (an unmarked mesh can have most ratios near K). The
/// carriers are keyed ranks, so under a grouping that is not this key's the groups are a
/// random partition of the patches: F then follows Fisher's F(d1, d2) closely (the
/// permutation null of a balanced one-way design), however the patches depend on each other.
fn anova(patch_ratios: &[f64], params: &Params) -> Option<(f64, f64, f64)> {
    let repeats = params.repeats;
    if repeats < 2 || patch_ratios.len() < 2 * repeats {
        return None;
    }
    let cap = vote_cap(params);
    let logs: Vec<f64> = patch_ratios.iter().map(|&r| vote(r, cap)).collect();
    let groups = logs.len() / repeats;
    let mean = logs.iter().sum::<f64>() / logs.len() as f64;
    let (mut between, mut within) = (0.0, 0.0);
    for g in logs.chunks(repeats) {
        let m = g.iter().sum::<f64>() / g.len() as f64;
        between += g.len() as f64 * (m - mean).powi(2);
        within += g.iter().map(|x| (x - m).powi(2)).sum::<f64>();
    }
    let (d1, d2) = ((groups - 1) as f64, (logs.len() - groups) as f64);
    Some(((between / d1) / (within / d2).max(1e-300), d1, d2))
}

/// `anova`'s F as a z-score against its null (mean about 1, variance about 2/d1 + 2/d2):
/// how [`detect_auto`] tells the embedding's ladder level.
fn level_z(patch_ratios: &[f64], params: &Params) -> f64 {
    anova(patch_ratios, params).map_or(f64::NEG_INFINITY, |(f, d1, d2)| {
        (f - 1.0) / (2.0 / d1 + 2.0 / d2).sqrt()
    })
}

/// P(F(d1, d2) >= F) for `anova`'s F: the probability that a grouping which is not this
/// key's makes the bits' patches agree as much; None with one patch per bit.
fn agreement(patch_ratios: &[f64], params: &Params) -> Option<f64> {
    anova(patch_ratios, params).map(|(f, d1, d2)| verdict::f_tail(f, d1, d2))
}

/// Blind detection with the automatic preset ([`Params::auto`]) for `bits` payload bits. The
/// ladder level follows the vertex count, which simplification or subdivision of the suspect
/// changes, so the levels next to the suspect's own are tried as well: the level whose
/// patches agree within each bit (largest F statistic of ln ratio by bit, at least 5
/// standard deviations above its null mean) wins; else the level whose score is least likely
/// on an unmarked mesh, if p_score <= 0.01 (that is how level 0, one patch per bit, is
/// recognised: its false alarms then at most quadruple, one chance per level tried);
/// else the suspect's own level is read. The levels tried are the suspect's own k, k + 1,
/// k - 1 and k - 2 (subdivision quadruples the vertex count). Returns the detection and the
/// parameters it used.
pub fn detect_auto(mesh: &Mesh, key: &[u8], bits: usize) -> Result<(Detection, Params)> {
    let base = Params {
        bits,
        ..Params::default()
    };
    detect_auto_with(mesh, key, &base, &Control::default())
}

/// [`detect_auto`] with the caller's parameters (`bits`, `check_bits`, `memory_budget`, the
/// bit rule; the ladder sets `patches`, `layers` and `repeats`: [`Params::at_auto_level`]) and
/// progress reports (each names the ladder level it reads) and cancellation through `ctl`.
pub fn detect_auto_with(
    mesh: &Mesh,
    key: &[u8],
    base: &Params,
    ctl: &Control,
) -> Result<(Detection, Params)> {
    if base.method == Method::Surface {
        // No patches, so no ladder: the surface method reads the same at any vertex count.
        return detect_with(mesh, key, base, ctl).map(|d| (d, *base));
    }
    let k = Params::auto_level_for(mesh.vertex_count());
    // Simplification lowers the suspect's level by about one, subdivision (4x the vertices)
    // raises it by two.
    let mut levels = vec![k, k + 1];
    levels.extend(k.checked_sub(1));
    levels.extend(k.checked_sub(2));
    let mut own: Option<Result<(Detection, Params)>> = None;
    let mut best: Option<(f64, Detection, Params)> = None;
    let mut found: Option<(Detection, Params)> = None;
    for level in levels {
        let params = base.at_auto_level(level);
        ctl.set_level(level);
        let res = detect_patches(mesh, key, &params, ctl);
        if matches!(res, Err(Error::Cancelled)) {
            return Err(Error::Cancelled);
        }
        if let Ok((d, patch_ratios)) = &res {
            let z = level_z(patch_ratios, &params);
            if z >= ACCEPT_LEVEL_Z && best.as_ref().is_none_or(|b| z > b.0) {
                best = Some((z, d.clone(), params));
            }
            // With one patch per bit (level 0, the paper's preset) there is nothing to group:
            // the level is recognised by its score instead, the one least likely unmarked.
            if d.p_score <= LEVEL_P_SCORE && found.as_ref().is_none_or(|f| d.p_score < f.0.p_score)
            {
                found = Some((d.clone(), params));
            }
        }
        if level == k {
            own = Some(res.map(|(d, _)| (d, params)));
        }
        if best.as_ref().is_some_and(|b| b.0 >= CERTAIN_LEVEL_Z) {
            break;
        }
    }
    match (best, found) {
        (Some((_, d, p)), _) => Ok((d, p)),
        (None, Some((d, p))) => Ok((d, p)),
        (None, None) => own.expect("the own level ran first"),
    }
}

/// `detect` for many keys against one mesh, sharing the analyses: the key reaches the
/// segmentation through α alone (one of `key::ALPHA_LEVELS` values), so the mesh is
/// segmented and every usable patch measured once per distinct α, and each key then only
/// chooses, orders and unscrambles its carriers. Result i is exactly `detect(mesh, keys[i],
/// params)`. For calibration (many wrong keys) and for users holding several keys.
pub fn detect_many(mesh: &Mesh, keys: &[&[u8]], params: &Params) -> Result<Vec<Detection>> {
    params.validate()?;
    if keys.iter().any(|k| k.is_empty()) {
        return Err(Error::EmptyKey);
    }
    if params.cho().is_some() || params.method == Method::Surface {
        // Cho's histogram and the surface method's measure do not depend on α: nothing to
        // share. Cho's histogram is cheap next to a spectral analysis and key-independent anyway.
        return keys.iter().map(|k| detect(mesh, k, params)).collect();
    }
    if keys.is_empty() {
        return Ok(Vec::new());
    }
    check_common(mesh, keys[0], params)?;
    let schedules: Vec<KeySchedule> = keys.iter().map(|k| KeySchedule::new(k)).collect();
    let alpha_of = |ks: &KeySchedule| params.alpha.unwrap_or(ks.alpha);
    let mut alphas: Vec<f64> = schedules.iter().map(alpha_of).collect();
    alphas.sort_by(f64::total_cmp);
    alphas.dedup();
    let mut cache = BandCache::default();
    // Per α: the segmentation, its capacity and the ratio of every usable patch.
    let mut shared: Vec<(f64, Segmentation, Vec<Option<f64>>)> = Vec::new();
    for &alpha in &alphas {
        let (frame, segmentation) = segment_at(mesh, mesh.positions(), alpha, params)?;
        let usable: Vec<usize> = (0..segmentation.patches.len())
            .filter(|&i| segmentation.patches[i].usable)
            .collect();
        let all = Analysis {
            frame,
            segmentation,
            carriers: usable.clone(),
            capacity: usable.len(),
        };
        let measures = measure(
            mesh,
            mesh.positions(),
            &all,
            params,
            &mut cache,
            None,
            &Control::default(),
        )?;
        let mut ratios = vec![None; all.segmentation.patches.len()];
        for (&i, m) in usable.iter().zip(&measures) {
            ratios[i] = Some(m.ratio());
        }
        shared.push((alpha, all.segmentation, ratios));
    }
    schedules
        .iter()
        .map(|ks| {
            let (_, segmentation, ratios) = shared
                .iter()
                .find(|s| s.0 == alpha_of(ks))
                .expect("every α analysed");
            let (carriers, capacity) = carriers_of(segmentation, ks, params)?;
            let r: Vec<f64> = carriers
                .iter()
                .map(|&c| ratios[c].expect("carriers are usable"))
                .collect();
            Ok(read(ks, &r, capacity, params))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 64 carried bits from a fixed LCG (about half ones, as the key's scrambling makes them),
    /// and ratios: bit 0 at `r0`, bit 1 at `r1`, each times exp(±spread) of a second LCG.
    fn clusters(r0: f64, r1: f64, spread: f64, bits: usize) -> (Vec<bool>, Vec<f64>) {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let b: Vec<bool> = (0..bits).map(|_| next() < 0.5).collect();
        let r = b
            .iter()
            .map(|&b| (if b { r1 } else { r0 }) * (spread * (2.0 * next() - 1.0)).exp())
            .collect();
        (b, r)
    }

    fn misread(b: &[bool], r: &[f64], t: f64) -> usize {
        b.iter().zip(r).filter(|&(&b, &r)| b != (r > t)).count()
    }

    #[test]
    fn the_agreement_test_holds_its_level_under_another_grouping() {
        // Patches grouped by another key (or unmarked): a random partition of fixed ratios.
        // Skewed ratios (1 + 10 Exp(1), capped votes) and another key's mark (K or 1, each
        // with a little noise); groups of 4 (N = 280) and of 64 (N = 4,480) patches.
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for level in [2, 6] {
            let p = Params::auto_level(level, 64);
            for kind in 0..2 {
                let trials = 1500;
                let (mut at5, mut at1) = (0, 0);
                for _ in 0..trials {
                    let ratios: Vec<f64> = (0..64 * p.repeats)
                        .map(|_| match kind {
                            0 => 1.0 - 10.0 * (1.0 - next()).ln(),
                            _ => (if next() < 0.5 { 15.0 } else { 1.0 }) * (0.05 * next()).exp(),
                        })
                        .collect();
                    let pa = agreement(&ratios, &p).unwrap();
                    at5 += (pa <= 0.05) as usize;
                    at1 += (pa <= 0.01) as usize;
                }
                let (r5, r1) = (at5 as f64 / trials as f64, at1 as f64 / trials as f64);
                eprintln!("level {level} kind {kind}: {r5} {r1}");
                // Binomial sd at 1,500 trials: 0.0056 and 0.0026; 3.5 sd either side.
                assert!((r5 - 0.05).abs() < 0.02, "level {level} kind {kind}: {r5}");
                assert!((r1 - 0.01).abs() < 0.009, "level {level} kind {kind}: {r1}");
            }
        }
        // This key's grouping of a mark: its patches agree, p is astronomically small.
        let p = Params::auto_level(2, 64);
        let (b, _) = clusters(1.0, 15.0, 0.0, 64);
        let ratios: Vec<f64> = b
            .iter()
            .flat_map(|&b| {
                (0..p.repeats).map(move |i| {
                    if b {
                        9.0 + i as f64
                    } else {
                        1.2 + 0.1 * i as f64
                    }
                })
            })
            .collect();
        assert!(agreement(&ratios, &p).unwrap() < 1e-30);
        assert!(agreement(&ratios, &Params::default()).is_none());
    }

    #[test]
    fn the_split_threshold_follows_clusters_an_attack_moved() {
        let auto = Params::auto_level(6, 64);
        assert!(auto.repeats > 1);
        // Smoothing-like: every bit-0 ratio past T = 2.25; noise-like: every bit-1 under it.
        for (r0, r1, spread) in [(4.0, 15.0, 0.08), (1.25, 1.5, 0.03), (1.0, 15.0, 0.0)] {
            let (b, r) = clusters(r0, r1, spread, 64);
            let t = bit_threshold(&r, &auto);
            assert_eq!(misread(&b, &r, t), 0, "{r0} {r1}: {t}");
            // Halfway (in ln) between the clusters' facing members.
            let lo = r
                .iter()
                .zip(&b)
                .filter(|p| !*p.1)
                .map(|p| p.0.ln())
                .fold(f64::MIN, f64::max);
            let hi = r
                .iter()
                .zip(&b)
                .filter(|p| *p.1)
                .map(|p| p.0.ln())
                .fold(f64::MAX, f64::min);
            assert!((t.ln() - (lo + hi) / 2.0).abs() < 1e-12, "{t}");
            if r0 > 2.25 || r1 < 2.25 {
                assert!(
                    misread(&b, &r, 2.25) >= 20,
                    "T would misread a whole cluster"
                );
            }
        }
    }

    #[test]
    fn without_two_clusters_or_with_few_bits_the_threshold_is_t() {
        let auto = Params::auto_level(6, 64);
        // All carried bits equal, embedded exactly: equal to rounding, never cut apart.
        for r in [1.0, 15.0] {
            let ratios: Vec<f64> = (0..64).map(|i| r * (1.0 + 1e-13 * i as f64)).collect();
            assert_eq!(bit_threshold(&ratios, &auto), 2.25);
        }
        // One patch per bit (the paper) or fewer than SPLIT_MIN_BITS bits: T, even where a
        // split would read better.
        let (_, r) = clusters(4.0, 15.0, 0.05, 64);
        assert_eq!(bit_threshold(&r, &Params::default()), 2.25);
        let (_, r) = clusters(4.0, 15.0, 0.05, SPLIT_MIN_BITS - 1);
        assert_eq!(
            bit_threshold(&r, &Params::auto_level(6, SPLIT_MIN_BITS - 1)),
            2.25
        );
        // A flattened patch (ratio +inf) votes 2 ln K at most, so its bit stays finite.
        let p = Params::auto_level(1, 32);
        let mut patch = vec![1.0; 32 * p.repeats];
        patch[0] = f64::INFINITY;
        let bits = combine(&patch, &p);
        let expect = (2.0 * 15f64.ln() / p.repeats as f64).exp();
        assert!((bits[0] - expect).abs() < 1e-12 * expect, "{}", bits[0]);
        assert!(bits[1..].iter().all(|&r| r == 1.0));
    }

    /// A closed bumpy ellipsoid, big enough for the paper preset with few bits.
    fn blob() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let (rings, segs) = (30usize, 60usize);
        let mut p = vec![[0.0, 0.0, 1.0]];
        for i in 1..rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..segs {
                let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
                let r = 1.0 + 0.02 * ((7 * i + 3 * j) % 11) as f64 / 11.0;
                p.push([
                    2.0 * r * th.sin() * ph.cos(),
                    1.3 * r * th.sin() * ph.sin(),
                    r * th.cos(),
                ]);
            }
        }
        p.push([0.0, 0.0, -1.0]);
        let id = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
        let mut t = Vec::new();
        for j in 0..segs {
            t.push([0, id(1, j), id(1, j + 1)]);
            t.push([(p.len() - 1) as u32, id(rings - 1, j + 1), id(rings - 1, j)]);
        }
        for i in 1..rings - 1 {
            for j in 0..segs {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        (p, t)
    }

    #[test]
    fn identity_change_reconstructs_the_input_and_the_constraint_is_exact() {
        let (p, t) = blob();
        let mesh = Mesh::new(&p, &t).unwrap();
        let params = Params {
            bits: 8,
            patches: 12,
            ..Params::default()
        };
        let ks = KeySchedule::new(b"identity");
        let an = analyse_with(&mesh, &p, &ks, &params, &Control::default(), 0).unwrap();
        let mut cache = BandCache::default();
        let measures = measure(
            &mesh,
            &p,
            &an,
            &params,
            &mut cache,
            None,
            &Control::default(),
        )
        .unwrap();
        let scale = p
            .iter()
            .flat_map(|v| v.iter())
            .fold(0.0f64, |a, &c| a.max(c.abs()));
        for (&c, m) in an.carriers.iter().zip(&measures) {
            let verts = &an.segmentation.patches[c].vertices;
            // Every s = 1 (a cloud already at the target): V' = V + P_h V (M - I) = V.
            let mut same = p.clone();
            let sphere = PatchMeasure {
                rows: m.rows.clone(),
                high: m.high.clone(),
                lambda: [m.lambda[0]; 3],
                axes: m.axes,
                ratio: 1.0,
            };
            assert_eq!(&sphere.rows, verts);
            apply(&mut same, &sphere, paper_scales(&sphere, 1.0));
            for (a, b) in same.iter().zip(&p) {
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() <= 1e-12 * scale);
                }
            }
        }
        // Eq. 19 then holds exactly on the same patches: ratio K for a 1, 1 for a 0.
        let mut moved = p.clone();
        for (i, m) in measures.iter().enumerate() {
            let k = if i % 2 == 0 { params.strength } else { 1.0 };
            apply(&mut moved, m, paper_scales(m, k));
        }
        let again = measure(
            &mesh,
            &moved,
            &an,
            &params,
            &mut cache,
            None,
            &Control::default(),
        )
        .unwrap();
        for (i, m) in again.iter().enumerate() {
            let want = if i % 2 == 0 { params.strength } else { 1.0 };
            assert!(
                (m.ratio() - want).abs() < 1e-9 * want,
                "patch {i}: ratio {} want {want}",
                m.ratio()
            );
        }
    }

    #[test]
    fn decoupled_rule_is_exact_and_moves_no_ring_vertex() {
        let (p, t) = blob();
        let mesh = Mesh::new(&p, &t).unwrap();
        let params = Params {
            bits: 8,
            patches: 12,
            method: Method::Decoupled,
            ..Params::default()
        };
        let ks = KeySchedule::new(b"decoupled");
        let an = analyse_with(&mesh, &p, &ks, &params, &Control::default(), 0).unwrap();
        let mut cache = BandCache::default();
        let measures = measure(
            &mesh,
            &p,
            &an,
            &params,
            &mut cache,
            None,
            &Control::default(),
        )
        .unwrap();
        let k = params.decoupled_strength;
        let mut moved = p.clone();
        for (i, m) in measures.iter().enumerate() {
            let s = decoupled::scales(m.lambda, i % 2 == 0, k, params.decoupled_gain);
            apply(&mut moved, m, s);
        }
        // Same patches: ρ is exactly K for a 1 and 1 for a 0, and λ1/λ3 = K for both.
        let again = measure(
            &mesh,
            &moved,
            &an,
            &params,
            &mut cache,
            None,
            &Control::default(),
        )
        .unwrap();
        for (i, m) in again.iter().enumerate() {
            let want = if i % 2 == 0 { k } else { 1.0 };
            assert!(
                (m.ratio() - want).abs() < 1e-9 * want,
                "patch {i}: {}",
                m.ratio()
            );
            assert!((m.lambda[0] / m.lambda[2] - k).abs() < 1e-9 * k);
        }
        // Only interior vertices of carriers moved: a moved vertex and all its neighbours lie
        // in one carrier patch, so no ring and no other patch changed.
        let labels = &an.segmentation.labels;
        let mut count = 0;
        for (v, (a, b)) in p.iter().zip(&moved).enumerate() {
            if a == b {
                continue;
            }
            count += 1;
            let l = labels[v];
            assert!(l >= 0 && an.carriers.contains(&(l as usize)));
            for &u in mesh.neighbours.row(v) {
                assert_eq!(labels[u as usize], l, "vertex {v} lies on a ring");
            }
        }
        assert!(count > 0);
    }
}

//! Sections 3-5 as a pipeline for methods whose bits live in patches: the analysis
//! (alignment, segmentation, the keyed carriers), the spectra and PCA of the carriers
//! (`measure`, with the band cache), the closed embedding loop, each bit's soft value over its
//! `repeats` patches, the automatic preset's ladder and the analysis `detect_many` shares
//! between keys. The paper's method (`methods::spectral`) is this pipeline with its bit rule.
//!
//! Embedding and detection share `analyse` and `measure`, so they cannot disagree about the
//! frame, the patches or the bases. The cloud is summarised by its second moment about the
//! origin, C_h^T C_h = V^T P_h V, instead of the mean-centred covariance of eq. 15: Laplacian
//! eigenvectors have arbitrary signs, and the mean over coefficients changes with them, while
//! V^T P_h V depends on the spectral subspace alone.
//!
//! The boundary-decoupled method (issue 6: each patch's interior in the Dirichlet spectrum
//! relative to the harmonic extension of its ring) shared this pipeline until it left the
//! public API (issue 20: dominated by `surface` on the bench, and 65 s against 1.0 s to embed
//! 134k vertices); its code is in the history, last at commit 75ca9d1.

use super::interface::Common;
use crate::align::{self, Frame};
use crate::error::{Error, Result};
use crate::key::KeySchedule;
use crate::mesh::Mesh;
use crate::progress::{Control, Stage};
use crate::report::{Detection, EmbedReport, Embedding};
use crate::segment::{self, SegmentParams, Segmentation};
use crate::spectral::{self, Band};
use crate::verdict::{self, Model, Score};
use faer::Mat;
use nalgebra::{Matrix3, SymmetricEigen};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;

/// The paper's method's own parameters (sections 3-6); the default is the paper's preset:
/// N = 70, κ = 2, K = 15, T = 2.25, top 70 %, one patch per bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralParams {
    /// N, patches of equal area (eq. 9).
    pub patches: usize,
    /// κ, layers across the second principal axis (eq. 7).
    pub layers: usize,
    /// K of eq. 18: the ratio λ1/λk enforced for a bit of 1.
    pub strength: f64,
    /// T of eq. 21: detection threshold on λ1/λ3 (with `repeats` > 1 and at least
    /// `SPLIT_MIN_BITS` bits only when the ratios do not form two clusters: `bit_threshold`).
    pub threshold: f64,
    /// Fraction of the spectrum, from the top, that carries the bit (0.7 in the paper).
    pub high_band: f64,
    /// α of eq. 5; `None` lets the key choose it in [0.05, 0.15).
    pub alpha: Option<f64>,
    /// Most embed-analyse rounds of the closed loop that makes detection on the freshly
    /// watermarked mesh return the payload (see `embed`).
    pub max_iterations: usize,
    /// Patches with fewer vertices are never modified and never read.
    pub min_patch_vertices: usize,
    /// Connected pieces of a patch smaller than this fraction of it are dropped (section 3).
    pub min_piece_fraction: f64,
    /// Umbrella smoothing steps on a copy of the mesh before Algorithm 1 sweeps it (0: the
    /// paper's raw areas). Beyond the paper: the cut then ignores the watermark's own change.
    pub segment_smoothing: usize,
    /// Patches per payload bit (1 in the paper). Beyond the paper: with more, the key spreads
    /// each bit over this many patches and detection combines their soft ratios, and reads
    /// them (at least `SPLIT_MIN_BITS` bits) with the mesh's own threshold between the two
    /// clusters of ratios instead of T (`crate::bit_threshold`).
    pub repeats: usize,
}

impl Default for SpectralParams {
    fn default() -> Self {
        SpectralParams {
            patches: 70,
            layers: 2,
            strength: 15.0,
            threshold: 2.25,
            high_band: 0.7,
            alpha: None,
            max_iterations: 8,
            min_patch_vertices: 16,
            min_piece_fraction: 0.1,
            segment_smoothing: 10,
            repeats: 1,
        }
    }
}

/// Vertices per patch the automatic preset aims at: measured to be where robustness and the
/// cost of the per-patch spectra balance (see README, "Large meshes").
pub const AUTO_PATCH_VERTICES: usize = 500;

/// Ladder level k of the automatic preset for a vertex count (`crate::Params::auto`).
pub fn auto_level_for(vertex_count: usize) -> u32 {
    let per = (70 * AUTO_PATCH_VERTICES) as f64;
    let k = (vertex_count.max(1) as f64 / per).log2().round();
    k.clamp(0.0, 12.0) as u32
}

impl SpectralParams {
    /// These parameters at ladder level k of the automatic preset for M = `bits`:
    /// N = 70 · 2^k, κ = 2^(k+1) (each layer keeps the paper's 35 patches), and
    /// repeats = ⌊0.95 (N - κ) / M⌋ (the last patch of each layer is unusable; 5 % margin for
    /// patches too small or dropped), at least 1; everything else kept.
    pub fn at_auto_level(&self, bits: usize, k: u32) -> Self {
        let patches = 70usize << k;
        let layers = 2usize << k;
        let repeats = ((0.95 * (patches - layers) as f64) as usize / bits.max(1)).max(1);
        SpectralParams {
            patches,
            layers,
            repeats,
            ..*self
        }
    }
}

/// The checks of the paper method's parameters and of M = `common.bits`, in the order they are
/// reported.
pub(crate) fn validate(sp: &SpectralParams, common: &Common) -> Result<()> {
    let bad = Error::InvalidParameter;
    if sp.layers == 0 || sp.layers > sp.patches {
        return Err(bad("layers must be between 1 and the number of patches"));
    }
    if common.bits == 0 {
        return Err(bad("bits must be at least 1"));
    }
    if sp.repeats == 0 || sp.repeats > 4096 {
        return Err(bad("repeats must be between 1 and 4096"));
    }
    if sp.patches == 0 || sp.patches > 1 << 20 {
        return Err(bad("patches must be between 1 and 2^20"));
    }
    if !(sp.strength > 1.0 && sp.strength.is_finite()) {
        return Err(bad("strength K must be finite and > 1"));
    }
    if !(sp.threshold > 1.0 && sp.threshold < sp.strength) {
        return Err(bad("threshold T must lie between 1 and the strength K"));
    }
    if !(sp.high_band > 0.0 && sp.high_band < 1.0) {
        return Err(bad("high_band must lie strictly between 0 and 1"));
    }
    if let Some(a) = sp.alpha {
        if !(0.0..0.5).contains(&a) {
            return Err(bad("alpha must lie in [0, 0.5)"));
        }
    }
    if sp.max_iterations == 0 || sp.max_iterations > 100 {
        return Err(bad("max_iterations must be between 1 and 100"));
    }
    if sp.min_patch_vertices < 8 {
        return Err(bad("min_patch_vertices must be at least 8"));
    }
    if !(0.0..=1.0).contains(&sp.min_piece_fraction) {
        return Err(bad("min_piece_fraction must lie in [0, 1]"));
    }
    if sp.segment_smoothing > 1000 {
        return Err(bad("segment_smoothing must be at most 1000"));
    }
    Ok(())
}

/// Where a ratio sits: `Some(false)` where embedding puts a 0 (within √T of 1),
/// `Some(true)` where it puts a 1 (within √(K/T) of K: geometric halves of the gaps to T,
/// so a mark keeps counting after mild attacks that leave every bit on its side of T),
/// `None` elsewhere.
pub(crate) fn embedded_like(sp: &SpectralParams, ratio: f64) -> Option<bool> {
    if ratio < sp.threshold.sqrt() {
        Some(false)
    } else if (ratio / sp.strength).ln().abs() < (sp.strength / sp.threshold).sqrt().ln() {
        Some(true)
    } else {
        None
    }
}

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

/// The PCA of one patch's high-band cloud (eqs. 15-16 with the second moment about 0).
struct PatchMeasure {
    /// The patch's vertices, in the row order of `high`: the vertices that move.
    rows: Vec<u32>,
    /// P_h V, n × 3.
    high: Mat<f64>,
    /// λ1 >= λ2 >= λ3.
    lambda: [f64; 3],
    /// Columns: the principal axes, in the order of `lambda`.
    axes: Matrix3<f64>,
    /// The soft value of the bit: λ1/λ3 (eq. 21).
    ratio: f64,
}

impl PatchMeasure {
    fn ratio(&self) -> f64 {
        self.ratio
    }
}

/// The parameters' checks, the key, and enough vertices for M bits of `repeats` patches of
/// `min_patch_vertices` each.
fn check_common(mesh: &Mesh, key: &[u8], sp: &SpectralParams, common: &Common) -> Result<()> {
    common.validate()?;
    validate(sp, common)?;
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    let required = (common.bits * sp.repeats * sp.min_patch_vertices).max(4);
    if mesh.vertex_count() < required {
        return Err(Error::TooFewVertices {
            vertices: mesh.vertex_count(),
            required,
        });
    }
    Ok(())
}

/// `Error::MemoryBudget` when the mesh and the spectra of patches of `patch_sizes`
/// vertices exceed the budget: what each patch's band keeps while the call lasts (all of
/// them at once: the carriers' bands are kept between rounds) plus, once per worker
/// thread, the largest peak of forming and applying one band (`spectral::memory_bound`).
fn check_spectral_budget(
    common: &Common,
    vertices: usize,
    triangles: usize,
    patch_sizes: impl Iterator<Item = usize>,
    high_band: f64,
) -> Result<()> {
    let threads = rayon::current_num_threads().max(1);
    let mut resident = 0u64;
    let mut peaks: Vec<u64> = Vec::new();
    for n in patch_sizes {
        let (keep, peak) = spectral::memory_bound(n, high_band);
        resident = resident.saturating_add(keep);
        peaks.push(peak);
    }
    peaks.sort_unstable_by(|a, b| b.cmp(a));
    let transient = peaks
        .iter()
        .take(threads)
        .fold(0u64, |acc, &p| acc.saturating_add(p));
    common.check_budget(
        crate::mesh::linear_memory(vertices, triangles)
            .saturating_add(resident)
            .saturating_add(transient),
    )
}

/// Sections 2-3 on the given positions, and the keyed choice of carrier patches.
pub(crate) fn analyse(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    key: &[u8],
    sp: &SpectralParams,
    common: &Common,
) -> Result<Analysis> {
    common.validate()?;
    validate(sp, common)?;
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    analyse_with(
        mesh,
        positions,
        &KeySchedule::new(key),
        sp,
        common,
        &Control::default(),
        0,
        None,
    )
}

/// Sections 2-3 and the carriers; in `frame` when given (issue 27: a candidate orientation
/// of detection, one of `Frame::candidates` of these positions' own frame), else in the frame
/// the sign rule gives `positions`.
#[allow(clippy::too_many_arguments)]
fn analyse_with(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    ks: &KeySchedule,
    sp: &SpectralParams,
    common: &Common,
    ctl: &Control,
    round: usize,
    frame: Option<&Frame>,
) -> Result<Analysis> {
    ctl.begin(Stage::Segment, round, 1)?;
    let alpha = sp.alpha.unwrap_or(ks.alpha);
    let (frame, segmentation) = segment_at(mesh, positions, alpha, sp, common.check_bits, frame)?;
    ctl.step()?;
    let (carriers, capacity) = carriers_of(&segmentation, ks, sp, common.bits)?;
    Ok(Analysis {
        frame,
        segmentation,
        carriers,
        capacity,
    })
}

/// How far (in layer heights, along +w2) the inner layer boundaries of eq. 7 move off the
/// paper's: 0, except with check bits on an object the sign rule cannot orient along w2
/// (`Frame::skew` below `align::DECISIVE_SKEW`) cut into an even number of layers: then the
/// object is (nearly) mirror-symmetric across the plane normal to w2 through its centre,
/// and eq. 7's middle boundary lies on that plane. Two things then go wrong (issue 27,
/// measured on the mirrored bunny, paper preset with 16 check bits, `tests/symmetric_paper`):
/// each layer's area is exactly N/κ patches' worth, so whether its sweep ends in a last
/// (unusable) patch or opens one more is decided by rounding, and a mild edit turns a patch
/// usable and shifts every later carrier in the keyed order (noise 0.1 %: carriers 48-63 all
/// other patches, 8 bits wrong); and the seam's vertices lie on the boundary, so a mild edit
/// moves them between layers (81 to 250 of them under noise or quantisation). A quarter of
/// a layer's height moves the boundary off the plane and makes the layers' areas unequal.
/// Raw mode keeps the paper's boundaries: it is the reproduction, and its detection reads
/// one orientation only. Detection reads each candidate orientation with the offset along
/// that candidate's w2, as the embedding did in its own.
pub(crate) const SYMMETRIC_LAYER_OFFSET: f64 = 0.25;

fn layer_offset(frame: &Frame, sp: &SpectralParams, check_bits: usize) -> f64 {
    if check_bits > 0 && sp.layers % 2 == 0 && frame.skew[1] < align::DECISIVE_SKEW {
        SYMMETRIC_LAYER_OFFSET
    } else {
        0.0
    }
}

/// Sections 2-3 for one α: everything of the analysis the key decides through α alone. With
/// `frame`, in that frame as given: the caller computed the moments already (detection's
/// candidates are orientations of the frame it computed once), so they are not summed again.
fn segment_at(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    alpha: f64,
    sp: &SpectralParams,
    check_bits: usize,
    frame: Option<&Frame>,
) -> Result<(Frame, Segmentation)> {
    let frame = match frame {
        Some(f) => *f,
        None => align::frame_of(mesh, positions)?,
    };
    let seg = SegmentParams {
        alpha,
        layers: sp.layers,
        patches: sp.patches,
        min_patch_vertices: sp.min_patch_vertices,
        min_piece_fraction: sp.min_piece_fraction,
        smoothing: sp.segment_smoothing,
        layer_offset: layer_offset(&frame, sp, check_bits),
    };
    let segmentation = segment::segment(mesh, positions, &frame, &seg);
    Ok((frame, segmentation))
}

/// The keyed choice of carriers among the usable patches, and the capacity.
fn carriers_of(
    segmentation: &Segmentation,
    ks: &KeySchedule,
    sp: &SpectralParams,
    bits: usize,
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
    let needed = bits * sp.repeats;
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

/// The bands of the patches seen so far, by vertex set, with the last projection of each:
/// between two rounds of the embedding loop a carrier's vertices move only by its own
/// high-band change P_h V (M - I), and P_h is a projector, so P_h V' = P_h V + (V' - V)
/// without another solve (the rational path would otherwise refactorise every round). A band
/// depends on connectivity only.
#[derive(Default)]
struct BandCache {
    bands: HashMap<Vec<u32>, Arc<Band>>,
    /// vertex set -> (round, centred V, P_h V) of the last measurement.
    last: HashMap<Vec<u32>, (usize, Mat<f64>, Mat<f64>)>,
}

/// Section 4 and the PCA of section 5 for every carrier, in parallel; results in bit order.
/// `round` is the embedding round (None for a one-off measurement such as detection).
#[allow(clippy::too_many_arguments)]
fn measure(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    an: &Analysis,
    sp: &SpectralParams,
    common: &Common,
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
    let high_band = sp.high_band;
    check_spectral_budget(
        common,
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
    let fresh: Vec<Result<Band>> = missing
        .par_iter()
        .map(|v| {
            ctl.check()?;
            let band = spectral::band(mesh, v, high_band)?;
            ctl.step()?;
            Ok(band)
        })
        .collect();
    for (v, band) in missing.into_iter().zip(fresh) {
        cache.bands.insert(v.clone(), Arc::new(band?));
    }
    let shared = &*cache;
    let out: Vec<Result<(PatchMeasure, Mat<f64>)>> = an
        .carriers
        .par_iter()
        .map(|&c| {
            ctl.check()?;
            let verts = &patches[c].vertices;
            let band = &*shared.bands[verts];
            let n = verts.len();
            // Centre first: P_h removes constants anyway, but small numbers keep precision.
            let mut mean = [0.0; 3];
            for &v in verts {
                for k in 0..3 {
                    mean[k] += positions[v as usize][k];
                }
            }
            let mean = mean.map(|m| m / n as f64);
            let v = Mat::<f64>::from_fn(n, 3, |i, k| positions[verts[i] as usize][k] - mean[k]);
            let high = match (round, shared.last.get(verts)) {
                (Some(r), Some((lr, lv, lh))) if lr + 1 == r => lh + (&v - lv),
                _ => spectral::high_part(band, &v)?,
            };
            let s =
                Matrix3::from_fn(|a, b| (0..n).map(|i| high[(i, a)] * high[(i, b)]).sum::<f64>());
            let eig = SymmetricEigen::new(s);
            let mut order = [0usize, 1, 2];
            order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
            let lambda = order.map(|k| eig.eigenvalues[k].max(0.0));
            let axes =
                Matrix3::from_columns(&order.map(|k| eig.eigenvectors.column(k).into_owned()));
            let ratio = lambda[0] / lambda[2];
            ctl.step()?;
            Ok((
                PatchMeasure {
                    rows: verts.clone(),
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
        if let Some(r) = round {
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
fn combine(patch_ratios: &[f64], sp: &SpectralParams) -> Vec<f64> {
    if sp.repeats == 1 {
        return patch_ratios.to_vec();
    }
    let cap = vote_cap(sp);
    patch_ratios
        .chunks(sp.repeats)
        .map(|c| (c.iter().map(|&r| vote(r, cap)).sum::<f64>() / c.len() as f64).exp())
        .collect()
}

/// Largest ln ratio one patch votes with: 2 ln K, twice an embedded 1. A patch the attack
/// flattened (λ3 = 0 after quantisation: ratio +inf) would otherwise outvote every other
/// patch of its bit, and poison the statistics of `level_z` and `bit_threshold`.
fn vote_cap(sp: &SpectralParams) -> f64 {
    2.0 * sp.strength.ln()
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
pub fn bit_threshold(ratios: &[f64], sp: &SpectralParams) -> f64 {
    let t = sp.threshold;
    if sp.repeats < 2 || ratios.len() < SPLIT_MIN_BITS {
        return t;
    }
    let cap = vote_cap(sp);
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

/// Embeds the M carried `bits` (the payload, then its check value) with `key`.
///
/// A straight implementation does not read its own output back: moving the vertices changes
/// the areas the segmentation sweeps, so the re-segmented watermarked mesh has other patches.
/// The embedding is therefore a closed loop on the output: analyse the current positions,
/// embed into the patches found, and repeat until a round finds the same carrier patches as
/// the previous one (a fixed point: detection then sees exactly the enforced ratios). The
/// Laplacian bases depend on connectivity only, so a patch that keeps its vertices reuses its
/// decomposition. The report comes from the same analysis `detect` runs.
pub(crate) fn embed(
    sp: &SpectralParams,
    common: &Common,
    mesh: &Mesh,
    key: &[u8],
    bits: &[bool],
    ctl: &Control,
) -> Result<Embedding> {
    check_common(mesh, key, sp, common)?;
    let ks = KeySchedule::new(key);
    let strength = sp.strength;
    let carried = ks.carried_bits(bits);
    let mut cache = BandCache::default();
    let mut current = mesh.positions().to_vec();
    let mut previous: Option<Vec<Vec<u32>>> = None;
    let mut best: Option<(f64, Vec<[f64; 3]>, Vec<f64>, f64, usize)> = None;
    let mut capacity = 0;
    // Raw mode: every round analyses in the frame the sign rule gives the current positions,
    // as blind detection will (so raw mode reads the unattacked output even where the mark
    // tips a nearly symmetric object's frame). With check bits, detection reads every
    // orientation the rule does not decide (`Frame::candidates`), so the rounds keep the
    // first round's orientation instead: on a mirror-symmetric object the rule's sign of w2
    // is decided by the mark of the round before (skew 1e-14 before it), and rounds that
    // alternate between orientations swap the layers and the carriers and never reach a
    // fixed point (issue 27, mirrored bunny, 10 keys, 16 check bits: 3 embeddings refused,
    // 28, 1 and 29 bits not reading back; homer 7 of 10 refused).
    let mut first: Option<Frame> = None;
    for round in 0..=sp.max_iterations {
        let turned = match &first {
            Some(f) if common.check_bits > 0 && f.candidates().len() > 1 => {
                Some(align::frame_of(mesh, &current)?.oriented_like(f))
            }
            _ => None,
        };
        let an = analyse_with(mesh, &current, &ks, sp, common, ctl, round, turned.as_ref())?;
        first.get_or_insert(an.frame);
        capacity = an.capacity;
        let measures = measure(
            mesh,
            &current,
            &an,
            sp,
            common,
            &mut cache,
            Some(round),
            ctl,
        )?;
        let sets: Vec<Vec<u32>> = an
            .carriers
            .iter()
            .map(|&c| an.segmentation.patches[c].vertices.clone())
            .collect();
        if round > 0 {
            let patch_ratios: Vec<f64> = measures.iter().map(PatchMeasure::ratio).collect();
            let ratios = combine(&patch_ratios, sp);
            let threshold = bit_threshold(&ratios, sp);
            let m = carried
                .iter()
                .zip(&ratios)
                .map(|(&b, &r)| margin(b, r, threshold))
                .fold(f64::INFINITY, f64::min);
            let fixed = previous.as_ref() == Some(&sets);
            if best.as_ref().is_none_or(|b| m > b.0) {
                best = Some((m, current.clone(), ratios, threshold, round));
            }
            if fixed || round == sp.max_iterations {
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
                        bits: common.bits,
                    });
                }
                return Ok(Embedding {
                    positions,
                    report: EmbedReport {
                        bits: common.bits,
                        patches_used: common.bits * sp.repeats,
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
            let bit = carried[j / sp.repeats];
            apply(
                &mut current,
                m,
                paper_scales(m, if bit { strength } else { 1.0 }),
            );
        }
        mesh.sync_welded(&mut current);
        previous = Some(sets);
    }
    unreachable!("the loop returns at round max_iterations (capacity {capacity})")
}

/// Blind detection (section 5.2): reads M bits with `key`, without the original, and judges
/// whether they are this key's watermark.
pub(crate) fn detect(
    sp: &SpectralParams,
    common: &Common,
    mesh: &Mesh,
    key: &[u8],
    ctl: &Control,
) -> Result<Detection> {
    let own = align::frame_of(mesh, mesh.positions())?;
    super::interface::first_found(&own, common, |frame| {
        detect_patches(mesh, key, sp, common, ctl, Some(frame)).map(|(d, _)| d)
    })
}

/// [`detect`], with the ratio of every carrier patch; in `frame` when given (a candidate of
/// the suspect's own frame), else in the rule's.
fn detect_patches(
    mesh: &Mesh,
    key: &[u8],
    sp: &SpectralParams,
    common: &Common,
    ctl: &Control,
    frame: Option<&Frame>,
) -> Result<(Detection, Vec<f64>)> {
    check_common(mesh, key, sp, common)?;
    let ks = KeySchedule::new(key);
    let an = analyse_with(mesh, mesh.positions(), &ks, sp, common, ctl, 0, frame)?;
    let measures = measure(
        mesh,
        mesh.positions(),
        &an,
        sp,
        common,
        &mut BandCache::default(),
        None,
        ctl,
    )?;
    let patch_ratios: Vec<f64> = measures.iter().map(PatchMeasure::ratio).collect();
    Ok((
        read(&ks, &patch_ratios, an.capacity, sp, common),
        patch_ratios,
    ))
}

/// The bits, margin and verdict from the carriers' patch ratios, in carrier order (with
/// `repeats` > 1 each bit's patches combined first).
fn read(
    ks: &KeySchedule,
    patch_ratios: &[f64],
    capacity: usize,
    sp: &SpectralParams,
    common: &Common,
) -> Detection {
    let ratios = combine(patch_ratios, sp);
    let threshold = bit_threshold(&ratios, sp);
    let raw: Vec<bool> = ratios.iter().map(|&r| r > threshold).collect();
    let bits = ks.carried_bits(&raw);
    let min_margin = ratios
        .iter()
        .map(|&r| margin(r > threshold, r, threshold))
        .fold(f64::INFINITY, f64::min);
    // One patch per bit: the count's calibrated model; several: whether this key's grouping
    // makes each bit's patches agree.
    let model = agreement(patch_ratios, sp).map_or(Model::Unmarked, Model::Agreement);
    let score = Score::of(&ratios, |r| embedded_like(sp, r), model);
    Detection::read(bits, ratios, threshold, min_margin, capacity).judged(&score, common.check_bits)
}

/// How many standard deviations above its null mean the F statistic of a ladder level must
/// be for [`detect_ladder`] to take it, and to stop trying other levels.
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
fn anova(patch_ratios: &[f64], sp: &SpectralParams) -> Option<(f64, f64, f64)> {
    let repeats = sp.repeats;
    if repeats < 2 || patch_ratios.len() < 2 * repeats {
        return None;
    }
    let cap = vote_cap(sp);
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
/// how [`detect_ladder`] tells the embedding's ladder level.
fn level_z(patch_ratios: &[f64], sp: &SpectralParams) -> f64 {
    anova(patch_ratios, sp).map_or(f64::NEG_INFINITY, |(f, d1, d2)| {
        (f - 1.0) / (2.0 / d1 + 2.0 / d2).sqrt()
    })
}

/// P(F(d1, d2) >= F) for `anova`'s F: the probability that a grouping which is not this
/// key's makes the bits' patches agree as much; None with one patch per bit.
fn agreement(patch_ratios: &[f64], sp: &SpectralParams) -> Option<f64> {
    anova(patch_ratios, sp).map(|(f, d1, d2)| verdict::f_tail(f, d1, d2))
}

/// Blind detection with the automatic preset (`crate::Params::auto`) from the base `sp`
/// (the ladder sets `patches`, `layers` and `repeats`: [`SpectralParams::at_auto_level`]).
/// The ladder level follows the vertex count, which simplification or subdivision of the
/// suspect changes, so the levels next to the suspect's own are tried as well: the level
/// whose patches agree within each bit (largest F statistic of ln ratio by bit, at least 5
/// standard deviations above its null mean) wins; else the level whose score is least likely
/// on an unmarked mesh, if p_score <= 0.01 (that is how level 0, one patch per bit, is
/// recognised: its false alarms then at most quadruple, one chance per level tried);
/// else the suspect's own level is read. The levels tried are the suspect's own k, k + 1,
/// k - 1 and k - 2 (subdivision quadruples the vertex count). Returns the detection and the
/// level it read.
pub(crate) fn detect_ladder(
    sp: &SpectralParams,
    common: &Common,
    mesh: &Mesh,
    key: &[u8],
    ctl: &Control,
) -> Result<(Detection, u32)> {
    let k = auto_level_for(mesh.vertex_count());
    // Simplification lowers the suspect's level by about one, subdivision (4x the vertices)
    // raises it by two.
    let mut levels = vec![k, k + 1];
    levels.extend(k.checked_sub(1));
    levels.extend(k.checked_sub(2));
    let mut own: Option<Result<(Detection, u32)>> = None;
    let mut best: Option<(f64, Detection, u32)> = None;
    let mut found: Option<(Detection, u32)> = None;
    for level in levels {
        let params = sp.at_auto_level(common.bits, level);
        ctl.set_level(level);
        let res = detect_patches(mesh, key, &params, common, ctl, None);
        if matches!(res, Err(Error::Cancelled)) {
            return Err(Error::Cancelled);
        }
        if let Ok((d, patch_ratios)) = &res {
            let z = level_z(patch_ratios, &params);
            if z >= ACCEPT_LEVEL_Z && best.as_ref().is_none_or(|b| z > b.0) {
                best = Some((z, d.clone(), level));
            }
            // With one patch per bit (level 0, the paper's preset) there is nothing to group:
            // the level is recognised by its score instead, the one least likely unmarked.
            if d.p_score <= LEVEL_P_SCORE && found.as_ref().is_none_or(|f| d.p_score < f.0.p_score)
            {
                found = Some((d.clone(), level));
            }
        }
        if level == k {
            own = Some(res.map(|(d, _)| (d, level)));
        }
        if best.as_ref().is_some_and(|b| b.0 >= CERTAIN_LEVEL_Z) {
            break;
        }
    }
    match (best, found) {
        (Some((_, d, level)), _) => Ok((d, level)),
        (None, Some((d, level))) => Ok((d, level)),
        (None, None) => own.expect("the own level ran first"),
    }
}

/// `detect` for many keys against one mesh, sharing the analyses: the key reaches the
/// segmentation through α alone (one of `key::ALPHA_LEVELS` values), so the mesh is
/// segmented and every usable patch measured once per distinct α, and each key then only
/// chooses, orders and unscrambles its carriers. Result i is exactly `detect` with `keys[i]`.
/// For calibration (many wrong keys) and for users holding several keys.
pub(crate) fn detect_many(
    sp: &SpectralParams,
    common: &Common,
    mesh: &Mesh,
    keys: &[&[u8]],
) -> Result<Vec<Detection>> {
    if keys.is_empty() {
        return Ok(Vec::new());
    }
    check_common(mesh, keys[0], sp, common)?;
    let schedules: Vec<KeySchedule> = keys.iter().map(|k| KeySchedule::new(k)).collect();
    let alpha_of = |ks: &KeySchedule| sp.alpha.unwrap_or(ks.alpha);
    let mut alphas: Vec<f64> = schedules.iter().map(alpha_of).collect();
    alphas.sort_by(f64::total_cmp);
    alphas.dedup();
    let mut cache = BandCache::default();
    // Per α: the segmentation, its capacity and the ratio of every usable patch.
    let mut shared: Vec<(f64, Segmentation, Vec<Option<f64>>)> = Vec::new();
    for &alpha in &alphas {
        let (frame, segmentation) =
            segment_at(mesh, mesh.positions(), alpha, sp, common.check_bits, None)?;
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
            sp,
            common,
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
            let (carriers, capacity) = carriers_of(segmentation, ks, sp, common.bits)?;
            let r: Vec<f64> = carriers
                .iter()
                .map(|&c| ratios[c].expect("carriers are usable"))
                .collect();
            Ok(read(ks, &r, capacity, sp, common))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::methods::interface::DEFAULT_MEMORY_BUDGET;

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
            let p = SpectralParams::default().at_auto_level(64, level);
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
        let p = SpectralParams::default().at_auto_level(64, 2);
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
        assert!(agreement(&ratios, &SpectralParams::default()).is_none());
    }

    #[test]
    fn the_split_threshold_follows_clusters_an_attack_moved() {
        let auto = SpectralParams::default().at_auto_level(64, 6);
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
        let auto = SpectralParams::default().at_auto_level(64, 6);
        // All carried bits equal, embedded exactly: equal to rounding, never cut apart.
        for r in [1.0, 15.0] {
            let ratios: Vec<f64> = (0..64).map(|i| r * (1.0 + 1e-13 * i as f64)).collect();
            assert_eq!(bit_threshold(&ratios, &auto), 2.25);
        }
        // One patch per bit (the paper) or fewer than SPLIT_MIN_BITS bits: T, even where a
        // split would read better.
        let (_, r) = clusters(4.0, 15.0, 0.05, 64);
        assert_eq!(bit_threshold(&r, &SpectralParams::default()), 2.25);
        let (_, r) = clusters(4.0, 15.0, 0.05, SPLIT_MIN_BITS - 1);
        assert_eq!(
            bit_threshold(
                &r,
                &SpectralParams::default().at_auto_level(SPLIT_MIN_BITS - 1, 6)
            ),
            2.25
        );
        // A flattened patch (ratio +inf) votes 2 ln K at most, so its bit stays finite.
        let p = SpectralParams::default().at_auto_level(32, 1);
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
        let params = SpectralParams {
            patches: 12,
            ..SpectralParams::default()
        };
        let common = Common {
            bits: 8,
            check_bits: 0,
            memory_budget: DEFAULT_MEMORY_BUDGET,
            score_negatives: true,
        };
        let ks = KeySchedule::new(b"identity");
        let an = analyse_with(
            &mesh,
            &p,
            &ks,
            &params,
            &Common {
                bits: 8,
                check_bits: 0,
                memory_budget: DEFAULT_MEMORY_BUDGET,
                score_negatives: true,
            },
            &Control::default(),
            0,
            None,
        )
        .unwrap();
        let mut cache = BandCache::default();
        let measures = measure(
            &mesh,
            &p,
            &an,
            &params,
            &common,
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
            &common,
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
}

//! Beyond the paper (issue 6), the robust method: the bit in the surface instead of in a patch
//! spectrum; it survives simplification and subdivision best of all methods.
//!
//! The spectral methods carry a bit in the high band of a patch's combinatorial Laplacian,
//! which is a property of the connectivity as much as of the surface: simplification and
//! remeshing rewrite it, and most of the embedding's displacement is tangential (issue 6's
//! diagnosis, the research probe `tangent_probe.rs`, in examples/ until commit 75ca9d1). Here every quantity is a discretisation of
//! something the continuous surface has, so resampling changes it only to the accuracy of
//! the discretisation:
//!
//! - the object is aligned by its volume moments (section 2, as the paper) and cut into M
//!   regions of equal area by the direction of each vertex from the centre (`regions`):
//!   ⌈√M⌉ bands of the first axis' direction cosine, each cut by azimuth about it;
//! - the heights h = (x - x̄) · n̄ of the surface over its heat-filtered copy
//!   x̄ = (M + t L)^-1 M x (cotangent Laplacian L, lumped mass M, t fixed in units of the
//!   object's size S, a multiple of the solid's radius of gyration) along the filtered
//!   surface's outward normals n̄: the shape above the filter's scale is gone, so it neither
//!   costs distortion nor drifts under attacks;
//! - bit j is the sign of C_j = ⟨g_j, h⟩_M / ⟨g_j, g_j⟩_M over region j, the correlation of
//!   the heights with a smooth key-chosen pattern g_j (a sum of plane waves of one
//!   wavelength in the aligned frame, evaluated at the filtered positions). White noise,
//!   quantisation and the resampling error average out over the region's area.
//!
//! Embedding is informed: it measures C_j and moves region j's vertices along n̄ by
//! ε g_j only as far as needed to put C_j a margin beyond 0 on the bit's side (the surface's
//! own correlation, which a blind detector cannot subtract, is cancelled by the embedder
//! instead of spending distortion on overpowering it). Embedding and detection share
//! `measure`.
//!
//! Detection's score (issue 21): each C_j over its correlations with 16 public decoy
//! patterns (`DECOYS`), S = Σ z_j², modelled as a sum of M F(1, ν) without this key's mark
//! (`verdict::decoy_tail`, calibrated in bench/calibration/surface). The check value decides;
//! the score says how likely the reading is without the mark, in raw mode too.

use super::interface::{Common, Shared, WatermarkMethod};
use super::proxy::Proxy;
use crate::align::Frame;
use crate::error::{Error, Result};
use crate::key::KeySchedule;
use crate::mesh::{Mesh, cross, dot, norm, sub};
use crate::progress::{Control, Stage};
use crate::report::{Detection, EmbedReport, Embedding};
use crate::verdict::{Model, Score};
use rayon::prelude::*;

/// The surface method's own parameters; it reads `Params::bits` (one region each, at most
/// `MAX_SURFACE_BITS`), `check_bits` and `memory_budget`, and has no patches, layers or
/// repeats.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceParams {
    /// Wavelength of the patterns over the object's size S = 4.74 × its radius of gyration
    /// (`SIZE_OF_GYRATION`; S = √area on the bunny; 0.015: about 8 wavelengths across a
    /// region of 1/64 of the surface).
    pub wavelength: f64,
    /// t ω² of the heat filter at the patterns' frequency ω = 2π / wavelength: it keeps
    /// t ω² / (1 + t ω²) of the mark in the heights and removes the shape above that scale.
    pub filter: f64,
    /// The margin: how far beyond 0 embedding puts each region's correlation C, over the size
    /// S. Sets the distortion (MRMS about 2.7 × the margin on the bunny and horse).
    pub margin: f64,
    /// Most measure-and-move rounds of the embedding loop.
    pub max_iterations: usize,
    /// Perceptual masking (issue 22), the exponent γ of the per-vertex gain w = (ρ / ρ̃)^γ on
    /// the embedding's moves, ρ the local roughness of the original surface
    /// ([`roughness`]) and ρ̃ its area-weighted median: smooth regions, where the eye reads
    /// every bump, move least, rough ones hide the difference. 0 turns masking off (every
    /// vertex of a region moves by the same multiple of the pattern, the energy-optimal
    /// shape for a given correlation, and the default: see [`MASKING_EXPONENT`] for the
    /// measured trade-off). Detection does not depend on it: the gain only reshapes the
    /// moves, and the loop still measures the blind detector's correlation.
    pub masking: f64,
}

/// The defaults (wavelength, filter, margin), chosen on the bunny alone (issue 6; 3 payloads
/// of the research probe `decoupled_probe.rs` (in examples/ until commit 75ca9d1), BER after
/// smoothing 5/10/30 it, noise 0.3/0.5 %, quantisation 8/7 bits, simplification 70/30 %, each
/// configuration's margin set for an MRMS near 0.85e-4, under half the paper method's
/// 1.95e-4): wavelength 0.02-0.03 lost more to smoothing 10 it (0.06-0.12 against 0.02) and
/// moved more, 0.01-0.0125 about the same; filter t ω² = 2 let smoothing and quantisation
/// through (the heights keep more of the shape, which the attacks change), 0.5 moves more for
/// the same margin and loses quantisation 7 bits (0.16-0.22 against 0.12) for smoothing 30 it
/// (0.27 against 0.30). Then run on horse and rocker-arm unchanged (the bench). At most 8
/// rounds, as the paper method's loop.
impl Default for SurfaceParams {
    fn default() -> Self {
        SurfaceParams {
            wavelength: 0.015,
            filter: 1.0,
            margin: 3.2e-5,
            max_iterations: 8,
            masking: 0.0,
        }
    }
}

/// The wavelength ladder for coarse meshes (issue 21): level 0 is the defaults' wavelength,
/// each further level doubles it, for meshes whose mean edge the shorter wavelengths do not
/// clear (`MIN_WAVELENGTH_EDGES`; spot and cow, 2.9k vertices, give 0.85 and 0.83 edges at
/// level 0). [`SurfaceParams::at_level`] gives the parameters of a level and
/// [`coarse_level_for`] the first level a mesh allows; detection of a mark whose level is
/// not known tries each level.
///
/// Measured with M = 80 (48 payload, 32 check bits), 4 keys each, the margin unchanged
/// (3.2e-5; scaling it does not help: on a coarse mesh most of the distortion is the
/// cancelled correlation of the facets with the pattern, not the margin), BER of the 80 bits
/// after noise 0.1 % / quantisation 9 bits / smoothing 5 it (λ 0.1), 0 errors unattacked:
/// - level 1 (0.03): spot MRMS 3.7-5.5e-4, BER 0-0.06 / 0.03-0.13 / 0.18-0.29; cow 6.2-9.0e-4,
///   0.05-0.09 / 0.03-0.14 / 0.28-0.30; low-poly asset 5.0-6.7e-4, 0.45-0.54 / 0.04-0.15 /
///   0.43-0.60 (noise and smoothing move an exporter's duplicate vertices apart, tearing the
///   seams the analysis welds); fandisk (which level 0 takes) 1.8-2.1e-4 against level 0's
///   2.0-2.4e-4, but smoothing 0.23-0.25 against 0.01-0.09;
/// - level 2 (0.06): twice level 1's MRMS (spot 0.8-1.3e-3, cow 1.1-1.5e-3, low-poly
///   2.0-3.9e-3) for no better BER (spot 0.03-0.09 / 0.06-0.24 / 0.25-0.35): the filter keeps
///   more of the shape at the longer scale, and the embedding cancels more of it. A last
///   resort for meshes twice as coarse as spot.
///
/// So each mesh should take the first level it allows, never a later one.
pub const WAVELENGTH_LADDER: [f64; 3] = [0.015, 0.03, 0.06];

/// Rounds of the embedding loop at levels above 0: coarse meshes settle more slowly (cow at
/// level 1: 1 key of 2 left a bit short in 8 rounds, 4 other keys settle in 8-13 of 16). Not
/// enough for every key: "cow.obj coarse key 0" of tests/lowpoly.rs leaves 1 bit of 80 short
/// in 16 rounds and in 32 alike (cow at level 1 is marginal; level 2 settled 4 keys of 4).
const COARSE_ITERATIONS: usize = 16;

impl SurfaceParams {
    /// The defaults at level `k` of [`WAVELENGTH_LADDER`] (level 0: exactly
    /// `SurfaceParams::default()`), or `None` beyond the ladder.
    pub fn at_level(k: usize) -> Option<SurfaceParams> {
        let wavelength = *WAVELENGTH_LADDER.get(k)?;
        let defaults = SurfaceParams::default();
        Some(SurfaceParams {
            wavelength,
            max_iterations: if k == 0 {
                defaults.max_iterations
            } else {
                COARSE_ITERATIONS
            },
            ..defaults
        })
    }
}

/// The first level of [`WAVELENGTH_LADDER`] at which the surface method embeds `bits` bits
/// into `mesh`: the level's wavelength at least `MIN_WAVELENGTH_EDGES` mean edges (the test
/// embedding refuses a mesh by), and the mesh has the vertices `bits` regions need
/// (`MIN_REGION_VERTICES` each). `None` when no level fits, `bits` is out of range or the
/// mesh has no size (degenerate).
pub fn coarse_level_for(mesh: &Mesh, bits: usize) -> Option<usize> {
    if bits == 0 || bits > MAX_SURFACE_BITS || mesh.vertex_count() < required_vertices(bits) {
        return None;
    }
    let (_, moments, _) = crate::align::frame_and_moments(mesh, mesh.positions()).ok()?;
    let size = size_of(&moments).ok()?;
    let edge = mean_edge(mesh, mesh.positions());
    (0..WAVELENGTH_LADDER.len()).find(|&k| !too_coarse(WAVELENGTH_LADDER[k], size, edge))
}

/// Whether a wavelength (in units of the size S) is too short for a mesh of mean edge `edge`:
/// embedding's refusal and `coarse_level_for`'s test.
fn too_coarse(wavelength: f64, size: f64, edge: f64) -> bool {
    wavelength * size < MIN_WAVELENGTH_EDGES * edge
}

/// The object's size S from its volume moments (`SIZE_OF_GYRATION` × the radius of gyration).
fn size_of(moments: &crate::align::VolumeMoments) -> Result<f64> {
    let trace = moments.second[0][0] + moments.second[1][1] + moments.second[2][2];
    let scale = SIZE_OF_GYRATION * (trace / moments.volume).sqrt();
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(Error::Degenerate);
    }
    Ok(scale)
}

/// Upper bound of what the surface method's analysis keeps per vertex beside the mesh: the
/// Laplacian's rows while they are formed (about 12 neighbour entries of 16 bytes, plus the
/// CSR copy), the three filtered coordinates and their conjugate-gradient vectors, normals,
/// pattern, region and sort keys, and the embedding's copy of the positions.
pub const SURFACE_BYTES_PER_VERTEX: u64 = 1024;

/// Most bits the surface method carries (regions of 1/4096 of the surface).
pub const MAX_SURFACE_BITS: usize = 4096;

/// Fewest vertices per region (bit) that embedding and detection accept: the paper preset's
/// `min_patch_vertices`, which this method read before it had parameters of its own.
const MIN_REGION_VERTICES: usize = 16;

/// The radius of gyration times this is the unit of `wavelength` and `margin`: √area / R_g
/// is 4.74 on the bunny (3.82 horse, 4.00 rocker-arm), where the defaults were chosen in
/// units of √area.
const SIZE_OF_GYRATION: f64 = 4.74;

/// Plane waves per pattern: enough that a region's pattern has no preferred direction, few
/// enough to evaluate cheaply.
const WAVES: usize = 8;

/// How a surface mark is laid out and read: one region per bit (`Flavor::REGIONS`, the
/// `surface` method) or every bit over the whole surface (`Flavor::SPREAD`, the
/// `surface-sync` method, `super::surface_sync`). Embedding, detection and the analysis
/// shared by a plan's readings all take it, so that one method's marks and readings never
/// depend on the other's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Flavor {
    /// Every bit's pattern over the whole surface instead of over its region: a part of the
    /// surface then carries every bit (issue 23), at the price of M patterns per vertex.
    pub spread: bool,
    /// Plane waves per pattern.
    pub waves: usize,
    /// Second-order heights: h = ((I - F)² x) · n̄ with F the heat filter, instead of
    /// ((I - F) x) · n̄, so that the shape's own curvature, which a crop's changed filter
    /// does not cancel, falls off as (t ω²)⁻² above the filter's scale instead of (t ω²)⁻¹.
    /// `Some(e)`: second order unless the mesh's mean edge exceeds `e` wavelengths, where the
    /// second pass keeps too little of the mark and the first order at t ω² = 1 is read.
    pub second_order_below: Option<f64>,
    /// With `spread`, the null variance of every C_j from this many public waves in all
    /// (every bit's pattern is one plane wave over the same surface, so their null
    /// variances are one), instead of `DECOYS` per bit. 0: `DECOYS` per bit.
    pub pooled_decoys: usize,
    /// Whether each embedding round's heat filter starts from the last round's solution
    /// (the change between rounds is the mark's): fewer conjugate-gradient iterations for
    /// the spread flavour's two filter passes, and the same result to the solver's tolerance.
    pub warm: bool,
}

impl Flavor {
    /// The `surface` method's: a region per bit, `WAVES` waves each, first-order heights.
    pub const REGIONS: Flavor = Flavor {
        spread: false,
        waves: WAVES,
        second_order_below: None,
        pooled_decoys: 0,
        warm: false,
    };

    /// The `surface-sync` method's (research/README.md, sessions 15-19): every bit one plane
    /// wave over the whole surface, whose wavevector the synchronisation finds again in the
    /// heights' spectrum; second-order heights (first order where the mean edge exceeds 0.7
    /// wavelengths); 128 pooled decoys; warm-started rounds.
    pub const SPREAD: Flavor = Flavor {
        spread: true,
        waves: 1,
        second_order_below: Some(0.7),
        pooled_decoys: 128,
        warm: true,
    };
}

/// Shortest wavelength, in mean edge lengths of the mesh, that embedding accepts (the
/// defaults give 2.4 on the bunny, 3.6 horse, 1.7 rocker-arm, 1.3 homer and 1.09 fandisk,
/// which embed (fandisk 4 keys of 4 with M = 80, 32 check bits); 0.85 on spot and 0.83 on
/// cow, where 2-3 bits of 64 never settled, and 1.03 on the low-poly asset
/// (`eval::lowpoly`), where 1 bit of 80 did not settle for 2 keys of 4 even in 16 rounds:
/// 1.05 sends it to the ladder's next level). Detection reads coarser meshes (the bunny
/// simplified to 10 %, about 0.8: BER 0.016).
const MIN_WAVELENGTH_EDGES: f64 = 1.05;

/// Conjugate-gradient iterations of the heat filter at most; it converges in far fewer on
/// meshes with sane triangles (M + t L is well conditioned at the filter's small t).
const MAX_CG: usize = 2000;

/// Cotangents are clamped to this magnitude: a needle or degenerate triangle would
/// otherwise make one weight unbounded.
const MAX_COT: f64 = 1e3;

/// The cotangent Laplacian (CSR, rows of the welded vertices) and lumped mass.
struct Geometry {
    offsets: Vec<usize>,
    columns: Vec<u32>,
    values: Vec<f64>,
    diagonal: Vec<f64>,
    mass: Vec<f64>,
    /// Surface area (the unit tests' check of the mass).
    #[cfg_attr(not(test), allow(dead_code))]
    area: f64,
}

impl Geometry {
    fn new(mesh: &Mesh, p: &[[f64; 3]]) -> Geometry {
        let n = p.len();
        // Each corner k of a face adds w to entries (a, b) and (b, a) of its opposite edge.
        // The rows' columns first (counted, filled, sorted, deduplicated: no vector per
        // vertex, issue 24), then each w added to its entry in face order, from -0.0 (the
        // identity of IEEE addition), which is the sum of the same terms in the same order
        // as a per-row list sorted stably by column would give.
        let opposite = |t: &[u32; 3], k: usize| (t[(k + 1) % 3], t[(k + 2) % 3]);
        let mut offsets = vec![0usize; n + 1];
        for t in mesh.welded.iter() {
            for k in 0..3 {
                let (a, b) = opposite(t, k);
                offsets[a as usize + 1] += 1;
                offsets[b as usize + 1] += 1;
            }
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut columns = vec![0u32; offsets[n]];
        for t in mesh.welded.iter() {
            for k in 0..3 {
                let (a, b) = opposite(t, k);
                columns[fill[a as usize]] = b;
                fill[a as usize] += 1;
                columns[fill[b as usize]] = a;
                fill[b as usize] += 1;
            }
        }
        drop(fill);
        let (mut w, mut start) = (0, 0);
        for i in 0..n {
            let end = offsets[i + 1];
            columns[start..end].sort_unstable();
            let row_start = w;
            for k in start..end {
                let c = columns[k];
                if w == row_start || columns[w - 1] != c {
                    columns[w] = c;
                    w += 1;
                }
            }
            offsets[i + 1] = w;
            start = end;
        }
        columns.truncate(w);
        columns.shrink_to_fit();
        let slot = |r: u32, c: u32| {
            let (s, e) = (offsets[r as usize], offsets[r as usize + 1]);
            s + columns[s..e].binary_search(&c).expect("in the pattern")
        };
        let mut values = vec![-0.0; columns.len()];
        let mut mass = vec![0.0; n];
        let mut area = 0.0;
        for t in mesh.welded.iter() {
            let q = t.map(|i| p[i as usize]);
            let a2 = norm(cross(sub(q[1], q[0]), sub(q[2], q[0])));
            area += a2 / 2.0;
            for k in 0..3 {
                mass[t[k] as usize] += a2 / 6.0;
                let (ea, eb) = (sub(q[(k + 1) % 3], q[k]), sub(q[(k + 2) % 3], q[k]));
                let cot = dot(ea, eb) / norm(cross(ea, eb)).max(f64::MIN_POSITIVE);
                let w = 0.5 * cot.clamp(-MAX_COT, MAX_COT);
                let (a, b) = opposite(t, k);
                values[slot(a, b)] += w;
                values[slot(b, a)] += w;
            }
        }
        let mut diagonal = vec![0.0; n];
        for (i, d) in diagonal.iter_mut().enumerate() {
            for v in &mut values[offsets[i]..offsets[i + 1]] {
                // An edge whose two cotangents sum below zero (two obtuse opposite angles)
                // would make the Laplacian indefinite; dropping it keeps M + t L positive
                // definite, so that conjugate gradients always converge.
                let w = v.max(0.0);
                *v = -w;
                *d += w;
            }
        }
        Geometry {
            offsets,
            columns,
            values,
            diagonal,
            mass,
            area,
        }
    }

    /// (M + t L) v.
    fn apply(&self, t: f64, v: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            let mut s = (self.mass[i] + t * self.diagonal[i]) * v[i];
            for k in self.offsets[i]..self.offsets[i + 1] {
                s += t * self.values[k] * v[self.columns[k] as usize];
            }
            *o = s;
        }
    }

    /// x̄ = (M + t L)^-1 M x, one coordinate, by Jacobi-preconditioned conjugate gradients
    /// from x (sequential: bit-identical whatever the thread count).
    ///
    /// Each iteration makes three passes over the vectors, allocating nothing: the product
    /// with p.Ap beside it, the updates of x and r with z = D^-1 r, r.z and r.r beside them,
    /// and the new direction (issue 24: the textbook's seven passes and a new z per iteration
    /// took twice as long on a 557k-vertex mesh). Every value and every sum is formed in the
    /// same order as in those seven passes, so the result is the same to the bit.
    fn filter(&self, t: f64, x: &[f64]) -> Vec<f64> {
        let [x] = self.filter_many(t, [x]);
        x
    }

    /// [`Geometry::filter`] of K coordinates at once, each to the bit what `filter` gives it
    /// alone (its own scalars, its sums in the same order, its own stopping test): the
    /// matrix is read once per iteration for all K. The surface's three coordinates were
    /// three tasks on two cores, one core idle for the third solve (issue 24).
    fn filter_many<const K: usize>(&self, t: f64, x: [&[f64]; K]) -> [Vec<f64>; K] {
        self.filter_many_from(t, x, x)
    }

    /// [`Geometry::filter_many`] with the conjugate gradients started from `x0` instead of
    /// `x` (`Flavor::warm`: an embedding round from the last round's solution).
    fn filter_many_from<const K: usize>(
        &self,
        t: f64,
        x: [&[f64]; K],
        x0: [&[f64]; K],
    ) -> [Vec<f64>; K] {
        let n = self.mass.len();
        let diag: Vec<f64> = (0..n)
            .map(|i| self.mass[i] + t * self.diagonal[i])
            .collect();
        let b: [Vec<f64>; K] = x.map(|x| (0..n).map(|i| self.mass[i] * x[i]).collect());
        let mut xs: [Vec<f64>; K] = x0.map(|x| x.to_vec());
        let mut r: [Vec<f64>; K] = std::array::from_fn(|k| {
            let mut r = vec![0.0; n];
            self.apply(t, &xs[k], &mut r);
            for i in 0..n {
                r[i] = b[k][i] - r[i];
            }
            r
        });
        // Unused vertices have an empty row: they keep their position.
        let precondition = |i: usize, r: f64| if diag[i] > 0.0 { r / diag[i] } else { 0.0 };
        let mut z: [Vec<f64>; K] =
            std::array::from_fn(|k| (0..n).map(|i| precondition(i, r[k][i])).collect());
        let mut p: [Vec<f64>; K] = z.clone();
        let mut rz: [f64; K] = std::array::from_fn(|k| (0..n).map(|i| r[k][i] * z[k][i]).sum());
        let mut rr: [f64; K] = std::array::from_fn(|k| r[k].iter().map(|v| v * v).sum());
        let goal: [f64; K] =
            std::array::from_fn(|k| 1e-12 * b[k].iter().map(|v| v * v).sum::<f64>());
        drop(b);
        let mut ap: [Vec<f64>; K] = std::array::from_fn(|_| vec![0.0; n]);
        let mut active = [true; K];
        for _ in 0..MAX_CG {
            for k in 0..K {
                active[k] &= !(rz[k] <= 0.0 || rr[k] <= goal[k]);
            }
            if !active.iter().any(|&a| a) {
                break;
            }
            let mut pap = [0.0; K];
            for i in 0..n {
                let (lo, hi) = (self.offsets[i], self.offsets[i + 1]);
                for k in (0..K).filter(|&k| active[k]) {
                    let (p, ap) = (&p[k], &mut ap[k]);
                    let mut s = diag[i] * p[i];
                    for e in lo..hi {
                        s += t * self.values[e] * p[self.columns[e] as usize];
                    }
                    ap[i] = s;
                    pap[k] += p[i] * s;
                }
            }
            for k in 0..K {
                if !active[k] {
                    continue;
                }
                if pap[k] <= 0.0 {
                    active[k] = false;
                    continue;
                }
                let (xs, r, z, p, ap) = (&mut xs[k], &mut r[k], &mut z[k], &mut p[k], &ap[k]);
                let alpha = rz[k] / pap[k];
                let (mut rz2, mut rr2) = (0.0, 0.0);
                for i in 0..n {
                    xs[i] += alpha * p[i];
                    r[i] -= alpha * ap[i];
                    z[i] = precondition(i, r[i]);
                    rz2 += r[i] * z[i];
                    rr2 += r[i] * r[i];
                }
                let beta = rz2 / rz[k];
                for i in 0..n {
                    p[i] = z[i] + beta * p[i];
                }
                rz[k] = rz2;
                rr[k] = rr2;
            }
        }
        xs
    }
}

/// Neighbourhood of the roughness statistics and of the gain's smoothing, √t of the heat
/// kernel (M + t L)^-1 M in wavelengths of the patterns: half a wavelength is 1.2 mean edges
/// on the bunny, 1.8 horse, 0.85 rocker-arm at the default wavelength (0.0075 S, about
/// 0.7 % of the bounding-box diagonal), the scale of MSDM2's curvature windows (Lavoué 2011:
/// radii 0.01-0.02 of the model's length). Measured on the bunny (1 key, γ = 1.5, MSDM2 of
/// the issue-22 implementation; 0.121 without masking): windows of 1 wavelength for both
/// the statistics and the gain 0.112, 0.5 / 0.5 0.101, 0.5 / 0.25 0.099, 0.25 / 0.25 0.099,
/// 0.25 / 0.5 0.098 at MRMS 0.86-0.97e-4 (0.82e-4 without): below half a wavelength the
/// perceptual gain levels off while the moves get rougher and the MRMS grows.
const MASKING_WINDOW: f64 = 0.5;

/// Fewest mean edges in the masking window: on meshes where half a wavelength is under an
/// edge (rocker-arm 0.85, homer 0.65, fandisk 0.55) the statistics and the gain would vary
/// from vertex to vertex, and the reshaped moves roughen the surface themselves (homer, 4
/// keys: MSDM2 0.165 without masking, 0.174 with the window at half a wavelength). 1.2 is
/// the bunny's half wavelength, where the window was chosen.
const MASKING_MIN_EDGES: f64 = 1.2;

/// t of the masking window's heat kernel: √t = the larger of `MASKING_WINDOW` wavelengths
/// and `MASKING_MIN_EDGES` mean edges.
fn masking_window(mesh: &Mesh, p: &[[f64; 3]], size: f64, sp: &SurfaceParams) -> f64 {
    let window =
        (MASKING_WINDOW * sp.wavelength * size).max(MASKING_MIN_EDGES * mean_edge(mesh, p));
    window * window
}

/// The masking exponent γ (`SurfaceParams::masking`) chosen on the bunny (issue 22; 1 key,
/// MSDM2 0.121 without masking): γ = 1 0.103, 1.5 0.101, 2 0.102 at MRMS 0.86, 0.92,
/// 0.97e-4 (0.82e-4 without), every BER after the bench's attacks within a bit of 64 of the
/// unmasked: 1.5 spreads the local MSDM2 most evenly over the roughness quintiles
/// (0.107-0.086 from the smoothest to the roughest, against 0.163-0.072 without).
///
/// Checked with 4 keys of 64 bits each (`research/masking_probe.rs`),
/// off / γ = 1.5: MSDM2 bunny 0.123 / 0.101, horse 0.163 / 0.134, rocker-arm 0.197 / 0.186,
/// homer 0.165 / 0.168, fandisk 0.487 / 0.460; MRMS (1e-4) 0.83 / 0.93, 0.82 / 0.95,
/// 1.74 / 1.90, 1.62 / 1.67, 1.98 / 2.17; RMS displacement in the smoothest 20 % of the
/// vertices 0.58, 0.62, 0.67, 0.76, 0.58 of the unmasked; BER after noise 0.5 %, smoothing
/// 10 / 30 it, quantisation 8 bits and simplification to 10 % within 0.02 of the unmasked
/// (most equal; smoothing 10 it on fandisk 0.152 against 0.137). Not the default: the MRMS
/// grows by 10-16 % on bunny, horse and fandisk, above issue 6's budget of half the paper
/// method's on horse (0.95 against 0.885e-4), and homer's MSDM2 does not fall. The
/// perceptual budget (`crate::budget`) uses it: at a fixed MSDM2 the masked mark keeps more
/// of the strength.
pub const MASKING_EXPONENT: f64 = 1.5;

/// The masking gain is clamped to [1 / MASKING_CLAMP, MASKING_CLAMP] times the median's
/// before it is smoothed: a needle triangle's curvature is unbounded, and one region's moves
/// must not all land on a handful of vertices.
const MASKING_CLAMP: f64 = 8.0;

/// Local roughness of the surface (issue 22): at each vertex the standard deviation of the
/// mean curvature over a neighbourhood of half a pattern wavelength (`MASKING_WINDOW`),
/// times the size S (dimensionless). The curvature-variation masking of MSDM / MSDM2
/// (Lavoué et al. 2006, Lavoué 2011), whose local statistics of the curvature are what
/// such metrics compare; like the local roughness of Lavoué 2007 and of FMPD (Wang et al.
/// 2012) it is near 0 on smooth regions, including curved ones of slowly varying curvature
/// (a sphere, a cylinder), and large on noise, folds and creases.
///
/// The mean curvature is H = (L x)_v · n_v / (2 m_v) (cotangent Laplacian, lumped mass,
/// area-weighted normal); the local mean and second moment are its heat-filtered values
/// F H and F H² with F = (M + t L)^-1 M, whose kernel is non-negative with unit row sums (a
/// weighted average), so ρ² = F H² - (F H)² ≥ 0 up to the solver's tolerance. 0 off the
/// used vertices.
pub fn roughness(mesh: &Mesh, sp: &SurfaceParams) -> Result<Vec<f64>> {
    let p = mesh.positions();
    let (_, moments, _) = crate::align::frame_and_moments(mesh, p)?;
    let size = size_of(&moments)?;
    let geo = Geometry::new(mesh, p);
    Ok(roughness_of(mesh, p, &geo, size, sp))
}

fn roughness_of(
    mesh: &Mesh,
    p: &[[f64; 3]],
    geo: &Geometry,
    size: f64,
    sp: &SurfaceParams,
) -> Vec<f64> {
    let n = p.len();
    let mut normal = vec![[0.0; 3]; n];
    for t in mesh.welded.iter() {
        let q = t.map(|i| p[i as usize]);
        let a = cross(sub(q[1], q[0]), sub(q[2], q[0]));
        for &v in t {
            for d in 0..3 {
                normal[v as usize][d] += a[d];
            }
        }
    }
    // H at each vertex: (L x)_v = Σ_j w_vj (x_v - x_j), along the unit normal, over 2 m_v.
    let curvature: Vec<f64> = (0..n)
        .map(|v| {
            let (m, l) = (geo.mass[v], norm(normal[v]));
            if !(m > 0.0 && l > 0.0) {
                return 0.0;
            }
            let mut lx = 0.0;
            let mut acc = [0.0; 3];
            for k in geo.offsets[v]..geo.offsets[v + 1] {
                let q = p[geo.columns[k] as usize];
                // values = -w: Σ w (x_v - x_j) = Σ -values (x_v - x_j).
                for d in 0..3 {
                    acc[d] -= geo.values[k] * (p[v][d] - q[d]);
                }
            }
            for d in 0..3 {
                lx += acc[d] * normal[v][d] / l;
            }
            lx / (2.0 * m) * size
        })
        .collect();
    let t = masking_window(mesh, p, size, sp);
    let squared: Vec<f64> = curvature.iter().map(|h| h * h).collect();
    let (mean, second) = rayon::join(|| geo.filter(t, &curvature), || geo.filter(t, &squared));
    (0..n)
        .map(|v| {
            if geo.mass[v] > 0.0 {
                (second[v] - mean[v] * mean[v]).max(0.0).sqrt()
            } else {
                0.0
            }
        })
        .collect()
}

/// The masking gain w of every vertex (`SurfaceParams::masking`): (ρ / ρ̃)^γ, ρ̃ the
/// area-weighted median roughness, clamped (`MASKING_CLAMP`) and smoothed by the same heat
/// kernel, so that it varies over about a wavelength. The embedding scales it per region so
/// that Σ m w g² = Σ m g² (`region_gain`): the same step moves the region's correlation as
/// far as without masking, the energy moved from its smooth vertices to its rough ones.
/// Returned with the lumped mass of the original, which `region_gain` weighs by.
fn masking_gain(mesh: &Mesh, p: &[[f64; 3]], size: f64, sp: &SurfaceParams) -> Masking {
    let geo = Geometry::new(mesh, p);
    let rho = roughness_of(mesh, p, &geo, size, sp);
    let mut used: Vec<(f64, f64)> = (0..p.len())
        .filter(|&v| geo.mass[v] > 0.0)
        .map(|v| (rho[v], geo.mass[v]))
        .collect();
    used.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = used.iter().map(|u| u.1).sum();
    let mut acc = 0.0;
    let mut median = used.last().map_or(0.0, |u| u.0);
    for &(r, m) in &used {
        acc += m;
        if acc >= 0.5 * total {
            median = r;
            break;
        }
    }
    if !(median > 0.0 && median.is_finite()) {
        // A surface without curvature variation (a plane, a sphere): nothing to mask.
        return Masking {
            gain: vec![1.0; p.len()],
            mass: geo.mass,
        };
    }
    let raw: Vec<f64> = rho
        .iter()
        .map(|&r| {
            (r / median)
                .powf(sp.masking)
                .clamp(1.0 / MASKING_CLAMP, MASKING_CLAMP)
        })
        .collect();
    let t = masking_window(mesh, p, size, sp);
    let gain = geo
        .filter(t, &raw)
        .into_iter()
        .map(|w| if w.is_finite() { w.max(0.0) } else { 1.0 })
        .collect();
    Masking {
        gain,
        mass: geo.mass,
    }
}

/// The masking gain of every vertex and the original's lumped mass.
struct Masking {
    gain: Vec<f64>,
    mass: Vec<f64>,
}

/// Per region, the factor c_j that makes Σ m (c_j w) g² = Σ m g² over region j with the
/// current pattern g (1 without masking).
fn region_gain(m: &Measure, mask: &Masking, bits: usize) -> Vec<f64> {
    let (mass, w) = (&mask.mass, &mask.gain);
    let mut plain = vec![0.0; bits];
    let mut masked = vec![0.0; bits];
    for v in 0..m.region.len() {
        let r = m.region[v];
        if r == u32::MAX {
            continue;
        }
        let g2 = mass[v] * m.pattern[v] * m.pattern[v];
        plain[r as usize] += g2;
        masked[r as usize] += w[v] * g2;
    }
    plain
        .iter()
        .zip(&masked)
        .map(|(&a, &b)| if b > 0.0 && a > 0.0 { a / b } else { 1.0 })
        .collect()
}

/// The spread flavour's factor c with Σ m (c w) = Σ m over the whole surface: every bit's
/// wave covers all of it and is uncorrelated with the roughness, so one factor keeps each
/// bit's step in correlation about the unmasked one (the loop measures what is left).
fn spread_gain(mask: &Masking) -> f64 {
    let plain: f64 = mask.mass.iter().sum();
    let masked: f64 = mask.mass.iter().zip(&mask.gain).map(|(m, w)| m * w).sum();
    if plain > 0.0 && masked > 0.0 {
        plain / masked
    } else {
        1.0
    }
}

/// Region of every vertex (`u32::MAX` for vertices no face uses): M regions of equal area by
/// the direction u / |u| of the vertex in the aligned frame. ⌈√M⌉ bands of the direction
/// cosine along the first axis, in order, each holding its share of the area (bands of k
/// regions hold k / M of it), then each band cut by azimuth about the first axis into its
/// k regions of equal area. Area quantiles, not fixed angles, so that no region is empty
/// on any shape, and a uniform change of area (simplification, subdivision) moves no cut.
fn regions(in_use: &[bool], frame: &Frame, p: &[[f64; 3]], mass: &[f64], bits: usize) -> Vec<u32> {
    let n = p.len();
    let bands = (bits as f64).sqrt().ceil().max(1.0) as usize;
    let per: Vec<usize> = (0..bands)
        .map(|b| bits / bands + usize::from(b < bits % bands))
        .collect();
    let dir: Vec<(f64, f64)> = p
        .iter()
        .map(|&x| {
            let u = frame.to_local(x);
            let r = norm(u).max(f64::MIN_POSITIVE);
            ((u[0] / r).clamp(-1.0, 1.0), u[2].atan2(u[1]))
        })
        .collect();
    let used: Vec<usize> = (0..n).filter(|&v| in_use[v]).collect();
    let total: f64 = used.iter().map(|&v| mass[v]).sum();
    let mut order = used.clone();
    order.sort_by(|&a, &b| dir[a].0.total_cmp(&dir[b].0).then(a.cmp(&b)));
    let mut region = vec![u32::MAX; n];
    let (mut first, mut start, mut cum) = (0usize, 0usize, 0.0);
    for (b, &k) in per.iter().enumerate() {
        // The band's vertices: the next ones in cosine order until its share of the area.
        let end_share = (first + k) as f64 / bits as f64 * total;
        let mut end = start;
        while end < order.len() && (b + 1 == bands || cum + 0.5 * mass[order[end]] < end_share) {
            cum += mass[order[end]];
            end += 1;
        }
        let mut band = order[start..end].to_vec();
        band.sort_by(|&a, &c| dir[a].1.total_cmp(&dir[c].1).then(a.cmp(&c)));
        let band_area: f64 = band.iter().map(|&v| mass[v]).sum();
        let mut acc = 0.0;
        for &v in &band {
            let s = ((acc + 0.5 * mass[v]) / band_area.max(f64::MIN_POSITIVE) * k as f64) as usize;
            region[v] = (first + s.min(k - 1)) as u32;
            acc += mass[v];
        }
        first += k;
        start = end;
    }
    region
}

/// What embedding and detection both read from the positions.
pub(crate) struct Measure {
    /// C_j / (margin S): the bit's soft value in units of the margin (bit = value > 0).
    pub value: Vec<f64>,
    /// Region of each vertex.
    region: Vec<u32>,
    /// g_region(x) at each vertex.
    pattern: Vec<f64>,
    /// Outward unit normal of the filtered surface at each vertex.
    normal: Vec<[f64; 3]>,
    /// `Flavor::spread`: every bit's pattern at every vertex, vertex-major (`pattern` is
    /// then empty).
    spread: Option<Vec<f64>>,
    /// Whether the heights were of the second order (`Filtered::reference`).
    second_order: bool,
    /// The object's size S (`SIZE_OF_GYRATION` × radius of gyration).
    size: f64,
}

/// The mesh's mean edge length (each interior edge counted from both sides).
fn mean_edge(mesh: &Mesh, p: &[[f64; 3]]) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for t in mesh.welded.iter() {
        for k in 0..3 {
            sum += norm(sub(p[t[k] as usize], p[t[(k + 1) % 3] as usize]));
            count += 1;
        }
    }
    sum / count.max(1) as f64
}

/// Section 2's frame, the heat filter, the regions and the correlations; `warm` carries an
/// embedding's last round to the next (`Flavor::warm`).
fn measure(
    mesh: &Mesh,
    p: &[[f64; 3]],
    ks: &KeySchedule,
    (sp, fl): (&SurfaceParams, &Flavor),
    bits: usize,
    orient: Option<&Frame>,
    warm: Option<&mut Option<Warm>>,
) -> Result<Measure> {
    let f = filtered_in(mesh, p, (sp, fl), None, warm)?;
    let frame = orient.map_or(f.frame, |r| f.frame.oriented_like(r));
    correlate(mesh, p, &f, &frame, ks, sp, bits)
}

/// An `Analysis` kept between the readings of a plan, with the two parameters it depends on.
struct SharedFilter {
    wavelength: f64,
    filter: f64,
    flavor: Flavor,
    analysis: Analysis,
}

/// Meshes with at least this many vertices in use are analysed on their [`Proxy`]
/// (issue 24). Measured on the bunny subdivided 3 times (2.23M vertices, binary PLY, before
/// the proxy): one round of the embedding loop took 36-44 s, 95 % of it the heat filter,
/// whose conjugate gradients need more iterations the finer the mesh; embedding 149 s,
/// detection 60 s, against 2.6 s for pymeshlab's load and save of the same file. At 500k
/// vertices a cell of the bunny's proxy holds about 5 of them; below, the mesh is analysed
/// as it is (every bundled mesh, 2.9k-50k vertices, and the bench are unchanged).
pub const PROXY_MIN_VERTICES: usize = 500_000;

/// The proxy's cell in wavelengths of the patterns: a quarter (0.00375 of the size S at
/// level 0; 91.6k cells on the bunny subdivided twice), finer than the shared meshes' own
/// vertices (the bunny's mean edge is 0.0057 S), on which the method reads after
/// simplification to a tenth. Measured on the bunny subdivided twice (557k vertices, 1 key,
/// 96 carriers, CLI wall seconds, with an earlier loop that kept the original's cells; the
/// weakest bit's ratio on detection's own proxy / on the mesh itself, e = the margin): a sixth
/// of a wavelength (189k cells) embedded in 10.0 s and detected in 4.5 s, 2.41 / 2.35; a
/// quarter 5.2 s, 2.7 s, 2.25 / 2.08; a third 3.8 s, 2.2 s, 2.23 / 2.20; the mesh itself (no
/// proxy) 15.8 s, 8.6 s, 2.70. The loop now cuts detection's cells every round and reaches
/// the margin on them (2.70-2.72).
const PROXY_CELL_WAVELENGTHS: f64 = 0.25;

/// The grid of a mesh's proxy (its frame and cell), or `None` for a mesh analysed as it is.
fn proxy_grid(mesh: &Mesh, p: &[[f64; 3]], sp: &SurfaceParams) -> Result<Option<Grid>> {
    if !proxied(mesh) {
        return Ok(None);
    }
    let (frame, moments, _) = crate::align::frame_and_moments(mesh, p)?;
    let size = size_of(&moments)?;
    let cell = PROXY_CELL_WAVELENGTHS * sp.wavelength * size;
    Ok(Some(Grid { frame, size, cell }))
}

/// Whether `mesh` is analysed on its proxy ([`PROXY_MIN_VERTICES`] vertices in use or more).
fn proxied(mesh: &Mesh) -> bool {
    mesh.in_use.iter().filter(|&&u| u).count() >= PROXY_MIN_VERTICES
}

/// The mesh's own frame and size S, and the proxy's cell. The analysis of the proxy keeps
/// the mesh's frame and size rather than the proxy's own: after strong noise on a dense mesh
/// (the bunny subdivided 3 times, noise 0.3 % of the mean distance, about an edge) the
/// proxy's triangles, cut from the noisy positions, fold, and their moments turned the frame
/// enough that neither a proxied nor an unproxied mark was found; with the mesh's frame both
/// are (weakest bit 1.20 and 1.13), as they are read without the proxy.
#[derive(Clone, Copy)]
struct Grid {
    frame: Frame,
    size: f64,
    cell: f64,
}

/// The positions and used vertices a reading works on: the mesh's own or its proxy's.
#[derive(Clone, Copy)]
pub(crate) struct Surface<'s> {
    pub(crate) positions: &'s [[f64; 3]],
    pub(crate) in_use: &'s [bool],
}

impl<'s> Surface<'s> {
    fn of(mesh: &'s Mesh) -> Surface<'s> {
        Surface {
            positions: mesh.positions(),
            in_use: &mesh.in_use,
        }
    }
}

/// What detection reads a mesh by: the filtered surface of the mesh, or of its proxy (with
/// the proxy's positions and used vertices) when the mesh is scan-sized.
pub(crate) struct Analysis {
    proxy: Option<(Vec<[f64; 3]>, Vec<bool>)>,
    pub(crate) filtered: Filtered,
}

impl Analysis {
    pub(crate) fn new(mesh: &Mesh, sp: &SurfaceParams, fl: &Flavor) -> Result<Analysis> {
        let p = mesh.positions();
        match proxy_grid(mesh, p, sp)? {
            None => Ok(Analysis {
                proxy: None,
                filtered: filtered_in(mesh, p, (sp, fl), None, None)?,
            }),
            Some(grid) => Analysis::proxied(mesh, p, &grid, (sp, fl)),
        }
    }

    /// The analysis in a given frame and size S instead of the mesh's own: where the
    /// synchronisation (`super::surface_sync`) puts the original's frame and size on a
    /// cropped copy, whose own moments moved with the cut.
    pub(crate) fn in_frame(
        mesh: &Mesh,
        sp: &SurfaceParams,
        fl: &Flavor,
        frame: Frame,
        size: f64,
    ) -> Result<Analysis> {
        let p = mesh.positions();
        let cell = PROXY_CELL_WAVELENGTHS * sp.wavelength * size;
        let grid = Grid { frame, size, cell };
        if proxied(mesh) {
            return Analysis::proxied(mesh, p, &grid, (sp, fl));
        }
        Ok(Analysis {
            proxy: None,
            filtered: filtered_in(mesh, p, (sp, fl), Some(&grid), None)?,
        })
    }

    /// The analysis of the proxy of `mesh` with its vertices at `p` on `grid`.
    fn proxied(
        mesh: &Mesh,
        p: &[[f64; 3]],
        grid: &Grid,
        (sp, fl): (&SurfaceParams, &Flavor),
    ) -> Result<Analysis> {
        let proxy = Proxy::new(mesh, p, &grid.frame, grid.cell);
        let pm = Mesh::new(&proxy.positions, &proxy.triangles)?;
        let filtered = filtered_in(&pm, &proxy.positions, (sp, fl), Some(grid), None)?;
        let in_use = pm.in_use.to_vec();
        drop(pm);
        Ok(Analysis {
            proxy: Some((proxy.positions, in_use)),
            filtered,
        })
    }

    /// The surface read: `mesh`'s own (at the positions analysed) or the proxy's.
    pub(crate) fn surface<'s>(&'s self, mesh: &'s Mesh) -> Surface<'s> {
        match &self.proxy {
            None => Surface::of(mesh),
            Some((positions, in_use)) => Surface { positions, in_use },
        }
    }
}

/// What `measure` computes before the frame's orientation matters: the frame by the sign
/// rule, the size S, the patterns' frequency, the heat-filtered positions, their outward
/// normals and the lumped mass. Detection reuses it for every orientation it tries.
pub(crate) struct Filtered {
    pub(crate) frame: Frame,
    pub(crate) size: f64,
    pub(crate) omega: f64,
    pub(crate) positions: Vec<[f64; 3]>,
    pub(crate) normal: Vec<[f64; 3]>,
    pub(crate) mass: Vec<f64>,
    /// `Flavor::second_order_below`: the second pass's reference x̄ + F(x - x̄) that the
    /// heights are taken over instead of x̄; `None` for first-order heights.
    reference: Option<Vec<[f64; 3]>>,
    /// The flavour analysed for, which the readings of this analysis follow.
    pub(crate) flavor: Flavor,
}

/// The mesh's own analysis (its frame and size S).
#[cfg(test)]
fn filtered(mesh: &Mesh, p: &[[f64; 3]], sp: &SurfaceParams) -> Result<Filtered> {
    filtered_in(mesh, p, (sp, &Flavor::REGIONS), None, None)
}

/// An embedding round's heat filter, kept for the next round's to start from
/// (`Flavor::warm`): the positions, the first pass's input and result, the second pass's
/// input and result (uncentred), at filter parameter `t`.
pub(crate) struct Warm {
    t: f64,
    x: [Vec<f64>; 3],
    fx: [Vec<f64>; 3],
    r: [Vec<f64>; 3],
    fr: [Vec<f64>; 3],
}

/// [`filtered`] in a given frame and size S (a proxy's analysis, in its mesh's: [`Grid`]; a
/// synchronised reading, in the original's), else the mesh's own. `warm`: the last round's
/// filter to start from, replaced by this one's (`Flavor::warm`; `None` starts cold).
fn filtered_in(
    mesh: &Mesh,
    p: &[[f64; 3]],
    (sp, fl): (&SurfaceParams, &Flavor),
    given: Option<&Grid>,
    warm: Option<&mut Option<Warm>>,
) -> Result<Filtered> {
    let (own, moments, part_signs) = crate::align::frame_and_moments(mesh, p)?;
    let geo = Geometry::new(mesh, p);
    // The size that sets the wavelength and the margin: the radius of gyration of the solid,
    // √(trace of the central second moments / volume) (of the surface, for a sheet). Not
    // √area: noise and quantisation roughen the surface and add area (enough on horse to
    // shift the pattern's phase by radians at the far end of the body and erase the
    // correlation), where the moments of the solid stay put.
    let (frame, scale) = match given {
        Some(g) => (g.frame, g.size),
        None => (own, size_of(&moments)?),
    };
    let omega = 2.0 * std::f64::consts::PI / (sp.wavelength * scale);
    // Second order, unless the mesh is too coarse for it (then first order at t ω² = 1, the
    // `surface` method's filter): on a coarse mesh the second pass keeps too little of the
    // mark for the embedding to settle.
    let second = fl
        .second_order_below
        .is_some_and(|e| mean_edge(mesh, p) <= e * sp.wavelength * scale);
    let t = if fl.second_order_below.is_some() && !second {
        1.0
    } else {
        sp.filter
    } / (omega * omega);
    // Filtered about the frame's centre (the filter keeps constants exactly): the solver's
    // tolerance is relative to the right-hand side, and a mesh far from the origin would
    // otherwise get an absolute error of the order of its offset times that tolerance.
    let c = frame.centre;
    let x: [Vec<f64>; 3] = std::array::from_fn(|d| p.iter().map(|q| q[d] - c[d]).collect());
    // The last round's solutions, moved by what the filter keeps of the change since: the
    // change is mostly the mark's, at ω, of which the filter keeps 1 / (1 + t ω²).
    let last = match &warm {
        Some(w) => w
            .as_ref()
            .filter(|w| (w.t / t - 1.0).abs() < 1e-2 && w.x[0].len() == p.len()),
        None => None,
    };
    let kappa = 1.0 / (1.0 + t * omega * omega);
    let guess =
        |prev: &[Vec<f64>; 3], fprev: &[Vec<f64>; 3], now: &[Vec<f64>; 3], shift: [f64; 3]| {
            std::array::from_fn::<Vec<f64>, 3, _>(|d| {
                (0..p.len())
                    .map(|i| fprev[d][i] - shift[d] + kappa * (now[d][i] - prev[d][i]))
                    .collect()
            })
        };
    let xu: Option<[Vec<f64>; 3]> = warm
        .is_some()
        .then(|| std::array::from_fn(|d| p.iter().map(|q| q[d]).collect()));
    let ([x0, x1], x2) = match (last, &xu) {
        (Some(w), Some(xu)) => {
            let g = guess(&w.x, &w.fx, xu, c);
            let ([x0, x1], [x2]) = rayon::join(
                || geo.filter_many_from(t, [&x[0], &x[1]], [&g[0], &g[1]]),
                || geo.filter_many_from(t, [&x[2]], [&g[2]]),
            );
            ([x0, x1], x2)
        }
        _ => rayon::join(
            || geo.filter_many(t, [&x[0], &x[1]]),
            || geo.filter(t, &x[2]),
        ),
    };
    // The second pass: the filter of what the first removed, x - x̄, added back to x̄.
    let reference = if second {
        let r: [Vec<f64>; 3] = [
            x[0].iter().zip(&x0).map(|(a, b)| a - b).collect(),
            x[1].iter().zip(&x1).map(|(a, b)| a - b).collect(),
            x[2].iter().zip(&x2).map(|(a, b)| a - b).collect(),
        ];
        let ([r0, r1], [r2]) = match last {
            Some(w) => {
                let g = guess(&w.r, &w.fr, &r, [0.0; 3]);
                rayon::join(
                    || geo.filter_many_from(t, [&r[0], &r[1]], [&g[0], &g[1]]),
                    || geo.filter_many_from(t, [&r[2]], [&g[2]]),
                )
            }
            None => rayon::join(
                || geo.filter_many(t, [&r[0], &r[1]]),
                || geo.filter_many(t, [&r[2]]),
            ),
        };
        let rc = [r0, r1, r2];
        if let (Some(w), Some(xu)) = (warm, xu) {
            let fx = std::array::from_fn(|d| [&x0, &x1, &x2][d].iter().map(|v| v + c[d]).collect());
            *w = Some(Warm {
                t,
                x: xu,
                fx,
                r,
                fr: rc.clone(),
            });
        }
        Some(
            (0..p.len())
                .map(|i| [0, 1, 2].map(|d| [&x0, &x1, &x2][d][i] + rc[d][i] + c[d]))
                .collect::<Vec<[f64; 3]>>(),
        )
    } else {
        None
    };
    drop(x);
    let coords = [x0, x1, x2];
    let filtered: Vec<[f64; 3]> = (0..p.len())
        .map(|i| [0, 1, 2].map(|d| coords[d][i] + c[d]))
        .collect();
    // Outward: each part's orientation sign from the moments (an inside-out part, such as
    // horse wound inward, reads the same as wound outward).
    let mut normal = vec![[0.0; 3]; p.len()];
    for (t, &part) in mesh.welded.iter().zip(mesh.face_part.iter()) {
        let sign = part_signs[part as usize];
        let q = t.map(|i| filtered[i as usize]);
        let a = cross(sub(q[1], q[0]), sub(q[2], q[0]));
        for &v in t {
            for d in 0..3 {
                normal[v as usize][d] += sign * a[d];
            }
        }
    }
    for n in &mut normal {
        let l = norm(*n);
        *n = if l > 0.0 { n.map(|x| x / l) } else { [0.0; 3] };
    }
    Ok(Filtered {
        frame,
        size: scale,
        omega,
        positions: filtered,
        normal,
        mass: geo.mass,
        reference,
        flavor: *fl,
    })
}

/// What a reading in one frame has before any pattern, and so before any key: the region,
/// the filtered position in the frame and the height of every vertex.
/// With `Flavor::spread`, `region` is 0 at every used vertex (every bit is read over the
/// whole surface) and `u32::MAX` elsewhere.
pub(crate) struct Setting {
    pub(crate) region: Vec<u32>,
    pub(crate) local: Vec<[f64; 3]>,
    pub(crate) height: Vec<f64>,
    spread: bool,
}

pub(crate) fn setting(
    in_use: &[bool],
    p: &[[f64; 3]],
    f: &Filtered,
    frame: &Frame,
    bits: usize,
) -> Setting {
    let (filtered, normal) = (&f.positions, &f.normal);
    // Regions and patterns are placed by the filtered positions: noise or quantisation of
    // the order of the pattern's wavelength would otherwise scramble the pattern's value at
    // each vertex (measured on horse: noise 0.3 % and 8-bit quantisation took 59 % and 96 %
    // of the correlation with it), and the filtered surface hardly moves under them.
    let spread = f.flavor.spread;
    let region = if spread {
        in_use
            .iter()
            .map(|&u| if u { 0 } else { u32::MAX })
            .collect()
    } else {
        regions(in_use, frame, filtered, &f.mass, bits)
    };
    let local = filtered.iter().map(|&x| frame.to_local(x)).collect();
    let reference = f.reference.as_deref().unwrap_or(filtered);
    let height = (0..p.len())
        .map(|v| dot(sub(p[v], reference[v]), normal[v]))
        .collect();
    Setting {
        region,
        local,
        height,
        spread,
    }
}

/// g_region(x) at each vertex for one set of waves per region (0 off the regions).
fn pattern(s: &Setting, waves: &[Vec<([f64; 3], f64)>], omega: f64) -> Vec<f64> {
    pattern_with(s, waves, omega, f64::cos)
}

/// `pattern` with the cosine `cos`.
fn pattern_with(
    s: &Setting,
    waves: &[Vec<([f64; 3], f64)>],
    omega: f64,
    cos: impl Fn(f64) -> f64 + Sync,
) -> Vec<f64> {
    (0..s.region.len())
        .into_par_iter()
        .map(|v| {
            let r = s.region[v];
            if r == u32::MAX {
                return 0.0;
            }
            pattern_at(&waves[r as usize], omega, s.local[v], &cos)
        })
        .collect()
}

/// g(u) = √(2 / W) Σ cos(ω d · u + φ) over one pattern's W waves, at a point u of the frame.
fn pattern_at(waves: &[([f64; 3], f64)], omega: f64, u: [f64; 3], cos: impl Fn(f64) -> f64) -> f64 {
    let amp = (2.0 / waves.len() as f64).sqrt();
    amp * waves
        .iter()
        .map(|(d, phase)| cos(omega * dot(*d, u) + phase))
        .sum::<f64>()
}

/// The Taylor coefficients (-1)^n / (2n)! of cos, n = 0..=12.
const COS_TAYLOR: [f64; 13] = {
    let mut c = [0.0f64; 13];
    let mut f = 1.0;
    let mut n = 0;
    while n < 13 {
        if n > 0 {
            f *= -(((2 * n - 1) * (2 * n)) as f64);
        }
        c[n] = 1.0 / f;
        n += 1;
    }
    c
};

/// cos x to 2e-13 for |x| up to 1000 (the patterns' phases reach a few hundred radians),
/// branch- and call-free so that it vectorises: the decoys' 16 patterns per reading with the
/// library's cosine more than doubled the CPU time of a detection (bunny, 35k vertices, 16
/// check bits: 0.13 s to 0.33 s). The decoys use it (they need the law of the key's patterns,
/// not their values), and so do the moves of a proxied mesh's vertices (2.2M vertices, 8
/// waves each: half of a moving round's 0.4-0.7 s was the library's cosine), which estimate
/// the pattern off the proxy anyway; the key's pattern on the surface read keeps the
/// library's.
fn fast_cos(x: f64) -> f64 {
    use std::f64::consts::TAU;
    // x - 2π k to [-π, π] (k rounded by the 1.5 · 2^52 trick: `round` is a library call on
    // the baseline x86-64 target); then the Taylor series to r^24 / 24!, which errs by at
    // most π^26 / 26! = 2e-14 there.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let k = (x * (1.0 / TAU) + SHIFT) - SHIFT;
    let r = x - TAU * k;
    let z = r * r;
    COS_TAYLOR.iter().rev().fold(0.0, |acc, &c| acc * z + c)
}

/// `Flavor::spread`: every bit's pattern g_j at every used vertex, vertex-major (0 at the
/// others). With one wave per pattern the phases of a vertex's row come first and then the
/// cosines over the row, a loop the compiler vectorises, with `fast_cos` (2e-13, far below
/// any reading's margin) whatever `cos` is: M library cosines per vertex were most of a
/// reading's time.
fn spread_patterns(
    s: &Setting,
    waves: &[Vec<([f64; 3], f64)>],
    omega: f64,
    cos: impl Fn(f64) -> f64 + Sync,
) -> Vec<f64> {
    let bits = waves.len();
    let mut g = vec![0.0; s.region.len() * bits];
    let single = waves.iter().all(|w| w.len() == 1);
    g.par_chunks_mut(bits.max(1))
        .enumerate()
        .for_each(|(v, row)| {
            if s.region[v] == u32::MAX {
                return;
            }
            let u = s.local[v];
            if single {
                for (x, w) in row.iter_mut().zip(waves) {
                    let (d, phase) = w[0];
                    *x = omega * dot(d, u) + phase;
                }
                for x in row.iter_mut() {
                    *x = std::f64::consts::SQRT_2 * fast_cos(*x);
                }
                return;
            }
            for (x, w) in row.iter_mut().zip(waves) {
                *x = pattern_at(w, omega, u, &cos);
            }
        });
    g
}

/// `Flavor::spread`: C_j = ⟨g_j, h⟩_M / ⟨g_j, g_j⟩_M over the whole surface, from
/// `spread_patterns`.
fn spread_correlations(s: &Setting, g: &[f64], mass: &[f64], bits: usize) -> Vec<f64> {
    let mut num = vec![0.0; bits];
    let mut den = vec![0.0; bits];
    for v in 0..s.region.len() {
        if s.region[v] == u32::MAX {
            continue;
        }
        let (m, h) = (mass[v], s.height[v]);
        let row = &g[v * bits..(v + 1) * bits];
        for j in 0..bits {
            num[j] += m * row[j] * h;
            den[j] += m * row[j] * row[j];
        }
    }
    num.iter()
        .zip(&den)
        .map(|(&a, &b)| if b > 0.0 { a / b } else { 0.0 })
        .collect()
}

/// C_j of the patterns `waves` in the setting's flavour: per region, or each over the
/// whole surface.
fn correlations_of(
    s: &Setting,
    waves: &[Vec<([f64; 3], f64)>],
    omega: f64,
    mass: &[f64],
    cos: impl Fn(f64) -> f64 + Sync,
) -> Vec<f64> {
    let bits = waves.len();
    if s.spread {
        return spread_correlations(s, &spread_patterns(s, waves, omega, cos), mass, bits);
    }
    correlations(s, &pattern_with(s, waves, omega, cos), mass, bits)
}

/// C_j = ⟨g_j, h⟩_M / ⟨g_j, g_j⟩_M per region (0 for a region without pattern).
fn correlations(s: &Setting, pattern: &[f64], mass: &[f64], bits: usize) -> Vec<f64> {
    let mut num = vec![0.0; bits];
    let mut den = vec![0.0; bits];
    for v in 0..s.region.len() {
        let r = s.region[v];
        if r == u32::MAX {
            continue;
        }
        let m = mass[v];
        num[r as usize] += m * pattern[v] * s.height[v];
        den[r as usize] += m * pattern[v] * pattern[v];
    }
    num.iter()
        .zip(&den)
        .map(|(&a, &b)| if b > 0.0 { a / b } else { 0.0 })
        .collect()
}

/// The regions and the correlations C_j in `frame` (the sign rule's, or an orientation of it).
fn correlate(
    mesh: &Mesh,
    p: &[[f64; 3]],
    f: &Filtered,
    frame: &Frame,
    ks: &KeySchedule,
    sp: &SurfaceParams,
    bits: usize,
) -> Result<Measure> {
    let s = setting(&mesh.in_use, p, f, frame, bits);
    let waves = key_waves(ks, bits, &f.flavor);
    let (pattern, spread) = if s.spread {
        (vec![], Some(spread_patterns(&s, &waves, f.omega, f64::cos)))
    } else {
        (pattern(&s, &waves, f.omega), None)
    };
    // The margin is a distance in units of the object's size S, like the MRMS that measures
    // the distortion.
    let unit = sp.margin * f.size;
    let value: Vec<f64> = match &spread {
        Some(g) => spread_correlations(&s, g, &f.mass, bits),
        None => correlations(&s, &pattern, &f.mass, bits),
    }
    .iter()
    .map(|&c| c / unit)
    .collect();
    // Finite coordinates can still overflow in the products above (a mesh spanning 1e300):
    // no value may reach embedding's moves or a caller as NaN.
    if !value.iter().all(|v| v.is_finite()) {
        return Err(Error::Degenerate);
    }
    Ok(Measure {
        value,
        region: s.region,
        pattern,
        normal: f.normal.clone(),
        spread,
        second_order: f.reference.is_some(),
        size: f.size,
    })
}

/// The key's patterns: bit j's `Flavor::waves` waves. Spread over the whole surface with one
/// wave each, two bits whose wavevectors nearly coincide (or are nearly opposite: the same
/// wave up to its phase) are one pattern, so that a payload giving them opposite signs cannot
/// be embedded (the bunny with the key "key only": 4 payloads of 8 refused, a bit short after
/// 16 rounds). So bit j's wave is the first of its key stream's candidates at least
/// `MIN_SEPARATION` from every earlier bit's direction and its opposite (0.06 % of the
/// sphere each way; with 96 bits, a redraw for about one bit in sixteen). With it, the same
/// key embeds all 8 payloads, in 3-4 rounds.
pub(crate) fn key_waves(ks: &KeySchedule, bits: usize, fl: &Flavor) -> Vec<Vec<([f64; 3], f64)>> {
    if !(fl.spread && fl.waves == 1) {
        return (0..bits).map(|j| ks.surface_waves(j, fl.waves)).collect();
    }
    let cos_min = MIN_SEPARATION.cos();
    let mut out: Vec<Vec<([f64; 3], f64)>> = Vec::with_capacity(bits);
    for j in 0..bits {
        let candidates = ks.surface_waves(j, SEPARATION_CANDIDATES);
        // The closest earlier direction's |cos|, for each candidate.
        let nearest = |d: [f64; 3]| {
            out.iter()
                .map(|w| dot(w[0].0, d).abs())
                .fold(0.0f64, f64::max)
        };
        let pick = candidates
            .iter()
            .find(|w| nearest(w.0) < cos_min)
            .copied()
            .unwrap_or_else(|| {
                *candidates
                    .iter()
                    .min_by(|a, b| nearest(a.0).total_cmp(&nearest(b.0)))
                    .expect("candidates")
            });
        out.push(vec![pick]);
    }
    out
}

/// Smallest angle (rad) between two spread bits' wave directions (`key_waves`): twice the
/// wavelength over the object's size (0.015 S), so that two waves decorrelate across half of
/// the object, as a 50 % crop leaves it.
const MIN_SEPARATION: f64 = 0.05;

/// Candidates of a bit's key stream `key_waves` draws from: all of them fail with
/// probability below 1e-15 at 256 bits.
const SEPARATION_CANDIDATES: usize = 32;

/// Decoy patterns per region, for the detection score: D = 16 puts each region's z² under
/// F(1, 16) on a mesh without this key's mark, whose tail (P(F ≥ 10) = 0.006) is close enough
/// to χ²₁'s (0.0016) for the score to separate, at 17 pattern evaluations per reading
/// instead of 1 (the decoys do not depend on the key: `detect_many` evaluates them once).
pub const DECOYS: usize = 16;

/// The waves of decoy `d`: one public pattern per region, from a fixed seed instead of the
/// key, of the same law (wavelength, amplitude, random directions and phases) as a key's.
fn decoy_waves(d: usize, bits: usize, fl: &Flavor) -> Vec<Vec<([f64; 3], f64)>> {
    let mut seed = b"spectralmark surface decoy ".to_vec();
    seed.extend((d as u64).to_le_bytes());
    key_waves(&KeySchedule::new(&seed), bits, fl)
}

/// The key-independent part of a detection in one frame: the setting and, computed on first
/// need (`Reading::decoy_power`), each region's mean square correlation with the decoys,
/// mean_d C_{j,d}², the null variance of C_j. No verdict depends on the decoys (only the check
/// value decides), so a reading whose check fails while key-only detection goes through its
/// plan never evaluates them (`Common::score_negatives`): they were 60-70 % of a negative's
/// time.
pub(crate) struct Reading {
    setting: Setting,
    bits: usize,
    decoy_power: std::cell::OnceCell<Vec<f64>>,
    quick_power: std::cell::OnceCell<f64>,
}

pub(crate) fn reading(surface: Surface, f: &Filtered, frame: &Frame, bits: usize) -> Reading {
    Reading {
        setting: setting(surface.in_use, surface.positions, f, frame, bits),
        bits,
        decoy_power: std::cell::OnceCell::new(),
        quick_power: std::cell::OnceCell::new(),
    }
}

/// Public waves of the quick score (`Reading::quick_power`): a sixteenth of the decoys'
/// evaluations in the regions' layout (one pattern per region), as many in the spread one.
const QUICK_DECOYS: usize = 8;

impl Reading {
    /// mean_d C_{j,d}² of each region, on `f` (the analysis the setting was made on).
    fn decoy_power(&self, f: &Filtered) -> &[f64] {
        self.decoy_power
            .get_or_init(|| decoy_power_of(&self.setting, f, self.bits))
    }

    /// The null variance of C_j pooled over the bits, from one public pattern per region
    /// (the first decoy's) or `QUICK_DECOYS` plane waves of the spread layout: what ranks
    /// the readings a key-only detection did not score (`quick_score`).
    fn quick_power(&self, f: &Filtered) -> f64 {
        *self.quick_power.get_or_init(|| {
            let fl = &f.flavor;
            let c = if fl.spread {
                correlations_of(
                    &self.setting,
                    &decoy_waves(0, QUICK_DECOYS, fl),
                    f.omega,
                    &f.mass,
                    fast_cos,
                )
            } else {
                correlations_of(
                    &self.setting,
                    &decoy_waves(0, self.bits, fl),
                    f.omega,
                    &f.mass,
                    fast_cos,
                )
            };
            c.iter().map(|c| c * c).sum::<f64>() / c.len().max(1) as f64
        })
    }
}

/// Σ_j C_j² over M times the pooled null variance (`Reading::quick_power`): about 1 without
/// this key's mark in this layout, far above with it; a ranking for best guesses, not a
/// calibrated score.
fn quick_score(c: &[f64], q: f64) -> f64 {
    let s = c.iter().map(|c| c * c).sum::<f64>() / c.len().max(1) as f64;
    if q > 0.0 && s.is_finite() { s / q } else { 0.0 }
}

fn decoy_power_of(setting: &Setting, f: &Filtered, bits: usize) -> Vec<f64> {
    let fl = &f.flavor;
    if fl.spread && fl.pooled_decoys > 0 {
        // Every bit's pattern is one plane wave over the same surface, so the null variance
        // is the same for all bits: k public waves in all estimate it, instead of `DECOYS`
        // per bit (M × 16 patterns per reading).
        let k = fl.pooled_decoys;
        let c = correlations_of(setting, &decoy_waves(0, k, fl), f.omega, &f.mass, fast_cos);
        let q = c.iter().map(|c| c * c).sum::<f64>() / k as f64;
        return vec![q; bits];
    }
    // Decoys in parallel (each pattern is itself parallel over the vertices); summed in decoy
    // order, so the score does not depend on the thread count.
    let decoys: Vec<Vec<f64>> = (0..DECOYS)
        .into_par_iter()
        .map(|d| {
            correlations_of(
                setting,
                &decoy_waves(d, bits, fl),
                f.omega,
                &f.mass,
                fast_cos,
            )
        })
        .collect();
    (0..bits)
        .map(|j| decoys.iter().map(|c| c[j] * c[j]).sum::<f64>() / DECOYS as f64)
        .collect()
}

/// S = Σ_j z_j², z_j = C_j / √(mean_d C_{j,d}²): each region's correlation with the key's
/// pattern in units of its correlation with patterns that are not the key's. The unit is the
/// region's own: how strongly the surface's heights correlate with any pattern of the
/// wavelength varies from region to region and mesh to mesh, and the decoys measure it where
/// the key's C_j is read. Without this key's mark, z_j² is F(1, D) (`verdict::decoy_tail`).
fn decoy_score(c: &[f64], decoy_power: &[f64]) -> f64 {
    c.iter()
        .zip(decoy_power)
        .map(|(&c, &q)| if q > 0.0 { c * c / q } else { 0.0 })
        .sum()
}

/// Soft ratio of a value in margin units: e^value (bit = ratio > 1; 1 ± the margin gives
/// e^±1), the form the other methods report.
fn ratio(value: f64) -> f64 {
    value.clamp(-700.0, 700.0).exp()
}

/// Embeds the (scrambled) `carried` bits.
pub(crate) fn embed(
    mesh: &Mesh,
    ks: &KeySchedule,
    carried: &[bool],
    (sp, fl): (&SurfaceParams, &Flavor),
    ctl: &Control,
    shared: &mut Shared,
) -> Result<Embedding> {
    let bits = carried.len();
    let mut current = mesh.positions().to_vec();
    // The filter keeps t ω² / (1 + t ω²) of a wave at the patterns' frequency (the second
    // order its square): moving by the inverse reaches the target in one round on a flat
    // surface.
    // Per bit, the gain is then corrected by what the last step achieved (a secant step): on
    // creased or thin parts the heights respond less than on a flat surface.
    let mut gain = if fl.second_order_below.is_some() {
        vec![((1.0 + sp.filter) / sp.filter).powi(2); bits]
    } else {
        vec![1.0 + 1.0 / sp.filter; bits]
    };
    let mut warm: Option<Warm> = None;
    let mut last: Option<(Vec<f64>, Vec<f64>)> = None; // (values, intended changes)
    let mut best: Option<(f64, Vec<[f64; 3]>, Vec<f64>, usize, bool)> = None;
    // The perceptual masking gain, from the original surface (issue 22); None when off, so
    // that the moves are exactly those without masking.
    let mut mask: Option<Masking> = None;
    // A scan-sized mesh is measured on its proxy, cut every round from the current positions
    // as detection will cut it from the output (so that the loop's reading is detection's,
    // as on a mesh read as it is), and moved vertex by vertex along the pattern of its cell's
    // region at the vertex's own position.
    let proxied = proxied(mesh);
    let waves = key_waves(ks, bits, fl);
    // Every round reads in the frame the sign rule gives the current positions, as blind
    // detection will: where the mark itself tips a nearly symmetric object's weak third
    // moment, the loop settles in the tipped orientation, so that even raw mode (no
    // candidates, issue 27) reads the unattacked output.
    for round in 0..=sp.max_iterations {
        ctl.begin(Stage::Patches, round, 1)?;
        // Round 0 reads the mesh's own positions, whose frame the mesh keeps once computed.
        let at: &[[f64; 3]] = if round == 0 {
            mesh.positions()
        } else {
            &current
        };
        let grid = match proxied {
            true => proxy_grid(mesh, at, sp)?,
            false => None,
        };
        let (m, edge, on_proxy) = match grid {
            Some(grid) => {
                let px = Proxy::new(mesh, at, &grid.frame, grid.cell);
                let pm = Mesh::new(&px.positions, &px.triangles)?;
                let f = filtered_in(&pm, &px.positions, (sp, fl), Some(&grid), None)?;
                let m = correlate(&pm, &px.positions, &f, &f.frame, ks, sp, bits)?;
                if round == 0 && sp.masking != 0.0 {
                    mask = Some(masking_gain(&pm, &px.positions, m.size, sp));
                }
                let edge = mean_edge(&pm, &px.positions);
                let in_use = pm.in_use.to_vec();
                drop(pm);
                (m, edge, Some((px, f, in_use)))
            }
            None => {
                let m = measure(
                    mesh,
                    at,
                    ks,
                    (sp, fl),
                    bits,
                    None,
                    fl.warm.then_some(&mut warm),
                )?;
                if round == 0 && sp.masking != 0.0 {
                    mask = Some(masking_gain(mesh, at, m.size, sp));
                }
                (m, mean_edge(mesh, at), None)
            }
        };
        ctl.step()?;
        if round == 0 && fl.second_order_below.is_some() && !m.second_order {
            // The analysis fell back to the first order at t ω² = 1 (a coarse mesh): its gain.
            gain = vec![2.0; bits];
        }
        if round == 0 && too_coarse(sp.wavelength, m.size, edge) {
            // The heat filter passes next to nothing of a wave shorter than the edges, so the
            // moves that would carry it grow without bound and the loop cannot converge
            // (spot, cow: 0.85 edges at the default, 2-3 bits of 64 never settle).
            return Err(Error::InvalidParameter(if fl.spread {
                "the mesh is too coarse for the surface-sync method's wavelength (its mean edge is too long for the waves); a finer (subdivided) mesh carries it, or the surface method, whose defaults try longer wavelengths"
            } else {
                "the mesh is too coarse for the surface method's wavelength (its mean edge is too long for the pattern); a longer wavelength (the defaults try the longer ones of their ladder in turn) or a finer mesh carries it"
            }));
        }
        // A bit is done at 99 % of its margin (the next round's filter and frame move a
        // little with the vertices).
        let signed: Vec<f64> = m
            .value
            .iter()
            .zip(carried)
            .map(|(&v, &b)| if b { v } else { -v })
            .collect();
        let ok: Vec<bool> = signed.iter().map(|&s| s >= 0.99).collect();
        let all = ok.iter().all(|&x| x);
        if round > 0 {
            let least = signed.iter().copied().fold(f64::INFINITY, f64::min);
            if best.as_ref().is_none_or(|b| (all, least) > (b.4, b.0)) {
                let ratios = m.value.iter().map(|&v| ratio(v)).collect();
                best = Some((least, current.clone(), ratios, round, all));
            }
            if all || round == sp.max_iterations {
                let (least, positions, ratios, iterations, converged) = best.expect("set above");
                if !(least > 0.0) {
                    // The kept round's wrong bits (never a silent wrong answer).
                    let wrong = ratios
                        .iter()
                        .zip(carried)
                        .filter(|&(&r, &b)| (r > 1.0) != b)
                        .count()
                        .max(1);
                    return Err(Error::Unstable { wrong, bits });
                }
                if !positions.iter().flatten().all(|x| x.is_finite()) {
                    return Err(Error::Degenerate);
                }
                // This round analysed the output: detection's analysis of it, to the bit
                // (the grid's frame is the output's, the cells are cut from it), which the
                // read-back check need not compute again (1.5 s at 2.2M vertices).
                if let (true, Some((px, f, in_use))) = (iterations == round, on_proxy) {
                    shared.keep(SharedFilter {
                        wavelength: sp.wavelength,
                        filter: sp.filter,
                        flavor: *fl,
                        analysis: Analysis {
                            proxy: Some((px.positions, in_use)),
                            filtered: f,
                        },
                    });
                }
                let min_margin = ratios
                    .iter()
                    .map(|&r: &f64| r.max(1.0 / r))
                    .fold(f64::INFINITY, f64::min);
                return Ok(Embedding {
                    positions,
                    report: EmbedReport {
                        bits,
                        patches_used: bits,
                        capacity: bits,
                        ratios,
                        min_margin,
                        iterations,
                        converged,
                    },
                });
            }
        }
        if let Some((values, intended)) = &last {
            for j in 0..bits {
                if intended[j] != 0.0 {
                    let achieved = (m.value[j] - values[j]) / intended[j];
                    if achieved > 0.1 {
                        gain[j] = (gain[j] / achieved).clamp(1.0, 10.0);
                    }
                }
            }
        }
        // Aim 2 % beyond the margin, so that the next round's drift rarely leaves a bit short.
        let intended: Vec<f64> = (0..bits)
            .map(|j| {
                if ok[j] {
                    return 0.0;
                }
                let target = if carried[j] { 1.02 } else { -1.02 };
                target - m.value[j]
            })
            .collect();
        let step: Vec<f64> = (0..bits)
            .map(|j| intended[j] * gain[j] * sp.margin * m.size)
            .collect();
        last = Some((m.value.clone(), intended));
        let region_gain = mask.as_ref().map(|w| {
            if fl.spread {
                vec![spread_gain(w); bits]
            } else {
                region_gain(&m, w, bits)
            }
        });
        if let Some((px, f, _)) = &on_proxy {
            let pp = &px.positions;
            // Vertex v of cell c: the pattern at v's filtered position estimated by v's
            // offset from its cell's mean carried to the cell's filtered position (the
            // pattern is evaluated where each vertex is, so the moves are as smooth as the
            // pattern, not constant per cell), along the cell's filtered normal.
            current.par_iter_mut().enumerate().for_each(|(v, x)| {
                let c = px.cell[v];
                if c == u32::MAX {
                    return;
                }
                let c = c as usize;
                let r = m.region[c];
                if r == u32::MAX || (!fl.spread && step[r as usize] == 0.0) {
                    return;
                }
                let u = f
                    .frame
                    .to_local([0, 1, 2].map(|d| x[d] + f.positions[c][d] - pp[c][d]));
                if fl.spread {
                    // Every bit's pattern at the vertex, each by its bit's step.
                    let mut e: f64 = (0..bits)
                        .filter(|&j| step[j] != 0.0)
                        .map(|j| step[j] * pattern_at(&waves[j], f.omega, u, fast_cos))
                        .sum();
                    if let (Some(w), Some(cg)) = (&mask, &region_gain) {
                        e *= cg[0] * w.gain[c];
                    }
                    for d in 0..3 {
                        x[d] += e * m.normal[c][d];
                    }
                    return;
                }
                let g = pattern_at(&waves[r as usize], f.omega, u, fast_cos);
                let mut e = step[r as usize] * g;
                if let (Some(w), Some(cg)) = (&mask, &region_gain) {
                    e *= cg[r as usize] * w.gain[c];
                }
                for d in 0..3 {
                    x[d] += e * m.normal[c][d];
                }
            });
            mesh.sync_welded(&mut current);
            continue;
        }
        if let Some(g) = &m.spread {
            // Every bit's pattern at every vertex, each by its bit's step.
            current.par_iter_mut().enumerate().for_each(|(v, x)| {
                if m.region[v] == u32::MAX {
                    return;
                }
                let row = &g[v * bits..(v + 1) * bits];
                let mut e: f64 = (0..bits).map(|j| step[j] * row[j]).sum();
                if let (Some(w), Some(cg)) = (&mask, &region_gain) {
                    e *= cg[0] * w.gain[v];
                }
                if e != 0.0 {
                    for d in 0..3 {
                        x[d] += e * m.normal[v][d];
                    }
                }
            });
            mesh.sync_welded(&mut current);
            continue;
        }
        for v in 0..current.len() {
            let r = m.region[v];
            if r == u32::MAX || step[r as usize] == 0.0 {
                continue;
            }
            let mut e = step[r as usize] * m.pattern[v];
            if let (Some(w), Some(c)) = (&mask, &region_gain) {
                e *= c[r as usize] * w.gain[v];
            }
            for d in 0..3 {
                current[v][d] += e * m.normal[v][d];
            }
        }
        mesh.sync_welded(&mut current);
    }
    unreachable!("the loop returns at round max_iterations")
}

/// Blind detection: the raw (scrambled) bits, soft ratios and margin; judged by the caller.
#[cfg(test)]
fn detect(
    mesh: &Mesh,
    ks: &KeySchedule,
    bits: usize,
    sp: &SurfaceParams,
    f: &Filtered,
    frame: &Frame,
) -> Result<Detection> {
    read(ks, bits, sp, f, &reading(Surface::of(mesh), f, frame, bits)).map(|r| r.0)
}

/// Blind detection in a reading's frame: the raw (scrambled) bits, soft ratios and margin,
/// and the key's correlations C_j (for the decoy score); judged by the caller.
fn read(
    ks: &KeySchedule,
    bits: usize,
    sp: &SurfaceParams,
    f: &Filtered,
    r: &Reading,
) -> Result<(Detection, Vec<f64>)> {
    let waves = key_waves(ks, bits, &f.flavor);
    let c = correlations_of(&r.setting, &waves, f.omega, &f.mass, f64::cos);
    // As `correlate`: C_j in units of the margin.
    let unit = sp.margin * f.size;
    let value: Vec<f64> = c.iter().map(|&c| c / unit).collect();
    if !value.iter().all(|v| v.is_finite()) {
        return Err(Error::Degenerate);
    }
    let ratios: Vec<f64> = value.iter().map(|&v| ratio(v)).collect();
    let min_margin = ratios
        .iter()
        .map(|&r| r.max(1.0 / r))
        .fold(f64::INFINITY, f64::min);
    let d = Detection::read(
        value.iter().map(|&v| v > 0.0).collect(),
        ratios,
        1.0,
        min_margin,
        bits,
    );
    Ok((d, c))
}

impl SurfaceParams {
    /// One key's detection, judged, over the orientations `first_found` tries; `reading`
    /// gives the key-independent part in a frame (computed or shared).
    fn detect_key(
        &self,
        common: &Common,
        ks: &KeySchedule,
        f: &Filtered,
        mut reading: impl FnMut(&Frame) -> Result<std::rc::Rc<Reading>>,
    ) -> Result<Detection> {
        super::interface::first_found(&f.frame, common, |frame| {
            judged(self, common, ks, f, &*reading(frame)?)
        })
    }
}

/// One reading of `ks`'s mark, unscrambled and judged: the decoy score, S / M in the report,
/// by its modelled tail; only the check value decides (`Model::Tail`). Measured
/// (bench/calibration/surface): 1.0-1.35 on average without this key's mark; 4.8-27 with it
/// at the default wavelength, 1.5-7.2 after noise 0.5 %; but 0.9-1.4 on spot and cow at
/// wavelength 0.03, where the embedding's margin is small next to the surface's own
/// correlation with any pattern of that wavelength.
pub(crate) fn judged(
    sp: &SurfaceParams,
    common: &Common,
    ks: &KeySchedule,
    f: &Filtered,
    r: &Reading,
) -> Result<Detection> {
    let bits = common.bits;
    let (mut d, c) = read(ks, bits, sp, f, r)?;
    d.bits = ks.carried_bits(&d.bits);
    let like = |r: f64| sp.embedded_like(r);
    if !common.score_negatives {
        // The check alone first (the verdict is the same under either model: only the check
        // value decides). A reading it fails gets the quick score in place of the decoys' as
        // its score, p_score 1: not scored.
        let mut unscored = d
            .clone()
            .judged(&Score::of(&d.ratios, like, Model::None), common.check_bits);
        if unscored.verdict != crate::verdict::Verdict::Found {
            unscored.score = quick_score(&c, r.quick_power(f));
            return Ok(unscored);
        }
    }
    let s = decoy_score(&c, r.decoy_power(f));
    if !s.is_finite() {
        return Err(Error::Degenerate);
    }
    let model = Model::Tail {
        score: s / bits as f64,
        p: crate::verdict::decoy_tail(s, bits, crate::verdict::SURFACE_NULL_DF),
    };
    let score = Score::of(&d.ratios, like, model);
    Ok(d.judged(&score, common.check_bits))
}

/// Vertices `bits` regions need (`MIN_REGION_VERTICES` each).
fn required_vertices(bits: usize) -> usize {
    (bits * MIN_REGION_VERTICES).max(4)
}

/// The key, enough vertices for one region per bit, and the memory of the O(n) analysis
/// (`SURFACE_BYTES_PER_VERTEX`).
pub(crate) fn check_surface(mesh: &Mesh, key: &[u8], common: &Common) -> Result<()> {
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    let required = required_vertices(common.bits);
    if mesh.vertex_count() < required {
        return Err(Error::TooFewVertices {
            vertices: mesh.vertex_count(),
            required,
        });
    }
    let (vertices, triangles) = (mesh.vertex_count(), mesh.triangle_count());
    // A proxied mesh keeps only its positions' copies and cells per vertex; the analysis is
    // the proxy's, whose cells number about 70k × area / S² (92k on the bunny), budgeted as
    // `PROXY_MIN_VERTICES` vertices analysed as they are.
    let analysed = if vertices >= PROXY_MIN_VERTICES {
        SURFACE_BYTES_PER_VERTEX
            .saturating_mul(PROXY_MIN_VERTICES as u64)
            .saturating_add(PROXIED_BYTES_PER_VERTEX.saturating_mul(vertices as u64))
    } else {
        SURFACE_BYTES_PER_VERTEX.saturating_mul(vertices as u64)
    };
    common.check_budget(crate::mesh::linear_memory(vertices, triangles).saturating_add(analysed))
}

/// What the analysis of a proxied mesh keeps per vertex of the mesh: the embedding's current,
/// best and output positions (72 bytes), the cell and the clustering's sort keys.
pub const PROXIED_BYTES_PER_VERTEX: u64 = 96;

impl WatermarkMethod for SurfaceParams {
    fn validate(&self, common: &Common) -> Result<()> {
        let bad = Error::InvalidParameter;
        if common.bits == 0 || common.bits > MAX_SURFACE_BITS {
            return Err(bad(
                "bits must be between 1 and 4096 for the surface method",
            ));
        }
        if !(self.max_iterations >= 1 && self.max_iterations <= 100) {
            return Err(bad("max_iterations must be between 1 and 100"));
        }
        if !(self.wavelength >= 1e-3 && self.wavelength <= 1.0) {
            return Err(bad("surface_wavelength must lie in [0.001, 1]"));
        }
        if !(self.filter >= 0.01 && self.filter <= 100.0) {
            return Err(bad("surface_filter must lie in [0.01, 100]"));
        }
        if !(self.margin > 0.0 && self.margin <= 0.01) {
            return Err(bad("surface_margin must lie in (0, 0.01]"));
        }
        if !(self.masking >= 0.0 && self.masking <= 4.0) {
            return Err(bad("surface masking must lie in [0, 4]"));
        }
        Ok(())
    }

    fn embed(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        bits: &[bool],
        ctl: &Control,
    ) -> Result<Embedding> {
        self.embed_shared(common, mesh, key, bits, ctl, &mut Shared::default())
    }

    fn embed_shared(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        bits: &[bool],
        ctl: &Control,
        shared: &mut Shared,
    ) -> Result<Embedding> {
        check_surface(mesh, key, common)?;
        let ks = KeySchedule::new(key);
        embed(
            mesh,
            &ks,
            &ks.carried_bits(bits),
            (self, &Flavor::REGIONS),
            ctl,
            shared,
        )
    }

    fn detect(&self, common: &Common, mesh: &Mesh, key: &[u8], ctl: &Control) -> Result<Detection> {
        self.detect_shared(common, mesh, key, ctl, &mut Shared::default())
    }

    /// The filtered surface depends on the wavelength and the filter only: kept for the
    /// plan's next reading at the same two (issue 24: on a 557k-vertex mesh a mark of 96
    /// carriers was filtered 7 times by the readings before it, once per level and count).
    fn detect_shared(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        ctl: &Control,
        shared: &mut Shared,
    ) -> Result<Detection> {
        check_surface(mesh, key, common)?;
        let ks = KeySchedule::new(key);
        ctl.begin(Stage::Patches, 0, 1)?;
        let same = |s: &SharedFilter| {
            s.wavelength == self.wavelength
                && s.filter == self.filter
                && s.flavor == Flavor::REGIONS
        };
        let a = match shared.get(same) {
            Some(s) => &s.analysis,
            None => {
                let analysis = Analysis::new(mesh, self, &Flavor::REGIONS)?;
                &shared
                    .keep(SharedFilter {
                        wavelength: self.wavelength,
                        filter: self.filter,
                        flavor: Flavor::REGIONS,
                        analysis,
                    })
                    .analysis
            }
        };
        ctl.step()?;
        let f = &a.filtered;
        self.detect_key(common, &ks, f, |frame| {
            Ok(std::rc::Rc::new(reading(
                a.surface(mesh),
                f,
                frame,
                common.bits,
            )))
        })
    }

    /// The heat filter, the regions, the heights and the decoys' correlations do not depend
    /// on the key: computed once (per orientation tried), then each key evaluates its own
    /// patterns only. Result i is `detect(mesh, keys[i])`: the same functions on the same
    /// inputs.
    fn detect_many(
        &self,
        common: &Common,
        mesh: &Mesh,
        keys: &[&[u8]],
    ) -> Option<Result<Vec<Detection>>> {
        Some((|| {
            for key in keys {
                check_surface(mesh, key, common)?;
            }
            if keys.is_empty() {
                return Ok(Vec::new());
            }
            let a = Analysis::new(mesh, self, &Flavor::REGIONS)?;
            let f = &a.filtered;
            let mut shared: Vec<(Frame, std::rc::Rc<Reading>)> = Vec::new();
            keys.iter()
                .map(|key| {
                    let ks = KeySchedule::new(key);
                    self.detect_key(common, &ks, f, |frame| {
                        if let Some((_, r)) = shared.iter().find(|(fr, _)| fr == frame) {
                            return Ok(r.clone());
                        }
                        let r = std::rc::Rc::new(reading(a.surface(mesh), f, frame, common.bits));
                        shared.push((*frame, r.clone()));
                        Ok(r)
                    })
                })
                .collect()
        })())
    }

    /// Half the margin, on either side (ratio e^±1 at the margin).
    fn embedded_like(&self, ratio: f64) -> Option<bool> {
        (ratio.ln().abs() >= 0.5).then_some(ratio > 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A UV ellipsoid of semi-axes 1.3 r, 0.8 r, r (squashed along y so that the volume
    /// moments give a unique frame).
    fn sphere(r: f64, rings: usize, segs: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        crate::mesh::uv_ellipsoid([1.3 * r, 0.8 * r, r], rings, segs)
    }

    #[test]
    fn the_heat_filter_keeps_affine_fields_and_shrinks_a_wave_by_the_predicted_factor() {
        // On a flat grid, (M + t L) f̄ = M f keeps an affine field inside (the cotangent
        // Laplacian is exact on it) and multiplies a wave of frequency ω by 1 / (1 + t ω²), up
        // to the discretisation, away from the free border.
        let (w, h) = (61usize, 61usize);
        let p: Vec<[f64; 3]> = (0..w * h)
            .map(|k| [(k % w) as f64, (k / w) as f64, 0.0])
            .collect();
        let mut t = Vec::new();
        for j in 0..h - 1 {
            for i in 0..w - 1 {
                let a = (j * w + i) as u32;
                t.push([a, a + 1, a + w as u32 + 1]);
                t.push([a, a + w as u32 + 1, a + w as u32]);
            }
        }
        let mesh = Mesh::new(&p, &t).unwrap();
        let geo = Geometry::new(&mesh, &p);
        assert!((geo.area - 3600.0).abs() < 1e-9 * 3600.0);
        let omega = 2.0 * std::f64::consts::PI / 15.0;
        let wave: Vec<f64> = p.iter().map(|q| 0.01 * (omega * q[0]).cos()).collect();
        let plane: Vec<f64> = p.iter().map(|q| 0.3 * q[0] - 0.2 * q[1] + 5.0).collect();
        let constant = vec![5.0; p.len()];
        for tw in [0.5, 2.0] {
            let tt = tw / (omega * omega);
            let (fw, fp) = (geo.filter(tt, &wave), geo.filter(tt, &plane));
            // A constant is kept exactly, border included (rows of L sum to zero).
            let fc = geo.filter(tt, &constant);
            assert!(
                fc.iter().all(|&x| (x - 5.0).abs() < 1e-9),
                "tω² {tw}: constant"
            );
            let (mut worst_w, mut worst_p): (f64, f64) = (0.0, 0.0);
            for j in 20..41 {
                for i in 20..41 {
                    let v = j * w + i;
                    worst_w = worst_w.max((fw[v] - wave[v] / (1.0 + tw)).abs());
                    worst_p = worst_p.max((fp[v] - plane[v]).abs());
                }
            }
            // 3 % of the wave's amplitude: the discrete Laplacian's eigenvalue for a wave
            // 15 edges long is within 1.5 % of ω².
            assert!(worst_w < 3e-4, "tω² {tw}: wave off by {worst_w}");
            // The free border bends an affine field (its boundary rows see a flux), and the
            // bend decays over √t = 1.7-3.4 edges: 20 edges in, it is below 2e-4 of the
            // field's range (30).
            assert!(worst_p < 6e-3, "tω² {tw}: plane off by {worst_p}");
            // And the filter really filters: without the 1 / (1 + t ω²) it would be far off.
            let v = 30 * w + 30;
            assert!((fw[v] - wave[v]).abs() > 0.2 * wave[v].abs());
        }
    }

    #[test]
    fn the_decoys_cosine_is_the_librarys_to_2e_13() {
        let mut worst: f64 = 0.0;
        for i in -200_000..=200_000 {
            // Irrational steps, so that the points fall anywhere in the period.
            let x = i as f64 * 0.005_123_456_789;
            worst = worst.max((fast_cos(x) - x.cos()).abs());
        }
        // Measured 1.04e-13 (the reduction's 2π k carries k ulps of 2π).
        assert!(worst < 2e-13, "{worst:e}");
    }

    #[test]
    fn regions_have_equal_area_and_cover_every_used_vertex() {
        let (p, t) = sphere(2.0, 60, 120);
        let mesh = Mesh::new(&p, &t).unwrap();
        let geo = Geometry::new(&mesh, &p);
        let frame = crate::align::frame_of(&mesh, &p).unwrap();
        for bits in [64usize, 10, 7] {
            let r = regions(&mesh.in_use, &frame, &p, &geo.mass, bits);
            let mut area = vec![0.0; bits];
            for v in 0..p.len() {
                assert!((r[v] as usize) < bits);
                area[r[v] as usize] += geo.mass[v];
            }
            let each = geo.area / bits as f64;
            for (j, a) in area.iter().enumerate() {
                // To one vertex's area (about 1/3600 of the sphere here).
                assert!(
                    (a - each).abs() < 0.05 * each,
                    "{bits} bits: region {j} {a} vs {each}"
                );
            }
        }
    }

    #[test]
    fn embedding_reads_back_and_moves_along_the_normals() {
        let (p, t) = sphere(1.0, 90, 180);
        let mesh = Mesh::new(&p, &t).unwrap();
        let ks = KeySchedule::new(b"surface unit test");
        let sp = SurfaceParams {
            wavelength: 0.05,
            filter: 2.0,
            margin: 1e-4,
            max_iterations: 8,
            masking: 0.0,
        };
        let carried: Vec<bool> = (0..16).map(|i| i % 3 == 0).collect();
        let out = embed(
            &mesh,
            &ks,
            &carried,
            (&sp, &Flavor::REGIONS),
            &Control::default(),
            &mut Shared::default(),
        )
        .unwrap();
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let f = filtered(&marked, marked.positions(), &sp).unwrap();
        let d = detect(&marked, &ks, 16, &sp, &f, &f.frame).unwrap();
        assert_eq!(d.bits, carried);
        assert!(d.min_margin >= (0.98f64).exp(), "margin {}", d.min_margin);
        // Every move is along the (outward) normal of the ellipsoid, to first order.
        let mut along = 0.0;
        let mut total = 0.0;
        for (a, b) in p.iter().zip(&out.positions) {
            let n = [a[0] / 1.69, a[1] / 0.64, a[2]];
            let l = norm(n);
            let d = sub(*b, *a);
            along += (dot(d, n) / l).powi(2);
            total += dot(d, d);
        }
        assert!(total > 0.0 && along / total > 0.95, "{}", along / total);
    }
}

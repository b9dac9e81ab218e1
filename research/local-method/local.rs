//! Beyond the paper (issue 23), the method that survives cropping: the surface method's
//! carrier (heights of the surface over its heat-filtered copy, moved along the filtered
//! normals) synchronised locally instead of by the global moment frame.
//!
//! Every other method places its bits by one global frame (the volume moments' centre and
//! axes) and one global size; cutting a part away moves both, and every bit with them. Here
//! each quantity a bit depends on is computed from the surface near it:
//!
//! - anchors are the modes of the surface's area density at bandwidth σ, found by mean shift
//!   (Comaniciu & Meer 2002) on the heat-filtered positions with the lumped masses as
//!   weights: c ← Σ m_i K(|x̄_i - c|) x̄_i / Σ m_i K(|x̄_i - c|), K Gaussian, from seeds
//!   over the whole surface. A mode is a fixed point that integrates the area within a few σ,
//!   so it is found again, to a fraction of the wavelength, on any copy that keeps that
//!   neighbourhood: a crop elsewhere does not move it.
//! - each anchor's region is the surface within radius R of it, with its own frame from the
//!   Gaussian-weighted principal axes of that region (normal: the axis of least spread, turned
//!   outward by the filtered normals; first tangent axis: the axis of most spread, its sign by
//!   the region's third moment along it), cut into M cells of equal area (bands along the
//!   first tangent axis, each cut along the second), cell j carrying bit j: every region
//!   carries the whole payload with its check value.
//! - the pattern of cell j is radial, g_j = √2 cos(ω ρ + φ_j), ρ = |x̄ - c| and φ_j from the
//!   key: it does not depend on the frame's rotation, which only places the cells' borders,
//!   so an error of the frame's axes moves a few vertices between cells instead of shifting
//!   every pattern's phase.
//! - lengths are in units of the suspect's own size S (`surface`), which a crop changes: the
//!   detector tries the sizes S / s for shrink factors s of the crop (`LocalParams::max_scale`
//!   in steps of `LocalParams::scale_step`), each one more reading that p_false counts.
//!
//! Embedding is informed as the surface method's: it measures each cell's correlation C and
//! moves the cell's vertices along the filtered normals by ε g only as far as needed to put C
//! a margin beyond 0 on the bit's side, in non-overlapping regions around the densest modes.
//!
//! Detection reads every mode found at every size tried: each reading's cells give C over
//! the root mean square correlation with public decoy patterns (z, as the surface method's
//! score); the readings whose score is significant at one size are summed bit by bit, and
//! the check value decides, over the combined readings and the single ones, with p_false
//! multiplied by the number of readings judged (union bound).

use super::interface::{Common, WatermarkMethod};
use super::surface::{self, Filtered, SurfaceParams};
use crate::error::{Error, Result};
use crate::key::KeySchedule;
use crate::mesh::{Mesh, cross, dot, norm, sub};
use crate::progress::{Control, Stage};
use crate::report::{Detection, EmbedReport, Embedding};
use crate::verdict::{Model, Score, Verdict};
use std::collections::HashMap;

/// The local method's parameters; it reads `Params::bits` (cells per region, at most
/// `MAX_LOCAL_BITS`), `check_bits` and `memory_budget`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalParams {
    /// Wavelength of the radial patterns over the size S (as `SurfaceParams::wavelength`).
    pub wavelength: f64,
    /// t ω² of the heat filter (as `SurfaceParams::filter`).
    pub filter: f64,
    /// How far beyond 0 embedding puts each cell's correlation, over S.
    pub margin: f64,
    /// Most measure-and-move rounds of the embedding loop.
    pub max_iterations: usize,
    /// σ of the mean shift's Gaussian kernel, over S.
    pub bandwidth: f64,
    /// R, the radius of each anchor's region, over S.
    pub radius: f64,
    /// Largest shrink of the size S a crop is assumed to cause: detection tries S / s for
    /// s = 1, 1 + step, ... up to this.
    pub max_scale: f64,
    /// Relative step of the sizes tried.
    pub scale_step: f64,
}

impl Default for LocalParams {
    fn default() -> Self {
        LocalParams {
            wavelength: 0.02,
            filter: 1.0,
            margin: 3.2e-5,
            max_iterations: 8,
            bandwidth: 0.06,
            radius: 0.25,
            max_scale: 1.35,
            scale_step: 0.015,
        }
    }
}

/// Most bits (cells per region).
pub const MAX_LOCAL_BITS: usize = 256;

/// Fewest vertices per cell a region needs to be read or marked.
const MIN_CELL_VERTICES: usize = 8;

/// Least distance between the anchors embedding marks, in region radii: regions overlap by
/// up to half their radius (a vertex in two regions moves by the sum of both cells' steps;
/// the loop measures the cross-talk and corrects it).
const SEPARATION: f64 = 1.0;

/// Most anchors embedding marks.
const MAX_ANCHORS: usize = 16;

/// Decoy patterns per cell for the score (as `surface::DECOYS`).
const DECOYS: usize = 8;

/// Bytes per vertex of the analysis beside the mesh (the surface method's, plus the grid).
pub const LOCAL_BYTES_PER_VERTEX: u64 = surface::SURFACE_BYTES_PER_VERTEX + 64;

/// A uniform grid over the filtered positions for the neighbourhood queries.
struct Grid {
    h: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
}

impl Grid {
    fn new(points: &[[f64; 3]], used: &[u32], h: f64) -> Grid {
        let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for &v in used {
            cells
                .entry(Self::key(points[v as usize], h))
                .or_default()
                .push(v);
        }
        Grid { h, cells }
    }

    fn key(p: [f64; 3], h: f64) -> [i64; 3] {
        p.map(|x| (x / h).floor() as i64)
    }

    /// Calls `f(v, d²)` for every point within `r` of `c`, in an order that depends only on
    /// the points (cells in coordinate order, vertices in index order within a cell).
    fn within(&self, points: &[[f64; 3]], c: [f64; 3], r: f64, mut f: impl FnMut(u32, f64)) {
        let lo = Self::key(c.map(|x| x - r), self.h);
        let hi = Self::key(c.map(|x| x + r), self.h);
        let r2 = r * r;
        for i in lo[0]..=hi[0] {
            for j in lo[1]..=hi[1] {
                for k in lo[2]..=hi[2] {
                    if let Some(vs) = self.cells.get(&[i, j, k]) {
                        for &v in vs {
                            let d = sub(points[v as usize], c);
                            let d2 = dot(d, d);
                            if d2 <= r2 {
                                f(v, d2);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// A mode of the area density: its position and density Σ m K.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Mode {
    pub centre: [f64; 3],
    pub density: f64,
}

/// Mean shift from `seeds` with a Gaussian kernel of width `sigma` (truncated at 3σ), then
/// the fixed points merged within σ / 2 (the densest kept), densest first.
fn modes(
    points: &[[f64; 3]],
    mass: &[f64],
    grid: &Grid,
    seeds: &[[f64; 3]],
    sigma: f64,
) -> Vec<Mode> {
    let reach = 3.0 * sigma;
    let inv = 1.0 / (2.0 * sigma * sigma);
    let shift = |c: [f64; 3]| -> ([f64; 3], f64) {
        let (mut num, mut den) = ([0.0; 3], 0.0);
        grid.within(points, c, reach, |v, d2| {
            let w = mass[v as usize] * (-d2 * inv).exp();
            let p = points[v as usize];
            for d in 0..3 {
                num[d] += w * p[d];
            }
            den += w;
        });
        if den > 0.0 {
            (num.map(|x| x / den), den)
        } else {
            (c, 0.0)
        }
    };
    let found: Vec<Mode> = {
        use rayon::prelude::*;
        seeds
            .par_iter()
            .map(|&s| {
                let mut c = s;
                let mut density = 0.0;
                for _ in 0..MAX_SHIFTS {
                    let (next, den) = shift(c);
                    density = den;
                    let moved = norm(sub(next, c));
                    c = next;
                    if moved < 1e-4 * sigma {
                        break;
                    }
                }
                Mode { centre: c, density }
            })
            .collect()
    };
    let mut order: Vec<usize> = (0..found.len()).collect();
    order.sort_by(|&a, &b| {
        found[b]
            .density
            .total_cmp(&found[a].density)
            .then(a.cmp(&b))
    });
    let mut kept: Vec<Mode> = Vec::new();
    for i in order {
        let m = found[i];
        if m.density > 0.0
            && kept
                .iter()
                .all(|k| norm(sub(k.centre, m.centre)) > 0.5 * sigma)
        {
            kept.push(m);
        }
    }
    kept
}

/// The surface's area binned for the mean shift: one point per occupied cell of spacing `h`
/// at the mass centroid of its vertices, with their total mass (the density at bandwidth
/// σ = 3h changes by second order in h, and each step of the shift reads ~250 bins instead
/// of thousands of vertices).
fn bins(points: &[[f64; 3]], mass: &[f64], used: &[u32], h: f64) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut acc: HashMap<[i64; 3], ([f64; 3], f64)> = HashMap::new();
    for &v in used {
        let (p, m) = (points[v as usize], mass[v as usize]);
        let e = acc.entry(Grid::key(p, h)).or_insert(([0.0; 3], 0.0));
        for d in 0..3 {
            e.0[d] += m * p[d];
        }
        e.1 += m;
    }
    let mut cells: Vec<([i64; 3], ([f64; 3], f64))> = acc.into_iter().collect();
    cells.sort_by_key(|c| c.0);
    cells
        .into_iter()
        .filter(|c| c.1.1 > 0.0)
        .map(|(_, (s, m))| (s.map(|x| x / m), m))
        .unzip()
}

/// Most steps of one mean shift: it converges linearly, slowly where the density is flat,
/// and a shift stopped early leaves the mode where its seed came from (measured on the
/// bunny: 60 steps left 2 of 5 anchors 0.2-0.6 wavelengths apart on a re-ordered copy).
const MAX_SHIFTS: usize = 400;

/// Seeds of the mean shift: the mass centroid of the vertices in each occupied cell of a
/// grid of spacing 2σ, so that every basin of width σ or more holds one, wherever the
/// vertices are numbered.
fn seeds(points: &[[f64; 3]], mass: &[f64], used: &[u32], sigma: f64) -> Vec<[f64; 3]> {
    bins(points, mass, used, 2.0 * sigma).0
}

/// Eigenvectors of a symmetric 3×3 matrix by Jacobi rotations, by decreasing eigenvalue.
fn eigen(mut a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off < 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let vals = idx.map(|i| a[i][i]);
    let vecs = idx.map(|i| [v[0][i], v[1][i], v[2][i]]);
    (vals, vecs)
}

/// One anchor's region: its vertices, their cell, and their distance ρ from the anchor.
pub(crate) struct Region {
    pub centre: [f64; 3],
    verts: Vec<u32>,
    cell: Vec<u32>,
    rho: Vec<f64>,
}

/// The region of radius `r` about `c`, its frame and its `bits` cells; `None` when it has
/// fewer than `MIN_CELL_VERTICES` vertices per cell or no frame.
fn region(f: &Filtered, grid: &Grid, c: [f64; 3], r: f64, bits: usize) -> Option<Region> {
    let x = &f.positions;
    let mut verts = Vec::new();
    grid.within(x, c, r, |v, _| verts.push(v));
    verts.sort_unstable();
    if verts.len() < bits * MIN_CELL_VERTICES {
        return None;
    }
    // Gaussian weights of width R / 2: the frame leans on the region's middle, whose content
    // does not depend on where exactly its border falls.
    let inv = 2.0 / (r * r);
    let w: Vec<f64> = verts
        .iter()
        .map(|&v| {
            let d = sub(x[v as usize], c);
            f.mass[v as usize] * (-dot(d, d) * inv).exp()
        })
        .collect();
    let total: f64 = w.iter().sum();
    if !(total > 0.0) {
        return None;
    }
    let mut mu = [0.0; 3];
    let mut nbar = [0.0; 3];
    for (k, &v) in verts.iter().enumerate() {
        for d in 0..3 {
            mu[d] += w[k] * x[v as usize][d] / total;
            nbar[d] += w[k] * f.normal[v as usize][d];
        }
    }
    let mut cov = [[0.0; 3]; 3];
    for (k, &v) in verts.iter().enumerate() {
        let d = sub(x[v as usize], mu);
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += w[k] * d[i] * d[j] / total;
            }
        }
    }
    let (_, axes) = eigen(cov);
    let mut e1 = axes[0];
    let mut e3 = axes[2];
    if dot(e3, nbar) < 0.0 {
        e3 = e3.map(|v| -v);
    }
    let skew: f64 = verts
        .iter()
        .enumerate()
        .map(|(k, &v)| w[k] * dot(sub(x[v as usize], mu), e1).powi(3))
        .sum();
    if skew < 0.0 {
        e1 = e1.map(|v| -v);
    }
    let e2 = cross(e3, e1);
    let uv: Vec<(f64, f64)> = verts
        .iter()
        .map(|&v| {
            let d = sub(x[v as usize], c);
            (dot(d, e1), dot(d, e2))
        })
        .collect();
    let mass: Vec<f64> = verts.iter().map(|&v| f.mass[v as usize]).collect();
    let cell = cells(&uv, &mass, bits);
    let rho = verts.iter().map(|&v| norm(sub(x[v as usize], c))).collect();
    Some(Region {
        centre: c,
        verts,
        cell,
        rho,
    })
}

/// `bits` cells of equal area: ⌈√M⌉ bands of the first coordinate (area quantiles), each cut
/// by the second into its share of cells (as `surface`'s regions, in the plane).
fn cells(uv: &[(f64, f64)], mass: &[f64], bits: usize) -> Vec<u32> {
    let n = uv.len();
    let bands = (bits as f64).sqrt().ceil().max(1.0) as usize;
    let per: Vec<usize> = (0..bands)
        .map(|b| bits / bands + usize::from(b < bits % bands))
        .collect();
    let total: f64 = mass.iter().sum();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| uv[a].0.total_cmp(&uv[b].0).then(a.cmp(&b)));
    let mut cell = vec![0u32; n];
    let (mut first, mut start, mut cum) = (0usize, 0usize, 0.0);
    for (b, &k) in per.iter().enumerate() {
        let end_share = (first + k) as f64 / bits as f64 * total;
        let mut end = start;
        while end < n && (b + 1 == bands || cum + 0.5 * mass[order[end]] < end_share) {
            cum += mass[order[end]];
            end += 1;
        }
        let mut band = order[start..end].to_vec();
        band.sort_by(|&a, &c| uv[a].1.total_cmp(&uv[c].1).then(a.cmp(&c)));
        let band_area: f64 = band.iter().map(|&v| mass[v]).sum();
        let mut acc = 0.0;
        for &v in &band {
            let s = ((acc + 0.5 * mass[v]) / band_area.max(f64::MIN_POSITIVE) * k as f64) as usize;
            cell[v] = (first + s.min(k - 1)) as u32;
            acc += mass[v];
        }
        first += k;
        start = end;
    }
    cell
}

/// The key's phase φ_j and relative frequency κ_j of each cell's radial pattern
/// g_j = √2 cos(κ_j ω ρ + φ_j), κ_j uniform in [1 - KAPPA, 1 + KAPPA]: one frequency for
/// all cells would leave every key's pattern in the same plane (cos ωρ, sin ωρ), so that
/// another key's (or a decoy's) pattern correlated with this key's by cos(φ - φ').
fn phases(ks: &KeySchedule, bits: usize) -> Vec<(f64, f64)> {
    (0..bits)
        .map(|j| {
            let w = ks.surface_waves(j, 2);
            let u = w[1].1 / std::f64::consts::TAU;
            (w[0].1, 1.0 - KAPPA + 2.0 * KAPPA * u)
        })
        .collect()
}

/// Spread of the patterns' radial frequencies about ω.
const KAPPA: f64 = 0.3;

/// The public phases of decoy `d`.
fn decoy_phases(d: usize, bits: usize) -> Vec<(f64, f64)> {
    let mut seed = b"spectralmark local decoy ".to_vec();
    seed.extend((d as u64).to_le_bytes());
    phases(&KeySchedule::new(&seed), bits)
}

/// g at a region's vertex k for cell phases `phase`.
#[inline]
fn radial(rho: f64, omega: f64, (phase, kappa): (f64, f64), cos: impl Fn(f64) -> f64) -> f64 {
    std::f64::consts::SQRT_2 * cos(kappa * omega * rho + phase)
}

/// C_j = ⟨g_j, h⟩_M / ⟨g_j, g_j⟩_M per cell of a region.
fn correlations(
    reg: &Region,
    height: &[f64],
    mass: &[f64],
    omega: f64,
    phase: &[(f64, f64)],
    bits: usize,
    cos: impl Fn(f64) -> f64 + Copy,
) -> Vec<f64> {
    let mut num = vec![0.0; bits];
    let mut den = vec![0.0; bits];
    for (k, &v) in reg.verts.iter().enumerate() {
        let j = reg.cell[k] as usize;
        let g = radial(reg.rho[k], omega, phase[j], cos);
        let m = mass[v as usize];
        num[j] += m * g * height[v as usize];
        den[j] += m * g * g;
    }
    num.iter()
        .zip(&den)
        .map(|(&a, &b)| if b > 0.0 { a / b } else { 0.0 })
        .collect()
}

/// The key-independent analysis of a mesh: filtered surface, heights, used vertices, grid.
pub(crate) struct Analysis {
    f: Filtered,
    height: Vec<f64>,
    used: Vec<u32>,
    grid: Grid,
}

fn analyse(mesh: &Mesh, p: &[[f64; 3]], lp: &LocalParams) -> Result<Analysis> {
    let sp = lp.surface();
    let f = surface::filtered(mesh, p, &sp)?;
    let height = (0..p.len())
        .map(|v| dot(sub(p[v], f.positions[v]), f.normal[v]))
        .collect();
    let used: Vec<u32> = (0..p.len() as u32)
        .filter(|&v| mesh.in_use[v as usize])
        .collect();
    // Cells of 3σ at the largest size tried: a query of 3σ spans at most 3 cells per axis.
    let grid = Grid::new(&f.positions, &used, 0.5 * lp.radius * f.size);
    Ok(Analysis {
        f,
        height,
        used,
        grid,
    })
}

impl LocalParams {
    fn surface(&self) -> SurfaceParams {
        SurfaceParams {
            wavelength: self.wavelength,
            filter: self.filter,
            margin: self.margin,
            max_iterations: self.max_iterations,
        }
    }

    /// The sizes tried by detection: S' × s for s = 1, 1 + step, ... ≤ max_scale.
    fn scales(&self) -> Vec<f64> {
        // Cropping shrinks the size (measured on the bunny: S / S' = 1.004-1.007 after 10 %
        // removed, 1.02-1.17 after 30 %, 1.10-1.30 after 50 %); one step below 1 for the
        // attacks that move it by less than a step either way.
        let mut out = vec![1.0, 1.0 / (1.0 + self.scale_step)];
        let mut k = 1;
        loop {
            let up = (1.0 + self.scale_step).powi(k);
            if up > self.max_scale * (1.0 + 1e-9) {
                break;
            }
            out.push(up);
            k += 1;
        }
        out
    }
}

/// The modes and regions at size `size` (seeded from `start`, or the seeds grid).
fn regions_at(
    a: &Analysis,
    lp: &LocalParams,
    size: f64,
    bits: usize,
    start: Option<&[Mode]>,
) -> (Vec<Mode>, Vec<Region>) {
    let sigma = lp.bandwidth * size;
    let s: Vec<[f64; 3]> = match start {
        Some(m) if !m.is_empty() => m.iter().map(|m| m.centre).collect(),
        _ => seeds(&a.f.positions, &a.f.mass, &a.used, sigma),
    };
    let t0 = std::time::Instant::now();
    let (bp, bm) = bins(&a.f.positions, &a.f.mass, &a.used, sigma / 3.0);
    let bidx: Vec<u32> = (0..bp.len() as u32).collect();
    let bgrid = Grid::new(&bp, &bidx, 2.0 * sigma);
    let t1 = t0.elapsed().as_secs_f64();
    let ms = modes(&bp, &bm, &bgrid, &s, sigma);
    let t2 = t0.elapsed().as_secs_f64();
    let regs: Vec<Region> = ms
        .iter()
        .filter_map(|m| region(&a.f, &a.grid, m.centre, lp.radius * size, bits))
        .collect();
    if std::env::var_os("LOCAL_DEBUG").is_some() {
        eprintln!(
            "regions_at: bins {} {t1:.3}s modes {t2:.3}s regions {:.3}s",
            bp.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    (ms, regs)
}

/// The anchors embedding marks: the densest modes whose regions do not overlap (centres at
/// least 2R apart), at most `MAX_ANCHORS`.
fn chosen(regs: Vec<Region>, r: f64) -> Vec<Region> {
    let mut out: Vec<Region> = Vec::new();
    for reg in regs {
        if out.len() < MAX_ANCHORS
            && out
                .iter()
                .all(|o| norm(sub(o.centre, reg.centre)) >= SEPARATION * r)
        {
            out.push(reg);
        }
    }
    out
}

/// Embeds the (scrambled) carried bits into every chosen region.
fn embed(
    mesh: &Mesh,
    ks: &KeySchedule,
    carried: &[bool],
    lp: &LocalParams,
    ctl: &Control,
) -> Result<Embedding> {
    let bits = carried.len();
    let phase = phases(ks, bits);
    let mut current = mesh.positions().to_vec();
    let base_gain = 1.0 + 1.0 / lp.filter;
    let mut gain: Vec<Vec<f64>> = Vec::new();
    let mut last: Option<(Vec<Vec<f64>>, Vec<Vec<f64>>)> = None;
    let mut best: Option<(bool, f64, Vec<[f64; 3]>, Vec<f64>, usize)> = None;
    let mut frozen: Option<(Vec<Region>, f64)> = None;
    for round in 0..=lp.max_iterations {
        ctl.begin(Stage::Patches, round, 1)?;
        let a = analyse(mesh, &current, lp)?;
        ctl.step()?;
        let size0 = a.f.size;
        if round == 0
            && surface::too_coarse(lp.wavelength, size0, surface::mean_edge(mesh, &current))
        {
            return Err(Error::InvalidParameter(
                "the mesh is too coarse for the local method's wavelength (shorter than its mean edge)",
            ));
        }
        // The anchors, frames and cells of the first round are kept: later rounds only measure
        // the cells' correlations again (the detector finds them again on the output).
        if frozen.is_none() {
            let (_, regs) = regions_at(&a, lp, size0, bits, None);
            frozen = Some((chosen(regs, lp.radius * size0), size0));
        }
        let (regs, size) = frozen.as_ref().map(|(r, s)| (r, *s)).expect("set above");
        if regs.is_empty() {
            return Err(Error::InvalidParameter(
                "the local method found no anchor region with enough vertices for its cells",
            ));
        }
        let omega = 2.0 * std::f64::consts::PI / (lp.wavelength * size);
        let unit = lp.margin * size;
        let values: Vec<Vec<f64>> = regs
            .iter()
            .map(|r| {
                correlations(r, &a.height, &a.f.mass, omega, &phase, bits, f64::cos)
                    .iter()
                    .map(|c| c / unit)
                    .collect()
            })
            .collect();
        if !values.iter().flatten().all(|v| v.is_finite()) {
            return Err(Error::Degenerate);
        }
        let signed: Vec<Vec<f64>> = values
            .iter()
            .map(|vs| {
                vs.iter()
                    .zip(carried)
                    .map(|(&v, &b)| if b { v } else { -v })
                    .collect()
            })
            .collect();
        let least = signed
            .iter()
            .flatten()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if std::env::var_os("LOCAL_DEBUG").is_some() {
            let wrong = signed.iter().flatten().filter(|&&v| v < 0.99).count();
            eprintln!(
                "local embed round {round}: {} regions, least {least:.3}, short {wrong}",
                regs.len()
            );
        }
        let all = least >= 0.99;
        // The soft values a detector sums: each bit's mean over the regions.
        let summed: Vec<f64> = (0..bits)
            .map(|j| values.iter().map(|v| v[j]).sum::<f64>() / values.len() as f64)
            .collect();
        if round > 0 && best.as_ref().is_none_or(|b| (all, least) > (b.0, b.1)) {
            best = Some((all, least, current.clone(), summed.clone(), round));
        }
        if round > 0 && (all || round == lp.max_iterations) {
            let (_, least, positions, summed, iterations) = best.take().expect("set above");
            if !(least > 0.0) {
                let wrong = summed
                    .iter()
                    .zip(carried)
                    .filter(|&(&v, &b)| (v > 0.0) != b)
                    .count()
                    .max(1);
                return Err(Error::Unstable { wrong, bits });
            }
            let ratios: Vec<f64> = summed.iter().map(|&v| surface::ratio(v)).collect();
            let min_margin = ratios
                .iter()
                .map(|&r| r.max(1.0 / r))
                .fold(f64::INFINITY, f64::min);
            return Ok(Embedding {
                positions,
                report: EmbedReport {
                    bits,
                    patches_used: bits * regs.len(),
                    capacity: bits * regs.len(),
                    ratios,
                    min_margin,
                    iterations,
                    converged: all,
                },
            });
        }
        // The secant correction per cell, while the anchors stay the same set.
        if gain.len() != regs.len() {
            gain = vec![vec![base_gain; bits]; regs.len()];
            last = None;
        }
        if let Some((old, intended)) = &last {
            for k in 0..regs.len() {
                for j in 0..bits {
                    if intended[k][j] != 0.0 {
                        let achieved = (values[k][j] - old[k][j]) / intended[k][j];
                        if achieved > 0.1 {
                            gain[k][j] = (gain[k][j] / achieved).clamp(1.0, 10.0);
                        }
                    }
                }
            }
        }
        let intended: Vec<Vec<f64>> = signed
            .iter()
            .zip(&values)
            .map(|(s, v)| {
                (0..bits)
                    .map(|j| {
                        if s[j] >= 0.99 {
                            0.0
                        } else {
                            (if carried[j] { 1.02 } else { -1.02 }) - v[j]
                        }
                    })
                    .collect()
            })
            .collect();
        for (k, reg) in regs.iter().enumerate() {
            for (i, &v) in reg.verts.iter().enumerate() {
                let j = reg.cell[i] as usize;
                let step = intended[k][j] * gain[k][j] * unit;
                if step == 0.0 {
                    continue;
                }
                let e = step * radial(reg.rho[i], omega, phase[j], f64::cos);
                for d in 0..3 {
                    current[v as usize][d] += e * a.f.normal[v as usize][d];
                }
            }
        }
        last = Some((values, intended));
        mesh.sync_welded(&mut current);
    }
    unreachable!("the loop returns at round max_iterations")
}

/// One region's reading: C_j in margin units and its decoy z-score S = Σ z_j².
struct Reading {
    scale: usize,
    value: Vec<f64>,
    z: Vec<f64>,
    score: f64,
    p: f64,
}

/// The key-independent part of one region's reading: each cell's mean square correlation
/// with the decoys.
fn decoy_power(
    reg: &Region,
    a: &Analysis,
    omega: f64,
    decoys: &[Vec<(f64, f64)>],
    bits: usize,
    unit_of: f64,
) -> (Vec<f64>, f64) {
    let mut q = vec![0.0; bits];
    let unit = unit_of;
    let (mut inband, mut all) = (0usize, 0usize);
    for ph in decoys {
        let c = correlations(
            reg,
            &a.height,
            &a.f.mass,
            omega,
            ph,
            bits,
            surface::fast_cos,
        );
        for j in 0..bits {
            q[j] += c[j] * c[j] / decoys.len() as f64;
            let v = (c[j] / unit).abs();
            inband += usize::from((BAND.0..=BAND.1).contains(&v));
            all += 1;
        }
    }
    (q, inband as f64 / all.max(1) as f64)
}

/// Where a cell's value (in margin units) sits when it is marked: embedding puts it at 1.02
/// on the bit's side; the host's own correlation, which embedding cancels in the marked
/// cells, spreads the values of cells without this key's mark over several margins, and
/// the decoys measure how many fall here by chance.
const BAND: (f64, f64) = (0.5, 2.0);

/// Every region at every size tried, with their decoy powers (key-independent).
struct Candidates {
    /// (scale index, size, omega, region, decoy power, decoys' rate in the band)
    regions: Vec<(usize, f64, f64, Region, Vec<f64>, f64)>,
}

fn candidates(a: &Analysis, lp: &LocalParams, bits: usize) -> Candidates {
    let decoys: Vec<Vec<(f64, f64)>> = (0..DECOYS).map(|d| decoy_phases(d, bits)).collect();
    let mut out = Vec::new();
    let mut start: Option<Vec<Mode>> = None;
    for (si, s) in lp.scales().into_iter().enumerate() {
        // A crop shrinks the suspect's size S' below the original S by s: read at S' × s.
        let size = a.f.size * s;
        let omega = 2.0 * std::f64::consts::PI / (lp.wavelength * size);
        let (ms, regs) = regions_at(a, lp, size, bits, start.as_deref());
        start = Some(ms);
        for r in regs {
            let (q, rate) = decoy_power(&r, a, omega, &decoys, bits, lp.margin * size);
            out.push((si, size, omega, r, q, rate));
        }
    }
    Candidates { regions: out }
}

/// A reading is significant for combining when its score's modelled tail is below this.
const COMBINE_P: f64 = 1e-3;

fn detect_key(
    lp: &LocalParams,
    common: &Common,
    ks: &KeySchedule,
    a: &Analysis,
    cands: &Candidates,
) -> Result<Detection> {
    let bits = common.bits;
    let phase = phases(ks, bits);
    let readings: Vec<Reading> = cands
        .regions
        .iter()
        .map(|(si, size, omega, r, q, rate)| {
            let c = correlations(r, &a.height, &a.f.mass, *omega, &phase, bits, f64::cos);
            let unit = lp.margin * size;
            let value: Vec<f64> = c.iter().map(|&c| c / unit).collect();
            let z: Vec<f64> = c
                .iter()
                .zip(q)
                .map(|(&c, &q)| if q > 0.0 { c / q.sqrt() } else { 0.0 })
                .collect();
            let score: f64 = z.iter().map(|z| z * z).sum();
            // Significance: the cells whose value sits where embedding puts one, against the
            // rate at which the decoys' values do (beta-binomial, the project's
            // overdispersion of unmarked counts).
            let k = value
                .iter()
                .filter(|v| (BAND.0..=BAND.1).contains(&v.abs()))
                .count();
            let p = crate::verdict::beta_binomial_tail(
                k,
                bits,
                rate.clamp(1e-3, 0.999),
                crate::verdict::UNMARKED_OVERDISPERSION,
            );
            Reading {
                scale: *si,
                value,
                z,
                score,
                p,
            }
        })
        .collect();
    if !readings
        .iter()
        .all(|r| r.score.is_finite() && r.value.iter().all(|v| v.is_finite()))
    {
        return Err(Error::Degenerate);
    }
    if std::env::var_os("LOCAL_DEBUG").is_some() {
        eprintln!("detect: size {:.4} readings {}", a.f.size, readings.len());
        for (r, c) in readings.iter().zip(&cands.regions) {
            if r.p < 1e-2 {
                eprintln!(
                    "  scale {} centre {:.4?} score/M {:.2} p {:.1e}",
                    r.scale,
                    c.3.centre,
                    r.score / bits as f64,
                    r.p
                );
            }
            if std::env::var_os("LOCAL_DEBUG_ALL").is_some() && r.scale == 0 {
                let mut v: Vec<f64> = r.value.iter().map(|x| x.abs()).collect();
                v.sort_by(f64::total_cmp);
                eprintln!(
                    "    {:.3?} |v| q10 {:.2} q50 {:.2} q90 {:.2} rate {:.3} p {:.1e}",
                    c.3.centre,
                    v[bits / 10],
                    v[bits / 2],
                    v[bits * 9 / 10],
                    c.5,
                    r.p
                );
            }
        }
    }
    // Combined per size: the z of the significant readings summed bit by bit.
    let scales = lp.scales().len();
    let mut combined: Vec<(f64, Vec<f64>, usize)> = Vec::new(); // (evidence, z sum, count)
    for s in 0..scales {
        let sig: Vec<&Reading> = readings
            .iter()
            .filter(|r| r.scale == s && r.p < COMBINE_P)
            .collect();
        if sig.is_empty() {
            continue;
        }
        let zs: Vec<f64> = (0..bits)
            .map(|j| sig.iter().map(|r| r.z[j]).sum())
            .collect();
        let evidence: f64 = sig.iter().map(|r| -r.p.max(1e-300).ln()).sum();
        combined.push((evidence, zs, sig.len()));
    }
    combined.sort_by(|a, b| b.0.total_cmp(&a.0));
    let hypotheses = (readings.len() + combined.len()).max(1) as f64;
    let judge = |value: &[f64], score: f64, p: f64| -> Detection {
        let ratios: Vec<f64> = value.iter().map(|&v| surface::ratio(v)).collect();
        let min_margin = ratios
            .iter()
            .map(|&r| r.max(1.0 / r))
            .fold(f64::INFINITY, f64::min);
        let mut d = Detection::read(
            ks.carried_bits(&value.iter().map(|&v| v > 0.0).collect::<Vec<_>>()),
            ratios,
            1.0,
            min_margin,
            bits,
        );
        let model = Model::Tail { score, p };
        let sc = Score::of(&d.ratios, |r| lp.embedded_like(r), model);
        d = d.judged(&sc, common.check_bits);
        d.p_false = (d.p_false * hypotheses).min(1.0);
        d
    };
    // In order: the combined readings (most evidence first), then the single ones (most
    // significant first); the first found is the answer, else the first tried.
    let mut order: Vec<usize> = (0..readings.len()).collect();
    order.sort_by(|&x, &y| readings[x].p.total_cmp(&readings[y].p).then(x.cmp(&y)));
    let mut first: Option<Detection> = None;
    for (ev, zs, count) in &combined {
        let score = zs.iter().map(|z| z * z).sum::<f64>() / (bits * count) as f64;
        let d = judge(zs, score, (-ev).exp());
        if d.verdict == Verdict::Found || common.check_bits == 0 {
            return Ok(d);
        }
        first.get_or_insert(d);
    }
    for &i in &order {
        let r = &readings[i];
        let d = judge(&r.value, r.score / bits as f64, r.p);
        if d.verdict == Verdict::Found || common.check_bits == 0 {
            return Ok(d);
        }
        first.get_or_insert(d);
    }
    first.ok_or(Error::InvalidParameter(
        "the local method found no anchor region on this mesh",
    ))
}

fn check_local(mesh: &Mesh, key: &[u8], common: &Common) -> Result<()> {
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    let required = (common.bits * MIN_CELL_VERTICES).max(4);
    if mesh.vertex_count() < required {
        return Err(Error::TooFewVertices {
            vertices: mesh.vertex_count(),
            required,
        });
    }
    let (vertices, triangles) = (mesh.vertex_count(), mesh.triangle_count());
    common.check_budget(
        crate::mesh::linear_memory(vertices, triangles)
            .saturating_add(LOCAL_BYTES_PER_VERTEX.saturating_mul(vertices as u64)),
    )
}

impl WatermarkMethod for LocalParams {
    fn validate(&self, common: &Common) -> Result<()> {
        let bad = Error::InvalidParameter;
        if common.bits == 0 || common.bits > MAX_LOCAL_BITS {
            return Err(bad("bits must be between 1 and 256 for the local method"));
        }
        if !(self.max_iterations >= 1 && self.max_iterations <= 100) {
            return Err(bad("max_iterations must be between 1 and 100"));
        }
        if !(self.wavelength >= 1e-3 && self.wavelength <= 1.0) {
            return Err(bad("local_wavelength must lie in [0.001, 1]"));
        }
        if !(self.filter >= 0.01 && self.filter <= 100.0) {
            return Err(bad("local_filter must lie in [0.01, 100]"));
        }
        if !(self.margin > 0.0 && self.margin <= 0.01) {
            return Err(bad("local_margin must lie in (0, 0.01]"));
        }
        if !(self.bandwidth >= 0.005 && self.bandwidth <= 1.0) {
            return Err(bad("local_bandwidth must lie in [0.005, 1]"));
        }
        if !(self.radius >= 0.01 && self.radius <= 2.0) {
            return Err(bad("local_radius must lie in [0.01, 2]"));
        }
        if !(self.max_scale >= 1.0 && self.max_scale <= 4.0) {
            return Err(bad("local_max_scale must lie in [1, 4]"));
        }
        if !(self.scale_step >= 0.001 && self.scale_step <= 1.0) {
            return Err(bad("local_scale_step must lie in [0.001, 1]"));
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
        check_local(mesh, key, common)?;
        let ks = KeySchedule::new(key);
        embed(mesh, &ks, &ks.carried_bits(bits), self, ctl)
    }

    fn detect(&self, common: &Common, mesh: &Mesh, key: &[u8], ctl: &Control) -> Result<Detection> {
        check_local(mesh, key, common)?;
        let ks = KeySchedule::new(key);
        ctl.begin(Stage::Patches, 0, 1)?;
        let a = analyse(mesh, mesh.positions(), self)?;
        let c = candidates(&a, self, common.bits);
        ctl.step()?;
        detect_key(self, common, &ks, &a, &c)
    }

    /// The analysis, the anchors, the regions and the decoys do not depend on the key:
    /// computed once, then each key correlates its own phases.
    fn detect_many(
        &self,
        common: &Common,
        mesh: &Mesh,
        keys: &[&[u8]],
    ) -> Option<Result<Vec<Detection>>> {
        Some((|| {
            for key in keys {
                check_local(mesh, key, common)?;
            }
            if keys.is_empty() {
                return Ok(Vec::new());
            }
            let a = analyse(mesh, mesh.positions(), self)?;
            let c = candidates(&a, self, common.bits);
            keys.iter()
                .map(|key| detect_key(self, common, &KeySchedule::new(key), &a, &c))
                .collect()
        })())
    }

    /// Half the margin, on either side (as the surface method's).
    fn embedded_like(&self, ratio: f64) -> Option<bool> {
        (ratio.ln().abs() >= 0.5).then_some(ratio > 1.0)
    }
}

/// Research probe support: the anchors of a mesh at its own size (scale 1) and their
/// region centres, for the repeatability measurement.
#[cfg(test)]
pub(crate) fn anchors_of(mesh: &Mesh, lp: &LocalParams, bits: usize) -> Result<(f64, Vec<Mode>)> {
    let a = analyse(mesh, mesh.positions(), lp)?;
    let (ms, _) = regions_at(&a, lp, a.f.size, bits, None);
    Ok((a.f.size, ms))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_eigen_recovers_a_rotated_diagonal() {
        // R diag(3, 2, 1) R^T for a rotation R: eigenvalues 3, 2, 1, eigenvectors R's columns.
        let (c, s) = (0.6f64, 0.8f64);
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let d = [3.0, 2.0, 1.0];
        let mut a = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    a[i][j] += r[i][k] * d[k] * r[j][k];
                }
            }
        }
        let (vals, vecs) = eigen(a);
        for k in 0..3 {
            assert!((vals[k] - d[k]).abs() < 1e-12, "{vals:?}");
            let col = [r[0][k], r[1][k], r[2][k]];
            assert!((dot(vecs[k], col).abs() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn cells_have_equal_area() {
        // A 40 × 40 grid of unit masses in 16 cells: 100 each.
        let uv: Vec<(f64, f64)> = (0..1600)
            .map(|k| ((k % 40) as f64, (k / 40) as f64))
            .collect();
        let mass = vec![1.0; uv.len()];
        let c = cells(&uv, &mass, 16);
        let mut count = [0usize; 16];
        for &j in &c {
            count[j as usize] += 1;
        }
        assert!(count.iter().all(|&n| n == 100), "{count:?}");
    }
}

#[cfg(test)]
mod probe {
    use super::*;

    pub(super) fn load(name: &str) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let path = format!("{}/data/meshes/{name}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(path).unwrap();
        let (mut p, mut t) = (Vec::new(), Vec::new());
        for l in text.lines() {
            let mut w = l.split_whitespace();
            match w.next() {
                Some("v") => {
                    let v: Vec<f64> = w.take(3).map(|x| x.parse().unwrap()).collect();
                    p.push([v[0], v[1], v[2]]);
                }
                Some("f") => {
                    let v: Vec<u32> = w
                        .map(|x| x.split('/').next().unwrap().parse::<u32>().unwrap() - 1)
                        .collect();
                    for k in 1..v.len() - 1 {
                        t.push([v[0], v[k], v[k + 1]]);
                    }
                }
                _ => {}
            }
        }
        (p, t)
    }

    /// Timing and counts of the analysis. `cargo test --release --lib local::probe -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn anchors_timing() {
        let lp = LocalParams::default();
        for name in ["bunny.obj", "horse.obj", "rocker-arm.obj"] {
            let (p, t) = load(name);
            let mesh = Mesh::new(&p, &t).unwrap();
            let t0 = std::time::Instant::now();
            let a = analyse(&mesh, &p, &lp).unwrap();
            let t1 = t0.elapsed().as_secs_f64();
            let t0 = std::time::Instant::now();
            let s = seeds(&a.f.positions, &a.f.mass, &a.used, lp.bandwidth * a.f.size);
            let (ms, regs) = regions_at(&a, &lp, a.f.size, 96, None);
            let t2 = t0.elapsed().as_secs_f64();
            let ch = chosen(regs, lp.radius * a.f.size);
            let sizes: Vec<usize> = ch.iter().map(|r| r.verts.len()).collect();
            println!(
                "{name}: n {} analyse {t1:.2}s seeds {} modes {} regions-at {t2:.2}s chosen {} sizes {sizes:?} covered {:.2}",
                p.len(),
                s.len(),
                ms.len(),
                ch.len(),
                sizes.iter().sum::<usize>() as f64 / p.len() as f64
            );
        }
    }
}

#[cfg(test)]
mod repeatability {
    use super::*;
    use crate::eval::attacks::Attack;

    /// Anchors of the original and of attacked copies: for the modes of the original whose
    /// regions embedding would choose, the distance to the nearest mode of the copy in
    /// wavelengths. `cargo test --release --lib local::repeatability -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn anchors_are_found_again() {
        let lp = LocalParams::default();
        let mesh_name = std::env::var("LOCAL_MESH").unwrap_or("bunny.obj".into());
        let (p, t) = super::probe::load(&mesh_name);
        let mesh = Mesh::new(&p, &t).unwrap();
        let a = analyse(&mesh, &p, &lp).unwrap();
        let t0 = std::time::Instant::now();
        let (_, regs) = regions_at(&a, &lp, a.f.size, 96, None);
        println!("modes+regions {:.2}s", t0.elapsed().as_secs_f64());
        let ch = chosen(regs, lp.radius * a.f.size);
        let lambda = lp.wavelength * a.f.size;
        for (i, at) in [
            Attack::Reorder,
            Attack::Crop(0.1),
            Attack::Crop(0.3),
            Attack::Crop(0.5),
            Attack::Noise(0.003),
            Attack::Simplify(0.5),
            Attack::Subdivide,
        ]
        .iter()
        .enumerate()
        {
            let (q, u) = at.apply(&p, &t, 7 + i as u64);
            let m2 = Mesh::new(&q, &u).unwrap();
            let b = analyse(&m2, &q, &lp).unwrap();
            let (ms, _) = regions_at(&b, &lp, a.f.size, 96, None);
            let d: Vec<String> = ch
                .iter()
                .map(|r| {
                    let near = ms
                        .iter()
                        .map(|m| norm(sub(m.centre, r.centre)))
                        .fold(f64::INFINITY, f64::min);
                    format!("{:.2}", near / lambda)
                })
                .collect();
            println!(
                "{at}: S ratio {:.4}, distances in λ {d:?}",
                a.f.size / b.f.size
            );
        }
    }
}

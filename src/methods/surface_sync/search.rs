//! The synchronisation of the `surface-sync` method (issue 23; research/README.md, sessions
//! 15-19): the original's frame and size found again on a copy whose own moments moved with
//! a cut, from the mark itself.
//!
//! Every carried bit is one plane wave cos(ω d_j · u + φ_j) of the heights over the whole
//! surface, in the original's frame u. A crop keeps a part of each wave, so the heights'
//! power spectrum still peaks at the key's M wavevectors ρ ω Q d_j, whatever the
//! translation: Q the rotation from the original's frame to the suspect's and ρ the ratio of
//! the two sizes S. So the search is
//!
//! 1. the spectrum: the heights (mass-weighted) deposited on a grid of a quarter wavelength
//!    in the suspect's own frame, the 3D FFT's power (oversampled twice per axis: a cropped
//!    copy's peaks are about one cell wide) over its local mean (the surface's own spectrum
//!    rises towards low frequencies) and over each shell's mean (no pull towards any size);
//!    none of it depends on the key (`Spectrum`);
//! 2. the rotations, coarse to fine: every rotation about every one of the 24 proper signed
//!    permutations of the suspect's axes (a crop can swap the axes), scored by the power
//!    summed at the key's M wavevectors over the sizes ρ (a table of directions × sizes), at
//!    0.05 rad on a heavily blurred table, then the best 10,000 at 0.025 rad, then the best
//!    16 refined on the unblurred power;
//! 3. the translation of the best four: the waves' complex correlations z_i with the heights
//!    (direct sums over the vertices) give F(δ) = Σ_j Re(z_j e^{i k_j·δ})² over a box of
//!    0.3 S about the suspect's centre, as matrix products (with one wave per bit F is
//!    linear in the doubled phases), within a prior: 0.15 S of the own centre, or within
//!    1.2 rad of the ray towards the cut's boundary, where a cut leaves the original's centre;
//! 4. each hypothesis refined on F itself (rotation, size, translation), and read: the check
//!    value of the signs of its C_j, and where the spectrum's contrast makes a mark likely a
//!    cloud of nearby rotations read the same way (`CLOUD`). The method then reads the mesh
//!    in the frame found (`super`).
//!
//! Measured (research/README.md, session 19): bunny, horse, rocker-arm and bunny-open, whole
//! and cropped by 10, 30 and 50 %, 3 keys: 48 of 48 found with 0 payload errors; keep one
//! part and crop + simplify 50 %: 36 of 36; 1,000 wrong keys on the whole bunny and 1,000 on
//! its 30 % crop: none found, the check distances binomial.
use crate::align::Frame;
use crate::error::Result;
use crate::key::KeySchedule;
use crate::mesh::{Mesh, cross, dot, norm, sub};
use crate::methods::interface::Common;
use crate::methods::surface::{Filtered, Flavor, Setting, Surface, key_waves, setting};
use crate::progress::Control;
use rayon::prelude::*;
use rustfft::{FftPlanner, num_complex::Complex};
use std::f64::consts::PI;

/// Grid cells per wavelength of the deposit.
const CELLS_PER_WAVELENGTH: f64 = 4.0;
/// Passes of the [1 2 1]/4 blur whose result is the power's local mean (the whitening).
const WHITEN_PASSES: usize = 8;
/// Blur passes of the table the rotations at `STEP` are scored on, and of the first stage's.
const BLUR: usize = 3;
const BLUR1: usize = 8;
/// Half-range (rad) of each rotation vector component about each of the 24 orientations.
const RANGE: f64 = 0.8;
/// The fine and the first stage's rotation steps (rad), and the first stage's survivors.
const STEP: f64 = 0.025;
const STEP1: f64 = 0.05;
const KEEP1: usize = 10_000;
/// Cube-map cells per face edge of the rotations' table of directions.
const FACES: usize = 128;
/// Rotations refined after the fine stage (at least two steps apart), then translated.
const TOP: usize = 16;
const VERIFY: usize = 4;
/// Translations kept per rotation, and hypotheses in all (best F first).
const DELTAS: usize = 4;
pub(crate) const HYPOTHESES: usize = 4;
/// The translation box's half-width, the prior's ball and cone (in S, S and rad). The ball
/// was 0.07 S until the bench's horse cropped by 50 % (seed 1) left the original's centre
/// outside it and outside the cone: 0.12 S finds that copy, 0.15 S leaves room; it adds
/// about a tenth to a wrong key's search on the whole bunny (session 21).
const BOX: f64 = 0.3;
const BALL: f64 = 0.15;
const CONE: f64 = 1.2;
/// The cloud: rotations within `CLOUD_HALF` rad of a hypothesis's (per component, on a grid
/// of `CLOUD_STEP`), read where the first reading fails, for the first `CLOUD_HYPOTHESES`
/// hypotheses whose spectral contrast over the background is at least `CLOUD_MIN`. The gate
/// bounds the time, not what is found: wrong keys reach 1.57-1.63 (session 19), so every
/// cloud reading is counted in p_false (`Search::cloud_readings`).
const CLOUD_HALF: f64 = 0.009;
const CLOUD_STEP: f64 = 0.003;
pub(crate) const CLOUD_HYPOTHESES: usize = 2;
const CLOUD_MIN: f64 = 1.6;
/// Readings of one cloud: (2 · 3 + 1)³.
pub(crate) const CLOUD_READINGS: usize = 343;
/// Most carriers the first stage's 16-bit sums hold (255 a wave).
pub(crate) const MAX_BITS: usize = 256;
/// Sizes ρ searched (the original's S over the suspect's): 0.62 to 1.045 by 0.015.
const NR: usize = 32;

/// The key-independent part of a search on one suspect: its own frame and size, the
/// vertices' positions and weights, the whitened spectrum and the rotations' tables.
/// `crate::detect_many` computes it once for all keys.
pub(crate) struct Spectrum {
    frame: Frame,
    size: f64,
    omega: f64,
    wl: f64,
    /// The used vertices' filtered positions in the frame and their mass × height, by
    /// coordinate in blocks of `LANES`: the direct sums' layout.
    soa: Lanes,
    /// The whitened power (oversampled units: index o along axis d is frequency o / 2 bins),
    /// and the raw power's local mean, which weighs each wave in F.
    power: Vec<f32>,
    wide: Vec<f32>,
    side: [usize; 3],
    ohalf: [i64; 3],
    wscale: [f64; 3],
    /// The blurred power on a cube map of directions × sizes, for the fine and the first
    /// stage, quantised to a byte (1/32 of the whitened mean): one cache line holds a
    /// direction's row of sizes, and the lookups are what the rotations' scoring waits for.
    table: Vec<[u8; NR]>,
    table1: Vec<[u8; NR]>,
    rhos: Vec<f64>,
    /// (unit ray towards the boundary's centroid, cos of the cone's half-angle, ball radius).
    prior: (Option<[f64; 3]>, f64, f64),
    /// The translation grid's cells inside the prior, row by row (the same for every key).
    cells: std::sync::OnceLock<Vec<(usize, Vec<u16>)>>,
}

impl Spectrum {
    /// The spectrum of `surface` (the mesh's own vertices, or its proxy's) with its
    /// analysis `f` in its own frame; `mesh` gives the boundary a cut left.
    pub(crate) fn new(
        mesh: &Mesh,
        surface: Surface,
        f: &Filtered,
        wavelength: f64,
        common: &Common,
        ctl: &Control,
    ) -> Result<Spectrum> {
        let frame = f.frame;
        let s: Setting = setting(surface.in_use, surface.positions, f, &frame, 1);
        let local = |x: [f64; 3]| frame.to_local(x);
        let prior_ray = boundary_centroid(mesh, &local)
            .filter(|b| norm(*b) > 0.0)
            .map(|b| b.map(|x| x / norm(b)));
        let used: Vec<usize> = (0..s.region.len())
            .filter(|&v| s.region[v] != u32::MAX)
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &v in &used {
            for d in 0..3 {
                lo[d] = lo[d].min(s.local[v][d]);
                hi[d] = hi[d].max(s.local[v][d]);
            }
        }
        let wl = wavelength * f.size;
        let delta = wl / CELLS_PER_WAVELENGTH;
        // 5-smooth even lengths: an FFT of a length with a large prime factor (2 × 97,
        // 2 × 103 on the bunny) runs several times slower.
        let smooth = |mut n: usize| loop {
            let mut m = n;
            for p in [2, 3, 5] {
                while m % p == 0 {
                    m /= p;
                }
            }
            if m == 1 && n % 2 == 0 {
                break n;
            }
            n += 1;
        };
        let dims = [0, 1, 2].map(|d| smooth(((hi[d] - lo[d]) / delta).ceil() as usize + 2));
        if dims.iter().product::<usize>() > MAX_GRID_CELLS {
            return Err(crate::error::Error::InvalidParameter(
                "the mesh is too large for the surface-sync method's synchronisation grid at this wavelength",
            ));
        }
        // What the spectrum holds at its peak: the deposit grid and the z pass's two halves
        // (complex), then the shifted transforms and the cube of whitened power, blurred
        // copies and their tables; a call beyond the budget says so before allocating.
        let grid_cells = dims.iter().product::<usize>() as u64;
        let cube_cells = [0, 1, 2]
            .map(|d| {
                let h = (1.1 * f.omega * dims[d] as f64 * delta / (2.0 * PI)).ceil();
                (4.0 * (h + 2.0) + 1.0) as u64
            })
            .iter()
            .product::<u64>();
        let z_cells = grid_cells / dims[2] as u64 * (cube_cells as f64).cbrt().ceil() as u64;
        common.check_budget(
            16 * grid_cells + 32 * z_cells + 48 * cube_cells + 32 * used.len() as u64 + (1 << 22),
        )?;
        let idx = |x: usize, y: usize, z: usize| (x * dims[1] + y) * dims[2] + z;
        let mut grid = vec![Complex::new(0.0, 0.0); dims[0] * dims[1] * dims[2]];
        for &v in &used {
            let w = f.mass[v] * s.height[v];
            for (c, wt) in corners([0, 1, 2].map(|d| (s.local[v][d] - lo[d]) / delta)) {
                let c = c.map(|x| x as usize);
                grid[idx(c[0], c[1], c[2])].re += w * wt;
            }
        }
        ctl.step()?;
        // The spectrum, oversampled twice along each axis: the odd frequencies are the FFTs
        // of the grid times a half-cell phase ramp, one per combination of axes (eight in
        // all), each cut to the cube around the shell |k| <= 1.1 ω (every lookup of the
        // search falls there) with a margin for the whitening, whitened there, and
        // interleaved. The heights are real, so the power is even in k: after the z pass
        // only kz >= 0 is kept (with the whitening blur's reach below 0), and the rest is its
        // point reflection.
        let cells_per_omega = [0, 1, 2].map(|d| f.omega * dims[d] as f64 * delta / (2.0 * PI));
        let half = cells_per_omega.map(|c| (1.1 * c).ceil() as i64 + 2);
        let passes = WHITEN_PASSES as i64;
        let hm = half.map(|h| h + passes + 1);
        let ohalf = half.map(|h| 2 * h);
        let side = ohalf.map(|h| (2 * h + 1) as usize);
        let oidx = |o: [usize; 3]| (o[0] * side[1] + o[1]) * side[2] + o[2];
        let cells = side[0] * side[1] * side[2];
        let mut ocube = vec![0.0f64; cells];
        let mut wide = vec![0.0f32; cells];
        let mut planner = FftPlanner::new();
        let plans = [0, 1, 2].map(|d| planner.plan_fft_forward(dims[d]));
        let zlo = -(passes + 2);
        let sidem = [
            (2 * hm[0] + 1) as usize,
            (2 * hm[1] + 1) as usize,
            (hm[2] - zlo + 1) as usize,
        ];
        let zs: Vec<Vec<Complex<f64>>> = (0..2)
            .map(|sz| fft_axis_range(&grid, dims, 2, sz == 1, zlo, hm[2], &*plans[2]))
            .collect();
        drop(grid);
        let dz = [dims[0], dims[1], sidem[2]];
        let dy = [dims[0], sidem[1], sidem[2]];
        let lo_m = [-hm[0], -hm[1], zlo];
        for sh in 0..8 {
            let sft = [sh & 1, (sh >> 1) & 1, (sh >> 2) & 1];
            let ys = fft_axis(&zs[sft[2]], dz, 1, sft[1] == 1, hm[1], &*plans[1]);
            let g = fft_axis(&ys, dy, 0, sft[0] == 1, hm[0], &*plans[0]);
            drop(ys);
            let cut: Vec<f64> = g.par_iter().map(|c| c.norm_sqr()).collect();
            drop(g);
            // Whitened: the power over its local mean in k (a wide blur).
            let local_mean = blur3(&cut, sidem, WHITEN_PASSES);
            for a in 0..side[0] {
                let ma = a as i64 - ohalf[0];
                if (ma - sft[0] as i64).rem_euclid(2) != 0 {
                    continue;
                }
                for b in 0..side[1] {
                    let mb = b as i64 - ohalf[1];
                    if (mb - sft[1] as i64).rem_euclid(2) != 0 {
                        continue;
                    }
                    for c in ohalf[2] as usize..side[2] {
                        let mc = c as i64 - ohalf[2];
                        if (mc - sft[2] as i64).rem_euclid(2) != 0 {
                            continue;
                        }
                        let m = [ma, mb, mc];
                        let q = [0, 1, 2]
                            .map(|d| ((m[d] - sft[d] as i64).div_euclid(2) - lo_m[d]) as usize);
                        let i = (q[0] * sidem[1] + q[1]) * sidem[2] + q[2];
                        let o = oidx([a, b, c]);
                        ocube[o] = if local_mean[i] > 0.0 {
                            cut[i] / local_mean[i]
                        } else {
                            0.0
                        };
                        wide[o] = local_mean[i] as f32;
                    }
                }
            }
            ctl.step()?;
        }
        drop(zs);
        for a in 0..side[0] {
            for b in 0..side[1] {
                for c in 0..ohalf[2] as usize {
                    let r = [
                        2 * ohalf[0] as usize - a,
                        2 * ohalf[1] as usize - b,
                        2 * ohalf[2] as usize - c,
                    ];
                    ocube[oidx([a, b, c])] = ocube[oidx(r)];
                    wide[oidx([a, b, c])] = wide[oidx(r)];
                }
            }
        }
        // Radially flat: each cell over its shell's mean.
        let bin_of = |i: usize| -> Option<usize> {
            let o = [
                i / (side[1] * side[2]),
                (i / side[2]) % side[1],
                i % side[2],
            ];
            let k = (0..3)
                .map(|d| ((o[d] as i64 - ohalf[d]) as f64 * 0.5 / cells_per_omega[d]).powi(2))
                .sum::<f64>()
                .sqrt();
            shell_bin(k)
        };
        let (mut sum, mut cnt) = (vec![0.0; SHELL_BINS], vec![0usize; SHELL_BINS]);
        for (i, &pw) in ocube.iter().enumerate() {
            if let Some(b) = bin_of(i) {
                sum[b] += pw;
                cnt[b] += 1;
            }
        }
        let profile: Vec<f64> = sum
            .iter()
            .zip(&cnt)
            .map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 })
            .collect();
        let ocube: Vec<f64> = ocube
            .par_iter()
            .enumerate()
            .map(|(i, &pw)| match bin_of(i) {
                Some(b) if profile[b] > 0.0 => pw / profile[b],
                _ => pw,
            })
            .collect();
        let coarse = blur3_even(&ocube, side, BLUR);
        let coarse1 = blur3_even(&ocube, side, BLUR1);
        ctl.step()?;
        let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let (power, coarse, coarse1) = (f32s(&ocube), f32s(&coarse), f32s(&coarse1));
        drop(ocube);
        let wscale = [0, 1, 2].map(|d| dims[d] as f64 * delta / (2.0 * PI) / 0.5);
        let rhos: Vec<f64> = (0..)
            .map(|i| 0.62 + 0.015 * i as f64)
            .take_while(|&r| r <= 1.045)
            .collect();
        debug_assert!(rhos.len() <= NR);
        let table_of = |pw: &[f32]| -> Vec<[u8; NR]> {
            (0..3 * FACES * FACES)
                .into_par_iter()
                .with_min_len(64)
                .map(|cell| {
                    let (a, i, j) = (cell / (FACES * FACES), (cell / FACES) % FACES, cell % FACES);
                    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                    let mut u = [0.0; 3];
                    u[a] = 1.0;
                    u[b] = (i as f64 + 0.5) / FACES as f64 * 2.0 - 1.0;
                    u[c] = (j as f64 + 0.5) / FACES as f64 * 2.0 - 1.0;
                    let l = norm(u);
                    let u = u.map(|x| x / l);
                    debug_assert_eq!(cell_of(u), cell);
                    let mut row = [0u8; NR];
                    for (r, &rho) in rhos.iter().enumerate() {
                        let k = u.map(|x| x * rho * f.omega);
                        row[r] = (cube_at(pw, side, ohalf, wscale, k) * 32.0)
                            .round()
                            .min(255.0) as u8;
                    }
                    row
                })
                .collect()
        };
        let (table, table1) = (table_of(&coarse), table_of(&coarse1));
        ctl.step()?;
        Ok(Spectrum {
            frame,
            size: f.size,
            omega: f.omega,
            wl,
            soa: Lanes::new(
                &used.iter().map(|&v| s.local[v]).collect::<Vec<_>>(),
                &used
                    .iter()
                    .map(|&v| f.mass[v] * s.height[v])
                    .collect::<Vec<_>>(),
            ),
            power,
            wide,
            side,
            ohalf,
            wscale,
            table,
            table1,
            rhos,
            prior: (prior_ray, CONE.cos(), BALL * f.size),
            cells: std::sync::OnceLock::new(),
        })
    }

    /// Units of progress `new` reports: the deposit, the eight shifted transforms, the
    /// whitening and the tables.
    pub(crate) const STEPS: usize = 11;

    /// The whitened power at wavevector k (trilinear; 0 outside the cube).
    fn lookup(&self, pw: &[f32], k: [f64; 3]) -> f64 {
        cube_at(pw, self.side, self.ohalf, self.wscale, k)
    }
}

/// Most cells of the deposit grid (a mesh elongated far beyond its radius of gyration would
/// otherwise ask for more memory than any machine has): 2^27 complex values, 2 GiB.
const MAX_GRID_CELLS: usize = 1 << 27;

/// The length-weighted centroid of the boundary edges (edges of one face), in the frame
/// `local` maps to; `None` for a closed mesh.
fn boundary_centroid(mesh: &Mesh, local: &dyn Fn([f64; 3]) -> [f64; 3]) -> Option<[f64; 3]> {
    let p = mesh.positions();
    let (mut acc, mut len) = ([0.0; 3], 0.0);
    for (a, b) in boundary_edges(mesh) {
        let (pa, pb) = (p[a as usize], p[b as usize]);
        let l = norm(sub(pa, pb));
        let mid = local([0, 1, 2].map(|d| 0.5 * (pa[d] + pb[d])));
        for d in 0..3 {
            acc[d] += l * mid[d];
        }
        len += l;
    }
    (len > 0.0).then(|| acc.map(|x| x / len))
}

/// Whether the mesh has an edge of one face (a cut leaves them).
pub(crate) fn has_boundary(mesh: &Mesh) -> bool {
    !boundary_edges(mesh).is_empty()
}

/// The edges of one face, sorted (so that sums over them do not depend on the thread count).
fn boundary_edges(mesh: &Mesh) -> Vec<(u32, u32)> {
    let mut edges: Vec<(u32, u32)> = mesh
        .triangles()
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
        .collect();
    edges.par_sort_unstable();
    let mut out = vec![];
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j] == edges[i] {
            j += 1;
        }
        if j - i == 1 {
            out.push(edges[i]);
        }
        i = j;
    }
    out
}

/// The cube-map cell of a unit direction (three faces: the power of real heights is even).
fn cell_of(u: [f64; 3]) -> usize {
    let hn = 0.5 * FACES as f64;
    let (ax, ay, az) = (u[0].abs(), u[1].abs(), u[2].abs());
    let (a, b, c) = if ax >= ay && ax >= az {
        (0, 1, 2)
    } else if ay >= az {
        (1, 2, 0)
    } else {
        (2, 0, 1)
    };
    let inv = hn / u[a];
    let t = |x: f64| ((x * inv + hn) as usize).min(FACES - 1);
    (a * FACES + t(u[b])) * FACES + t(u[c])
}

/// One hypothesis: orientation, rotation vector, size ratio ρ, translation δ (in the
/// suspect's frame) and F.
#[derive(Clone, Copy)]
struct Hyp {
    f: f64,
    o: usize,
    th: [f64; 3],
    rho: f64,
    dl: [f64; 3],
    /// The spectral score over the background (the rotation search's contrast).
    contrast: f64,
}

/// A hypothesis refined: the original's frame and size it implies.
pub(crate) struct Refined {
    pub frame: Frame,
    pub size: f64,
}

/// One key's search on a `Spectrum`: its hypotheses, best F first.
pub(crate) struct Search<'s> {
    spec: &'s Spectrum,
    /// (direction, phase, bit) of every wave.
    waves: Vec<([f64; 3], f64, usize)>,
    bits: usize,
    check_bits: usize,
    /// The carrier counts read (ascending, the last `bits`): the rotations and translations
    /// are scored on the waves of one of them (`scored_waves`); every longer layout begins
    /// with a shorter one's waves (`key_waves` and the scramble are prefixes of the longer).
    counts: Vec<usize>,
    scramble: Vec<bool>,
    orients: Vec<M3>,
    hyps: Vec<Hyp>,
}

impl<'s> Search<'s> {
    /// The rotation search and the translations (steps 2-3 of the module's list) for the
    /// key's marks of `counts` carriers (ascending), `check_bits` of them the check value:
    /// one search for every payload length these hold.
    pub(crate) fn new(
        spec: &'s Spectrum,
        ks: &KeySchedule,
        counts: &[usize],
        check_bits: usize,
        ctl: &Control,
    ) -> Result<Search<'s>> {
        let bits = *counts.last().expect("at least one count");
        let scored = scored_waves(counts);
        let waves: Vec<([f64; 3], f64, usize)> = key_waves(ks, bits, &Flavor::SPREAD)
            .into_iter()
            .enumerate()
            .flat_map(|(j, w)| w.into_iter().map(move |(d, ph)| (d, ph, j)))
            .collect();
        assert!(waves.len() <= MAX_BITS, "validated by the method");
        let orients = orientations();
        let nr = spec.rhos.len();
        let dirs: Vec<[f64; 3]> = waves[..scored].iter().map(|w| w.0).collect();
        // Every wave's cell first, then the rows, so that the table's cache misses overlap;
        // 16-bit sums (at most 255 a wave, `MAX_BITS` waves) are exact.
        let score_of = |table: &[[u8; NR]], mm: M3| -> (f32, u8) {
            let mut cells = [0u32; MAX_BITS];
            for (c, d) in cells.iter_mut().zip(&dirs) {
                *c = cell_of(apply(mm, *d)) as u32;
            }
            let mut acc = [0u16; NR];
            for &c in &cells[..dirs.len()] {
                let row = &table[c as usize];
                for k in 0..NR {
                    acc[k] += row[k] as u16;
                }
            }
            let (r, v) = acc[..nr]
                .iter()
                .enumerate()
                .fold((0, 0), |b, (r, &v)| if v > b.1 { (r, v) } else { b });
            (v as f32 / 32.0, r as u8)
        };
        let m = (RANGE / STEP).round() as i64;
        let w = (2 * m + 1) as usize;
        let per = w.pow(3);
        let candidate = |i: usize| -> (usize, [f64; 3]) {
            let (o, r) = (i / per, i % per);
            let abc = [r / (w * w), (r / w) % w, r % w];
            (o, abc.map(|x| (x as i64 - m) as f64 * STEP))
        };
        let score_at = |i: usize| -> (f32, u8) {
            let (o, th) = candidate(i);
            score_of(&spec.table, matmul(rotation(th), orients[o]))
        };
        // Every rotation at STEP1 on the table blurred BLUR1 times, then the KEEP1 best at
        // STEP about each (the cells of STEP1 cover).
        let ratio = (STEP1 / STEP).round() as i64;
        let m1 = m / ratio;
        let w1 = (2 * m1 + 1) as usize;
        let per1 = w1.pow(3);
        let s1: Vec<f32> = (0..orients.len() * per1)
            .into_par_iter()
            .with_min_len(256)
            .map(|i| {
                let (o, r) = (i / per1, i % per1);
                let abc = [r / (w1 * w1), (r / w1) % w1, r % w1];
                let th = abc.map(|x| ((x as i64 - m1) * ratio) as f64 * STEP);
                score_of(&spec.table1, matmul(rotation(th), orients[o])).0
            })
            .collect();
        ctl.step()?;
        let keep1 = KEEP1.min(s1.len() - 1);
        let mut top1: Vec<usize> = (0..s1.len()).collect();
        top1.select_nth_unstable_by(keep1, |&a, &b| s1[b].total_cmp(&s1[a]).then(a.cmp(&b)));
        top1.truncate(keep1);
        let wi = w as i64;
        let mut cands: Vec<usize> = top1
            .iter()
            .flat_map(|&i| {
                let (o, r) = (i / per1, i % per1);
                let abc = [r / (w1 * w1), (r / w1) % w1, r % w1].map(|x| (x as i64 - m1) * ratio);
                let h = ratio - 1;
                let mut out = vec![];
                for da in -h..=h {
                    for db in -h..=h {
                        for dc in -h..=h {
                            let q = [abc[0] + da, abc[1] + db, abc[2] + dc];
                            if q.iter().all(|x| x.abs() <= m) {
                                let r = ((q[0] + m) * wi + q[1] + m) * wi + q[2] + m;
                                out.push(o * per + r as usize);
                            }
                        }
                    }
                }
                out
            })
            .collect();
        cands.sort_unstable();
        cands.dedup();
        let scores: Vec<(f32, u8)> = cands.par_iter().map(|&i| score_at(i)).collect();
        // The background: the median score over every 61st rotation of the fine grid.
        let mut sample: Vec<f32> = (0..orients.len() * per)
            .step_by(61)
            .collect::<Vec<_>>()
            .par_iter()
            .map(|&i| score_at(i).0)
            .collect();
        let mid = sample.len() / 2;
        let background = *sample.select_nth_unstable_by(mid, f32::total_cmp).1 as f64;
        ctl.step()?;
        let keep = 4000.min(scores.len() - 1);
        let mut best: Vec<usize> = (0..scores.len()).collect();
        let by_score = |a: &usize, b: &usize| scores[*b].0.total_cmp(&scores[*a].0).then(a.cmp(b));
        best.select_nth_unstable_by(keep, by_score);
        best.truncate(keep);
        best.sort_by(by_score);
        // The top candidates, at least two steps apart (or in another orientation).
        let mut picked: Vec<(usize, [f64; 3], f64)> = vec![];
        for &i in &best {
            if picked.len() >= TOP {
                break;
            }
            let (o, th) = candidate(cands[i]);
            if !picked
                .iter()
                .any(|q| q.0 == o && (0..3).all(|k| (q.1[k] - th[k]).abs() <= 2.0 * STEP + 1e-9))
            {
                picked.push((o, th, spec.rhos[scores[i].1 as usize]));
            }
        }
        let objective = |o: usize, th: [f64; 3], rho: f64| -> f64 {
            let mm = matmul(rotation(th), orients[o]);
            waves[..scored]
                .iter()
                .map(|(d, _, _)| {
                    spec.lookup(&spec.power, apply(mm, *d).map(|x| x * rho * spec.omega))
                })
                .sum()
        };
        // Each on the unblurred power, at two levels of (rotation, size) steps.
        let refine = |o: usize, mut th: [f64; 3], mut rho: f64| -> (f64, [f64; 3], f64) {
            let mut val = 0.0;
            for (tr, ts, rr, rs) in [
                (0.02, 0.005, 0.015, 0.005),
                (0.005, 0.00125, 0.005, 0.00125),
            ] {
                let mr = (rr / rs) as i64;
                let local: Vec<([f64; 3], f64)> = cube(th, tr, ts)
                    .into_iter()
                    .flat_map(|t2| (-mr..=mr).map(move |r| (t2, rho + r as f64 * rs)))
                    .collect();
                (val, th, rho) = local
                    .par_iter()
                    .map(|&(t2, r2)| (objective(o, t2, r2), t2, r2))
                    .reduce(
                        || (f64::NEG_INFINITY, [0.0; 3], 0.0),
                        |a, b| {
                            if b.0 > a.0 || (b.0 == a.0 && (b.1, b.2) < (a.1, a.2)) {
                                b
                            } else {
                                a
                            }
                        },
                    );
            }
            (val, th, rho)
        };
        let mut refined: Vec<(f64, usize, [f64; 3], f64)> = picked
            .iter()
            .map(|c| {
                let (v, th, rho) = refine(c.0, c.1, c.2);
                (v, c.0, th, rho)
            })
            .collect();
        refined.sort_by(|a, b| b.0.total_cmp(&a.0));
        ctl.step()?;
        let mut search = Search {
            spec,
            scramble: ks.scramble(bits),
            waves,
            bits,
            check_bits,
            counts: counts.to_vec(),
            orients,
            hyps: vec![],
        };
        let mut tried: Vec<Hyp> = vec![];
        for c in refined.iter().take(VERIFY) {
            for (fv, dl) in search.translations(c.1, c.2, c.3) {
                tried.push(Hyp {
                    f: fv,
                    o: c.1,
                    th: c.2,
                    rho: c.3,
                    dl,
                    contrast: c.0 / background,
                });
            }
        }
        ctl.step()?;
        tried.sort_by(|a, b| b.f.total_cmp(&a.f));
        tried.truncate(HYPOTHESES);
        search.hyps = tried;
        Ok(search)
    }

    /// Units of progress `new` reports.
    pub(crate) const STEPS: usize = 4;

    /// The hypotheses found (at most `HYPOTHESES`).
    pub(crate) fn len(&self) -> usize {
        self.hyps.len()
    }

    /// Cloud readings hypothesis `i` may make (`CLOUD_MIN`): what a wrong key's search
    /// reads at most, for p_false.
    pub(crate) fn cloud_budget(&self, i: usize) -> usize {
        if i < CLOUD_HYPOTHESES && self.hyps[i].contrast >= CLOUD_MIN {
            CLOUD_READINGS * self.counts.len()
        } else {
            0
        }
    }

    /// The wavevectors of the first `n` waves under a hypothesis.
    fn wavevectors(&self, o: usize, th: [f64; 3], rho: f64, n: usize) -> Vec<[f64; 3]> {
        let mm = matmul(rotation(th), self.orients[o]);
        self.waves[..n]
            .iter()
            .map(|(d, _, _)| apply(mm, *d).map(|x| x * rho * self.spec.omega))
            .collect()
    }

    /// The waves' complex correlations for a hypothesis (direct sums over the vertices), with
    /// the key's phases folded in, each over the square root of the surface's own power about
    /// its wavevector (the spectrum's local mean): F = Σ_j C_j² then weighs each wave by its
    /// noise, where raw F let the waves on the strongest background decide the centre.
    fn sums(&self, ks: &[[f64; 3]]) -> Vec<(f64, f64)> {
        let spec = self.spec;
        ks.par_iter()
            .zip(&self.waves)
            .map(|(k, (_, ph, _))| {
                let (re, im) = spec.soa.correlation(*k, *ph);
                let p = spec.lookup(&spec.wide, *k);
                let w = if p > 0.0 { 1.0 / p.sqrt() } else { 0.0 };
                (re * w, im * w)
            })
            .collect()
    }

    /// C_j at centre δ: each bit's waves' Re(z e^{i k·δ}), the correlation with
    /// cos(k·(x - δ) + φ), for the bits of the waves `ks` holds.
    fn bit_correlations(&self, ks: &[[f64; 3]], z: &[(f64, f64)], dl: [f64; 3]) -> Vec<f64> {
        let mut c = vec![0.0; self.bits];
        for (i, (_, _, j)) in self.waves[..ks.len()].iter().enumerate() {
            let (sn, cs) = sincos_fast(dot(ks[i], dl));
            c[*j] += z[i].0 * cs - z[i].1 * sn;
        }
        c
    }

    /// F(δ) = Σ_j C_j(δ)²: the centre δ that makes each bit's waves add up.
    fn fval(&self, ks: &[[f64; 3]], z: &[(f64, f64)], dl: [f64; 3]) -> f64 {
        self.bit_correlations(ks, z, dl).iter().map(|x| x * x).sum()
    }

    /// The best F from `start` over cubes of (half-width, step), each about the last best.
    fn climb(
        &self,
        ks: &[[f64; 3]],
        z: &[(f64, f64)],
        start: [f64; 3],
        levels: &[(f64, f64)],
    ) -> (f64, [f64; 3]) {
        let mut r = (0.0, start);
        for &(half, st) in levels {
            r = cube(r.1, half, st)
                .par_iter()
                .map(|&q| (self.fval(ks, z, q), q))
                .reduce(
                    || (f64::NEG_INFINITY, [0.0; 3]),
                    |a, b| {
                        if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                            b
                        } else {
                            a
                        }
                    },
                );
        }
        r
    }

    /// The translations of a rotation: F over the box on a grid of wl/8 within the prior,
    /// its best few local maxima (wl/2 apart), each climbed.
    fn translations(&self, o: usize, th: [f64; 3], rho: f64) -> Vec<(f64, [f64; 3])> {
        let ks = self.wavevectors(o, th, rho, scored_waves(&self.counts));
        let z = self.sums(&ks);
        let wl = self.spec.wl;
        let st = wl / 8.0;
        let box_ = BOX * self.spec.size;
        let m = (box_ / st).round() as i64;
        let w = (2 * m + 1) as usize;
        let keep = (DELTAS * 400).min(w * w * w - 1).max(1);
        let first = self.top_cells(&ks, &z, m, st, box_, keep);
        let at = |t: usize| [t / (w * w), (t / w) % w, t % w].map(|x| (x as i64 - m) as f64 * st);
        let mut seeds: Vec<[f64; 3]> = vec![];
        for &t in &first {
            if seeds.len() >= DELTAS {
                break;
            }
            let q = at(t);
            if seeds.iter().all(|s| norm(sub(*s, q)) > wl / 2.0) {
                seeds.push(q);
            }
        }
        seeds
            .iter()
            .map(|&d0| {
                self.climb(
                    &ks,
                    &z,
                    d0,
                    &[(wl / 8.0, wl / 40.0), (wl / 40.0, wl / 200.0)],
                )
            })
            .collect()
    }

    /// The `keep` best cells of F over the translation grid (index (a w + b) w + c), as
    /// matrix products: with one wave per bit, F(δ) = Σ_i Re(z_i e^{i k_i·δ})² =
    /// ½ Σ_i |z_i|² + ½ Re Σ_i z_i² e^{2i k_i·δ} is linear in the doubled phases, which factor
    /// per axis, so row (a, b) of the grid is u(a, b)·E with u_i = z_i² e^{2i(k_ix x_a +
    /// k_iy y_b)} and E_ic = e^{2i k_iz z_c}: a block of rows is one GEMM instead of a scalar
    /// loop per cell. Each block keeps only its best cells, so the grid is never stored.
    fn top_cells(
        &self,
        ks: &[[f64; 3]],
        z: &[(f64, f64)],
        m: i64,
        st: f64,
        box_: f64,
        keep: usize,
    ) -> Vec<usize> {
        use nalgebra::DMatrix;
        let w = (2 * m + 1) as usize;
        let nw = ks.len();
        let c0 = 0.5 * z.iter().map(|z| z.0 * z.0 + z.1 * z.1).sum::<f64>();
        // e^{2i k_d x_t}: [d][t * nw + i].
        let ph: Vec<Vec<(f64, f64)>> = (0..3)
            .map(|d| {
                (0..w)
                    .flat_map(|t| {
                        let x = (t as i64 - m) as f64 * st;
                        ks.iter().map(move |k| {
                            let (sn, cs) = (2.0 * k[d] * x).sin_cos();
                            (cs, sn)
                        })
                    })
                    .collect()
            })
            .collect();
        let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        let e = DMatrix::<f64>::from_fn(2 * nw, w, |r, c| {
            let v = ph[2][c * nw + r % nw];
            if r < nw { v.0 } else { v.1 }
        });
        // The prior's cells, row by row: the same for every hypothesis and key.
        let (ray, cos_h, ball) = self.spec.prior;
        let cells = self.spec.cells.get_or_init(|| {
            let inside = |a: usize, b: usize, c: usize| -> bool {
                let q = [a, b, c].map(|x| (x as i64 - m) as f64 * st);
                let r = norm(q);
                let in_cone = ray.is_some_and(|u| dot(q, u) >= cos_h * r);
                r <= box_ && (r <= ball || in_cone)
            };
            (0..w * w)
                .into_par_iter()
                .filter_map(|ab| {
                    let cs: Vec<u16> = (0..w)
                        .filter(|&c| inside(ab / w, ab % w, c))
                        .map(|c| c as u16)
                        .collect();
                    (!cs.is_empty()).then_some((ab, cs))
                })
                .collect()
        });
        const BLOCK: usize = 256;
        let sq: Vec<(f64, f64)> = z.iter().map(|&x| mul(x, x)).collect();
        let by = |a: &(f64, usize), b: &(f64, usize)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
        let mut best: Vec<(f64, usize)> = cells
            .par_chunks(BLOCK)
            .flat_map_iter(|chunk| {
                let u = DMatrix::<f64>::from_fn(chunk.len(), 2 * nw, |r, i| {
                    let (a, b) = (chunk[r].0 / w, chunk[r].0 % w);
                    let j = i % nw;
                    let v = mul(mul(sq[j], ph[0][a * nw + j]), ph[1][b * nw + j]);
                    if i < nw { v.0 } else { -v.1 }
                });
                let g = &u * &e;
                let mut out: Vec<(f64, usize)> = vec![];
                for (r, (ab, cs)) in chunk.iter().enumerate() {
                    for &c in cs {
                        let c = c as usize;
                        out.push((c0 + 0.5 * g[(r, c)], ab * w + c));
                    }
                }
                if out.len() > keep {
                    out.select_nth_unstable_by(keep, by);
                    out.truncate(keep);
                }
                out.into_iter()
            })
            .collect();
        if best.len() > keep {
            best.select_nth_unstable_by(keep, by);
            best.truncate(keep);
        }
        best.sort_by(by);
        best.into_iter().map(|x| x.1).collect()
    }

    /// Whether the synchronisation's own reading at (wavevectors, sums, δ) of every wave
    /// passes the check value at one of the counts: the signs of its first M C_j,
    /// unscrambled, the payload's check bits matching (one reading per count, false-alarm
    /// probability 2^-c each).
    fn passes(&self, ks: &[[f64; 3]], z: &[(f64, f64)], dl: [f64; 3]) -> bool {
        let c = self.check_bits;
        if c == 0 {
            return false;
        }
        let carried: Vec<bool> = self
            .bit_correlations(ks, z, dl)
            .iter()
            .zip(&self.scramble)
            .map(|(&v, &s)| (v > 0.0) ^ s)
            .collect();
        self.counts.iter().any(|&m| {
            let l = m - c;
            crate::verdict::check_value(&carried[..l], c) == carried[l..m]
        })
    }

    /// Hypothesis `i` refined on F (a coordinate search on rotation and size, each step's
    /// value the translation-fitted F), then read by its own check value and, where that
    /// fails and the gate allows, by the cloud about it: the first cloud rotation that
    /// passes is taken. The statistic's maximum sits off the truth by the noise (horse, crop
    /// 30 %: 0.009 rad, 3 bits wrong, where the truth reads all).
    pub(crate) fn refine(&self, i: usize) -> Refined {
        let Hyp {
            f: f0,
            o,
            mut th,
            mut rho,
            mut dl,
            ..
        } = self.hyps[i];
        let wl = self.spec.wl;
        let near = |th: [f64; 3], rho: f64, start: [f64; 3]| -> (f64, [f64; 3]) {
            let ks = self.wavevectors(o, th, rho, scored_waves(&self.counts));
            let z = self.sums(&ks);
            self.climb(
                &ks,
                &z,
                start,
                &[(wl / 8.0, wl / 32.0), (wl / 32.0, wl / 160.0)],
            )
        };
        let mut fbest = f0;
        let (mut ht, mut hr) = (0.004, 0.002);
        for _ in 0..3 {
            for param in 0..4 {
                for sign in [1.0, -1.0] {
                    loop {
                        let (mut t2, mut r2) = (th, rho);
                        if param < 3 {
                            t2[param] += sign * ht;
                        } else {
                            r2 += sign * hr;
                        }
                        let (fv, d2) = near(t2, r2, dl);
                        if fv > fbest {
                            (fbest, th, rho, dl) = (fv, t2, r2, d2);
                        } else {
                            break;
                        }
                    }
                }
            }
            ht /= 2.0;
            hr /= 2.0;
        }
        let ks0 = self.wavevectors(o, th, rho, self.bits);
        let z0 = self.sums(&ks0);
        if !self.passes(&ks0, &z0, dl) && self.cloud_budget(i) > 0 {
            let mut pts = cube([0.0; 3], CLOUD_HALF, CLOUD_STEP);
            pts.sort_by(|a, b| norm(*a).total_cmp(&norm(*b)));
            for off in &pts {
                let t2 = [0, 1, 2].map(|k| th[k] + off[k]);
                let ks2 = self.wavevectors(o, t2, rho, self.bits);
                let z2 = self.sums(&ks2);
                let first = scored_waves(&self.counts);
                let (_, d2) =
                    self.climb(&ks2[..first], &z2[..first], dl, &[(wl / 16.0, wl / 80.0)]);
                if self.passes(&ks2, &z2, d2) {
                    (th, dl) = (t2, d2);
                    break;
                }
            }
        }
        // The original's frame: axes A_o = Q A_s with Q^T = Rot(θ) G, centre c_s + A_s^T δ.
        let spec = self.spec;
        let mm = matmul(rotation(th), self.orients[o]);
        let a_s = spec.frame.axes;
        let mut frame = spec.frame;
        for r in 0..3 {
            frame.axes[r] = [0, 1, 2].map(|d| (0..3).map(|k| mm[k][r] * a_s[k][d]).sum());
        }
        frame.centre = [0, 1, 2]
            .map(|d| spec.frame.centre[d] + (0..3).map(|k| a_s[k][d] * dl[k]).sum::<f64>());
        Refined {
            frame,
            size: spec.size / rho,
        }
    }
}

/// The waves a search for the marks of `counts` carriers (ascending) scores its rotations and
/// translations on: the middle count's. Scored on P waves, a mark of M carriers sums
/// min(M, P) peaks over the noise of P, so its contrast goes as min(M, P) / √P: with 64, 80
/// and 96 the middle count loses at most a tenth for any of them (64 lost a fifth for 96,
/// and the bunny's part kept of a 48-bit mark, seed 51, was lost at 64 but found at 80).
fn scored_waves(counts: &[usize]) -> usize {
    counts[counts.len() / 2]
}

/// Vertices per block of the direct sums: each lane sums its own vertices, and the lanes are
/// added in a fixed order, so the sums are the same with or without AVX (which runs a block
/// as one instruction; there is no FMA, whose single rounding would change them) and on every
/// thread count.
const LANES: usize = 4;

/// Positions and weights by coordinate, zero-padded to whole blocks (a zero weight adds 0).
struct Lanes {
    x: Vec<[f64; LANES]>,
    y: Vec<[f64; LANES]>,
    z: Vec<[f64; LANES]>,
    w: Vec<[f64; LANES]>,
}

impl Lanes {
    fn new(pts: &[[f64; 3]], wts: &[f64]) -> Lanes {
        let n = pts.len().div_ceil(LANES);
        let block = |f: &dyn Fn(usize) -> f64| -> Vec<[f64; LANES]> {
            (0..n)
                .map(|b| {
                    std::array::from_fn(|l| {
                        let i = b * LANES + l;
                        if i < pts.len() { f(i) } else { 0.0 }
                    })
                })
                .collect()
        };
        Lanes {
            x: block(&|i| pts[i][0]),
            y: block(&|i| pts[i][1]),
            z: block(&|i| pts[i][2]),
            w: block(&|i| wts[i]),
        }
    }

    /// Σ_v w_v e^{-i(k·x_v + φ)} as (re, im).
    fn correlation(&self, k: [f64; 3], ph: f64) -> (f64, f64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the feature is present on this CPU.
            return unsafe { self.correlation_avx(k, ph) };
        }
        self.correlation_lanes(k, ph)
    }

    /// `correlation_lanes` with the four lanes in one register: the same operations in the
    /// same order (`sincos_fast`'s, term by term), so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn correlation_avx(&self, k: [f64; 3], ph: f64) -> (f64, f64) {
        use std::arch::x86_64::*;
        const MAGIC: f64 = 6_755_399_441_055_744.0;
        let c = _mm256_set1_pd;
        let (k0, k1, k2, vph) = (c(k[0]), c(k[1]), c(k[2]), c(ph));
        let (mut re, mut im) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        // SAFETY: each block is LANES contiguous f64.
        let ld = |v: &[f64; LANES]| unsafe { _mm256_loadu_pd(v.as_ptr()) };
        for b in 0..self.w.len() {
            let x = _mm256_add_pd(
                _mm256_add_pd(
                    _mm256_add_pd(
                        _mm256_mul_pd(k0, ld(&self.x[b])),
                        _mm256_mul_pd(k1, ld(&self.y[b])),
                    ),
                    _mm256_mul_pd(k2, ld(&self.z[b])),
                ),
                vph,
            );
            let t = _mm256_mul_pd(x, c(0.5 / PI));
            let t = _mm256_sub_pd(t, _mm256_sub_pd(_mm256_add_pd(t, c(MAGIC)), c(MAGIC)));
            let a = _mm256_mul_pd(t, c(PI));
            let a2 = _mm256_mul_pd(a, a);
            // Horner from the innermost term out, as `sincos_fast` writes it.
            let horner = |coef: &[f64]| {
                let mut acc = c(coef[coef.len() - 1]);
                for &q in coef[..coef.len() - 1].iter().rev() {
                    acc = _mm256_add_pd(c(q), _mm256_mul_pd(a2, acc));
                }
                acc
            };
            let sn = _mm256_mul_pd(a, horner(&SIN_TERMS));
            let cs = horner(&COS_TERMS);
            let sin2 = _mm256_mul_pd(_mm256_mul_pd(c(2.0), sn), cs);
            let cos2 = _mm256_sub_pd(_mm256_mul_pd(cs, cs), _mm256_mul_pd(sn, sn));
            let w = ld(&self.w[b]);
            re = _mm256_add_pd(re, _mm256_mul_pd(w, cos2));
            im = _mm256_sub_pd(im, _mm256_mul_pd(w, sin2));
        }
        let (mut r, mut i) = ([0.0; LANES], [0.0; LANES]);
        // SAFETY: r and i are LANES f64 each.
        unsafe {
            _mm256_storeu_pd(r.as_mut_ptr(), re);
            _mm256_storeu_pd(i.as_mut_ptr(), im);
        }
        ((r[0] + r[1]) + (r[2] + r[3]), (i[0] + i[1]) + (i[2] + i[3]))
    }

    #[inline(always)]
    fn correlation_lanes(&self, k: [f64; 3], ph: f64) -> (f64, f64) {
        let (mut re, mut im) = ([0.0; LANES], [0.0; LANES]);
        for b in 0..self.w.len() {
            let (x, y, z, w) = (&self.x[b], &self.y[b], &self.z[b], &self.w[b]);
            for l in 0..LANES {
                let (sn, cs) = sincos_fast(k[0] * x[l] + k[1] * y[l] + k[2] * z[l] + ph);
                re[l] += w[l] * cs;
                im[l] -= w[l] * sn;
            }
        }
        (
            (re[0] + re[1]) + (re[2] + re[3]),
            (im[0] + im[1]) + (im[2] + im[3]),
        )
    }
}

/// sin x and cos x without a library call: x reduced to a turn by rounding (the magic-number
/// add, exact under IEEE round-to-nearest), the half angle's Taylor series to degree 12, then the
/// double-angle formulas: error at most 1.2e-7 (the sine's a^13 / 13! term, doubled; far below
/// what a correlation of noisy heights resolves). About five times faster than `sin_cos` in the
/// synchronisation's direct sums, and the same on every machine.
#[inline(always)]
fn sincos_fast(x: f64) -> (f64, f64) {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let t = x * (0.5 / PI);
    let t = t - ((t + MAGIC) - MAGIC);
    let a = t * PI;
    let a2 = a * a;
    let horner = |coef: &[f64]| {
        let mut acc = coef[coef.len() - 1];
        for &q in coef[..coef.len() - 1].iter().rev() {
            acc = q + a2 * acc;
        }
        acc
    };
    let (s, c) = (a * horner(&SIN_TERMS), horner(&COS_TERMS));
    (2.0 * s * c, c * c - s * s)
}

/// The Taylor coefficients of sin(a)/a and cos(a) in a², lowest first.
const SIN_TERMS: [f64; 6] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
];
const COS_TERMS: [f64; 7] = [
    1.0,
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
];

/// The FFT along `axis` of a box of values (row-major, `dims`), each line first multiplied by
/// the half-cell ramp e^{-iπ t/n} when `shift` (its odd frequencies), and only the frequencies
/// -keep..=keep kept, in that order: the box's `axis` becomes 2 keep + 1 long.
fn fft_axis(
    src: &[rustfft::num_complex::Complex<f64>],
    dims: [usize; 3],
    axis: usize,
    shift: bool,
    keep: i64,
    plan: &dyn rustfft::Fft<f64>,
) -> Vec<rustfft::num_complex::Complex<f64>> {
    fft_axis_range(src, dims, axis, shift, -keep, keep, plan)
}

/// `fft_axis` keeping the frequencies lo..=hi.
fn fft_axis_range(
    src: &[rustfft::num_complex::Complex<f64>],
    dims: [usize; 3],
    axis: usize,
    shift: bool,
    lo: i64,
    hi: i64,
    plan: &dyn rustfft::Fft<f64>,
) -> Vec<rustfft::num_complex::Complex<f64>> {
    use rustfft::num_complex::Complex;
    let n = dims[axis];
    let mut out_dims = dims;
    out_dims[axis] = (hi - lo + 1) as usize;
    let stride = [dims[1] * dims[2], dims[2], 1];
    let ostride = [out_dims[1] * out_dims[2], out_dims[2], 1];
    let (b, c) = match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let ramp: Vec<Complex<f64>> = (0..n)
        .map(|t| {
            let a = -std::f64::consts::PI * t as f64 / n as f64;
            if shift {
                Complex::new(a.cos(), a.sin())
            } else {
                Complex::new(1.0, 0.0)
            }
        })
        .collect();
    let lines: Vec<Vec<Complex<f64>>> = (0..dims[b] * dims[c])
        .into_par_iter()
        .map(|l| {
            let (ib, ic) = (l / dims[c], l % dims[c]);
            let start = ib * stride[b] + ic * stride[c];
            let mut line: Vec<Complex<f64>> = (0..n)
                .map(|t| src[start + t * stride[axis]] * ramp[t])
                .collect();
            plan.process(&mut line);
            (lo..=hi)
                .map(|m| line[m.rem_euclid(n as i64) as usize])
                .collect()
        })
        .collect();
    let mut out = vec![Complex::new(0.0, 0.0); out_dims[0] * out_dims[1] * out_dims[2]];
    for (l, line) in lines.iter().enumerate() {
        let (ib, ic) = (l / dims[c], l % dims[c]);
        let start = ib * ostride[b] + ic * ostride[c];
        for (t, x) in line.iter().enumerate() {
            out[start + t * ostride[axis]] = *x;
        }
    }
    out
}

/// `blur3` of a box symmetric under reflection through its centre cell (a power spectrum):
/// only the half z >= centre is blurred (from the kernel's reach below it), and the rest is
/// its reflection.
fn blur3_even(src: &[f64], dims: [usize; 3], passes: usize) -> Vec<f64> {
    if dims[2] % 2 == 0 {
        return blur3(src, dims, passes);
    }
    let oh = dims[2] / 2;
    let z0 = oh.saturating_sub(passes);
    let nz = dims[2] - z0;
    let sub: Vec<f64> = (0..dims[0] * dims[1])
        .flat_map(|ab| src[ab * dims[2] + z0..(ab + 1) * dims[2]].iter().copied())
        .collect();
    let bl = blur3(&sub, [dims[0], dims[1], nz], passes);
    let mut out = vec![0.0; src.len()];
    for ab in 0..dims[0] * dims[1] {
        out[ab * dims[2] + oh..(ab + 1) * dims[2]]
            .copy_from_slice(&bl[ab * nz + oh - z0..(ab + 1) * nz]);
    }
    let n = src.len();
    for ab in 0..dims[0] * dims[1] {
        for z in 0..oh {
            let i = ab * dims[2] + z;
            out[i] = out[n - 1 - i];
        }
    }
    out
}

/// A separable convolution of a box of values (zero outside) with a binomial kernel of
/// `passes` [1 2 1]/4 steps along each axis.
fn blur3(src: &[f64], dims: [usize; 3], passes: usize) -> Vec<f64> {
    let mut kern = vec![1.0f64];
    for _ in 0..passes {
        let mut k2 = vec![0.0; kern.len() + 2];
        for (i, &x) in kern.iter().enumerate() {
            k2[i] += 0.25 * x;
            k2[i + 1] += 0.5 * x;
            k2[i + 2] += 0.25 * x;
        }
        kern = k2;
    }
    let stride = [dims[1] * dims[2], dims[2], 1];
    let mut a = src.to_vec();
    for axis in 0..3 {
        let (b, c) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let n = dims[axis];
        let start = |l: usize| (l / dims[c]) * stride[b] + (l % dims[c]) * stride[c];
        let lines: Vec<Vec<f64>> = (0..dims[b] * dims[c])
            .into_par_iter()
            .map(|l| {
                let mut ext = vec![0.0; n + 2 * passes];
                for t in 0..n {
                    ext[t + passes] = a[start(l) + t * stride[axis]];
                }
                (0..n)
                    .map(|t| kern.iter().zip(&ext[t..]).map(|(w, x)| w * x).sum())
                    .collect()
            })
            .collect();
        for (l, line) in lines.iter().enumerate() {
            for (t, x) in line.iter().enumerate() {
                a[start(l) + t * stride[axis]] = *x;
            }
        }
    }
    a
}

/// The shells |k| / ω of the synchronisation's radial profiles: [SHELL_START, + SHELL_BINS
/// SHELL_STEP), the sizes ρ searched and a margin.
const SHELL_START: f64 = 0.6;
const SHELL_STEP: f64 = 0.005;
const SHELL_BINS: usize = 90;

fn shell_bin(k_over_omega: f64) -> Option<usize> {
    let b = ((k_over_omega - SHELL_START) / SHELL_STEP).floor();
    (b >= 0.0 && (b as usize) < SHELL_BINS).then_some(b as usize)
}

/// A cube of spectrum values (`side` cells, frequency 0 at `half`, `scale` cells per unit of
/// k) at wavevector k: trilinear, 0 outside.
fn cube_at(cube: &[f32], side: [usize; 3], half: [i64; 3], scale: [f64; 3], k: [f64; 3]) -> f64 {
    let g = [0, 1, 2].map(|d| k[d] * scale[d] + half[d] as f64);
    if (0..3).any(|d| g[d] < 0.0 || g[d] >= (side[d] - 1) as f64) {
        return 0.0;
    }
    corners(g)
        .iter()
        .map(|&(c, wt)| {
            wt * cube[(c[0] as usize * side[1] + c[1] as usize) * side[2] + c[2] as usize] as f64
        })
        .sum()
}

/// The eight grid corners around g (in cells) and their trilinear weights.
fn corners(g: [f64; 3]) -> [([i64; 3], f64); 8] {
    let i = g.map(|x| x.floor());
    let t = [0, 1, 2].map(|d| g[d] - i[d]);
    std::array::from_fn(|c| {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let wt: f64 = (0..3)
            .map(|d| if o[d] == 1 { t[d] } else { 1.0 - t[d] })
            .product();
        ([0, 1, 2].map(|d| i[d] as i64 + o[d] as i64), wt)
    })
}

/// The points of a cube of half-width `half` about c0 on a grid of `st`.
fn cube(c0: [f64; 3], half: f64, st: f64) -> Vec<[f64; 3]> {
    let m = (half / st).round() as i64;
    let mut pts = vec![];
    for a in -m..=m {
        for b in -m..=m {
            for c in -m..=m {
                pts.push([
                    c0[0] + a as f64 * st,
                    c0[1] + b as f64 * st,
                    c0[2] + c as f64 * st,
                ]);
            }
        }
    }
    pts
}

type M3 = [[f64; 3]; 3];

fn matmul(a: M3, b: M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn apply(a: M3, v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// The rotation by the rotation vector th (Rodrigues).
fn rotation(th: [f64; 3]) -> M3 {
    let a = norm(th);
    if a < 1e-15 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let k = th.map(|x| x / a);
    let (c, s) = (a.cos(), a.sin());
    let kx = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            c * f64::from(u8::from(i == j)) + s * kx[i][j] + (1.0 - c) * k[i] * k[j]
        })
    })
}

/// The key's orientations tried about the suspect's axes: all 24 proper signed permutations
/// (a crop can swap the axes, and a nearly symmetric object flip them).
fn orientations() -> Vec<M3> {
    let mut out = vec![];
    for p in [
        [0, 1, 2],
        [1, 2, 0],
        [2, 0, 1],
        [0, 2, 1],
        [2, 1, 0],
        [1, 0, 2],
    ] {
        for s in 0..8 {
            let mut g = [[0.0; 3]; 3];
            for i in 0..3 {
                g[i][p[i]] = if (s >> i) & 1 == 1 { -1.0 } else { 1.0 };
            }
            let det = dot(g[0], cross(g[1], g[2]));
            if det > 0.0 {
                out.push(g);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX path and the portable one give the same bits (the determinism promise across
    /// machines), and both are the direct sum Σ w e^{-i(k·x+φ)} to the polynomial's accuracy.
    #[test]
    fn direct_sums_are_the_same_with_and_without_avx() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut r = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let pts: Vec<[f64; 3]> = (0..1001).map(|_| [r(), r(), r()]).collect();
        let wts: Vec<f64> = (0..1001).map(|_| r()).collect();
        let lanes = Lanes::new(&pts, &wts);
        for _ in 0..20 {
            let k = [r() * 300.0, r() * 300.0, r() * 300.0];
            let ph = r() * 7.0;
            let portable = lanes.correlation_lanes(k, ph);
            let (mut re, mut im) = (0.0, 0.0);
            for (x, w) in pts.iter().zip(&wts) {
                let (sn, cs) = (dot(k, *x) + ph).sin_cos();
                re += w * cs;
                im -= w * sn;
            }
            assert!((portable.0 - re).abs() < 1e-5 && (portable.1 - im).abs() < 1e-5);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                let avx = unsafe { lanes.correlation_avx(k, ph) };
                assert_eq!(avx.0.to_bits(), portable.0.to_bits());
                assert_eq!(avx.1.to_bits(), portable.1.to_bits());
            }
        }
    }
}

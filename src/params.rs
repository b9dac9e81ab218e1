//! Parameters of the method; the default is the paper's preset (section 6).

use crate::cho::{ChoParams, ChoVariant};
use crate::error::{Error, Result};

/// The watermarking method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// Luo, Wang, Bors, Lavoué 2009: one bit per equal-area patch in its spectrum.
    Spectral,
    /// Cho, Prost, Jung 2007, method I (mean of the normalised vertex norms per bin): the
    /// baseline of the paper's comparison.
    ChoMean,
    /// Cho, Prost, Jung 2007, method II (variance of the normalised vertex norms per bin).
    ChoVar,
    /// Beyond the paper (issue 6): the same patches and bit rule, but each patch's interior
    /// is analysed relative to the harmonic extension of its boundary ring, in the Dirichlet
    /// spectrum, only interior vertices move, and a bit is the cloud's shape, prolate or oblate
    /// (see `decoupled`). Uses the `decoupled_*` fields in place of `strength`, `threshold`
    /// and `high_band`.
    Decoupled,
    /// Beyond the paper (issue 6): the bit in the surface instead of a patch spectrum. M
    /// regions of equal area by direction in the aligned frame; bit j is the sign of the
    /// correlation of the surface's heights over its heat-filtered copy with a smooth
    /// key-chosen pattern over region j, and embedding moves vertices along the normals only
    /// as far as that sign's margin needs (see `surface`). Uses the `surface_*` fields,
    /// `bits`, `max_iterations` and `check_bits`; not patches, layers or repeats.
    Surface,
}

/// Parameters shared by embedding and detection: both must use the same values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// N, patches of equal area (eq. 9).
    pub patches: usize,
    /// κ, layers across the second principal axis (eq. 7).
    pub layers: usize,
    /// M, payload bits; one patch carries one bit.
    pub bits: usize,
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
    /// watermarked mesh return the payload (see `watermark`).
    pub max_iterations: usize,
    /// Patches with fewer vertices are never modified and never read.
    pub min_patch_vertices: usize,
    /// Connected pieces of a patch smaller than this fraction of it are dropped (section 3).
    pub min_piece_fraction: f64,
    /// Umbrella smoothing steps on a copy of the mesh before Algorithm 1 sweeps it (0: the
    /// paper's raw areas). Beyond the paper: the cut then ignores the watermark's own change.
    pub segment_smoothing: usize,
    /// The method; the fields above are the spectral method's.
    pub method: Method,
    /// Cho's strength α (0.05 in the paper's comparison).
    pub cho_strength: f64,
    /// Cho's number of bins of the norm histogram (64); at least `bits`.
    pub cho_bins: usize,
    /// Patches per payload bit (1 in the paper). Beyond the paper: with more, the key spreads
    /// each bit over this many patches and detection combines their soft ratios, and reads
    /// them (at least `SPLIT_MIN_BITS` bits) with the mesh's own threshold between the two
    /// clusters of ratios instead of T (`crate::bit_threshold`).
    pub repeats: usize,
    /// K of the decoupled method: both bits get λ1/λ3 = K, and the soft value
    /// ρ = (λ1 - λ3)/(λ2 - λ3) is K for a bit of 1 (a prolate cloud), 1 for a bit of 0 (oblate).
    pub decoupled_strength: f64,
    /// T of the decoupled method: detection threshold on ρ.
    pub decoupled_threshold: f64,
    /// Fraction of the Dirichlet spectrum, from the top, that carries the bit.
    pub decoupled_high_band: f64,
    /// Size of the decoupled method's target clouds relative to the size that moves the
    /// vertices least (1).
    pub decoupled_gain: f64,
    /// Wavelength of the surface method's patterns over the object's size S = 4.74 × its
    /// radius of gyration (S = √area on the bunny; 0.015: about 8 wavelengths across a region
    /// of 1/64 of the surface).
    pub surface_wavelength: f64,
    /// t ω² of the surface method's heat filter at the patterns' frequency: it keeps
    /// t ω² / (1 + t ω²) of the mark in the heights and removes the shape above that scale.
    pub surface_filter: f64,
    /// The surface method's margin: how far beyond 0 embedding puts each region's
    /// correlation, over the size S (see `surface_wavelength`). Sets the distortion (MRMS
    /// about 2.7 × the margin on the bunny and horse).
    pub surface_margin: f64,
    /// Most bytes of memory a call may need (default `DEFAULT_MEMORY_BUDGET`, 8 GiB). The need
    /// is estimated before allocating, as an upper bound: the mesh (`linear` bytes per vertex
    /// and triangle) plus, for the spectral methods, what the carrier patches' bands keep
    /// (about 8 n · 0.3 n bytes for a dense band of n vertices, 64 n log2 n + 1 KiB n for a
    /// rational one) and, once per worker thread, the largest transient peak of forming one
    /// band (32 n² dense, 128 n log2 n + 4 KiB n rational): see `check_spectral_budget`. The
    /// estimate grows with the thread count by those per-thread peaks only. A larger need
    /// gives `Error::MemoryBudget` instead of an allocation failure.
    pub memory_budget: usize,
    /// c, bits of the M that carry a check value (the top c bits of a CRC-32 of the other
    /// M - c, the payload): detection then tells this key's mark from any other with false-alarm
    /// probability 2^-c (`verdict`). 0, the default, is raw mode: all M bits are payload.
    pub check_bits: usize,
}

/// Defaults of the decoupled method (K, T, band, gain), chosen on the bunny alone (issue 6;
/// 2 payloads, BER after smoothing 5/10 it, noise 0.3/0.5 %, quantisation 8/7 bits,
/// simplification 70 %): K = 15 moved 18 % more, better against noise and quantisation but
/// worse against simplification; T = 3.87 (= √15) lost bit-1 patches to noise; the top 70 % or
/// 50 % of the spectrum instead of 90 % moved less but lost more to noise and quantisation;
/// leaving out the top 30 % or 60 % as well did not help; gain 1.02 spends part of the
/// distortion left under half the paper method's MRMS (0.74 to 0.81e-4 on those payloads;
/// 1.04 gave 0.91e-4, over it). The bench's payloads, with thin patches read whole, then
/// measured 0.96e-4 on the bunny, above half the paper's 1.76e-4; a fresh run of every
/// method with the current segmentation (session 3) measures 0.75e-4 against 1.95e-4.
const DECOUPLED_DEFAULT: (f64, f64, f64, f64) = (10.0, 2.25, 0.9, 1.02);

/// Defaults of the surface method (wavelength, filter, margin), chosen on the bunny alone
/// (issue 6; 3 payloads of `examples/decoupled_probe.rs`, BER after smoothing 5/10/30 it,
/// noise 0.3/0.5 %, quantisation 8/7 bits, simplification 70/30 %, each configuration's
/// margin set for an MRMS near 0.85e-4, under half the paper method's 1.95e-4):
/// wavelength 0.02-0.03 lost more to smoothing 10 it (0.06-0.12 against 0.02) and moved
/// more, 0.01-0.0125 about the same; filter t ω² = 2 let smoothing and quantisation through
/// (the heights keep more of the shape, which the attacks change), 0.5 moves more for the
/// same margin and loses quantisation 7 bits (0.16-0.22 against 0.12) for smoothing 30 it
/// (0.27 against 0.30). Then run on horse and rocker-arm unchanged (the bench).
const SURFACE_DEFAULT: (f64, f64, f64) = (0.015, 1.0, 3.2e-5);

/// Upper bound of what the surface method's analysis keeps per vertex beside the mesh: the
/// Laplacian's rows while they are formed (about 12 neighbour entries of 16 bytes, plus the
/// CSR copy), the three filtered coordinates and their conjugate-gradient vectors, normals,
/// pattern, region and sort keys, and the embedding's copy of the positions.
pub const SURFACE_BYTES_PER_VERTEX: u64 = 1024;

/// Most bits the surface method carries (regions of 1/4096 of the surface).
pub const MAX_SURFACE_BITS: usize = 4096;

/// The default `Params::memory_budget`: 8 GiB (on 32-bit targets, the address space).
pub const DEFAULT_MEMORY_BUDGET: usize = if usize::BITS >= 64 {
    1 << 33
} else {
    usize::MAX
};

impl Default for Params {
    fn default() -> Self {
        Params {
            patches: 70,
            layers: 2,
            bits: 64,
            strength: 15.0,
            threshold: 2.25,
            high_band: 0.7,
            alpha: None,
            max_iterations: 8,
            min_patch_vertices: 16,
            min_piece_fraction: 0.1,
            segment_smoothing: 10,
            method: Method::Spectral,
            cho_strength: 0.05,
            cho_bins: 64,
            repeats: 1,
            decoupled_strength: DECOUPLED_DEFAULT.0,
            decoupled_threshold: DECOUPLED_DEFAULT.1,
            decoupled_high_band: DECOUPLED_DEFAULT.2,
            decoupled_gain: DECOUPLED_DEFAULT.3,
            surface_wavelength: SURFACE_DEFAULT.0,
            surface_filter: SURFACE_DEFAULT.1,
            surface_margin: SURFACE_DEFAULT.2,
            memory_budget: DEFAULT_MEMORY_BUDGET,
            check_bits: 0,
        }
    }
}

/// Vertices per patch the automatic preset aims at: measured to be where robustness and the
/// cost of the per-patch spectra balance (see README, "Large meshes").
pub const AUTO_PATCH_VERTICES: usize = 500;

impl Params {
    /// The paper preset: N = 70, κ = 2, M = 64, K = 15, T = 2.25, top 70 %.
    pub fn paper() -> Self {
        Self::default()
    }

    /// The automatic preset for a mesh of `vertex_count` vertices (beyond the paper): the
    /// patch count follows the mesh so that patches keep about [`AUTO_PATCH_VERTICES`]
    /// vertices, on a ladder N = 70 · 2^k with κ = N / 35 layers (each layer keeps the paper's
    /// 35 patches), and every bit is carried by as many patches as the usable ones allow.
    /// Up to about 50,000 vertices this is the paper preset. Detection must use the same
    /// ladder level k: [`crate::detect_auto`] tries the levels next to the suspect's own.
    pub fn auto(vertex_count: usize, bits: usize) -> Self {
        Self::auto_level(Self::auto_level_for(vertex_count), bits)
    }

    /// Ladder level k of [`Params::auto`] for a vertex count.
    pub fn auto_level_for(vertex_count: usize) -> u32 {
        let per = (70 * AUTO_PATCH_VERTICES) as f64;
        let k = (vertex_count.max(1) as f64 / per).log2().round();
        k.clamp(0.0, 12.0) as u32
    }

    /// The automatic preset at ladder level k for M = `bits`: N = 70 · 2^k, κ = 2^(k+1), and
    /// repeats = ⌊0.95 (N - κ) / M⌋ (the last patch of each layer is unusable; 5 % margin for
    /// patches too small or dropped), at least 1.
    pub fn auto_level(k: u32, bits: usize) -> Self {
        Params {
            bits,
            ..Self::default()
        }
        .at_auto_level(k)
    }

    /// These parameters at ladder level k of the automatic preset: `patches`, `layers` and
    /// `repeats` as in [`Params::auto_level`] for `self.bits`, everything else kept.
    pub fn at_auto_level(&self, k: u32) -> Self {
        let patches = 70usize << k;
        let layers = 2usize << k;
        let repeats = ((0.95 * (patches - layers) as f64) as usize / self.bits.max(1)).max(1);
        Params {
            patches,
            layers,
            repeats,
            ..*self
        }
    }

    /// The baseline's parameters, when `method` is one of Cho's.
    pub fn cho(&self) -> Option<ChoParams> {
        let variant = match self.method {
            Method::Spectral | Method::Decoupled | Method::Surface => return None,
            Method::ChoMean => ChoVariant::Mean,
            Method::ChoVar => ChoVariant::Var,
        };
        Some(ChoParams {
            variant,
            strength: self.cho_strength,
            bins: self.cho_bins,
            bits: self.bits,
        })
    }

    /// The surface method's parameters, when `method` is `Surface`.
    pub(crate) fn surface(&self) -> Option<crate::surface::SurfaceParams> {
        (self.method == Method::Surface).then_some(crate::surface::SurfaceParams {
            bits: self.bits,
            wavelength: self.surface_wavelength,
            filter: self.surface_filter,
            margin: self.surface_margin,
            max_iterations: self.max_iterations,
        })
    }

    /// (K, T, high band) of the bit rule of `method` (eqs. 18-21, or the decoupled rule).
    pub fn bit_rule(&self) -> (f64, f64, f64) {
        match self.method {
            Method::Decoupled => (
                self.decoupled_strength,
                self.decoupled_threshold,
                self.decoupled_high_band,
            ),
            _ => (self.strength, self.threshold, self.high_band),
        }
    }

    /// `Error::MemoryBudget` when the mesh alone (its `linear_memory`) exceeds the budget.
    pub(crate) fn check_mesh_budget(&self, vertices: usize, triangles: usize) -> Result<()> {
        crate::mesh::check_size(vertices, triangles)?;
        self.check_budget(crate::mesh::linear_memory(vertices, triangles))
    }

    /// `Error::MemoryBudget` when the mesh and the spectra of patches of `patch_sizes`
    /// vertices exceed the budget: what each patch's band keeps while the call lasts (all of
    /// them at once: the carriers' bands are kept between rounds) plus, once per worker
    /// thread, the largest peak of forming and applying one band (`spectral::memory_bound`).
    pub(crate) fn check_spectral_budget(
        &self,
        vertices: usize,
        triangles: usize,
        patch_sizes: impl Iterator<Item = usize>,
        high_band: f64,
    ) -> Result<()> {
        let threads = rayon::current_num_threads().max(1);
        let mut resident = 0u64;
        let mut peaks: Vec<u64> = Vec::new();
        for n in patch_sizes {
            let (keep, peak) = crate::spectral::memory_bound(n, high_band);
            resident = resident.saturating_add(keep);
            peaks.push(peak);
        }
        peaks.sort_unstable_by(|a, b| b.cmp(a));
        let transient = peaks
            .iter()
            .take(threads)
            .fold(0u64, |acc, &p| acc.saturating_add(p));
        self.check_budget(
            crate::mesh::linear_memory(vertices, triangles)
                .saturating_add(resident)
                .saturating_add(transient),
        )
    }

    /// `Error::MemoryBudget` when the mesh and the surface method's per-vertex analysis
    /// (`SURFACE_BYTES_PER_VERTEX`) exceed the budget.
    pub(crate) fn check_surface_budget(&self, vertices: usize, triangles: usize) -> Result<()> {
        self.check_budget(
            crate::mesh::linear_memory(vertices, triangles)
                .saturating_add(SURFACE_BYTES_PER_VERTEX.saturating_mul(vertices as u64)),
        )
    }

    fn check_budget(&self, needed: u64) -> Result<()> {
        let budget = self.memory_budget as u64;
        if needed > budget {
            return Err(Error::MemoryBudget { needed, budget });
        }
        Ok(())
    }

    /// Payload bits: M minus the check bits.
    pub fn payload_bits(&self) -> usize {
        self.bits.saturating_sub(self.check_bits)
    }

    pub fn validate(&self) -> Result<()> {
        if self.check_bits > crate::verdict::MAX_CHECK_BITS {
            return Err(Error::InvalidParameter("check_bits must be at most 32"));
        }
        if self.check_bits > 0 && self.check_bits >= self.bits {
            return Err(Error::InvalidParameter(
                "check_bits must leave at least one payload bit (check_bits < bits)",
            ));
        }
        if let Some(c) = self.cho() {
            return c.validate();
        }
        let bad = Error::InvalidParameter;
        if self.method == Method::Surface {
            if self.bits == 0 || self.bits > MAX_SURFACE_BITS {
                return Err(bad(
                    "bits must be between 1 and 4096 for the surface method",
                ));
            }
            if !(self.max_iterations >= 1 && self.max_iterations <= 100) {
                return Err(bad("max_iterations must be between 1 and 100"));
            }
            if !(self.surface_wavelength >= 1e-3 && self.surface_wavelength <= 1.0) {
                return Err(bad("surface_wavelength must lie in [0.001, 1]"));
            }
            if !(self.surface_filter >= 0.01 && self.surface_filter <= 100.0) {
                return Err(bad("surface_filter must lie in [0.01, 100]"));
            }
            if !(self.surface_margin > 0.0 && self.surface_margin <= 0.01) {
                return Err(bad("surface_margin must lie in (0, 0.01]"));
            }
            return Ok(());
        }
        if self.layers == 0 || self.layers > self.patches {
            return Err(bad("layers must be between 1 and the number of patches"));
        }
        if self.method == Method::Decoupled {
            let (k, t, b) = (
                self.decoupled_strength,
                self.decoupled_threshold,
                self.decoupled_high_band,
            );
            if !(k > 1.0 && k.is_finite()) {
                return Err(bad("decoupled_strength K must be finite and > 1"));
            }
            if !(t > 1.0 && t < k) {
                return Err(bad(
                    "decoupled_threshold T must lie between 1 and decoupled_strength",
                ));
            }
            if !(b > 0.0 && b < 1.0) {
                return Err(bad("decoupled_high_band must lie strictly between 0 and 1"));
            }
            if !(self.decoupled_gain >= 0.5 && self.decoupled_gain <= 2.0) {
                return Err(bad("decoupled_gain must lie in [0.5, 2]"));
            }
        }
        if self.bits == 0 {
            return Err(bad("bits must be at least 1"));
        }
        if self.repeats == 0 || self.repeats > 4096 {
            return Err(bad("repeats must be between 1 and 4096"));
        }
        if self.patches == 0 || self.patches > 1 << 20 {
            return Err(bad("patches must be between 1 and 2^20"));
        }
        if !(self.strength > 1.0 && self.strength.is_finite()) {
            return Err(bad("strength K must be finite and > 1"));
        }
        if !(self.threshold > 1.0 && self.threshold < self.strength) {
            return Err(bad("threshold T must lie between 1 and the strength K"));
        }
        if !(self.high_band > 0.0 && self.high_band < 1.0) {
            return Err(bad("high_band must lie strictly between 0 and 1"));
        }
        if let Some(a) = self.alpha {
            if !(0.0..0.5).contains(&a) {
                return Err(bad("alpha must lie in [0, 0.5)"));
            }
        }
        if self.max_iterations == 0 || self.max_iterations > 100 {
            return Err(bad("max_iterations must be between 1 and 100"));
        }
        if self.min_patch_vertices < 8 {
            return Err(bad("min_patch_vertices must be at least 8"));
        }
        if !(0.0..=1.0).contains(&self.min_piece_fraction) {
            return Err(bad("min_piece_fraction must lie in [0, 1]"));
        }
        if self.segment_smoothing > 1000 {
            return Err(bad("segment_smoothing must be at most 1000"));
        }
        Ok(())
    }
}

//! Parameters: the ones every method shares, plus the chosen method's own
//! (`MethodParams`). The default is the paper's preset (section 6).

use crate::error::Result;
use crate::methods::cho::ChoParams;
use crate::methods::interface::Common;
use crate::methods::patches::auto_level_for;
use crate::methods::spectral::SpectralParams;
use crate::methods::surface::SurfaceParams;
use crate::methods::{Method, MethodParams};

pub use crate::methods::interface::DEFAULT_MEMORY_BUDGET;

/// Parameters shared by embedding and detection: both must use the same values
/// (`memory_budget` aside).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// M, the carried bits: the payload, then `check_bits` check bits. One patch (region,
    /// bin) carries one bit.
    pub bits: usize,
    /// c, bits of the M that carry a check value (the top c bits of a CRC-32 of the other
    /// M - c, the payload): detection then tells this key's mark from any other with false-alarm
    /// probability 2^-c (`verdict`). 0, the default, is raw mode: all M bits are payload.
    pub check_bits: usize,
    /// Most bytes of memory a call may need (default `DEFAULT_MEMORY_BUDGET`, 8 GiB). The need
    /// is estimated before allocating, as an upper bound: the mesh (`linear` bytes per vertex
    /// and triangle) plus, for the spectral method, what the carrier patches' bands keep
    /// (about 8 n · 0.3 n bytes for a dense band of n vertices, 64 n log2 n + 1 KiB n for a
    /// rational one) and, once per worker thread, the largest transient peak of forming one
    /// band (32 n² dense, 128 n log2 n + 4 KiB n rational): see `check_spectral_budget`; for
    /// the surface method 1 KiB per vertex (`SURFACE_BYTES_PER_VERTEX`), and from
    /// `PROXY_MIN_VERTICES` vertices on, where it analyses a proxy, 96 bytes per vertex
    /// (`PROXIED_BYTES_PER_VERTEX`) plus 1 KiB for each of 500,000 proxy vertices. The estimate grows
    /// with the thread count by those per-thread peaks only. A larger need gives
    /// `Error::MemoryBudget` instead of an allocation failure.
    pub memory_budget: usize,
    /// The method, with its own parameters.
    pub method: MethodParams,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            bits: 64,
            check_bits: 0,
            memory_budget: DEFAULT_MEMORY_BUDGET,
            method: MethodParams::Spectral(SpectralParams::default()),
        }
    }
}

pub use crate::verdict::CARRIER_COUNTS;

/// The longest payload the defaults carry so that key-only detection (`crate::detect_any`)
/// reads it back: the largest of `CARRIER_COUNTS` minus `verdict::DEFAULT_CHECK_BITS`, 64. A
/// longer one goes into L + 32 carriers, which only a reading told its length finds.
pub const MAX_KEY_ONLY_PAYLOAD_BITS: usize = {
    let mut most = 0;
    let mut i = 0;
    while i < CARRIER_COUNTS.len() {
        if CARRIER_COUNTS[i] > most {
            most = CARRIER_COUNTS[i];
        }
        i += 1;
    }
    most - crate::verdict::DEFAULT_CHECK_BITS
};

/// M for a payload of `payload_bits` bits and `check_bits` check bits: the smallest of
/// `CARRIER_COUNTS` that holds both (the rest is zero padding, `verdict::seal`), else exactly
/// their sum; in raw mode the payload's length.
pub fn carriers_for(payload_bits: usize, check_bits: usize) -> usize {
    let need = payload_bits + check_bits;
    if check_bits == 0 {
        return payload_bits;
    }
    CARRIER_COUNTS
        .iter()
        .copied()
        .find(|&m| m >= need)
        .unwrap_or(need)
}

impl Params {
    /// These parameters with the method's strength at `factor` times its value: the surface
    /// method's margin, Cho's α, or the part of the paper method's K above its threshold T
    /// (K must stay above T, eq. 21, for a bit of 1 to read as one); `factor` = 1 gives them
    /// back unchanged. The perceptual budget turns it down (`budget`), the robustness check
    /// of the defaults up (`crate::ROBUST_STRENGTHS`).
    pub fn with_strength(&self, factor: f64) -> Params {
        let mut p = *self;
        p.method = match self.method {
            MethodParams::Surface(mut s) => {
                s.margin *= factor;
                MethodParams::Surface(s)
            }
            MethodParams::SurfaceSync(mut s) => {
                s.margin *= factor;
                MethodParams::SurfaceSync(s)
            }
            MethodParams::Cho(mut c) => {
                c.strength *= factor;
                MethodParams::Cho(c)
            }
            MethodParams::Spectral(mut s) => {
                s.strength = s.threshold + factor * (s.strength - s.threshold);
                MethodParams::Spectral(s)
            }
        };
        p
    }

    /// What embedding uses when the caller names no method (issue 21): `method` (the default,
    /// `Method::RECOMMENDED`, is `surface-sync`, the most robust on the bench at the
    /// lowest distortion, and the one that reads crops) with `verdict::DEFAULT_CHECK_BITS` check bits and M =
    /// `carriers_for(payload_bits, 32)`: 80 for a 48-bit payload, 96 for 64 bits.
    /// [`crate::embed_recommended`] adapts it to the mesh and falls back to other methods;
    /// [`crate::detect_any`] reads it with only the key.
    pub fn recommended(payload_bits: usize) -> Self {
        Self::for_payload(Method::RECOMMENDED, payload_bits)
    }

    /// `method` at its defaults with `verdict::DEFAULT_CHECK_BITS` check bits and M =
    /// `carriers_for(payload_bits, 32)`.
    pub fn for_payload(method: Method, payload_bits: usize) -> Self {
        let check_bits = crate::verdict::DEFAULT_CHECK_BITS;
        Params {
            bits: carriers_for(payload_bits, check_bits),
            check_bits,
            ..Self::for_method(method)
        }
        .with_room()
    }

    /// These parameters with room for their M carriers where a method's layout is fixed
    /// apart from M: Cho's histogram gets at least M bins (one per bit; the comparison
    /// preset's 64 otherwise). Others are returned as they are.
    pub fn with_room(mut self) -> Self {
        if let MethodParams::Cho(cp) = &mut self.method {
            cp.bins = cp.bins.max(self.bits);
        }
        self
    }

    /// The paper preset: the spectral method with N = 70, κ = 2, M = 64, K = 15, T = 2.25,
    /// top 70 %.
    pub fn paper() -> Self {
        Self::default()
    }

    /// `method` at its defaults, with M = 64 and no check bits.
    pub fn for_method(method: Method) -> Self {
        Params {
            method: method.default_params(),
            ..Self::default()
        }
    }

    /// The surface method at its defaults.
    pub fn surface() -> Self {
        Self::for_method(Method::Surface)
    }

    /// Cho's method I at the paper's comparison preset.
    pub fn cho_mean() -> Self {
        Self::for_method(Method::ChoMean)
    }

    /// Cho's method II at the paper's comparison preset.
    pub fn cho_var() -> Self {
        Self::for_method(Method::ChoVar)
    }

    /// The automatic preset for a mesh of `vertex_count` vertices (beyond the paper): the
    /// spectral method with a patch count that follows the mesh so that patches keep about
    /// `AUTO_PATCH_VERTICES` (500) vertices, on a ladder N = 70 · 2^k with κ = N / 35 layers
    /// (each layer keeps the paper's 35 patches), and every bit carried by as many patches as
    /// the usable ones allow. Up to about 50,000 vertices this is the paper preset. Detection
    /// must use the same ladder level k: [`crate::detect_auto`] tries the levels next to the
    /// suspect's own.
    pub fn auto(vertex_count: usize, bits: usize) -> Self {
        Self::auto_level(Self::auto_level_for(vertex_count), bits)
    }

    /// Ladder level k of [`Params::auto`] for a vertex count.
    pub fn auto_level_for(vertex_count: usize) -> u32 {
        auto_level_for(vertex_count)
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

    /// These parameters at ladder level k of the automatic preset: the spectral method's
    /// `patches`, `layers` and `repeats` as in [`Params::auto_level`] for `self.bits`,
    /// everything else kept. A method without the ladder (`AutoPreset`) is returned as it is.
    pub fn at_auto_level(&self, k: u32) -> Self {
        let mut p = *self;
        if let MethodParams::Spectral(sp) = &mut p.method {
            *sp = sp.at_auto_level(self.bits, k);
        }
        p
    }

    /// The spectral method's own parameters, when it is the method.
    pub fn as_spectral(&self) -> Option<&SpectralParams> {
        match &self.method {
            MethodParams::Spectral(p) => Some(p),
            _ => None,
        }
    }

    /// [`Params::as_spectral`], to change them.
    pub fn as_spectral_mut(&mut self) -> Option<&mut SpectralParams> {
        match &mut self.method {
            MethodParams::Spectral(p) => Some(p),
            _ => None,
        }
    }

    /// The baseline's parameters, when the method is one of Cho's.
    pub fn as_cho(&self) -> Option<&ChoParams> {
        match &self.method {
            MethodParams::Cho(p) => Some(p),
            _ => None,
        }
    }

    /// [`Params::as_cho`], to change them.
    pub fn as_cho_mut(&mut self) -> Option<&mut ChoParams> {
        match &mut self.method {
            MethodParams::Cho(p) => Some(p),
            _ => None,
        }
    }

    /// The surface method's parameters, when it is the method.
    pub fn as_surface(&self) -> Option<&SurfaceParams> {
        match &self.method {
            MethodParams::Surface(p) => Some(p),
            _ => None,
        }
    }

    /// [`Params::as_surface`], to change them.
    pub fn as_surface_mut(&mut self) -> Option<&mut SurfaceParams> {
        match &mut self.method {
            MethodParams::Surface(p) => Some(p),
            _ => None,
        }
    }

    /// The parameters every method reads besides its own.
    pub(crate) fn common(&self) -> Common {
        Common {
            bits: self.bits,
            check_bits: self.check_bits,
            memory_budget: self.memory_budget,
            score_negatives: true,
        }
    }

    /// `Error::MemoryBudget` when the mesh alone (its `linear_memory`) exceeds the budget.
    pub(crate) fn check_mesh_budget(&self, vertices: usize, triangles: usize) -> Result<()> {
        self.common().check_mesh_budget(vertices, triangles)
    }

    /// Payload bits: M minus the check bits.
    pub fn payload_bits(&self) -> usize {
        self.common().payload_bits()
    }

    /// The check bits' checks, then the method's own.
    pub fn validate(&self) -> Result<()> {
        let common = self.common();
        common.validate()?;
        self.method.imp().validate(&common)
    }
}

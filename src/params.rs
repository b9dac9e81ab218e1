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
    /// T of eq. 21: detection threshold on λ1/λ3.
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
    /// c, bits of the M that carry a check value (the top c bits of a CRC-32 of the other
    /// M - c, the payload): detection then tells this key's mark from any other with false-alarm
    /// probability 2^-c (`verdict`). 0, the default, is raw mode: all M bits are payload.
    pub check_bits: usize,
}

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
            check_bits: 0,
        }
    }
}

impl Params {
    /// The paper preset: N = 70, κ = 2, M = 64, K = 15, T = 2.25, top 70 %.
    pub fn paper() -> Self {
        Self::default()
    }

    /// The baseline's parameters, when `method` is one of Cho's.
    pub fn cho(&self) -> Option<ChoParams> {
        let variant = match self.method {
            Method::Spectral => return None,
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
        if self.layers == 0 || self.layers > self.patches {
            return Err(bad("layers must be between 1 and the number of patches"));
        }
        if self.bits == 0 {
            return Err(bad("bits must be at least 1"));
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

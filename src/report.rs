//! What embedding and detection return, whatever the method: below every method, so that
//! each of them fills the same types and none imports another to do so.

use crate::verdict::{self, Score, Verdict};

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
    /// [`crate::SPLIT_MIN_BITS`] bits the mesh's own split of the two clusters of ratios
    /// (`bit_threshold`). Cho: 1.
    pub threshold: f64,
    /// Smallest distance of a ratio from `threshold`, as max(ratio/t, t/ratio) >= 1.
    pub min_margin: f64,
    pub capacity: usize,
    /// Found only when the score is significant and the check value (if any) matches; Cho's
    /// and the surface method: when the check value matches, never in raw mode.
    pub verdict: Verdict,
    /// Fraction of the carrier patches whose ratio sits where embedding puts it. The surface
    /// method: its decoy score S / M instead, the mean over the M regions of z_j², the
    /// correlation with the key's pattern squared over the mean square correlation with 16
    /// public decoy patterns (about 1.2 without this key's mark, several times that with it).
    pub score: f64,
    /// Modelled probability that an unmarked mesh scores at least `score`; with `repeats` > 1
    /// the agreement test's instead (`verdict::judge`); the surface method: that a mesh
    /// without this key's mark reaches S (`verdict::decoy_tail` with
    /// `verdict::SURFACE_NULL_DF`), reported in raw mode too, where it is never found.
    pub p_score: f64,
    /// Whether the check value matches; `None` in raw mode (`Params::check_bits` = 0).
    pub check: Option<bool>,
    /// Probability that a mesh without this key's watermark is reported found (see
    /// `verdict::judge`); 1 when not found.
    pub p_false: f64,
    /// Weak bits that soft-decision decoding flipped before the check passed
    /// (`verdict::unseal_soft`; 0 when the reading passed as read, or was not found); `bits`
    /// holds the corrected values, `ratios` the soft values as read.
    pub corrected: usize,
    /// Orientations of the suspect's frame read (issue 27: 1, or up to 4 for a nearly
    /// mirror-symmetric object when check bits can tell them apart); counted in `p_false`.
    pub orientations: usize,
    /// L, the length of the payload at the front of `bits`: the one whose check value matched
    /// (`verdict::unseal`), else M - c.
    pub payload_bits: usize,
}

impl Detection {
    /// A detection of `bits` with their soft values, not judged yet (`judged` fills the rest).
    pub(crate) fn read(
        bits: Vec<bool>,
        ratios: Vec<f64>,
        threshold: f64,
        min_margin: f64,
        capacity: usize,
    ) -> Detection {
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
            corrected: 0,
            orientations: 1,
        }
    }

    /// The payload: `bits` without the check value.
    pub fn payload(&self) -> &[bool] {
        &self.bits[..self.payload_bits.min(self.bits.len())]
    }

    /// Fills the verdict fields from the method's `score` and the check value and padding
    /// carried after the payload (`verdict::seal`), whose length the check decides.
    pub(crate) fn judged(mut self, score: &Score, check_bits: usize) -> Detection {
        // Reliability of each bit: how far its soft value sits from the threshold.
        let reliability: Vec<f64> = self
            .ratios
            .iter()
            .map(|&r| (r / self.threshold).ln().abs())
            .map(|x| if x.is_nan() { 0.0 } else { x })
            .collect();
        let j = verdict::judge_soft(score, &self.bits, &reliability, check_bits);
        self.corrected = self
            .bits
            .iter()
            .zip(&j.bits)
            .filter(|(a, b)| a != b)
            .count();
        self.bits = j.bits;
        self.verdict = j.verdict;
        self.score = j.score;
        self.p_score = j.p_score;
        self.check = j.check;
        self.p_false = j.p_false;
        self.payload_bits = j.payload_bits;
        self
    }
}

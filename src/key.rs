//! The secret key: arbitrary bytes, stretched by SHA-256 into the seeds of everything the
//! paper lets the key decide (α of eq. 5, which patches carry bits, the bit scrambling).

use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use sha2::{Digest, Sha256};

/// Number of values the key may give α. The segmentation depends on the key through α alone,
/// so with a few levels many keys share one analysis of a mesh (`detect_many`, calibration of
/// the verdict) while the carrier choice, order and scrambling keep the key's full entropy.
/// The price: 3 bits of the key reach the segmentation instead of 53.
pub const ALPHA_LEVELS: usize = 8;

/// α of level `i` < `ALPHA_LEVELS`: the centres of equal steps of [0.05, 0.15).
pub fn alpha_level(i: usize) -> f64 {
    0.05 + 0.1 * (i as f64 + 0.5) / ALPHA_LEVELS as f64
}

/// Everything derived from one key.
#[derive(Debug, Clone)]
pub(crate) struct KeySchedule {
    seed: [u8; 32],
    /// Trimming fraction α of eq. 5, in [0.05, 0.15): around the paper's 0.1, one of
    /// `ALPHA_LEVELS` values.
    pub alpha: f64,
}

impl KeySchedule {
    pub fn new(key: &[u8]) -> KeySchedule {
        let mut h = Sha256::new();
        h.update(b"spectralmark/v1/key");
        h.update((key.len() as u64).to_le_bytes());
        h.update(key);
        let seed: [u8; 32] = h.finalize().into();
        let mut rng = ChaCha20Rng::from_seed(derive(&seed, b"alpha"));
        let level = rng.next_u64() % ALPHA_LEVELS as u64;
        KeySchedule {
            seed,
            alpha: alpha_level(level as usize),
        }
    }

    /// Keyed rank of the patch (layer, index in layer): patches carry bits in ascending rank.
    /// A rank depends on the patch alone, so losing one patch does not reshuffle the others.
    pub fn patch_rank(&self, layer: usize, index_in_layer: usize) -> u64 {
        let mut h = Sha256::new();
        h.update(b"spectralmark/v1/patch");
        h.update(self.seed);
        h.update((layer as u64).to_le_bytes());
        h.update((index_in_layer as u64).to_le_bytes());
        let d = h.finalize();
        u64::from_le_bytes(d[..8].try_into().expect("8 bytes"))
    }

    /// Keystream that scrambles payload bits (XOR), so that a wrong key reads noise and the
    /// carried bits are balanced whatever the payload.
    pub fn scramble(&self, count: usize) -> Vec<bool> {
        let mut rng = ChaCha20Rng::from_seed(derive(&self.seed, b"scramble"));
        let mut out = Vec::with_capacity(count);
        while out.len() < count {
            let w = rng.next_u64();
            for b in 0..64 {
                if out.len() < count {
                    out.push((w >> b) & 1 == 1);
                }
            }
        }
        out
    }

    /// The carried bits of `bits`: XOR with the keystream of `scramble`. Its own inverse, so
    /// detection unscrambles what it reads with the same call.
    pub fn carried_bits(&self, bits: &[bool]) -> Vec<bool> {
        self.scramble(bits.len())
            .iter()
            .zip(bits)
            .map(|(s, b)| s ^ b)
            .collect()
    }

    /// The plane waves of bit `bit`'s pattern in the surface method: `count` unit directions,
    /// uniform on the sphere, and phases uniform in [0, 2π).
    pub fn surface_waves(&self, bit: usize, count: usize) -> Vec<([f64; 3], f64)> {
        let mut label = b"surface-pattern/".to_vec();
        label.extend((bit as u64).to_le_bytes());
        let mut rng = ChaCha20Rng::from_seed(derive(&self.seed, &label));
        let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (0..count)
            .map(|_| {
                let z = 2.0 * unit() - 1.0;
                let phi = 2.0 * std::f64::consts::PI * unit();
                let r = (1.0 - z * z).max(0.0).sqrt();
                (
                    [r * phi.cos(), r * phi.sin(), z],
                    2.0 * std::f64::consts::PI * unit(),
                )
            })
            .collect()
    }
}

/// Independent sub-seeds per use, so that no two uses of the key share a stream.
fn derive(seed: &[u8; 32], label: &[u8]) -> [u8; 32] {
    let mut h = Sha256::new();
    h.update(b"spectralmark/v1/");
    h.update(label);
    h.update(seed);
    h.finalize().into()
}

//! spectralmark: blind, robust watermarking of triangle meshes by local patch spectra.
//!
//! Implements M. Luo, K. Wang, A. G. Bors, G. Lavoué, "Local patch blind spectral watermarking
//! method for 3D graphics" (IWDW 2009): volume-moment alignment (section 2), equal-area patch
//! segmentation (section 3, Algorithm 1), per-patch Laplacian spectra (section 4) and one bit
//! per patch in the shape of the high-frequency coefficient cloud (section 5).
//!
//! Beside the paper's method, [`methods`] holds the paper's baselines (Cho et al. 2007) and
//! the surface method (beyond the paper, the robust one), one module each behind one
//! interface and listed in one table ([`METHODS`]); [`Params`] is the parameters all methods
//! share plus the chosen method's own ([`MethodParams`]).
//!
//! ```no_run
//! use spectralmark::{Mesh, Params};
//! # let (positions, triangles): (Vec<[f64; 3]>, Vec<[u32; 3]>) = (vec![], vec![]);
//! let mesh = Mesh::new(&positions, &triangles)?;
//! let payload = vec![true; 64];
//! let marked = spectralmark::embed(&mesh, b"secret", &payload, &Params::default())?;
//! let moved = Mesh::new(&marked.positions, &triangles)?;
//! let found = spectralmark::detect(&moved, b"secret", &Params::default())?;
//! assert_eq!(found.bits, payload);
//! # Ok::<(), spectralmark::Error>(())
//! ```

pub mod align;
pub mod budget;
mod error;
pub mod eval;
pub mod ffi;
#[cfg(feature = "formats")]
pub mod formats;
mod key;
mod limits;
mod mesh;
pub mod methods;
mod params;
pub mod progress;
mod report;
pub mod segment;
mod spectral;
pub mod verdict;
pub mod watermark;
mod zolotarev;

pub use align::{Frame, MomentBasis, VolumeMoments, frame, volume_moments};
pub use error::{Error, Result};
pub use mesh::{MAX_TRIANGLES, MAX_VERTICES, Mesh, Topology};
pub use methods::cho::{ChoParams, ChoVariant};
pub use methods::patches::Analysis;
pub use methods::spectral::SpectralParams;
pub use methods::surface::SurfaceParams;
pub use methods::surface_sync::{SurfaceSyncParams, SyncSearch};
pub use methods::{AutoPreset, METHODS, Method, MethodInfo, MethodParams, PREFERENCE};
pub use params::{
    CARRIER_COUNTS, DEFAULT_MEMORY_BUDGET, MAX_KEY_ONLY_PAYLOAD_BITS, Params, carriers_for,
};
pub use progress::{Control, Progress, Stage};
pub use report::{Detection, EmbedReport, Embedding};
pub use segment::{Patch, Segmentation};
pub use verdict::Verdict;
pub use watermark::{
    KeyOnly, MILD_EDITS, MildRead, ROBUST_STRENGTHS, ROBUSTNESS_CHECK_MAX_VERTICES, Recommended,
    SPLIT_MIN_BITS, USER_EDITS, USER_LEVEL_BELOW_VERTICES, analyse, bit_threshold, detect,
    detect_any, detect_any_many, detect_auto, detect_auto_with, detect_many, detect_plan,
    detect_with, embed, embed_choosing, embed_recommended, embed_with, key_only_plan,
    key_only_plan_for, key_only_plan_of, mild_reads, robustness_reads,
};

/// Not part of the API: hooks for the benchmarks (benches/eigensolver.rs).
#[doc(hidden)]
pub mod internals {
    use crate::{Mesh, Result, spectral};
    use faer::Mat;

    /// P_h V of the patch `vertices` (sorted) for the centred coordinates `v`, by the dense
    /// eigendecomposition (`dense`) or by the path the library picks for this size; with the
    /// number of poles of the rational path (0 when dense).
    pub fn high_band(
        mesh: &Mesh,
        vertices: &[u32],
        v: &[[f64; 3]],
        high_band: f64,
        dense: bool,
    ) -> Result<(Vec<[f64; 3]>, usize)> {
        let band = if dense {
            spectral::dense_band(mesh, vertices, high_band)?
        } else {
            spectral::band(mesh, vertices, high_band)?
        };
        let poles = match &band {
            spectral::Band::Rational(r) => r.poles(),
            spectral::Band::Dense { .. } => 0,
        };
        let m = Mat::<f64>::from_fn(v.len(), 3, |i, k| v[i][k]);
        let h = spectral::high_part(&band, &m)?;
        Ok((
            (0..v.len())
                .map(|i| [h[(i, 0)], h[(i, 1)], h[(i, 2)]])
                .collect(),
            poles,
        ))
    }

    /// Patch size from which the library uses the rational projector.
    pub const DENSE_MAX: usize = spectral::DENSE_MAX;
}

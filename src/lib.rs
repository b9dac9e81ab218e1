//! spectralmark: blind, robust watermarking of triangle meshes by local patch spectra.
//!
//! Implements M. Luo, K. Wang, A. G. Bors, G. Lavoué, "Local patch blind spectral watermarking
//! method for 3D graphics" (IWDW 2009): volume-moment alignment (section 2), equal-area patch
//! segmentation (section 3, Algorithm 1), per-patch Laplacian spectra (section 4) and one bit
//! per patch in the shape of the high-frequency coefficient cloud (section 5).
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
pub mod cho;
mod error;
#[cfg(feature = "eval")]
pub mod eval;
pub mod ffi;
mod key;
mod mesh;
mod params;
pub mod segment;
mod spectral;
pub mod verdict;
pub mod watermark;

pub use align::{Frame, MomentBasis, VolumeMoments, frame, volume_moments};
pub use error::{Error, Result};
pub use mesh::{Mesh, Topology};
pub use params::{Method, Params};
pub use segment::{Patch, Segmentation};
pub use verdict::Verdict;
pub use watermark::{
    Analysis, Detection, EmbedReport, Embedding, analyse, detect, detect_many, embed,
};

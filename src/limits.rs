//! The largest mesh the library accepts: below `mesh` and `error` alike, so that the error
//! message can name the limits without the error type depending on the mesh.

/// Most vertices a mesh may have (2^26 = 67,108,864): larger inputs are refused with
/// `Error::MeshTooLarge` before anything is allocated for them.
pub const MAX_VERTICES: usize = 1 << 26;
/// Most triangles a mesh may have (2^27 = 134,217,728), refused likewise.
pub const MAX_TRIANGLES: usize = 1 << 27;

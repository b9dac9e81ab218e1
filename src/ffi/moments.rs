//! Volume moments and the aligned frame.

#[allow(unused_imports)]
use super::{params::*, status::*};
#[allow(unused_imports)]
use crate::{
    AutoPreset, ChoParams, Control, Error, METHODS, Mesh, Method, MethodParams, MomentBasis,
    Params, Progress, SpectralParams, Stage, SurfaceParams, SurfaceSyncParams, Verdict,
};
#[allow(unused_imports)]
use std::ffi::{c_char, c_int, c_void};
#[allow(unused_imports)]
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Which moments define the aligned frame.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmMomentBasis {
    /// Volume moments of the solid (boundary loops of an open mesh closed virtually by fans),
    /// as in the paper.
    SM_BASIS_VOLUME = 0,
    /// Area-weighted surface moments: the mesh encloses almost no volume (a sheet).
    SM_BASIS_SURFACE = 1,
}

/// Volume moments and the aligned frame of a mesh, in the mesh's units.
/// Orientation-corrected: an inward-wound mesh gives the same values as the same mesh wound
/// outwards, except `signed_volume`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmMoments {
    /// Enclosed volume, >= 0 (units^3).
    pub volume: f64,
    /// Volume as wound in the input; negative when faces wind inwards.
    pub signed_volume: f64,
    /// Centre of mass of the solid (of the surface for SM_BASIS_SURFACE).
    pub centre: [f64; 3],
    /// Second-order central moments: second[i][j] = ∫ (x_i - c_i)(x_j - c_j) dV (units^5),
    /// symmetric.
    pub second: [[f64; 3]; 3],
    /// Rows are the aligned frame's unit axes w1, w2, w3 (right-handed, by decreasing
    /// eigenvalue of `second`, signs fixed by third-order moments).
    pub axes: [[f64; 3]; 3],
    /// Eigenvalues of `second`, decreasing, matching the rows of `axes`.
    pub eigenvalues: [f64; 3],
    /// SM_BASIS_SURFACE: `volume` is the surface area and the moments are area integrals.
    pub basis: SmMomentBasis,
}

pub(super) unsafe fn moments_impl<T: Coord>(
    vertex_positions: *const T,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    out: *mut SmMoments,
) -> SmStatus {
    guard(|| {
        let input = unsafe {
            mesh_input(
                vertex_positions,
                vertex_count,
                vertex_positions_stride,
                indices,
                triangle_count,
                &Params::default(),
            )?
        };
        if out.is_null() {
            return Err(SM_ERR_NULL_POINTER);
        }
        let mesh = Mesh::new(&input.positions, &input.triangles)?;
        let m = crate::volume_moments(&mesh)?;
        let f = crate::frame(&mesh)?;
        let moments = SmMoments {
            volume: m.volume,
            signed_volume: m.signed_volume,
            centre: m.centre,
            second: m.second,
            axes: f.axes,
            eigenvalues: f.eigenvalues,
            basis: match m.basis {
                MomentBasis::Volume => SmMomentBasis::SM_BASIS_VOLUME,
                MomentBasis::Surface => SmMomentBasis::SM_BASIS_SURFACE,
            },
        };
        unsafe { out.write_unaligned(moments) };
        Ok(())
    })
}

/// Volume moments and aligned frame of a triangle mesh with double-precision positions (mesh
/// arguments as in `sm_embed`), written to `*out`: the alignment `sm_embed` and `sm_detect`
/// use. Parts wound inside out are flipped, boundary loops are closed virtually by fans, and
/// a mesh enclosing almost no volume gets surface moments (`out->basis`). Cheap: linear in
/// the triangle count.
///
/// Returns SM_OK, or SM_ERR_NULL_POINTER, SM_ERR_BAD_COUNT, SM_ERR_EMPTY_MESH,
/// SM_ERR_INDEX_OUT_OF_RANGE, SM_ERR_NON_FINITE, SM_ERR_DEGENERATE, SM_ERR_NO_VOLUME,
/// SM_ERR_MESH_TOO_LARGE, SM_ERR_MEMORY_BUDGET (the default budget), SM_ERR_PANIC; on failure
/// `*out` is not written. Thread safe.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_volume_moments(
    vertex_positions: *const f64,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    out: *mut SmMoments,
) -> SmStatus {
    unsafe {
        moments_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            out,
        )
    }
}

/// `sm_volume_moments` for single-precision positions (x, y, z as `float`, stride >= 12
/// bytes); the moments are computed in double precision. Same statuses and guarantees.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sm_volume_moments_f32(
    vertex_positions: *const f32,
    vertex_count: usize,
    vertex_positions_stride: usize,
    indices: *const u32,
    triangle_count: usize,
    out: *mut SmMoments,
) -> SmStatus {
    unsafe {
        moments_impl(
            vertex_positions,
            vertex_count,
            vertex_positions_stride,
            indices,
            triangle_count,
            out,
        )
    }
}

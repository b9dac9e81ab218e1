//! `KHR_draco_mesh_compression`: a primitive whose attributes are one Draco mesh in a buffer
//! view, decoded and encoded by Google's libdraco (the system's, Debian's libdraco-dev) through
//! the C shim csrc/draco_shim.cc, which catches every C++ exception and returns a code. Built
//! only when build.rs found libdraco (cfg `has_draco`); otherwise a Draco file is refused as
//! not available in this build.
//!
//! The decoded mesh's point `i` is element `i` of each of the primitive's accessors, its faces
//! the primitive's indices; the positions are the Draco attribute whose unique id the
//! extension's `attributes.POSITION` gives (not the first POSITION-typed attribute). Counts are
//! checked against the library's mesh limits before anything is allocated for them.

/// Where a decoded Draco primitive's compressed bytes are and how its positions are coded.
#[derive(Clone, Debug)]
pub(super) struct DracoView {
    /// The extension's buffer view, its buffer, byte offset and length.
    pub(super) view: usize,
    pub(super) buffer: usize,
    pub(super) offset: usize,
    pub(super) length: usize,
    /// The unique id of the POSITION attribute in the Draco mesh.
    pub(super) position_id: u32,
    pub(super) points: usize,
    pub(super) coding: Coding,
    /// Why the mesh cannot be numbered anew when written (None: it can): a primitive of it
    /// has attributes outside the Draco mesh or morph targets, whose elements follow the
    /// point order, or its POSITION accessor has uncompressed fallback data as well.
    pub(super) fixed_order: Option<String>,
}

/// How the positions are coded: quantisation bits (None: not quantised), the grid's origin
/// and range, and the method (0 sequential, 1 edgebreaker).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Coding {
    pub(super) bits: Option<u32>,
    pub(super) origin: [f32; 3],
    pub(super) range: f32,
    pub(super) method: i32,
}

/// The encoder speed used when writing (0 slowest and smallest ... 10): a Draco stream does not
/// record the speed it was made with. 5 is gltf-transform's and Draco's own default (its
/// "compression level 5"), the setting most shipped files come from.
pub(super) const SPEED: i32 = 5;

/// A decoded Draco mesh: positions of the POSITION attribute per point, and triangles.
pub(super) struct Decoded {
    pub(super) positions: Vec<[f32; 3]>,
    pub(super) faces: Vec<[u32; 3]>,
}

/// Whether this build reads Draco.
pub(super) const AVAILABLE: bool = cfg!(has_draco);

#[cfg(has_draco)]
mod ffi {
    #[repr(C)]
    pub struct SmDraco {
        _private: [u8; 0],
    }
    unsafe extern "C" {
        pub fn sm_draco_decode(
            data: *const u8,
            len: usize,
            out: *mut *mut SmDraco,
            points: *mut u64,
            faces: *mut u64,
        ) -> i32;
        pub fn sm_draco_free(h: *mut SmDraco);
        pub fn sm_draco_positions(h: *const SmDraco, id: u32, out: *mut f32, points: u64) -> i32;
        pub fn sm_draco_faces(h: *const SmDraco, out: *mut u32, faces: u64) -> i32;
        pub fn sm_draco_position_coding(
            data: *const u8,
            len: usize,
            id: u32,
            bits: *mut i32,
            origin: *mut f32,
            range: *mut f32,
            method: *mut i32,
        ) -> i32;
        pub fn sm_draco_encode(
            data: *const u8,
            len: usize,
            id: u32,
            positions: *const f32,
            points: u64,
            bits: i32,
            origin: *const f32,
            range: f32,
            method: i32,
            speed: i32,
            order: *mut u32,
            out: *mut *mut u8,
            out_len: *mut usize,
        ) -> i32;
        pub fn sm_draco_bytes_free(bytes: *mut u8);
    }
}

/// Words for a shim's code.
#[cfg_attr(not(has_draco), allow(dead_code))]
fn words(code: i32) -> &'static str {
    match code {
        1 => "libdraco cannot decode it (corrupt or truncated Draco data)",
        2 => "it is not a Draco triangle mesh",
        3 => {
            "its Draco mesh has no 3-component float attribute of the POSITION id the extension gives"
        }
        4 => "its Draco mesh does not have the size expected",
        5 => "libdraco failed (an exception)",
        6 => "libdraco ran out of memory",
        7 => "libdraco could not encode it",
        8 => "points that share one stored Draco position were given different positions",
        10 => "the re-encoded Draco mesh's points could not be matched to the input's",
        12 => {
            "its Draco mesh is not one libdraco's encoder takes (not exactly one POSITION attribute, an attribute of an unknown type, or points without values)"
        }
        11 => {
            "its Draco attributes are quantised to more than 20 bits (or hold integers wider than 2^20), more than the re-encoding encodes"
        }
        _ => "libdraco failed",
    }
}

/// The message when this build has no Draco.
pub(super) fn unavailable(what: &str) -> String {
    format!(
        "{what} is compressed with KHR_draco_mesh_compression: Draco is not available in this build (built without libdraco; install libdraco-dev and rebuild)"
    )
}

/// Decodes a Draco buffer: positions of attribute `id` per point and the triangles. `room`:
/// the vertices and triangles the file may still add (the library's limits).
#[cfg(has_draco)]
pub(super) fn decode(
    data: &[u8],
    id: u32,
    room: (usize, usize),
    what: &str,
) -> Result<Decoded, String> {
    let mut h: *mut ffi::SmDraco = std::ptr::null_mut();
    let (mut points, mut faces) = (0u64, 0u64);
    // SAFETY: data is a live slice of len bytes; the out pointers are valid locals.
    let code =
        unsafe { ffi::sm_draco_decode(data.as_ptr(), data.len(), &mut h, &mut points, &mut faces) };
    if code != 0 || h.is_null() {
        return Err(format!("{what}: {}", words(code)));
    }
    struct Guard(*mut ffi::SmDraco);
    impl Drop for Guard {
        fn drop(&mut self) {
            // SAFETY: a handle sm_draco_decode gave, freed once.
            unsafe { ffi::sm_draco_free(self.0) }
        }
    }
    let g = Guard(h);
    if points > room.0 as u64 {
        return Err(format!(
            "{what}: its Draco mesh has {points} points: more than the {} vertices the library reads",
            crate::MAX_VERTICES
        ));
    }
    if faces > room.1 as u64 {
        return Err(format!(
            "{what}: its Draco mesh has {faces} triangles: more than the {} the library reads",
            crate::MAX_TRIANGLES
        ));
    }
    let mut positions = vec![[0f32; 3]; points as usize];
    let mut tri = vec![[0u32; 3]; faces as usize];
    // SAFETY: the arrays hold exactly `points` and `faces` elements of 3 values each.
    let code = unsafe { ffi::sm_draco_positions(g.0, id, positions.as_mut_ptr().cast(), points) };
    if code != 0 {
        return Err(format!("{what}: {}", words(code)));
    }
    // SAFETY: as above.
    let code = unsafe { ffi::sm_draco_faces(g.0, tri.as_mut_ptr().cast(), faces) };
    if code != 0 {
        return Err(format!("{what}: {}", words(code)));
    }
    if let Some(f) = tri.iter().flatten().find(|&&i| i as u64 >= points) {
        return Err(format!(
            "{what}: its Draco mesh has a triangle with point {f} of {points}"
        ));
    }
    Ok(Decoded {
        positions,
        faces: tri,
    })
}

#[cfg(not(has_draco))]
pub(super) fn decode(
    _data: &[u8],
    _id: u32,
    _room: (usize, usize),
    what: &str,
) -> Result<Decoded, String> {
    Err(unavailable(what))
}

/// How attribute `id` of a Draco buffer is coded.
#[cfg(has_draco)]
pub(super) fn coding(data: &[u8], id: u32, what: &str) -> Result<Coding, String> {
    let (mut bits, mut origin, mut range, mut method) = (0i32, [0f32; 3], 0f32, 0);
    // SAFETY: data is a live slice; every out pointer is a valid local (origin: 3 floats).
    let code = unsafe {
        ffi::sm_draco_position_coding(
            data.as_ptr(),
            data.len(),
            id,
            &mut bits,
            origin.as_mut_ptr(),
            &mut range,
            &mut method,
        )
    };
    if code != 0 {
        return Err(format!("{what}: {}", words(code)));
    }
    let ok = |x: f32| x.is_finite();
    Ok(Coding {
        bits: (1..=30).contains(&bits).then_some(bits as u32),
        origin: if origin.iter().all(|&x| ok(x)) {
            origin
        } else {
            [0.0; 3]
        },
        range: if ok(range) && range > 0.0 { range } else { 0.0 },
        method,
    })
}

#[cfg(not(has_draco))]
pub(super) fn coding(_data: &[u8], _id: u32, what: &str) -> Result<Coding, String> {
    Err(unavailable(what))
}

/// Encodes the Draco mesh of `data` again with `positions` (per point, in its frame) for
/// attribute `id`: the same quantisation bits, on the same grid when every position is inside
/// it (else on the new positions' own grid), the same method, speed [`SPEED`]. Gives the bytes
/// and, per point of the output, the input point it is.
#[cfg(has_draco)]
pub(super) fn encode(
    data: &[u8],
    id: u32,
    positions: &[[f32; 3]],
    c: &Coding,
    what: &str,
) -> Result<(Vec<u8>, Vec<u32>), String> {
    let bits = c.bits.map_or(-1, |b| b as i32);
    let inside = c.range > 0.0
        && positions
            .iter()
            .all(|p| (0..3).all(|k| p[k] >= c.origin[k] && p[k] <= c.origin[k] + c.range));
    let range = if inside { c.range } else { 0.0 };
    let method = if c.method == 0 { 0 } else { 1 };
    let mut order = vec![0u32; positions.len()];
    let mut out: *mut u8 = std::ptr::null_mut();
    let mut len = 0usize;
    // SAFETY: every pointer is a live slice of the length given, or a valid local.
    let code = unsafe {
        ffi::sm_draco_encode(
            data.as_ptr(),
            data.len(),
            id,
            positions.as_ptr().cast(),
            positions.len() as u64,
            bits,
            c.origin.as_ptr(),
            range,
            method,
            SPEED,
            order.as_mut_ptr(),
            &mut out,
            &mut len,
        )
    };
    if code != 0 || out.is_null() {
        return Err(format!("{what}: re-encoding: {}", words(code)));
    }
    // SAFETY: the shim allocated `len` bytes at `out`; copied, then freed once.
    let bytes = unsafe { std::slice::from_raw_parts(out, len) }.to_vec();
    unsafe { ffi::sm_draco_bytes_free(out) };
    Ok((bytes, order))
}

#[cfg(not(has_draco))]
pub(super) fn encode(
    _data: &[u8],
    _id: u32,
    _positions: &[[f32; 3]],
    _c: &Coding,
    what: &str,
) -> Result<(Vec<u8>, Vec<u32>), String> {
    Err(unavailable(what))
}

impl Coding {
    /// Words for the CLI.
    pub(super) fn words(&self) -> String {
        let method = if self.method == 0 {
            "sequential"
        } else {
            "edgebreaker"
        };
        match self.bits {
            Some(b) => format!(
                "Draco (KHR_draco_mesh_compression): {b}-bit positions, {method}, encoder speed {SPEED}"
            ),
            None => format!(
                "Draco (KHR_draco_mesh_compression): unquantised positions, {method}, encoder speed {SPEED}"
            ),
        }
    }
}

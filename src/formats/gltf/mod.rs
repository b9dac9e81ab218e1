//! glTF 2.0 (Khronos, "glTF 2.0 Specification", 2021): `.gltf` (JSON with its buffers in
//! `.bin` files or `data:` URIs) and `.glb` (the binary container: a 12-byte header, a JSON
//! chunk, a BIN chunk). Read for the analysis and rewritten so that only the bytes of the
//! POSITION data and the numbers of those accessors' `min`/`max` change.
//!
//! # What is read
//! Every triangle primitive (`mode` 4, the default; with or without `indices`) of every mesh
//! is one object for the analysis, as the groups of an OBJ file are: its vertices are the
//! stored POSITION elements, one analysis vertex per distinct storage location (buffer and byte
//! offset), so an accessor shared by several primitives, or two accessors over the same bytes,
//! give one vertex that moves once. Copies of a point at UV or normal seams (distinct storage,
//! equal coordinates) are separate vertices here; the library welds exact duplicates itself
//! and moves them together (`Mesh::new`, `Topology::welded_duplicates`), so seams stay
//! closed. Primitives of other modes (points, lines, strips, fans) are kept and ignored.
//!
//! # Node transforms
//! The analysis sees the scene as it is displayed: each mesh in the world frame of its first
//! instance, in the order: the default scene (`scene`, else scene 0), then the other scenes,
//! each depth first through its root nodes and their children in order (matrix, or T·R·S,
//! through the hierarchy). A mesh instanced by several nodes is analysed once, in its first
//! instance's frame (the others show the same, moved, data); a mesh no node uses is analysed
//! in its own frame; a storage location is analysed in the frame of the first mesh that reaches
//! it. Moved positions go back to that frame's local coordinates by the inverse transform
//! (refused when singular) and are stored as float32; a position the embedding did not move
//! keeps its bytes.
//!
//! # Quantised positions (`KHR_mesh_quantization`)
//! POSITION accessors of signed or unsigned 8- or 16-bit integers, normalised or not, are read
//! as the specification says (normalised: divided by the type's largest value, signed ones
//! clamped at -1), then through their node transform, which carries the dequantisation scale
//! and offset such files use. Moved positions are written back in the accessor's own type:
//! to local coordinates by the inverse transform, rounded to the nearest integer (normalised:
//! scaled first), clamped to the type's range; their `min`/`max`, which hold the stored
//! integers, rewritten as integers. [`GltfFile::as_written`] gives the positions the written
//! file will hold, so that the CLI reads the mark back from them before writing.
//!
//! # Meshopt (`EXT_meshopt_compression`)
//! A compressed buffer view is decoded (meshoptimizer's vertex, index and filter decoders,
//! `meshopt_view`) into a buffer of its own, and read as if the view held those bytes. Moved
//! positions are written into those bytes in their encoding (as above), and the stream is
//! encoded again by meshoptimizer's vertex encoder in its own format version, read back and
//! compared (the codec is lossless); a new length is relaid as for Draco (below). Position
//! streams with a filter are refused by [`GltfFile::rewritable`].
//!
//! # Draco (`KHR_draco_mesh_compression`)
//! A primitive's Draco mesh (its extension's buffer view) is decoded by libdraco (`draco`,
//! through the C++ shim csrc/draco_shim.cc; built when build.rs finds libdraco) into a buffer
//! of float32 positions, one per Draco point, the POSITION attribute being the Draco attribute
//! whose unique id the extension's `attributes.POSITION` gives; its triangles are the Draco
//! faces. Moved positions are encoded again (`draco::encode`: the file's quantisation bits, on
//! its grid when they fit it, its method, every other attribute's quantisation) and the file's
//! positions are what that mesh decodes to ([`GltfFile::as_written`]). The new stream has
//! another length: `relayout` replaces the view's bytes and moves the views after it by a
//! multiple of 4, rewriting their `byteOffset`, the view's and the buffer's `byteLength`.
//! Edgebreaker numbers the points anew; a primitive with other data in point order (attributes
//! outside the Draco mesh, morph targets, fallback data) is refused by
//! [`GltfFile::rewritable`].
//!
//! # Byte-exact rewrite
//! The output has the input's bytes except: (1) the bytes of each moved position (12 for
//! float32, 3 or 6 when quantised; a Draco mesh's view, with the layout changes above); (2) the
//! numbers of the POSITION accessors' `min` and `max` (required by the specification) of
//! each accessor whose data changed, recomputed from the written data, each number whose float32 value changed being replaced
//! by the shortest decimal that reads back as that float32 (`{:?}`: `0.25`, `-1.0`, `1e-7`),
//! everything around it (spaces, other numbers, key order) kept; an absent `min`/`max` stays
//! absent; (3) for a `data:` URI buffer, the base64 characters of the 3-byte groups that
//! changed (when the URI contains JSON escapes, such as `\/`, the whole URI string is written
//! anew); (4) in a `.glb`, the JSON chunk's length when the patched text is longer or shorter:
//! padding spaces to a multiple of 4 as the specification requires, the file length in the
//! header; (5) in a `.gltf` written beside its input under another name, the URI of each
//! changed `.bin` buffer (see below). Unknown GLB chunks are kept in place.
//!
//! # Files of a `.gltf`
//! A changed external buffer is written beside the output `.gltf` at its URI; when that is a
//! file the input itself reads (another name in the same directory), it would change the input
//! under it: the buffer is then named after the output (`out.bin`, `out-1.bin`, ...) and its
//! URI in the JSON changed to that name. Files that do not change (other buffers, images) are
//! neither copied nor written: an output in another directory needs them beside it. The
//! buffers are written first, the `.gltf` last, each atomically (`atomic_write`), all of them
//! complete in temporary files before the first rename. [`GltfFile::rewrite`] (one file of
//! bytes) serves a `.glb` and a `.gltf` whose changed buffers are `data:` URIs; so does
//! `formats::parse` (bytes, no path: the CLI's `--batch` mode), where an external buffer that
//! holds POSITION or index data is refused. Writing another extension than the input's (`.glb`
//! from `.gltf` too) writes the minimal file of positions and triangles ([`plain`]).
//!
//! # Refused, with a message
//! Truncated or malformed GLB or JSON; indices or views outside their buffers; non-finite
//! positions or transforms; sparse POSITION or index accessors; corrupt or truncated Draco
//! streams, and any Draco file in a build without libdraco; writing positions in filtered
//! meshopt streams; POSITION
//! data sharing bytes with another accessor or an image. Buffer and image URIs that leave the
//! asset's directory (`..`, absolute, percent-encoded, backslash and drive-letter forms,
//! schemes, symbolic links out) are refused before anything they name is opened, and a
//! `byteLength` larger than the bytes there before they are read (`formats::confine`,
//! docs/security.md).

mod buffers;
mod draco;
mod file;
mod glb;
mod json;
mod meshopt_view;
mod read;
mod relayout;
mod transform;
mod write;

pub use file::{GltfFile, Read};
pub use read::parse;
pub use write::plain;

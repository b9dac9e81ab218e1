//! One error type for the whole library; the FFI layer maps each variant to a status code.

use thiserror::Error;

/// Everything that can go wrong. No variant is ever produced after output was written.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    #[error("the mesh is empty (vertices: {vertices}, triangles: {triangles})")]
    EmptyMesh { vertices: usize, triangles: usize },
    #[error(
        "triangle {triangle} refers to vertex {index}, but the mesh has only {vertex_count} vertices"
    )]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertex_count: usize,
    },
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFinite { vertex: usize },
    #[error("every triangle is degenerate (zero area)")]
    Degenerate,
    #[error(
        "the mesh encloses no volume (|volume| = {volume:e} relative to its bounding box); the volume-moment alignment of the paper needs a closed solid"
    )]
    NoVolume { volume: f64 },
    #[error(
        "the mesh has too few vertices ({vertices}) for watermarking; at least {required} are needed"
    )]
    TooFewVertices { vertices: usize, required: usize },
    #[error(
        "the mesh can carry {available} bits with these parameters, but {requested} are needed (the payload, then its check bits and padding)"
    )]
    Capacity { requested: usize, available: usize },
    #[error(
        "the payload has {got} bits, but the parameters carry {expected} payload bits (exactly that many in raw mode, 1 to that many with check bits)"
    )]
    PayloadLength { expected: usize, got: usize },
    #[error("the key is empty")]
    EmptyKey,
    #[error("invalid parameter: {0}")]
    InvalidParameter(&'static str),
    #[error("the spectral decomposition of a patch did not converge")]
    EigenFailure,
    #[error(
        "the watermark would not read back: {wrong} of {bits} bits flip when the marked mesh is analysed again (flat or too irregular patches; try fewer bits or patches)"
    )]
    Unstable { wrong: usize, bits: usize },
    #[error(
        "the mesh is too large ({vertices} vertices, {triangles} triangles); at most {} vertices and {} triangles are accepted",
        crate::limits::MAX_VERTICES,
        crate::limits::MAX_TRIANGLES
    )]
    MeshTooLarge { vertices: usize, triangles: usize },
    #[error(
        "the analysis would need about {needed} bytes of memory, more than the budget of {budget} bytes (Params::memory_budget); raise the budget or use more patches"
    )]
    MemoryBudget { needed: u64, budget: u64 },
    #[error("cancelled by the progress callback")]
    Cancelled,
    #[error("{}", budget_message(*budget, *smallest))]
    PerceptualBudget {
        /// The MSDM2 budget asked for.
        budget: f64,
        /// The smallest MSDM2 of a mark that carried the payload, if any did.
        smallest: Option<f64>,
    },
}

fn budget_message(budget: f64, smallest: Option<f64>) -> String {
    match smallest {
        Some(m) => format!(
            "the payload cannot be carried within an MSDM2 of {budget}: the least visible mark that read back has MSDM2 {m:.4}"
        ),
        None => format!(
            "the payload cannot be carried within an MSDM2 of {budget}: no mark weak enough read back"
        ),
    }
}

pub type Result<T> = std::result::Result<T, Error>;

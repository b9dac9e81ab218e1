//! Evaluation bench: attacks and distortion metrics (feature `eval`), and the perceptual
//! metric MSDM2, which the library's perceptual budget also uses (always built).
#[cfg(feature = "eval")]
pub mod attacks;
pub mod edits;
mod grid;
#[cfg(feature = "eval")]
pub mod lowpoly;
#[cfg(feature = "eval")]
pub mod metrics;
pub mod msdm2;
#[cfg(feature = "eval")]
pub mod render;
#[cfg(feature = "eval")]
pub mod symmetric;

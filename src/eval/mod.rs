//! Evaluation bench.
pub mod attacks;
pub mod lowpoly;
pub mod metrics;
pub mod render;
pub mod symmetric;

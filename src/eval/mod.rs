//! Evaluation bench.
pub mod attacks;
pub mod metrics;
pub mod symmetric;

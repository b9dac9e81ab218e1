//! The paper's method (Luo, Wang, Bors, Lavoué 2009), the reproduction: one bit per
//! equal-area patch in the shape of its cloud of high-frequency coefficients, λ1/λ3 = K for a
//! 1 and a sphere for a 0 (eqs. 18-21), on the shared patch pipeline (`patches`), with the
//! automatic preset's ladder and the analysis `detect_many` shares between keys.

use super::interface::{Common, WatermarkMethod};
use super::patches;
use crate::error::Result;
use crate::mesh::Mesh;
use crate::progress::Control;
use crate::report::{Detection, Embedding};

pub use super::patches::SpectralParams;

impl WatermarkMethod for SpectralParams {
    fn validate(&self, common: &Common) -> Result<()> {
        patches::validate(self, common)
    }

    fn embed(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        bits: &[bool],
        ctl: &Control,
    ) -> Result<Embedding> {
        patches::embed(self, common, mesh, key, bits, ctl)
    }

    fn detect(&self, common: &Common, mesh: &Mesh, key: &[u8], ctl: &Control) -> Result<Detection> {
        patches::detect(self, common, mesh, key, ctl)
    }

    fn embedded_like(&self, ratio: f64) -> Option<bool> {
        patches::embedded_like(self, ratio)
    }

    fn detect_many(
        &self,
        common: &Common,
        mesh: &Mesh,
        keys: &[&[u8]],
    ) -> Option<Result<Vec<Detection>>> {
        Some(patches::detect_many(self, common, mesh, keys))
    }

    fn detect_ladder(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        ctl: &Control,
    ) -> Option<Result<(Detection, u32)>> {
        Some(patches::detect_ladder(self, common, mesh, key, ctl))
    }
}

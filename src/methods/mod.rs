//! The watermarking methods: one module per method behind one interface
//! (`interface::WatermarkMethod`), one table that says which methods exist and what each
//! supports (`METHODS`), and the one place that chooses among them (`MethodParams::imp`).
//! The command line, the bench, the C ABI and the Python package take their lists of methods
//! from the table.
//!
//! What each method is for:
//! - `spectral`, the paper's (Luo, Wang, Bors, Lavoué 2009): the reproduction;
//! - `cho-mean` and `cho-var` (Cho, Prost, Jung 2007): the paper's baselines;
//! - `surface` (beyond the paper): the robust one, which survives simplification and
//!   subdivision best;
//! - `surface-sync` (beyond the paper, issue 23): the surface mark spread over the whole
//!   surface and synchronised by its own spectrum, which survives cropping.
//!
//! A new method is a module here that implements `WatermarkMethod` for its own parameters,
//! plus, in this file, its `Method` and `MethodParams` variants, its row of `METHODS` and its
//! arm in `MethodParams::method` and `MethodParams::imp`; then its fields in the C ABI's flat
//! `SmParams` (`ffi`).
//!
//! Layering: `interface` and `patches` (the pipeline of the patch-based methods) sit below
//! the method modules, this file above them; no module imports one that imports it back
//! (tests/module_graph.rs).

pub mod cho;
pub(crate) mod interface;
pub(crate) mod patches;
pub(crate) mod proxy;
pub mod spectral;
pub mod surface;
pub mod surface_sync;

use crate::verdict;
use cho::{ChoParams, ChoVariant};
use interface::WatermarkMethod;
use spectral::SpectralParams;
use std::ffi::CStr;
use surface::SurfaceParams;
use surface_sync::SurfaceSyncParams;

/// The watermarking method.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// Luo, Wang, Bors, Lavoué 2009: one bit per equal-area patch in its spectrum.
    Spectral,
    /// Cho, Prost, Jung 2007, method I (mean of the normalised vertex norms per bin): the
    /// baseline of the paper's comparison.
    ChoMean,
    /// Cho, Prost, Jung 2007, method II (variance of the normalised vertex norms per bin).
    ChoVar,
    /// Beyond the paper (issue 6): the bit in the surface instead of a patch spectrum. M
    /// regions of equal area by direction in the aligned frame; bit j is the sign of the
    /// correlation of the surface's heights over its heat-filtered copy with a smooth
    /// key-chosen pattern over region j, and embedding moves vertices along the normals only
    /// as far as that sign's margin needs (see `surface`). Its own parameters are
    /// `SurfaceParams`; no patches, layers or repeats.
    Surface,
    /// Beyond the paper (issue 23): every bit one plane wave of the heights over the whole
    /// surface, so that a part of it carries them all, and detection that finds the
    /// original's frame again on a cropped copy from the mark's own spectrum (see
    /// `surface_sync`). Its own parameters are `SurfaceSyncParams`.
    SurfaceSync,
}

/// What `crate::detect_auto` does with a method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AutoPreset {
    /// The ladder of `Params::auto` (patches of about 500 vertices, each bit over as many
    /// patches as there are): detection tries the levels next to the suspect's own.
    Ladder,
    /// No patches, and a reading that does not depend on the vertex count: `detect_auto`
    /// reads as `detect` does.
    Unneeded,
    /// No ladder: `detect_auto` refuses with `Error::InvalidParameter`.
    Unsupported,
}

/// One row of the table of methods.
#[derive(Debug)]
pub struct MethodInfo {
    pub method: Method,
    /// The name on the command line (`--method`), in the bench's tables and in Python.
    pub c_name: &'static CStr,
    /// Its value of `SmParams.method` (an `SmMethod`). Values are never reused: 3 was the
    /// boundary-decoupled method, removed in issue 20 (last in commit 75ca9d1), and is
    /// refused.
    pub c_value: i32,
    /// One line: what the method is and what it is for.
    pub c_description: &'static CStr,
    /// Whether the automatic preset applies.
    pub auto_preset: AutoPreset,
    /// Whether a bit can be spread over several carriers (`SpectralParams::repeats`).
    pub repeats: bool,
    /// Whether check bits (`Params::check_bits`) can follow the payload: with them the verdict
    /// tells this key's mark from any other.
    pub check_bits: bool,
    /// Whether `crate::detect_many` shares one analysis of the mesh between the keys.
    pub shared_detection: bool,
    /// The method's own parameters at its defaults (`Params::for_method`).
    pub default_params: fn() -> MethodParams,
}

impl MethodInfo {
    /// `c_name` as text.
    pub fn name(&self) -> &'static str {
        self.c_name.to_str().unwrap_or_default()
    }

    /// `c_description` as text.
    pub fn description(&self) -> &'static str {
        self.c_description.to_str().unwrap_or_default()
    }
}

/// Every method, in the order the command line, the bench and `sm_method_info` list them.
/// Row i describes the `Method` variant of discriminant i (checked at compile time below).
pub const METHODS: &[MethodInfo] = &[
    MethodInfo {
        method: Method::Spectral,
        c_name: c"spectral",
        c_value: 0,
        c_description: c"The paper's method (Luo et al. 2009), the reproduction: one bit per equal-area patch in the shape of its spectral coefficients",
        auto_preset: AutoPreset::Ladder,
        repeats: true,
        check_bits: true,
        shared_detection: true,
        default_params: || MethodParams::Spectral(SpectralParams::default()),
    },
    MethodInfo {
        method: Method::ChoMean,
        c_name: c"cho-mean",
        c_value: 1,
        c_description: c"The paper's baseline (Cho et al. 2007, method I): the mean of the normalised vertex norms in one histogram bin per bit",
        auto_preset: AutoPreset::Unsupported,
        repeats: false,
        check_bits: true,
        shared_detection: false,
        default_params: || MethodParams::Cho(ChoParams::mean()),
    },
    MethodInfo {
        method: Method::ChoVar,
        c_name: c"cho-var",
        c_value: 2,
        c_description: c"The paper's baseline (Cho et al. 2007, method II): the variance of the normalised vertex norms in one histogram bin per bit",
        auto_preset: AutoPreset::Unsupported,
        repeats: false,
        check_bits: true,
        shared_detection: false,
        default_params: || MethodParams::Cho(ChoParams::var()),
    },
    MethodInfo {
        method: Method::Surface,
        c_name: c"surface",
        c_value: 4,
        c_description: c"Beyond the paper, the robust one: the bit in the surface's heights over a smoothed copy; survives simplification and subdivision best",
        auto_preset: AutoPreset::Unneeded,
        repeats: false,
        check_bits: true,
        shared_detection: true,
        default_params: || MethodParams::Surface(SurfaceParams::default()),
    },
    MethodInfo {
        method: Method::SurfaceSync,
        c_name: c"surface-sync",
        c_value: 5,
        c_description: c"Beyond the paper, the one that survives cropping: every bit over the whole surface, the frame found again from the mark's own spectrum on a part of the mesh",
        auto_preset: AutoPreset::Unneeded,
        repeats: false,
        check_bits: true,
        shared_detection: true,
        default_params: || MethodParams::SurfaceSync(SurfaceSyncParams::default()),
    },
];

/// The order in which embedding without a named method tries the methods
/// (`crate::embed_recommended`), and key-only detection reads them (`crate::detect_any`):
/// most robust at the lowest distortion first, by bench/results.md (bunny, horse, rocker-arm,
/// 3 seeds, 64 bits). `surface-sync` is `Method::RECOMMENDED`: at its default margin its
/// MRMS and MSDM2 are below `surface`'s (bunny 0.84e-4 / 0.120 against 0.85e-4 / 0.128), it
/// is as robust or more on every whole-copy row (bunny after smoothing 10 it: BER 0.000
/// against 0.036), and it alone reads crops and a part kept, its frame found again from the
/// mark. `surface` comes next (its wavelength ladder carries coarse meshes the first does
/// not settle on, and key-only detection still reads the marks it made), then `cho-mean`
/// (bunny 0.099 after noise 0.5 %, 0.167 after smoothing 10 it; MRMS 2.5e-4), the paper's
/// `spectral` (0.188, 0.349; 1.95e-4) and `cho-var` (0.250, 0.396).
pub const PREFERENCE: [Method; 5] = [
    Method::SurfaceSync,
    Method::Surface,
    Method::ChoMean,
    Method::Spectral,
    Method::ChoVar,
];

// Every method of the table has its place in the preference.
const _: () = assert!(PREFERENCE.len() == METHODS.len());

// Row i is the method of discriminant i, so `Method::info` indexes the table.
const _: () = {
    let mut i = 0;
    while i < METHODS.len() {
        assert!(METHODS[i].method as usize == i);
        i += 1;
    }
};

impl Method {
    /// The method used when none is named (`PREFERENCE`'s first): `surface-sync`.
    pub const RECOMMENDED: Method = PREFERENCE[0];

    /// The method's row of `METHODS`.
    pub fn info(self) -> &'static MethodInfo {
        &METHODS[self as usize]
    }

    /// The name on the command line and in Python, e.g. "cho-mean".
    pub fn name(self) -> &'static str {
        self.info().name()
    }

    /// The method of a name of `METHODS`.
    pub fn from_name(name: &str) -> Option<Method> {
        METHODS.iter().find(|i| i.name() == name).map(|i| i.method)
    }

    /// The method of an `SmParams.method` value; `None` for values no method has (3, the
    /// removed decoupled method's, among them).
    pub fn from_c_value(value: i32) -> Option<Method> {
        METHODS
            .iter()
            .find(|i| i.c_value == value)
            .map(|i| i.method)
    }

    /// The method's own parameters at their defaults.
    pub fn default_params(self) -> MethodParams {
        (self.info().default_params)()
    }
}

impl std::fmt::Display for Method {
    /// The name of `METHODS`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The chosen method with its own parameters (`crate::Params::method`).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MethodParams {
    /// `Method::Spectral`.
    Spectral(SpectralParams),
    /// `Method::ChoMean` or `Method::ChoVar`, by `ChoParams::variant`.
    Cho(ChoParams),
    /// `Method::Surface`.
    Surface(SurfaceParams),
    /// `Method::SurfaceSync`.
    SurfaceSync(SurfaceSyncParams),
}

impl MethodParams {
    /// Which method these are the parameters of.
    pub fn method(&self) -> Method {
        match self {
            MethodParams::Spectral(_) => Method::Spectral,
            MethodParams::Cho(c) => match c.variant {
                ChoVariant::Mean => Method::ChoMean,
                ChoVariant::Var => Method::ChoVar,
            },
            MethodParams::Surface(_) => Method::Surface,
            MethodParams::SurfaceSync(_) => Method::SurfaceSync,
        }
    }

    /// The method's row of `METHODS`.
    pub fn info(&self) -> &'static MethodInfo {
        self.method().info()
    }

    /// The dispatch: the one place that chooses a method's code.
    pub(crate) fn imp(&self) -> &dyn WatermarkMethod {
        match self {
            MethodParams::Spectral(p) => p,
            MethodParams::Cho(p) => p,
            MethodParams::Surface(p) => p,
            MethodParams::SurfaceSync(p) => p,
        }
    }

    /// The method's rule of where a soft value (`Detection::ratios`) sits: `Some(false)` where
    /// embedding puts a 0, `Some(true)` where it puts a 1, `None` elsewhere. Spectral: within
    /// √T of 1, or within √(K/T) of K; Cho: the statistic at least α/2 from neutral, on
    /// either side; surface: half the margin, on either side.
    pub fn embedded_like(&self, ratio: f64) -> Option<bool> {
        self.imp().embedded_like(ratio)
    }

    /// (k0, k1) of `verdict::counts` by this method's rule: carriers whose soft value sits
    /// where embedding puts a 0, and a 1.
    pub fn counts(&self, ratios: &[f64]) -> (usize, usize) {
        verdict::counts(ratios, |r| self.embedded_like(r))
    }
}

impl From<SpectralParams> for MethodParams {
    fn from(p: SpectralParams) -> Self {
        MethodParams::Spectral(p)
    }
}

impl From<ChoParams> for MethodParams {
    fn from(p: ChoParams) -> Self {
        MethodParams::Cho(p)
    }
}

impl From<SurfaceParams> for MethodParams {
    fn from(p: SurfaceParams) -> Self {
        MethodParams::Surface(p)
    }
}

impl From<SurfaceSyncParams> for MethodParams {
    fn from(p: SurfaceSyncParams) -> Self {
        MethodParams::SurfaceSync(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every variant, by an exhaustive match: a new one does not compile until it is listed.
    fn every_method() -> Vec<Method> {
        let all = [
            Method::Spectral,
            Method::ChoMean,
            Method::ChoVar,
            Method::Surface,
            Method::SurfaceSync,
        ];
        for m in all {
            match m {
                Method::Spectral
                | Method::ChoMean
                | Method::ChoVar
                | Method::Surface
                | Method::SurfaceSync => {}
            }
        }
        all.to_vec()
    }

    #[test]
    fn every_method_has_one_row_and_the_lookups_invert_each_other() {
        let all = every_method();
        assert_eq!(METHODS.len(), all.len());
        for m in all {
            let info = m.info();
            assert_eq!(info.method, m);
            assert_eq!(Method::from_name(info.name()), Some(m));
            assert_eq!(Method::from_c_value(info.c_value), Some(m));
            assert_eq!(m.default_params().method(), m);
            assert!(!info.description().is_empty());
            assert!(
                info.name()
                    .bytes()
                    .all(|b| b.is_ascii_lowercase() || b == b'-'),
                "{}",
                info.name()
            );
        }
        // 3 was the decoupled method: never reused.
        assert_eq!(Method::from_c_value(3), None);
        assert_eq!(Method::from_name("decoupled"), None);
    }

    #[test]
    fn the_capabilities_in_the_table_are_what_the_code_does() {
        // Empty key lists: the shared path answers without reading the mesh.
        let (p, t) = (
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0, 1, 2]],
        );
        let mesh = crate::mesh::Mesh::new(&p, &t).unwrap();
        let common = interface::Common {
            bits: 64,
            check_bits: 0,
            memory_budget: interface::DEFAULT_MEMORY_BUDGET,
            score_negatives: true,
        };
        for m in every_method() {
            let own = m.default_params();
            let info = m.info();
            assert_eq!(
                own.imp().detect_many(&common, &mesh, &[]).is_some(),
                info.shared_detection,
                "{m:?}"
            );
            assert_eq!(
                own.imp()
                    .detect_ladder(&common, &mesh, b"k", &Default::default())
                    .is_some(),
                info.auto_preset == AutoPreset::Ladder,
                "{m:?}"
            );
            assert_eq!(
                matches!(own, MethodParams::Spectral(_)),
                info.repeats,
                "{m:?}: repeats are the patches' (SpectralParams::repeats)"
            );
            // Every method takes check bits.
            let checked = interface::Common {
                check_bits: 16,
                ..common
            };
            assert_eq!(
                own.imp().validate(&checked).is_ok(),
                info.check_bits,
                "{m:?}"
            );
        }
    }
}

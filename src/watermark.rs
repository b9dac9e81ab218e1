//! The entry points: embed and detect with any method. Each checks what every method shares
//! (the parameters' common part, the payload's length, the mesh's size and memory) and then
//! calls the chosen method (`MethodParams::imp`); what a method supports beyond that comes
//! from its row of the table (`methods::METHODS`).

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::methods::AutoPreset;
use crate::methods::patches::{self, Analysis};
use crate::methods::spectral::SpectralParams;
use crate::params::Params;
use crate::progress::Control;
use crate::report::{Detection, Embedding};
use crate::verdict;

pub use crate::methods::patches::{SPLIT_MIN_BITS, bit_threshold};

/// Sections 2-3 of the paper on the given positions, and the keyed choice of carrier patches:
/// the patch analysis embedding and detection run. For the spectral method only: the other
/// methods have no patches (`Error::InvalidParameter`).
pub fn analyse(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    key: &[u8],
    params: &Params,
) -> Result<Analysis> {
    let sp: &SpectralParams = params.as_spectral().ok_or(Error::InvalidParameter(
        "the analysis is the patch segmentation of the spectral method",
    ))?;
    patches::analyse(mesh, positions, key, sp, &params.common())
}

/// Embeds `payload` (length M - c: `params.bits` minus `params.check_bits`) with `key`, by
/// `params.method`. With `params.check_bits` = c > 0 the check value of
/// `verdict::check_value` fills the last c carriers.
pub fn embed(mesh: &Mesh, key: &[u8], payload: &[bool], params: &Params) -> Result<Embedding> {
    embed_with(mesh, key, payload, params, &Control::default())
}

/// [`embed`] with progress reports and cancellation through `ctl` (the output does not
/// depend on it).
pub fn embed_with(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    params: &Params,
    ctl: &Control,
) -> Result<Embedding> {
    params.validate()?;
    if payload.len() != params.payload_bits() {
        return Err(Error::PayloadLength {
            expected: params.payload_bits(),
            got: payload.len(),
        });
    }
    let mut full = payload.to_vec();
    full.extend(verdict::check_value(payload, params.check_bits));
    params.check_mesh_budget(mesh.vertex_count(), mesh.triangle_count())?;
    params
        .method
        .imp()
        .embed(&params.common(), mesh, key, &full, ctl)
}

/// Blind detection (section 5.2): reads `params.bits` bits with `key`, without the original,
/// by `params.method`, and judges whether they are this key's watermark (`verdict::judge`).
pub fn detect(mesh: &Mesh, key: &[u8], params: &Params) -> Result<Detection> {
    detect_with(mesh, key, params, &Control::default())
}

/// [`detect`] with progress reports and cancellation through `ctl`.
pub fn detect_with(mesh: &Mesh, key: &[u8], params: &Params, ctl: &Control) -> Result<Detection> {
    params.check_mesh_budget(mesh.vertex_count(), mesh.triangle_count())?;
    params.validate()?;
    params.method.imp().detect(&params.common(), mesh, key, ctl)
}

/// Blind detection with the automatic preset ([`Params::auto`]) for `bits` payload bits. The
/// ladder level follows the vertex count, which simplification or subdivision of the suspect
/// changes, so the levels next to the suspect's own are tried as well: the level whose
/// patches agree within each bit (largest F statistic of ln ratio by bit, at least 5
/// standard deviations above its null mean) wins; else the level whose score is least likely
/// on an unmarked mesh, if p_score <= 0.01 (that is how level 0, one patch per bit, is
/// recognised: its false alarms then at most quadruple, one chance per level tried);
/// else the suspect's own level is read. The levels tried are the suspect's own k, k + 1,
/// k - 1 and k - 2 (subdivision quadruples the vertex count). Returns the detection and the
/// parameters it used.
pub fn detect_auto(mesh: &Mesh, key: &[u8], bits: usize) -> Result<(Detection, Params)> {
    let base = Params {
        bits,
        ..Params::default()
    };
    detect_auto_with(mesh, key, &base, &Control::default())
}

/// [`detect_auto`] with the caller's parameters (`bits`, `check_bits`, `memory_budget`, the
/// method and its bit rule; the ladder sets `patches`, `layers` and `repeats`:
/// [`Params::at_auto_level`]) and progress reports (each names the ladder level it reads) and
/// cancellation through `ctl`. A method whose table row says `AutoPreset::Unneeded` (the
/// surface method: no patches, so no ladder) reads as [`detect_with`] does; one that says
/// `AutoPreset::Unsupported` (Cho's) is refused with `Error::InvalidParameter`.
pub fn detect_auto_with(
    mesh: &Mesh,
    key: &[u8],
    base: &Params,
    ctl: &Control,
) -> Result<(Detection, Params)> {
    let ladder = match base.method.info().auto_preset {
        AutoPreset::Ladder => base
            .method
            .imp()
            .detect_ladder(&base.common(), mesh, key, ctl),
        AutoPreset::Unneeded => None,
        AutoPreset::Unsupported => {
            return Err(Error::InvalidParameter(
                "the automatic preset needs a method with patches",
            ));
        }
    };
    match ladder {
        Some(read) => read.map(|(d, level)| (d, base.at_auto_level(level))),
        None => detect_with(mesh, key, base, ctl).map(|d| (d, *base)),
    }
}

/// `detect` for many keys against one mesh: result i is exactly `detect(mesh, keys[i],
/// params)`. Methods whose table row says `shared_detection` (the spectral method) analyse
/// the mesh once for all keys: the key reaches the segmentation through α alone (one of
/// `key::ALPHA_LEVELS` values), so the mesh is segmented and every usable patch measured once
/// per distinct α, and each key then only chooses, orders and unscrambles its carriers. For
/// calibration (many wrong keys) and for users holding several keys. The others (Cho's
/// histogram, cheap and key-independent anyway; the surface method's measure, which does not
/// depend on α) read key by key.
pub fn detect_many(mesh: &Mesh, keys: &[&[u8]], params: &Params) -> Result<Vec<Detection>> {
    params.validate()?;
    if keys.iter().any(|k| k.is_empty()) {
        return Err(Error::EmptyKey);
    }
    if params.method.info().shared_detection {
        if let Some(shared) = params
            .method
            .imp()
            .detect_many(&params.common(), mesh, keys)
        {
            return shared;
        }
    }
    keys.iter().map(|k| detect(mesh, k, params)).collect()
}

//! The entry points: embed and detect with any method. Each checks what every method shares
//! (the parameters' common part, the payload's length, the mesh's size and memory) and then
//! calls the chosen method (`MethodParams::imp`); what a method supports beyond that comes
//! from its row of the table (`methods::METHODS`).

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::methods::interface::Shared;
use crate::methods::patches::{self, Analysis};
use crate::methods::spectral::SpectralParams;
use crate::methods::surface::{SurfaceParams, WAVELENGTH_LADDER};
use crate::methods::surface_sync::{SurfaceSyncParams, SyncSearch};
use crate::methods::{AutoPreset, Method, MethodParams, PREFERENCE};
use crate::params::CARRIER_COUNTS;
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

/// Embeds `payload` with `key`, by `params.method`. In raw mode (`params.check_bits` = 0) the
/// payload has exactly M = `params.bits` bits; with c > 0 check bits it has at most M - c, and
/// the carriers hold the payload, its check value (`verdict::check_value`) and zeros up to M
/// (`verdict::seal`; none when the payload has M - c bits).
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
    embed_shared(mesh, key, payload, params, ctl, &mut Shared::default())
}

/// [`embed_with`], leaving in `shared` what the method's detection of the output on this
/// mesh's adjacency need not compute again (`WatermarkMethod::embed_shared`).
fn embed_shared(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    params: &Params,
    ctl: &Control,
    shared: &mut Shared,
) -> Result<Embedding> {
    params.validate()?;
    // With check bits a shorter payload is carried with zero padding (`verdict::seal`), which
    // detection finds without being told its length; raw mode carries exactly M bits.
    let fits = match params.check_bits {
        0 => payload.len() == params.bits,
        _ => !payload.is_empty() && payload.len() <= params.payload_bits(),
    };
    if !fits {
        return Err(Error::PayloadLength {
            expected: params.payload_bits(),
            got: payload.len(),
        });
    }
    let full = verdict::seal(payload, params.bits, params.check_bits);
    params.check_mesh_budget(mesh.vertex_count(), mesh.triangle_count())?;
    params
        .method
        .imp()
        .embed_shared(&params.common(), mesh, key, &full, ctl, shared)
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
/// calibration (many wrong keys) and for users holding several keys. The surface method
/// shares its heat filter, regions, heights and decoy correlations, which no key changes, and
/// correlates each key's patterns; Cho's histogram (cheap and key-independent anyway) is read
/// key by key.
pub fn detect_many(mesh: &Mesh, keys: &[&[u8]], params: &Params) -> Result<Vec<Detection>> {
    detect_many_scoring(mesh, keys, params, true)
}

/// [`detect_many`], scoring the readings that are not found only if `score_negatives`
/// (`Common::score_negatives`).
fn detect_many_scoring(
    mesh: &Mesh,
    keys: &[&[u8]],
    params: &Params,
    score_negatives: bool,
) -> Result<Vec<Detection>> {
    params.validate()?;
    if keys.iter().any(|k| k.is_empty()) {
        return Err(Error::EmptyKey);
    }
    let common = crate::methods::interface::Common {
        score_negatives,
        ..params.common()
    };
    if params.method.info().shared_detection {
        if let Some(shared) = params.method.imp().detect_many(&common, mesh, keys) {
            return shared;
        }
    }
    let ctl = Control::default();
    keys.iter()
        .map(|k| {
            detect_shared(
                mesh,
                k,
                params,
                &ctl,
                &mut Shared::default(),
                score_negatives,
            )
        })
        .collect()
}

/// What [`embed_recommended`] did: the embedding, the parameters it used (what detection
/// needs to read it with a named method; [`detect_any`] finds them itself) and the choices it
/// passed over, with why.
#[derive(Debug, Clone, PartialEq)]
pub struct Recommended {
    pub embedding: Embedding,
    pub params: Params,
    /// Each method (or level of one) tried before `params` and why it could not carry the
    /// payload on this mesh, in the order tried.
    pub passed_over: Vec<(Params, Error)>,
    /// The robustness check of the output ([`mild_reads`]), one read per edit of
    /// [`MILD_EDITS`]; empty for a mesh of more than [`ROBUSTNESS_CHECK_MAX_VERTICES`].
    pub robustness: Vec<MildRead>,
    /// The strength used, a factor of the method's default (`Params::with_strength`, one of
    /// [`ROBUST_STRENGTHS`]): above 1 when the default's output did not survive every mild
    /// edit and a stronger one did.
    pub strength: f64,
}

/// What a mark read after one mild edit of its output ([`mild_reads`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MildRead {
    /// The edit, as in [`MILD_EDITS`] ("noise 0.1 %", ...).
    pub edit: &'static str,
    /// Carried bits (payload, check value, padding) read wrong after it.
    pub wrong: usize,
    /// Whether detection with the parameters used found this key's mark with exactly the
    /// payload (raw mode: no bit wrong).
    pub found: bool,
}

/// The mild edits of the robustness check, those nearly symmetric objects are measured by
/// (`eval::edits`): uniform noise of 0.1 % of the mean distance to the centroid (seed 1),
/// 9-bit quantisation, 5 umbrella smoothing iterations with λ = 0.1.
pub const MILD_EDITS: [&str; 3] = ["noise 0.1 %", "quantisation 9 bits", "smoothing 5 it"];

/// The edits at the levels users meet, which the robustness check reads after the mild ones:
/// noise of 0.3 %, 8-bit quantisation, 10 smoothing iterations (λ = 0.1) and simplification
/// to half the faces (meshoptimizer). A mark that survives the mild edits only is kept when
/// no strength survives these, and said so.
pub const USER_EDITS: [&str; 4] = [
    "noise 0.3 %",
    "quantisation 8 bits",
    "smoothing 10 it",
    "simplification 50 %",
];

/// Below this many vertices the defaults strengthen a mark until it survives the edits users
/// meet ([`USER_EDITS`]) as well as the mild ones; from it up only until it survives the mild
/// ones, and the check says which of the others it does not survive. Measured (2 keys each,
/// 48-bit payloads): at the default strength bunny, horse and rocker-arm (10,044 vertices)
/// each lose at least one key's mark to one of them, and surviving them all took 1.5-2 times
/// the strength, so scans keep the default's distortion; a 5k-vertex copy of the bunny loses
/// the mark to every one of them at 1 to 2 times.
pub const USER_LEVEL_BELOW_VERTICES: usize = 10_000;

/// The largest mesh whose output [`embed_recommended`] checks (seven more detections, and
/// more embeddings when the default strength does not survive).
pub const ROBUSTNESS_CHECK_MAX_VERTICES: usize = 300_000;

/// The strengths [`embed_recommended`] tries, in order, until the output survives every
/// edit of the check. Measured on homer mirrored (6,051 vertices, 10 keys, 32-bit payloads
/// in 64 carriers, smoothing 5 it): found 7 / 10 at the default margin, 10 / 10 at 1.5 and
/// at 2 times it. 3 only for the edits users meet on a small mesh
/// ([`USER_LEVEL_BELOW_VERTICES`]), where the margin is small next to what an edit changes
/// in a region of few vertices.
pub const ROBUST_STRENGTHS: [f64; 4] = [1.0, 1.5, 2.0, 3.0];

/// Reads the mark in `positions` (an output of embedding into `mesh`, same connectivity)
/// after each of [`MILD_EDITS`], with `params`, against `payload`.
pub fn mild_reads(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    key: &[u8],
    params: &Params,
    payload: &[bool],
    ctl: &Control,
) -> Result<Vec<MildRead>> {
    edit_reads(mesh, positions, key, params, payload, ctl, &MILD_EDITS)
}

/// [`mild_reads`] after [`MILD_EDITS`] and then [`USER_EDITS`]: the whole robustness check.
pub fn robustness_reads(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    key: &[u8],
    params: &Params,
    payload: &[bool],
    ctl: &Control,
) -> Result<Vec<MildRead>> {
    let all: Vec<&'static str> = MILD_EDITS.iter().chain(&USER_EDITS).copied().collect();
    edit_reads(mesh, positions, key, params, payload, ctl, &all)
}

fn edit_reads(
    mesh: &Mesh,
    positions: &[[f64; 3]],
    key: &[u8],
    params: &Params,
    payload: &[bool],
    ctl: &Control,
    which: &[&'static str],
) -> Result<Vec<MildRead>> {
    use crate::eval::edits;
    let triangles = mesh.triangles();
    let carried = if params.check_bits > 0 {
        verdict::seal(payload, params.bits, params.check_bits)
    } else {
        payload.to_vec()
    };
    let mut reads = Vec::new();
    for &edit in which {
        // The edits that keep the connectivity read the mesh's own triangles.
        let mut simplified = None;
        let q = match edit {
            "noise 0.1 %" => edits::noise(positions, 0.001, 1),
            "noise 0.3 %" => edits::noise(positions, 0.003, 1),
            "quantisation 9 bits" => edits::quantize(positions, 9),
            "quantisation 8 bits" => edits::quantize(positions, 8),
            "smoothing 5 it" => edits::smooth(positions, triangles, edits::SMOOTH_LAMBDA, 5),
            "smoothing 10 it" => edits::smooth(positions, triangles, edits::SMOOTH_LAMBDA, 10),
            _ => {
                let (q, t) = edits::simplify(positions, triangles, 0.5);
                simplified = Some(t);
                q
            }
        };
        let t = simplified.as_deref().unwrap_or(triangles);
        let read = Mesh::new(&q, t).and_then(|m| detect_with(&m, key, params, ctl));
        let d = match read {
            Ok(d) => d,
            Err(Error::Cancelled) => return Err(Error::Cancelled),
            Err(_) => {
                reads.push(MildRead {
                    edit,
                    wrong: params.bits,
                    found: false,
                });
                continue;
            }
        };
        let wrong = d.bits.iter().zip(&carried).filter(|(a, b)| a != b).count();
        let found = if params.check_bits > 0 {
            d.verdict == verdict::Verdict::Found && d.payload() == payload
        } else {
            wrong == 0
        };
        reads.push(MildRead { edit, wrong, found });
    }
    Ok(reads)
}

/// Embedding at `params` that reads back blindly with exactly the payload, else why not.
pub(crate) fn embed_verified(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    params: &Params,
    ctl: &Control,
) -> Result<Embedding> {
    let mut shared = Shared::default();
    embed_shared(mesh, key, payload, params, ctl, &mut shared).and_then(|embedding| {
        let marked = mesh.moved(&embedding.positions)?;
        // What the embedding left of its output's analysis is the marked mesh's only if the
        // two share the adjacency it was computed on (they do unless the moves changed
        // the weld).
        if !marked.shares_adjacency(mesh) {
            shared = Shared::default();
        }
        let d = detect_shared(
            &marked,
            key,
            params,
            ctl,
            &mut shared,
            !scored_lazily(params),
        )?;
        if d.verdict == verdict::Verdict::Found && d.payload() == payload {
            Ok(embedding)
        } else {
            let wrong = d
                .payload()
                .iter()
                .zip(payload)
                .filter(|(a, b)| a != b)
                .count()
                .max(1);
            Err(Error::Unstable {
                wrong,
                bits: payload.len(),
            })
        }
    })
}

/// Whether the check's reads say the output survives what it must: on a mesh of fewer than
/// [`USER_LEVEL_BELOW_VERTICES`] vertices every edit of the check, else every mild one (an
/// unchecked output, of a mesh too large for the check, passes).
fn survives_required(mesh: &Mesh, reads: &[MildRead]) -> bool {
    let user_level = mesh.vertex_count() < USER_LEVEL_BELOW_VERTICES;
    reads
        .iter()
        .filter(|r| user_level || MILD_EDITS.contains(&r.edit))
        .all(|r| r.found)
}

/// The robustness check of a choice's output ([`robustness_reads`]), and the stronger
/// embeddings of [`ROBUST_STRENGTHS`] when it does not survive what it must: on a mesh of
/// fewer than [`USER_LEVEL_BELOW_VERTICES`] vertices every edit of the check, else every mild
/// one ([`MILD_EDITS`]). The first strength that does is kept; else the first that survives
/// every mild edit; else the default's (the least distortion). Its reads say what it
/// survives.
fn strengthened(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    embedding: Embedding,
    params: Params,
    ctl: &Control,
) -> Result<(Embedding, Params, Vec<MildRead>, f64)> {
    if mesh.vertex_count() > ROBUSTNESS_CHECK_MAX_VERTICES {
        return Ok((embedding, params, Vec::new(), 1.0));
    }
    // What a strength must survive: every edit of the check on a small mesh, the mild ones on
    // a larger one (whose distortion stays the default's); the others are read and reported.
    let user_level = mesh.vertex_count() < USER_LEVEL_BELOW_VERTICES;
    let mild = |reads: &[MildRead]| {
        reads
            .iter()
            .filter(|r| MILD_EDITS.contains(&r.edit))
            .all(|r| r.found)
    };
    let first = robustness_reads(mesh, &embedding.positions, key, &params, payload, ctl)?;
    if survives_required(mesh, &first) {
        return Ok((embedding, params, first, 1.0));
    }
    let mut fallback: Option<(Embedding, Params, Vec<MildRead>, f64)> = None;
    let first_mild = mild(&first);
    let default = (embedding, params, first, 1.0);
    if first_mild {
        fallback = Some(default.clone());
    }
    for &s in &ROBUST_STRENGTHS[1..] {
        // Above twice the default only for the edits users meet on a small mesh.
        if !user_level && s > 2.0 {
            break;
        }
        let p = params.with_strength(s);
        let e = match embed_verified(mesh, key, payload, &p, ctl) {
            Ok(e) => e,
            Err(Error::Cancelled) => return Err(Error::Cancelled),
            Err(_) => continue,
        };
        let reads = robustness_reads(mesh, &e.positions, key, &p, payload, ctl)?;
        if survives_required(mesh, &reads) {
            return Ok((e, p, reads, s));
        }
        if fallback.is_none() && mild(&reads) {
            fallback = Some((e, p, reads, s));
        }
    }
    Ok(fallback.unwrap_or(default))
}

/// The parameters a method is tried with when none is named, in order: its defaults with the
/// default check bits and the carriers for the payload (`Params::for_payload`), and for the
/// surface method the longer wavelengths of its ladder for coarse meshes after them.
fn variants(method: Method, payload_bits: usize) -> Vec<Params> {
    let base = Params::for_payload(method, payload_bits);
    match base.method {
        MethodParams::Surface(_) => (0..WAVELENGTH_LADDER.len())
            .filter_map(SurfaceParams::at_level)
            .map(|sp| Params {
                method: MethodParams::Surface(sp),
                ..base
            })
            .collect(),
        // Key-only detection reads its marks in the suspect's own frame at each carrier
        // count, and searches once at the end (`key_only_plan`): a search costs seconds.
        MethodParams::SurfaceSync(s) => vec![Params {
            method: MethodParams::SurfaceSync(SurfaceSyncParams {
                search: SyncSearch::Never,
                ..s
            }),
            ..base
        }],
        _ => vec![base],
    }
}

/// Whether an error says that these parameters cannot carry the payload on this mesh (so
/// another method or level may), rather than that the input or the call is bad.
fn cannot_carry(e: &Error) -> bool {
    matches!(
        e,
        Error::TooFewVertices { .. }
            | Error::Capacity { .. }
            | Error::Unstable { .. }
            | Error::NoVolume { .. }
            | Error::InvalidParameter(_)
            | Error::EigenFailure
    )
}

/// Embedding without a named method (issue 21): the methods of `methods::PREFERENCE` in
/// order, each at `variants` (the surface method: its default wavelength, then the longer ones
/// of `surface::WAVELENGTH_LADDER` for meshes too coarse for it or on which it does not
/// settle, `SurfaceParams::at_level`), with
/// `verdict::DEFAULT_CHECK_BITS` check bits and M = `params::carriers_for`; the first whose
/// output reads back as this key's mark with exactly this payload (blind detection of the
/// output with the same parameters: found, no bit wrong) is kept. A payload of up to 64 bits
/// is then read back by [`detect_any`] with only the key. The kept output is then read after
/// each of [`MILD_EDITS`] (the robustness check, on meshes of up to
/// [`ROBUSTNESS_CHECK_MAX_VERTICES`] vertices); when one loses the mark, the same choice is
/// embedded at the stronger [`ROBUST_STRENGTHS`] in turn and the first that survives all three
/// is kept, else the default strength's output (`Recommended::robustness` says what it
/// survives). Errors that say nothing can carry it (an empty key, a bad mesh, cancellation,
/// the memory budget) return at once; when no method can carry it, the first method's error.
pub fn embed_recommended(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    ctl: &Control,
) -> Result<Recommended> {
    embed_choosing(mesh, key, payload, &PREFERENCE, ctl)
}

/// [`embed_recommended`] among `methods` only, in their order: e.g. one named method at its
/// defaults, with its coarse-mesh levels (`variants`), as the command line does for `--method M`
/// without parameters of its own.
pub fn embed_choosing(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    methods: &[Method],
    ctl: &Control,
) -> Result<Recommended> {
    choose(mesh, key, payload, methods, ctl, true)
}

/// [`embed_choosing`] at the methods' default strength, without the robustness check
/// (`budget::embed_within_msdm2` turns the strength down from there).
pub(crate) fn embed_recommended_default_strength(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    methods: &[Method],
    ctl: &Control,
) -> Result<Recommended> {
    choose(mesh, key, payload, methods, ctl, false)
}

fn choose(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    methods: &[Method],
    ctl: &Control,
    check: bool,
) -> Result<Recommended> {
    if key.is_empty() {
        return Err(Error::EmptyKey);
    }
    if methods.is_empty() {
        return Err(Error::InvalidParameter("no method to choose from"));
    }
    let mut passed_over: Vec<(Params, Error)> = Vec::new();
    // The first level whose output the check finds too fragile at every strength is kept
    // while the longer wavelengths after it, and the next surface method, are tried; if none
    // of them survives either, it is the answer (with the passed-over list of its own time).
    // The methods after those are weaker than either surface method everywhere on the bench,
    // so a fragile surface mark is not traded for one of them.
    let mut fragile: Option<Recommended> = None;
    for (i, &method) in methods.iter().enumerate() {
        for params in variants(method, payload.len()) {
            match embed_verified(mesh, key, payload, &params, ctl) {
                Ok(embedding) => {
                    let (embedding, params, robustness, strength) = if check {
                        strengthened(mesh, key, payload, embedding, params, ctl)?
                    } else {
                        (embedding, params, Vec::new(), 1.0)
                    };
                    let chosen = Recommended {
                        embedding,
                        params: reported(&params),
                        passed_over: passed_over.clone(),
                        robustness,
                        strength,
                    };
                    if !check || survives_required(mesh, &chosen.robustness) {
                        return Ok(chosen);
                    }
                    let wrong = chosen
                        .robustness
                        .iter()
                        .filter(|r| !r.found)
                        .map(|r| r.wrong)
                        .max()
                        .unwrap_or(1)
                        .max(1);
                    passed_over.push((
                        chosen.params,
                        Error::Unstable {
                            wrong,
                            bits: chosen.params.bits,
                        },
                    ));
                    fragile.get_or_insert(chosen);
                }
                Err(e) if cannot_carry(&e) => passed_over.push((params, e)),
                Err(e) => return Err(e),
            }
        }
        let surface_next = methods
            .get(i + 1)
            .is_some_and(|m| matches!(m, Method::Surface | Method::SurfaceSync));
        if let Some(f) = fragile.take_if(|_| !surface_next) {
            return Ok(f);
        }
    }
    if let Some(f) = fragile {
        return Ok(f);
    }
    // The error that says most about what the mesh can do: the largest capacity a method
    // offered, else too few vertices, else the first method's.
    let capacity = passed_over
        .iter()
        .filter_map(|(_, e)| match e {
            Error::Capacity { available, .. } => Some((*available, e)),
            _ => None,
        })
        .max_by_key(|(a, _)| *a)
        .map(|(_, e)| e.clone());
    let few = passed_over
        .iter()
        .find(|(_, e)| matches!(e, Error::TooFewVertices { .. }))
        .map(|(_, e)| e.clone());
    Err(capacity
        .or(few)
        .or_else(|| passed_over.first().map(|(_, e)| e.clone()))
        .expect("every method was tried"))
}

/// What [`detect_any`] found, and how.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyOnly {
    /// The reading: when found, the one whose check value matched, with `p_false` counting
    /// every reading of the plan (`readings`); else the best guess, the reading whose score
    /// is least likely without a mark (smallest `p_score`).
    pub detection: Detection,
    /// The method and parameters of that reading.
    pub params: Params,
    /// Readings in the plan (methods, levels and carrier counts); each one is a chance for a
    /// wrong key to pass a check, all counted in `detection.p_false`.
    pub readings: usize,
}

/// The readings key-only detection tries, in order: every method of `methods::PREFERENCE`
/// at each of its `variants` (the surface method's levels), each at every carrier count of
/// `params::CARRIER_COUNTS`, with
/// `verdict::DEFAULT_CHECK_BITS` check bits: everything [`embed_recommended`] and a named
/// method at its defaults (`Params::for_payload`) produce for payloads of up to 64 bits; then
/// on open meshes surface-sync's search for a cropped copy of a 64-bit payload's mark.
pub fn key_only_plan() -> Vec<Params> {
    let mut plan = Vec::new();
    for &method in &PREFERENCE {
        // Each variant at every carrier count in turn: the readings of one analysis (the
        // surface method's filter at one wavelength) follow each other, and `detect_plan`
        // analyses once for them (`interface::Shared`).
        let levels = variants(method, CARRIER_COUNTS[0] - verdict::DEFAULT_CHECK_BITS).len();
        for level in 0..levels {
            for m in CARRIER_COUNTS {
                let Some(&p) = variants(method, m - verdict::DEFAULT_CHECK_BITS).get(level) else {
                    continue;
                };
                // The paper preset's N patches in κ layers never hold more than N + κ
                // carriers (bunny: 71 patches of N = 70, 69 usable): embedding refuses 80 and
                // 96, so reading them would only cost an analysis per α level.
                let holds = p
                    .as_spectral()
                    .is_none_or(|sp| m * sp.repeats <= sp.patches + sp.layers);
                if holds {
                    plan.push(Params { bits: m, ..p });
                }
            }
        }
    }
    // Last, the search for a cropped copy's frame, only on open meshes (a cut leaves
    // boundary edges): one search (about 5 s on a 35k-vertex crop, the spectrum included)
    // where nothing else was found, for the marks of every carrier count at once
    // (`SurfaceSyncParams::search_from`), instead of one per count on every mesh without the
    // mark (`SyncSearch::WhenOpen`).
    let m = *CARRIER_COUNTS.last().expect("three counts");
    let searched = Params::for_payload(Method::SurfaceSync, m - verdict::DEFAULT_CHECK_BITS);
    if let MethodParams::SurfaceSync(s) = searched.method {
        plan.push(Params {
            method: MethodParams::SurfaceSync(SurfaceSyncParams {
                search: SyncSearch::WhenOpen,
                search_from: CARRIER_COUNTS[0],
                ..s
            }),
            ..searched
        });
    }
    plan
}

/// The readings of [`key_only_plan`] that can hold a payload of `payload_bits` bits: those
/// at its carrier count (`params::carriers_for`) when the defaults' counts hold it; a longer
/// payload (in L + 32 carriers, which only a reading told its length finds) at each reading
/// of the smallest count, at that M. `None`: the whole plan (every length up to 64 bits).
pub fn key_only_plan_of(payload_bits: Option<usize>) -> Vec<Params> {
    let plan = key_only_plan();
    let Some(b) = payload_bits else {
        return plan;
    };
    plan.into_iter()
        .filter_map(|p| {
            let m = crate::params::carriers_for(b, p.check_bits);
            // The search reads every count at once: here only this one.
            if let MethodParams::SurfaceSync(s) = p.method
                && s.search_from > 0
            {
                let s = SurfaceSyncParams {
                    search_from: 0,
                    ..s
                };
                return Some(Params {
                    bits: m,
                    method: MethodParams::SurfaceSync(s),
                    ..p
                });
            }
            let smallest = CARRIER_COUNTS[0];
            if CARRIER_COUNTS.contains(&m) {
                (p.bits == m).then_some(p)
            } else {
                (p.bits == smallest).then_some(Params { bits: m, ..p })
            }
        })
        .collect()
}

/// [`detect_with`] as one reading of a plan, with what the readings before it left in
/// `shared` (`WatermarkMethod::detect_shared`): the same result, but for the score of a
/// reading that is not found when `score_negatives` is false (`Common::score_negatives`).
fn detect_shared(
    mesh: &Mesh,
    key: &[u8],
    params: &Params,
    ctl: &Control,
    shared: &mut Shared,
    score_negatives: bool,
) -> Result<Detection> {
    params.check_mesh_budget(mesh.vertex_count(), mesh.triangle_count())?;
    params.validate()?;
    let common = crate::methods::interface::Common {
        score_negatives,
        ..params.common()
    };
    params
        .method
        .imp()
        .detect_shared(&common, mesh, key, ctl, shared)
}

/// Whether a reading's method scores a reading whose check fails only when asked to
/// (`Common::score_negatives`): the surface methods, whose decoys cost most of a negative.
fn scored_lazily(params: &Params) -> bool {
    matches!(
        params.method,
        MethodParams::Surface(_) | MethodParams::SurfaceSync(_)
    )
}

/// The parameters a found reading of `params` read its `carriers` with (`reported`): the
/// search of every carrier count at once (`SurfaceSyncParams::search_from`) reports the count
/// it found, so that named detection with them reads that layout alone.
fn read_as(params: &Params, carriers: usize) -> Params {
    let p = reported(params);
    match params.method {
        MethodParams::SurfaceSync(s) if s.search_from > 0 => Params {
            bits: carriers,
            ..p
        },
        _ => p,
    }
}

/// The parameters a plan's reading or an embedding reports: surface-sync's with the method's
/// own search (`SurfaceSyncParams::default`), so that detection named with them also reads a
/// cropped copy of the mark; the search a plan makes or skips is the plan's business.
pub(crate) fn reported(params: &Params) -> Params {
    match params.method {
        MethodParams::SurfaceSync(s) => Params {
            method: MethodParams::SurfaceSync(SurfaceSyncParams {
                search: SurfaceSyncParams::default().search,
                search_from: 0,
                ..s
            }),
            ..*params
        },
        _ => *params,
    }
}

/// The false-alarm probability of key-only detection on `mesh`: the union over the readings
/// of `plan` of each one's chance that a wrong key passes its check of some payload length
/// (`verdict::p_unseal`) after each error pattern soft decoding tries (`verdict::patterns_tried`)
/// in some orientation the suspect's frame allows (`Frame::candidates`;
/// the methods that read in the frame try them all, issue 27).
/// `open`: whether the mesh has boundary edges (`SyncSearch::WhenOpen`), found once by
/// `applying`.
fn plan_p_false(mesh: &Mesh, plan: &[Params], open: bool) -> f64 {
    let orientations = crate::align::frame(mesh).map_or(1, |f| f.candidates().len());
    plan.iter()
        .map(|p| {
            let o = match p.method {
                MethodParams::Cho(_) => 1,
                // The search's readings too (`surface_sync::p_false_of`).
                MethodParams::SurfaceSync(s) => {
                    return crate::methods::surface_sync::p_false_of(
                        orientations,
                        &s.search_counts(p.bits),
                        p.check_bits,
                        match s.search {
                            SyncSearch::WhenOpen => open,
                            always_or_never => always_or_never.runs_on(mesh),
                        },
                    );
                }
                _ => orientations,
            };
            // Every flip pattern of soft-decision decoding is a hypothesis too.
            let patterns = verdict::patterns_tried(p.bits, p.check_bits) as f64;
            o as f64 * patterns * verdict::p_unseal(p.bits, p.check_bits)
        })
        .sum::<f64>()
        .min(1.0)
}

/// The readings of `plan` that apply to `mesh`, in order: surface-sync's search of open meshes
/// (`SyncSearch::WhenOpen`) is neither made nor counted on a closed one (all of them if none
/// would apply: a caller's plan of that one search). The mesh's boundary is looked for once,
/// and only when the plan has such a reading.
/// Also whether the mesh is open (false, without looking, when the plan has no such reading).
fn applying(mesh: &Mesh, plan: &[Params]) -> (Vec<Params>, bool) {
    let when_open = |p: &Params| matches!(p.method, MethodParams::SurfaceSync(s) if s.search == SyncSearch::WhenOpen);
    if !plan.iter().any(when_open) {
        return (plan.to_vec(), false);
    }
    if SyncSearch::WhenOpen.runs_on(mesh) {
        return (plan.to_vec(), true);
    }
    let applying: Vec<Params> = plan.iter().filter(|p| !when_open(p)).copied().collect();
    if applying.is_empty() {
        (plan.to_vec(), false)
    } else {
        (applying, false)
    }
}

/// The readings [`detect_any`] makes on `mesh`: [`key_only_plan`]'s that apply to it.
pub fn key_only_plan_for(mesh: &Mesh) -> Vec<Params> {
    applying(mesh, &key_only_plan()).0
}

/// Blind detection with only the key (issue 21): reads `key_only_plan` in order and keeps the
/// first reading that is this key's mark (check value matched, `verdict::unseal`), whose
/// method, parameters and payload length it reports. Several readings are several chances for
/// a wrong key, so `p_false` of a found mark is the union over the whole plan (`plan_p_false`,
/// about 1e-8 on most meshes), not the one reading's. Readings that cannot apply to the mesh
/// (too few vertices for the carriers, a capacity below them) are skipped; other errors
/// return.
pub fn detect_any(mesh: &Mesh, key: &[u8], ctl: &Control) -> Result<KeyOnly> {
    let plan = key_only_plan();
    detect_any_plan(mesh, &[key], &plan, ctl).map(|mut v| v.remove(0))
}

/// [`detect_any`] for many keys against one mesh (fingerprinting: which buyer's key marked
/// this copy): result i is exactly `detect_any(mesh, keys[i])`, with the analysis each reading
/// shares between keys done once (`detect_many`).
pub fn detect_any_many(mesh: &Mesh, keys: &[&[u8]]) -> Result<Vec<KeyOnly>> {
    let plan = key_only_plan();
    detect_any_plan(mesh, keys, &plan, &Control::default())
}

/// [`detect_any`] over the caller's `plan` of readings (e.g. one named method at each carrier
/// count of `params::CARRIER_COUNTS`): the first that is this key's mark, with `p_false`
/// counting the whole plan; else the best guess, the reading with the smallest `p_score`.
pub fn detect_plan(mesh: &Mesh, key: &[u8], plan: &[Params], ctl: &Control) -> Result<KeyOnly> {
    if plan.is_empty() {
        return Err(Error::InvalidParameter("the plan of readings is empty"));
    }
    // The caller's parameters must be valid; a carrier count above what they hold (Cho's
    // bins) is a reading that does not apply, skipped as on a mesh too small for it.
    for p in plan {
        match p.validate() {
            Ok(()) | Err(Error::Capacity { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    detect_any_plan(mesh, &[key], plan, ctl).map(|mut v| v.remove(0))
}

fn detect_any_plan(
    mesh: &Mesh,
    keys: &[&[u8]],
    plan: &[Params],
    ctl: &Control,
) -> Result<Vec<KeyOnly>> {
    if keys.iter().any(|k| k.is_empty()) {
        return Err(Error::EmptyKey);
    }
    plan[0].check_mesh_budget(mesh.vertex_count(), mesh.triangle_count())?;
    let (plan, open) = applying(mesh, plan);
    let p_false = plan_p_false(mesh, &plan, open);
    let mut out: Vec<Option<KeyOnly>> = vec![None; keys.len()];
    let mut guess: Vec<Option<(usize, KeyOnly)>> = vec![None; keys.len()];
    // The best unscored reading of each key (of the methods scored lazily): by their quick
    // score (the key's correlations over a few public patterns'), scored at the end if
    // nothing is found.
    let mut unscored: Vec<Option<(usize, KeyOnly)>> = vec![None; keys.len()];
    let mut shared = Shared::default();
    for (index, params) in plan.iter().enumerate() {
        let open: Vec<usize> = (0..keys.len()).filter(|&i| out[i].is_none()).collect();
        if open.is_empty() {
            break;
        }
        let these: Vec<&[u8]> = open.iter().map(|&i| keys[i]).collect();
        let lazy = scored_lazily(params);
        let read = if these.len() == 1 {
            detect_shared(mesh, these[0], params, ctl, &mut shared, !lazy).map(|d| vec![d])
        } else {
            detect_many_scoring(mesh, &these, params, !lazy)
        };
        let read = match read {
            Ok(r) => r,
            Err(e) if cannot_carry(&e) => continue,
            Err(e) => return Err(e),
        };
        for (&i, mut d) in open.iter().zip(read) {
            let found = d.verdict == verdict::Verdict::Found;
            if found {
                d.p_false = p_false;
            }
            let k = KeyOnly {
                params: if found {
                    read_as(params, d.bits.len())
                } else {
                    *params
                },
                detection: d,
                readings: plan.len(),
            };
            if found {
                out[i] = Some(k);
            } else if lazy {
                if unscored[i]
                    .as_ref()
                    .is_none_or(|(_, g)| k.detection.score > g.detection.score)
                {
                    unscored[i] = Some((index, k));
                }
            } else if guess[i]
                .as_ref()
                .is_none_or(|(_, g)| k.detection.p_score < g.detection.p_score)
            {
                // The best guess: the reading that looks most like a mark by its method's
                // calibrated score (the surface method's decoy score tells its own layout
                // from the others: bench/calibration/surface), the first one on a tie.
                guess[i] = Some((index, k));
            }
        }
    }
    // Nothing found: the best unscored reading is read again with its score, and competes
    // with the scored ones by it (the earlier in the plan on a tie).
    for i in 0..keys.len() {
        if out[i].is_some() {
            continue;
        }
        let Some((index, k)) = unscored[i].take() else {
            continue;
        };
        let d = detect_shared(mesh, keys[i], &k.params, ctl, &mut shared, true)?;
        let k = KeyOnly { detection: d, ..k };
        let better = guess[i].as_ref().is_none_or(|(gi, g)| {
            k.detection.p_score < g.detection.p_score
                || (k.detection.p_score == g.detection.p_score && index < *gi)
        });
        if better {
            guess[i] = Some((index, k));
        }
    }
    let guess: Vec<Option<KeyOnly>> = guess.into_iter().map(|g| g.map(|(_, k)| k)).collect();
    out.into_iter()
        .zip(guess)
        .map(|(o, g)| {
            o.or(g).ok_or(Error::TooFewVertices {
                vertices: mesh.vertex_count(),
                required: plan.iter().map(|p| p.bits).min().unwrap_or(0),
            })
        })
        .collect()
}

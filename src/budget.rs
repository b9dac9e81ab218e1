//! A perceptual budget (issue 22): embedding whose strength is chosen so that the marked mesh
//! stays within a given MSDM2 of the original ([`crate::eval::msdm2`], Lavoué 2011), and
//! still reads back.
//!
//! The method and its parameters are those of [`crate::embed_recommended`] (the first method of
//! `PREFERENCE` that carries the payload on this mesh, at its level), with the surface
//! method's moves masked by the surface's roughness (`SurfaceParams::masking` at
//! `MASKING_EXPONENT`: at the same MSDM2 the masked mark is 1.25-2.6 times as strong on
//! bunny, horse and rocker-arm, and reads better after the bench's mild attacks,
//! docs/methods.md "Perceptual masking and the budget"); only its strength is
//! turned down, by a factor s in [`MIN_STRENGTH`, 1] of the default (`with_strength`): the
//! surface method's margin, Cho's α, or the part of the paper method's K above its threshold
//! T. Every candidate is embedded in full and kept only if both hold: its MSDM2 against the
//! original is within the budget, and blind detection of it with the same parameters finds
//! this key's mark with exactly the payload. Among those, the strongest is returned.
//! MSDM2 is about affine in s, so the next candidate is where the secant through the measured
//! candidates nearest the bracket's top reaches a little below the budget (`predict`), kept
//! inside the bracket the candidates so far leave open; at most `MAX_CANDIDATES` embeddings.

use crate::error::{Error, Result};
use crate::eval::msdm2::msdm2;
use crate::mesh::Mesh;
use crate::methods::PREFERENCE;
use crate::methods::surface::MASKING_EXPONENT;
use crate::params::Params;
use crate::progress::Control;
use crate::report::Embedding;
use crate::verdict::Verdict;
use crate::watermark::{
    detect_with, embed_recommended_default_strength, embed_verified, embed_with,
};

/// The weakest strength tried, as a fraction of the default.
pub const MIN_STRENGTH: f64 = 1.0 / 64.0;
/// Most embeddings one call makes (the default's included).
pub const MAX_CANDIDATES: usize = 8;
/// The search stops once the strongest candidate within the budget is within this ratio of
/// the weakest one beyond it.
const RESOLUTION: f64 = 1.1;
/// The predicted strength is aimed this far below the budget, so that the first prediction
/// usually lands inside it.
const AIM: f64 = 0.95;

/// One candidate of the search: its strength, and its MSDM2 when it carried the payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Fraction of the default strength.
    pub strength: f64,
    /// MSDM2 of the marked mesh against the original (measured whether or not it carried).
    pub msdm2: f64,
    /// Whether blind detection read this key's mark with exactly the payload.
    pub carried: bool,
}

/// What [`embed_within_msdm2`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct WithinBudget {
    pub embedding: Embedding,
    /// The parameters used, strength included (detection needs the method and carriers; the
    /// key-only `detect_any` reads the mark without them).
    pub params: Params,
    /// MSDM2 of `embedding` against the original: at most the budget.
    pub msdm2: f64,
    /// Fraction of the default strength used, in [`MIN_STRENGTH`, 1].
    pub strength: f64,
    /// Every candidate tried, in order (the MSDM2 against strength curve the search saw).
    pub candidates: Vec<Candidate>,
}

/// The strength at which MSDM2 is predicted to reach `target`: the secant through the
/// weakest over-budget candidate `over` and the measured candidate nearest to it in strength
/// (MSDM2 is about affine in the strength: a mark's floor, the move from the mesh's own
/// correlations to the margin's sign, plus a part proportional to the margin); with one
/// point, proportionality. `None` when the points do not rise with the strength.
fn predict(measured: &[(f64, f64)], over: f64, target: f64) -> Option<f64> {
    let &(so, mo) = measured.iter().find(|p| p.0 == over)?;
    let other = measured
        .iter()
        .filter(|p| p.0 != over)
        .min_by(|a, b| (a.0 - over).abs().total_cmp(&(b.0 - over).abs()));
    match other {
        None => Some(so * target / mo),
        Some(&(s2, m2)) => {
            let k = (mo - m2) / (so - s2);
            (k > 0.0).then(|| so + (target - mo) / k)
        }
    }
}

/// These parameters with the method's strength at `factor` times its value
/// ([`Params::with_strength`]: the surface method's margin, Cho's α, or the part of the paper
/// method's K above its threshold T); `factor` = 1 gives them back unchanged.
pub fn with_strength(params: &Params, factor: f64) -> Params {
    params.with_strength(factor)
}

/// Embeds `payload` with the library's choice of method (as [`crate::embed_recommended`]) at the
/// strongest strength found whose output is within `max_msdm2` of the original (symmetric
/// MSDM2) and reads back blindly with exactly the payload. `Error::PerceptualBudget` when no
/// candidate does (with the smallest MSDM2 of a candidate that carried it, if any did); the
/// errors of [`crate::embed_recommended`] otherwise. Deterministic: the same mesh, key, payload and
/// budget give the same output for any thread count.
pub fn embed_within_msdm2(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    max_msdm2: f64,
    ctl: &Control,
) -> Result<WithinBudget> {
    if !(max_msdm2.is_finite() && max_msdm2 > 0.0) {
        return Err(Error::InvalidParameter(
            "the MSDM2 budget must be a finite number > 0",
        ));
    }
    let first = within(mesh, key, payload, max_msdm2, &PREFERENCE, ctl);
    // The default method's spread waves move every part of the surface: where they cannot
    // come within the budget (fandisk, a CAD part of large flat faces, at 0.3), the methods
    // after it, the surface method's regions first, are tried the same way.
    match first {
        Err(Error::PerceptualBudget { smallest, .. })
            if PREFERENCE[0] == crate::Method::SurfaceSync =>
        {
            within(mesh, key, payload, max_msdm2, &PREFERENCE[1..], ctl).map_err(|e| match e {
                Error::PerceptualBudget {
                    budget,
                    smallest: other,
                } => Error::PerceptualBudget {
                    budget,
                    smallest: match (smallest, other) {
                        (Some(a), Some(b)) => Some(a.min(b)),
                        (a, b) => a.or(b),
                    },
                },
                e => e,
            })
        }
        r => r,
    }
}

/// [`embed_within_msdm2`] with the choice among `methods` only.
fn within(
    mesh: &Mesh,
    key: &[u8],
    payload: &[bool],
    max_msdm2: f64,
    methods: &[crate::Method],
    ctl: &Control,
) -> Result<WithinBudget> {
    // From the default strength down (not the robustness check's stronger one).
    let mut rec = embed_recommended_default_strength(mesh, key, payload, methods, ctl)?;
    // The surface methods' moves masked by the roughness of the surface
    // (`SurfaceParams::masking`): at the same MSDM2 the masked mark is the stronger one, so
    // the budget keeps more of the strength (module comment). Detection does not depend on
    // it. Where the masked loop does not settle, the unmasked mark is searched.
    // The candidates are read back in the output's own frame only (a whole copy: no search
    // for a cropped copy's frame); the parameters reported keep the method's own search.
    if let crate::MethodParams::SurfaceSync(sp) = &mut rec.params.method {
        sp.search = crate::SyncSearch::Never;
    }
    let mut masked = rec.params;
    let masking = match &mut masked.method {
        crate::MethodParams::Surface(sp) => Some(&mut sp.masking),
        crate::MethodParams::SurfaceSync(sp) => Some(&mut sp.masking),
        _ => None,
    };
    if let Some(m) = masking {
        *m = MASKING_EXPONENT;
        match embed_verified(mesh, key, payload, &masked, ctl) {
            Ok(e) => {
                rec.embedding = e;
                rec.params = masked;
            }
            Err(Error::Unstable { .. } | Error::Capacity { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    let base = rec.params;
    let measure = |e: &Embedding| -> Result<f64> {
        let marked = mesh.moved(&e.positions)?;
        Ok(msdm2(mesh, &marked).value)
    };
    let m1 = measure(&rec.embedding)?;
    let mut candidates = vec![Candidate {
        strength: 1.0,
        msdm2: m1,
        carried: true,
    }];
    if m1 <= max_msdm2 {
        return Ok(WithinBudget {
            embedding: rec.embedding,
            params: base,
            msdm2: m1,
            strength: 1.0,
            candidates,
        });
    }
    // The bracket: `over` is the weakest strength known to exceed the budget; below, `best`
    // is the strongest candidate that works, and without one `under` the weakest strength
    // not yet ruled out (the floor, or just above a candidate too weak to carry the payload).
    // `measured` holds every (strength, MSDM2) embedded, for the prediction.
    let mut over = 1.0f64;
    let mut measured: Vec<(f64, f64)> = vec![(1.0, m1)];
    let mut under = MIN_STRENGTH;
    let mut best: Option<(f64, Embedding, f64)> = None;
    let half_step = RESOLUTION.sqrt();
    while candidates.len() < MAX_CANDIDATES {
        let lo = best.as_ref().map_or(under, |b| b.0);
        if over / lo < RESOLUTION {
            break;
        }
        let predicted = predict(&measured, over, AIM * max_msdm2);
        // The prediction when it falls well inside (lo, over); else the bracket's lower end
        // while nothing works yet (the prediction says only a weaker mark fits), else the
        // geometric midpoint.
        let s = match predicted {
            Some(p) if p > lo * half_step && p < over / half_step => p,
            Some(p) if best.is_none() && p <= lo * half_step => lo,
            _ => (lo * over).sqrt(),
        };
        let params = with_strength(&base, s);
        let (m, carried, embedding) = match embed_with(mesh, key, payload, &params, ctl) {
            Ok(embedding) => {
                let m = measure(&embedding)?;
                let marked = mesh.moved(&embedding.positions)?;
                let d = detect_with(&marked, key, &params, ctl)?;
                let carried = d.verdict == Verdict::Found && d.payload() == payload;
                measured.push((s, m));
                (m, carried, Some(embedding))
            }
            // The closed loop did not settle at this strength: too weak to carry.
            Err(Error::Unstable { .. } | Error::Capacity { .. }) => (f64::NAN, false, None),
            Err(e) => return Err(e),
        };
        candidates.push(Candidate {
            strength: s,
            msdm2: m,
            carried,
        });
        match embedding {
            Some(_) if m > max_msdm2 => over = s,
            Some(e) if carried => best = Some((s, e, m)),
            // Within the budget (or unmeasured) but not read back: more strength is needed,
            // or, above a strength that works, this one is of no use either.
            _ if best.is_none() => under = s * half_step,
            _ => over = s,
        }
    }
    match best {
        Some((strength, embedding, m)) => Ok(WithinBudget {
            embedding,
            params: crate::watermark::reported(&with_strength(&base, strength)),
            msdm2: m,
            strength,
            candidates,
        }),
        None => {
            let smallest = candidates
                .iter()
                .filter(|c| c.carried)
                .map(|c| c.msdm2)
                .fold(None, |a: Option<f64>, m| Some(a.map_or(m, |a| a.min(m))));
            Err(Error::PerceptualBudget {
                budget: max_msdm2,
                smallest,
            })
        }
    }
}

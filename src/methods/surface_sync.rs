//! Beyond the paper (issue 23): the surface mark that survives cropping. Every method before
//! it synchronises the whole mark by one global frame, the volume moments' centre and axes,
//! which move with what a cut removes: after cropping 10, 30 or 50 % of the area they read
//! at chance (bench/results.md). This method carries every bit over the whole surface and
//! finds the original's frame again from the mark itself.
//!
//! - **Embedding** is the `surface` method's loop (`surface::embed`) in its spread flavour
//!   (`Flavor::SPREAD`): bit j is the sign of the correlation C_j of the heights with one
//!   key-chosen plane wave cos(ω d_j · u + φ_j) over the whole surface, so that any large
//!   enough part of the surface carries every bit; the heights are of the second order
//!   (the shape's own curvature, which a crop's changed filter no longer cancels, falls off
//!   faster); the margin is the correlation of one wave over the whole surface.
//! - **Detection** first reads the suspect in its own frame, as `surface` does (a whole copy,
//!   rotated, re-ordered, noised, smoothed, simplified). If the check value fails there, the
//!   synchronisation (`search`) finds the key's wavevectors in the heights' power spectrum
//!   (which a translation does not change) over every rotation and size, then the
//!   translation from their phases, and gives up to four hypotheses of the original's frame
//!   and size. Each is read by the synchronisation's own check, by a cloud of nearby
//!   rotations where the spectrum's contrast allows, and by the `surface` reading in the frame
//!   found (the last finds copies the first two miss: research/README.md, session 19). The
//!   first reading whose check passes decides.
//! - **p_false** counts every reading a wrong key's detection makes (`p_false_of`).
//!
//! Measured on the research probe with these constants (research/README.md, sessions 15-19):
//! bunny, horse, rocker-arm and bunny-open, 3 keys, 64 payload and 32 check bits: whole and
//! cropped by 10, 30 and 50 %, 48 of 48 found with 0 payload errors; keep one part and crop
//! then simplify 50 %, 36 of 36; 1,000 wrong keys on the whole bunny and 1,000 on its 30 %
//! crop, none found.

mod search;

use super::interface::{Common, Shared, WatermarkMethod, first_found};
use super::surface::{self, Analysis, Flavor, SurfaceParams};
use crate::error::{Error, Result};
use crate::key::KeySchedule;
use crate::mesh::Mesh;
use crate::progress::{Control, Stage};
use crate::report::{Detection, Embedding};
use crate::verdict::Verdict;
use search::{CLOUD_READINGS, HYPOTHESES, MAX_BITS, Search, Spectrum};

/// The `surface-sync` method's own parameters; it reads `Params::bits` (at most 256),
/// `check_bits` (the synchronisation needs them: raw mode reads the suspect's own frame
/// only) and `memory_budget`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSyncParams {
    /// Wavelength of the waves over the object's size S, as `SurfaceParams::wavelength`.
    pub wavelength: f64,
    /// t ω² of the heat filter, as `SurfaceParams::filter` (applied twice: second-order
    /// heights keep (t ω² / (1 + t ω²))² of the mark).
    pub filter: f64,
    /// How far beyond 0 embedding puts each bit's correlation over the whole surface, over
    /// the size S.
    pub margin: f64,
    /// Most measure-and-move rounds of the embedding loop.
    pub max_iterations: usize,
    /// When detection searches for the original's frame after the suspect's own frame does
    /// not read (a cropped copy, a part kept): a few seconds on a 35k-vertex mesh, the whole
    /// search whenever the answer is "not found". Naming the method searches always (the
    /// default); key-only detection (`crate::detect_any`) reads the own frame at every
    /// carrier count, then searches open meshes at the default payload's count.
    pub search: SyncSearch,
    /// The smallest carrier count the search reads: it reads the key's mark at every count
    /// of `verdict::CARRIER_COUNTS` from this one up to `Params::bits`, and at `bits`, in one
    /// search (every layout begins with the shorter ones' waves). Key-only detection's
    /// search takes the smallest count, so that one search covers every payload length the
    /// defaults write; 0 (the default) reads `bits` only.
    pub search_from: usize,
    /// Perceptual masking of the embedding's moves, as `SurfaceParams::masking` (the same
    /// loop, every bit's moves by the same gain): 0, the default, turns it off; the
    /// perceptual budget turns it on.
    pub masking: f64,
}

/// When surface-sync's detection searches for the original's frame (`SurfaceSyncParams::search`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncSearch {
    /// The suspect's own frame only.
    Never,
    /// Only on a suspect with boundary edges (edges of one face): a cut leaves them, and a
    /// closed mesh without the mark is not searched. Key-only detection's choice.
    WhenOpen,
    /// On every suspect whose own frame does not read.
    Always,
}

impl SyncSearch {
    /// Whether detection on `mesh` searches (when its own frame does not read).
    pub fn runs_on(self, mesh: &Mesh) -> bool {
        match self {
            SyncSearch::Never => false,
            SyncSearch::WhenOpen => search::has_boundary(mesh),
            SyncSearch::Always => true,
        }
    }
}

/// The defaults of the research probe (research/README.md, sessions 15-18): filter 3 (the
/// second order keeps 56 % of the mark), the `surface` method's wavelength and rounds, and
/// margin 3.3e-6: the default method's distortion no higher than the `surface` method's was
/// (64 bits, 3 keys: MRMS 0.81 / 0.81 / 1.71e-4 on bunny, horse and rocker-arm against
/// `surface`'s 0.85 / 0.86 / 1.76e-4; MSDM2 at 3.4e-6 0.120 / 0.157 / 0.191 against 0.128 /
/// 0.167 / 0.197). The research probe's 3.85e-6 gave 0.94 / 0.93 / 1.98e-4.
impl Default for SurfaceSyncParams {
    fn default() -> Self {
        SurfaceSyncParams {
            wavelength: 0.015,
            filter: 3.0,
            margin: 3.3e-6,
            max_iterations: 8,
            search: SyncSearch::Always,
            search_from: 0,
            masking: 0.0,
        }
    }
}

impl SurfaceSyncParams {
    /// The carrier counts the search reads for marks of `bits` carriers at most
    /// (`search_from`), ascending, `bits` last.
    pub fn search_counts(&self, bits: usize) -> Vec<usize> {
        let mut counts: Vec<usize> = crate::verdict::CARRIER_COUNTS
            .iter()
            .copied()
            .filter(|&m| self.search_from > 0 && m >= self.search_from && m < bits)
            .collect();
        counts.push(bits);
        counts
    }

    /// The `surface` method's parameters these read the surface with.
    fn surface(&self) -> SurfaceParams {
        SurfaceParams {
            wavelength: self.wavelength,
            filter: self.filter,
            margin: self.margin,
            max_iterations: self.max_iterations,
            masking: self.masking,
        }
    }

    /// The reading of `ks` on the analysis `a` in `frame` (its own, or an orientation of it),
    /// judged.
    fn read_in(
        &self,
        common: &Common,
        ks: &KeySchedule,
        a: &Analysis,
        mesh: &Mesh,
        frame: &crate::align::Frame,
    ) -> Result<Detection> {
        let f = &a.filtered;
        let r = surface::reading(a.surface(mesh), f, frame, common.bits);
        surface::judged(&self.surface(), common, ks, f, &r)
    }

    /// One key's detection on the mesh's own analysis `own` (its frame's orientations, then
    /// the synchronisation on `spectrum`, made once for all keys on first need).
    fn detect_key(
        &self,
        common: &Common,
        mesh: &Mesh,
        ks: &KeySchedule,
        own: &Analysis,
        spectrum: &mut Option<Spectrum>,
        ctl: &Control,
    ) -> Result<Detection> {
        let sp = self.surface();
        let f = &own.filtered;
        let first = first_found(&f.frame, common, |frame| {
            self.read_in(common, ks, own, mesh, frame)
        })?;
        let own_frames = first.orientations;
        let searches = self.search.runs_on(mesh);
        if first.verdict == Verdict::Found || common.check_bits == 0 || !searches {
            return Ok(self.finish(first, own_frames, common, searches));
        }
        ctl.begin(
            Stage::Patches,
            0,
            Spectrum::STEPS + Search::STEPS + HYPOTHESES,
        )?;
        if spectrum.is_none() {
            *spectrum = Some(Spectrum::new(
                mesh,
                own.surface(mesh),
                f,
                self.wavelength,
                common,
                ctl,
            )?);
        }
        let spec = spectrum.as_ref().expect("just made");
        let counts = self.search_counts(common.bits);
        let search = Search::new(spec, ks, &counts, common.check_bits, ctl)?;
        for i in 0..search.len() {
            let h = search.refine(i);
            let a = Analysis::in_frame(mesh, &sp, &Flavor::SPREAD, h.frame, h.size)?;
            // The longest layout first: a shorter one's check bits are payload bits of the
            // longer, so each count reads only its own mark.
            for &m in counts.iter().rev() {
                let at = Common { bits: m, ..*common };
                let d = self.read_in(&at, ks, &a, mesh, &a.filtered.frame)?;
                if d.verdict == Verdict::Found {
                    return Ok(self.finish(d, own_frames, common, searches));
                }
            }
            ctl.step()?;
        }
        // Nothing found: the best guess is the own frame's reading. The hypotheses were
        // chosen for the statistic the score measures, so theirs is no guide: after
        // quantisation to 7 bits (the bench's bunny, seeds 0 and 1) the best-scoring
        // hypothesis read 29 and 35 of the 64 payload bits wrong, the own frame 7 and 7.
        Ok(self.finish(first, own_frames, common, searches))
    }

    /// The detection as reported: p_false over every reading (`p_false_of`) when found, and
    /// the frames read.
    fn finish(
        &self,
        mut d: Detection,
        own_frames: usize,
        common: &Common,
        search: bool,
    ) -> Detection {
        if d.verdict == Verdict::Found {
            d.p_false = p_false_of(
                own_frames,
                &self.search_counts(common.bits),
                common.check_bits,
                search,
            );
        }
        d.orientations = own_frames;
        d
    }
}

/// The false-alarm probability of a found detection: every reading a wrong key's detection
/// makes is one more chance to pass, so it is the union over all of them, whichever reading
/// passed. The surface readings (the own frame's `own_frames` orientations and one per
/// hypothesis) each pass the check of some payload length after some error pattern with
/// `verdict::p_unseal` × `verdict::patterns_tried` (as `verdict::judge_soft` counts one);
/// every synchronisation reading of a cloud (one length, as read) with 2^-c. Calibration:
/// the check distances of 5,688 and 5,000 wrong-key readings on the bunny and its 30 % crop
/// are Binomial(32, 1/2) (research/README.md, session 19, item 6).
/// Without the search (`SyncSearch::runs_on` false) only the own frame's readings count.
/// `counts` (`SurfaceSyncParams::search_counts`, the detection's own count last): the
/// search reads each hypothesis, and each cloud reading, at every one of them.
pub fn p_false_of(own_frames: usize, counts: &[usize], check_bits: usize, search: bool) -> f64 {
    let p_read = |bits: usize| {
        crate::verdict::patterns_tried(bits, check_bits) as f64
            * crate::verdict::p_unseal(bits, check_bits)
    };
    let own = *counts.last().expect("at least one count");
    let mut p = own_frames as f64 * p_read(own);
    if search {
        for &m in counts {
            p += HYPOTHESES as f64 * p_read(m)
                + (search::CLOUD_HYPOTHESES * CLOUD_READINGS) as f64
                    * 0.5f64.powi(check_bits as i32);
        }
    }
    p.min(1.0)
}

/// What a plan's readings share: the mesh's own analysis at one (wavelength, filter), and
/// the synchronisation's spectrum once made.
struct SyncShared {
    wavelength: f64,
    filter: f64,
    analysis: Analysis,
    spectrum: Option<Spectrum>,
}

impl WatermarkMethod for SurfaceSyncParams {
    fn validate(&self, common: &Common) -> Result<()> {
        let bad = Error::InvalidParameter;
        if common.bits == 0 || common.bits > MAX_BITS {
            return Err(bad(
                "bits must be between 1 and 256 for the surface-sync method",
            ));
        }
        if !(self.max_iterations >= 1 && self.max_iterations <= 100) {
            return Err(bad("max_iterations must be between 1 and 100"));
        }
        // The search's grids grow as the wavelength's inverse cubed: the translations' at
        // half the default is 641³ cells (the prior's part of them listed, about 160 MB).
        if !(self.wavelength >= 0.0075 && self.wavelength <= 0.06) {
            return Err(bad("sync_wavelength must lie in [0.0075, 0.06]"));
        }
        if !(self.filter >= 0.01 && self.filter <= 100.0) {
            return Err(bad("sync_filter must lie in [0.01, 100]"));
        }
        if !(self.margin > 0.0 && self.margin <= 0.01) {
            return Err(bad("sync_margin must lie in (0, 0.01]"));
        }
        if !(self.masking >= 0.0 && self.masking <= 4.0) {
            return Err(bad("surface-sync masking must lie in [0, 4]"));
        }
        if self.search_from > common.bits {
            return Err(bad("search_from must be at most the carriers"));
        }
        Ok(())
    }

    /// The surface method's loop in the spread flavour. Nothing is left for the read-back
    /// check (`embed_shared`'s default): the surface method's slot holds its own flavour's
    /// analysis of a proxied output.
    fn embed(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        bits: &[bool],
        ctl: &Control,
    ) -> Result<Embedding> {
        surface::check_surface(mesh, key, common)?;
        let ks = KeySchedule::new(key);
        surface::embed(
            mesh,
            &ks,
            &ks.carried_bits(bits),
            (&self.surface(), &Flavor::SPREAD),
            ctl,
            &mut Shared::default(),
        )
    }

    fn detect(&self, common: &Common, mesh: &Mesh, key: &[u8], ctl: &Control) -> Result<Detection> {
        self.detect_shared(common, mesh, key, ctl, &mut Shared::default())
    }

    /// The own analysis and the spectrum depend on the wavelength and the filter only: kept
    /// for the plan's next reading at the same two (key-only detection reads each carrier
    /// count in turn).
    fn detect_shared(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        ctl: &Control,
        shared: &mut Shared,
    ) -> Result<Detection> {
        surface::check_surface(mesh, key, common)?;
        let ks = KeySchedule::new(key);
        ctl.begin(Stage::Patches, 0, 1)?;
        let same = |s: &SyncShared| s.wavelength == self.wavelength && s.filter == self.filter;
        if shared.get(same).is_none() {
            let analysis = Analysis::new(mesh, &self.surface(), &Flavor::SPREAD)?;
            shared.keep(SyncShared {
                wavelength: self.wavelength,
                filter: self.filter,
                analysis,
                spectrum: None,
            });
        }
        ctl.step()?;
        let s = shared.get_mut(same).expect("kept above");
        self.detect_key(common, mesh, &ks, &s.analysis, &mut s.spectrum, ctl)
    }

    /// The own analysis, its readings' key-independent part and the spectrum are shared by
    /// the keys: result i is `detect(mesh, keys[i])`.
    fn detect_many(
        &self,
        common: &Common,
        mesh: &Mesh,
        keys: &[&[u8]],
    ) -> Option<Result<Vec<Detection>>> {
        Some((|| {
            for key in keys {
                surface::check_surface(mesh, key, common)?;
            }
            if keys.is_empty() {
                return Ok(Vec::new());
            }
            let own = Analysis::new(mesh, &self.surface(), &Flavor::SPREAD)?;
            let mut spectrum = None;
            keys.iter()
                .map(|key| {
                    let ks = KeySchedule::new(key);
                    self.detect_key(common, mesh, &ks, &own, &mut spectrum, &Control::default())
                })
                .collect()
        })())
    }

    /// Half the margin, on either side, as `surface`.
    fn embedded_like(&self, ratio: f64) -> Option<bool> {
        (ratio.ln().abs() >= 0.5).then_some(ratio > 1.0)
    }
}

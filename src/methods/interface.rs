//! What a method is: the one interface every method's parameters implement, and the
//! parameters all methods share. Below the methods and the table (`methods`), so that a method
//! module imports this and nothing that imports it back.

use crate::align::Frame;
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::progress::Control;
use crate::report::{Detection, Embedding};

/// The default `Params::memory_budget`: 8 GiB (on 32-bit targets, the address space).
pub const DEFAULT_MEMORY_BUDGET: usize = if usize::BITS >= 64 {
    1 << 33
} else {
    usize::MAX
};

/// The parameters every method reads besides its own: `Params` without its `method`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Common {
    /// M, the carried bits: the payload, then `check_bits` check bits.
    pub bits: usize,
    /// c, the check bits among the M (`verdict::check_value`); 0 is raw mode.
    pub check_bits: usize,
    /// Most bytes of memory a call may need (`Params::memory_budget`).
    pub memory_budget: usize,
    /// Whether a reading whose check fails still gets its calibrated score (the surface
    /// methods' decoy score, 16 more pattern evaluations per region). Key-only detection turns
    /// it off while it goes through its plan (no verdict depends on it: only the check value
    /// decides) and scores its best guess alone at the end; a found reading is always scored.
    pub score_negatives: bool,
}

impl Common {
    /// Payload bits: M minus the check bits.
    pub fn payload_bits(&self) -> usize {
        self.bits.saturating_sub(self.check_bits)
    }

    /// The checks of the check bits, before any method's own.
    pub fn validate(&self) -> Result<()> {
        if self.check_bits > crate::verdict::MAX_CHECK_BITS {
            return Err(Error::InvalidParameter("check_bits must be at most 32"));
        }
        if self.check_bits > 0 && self.check_bits >= self.bits {
            return Err(Error::InvalidParameter(
                "check_bits must leave at least one payload bit (check_bits < bits)",
            ));
        }
        Ok(())
    }

    /// `Error::MemoryBudget` when the mesh alone (its `linear_memory`) exceeds the budget.
    pub fn check_mesh_budget(&self, vertices: usize, triangles: usize) -> Result<()> {
        crate::mesh::check_size(vertices, triangles)?;
        self.check_budget(crate::mesh::linear_memory(vertices, triangles))
    }

    /// `Error::MemoryBudget` when a call needs more than `memory_budget` bytes.
    pub fn check_budget(&self, needed: u64) -> Result<()> {
        let budget = self.memory_budget as u64;
        if needed > budget {
            return Err(Error::MemoryBudget { needed, budget });
        }
        Ok(())
    }
}

/// One watermarking method, implemented by its own parameters (`SpectralParams`,
/// `ChoParams`, `SurfaceParams`). `MethodParams::imp` is the one place that chooses among
/// them; the entry points (`crate::embed`, `crate::detect`, ...) validate the common
/// parameters and the mesh's size first and then call these.
pub(crate) trait WatermarkMethod {
    /// The method's checks of its own parameters and of the common ones it reads, in the
    /// order it reports them (after `Common::validate`).
    fn validate(&self, common: &Common) -> Result<()>;

    /// Embeds the M = `common.bits` carried bits `bits` (the payload, then its check value)
    /// with `key`.
    fn embed(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        bits: &[bool],
        ctl: &Control,
    ) -> Result<Embedding>;

    /// `embed`, leaving in `shared` what `detect_shared` would compute again from the output
    /// (the surface method's analysis of a proxied mesh: its last round analysed the output
    /// itself), for the read-back check that follows. The caller passes `shared` on only to
    /// a detection of the output on this mesh's adjacency (`Mesh::moved` sharing it). The
    /// same embedding as `embed`.
    fn embed_shared(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        bits: &[bool],
        ctl: &Control,
        _shared: &mut Shared,
    ) -> Result<Embedding> {
        self.embed(common, mesh, key, bits, ctl)
    }

    /// Blind detection of M bits with `key`, judged (`Detection::judged`) with the method's
    /// score.
    fn detect(&self, common: &Common, mesh: &Mesh, key: &[u8], ctl: &Control) -> Result<Detection>;

    /// The method's side of the verdict: where a soft value (`Detection::ratios`) sits,
    /// `Some(false)` where embedding puts a 0, `Some(true)` where it puts a 1, `None`
    /// elsewhere (`verdict::counts`).
    fn embedded_like(&self, ratio: f64) -> Option<bool>;

    /// `detect` for many keys sharing one analysis of the mesh, for the methods whose table
    /// row says `shared_detection`; `None` for the others, which `crate::detect_many` then
    /// reads key by key.
    fn detect_many(
        &self,
        _common: &Common,
        _mesh: &Mesh,
        _keys: &[&[u8]],
    ) -> Option<Result<Vec<Detection>>> {
        None
    }

    /// `detect` as one reading of a plan (`crate::detect_plan`): what the method's analysis
    /// of the mesh does not owe to the key or the carrier count may be kept in `shared` for
    /// the plan's next reading, and taken from it (the surface method's heat filter, the
    /// same for every carrier count at one wavelength). The same result as `detect`.
    fn detect_shared(
        &self,
        common: &Common,
        mesh: &Mesh,
        key: &[u8],
        ctl: &Control,
        _shared: &mut Shared,
    ) -> Result<Detection> {
        self.detect(common, mesh, key, ctl)
    }

    /// Detection at the automatic preset's ladder level that reads best, and that level,
    /// for the methods whose table row says `AutoPreset::Ladder`; `None` for the others.
    fn detect_ladder(
        &self,
        _common: &Common,
        _mesh: &Mesh,
        _key: &[u8],
        _ctl: &Control,
    ) -> Option<Result<(Detection, u32)>> {
        None
    }
}

/// What the readings of one plan on one mesh pass on to each other (`detect_shared`): one
/// slot, which a method fills with its own analysis and recognises by its type and its own
/// parameters, so that a plan whose readings of one analysis come one after another
/// (`crate::key_only_plan`: each level's carrier counts in turn) analyses once per level and
/// holds one analysis at a time.
#[derive(Default)]
pub struct Shared {
    slot: Option<Box<dyn std::any::Any>>,
}

impl Shared {
    /// The analysis kept, if it is a `T` for which `same` holds.
    pub(crate) fn get<T: 'static>(&self, same: impl Fn(&T) -> bool) -> Option<&T> {
        self.slot
            .as_ref()
            .and_then(|b| b.downcast_ref::<T>())
            .filter(|t| same(t))
    }

    /// `get`, to change the analysis kept.
    pub(crate) fn get_mut<T: 'static>(&mut self, same: impl Fn(&T) -> bool) -> Option<&mut T> {
        self.slot
            .as_mut()
            .and_then(|b| b.downcast_mut::<T>())
            .filter(|t| same(t))
    }

    /// Keeps `value` in place of what was kept (which is dropped first, so that two analyses
    /// are never held at once).
    pub(crate) fn keep<T: 'static>(&mut self, value: T) -> &T {
        self.slot = None;
        self.slot = Some(Box::new(value));
        self.slot
            .as_ref()
            .and_then(|b| b.downcast_ref::<T>())
            .expect("just kept")
    }
}

/// Issue 27: reads the suspect under each orientation its frame could have had at embedding
/// (`Frame::candidates`: the sign flips of the axes a nearly mirror-symmetric object does not
/// decide), first the one the sign rule gives, and keeps the first reading that is found.
/// Only a check value can tell the right orientation, so raw mode reads the rule's alone.
/// Each orientation tried is one more chance for a wrong key to pass the check, so a found
/// reading's false-alarm probability is multiplied by the number tried.
pub(crate) fn first_found(
    own: &Frame,
    common: &Common,
    mut read: impl FnMut(&Frame) -> Result<Detection>,
) -> Result<Detection> {
    let candidates = if common.check_bits > 0 {
        own.candidates()
    } else {
        vec![*own]
    };
    // Without a passing check, the best guess is the orientation where most carriers sit
    // where embedding puts them (the score): in the embedding's orientation a reading that
    // lost a bit or two to an attack still scores like a mark, in the others like noise.
    let mut best: Option<Detection> = None;
    for frame in &candidates {
        let d = read(frame)?;
        if d.verdict == crate::verdict::Verdict::Found {
            let mut d = d;
            d.p_false = (d.p_false * candidates.len() as f64).min(1.0);
            d.orientations = candidates.len();
            return Ok(d);
        }
        if best.as_ref().is_none_or(|b| d.score > b.score) {
            best = Some(d);
        }
    }
    let mut d = best.expect("at least the rule's own frame");
    d.orientations = candidates.len();
    Ok(d)
}

//! Progress reports and cancellation for long calls (issue 8: large meshes take seconds to
//! minutes, and a plugin host must be able to show progress and stop the work).
//!
//! The work itself never depends on whether anyone listens: the same input gives bit-identical
//! output with or without a callback, whatever the thread count.

use crate::error::{Error, Result};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// What a long call is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Sections 2-3: alignment and equal-area segmentation of the whole mesh.
    Segment,
    /// Section 4-5: the spectrum of each carrier patch and its high-band cloud.
    Patches,
}

/// One report: `done` of `total` units of `stage`, in embedding round `round` (0 for
/// detection), at ladder level `level` of the automatic preset's detection (0 otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub stage: Stage,
    pub round: usize,
    pub level: u32,
    pub done: usize,
    pub total: usize,
}

/// The callback's type: called with each report; return `false` to cancel the call, which
/// then returns `Error::Cancelled` without output. Calls are serialised (never two at once)
/// but may come from any of the library's worker threads.
pub type Callback<'a> = dyn Fn(&Progress) -> bool + Sync + 'a;

/// Progress reporting and cancellation for one call. `Control::default()` reports nothing.
#[derive(Default)]
pub struct Control<'a> {
    callback: Option<&'a Callback<'a>>,
    cancelled: AtomicBool,
    done: AtomicUsize,
    /// Serialises the callback; holds the (stage, round, level, total) of the current stage.
    state: Mutex<(Option<Stage>, usize, u32, usize)>,
}

impl<'a> Control<'a> {
    /// Reports to `callback`, which may cancel by returning `false`.
    pub fn new(callback: &'a Callback<'a>) -> Self {
        Control {
            callback: Some(callback),
            ..Default::default()
        }
    }

    /// Whether a report asked to stop.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once a report asked to stop.
    pub(crate) fn check(&self) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Cancelled)
        } else {
            Ok(())
        }
    }

    /// Sets the ladder level that the following reports name.
    pub(crate) fn set_level(&self, level: u32) {
        self.state.lock().unwrap_or_else(|e| e.into_inner()).2 = level;
    }

    /// Starts a stage of `total` units and reports 0 of them.
    pub(crate) fn begin(&self, stage: Stage, round: usize, total: usize) -> Result<()> {
        if self.callback.is_some() {
            let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
            self.done.store(0, Ordering::Relaxed);
            (s.0, s.1, s.3) = (Some(stage), round, total);
            self.report(&s, 0);
        }
        self.check()
    }

    /// One unit of the current stage is done (from any thread). Counted under the lock, so
    /// the reports of a stage are in increasing order.
    pub(crate) fn step(&self) -> Result<()> {
        if self.callback.is_some() {
            let s = self.state.lock().unwrap_or_else(|e| e.into_inner());
            let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
            self.report(&s, done.min(s.3));
        }
        self.check()
    }

    fn report(&self, s: &(Option<Stage>, usize, u32, usize), done: usize) {
        let (Some(cb), Some(stage)) = (self.callback, s.0) else {
            return;
        };
        if self.is_cancelled() {
            return;
        }
        let p = Progress {
            stage,
            round: s.1,
            level: s.2,
            done,
            total: s.3,
        };
        if !cb(&p) {
            self.cancelled.store(true, Ordering::Relaxed);
        }
    }
}

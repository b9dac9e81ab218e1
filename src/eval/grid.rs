//! Triangles bucketed into a uniform grid over a box, and the nearest-triangle search both
//! distance metrics use (`metrics`: Hausdorff and MRMS; `msdm2`: the correspondence between
//! the two surfaces). Always built: MSDM2 serves the library's perceptual budget.

/// Triangles bucketed into the cells of a uniform grid over [lo, hi].
pub(crate) struct TriangleGrid {
    lo: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    offsets: Vec<u32>,
    items: Vec<u32>,
}

/// Whether a search keeps looking at candidates exactly as far as the best so far (a caller
/// that breaks ties by triangle index must see them all) or stops at them.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ties {
    Skip,
    Visit,
}

impl TriangleGrid {
    /// The grid of `tris` over the box [lo, hi] (which holds their corners): cell edge about
    /// the mean edge length, grown until there are at most ~8 cells per triangle.
    pub fn new(pos: &[[f64; 3]], tris: &[[u32; 3]], lo: [f64; 3], hi: [f64; 3]) -> Self {
        let len = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let ext = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(0.0));
        let mean_edge = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| pos[i as usize]);
                len(a, b) + len(b, c) + len(c, a)
            })
            .sum::<f64>()
            / (3 * tris.len().max(1)) as f64;
        let longest = ext[0].max(ext[1]).max(ext[2]).max(f64::MIN_POSITIVE);
        let mut cell = mean_edge.max(longest * 1e-6);
        let budget = (8 * tris.len()).clamp(1, 1 << 24) as f64;
        while ext
            .iter()
            .map(|e| (e / cell).floor() + 1.0)
            .product::<f64>()
            > budget
        {
            cell *= 1.25;
        }
        let dims = ext.map(|e| ((e / cell).floor() as usize + 1).max(1));
        let cell_of = |x: f64, k: usize| -> usize {
            (((x - lo[k]) / cell).floor().max(0.0) as usize).min(dims[k] - 1)
        };
        let index = |i: usize, j: usize, k: usize| (i * dims[1] + j) * dims[2] + k;
        let ncells = dims[0] * dims[1] * dims[2];
        let range = |t: &[u32; 3]| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            let l = [0, 1, 2].map(|k| cell_of(a[k].min(b[k]).min(c[k]), k));
            let h = [0, 1, 2].map(|k| cell_of(a[k].max(b[k]).max(c[k]), k));
            (l, h)
        };
        let mut offsets = vec![0u32; ncells + 1];
        for t in tris {
            let (l, h) = range(t);
            for i in l[0]..=h[0] {
                for j in l[1]..=h[1] {
                    for k in l[2]..=h[2] {
                        offsets[index(i, j, k) + 1] += 1;
                    }
                }
            }
        }
        for c in 0..ncells {
            offsets[c + 1] += offsets[c];
        }
        let mut fill = offsets.clone();
        let mut items = vec![0u32; offsets[ncells] as usize];
        for (f, t) in tris.iter().enumerate() {
            let (l, h) = range(t);
            for i in l[0]..=h[0] {
                for j in l[1]..=h[1] {
                    for k in l[2]..=h[2] {
                        let c = index(i, j, k);
                        items[fill[c] as usize] = f as u32;
                        fill[c] += 1;
                    }
                }
            }
        }
        TriangleGrid {
            lo,
            cell,
            dims,
            offsets,
            items,
        }
    }

    /// Offers the triangles of cell c to `offer` unless the cell's box is already further
    /// from p than `best_sq` (with `Ties::Visit`, only when strictly further).
    fn visit_cell<B>(
        &self,
        c: [usize; 3],
        p: [f64; 3],
        ties: Ties,
        best: &mut B,
        best_sq: &impl Fn(&B) -> f64,
        offer: &mut impl FnMut(&mut B, u32),
    ) {
        let mut gap = 0.0;
        for k in 0..3 {
            let l = self.lo[k] + c[k] as f64 * self.cell;
            let g = (l - p[k]).max(p[k] - (l + self.cell)).max(0.0);
            gap += g * g;
        }
        let b = best_sq(best);
        if gap > b || (ties == Ties::Skip && gap == b) {
            return;
        }
        let idx = (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2];
        let (s, e) = (self.offsets[idx] as usize, self.offsets[idx + 1] as usize);
        for &f in &self.items[s..e] {
            offer(best, f);
        }
    }

    /// The nearest-triangle search around p: cells in growing Chebyshev shells around p's
    /// (clamped) cell, each triangle offered to `offer`, which keeps the best in `best`
    /// (squared distance `best_sq`), until no unvisited cell can hold anything nearer (with
    /// `Ties::Visit`, anything as near: a tie at exactly the bound could sit in the next shell).
    pub fn search<B>(
        &self,
        p: [f64; 3],
        ties: Ties,
        best: &mut B,
        best_sq: impl Fn(&B) -> f64,
        mut offer: impl FnMut(&mut B, u32),
    ) {
        let cell_of = |k: usize| -> usize {
            (((p[k] - self.lo[k]) / self.cell).floor().max(0.0) as usize).min(self.dims[k] - 1)
        };
        let c = [cell_of(0), cell_of(1), cell_of(2)];
        for r in 0isize.. {
            let lo = c.map(|x| x as isize - r);
            let hi = c.map(|x| x as isize + r);
            let clamp_lo = [0, 1, 2].map(|k| lo[k].max(0) as usize);
            let clamp_hi = [0, 1, 2].map(|k| (hi[k].min(self.dims[k] as isize - 1)) as usize);
            for i in clamp_lo[0]..=clamp_hi[0] {
                let on_i = i as isize == lo[0] || i as isize == hi[0];
                for j in clamp_lo[1]..=clamp_hi[1] {
                    if on_i || j as isize == lo[1] || j as isize == hi[1] {
                        for k in clamp_lo[2]..=clamp_hi[2] {
                            self.visit_cell([i, j, k], p, ties, best, &best_sq, &mut offer);
                        }
                    } else {
                        // Inside the shell's extent in i and j: only its two caps along k.
                        for k in [lo[2], hi[2]] {
                            if k >= 0 && (k as usize) < self.dims[2] {
                                let c = [i, j, k as usize];
                                self.visit_cell(c, p, ties, best, &best_sq, &mut offer);
                            }
                        }
                    }
                }
            }
            // An unvisited cell differs from c by more than r along some axis k, on a side
            // where cells still exist; its distance from p is at least the gap to that slab.
            let mut bound = f64::INFINITY;
            for k in 0..3 {
                if lo[k] > 0 {
                    let face = self.lo[k] + lo[k] as f64 * self.cell;
                    bound = bound.min((p[k] - face).max(0.0));
                }
                if hi[k] < self.dims[k] as isize - 1 {
                    let face = self.lo[k] + (hi[k] + 1) as f64 * self.cell;
                    bound = bound.min((face - p[k]).max(0.0));
                }
            }
            let b = best_sq(best);
            let done = match ties {
                Ties::Skip => b <= bound * bound,
                Ties::Visit => b < bound * bound,
            };
            if bound == f64::INFINITY || done {
                break;
            }
        }
    }
}

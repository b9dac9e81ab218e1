//! Section 2: robust object alignment by volume moments (eqs. 1-4).
//!
//! Each triangle and a reference point span a tetrahedron whose signed moments are summed
//! (eq. 2 and its higher-order siblings). Beyond the paper, so that any mesh gets a frame that
//! does not depend on where its origin is:
//! - each boundary loop is closed virtually by a fan to the loop's centroid (for the moments
//!   only, never written out), which makes the sums translation invariant for open meshes;
//! - moments are summed over connected parts, each with its own orientation: a part whose
//!   signed volume is negative counts as inside out and is flipped;
//! - a mesh that encloses (almost) no volume, such as a flat sheet, falls back to area-weighted
//!   surface moments, and says so in `basis`.
//!
//! The sums are taken about the vertex mean, not the file's origin, so that a mesh far from the
//! origin loses no precision.

use crate::error::{Error, Result};
use crate::mesh::{Mesh, cross, dot, norm, sub};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rayon::prelude::*;

/// Which moments define the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MomentBasis {
    /// Volume moments of the (virtually closed) solid, as in the paper.
    Volume,
    /// Area-weighted surface moments: the mesh encloses almost no volume.
    Surface,
}

/// Moments of a triangle mesh, orientation-corrected per part: an inside-out part (negative
/// signed volume) gives the same numbers as the same part wound outwards. With
/// `basis == Surface`, `volume` is the surface area and the moments are area integrals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeMoments {
    /// Enclosed volume M000 (>= 0), boundary loops closed by fans; the area for `Surface`.
    pub volume: f64,
    /// Signed volume as wound in the input (negative: faces wind inwards).
    pub signed_volume: f64,
    /// Centre μ = (M100, M010, M001) / M000.
    pub centre: [f64; 3],
    /// Second-order central moments ∫ (x - μ)(x - μ)^T dV (eq. 3 taken about μ).
    pub second: [[f64; 3]; 3],
    pub basis: MomentBasis,
}

/// The unique aligned frame of section 2: centre, principal axes by decreasing eigenvalue,
/// right-handed, with M300 > 0 and M030 > 0 measured in the rotated frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub centre: [f64; 3],
    /// Rows are the axes w1, w2, w3 (unit vectors, w3 = w1 × w2).
    pub axes: [[f64; 3]; 3],
    /// Eigenvalues δ1 >= δ2 >= δ3 of the central second-moment matrix (eq. 4).
    pub eigenvalues: [f64; 3],
    /// Third-order moments M300 and M030 in the aligned frame (both >= 0 by construction).
    pub m300: f64,
    pub m030: f64,
    pub basis: MomentBasis,
    /// Standardised third moments along w1 and w2, M300 √V / δ1^1.5 and M030 √V / δ2^1.5 (the
    /// skewness of the solid along each axis, >= 0): how decisively the sign rule fixes each
    /// axis. Near 0 (a mirror-symmetric object) a mild edit can flip it (`candidates`).
    pub skew: [f64; 2],
}

/// Skewness (`Frame::skew`) below which the sign rule of section 2 is not decisive for an
/// axis, and detection tries both orientations (issue 27). Measured on the shared meshes
/// marked by the surface method, then noised 0.5 %, quantised to 8 bits, smoothed 30
/// iterations or simplified to 10 %: the largest change of an axis' skewness was 0.0084
/// wherever it was below 0.4 (0.0036 on the bunny's w2 at 0.011, 0.0034 on homer's w2 at
/// 0.015); a mirror-symmetric object has 0 (1e-15). 0.02 keeps about twice the largest change
/// between the rule and a flip, so only objects within a few hundredths of symmetric pay for
/// a second reading.
pub const DECISIVE_SKEW: f64 = 0.02;

/// Ratio of two successive eigenvalues (δ2/δ1 or δ3/δ2) above which `inspect` warns that the
/// two axes are ill-defined: a surface of revolution has 1, and then no finite set of
/// candidate frames fixes the axes within their plane; the shared meshes have at most 0.64.
pub const NEAR_EQUAL_MOMENTS: f64 = 0.95;

impl Frame {
    /// This frame turned a half-turn about w2 (`flip_w1`: w1 and w3 negated) and/or about w1
    /// (`flip_w2`: w2 and w3 negated): the right-handed frames the sign rule chooses between.
    pub fn flipped(&self, flip_w1: bool, flip_w2: bool) -> Frame {
        let mut f = *self;
        if flip_w1 {
            f.axes[0] = f.axes[0].map(|x| -x);
            f.axes[2] = f.axes[2].map(|x| -x);
            f.m300 = -f.m300;
        }
        if flip_w2 {
            f.axes[1] = f.axes[1].map(|x| -x);
            f.axes[2] = f.axes[2].map(|x| -x);
            f.m030 = -f.m030;
        }
        f
    }

    /// The pairs of successive axes (i, i + 1, counted from 0) whose second moments are
    /// nearly equal (δ_{i+1}/δ_i above `NEAR_EQUAL_MOMENTS`), with that ratio: the plane of
    /// such a pair has ill-defined axes, which no candidate set fixes.
    pub fn nearly_equal_axes(&self) -> Vec<(usize, usize, f64)> {
        [(0usize, 1usize), (1, 2)]
            .into_iter()
            .map(|(i, j)| (i, j, self.eigenvalues[j] / self.eigenvalues[i]))
            .filter(|&(_, _, r)| r > NEAR_EQUAL_MOMENTS)
            .collect()
    }

    /// The frames detection must try: this one first, then the sign flips of the axes whose
    /// skewness is below `DECISIVE_SKEW` (up to 4 in all). Right-handedness fixes w3.
    pub fn candidates(&self) -> Vec<Frame> {
        let t = DECISIVE_SKEW;
        let (a, b) = (self.skew[0] < t, self.skew[1] < t);
        let mut out = vec![*self];
        if a {
            out.push(self.flipped(true, false));
        }
        if b {
            out.push(self.flipped(false, true));
        }
        if a && b {
            out.push(self.flipped(true, true));
        }
        out
    }

    /// This frame with each of w1 and w2 turned to agree with `reference`'s (a half-turn where
    /// they point apart): detection reads a suspect in each candidate orientation of its own
    /// frame (issue 27).
    pub fn oriented_like(&self, reference: &Frame) -> Frame {
        self.flipped(
            dot(self.axes[0], reference.axes[0]) < 0.0,
            dot(self.axes[1], reference.axes[1]) < 0.0,
        )
    }

    /// Coordinates of `p` in the aligned frame.
    #[inline]
    pub fn to_local(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.centre);
        [
            dot(self.axes[0], d),
            dot(self.axes[1], d),
            dot(self.axes[2], d),
        ]
    }
}

/// Complete homogeneous symmetric polynomial of degree 3 in (a, b, c). Over a d-simplex,
/// ∫ x^n = Vol·n!·d!/(n+d)!·h_n of the corner values: V/20·h_3 for the origin tetrahedron
/// (eq. 2 gives V/10·h_2), A/10·h_3 for a triangle.
#[inline]
fn h3(a: f64, b: f64, c: f64) -> f64 {
    a * a * a
        + b * b * b
        + c * c * c
        + a * a * (b + c)
        + b * b * (a + c)
        + c * c * (a + b)
        + a * b * c
}

/// Weights of one simplex for moments of order 0..3: (weight, 1/denominators) such that
/// M_1 = w Σp / d1, M_2 = w (Σ p p^T + Σp Σp^T) / d2, M_3 = w h_3 / d3.
#[derive(Clone, Copy)]
struct Rule {
    d1: f64,
    d2: f64,
    d3: f64,
}

const TETRA: Rule = Rule {
    d1: 4.0,
    d2: 20.0,
    d3: 20.0,
};
const TRIANGLE: Rule = Rule {
    d1: 3.0,
    d2: 12.0,
    d3: 10.0,
};

/// Folds `f(acc, part, weight, a, b, c)` over every simplex of the chosen basis, with corner
/// positions given by `at` (already relative to a reference point). For volumes the weight is
/// the signed tetrahedron volume times the part's orientation, and boundary loops are closed by
/// fans. The faces are folded in parallel in fixed chunks merged in order, then the fans, so
/// the result does not depend on the thread count.
fn fold_simplices<A: Send>(
    mesh: &Mesh,
    p: &[[f64; 3]],
    at: &(impl Fn([f64; 3]) -> [f64; 3] + Sync),
    basis: MomentBasis,
    part_sign: &[f64],
    zero: impl Fn() -> A + Sync,
    f: impl Fn(&mut A, usize, f64, [f64; 3], [f64; 3], [f64; 3]) + Sync,
    merge: impl Fn(&mut A, A),
) -> A {
    const CHUNK: usize = 1 << 14;
    let tris = &mesh.welded;
    let face = |acc: &mut A, t: usize| {
        let part = mesh.face_part[t] as usize;
        let [a, b, c] = tris[t].map(|i| at(p[i as usize]));
        let w = match basis {
            MomentBasis::Surface => 0.5 * norm(cross(sub(b, a), sub(c, a))),
            MomentBasis::Volume => part_sign[part] * dot(a, cross(b, c)) / 6.0,
        };
        f(acc, part, w, a, b, c);
    };
    let parts: Vec<A> = (0..tris.len().div_ceil(CHUNK))
        .into_par_iter()
        .map(|k| {
            let mut acc = zero();
            for t in k * CHUNK..((k + 1) * CHUNK).min(tris.len()) {
                face(&mut acc, t);
            }
            acc
        })
        .collect();
    let mut total = zero();
    for a in parts {
        merge(&mut total, a);
    }
    if basis == MomentBasis::Volume {
        let centroids = loop_centroids(mesh, p);
        for e in mesh.boundary.iter() {
            // The face runs a→b, so the closing fan runs b→a.
            let (c, b, a) = (
                at(centroids[e.lp as usize]),
                at(p[e.b as usize]),
                at(p[e.a as usize]),
            );
            let part = e.part as usize;
            f(
                &mut total,
                part,
                part_sign[part] * dot(c, cross(b, a)) / 6.0,
                c,
                b,
                a,
            );
        }
    }
    total
}

/// Mean of the distinct vertices of each boundary loop.
fn loop_centroids(mesh: &Mesh, p: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let loops = mesh.topology().boundary_loops;
    let mut sum = vec![[0.0; 3]; loops];
    let mut count = vec![0usize; loops];
    // Every loop vertex starts exactly one boundary edge in a manifold loop; at pinched
    // vertices it starts several, which only reweights the (still interior) fan apex.
    for e in mesh.boundary.iter() {
        let v = p[e.a as usize];
        let s = &mut sum[e.lp as usize];
        for k in 0..3 {
            s[k] += v[k];
        }
        count[e.lp as usize] += 1;
    }
    sum.iter()
        .zip(&count)
        .map(|(s, &c)| s.map(|x| x / c as f64))
        .collect()
}

fn reference(mesh: &Mesh, p: &[[f64; 3]]) -> ([f64; 3], f64) {
    let (mut s, mut n) = ([0.0; 3], 0usize);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (_, q) in p.iter().enumerate().filter(|(v, _)| mesh.in_use[*v]) {
        n += 1;
        for k in 0..3 {
            s[k] += q[k];
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    let d = sub(hi, lo);
    (s.map(|x| x / n as f64), d[0].max(d[1]).max(d[2]))
}

/// Signed volume of each part (boundary loops closed), and the orientation sign of each.
fn part_signs(mesh: &Mesh, p: &[[f64; 3]], o: [f64; 3]) -> (Vec<f64>, f64) {
    let unit = vec![1.0; mesh.topology().parts];
    let rel = |q: [f64; 3]| sub(q, o);
    let vol = fold_simplices(
        mesh,
        p,
        &rel,
        MomentBasis::Volume,
        &unit,
        || vec![0.0; unit.len()],
        |vol, part, w, _, _, _| vol[part] += w,
        |vol, other| {
            for (v, o) in vol.iter_mut().zip(other) {
                *v += o;
            }
        },
    );
    let signed: f64 = vol.iter().sum();
    (
        vol.iter()
            .map(|&v| if v < 0.0 { -1.0 } else { 1.0 })
            .collect(),
        signed,
    )
}

/// Eqs. 1-3: volume, centre and second-order central moments.
pub fn volume_moments(mesh: &Mesh) -> Result<VolumeMoments> {
    moments_with_signs(mesh, mesh.positions()).map(|(m, _)| m)
}

/// The moments and the part orientation signs used for them.
fn moments_with_signs(mesh: &Mesh, p: &[[f64; 3]]) -> Result<(VolumeMoments, Vec<f64>)> {
    let (o, bbox) = reference(mesh, p);
    // A mesh of one part (most scans) skips the pass for its sign: its moments with the sign
    // +1 are its signed volume and the moments of that sign, negated when the volume is
    // negative. The same numbers bit for bit (negation is exact and rounding symmetric), one
    // pass over the faces fewer (0.13 s of 0.5 s at 2.2M vertices).
    let one_part = mesh.topology().parts == 1;
    let (signs, signed_volume) = match one_part {
        true => (vec![1.0], 0.0),
        false => part_signs(mesh, p, o),
    };
    let rel = |q: [f64; 3]| sub(q, o);
    let accumulate = |basis: MomentBasis, signs: &[f64]| {
        let rule = if basis == MomentBasis::Volume {
            TETRA
        } else {
            TRIANGLE
        };
        type Sums = (f64, [f64; 3], [[f64; 3]; 3]);
        fold_simplices(
            mesh,
            p,
            &rel,
            basis,
            signs,
            || (0.0, [0.0; 3], [[0.0; 3]; 3]),
            |acc: &mut Sums, _, w, a, b, c| {
                acc.0 += w;
                for i in 0..3 {
                    let si = a[i] + b[i] + c[i];
                    acc.1[i] += w * si / rule.d1;
                    for j in i..3 {
                        let s = a[i] * a[j] + b[i] * b[j] + c[i] * c[j] + si * (a[j] + b[j] + c[j]);
                        acc.2[i][j] += w * s / rule.d2;
                    }
                }
            },
            |acc, o| {
                acc.0 += o.0;
                for i in 0..3 {
                    acc.1[i] += o.1[i];
                    for j in 0..3 {
                        acc.2[i][j] += o.2[i][j];
                    }
                }
            },
        )
    };
    let (mut basis, mut sums) = (MomentBasis::Volume, accumulate(MomentBasis::Volume, &signs));
    let (signs, signed_volume) = match one_part {
        true => {
            let volume = sums.0;
            if volume < 0.0 {
                let (m0, m1, m2) = sums;
                sums = (-m0, m1.map(|x| -x), m2.map(|r| r.map(|x| -x)));
            }
            (vec![if volume < 0.0 { -1.0 } else { 1.0 }], volume)
        }
        false => (signs, signed_volume),
    };
    // In fixed chunks summed in order: the same whatever the thread count.
    let area: f64 = mesh
        .welded
        .par_chunks(1 << 14)
        .map(|c| {
            c.iter()
                .map(|t| {
                    0.5 * norm(cross(
                        sub(p[t[1] as usize], p[t[0] as usize]),
                        sub(p[t[2] as usize], p[t[0] as usize]),
                    ))
                })
                .sum::<f64>()
        })
        .collect::<Vec<f64>>()
        .into_iter()
        .sum();
    // Isoperimetric quotient 36πV²/A³ (1 for a ball, 0 for a sheet): below 1e-6 the volume is
    // too thin for its centre and axes to mean anything.
    if 36.0 * std::f64::consts::PI * sums.0 * sums.0 < 1e-6 * area * area * area {
        basis = MomentBasis::Surface;
        sums = accumulate(MomentBasis::Surface, &signs);
    }
    let (m0, m1, m2) = sums;
    if !(m0 > 1e-300 && bbox > 0.0) {
        return Err(Error::NoVolume { volume: m0 });
    }
    let c = m1.map(|x| x / m0);
    let mut second = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            // Parallel-axis shift from the vertex mean to μ.
            let s = m2[i][j] - m0 * c[i] * c[j];
            second[i][j] = s;
            second[j][i] = s;
        }
    }
    let m = VolumeMoments {
        volume: m0,
        signed_volume,
        centre: [o[0] + c[0], o[1] + c[1], o[2] + c[2]],
        second,
        basis,
    };
    Ok((m, signs))
}

/// Eq. 4 and the uniqueness constraints of section 2.
pub fn frame(mesh: &Mesh) -> Result<Frame> {
    frame_of(mesh, mesh.positions())
}

pub(crate) fn frame_of(mesh: &Mesh, p: &[[f64; 3]]) -> Result<Frame> {
    frame_and_moments(mesh, p).map(|(f, _, _)| f)
}

/// [`frame_of`] with the moments it was computed from and each part's orientation sign
/// (-1 for a part wound inside out, indexed by `Mesh::face_part`).
pub(crate) fn frame_and_moments(
    mesh: &Mesh,
    p: &[[f64; 3]],
) -> Result<(Frame, VolumeMoments, Vec<f64>)> {
    let own = mesh.positions();
    if std::ptr::eq(p.as_ptr(), own.as_ptr()) && p.len() == own.len() {
        type Cached = Result<(Frame, VolumeMoments, Vec<f64>)>;
        let cached = mesh
            .frame
            .get_or_init(|| std::sync::Arc::new(frame_and_moments_of(mesh, own)));
        return match cached.downcast_ref::<Cached>() {
            Some(c) => c.clone(),
            None => frame_and_moments_of(mesh, own), // only align fills the slot
        };
    }
    frame_and_moments_of(mesh, p)
}

fn frame_and_moments_of(mesh: &Mesh, p: &[[f64; 3]]) -> Result<(Frame, VolumeMoments, Vec<f64>)> {
    let (m, signs) = moments_with_signs(mesh, p)?;
    let psi = Matrix3::from_fn(|i, j| m.second[i][j]);
    let eig = SymmetricEigen::new(psi);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let col = |k: usize| -> Vector3<f64> { eig.eigenvectors.column(order[k]).into_owned() };
    let w1 = col(0);
    let w2 = col(1);
    // Handedness first: under a reflection each signed tetrahedron flips too, so the
    // third-order sign test below would be blind to it.
    let w3 = w1.cross(&w2);
    let mut axes = [w1, w2, w3].map(|w| [w[0], w[1], w[2]]);
    let rule = if m.basis == MomentBasis::Volume {
        TETRA
    } else {
        TRIANGLE
    };
    let local = |q: [f64; 3]| {
        let d = sub(q, m.centre);
        [dot(axes[0], d), dot(axes[1], d), dot(axes[2], d)]
    };
    let (mut m300, mut m030) = fold_simplices(
        mesh,
        p,
        &local,
        m.basis,
        &signs,
        || (0.0, 0.0),
        |acc: &mut (f64, f64), _, w, a, b, c| {
            acc.0 += w * h3(a[0], b[0], c[0]) / rule.d3;
            acc.1 += w * h3(a[1], b[1], c[1]) / rule.d3;
        },
        |acc, o| {
            acc.0 += o.0;
            acc.1 += o.1;
        },
    );
    if m300 < 0.0 {
        // A half-turn about w2 negates x (and z), keeping the frame right-handed.
        axes[0] = axes[0].map(|x| -x);
        axes[2] = axes[2].map(|x| -x);
        m300 = -m300;
    }
    if m030 < 0.0 {
        // A half-turn about w1 negates y (and z), leaving M300 unchanged.
        axes[1] = axes[1].map(|x| -x);
        axes[2] = axes[2].map(|x| -x);
        m030 = -m030;
    }
    let eigenvalues = [0, 1, 2].map(|k| eig.eigenvalues[order[k]]);
    let standard = |m3: f64, d: f64| {
        let s = m3 * m.volume.sqrt() / d.max(0.0).powf(1.5);
        if s.is_finite() { s } else { 0.0 }
    };
    let skew = [
        standard(m300, eigenvalues[0]),
        standard(m030, eigenvalues[1]),
    ];
    Ok((
        Frame {
            centre: m.centre,
            axes,
            eigenvalues,
            m300,
            m030,
            basis: m.basis,
            skew,
        },
        m,
        signs,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_is_computed_once_and_is_the_frame_of_the_positions() {
        let (p, t) = crate::mesh::uv_ellipsoid([1.0, 0.8, 0.6], 8, 12);
        let m = Mesh::new(&p, &t).unwrap();
        assert!(m.frame.get().is_none());
        let first = frame(&m).unwrap();
        assert!(m.frame.get().is_some());
        let copy = p.clone(); // other memory: computed, not taken from the cache
        let again = frame_of(&m, &copy).unwrap();
        assert_eq!(format!("{first:?}"), format!("{again:?}"));
        assert_eq!(format!("{first:?}"), format!("{:?}", frame(&m).unwrap()));
        assert!(m.moved(&copy).unwrap().frame.get().is_none());
    }
}

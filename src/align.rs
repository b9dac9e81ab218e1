//! Section 2: robust object alignment by volume moments (eqs. 1-4).
//!
//! Each triangle and the origin span a tetrahedron whose signed moments are summed (eq. 2 and
//! its higher-order siblings). The sums are taken about the vertex mean, not the file's origin,
//! so that a mesh far from the origin loses no precision; for a closed mesh the result does not
//! depend on that choice.

use crate::error::{Error, Result};
use crate::mesh::{Mesh, cross, dot, sub};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Volume moments of a closed triangle mesh, orientation-corrected: an inside-out mesh
/// (negative signed volume) gives the same numbers as the same mesh wound outwards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeMoments {
    /// Enclosed volume M000, always >= 0.
    pub volume: f64,
    /// Signed volume as wound in the input (negative: faces wind inwards).
    pub signed_volume: f64,
    /// Centre μ = (M100, M010, M001) / M000.
    pub centre: [f64; 3],
    /// Second-order central moments ∫ (x - μ)(x - μ)^T dV (eq. 3 taken about μ).
    pub second: [[f64; 3]; 3],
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
}

impl Frame {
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

/// Complete homogeneous symmetric polynomial of degree 3 in (a, b, c): the integral of x^n over
/// the origin tetrahedron is V·n!·3!/(n+3)!·h_n, i.e. V/20·h_3 here (eq. 2 gives V/10·h_2).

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

fn vertex_mean(p: &[[f64; 3]]) -> [f64; 3] {
    let mut s = [0.0; 3];
    for v in p {
        for k in 0..3 {
            s[k] += v[k];
        }
    }
    s.map(|x| x / p.len() as f64)
}

/// Eqs. 1-3: volume, centre and second-order central moments.
pub fn volume_moments(mesh: &Mesh) -> Result<VolumeMoments> {
    moments_of(mesh.positions(), mesh.triangles())
}

pub(crate) fn moments_of(p: &[[f64; 3]], tris: &[[u32; 3]]) -> Result<VolumeMoments> {
    let o = vertex_mean(p);
    let (mut m0, mut m1, mut m2) = (0.0f64, [0.0f64; 3], [[0.0f64; 3]; 3]);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for v in p {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    for t in tris {
        let [a, b, c] = t.map(|i| sub(p[i as usize], o));
        let det = dot(a, cross(b, c));
        let v = det / 6.0;
        m0 += v;
        for i in 0..3 {
            m1[i] += v * (a[i] + b[i] + c[i]) / 4.0;
            for j in i..3 {
                // ∫ x_i x_j over the tetrahedron: V/20 (Σ_k p_ki p_kj + Σ_k p_ki Σ_k p_kj).
                let s = a[i] * a[j]
                    + b[i] * b[j]
                    + c[i] * c[j]
                    + (a[i] + b[i] + c[i]) * (a[j] + b[j] + c[j]);
                m2[i][j] += v * s / 20.0;
            }
        }
    }
    let diag = sub(hi, lo);
    let bbox = diag[0].max(diag[1]).max(diag[2]);
    // The volume must be a real fraction of the bounding box's, or the centre is noise.
    if !(m0.abs() > 1e-9 * bbox * bbox * bbox) {
        return Err(Error::NoVolume {
            volume: m0 / (bbox * bbox * bbox),
        });
    }
    let sign = m0.signum();
    let vol = m0.abs();
    let c = m1.map(|x| x / m0);
    let mut second = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            // Parallel-axis shift from the vertex mean to μ; the sign undoes inward winding.
            let s = sign * m2[i][j] - vol * c[i] * c[j];
            second[i][j] = s;
            second[j][i] = s;
        }
    }
    Ok(VolumeMoments {
        volume: vol,
        signed_volume: m0,
        centre: [o[0] + c[0], o[1] + c[1], o[2] + c[2]],
        second,
    })
}

/// Eq. 4 and the uniqueness constraints of section 2.
pub fn frame(mesh: &Mesh) -> Result<Frame> {
    frame_of(mesh.positions(), mesh.triangles())
}

pub(crate) fn frame_of(p: &[[f64; 3]], tris: &[[u32; 3]]) -> Result<Frame> {
    let m = moments_of(p, tris)?;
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
    let sign = m.signed_volume.signum();
    let (mut m300, mut m030) = third_order(p, tris, m.centre, &axes, sign);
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
    Ok(Frame {
        centre: m.centre,
        axes,
        eigenvalues,
        m300,
        m030,
    })
}

/// M300 and M030 of the mesh expressed in the frame (centre, axes).
fn third_order(
    p: &[[f64; 3]],
    tris: &[[u32; 3]],
    centre: [f64; 3],
    axes: &[[f64; 3]; 3],
    sign: f64,
) -> (f64, f64) {
    let local = |i: u32| {
        let d = sub(p[i as usize], centre);
        [dot(axes[0], d), dot(axes[1], d), dot(axes[2], d)]
    };
    let (mut m300, mut m030) = (0.0, 0.0);
    for t in tris {
        let [a, b, c] = t.map(local);
        let v = dot(a, cross(b, c)) / 6.0;
        m300 += v * h3(a[0], b[0], c[0]) / 20.0;
        m030 += v * h3(a[1], b[1], c[1]) / 20.0;
    }
    (sign * m300, sign * m030)
}

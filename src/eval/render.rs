//! Pictures of what a mark does: a small software rasteriser (orthographic camera, z-buffer,
//! per-pixel interpolated vertex normals), Blinn-Phong shading with a strong specular
//! highlight, and a camera framed on the smoothest region of a mesh, where the eye reads every
//! bump of a highlight (issue 22: smooth, shiny regions show a mark that rough or detailed
//! ones hide).
//!
//! The camera is orthographic, so screen-space barycentric interpolation of depth, normals and
//! per-vertex values is exact (it is affine in the image plane), and a sphere of radius r
//! renders as a disk of radius r · size / (2 · half_width) pixels. Everything is computed in a
//! fixed order on one thread: the same input gives the same pixels.
//!
//! Shading (Blinn, "Models of light reflection for computer synthesized pictures", SIGGRAPH
//! 1977): I = ambient + k_d · max(0, n·l) + k_s · max(0, n·h)^s with h = (l + v)/|l + v|,
//! v the direction to the viewer, n the interpolated and renormalised vertex normal (Phong
//! interpolation).

/// Weight of fine-scale roughness against large-scale normal spread in `View::smoothest`:
/// a smooth region's fine term is about (edge angle)²/2, ~0.002 on a sphere of 5,000
/// triangles, noise of a third of an edge gives ~0.05, which then outweighs the spread of
/// a 40° cap (0.12).
pub const FINE_WEIGHT: f64 = 5.0;

/// An orthographic camera: the image is the square of half-width `half_width` around `centre`
/// in the plane spanned by `right` and `up`, looked at from the side `toward` points to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// World point at the image centre.
    pub centre: [f64; 3],
    /// Unit vector along the image's x axis (left to right).
    pub right: [f64; 3],
    /// Unit vector along the image's y axis (bottom to top).
    pub up: [f64; 3],
    /// Unit vector from the scene to the viewer (right × up).
    pub toward: [f64; 3],
    /// Half the image width in world units.
    pub half_width: f64,
    /// Fragments farther than this in front of `centre` (along `toward`) are cut away, so
    /// that parts of the mesh between the viewer and a framed region do not hide it; None
    /// keeps everything.
    pub clip: Option<f64>,
}

impl View {
    /// A camera looking along `-toward` with the given up hint, framing the whole mesh.
    pub fn whole(positions: &[[f64; 3]], toward: [f64; 3], up_hint: [f64; 3]) -> View {
        let (right, up, toward) = basis(toward, up_hint);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for &p in positions {
            let q = [dot(p, right), dot(p, up)];
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
        let depth = mean_depth(positions, toward);
        View {
            centre: add(add(scale(right, cx), scale(up, cy)), scale(toward, depth)),
            right,
            up,
            toward,
            half_width: 0.525 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE),
            clip: None,
        }
    }

    /// A camera framed on the smoothest region of the mesh, `zoom` times closer than the
    /// whole-mesh view (whose half-width is half the bounding-box diagonal).
    ///
    /// A region is the surface within a ball of radius equal to the zoomed half-width around
    /// a vertex; its roughness is 1 − |Σ a_i n_i| / Σ a_i (a_i the vertex area, n_i the unit
    /// vertex normal: 0 for a flat region, larger where the normals turn or the region holds
    /// two sheets) plus `FINE_WEIGHT` times the area-weighted mean of the vertices' fine-scale
    /// roughness 1 − n_i · m_i (m_i the mean normal of the neighbours: noise, fine detail).
    /// Regions with less surface than 60 % of the ball's great disk (the mesh's border, thin
    /// parts) are passed over, and so are regions that other parts of the mesh hide (more than
    /// 0.1 % of the vertices in front of them within the image). The camera looks at the
    /// smoothest region along its mean normal, with the world axis closest to the image plane
    /// among y, z, x (in that order of preference) as up.
    /// Returns None for a mesh with no surface.
    pub fn smoothest(positions: &[[f64; 3]], triangles: &[[u32; 3]], zoom: f64) -> Option<View> {
        let normals = vertex_normals(positions, triangles);
        let areas = vertex_areas(positions, triangles);
        // Fine-scale roughness per vertex: 1 − n_i · (the mean normal of its neighbours), near
        // 0 on a smooth surface at any curvature, large on noise and fine detail.
        let mut around = vec![[0.0; 3]; positions.len()];
        for t in triangles {
            for k in 0..3 {
                let (i, j, l) = (
                    t[k] as usize,
                    t[(k + 1) % 3] as usize,
                    t[(k + 2) % 3] as usize,
                );
                around[i] = add(around[i], add(normals[j], normals[l]));
            }
        }
        let fine: Vec<f64> = normals
            .iter()
            .zip(&around)
            .map(|(&n, &m)| normalise(m).map_or(0.0, |m| 1.0 - dot(n, m)))
            .collect();
        let (lo, hi) = bounds(positions)?;
        let diagonal = norm(sub(hi, lo));
        if diagonal <= 0.0 {
            return None;
        }
        let half_width = diagonal / 2.0 / zoom.max(1.0);
        let radius = half_width;
        let grid = Grid::new(positions, radius);
        let n = positions.len();
        // About 1,500 candidate centres, evenly spread over the vertex order.
        let stride = (n / 1500).max(1);
        let mut regions: Vec<(f64, usize, [f64; 3])> = Vec::new();
        for c in (0..n).step_by(stride) {
            if areas[c] <= 0.0 {
                continue;
            }
            let (mut sum_n, mut sum_a, mut sum_f) = ([0.0; 3], 0.0, 0.0);
            grid.within(positions, positions[c], radius, |i| {
                sum_n = add(sum_n, scale(normals[i], areas[i]));
                sum_a += areas[i];
                sum_f += areas[i] * fine[i];
            });
            if sum_a < 0.6 * std::f64::consts::PI * radius * radius {
                continue;
            }
            let rough = 1.0 - norm(sum_n) / sum_a + FINE_WEIGHT * sum_f / sum_a;
            regions.push((rough, c, sum_n));
        }
        // The smoothest region that nothing hides: no more than 0.1 % of the vertices in
        // front of it (by more than a quarter of its radius) within the image's square. The
        // clipping plane cuts away the rest; without such a region the smoothest is taken.
        regions.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let hidden = |&(_, c, sum_n): &(f64, usize, [f64; 3])| {
            let Some(t) = normalise(sum_n) else {
                return true;
            };
            let (right, up, t) = basis(t, up_hint(t));
            let mut count = 0;
            for &p in positions {
                let d = sub(p, positions[c]);
                if dot(d, t) > 0.25 * radius
                    && dot(d, right).abs() < half_width
                    && dot(d, up).abs() < half_width
                {
                    count += 1;
                }
            }
            count * 1000 > n
        };
        let best = regions
            .iter()
            .find(|r| !hidden(r))
            .or(regions.first())
            .copied();
        // No region large enough (a small or thin mesh): the vertex of largest area decides.
        let (_, c, sum_n) = match best {
            Some(b) => b,
            None => {
                let c = (0..n).max_by(|&a, &b| areas[a].total_cmp(&areas[b]).then(b.cmp(&a)))?;
                (0.0, c, normals[c])
            }
        };
        let toward = normalise(sum_n)?;
        let (right, up, toward) = basis(toward, up_hint(toward));
        Some(View {
            centre: positions[c],
            right,
            up,
            toward,
            half_width,
            clip: Some(radius),
        })
    }

    /// Image coordinates (pixels, y down) and depth (toward the viewer) of a world point.
    pub fn project(&self, p: [f64; 3], size: usize) -> [f64; 3] {
        let d = sub(p, self.centre);
        let s = size as f64 / (2.0 * self.half_width);
        [
            size as f64 / 2.0 + dot(d, self.right) * s,
            size as f64 / 2.0 - dot(d, self.up) * s,
            dot(d, self.toward),
        ]
    }
}

/// The z-buffer of one rendering: per pixel (row-major, y down) the depth of the nearest
/// fragment (−∞ where the mesh does not cover the pixel), its unit normal (facing the viewer)
/// and the interpolated per-vertex value, if any was given.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    pub size: usize,
    pub depth: Vec<f64>,
    pub normal: Vec<[f64; 3]>,
    pub value: Vec<f64>,
}

impl Raster {
    pub fn covered(&self, pixel: usize) -> bool {
        self.depth[pixel] > f64::NEG_INFINITY
    }

    /// Number of pixels the mesh covers.
    pub fn coverage(&self) -> usize {
        (0..self.depth.len()).filter(|&i| self.covered(i)).count()
    }
}

/// Rasterises the mesh, `size` pixels square: a pixel is covered by a triangle when its
/// centre lies inside it (or on an edge); the nearest fragment wins. `normals` are per-vertex
/// (see `vertex_normals`, outward); a back-facing triangle's normals are turned to the viewer,
/// so the inside of a clipped mesh shades too. `values`, per vertex, are
/// interpolated into `Raster::value` (0 without them).
pub fn rasterise(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    normals: &[[f64; 3]],
    values: Option<&[f64]>,
    view: &View,
    size: usize,
) -> Raster {
    let mut r = Raster {
        size,
        depth: vec![f64::NEG_INFINITY; size * size],
        normal: vec![[0.0; 3]; size * size],
        value: vec![0.0; size * size],
    };
    let screen: Vec<[f64; 3]> = positions.iter().map(|&p| view.project(p, size)).collect();
    let clip = view.clip.unwrap_or(f64::INFINITY);
    // `vertex_normals` point outward whatever the winding; a triangle faces the viewer when
    // its winding, corrected by the mesh's orientation, says so.
    let outward = orientation(positions, triangles);
    for t in triangles {
        let [ia, ib, ic] = t.map(|i| i as usize);
        let s = [screen[ia], screen[ib], screen[ic]];
        // Twice the signed area in pixels; positive when the triangle faces the viewer (the
        // image's y axis points down).
        let area =
            (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) - (s[2][0] - s[0][0]) * (s[1][1] - s[0][1]);
        if area.abs() < 1e-12 || !area.is_finite() {
            continue;
        }
        let facing = if area < 0.0 { outward } else { -outward };
        let x0 = s.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
        let x1 = s.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
        let y0 = s.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let y1 = s.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
        if x1 < 0.0 || y1 < 0.0 || x0 > size as f64 || y0 > size as f64 {
            continue;
        }
        let px0 = (x0 - 0.5).ceil().max(0.0) as usize;
        let py0 = (y0 - 0.5).ceil().max(0.0) as usize;
        let px1 = ((x1 - 0.5).floor().min(size as f64 - 1.0)).max(-1.0);
        let py1 = ((y1 - 0.5).floor().min(size as f64 - 1.0)).max(-1.0);
        if px1 < 0.0 || py1 < 0.0 {
            continue;
        }
        let (px1, py1) = (px1 as usize, py1 as usize);
        let n = [normals[ia], normals[ib], normals[ic]];
        let v = values.map_or([0.0; 3], |v| [v[ia], v[ib], v[ic]]);
        for y in py0..=py1 {
            let py = y as f64 + 0.5;
            for x in px0..=px1 {
                let px = x as f64 + 0.5;
                let w0 = ((s[1][0] - px) * (s[2][1] - py) - (s[2][0] - px) * (s[1][1] - py)) / area;
                let w1 = ((s[2][0] - px) * (s[0][1] - py) - (s[0][0] - px) * (s[2][1] - py)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * s[0][2] + w1 * s[1][2] + w2 * s[2][2];
                let at = y * size + x;
                if z > clip || z <= r.depth[at] {
                    continue;
                }
                r.depth[at] = z;
                let m = add(add(scale(n[0], w0), scale(n[1], w1)), scale(n[2], w2));
                let m = normalise(m).unwrap_or(view.toward);
                r.normal[at] = scale(m, facing);
                r.value[at] = w0 * v[0] + w1 * v[1] + w2 * v[2];
            }
        }
    }
    r
}

/// Blinn-Phong parameters. The light direction is given in the camera's frame
/// (right, up, toward), so a picture looks the same whatever way the camera faces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shading {
    /// Unit light direction (toward the light) in camera coordinates.
    pub light: [f64; 3],
    pub ambient: f64,
    pub diffuse: f64,
    pub specular: f64,
    pub shininess: f64,
    /// Surface colour (diffuse and ambient), linear 0..1.
    pub albedo: [f64; 3],
    pub background: [u8; 3],
}

impl Default for Shading {
    /// A glossy light-grey material, lit from the upper left of the viewer, with a strong,
    /// fairly sharp highlight (s = 80): the highlight lies where n ≈ h, a little up and left
    /// of the point facing the camera, and wobbles visibly over bumps of a small fraction of a
    /// degree.
    fn default() -> Shading {
        Shading {
            light: normalise([-0.35, 0.45, 1.0]).expect("non-zero"),
            ambient: 0.10,
            diffuse: 0.55,
            specular: 0.70,
            shininess: 80.0,
            albedo: [0.80, 0.80, 0.84],
            background: [255, 255, 255],
        }
    }
}

impl Shading {
    /// Half vector h = (l + v)/|l + v| in camera coordinates (v = (0, 0, 1)): where the
    /// specular highlight peaks.
    pub fn half_vector(&self) -> [f64; 3] {
        normalise(add(self.light, [0.0, 0.0, 1.0])).unwrap_or([0.0, 0.0, 1.0])
    }

    /// The intensity terms (diffuse, specular) at a pixel with world normal n.
    pub fn terms(&self, view: &View, n: [f64; 3]) -> (f64, f64) {
        let c = [dot(n, view.right), dot(n, view.up), dot(n, view.toward)];
        let h = self.half_vector();
        (
            dot(c, self.light).max(0.0),
            dot(c, h).max(0.0).powf(self.shininess),
        )
    }

    /// Shades every pixel of the raster: RGB, row-major, 3 bytes a pixel.
    pub fn shade(&self, raster: &Raster, view: &View) -> Vec<u8> {
        let mut rgb = Vec::with_capacity(raster.depth.len() * 3);
        for i in 0..raster.depth.len() {
            if !raster.covered(i) {
                rgb.extend(self.background);
                continue;
            }
            let (d, s) = self.terms(view, raster.normal[i]);
            for k in 0..3 {
                let c = self.albedo[k] * (self.ambient + self.diffuse * d) + self.specular * s;
                rgb.push(to_byte(c));
            }
        }
        rgb
    }
}

/// Linear intensity to an sRGB byte (gamma 2.2), clamped.
pub fn to_byte(c: f64) -> u8 {
    (c.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round() as u8
}

/// Area-weighted unit vertex normals (the sum of the incident triangles' cross products,
/// normalised), pointing outward: turned round for an inward-wound mesh (negative signed
/// volume about the centroid; the bundled horse is one); zero for a vertex no non-degenerate
/// triangle uses.
pub fn vertex_normals(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<[f64; 3]> {
    let mut n = vec![[0.0; 3]; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let f = cross(sub(b, a), sub(c, a));
        for &i in t {
            n[i as usize] = add(n[i as usize], f);
        }
    }
    let sign = orientation(positions, triangles);
    n.into_iter()
        .map(|v| normalise(scale(v, sign)).unwrap_or([0.0; 3]))
        .collect()
}

/// 1 for an outward-wound mesh, −1 for an inward-wound one: the sign of the signed volume
/// about the centroid (Σ (a − c) · ((b − a) × (c − a)) over the triangles).
pub fn orientation(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> f64 {
    if positions.is_empty() {
        return 1.0;
    }
    let centroid = scale(
        positions.iter().fold([0.0; 3], |s, &p| add(s, p)),
        1.0 / positions.len() as f64,
    );
    let volume: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            dot(sub(a, centroid), cross(sub(b, a), sub(c, a)))
        })
        .sum();
    if volume < 0.0 { -1.0 } else { 1.0 }
}

/// A third of the area of the triangles around each vertex.
pub fn vertex_areas(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<f64> {
    let mut a = vec![0.0; positions.len()];
    for t in triangles {
        let [p, q, r] = t.map(|i| positions[i as usize]);
        let third = norm(cross(sub(q, p), sub(r, p))) / 6.0;
        for &i in t {
            a[i as usize] += third;
        }
    }
    a
}

/// Signed displacement of each vertex along the original's unit vertex normal:
/// (p'_i − p_i) · n_i. Needs the same vertex count (the marked mesh of the same connectivity).
pub fn normal_displacement(
    original: &[[f64; 3]],
    triangles: &[[u32; 3]],
    marked: &[[f64; 3]],
) -> Vec<f64> {
    vertex_normals(original, triangles)
        .iter()
        .zip(original.iter().zip(marked))
        .map(|(&n, (&p, &q))| dot(sub(q, p), n))
        .collect()
}

/// A diverging colour map for a signed value over `range` (|v| ≥ range saturates): blue for
/// negative (moved inward), white for 0, red for positive (outward), as linear RGB.
pub fn diverging(v: f64, range: f64) -> [f64; 3] {
    let t = if range > 0.0 {
        (v / range).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let (end, t) = if t >= 0.0 {
        ([0.70, 0.02, 0.03], t)
    } else {
        ([0.02, 0.12, 0.70], -t)
    };
    [0, 1, 2].map(|k| 1.0 + (end[k] - 1.0) * t)
}

/// The axis-aligned bounding box, None for no points.
pub fn bounds(positions: &[[f64; 3]]) -> Option<([f64; 3], [f64; 3])> {
    if positions.is_empty() {
        return None;
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    Some((lo, hi))
}

/// The first of the world axes y, z, x not within 26° of the viewing direction.
fn up_hint(toward: [f64; 3]) -> [f64; 3] {
    [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
        .into_iter()
        .find(|a| dot(*a, toward).abs() < 0.9)
        .unwrap_or([1.0, 0.0, 0.0])
}

/// Right-handed camera basis (right, up, toward) with up as close to the hint as possible.
fn basis(toward: [f64; 3], up_hint: [f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let t = normalise(toward).unwrap_or([0.0, 0.0, 1.0]);
    let up = normalise(sub(up_hint, scale(t, dot(up_hint, t))))
        .or_else(|| {
            let other = if t[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            normalise(sub(other, scale(t, dot(other, t))))
        })
        .expect("a unit vector has an orthogonal one");
    (cross(up, t), up, t)
}

fn mean_depth(positions: &[[f64; 3]], toward: [f64; 3]) -> f64 {
    if positions.is_empty() {
        return 0.0;
    }
    positions.iter().map(|&p| dot(p, toward)).sum::<f64>() / positions.len() as f64
}

/// A uniform grid of vertex indices with cells of the query radius.
struct Grid {
    origin: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    start: Vec<usize>,
    items: Vec<usize>,
}

impl Grid {
    fn new(positions: &[[f64; 3]], cell: f64) -> Grid {
        let (lo, hi) = bounds(positions).unwrap_or(([0.0; 3], [0.0; 3]));
        let cell = cell.max(f64::MIN_POSITIVE);
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell) as usize + 1).min(1024));
        let index = |p: [f64; 3]| {
            let c = [0, 1, 2].map(|k| (((p[k] - lo[k]) / cell) as usize).min(dims[k] - 1));
            (c[2] * dims[1] + c[1]) * dims[0] + c[0]
        };
        let cells = dims[0] * dims[1] * dims[2];
        let mut count = vec![0usize; cells + 1];
        for &p in positions {
            count[index(p) + 1] += 1;
        }
        for i in 0..cells {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut items = vec![0; positions.len()];
        for (i, &p) in positions.iter().enumerate() {
            let c = index(p);
            items[fill[c]] = i;
            fill[c] += 1;
        }
        Grid {
            origin: lo,
            cell,
            dims,
            start: count,
            items,
        }
    }

    /// Calls `f` for every vertex within `r` of `q` (r at most the cell size), in a fixed
    /// order.
    fn within(&self, positions: &[[f64; 3]], q: [f64; 3], r: f64, mut f: impl FnMut(usize)) {
        let c = [0, 1, 2].map(|k| ((q[k] - self.origin[k]) / self.cell).floor() as i64);
        for z in c[2] - 1..=c[2] + 1 {
            for y in c[1] - 1..=c[1] + 1 {
                for x in c[0] - 1..=c[0] + 1 {
                    let (d0, d1, d2) = (
                        self.dims[0] as i64,
                        self.dims[1] as i64,
                        self.dims[2] as i64,
                    );
                    if x < 0 || y < 0 || z < 0 || x >= d0 || y >= d1 || z >= d2 {
                        continue;
                    }
                    let cell = ((z * d1 + y) * d0 + x) as usize;
                    for &i in &self.items[self.start[cell]..self.start[cell + 1]] {
                        let d = sub(positions[i], q);
                        if dot(d, d) <= r * r {
                            f(i);
                        }
                    }
                }
            }
        }
    }
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn normalise(a: [f64; 3]) -> Option<[f64; 3]> {
    let l = norm(a);
    (l > 0.0 && l.is_finite()).then(|| scale(a, 1.0 / l))
}

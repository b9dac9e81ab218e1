//! `spectralmark picture` and the bench's pictures: the original, the marked mesh and their
//! difference side by side, zoomed on the smoothest region of the original and shaded with a
//! strong specular highlight (`spectralmark::eval::render`), with labels and a colour scale
//! drawn in a built-in 5x7 pixel font (no system fonts), as one PNG.

use spectralmark::eval::render::{self, Raster, Shading, View};

/// Pixels of one panel's side (the picture is three panels wide).
pub const PANEL: usize = 480;
/// How much closer than the whole-mesh view the camera frames the smoothest region.
pub const ZOOM: f64 = 2.5;

const PAD: usize = 10;
/// Height of the label line above the panels and of the legend below them.
const HEAD: usize = 30;
const FOOT: usize = 58;
/// Glyph scale: 5x7 glyphs drawn 2x (10x14 pixels, 12 pixels a character).
const TEXT: usize = 2;

/// An RGB image, row-major, 3 bytes a pixel.
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Image {
    fn new(width: usize, height: usize, fill: [u8; 3]) -> Image {
        Image {
            width,
            height,
            rgb: fill.repeat(width * height),
        }
    }

    fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let at = 3 * (y * self.width + x);
            self.rgb[at..at + 3].copy_from_slice(&c);
        }
    }

    fn blit(&mut self, x0: usize, y0: usize, size: usize, rgb: &[u8]) {
        for y in 0..size {
            for x in 0..size {
                let at = 3 * (y * size + x);
                self.put(x0 + x, y0 + y, [rgb[at], rgb[at + 1], rgb[at + 2]]);
            }
        }
    }

    fn frame(&mut self, x0: usize, y0: usize, w: usize, h: usize, c: [u8; 3]) {
        for x in x0..x0 + w {
            self.put(x, y0, c);
            self.put(x, y0 + h - 1, c);
        }
        for y in y0..y0 + h {
            self.put(x0, y, c);
            self.put(x0 + w - 1, y, c);
        }
    }

    /// Text with its top-left corner at (x, y); returns its width in pixels.
    fn text(&mut self, x: usize, y: usize, s: &str, c: [u8; 3]) -> usize {
        for (k, ch) in s.chars().enumerate() {
            let rows = glyph(ch);
            // Letters with a descender are drawn two rows lower (their body rows come first).
            let drop = if "gpqy".contains(ch) { 2 } else { 0 };
            for (r, bits) in rows.iter().enumerate() {
                let r = r + drop;
                for col in 0..5 {
                    if (bits >> (4 - col)) & 1 == 1 {
                        for dy in 0..TEXT {
                            for dx in 0..TEXT {
                                self.put(x + k * 6 * TEXT + col * TEXT + dx, y + r * TEXT + dy, c);
                            }
                        }
                    }
                }
            }
        }
        text_width(s)
    }

    fn text_centred(&mut self, cx: usize, y: usize, s: &str, c: [u8; 3]) {
        let w = text_width(s);
        self.text(cx.saturating_sub(w / 2), y, s, c);
    }

    /// Encodes the image as PNG into `path` (atomically: a failed write leaves no file).
    pub fn write_png(&self, path: &str) -> Result<(), String> {
        spectralmark::formats::atomic_write(path, |out| {
            let mut enc = png::Encoder::new(out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(std::io::Error::other)?;
            w.write_image_data(&self.rgb)
                .map_err(std::io::Error::other)?;
            w.finish().map_err(std::io::Error::other)
        })
        .map_err(|e| format!("cannot write {path}: {e}"))
    }
}

fn text_width(s: &str) -> usize {
    (s.chars().count() * 6).saturating_sub(1) * TEXT
}

/// The three panels of an original and a marked mesh (same vertex order; the marked mesh's
/// own triangles are drawn, the displacement is taken vertex by vertex), `panel` pixels each,
/// the camera framed `zoom` times on the original's smoothest region. `what` names the mark
/// in the middle label (e.g. the method).
///
/// The difference panel colours the displacement of each vertex along the original's normal
/// over the bounding-box diagonal (red outward, blue inward, white unmoved), shaded by the
/// original's diffuse light so the shape stays legible; the colour scale runs to a round
/// value at or above the 99th percentile of the shown pixels' |displacement| (beyond it,
/// colours saturate), printed under the panel.
pub fn triple(
    original: &[[f64; 3]],
    triangles: &[[u32; 3]],
    marked: &[[f64; 3]],
    marked_triangles: &[[u32; 3]],
    what: &str,
    panel: usize,
    zoom: f64,
) -> Result<Image, String> {
    if original.len() != marked.len() {
        return Err(format!(
            "the marked mesh has {} vertices, the original {}: a picture of the difference needs the same vertices in the same order",
            marked.len(),
            original.len()
        ));
    }
    let check = |p: &[[f64; 3]], t: &[[u32; 3]]| {
        if t.iter().flatten().any(|&i| i as usize >= p.len()) {
            Err("a triangle names a vertex the mesh does not have".to_string())
        } else if t.is_empty() {
            Err("the mesh has no triangles".to_string())
        } else {
            Ok(())
        }
    };
    check(original, triangles)?;
    check(marked, marked_triangles)?;
    let view =
        View::smoothest(original, triangles, zoom).ok_or("the mesh has no surface to draw")?;
    let (lo, hi) = render::bounds(original).ok_or("the mesh has no vertices")?;
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let shading = Shading::default();

    let n0 = render::vertex_normals(original, triangles);
    let n1 = render::vertex_normals(marked, marked_triangles);
    let moved: Vec<f64> = render::normal_displacement(original, triangles, marked)
        .into_iter()
        .map(|d| d / diagonal)
        .collect();
    let r0 = render::rasterise(original, triangles, &n0, Some(&moved), &view, panel);
    let r1 = render::rasterise(marked, marked_triangles, &n1, None, &view, panel);
    let range = colour_range(&r0);
    let diff = difference_panel(&r0, &view, &shading, range);

    let width = 3 * panel + 4 * PAD;
    let height = HEAD + panel + FOOT;
    let mut img = Image::new(width, height, [255, 255, 255]);
    let grey = [90, 90, 90];
    let black = [20, 20, 20];
    let labels = [
        "original".to_string(),
        format!("marked ({what})"),
        "difference".to_string(),
    ];
    for (k, (rgb, label)) in [shading.shade(&r0, &view), shading.shade(&r1, &view), diff]
        .iter()
        .zip(&labels)
        .enumerate()
    {
        let x0 = PAD + k * (panel + PAD);
        img.blit(x0, HEAD, panel, rgb);
        img.frame(x0, HEAD, panel, panel, [200, 200, 200]);
        img.text_centred(x0 + panel / 2, (HEAD - 7 * TEXT) / 2, label, black);
    }
    // Under the first two panels: what the camera shows.
    img.text(
        PAD,
        HEAD + panel + 8,
        &format!("zoom {zoom}x on the smoothest region"),
        grey,
    );
    img.text(
        PAD,
        HEAD + panel + 8 + 9 * TEXT,
        "blinn-phong, interpolated normals",
        grey,
    );
    legend(
        &mut img,
        PAD + 2 * (panel + PAD),
        HEAD + panel + 6,
        panel,
        range,
    );
    Ok(img)
}

/// A round colour range (1, 2 or 5 times a power of ten) at or above the 99th percentile of
/// |value| over the covered pixels; 0 when nothing moved.
fn colour_range(r: &Raster) -> f64 {
    let mut v: Vec<f64> = (0..r.depth.len())
        .filter(|&i| r.covered(i))
        .map(|i| r.value[i].abs())
        .collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let q = v[(v.len() - 1) * 99 / 100];
    if q <= 0.0 || !q.is_finite() {
        return 0.0;
    }
    let p = 10f64.powf(q.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&x| x >= q * (1.0 - 1e-12))
        .unwrap_or(10.0 * p)
}

fn difference_panel(r: &Raster, view: &View, shading: &Shading, range: f64) -> Vec<u8> {
    let mut rgb = Vec::with_capacity(r.depth.len() * 3);
    for i in 0..r.depth.len() {
        if !r.covered(i) {
            rgb.extend(shading.background);
            continue;
        }
        let (d, _) = shading.terms(view, r.normal[i]);
        let light = 0.45 + 0.55 * d;
        let c = render::diverging(r.value[i], range);
        rgb.extend(c.map(|x| render::to_byte(x * light)));
    }
    rgb
}

/// The colour bar under the difference panel, with its ends and 0 marked.
fn legend(img: &mut Image, x0: usize, y0: usize, panel: usize, range: f64) {
    let black = [20, 20, 20];
    let bar_x = x0 + 30;
    let bar_w = panel - 60;
    for x in 0..bar_w {
        let v = (2.0 * (x as f64 + 0.5) / bar_w as f64 - 1.0) * range.max(f64::MIN_POSITIVE);
        let c = render::diverging(v, range).map(render::to_byte);
        for y in 0..12 {
            img.put(bar_x + x, y0 + y, c);
        }
    }
    img.frame(bar_x, y0, bar_w, 12, [120, 120, 120]);
    let ticks = if range > 0.0 {
        [
            format!("-{}", sci(range)),
            "0".to_string(),
            format!("+{}", sci(range)),
        ]
    } else {
        [
            "0".to_string(),
            "nothing moved".to_string(),
            "0".to_string(),
        ]
    };
    let ty = y0 + 15;
    img.text_centred(bar_x, ty, &ticks[0], black);
    img.text_centred(bar_x + bar_w / 2, ty, &ticks[1], black);
    img.text_centred(bar_x + bar_w, ty, &ticks[2], black);
    img.text_centred(
        x0 + panel / 2,
        ty + 9 * TEXT,
        "normal displacement / bbox diagonal",
        [90, 90, 90],
    );
}

/// 2e-4, 5e-5, 1e-3: one significant digit (the range is round).
fn sci(x: f64) -> String {
    let e = x.log10().floor() as i32;
    let m = (x / 10f64.powi(e)).round() as i64;
    format!("{m}e{e}")
}

/// A 5x7 glyph, one row per byte (bit 4 the leftmost column); g, p, q and y start at the
/// x-height and are drawn 2 rows lower (9 rows in all). Capitals are drawn as small letters;
/// a character without a glyph as a box.
fn glyph(c: char) -> [u8; 7] {
    let c = c.to_ascii_lowercase();
    let rows: [&str; 7] = match c {
        '0' => [
            "01110", "10001", "10011", "10101", "11001", "10001", "01110",
        ],
        '1' => [
            "00100", "01100", "00100", "00100", "00100", "00100", "01110",
        ],
        '2' => [
            "01110", "10001", "00001", "00010", "00100", "01000", "11111",
        ],
        '3' => [
            "11111", "00010", "00100", "00010", "00001", "10001", "01110",
        ],
        '4' => [
            "00010", "00110", "01010", "10010", "11111", "00010", "00010",
        ],
        '5' => [
            "11111", "10000", "11110", "00001", "00001", "10001", "01110",
        ],
        '6' => [
            "00110", "01000", "10000", "11110", "10001", "10001", "01110",
        ],
        '7' => [
            "11111", "00001", "00010", "00100", "01000", "01000", "01000",
        ],
        '8' => [
            "01110", "10001", "10001", "01110", "10001", "10001", "01110",
        ],
        '9' => [
            "01110", "10001", "10001", "01111", "00001", "00010", "01100",
        ],
        ' ' => ["00000"; 7],
        '.' => [
            "00000", "00000", "00000", "00000", "00000", "01100", "01100",
        ],
        ',' => [
            "00000", "00000", "00000", "00000", "01100", "00100", "01000",
        ],
        '-' => [
            "00000", "00000", "00000", "01110", "00000", "00000", "00000",
        ],
        '+' => [
            "00000", "00100", "00100", "11111", "00100", "00100", "00000",
        ],
        '(' => [
            "00010", "00100", "01000", "01000", "01000", "00100", "00010",
        ],
        ')' => [
            "01000", "00100", "00010", "00010", "00010", "00100", "01000",
        ],
        ':' => [
            "00000", "01100", "01100", "00000", "01100", "01100", "00000",
        ],
        '/' => [
            "00000", "00001", "00010", "00100", "01000", "10000", "00000",
        ],
        '=' => [
            "00000", "00000", "11111", "00000", "11111", "00000", "00000",
        ],
        '%' => [
            "11000", "11001", "00010", "00100", "01000", "10011", "00011",
        ],
        'a' => [
            "00000", "00000", "01110", "00001", "01111", "10001", "01111",
        ],
        'b' => [
            "10000", "10000", "10110", "11001", "10001", "10001", "11110",
        ],
        'c' => [
            "00000", "00000", "01110", "10000", "10000", "10001", "01110",
        ],
        'd' => [
            "00001", "00001", "01101", "10011", "10001", "10001", "01111",
        ],
        'e' => [
            "00000", "00000", "01110", "10001", "11111", "10000", "01110",
        ],
        'f' => [
            "00110", "01001", "01000", "11100", "01000", "01000", "01000",
        ],
        'g' => [
            "01111", "10001", "10001", "10011", "01101", "00001", "01110",
        ],
        'h' => [
            "10000", "10000", "10110", "11001", "10001", "10001", "10001",
        ],
        'i' => [
            "00100", "00000", "01100", "00100", "00100", "00100", "01110",
        ],
        'j' => [
            "00010", "00000", "00110", "00010", "00010", "10010", "01100",
        ],
        'k' => [
            "10000", "10000", "10010", "10100", "11000", "10100", "10010",
        ],
        'l' => [
            "01100", "00100", "00100", "00100", "00100", "00100", "01110",
        ],
        'm' => [
            "00000", "00000", "11010", "10101", "10101", "10001", "10001",
        ],
        'n' => [
            "00000", "00000", "10110", "11001", "10001", "10001", "10001",
        ],
        'o' => [
            "00000", "00000", "01110", "10001", "10001", "10001", "01110",
        ],
        'p' => [
            "10110", "11001", "10001", "10001", "11110", "10000", "10000",
        ],
        'q' => [
            "01101", "10011", "10001", "10001", "01111", "00001", "00001",
        ],
        'r' => [
            "00000", "00000", "10110", "11001", "10000", "10000", "10000",
        ],
        's' => [
            "00000", "00000", "01110", "10000", "01110", "00001", "11110",
        ],
        't' => [
            "01000", "01000", "11100", "01000", "01000", "01001", "00110",
        ],
        'u' => [
            "00000", "00000", "10001", "10001", "10001", "10011", "01101",
        ],
        'v' => [
            "00000", "00000", "10001", "10001", "10001", "01010", "00100",
        ],
        'w' => [
            "00000", "00000", "10001", "10001", "10101", "10101", "01010",
        ],
        'x' => [
            "00000", "00000", "10001", "01010", "00100", "01010", "10001",
        ],
        'y' => [
            "10001", "10001", "10001", "10011", "01101", "00001", "01110",
        ],
        'z' => [
            "00000", "00000", "11111", "00010", "00100", "01000", "11111",
        ],
        _ => [
            "11111", "10001", "10001", "10001", "10001", "10001", "11111",
        ],
    };
    rows.map(|r| u8::from_str_radix(r, 2).expect("binary row"))
}

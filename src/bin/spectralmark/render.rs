//! A small software rasteriser: per-vertex colours, Lambert shading, z-buffer, PNG out. Lets a
//! person look at a segmentation or a distortion map without a GPU or a viewer.

use spectralmark::Frame;
use spectralmark::formats::unit_normal;

/// Renders the mesh seen along the frame's third axis (so w1 runs left to right and w2 up,
/// like the paper's Fig. 2), `size` pixels square, into a PNG file.
pub fn png(
    path: &str,
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    colours: &[[u8; 3]],
    frame: &Frame,
    size: usize,
) -> Result<(), String> {
    let local: Vec<[f64; 3]> = positions.iter().map(|&p| frame.to_local(p)).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &local {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE);
    let margin = 0.05 * size as f64;
    let scale = (size as f64 - 2.0 * margin) / extent;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let screen = |p: [f64; 3]| {
        [
            size as f64 / 2.0 + (p[0] - centre[0]) * scale,
            size as f64 / 2.0 - (p[1] - centre[1]) * scale,
            p[2],
        ]
    };
    let mut depth = vec![f64::NEG_INFINITY; size * size];
    let mut rgb = vec![255u8; size * size * 3];
    for t in triangles {
        let [a, b, c] = t.map(|i| local[i as usize]);
        let Some(n) = unit_normal(a, b, c) else {
            continue;
        };
        // Two-sided lighting from the viewer, so inward-wound meshes render too.
        let shade = 0.25 + 0.75 * n[2].abs();
        let s = [screen(a), screen(b), screen(c)];
        let area =
            (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) - (s[2][0] - s[0][0]) * (s[1][1] - s[0][1]);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = s
            .iter()
            .map(|p| p[0])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as usize;
        let x1 = (s
            .iter()
            .map(|p| p[0])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil() as usize)
            .min(size - 1);
        let y0 = s
            .iter()
            .map(|p| p[1])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as usize;
        let y1 = (s
            .iter()
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil() as usize)
            .min(size - 1);
        let cols = t.map(|i| colours[i as usize]);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = ((s[1][0] - px) * (s[2][1] - py) - (s[2][0] - px) * (s[1][1] - py)) / area;
                let w1 = ((s[2][0] - px) * (s[0][1] - py) - (s[0][0] - px) * (s[2][1] - py)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * s[0][2] + w1 * s[1][2] + w2 * s[2][2];
                let at = y * size + x;
                if z <= depth[at] {
                    continue;
                }
                depth[at] = z;
                for k in 0..3 {
                    let c =
                        w0 * cols[0][k] as f64 + w1 * cols[1][k] as f64 + w2 * cols[2][k] as f64;
                    rgb[3 * at + k] = (c * shade).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    spectralmark::formats::atomic_write(path, |out| {
        let mut enc = png::Encoder::new(out, size as u32, size as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(&rgb).map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)
    })
    .map_err(|e| format!("cannot write {path}: {e}"))
}

/// A distinct colour per patch (golden-angle hues), grey for trimmed or unused vertices.
pub fn patch_colours(labels: &[i32], usable: &[bool]) -> Vec<[u8; 3]> {
    labels
        .iter()
        .map(|&l| {
            if l < 0 || !usable[l as usize] {
                return [150, 150, 150];
            }
            hsv(l as f64 * 137.508, 0.65, 0.95)
        })
        .collect()
}

/// Blue (unmoved) to red (the largest displacement).
pub fn heat_colours(values: &[f64]) -> Vec<[u8; 3]> {
    let max = values
        .iter()
        .cloned()
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    values
        .iter()
        .map(|&v| hsv(240.0 * (1.0 - (v / max).clamp(0.0, 1.0)), 0.85, 0.95))
        .collect()
}

fn hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let h = h.rem_euclid(360.0) / 60.0;
    let c = v * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|u| ((u + m) * 255.0).round() as u8)
}

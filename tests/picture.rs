//! The renderer behind the bench's pictures (`spectralmark::eval::render`), `spectralmark
//! picture`, and `spectralmark bench --replot`, checked against analytic truths: a sphere's
//! silhouette, the Blinn-Phong highlight's position, a known displacement, the smoothest
//! region of a half-rough sphere, determinism.
mod common;

use common::icosphere;
use spectralmark::eval::render::{self, Shading, View};
use std::process::Command;

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn front_view(half_width: f64) -> View {
    View {
        centre: [0.0; 3],
        right: [1.0, 0.0, 0.0],
        up: [0.0, 1.0, 0.0],
        toward: [0.0, 0.0, 1.0],
        half_width,
        clip: None,
    }
}

#[test]
fn a_unit_sphere_renders_as_a_disk_of_its_projected_area() {
    let (p, t) = icosphere(5);
    let n = render::vertex_normals(&p, &t);
    let size = 400;
    // Radius 1 over a half-width of 1.25: a disk of radius 160 pixels.
    for (view, r_px) in [
        (front_view(1.25), 160.0),
        (front_view(2.0), 100.0),
        (
            View::whole(&p, [1.0, 2.0, 3.0], [0.0, 0.0, 1.0]),
            // whole() frames the extent (2) with a 5 % margin: half-width 1.05.
            size as f64 / 2.0 / 1.05,
        ),
    ] {
        let r = render::rasterise(&p, &t, &n, None, &view, size);
        let expected = std::f64::consts::PI * r_px * r_px;
        let got = r.coverage() as f64;
        assert!(
            (got / expected - 1.0).abs() < 0.01,
            "disk area {got} px against {expected:.0}"
        );
        // Centred: the covered pixels' centroid is the image centre.
        let (mut sx, mut sy) = (0.0, 0.0);
        for i in (0..size * size).filter(|&i| r.covered(i)) {
            sx += (i % size) as f64 + 0.5;
            sy += (i / size) as f64 + 0.5;
        }
        assert!((sx / got - 200.0).abs() < 0.5 && (sy / got - 200.0).abs() < 0.5);
        // Every covered pixel's normal faces the viewer.
        for i in (0..size * size).filter(|&i| r.covered(i)) {
            let m = r.normal[i];
            let d = m[0] * view.toward[0] + m[1] * view.toward[1] + m[2] * view.toward[2];
            // Interpolated vertex normals at the silhouette may turn a little away.
            assert!(d > -0.05, "normal {m:?} faces away");
        }
    }
}

#[test]
fn the_highlight_lies_where_the_normal_is_the_half_vector() {
    let (p, t) = icosphere(5);
    let n = render::vertex_normals(&p, &t);
    let size = 400;
    for (view, light) in [
        (front_view(1.25), Shading::default().light),
        (front_view(1.25), unit([0.5, -0.3, 1.0])),
        (
            View::whole(&p, [1.0, 1.0, 1.0], [0.0, 1.0, 0.0]),
            unit([-0.6, 0.2, 0.8]),
        ),
    ] {
        let shading = Shading {
            light,
            shininess: 200.0,
            ..Shading::default()
        };
        let r = render::rasterise(&p, &t, &n, None, &view, size);
        // Brightest specular pixel.
        let best = (0..size * size)
            .filter(|&i| r.covered(i))
            .max_by(|&a, &b| {
                let sa = shading.terms(&view, r.normal[a]).1;
                let sb = shading.terms(&view, r.normal[b]).1;
                sa.total_cmp(&sb)
            })
            .unwrap();
        // Analytic: on a unit sphere at the origin the point with normal h is h itself
        // (h from camera into world coordinates).
        let h = shading.half_vector();
        let w = [0, 1, 2].map(|k| h[0] * view.right[k] + h[1] * view.up[k] + h[2] * view.toward[k]);
        let at = view.project(w, size);
        let (x, y) = ((best % size) as f64 + 0.5, (best / size) as f64 + 0.5);
        assert!(
            (x - at[0]).hypot(y - at[1]) < 2.0,
            "highlight at ({x}, {y}), analytic ({:.1}, {:.1})",
            at[0],
            at[1]
        );
        let peak = shading.terms(&view, r.normal[best]).1;
        assert!(peak > 0.99, "peak specular {peak}");
    }
}

#[test]
fn displacement_along_the_normal_is_measured_and_zero_for_identical_meshes() {
    let (p, t) = icosphere(4);
    let same = render::normal_displacement(&p, &t, &p);
    assert!(same.iter().all(|&d| d == 0.0));
    // Scaled by 1.01: every vertex moves 0.01 outward, along its normal up to the polyhedral
    // normal's tilt (cos > 0.9999 at this resolution).
    let grown: Vec<[f64; 3]> = p.iter().map(|v| v.map(|x| 1.01 * x)).collect();
    let d = render::normal_displacement(&p, &t, &grown);
    for &x in &d {
        assert!((x - 0.01).abs() < 1e-6, "displacement {x}");
    }
    // Inward-wound (every triangle reversed): the same outward normals and displacements.
    let flipped: Vec<[u32; 3]> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
    assert_eq!(
        render::normal_displacement(&p, &flipped, &grown),
        render::normal_displacement(&p, &t, &grown)
    );
    // Interpolated into the raster: 0 everywhere for identical meshes, 0.01 for the grown.
    let n = render::vertex_normals(&p, &t);
    let view = front_view(1.25);
    let r0 = render::rasterise(&p, &t, &n, Some(&same), &view, 200);
    let r1 = render::rasterise(&p, &t, &n, Some(&d), &view, 200);
    assert_eq!(r0.coverage(), r1.coverage());
    for i in (0..200 * 200).filter(|&i| r0.covered(i)) {
        assert_eq!(r0.value[i], 0.0);
        assert!((r1.value[i] - 0.01).abs() < 1e-6);
    }
    // The colour map: white at 0, red outward, blue inward, saturating at the range.
    assert_eq!(render::diverging(0.0, 1.0), [1.0; 3]);
    let (red, blue) = (render::diverging(2.0, 1.0), render::diverging(-1.0, 1.0));
    assert!(red[0] > 0.6 && red[2] < 0.1 && blue[2] > 0.6 && blue[0] < 0.1);
}

/// A deterministic value in [-1, 1) per vertex index.
fn jitter(i: usize) -> f64 {
    let mut z = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 31)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

#[test]
fn the_camera_frames_the_smooth_side_of_a_half_rough_sphere() {
    let (p, t) = icosphere(4);
    // Rough where x < 0 (radial noise of 3 %, half an edge), smooth elsewhere; then rough
    // where y > 0. A region (a ball of radius 0.69, a cap of 40°) wholly on the smooth side has
    // its centre, and the camera its direction, at least sin 40° = 0.64 into it.
    for axis in [0, 1] {
        let rough: Vec<[f64; 3]> = p
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let s = if axis == 0 { v[0] < 0.0 } else { v[1] > 0.0 };
                let f = if s { 1.0 + 0.03 * jitter(i) } else { 1.0 };
                v.map(|x| f * x)
            })
            .collect();
        let view = View::smoothest(&rough, &t, 2.5).unwrap();
        let along = if axis == 0 {
            view.toward[0]
        } else {
            -view.toward[1]
        };
        assert!(along > 0.6, "camera looks along {:?}", view.toward);
        // Half-width: half the bounding-box diagonal over the zoom.
        let diag = 2.0 * 3f64.sqrt();
        assert!((view.half_width - diag / 2.0 / 2.5).abs() < 0.05 * diag);
        // An orthonormal, right-handed frame.
        let c = [
            view.right[1] * view.up[2] - view.right[2] * view.up[1],
            view.right[2] * view.up[0] - view.right[0] * view.up[2],
            view.right[0] * view.up[1] - view.right[1] * view.up[0],
        ];
        for k in 0..3 {
            assert!((c[k] - view.toward[k]).abs() < 1e-12);
        }
    }
}

#[test]
fn rendering_is_deterministic() {
    let (p, t) = icosphere(4);
    let n = render::vertex_normals(&p, &t);
    let view = View::whole(&p, [0.3, 0.5, 1.0], [0.0, 1.0, 0.0]);
    let a = Shading::default().shade(&render::rasterise(&p, &t, &n, None, &view, 160), &view);
    let b = Shading::default().shade(&render::rasterise(&p, &t, &n, None, &view, 160), &view);
    assert_eq!(a, b);
    assert_eq!(a.len(), 160 * 160 * 3);
}

fn write_obj(path: &std::path::Path, p: &[[f64; 3]], t: &[[u32; 3]]) {
    let mut s = String::new();
    for v in p {
        s += &format!("v {:?} {:?} {:?}\n", v[0], v[1], v[2]);
    }
    for f in t {
        s += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(path, s).unwrap();
}

fn read_png(path: &std::path::Path) -> (usize, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

#[test]
fn the_picture_command_shows_no_difference_for_identical_meshes_and_red_for_outward() {
    let dir = std::env::temp_dir().join(format!("sm-picture-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (p, t) = icosphere(4);
    let grown: Vec<[f64; 3]> = p.iter().map(|v| v.map(|x| 1.001 * x)).collect();
    let (a, b) = (dir.join("a.obj"), dir.join("b.obj"));
    write_obj(&a, &p, &t);
    write_obj(&b, &grown, &t);
    let picture = |marked: &std::path::Path, out: &std::path::Path| {
        Command::new(env!("CARGO_BIN_EXE_spectralmark"))
            .args(["picture", a.to_str().unwrap(), marked.to_str().unwrap()])
            .args(["-o", out.to_str().unwrap(), "--size", "200"])
            .output()
            .unwrap()
    };
    let panel = 200;
    // Third panel's pixels: x from 3 pads + 2 panels, y from the label line (layout of
    // src/bin/spectralmark/picture.rs: pad 10, head 30).
    let diff_pixels = |rgb: &[u8], w: usize| -> Vec<[u8; 3]> {
        let mut v = Vec::new();
        for y in 31..30 + panel - 1 {
            for x in 3 * 10 + 2 * panel + 1..3 * 10 + 3 * panel - 1 {
                let at = 3 * (y * w + x);
                v.push([rgb[at], rgb[at + 1], rgb[at + 2]]);
            }
        }
        v
    };
    let same = dir.join("same.png");
    let out = picture(&a, &same);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (w, h, rgb) = read_png(&same);
    assert_eq!((w, h), (3 * panel + 40, 30 + panel + 58));
    let px = diff_pixels(&rgb, w);
    assert!(
        px.iter().all(|c| c[0] == c[1] && c[1] == c[2]),
        "colour in a zero difference"
    );
    // The sphere fills the zoomed panel: shaded grey pixels, not only background.
    assert!(px.iter().filter(|c| c[0] < 250).count() > px.len() / 2);
    // The first two panels are identical when nothing moved.
    let (p0, p1) = (10 + 1, 20 + panel + 1);
    for y in 31..30 + panel - 1 {
        let r0 = 3 * (y * w + p0);
        let r1 = 3 * (y * w + p1);
        assert_eq!(rgb[r0..r0 + 3 * (panel - 2)], rgb[r1..r1 + 3 * (panel - 2)]);
    }
    // Grown outward: the difference is red wherever the sphere is.
    let grown_png = dir.join("grown.png");
    assert!(picture(&b, &grown_png).status.success());
    let (_, _, rgb2) = read_png(&grown_png);
    let px = diff_pixels(&rgb2, w);
    let reds = px.iter().filter(|c| c[0] > c[2] + 40).count();
    assert!(reds > px.len() / 2, "{reds} red of {}", px.len());
    assert!(px.iter().all(|c| c[2] <= c[0]), "blue in an outward move");
    // Deterministic: the same file twice.
    let again = dir.join("again.png");
    assert!(picture(&b, &again).status.success());
    assert_eq!(
        std::fs::read(&again).unwrap(),
        std::fs::read(&grown_png).unwrap()
    );
    // Different vertex counts: a clear input error, no file.
    let small = dir.join("small.obj");
    let (q, u) = icosphere(2);
    write_obj(&small, &q, &u);
    let bad = dir.join("bad.png");
    let out = picture(&small, &bad);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("same vertices"));
    assert!(!bad.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn replot_redraws_the_bench_plots_from_results_json() {
    let dir = std::env::temp_dir().join(format!("sm-replot-{}", std::process::id()));
    let results = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/results.json");
    let out = Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args(["bench", "--replot", results.to_str().unwrap()])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = std::fs::read_to_string(&results).unwrap();
    let mut plots = 0;
    for mesh in ["bunny", "horse", "rocker-arm"] {
        if !json.contains(&format!("\"mesh\":\"{mesh}\"")) {
            continue;
        }
        for fam in [
            "noise",
            "smoothing",
            "quantisation",
            "simplification",
            "cropping",
        ] {
            let svg = std::fs::read_to_string(dir.join(format!("plot-{mesh}-{fam}.svg")))
                .unwrap_or_else(|e| panic!("plot-{mesh}-{fam}.svg: {e}"));
            plots += 1;
            // Two panels, each with its own axis title.
            assert!(
                svg.contains(">bit error rate (0.5: chance)</text>")
                    && svg.contains(">detection score</text>")
            );
            // Every method of the file is in both legends (alone or merged with an identical
            // series), once per panel.
            for m in ["spectral", "surface", "cho-mean", "cho-var"] {
                let named = svg
                    .split("<text")
                    .filter(|t| {
                        t.split('>').nth(1).is_some_and(|s| {
                            s.trim_end_matches("</text").split(" = ").any(|n| n == m)
                        })
                    })
                    .count();
                assert_eq!(named, 2, "{m} in plot-{mesh}-{fam}.svg");
            }
        }
    }
    assert!(plots >= 5);
    // Smoothing: ticks are the iteration counts, the shared words in the axis title.
    if json.contains("\"mesh\":\"horse\"") {
        let svg = std::fs::read_to_string(dir.join("plot-horse-smoothing.svg")).unwrap();
        for tick in [">5</text>", ">10</text>", ">30</text>", ">50</text>"] {
            assert!(svg.contains(tick), "{tick}");
        }
        assert!(svg.contains("smoothing λ=0.1 [it]"));
    }
    // A file that is not a results.json: an input error.
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "hello\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spectralmark"))
        .args([
            "bench",
            "--replot",
            bad.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    std::fs::remove_dir_all(&dir).ok();
}

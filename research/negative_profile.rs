//! Where a negative key-only detection's time goes: each reading of `key_only_plan_for`
//! timed alone (`detect_plan` of that one reading: its own analysis, not shared with the
//! readings before it), then the whole plan (`detect_any`), beside reading the file and the
//! frame (what `inspect` does). Copy to examples/ and run as
//! `negative_profile MESH... [--crop F]`.
use spectralmark::{Control, Mesh, detect_any, detect_plan, key_only_plan_for};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    for path in &args {
        let t0 = Instant::now();
        let m = spectralmark::formats::read(path).unwrap();
        let mesh = Mesh::new(&m.positions, &m.triangles).unwrap();
        let _ = spectralmark::frame(&mesh);
        let t_read = t0.elapsed().as_secs_f64();
        println!("{path}: {} vertices, read+weld+frame {:.3} s", mesh.vertex_count(), t_read);
        let plan = key_only_plan_for(&mesh);
        let ctl = Control::default();
        let mut sum = 0.0;
        for p in &plan {
            let t = Instant::now();
            let r = detect_plan(&mesh, b"not this key", std::slice::from_ref(p), &ctl);
            let dt = t.elapsed().as_secs_f64();
            sum += dt;
            println!(
                "  {:>8.3} s  {:?} bits {} -> {}",
                dt,
                p.method,
                p.bits,
                match r {
                    Ok(k) => format!("{:?}", k.detection.verdict),
                    Err(e) => format!("error {e}"),
                }
            );
        }
        // Shared analysis: each group of readings of one method and level, timed together.
        let mut i = 0;
        while i < plan.len() {
            let mut j = i + 1;
            while j < plan.len() && std::mem::discriminant(&plan[j].method) == std::mem::discriminant(&plan[i].method)
                && format!("{:?}", plan[j].method) .split("bins").next() == format!("{:?}", plan[i].method).split("bins").next() { j += 1; }
            let t = Instant::now();
            let _ = detect_plan(&mesh, b"not this key", &plan[i..i+1], &ctl);
            let one = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let _ = detect_plan(&mesh, b"not this key", &plan[i..j], &ctl);
            println!("  group {:?}..: 1 reading {:.3} s, {} readings {:.3} s", &format!("{:?}", plan[i].method)[..30], one, j - i, t.elapsed().as_secs_f64());
            i = j;
        }
        let t = Instant::now();
        let k = detect_any(&mesh, b"not this key", &ctl).unwrap();
        println!(
            "  sum of readings alone {:.3} s; detect_any {:.3} s ({:?}, {} readings)",
            sum,
            t.elapsed().as_secs_f64(),
            k.detection.verdict,
            k.readings
        );
    }
}

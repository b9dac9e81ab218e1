//! The false alarms of key-only detection with the defaults (issues 21 and 27): 1,000 wrong
//! keys against meshes marked with the defaults, and against their mirrored copies, read with
//! `detect_any_many` (the same readings as `detect_any`, one key at a time). Ignored: minutes;
//! run with `--ignored --nocapture`; `SM_KEYS` sets the count.

mod common;

use spectralmark::eval::symmetric;
use spectralmark::{Mesh, Verdict, frame};

#[test]
#[ignore]
fn wrong_keys_are_never_found() {
    let wrong = common::wrong_keys();
    let keys = wrong.len();
    let refs: Vec<&[u8]> = wrong.iter().map(Vec::as_slice).collect();
    let mut total = 0;
    for name in ["bunny", "horse", "rocker-arm", "homer", "fandisk"] {
        for mirrored in [false, true] {
            let (mut p, mut t) = common::load(&format!("{name}.obj"));
            if mirrored {
                let f = frame(&Mesh::new(&p, &t).unwrap()).unwrap();
                (p, t) = symmetric::mirror_half(&p, &t, f.centre, f.axes[1]);
            }
            let mesh = Mesh::new(&p, &t).unwrap();
            let payload: Vec<bool> = (0..32).map(|i| i % 3 == 0).collect();
            let rec =
                spectralmark::embed_recommended(&mesh, b"the owner", &payload, &Default::default())
                    .unwrap();
            let marked = Mesh::new(&rec.embedding.positions, &t).unwrap();
            let got = spectralmark::detect_any_many(&marked, &refs).unwrap();
            let found = got
                .iter()
                .filter(|k| k.detection.verdict == Verdict::Found)
                .count();
            let p_false = got.iter().map(|k| k.detection.p_false).fold(0.0, f64::max);
            println!(
                "| {name}{} | {} | {found} / {keys} | {p_false:.2e} |",
                if mirrored { " mirrored" } else { "" },
                rec.params.method.method().name(),
            );
            total += found;
        }
    }
    assert_eq!(total, 0);
}

//! Progress reports and cancellation (issue 8): reports are ordered and complete, listening
//! changes nothing in the output, and a callback that says stop stops the call with
//! `Error::Cancelled` at whatever point it says it.
mod common;
use common::{Rng, load};
use spectralmark::{
    Control, Error, Mesh, Params, Progress, Stage, Verdict, detect, detect_auto_with, detect_with,
    embed, embed_with,
};
use std::sync::Mutex;

fn bunny() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    load("bunny.obj")
}

#[test]
fn reports_are_ordered_complete_and_change_nothing() {
    let (p, t) = bunny();
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = Rng(11).bits(64);
    let params = Params::default();
    let plain = embed(&mesh, b"progress", &payload, &params).unwrap();
    let seen: Mutex<Vec<Progress>> = Mutex::new(Vec::new());
    let cb = |p: &Progress| {
        seen.lock().unwrap().push(*p);
        true
    };
    let ctl = Control::new(&cb);
    let heard = embed_with(&mesh, b"progress", &payload, &params, &ctl).unwrap();
    // Bit-identical output with a listener.
    assert_eq!(heard, plain);
    let seen = seen.into_inner().unwrap();
    // Every round segments once and then measures its carriers: rounds 0..=iterations.
    let rounds = heard.report.iterations;
    for r in 0..=rounds {
        let seg: Vec<&Progress> = seen
            .iter()
            .filter(|p| p.round == r && p.stage == Stage::Segment)
            .collect();
        assert_eq!(seg.len(), 2, "round {r}: 0 of 1 and 1 of 1");
        assert_eq!((seg[0].done, seg[1].done, seg[1].total), (0, 1, 1));
        let pat: Vec<&Progress> = seen
            .iter()
            .filter(|p| p.round == r && p.stage == Stage::Patches)
            .collect();
        let total = pat[0].total;
        // At least one step per carrier (64), more when bands are formed in this round.
        assert!(total >= 64, "round {r}: {total}");
        assert_eq!(pat.len(), total + 1);
        for (i, p) in pat.iter().enumerate() {
            assert_eq!((p.done, p.total), (i, total), "reports in order");
        }
    }
    // Round 0 forms a band for each of the 64 carriers.
    assert_eq!(
        seen.iter()
            .find(|p| p.round == 0 && p.stage == Stage::Patches)
            .unwrap()
            .total,
        128
    );
    assert!(seen.iter().all(|p| p.round <= rounds && p.level == 0));

    // Detection reports one round, and reads the same as without a listener.
    let marked = Mesh::new(&heard.positions, &t).unwrap();
    let count = Mutex::new(0usize);
    let cb = |_: &Progress| {
        *count.lock().unwrap() += 1;
        true
    };
    let d = detect_with(&marked, b"progress", &params, &Control::new(&cb)).unwrap();
    assert_eq!(d, detect(&marked, b"progress", &params).unwrap());
    assert_eq!(d.bits, payload);
    // Segment 0, 1 of 1; patches 0..=128 (64 bands formed, 64 measured).
    assert_eq!(count.into_inner().unwrap(), 2 + 129);
}

#[test]
fn a_callback_that_says_stop_cancels_at_that_point() {
    let (p, t) = bunny();
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload = Rng(12).bits(64);
    let params = Params::default();
    // Stop at the n-th report, for reports in the first segmentation, in the first patches,
    // in the middle of the patches and in a later round.
    for stop_at in [0usize, 2, 40, 200] {
        let calls = Mutex::new(0usize);
        let cb = |_: &Progress| {
            let mut c = calls.lock().unwrap();
            *c += 1;
            *c <= stop_at
        };
        let ctl = Control::new(&cb);
        let r = embed_with(&mesh, b"cancel", &payload, &params, &ctl);
        assert_eq!(r, Err(Error::Cancelled), "stop at report {stop_at}");
        assert!(ctl.is_cancelled());
        // No report after the one that said stop.
        assert_eq!(calls.into_inner().unwrap(), stop_at + 1);
    }
    let never = |_: &Progress| false;
    assert_eq!(
        detect_with(&mesh, b"cancel", &params, &Control::new(&never)),
        Err(Error::Cancelled)
    );
    assert_eq!(
        detect_auto_with(&mesh, b"cancel", &params, &Control::new(&never)).map(|d| d.0),
        Err(Error::Cancelled)
    );
}

#[test]
fn automatic_detection_takes_the_callers_check_bits_and_budget() {
    let (p, t) = bunny();
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params {
        check_bits: 16,
        ..Params::auto(mesh.vertex_count(), 64)
    };
    let payload = Rng(13).bits(48);
    let out = embed(&mesh, b"auto check", &payload, &params).unwrap();
    let marked = Mesh::new(&out.positions, &t).unwrap();
    let levels = Mutex::new(Vec::new());
    let cb = |p: &Progress| {
        levels.lock().unwrap().push(p.level);
        true
    };
    let (d, used) = detect_auto_with(&marked, b"auto check", &params, &Control::new(&cb)).unwrap();
    assert_eq!(used, params);
    assert_eq!(d.payload(), &payload[..]);
    assert_eq!(d.check, Some(true));
    assert_eq!(d.verdict, Verdict::Found);
    // Every payload length is a hypothesis: the union over them (`p_unseal`).
    assert_eq!(d.p_false, spectralmark::verdict::p_unseal(params.bits, 16));
    assert!(d.p_false > 2f64.powi(-16) && d.p_false < 2f64.powi(-15));
    // Bunny is at level 0; level 1 is read too (no early stop: with one patch per bit the
    // level test has nothing to group), and each report names its level.
    let levels = levels.into_inner().unwrap();
    assert!(levels.contains(&0) && levels.contains(&1), "{levels:?}");
    // The caller's budget applies to every level.
    let tight = Params {
        memory_budget: 1 << 20,
        ..params
    };
    assert!(matches!(
        detect_auto_with(&marked, b"auto check", &tight, &Control::default()),
        Err(Error::MemoryBudget { .. })
    ));
}

//! Issue 23 probe: how much of the surface method's mark a crop leaves when detection is given
//! the original's frame, size and region boundaries (the oracle), against blind detection.
//! Needs `session14_experiments.patch` and `session15_experiments.patch` applied to src (see
//! research/README.md, sessions 14 and 15); run as `crop_oracle KEYS MESH...`. Environment:
//! CROPS=0,0.1 (the fractions removed; "part" keeps the largest piece after a random cut
//! through the centroid, "c0.3s" crops 0.3 then simplifies to 50 %), MARGIN (the surface
//! margin), CHECK=c (64 payload + c check bits), SM_SPREAD=1 and SM_WAVES=n (spread bits, waves per pattern), SYNC=1 (the
//! "oracle" reading uses `surface::search_sync`'s blind frame instead of the saved one, and with
//! CHECK the check value picks among its hypotheses); SYNC_ROT, SYNC_BOX and the other SYNC_*
//! variables tune the search (`search_sync`). Needs `session16_experiments.patch` on top for:
//! SYNC_ROT=full (every rotation), SYNC_CHECK_BITS=32 with SYNC_CLOUD=half,step (the check
//! value reads a cloud of rotations about a failing hypothesis), SYNC_TIMING=1 (stage times),
//! SYNC_PLAIN=1 (no oversampling), SYNC_WAVE_WHITEN=1 (each wave over its own background in F
//! instead of the shell mean), SYNC_CELLS (grid cells per wavelength); and in this probe CHASE=k
//! (flip the k least reliable bits against the check) and WRONG=n (n wrong keys through the
//! same search and check; any found is a false alarm). Needs `session17_experiments.patch` on
//! top for: SYNC_C2F=step1 with SYNC_BLUR1 and SYNC_C2F_KEEP (every rotation coarse to fine),
//! SYNC_CLOUD_HYPS=n and SYNC_CLOUD_MIN=g (the cloud only for the first n hypotheses, or those
//! of spectral contrast >= g), SYNC_SEEDS=k (F's k best centres read by the check),
//! SYNC_PRIOR_ONLY=1 (print where the original's centre lies against the boundary, no search);
//! and in this probe KEY_FROM=s (keys s..s+KEYS), FILTER (the surface filter, for SM_ORDER2),
//! BEST_F=1 (with none passing, report the reading at the best refined F) and WRONG_FAST=1
//! (wrong keys judged by the synchronisation's own reading, no detection per hypothesis).
//! Needs `session18_experiments.patch` on top for: SM_POOLED_DECOYS=k (spread mode: k public
//! waves in all for the null variance instead of 16 per bit), SM_VEC_COS=1 (the spread
//! patterns' cosines over a row, vectorised), SM_WARM=1 (the embedding's rounds warm-start
//! the heat filter), SYNC_CACHE=1 (the key-independent spectrum kept between searches of one
//! suspect), SYNC_CONE=h with SYNC_BALL=r (translations within r S of the own centre or the
//! half-angle h of the ray towards the boundary's centroid), SYNC_LOG_CHECK=1 (every trial's
//! distance from the check value); and in this probe WRONG_OWN=1 (each wrong key first read
//! by the library's detection in the suspect's own frame). Wrong keys now search from the
//! suspect's own frame and size (sessions 16 and 17 started them from the last hypothesis's
//! frame and the original's size). Needs `session19_experiments.patch` on top for:
//! SYNC_GEMM=1 (the translation grid as matrix products, the prior's cells cached per
//! suspect), SYNC_FAST_SCORE=1 (the first stage's cells first, then its rows, in 16-bit sums),
//! SYNC_HALF_Z=1 (the spectrum and its blurs for kz >= 0 only, the rest by reflection); and in
//! this probe the CROPS entries "part" and "cXs", and with SYNC_TIMING each wrong key's time
//! split into own frame, search and hypotheses.
use spectralmark::eval::attacks::Attack;
use spectralmark::methods::surface::ORACLE_MODE;
use spectralmark::{Mesh, Params, detect, embed};
use std::sync::atomic::Ordering;

/// The edit a CROPS entry names: a number removes that fraction of the area (0 leaves the
/// copy whole); "part" keeps the largest connected piece (by area) after cutting the mesh in
/// two by a random plane through its centroid; "cXs" crops X, then simplifies to 50 %.
fn edit(
    label: &str,
    pos: &[[f64; 3]],
    tris: &[[u32; 3]],
    seed: u64,
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    use spectralmark::eval::attacks;
    if let Some(x) = label.strip_prefix('c').and_then(|x| x.strip_suffix('s')) {
        let (p, t) = Attack::Crop(x.parse().unwrap()).apply(pos, tris, seed);
        return Attack::Simplify(0.5).apply(&p, &t, seed);
    }
    if label != "part" {
        let f: f64 = label.parse().unwrap();
        return if f > 0.0 {
            Attack::Crop(f).apply(pos, tris, seed)
        } else {
            (pos.to_vec(), tris.to_vec())
        };
    }
    let n = attacks::crop_direction(seed);
    let c = spectralmark::eval::edits::centroid(pos);
    let side = |t: &[u32; 3]| {
        t.iter()
            .map(|&i| {
                (0..3)
                    .map(|d| (pos[i as usize][d] - c[d]) * n[d])
                    .sum::<f64>()
            })
            .sum::<f64>()
            > 0.0
    };
    // Pieces: faces of one side joined through shared vertices (a vertex on the cut belongs
    // to a piece per side, so each side is joined separately).
    let mut parent: Vec<usize> = (0..2 * pos.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let node = |t: &[u32; 3], k: usize| t[k] as usize * 2 + side(t) as usize;
    for t in tris {
        for k in 1..3 {
            let (a, b) = (find(&mut parent, node(t, 0)), find(&mut parent, node(t, k)));
            parent[a] = b;
        }
    }
    let mut area = std::collections::HashMap::<usize, f64>::new();
    let roots: Vec<usize> = tris.iter().map(|t| find(&mut parent, node(t, 0))).collect();
    for (t, &r) in tris.iter().zip(&roots) {
        *area.entry(r).or_default() += attacks::surface_area(pos, std::slice::from_ref(t));
    }
    let best = area
        .iter()
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(a.0)))
        .map(|x| *x.0)
        .unwrap();
    let kept: Vec<[u32; 3]> = tris
        .iter()
        .zip(&roots)
        .filter(|(_, r)| **r == best)
        .map(|(t, _)| *t)
        .collect();
    let total: f64 = area.values().sum();
    eprintln!(
        "  part: kept {:.3} of the area, {} of {} faces, {} pieces",
        area[&best] / total,
        kept.len(),
        tris.len(),
        area.len()
    );
    attacks::compact(pos, &kept)
}

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The carried bits, least reliable first (by |ln(ratio / threshold)|).
fn reliability_order(d: &spectralmark::Detection) -> Vec<usize> {
    let r = |i: usize| (d.ratios[i] / d.threshold).ln().abs();
    let mut order: Vec<usize> = (0..d.bits.len()).collect();
    order.sort_by(|&a, &b| r(a).total_cmp(&r(b)));
    order
}

/// Chase decoding (CHASE=k): when the check fails, every flip of the k least reliable carried
/// bits is tried against the check value (2^k more trials per reading); the first that
/// passes is taken as found.
fn chase(d: &mut spectralmark::Detection, payload_bits: usize) {
    let k: usize = std::env::var("CHASE")
        .ok()
        .and_then(|x| x.parse().ok())
        .unwrap_or(0);
    if k == 0 || d.verdict == spectralmark::Verdict::Found || d.bits.len() <= payload_bits {
        return;
    }
    let c = d.bits.len() - payload_bits;
    let order = reliability_order(d);
    for pattern in 1u32..(1 << k) {
        let mut b = d.bits.clone();
        for (i, &pos) in order.iter().take(k).enumerate() {
            if (pattern >> i) & 1 == 1 {
                b[pos] = !b[pos];
            }
        }
        if spectralmark::verdict::check_value(&b[..payload_bits], c) == b[payload_bits..] {
            eprintln!("  chase: pattern {pattern:#x} passes");
            d.bits = b;
            d.verdict = spectralmark::Verdict::Found;
            return;
        }
    }
}

/// Reads `search_sync`'s hypotheses in turn (best F first) until one passes the check (after
/// `chase`): the reading (the passing one, else the first; none without hypotheses), the
/// index it stopped at and how many it read. With `truth` (the carried bits) it prints where
/// each reading's wrong bits rank by reliability.
fn read_hypotheses(
    cm: &Mesh,
    key: &[u8],
    params: &Params,
    payload_bits: usize,
    truth: Option<&[bool]>,
) -> (
    Option<spectralmark::Result<spectralmark::Detection>>,
    usize,
    usize,
) {
    let (mut out, mut i, mut tried) = (None, 0, 0);
    // With none passing, the reading reported is the one at the best refined F
    // (BEST_F=1; else the first hypothesis's).
    let best_f = std::env::var("BEST_F").is_ok();
    let mut fbest = f64::NEG_INFINITY;
    while spectralmark::methods::surface::use_hypothesis(i) {
        tried += 1;
        let mut di = detect(cm, key, params);
        if let (Ok(x), Some(t)) = (di.as_ref(), truth) {
            let order = reliability_order(x);
            let ranks: Vec<usize> = (0..x.bits.len())
                .filter(|&r| x.bits[order[r]] != t[order[r]])
                .collect();
            eprintln!("  hypothesis {i}: wrong carried bits at reliability ranks {ranks:?}");
        }
        if let Ok(x) = di.as_mut() {
            chase(x, payload_bits);
        }
        let found = di
            .as_ref()
            .is_ok_and(|x| x.verdict == spectralmark::Verdict::Found);
        let fi = spectralmark::methods::surface::hypothesis_f(i).unwrap_or(0.0);
        if i == 0 || found || (best_f && fi > fbest) {
            out = Some(di);
        }
        fbest = fbest.max(fi);
        if found {
            break;
        }
        i += 1;
    }
    (out, i, tried)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let keys: u64 = args[1].parse().unwrap();
    for path in &args[2..] {
        let m = spectralmark::formats::read(path).unwrap();
        let (p, t) = (m.positions, m.triangles);
        let mesh = Mesh::new(&p, &t).unwrap();
        let mut params = Params::surface();
        if let Some(m) = std::env::var("MARGIN")
            .ok()
            .and_then(|x| x.parse::<f64>().ok())
        {
            params.as_surface_mut().unwrap().margin = m;
        }
        if let Some(w) = std::env::var("FILTER")
            .ok()
            .and_then(|x| x.parse::<f64>().ok())
        {
            params.as_surface_mut().unwrap().filter = w;
        }
        if let Some(c) = std::env::var("CHECK")
            .ok()
            .and_then(|x| x.parse::<usize>().ok())
        {
            params.check_bits = c;
            params.bits = 64 + c;
        }
        let payload_bits = params.bits - params.check_bits;
        let fracs: Vec<String> = std::env::var("CROPS")
            .map(|x| x.split(',').map(str::to_string).collect())
            .unwrap_or(["0", "0.1", "0.3", "0.5"].map(str::to_string).to_vec());
        for frac in fracs {
            let (mut blind, mut oracle) = (0usize, 0usize);
            let from: u64 = std::env::var("KEY_FROM")
                .ok()
                .and_then(|x| x.parse().ok())
                .unwrap_or(0);
            for seed in from..from + keys {
                let key = format!("crop oracle {seed}");
                let payload: Vec<bool> = (0..payload_bits)
                    .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
                    .collect();
                ORACLE_MODE.store(1, Ordering::SeqCst);
                let te = std::time::Instant::now();
                let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
                let te = te.elapsed().as_secs_f64();
                ORACLE_MODE.store(0, Ordering::SeqCst);
                let (q, u) = edit(&frac, &out.positions, &t, splitmix(seed + 77));
                let count = |b: &[bool]| b.iter().zip(&payload).filter(|(x, y)| x != y).count();
                let cm = Mesh::new(&q, &u).unwrap();
                let td = std::time::Instant::now();
                let b = detect(&cm, key.as_bytes(), &params)
                    .map_or(payload_bits / 2, |d| count(&d.bits));
                eprintln!(
                    "  times: embed {te:.2} s, blind detect {:.2} s",
                    td.elapsed().as_secs_f64()
                );
                let ts = std::time::Instant::now();
                if std::env::var("SYNC").is_ok() {
                    let sp = params.as_surface().unwrap();
                    let line = spectralmark::methods::surface::search_sync(
                        &cm,
                        key.as_bytes(),
                        sp,
                        params.bits,
                    )
                    .unwrap();
                    eprintln!("{path} crop {frac} key {seed}: {line}");
                }
                ORACLE_MODE.store(2, Ordering::SeqCst);
                let mut d = detect(&cm, key.as_bytes(), &params);
                if std::env::var("SYNC").is_ok() && params.check_bits > 0 {
                    // The check value picks among the hypotheses, best F first.
                    let mut truth = payload.clone();
                    truth.extend(spectralmark::verdict::check_value(
                        &payload,
                        params.check_bits,
                    ));
                    let (first, i, tried) =
                        read_hypotheses(&cm, key.as_bytes(), &params, payload_bits, Some(&truth));
                    if let Some(r) = first {
                        d = r;
                    }
                    eprintln!("  sync and reading: {:.2} s", ts.elapsed().as_secs_f64());
                    eprintln!(
                        "  the synchronisation's own reading at hypothesis {i} passes: {}",
                        spectralmark::methods::surface::hypothesis_passes(i)
                    );
                    eprintln!(
                        "  check value: hypothesis {i} of {tried} tried, found {:?}",
                        d.as_ref()
                            .map(|x| x.verdict == spectralmark::Verdict::Found)
                            .ok()
                    );
                }
                // Wrong keys (WRONG=n): the same search and check with n other keys; any found
                // is a false alarm.
                let wrong: usize = std::env::var("WRONG")
                    .ok()
                    .and_then(|x| x.parse().ok())
                    .unwrap_or(0);
                if wrong > 0 {
                    let sp = params.as_surface().unwrap();
                    let mut alarms = 0;
                    // The wrong keys search from the suspect's own frame and size, as a
                    // detector does (ORACLE_MODE 2 would start from the last hypothesis's frame
                    // and the original's size, which sessions 16 and 17 did).
                    let mode = ORACLE_MODE.swap(0, Ordering::SeqCst);
                    // WRONG_FROM=s: wrong keys s..s+n (a run continued).
                    let first: usize = std::env::var("WRONG_FROM")
                        .ok()
                        .and_then(|x| x.parse().ok())
                        .unwrap_or(0);
                    for w in first..first + wrong {
                        let tw = std::time::Instant::now();
                        let wk = format!("wrong key {seed} {w}");
                        // WRONG_OWN=1: first the library's detection in the suspect's own frame
                        // (what a detector tries before any search); found there is an alarm.
                        let own = std::env::var("WRONG_OWN").is_ok()
                            && detect(&cm, wk.as_bytes(), &params).is_ok_and(|x| {
                                // The own frame's distance from the check, as the sync logs.
                                let l = x.bits.len() - params.check_bits;
                                let e = spectralmark::verdict::check_value(
                                    &x.bits[..l],
                                    params.check_bits,
                                );
                                let dist = e.iter().zip(&x.bits[l..]).filter(|(a, b)| a != b);
                                // Of the best-scoring of `orientations` frames tried.
                                eprintln!(
                                    "  own check distance {} ({} orientations)",
                                    dist.count(),
                                    x.orientations
                                );
                                x.verdict == spectralmark::Verdict::Found
                            });
                        if own {
                            alarms += 1;
                            eprintln!("  FALSE ALARM: wrong key {w}, own frame");
                        }
                        let t_own = tw.elapsed().as_secs_f64();
                        spectralmark::methods::surface::search_sync(
                            &cm,
                            wk.as_bytes(),
                            sp,
                            params.bits,
                        )
                        .unwrap();
                        let t_search = tw.elapsed().as_secs_f64();
                        // WRONG_FAST=1: each hypothesis judged by the synchronisation's own
                        // reading (its check value at the refined frame and in the cloud)
                        // instead of a full detection at that frame.
                        let (hit, i) = if std::env::var("WRONG_FAST").is_ok() {
                            let mut i = 0;
                            let mut hit = false;
                            while spectralmark::methods::surface::use_hypothesis(i) {
                                if spectralmark::methods::surface::hypothesis_passes(i) {
                                    hit = true;
                                    break;
                                }
                                i += 1;
                            }
                            (hit, i)
                        } else {
                            let (r, i, _) =
                                read_hypotheses(&cm, wk.as_bytes(), &params, payload_bits, None);
                            (
                                r.is_some_and(|r| {
                                    r.is_ok_and(|x| x.verdict == spectralmark::Verdict::Found)
                                }),
                                i,
                            )
                        };
                        let t = tw.elapsed().as_secs_f64();
                        eprintln!("  wrong key {w}: {t:.2} s, {i} hypotheses");
                        if std::env::var("SYNC_TIMING").is_ok() {
                            eprintln!(
                                "    own frame {t_own:.2} s, search {:.2} s, hypotheses {:.2} s",
                                t_search - t_own,
                                t - t_search
                            );
                        }
                        if hit {
                            alarms += 1;
                            eprintln!("  FALSE ALARM: wrong key {w}, hypothesis {i}");
                        }
                    }
                    ORACLE_MODE.store(mode, Ordering::SeqCst);
                    println!("{path} crop {frac} key {seed}: wrong keys found {alarms} of {wrong}");
                }
                ORACLE_MODE.store(0, Ordering::SeqCst);
                let o = d.as_ref().map_or(payload_bits / 2, |d| count(&d.bits));
                blind += b;
                oracle += o;
                eprintln!(
                    "{path} crop {frac} key {seed}: blind {b} oracle {o} of {} (detected {:?})",
                    params.bits,
                    d.map(|d| d.bits.len()).ok()
                );
            }
            let total = (keys as usize * payload_bits) as f64;
            println!(
                "{path} crop {frac}: BER blind {:.3} oracle {:.3}",
                blind as f64 / total,
                oracle as f64 / total
            );
        }
    }
}

//! Tests of the background model against hand-computed values and a brute-force sequential run.

use super::*;

fn params(matching: Matching) -> BackgroundParams {
    BackgroundParams {
        corr_dist: 0.2,
        threshold: 0.5,
        fade_in: 0.2,
        fade_out: 0.1,
        initial_probability: 0.6,
        matching,
    }
}

fn by_x(m: &BackgroundModel) -> Vec<(f32, f32)> {
    let mut got: Vec<(f32, f32)> = m
        .points()
        .iter()
        .zip(m.probabilities())
        .map(|(p, &t)| (p[0], t))
        .collect();
    got.sort_by(|a, b| a.0.total_cmp(&b.0));
    got
}

#[test]
fn first_frame_initialises_without_foreground() {
    let mut m = BackgroundModel::new(params(Matching::Nearest));
    let fg = m.process(&[[0.05, 0.05, 0.05], [0.1, 0.1, 0.1], [1.0, 0.0, 0.0]], 0.0);
    assert_eq!(fg, vec![false; 3]);
    assert_eq!(m.len(), 2, "voxelised at corr_dist");
    assert!(m.probabilities().iter().all(|&t| t == 0.6));
}

#[test]
fn reference_matches_the_first_frame_against_its_voxels() {
    // Nine points near a voxel's corner and one at its far corner: the centroid (0.028 on each axis)
    // is 0.28 from the far point, which then becomes a point of its own (θ = initial) and foreground.
    let mut cloud = vec![[0.01f32, 0.01, 0.01]; 9];
    cloud.push([0.19, 0.19, 0.19]);
    cloud.push([1.05, 0.05, 0.05]);
    let mut m = BackgroundModel::new(params(Matching::Reference));
    let fg = m.process(&cloud, 0.0);
    let mut want = vec![false; 11];
    want[9] = true;
    assert_eq!(fg, want);
    assert_eq!(m.len(), 3);
    assert!(m.probabilities().iter().all(|&t| t == 0.6));
    assert_eq!(m.points()[2], [0.19, 0.19, 0.19]);
}

#[test]
fn equation_one_and_new_points() {
    let mut m = BackgroundModel::new(params(Matching::Nearest));
    m.process(&[[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]], 0.0);
    // Frame 2 (dt 0.5): the first point is matched (0.6 > 0.5: background), the second is not seen,
    // a far point is new (foreground) and a later point of the same frame matches that new point.
    let fg = m.process(&[[0.06, 0.05, 0.05], [3.0, 0.0, 0.0], [3.1, 0.0, 0.0]], 0.5);
    assert_eq!(fg, vec![false, true, true]);
    let got = by_x(&m);
    // matched: 0.6 + 0.2*0.5 = 0.7; unmatched: 0.6 - 0.1*0.5 = 0.55; new and matched: 0.1 + 0.1 = 0.2
    assert_eq!(got.len(), 3);
    assert!((got[0].1 - 0.7).abs() < 1e-6);
    assert!((got[1].1 - 0.55).abs() < 1e-6);
    assert!((got[2].0 - 3.0).abs() < 1e-6 && (got[2].1 - 0.2).abs() < 1e-6);
}

#[test]
fn reference_leaves_new_points_as_they_were_added() {
    let mut m = BackgroundModel::new(params(Matching::Reference));
    m.process(&[[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]], 0.0);
    let fg = m.process(&[[0.06, 0.05, 0.05], [3.0, 0.0, 0.0], [3.1, 0.0, 0.0]], 0.5);
    assert_eq!(fg, vec![false, true, true]);
    // The new point keeps fade_in·Δt = 0.1; 3.1 only found it (no second point, no gain).
    let got = by_x(&m);
    assert_eq!(got.len(), 3);
    assert!((got[0].1 - 0.7).abs() < 1e-6 && (got[1].1 - 0.55).abs() < 1e-6);
    assert!((got[2].0 - 3.0).abs() < 1e-6 && (got[2].1 - 0.1).abs() < 1e-6);
}

#[test]
fn reference_prefers_the_old_model_to_a_nearer_new_point() {
    // One old point at 0 (θ 0.6). Frame 2 (Δt 0.1): 0.35 finds nothing old and is added (θ 0.02);
    // 0.18 is 0.17 from it but 0.18 from the old point: the reference takes the old one (background,
    // it gains 0.02), the literal reading the new one (foreground; the old point loses 0.01).
    let frame: [P3; 2] = [[0.35, 0.0, 0.0], [0.18, 0.0, 0.0]];
    let mut r = BackgroundModel::new(params(Matching::Reference));
    r.process(&[[0.0, 0.0, 0.0]], 0.0);
    assert_eq!(r.process(&frame, 0.1), vec![true, false]);
    let got = by_x(&r);
    assert!((got[0].1 - 0.62).abs() < 1e-6 && (got[1].1 - 0.02).abs() < 1e-6);
    let mut n = BackgroundModel::new(params(Matching::Nearest));
    n.process(&[[0.0, 0.0, 0.0]], 0.0);
    assert_eq!(n.process(&frame, 0.1), vec![true, true]);
    let got = by_x(&n);
    assert!((got[0].1 - 0.59).abs() < 1e-6 && (got[1].1 - 0.04).abs() < 1e-6);
}

#[test]
fn faded_points_are_removed_and_backwards_stamps_reset() {
    for matching in [Matching::Reference, Matching::Nearest] {
        let mut m = BackgroundModel::new(params(matching));
        m.process(&[[0.0, 0.0, 0.0]], 0.0);
        m.process(&[], 3.0);
        assert!((m.probabilities()[0] - 0.3).abs() < 1e-6);
        m.process(&[], 6.0);
        assert!(m.is_empty(), "0.6 - 0.1*6 = 0 removes the point");
        let fg = m.process(&[[5.0, 5.0, 5.0]], 1.0);
        assert_eq!(fg, vec![false]);
        assert_eq!(m.last_stamp(), Some(1.0));
        assert_eq!(m.len(), 1);
    }
}

#[test]
fn low_probability_match_is_foreground() {
    for matching in [Matching::Reference, Matching::Nearest] {
        let mut m = BackgroundModel::new(params(matching));
        m.process(&[[0.0, 0.0, 0.0]], 0.0);
        m.process(&[], 1.5); // 0.6 - 0.15 = 0.45 <= 0.5
        assert_eq!(m.process(&[[0.1, 0.0, 0.0]], 1.5), vec![true]);
    }
}

/// The sequential algorithm, brute force: each point against every point of the model so far
/// (`first`: the frame that made the model, matched with Δt = 0 by the reference).
fn sequential(
    m: &mut (Vec<P3>, Vec<f32>),
    cloud: &[P3],
    dt: f32,
    p: &BackgroundParams,
    first: bool,
) -> Vec<bool> {
    let reference = p.matching == Matching::Reference;
    let r2 = p.corr_dist * p.corr_dist;
    let n_old = m.0.len();
    let mut used = vec![false; n_old];
    let mut fg = Vec::new();
    for q in cloud {
        let nearest = |pts: &[P3], offset: usize| {
            let mut best: Option<(usize, f32)> = None;
            for (j, b) in pts.iter().enumerate() {
                let d2 = dist2(q, b);
                if d2 <= r2 && best.is_none_or(|(_, bd)| d2 < bd) {
                    best = Some((j + offset, d2));
                }
            }
            best
        };
        let best = if reference {
            nearest(&m.0[..n_old], 0)
        } else {
            nearest(&m.0, 0)
        };
        match best {
            Some((j, _)) => {
                used[j] = true;
                fg.push(m.1[j] <= p.threshold);
            }
            None => {
                if !(reference && nearest(&m.0[n_old..], n_old).is_some()) {
                    m.0.push(*q);
                    m.1.push(match (first, reference) {
                        (true, _) => p.initial_probability,
                        (false, true) => p.fade_in * dt,
                        (false, false) => (p.fade_in * dt).min(1.0),
                    });
                    used.push(false);
                }
                fg.push(true);
            }
        }
    }
    let (mut pts, mut pr) = (Vec::new(), Vec::new());
    for (j, &u) in used.iter().enumerate() {
        let th = if reference && j >= n_old {
            m.1[j]
        } else if u {
            (m.1[j] + p.fade_in * dt).min(1.0)
        } else {
            (m.1[j] - p.fade_out * dt).max(0.0)
        };
        if th > 0.0 {
            pts.push(m.0[j]);
            pr.push(th);
        }
    }
    *m = (pts, pr);
    fg
}

#[test]
fn threads_do_not_change_the_result() {
    // Large enough frames (past par::MIN_PARALLEL) that the parallel phase 1 runs.
    let mut r = crate::test_rng::uniform(5u64);
    let frames: Vec<Vec<P3>> = (0..4)
        .map(|f| {
            (0..30_000)
                .map(|_| [r() * 6.0 + 0.1 * f as f32, r() * 4.0, r() * 2.0])
                .collect()
        })
        .collect();
    for matching in [Matching::Reference, Matching::Nearest] {
        let run = |threads: usize| {
            let mut m = BackgroundModel::new(params(matching));
            let masks: Vec<Vec<bool>> = frames
                .iter()
                .enumerate()
                .map(|(k, f)| crate::par::run_with(threads, || m.process(f, 0.2 * k as f64)))
                .collect();
            (masks, m.points().to_vec(), m.probabilities().to_vec())
        };
        let one = run(1);
        assert!(one.0[1].iter().any(|&f| f) && one.0[1].iter().any(|&f| !f));
        assert_eq!(run(2), one);
        assert_eq!(run(3), one);
    }
}

#[test]
fn two_phase_matching_equals_the_sequential_algorithm() {
    for matching in [Matching::Reference, Matching::Nearest] {
        let mut r = crate::test_rng::uniform(99u64);
        let p = params(matching);
        let mut fast = BackgroundModel::new(p);
        let first: Vec<P3> = (0..300).map(|_| [r() * 2.0, r() * 2.0, r()]).collect();
        let got = fast.process(&first, 0.0);
        let voxels = voxel_downsample(&first, p.corr_dist);
        let mut slow = (voxels.clone(), vec![p.initial_probability; voxels.len()]);
        if matching == Matching::Reference {
            assert_eq!(got, sequential(&mut slow, &first, 0.0, &p, true));
        }
        assert_eq!(fast.points(), &slow.0[..]);
        for f in 1..12 {
            // A drifting blob (new points each frame) over a noisy static part.
            let mut cloud: Vec<P3> = (0..200).map(|_| [r() * 2.0, r() * 2.0, r()]).collect();
            cloud
                .extend((0..150).map(|_| [2.5 + 0.1 * f as f32 + r() * 0.5, r() * 0.5, r() * 0.5]));
            let dt = 0.2 + 0.3 * r();
            let stamp = fast.last_stamp().unwrap() + dt as f64;
            let dt = (stamp - fast.last_stamp().unwrap()) as f32;
            let got = fast.process(&cloud, stamp);
            let want = sequential(&mut slow, &cloud, dt, &p, false);
            assert_eq!(got, want, "{matching:?} frame {f}");
            assert_eq!(fast.points(), &slow.0[..]);
            assert_eq!(fast.probabilities(), &slow.1[..]);
        }
    }
}

/// A simulated depth-sensor recording: a 160x120 pinhole camera in a 6 x 4 x 2.5 m room with two
/// pieces of furniture and a robot-sized box driving through, 1 cm noise, the floor cut away (what the
/// background stage gets). Frame `f` at 5 Hz.
fn room_frame(f: usize, seed: u64) -> Vec<P3> {
    let mut u = crate::test_rng::uniform(seed.wrapping_add(f as u64 * 7919));
    let mut noise = || (u() - 0.5) * 0.02;
    let robot_x = 1.0 + 0.08 * f as f32;
    let solids: [([f32; 3], [f32; 3]); 3] = [
        ([3.0, 1.2, 0.0], [3.8, 1.9, 0.75]),
        ([4.5, -1.9, 0.0], [5.2, -1.0, 1.8]),
        ([robot_x, -0.4, 0.0], [robot_x + 0.36, -0.04, 0.4]),
    ];
    let (lo, hi) = ([-0.5f32, -2.0, 0.0], [5.5f32, 2.0, 2.5]);
    let o = [0.0f32, 0.0, 1.2];
    let mut out = Vec::new();
    for v in 0..120 {
        for u in 0..160 {
            let d = [1.0f32, (80.0 - u as f32) / 110.0, (60.0 - v as f32) / 110.0];
            // Leaving the room: the nearest wall in the ray's direction.
            let mut t = f32::INFINITY;
            for k in 0..3 {
                if d[k] != 0.0 {
                    let wall = if d[k] > 0.0 { hi[k] } else { lo[k] };
                    t = t.min((wall - o[k]) / d[k]);
                }
            }
            // Hitting a solid first (slabs).
            for (a, b) in &solids {
                let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
                for k in 0..3 {
                    let (p, q) = ((a[k] - o[k]) / d[k], (b[k] - o[k]) / d[k]);
                    t0 = t0.max(p.min(q));
                    t1 = t1.min(p.max(q));
                }
                if t0 <= t1 && t0 < t {
                    t = t0;
                }
            }
            let p = [
                o[0] + t * d[0] + noise(),
                o[1] + t * d[1] + noise(),
                o[2] + t * d[2] + noise(),
            ];
            if p[2] > 0.05 {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn the_scan_matches_the_previous_scan_bit_for_bit() {
    // Phase 1 (`scan`) against the layout it replaced (`scan_old`) on every frame of a simulated
    // recording, for both matchings and 1 to 3 threads: same index and same squared distance for every
    // input point, as the model evolves, with dense tables and (from frame 6) hashed ones. A point
    // exactly as far from two model points (copies of one point) checks the lowest-index rule.
    for matching in [Matching::Reference, Matching::Nearest] {
        let mut m = BackgroundModel::new(params(matching));
        let mut matched = 0usize;
        let mut scratch = [(); 3].map(|_| scan::Scratch::default()); // reused, as the model does
        for f in 0..12 {
            let mut cloud = room_frame(f, 3);
            assert!(
                cloud.len() > crate::par::MIN_PARALLEL,
                "the parallel path runs"
            );
            if f == 1 {
                // Two identical model points from now on, and a point equidistant from both.
                cloud.push([9.0, 9.0, 1.0]);
            }
            if f >= 6 {
                // A point 500 m away: the bounds are then too large for dense tables, and the model
                // is searched through its hashed grid.
                cloud.push([400.0, -300.0, 2.0]);
            }
            if f == 2 {
                m.points.push([9.0, 9.0, 1.0]);
                m.prob.push(0.6);
                cloud.push([9.05, 9.0, 1.0]);
            }
            let mut cells = Vec::new();
            let bounds = m.cells_of(&cloud, &mut cells);
            let r = m.params.corr_dist;
            let old = scan_old::nearest_existing(&m.points, &cloud, &cells, bounds, r);
            for (threads, s) in (1..=3).zip(&mut scratch) {
                let new = crate::par::run_with(threads, || {
                    s.nearest_existing(&m.points, &cloud, &cells, bounds, r)
                        .to_vec()
                });
                assert!(new == old, "{matching:?} frame {f}, {threads} threads");
            }
            matched += old.iter().filter(|&&(j, _)| j != NONE).count();
            if f == 2 {
                let j = old.last().unwrap().0 as usize;
                assert_eq!(m.points[j], [9.0, 9.0, 1.0]);
                assert!(
                    m.points[..j].iter().all(|p| *p != [9.0, 9.0, 1.0]),
                    "lowest index"
                );
            }
            m.process(&cloud, 0.2 * f as f64);
        }
        assert!(
            matched > 100_000,
            "most points find a background point: {matched}"
        );
    }
}

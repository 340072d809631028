//! Tests of [`crate::registration`].

use crate::grid::P3;
use crate::registration::*;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Deterministic test clouds from the crate's SplitMix64 (`ground`).
struct Rng(crate::ground::SplitMix64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.next()
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Standard normal (Box-Muller).
    fn gauss(&mut self) -> f64 {
        let u = self.unit().max(1e-300);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A face of a test scene: its area and a uniform sampler of it.
type Face = (f64, Box<dyn Fn(&mut Rng) -> [f64; 3]>);

/// A room corner as a sensor mounted above the floor sees it: a 3 m x 3 m floor at z = -1.5, walls at
/// x = -1.5 and y = -1.5 up to z = 1, and a 0.8 x 0.6 x 0.6 m box on the floor; points spread by
/// area, with Gaussian noise of `sigma` along every axis.
fn room(n: usize, seed: u64, sigma: f64) -> Vec<P3> {
    let mut r = Rng(crate::ground::SplitMix64(seed));
    // (area, sampler) per face.
    let (bx0, bx1, by0, by1, bz1) = (0.2, 1.0, -0.1, 0.5, -0.9);
    let faces: Vec<Face> = vec![
        (
            9.0,
            Box::new(|r| [r.range(-1.5, 1.5), r.range(-1.5, 1.5), -1.5]),
        ),
        (
            7.5,
            Box::new(|r| [-1.5, r.range(-1.5, 1.5), r.range(-1.5, 1.0)]),
        ),
        (
            7.5,
            Box::new(|r| [r.range(-1.5, 1.5), -1.5, r.range(-1.5, 1.0)]),
        ),
        (
            0.48,
            Box::new(move |r| [r.range(bx0, bx1), r.range(by0, by1), bz1]),
        ),
        (
            0.48,
            Box::new(move |r| [bx0, r.range(by0, by1), r.range(-1.5, bz1)]),
        ),
        (
            0.48,
            Box::new(move |r| [bx1, r.range(by0, by1), r.range(-1.5, bz1)]),
        ),
        (
            0.36,
            Box::new(move |r| [r.range(bx0, bx1), by0, r.range(-1.5, bz1)]),
        ),
        (
            0.36,
            Box::new(move |r| [r.range(bx0, bx1), by1, r.range(-1.5, bz1)]),
        ),
    ];
    let total: f64 = faces.iter().map(|f| f.0).sum();
    (0..n)
        .map(|_| {
            let mut a = r.unit() * total;
            let mut k = 0;
            while k + 1 < faces.len() && a >= faces[k].0 {
                a -= faces[k].0;
                k += 1;
            }
            let p = (faces[k].1)(&mut r);
            [
                (p[0] + sigma * r.gauss()) as f32,
                (p[1] + sigma * r.gauss()) as f32,
                (p[2] + sigma * r.gauss()) as f32,
            ]
        })
        .collect()
}

/// 5 cm translation and 3 degrees about a tilted axis.
fn true_pose() -> Isometry3<f64> {
    let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
    Isometry3::from_parts(
        Translation3::new(0.03, -0.04, 0.0),
        UnitQuaternion::from_axis_angle(&axis, 3f64.to_radians()),
    )
}

fn apply(t: &Isometry3<f64>, pts: &[P3]) -> Vec<P3> {
    pts.iter().map(|p| to_p3(&transform_point(t, p))).collect()
}

/// (translation error in m, rotation error in degrees) of `est` against `truth`.
fn error(est: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let e = est.inverse() * truth;
    (e.translation.vector.norm(), e.rotation.angle().to_degrees())
}

/// Target: the room; source: an independent sample of it in a frame moved by the true pose, so that
/// `true_pose() * source ≈ target`.
fn scene() -> (Vec<P3>, Vec<P3>) {
    let target = room(6000, 1, 0.003);
    let source = apply(&true_pose().inverse(), &room(6000, 2, 0.003));
    (source, target)
}

fn params(method: Method) -> RegistrationParams {
    RegistrationParams {
        method,
        ..RegistrationParams::default()
    }
}

fn check_recovers(method: Method) {
    let (source, target) = scene();
    let res = register(&source, &target, &Isometry3::identity(), &params(method)).unwrap();
    let (dt, da) = error(&res.transform, &true_pose());
    eprintln!(
        "{method:?}: dt {:.2} mm, da {:.4} deg, {} iterations, converged {}, fitness {:.3}, rmse {:.4}",
        dt * 1e3,
        da,
        res.iterations,
        res.converged,
        res.fitness,
        res.rmse
    );
    assert!(dt < 0.005, "translation error {dt}");
    assert!(da < 0.1, "rotation error {da} deg");
    assert!(res.fitness > 0.9, "fitness {}", res.fitness);
    assert!(res.converged);
    assert!(res.iterations >= 2 && res.iterations < 100);
    assert!(res.rmse > 0.0 && res.rmse < 0.05);
    assert!(res.n_correspondences > 0);
}

#[test]
fn point_to_plane_recovers_a_known_pose() {
    check_recovers(Method::PointToPlane);
}

#[test]
fn gicp_recovers_a_known_pose() {
    check_recovers(Method::Gicp);
}

/// The scene registered from identity when the true pose is `tr` metres (along (0.6, -0.8, 0)) and
/// `deg` degrees about (1, 2, 3) away from it.
fn from_offset(tr: f64, deg: f64, p: &RegistrationParams) -> (Isometry3<f64>, RegistrationResult) {
    let target = room(6000, 1, 0.003);
    let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
    let truth = Isometry3::from_parts(
        Translation3::from(Vector3::new(0.6, -0.8, 0.0) * tr),
        UnitQuaternion::from_axis_angle(&axis, deg.to_radians()),
    );
    let source = apply(&truth.inverse(), &room(6000, 2, 0.003));
    (
        truth,
        register(&source, &target, &Isometry3::identity(), p).unwrap(),
    )
}

#[test]
fn larger_initial_errors_are_recovered() {
    for method in [Method::PointToPlane, Method::Gicp] {
        for (tr, deg) in [(0.2, 5.0), (0.1, 10.0)] {
            let (truth, res) = from_offset(tr, deg, &params(method));
            let (dt, da) = error(&res.transform, &truth);
            assert!(dt < 0.005 && da < 0.1, "{method:?} {tr} {deg}: {dt} {da}");
            assert!(res.converged && res.iterations < 20, "{res:?}");
        }
    }
}

#[test]
fn a_limit_cycle_counts_as_converged() {
    // From 0.2 m / 5 degrees point-to-plane ends flipping between two sets of pairs with steps of
    // 2.5e-5 rad: above these epsilons, yet no further progress is possible.
    let p = RegistrationParams {
        rotation_epsilon: 1e-6,
        translation_epsilon: 1e-6,
        ..params(Method::PointToPlane)
    };
    let (truth, res) = from_offset(0.2, 5.0, &p);
    let (dt, da) = error(&res.transform, &truth);
    assert!(dt < 0.005 && da < 0.1, "{dt} {da}");
    assert!(res.converged && res.iterations < 20, "{res:?}");
}

#[test]
fn floor_wall_and_box_are_enough_floor_and_wall_are_not() {
    let full = room(8000, 11, 0.003);
    // Without the second wall the box alone pins the motion along the first wall.
    let with_box: Vec<P3> = full.iter().copied().filter(|q| q[1] > -1.45).collect();
    let without: Vec<P3> = with_box.iter().copied().filter(|q| q[0] < 0.1).collect();
    for method in [Method::PointToPlane, Method::Gicp] {
        let p = params(method);
        let src = apply(&true_pose().inverse(), &with_box);
        let res = register(&src, &with_box, &Isometry3::identity(), &p).unwrap();
        let (dt, da) = error(&res.transform, &true_pose());
        assert!(dt < 0.005 && da < 0.1, "{method:?}: {dt} {da}");
        let src = apply(&true_pose().inverse(), &without);
        assert!(register(&src, &without, &Isometry3::identity(), &p).is_none());
    }
}

#[test]
fn identical_clouds_stay_put() {
    let target = room(4000, 3, 0.002);
    for method in [Method::PointToPlane, Method::Gicp] {
        let res = register(&target, &target, &Isometry3::identity(), &params(method)).unwrap();
        let (dt, da) = error(&res.transform, &Isometry3::identity());
        assert!(dt < 1e-4 && da < 1e-3, "{method:?}: {dt} {da}");
        assert!(res.converged && res.iterations <= 3, "{method:?}: {res:?}");
        assert!(res.fitness == 1.0 && res.rmse < 1e-6);
    }
}

#[test]
fn an_initial_guess_far_from_the_scene_origin_works_too() {
    // The same problem with both clouds 50 m away from the origin: the centroid parametrisation keeps
    // the normal equations well-conditioned.
    let (source, target) = scene();
    let shift = Isometry3::translation(50.0, -30.0, 5.0);
    let target = apply(&shift, &target);
    let truth = shift * true_pose();
    let initial = shift;
    let res = register(&source, &target, &initial, &params(Method::PointToPlane)).unwrap();
    let (dt, da) = error(&res.transform, &truth);
    assert!(dt < 0.005 && da < 0.1, "{dt} {da}");
}

#[test]
fn no_downsampling_and_outliers() {
    let (mut source, target) = scene();
    // 5% of the source is clutter the target never saw (a person walking through).
    let mut r = Rng(crate::ground::SplitMix64(9));
    for _ in 0..300 {
        source.push([
            r.range(-0.5, 0.5) as f32,
            r.range(-0.5, 0.5) as f32,
            r.range(-1.4, 0.3) as f32,
        ]);
    }
    let p = RegistrationParams {
        voxel: 0.0,
        ..params(Method::PointToPlane)
    };
    let res = register(&source, &target, &Isometry3::identity(), &p).unwrap();
    let (dt, da) = error(&res.transform, &true_pose());
    assert!(dt < 0.005 && da < 0.1, "{dt} {da}");
    assert!(res.fitness > 0.9);
}

#[test]
fn iteration_limit_is_reported() {
    let (source, target) = scene();
    let p = RegistrationParams {
        max_iterations: 2,
        ..params(Method::PointToPlane)
    };
    let res = register(&source, &target, &Isometry3::identity(), &p).unwrap();
    assert_eq!(res.iterations, 2);
    assert!(!res.converged);
    let p0 = RegistrationParams {
        max_iterations: 0,
        ..p
    };
    let res0 = register(&source, &target, &Isometry3::identity(), &p0).unwrap();
    assert_eq!((res0.iterations, res0.converged), (0, false));
    assert_eq!(res0.transform, Isometry3::identity());
}

#[test]
fn degenerate_inputs_return_none() {
    let id = Isometry3::identity();
    for method in [Method::PointToPlane, Method::Gicp] {
        let p = params(method);
        let (source, target) = scene();
        assert!(register(&[], &[], &id, &p).is_none());
        assert!(register(&source, &[], &id, &p).is_none());
        assert!(register(&[], &target, &id, &p).is_none());
        let two = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]];
        assert!(register(&two, &two, &id, &p).is_none());
        assert!(register(&two, &target, &id, &p).is_none());
        // A single plane constrains only 3 of the 6 motions.
        let floor: Vec<P3> = room(20000, 4, 0.003)
            .into_iter()
            .filter(|q| q[2] < -1.45 && q[0] > -1.4 && q[1] > -1.4 && q[0] < 0.1)
            .collect();
        assert!(floor.len() > 1000);
        let moved = apply(&true_pose(), &floor);
        assert!(register(&floor, &moved, &id, &p).is_none(), "{method:?}");
        // A line, and points all in one spot.
        let line: Vec<P3> = (0..200).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
        assert!(register(&line, &line, &id, &p).is_none());
        let spot = vec![[1.0f32, 2.0, 3.0]; 100];
        assert!(register(&spot, &spot, &id, &p).is_none());
        // Clouds too far apart for any correspondence.
        let far = Isometry3::translation(10.0, 0.0, 0.0);
        assert!(register(&source, &target, &far, &p).is_none());
    }
}

#[test]
fn bad_parameters_and_points_do_not_panic() {
    let (mut source, target) = scene();
    let id = Isometry3::identity();
    let base = params(Method::PointToPlane);
    for bad in [
        RegistrationParams {
            voxel: -1.0,
            ..base
        },
        RegistrationParams {
            voxel: f32::NAN,
            ..base
        },
        RegistrationParams {
            max_correspondence: 0.0,
            ..base
        },
        RegistrationParams {
            normal_radius: f32::INFINITY,
            ..base
        },
        RegistrationParams {
            rotation_epsilon: f64::NAN,
            ..base
        },
    ] {
        assert!(register(&source, &target, &id, &bad).is_none());
    }
    let nan_pose = Isometry3::translation(f64::NAN, 0.0, 0.0);
    assert!(register(&source, &target, &nan_pose, &base).is_none());
    // Non-finite points are ignored, huge ones do not break anything.
    source.push([f32::NAN, 0.0, 0.0]);
    source.push([f32::INFINITY, 1.0, 2.0]);
    source.push([1e30, -1e30, 1e30]);
    let res = register(&source, &target, &id, &base).unwrap();
    let (dt, da) = error(&res.transform, &true_pose());
    assert!(dt < 0.005 && da < 0.1, "{dt} {da}");
}

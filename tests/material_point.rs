//! Material-point tests of the hypoelastic J2 model against closed-form solutions.

use glam::{DMat3, DVec3};
use slrkpm::material::*;

/// Aluminium of the Taylor bar (power-law hardening of Chen, Hillman & Chi 2017, eq. 138).
fn aluminium() -> Material {
    Material {
        density: 2700.0,
        youngs_modulus: 78.2e9,
        poisson_ratio: 0.3,
        yield_stress: 0.29e9,
        hardening: Hardening::Power { a: 125.0, n: 0.1 },
        strain_rate: None,
        thermal: None,
        equation_of_state: EquationOfState::Linear,
        damage: None,
    }
}

fn with_hardening(hardening: Hardening) -> Material {
    Material {
        hardening,
        ..aluminium()
    }
}

fn all_laws() -> [Material; 3] {
    [
        aluminium(),
        with_hardening(Hardening::Linear { modulus: 2.0e9 }),
        with_hardening(Hardening::Perfect),
    ]
}

/// [`Material::update_stress`] with the equivalent plastic strain as a plain number.
fn update(m: &Material, stress: &mut DMat3, eps_p: &mut f64, l: DMat3, dt: f64) -> StressUpdate {
    let mut state = MaterialState {
        eps_p: *eps_p,
        ..MaterialState::default()
    };
    let result = m
        .update_stress(stress, &mut state, l, dt)
        .expect("the return map converges");
    *eps_p = state.eps_p;
    result
}

/// Frobenius norm `sqrt(a:a)`.
fn norm(a: &DMat3) -> f64 {
    (a.x_axis.length_squared() + a.y_axis.length_squared() + a.z_axis.length_squared()).sqrt()
}

/// Deterministic pseudo-random numbers in [-1, 1) (64-bit LCG, Knuth's MMIX constants).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn mat(&mut self) -> DMat3 {
        DMat3::from_cols(
            DVec3::new(self.next(), self.next(), self.next()),
            DVec3::new(self.next(), self.next(), self.next()),
            DVec3::new(self.next(), self.next(), self.next()),
        )
    }
    fn sym(&mut self) -> DMat3 {
        let m = self.mat();
        0.5 * (m + m.transpose())
    }
}

/// Drive a uniaxial-stress path (axial stretching rate `d1`, lateral rate solved each step so
/// that `sigma_22 = sigma_33 = 0`) and check it against the hardening law.
fn uniaxial_stress_path(mat: &Material) {
    let dt = 1e-7;
    let d1 = 1.0e3;
    let steps = 3000;
    let e = mat.youngs_modulus;
    let nu = mat.poisson_ratio;
    let mut stress = DMat3::ZERO;
    let mut eps_p = 0.0;
    let mut eps_axial = 0.0;
    let mut checked = 0;
    for step in 0..steps {
        let lateral_stress = |d2: f64| {
            let mut s = stress;
            let mut ep = eps_p;
            let l = DMat3::from_diagonal(DVec3::new(d1, d2, d2));
            let upd = update(mat, &mut s, &mut ep, l, dt);
            (s, ep, upd)
        };
        // Secant iteration on the lateral rate, started from the elastic and the
        // incompressible guesses.
        let mut x0 = -nu * d1;
        let mut x1 = -0.5 * d1;
        let mut f0 = lateral_stress(x0).0.y_axis.y;
        let mut f1 = lateral_stress(x1).0.y_axis.y;
        for _ in 0..100 {
            if f1.abs() <= 1e-9 * mat.yield_stress || f1 == f0 {
                break;
            }
            let x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
            x0 = x1;
            f0 = f1;
            x1 = x2;
            f1 = lateral_stress(x1).0.y_axis.y;
        }
        assert!(f1.abs() <= 1e-9 * mat.yield_stress, "lateral stress {f1}");
        let (s, ep, upd) = lateral_stress(x1);
        assert!(upd.delta_eps_p >= 0.0);
        stress = s;
        eps_p = ep;
        eps_axial += d1 * dt;
        assert!((stress.z_axis.z).abs() <= 1e-9 * mat.yield_stress);

        let sigma = stress.x_axis.x;
        if eps_p > 0.0 && step % 50 == 0 {
            let k = mat.flow_stress(eps_p);
            assert!(
                ((sigma - k) / k).abs() <= 1e-6,
                "step {step}: sigma_11 = {sigma}, K(ep) = {k}"
            );
            checked += 1;
        }
        // Additive split of the logarithmic axial strain: eps = sigma/E + ep.
        let split = sigma / e + eps_p;
        assert!(
            (split - eps_axial).abs() <= 1e-6 * eps_axial,
            "step {step}: sigma/E + ep = {split}, eps = {eps_axial}"
        );
    }
    assert!(checked > 50, "only {checked} plastic checkpoints");
    assert!(eps_p > 0.25, "final plastic strain {eps_p}");
}

/// Uniaxial stress with power-law hardening (Taylor-bar aluminium): sigma_11 = K(ep) to 1e-6
/// relative and eps_11 = sigma_11/E + ep to 1e-6 relative; the lateral stresses are driven
/// to 1e-9 sigma_Y, far below that tolerance.
#[test]
fn uniaxial_stress_follows_power_law() {
    uniaxial_stress_path(&aluminium());
}

/// Uniaxial stress with linear hardening: sigma_11 = sigma_Y + H ep to 1e-6 relative and
/// eps_11 = sigma_11/E + ep to 1e-6 relative (lateral stresses driven to 1e-9 sigma_Y).
#[test]
fn uniaxial_stress_follows_linear_law() {
    uniaxial_stress_path(&with_hardening(Hardening::Linear { modulus: 2.0e9 }));
}

/// After every plastic return the state lies on the yield surface, q == K(ep) to 1e-10
/// relative (the return converges to |f| <= 1e-12 sigma_Y; the margin covers the round-off
/// of re-deriving q from the stored stress), and elastic steps stay inside it; random
/// velocity gradients with step strains from 1e-5 to 1, for all three laws.
#[test]
fn return_lands_on_yield_surface() {
    let mut rng = Lcg(0x5eed);
    for mat in all_laws() {
        let mut plastic_steps = 0;
        for _path in 0..20 {
            let mut stress = DMat3::ZERO;
            let mut eps_p = 0.0;
            for _ in 0..50 {
                let magnitude = 10f64.powf(-5.0 + 5.0 * (0.5 + 0.5 * rng.next()));
                let dt = 1e-6;
                let l = rng.mat() * (magnitude / dt);
                let ep_old = eps_p;
                let upd = update(&mat, &mut stress, &mut eps_p, l, dt);
                let q = von_mises(&stress);
                let k = mat.flow_stress(eps_p);
                assert!(upd.delta_eps_p >= 0.0);
                assert_eq!(eps_p, ep_old + upd.delta_eps_p);
                if upd.delta_eps_p > 0.0 {
                    plastic_steps += 1;
                    assert!(((q - k) / k).abs() <= 1e-10, "q = {q}, K = {k}");
                    let work = k * upd.delta_eps_p;
                    assert!((upd.plastic_work_density - work).abs() <= 1e-14 * work);
                } else {
                    assert!(
                        q <= k * (1.0 + 1e-12),
                        "elastic step outside: q = {q}, K = {k}"
                    );
                    assert_eq!(upd.plastic_work_density, 0.0);
                }
            }
        }
        assert!(plastic_steps > 200, "only {plastic_steps} plastic steps");
    }
}

/// The return-mapping Newton iteration converges for a huge single increment from ep = 0 on
/// the power law (K' is largest there): q == K(ep) to 1e-10 relative, and the
/// strain increment splits as 3G dep = q_trial - K (checked to 1e-10 relative).
#[test]
fn huge_increment_power_law() {
    let mat = aluminium();
    for strain in [1e-2, 1e-1, 1.0, 10.0] {
        let mut stress = DMat3::ZERO;
        let mut eps_p = 0.0;
        let dt = 1.0;
        let l = DMat3::from_cols(
            DVec3::new(strain, 0.3 * strain, 0.0),
            DVec3::new(0.0, -0.5 * strain, 0.0),
            DVec3::new(0.0, 0.0, -0.5 * strain),
        );
        let d = 0.5 * (l + l.transpose());
        let upd = update(&mat, &mut stress, &mut eps_p, l, dt);
        assert!(upd.delta_eps_p > 0.0);
        let k = mat.flow_stress(eps_p);
        let q = von_mises(&stress);
        assert!(
            ((q - k) / k).abs() <= 1e-10,
            "strain {strain}: q = {q}, K = {k}, ep = {eps_p}"
        );
        let g = mat.shear_modulus();
        let d_dev =
            d - DMat3::from_diagonal(DVec3::splat((d.x_axis.x + d.y_axis.y + d.z_axis.z) / 3.0));
        let q_trial = 2.0 * g * (1.5f64).sqrt() * norm(&d_dev) * dt;
        let lhs = 3.0 * g * upd.delta_eps_p;
        assert!(((lhs - (q_trial - k)) / q_trial).abs() <= 1e-10);
    }
}

/// A rigid rotation (l = W skew) of a stressed point leaves von Mises stress, pressure,
/// s:s and eps_p unchanged to 1e-10 relative, for 10 000 small steps (total 20 rad about a
/// tilted axis) and for single steps with rotation angles up to ~3 rad; 1e-10 is far above
/// the ~1e-16-per-step round-off of the exactly orthogonal Hughes–Winget rotation.
#[test]
fn rigid_rotation_preserves_invariants() {
    let mat = aluminium();
    let mut rng = Lcg(42);
    let axis = DVec3::new(1.0, 2.0, -0.5).normalize();
    let skew = |w: DVec3| {
        DMat3::from_cols(
            DVec3::new(0.0, w.z, -w.y),
            DVec3::new(-w.z, 0.0, w.x),
            DVec3::new(w.y, -w.x, 0.0),
        )
    };
    for _ in 0..5 {
        let mut stress = 0.1e9 * rng.sym() + DMat3::from_diagonal(DVec3::splat(-0.3e9));
        let mut eps_p = 0.05;
        assert!(von_mises(&stress) < mat.flow_stress(eps_p));
        let q0 = von_mises(&stress);
        let p0 = pressure(&stress);

        let dt = 1e-6;
        let omega = 2.0e3;
        let w = skew(axis * omega);
        for _ in 0..10_000 {
            let upd = update(&mat, &mut stress, &mut eps_p, w, dt);
            assert_eq!(upd.delta_eps_p, 0.0);
        }
        assert!(((von_mises(&stress) - q0) / q0).abs() <= 1e-10);
        assert!(((pressure(&stress) - p0) / p0).abs() <= 1e-10);
        assert_eq!(eps_p, 0.05);

        for angle_rate in [0.5, 2.0, 7.0, 50.0] {
            let mut s = stress;
            let upd = update(&mat, &mut s, &mut eps_p, skew(axis * angle_rate), 1.0);
            assert_eq!(upd.delta_eps_p, 0.0);
            assert!(((von_mises(&s) - q0) / q0).abs() <= 1e-10);
            assert!(((pressure(&s) - p0) / p0).abs() <= 1e-10);
            assert!(
                norm(&(s - stress)) > 1e-3 * norm(&stress),
                "stress did not rotate"
            );
        }
    }
}

/// The closed-form Hughes–Winget rotation equals (I - dt/2 W)^-1 (I + dt/2 W) built with a
/// matrix inverse and is orthogonal with det 1, to 1e-13 (round-off of the inverse).
#[test]
fn hughes_winget_rotation_is_cayley_transform() {
    let mut rng = Lcg(7);
    for scale in [1e-3, 0.1, 1.0, 10.0] {
        let m = rng.mat();
        let w = scale * 0.5 * (m - m.transpose());
        let dt = 0.7;
        let r = hughes_winget_rotation(w, dt);
        let reference =
            (DMat3::IDENTITY - 0.5 * dt * w).inverse() * (DMat3::IDENTITY + 0.5 * dt * w);
        assert!(norm(&(r - reference)) <= 1e-13);
        assert!(norm(&(r * r.transpose() - DMat3::IDENTITY)) <= 1e-14);
        assert!((r.determinant() - 1.0).abs() <= 1e-14);
    }
}

/// An elastic increment from zero stress gives sigma = lambda tr(eps) I + 2 G eps exactly
/// (1e-12 relative: only a handful of floating-point operations separate the two), even
/// when l carries a spin (rotating the zero stress is a no-op).
#[test]
fn elastic_increment_is_hooke() {
    let mat = aluminium();
    let mut rng = Lcg(3);
    let g = mat.shear_modulus();
    let lambda = mat.lame_lambda();
    assert!((lambda - mat.youngs_modulus * 0.3 / (1.3 * 0.4)).abs() <= 1e-12 * lambda);
    for _ in 0..20 {
        let eps = 1e-4 * rng.sym();
        let spin = 1e-4 * rng.mat();
        let dt = 1e-6;
        let l = (eps + 0.5 * (spin - spin.transpose())) / dt;
        let mut stress = DMat3::ZERO;
        let mut eps_p = 0.0;
        let upd = update(&mat, &mut stress, &mut eps_p, l, dt);
        assert_eq!(upd, StressUpdate::default());
        let tr = eps.x_axis.x + eps.y_axis.y + eps.z_axis.z;
        let hooke = DMat3::from_diagonal(DVec3::splat(lambda * tr)) + 2.0 * g * eps;
        assert!(norm(&(stress - hooke)) <= 1e-12 * norm(&hooke));
    }
}

/// elastic_energy_density equals 1/2 sigma:eps for a uniaxial elastic strain (and for a
/// general one) to 1e-12 relative (round-off only), and the moduli/wave speed match the
/// textbook forms E(1-nu)/((1+nu)(1-2nu)) to 1e-12.
#[test]
fn elastic_energy_matches_half_sigma_eps() {
    let mat = aluminium();
    let g = mat.shear_modulus();
    let lambda = mat.lame_lambda();
    let hooke = |eps: DMat3| {
        DMat3::from_diagonal(DVec3::splat(
            lambda * (eps.x_axis.x + eps.y_axis.y + eps.z_axis.z),
        )) + 2.0 * g * eps
    };
    let half_work = |sigma: DMat3, eps: DMat3| {
        0.5 * (sigma.x_axis.dot(eps.x_axis)
            + sigma.y_axis.dot(eps.y_axis)
            + sigma.z_axis.dot(eps.z_axis))
    };
    let uniaxial = DMat3::from_diagonal(DVec3::new(2e-3, 0.0, 0.0));
    let sigma = hooke(uniaxial);
    let expected = half_work(sigma, uniaxial);
    assert!(((mat.elasticity().energy_density(&sigma) - expected) / expected).abs() <= 1e-12);
    assert!(((expected - 0.5 * (lambda + 2.0 * g) * 4e-6) / expected).abs() <= 1e-12);

    let mut rng = Lcg(11);
    for _ in 0..10 {
        let eps = 1e-3 * rng.sym();
        let sigma = hooke(eps);
        let expected = half_work(sigma, eps);
        assert!(((mat.elasticity().energy_density(&sigma) - expected) / expected).abs() <= 1e-12);
    }

    let (e, nu, rho) = (mat.youngs_modulus, mat.poisson_ratio, mat.density);
    let m = e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
    assert!(((mat.wave_speed(rho) - (m / rho).sqrt()) / (m / rho).sqrt()).abs() <= 1e-12);
    assert!(((mat.bulk_modulus() - e / 1.2) / (e / 1.2)).abs() <= 1e-12);
    assert!(((g - e / 2.6) / (e / 2.6)).abs() <= 1e-12);
}

/// Flow stress and its derivative against the closed forms of each law (1e-14 relative,
/// round-off), including eq. 138 of Chen et al. (2017) at ep = 0.1: 0.29e9 * 13.5^0.1.
#[test]
fn flow_stress_closed_forms() {
    let al = aluminium();
    let k = al.flow_stress(0.1);
    let expected = 0.29e9 * 13.5f64.powf(0.1);
    assert!(((k - expected) / expected).abs() <= 1e-14);
    let h = 1e-7;
    let fd = (al.flow_stress(0.1 + h) - al.flow_stress(0.1 - h)) / (2.0 * h);
    assert!(((al.hardening_modulus(0.1) - fd) / fd).abs() <= 1e-6);
    let lin = with_hardening(Hardening::Linear { modulus: 2.0e9 });
    assert_eq!(lin.flow_stress(0.5), 0.29e9 + 1.0e9);
    assert_eq!(with_hardening(Hardening::Perfect).flow_stress(3.0), 0.29e9);
    assert_eq!(pressure(&DMat3::from_diagonal(DVec3::splat(-2.0))), 2.0);
    assert_eq!(
        von_mises(&DMat3::from_diagonal(DVec3::new(3.0, 0.0, 0.0))),
        3.0
    );
}

/// Below yield the stress points give exactly the linear form's stabilisation stress: for
/// random rates of deformation `D`, node spins `W` and symmetric stabilisation gradients
/// `D^s_k` over 500 steps, `(sigma_{+k} - sigma_{-k}) / (2 r)` equals the elastic rate form
/// `sigma^s_k <- R sigma^s_k R^T + dt C : D^s_k` (Hughes–Winget `R` of the node's spin,
/// NSNI's and MSNNI's bilinear form, Chen et al. 2017, eqs. 57–64) to 1e-9 of its
/// size: the two differ only by the round-off of the difference of two stresses `2 r`
/// apart. The rates keep every point inside the yield surface.
#[test]
fn stress_points_reproduce_the_elastic_stabilisation_stress() {
    use slrkpm::integration::stress_points::{advance, NodeStressPoints};
    let m = aluminium();
    let mut rng = Lcg(7);
    let dt = 1e-8;
    let reach = 1e-4;
    // 500 steps of this rate stay below 0.3 of the yield strain.
    let rate = 0.3 * m.yield_stress / (2.0 * m.shear_modulus()) / (500.0 * dt) / 3.0;
    let mut points = NodeStressPoints::default();
    let mut linear = [DMat3::ZERO; 3];
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let d = rng.sym() * rate;
        let w = {
            let a = rng.mat() * rate;
            0.5 * (a - a.transpose())
        };
        let ds = [rng.sym(), rng.sym(), rng.sym()].map(|a| a * (0.3 * rate / reach));
        let stabilisation = advance(&m, &mut points, d + w, ds, reach, dt).expect("converges");
        for ((lin, dk), s) in linear.iter_mut().zip(ds).zip(stabilisation) {
            *lin = m.elastic_update(lin, w, dk, dt);
            worst = worst.max(norm(&(s - *lin)) / norm(lin));
        }
    }
    assert!(
        points.iter().flatten().all(|p| p.state.eps_p == 0.0),
        "a point yielded"
    );
    println!("worst relative difference {worst:.2e}");
    assert!(worst <= 1e-9, "{worst:e}");
}

/// In a smooth plastic flow the stress points do second-order work: a perfectly plastic
/// point driven by the velocity gradient of `v = a (x z, y z, -z^2)` at `(r_0, 0, z_0)`,
/// whose rate of deformation changes direction over the length `z_0`, with stress points
/// at reach `r` along the field's own gradients (`L^s_k = dL/dx_k`), to a plastic strain of
/// 0.2. The work on the stabilisation stresses, `sum_k r^2 sigma^s_k : D^s_k dt` per unit
/// volume (NSNI's weight `M_k = V r^2`), against the plastic work: measured 0.057 % at
/// `r / z_0 = 0.05` and 0.228 % at 0.1, a factor 4.01 for twice the reach. Checked: the
/// factor within 3.5 to 4.5 (second order), and below 0.5 % at 0.1. A stabilisation stress
/// linearised with the node's tangent and held to the flow stress instead does 1.7 % and
/// 6.2 % (docs/decisions.md).
#[test]
fn stress_points_dissipate_at_second_order_in_a_smooth_plastic_flow() {
    use slrkpm::integration::stress_points::{advance, NodeStressPoints};
    let m = with_hardening(Hardening::Perfect);
    let a = 1.0e6;
    let (r0, z0) = (1e-3, 1e-3);
    let gradient = |x: f64, y: f64, z: f64| {
        DMat3::from_cols(
            DVec3::new(a * z, 0.0, 0.0),
            DVec3::new(0.0, a * z, 0.0),
            DVec3::new(a * x, a * y, -2.0 * a * z),
        )
    };
    let l = gradient(r0, 0.0, z0);
    let origin = gradient(0.0, 0.0, 0.0);
    let ls = [
        gradient(1.0, 0.0, 0.0) - origin,
        gradient(0.0, 1.0, 0.0) - origin,
        gradient(0.0, 0.0, 1.0) - origin,
    ];
    let work_ratio = |reach_over_z0: f64| {
        let reach = reach_over_z0 * z0;
        let dt = 1e-9;
        let (mut stress, mut eps_p) = (DMat3::ZERO, 0.0);
        let mut points = NodeStressPoints::default();
        let mut old = [DMat3::ZERO; 3];
        let (mut stabilisation, mut plastic) = (0.0, 0.0);
        while eps_p < 0.2 {
            plastic += update(&m, &mut stress, &mut eps_p, l, dt).plastic_work_density;
            let new = advance(&m, &mut points, l, ls, reach, dt).expect("converges");
            for ((n, o), lk) in new.iter().zip(old).zip(ls) {
                let dk = 0.5 * (lk + lk.transpose());
                let mid = 0.5 * (*n + o);
                stabilisation +=
                    reach * reach * dt * (0..3).map(|c| mid.col(c).dot(dk.col(c))).sum::<f64>();
            }
            old = new;
        }
        stabilisation / plastic
    };
    let (near, far) = (work_ratio(0.05), work_ratio(0.1));
    println!(
        "stabilisation work / plastic work: {:.4} % at r/z0 = 0.05, {:.4} % at 0.1, factor {:.3}",
        100.0 * near,
        100.0 * far,
        far / near
    );
    assert!((3.5..=4.5).contains(&(far / near)), "factor {}", far / near);
    assert!(far <= 5e-3, "{far:e}");
}

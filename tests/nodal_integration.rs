//! Rung 2 of the verification ladder (DESIGN.md §4): the nodal-integration operators.
//!
//! - Every scheme's trial gradients reproduce linear velocity fields exactly: for
//!   `v = A x + c` every node, boundary nodes included, sees `A` (the RK functions reproduce
//!   linear fields; SNNI's central difference of a reproduced linear field is exact; the
//!   implicit gradients reproduce quadratic fields).
//! - The divergence constraint of Chen et al. (2013), `sum_L grad^Psi_I(x_L) V_L =
//!   sum_B Psi_I(x_B) n_B A_B`, holds to round-off for the VC schemes' test gradients and
//!   visibly fails for the same schemes' uncorrected gradients on a jittered cloud.
//! - The linear patch test: a linear velocity field gives a uniform stress and, for the VC
//!   schemes, zero internal force at every node whose support misses the boundary.
//! - Stabilisation: a two-spacing (checkerboard) displacement, which DNI and SNNI barely
//!   see, carries strain energy under NSNI and MSNNI.

use glam::{DMat3, DVec3};
use slrkpm::integration::nodal_strain_energies;
use slrkpm::scenario::{parse_str, IntegrationKind, UnresolvedBasis};
use slrkpm::solver::Simulation;

const ALL: [IntegrationKind; 7] = [
    IntegrationKind::Dni,
    IntegrationKind::Snni,
    IntegrationKind::Nsni,
    IntegrationKind::Msnni,
    IntegrationKind::VcSnni,
    IntegrationKind::VcNsni,
    IntegrationKind::VcMsnni,
];

const VC: [IntegrationKind; 3] = [
    IntegrationKind::VcSnni,
    IntegrationKind::VcNsni,
    IntegrationKind::VcMsnni,
];

/// The box of the gradient and divergence checks (mm).
const SMALL: DVec3 = DVec3::new(10.0, 8.0, 6.0);

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// A box of `size` mm with nodes at 1 mm, each moved by up to ±`jitter` spacing.
fn jittered_box(integration: IntegrationKind, size: DVec3, jitter: f64) -> Simulation {
    let max = size * 1e-3;
    let text = format!(
        r#"Scenario(
            name: "patch", end_time: 1e-6, cfl: 0.5, output_interval: 1e-6,
            discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: {:?}),
            bodies: [(name: "block", shape: Box(min: (0.0, 0.0, 0.0), max: ({}, {}, {})),
                      spacing: 0.001,
                      material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                                 yield_stress: 3e8, hardening: Perfect))],
        )"#,
        integration, max.x, max.y, max.z
    );
    let mut sim = Simulation::new(&parse_str(&text, "patch", &[]).expect("valid"));
    let mut seed = 5;
    for x in &mut sim.particles.position {
        *x += (DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) - 0.5)
            * (2.0 * jitter * 1e-3);
    }
    sim.rebuild_neighbours();
    sim.build_shape_functions(UnresolvedBasis::Refuse)
        .expect("shape functions build");
    sim
}

fn max_abs(m: DMat3) -> f64 {
    m.to_cols_array().iter().fold(0.0f64, |a, e| a.max(e.abs()))
}

/// `L_L = sum_I v_I (x) grad^Psi_I(x_L)` equals `A` at every node to 1e-10 relative.
#[test]
fn linear_velocity_gives_uniform_velocity_gradient() {
    let a = DMat3::from_cols(
        DVec3::new(1.0, -0.3, 0.2),
        DVec3::new(0.5, -2.0, 0.1),
        DVec3::new(-0.7, 0.4, 0.9),
    );
    let c = DVec3::new(3.0, -1.0, 2.0);
    for integration in ALL {
        let sim = jittered_box(integration, SMALL, 0.2);
        let (list, op) = (sim.neighbours(), sim.operator());
        let v: Vec<DVec3> = sim.particles.position.iter().map(|x| a * *x + c).collect();
        let mut worst: f64 = 0.0;
        for node in 0..sim.nodes() {
            let l = slrkpm::integration::row_gradient(
                list.row(node),
                &op.trial[list.row_range(node)],
                &v,
            );
            worst = worst.max(max_abs(l - a) / max_abs(a));
        }
        println!("{integration:?}: worst |L - A| / |A| = {worst:.2e}");
        assert!(worst <= 1e-10, "{integration:?}: {worst:e}");
    }
}

/// Per node, `|sum_L g_I(x_L) V_L - b_I|` relative to `sum_L |g_I(x_L)| V_L`, worst over the
/// nodes, for the gradients `g` aligned with the rows.
fn divergence_residual(sim: &Simulation, gradients: &[DVec3]) -> f64 {
    let (list, op) = (sim.neighbours(), sim.operator());
    let n = sim.nodes();
    let mut sum = vec![DVec3::ZERO; n];
    let mut scale = vec![0.0; n];
    for node in 0..n {
        let v = sim.particles.volume[node];
        for (&i, g) in list.row(node).iter().zip(&gradients[list.row_range(node)]) {
            sum[i as usize] += *g * v;
            scale[i as usize] += g.length() * v;
        }
    }
    (0..n)
        .map(|i| (sum[i] - op.boundary_integral[i]).length() / scale[i])
        .fold(0.0, f64::max)
}

#[test]
fn divergence_constraint_holds_for_vc_schemes_only() {
    for integration in VC {
        let sim = jittered_box(integration, SMALL, 0.2);
        let corrected = divergence_residual(&sim, &sim.operator().test);
        let uncorrected = divergence_residual(&sim, &sim.operator().trial);
        println!(
            "{integration:?}: divergence residual corrected {corrected:.2e}, \
             uncorrected ({:?}) {uncorrected:.2e}",
            integration.base()
        );
        assert!(corrected <= 1e-10, "{integration:?}: {corrected:e}");
        assert!(uncorrected >= 1e-3, "{integration:?}: {uncorrected:e}");
    }
}

/// One step of a linear velocity field: the stress is uniform, and the VC schemes' internal
/// force vanishes at every node `I` with `b_I = 0` (support clear of the boundary points)
/// to 1e-9 of `|sigma| sum_L |B_I(x_L)| V_L`; the uncorrected schemes' does not.
#[test]
fn linear_patch_test() {
    let a = DMat3::from_cols(
        DVec3::new(1.0, -0.3, 0.2),
        DVec3::new(0.5, -2.0, 0.1),
        DVec3::new(-0.7, 0.4, 0.9),
    ) * 10.0;
    for integration in VC {
        let mut sim = jittered_box(integration, DVec3::new(14.0, 12.0, 10.0), 0.2);
        sim.set_velocities(|x| a * x);
        sim.step().expect("one step");
        let stress = sim.particles.stress[0];
        let spread = sim
            .particles
            .stress
            .iter()
            .map(|s| max_abs(*s - stress))
            .fold(0.0, f64::max)
            / max_abs(stress);
        assert!(spread <= 1e-10, "{integration:?}: stress spread {spread:e}");
        let (list, op) = (sim.neighbours(), sim.operator());
        let n = sim.nodes();
        let mut scale = vec![0.0; n];
        for node in 0..n {
            let v = sim.particles.volume[node];
            for (&i, g) in list.row(node).iter().zip(&op.trial[list.row_range(node)]) {
                scale[i as usize] += g.length() * v * max_abs(stress);
            }
        }
        let interior: Vec<usize> = (0..n)
            .filter(|&i| op.boundary_integral[i] == DVec3::ZERO)
            .collect();
        assert!(
            interior.len() >= 10,
            "{integration:?}: {} interior",
            interior.len()
        );
        let force = sim.internal_force_vector();
        let worst = interior
            .iter()
            .map(|&i| force[i].length() / scale[i])
            .fold(0.0, f64::max);
        // The same stress with the uncorrected gradients.
        let mut uncorrected: f64 = 0.0;
        let mut f = vec![DVec3::ZERO; n];
        for node in 0..n {
            let sv = sim.particles.stress[node] * sim.particles.volume[node];
            for (&i, g) in list.row(node).iter().zip(&op.trial[list.row_range(node)]) {
                f[i as usize] += sv * *g;
            }
        }
        for &i in &interior {
            uncorrected = uncorrected.max(f[i].length() / scale[i]);
        }
        println!(
            "{integration:?}: {} interior nodes, worst |f_I| relative {worst:.2e} \
             (uncorrected {uncorrected:.2e})",
            interior.len()
        );
        assert!(worst <= 1e-9, "{integration:?}: {worst:e}");
        assert!(uncorrected >= 1e-4, "{integration:?}: {uncorrected:e}");
    }
}

/// Strain energy of a checkerboard displacement `u_I = (-1)^(i+j+k) (1, 1, 1)` relative to
/// a smooth one, `u = (sin(pi x / L), sin(pi y / L), sin(pi z / L))`, on a regular 16 mm cube
/// lattice, counting the nodes whose search ball stays inside the body (near the surface
/// every scheme's operators lose their symmetry and see everything).
///
/// By symmetry DNI's gradient at such a node does not see the checkerboard at all (mirror
/// neighbours have the same sign and opposite gradients), nor does SNNI's central
/// difference (the RK interpolant of the checkerboard vanishes midway between nodes). It is
/// their zero-energy mode. NSNI's strain gradient and MSNNI's half-cell strains see the
/// curvature of the interpolant, so they carry energy.
#[test]
fn stabilised_schemes_see_the_checkerboard_mode() {
    let mut ratios = Vec::new();
    for integration in [
        IntegrationKind::Dni,
        IntegrationKind::Snni,
        IntegrationKind::Nsni,
        IntegrationKind::Msnni,
    ] {
        let sim = jittered_box(integration, DVec3::splat(16.0), 0.0);
        let x = &sim.particles.position;
        let length = 0.016;
        let smooth: Vec<DVec3> = x
            .iter()
            .map(|p| {
                let s = *p / length * std::f64::consts::PI;
                DVec3::new(s.x.sin(), s.y.sin(), s.z.sin())
            })
            .collect();
        let checker: Vec<DVec3> = x
            .iter()
            .map(|p| {
                let idx = (*p / 1e-3 - 0.5).round();
                let parity = (idx.x + idx.y + idx.z) as i64 % 2;
                DVec3::ONE * if parity == 0 { 1.0 } else { -1.0 }
            })
            .collect();
        // Clear of the surface by the search radius: support 2.8 mm plus half a cell.
        let clear = 3.3e-3;
        let interior: Vec<usize> = (0..sim.nodes())
            .filter(|&i| x[i].min_element() > clear && x[i].max_element() < length - clear)
            .collect();
        assert!(interior.len() >= 300, "{} interior nodes", interior.len());
        let energy = |u: &[DVec3]| {
            let per_node = nodal_strain_energies(
                integration,
                sim.discretisation.beta,
                sim.operator(),
                &sim.particles,
                &sim.bodies,
                sim.neighbours(),
                u,
            );
            interior.iter().map(|&i| per_node[i]).sum::<f64>()
        };
        let ratio = energy(&checker) / energy(&smooth);
        println!("{integration:?}: E(checkerboard) / E(smooth) = {ratio:.3e}");
        ratios.push((integration, ratio));
    }
    let dni = ratios[0].1;
    for &(integration, ratio) in &ratios[2..] {
        assert!(
            ratio >= 10.0 * dni && ratio > 0.0,
            "{integration:?}: {ratio:e} against DNI's {dni:e}"
        );
    }
}

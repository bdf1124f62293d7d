//! Rung 2 of the verification ladder (docs/verification.md): the nodal-integration operators.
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
//! - Newton's third law: under a non-uniform stress the internal forces of the schemes
//!   without the VC correction sum to zero (their gradients sum to zero at every point);
//!   the VC correction's do not (docs/decisions.md, "the VC correction does not conserve
//!   linear momentum").

use glam::{DMat3, DVec3};
use slrkpm::integration::{nodal_strain_energies, row_stabilisation_gradients};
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

/// A general velocity gradient (1/s) for the patch and force checks.
fn velocity_gradient() -> DMat3 {
    DMat3::from_cols(
        DVec3::new(1.0, -0.3, 0.2),
        DVec3::new(0.5, -2.0, 0.1),
        DVec3::new(-0.7, 0.4, 0.9),
    ) * 10.0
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
    let a = velocity_gradient();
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

/// The isochoric quadratic flow `v = a ((x - c_x) z', (y - c_y) z', -z'^2)`, `z' = z - z_c`,
/// `div v = 0` everywhere, about the centre `c` of a 12 mm block with `z_c` 10 mm below it.
fn isochoric_flow(x: DVec3, a: f64) -> DVec3 {
    let r = x - DVec3::new(0.006, 0.006, -0.010);
    DVec3::new(a * r.x * r.z, a * r.y * r.z, -a * r.z * r.z)
}

/// Its velocity gradient `L_ij = dv_i/dx_j` and the gradient of that along each axis.
fn isochoric_flow_gradients(x: DVec3, a: f64) -> (DMat3, [DMat3; 3]) {
    let r = x - DVec3::new(0.006, 0.006, -0.010);
    let l = DMat3::from_cols(
        DVec3::new(a * r.z, 0.0, 0.0),
        DVec3::new(0.0, a * r.z, 0.0),
        DVec3::new(a * r.x, a * r.y, -2.0 * a * r.z),
    );
    let dl = [
        DMat3::from_cols(DVec3::ZERO, DVec3::ZERO, DVec3::new(a, 0.0, 0.0)),
        DMat3::from_cols(DVec3::ZERO, DVec3::ZERO, DVec3::new(0.0, a, 0.0)),
        DMat3::from_cols(DVec3::X * a, DVec3::Y * a, DVec3::Z * (-2.0 * a)),
    ];
    (l, dl)
}

/// Nodes of a 12 mm block whose search ball stays inside it.
fn block_interior(sim: &Simulation) -> Vec<usize> {
    let clear = 3.3e-3;
    (0..sim.nodes())
        .filter(|&i| {
            let x = sim.particles.position[i];
            x.min_element() > clear && x.max_element() < 0.012 - clear
        })
        .collect()
}

fn trace(m: DMat3) -> f64 {
    m.x_axis.x + m.y_axis.y + m.z_axis.z
}

fn frobenius(m: DMat3) -> f64 {
    m.to_cols_array().iter().map(|e| e * e).sum::<f64>().sqrt()
}

/// The stabilisation strain rates `D^s_k = sym sum_I v_I (x) S_I e_k` of an isochoric flow
/// change no volume, so the penalty acts on it through the shear modulus only: for the
/// quadratic field [`isochoric_flow`] on a jittered block, at every interior node, NSNI's
/// (the implicit strain-rate gradient, exact for quadratic fields) equals `d D / dx_k` to
/// 1e-8 relative and MSNNI's (the half-cells' deviation, `(s/4) d D / dx_k` for a smooth
/// field) has a trace under 10 % of the node's largest `|D^s_k|` (measured at most 5.7 %; the
/// linear-basis interpolant of a quadratic field is not exact on the jittered lattice). With MSNNI's
/// cross differences dropped (the half-cells' lateral faces taken at the cell's face
/// centres), the trace along `z` is `-a s / 2`, nearly the whole of the deviation, and
/// checked above 80 % of it.
#[test]
fn stabilisation_of_an_isochoric_flow_is_traceless() {
    let a = 1000.0;
    for integration in [IntegrationKind::Nsni, IntegrationKind::Msnni] {
        let sim = jittered_box(integration, DVec3::splat(12.0), 0.1);
        let (list, op) = (sim.neighbours(), sim.operator());
        let v: Vec<DVec3> = sim
            .particles
            .position
            .iter()
            .map(|x| isochoric_flow(*x, a))
            .collect();
        let diagonal_only: Vec<[f64; 6]> = op
            .second
            .iter()
            .map(|h| [h[0], h[1], h[2], 0.0, 0.0, 0.0])
            .collect();
        let (mut worst_trace, mut worst_exact, mut diagonal_trace) = (0.0f64, 0.0f64, 1.0f64);
        let interior = block_interior(&sim);
        assert!(interior.len() >= 100, "{} interior nodes", interior.len());
        for &node in &interior {
            let (row, range) = (list.row(node), list.row_range(node));
            let ls = row_stabilisation_gradients(row, &op.second[range.clone()], &v);
            let ls_diagonal = row_stabilisation_gradients(row, &diagonal_only[range], &v);
            let (_, dl) = isochoric_flow_gradients(sim.particles.position[node], a);
            let s = sim.particles.volume[node].cbrt();
            let d = ls.map(|l| 0.5 * (l + l.transpose()));
            let size = d.iter().map(|d| frobenius(*d)).fold(0.0, f64::max);
            for k in 0..3 {
                let d = d[k];
                worst_trace = worst_trace.max(trace(d).abs() / size);
                let exact = 0.5 * (dl[k] + dl[k].transpose());
                if integration == IntegrationKind::Nsni {
                    worst_exact = worst_exact.max(frobenius(d - exact) / frobenius(exact));
                }
            }
            let dz = 0.5 * (ls_diagonal[2] + ls_diagonal[2].transpose());
            diagonal_trace = diagonal_trace.min(trace(dz).abs() / (a * s / 2.0));
        }
        println!(
            "{integration:?}: worst |tr D^s_k| / max_k |D^s_k| {worst_trace:.2e}, NSNI's error against \
             dD/dx {worst_exact:.2e}; diagonal-only |tr D^s_z| / (a s / 2) at least \
             {diagonal_trace:.3}"
        );
        match integration {
            IntegrationKind::Nsni => {
                assert!(worst_exact <= 1e-8, "{worst_exact:e}");
                assert!(worst_trace <= 1e-8, "{worst_trace:e}");
            }
            _ => {
                assert!(worst_trace <= 0.1, "{worst_trace:e}");
                assert!(diagonal_trace >= 0.8, "{diagonal_trace}");
            }
        }
    }
}

/// The stabilisation does next to no work on a smooth plastic flow that changes no volume:
/// the isochoric quadratic field [`isochoric_flow`] imposed on a perfectly plastic block
/// (yield 300 MPa; positions held, so the operators stay those of the jittered lattice) to
/// an equivalent plastic strain of at least 0.15 at every interior node (measured 0.40),
/// each node's stress and stress points advanced as the solver advances them
/// ([`slrkpm::integration::stress_points`]). The work on the stabilisation stresses against
/// the plastic work over the interior nodes: measured 0.0057 % for NSNI and 0.0020 % for
/// MSNNI, checked below 0.05 %, the second-order estimate `(r / L)^2` with the cells' reach
/// `r` = 0.29 mm (NSNI; MSNNI's half-cells reach 0.25 mm) and `L` = 13 mm, the shortest
/// distance over which the flow's rate of deformation turns by a radian at an interior
/// node. A stabilisation doing first-order work would spend of order `r / L` = 2 %
/// (`tests/material_point.rs`).
#[test]
fn smooth_isochoric_plastic_flow_does_no_stabilisation_work() {
    use slrkpm::integration::stress_points::{advance, NodeStressPoints};
    use slrkpm::integration::{row_gradient, stabilisation_reach, stabilisation_weights};
    use slrkpm::material::MaterialState;
    let a = 1e7;
    let dt = 1e-8;
    for integration in [IntegrationKind::Nsni, IntegrationKind::Msnni] {
        let sim = jittered_box(integration, DVec3::splat(12.0), 0.1);
        let (list, op) = (sim.neighbours(), sim.operator());
        let material = sim.bodies[0].material;
        let v: Vec<DVec3> = sim
            .particles
            .position
            .iter()
            .map(|x| isochoric_flow(*x, a))
            .collect();
        let (mut stabilisation, mut plastic, mut eps_min) = (0.0, 0.0, f64::INFINITY);
        for node in block_interior(&sim) {
            let (row, range) = (list.row(node), list.row_range(node));
            let l = row_gradient(row, &op.trial[range.clone()], &v);
            let ls = row_stabilisation_gradients(row, &op.second[range], &v);
            let volume = sim.particles.volume[node];
            let weights = stabilisation_weights(integration, volume, sim.discretisation.beta)
                * op.stabilisation_scale[node];
            let reach = stabilisation_reach(integration, volume);
            let (mut stress, mut state) = (DMat3::ZERO, MaterialState::default());
            let mut points = NodeStressPoints::default();
            let mut old = [DMat3::ZERO; 3];
            for _ in 0..150 {
                let update = material
                    .update_stress(&mut stress, &mut state, l, dt)
                    .expect("the return map converges");
                plastic += update.plastic_work_density * volume;
                let new = advance(&material, &mut points, l, ls, reach, dt)
                    .expect("the stress points' return maps converge");
                for k in 0..3 {
                    let dk = 0.5 * (ls[k] + ls[k].transpose());
                    let mid = 0.5 * (new[k] + old[k]);
                    stabilisation +=
                        weights[k] * dt * (0..3).map(|c| mid.col(c).dot(dk.col(c))).sum::<f64>();
                }
                old = new;
            }
            eps_min = eps_min.min(state.eps_p);
        }
        let ratio = stabilisation / plastic;
        println!(
            "{integration:?}: stabilisation work / plastic work {:.4} % (smallest eps_p {eps_min:.3})",
            100.0 * ratio
        );
        assert!(eps_min >= 0.15, "{eps_min}");
        assert!(ratio.abs() <= 5e-4, "{integration:?}: {ratio:e}");
    }
}

/// Newton's third law for the internal force: `sum_I f_I = sum_L V_L sigma_L sum_I
/// B_I(x_L)`, zero for any stress when the gradients of the partition of unity sum to zero at
/// every point, as the RK functions' do (DNI, SNNI's cell average of them, and the
/// stabilisation's second derivatives). After one step of a quadratic velocity field the
/// stress varies over the jittered box; the net force of every scheme without the VC
/// correction is at most 1e-12 of `sum_I |f_I|`. The VC schemes' corrected test gradients
/// sum to `sum_I xi_I phi_I(x_L)` instead, and their net force is printed, not bounded.
#[test]
fn internal_forces_sum_to_zero_without_the_vc_correction() {
    let a = velocity_gradient();
    let c = DVec3::new(2.0, -1.0, 3.0) * 1e4;
    for integration in ALL {
        let mut sim = jittered_box(integration, DVec3::new(12.0, 10.0, 8.0), 0.2);
        sim.set_velocities(|x| a * x + c * x.length_squared());
        sim.step().expect("one step");
        let force = sim.internal_force_vector();
        let net: DVec3 = force.iter().copied().sum();
        let scale: f64 = force.iter().map(|f| f.length()).sum();
        let relative = net.length() / scale;
        println!("{integration:?}: |sum f_I| / sum |f_I| = {relative:.2e}");
        if !integration.variationally_consistent() {
            assert!(relative <= 1e-12, "{integration:?}: {relative:e}");
        }
    }
}

//! Rung 2 of the verification ladder (DESIGN.md §4), the part issue 2 asks for: the gradient
//! operators of DNI and SNNI reproduce linear velocity fields exactly. For `v = A x + c`
//! every node, boundary nodes included, must see the uniform velocity gradient `A`, because
//! the RK functions reproduce linear fields (DNI: `sum grad Psi_I (x) x_I = I`; SNNI: the
//! central difference of a reproduced linear field across the cell is exact).

use glam::{DMat3, DVec3};
use slrkpm::integration::gradient_operator;
use slrkpm::neighbours::NeighbourList;
use slrkpm::scenario::{parse_str, IntegrationKind};
use slrkpm::solver::Simulation;

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// A 10 x 8 x 6 box of nodes, each moved by up to ±0.2 spacing.
fn jittered_box(integration: IntegrationKind) -> Simulation {
    let text = format!(
        r#"Scenario(
            name: "patch", end_time: 1e-6, cfl: 0.5, output_interval: 1e-6,
            discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: {integration:?}),
            bodies: [(name: "block", shape: Box(min: (0.0, 0.0, 0.0), max: (0.01, 0.008, 0.006)),
                      spacing: 0.001,
                      material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                                 yield_stress: 3e8, hardening: Perfect))],
        )"#
    );
    let mut sim = Simulation::new(&parse_str(&text, "patch", &[]).expect("valid"));
    let mut seed = 5;
    for x in &mut sim.particles.position {
        *x += (DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) - 0.5) * 0.4e-3;
    }
    sim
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
    for integration in [IntegrationKind::Dni, IntegrationKind::Snni] {
        let sim = jittered_box(integration);
        let mut list = NeighbourList::default();
        list.build(&sim.particles.position, &sim.search_groups());
        let mut gradients = Vec::new();
        gradient_operator(
            integration,
            &sim.particles,
            &sim.bodies,
            &list,
            &mut gradients,
        )
        .expect("shape functions build");
        let v: Vec<DVec3> = sim.particles.position.iter().map(|x| a * *x + c).collect();
        let mut worst: f64 = 0.0;
        for node in 0..sim.nodes() {
            let mut l = DMat3::ZERO;
            for (&j, g) in list.row(node).iter().zip(&gradients[list.row_range(node)]) {
                let vj = v[j as usize];
                l += DMat3::from_cols(vj * g.x, vj * g.y, vj * g.z);
            }
            let err = (l - a)
                .to_cols_array()
                .iter()
                .fold(0.0f64, |m, e| m.max(e.abs()));
            worst = worst.max(err / 2.0);
        }
        println!("{integration:?}: worst |L - A| / |A| = {worst:.2e}");
        assert!(worst <= 1e-10, "{integration:?}: {worst:e}");
    }
}

//! The frictionless `RigidPlane` constraint: what it does to the nodes that reach it, and the
//! energy it books (the work of its impulse `J . v^n`, which is what closes the Taylor-bar
//! energy balance).

use glam::DVec3;
use slrkpm::scenario::parse_str;
use slrkpm::solver::Simulation;

fn block_on_plane(velocity: DVec3) -> Simulation {
    let text = format!(
        r#"Scenario(
            name: "block", end_time: 1e-5, cfl: 0.5, output_interval: 1e-6,
            discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: Snni),
            boundaries: [RigidPlane(point: (0.0, 0.0, 0.0), normal: (0.0, 0.0, 1.0))],
            bodies: [(name: "block", shape: Box(min: (0.0, 0.0, 0.0), max: (0.004, 0.004, 0.004)),
                      spacing: 0.001, velocity: ({}, {}, {}),
                      material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                                 yield_stress: 3e8, hardening: Perfect))],
        )"#,
        velocity.x, velocity.y, velocity.z
    );
    Simulation::new(&parse_str(&text, "block", &[]).expect("valid"))
}

/// A block resting on the plane and moving onto it at 10 m/s (and sideways at 3 m/s): in
/// the first step the stress is still zero, so the only force is the constraint's. The
/// bottom layer's normal velocity goes to zero, its tangential velocity is untouched
/// (frictionless), the other layers are untouched, and the wall books exactly the normal
/// kinetic energy of the bottom layer, `sum m v_n^2 / 2` (a perfectly inelastic stop
/// against an immovable wall).
#[test]
fn stopping_a_layer_books_its_normal_kinetic_energy() {
    let v = DVec3::new(3.0, 0.0, -10.0);
    let mut sim = block_on_plane(v);
    sim.step().expect("the step succeeds");
    let p = &sim.particles;
    let mut bottom_mass = 0.0;
    for i in 0..sim.nodes() {
        if p.position[i].z < 0.001 {
            bottom_mass += p.mass[i];
            assert!(p.velocity[i].z.abs() < 1e-12, "node {i}: {}", p.velocity[i]);
            assert!((p.velocity[i].x - 3.0).abs() < 1e-12);
        } else {
            assert!(
                (p.velocity[i] - v).length() < 1e-9,
                "node {i}: {}",
                p.velocity[i]
            );
        }
    }
    assert!(bottom_mass > 0.0);
    let expected = 0.5 * bottom_mass * 100.0;
    assert!(
        (sim.ledger.wall - expected).abs() <= 1e-12 * expected,
        "{} vs {expected}",
        sim.ledger.wall
    );
}

/// A node moving away from the plane, or sliding along it, is never held: a block moving
/// up and sideways leaves it with its velocity and books no wall energy.
#[test]
fn the_plane_never_pulls() {
    let mut sim = block_on_plane(DVec3::new(2.0, -1.0, 5.0));
    for _ in 0..20 {
        sim.step().expect("the step succeeds");
    }
    assert_eq!(sim.ledger.wall, 0.0);
    assert!(sim
        .particles
        .velocity
        .iter()
        .all(|u| (*u - DVec3::new(2.0, -1.0, 5.0)).length() < 1e-9));
}

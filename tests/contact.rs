//! Kernel contact (`slrkpm::contact`) checked against mechanics outside the code
//! (docs/verification.md, rung 5): conservation of momentum and energy in a head-on collision
//! of two equal elastic spheres, Coulomb's law for a block sliding on a plate (deceleration
//! `mu g`), and static equilibrium of a block resting on a plate. Every step of every test also
//! checks that no contact pair pulls.

use glam::DVec3;
use slrkpm::scenario::parse_str;
use slrkpm::solver::{centre_of_mass, Simulation};

/// Every contact pair pushes its two nodes apart: `f_IJ . (x_I - x_J) >= 0`, and the net
/// contact force between any two bodies is repulsive along the line of their centres.
fn assert_no_tension(sim: &Simulation) {
    let p = &sim.particles;
    let c = &sim.contact;
    for i in 0..p.len() {
        for (&j, f) in c.rows.row(i).iter().zip(&c.pair_force[c.rows.row_range(i)]) {
            let r = p.position[i] - p.position[j as usize];
            assert!(
                f.dot(r) >= 0.0,
                "step {}: pair ({i}, {j}) pulls: f = {f}, r = {r}",
                sim.step
            );
        }
    }
}

/// Total momentum `sum m v^n` (full-step velocities).
fn momentum(sim: &Simulation) -> DVec3 {
    let p = &sim.particles;
    (0..p.len())
        .map(|i| p.mass[i] * p.full_step_velocity(i))
        .sum()
}

/// Mean velocity of body `b` (full step).
fn body_velocity(sim: &Simulation, b: usize) -> DVec3 {
    let p = &sim.particles;
    let nodes = sim.bodies[b].nodes.clone();
    let m: f64 = p.mass[nodes.clone()].iter().sum();
    nodes
        .map(|i| p.mass[i] * p.full_step_velocity(i))
        .sum::<DVec3>()
        / m
}

/// The level set of body `b` at `x`, computed here by brute force over all nodes: the
/// Shepard interpolant of the indicator of `b` with `b`'s kernel (Chi et al. 2015). `x` is
/// inside `b` where it exceeds 1/2.
fn level_set(sim: &Simulation, b: usize, x: DVec3) -> f64 {
    let p = &sim.particles;
    let kernel = sim.bodies[b].kernel;
    let (mut own, mut all) = (0.0, 0.0);
    for k in 0..p.len() {
        let w = kernel.value(x - p.position[k]);
        all += w;
        if p.body[k] as usize == b {
            own += w;
        }
    }
    own / all
}

const SPHERES: &str = include_str!("common/spheres.ron");

/// Two equal elastic steel spheres (radius 5 mm, 1 mm spacing) meet head-on at 50 m/s each,
/// 0.6 mm apart at the start (`tests/common/spheres.ron`). Newton's third law: the total momentum stays zero to round-off
/// (relative to `sum m |v|`); no node of one sphere ever lies inside the other's level set;
/// the spheres come apart (each moving back, no contact pair left at the end, ~50 µs after
/// the collision); and the energy does not grow: after the separation the mechanical
/// energy (kinetic + elastic) is below the initial kinetic energy, and so is the booked
/// total (kinetic + elastic + contact work) to 0.1 %. During the contact the booked total
/// may run up to 1 % over: the contact work is booked with the full-step velocities of the
/// explicit scheme, whose error is largest where the contact is stiffest.
#[test]
fn head_on_spheres_conserve_momentum_and_separate() {
    let scenario = parse_str(SPHERES, "spheres", &[]).unwrap();
    let mut sim = Simulation::new(&scenario);
    let p = &sim.particles;
    let scale: f64 = (0..p.len())
        .map(|i| p.mass[i] * p.velocity[i].length())
        .sum();
    let e0 = sim.energies().total;
    let mut max_momentum_error = 0.0f64;
    let mut max_total = e0;
    let mut max_level_set = 0.0f64;
    let mut touched = false;
    while !sim.finished() {
        sim.step().unwrap();
        assert_no_tension(&sim);
        touched |= sim.contact.pairs() > 0 && sim.contact.force.iter().any(|f| f.length() > 0.0);
        max_momentum_error = max_momentum_error.max(momentum(&sim).length() / scale);
        max_total = max_total.max(sim.energies().total);
        if sim.step.is_multiple_of(20) {
            for (b, other) in [(0, 1), (1, 0)] {
                for i in sim.bodies[b].nodes.clone() {
                    let phi = level_set(&sim, other, sim.particles.position[i]);
                    max_level_set = max_level_set.max(phi);
                }
            }
        }
    }
    let e = sim.energies();
    let (v_left, v_right) = (body_velocity(&sim, 0), body_velocity(&sim, 1));
    println!(
        "steps {}: momentum error {max_momentum_error:.2e}, max other-body level set at a \
         node {max_level_set:.3}, velocities after {:.3} / {:.3} m/s, energy: total max \
         {:.6} of initial, total after {:.6}, mechanical after {:.4}",
        sim.step,
        v_left.x,
        v_right.x,
        max_total / e0,
        e.total / e0,
        (e.kinetic + e.elastic) / e0
    );
    assert!(touched, "the spheres never touched");
    assert!(max_momentum_error <= 1e-10, "{max_momentum_error:e}");
    assert!(
        max_level_set < 0.5,
        "a node went inside the other sphere: {max_level_set}"
    );
    assert!(v_left.x < 0.0 && v_right.x > 0.0, "{v_left} {v_right}");
    assert_eq!(sim.contact.pairs(), 0, "still in contact at the end");
    assert!(max_total <= e0 * 1.01, "{}", max_total / e0);
    assert!(e.total <= e0 * (1.0 + 1e-3), "{}", e.total / e0);
    assert!(
        e.kinetic + e.elastic <= e0,
        "{}",
        (e.kinetic + e.elastic) / e0
    );
}

/// A soft block (40 x 40 x 20 mm, 5 mm spacing, E = 1 MPa so that the step is long) on a
/// rigid plate of the same material (320 mm long, so that a block sliding at 1 m/s is still
/// wholly on it after 0.26 s) under gravity `g = 9.81 m/s^2`, with friction `mu` and initial sliding
/// velocity `v0` along x. Returns `(time, block velocity x, block kinetic energy)` each step
/// and the block's largest node displacement. Without friction every contact force on the
/// block is checked, each step, to be exactly normal to the plate: the layer carries the
/// normal stress only, along the plate's exact normal `+z`.
fn block_on_plate(mu: f64, v0: f64, steps: u64) -> (Vec<(f64, f64, f64)>, f64, Simulation) {
    let text = format!(
        r#"Scenario(
    name: "block",
    end_time: 10.0,
    cfl: 0.5,
    output_interval: 1e-3,
    discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: Snni),
    gravity: (0.0, 0.0, -9.81),
    friction: [(bodies: ("block", "plate"), mu: {mu})],
    bodies: [
        (
            name: "block",
            shape: Box(min: (0.0, 0.0, 0.0), max: (0.04, 0.04, 0.02)),
            spacing: 0.005,
            material: (density: 1000.0, youngs_modulus: 1e6, poisson_ratio: 0.3,
                       yield_stress: 1e9, hardening: Perfect),
            velocity: ({v0}, 0.0, 0.0),
        ),
        (
            name: "plate",
            shape: Box(min: (-0.02, -0.02, -0.015), max: (0.3, 0.06, 0.0)),
            spacing: 0.005,
            material: (density: 1000.0, youngs_modulus: 1e6, poisson_ratio: 0.3,
                       yield_stress: 1e9, hardening: Perfect),
            motion: Prescribed,
        ),
    ],
)"#
    );
    let scenario = parse_str(&text, "block", &[]).unwrap();
    let mut sim = Simulation::new(&scenario);
    let start = sim.particles.position.clone();
    let mut history = Vec::new();
    let mut max_displacement = 0.0f64;
    for _ in 0..steps {
        sim.step().unwrap();
        assert_no_tension(&sim);
        if mu == 0.0 {
            for i in sim.bodies[0].nodes.clone() {
                let f = sim.contact.force[i];
                assert!(
                    f.x == 0.0 && f.y == 0.0,
                    "step {}: frictionless contact force {f} on node {i} is not normal",
                    sim.step
                );
            }
        }
        let p = &sim.particles;
        let kinetic: f64 = sim.bodies[0]
            .nodes
            .clone()
            .map(|i| 0.5 * p.mass[i] * p.full_step_velocity(i).length_squared())
            .sum();
        history.push((sim.time, body_velocity(&sim, 0).x, kinetic));
        for i in sim.bodies[0].nodes.clone() {
            max_displacement =
                max_displacement.max((sim.particles.position[i] - start[i]).length());
        }
    }
    (history, max_displacement, sim)
}

/// Least-squares slope of `(t, v)` over `t` in `[t0, t1]`.
fn slope(history: &[(f64, f64, f64)], t0: f64, t1: f64) -> f64 {
    let pts: Vec<(f64, f64)> = history
        .iter()
        .filter(|(t, _, _)| (t0..=t1).contains(t))
        .map(|&(t, v, _)| (t, v))
        .collect();
    let n = pts.len() as f64;
    let (st, sv) = pts.iter().fold((0.0, 0.0), |(a, b), (t, v)| (a + t, b + v));
    let (mt, mv) = (st / n, sv / n);
    let (num, den) = pts.iter().fold((0.0, 0.0), |(a, b), (t, v)| {
        (a + (t - mt) * (v - mv), b + (t - mt) * (t - mt))
    });
    num / den
}

/// Coulomb's law: a block sliding on a plate under gravity decelerates at `mu g`. With
/// `mu = 0.3` and `v0 = 1 m/s` it stops after `v0 / (mu g) = 0.34 s`; the deceleration is
/// fitted over 0.02–0.25 s and must be within 5 % of `mu g = 2.943 m/s^2`.
#[test]
fn sliding_block_decelerates_at_mu_g() {
    let steps = 4_500;
    let (history, _, sim) = block_on_plate(0.3, 1.0, steps);
    let t_end = sim.time;
    assert!(t_end > 0.25, "only {t_end} s simulated");
    let a = -slope(&history, 0.02, 0.25);
    let expected = 0.3 * 9.81;
    println!(
        "deceleration {a:.4} m/s^2 against mu g = {expected:.4} ({:+.2} %)",
        100.0 * (a / expected - 1.0)
    );
    assert!((a / expected - 1.0).abs() < 0.05, "{a} vs {expected}");
}

/// Frictionless: the sliding block keeps its tangential velocity within 1 % over 0.25 s.
#[test]
fn frictionless_block_keeps_sliding() {
    let (history, _, _) = block_on_plate(0.0, 1.0, 3_700);
    let (t, v, _) = *history.last().unwrap();
    println!("velocity after {t:.3} s: {v:.5} m/s (from 1)");
    assert!(t > 0.2);
    assert!((v - 1.0).abs() < 0.01, "{v}");
}

/// Static equilibrium: a block resting on a plate under gravity stays put for 3,200 steps
/// (0.22 s here; free fall would take it 0.23 m down, 47 spacings): no node moves by a
/// tenth of a spacing, and the kinetic energy stays below the potential energy of a tenth
/// of a spacing's fall, `M g h / 10`, without growing (the largest value over the last
/// quarter is no more than twice that over the first).
#[test]
fn resting_block_stays_put() {
    let steps = 3_200;
    let spacing = 0.005;
    let (history, max_displacement, sim) = block_on_plate(0.3, 0.0, steps);
    let (mass, _) = centre_of_mass(&sim.particles, sim.bodies[0].nodes.clone());
    let free_fall = 0.5 * 9.81 * sim.time * sim.time;
    let bound = mass * 9.81 * 0.1 * spacing;
    let quarter = history.len() / 4;
    let peak = |h: &[(f64, f64, f64)]| h.iter().map(|r| r.2).fold(0.0, f64::max);
    let (first, last, all) = (
        peak(&history[..quarter]),
        peak(&history[3 * quarter..]),
        peak(&history),
    );
    println!(
        "{steps} steps, {:.3} s: largest displacement {max_displacement:.2e} m = {:.4} \
         spacings (free fall {free_fall:.3} m); kinetic energy peak {all:.3e} J (bound \
         {bound:.3e}), first quarter {first:.3e}, last quarter {last:.3e}",
        sim.time,
        max_displacement / spacing
    );
    assert!(free_fall > 10.0 * spacing);
    assert!(max_displacement < 0.1 * spacing, "{max_displacement}");
    assert!(all < bound, "{all} >= {bound}");
    assert!(last <= 2.0 * first, "{last} > 2 x {first}");
}

/// The rotation that carries a rigid body's shape (and so its exact contact normal) follows
/// the body: a free steel cube (10 mm, 1 mm spacing, no gravity, nothing to touch) spinning
/// at `omega = 1000 rad/s` about its axis `z` (a principal axis, so the spin is steady)
/// has turned by `omega t` about `z` after 1,000 steps, and every node sits where that
/// rotation puts it, `x_c + R (X - X_c)`, to 1e-4 of a spacing. The nodes follow the rotation
/// to first order per step, so their radius grows by `(omega dt)^2 / 2` per step, the inertia
/// by `(omega dt)^2`, and the spin `J^-1 H` falls: after `N` steps the angle lags `omega t` by
/// about `N (omega dt)^2 / 2` of itself (3.6e-6 here, `omega dt` = 8.5e-5); it must be within
/// 1e-5.
#[test]
fn rigid_rotation_follows_a_spinning_body() {
    let text = r#"Scenario(
    name: "spin",
    end_time: 1.0,
    cfl: 0.5,
    output_interval: 1.0,
    discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: Snni),
    bodies: [
        (
            name: "cube",
            shape: Box(min: (0.0, 0.0, 0.0), max: (0.01, 0.01, 0.01)),
            spacing: 0.001,
            material: (density: 7850.0, youngs_modulus: 200e9, poisson_ratio: 0.3,
                       yield_stress: 1e12, hardening: Perfect),
            motion: Rigid,
        ),
    ],
)"#;
    let scenario = parse_str(text, "spin", &[]).unwrap();
    let mut sim = Simulation::new(&scenario);
    let omega = 1000.0;
    let centre = DVec3::splat(0.005);
    sim.set_velocities(|x| DVec3::new(0.0, 0.0, omega).cross(x - centre));
    for _ in 0..1000 {
        sim.step().unwrap();
    }
    let (axis, angle) = sim.rigid.rotation[0].to_axis_angle();
    let expected = omega * sim.time;
    let p = &sim.particles;
    let (_, now) = centre_of_mass(p, sim.bodies[0].nodes.clone());
    let offset = sim.bodies[0]
        .nodes
        .clone()
        .map(|i| {
            let rotated = now + sim.rigid.rotation[0] * (p.reference_position[i] - centre);
            (p.position[i] - rotated).length()
        })
        .fold(0.0f64, f64::max);
    println!(
        "after {:.3e} s: turned {angle:.9} rad about {axis}, omega t = {expected:.9}; largest \
         node offset from the rotation {offset:.2e} m",
        sim.time
    );
    assert!(expected > 0.05, "{expected}");
    assert!(axis.abs_diff_eq(DVec3::Z, 1e-9), "{axis}");
    assert!(
        (angle / expected - 1.0).abs() < 1e-5,
        "{angle} vs {expected}"
    );
    assert!(offset < 1e-4 * 0.001, "{offset}");
}

/// An elastic block (20 x 20 x 10 mm, 2.5 mm spacing) squeezed between two rigid plates
/// pushed `squeeze` spacings into it, with the contact layer at `stiffness` times the
/// block's moduli, brought to rest by kinetic damping (the velocities zeroed at each peak of
/// the kinetic energy; Cundall 1987) so that the contact state no longer changes.
fn squeezed_block(stiffness: f64, squeeze: f64) -> Simulation {
    let (h, top) = (0.0025, 0.01);
    let d = squeeze * h;
    let text = format!(
        r#"Scenario(
    name: "squeezed_block",
    end_time: 1.0,
    cfl: 0.5,
    output_interval: 1e-3,
    discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: Snni),
    contact: (rigid_layer_stiffness: {stiffness}),
    bodies: [
        (
            name: "block",
            shape: Box(min: (0.0, 0.0, 0.0), max: (0.02, 0.02, {top})),
            spacing: {h},
            material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                       yield_stress: 1e12, hardening: Perfect),
        ),
        (
            name: "below",
            shape: Box(min: (-0.01, -0.01, {b0}), max: (0.03, 0.03, {b1})),
            spacing: {h},
            material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                       yield_stress: 1e12, hardening: Perfect),
            motion: Prescribed,
        ),
        (
            name: "above",
            shape: Box(min: (-0.01, -0.01, {a0}), max: (0.03, 0.03, {a1})),
            spacing: {h},
            material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                       yield_stress: 1e12, hardening: Perfect),
            motion: Prescribed,
        ),
    ],
)"#,
        b0 = -3.0 * h + d,
        b1 = d,
        a0 = top - d,
        a1 = top + 3.0 * h - d,
    );
    let scenario = parse_str(&text, "squeezed_block", &[]).unwrap();
    let mut sim = Simulation::new(&scenario);
    let mut last = 0.0;
    for _ in 0..3000 {
        sim.step().unwrap();
        let kinetic = sim.energies().kinetic;
        if kinetic < last {
            sim.set_velocities(|_| DVec3::ZERO);
            last = 0.0;
        } else {
            last = kinetic;
        }
    }
    sim
}

/// The growth of a small velocity perturbation with every mode in it, started on the
/// block at rest: the largest kinetic energy of the difference between the perturbed run and
/// the unperturbed one over `steps` steps at the step `dt` (the stable step scaled to it),
/// relative to the start; `None` if the perturbed run stopped (a node ran away or the state
/// became non-finite). The difference, not the kinetic energy itself, since the block is at
/// rest but not exactly in equilibrium.
fn perturbation_growth(sim: &Simulation, dt: f64, steps: usize) -> Option<f64> {
    let mut reference = sim.clone();
    reference.set_velocities(|_| DVec3::ZERO);
    let mut perturbed = sim.clone();
    perturbed.set_velocities(|x| {
        let s = 1e3 * x;
        let v = DVec3::new(
            (7.1 * s.x + 3.3 * s.y).sin(),
            (5.3 * s.y + 2.9 * s.z).cos(),
            (4.7 * s.z + 1.7 * s.x).sin(),
        );
        if (0.0..=0.01).contains(&x.z) {
            1e-6 * v
        } else {
            DVec3::ZERO
        }
    });
    let difference = |a: &Simulation, b: &Simulation| -> f64 {
        let (p, q) = (&a.particles, &b.particles);
        (0..p.len())
            .map(|i| p.mass[i] * (p.velocity[i] - q.velocity[i]).length_squared())
            .sum()
    };
    let initial = difference(&perturbed, &reference);
    let mut largest: f64 = 1.0;
    for run in [&mut reference, &mut perturbed] {
        run.cfl = 1.0;
        run.cfl = dt / run.stable_time_step();
        run.dt = dt;
    }
    for _ in 0..steps {
        reference.step().ok()?;
        perturbed.step().ok()?;
        largest = largest.max(difference(&perturbed, &reference) / initial);
    }
    Some(largest)
}

/// The stable step with kernel contact active against the central difference it is for
/// (Belytschko, Liu & Moran, *Nonlinear Finite Elements for Continua and Structures*, §6.3;
/// `tests/elastodynamics.rs` does the same for the bulk): `Simulation::highest_frequency`,
/// with the contact layer's linearised stiffness in it, is sharp to 3 % (a small
/// perturbation of the block at rest between the plates stays below twice its start over
/// 400 steps at 0.97 times `2 / omega_max`, and at 1.03 times it grows a thousandfold or the
/// run stops), and the scenario's own step (CFL 0.5, the bulk and the layer's Gershgorin
/// bound per node) lies inside it. The plates are pushed 0.02 spacings in, so that the block
/// carries little stress: the linearisation is about the state, and a stressed block adds
/// the stress's own (geometric) stiffness, which the bulk operator leaves out. With the
/// layer at 16 times the block's moduli the contact sets `omega_max`, above the block's own
/// (the plates lifted clear).
#[test]
fn contact_step_is_the_central_difference_limit() {
    let free = squeezed_block(16.0, -4.0);
    assert_eq!(
        free.contact.pairs(),
        0,
        "the lifted plates are clear of the block"
    );
    let omega_free = free.highest_frequency(200);
    for stiffness in [4.0, 16.0] {
        let sim = squeezed_block(stiffness, 0.02);
        assert!(sim.contact.pairs() > 0, "the plates touch the block");
        let omega = sim.highest_frequency(200);
        let margin = 0.5 * sim.stable_time_step() * omega;
        let limit = 2.0 / omega;
        let below = perturbation_growth(&sim, 0.97 * limit, 400);
        let above = perturbation_growth(&sim, 1.03 * limit, 400);
        println!(
            "layer x{stiffness}: omega_max {omega:.4e} rad/s (block alone {omega_free:.4e}); \
             CFL 0.5 gives dt omega / 2 = {margin:.3}; perturbation x{below:?} at 0.97 of \
             the limit, x{above:?} at 1.03"
        );
        assert!(
            margin < 1.0,
            "layer x{stiffness}: the CFL 0.5 step is unstable"
        );
        assert!(
            below.is_some_and(|g| g < 2.0),
            "layer x{stiffness}: unstable below the limit"
        );
        assert!(
            above.is_none_or(|g| g > 1e3),
            "layer x{stiffness}: stable above the limit"
        );
        if stiffness == 16.0 {
            assert!(omega > 1.05 * omega_free, "the contact sets omega_max");
        }
    }
}

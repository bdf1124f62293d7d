//! Rung 4 of the verification ladder (docs/verification.md): elastodynamics of a free elastic
//! bar. Checks the wave speed against the analytic first longitudinal frequency of a slender
//! bar, and the time integration plus discretisation against conservation of energy.

use glam::DVec3;
use slrkpm::scenario::{parse_str, IntegrationKind};
use slrkpm::solver::Simulation;

/// Aluminium-like elastic bar, 0.1 m x 10 mm x 10 mm, 40 x 4 x 4 nodes, no walls; the yield
/// stress is far above anything the vibration reaches.
fn bar(integration: IntegrationKind) -> Simulation {
    let text = format!(
        r#"Scenario(
            name: "free_bar",
            end_time: 1e-4,
            cfl: 0.5,
            output_interval: 1e-6,
            discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: {integration:?}),
            bodies: [(
                name: "bar",
                shape: Box(min: (0.0, 0.0, 0.0), max: (0.1, 0.01, 0.01)),
                spacing: 0.0025,
                material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                           yield_stress: 1e12, hardening: Perfect),
            )],
        )"#
    );
    let scenario = parse_str(&text, "free_bar", &[]).expect("valid scenario");
    Simulation::new(&scenario)
}

const LENGTH: f64 = 0.1;
const E: f64 = 70e9;
const RHO: f64 = 2700.0;

/// First free-free longitudinal mode shape of the velocity: `v0 cos(pi x / L)` along x.
fn start_first_mode(sim: &mut Simulation, v0: f64) {
    sim.set_velocities(|x| DVec3::new(v0 * (std::f64::consts::PI * x.x / LENGTH).cos(), 0.0, 0.0));
}

/// Mean x velocity of the nodes in the first (x < L/2) half of the bar: in the first mode it
/// is `~ v0 (2/pi) cos(omega t)`, a clean signal whose zero crossings give the period.
fn left_half_velocity(sim: &Simulation) -> f64 {
    let p = &sim.particles;
    let (sum, n) = p
        .position
        .iter()
        .zip(&p.velocity)
        .filter(|(x, _)| x.x < 0.5 * LENGTH)
        .fold((0.0, 0), |(s, n), (_, v)| (s + v.x, n + 1));
    sum / n as f64
}

/// The first longitudinal frequency of a slender free bar is `f = sqrt(E / rho) / (2 L)`
/// (Graff, *Wave Motion in Elastic Solids*, §2.1; the Rayleigh–Love lateral-inertia correction
/// for this 10:1 bar is below 0.2 %). Measured from three periods of zero crossings; 3 %
/// allows the discretisation's dispersion at 40 nodes per length.
#[test]
fn first_longitudinal_frequency_of_a_free_bar() {
    for integration in [IntegrationKind::Snni, IntegrationKind::Dni] {
        let mut sim = bar(integration);
        start_first_mode(&mut sim, 1.0);
        let expected = (E / RHO).sqrt() / (2.0 * LENGTH);
        let mut crossings = Vec::new();
        let mut last = (sim.time, left_half_velocity(&sim));
        while crossings.len() < 7 && sim.time < 5.0 / expected {
            sim.step().expect("the step succeeds");
            let now = (sim.time, left_half_velocity(&sim));
            if last.1 > 0.0 && now.1 <= 0.0 || last.1 < 0.0 && now.1 >= 0.0 {
                // Linear interpolation of the crossing time.
                crossings.push(last.0 + (now.0 - last.0) * last.1 / (last.1 - now.1));
            }
            last = now;
        }
        assert!(
            crossings.len() >= 7,
            "{integration:?}: too few zero crossings"
        );
        let period = (crossings[6] - crossings[0]) / 3.0;
        let measured = 1.0 / period;
        let error = (measured - expected).abs() / expected;
        println!("{integration:?}: f = {measured:.1} Hz, analytic {expected:.1} Hz");
        assert!(
            error < 0.03,
            "{integration:?}: f = {measured:.1} Hz vs sqrt(E/rho)/(2L) = {expected:.1} Hz ({:.2} %)",
            100.0 * error
        );
    }
}

/// A free elastic body set vibrating conserves kinetic + elastic energy (no dissipation in
/// the continuum; central differences conserve a nearby energy): within 1 % of the initial
/// energy over five periods of the first mode.
#[test]
fn free_vibration_conserves_energy() {
    for integration in [IntegrationKind::Snni, IntegrationKind::Dni] {
        let mut sim = bar(integration);
        start_first_mode(&mut sim, 2.0);
        let initial = sim.initial_kinetic;
        let end = 5.0 * 2.0 * LENGTH / (E / RHO).sqrt();
        let mut worst: f64 = 0.0;
        while sim.time < end {
            sim.step().expect("the step succeeds");
            let e = sim.energies();
            assert_eq!(e.plastic, 0.0);
            worst = worst.max((e.total - initial).abs() / initial);
        }
        println!("{integration:?}: worst energy drift {:.4} %", 100.0 * worst);
        assert!(
            worst < 0.01,
            "{integration:?}: energy drifted by {:.3} %",
            100.0 * worst
        );
    }
}

/// The largest kinetic energy over `steps` steps at the fixed step `dt`, relative to the
/// start, or `None` if the run stopped (a node ran away or the state became non-finite).
fn kinetic_growth(integration: IntegrationKind, dt: f64, steps: usize) -> Option<f64> {
    let mut sim = bar(integration);
    // A small velocity with every mode in it: a fixed pseudo-random field.
    sim.set_velocities(|x| {
        let s = 1e3 * x;
        1e-3 * DVec3::new(
            (7.1 * s.x + 3.3 * s.y).sin(),
            (5.3 * s.y + 2.9 * s.z).cos(),
            (4.7 * s.z + 1.7 * s.x).sin(),
        )
    });
    let initial = sim.initial_kinetic;
    sim.check_initial_discretisation()
        .expect("the bar's operator builds");
    // The step at CFL 1 (with the operator's stiffening), then the CFL that gives `dt`.
    sim.cfl = 1.0;
    sim.cfl = dt / sim.stable_time_step();
    sim.dt = dt;
    let mut largest: f64 = 1.0;
    for _ in 0..steps {
        sim.step().ok()?;
        largest = largest.max(sim.energies().kinetic / initial);
    }
    Some(largest)
}

/// `Simulation::highest_frequency` against the central difference it is for: a linear
/// system `M u'' + K u = 0` integrated by the central difference is stable for
/// `dt omega_max <= 2` and grows without bound beyond (Belytschko, Liu & Moran, *Nonlinear
/// Finite Elements for Continua and Structures*, §6.3). The free elastic bar, started from
/// a small velocity with every mode in it, keeps its kinetic energy below twice the start
/// over 400 steps at 0.97 times `2 / omega_max`, and at 1.03 times it the energy grows a
/// thousandfold or the run stops: the estimate is sharp to 3 % on both sides. (Power
/// iteration approaches `omega_max` from below, so an unconverged estimate would show as
/// an unstable run at 0.97.) The scenario's own step, CFL 0.5, lies inside the limit.
#[test]
fn highest_frequency_is_the_central_difference_limit() {
    for integration in [IntegrationKind::Snni, IntegrationKind::Nsni] {
        let mut sim = bar(integration);
        sim.check_initial_discretisation()
            .expect("the bar's operator builds");
        let omega = sim.highest_frequency(200);
        let margin = 0.5 * sim.stable_time_step() * omega;
        let limit = 2.0 / omega;
        let below = kinetic_growth(integration, 0.97 * limit, 400);
        let above = kinetic_growth(integration, 1.03 * limit, 400);
        println!(
            "{integration:?}: omega_max {omega:.4e} rad/s, CFL 0.5 gives dt omega / 2 = \
             {margin:.3}; kinetic energy x{below:?} at 0.97 of the limit, x{above:?} at 1.03"
        );
        assert!(
            margin < 1.0,
            "{integration:?}: the CFL 0.5 step is unstable"
        );
        assert!(
            below.is_some_and(|g| g < 2.0),
            "{integration:?}: unstable below the limit"
        );
        assert!(
            above.is_none_or(|g| g > 1e3),
            "{integration:?}: stable above the limit"
        );
    }
}

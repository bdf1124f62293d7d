//! Rung 6 of the verification ladder (DESIGN.md §4): the coarse aluminium Taylor bar
//! (`scenarios/taylor_bar_coarse.ron`, 8,460 nodes) for every nodal-integration scheme,
//! against the full-resolution runs of `scenarios/taylor_bar.ron` (30,104 nodes; the
//! README's "Validation" table, beside the seed's Table 2), the experiment and conservation
//! of energy.
//!
//! Bands, and why:
//! - **height** within 1 % of the full-resolution value of the same scheme: coarse and full
//!   heights differ by 0.3 % (DNI) and 0.25 % (SNNI); 1 % also keeps every scheme within
//!   2.5 % of the experimental 1.651 cm (Wilkins & Guinan 1973).
//! - **radius** within 4 % of the full-resolution value: the coarse radius is 0.9 % (DNI)
//!   and 1.9 % (SNNI) larger than the full one, and the band is twice the larger shift.
//!   The schemes without a full-resolution run (NSNI, MSNNI, VC-SNNI) are held to their
//!   table sibling's value (VC-NSNI, VC-MSNNI, SNNI), which their coarse runs match to 3 %.
//! - **face roughness**: the stabilised schemes' impact face is smooth (below 0.35 lattice
//!   steps); DNI's and SNNI's is not (above 0.5), as the seed reports.
//! - **energy**: `initial kinetic = kinetic + elastic + plastic + stabilisation + wall`, each
//!   computed on its own, within 2 % (3 % for the VC schemes, whose corrected test
//!   gradients make the force non-conservative: measured +0.7 % to +2.4 %).

use std::path::Path;

use slrkpm::run::{run, RunOptions, RunResult};
use slrkpm::scenario::load;

/// Full resolution, `slrkpm run scenarios/taylor_bar.ron --set
/// discretisation.integration=...` (README "Validation").
const DNI: (f64, f64) = (0.7271, 1.6490);
const SNNI: (f64, f64) = (0.7190, 1.6486);
const VC_MSNNI: (f64, f64) = (0.0, 0.0);
const VC_NSNI: (f64, f64) = (0.0, 0.0);

fn run_coarse(integration: &str) -> RunResult {
    let overrides = vec![format!("discretisation.integration={integration}")];
    let scenario = load(Path::new("scenarios/taylor_bar_coarse.ron"), &overrides)
        .expect("the coarse scenario is valid");
    let options = RunOptions {
        out_dir: None,
        quiet: true,
    };
    run(&scenario, &options).expect("the coarse bar runs to its end time")
}

/// Run `integration` on the coarse bar and hold it to the full-resolution `(radius, height)`
/// in cm, a smooth or rough impact face, and an energy-balance tolerance (fraction of the
/// initial kinetic energy).
fn check(integration: &str, (radius_cm, height_cm): (f64, f64), smooth_face: bool, energy: f64) {
    let result = run_coarse(integration);
    let s = &result.summary;
    let bar = &s.metrics["bar"];
    let e = &s.energy;
    println!(
        "{integration}: height {:.4} cm, radius {:.4} cm, face roughness {:.3}, energy error \
         {:.3} %, wall share {:.2} %, stabilisation {:.2} %, {} steps",
        bar.height_cm,
        bar.radius_cm,
        bar.face_roughness,
        100.0 * e.relative_error,
        100.0 * e.wall_share,
        100.0 * e.last.stabilisation / e.initial_kinetic,
        s.steps
    );
    assert_eq!(s.status, "completed");
    assert!(s.simulated_time >= 80e-6 * (1.0 - 1e-9));
    assert!(
        e.relative_error.abs() < energy,
        "{integration}: energy balance off by {:.3} %",
        100.0 * e.relative_error
    );
    assert!(
        (bar.height_cm - height_cm).abs() / height_cm < 0.01,
        "{integration}: height {:.4} cm against {:.4} cm at full resolution",
        bar.height_cm,
        height_cm
    );
    assert!(
        (bar.radius_cm - radius_cm).abs() / radius_cm < 0.04,
        "{integration}: radius {:.4} cm against {:.4} cm at full resolution",
        bar.radius_cm,
        radius_cm
    );
    if smooth_face {
        assert!(bar.face_roughness < 0.35, "{integration}: {}", bar.face_roughness);
    } else {
        assert!(bar.face_roughness > 0.5, "{integration}: {}", bar.face_roughness);
    }
    // The bar has come to rest: almost all the kinetic energy went into plastic work.
    assert!(e.last.kinetic < 0.02 * e.initial_kinetic);
}

#[test]
fn coarse_taylor_bar_dni() {
    check("Dni", DNI, false, 0.02);
}

#[test]
fn coarse_taylor_bar_snni() {
    check("Snni", SNNI, false, 0.02);
}

#[test]
fn coarse_taylor_bar_vc_msnni() {
    check("VcMsnni", VC_MSNNI, true, 0.03);
}

#[test]
fn coarse_taylor_bar_vc_nsni() {
    check("VcNsni", VC_NSNI, true, 0.03);
}

#[test]
fn coarse_taylor_bar_msnni() {
    check("Msnni", VC_MSNNI, true, 0.02);
}

#[test]
fn coarse_taylor_bar_nsni() {
    check("Nsni", VC_NSNI, true, 0.02);
}

#[test]
fn coarse_taylor_bar_vc_snni() {
    check("VcSnni", SNNI, false, 0.03);
}

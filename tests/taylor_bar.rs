//! Rung 6 of the verification ladder (docs/verification.md): the coarse aluminium Taylor bar
//! (`scenarios/taylor_bar_coarse.ron`, 8,460 nodes) on the kinematic rigid plane for every
//! nodal-integration scheme, and the same bar on the kernel-contact wall
//! (`scenarios/taylor_bar_coarse_wall.ron`).
//!
//! **Reference.** Each coarse run is held to the full-resolution run of the same scheme
//! (`scenarios/taylor_bar_plane.ron` and, for the wall, `scenarios/taylor_bar.ron`; 30,104
//! nodes; the constants below, from the tables of docs/validation.md, "The Taylor bar"). The
//! references for the bar itself are Chen, Hillman & Chi (2017), Table 2, the converged
//! finite-element bar (footprint radius 0.779 ± 0.006 cm, length 1.633 ± 0.002 cm, computed
//! with CalculiX 2.20; decks in `peers/calculix/`) and the experimental height 1.651 cm
//! (Wilkins & Guinan 1973); the tests here reach them only through the full-resolution runs.
//!
//! **Bands.**
//! - **Height** within 1 % of the full-resolution value of the same scheme, which also keeps
//!   every scheme within 2 % of the experimental 1.651 cm.
//! - **Radius** within 6 % of the full-resolution value: the coarse lattice moves the radius
//!   by a few per cent (the stabilised schemes' stabilisation scales with the cell size), and
//!   DNI's radius moves by 0.7 % with round-off. NSNI, MSNNI and VC-SNNI, which have no
//!   full-resolution value of their own, are held to the same integration with, or without,
//!   the VC correction: VC-NSNI, VC-MSNNI and SNNI.
//! - **Face roughness** (lattice steps): the stabilised schemes' impact face is smooth
//!   (below 0.35, [`SMOOTH`]), DNI's and SNNI's rough (above 0.5, [`ROUGH`]), as Chen et al.
//!   (2017) report (full resolution: DNI 0.96, SNNI 0.89, VC-MSNNI 0.23, VC-NSNI 0.12).
//!   VC-SNNI, unstabilised too, is held out of the smooth band ([`NOT_SMOOTH`], see its test);
//!   uncorrected MSNNI only out of the rough one ([`NOT_ROUGH`], see its test).
//! - **Energy**: `initial kinetic = kinetic + elastic + plastic + stabilisation + wall
//!   (+ viscous)`, each computed on its own, within [`ENERGY_BALANCE_BAND`] (2 %). For the VC
//!   schemes, whose corrected test gradients make the force non-conservative, the work of
//!   the correction (`vc_correction`) is taken out first.
//! - **Rest**: the final kinetic energy is below 2 % of the initial.
//!
//! **Courant number.** DNI, SNNI, VC-SNNI and the kernel-contact wall run at the scenarios'
//! CFL 0.5; the stabilised schemes (NSNI, MSNNI and their VC forms) at 0.8
//! ([`LONG_STEP_CFL`]). At 0.8 the step stays inside the stability limit
//! `dt omega_max / 2 < 1`: with NSNI's stiffening that margin is at most 0.47 at CFL 0.5 in
//! the full bar's plastic foot (measured at f421fa4), so
//! 0.75 at 0.8; the stabilised
//! schemes' coarse height and radius move by a fraction of a per cent. The unstabilised schemes stay at 0.5: at 0.8 SNNI's energy
//! balance leaves the band while the bar comes to rest (+5.4 %), and DNI and VC-SNNI share
//! its spurious modes.
//!
//! **End time.** The runs stop at 40 µs ([`END_TIME`]), not the scenarios' 80 µs: the coarse
//! bar has come to rest by about 30 µs, and from 40 to 80 µs its height and radius move by at
//! most 0.17 % and 0.23 %, well inside the bands, so they are still held to the
//! full-resolution values at 80 µs (at 30 µs the height is still 0.65–0.77 % below its final
//! value: the bar springs back elastically). Nothing after 40 µs is checked here, such as
//! the late failure of VC-NSNI at CFL 0.8 on the full-resolution kernel-contact wall
//! (45.4 µs, with the bar at rest; measured at f421fa4).
//!
//! The runs go one at a time ([`one_bar_at_a_time`]).

use std::ops::Range;
use std::path::Path;
use std::sync::{Mutex, MutexGuard};

use slrkpm::report::{Status, ENERGY_BALANCE_BAND};
use slrkpm::run::{run, RunOptions, RunResult};
use slrkpm::scenario::load;

/// Full resolution on the rigid plane, `slrkpm run scenarios/taylor_bar_plane.ron --set
/// discretisation.integration=...`: face radius (`radius_cm`) and height, cm. DNI and SNNI
/// are unchanged by the stabilisation's stress points (bitwise); the VC-MSNNI and VC-NSNI
/// values were measured before them and have not been re-measured since: the stress points
/// moved the coarse bars' radii by +1 to +5 % (docs/decisions.md), inside the 6 % band.
const DNI: (f64, f64) = (0.7271, 1.6490);
const SNNI: (f64, f64) = (0.7190, 1.6486);
const VC_MSNNI: (f64, f64) = (0.7068, 1.6516);
/// VC-NSNI at the scenario's CFL 0.5, without a bulk viscosity.
const VC_NSNI: (f64, f64) = (0.7168, 1.6619);
/// Full resolution against the kernel-contact wall, `slrkpm run scenarios/taylor_bar.ron`
/// (SNNI, the wall's side of the layer at four times the bar's moduli): the rim radius
/// (`radius_rim_cm`) and the height.
const SNNI_WALL: (f64, f64) = (0.7601, 1.6456);

/// End time of the coarse runs (s); see the module docs for why it is half the scenarios'.
const END_TIME: f64 = 40e-6;

/// The Courant number of the runs that take the longer step, against the scenarios' 0.5:
/// the stabilised schemes' coarse bars; see the module docs for what it changes and why DNI,
/// SNNI and VC-SNNI stay at 0.5.
const LONG_STEP_CFL: &str = "cfl=0.8";

/// Face roughness (`face_roughness`, lattice steps) of a smooth impact face: the stabilised
/// schemes'.
const SMOOTH: Range<f64> = 0.0..0.35;
/// Face roughness of a rough impact face, DNI's and SNNI's.
const ROUGH: Range<f64> = 0.5..f64::INFINITY;
/// Face roughness of a face that is not smooth.
const NOT_SMOOTH: Range<f64> = 0.35..f64::INFINITY;
/// Face roughness of a face that is not rough.
const NOT_ROUGH: Range<f64> = 0.0..0.5;

/// Held by each coarse run for its whole length, so that the runs of this file go one at
/// a time although the test harness may start several at once. Each run already keeps every
/// core busy through rayon's pool, and two bars of 8,460 nodes sharing it only contend for
/// the cores and the caches: one after the other they finish sooner than side by side.
fn one_bar_at_a_time() -> MutexGuard<'static, ()> {
    static BAR: Mutex<()> = Mutex::new(());
    // A failed test poisons the lock; the others still run, one at a time.
    BAR.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The coarse scenario `file` with the test's end time, then `overrides` (which may set
/// another).
fn coarse_scenario(file: &str, overrides: &[String]) -> slrkpm::scenario::Scenario {
    let mut all = vec![format!("end_time={END_TIME:e}")];
    all.extend_from_slice(overrides);
    load(Path::new(file), &all).expect("the coarse scenario is valid")
}

fn run_coarse(integration: &str, extra: &[&str]) -> RunResult {
    let mut overrides = vec![format!("discretisation.integration={integration}")];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    let scenario = coarse_scenario("scenarios/taylor_bar_coarse.ron", &overrides);
    let options = RunOptions {
        out_dir: None,
        quiet: true,
    };
    let _one_at_a_time = one_bar_at_a_time();
    run(&scenario, &options).expect("the coarse bar runs to its end time")
}

/// Run `integration` on the coarse bar and hold it to the full-resolution `(radius, height)`
/// in cm, a band of face roughness, and the energy balance to [`ENERGY_BALANCE_BAND`] (2 %
/// of the initial kinetic energy, the band `slrkpm run` warns outside).
fn check(integration: &str, (radius_cm, height_cm): (f64, f64), face: Range<f64>) {
    check_with(integration, &[], (radius_cm, height_cm), face);
}

/// [`check`] with further scenario overrides; returns the run.
fn check_with(
    integration: &str,
    extra: &[&str],
    (radius_cm, height_cm): (f64, f64),
    face: Range<f64>,
) -> RunResult {
    let result = run_coarse(integration, extra);
    let s = &result.summary;
    let bar = &s.metrics["bar"];
    let e = &s.energy;
    println!(
        "{integration}: height {:.4} cm, radius {:.4} cm, face roughness {:.3}, energy error \
         {:.3} % (VC correction {:.3} %), wall share {:.2} %, stabilisation {:.2} %, {} steps",
        bar.height_cm,
        bar.radius_cm,
        bar.face_roughness,
        100.0 * e.relative_error,
        100.0 * e.vc_correction_share,
        100.0 * e.wall_share,
        100.0 * e.last.stabilisation / e.initial_kinetic,
        s.steps
    );
    assert_eq!(s.status, Status::Completed);
    assert!(s.simulated_time >= END_TIME * (1.0 - 1e-9));
    // The VC correction's own work is not a stored or dissipated energy; what remains once
    // it is accounted for must close like a conservative scheme's balance.
    let unexplained = e.unexplained();
    assert!(
        unexplained.abs() < ENERGY_BALANCE_BAND,
        "{integration}: energy balance off by {:.3} % ({:.3} % from the VC correction)",
        100.0 * e.relative_error,
        100.0 * e.vc_correction_share
    );
    assert!(
        (bar.height_cm - height_cm).abs() / height_cm < 0.01,
        "{integration}: height {:.4} cm against {:.4} cm at full resolution",
        bar.height_cm,
        height_cm
    );
    assert!(
        (bar.radius_cm - radius_cm).abs() / radius_cm < 0.06,
        "{integration}: radius {:.4} cm against {:.4} cm at full resolution",
        bar.radius_cm,
        radius_cm
    );
    assert!(
        face.contains(&bar.face_roughness),
        "{integration}: face roughness {} outside {face:?}",
        bar.face_roughness
    );
    // The bar has come to rest: almost all the kinetic energy went into plastic work.
    assert!(e.last.kinetic < 0.02 * e.initial_kinetic);
    result
}

#[test]
fn coarse_taylor_bar_dni() {
    check("Dni", DNI, ROUGH);
}

#[test]
fn coarse_taylor_bar_snni() {
    check("Snni", SNNI, ROUGH);
}

#[test]
fn coarse_taylor_bar_vc_msnni() {
    check_with("VcMsnni", &[LONG_STEP_CFL], VC_MSNNI, SMOOTH);
}

/// Uncorrected MSNNI: its face is 0.380 at 40 µs, against SNNI's 1.03 and NSNI's 0.228
/// on the same lattice (`slrkpm run scenarios/taylor_bar_coarse.ron --set end_time=40e-6
/// --set discretisation.integration=Msnni --set cfl=0.8`), so it is held out of the rough
/// band, not in the smooth one: MSNNI's half-cell penalty, with the cross differences that
/// keep it off isochoric flow and with stress points for its stresses, damps the face modes
/// less than NSNI's strain gradient does ([decisions.md](../docs/decisions.md)).
#[test]
fn coarse_taylor_bar_msnni() {
    check_with("Msnni", &[LONG_STEP_CFL], VC_MSNNI, NOT_ROUGH);
}

#[test]
fn coarse_taylor_bar_nsni() {
    check_with("Nsni", &[LONG_STEP_CFL], VC_NSNI, SMOOTH);
}

/// VC-SNNI: the VC correction does not stabilise SNNI, and its face, like SNNI's, is not
/// smooth: 0.479 at 40 µs, out of the stabilised schemes' band. It keeps roughening at rest
/// and enters SNNI's rough band only at about 80 µs (0.531;
/// `slrkpm run scenarios/taylor_bar_coarse.ron --set discretisation.integration=VcSnni`),
/// after this run's end, so it is held out of the smooth band, not in the rough one. Its
/// height and radius move by +0.01 % and −0.02 % from 40 to 80 µs.
#[test]
fn coarse_taylor_bar_vc_snni() {
    check("VcSnni", SNNI, NOT_SMOOTH);
}

#[test]
fn coarse_taylor_bar_vc_nsni() {
    check_with("VcNsni", &[LONG_STEP_CFL], VC_NSNI, SMOOTH);
}

/// End time of the bulk-viscosity run (s): the impact, where the viscosity does its work.
const VISCOUS_END_TIME: f64 = 10e-6;

/// SNNI with the bulk viscosity at LS-DYNA's defaults (`Q1 = 1.5`, `Q2 = 0.06`), at the
/// scenario's CFL 0.5, through the impact only ([`VISCOUS_END_TIME`]). The viscosity acts
/// only in compression, so its work is positive, and almost all of it is done at the impact:
/// on the coarse bar 1.41 % of the initial kinetic energy by 2 µs, 1.65 % by 10 µs and
/// 1.72 % by 40 µs; at full resolution 1.3 % over the whole run (measured at
/// f421fa4).
/// At 10 µs the viscous work must exceed 1 % of the initial kinetic energy, and the energy
/// balance, viscous work included, close within 2 % (measured +0.42 %).
///
/// The bar's shape is not held here: on the full-resolution SNNI bar the viscosity moves
/// the height by 0.19 % and the radii by at most 0.5 %, too little for the bands of
/// `coarse_taylor_bar_snni` to tell from none. Nor is the viscosity while the bar comes to
/// rest and springs back, where its work should stay flat (`tr D` near zero): a viscosity
/// that pumped energy at rest would go unseen here.
#[test]
fn coarse_taylor_bar_snni_with_bulk_viscosity() {
    let end_time = format!("end_time={VISCOUS_END_TIME:e}");
    let result = run_coarse(
        "Snni",
        &[
            "bulk_viscosity.quadratic=1.5",
            "bulk_viscosity.linear=0.06",
            &end_time,
        ],
    );
    let s = &result.summary;
    let e = &s.energy;
    println!(
        "SNNI with the bulk viscosity to {:.1} µs: viscous work {:.3} %, energy error {:.3} %, \
         {} steps",
        1e6 * s.simulated_time,
        100.0 * e.last.viscous / e.initial_kinetic,
        100.0 * e.relative_error,
        s.steps
    );
    assert_eq!(s.status, Status::Completed);
    assert!(s.simulated_time >= VISCOUS_END_TIME * (1.0 - 1e-9));
    assert!(s.simulated_time < END_TIME);
    assert!(e.last.viscous > 0.01 * e.initial_kinetic, "{:?}", e.last);
    assert!(e.relative_error.abs() < ENERGY_BALANCE_BAND, "{:?}", e);
}

/// The coarse SNNI bar on the kinematic rigid plane (`coarse_taylor_bar_snni`) at
/// [`END_TIME`]: rim radius (`radius_rim_cm`), farthest node (`radius_max_cm`) and height,
/// in cm.
const COARSE_SNNI_PLANE: (f64, f64, f64) = (0.7289, 0.7401, 1.6521);

/// The wall as a rigid body in kernel contact, as in Chen et al. (2017)
/// (`taylor_bar_coarse_wall.ron`, SNNI, the wall's side of the layer at four times the
/// bar's moduli), against the kinematic plane: the two walls must agree within 1 % at 40 µs
/// in height (measured −0.10 %), rim radius (the mean around the rim of the initial bottom
/// layer, −0.81 %) and farthest node (−0.12 %), at the scenario's CFL 0.5 (1,068 steps; the
/// wall's nodes do not set the step). The bottom layer's x and y extents, set by the one
/// or two rim nodes nearest the lattice axes, are not held to 1 % on this lattice. With the
/// layer at the bar's own moduli (`contact.rigid_layer_stiffness` 1) the rim radius is
/// 1.1 % larger than on the plane at 80 µs (docs/decisions.md, "the Taylor bar's wall"), so
/// the test fails if the layer loses its stiffness. The run is held, like the schemes above,
/// to the full-resolution run of the same wall (`taylor_bar.ron`): height within 1 %, rim
/// radius within 6 % (measured −4.9 %). Energy, contact work included,
/// within 2 %; the wall takes no work (it does not move).
#[test]
fn coarse_taylor_bar_kernel_contact_wall() {
    let scenario = coarse_scenario("scenarios/taylor_bar_coarse_wall.ron", &[]);
    let options = RunOptions {
        out_dir: None,
        quiet: true,
    };
    let result = {
        let _one_at_a_time = one_bar_at_a_time();
        run(&scenario, &options).expect("the coarse bar runs to its end time")
    };
    let s = &result.summary;
    let bar = &s.metrics["bar"];
    let e = &s.energy;
    println!(
        "wall body: height {:.4} cm ({:+.2} % from the plane), rim radius {:.4} cm ({:+.2} %), \
         farthest node {:.4} cm ({:+.2} %), bottom-layer radius {:.4} cm, face roughness \
         {:.3}, energy error {:.3} % (contact {:.3} %), {} steps, contact {:.1} ms/step",
        bar.height_cm,
        100.0 * (bar.height_cm / COARSE_SNNI_PLANE.2 - 1.0),
        bar.radius_rim_cm,
        100.0 * (bar.radius_rim_cm / COARSE_SNNI_PLANE.0 - 1.0),
        bar.radius_max_cm,
        100.0 * (bar.radius_max_cm / COARSE_SNNI_PLANE.1 - 1.0),
        bar.radius_bottom_layer_cm,
        bar.face_roughness,
        100.0 * e.relative_error,
        100.0 * e.last.contact / e.initial_kinetic,
        s.steps,
        s.stage_milliseconds_per_step["contact"]
    );
    assert_eq!(s.status, Status::Completed);
    assert!((bar.height_cm / COARSE_SNNI_PLANE.2 - 1.0).abs() < 0.01);
    assert!((bar.radius_rim_cm / COARSE_SNNI_PLANE.0 - 1.0).abs() < 0.01);
    assert!((bar.radius_max_cm / COARSE_SNNI_PLANE.1 - 1.0).abs() < 0.01);
    assert!((bar.height_cm / SNNI_WALL.1 - 1.0).abs() < 0.01);
    assert!((bar.radius_rim_cm / SNNI_WALL.0 - 1.0).abs() < 0.06);
    assert!(e.relative_error.abs() < ENERGY_BALANCE_BAND);
    assert_eq!(e.last.wall, 0.0);
    assert!(e.last.kinetic < 0.02 * e.initial_kinetic);
}

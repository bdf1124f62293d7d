//! Fuzzing `slrkpm check`: mutated scenario files and generated `--set PATH=VALUE` pairs
//! never panic, never hang, and end with success or one clear error naming the file.
//!
//! Each case takes one of the shipped `scenarios/*.ron`, applies up to four mutations to its
//! bytes (bit flips, deleted spans, duplicated spans, numbers outside comments replaced by
//! `0`, `-1`, `NaN`, `inf`, `1e308`, `1e-308`, integers past `u64` and the like), writes it to
//! a file, and checks it with up to three `--set` pairs: paths from the scalars of the
//! unmutated scenario (with and without enum variant names), whole structs and lists, and
//! malformed or unknown paths; values from the same special numbers, random numbers, enum
//! variant names and arbitrary words. The case runs as the binary runs it:
//! [`scenario::load`] (read, parse, override, validate), then, when the bodies' estimated
//! node count is at most [`MAX_SIMULATED_NODES`] (the coarse scenarios and coarsened
//! mutations), [`check::check_scenario`] (memory, particles, the first time step, the size
//! bounds, the initial shape functions); for finer ones only [`check::check_memory`], since
//! building the 30,000 to 100,000 nodes of the full-size scenarios takes seconds a case.
//!
//! A case passes if it succeeds, or fails with a message that is one line, non-empty and
//! names the file. It runs on its own thread and fails as a hang if it gives no answer within
//! [`CASE_TIMEOUT`]. [`DEFAULT_CASES`] cases run by default (`cargo test --release --test
//! fuzz`); `SLRKPM_FUZZ_CASES=N` runs `N`. The seed is random; a failure prints the minimal
//! case, which becomes a named regression test (in this file or `tests/scenario_errors.rs`).

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use proptest::sample::{select, Index};
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use serde_json::Value;

use slrkpm::check;
use slrkpm::geometry::estimated_count;
use slrkpm::scenario::{self, Scenario};

/// Cases run unless `SLRKPM_FUZZ_CASES` says otherwise.
const DEFAULT_CASES: u32 = 2000;

/// A case that has not finished after this long is a hang. The slowest legitimate cases
/// (a mutation that refines a coarse body to just under [`MAX_SIMULATED_NODES`], or a
/// full-size scenario's validation) take well under a second.
const CASE_TIMEOUT: Duration = Duration::from_secs(30);

/// A case slower than this is printed (not failed), to see what costs time.
const SLOW_CASE: Duration = Duration::from_secs(2);

/// Largest estimated node count (all bodies) for which a case builds the simulation.
const MAX_SIMULATED_NODES: f64 = 20_000.0;

/// Numbers that break parsers and physics alike.
const SPECIAL_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "1e400",
    "18446744073709551616",
    "-9223372036854775809",
    "99999999999999999999999999999999",
    "0.5",
    "1e-3",
    "1e3",
    "1e300",
];

/// Enum variant names and words a `--set` value may be.
const WORDS: &[&str] = &[
    "Dni",
    "Snni",
    "Nsni",
    "Msnni",
    "VcSnni",
    "VcNsni",
    "VcMsnni",
    "CubicBSpline",
    "QuarticBSpline",
    "Linear",
    "Perfect",
    "Refuse",
    "ConstantBasis",
    "Deformable",
    "Rigid",
    "Prescribed",
    "Cylinder",
    "Power",
    "true",
    "false",
    "",
    "bar",
    "wall",
    "rod",
    "target",
    "plate",
    "[]",
    "()",
    "\u{0}",
    "é\u{202e}",
];

/// Paths that are not scalars of the scenario, or not paths at all.
const ODD_PATHS: &[&str] = &[
    "",
    "=",
    ".",
    "..",
    "[0]",
    "bodies",
    "bodies[]",
    "bodies[0",
    "bodies[0]]",
    "bodies[0]x",
    "bodies[99].spacing",
    "bodies[-1].spacing",
    "bodies[18446744073709551616].spacing",
    "bodies[nobody].spacing",
    "bodies[0].velocity",
    "bodies[0].velocity.w",
    "bodies[0].velocity[3]",
    "bodies[0].shape",
    "bodies[0].material",
    "bodies[0].material.hardening",
    "bodies[0].name.x",
    "discretisation",
    "discretisation.unresolved_basis",
    "discretisation.unresolved_basis.max_condition",
    "boundaries[0]",
    "penetration.projectile",
    "friction[0].bodies.0",
    "gravity[1]",
    "gravity.x.y",
    "end_time[0]",
    "no_such_field",
];

/// One change to a scenario file's bytes; positions are taken modulo the current length.
#[derive(Clone, Debug)]
enum Mutation {
    /// Flip one bit of a byte.
    FlipBit(Index, u8),
    /// Delete a span.
    Delete(Index, usize),
    /// Insert a copy of a span right after it.
    Duplicate(Index, usize),
    /// Replace a number outside comments by another token.
    Number(Index, String),
}

fn mutation() -> BoxedStrategy<Mutation> {
    let value = prop_oneof![
        3 => select(SPECIAL_NUMBERS).prop_map(str::to_string),
        1 => any::<f64>().prop_map(|x| format!("{x:e}")),
        1 => "[-+]?[0-9]{1,25}(\\.[0-9]{0,5})?(e[-+]?[0-9]{1,4})?",
    ];
    prop_oneof![
        2 => (any::<Index>(), 0u8..8).prop_map(|(at, bit)| Mutation::FlipBit(at, bit)),
        2 => (any::<Index>(), 1usize..80).prop_map(|(at, n)| Mutation::Delete(at, n)),
        2 => (any::<Index>(), 1usize..300).prop_map(|(at, n)| Mutation::Duplicate(at, n)),
        5 => (any::<Index>(), value).prop_map(|(at, v)| Mutation::Number(at, v)),
    ]
    .boxed()
}

/// The byte spans of the numbers of `text` outside `//` comments.
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        if c == b'/' && text.get(i + 1) == Some(&b'/') {
            while i < text.len() && text[i] != b'\n' {
                i += 1;
            }
        } else if c.is_ascii_digit()
            && !(i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_'))
        {
            let start = if i > 0 && text[i - 1] == b'-' {
                i - 1
            } else {
                i
            };
            while i < text.len()
                && (text[i].is_ascii_alphanumeric() || matches!(text[i], b'.' | b'-' | b'+'))
            {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

fn apply(mut bytes: Vec<u8>, m: &Mutation) -> Vec<u8> {
    if bytes.is_empty() {
        return bytes;
    }
    match m {
        Mutation::FlipBit(at, bit) => {
            let i = at.index(bytes.len());
            bytes[i] ^= 1 << bit;
        }
        Mutation::Delete(at, n) => {
            let i = at.index(bytes.len());
            let end = (i + n).min(bytes.len());
            bytes.drain(i..end);
        }
        Mutation::Duplicate(at, n) => {
            let i = at.index(bytes.len());
            let end = (i + n).min(bytes.len());
            let copy = bytes[i..end].to_vec();
            bytes.splice(end..end, copy);
        }
        Mutation::Number(at, value) => {
            let spans = number_spans(&bytes);
            if !spans.is_empty() {
                let (start, end) = spans[at.index(spans.len())];
                bytes.splice(start..end, value.bytes());
            }
        }
    }
    bytes
}

/// Every scalar of the scenario's JSON form with its `--set` path: fields joined by `.`,
/// list elements as `[i]`; enum variants with fields appear both named and skipped.
fn scalars(v: &Value, prefix: &str, out: &mut Vec<(String, Value)>) {
    let join = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        Value::Object(map) => {
            for (k, inner) in map {
                let variant = k.starts_with(|c: char| c.is_uppercase()) && map.len() == 1;
                if variant {
                    scalars(inner, prefix, out);
                }
                scalars(inner, &join(k), out);
            }
        }
        Value::Array(items) => {
            for (i, inner) in items.iter().enumerate() {
                scalars(inner, &format!("{prefix}[{i}]"), out);
            }
        }
        _ => out.push((prefix.to_string(), v.clone())),
    }
}

/// A shipped scenario: file name, bytes and its scalars with their `--set` paths.
struct Shipped {
    name: String,
    bytes: Vec<u8>,
    scalars: Vec<(String, Value)>,
}

fn shipped() -> Vec<Shipped> {
    let mut files: Vec<PathBuf> = std::fs::read_dir("scenarios")
        .expect("scenarios/")
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    files
        .into_iter()
        .map(|path| {
            let scenario = scenario::load(&path, &[]).expect("a shipped scenario loads");
            let mut found = Vec::new();
            scalars(
                &serde_json::to_value(&scenario).expect("JSON"),
                "",
                &mut found,
            );
            Shipped {
                name: path.file_name().unwrap().to_string_lossy().into_owned(),
                bytes: std::fs::read(&path).expect("readable"),
                scalars: found,
            }
        })
        .collect()
}

/// The path of a `--set` pair: one of the scenario's scalars (an index into them), or an
/// odd path or random text.
type SetPath = Result<Index, String>;

/// The value of a `--set` pair: a token, or the scalar's own value times a factor (for a
/// numeric scalar; the factor itself otherwise), which keeps many cases valid enough to
/// reach the simulation.
#[derive(Clone, Debug)]
enum SetValue {
    Token(String),
    Scaled(f64),
}

fn set_pair() -> BoxedStrategy<(SetPath, SetValue)> {
    let path = prop_oneof![
        8 => any::<Index>().prop_map(Ok),
        2 => select(ODD_PATHS).prop_map(|p| Err(p.to_string())),
        1 => "[a-z_\\[\\]\\.0-9 ]{0,24}".prop_map(Err),
    ];
    let value = prop_oneof![
        4 => select(SPECIAL_NUMBERS).prop_map(|v| SetValue::Token(v.to_string())),
        2 => any::<f64>().prop_map(|x| SetValue::Token(x.to_string())),
        2 => select(WORDS).prop_map(|v| SetValue::Token(v.to_string())),
        1 => "\\PC{0,12}".prop_map(SetValue::Token),
        6 => select(&[0.5, 0.8, 0.95, 1.05, 1.25, 2.0, 10.0, 0.1, -1.0, 1e3, 1e-3][..])
            .prop_map(SetValue::Scaled),
    ];
    (path, value).boxed()
}

/// The `--set PATH=VALUE` text of a generated pair for `shipped`.
fn set_text(shipped: &Shipped, (path, value): &(SetPath, SetValue)) -> String {
    let (path, own) = match path {
        Ok(i) => {
            let (p, v) = &shipped.scalars[i.index(shipped.scalars.len())];
            (p.clone(), v.as_f64())
        }
        Err(p) => (p.clone(), None),
    };
    let value = match value {
        SetValue::Token(t) => t.clone(),
        SetValue::Scaled(f) => format!("{:e}", own.map_or(*f, |x| x * f)),
    };
    format!("{path}={value}")
}

/// A few elements of `element`: none, one, or several, with none and one most often.
fn few<T: Clone + std::fmt::Debug + 'static>(
    element: BoxedStrategy<T>,
    most: usize,
) -> impl Strategy<Value = Vec<T>> {
    prop_oneof![
        2 => Just(Vec::new()),
        2 => proptest::collection::vec(element.clone(), 1),
        1 => proptest::collection::vec(element, 2..=most),
    ]
}

/// How far a case got: refused (by `load`, or by the checks), valid, valid with the
/// simulation built.
#[derive(Clone, Copy, Debug)]
enum Reached {
    Refused,
    Valid,
    Simulated,
}

/// What a case did, or how it went wrong.
type Outcome = Result<Reached, String>;

/// Run one case, as `slrkpm check` would, on `file` with `overrides`.
fn check_case(file: &Path, overrides: &[String]) -> Outcome {
    let label = file.display().to_string();
    let result = scenario::load(file, overrides)
        .map_err(check::CheckError::from)
        .and_then(|s: Scenario| {
            let nodes: f64 = s
                .bodies
                .iter()
                .map(|b| estimated_count(&b.shape, b.spacing))
                .sum();
            if nodes <= MAX_SIMULATED_NODES {
                check::check_scenario(&label, &s, false).map(|report| {
                    let shown = report.to_string();
                    assert!(shown.starts_with(&format!("{label}: valid")), "{shown}");
                    Reached::Simulated
                })
            } else {
                check::check_memory(&label, &s, check::Placement::ONE_PROCESS)
                    .map(|()| Reached::Valid)
            }
        });
    match result {
        Ok(reached) => Ok(reached),
        Err(e) => {
            let msg = e.to_string();
            if msg.trim().is_empty() || msg.lines().count() != 1 || !msg.contains(&label) {
                Err(format!("unclear error message: {msg:?}"))
            } else {
                Ok(Reached::Refused)
            }
        }
    }
}

/// Run `case` on its own thread: its outcome, or the panic or the hang (no answer after
/// [`CASE_TIMEOUT`]) as an error.
fn bounded<T: Send + 'static>(case: impl FnOnce() -> T + Send + 'static) -> Result<T, String> {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(case());
    });
    match rx.recv_timeout(CASE_TIMEOUT) {
        Ok(outcome) => {
            let _ = handle.join();
            Ok(outcome)
        }
        Err(mpsc::RecvTimeoutError::Timeout) => {
            Err(format!("hang: no answer within {CASE_TIMEOUT:?}"))
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            let payload = handle
                .join()
                .expect_err("the case thread ended without answer");
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("panic: {msg}"))
        }
    }
}

fn cases() -> u32 {
    match std::env::var("SLRKPM_FUZZ_CASES") {
        Ok(n) => n
            .parse()
            .unwrap_or_else(|_| panic!("SLRKPM_FUZZ_CASES must be a count, got `{n}`")),
        Err(_) => DEFAULT_CASES,
    }
}

/// Mutated shipped scenarios with generated `--set` pairs: `check` never panics, never
/// hangs, and fails, if it does, with one line naming the file.
#[test]
fn check_survives_mutated_scenarios_and_overrides() {
    let scenarios = shipped();
    let dir = common::scratch("fuzz");
    let counter = AtomicUsize::new(0);
    let hung = AtomicBool::new(false);
    let reached = [
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
    ];
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        max_shrink_iters: 200,
        ..Config::default()
    };
    let start = std::time::Instant::now();
    let strategy = (0..scenarios.len(), few(mutation(), 4), few(set_pair(), 3));
    TestRunner::new(config)
        .run(&strategy, |(which, mutations, sets)| {
            let shipped = &scenarios[which];
            let bytes = mutations.iter().fold(shipped.bytes.clone(), apply);
            let overrides: Vec<String> = sets.iter().map(|p| set_text(shipped, p)).collect();
            let n = counter.fetch_add(1, Ordering::Relaxed);
            let file = dir.join(format!("{n}-{}", shipped.name));
            std::fs::write(&file, &bytes).expect("scratch file");
            let case_file = file.clone();
            let case_overrides = overrides.clone();
            let began = std::time::Instant::now();
            if hung.load(Ordering::Relaxed) {
                // A hang was found: let the shrinking end at once on the case that hung (its
                // thread is still running), instead of waiting out more hangs.
                return Ok(());
            }
            let outcome = bounded(move || check_case(&case_file, &case_overrides))
                .and_then(|outcome| outcome);
            if outcome.as_ref().is_err_and(|e| e.starts_with("hang")) {
                hung.store(true, Ordering::Relaxed);
            }
            let took = began.elapsed();
            if took > SLOW_CASE {
                eprintln!(
                    "fuzz: slow case ({took:.1?}): scenario {}, mutations {mutations:?}, \
                     overrides {overrides:?}",
                    shipped.name
                );
            }
            let _ = std::fs::remove_file(&file);
            let how = outcome.map_err(|e| {
                TestCaseError::fail(format!(
                    "{e}\n  scenario {}, mutations {mutations:?}, overrides {overrides:?}",
                    shipped.name
                ))
            })?;
            reached[how as usize].fetch_add(1, Ordering::Relaxed);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    let [refused, valid, simulated] = reached.map(|n| n.load(Ordering::Relaxed));
    eprintln!(
        "fuzz: {} cases in {:.1} s: {refused} refused with a message, {valid} valid (parsed \
         and validated), {simulated} valid with the simulation built and checked",
        counter.load(Ordering::Relaxed),
        start.elapsed().as_secs_f64()
    );
}

/// The number scanner finds the numbers of the code and none in comments.
#[test]
fn number_spans_skip_comments() {
    let text = b"// 0.5 mm\nScenario(end_time: 80e-6, point: (0.0, -1, 2))";
    let found: Vec<&[u8]> = number_spans(text)
        .into_iter()
        .map(|(a, b)| &text[a..b])
        .collect();
    assert_eq!(found, [&b"80e-6"[..], b"0.0", b"-1", b"2"]);
}

/// The refusal `check` gives `file` with `overrides`, within [`CASE_TIMEOUT`]; the binary
/// prints the same message.
fn refusal(file: &str, overrides: &[&str]) -> String {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let (case_file, case_overrides) = (file.to_string(), overrides.clone());
    let msg = bounded(move || {
        check::check(Path::new(&case_file), &case_overrides, false).map(|r| r.to_string())
    })
    .unwrap_or_else(|e| panic!("{e}"))
    .expect_err("refused")
    .to_string();
    let mut args = vec!["check", file];
    for o in &overrides {
        args.extend(["--set", o]);
    }
    let (code, _, err) = common::slrkpm(&args);
    assert_eq!((code, err.trim()), (1, format!("error: {msg}").as_str()));
    msg
}

/// Found by this fuzzer: a bar at 1 m spacing against its 0.33 mm wall hung in setting up
/// the contact (its kernel summed over some 1e12 of the wall's lattice points). Refused now,
/// naming the spacing.
#[test]
fn coarse_body_against_a_fine_one_is_refused_not_hung() {
    let msg = refusal("scenarios/taylor_copper_130.ron", &["bodies[0].spacing=1"]);
    assert!(
        msg.starts_with(
            "scenarios/taylor_copper_130.ron: bodies[0].spacing: spacing 1 of body `bar`"
        ),
        "{msg}"
    );
    assert!(msg.contains("more than 10"), "{msg}");
}

//! The validation cases of docs/validation.md at their quick size (`tidal validate`): the default
//! solver must pass every gated check (pool at rest, energy, Martin & Moyce 1952), and the
//! paper's WCSPH the energy bound. The tolerances and their reasons are in
//! docs/validation/data/SOURCES.md and in the cases (src/validate/cases.rs).

mod common;

use std::process::Command;

use tidal::validate::{self, Case, Size};

fn run(cases: &[Case], solver: &str) -> validate::Report {
    let ctx = common::ctx();
    let report = validate::run(&ctx, cases, &[solver.to_string()], Size::Quick, &mut |w| eprintln!("validating {w}")).expect("validation run");
    println!("{}", validate::table(&report));
    report
}

#[test]
fn default_solver_passes_the_pool_energy_and_dam_break_cases() {
    let report = run(&Case::all(), "dfsph");
    assert_eq!(report.cases.len(), 3);
    for c in &report.cases {
        assert!(c.passed(), "{} failed with {}:\n{}", c.case, c.solver, validate::table(&report));
    }
    // The charts of the docs come from the same report.
    let dir = tempfile::tempdir().unwrap();
    let files = validate::write(&report, dir.path()).unwrap();
    for name in ["hydrostatic-pressure.png", "energy-energy.png", "dam-break-front.png", "dam-break-height.png", "results.md", "report.json"] {
        assert!(files.iter().any(|f| f.ends_with(name)), "{name} not written: {files:?}");
    }
}

#[test]
fn paper_solver_never_gains_energy() {
    let report = run(&[Case::Energy], "wcsph");
    assert!(report.passed(), "{}", validate::table(&report));
    let peak = report.cases[0].checks[0].value;
    assert!(peak <= 1.01, "WCSPH energy rose to {peak} E0");
}

#[test]
fn cli_reports_checks_and_rejects_unknown_cases() {
    let bin = env!("CARGO_BIN_EXE_tidal");
    let out = Command::new(bin).args(["validate", "no-such-case"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such-case") && err.contains("dam-break"), "{err}");
    let out = Command::new(bin).args(["validate", "energy", "--size", "huge"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--size"));
}

#[test]
fn bench_dambreak_reports_each_solver() {
    let bin = env!("CARGO_BIN_EXE_tidal");
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("cost.json");
    let chart = dir.path().join("cost.png");
    let out = Command::new(bin)
        .args(["bench", "dambreak", "--particles", "1200", "--seconds", "0.1", "--json"])
        .arg(&json)
        .arg("--chart")
        .arg(&chart)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("simulation.solver=dfsph") && stdout.contains("simulation.solver=wcsph"), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        assert!(r["substeps"].as_u64().unwrap() > 0);
        assert!(r["wall_per_simulated_s"].as_f64().unwrap() > 0.0);
        let e = r["density_error_mean"].as_f64().unwrap();
        assert!(e.is_finite() && e >= 0.0);
    }
    assert!(image::open(&chart).is_ok());
}

//! Validation against physics and experiment (docs/validation.md). `tidal validate` runs each
//! case with each solver, measures what the analytical solution or the published experiment
//! reports, checks it within the stated tolerances, and draws the charts with `crate::chart`.
//! Tests run the `Quick` size of every case; the `Full` size is what docs/validation.md shows.

pub mod cases;
pub mod cost;
pub mod data;
pub mod measure;
pub mod runner;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Result, TidalError};
use crate::gpu::GpuContext;

/// A validation case; its name is the CLI's (`tidal validate dam-break`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, strum::Display, strum::EnumString, strum::EnumIter, strum::IntoStaticStr, Serialize)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "kebab-case")]
pub enum Case {
    /// A pool at rest: pressure against depth, settling speed, surface, bottom pressure.
    Hydrostatic,
    /// A dam break in a closed tank: kinetic + potential + internal energy never rises.
    Energy,
    /// Martin and Moyce 1952 (n^2 = 2): surge front and residual column against the tables.
    DamBreak,
}

impl Case {
    pub fn all() -> Vec<Case> {
        use strum::IntoEnumIterator;
        Case::iter().collect()
    }
}

/// How big a run: `Quick` for tests and lavapipe (a few thousand particles), `Full` for the
/// documented results.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Size {
    Quick,
    Full,
}

/// One checked quantity of a case.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub what: String,
    pub value: f64,
    /// The tolerance in words, e.g. "<= 1.01".
    pub limit: String,
    pub pass: bool,
    /// Whether a failure fails the case; false for numbers shown side by side only (the
    /// paper's WCSPH against experiment, dissipated energy).
    pub gate: bool,
}

impl Check {
    pub fn at_most(what: impl Into<String>, value: f64, limit: f64) -> Check {
        Check { what: what.into(), value, limit: format!("<= {}", fmt_num(limit)), pass: value <= limit, gate: true }
    }

    /// A number reported without a tolerance.
    pub fn report(what: impl Into<String>, value: f64) -> Check {
        Check { what: what.into(), value, limit: "-".into(), pass: true, gate: false }
    }

    /// The same check, shown but not gating.
    pub fn ungated(mut self) -> Check {
        self.gate = false;
        self
    }
}

/// What a chart series is: tidal's result (a line), a measurement (markers) or an analytical
/// solution or bound (dashed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CurveKind {
    Simulated,
    Measured,
    Analytical,
}

/// A named series of (x, y) points for the case's charts.
#[derive(Clone, Debug, Serialize)]
pub struct Curve {
    pub name: String,
    pub kind: CurveKind,
    pub points: Vec<(f64, f64)>,
}

/// The result of one case with one solver.
#[derive(Clone, Debug, Serialize)]
pub struct CaseReport {
    pub case: Case,
    pub solver: String,
    pub particles: u32,
    pub substeps: u64,
    pub sim_wall_s: f64,
    pub simulated_s: f64,
    pub checks: Vec<Check>,
    /// Chart series by chart name ("front", "height", "energy", "pressure", ...).
    pub curves: Vec<(String, Curve)>,
}

impl CaseReport {
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.pass || !c.gate)
    }
}

/// Everything `tidal validate` ran.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub device: String,
    pub size: Size,
    pub cases: Vec<CaseReport>,
}

impl Report {
    pub fn passed(&self) -> bool {
        self.cases.iter().all(CaseReport::passed)
    }
}

pub(crate) fn fmt_num(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}").trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Runs `cases` with each of `solvers` (scene values of `simulation.solver`; an empty entry
/// keeps the scene's own) at `size`.
pub fn run(ctx: &GpuContext, cases: &[Case], solvers: &[String], size: Size, progress: &mut dyn FnMut(&str)) -> Result<Report> {
    let mut out = Vec::new();
    for &case in cases {
        for solver in solvers {
            progress(&format!("{case} ({})", if solver.is_empty() { "scene's solver" } else { solver }));
            out.push(cases::run_case(ctx, case, solver, size)?);
        }
    }
    Ok(Report { device: ctx.info.name.clone(), size, cases: out })
}

/// The checks of a report as a plain-text table.
pub fn table(report: &Report) -> String {
    let mut s = format!("validation on {} ({:?} size)\n", report.device, report.size);
    s += &format!("{:<12} {:<8} {:<58} {:>12}  {:<14} {}\n", "case", "solver", "check", "value", "limit", "");
    for c in &report.cases {
        for k in &c.checks {
            s += &format!(
                "{:<12} {:<8} {:<58} {:>12}  {:<14} {}\n",
                c.case.to_string(),
                c.solver,
                k.what,
                fmt_num(k.value),
                k.limit,
                verdict(k)
            );
        }
    }
    let failed = report.cases.iter().flat_map(|c| &c.checks).filter(|k| !k.pass && k.gate).count();
    s += &format!("{} checks, {} failed\n", report.cases.iter().map(|c| c.checks.len()).sum::<usize>(), failed);
    s
}

fn verdict(k: &Check) -> &'static str {
    match (k.pass, k.gate) {
        (_, false) if k.limit == "-" => "",
        (true, false) => "(within; not gated)",
        (false, false) => "(outside; not gated)",
        (true, true) => "ok",
        (false, true) => "FAIL",
    }
}

/// Writes `report.json`, `results.md` and every chart (`<case>-<chart>.png`) into `dir`; returns the files.
pub fn write(report: &Report, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| TidalError::io(dir, e))?;
    let mut files = Vec::new();
    let json = serde_json::to_string_pretty(report).map_err(|e| TidalError::Other(format!("validation report: {e}")))?;
    let path = dir.join("report.json");
    crate::output::atomic::write_atomic(&path, json.as_bytes())?;
    files.push(path);
    let path = dir.join("results.md");
    crate::output::atomic::write_atomic(&path, markdown(report).as_bytes())?;
    files.push(path);
    for (name, img) in cases::charts(report)? {
        let path = dir.join(format!("{name}.png"));
        crate::chart::save_png(&img, &path)?;
        files.push(path);
    }
    Ok(files)
}

/// The checks as a Markdown table (docs/validation.md includes it).
pub fn markdown(report: &Report) -> String {
    let mut s = format!("Measured on {} at the `{:?}` size.\n\n", report.device, report.size).replace("`Quick`", "`quick`").replace("`Full`", "`full`");
    s += "| case | solver | particles | substeps | wall s | check | value | limit | |\n|---|---|---|---|---|---|---|---|---|\n";
    for c in &report.cases {
        for (i, k) in c.checks.iter().enumerate() {
            let head = if i == 0 {
                format!("{} | {} | {} | {} | {:.1}", c.case, c.solver, c.particles, c.substeps, c.sim_wall_s)
            } else {
                " | | | |".to_string()
            };
            s += &format!("| {head} | {} | {} | {} | {} |\n", k.what.replace('|', "\\|"), fmt_num(k.value), k.limit.replace('|', "\\|"), match verdict(k) { "FAIL" => "**fail**", v => v });
        }
    }
    s
}

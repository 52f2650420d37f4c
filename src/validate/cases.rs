//! The validation cases: their scenes (in the experiments' own geometry), measurements, checks
//! with the tolerances of docs/validation/data/SOURCES.md and the issue, and charts.

use std::collections::BTreeMap;

use image::RgbImage;

use super::measure::{boundary_forces, boundary_loads, column_height, continuum_loads, front, gauge, interpolate, mass_depth, max_speed, pool_surface, wall_pressures};
use super::runner::simulate;
use super::{data, Case, CaseReport, Check, Curve, CurveKind, Report, Size};
use crate::chart::{Axis, LineChart, Mark};
use crate::cpu::energy::energy_of;
use crate::error::Result;
use crate::gpu::GpuContext;
use crate::scene::Scene;

/// Runs one case with one solver (`""` keeps the scene's solver).
pub fn run_case(ctx: &GpuContext, case: Case, solver: &str, size: Size) -> Result<CaseReport> {
    match case {
        Case::Hydrostatic => hydrostatic(ctx, solver, size),
        Case::Energy => energy(ctx, solver, size),
        Case::DamBreak => dam_break(ctx, solver, size),
    }
}

/// The solver override, and spray, foam and bubbles off: they are drawn, never felt by the
/// fluid (`[diffuse]`), so a physics check does not pay for them.
fn overrides(solver: &str) -> Vec<String> {
    let mut v = vec!["diffuse.enabled=false".to_string()];
    if !solver.is_empty() {
        v.push(format!("simulation.solver={solver}"));
    }
    v
}

fn report(case: Case, scene: &Scene, info: &super::runner::RunInfo, frames: u32) -> CaseReport {
    CaseReport {
        case,
        solver: solver_of(scene),
        particles: info.particles,
        substeps: info.substeps,
        sim_wall_s: info.sim_wall_s,
        simulated_s: f64::from(frames.saturating_sub(1)) / f64::from(info.fps),
        checks: Vec::new(),
        curves: Vec::new(),
    }
}

fn curve(chart: &str, name: impl Into<String>, kind: CurveKind, points: Vec<(f64, f64)>) -> (String, Curve) {
    (chart.to_string(), Curve { name: name.into(), kind, points })
}

/// Martin & Moyce's column width a (m) and the slab's lattice layers across the channel.
const MM_A: f64 = 0.05715;
const MM_NZ: usize = 4;

/// Martin & Moyce 1952, n^2 = 2 (docs/validation/data/SOURCES.md section 1): a column a wide and
/// 2a high at the back wall of a 16a channel, a slab of 4 lattice layers with free-slip walls
/// (the experiment is a plane flow: no-slip faces 4 spacings apart would be tidal's friction). Quick: a/24 (4,608
/// particles) to T = 3.4 (Table 2); full: a/48 (18,432) to T = 10.6 (Figure 3).
fn dam_break(ctx: &GpuContext, solver: &str, size: Size) -> Result<CaseReport> {
    let (per_a, frames) = match size {
        Size::Quick => (24.0, 37),
        Size::Full => (48.0, 114),
    };
    let s = MM_A / per_a;
    let zmax = MM_NZ as f64 * s;
    let text = format!(
        "name = \"martin_moyce_1952_n2_2\"\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{}, 0.25, {zmax}]\nslip = \"free-slip\"\n\
         [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [{MM_A}, {}, {zmax}]\n[simulation]\nspacing = {s}\n\
         [output]\nfps = 200.0\nframes = {frames}\n",
        16.0 * MM_A,
        2.0 * MM_A
    );
    let scene = Scene::from_toml_str(&text, "validate:dam-break", &overrides(solver))?;
    let g = 9.81f64;
    let (mut z, mut h, mut ritter_excess) = (Vec::new(), Vec::new(), f64::MIN);
    let info = simulate(ctx, &scene, frames, |_, t, info, st| {
        let class: Vec<f32> = st.normal.iter().map(|n| n[3]).collect();
        let big_t = t * (2.0 * g / MM_A).sqrt();
        let tau = t * (g / MM_A).sqrt();
        if let Some(x) = front(&st.pos, &class, MM_A as f32, MM_NZ, info.spacing) {
            z.push((big_t, x / MM_A));
            ritter_excess = ritter_excess.max(x / MM_A - (1.0 + 2.0 * big_t));
        }
        if let Some(y) = column_height(&st.pos, &class, 0.0, info.params.h, info.spacing) {
            h.push((tau, y / (2.0 * MM_A)));
        }
        Ok(())
    })?;
    let mut r = report(Case::DamBreak, &scene, &info, frames);
    // Table 2, gated for T >= 1.19 (earlier points mostly reflect the release: SOURCES.md 6).
    let table2 = data::pairs(data::MM_FRONT, 0, 1);
    let gated: Vec<(f64, f64)> = table2.iter().copied().filter(|p| p.0 >= 1.19).collect();
    let (worst, rms, compared) = front_errors(&z, &gated, 0.0);
    r.checks.push(Check::at_most(format!("front vs Table 2 (T >= 1.19, {compared} points): max |Z - Z_exp| / Z_exp"), worst, 0.10));
    r.checks.push(Check::at_most("front vs Table 2: RMS of the relative errors", rms, 0.06));
    r.checks.push(Check { what: format!("Table 2 points compared (of {})", gated.len()), value: compared as f64, limit: format!("= {}", gated.len()), pass: compared == gated.len(), gate: true });
    // The experiment's clock: its release is not instantaneous, so its t = 0 is not the instant
    // the column is free (SOURCES.md 6). The least-squares time offset of tidal's front against
    // the gated points says how much of the error a later origin explains (reported only), and
    // the same tolerances are checked with the offset Lethe's published comparison with this
    // table uses, T_exp = T + 0.175 (chaos-polymtl/lethe, examples/multiphysics/dam-break/
    // dam-break-2d.py, `time_correction`): fixed by another code's authors, not fitted here.
    let best = best_offset(&z, &gated);
    r.checks.push(Check::report("least-squares time offset of tidal's front, T_exp - T (Table 2, T >= 1.19)", best));
    let (worst_l, rms_l, _) = front_errors(&z, &gated, LETHE_OFFSET);
    r.checks.push(Check::at_most("front vs Table 2, Lethe's origin T_exp = T + 0.175: max relative error", worst_l, 0.10));
    r.checks.push(Check::at_most("front vs Table 2, Lethe's origin: RMS of the relative errors", rms_l, 0.06));
    // 1e-3 a: float rounding of the front at release, where Z = 1 exactly.
    r.checks.push(Check::at_most("front beyond Ritter's inviscid bound Z = 1 + 2T (max Z - 1 - 2T)", ritter_excess, 1e-3));
    let table6 = data::pairs(data::MM_HEIGHT, 0, 1);
    let mut hworst: f64 = 0.0;
    let mut hn = 0;
    for &(tau, he) in table6.iter().filter(|p| p.0 <= 3.44) {
        if let Some(hs) = interpolate(&h, tau) {
            hworst = hworst.max((hs - he).abs());
            hn += 1;
        }
    }
    r.checks.push(Check::at_most(format!("residual column vs Table 6 (tau <= 3.44, {hn} points): max |H - H_exp|"), hworst, 0.05));
    if size == Size::Full {
        let fig3: Vec<(f64, f64)> =
            data::rows(data::MM_FIG3).into_iter().filter(|r| (r[0] - MM_A).abs() < 1e-4 && r[1] > 3.33).map(|r| (r[1], r[2])).collect();
        let mut fw: f64 = 0.0;
        for &(t, ze) in &fig3 {
            if let Some(zs) = interpolate(&z, t) {
                fw = fw.max(((zs - ze) / ze).abs());
            }
        }
        r.checks.push(Check::at_most("front vs Figure 3 (3.33 < T <= 9.24): max relative error", fw, 0.15));
    }
    ungate_paper_solver(&mut r, &["Ritter"]);
    let label = r.solver.clone();
    let tmax = z.last().map(|p| p.0).unwrap_or(3.4);
    let shifted: Vec<(f64, f64)> = z.iter().map(|&(t, x)| (t + LETHE_OFFSET, x)).filter(|p| p.0 <= tmax).collect();
    r.curves.push(curve("front", format!("tidal {label}"), CurveKind::Simulated, z));
    r.curves.push(curve("front", format!("tidal {label}, T + 0.175 (Lethe's origin)"), CurveKind::Simulated, shifted));
    r.curves.push(curve("front", "Martin & Moyce 1952, Table 2", CurveKind::Measured, table2));
    let fig3: Vec<(f64, f64)> =
        data::rows(data::MM_FIG3).into_iter().filter(|r| (r[0] - MM_A).abs() < 1e-4 && r[1] <= tmax).map(|r| (r[1], r[2])).collect();
    r.curves.push(curve("front", "Martin & Moyce 1952, Figure 3", CurveKind::Measured, fig3));
    r.curves.push(curve("front", "Ritter (inviscid) Z = 1 + 2T", CurveKind::Analytical, vec![(0.0, 1.0), (tmax, 1.0 + 2.0 * tmax)]));
    r.curves.push(curve("height", format!("tidal {label}"), CurveKind::Simulated, h));
    r.curves.push(curve("height", "Martin & Moyce 1952, Table 6", CurveKind::Measured, table6));
    Ok(r)
}

/// Lethe's time origin for Martin & Moyce's Table 2 (T added to the simulation's T).
const LETHE_OFFSET: f64 = 0.175;

/// Relative errors of a simulated front `z` (T, Z) against measured points, with the simulated
/// time shifted by `offset` (tidal's front at T - offset is compared with the point at T): the
/// largest, the RMS and the number of points inside the simulated range.
fn front_errors(z: &[(f64, f64)], points: &[(f64, f64)], offset: f64) -> (f64, f64, usize) {
    let (mut worst, mut sq, mut n) = (0.0f64, 0.0, 0usize);
    for &(t, ze) in points {
        if let Some(zs) = interpolate(z, t - offset) {
            let e = (zs - ze) / ze;
            worst = worst.max(e.abs());
            sq += e * e;
            n += 1;
        }
    }
    (worst, (sq / n.max(1) as f64).sqrt(), n)
}

/// The time offset (in T, from -0.5 to 0.5 by 0.005) that minimises the RMS relative error of
/// `front_errors`.
fn best_offset(z: &[(f64, f64)], points: &[(f64, f64)]) -> f64 {
    (-100..=100)
        .map(|k| f64::from(k) * 0.005)
        .map(|o| (o, front_errors(z, points, o)))
        .filter(|(_, e)| e.2 == points.len())
        .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map_or(f64::NAN, |(o, _)| o)
}

/// The paper's WCSPH is shown side by side with the default solver: its numbers against
/// experiment and the pool are reported, not gated (its equations are the paper's, kept for
/// reproduction), except for the checks named in `keep` (bounds any solver must respect).
fn ungate_paper_solver(r: &mut CaseReport, keep: &[&str]) {
    if r.solver != "wcsph" {
        return;
    }
    for c in &mut r.checks {
        if !keep.iter().any(|k| c.what.contains(k)) {
            c.gate = false;
        }
    }
}

/// Whether the solver has an equation of state whose internal energy is part of the total.
fn has_eos(scene: &Scene) -> bool {
    solver_of(scene) == "wcsph"
}

/// The solver a scene runs.
fn solver_of(scene: &Scene) -> String {
    scene.simulation.solver.to_string()
}

/// A dam break in the closed `dam_break` tank at the scene's defaults: the total of kinetic,
/// potential and (for WCSPH) the equation of state's internal energy must never rise more than
/// 1 % above its initial value. Quick: 4,000 particles for 0.67 s (the front hits the far wall);
/// full: 32,768 particles for 1.5 s.
fn energy(ctx: &GpuContext, solver: &str, size: Size) -> Result<CaseReport> {
    let (n, frames) = match size {
        Size::Quick => (4000, 21),
        Size::Full => (32768, 46),
    };
    let src = Scene::builtin_source("dam_break").unwrap_or_default();
    let mut sets = overrides(solver);
    sets.push(format!("simulation.particles={n}"));
    sets.push("output.fps=30.0".into());
    let scene = Scene::from_toml_str(src, "validate:energy", &sets)?;
    let eos = has_eos(&scene);
    let (mut k, mut p, mut u, mut tot) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut e0 = 0.0;
    let info = simulate(ctx, &scene, frames, |f, t, info, st| {
        let mut e = energy_of(&info.params, &st.pos, &st.vel, &st.dens);
        if !eos {
            e.internal = 0.0;
        }
        if f == 0 {
            e0 = e.total();
        }
        k.push((t, e.kinetic / e0));
        p.push((t, e.potential / e0));
        u.push((t, e.internal / e0));
        tot.push((t, e.total() / e0));
        Ok(())
    })?;
    let mut r = report(Case::Energy, &scene, &info, frames);
    let peak = tot.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    r.checks.push(Check::at_most(
        if eos { "largest (K + P + U) / E0 over the run" } else { "largest (K + P) / E0 over the run (incompressible: no U)" },
        peak,
        1.01,
    ));
    r.checks.push(Check::report("final total / E0 (energy dissipated)", tot.last().map(|p| p.1).unwrap_or(1.0)));
    let s = r.solver.clone();
    r.curves.push(curve("energy", format!("{s} kinetic K"), CurveKind::Simulated, k));
    r.curves.push(curve("energy", format!("{s} potential P"), CurveKind::Simulated, p));
    if eos {
        r.curves.push(curve("energy", format!("{s} internal U"), CurveKind::Simulated, u));
    }
    r.curves.push(curve("energy", format!("{s} total"), CurveKind::Simulated, tot));
    Ok(r)
}

/// A pool 0.25 m deep released at rest: after 1 s every particle is slower than 2 cm/s, none
/// stands more than one spacing above the free surface, the bottom pressure is within 2 % of
/// rho g H, and the pressure on the side walls follows rho g d. Quick: 8 x 20 x 8 lattice
/// (s = 12.5 mm); full: 24 x 30 x 24 (s = 8.3 mm).
///
/// Pressure is measured as a gauge on the wall measures it: the force of the fluid on the floor
/// over the floor's area, and on the four side walls in bands of 2 rows (quick) or 3 rows (full)
/// over the bands' area, averaged over the last 0.2 s (5 frames), from the read-back state
/// alone (positions, densities, pressures):
/// - DFSPH: on its boundary particles (`measure::boundary_forces`, the reaction of the
///   solves' pressure term);
/// - WCSPH: the reaction of its continuum walls' push (`measure::continuum_loads`).
///
/// The particles' own pressures are not what a gauge reads on the disordered packing the lattice
/// melts into (docs/physics.md, "Bottom pressure"): their centre-line fit at the floor is
/// reported, not gated. The reference is the weight of the fluid above per area, rho0 g d with
/// d the depth of that fluid at rest density (`measure::mass_depth`); at the floor d = H = N m /
/// (rho0 A).
fn hydrostatic(ctx: &GpuContext, solver: &str, size: Size) -> Result<CaseReport> {
    let (layers, across, rows) = match size {
        Size::Quick => (20.0, 8.0, 2.0),
        Size::Full => (30.0, 24.0, 3.0),
    };
    let depth = 0.25f64;
    let s = depth / layers;
    let w = across * s;
    let frames = 21;
    let averaged = 5;
    let text = format!(
        "name = \"hydrostatic\"\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{w}, 0.35, {w}]\n\
         [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [{w}, {depth}, {w}]\n[simulation]\nspacing = {s}\n\
         [output]\nfps = 20.0\nframes = {frames}\n"
    );
    let scene = Scene::from_toml_str(&text, "validate:hydrostatic", &overrides(solver))?;
    let dfsph = solver_of(&scene) == "dfsph";
    let mut speeds = Vec::new();
    let mut last = None;
    // Sums over the averaged frames: bottom pressure, per band (y, p, reference depth), and the
    // particles' own pressure fitted at the floor.
    let (mut bottom_sum, mut sph_sum) = (0.0f64, 0.0f64);
    let mut bands: Vec<(f64, f64, f64)> = Vec::new();
    let mut top = None;
    let mut bnd = None;
    let info = simulate(ctx, &scene, frames, |f, t, info, st| {
        speeds.push((t, max_speed(&st.vel)));
        if f + averaged >= frames {
            let (mass, rho0) = (f64::from(info.params.mass), f64::from(info.params.rest_density));
            let loads = if dfsph {
                let b = bnd.get_or_insert_with(|| crate::cpu::dfsph::Boundary::new(&info.params, &info.boundary));
                let kappa: Vec<f32> = st.dens.iter().map(|d| d[1] / info.params.rest_density).collect();
                boundary_loads(&b.pos, &boundary_forces(&info.params, &st.pos, &kappa, b))
            } else {
                continuum_loads(&info.params, &info.table, &st.pos, &st.dens)
            };
            // Bands up to the lower of the free surface and H, fixed at the first averaged frame.
            let top = *top.get_or_insert_with(|| {
                let h = st.pos.len() as f64 * mass / rho0 / (w * w);
                pool_surface(&st.pos, 0.0, info.spacing).0.min(h)
            });
            let (bottom, prof) = wall_pressures(&loads, w, w, 0.0, rows * f64::from(info.spacing), top);
            bottom_sum += bottom;
            if bands.is_empty() {
                bands = prof.iter().map(|&(y, _)| (y, 0.0, 0.0)).collect();
            }
            for (acc, (y, p)) in bands.iter_mut().zip(prof) {
                acc.1 += p;
                acc.2 += mass_depth(&st.pos, y, mass, rho0, w * w);
            }
            sph_sum += linear_fit(&centre_line(info, st, w)).0;
        }
        if f + 1 == frames {
            last = Some((info.clone(), st.clone()));
        }
        Ok(())
    })?;
    let mut r = report(Case::Hydrostatic, &scene, &info, frames);
    let Some((info, st)) = last else { return Ok(r) };
    let rho0 = f64::from(info.params.rest_density);
    let g = f64::from(info.params.gravity[1]).abs();
    let n = averaged.min(frames) as f64;
    let hmass = st.pos.len() as f64 * f64::from(info.params.mass) / rho0 / (w * w);
    let (surface, above) = pool_surface(&st.pos, 0.0, info.spacing);
    let rgh = rho0 * g * hmass;
    // (reference depth d, measured p) per band.
    let profile: Vec<(f64, f64)> = bands.iter().map(|&(_, p, d)| (d / n, p / n)).collect();
    let bottom = bottom_sum / n;
    let dev = profile.iter().map(|&(d, p)| (p - rho0 * g * d).abs()).fold(0.0, f64::max) / rgh;
    r.checks.push(Check::at_most("largest speed after 1 s, m/s", speeds.last().map(|p| p.1).unwrap_or(0.0), 0.02));
    r.checks.push(Check::at_most("highest particle above the free surface / spacing", above / f64::from(info.spacing), 1.0));
    r.checks.push(Check::at_most("|bottom pressure - rho g H| / (rho g H) (floor force / area, last 0.2 s)", (bottom - rgh).abs() / rgh, 0.02));
    r.checks.push(Check::at_most(format!("side walls: max |p(d) - rho g d| / (rho g H), {} bands of {rows} rows", profile.len()), dev, 0.05));
    r.checks.push(Check::report("particles' own SPH pressure, centre-line fit at the floor / (rho g H)", sph_sum / n / rgh));
    r.checks.push(Check::report("free surface (median column top) / H, H = N m / (rho0 A)", surface / hmass));
    ungate_paper_solver(&mut r, &[]);
    let s = r.solver.clone();
    r.curves.push(curve("pressure", format!("tidal {s}, side walls"), CurveKind::Simulated, profile.iter().map(|&(d, p)| (d, p / 1000.0)).collect()));
    r.curves.push(curve("pressure", format!("tidal {s}, floor"), CurveKind::Measured, vec![(hmass, bottom / 1000.0)]));
    r.curves.push(curve("pressure", "rho g d", CurveKind::Analytical, vec![(0.0, 0.0), (hmass, rgh / 1000.0)]));
    r.curves.push(curve("settling", format!("tidal {s}"), CurveKind::Simulated, speeds));
    Ok(r)
}

/// The particles' own pressures: their Shepard interpolation (`measure::gauge`, SOURCES.md
/// section 5) at points down the pool's centre line one spacing apart, where the kernel support
/// is inside the fluid (wetted fraction above 0.75), as (y, p).
fn centre_line(info: &super::runner::RunInfo, st: &crate::sim::GpuState, w: f64) -> Vec<(f64, f64)> {
    let hh = f64::from(info.params.h);
    let mass = f64::from(info.params.mass);
    let (surface, _) = pool_surface(&st.pos, 0.0, info.spacing);
    let mut profile = Vec::new();
    let mut y = hh;
    while y <= surface - hh {
        if let Some((p, wet)) = gauge(&st.pos, &st.dens, [w / 2.0, y, w / 2.0], hh, mass) {
            if wet > 0.75 {
                profile.push((y, p));
            }
        }
        y += f64::from(info.spacing);
    }
    profile
}

/// Least-squares line y = a + b x through the points.
fn linear_fit(pts: &[(f64, f64)]) -> (f64, f64) {
    let n = pts.len() as f64;
    if n < 2.0 {
        return (pts.first().map(|p| p.1).unwrap_or(0.0), 0.0);
    }
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + (p.0 - mx) * (p.1 - my), a.1 + (p.0 - mx) * (p.0 - mx)));
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
}

/// Axis captions of each chart: (title, x, y).
fn chart_axes(chart: &str) -> (&'static str, &'static str, &'static str) {
    match chart {
        "front" => ("Dam break (Martin & Moyce 1952, n^2 = 2): surge front", "T = t sqrt(2g/a)", "Z = x / a"),
        "height" => ("Dam break (Martin & Moyce 1952, n^2 = 2): residual column", "tau = t sqrt(g/a)", "H = eta / (2a)"),
        "energy" => ("Dam break in a closed tank: energy / initial energy", "t [s]", "E / E0"),
        "pressure" => ("Pool after 1 s: wall pressure (fluid force / area) against depth", "depth d = weight above / (rho0 g A) [m]", "p [kPa]"),
        "settling" => ("Pool released at rest: largest speed", "t [s]", "max |v| [m/s]"),
        _ => ("", "x", "y"),
    }
}

/// One chart per (case, chart name), every solver's curves and the reference curves once.
pub fn charts(report: &Report) -> Result<Vec<(String, RgbImage)>> {
    let mut by: BTreeMap<String, Vec<Curve>> = BTreeMap::new();
    for c in &report.cases {
        for (chart, cv) in &c.curves {
            let key = format!("{}-{chart}", c.case);
            let list = by.entry(key).or_default();
            if cv.kind == CurveKind::Simulated || !list.iter().any(|e| e.name == cv.name) {
                list.push(cv.clone());
            }
        }
    }
    let mut out = Vec::new();
    for (key, curves) in by {
        let chart = key.split_once('-').map(|(_, c)| c).unwrap_or("");
        let chart = key.strip_prefix("dam-break-").unwrap_or(chart);
        let (title, x, y) = chart_axes(chart);
        let mut lc = LineChart::new(title, Axis::linear(x), Axis::linear(y)).subtitle(format!("{} ({:?} size)", report.device, report.size));
        for c in curves {
            let mark = match c.kind {
                CurveKind::Simulated => Mark::Line,
                CurveKind::Measured => Mark::Points,
                CurveKind::Analytical => Mark::Dashed,
            };
            lc = lc.add(c.name, c.points, mark);
        }
        out.push((key, lc.render(960, 540)?));
    }
    Ok(out)
}

//! DFSPH on the GPU against its CPU twins (`cpu::dfsph`), on lavapipe with
//! `simulation.backend = "gpu"`: each stage (factor, divergence, nonpressure, pressure, then the
//! shared integrate) on the same seeded input, a controlled run of a few frames substep for
//! substep, two GPU runs bit for bit, and `tidal render tiny` end to end.
//!
//! Tolerances. Both sides sum the same terms in the same order in f32; the GPU may fuse
//! multiply-adds (about one ulp per term). Single-pass stages (factor, Akinci normals,
//! nonpressure) are held to 1e-4 of the largest magnitude, as tests/gpu_stages.rs does. A solve
//! runs tens of Jacobi iterations, each feeding its ulp differences into the next, so the solves'
//! velocities and kappa are held to 1e-3 of the largest magnitude (a wrong term, a missing
//! neighbour or an iteration too many or too few moves them by far more). Iteration counts must
//! be equal: both sides reduce the error in the same tree order, so they only differ if an error
//! lands within a few ulps of its threshold. Over frames, positions drift apart through the
//! chaotic dynamics by rounding alone; after 3 frames of a falling column they must agree to
//! 1e-4 m (a particle spacing is 2.5e-2 m).

mod common;

use common::ctx;
use tidal::cpu::dfsph::{self, Boundary};
use tidal::cpu::{self, CpuSim};
use tidal::gpu::readback::read_buffer;
use tidal::gpu::timer::Recorder;
use tidal::gpu::types::{DfsphStats, SimParams};
use tidal::gpu::GpuContext;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation, Stage};

/// A column of 12 x 12 x 6 particles (spacing 2.5 cm) at the back of a box 4 widths long, with
/// the solver's keys given.
fn setup_of(overrides: &[&str]) -> SimSetup {
    let (w, nx, nz) = (0.3f32, 12u32, 6u32);
    let s = w / nx as f32;
    let text = format!(
        "name = \"column\"\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{}, {}, {}]\n\
         [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [{w}, {w}, {}]\n[simulation]\nspacing = {s}\nbackend = \"gpu\"\n",
        4.0 * w,
        2.0 * w,
        nz as f32 * s,
        nz as f32 * s
    );
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scene = Scene::from_toml_str(&text, "test", &o).expect("scene");
    SimSetup::from_scene(&scene, u64::MAX).expect("setup")
}

fn twin(setup: &SimSetup) -> CpuSim {
    let mut t = CpuSim::new(setup.params, setup.pos.clone(), setup.vel.clone()).with_boundary(&setup.boundary);
    t.table = setup.table;
    t.step_cfg = setup.step;
    t
}

struct Rng(u64);

impl Rng {
    fn f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f32()
    }
}

/// Positions, velocities and the two warm starts of a perturbed state.
type State = (Vec<[f32; 4]>, Vec<[f32; 4]>, Vec<f32>, Vec<f32>);

/// The lattice jittered by up to 0.3 spacings (inside the domain), velocities up to 0.5 m/s
/// per component, warm starts up to 0.2 m^2/s^2.
fn perturbed(setup: &SimSetup, seed: u64) -> State {
    let p = &setup.params;
    let mut rng = Rng(seed);
    let j = 0.3 * p.spacing;
    let pos: Vec<[f32; 4]> = setup
        .pos
        .iter()
        .map(|x| {
            let mut y = *x;
            for (a, c) in y.iter_mut().enumerate().take(3) {
                *c = (*c + rng.range(-j, j)).clamp(p.domain_min[a] + 1e-4, p.domain_max[a] - 1e-4);
            }
            y
        })
        .collect();
    let vel = pos.iter().map(|_| [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), 0.0]).collect();
    let kappa = pos.iter().map(|_| rng.range(-0.05, 0.2)).collect();
    let kappa_v = pos.iter().map(|_| rng.range(-0.05, 0.2)).collect();
    (pos, vel, kappa, kappa_v)
}

fn run_stage(ctx: &GpuContext, sim: &Simulation, stage: Stage) {
    let mut rec = Recorder::untimed(ctx, "test");
    sim.encode_stage(&mut rec, stage).unwrap();
    rec.submit();
    ctx.wait().unwrap();
}

fn stats(ctx: &GpuContext, sim: &Simulation) -> DfsphStats {
    read_buffer::<DfsphStats>(ctx, &sim.buffers.dfsph_stats, 1).unwrap()[0]
}

fn max_diff(a: &[f32], b: &[f32]) -> (f32, f32) {
    a.iter().zip(b).fold((0.0f32, 0.0f32), |(d, m), (x, y)| (d.max((x - y).abs()), m.max(y.abs())))
}

fn max_diff4(a: &[[f32; 4]], b: &[[f32; 4]]) -> (f32, f32) {
    let fa: Vec<f32> = a.iter().flat_map(|v| v[..3].to_vec()).collect();
    let fb: Vec<f32> = b.iter().flat_map(|v| v[..3].to_vec()).collect();
    max_diff(&fa, &fb)
}

fn stages_match(overrides: &[&str]) {
    let ctx = ctx();
    let setup = setup_of(overrides);
    let p: SimParams = setup.params;
    let n = p.num_particles as usize;
    assert!((500..=2000).contains(&n) && p.num_boundary > 0, "{n} particles, {} boundary", p.num_boundary);
    let sim = Simulation::new(&ctx, &setup).unwrap();
    assert!(!sim.on_cpu(), "backend = gpu runs DFSPH on the GPU");
    let (pos, vel, kappa, kappa_v) = perturbed(&setup, 11);
    sim.upload(&ctx, &pos, &vel);
    let b = &sim.buffers;
    ctx.queue.write_buffer(&b.kappa, 0, bytemuck::cast_slice(&kappa));
    ctx.queue.write_buffer(&b.kappa_v, 0, bytemuck::cast_slice(&kappa_v));
    let bnd = Boundary::new(&p, &setup.boundary);
    let dt = p.dt;
    let cells = p.grid_dims[3] as usize;

    for stage in [Stage::Cells, Stage::Sort, Stage::Ranges] {
        run_stage(&ctx, &sim, stage);
    }
    let ids: Vec<u32> = (0..n as u32).collect();
    let s = cpu::sort::sort(&p, &cpu::cells::cells(&p, &pos), &pos, &vel, &ids);
    let ranges = cpu::ranges::ranges(&p, &s.count, &s.offset);
    assert_eq!(read_buffer::<[f32; 4]>(&ctx, &b.pos_s, n).unwrap(), s.pos_s, "sort");
    assert_eq!(read_buffer::<[u32; 2]>(&ctx, &b.ranges, cells).unwrap(), ranges, "ranges");

    // factor: density and alpha, the warm starts carried through the sort.
    run_stage(&ctx, &sim, Stage::Factor);
    let fa: Vec<[f32; 2]> = read_buffer(&ctx, &b.dfsph_fa, n).unwrap();
    let (cpu_fa, flags) = dfsph::factor::factor(&p, &s.pos_s, &ranges, &bnd);
    assert_eq!(flags, 0);
    let (d, m) = max_diff(&fa.iter().map(|x| x[0]).collect::<Vec<_>>(), &cpu_fa.iter().map(|x| x[0]).collect::<Vec<_>>());
    assert!(d <= 1e-4 * m, "factor: rho differs by {d} (max {m})");
    let (d, m) = max_diff(&fa.iter().map(|x| x[1]).collect::<Vec<_>>(), &cpu_fa.iter().map(|x| x[1]).collect::<Vec<_>>());
    assert!(d <= 1e-4 * m, "factor: alpha differs by {d} (max {m})");
    let kw: Vec<f32> = s.perm.iter().map(|&k| kappa[k as usize]).collect();
    let kvw: Vec<f32> = s.perm.iter().map(|&k| kappa_v[k as usize]).collect();
    assert_eq!(read_buffer::<f32>(&ctx, &b.dfsph_kw, n).unwrap(), kw, "factor: kappa permuted as the twin does");
    assert_eq!(read_buffer::<f32>(&ctx, &b.dfsph_kvw, n).unwrap(), kvw, "factor: kappa_v permuted as the twin does");
    let dens: Vec<[f32; 2]> = read_buffer(&ctx, &b.dens, n).unwrap();
    for (i, (g, f)) in dens.iter().zip(&fa).enumerate() {
        assert_eq!(*g, [f[0], p.rest_density * kw[i]], "factor: dens {i}");
    }
    run_stage(&ctx, &sim, Stage::Normals);

    // divergence: the solve from the sorted velocities, warm-started.
    ctx.queue.write_buffer(&b.dfsph_stats, 0, bytemuck::bytes_of(&<DfsphStats as bytemuck::Zeroable>::zeroed()));
    run_stage(&ctx, &sim, Stage::Divergence);
    let st = stats(&ctx, &sim);
    let (cpu_v, cpu_kv, div) = dfsph::divergence::divergence_solve(&p, dt, &s.pos_s, &ranges, &bnd, &fa, &kvw, s.vel_s.clone());
    assert!(div.iterations > p.min_iterations, "the divergence solve iterates: {div:?}");
    assert_eq!((st.divergence_iterations, st.divergence_max), (div.iterations, div.iterations), "divergence: iterations");
    assert!((st.divergence_error - div.error).abs() <= 1e-3 * div.error.abs().max(1e-6), "divergence error {} vs {}", st.divergence_error, div.error);
    let v_div: Vec<[f32; 4]> = read_buffer(&ctx, &b.dfsph_v, n).unwrap();
    let (d, m) = max_diff4(&v_div, &cpu_v);
    eprintln!("divergence: {div:?}, velocities differ by {d} (max {m})");
    assert!(d <= 1e-3 * m, "divergence: velocities differ by {d} (max {m})");
    let (d, m) = max_diff(&read_buffer::<f32>(&ctx, &b.kappa_v, n).unwrap(), &cpu_kv);
    assert!(d <= 1e-3 * m, "divergence: kappa_v differs by {d} (max {m})");

    // nonpressure: from the GPU's divergence-free velocities.
    run_stage(&ctx, &sim, Stage::Nonpressure);
    let akinci = p.st_model == tidal::gpu::types::ST_AKINCI;
    let stn = if akinci { dfsph::nonpressure::st_normals(&p, &s.pos_s, &ranges, &fa) } else { Vec::new() };
    if akinci {
        let gpu_stn: Vec<[f32; 4]> = read_buffer(&ctx, &b.dfsph_stn, n).unwrap();
        let (d, m) = max_diff4(&gpu_stn, &stn);
        assert!(d <= 1e-4 * m.max(1e-3), "nonpressure: Akinci normals differ by {d} (max {m})");
    }
    let (cpu_vs, flags) = dfsph::nonpressure::nonpressure(&p, dt, &s.pos_s, &v_div, &ranges, &bnd, &fa, &stn);
    assert_eq!(flags, 0);
    let v_star: Vec<[f32; 4]> = read_buffer(&ctx, &b.dfsph_v0, n).unwrap();
    let (d, m) = max_diff4(&v_star, &cpu_vs);
    assert!(d <= 1e-4 * m, "nonpressure: predicted velocities differ by {d} (max {m})");
    let accel: Vec<[f32; 4]> = read_buffer(&ctx, &b.accel, n).unwrap();
    assert!(accel.iter().all(|a| *a == [0.0; 4]), "nonpressure: zero acceleration for the controller");

    // pressure: from the GPU's prediction.
    run_stage(&ctx, &sim, Stage::Pressure);
    let st = stats(&ctx, &sim);
    let (cpu_v, cpu_k, pre) = dfsph::pressure::pressure_solve(&p, dt, &s.pos_s, &ranges, &bnd, &fa, &kw, v_star.clone());
    assert!(pre.iterations >= p.min_iterations, "{pre:?}");
    assert_eq!((st.pressure_iterations, st.pressure_max, st.substeps), (pre.iterations, pre.iterations, 1), "pressure: iterations");
    assert!((st.density_error - pre.error).abs() <= 1e-3 * pre.error.abs().max(1e-6), "density error {} vs {}", st.density_error, pre.error);
    let v_end: Vec<[f32; 4]> = read_buffer(&ctx, &b.vel_s, n).unwrap();
    let (d, m) = max_diff4(&v_end, &cpu_v);
    eprintln!("pressure: {pre:?}, velocities differ by {d} (max {m})");
    assert!(d <= 1e-3 * m, "pressure: velocities differ by {d} (max {m})");
    let gk: Vec<f32> = read_buffer(&ctx, &b.kappa, n).unwrap();
    let (d, m) = max_diff(&gk, &cpu_k);
    assert!(d <= 1e-3 * m.max(1e-6), "pressure: kappa differs by {d} (max {m})");
    let dens: Vec<[f32; 2]> = read_buffer(&ctx, &b.dens, n).unwrap();
    for (i, g) in dens.iter().enumerate() {
        assert_eq!(*g, [fa[i][0], p.rest_density * gk[i]], "pressure: dens {i}");
    }

    // integrate with zero acceleration, as the twin does.
    run_stage(&ctx, &sim, Stage::Integrate);
    let zero = vec![[0.0f32; 4]; n];
    let out = cpu::integrate::integrate(&p, &s.pos_s, &v_end, &zero, &s.id_s);
    assert_eq!(read_buffer::<[f32; 4]>(&ctx, &b.pos, n).unwrap(), out.pos, "integrate: positions");
    assert_eq!(read_buffer::<[f32; 4]>(&ctx, &b.vel, n).unwrap(), out.vel, "integrate: velocities");
    assert_eq!(read_buffer::<u32>(&ctx, &b.flags, 1).unwrap()[0], 0, "no non-finite flags");
}

#[test]
fn dfsph_stages_match_cpu_twins() {
    stages_match(&[]);
}

#[test]
fn dfsph_stages_match_cpu_twins_free_slip_half_h_cells_no_surface_tension() {
    stages_match(&["domain.slip=\"free-slip\"", "simulation.cells_per_h=2", "material.surface_tension_model=\"none\""]);
}

/// Adami et al. 2012's wall pressure (`simulation.wall_pressure = "adami"`): the solves'
/// `boundary` kernel extrapolates every wall particle's kappa from the fluid, with the
/// hydrostatic term in the constant-density solve, and the update uses it; without surface
/// tension, whose Akinci forces the walls otherwise lean on.
#[test]
fn dfsph_stages_match_cpu_twins_adami_walls() {
    stages_match(&["simulation.wall_pressure=\"adami\"", "material.surface_tension_model=\"none\""]);
}

/// A viscous fluid (nu = 0.01 m^2/s), so the viscosity term, and the no-slip walls' Morris factor
/// in it, are a visible part of the nonpressure stage's velocities (at water's viscosity they are
/// below its tolerance).
#[test]
fn dfsph_stages_match_cpu_twins_viscous() {
    stages_match(&["material.viscosity=0.01"]);
}

/// The column with seeded velocities (up to 0.3 m/s per component) as its initial state.
fn moving_setup() -> SimSetup {
    let mut setup = setup_of(&[]);
    let mut rng = Rng(5);
    for v in &mut setup.vel {
        *v = [rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 0.0];
    }
    setup
}

/// One controlled frame on the GPU (substeps recorded in chunks of 8 until the controller
/// says the frame is done); returns the frame's solver statistics.
fn gpu_frame(ctx: &GpuContext, sim: &mut Simulation) -> tidal::progress::SolverStats {
    let mut rec = Recorder::untimed(ctx, "test.begin");
    sim.encode_begin(&mut rec).unwrap();
    rec.submit();
    loop {
        let mut rec = Recorder::untimed(ctx, "test.steps");
        sim.encode_substeps(&mut rec, 8, false).unwrap();
        rec.submit();
        ctx.wait().unwrap();
        if sim.read_step_state(ctx).unwrap().done != 0 {
            break;
        }
    }
    sim.take_solver_stats_now(ctx).unwrap().expect("DFSPH statistics")
}

/// Positions by particle id.
fn by_id(pos: &[[f32; 4]], ids: &[u32]) -> Vec<[f32; 4]> {
    let mut out = vec![[0.0; 4]; pos.len()];
    for (x, &i) in pos.iter().zip(ids) {
        out[i as usize] = *x;
    }
    out
}

#[test]
fn dfsph_frames_match_the_twin_substep_for_substep() {
    let ctx = ctx();
    let setup = moving_setup();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    assert!(!sim.on_cpu());
    let mut t = twin(&setup);
    t.analyse();
    let mut iterated = 0;
    for frame in 0..3 {
        let g = gpu_frame(&ctx, &mut sim);
        t.begin_frame();
        while t.substep_timed(&mut |_, _| {}) {}
        let c = sim_stats_of(t.take_stats());
        assert!(g.substeps > 0 && g.substeps == c.substeps, "frame {frame}: substeps gpu {} cpu {}", g.substeps, c.substeps);
        assert_eq!(
            (g.pressure_iterations_mean, g.pressure_iterations_max, g.divergence_iterations_mean, g.divergence_iterations_max),
            (c.pressure_iterations_mean, c.pressure_iterations_max, c.divergence_iterations_mean, c.divergence_iterations_max),
            "frame {frame}: iterations (gpu {g:?}, cpu {c:?})"
        );
        iterated = iterated.max(g.pressure_iterations_max.max(g.divergence_iterations_max));
        let st = sim.read_state(&ctx).unwrap();
        let (dx, m) = max_diff4(&by_id(&st.pos, &st.ids), &by_id(&t.pos, &t.id));
        eprintln!("frame {frame}: gpu {g:?}; positions differ by {dx} m");
        assert!(dx <= 1e-4, "frame {frame}: positions differ by {dx} m (max {m})");
        let kg: Vec<f32> = read_buffer(&ctx, &sim.buffers.kappa, t.kappa.len()).unwrap();
        let (d, m) = max_diff(&kg, &t.kappa);
        // kappa ~ (density error) / dt^2 with density errors near 1e-3 is far more sensitive to
        // positions than they are to each other: 8e-6 m (1.6e-4 h) moved 75 of 864 kappas by
        // 0.1 to 2.7 % (frame 2, after the no-slip walls' Morris factor changed the trajectory),
        // so kappa is compared while the positions agree to 1e-6 m (frames 0 and 1 here).
        eprintln!("frame {frame}: kappa differs by {d} (max {m})");
        if dx <= 1e-6 {
            assert!(d <= 1e-2 * m.max(1e-6), "frame {frame}: kappa differs by {d} (max {m})");
        }
    }
    assert!(iterated > setup.params.min_iterations, "some solve iterated beyond min_iterations");
}

fn sim_stats_of(t: tidal::cpu::SolverTotals) -> tidal::progress::SolverStats {
    tidal::sim::solver_stats(&DfsphStats {
        substeps: t.steps,
        pressure_iterations: t.pressure_iterations,
        pressure_max: t.pressure_max,
        divergence_iterations: t.divergence_iterations,
        divergence_max: t.divergence_max,
        density_error: t.density_error,
        divergence_error: t.divergence_error,
        _pad0: 0,
    })
}

#[test]
fn dfsph_two_gpu_runs_are_bit_identical() {
    let ctx = ctx();
    let setup = moving_setup();
    let run = || {
        let mut sim = Simulation::new(&ctx, &setup).unwrap();
        let mut stats = Vec::new();
        for _ in 0..2 {
            let s = gpu_frame(&ctx, &mut sim);
            stats.push(format!("{s:?}"));
        }
        let b = &sim.buffers;
        let mut bytes: Vec<Vec<u8>> = Vec::new();
        for buf in [&b.pos, &b.vel, &b.ids, &b.dens, &b.kappa, &b.kappa_v, &b.step_state] {
            bytes.push(read_buffer::<u8>(&ctx, buf, buf.size() as usize).unwrap());
        }
        (bytes, stats)
    };
    let (a, sa) = run();
    let (b, sb) = run();
    assert_eq!(sa, sb, "solver statistics");
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(x == y, "buffer {k} differs between two GPU runs");
    }
}

#[test]
fn render_tiny_on_the_gpu_backend_reports_dfsph_iterations() {
    let out = tempfile::tempdir().unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_tidal"))
        .args(["render", "tiny", "--frames", "3", "--size", "32x32", "--progress", "plain", "--checkpoint-every", "never"])
        .args(["--set", "simulation.backend=\"gpu\"", "--out"])
        .arg(out.path())
        .output()
        .expect("tidal runs");
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{text}");
    let dir = out.path().join("tiny/normals");
    for f in 0..3 {
        let png = dir.join(format!("frame_{f:05}.png"));
        assert!(png.metadata().map(|m| m.len() > 0).unwrap_or(false), "{} written: {text}", png.display());
    }
    let line = text.lines().find(|l| l.trim_start().starts_with("dfsph: pressure")).unwrap_or_else(|| panic!("a dfsph line in {text}"));
    let iters: f32 = line.trim_start()["dfsph: pressure ".len()..].split_whitespace().next().unwrap().parse().unwrap();
    assert!(iters > 0.0, "{line}");
    assert!(!text.contains("CPU twin"), "GPU backend: {text}");
}

#[test]
fn dfsph_gpu_checkpoint_restores_the_warm_starts_bit_for_bit() {
    let ctx = ctx();
    let setup = moving_setup();
    let mut a = Simulation::new(&ctx, &setup).unwrap();
    gpu_frame(&ctx, &mut a);
    let saved = a.save_state(&ctx).unwrap();
    let names: Vec<&str> = saved.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names.contains(&"kappa") && names.contains(&"kappa_v"), "{names:?}");
    let kappa = &saved.iter().find(|(n, _)| n == "kappa").unwrap().1;
    assert!(bytemuck::cast_slice::<u8, f32>(kappa).iter().any(|&k| k > 0.0), "the warm start is not trivial");
    gpu_frame(&ctx, &mut a);
    let mut b = Simulation::new(&ctx, &setup).unwrap();
    b.restore_state(&ctx, &saved, a.steps).unwrap();
    gpu_frame(&ctx, &mut b);
    let (sa, sb) = (a.read_state(&ctx).unwrap(), b.read_state(&ctx).unwrap());
    assert!(sa.pos == sb.pos && sa.vel == sb.vel && sa.dens == sb.dens, "a restored run continues bit for bit");
    // Without the warm starts the continuation differs: the check above can fail.
    let mut c = Simulation::new(&ctx, &setup).unwrap();
    let cold: Vec<(String, Vec<u8>)> =
        saved.iter().map(|(n, v)| (n.clone(), if n.starts_with("kappa") { vec![0u8; v.len()] } else { v.clone() })).collect();
    c.restore_state(&ctx, &cold, a.steps).unwrap();
    gpu_frame(&ctx, &mut c);
    assert!(c.read_state(&ctx).unwrap().vel != sa.vel, "the warm starts matter");
}

#[test]
fn every_dfsph_stage_has_its_shader_host_file_twin_and_timing_row() {
    let names: Vec<&str> = Stage::DFSPH[1..].iter().map(|s| s.name()).collect();
    assert_eq!(names, tidal::sim::DFSPH_STAGES, "Stage::DFSPH is the twin's timing rows");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in names {
        assert!(tidal::gpu::shader::FILES.iter().any(|f| f.path == format!("sim/{name}")), "shaders/sim/{name}.wgsl");
        assert!(root.join(format!("src/sim/{name}.rs")).exists(), "src/sim/{name}.rs");
        let twin = root.join(format!("src/cpu/dfsph/{name}.rs")).exists() || root.join(format!("src/cpu/{name}.rs")).exists();
        assert!(twin, "a CPU twin of {name}");
    }
}

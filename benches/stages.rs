//! Micro-benchmark of the sort and density stages (`cargo bench`): each stage alone, timed with
//! GPU timestamp queries (wall clock where the adapter has none), median of many runs on the
//! cube_drop scene at several particle counts. Kept out of `cargo test`.

use std::time::Instant;

use tidal::gpu::timer::GpuTimer;
use tidal::gpu::GpuContext;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation, Stage};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn time_stage(ctx: &GpuContext, sim: &Simulation, stage: Stage, runs: usize) -> f64 {
    let mut timer = GpuTimer::new(ctx);
    let mut samples = Vec::with_capacity(runs);
    for i in 0..runs + 3 {
        let t0 = Instant::now();
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        sim.encode_stage(&mut enc, stage, timer.as_mut());
        if let Some(t) = timer.as_ref() {
            t.resolve(&mut enc);
        }
        ctx.queue.submit([enc.finish()]);
        ctx.wait().expect("GPU work");
        let wall = t0.elapsed().as_secs_f64() * 1e3;
        let gpu = timer.as_mut().map(|t| t.finish(ctx).expect("timestamps").iter().map(|(_, ms)| ms).sum::<f64>());
        if i >= 3 {
            samples.push(gpu.unwrap_or(wall));
        }
    }
    median(samples)
}

fn main() {
    let ctx = match GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("stages bench: {e}");
            std::process::exit(1);
        }
    };
    let sizes: Vec<u32> = std::env::var("TIDAL_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![16384, 65536, 262144]);
    println!("stage bench on {} ({})", ctx.info.name, if ctx.timestamps { "GPU timestamps" } else { "wall clock" });
    println!("{:>10} {:>12} {:>12}", "particles", "sort ms", "density ms");
    for n in sizes {
        let mut scene = Scene::load("cube_drop", &[]).expect("built-in scene");
        scene.set_particle_target(n);
        let setup = SimSetup::from_scene(&scene, ctx.max_binding()).expect("fits the device");
        let sim = Simulation::new(&ctx, &setup).expect("simulation");
        let sort = time_stage(&ctx, &sim, Stage::Sort, 30);
        let density = time_stage(&ctx, &sim, Stage::Density, 30);
        println!("{:>10} {:>12.4} {:>12.4}", sim.num_particles(), sort, density);
    }
}

//! Emitters and drains (issue 10): the rate, the drain, stable ids in the particle cache, GPU
//! determinism, the GPU stages against their CPU twins, checkpoint and resume with a changing
//! count, the capacity, and bad inputs.

mod common;

use std::collections::HashSet;
use std::path::Path;
use std::process::Command;

use common::{ctx, Rng};
use tidal::gpu::readback::read_buffer;
use tidal::gpu::timer::Recorder;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation};

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

/// A 0.4 m box with a 10 x 4 x 10 cm block in a corner (50 particles at 2 cm) and a 10 x 10 cm
/// rectangle (5 x 5 = 25 points) 30 cm up emitting downwards at 1 m/s: one layer every 20 ms,
/// 1250 particles per second. `extra` is appended (a drain, a capacity).
fn jet_scene(backend: &str, extra: &str) -> Scene {
    let text = format!(
        "name = \"jet\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.4, 0.4, 0.4]\n\
         [[fluid]]\nmin = [0, 0, 0]\nmax = [0.1, 0.04, 0.1]\n\
         [[emitter]]\nshape = \"rectangle\"\nsize = [0.1, 0.1]\ncenter = [0.25, 0.3, 0.2]\nnormal = [0, -1, 0]\nspeed = 1.0\n\
         {extra}\n[simulation]\nspacing = 0.02\nbackend = \"{backend}\"\n[output]\nfps = 30\nframes = 12\n"
    );
    let s = Scene::from_toml_str(&text, "builtin:jet", &[]).unwrap();
    s.validate().unwrap();
    s
}

/// The emitted count follows `rate x time` to within one layer (the emission is in whole layers:
/// after time t, `floor(t / period) + 1` of them), the newest particles move along the normal at
/// the speed plus what gravity added since their layer fell due (less than one period), and ids
/// continue from the largest used.
#[test]
fn an_emitter_adds_layers_at_its_rate() {
    let ctx = ctx();
    let scene = jet_scene("cpu", "");
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let n0 = setup.params.num_particles;
    assert_eq!(n0, 50);
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let (points, period) = (25u32, f64::from(0.02f32));
    let rate = f64::from(points) / period;
    assert_eq!(scene.emitter[0].points(scene.spacing()).len() as u32, points);
    assert!((scene.emitter[0].rate(scene.spacing()) - 1250.0).abs() < 1e-3);
    assert_eq!(sim.num_particles(), n0 + points, "the layer due at time 0 is there before the first frame");
    for f in 1..=9u32 {
        sim.advance_frame(&ctx).unwrap();
        let t = f64::from(f) / 30.0;
        let emitted = sim.num_particles() - n0;
        let layers = (t / period + 1e-9).floor() as u32 + 1;
        assert_eq!(emitted, layers * points, "frame {f}: whole layers");
        assert!((f64::from(emitted) - rate * t).abs() <= f64::from(points), "frame {f}: {emitted} emitted, rate x time = {}", rate * t);
        let s = sim.read_state(&ctx).unwrap();
        let ids: HashSet<u32> = s.ids.iter().copied().collect();
        assert_eq!(ids.len(), s.ids.len(), "frame {f}: ids are unique");
        assert_eq!(*s.ids.iter().max().unwrap(), n0 + emitted - 1, "frame {f}: ids continue from the largest used");
        // The newest layer: 0 <= tau < period since it fell due.
        let newest = n0 + emitted - points;
        for (i, id) in s.ids.iter().enumerate() {
            if *id >= newest {
                let v = s.vel[i];
                assert!(v[0].abs() < 1e-6 && v[2].abs() < 1e-6 && v[1] <= -1.0 + 1e-6 && v[1] >= -1.0 - 9.81 * period as f32 - 1e-4, "frame {f}: new particle {id} has velocity {v:?}");
            }
        }
    }
}

/// A drain on the floor under the jet removes what reaches it: after every frame no particle is
/// inside it, the count is the emitted total less what it removed, and it removed some.
#[test]
fn a_drain_removes_what_reaches_it() {
    let ctx = ctx();
    let scene = jet_scene("cpu", "[[drain]]\nmin = [0.15, 0.0, 0.1]\nmax = [0.35, 0.05, 0.3]\n");
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let d = &scene.drain[0];
    let mut removed_any = false;
    for f in 1..=12u32 {
        sim.advance_frame(&ctx).unwrap();
        let s = sim.read_state(&ctx).unwrap();
        assert!(s.pos.iter().all(|p| !d.contains([p[0], p[1], p[2]])), "frame {f}: a particle is left inside the drain");
        let layers = (f64::from(f) / 30.0 / 0.02 + 1e-9).floor() as u32 + 1;
        let made = 50 + 25 * layers;
        assert!(sim.num_particles() <= made);
        removed_any |= sim.num_particles() < made;
        let ids: HashSet<u32> = s.ids.iter().copied().collect();
        assert_eq!(ids.len(), s.ids.len(), "frame {f}: ids are unique");
    }
    assert!(removed_any, "the jet reaches the drain within 0.4 s (it falls 0.25 m at 1 m/s and more)");
}

/// Emission stops cleanly at `simulation.max_particles`: whole layers only, never past the
/// capacity, and the run says so.
#[test]
fn emission_stops_cleanly_at_max_particles() {
    let ctx = ctx();
    let scene = jet_scene("cpu", "").clone();
    let mut scene = scene;
    scene.simulation.max_particles = Some(50 + 60);
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    assert_eq!(setup.capacity, 110);
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    for _ in 0..4 {
        sim.advance_frame(&ctx).unwrap();
        assert!(sim.num_particles() <= 110);
    }
    assert_eq!(sim.num_particles(), 50 + 50, "two whole layers fit, the third does not");
    assert!(sim.flow.as_ref().unwrap().full);
    // The CLI names the key when it stops.
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("jet.toml");
    std::fs::write(&file, toml::to_string(&scene).unwrap()).unwrap();
    let o = tidal().args(["render", file.to_str().unwrap(), "--frames", "4", "--size", "32x32", "--progress", "plain", "--out"]).arg(tmp.path()).output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{text}");
    assert!(text.contains("the particle buffers are full (110 particles, simulation.max_particles): emission stopped"), "{text}");
    assert!(text.contains("buffers for 110 (simulation.max_particles)"), "{text}");
}

/// The GPU emitter and drain stages against their CPU twins on a seeded state: the compaction
/// and the new layers are copies, so they must match exactly.
#[test]
fn gpu_drain_and_emitter_match_their_twins() {
    let ctx = ctx();
    let scene = jet_scene("gpu", "[[drain]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.2, 0.2, 0.4]\n");
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let n = sim.num_particles() as usize;
    let mut rng = Rng(0xe417);
    let pos: Vec<[f32; 4]> = (0..n).map(|_| [rng.range(0.01, 0.39), rng.range(0.01, 0.39), rng.range(0.01, 0.39), 1.0]).collect();
    let vel: Vec<[f32; 4]> = (0..n).map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0]).collect();
    let kappa: Vec<f32> = (0..n).map(|_| rng.range(0.0, 5.0)).collect();
    let kappa_v: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    sim.upload(&ctx, &pos, &vel);
    ctx.queue.write_buffer(&sim.buffers.kappa, 0, bytemuck::cast_slice(&kappa));
    ctx.queue.write_buffer(&sim.buffers.kappa_v, 0, bytemuck::cast_slice(&kappa_v));
    let mut rec = Recorder::untimed(&ctx, "test.drain");
    assert!(sim.encode_drain(&mut rec).unwrap());
    rec.submit();
    let kept = sim.drain_count(&ctx).unwrap() as usize;
    let (mut cp, mut cv, mut ci, mut ck, mut ckv) = (pos.clone(), vel.clone(), (0..n as u32).collect::<Vec<_>>(), kappa.clone(), kappa_v.clone());
    let removed = tidal::cpu::drain::drain(&scene.drain, &mut cp, &mut cv, &mut ci, &mut ck, &mut ckv);
    assert!(removed > 0 && kept > 0, "the seeded state has particles on both sides ({removed} removed)");
    assert_eq!(kept, cp.len(), "drain: count");
    let b = &sim.buffers;
    assert_eq!(read_buffer::<[f32; 4]>(&ctx, &b.pos, kept).unwrap(), cp, "drain: pos");
    assert_eq!(read_buffer::<[f32; 4]>(&ctx, &b.vel, kept).unwrap(), cv, "drain: vel");
    assert_eq!(read_buffer::<u32>(&ctx, &b.ids, kept).unwrap(), ci, "drain: ids");
    assert_eq!(read_buffer::<f32>(&ctx, &b.kappa, kept).unwrap(), ck, "drain: kappa");
    assert_eq!(read_buffer::<f32>(&ctx, &b.kappa_v, kept).unwrap(), ckv, "drain: kappa_v");

    // Three layers due by 50 ms after the layer of time 0, from the drained count on.
    let mut flow = sim.flow.clone().unwrap();
    let (layers, report) = flow.due(0.05, kept as u32);
    assert_eq!((layers.len(), report.emitted), (2, 50), "layers of 20 and 40 ms");
    let mut rec = Recorder::untimed(&ctx, "test.emitter");
    sim.encode_emitter_stage(&mut rec, &layers).unwrap();
    rec.submit();
    tidal::cpu::emitter::emit(&layers, &flow.points, &mut cp, &mut cv, &mut ci, &mut ck, &mut ckv);
    let total = kept + 50;
    let b = &sim.buffers;
    assert_eq!(read_buffer::<[f32; 4]>(&ctx, &b.pos, total).unwrap(), cp, "emitter: pos");
    assert_eq!(read_buffer::<[f32; 4]>(&ctx, &b.vel, total).unwrap(), cv, "emitter: vel");
    assert_eq!(read_buffer::<u32>(&ctx, &b.ids, total).unwrap(), ci, "emitter: ids");
    assert_eq!(read_buffer::<f32>(&ctx, &b.kappa, total).unwrap(), ck, "emitter: kappa");
}

/// A binary PLY of the particle cache: (vertex count, ids).
fn ply_ids(path: &Path) -> Vec<u32> {
    let b = std::fs::read(path).unwrap();
    let end = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let head = String::from_utf8_lossy(&b[..end]).into_owned();
    let n: usize = head.lines().find_map(|l| l.strip_prefix("element vertex ")).unwrap().trim().parse().unwrap();
    let props = head.lines().filter(|l| l.starts_with("property")).count();
    assert_eq!(props, 13, "x y z, velocity, density, pressure, normal, surface, id");
    let rec = 11 * 4 + 1 + 4;
    assert_eq!(b.len() - end, n * rec, "{}: whole", path.display());
    (0..n).map(|k| u32::from_le_bytes(b[end + k * rec + 45..end + k * rec + 49].try_into().unwrap())).collect()
}

fn render_fountain(out: &Path, extra: &[&str]) -> std::process::Output {
    let particles = if extra.contains(&"--particles") { &[][..] } else { &["--particles", "1500"][..] };
    tidal()
        .args(["render", "fountain", "--size", "48x32", "--export", "ply", "--progress", "plain"])
        .args(particles)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn text(o: &std::process::Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The fountain's PLY cache: every frame has its own count (the one `frames.json` states), ids are
/// unique, a particle's id never changes (those in frame k+1 were in frame k or are new, numbered
/// on from frame k's largest), and both emission and the drain happen.
#[test]
fn ids_of_survivors_stay_stable_in_the_particle_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let o = render_fountain(tmp.path(), &["--frames", "10"]);
    assert!(o.status.success(), "{}", text(&o));
    let dir = tmp.path().join("fountain/particles");
    let index: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("frames.json")).unwrap()).unwrap();
    let frames = index["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 10);
    let (mut added, mut dropped) = (0, 0);
    let mut prev: Option<Vec<u32>> = None;
    for (k, fr) in frames.iter().enumerate() {
        let ids = ply_ids(&dir.join(fr["ply"].as_str().unwrap()));
        assert_eq!(ids.len() as u64, fr["particles"].as_u64().unwrap(), "frame {k}: frames.json states the count");
        let set: HashSet<u32> = ids.iter().copied().collect();
        assert_eq!(set.len(), ids.len(), "frame {k}: unique ids");
        if let Some(p) = &prev {
            let before: HashSet<u32> = p.iter().copied().collect();
            let max_before = *p.iter().max().unwrap();
            let mut new: Vec<u32> = ids.iter().copied().filter(|i| !before.contains(i)).collect();
            new.sort();
            assert!(new.iter().enumerate().all(|(j, id)| *id == max_before + 1 + j as u32), "frame {k}: new ids {new:?} continue from {max_before}");
            added += new.len();
            dropped += before.iter().filter(|i| !set.contains(i)).count();
        }
        prev = Some(ids);
    }
    assert!(added > 0 && dropped > 0, "the emitter added {added} and the drain removed {dropped}");
    assert!(text(&o).contains("buffers for"), "{}", text(&o));
}

/// Every file of a run folder's frame and cache subfolders, by relative path (no manifests or
/// checkpoints).
fn files(run: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["fluid", "particles"] {
        let mut names: Vec<String> = std::fs::read_dir(run.join(sub)).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        for n in names.into_iter().filter(|n| !n.starts_with('.') && n != "manifest.json") {
            out.push((format!("{sub}/{n}"), std::fs::read(run.join(sub).join(&n)).unwrap()));
        }
    }
    out
}

fn assert_same(a: &[(String, Vec<u8>)], b: &[(String, Vec<u8>)], what: &str) {
    assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>(), "{what}: the same files");
    for ((p, x), (_, y)) in a.iter().zip(b) {
        assert!(x == y, "{what}: {p} differs");
    }
}

/// DFSPH's cap for runs on the GPU stages (`common::MAX_ITERATIONS`; the fountain's solves take 2
/// iterations, and each run's summary is checked below the cap).
fn gpu_cap() -> String {
    format!("simulation.max_iterations={}", common::MAX_ITERATIONS)
}

/// The same fountain twice on the GPU stages gives the same frames and caches, bit for bit.
#[test]
fn the_same_scene_twice_gives_the_same_frames_on_the_gpu() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for d in [&a, &b] {
        let o = render_fountain(d.path(), &["--frames", "3", "--particles", "600", "--set", "simulation.backend=\"gpu\"", "--set", &gpu_cap()]);
        assert!(o.status.success(), "{}", text(&o));
        common::assert_summary_below_cap(&text(&o), "gpu");
    }
    assert_same(&files(&a.path().join("fountain")), &files(&b.path().join("fountain")), "two GPU runs");
}

/// A run checkpointed while the count changes, cut short and resumed, rewrites the lost frames
/// exactly as a clean run made them: the count, the next id and each emitter's progress are
/// restored (CPU twins, and the GPU stages' buffers). 600 particles: the count changes every
/// frame (582, 567, ... 598 over the CPU run's 10 frames).
#[test]
fn checkpoint_and_resume_are_bit_identical_with_a_changing_count() {
    for (backend, frames, every, particles) in [("cpu", 10u32, 4u32, "600"), ("gpu", 4, 2, "600")] {
        let n = frames.to_string();
        let k = every.to_string();
        let mut args: Vec<String> = ["--frames", &n, "--particles", particles, "--set", &format!("simulation.backend=\"{backend}\"")].map(String::from).to_vec();
        if backend == "gpu" {
            // Capped as above (the CPU twins' solves stop when converged anyway).
            args.extend(["--set".to_string(), gpu_cap()]);
        }
        let render = |dir: &Path, more: &[&str]| {
            let all: Vec<&str> = args.iter().map(String::as_str).chain(more.iter().copied()).collect();
            let o = render_fountain(dir, &all);
            if backend == "gpu" && o.status.success() {
                common::assert_summary_below_cap(&text(&o), "gpu");
            }
            o
        };
        let clean = tempfile::tempdir().unwrap();
        let o = render(clean.path(), &["--checkpoint-every", "never"]);
        assert!(o.status.success(), "{}", text(&o));
        let cut = tempfile::tempdir().unwrap();
        let o = render(cut.path(), &["--checkpoint-every", &k]);
        assert!(o.status.success(), "{}", text(&o));
        let last = frames - frames % every - if frames % every == 0 { every } else { 0 };
        let run = cut.path().join("fountain");
        assert!(run.join(format!("checkpoint/frame_{last:05}.ckpt")).exists(), "{backend}: checkpoint of frame {last}");
        for f in last..frames {
            std::fs::remove_file(run.join(format!("fluid/frame_{f:05}.png"))).unwrap();
            std::fs::remove_file(run.join(format!("particles/frame_{f:05}.ply"))).unwrap();
        }
        let o = render(cut.path(), &["--checkpoint-every", &k, "--resume"]);
        let t = text(&o);
        assert!(o.status.success(), "{backend}: {t}");
        assert!(t.contains(&format!("resuming at frame {last}")), "{backend}: {t}");
        assert_same(&files(&clean.path().join("fountain")), &files(&run), &format!("{backend} resume"));
    }
}

/// Every `tests/fixtures/emitter_*.toml` is refused with exit code 2, naming the file, the field
/// and what is wrong.
#[test]
fn bad_emitters_and_drains_are_refused_naming_file_and_field() {
    let cases: &[(&str, &str, &str)] = &[
        ("missing_radius", "emitter[0].radius", "shape = \"disc\" requires `radius`"),
        ("zero_normal", "emitter[0].normal", "[0, 0, 0] has length 0"),
        ("outside_domain", "emitter[0]", "the opening must lie inside the domain"),
        ("negative_speed", "emitter[0].speed", "-2 is out of range; allowed: 0 < value <= 1000"),
        ("stop_before_start", "emitter[0].stop", "0.5 is not after start = 1"),
        ("unknown_shape", "emitter[0].shape", "allowed: rectangle, disc"),
        ("wcsph", "simulation.solver", "\"wcsph\" cannot run emitters"),
        ("small_capacity", "simulation.max_particles", "100 is out of range; allowed: the initial particle count (1200)"),
        ("inverted_drain", "drain[0].max", "must exceed min = [0.3, 0, 0] on every axis"),
        ("parallel_tangent", "emitter[0].tangent", "is parallel to the normal"),
    ];
    common::assert_bad_fixtures("emitter_", cases);
    let tmp = tempfile::tempdir().unwrap();
    // A capacity past the device's buffer limit names the key.
    let o = tidal().args(["render", "fountain", "--set", "simulation.max_particles=100000000", "--frames", "1", "--progress", "none", "--out"]).arg(tmp.path()).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("field `simulation.max_particles`") && err.contains("100000000 particles"), "{err}");
}

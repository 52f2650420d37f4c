//! Scene format tests: built-ins, sampling, overrides, and every bad scene fixture.

use std::path::PathBuf;

use tidal::error::TidalError;
use tidal::scene::{Hashing, Pass, Scene, MAX_PARTICLES};

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad_scenes")
}

fn builtin(name: &str) -> Scene {
    match Scene::load(name, &[]) {
        Ok(s) => s,
        Err(e) => panic!("built-in {name} failed: {e}"),
    }
}

fn sets(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn scene_err(r: tidal::error::Result<Scene>) -> (String, String, String, String) {
    match r {
        Err(e @ TidalError::Scene { .. }) => {
            assert_eq!(e.exit_code(), 2);
            let shown = e.to_string();
            let TidalError::Scene { origin, field, msg } = e else { unreachable!() };
            (origin, field, msg, shown)
        }
        Err(e) => panic!("expected a scene error, got {e:?}"),
        Ok(s) => panic!("expected a scene error, got a valid scene {:?}", s.name),
    }
}

fn inside(p: [f32; 3], min: [f32; 3], max: [f32; 3]) -> bool {
    (0..3).all(|a| p[a] >= min[a] && p[a] <= max[a])
}

#[test]
fn every_builtin_loads_validates_and_samples_inside_its_blocks() {
    assert_eq!(Scene::builtin_names(), ["cube_drop", "dam_break", "tiny", "pool", "droplet"]);
    for name in Scene::builtin_names() {
        let s = builtin(name);
        assert_eq!(&s.name, name);
        assert_eq!(s.origin, format!("builtin:{name}"));
        assert!(!s.description.is_empty(), "{name} has no description");
        s.validate().unwrap();
        let sampled = s.sample();
        assert_eq!(sampled.pos.len(), s.particle_count(), "{name}");
        assert_eq!(sampled.vel.len(), sampled.pos.len());
        for p in &sampled.pos {
            assert!(s.fluid.iter().any(|b| inside(*p, b.min, b.max)), "{name}: {p:?} outside every block");
        }
        if let Some(n) = s.simulation.particles {
            assert_eq!(sampled.pos.len(), n as usize, "{name}: target count not met exactly");
        }
        assert!((s.smoothing_radius() - s.simulation.smoothing_ratio * s.spacing()).abs() < 1e-9);
    }
}

#[test]
fn builtin_specifics() {
    let cube = builtin("cube_drop");
    assert_eq!(cube.simulation.particles, Some(65536));
    assert_eq!(cube.render.pass, Pass::Fluid);
    assert_eq!(builtin("dam_break").render.pass, Pass::Fluid);
    assert_eq!(builtin("dam_break").particle_count(), 65536);
    assert!(builtin("tiny").particle_count() <= 2000);
    assert_eq!(builtin("tiny").output.frames, 4);
    assert_eq!(builtin("pool").particle_count(), 32 * 8 * 32);
    let drop = builtin("droplet");
    assert_eq!(drop.simulation.gravity, [0.0, 0.0, 0.0]);
    assert_eq!(drop.particle_count(), 16 * 16 * 16);
    assert!(drop.material.surface_tension > 0.0);
}

#[test]
fn target_count_uses_the_largest_spacing_and_fills_layers_bottom_up() {
    let s = builtin("cube_drop");
    let sp = s.spacing();
    // 41^3 = 68921 >= 65536 > 40^3: 41 points per axis, 0.4 m / 41 spacing.
    assert!((sp - 0.4 / 41.0).abs() < 1e-5, "spacing {sp}");
    // The spacing is the largest one (up to the documented relative 1e-5) with >= N points.
    let mut bigger = s.clone();
    bigger.simulation.particles = None;
    bigger.simulation.spacing = Some(sp * 1.00002);
    assert!(bigger.particle_count() < 65536);
    let mut same = s.clone();
    same.simulation.particles = None;
    same.simulation.spacing = Some(sp);
    assert_eq!(same.particle_count(), 41 * 41 * 41);

    let p = s.sample().pos;
    // x fastest, then z, then y.
    assert!(p[1][0] > p[0][0] && p[1][1] == p[0][1] && p[1][2] == p[0][2]);
    assert!(p[41][2] > p[0][2] && p[41][1] == p[0][1] && p[41][0] == p[0][0]);
    assert!(p[41 * 41][1] > p[0][1] && p[41 * 41][0] == p[0][0] && p[41 * 41][2] == p[0][2]);
    // First point at min + s/2; the last (partial) layer is the top one.
    assert!((p[0][0] - (0.3 + 0.5 * sp)).abs() < 1e-6);
    let top = p.iter().map(|q| q[1]).fold(f32::MIN, f32::max);
    assert_eq!(p[65535][1], top);
    let in_top = p.iter().filter(|q| q[1] == top).count();
    assert_eq!(in_top, 65536 - 38 * 41 * 41);
}

#[test]
fn spacing_count_follows_the_lattice_formula() {
    let text = r#"
        [domain]
        min = [0, 0, 0]
        max = [2, 1, 1]
        [[fluid]]
        min = [0.0, 0.0, 0.0]
        max = [0.5, 0.3, 0.25]
        velocity = [1.0, 0.0, 0.0]
        [[fluid]]
        min = [1.0, 0.0, 0.0]
        max = [1.33, 0.1, 0.2]
        velocity = [0.0, 2.0, 0.0]
        [simulation]
        spacing = 0.05
    "#;
    let s = Scene::from_toml_str(text, "two.toml", &[]).unwrap();
    assert_eq!(s.name, "two");
    let f = |e: f32| ((e / 0.05f32) as f64 + 1e-4).floor().max(1.0) as usize;
    let n0 = f(0.5) * f(0.3) * f(0.25);
    let n1 = f(0.33) * f(0.1) * f(0.2);
    assert_eq!(n0, 10 * 6 * 5);
    assert_eq!(n1, 6 * 2 * 4);
    assert_eq!(s.particle_count(), n0 + n1);
    let out = s.sample();
    assert_eq!(out.pos.len(), n0 + n1);
    assert!(out.vel[..n0].iter().all(|v| *v == [1.0, 0.0, 0.0]));
    assert!(out.vel[n0..].iter().all(|v| *v == [0.0, 2.0, 0.0]));
    for (i, p) in out.pos.iter().enumerate() {
        let b = &s.fluid[usize::from(i >= n0)];
        assert!(inside(*p, b.min, b.max), "{p:?}");
    }
    assert_eq!(out, s.sample(), "sampling must be deterministic");
}

#[test]
fn particle_target_override_and_set_particle_target() {
    let mut s = builtin("pool");
    assert_eq!(s.simulation.spacing, Some(0.03125));
    s.set_particle_target(1234);
    assert_eq!(s.simulation.spacing, None);
    s.validate().unwrap();
    assert_eq!(s.particle_count(), 1234);
    assert_eq!(s.sample().pos.len(), 1234);
    s.set_particle_target(0);
    assert!(s.validate().is_err());
    s.set_particle_target(u32::MAX);
    let (_, field, _, _) = scene_err(s.validate().map(|_| s.clone()));
    assert_eq!(field, "simulation.particles");
}

#[test]
fn overrides_apply_with_type_checks() {
    let s = Scene::load(
        "cube_drop",
        &sets(&[
            "render.width=128",
            "render.pass=surface",
            "simulation.gravity=[0,0,0]",
            "simulation.hashing=\"auto\"",
            "fluid[0].velocity=[1, 0, 0.5]",
            "name=my_run",
            "output.dir=renders/x",
            "camera.fov_deg=55",
        ]),
    )
    .unwrap();
    assert_eq!(s.render.width, 128);
    assert_eq!(s.render.pass, Pass::Surface);
    assert_eq!(s.simulation.gravity, [0.0, 0.0, 0.0]);
    assert_eq!(s.simulation.hashing, Hashing::Auto);
    assert_eq!(s.fluid[0].velocity, [1.0, 0.0, 0.5]);
    assert_eq!(s.name, "my_run");
    assert_eq!(s.output.dir, PathBuf::from("renders/x"));
    assert_eq!(s.camera.fov_deg, 55.0);
    assert!(s.sample().vel.iter().all(|v| *v == [1.0, 0.0, 0.5]));

    // Setting one of spacing/particles replaces the other.
    let s = Scene::load("cube_drop", &sets(&["simulation.spacing=0.02"])).unwrap();
    assert_eq!((s.simulation.spacing, s.simulation.particles), (Some(0.02), None));
    assert_eq!(s.particle_count(), 20 * 20 * 20);
    let s = Scene::load("droplet", &sets(&["simulation.particles=100"])).unwrap();
    assert_eq!(s.particle_count(), 100);
}

#[test]
fn bad_overrides_are_scene_errors_from_set() {
    let cases: &[(&str, &str, &str)] = &[
        ("render.glow=1", "render.glow", "allowed keys: width, height, pass"),
        ("physics.g=1", "physics.g", "unknown section `physics`"),
        ("render.width=abc", "render.width", "expected an integer"),
        ("render.width=5", "render.width", "16..=8192"),
        ("render.pass=glow", "render.pass", "unknown value \"glow\"; allowed: normals, surface"),
        ("simulation.gravity=[0,0", "simulation.gravity", "cannot parse value"),
        ("simulation.gravity=[0,0]", "simulation.gravity", "array of 3 numbers"),
        ("fluid[3].min=[0,0,0]", "fluid[3].min", "1 fluid block"),
        ("fluid.min=[0,0,0]", "fluid.min", "fluid[N].key"),
        ("render", "render", "section.key=value"),
        ("render.width.x=1", "render.width.x", "section.key=value"),
        ("material.viscosity=-1", "material.viscosity", ">= 0"),
        ("simulation.spacing=nan", "simulation.spacing", "finite"),
    ];
    for (arg, field, msg) in cases {
        let (origin, f, m, shown) = scene_err(Scene::load("cube_drop", &sets(&[arg])));
        assert_eq!(origin, "--set", "{arg}: {shown}");
        assert_eq!(f, *field, "{arg}: {shown}");
        assert!(m.contains(msg), "{arg}: {shown:?} lacks {msg:?}");
    }
}

/// (fixture, field, a substring of the message)
const BAD: &[(&str, &str, &str)] = &[
    ("unknown_key.toml", "render.glow_amount", "allowed keys: width, height, pass, surface_threshold"),
    ("wrong_type.toml", "render.width", "expected an integer, got string \"wide\""),
    ("block_outside.toml", "fluid[0].max", "outside the domain"),
    ("zero_spacing.toml", "simulation.spacing", "must be > 0, got 0"),
    ("negative_spacing.toml", "simulation.spacing", "must be > 0, got -0.01"),
    ("unknown_pass.toml", "render.pass", "unknown value \"glow\"; allowed: normals, surface, normals-signed"),
    ("both_spacing_and_particles.toml", "simulation.spacing", "exactly one"),
    ("syntax_error.toml", "render.width", "TOML syntax error at line 14"),
    ("empty_block.toml", "fluid[1].max", "empty along y"),
    ("nan_value.toml", "material.viscosity", "finite"),
    ("inf_value.toml", "simulation.gravity", "finite"),
    ("too_many_particles.toml", "simulation.particles", "4000000000 is out of range; allowed: 1..=200000000"),
    ("tiny_spacing.toml", "simulation.spacing", "at most 200000000"),
    ("missing_domain.toml", "domain", "missing required section [domain]"),
    ("missing_fluid.toml", "fluid", "missing required [[fluid]]"),
    ("overlapping_blocks.toml", "fluid[1]", "overlaps fluid[0]"),
    ("cfl_out_of_range.toml", "simulation.cfl", "1.5 is out of range"),
    ("unknown_section.toml", "physics", "unknown top-level key `physics`"),
    ("fluid_not_array.toml", "fluid", "[[fluid]]"),
    ("no_resolution.toml", "simulation.particles", "exactly one is required"),
    ("camera_up_parallel.toml", "camera.up", "parallel"),
    ("width_too_small.toml", "render.width", "8 is out of range"),
    ("short_vector.toml", "simulation.gravity", "array of 3 numbers"),
    ("spacing_exceeds_block.toml", "simulation.spacing", "larger than fluid[0]'s extent"),
    ("inverted_domain.toml", "domain.max", "z: min 1 >= max 0.5"),
];

#[test]
fn every_bad_scene_fails_with_file_and_field() {
    for (file, field, msg) in BAD {
        let path = fixture_dir().join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("# Breaks: "), "{file} needs a one-line comment saying what it breaks");
        let spec = path.to_str().unwrap();
        let (origin, f, m, shown) = scene_err(Scene::load(spec, &[]));
        assert_eq!(origin, spec);
        assert_eq!(f, *field, "{file}: {shown}");
        assert!(m.contains(msg), "{file}: {shown:?} lacks {msg:?}");
        assert!(shown.contains(spec) && shown.contains(&format!("`{field}`")), "{shown}");
    }
}

#[test]
fn every_fixture_is_covered() {
    let mut files: Vec<String> = std::fs::read_dir(fixture_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    let mut listed: Vec<String> = BAD.iter().map(|(f, _, _)| f.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed);
}

#[test]
fn load_resolves_specs() {
    let e = Scene::load("no_such_scene", &[]).unwrap_err();
    assert!(matches!(e, TidalError::Usage(_)));
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("cube_drop, dam_break, tiny, pool, droplet"));
    assert!(matches!(Scene::load("missing/dir/x.toml", &[]), Err(TidalError::Io { .. })));

    let dir = tempfile::tempdir().unwrap();
    let unnamed = Scene::builtin_source("tiny").unwrap().replace("name = \"tiny\"", "");
    let path = dir.path().join("my_scene.toml");
    std::fs::write(&path, &unnamed).unwrap();
    let spec = path.to_str().unwrap();
    let s = Scene::load(spec, &[]).unwrap();
    assert_eq!((s.origin.as_str(), s.name.as_str()), (spec, "my_scene"));
    // The default name is the file stem, and it must be usable in output paths.
    let bad = dir.path().join("my scene.toml");
    std::fs::write(&bad, &unnamed).unwrap();
    let (origin, field, _, _) = scene_err(Scene::load(bad.to_str().unwrap(), &[]));
    assert_eq!((origin.as_str(), field.as_str()), (bad.to_str().unwrap(), "name"));
    assert_eq!(Scene::load(bad.to_str().unwrap(), &sets(&["name=ok"])).unwrap().name, "ok");
}

#[test]
fn defaults_and_camera() {
    let text = "[domain]\nmin = [0, 0, 0]\nmax = [1, 2, 1]\n[[fluid]]\nmin = [0, 0, 0]\nmax = [1, 0.5, 1]\n[simulation]\nparticles = 1000\n";
    let s = Scene::from_toml_str(text, "builtin:x", &[]).unwrap();
    assert_eq!(s.name, "x");
    assert_eq!(s.simulation.smoothing_ratio, 2.0);
    assert_eq!(s.simulation.gravity, [0.0, -9.81, 0.0]);
    assert!(s.simulation.walls);
    assert_eq!(s.simulation.hashing, Hashing::Gpu);
    assert_eq!(s.material.rest_density, 1000.0);
    assert_eq!(s.output.frames, 60);
    assert_eq!(s.output.dir, PathBuf::from("out"));
    assert_eq!((s.render.width, s.render.height, s.render.pass), (256, 256, Pass::Fluid));
    assert_eq!(s.camera.up, [0.0, 1.0, 0.0]);
    let (eye, target) = s.camera.resolved(&s.domain);
    assert_eq!(target, [0.5, 1.0, 0.5]);
    let d: f32 = (0..3).map(|a| (eye[a] - target[a]).powi(2)).sum::<f32>().sqrt();
    let radius = 0.5 * 6f32.sqrt();
    assert!(d * (20f32.to_radians().sin()) > radius, "domain does not fit the view");
    assert!(eye[0] > target[0] && eye[1] > target[1] && eye[2] > target[2]);
    let mut c = s.camera.clone();
    c.target = Some([0.0, 0.0, 0.0]);
    c.position = Some([1.0, 2.0, 3.0]);
    assert_eq!(c.resolved(&s.domain), ([1.0, 2.0, 3.0], [0.0, 0.0, 0.0]));
}

#[test]
fn enums_round_trip() {
    for p in Pass::ALL {
        assert_eq!(p.as_str().parse::<Pass>().unwrap(), p);
    }
    for h in Hashing::ALL {
        assert_eq!(h.as_str().parse::<Hashing>().unwrap(), h);
    }
    let e = "glow".parse::<Pass>().unwrap_err().to_string();
    assert!(e.contains("glow") && e.contains("normals, surface, normals-signed, fluid, depth, thickness, smoothed-depth, fluid-normals"));
    assert!("x".parse::<Hashing>().unwrap_err().to_string().contains("gpu, hybrid, auto"));
}

#[test]
fn to_toml_round_trips() {
    for name in Scene::builtin_names() {
        let s = builtin(name);
        let text = s.to_toml().unwrap();
        let back = Scene::from_toml_str(&text, &s.origin, &[]).unwrap();
        assert_eq!(back, s, "{name}:\n{text}");
    }
}

#[test]
fn mutated_inputs_never_panic() {
    let src = Scene::builtin_source("cube_drop").unwrap();
    let bytes: Vec<char> = src.chars().collect();
    let subs = ['=', '[', ']', '"', '0', '-', 'x', '\n', '.', ',', '#', '9'];
    let mut checked = 0usize;
    let mut try_text = |t: String| {
        if let Ok(s) = Scene::from_toml_str(&t, "fuzz.toml", &[]) {
            if s.particle_count() <= 100_000 {
                assert_eq!(s.sample().pos.len(), s.particle_count());
            }
        }
        checked += 1;
    };
    for i in (0..bytes.len()).step_by(3) {
        let mut del = bytes.clone();
        del.remove(i);
        try_text(del.into_iter().collect());
        let mut rep = bytes.clone();
        rep[i] = subs[i % subs.len()];
        try_text(rep.into_iter().collect());
        try_text(bytes[..i].iter().collect());
    }
    for v in ["1e38", "-1e38", "1e-38", "0", "-0.0", "inf", "nan", "4294967295", "-1", "\"\"", "[]", "{}", "true"] {
        for key in [
            "simulation.spacing", "simulation.particles", "simulation.cfl", "render.width", "domain.max",
            "fluid[0].min", "camera.up", "camera.position", "output.fps", "name", "material.rest_density",
        ] {
            let r = Scene::load("tiny", &[format!("{key}={v}")]);
            if let Ok(s) = r {
                assert!(s.particle_count() as u64 <= MAX_PARTICLES);
            }
        }
    }
    assert!(checked > 100);
}

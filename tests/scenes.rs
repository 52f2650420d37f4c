//! Scene format tests: built-ins, sampling, overrides, and every bad scene fixture.

use std::path::PathBuf;

use std::collections::{BTreeSet, HashMap};

use tidal::error::TidalError;
use tidal::scene::shape::{self, Shape};
use tidal::scene::{ExportFormat, Grid, Hashing, Override, Pass, Scene, Smoothing, MAX_PARTICLES};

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
    assert_eq!(Scene::builtin_names(), ["cube_drop", "dam_break", "tiny", "pool", "droplet", "obstacle_dam", "bunny_bath", "wave_tank", "floating", "fountain"]);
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
        ("fluid[3].min=[0,0,0]", "fluid[3].min", "valid indices: 0..1"),
        ("fluid[0].colour=1", "fluid[0].colour", "unknown key `colour` in [[fluid]] #0; allowed keys: min, max, velocity"),
        ("render.wid\u{200b}th=5", "render.\"wid\\u{200b}th\"", "did you mean `width`? (it contains the invisible character(s) U+200B)"),
        ("render.hieght=5", "render.hieght", "did you mean `height`?"),
        ("simulation.spacing=1e-300", "simulation.spacing", "1e-300 is too small for a 32-bit float"),
        ("simulation.gravity=[0,1e39,0]", "simulation.gravity", "element 1: 1e39 is too large for a 32-bit float"),
        ("render.width=-3", "render.width", "expected an integer in 0..=4294967295, got integer -3"),
        ("output.export=[\"ply\",\"png\"]", "output.export", "element 1: unknown value \"png\"; allowed: ply, vtk"),
        ("render=5", "render", "expected a [render] table with keys width, height, pass"),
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

/// serde (scene files) and strum (`as_str`, `Display`, `FromStr`) spell every variant alike.
fn names_agree<T>(all: &[T])
where
    T: Copy + PartialEq + std::fmt::Debug + std::fmt::Display + serde::Serialize + std::str::FromStr,
    <T as std::str::FromStr>::Err: std::fmt::Debug,
{
    for v in all {
        let serde_name = toml::Value::try_from(v).unwrap();
        assert_eq!(serde_name.as_str(), Some(v.to_string().as_str()), "{v:?}");
        assert_eq!(&v.to_string().parse::<T>().unwrap(), v);
    }
}

#[test]
fn enums_round_trip() {
    names_agree(&Pass::ALL);
    names_agree(&Hashing::ALL);
    names_agree(&Smoothing::ALL);
    names_agree(&ExportFormat::ALL);
    for p in Pass::ALL {
        assert_eq!(p.as_str().parse::<Pass>().unwrap(), p);
    }
    assert_eq!(Pass::ALL.len(), 8);
    assert_eq!("VTK".parse::<ExportFormat>().unwrap(), ExportFormat::Vtk);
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

/// Table heading (`""`, `[render]`, `[[fluid]]`) -> key -> column name -> cell, from the key
/// tables of `scenes/README.md`.
fn readme_keys() -> HashMap<(String, String), HashMap<String, String>> {
    let text = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/README.md")).unwrap();
    let cells = |line: &str| -> Vec<String> {
        let mut out = vec![String::new()];
        let mut prev = ' ';
        for c in line.trim().trim_start_matches('|').trim_end_matches('|').chars() {
            if c == '|' && prev != '\\' {
                out.push(String::new());
            } else {
                out.last_mut().unwrap().push(c);
            }
            prev = c;
        }
        out.into_iter().map(|c| c.trim().replace("\\|", "|")).collect()
    };
    let mut out = HashMap::new();
    let mut table: Option<String> = None;
    let mut columns: Vec<String> = Vec::new();
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            table = if h.starts_with("Top level") {
                Some(String::new())
            } else if h.starts_with('`') {
                h.split('`').nth(1).filter(|t| t.starts_with('[')).map(str::to_string)
            } else {
                None
            };
            columns.clear();
            continue;
        }
        let Some(t) = &table else { continue };
        if line.starts_with("| key") {
            columns = cells(line);
        } else if line.starts_with("| `") && !columns.is_empty() {
            let row = cells(line);
            let key = row[0].trim_matches('`').to_string();
            let map = columns.iter().cloned().zip(row.iter().cloned()).collect();
            assert!(out.insert((t.clone(), key.clone()), map).is_none(), "{t} {key} is documented twice");
        }
    }
    out
}

fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::*;
    match (a, b) {
        (Integer(x), Float(y)) | (Float(y), Integer(x)) => (*x as f32) == (*y as f32),
        (Float(x), Float(y)) => (*x as f32) == (*y as f32),
        (Array(x), Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_value(p, q)),
        _ => a == b,
    }
}

/// Every key of the serde structs is documented in scenes/README.md and every documented key
/// exists, with the type, required-ness, default and enum values the structs have.
#[test]
fn readme_documents_exactly_the_schema_keys() {
    let doc = readme_keys();
    let schema: Vec<shape::Key> = shape::keys();
    let ours: BTreeSet<(String, String)> = schema.iter().map(|k| (k.table.clone(), k.name.to_string())).collect();
    let theirs: BTreeSet<(String, String)> = doc.keys().cloned().collect();
    let missing: Vec<_> = ours.difference(&theirs).collect();
    let extra: Vec<_> = theirs.difference(&ours).collect();
    assert!(missing.is_empty(), "keys of the scene structs that scenes/README.md does not document: {missing:?}");
    assert!(extra.is_empty(), "keys scenes/README.md documents that the scene structs do not have: {extra:?}");

    // Defaults, as the structs give them: a minimal scene written back with every key.
    let minimal = "[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[[fluid]]\nmin = [0, 0, 0]\nmax = [0.5, 0.5, 0.5]\n";
    let written: toml::Table = Scene::from_toml_str(minimal, "builtin:x", &["simulation.particles=1000".into()])
        .unwrap()
        .to_toml()
        .unwrap()
        .parse()
        .unwrap();
    let default_of = |table: &str, key: &str| -> Option<toml::Value> {
        let inner = table.trim_matches(|c| c == '[' || c == ']');
        let t = match table {
            "" => &written,
            _ if table.starts_with("[[") => written.get(inner)?.as_array()?.first()?.as_table()?,
            _ => written.get(inner)?.as_table()?,
        };
        t.get(key).cloned()
    };
    let mut literal_defaults = 0;
    for k in &schema {
        let row = &doc[&(k.table.clone(), k.name.to_string())];
        let at = format!("{} `{}`", if k.table.is_empty() { "top level" } else { &k.table }, k.name);
        assert_eq!(row["type"], k.shape.type_name(), "{at}: type");
        let default = row["default"].as_str();
        if k.required {
            assert_eq!(default, "required", "{at}: the structs require it");
            continue;
        }
        assert_ne!(default, "required", "{at}: the structs do not require it");
        let literal = default.starts_with('`') && default.ends_with('`') && default.matches('`').count() == 2;
        if k.optional {
            assert!(!literal, "{at}: an optional key has no value by default, the README says {default}");
        } else if literal {
            let want: toml::Table = format!("v = {}", default.trim_matches('`')).parse().unwrap();
            let got = default_of(&k.table, k.name).unwrap_or_else(|| panic!("{at}: no default written"));
            assert!(same_value(&want["v"], &got), "{at}: README default {default}, the structs' {got}");
            literal_defaults += 1;
        }
        let variants = match &k.shape {
            Shape::Enum(v) => Some(v),
            Shape::List(e) => match &**e {
                Shape::Enum(v) => Some(v),
                _ => None,
            },
            _ => None,
        };
        if let Some(v) = variants {
            let allowed = row.get("allowed").unwrap_or_else(|| panic!("{at}: no allowed column"));
            let named: BTreeSet<&str> = allowed.split('`').skip(1).step_by(2).map(|w| w.trim_matches('"')).collect();
            assert_eq!(named, v.iter().copied().collect::<BTreeSet<_>>(), "{at}: allowed values");
        }
    }
    assert!(literal_defaults >= 30, "only {literal_defaults} defaults were compared");
}

#[test]
fn the_schema_is_read_from_the_structs() {
    let keys = shape::keys();
    let find = |t: &str, n: &str| keys.iter().find(|k| k.table == t && k.name == n).unwrap_or_else(|| panic!("{t} {n}"));
    assert_eq!(find("[domain]", "min").shape, Shape::Tuple(3, Box::new(Shape::Float)));
    assert!(find("[domain]", "min").required && find("[[fluid]]", "max").required);
    assert!(!find("[[fluid]]", "velocity").required);
    let spacing = find("[simulation]", "spacing");
    assert!(spacing.optional && !spacing.required && spacing.shape == Shape::Float);
    assert_eq!(find("[simulation]", "particles").shape, Shape::Int);
    let pass_names: Vec<&str> = Pass::ALL.iter().map(|p| p.as_str()).collect();
    assert_eq!(find("[render]", "pass").shape, Shape::Enum(Box::leak(pass_names.into_boxed_slice())));
    assert_eq!(find("[output]", "export").shape.type_name(), "array of strings");
    assert_eq!(find("", "name").shape, Shape::Str);
    let top = shape::scene().field_names();
    assert_eq!(top, ["name", "description", "domain", "fluid", "obstacle", "emitter", "drain", "simulation", "material", "output", "mesh", "render", "camera", "diffuse"]);
}

#[test]
fn flags_are_overrides_named_after_the_flag() {
    let flag = Override::flag("--particles", "simulation.particles", toml::Value::Integer(0));
    let (origin, field, msg, shown) = scene_err(Scene::load_with("tiny", &[flag]));
    assert_eq!((origin.as_str(), field.as_str()), ("--particles (--set simulation.particles)", "simulation.particles"));
    assert!(msg.contains("0 is out of range"), "{shown}");
    // A flag after a --set wins, and the origin follows the last override of the key.
    let set = Override::parse_set("render.width=64").unwrap();
    let size = Override::flag("--size", "render.width", toml::Value::Integer(96));
    let s = Scene::load_with("tiny", &[set.clone(), size]).unwrap();
    assert_eq!(s.render.width, 96);
    assert_eq!(s.origin_of("render.width"), "--size (--set render.width)");
    assert_eq!(s.origin_of("render.height"), "builtin:tiny");
    let bad = Override::flag("--size", "render.width", toml::Value::Integer(8));
    let (origin, ..) = scene_err(Scene::load_with("tiny", &[set, bad]));
    assert_eq!(origin, "--size (--set render.width)");
    // Removing a key: --export-every drops export_fps.
    let rm = Override::flag_remove("--export-every", "output.export_fps");
    let s = Scene::load_with("tiny", &[Override::parse_set("output.export_fps=10").unwrap(), rm]).unwrap();
    assert_eq!(s.output.export_fps, None);
    // Errors about a table name an override of a key inside it.
    let (origin, field, ..) = scene_err(Scene::load("tiny", &sets(&["fluid[0].max=[0.3,0.6,0.65]"])));
    assert_eq!((origin.as_str(), field.as_str()), ("--set", "fluid[0].max"));
}

#[test]
fn set_reaches_entries_of_arrays_of_tables() {
    let text = "[domain]\nmin = [0, 0, 0]\nmax = [2, 1, 1]\n[[fluid]]\nmin = [0, 0, 0]\nmax = [0.5, 0.5, 0.5]\n\
                [[fluid]]\nmin = [1, 0, 0]\nmax = [1.5, 0.5, 0.5]\n[simulation]\nspacing = 0.05\n";
    let s = Scene::from_toml_str(text, "two.toml", &sets(&["fluid[1].velocity=[0,0,1]"])).unwrap();
    assert_eq!((s.fluid[0].velocity, s.fluid[1].velocity), ([0.0; 3], [0.0, 0.0, 1.0]));
    let (origin, field, msg, _) = scene_err(Scene::from_toml_str(text, "two.toml", &sets(&["fluid[1].max=[1.5,0.5,2]"])));
    assert_eq!((origin.as_str(), field.as_str()), ("--set", "fluid[1].max"));
    assert!(msg.contains("outside the domain"), "{msg}");
    let (_, field, msg, _) = scene_err(Scene::from_toml_str(text, "two.toml", &sets(&["fluid[2].min=[0,0,0]"])));
    assert_eq!(field, "fluid[2].min");
    assert!(msg.contains("valid indices: 0..2"), "{msg}");
}

#[test]
fn grid_counts_never_wrap() {
    // 2^22 cells per axis: 2^66 cells in all, more than u64 holds.
    let g = Grid::new([0.0; 3], [4194304.0; 3], 1.0);
    assert_eq!(g.dims, [4194304; 3]);
    assert_eq!(g.cells, None);
    assert!((g.approx_cells - 2f64.powi(66)).abs() < 1e6);
    assert_eq!(g.dims_u32(), [4194304, 4194304, 4194304, u32::MAX]);
    let g = Grid::new([0.0; 3], [1.0, 2.0, 0.25], 0.1);
    assert_eq!((g.dims, g.cells), ([10, 20, 3], Some(600)));
    assert_eq!(tidal::sim::setup::grid_dims([0.0; 3], [1.0, 2.0, 0.25], 0.1), [10, 20, 3, 600]);
    // A domain whose grid would wrap a 64-bit count is a scene error stating the real magnitude.
    let (_, field, msg, _) = scene_err(Scene::load("tiny", &sets(&["domain.max=[1e7,1e7,1e7]"])));
    assert_eq!(field, "domain.max");
    assert!(msg.contains("about 8.0e24 grid cells") && msg.contains("at most 4,294,967,295"), "{msg}");
}

#[test]
fn to_toml_writes_sections_in_schema_order() {
    let text = builtin("tiny").to_toml().unwrap();
    let heads: Vec<&str> = text.lines().filter(|l| l.starts_with('[')).collect();
    assert_eq!(heads, ["[domain]", "[[fluid]]", "[simulation]", "[material]", "[output]", "[mesh]", "[render]", "[camera]", "[diffuse]"]);
    assert!(text.starts_with("name = \"tiny\"\n"), "{text}");
}

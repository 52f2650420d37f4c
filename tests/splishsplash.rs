//! SPlisHSPlasH JSON scenes (`tidal render scene.json`, `tidal convert`), driven through the
//! binary as a user would, plus the mapping itself through `scene::json::to_table` where the
//! `[[obstacle]]` tables it writes cannot be run yet. Fixtures: tests/fixtures/splishsplash/
//! (written for tidal from SPlisHSPlasH's doc/file_format.md, not copied from its scenes).
//!
//! Tests marked `needs [[obstacle]]` wait for the obstacles branch: until `Scene` has
//! `[[obstacle]]`, a scene with a static rigid body other than the domain is rejected.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tidal::scene::json::to_table;
use tidal::scene::Scene;
use toml::Value;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/splishsplash").join(name)
}

fn tidal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tidal")).args(args).output().expect("run tidal")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn mapped(name: &str) -> tidal::scene::json::Mapped {
    let path = fixture(name);
    let text = std::fs::read_to_string(&path).unwrap();
    to_table(&text, path.to_str().unwrap()).unwrap()
}

fn get<'a>(t: &'a toml::Table, dotted: &str) -> &'a Value {
    let mut v: Option<&Value> = None;
    for part in dotted.split('.') {
        let (key, index) = match part.split_once('[') {
            Some((k, i)) => (k, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
            None => (part, None),
        };
        let table = match v {
            None => t,
            Some(x) => x.as_table().unwrap_or_else(|| panic!("{dotted}: {part} is not in a table")),
        };
        let mut x = table.get(key).unwrap_or_else(|| panic!("{dotted}: no {key} in {table:?}"));
        if let Some(i) = index {
            x = &x.as_array().unwrap()[i];
        }
        v = Some(x);
    }
    v.unwrap()
}

fn f(t: &toml::Table, dotted: &str) -> f64 {
    get(t, dotted).as_float().unwrap_or_else(|| panic!("{dotted} is not a float: {:?}", get(t, dotted)))
}

fn f3(t: &toml::Table, dotted: &str) -> [f64; 3] {
    let a = get(t, dotted).as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_float().unwrap())
}

fn close3(got: [f64; 3], want: [f64; 3], what: &str) {
    for k in 0..3 {
        assert!((got[k] - want[k]).abs() < 1e-6, "{what}: got {got:?}, want {want:?}");
    }
}

/// The PNG frames of OUT/<name>/<pass>/, by name and content.
fn frames(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    out.sort();
    out
}

/// Renders SCENE into OUT with tiny settings; returns stderr.
fn render(scene: &Path, out: &Path) -> String {
    let o = tidal(&["render", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--size", "64x64", "--progress", "none"]);
    assert!(o.status.success(), "render {}: {}", scene.display(), stderr(&o));
    stderr(&o)
}

/// Renders the JSON scene and its conversion; the frames must be the same bytes.
fn round_trip(json: &str, name: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let toml = tmp.path().join("converted").join(format!("{name}.toml"));
    std::fs::create_dir_all(toml.parent().unwrap()).unwrap();
    let o = tidal(&["convert", fixture(json).to_str().unwrap(), toml.to_str().unwrap()]);
    assert!(o.status.success(), "convert: {}", stderr(&o));
    let text = std::fs::read_to_string(&toml).unwrap();
    assert!(text.starts_with("# Converted by `tidal convert` from the SPlisHSPlasH scene "), "{text}");
    render(&fixture(json), &tmp.path().join("a"));
    render(&toml, &tmp.path().join("b"));
    let a = frames(&tmp.path().join("a").join(name).join("fluid"));
    let b = frames(&tmp.path().join("b").join(name).join("fluid"));
    assert_eq!(a.len(), 2, "stopAt 0.1 s at dataExportFPS 20 is 2 frames");
    assert_eq!(a.iter().map(|x| &x.0).collect::<Vec<_>>(), b.iter().map(|x| &x.0).collect::<Vec<_>>());
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{name}: the JSON scene and its conversion rendered different frames");
    }
}

#[test]
fn json_scene_and_its_conversion_render_the_same_frames() {
    round_trip("tank.json", "tank");
}

#[test]
fn dam_break_with_a_box_obstacle_renders_and_round_trips() {
    round_trip("dam_break.json", "dam_break");
}

#[test]
fn converted_mesh_paths_are_relative_to_the_toml_file() {
    let tmp = tempfile::tempdir().unwrap();
    let toml = tmp.path().join("deep").join("mesh_obstacle.toml");
    std::fs::create_dir_all(toml.parent().unwrap()).unwrap();
    let o = tidal(&["convert", fixture("mesh_obstacle.json").to_str().unwrap(), toml.to_str().unwrap()]);
    assert!(o.status.success(), "convert: {}", stderr(&o));
    let doc: toml::Table = std::fs::read_to_string(&toml).unwrap().parse().unwrap();
    let mesh = get(&doc, "obstacle[0].mesh").as_str().unwrap();
    let resolved = toml.parent().unwrap().join(mesh);
    assert_eq!(std::fs::canonicalize(resolved).unwrap(), std::fs::canonicalize(fixture("meshes/octahedron.obj")).unwrap(), "{mesh}");
    assert!(Path::new(mesh).is_relative(), "{mesh}");
    // And it loads and validates from there.
    Scene::load(toml.to_str().unwrap(), &[]).unwrap();
}

#[test]
fn the_older_flat_format_and_the_namespaced_one_map_alike() {
    // tank.json: flat solver and material keys (SPlisHSPlasH before 2.13), a fluid block;
    // tank_namespaced.json: the same scene with "DFSPH", "Standard viscosity", "XSPH" blocks and
    // the fluid as a FluidModels box OBJ.
    let mut a = mapped("tank.json").table;
    let mut b = mapped("tank_namespaced.json").table;
    a.remove("description");
    b.remove("description");
    assert_eq!(a, b);
}

#[test]
fn the_dam_break_maps_onto_domain_fluid_obstacle_and_settings() {
    let m = mapped("dam_break.json");
    let t = &m.table;
    // The inverted unit box, scaled [1, 0.5, 0.3] and centred at [0.5, 0.25, 0.15].
    close3(f3(t, "domain.min"), [0.0, 0.0, 0.0], "domain.min");
    close3(f3(t, "domain.max"), [1.0, 0.5, 0.3], "domain.max");
    assert_eq!(get(t, "domain.slip").as_str(), Some("free-slip"), "no viscosityBoundary: SPlisHSPlasH's walls have no viscosity");
    // SPlisHSPlasH samples round(extent / d) - 1 particles per axis from one diameter inside the
    // block: 11 x 13 x 11 at d = 0.025, i.e. tidal's block from 0.0125 with 11, 13, 11 spacings.
    close3(f3(t, "fluid[0].min"), [0.0125, 0.0125, 0.0125], "fluid[0].min");
    close3(f3(t, "fluid[0].max"), [0.2875, 0.3375, 0.2875], "fluid[0].max");
    // The box obstacle: block.obj spans 0..1, so its centre (0.5, 0.5, 0.5) scaled and turned
    // 30 degrees about y, plus the translation, is where tidal's box centre goes.
    let o = "obstacle[0]";
    assert_eq!(get(t, &format!("{o}.shape")).as_str(), Some("box"));
    close3(f3(t, &format!("{o}.size")), [1.0, 1.0, 1.0], "size");
    close3(f3(t, &format!("{o}.scale")), [0.1, 0.15, 0.1], "scale");
    close3(f3(t, &format!("{o}.axis")), [0.0, 1.0, 0.0], "axis");
    assert!((f(t, &format!("{o}.angle")) - 30.0).abs() < 1e-4);
    let (s, c) = (30f64.to_radians().sin(), 30f64.to_radians().cos());
    close3(f3(t, &format!("{o}.translation")), [0.6 + 0.05 * c + 0.05 * s, 0.075, 0.1 - 0.05 * s + 0.05 * c], "translation");
    // Settings: spacing 2 r, cfl 0.4 cflFactor, maxError in percent.
    assert_eq!(f(t, "simulation.spacing"), 0.025);
    assert_eq!(get(t, "simulation.solver").as_str(), Some("dfsph"));
    assert_eq!(f(t, "simulation.cfl"), 0.4);
    assert_eq!(f(t, "simulation.dt_max"), 0.004);
    assert_eq!(f(t, "simulation.max_density_error"), 0.001);
    assert_eq!(f(t, "simulation.max_divergence_error"), 0.001);
    assert_eq!(get(t, "simulation.max_iterations").as_integer(), Some(60));
    assert_eq!(f(t, "simulation.xsph"), 0.05);
    assert_eq!(f(t, "material.viscosity"), 0.001);
    assert_eq!(f(t, "material.rest_density"), 1000.0);
    assert_eq!(get(t, "material.surface_tension_model").as_str(), Some("none"));
    assert_eq!(get(t, "output.frames").as_integer(), Some(2));
    assert_eq!(f(t, "output.fps"), 20.0);
    let w = m.warnings.join("\n");
    assert!(w.contains("Configuration.boundaryHandlingMethod: 2 (volume maps, Bender et al. 2019) is not used"), "{w}");
    assert!(w.contains("RigidBodies[*].mapResolution is not used (entries 0, 1)"), "{w}");
    assert!(w.contains("RigidBodies[1].color is not used"), "{w}");
}

#[test]
fn mesh_obstacles_keep_their_path_and_unused_keys_collapse_across_entries() {
    let m = mapped("mesh_obstacle.json");
    let t = &m.table;
    assert_eq!(get(t, "obstacle[0].shape").as_str(), Some("mesh"));
    assert_eq!(get(t, "obstacle[0].mesh").as_str(), Some("meshes/octahedron.obj"), "relative to the JSON file's folder, as written");
    close3(f3(t, "obstacle[0].translation"), [0.65, 0.1, 0.15], "translation");
    close3(f3(t, "obstacle[0].scale"), [0.2, 0.2, 0.2], "one number scales every axis");
    close3(f3(t, "obstacle[0].axis"), [0.0, 0.0, 1.0], "the axis is normalised");
    assert!((f(t, "obstacle[0].angle") - 90.0).abs() < 1e-4, "radians become degrees");
    assert_eq!(get(t, "obstacle[1].shape").as_str(), Some("box"));
    let w = &m.warnings;
    let color: Vec<_> = w.iter().filter(|x| x.contains(".color")).collect();
    assert_eq!(color.len(), 1, "{w:#?}");
    assert!(color[0].contains("RigidBodies[*].color is not used (entries 1, 2)"), "{w:#?}");
    assert!(w.iter().any(|x| x.contains("RigidBodies[2].isWall: true is not used")), "{w:#?}");
    assert!(w.iter().any(|x| x.contains("FluidBlocks[0].denseMode: 1 (a denser packing) is not used")), "{w:#?}");
}

#[test]
fn unused_keys_are_warned_once_each_on_stderr() {
    let tmp = tempfile::tempdir().unwrap();
    let err = render(&fixture("tank.json"), tmp.path());
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("tidal: warning: ")).collect();
    for key in [
        "Configuration.numberOfStepsPerRenderUpdate is not used",
        "Configuration.timeStepSize is not used",
        "Configuration.stiffness is not used",
        "Configuration.exponent is not used",
        "RigidBodies[0].color is not used",
        "RigidBodies[0].mapResolution is not used",
        "Materials[0].colorMapType is not used",
        "Materials[0].surfaceTension is not used",
    ] {
        let n = warnings.iter().filter(|l| l.contains(key)).count();
        assert_eq!(n, 1, "{key}: {n} times in\n{err}");
    }
    let mut unique = warnings.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), warnings.len(), "a warning repeated:\n{err}");
    // Mapped keys are not reported.
    for used in ["particleRadius", "cflFactor", "maxError", "density0", "Materials[0].viscosity ", "initialVelocity", "cameraPosition"] {
        assert!(!err.contains(used), "{used} is mapped but warned about:\n{err}");
    }
    assert!(warnings.iter().all(|l| l.contains("tank.json: ")), "each warning names the file:\n{err}");
}

#[test]
fn overrides_apply_to_json_scenes_as_to_toml_ones() {
    let path = fixture("tank.json");
    let spec = path.to_str().unwrap();
    let scene = Scene::load(spec, &["output.frames=1".into(), "material.viscosity=0.002".into()]).unwrap();
    assert_eq!(scene.output.frames, 1);
    assert_eq!(scene.material.viscosity, 0.002);
    assert_eq!(scene.particle_count(), 11 * 11 * 11, "SPlisHSPlasH's 11 particles per axis in a 0.3 m block at r = 0.0125");
    assert!(!scene.warnings.is_empty());
    let e = Scene::load(spec, &["material.viscosity=-1".into()]).unwrap_err().to_string();
    assert!(e.starts_with("--set: field `material.viscosity`"), "{e}");
    assert!(!e.contains("converted from"), "an override's error is the override's: {e}");
}

#[test]
fn wcsph_scenes_get_the_speed_of_sound_of_their_equation_of_state() {
    // p = k ((rho / rho0)^n - 1): c^2 = n k / rho0 = 7 * 50000 / 1000.
    let tmp = tempfile::tempdir().unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(fixture("tank_namespaced.json")).unwrap()).unwrap();
    v["Configuration"]["simulationMethod"] = 0.into();
    for (list, key) in [("RigidBodies", "geometryFile"), ("FluidModels", "particleFile")] {
        let rel = v[list][0][key].as_str().unwrap().to_string();
        v[list][0][key] = fixture(&rel).to_str().unwrap().into();
    }
    let path = tmp.path().join("wcsph.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let scene = Scene::load(path.to_str().unwrap(), &[]).unwrap();
    assert_eq!(scene.simulation.solver, tidal::scene::Solver::Wcsph);
    assert!((scene.simulation.speed_of_sound - 350f32.sqrt()).abs() < 1e-4, "{}", scene.simulation.speed_of_sound);
    let w = scene.warnings.join("\n");
    assert!(w.contains("Configuration.DFSPH is not used"), "{w}");
    assert!(w.contains("tidal's equation of state is linear"), "{w}");
}

#[test]
fn a_missing_unit_box_obj_is_taken_as_splishsplashs_unit_box() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(fixture("tank.json")).unwrap().replace("meshes/tank.obj", "../models/UnitBox.obj");
    let path = tmp.path().join("unitbox.json");
    std::fs::write(&path, text).unwrap();
    let m = to_table(&std::fs::read_to_string(&path).unwrap(), path.to_str().unwrap()).unwrap();
    close3(f3(&m.table, "domain.min"), [0.0, 0.0, 0.0], "domain.min");
    close3(f3(&m.table, "domain.max"), [0.9, 0.4, 0.3], "domain.max");
    assert!(m.warnings.iter().any(|w| w.contains("RigidBodies[0].geometryFile") && w.contains("taken as SPlisHSPlasH's data/models/UnitBox.obj")), "{:#?}", m.warnings);
}

/// `"isDynamic": true` with a `density` maps to a dynamic obstacle of that density, and the scene
/// loads (validates) as a tidal scene.
#[test]
fn a_dynamic_rigid_body_maps_to_a_dynamic_obstacle() {
    let m = mapped("dynamic_body.json");
    assert_eq!(get(&m.table, "obstacle[0].dynamic").as_bool(), Some(true));
    assert_eq!(get(&m.table, "obstacle[0].density").as_float(), Some(500.0));
    assert_eq!(get(&m.table, "obstacle[0].shape").as_str(), Some("box"));
    let scene = Scene::load(fixture("dynamic_body.json").to_str().unwrap(), &["simulation.particles=2000".into()]).unwrap();
    assert!(scene.obstacle[0].dynamic && scene.obstacle[0].density == Some(500.0));
}

#[test]
fn bad_json_scenes_are_scene_errors_naming_the_path_and_value() {
    let cases: &[(&str, &[&str])] = &[
        ("syntax.json", &["JSON syntax error at line 5, column 3", "expected `,` or `}`", "\"simulationMethod\": 4"]),
        ("emitter_type.json", &["field `Emitters[0].type`", "3 is not an emitter type", "allowed: 0 (box), 1 (circle)"]),
        ("mesh_missing.json", &["field `RigidBodies[1].geometryFile`", "\"../meshes/pillar.obj\" not found", "relative to the scene file's folder"]),
        ("no_domain.json", &["field `RigidBodies`", "the domain cannot be derived", "\"mapInvert\": true"]),
        ("wall_not_box.json", &["field `RigidBodies[0].geometryFile`", "octahedron.obj (6 distinct vertices)", "must be an axis-aligned box mesh"]),
        ("wall_rotated.json", &["field `RigidBodies[0]`", "rotated off the axes"]),
        ("pbf.json", &["field `Configuration.simulationMethod`", "2 (PBF) is not supported", "allowed: 0 (WCSPH), 4 (DFSPH)"]),
        ("sim2d.json", &["field `Configuration.sim2D`", "2D simulations are not supported"]),
        ("two_phases.json", &["field `FluidBlocks[1].id`", "\"Oil\" is a second fluid phase"]),
        ("viscosity_method.json", &["field `Materials[0].viscosityMethod`", "2 (Bender and Koschier 2017) is not supported", "allowed: 0 (none), 1 (standard)"]),
        ("particle_file.json", &["field `FluidModels[0].particleFile`", "\"../models/bunny.bgeo\"", "particle files (.bgeo) cannot be read"]),
        ("max_error.json", &["field `simulation.max_density_error`", "0.5 is out of range", "(converted from `Configuration.DFSPH.maxError`)"]),
        ("radius.json", &["field `Configuration.particleRadius`", "must be a number, got \"0.01\""]),
        ("block_too_small.json", &["field `FluidBlocks[0]`", "0.05 m along y", "no particles at particleRadius 0.0125"]),
    ];
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let mut failures = Vec::new();
    for (file, says) in cases {
        let path = fixture(&format!("bad/{file}"));
        let spec = path.to_str().unwrap();
        for cmd in [vec!["render", spec, "--out", out, "--progress", "none"], vec!["convert", spec, &format!("{out}/x.toml")]] {
            let o = tidal(&cmd);
            let err = stderr(&o);
            let prefix = format!("tidal: error: {spec}: ");
            if o.status.code() != Some(2) || !err.starts_with(&prefix) || err.contains("panicked") {
                failures.push(format!("{} {file}: exit {:?}, stderr:\n{err}", cmd[0], o.status.code()));
                continue;
            }
            for s in *says {
                if !err.contains(s) {
                    failures.push(format!("{} {file}: no {s:?} in\n{err}", cmd[0]));
                }
            }
        }
    }
    assert!(!Path::new(&format!("{out}/x.toml")).exists(), "a failed convert wrote its output");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn convert_refuses_to_overwrite_without_force_and_checks_its_arguments() {
    let tmp = tempfile::tempdir().unwrap();
    let dst = tmp.path().join("tank.toml");
    std::fs::write(&dst, "# mine\n").unwrap();
    let src = fixture("tank.json");
    let o = tidal(&["convert", src.to_str().unwrap(), dst.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("exists; pass --force to overwrite it"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&dst).unwrap(), "# mine\n", "the file was touched");
    let o = tidal(&["convert", src.to_str().unwrap(), dst.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let scene = Scene::load(dst.to_str().unwrap(), &[]).unwrap();
    assert_eq!(scene.name, "tank", "the converted scene keeps the JSON scene's name");
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 1, "temporary files left: {leftovers:?}");
    for (args, says) in [
        (vec!["convert", "scenes/tiny.toml", "x.toml"], "must be a SPlisHSPlasH scene (.json)"),
        (vec!["convert", src.to_str().unwrap(), "x.txt"], "must be a .toml file"),
    ] {
        let o = tidal(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
    }
}

/// `Emitters` become `[[emitter]]`s: a box emitter (type 0) a rectangle of `width` x `height`
/// particle diameters emitting along x; a circle (type 1) rotated 90 degrees about z a disc
/// emitting along y, with its start and end times; the scene then loads and its lattices hold
/// the points SPlisHSPlasH emits (16 for 4 x 4; 21 within the 5-wide circle).
#[test]
fn emitters_map_to_emitter_entries() {
    let path = fixture("emitters.json");
    let m = to_table(&std::fs::read_to_string(&path).unwrap(), path.to_str().unwrap()).unwrap();
    let e = m.table["emitter"].as_array().unwrap();
    assert_eq!(e.len(), 2);
    assert_eq!(get(&m.table, "emitter[0].shape").as_str(), Some("rectangle"));
    let size = get(&m.table, "emitter[0].size").as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect::<Vec<_>>();
    assert!((size[0] - 0.1).abs() < 1e-9 && (size[1] - 0.1).abs() < 1e-9, "{size:?}");
    close3(f3(&m.table, "emitter[0].normal"), [1.0, 0.0, 0.0], "emitter[0].normal");
    close3(f3(&m.table, "emitter[0].center"), [0.5, 0.3, 0.15], "emitter[0].center");
    assert_eq!(get(&m.table, "emitter[1].shape").as_str(), Some("disc"));
    assert!((f(&m.table, "emitter[1].radius") - 0.0625).abs() < 1e-9);
    close3(f3(&m.table, "emitter[1].normal"), [0.0, 1.0, 0.0], "emitter[1].normal");
    assert!((f(&m.table, "emitter[1].speed") - 2.0).abs() < 1e-12);
    assert!((f(&m.table, "emitter[1].start") - 0.05).abs() < 1e-12 && (f(&m.table, "emitter[1].stop") - 0.5).abs() < 1e-12);
    let scene = Scene::load(path.to_str().unwrap(), &[]).unwrap();
    let s = scene.spacing();
    assert_eq!(scene.emitter[0].points(s).len(), 16);
    assert_eq!(scene.emitter[1].points(s).len(), 21);
}

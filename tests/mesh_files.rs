//! Mesh obstacles from STL and PLY files (src/sim/mesh_file.rs): the same cube written as OBJ,
//! binary and ASCII STL, and ASCII and binary PLY samples exactly the same boundary particles and
//! removes the same fluid (the lattice points lie off the faces, so exact equality is the fair
//! tolerance); broken files are errors naming the file and what is wrong, through the binary.

use std::path::Path;
use std::process::Command;

use tidal::scene::Scene;
use tidal::sim::SimSetup;

/// The cube [-1, 1]^3: 8 corners and 12 outward triangles (counter-clockwise seen from outside).
const CORNERS: [[f32; 3]; 8] = [[-1., -1., -1.], [1., -1., -1.], [1., 1., -1.], [-1., 1., -1.], [-1., -1., 1.], [1., -1., 1.], [1., 1., 1.], [-1., 1., 1.]];
const TRIS: [[usize; 3]; 12] = [
    [0, 3, 2], [0, 2, 1], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
    [3, 7, 6], [3, 6, 2], [0, 4, 7], [0, 7, 3], [1, 2, 6], [1, 6, 5],
];

fn obj() -> Vec<u8> {
    let mut s = String::new();
    CORNERS.iter().for_each(|c| s += &format!("v {} {} {}\n", c[0], c[1], c[2]));
    TRIS.iter().for_each(|t| s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    s.into_bytes()
}

fn stl_binary() -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(TRIS.len() as u32).to_le_bytes());
    for t in TRIS {
        b.extend_from_slice(&[0u8; 12]); // normal: left 0, recomputed from the winding
        for &i in &t {
            CORNERS[i].iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

fn stl_ascii() -> Vec<u8> {
    let mut s = String::from("solid cube\n");
    for t in TRIS {
        s += "  facet normal 0 0 0\n    outer loop\n";
        for &i in &t {
            s += &format!("      vertex {} {} {}\n", CORNERS[i][0], CORNERS[i][1], CORNERS[i][2]);
        }
        s += "    endloop\n  endfacet\n";
    }
    (s + "endsolid cube\n").into_bytes()
}

fn ply_header(format: &str) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment a cube\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n\
         element face 6\nproperty list uchar int vertex_indices\nend_header\n"
    )
}

/// Quads: PLY polygons are fanned into triangles.
const QUADS: [[usize; 4]; 6] = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [3, 7, 6, 2], [0, 4, 7, 3], [1, 2, 6, 5]];

fn ply_ascii() -> Vec<u8> {
    let mut s = ply_header("ascii");
    CORNERS.iter().for_each(|c| s += &format!("{} {} {}\n", c[0], c[1], c[2]));
    QUADS.iter().for_each(|q| s += &format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]));
    s.into_bytes()
}

fn ply_binary() -> Vec<u8> {
    let mut b = ply_header("binary_little_endian").into_bytes();
    CORNERS.iter().flatten().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
    for q in QUADS {
        b.push(4);
        q.iter().for_each(|&i| b.extend_from_slice(&(i as i32).to_le_bytes()));
    }
    b
}

const BASE: &str = "[domain]\nmin = [0, 0, 0]\nmax = [0.5, 0.4, 0.5]\n[[fluid]]\nmin = [0, 0, 0]\nmax = [0.5, 0.2, 0.5]\n\
                    [simulation]\nspacing = 0.02\n[[obstacle]]\ntranslation = [0.23, 0.133, 0.26]\nrotation = [0, 30, 0]\n";

fn scene_with(dir: &Path, file: &str, bytes: &[u8]) -> String {
    std::fs::write(dir.join(file), bytes).unwrap();
    let path = dir.join(format!("{file}.toml"));
    std::fs::write(&path, format!("{BASE}shape = \"mesh\"\nmesh = \"{file}\"\nscale = [0.061, 0.05, 0.083]\n")).unwrap();
    path.to_string_lossy().into_owned()
}

#[test]
fn stl_and_ply_cubes_sample_like_the_obj_cube_and_the_analytic_box() {
    let dir = tempfile::tempdir().unwrap();
    let boxed = format!("{BASE}shape = \"box\"\nsize = [0.122, 0.1, 0.166]\n");
    let reference = SimSetup::from_scene(&Scene::from_toml_str(&boxed, "box.toml", &[]).unwrap(), u64::MAX).unwrap();
    assert!(reference.obstacles.boundary_counts[0] > 200);
    for (file, bytes) in [("c.obj", obj()), ("c.stl", stl_binary()), ("a.stl", stl_ascii()), ("c.ply", ply_ascii()), ("b.ply", ply_binary())] {
        let scene = Scene::load(&scene_with(dir.path(), file, &bytes), &[]).unwrap_or_else(|e| panic!("{file}: {e}"));
        let s = SimSetup::from_scene(&scene, u64::MAX).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(s.boundary, reference.boundary, "{file}: the boundary particles of the analytic box");
        assert_eq!(s.obstacles.removed, reference.obstacles.removed, "{file}: removed fluid");
        assert_eq!(s.pos, reference.pos, "{file}");
    }
    // Inside-out files are turned the right way out, as OBJ files are.
    let mut flipped = stl_binary();
    for t in 0..TRIS.len() {
        let at = 84 + t * 50 + 12 + 12;
        let second: Vec<u8> = flipped[at..at + 12].to_vec();
        let third: Vec<u8> = flipped[at + 12..at + 24].to_vec();
        flipped[at..at + 12].copy_from_slice(&third);
        flipped[at + 12..at + 24].copy_from_slice(&second);
    }
    let s = SimSetup::from_scene(&Scene::load(&scene_with(dir.path(), "f.stl", &flipped), &[]).unwrap(), u64::MAX).unwrap();
    assert_eq!(s.boundary, reference.boundary, "an inside-out STL");
}

fn render_error(scene: &str) -> String {
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_tidal"))
        .args(["render", scene, "--frames", "1", "--size", "32x32", "--progress", "plain", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{text}");
    assert!(!text.contains("panicked"), "{text}");
    text
}

#[test]
fn broken_stl_and_ply_files_are_scene_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    // An STL with a triangle missing is not closed.
    let mut open = stl_binary();
    open.truncate(84 + 11 * 50);
    open[80..84].copy_from_slice(&11u32.to_le_bytes());
    let e = render_error(&scene_with(dir.path(), "open.stl", &open));
    assert!(e.contains("obstacle[0].mesh") && e.contains("open.stl") && e.contains("not closed"), "{e}");
    // A truncated binary STL.
    let e = render_error(&scene_with(dir.path(), "cut.stl", &stl_binary()[..300]));
    assert!(e.contains("cut.stl") && e.contains("STL"), "{e}");
    // A PLY face naming a vertex past the end.
    let bad = String::from_utf8(ply_ascii()).unwrap().replace("4 1 2 6 5\n", "4 1 2 6 9\n");
    let e = render_error(&scene_with(dir.path(), "bad.ply", bad.as_bytes()));
    assert!(e.contains("bad.ply") && e.contains("face 6") && e.contains("0..8"), "{e}");
    // Not a PLY at all.
    let e = render_error(&scene_with(dir.path(), "junk.ply", b"hello\n"));
    assert!(e.contains("junk.ply") && e.contains("PLY"), "{e}");
    // Another extension.
    let e = render_error(&scene_with(dir.path(), "cube.3ds", &obj()));
    assert!(e.contains("cube.3ds") && e.contains(".stl") && e.contains(".ply"), "{e}");
}

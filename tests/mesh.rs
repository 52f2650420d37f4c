//! Surface meshes (`--export mesh`, splashsurf_lib): the mesh of a resting block is closed,
//! bounds the block within one lattice spacing and encloses its volume within 5 %, through the
//! CLI as a user asks for it and in every format. The files are re-read with small parsers
//! written here, independent of the writer.

use std::path::Path;
use std::process::Command;

use tidal::output::mesh::{encode, reconstruct, MeshSettings, SurfaceMesh};
use tidal::scene::{MeshCfg, MeshFormat};

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

/// The block of the tests: resting on the floor of a 1 m box, against no other wall.
const BLOCK_MIN: [f32; 3] = [0.3, 0.0, 0.25];
const BLOCK_MAX: [f32; 3] = [0.54, 0.16, 0.45];
const SPACING: f32 = 0.01;

fn block_volume() -> f64 {
    (0..3).map(|a| f64::from(BLOCK_MAX[a] - BLOCK_MIN[a])).product()
}

/// The lattice points of the block, as the scene's sampling places them: `min + (i + 0.5) s`.
fn lattice() -> Vec<[f32; 3]> {
    let n = |a: usize| ((BLOCK_MAX[a] - BLOCK_MIN[a]) / SPACING).round() as u32;
    let c = |a: usize, i: u32| BLOCK_MIN[a] + (i as f32 + 0.5) * SPACING;
    let mut out = Vec::new();
    for i in 0..n(0) {
        for j in 0..n(1) {
            for k in 0..n(2) {
                out.push([c(0, i), c(1, j), c(2, k)]);
            }
        }
    }
    out
}

/// Closed (every edge in exactly two triangles), faces within one spacing of the block's, the
/// enclosed volume within 5 % of the block's (and positive: the triangles face outwards).
fn check_block_mesh(mesh: &SurfaceMesh, what: &str) {
    assert!(mesh.triangles.len() > 100, "{what}: only {} triangles", mesh.triangles.len());
    let (boundary, non_manifold) = mesh.open_edges();
    assert_eq!((boundary, non_manifold), (0, 0), "{what}: {boundary} boundary and {non_manifold} non-manifold edges");
    let (lo, hi) = mesh.bounds().unwrap();
    for a in 0..3 {
        assert!((lo[a] - BLOCK_MIN[a]).abs() <= SPACING, "{what}: mesh min {lo:?} vs block min {BLOCK_MIN:?} (axis {a})");
        assert!((hi[a] - BLOCK_MAX[a]).abs() <= SPACING, "{what}: mesh max {hi:?} vs block max {BLOCK_MAX:?} (axis {a})");
    }
    let (v, want) = (mesh.volume(), block_volume());
    let rel = (v - want) / want;
    eprintln!("{what}: {} vertices, {} triangles, volume {v:.6e} m^3 vs block {want:.6e} ({:+.2} %), bounds {lo:?}..{hi:?}",
        mesh.vertices.len(), mesh.triangles.len(), rel * 100.0);
    assert!(rel.abs() <= 0.05, "{what}: encloses {v:.6e} m^3, the block {want:.6e} m^3 ({:+.2} %)", rel * 100.0);
}

fn settings(cfg: MeshCfg) -> MeshSettings {
    MeshSettings { spacing: SPACING, cfg }
}

#[test]
fn resting_block_mesh_is_closed_and_encloses_the_block() {
    let pos = lattice();
    let mesh = reconstruct(&pos, &settings(MeshCfg::default())).unwrap();
    check_block_mesh(&mesh, "default settings");
    // Without smoothing and cleanup the raw marching-cubes surface passes too.
    let raw = MeshCfg { cleanup: false, smoothing_iterations: 0, ..MeshCfg::default() };
    check_block_mesh(&reconstruct(&pos, &settings(raw)).unwrap(), "raw marching cubes");
    // Deterministic: the same particles give the same mesh, bit for bit.
    assert_eq!(reconstruct(&pos, &settings(MeshCfg::default())).unwrap(), mesh, "a second reconstruction differs");
    assert_eq!(reconstruct(&[], &settings(MeshCfg::default())).unwrap(), SurfaceMesh::default());
}

// ---------------------------------------------------------------- parsers

fn parse_obj(bytes: &[u8]) -> SurfaceMesh {
    let text = std::str::from_utf8(bytes).expect("OBJ is text");
    let mut m = SurfaceMesh::default();
    for line in text.lines() {
        let mut w = line.split_whitespace();
        let floats = |w: std::str::SplitWhitespace| -> [f32; 3] {
            let v: Vec<f32> = w.map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        };
        match w.next() {
            Some("v") => m.vertices.push(floats(w)),
            Some("vn") => m.normals.push(floats(w)),
            Some("f") => {
                let idx: Vec<u32> = w.map(|c| c.split("//").next().unwrap().parse::<u32>().unwrap() - 1).collect();
                assert_eq!(idx.len(), 3, "OBJ face with {} corners", idx.len());
                m.triangles.push([idx[0], idx[1], idx[2]]);
            }
            Some("#") | None => {}
            Some(other) => panic!("unexpected OBJ record {other}"),
        }
    }
    m
}

fn header_end(bytes: &[u8], marker: &[u8]) -> usize {
    bytes.windows(marker.len()).position(|w| w == marker).expect("header end") + marker.len()
}

fn parse_ply(bytes: &[u8]) -> SurfaceMesh {
    let end = header_end(bytes, b"end_header\n");
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let count = |el: &str| -> usize {
        header.lines().find_map(|l| l.strip_prefix(&format!("element {el} "))).unwrap().parse().unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let mut m = SurfaceMesh::default();
    let mut o = end;
    for _ in 0..nv {
        m.vertices.push([f(o), f(o + 4), f(o + 8)]);
        m.normals.push([f(o + 12), f(o + 16), f(o + 20)]);
        o += 24;
    }
    for _ in 0..nf {
        assert_eq!(bytes[o], 3);
        let u = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
        m.triangles.push([u(o + 1), u(o + 5), u(o + 9)]);
        o += 13;
    }
    assert_eq!(o, bytes.len(), "PLY has trailing bytes");
    m
}

fn parse_vtk(bytes: &[u8]) -> SurfaceMesh {
    let mut m = SurfaceMesh::default();
    let after = |from: usize, marker: &str| -> (usize, usize) {
        let at = from + header_end(&bytes[from..], marker.as_bytes());
        let line_end = at + bytes[at..].iter().position(|&b| b == b'\n').unwrap();
        let n: usize = std::str::from_utf8(&bytes[at..line_end]).unwrap().split_whitespace().next().unwrap().parse().unwrap();
        (n, line_end + 1)
    };
    let f = |o: usize| f32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
    let i = |o: usize| i32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
    assert!(bytes.starts_with(b"# vtk DataFile Version 4.2\n"));
    let (nv, mut o) = after(0, "POINTS ");
    for _ in 0..nv {
        m.vertices.push([f(o), f(o + 4), f(o + 8)]);
        o += 12;
    }
    let (nf, mut o) = after(o, "POLYGONS ");
    for _ in 0..nf {
        assert_eq!(i(o), 3);
        m.triangles.push([i(o + 4) as u32, i(o + 8) as u32, i(o + 12) as u32]);
        o += 16;
    }
    let (n, mut o) = after(o, "POINT_DATA ");
    assert_eq!(n, nv);
    o += b"NORMALS normals float\n".len();
    for _ in 0..nv {
        m.normals.push([f(o), f(o + 4), f(o + 8)]);
        o += 12;
    }
    m
}

#[test]
fn every_format_reads_back_the_same_mesh() {
    let mesh = reconstruct(&lattice(), &settings(MeshCfg::default())).unwrap();
    let ply = parse_ply(&encode(MeshFormat::Ply, &mesh, 3, 0.1));
    assert_eq!(ply, mesh, "PLY");
    assert_eq!(parse_vtk(&encode(MeshFormat::Vtk, &mesh, 3, 0.1)), mesh, "VTK");
    let obj = parse_obj(&encode(MeshFormat::Obj, &mesh, 3, 0.1));
    assert_eq!(obj, mesh, "OBJ (shortest round-trip float printing)");
    for n in &mesh.normals {
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-4, "normal {n:?} is not unit length");
    }
}

// ---------------------------------------------------------------- CLI

fn scene_file(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("block.toml");
    std::fs::write(
        &p,
        format!(
            "name = \"block\"\n[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[[fluid]]\nmin = {BLOCK_MIN:?}\nmax = {BLOCK_MAX:?}\n\
             [simulation]\nspacing = {SPACING}\n[output]\nframes = 2\nfps = 30.0\n[render]\nwidth = 32\nheight = 32\npass = \"normals\"\n"
        ),
    )
    .unwrap();
    p
}

/// `tidal render block.toml --export mesh`: frame 0 (the resting block as sampled) is a closed
/// mesh of the block in `out/block/mesh/`, in the format `mesh.format` names.
#[test]
fn export_mesh_through_the_cli() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_file(tmp.path());
    for (format, parse) in [("ply", parse_ply as fn(&[u8]) -> SurfaceMesh), ("obj", parse_obj)] {
        let out = tmp.path().join(format!("out-{format}"));
        let o = tidal()
            .arg("render")
            .arg(&scene)
            .args(["--progress", "none", "--no-frames", "--export", "mesh", "--set", &format!("mesh.format=\"{format}\""), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "tidal failed: {}", String::from_utf8_lossy(&o.stderr));
        let dir = out.join("block").join("mesh");
        let mut names: Vec<String> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        names.sort();
        assert_eq!(names, ["frame_00000.".to_string() + format, "frame_00001.".to_string() + format, "manifest.json".into()]);
        let mesh = parse(&std::fs::read(dir.join(format!("frame_00000.{format}"))).unwrap());
        check_block_mesh(&mesh, &format!("CLI {format} frame 0"));
        let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
        assert!(manifest.contains("\"kind\": \"mesh\"") && manifest.contains("\"status\": \"complete\""), "{manifest}");
    }
    // The particle formats and the mesh together, and a particle cache holds no mesh.
    let out = tmp.path().join("out-both");
    let o = tidal().arg("render").arg(&scene).args(["--progress", "none", "--no-frames", "--export", "ply", "--export", "mesh", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "tidal failed: {}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("block/particles/frame_00001.ply").is_file() && out.join("block/mesh/frame_00001.ply").is_file());
    let ply = std::fs::read(out.join("block/particles/frame_00000.ply")).unwrap();
    assert!(ply.starts_with(b"ply\n") && !String::from_utf8_lossy(&ply[..400.min(ply.len())]).contains("element face"));
}

//! Video and particle caches through the CLI, as a user asks for them.

mod common;

use std::path::Path;
use std::process::Command;

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

fn ffprobe(path: &Path) -> Option<String> {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames,width,height,codec_name,r_frame_rate", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .ok()?;
    Some(String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn have_ffmpeg() -> bool {
    let ok = Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    if !ok && std::env::var("CI").as_deref() == Ok("true") {
        panic!("ffmpeg is required on CI (.ci/run installs it)");
    }
    ok
}

#[test]
fn render_to_mp4_and_webm() {
    if !have_ffmpeg() {
        eprintln!("skipping: ffmpeg not installed");
        return;
    }
    let out = tempfile::tempdir().unwrap();
    for (ext, codec) in [("mp4", "h264"), ("webm", "vp9")] {
        let clip = out.path().join(format!("clip.{ext}"));
        let o = tidal()
            .args(["render", "tiny", "--progress", "none", "--frames", "5", "--size", "64x48", "--no-frames", "--video"])
            .arg(&clip)
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let info = ffprobe(&clip).expect("ffprobe runs");
        // codec, width, height, frame rate, frames
        assert_eq!(info, format!("{codec},64,48,30/1,5"), "{ext}");
    }
    assert!(!out.path().join("tiny/normals").exists(), "--no-frames writes no PNG sequence");
}

#[test]
fn missing_ffmpeg_fails_before_simulating() {
    let out = tempfile::tempdir().unwrap();
    let empty = tempfile::tempdir().unwrap();
    let clip = out.path().join("clip.mp4");
    let o = tidal()
        .env("PATH", empty.path())
        .args(["render", "tiny", "--progress", "none", "--video"])
        .arg(&clip)
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("ffmpeg not found"), "{e}");
    assert!(std::fs::read_dir(out.path()).unwrap().next().is_none(), "nothing written: no frames, no partial video");
}

#[test]
fn odd_size_video_is_refused_up_front() {
    let out = tempfile::tempdir().unwrap();
    let o = tidal()
        .args(["render", "tiny", "--progress", "none", "--size", "65x48", "--video"])
        .arg(out.path().join("c.mp4"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Minimal PLY reader written for this test: header, then `vertex` records.
fn read_ply_positions(path: &Path) -> (Vec<[f32; 3]>, Vec<u32>) {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.contains("format binary_little_endian 1.0"));
    let n: usize = header.lines().find_map(|l| l.strip_prefix("element vertex ")).unwrap().trim().parse().unwrap();
    let props: Vec<(&str, &str)> = header
        .lines()
        .filter_map(|l| l.strip_prefix("property "))
        .map(|l| {
            let mut it = l.split_whitespace();
            (it.next().unwrap(), it.next().unwrap())
        })
        .collect();
    let size = |t: &str| match t {
        "float" | "uint" | "int" => 4,
        "uchar" => 1,
        other => panic!("type {other}"),
    };
    let stride: usize = props.iter().map(|(t, _)| size(t)).sum();
    let offset = |name: &str| {
        let mut o = 0;
        for (t, n) in &props {
            if *n == name {
                return o;
            }
            o += size(t);
        }
        panic!("no property {name}");
    };
    let (ox, oid) = (offset("x"), offset("id"));
    let data = &bytes[end..];
    assert_eq!(data.len(), n * stride);
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let mut pos = Vec::new();
    let mut ids = Vec::new();
    for i in 0..n {
        let r = &data[i * stride..];
        pos.push([f(&r[ox..]), f(&r[ox + 4..]), f(&r[ox + 8..])]);
        ids.push(u32::from_le_bytes([r[oid], r[oid + 1], r[oid + 2], r[oid + 3]]));
    }
    (pos, ids)
}

#[test]
fn exported_ply_matches_the_gpu_state() {
    let out = tempfile::tempdir().unwrap();
    let o = tidal()
        .args(["render", "tiny", "--progress", "none", "--frames", "2", "--export", "ply", "--export", "vtk", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = out.path().join("tiny/particles");
    // The same scene stepped in-process on the same device gives the same particles, bit for bit.
    let ctx = common::ctx();
    let scene = tidal::scene::Scene::load("tiny", &[]).unwrap();
    let setup = tidal::sim::SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = tidal::sim::Simulation::new(&ctx, &setup).unwrap();
    for frame in 0..2u32 {
        if frame > 0 {
            sim.advance(&ctx, setup.substeps).unwrap();
        }
        let st = sim.read_state(&ctx).unwrap();
        let (pos, ids) = read_ply_positions(&dir.join(format!("frame_{frame:05}.ply")));
        assert_eq!(pos.len(), scene.particle_count());
        assert_eq!(ids, st.ids);
        for (a, b) in pos.iter().zip(&st.pos) {
            assert_eq!(a, &[b[0], b[1], b[2]]);
        }
    }
    let pvd = std::fs::read_to_string(dir.join("particles.pvd")).unwrap();
    assert!(pvd.contains("file=\"frame_00000.vtk\"") && pvd.contains("file=\"frame_00001.vtk\""), "{pvd}");
    let t1 = setup.substeps as f64 * setup.params.dt as f64;
    assert!(pvd.contains(&format!("timestep=\"{}\"", t1)) || pvd.contains("timestep=\"0.0333"), "{pvd}");
}

#[test]
fn encode_an_existing_frame_folder() {
    if !have_ffmpeg() {
        eprintln!("skipping: ffmpeg not installed");
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let o = tidal().args(["render", "tiny", "--progress", "none", "--frames", "3", "--out"]).arg(out.path()).output().unwrap();
    assert!(o.status.success());
    let clip = out.path().join("again.mp4");
    let o = tidal().arg("encode").arg(out.path().join("tiny/normals")).arg(&clip).args(["--fps", "24"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(ffprobe(&clip).unwrap(), "h264,128,128,24/1,3");
}

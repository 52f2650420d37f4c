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
            sim.advance_frame(&ctx).unwrap();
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

fn render_into(out: &Path, extra: &[&str]) -> std::process::Output {
    tidal()
        .args(["render", "tiny", "--progress", "none", "--set", "output.fps=120"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn frame_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("frame_"))
        .collect();
    v.sort();
    v
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn rerun_with_another_scene_is_refused_until_overwrite() {
    let out = tempfile::tempdir().unwrap();
    let o = render_into(out.path(), &["--frames", "3", "--export", "ply"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = out.path().join("tiny/normals");
    let m = manifest(&dir);
    assert_eq!((m["status"].as_str(), m["frames"]["next_frame"].as_u64(), m["frames"]["total"].as_u64()), (Some("complete"), Some(3), Some(3)));
    assert!(m["scene"]["hash"].as_str().unwrap().starts_with("sha256:"));
    // Another scene (other material) into the same folder: refused, naming the key, nothing touched.
    let o = render_into(out.path(), &["--frames", "1", "--set", "material.viscosity=0.01"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("another scene") && e.contains("material.viscosity") && e.contains("--overwrite"), "{e}");
    assert!(!e.contains("render.") && !e.contains("fluid"), "only the key that differs is named: {e}");
    assert_eq!(frame_names(&dir).len(), 3);
    // The particle cache does not depend on the render keys: another size is the same scene there,
    // but not for the frames.
    let o = render_into(out.path(), &["--frames", "1", "--size", "96x128", "--no-frames", "--export", "ply"]);
    assert!(o.status.success(), "particles of the same simulation: {}", String::from_utf8_lossy(&o.stderr));
    let o = render_into(out.path(), &["--frames", "1", "--size", "96x128"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("render.width (128 -> 96)"), "{e}");
    // --overwrite deletes the old frames first.
    let o = render_into(out.path(), &["--frames", "1", "--set", "material.viscosity=0.01", "--overwrite"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(frame_names(&dir), ["frame_00000.png"]);
    assert_eq!(manifest(&dir)["scene"]["content"]["material"]["viscosity"].as_f64().map(|v| (v * 1e6).round()), Some(1e4));
    // A folder with frames but no manifest (an older tidal, another program) is not trusted either.
    std::fs::remove_file(dir.join("manifest.json")).unwrap();
    let o = render_into(out.path(), &["--frames", "1", "--set", "material.viscosity=0.01"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("no manifest.json"), "{e}");
}

#[test]
fn encode_uses_only_the_frames_of_the_manifest() {
    let out = tempfile::tempdir().unwrap();
    for frames in ["4", "2"] {
        let o = render_into(out.path(), &["--frames", frames]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let dir = out.path().join("tiny/normals");
    // The shorter rerun of the same scene keeps the older frames 2 and 3 (same scene: no refusal)
    // but its manifest lists frames 0..=1 only.
    assert_eq!(frame_names(&dir).len(), 4);
    assert_eq!(manifest(&dir)["frames"]["next_frame"].as_u64(), Some(2));
    if !have_ffmpeg() {
        return;
    }
    let clip = out.path().join("c.mp4");
    let o = tidal().arg("encode").arg(&dir).arg(&clip).output().unwrap();
    let (so, se) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{se}");
    assert!(se.contains("2 frame file(s) outside frames 00000..=00001"), "names the frames left out: {se}");
    assert!(so.contains("encoded 2 frames"), "{so}");
    // The frame rate comes from the manifest (output.fps=120) unless --fps is given.
    assert_eq!(ffprobe(&clip).unwrap(), "h264,128,128,120/1,2");
    let o = tidal().arg("encode").arg(&dir).arg(&clip).args(["--fps", "24"]).output().unwrap();
    assert!(o.status.success());
    assert_eq!(ffprobe(&clip).unwrap(), "h264,128,128,24/1,2");
    // --overwrite clears the folder: a complete folder of one run.
    let o = render_into(out.path(), &["--frames", "2", "--overwrite"]);
    assert!(o.status.success());
    assert_eq!(frame_names(&dir), ["frame_00000.png", "frame_00001.png"]);
}

#[test]
fn encode_of_odd_sized_frames_names_only_flags_that_exist() {
    if !have_ffmpeg() {
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("frames");
    std::fs::create_dir_all(&dir).unwrap();
    image::RgbaImage::from_pixel(65, 48, image::Rgba([10, 20, 30, 255])).save(dir.join("frame_00000.png")).unwrap();
    let o = tidal().arg("encode").arg(&dir).arg(out.path().join("c.mp4")).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("65x48") && e.contains("tidal render --size 64x48"), "{e}");
    let help = String::from_utf8_lossy(&tidal().args(["encode", "--help"]).output().unwrap().stdout).to_string();
    for flag in e.split_whitespace().filter(|w| w.starts_with("--")) {
        let flag = flag.trim_end_matches(|c: char| !c.is_ascii_alphanumeric());
        let render_help = String::from_utf8_lossy(&tidal().args(["render", "--help"]).output().unwrap().stdout).to_string();
        assert!(help.contains(flag) || render_help.contains(flag), "{flag} is a real flag");
    }
}

/// Output to a closed pipe ends quietly, as `ls | head` does, for every command that prints.
#[test]
fn closed_pipes_end_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let out = tempfile::tempdir().unwrap();
    let o = render_into(out.path(), &["--frames", "2"]);
    assert!(o.status.success());
    let dir = out.path().join("tiny/normals");
    let dirs = [dir.to_str().unwrap().to_string(), dir.to_str().unwrap().to_string()];
    for args in [
        vec!["compare".to_string(), dirs[0].clone(), dirs[1].clone(), "--json".into()],
        vec!["compare".to_string(), dirs[0].clone(), dirs[1].clone()],
        vec!["scenes".to_string()],
    ] {
        let mut child = tidal().args(&args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        drop(child.stdout.take()); // the reader is gone before anything is printed
        let o = child.wait_with_output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!e.contains("panicked") && !e.contains("Broken pipe"), "{args:?}: {e}");
        assert!(o.status.success() || o.status.signal() == Some(13), "{args:?}: {:?}", o.status);
    }
    // A render whose stdout and stderr readers are gone still writes every frame and exits 0.
    let mut child = tidal()
        .args(["render", "tiny", "--progress", "plain", "--set", "output.fps=120", "--size", "64x64", "--frames", "3", "--out"])
        .arg(out.path().join("piped"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    drop(child.stderr.take());
    assert!(child.wait().unwrap().success());
    assert_eq!(frame_names(&out.path().join("piped/tiny/normals")).len(), 3);
}

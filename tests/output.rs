//! Output sinks: PNG sequences, video through ffmpeg, particle caches (PLY, VTK, PVD, index).
//! The particle files are re-read with small parsers written here, independent of the writer.

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use tidal::error::TidalError;
use tidal::output::particles::{particle_caches, ExportFormat, ExportSchedule, ParticleCache};
use tidal::output::png::{encode_png, PngSequence};
use tidal::output::video::{self, VideoWriter};
use tidal::output::{FrameData, FrameInfo, Image, Output, ParticleFrame};

fn test_image(w: u32, h: u32, seed: u32) -> Image {
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        for x in 0..w {
            rgba.push(((x * 4 + seed * 7) % 256) as u8);
            rgba.push(((y * 5 + seed * 13) % 256) as u8);
            rgba.push(((x + y + seed * 31) % 256) as u8);
            rgba.push(if (x + y + seed).is_multiple_of(5) { 128 } else { 255 });
        }
    }
    Image { width: w, height: h, rgba }
}

/// Runs `f` on another thread and fails the test if it has not returned within `secs`.
fn within<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(secs)) {
        Ok(v) => v,
        Err(_) => panic!("operation did not finish within {secs} s (deadlock or hang)"),
    }
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

fn no_tmp_left(dir: &Path) {
    for n in names_in(dir) {
        assert!(!n.ends_with(".tmp") && !n.contains(".partial."), "leftover temporary file {n} in {}", dir.display());
    }
}

// ---------------------------------------------------------------- PNG

#[test]
fn png_sequence_writes_whole_decodable_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cube_drop").join("normals");
    let mut seq = PngSequence::new(dir.clone(), 3);
    seq.start(0).unwrap();
    let images: Vec<Image> = (0..10).map(|i| test_image(40, 30, i)).collect();
    for (i, img) in images.iter().enumerate() {
        seq.write(i as u32, img).unwrap();
    }
    seq.finish().unwrap();
    assert_eq!(seq.written().len(), 10);
    for (i, img) in images.iter().enumerate() {
        let path = dir.join(format!("frame_{i:05}.png"));
        assert_eq!(seq.written()[i], path);
        let decoded = image::open(&path).unwrap().to_rgba8();
        assert_eq!(decoded.dimensions(), (40, 30));
        assert_eq!(decoded.as_raw(), &img.rgba, "pixels of {}", path.display());
    }
    assert_eq!(names_in(&dir).len(), 10);
    no_tmp_left(&dir);
    assert!(seq.take_encode_ms() > 0.0);
    assert_eq!(seq.take_encode_ms(), 0.0);
}

#[test]
fn png_bounded_queue_one_thread_fifty_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("beauty");
    let d = dir.clone();
    let written = within(120, move || {
        let mut seq = PngSequence::new(d, 1);
        seq.start(0).unwrap();
        for i in 0..50 {
            seq.write(i, &test_image(64, 64, i)).unwrap();
        }
        seq.finish().unwrap();
        seq.written().len()
    });
    assert_eq!(written, 50);
    let names = names_in(&dir);
    assert_eq!(names.len(), 50);
    assert_eq!(names[0], "frame_00000.png");
    assert_eq!(names[49], "frame_00049.png");
    no_tmp_left(&dir);
}

#[test]
fn png_init_removes_stale_tmp_but_keeps_finished_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("depth");
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join(".frame_00003.png.tmp"), b"half a file").unwrap();
    fs::write(dir.join("frame_00007.png"), b"finished earlier").unwrap();
    fs::write(dir.join("notes.txt"), b"not ours").unwrap();
    let mut seq = PngSequence::new(dir.clone(), 2);
    seq.start(0).unwrap();
    seq.finish().unwrap();
    assert_eq!(names_in(&dir), vec!["frame_00007.png".to_string(), "notes.txt".to_string()]);
    assert_eq!(fs::read(dir.join("frame_00007.png")).unwrap(), b"finished earlier");
}

#[test]
fn png_unwritable_folder_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let blocker = tmp.path().join("blocker");
    fs::write(&blocker, b"a regular file").unwrap();
    let mut seq = PngSequence::new(blocker.join("normals"), 2);
    let err = seq.start(0).unwrap_err();
    assert!(matches!(err, TidalError::Io { .. }), "{err:?}");
    let mut seq = PngSequence::new(blocker.join("normals"), 2);
    assert!(seq.write(0, &test_image(8, 8, 0)).is_err());
    assert!(seq.finish().is_ok(), "nothing was started, nothing failed later");
}

#[test]
fn png_worker_error_reaches_the_caller() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("normals");
    let mut seq = PngSequence::new(dir.clone(), 2);
    seq.start(0).unwrap();
    fs::remove_dir(&dir).unwrap();
    fs::write(&dir, b"now a file").unwrap();
    let d = dir.clone();
    let (write_errors, finish) = within(60, move || {
        let mut errs = 0;
        for i in 0..6 {
            if seq.write(i, &test_image(16, 16, i)).is_err() {
                errs += 1;
            }
        }
        (errs, seq.finish())
    });
    let err = finish.expect_err("finish must report the failed writes");
    assert!(err.to_string().contains(d.to_str().unwrap()), "error names the path: {err}");
    assert!(write_errors <= 6);
}

#[test]
fn png_in_memory_encoder_roundtrips_and_checks_length() {
    let img = test_image(13, 7, 3);
    let bytes = encode_png(&img).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let decoded = image::load_from_memory(&bytes).unwrap().to_rgba8();
    assert_eq!(decoded.as_raw(), &img.rgba);
    let bad = Image { width: 13, height: 7, rgba: vec![0; 10] };
    assert!(matches!(encode_png(&bad), Err(TidalError::Image { .. })));
}

// ---------------------------------------------------------------- particles

fn synthetic_frame(frame: u32, n: usize) -> ParticleFrame {
    let f = frame as f32;
    ParticleFrame {
        frame,
        time: frame as f64 / 30.0,
        id: (0..n as u32).map(|i| i * 3 + 1_000_000 * frame).collect(),
        pos: (0..n).map(|i| [i as f32 * 0.01 - 0.5, -(i as f32) * 1.5e-3 + f, 0.25 + f * 1e-4]).collect(),
        vel: (0..n).map(|i| [i as f32, -2.5 * i as f32, f32::MIN_POSITIVE * (i + 1) as f32]).collect(),
        density: (0..n).map(|i| 1000.0 + i as f32 * 0.125 + f).collect(),
        pressure: (0..n).map(|i| -3.0e4 + i as f32 * 7.75).collect(),
        normal: (0..n).map(|i| [0.1 * i as f32, -0.0, 1.0 / (i + 1) as f32]).collect(),
        class: (0..n).map(|i| (i % 3) as u8).collect(),
        diffuse: None,
    }
}

/// Particle caches of `formats` in `dir`, driven the way a run drives them: one `frame` call per
/// frame with the particles attached.
struct Caches(Vec<ParticleCache>);

impl Caches {
    fn new(dir: &Path, formats: &[ExportFormat]) -> Self {
        Caches(particle_caches(dir, formats, ExportSchedule::Every(1)))
    }
    fn start(&mut self) -> tidal::error::Result<()> {
        self.0.iter_mut().try_for_each(|c| c.start(0))
    }
    fn write(&mut self, f: &ParticleFrame) -> tidal::error::Result<()> {
        let image = test_image(2, 2, 0);
        let info = FrameInfo { frame: f.frame, time: f.time, solver: None, bodies: Vec::new() };
        let data = FrameData { info: &info, image: &image, particles: Some(f) };
        self.0.iter_mut().try_for_each(|c| c.frame(&data))
    }
    fn finish(&mut self) -> tidal::error::Result<()> {
        let mut first = Ok(());
        for c in self.0.iter_mut() {
            if let Err(e) = c.finish() {
                if first.is_ok() {
                    first = Err(e);
                }
            }
        }
        first
    }
}

struct PlyData {
    names: Vec<(String, String)>,
    floats: Vec<[f32; 11]>,
    class: Vec<u8>,
    id: Vec<u32>,
}

fn parse_ply(bytes: &[u8]) -> PlyData {
    let marker = b"end_header\n";
    let end = bytes.windows(marker.len()).position(|w| w == marker).expect("end_header") + marker.len();
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    let mut lines = header.lines();
    assert_eq!(lines.next(), Some("ply"));
    let mut count = None;
    let mut names = Vec::new();
    for l in lines {
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            ["format", f, v] => assert_eq!((*f, *v), ("binary_little_endian", "1.0")),
            ["element", "vertex", n] => count = Some(n.parse::<usize>().unwrap()),
            ["element", ..] => panic!("unexpected element {l}"),
            ["property", ty, name] => names.push((ty.to_string(), name.to_string())),
            ["comment", ..] | ["end_header"] => {}
            _ => panic!("unexpected header line {l:?}"),
        }
    }
    let n = count.expect("vertex count");
    let body = &bytes[end..];
    assert_eq!(body.len(), n * 49, "body size");
    let mut out = PlyData { names, floats: Vec::new(), class: Vec::new(), id: Vec::new() };
    for rec in body.chunks_exact(49) {
        let mut fl = [0f32; 11];
        for (k, v) in fl.iter_mut().enumerate() {
            *v = f32::from_le_bytes(rec[k * 4..k * 4 + 4].try_into().unwrap());
        }
        out.floats.push(fl);
        out.class.push(rec[44]);
        out.id.push(u32::from_le_bytes(rec[45..49].try_into().unwrap()));
    }
    out
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn line(&mut self) -> String {
        loop {
            let rest = &self.b[self.at..];
            let nl = rest.iter().position(|&c| c == b'\n').expect("newline");
            self.at += nl + 1;
            let s = std::str::from_utf8(&rest[..nl]).unwrap().trim().to_string();
            if !s.is_empty() {
                return s;
            }
        }
    }
    fn take(&mut self, n: usize) -> &'a [u8] {
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        s
    }
}

struct VtkData {
    points: Vec<[f32; 3]>,
    cells: Vec<(i32, i32)>,
    types: Vec<i32>,
    /// name -> (kind "VECTORS"/"SCALARS", data type, raw big-endian 4-byte words)
    fields: HashMap<String, (String, String, Vec<[u8; 4]>)>,
}

fn be_words(b: &[u8]) -> Vec<[u8; 4]> {
    b.chunks_exact(4).map(|c| c.try_into().unwrap()).collect()
}

fn parse_vtk(bytes: &[u8]) -> VtkData {
    let mut c = Cursor { b: bytes, at: 0 };
    let version = c.line();
    assert!(version.starts_with("# vtk DataFile Version "), "{version}");
    let _title = c.line();
    assert_eq!(c.line(), "BINARY");
    assert_eq!(c.line(), "DATASET UNSTRUCTURED_GRID");
    let pts = c.line();
    let t: Vec<&str> = pts.split_whitespace().collect();
    assert_eq!((t[0], t[2]), ("POINTS", "float"));
    let n: usize = t[1].parse().unwrap();
    let points = be_words(c.take(12 * n))
        .chunks_exact(3)
        .map(|w| [f32::from_be_bytes(w[0]), f32::from_be_bytes(w[1]), f32::from_be_bytes(w[2])])
        .collect();
    assert_eq!(c.line(), format!("CELLS {n} {}", 2 * n));
    let cells =
        be_words(c.take(8 * n)).chunks_exact(2).map(|w| (i32::from_be_bytes(w[0]), i32::from_be_bytes(w[1]))).collect();
    assert_eq!(c.line(), format!("CELL_TYPES {n}"));
    let types = be_words(c.take(4 * n)).into_iter().map(i32::from_be_bytes).collect();
    assert_eq!(c.line(), format!("POINT_DATA {n}"));
    let mut fields = HashMap::new();
    while c.at < bytes.len() && bytes[c.at..].iter().any(|&b| b != b'\n') {
        let l = c.line();
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            ["VECTORS", name, ty] => {
                fields.insert(name.to_string(), ("VECTORS".into(), ty.to_string(), be_words(c.take(12 * n))));
            }
            ["SCALARS", name, ty, "1"] => {
                assert_eq!(c.line(), "LOOKUP_TABLE default");
                fields.insert(name.to_string(), ("SCALARS".into(), ty.to_string(), be_words(c.take(4 * n))));
            }
            _ => panic!("unexpected VTK line {l:?}"),
        }
    }
    VtkData { points, cells, types, fields }
}

fn bits3(v: &[[f32; 3]]) -> Vec<u32> {
    v.iter().flatten().map(|x| x.to_bits()).collect()
}

fn field_f32_bits(d: &VtkData, name: &str, kind: &str, ty: &str) -> Vec<u32> {
    let (k, t, words) = d.fields.get(name).unwrap_or_else(|| panic!("field {name} missing"));
    assert_eq!((k.as_str(), t.as_str()), (kind, ty), "field {name}");
    words.iter().map(|w| f32::from_be_bytes(*w).to_bits()).collect()
}

#[test]
fn particle_exports_reread_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cube_drop").join("particles");
    let mut exp = Caches::new(&dir, &[ExportFormat::Ply, ExportFormat::Vtk, ExportFormat::Ply]);
    assert_eq!(exp.0.iter().map(|c| c.format()).collect::<Vec<_>>(), [ExportFormat::Ply, ExportFormat::Vtk]);
    let frames: Vec<ParticleFrame> = (0..4).map(|f| synthetic_frame(f, 7 + f as usize * 5)).collect();
    for f in &frames {
        exp.write(f).unwrap();
    }
    exp.finish().unwrap();
    assert!(exp.0.iter().all(|c| c.frames_written() == 4 && c.completed() == 4));
    no_tmp_left(&dir);

    for f in &frames {
        let n = f.pos.len();
        let ply = parse_ply(&fs::read(dir.join(format!("frame_{:05}.ply", f.frame))).unwrap());
        let expected_props = [
            ("float", "x"),
            ("float", "y"),
            ("float", "z"),
            ("float", "vx"),
            ("float", "vy"),
            ("float", "vz"),
            ("float", "density"),
            ("float", "pressure"),
            ("float", "nx"),
            ("float", "ny"),
            ("float", "nz"),
            ("uchar", "surface"),
            ("uint", "id"),
        ];
        let got: Vec<(&str, &str)> = ply.names.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
        assert_eq!(got, expected_props);
        assert_eq!(ply.floats.len(), n);
        for i in 0..n {
            let want = [
                f.pos[i][0],
                f.pos[i][1],
                f.pos[i][2],
                f.vel[i][0],
                f.vel[i][1],
                f.vel[i][2],
                f.density[i],
                f.pressure[i],
                f.normal[i][0],
                f.normal[i][1],
                f.normal[i][2],
            ];
            assert_eq!(ply.floats[i].map(f32::to_bits), want.map(f32::to_bits), "PLY frame {} vertex {i}", f.frame);
        }
        assert_eq!(ply.class, f.class);
        assert_eq!(ply.id, f.id);

        let vtk = parse_vtk(&fs::read(dir.join(format!("frame_{:05}.vtk", f.frame))).unwrap());
        assert_eq!(bits3(&vtk.points), bits3(&f.pos));
        assert_eq!(vtk.cells, (0..n as i32).map(|i| (1, i)).collect::<Vec<_>>());
        assert_eq!(vtk.types, vec![1; n]);
        assert_eq!(field_f32_bits(&vtk, "velocity", "VECTORS", "float"), bits3(&f.vel));
        assert_eq!(field_f32_bits(&vtk, "normal", "VECTORS", "float"), bits3(&f.normal));
        let dens: Vec<u32> = f.density.iter().map(|x| x.to_bits()).collect();
        assert_eq!(field_f32_bits(&vtk, "density", "SCALARS", "float"), dens);
        let pres: Vec<u32> = f.pressure.iter().map(|x| x.to_bits()).collect();
        assert_eq!(field_f32_bits(&vtk, "pressure", "SCALARS", "float"), pres);
        let (_, ty, words) = &vtk.fields["surface"];
        assert_eq!(ty, "int");
        assert_eq!(
            words.iter().map(|w| i32::from_be_bytes(*w)).collect::<Vec<_>>(),
            f.class.iter().map(|&c| c as i32).collect::<Vec<_>>()
        );
        let (_, ty, words) = &vtk.fields["id"];
        assert_eq!(ty, "unsigned_int");
        assert_eq!(words.iter().map(|w| u32::from_be_bytes(*w)).collect::<Vec<_>>(), f.id);
        assert_eq!(vtk.fields.len(), 6);
    }

    let pvd = fs::read_to_string(dir.join("particles.pvd")).unwrap();
    assert!(pvd.contains("type=\"Collection\""));
    let attr = |line: &str, key: &str| -> String {
        let start = line.find(&format!("{key}=\"")).unwrap() + key.len() + 2;
        line[start..].split('"').next().unwrap().to_string()
    };
    let sets: Vec<(f64, String)> = pvd
        .lines()
        .filter(|l| l.trim_start().starts_with("<DataSet"))
        .map(|l| (attr(l, "timestep").parse::<f64>().unwrap(), attr(l, "file")))
        .collect();
    let want: Vec<(f64, String)> = frames.iter().map(|f| (f.time, format!("frame_{:05}.vtk", f.frame))).collect();
    assert_eq!(sets, want);

    let index: serde_json::Value = serde_json::from_slice(&fs::read(dir.join("frames.json")).unwrap()).unwrap();
    let list = index["frames"].as_array().unwrap();
    assert_eq!(list.len(), 4);
    for (e, f) in list.iter().zip(&frames) {
        assert_eq!(e["frame"].as_u64(), Some(f.frame as u64));
        assert_eq!(e["time"].as_f64(), Some(f.time));
        assert_eq!(e["particles"].as_u64(), Some(f.pos.len() as u64));
        assert_eq!(e["ply"].as_str(), Some(format!("frame_{:05}.ply", f.frame).as_str()));
        assert_eq!(e["vtk"].as_str(), Some(format!("frame_{:05}.vtk", f.frame).as_str()));
    }
}

#[test]
fn particle_export_rejects_bad_input_and_reports_io_errors() {
    assert_eq!("PLY".parse::<ExportFormat>().unwrap(), ExportFormat::Ply);
    assert_eq!("vtk".parse::<ExportFormat>().unwrap().as_str(), "vtk");
    let err = "obj".parse::<ExportFormat>().unwrap_err().to_string();
    assert!(err.contains("obj") && err.contains("ply, vtk"), "{err}");

    let tmp = tempfile::tempdir().unwrap();
    let mut exp = Caches::new(&tmp.path().join("p"), &[ExportFormat::Vtk]);
    let mut bad = synthetic_frame(0, 5);
    bad.density.pop();
    let err = exp.write(&bad).unwrap_err().to_string();
    assert!(err.contains("density") && err.contains('4') && err.contains('5'), "{err}");
    exp.finish().unwrap();

    let blocker = tmp.path().join("file");
    fs::write(&blocker, b"x").unwrap();
    let mut exp = Caches::new(&blocker.join("particles"), &[ExportFormat::Ply]);
    assert!(exp.write(&synthetic_frame(0, 3)).is_err());

    let dir = tmp.path().join("later");
    let mut exp = Caches::new(&dir, &[ExportFormat::Ply, ExportFormat::Vtk]);
    exp.start().unwrap();
    fs::remove_dir(&dir).unwrap();
    fs::write(&dir, b"now a file").unwrap();
    for f in 0..3 {
        let _ = exp.write(&synthetic_frame(f, 3));
    }
    assert!(exp.finish().is_err());
}

#[test]
fn particle_export_empty_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("p");
    let mut exp = Caches::new(&dir, &[ExportFormat::Ply, ExportFormat::Vtk]);
    exp.write(&ParticleFrame::default()).unwrap();
    exp.finish().unwrap();
    assert_eq!(parse_ply(&fs::read(dir.join("frame_00000.ply")).unwrap()).id.len(), 0);
    assert_eq!(parse_vtk(&fs::read(dir.join("frame_00000.vtk")).unwrap()).points.len(), 0);
}

// ---------------------------------------------------------------- video

/// True when ffmpeg and ffprobe run; with CI=true their absence fails the test.
fn have_ffmpeg() -> bool {
    let ok = |p: &str| Command::new(p).arg("-version").output().map(|o| o.status.success()).unwrap_or(false);
    if ok("ffmpeg") && ok("ffprobe") {
        return true;
    }
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("ffmpeg/ffprobe not on PATH but CI=true: install ffmpeg");
    }
    eprintln!("skip: ffmpeg/ffprobe not on PATH");
    false
}

struct Probe {
    codec: String,
    width: u64,
    height: u64,
    frames: u64,
    rate: String,
}

fn ffprobe(path: &Path) -> Probe {
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-show_entries",
            "stream=nb_read_frames,width,height,codec_name,r_frame_rate",
            "-of",
            "json",
        ])
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "ffprobe {}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let s = &v["streams"][0];
    Probe {
        codec: s["codec_name"].as_str().unwrap().to_string(),
        width: s["width"].as_u64().unwrap(),
        height: s["height"].as_u64().unwrap(),
        frames: s["nb_read_frames"].as_str().unwrap().parse().unwrap(),
        rate: s["r_frame_rate"].as_str().unwrap().to_string(),
    }
}

fn encode_clip(path: PathBuf, frames: u32) {
    video::preflight(&path, 64, 48).unwrap();
    let mut w = VideoWriter::new(path.clone(), 24.0, video::DEFAULT_CRF, 64, 48).unwrap();
    w.start().unwrap();
    for i in 0..frames {
        w.write(i, &test_image(64, 48, i * 9)).unwrap();
    }
    w.close().unwrap();
    assert_eq!(w.frames_written(), frames as u64);
}

#[test]
fn video_mp4_and_webm() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    for (ext, codec) in [("mp4", "h264"), ("webm", "vp9")] {
        let path = tmp.path().join("cube_drop").join(format!("clip.{ext}"));
        let p = path.clone();
        within(120, move || encode_clip(p, 8));
        let probe = ffprobe(&path);
        assert_eq!(probe.codec, codec);
        assert_eq!((probe.width, probe.height), (64, 48));
        assert_eq!(probe.frames, 8, "{ext}");
        assert_eq!(probe.rate, "24/1");
    }
    no_tmp_left(&tmp.path().join("cube_drop"));
}

#[test]
fn video_early_stop_gives_shorter_playable_clip_and_zero_frames_gives_none() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("short.mp4");
    let p = path.clone();
    within(120, move || encode_clip(p, 3));
    assert_eq!(ffprobe(&path).frames, 3);

    let none = tmp.path().join("none.mp4");
    let mut w = VideoWriter::new(none.clone(), 30.0, 20, 64, 48).unwrap();
    w.start().unwrap();
    w.close().unwrap();
    assert!(!none.exists());
    no_tmp_left(tmp.path());
}

#[test]
fn video_rejects_wrong_frame_size() {
    let tmp = tempfile::tempdir().unwrap();
    let mut w = VideoWriter::with_ffmpeg("ffmpeg".into(), tmp.path().join("c.mp4"), 30.0, 20, 64, 48).unwrap();
    let err = w.write(0, &test_image(32, 48, 0)).unwrap_err().to_string();
    assert!(err.contains("32x48") && err.contains("64x48"), "{err}");
    w.close().unwrap();
}

#[test]
fn video_missing_ffmpeg_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty-path");
    fs::create_dir(&empty).unwrap();
    let out = tmp.path().join("out");
    let clip = out.join("clip.mp4");

    let err = video::find_ffmpeg(Some(empty.as_os_str())).unwrap_err().to_string();
    assert!(err.contains("ffmpeg not found on PATH") && err.contains("apt-get install ffmpeg"), "{err}");

    let fake = empty.join("ffmpeg");
    let err = video::preflight_with(&fake, &clip, 64, 48).unwrap_err().to_string();
    assert!(err.contains("ffmpeg not found"), "{err}");

    let mut w = VideoWriter::with_ffmpeg(fake, clip.clone(), 30.0, 20, 64, 48).unwrap();
    let err = w.start().unwrap_err().to_string();
    assert!(err.contains("ffmpeg not found"), "{err}");
    assert!(w.write(0, &test_image(64, 48, 0)).is_err());
    let _ = w.close();
    assert!(!clip.exists());
    no_tmp_left(clip.parent().unwrap());
}

#[test]
fn video_odd_size_and_bad_extension_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let err = video::preflight(&tmp.path().join("c.mp4"), 65, 48).unwrap_err();
    assert!(matches!(err, TidalError::Usage(_)));
    let msg = err.to_string();
    assert!(msg.contains("65x48") && msg.contains("even") && msg.contains("--size 64x48"), "{msg}");
    assert!(VideoWriter::with_ffmpeg("ffmpeg".into(), tmp.path().join("c.webm"), 30.0, 20, 64, 47).is_err());
    let err = video::preflight(&tmp.path().join("c.avi"), 64, 48).unwrap_err();
    assert!(matches!(err, TidalError::Usage(_)));
    assert!(err.to_string().contains(".mp4") && err.to_string().contains(".webm"), "{err}");
    let err = VideoWriter::with_ffmpeg("ffmpeg".into(), tmp.path().join("c.mp4"), 30.0, 52, 64, 48).unwrap_err();
    assert!(err.to_string().contains("0..=51"), "{err}");
    assert!(VideoWriter::with_ffmpeg("ffmpeg".into(), tmp.path().join("c.mp4"), 0.0, 20, 64, 48).is_err());
    assert!(names_in(tmp.path()).is_empty());
}

#[cfg(unix)]
fn fake_ffmpeg(dir: &Path, script: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("fake-ffmpeg");
    fs::write(&p, format!("#!/bin/sh\n{script}\n")).unwrap();
    fs::set_permissions(&p, fs::Permissions::from_mode(0o755)).unwrap();
    p
}

#[cfg(unix)]
#[test]
fn video_ffmpeg_dying_early_errors_instead_of_hanging() {
    let tmp = tempfile::tempdir().unwrap();
    let prog = fake_ffmpeg(tmp.path(), "echo '[error] fake encoder exploded' >&2; exit 1");
    let clip = tmp.path().join("clip.mp4");
    let c = clip.clone();
    let (write_err, finish) = within(60, move || {
        let mut w = VideoWriter::with_ffmpeg(prog, c, 30.0, 20, 256, 256).unwrap();
        w.start().unwrap();
        let mut err = None;
        for i in 0..200 {
            if let Err(e) = w.write(i, &test_image(256, 256, i)) {
                err = Some(e.to_string());
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        (err, w.close().map_err(|e| e.to_string()))
    });
    let write_err = write_err.expect("a write after ffmpeg died must fail");
    assert!(write_err.contains("fake encoder exploded"), "{write_err}");
    assert!(finish.unwrap_err().contains("fake encoder exploded"));
    assert!(!clip.exists());
    no_tmp_left(clip.parent().unwrap());
}

#[cfg(unix)]
#[test]
fn video_ffmpeg_nonzero_exit_at_finish_removes_partial() {
    let tmp = tempfile::tempdir().unwrap();
    // Reads all input, writes the output name it was given (the last argument), then fails.
    let prog = fake_ffmpeg(
        tmp.path(),
        "for a; do last=$a; done; cat > \"$last\"; echo '[error] muxer failed at the end' >&2; exit 3",
    );
    let clip = tmp.path().join("clip.webm");
    let c = clip.clone();
    let res = within(60, move || {
        let mut w = VideoWriter::with_ffmpeg(prog, c, 30.0, 20, 64, 48).unwrap();
        for i in 0..4 {
            w.write(i, &test_image(64, 48, i)).unwrap();
        }
        w.close().map_err(|e| e.to_string())
    });
    let err = res.unwrap_err();
    assert!(err.contains("muxer failed at the end") && err.contains("exit status: 3"), "{err}");
    assert!(!clip.exists());
    no_tmp_left(clip.parent().unwrap());
}

#[test]
fn encode_folder_of_png_frames() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("normals");
    let mut seq = PngSequence::new(frames.clone(), 2);
    seq.start(0).unwrap();
    for i in 0..6 {
        seq.write(i, &test_image(64, 48, i)).unwrap();
    }
    seq.finish().unwrap();
    fs::write(frames.join("notes.txt"), b"ignored").unwrap();
    let out = tmp.path().join("normals.mp4");
    let (f, o) = (frames.clone(), out.clone());
    let n = within(120, move || video::encode_folder(&f, &o, Some(30.0), video::DEFAULT_CRF)).unwrap().frames;
    assert_eq!(n, 6);
    let p = ffprobe(&out);
    assert_eq!((p.frames, p.width, p.height, p.codec.as_str(), p.rate.as_str()), (6, 64, 48, "h264", "30/1"));

    fs::remove_file(frames.join("frame_00002.png")).unwrap();
    let err = video::encode_folder(&frames, &tmp.path().join("gap.mp4"), Some(30.0), 20).unwrap_err().to_string();
    assert!(err.contains("frame 2") && err.contains("missing"), "{err}");
    assert!(!tmp.path().join("gap.mp4").exists());

    fs::write(frames.join("frame_00002.png"), encode_png(&test_image(32, 48, 2)).unwrap()).unwrap();
    let err = video::encode_folder(&frames, &tmp.path().join("size.mp4"), Some(30.0), 20).unwrap_err().to_string();
    assert!(err.contains("frame_00002.png") && err.contains("32x48"), "{err}");
    assert!(!tmp.path().join("size.mp4").exists());
    no_tmp_left(tmp.path());

    let empty = tmp.path().join("empty");
    fs::create_dir(&empty).unwrap();
    let err = video::encode_folder(&empty, &tmp.path().join("e.mp4"), Some(30.0), 20).unwrap_err().to_string();
    assert!(err.contains("no frame_*.png"), "{err}");
}

// ---------------------------------------------------------------- names, writer, lock

#[test]
fn frame_names_format_and_parse() {
    use tidal::output::{FrameFile, FrameName};
    assert_eq!(FrameName::png(42).to_string(), "frame_00042.png");
    assert_eq!(FrameName::new(123456, FrameFile::Vtk).to_string(), "frame_123456.vtk");
    assert_eq!(ExportFormat::Ply.file_name(7), "frame_00007.ply");
    for n in [FrameName::png(0), FrameName::new(99999, FrameFile::Ply), FrameName::new(100000, FrameFile::Vtk)] {
        assert_eq!(FrameName::parse(&n.to_string()), Some(n));
    }
    for bad in ["frame_.png", "frame_00001.PNG", "frame_0000a.png", ".frame_00001.png.tmp", "frame_00001.jpg", "x_00001.png"] {
        assert_eq!(FrameName::parse(bad), None, "{bad}");
    }
}

#[test]
fn background_writer_counts_whole_frames_and_surfaces_errors() {
    use tidal::output::writer::BackgroundWriter;
    let mut w = BackgroundWriter::start("test", 3, 2, 5, |frame, ms: u64| {
        std::thread::sleep(Duration::from_millis(ms));
        if frame == 9 {
            Err(TidalError::Other("frame 9 failed".into()))
        } else {
            Ok(())
        }
    })
    .unwrap();
    assert_eq!(w.completed(), 5, "nothing handed over yet: the first frame is not done");
    for (f, ms) in [(5, 30), (6, 1), (7, 1)] {
        w.send(f, ms).unwrap();
    }
    w.skip(8);
    let t = std::time::Instant::now();
    while w.written() < 3 {
        assert!(t.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(w.completed(), 9, "frames 5..=7 written, 8 needs nothing");
    w.send(9, 0).unwrap();
    let t = std::time::Instant::now();
    while w.check().is_ok() {
        assert!(t.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(w.send(10, 0).unwrap_err().to_string().contains("frame 9 failed"), "the next call reports it");
    assert_eq!(w.completed(), 9, "a failed frame is never counted as on disk");
    assert!(w.finish().unwrap_err().to_string().contains("frame 9 failed"), "and finish again");
}

#[test]
fn lock_is_exclusive_and_names_the_holder() {
    use tidal::output::lock::RunLock;
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("run").join(".tidal.lock");
    let mut held = RunLock::acquire(&path, "output folder run").unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains(&format!("pid {}", std::process::id())) && text.contains("started "), "{text}");
    let err = RunLock::acquire(&path, "output folder run").unwrap_err().to_string();
    assert!(err.contains("output folder run is in use") && err.contains(&format!("pid {}", std::process::id())), "{err}");
    held.release();
    assert!(!path.exists(), "released locks remove their file");
    let again = RunLock::acquire(&path, "output folder run").unwrap();
    drop(again);
    assert!(!path.exists());
}

/// `--resume` after a frame was deleted from the frames folder (its manifest still counts it):
/// the run continues from the newest checkpoint before the hole, rewriting the missing frame
/// and those after it byte for byte as a clean run wrote them, instead of trusting the
/// manifest and leaving the hole.
#[test]
fn resume_fills_a_frame_deleted_since_the_run() {
    let out = tempfile::tempdir().unwrap();
    let args = ["render", "tiny", "--size", "32x32", "--frames", "8", "--set", "output.fps=120", "--set", "simulation.solver=\"wcsph\"",
        "--progress", "plain", "--checkpoint-every", "2", "--keep-checkpoints", "--out"];
    let run = |extra: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_tidal")).args(args).arg(out.path()).args(extra).output().unwrap();
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(o.status.success(), "{text}");
        text
    };
    run(&[]);
    let frames = out.path().join("tiny/normals");
    let clean: Vec<Vec<u8>> = (0..8).map(|f| fs::read(frames.join(format!("frame_{f:05}.png"))).unwrap()).collect();
    fs::remove_file(frames.join("frame_00005.png")).unwrap();
    let text = run(&["--resume"]);
    assert!(text.contains("resuming at frame 4"), "the resume starts before the missing frame 5:\n{text}");
    for (f, want) in clean.iter().enumerate() {
        let got = fs::read(frames.join(format!("frame_{f:05}.png"))).unwrap_or_else(|e| panic!("frame {f} after the resume: {e}"));
        assert!(&got == want, "frame {f} differs from the clean run's");
    }
}

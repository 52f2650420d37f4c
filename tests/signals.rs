//! Signals and locks on a real `tidal render` of the tiny scene: SIGINT, SIGTERM, SIGHUP,
//! SIGKILL and a double signal at seeded random points. After each stop every visible file is
//! whole (every PNG decodes, every PLY has its full body, the video probes with the frames the
//! run reported), a graceful stop leaves no temporary or lock file, and the exit code is
//! 128 + the signal. Two runs into one folder: the second fails naming the first's pid.

use std::fs;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const SIGHUP: i32 = 1;
const SIGINT: i32 = 2;
const SIGKILL: i32 = 9;
const SIGTERM: i32 = 15;

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

mod common;
use common::{have, Rng};

/// Sets SIGHUP's disposition in the child before it runs tidal: the default (so these tests
/// hold under `nohup`, whose ignored SIGHUP tidal keeps by design) or ignored (as `nohup` does).
fn sighup_in_child(cmd: &mut Command, ignored: bool) {
    use std::os::unix::process::CommandExt;
    let disposition = if ignored { libc::SIG_IGN } else { libc::SIG_DFL };
    // SAFETY: signal() is async-signal-safe, as a pre_exec hook must be.
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGHUP, disposition);
            Ok(())
        });
    }
}

/// A long render of the tiny scene (fast frames: 120 fps means few substeps per frame).
fn start_render(out: &Path, video: bool) -> Child {
    start_render_hup(out, video, false)
}

fn start_render_hup(out: &Path, video: bool, sighup_ignored: bool) -> Child {
    let mut cmd = tidal();
    sighup_in_child(&mut cmd, sighup_ignored);
    cmd.args(["render", "tiny", "--frames", "300", "--size", "64x64", "--set", "output.fps=120", "--progress", "plain"])
        .args(["--export", "ply", "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if video {
        cmd.arg("--video").arg(out.join("clip.mp4"));
    }
    cmd.spawn().expect("tidal starts")
}

fn count_pngs(dir: &Path) -> usize {
    fs::read_dir(dir).map(|r| r.filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().ends_with(".png")).count()).unwrap_or(0)
}

fn wait_for_frames(dir: &Path, n: usize, child: &mut Child) {
    let t = Instant::now();
    while count_pngs(dir) < n {
        if let Ok(Some(status)) = child.try_wait() {
            panic!("tidal ended before {n} frames: {status:?}");
        }
        assert!(t.elapsed() < Duration::from_secs(120), "{n} frames appear in {}", dir.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn kill(pid: u32, sig: i32) {
    let ok = Command::new("kill").arg(format!("-{sig}")).arg(pid.to_string()).status().unwrap();
    assert!(ok.success());
}

/// Every file under `dir`, recursively.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn hidden(p: &Path) -> bool {
    p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.'))
}

fn ply_is_whole(path: &Path) -> bool {
    let b = fs::read(path).unwrap();
    let Some(end) = b.windows(11).position(|w| w == b"end_header\n").map(|i| i + 11) else { return false };
    let header = String::from_utf8_lossy(&b[..end]);
    let n: usize = header.lines().find_map(|l| l.strip_prefix("element vertex ")).unwrap().trim().parse().unwrap();
    b.len() - end == n * 49
}

/// Frames in the clip, by decoding it.
fn probe_frames(path: &Path) -> u64 {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .unwrap();
    assert!(o.status.success(), "ffprobe {}: {}", path.display(), String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).trim().parse().unwrap()
}

/// Checks that every visible file under `out` is whole; returns the PNG frames found.
fn check_visible_files_whole(out: &Path) -> usize {
    let mut pngs = 0;
    for f in files(out).iter().filter(|p| !hidden(p)) {
        match f.extension().and_then(|e| e.to_str()) {
            Some("png") => {
                image::open(f).unwrap_or_else(|e| panic!("{} is not a whole PNG: {e}", f.display()));
                pngs += 1;
            }
            Some("ply") => assert!(ply_is_whole(f), "{} is cut short", f.display()),
            Some("json") => {
                serde_json::from_slice::<serde_json::Value>(&fs::read(f).unwrap())
                    .unwrap_or_else(|e| panic!("{} is not whole JSON: {e}", f.display()));
            }
            Some("mp4") => {
                probe_frames(f);
            }
            Some("ckpt") => {
                tidal::checkpoint::read(f).unwrap_or_else(|e| panic!("{} is not a whole checkpoint: {e}", f.display()));
            }
            _ => panic!("unexpected file {}", f.display()),
        }
    }
    pngs
}

/// `N` of the summary line `tidal: wrote N/M frames ...`.
fn reported_frames(o: &Output) -> u64 {
    let s = String::from_utf8_lossy(&o.stdout);
    let line = s.lines().find(|l| l.starts_with("tidal: wrote ")).unwrap_or_else(|| panic!("no summary line in {s}"));
    line["tidal: wrote ".len()..].split('/').next().unwrap().parse().unwrap()
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&fs::read(dir.join("manifest.json")).unwrap()).unwrap()
}

/// One run stopped by `signals` after a seeded random number of frames. Each signal after the
/// first is sent once tidal has reported the first (its stderr line `... received: ...`), then
/// 1-20 ms later: two signals sent closer than the kernel delivers them merge into one (standard
/// signals do not queue), and under load the graceful stop the first begins can be over within
/// 100 ms.
fn stop_run(seed: u64, signals: &[i32], video: bool) -> (tempfile::TempDir, Output) {
    use std::io::{BufRead, Read};
    let mut rng = Rng(seed);
    let out = tempfile::tempdir().unwrap();
    let mut child = start_render(out.path(), video);
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let stderr = child.stderr.take().unwrap();
    let err_reader = std::thread::spawn(move || {
        let mut text = Vec::new();
        for line in std::io::BufReader::new(stderr).split(b'\n').map_while(Result::ok) {
            if String::from_utf8_lossy(&line).contains("received: stopping") {
                let _ = tx.send(());
            }
            text.extend_from_slice(&line);
            text.push(b'\n');
        }
        text
    });
    let mut stdout = child.stdout.take().unwrap();
    let out_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = stdout.read_to_end(&mut v);
        v
    });
    let frames = out.path().join("tiny/normals");
    wait_for_frames(&frames, 1 + rng.below(3) as usize, &mut child);
    std::thread::sleep(Duration::from_millis(rng.below(400)));
    for (i, &sig) in signals.iter().enumerate() {
        if i > 0 {
            rx.recv_timeout(Duration::from_secs(30)).expect("tidal reports the first signal");
            std::thread::sleep(Duration::from_millis(1 + rng.below(20)));
        }
        kill(child.id(), sig);
    }
    let status = child.wait().unwrap();
    let o = Output { status, stdout: out_reader.join().unwrap(), stderr: err_reader.join().unwrap() };
    (out, o)
}

/// A graceful stop: exit 128 + signal, whole files only, the video and the manifest hold the
/// frames the summary reports, no temporary or lock file left.
fn graceful(seed: u64, sig: i32) {
    let video = have("ffmpeg") && have("ffprobe");
    let (out, o) = stop_run(seed, &[sig], video);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(128 + sig), "seed {seed} signal {sig}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let n = reported_frames(&o);
    assert!((1..300).contains(&n), "stopped early after some frames ({n})");
    let pngs = check_visible_files_whole(out.path());
    assert_eq!(pngs as u64, n, "PNG frames on disk = frames reported");
    let leftovers: Vec<_> = files(out.path()).into_iter().filter(|p| hidden(p)).collect();
    assert!(leftovers.is_empty(), "no temporary or lock file after a graceful stop: {leftovers:?}");
    let m = manifest(&out.path().join("tiny/normals"));
    assert_eq!(m["status"], "stopped");
    assert_eq!(m["frames"]["next_frame"].as_u64(), Some(n));
    let p = manifest(&out.path().join("tiny/particles"));
    assert_eq!(p["frames"]["next_frame"].as_u64(), Some(n));
    let ck = out.path().join(format!("tiny/checkpoint/frame_{n:05}.ckpt"));
    let c = tidal::checkpoint::read(&ck).unwrap_or_else(|e| panic!("a stop writes the checkpoint of the next frame: {e}"));
    assert_eq!(c.header.frame as u64, n);
    if video {
        assert_eq!(probe_frames(&out.path().join("clip.mp4")), n, "the clip has the frames the run reported");
    }
}

#[test]
fn sigint_stops_after_the_frame_in_flight() {
    for seed in [1, 2] {
        graceful(seed, SIGINT);
    }
}

#[test]
fn sigterm_stops_after_the_frame_in_flight() {
    for seed in [3, 4] {
        graceful(seed, SIGTERM);
    }
}

#[test]
fn sighup_stops_after_the_frame_in_flight() {
    graceful(5, SIGHUP);
}

/// Started under `nohup` (SIGHUP ignored on entry), a run keeps that: a hang-up does not stop it,
/// and SIGINT still does, gracefully.
#[test]
fn an_inherited_ignored_sighup_stays_ignored() {
    let out = tempfile::tempdir().unwrap();
    let mut child = start_render_hup(out.path(), false, true);
    let frames = out.path().join("tiny/normals");
    wait_for_frames(&frames, 2, &mut child);
    kill(child.id(), SIGHUP);
    let after = count_pngs(&frames);
    wait_for_frames(&frames, after + 3, &mut child);
    assert!(child.try_wait().unwrap().is_none(), "the run goes on after a SIGHUP it was started ignoring");
    kill(child.id(), SIGINT);
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(128 + SIGINT), "{err}");
    assert!(!err.contains("SIGHUP received"), "{err}");
}

/// A second signal stops at once: whole frames only, temporary files (and the partial video)
/// removed, exit 128 + the signal.
#[test]
fn second_signal_stops_at_once() {
    let video = have("ffmpeg");
    for (seed, sigs) in [(6, [SIGINT, SIGINT]), (7, [SIGTERM, SIGHUP])] {
        let (out, o) = stop_run(seed, &sigs, video);
        let err = String::from_utf8_lossy(&o.stderr);
        // Signals pending together are read in signal-number order, so either may count second.
        let code = o.status.code();
        assert!(sigs.iter().any(|s| code == Some(128 + s)), "seed {seed}: exit {code:?}: {err}");
        assert!(err.contains("stopped at once"), "{err}");
        check_visible_files_whole(out.path());
        let leftovers: Vec<_> = files(out.path()).into_iter().filter(|p| hidden(p)).collect();
        assert!(leftovers.is_empty(), "temporary files removed on the way out: {leftovers:?}");
        // The manifest never lists a frame that is not on disk.
        let dir = out.path().join("tiny/normals");
        let next = manifest(&dir)["frames"]["next_frame"].as_u64().unwrap() as usize;
        assert!(next <= count_pngs(&dir), "manifest lists {next} frames, {} on disk", count_pngs(&dir));
    }
}

/// SIGKILL: nothing runs, yet every visible file is whole; the next run into the folder takes
/// the lock (the kernel dropped it) and clears the dead run's temporary files.
#[test]
fn sigkill_leaves_whole_files_and_the_folder_reusable() {
    let video = have("ffmpeg") && have("ffprobe");
    for seed in [8, 9] {
        let (out, o) = stop_run(seed, &[SIGKILL], video);
        assert_eq!(o.status.signal(), Some(SIGKILL));
        check_visible_files_whole(out.path());
        let dir = out.path().join("tiny/normals");
        let next = manifest(&dir)["frames"]["next_frame"].as_u64().unwrap() as usize;
        assert!(next <= count_pngs(&dir), "manifest lists {next} frames, {} on disk", count_pngs(&dir));
        let mut again = tidal();
        again
            .args(["render", "tiny", "--frames", "2", "--size", "64x64", "--set", "output.fps=120", "--progress", "none"])
            .args(["--export", "ply", "--out"])
            .arg(out.path());
        if video {
            again.arg("--video").arg(out.path().join("clip.mp4"));
        }
        let o = again.output().unwrap();
        assert!(o.status.success(), "rerun after SIGKILL: {}", String::from_utf8_lossy(&o.stderr));
        check_visible_files_whole(out.path());
        let leftovers: Vec<_> = files(out.path()).into_iter().filter(|p| hidden(p)).collect();
        assert!(leftovers.is_empty(), "the rerun removed the killed run's temporary files: {leftovers:?}");
        if video {
            assert_eq!(probe_frames(&out.path().join("clip.mp4")), 2);
        }
    }
}

/// Two runs into one folder: the second fails at once, naming the first's pid; the first is
/// unharmed.
#[test]
fn second_run_into_a_busy_folder_names_the_first() {
    let out = tempfile::tempdir().unwrap();
    let mut first = start_render(out.path(), false);
    wait_for_frames(&out.path().join("tiny/normals"), 1, &mut first);
    let o = tidal()
        .args(["render", "tiny", "--frames", "2", "--size", "64x64", "--progress", "none", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("pid {}", first.id())) && err.contains("in use"), "{err}");
    assert!(err.contains(&out.path().join("tiny").display().to_string()), "names the folder: {err}");
    kill(first.id(), SIGINT);
    let o = first.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    check_visible_files_whole(out.path());
}

/// Two runs into different folders with the same video: the video is locked on its own.
#[test]
fn second_run_onto_a_busy_video_names_the_first() {
    if !have("ffmpeg") {
        return;
    }
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let clip = a.path().join("shared.mp4");
    let mut first = tidal()
        .args(["render", "tiny", "--frames", "300", "--size", "64x64", "--set", "output.fps=120", "--progress", "none", "--out"])
        .arg(a.path())
        .arg("--video")
        .arg(&clip)
        .spawn()
        .unwrap();
    wait_for_frames(&a.path().join("tiny/normals"), 1, &mut first);
    let o = tidal()
        .args(["render", "tiny", "--frames", "2", "--size", "64x64", "--progress", "none", "--out"])
        .arg(b.path())
        .arg("--video")
        .arg(&clip)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("pid {}", first.id())) && err.contains("shared.mp4"), "{err}");
    assert!(!b.path().join("tiny").exists(), "the refused run wrote nothing");
    kill(first.id(), SIGTERM);
    assert_eq!(first.wait().unwrap().code(), Some(143));
    if have("ffprobe") {
        assert!(probe_frames(&clip) >= 1);
    }
}

/// A dropped SSH session, as tmux closing the pane's terminal: the shell forwards SIGHUP to
/// its job (as an interactive shell does), tidal's TUI leaves the dead terminal alone, finishes
/// the frame in flight, the video and the manifest, and exits 129.
#[test]
fn sighup_in_the_tui_finishes_without_the_terminal() {
    if Command::new("tmux").arg("-V").output().is_err() {
        assert_ne!(std::env::var("CI").as_deref(), Ok("true"), "tmux is required on CI");
        return;
    }
    let video = have("ffmpeg") && have("ffprobe");
    let out = tempfile::tempdir().unwrap();
    let script = out.path().join("run.sh");
    let exit_file = out.path().join("exit");
    let video_arg = if video { format!("--video {}", out.path().join("clip.mp4").display()) } else { String::new() };
    fs::write(
        &script,
        format!(
            "{} render tiny --frames 300 --size 64x64 --set output.fps=120 --progress tui --out {} {video_arg} \
             2>{} </dev/tty &\npid=$!\ntrap 'kill -HUP $pid' HUP\nwait $pid\nwait $pid\necho $? > {}\n",
            env!("CARGO_BIN_EXE_tidal"),
            out.path().join("o").display(),
            out.path().join("stderr").display(),
            exit_file.display()
        ),
    )
    .unwrap();
    let session = format!("tidal-hup-{}", std::process::id());
    let ok = Command::new("tmux")
        .args(["new-session", "-d", "-s", &session, "-x", "120", "-y", "40"])
        .arg(format!("sh {}", script.display()))
        .status()
        .unwrap();
    assert!(ok.success());
    let frames = out.path().join("o/tiny/normals");
    let t = Instant::now();
    while count_pngs(&frames) < 2 {
        assert!(t.elapsed() < Duration::from_secs(120), "frames appear");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Closing the session hangs up the terminal.
    let _ = Command::new("tmux").args(["kill-session", "-t", &session]).status();
    let t = Instant::now();
    while !exit_file.exists() {
        assert!(t.elapsed() < Duration::from_secs(120), "tidal exits after the hangup");
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(100));
    let code = fs::read_to_string(&exit_file).unwrap();
    let stderr = fs::read_to_string(out.path().join("stderr")).unwrap_or_default();
    assert_eq!(code.trim(), "129", "exit 128 + SIGHUP; stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let o = out.path().join("o");
    let pngs = check_visible_files_whole(&o);
    let m = manifest(&frames);
    assert_eq!(m["status"], "stopped");
    assert_eq!(m["frames"]["next_frame"].as_u64(), Some(pngs as u64));
    assert!(files(&o).iter().all(|p| !hidden(p)), "no temporary or lock file: {:?}", files(&o));
    if video {
        assert_eq!(probe_frames(&out.path().join("clip.mp4")), pngs as u64, "the clip is finished and playable");
    }
}

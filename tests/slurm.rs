//! The farm recipe of docs/scale-out.md, for real: a one-node Slurm cluster (Debian's
//! `slurm-wlm` and `munge`: `munged`, `slurmctld` and `slurmd` on localhost, as root) runs the
//! documented job script as a job array (`sbatch --wait --array`), each task rendering a frame
//! range of a particle cache; `tidal encode` joins the pieces, and every frame must equal the
//! single-machine render of the cache, byte for byte. Skipped with a note when Slurm is not
//! installed (CI installs it); when a daemon cannot start, the test says so and runs the
//! array's task commands itself instead.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const FRAMES: u32 = 6;
const CHUNK: u32 = 2;
const TASKS: u32 = FRAMES.div_ceil(CHUNK);

fn tidal_bin() -> &'static str {
    env!("CARGO_BIN_EXE_tidal")
}

fn have(program: &str) -> bool {
    which(program).is_some()
}

fn which(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).chain(["/usr/sbin".into(), "/sbin".into()]).map(|d| d.join(program)).find(|p| p.is_file())
}

fn run_ok(c: &mut Command, what: &str) -> String {
    let o = c.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(o.status.success(), "{what} failed ({}): {}{}", o.status, String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The job script of docs/scale-out.md (the fenced block holding `# file: render-array.sbatch`).
fn documented_script() -> String {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scale-out.md")).unwrap();
    let blocks: Vec<&str> = doc.split("```").collect();
    let block = blocks.iter().skip(1).step_by(2).find(|b| b.contains("# file: render-array.sbatch")).expect("docs/scale-out.md has the job script");
    let body = block.strip_prefix("bash\n").expect("the job script is a bash block");
    assert!(body.starts_with("#!/bin/bash\n"), "the job script starts with #!/bin/bash");
    body.to_string()
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).unwrap()
}

/// The cluster's daemons, stopped (killed and reaped) when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for (_, c) in self.daemons.iter_mut().rev() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Cluster {
    fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join("log").join(name)).unwrap_or_default()
    }

    /// Starts munged, slurmctld and slurmd in `dir`; `Err` says which daemon did not come up and why.
    fn start(dir: &Path) -> Result<Cluster, String> {
        use std::os::unix::fs::PermissionsExt;
        // munged wants every folder above its socket traversable by all.
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).map_err(|e| e.to_string())?;
        for d in ["state", "spool", "log"] {
            std::fs::create_dir_all(dir.join(d)).map_err(|e| e.to_string())?;
        }
        let key = dir.join("munge.key");
        let o = Command::new(which("mungekey").ok_or("no mungekey")?).arg("-c").arg("-k").arg(&key).output().map_err(|e| e.to_string())?;
        if !o.status.success() {
            return Err(format!("mungekey could not create a key: {}", String::from_utf8_lossy(&o.stderr)));
        }
        let socket = dir.join("munge.sock");
        let host = run_ok(Command::new("hostname").arg("-s"), "hostname -s").trim().to_string();
        let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let d = dir.display();
        let conf = dir.join("slurm.conf");
        let text = format!(
            "ClusterName=tidal\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser=root\nSlurmdUser=root\n\
             SlurmctldPort={}\nSlurmdPort={}\nAuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={}\n\
             StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
             SlurmctldLogFile={d}/log/slurmctld.log\nSlurmdLogFile={d}/log/slurmd.log\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\nMpiDefault=none\nSchedulerType=sched/builtin\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\nReturnToService=2\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={cores} State=UNKNOWN\n\
             PartitionName=tidal Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
            free_port(),
            free_port(),
            socket.display()
        );
        std::fs::write(&conf, text).map_err(|e| e.to_string())?;
        let mut cluster = Cluster { dir: dir.to_path_buf(), conf: conf.clone(), daemons: Vec::new() };
        let spawn = |name: &'static str, c: &mut Command| -> Result<(&'static str, Child), String> {
            let out = std::fs::File::create(dir.join("log").join(format!("{name}.out"))).map_err(|e| e.to_string())?;
            let err = out.try_clone().map_err(|e| e.to_string())?;
            c.stdout(out).stderr(err).stdin(Stdio::null()).spawn().map(|ch| (name, ch)).map_err(|e| format!("cannot start {name}: {e}"))
        };
        let munged = which("munged").ok_or("no munged")?;
        cluster.daemons.push(spawn(
            "munged",
            Command::new(munged)
                .arg("--foreground")
                .arg(format!("--key-file={}", key.display()))
                .arg(format!("--socket={}", socket.display()))
                .arg(format!("--pid-file={d}/munged.pid"))
                .arg(format!("--log-file={d}/log/munged.log"))
                .arg(format!("--seed-file={d}/munged.seed")),
        )?);
        cluster.wait_for("munged", || socket.exists())?;
        let ctld = which("slurmctld").ok_or("no slurmctld")?;
        cluster.daemons.push(spawn("slurmctld", Command::new(ctld).args(["-D", "-c", "-f"]).arg(&conf))?);
        let slurmd = which("slurmd").ok_or("no slurmd")?;
        cluster.daemons.push(spawn("slurmd", Command::new(slurmd).args(["-D", "-N", &host, "-f"]).arg(&conf))?);
        let conf2 = conf.clone();
        cluster.wait_for("the node to be idle", move || {
            Command::new("sinfo")
                .env("SLURM_CONF", &conf2)
                .args(["-h", "-o", "%t"])
                .output()
                .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).trim() == "idle")
        })?;
        Ok(cluster)
    }

    /// Waits up to 30 s for `ready`; fails early when a daemon has exited.
    fn wait_for(&mut self, what: &str, ready: impl Fn() -> bool) -> Result<(), String> {
        let deadline = Instant::now() + Duration::from_secs(30);
        while Instant::now() < deadline {
            if ready() {
                return Ok(());
            }
            let exited = self.daemons.iter_mut().find_map(|(name, c)| c.try_wait().ok().flatten().map(|s| (*name, s)));
            if let Some((name, status)) = exited {
                return Err(format!("{name} exited ({status}) while waiting for {what}: {}{}", self.log(&format!("{name}.out")), self.log(&format!("{name}.log"))));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        Err(format!("timed out after 30 s waiting for {what}; slurmctld log: {}", self.log("slurmctld.log")))
    }

    /// `sbatch --wait --array=0-(TASKS-1)` of `script` with `env`, within 10 minutes.
    fn run_array(&self, script: &Path, env: &str, logs: &Path) {
        let mut c = Command::new("sbatch");
        c.env("SLURM_CONF", &self.conf)
            .arg("--wait")
            .arg(format!("--array=0-{}", TASKS - 1))
            .arg(format!("--output={}/task-%a.out", logs.display()))
            .arg(format!("--export=ALL,{env}"))
            .arg(format!("--chdir={}", self.dir.display()))
            .arg(script)
            .args(["--size", "64x64"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = c.spawn().expect("sbatch");
        let deadline = Instant::now() + Duration::from_secs(600);
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = Command::new("scancel").env("SLURM_CONF", &self.conf).arg("--user=root").status();
                panic!("the job array did not finish within 10 minutes; slurmctld log: {}", self.log("slurmctld.log"));
            }
            std::thread::sleep(Duration::from_millis(250));
        };
        let o = child.wait_with_output().unwrap();
        let task_logs: String = (0..TASKS).map(|i| std::fs::read_to_string(logs.join(format!("task-{i}.out"))).unwrap_or_default()).collect();
        assert!(status.success(), "sbatch --wait failed ({status}): {}{}\ntask logs:\n{task_logs}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        eprintln!("{}", String::from_utf8_lossy(&o.stdout).trim());
        for i in 0..TASKS {
            let first = i * CHUNK;
            assert!(task_logs.contains(&format!("task {i} on ")) && task_logs.contains(&format!("frames {first}..")), "task {i} left no log:\n{task_logs}");
        }
    }
}

#[test]
fn slurm_job_array_renders_a_cache_in_pieces() {
    let needed = ["munged", "mungekey", "slurmctld", "slurmd", "sbatch", "sinfo", "scancel"];
    let missing: Vec<&str> = needed.iter().copied().filter(|p| !have(p)).collect();
    if !missing.is_empty() {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("Slurm is required on CI (.ci/run installs slurm-wlm and munge); missing: {missing:?}");
        }
        eprintln!("skipping: Slurm is not installed (missing {}; Debian packages slurm-wlm and munge)", missing.join(", "));
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    // Simulate once with a cache, and render the whole cache on this machine as the reference.
    let tidal = |args: &[&str], what: &str| {
        run_ok(Command::new(tidal_bin()).args(args), what);
    };
    let sim = root.join("sim");
    let fr = FRAMES.to_string();
    tidal(&["render", "tiny", "--progress", "none", "--frames", &fr, "--export", "ply", "--no-frames", "--out", sim.to_str().unwrap()], "simulate");
    let cache = sim.join("tiny").join("particles");
    let reference = root.join("ref");
    tidal(&["render", "--from", cache.to_str().unwrap(), "--progress", "none", "--size", "64x64", "--out", reference.to_str().unwrap()], "reference render");

    let script = root.join("render-array.sbatch");
    std::fs::write(&script, documented_script()).unwrap();
    let pieces = root.join("pieces");
    std::fs::create_dir_all(&pieces).unwrap();
    let vars = [
        ("TIDAL", tidal_bin().to_string()),
        ("CACHE", cache.display().to_string()),
        ("FRAMES", FRAMES.to_string()),
        ("CHUNK", CHUNK.to_string()),
        ("OUT", pieces.display().to_string()),
    ];
    let cluster_dir = root.join("cluster");
    std::fs::create_dir_all(&cluster_dir).unwrap();
    match Cluster::start(&cluster_dir) {
        Ok(cluster) => {
            eprintln!("one-node Slurm cluster up in {}", cluster_dir.display());
            let env: Vec<String> = vars.iter().map(|(k, v)| format!("{k}={v}")).collect();
            cluster.run_array(&script, &env.join(","), &root.join("pieces"));
        }
        Err(why) => {
            eprintln!(
                "NOTE: the Slurm cluster could not start ({why}); running the job array's {TASKS} task commands \
                 locally instead (SLURM_ARRAY_TASK_ID = 0..{TASKS}), without Slurm"
            );
            for i in 0..TASKS {
                let mut c = Command::new("bash");
                c.arg(&script).args(["--size", "64x64"]).env("SLURM_ARRAY_TASK_ID", i.to_string());
                for (k, v) in &vars {
                    c.env(k, v);
                }
                run_ok(&mut c, &format!("task {i}"));
            }
        }
    }

    // Every piece holds its frames, equal to the single-machine render's.
    let ref_dir = reference.join("tiny").join("normals");
    let mut dirs = Vec::new();
    for i in 0..TASKS {
        let first = i * CHUNK;
        let dir = pieces.join(format!("p{first:05}")).join("tiny").join("normals");
        for f in first..(first + CHUNK).min(FRAMES) {
            let name = format!("frame_{f:05}.png");
            let got = std::fs::read(dir.join(&name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(&name).display()));
            assert!(got == std::fs::read(ref_dir.join(&name)).unwrap(), "piece {i} {name} differs from the single-machine render");
        }
        dirs.push(dir);
    }
    // Joined into one clip of every frame.
    if !have("ffmpeg") {
        assert_ne!(std::env::var("CI").as_deref(), Ok("true"), "ffmpeg is required on CI");
        eprintln!("skipping the join: ffmpeg not installed");
        return;
    }
    let clip = root.join("clip.mp4");
    run_ok(Command::new(tidal_bin()).arg("encode").args(&dirs).arg(&clip), "tidal encode");
    let probe = run_ok(
        Command::new("ffprobe").args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0"]).arg(&clip),
        "ffprobe",
    );
    assert_eq!(probe.trim(), format!("64,64,{FRAMES}"));
}

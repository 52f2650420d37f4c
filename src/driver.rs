//! The frame driver, shared by `tidal render` and `tidal bench`: it owns the simulation, the
//! renderer, the timer, the readback belt and the hybrid hasher, and runs one frame at a time:
//! the substeps, the paper's CPU hashing when it is on (Figure 5), the render, and the copies
//! of the frame, the non-finite flags, the timestamps and (when asked) the particle state into
//! the belt. `submit` returns the *previous* frame's results, so the CPU encodes frame k+1 while
//! frame k is still on its way back; `finish` collects the last one. Frames that run the CPU
//! hashing, or that `auto` times to choose a mode, are collected at once: they are synchronous
//! by design (the next step needs the CPU's cell ids) and their times must not overlap.
//!
//! A frame's substeps are recorded in chunks of at most `timestep::MAX_CHUNK`: with the fixed
//! step the count is known; with the adaptive step the GPU decides (`sim::timestep`) and the
//! driver reads the controller's state back after each chunk to learn whether the frame is
//! done, sizing the next chunk from what is left (the first from the previous frame's count).
//! A chunk is recorded only once the one before the previous has finished, so memory does not
//! grow with substeps per frame.

use std::time::Instant;

use crate::error::Result;
use crate::gpu::readback::{ReadbackBelt, Ticket};
use crate::gpu::timer::{clock_for, GpuTimer, Recorder, TimerReadback};
use crate::gpu::GpuContext;
use crate::output::Image;
use crate::progress::{Clock, StepStats, SubstepProgress, Timings};
use crate::render::{FrameRenderer, FrameView};
use crate::scene::Hashing as HashingCfg;
use crate::sim::hybrid::{HybridHasher, HybridTiming};
use crate::gpu::types::StepState;
use crate::sim::{timestep, GpuState, SimSetup, Simulation, StateReadback};

/// What one frame does.
#[derive(Clone, Copy, Debug)]
pub struct FrameRequest {
    pub frame: u32,
    /// Most substeps before the render: the frame's controller ends it at 1 / fps, usually
    /// earlier (`u32::MAX`: the whole frame; 0: render the current state).
    pub substeps: u32,
    /// Read the rendered image back.
    pub image: bool,
    /// Read the particle state back (exports, health).
    pub state: bool,
    /// Another frame follows (the hybrid hasher then prepares its cell ids).
    pub more: bool,
}

/// What came back of one frame.
#[derive(Debug)]
pub struct FrameResult {
    pub frame: u32,
    pub image: Option<Image>,
    pub state: Option<GpuState>,
    /// Per-stage times of this frame (GPU or wall clock, and host rows such as `cpu-cells`).
    pub timings: Timings,
    /// Substeps taken before this frame's first one, and after its last.
    pub first_step: u64,
    pub steps: u64,
    /// From the start of this frame's submit to its results, ms.
    pub wall_ms: f64,
    pub hybrid: Option<HybridTiming>,
    /// The frame's time step statistics (None for a frame without substeps).
    pub step: Option<StepStats>,
    /// DFSPH's iterations and errors over this frame's substeps.
    pub solver: Option<crate::progress::SolverStats>,
    /// The moving obstacles' poses at the frame's end (empty without moving obstacles).
    pub bodies: Vec<crate::output::BodyPose>,
}

struct InFlight {
    frame: u32,
    image: Option<Ticket>,
    flags: Ticket,
    step_state: Ticket,
    advanced: bool,
    timer: Option<TimerReadback>,
    state: Option<StateReadback>,
    timings: Timings,
    first_step: u64,
    steps: u64,
    start: Instant,
    render_submit: Instant,
    hybrid: Option<HybridTiming>,
    solver: Option<crate::progress::SolverStats>,
    /// The GPU's DFSPH statistics of the frame, on their way back with the frame's readbacks.
    solver_gpu: Option<Ticket>,
    /// The solids (moving obstacles' poses) after the frame's substeps.
    poses: Option<Ticket>,
}

pub struct FrameDriver<'c> {
    ctx: &'c GpuContext,
    pub sim: Simulation,
    pub renderer: FrameRenderer,
    pub view: FrameView,
    pub hashing: Hashing,
    timer: Option<GpuTimer>,
    clock: Clock,
    belt: ReadbackBelt,
    hasher: Option<HybridHasher>,
    /// The cell ids of the next step were computed on the CPU and uploaded.
    keys_ready: bool,
    in_flight: Option<InFlight>,
    /// Substeps of the last frame that ran its whole plan (sizes the next frame's first chunk).
    last_frame_substeps: u64,
    /// Most substeps per command buffer (`timestep::MAX_CHUNK`; tests vary it).
    pub chunk: u32,
    /// Told the substeps done and the estimated total after each chunk of a frame.
    pub on_substeps: Option<Box<dyn FnMut(SubstepProgress) + 'c>>,
}

impl<'c> FrameDriver<'c> {
    pub fn new(ctx: &'c GpuContext, setup: &SimSetup, view: FrameView, width: u32, height: u32, hashing: HashingCfg) -> Result<FrameDriver<'c>> {
        let sim = Simulation::new(ctx, setup)?;
        let renderer = FrameRenderer::new(ctx, &sim, width, height, &view)?;
        // The host-visible copy of the positions exists only when hybrid hashing can run.
        let hasher = (hashing != HashingCfg::Gpu).then(|| HybridHasher::new(ctx, &sim));
        Ok(FrameDriver {
            ctx,
            sim,
            renderer,
            view,
            hashing: Hashing::new(hashing),
            timer: GpuTimer::new(ctx),
            clock: clock_for(ctx),
            belt: ReadbackBelt::new(),
            hasher,
            keys_ready: false,
            in_flight: None,
            last_frame_substeps: 0,
            chunk: timestep::MAX_CHUNK,
            on_substeps: None,
        })
    }

    /// How this driver's stage timings are measured (GPU timestamps or wall clock).
    pub fn clock(&self) -> Clock {
        self.clock
    }

    /// Staging buffers the belt has created (it reuses them frame after frame).
    pub fn staging_buffers(&self) -> usize {
        self.belt.created
    }

    fn recorder<'t>(ctx: &'c GpuContext, clock: Clock, timer: &'t mut Option<GpuTimer>, wall: &'t mut Timings, label: &str) -> Recorder<'c, 't> {
        match (clock, timer.as_mut()) {
            (Clock::Gpu, Some(t)) => Recorder::timestamps(ctx, label, t),
            (Clock::Wall, _) => Recorder::wall(ctx, label, wall),
            _ => Recorder::untimed(ctx, label),
        }
    }

    /// Records and submits the substeps of frame `frame`, at most `max`, in chunks; the frame
    /// in flight is collected into `early` once the first chunk is queued. Returns how many
    /// substeps ran.
    fn run_substeps(&mut self, frame: u32, max: u32, timings: &mut Timings, host: &mut Timings, early: &mut Vec<FrameResult>) -> Result<u64> {
        let ctx = self.ctx;
        let cfg = self.sim.step_cfg;
        let adaptive = cfg.adaptive != 0;
        let max = u64::from(max);
        // The fixed plan's count is known; the adaptive one starts from the last frame's.
        let plan = if adaptive { u64::MAX } else { u64::from(cfg.substeps) };
        let total = plan.min(max);
        let mut estimate = if adaptive { self.last_frame_substeps.max(u64::from(cfg.substeps)).min(max) } else { total };
        let mut recorded = 0u64;
        let mut prev_chunk: Option<wgpu::SubmissionIndex> = None;
        loop {
            let first = recorded == 0;
            let k = timestep::chunk_size(estimate, total - recorded, self.chunk);
            let mut rec = Self::recorder(ctx, self.clock, &mut self.timer, timings, "tidal.steps");
            if first {
                // Frame f ends at f / fps (frame 0 is the initial state).
                self.sim.frame_start = f64::from(frame.saturating_sub(1)) * f64::from(cfg.frame_len);
                self.sim.encode_begin(&mut rec)?;
            }
            self.sim.encode_substeps(&mut rec, k, first && self.keys_ready)?;
            host.extend(&std::mem::take(&mut rec.host));
            let cpu = self.sim.cpu_step_state();
            // One substep of a frame is exactly one (a frame needs at least one): no readback.
            let read = adaptive && cpu.is_none() && max > 1;
            let ticket = read.then(|| self.sim.copy_step_state(ctx, rec.encoder(), &mut self.belt));
            let index = rec.submit();
            self.belt.mapped(&index);
            recorded += u64::from(k);
            if first {
                if let Some(p) = self.in_flight.take() {
                    early.push(self.collect(p)?);
                }
            }
            // At most two chunks in flight.
            if let Some(prev) = prev_chunk.replace(index) {
                ctx.device
                    .poll(wgpu::PollType::Wait { submission_index: Some(prev), timeout: None })
                    .map_err(|e| crate::error::TidalError::Device(format!("poll: {e}")))?;
            }
            let state: Option<StepState> = match (cpu, ticket) {
                (Some(s), _) => Some(s),
                (None, Some(t)) => self.belt.take_as::<StepState>(ctx, t)?.first().copied(),
                _ => None,
            };
            let (done, left) = match state {
                Some(s) => (u64::from(s.substeps), if s.done != 0 { 0 } else { timestep::remaining_estimate(&cfg, &s) }),
                None => (recorded.min(total), total - recorded.min(total)),
            };
            if let Some(hook) = self.on_substeps.as_mut() {
                hook(SubstepProgress { frame, done, total: done + left });
            }
            if left == 0 || recorded >= total {
                if left == 0 {
                    self.last_frame_substeps = done;
                }
                return Ok(if state.is_some() { done } else { recorded.min(total) });
            }
            estimate = left;
        }
    }

    /// Encodes and submits frame `req`; returns the results that are back, in frame order:
    /// usually the previous frame's.
    pub fn submit(&mut self, req: FrameRequest) -> Result<Vec<FrameResult>> {
        let start = Instant::now();
        let ctx = self.ctx;
        let first_step = self.sim.steps;
        let mut timings = Timings::default();
        let hybrid_next = req.more && self.hasher.is_some() && self.hashing.mode_for(req.frame + 1) == Mode::Hybrid;
        let mut steps_submission = None;
        let mut host = Timings::default();
        let mut out = Vec::new();
        if req.substeps > 0 {
            let ran = self.run_substeps(req.frame, req.substeps, &mut timings, &mut host, &mut out)?;
            self.sim.steps += ran;
            self.keys_ready = false;
            if self.sim.flow.is_some() {
                // Emitters and drains at the frame's end (sim/emitter): the drain's new count is
                // read back before the emission and the render use it.
                let mut rec = Self::recorder(ctx, self.clock, &mut self.timer, &mut timings, "tidal.drain");
                let drained = self.sim.encode_drain(&mut rec)?;
                host.extend(&std::mem::take(&mut rec.host));
                rec.submit();
                let n = if drained { self.sim.drain_count(ctx)? } else { self.sim.num_particles() };
                let mut rec = Self::recorder(ctx, self.clock, &mut self.timer, &mut timings, "tidal.emitter");
                let t_end = self.sim.frame_start;
                let report = self.sim.encode_emit(&mut rec, t_end, n)?;
                host.extend(&std::mem::take(&mut rec.host));
                rec.submit();
                if report.filled {
                    self.hashing.notes.push(format!(
                        "frame {}: the particle buffers are full ({} particles, simulation.max_particles): emission stopped",
                        req.frame,
                        self.sim.capacity
                    ));
                }
            }
            if self.sim.diffuse.is_some() {
                // Spray, foam and bubbles, once per frame after its substeps (sim/diffuse).
                let mut rec = Self::recorder(ctx, self.clock, &mut self.timer, &mut timings, "tidal.diffuse");
                self.sim.encode_diffuse(&mut rec)?;
                host.extend(&std::mem::take(&mut rec.host));
                rec.submit();
            }
        }
        if let (true, Some(h)) = (hybrid_next, self.hasher.as_ref()) {
            // Copy the positions out behind the steps, so the CPU can hash them while the
            // GPU renders (paper Figure 5).
            let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("tidal.hybrid.copy") });
            h.encode_copy(&mut enc, &self.sim);
            steps_submission = Some(ctx.queue.submit([enc.finish()]));
        }
        // The CPU backend's stages, timed on the host, come first like the GPU's would.
        host.extend(&timings);
        timings = host;
        let mut rec = Self::recorder(ctx, self.clock, &mut self.timer, &mut timings, "tidal.render");
        self.renderer.encode(&mut rec, &self.sim, &self.view)?;
        let image = req.image.then(|| self.renderer.copy_frame(ctx, rec.encoder(), &mut self.belt));
        let flags = self.sim.copy_flags(ctx, rec.encoder(), &mut self.belt);
        let step_state = self.sim.copy_step_state(ctx, rec.encoder(), &mut self.belt);
        let state = req.state.then(|| self.sim.copy_state(ctx, rec.encoder(), &mut self.belt));
        let solver_gpu = if req.substeps > 0 { self.sim.copy_solver_stats(ctx, rec.encoder(), &mut self.belt) } else { None };
        let poses = self.sim.copy_poses(ctx, rec.encoder(), &mut self.belt);
        let timer = rec.finish_timer(&mut self.belt);
        let render_submit = Instant::now();
        let index = rec.submit();
        self.belt.mapped(&index);
        let hybrid = match (hybrid_next, self.hasher.as_ref(), steps_submission) {
            (true, Some(h), Some(copy)) => {
                let t = h.hash_on_cpu(ctx, &self.sim, copy, render_submit)?;
                timings.add("cpu-cells", t.cpu_cells_ms, Clock::Host);
                self.keys_ready = true;
                Some(t)
            }
            _ => None,
        };
        let now = InFlight {
            frame: req.frame,
            image,
            flags,
            step_state,
            advanced: req.substeps > 0,
            timer,
            state,
            timings,
            first_step,
            steps: self.sim.steps,
            start,
            render_submit,
            hybrid,
            solver: self.sim.take_solver_stats(),
            solver_gpu,
            poses,
        };
        let sync = hybrid.is_some() || self.hashing.probing(req.frame);
        if let Some(p) = self.in_flight.replace(now) {
            out.push(self.collect(p)?);
        }
        if sync {
            out.extend(self.finish()?);
        }
        Ok(out)
    }

    /// Waits for the frame in flight, if any, and returns its results.
    pub fn finish(&mut self) -> Result<Vec<FrameResult>> {
        match self.in_flight.take() {
            Some(p) => Ok(vec![self.collect(p)?]),
            None => Ok(Vec::new()),
        }
    }

    fn collect(&mut self, p: InFlight) -> Result<FrameResult> {
        let ctx = self.ctx;
        let flags: Vec<u32> = self.belt.take_as(ctx, p.flags)?;
        let st: Vec<StepState> = self.belt.take_as(ctx, p.step_state)?;
        let solver = match p.solver_gpu {
            Some(t) => self.belt.take_as::<crate::gpu::types::DfsphStats>(ctx, t)?.first().map(crate::sim::solver_stats),
            None => p.solver,
        };
        let bodies = match p.poses {
            Some(t) => self.sim.poses_of(&self.belt.take_as::<crate::gpu::types::SolidGpu>(ctx, t)?),
            None => Vec::new(),
        };
        let step = match st.first() {
            Some(s) if p.advanced => Some(StepStats::of(s)),
            _ => None,
        };
        let image = match p.image {
            Some(t) => Some(self.renderer.image(self.belt.take(ctx, t)?)),
            None => None,
        };
        let mut timings = p.timings;
        if let Some(t) = p.timer {
            let mut gpu = t.take(ctx, &mut self.belt)?;
            gpu.extend(&timings);
            timings = gpu;
        }
        let state = match p.state {
            Some(s) => {
                let t0 = Instant::now();
                let st = s.take(ctx, &mut self.belt)?;
                timings.add("readback", t0.elapsed().as_secs_f64() * 1e3, Clock::Host);
                Some(st)
            }
            None => None,
        };
        let wall_ms = p.start.elapsed().as_secs_f64() * 1e3;
        if let Some(h) = &p.hybrid {
            self.hashing.record_overlap(h, p.render_submit.elapsed().as_secs_f64());
        }
        if p.frame > 0 {
            self.hashing.record_frame(p.frame, wall_ms);
        }
        // Flags are sticky: the first frame that reports them names the steps since the last clean frame.
        self.sim.flags_error(flags.first().copied().unwrap_or(0), p.frame, p.first_step)?;
        Ok(FrameResult { frame: p.frame, image, state, timings, first_step: p.first_step, steps: p.steps, wall_ms, hybrid: p.hybrid, step, solver, bodies })
    }
}

/// Which hashing a frame's first step uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Gpu,
    Hybrid,
}

/// Frames 1 and 2 timed with hybrid hashing and 3 and 4 GPU-only when profiling.
const AUTO_PROBE: [(u32, Mode); 4] = [(1, Mode::Hybrid), (2, Mode::Hybrid), (3, Mode::Gpu), (4, Mode::Gpu)];

/// The hashing mode per frame, and for `auto` the measurement that picks one: what the
/// paper's authors did by hand (section 7), done on the device at hand.
pub struct Hashing {
    cfg: HashingCfg,
    chosen: Option<Mode>,
    probe: Vec<(Mode, f64)>,
    overlap: Vec<f64>,
    /// Decisions made, for the log and the summary.
    pub notes: Vec<String>,
}

impl Hashing {
    pub fn new(cfg: HashingCfg) -> Hashing {
        Hashing { cfg, chosen: None, probe: Vec::new(), overlap: Vec::new(), notes: Vec::new() }
    }

    pub fn mode_for(&self, frame: u32) -> Mode {
        match self.cfg {
            HashingCfg::Gpu => Mode::Gpu,
            HashingCfg::Hybrid => Mode::Hybrid,
            HashingCfg::Auto => match self.chosen {
                Some(m) => m,
                None => AUTO_PROBE.iter().find(|(f, _)| *f == frame).map(|(_, m)| *m).unwrap_or(Mode::Gpu),
            },
        }
    }

    /// Whether frame `f` is one `auto` still times.
    pub fn probing(&self, f: u32) -> bool {
        self.cfg == HashingCfg::Auto && self.chosen.is_none() && f <= AUTO_PROBE[AUTO_PROBE.len() - 1].0
    }

    /// Records frame `f`'s wall time (steps + render, ms); returns the decision once made.
    pub fn record_frame(&mut self, f: u32, ms: f64) -> Option<String> {
        if self.cfg != HashingCfg::Auto || self.chosen.is_some() {
            return None;
        }
        if let Some((_, m)) = AUTO_PROBE.iter().find(|(k, _)| *k == f) {
            self.probe.push((*m, ms));
        }
        if f < AUTO_PROBE[AUTO_PROBE.len() - 1].0 {
            return None;
        }
        let mean = |m: Mode| {
            let v: Vec<f64> = self.probe.iter().filter(|(x, _)| *x == m).map(|(_, t)| *t).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let (g, h) = (mean(Mode::Gpu), mean(Mode::Hybrid));
        let pick = if h < g { Mode::Hybrid } else { Mode::Gpu };
        self.chosen = Some(pick);
        let note = format!(
            "hashing auto: gpu {g:.2} ms/frame, hybrid {h:.2} ms/frame (frames 1-4, steps + render) -> {}",
            if pick == Mode::Hybrid { "hybrid" } else { "gpu" }
        );
        self.notes.push(note.clone());
        Some(note)
    }

    /// Share of the CPU hashing that ran while the render was still in flight (`render_done_s`:
    /// when the render was back, seconds after its submit).
    pub fn record_overlap(&mut self, h: &HybridTiming, render_done_s: f64) {
        let dur = h.cpu_end_s - h.cpu_start_s;
        if dur > 0.0 {
            let inside = (h.cpu_end_s.min(render_done_s) - h.cpu_start_s).max(0.0);
            self.overlap.push(inside / dur);
        }
    }

    pub fn overlap_note(&self) -> Option<String> {
        if self.overlap.is_empty() {
            return None;
        }
        let mean = self.overlap.iter().sum::<f64>() / self.overlap.len() as f64;
        Some(format!(
            "hybrid hashing: {:.0}% of the cpu-cells time ran while the frame's render was in flight ({} frames)",
            100.0 * mean,
            self.overlap.len()
        ))
    }
}

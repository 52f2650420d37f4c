//! The emitter stage (issue 10, `shaders/sim/emitter.wgsl`, CPU twin `crate::cpu::emitter`) and
//! the plan of a changing particle count (`Flow`). The count changes only between frames: at
//! a frame's end the drains remove what reached them (`sim::drain`, which reads the new count
//! back), then every emitter adds the layers that fell due during the frame, each placed where
//! free flight has carried it by the frame's end (scenes/README.md, `[[emitter]]`). So the live
//! count is known to the host for the whole next frame: the stages' loop bound stays
//! `params.num_particles` and their dispatch sizes the controller's running arguments, which the
//! host rewrites when the count changes (`Simulation::set_count`). Nothing of this exists, and
//! nothing is dispatched or read back, in a scene without emitters and drains.

use bytemuck::{Pod, Zeroable};

use super::buffers::Buffers;
use crate::error::Result;
use crate::gpu::timer::Recorder;
use crate::gpu::types::GpuStruct;
use crate::gpu::{storage_buffer, Chain, GpuContext, Kernel, Module, Named};
use crate::scene::{Drain, Scene};

/// One layer of new particles. Twin of `EmitLayer` in shaders/sim/emitter.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct EmitLayer {
    /// xyz: the layer's centre at the frame's end, m.
    pub origin: [f32; 4],
    /// xyz: its velocity then, m/s.
    pub vel: [f32; 4],
    /// First slot, first id, first point in the points list, points.
    pub slots: [u32; 4],
}
const _: () = assert!(std::mem::size_of::<EmitLayer>() == 48);

impl GpuStruct for EmitLayer {
    const WGSL_NAME: &'static str = "EmitLayer";
    const WGSL_FILE: &'static str = "sim/emitter";
    fn fields() -> Vec<(&'static str, usize, usize)> {
        vec![("origin", 0, 16), ("vel", 16, 16), ("slots", 32, 16)]
    }
}

/// One emitter's plan: its opening's lattice (in `Flow::points`), timing and progress.
#[derive(Clone, Debug, PartialEq)]
pub struct EmitterPlan {
    pub center: [f64; 3],
    /// speed * normal, m/s.
    pub vel: [f64; 3],
    pub first_point: u32,
    pub points: u32,
    /// Time of layer 0, s, and between layers, s.
    pub start: f64,
    pub period: f64,
    /// Layers due before `stop` (None: unbounded).
    pub last: Option<u64>,
    /// Layers emitted so far.
    pub emitted: u64,
    /// The scene's emitter, for `layers_by`.
    pub cfg: crate::scene::Emitter,
}

/// The emitters' and drains' state: what a checkpoint must restore (`words`).
#[derive(Clone, Debug, PartialEq)]
pub struct Flow {
    pub emitters: Vec<EmitterPlan>,
    pub drains: Vec<Drain>,
    /// Every emitter's layer offsets (world frame, m; w 0), concatenated.
    pub points: Vec<[f32; 4]>,
    /// The particle buffers' capacity.
    pub capacity: u32,
    /// The id the next emitted particle gets (one more than the largest used).
    pub next_id: u32,
    /// Emission has stopped because the buffers are full.
    pub full: bool,
    /// Lattice spacing, m, and gravity, m/s^2 (the layers' free flight).
    pub spacing: f32,
    pub gravity: [f64; 3],
}

/// What one frame end did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FlowReport {
    pub removed: u32,
    pub emitted: u32,
    /// This frame end is the one where emission stopped at the capacity.
    pub filled: bool,
}

impl Flow {
    /// The plan of a scene's emitters and drains (None without either), for `initial`
    /// particles with ids `0..initial` and buffers of `capacity`.
    pub fn from_scene(scene: &Scene, initial: u32, capacity: u32) -> Option<Flow> {
        if scene.emitter.is_empty() && scene.drain.is_empty() {
            return None;
        }
        let s = scene.spacing();
        let mut points = Vec::new();
        let mut emitters = Vec::new();
        for e in &scene.emitter {
            let pts = e.points(s);
            let first_point = points.len() as u32;
            points.extend(pts.iter().map(|p| [p[0], p[1], p[2], 0.0]));
            let (_, _, n) = crate::scene::emitter::frame(e.normal, e.tangent);
            emitters.push(EmitterPlan {
                center: e.center.map(f64::from),
                vel: n.map(|x| f64::from(x) * f64::from(e.speed)),
                first_point,
                points: pts.len() as u32,
                start: f64::from(e.start),
                period: e.period(s),
                last: e.stop.map(|stop| e.layers_by(f64::from(stop).next_down(), s)),
                emitted: 0,
                cfg: e.clone(),
            });
        }
        let g = scene.simulation.gravity;
        Some(Flow {
            emitters,
            drains: scene.drain.clone(),
            points,
            capacity,
            next_id: initial,
            full: false,
            spacing: s,
            gravity: g.map(f64::from),
        })
    }

    /// Most layers one frame end can add (sizes the layer buffer): every emitter's layers per
    /// frame of `frame_len` s, plus one.
    pub fn max_layers(&self, frame_len: f64) -> usize {
        self.emitters.iter().map(|e| (frame_len / e.period).floor() as usize + 2).sum::<usize>().max(1)
    }

    /// The layers due by time `t` (s) and not yet emitted, with slots from `n` (the live count)
    /// on and ids from `next_id` on; advances both. Stops, for good, at the first layer that
    /// does not fit the capacity.
    pub fn due(&mut self, t: f64, n: u32) -> (Vec<EmitLayer>, FlowReport) {
        let mut out = Vec::new();
        let mut rep = FlowReport::default();
        let mut slot = n;
        let s = self.spacing;
        for e in &mut self.emitters {
            if self.full {
                break;
            }
            let mut target = e.cfg.layers_by(t, s);
            if let Some(l) = e.last {
                target = target.min(l);
            }
            while e.emitted < target {
                if u64::from(slot) + u64::from(e.points) > u64::from(self.capacity) || u64::from(self.next_id) + u64::from(e.points) > u64::from(u32::MAX) {
                    self.full = true;
                    rep.filled = true;
                    break;
                }
                let tau = t - (e.start + e.emitted as f64 * e.period);
                let g = self.gravity;
                let origin: [f32; 3] = std::array::from_fn(|a| (e.center[a] + e.vel[a] * tau + 0.5 * g[a] * tau * tau) as f32);
                let vel: [f32; 3] = std::array::from_fn(|a| (e.vel[a] + g[a] * tau) as f32);
                out.push(EmitLayer {
                    origin: [origin[0], origin[1], origin[2], 0.0],
                    vel: [vel[0], vel[1], vel[2], 0.0],
                    slots: [slot, self.next_id, e.first_point, e.points],
                });
                slot += e.points;
                self.next_id += e.points;
                rep.emitted += e.points;
                e.emitted += 1;
            }
        }
        (out, rep)
    }

    /// The state a checkpoint keeps: next id, full, then each emitter's layers (two words each).
    pub fn words(&self, count: u32) -> Vec<u32> {
        let mut w = vec![count, self.next_id, self.full as u32];
        for e in &self.emitters {
            w.extend([e.emitted as u32, (e.emitted >> 32) as u32]);
        }
        w
    }

    /// Puts back `words`; returns the live count.
    pub fn restore(&mut self, w: &[u32]) -> Result<u32> {
        if w.len() != 3 + 2 * self.emitters.len() {
            return Err(crate::error::TidalError::Other(format!(
                "checkpoint: the `flow` section has {} words, this scene's {} emitters need {}",
                w.len(),
                self.emitters.len(),
                3 + 2 * self.emitters.len()
            )));
        }
        self.next_id = w[1];
        self.full = w[2] != 0;
        for (i, e) in self.emitters.iter_mut().enumerate() {
            e.emitted = u64::from(w[3 + 2 * i]) | (u64::from(w[4 + 2 * i]) << 32);
        }
        Ok(w[0])
    }

    /// The log lines: each emitter's rate, the capacity.
    pub fn describe(&self, initial: u32) -> String {
        let rates: Vec<String> = self
            .emitters
            .iter()
            .enumerate()
            .map(|(i, e)| format!("emitter[{i}] {} particles per layer, {:.0} particles/s", e.points, f64::from(e.points) / e.period))
            .collect();
        let mut line = format!(
            "particles: {} at the start, buffers for {} (simulation.max_particles)",
            crate::scene::fmt_count(u64::from(initial)),
            crate::scene::fmt_count(u64::from(self.capacity))
        );
        if !rates.is_empty() {
            line += &format!("; {}", rates.join(", "));
        }
        if !self.drains.is_empty() {
            line += &format!("; {} drain(s)", self.drains.len());
        }
        line
    }
}

/// The emitter stage's kernel and its layer buffer.
pub struct EmitterStage {
    kernel: Kernel,
    layers: wgpu::Buffer,
    max_layers: usize,
    points: wgpu::Buffer,
}

impl EmitterStage {
    pub fn new(ctx: &GpuContext, b: &Buffers, flow: &Flow, max_layers: usize) -> Result<EmitterStage> {
        let m = Module::load(ctx, "sim/emitter")?;
        let layers = storage_buffer(ctx, "tidal.emit_layers", (max_layers * std::mem::size_of::<EmitLayer>()) as u64);
        let points = storage_buffer(ctx, "tidal.emit_pts", (flow.points.len().max(1) * 16) as u64);
        if !flow.points.is_empty() {
            ctx.queue.write_buffer(&points, 0, bytemuck::cast_slice(&flow.points));
        }
        let own = Named(vec![("emit_layers", layers.as_entire_binding()), ("emit_pts", points.as_entire_binding())]);
        let kernel = Kernel::new(ctx, &m, "main", &Chain(&[&own, b]))?;
        Ok(EmitterStage { kernel, layers, max_layers, points })
    }

    /// Records the writing of `layers` as the timed pass `emitter` (the layer buffer grows if
    /// they do not fit).
    pub fn encode(&mut self, rec: &mut Recorder, b: &Buffers, layers: &[EmitLayer]) -> Result<()> {
        if layers.is_empty() {
            return Ok(());
        }
        let ctx = rec.ctx();
        if layers.len() > self.max_layers {
            self.max_layers = layers.len();
            self.layers = storage_buffer(ctx, "tidal.emit_layers", std::mem::size_of_val(layers) as u64);
            let own = Named(vec![("emit_layers", self.layers.as_entire_binding()), ("emit_pts", self.points.as_entire_binding())]);
            self.kernel.bind_group = self.kernel.bind(ctx, &Chain(&[&own, b]))?;
        }
        ctx.queue.write_buffer(&self.layers, 0, bytemuck::cast_slice(layers));
        let widest = layers.iter().map(|l| l.slots[3]).max().unwrap_or(0);
        let x = widest.div_ceil(crate::gpu::shader::WORKGROUP_SIZE).max(1);
        let k = &self.kernel;
        rec.pass(super::Stage::Emitter.name(), |pass| {
            pass.set_pipeline(&k.pipeline);
            pass.set_bind_group(0, &k.bind_group, &[]);
            pass.dispatch_workgroups(x, layers.len() as u32, 1);
        })
    }
}

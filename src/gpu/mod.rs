//! GPU plumbing shared by the simulation and the renderer: the context, shader loading,
//! compute kernels with fixed bind groups, readback and timestamp timing.

pub mod context;
pub mod readback;
pub mod shader;
pub mod timer;
pub mod types;

pub use context::GpuContext;

use crate::error::Result;

/// Workgroups for `n` threads of `wg` each, as a 2D grid so more than 65535 groups fit
/// (`thread_index` in params.wgsl undoes it).
pub fn dispatch_size(n: u32, wg: u32, max_per_dim: u32) -> (u32, u32) {
    let groups = n.div_ceil(wg).max(1);
    if groups <= max_per_dim {
        (groups, 1)
    } else {
        (max_per_dim, groups.div_ceil(max_per_dim))
    }
}

/// A storage buffer usable by compute, render (vertex pulling), copies and readback.
pub fn storage_buffer(ctx: &GpuContext, label: &str, size: u64) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

pub fn uniform_buffer(ctx: &GpuContext, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (bytes.len() as u64).max(16),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    ctx.queue.write_buffer(&buf, 0, bytes);
    buf
}

/// One compute entry point with its bind group, ready to dispatch.
pub struct Kernel {
    pub label: String,
    pub pipeline: wgpu::ComputePipeline,
    pub bind_group: wgpu::BindGroup,
    pub workgroup_size: u32,
}

impl Kernel {
    /// `bindings` lists (binding index, buffer) of group 0 for this entry point.
    pub fn new(
        ctx: &GpuContext,
        module: &wgpu::ShaderModule,
        label: &str,
        entry: &str,
        workgroup_size: u32,
        bindings: &[(u32, &wgpu::Buffer)],
    ) -> Result<Kernel> {
        let entries: Vec<_> = bindings
            .iter()
            .map(|(b, buf)| wgpu::BindGroupEntry { binding: *b, resource: buf.as_entire_binding() })
            .collect();
        Kernel::with_entries(ctx, module, label, entry, workgroup_size, &entries)
    }

    /// Like `new`, with any bind group entries (textures too).
    pub fn with_entries(
        ctx: &GpuContext,
        module: &wgpu::ShaderModule,
        label: &str,
        entry: &str,
        workgroup_size: u32,
        entries: &[wgpu::BindGroupEntry<'_>],
    ) -> Result<Kernel> {
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout: None,
            module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
        let layout = pipeline.get_bind_group_layout(0);
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some(label), layout: &layout, entries });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(crate::error::TidalError::Shader { name: label.to_string(), msg: e.to_string() });
        }
        Ok(Kernel { label: label.to_string(), pipeline, bind_group, workgroup_size })
    }

    /// Records a dispatch covering `n` threads.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, n: u32, max_per_dim: u32) {
        let (x, y) = dispatch_size(n, self.workgroup_size, max_per_dim);
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }
}

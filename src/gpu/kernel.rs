//! Compute kernels whose bindings are declared once, in the WGSL. A `Module` is an expanded
//! shader, parsed and validated by naga; for an entry point, naga's analysis says which bound
//! globals it uses, with their names, binding numbers and types. A `Kernel` builds its bind
//! group layout from that and fills its bind groups by name from `Resources` (for the
//! simulation, the `Buffers` fields, whose names equal the WGSL variables'), so no binding
//! number is written in Rust. Its workgroup size is read from the entry point too.

use crate::error::{Result, TidalError};
use crate::gpu::{shader, GpuContext};

/// A validation error scope around pipeline and bind group creation; `finish` turns what it
/// caught into an error naming `what`. Dropped unfinished (an early return), it pops silently.
pub struct ErrorScope {
    guard: wgpu::ErrorScopeGuard,
    what: String,
}

impl ErrorScope {
    pub fn validation(ctx: &GpuContext, what: &str) -> ErrorScope {
        ErrorScope { guard: ctx.device.push_error_scope(wgpu::ErrorFilter::Validation), what: what.to_string() }
    }

    pub fn finish(self) -> Result<()> {
        match pollster::block_on(self.guard.pop()) {
            Some(e) => Err(TidalError::Shader { name: self.what, msg: e.to_string() }),
            None => Ok(()),
        }
    }
}

/// Named GPU resources a kernel's bindings are looked up in.
pub trait Resources {
    fn resource(&self, name: &str) -> Option<wgpu::BindingResource<'_>>;
}

/// An explicit list of (WGSL name, resource).
pub struct Named<'a>(pub Vec<(&'a str, wgpu::BindingResource<'a>)>);

impl Resources for Named<'_> {
    fn resource(&self, name: &str) -> Option<wgpu::BindingResource<'_>> {
        self.0.iter().find(|(n, _)| *n == name).map(|(_, r)| r.clone())
    }
}

/// Several resource sets, looked up in turn; the first that has the name wins.
pub struct Chain<'a>(pub &'a [&'a dyn Resources]);

impl Resources for Chain<'_> {
    fn resource(&self, name: &str) -> Option<wgpu::BindingResource<'_>> {
        self.0.iter().find_map(|r| r.resource(name))
    }
}

/// One bound global of an entry point, as the WGSL declares it.
#[derive(Clone, Debug)]
pub struct Binding {
    pub name: String,
    pub binding: u32,
    pub ty: wgpu::BindingType,
}

/// An expanded shader: the wgpu module and naga's view of it.
pub struct Module {
    pub path: String,
    pub module: wgpu::ShaderModule,
    ir: naga::Module,
    info: naga::valid::ModuleInfo,
}

fn shader_err(path: &str, msg: impl Into<String>) -> TidalError {
    TidalError::Shader { name: path.to_string(), msg: msg.into() }
}

/// Parses and validates WGSL with naga (also used by the tests).
pub fn parse(path: &str, src: &str) -> Result<(naga::Module, naga::valid::ModuleInfo)> {
    let ir = naga::front::wgsl::parse_str(src).map_err(|e| shader_err(path, e.emit_to_string(src)))?;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&ir)
        .map_err(|e| shader_err(path, format!("{e:?}")))?;
    Ok((ir, info))
}

fn storage_format(path: &str, name: &str, f: naga::StorageFormat) -> Result<wgpu::TextureFormat> {
    use naga::StorageFormat as S;
    use wgpu::TextureFormat as T;
    Ok(match f {
        S::R32Float => T::R32Float,
        S::R32Uint => T::R32Uint,
        S::Rgba16Float => T::Rgba16Float,
        S::Rgba8Unorm => T::Rgba8Unorm,
        S::Rgba32Float => T::Rgba32Float,
        other => return Err(shader_err(path, format!("`{name}`: storage format {other:?} is not supported by the kernel builder"))),
    })
}

fn binding_type(path: &str, ir: &naga::Module, g: &naga::GlobalVariable) -> Result<wgpu::BindingType> {
    let name = g.name.as_deref().unwrap_or("?");
    Ok(match g.space {
        naga::AddressSpace::Uniform => {
            wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None }
        }
        naga::AddressSpace::Storage { access } => wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: !access.contains(naga::StorageAccess::STORE) },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        naga::AddressSpace::Handle => match &ir.types[g.ty].inner {
            naga::TypeInner::Image { dim: naga::ImageDimension::D2, arrayed: false, class } => match *class {
                naga::ImageClass::Sampled { kind: naga::ScalarKind::Float, multi } => wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: multi,
                },
                naga::ImageClass::Storage { format, access } => wgpu::BindingType::StorageTexture {
                    access: if access.contains(naga::StorageAccess::LOAD) {
                        if access.contains(naga::StorageAccess::STORE) {
                            wgpu::StorageTextureAccess::ReadWrite
                        } else {
                            wgpu::StorageTextureAccess::ReadOnly
                        }
                    } else {
                        wgpu::StorageTextureAccess::WriteOnly
                    },
                    format: storage_format(path, name, format)?,
                    view_dimension: wgpu::TextureViewDimension::D2,
                },
                _ => return Err(shader_err(path, format!("`{name}`: image class not supported by the kernel builder"))),
            },
            _ => return Err(shader_err(path, format!("`{name}`: only 2D textures are supported by the kernel builder"))),
        },
        other => return Err(shader_err(path, format!("`{name}`: address space {other:?} cannot be bound"))),
    })
}

impl Module {
    /// Expands `path` (see `shader::expand`) with this context's workgroup size and creates it.
    pub fn load(ctx: &GpuContext, path: &str) -> Result<Module> {
        let src = shader::expand(path, shader::module_workgroup_size(path, ctx.workgroup_size))?;
        let (ir, info) = parse(path, &src)?;
        let scope = ErrorScope::validation(ctx, path);
        let module = ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&format!("tidal.{path}")),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        scope.finish()?;
        Ok(Module { path: path.to_string(), module, ir, info })
    }

    /// The bound globals entry point `entry` uses (group 0), by binding number, and its
    /// workgroup size.
    pub fn entry(&self, entry: &str) -> Result<(Vec<Binding>, [u32; 3])> {
        let (index, ep) = self.ir.entry_points.iter().enumerate().find(|(_, e)| e.name == entry).ok_or_else(|| {
            shader_err(&self.path, format!("no entry point `{entry}`"))
        })?;
        let uses = self.info.get_entry_point(index);
        let mut out = Vec::new();
        for (h, g) in self.ir.global_variables.iter() {
            let Some(rb) = &g.binding else { continue };
            if uses[h].is_empty() {
                continue;
            }
            if rb.group != 0 {
                return Err(shader_err(&self.path, format!("`{}` is in group {}; kernels bind group 0 only", g.name.as_deref().unwrap_or("?"), rb.group)));
            }
            let name = g.name.clone().ok_or_else(|| shader_err(&self.path, format!("binding {} has no name", rb.binding)))?;
            out.push(Binding { ty: binding_type(&self.path, &self.ir, g)?, name, binding: rb.binding });
        }
        out.sort_by_key(|b| b.binding);
        Ok((out, ep.workgroup_size))
    }
}

/// One compute entry point: pipeline, its layout, and the bind group built with it.
pub struct Kernel {
    pub label: String,
    pub pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    bindings: Vec<Binding>,
    /// The bind group from the resources given to `new`.
    pub bind_group: wgpu::BindGroup,
    workgroup: [u32; 3],
    max_dim: u32,
}

impl Kernel {
    /// Entry point `entry` of `module`, its bindings filled by name from `res`.
    pub fn new(ctx: &GpuContext, module: &Module, entry: &str, res: &dyn Resources) -> Result<Kernel> {
        let label = format!("tidal.{}.{entry}", module.path);
        let (bindings, workgroup) = module.entry(entry)?;
        let scope = ErrorScope::validation(ctx, &label);
        let entries: Vec<wgpu::BindGroupLayoutEntry> = bindings
            .iter()
            .map(|b| wgpu::BindGroupLayoutEntry { binding: b.binding, visibility: wgpu::ShaderStages::COMPUTE, ty: b.ty, count: None })
            .collect();
        let layout = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(&label), entries: &entries });
        let pipeline_layout = ctx.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(&label),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&label),
            layout: Some(&pipeline_layout),
            module: &module.module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
        scope.finish()?;
        let bind_group = make_bind_group(ctx, &label, &layout, &bindings, res)?;
        Ok(Kernel { label, pipeline, layout, bindings, bind_group, workgroup, max_dim: ctx.limits.max_compute_workgroups_per_dimension })
    }

    /// Another bind group for this kernel (e.g. the other side of a ping-pong pair).
    pub fn bind(&self, ctx: &GpuContext, res: &dyn Resources) -> Result<wgpu::BindGroup> {
        make_bind_group(ctx, &self.label, &self.layout, &self.bindings, res)
    }

    /// The names this kernel binds, in binding order.
    pub fn binding_names(&self) -> Vec<&str> {
        self.bindings.iter().map(|b| b.name.as_str()).collect()
    }

    /// Records a dispatch of `n` threads of a 1D kernel, as a 2D grid of workgroups when more
    /// than the per-dimension limit are needed (`thread_index` in common/thread.wgsl undoes it).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, n: u32) {
        self.dispatch_with(pass, &self.bind_group, n);
    }

    pub fn dispatch_with(&self, pass: &mut wgpu::ComputePass<'_>, bind_group: &wgpu::BindGroup, n: u32) {
        let (x, y) = super::dispatch_size(n, self.workgroup[0], self.max_dim);
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }

    /// The workgroup counts `dispatch` uses for `n` threads, as indirect arguments (x, y, 1).
    pub fn args(&self, n: u32) -> [u32; 3] {
        let (x, y) = super::dispatch_size(n, self.workgroup[0], self.max_dim);
        [x, y, 1]
    }

    /// Records a dispatch whose workgroup counts a GPU stage wrote into `args` at `offset`
    /// (three u32: x, y, z; `dispatch_size`'s 2D shape for 1D work, or 0 to skip). Loops that
    /// the GPU ends itself (solver iterations, substeps up to the frame's end) use it, so the
    /// host never waits on a decision.
    pub fn dispatch_indirect(&self, pass: &mut wgpu::ComputePass<'_>, args: &wgpu::Buffer, offset: u64) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.dispatch_workgroups_indirect(args, offset);
    }

    /// Records a dispatch of a 2D kernel (one thread per pixel) over a `size` image.
    pub fn dispatch_pixels(&self, pass: &mut wgpu::ComputePass<'_>, size: (u32, u32)) {
        self.dispatch_pixels_with(pass, &self.bind_group, size);
    }

    pub fn dispatch_pixels_with(&self, pass: &mut wgpu::ComputePass<'_>, bind_group: &wgpu::BindGroup, size: (u32, u32)) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.dispatch_workgroups(size.0.div_ceil(self.workgroup[0]), size.1.div_ceil(self.workgroup[1].max(1)), 1);
    }
}

fn make_bind_group(
    ctx: &GpuContext,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    bindings: &[Binding],
    res: &dyn Resources,
) -> Result<wgpu::BindGroup> {
    let mut entries = Vec::with_capacity(bindings.len());
    for b in bindings {
        let resource = res
            .resource(&b.name)
            .ok_or_else(|| shader_err(label, format!("binding {} `{}` has no resource of that name", b.binding, b.name)))?;
        entries.push(wgpu::BindGroupEntry { binding: b.binding, resource });
    }
    let scope = ErrorScope::validation(ctx, label);
    let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some(label), layout, entries: &entries });
    scope.finish()?;
    Ok(bg)
}

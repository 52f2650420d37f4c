//! Plain-old-data twins of the WGSL structs. Each is declared with `gpu_struct!`, which also
//! records its fields' names, offsets and sizes, so `tests/shaders.rs` checks every member
//! against naga's layout of the WGSL twin named on it, not only the size.

use bytemuck::{Pod, Zeroable};

/// Number of samples in the wall-boundary table (see `crate::cpu::kernel::wall_table`).
pub const WALL_TABLE_LEN: usize = 64;

/// A Rust struct shared with WGSL.
pub trait GpuStruct: Pod {
    /// The WGSL struct's name.
    const WGSL_NAME: &'static str;
    /// A shader file (under `shaders/`) that declares it.
    const WGSL_FILE: &'static str;
    /// (name, byte offset, byte size) of every field, in order.
    fn fields() -> Vec<(&'static str, usize, usize)>;
}

macro_rules! gpu_struct {
    (
        $(#[$m:meta])*
        pub struct $name:ident : $wgsl:literal in $file:literal {
            $( $(#[$fm:meta])* pub $f:ident : $t:ty, )*
        }
    ) => {
        $(#[$m])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
        pub struct $name { $( $(#[$fm])* pub $f: $t, )* }

        impl GpuStruct for $name {
            const WGSL_NAME: &'static str = $wgsl;
            const WGSL_FILE: &'static str = $file;
            fn fields() -> Vec<(&'static str, usize, usize)> {
                vec![$( (stringify!($f), std::mem::offset_of!($name, $f), std::mem::size_of::<$t>()) ),*]
            }
        }
    };
}

gpu_struct! {
    /// Simulation constants for one run.
    pub struct SimParams: "Params" in "common/params" {
        /// Minimum corner of the domain and of the grid, metres (w unused).
        pub domain_min: [f32; 4],
        /// Maximum corner of the domain, metres (w unused).
        pub domain_max: [f32; 4],
        /// Gravity, m/s^2 (w unused).
        pub gravity: [f32; 4],
        /// Grid cells along x, y, z, and their product.
        pub grid_dims: [u32; 4],
        /// Smoothing radius h = cell edge, metres.
        pub h: f32,
        /// Mass of every particle, kg.
        pub mass: f32,
        /// Rest density rho0, kg/m^3.
        pub rest_density: f32,
        /// Equation-of-state stiffness k = c^2, m^2/s^2 (p = k (rho - rho0), clamped at 0).
        pub stiffness: f32,
        /// Kinematic viscosity nu, m^2/s.
        pub viscosity: f32,
        /// Surface-tension constant K of eq. (5), m/s^2.
        pub surface_tension: f32,
        /// Time step of one substep, s.
        pub dt: f32,
        /// Number of particles.
        pub num_particles: u32,
        /// |n_i| above which a particle is a surface particle (n is dimensionless, eq. 4 times h^2).
        pub surface_threshold: f32,
        /// Fraction of normal velocity kept (and reversed) when a particle hits a wall, 0..1.
        pub restitution: f32,
        /// poly6 normalisation 315 / (64 pi h^9).
        pub poly6: f32,
        /// spiky gradient normalisation 45 / (pi h^6).
        pub spiky_grad: f32,
        /// viscosity Laplacian normalisation 45 / (pi h^6).
        pub visc_lap: f32,
        /// 1 if walls contribute to density, pressure and normals (boundary model), else 0.
        pub walls: u32,
        /// Grid cell edge, m: h (the paper's eq. 3) or h / 2.
        pub cell_size: f32,
        /// Cells searched on each side of a particle's cell: ceil(h / cell_size), 1 or 2.
        pub cell_reach: u32,
        /// Lattice spacing s of the fluid blocks, m: the layer spacing of the wall model
        /// (`cpu::kernel::wall_table`); 0 gives the continuum walls.
        pub spacing: f32,
        /// Monaghan's artificial viscosity coefficient alpha c h, m^2/s (0 = off).
        pub artificial_viscosity: f32,
        /// Oscillating tank (`domain.motion`): the phase of its motion at the start of the
        /// frame, rad (written per frame; 0 without motion).
        pub tank_phase: f32,
        /// DFSPH: relaxation omega of both solves' Jacobi update (`cpu::dfsph::pressure::relaxation`;
        /// 0.5 at `h <= 2 s`).
        pub jacobi_omega: f32,
        /// The solver: `SOLVER_WCSPH` (0) or `SOLVER_DFSPH` (1).
        pub solver: u32,
        /// DFSPH surface tension: `ST_NONE` (0) or `ST_AKINCI` (2) (WCSPH uses `surface_tension` of eq. 5).
        pub st_model: u32,
        /// DFSPH: OR of `sim::boundary::FACE_BITS` of the walls whose boundary particles enter the viscosity (no-slip).
        pub no_slip: u32,
        /// DFSPH: number of boundary particles.
        pub num_boundary: u32,
        /// Cubic spline normalisations k = 8 / (pi h^3) and l = 48 / (pi h^3), 1/m^3.
        pub cubic_k: f32,
        pub cubic_l: f32,
        /// DFSPH: average density error at which the constant-density solve stops (dimensionless).
        pub max_density_error: f32,
        /// DFSPH: average density change per substep at which the divergence solve stops (dimensionless).
        pub max_divergence_error: f32,
        /// DFSPH: iteration bounds of each solve.
        pub min_iterations: u32,
        pub max_iterations: u32,
        /// DFSPH: fewest neighbours (fluid and boundary, self excluded) of a particle whose
        /// divergence the divergence solve corrects (fewer: a free-surface particle, left alone).
        pub div_neighbours: u32,
        /// DFSPH: XSPH velocity smoothing epsilon per substep (dimensionless, 0 = off).
        pub xsph: f32,
        /// Oscillating tank: xyz the peak inertial acceleration `A omega^2 axis` (m/s^2), w the
        /// angular frequency omega (rad/s); the fluid's body acceleration is gravity plus
        /// xyz sin(tank_phase + omega t), t the time into the frame. Zero without motion.
        pub tank_accel: [f32; 4],
        /// DFSPH: the domain walls' boundary pressure, `cpu::dfsph::WALL_MIRRORED` (0) or
        /// `WALL_ADAMI` (1).
        pub wall_pressure: u32,
        pub _pad_w0: u32,
        pub _pad_w1: u32,
        pub _pad_w2: u32,
    }
}
const _: () = assert!(std::mem::size_of::<SimParams>() == 224);

/// `SimParams::solver` of the paper's WCSPH step.
pub const SOLVER_WCSPH: u32 = 0;
/// `SimParams::solver` of DFSPH.
pub const SOLVER_DFSPH: u32 = 1;
/// `SimParams::st_model`: no surface tension.
pub const ST_NONE: u32 = 0;
/// `SimParams::st_model`: the paper's eq. (5) (WCSPH).
pub const ST_PAPER: u32 = 1;
/// `SimParams::st_model`: Akinci et al. 2013 (DFSPH).
pub const ST_AKINCI: u32 = 2;

gpu_struct! {
    /// The substep controller's state, written on the GPU by sim/timestep and read by every
    /// stage through `time_step()` (docs/physics.md, "Time step").
    pub struct StepState: "StepState" in "common/params" {
        /// Time step of the current substep, s.
        pub dt: f32,
        /// Simulated time within the frame after the current substep, s (0 at the frame's start).
        pub t_frame: f32,
        /// Substeps taken in this frame.
        pub substeps: u32,
        /// 1 once the frame's end time is reached: the frame's remaining substeps are skipped.
        pub done: u32,
        /// Smallest, largest and last step the controller chose this frame, s (before the last
        /// substep is shortened to end the frame).
        pub dt_lo: f32,
        pub dt_hi: f32,
        pub dt_last: f32,
        /// Largest particle speed at the start of the last substep, m/s.
        pub v_max: f32,
        /// Largest acceleration of the previous substep, or |gravity| if larger, m/s^2.
        pub a_max: f32,
        pub _pad0: u32,
        pub _pad1: u32,
        pub _pad2: u32,
    }
}
const _: () = assert!(std::mem::size_of::<StepState>() == 48);

gpu_struct! {
    /// What the substep controller (sim/timestep) needs: the frame's length and the bounds.
    pub struct StepCfg: "StepCfg" in "sim/timestep" {
        /// 1: dt from the particles' speeds and accelerations; 0: `substeps` steps of `dt_fixed`.
        pub adaptive: u32,
        /// Fixed plan: substeps per frame.
        pub substeps: u32,
        /// Fixed plan: the step, s (1 / fps / substeps).
        pub dt_fixed: f32,
        /// 1 / fps, s.
        pub frame_len: f32,
        /// Courant number of dt = cfl spacing / v_max.
        pub cfl: f32,
        /// Lower and upper bounds of the adaptive step, s; `dt_cap` also holds the state-free
        /// bounds (sound speed for WCSPH, viscosity).
        pub dt_min: f32,
        pub dt_cap: f32,
        /// Lattice spacing (the CFL length), m.
        pub spacing: f32,
        /// Smoothing radius (the force condition's length), m.
        pub h: f32,
        /// |gravity|, m/s^2 (the force condition's floor).
        pub gravity: f32,
        /// u32 words of indirect dispatch arguments the controller writes.
        pub num_args: u32,
        pub _pad0: u32,
    }
}
const _: () = assert!(std::mem::size_of::<StepCfg>() == 48);

gpu_struct! {
    /// One level of the sort's prefix sum: its element count.
    pub struct ScanLevel: "ScanLevel" in "sim/scan" {
        pub n: u32,
        pub _pad0: u32,
        pub _pad1: u32,
        pub _pad2: u32,
    }
}
const _: () = assert!(std::mem::size_of::<ScanLevel>() == 16);

gpu_struct! {
    /// The camera and image of one frame, shared by every render pass.
    pub struct CameraUniform: "Camera" in "common/camera" {
        /// View to clip transform (column-major, right-handed, depth 0..1).
        pub proj: [[f32; 4]; 4],
        /// World to view transform.
        pub view: [[f32; 4]; 4],
        /// View to world transform.
        pub inv_view: [[f32; 4]; 4],
        /// Camera position, m (w unused).
        pub eye: [f32; 4],
        /// Direction towards the light, world space (w unused).
        pub light_dir: [f32; 4],
        /// Image width and height, pixels.
        pub size: [f32; 2],
        /// tan(fov_y / 2).
        pub tan_half: f32,
        /// Width / height.
        pub aspect: f32,
        /// Near clip distance, m.
        pub near: f32,
        /// Sphere radius of a particle, m.
        pub radius: f32,
        /// Particles the splat kernels read from the position buffer.
        pub num_particles: u32,
        pub _pad0: u32,
    }
}
const _: () = assert!(std::mem::size_of::<CameraUniform>() == 256);

gpu_struct! {
    /// Colouring of the sphere passes.
    pub struct SphereUniform: "Spheres" in "render/spheres" {
        /// Background colour, linear RGB (w unused).
        pub background: [f32; 4],
        /// Colour mode: 0 = normals (eq. 6), 1 = surface classes (Figure 7), 2 = signed normals.
        pub mode: u32,
        pub _pad0: u32,
        pub _pad1: u32,
        pub _pad2: u32,
    }
}
const _: () = assert!(std::mem::size_of::<SphereUniform>() == 32);

gpu_struct! {
    /// Sizes and look of the screen-space fluid passes (the camera is in `CameraUniform`).
    pub struct FluidUniform: "Fluid" in "common/fluid" {
        /// Domain corners, m (w unused).
        pub domain_min: [f32; 4],
        pub domain_max: [f32; 4],
        /// Beer-Lambert coefficients times strength, 1/m (w unused).
        pub absorption: [f32; 4],
        /// Factor on each splat's chord so a filled lattice sums to the fluid thickness.
        pub thickness_scale: f32,
        /// Depth range of the filters and silhouette threshold, m.
        pub depth_range: f32,
        /// Largest filter radius, pixels.
        pub max_filter_px: f32,
        /// Filter radius / projected particle radius.
        pub filter_scale: f32,
        /// Dimensionless curvature-flow step.
        pub curvature_dt: f32,
        /// Linear depths mapped to black and white by the depth debug views, m.
        pub view_lo: f32,
        pub view_hi: f32,
        /// Thickness mapped to white by the thickness debug view, m.
        pub thick_ref: f32,
        /// Thickness blur radius, pixels.
        pub blur_px: f32,
        /// What shade.wgsl writes: 0 fluid, 1 depth, 2 thickness, 3 smoothed depth, 4 normals.
        pub mode: u32,
        pub _pad0: u32,
        pub _pad1: u32,
    }
}
const _: () = assert!(std::mem::size_of::<FluidUniform>() == 96);

gpu_struct! {
    /// DFSPH's solver statistics, accumulated on the GPU by the solves' `check` kernels since
    /// the frame opened (`common/dfsph_solve.wgsl`) and read back with the frame.
    pub struct DfsphStats: "DfsphStats" in "sim/pressure" {
        /// Substeps whose solves ran.
        pub substeps: u32,
        /// Iterations of the constant-density solve, summed and largest.
        pub pressure_iterations: u32,
        pub pressure_max: u32,
        /// Iterations of the divergence-free solve, summed and largest.
        pub divergence_iterations: u32,
        pub divergence_max: u32,
        /// The last solves' final average errors (dimensionless).
        pub density_error: f32,
        pub divergence_error: f32,
        pub _pad0: u32,
    }
}
const _: () = assert!(std::mem::size_of::<DfsphStats>() == 32);

gpu_struct! {
    /// One obstacle for the projection in integrate (`sim::obstacle::Solids`), moved by sim/motion and sim/rigid.
    pub struct SolidGpu: "Solid" in "common/solid" {
        /// Rows of the world-to-local rotation (w unused): `p_k = m_k . (x - trans)`.
        pub m0: [f32; 4],
        pub m1: [f32; 4],
        pub m2: [f32; 4],
        /// Local origin in the world, m (w unused).
        pub trans: [f32; 4],
        /// Box: half edges, m; sphere: radius; cylinder: radius, half height; grid: node spacing, band (m).
        pub dims: [f32; 4],
        /// Grid: world position of node (0, 0, 0), m (w unused).
        pub grid_origin: [f32; 4],
        /// Grid: nodes along x, y, z, and the first value's index in `solid_sdf`.
        pub grid: [u32; 4],
        /// `sim::obstacle::KIND_*`.
        pub kind: u32,
        /// 1 for a moving obstacle (`sim::motion`): a particle pushed out of it takes its velocity.
        pub moving: u32,
        pub _pad1: u32,
        pub _pad2: u32,
        /// A moving obstacle's velocity at `trans` (m/s) and angular velocity (rad/s, world), w unused.
        pub vel: [f32; 4],
        pub omega: [f32; 4],
    }
}
const _: () = assert!(std::mem::size_of::<SolidGpu>() == 160);

gpu_struct! {
    /// One moving obstacle (`sim::motion`, shaders/common/bodies.wgsl): its pose at the substep's
    /// start and velocities over it, its kinematic motion or its rigid-body constants.
    pub struct BodyGpu: "Body" in "common/bodies" {
        /// Position of the local origin, m (the centre of mass of a dynamic body); w unused.
        pub x: [f32; 4],
        /// Orientation, unit quaternion (x, y, z, w).
        pub q: [f32; 4],
        /// Linear velocity (m/s) and angular velocity (rad/s, world), w unused.
        pub v: [f32; 4],
        pub w: [f32; 4],
        /// Rest pose: translation (m) and orientation (the sine motion oscillates about it).
        pub x0: [f32; 4],
        pub q0: [f32; 4],
        /// Sine motion: amplitude times the unit axis (m; a hinge's: rad), w the angular frequency (rad/s).
        pub sine: [f32; 4],
        /// x: the frame's start time (s); y: the sine's phase at the frame's start (rad); zw unused.
        pub clock: [f32; 4],
        /// Dynamic: 1 / mass (1/kg), and the inverse principal moments of inertia in the local frame (1/(kg m^2)).
        pub inv_mass: [f32; 4],
        /// Dynamic: box half extents (m) or sphere/cylinder (radius, half height, radius); w unused.
        pub half: [f32; 4],
        /// Hinge motion: a point of the hinge line (m); w unused.
        pub pivot: [f32; 4],
        /// `MODE_*` (sim::motion), first keyframe, keyframe count, solid index.
        pub info: [u32; 4],
        /// The body's boundary particles `[start, end)` in the unsorted boundary list; the shape kind; unused.
        pub range: [u32; 4],
    }
}
const _: () = assert!(std::mem::size_of::<BodyGpu>() == 208);

gpu_struct! {
    /// One keyframe of a moving obstacle, and the segment to the next (`sim::motion`).
    pub struct BodyKeyGpu: "BodyKey" in "common/bodies" {
        /// x: time (s); y: 1 / (next key's time - time) (1/s, 0 on the last key); zw unused.
        pub t: [f32; 4],
        /// Translation, m.
        pub x: [f32; 4],
        /// Orientation, unit quaternion.
        pub q: [f32; 4],
        /// The rotation to the next key as a world axis times its angle (rad): q_next = rot(seg) q.
        pub seg: [f32; 4],
    }
}
const _: () = assert!(std::mem::size_of::<BodyKeyGpu>() == 64);

gpu_struct! {
    /// The moving bodies' settings (`sim::motion`): counts and the rigid-body contact constants.
    pub struct BodyCfg: "BodyCfg" in "common/bodies" {
        /// Bodies, boundary particles, and whether any body is dynamic.
        pub num_bodies: u32,
        pub num_boundary: u32,
        pub dynamic: u32,
        pub _pad0: u32,
        /// Contact with the domain walls: restitution and Coulomb friction coefficient; unused.
        pub restitution: f32,
        pub friction: f32,
        pub _pad1: f32,
        pub _pad2: f32,
    }
}
const _: () = assert!(std::mem::size_of::<BodyCfg>() == 32);

/// Layout facts of one shared struct, for the layout test.
#[derive(Clone, Debug)]
pub struct StructLayout {
    pub rust: &'static str,
    pub wgsl: &'static str,
    /// A shader file that declares the WGSL twin.
    pub file: &'static str,
    /// (name, byte offset, byte size) of every field.
    pub fields: Vec<(&'static str, usize, usize)>,
    pub size: usize,
}

fn layout_of<T: GpuStruct>(rust: &'static str) -> StructLayout {
    StructLayout { rust, wgsl: T::WGSL_NAME, file: T::WGSL_FILE, fields: T::fields(), size: std::mem::size_of::<T>() }
}

/// Every struct shared with WGSL.
pub fn all_structs() -> Vec<StructLayout> {
    vec![
        layout_of::<SimParams>("SimParams"),
        layout_of::<ScanLevel>("ScanLevel"),
        layout_of::<StepState>("StepState"),
        layout_of::<StepCfg>("StepCfg"),
        layout_of::<CameraUniform>("CameraUniform"),
        layout_of::<SphereUniform>("SphereUniform"),
        layout_of::<FluidUniform>("FluidUniform"),
        layout_of::<DfsphStats>("DfsphStats"),
        layout_of::<SolidGpu>("SolidGpu"),
        layout_of::<BodyGpu>("BodyGpu"),
        layout_of::<BodyKeyGpu>("BodyKeyGpu"),
        layout_of::<BodyCfg>("BodyCfg"),
    ]
}

//! Static obstacles (`[[obstacle]]`) as solids: signed distances, boundary sampling, the
//! position projection that keeps fluid out, and the triangles the renderer draws.
//!
//! A `Solid` is a box, sphere or cylinder in its local frame (the scene's scale folded into its
//! dimensions, so local distances are world distances) placed by a rotation and translation,
//! or a closed triangle mesh already in world coordinates (scale, rotation and translation
//! applied to its vertices). Its signed distance is negative inside: analytic for the three
//! primitives; for a mesh, a signed-distance grid on the fluid's global lattice (exact distance
//! to the nearest triangle within a band of `h + 2 s`, clamped beyond; signed by the nearest face's
//! normal where the nearest point lies inside a face, else by the generalized winding number of
//! Jacobson et al. 2013; deterministic: every node's loops run in triangle order), trilinearly
//! interpolated between nodes.
//!
//! Boundary particles (`sample`): the global lattice `domain.min + (i + 1/2) s` continued
//! through the solid, the points inside it (`d <= 0`) within the support radius h of its
//! surface (`d > -h`) and inside the domain box (beyond it the walls' own particles are), each
//! with the fluid's mass, exactly as the walls (`sim::boundary`). A point already inside an
//! earlier obstacle is not sampled again.
//!
//! The projection (`cpu::integrate::project_solids`, `shaders/common/solids.wgsl`): after each
//! integration a particle inside a solid is moved along the distance gradient to its surface
//! and its velocity's inward normal part is reflected with `simulation.restitution`, like the
//! domain walls' clamp. The pressure of the boundary particles keeps the fluid out in the first
//! place; the projection only catches a particle a fast step carried through them.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{Mat3, Vec3};
use rayon::prelude::*;

use crate::gpu::types::SolidGpu;
use crate::scene::obstacle::{Obstacle, ObstacleShape};
use crate::scene::Slip;

/// Face bits of the obstacles' boundary particles (after the domain's six, `boundary::FACE_BITS`):
/// no-slip obstacles (in `SimParams::no_slip` when any exists) and free-slip ones.
pub const OBSTACLE_NO_SLIP_BIT: u32 = 64;
pub const OBSTACLE_FREE_SLIP_BIT: u32 = 128;

/// `SolidGpu::kind` values (the shaders' prelude declares them as `KIND_*`, `gpu::shader`).
pub const KIND_NONE: u32 = 0;
pub const KIND_BOX: u32 = 1;
pub const KIND_SPHERE: u32 = 2;
pub const KIND_CYLINDER: u32 = 3;
pub const KIND_GRID: u32 = 4;

/// Meshes built into the binary for the built-in scenes, by their path relative to `scenes/`.
const BUILTIN_MESHES: &[(&str, &[u8])] = &[("meshes/bunny.obj", include_bytes!("../../scenes/meshes/bunny.obj"))];

/// A failed check of an obstacle: the key (`mesh`, `scale`, ...) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct SolidError {
    pub field: &'static str,
    pub msg: String,
}

pub(crate) fn mesh_err(msg: String) -> SolidError {
    SolidError { field: "mesh", msg }
}

/// A closed, consistently oriented triangle mesh in world coordinates, m.
#[derive(Clone, Debug, PartialEq)]
pub struct TriMesh {
    pub verts: Vec<Vec3>,
    pub tris: Vec<[u32; 3]>,
}

/// What a solid is, in its local frame (m).
#[derive(Clone, Debug, PartialEq)]
pub enum SolidKind {
    /// Half edge lengths.
    Box { half: Vec3 },
    Sphere { radius: f32 },
    /// Radius and half height, along local y.
    Cylinder { radius: f32, half_height: f32 },
    /// World-space triangles (the local frame is the world's).
    Mesh(Arc<TriMesh>),
}

/// One obstacle as a solid.
#[derive(Clone, Debug, PartialEq)]
pub struct Solid {
    /// Its `obstacle[i]` index.
    pub index: usize,
    pub kind: SolidKind,
    /// Local to world rotation and translation (m).
    pub rot: Mat3,
    pub trans: Vec3,
    pub slip: Slip,
    /// It moves (kinematic or dynamic, `Obstacle::moves`): its boundary particles are sampled on
    /// a lattice of its own frame (`Obstacles::candidates`), and a mesh's vertices, triangles and
    /// distance grid are local, placed by `rot` and `trans` (a static mesh's are in world space
    /// with the identity pose).
    pub moves: bool,
}

/// Reads an OBJ (tobj; faces triangulated) from `bytes`; `name` is used in messages.
pub fn load_obj(name: &str, bytes: &[u8]) -> Result<TriMesh, SolidError> {
    let opts = tobj::LoadOptions { triangulate: true, single_index: false, ignore_points: true, ignore_lines: true };
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _) = tobj::load_obj_buf(&mut reader, &opts, |_| Ok(Default::default()))
        .map_err(|e| mesh_err(format!("{name}: not a readable OBJ file: {e}")))?;
    let mut verts = Vec::new();
    let mut tris = Vec::new();
    for m in &models {
        let base = verts.len() as u32;
        let p = &m.mesh.positions;
        verts.extend(p.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        for t in m.mesh.indices.chunks_exact(3) {
            tris.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    finish_mesh(name, TriMesh { verts, tris })
}

/// Checks a mesh read from a file (`check_mesh`) and turns an inside-out one (negative signed
/// volume) the right way out.
pub(crate) fn finish_mesh(name: &str, mut mesh: TriMesh) -> Result<TriMesh, SolidError> {
    check_mesh(name, &mesh)?;
    if signed_volume(&mesh) < 0.0 {
        for t in &mut mesh.tris {
            t.swap(1, 2);
        }
    }
    Ok(mesh)
}

/// A mesh must have triangles, finite vertices, a non-zero area and be closed and consistently
/// oriented (every edge shared by exactly one triangle in each direction, after merging
/// vertices at the same position), so that inside and outside are defined.
pub fn check_mesh(name: &str, m: &TriMesh) -> Result<(), SolidError> {
    if m.tris.is_empty() {
        return Err(mesh_err(format!("{name}: the mesh has no triangles")));
    }
    if let Some(v) = m.verts.iter().position(|v| !v.is_finite()) {
        return Err(mesh_err(format!("{name}: vertex {} is not finite ({:?})", v + 1, m.verts[v])));
    }
    if let Some(t) = m.tris.iter().position(|t| t.iter().any(|&i| i as usize >= m.verts.len())) {
        return Err(mesh_err(format!("{name}: triangle {} refers to a missing vertex", t + 1)));
    }
    let area: f64 = m.tris.iter().map(|t| f64::from(tri_area(m, t))).sum();
    if area.is_nan() || area <= 0.0 {
        return Err(mesh_err(format!("{name}: the mesh is degenerate: its {} triangles have zero total area", m.tris.len())));
    }
    // Vertices at the same position are one vertex (exporters often split them per face).
    let mut canon: HashMap<[u32; 3], u32> = HashMap::new();
    let id: Vec<u32> = m.verts.iter().enumerate().map(|(i, v)| *canon.entry(v.to_array().map(f32::to_bits)).or_insert(i as u32)).collect();
    // Per undirected edge: (uses a -> b minus uses b -> a, uses).
    let mut edges: HashMap<(u32, u32), (i64, u64)> = HashMap::new();
    for t in &m.tris {
        let c = t.map(|i| id[i as usize]);
        if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
            continue;
        }
        for k in 0..3 {
            let (a, b) = (c[k], c[(k + 1) % 3]);
            let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
            e.0 += if a < b { 1 } else { -1 };
            e.1 += 1;
        }
    }
    let mut keys: Vec<_> = edges.into_iter().collect();
    keys.sort();
    let mut open = 0usize;
    let mut flipped = 0usize;
    let (mut open_ex, mut flip_ex) = (None, None);
    for ((a, b), (net, uses)) in keys {
        if uses % 2 == 1 {
            open += 1;
            open_ex.get_or_insert((a, b));
        } else if net != 0 {
            flipped += 1;
            flip_ex.get_or_insert((a, b));
        }
    }
    if open > 0 || flipped > 0 {
        let (a, b) = open_ex.or(flip_ex).unwrap_or((0, 0));
        let (pa, pb) = (m.verts[a as usize], m.verts[b as usize]);
        return Err(mesh_err(if open > 0 {
            format!(
                "{name}: the mesh is not closed: {open} edges belong to an odd number of triangles (e.g. the edge {:?} - {:?}); \
                 an obstacle mesh must be watertight so that its inside is defined",
                pa.to_array(),
                pb.to_array()
            )
        } else {
            format!(
                "{name}: the mesh is not consistently oriented: {flipped} edges are used twice in the same direction \
                 (e.g. the edge {:?} - {:?}); every triangle must wind the same way",
                pa.to_array(),
                pb.to_array()
            )
        }));
    }
    Ok(())
}

/// Signed volume enclosed by a closed mesh, m^3 (positive for outward-facing triangles).
pub fn signed_volume(m: &TriMesh) -> f64 {
    m.tris
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.verts[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn tri_area(m: &TriMesh, t: &[u32; 3]) -> f32 {
    let [a, b, c] = t.map(|i| m.verts.get(i as usize).copied().unwrap_or(Vec3::ZERO));
    0.5 * (b - a).cross(c - a).length()
}

/// The bytes of the mesh file of `o` for a scene from `origin`, and the name to show.
fn mesh_bytes(o: &Obstacle, origin: &str) -> Result<(String, Vec<u8>), SolidError> {
    let Some(path) = o.mesh_path(origin) else { return Err(mesh_err("no mesh file given".into())) };
    let shown = path.display().to_string();
    if origin.starts_with("builtin:") && !path.is_absolute() {
        let key = shown.replace('\\', "/");
        return match BUILTIN_MESHES.iter().find(|(n, _)| *n == key) {
            Some((_, b)) => Ok((format!("scenes/{key}"), b.to_vec())),
            None => {
                let names: Vec<&str> = BUILTIN_MESHES.iter().map(|(n, _)| *n).collect();
                Err(mesh_err(format!(
                    "{key:?}: a built-in scene's mesh is one of the embedded meshes ({}), or an absolute path",
                    names.join(", ")
                )))
            }
        };
    }
    let meta = std::fs::metadata(&path).map_err(|e| mesh_err(format!("{shown}: cannot read the mesh file: {e}")))?;
    if !meta.is_file() {
        return Err(mesh_err(format!("{shown}: not a regular file")));
    }
    if meta.len() > 512 << 20 {
        return Err(mesh_err(format!("{shown}: {} bytes; allowed: at most 512 MiB", meta.len())));
    }
    let bytes = std::fs::read(&path).map_err(|e| mesh_err(format!("{shown}: cannot read the mesh file: {e}")))?;
    Ok((shown, bytes))
}

/// `sha256:` of the mesh file of a mesh obstacle (None for the other shapes, or a file that
/// cannot be read, which validation reports).
pub fn mesh_digest(o: &Obstacle, origin: &str) -> Option<String> {
    use sha2::Digest;
    if o.shape != ObstacleShape::Mesh {
        return None;
    }
    let (_, bytes) = mesh_bytes(o, origin).ok()?;
    let hex: String = sha2::Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
    Some(format!("sha256:{hex}"))
}

impl Solid {
    /// The solid of obstacle `index` of a scene from `origin` (reads and checks a mesh file).
    /// Call on an obstacle whose own keys are valid.
    pub fn new(o: &Obstacle, index: usize, origin: &str) -> Result<Solid, SolidError> {
        let s = Vec3::from(o.scale);
        let kind = match o.shape {
            ObstacleShape::Box => SolidKind::Box { half: 0.5 * Vec3::from(o.size.unwrap_or([0.0; 3])) * s },
            ObstacleShape::Sphere => SolidKind::Sphere { radius: o.radius.unwrap_or(0.0) * s.x },
            ObstacleShape::Cylinder => SolidKind::Cylinder { radius: o.radius.unwrap_or(0.0) * s.x, half_height: 0.5 * o.height.unwrap_or(0.0) * s.y },
            ObstacleShape::Mesh => {
                let (name, bytes) = mesh_bytes(o, origin)?;
                let mut m = super::mesh_file::load_mesh(&name, &bytes)?;
                let (r, t) = if o.moves() { (Mat3::IDENTITY, Vec3::ZERO) } else { (o.rotation_matrix(), Vec3::from(o.translation)) };
                for v in &mut m.verts {
                    *v = r * (*v * s) + t;
                }
                SolidKind::Mesh(Arc::new(m))
            }
        };
        let moves = o.moves();
        let (rot, trans) = match kind {
            SolidKind::Mesh(_) if !moves => (Mat3::IDENTITY, Vec3::ZERO),
            _ => (o.rotation_matrix(), Vec3::from(o.translation)),
        };
        Ok(Solid { index, kind, rot, trans, slip: o.slip, moves })
    }

    /// The solids of a scene's obstacles (each already validated with the scene).
    pub fn of_scene(scene: &crate::scene::Scene) -> crate::error::Result<Vec<Solid>> {
        scene
            .obstacle
            .iter()
            .enumerate()
            .map(|(i, o)| Solid::new(o, i, &scene.origin).map_err(|e| scene.error(&format!("obstacle[{i}].{}", e.field), e.msg)))
            .collect()
    }

    /// World-space bounds, m.
    pub fn aabb(&self) -> (Vec3, Vec3) {
        // The world centre and local half extents of a box that bounds the solid.
        let (centre, local) = match &self.kind {
            SolidKind::Box { half } => (self.trans, *half),
            SolidKind::Sphere { radius } => (self.trans, Vec3::splat(*radius)),
            SolidKind::Cylinder { radius, half_height } => (self.trans, Vec3::new(*radius, *half_height, *radius)),
            SolidKind::Mesh(m) => {
                let lo = m.verts.iter().fold(Vec3::splat(f32::INFINITY), |a, v| a.min(*v));
                let hi = m.verts.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, v| a.max(*v));
                if !self.moves {
                    return (lo, hi);
                }
                (self.rot * (0.5 * (lo + hi)) + self.trans, 0.5 * (hi - lo))
            }
        };
        // |R| times the local half extents bounds the rotated box.
        let c = [self.rot.x_axis.abs(), self.rot.y_axis.abs(), self.rot.z_axis.abs()];
        let e = c[0] * local.x + c[1] * local.y + c[2] * local.z;
        (centre - e, centre + e)
    }

    /// The primitives' signed distance at world point `x`, m (negative inside). Meshes: use
    /// the solid's `SdfGrid`.
    pub fn analytic_distance(&self, x: Vec3) -> f32 {
        let p = self.rot.transpose() * (x - self.trans);
        match &self.kind {
            SolidKind::Box { half } => {
                let q = p.abs() - *half;
                q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
            }
            SolidKind::Sphere { radius } => p.length() - radius,
            SolidKind::Cylinder { radius, half_height } => {
                let d = glam::Vec2::new(glam::Vec2::new(p.x, p.z).length() - radius, p.y.abs() - half_height);
                d.max_element().min(0.0) + d.max(glam::Vec2::ZERO).length()
            }
            SolidKind::Mesh(_) => f32::INFINITY,
        }
    }

    /// Volume of the solid's shell within `h` of its surface, m^3: the boundary particles it
    /// gets are about this over s^3 (the memory estimate). Meshes: area times h, at most their
    /// bounds' volume.
    pub fn shell_volume(&self, h: f32) -> f64 {
        let h = f64::from(h);
        let cube = |x: f64| x * x * x;
        match &self.kind {
            SolidKind::Box { half } => {
                let e = half.as_dvec3() * 2.0;
                let inner = (e - glam::DVec3::splat(2.0 * h)).max(glam::DVec3::ZERO);
                e.x * e.y * e.z - inner.x * inner.y * inner.z
            }
            SolidKind::Sphere { radius } => {
                let r = f64::from(*radius);
                4.0 / 3.0 * std::f64::consts::PI * (cube(r) - cube((r - h).max(0.0)))
            }
            SolidKind::Cylinder { radius, half_height } => {
                let (r, l) = (f64::from(*radius), 2.0 * f64::from(*half_height));
                let (ri, li) = ((r - h).max(0.0), (l - 2.0 * h).max(0.0));
                std::f64::consts::PI * (r * r * l - ri * ri * li)
            }
            SolidKind::Mesh(m) => {
                let area: f64 = m.tris.iter().map(|t| f64::from(tri_area(m, t))).sum();
                let (lo, hi) = self.aabb();
                let e = (hi - lo).as_dvec3();
                (area * h).min(e.x * e.y * e.z)
            }
        }
    }

    /// The face bit of its boundary particles.
    pub fn face_bit(&self) -> u32 {
        if self.slip == Slip::NoSlip { OBSTACLE_NO_SLIP_BIT } else { OBSTACLE_FREE_SLIP_BIT }
    }
}

/// The local lattice of a moving mesh, as `lattice_min`: per axis round(extent / s)
/// points centred on the mesh's local bounds, as a moving box's own lattice (`candidates`), so
/// its outermost layer lies s / 2 inside faces that bound it.
pub fn moving_lattice_min(m: &TriMesh, s: f32) -> Vec3 {
    let lo = m.verts.iter().fold(Vec3::splat(f32::INFINITY), |a, v| a.min(*v));
    let hi = m.verts.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, v| a.max(*v));
    let n = ((hi - lo) / s).round().max(Vec3::ONE);
    0.5 * (lo + hi) - 0.5 * n * s
}

/// The fluid's global lattice along one axis: coordinate of index `i` (`min + (i + 1/2) s`,
/// as `boundary::axis_coords` computes it).
pub fn lattice(min: f32, s: f32, i: i64) -> f32 {
    (f64::from(min) + (i as f64 + 0.5) * f64::from(s)) as f32
}

/// The lattice indices whose coordinates lie in `[lo, hi]` (clamped to `[0, n)` when `n` is
/// given, n = the domain's own lattice count).
fn index_range(min: f32, s: f32, lo: f32, hi: f32) -> (i64, i64) {
    let a = ((f64::from(lo) - f64::from(min)) / f64::from(s) - 0.5).floor() as i64;
    let b = ((f64::from(hi) - f64::from(min)) / f64::from(s) - 0.5).ceil() as i64;
    (a, b)
}

/// A signed-distance grid on the global lattice: node (i, j, k) at `lattice(min, s, i0 + i)`
/// per axis; values in m, clamped to `[-band, band]`.
#[derive(Clone, Debug, PartialEq)]
pub struct SdfGrid {
    /// World position of node (0, 0, 0), m.
    pub origin: Vec3,
    /// Global lattice index of node (0, 0, 0).
    pub first: [i64; 3],
    pub dims: [u32; 3],
    /// Node spacing (the lattice spacing), m.
    pub cell: f32,
    pub band: f32,
    /// x fastest, then y, then z.
    pub values: Vec<f32>,
}

/// Closest distance from `p` to triangle (a, b, c) (Ericson, Real-Time Collision Detection 5.1.5),
/// and whether the closest point lies inside the face (not on an edge or a vertex).
fn point_triangle_distance(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> (f64, bool) {
    let sub = |u: [f64; 3], v: [f64; 3]| [u[0] - v[0], u[1] - v[1], u[2] - v[2]];
    let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let at = |u: [f64; 3], v: [f64; 3], w: f64| [u[0] + v[0] * w, u[1] + v[1] * w, u[2] + v[2] * w];
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    let mut interior = false;
    let closest = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = sub(p, b);
        let (d3, d4) = (dot(ab, bp), dot(ac, bp));
        let cp = sub(p, c);
        let (d5, d6) = (dot(ab, cp), dot(ac, cp));
        let vc = d1 * d4 - d3 * d2;
        let vb = d5 * d2 - d1 * d6;
        let va = d3 * d6 - d5 * d4;
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else if d6 >= 0.0 && d5 <= d6 {
            c
        } else if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            at(a, ab, d1 / (d1 - d3))
        } else if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            at(a, ac, d2 / (d2 - d6))
        } else if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            at(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6)))
        } else {
            let denom = va + vb + vc;
            if denom.abs() < 1e-300 {
                a
            } else {
                interior = true;
                let (v, w) = (vb / denom, vc / denom);
                [a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w]
            }
        }
    };
    let d = sub(p, closest);
    (dot(d, d).sqrt(), interior)
}

/// The generalized winding number of the mesh at `p` (Jacobson, Kavan, Sorkine-Hornung 2013):
/// the sum of the triangles' signed solid angles (Van Oosterom and Strackee 1983) over 4 pi;
/// 1 inside a closed outward-oriented mesh, 0 outside.
pub fn winding_number(m: &TriMesh, p: [f64; 3]) -> f64 {
    let mut total = 0.0f64;
    for t in &m.tris {
        let v = t.map(|i| {
            let q = m.verts[i as usize];
            [f64::from(q.x) - p[0], f64::from(q.y) - p[1], f64::from(q.z) - p[2]]
        });
        let len = |u: [f64; 3]| (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        let dot = |u: [f64; 3], w: [f64; 3]| u[0] * w[0] + u[1] * w[1] + u[2] * w[2];
        let (la, lb, lc) = (len(v[0]), len(v[1]), len(v[2]));
        let cross = [v[1][1] * v[2][2] - v[1][2] * v[2][1], v[1][2] * v[2][0] - v[1][0] * v[2][2], v[1][0] * v[2][1] - v[1][1] * v[2][0]];
        let det = dot(v[0], cross);
        let den = la * lb * lc + dot(v[0], v[1]) * lc + dot(v[1], v[2]) * la + dot(v[2], v[0]) * lb;
        total += 2.0 * det.atan2(den);
    }
    total / (4.0 * std::f64::consts::PI)
}

impl SdfGrid {
    /// The grid of a world-space mesh over its bounds plus `band + s`, on the lattice of
    /// `lattice_min` and spacing `s`; exact distances within `band` of the surface.
    pub fn of_mesh(m: &TriMesh, lattice_min: Vec3, s: f32, band: f32) -> SdfGrid {
        let lo = m.verts.iter().fold(Vec3::splat(f32::INFINITY), |a, v| a.min(*v)) - Vec3::splat(band + s);
        let hi = m.verts.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, v| a.max(*v)) + Vec3::splat(band + s);
        let mut first = [0i64; 3];
        let mut dims = [0u32; 3];
        for a in 0..3 {
            let (i0, i1) = index_range(lattice_min[a], s, lo[a], hi[a]);
            first[a] = i0;
            dims[a] = (i1 - i0 + 1).max(2) as u32;
        }
        let origin = Vec3::new(lattice(lattice_min.x, s, first[0]), lattice(lattice_min.y, s, first[1]), lattice(lattice_min.z, s, first[2]));
        let node = |i: u32, j: u32, k: u32| {
            [
                f64::from(lattice(lattice_min.x, s, first[0] + i64::from(i))),
                f64::from(lattice(lattice_min.y, s, first[1] + i64::from(j))),
                f64::from(lattice(lattice_min.z, s, first[2] + i64::from(k))),
            ]
        };
        // Triangles bucketed on a coarse grid of edge `band` over the nodes.
        let bucket = f64::from(band.max(s));
        let bdims = [0, 1, 2].map(|a| ((f64::from(dims[a]) * f64::from(s)) / bucket).ceil().max(1.0) as i64 + 1);
        let bidx = |x: f64, a: usize| bucket_index(x, origin[a], bucket, bdims[a]);
        let buckets = bucket_triangles(m, origin, bucket, bdims);
        let v64: Vec<[f64; 3]> = m.verts.iter().map(|v| [f64::from(v.x), f64::from(v.y), f64::from(v.z)]).collect();
        let (nx, ny, nz) = (dims[0] as usize, dims[1] as usize, dims[2] as usize);
        let total = nx * ny * nz;
        // Unsigned distance within the band (the bucket's triangles in order; the first nearest
        // is kept) and, where that nearest point lies inside a face, the sign from the face's
        // normal; elsewhere (nearest on an edge or vertex) the winding number decides.
        let dist_sign: Vec<(f64, Option<bool>)> = (0..total)
            .into_par_iter()
            .map(|n| {
                let (i, j, k) = ((n % nx) as u32, ((n / nx) % ny) as u32, (n / (nx * ny)) as u32);
                let p = node(i, j, k);
                let b = (bidx(p[0], 0) + bdims[0] * (bidx(p[1], 1) + bdims[1] * bidx(p[2], 2))) as usize;
                let mut best = (f64::from(band), false, u32::MAX);
                for &ti in &buckets[b] {
                    let t = m.tris[ti as usize];
                    let (d, interior) = point_triangle_distance(p, v64[t[0] as usize], v64[t[1] as usize], v64[t[2] as usize]);
                    if d < best.0 {
                        best = (d, interior, ti);
                    }
                }
                if best.0 >= f64::from(band) {
                    return (best.0, None);
                }
                let sign = if best.1 {
                    let t = m.tris[best.2 as usize];
                    let (a, b, c) = (v64[t[0] as usize], v64[t[1] as usize], v64[t[2] as usize]);
                    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                    let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                    let nrm = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]];
                    (p[0] - a[0]) * nrm[0] + (p[1] - a[1]) * nrm[1] + (p[2] - a[2]) * nrm[2] < 0.0
                } else {
                    winding_number(m, p).abs() > 0.5
                };
                (best.0, Some(sign))
            })
            .collect();
        let dist: Vec<f64> = dist_sign.iter().map(|d| d.0).collect();
        // Off-band nodes take the sign of their connected region (6-neighbours), found by the
        // winding number at its first node.
        let inside = fill_off_band(&dist_sign, [nx, ny, nz], |n| {
            winding_number(m, node((n % nx) as u32, ((n / nx) % ny) as u32, (n / (nx * ny)) as u32)).abs() > 0.5
        });
        let values = dist.iter().zip(&inside).map(|(&d, &inner)| if inner { -(d as f32) } else { d as f32 }).collect();
        SdfGrid { origin, first, dims, cell: s, band, values }
    }

    /// The node value at (i, j, k).
    pub fn at(&self, i: u32, j: u32, k: u32) -> f32 {
        self.values[(i + self.dims[0] * (j + self.dims[1] * k)) as usize]
    }

    /// World position of node (i, j, k), m.
    pub fn node(&self, lattice_min: Vec3, i: u32, j: u32, k: u32) -> Vec3 {
        let s = self.cell;
        Vec3::new(
            lattice(lattice_min.x, s, self.first[0] + i64::from(i)),
            lattice(lattice_min.y, s, self.first[1] + i64::from(j)),
            lattice(lattice_min.z, s, self.first[2] + i64::from(k)),
        )
    }
}

/// The coarse bucket (of edge `bucket`, from `origin` along axis `a`'s `bdim` buckets) holding `x`.
fn bucket_index(x: f64, origin: f32, bucket: f64, bdim: i64) -> i64 {
    (((x - f64::from(origin)) / bucket).floor() as i64).clamp(0, bdim - 1)
}

/// Per coarse bucket (x fastest), the triangles whose bounds grown by one bucket reach it, in
/// the mesh's order.
fn bucket_triangles(m: &TriMesh, origin: Vec3, bucket: f64, bdims: [i64; 3]) -> Vec<Vec<u32>> {
    let bidx = |x: f64, a: usize| bucket_index(x, origin[a], bucket, bdims[a]);
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); (bdims[0] * bdims[1] * bdims[2]) as usize];
    for (ti, t) in m.tris.iter().enumerate() {
        let v = t.map(|i| m.verts[i as usize]);
        let tlo = v[0].min(v[1]).min(v[2]);
        let thi = v[0].max(v[1]).max(v[2]);
        let r: Vec<(i64, i64)> = (0..3).map(|a| (bidx(f64::from(tlo[a]) - bucket, a), bidx(f64::from(thi[a]) + bucket, a))).collect();
        for z in r[2].0..=r[2].1 {
            for y in r[1].0..=r[1].1 {
                for x in r[0].0..=r[0].1 {
                    buckets[(x + bdims[0] * (y + bdims[1] * z)) as usize].push(ti as u32);
                }
            }
        }
    }
    buckets
}

/// Inside (true) or outside per node of a `dims` grid (x fastest): a node within the band keeps
/// its own sign (`dist_sign`'s `Some`); the off-band nodes take the sign of their connected
/// off-band region (6-neighbours), `sign_at` of the region's first node in index order.
fn fill_off_band(dist_sign: &[(f64, Option<bool>)], dims: [usize; 3], sign_at: impl Fn(usize) -> bool) -> Vec<bool> {
    let [nx, ny, nz] = dims;
    let in_band: Vec<bool> = dist_sign.iter().map(|d| d.1.is_some()).collect();
    let mut inside: Vec<Option<bool>> = dist_sign.iter().map(|d| d.1).collect();
    let mut stack = Vec::new();
    for start in 0..inside.len() {
        if inside[start].is_some() {
            continue;
        }
        let sign = sign_at(start);
        inside[start] = Some(sign);
        stack.push(start);
        while let Some(n) = stack.pop() {
            let (i, j, k) = (n % nx, (n / nx) % ny, n / (nx * ny));
            let mut visit = |q: usize| {
                if !in_band[q] && inside[q].is_none() {
                    inside[q] = Some(sign);
                    stack.push(q);
                }
            };
            if i > 0 {
                visit(n - 1);
            }
            if i + 1 < nx {
                visit(n + 1);
            }
            if j > 0 {
                visit(n - nx);
            }
            if j + 1 < ny {
                visit(n + nx);
            }
            if k > 0 {
                visit(n - nx * ny);
            }
            if k + 1 < nz {
                visit(n + nx * ny);
            }
        }
    }
    inside.into_iter().map(|s| s.unwrap_or(false)).collect()
}

/// The solids as the projection reads them: one `SolidGpu` per obstacle (a `KIND_NONE` entry
/// when there are none, so the GPU buffer is never empty) and the mesh grids' values, packed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Solids {
    pub list: Vec<SolidGpu>,
    pub sdf: Vec<f32>,
}

impl Solids {
    /// Whether any solid is present.
    pub fn any(&self) -> bool {
        self.list.iter().any(|s| s.kind != KIND_NONE)
    }

    /// The list for the GPU buffers: at least one entry.
    pub fn gpu_list(&self) -> Vec<SolidGpu> {
        if self.list.is_empty() { vec![<SolidGpu as bytemuck::Zeroable>::zeroed()] } else { self.list.clone() }
    }

    /// The grid values for the GPU buffers: at least one value.
    pub fn gpu_sdf(&self) -> Vec<f32> {
        if self.sdf.is_empty() { vec![0.0] } else { self.sdf.clone() }
    }
}

/// Everything setup derives from the obstacles.
#[derive(Clone, Debug, Default)]
pub struct Obstacles {
    pub solids: Vec<Solid>,
    /// The mesh solids' grids, by solid (None for primitives).
    pub grids: Vec<Option<SdfGrid>>,
    /// Boundary particles per obstacle, in order.
    pub boundary_counts: Vec<u64>,
    /// Fluid particles removed at setup because they were inside or within `s / 2` of a solid.
    pub removed: u64,
    pub packed: Solids,
}

impl Obstacles {
    /// The face bits the no-slip obstacles add to `SimParams::no_slip`: `OBSTACLE_NO_SLIP_BIT`
    /// when any obstacle is no-slip, else 0.
    pub fn no_slip_bits(&self) -> u32 {
        if self.solids.iter().any(|s| s.face_bit() == OBSTACLE_NO_SLIP_BIT) {
            OBSTACLE_NO_SLIP_BIT
        } else {
            0
        }
    }

    /// The solids, their grids and the GPU list for lattice `lattice_min` / spacing `s` and
    /// support radius `h`.
    pub fn build(solids: Vec<Solid>, lattice_min: Vec3, s: f32, h: f32) -> Obstacles {
        let band = h + 2.0 * s;
        let grids: Vec<Option<SdfGrid>> = solids
            .iter()
            .map(|so| match &so.kind {
                // A moving mesh's grid is on a lattice of its local frame.
                SolidKind::Mesh(m) => Some(SdfGrid::of_mesh(m, if so.moves { moving_lattice_min(m, s) } else { lattice_min }, s, band)),
                _ => None,
            })
            .collect();
        let mut packed = Solids::default();
        for (so, g) in solids.iter().zip(&grids) {
            let m = so.rot.transpose();
            let row = |r: Vec3| [r.x, r.y, r.z, 0.0];
            let mut e = SolidGpu {
                m0: row(m.row(0)),
                m1: row(m.row(1)),
                m2: row(m.row(2)),
                trans: [so.trans.x, so.trans.y, so.trans.z, 0.0],
                dims: [0.0; 4],
                grid_origin: [0.0; 4],
                grid: [0; 4],
                kind: KIND_NONE,
                moving: 0,
                _pad1: 0,
                _pad2: 0,
                vel: [0.0; 4],
                omega: [0.0; 4],
            };
            match (&so.kind, g) {
                (SolidKind::Box { half }, _) => {
                    e.kind = KIND_BOX;
                    e.dims = [half.x, half.y, half.z, 0.0];
                }
                (SolidKind::Sphere { radius }, _) => {
                    e.kind = KIND_SPHERE;
                    e.dims = [*radius, 0.0, 0.0, 0.0];
                }
                (SolidKind::Cylinder { radius, half_height }, _) => {
                    e.kind = KIND_CYLINDER;
                    e.dims = [*radius, *half_height, 0.0, 0.0];
                }
                (SolidKind::Mesh(_), Some(g)) => {
                    e.kind = KIND_GRID;
                    e.dims = [g.cell, g.band, 0.0, 0.0];
                    e.grid_origin = [g.origin.x, g.origin.y, g.origin.z, 0.0];
                    e.grid = [g.dims[0], g.dims[1], g.dims[2], packed.sdf.len() as u32];
                    packed.sdf.extend_from_slice(&g.values);
                }
                (SolidKind::Mesh(_), None) => {}
            }
            packed.list.push(e);
        }
        Obstacles { solids, grids, boundary_counts: Vec::new(), removed: 0, packed }
    }

    /// Signed distance of solid `k` at `x`, m: analytic, or the grid's trilinear value (the
    /// projection's, `cpu::integrate::solid_distance`).
    pub fn distance(&self, k: usize, x: Vec3) -> f32 {
        match &self.grids[k] {
            Some(_) if self.solids[k].moves => {
                let so = &self.solids[k];
                crate::cpu::integrate::solid_distance(&self.packed.list[k], &self.packed.sdf, (so.rot.transpose() * (x - so.trans)).to_array()).0
            }
            Some(_) => crate::cpu::integrate::solid_distance(&self.packed.list[k], &self.packed.sdf, x.to_array()).0,
            None => self.solids[k].analytic_distance(x),
        }
    }

    /// The boundary particles of every obstacle (position, face bit in w) inside the domain
    /// `lo..hi`, in obstacle order; each obstacle's lattice points x fastest, then z, then y.
    /// Records the per-obstacle counts.
    pub fn sample(&mut self, lo: Vec3, hi: Vec3, s: f32, h: f32) -> Vec<[f32; 4]> {
        let mut out = Vec::new();
        self.boundary_counts.clear();
        for k in 0..self.solids.len() {
            let before = out.len();
            let bit = self.solids[k].face_bit() as f32;
            let pts: Vec<Vec3> = self.candidates(k, lo, hi, s, h);
            for x in pts {
                if !(0..3).all(|a| x[a] > lo[a] && x[a] < hi[a]) {
                    continue;
                }
                let d = self.distance(k, x);
                if !(d <= 0.0 && d > -h) {
                    continue;
                }
                if (0..k).any(|j| self.distance(j, x) <= 0.0) {
                    continue;
                }
                out.push([x.x, x.y, x.z, bit]);
            }
            self.boundary_counts.push((out.len() - before) as u64);
        }
        out
    }

    /// Lattice points in solid `k`'s bounds (grid nodes for a mesh), y outermost, then z, then x.
    /// A moving box (`Solid::moves`) gets its own lattice instead: spacing s in its local frame,
    /// round(size / s) points per axis centred on it, so its outermost layer lies s / 2 inside
    /// every face (exactly when the size is a multiple of s) and the fluid, held about s from
    /// that layer, meets the box at its faces. (The global lattice can put a face on a node,
    /// which makes the box behave up to s larger: a floating box's buoyancy then acts on a
    /// bottom s / 2 too deep.) Static solids keep the fluid's lattice, which the fluid starts on.
    fn candidates(&self, k: usize, lo: Vec3, _hi: Vec3, s: f32, _h: f32) -> Vec<Vec3> {
        let mut v = Vec::new();
        if let (SolidKind::Box { half }, true) = (&self.solids[k].kind, self.solids[k].moves) {
            let so = &self.solids[k];
            let n: Vec<i64> = (0..3).map(|a| ((2.0 * half[a] / s).round() as i64).max(1)).collect();
            let c = |a: usize, j: i64| ((j as f64 - (n[a] - 1) as f64 * 0.5) * f64::from(s)) as f32;
            for j in 0..n[1] {
                for kz in 0..n[2] {
                    for i in 0..n[0] {
                        v.push(so.rot * Vec3::new(c(0, i), c(1, j), c(2, kz)) + so.trans);
                    }
                }
            }
            return v;
        }
        if let Some(g) = &self.grids[k] {
            // A moving mesh's nodes are in its local frame, placed at its pose.
            let so = &self.solids[k];
            let base = match &so.kind {
                SolidKind::Mesh(m) if so.moves => moving_lattice_min(m, s),
                _ => lo,
            };
            for j in 0..g.dims[1] {
                for kz in 0..g.dims[2] {
                    for i in 0..g.dims[0] {
                        let n = g.node(base, i, j, kz);
                        v.push(if so.moves { so.rot * n + so.trans } else { n });
                    }
                }
            }
            return v;
        }
        let (blo, bhi) = self.solids[k].aabb();
        let r: Vec<(i64, i64)> = (0..3).map(|a| index_range(lo[a], s, blo[a], bhi[a])).collect();
        for j in r[1].0..=r[1].1 {
            for kz in r[2].0..=r[2].1 {
                for i in r[0].0..=r[0].1 {
                    v.push(Vec3::new(lattice(lo.x, s, i), lattice(lo.y, s, j), lattice(lo.z, s, kz)));
                }
            }
        }
        v
    }

    /// Whether a fluid particle at `x` is to be removed: inside a solid or within `s / 2` of it.
    pub fn blocks(&self, x: Vec3, s: f32) -> bool {
        (0..self.solids.len()).any(|k| self.distance(k, x) < 0.5 * s)
    }
}

/// The triangles the renderer draws for a solid: (position, normal) per vertex, three per
/// triangle, world space. Spheres and cylinders are tessellated with `segments` around.
pub fn triangles(so: &Solid, segments: u32) -> Vec<([f32; 3], [f32; 3])> {
    let seg = segments.max(8);
    let local = match &so.kind {
        SolidKind::Box { half } => box_triangles(*half),
        SolidKind::Sphere { radius } => sphere_triangles(*radius, seg),
        SolidKind::Cylinder { radius, half_height } => cylinder_triangles(*radius, *half_height, seg),
        // A mesh's vertices are in world space already.
        SolidKind::Mesh(m) => return mesh_triangles(m),
    };
    local.into_iter().map(|(p, n)| ((so.rot * p + so.trans).to_array(), (so.rot * n).normalize_or_zero().to_array())).collect()
}

/// A box's 12 triangles in its local frame (half edges `half`), outward windings and face normals.
fn box_triangles(half: Vec3) -> Vec<(Vec3, Vec3)> {
    let mut out = Vec::with_capacity(36);
    for a in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[a] = sign;
            let (u, w) = ((a + 1) % 3, (a + 2) % 3);
            let corner = |cu: f32, cw: f32| {
                let mut p = Vec3::ZERO;
                p[a] = sign * half[a];
                p[u] = cu * half[u];
                p[w] = cw * half[w];
                p
            };
            let q = [corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)];
            let order: [usize; 6] = if sign > 0.0 { [0, 1, 2, 0, 2, 3] } else { [0, 2, 1, 0, 3, 2] };
            for i in order {
                out.push((q[i], n));
            }
        }
    }
    out
}

/// A sphere of `radius` tessellated in `seg / 2` rings of `seg` segments, local frame, with its
/// radial normals.
fn sphere_triangles(radius: f32, seg: u32) -> Vec<(Vec3, Vec3)> {
    let rings = seg / 2;
    let dir = |i: u32, j: u32| {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        let ph = 2.0 * std::f32::consts::PI * j as f32 / seg as f32;
        Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    let mut out = Vec::new();
    for i in 0..rings {
        for j in 0..seg {
            let q = [dir(i, j), dir(i + 1, j), dir(i + 1, j + 1), dir(i, j + 1)];
            for t in [[0usize, 2, 1], [0, 3, 2]] {
                for k in t {
                    out.push((q[k] * radius, q[k]));
                }
            }
        }
    }
    out
}

/// A cylinder along local y (`radius`, `half_height`) in `seg` segments: the side with radial
/// normals and both caps.
fn cylinder_triangles(r: f32, hh: f32, seg: u32) -> Vec<(Vec3, Vec3)> {
    let ring = |j: u32| {
        let ph = 2.0 * std::f32::consts::PI * j as f32 / seg as f32;
        Vec3::new(ph.cos(), 0.0, ph.sin())
    };
    let mut out = Vec::new();
    for j in 0..seg {
        let (a, b) = (ring(j), ring(j + 1));
        let (a0, a1, b0, b1) = (a * r - Vec3::Y * hh, a * r + Vec3::Y * hh, b * r - Vec3::Y * hh, b * r + Vec3::Y * hh);
        out.extend([(a0, a), (a1, a), (b1, b), (a0, a), (b1, b), (b0, b)]);
        for (y, n) in [(hh, Vec3::Y), (-hh, -Vec3::Y)] {
            let c = Vec3::Y * y;
            let (pa, pb) = (a * r + c, b * r + c);
            let tri = if y > 0.0 { [c, pb, pa] } else { [c, pa, pb] };
            out.extend(tri.map(|p| (p, n)));
        }
    }
    out
}

/// A mesh's triangles in world space with smooth normals: area-weighted face normals summed per
/// welded vertex; sharp creases (a box exported as a mesh) keep the face normal.
fn mesh_triangles(m: &TriMesh) -> Vec<([f32; 3], [f32; 3])> {
    let mut canon: HashMap<[u32; 3], usize> = HashMap::new();
    let id: Vec<usize> = m.verts.iter().enumerate().map(|(i, v)| *canon.entry(v.to_array().map(f32::to_bits)).or_insert(i)).collect();
    let mut normals = vec![Vec3::ZERO; m.verts.len()];
    for t in &m.tris {
        let [a, b, c] = t.map(|i| m.verts[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in t {
            normals[id[i as usize]] += n;
        }
    }
    let mut out = Vec::with_capacity(3 * m.tris.len());
    for t in &m.tris {
        let [a, b, c] = t.map(|i| m.verts[i as usize]);
        let face = (b - a).cross(c - a).normalize_or_zero();
        for &i in t {
            let n = normals[id[i as usize]].normalize_or_zero();
            let n = if n.dot(face) < 0.7 { face } else { n };
            out.push((m.verts[i as usize].to_array(), n.to_array()));
        }
    }
    out
}

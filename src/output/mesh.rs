//! Surface meshes of the fluid (`--export mesh`), one file per exported frame in
//! `<dir>/<scene>/mesh/`, for Blender, Houdini and ParaView. The surface is reconstructed by
//! splashsurf_lib (Löschner et al.: marching cubes on the SPH colour field of the particles,
//! computed in subdomains), then its marching-cubes cleanup and the weighted Laplacian smoothing
//! of "Weighted Laplacian Smoothing for Surface Reconstruction of Particle-based Fluids"
//! (Löschner, Böttcher, Jeske, Bender 2023): vertices near few particles (sheets, droplets) keep
//! their place, flat well-supported surface is smoothed fully. The mesh is then put in a
//! canonical order (vertices sorted by position, triangles by their vertices) so that the files
//! do not depend on thread scheduling. Formats: OBJ (text), binary PLY, legacy binary VTK.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use splashsurf_lib::mesh::{Mesh3d, TriMesh3d};
use splashsurf_lib::nalgebra::Vector3;
use splashsurf_lib::sph_interpolation::SphInterpolator;
use splashsurf_lib::Parameters;

use super::atomic::{prepare_dir, write_atomic};
use super::manifest::Kind;
use super::names::{FrameFile, FrameName};
use super::particles::ExportSchedule;
use super::writer::BackgroundWriter;
use super::{FrameData, Output, Place, RunStart};
use crate::error::{Result, TidalError};
use crate::scene::{MeshCfg, MeshFormat, Scene};

/// A triangle mesh: vertex positions (m), unit vertex normals pointing out of the fluid, and
/// triangles (counter-clockwise seen from outside) as indices into the vertices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceMesh {
    pub vertices: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// What the reconstruction needs besides the particles.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSettings {
    /// Lattice spacing of the particles, m: each particle stands for a cube of fluid of this edge
    /// (splashsurf's particle radius is half of it).
    pub spacing: f32,
    pub cfg: MeshCfg,
}

impl MeshSettings {
    pub fn from_scene(scene: &Scene) -> Self {
        MeshSettings { spacing: scene.spacing(), cfg: scene.mesh.clone() }
    }
}

fn v3(p: &[f32; 3]) -> Vector3<f32> {
    Vector3::new(p[0], p[1], p[2])
}

/// The splashsurf parameters of `s`. The rest density is 1 (its value cancels: the iso value is a
/// fraction of it and the particle mass is derived from it).
fn parameters(s: &MeshSettings) -> Parameters<f32> {
    let r = 0.5 * s.spacing;
    let mut p = Parameters::new(r, 2.0 * s.cfg.smoothing_length * r, s.cfg.cube_size * r);
    p.rest_density = 1.0;
    p.iso_surface_threshold = s.cfg.iso_threshold;
    p.global_neighborhood_list = s.cfg.smoothing_weights && s.cfg.smoothing_iterations > 0;
    p
}

/// The surface of the particles at `pos` (m). An empty list gives an empty mesh.
pub fn reconstruct(pos: &[[f32; 3]], s: &MeshSettings) -> Result<SurfaceMesh> {
    if pos.is_empty() {
        return Ok(SurfaceMesh::default());
    }
    let particles: Vec<Vector3<f32>> = pos.par_iter().map(v3).collect();
    let params = parameters(s);
    let recon = splashsurf_lib::reconstruct_surface::<i64, f32>(&particles, &params)
        .map_err(|e| TidalError::Other(format!("surface reconstruction of {} particles failed: {e:#}", pos.len())))?;
    // splashsurf stitches its subdomains' meshes in the order its threads finish: put the
    // vertices and triangles in a canonical order first, so that cleanup and smoothing (whose
    // sums follow that order) give the same bits on every run.
    let mut mesh = reordered(&recon.mesh);
    let connectivity = if s.cfg.cleanup {
        splashsurf_lib::postprocessing::marching_cubes_cleanup(&mut mesh, &recon.grid, None, 5, false)
    } else {
        mesh.vertex_vertex_connectivity()
    };
    if s.cfg.smoothing_iterations > 0 {
        let weights = if s.cfg.smoothing_weights {
            smoothing_weights(&particles, &recon, &params, &mesh)?
        } else {
            vec![1.0; mesh.vertices.len()]
        };
        splashsurf_lib::postprocessing::par_laplacian_smoothing_inplace(
            &mut mesh,
            &connectivity,
            s.cfg.smoothing_iterations as usize,
            1.0,
            &weights,
        );
    }
    Ok(canonical(&mesh))
}

/// Per-vertex smoothing weights of Löschner et al. 2023: each particle's distance-weighted
/// neighbour count sum_j (1 - |x_ij|^2 / h^2), SPH-interpolated to the vertices, divided by the
/// count of a particle in the flat surface of a full lattice and passed through smoothstep.
fn smoothing_weights(particles: &[Vector3<f32>], recon: &splashsurf_lib::SurfaceReconstruction<i64, f32>, params: &Parameters<f32>, mesh: &TriMesh3d<f32>) -> Result<Vec<f32>> {
    let missing = |what: &str| TidalError::Other(format!("surface reconstruction returned no particle {what}"));
    let densities = recon.particle_densities.as_deref().ok_or_else(|| missing("densities"))?;
    let neighbours = recon.particle_neighbors.as_deref().ok_or_else(|| missing("neighbour lists"))?;
    if densities.len() != particles.len() || neighbours.len() != particles.len() {
        return Err(TidalError::Other("surface reconstruction returned per-particle data of the wrong length".into()));
    }
    let h2 = params.compact_support_radius * params.compact_support_radius;
    let counts: Vec<f32> = neighbours
        .par_iter()
        .enumerate()
        .map(|(i, nl)| nl.iter().map(|&j| 1.0 - ((particles[i] - particles[j]).norm_squared() / h2).clamp(0.0, 1.0)).sum())
        .collect();
    let mass = splashsurf_lib::kernel::Volume::cube_particle(params.particle_radius) * params.rest_density;
    let interp = SphInterpolator::new(particles, densities, mass, params.compact_support_radius);
    let at_vertices = interp.interpolate_scalar_quantity(&counts, mesh.vertices(), true);
    let norm = surface_count(params.compact_support_radius / (2.0 * params.particle_radius));
    Ok(at_vertices
        .into_iter()
        .map(|n| {
            let x = (n.max(0.0) / norm).min(1.0);
            x * x * x * (x * (x * 6.0 - 15.0) + 10.0)
        })
        .collect())
}

/// The distance-weighted neighbour count of a particle in the flat top face of a unit lattice
/// (half space z <= 0), support radius `h` lattice spacings: what a vertex on a well-supported
/// surface interpolates to, so that there the weight is 1.
fn surface_count(h: f32) -> f32 {
    let k = h.ceil() as i32;
    let mut n = 0.0;
    for x in -k..=k {
        for y in -k..=k {
            for z in -k..=0 {
                let d2 = (x * x + y * y + z * z) as f32;
                if (x, y, z) != (0, 0, 0) && d2 < h * h {
                    n += 1.0 - d2 / (h * h);
                }
            }
        }
    }
    n
}

/// The mesh with its vertices sorted by position (bit patterns of x, y, z) and its triangles,
/// each rotated to start at its smallest index, sorted; normals from the smoothed geometry.
fn canonical(mesh: &TriMesh3d<f32>) -> SurfaceMesh {
    let mesh = reordered(mesh);
    SurfaceMesh {
        vertices: mesh.vertices.iter().map(|&v| v.into()).collect(),
        normals: vertex_normals(&mesh).iter().map(|&n| n.into()).collect(),
        triangles: mesh.triangles.iter().map(|t| t.map(|i| i as u32)).collect(),
    }
}

/// Unit vertex normals: the sum of the area-weighted normals of the triangles around each vertex,
/// added in triangle order (splashsurf's own accumulates in thread order, so its bits vary).
fn vertex_normals(mesh: &TriMesh3d<f32>) -> Vec<Vector3<f32>> {
    let mut sum = vec![Vector3::zeros(); mesh.vertices.len()];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.vertices[i]);
        let n = (b - a).cross(&(c - a));
        for &i in t {
            sum[i] += n;
        }
    }
    sum.into_iter().map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::zeros)).collect()
}

/// `mesh` with its vertices sorted by position (bit patterns) and its triangles, each rotated
/// to start at its smallest index, sorted: an order that does not depend on how the mesh was
/// assembled. Vertices at the same position keep their relative order, so they must not occur
/// (marching cubes puts at most one vertex on each grid edge).
fn reordered(mesh: &TriMesh3d<f32>) -> TriMesh3d<f32> {
    let key = |v: &Vector3<f32>| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
    let mut order: Vec<usize> = (0..mesh.vertices.len()).collect();
    order.par_sort_by_key(|&i| key(&mesh.vertices[i]));
    let mut new_index = vec![0usize; order.len()];
    for (n, &i) in order.iter().enumerate() {
        new_index[i] = n;
    }
    let mut triangles: Vec<[usize; 3]> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| new_index[i]);
            if a <= b && a <= c {
                [a, b, c]
            } else if b <= a && b <= c {
                [b, c, a]
            } else {
                [c, a, b]
            }
        })
        .collect();
    triangles.par_sort_unstable();
    TriMesh3d { vertices: order.iter().map(|&i| mesh.vertices[i]).collect(), triangles }
}

impl SurfaceMesh {
    /// Number of edges used by exactly one triangle, and by more than two: a closed manifold
    /// surface has none of either.
    pub fn open_edges(&self) -> (usize, usize) {
        let mut edges: Vec<(u32, u32)> =
            self.triangles.iter().flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]).map(|(a, b)| (a.min(b), a.max(b))).collect();
        edges.sort_unstable();
        let (mut boundary, mut non_manifold) = (0, 0);
        let mut i = 0;
        while i < edges.len() {
            let j = edges[i..].iter().position(|e| *e != edges[i]).map_or(edges.len(), |k| i + k);
            match j - i {
                1 => boundary += 1,
                2 => {}
                _ => non_manifold += 1,
            }
            i = j;
        }
        (boundary, non_manifold)
    }

    /// Enclosed volume, m^3 (divergence theorem; positive for outward-facing triangles).
    pub fn volume(&self) -> f64 {
        let p = |i: u32| {
            let v = self.vertices[i as usize];
            [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])]
        };
        self.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
                a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
            })
            .sum::<f64>()
            / 6.0
    }

    /// Axis-aligned bounds of the vertices, m (`None` for an empty mesh).
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.vertices.first()?;
        Some(self.vertices.iter().fold((first, first), |(lo, hi), v| {
            (std::array::from_fn(|k| lo[k].min(v[k])), std::array::from_fn(|k| hi[k].max(v[k])))
        }))
    }
}

/// Encodes `mesh` of frame `frame` (simulated time `time`, s) in `format`.
pub fn encode(format: MeshFormat, mesh: &SurfaceMesh, frame: u32, time: f64) -> Vec<u8> {
    match format {
        MeshFormat::Obj => encode_obj(mesh, frame, time),
        MeshFormat::Ply => encode_ply(mesh, frame, time),
        MeshFormat::Vtk => encode_vtk(mesh, frame, time),
    }
}

/// Wavefront OBJ: `v`, `vn` per vertex, `f a//a b//b c//c` per triangle (1-based).
pub fn encode_obj(mesh: &SurfaceMesh, frame: u32, time: f64) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = String::with_capacity(64 + mesh.vertices.len() * 70 + mesh.triangles.len() * 40);
    let _ = writeln!(s, "# tidal surface mesh frame {frame} time {time}");
    let _ = writeln!(s, "# {} vertices, {} triangles", mesh.vertices.len(), mesh.triangles.len());
    for v in &mesh.vertices {
        let _ = writeln!(s, "v {} {} {}", v[0], v[1], v[2]);
    }
    for n in &mesh.normals {
        let _ = writeln!(s, "vn {} {} {}", n[0], n[1], n[2]);
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| i + 1);
        let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
    }
    s.into_bytes()
}

/// Binary little-endian PLY: vertex float x y z nx ny nz; face list uchar uint vertex_indices.
pub fn encode_ply(mesh: &SurfaceMesh, frame: u32, time: f64) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment tidal surface mesh frame {frame} time {time}\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.triangles.len()
    );
    let mut out = Vec::with_capacity(header.len() + mesh.vertices.len() * 24 + mesh.triangles.len() * 13);
    out.extend_from_slice(header.as_bytes());
    for (v, n) in mesh.vertices.iter().zip(&mesh.normals) {
        for x in v.iter().chain(n) {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}

/// Legacy binary VTK (big-endian) POLYDATA: POINTS, POLYGONS, POINT_DATA normals.
pub fn encode_vtk(mesh: &SurfaceMesh, frame: u32, time: f64) -> Vec<u8> {
    let (n, m) = (mesh.vertices.len(), mesh.triangles.len());
    let mut out = Vec::with_capacity(256 + n * 24 + m * 16);
    out.extend_from_slice(
        format!("# vtk DataFile Version 4.2\ntidal surface mesh frame {frame} time {time}\nBINARY\nDATASET POLYDATA\nPOINTS {n} float\n")
            .as_bytes(),
    );
    for x in mesh.vertices.iter().flatten() {
        out.extend_from_slice(&x.to_be_bytes());
    }
    out.extend_from_slice(format!("\nPOLYGONS {m} {}\n", 4 * m).as_bytes());
    for t in &mesh.triangles {
        out.extend_from_slice(&3i32.to_be_bytes());
        for i in t {
            out.extend_from_slice(&i.to_be_bytes());
        }
    }
    out.extend_from_slice(format!("\nPOINT_DATA {n}\nNORMALS normals float\n").as_bytes());
    for x in mesh.normals.iter().flatten() {
        out.extend_from_slice(&x.to_be_bytes());
    }
    out.push(b'\n');
    out
}

/// `<dir>/<scene>/mesh`.
pub fn mesh_dir(scene: &Scene) -> PathBuf {
    super::list::run_dir(scene).join("mesh")
}

struct Job {
    frame: u32,
    time: f64,
    pos: Vec<[f32; 3]>,
}

/// The surface meshes of a run, reconstructed and written on a background thread (the
/// reconstruction itself runs on rayon's pool).
pub struct MeshCache {
    dir: PathBuf,
    settings: MeshSettings,
    schedule: ExportSchedule,
    writer: Option<BackgroundWriter<Job>>,
    first: u32,
    /// Reconstruction time over the run, ns (for the summary: the work runs behind the frames,
    /// so it has no row in the per-frame stage table).
    total_ns: Arc<AtomicU64>,
}

impl MeshCache {
    pub fn new(dir: PathBuf, settings: MeshSettings, schedule: ExportSchedule) -> Self {
        MeshCache { dir, settings, schedule, writer: None, first: 0, total_ns: Arc::new(AtomicU64::new(0)) }
    }

    /// The mesh output `scene` asks for.
    pub fn from_scene(scene: &Scene) -> Self {
        MeshCache::new(mesh_dir(scene), MeshSettings::from_scene(scene), ExportSchedule::from_output(&scene.output))
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Frames fully written so far.
    pub fn frames_written(&self) -> usize {
        self.writer.as_ref().map(|w| w.written()).unwrap_or(0)
    }

    fn start(&mut self, first: u32) -> Result<()> {
        if self.writer.is_some() {
            return Ok(());
        }
        prepare_dir(&self.dir)?;
        let (dir, settings) = (self.dir.clone(), self.settings.clone());
        let total = Arc::clone(&self.total_ns);
        let format = settings.cfg.format;
        self.writer = Some(BackgroundWriter::start("mesh", 1, 1, first, move |frame, job: Job| {
            let t0 = Instant::now();
            let mesh = reconstruct(&job.pos, &settings).map_err(|e| TidalError::Other(format!("frame {}: {e}", job.frame)))?;
            total.fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
            let name = FrameName::new(frame, format.frame_file()).to_string();
            write_atomic(&dir.join(name), &encode(format, &mesh, job.frame, job.time))
        })?);
        self.first = first;
        Ok(())
    }

}

impl Output for MeshCache {
    fn describe(&self) -> String {
        format!("{} surface meshes in {}", self.settings.cfg.format.as_str().to_uppercase(), self.dir.display())
    }

    fn place(&self) -> Place<'_> {
        Place::Folder(&self.dir, Kind::Mesh)
    }

    fn begin(&mut self, run: &RunStart<'_>) -> Result<()> {
        self.start(run.first_frame)
    }

    fn wants_particles(&self, frame: u32) -> bool {
        self.schedule.picks(frame)
    }

    fn frame(&mut self, frame: &FrameData<'_>) -> Result<()> {
        let f = frame.info.frame;
        if !self.schedule.picks(f) {
            self.start(f)?;
            if let Some(w) = &self.writer {
                w.check()?;
                w.skip(f);
            }
            return Ok(());
        }
        let particles =
            frame.particles.ok_or_else(|| TidalError::Other(format!("frame {f}: the mesh output got no particle data")))?;
        self.start(f)?;
        let job = Job { frame: f, time: frame.info.time, pos: particles.pos.clone() };
        match &self.writer {
            Some(w) => w.send(f, job),
            None => Err(TidalError::Other(format!("mesh output {} is not running", self.dir.display()))),
        }
    }

    fn completed(&self) -> u32 {
        self.writer.as_ref().map(|w| w.completed()).unwrap_or(self.first)
    }

    fn finish(&mut self) -> Result<()> {
        match self.writer.as_mut() {
            Some(w) => w.finish(),
            None => Ok(()),
        }
    }

    fn notes(&self) -> Vec<String> {
        let n = self.frames_written();
        let mean = if n > 0 { format!(", {:.0} ms per frame to reconstruct", self.total_ns.load(Ordering::Relaxed) as f64 / 1e6 / n as f64) } else { String::new() };
        vec![format!("surface meshes ({}): {n} frames in {}{mean}", self.settings.cfg.format, self.dir.display())]
    }
}

impl MeshFormat {
    /// The frame file kind (and extension) of this format.
    pub fn frame_file(self) -> FrameFile {
        match self {
            MeshFormat::Obj => FrameFile::Obj,
            MeshFormat::Ply => FrameFile::Ply,
            MeshFormat::Vtk => FrameFile::Vtk,
        }
    }
}

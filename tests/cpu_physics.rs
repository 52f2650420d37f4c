//! Whole-pipeline checks of the CPU twin: the neighbour search against brute force, the sort,
//! momentum in free fall, eq. (4) normals and classes, spray, determinism, non-finite flags.

mod common;

use common::box_params;
use tidal::cpu::cells::cells;
use tidal::cpu::integrate::integrate_checked;
use tidal::cpu::kernel::{kernel_consts, lattice_mass};
use tidal::cpu::normals::{CLASS_INTERIOR, CLASS_SPRAY, CLASS_SURFACE};
use tidal::cpu::ranges::ranges;
use tidal::cpu::sort::sort;
use tidal::cpu::{
    cells::cell_coord, for_each_neighbour, neighbour_cells, CpuSim, FLAG_DENSITY, FLAG_INTEGRATE,
    FLAG_NORMALS,
};
use tidal::gpu::types::SimParams;


/// Lattice block `nx * ny * nz` at `origin + spacing * (i, j, k)`, x fastest.
fn lattice(origin: [f32; 3], n: [usize; 3], s: f32) -> Vec<[f32; 4]> {
    let mut v = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                v.push([
                    origin[0] + s * i as f32,
                    origin[1] + s * j as f32,
                    origin[2] + s * k as f32,
                    0.0,
                ]);
            }
        }
    }
    v
}

/// splitmix64: a tiny deterministic generator for test inputs.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn len3(v: [f32; 4]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Angle in degrees between the xyz part of `n` and unit vector `u`.
fn angle_deg(n: [f32; 4], u: [f32; 3]) -> f32 {
    let c = (n[0] * u[0] + n[1] * u[1] + n[2] * u[2]) / len3(n);
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

/// Random particles in the domain, with some exactly on walls, corners and duplicated.
fn random_particles(p: &SimParams, n: usize, seed: u64) -> Vec<[f32; 4]> {
    let mut rng = Rng(seed);
    let (lo, hi) = (p.domain_min, p.domain_max);
    let mut pos: Vec<[f32; 4]> = (0..n)
        .map(|_| {
            let mut x = [0.0f32; 4];
            for a in 0..3 {
                x[a] = lo[a] + (hi[a] - lo[a]) * rng.unit();
            }
            x
        })
        .collect();
    for (i, x) in pos.iter_mut().enumerate().take(200) {
        // 0..100 on one wall, 100..150 on an edge, 150..200 on a corner.
        let walls = if i < 100 { 1 } else if i < 150 { 2 } else { 3 };
        for w in 0..walls {
            let a = (i + w) % 3;
            x[a] = if (i / 3) % 2 == 0 { lo[a] } else { hi[a] };
        }
    }
    for i in 200..210 {
        pos[i] = pos[i + 300];
    }
    pos
}

#[test]
fn neighbour_search_matches_brute_force() {
    // A domain whose extent is not a multiple of h on x and z, and exactly 6 h on y.
    for (min, max) in [([-0.3f32, 0.0, 0.1], [0.71f32, 0.3, 0.43]), ([0.0; 3], [0.2; 3])] {
        let p = box_params(min, max, 0.025, 2.0, true);
        let n = 2000;
        let pos = random_particles(&p, n, 0x5eed ^ max[0].to_bits() as u64);
        let vel = vec![[0.0; 4]; n];
        let id: Vec<u32> = (0..n as u32).collect();
        let keys = cells(&p, &pos);
        let s = sort(&p, &keys, &pos, &vel, &id);
        let r = ranges(&p, &s.count, &s.offset);
        let h2 = p.h * p.h;
        let mut total = 0usize;
        for k in 0..n {
            let xi = [s.pos_s[k][0], s.pos_s[k][1], s.pos_s[k][2]];
            // The explicit loop over neighbour_cells and ranges ...
            let mut grid: Vec<u32> = Vec::new();
            for c in neighbour_cells(&p, cell_coord(&p, xi)) {
                let [a, b] = r[c as usize];
                for j in a..b {
                    let xj = s.pos_s[j as usize];
                    let d = [xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]];
                    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < h2 {
                        grid.push(s.perm[j as usize]);
                    }
                }
            }
            // ... visits the same slots in the same order as for_each_neighbour ...
            let mut visited = Vec::new();
            for_each_neighbour(&p, &s.pos_s, &r, xi, |j, _, _| visited.push(s.perm[j]));
            assert_eq!(grid, visited, "slot {k}");
            // ... and finds exactly the brute-force set.
            let i = s.perm[k] as usize;
            let x = pos[i];
            let mut brute: Vec<u32> = (0..n)
                .filter(|&j| {
                    let y = pos[j];
                    let d = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
                    d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < h2
                })
                .map(|j| j as u32)
                .collect();
            grid.sort_unstable();
            brute.sort_unstable();
            assert_eq!(grid, brute, "particle {i} at {x:?}");
            total += grid.len();
        }
        assert!(total > 4 * n, "too few neighbours to be a test: {total}");
    }
}

#[test]
fn sort_is_a_stable_permutation() {
    let p = box_params([0.0; 3], [0.37, 0.2, 0.29], 0.02, 2.0, true);
    let n = 3000;
    let pos = random_particles(&p, n, 7);
    let vel: Vec<[f32; 4]> = (0..n).map(|i| [i as f32, 0.0, 0.0, 0.0]).collect();
    let id: Vec<u32> = (0..n as u32).map(|i| i * 3 + 1).collect();
    let keys = cells(&p, &pos);
    assert!(keys.iter().all(|&k| k < p.grid_dims[3]));
    let s = sort(&p, &keys, &pos, &vel, &id);
    let mut seen = vec![false; n];
    for &i in &s.perm {
        assert!(!seen[i as usize], "index {i} twice");
        seen[i as usize] = true;
    }
    assert!(seen.iter().all(|&b| b));
    for k in 1..n {
        let (a, b) = (s.perm[k - 1] as usize, s.perm[k] as usize);
        assert!(keys[a] < keys[b] || (keys[a] == keys[b] && a < b), "slots {} {k}", k - 1);
    }
    for k in 0..n {
        let i = s.perm[k] as usize;
        assert_eq!((s.pos_s[k], s.vel_s[k], s.id_s[k], s.key_s[k]), (pos[i], vel[i], id[i], keys[i]));
    }
    assert_eq!(s.count.len() as u32, p.grid_dims[3]);
    assert_eq!(s.count.iter().sum::<u32>() as usize, n);
    let r = ranges(&p, &s.count, &s.offset);
    let mut run = 0;
    for (c, rc) in r.iter().enumerate() {
        assert_eq!(rc[0], run);
        run += s.count[c];
        assert_eq!(rc[1], run);
        for k in rc[0]..rc[1] {
            assert_eq!(s.key_s[k as usize], c as u32);
        }
    }
}

#[test]
fn free_fall_conserves_momentum_and_mass() {
    let s = 0.02f32;
    // Walls far away: the cube falls about 2 cm in 50 steps and starts 1 m above the floor.
    let mut p = box_params([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], s, 2.0, true);
    p.surface_tension = 0.0;
    // Compressed to 0.9 s so that pressure acts, with random velocities for viscosity.
    let pos = lattice([-0.05, 0.0, -0.05], [6, 6, 6], 0.9 * s);
    let n = pos.len();
    let mut rng = Rng(42);
    let vel: Vec<[f32; 4]> =
        (0..n).map(|_| [0.1 * (rng.unit() - 0.5), 0.1 * (rng.unit() - 0.5), 0.1 * (rng.unit() - 0.5), 0.0]).collect();
    let momentum = |v: &[[f32; 4]]| {
        let mut m = [0.0f64; 3];
        for x in v {
            for a in 0..3 {
                m[a] += f64::from(p.mass) * f64::from(x[a]);
            }
        }
        m
    };
    let p0 = momentum(&vel);
    let mut sim = CpuSim::new(p, pos, vel);
    let steps = 50;
    let mut max_p = 0.0f32;
    for _ in 0..steps {
        sim.step();
        max_p = sim.dens.iter().fold(max_p, |m, d| m.max(d[1]));
    }
    assert_eq!(sim.flags, 0);
    assert!(max_p > 1000.0, "no pressure acted: max p = {max_p} Pa");
    let t = f64::from(p.dt) * steps as f64;
    let total_mass = f64::from(p.mass) * sim.pos.len() as f64;
    let gt = total_mass * f64::from(p.gravity[1]) * t;
    let p1 = momentum(&sim.vel);
    for a in 0..3 {
        let want = p0[a] + if a == 1 { gt } else { 0.0 };
        let err = (p1[a] - want).abs() / gt.abs();
        assert!(err < 1e-4, "axis {a}: momentum {} vs {want} (relative {err})", p1[a]);
    }
    let mut ids = sim.id.clone();
    ids.sort_unstable();
    assert_eq!(ids, (0..n as u32).collect::<Vec<_>>(), "ids are not a permutation");
    assert_eq!((sim.pos.len(), sim.vel.len(), sim.dens.len()), (n, n, n));
    assert!(sim.pos.iter().all(|x| x[1] > -0.5), "the cube touched the floor");
}

/// Lattice cube of `n^3` particles analysed without walls; returns (layer, face-centre axis,
/// normal) per particle, layer = distance in lattice steps to the nearest face.
type CubeParticle = (usize, Option<(usize, f32)>, [f32; 4]);

fn analysed_cube(n: usize, threshold: f32) -> Vec<CubeParticle> {
    let s = 0.02f32;
    let mut p = box_params([0.0; 3], [1.0; 3], s, 2.0, false);
    p.surface_threshold = threshold;
    let pos = lattice([0.3; 3], [n; 3], s);
    let mut sim = CpuSim::new(p, pos, vec![]);
    sim.analyse();
    assert_eq!(sim.flags, 0);
    let mut out = vec![(0, None, [0.0; 4]); n * n * n];
    for (k, &id) in sim.id.iter().enumerate() {
        let id = id as usize;
        let ijk = [id % n, (id / n) % n, id / (n * n)];
        let dist = |c: usize| c.min(n - 1 - c);
        let layer = (0..3).map(|a| dist(ijk[a])).min().unwrap_or(0);
        // Face centre: on exactly one outer face and at least 2 layers from the other faces.
        let mut face = None;
        let on: Vec<usize> = (0..3).filter(|&a| dist(ijk[a]) == 0).collect();
        if on.len() == 1 && (0..3).filter(|&a| a != on[0]).all(|a| dist(ijk[a]) >= 2) {
            let a = on[0];
            face = Some((a, if ijk[a] == 0 { -1.0 } else { 1.0 }));
        }
        out[id] = (layer, face, sim.normal[k]);
    }
    out
}

#[test]
fn lattice_cube_normals_and_classes() {
    let n = 12;
    let cube = analysed_cube(n, 0.35);
    let mut stats: Vec<(f32, f32, f64, usize)> = vec![(f32::MAX, 0.0, 0.0, 0); 3];
    let mut face_stats = (f32::MAX, 0.0f32);
    for &(layer, face, nv) in &cube {
        let m = len3(nv);
        let st = &mut stats[layer.min(2)];
        st.0 = st.0.min(m);
        st.1 = st.1.max(m);
        st.2 += f64::from(m);
        st.3 += 1;
        if let Some((a, sign)) = face {
            let mut u = [0.0f32; 3];
            u[a] = sign;
            let ang = angle_deg(nv, u);
            assert!(ang < 10.0, "face-centre normal {nv:?} is {ang} deg off {u:?}");
            assert_eq!(nv[3], CLASS_SURFACE, "face-centre particle not surface: {nv:?}");
            face_stats = (face_stats.0.min(m), face_stats.1.max(m));
        }
        if layer >= 2 {
            assert!(m < 1e-3, "interior |n| = {m}");
            assert_eq!(nv[3], CLASS_INTERIOR);
        }
    }
    for (name, st) in ["outermost", "second", "interior (>= 2 in)"].iter().zip(&stats) {
        println!("|n| {name:>20}: min {:.4} mean {:.4} max {:.4} ({} particles)", st.0, st.2 / st.3 as f64, st.1, st.3);
    }
    println!("|n| face centres: min {:.4} max {:.4}", face_stats.0, face_stats.1);
    // The second layer's |n| decides whether it counts as surface.
    let second_surface = cube.iter().filter(|c| c.0 == 1 && c.2[3] == CLASS_SURFACE).count();
    println!("second layer classified surface at 0.35: {second_surface} of {}", stats[1].3);
}

#[test]
fn lone_particle_is_spray() {
    for walls in [false, true] {
        let p = box_params([0.0; 3], [0.2; 3], 0.02, 2.0, walls);
        // One particle on the floor corner (walls within h) and one far from it.
        let pos = vec![[0.0, 0.0, 0.0, 1.0], [0.1, 0.1, 0.1, 1.0]];
        let mut sim = CpuSim::new(p, pos, vec![]);
        sim.analyse();
        assert_eq!(sim.flags, 0);
        for nv in &sim.normal {
            assert_eq!(*nv, [0.0, -1.0e9, 0.0, CLASS_SPRAY], "walls {walls}");
        }
        sim.step();
        assert_eq!(sim.flags, 0);
    }
}

#[test]
fn floor_layer_normals() {
    let s = 0.02f32;
    let (nx, ny) = (12usize, 4usize);
    // The layer fills the box horizontally (side walls s/2 from the outer columns), so only the
    // top is a free surface. "Inner" columns are at least 2 columns from the side walls.
    let w = nx as f32 * s;
    for walls in [true, false] {
        let p = box_params([0.0; 3], [w, 0.5, w], s, 2.0, walls);
        let pos = lattice([0.5 * s, 0.5 * s, 0.5 * s], [nx, ny, nx], s);
        let mut sim = CpuSim::new(p, pos, vec![]);
        sim.analyse();
        assert_eq!(sim.flags, 0);
        // Per layer and (inner, edge) columns: min |n|, max |n|, max angle to +y.
        let mut stats = vec![[(f32::MAX, 0.0f32, 0.0f32); 2]; ny];
        let mut false_surface = 0;
        for (k, &id) in sim.id.iter().enumerate() {
            let id = id as usize;
            let (i, j, kz) = (id % nx, (id / nx) % ny, id / (nx * ny));
            let inner = [i, kz].iter().all(|&c| c >= 2 && c + 2 < nx);
            let nv = sim.normal[k];
            let (m, ang) = (len3(nv), angle_deg(nv, [0.0, 1.0, 0.0]));
            let e = &mut stats[j][usize::from(!inner)];
            *e = (e.0.min(m), e.1.max(m), e.2.max(ang));
            if walls && j == ny - 1 && inner {
                assert!(ang < 10.0, "top normal {nv:?} at column ({i}, {kz}) is {ang} deg off +y");
                assert_eq!(nv[3], CLASS_SURFACE);
            }
            if j < ny - 1 && nv[3] == CLASS_SURFACE {
                false_surface += 1;
            }
            if walls && j == 0 && inner {
                assert_eq!(nv[3], CLASS_INTERIOR, "bottom-layer normal {nv:?} at column ({i}, {kz})");
            }
        }
        for (j, e) in stats.iter().enumerate() {
            println!(
                "walls {walls}: layer {j} inner |n| {:.4}..{:.4} (max {:.1} deg off +y), edge |n| {:.4}..{:.4} (max {:.1} deg)",
                e[0].0, e[0].1, e[0].2, e[1].0, e[1].1, e[1].2
            );
        }
        println!("walls {walls}: {false_surface} particles below the top layer classified surface at 0.35");
        if !walls {
            assert!(stats[0][0].0 > 0.35, "without walls the bottom layer should be surface");
        }
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let p = box_params([0.0; 3], [0.3, 0.3, 0.3], 0.02, 2.0, true);
    let pos = random_particles(&p, 1500, 99);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
        pool.install(|| {
            let mut sim = CpuSim::new(p, pos.clone(), vec![]);
            for _ in 0..3 {
                sim.step();
            }
            sim
        })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!((a.pos, a.vel, a.id, a.dens, a.normal), (b.pos, b.vel, b.id, b.dens, b.normal));
}

#[test]
fn non_finite_values_set_flags_and_are_not_written() {
    let p = box_params([0.0; 3], [0.3; 3], 0.02, 2.0, true);
    let pos = lattice([0.1; 3], [4, 4, 4], 0.02);
    let n = pos.len();
    let mut vel = vec![[0.0; 4]; n];
    vel[5] = [f32::NAN, 0.0, 0.0, 0.0];
    let accel = vec![[0.0, -9.81, 0.0, 0.0]; n];
    let id: Vec<u32> = (0..n as u32).collect();
    let (out, flags) = integrate_checked(&p, &pos, &vel, &accel, &id);
    assert_eq!(flags, FLAG_INTEGRATE);
    assert_eq!(out.pos[5], pos[5]);
    assert!(out.vel[5][0].is_nan());
    assert!(out.vel[4][1] < 0.0 && out.pos[4][1] < pos[4][1]);
    let (_, clean) = integrate_checked(&p, &pos, &vec![[0.0; 4]; n], &accel, &id);
    assert_eq!(clean, 0);

    let mut bad = p;
    bad.mass = f32::INFINITY;
    let mut sim = CpuSim::new(bad, pos, vec![]);
    sim.analyse();
    assert_eq!(sim.flags & (FLAG_DENSITY | FLAG_NORMALS), FLAG_DENSITY | FLAG_NORMALS);
    assert!(sim.dens.iter().all(|d| *d == [bad.rest_density, 0.0]));
    assert!(sim.normal.iter().all(|v| v[..3] == [0.0; 3]));
}

#[test]
fn helper_params_follow_the_docs() {
    let p = box_params([0.0; 3], [1.0, 0.5, 0.3], 0.02, 2.0, true);
    assert_eq!(p.grid_dims, [25, 13, 8, 25 * 13 * 8]);
    let k = kernel_consts(p.h);
    assert_eq!((p.poly6, p.spiky_grad, p.mass), (k.poly6, k.spiky_grad, lattice_mass(1000.0, 0.02, 0.04)));
    // cfl h / c = 0.4 * 0.04 / 20 = 8e-4 s -> 21 substeps of 1/1260 s at 60 fps.
    assert!((p.dt - 1.0 / 1260.0).abs() < 1e-9, "dt = {}", p.dt);
}

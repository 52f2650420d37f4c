//! Triangle-mesh files of mesh obstacles, by extension: Wavefront OBJ (`tobj`; polygons are
//! triangulated), STL binary or ASCII (`stl_io`; vertices at the same position are merged) and
//! PLY ASCII or binary (`ply-rs-bw`; `vertex` x/y/z and `face` vertex_indices, polygons fanned).
//! Each returns the raw triangles; `obstacle::check_mesh` decides whether they close a solid.

use glam::Vec3;
use ply_rs_bw::ply::Property;

use super::obstacle::{load_obj, mesh_err, SolidError, TriMesh};

/// The mesh formats, by lower-case extension, as error messages list them.
pub const FORMATS: &str = "Wavefront OBJ (.obj), STL (.stl, binary or ASCII), PLY (.ply, ASCII or binary)";

/// Reads the mesh file `name` (its extension picks the format) from `bytes`, checked and turned
/// the right way out as `load_obj` does.
pub fn load_mesh(name: &str, bytes: &[u8]) -> Result<TriMesh, SolidError> {
    let ext = std::path::Path::new(name).extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "obj" => load_obj(name, bytes),
        "stl" => super::obstacle::finish_mesh(name, read_stl(name, bytes)?),
        "ply" => super::obstacle::finish_mesh(name, read_ply(name, bytes)?),
        _ => Err(mesh_err(format!("{name}: not a mesh file this reads; allowed: {FORMATS}"))),
    }
}

/// STL: `stl_io` indexes the triangle soup (merging equal vertices), so closedness can be checked.
fn read_stl(name: &str, bytes: &[u8]) -> Result<TriMesh, SolidError> {
    let mut cur = std::io::Cursor::new(bytes);
    let m = stl_io::read_stl(&mut cur).map_err(|e| mesh_err(format!("{name}: not a readable STL file: {e}")))?;
    let verts = m.vertices.iter().map(|v| Vec3::from(v.0)).collect();
    let mut tris = Vec::with_capacity(m.faces.len());
    for f in &m.faces {
        let t = f.vertices.map(|i| u32::try_from(i).unwrap_or(u32::MAX));
        if t.iter().any(|&i| i as usize >= m.vertices.len()) {
            return Err(mesh_err(format!("{name}: a triangle names a vertex the file does not have")));
        }
        tris.push(t);
    }
    Ok(TriMesh { verts, tris })
}

/// A PLY property as a number (coordinates and indices of any scalar type).
fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(x) => f64::from(x),
        Property::UChar(x) => f64::from(x),
        Property::Short(x) => f64::from(x),
        Property::UShort(x) => f64::from(x),
        Property::Int(x) => f64::from(x),
        Property::UInt(x) => f64::from(x),
        Property::Float(x) => f64::from(x),
        Property::Double(x) => x,
        _ => return None,
    })
}

/// A PLY list property as indices.
fn indices(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
        _ => return None,
    })
}

/// PLY: the `vertex` element's x, y, z and the `face` element's `vertex_indices` (or
/// `vertex_index`); a polygon of n vertices becomes n - 2 triangles fanned from its first.
fn read_ply(name: &str, bytes: &[u8]) -> Result<TriMesh, SolidError> {
    let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
    let mut cur = std::io::Cursor::new(bytes);
    let ply = parser.read_ply(&mut cur).map_err(|e| mesh_err(format!("{name}: not a readable PLY file: {e}")))?;
    let empty = Vec::new();
    let vertex = ply.payload.get("vertex").unwrap_or(&empty);
    let mut verts = Vec::with_capacity(vertex.len());
    for (i, v) in vertex.iter().enumerate() {
        let c = |k: &str| v.get(k).and_then(scalar);
        match (c("x"), c("y"), c("z")) {
            (Some(x), Some(y), Some(z)) => verts.push(Vec3::new(x as f32, y as f32, z as f32)),
            _ => return Err(mesh_err(format!("{name}: vertex {} has no numeric x, y and z", i + 1))),
        }
    }
    let mut tris = Vec::new();
    for (i, f) in ply.payload.get("face").unwrap_or(&empty).iter().enumerate() {
        let list = f.get("vertex_indices").or_else(|| f.get("vertex_index")).and_then(indices);
        let Some(list) = list else { return Err(mesh_err(format!("{name}: face {} has no vertex_indices list", i + 1))) };
        if list.iter().any(|&k| k < 0 || k as usize >= verts.len()) || list.len() < 3 {
            return Err(mesh_err(format!("{name}: face {} names vertices {list:?}; allowed: 3 or more of 0..{}", i + 1, verts.len())));
        }
        for k in 1..list.len() - 1 {
            tris.push([list[0] as u32, list[k] as u32, list[k + 1] as u32]);
        }
    }
    Ok(TriMesh { verts, tris })
}

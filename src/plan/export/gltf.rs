//! The export model as one glTF 2.0 document (`.gltf` with a `.bin` beside it, or one
//! `.glb`). The scene's root node scales the mesh's millimetres to glTF's metres;
//! under it one node per view (trunk, strategies), and under each view one node and
//! mesh per region and per operation's cut surface. A region node's `extras` hold its
//! code, stable id, volume (mL), tets, whether it is resected, and its view; a cut
//! node's the operation and its area. Materials carry the client's colours (cuts
//! translucent, as the client draws tool gizmos).
//!
//! Written to pass the Khronos glTF validator without warnings: every accessor,
//! view, mesh and material is used, POSITION accessors have `min`/`max` of the f32
//! values written, every buffer view is 4-byte aligned and has its target, and no
//! normals are written (viewers compute flat ones, as the spec requires).

use super::{ExportModel, ExportView};
use crate::geom::TriSurface;
use serde_json::{json, Value};

/// glTF's `FLOAT` and `UNSIGNED_INT` component types, buffer-view targets, mode.
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const TRIANGLES: u32 = 4;

/// The document under construction: its JSON arrays and the binary buffer.
#[derive(Default)]
struct Doc {
    nodes: Vec<Value>,
    meshes: Vec<Value>,
    materials: Vec<([f32; 4], Value)>,
    accessors: Vec<Value>,
    views: Vec<Value>,
    bin: Vec<u8>,
}

impl Doc {
    /// Appends `bytes` as a buffer view with `target`; returns its index.
    fn view(&mut self, bytes: &[u8], target: u32) -> usize {
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": self.bin.len(),
            "byteLength": bytes.len(),
            "target": target,
        }));
        self.bin.extend_from_slice(bytes);
        self.views.len() - 1
    }

    /// The material of colour `color` (one per colour); translucent colours blend
    /// and show both faces.
    fn material(&mut self, color: [f32; 4], name: &str) -> usize {
        if let Some(i) = self.materials.iter().position(|(c, _)| *c == color) {
            return i;
        }
        let mut m = json!({
            "name": name,
            "pbrMetallicRoughness": {
                "baseColorFactor": color,
                "metallicFactor": 0.0,
                "roughnessFactor": 0.7,
            },
        });
        if color[3] < 1.0 {
            m["alphaMode"] = json!("BLEND");
            m["doubleSided"] = json!(true);
        }
        self.materials.push((color, m));
        self.materials.len() - 1
    }

    /// Adds `s` as a mesh of one triangle primitive; returns the mesh index, or an
    /// error naming a coordinate that does not fit an f32.
    fn mesh(&mut self, name: &str, s: &TriSurface, material: usize) -> Result<usize, String> {
        let mut pos = Vec::with_capacity(12 * s.positions.len());
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in &s.positions {
            for k in 0..3 {
                let v = p[k] as f32;
                if !v.is_finite() {
                    return Err(format!(
                        "{name}: coordinate {} does not fit a glTF float",
                        p[k]
                    ));
                }
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
                pos.extend_from_slice(&v.to_le_bytes());
            }
        }
        let idx: Vec<u8> = s
            .triangles
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let pv = self.view(&pos, ARRAY_BUFFER);
        let iv = self.view(&idx, ELEMENT_ARRAY_BUFFER);
        let a = self.accessors.len();
        self.accessors.push(json!({
            "bufferView": pv, "componentType": FLOAT, "count": s.positions.len(),
            "type": "VEC3", "min": lo, "max": hi,
        }));
        self.accessors.push(json!({
            "bufferView": iv, "componentType": UNSIGNED_INT,
            "count": 3 * s.triangles.len(), "type": "SCALAR",
        }));
        self.meshes.push(json!({
            "name": name,
            "primitives": [{
                "attributes": { "POSITION": a }, "indices": a + 1,
                "material": material, "mode": TRIANGLES,
            }],
        }));
        Ok(self.meshes.len() - 1)
    }

    /// Adds a node; returns its index.
    fn node(&mut self, node: Value) -> usize {
        self.nodes.push(node);
        self.nodes.len() - 1
    }

    /// A node with the mesh of `s` in `material`, named `name`, with `extras` (the
    /// view's name and index added); returns the node.
    fn part(
        &mut self,
        (name, s, material): (&str, &TriSurface, usize),
        v: &ExportView,
        mut extras: Value,
    ) -> Result<usize, String> {
        let mesh = self.mesh(name, s, material)?;
        extras["strategy"] = json!(v.name);
        extras["strategy_index"] = json!(v.strategy);
        Ok(self.node(json!({ "name": name, "mesh": mesh, "extras": extras })))
    }

    /// The nodes and meshes of one view; returns the view's node.
    fn add_view(&mut self, v: &ExportView) -> Result<usize, String> {
        let mut children = Vec::new();
        for r in &v.regions {
            let name = format!("{} region {}", v.name, r.code);
            let material = self.material(r.color, &format!("region {}", r.code));
            let extras = json!({
                "kind": "region", "code": r.code, "region_id": r.id,
                "volume_ml": r.volume_ml, "tets": r.tets, "resected": r.resected,
                "visibility": r.visibility,
            });
            children.push(self.part((&name, &r.surface, material), v, extras)?);
        }
        for c in &v.cuts {
            let name = format!("{} cut o{}", v.name, c.op_id);
            let material = self.material(crate::plan::colors::GIZMO_COLOR, "cut surface");
            let extras = json!({
                "kind": "cut", "operation": c.op, "operation_id": c.op_id, "area_cm2": c.area_cm2,
            });
            children.push(self.part((&name, &c.surface, material), v, extras)?);
        }
        Ok(self.node(json!({
            "name": v.name,
            "children": children,
            "extras": { "kind": "strategy", "strategy": v.name, "strategy_index": v.strategy },
        })))
    }
}

/// The glTF JSON of `m` and its binary buffer; `uri` names the buffer's file (a
/// `.gltf`), `None` for the GLB's own chunk.
pub fn document(m: &ExportModel, uri: Option<&str>) -> Result<(String, Vec<u8>), String> {
    let mut d = Doc::default();
    let views = m
        .views
        .iter()
        .map(|v| d.add_view(v))
        .collect::<Result<Vec<_>, _>>()?;
    let root = d.node(json!({
        "name": "resect plan",
        "scale": [0.001, 0.001, 0.001],
        "children": views,
        "extras": { "units": "mesh millimetres, scaled to metres by this node" },
    }));
    let mut buffer = json!({ "byteLength": d.bin.len() });
    if let Some(u) = uri {
        buffer["uri"] = json!(u);
    }
    let doc = json!({
        "asset": { "version": "2.0", "generator": concat!("resect ", env!("CARGO_PKG_VERSION")) },
        "scene": 0,
        "scenes": [{ "name": "plan", "nodes": [root] }],
        "nodes": d.nodes,
        "meshes": d.meshes,
        "materials": d.materials.into_iter().map(|(_, m)| m).collect::<Vec<_>>(),
        "accessors": d.accessors,
        "bufferViews": d.views,
        "buffers": [buffer],
    });
    Ok((doc.to_string(), d.bin))
}

/// `m` as one GLB file.
pub fn glb(m: &ExportModel) -> Result<Vec<u8>, String> {
    let (json, bin) = document(m, None)?;
    Ok(crate::mesh::io::gltf::glb_container(json, bin))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra_model() -> ExportModel {
        let surface = TriSurface {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        ExportModel {
            views: vec![ExportView {
                strategy: None,
                name: "Trunk".into(),
                slug: "trunk".into(),
                mask: 0,
                regions: vec![super::super::ExportRegion {
                    key: 0,
                    code: "*".into(),
                    id: "*".into(),
                    resected: false,
                    visibility: crate::plan::Visibility::Shown,
                    tets: 1,
                    volume_ml: 1.0 / 6000.0,
                    color: crate::plan::colors::region_color(0),
                    surface,
                }],
                cuts: Vec::new(),
            }],
        }
    }

    #[test]
    fn the_glb_reads_back_as_the_region_surface() {
        let bytes = glb(&tetra_model()).unwrap();
        let s = crate::mesh::io::surface_from_bytes(crate::mesh::io::SurfaceFormat::Glb, &bytes)
            .unwrap();
        assert_eq!(s.triangles.len(), 4);
        // The root node's scale: millimetres to metres.
        assert!((s.volume() - 1e-9 / 6.0).abs() < 1e-15, "{}", s.volume());
    }

    #[test]
    fn a_coordinate_beyond_f32_is_named() {
        let mut m = tetra_model();
        m.views[0].regions[0].surface.positions[1][0] = 1e39;
        let e = document(&m, None).unwrap_err();
        assert!(
            e.contains("Trunk region *") && e.contains("does not fit"),
            "{e}"
        );
    }
}

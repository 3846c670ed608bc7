//! Mesh and surface file formats.
//!
//! Tet meshes: Gmsh `.msh` 2.2 / 4.1 (ASCII and binary), TetGen `.node`/`.ele`,
//! Medit `.mesh`, VTK legacy `.vtk` and XML `.vtu`. Triangle surfaces: STL (ASCII
//! and binary), OBJ, PLY, glTF/GLB. Every parser reports bad input with the file,
//! the line (or byte offset) and what was expected, and never panics.
//!
//! | format | read | write | materials / codes |
//! |---|---|---|---|
//! | `.msh` | 2.2 and 4.1, ASCII and binary | 4.1 ASCII (default) and binary, 2.2 ASCII and binary | one physical group per (material, code), named `material=<id> code=<bits>` (2.2 and 4.1); else the physical tag, else the elementary |
//! | `.node`/`.ele` | 0- or 1-based, attributes, markers | 1-based | first attribute; codes as a second one (marked by a comment) |
//! | `.mesh` | ASCII Medit | ASCII | tet reference; with codes one reference per (material, code), explained in `# resect-group` comments |
//! | `.vtk` | legacy ASCII and big-endian binary, classic and 5.x cells, dataset field data | 4.2 ASCII or binary | materials as for `.vtu`; `code` (`int`, or `long` past 31 bits) |
//! | `.vtu` | inline `ascii` and base64 `binary`, appended raw and base64; zlib, LZ4, LZMA | both | materials from `material`, `gmsh:physical`, `CellEntityIds`, `medit:ref` or `tetgen:ref`; `code` Int64 |
//! | `.stl` | ASCII and binary (by size) | binary (default) and ASCII | — |
//! | `.obj` | `v`/`f`, polygons, negative indices | yes | — |
//! | `.ply` | ASCII, binary LE/BE | binary LE (default) and ASCII | — |
//! | `.gltf`/`.glb` | BIN chunk, `data:` URIs, relative files | both (f32) | — |
//! | `.vtp` (centerlines) | `<Lines>` polylines, encoded as `.vtu` arrays are; radius from `Radius`, `MaximumInscribedSphereRadius` or `radius` point data | ASCII, base64, zlib | — |
//!
//! Each format lives in its own module with `read`/`write` functions on byte
//! slices; this module attaches file names to errors, dispatches by extension and
//! turns raw arrays into a [`TetMesh`] through [`TetMesh::from_parts`] (which
//! orients tets and drops unused vertices).

pub(crate) mod common;
pub mod gltf;
mod groups;
mod legend;
pub mod medit;
pub mod msh;
pub mod obj;
pub mod ply;
pub mod stl;
pub mod tetgen;
pub mod vtk;
pub mod vtp;
pub mod vtu;
mod vtu_blocks;

use crate::geom::{TriSurface, P3};
use crate::mesh::{LoadReport, MeshError, TetMesh};
use common::PErr;
pub use legend::{Legend, RegionLegend};
use std::path::{Path, PathBuf};
use thiserror::Error;
pub use vtp::{Centerline, VtpEncoding};

/// Where in a file a problem is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// 1-based line of a text file.
    Line(usize),
    /// Byte offset in a binary file.
    Byte(usize),
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::Line(l) => write!(f, "line {l}"),
            Location::Byte(b) => write!(f, "byte {b}"),
        }
    }
}

/// Errors reading or writing mesh files.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum IoError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The content does not match the format.
    #[error("{}: {at}: {msg}", path.display())]
    Parse {
        /// File.
        path: PathBuf,
        /// Where.
        at: Location,
        /// What was found and what was expected.
        msg: String,
    },
    /// The extension names no supported format.
    #[error("{}: unsupported file type; expected one of {expected}", path.display())]
    UnknownFormat {
        /// File.
        path: PathBuf,
        /// The supported extensions.
        expected: &'static str,
    },
    /// The mesh cannot be written in the chosen format.
    #[error("{}: cannot write: {msg}", path.display())]
    Unsupported {
        /// File.
        path: PathBuf,
        /// Why.
        msg: String,
    },
    /// Several tets use the same four vertices: a mesh loaded this way would count
    /// their volume twice.
    #[error("{}: {count} tet(s) repeat another tet's four vertices (first: tets {} and {} in file order); \
             expected each tet once. A Gmsh 2.2 file whose elements carry several physical tags lists every \
             element once per tag: resave it with one physical group per element, or run `resect mesh validate` \
             for the full check", path.display(), first.0, first.1)]
    DuplicateTets {
        /// File.
        path: PathBuf,
        /// How many tets repeat an earlier one.
        count: usize,
        /// The first repeated pair (0-based tet indices in file order).
        first: (u32, u32),
    },
    /// The parsed arrays do not form a valid mesh.
    #[error("{}: {source}", path.display())]
    Mesh {
        /// File.
        path: PathBuf,
        /// Cause.
        source: MeshError,
    },
}

/// Extra per-tet data written beside the materials.
#[derive(Clone, Copy, Debug, Default)]
pub struct CellData<'a> {
    /// Region location code per tet (bit k = side of operation k).
    pub code: Option<&'a [u64]>,
    /// Operations behind the codes, i.e. the length of their report strings
    /// (0: as many characters as the largest code needs).
    pub ops: usize,
    /// What the codes mean, written into `.vtu` field data.
    pub legend: Option<&'a Legend>,
}

/// Tet-mesh extensions this build reads.
pub const TET_EXTENSIONS: &str = ".msh, .node/.ele, .mesh, .vtk, .vtu";
/// Surface extensions this build reads.
pub const SURFACE_EXTENSIONS: &str = ".stl, .obj, .ply, .gltf, .glb";
/// Centerline extensions this build reads.
pub const CENTERLINE_EXTENSIONS: &str = ".vtp";

/// Name used in errors of the in-memory readers.
pub const MEMORY: &str = "<memory>";

/// Arrays read from a tet-mesh file, before [`TetMesh::from_parts`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawTetMesh {
    /// Vertex positions in file order.
    pub positions: Vec<P3>,
    /// Tets as 0-based indices into `positions`, in file order.
    pub tets: Vec<[u64; 4]>,
    /// Material per tet.
    pub materials: Vec<u32>,
    /// Region code per tet, when the file stores one.
    pub codes: Option<Vec<u64>>,
    /// Operations behind the codes when the file says (the length of the code
    /// strings in `.msh` group names and Medit comments), else 0.
    pub code_ops: usize,
    /// The operations behind the codes in their `--op` form, when the file keeps
    /// them (a partitioned `.vtu`'s legend; empty strings where it names none).
    pub code_labels: Vec<String>,
    /// Elements that are not tets (points, lines, triangles) and were skipped.
    pub ignored_elements: usize,
    /// The cell array the materials came from (`.vtk`/`.vtu`).
    pub material_array: Option<String>,
    /// Cell arrays of the file that were not used.
    pub ignored_cell_arrays: Vec<String>,
}

/// Gmsh `.msh` variants the writer can produce.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum MshFormat {
    /// 4.1 ASCII (the default: diffable and read by every Gmsh since 4.1).
    #[default]
    Ascii41,
    /// 4.1 binary little-endian (fastest to load).
    Binary41,
    /// Legacy 2.2 ASCII.
    Ascii22,
    /// Legacy 2.2 binary.
    Binary22,
}

/// Tet-mesh file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum TetFormat {
    /// Gmsh `.msh` (2.2 or 4.1, ASCII or binary; detected on read).
    Msh,
    /// Medit `.mesh`.
    Medit,
    /// VTK legacy `.vtk` (ASCII or binary; detected on read).
    Vtk,
    /// VTK XML `.vtu`.
    Vtu,
    /// TetGen `.node` + `.ele` (paths only; see [`tetgen`] for bytes).
    TetGen,
}

/// How [`write_tet_mesh_with`] encodes each format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TetWriteOptions {
    /// Variant for `.msh`.
    pub msh: MshFormat,
    /// Binary (big-endian) `.vtk` instead of ASCII.
    pub vtk_binary: bool,
    /// Base64 `binary` inline data in `.vtu` instead of ASCII.
    pub vtu_binary: bool,
    /// zlib-compressed binary `.vtu` (implies `vtu_binary`).
    pub vtu_compress: bool,
}

/// Triangle-surface file formats (read detects ASCII/binary itself).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SurfaceFormat {
    /// Binary STL (single-precision coordinates).
    StlBinary,
    /// ASCII STL (full double precision on write).
    StlAscii,
    /// Wavefront OBJ.
    Obj,
    /// Binary little-endian PLY with double coordinates.
    PlyBinary,
    /// ASCII PLY.
    PlyAscii,
    /// Binary glTF (single-precision coordinates).
    Glb,
    /// glTF JSON with the buffer embedded as a `data:` URI.
    Gltf,
}

fn ext_of(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|source| IoError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn write_bytes(path: &Path, data: &[u8]) -> Result<(), IoError> {
    std::fs::write(path, data).map_err(|source| IoError::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(crate) fn attach(path: &Path) -> impl Fn(PErr) -> IoError + '_ {
    move |e| IoError::Parse {
        path: path.to_path_buf(),
        at: e.at,
        msg: e.msg,
    }
}

fn unsupported(path: &Path) -> impl Fn(String) -> IoError + '_ {
    move |msg| IoError::Unsupported {
        path: path.to_path_buf(),
        msg,
    }
}

fn tet_format_of(path: &Path) -> Result<TetFormat, IoError> {
    Ok(match ext_of(path).as_str() {
        "msh" => TetFormat::Msh,
        "mesh" => TetFormat::Medit,
        "vtk" => TetFormat::Vtk,
        "vtu" => TetFormat::Vtu,
        "node" | "ele" => TetFormat::TetGen,
        _ => {
            return Err(IoError::UnknownFormat {
                path: path.to_path_buf(),
                expected: TET_EXTENSIONS,
            })
        }
    })
}

/// Parses tet-mesh bytes of a single-file format; errors name `path`.
pub fn parse_tet_mesh(format: TetFormat, data: &[u8], path: &Path) -> Result<RawTetMesh, IoError> {
    let r = match format {
        // Only the .msh reader reports progress (the format big meshes come in).
        TetFormat::Msh => msh::read(
            data,
            &common::Progress::new(data.len(), &path.display().to_string()),
        ),
        TetFormat::Medit => medit::read(data),
        TetFormat::Vtk => vtk::read(data),
        TetFormat::Vtu => vtu::read(data),
        TetFormat::TetGen => {
            return Err(IoError::Unsupported {
                path: path.to_path_buf(),
                msg: "TetGen meshes are two files; use tetgen::from_bytes(node, ele)".into(),
            })
        }
    };
    r.map_err(attach(path))
}

/// Parses in-memory tet-mesh bytes (errors name [`MEMORY`]).
pub fn tet_mesh_from_bytes(format: TetFormat, data: &[u8]) -> Result<RawTetMesh, IoError> {
    parse_tet_mesh(format, data, Path::new(MEMORY))
}

/// Reads the raw arrays of a tet-mesh file (for `.node`/`.ele`, both files).
pub fn read_tet_mesh_raw(path: &Path) -> Result<RawTetMesh, IoError> {
    let format = tet_format_of(path)?;
    if format == TetFormat::TetGen {
        return tetgen::read_files(path);
    }
    let data = read_bytes(path)?;
    parse_tet_mesh(format, &data, path)
}

/// Assembles a raw mesh, attaching the file name to mesh errors. Refuses a mesh
/// with duplicate tets ([`IoError::DuplicateTets`]): every command that loads a
/// mesh goes through here, and `mesh validate` (which reports them) uses
/// [`assemble_unchecked`].
pub fn assemble(
    raw: RawTetMesh,
    path: &Path,
) -> Result<(TetMesh, LoadReport, Option<Vec<u64>>), IoError> {
    let (mesh, report, codes) = assemble_unchecked(raw, path)?;
    let dups = crate::mesh::validate::duplicate_tets(&mesh.tets);
    if let Some(&first) = dups.first() {
        return Err(IoError::DuplicateTets {
            path: path.to_path_buf(),
            count: dups.len(),
            first,
        });
    }
    Ok((mesh, report, codes))
}

/// [`assemble`] without the duplicate-tet check.
pub fn assemble_unchecked(
    raw: RawTetMesh,
    path: &Path,
) -> Result<(TetMesh, LoadReport, Option<Vec<u64>>), IoError> {
    if raw.ignored_elements > 0 {
        tracing::info!(
            "{}: skipped {} non-tet element(s)",
            path.display(),
            raw.ignored_elements
        );
    }
    if let Some(name) = &raw.material_array {
        tracing::info!("{}: materials from cell array {name:?}", path.display());
    }
    if !raw.ignored_cell_arrays.is_empty() {
        tracing::warn!(
            "{}: ignored cell data {:?} (resect reads materials from one of {:?} and codes from \"code\")",
            path.display(),
            raw.ignored_cell_arrays,
            vtk::MATERIAL_ARRAYS
        );
    }
    if let Some(c) = &raw.codes {
        if c.len() != raw.tets.len() {
            return Err(IoError::Mesh {
                path: path.to_path_buf(),
                source: MeshError::LengthMismatch {
                    what: "codes per tet",
                    expected: raw.tets.len(),
                    found: c.len(),
                },
            });
        }
    }
    let (mesh, report) =
        TetMesh::from_parts(raw.positions, raw.tets, raw.materials).map_err(|source| {
            IoError::Mesh {
                path: path.to_path_buf(),
                source,
            }
        })?;
    Ok((mesh, report, raw.codes))
}

/// Names `path` in an in-memory writer's "unsupported" error.
fn in_file(e: IoError, path: &Path) -> IoError {
    match e {
        IoError::Unsupported { msg, .. } => IoError::Unsupported {
            path: path.to_path_buf(),
            msg,
        },
        e => e,
    }
}

/// Reads a tet mesh, choosing the format by extension.
pub fn read_tet_mesh(path: &Path) -> Result<(TetMesh, LoadReport), IoError> {
    let (m, r, _) = read_tet_mesh_with_cells(path)?;
    Ok((m, r))
}

/// Reads a tet mesh and the per-tet region codes if the file stores them
/// (`.msh` group names, Medit `# resect-group` comments, the TetGen code
/// attribute, `.vtk`/`.vtu` `code` cell arrays).
pub fn read_tet_mesh_with_cells(
    path: &Path,
) -> Result<(TetMesh, LoadReport, Option<Vec<u64>>), IoError> {
    let raw = read_tet_mesh_raw(path)?;
    assemble(raw, path)
}

/// Writes a tet mesh, choosing the format by extension (default options).
pub fn write_tet_mesh(path: &Path, mesh: &TetMesh, cells: CellData<'_>) -> Result<(), IoError> {
    write_tet_mesh_with(path, mesh, cells, &TetWriteOptions::default())
}

fn check_cells(path: &Path, mesh: &TetMesh, cells: CellData<'_>) -> Result<(), IoError> {
    let bad = |what, found| IoError::Mesh {
        path: path.to_path_buf(),
        source: MeshError::LengthMismatch {
            what,
            expected: mesh.tets.len(),
            found,
        },
    };
    if mesh.materials.len() != mesh.tets.len() {
        return Err(bad("materials per tet", mesh.materials.len()));
    }
    if let Some(c) = cells.code {
        if c.len() != mesh.tets.len() {
            return Err(bad("codes per tet", c.len()));
        }
    }
    Ok(())
}

/// Encodes a tet mesh of a single-file format.
pub fn tet_mesh_to_bytes(
    format: TetFormat,
    mesh: &TetMesh,
    cells: CellData<'_>,
    options: &TetWriteOptions,
) -> Result<Vec<u8>, IoError> {
    let path = Path::new(MEMORY);
    check_cells(path, mesh, cells)?;
    match format {
        TetFormat::Msh => msh::write(mesh, cells, options.msh),
        TetFormat::Medit => Ok(medit::write(mesh, cells)),
        TetFormat::Vtk => Ok(vtk::write(mesh, cells, options.vtk_binary)),
        TetFormat::Vtu => Ok(vtu::write(
            mesh,
            cells,
            options.vtu_binary,
            options.vtu_compress,
        )),
        TetFormat::TetGen => Err("TetGen meshes are two files; use tetgen::to_bytes".into()),
    }
    .map_err(unsupported(path))
}

/// Writes a tet mesh with explicit format options. For `.node`/`.ele` both
/// files are written (and a `.face` file is not).
pub fn write_tet_mesh_with(
    path: &Path,
    mesh: &TetMesh,
    cells: CellData<'_>,
    options: &TetWriteOptions,
) -> Result<(), IoError> {
    let format = tet_format_of(path)?;
    check_cells(path, mesh, cells)?;
    if format == TetFormat::TetGen {
        let (node, ele) = tetgen::to_bytes(mesh, cells);
        write_bytes(&path.with_extension("node"), &node)?;
        return write_bytes(&path.with_extension("ele"), &ele);
    }
    let bytes = tet_mesh_to_bytes(format, mesh, cells, options).map_err(|e| in_file(e, path))?;
    write_bytes(path, &bytes)
}

fn surface_format_of(path: &Path) -> Result<SurfaceFormat, IoError> {
    Ok(match ext_of(path).as_str() {
        "stl" => SurfaceFormat::StlBinary,
        "obj" => SurfaceFormat::Obj,
        "ply" => SurfaceFormat::PlyBinary,
        "glb" => SurfaceFormat::Glb,
        "gltf" => SurfaceFormat::Gltf,
        _ => {
            return Err(IoError::UnknownFormat {
                path: path.to_path_buf(),
                expected: SURFACE_EXTENSIONS,
            })
        }
    })
}

/// Whether `path` names a triangle-surface file (by extension).
pub fn is_surface_file(path: &Path) -> bool {
    surface_format_of(path).is_ok()
}

/// Parses surface bytes; `base` is the folder for relative glTF buffer URIs.
pub fn parse_surface(
    format: SurfaceFormat,
    data: &[u8],
    path: &Path,
    base: Option<&Path>,
) -> Result<TriSurface, IoError> {
    let r = match format {
        SurfaceFormat::StlBinary | SurfaceFormat::StlAscii => stl::read(data),
        SurfaceFormat::Obj => obj::read(data),
        SurfaceFormat::PlyBinary | SurfaceFormat::PlyAscii => ply::read(data),
        SurfaceFormat::Glb | SurfaceFormat::Gltf => gltf::read(data, base),
    };
    r.map_err(attach(path))
}

/// Parses in-memory surface bytes (errors name [`MEMORY`]; glTF buffers must be
/// embedded).
pub fn surface_from_bytes(format: SurfaceFormat, data: &[u8]) -> Result<TriSurface, IoError> {
    parse_surface(format, data, Path::new(MEMORY), None)
}

/// Encodes a surface.
pub fn surface_to_bytes(format: SurfaceFormat, s: &TriSurface) -> Result<Vec<u8>, IoError> {
    let path = Path::new(MEMORY);
    let n = s.positions.len();
    if let Some((i, t)) = s
        .triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&v| v as usize >= n))
    {
        return Err(IoError::Unsupported {
            path: path.to_path_buf(),
            msg: format!("triangle {i} {t:?} refers past the {n} vertices"),
        });
    }
    Ok(match format {
        SurfaceFormat::StlBinary => stl::write_binary(s),
        SurfaceFormat::StlAscii => stl::write_ascii(s),
        SurfaceFormat::Obj => obj::write(s),
        SurfaceFormat::PlyBinary => ply::write(s, true),
        SurfaceFormat::PlyAscii => ply::write(s, false),
        SurfaceFormat::Glb => gltf::write_glb(s).map_err(unsupported(path))?,
        SurfaceFormat::Gltf => gltf::write_gltf(s).map_err(unsupported(path))?,
    })
}

/// Reads a triangle surface, choosing the format by extension.
pub fn read_surface(path: &Path) -> Result<TriSurface, IoError> {
    let format = surface_format_of(path)?;
    let data = read_bytes(path)?;
    parse_surface(format, &data, path, path.parent())
}

/// Writes a triangle surface, choosing the format by extension (`.stl` binary,
/// `.ply` binary, `.gltf` with an embedded buffer).
pub fn write_surface(path: &Path, s: &TriSurface) -> Result<(), IoError> {
    let format = surface_format_of(path)?;
    write_surface_with(path, s, format)
}

/// Writes a triangle surface in an explicit format.
pub fn write_surface_with(
    path: &Path,
    s: &TriSurface,
    format: SurfaceFormat,
) -> Result<(), IoError> {
    let bytes = surface_to_bytes(format, s).map_err(|e| in_file(e, path))?;
    write_bytes(path, &bytes)
}

/// Whether `path` names a centerline file (`.vtp`, by extension).
pub fn is_centerline_file(path: &Path) -> bool {
    ext_of(path) == "vtp"
}

/// Parses centerline bytes (`.vtp`); errors name `path`.
pub fn parse_centerline(data: &[u8], path: &Path) -> Result<Centerline, IoError> {
    vtp::read(data).map_err(attach(path))
}

/// Parses in-memory centerline bytes (errors name [`MEMORY`]).
pub fn centerline_from_bytes(data: &[u8]) -> Result<Centerline, IoError> {
    parse_centerline(data, Path::new(MEMORY))
}

/// Reads a vessel centerline (`.vtp`).
pub fn read_centerline(path: &Path) -> Result<Centerline, IoError> {
    if !is_centerline_file(path) {
        return Err(IoError::UnknownFormat {
            path: path.to_path_buf(),
            expected: CENTERLINE_EXTENSIONS,
        });
    }
    let data = read_bytes(path)?;
    parse_centerline(&data, path)
}

/// Encodes a centerline as `.vtp`, refusing lines that refer past its points or a
/// radius array of another length.
pub fn centerline_to_bytes(c: &Centerline, encoding: VtpEncoding) -> Result<Vec<u8>, IoError> {
    let fail = |msg: String| {
        Err(IoError::Unsupported {
            path: PathBuf::from(MEMORY),
            msg,
        })
    };
    let n = c.points.len();
    if let Some((i, _)) = c
        .lines
        .iter()
        .enumerate()
        .find(|(_, l)| l.len() < 2 || l.iter().any(|&v| v as usize >= n))
    {
        return fail(format!(
            "line {i} has fewer than 2 points or refers past the {n} points"
        ));
    }
    if let Some(r) = c.radius.as_ref().filter(|r| r.len() != n) {
        return fail(format!("{} radii for {n} points", r.len()));
    }
    Ok(vtp::write(c, encoding))
}

/// Writes a centerline as `.vtp`.
pub fn write_centerline(path: &Path, c: &Centerline, encoding: VtpEncoding) -> Result<(), IoError> {
    let bytes = centerline_to_bytes(c, encoding).map_err(|e| in_file(e, path))?;
    write_bytes(path, &bytes)
}

//! GPU buffers and the double-buffered mesh cache.
//!
//! Invariant: a buffer is freed only after the fence of the last frame that used it has
//! signalled. Frames are numbered by a monotonically increasing serial; every cached mesh
//! remembers the serial of the last frame that drew it. A mesh that the current scene no
//! longer contains moves to a retirement list and is freed once the completed serial has
//! reached its last use, so a new mesh uploads into fresh buffers while the previous
//! frame may still be reading the old ones.

use std::collections::HashMap;

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme, Allocator};
use gpu_allocator::MemoryLocation;

use super::{RenderError, VkResultExt};
use crate::view::SurfaceMesh;

/// A buffer with its memory. Must be released with [`GpuBuffer::destroy`].
pub(crate) struct GpuBuffer {
    pub buffer: vk::Buffer,
    pub allocation: Option<Allocation>,
    pub size: u64,
}

impl GpuBuffer {
    /// Creates a buffer of `size` (> 0) bytes in `location`, mapped if host-visible.
    pub fn new(
        device: &ash::Device,
        allocator: &mut Allocator,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<GpuBuffer, RenderError> {
        assert!(size > 0, "GpuBuffer::new: Vulkan buffers must not be empty");
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: info is a valid create info with non-zero size.
        let buffer = unsafe { device.create_buffer(&info, None) }.vk("vkCreateBuffer")?;
        // SAFETY: buffer was just created from device.
        let requirements = unsafe { device.get_buffer_memory_requirements(buffer) };
        let allocation = allocator.allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(source) => {
                // SAFETY: the buffer has no memory bound and is not in use.
                unsafe { device.destroy_buffer(buffer, None) };
                return Err(RenderError::Allocation {
                    what: format!("{name} ({size} bytes)"),
                    source,
                });
            }
        };
        // SAFETY: the allocation satisfies the buffer's requirements (allocated from
        // them) and is bound once, at its own offset.
        let bound =
            unsafe { device.bind_buffer_memory(buffer, allocation.memory(), allocation.offset()) };
        let result = GpuBuffer {
            buffer,
            allocation: Some(allocation),
            size,
        };
        if let Err(e) = bound {
            result.destroy(device, allocator);
            return Err(RenderError::Vulkan {
                call: "vkBindBufferMemory",
                result: e,
            });
        }
        Ok(result)
    }

    /// Copies `bytes` to the start of the (host-visible, mapped) buffer.
    pub fn write(&mut self, bytes: &[u8]) {
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .expect("GpuBuffer::write: buffer must be host-visible and mapped");
        slice[..bytes.len()].copy_from_slice(bytes);
    }

    /// The mapped contents of a host-visible buffer.
    pub fn read(&self) -> &[u8] {
        let slice = self
            .allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .expect("GpuBuffer::read: buffer must be host-visible and mapped");
        &slice[..self.size as usize]
    }

    /// Destroys the buffer and frees its memory. The GPU must be done with it.
    pub fn destroy(mut self, device: &ash::Device, allocator: &mut Allocator) {
        // SAFETY: the caller guarantees no pending GPU work uses the buffer.
        unsafe { device.destroy_buffer(self.buffer, None) };
        if let Some(allocation) = self.allocation.take() {
            // Freeing only fails for an allocation of another allocator: an invariant
            // violation, but not worth a panic in a destructor path.
            if let Err(e) = allocator.free(allocation) {
                eprintln!("resect render: freeing {} bytes failed: {e}", self.size);
            }
        }
    }
}

/// One vertex of the unshared, per-triangle vertex stream the shaders read.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    /// Index into the mesh's sorted region list (its style slot).
    pub style_index: u32,
}

pub(crate) const VERTEX_STRIDE: u32 = std::mem::size_of::<Vertex>() as u32;

/// A mesh uploaded to the GPU.
pub(crate) struct GpuMesh {
    pub vertices: GpuBuffer,
    pub vertex_count: u32,
    /// Sorted distinct region ids; `Vertex::style_index` indexes this list.
    pub regions: Vec<u32>,
    /// Serial of the last frame that drew this mesh.
    pub last_used: u64,
}

/// Checks `mesh` and expands it into three vertices per triangle with a style index.
pub(crate) fn expand(
    mesh: &SurfaceMesh,
    what: &str,
) -> Result<(Vec<Vertex>, Vec<u32>), RenderError> {
    let invalid = |detail: String| RenderError::InvalidMesh {
        what: what.to_owned(),
        detail,
    };
    if !mesh.indices.len().is_multiple_of(3) {
        return Err(invalid(format!(
            "{} indices is not a multiple of 3",
            mesh.indices.len()
        )));
    }
    let triangles = mesh.indices.len() / 3;
    if !mesh.tri_region.is_empty() && mesh.tri_region.len() != triangles {
        return Err(invalid(format!(
            "tri_region has {} entries for {triangles} triangles",
            mesh.tri_region.len()
        )));
    }
    let smooth = !mesh.normals.is_empty();
    if smooth && mesh.normals.len() != mesh.positions.len() {
        return Err(invalid(format!(
            "{} normals for {} positions (give one per vertex or none)",
            mesh.normals.len(),
            mesh.positions.len()
        )));
    }
    if let Some((i, &v)) = mesh
        .indices
        .iter()
        .enumerate()
        .find(|(_, &v)| v as usize >= mesh.positions.len())
    {
        return Err(invalid(format!(
            "index {i} is {v}, but there are {} positions",
            mesh.positions.len()
        )));
    }
    if let Some(i) = mesh
        .positions
        .iter()
        .position(|p| p.iter().any(|c| !c.is_finite()))
    {
        return Err(invalid(format!("position {i} is not finite")));
    }
    if mesh.tri_region.iter().any(|&r| r >= u32::MAX - 2) {
        return Err(invalid(
            "region ids u32::MAX - 2 to u32::MAX are reserved for the id buffer".into(),
        ));
    }

    let mut regions: Vec<u32> = mesh.tri_region.clone();
    regions.sort_unstable();
    regions.dedup();
    if regions.is_empty() {
        regions.push(0);
    }
    let mut vertices = Vec::with_capacity(triangles * 3);
    for (t, tri) in mesh.indices.chunks_exact(3).enumerate() {
        let region = mesh.tri_region.get(t).copied().unwrap_or(0);
        let style_index = regions
            .binary_search(&region)
            .expect("every triangle's region is in the sorted region list")
            as u32;
        let p = [tri[0], tri[1], tri[2]].map(|i| glam::Vec3::from(mesh.positions[i as usize]));
        let face = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        for (corner, &i) in tri.iter().enumerate() {
            let normal = if smooth {
                mesh.normals[i as usize]
            } else {
                face.into()
            };
            vertices.push(Vertex {
                position: p[corner].into(),
                normal,
                style_index,
            });
        }
    }
    Ok((vertices, regions))
}

/// A 64-bit fingerprint of a mesh's contents, used as its cache key. It runs every
/// frame for every mesh, so it hashes four interleaved lanes (independent multiply
/// chains the CPU overlaps, several GB/s) and folds them at the end; a collision
/// (probability ~2⁻⁶⁴ per pair) would draw a stale mesh until the next change.
pub(crate) fn fingerprint(mesh: &SurfaceMesh) -> u64 {
    fn mix(h: u64, x: u64) -> u64 {
        (h ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(29)
    }
    fn lanes<T: Copy>(state: &mut [u64; 4], words: &[T], bits: impl Fn(T) -> u32) {
        let mut chunks = words.chunks_exact(4);
        for c in &mut chunks {
            for k in 0..4 {
                state[k] = mix(state[k], u64::from(bits(c[k])));
            }
        }
        for (k, &w) in chunks.remainder().iter().enumerate() {
            state[k] = mix(state[k], u64::from(bits(w)));
        }
    }
    let mut h = 0x5EC7_u64;
    for (tag, len) in [
        (1u64, mesh.positions.len()),
        (2, mesh.normals.len()),
        (3, mesh.indices.len()),
        (4, mesh.tri_region.len()),
    ] {
        h = mix(h, tag << 56 | len as u64);
    }
    // Each field starts from its own lane state, so moving words between fields
    // (same lengths) still changes the result.
    let mut state = [h, h ^ 1, h ^ 2, h ^ 3];
    lanes(&mut state, mesh.positions.as_flattened(), f32::to_bits);
    state = state.map(|s| mix(s, 0xF1));
    lanes(&mut state, mesh.normals.as_flattened(), f32::to_bits);
    state = state.map(|s| mix(s, 0xF2));
    lanes(&mut state, &mesh.indices, |i| i);
    state = state.map(|s| mix(s, 0xF3));
    lanes(&mut state, &mesh.tri_region, |r| r);
    let h = state.iter().fold(h, |h, &s| mix(h, s));
    h ^ (h >> 31)
}

/// Cached GPU meshes keyed by fingerprint, plus buffers waiting for their last frame.
#[derive(Default)]
pub(crate) struct MeshCache {
    live: HashMap<u64, GpuMesh>,
    retired: Vec<GpuMesh>,
    /// Buffers (e.g. outgrown style buffers) waiting for the frame serial they carry.
    retired_buffers: Vec<(u64, GpuBuffer)>,
    /// Staging-to-device copies not yet recorded into a command buffer. They stay here
    /// across a frame that failed before recording, so a cached mesh is never drawn
    /// before its contents arrive.
    pending_copies: Vec<PendingCopy>,
    /// Number of uploads so far (for tests and statistics).
    pub uploads: u64,
}

/// A buffer copy the next recorded frame must perform before drawing.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PendingCopy {
    pub src: vk::Buffer,
    pub dst: vk::Buffer,
    pub size: u64,
}

impl MeshCache {
    /// Returns the key of `mesh`, uploading it into fresh buffers if it is not cached,
    /// and marks it used by frame `serial`. `None` for a mesh without triangles.
    pub fn prepare(
        &mut self,
        device: &ash::Device,
        allocator: &mut Allocator,
        mesh: &SurfaceMesh,
        what: &str,
        serial: u64,
    ) -> Result<Option<u64>, RenderError> {
        if mesh.indices.is_empty() {
            return Ok(None);
        }
        let key = fingerprint(mesh);
        if let Some(cached) = self.live.get_mut(&key) {
            cached.last_used = serial;
            return Ok(Some(key));
        }
        let (vertices, regions) = expand(mesh, what)?;
        let bytes = as_bytes(&vertices);
        let size = bytes.len() as u64;
        // Device-local vertex buffer filled by a copy from a host-visible staging buffer;
        // the staging buffer is freed after the fence of the frame that copies it.
        let mut staging = GpuBuffer::new(
            device,
            allocator,
            &format!("{what} staging"),
            size,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
        )?;
        staging.write(bytes);
        let buffer = match GpuBuffer::new(
            device,
            allocator,
            what,
            size,
            vk::BufferUsageFlags::VERTEX_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuOnly,
        ) {
            Ok(b) => b,
            Err(e) => {
                staging.destroy(device, allocator);
                return Err(e);
            }
        };
        self.pending_copies.push(PendingCopy {
            src: staging.buffer,
            dst: buffer.buffer,
            size,
        });
        self.retire_buffer(staging, serial);
        self.uploads += 1;
        self.live.insert(
            key,
            GpuMesh {
                vertices: buffer,
                vertex_count: vertices.len() as u32,
                regions,
                last_used: serial,
            },
        );
        Ok(Some(key))
    }

    /// Copies that the frame being recorded must perform first (drains the list).
    pub fn take_pending_copies(&mut self) -> Vec<PendingCopy> {
        std::mem::take(&mut self.pending_copies)
    }

    /// Puts back copies of a frame that was prepared but never recorded.
    pub fn restore_pending_copies(&mut self, copies: Vec<PendingCopy>) {
        let newer = std::mem::replace(&mut self.pending_copies, copies);
        self.pending_copies.extend(newer);
    }

    /// The cached mesh for `key` (from [`MeshCache::prepare`] of this frame).
    pub fn get(&self, key: u64) -> &GpuMesh {
        self.live
            .get(&key)
            .expect("MeshCache::get: key was prepared this frame")
    }

    /// Retires every mesh not used by frame `serial`.
    pub fn retire_unused(&mut self, serial: u64) {
        let stale: Vec<u64> = self
            .live
            .iter()
            .filter(|(_, m)| m.last_used < serial)
            .map(|(&k, _)| k)
            .collect();
        for key in stale {
            let mesh = self.live.remove(&key).expect("key listed from the map");
            self.retired.push(mesh);
        }
    }

    /// Queues `buffer` for destruction after frame `last_used` completes.
    pub fn retire_buffer(&mut self, buffer: GpuBuffer, last_used: u64) {
        self.retired_buffers.push((last_used, buffer));
    }

    /// Frees every retired resource whose last frame is at or below `completed`.
    pub fn collect(&mut self, device: &ash::Device, allocator: &mut Allocator, completed: u64) {
        let (done, pending): (Vec<GpuMesh>, Vec<GpuMesh>) = self
            .retired
            .drain(..)
            .partition(|m| m.last_used <= completed);
        self.retired = pending;
        for mesh in done {
            mesh.vertices.destroy(device, allocator);
        }
        let (done, pending): (Vec<_>, Vec<_>) = self
            .retired_buffers
            .drain(..)
            .partition(|(last, _)| *last <= completed);
        self.retired_buffers = pending;
        for (_, buffer) in done {
            buffer.destroy(device, allocator);
        }
    }

    /// Number of meshes that are cached or waiting to be freed.
    pub fn resident(&self) -> (usize, usize) {
        (
            self.live.len(),
            self.retired.len() + self.retired_buffers.len(),
        )
    }

    /// Frees everything. The GPU must be idle.
    pub fn destroy_all(&mut self, device: &ash::Device, allocator: &mut Allocator) {
        self.pending_copies.clear();
        self.retire_unused(u64::MAX);
        self.collect(device, allocator, u64::MAX);
    }
}

/// Views plain-old-data `#[repr(C)]` values as bytes.
pub(crate) fn as_bytes<T: Copy>(values: &[T]) -> &[u8] {
    // SAFETY: T is Copy and used here only with #[repr(C)] structs of f32/u32 fields
    // without padding (Vertex, Style), so every byte is initialised; the length covers
    // exactly the slice.
    unsafe {
        std::slice::from_raw_parts(values.as_ptr().cast::<u8>(), std::mem::size_of_val(values))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_triangles() -> SurfaceMesh {
        SurfaceMesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0],
            ],
            normals: vec![],
            indices: vec![0, 1, 2, 1, 3, 2],
            tri_region: vec![7, 3],
        }
    }

    #[test]
    fn expand_gives_flat_normals_and_dense_style_indices() {
        let (vertices, regions) = expand(&two_triangles(), "test").unwrap();
        assert_eq!(regions, vec![3, 7]);
        assert_eq!(vertices.len(), 6);
        assert_eq!(vertices[0].style_index, 1);
        assert_eq!(vertices[3].style_index, 0);
        assert_eq!(vertices[0].normal, [0.0, 0.0, 1.0]);
    }

    #[test]
    fn expand_names_bad_input() {
        let mut mesh = two_triangles();
        mesh.indices[4] = 9;
        let err = expand(&mesh, "organ").unwrap_err().to_string();
        assert!(
            err.contains("organ") && err.contains("index 4 is 9"),
            "{err}"
        );
        let mut mesh = two_triangles();
        mesh.tri_region.pop();
        assert!(expand(&mesh, "organ").is_err());
    }

    #[test]
    fn fingerprint_sees_every_field() {
        let a = two_triangles();
        let mut b = a.clone();
        b.tri_region[0] = 8;
        let mut c = a.clone();
        c.positions[3][2] = 1e-7;
        assert_ne!(fingerprint(&a), fingerprint(&b));
        assert_ne!(fingerprint(&a), fingerprint(&c));
        assert_eq!(fingerprint(&a), fingerprint(&a.clone()));
    }

    /// Every word of every field counts, in every lane and in the remainder, and so
    /// does the order of words.
    #[test]
    fn fingerprint_sees_every_word_and_their_order() {
        let mut a = two_triangles();
        a.normals = vec![[0.0, 0.0, 1.0]; a.positions.len()];
        let base = fingerprint(&a);
        let mut seen = std::collections::HashSet::from([base]);
        let mut changed = |m: SurfaceMesh| assert!(seen.insert(fingerprint(&m)), "{m:?}");
        for i in 0..a.positions.len() * 3 {
            let mut m = a.clone();
            m.positions[i / 3][i % 3] += 0.5;
            changed(m);
            let mut m = a.clone();
            m.normals[i / 3][i % 3] -= 0.25;
            changed(m);
        }
        for i in 0..a.indices.len() {
            let mut m = a.clone();
            m.indices[i] ^= 1;
            changed(m);
        }
        for i in 0..a.tri_region.len() {
            let mut m = a.clone();
            m.tri_region[i] += 7;
            changed(m);
        }
        let mut m = a.clone();
        m.indices.swap(0, 1);
        changed(m);
        let mut m = a.clone();
        m.positions.swap(0, 1);
        changed(m);
        assert_eq!(fingerprint(&a.clone()), base);
    }

    #[test]
    fn vertex_has_no_padding() {
        assert_eq!(VERTEX_STRIDE, 28);
    }
}

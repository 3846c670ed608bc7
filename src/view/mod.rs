//! What a frame shows, as plain data: triangle meshes, per-region styles, the UI panel's
//! quad and egui frame, and the camera or per-eye views (with their maths).
//!
//! A part of its own so the client loop (`app`) can build scenes and be tested without
//! the GPU stack: `render` draws these types (and re-exports them), but nothing here
//! needs ash or a device, only glam and egui (feature `ui`). Nothing here knows about
//! tetrahedra; the partition layer extracts interface triangles and hands them over as
//! `Vec`s. Region ids are arbitrary `u32`s; the id buffer stores `region + 1` so that 0
//! can mean background (see [`encode_region_id`]).
#![forbid(unsafe_code)]

use glam::{Mat4, Vec2, Vec3, Vec4};

/// Id-buffer value of pixels that show no surface.
pub const ID_BACKGROUND: u32 = 0;
/// Id-buffer value of pixels whose nearest opaque surface is an extra mesh (tumour,
/// vessel, gizmo) rather than an organ region.
pub const ID_EXTRA: u32 = u32::MAX;

/// Id-buffer value of pixels covered by an x-ray mesh ([`Scene::xray`], the tool being
/// placed), whatever lies in front of it.
pub const ID_XRAY: u32 = u32::MAX - 1;

/// The id-buffer value of organ region `region` (`region + 1`, wrapping is not allowed:
/// region `u32::MAX - 2` and above collide with [`ID_XRAY`] and [`ID_EXTRA`] and are
/// rejected).
pub const fn encode_region_id(region: u32) -> u32 {
    region.wrapping_add(1)
}

/// The region id stored in an id-buffer value, or `None` for background, extras and
/// x-ray meshes.
pub const fn decode_region_id(value: u32) -> Option<u32> {
    if value == ID_BACKGROUND || value == ID_EXTRA || value == ID_XRAY {
        None
    } else {
        Some(value - 1)
    }
}

/// An indexed triangle mesh with a region id per triangle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceMesh {
    /// Vertex positions in world space.
    pub positions: Vec<[f32; 3]>,
    /// Per-vertex normals (same length as `positions`), or empty for flat shading with
    /// per-triangle normals.
    pub normals: Vec<[f32; 3]>,
    /// Three vertex indices per triangle.
    pub indices: Vec<u32>,
    /// Region id per triangle (`indices.len() / 3` entries). Extra meshes may leave it
    /// empty; their triangles are styled by the colour they are drawn with.
    pub tri_region: Vec<u32>,
}

impl SurfaceMesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Axis-aligned bounds of the positions, or `None` for an empty mesh.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut iter = self.positions.iter();
        let first = Vec3::from(*iter.next()?);
        let (lo, hi) = iter.fold((first, first), |(lo, hi), p| {
            let p = Vec3::from(*p);
            (lo.min(p), hi.max(p))
        });
        Some((lo.into(), hi.into()))
    }

    /// Appends `other` (its indices shifted past this mesh's vertices).
    pub fn append(&mut self, other: &SurfaceMesh) {
        let base = self.positions.len() as u32;
        let both_have_normals = self.normals.len() == self.positions.len()
            && other.normals.len() == other.positions.len();
        if !both_have_normals {
            self.normals.clear();
        }
        self.positions.extend_from_slice(&other.positions);
        if both_have_normals {
            self.normals.extend_from_slice(&other.normals);
        }
        self.indices.extend(other.indices.iter().map(|i| i + base));
        self.tri_region.extend_from_slice(&other.tri_region);
    }
}

/// How the triangles of one region are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DrawMode {
    /// Lit, depth-tested and depth-writing; writes the region id into the id buffer.
    Opaque,
    /// Translucent with the given opacity in `[0, 1]`, blended order-independently over
    /// the opaque image. Ghosted regions do not write the id buffer and do not occlude.
    Ghost {
        /// Opacity in `[0, 1]`.
        alpha: f32,
    },
    /// Not drawn at all.
    Hidden,
}

/// Colour and draw mode of one region of [`Scene::organ`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionStyle {
    /// Region id, as in [`SurfaceMesh::tri_region`].
    pub id: u32,
    /// Linear RGBA colour; alpha is ignored (the mode decides opacity).
    pub color: [f32; 4],
    /// How the region is drawn.
    pub mode: DrawMode,
    /// The region id its pixels count as in the id buffer, when it is a part of
    /// another region drawn in its own colour (the cut surface coloured by distance
    /// to a tumour); `None`: its own `id`.
    pub counts_as: Option<u32>,
}

/// Opacity of an x-ray mesh's hidden parts relative to its visible ones.
pub const XRAY_ALPHA_FACTOR: f32 = 0.6;

/// Colour of regions that have no [`RegionStyle`]: they are drawn opaque in this grey.
pub const DEFAULT_REGION_COLOR: [f32; 4] = [0.7, 0.7, 0.7, 1.0];

/// Everything one frame draws.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// The organ's interface triangles, with a region id per triangle.
    pub organ: SurfaceMesh,
    /// Styles per region id; regions without one are opaque [`DEFAULT_REGION_COLOR`].
    pub styles: Vec<RegionStyle>,
    /// Tumours, vessels, gizmos: drawn lit in their colour, opaque when alpha ≥ 1 and
    /// ghosted (order-independent) otherwise. Opaque extras write [`ID_EXTRA`].
    pub extra: Vec<(SurfaceMesh, [f32; 4])>,
    /// Meshes that stay visible through everything (the tool being placed): where
    /// nothing opaque is in front they are drawn like ghosted extras (alpha from their
    /// colour), and their parts behind opaque surfaces are drawn as an x-ray at
    /// [`XRAY_ALPHA_FACTOR`] of that alpha, so the organ stays readable over them. They
    /// write [`ID_XRAY`] into the id buffer wherever they cover, in front or behind.
    pub xray: Vec<(SurfaceMesh, [f32; 4])>,
    /// The camera.
    pub camera: Camera,
    /// A UI panel drawn as an opaque textured quad, or `None`.
    pub panel: Option<PanelQuad>,
}

impl Scene {
    /// Bounds of everything drawn (the organ's triangles and every extra mesh; the
    /// panel is not counted), or `None` when the scene is empty.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        std::iter::once(&self.organ)
            .chain(self.extra.iter().map(|(m, _)| m))
            .filter_map(SurfaceMesh::bounds)
            .reduce(|(a, b), (c, d)| {
                let (lo, hi) = (Vec3::from(a).min(c.into()), Vec3::from(b).max(d.into()));
                (lo.into(), hi.into())
            })
    }
}

/// A UI panel in the scene: an egui frame drawn into its own RGBA8 UNORM image of
/// `pixels`, then shown on a quad in the opaque pass (lit by nothing, depth-tested,
/// depth-writing). The panel does not write the id buffer: its pixels keep the id of
/// whatever opaque surface is behind it, or background.
///
/// The image is cleared to [`PANEL_BACKGROUND`] and egui paints over it, so the whole
/// quad is opaque.
#[derive(Clone, Debug)]
pub struct PanelQuad {
    /// World positions of the quad's bottom-left, bottom-right, top-right and top-left
    /// corners (as seen from the front); the image's top-left pixel maps to `corners[3]`.
    pub corners: [[f32; 3]; 4],
    /// Size of the panel image in pixels (each side ≥ 1).
    pub pixels: (u32, u32),
    /// When set, the panel is drawn flat over the target instead, at this rectangle
    /// (`[min x, min y, max x, max y]` in target pixels, origin top-left), in front of
    /// every opaque and ghosted surface; `corners` are then unused.
    pub window_rect: Option<[f32; 4]>,
    /// The egui frame to draw; shared so cloning a scene is cheap.
    pub ui: std::sync::Arc<PanelUi>,
}

/// Two panels are equal when they have the same geometry and share the same UI frame
/// (the same `Arc`): egui's primitives cannot be compared.
impl PartialEq for PanelQuad {
    fn eq(&self, other: &PanelQuad) -> bool {
        self.corners == other.corners
            && self.pixels == other.pixels
            && self.window_rect == other.window_rect
            && std::sync::Arc::ptr_eq(&self.ui, &other.ui)
    }
}

/// Clear colour of the panel image (UNORM, i.e. the stored byte values / 255).
pub const PANEL_BACKGROUND: [f32; 4] = [0.12, 0.12, 0.14, 1.0];

/// One egui frame, ready to draw: tessellated primitives and the texture changes that
/// must be applied first.
///
/// [`PanelUi::from_output`] takes the changes out of egui's `TexturesDelta` (which
/// debug-asserts when dropped unapplied) into plain lists. The renderer applies `set`
/// before drawing and frees `free` at its next panel frame (after the GPU is done with
/// this one). Rendering the same scene twice applies them twice, which is harmless:
/// sets replace (or rewrite the same region) and freeing an unknown id does nothing.
/// Every egui frame's changes must reach the renderer, in order, or later frames miss
/// textures (the font atlas comes with the first frame).
#[derive(Clone)]
pub struct PanelUi {
    /// Output of `egui::Context::tessellate`.
    pub primitives: Vec<egui::ClippedPrimitive>,
    /// New or changed textures, in the order egui produced them.
    pub textures_set: Vec<(egui::TextureId, egui::epaint::ImageDelta)>,
    /// Textures to free after this frame.
    pub textures_free: Vec<egui::TextureId>,
    /// Physical pixels per egui point.
    pub pixels_per_point: f32,
}

/// Summarises (egui's `ImageDelta` has no `Debug`).
impl std::fmt::Debug for PanelUi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sets: Vec<_> = self
            .textures_set
            .iter()
            .map(|(id, d)| (*id, d.pos, d.image.size()))
            .collect();
        f.debug_struct("PanelUi")
            .field("primitives", &self.primitives.len())
            .field("textures_set", &sets)
            .field("textures_free", &self.textures_free)
            .field("pixels_per_point", &self.pixels_per_point)
            .finish()
    }
}

impl PanelUi {
    /// Tessellates an egui frame's output and takes its texture changes.
    pub fn from_output(ctx: &egui::Context, mut output: egui::FullOutput) -> PanelUi {
        let pixels_per_point = output.pixels_per_point;
        let delta = &mut output.textures_delta;
        let textures_set = delta
            .set
            .drain()
            .flat_map(|(id, deltas)| deltas.into_iter().map(move |d| (id, d)))
            .collect();
        let textures_free = delta.free.drain().collect();
        PanelUi {
            primitives: ctx.tessellate(std::mem::take(&mut output.shapes), pixels_per_point),
            textures_set,
            textures_free,
            pixels_per_point,
        }
    }
}

/// A perspective camera looking from `eye` at `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position in world space.
    pub eye: [f32; 3],
    /// Point the camera looks at.
    pub target: [f32; 3],
    /// Approximate up direction (need not be orthogonal to the view direction).
    pub up: [f32; 3],
    /// Vertical field of view in radians.
    pub fov_y: f32,
    /// Distance of the near plane (> 0).
    pub near: f32,
    /// Distance of the far plane (> near).
    pub far: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Camera::fit([-1.0; 3], [1.0; 3])
    }
}

impl Camera {
    /// A camera on the +Z side of the box looking down −Z with +Y up, far enough that
    /// the box's bounding sphere fits the vertical field of view (45°): the whole box
    /// is seen in images at least as wide as they are tall (see [`Camera::fit_aspect`]).
    pub fn fit(bounds_min: [f32; 3], bounds_max: [f32; 3]) -> Camera {
        Camera::fit_aspect(bounds_min, bounds_max, 1.0)
    }

    /// Like [`Camera::fit`], for images of width/height `aspect`: the bounding sphere
    /// fits the narrower of the vertical and the horizontal field of view.
    pub fn fit_aspect(bounds_min: [f32; 3], bounds_max: [f32; 3], aspect: f32) -> Camera {
        let dir = [0.0, 0.0, 1.0];
        fit_sphere(bounds_min, bounds_max, dir, [0.0, 1.0, 0.0], aspect)
    }

    /// Like [`Camera::fit`], with the eye on the side of `direction` (from the centre).
    pub fn fit_from(
        bounds_min: [f32; 3],
        bounds_max: [f32; 3],
        direction: [f32; 3],
        up: [f32; 3],
    ) -> Camera {
        fit_sphere(bounds_min, bounds_max, direction, up, 1.0)
    }

    /// The default picture of `points` (the organ's vertices): seen from the front
    /// (+Z) turned [`THREE_QUARTER_AZIMUTH_DEG`] to the right (towards +X) and raised
    /// [`THREE_QUARTER_ELEVATION_DEG`] (towards +Y), +Y up, framed by [`Camera::frame`]:
    /// a cut along any axis shows both of its sides.
    pub fn three_quarter(points: &[[f32; 3]], aspect: f32) -> Camera {
        let (az, el) = (
            THREE_QUARTER_AZIMUTH_DEG.to_radians(),
            THREE_QUARTER_ELEVATION_DEG.to_radians(),
        );
        let direction = [az.sin() * el.cos(), el.sin(), az.cos() * el.cos()];
        Camera::frame(points, direction, [0.0, 1.0, 0.0], aspect)
    }

    /// A camera looking from `direction` (towards the eye; zero means +Z) with `up`,
    /// just far enough that all of `points` lie inside the middle [`FRAME_FILL`] of
    /// both sides of a width/height `aspect` image, and moved sideways so that they are
    /// centred in it: the organ fills the picture without touching its border. Near
    /// and far enclose the points. No points: the unit cube around the origin.
    pub fn frame(points: &[[f32; 3]], direction: [f32; 3], up: [f32; 3], aspect: f32) -> Camera {
        let cube = [[-1.0; 3], [1.0; 3]];
        let points = if points.is_empty() { &cube[..] } else { points };
        let (lo, hi) = points.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p.into()), hi.max(p.into())),
        );
        let size = (hi - lo).length().max(1e-6);
        let back = Vec3::from(direction).try_normalize().unwrap_or(Vec3::Z);
        let right = Vec3::from(up)
            .cross(back)
            .try_normalize()
            .unwrap_or_else(|| back.any_orthonormal_vector());
        let up_on_screen = back.cross(right);
        let fov_y = FIT_FOV_Y_DEG.to_radians();
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            aspect
        } else {
            1.0
        };
        let tan = Vec2::new(aspect, 1.0) * ((fov_y * 0.5).tan() * FRAME_FILL);
        // Each point at sideways offsets (x, y) and height z towards the eye from
        // the centre is inside the view from distance d when |x| ≤ tan.x·(d − z) and
        // |y| ≤ tan.y·(d − z).
        let local = |centre: Vec3, p: [f32; 3]| {
            let c = Vec3::from(p) - centre;
            (Vec2::new(c.dot(right), c.dot(up_on_screen)), c.dot(back))
        };
        let distance = |centre: Vec3| {
            points
                .iter()
                .map(|&p| {
                    let (xy, z) = local(centre, p);
                    z + (xy.abs() / tan).max_element().max(0.01 * size)
                })
                .fold(0.0f32, f32::max)
        };
        // Centre the points' extent on the screen (as seen from the box centre's
        // distance), then fit again from there.
        let box_centre = (lo + hi) * 0.5;
        let d = distance(box_centre);
        let (s_lo, s_hi) = points.iter().fold(
            (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)),
            |(a, b), &p| {
                let (xy, z) = local(box_centre, p);
                let s = xy / (d - z);
                (a.min(s), b.max(s))
            },
        );
        let shift = (s_lo + s_hi) * 0.5 * d;
        let centre = box_centre + right * shift.x + up_on_screen * shift.y;
        let distance = distance(centre);
        let (nearest, farthest) = points
            .iter()
            .map(|&p| distance - local(centre, p).1)
            .fold((f32::INFINITY, 0.0f32), |(a, b), d| (a.min(d), b.max(d)));
        let far = farthest + 0.01 * size;
        Camera {
            eye: (centre + back * distance).into(),
            target: centre.into(),
            up: up_on_screen.into(),
            fov_y,
            near: (nearest - 0.01 * size).max(far * 1e-3),
            far,
        }
    }

    /// A camera at `eye` looking at `target` (45° vertical field of view), its near
    /// and far planes around the box `bounds_min`..`bounds_max` (what is drawn) as
    /// seen from that eye, so the whole box is inside the depth range.
    pub fn looking_at(
        eye: [f32; 3],
        target: [f32; 3],
        bounds_min: [f32; 3],
        bounds_max: [f32; 3],
    ) -> Result<Camera, CameraError> {
        let (e, t) = (Vec3::from(eye), Vec3::from(target));
        if !e.is_finite() || !t.is_finite() {
            return Err(CameraError::NotFinite);
        }
        let forward = (t - e).try_normalize().ok_or(CameraError::EyeIsTarget)?;
        let (lo, hi) = (Vec3::from(bounds_min), Vec3::from(bounds_max));
        let depth = |k: usize| {
            let corner = Vec3::select(glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0), hi, lo);
            (corner - e).dot(forward)
        };
        let (nearest, farthest) = (0..8)
            .map(depth)
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), d| {
                (a.min(d), b.max(d))
            });
        let size = (hi - lo).length().max(1e-6);
        if farthest <= 0.0 {
            return Err(CameraError::LooksAway);
        }
        // A little slack both ways; an eye inside the box gets a near plane at a
        // thousandth of the far one (the depth buffer's precision).
        let far = farthest + 0.01 * size;
        let near = (nearest - 0.01 * size).max(far * 1e-3);
        let up = if forward.cross(Vec3::Y).length_squared() < 1e-6 {
            Vec3::Z
        } else {
            Vec3::Y
        };
        Ok(Camera {
            eye,
            target,
            up: up.into(),
            fov_y: FIT_FOV_Y_DEG.to_radians(),
            near,
            far,
        })
    }

    /// Rigid transform from world to view space (right-handed, camera looks down −Z).
    pub fn view_from_world(&self) -> Mat4 {
        let eye = Vec3::from(self.eye);
        let forward = (Vec3::from(self.target) - eye)
            .try_normalize()
            .unwrap_or(-Vec3::Z);
        let mut right = forward.cross(Vec3::from(self.up));
        if right.length_squared() < 1e-12 {
            right = forward.any_orthonormal_vector();
        }
        let right = right.normalize();
        let up = right.cross(forward);
        Mat4::from_cols(
            Vec4::new(right.x, up.x, -forward.x, 0.0),
            Vec4::new(right.y, up.y, -forward.y, 0.0),
            Vec4::new(right.z, up.z, -forward.z, 0.0),
            Vec4::new(-right.dot(eye), -up.dot(eye), forward.dot(eye), 1.0),
        )
    }

    /// Perspective projection into Vulkan clip space: Y down, depth 0 at the near plane
    /// and 1 at the far plane.
    pub fn clip_from_view(&self, aspect: f32) -> Mat4 {
        let f = 1.0 / (self.fov_y * 0.5).tan();
        let (n, far) = (self.near, self.far);
        Mat4::from_cols(
            Vec4::new(f / aspect, 0.0, 0.0, 0.0),
            Vec4::new(0.0, -f, 0.0, 0.0),
            Vec4::new(0.0, 0.0, far / (n - far), -1.0),
            Vec4::new(0.0, 0.0, n * far / (n - far), 0.0),
        )
    }

    /// `clip_from_view(aspect) * view_from_world()`.
    pub fn clip_from_world(&self, aspect: f32) -> Mat4 {
        self.clip_from_view(aspect) * self.view_from_world()
    }

    /// This camera as an [`EyeView`] for images of width/height `aspect`.
    pub fn eye_view(&self, aspect: f32) -> EyeView {
        EyeView {
            clip_from_world: self.clip_from_world(aspect),
            eye: Vec3::from(self.eye),
        }
    }

    /// The camera moved sideways by `offset` along its right axis (eye and target
    /// together, so the view direction is kept): an eye of a parallel stereo pair,
    /// `-ipd / 2` for the left eye and `+ipd / 2` for the right.
    pub fn shifted_right(&self, offset: f32) -> Camera {
        let view_from_world = self.view_from_world();
        // Row 0 of the rotation is the camera's right axis in world space.
        let right = view_from_world.row(0).truncate();
        let d = right * offset;
        Camera {
            eye: (Vec3::from(self.eye) + d).into(),
            target: (Vec3::from(self.target) + d).into(),
            ..*self
        }
    }

    /// Left and right eye views of a parallel stereo pair `ipd` apart, centred on this
    /// camera.
    pub fn stereo(&self, ipd: f32, aspect: f32) -> [EyeView; 2] {
        [-0.5 * ipd, 0.5 * ipd].map(|o| self.shifted_right(o).eye_view(aspect))
    }
}

/// Vertical field of view of the fitted cameras (degrees).
const FIT_FOV_Y_DEG: f32 = 45.0;

/// Azimuth of [`Camera::three_quarter`] from the front (+Z) towards +X, degrees.
pub const THREE_QUARTER_AZIMUTH_DEG: f32 = 35.0;
/// Elevation of [`Camera::three_quarter`] above the front, towards +Y, degrees.
pub const THREE_QUARTER_ELEVATION_DEG: f32 = 25.0;
/// Share of each image side that [`Camera::frame`] fills with the points (the rest
/// is margin, half on each side).
pub const FRAME_FILL: f32 = 0.92;

/// A camera looking from `direction` at the box's centre, far enough that the box's
/// bounding sphere fits both fields of view of an image of width/height `aspect`.
fn fit_sphere(
    bounds_min: [f32; 3],
    bounds_max: [f32; 3],
    direction: [f32; 3],
    up: [f32; 3],
    aspect: f32,
) -> Camera {
    let lo = Vec3::from(bounds_min);
    let hi = Vec3::from(bounds_max);
    let center = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-6);
    let fov_y = FIT_FOV_Y_DEG.to_radians();
    let aspect = if aspect.is_finite() && aspect > 0.0 {
        aspect
    } else {
        1.0
    };
    let half_x = (aspect * (fov_y * 0.5).tan()).atan();
    let half = half_x.min(fov_y * 0.5);
    let distance = radius / half.sin() * 1.05;
    let dir = Vec3::from(direction).try_normalize().unwrap_or(Vec3::Z);
    Camera {
        eye: (center + dir * distance).into(),
        target: center.into(),
        up,
        fov_y,
        near: (distance - radius * 1.5).max(distance * 0.01),
        far: distance + radius * 1.5,
    }
}

/// Why [`Camera::looking_at`] refused an eye and a target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// Eye and target are the same point: there is no view direction.
    #[error("the eye and the target are the same point, so there is no view direction")]
    EyeIsTarget,
    /// A coordinate is NaN or infinite.
    #[error("eye and target must be finite numbers")]
    NotFinite,
    /// Everything to draw lies behind the eye.
    #[error("everything to draw lies behind the eye (look towards the organ)")]
    LooksAway,
}

/// How one eye (or a mono frame) sees the scene: any projection, e.g. an OpenXR
/// view's pose and asymmetric field of view, not only a [`Camera`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeView {
    /// Vulkan clip space (Y down, depth in [0, 1]) from world space.
    pub clip_from_world: Mat4,
    /// Eye position in world space (the headlight shading looks from here).
    pub eye: Vec3,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitted_camera_sees_the_box_inside_the_depth_range() {
        let cam = Camera::fit([-1.0, -2.0, -0.5], [3.0, 1.0, 0.5]);
        let clip_from_world = cam.clip_from_world(1.0);
        for corner in 0..8 {
            let p = Vec3::new(
                if corner & 1 == 0 { -1.0 } else { 3.0 },
                if corner & 2 == 0 { -2.0 } else { 1.0 },
                if corner & 4 == 0 { -0.5 } else { 0.5 },
            );
            let c = clip_from_world * p.extend(1.0);
            let ndc = c.truncate() / c.w;
            assert!(ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0, "{ndc}");
            assert!((0.0..=1.0).contains(&ndc.z), "{ndc}");
        }
    }

    /// Depth of `p` in the camera's [0, 1] range (outside: clipped).
    fn ndc_depth(cam: &Camera, p: Vec3) -> f32 {
        let c = cam.clip_from_world(1.0) * p.extend(1.0);
        c.z / c.w
    }

    #[test]
    fn a_camera_looking_at_the_box_keeps_all_of_it_in_the_depth_range() {
        let (lo, hi) = ([-100.0, -80.0, -60.0], [110.0, 90.0, 70.0]);
        let corner = |k: usize| {
            Vec3::select(
                glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                hi.into(),
                lo.into(),
            )
        };
        // Far away (the default camera's far plane would clip it all) and close
        // (the default near plane would clip the front): every corner is in range.
        for eye in [[-6.6, 0.0, 700.0], [0.0, 0.0, 200.0], [0.0, 0.0, 1500.0]] {
            let cam = Camera::looking_at(eye, [-6.6, 0.0, 0.0], lo, hi).unwrap();
            for k in 0..8 {
                let d = ndc_depth(&cam, corner(k));
                assert!(
                    (0.0..=1.0).contains(&d),
                    "eye {eye:?}: corner {k} at depth {d}"
                );
            }
        }
        // An eye inside the box: a small positive near plane, the far corners kept.
        let inside = Camera::looking_at([0.0, 0.0, 20.0], [0.0; 3], lo, hi).unwrap();
        assert!(inside.near > 0.0 && inside.near < 1.0, "{inside:?}");
        assert!((0.0..=1.0).contains(&ndc_depth(&inside, Vec3::new(0.0, 0.0, -59.0))));
        assert_eq!(
            Camera::looking_at([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], lo, hi),
            Err(CameraError::EyeIsTarget)
        );
        assert_eq!(
            Camera::looking_at([0.0, 0.0, 500.0], [0.0, 0.0, 900.0], lo, hi),
            Err(CameraError::LooksAway)
        );
        // Looking straight down still has an up direction.
        let down = Camera::looking_at([0.0, 400.0, 0.0], [0.0; 3], lo, hi).unwrap();
        assert!(down.view_from_world().is_finite());
    }

    #[test]
    fn a_fitted_camera_sees_the_box_in_tall_images_too() {
        let (lo, hi) = ([-1.0, -2.0, -0.5], [3.0, 1.0, 0.5]);
        for aspect in [0.25, 1.0, 4.0] {
            let cam = Camera::fit_aspect(lo, hi, aspect);
            let m = cam.clip_from_world(aspect);
            for k in 0..8 {
                let p = Vec3::select(
                    glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                    Vec3::from(hi),
                    Vec3::from(lo),
                );
                let c = m * p.extend(1.0);
                let ndc = c.truncate() / c.w;
                assert!(
                    ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0,
                    "aspect {aspect}: {ndc}"
                );
            }
        }
        // Wide images keep the plain fit.
        assert_eq!(Camera::fit_aspect(lo, hi, 4.0), Camera::fit(lo, hi));
    }

    #[test]
    fn a_framed_box_fills_the_image_without_leaving_it() {
        let (lo, hi) = (Vec3::new(-1.0, -2.0, -0.5), Vec3::new(3.0, 1.0, 0.5));
        let corners: Vec<[f32; 3]> = (0..8)
            .map(|k| {
                Vec3::select(glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0), hi, lo).into()
            })
            .collect();
        let oblique = Camera::three_quarter(&corners, 1.0);
        let cases = [
            (Camera::three_quarter(&corners, 16.0 / 9.0), 16.0 / 9.0),
            (Camera::three_quarter(&corners, 0.25), 0.25),
            (oblique, 1.0),
            (
                Camera::frame(&corners, [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 2.0),
                2.0,
            ),
            (
                Camera::frame(&corners, [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], 1.0),
                1.0,
            ),
        ];
        for (cam, aspect) in cases {
            let m = cam.clip_from_world(aspect);
            let (mut s_lo, mut s_hi) = (Vec2::splat(9.0), Vec2::splat(-9.0));
            for (k, p) in corners.iter().enumerate() {
                let c = m * Vec3::from(*p).extend(1.0);
                let ndc = c.truncate() / c.w;
                assert!(
                    ndc.x.abs() <= FRAME_FILL + 1e-4 && ndc.y.abs() <= FRAME_FILL + 1e-4,
                    "{cam:?}: corner {k} at {ndc}"
                );
                assert!(
                    (0.0..=1.0).contains(&ndc.z),
                    "{cam:?}: corner {k} depth {ndc}"
                );
                (s_lo, s_hi) = (s_lo.min(ndc.truncate()), s_hi.max(ndc.truncate()));
            }
            // Tight: the corners reach the margin on one axis, and they are centred
            // (within the perspective's error of the one-step centring).
            let reach = s_hi.max(-s_lo).max_element();
            assert!(
                reach > FRAME_FILL - 0.02,
                "{cam:?}: corners reach only {reach}"
            );
            let mid = (s_lo + s_hi) * 0.5;
            assert!(
                mid.abs().max_element() < 0.02,
                "{cam:?}: off centre by {mid}"
            );
        }
        // The three-quarter eye is right of, above and in front of the target, and
        // nearer than the bounding-sphere fit.
        let d = Vec3::from(oblique.eye) - Vec3::from(oblique.target);
        assert!(d.x > 0.0 && d.y > 0.0 && d.z > d.x && d.z > d.y, "{d}");
        let sphere = Camera::fit_from(lo.into(), hi.into(), d.into(), [0.0, 1.0, 0.0]);
        assert!(d.length() < (Vec3::from(sphere.eye) - Vec3::from(sphere.target)).length());
        assert!(Camera::frame(&[], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 1.0)
            .view_from_world()
            .is_finite());
    }

    #[test]
    fn projection_is_y_down_and_maps_near_far_to_0_1() {
        let cam = Camera {
            eye: [0.0; 3],
            target: [0.0, 0.0, -1.0],
            up: [0.0, 1.0, 0.0],
            fov_y: 1.0,
            near: 0.5,
            far: 10.0,
        };
        let m = cam.clip_from_world(1.0);
        let near = m * Vec4::new(0.0, 0.1, -0.5, 1.0);
        let far = m * Vec4::new(0.0, 0.0, -10.0, 1.0);
        assert!((near.z / near.w).abs() < 1e-6);
        assert!((far.z / far.w - 1.0).abs() < 1e-6);
        assert!(
            near.y < 0.0,
            "world +Y must be up on screen (negative clip Y)"
        );
    }

    #[test]
    fn stereo_eyes_sit_left_and_right_of_the_camera() {
        let cam = Camera::fit([-1.0; 3], [1.0; 3]); // looks down −Z, +X is right
        let [left, right] = cam.stereo(0.2, 1.5);
        assert!((left.eye - Vec3::from(cam.eye) - Vec3::new(-0.1, 0.0, 0.0)).length() < 1e-6);
        assert!((right.eye - Vec3::from(cam.eye) - Vec3::new(0.1, 0.0, 0.0)).length() < 1e-6);
        // A point straight ahead of the camera is right of centre for the left eye.
        let p = |v: &EyeView| {
            let c = v.clip_from_world * Vec4::new(0.0, 0.0, 0.0, 1.0);
            c.x / c.w
        };
        assert!(p(&left) > 0.0 && p(&right) < 0.0 && (p(&left) + p(&right)).abs() < 1e-6);
        assert_eq!(cam.shifted_right(0.0).eye_view(1.5), cam.eye_view(1.5));
    }

    #[test]
    fn region_ids_round_trip_and_reserve_background() {
        assert_eq!(decode_region_id(encode_region_id(0)), Some(0));
        assert_eq!(decode_region_id(encode_region_id(41)), Some(41));
        assert_eq!(decode_region_id(ID_BACKGROUND), None);
        assert_eq!(decode_region_id(ID_EXTRA), None);
        assert_eq!(decode_region_id(ID_XRAY), None);
    }
}

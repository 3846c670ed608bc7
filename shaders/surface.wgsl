// Surfaces of the organ and of extra meshes (tumours, vessels, gizmos).
//
// Vertices are unshared per triangle, so every vertex carries its triangle's style index;
// the vertex shader moves triangles that do not belong to the current pass outside the
// clip volume, where they are clipped away before rasterisation.
// Push constants are `var<immediate>` in naga 31 WGSL.
// Clip space is Vulkan's: Y down, depth in [0, 1] (the build turns off naga's Y flip).
// Compiled twice (build.rs): one view with the camera in push constants, and multiview
// (single-pass stereo) where view k takes eye k's camera from the `views` uniform.

const MODE_OPAQUE: u32 = 0u;
const MODE_GHOST: u32 = 1u;
// 2: hidden (never a pass). 3: x-ray, see `PASS_XRAY` in pipeline.rs.
const MODE_XRAY: u32 = 3u;

struct Style {
    color: vec4<f32>,
    mode: u32,
    id_value: u32,
    _pad0: u32,
    _pad1: u32,
}

struct PushConstants {
    clip_from_world: mat4x4<f32>,
    eye: vec4<f32>,
    style_base: u32,
    pass_mode: u32,
    // The ghost pass draws vertices this fraction of their distance nearer the eye
    // (GHOST_PULL in pipeline.rs: translucent surfaces lying on opaque ones win evenly).
    ghost_pull: f32,
    _pad1: u32,
}

// Both eyes' cameras for single-pass stereo (`StereoViewsGpu` in pipeline.rs).
struct Views { // multiview-only
    clip_from_world: array<mat4x4<f32>, 2>, // multiview-only
    eye: array<vec4<f32>, 2>, // multiview-only
} // multiview-only

@group(0) @binding(0) var<storage, read> styles: array<Style>;
@group(0) @binding(3) var<uniform> views: Views; // multiview-only
var<immediate> pc: PushConstants;

fn clip_from_world(view: u32) -> mat4x4<f32> {
    return pc.clip_from_world; // mono-only
    return views.clip_from_world[view]; // multiview-only
}

fn eye_position(view: u32) -> vec3<f32> {
    return pc.eye.xyz; // mono-only
    return views.eye[view].xyz; // multiview-only
}

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) style_index: u32,
    @builtin(view_index) view: u32, // multiview-only
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) @interpolate(flat) style: u32,
    @location(3) @interpolate(flat) view: u32,
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let view = 0u; // mono-only
    let view = v.view; // multiview-only
    let style = pc.style_base + v.style_index;
    out.style = style;
    out.view = view;
    out.world = v.position;
    out.normal = v.normal;
    if styles[style].mode == pc.pass_mode {
        var p = v.position;
        let eye = eye_position(view);
        if pc.pass_mode == MODE_GHOST {
            p = eye + (p - eye) * (1.0 - pc.ghost_pull);
        }
        out.clip = clip_from_world(view) * vec4<f32>(p, 1.0);
    } else {
        // Every vertex of the triangle lands on the same point outside the clip volume.
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
    }
    return out;
}

// Two-sided headlight: Lambert term against the direction to the eye, plus ambient.
fn shade(in: VertexOut) -> vec3<f32> {
    let base = styles[in.style].color.rgb;
    let to_eye = normalize(eye_position(in.view) - in.world);
    let len = length(in.normal);
    var lambert = 1.0;
    if len > 1e-12 {
        lambert = abs(dot(in.normal / len, to_eye));
    }
    return base * (0.25 + 0.75 * lambert);
}

@fragment
fn fs_id(in: VertexOut) -> @location(0) u32 {
    return styles[in.style].id_value;
}

@fragment
fn fs_lit(in: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(shade(in), 1.0);
}

struct OitOut {
    @location(0) accum: vec4<f32>,
    @location(1) reveal: f32,
}

// Weighted blended order-independent transparency (McGuire & Bavoil 2013): the
// accumulation target sums premultiplied colour times a depth weight, the revealage
// target multiplies (1 - alpha). Both operations commute, so draw order does not matter.
@fragment
fn fs_oit(in: VertexOut) -> OitOut {
    let alpha = clamp(styles[in.style].color.a, 0.0, 1.0);
    let color = shade(in);
    let d = 1.0 - in.clip.z;
    let weight = clamp(alpha * max(1e-2, 3e3 * d * d * d), 1e-2, 3e3);
    var out: OitOut;
    out.accum = vec4<f32>(color * alpha, alpha) * weight;
    out.reveal = alpha;
    return out;
}

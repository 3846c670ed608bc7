// The UI panel: one quad in the opaque pass, textured with the panel image that the
// egui pass drew this frame. Unlit (the UI keeps its colours), depth-tested and
// depth-writing like any opaque surface.
// Corners come in push constants (bottom-left, bottom-right, top-right, top-left); the
// image's top-left texel maps to the top-left corner. No vertex buffer.
// The panel image is UNORM holding egui's (gamma-encoded) output, which is what the
// 8-bit colour target stores too: texels are written through unchanged.

// Compiled twice (build.rs). One view: the camera and the world corners. Multiview:
// each eye's corners already in its clip space (2 × 4 corners fill the 128 bytes; the
// clip transform is linear, so the quad is the same as transformed here).
// Fields, not arrays: naga rejects arrays in immediate data.
struct PanelPush {
    clip_from_world: mat4x4<f32>, // mono-only
    corner0: vec4<f32>, // mono-only
    corner1: vec4<f32>, // mono-only
    corner2: vec4<f32>, // mono-only
    corner3: vec4<f32>, // mono-only
    left0: vec4<f32>, // multiview-only
    left1: vec4<f32>, // multiview-only
    left2: vec4<f32>, // multiview-only
    left3: vec4<f32>, // multiview-only
    right0: vec4<f32>, // multiview-only
    right1: vec4<f32>, // multiview-only
    right2: vec4<f32>, // multiview-only
    right3: vec4<f32>, // multiview-only
}

var<immediate> pc: PanelPush;
@group(0) @binding(0) var panel_tex: texture_2d<f32>;
@group(0) @binding(1) var panel_sampler: sampler;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
}

@vertex
fn vs_panel(
    @builtin(vertex_index) index: u32,
    @builtin(view_index) view: u32, // multiview-only
) -> VertexOut {
    var corner_of = array<u32, 6>(0u, 1u, 2u, 0u, 2u, 3u);
    var uv_of = array<vec2<f32>, 4>(
        vec2<f32>(0.0, 1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(1.0, 0.0),
        vec2<f32>(0.0, 0.0),
    );
    let corner = corner_of[index];
    var out: VertexOut;
    var corners = array<vec4<f32>, 4>(pc.corner0, pc.corner1, pc.corner2, pc.corner3); // mono-only
    out.clip = pc.clip_from_world * vec4<f32>(corners[corner].xyz, 1.0); // mono-only
    var left = array<vec4<f32>, 4>(pc.left0, pc.left1, pc.left2, pc.left3); // multiview-only
    var right = array<vec4<f32>, 4>(pc.right0, pc.right1, pc.right2, pc.right3); // multiview-only
    out.clip = select(left[corner], right[corner], view == 1u); // multiview-only
    out.uv = uv_of[corner];
    return out;
}

@fragment
fn fs_panel(in: VertexOut) -> @location(0) vec4<f32> {
    let texel = textureSample(panel_tex, panel_sampler, in.uv);
    return vec4<f32>(texel.rgb, 1.0);
}

// Composite pass of weighted blended OIT: one full-screen triangle that averages the
// accumulated translucent colour and blends it over the opaque image with coverage
// (1 - revealage). Pipeline blending: src * alpha + dst * (1 - alpha).

// Compiled twice (build.rs): for one view, and multiview with one layer per view.

@group(0) @binding(1) var accum_tex: texture_2d<f32>; // mono-only
@group(0) @binding(2) var reveal_tex: texture_2d<f32>; // mono-only
@group(0) @binding(1) var accum_tex: texture_2d_array<f32>; // multiview-only
@group(0) @binding(2) var reveal_tex: texture_2d_array<f32>; // multiview-only

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let x = f32((index << 1u) & 2u);
    let y = f32(index & 2u);
    return vec4<f32>(x * 2.0 - 1.0, y * 2.0 - 1.0, 0.0, 1.0);
}

struct CompositeIn {
    @builtin(position) frag: vec4<f32>,
    @builtin(view_index) view: u32, // multiview-only
}

@fragment
fn fs_composite(in: CompositeIn) -> @location(0) vec4<f32> {
    let texel = vec2<i32>(in.frag.xy);
    let reveal = textureLoad(reveal_tex, texel, 0).r; // mono-only
    let reveal = textureLoad(reveal_tex, texel, in.view, 0).r; // multiview-only
    if reveal >= 0.9999 {
        discard;
    }
    // The weights are clamped to 3e3 in fs_oit, so the 16-bit float sums stay finite.
    let accum = textureLoad(accum_tex, texel, 0); // mono-only
    let accum = textureLoad(accum_tex, texel, in.view, 0); // multiview-only
    let color = accum.rgb / max(accum.a, 1e-5);
    return vec4<f32>(color, 1.0 - reveal);
}

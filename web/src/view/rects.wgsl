// Instanced rounded rectangles in canvas pixels, antialiased by their signed distance
// (no MSAA needed, which WebGL2's downlevel limits make costly).

struct Globals {
    // Canvas size in pixels, and 1.0 when the target is an sRGB format (the colours come
    // in as sRGB and must be linearised for it to encode them back).
    size: vec2<f32>,
    srgb_target: f32,
    _pad: f32,
};

@group(0) @binding(0) var<uniform> globals: Globals;

struct Rect {
    @location(0) min: vec2<f32>,
    @location(1) max: vec2<f32>,
    @location(2) color: vec4<f32>,
    @location(3) radius: f32,
};

struct Varyings {
    @builtin(position) position: vec4<f32>,
    // Pixel offset from the rectangle's centre.
    @location(0) local: vec2<f32>,
    @location(1) half: vec2<f32>,
    @location(2) color: vec4<f32>,
    @location(3) radius: f32,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, r: Rect) -> Varyings {
    // Two triangles, grown by one pixel so the antialiased edge has room.
    var corners = array<vec2<f32>, 6>(
        vec2(0.0, 0.0), vec2(1.0, 0.0), vec2(0.0, 1.0),
        vec2(0.0, 1.0), vec2(1.0, 0.0), vec2(1.0, 1.0),
    );
    let c = corners[vi];
    let lo = r.min - vec2(1.0);
    let hi = r.max + vec2(1.0);
    let p = mix(lo, hi, c);
    var out: Varyings;
    let ndc = vec2(p.x / globals.size.x * 2.0 - 1.0, 1.0 - p.y / globals.size.y * 2.0);
    out.position = vec4(ndc, 0.0, 1.0);
    out.local = p - 0.5 * (r.min + r.max);
    out.half = 0.5 * (r.max - r.min);
    out.color = r.color;
    out.radius = min(r.radius, min(out.half.x, out.half.y));
    return out;
}

fn to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3(2.4));
    return select(hi, lo, c <= vec3(0.04045));
}

@fragment
fn fs_main(in: Varyings) -> @location(0) vec4<f32> {
    // Signed distance to the rounded rectangle, in pixels.
    let q = abs(in.local) - in.half + vec2(in.radius);
    let d = length(max(q, vec2(0.0))) + min(max(q.x, q.y), 0.0) - in.radius;
    let coverage = clamp(0.5 - d, 0.0, 1.0);
    var rgb = in.color.rgb;
    if globals.srgb_target > 0.5 {
        rgb = to_linear(rgb);
    }
    let a = in.color.a * coverage;
    // Premultiplied alpha.
    return vec4(rgb * a, a);
}

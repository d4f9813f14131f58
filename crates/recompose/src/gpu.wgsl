// The rig re-render's mesh and point passes (`gpu.rs`): one source camera drawn into one target
// camera. Vertices are pulled from the source's depth, colours and ids; the grid mesh, its cuts
// at depth discontinuities and its diagonals follow `objects::grid_mesh` and
// `rewarp::source_mesh` exactly. Depth is near / z (z-test Greater), so the depth buffer holds
// 1/z up to a constant, interpolated linearly in screen space as the CPU rasterizer does.

struct Params {
    // target_from_source, rows: (m_r0, m_r1, m_r2, t_r).
    m0: vec4<f32>,
    m1: vec4<f32>,
    m2: vec4<f32>,
    // Target intrinsics (f_x, f_y, c_x, c_y) and size (width, height, near, max triangle px).
    dst: vec4<f32>,
    dst_size: vec4<f32>,
    // Source intrinsics and (width, height, far_m, unused).
    src: vec4<f32>,
    src_size: vec4<f32>,
    // (max_inv_depth_step, max_depth_ratio, unused, unused).
    cuts: vec4<f32>,
};

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> depth: array<f32>;
@group(0) @binding(2) var<storage, read> colour: array<u32>;
@group(0) @binding(3) var<storage, read> ids: array<u32>;

fn source_width() -> u32 { return u32(P.src_size.x); }

// Depth of source pixel k along its optical axis; pixels without depth stand at far_m.
fn z_of(k: u32) -> f32 {
    let d = depth[k];
    return select(P.src_size.z, d, d > 0.0);
}

// Source pixel k in the target: (u, v) in px (pixel c has its centre at c + 0.5), z, and 1
// when it is in front of the near plane and not absurdly far out, else 0.
fn project(k: u32) -> vec4<f32> {
    let w = source_width();
    let c = f32(k % w);
    let r = f32(k / w);
    let z = z_of(k);
    let p = vec3<f32>((c + 0.5 - P.src.z) / P.src.x * z, (r + 0.5 - P.src.w) / P.src.y * z, z);
    let x = dot(P.m0.xyz, p) + P.m0.w;
    let y = dot(P.m1.xyz, p) + P.m1.w;
    let zt = dot(P.m2.xyz, p) + P.m2.w;
    let iz = 1.0 / zt;
    let u = P.dst.x * x * iz + P.dst.z;
    let v = P.dst.y * y * iz + P.dst.w;
    let ok = zt > P.dst_size.z && abs(u) < 1.0e6 && abs(v) < 1.0e6;
    return vec4<f32>(u, v, zt, select(0.0, 1.0, ok));
}

fn clip_position(q: vec4<f32>) -> vec4<f32> {
    let x = 2.0 * q.x / P.dst_size.x - 1.0;
    let y = 1.0 - 2.0 * q.y / P.dst_size.y;
    return vec4<f32>(x * q.z, y * q.z, P.dst_size.z, q.z);
}

// Nowhere: all three corners of a dropped triangle here give it no area.
const NOWHERE: vec4<f32> = vec4<f32>(-2.0, -2.0, 0.5, 1.0);

fn same_surface(a: f32, b: f32, c: f32) -> bool {
    let lo = min(min(a, b), c);
    let hi = max(max(a, b), c);
    return hi - lo <= P.cuts.x || hi - lo <= P.cuts.y * lo;
}

struct MeshOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) bary: vec3<f32>,
    @location(1) @interpolate(flat) v0: u32,
    @location(2) @interpolate(flat) v1: u32,
    @location(3) @interpolate(flat) v2: u32,
};

// Corners of a quad: 0 1 / 2 3; the main diagonal joins 0 and 3.
fn corner_of(quad: array<u32, 4>, diagonal_main: bool, half: u32, j: u32) -> u32 {
    var main_t = array<u32, 6>(0u, 2u, 3u, 0u, 3u, 1u);
    var anti = array<u32, 6>(0u, 2u, 1u, 1u, 2u, 3u);
    let t = select(anti[half * 3u + j], main_t[half * 3u + j], diagonal_main);
    return quad[t];
}

@vertex
fn vs_mesh(@builtin(vertex_index) vi: u32) -> MeshOut {
    var out: MeshOut;
    out.pos = NOWHERE;
    out.bary = vec3<f32>(0.0);
    let w = source_width();
    let tri = vi / 3u;
    let corner = vi % 3u;
    let q = tri / 2u;
    let half = tri % 2u;
    let qr = q / (w - 1u);
    let qc = q % (w - 1u);
    let k0 = qr * w + qc;
    let quad = array<u32, 4>(k0, k0 + 1u, k0 + w, k0 + w + 1u);
    let iz = vec4<f32>(1.0 / z_of(quad[0]), 1.0 / z_of(quad[1]), 1.0 / z_of(quad[2]), 1.0 / z_of(quad[3]));
    let m0 = same_surface(iz.x, iz.z, iz.w);
    let m1 = same_surface(iz.x, iz.w, iz.y);
    let a0 = same_surface(iz.x, iz.z, iz.y);
    let a1 = same_surface(iz.y, iz.z, iz.w);
    let nm = u32(m0) + u32(m1);
    let na = u32(a0) + u32(a1);
    let use_main = nm > na || (nm == na && abs(iz.x - iz.w) <= abs(iz.y - iz.z));
    let kept = select(select(a0, a1, half == 1u), select(m0, m1, half == 1u), use_main);
    if !kept {
        return out;
    }
    let ka = corner_of(quad, use_main, half, 0u);
    let kb = corner_of(quad, use_main, half, 1u);
    let kc = corner_of(quad, use_main, half, 2u);
    let a = project(ka);
    let b = project(kb);
    let c = project(kc);
    let lo = min(min(a.xy, b.xy), c.xy);
    let hi = max(max(a.xy, b.xy), c.xy);
    let max_px = P.dst_size.w;
    if a.w < 0.5 || b.w < 0.5 || c.w < 0.5 || hi.x - lo.x > max_px || hi.y - lo.y > max_px {
        return out;
    }
    let mine = select(select(c, b, corner == 1u), a, corner == 0u);
    out.pos = clip_position(mine);
    out.bary = vec3<f32>(f32(corner == 0u), f32(corner == 1u), f32(corner == 2u));
    out.v0 = ka;
    out.v1 = kb;
    out.v2 = kc;
    return out;
}

fn rgb_of(k: u32) -> vec3<f32> {
    let c = colour[k];
    return vec3<f32>(f32(c & 255u), f32((c >> 8u) & 255u), f32((c >> 16u) & 255u));
}

fn pack_rgb(v: vec3<f32>) -> u32 {
    let r = vec3<u32>(clamp(v + vec3<f32>(0.5), vec3<f32>(0.0), vec3<f32>(255.0)));
    return r.x | (r.y << 8u) | (r.z << 16u);
}

// (colour, id, 1/z as bits, 1): the last component marks a covered pixel.
@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<u32> {
    let b = in.bary;
    let rgb = b.x * rgb_of(in.v0) + b.y * rgb_of(in.v1) + b.z * rgb_of(in.v2);
    var nearest = in.v2;
    if b.x >= b.y && b.x >= b.z {
        nearest = in.v0;
    } else if b.y >= b.z {
        nearest = in.v1;
    }
    let iz = in.pos.z / P.dst_size.z;
    return vec4<u32>(pack_rgb(rgb), ids[nearest], bitcast<u32>(iz), 1u);
}

struct PointOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) @interpolate(flat) k: u32,
};

@vertex
fn vs_point(@builtin(vertex_index) k: u32) -> PointOut {
    var out: PointOut;
    let q = project(k);
    out.pos = select(NOWHERE, clip_position(q), q.w > 0.5);
    out.k = k;
    return out;
}

@fragment
fn fs_point(in: PointOut) -> @location(0) vec4<u32> {
    let iz = in.pos.z / P.dst_size.z;
    return vec4<u32>(colour[in.k], ids[in.k], bitcast<u32>(iz), 1u);
}

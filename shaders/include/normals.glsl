// The shading normal of a fragment, in render space (world less the eye).
//
// Normal mapping (paper 3.2, seed chapter 15.11) is done in world space: the
// interpolated tangent frame (TBN) is rebuilt per pixel and takes the
// tangent-space normal of the map into render space (world less the eye), where the
// lights and the eye already are. All lighting stays per pixel.
#ifndef NORMALS_GLSL
#define NORMALS_GLSL
#include "include/common.glsl"

#ifdef HAS_NORMAL
in vec3 v_normal;
#endif
#ifdef HAS_TANGENT
in vec4 v_tangent;                  // xyz: dP/du (render space), w: handedness +-1
#endif
#ifdef HAS_NORMAL_MAP
uniform sampler2D u_normal_map;     // unit tangent-space normals, xyz in [-1, 1] (not biased)
#endif
#ifdef HAS_PARALLAX
uniform sampler2D u_height_map;     // height in [0, 1]
uniform vec2 u_parallax;            // scale, bias
#endif

// One normal per face from the screen-space derivatives of the position:
// no normal attribute is needed, and it is the true geometric normal.
vec3 face_normal(vec3 position) {
    return safe_normalize(cross(dFdx(position), dFdy(position)), vec3(0.0, 0.0, 1.0));
}

// The interpolated vertex normal; a zero-length one (opposite vertex normals)
// falls back to the face normal instead of producing NaN.
vec3 interpolated_normal(vec3 position) {
#if defined(SHADING_FLAT) || !defined(HAS_NORMAL)
    return face_normal(position);
#else
  #ifdef DOUBLE_SIDED
    vec3 n = gl_FrontFacing ? v_normal : -v_normal;   // glTF doubleSided: a back face is lit with the normal reversed
  #else
    vec3 n = v_normal;
  #endif
  #ifdef NORMALS_NONZERO
    // The draw's normals cannot interpolate to zero (glrender/specialize.py): safe_normalize
    // without its fallback, whose derivatives llvmpipe would evaluate on every pixel.
    return n * inversesqrt(dot(n, n));
  #else
    return safe_normalize(n, face_normal(position));
  #endif
#endif
}

#ifdef HAS_TANGENT
// Any unit vector orthogonal to the unit vector n (Duff et al. 2017).
vec3 any_tangent(vec3 n) {
    float s = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (s + n.z);
    return vec3(1.0 + s * n.x * n.x * a, s * n.x * n.y * a, -s * n.x);
}

// Per-pixel TBN: Gram-Schmidt of the interpolated tangent against N, B = w N x T
// (MikkTSpace convention, glrender/tangents.py). A tangent that vanished in
// interpolation (or lies along N) falls back to any frame around N.
mat3 tangent_frame(vec3 N) {
    vec3 t = v_tangent.xyz;
    vec3 T = safe_normalize(t - N * dot(N, t), any_tangent(N));
    float w = v_tangent.w < 0.0 ? -1.0 : 1.0;
    return mat3(T, w * cross(N, T), N);
}
#endif

#ifdef HAS_PARALLAX
// Parallax offset mapping with offset limiting (Welsh 2004; seed chapter 15.11):
// uv + (h * scale - bias) * V_tangent.xy, no division by V_tangent.z.
vec2 parallax_uv(vec2 uv, vec3 position) {
    vec3 N = interpolated_normal(position);
    vec3 V = transpose(tangent_frame(N)) * safe_normalize(-position, N);
    float h = texture(u_height_map, uv).r * u_parallax.x - u_parallax.y;
    return uv + h * V.xy;
}
#endif

vec3 shading_normal(vec3 position, vec2 uv) {
    vec3 N = interpolated_normal(position);
#ifdef HAS_NORMAL_MAP
    // Specular bump mapping comes with it: every BRDF term uses this N.
    N = safe_normalize(tangent_frame(N) * texture(u_normal_map, uv).xyz, N);
#endif
    return N;
}

#endif

// Shadow-map lookup (Williams 1978) of a lighting pass; included where the
// variant has HAS_SHADOW_MAP (glrender/shadow_maps.py sets the uniforms).
// shadow_visibility(i, p, N, L) is the lit fraction of the filter footprint at
// p, 1 = lit. One shadow-mapped light per pass: `i` is not used. Positions are
// render-space coordinates (world less the eye).
//
// Every view of the light is a tile of one depth atlas: SHADOW_SPOT (one
// perspective view), SHADOW_CUBE (six perspective faces with guard bands,
// chosen by the major axis), SHADOW_CASCADES=N (orthographic cascades, chosen
// by view depth). Filters: SHADOW_FILTER_NONE | HW | PCF2 | PCF3 | PCF5 |
// POISSON | PCSS. SHADOW_DEBUG_CASCADES: the visibility comes back tinted per cascade.
#ifndef SHADOW_LOOKUP_GLSL
#define SHADOW_LOOKUP_GLSL
#ifndef SHADING_VERTEX
#include "include/common.glsl"
#include "include/normals.glsl"

#if defined(SHADOW_CASCADES)
#define SHADOW_VIEWS SHADOW_CASCADES
#elif defined(SHADOW_CUBE)
#define SHADOW_VIEWS 6
#else
#define SHADOW_VIEWS 1
#endif

uniform sampler2DShadow u_shadow_map;        // the atlas, depth compare LEQUAL
#ifdef SHADOW_FILTER_PCSS
uniform sampler2D u_shadow_depth;            // the same texture without compare (blocker search)
uniform float u_shadow_search_near[SHADOW_VIEWS];  // least depth of each view's casters (linear)
#endif
uniform mat4 u_shadow_from_render[SHADOW_VIEWS];  // -> atlas (u, v, window depth, 1), times w
uniform vec4 u_shadow_rect[SHADOW_VIEWS];    // each view's tile (u0, v0, u1, v1)
uniform vec4 u_shadow_bias;  // x constant (fraction of the depth range), y normal offset (texels),
                             // z footprint radius (texels, not read), w PCSS light size
#ifdef SHADOW_CASCADES
uniform vec4 u_cascade_far;          // view depth where each cascade ends
uniform vec4 u_cascade_band;         // width of the blend band before that end
uniform vec4 u_cascade_texel;        // world size of one texel
uniform vec4 u_cascade_range;        // world depth each map spans
uniform vec3 u_camera_forward;
#else
uniform vec2 u_shadow_range;         // near, far of the perspective views
uniform float u_shadow_texel_scale;  // world size of a texel per unit of depth from the light
#ifdef SHADOW_CUBE
uniform vec3 u_shadow_light_render;         // light position
#endif
#endif

const float POISSON_RADIUS = 2.0;    // texels: the `poisson` filter's disc (footprint 3 with the bilinear tap)
#ifndef SHADOW_SLACK
#define SHADOW_SLACK 1.0     // texels of plane slope, beside the depth pass's polygon offset
#endif
#ifndef POISSON_TAPS
#define POISSON_TAPS 16
#endif
#ifdef SHADOW_FILTER_PCSS
#ifndef PCSS_SEARCH_TAPS
#define PCSS_SEARCH_TAPS 16
#endif
#ifndef PCSS_FILTER_TAPS
#define PCSS_FILTER_TAPS 32
#endif
// PCSS_MAX_FRACTION (set by shadow_map_views.py per kind of view): the search and filter
// radii's bound, a fraction of the tile's side (the same world size at every resolution).
#ifndef PCSS_MAX_FRACTION
#define PCSS_MAX_FRACTION 0.25
#endif
#endif
const vec3 CASCADE_COLORS[4] = vec3[4](vec3(1.0, 0.25, 0.25), vec3(0.25, 1.0, 0.25),
                                       vec3(0.3, 0.45, 1.0), vec3(1.0, 1.0, 0.25));

// Where and how to sample the atlas for one receiver point.
struct ShadowCoord {
    vec2 uv;       // centre of the footprint in the atlas
    vec2 step;     // one texel of the atlas in uv
    vec4 rect;     // the view's tile, half a texel inside: taps stay in it
    float depth;   // linear depth of the receiver from the light
    float bias;    // constant bias, linear depth
    vec2 grad;     // the receiver plane's depth change per texel of a tap's offset
    float slack;   // depth the plane may differ by across a bilinear tap's texels
    float texel;   // world size of a texel at the receiver
    float range;   // cascades: world depth of the map
    float near;    // PCSS: no blocker is nearer the light (linear depth)
    vec2 radial;   // PCSS, cube: unit direction away from the face's centre, in texels
    float stretch; // PCSS, cube: 1 / cos(angle off the face's axis) - 1 (0 elsewhere)
    bool inside;   // the point projects into the view (spot: inside the cone)
};

// Linear depth <-> window depth of a view.
#ifdef SHADOW_CASCADES
float to_window(ShadowCoord c, float depth) { return depth / c.range; }
float to_linear(ShadowCoord c, float window) { return window * c.range; }
#else
float to_window(ShadowCoord c, float d) {    // perspective: f (d - n) / ((f - n) d)
    vec2 r = u_shadow_range;
    return r.y * (d - r.x) / ((r.y - r.x) * d);
}
float to_linear(ShadowCoord c, float w) {
    vec2 r = u_shadow_range;
    return r.x * r.y / (r.y - w * (r.y - r.x));
}
#endif

vec2 tap_uv(ShadowCoord c, vec2 o) { return clamp(c.uv + o * c.step, c.rect.xy, c.rect.zw); }

// Receiver-plane depth bias, one-sided: where the receiver's plane comes nearer the light
// the tap follows it, where it recedes the tap keeps the receiver's depth (a concave
// corner's other face may lie in front of the plane). Less the constant bias and the
// slack of the tap's texels. Nothing moves sideways: shadow edges stay put.
float tap_reference(ShadowCoord c, vec2 o) {
    return c.depth - c.bias - c.slack + min(dot(c.grad, o), 0.0);
}

// One depth-compare tap o texels from the centre: nearest texel (filter none) or
// the hardware 2x2 PCF of a LINEAR depth texture.
float shadow_tap(ShadowCoord c, vec2 o) {
    float ref = clamp(to_window(c, tap_reference(c, o)), 0.0, 1.0);
    return texture(u_shadow_map, vec3(tap_uv(c, o), ref));
}

// Percentage-closer filtering (Reeves, Salesin and Cook 1987) on a (2r+1)^2 grid of bilinear taps.
float filter_grid(ShadowCoord c, int r) {
    float sum = 0.0;
    for (int y = -r; y <= r; ++y)
        for (int x = -r; x <= r; ++x)
            sum += shadow_tap(c, vec2(x, y));
    return sum / float((2 * r + 1) * (2 * r + 1));
}

// Tap k of n in the unit disc: a golden-angle (Vogel 2017) spiral, area-uniform
// (radius sqrt((k + 1/2) / n)), turned by the pixel's rotation angle.
vec2 disc_tap(int k, int n, float angle) {
    float a = angle + 2.39996323 * float(k);
    return sqrt((float(k) + 0.5) / float(n)) * vec2(cos(a), sin(a));
}

// Interleaved gradient noise (Jimenez 2014): one rotation angle per screen pixel.
float tap_rotation() {
    return 6.2831853 * fract(52.9829189 * fract(dot(gl_FragCoord.xy, vec2(0.06711056, 0.00583715))));
}

// A disc tap stretched away from the view's centre by c.stretch (a sphere light's disc,
// perpendicular to the ray, on the face's fronto-parallel planes).
vec2 light_tap(ShadowCoord c, vec2 o) { return o + c.stretch * dot(o, c.radial) * c.radial; }

// PCF over n rotated disc taps within `radius` texels.
float filter_disk(ShadowCoord c, float radius, int n) {
    float angle = tap_rotation(), sum = 0.0;
    for (int k = 0; k < n; ++k)
        sum += shadow_tap(c, light_tap(c, disc_tap(k, n, angle) * radius));
    return sum / float(n);
}

#ifdef SHADOW_FILTER_PCSS
// Percentage-closer soft shadows (Fernando 2005): blocker search, penumbra width by
// similar triangles, PCF over it. Spot/point: light_size is the radius of the light;
// directional: the tangent of its angular radius.
// The search covers the light's cone from the receiver at the nearest caster's depth.
#ifdef SHADOW_CASCADES
float penumbra(float receiver, float blocker) { return u_shadow_bias.w * (receiver - blocker); }
float search_radius(ShadowCoord c) { return u_shadow_bias.w * max(c.depth - c.near, 0.0) / c.texel; }
#else
float penumbra(float receiver, float blocker) { return u_shadow_bias.w * (receiver - blocker) / blocker; }
float search_radius(ShadowCoord c) {   // texel grows with depth: c.texel * near / depth there
    return u_shadow_bias.w * max(c.depth - c.near, 0.0) / (c.texel * c.near);
}
#endif
float filter_pcss(ShadowCoord c) {
    float bound = PCSS_MAX_FRACTION * (c.rect.z - c.rect.x + c.step.x) / c.step.x / (1.0 + c.stretch);
    float search = clamp(search_radius(c), 1.0, bound);
    float angle = tap_rotation(), sum = 0.0, count = 0.0;
    for (int k = 0; k < PCSS_SEARCH_TAPS; ++k) {
        vec2 o = light_tap(c, disc_tap(k, PCSS_SEARCH_TAPS, angle) * search);
        float blocker = to_linear(c, texture(u_shadow_depth, tap_uv(c, o)).r);
        if (blocker < tap_reference(c, o)) {
            sum += blocker;
            count += 1.0;
        }
    }
    if (count == 0.0)
        return 1.0;
    // A disc of radius r has variance r^2 / 4; the bilinear tap turns a point-sampled edge
    // into a 1-texel ramp, variance 1/12: the disc is narrowed so that the two together
    // have the variance of the penumbra's disc.
    float width = penumbra(c.depth, sum / count) / c.texel;
    return filter_disk(c, sqrt(max(min(width, bound) * min(width, bound) - 1.0 / 3.0, 0.0)), PCSS_FILTER_TAPS);
}
#endif

// Four bilinear taps half a texel off the centre: a 3x3-texel kernel (a 2-texel box
// convolved with the bilinear tent), at 4 taps against pcf3's 9.
float filter_quad(ShadowCoord c) {
    return 0.25 * (shadow_tap(c, vec2(-0.5, -0.5)) + shadow_tap(c, vec2(0.5, -0.5)) +
                   shadow_tap(c, vec2(-0.5, 0.5)) + shadow_tap(c, vec2(0.5, 0.5)));
}

float shadow_filter(ShadowCoord c) {
#if defined(SHADOW_FILTER_PCF2)
    return filter_quad(c);
#elif defined(SHADOW_FILTER_PCF3)
    return filter_grid(c, 1);
#elif defined(SHADOW_FILTER_PCF5)
    return filter_grid(c, 2);
#elif defined(SHADOW_FILTER_POISSON)
    return filter_disk(c, POISSON_RADIUS, POISSON_TAPS);
#elif defined(SHADOW_FILTER_PCSS)
    return filter_pcss(c);
#else
    return shadow_tap(c, vec2(0.0));
#endif
}

// Normal offset (optional, normal_bias): the receiver lifted along its geometric normal
// (on the light's side) by normal_bias texels * sin(b), b the angle between N and the
// view's axis. It moves shadow edges by about that much; the receiver-plane bias needs none.
vec3 lift(vec3 p, vec3 ng, vec3 L, vec3 axis, float texel) {
    float na = dot(ng, axis);
    float s = sqrt(max(1.0 - na * na, 0.0));
    return p + (dot(ng, L) < 0.0 ? -ng : ng) * (u_shadow_bias.y * texel * s);
}

// The receiver plane's linear depth change per texel of offset in the atlas (u, v). A
// world step d across the ray to the light (d . axis = 0) moves the tap by m_uv . d / w
// and, back on the plane along the ray r = -L, changes depth by -(n . d)(r . axis) / (n . r).
vec2 plane_gradient(mat4 m, vec3 ng, vec3 L, vec3 axis, float w, vec2 step) {
    vec3 e1 = normalize(cross(axis, abs(axis.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0)));
    vec3 e2 = cross(axis, e1);
    vec3 mu = vec3(m[0][0], m[1][0], m[2][0]), mv = vec3(m[0][1], m[1][1], m[2][1]);
    mat2 texels_from_step = mat2(dot(mu, e1) / step.x, dot(mv, e1) / step.y,
                                 dot(mu, e2) / step.x, dot(mv, e2) / step.y) / w;
    float nr = -dot(ng, L);
    nr = nr < 0.0 ? min(nr, -0.01) : max(nr, 0.01);   // grazing: at most 100 x the plane's tilt
    vec2 per_step = dot(L, axis) / nr * vec2(dot(ng, e1), dot(ng, e2));
    return transpose(inverse(texels_from_step)) * per_step;
}

// The receiver's coordinates in view `k` of the atlas.
ShadowCoord view_coord(int k, vec3 p, vec3 ng, vec3 L) {
    ShadowCoord c;
    mat4 m = u_shadow_from_render[k];
#ifdef SHADOW_CASCADES
    vec3 axis = normalize(vec3(m[0][2], m[1][2], m[2][2]));   // the depth row: the light's direction
    c.texel = u_cascade_texel[k];
    c.range = u_cascade_range[k];
    vec4 s = m * vec4(lift(p, ng, L, axis, c.texel), 1.0);
    c.depth = s.z * c.range;
    c.uv = s.xy;
#else
    vec3 axis = vec3(m[0][3], m[1][3], m[2][3]);              // the w row: depth along the view axis
    c.texel = max((m * vec4(p, 1.0)).w, 0.0) * u_shadow_texel_scale;
    c.range = u_shadow_range.y - u_shadow_range.x;
    vec4 s = m * vec4(lift(p, ng, L, axis, c.texel), 1.0);
    c.depth = s.w;
    c.uv = s.xy / s.w;
#endif
    c.step = 1.0 / vec2(textureSize(u_shadow_map, 0));
    vec4 rect = u_shadow_rect[k];
    c.inside = s.w > 0.0 && all(greaterThanEqual(c.uv, rect.xy)) && all(lessThanEqual(c.uv, rect.zw));
    c.rect = rect + vec4(0.5 * c.step, -0.5 * c.step);
    c.bias = u_shadow_bias.x * c.range;
#ifdef SHADOW_CASCADES
    c.grad = plane_gradient(m, ng, L, axis, 1.0, c.step);
#else
    c.grad = plane_gradient(m, ng, L, axis, s.w, c.step);
#endif
    c.slack = SHADOW_SLACK * max(abs(c.grad.x), abs(c.grad.y));
    c.radial = vec2(0.0);
    c.stretch = 0.0;
#ifdef SHADOW_FILTER_PCSS
    c.near = u_shadow_search_near[k];
#ifdef SHADOW_CUBE
    // A sphere light: the penumbra's disc is perpendicular to the ray, the map's planes to
    // the face's axis; away from the centre they meet at the angle t, tan t = |texels| x scale.
    vec2 from_centre = (c.uv - 0.5 * (rect.xy + rect.zw)) / c.step;
    float tan_t = length(from_centre) * u_shadow_texel_scale;
    c.radial = from_centre / max(length(from_centre), 1e-6);
    c.stretch = sqrt(1.0 + tan_t * tan_t) - 1.0;
#endif
#endif
    return c;
}

#ifdef SHADOW_DEBUG_CASCADES
#define SHADOW_RESULT vec3
#else
#define SHADOW_RESULT float
#endif

#ifdef SHADOW_CASCADES
// Cascade by view depth; across the band before a cascade's end, blend into the next.
SHADOW_RESULT cascade_visibility(vec3 p, vec3 ng, vec3 L) {
    float z = dot(p, u_camera_forward);
    if (z > u_cascade_far[SHADOW_CASCADES - 1])
        return SHADOW_RESULT(1.0);
    int i = 0;
    while (i < SHADOW_CASCADES - 1 && z > u_cascade_far[i])
        ++i;
    float v = shadow_filter(view_coord(i, p, ng, L));
    float band = u_cascade_band[i], w = 0.0;
    if (i < SHADOW_CASCADES - 1 && band > 0.0 && z > u_cascade_far[i] - band) {
        w = (z - u_cascade_far[i] + band) / band;
        v = mix(v, shadow_filter(view_coord(i + 1, p, ng, L)), w);
    }
#ifdef SHADOW_DEBUG_CASCADES
    return v * mix(CASCADE_COLORS[i], CASCADE_COLORS[min(i + 1, 3)], w);
#else
    return v;
#endif
}
#endif

#ifdef SHADOW_CUBE
int cube_face(vec3 v) {              // +X, -X, +Y, -Y, +Z, -Z by the major axis
    vec3 a = abs(v);
    if (a.x >= a.y && a.x >= a.z)
        return v.x >= 0.0 ? 0 : 1;
    if (a.y >= a.z)
        return v.y >= 0.0 ? 2 : 3;
    return v.z >= 0.0 ? 4 : 5;
}
#endif

// The light's visibility from p; `ng` is the geometric normal (the lift's direction).
// The shadow terminator (glrender/terminator.py): where the facet turns from the light
// but the interpolated normal N still faces it, the point is lifted along N out of the
// mesh's own silhouette by the mesh's terminator `height`, and the receiver-plane bias
// takes the more grazing of the two planes.
SHADOW_RESULT shadow_visibility_given(int light, vec3 p, vec3 ng, vec3 N, vec3 L, float height) {
    float nl = dot(N, L), gl = dot(ng, L);
    if (gl < 0.0 && nl > 0.0) {
        p += N * height;
        if (nl < -gl)
            ng = N;
    }
#if defined(SHADOW_CASCADES)
    return cascade_visibility(p, ng, L);
#else
#ifdef SHADOW_CUBE
    ShadowCoord c = view_coord(cube_face(p - u_shadow_light_render), p, ng, L);
#else
    ShadowCoord c = view_coord(0, p, ng, L);
#endif
    return SHADOW_RESULT(c.inside ? shadow_filter(c) : 1.0);
#endif
}

uniform float u_terminator_height;

SHADOW_RESULT shadow_visibility(int light, vec3 p, vec3 N, vec3 L) {
    vec3 ng = face_normal(p);        // derivatives first, in uniform control flow
    return shadow_visibility_given(light, p, ng, N, L, u_terminator_height);
}

#endif
#endif

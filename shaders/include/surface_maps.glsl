// Texture lookups of a material; each map exists only in the variants that use it.
#ifndef SURFACE_MAPS_GLSL
#define SURFACE_MAPS_GLSL

#ifdef HAS_UV
in vec2 v_uv;
#endif
#ifdef HAS_DIFFUSE_MAP
uniform sampler2D u_diffuse_map;     // sRGB texture: sampled as linear
#endif
#ifdef HAS_EMISSION_MAP
uniform sampler2D u_emission_map;
#endif
#ifdef HAS_SPECULAR_MAP
uniform sampler2D u_specular_map;
#endif
// Model materials (glTF): each only in the variants of the draws that use it.
#ifdef HAS_VERTEX_COLOR
in vec4 v_color;                     // COLOR_0, linear
#endif
#ifdef HAS_METAL_ROUGH_MAP
uniform sampler2D u_metal_rough_map; // linear: G roughness, B metallic
#endif
#ifdef HAS_OCCLUSION_MAP
uniform sampler2D u_occlusion_map;   // linear: R
uniform float u_occlusion_strength;
#endif
#if defined(ALPHA_MASK) || defined(ALPHA_BLEND)
uniform float u_opacity;
#endif
#ifdef ALPHA_MASK
uniform float u_alpha_cutoff;
#endif

vec3 surface_albedo(vec2 uv) {
#ifdef HAS_VERTEX_COLOR
  #ifdef HAS_DIFFUSE_MAP
    return u_diffuse * texture(u_diffuse_map, uv).rgb * v_color.rgb;
  #else
    return u_diffuse * v_color.rgb;
  #endif
#else
  #ifdef HAS_DIFFUSE_MAP
    return u_diffuse * texture(u_diffuse_map, uv).rgb;
  #else
    return u_diffuse;
  #endif
#endif
}

#if defined(ALPHA_MASK) || defined(ALPHA_BLEND)
// The base colour's alpha: the material's opacity x the map's alpha x the vertex colour's.
float surface_alpha(vec2 uv) {
    float alpha = u_opacity;
  #ifdef HAS_DIFFUSE_MAP
    alpha *= texture(u_diffuse_map, uv).a;
  #endif
  #ifdef HAS_VERTEX_COLOR
    alpha *= v_color.a;
  #endif
    return alpha;
}
#endif

#ifdef ALPHA_MASK
// glTF alphaMode MASK: the fragment is cut out where the base colour's alpha is below the cutoff.
void alpha_test(vec2 uv) {
    if (surface_alpha(uv) < u_alpha_cutoff) discard;
}
#endif

#ifdef HAS_OCCLUSION_MAP
// Ambient occlusion, on the ambient term only: 1 + strength (ao - 1) (glTF).
float surface_occlusion(vec2 uv) {
    return 1.0 + u_occlusion_strength * (texture(u_occlusion_map, uv).r - 1.0);
}
#endif

#ifdef HAS_METAL_ROUGH_MAP
void apply_metal_rough(inout Surface s, vec2 uv) {
    vec4 t = texture(u_metal_rough_map, uv);
    s.roughness *= t.g;
    s.metallic *= t.b;
}
#endif

vec3 surface_emission(vec2 uv) {
#ifdef HAS_EMISSION_MAP
    return u_emissive * texture(u_emission_map, uv).rgb;
#else
    return u_emissive;
#endif
}

vec3 surface_specular(vec2 uv) {
#ifdef HAS_SPECULAR_MAP
    return u_specular * texture(u_specular_map, uv).rgb;
#else
    return u_specular;
#endif
}

#endif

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

vec3 surface_albedo(vec2 uv) {
#ifdef HAS_DIFFUSE_MAP
    return u_diffuse * texture(u_diffuse_map, uv).rgb;
#else
    return u_diffuse;
#endif
}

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

// The G-buffer's layout (glrender/gbuffer_layout.py), in one place: gbuffer.frag
// stores through gbuffer_store() (it defines GBUFFER_PASS), a deferred light pass
// reads through gbuffer_load() and gbuffer_face(). Values are 32-bit floats, stored
// whole: a light pass computes what the forward pass computes from the same numbers.
//
// "full" (no GBUFFER_COMPACT): position (render space, w: BRDF slot), normal (w: the BRDF's
//   scalar), albedo (w: metallic), specular (w: receives shadows).
// GBUFFER_COMPACT = table size: position (w: surface code = slot << 6 | id << 1 |
//   receives), normal (w: albedo.r), albedo.gb; the surface's specular and BRDF
//   scalar are table row 2 id, its metallic row 2 id + 1. Per pixel instead:
//   GBUFFER_PIXEL_SCALARS: albedo.gb + BRDF scalar + metallic; GBUFFER_PIXEL_SPECULAR:
//   a specular layer (w: 0).
// GBUFFER_FACE_NORMAL adds the geometric normal (w: terminator height). GBUFFER_ONE_SLOT: every
// surface of the frame is of the one slot (no forward-lit draw): a light pass does not test
// it (the test and its discard: 6-9% of a one-light pass on llvmpipe).
#ifndef GBUFFER_GLSL
#define GBUFFER_GLSL
#include "include/material.glsl"

#ifdef GBUFFER_PASS
layout(location = 1) out vec4 g_position;
layout(location = 2) out vec4 g_normal;
  #ifdef GBUFFER_COMPACT
    #ifdef GBUFFER_PIXEL_SCALARS
layout(location = 3) out vec4 g_albedo;
    #else
layout(location = 3) out vec2 g_albedo;
    #endif
    #ifdef GBUFFER_PIXEL_SPECULAR
layout(location = 4) out vec4 g_specular;
#define GBUFFER_FACE_LOCATION 5
    #else
#define GBUFFER_FACE_LOCATION 4
    #endif
uniform float u_gbuffer_code;       // slot << 6 | surface id << 1 | receives shadows (0: lit by forward passes)
#define GBUFFER_CODE u_gbuffer_code
  #else
layout(location = 3) out vec4 g_albedo;
layout(location = 4) out vec4 g_specular;
uniform float u_gbuffer_slot;       // this draw's BRDF slot in the plan; 0: lit by forward passes
uniform float u_receive_shadows;    // 1 or 0
#define GBUFFER_CODE u_gbuffer_slot
#define GBUFFER_FACE_LOCATION 5
  #endif

// `param`: the BRDF's scalar (shininess, roughness or Minnaert's k).
void gbuffer_store(vec3 P, vec3 N, vec3 albedo, vec3 specular, float param, float metallic) {
    g_position = vec4(P, GBUFFER_CODE);
  #ifdef GBUFFER_COMPACT
    g_normal = vec4(N, albedo.r);
    #ifdef GBUFFER_PIXEL_SCALARS
    g_albedo = vec4(albedo.gb, param, metallic);
    #else
    g_albedo = albedo.gb;
    #endif
    #ifdef GBUFFER_PIXEL_SPECULAR
    g_specular = vec4(specular, 0.0);
    #endif
  #else
    g_normal = vec4(N, param);
    g_albedo = vec4(albedo, metallic);
    g_specular = vec4(specular, u_receive_shadows);
  #endif
}

  #ifdef GBUFFER_FACE_NORMAL
layout(location = GBUFFER_FACE_LOCATION) out vec4 g_face;

void gbuffer_store_face(vec3 face, float terminator_height) {
    g_face = vec4(face, terminator_height);
}
  #endif

#else  // a light pass

uniform sampler2D u_gbuffer_position;
uniform sampler2D u_gbuffer_normal;
uniform sampler2D u_gbuffer_albedo;
  #if !defined(GBUFFER_COMPACT) || defined(GBUFFER_PIXEL_SPECULAR)
uniform sampler2D u_gbuffer_specular;
  #endif
  #ifdef GBUFFER_COMPACT
uniform vec4 u_gbuffer_surfaces[2 * GBUFFER_COMPACT];
  #endif
  #ifdef GBUFFER_FACE_NORMAL
uniform sampler2D u_gbuffer_face;
  #endif
uniform float u_gbuffer_slot;       // the slot this screen pass lights

struct GSample {
    vec3 P;                         // render space
    vec3 N;                         // shading normal
    Surface s;
    bool receives;                  // the instance receives shadows
};

// The surface at pixel `px`; false where it belongs to another slot's pass.
bool gbuffer_load(ivec2 px, out GSample g) {
    vec4 position = texelFetch(u_gbuffer_position, px, 0);
  #ifdef GBUFFER_COMPACT
    int code = int(position.w);
    #ifndef GBUFFER_ONE_SLOT
    if ((code >> 6) != int(u_gbuffer_slot))
        return false;
    #endif
    int id = (code >> 1) & 31;
    vec4 normal = texelFetch(u_gbuffer_normal, px, 0);
    vec4 stored = texelFetch(u_gbuffer_albedo, px, 0);
    vec3 albedo = vec3(normal.w, stored.rg);
    #ifdef GBUFFER_PIXEL_SPECULAR
    vec3 specular = texelFetch(u_gbuffer_specular, px, 0).rgb;
    #else
    vec3 specular = u_gbuffer_surfaces[2 * id].rgb;
    #endif
    #ifdef GBUFFER_PIXEL_SCALARS
    float param = stored.b;
    float metallic = stored.a;
    #else
    float param = u_gbuffer_surfaces[2 * id].w;
    float metallic = u_gbuffer_surfaces[2 * id + 1].x;
    #endif
    // Each BRDF reads one scalar field: shininess, roughness or minnaert_k.
    g.s = Surface(albedo, specular, param, param, metallic, param);
    g.receives = (code & 1) != 0;
  #else
    #ifndef GBUFFER_ONE_SLOT
    if (position.w != u_gbuffer_slot)
        return false;
    #endif
    vec4 normal = texelFetch(u_gbuffer_normal, px, 0);
    vec4 albedo = texelFetch(u_gbuffer_albedo, px, 0);
    vec4 specular = texelFetch(u_gbuffer_specular, px, 0);
    g.s = Surface(albedo.rgb, specular.rgb, normal.w, normal.w, albedo.w, normal.w);
    g.receives = specular.w > 0.5;
  #endif
    g.P = position.xyz;
    g.N = normal.xyz;
    return true;
}

// The geometric normal (the shadow-map lookup's offset) and terminator height at `px`;
// without the face layer, the shading normal and 0.
void gbuffer_face(ivec2 px, vec3 N, out vec3 ng, out float height) {
  #ifdef GBUFFER_FACE_NORMAL
    vec4 face = texelFetch(u_gbuffer_face, px, 0);
    ng = face.xyz;
    height = face.w;
  #else
    ng = N;
    height = 0.0;
  #endif
}

#endif
#endif

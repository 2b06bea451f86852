// Stencil shadow volumes (paper 3.3.2; Everitt & Kilgard 2002, "Practical and
// Robust Stenciled Shadow Volumes"). Every vertex is a corner of one face and
// carries that face's plane; the corners of faces turned away from the light
// go to infinity (w = 0) along the light ray, so each edge's degenerate quad
// opens into a volume side exactly at the silhouette, the lit faces stay as
// the near cap and the unlit ones become the cap at infinity. Unextruded
// vertices go through `place()` unchanged: their depth is bit-identical to
// the prepass (invariant gl_Position), which z-fail's near cap relies on.
#include "include/transform.glsl"

in vec3 in_position;
#if defined(CPU_SILHOUETTE)
in float in_extrude;              // chosen per face on the CPU (shadow_volumes.silhouette_triangles)
#elif !defined(NO_EXTRUDE)
in vec4 in_plane;                 // object-space face plane (n, d), n . x + d = 0
in float in_side;                 // +1 a mesh face, -1 its reversed copy (open meshes)
uniform vec4 u_light_object;      // object-space light: (position, 1) or (towards light, 0)
uniform float u_facing_eps;       // the light within eps of the plane counts as in front
uniform vec4 u_eye_object;        // object-space eye, (position, 1)
uniform int u_faces;              // 0 every face; only 1 lit, 2 unlit, 3 lit and seen through
#endif
uniform vec4 u_light_render;             // render space: (light position, 1) or (travel direction, 0)
#if defined(FINITE_EXTRUSION)
uniform vec4 u_extrude_plane;     // render space (n, k): extruded corners stop on n . p = k (volume_bounds.py)
#endif

void main() {
    vec4 world = place(in_position);
#if defined(CPU_SILHOUETTE)
    bool extrude = in_extrude > 0.5;
#elif defined(NO_EXTRUDE)
    bool extrude = false;
#else
    bool extrude = dot(in_plane, u_light_object) < -u_facing_eps;
    bool seen_through = in_side * dot(in_plane, u_eye_object) <= 0.0;   // culled by the prepass
    if ((u_faces == 1 && extrude) || (u_faces == 2 && !extrude) ||
        (u_faces == 3 && (extrude || !seen_through))) {
        gl_Position = vec4(0.0, 0.0, 0.0, 1.0);   // the whole face collapses: zero area
        return;
    }
#endif
    if (extrude) {
        // The point at infinity in the direction away from the light.
        vec3 away = u_light_render.w > 0.0 ? world.xyz - u_light_render.xyz : u_light_render.xyz;
#if defined(FINITE_EXTRUSION)
        // Where the light ray through this corner meets the plane.
        vec3 from = u_light_render.w > 0.0 ? u_light_render.xyz : world.xyz;
        float s = (u_extrude_plane.w - dot(u_extrude_plane.xyz, from)) / dot(u_extrude_plane.xyz, away);
        gl_Position = u_clip_from_render * vec4(from + away * s, 1.0);
#else
        gl_Position = u_clip_from_render * vec4(away, 0.0);
#endif
    }
}

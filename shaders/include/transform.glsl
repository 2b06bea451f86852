// Object -> clip transform shared by every pass. Positions are camera-relative
// world coordinates (the camera sits at the origin), so huge world offsets lose
// no precision in float32. `invariant` makes every program that uses this
// produce bit-identical depth for the same vertex, which the depth-EQUAL
// lighting passes and the shadow-volume caps rely on.
#ifndef TRANSFORM_GLSL
#define TRANSFORM_GLSL

uniform mat4 u_render_from_object;       // object -> render space
uniform mat4 u_clip_from_render;   // render space -> clip
invariant gl_Position;

vec4 place(vec3 position) {
    vec4 world = u_render_from_object * vec4(position, 1.0);
    gl_Position = u_clip_from_render * world;
    return world;
}

#endif

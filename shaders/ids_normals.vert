// Dataset outputs (frame_outputs "normal", "segmentation"): eye-space normal and instance index.
#include "include/transform.glsl"

in vec3 in_position;
in vec3 in_normal;
uniform mat3 u_normal_from_object;   // object -> render space (world rotation), for normals
uniform mat3 u_eye_from_render;      // the camera's rotation
out vec3 v_normal_eye;

void main() {
    place(in_position);
    v_normal_eye = u_eye_from_render * (u_normal_from_object * in_normal);
}

// rgb: unit eye-space normal (OpenGL camera: x right, y up, z towards the viewer); a: instance index.
in vec3 v_normal_eye;
uniform float u_instance;
out vec4 frag_color;

void main() {
    frag_color = vec4(normalize(v_normal_eye), u_instance);
}

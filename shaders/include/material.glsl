// Material parameters of one draw, and the surface they describe at a point.
#ifndef MATERIAL_GLSL
#define MATERIAL_GLSL

struct Surface {
    vec3 albedo;
    vec3 specular;
    float shininess;
    float roughness;
    float metallic;
    float minnaert_k;
};

uniform vec3 u_diffuse;
uniform vec3 u_specular;
uniform vec3 u_emissive;
uniform float u_shininess;
uniform float u_roughness;
uniform float u_metallic;
uniform float u_minnaert_k;

Surface material_constants() {
    return Surface(u_diffuse, u_specular, u_shininess, u_roughness, u_metallic, u_minnaert_k);
}

#endif

#version 300 es
// Lambert plus ambient with a headlight at the eye, or the object's exact flat colour.
precision highp float;

in vec3 v_position_marker;
in vec3 v_normal_marker;

uniform vec4 u_rgba;
uniform bool u_lit;
uniform float u_brightness;
uniform float u_ambient;
// The eye in marker millimetres, homogeneous: w = 1 for a pinhole projection; w = 0 when
// the projection is affine and the eye is a direction at infinity.
uniform vec4 u_eye_marker;

out vec4 o_color;

void main() {
  vec3 rgb = u_rgba.rgb;
  if (u_lit) {
    vec3 to_eye = normalize(u_eye_marker.xyz - v_position_marker * u_eye_marker.w);
    // Two-sided: the y-flip of the projection and meshes of either winding mean a face's
    // normal may point away from the eye, and the inside of a translucent jaw is seen too.
    float lambert = abs(dot(normalize(v_normal_marker), to_eye));
    rgb *= u_ambient + (1.0 - u_ambient) * lambert;
  }
  o_color = vec4(rgb * u_brightness, u_rgba.a);
}

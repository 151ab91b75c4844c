#version 300 es
// One flat colour, already times the brightness.
precision highp float;

uniform vec3 u_rgb;

out vec4 o_color;

void main() {
  o_color = vec4(u_rgb, 1.0);
}

#version 300 es
// Text in one flat colour, its coverage from a one-channel picture drawn by OpenCV.
precision highp float;

in vec2 v_uv;

uniform sampler2D u_text;
uniform vec3 u_rgb;

out vec4 o_color;

void main() {
  // Black where there is no text: black is transparent on an optical see-through display.
  o_color = vec4(u_rgb * texture(u_text, v_uv).r, 1.0);
}

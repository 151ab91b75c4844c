#version 300 es
// Flat 2-D shapes of the guidance view (lines, rings, discs), triangulated on the CPU in
// normalised device coordinates.
layout(location = 0) in vec2 a_ndc;

void main() {
  gl_Position = vec4(a_ndc, 0.0, 1.0);
}

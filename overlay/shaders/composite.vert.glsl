#version 300 es
// One triangle that covers the viewport, for laying a picture drawn at a lower resolution
// over the display.
out vec2 v_texture;

void main() {
  vec2 corner = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  v_texture = corner;
  gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}

#version 300 es
// A screen-aligned quad for a line of text, made from gl_VertexID alone (a triangle strip
// of four vertices), so the text needs no vertex buffer of its own.
precision highp float;

// The quad in normalised device coordinates: left, bottom, right, top.
uniform vec4 u_rect_ndc;

out vec2 v_uv;

void main() {
  vec2 corner = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1));
  // The text picture's row 0 is its top line; texture row 0 is at v = 0.
  v_uv = vec2(corner.x, 1.0 - corner.y);
  gl_Position = vec4(mix(u_rect_ndc.xy, u_rect_ndc.zw, corner), 0.0, 1.0);
}

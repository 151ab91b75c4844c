#version 300 es
// The volume's bounding box, in the case (marker) frame's millimetres; the fragment shader
// casts the ray through each of its pixels.
layout(location = 0) in vec3 a_position;

uniform mat4 u_clip_from_marker;

out vec3 v_position_marker;

void main() {
  v_position_marker = a_position;
  gl_Position = u_clip_from_marker * vec4(a_position, 1.0);
}

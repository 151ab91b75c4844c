#version 300 es
// Positions arrive in the object's millimetres. The CPU has folded the object's pose and
// the calibrated projection into one clip matrix in double precision, so single
// precision here only has to carry one multiply.
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;

uniform mat4 u_clip_from_object;
uniform mat4 u_marker_from_object;
uniform mat3 u_normal_marker_from_object;  // inverse transpose of the pose's 3x3 part

out vec3 v_position_marker;
out vec3 v_normal_marker;

void main() {
  v_position_marker = (u_marker_from_object * vec4(a_position, 1.0)).xyz;
  v_normal_marker = u_normal_marker_from_object * a_normal;
  gl_Position = u_clip_from_object * vec4(a_position, 1.0);
}

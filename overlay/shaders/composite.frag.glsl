#version 300 es
// The volume's picture, drawn at a lower resolution, scaled up (linear filtering) and
// blended over the meshes: its colours are premultiplied by its opacity.
precision mediump float;

in vec2 v_texture;
uniform sampler2D u_picture;
out vec4 o_color;

void main() { o_color = texture(u_picture, v_texture); }

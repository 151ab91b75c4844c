#version 300 es
// Ray casting through a 3-D texture of Hounsfield units: front to back, a transfer function
// from HU to colour and opacity, gradient shading with a headlight, early termination, a
// clipping plane, and a stop where an opaque mesh surface is in front (its depth from the
// mesh pass). The box's faces are rasterised from both sides; only the fragment where the
// ray leaves the box casts it, so each pixel is shaded once whatever the faces' winding.
precision highp float;
precision highp sampler3D;

in vec3 v_position_marker;

uniform sampler3D u_volume;        // HU, linear filtering
uniform sampler2D u_transfer;      // 256 × 1 RGBA over u_transfer_range
uniform sampler2D u_depth;         // window depth of the opaque meshes, 1 where none
uniform vec2 u_viewport;           // pixels
uniform mat4 u_clip_from_marker;
uniform mat4 u_texture_from_marker;  // marker mm → texture coordinates, [0, 1]³ inside
uniform mat3 u_normal_marker_from_texture;
uniform vec4 u_eye_marker;         // homogeneous: w = 0 for an affine projection
uniform vec2 u_transfer_range;     // HU at the transfer function's first and last entry
uniform float u_step_mm;           // the ray's step
uniform float u_opacity_step_mm;   // the step the transfer function's opacity is for
uniform vec3 u_texel;              // one voxel in texture coordinates, per axis
uniform bool u_shading;
uniform float u_ambient;
uniform float u_brightness;
uniform vec4 u_clip_plane;         // marker mm: samples with dot(xyz, p) + w > 0 are cut away
uniform int u_max_steps;
uniform sampler3D u_blocks;        // the largest value of each block of voxels, nearest
uniform vec3 u_blocks_per_unit;    // blocks per unit of texture coordinate, along each axis
uniform vec3 u_block_lookup;       // texture coordinate → the block texture's coordinate
uniform float u_visible_from;      // the smallest value the transfer function shows
uniform vec3 u_box_lo, u_box_hi;   // the part of [0, 1]³ that holds anything visible
uniform float u_max_gradient;      // per mm; samples on steeper boundaries get no opacity; 0: off

out vec4 o_color;

float hu_at(vec3 t) { return texture(u_volume, t).r; }

void main() {
  // The ray from the eye through this point of the box.
  vec3 depth_row = vec3(u_clip_from_marker[0][3], u_clip_from_marker[1][3], u_clip_from_marker[2][3]);
  vec3 origin;
  vec3 dir;
  if (u_eye_marker.w != 0.0) {
    origin = u_eye_marker.xyz / u_eye_marker.w;
    dir = normalize(v_position_marker - origin);
  } else {
    dir = normalize(u_eye_marker.xyz);
    if (dot(depth_row, dir) < 0.0) dir = -dir;
    origin = v_position_marker - dir * 1.0e4;
  }
  // Where it enters and leaves the box, in millimetres along it.
  vec3 o = (u_texture_from_marker * vec4(origin, 1.0)).xyz;
  vec3 d = (u_texture_from_marker * vec4(dir, 0.0)).xyz;
  vec3 inv = 1.0 / d;
  vec3 ta = (u_box_lo - o) * inv;
  vec3 tb = (u_box_hi - o) * inv;
  vec3 tmin = min(ta, tb), tmax = max(ta, tb);
  float t_enter = max(max(tmin.x, tmin.y), max(tmin.z, 0.0));
  float t_exit = min(min(tmax.x, tmax.y), tmax.z);
  float t_here = dot(v_position_marker - origin, dir);
  if (t_exit <= t_enter || abs(t_here - t_exit) > 1.0e-3 * (1.0 + abs(t_exit)) + 0.01) discard;

  // The opaque meshes' depth at this pixel: the ray stops there. Clip coordinates are
  // linear along the ray, so the stop is where (z/w)/2 + 1/2 reaches that depth.
  float mesh_depth = texture(u_depth, gl_FragCoord.xy / u_viewport).r;
  if (mesh_depth < 1.0) {
    vec4 clip0 = u_clip_from_marker * vec4(origin, 1.0);
    vec4 clipd = u_clip_from_marker * vec4(dir, 0.0);
    float ndc = 2.0 * mesh_depth - 1.0;
    float denominator = clipd.z - ndc * clipd.w;
    if (abs(denominator) > 1.0e-12) {
      float t_stop = (ndc * clip0.w - clip0.z) / denominator;
      if (t_stop > 0.0) t_exit = min(t_exit, t_stop);
    }
  }
  // The clipping plane cuts the ray to an interval too.
  float side0 = dot(u_clip_plane.xyz, origin) + u_clip_plane.w;
  float sided = dot(u_clip_plane.xyz, dir);
  if (abs(sided) > 1.0e-12) {
    float t_plane = -side0 / sided;
    if (sided > 0.0) t_exit = min(t_exit, t_plane); else t_enter = max(t_enter, t_plane);
  } else if (side0 > 0.0) {
    discard;
  }
  if (t_exit <= t_enter) discard;

  // A start offset that differs from pixel to pixel turns the steps' wood grain into noise.
  float jitter = fract(sin(dot(gl_FragCoord.xy, vec2(12.9898, 78.233))) * 43758.5453);
  float t_first = t_enter + jitter * u_step_mm;
  float t = t_first;
  vec3 color = vec3(0.0);
  float alpha = 0.0;
  float scale = 1.0 / (u_transfer_range.y - u_transfer_range.x);
  float exponent = u_step_mm / u_opacity_step_mm;
  for (int i = 0; i < u_max_steps; ++i) {
    if (t > t_exit || alpha > 0.98) break;
    vec3 tc = o + t * d;
    // Empty space: a block whose largest value the transfer function shows nothing of is
    // crossed in one step, to where the ray leaves it.
    if (texture(u_blocks, tc * u_block_lookup).r < u_visible_from) {
      vec3 cell = floor(tc * u_blocks_per_unit);
      vec3 far_side = (cell + step(vec3(0.0), d)) / u_blocks_per_unit;
      vec3 t_faces = (far_side - o) * inv;
      float t_leave = min(min(t_faces.x, t_faces.y), t_faces.z);
      // The next step of the ray's own lattice past the block, so the skip leaves no seam.
      t = max(t + u_step_mm, t_first + u_step_mm * ceil((t_leave - t_first) / u_step_mm + 1.0e-4));
      continue;
    }
    t += u_step_mm;
    float hu = hu_at(tc);
    vec4 tf = texture(u_transfer, vec2(clamp((hu - u_transfer_range.x) * scale, 0.0, 1.0), 0.5));
    if (tf.a < 0.002) continue;
    float a = 1.0 - pow(1.0 - tf.a, exponent);
    vec3 rgb = tf.rgb;
    if (u_shading || u_max_gradient > 0.0) {
      vec3 g = vec3(hu_at(tc + vec3(u_texel.x, 0, 0)) - hu_at(tc - vec3(u_texel.x, 0, 0)),
                    hu_at(tc + vec3(0, u_texel.y, 0)) - hu_at(tc - vec3(0, u_texel.y, 0)),
                    hu_at(tc + vec3(0, 0, u_texel.z)) - hu_at(tc - vec3(0, 0, u_texel.z)));
      // Per unit of texture coordinate along each axis, then into the marker frame: the
      // gradient in value per millimetre.
      vec3 n = u_normal_marker_from_texture * (g / (2.0 * u_texel));
      float len = length(n);
      if (u_max_gradient > 0.0) a *= 1.0 - smoothstep(0.5 * u_max_gradient, u_max_gradient, len);
      if (u_shading) {
        float lambert = len > 1.0e-6 ? abs(dot(n / len, dir)) : 1.0;
        rgb *= u_ambient + (1.0 - u_ambient) * lambert;
      }
    }
    color += (1.0 - alpha) * a * rgb;
    alpha += (1.0 - alpha) * a;
  }
  // Premultiplied, blended over what the meshes drew.
  o_color = vec4(color * u_brightness, alpha);
}

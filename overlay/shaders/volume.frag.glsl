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
  vec3 ta = (vec3(0.0) - o) * inv;
  vec3 tb = (vec3(1.0) - o) * inv;
  vec3 tmin = min(ta, tb), tmax = max(ta, tb);
  float t_enter = max(max(tmin.x, tmin.y), max(tmin.z, 0.0));
  float t_exit = min(min(tmax.x, tmax.y), tmax.z);
  float t_here = dot(v_position_marker - origin, dir);
  if (t_exit <= t_enter || abs(t_here - t_exit) > 1.0e-3 * (1.0 + abs(t_exit)) + 0.01) discard;

  // The opaque meshes' depth at this pixel: the ray stops there.
  float mesh_depth = texture(u_depth, gl_FragCoord.xy / u_viewport).r;
  // Clip coordinates are linear along the ray.
  vec4 clip0 = u_clip_from_marker * vec4(origin, 1.0);
  vec4 clipd = u_clip_from_marker * vec4(dir, 0.0);

  // A start offset that differs from pixel to pixel turns the steps' wood grain into noise.
  float jitter = fract(sin(dot(gl_FragCoord.xy, vec2(12.9898, 78.233))) * 43758.5453);
  float t = t_enter + jitter * u_step_mm;
  vec3 color = vec3(0.0);
  float alpha = 0.0;
  float scale = 1.0 / (u_transfer_range.y - u_transfer_range.x);
  float exponent = u_step_mm / u_opacity_step_mm;
  for (int i = 0; i < u_max_steps; ++i) {
    if (t > t_exit || alpha > 0.98) break;
    vec4 c = clip0 + t * clipd;
    if (0.5 * c.z / c.w + 0.5 >= mesh_depth) break;
    vec3 p = origin + t * dir;
    t += u_step_mm;
    if (dot(u_clip_plane.xyz, p) + u_clip_plane.w > 0.0) continue;
    vec3 tc = o + (t - u_step_mm) * d;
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

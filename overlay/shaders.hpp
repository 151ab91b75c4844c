#pragma once
// The renderer's GL ES 3.0 shaders, embedded at build time from overlay/shaders/*.glsl by
// overlay/embed_shaders.cmake. Internal to the overlay library.

namespace ostd::overlay::shaders {

extern const char* const kMeshVert;
extern const char* const kMeshFrag;
extern const char* const kVolumeVert;
extern const char* const kVolumeFrag;
extern const char* const kCompositeVert;
extern const char* const kCompositeFrag;

}  // namespace ostd::overlay::shaders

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
extern const char* const kTextVert;  // the "no camera" message and other lines of text
extern const char* const kTextFrag;
extern const char* const kFlatVert;  // the guidance view's flat 2-D shapes
extern const char* const kFlatFrag;

}  // namespace ostd::overlay::shaders

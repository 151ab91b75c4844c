#pragma once
// Compiling and linking the overlay's GL ES 3 shader programs, with the driver's log in
// the error when they do not build. Internal to the overlay library.
#include <GLES3/gl3.h>

namespace ostd::overlay {

// Throws ostd::Error naming `name` (e.g. "mesh") and quoting the compiler's or linker's log.
GLuint link_program(const char* vertex_source, const char* fragment_source, const char* name);

}  // namespace ostd::overlay

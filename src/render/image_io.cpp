// STUB: replaced by the PNG/GIF implementation.
#include "render/image_io.hpp"

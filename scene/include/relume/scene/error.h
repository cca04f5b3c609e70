// The scene library's error: a glTF file that cannot be used.
#pragma once

#include "relume/core/error.h"

namespace relume {

// A scene file that cannot be used: missing, malformed, or with content that
// relume does not support. `element` names the glTF element ("accessor 3",
// "mesh 'Floor' primitive 0", "JSON").
class SceneError : public FileError {
  public:
    using FileError::FileError;
};

}  // namespace relume

#pragma once

namespace relume {
// The command-line program relume-make-scene; returns the exit code.
int makeSceneMain(int argc, const char* const* argv);
}  // namespace relume

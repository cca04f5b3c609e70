// Output paths: printf-style frame patterns ("out/frame_%04d.exr"), parent
// directories, extensions. Pure functions apart from createParentDirectory.
#pragma once

#include <string>

namespace relume {

// Expands a printf-style frame pattern ("out/frame_%04d.exr") for frame n.
// Throws UsageError when the pattern has no single %d-style field.
std::string formatFramePath(const std::string& pattern, int frame);
bool hasFrameField(const std::string& pattern);

// Creates the directory that will hold `path` (a file, a frame pattern, or a
// cache directory), with its parents; nothing when it has no directory part.
// Throws IoError naming the directory.
void createParentDirectory(const std::string& path);

// Replaces a path's extension (".exr" → ".png").
std::string withExtension(const std::string& path, const std::string& extension);

}  // namespace relume

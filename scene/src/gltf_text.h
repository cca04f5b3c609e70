// User text (names, URIs, types) as it goes into a one-line message of the
// glTF loader: control characters become '?', and anything past 80
// characters is cut (at a UTF-8 character boundary) and marked with "…", so
// that a megabyte data: URI or a name with a newline cannot flood or break
// the line. Pure functions, thread-safe.
#pragma once

#include <string>

namespace relume::detail {

// `text` clipped as above.
std::string clip(const std::string& text);
// A number from the file, shortest form ("0", "1e+300"), for messages.
std::string num(double x);
// " 'NAME'" (clipped) after an element, or nothing for an unnamed one.
std::string quoted(const std::string& name);
// tinygltf's messages quote the input (a whole data: URI, say): every word is
// clipped, the lines become one, and the whole stays under 400 bytes.
std::string clipWords(const std::string& message);

}  // namespace relume::detail

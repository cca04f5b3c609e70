#include "relume/core/frame_path.h"

#include <cctype>
#include <filesystem>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "relume/core/error.h"
#include "relume/core/parse.h"

namespace relume {

namespace {

// Finds printf-style "%d", "%4d" or "%04d" fields: [begin, end) of each.
std::vector<std::pair<size_t, size_t>> frameFields(const std::string& pattern) {
    std::vector<std::pair<size_t, size_t>> fields;
    for (size_t i = 0; i < pattern.size(); ++i) {
        if (pattern[i] != '%') continue;
        size_t j = i + 1;
        while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) ++j;
        if (j < pattern.size() && pattern[j] == 'd') fields.emplace_back(i, j + 1);
    }
    return fields;
}

}  // namespace

bool hasFrameField(const std::string& pattern) {
    return frameFields(pattern).size() == 1;
}

std::string formatFramePath(const std::string& pattern, int frame) {
    auto fields = frameFields(pattern);
    if (fields.size() != 1)
        throw UsageError("-o", "'" + parse::quoted(pattern) +
                                   "' needs exactly one frame number field such as %04d");
    auto [begin, end] = fields.front();
    std::string spec = pattern.substr(begin + 1, end - begin - 2);  // "04", "4" or ""
    // A frame number has at most 10 digits; a wider field is a typo, not a request for
    // megabytes of padding.
    constexpr size_t kMaxFieldWidth = 16;
    if (spec.size() > 4 || (!spec.empty() && std::stoul(spec) > kMaxFieldWidth))
        throw UsageError("-o", "'" + parse::quoted(pattern) + "': the frame number field %" +
                                   parse::quoted(spec) + "d is wider than " +
                                   std::to_string(kMaxFieldWidth) + " digits");
    const size_t width = spec.empty() ? 0 : std::stoul(spec);
    const std::string digits = !spec.empty() && spec[0] == '0'
                                   ? fmt::format("{:0{}d}", frame, width)
                                   : fmt::format("{:{}d}", frame, width);
    return pattern.substr(0, begin) + digits + pattern.substr(end);
}

void createParentDirectory(const std::string& path) {
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    if (dir.empty()) return;
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
        throw IoError(dir.string(), "cannot create the output directory" +
                                        (ec ? ": " + ec.message() : std::string()));
}

std::string withExtension(const std::string& path, const std::string& extension) {
    return std::filesystem::path(path).replace_extension(extension).string();
}

}  // namespace relume

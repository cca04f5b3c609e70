#include "gltf_text.h"

#include <cstdio>

namespace relume::detail {

constexpr size_t kClipChars = 80;

std::string clip(const std::string& text) {
    std::string out;
    size_t chars = 0;
    for (size_t i = 0; i < text.size(); ++i) {
        auto c = static_cast<unsigned char>(text[i]);
        bool continuation = (c & 0xC0) == 0x80;
        if (!continuation && chars++ == kClipChars) return out + "…";
        out += c < 0x20 || c == 0x7F ? '?' : static_cast<char>(c);
    }
    return out;
}

std::string num(double x) {
    char b[32];
    std::snprintf(b, sizeof(b), "%.9g", x);
    return b;
}

std::string quoted(const std::string& name) {
    return name.empty() ? "" : " '" + clip(name) + "'";
}

std::string clipWords(const std::string& message) {
    std::string out, word;
    auto flush = [&] {
        out += clip(word);
        word.clear();
    };
    for (char c : message) {
        if (c == '\n' || c == '\r' || c == ' ' || c == '\t') {
            flush();
            if (!out.empty() && out.back() != ' ') out += ' ';
        } else
            word += c;
    }
    flush();
    while (!out.empty() && out.back() == ' ') out.pop_back();
    // And the whole message stays short (tinygltf may list many problems).
    constexpr size_t kMaxBytes = 400;
    if (out.size() > kMaxBytes) {
        size_t cut = kMaxBytes;
        while (cut > 0 && (static_cast<unsigned char>(out[cut]) & 0xC0) == 0x80) --cut;
        out = out.substr(0, cut) + "…";
    }
    return out;
}

}  // namespace relume::detail

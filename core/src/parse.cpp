#include "relume/core/parse.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "relume/core/error.h"

namespace relume::parse {

std::string quoted(const std::string& text) {
    constexpr size_t kMaxQuoted = 80;
    if (text.size() <= kMaxQuoted) return text;
    size_t cut = kMaxQuoted;
    while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;  // UTF-8
    return text.substr(0, cut) + "\u2026";
}

std::string validUtf8(const std::string& text) {
    std::string out;
    out.reserve(text.size());
    const auto* b = reinterpret_cast<const unsigned char*>(text.data());
    const size_t n = text.size();
    for (size_t i = 0; i < n;) {
        // The length of the sequence at i, 0 when it is not well formed.
        size_t len = 0;
        const unsigned char c = b[i];
        auto cont = [&](size_t k, unsigned char lo = 0x80, unsigned char hi = 0xBF) {
            return i + k < n && b[i + k] >= lo && b[i + k] <= hi;
        };
        if (c < 0x80)
            len = 1;
        else if (c >= 0xC2 && c <= 0xDF && cont(1))
            len = 2;
        else if (c == 0xE0 && cont(1, 0xA0) && cont(2))
            len = 3;
        else if (((c >= 0xE1 && c <= 0xEC) || c == 0xEE || c == 0xEF) && cont(1) && cont(2))
            len = 3;
        else if (c == 0xED && cont(1, 0x80, 0x9F) && cont(2))
            len = 3;
        else if (c == 0xF0 && cont(1, 0x90) && cont(2) && cont(3))
            len = 4;
        else if (c >= 0xF1 && c <= 0xF3 && cont(1) && cont(2) && cont(3))
            len = 4;
        else if (c == 0xF4 && cont(1, 0x80, 0x8F) && cont(2) && cont(3))
            len = 4;
        if (len == 0) {
            static const char kHex[] = "0123456789abcdef";
            out += "\\x";
            out.push_back(kHex[c >> 4]);
            out.push_back(kHex[c & 15]);
            ++i;
        } else {
            out.append(text, i, len);
            i += len;
        }
    }
    return out;
}

double number(const std::string& text, const std::string& option) {
    if (text.empty()) throw UsageError(option, "expected a number, got an empty value");
    const char* begin = text.c_str();
    char* end = nullptr;
    errno = 0;
    double value = std::strtod(begin, &end);
    // Decimal only: strtod also reads hexadecimal ("0x10" is 16), "inf",
    // "nan" and leading white space, none of which a user means as a number.
    if (text.find_first_not_of("0123456789+-.eE") != std::string::npos ||
        end != begin + text.size() || errno == ERANGE || !std::isfinite(value))
        throw UsageError(option, "expected a finite number, got '" + quoted(text) + "'");
    return value;
}

long integer(const std::string& text, const std::string& option, long min, long max) {
    const char* begin = text.c_str();
    char* end = nullptr;
    errno = 0;
    long value = std::strtol(begin, &end, 10);
    if (text.empty() || text.find_first_not_of("0123456789+-") != std::string::npos ||
        end != begin + text.size() || errno == ERANGE)
        throw UsageError(option, "expected an integer, got '" + quoted(text) + "'");
    if (value < min || value > max)
        throw UsageError(option, "expected an integer in [" + std::to_string(min) + ", " +
                                     std::to_string(max) + "], got " + quoted(text));
    return value;
}

InclusiveRange inclusiveRange(const std::string& text, const std::string& option, long min,
                              long max) {
    const size_t colon = text.find(':');
    if (colon == std::string::npos)
        throw UsageError(option, "expected A:B, got '" + quoted(text) + "'");
    InclusiveRange range;
    range.first = integer(text.substr(0, colon), option, min, max);
    range.last = integer(text.substr(colon + 1), option, min, max);
    if (range.last < range.first)
        throw UsageError(option, "end " + std::to_string(range.last) + " is before start " +
                                     std::to_string(range.first));
    return range;
}

std::vector<double> numberList(const std::string& text, size_t expectedCount,
                               const std::string& option) {
    std::vector<double> values;
    size_t start = 0;
    while (true) {
        size_t comma = text.find(',', start);
        values.push_back(number(text.substr(start, comma - start), option));
        if (comma == std::string::npos) break;
        start = comma + 1;
    }
    if (values.size() != expectedCount)
        throw UsageError(option, "expected " + std::to_string(expectedCount) +
                                     " comma-separated numbers, got '" + quoted(text) + "'");
    return values;
}

std::map<std::string, std::string> keyValues(const std::string& text,
                                             const std::vector<std::string>& allowedKeys,
                                             const std::string& option) {
    std::map<std::string, std::string> result;
    std::istringstream tokens(text);
    std::string token;
    while (tokens >> token) {
        size_t eq = token.find('=');
        if (eq == std::string::npos || eq == 0)
            throw UsageError(option, "expected key=value, got '" + quoted(token) + "'");
        std::string key = token.substr(0, eq);
        bool allowed = false;
        for (const auto& k : allowedKeys) allowed = allowed || k == key;
        if (!allowed) {
            std::string list;
            for (const auto& k : allowedKeys) list += (list.empty() ? "" : ", ") + k;
            throw UsageError(option,
                             "unknown key '" + quoted(key) + "' (expected one of: " + list + ")");
        }
        if (!result.emplace(key, token.substr(eq + 1)).second)
            throw UsageError(option, "key '" + quoted(key) + "' given twice");
    }
    return result;
}

}  // namespace relume::parse

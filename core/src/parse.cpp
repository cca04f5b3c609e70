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

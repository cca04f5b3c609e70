// Strict parsing of command-line values: numbers must be complete and finite,
// lists must have the expected length. Every failure is a UsageError naming
// the option and the offending text.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace relume::parse {

double number(const std::string& text, const std::string& option);

// `text` for quoting in a one-line message: at most 80 characters, longer
// text cut with "…" (a flag value or a file's string may be megabytes).
std::string quoted(const std::string& text);

// `text` with every byte that is not part of a well-formed UTF-8 sequence
// (RFC 3629: no overlong forms, no surrogates, nothing above U+10FFFF) written
// as the four characters \xNN: text from a request or a file name made safe
// for JSON and terminals, the bad bytes still visible.
std::string validUtf8(const std::string& text);
long integer(const std::string& text, const std::string& option, long min, long max);

// "A:B", both ends integers in [min, max] and A <= B: an inclusive range, in
// whatever numbering the caller counts (frames 1-based, trees 0-based).
// UsageError naming `option`: "expected A:B, got '…'", an end outside
// [min, max], or "end B is before start A".
struct InclusiveRange {
    long first = 0, last = 0;
};
InclusiveRange inclusiveRange(const std::string& text, const std::string& option, long min,
                              long max);
std::vector<double> numberList(const std::string& text, size_t expectedCount,
                               const std::string& option);

// Splits "k1=v1 k2=v2" into a map; rejects keys outside `allowedKeys`, repeated
// keys and tokens without '='.
std::map<std::string, std::string> keyValues(const std::string& text,
                                             const std::vector<std::string>& allowedKeys,
                                             const std::string& option);

}  // namespace relume::parse

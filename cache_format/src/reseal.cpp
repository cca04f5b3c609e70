#include "relume/cache_format/reseal.h"

#include <cstddef>
#include <cstring>

#include <xxhash.h>

#include "checked.h"
#include "relume/cache_format/format.h"

namespace relume::cache {

namespace {

template <class T>
T loadAt(const std::vector<uint8_t>& bytes, uint64_t offset) {
    T value;
    std::memcpy(&value, bytes.data() + offset, sizeof value);
    return value;
}

template <class T>
void storeAt(std::vector<uint8_t>& bytes, uint64_t offset, const T& value) {
    std::memcpy(bytes.data() + offset, &value, sizeof value);
}

}  // namespace

void resealManifest(std::vector<uint8_t>& m) {
    if (m.size() < sizeof(ManifestHeader)) return;
    const uint32_t count = loadAt<uint32_t>(m, offsetof(ManifestHeader, sectionCount));
    const uint64_t tableSize = uint64_t{count} * sizeof(SectionEntry);
    const bool tableFits = detail::rangeWithin(sizeof(ManifestHeader), tableSize, m.size());
    for (uint32_t i = 0; tableFits && i < count; ++i) {
        const uint64_t at = sizeof(ManifestHeader) + uint64_t{i} * sizeof(SectionEntry);
        auto entry = loadAt<SectionEntry>(m, at);
        const auto size = detail::checkedMul(entry.recordSize, entry.recordCount);
        if (size && detail::rangeWithin(entry.offset, *size, m.size())) {
            entry.checksum = XXH64(m.data() + entry.offset, *size, kChecksumSeed);
            storeAt(m, at, entry);
        }
    }
    if (tableFits) {
        storeAt<uint64_t>(m, offsetof(ManifestHeader, sectionTableChecksum),
                          XXH64(m.data() + sizeof(ManifestHeader), tableSize, kChecksumSeed));
    }
    storeAt<uint64_t>(m, offsetof(ManifestHeader, headerChecksum),
                      XXH64(m.data(), offsetof(ManifestHeader, headerChecksum), kChecksumSeed));
}

uint64_t resealSegment(std::vector<uint8_t>& s) {
    if (s.size() < kSegmentHeaderBytes) return 0;
    const uint64_t indexOffset = loadAt<uint64_t>(s, offsetof(SegmentHeader, indexOffset));
    const uint64_t indexChecksum =
        indexOffset <= s.size()
            ? XXH64(s.data() + indexOffset, s.size() - indexOffset, kChecksumSeed)
            : 0;
    storeAt(s, offsetof(SegmentHeader, indexChecksum), indexChecksum);
    storeAt<uint64_t>(s, kSegmentHeaderChecksumOffset,
                      XXH64(s.data(), kSegmentHeaderChecksumOffset, kChecksumSeed));
    return indexChecksum;
}

bool resealChunk(std::vector<uint8_t>& s, uint64_t chunk) {
    if (s.size() < kSegmentHeaderBytes) return false;
    const auto header = loadAt<SegmentHeader>(s, 0);
    if (chunk >= header.chunkCount || header.chunkCount > s.size() / kChunkBytes) return false;
    const uint64_t chunkAt = kSegmentHeaderBytes + chunk * kChunkBytes;
    const uint64_t sumAt = header.indexOffset + uint64_t{header.runCount} * sizeof(RunEntry) +
                           alignUp8(header.chunkCount * 4) + 8 * chunk;
    if (header.indexOffset > s.size() || sumAt < header.indexOffset ||
        !detail::rangeWithin(chunkAt, kChunkBytes, s.size()) ||
        !detail::rangeWithin(sumAt, 8, s.size()))
        return false;
    storeAt<uint64_t>(s, sumAt, XXH64(s.data() + chunkAt, kChunkBytes, kChecksumSeed));
    return true;
}

}  // namespace relume::cache

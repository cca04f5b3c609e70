// Recomputes the checksums of an edited manifest or segment held in memory,
// so that tests and the fuzz target can reach the checks that lie behind the
// checksums (an offset past the end, overlapping runs). Never used by the
// reader or writer. Fields are read as they are, bounds-checked against the
// buffer; a range that does not fit is left alone.
#pragma once

#include <cstdint>
#include <vector>

namespace relume::cache {

// Section checksums (of the sections inside the buffer), the section table
// checksum and the header checksum.
void resealManifest(std::vector<uint8_t>& manifest);

// Index checksum (from the header's indexOffset to the end of the buffer) and
// header checksum; returns the new index checksum (0 if the buffer is shorter
// than the header page), which the manifest's SEGS record must repeat.
uint64_t resealSegment(std::vector<uint8_t>& segment);

// Recomputes chunk `chunk`'s XXH64 in a segment's index, after an edit of its
// bytes (then resealSegment); false, changing nothing, when the chunk or its
// checksum lies outside the buffer or beyond the header's chunkCount.
bool resealChunk(std::vector<uint8_t>& segment, uint64_t chunk);

}  // namespace relume::cache

// Conversions between the cache's records (cache_format, plain floats as
// stored) and the scene types the estimator computes with. The one place that
// knows both layouts; the precompute writes through it, the player reads
// through it.
#pragma once

#include <cstdint>
#include <vector>

#include "relume/cache_format/format.h"
#include "relume/cache_format/span.h"
#include "relume/estimator/key.h"
#include "relume/estimator/tree.h"
#include "relume/scene/camera.h"
#include "relume/scene/gbuffer.h"

namespace relume::estimator {

cache::CameraRecord cameraRecord(const Camera& camera);
Camera cameraFromRecord(const cache::CameraRecord& record);

// A key as stored: position, axis, profile, cones, n_k, the peak density
// pl_k(axis) = 1 / ∫a dω (1/sr) and the total power (W, RGB).
cache::KeyRecord keyRecord(const Key& key);
// The stored key as a light named "key N" (N = index + 1, as users count)
// whose peak intensity is power × peak density.
Key keyFromRecord(const cache::KeyRecord& record, uint32_t index);
std::vector<Key> keysFromRecords(cache::Span<cache::KeyRecord> records);

cache::TreeRecord treeRecord(const TreeFirstHit& tree);
TreeFirstHit treeFromRecord(const cache::TreeRecord& record);
std::vector<TreeFirstHit> treesFromRecords(cache::Span<cache::TreeRecord> records);

// A G-buffer as stored (the precompute's GBUF section; the player's own
// direct samples): position, normal, albedo and the hit flag per sample.
std::vector<cache::GBufferSample> gbufferRecords(const GBuffer& gbuffer);

}  // namespace relume::estimator

#include "relume/live/live_engine.h"

#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/writer.h"
#include "relume/core/error.h"
#include "relume/core/stopwatch.h"
#include "relume/estimator/estimator.h"
#include "relume/estimator/records.h"
#include "relume/transport/transport.h"

namespace relume {
namespace {

// The settings a live layer records: the cache's own build parameters (the
// append contract), this program, keys chosen live.
std::string layerSettings(BuildSettings s, const std::string& program) {
    s.program = program;
    s.keys = KeySource{};
    s.treesPerKey = 0;
    s.shardIndex = s.shardCount = 0;
    return toJson(s);
}

std::vector<uint32_t> allTiles(const CachePlayer& player) {
    std::vector<uint32_t> tiles(player.reader().tileCount());
    for (uint32_t t = 0; t < tiles.size(); ++t) tiles[t] = t;
    return tiles;
}

}  // namespace

// The window's terms: per key a slot, per tree a row of terms by slot.
struct LiveEngine::Window {
    std::map<uint32_t, uint32_t> slotOf;  // key → slot
    std::vector<uint32_t> freeSlots;
    uint32_t slots = 0;
    std::map<uint32_t, std::vector<double>> rows;  // tree → terms by slot, trees ascending
};

LiveEngine::LiveEngine(CachePlayer& player, std::string cacheDir, LiveOptions options)
    : player_(player),
      cacheDir_(std::move(cacheDir)),
      options_(std::move(options)),
      window_(std::make_unique<Window>()) {
    settings_ = buildSettingsFromJson(player_.reader().manifest().layerSettings(0), cacheDir_);
    PreparePhases phases;
    gather_ = std::make_unique<GatherInputs>(
        prepareGather(player_.scene(), player_.camera(), player_.keys(), settings_,
                      options_.threads, phases, static_cast<uint32_t>(player_.keys().size())));
    // Every tile's samples and block mates once, for all the trees to come
    // (when they fit: a few MiB at 256×256, some hundred at 1280×720 × 4 spp).
    prepareTiles(*gather_, player_.width(), player_.height(), options_.threads,
                 options_.preparedTileBytes);
    if (options_.writeBehind) {
        if (!player_.reader().isComplete())
            throw FileError(cacheDir_, "cache",
                            "is incomplete: its last layer must be finished before it grows");
        options_.write.settingsJson = layerSettings(settings_, options_.program);
        options_.write.seed = settings_.seed;
        options_.write.openCommitted = true;
        writer_ = std::make_unique<WriteBehind>(cacheDir_, options_.write);
    }
}

LiveEngine::~LiveEngine() = default;

PreparedKey LiveEngine::shoot(const PunctualLight& light, uint32_t trees) {
    std::lock_guard<std::mutex> lock(shootMutex_);
    if (stopping_) throw Stopped();
    PreparedKey p;
    p.key.light = light;
    p.key.trees = trees;
    std::vector<Key> keys = player_.keys();
    p.keyIndex = static_cast<uint32_t>(keys.size());
    p.firstTree = static_cast<uint32_t>(player_.treeCount());
    keys.push_back(p.key);
    const int threads = workerThreads(options_.threads);
    tbb::task_arena arena(threads);

    Stopwatch t;
    ShootSettings shoot;
    static_cast<BuildParameters&>(shoot) = settings_;
    shoot.threads = threads;
    shoot.firstKey = p.keyIndex;
    Forest& forest = gather_->forest;
    forest = shootForest(player_.scene(), *gather_->tracer, keys, shoot);
    forest.firstTree = p.firstTree;
    p.timing.rays += forest.raysTraced;
    p.timing.shoot = t.lap();

    // The new trees' D over every key; every other tree's grown by the new key's terms.
    computeDenominators(forest, keys, *gather_->tracer, threads);
    std::vector<TreeFirstHit> before = player_.trees();
    arena.execute([&] { estimator::addKeysToDenominators(before, {p.key}, *gather_->tracer); });
    p.timing.rays += forest.trees.size() * keys.size() + before.size();
    p.trees.keys = {p.key};
    p.trees.denominatorsBefore.reserve(before.size());
    for (const TreeFirstHit& b : before) p.trees.denominatorsBefore.push_back(b.denominator);
    for (const Tree& tree : forest.trees) p.trees.trees.push_back(tree);
    p.timing.denominators = t.lap();

    auto tiles = std::make_shared<std::vector<TileChunks>>(player_.reader().tileCount());
    const GatherTotals totals = gatherTiles(*gather_, player_.width(), allTiles(player_),
                                            p.firstTree, threads, &stopping_, [&](GatheredTile& g) {
                                                TileChunks& c = (*tiles)[g.tileIndex];
                                                c.trees = std::move(g.trees);
                                                c.chunks = std::move(g.chunks);
                                            });
    if (stopping_) throw Stopped();
    p.timing.rays += totals.occlusionRays;
    p.trees.tiles = std::move(tiles);
    p.timing.gather = t.lap();
    return p;
}

void LiveEngine::adoptCommitted() {
    if (!writer_) return;
    if (std::unique_ptr<cache::CacheReader> r = writer_->takeCommittedReader())
        player_.adoptReader(std::move(r));
}

uint32_t LiveEngine::add(PreparedKey p) {
    adoptCommitted();
    if (p.keyIndex != player_.keys().size() || p.firstTree != player_.treeCount())
        throw std::logic_error(fmt::format(
            "LiveEngine::add: key {} with trees from {}, but the player has {} keys and {} trees",
            p.keyIndex, p.firstTree, player_.keys().size(), player_.treeCount()));
    if (writer_) {
        WriteBatch batch;
        batch.firstTree = p.firstTree;
        batch.keys.push_back(estimator::keyRecord(p.key));
        for (const TreeFirstHit& t : p.trees.trees) batch.trees.push_back(estimator::treeRecord(t));
        batch.denominators = p.trees.denominatorsBefore;
        for (const TreeFirstHit& t : p.trees.trees) batch.denominators.push_back(t.denominator);
        batch.tiles = p.trees.tiles;
        player_.addTrees(std::move(p.trees));
        writer_->push(std::move(batch));
    } else {
        player_.addTrees(std::move(p.trees));
    }
    return p.keyIndex;
}

Frame LiveEngine::renderWindow(const std::vector<PunctualLight>& lights,
                               const std::vector<uint32_t>& windowKeys, WindowTiming* timing) {
    const Stopwatch start;
    const std::vector<Key>& keys = player_.keys();
    const std::vector<TreeFirstHit>& trees = player_.trees();
    std::vector<uint32_t> order;  // the window's keys, each once, in their order
    for (const uint32_t k : windowKeys) {
        if (k >= keys.size())
            throw std::out_of_range("key " + std::to_string(k) + " is not in the cache");
        if (std::find(order.begin(), order.end(), k) == order.end()) order.push_back(k);
    }
    Window& w = *window_;
    // Keys that left the window take their terms with them.
    for (auto it = w.slotOf.begin(); it != w.slotOf.end();) {
        if (std::find(order.begin(), order.end(), it->first) != order.end()) {
            ++it;
            continue;
        }
        w.freeSlots.push_back(it->second);
        for (auto row = w.rows.begin(); row != w.rows.end();)
            row = trees[row->first].key == it->first ? w.rows.erase(row) : std::next(row);
        it = w.slotOf.erase(it);
    }
    // Keys that enter: their terms for the window's trees, then their trees'
    // terms for the window's keys (theirs included).
    uint64_t terms = 0;
    tbb::task_arena arena(workerThreads(options_.threads));
    for (const uint32_t k : order) {
        if (w.slotOf.count(k)) continue;
        uint32_t slot;
        if (!w.freeSlots.empty()) {
            slot = w.freeSlots.back();
            w.freeSlots.pop_back();
        } else {
            slot = w.slots++;
            for (auto& row : w.rows) row.second.resize(w.slots, 0.0);
        }
        w.slotOf[k] = slot;
        std::vector<std::pair<uint32_t, std::vector<double>*>> rows;
        for (auto& row : w.rows) rows.emplace_back(row.first, &row.second);
        const std::vector<Key> entering{keys[k]};
        arena.execute([&] {
            tbb::parallel_for(size_t{0}, rows.size(), [&](size_t i) {
                std::vector<double> t;
                estimator::visibleKeyTerms(trees[rows[i].first], entering, *gather_->tracer, t);
                (*rows[i].second)[slot] = t[0];
            });
        });
        terms += rows.size();
        std::vector<uint32_t> slotKeys;
        std::vector<Key> windowKeyList;
        for (const auto& [key, s] : w.slotOf) {
            slotKeys.push_back(s);
            windowKeyList.push_back(keys[key]);
        }
        std::vector<uint32_t> newTrees;
        for (uint32_t i = 0; i < trees.size(); ++i)
            if (trees[i].key == k) newTrees.push_back(i);
        std::vector<std::vector<double>> newRows(newTrees.size(),
                                                 std::vector<double>(w.slots, 0.0));
        arena.execute([&] {
            tbb::parallel_for(size_t{0}, newTrees.size(), [&](size_t i) {
                std::vector<double> t;
                estimator::visibleKeyTerms(trees[newTrees[i]], windowKeyList, *gather_->tracer, t);
                for (size_t j = 0; j < t.size(); ++j) newRows[i][slotKeys[j]] = t[j];
            });
        });
        terms += newTrees.size() * windowKeyList.size();
        for (size_t i = 0; i < newTrees.size(); ++i) w.rows[newTrees[i]] = std::move(newRows[i]);
    }
    const double termSeconds = start.seconds();
    // D_w(s) = Σ_{k ∈ window} in the window's order: renderWindow's sum.
    std::vector<uint32_t> slots;
    for (const uint32_t k : order) slots.push_back(w.slotOf[k]);
    std::vector<uint32_t> index;
    std::vector<double> d;
    index.reserve(w.rows.size());
    d.reserve(w.rows.size());
    for (const auto& [tree, row] : w.rows) {
        double sum = 0.0;
        for (const uint32_t s : slots) sum += row[s];
        index.push_back(tree);
        d.push_back(sum);
    }
    if (timing) {
        timing->terms = termSeconds;
        timing->sum = start.seconds() - termSeconds;
        timing->rays = terms;
    }
    return player_.renderSubset(lights, index, d);
}

WriteBehindStatus LiveEngine::writeStatus() const {
    return writer_ ? writer_->status() : WriteBehindStatus{};
}

void LiveEngine::flush() {
    if (writer_) writer_->flush();
}

bool LiveEngine::finishInterruptedLayer(const CachePlayer& player, const std::string& cacheDir,
                                        const LiveOptions& options) {
    const cache::CacheReader& reader = player.reader();
    if (reader.isComplete()) return false;
    const auto layers = reader.layers();
    if (layers.size() < 2)
        throw FileError(cacheDir, "layer 0",
                        "is an incomplete build: finish it with relume-precompute (its own "
                        "command again) before it grows");
    const cache::LayerRecord& last = layers[layers.size() - 1];
    const BuildSettings settings =
        buildSettingsFromJson(reader.manifest().layerSettings(0), cacheDir);
    cache::WriterOptions wopt;
    wopt.syncToDisk = options.write.syncToDisk;
    wopt.maxSegmentBytes = options.write.segmentBytes;
    cache::CacheWriter writer = cache::CacheWriter::open(cacheDir, wopt);
    PreparePhases phases;
    // The layer's trees again, with the streams of their global key indices.
    GatherInputs in = prepareGather(player.scene(), player.camera(), player.keys(), settings,
                                    options.threads, phases, last.firstKey);
    in.forest.firstTree = last.firstTree;
    gatherTiles(in, player.width(), writer.tilesToDo(), last.firstTree, options.threads, nullptr,
                [&](GatheredTile& g) {
                    writer.writeTile(g.tileIndex, g.trees.data(), g.chunks.data(), g.trees.size());
                });
    writer.commit();
    return true;
}

}  // namespace relume

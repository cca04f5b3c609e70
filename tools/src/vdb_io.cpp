// The only translation unit with OpenVDB headers (they take ~20 s to compile).
#include "relume/tools/vdb_io.h"

#include <cstdio>
#include <filesystem>
#include <mutex>
#include <ostream>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wpedantic"
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/points/PointAttribute.h>
#include <openvdb/points/PointConversion.h>
#include <openvdb/points/PointCount.h>
#include <openvdb/points/PointDataGrid.h>
#include <openvdb/tools/PointIndexGrid.h>
#pragma GCC diagnostic pop

#include "relume/core/error.h"
#include "relume/core/file.h"

namespace relume::vdb {
namespace {

void initialize() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

void addMetadata(openvdb::GridBase& grid, const std::map<std::string, std::string>& metadata) {
    for (const auto& [key, value] : metadata) grid.insertMeta(key, openvdb::StringMetadata(value));
}

// What openvdb::io::File::write does (a seekable archive: grid offsets
// written, so that readers can seek), but to a stream we opened:
// io::File opens its file by name, which would follow a link planted there
// (relume/core/file.h says why not), and io::Stream writes no offsets.
class SeekableStreamArchive : public openvdb::io::Archive {
  public:
    explicit SeekableStreamArchive(std::ostream& os) : os_(os) {}
    void writeSeekable(const openvdb::GridPtrVec& grids) const {
        Archive::write(os_, grids, /*seekable=*/true);
    }

  private:
    std::ostream& os_;
};

// Writes `grids` to a temporary created exclusively beside PATH
// (PATH.PID.N.tmp, file.h), then renames it to PATH.
void writeGrids(const std::string& path, const openvdb::GridPtrVec& grids) {
    std::error_code ec;
    std::filesystem::path parent = std::filesystem::path(path).parent_path();
    if (!parent.empty()) {
        std::filesystem::create_directories(parent, ec);
        if (ec)
            throw IoError(parent.string(), "cannot create the output directory: " + ec.message());
    }
    TemporaryFile file(path);  // removed on any failure
    TemporaryFileBuffer buffer(file);
    try {
        std::ostream os(&buffer);
        SeekableStreamArchive(os).writeSeekable(grids);
        os.flush();
    } catch (const openvdb::Exception& e) {
        throw IoError(path, std::string("cannot write the VDB file: ") + e.what());
    }
    buffer.finish();  // the first write error, naming the temporary
    file.commit();
}

openvdb::GridPtrVecPtr readGrids(const std::string& path) {
    initialize();
    try {
        openvdb::io::File file(path);
        file.open(false);  // no delayed loading: the grids outlive the file
        openvdb::GridPtrVecPtr grids = file.getGrids();
        file.close();
        return grids;
    } catch (const openvdb::Exception& e) {
        throw IoError(path, std::string("cannot read the VDB file: ") + e.what());
    }
}

openvdb::GridBase::Ptr findGrid(const openvdb::GridPtrVec& grids, const std::string& path,
                                const std::string& name) {
    for (const auto& g : grids)
        if (g->getName() == name) return g;
    throw IoError(path, "grid '" + name + "': not in the file");
}

}  // namespace

void writeFloatGrid(const std::string& path, const DenseFloatGrid& grid) {
    initialize();
    if (grid.values.size() != static_cast<size_t>(grid.nx) * grid.ny * grid.nz)
        throw std::invalid_argument("writeFloatGrid: values.size() != nx·ny·nz");
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    openvdb::math::Transform::Ptr transform =
        openvdb::math::Transform::createLinearTransform(grid.voxelSize);
    transform->postTranslate(
        openvdb::Vec3d(grid.originWorld.x, grid.originWorld.y, grid.originWorld.z));
    g->setTransform(transform);
    g->setName(grid.name);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto accessor = g->getAccessor();
    size_t i = 0;
    for (int z = 0; z < grid.nz; ++z)
        for (int y = 0; y < grid.ny; ++y)
            for (int x = 0; x < grid.nx; ++x)
                accessor.setValue(openvdb::Coord(x, y, z), grid.values[i++]);
    addMetadata(*g, grid.metadata);
    writeGrids(path, {g});
}

void writePoints(const std::string& path, const PointSet& points) {
    initialize();
    namespace vp = openvdb::points;
    const size_t n = points.positionsWorld.size();
    if (points.key.size() != n || points.tree.size() != n || points.denominator.size() != n)
        throw std::invalid_argument(
            "writePoints: attribute arrays differ in length from the positions");
    std::vector<openvdb::Vec3f> positions(n);
    for (size_t i = 0; i < n; ++i)
        positions[i] = openvdb::Vec3f(points.positionsWorld[i].x, points.positionsWorld[i].y,
                                      points.positionsWorld[i].z);
    vp::PointAttributeVector<openvdb::Vec3f> positionWrapper(positions);
    // About 8 points per voxel; a fixed size when there are too few points to say.
    double voxelSize = n >= 2 ? static_cast<double>(vp::computeVoxelSize(positionWrapper, 8)) : 0.1;
    if (!(voxelSize > 0.0)) voxelSize = 0.1;
    openvdb::math::Transform::Ptr transform =
        openvdb::math::Transform::createLinearTransform(voxelSize);
    auto index = openvdb::tools::createPointIndexGrid<openvdb::tools::PointIndexGrid>(
        positionWrapper, *transform);
    vp::PointDataGrid::Ptr grid = vp::createPointDataGrid<vp::NullCodec, vp::PointDataGrid>(
        *index, positionWrapper, *transform);
    vp::appendAttribute<int32_t>(grid->tree(), "key");
    vp::appendAttribute<int32_t>(grid->tree(), "tree");
    vp::appendAttribute<float>(grid->tree(), "D");
    using IndexTree = openvdb::tools::PointIndexTree;
    vp::populateAttribute<vp::PointDataTree, IndexTree, vp::PointAttributeVector<int32_t>>(
        grid->tree(), index->tree(), "key", vp::PointAttributeVector<int32_t>(points.key));
    vp::populateAttribute<vp::PointDataTree, IndexTree, vp::PointAttributeVector<int32_t>>(
        grid->tree(), index->tree(), "tree", vp::PointAttributeVector<int32_t>(points.tree));
    vp::populateAttribute<vp::PointDataTree, IndexTree, vp::PointAttributeVector<float>>(
        grid->tree(), index->tree(), "D", vp::PointAttributeVector<float>(points.denominator));
    grid->setName(points.name);
    addMetadata(*grid, points.metadata);
    // The same points as a float grid of counts per voxel, for viewers that read no points
    // (Blender's Volume objects): a fog volume on the points grid's voxels.
    openvdb::FloatGrid::Ptr counts = openvdb::FloatGrid::create(0.0f);
    counts->setTransform(transform->copy());
    counts->setName(points.name + "_count");
    counts->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto accessor = counts->getAccessor();
    for (const openvdb::Vec3f& p : positions) {
        const openvdb::Coord ijk = transform->worldToIndexCellCentered(openvdb::Vec3d(p));
        accessor.setValue(ijk, accessor.getValue(ijk) + 1.0f);
    }
    counts->insertMeta("relume:quantity", openvdb::StringMetadata("first hits per voxel"));
    writeGrids(path, {grid, counts});
}

std::vector<GridSummary> readSummary(const std::string& path) {
    std::vector<GridSummary> out;
    const openvdb::GridPtrVecPtr grids = readGrids(path);  // kept alive for the loop
    for (const auto& base : *grids) {
        GridSummary s;
        s.name = base->getName();
        s.valueType = base->valueType();
        s.activeVoxels = base->activeVoxelCount();
        for (auto it = base->beginMeta(); it != base->endMeta(); ++it)
            if (it->second->typeName() == openvdb::StringMetadata::staticTypeName())
                s.metadata[it->first] = it->second->str();
        if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) {
            bool first = true;
            for (auto it = g->cbeginValueOn(); it; ++it) {
                float v = *it;
                s.minValue = first ? v : std::min(s.minValue, v);
                s.maxValue = first ? v : std::max(s.maxValue, v);
                first = false;
            }
        } else if (auto p = openvdb::gridPtrCast<openvdb::points::PointDataGrid>(base)) {
            s.pointCount = openvdb::points::pointCount(p->tree());
            auto leaf = p->tree().cbeginLeaf();
            if (leaf)
                for (const auto& [attr, index] : leaf->attributeSet().descriptor().map()) {
                    (void)index;
                    s.attributes.push_back(attr);
                }
        }
        out.push_back(s);
    }
    return out;
}

float sampleFloatGrid(const std::string& path, const std::string& name, const glm::dvec3& world) {
    openvdb::GridPtrVecPtr grids = readGrids(path);
    auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(findGrid(*grids, path, name));
    if (!g) throw IoError(path, "grid '" + name + "': not a float grid");
    openvdb::Coord ijk =
        g->transform().worldToIndexCellCentered(openvdb::Vec3d(world.x, world.y, world.z));
    return g->getConstAccessor().getValue(ijk);
}

PointSet readPoints(const std::string& path, const std::string& name) {
    openvdb::GridPtrVecPtr grids = readGrids(path);
    auto g = openvdb::gridPtrCast<openvdb::points::PointDataGrid>(findGrid(*grids, path, name));
    if (!g) throw IoError(path, "grid '" + name + "': not a points grid");
    PointSet s;
    s.name = name;
    for (auto leaf = g->tree().cbeginLeaf(); leaf; ++leaf) {
        const auto& descriptor = leaf->attributeSet().descriptor();
        for (const char* attr : {"P", "key", "tree", "D"})
            if (descriptor.find(attr) == openvdb::points::AttributeSet::INVALID_POS)
                throw IoError(path, std::string("grid '") + name + "': no attribute " + attr);
        openvdb::points::AttributeHandle<openvdb::Vec3f> position(leaf->constAttributeArray("P"));
        openvdb::points::AttributeHandle<int32_t> key(leaf->constAttributeArray("key"));
        openvdb::points::AttributeHandle<int32_t> tree(leaf->constAttributeArray("tree"));
        openvdb::points::AttributeHandle<float> denominator(leaf->constAttributeArray("D"));
        for (auto it = leaf->beginIndexOn(); it; ++it) {
            openvdb::Vec3d w =
                g->transform().indexToWorld(position.get(*it) + it.getCoord().asVec3d());
            s.positionsWorld.emplace_back(static_cast<float>(w.x()), static_cast<float>(w.y()),
                                          static_cast<float>(w.z()));
            s.key.push_back(key.get(*it));
            s.tree.push_back(tree.get(*it));
            s.denominator.push_back(denominator.get(*it));
        }
    }
    return s;
}

}  // namespace relume::vdb

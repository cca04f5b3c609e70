// OpenVDB files written by relume-inspect: a dense float grid (the coverage
// volume) and a points grid (the trees' first hits), and their read-back (for
// the tests, through the OpenVDB library). Every OpenVDB header lives in
// vdb_io.cpp alone: this interface names no OpenVDB type.
//
// Files are written to a temporary created exclusively beside PATH
// (PATH.PID.N.tmp: never through a link planted there, relume/core/file.h)
// and renamed. Errors are IoError naming the
// file. openvdb::initialize() is called as needed (thread-safe, idempotent).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace relume::vdb {

// A dense block of voxels: voxel (i, j, k) has its centre at
// originWorld + voxelSize · (i, j, k) (metres) and value values[(k·ny + j)·nx + i].
struct DenseFloatGrid {
    std::string name;  // the grid's name in the file ("coverage")
    glm::dvec3 originWorld{0.0};
    double voxelSize = 1.0;  // metres
    int nx = 0, ny = 0, nz = 0;
    std::vector<float> values;
    std::map<std::string, std::string> metadata;  // string metadata on the grid
};

// Writes it as a FloatGrid (background 0, every voxel active, the grid class
// "fog volume" so that Blender and Houdini show it as a density).
void writeFloatGrid(const std::string& path, const DenseFloatGrid& grid);

// Points with per-point attributes, written as a PointDataGrid named `name`
// with a position attribute P and the int32 attribute "key", the float
// attribute "D" (and "tree", int32, the tree index), and beside it the float
// grid NAME_count: the points per voxel of the same voxels (a fog volume, for
// viewers that read no points grids).
struct PointSet {
    std::string name;  // "firsthits"
    std::vector<glm::vec3> positionsWorld;
    std::vector<int32_t> key, tree;
    std::vector<float> denominator;  // written as "D"
    std::map<std::string, std::string> metadata;
};
void writePoints(const std::string& path, const PointSet& points);

// What a file holds, read back through openvdb::io::File.
struct GridSummary {
    std::string name, valueType;  // e.g. "coverage", "float"; "firsthits", "ptdataidx28_32"
    uint64_t activeVoxels = 0;
    float minValue = 0, maxValue = 0;     // float grids: over the active voxels
    uint64_t pointCount = 0;              // points grids
    std::vector<std::string> attributes;  // points grids: attribute names
    std::map<std::string, std::string> metadata;
};
std::vector<GridSummary> readSummary(const std::string& path);

// The value of float grid `name` at the voxel nearest `world` (background
// where there is none).
float sampleFloatGrid(const std::string& path, const std::string& name, const glm::dvec3& world);

// Every point of points grid `name`, in the file's order (not the written one).
PointSet readPoints(const std::string& path, const std::string& name);

}  // namespace relume::vdb

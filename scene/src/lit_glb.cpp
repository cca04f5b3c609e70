#include "relume/scene/lit_glb.h"

#include <cstdint>
#include <cstring>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "relume/core/file.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

void append(std::vector<uint8_t>& bin, const void* data, size_t size) {
    const auto* p = static_cast<const uint8_t*>(data);
    bin.insert(bin.end(), p, p + size);
    while (bin.size() % 4 != 0) bin.push_back(0);  // every view 4-aligned
}

void appendU32(std::string& out, uint32_t v) {
    out.append(reinterpret_cast<const char*>(&v), 4);
}

}  // namespace

std::string litGlbBytes(const Scene& scene, const std::vector<glm::vec2>& lightmapUvs,
                        const std::vector<unsigned char>& png, const std::string& generator) {
    const size_t vertices = scene.positionsWorld.size();
    if (lightmapUvs.size() != vertices)
        throw std::invalid_argument("writeLitGlb: " + std::to_string(lightmapUvs.size()) +
                                    " lightmap UVs for " + std::to_string(vertices) + " vertices");
    // Flat normals of each triangle's front (counter-clockwise) side.
    std::vector<glm::vec3> normals(vertices);
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (size_t t = 0; t < vertices / 3; ++t) {
        const glm::vec3* v = &scene.positionsWorld[3 * t];
        glm::vec3 n = glm::cross(v[1] - v[0], v[2] - v[0]);
        const float length = glm::length(n);
        n = length > 0.0f ? n / length : glm::vec3(0, 1, 0);
        for (int k = 0; k < 3; ++k) {
            normals[3 * t + static_cast<size_t>(k)] = n;
            lo = glm::min(lo, v[k]), hi = glm::max(hi, v[k]);
        }
    }
    std::vector<uint8_t> bin;
    std::vector<size_t> offsets;
    auto view = [&](const void* data, size_t size) {
        offsets.push_back(bin.size());
        append(bin, data, size);
    };
    view(scene.positionsWorld.data(), vertices * sizeof(glm::vec3));
    view(normals.data(), vertices * sizeof(glm::vec3));
    view(lightmapUvs.data(), vertices * sizeof(glm::vec2));
    view(png.data(), png.size());
    const size_t sizes[4] = {vertices * 12, vertices * 12, vertices * 8, png.size()};
    using nlohmann::json;
    json views = json::array();
    for (int i = 0; i < 4; ++i) {
        json v = {{"buffer", 0},
                  {"byteOffset", offsets[static_cast<size_t>(i)]},
                  {"byteLength", sizes[i]}};
        if (i < 3) v["target"] = 34962;  // ARRAY_BUFFER
        views.push_back(v);
    }
    const json doc = {
        {"asset", {{"version", "2.0"}, {"generator", generator}}},
        {"extensionsUsed", {"KHR_materials_unlit"}},
        {"scene", 0},
        {"scenes", {{{"nodes", {0}}}}},
        {"nodes", {{{"mesh", 0}, {"name", "relit scene"}}}},
        {"meshes",
         {{{"name", "relit scene"},
           {"primitives",
            {{{"attributes",
               {{"POSITION", 0}, {"NORMAL", 1}, {"TEXCOORD_0", 2}, {"TEXCOORD_1", 2}}},
              {"material", 0},
              {"mode", 4}}}}}}},
        {"materials",
         {{{"name", "relit lightmap"},
           {"doubleSided", true},
           {"pbrMetallicRoughness",
            {{"baseColorTexture", {{"index", 0}, {"texCoord", 1}}},
             {"metallicFactor", 0.0},
             {"roughnessFactor", 1.0}}},
           {"extensions", {{"KHR_materials_unlit", json::object()}}}}}},
        {"samplers",
         {{{"magFilter", 9729}, {"minFilter", 9729}, {"wrapS", 33071}, {"wrapT", 33071}}}},
        {"textures", {{{"sampler", 0}, {"source", 0}}}},
        {"images", {{{"bufferView", 3}, {"mimeType", "image/png"}}}},
        {"buffers", {{{"byteLength", bin.size()}}}},
        {"bufferViews", views},
        {"accessors",
         {{{"bufferView", 0},
           {"componentType", 5126},
           {"count", vertices},
           {"type", "VEC3"},
           {"min", {lo.x, lo.y, lo.z}},
           {"max", {hi.x, hi.y, hi.z}}},
          {{"bufferView", 1}, {"componentType", 5126}, {"count", vertices}, {"type", "VEC3"}},
          {{"bufferView", 2}, {"componentType", 5126}, {"count", vertices}, {"type", "VEC2"}}}},
    };
    std::string text = doc.dump();
    while (text.size() % 4 != 0) text.push_back(' ');
    // GLB: a 12-byte header, the JSON chunk, the BIN chunk; lengths are u32.
    if (12 + 8 + uint64_t{text.size()} + 8 + uint64_t{bin.size()} > UINT32_MAX)
        throw std::invalid_argument("a glb holds at most 4 GiB");
    std::string out;
    appendU32(out, 0x46546C67u);  // "glTF"
    appendU32(out, 2);
    appendU32(out, static_cast<uint32_t>(12 + 8 + text.size() + 8 + bin.size()));
    appendU32(out, static_cast<uint32_t>(text.size()));
    appendU32(out, 0x4E4F534Au);  // "JSON"
    out += text;
    appendU32(out, static_cast<uint32_t>(bin.size()));
    appendU32(out, 0x004E4942u);  // "BIN\0"
    out.append(reinterpret_cast<const char*>(bin.data()), bin.size());
    return out;
}

void writeLitGlb(const std::string& path, const Scene& scene,
                 const std::vector<glm::vec2>& lightmapUvs, const std::vector<unsigned char>& png,
                 const std::string& generator) {
    std::string bytes;
    try {
        bytes = litGlbBytes(scene, lightmapUvs, png, generator);
    } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(path + ": " + e.what());
    }
    writeFileAtomically(path, bytes);
}

}  // namespace relume

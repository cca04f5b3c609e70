// glTF 2.0 loading with tinygltf: geometry under the node hierarchy, Lambertian
// materials with baseColor textures (decoded by OpenImageIO), cameras and
// KHR_lights_punctual lights, both with their node animation. The JSON's shape is
// checked first (gltf_json_shape.h), accessors are read by gltf_accessors.h.
//
// Every size and index in the file is checked before it is used; a violation is
// a SceneError naming the file and the element.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <set>

#include <tiny_gltf.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>

#include "gltf_accessors.h"
#include "gltf_json_shape.h"
#include "gltf_text.h"
#include "relume/core/color.h"
#include "relume/core/error.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/scene/error.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

using detail::checkGltfJsonShape;
using detail::clip;
using detail::clipWords;
using detail::GltfAccessors;
using detail::num;
using detail::quoted;

// Raw bytes of every image, kept by the tinygltf callback and decoded later,
// only for the images that a material actually uses as base colour.
struct ImageBytes {
    std::vector<std::vector<unsigned char>> byImage;
};

bool keepImageBytes(tinygltf::Image*, const int imageIndex, std::string*, std::string*, int, int,
                    const unsigned char* bytes, int size, void* user) {
    auto* store = static_cast<ImageBytes*>(user);
    if (imageIndex < 0) return false;
    if (store->byImage.size() <= static_cast<size_t>(imageIndex))
        store->byImage.resize(static_cast<size_t>(imageIndex) + 1);
    store->byImage[static_cast<size_t>(imageIndex)].assign(bytes, bytes + std::max(size, 0));
    return true;
}

class GltfLoader {
  public:
    using Components = GltfAccessors::Components;

    GltfLoader(const std::string& path, const LoadOptions& options,
               const unsigned char* bytes = nullptr, size_t size = 0)
        : path_(path), options_(options), bytes_(bytes), size_(size) {}

    Scene load();

  private:
    [[noreturn]] void fail(const std::string& element, const std::string& message) const {
        throw SceneError(path_, element, message);
    }

    void parseFile();
    void checkExtensions();
    std::vector<int> rootNodes();
    void traverse(int nodeIndex, const glm::mat4& parentWorld, std::vector<int>& path);
    void addMesh(int meshIndex, const glm::mat4& worldFromMesh);
    void addPrimitive(const tinygltf::Mesh& mesh, int meshIndex, int primIndex,
                      const glm::mat4& world);
    void addCamera(int nodeIndex, const glm::mat4& world, const std::vector<int>& path);
    void addLight(int nodeIndex, int lightIndex, const std::vector<int>& path);
    void loadMaterials();
    int textureFor(int gltfTextureIndex, const std::string& element);
    Texture decodeImage(int imageIndex, const std::string& element);
    int trackFor(NodeChainAnimation& chain, int nodeIndex, const std::string& targetPath);

    glm::mat4 nodeLocal(const tinygltf::Node& node, int nodeIndex) const;
    AnimatedNode animatedNode(int nodeIndex, NodeChainAnimation& chain);

    std::string path_;
    LoadOptions options_;
    const unsigned char* bytes_;  // the file's bytes while parsing (or the caller's)
    size_t size_;
    tinygltf::Model model_;
    GltfAccessors accessors_{model_, path_};  // reads model_ once parseFile() has filled it
    ImageBytes imageBytes_;
    Scene scene_;
    std::vector<int> materialMap_;  // glTF material → Scene material (index = gltf index)
    int defaultMaterial_ = -1;
    std::map<int, int> textureMap_;  // glTF texture → Scene texture
    std::vector<int> texCoordOfMaterial_;
    std::set<int> camerasSeen_;
    bool warnedEmissive_ = false;
    bool warnedClamp_ = false;
    std::vector<float> materialMaxAlbedo_;  // per Scene material
    size_t degenerateTriangles_ = 0;
    // Primitives drawn with and without TEXCOORD_1, and the first without.
    size_t primitivesWithLightmapUv_ = 0, primitivesWithoutLightmapUv_ = 0;
    std::string firstWithoutLightmapUv_;
};

void GltfLoader::parseFile() {
    std::vector<unsigned char> file;
    if (!bytes_) {
        FILE* f = std::fopen(path_.c_str(), "rb");
        if (!f) fail("file", std::string("cannot open: ") + std::strerror(errno));
        unsigned char chunk[1 << 16];
        size_t got;
        while ((got = std::fread(chunk, 1, sizeof(chunk), f)) > 0)
            file.insert(file.end(), chunk, chunk + got);
        bool failed = std::ferror(f) != 0;
        int error = errno;
        std::fclose(f);
        if (failed) fail("file", std::string("cannot read: ") + std::strerror(error));
        bytes_ = file.data();
        size_ = file.size();
    }
    if (size_ > std::numeric_limits<uint32_t>::max())
        fail("file", "is " + std::to_string(size_) +
                         " bytes; glTF files of 4 GiB or more are not "
                         "supported");
    const bool binary = size_ >= 4 && std::memcmp(bytes_, "glTF", 4) == 0;

    // The JSON (of a GLB: its first chunk, when the header is sound; tinygltf
    // reports a broken header or malformed JSON itself).
    const char* jsonBegin = reinterpret_cast<const char*>(bytes_);
    size_t jsonSize = size_;
    if (binary) {
        uint32_t chunkLength = 0, chunkType = 0;
        if (size_ >= 20) {
            std::memcpy(&chunkLength, bytes_ + 12, 4);
            std::memcpy(&chunkType, bytes_ + 16, 4);
        }
        jsonSize =
            size_ >= 20 && chunkType == 0x4E4F534A && chunkLength <= size_ - 20 ? chunkLength : 0;
        jsonBegin += 20;
    }
    if (jsonSize > 0) {
        nlohmann::json root =
            nlohmann::json::parse(jsonBegin, jsonBegin + jsonSize, nullptr, false);
        if (!root.is_discarded()) checkGltfJsonShape(root, path_);
    }

    tinygltf::TinyGLTF gltf;
    gltf.SetImageLoader(keepImageBytes, &imageBytes_);
    std::string err, warn;
    const size_t slash = path_.find_last_of("/\\");
    const std::string baseDir = slash == std::string::npos ? "" : path_.substr(0, slash);
    const auto size32 = static_cast<unsigned int>(size_);
    bool ok =
        binary ? gltf.LoadBinaryFromMemory(&model_, &err, &warn, bytes_, size32, baseDir)
               : gltf.LoadASCIIFromString(&model_, &err, &warn,
                                          reinterpret_cast<const char*>(bytes_), size32, baseDir);
    if (!warn.empty()) log::warn(path_ + ": " + clipWords(warn));
    bytes_ = nullptr;  // tinygltf has copied what it needs
    size_ = 0;
    if (!ok) {
        std::string e = clipWords(err);
        fail(binary ? "GLB" : "JSON", e.empty() ? "tinygltf could not parse the file" : e);
    }
}

void GltfLoader::checkExtensions() {
    for (const auto& ext : model_.extensionsRequired) {
        bool understood = ext == "KHR_lights_punctual";
        // Material extensions only refine a BRDF that relume replaces by
        // Lambertian anyway: accepted, and ignored.
        bool ignorable = ext.rfind("KHR_materials_", 0) == 0;
        if (ignorable)
            log::warn(path_ + ": required extension '" + clip(ext) +
                      "' is ignored (relume is Lambertian)");
        if (!understood && !ignorable)
            fail("extensionsRequired",
                 "the file requires extension '" + clip(ext) + "', which relume does not support");
    }
}

glm::mat4 GltfLoader::nodeLocal(const tinygltf::Node& node, int nodeIndex) const {
    std::string element = "node " + std::to_string(nodeIndex) + quoted(node.name);
    // Finite in float too: 1e300 is a finite double but an infinite float.
    auto finite = [&](const std::vector<double>& v, const char* what) {
        for (size_t i = 0; i < v.size(); ++i) {
            if (!std::isfinite(v[i])) fail(element, std::string(what) + " is not finite");
            if (std::abs(v[i]) > static_cast<double>(std::numeric_limits<float>::max()))
                fail(element, std::string(what) + " element " + std::to_string(i) + " (" +
                                  num(v[i]) + ") is beyond the range of float");
        }
    };
    if (!node.matrix.empty()) {
        if (node.matrix.size() != 16) fail(element, "matrix must have 16 numbers");
        finite(node.matrix, "matrix");
        // glTF node matrices are affine (decomposable into TRS): the last row
        // is 0 0 0 1; a zero or projective matrix has no position.
        const double row[4] = {node.matrix[3], node.matrix[7], node.matrix[11], node.matrix[15]};
        if (std::abs(row[0]) > 1e-6 || std::abs(row[1]) > 1e-6 || std::abs(row[2]) > 1e-6 ||
            std::abs(row[3] - 1.0) > 1e-6)
            fail(element, "matrix's last row is " + num(row[0]) + " " + num(row[1]) + " " +
                              num(row[2]) + " " + num(row[3]) +
                              ", but must be 0 0 0 1 (glTF node matrices are affine)");
        glm::mat4 m;
        for (int i = 0; i < 16; ++i)
            glm::value_ptr(m)[i] = static_cast<float>(node.matrix[i]);  // column-major, as glTF
        return m;
    }
    AnimatedNode a;
    if (!node.translation.empty()) {
        if (node.translation.size() != 3) fail(element, "translation must have 3 numbers");
        finite(node.translation, "translation");
        a.translation = glm::vec3(node.translation[0], node.translation[1], node.translation[2]);
    }
    if (!node.rotation.empty()) {
        if (node.rotation.size() != 4) fail(element, "rotation must have 4 numbers");
        finite(node.rotation, "rotation");
        glm::quat q(static_cast<float>(node.rotation[3]), static_cast<float>(node.rotation[0]),
                    static_cast<float>(node.rotation[1]), static_cast<float>(node.rotation[2]));
        if (glm::length(q) < 1e-6f) fail(element, "rotation quaternion is zero");
        a.rotation = glm::normalize(q);
    }
    if (!node.scale.empty()) {
        if (node.scale.size() != 3) fail(element, "scale must have 3 numbers");
        finite(node.scale, "scale");
        a.scale = glm::vec3(node.scale[0], node.scale[1], node.scale[2]);
    }
    return a.localAt(0.0, {});
}

bool finiteMatrix(const glm::mat4& m) {
    for (int i = 0; i < 16; ++i)
        if (!std::isfinite(glm::value_ptr(m)[i])) return false;
    return true;
}

void GltfLoader::loadMaterials() {
    materialMap_.assign(model_.materials.size(), -1);
    texCoordOfMaterial_.assign(model_.materials.size(), 0);
    for (size_t i = 0; i < model_.materials.size(); ++i) {
        const auto& m = model_.materials[i];
        std::string element = "material " + std::to_string(i) + quoted(m.name);
        Material mat;
        mat.name = m.name;
        const auto& f = m.pbrMetallicRoughness.baseColorFactor;
        if (f.size() >= 3) {
            for (int c = 0; c < 3; ++c)
                if (!std::isfinite(f[static_cast<size_t>(c)]) || f[static_cast<size_t>(c)] < 0)
                    fail(element, "baseColorFactor must be finite and non-negative");
            mat.baseColorFactor = glm::vec3(f[0], f[1], f[2]);
        }
        const auto& tex = m.pbrMetallicRoughness.baseColorTexture;
        if (tex.index >= 0 && !options_.albedoOverride) {
            mat.baseColorTexture = textureFor(tex.index, element + " baseColorTexture");
            texCoordOfMaterial_[i] = tex.texCoord;
            if (tex.extensions.count("KHR_texture_transform"))
                log::warn(path_ + ": " + element + ": KHR_texture_transform is ignored");
        }
        bool emissive = m.emissiveTexture.index >= 0 ||
                        std::any_of(m.emissiveFactor.begin(), m.emissiveFactor.end(),
                                    [](double e) { return e > 0; });
        if (emissive && !warnedEmissive_) {
            warnedEmissive_ = true;
            log::warn(path_ + ": " + element +
                      " is emissive; emissive materials are ignored (only punctual lights light a "
                      "scene)");
        }
        if (options_.albedoOverride) mat.baseColorFactor = *options_.albedoOverride;
        materialMap_[i] = static_cast<int>(scene_.materials.size());
        scene_.materials.push_back(mat);
    }
    if (options_.albedoOverride) {
        bool textured = std::any_of(model_.materials.begin(), model_.materials.end(),
                                    [](const tinygltf::Material& m) {
                                        return m.pbrMetallicRoughness.baseColorTexture.index >= 0;
                                    });
        if (textured) log::warn(path_ + ": --albedo replaces the scene's base colour textures");
    }
    // The glTF default material (base colour 1), for primitives without one.
    Material def;
    def.name = "glTF default material";
    if (options_.albedoOverride) def.baseColorFactor = *options_.albedoOverride;
    defaultMaterial_ = static_cast<int>(scene_.materials.size());
    scene_.materials.push_back(def);
    // The brightest albedo each material can produce, for the clamp warning.
    for (const auto& mat : scene_.materials) {
        glm::vec3 brightest = mat.baseColorFactor;
        if (mat.baseColorTexture >= 0) {
            glm::vec3 texel(0.0f);
            for (const auto& t :
                 scene_.textures[static_cast<size_t>(mat.baseColorTexture)].texelsLinear)
                texel = glm::max(texel, t);
            brightest *= texel;
        }
        materialMaxAlbedo_.push_back(maxComponent(brightest));
    }
}

int GltfLoader::textureFor(int gltfTextureIndex, const std::string& element) {
    auto it = textureMap_.find(gltfTextureIndex);
    if (it != textureMap_.end()) return it->second;
    if (static_cast<size_t>(gltfTextureIndex) >= model_.textures.size())
        fail(element, "texture " + std::to_string(gltfTextureIndex) +
                          " out of range (the file has " + std::to_string(model_.textures.size()) +
                          ")");
    const auto& t = model_.textures[static_cast<size_t>(gltfTextureIndex)];
    std::string texElement = "texture " + std::to_string(gltfTextureIndex) + quoted(t.name);
    if (t.source < 0 || static_cast<size_t>(t.source) >= model_.images.size())
        fail(texElement, "image source " + std::to_string(t.source) +
                             " out of range (KTX/WebP extensions are not supported)");
    Texture texture = decodeImage(t.source, texElement);
    if (t.sampler >= 0) {
        if (static_cast<size_t>(t.sampler) >= model_.samplers.size())
            fail(texElement, "sampler " + std::to_string(t.sampler) + " out of range");
        const auto& s = model_.samplers[static_cast<size_t>(t.sampler)];
        auto wrap = [](int w) {
            return w == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE     ? Wrap::ClampToEdge
                   : w == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? Wrap::MirroredRepeat
                                                                : Wrap::Repeat;
        };
        texture.wrapS = wrap(s.wrapS);
        texture.wrapT = wrap(s.wrapT);
        texture.nearest = s.magFilter == TINYGLTF_TEXTURE_FILTER_NEAREST;
    }
    int index = static_cast<int>(scene_.textures.size());
    scene_.textures.push_back(std::move(texture));
    textureMap_[gltfTextureIndex] = index;
    return index;
}

Texture GltfLoader::decodeImage(int imageIndex, const std::string& element) {
    const auto& img = model_.images[static_cast<size_t>(imageIndex)];
    std::string imgElement = "image " + std::to_string(imageIndex) +
                             quoted(img.name.empty() ? img.uri : img.name) + " of " + element;
    if (static_cast<size_t>(imageIndex) >= imageBytes_.byImage.size() ||
        imageBytes_.byImage[static_cast<size_t>(imageIndex)].empty())
        fail(imgElement, "no image data");
    auto& bytes = imageBytes_.byImage[static_cast<size_t>(imageIndex)];
    const bool png = bytes.size() >= 8 && std::memcmp(bytes.data(), "\x89PNG", 4) == 0;
    const bool jpeg = bytes.size() >= 3 && bytes[0] == 0xFF && bytes[1] == 0xD8 && bytes[2] == 0xFF;
    if (!png && !jpeg) fail(imgElement, "not a PNG or JPEG image (the formats of core glTF)");
    // A PNG header of a few bytes may claim 65536 × 65536: refused before
    // anything is allocated for it (8192 × 8192 is the largest texture relume decodes).
    auto check = [](int width, int height, int channels) -> std::string {
        if (width <= 0 || height <= 0 || channels <= 0 || width > 65536 || height > 65536)
            return "bad image size " + std::to_string(width) + "x" + std::to_string(height);
        constexpr int64_t kMaxPixels = int64_t{8192} * 8192;
        if (int64_t{width} * height > kMaxPixels || channels > 4)
            return "image is " + std::to_string(width) + "x" + std::to_string(height) + " with " +
                   std::to_string(channels) +
                   " channels; relume decodes at most 8192x8192 pixels of 4 channels";
        return "";
    };
    DecodedImage decoded;
    if (std::string error = decodePngOrJpeg(bytes.data(), bytes.size(), jpeg, check, decoded);
        !error.empty())
        fail(imgElement, error);
    Texture t;
    t.name = img.name.empty() ? img.uri : img.name;
    t.width = decoded.width;
    t.height = decoded.height;
    t.texelsLinear.resize(static_cast<size_t>(t.width) * t.height);
    const int nc = decoded.channels;
    for (size_t i = 0; i < t.texelsLinear.size(); ++i) {
        const float* p = &decoded.pixels[i * static_cast<size_t>(nc)];
        glm::vec3 srgb = nc >= 3 ? glm::vec3(p[0], p[1], p[2]) : glm::vec3(p[0]);
        t.texelsLinear[i] =
            glm::vec3(srgbToLinear(srgb.x), srgbToLinear(srgb.y), srgbToLinear(srgb.z));
    }
    std::vector<unsigned char>().swap(bytes);  // decoded: release the encoded copy
    return t;
}

std::vector<int> GltfLoader::rootNodes() {
    if (!model_.scenes.empty()) {
        int sceneIndex = model_.defaultScene >= 0 ? model_.defaultScene : 0;
        if (static_cast<size_t>(sceneIndex) >= model_.scenes.size())
            fail("scene", "default scene " + std::to_string(sceneIndex) + " out of range");
        return model_.scenes[static_cast<size_t>(sceneIndex)].nodes;
    }
    // No scenes: every node that is nobody's child is a root.
    std::vector<bool> isChild(model_.nodes.size(), false);
    for (const auto& n : model_.nodes)
        for (int c : n.children)
            if (c >= 0 && static_cast<size_t>(c) < isChild.size())
                isChild[static_cast<size_t>(c)] = true;
    std::vector<int> roots;
    for (size_t i = 0; i < isChild.size(); ++i)
        if (!isChild[i]) roots.push_back(static_cast<int>(i));
    return roots;
}

void GltfLoader::traverse(int nodeIndex, const glm::mat4& parentWorld, std::vector<int>& path) {
    if (nodeIndex < 0 || static_cast<size_t>(nodeIndex) >= model_.nodes.size())
        fail(path.empty() ? "scene" : "node " + std::to_string(path.back()),
             "child node " + std::to_string(nodeIndex) + " out of range (the file has " +
                 std::to_string(model_.nodes.size()) + " nodes)");
    if (std::find(path.begin(), path.end(), nodeIndex) != path.end())
        fail("node " + std::to_string(nodeIndex), "the node hierarchy has a cycle");
    const auto& node = model_.nodes[static_cast<size_t>(nodeIndex)];
    glm::mat4 world = parentWorld * nodeLocal(node, nodeIndex);
    path.push_back(nodeIndex);
    if (node.mesh >= 0) addMesh(node.mesh, world);
    if (node.camera >= 0) addCamera(nodeIndex, world, path);
    auto ext = node.extensions.find("KHR_lights_punctual");
    if (ext != node.extensions.end() && ext->second.Has("light"))
        addLight(nodeIndex, ext->second.Get("light").GetNumberAsInt(), path);
    for (int child : node.children) traverse(child, world, path);
    path.pop_back();
}

void GltfLoader::addMesh(int meshIndex, const glm::mat4& worldFromMesh) {
    if (static_cast<size_t>(meshIndex) >= model_.meshes.size())
        fail("mesh " + std::to_string(meshIndex),
             "out of range (the file has " + std::to_string(model_.meshes.size()) + " meshes)");
    const auto& mesh = model_.meshes[static_cast<size_t>(meshIndex)];
    for (size_t p = 0; p < mesh.primitives.size(); ++p)
        addPrimitive(mesh, meshIndex, static_cast<int>(p), worldFromMesh);
}

void GltfLoader::addPrimitive(const tinygltf::Mesh& mesh, int meshIndex, int primIndex,
                              const glm::mat4& world) {
    const auto& prim = mesh.primitives[static_cast<size_t>(primIndex)];
    std::string element = "mesh " + std::to_string(meshIndex) + quoted(mesh.name) + " primitive " +
                          std::to_string(primIndex);
    int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
    if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
        mode != TINYGLTF_MODE_TRIANGLE_FAN) {
        static const char* names[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"};
        fail(element,
             std::string("mode ") +
                 (mode >= 0 && mode < 4 ? names[mode] : std::to_string(mode).c_str()) +
                 " has no surface; relume renders TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN only");
    }
    if (prim.extensions.count("KHR_draco_mesh_compression"))
        fail(element, "Draco-compressed primitives are not supported (decode the file first)");
    auto pos = prim.attributes.find("POSITION");
    if (pos == prim.attributes.end()) fail(element, "has no POSITION attribute");
    std::vector<glm::vec4> positions = accessors_.readVectors(
        pos->second, "POSITION of " + element, TINYGLTF_TYPE_VEC3, Components::Float);

    int material = defaultMaterial_;
    int texCoordSet = 0;
    if (prim.material >= 0) {
        if (static_cast<size_t>(prim.material) >= materialMap_.size())
            fail(element, "material " + std::to_string(prim.material) +
                              " out of range (the file has " + std::to_string(materialMap_.size()) +
                              " materials)");
        material = materialMap_[static_cast<size_t>(prim.material)];
        texCoordSet = texCoordOfMaterial_[static_cast<size_t>(prim.material)];
    }
    std::vector<glm::vec4> uvs;
    if (scene_.materials[static_cast<size_t>(material)].baseColorTexture >= 0) {
        auto uv = prim.attributes.find("TEXCOORD_" + std::to_string(texCoordSet));
        if (uv == prim.attributes.end())
            log::warn(path_ + ": " + element + ": textured material but no TEXCOORD_" +
                      std::to_string(texCoordSet) + "; using (0,0)");
        else {
            uvs = accessors_.readVectors(
                uv->second, "TEXCOORD_" + std::to_string(texCoordSet) + " of " + element,
                TINYGLTF_TYPE_VEC2, Components::FloatOrUnsignedNormalized);
            if (uvs.size() != positions.size())
                fail(element, "TEXCOORD count " + std::to_string(uvs.size()) +
                                  " differs from POSITION count " +
                                  std::to_string(positions.size()));
        }
    }

    // Lightmap UVs: kept per vertex, dropped at the end unless every primitive has them.
    std::vector<glm::vec4> lightmapUvs;
    if (auto uv1 = prim.attributes.find("TEXCOORD_1"); uv1 != prim.attributes.end()) {
        // (The reader refuses non-finite values, naming the element.)
        lightmapUvs =
            accessors_.readVectors(uv1->second, "TEXCOORD_1 of " + element, TINYGLTF_TYPE_VEC2,
                                   Components::FloatOrUnsignedNormalized);
        if (lightmapUvs.size() != positions.size())
            fail(element, "TEXCOORD_1 count " + std::to_string(lightmapUvs.size()) +
                              " differs from POSITION count " + std::to_string(positions.size()));
        ++primitivesWithLightmapUv_;
    } else if (primitivesWithoutLightmapUv_++ == 0) {
        firstWithoutLightmapUv_ = element;
    }

    std::vector<uint32_t> indices;
    if (prim.indices >= 0) {
        indices = accessors_.readIndices(prim.indices, "indices of " + element);
        for (size_t i = 0; i < indices.size(); ++i)
            if (indices[i] >= positions.size())
                fail("accessor " + std::to_string(prim.indices) + " (indices of " + element + ")",
                     "index " + std::to_string(i) + " is " + std::to_string(indices[i]) +
                         ", but there are only " + std::to_string(positions.size()) + " vertices");
    } else {
        indices.resize(positions.size());
        for (size_t i = 0; i < indices.size(); ++i) indices[i] = static_cast<uint32_t>(i);
    }

    // Triangle list from the mode (strip: alternate winding; fan: around vertex 0).
    std::vector<uint32_t> tri;
    if (mode == TINYGLTF_MODE_TRIANGLES) {
        if (indices.size() % 3 != 0)
            log::warn(path_ + ": " + element + ": " + std::to_string(indices.size()) +
                      " indices is not a multiple of 3; the rest is ignored");
        tri.assign(indices.begin(),
                   indices.begin() + static_cast<std::ptrdiff_t>(indices.size() / 3 * 3));
    } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        for (size_t i = 2; i < indices.size(); ++i) {
            bool even = (i % 2) == 0;
            tri.insert(tri.end(), {indices[i - 2], even ? indices[i - 1] : indices[i],
                                   even ? indices[i] : indices[i - 1]});
        }
    } else {
        for (size_t i = 2; i < indices.size(); ++i)
            tri.insert(tri.end(), {indices[0], indices[i - 1], indices[i]});
    }

    for (size_t t = 0; t + 2 < tri.size(); t += 3) {
        glm::vec3 p[3];
        for (int k = 0; k < 3; ++k) {
            glm::vec4 w =
                world * glm::vec4(glm::vec3(positions[tri[t + static_cast<size_t>(k)]]), 1.0f);
            p[k] = glm::vec3(w);
            if (!std::isfinite(p[k].x) || !std::isfinite(p[k].y) || !std::isfinite(p[k].z))
                fail(element, "a transformed position is not finite (check the node transforms)");
        }
        if (glm::length(glm::cross(p[1] - p[0], p[2] - p[0])) <= 0.0f) {
            ++degenerateTriangles_;
            continue;
        }
        for (int k = 0; k < 3; ++k) {
            scene_.positionsWorld.push_back(p[k]);
            scene_.texcoords.push_back(
                uvs.empty() ? glm::vec2(0.0f) : glm::vec2(uvs[tri[t + static_cast<size_t>(k)]]));
            scene_.lightmapTexcoords.push_back(
                lightmapUvs.empty() ? glm::vec2(0.0f)
                                    : glm::vec2(lightmapUvs[tri[t + static_cast<size_t>(k)]]));
            scene_.bounds.extend(p[k]);
        }
        scene_.materialOfTriangle.push_back(static_cast<uint32_t>(material));
    }
    if (!warnedClamp_ && materialMaxAlbedo_[static_cast<size_t>(material)] > kMaxAlbedo) {
        warnedClamp_ = true;
        const Material& m = scene_.materials[static_cast<size_t>(material)];
        log::warn(path_ + ": " + element + ": material '" + clip(m.name) + "' has albedo up to " +
                  std::to_string(materialMaxAlbedo_[static_cast<size_t>(material)]) +
                  "; every albedo is clamped to at most 0.95 (a closed room of albedo 1 has no "
                  "finite solution)");
    }
}

void GltfLoader::addCamera(int nodeIndex, const glm::mat4& world, const std::vector<int>& path) {
    const auto& node = model_.nodes[static_cast<size_t>(nodeIndex)];
    if (static_cast<size_t>(node.camera) >= model_.cameras.size())
        fail("node " + std::to_string(nodeIndex) + quoted(node.name),
             "camera " + std::to_string(node.camera) + " out of range");
    const auto& cam = model_.cameras[static_cast<size_t>(node.camera)];
    std::string element = "camera " + std::to_string(node.camera) + quoted(cam.name);
    if (cam.type != "perspective") {
        log::warn(path_ + ": " + element + " is " + clip(cam.type) +
                  "; only perspective cameras are used");
        return;
    }
    if (!camerasSeen_.insert(node.camera).second) return;  // instanced twice: the first wins
    if (!(cam.perspective.yfov > 0 && cam.perspective.yfov < 3.14159))
        fail(element, "yfov " + std::to_string(cam.perspective.yfov) + " must be in (0, π)");
    Camera c;
    c.name = cam.name.empty() ? node.name : cam.name;
    c.eyeWorld = glm::vec3(world[3]);
    if (!finiteMatrix(world))
        fail(element, "its node's world transform is not finite (check the node transforms)");
    glm::mat3 axes(world);
    for (int i = 0; i < 3; ++i) {
        if (glm::length(axes[i]) <= 0.0f) fail(element, "its node transform is singular");
        axes[i] = glm::normalize(axes[i]);
    }
    c.worldFromCamera = axes;
    c.yfovRad = static_cast<float>(cam.perspective.yfov);
    // Its node chain's animation (root first, the camera's node last), as a
    // light's: the pose must be usable at every animation key (between keys
    // the interpolation is not checked here; the player checks its frames).
    NodeChainAnimation animation;
    for (int n : path) animation.chainRootFirst.push_back(animatedNode(n, animation));
    const std::string nodeElement =
        "node " + std::to_string(nodeIndex) + quoted(node.name) + " (" + element + ")";
    for (double t : animation.keyTimesSeconds()) {
        const glm::mat4 keyed = animation.worldFromLocalAt(t);
        const std::string when = "at animation key time " + num(t) + " s";
        if (!finiteMatrix(keyed))
            fail(nodeElement, "its world transform " + when + " is not finite");
        for (int i = 0; i < 3; ++i)
            if (!(glm::length(glm::vec3(keyed[i])) > 0.0f))
                fail(nodeElement, "its world transform " + when +
                                      " is singular (a zero scale), so the camera has no axes");
    }
    scene_.cameras.push_back(c);
    // Parallel to cameras (Scene::cameraAnimations).
    scene_.cameraAnimations.push_back(std::move(animation));
}

int GltfLoader::trackFor(NodeChainAnimation& chain, int nodeIndex, const std::string& targetPath) {
    // The first animation with a channel for (node, path) drives it.
    for (size_t a = 0; a < model_.animations.size(); ++a) {
        const auto& anim = model_.animations[a];
        for (size_t c = 0; c < anim.channels.size(); ++c) {
            const auto& ch = anim.channels[c];
            if (ch.target_node != nodeIndex || ch.target_path != targetPath) continue;
            std::string element = "animation " + std::to_string(a) + quoted(anim.name) +
                                  " channel " + std::to_string(c);
            if (ch.sampler < 0 || static_cast<size_t>(ch.sampler) >= anim.samplers.size())
                fail(element, "sampler " + std::to_string(ch.sampler) + " out of range");
            const auto& s = anim.samplers[static_cast<size_t>(ch.sampler)];
            KeyframeTrack track;
            track.isRotation = targetPath == "rotation";
            if (s.interpolation == "LINEAR")
                track.interpolation = Interpolation::Linear;
            else if (s.interpolation == "STEP")
                track.interpolation = Interpolation::Step;
            else if (s.interpolation == "CUBICSPLINE")
                track.interpolation = Interpolation::CubicSpline;
            else
                fail(element, "unknown interpolation '" + clip(s.interpolation) + "'");
            auto input = accessors_.readVectors(s.input, "input of " + element,
                                                TINYGLTF_TYPE_SCALAR, Components::Float);
            if (input.empty()) fail(element, "has no keyframes");
            for (size_t k = 0; k < input.size(); ++k) {
                // Frame lists are made from the key span: it stays bounded.
                constexpr float kMaxKeySeconds = 1e4f;
                if (std::abs(input[k].x) > kMaxKeySeconds)
                    fail("accessor " + std::to_string(s.input) + " (input of " + element + ")",
                         "key " + std::to_string(k) + " is at " + num(input[k].x) +
                             " s; relume accepts key times within ±10000 s");
                if (k > 0 && !(input[k].x > input[k - 1].x))
                    fail("accessor " + std::to_string(s.input) + " (input of " + element + ")",
                         "key times must increase strictly, but key " + std::to_string(k) + " is " +
                             std::to_string(input[k].x) + " after " +
                             std::to_string(input[k - 1].x));
                track.timesSeconds.push_back(input[k].x);
            }
            auto output = accessors_.readVectors(
                s.output, "output of " + element,
                track.isRotation ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3,
                track.isRotation ? Components::FloatOrNormalized : Components::Float);
            size_t expected =
                input.size() * (track.interpolation == Interpolation::CubicSpline ? 3 : 1);
            if (output.size() != expected)
                fail("accessor " + std::to_string(s.output) + " (output of " + element + ")",
                     "has " + std::to_string(output.size()) + " values, expected " +
                         std::to_string(expected) + " for " + std::to_string(input.size()) +
                         " keys");
            if (track.isRotation)
                for (size_t k = 0; k < output.size(); ++k)
                    if (glm::length(output[k]) < 1e-6f)
                        fail(
                            "accessor " + std::to_string(s.output) + " (output of " + element + ")",
                            "rotation value " + std::to_string(k) + " is a zero quaternion");
            track.values = std::move(output);
            chain.tracks.push_back(std::move(track));
            return static_cast<int>(chain.tracks.size()) - 1;
        }
    }
    return -1;
}

AnimatedNode GltfLoader::animatedNode(int nodeIndex, NodeChainAnimation& chain) {
    const auto& node = model_.nodes[static_cast<size_t>(nodeIndex)];
    AnimatedNode a;
    a.staticLocal = nodeLocal(node, nodeIndex);
    a.usesTrs = node.matrix.empty();
    if (!a.usesTrs) return a;  // glTF: animated nodes must use TRS, so a matrix is static
    if (node.translation.size() == 3)
        a.translation = glm::vec3(node.translation[0], node.translation[1], node.translation[2]);
    if (node.rotation.size() == 4)
        a.rotation = glm::normalize(
            glm::quat(static_cast<float>(node.rotation[3]), static_cast<float>(node.rotation[0]),
                      static_cast<float>(node.rotation[1]), static_cast<float>(node.rotation[2])));
    if (node.scale.size() == 3) a.scale = glm::vec3(node.scale[0], node.scale[1], node.scale[2]);
    a.translationTrack = trackFor(chain, nodeIndex, "translation");
    a.rotationTrack = trackFor(chain, nodeIndex, "rotation");
    a.scaleTrack = trackFor(chain, nodeIndex, "scale");
    return a;
}

void GltfLoader::addLight(int nodeIndex, int lightIndex, const std::vector<int>& path) {
    const auto& node = model_.nodes[static_cast<size_t>(nodeIndex)];
    if (lightIndex < 0 || static_cast<size_t>(lightIndex) >= model_.lights.size())
        fail("node " + std::to_string(nodeIndex) + quoted(node.name),
             "KHR_lights_punctual light " + std::to_string(lightIndex) +
                 " out of range (the file has " + std::to_string(model_.lights.size()) + ")");
    const auto& l = model_.lights[static_cast<size_t>(lightIndex)];
    std::string element =
        "KHR_lights_punctual light " + std::to_string(lightIndex) + quoted(l.name);
    SceneLight sl;
    PunctualLight& p = sl.atRest;
    p.name = !l.name.empty()      ? l.name
             : !node.name.empty() ? node.name
                                  : "light " + std::to_string(lightIndex);
    if (l.type == "point")
        p.type = PunctualLight::Type::Point;
    else if (l.type == "spot")
        p.type = PunctualLight::Type::Spot;
    else {
        log::warn(path_ + ": " + element + " is a " + clip(l.type) +
                  " light; relume supports point and spot lights only, it is skipped");
        return;
    }
    glm::vec3 color(1.0f);
    if (l.color.size() >= 3) color = glm::vec3(l.color[0], l.color[1], l.color[2]);
    if (!std::isfinite(l.intensity) || l.intensity < 0 || !std::isfinite(color.x) ||
        !std::isfinite(color.y) || !std::isfinite(color.z) || color.x < 0 || color.y < 0 ||
        color.z < 0)
        fail(element, "colour and intensity must be finite and non-negative");
    // glTF intensity is in candela; W/sr = cd / 683 (Blender's exporter convention).
    p.intensityWattsPerSr =
        color * static_cast<float>(l.intensity / static_cast<double>(kLumensPerWatt));
    if (p.type == PunctualLight::Type::Spot) {
        if (!(l.spot.innerConeAngle >= 0 && l.spot.innerConeAngle < l.spot.outerConeAngle &&
              l.spot.outerConeAngle <= 3.14159265358979323846 / 2 + 1e-6))
            fail(element, "spot cone angles must satisfy 0 <= inner < outer <= π/2");
        p.innerConeRad = static_cast<float>(l.spot.innerConeAngle);
        p.outerConeRad = static_cast<float>(l.spot.outerConeAngle);
    }
    if (l.range > 0)
        log::warn(path_ + ": " + element +
                  ": range is ignored (relume uses the physical inverse-square falloff)");
    for (int n : path) sl.animation.chainRootFirst.push_back(animatedNode(n, sl.animation));
    // The node's world transform must give a position and, for a spot, a
    // direction: at rest and at every animation key (between keys the
    // interpolation is not checked).
    std::string nodeElement =
        "node " + std::to_string(nodeIndex) + quoted(node.name) + " (" + element + ")";
    std::vector<double> times = sl.animation.keyTimesSeconds();
    times.insert(times.begin(), 0.0);
    for (size_t k = 0; k < times.size(); ++k) {
        glm::mat4 world = sl.animation.worldFromLocalAt(times[k]);
        std::string when =
            k == 0 ? std::string("at time 0") : "at animation key time " + num(times[k]) + " s";
        if (!finiteMatrix(world))
            fail(nodeElement, "its world transform " + when + " is not finite");
        if (p.type == PunctualLight::Type::Spot) {
            glm::vec3 minusZ = -glm::vec3(world[2]);
            if (!(glm::length(minusZ) > 1e-12f))
                fail(nodeElement, "its world transform " + when +
                                      " has zero scale along the node's Z axis (a zero scale "
                                      "or singular matrix), so the spot light has no direction");
        }
    }
    PunctualLight posed = sl.at(0.0);
    p.positionWorld = posed.positionWorld;
    p.directionWorld = posed.directionWorld;
    scene_.lights.push_back(std::move(sl));
}

Scene GltfLoader::load() {
    parseFile();
    checkExtensions();
    scene_.sourcePath = path_;
    loadMaterials();
    std::vector<int> path;
    for (int root : rootNodes()) traverse(root, glm::mat4(1.0f), path);
    if (degenerateTriangles_ > 0)
        log::warn(path_ + ": skipped " + std::to_string(degenerateTriangles_) +
                  " zero-area triangles");
    if (scene_.triangleCount() == 0) fail("meshes", "the scene has no triangles to render");
    if (primitivesWithoutLightmapUv_ > 0) {
        if (primitivesWithLightmapUv_ > 0)
            log::warn(path_ + ": TEXCOORD_1 (lightmap UVs) on " +
                      std::to_string(primitivesWithLightmapUv_) + " of " +
                      std::to_string(primitivesWithLightmapUv_ + primitivesWithoutLightmapUv_) +
                      " primitives (not on " + firstWithoutLightmapUv_ + "); they are not used");
        scene_.lightmapTexcoords.clear();
    }
    return std::move(scene_);
}

}  // namespace

Scene loadGltf(const std::string& path, const LoadOptions& options) {
    return GltfLoader(path, options).load();
}

Scene loadGltfFromMemory(const void* bytes, size_t size, const std::string& nameForErrors,
                         const LoadOptions& options) {
    static const unsigned char none = 0;
    const auto* b = size > 0 ? static_cast<const unsigned char*>(bytes) : &none;
    return GltfLoader(nameForErrors, options, b, size).load();
}

}  // namespace relume

#include "gltf_json_shape.h"

#include <cctype>
#include <cstdint>
#include <limits>
#include <optional>

#include "gltf_text.h"
#include "relume/scene/error.h"

namespace relume::detail {
namespace {

namespace json_shape {

std::string describe(const nlohmann::json& v) {
    switch (v.type()) {
        case nlohmann::json::value_t::object:
            return "an object";
        case nlohmann::json::value_t::array:
            return "an array";
        case nlohmann::json::value_t::string:
            return "a string (" + clip(v.get<std::string>()) + ")";
        case nlohmann::json::value_t::boolean:
            return v.get<bool>() ? "true" : "false";
        case nlohmann::json::value_t::null:
            return "null";
        default:
            return clip(v.dump());
    }
}

// Decoded size of a base64 data: URI the way tinygltf decodes it, or -1 when
// the URI is not one that this check understands (tinygltf then judges it).
int64_t dataUriBytes(const std::string& uri) {
    if (uri.rfind("data:", 0) != 0) return -1;
    size_t comma = uri.find(";base64,");
    if (comma == std::string::npos) return -1;
    size_t n = 0;
    for (size_t i = comma + 8; i < uri.size(); ++i) {
        char c = uri[i];
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '+' || c == '/')) break;
        ++n;
    }
    return static_cast<int64_t>(n / 4 * 3 + (n % 4 == 0 ? 0 : n % 4 - 1));
}

}  // namespace json_shape

class JsonShape {
  public:
    explicit JsonShape(const std::string& path) : path_(path) {}
    void check(const nlohmann::json& root) const;

  private:
    [[noreturn]] void fail(const std::string& element, const std::string& message) const {
        throw SceneError(path_, element, message);
    }
    const std::string& path_;
};

void JsonShape::check(const nlohmann::json& root) const {
    using json_shape::describe;
    if (!root.is_object())
        fail("JSON", "the top level must be an object, but is " + describe(root));
    for (const char* name : {"extensionsUsed", "extensionsRequired"}) {
        auto it = root.find(name);
        if (it == root.end()) continue;
        if (!it->is_array()) fail(name, "must be an array of strings, but is " + describe(*it));
        for (const auto& e : *it)
            if (!e.is_string())
                fail(name, "must be an array of strings, but contains " + describe(e));
    }
    static const std::pair<const char*, const char*> arrays[] = {
        {"accessors", "accessor"},     {"animations", "animation"}, {"buffers", "buffer"},
        {"bufferViews", "bufferView"}, {"cameras", "camera"},       {"images", "image"},
        {"materials", "material"},     {"meshes", "mesh"},          {"nodes", "node"},
        {"samplers", "sampler"},       {"scenes", "scene"},         {"skins", "skin"},
        {"textures", "texture"}};
    for (const auto& [plural, singular] : arrays) {
        auto it = root.find(plural);
        if (it == root.end()) continue;
        if (!it->is_array()) fail(plural, "must be an array, but is " + describe(*it));
        for (size_t i = 0; i < it->size(); ++i)
            if (!(*it)[i].is_object())
                fail(std::string(singular) + " " + std::to_string(i),
                     "must be an object, but is " + describe((*it)[i]));
    }
    for (const char* name : {"asset", "extensions"}) {
        auto it = root.find(name);
        if (it != root.end() && !it->is_object())
            fail(name, "must be an object, but is " + describe(*it));
    }
    auto scene = root.find("scene");
    if (scene != root.end() && !scene->is_number_unsigned())
        fail("scene", "must be a non-negative integer, but is " + describe(*scene));
    auto extensions = root.find("extensions");
    if (extensions != root.end()) {
        auto lights = extensions->find("KHR_lights_punctual");
        if (lights != extensions->end()) {
            if (!lights->is_object())
                fail("KHR_lights_punctual", "must be an object, but is " + describe(*lights));
            auto list = lights->find("lights");
            if (list != lights->end()) {
                if (!list->is_array())
                    fail("KHR_lights_punctual lights",
                         "must be an array, but is " + describe(*list));
                for (size_t i = 0; i < list->size(); ++i) {
                    const std::string element = "KHR_lights_punctual light " + std::to_string(i);
                    const nlohmann::json& light = (*list)[i];
                    if (!light.is_object())
                        fail(element, "must be an object, but is " + describe(light));
                    // The extension's types; relume skips directional lights
                    // with a warning, anything else is not a glTF light.
                    auto type = light.find("type");
                    if (type == light.end()) fail(element, "type is missing");
                    if (!type->is_string() ||
                        (*type != "directional" && *type != "point" && *type != "spot"))
                        fail(element,
                             "type must be \"directional\", \"point\" or \"spot\", but is " +
                                 describe(*type));
                }
            }
        }
    }
    // A size: a non-negative integer (JSON numbers beyond 2^64 or with a
    // fraction are floats to the parser, and so not sizes either).
    auto size = [&](const nlohmann::json& o, const char* key, bool required,
                    const std::string& element) -> std::optional<uint64_t> {
        auto it = o.find(key);
        if (it == o.end()) {
            if (required) fail(element, std::string(key) + " is missing");
            return std::nullopt;
        }
        if (!it->is_number_unsigned())
            fail(element,
                 std::string(key) + " must be a non-negative integer, but is " + describe(*it));
        return it->get<uint64_t>();
    };
    auto at = [&](const char* plural) -> const nlohmann::json& {
        static const nlohmann::json empty = nlohmann::json::array();
        auto it = root.find(plural);
        return it == root.end() ? empty : *it;
    };
    const auto& accessors = at("accessors");
    for (size_t i = 0; i < accessors.size(); ++i) {
        std::string element = "accessor " + std::to_string(i);
        size(accessors[i], "count", true, element);
        size(accessors[i], "byteOffset", false, element);
        size(accessors[i], "componentType", true, element);
        auto type = accessors[i].find("type");
        if (type == accessors[i].end()) fail(element, "type is missing");
        if (!type->is_string()) fail(element, "type must be a string, but is " + describe(*type));
    }
    // The properties relume reads, typed as the glTF schema types them:
    // tinygltf reads an index of -1, a string or null as "absent" (an accessor
    // of zeros, a node without mesh), wraps an index beyond 2^31 into range,
    // and takes a translation or a colour of the wrong type as the default.
    // Each such value is refused here, naming the element.
    const size_t lightCount = [&]() -> size_t {
        auto ext = root.find("extensions");
        if (ext == root.end()) return 0;
        auto kl = ext->find("KHR_lights_punctual");
        if (kl == ext->end()) return 0;
        auto list = kl->find("lights");
        return list == kl->end() ? 0 : list->size();
    }();
    // An index into the array `plural` of `count` entries.
    auto checkIndex = [&](const nlohmann::json& v, const std::string& what, const char* plural,
                          size_t count, const std::string& element) {
        if (!v.is_number_unsigned())
            fail(element,
                 what + " must be an index (a non-negative integer), but is " + describe(v));
        if (v.get<uint64_t>() >= count)
            fail(element, what + " " + describe(v) + " is out of range (the file has " +
                              std::to_string(count) + " " + plural + ")");
    };
    auto index = [&](const nlohmann::json& o, const char* key, const char* plural,
                     const std::string& element) {
        auto it = o.find(key);
        if (it != o.end()) checkIndex(*it, key, plural, at(plural).size(), element);
    };
    auto indexList = [&](const nlohmann::json& o, const char* key, const char* plural,
                         const std::string& element) {
        auto it = o.find(key);
        if (it == o.end()) return;
        if (!it->is_array())
            fail(element,
                 std::string(key) + " must be an array of indices, but is " + describe(*it));
        for (size_t k = 0; k < it->size(); ++k)
            checkIndex((*it)[k], std::string(key) + "[" + std::to_string(k) + "]", plural,
                       at(plural).size(), element);
    };
    auto number = [&](const nlohmann::json& o, const char* key, const std::string& element) {
        auto it = o.find(key);
        if (it != o.end() && !it->is_number())
            fail(element, std::string(key) + " must be a number, but is " + describe(*it));
    };
    // An array of exactly n numbers (JSON has no NaN or infinity).
    auto numbers = [&](const nlohmann::json& o, const char* key, size_t n,
                       const std::string& element) {
        auto it = o.find(key);
        if (it == o.end()) return;
        bool ok = it->is_array() && it->size() == n;
        for (size_t k = 0; ok && k < n; ++k) ok = (*it)[k].is_number();
        if (!ok)
            fail(element, std::string(key) + " must be an array of " + std::to_string(n) +
                              " numbers, but is " +
                              (it->is_array() ? "an array of " + std::to_string(it->size()) +
                                                    (it->size() == n ? " (not all numbers)" : "")
                                              : describe(*it)));
    };
    auto object = [&](const nlohmann::json& o, const char* key,
                      const std::string& element) -> const nlohmann::json* {
        auto it = o.find(key);
        if (it == o.end()) return nullptr;
        if (!it->is_object())
            fail(element, std::string(key) + " must be an object, but is " + describe(*it));
        return &*it;
    };
    if (scene != root.end()) checkIndex(*scene, "scene", "scenes", at("scenes").size(), "scene");
    for (size_t i = 0; i < accessors.size(); ++i) {
        const std::string element = "accessor " + std::to_string(i);
        index(accessors[i], "bufferView", "bufferViews", element);
        for (const char* key : {"min", "max"}) {
            auto it = accessors[i].find(key);
            if (it == accessors[i].end()) continue;
            bool ok = it->is_array();
            for (size_t k = 0; ok && k < it->size(); ++k) ok = (*it)[k].is_number();
            if (!ok) fail(element, std::string(key) + " must be an array of numbers");
        }
    }
    const auto& meshes = at("meshes");
    for (size_t i = 0; i < meshes.size(); ++i) {
        auto primitives = meshes[i].find("primitives");
        if (primitives == meshes[i].end())
            fail("mesh " + std::to_string(i), "primitives is missing");
        if (!primitives->is_array())
            fail("mesh " + std::to_string(i),
                 "primitives must be an array, but is " + describe(*primitives));
        for (size_t j = 0; j < primitives->size(); ++j) {
            const nlohmann::json& prim = (*primitives)[j];
            const std::string element =
                "mesh " + std::to_string(i) + " primitive " + std::to_string(j);
            if (!prim.is_object()) fail(element, "must be an object, but is " + describe(prim));
            index(prim, "indices", "accessors", element);
            index(prim, "material", "materials", element);
            auto mode = prim.find("mode");
            if (mode != prim.end() && !(mode->is_number_unsigned() && mode->get<uint64_t>() <= 6))
                fail(element, "mode must be an integer in [0, 6], but is " + describe(*mode));
            const nlohmann::json* attributes = object(prim, "attributes", element);
            if (!attributes) fail(element, "attributes is missing");
            for (auto a = attributes->begin(); a != attributes->end(); ++a)
                checkIndex(a.value(), "attribute " + a.key(), "accessors", accessors.size(),
                           element);
        }
    }
    const auto& nodes = at("nodes");
    for (size_t i = 0; i < nodes.size(); ++i) {
        const std::string element = "node " + std::to_string(i);
        const nlohmann::json& node = nodes[i];
        index(node, "mesh", "meshes", element);
        index(node, "camera", "cameras", element);
        indexList(node, "children", "nodes", element);
        numbers(node, "translation", 3, element);
        numbers(node, "rotation", 4, element);
        numbers(node, "scale", 3, element);
        numbers(node, "matrix", 16, element);
        if (const nlohmann::json* ext = object(node, "extensions", element))
            if (const nlohmann::json* kl = object(*ext, "KHR_lights_punctual", element)) {
                auto light = kl->find("light");
                if (light == kl->end()) fail(element, "KHR_lights_punctual has no light");
                checkIndex(*light, "KHR_lights_punctual light", "lights", lightCount, element);
            }
    }
    const auto& scenes = at("scenes");
    for (size_t i = 0; i < scenes.size(); ++i)
        indexList(scenes[i], "nodes", "nodes", "scene " + std::to_string(i));
    const auto& cameras = at("cameras");
    for (size_t i = 0; i < cameras.size(); ++i) {
        const std::string element = "camera " + std::to_string(i);
        auto type = cameras[i].find("type");
        if (type == cameras[i].end()) fail(element, "type is missing");
        if (!type->is_string() || (*type != "perspective" && *type != "orthographic"))
            fail(element,
                 "type must be \"perspective\" or \"orthographic\", but is " + describe(*type));
        for (const char* kind : {"perspective", "orthographic"})
            if (const nlohmann::json* p = object(cameras[i], kind, element))
                for (const char* key : {"yfov", "znear", "zfar", "aspectRatio", "xmag", "ymag"})
                    number(*p, key, element + " " + kind);
    }
    const auto& materials = at("materials");
    for (size_t i = 0; i < materials.size(); ++i) {
        const std::string element = "material " + std::to_string(i);
        numbers(materials[i], "emissiveFactor", 3, element);
        if (const nlohmann::json* pbr = object(materials[i], "pbrMetallicRoughness", element)) {
            numbers(*pbr, "baseColorFactor", 4, element + " pbrMetallicRoughness");
            number(*pbr, "metallicFactor", element + " pbrMetallicRoughness");
            number(*pbr, "roughnessFactor", element + " pbrMetallicRoughness");
        }
    }
    if (lightCount > 0) {
        const auto& lights = root.at("extensions").at("KHR_lights_punctual").at("lights");
        for (size_t i = 0; i < lights.size(); ++i) {
            const std::string element = "KHR_lights_punctual light " + std::to_string(i);
            numbers(lights[i], "color", 3, element);
            number(lights[i], "intensity", element);
            number(lights[i], "range", element);
            if (const nlohmann::json* spot = object(lights[i], "spot", element)) {
                number(*spot, "innerConeAngle", element + " spot");
                number(*spot, "outerConeAngle", element + " spot");
            }
        }
    }
    const auto& views = at("bufferViews");
    for (size_t i = 0; i < views.size(); ++i) {
        std::string element = "bufferView " + std::to_string(i);
        size(views[i], "buffer", true, element);
        index(views[i], "buffer", "buffers", element);
        size(views[i], "byteOffset", false, element);
        if (*size(views[i], "byteLength", true, element) == 0)
            fail(element, "byteLength must be at least 1");
        if (auto stride = size(views[i], "byteStride", false, element))
            if (*stride < 4 || *stride > 252 || *stride % 4 != 0)
                fail(element, "byteStride " + std::to_string(*stride) +
                                  " must be a multiple of 4 in [4, 252]");
    }
    const auto& buffers = at("buffers");
    for (size_t i = 0; i < buffers.size(); ++i) {
        std::string element = "buffer " + std::to_string(i);
        uint64_t byteLength = *size(buffers[i], "byteLength", true, element);
        if (byteLength == 0) fail(element, "byteLength must be at least 1");
        auto uri = buffers[i].find("uri");
        if (uri == buffers[i].end()) continue;
        if (!uri->is_string()) fail(element, "uri must be a string, but is " + describe(*uri));
        int64_t bytes = json_shape::dataUriBytes(uri->get<std::string>());
        if (bytes >= 0 && static_cast<uint64_t>(bytes) != byteLength)
            fail(element, "byteLength is " + std::to_string(byteLength) +
                              ", but its data: URI holds " + std::to_string(bytes) + " bytes");
    }
}

}  // namespace

void checkGltfJsonShape(const nlohmann::json& root, const std::string& path) {
    JsonShape(path).check(root);
}

}  // namespace relume::detail

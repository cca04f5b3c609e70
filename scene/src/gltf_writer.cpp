#include "relume/scene/gltf_writer.h"

#include <cstring>
#include <fstream>

#include "relume/core/error.h"
#include "relume/scene/light.h"
#include "relume/scene/sampling.h"

namespace relume {
namespace {

constexpr int kFloat = 5126;

std::string base64(const std::vector<unsigned char>& data) {
    static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    out.reserve((data.size() + 2) / 3 * 4);
    for (size_t i = 0; i < data.size(); i += 3) {
        uint32_t v = static_cast<uint32_t>(data[i]) << 16;
        if (i + 1 < data.size()) v |= static_cast<uint32_t>(data[i + 1]) << 8;
        if (i + 2 < data.size()) v |= data[i + 2];
        out += table[(v >> 18) & 63];
        out += table[(v >> 12) & 63];
        out += i + 1 < data.size() ? table[(v >> 6) & 63] : '=';
        out += i + 2 < data.size() ? table[v & 63] : '=';
    }
    return out;
}

nlohmann::json vec(const glm::vec3& v) {
    return {v.x, v.y, v.z};
}

}  // namespace

GltfBuilder::GltfBuilder() {
    json_ = {{"asset", {{"version", "2.0"}, {"generator", "relume GltfBuilder"}}},
             {"scene", 0},
             {"scenes", nlohmann::json::array({{{"nodes", nlohmann::json::array()}}})},
             {"nodes", nlohmann::json::array()},
             {"meshes", nlohmann::json::array()},
             {"materials", nlohmann::json::array()},
             {"accessors", nlohmann::json::array()},
             {"bufferViews", nlohmann::json::array()}};
}

int GltfBuilder::addAccessor(const void* data, size_t bytes, size_t count, int componentType,
                             const std::string& type) {
    while (buffer_.size() % 4) buffer_.push_back(0);
    size_t offset = buffer_.size();
    buffer_.resize(offset + bytes);
    std::memcpy(buffer_.data() + offset, data, bytes);
    json_["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", bytes}});
    nlohmann::json acc = {{"bufferView", json_["bufferViews"].size() - 1},
                          {"componentType", componentType},
                          {"count", count},
                          {"type", type}};
    json_["accessors"].push_back(acc);
    return static_cast<int>(json_["accessors"].size()) - 1;
}

int GltfBuilder::addMaterial(const std::string& name, const glm::vec3& c) {
    json_["materials"].push_back(
        {{"name", name},
         {"pbrMetallicRoughness",
          {{"baseColorFactor", {c.x, c.y, c.z, 1.0}}, {"metallicFactor", 0.0}}},
         {"doubleSided", true}});
    return static_cast<int>(json_["materials"].size()) - 1;
}

int GltfBuilder::addMesh(const std::string& name, const std::vector<glm::vec3>& p, int material,
                         const std::vector<glm::vec2>& texcoords) {
    std::vector<glm::vec3> normals(p.size());
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (size_t i = 0; i + 2 < p.size(); i += 3) {
        glm::vec3 n = glm::cross(p[i + 1] - p[i], p[i + 2] - p[i]);
        float len = glm::length(n);
        n = len > 0.0f ? n / len : glm::vec3(0, 1, 0);
        normals[i] = normals[i + 1] = normals[i + 2] = n;
    }
    for (const auto& q : p) lo = glm::min(lo, q), hi = glm::max(hi, q);
    int pos = addAccessor(p.data(), p.size() * sizeof(glm::vec3), p.size(), kFloat, "VEC3");
    json_["accessors"][static_cast<size_t>(pos)]["min"] = vec(lo);
    json_["accessors"][static_cast<size_t>(pos)]["max"] = vec(hi);
    int nrm = addAccessor(normals.data(), normals.size() * sizeof(glm::vec3), normals.size(),
                          kFloat, "VEC3");
    nlohmann::json attributes = {{"POSITION", pos}, {"NORMAL", nrm}};
    if (!texcoords.empty())
        attributes["TEXCOORD_0"] =
            addAccessor(texcoords.data(), texcoords.size() * sizeof(glm::vec2), texcoords.size(),
                        kFloat, "VEC2");
    nlohmann::json prim = {{"attributes", attributes}, {"mode", 4}};
    if (material >= 0) prim["material"] = material;
    json_["meshes"].push_back({{"name", name}, {"primitives", {prim}}});
    return static_cast<int>(json_["meshes"].size()) - 1;
}

int GltfBuilder::addNode(const std::string& name, int mesh, const glm::vec3& t, const glm::quat& r,
                         const glm::vec3& s) {
    nlohmann::json node = {{"name", name}};
    if (mesh >= 0) node["mesh"] = mesh;
    if (t != glm::vec3(0.0f)) node["translation"] = vec(t);
    if (r != glm::quat(1, 0, 0, 0)) node["rotation"] = {r.x, r.y, r.z, r.w};
    if (s != glm::vec3(1.0f)) node["scale"] = vec(s);
    json_["nodes"].push_back(node);
    return static_cast<int>(json_["nodes"].size()) - 1;
}

void GltfBuilder::addChild(int parent, int child) {
    json_["nodes"][static_cast<size_t>(parent)]["children"].push_back(child);
}

void GltfBuilder::setNodeMatrix(int node, const glm::mat4& m) {
    auto& n = json_["nodes"][static_cast<size_t>(node)];
    n.erase("translation");
    n.erase("rotation");
    n.erase("scale");
    nlohmann::json values = nlohmann::json::array();
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) values.push_back(m[c][r]);  // column-major
    n["matrix"] = values;
}

void GltfBuilder::addRootNode(int node) {
    json_["scenes"][0]["nodes"].push_back(node);
}

void GltfBuilder::addCamera(int node, const std::string& name, float yfovRad, float aspect) {
    json_["cameras"].push_back(
        {{"name", name},
         {"type", "perspective"},
         {"perspective",
          {{"yfov", yfovRad}, {"aspectRatio", aspect}, {"znear", 0.05}, {"zfar", 100.0}}}});
    json_["nodes"][static_cast<size_t>(node)]["camera"] = json_["cameras"].size() - 1;
}

void GltfBuilder::addPointLight(int node, const std::string& name, const glm::vec3& color,
                                float intensityCandela) {
    auto& lights = json_["extensions"]["KHR_lights_punctual"]["lights"];
    lights.push_back({{"name", name},
                      {"type", "point"},
                      {"color", vec(color)},
                      {"intensity", intensityCandela}});
    json_["nodes"][static_cast<size_t>(node)]["extensions"]["KHR_lights_punctual"]["light"] =
        lights.size() - 1;
    auto& used = json_["extensionsUsed"];
    if (std::find(used.begin(), used.end(), "KHR_lights_punctual") == used.end())
        used.push_back("KHR_lights_punctual");
}

void GltfBuilder::addSpotLight(int node, const std::string& name, const glm::vec3& color,
                               float intensityCandela, float innerConeRad, float outerConeRad) {
    addPointLight(node, name, color, intensityCandela);
    auto& light = json_["extensions"]["KHR_lights_punctual"]["lights"].back();
    light["type"] = "spot";
    light["spot"] = {{"innerConeAngle", innerConeRad}, {"outerConeAngle", outerConeRad}};
}

void GltfBuilder::addAnimation(const std::string& name, int node, const std::string& path,
                               const std::vector<float>& times,
                               const std::vector<glm::vec4>& values,
                               const std::string& interpolation) {
    int input =
        addAccessor(times.data(), times.size() * sizeof(float), times.size(), kFloat, "SCALAR");
    json_["accessors"][static_cast<size_t>(input)]["min"] = {times.front()};
    json_["accessors"][static_cast<size_t>(input)]["max"] = {times.back()};
    int output;
    if (path == "rotation") {
        output = addAccessor(values.data(), values.size() * sizeof(glm::vec4), values.size(),
                             kFloat, "VEC4");
    } else {
        std::vector<glm::vec3> v3;
        for (const auto& v : values) v3.emplace_back(v);
        output = addAccessor(v3.data(), v3.size() * sizeof(glm::vec3), v3.size(), kFloat, "VEC3");
    }
    json_["animations"].push_back(
        {{"name", name},
         {"samplers", {{{"input", input}, {"output", output}, {"interpolation", interpolation}}}},
         {"channels", {{{"sampler", 0}, {"target", {{"node", node}, {"path", path}}}}}}});
}

std::string GltfBuilder::toString() const {
    nlohmann::json j = json_;
    j["buffers"] = {{{"byteLength", buffer_.size()},
                     {"uri", "data:application/octet-stream;base64," + base64(buffer_)}}};
    if (j["materials"].empty()) j.erase("materials");
    return j.dump(1);
}

void GltfBuilder::write(const std::string& path) const {
    std::ofstream out(path, std::ios::binary);
    if (!out) throw IoError(path, "cannot open for writing");
    out << toString();
    if (!out.good()) throw IoError(path, "write failed");
}

namespace {

// Two triangles of the quad a, b, c, d (counter-clockwise seen from the side
// the normal points to).
void quad(std::vector<glm::vec3>& t, glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d) {
    t.insert(t.end(), {a, b, c, a, c, d});
}

// A block rotated by `angle` about Y: top and four sides (no bottom), normals out.
std::vector<glm::vec3> block(glm::vec2 centerXZ, glm::vec2 halfSize, float height, float angle) {
    glm::vec2 ax(std::cos(angle), -std::sin(angle)), az(std::sin(angle), std::cos(angle));
    auto corner = [&](float sx, float sz, float y) {
        glm::vec2 p = centerXZ + sx * halfSize.x * ax + sz * halfSize.y * az;
        return glm::vec3(p.x, y, p.y);
    };
    std::vector<glm::vec3> t;
    quad(t, corner(-1, 1, height), corner(1, 1, height), corner(1, -1, height),
         corner(-1, -1, height));  // top, +Y
    quad(t, corner(-1, 1, 0), corner(1, 1, 0), corner(1, 1, height),
         corner(-1, 1, height));  // +z side
    quad(t, corner(1, -1, 0), corner(-1, -1, 0), corner(-1, -1, height),
         corner(1, -1, height));  // −z side
    quad(t, corner(1, 1, 0), corner(1, -1, 0), corner(1, -1, height),
         corner(1, 1, height));  // +x side
    quad(t, corner(-1, -1, 0), corner(-1, 1, 0), corner(-1, 1, height),
         corner(-1, -1, height));  // −x side
    return t;
}

}  // namespace

GltfBuilder defaultCornellScene(int keys, float watts) {
    GltfBuilder b;
    const float s = 2.0f;
    int white = b.addMaterial("White", {0.725f, 0.71f, 0.68f});
    int red = b.addMaterial("Red", {0.63f, 0.065f, 0.05f});
    int green = b.addMaterial("Green", {0.14f, 0.45f, 0.091f});
    auto addPart = [&](const std::string& name, const std::vector<glm::vec3>& tris, int material) {
        b.addRootNode(b.addNode(name, b.addMesh(name, tris, material)));
    };
    std::vector<glm::vec3> t;
    quad(t, {0, 0, 0}, {0, 0, s}, {s, 0, s}, {s, 0, 0});  // floor, normal +Y
    addPart("Floor", t, white);
    t.clear();
    quad(t, {0, s, 0}, {s, s, 0}, {s, s, s}, {0, s, s});  // ceiling, normal −Y
    addPart("Ceiling", t, white);
    t.clear();
    quad(t, {0, 0, s}, {0, s, s}, {s, s, s}, {s, 0, s});  // back wall, normal −Z
    addPart("BackWall", t, white);
    t.clear();
    quad(t, {s, 0, 0}, {s, 0, s}, {s, s, s}, {s, s, 0});  // red wall at x = s, normal −X
    addPart("RedWall", t, red);
    t.clear();
    quad(t, {0, 0, 0}, {0, s, 0}, {0, s, s}, {0, 0, s});  // green wall at x = 0, normal +X
    addPart("GreenWall", t, green);
    addPart("ShortBlock", block({0.68f, 0.65f}, {0.3f, 0.3f}, 0.6f, -0.29f), white);
    addPart("TallBlock", block({1.32f, 1.35f}, {0.3f, 0.3f}, 1.2f, 0.29f), white);

    // Camera at z < 0 looking along +z: 180° about Y turns its −Z into +Z.
    int cam =
        b.addNode("Camera", -1, {1.0f, 1.0f, -2.85f}, glm::angleAxis(kPi, glm::vec3(0, 1, 0)));
    b.addCamera(cam, "Camera", 0.686f, 1.0f);
    b.addRootNode(cam);

    // The light: `watts` W isotropic, i.e. watts / 4π W/sr = that × 683 cd.
    auto position = [&](int k) {
        float theta = 2.0f * kPi * static_cast<float>(k) / static_cast<float>(keys);
        return glm::vec3(1.0f + 0.55f * std::cos(theta), 1.45f, 1.0f + 0.55f * std::sin(theta));
    };
    int light = b.addNode("PointLight", -1, position(0));
    b.addPointLight(light, "PointLight", {1.0f, 0.93f, 0.85f},
                    watts / (4.0f * kPi) * kLumensPerWatt);
    b.addRootNode(light);
    std::vector<float> times;
    std::vector<glm::vec4> values;
    for (int k = 0; k < keys; ++k) {
        times.push_back(static_cast<float>(k + 1) / 24.0f);
        values.emplace_back(position(k), 0.0f);
    }
    b.addAnimation("LightCircle", light, "translation", times, values, "LINEAR");
    return b;
}

}  // namespace relume

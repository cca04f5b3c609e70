#include "relume/scene/gltf_writer.h"

#include <algorithm>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include <tiny_gltf.h>

#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/scene/light.h"
#include "relume/scene/sampling.h"

namespace relume {
namespace {

constexpr const char* kLights = "KHR_lights_punctual";

std::vector<double> vec(const glm::vec3& v) {
    return {v.x, v.y, v.z};
}

int accessorType(const std::string& type) {
    static const std::pair<const char*, int> types[] = {
        {"SCALAR", TINYGLTF_TYPE_SCALAR}, {"VEC2", TINYGLTF_TYPE_VEC2},
        {"VEC3", TINYGLTF_TYPE_VEC3},     {"VEC4", TINYGLTF_TYPE_VEC4},
        {"MAT2", TINYGLTF_TYPE_MAT2},     {"MAT3", TINYGLTF_TYPE_MAT3},
        {"MAT4", TINYGLTF_TYPE_MAT4}};
    for (const auto& [name, value] : types)
        if (type == name) return value;
    throw std::invalid_argument("GltfBuilder: unknown accessor type '" + type + "'");
}

// The model as glTF text, the buffer embedded as a data URI.
std::string serialise(const tinygltf::Model& model) {
    std::ostringstream out;
    tinygltf::TinyGLTF gltf;
    gltf.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/true, /*writeBinary=*/false);
    return out.str();
}

}  // namespace

GltfBuilder::GltfBuilder() : model_(std::make_unique<tinygltf::Model>()) {
    model_->asset.version = "2.0";
    model_->asset.generator = "relume GltfBuilder";
    model_->defaultScene = 0;
    model_->scenes.emplace_back();
    model_->scenes[0].name = "Scene";  // never an empty (null) scene object
    model_->buffers.emplace_back();
}

GltfBuilder::~GltfBuilder() = default;
GltfBuilder::GltfBuilder(GltfBuilder&&) noexcept = default;
GltfBuilder& GltfBuilder::operator=(GltfBuilder&&) noexcept = default;

GltfBuilder::GltfBuilder(const GltfBuilder& other)
    : model_(std::make_unique<tinygltf::Model>(*other.model_)), json_(other.json_) {}

GltfBuilder& GltfBuilder::operator=(const GltfBuilder& other) {
    if (this != &other) {
        model_ = std::make_unique<tinygltf::Model>(*other.model_);
        json_ = other.json_;
    }
    return *this;
}

tinygltf::Model& GltfBuilder::model(const char* method) {
    if (json_)
        throw std::logic_error(std::string("GltfBuilder::") + method +
                               " after json(): make raw JSON edits last");
    return *model_;
}

int GltfBuilder::addAccessor(const void* data, size_t bytes, size_t count, int componentType,
                             const std::string& type) {
    tinygltf::Model& m = model("addAccessor");
    std::vector<unsigned char>& buffer = m.buffers[0].data;
    while (buffer.size() % 4) buffer.push_back(0);
    const size_t offset = buffer.size();
    buffer.resize(offset + bytes);
    if (bytes) std::memcpy(buffer.data() + offset, data, bytes);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = offset;
    view.byteLength = bytes;
    m.bufferViews.push_back(view);
    tinygltf::Accessor accessor;
    accessor.bufferView = static_cast<int>(m.bufferViews.size()) - 1;
    accessor.componentType = componentType;
    accessor.count = count;
    accessor.type = accessorType(type);
    m.accessors.push_back(accessor);
    return static_cast<int>(m.accessors.size()) - 1;
}

int GltfBuilder::addMaterial(const std::string& name, const glm::vec3& c) {
    tinygltf::Model& m = model("addMaterial");
    tinygltf::Material material;
    material.name = name;
    material.pbrMetallicRoughness.baseColorFactor = {c.x, c.y, c.z, 1.0};
    material.pbrMetallicRoughness.metallicFactor = 0.0;
    material.doubleSided = true;
    m.materials.push_back(material);
    return static_cast<int>(m.materials.size()) - 1;
}

int GltfBuilder::addMesh(const std::string& name, const std::vector<glm::vec3>& p, int material,
                         const std::vector<glm::vec2>& texcoords) {
    model("addMesh");
    std::vector<glm::vec3> normals(p.size());
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (size_t i = 0; i + 2 < p.size(); i += 3) {
        glm::vec3 n = glm::cross(p[i + 1] - p[i], p[i + 2] - p[i]);
        float len = glm::length(n);
        n = len > 0.0f ? n / len : glm::vec3(0, 1, 0);
        normals[i] = normals[i + 1] = normals[i + 2] = n;
    }
    for (const auto& q : p) lo = glm::min(lo, q), hi = glm::max(hi, q);
    tinygltf::Primitive prim;
    const int pos = addAccessor(p.data(), p.size() * sizeof(glm::vec3), p.size(),
                                TINYGLTF_COMPONENT_TYPE_FLOAT, "VEC3");
    model_->accessors[static_cast<size_t>(pos)].minValues = vec(lo);
    model_->accessors[static_cast<size_t>(pos)].maxValues = vec(hi);
    prim.attributes["POSITION"] = pos;
    prim.attributes["NORMAL"] = addAccessor(normals.data(), normals.size() * sizeof(glm::vec3),
                                            normals.size(), TINYGLTF_COMPONENT_TYPE_FLOAT, "VEC3");
    if (!texcoords.empty())
        prim.attributes["TEXCOORD_0"] =
            addAccessor(texcoords.data(), texcoords.size() * sizeof(glm::vec2), texcoords.size(),
                        TINYGLTF_COMPONENT_TYPE_FLOAT, "VEC2");
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    if (material >= 0) prim.material = material;
    tinygltf::Mesh mesh;
    mesh.name = name;
    mesh.primitives.push_back(prim);
    model_->meshes.push_back(mesh);
    return static_cast<int>(model_->meshes.size()) - 1;
}

int GltfBuilder::addNode(const std::string& name, int mesh, const glm::vec3& t, const glm::quat& r,
                         const glm::vec3& s) {
    tinygltf::Model& m = model("addNode");
    tinygltf::Node node;
    node.name = name;
    if (mesh >= 0) node.mesh = mesh;
    if (t != glm::vec3(0.0f)) node.translation = vec(t);
    if (r != glm::quat(1, 0, 0, 0)) node.rotation = {r.x, r.y, r.z, r.w};
    if (s != glm::vec3(1.0f)) node.scale = vec(s);
    m.nodes.push_back(node);
    return static_cast<int>(m.nodes.size()) - 1;
}

void GltfBuilder::addChild(int parent, int child) {
    model("addChild").nodes.at(static_cast<size_t>(parent)).children.push_back(child);
}

void GltfBuilder::setNodeMatrix(int node, const glm::mat4& matrix) {
    tinygltf::Node& n = model("setNodeMatrix").nodes.at(static_cast<size_t>(node));
    n.translation.clear();
    n.rotation.clear();
    n.scale.clear();
    n.matrix.clear();
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) n.matrix.push_back(matrix[c][r]);  // column-major
}

void GltfBuilder::addRootNode(int node) {
    model("addRootNode").scenes[0].nodes.push_back(node);
}

void GltfBuilder::addCamera(int node, const std::string& name, float yfovRad, float aspect) {
    tinygltf::Model& m = model("addCamera");
    tinygltf::Camera camera;
    camera.name = name;
    camera.type = "perspective";
    camera.perspective.yfov = yfovRad;
    camera.perspective.aspectRatio = aspect;
    camera.perspective.znear = 0.05;
    camera.perspective.zfar = 100.0;
    m.cameras.push_back(camera);
    m.nodes.at(static_cast<size_t>(node)).camera = static_cast<int>(m.cameras.size()) - 1;
}

void GltfBuilder::addPointLight(int node, const std::string& name, const glm::vec3& color,
                                float intensityCandela) {
    tinygltf::Model& m = model("addPointLight");
    tinygltf::Light light;
    light.name = name;
    light.type = "point";
    light.color = vec(color);
    light.intensity = intensityCandela;
    m.lights.push_back(light);
    m.nodes.at(static_cast<size_t>(node)).extensions[kLights] = tinygltf::Value(
        tinygltf::Value::Object{{"light", tinygltf::Value(static_cast<int>(m.lights.size()) - 1)}});
    if (std::find(m.extensionsUsed.begin(), m.extensionsUsed.end(), kLights) ==
        m.extensionsUsed.end())
        m.extensionsUsed.push_back(kLights);
}

void GltfBuilder::addSpotLight(int node, const std::string& name, const glm::vec3& color,
                               float intensityCandela, float innerConeRad, float outerConeRad) {
    addPointLight(node, name, color, intensityCandela);
    tinygltf::Light& light = model_->lights.back();
    light.type = "spot";
    light.spot.innerConeAngle = innerConeRad;
    light.spot.outerConeAngle = outerConeRad;
}

void GltfBuilder::addAnimation(const std::string& name, int node, const std::string& path,
                               const std::vector<float>& times,
                               const std::vector<glm::vec4>& values,
                               const std::string& interpolation) {
    model("addAnimation");
    tinygltf::AnimationSampler sampler;
    sampler.input = addAccessor(times.data(), times.size() * sizeof(float), times.size(),
                                TINYGLTF_COMPONENT_TYPE_FLOAT, "SCALAR");
    model_->accessors[static_cast<size_t>(sampler.input)].minValues = {times.front()};
    model_->accessors[static_cast<size_t>(sampler.input)].maxValues = {times.back()};
    if (path == "rotation") {
        sampler.output = addAccessor(values.data(), values.size() * sizeof(glm::vec4),
                                     values.size(), TINYGLTF_COMPONENT_TYPE_FLOAT, "VEC4");
    } else {
        std::vector<glm::vec3> v3;
        for (const auto& v : values) v3.emplace_back(v);
        sampler.output = addAccessor(v3.data(), v3.size() * sizeof(glm::vec3), v3.size(),
                                     TINYGLTF_COMPONENT_TYPE_FLOAT, "VEC3");
    }
    sampler.interpolation = interpolation;
    tinygltf::AnimationChannel channel;
    channel.sampler = 0;
    channel.target_node = node;
    channel.target_path = path;
    tinygltf::Animation animation;
    animation.name = name;
    animation.samplers.push_back(sampler);
    animation.channels.push_back(channel);
    model_->animations.push_back(animation);
}

nlohmann::json& GltfBuilder::json() {
    if (!json_) json_ = nlohmann::json::parse(serialise(*model_));
    return *json_;
}

std::string GltfBuilder::toString() const {
    return json_ ? json_->dump(2) + "\n" : serialise(*model_);
}

void GltfBuilder::write(const std::string& path) const {
    // Into memory, then a temporary created exclusively and renamed: never
    // through a link planted at PATH (relume/core/file.h).
    std::ostringstream out;
    if (json_) {
        out << json_->dump(2) << "\n";
    } else {
        tinygltf::TinyGLTF gltf;
        gltf.WriteGltfSceneToStream(model_.get(), out, /*prettyPrint=*/true,
                                    /*writeBinary=*/false);
    }
    writeFileAtomically(path, out.str());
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

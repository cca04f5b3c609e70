#include "gltf_accessors.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "gltf_text.h"
#include "relume/scene/error.h"

namespace relume::detail {
namespace {

const char* componentTypeName(int componentType) {
    switch (componentType) {
        case TINYGLTF_COMPONENT_TYPE_BYTE:
            return "BYTE";
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
            return "UNSIGNED_BYTE";
        case TINYGLTF_COMPONENT_TYPE_SHORT:
            return "SHORT";
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
            return "UNSIGNED_SHORT";
        case TINYGLTF_COMPONENT_TYPE_INT:
            return "INT";
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
            return "UNSIGNED_INT";
        case TINYGLTF_COMPONENT_TYPE_FLOAT:
            return "FLOAT";
        case TINYGLTF_COMPONENT_TYPE_DOUBLE:
            return "DOUBLE";
        default:
            return "unknown";
    }
}

const char* typeName(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR:
            return "SCALAR";
        case TINYGLTF_TYPE_VEC2:
            return "VEC2";
        case TINYGLTF_TYPE_VEC3:
            return "VEC3";
        case TINYGLTF_TYPE_VEC4:
            return "VEC4";
        case TINYGLTF_TYPE_MAT2:
            return "MAT2";
        case TINYGLTF_TYPE_MAT3:
            return "MAT3";
        case TINYGLTF_TYPE_MAT4:
            return "MAT4";
        default:
            return "unknown";
    }
}

// Whether an accessor's component type may be read for a use (glTF 2.0
// §3.7.2.1 and §3.11: float, or normalized integers where the spec allows).
bool componentsAllowed(GltfAccessors::Components allowed, int ct, bool normalized) {
    using C = GltfAccessors::Components;
    const bool isFloat = ct == TINYGLTF_COMPONENT_TYPE_FLOAT;
    const bool unsignedNorm = normalized && (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                                             ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
    const bool signedNorm =
        normalized && (ct == TINYGLTF_COMPONENT_TYPE_BYTE || ct == TINYGLTF_COMPONENT_TYPE_SHORT);
    switch (allowed) {
        case C::Float:
            return isFloat;
        case C::FloatOrUnsignedNormalized:
            return isFloat || unsignedNorm;
        case C::FloatOrNormalized:
            return isFloat || unsignedNorm || signedNorm;
        case C::UnsignedIndex:
            return !normalized && (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                                   ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
                                   ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
    }
    return false;
}

const char* componentsDescription(GltfAccessors::Components allowed) {
    using C = GltfAccessors::Components;
    switch (allowed) {
        case C::Float:
            return "FLOAT";
        case C::FloatOrUnsignedNormalized:
            return "FLOAT or normalized UNSIGNED_BYTE/UNSIGNED_SHORT";
        case C::FloatOrNormalized:
            return "FLOAT or normalized BYTE/UNSIGNED_BYTE/SHORT/UNSIGNED_SHORT";
        case C::UnsignedIndex:
            return "UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT";
    }
    return "";
}

}  // namespace

void GltfAccessors::fail(const std::string& element, const std::string& message) const {
    throw SceneError(path_, element, message);
}

GltfAccessors::AccessorView GltfAccessors::view(int accessorIndex, const std::string& element,
                                                int type, Components allowed) const {
    std::string name = "accessor " + std::to_string(accessorIndex) + " (" + element + ")";
    if (accessorIndex < 0 || static_cast<size_t>(accessorIndex) >= model_.accessors.size())
        fail(element, "accessor index " + std::to_string(accessorIndex) +
                          " out of range (the file has " + std::to_string(model_.accessors.size()) +
                          " accessors)");
    const auto& acc = model_.accessors[static_cast<size_t>(accessorIndex)];
    if (acc.sparse.isSparse) fail(name, "sparse accessors are not supported");
    if (acc.type != type || !componentsAllowed(allowed, acc.componentType, acc.normalized)) {
        if (allowed == Components::UnsignedIndex && acc.type == type)
            fail(name, "indices must be unsigned byte, short or int, but are " +
                           std::string(acc.normalized ? "normalized " : "") +
                           componentTypeName(acc.componentType));
        fail(name, std::string("must be ") + componentsDescription(allowed) + " " + typeName(type) +
                       ", but is " + (acc.normalized ? "normalized " : "") +
                       componentTypeName(acc.componentType) + " " + typeName(acc.type) +
                       " (componentType " + std::to_string(acc.componentType) + ")");
    }
    AccessorView v;
    v.components = tinygltf::GetNumComponentsInType(static_cast<uint32_t>(acc.type));
    int componentSize = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(acc.componentType));
    if (v.components <= 0 || componentSize <= 0)
        fail(name, "invalid componentType " + std::to_string(acc.componentType));
    v.componentType = acc.componentType;
    v.normalized = acc.normalized;
    v.count = acc.count;
    if (acc.bufferView < 0) {
        // glTF: no bufferView means all zeros. Nothing bounds the count then
        // but memory: relume refuses what no real file needs.
        if (v.count > kMaxZeroAccessorCount)
            fail(name, "count " + std::to_string(v.count) +
                           " without a bufferView (all zeros) is more than relume accepts (" +
                           std::to_string(kMaxZeroAccessorCount) + ")");
        return v;
    }
    if (static_cast<size_t>(acc.bufferView) >= model_.bufferViews.size())
        fail(name, "bufferView " + std::to_string(acc.bufferView) + " out of range (the file has " +
                       std::to_string(model_.bufferViews.size()) + ")");
    const auto& bv = model_.bufferViews[static_cast<size_t>(acc.bufferView)];
    std::string bvName = "bufferView " + std::to_string(acc.bufferView) + " of " + name;
    if (bv.buffer < 0 || static_cast<size_t>(bv.buffer) >= model_.buffers.size())
        fail(bvName, "buffer " + std::to_string(bv.buffer) + " out of range");
    const auto& buffer = model_.buffers[static_cast<size_t>(bv.buffer)];
    // Every size is a file's 64-bit number, up to 2^64 - 1: no sum or product
    // is formed before each term is known to fit in what is left of the
    // buffer, so nothing can wrap (and messages print the operands).
    const uint64_t elementSize =
        static_cast<uint64_t>(v.components) * static_cast<uint64_t>(componentSize);
    const uint64_t stride = bv.byteStride ? bv.byteStride : elementSize;
    if (stride < elementSize)
        fail(bvName, "byteStride " + std::to_string(stride) + " is smaller than the element size " +
                         std::to_string(elementSize));
    if (bv.byteOffset > buffer.data.size() || bv.byteLength > buffer.data.size() - bv.byteOffset)
        fail(bvName, "byteOffset " + std::to_string(bv.byteOffset) + " + byteLength " +
                         std::to_string(bv.byteLength) + " exceeds buffer " +
                         std::to_string(bv.buffer) + " of " + std::to_string(buffer.data.size()) +
                         " bytes");
    if (acc.byteOffset > bv.byteLength)
        fail(name, "byteOffset " + std::to_string(acc.byteOffset) +
                       " is beyond the end of bufferView " + std::to_string(acc.bufferView) +
                       " (byteLength " + std::to_string(bv.byteLength) + ")");
    if (v.count > 0) {
        // Needs byteOffset + (count - 1) * stride + elementSize <= byteLength.
        const uint64_t room = bv.byteLength - acc.byteOffset;
        if (elementSize > room || (v.count - 1) > (room - elementSize) / stride)
            fail(name, "byteOffset " + std::to_string(acc.byteOffset) + " + (count " +
                           std::to_string(v.count) + " - 1) × stride " + std::to_string(stride) +
                           " + element size " + std::to_string(elementSize) +
                           " exceeds the byteLength " + std::to_string(bv.byteLength) +
                           " of bufferView " + std::to_string(acc.bufferView));
    }
    v.data = buffer.data.data() + bv.byteOffset + acc.byteOffset;
    v.stride = stride;
    return v;
}

double GltfAccessors::component(const AccessorView& v, size_t element, int c) const {
    if (!v.data) return 0.0;
    const unsigned char* p = v.data + element * v.stride;
    auto load = [&](auto tag) {
        decltype(tag) x;
        std::memcpy(&x, p + static_cast<size_t>(c) * sizeof(x), sizeof(x));
        return x;
    };
    switch (v.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT:
            return static_cast<double>(load(float{}));
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
            double x = load(uint8_t{});
            return v.normalized ? x / 255.0 : x;
        }
        case TINYGLTF_COMPONENT_TYPE_BYTE: {
            double x = load(int8_t{});
            return v.normalized ? std::max(x / 127.0, -1.0) : x;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            double x = load(uint16_t{});
            return v.normalized ? x / 65535.0 : x;
        }
        case TINYGLTF_COMPONENT_TYPE_SHORT: {
            double x = load(int16_t{});
            return v.normalized ? std::max(x / 32767.0, -1.0) : x;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
            return static_cast<double>(load(uint32_t{}));
        default:
            return 0.0;
    }
}

std::vector<glm::vec4> GltfAccessors::readVectors(int accessorIndex, const std::string& element,
                                                  int type, Components allowed) const {
    AccessorView v = view(accessorIndex, element, type, allowed);
    std::vector<glm::vec4> out(v.count, glm::vec4(0.0f));
    for (size_t i = 0; i < v.count; ++i)
        for (int c = 0; c < std::min(v.components, 4); ++c) {
            double x = component(v, i, c);
            if (!std::isfinite(x))
                fail("accessor " + std::to_string(accessorIndex) + " (" + element + ")",
                     "element " + std::to_string(i) + " component " + std::to_string(c) +
                         " is not finite (" + std::to_string(x) + ")");
            out[i][c] = static_cast<float>(x);
        }
    return out;
}

std::vector<uint32_t> GltfAccessors::readIndices(int accessorIndex,
                                                 const std::string& element) const {
    AccessorView v = view(accessorIndex, element, TINYGLTF_TYPE_SCALAR, Components::UnsignedIndex);
    std::vector<uint32_t> out(v.count);
    for (size_t i = 0; i < v.count; ++i) out[i] = static_cast<uint32_t>(component(v, i, 0));
    return out;
}

}  // namespace relume::detail

// Reading glTF accessors (glTF 2.0 §3.6.2, §3.7.2.1), fully bounds-checked:
// every index, offset, stride and count against the buffers of the model,
// and the component type against the use. A violation is a SceneError naming
// the file and the accessor.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <tiny_gltf.h>
#include <glm/glm.hpp>

namespace relume::detail {

class GltfAccessors {
  public:
    // The component types an accessor may have for a use.
    enum class Components { Float, FloatOrUnsignedNormalized, FloatOrNormalized, UnsignedIndex };
    // An accessor without a bufferView is all zeros; at most this many elements.
    static constexpr uint64_t kMaxZeroAccessorCount = uint64_t{1} << 20;

    // Reads the accessors of `model`; `path` names the file in errors. Both
    // are borrowed and must outlive this object. Const methods, thread-safe
    // while the model does not change.
    GltfAccessors(const tinygltf::Model& model, const std::string& path)
        : model_(model), path_(path) {}

    // One accessor's bytes: checked for `type` and `allowed` components.
    struct AccessorView {
        const unsigned char* data = nullptr;  // null when the accessor has no bufferView (zeros)
        size_t count = 0;
        size_t stride = 0;
        int components = 0;
        int componentType = 0;
        bool normalized = false;
    };
    AccessorView view(int accessorIndex, const std::string& element, int type,
                      Components allowed) const;
    // Component c of element `element`, normalized integers mapped to [0, 1] or [−1, 1].
    double component(const AccessorView& v, size_t element, int c) const;
    // Every element as a vec4 (missing components 0); a non-finite value is an error.
    std::vector<glm::vec4> readVectors(int accessorIndex, const std::string& element, int type,
                                       Components allowed) const;
    // A SCALAR accessor of unsigned integers (triangle indices).
    std::vector<uint32_t> readIndices(int accessorIndex, const std::string& element) const;

  private:
    [[noreturn]] void fail(const std::string& element, const std::string& message) const;

    const tinygltf::Model& model_;
    const std::string& path_;
};

}  // namespace relume::detail

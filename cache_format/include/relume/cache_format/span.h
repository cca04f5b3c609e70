// A read-only view of contiguous records (C++17 has no std::span). It does not
// own the records; its owner (a CacheReader, a parsed manifest) says how long
// they live.
#pragma once

#include <cstddef>

namespace relume::cache {

template <class T>
class Span {
  public:
    Span() = default;
    Span(const T* data, size_t size) : data_(data), size_(size) {}
    const T* data() const { return data_; }
    size_t size() const { return size_; }
    bool empty() const { return size_ == 0; }
    const T& operator[](size_t i) const { return data_[i]; }
    const T* begin() const { return data_; }
    const T* end() const { return data_ + size_; }

  private:
    const T* data_ = nullptr;
    size_t size_ = 0;
};

}  // namespace relume::cache

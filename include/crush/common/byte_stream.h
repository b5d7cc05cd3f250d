// Little binary streams for checkpoints: trivially copyable values and vectors of them, written
// in the machine's byte order (checkpoints are restored on the machine kind that wrote them),
// read back with bounds checks so that a truncated or corrupt checkpoint is an error, not a
// crash.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "crush/common/result.h"

namespace crush {

// Plain values whose bytes are their state: trivially copyable types and fixed-size Eigen
// vectors and matrices (standard layout, no pointers, but not formally trivially copyable).
template <typename T>
inline constexpr bool kStorable = std::is_trivially_copyable_v<T> ||
                                  (std::is_standard_layout_v<T> && !std::is_pointer_v<T> &&
                                   std::is_trivially_destructible_v<T>);

class ByteWriter {
 public:
  template <typename T>
  void put(const T& value) {
    static_assert(kStorable<T>);
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(&value);
    buffer_.insert(buffer_.end(), bytes, bytes + sizeof(T));
  }
  template <typename T>
  void put_vector(const std::vector<T>& values) {
    put<std::uint64_t>(values.size());
    for (const T& v : values)
      put(v);
  }
  void put_string(const std::string& text) {
    put<std::uint64_t>(text.size());
    buffer_.insert(buffer_.end(), text.begin(), text.end());
  }
  const std::vector<std::uint8_t>& bytes() const { return buffer_; }
  std::vector<std::uint8_t> take() { return std::move(buffer_); }

 private:
  std::vector<std::uint8_t> buffer_;
};

class ByteReader {
 public:
  explicit ByteReader(const std::vector<std::uint8_t>& bytes) : bytes_(bytes) {}

  // False once any read ran past the end (or a size was implausible); values read then are 0.
  bool ok() const { return ok_; }
  bool at_end() const { return position_ == bytes_.size(); }

  template <typename T>
  T get() {
    static_assert(kStorable<T>);
    T value{};
    if (!ok_ || bytes_.size() - position_ < sizeof(T)) {
      ok_ = false;
      return value;
    }
    std::memcpy(static_cast<void*>(&value), bytes_.data() + position_, sizeof(T));
    position_ += sizeof(T);
    return value;
  }
  template <typename T>
  std::vector<T> get_vector() {
    const auto count = get<std::uint64_t>();
    if (!ok_ || count > (bytes_.size() - position_) / std::max<std::size_t>(sizeof(T), 1)) {
      ok_ = false;
      return {};
    }
    std::vector<T> values(count);
    for (T& v : values)
      v = get<T>();
    return values;
  }
  std::string get_string() {
    const auto count = get<std::uint64_t>();
    if (!ok_ || count > bytes_.size() - position_) {
      ok_ = false;
      return {};
    }
    std::string text(bytes_.begin() + static_cast<std::ptrdiff_t>(position_),
                     bytes_.begin() + static_cast<std::ptrdiff_t>(position_ + count));
    position_ += count;
    return text;
  }

 private:
  const std::vector<std::uint8_t>& bytes_;
  std::size_t position_ = 0;
  bool ok_ = true;
};

}  // namespace crush

// One field list per struct for checkpoints. A struct's checkpointed state is walked by one
// function, `template <typename Archive, typename S> void fields(Archive& ar, S& s)`, which
// calls ar(field) for each field in order. Given a Saver (and a const S) it writes them; given a
// Loader it reads them back into the same fields. Save and restore therefore cannot drift
// apart, and every field is read with the type it was written with.
//
// A Loader never throws and never reads past its bytes: once anything is wrong (a truncated
// stream, a count above its limit, a value the struct refuses through fail()) ok() is false
// and the values read are zeros. A caller that restores in place keeps a Saver's copy of the
// state it had and walks that back in when ok() is false (World::restore).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "crush/common/byte_stream.h"

namespace crush {

class Saver {
 public:
  static constexpr bool kLoading = false;
  explicit Saver(ByteWriter& out) : out_(out) {}

  template <typename T>
  void operator()(const T& value) {
    out_.put(value);
  }
  void operator()(const std::string& text) { out_.put_string(text); }
  void operator()(const Eigen::Quaterniond& q) { out_.put(q.coeffs().eval()); }
  template <typename T>
  void operator()(const std::vector<T>& values) {
    out_.put_vector(values);
  }
  template <typename T>
  void operator()(const std::optional<T>& value) {
    out_.put<std::uint8_t>(value.has_value());
    if (value)
      (*this)(*value);
  }
  template <typename V>
  void operator()(const std::map<std::string, V>& map) {
    out_.put<std::uint64_t>(map.size());
    for (const auto& [key, value] : map) {
      (*this)(key);
      (*this)(value);
    }
  }
  // A vector of structs: its size, then each element through `each` (the element's own field
  // list). The loader refuses a size above `limit`.
  template <typename T, typename Each>
  void sequence(const std::vector<T>& values, std::uint64_t /*limit*/, Each&& each) {
    out_.put<std::uint64_t>(values.size());
    for (const T& value : values)
      each(value);
  }

  ByteWriter& stream() { return out_; }
  bool ok() const { return true; }

 private:
  ByteWriter& out_;
};

class Loader {
 public:
  static constexpr bool kLoading = true;
  // `version`: the layout version the bytes were written with, for field lists that changed;
  // 0 means the current layout.
  explicit Loader(ByteReader& in, std::uint32_t version = 0) : in_(in), version_(version) {}

  template <typename T>
  void operator()(T& value) {
    value = in_.get<T>();
  }
  void operator()(std::string& text) { text = in_.get_string(); }
  void operator()(Eigen::Quaterniond& q) { q.coeffs() = in_.get<Eigen::Vector4d>(); }
  template <typename T>
  void operator()(std::vector<T>& values) {
    values = in_.get_vector<T>();
  }
  template <typename T>
  void operator()(std::optional<T>& value) {
    value.reset();
    if (in_.get<std::uint8_t>() != 0) {
      T loaded{};
      (*this)(loaded);
      value = loaded;
    }
  }
  template <typename V>
  void operator()(std::map<std::string, V>& map) {
    map.clear();
    const auto count = in_.get<std::uint64_t>();
    if (count > kMapLimit)
      return fail("a table of " + std::to_string(count) + " entries");
    for (std::uint64_t i = 0; i < count && ok(); ++i) {
      std::string key;
      (*this)(key);
      (*this)(map[key]);
    }
  }
  // The elements are made anew (default-constructed), then read through `each`.
  template <typename T, typename Each>
  void sequence(std::vector<T>& values, std::uint64_t limit, Each&& each) {
    values.clear();
    const auto count = in_.get<std::uint64_t>();
    if (!ok())
      return;
    if (count > limit)
      return fail(std::to_string(count) + " elements where at most " + std::to_string(limit) +
                  " are allowed");
    values.resize(count);
    for (T& value : values) {
      if (!ok())
        return;
      each(value);
    }
  }

  // Marks the bytes as not belonging to this state; the first reason is kept.
  void fail(const std::string& reason) {
    if (reason_.empty())
      reason_ = reason;
    failed_ = true;
  }
  bool ok() const { return in_.ok() && !failed_; }
  // Why ok() is false: the reason given to fail(), else "truncated".
  std::string error() const { return reason_.empty() ? std::string("truncated") : reason_; }
  std::uint32_t version() const { return version_; }
  ByteReader& stream() { return in_; }

 private:
  static constexpr std::uint64_t kMapLimit = 1'000'000;
  ByteReader& in_;
  std::uint32_t version_;
  bool failed_ = false;
  std::string reason_;
};

// Restores an object in place from `in` through its field list: `walk(archive)` calls the
// object's checkpoint_fields with the archive it is given. If the Loader refuses the bytes, the
// state the object had (saved through the same walk first) is walked back in, so a refused
// checkpoint changes nothing; the error is "checkpoint: " + what + the Loader's reason.
template <typename Walk>
Status restore_in_place(ByteReader& in, std::uint32_t version, const std::string& what,
                        Walk&& walk) {
  ByteWriter kept;
  Saver keep(kept);
  walk(keep);
  Loader ar(in, version);
  walk(ar);
  if (ar.ok())
    return Status::Ok();
  ByteReader again(kept.bytes());
  Loader undo(again);
  walk(undo);
  return Error::invalid_argument("checkpoint: " + what + ar.error());
}

}  // namespace crush

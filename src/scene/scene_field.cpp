#include "crush/scene/scene_field.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/util/json_util.h>

namespace crush::scene {
namespace {

namespace pb = google::protobuf;

Status invalid(std::string message) {
  return Error::invalid_argument(std::move(message));
}

std::string_view trimmed(std::string_view text) {
  const auto first = text.find_first_not_of(" \t");
  if (first == std::string_view::npos)
    return {};
  const auto last = text.find_last_not_of(" \t");
  return text.substr(first, last - first + 1);
}

const pb::FieldDescriptor* find_field(const pb::Descriptor* type, std::string_view name) {
  for (int i = 0; i < type->field_count(); ++i) {
    const pb::FieldDescriptor* field = type->field(i);
    if (field->json_name() == name || field->name() == name)
      return field;
  }
  return nullptr;
}

std::string field_names(const pb::Descriptor* type) {
  std::string names;
  for (int i = 0; i < type->field_count(); ++i) {
    if (i > 0)
      names += ", ";
    names += type->field(i)->json_name();
  }
  return names;
}

template <typename Number>
bool parse_number(std::string_view text, Number* number) {
  text = trimmed(text);
  if constexpr (std::is_unsigned_v<Number>) {
    if (text.starts_with('-'))
      return false;
  }
  if (text.starts_with('+'))
    text.remove_prefix(1);
  const char* end = text.data() + text.size();
  const auto [ptr, error] = std::from_chars(text.data(), end, *number);
  if (error != std::errc() || ptr != end || text.empty())
    return false;
  if constexpr (std::is_floating_point_v<Number>)
    return std::isfinite(*number);
  return true;
}

const char* type_description(const pb::FieldDescriptor* field) {
  switch (field->cpp_type()) {
    case pb::FieldDescriptor::CPPTYPE_DOUBLE:
    case pb::FieldDescriptor::CPPTYPE_FLOAT:
      return "a finite number";
    case pb::FieldDescriptor::CPPTYPE_INT32:
      return "a 32-bit integer";
    case pb::FieldDescriptor::CPPTYPE_INT64:
      return "a 64-bit integer";
    case pb::FieldDescriptor::CPPTYPE_UINT32:
      return "a non-negative 32-bit integer";
    case pb::FieldDescriptor::CPPTYPE_UINT64:
      return "a non-negative 64-bit integer";
    case pb::FieldDescriptor::CPPTYPE_BOOL:
      return "true or false";
    case pb::FieldDescriptor::CPPTYPE_ENUM:
      return "an enum value name";
    default:
      return "a value of the field's type";
  }
}

// Sets (or, for a repeated field, adds) one scalar value; false when text is not of the type.
bool set_scalar(pb::Message* message, const pb::FieldDescriptor* field, std::string_view text) {
  const pb::Reflection* reflection = message->GetReflection();
  const bool repeated = field->is_repeated();
  switch (field->cpp_type()) {
    case pb::FieldDescriptor::CPPTYPE_DOUBLE: {
      double value = 0;
      if (!parse_number(text, &value))
        return false;
      repeated ? reflection->AddDouble(message, field, value)
               : reflection->SetDouble(message, field, value);
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_FLOAT: {
      double value = 0;
      if (!parse_number(text, &value) || std::abs(value) > std::numeric_limits<float>::max())
        return false;
      repeated ? reflection->AddFloat(message, field, static_cast<float>(value))
               : reflection->SetFloat(message, field, static_cast<float>(value));
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_INT32: {
      std::int32_t value = 0;
      if (!parse_number(text, &value))
        return false;
      repeated ? reflection->AddInt32(message, field, value)
               : reflection->SetInt32(message, field, value);
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_INT64: {
      std::int64_t value = 0;
      if (!parse_number(text, &value))
        return false;
      repeated ? reflection->AddInt64(message, field, value)
               : reflection->SetInt64(message, field, value);
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_UINT32: {
      std::uint32_t value = 0;
      if (!parse_number(text, &value))
        return false;
      repeated ? reflection->AddUInt32(message, field, value)
               : reflection->SetUInt32(message, field, value);
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_UINT64: {
      std::uint64_t value = 0;
      if (!parse_number(text, &value))
        return false;
      repeated ? reflection->AddUInt64(message, field, value)
               : reflection->SetUInt64(message, field, value);
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_BOOL: {
      const std::string_view word = trimmed(text);
      if (word != "true" && word != "false")
        return false;
      repeated ? reflection->AddBool(message, field, word == "true")
               : reflection->SetBool(message, field, word == "true");
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_ENUM: {
      const pb::EnumValueDescriptor* value =
          field->enum_type()->FindValueByName(std::string(trimmed(text)));
      if (value == nullptr)
        return false;
      repeated ? reflection->AddEnum(message, field, value)
               : reflection->SetEnum(message, field, value);
      return true;
    }
    case pb::FieldDescriptor::CPPTYPE_STRING:
      repeated ? reflection->AddString(message, field, std::string(text))
               : reflection->SetString(message, field, std::string(text));
      return true;
    case pb::FieldDescriptor::CPPTYPE_MESSAGE:
      return false;
  }
  return false;
}

// A message or repeated message field from JSON: parsed as {"jsonName": value} into a fresh
// parent and swapped in, so the JSON parser checks names and types.
Status set_from_json(pb::Message* message, const pb::FieldDescriptor* field,
                           std::string_view path, std::string_view json) {
  std::unique_ptr<pb::Message> parsed(message->New());
  const std::string wrapped = "{\"" + field->json_name() + "\": " + std::string(json) + "}";
  pb::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  if (auto status = pb::util::JsonStringToMessage(wrapped, parsed.get(), options); !status.ok()) {
    return invalid(std::string(path) + ": " + std::string(status.message()));
  }
  message->GetReflection()->SwapFields(message, parsed.get(), {field});
  return Status::Ok();
}

Status set_leaf(pb::Message* message, const pb::FieldDescriptor* field, std::string_view path,
                      std::string_view value) {
  const pb::Reflection* reflection = message->GetReflection();
  const bool is_message = field->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE;
  if (trimmed(value) == "null" && (is_message || field->is_repeated() || field->has_presence())) {
    reflection->ClearField(message, field);
    return Status::Ok();
  }
  if (is_message)
    return set_from_json(message, field, path, value);
  const auto bad_value = [&] {
    return invalid(std::string(path) + ": '" + std::string(value) + "' is not " +
                   type_description(field));
  };
  if (!field->is_repeated()) {
    return set_scalar(message, field, value) ? Status::Ok() : bad_value();
  }
  std::string_view list = trimmed(value);
  if (list.starts_with('[') && list.ends_with(']'))
    list = list.substr(1, list.size() - 2);
  reflection->ClearField(message, field);
  if (trimmed(list).empty())
    return Status::Ok();
  for (std::size_t begin = 0; begin <= list.size();) {
    std::size_t comma = list.find(',', begin);
    if (comma == std::string_view::npos)
      comma = list.size();
    if (!set_scalar(message, field, trimmed(list.substr(begin, comma - begin))))
      return bad_value();
    begin = comma + 1;
  }
  return Status::Ok();
}

}  // namespace

Status set_scene_field(crush::v1::Scene& scene, std::string_view path, std::string_view value) {
  pb::Message* message = &scene;
  std::string_view rest = path;
  for (;;) {
    const std::size_t dot = rest.find('.');
    const std::string_view name = rest.substr(0, dot);
    const pb::Descriptor* type = message->GetDescriptor();
    const pb::FieldDescriptor* field = find_field(type, name);
    if (field == nullptr) {
      return invalid(std::string(path) + ": unknown field '" + std::string(name) +
                     "' in " + type->full_name() + " (fields: " + field_names(type) + ")");
    }
    if (dot == std::string_view::npos)
      return set_leaf(message, field, path, value);
    if (field->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE || field->is_repeated()) {
      return invalid(std::string(path) + ": '" +
                     std::string(path.substr(0, path.size() - rest.size() + dot)) +
                     "' has no fields to set");
    }
    message = message->GetReflection()->MutableMessage(message, field);
    rest = rest.substr(dot + 1);
  }
}

Status set_scene_assignment(crush::v1::Scene& scene, std::string_view assignment) {
  const std::size_t equals = assignment.find('=');
  if (equals == std::string_view::npos || trimmed(assignment.substr(0, equals)).empty()) {
    return invalid("expects FIELD=VALUE (e.g. material.grainFriction=0.4), got '" +
                   std::string(assignment) + "'");
  }
  return set_scene_field(scene, trimmed(assignment.substr(0, equals)),
                         assignment.substr(equals + 1));
}

}  // namespace crush::scene

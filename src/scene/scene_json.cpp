#include "crush/scene/scene_json.h"

#include <algorithm>
#include <cctype>
#include <set>
#include <string>

#include <google/protobuf/util/json_util.h>

namespace crush::scene {
namespace {

// RFC 8259 JSON, strictly: no trailing commas, no single quotes, no comments, no duplicate
// keys (which value would win is up to the parser), nesting at most 64 deep. Protobuf's JSON
// parser is lenient on all of these; a scene file must mean one thing.
class StrictJson {
 public:
  explicit StrictJson(std::string_view text) : text_(text) {}

  Status check() {
    if (Status s = value("", 0); !s)
      return s;
    skip_space();
    if (pos_ != text_.size())
      return fail("", "unexpected text after the scene object");
    return Status::Ok();
  }

 private:
  Status fail(const std::string& path, const std::string& what) const {
    int line = 1, column = 1;
    for (std::size_t i = 0; i < pos_ && i < text_.size(); ++i) {
      if (text_[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    return Error::invalid_argument((path.empty() ? std::string("scene JSON") : path) + ": " + what +
                                   " (line " + std::to_string(line) + ", column " +
                                   std::to_string(column) + ")");
  }
  void skip_space() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' ||
                                   text_[pos_] == '\n' || text_[pos_] == '\r')) {
      ++pos_;
    }
  }
  char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }

  Status value(const std::string& path, int depth) {
    skip_space();
    if (depth > 64)
      return fail(path, "nested more than 64 deep");
    const char c = peek();
    if (c == '{')
      return object(path, depth);
    if (c == '[')
      return array(path, depth);
    if (c == '"') {
      std::string ignored;
      return string(path, ignored);
    }
    if (c == '\'')
      return fail(path, "single quotes are not JSON; use double quotes");
    if (c == '-' || std::isdigit(static_cast<unsigned char>(c)))
      return number(path);
    for (const std::string_view literal : {"true", "false", "null"}) {
      if (text_.substr(pos_, literal.size()) == literal) {
        pos_ += literal.size();
        return Status::Ok();
      }
    }
    return fail(path, pos_ >= text_.size() ? "unexpected end of the text" : "expected a value");
  }

  Status object(const std::string& path, int depth) {
    ++pos_;  // {
    std::set<std::string> keys;
    skip_space();
    if (peek() == '}') {
      ++pos_;
      return Status::Ok();
    }
    while (true) {
      skip_space();
      if (peek() == '}')
        return fail(path, "trailing comma before '}'");
      if (peek() == '\'')
        return fail(path, "single quotes are not JSON; use double quotes");
      if (peek() != '"')
        return fail(path, "expected a key in double quotes");
      std::string key;
      if (Status s = string(path, key); !s)
        return s;
      const std::string child = path.empty() ? key : path + "." + key;
      if (!keys.insert(key).second)
        return fail(child, "duplicate key");
      skip_space();
      if (peek() != ':')
        return fail(child, "expected ':' after the key");
      ++pos_;
      if (Status s = value(child, depth + 1); !s)
        return s;
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() == '}') {
        ++pos_;
        return Status::Ok();
      }
      return fail(path, "expected ',' or '}'");
    }
  }

  Status array(const std::string& path, int depth) {
    ++pos_;  // [
    skip_space();
    if (peek() == ']') {
      ++pos_;
      return Status::Ok();
    }
    for (int index = 0;; ++index) {
      skip_space();
      if (peek() == ']')
        return fail(path, "trailing comma before ']'");
      if (Status s = value(path + "[" + std::to_string(index) + "]", depth + 1); !s)
        return s;
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() == ']') {
        ++pos_;
        return Status::Ok();
      }
      return fail(path, "expected ',' or ']'");
    }
  }

  Status string(const std::string& path, std::string& out) {
    ++pos_;  // "
    while (pos_ < text_.size()) {
      const char c = text_[pos_++];
      if (c == '"')
        return Status::Ok();
      if (static_cast<unsigned char>(c) < 0x20)
        return fail(path, "control character in a string");
      if (c != '\\') {
        out.push_back(c);
        continue;
      }
      const char e = peek();
      ++pos_;
      if (e == 'u') {
        for (int k = 0; k < 4; ++k, ++pos_) {
          if (!std::isxdigit(static_cast<unsigned char>(peek())))
            return fail(path, "bad \\u escape");
        }
        out.push_back('?');
      } else if (std::string_view("\"\\/bfnrt").find(e) != std::string_view::npos) {
        out.push_back(e);
      } else {
        return fail(path, "bad escape in a string");
      }
    }
    return fail(path, "unterminated string");
  }

  Status number(const std::string& path) {
    const auto digits = [&] {
      const std::size_t start = pos_;
      while (std::isdigit(static_cast<unsigned char>(peek())))
        ++pos_;
      return pos_ > start;
    };
    if (peek() == '-')
      ++pos_;
    if (peek() == '0') {
      ++pos_;
    } else if (!digits()) {
      return fail(path, "bad number");
    }
    if (peek() == '.') {
      ++pos_;
      if (!digits())
        return fail(path, "bad number: digits must follow '.'");
    }
    if (peek() == 'e' || peek() == 'E') {
      ++pos_;
      if (peek() == '+' || peek() == '-')
        ++pos_;
      if (!digits())
        return fail(path, "bad number: digits must follow the exponent");
    }
    return Status::Ok();
  }

  std::string_view text_;
  std::size_t pos_ = 0;
};

// Protobuf's messages read "(grains.count): invalid value ..." or "(loading) stop: ...":
// rewritten to lead with the field path, like every other scene error.
std::string field_first(std::string message) {
  std::string path;
  std::string rest = message;
  if (!rest.empty() && rest.front() == '(') {
    const std::size_t close = rest.find(')');
    if (close != std::string::npos) {
      path = rest.substr(1, close - 1);
      rest.erase(0, close + 1);
    }
  }
  while (!rest.empty() && (rest.front() == ' ' || rest.front() == ':'))
    rest.erase(0, 1);
  const auto is_name = [](const std::string& word) {
    return !word.empty() && std::all_of(word.begin(), word.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
    });
  };
  // "(loading) stop: Proto field is not repeating": the field is named after the parent.
  const std::size_t colon = rest.find(": ");
  if (colon != std::string::npos && is_name(rest.substr(0, colon))) {
    if (!path.empty())
      path += '.';  // (appending in two steps: GCC 12's -O3 -Wrestrict misfires on "." + str)
    path.append(rest, 0, colon);
    rest.erase(0, colon + 2);
  }
  // "... Starting an object on a scalar field for type force_rate": the field is named last.
  const std::string for_type = " for type ";
  const std::size_t named = rest.rfind(for_type);
  if (named != std::string::npos) {
    const std::string field = rest.substr(named + for_type.size());
    if (is_name(field) && std::islower(static_cast<unsigned char>(field.front())))
      path += (path.empty() ? "" : ".") + field;
  }
  return path.empty() ? "scene JSON: " + rest : path + ": " + rest;
}

}  // namespace

Result<crush::v1::Scene> parse_scene_message(std::string_view json) {
  if (Status strict = StrictJson(json).check(); !strict)
    return strict.error();
  crush::v1::Scene scene;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(
      google::protobuf::StringPiece(json.data(), json.size()), &scene, options);
  if (!status.ok())
    return Error::invalid_argument(field_first(std::string(status.message())));
  return scene;
}

}  // namespace crush::scene

#include "crush/scene/scene_proto.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <set>
#include <sstream>

#include <google/protobuf/util/json_util.h>

#include "crush/scene/scene_file.h"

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

Result<SceneSpec> from_proto(const crush::v1::Scene& p) {
  SceneSpec s;
  s.name = p.name();
  s.seed = p.seed();
  const auto& g = p.grains();
  if (g.has_count())
    s.grains.count = static_cast<int>(std::min<std::uint32_t>(g.count(), 1u << 30));
  if (g.has_radius())
    s.grains.radius = g.radius();
  if (g.has_ratio_b())
    s.grains.ratio_b = g.ratio_b();
  if (g.has_ratio_c())
    s.grains.ratio_c = g.ratio_c();
  if (g.has_vertex_count()) {
    s.grains.vertex_count = static_cast<int>(std::min<std::uint32_t>(g.vertex_count(), 1u << 30));
  }
  if (g.has_size_spread())
    s.grains.size_spread = g.size_spread();
  for (const auto& grain : g.explicit_grains()) {
    s.grains.explicit_grains.emplace_back(grain.xyz().begin(), grain.xyz().end());
  }
  const auto& m = p.material();
  if (m.has_density())
    s.material.density = m.density();
  if (m.has_grain_friction())
    s.material.grain_friction = m.grain_friction();
  if (m.has_wall_friction())
    s.material.wall_friction = m.wall_friction();
  if (p.has_fracture()) {
    const auto& f = p.fracture();
    FractureSpec fracture;
    if (f.has_compressive_strength())
      fracture.compressive_strength = f.compressive_strength();
    if (f.has_tensile_strength())
      fracture.tensile_strength = f.tensile_strength();
    if (f.has_shear_strength())
      fracture.shear_strength = f.shear_strength();
    if (f.has_failure_probability())
      fracture.failure_probability = f.failure_probability();
    if (f.has_draw_failure_probability()) {
      fracture.draw_failure_probability = f.draw_failure_probability();
    }
    if (f.has_reference_diameter())
      fracture.reference_diameter = f.reference_diameter();
    if (f.has_weibull_modulus())
      fracture.weibull_modulus = f.weibull_modulus();
    if (f.has_beta())
      fracture.beta = f.beta();
    if (f.has_generation_limit()) {
      fracture.generation_limit =
          static_cast<int>(std::min<std::uint32_t>(f.generation_limit(), 1u << 30));
    }
    if (f.has_min_diameter())
      fracture.min_diameter = f.min_diameter();
    switch (f.branch_vector()) {
      case crush::v1::Fracture::BRANCH_VECTOR_UNSPECIFIED:
        break;  // FractureSpec's default
      case crush::v1::Fracture::CENTRE_TO_CENTRE:
        fracture.branch_vector = crush::fracture::BranchVector::kCentreToCentre;
        break;
      case crush::v1::Fracture::CENTROID_TO_CONTACT:
        fracture.branch_vector = crush::fracture::BranchVector::kCentroidToContact;
        break;
      default:
        return Error::invalid_argument(
            "fracture.branch_vector: must be CENTRE_TO_CENTRE or CENTROID_TO_CONTACT, got " +
            std::to_string(static_cast<int>(f.branch_vector())));
    }
    if (f.has_shear_strength() && f.shear_strength() == 0.0) {
      return Error::invalid_argument("fracture.shear_strength: must be in (0, 1e10], got 0");
    }
    s.fracture = fracture;
  }
  const auto& c = p.container();
  if (c.has_cylinder_radius())
    s.container.cylinder_radius = c.cylinder_radius();
  if (c.has_plate_height())
    s.container.plate_height = c.plate_height();
  const auto& prep = p.preparation();
  if (prep.has_deposit())
    s.preparation.deposit = prep.deposit();
  if (prep.has_kinetic_energy_threshold()) {
    s.preparation.kinetic_energy_threshold = prep.kinetic_energy_threshold();
  }
  if (prep.has_max_time())
    s.preparation.max_time = prep.max_time();
  if (prep.has_time_step())
    s.preparation.time_step = prep.time_step();
  if (prep.has_tolerance())
    s.preparation.tolerance = prep.tolerance();
  if (prep.has_max_sweeps()) {
    s.preparation.max_sweeps =
        static_cast<int>(std::min<std::uint32_t>(prep.max_sweeps(), 1u << 30));
  }
  const auto& l = p.loading();
  switch (l.mode_case()) {
    case crush::v1::Loading::kDisplacementRate:
      s.loading.mode = LoadMode::kDisplacement;
      s.loading.rate = l.displacement_rate();
      break;
    case crush::v1::Loading::kForceRate:
      s.loading.mode = LoadMode::kForce;
      s.loading.rate = l.force_rate();
      break;
    case crush::v1::Loading::MODE_NOT_SET:
      return Error::invalid_argument(
          "loading: one of displacement_rate (m/s) or force_rate (N/s) is required");
  }
  if (l.has_plate_mass())
    s.loading.plate_mass = l.plate_mass();
  if (l.has_machine_stiffness())
    s.loading.machine_stiffness = l.machine_stiffness();
  const auto& stop = l.stop();
  if (stop.has_height())
    s.loading.stop.height = stop.height();
  if (stop.has_load())
    s.loading.stop.load = stop.load();
  if (stop.has_strain())
    s.loading.stop.strain = stop.strain();
  if (stop.has_time())
    s.loading.stop.time = stop.time();
  if (stop.has_max_steps()) {
    s.loading.stop.max_steps =
        static_cast<std::int64_t>(std::min<std::uint64_t>(stop.max_steps(), 1ULL << 62));
  }
  if (stop.has_max_simulated_time())
    s.loading.stop.max_simulated_time = stop.max_simulated_time();
  const auto& solver = p.solver();
  if (solver.has_time_step())
    s.solver.time_step = solver.time_step();
  if (solver.has_theta())
    s.solver.theta = solver.theta();
  if (solver.has_tolerance())
    s.solver.tolerance = solver.tolerance();
  if (solver.has_max_sweeps()) {
    s.solver.max_sweeps = static_cast<int>(std::min<std::uint32_t>(solver.max_sweeps(), 1u << 30));
  }
  if (solver.has_threads())
    s.solver.threads = static_cast<int>(std::min<std::uint32_t>(solver.threads(), 1u << 30));
  if (solver.has_relaxation())
    s.solver.relaxation = solver.relaxation();
  if (solver.has_acceleration()) {
    switch (solver.acceleration()) {
      case crush::v1::SOLVER_ACCELERATION_NONE:
        s.solver.acceleration = SolverAccelerationSpec::kNone;
        break;
      case crush::v1::SOLVER_ACCELERATION_UNSPECIFIED:
      case crush::v1::SOLVER_ACCELERATION_NNCG:
        s.solver.acceleration = SolverAccelerationSpec::kNonsmoothConjugateGradient;
        break;
      default:
        return Error::invalid_argument("solver.acceleration: must be NONE or NNCG");
    }
  }
  const auto& o = p.outputs();
  if (o.has_series_interval())
    s.outputs.series_interval = o.series_interval();
  s.outputs.psd_heights.assign(o.psd_heights().begin(), o.psd_heights().end());
  s.outputs.psd_loads.assign(o.psd_loads().begin(), o.psd_loads().end());
  s.outputs.network_loads.assign(o.network_loads().begin(), o.network_loads().end());
  if (o.has_fragment_table())
    s.outputs.fragment_table = o.fragment_table();
  if (o.has_snapshot_interval())
    s.outputs.snapshot_interval = o.snapshot_interval();
  if (Status valid = validate(s); !valid)
    return valid.error();
  return s;
}

Result<SceneSpec> parse_scene_json(std::string_view json) {
  if (Status strict = StrictJson(json).check(); !strict)
    return strict.error();
  crush::v1::Scene scene;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(
      google::protobuf::StringPiece(json.data(), json.size()), &scene, options);
  if (!status.ok())
    return Error::invalid_argument(field_first(std::string(status.message())));
  return from_proto(scene);
}

Result<SceneSpec> load_scene_file(const std::string& path) {
  std::ifstream file(path);
  if (!file)
    return Error::invalid_argument("scene file: cannot open " + path);
  std::ostringstream text;
  text << file.rdbuf();
  Result<SceneSpec> scene = parse_scene_json(text.str());
  if (!scene)
    return Error::invalid_argument(path + ": " + scene.error().message);
  return scene;
}

}  // namespace crush::scene

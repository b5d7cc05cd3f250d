// `crushd run`: the files it leaves are valid whatever the scene is called and wherever they go,
// a failed plot is a warning that carries gnuplot's own words, and what a scientist must know
// about the results (overshoot, snapshots that are one state) is said.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <sys/wait.h>
#include <vector>

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include "run_command.h"

namespace crush::server {
namespace {

namespace fs = std::filesystem;

// A single grain pressed fast: well under a second of wall clock.
std::string fast_scene(const std::string& name_json, const std::string& stop_json,
                       const std::string& outputs_json) {
  return R"({"name": )" + name_json + R"(,
    "grains": {"count": 1, "radius": 0.025},
    "fracture": {"minDiameter": 0.002},
    "container": {"cylinderRadius": 0.125},
    "preparation": {"deposit": false, "kineticEnergyThreshold": 1e-7, "maxTime": 0.05},
    "loading": {"displacementRate": 0.03, "stop": )" +
         stop_json + R"(},
    "outputs": )" +
         outputs_json + "}";
}

std::string read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

bool have_gnuplot() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

class LocalRunTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::mt19937_64 random{std::random_device{}()};
    dir_ = fs::temp_directory_path() / ("crush-local-run-" + std::to_string(random()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  // Runs the scene into out_dir; returns the exit code, with stdout and stderr in out_, err_.
  int run(const std::string& scene_json, const fs::path& out_dir, bool plots) {
    const fs::path scene_path = dir_ / "scene.json";
    std::ofstream(scene_path) << scene_json;
    RunOptions options;
    options.scene_path = scene_path.string();
    options.out_dir = out_dir.string();
    options.plots = plots;
    options.progress_bar = false;
    std::ostringstream out, err;
    const int code = run_scene(options, out, err);
    out_ = out.str();
    err_ = err.str();
    return code;
  }

  google::protobuf::Struct summary(const fs::path& out_dir) {
    google::protobuf::Struct parsed;
    const std::string json = read(out_dir / "summary.json");
    EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(json, &parsed).ok()) << json;
    return parsed;
  }

  fs::path dir_;
  std::string out_, err_;
};

TEST_F(LocalRunTest, SummaryJsonIsValidJsonWhateverTheSceneIsCalled) {
  const std::string name = "a \"quoted\" name, a \\ backslash,\ta tab and\nа newline";
  const fs::path out = dir_ / "out";
  ASSERT_EQ(run(fast_scene(R"("a \"quoted\" name, a \\ backslash,\ta tab and\nа newline")",
                           R"({"strain": 0.3})", R"({"psdHeights": [0.036, 0.032]})"),
                out, false),
            0)
      << err_;
  const google::protobuf::Struct s = summary(out);
  EXPECT_EQ(s.fields().at("scene").string_value(), name);
  EXPECT_EQ(s.fields().at("stop_reason").string_value(), "strain");
  EXPECT_FALSE(s.fields().at("interrupted").bool_value());
  // Every snapshot says what it was asked for and where it was actually taken.
  const auto& snapshots = s.fields().at("psd_snapshots").list_value().values();
  ASSERT_EQ(snapshots.size(), 2);
  for (const auto& value : snapshots) {
    const auto& f = value.struct_value().fields();
    EXPECT_EQ(f.at("trigger").string_value(), "height");
    EXPECT_LE(f.at("h_m").number_value(), f.at("target").number_value());
    EXPECT_GT(f.at("step").number_value(), 0.0);
    EXPECT_GT(f.at("fragments").number_value(), 0.0);
  }
}

std::vector<std::string> csv_cells(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream in(line);
  for (std::string cell; std::getline(in, cell, ',');)
    cells.push_back(cell);
  if (!line.empty() && line.back() == ',')
    cells.emplace_back();  // a last empty cell
  return cells;
}

TEST_F(LocalRunTest, SeriesCsvEndsWithTheStopReasonAndCarriesTheInertialNumber) {
  // Issue 11 deliver 1: the stop reason is in the series too; issue 10 item 2: the inertial
  // number says whether the run was quasi-static.
  const fs::path out = dir_ / "out";
  // A sample every 10 steps: the rigid contact's force is there at some steps only.
  ASSERT_EQ(run(fast_scene(R"("series")", R"({"strain": 0.3})", R"({"seriesInterval": 0.0005})"),
                out, false),
            0)
      << err_;
  std::stringstream csv(read(out / "series.csv"));
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  const std::vector<std::string> header = csv_cells(line);
  ASSERT_GE(header.size(), 3u);
  EXPECT_EQ(header[header.size() - 3], "inertial_number");
  EXPECT_EQ(header[header.size() - 2], "applied_load_N");
  EXPECT_EQ(header.back(), "stop_reason");
  std::vector<std::vector<std::string>> rows;
  while (std::getline(csv, line))
    rows.push_back(csv_cells(line));
  ASSERT_GE(rows.size(), 3u);
  int pressed = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), header.size()) << "row " << i;
    const bool last = i + 1 == rows.size();
    EXPECT_EQ(rows[i].back(), last ? "strain" : "") << "row " << i;
    const std::string& inertial = rows[i][header.size() - 3];
    EXPECT_EQ(rows[i][header.size() - 2], "") << "displacement control: no applied load";
    if (rows[i][1] == "preparation") {
      EXPECT_EQ(inertial, "") << "no plate, no inertial number (row " << i << ")";
    } else if (!inertial.empty()) {
      const double value = std::stod(inertial);
      EXPECT_TRUE(std::isfinite(value) && value >= 0.0) << inertial;
      ++pressed;
    }
  }
  EXPECT_GT(pressed, 0) << "the pressed grain has an inertial number";
}

TEST_F(LocalRunTest, ALoadThatJumpsPastSeveralTargetsInOneStepIsReported) {
  // The plate is driven at 3 cm/s against a 1e8 N/m machine: about 150 N per step once it
  // touches, so 10, 20 and 30 N are passed in one step and the 50 N stop overshoots.
  const fs::path out = dir_ / "out";
  ASSERT_EQ(run(fast_scene(R"("overshoot")", R"({"load": 50})", R"({"psdLoads": [10, 20, 30]})"),
                out, false),
            0)
      << err_;
  const google::protobuf::Struct s = summary(out);
  ASSERT_EQ(s.fields().at("stop_reason").string_value(), "load");
  const double final_force = s.fields().at("force_N").number_value();
  std::vector<std::string> warnings;
  for (const auto& w : s.fields().at("warnings").list_value().values())
    warnings.push_back(w.string_value());
  const auto warned = [&](const std::string& text) {
    return std::any_of(warnings.begin(), warnings.end(),
                       [&](const std::string& w) { return w.find(text) != std::string::npos; });
  };
  // The claims, checked against the recorded state: an overshoot is reported exactly when the
  // final load is past the 5 % tolerance.
  EXPECT_EQ(warned("loading.stop.load"), final_force > 1.05 * 50.0) << final_force;
  EXPECT_GT(final_force, 1.05 * 50.0);  // the scene is built to overshoot
  std::map<double, int> per_step;
  for (const auto& value : s.fields().at("psd_snapshots").list_value().values()) {
    const auto& f = value.struct_value().fields();
    EXPECT_GE(f.at("force_N").number_value(), f.at("target").number_value());
    ++per_step[f.at("step").number_value()];
  }
  for (const auto& [step, count] : per_step) {
    const std::string in_step = "in step " + std::to_string(static_cast<long long>(step));
    EXPECT_EQ(warned(in_step), count > 1) << in_step;
  }
  EXPECT_LT(per_step.size(), 3u);  // the scene is built to pass several targets in one step
  // And the run says so where the user sees it.
  EXPECT_NE(out_.find("warning: loading.stop.load"), std::string::npos) << out_;
}

TEST_F(LocalRunTest, PlotsAreDrawnInADirectoryWithSpacesAndQuotes) {
  if (!have_gnuplot())
    GTEST_SKIP() << "gnuplot is not installed";
  const fs::path out = dir_ / "dir with space's \"quotes\"";
  ASSERT_EQ(
      run(fast_scene(R"("plots")", R"({"strain": 0.3})", R"({"psdHeights": [0.036]})"), out, true),
      0)
      << err_;
  EXPECT_EQ(out_.find("warning: plots"), std::string::npos) << out_;
  for (const char* png : {"force_area.png", "psd.png", "psd_density.png"}) {
    ASSERT_TRUE(fs::exists(out / png)) << png;
    EXPECT_GT(fs::file_size(out / png), 1000u) << png;
  }
  // Nothing strayed outside the output directory.
  for (const auto& entry : fs::directory_iterator(dir_)) {
    const std::string leaf = entry.path().filename().string();
    EXPECT_TRUE(leaf == "scene.json" || entry.path() == out) << leaf;
  }
}

TEST_F(LocalRunTest, AFailedPlotIsAWarningWithGnuplotsOwnMessage) {
  // A gnuplot that fails the way a broken script does.
  const fs::path bin = dir_ / "bin";
  fs::create_directories(bin);
  std::ofstream(bin / "gnuplot") << "#!/bin/sh\necho \"plots.gp line 7: undefined variable: "
                                    "STATS_blocks\" >&2\nexit 1\n";
  fs::permissions(bin / "gnuplot", fs::perms::owner_all);
  const std::string old_path = std::getenv("PATH") ? std::getenv("PATH") : "";
  setenv("PATH", (bin.string() + ":" + old_path).c_str(), 1);
  const fs::path out = dir_ / "out dir";
  const int code =
      run(fast_scene(R"("fails")", R"({"strain": 0.3})", R"({"psdHeights": [0.036]})"), out, true);
  setenv("PATH", old_path.c_str(), 1);
  ASSERT_EQ(code, 0) << err_;  // the data is written; only the plot failed
  EXPECT_NE(out_.find("warning: plots: gnuplot failed (exit status 1)"), std::string::npos) << out_;
  EXPECT_NE(out_.find("undefined variable: STATS_blocks"), std::string::npos) << out_;
  EXPECT_NE(out_.find((out / "plots.log").string()), std::string::npos) << out_;
  EXPECT_NE(read(out / "plots.log").find("undefined variable"), std::string::npos);
  EXPECT_TRUE(fs::exists(out / "psd.csv"));
}

// The exit code and combined output of crushd with these arguments.
std::pair<int, std::string> crushd(const std::string& arguments) {
  const std::string command = std::string("'") + CRUSHD_PATH + "' " + arguments + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[512];
  while (pipe && std::fgets(buffer, sizeof buffer, pipe))
    output += buffer;
  const int status = pipe ? pclose(pipe) : -1;
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, output};
}

TEST(Crushd, UsageErrorsExitWithTwoAndTheVersionIsPrinted) {
  const std::string scene = std::string(CRUSH_SOURCE_DIR) + "/scenes/quick/single_grain.json";
  const auto [missing_out, message] = crushd("run '" + scene + "'");
  EXPECT_EQ(missing_out, 2) << message;  // CLI11's own code for a missing option was 106
  EXPECT_NE(message.find("--out"), std::string::npos) << message;
  EXPECT_EQ(crushd("run --no-such-flag").first, 2);
  const auto [bad_level, level_message] = crushd("serve --log-level loud");
  EXPECT_EQ(bad_level, 2) << level_message;
  EXPECT_NE(level_message.find("warn"), std::string::npos) << level_message;  // the allowed ones
  const auto [version_code, version] = crushd("--version");
  EXPECT_EQ(version_code, 0);
  EXPECT_NE(version.find("crushd " CRUSH_TEST_VERSION), std::string::npos) << version;
  const auto [help_code, help] = crushd("serve --help");
  EXPECT_EQ(help_code, 0);
  const std::string workers = help.substr(help.find("--workers"));
  EXPECT_NE(workers.substr(0, workers.find('\n')).find("=0"), std::string::npos) << help;
  EXPECT_NE(crushd("--help").second.find("Exit codes"), std::string::npos);
}

}  // namespace
}  // namespace crush::server

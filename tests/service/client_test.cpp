// The crush CLI without a server: output formats read back to the same numbers, --set
// overrides reach the right scene field, exit codes follow the documented table, and the
// connection settings come from flags, then the environment, then the defaults.
#include "client/client.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/message_differencer.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server.h>
#include <grpcpp/server_builder.h>
#include <gtest/gtest.h>

#include "client/cli.h"
#include "client/commands.h"
#include "client/connection.h"
#include "client/exit_code.h"
#include "client/format.h"
#include "client/plot.h"
#include "client/scene_overrides.h"
#include "client/watch.h"

namespace crush::client {
namespace {

namespace v1 = crush::v1;
using google::protobuf::util::MessageDifferencer;

std::vector<std::vector<std::string>> read_csv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);)
    rows.push_back(split_csv_line(line));
  return rows;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream stream(text);
  for (std::string line; std::getline(stream, line);)
    lines.push_back(line);
  return lines;
}

template <typename Message>
Message parse_json(const std::string& json) {
  Message message;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &message, options);
  EXPECT_TRUE(status.ok()) << status.ToString() << "\n" << json;
  return message;
}

v1::GetSeriesResponse some_series() {
  v1::GetSeriesResponse series;
  for (int i = 0; i < 3; ++i) {
    v1::SeriesSample* s = series.add_samples();
    s->set_step(1000 * (i + 1));
    s->set_time(0.1 * (i + 1));
    s->set_plate_displacement(1.0 / 3.0 * 1e-3 * i);
    s->set_plate_height(0.05 - 1e-4 * i);
    s->set_plate_force(12345.678901234567 * i);
    s->set_plate_force_peak(13000.25 * i);
    s->set_fracture_area(2.5e-7 * i);
    s->set_fragments(1 + 2 * i);
    s->set_kinetic_energy(1e-9 / 7.0);
    s->set_sweeps(40 + i);
    s->set_residual(9.87654321e-5);
    s->set_steps_per_second(1520.5);
    s->set_phase(i == 2 ? v1::DONE : v1::LOADING);
    s->set_progress(0.25 * i);
    if (i > 0)  // the first sample, before the plate touches, has none
      s->set_inertial_number(3.0e-4 * i / 7.0);
    if (i != 1)  // as under force control; the middle one as from an older crushd
      s->set_applied_load(1200.0 / 7.0 * (i + 1));
    if (i == 2)
      s->set_stop_reason("strain");
  }
  return series;
}

v1::GetFragmentsResponse some_fragments() {
  v1::GetFragmentsResponse fragments;
  for (int i = 0; i < 3; ++i) {
    v1::Fragment* f = fragments.add_fragments();
    f->set_id(static_cast<std::uint64_t>(i));
    f->set_parent(i == 0 ? 0 : 0);
    f->set_generation(i == 0 ? 0 : 1);
    f->set_birth_step(i == 0 ? 0 : 4200);
    f->set_birth_plate_displacement(i * 1.234567890123e-4);
    f->set_birth_plate_load(i * 987.654321);
    f->set_volume(6.5e-5 / (i + 1));
    f->set_diameter(0.05 / (i + 1));
    f->set_death_step(i == 0 ? 4200 : -1);
    f->set_death(i == 0 ? "split" : i == 1 ? "" : "removed, \"too small\"");
  }
  return fragments;
}

v1::Distribution some_distribution() {
  v1::Distribution d;
  d.set_name("studies/s");
  d.set_realizations(4);
  for (int i = 0; i < 5; ++i) {
    d.add_x(0.1 * (i + 1) * (i + 1) / 2.5);
    d.add_cumulative_volume_fraction(0.2 * i + 0.01);
    d.add_cumulative_volume_fraction_sd(0.01 / (i + 1));
  }
  for (int i = 0; i < 3; ++i) {
    d.add_bin_centres(0.05 * (i + 1));
    d.add_number_density(10.0 / (i + 1));
    d.add_volume_density(0.3 * (i + 1));
  }
  d.set_log_normal_mu(-1.2345678);
  d.set_log_normal_sigma(0.4567);
  d.set_power_law_alpha(2.25);
  d.set_power_law_alpha_error(0.125);
  d.set_fragments(321);
  return d;
}

// --- output formats ----------------------------------------------------------------------

TEST(ClientFormat, SeriesCsvReadsBackToTheSameNumbers) {
  const v1::GetSeriesResponse series = some_series();
  std::ostringstream out;
  write_series(series, OutputFormat::kCsv, out);
  const auto rows = read_csv(out.str());
  ASSERT_EQ(rows.size(), 4u);
  const std::vector<std::string> header = {"step",
                                           "phase",
                                           "progress",
                                           "time_s",
                                           "u_z_m",
                                           "h_m",
                                           "force_N",
                                           "force_peak_N",
                                           "fracture_area_m2",
                                           "fragments",
                                           "kinetic_energy_J",
                                           "sweeps",
                                           "residual",
                                           "steps_per_s",
                                           "inertial_number",
                                           "applied_load_N",
                                           "stop_reason"};
  EXPECT_EQ(rows[0], header);
  for (int i = 0; i < 3; ++i) {
    const v1::SeriesSample& s = series.samples(i);
    const auto& row = rows[static_cast<std::size_t>(i) + 1];
    ASSERT_EQ(row.size(), header.size());
    EXPECT_EQ(std::stoll(row[0]), s.step());
    EXPECT_EQ(row[1], i == 2 ? "done" : "loading");
    EXPECT_EQ(std::stod(row[2]), s.progress());
    EXPECT_EQ(std::stod(row[3]), s.time());
    EXPECT_EQ(std::stod(row[4]), s.plate_displacement());
    EXPECT_EQ(std::stod(row[5]), s.plate_height());
    EXPECT_EQ(std::stod(row[6]), s.plate_force());
    EXPECT_EQ(std::stod(row[7]), s.plate_force_peak());
    EXPECT_EQ(std::stod(row[8]), s.fracture_area());
    EXPECT_EQ(std::stoi(row[9]), s.fragments());
    EXPECT_EQ(std::stod(row[10]), s.kinetic_energy());
    EXPECT_EQ(std::stoi(row[11]), s.sweeps());
    EXPECT_EQ(std::stod(row[12]), s.residual());
    EXPECT_EQ(std::stod(row[13]), s.steps_per_second());
    if (s.has_inertial_number()) {
      EXPECT_EQ(std::stod(row[14]), s.inertial_number());
    } else {
      EXPECT_EQ(row[14], "") << "an undefined inertial number is an empty cell, not 0";
    }
    if (s.has_applied_load()) {
      EXPECT_EQ(std::stod(row[15]), s.applied_load());
    } else {
      EXPECT_EQ(row[15], "") << "an absent applied load is an empty cell, not 0";
    }
    EXPECT_EQ(row[16], s.stop_reason());
  }
  EXPECT_EQ(rows[3][16], "strain");
}

TEST(ClientFormat, ASampleWithoutAPlateHasEmptyCellsNotZeros) {
  v1::GetSeriesResponse series;
  v1::SeriesSample* s = series.add_samples();
  s->set_step(10);
  s->set_phase(v1::PREPARATION);
  s->set_time(0.01);
  s->set_progress(0.0);
  std::ostringstream out;
  write_series(series, OutputFormat::kCsv, out);
  const auto rows = read_csv(out.str());
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1][1], "preparation");
  EXPECT_EQ(rows[1][4], "");  // u_z
  EXPECT_EQ(rows[1][5], "");  // h
  EXPECT_EQ(rows[1][6], "");  // F
}

TEST(ClientFormat, SeriesJsonParsesBackIntoTheMessage) {
  const v1::GetSeriesResponse series = some_series();
  std::ostringstream out;
  write_series(series, OutputFormat::kJson, out);
  EXPECT_TRUE(MessageDifferencer::Equals(parse_json<v1::GetSeriesResponse>(out.str()), series));
}

TEST(ClientFormat, SeriesTableHasAlignedColumnsAndUnits) {
  std::ostringstream out;
  write_series(some_series(), OutputFormat::kTable, out);
  const auto lines = lines_of(out.str());
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_NE(lines[0].find("F [N]"), std::string::npos);
  EXPECT_NE(lines[0].find("A [m^2]"), std::string::npos);
  // Numeric columns are right-aligned: each row's steps/s ends where its header ends (the
  // number 1520.5 on every row); the stop reason, text, is left-aligned under its header.
  const std::size_t speed_end = lines[0].find("steps/s") + std::string("steps/s").size();
  for (std::size_t i = 1; i < lines.size(); ++i)
    EXPECT_EQ(lines[i].find("1520.5") + std::string("1520.5").size(), speed_end) << lines[i];
  EXPECT_EQ(lines[3].find("strain"), lines[0].find("stop")) << lines[3];
  EXPECT_NE(lines[2].find("12345.7"), std::string::npos) << lines[2];
}

TEST(ClientFormat, FragmentsCsvQuotesTextAndReadsBack) {
  const v1::GetFragmentsResponse fragments = some_fragments();
  std::ostringstream out;
  write_fragments(fragments, OutputFormat::kCsv, out);
  const auto rows = read_csv(out.str());
  ASSERT_EQ(rows.size(), 4u);
  ASSERT_EQ(rows[0].size(), 10u);
  EXPECT_EQ(rows[0][7], "diameter_m");
  for (int i = 0; i < 3; ++i) {
    const v1::Fragment& f = fragments.fragments(i);
    const auto& row = rows[static_cast<std::size_t>(i) + 1];
    ASSERT_EQ(row.size(), 10u);
    EXPECT_EQ(std::stoull(row[0]), f.id());
    EXPECT_EQ(std::stoi(row[2]), f.generation());
    EXPECT_EQ(std::stod(row[4]), f.birth_plate_displacement());
    EXPECT_EQ(std::stod(row[5]), f.birth_plate_load());
    EXPECT_EQ(std::stod(row[6]), f.volume());
    EXPECT_EQ(std::stod(row[7]), f.diameter());
    EXPECT_EQ(std::stoll(row[8]), f.death_step());
    EXPECT_EQ(row[9], f.death());
  }
}

TEST(ClientFormat, FragmentsJsonParsesBackIntoTheMessage) {
  const v1::GetFragmentsResponse fragments = some_fragments();
  std::ostringstream out;
  write_fragments(fragments, OutputFormat::kJson, out);
  EXPECT_TRUE(
      MessageDifferencer::Equals(parse_json<v1::GetFragmentsResponse>(out.str()), fragments));
}

TEST(ClientFormat, FragmentsTableLeftAlignsTheDeathColumn) {
  std::ostringstream out;
  write_fragments(some_fragments(), OutputFormat::kTable, out);
  const auto lines = lines_of(out.str());
  ASSERT_EQ(lines.size(), 4u);
  const std::size_t death_column = lines[0].find("death", lines[0].find("death step") + 5);
  ASSERT_NE(death_column, std::string::npos);
  EXPECT_EQ(lines[1].substr(death_column), "split");
  EXPECT_EQ(lines[3].substr(death_column), "removed, \"too small\"");
}

TEST(ClientFormat, DistributionCsvHoldsEveryNumber) {
  const v1::Distribution d = some_distribution();
  std::ostringstream out;
  write_distribution(d, OutputFormat::kCsv, out);
  const auto rows = read_csv(out.str());
  ASSERT_EQ(rows[0], (std::vector<std::string>{"quantity", "x", "value", "sd"}));
  std::vector<double> x, cvf, sd, centres, number_density, volume_density;
  std::map<std::string, std::vector<std::string>> scalars;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    const auto& row = rows[r];
    ASSERT_EQ(row.size(), 4u);
    if (row[0] == "cumulative_volume_fraction") {
      x.push_back(std::stod(row[1]));
      cvf.push_back(std::stod(row[2]));
      sd.push_back(std::stod(row[3]));
    } else if (row[0] == "number_density") {
      centres.push_back(std::stod(row[1]));
      number_density.push_back(std::stod(row[2]));
    } else if (row[0] == "volume_density") {
      volume_density.push_back(std::stod(row[2]));
    } else {
      scalars[row[0]] = row;
    }
  }
  EXPECT_EQ(x, std::vector<double>(d.x().begin(), d.x().end()));
  EXPECT_EQ(cvf, std::vector<double>(d.cumulative_volume_fraction().begin(),
                                     d.cumulative_volume_fraction().end()));
  EXPECT_EQ(sd, std::vector<double>(d.cumulative_volume_fraction_sd().begin(),
                                    d.cumulative_volume_fraction_sd().end()));
  EXPECT_EQ(centres, std::vector<double>(d.bin_centres().begin(), d.bin_centres().end()));
  EXPECT_EQ(number_density,
            std::vector<double>(d.number_density().begin(), d.number_density().end()));
  EXPECT_EQ(volume_density,
            std::vector<double>(d.volume_density().begin(), d.volume_density().end()));
  EXPECT_EQ(std::stod(scalars.at("log_normal_mu")[2]), d.log_normal_mu());
  EXPECT_EQ(std::stod(scalars.at("log_normal_sigma")[2]), d.log_normal_sigma());
  EXPECT_EQ(std::stod(scalars.at("power_law_alpha")[2]), d.power_law_alpha());
  EXPECT_EQ(std::stod(scalars.at("power_law_alpha")[3]), d.power_law_alpha_error());
  EXPECT_EQ(std::stoi(scalars.at("realizations")[2]), d.realizations());
  EXPECT_EQ(std::stoi(scalars.at("fragments")[2]), d.fragments());
}

TEST(ClientFormat, CollapseShowsThePooledGammaAndEveryRealizationsOwn) {
  v1::Collapse c;
  c.set_name("studies/s");
  c.set_realizations(2);
  c.set_gamma(0.8125);
  c.set_gamma_mean(0.8);
  c.set_gamma_sd(0.05);
  c.set_realizations_fitted(1);
  for (double h : {0.03, 0.02}) {
    c.add_targets(h);
    c.add_mean_plate_heights(h - 1e-5);
  }
  v1::RealizationCollapse* fitted = c.add_per_realization();
  fitted->set_job("studies/s/jobs/0");
  fitted->set_heights(2);
  fitted->set_gamma(0.8);
  v1::RealizationCollapse* unfitted = c.add_per_realization();
  unfitted->set_job("studies/s/jobs/1");
  unfitted->set_heights(1);
  c.add_warnings("studies/s/jobs/1 has snapshots at 1 of the heights");
  std::ostringstream csv;
  write_collapse(c, OutputFormat::kCsv, csv);
  const auto rows = read_csv(csv.str());
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"name", "heights", "gamma"}));
  EXPECT_EQ(rows[1], (std::vector<std::string>{"studies/s (pooled)", "2", "0.8125"}));
  EXPECT_EQ(rows[2][0], "studies/s/jobs/0");
  EXPECT_EQ(rows[2][1], "2");
  EXPECT_EQ(std::stod(rows[2][2]), 0.8);
  EXPECT_EQ(rows[3][2], "");  // no gamma of its own
  std::ostringstream table;
  write_collapse(c, OutputFormat::kTable, table);
  const std::string text = table.str();
  EXPECT_NE(text.find("gamma            0.8125"), std::string::npos) << text;
  EXPECT_NE(text.find("0.8 +- 0.05"), std::string::npos) << text;
  EXPECT_NE(text.find("warning: studies/s/jobs/1"), std::string::npos) << text;
  std::ostringstream json;
  write_collapse(c, OutputFormat::kJson, json);
  EXPECT_TRUE(MessageDifferencer::Equals(parse_json<v1::Collapse>(json.str()), c));
}

TEST(ClientFormat, DistributionJsonParsesBackIntoTheMessage) {
  const v1::Distribution d = some_distribution();
  std::ostringstream out;
  write_distribution(d, OutputFormat::kJson, out);
  EXPECT_TRUE(MessageDifferencer::Equals(parse_json<v1::Distribution>(out.str()), d));
}

TEST(ClientFormat, DistributionTableShowsFitsAndBothGrids) {
  std::ostringstream out;
  write_distribution(some_distribution(), OutputFormat::kTable, out);
  const std::string text = out.str();
  EXPECT_NE(text.find("realizations    4"), std::string::npos) << text;
  EXPECT_NE(text.find("alpha 2.25 +- 0.125"), std::string::npos) << text;
  EXPECT_NE(text.find("CVF sd"), std::string::npos) << text;
  EXPECT_NE(text.find("volume density"), std::string::npos) << text;
}

TEST(ClientFormat, StudyJsonHoldsTheStudyAndItsJobs) {
  v1::Study study;
  study.set_name("studies/s");
  study.set_state(v1::RUNNING);
  study.set_job_count(2);
  study.mutable_scene()->set_name("bed, quick");
  v1::ListJobsResponse jobs;
  for (int i = 0; i < 2; ++i) {
    v1::Job* job = jobs.add_jobs();
    job->set_name("studies/s/jobs/" + std::to_string(i));
    job->set_seed(static_cast<std::uint64_t>(7 + i));
    job->set_state(i == 0 ? v1::SUCCEEDED : v1::RUNNING);
  }
  std::ostringstream out;
  write_study(study, jobs, OutputFormat::kJson, out);
  const auto combined = parse_json<google::protobuf::Struct>(out.str());
  std::string study_json;
  ASSERT_TRUE(
      google::protobuf::util::MessageToJsonString(combined.fields().at("study"), &study_json).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(parse_json<v1::Study>(study_json), study));
  const auto& list = combined.fields().at("jobs").list_value();
  ASSERT_EQ(list.values_size(), 2);
  std::string job_json;
  ASSERT_TRUE(google::protobuf::util::MessageToJsonString(list.values(1), &job_json).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(parse_json<v1::Job>(job_json), jobs.jobs(1)));

  std::ostringstream table;
  write_study(study, jobs, OutputFormat::kTable, table);
  EXPECT_NE(table.str().find("studies/s/jobs/1"), std::string::npos);
  EXPECT_NE(table.str().find("RUNNING"), std::string::npos);
}

TEST(ClientFormat, StudiesCsvQuotesSceneNamesWithCommas) {
  v1::ListStudiesResponse studies;
  v1::Study* study = studies.add_studies();
  study->set_name("studies/a");
  study->mutable_scene()->set_name("bed, 20 grains");
  study->set_create_time_unix_ms(1714564800000);  // 2024-05-01T12:00:00Z
  std::ostringstream out;
  write_studies(studies, OutputFormat::kCsv, out);
  const auto rows = read_csv(out.str());
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1].back(), "bed, 20 grains");
  EXPECT_EQ(rows[1][6], "2024-05-01T12:00:00Z");
}

TEST(ClientFormat, OutputFormatNames) {
  EXPECT_EQ(parse_output_format("table"), OutputFormat::kTable);
  EXPECT_EQ(parse_output_format("csv"), OutputFormat::kCsv);
  EXPECT_EQ(parse_output_format("json"), OutputFormat::kJson);
  EXPECT_FALSE(parse_output_format("xml").has_value());
}

// --- watch display -------------------------------------------------------------------------

TEST(ClientWatch, EventLinesNameTheJobAndSiUnits) {
  v1::Event event;
  event.set_sequence(17);
  event.set_job("studies/a/jobs/0");
  event.mutable_sample()->set_plate_force(1520);
  event.mutable_sample()->set_fragments(3);
  const std::string line = event_line(event);
  EXPECT_EQ(line.rfind("17 studies/a/jobs/0 sample ", 0), 0u) << line;
  EXPECT_NE(line.find("force_N=1520"), std::string::npos) << line;
  EXPECT_NE(line.find("fragments=3"), std::string::npos) << line;
  EXPECT_EQ(line.find("applied_load_N="), std::string::npos) << "not under displacement control";
  event.mutable_sample()->set_applied_load(1200.5);
  EXPECT_NE(event_line(event).find("applied_load_N=1200.5"), std::string::npos) << line;
  event.set_state(v1::SUCCEEDED);
  EXPECT_EQ(event_line(event), "17 studies/a/jobs/0 state SUCCEEDED");
}

TEST(ClientWatch, AProgressBarPerJobWithPercentElapsedEtaAndPeakKilonewtons) {
  std::ostringstream err;
  ProgressDisplay display(err, 2, 200);
  v1::Event event;
  event.set_job("studies/a/jobs/0");
  event.set_time_unix_ms(1'000'000);
  event.set_state(v1::RUNNING);
  display.on_event(event);
  event.mutable_sample()->set_phase(v1::LOADING);
  event.mutable_sample()->set_progress(0.25);
  event.mutable_sample()->set_plate_force_peak(12345.6);
  event.mutable_sample()->set_fragments(12);
  event.set_time_unix_ms(1'030'000);  // 30 s after it started running
  display.on_event(event);
  event.set_job("studies/a/jobs/1");
  event.mutable_sample()->set_phase(v1::PREPARATION);
  event.mutable_sample()->set_progress(0.0);
  event.mutable_sample()->set_plate_force_peak(0.0);
  display.on_event(event);
  std::vector<std::string> lines = display.lines();
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0], "[0/2 done]");
  // 25 % after 30 s: 90 s to go, by linear extrapolation.
  EXPECT_EQ(lines[1],
            "0  [####............]  25.0%  0:30 elapsed  ETA 1:30  F 12.35 kN  12 fragments");
  EXPECT_EQ(lines[2].rfind("1  preparing", 0), 0u) << lines[2];
  // Under force control the bar shows the applied F(t), the load the stop compares.
  event.set_job("studies/a/jobs/0");
  event.mutable_sample()->set_phase(v1::LOADING);
  event.mutable_sample()->set_progress(0.25);
  event.mutable_sample()->set_applied_load(9870.0);
  display.on_event(event);
  EXPECT_NE(display.lines()[1].find("F(t) 9.87 kN  12 fragments"), std::string::npos)
      << display.lines()[1];
  event.set_job("studies/a/jobs/1");
  event.clear_sample();
  event.set_state(v1::SUCCEEDED);
  display.on_event(event);
  lines = display.lines();
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], "[1/2 done]");
  EXPECT_NE(err.str().find("studies/a/jobs/1 SUCCEEDED\n"), std::string::npos);
}

TEST(ClientWatch, JsonlIsOneEventPerLineThatParsesBack) {
  v1::Event event;
  event.set_sequence(9);
  event.set_job("studies/a/jobs/0");
  event.mutable_sample()->set_phase(v1::LOADING);
  event.mutable_sample()->set_plate_force(1520);
  const std::string json = event_json(event);
  EXPECT_EQ(json.find('\n'), std::string::npos) << json;
  EXPECT_TRUE(MessageDifferencer::Equals(parse_json<v1::Event>(json), event)) << json;
}

TEST(ClientWatch, EventLinesLeaveOutThePlateWhilePreparing) {
  v1::Event event;
  event.set_job("studies/a/jobs/0");
  event.mutable_sample()->set_phase(v1::PREPARATION);
  const std::string line = event_line(event);
  EXPECT_NE(line.find("phase=PREPARATION"), std::string::npos) << line;
  EXPECT_EQ(line.find("h_m="), std::string::npos) << line;
  EXPECT_EQ(line.find("force_N="), std::string::npos) << line;
}

// --- scene overrides -----------------------------------------------------------------------

constexpr const char* kScene = R"({
  "name": "test",
  "grains": {"count": 1, "radius": 0.025},
  "material": {"grainFriction": 0.3},
  "loading": {"displacementRate": 0.01, "stop": {"strain": 0.5}}
})";

v1::Scene base_scene() {
  v1::Scene scene;
  EXPECT_TRUE(parse_scene_json(kScene, "scene.json", &scene).ok());
  return scene;
}

TEST(ClientSceneOverrides, SetChangesTheFieldNamedByItsJsonPath) {
  v1::Scene scene = base_scene();
  ASSERT_TRUE(apply_override("material.grainFriction=0.55", &scene).ok());
  EXPECT_DOUBLE_EQ(scene.material().grain_friction(), 0.55);
  ASSERT_TRUE(apply_override("material.wall_friction=0.1", &scene).ok());  // proto name too
  EXPECT_DOUBLE_EQ(scene.material().wall_friction(), 0.1);
  ASSERT_TRUE(apply_override("grains.count=200", &scene).ok());
  EXPECT_EQ(scene.grains().count(), 200u);
  ASSERT_TRUE(apply_override("seed=18446744073709551615", &scene).ok());
  EXPECT_EQ(scene.seed(), 18446744073709551615ull);
  ASSERT_TRUE(apply_override("name=bed, sweep a=1", &scene).ok());
  EXPECT_EQ(scene.name(), "bed, sweep a=1");
  ASSERT_TRUE(apply_override("preparation.deposit=false", &scene).ok());
  EXPECT_TRUE(scene.preparation().has_deposit());
  EXPECT_FALSE(scene.preparation().deposit());
  // Everything else is untouched.
  EXPECT_DOUBLE_EQ(scene.grains().radius(), 0.025);
  EXPECT_DOUBLE_EQ(scene.loading().stop().strain(), 0.5);
}

TEST(ClientSceneOverrides, RepeatedNumbersTakeAListAndReplaceTheOldOnes) {
  v1::Scene scene = base_scene();
  ASSERT_TRUE(apply_override("outputs.psdLoads=1000,2000.5", &scene).ok());
  ASSERT_EQ(scene.outputs().psd_loads_size(), 2);
  EXPECT_DOUBLE_EQ(scene.outputs().psd_loads(1), 2000.5);
  ASSERT_TRUE(apply_override("outputs.psdLoads=[3e4]", &scene).ok());
  ASSERT_EQ(scene.outputs().psd_loads_size(), 1);
  EXPECT_DOUBLE_EQ(scene.outputs().psd_loads(0), 3e4);
  ASSERT_TRUE(apply_override("outputs.psdLoads=[]", &scene).ok());
  EXPECT_EQ(scene.outputs().psd_loads_size(), 0);
}

TEST(ClientSceneOverrides, OneofMemberReplacesTheOther) {
  v1::Scene scene = base_scene();
  ASSERT_TRUE(apply_override("loading.forceRate=1200", &scene).ok());
  EXPECT_EQ(scene.loading().mode_case(), v1::Loading::kForceRate);
  EXPECT_DOUBLE_EQ(scene.loading().force_rate(), 1200.0);
}

TEST(ClientSceneOverrides, MessageFieldsTakeJsonAndNullClears) {
  v1::Scene scene = base_scene();
  ASSERT_FALSE(scene.has_fracture());
  ASSERT_TRUE(apply_override("fracture={}", &scene).ok());
  EXPECT_TRUE(scene.has_fracture());
  ASSERT_TRUE(apply_override("fracture={\"weibullModulus\": 5}", &scene).ok());
  EXPECT_DOUBLE_EQ(scene.fracture().weibull_modulus(), 5.0);
  ASSERT_TRUE(apply_override("fracture.beta=2", &scene).ok());
  EXPECT_DOUBLE_EQ(scene.fracture().beta(), 2.0);
  EXPECT_DOUBLE_EQ(scene.fracture().weibull_modulus(), 5.0);
  ASSERT_TRUE(apply_override("fracture=null", &scene).ok());
  EXPECT_FALSE(scene.has_fracture());
  ASSERT_TRUE(
      apply_override("grains.explicitGrains=[{\"xyz\": [0,0,0, 1,0,0, 0,1,0, 0,0,1]}]", &scene)
          .ok());
  ASSERT_EQ(scene.grains().explicit_grains_size(), 1);
  EXPECT_EQ(scene.grains().explicit_grains(0).xyz_size(), 12);
}

void expect_rejected(const std::string& assignment, const std::vector<std::string>& needles) {
  v1::Scene scene = base_scene();
  const grpc::Status status = apply_override(assignment, &scene);
  ASSERT_FALSE(status.ok()) << "accepted: " << assignment;
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  for (const std::string& needle : needles) {
    EXPECT_NE(status.error_message().find(needle), std::string::npos)
        << "message: " << status.error_message() << "\nexpected to contain: " << needle;
  }
}

TEST(ClientSceneOverrides, UnknownPathIsRejectedNamingIt) {
  expect_rejected("material.grainFrction=0.5", {"material.grainFrction", "'grainFrction'",
                                                "crush.v1.Material", "grainFriction"});
  expect_rejected("nosuch.field=1", {"nosuch.field", "'nosuch'", "crush.v1.Scene"});
  expect_rejected("grains.count.value=1", {"grains.count.value", "'grains.count'"});
  expect_rejected("fracture={\"nosuch\": 1}", {"fracture", "nosuch"});
}

TEST(ClientSceneOverrides, ValuesOfTheWrongTypeAreRejectedNamingThePath) {
  expect_rejected("grains.count=-1", {"grains.count", "'-1'", "non-negative"});
  expect_rejected("grains.count=2.5", {"grains.count", "integer"});
  expect_rejected("material.density=heavy", {"material.density", "number"});
  expect_rejected("material.density=inf", {"material.density", "finite"});
  expect_rejected("preparation.deposit=yes", {"preparation.deposit", "true or false"});
  expect_rejected("outputs.psdLoads=1,x", {"outputs.psdLoads", "'1,x'"});
  expect_rejected("material.density", {"FIELD=VALUE", "'material.density'"});
  expect_rejected("=1", {"FIELD=VALUE"});
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("crush_client_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) const {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  std::filesystem::path dir_;
};

using ClientSceneFile = TempDir;

TEST_F(ClientSceneFile, LoadsTheFileAndAppliesOverridesInOrder) {
  const std::string path = write("scene.json", kScene);
  v1::Scene scene;
  ASSERT_TRUE(
      load_scene(path, {"material.grainFriction=0.4", "material.grainFriction=0.45"}, &scene).ok());
  EXPECT_DOUBLE_EQ(scene.material().grain_friction(), 0.45);
  EXPECT_EQ(scene.name(), "test");
}

TEST_F(ClientSceneFile, UnknownFieldsInTheFileAreRejected) {
  const std::string path = write("bad.json", R"({"grains": {"cuont": 3}})");
  v1::Scene scene;
  const grpc::Status status = load_scene(path, {}, &scene);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find(path), std::string::npos) << status.error_message();
  EXPECT_NE(status.error_message().find("cuont"), std::string::npos) << status.error_message();
}

TEST_F(ClientSceneFile, SceneFilesAreReadAsStrictlyAsTheEngineReadsThem) {
  // Issue 11: `crush submit` parsed scene files with protobuf's lenient JSON parser, so a file
  // crushd run refuses was submitted, meaning whichever duplicate key won.
  struct Case {
    const char* json;
    const char* expected;
  };
  for (const Case& c : {Case{R"({"grains": {"count": 3,}})", "grains: trailing comma before '}'"},
                        Case{R"({"grains": {'count': 3}})", "grains: single quotes are not JSON"},
                        Case{R"({"grains": {"count": 3, "count": 4}})",
                             "grains.count: duplicate key"},
                        Case{R"({"grains": {"count": "many"}})", "grains.count: "}}) {
    const std::string path = write("strict.json", c.json);
    v1::Scene scene;
    const grpc::Status status = load_scene(path, {}, &scene);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.json;
    EXPECT_NE(status.error_message().find(path + ": " + c.expected), std::string::npos)
        << c.json << " -> " << status.error_message();
  }
}

TEST_F(ClientSceneFile, AMissingFileIsAnInvalidArgument) {
  v1::Scene scene;
  const grpc::Status status = load_scene((dir_ / "missing.json").string(), {}, &scene);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("missing.json"), std::string::npos);
}

TEST(ClientSweep, ParsesFieldAndValues) {
  v1::Sweep sweep;
  ASSERT_TRUE(parse_sweep("material.grainFriction=0.2,0.4,0.6", &sweep).ok());
  EXPECT_EQ(sweep.field(), "material.grainFriction");
  ASSERT_EQ(sweep.values_size(), 3);
  EXPECT_DOUBLE_EQ(sweep.values(2), 0.6);
  EXPECT_FALSE(parse_sweep("material.grainFriction", &sweep).ok());
  EXPECT_FALSE(parse_sweep("material.grainFriction=0.2,,0.4", &sweep).ok());
  EXPECT_FALSE(parse_sweep("=1,2", &sweep).ok());
}

// --- exit codes ----------------------------------------------------------------------------

TEST(ClientExitCode, EachStatusCodeMapsToTheDocumentedExitCode) {
  using grpc::StatusCode;
  const std::vector<std::pair<StatusCode, int>> expected = {
      {StatusCode::OK, 0},
      {StatusCode::INVALID_ARGUMENT, 2},
      {StatusCode::NOT_FOUND, 4},
      {StatusCode::UNAVAILABLE, 5},
      {StatusCode::DEADLINE_EXCEEDED, 5},
      {StatusCode::CANCELLED, 6},
      {StatusCode::UNKNOWN, 6},
      {StatusCode::ALREADY_EXISTS, 6},
      {StatusCode::PERMISSION_DENIED, 6},
      {StatusCode::UNAUTHENTICATED, 6},
      {StatusCode::RESOURCE_EXHAUSTED, 6},
      {StatusCode::FAILED_PRECONDITION, 6},
      {StatusCode::ABORTED, 6},
      {StatusCode::OUT_OF_RANGE, 6},
      {StatusCode::UNIMPLEMENTED, 6},
      {StatusCode::INTERNAL, 6},
      {StatusCode::DATA_LOSS, 6},
  };
  for (const auto& [code, exit_code] : expected)
    EXPECT_EQ(exit_code_for(code), exit_code) << status_code_name(code);
}

TEST(ClientExitCode, ReportPrintsTheServerMessageVerbatimOnOneLine) {
  std::ostringstream err;
  EXPECT_EQ(report({grpc::StatusCode::INVALID_ARGUMENT,
                    "scene.material.grainFriction: 3 is outside [0, 2]"},
                   err),
            2);
  EXPECT_EQ(err.str(), "crush: scene.material.grainFriction: 3 is outside [0, 2]\n");
  err.str("");
  EXPECT_EQ(report({grpc::StatusCode::PERMISSION_DENIED, ""}, err), 6);
  EXPECT_EQ(err.str(), "crush: PERMISSION_DENIED\n");
  err.str("");
  EXPECT_EQ(report(grpc::Status::OK, err), 0);
  EXPECT_EQ(err.str(), "");
}

// --- connection settings -------------------------------------------------------------------

TEST(ClientConnection, FlagsWinOverTheEnvironmentWhichWinsOverDefaults) {
  GlobalFlags flags;
  Environment environment;
  ConnectionSettings settings = resolve_connection(flags, environment);
  EXPECT_EQ(settings.server, "127.0.0.1:50051");
  EXPECT_EQ(settings.token, "");
  EXPECT_EQ(settings.timeout, std::chrono::milliseconds(30000));

  environment.server = "crushd.lab:7000";
  environment.token = "env-token";
  settings = resolve_connection(flags, environment);
  EXPECT_EQ(settings.server, "crushd.lab:7000");
  EXPECT_EQ(settings.token, "env-token");

  flags.server = "10.0.0.2:50051";
  flags.token = "flag-token";
  flags.timeout_seconds = 2.5;
  settings = resolve_connection(flags, environment);
  EXPECT_EQ(settings.server, "10.0.0.2:50051");
  EXPECT_EQ(settings.token, "flag-token");
  EXPECT_EQ(settings.timeout, std::chrono::milliseconds(2500));

  flags.token = "";  // an explicit empty token sends none, whatever the environment says
  EXPECT_EQ(resolve_connection(flags, environment).token, "");
}

TEST(ClientConnection, EmptyEnvironmentVariablesCountAsUnset) {
  ::setenv("CRUSH_SERVER", "", 1);
  ::setenv("CRUSH_TOKEN", "secret", 1);
  Environment environment = Environment::from_process();
  EXPECT_FALSE(environment.server.has_value());
  EXPECT_EQ(environment.token, "secret");
  EXPECT_EQ(resolve_connection({}, environment).server, "127.0.0.1:50051");
  ::setenv("CRUSH_SERVER", "host:1", 1);
  EXPECT_EQ(Environment::from_process().server, "host:1");
  ::unsetenv("CRUSH_SERVER");
  ::unsetenv("CRUSH_TOKEN");
  EXPECT_FALSE(Environment::from_process().token.has_value());
}

// Issue 11, observed 5: CRUSH_TOKEN=$'mytok\r\n' made gRPC abort (SIGABRT) and print the bytes.
TEST(ClientConnection, ATokenIsTrimmedAndOneWithControlBytesIsRefusedWithoutShowingIt) {
  Environment environment;
  environment.token = "mytok\r\n";
  EXPECT_EQ(resolve_connection({}, environment).token, "mytok");
  GlobalFlags flags;
  flags.token = "  flagtok\n";
  EXPECT_EQ(resolve_connection(flags, environment).token, "flagtok");
  ConnectionSettings settings;
  settings.token = "my\x01tok";
  std::shared_ptr<grpc::Channel> channel;
  const grpc::Status status = make_channel(settings, &channel);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("token"), std::string::npos);
  EXPECT_EQ(status.error_message().find("my"), std::string::npos) << status.error_message();
}

TEST(ClientConnection, AnUnreadableCertificateIsAnInvalidArgument) {
  ConnectionSettings settings;
  settings.tls_ca_path = "/nonexistent/ca.pem";
  std::shared_ptr<grpc::Channel> channel;
  const grpc::Status status = make_channel(settings, &channel);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("/nonexistent/ca.pem"), std::string::npos);
}

// --- names ---------------------------------------------------------------------------------

TEST(ClientNames, StudyAndJobNamesAreRecognised) {
  EXPECT_EQ(classify_name("studies/a"), NameKind::kStudy);
  EXPECT_EQ(classify_name("studies/a/jobs/0"), NameKind::kJob);
  EXPECT_EQ(classify_name("studies/"), NameKind::kInvalid);
  EXPECT_EQ(classify_name("studies/a/jobs/"), NameKind::kInvalid);
  EXPECT_EQ(classify_name("studies/a/runs/0"), NameKind::kInvalid);
  EXPECT_EQ(classify_name("studies/a/jobs/0/x"), NameKind::kInvalid);
  EXPECT_EQ(classify_name("jobs/0"), NameKind::kInvalid);
  EXPECT_EQ(expand_name("a"), "studies/a");
  EXPECT_EQ(expand_name("studies/a/jobs/1"), "studies/a/jobs/1");
  EXPECT_EQ(study_of("studies/a/jobs/1"), "studies/a");
}

TEST(ClientPlot, FilesSitNextToThePng) {
  const PlotFiles files = PlotFiles::for_png("out/force.png");
  EXPECT_EQ(files.data, "out/force.csv");
  EXPECT_EQ(files.script, "out/force.gp");
  EXPECT_EQ(PlotFiles::for_png("plot").data, "plot.csv");
  const std::string script = series_plot_script(files, "it's a job", {}, ForceCurve::kAppliedLoad);
  EXPECT_NE(script.find("set output 'out/force.png'"), std::string::npos) << script;
  EXPECT_NE(script.find("'it''s a job'"), std::string::npos) << script;
}

// The force curve is read from the column its header names: the applied F(t) under force
// control, the contact-force peak otherwise; u_z and A from theirs.
TEST(ClientPlot, TheForceCurveIsTheAppliedLoadUnderForceControlAndThePeakOtherwise) {
  const PlotFiles files = PlotFiles::for_png("out/force.png");
  std::vector<std::string> columns;
  for (const Table::Column& c : series_table(some_series(), true).columns)
    columns.push_back(c.csv_header);
  const auto at = [&](const std::string& header) {
    return "$" + std::to_string(std::find(columns.begin(), columns.end(), header) -
                                columns.begin() + 1);
  };
  const std::string applied = series_plot_script(files, "f", columns, ForceCurve::kAppliedLoad);
  const std::string peak = series_plot_script(files, "f", columns, ForceCurve::kPeakContactForce);
  EXPECT_NE(applied.find("(" + at("u_z_m") + "*100):(" + at("applied_load_N") + "/1000)"),
            std::string::npos) << applied;
  EXPECT_NE(peak.find("(" + at("u_z_m") + "*100):(" + at("force_peak_N") + "/1000)"),
            std::string::npos) << peak;
  for (const std::string& script : {applied, peak})
    EXPECT_NE(script.find("(" + at("fracture_area_m2") + "*1e4) axes x1y2"), std::string::npos)
        << script;
}

// The bed's picture of a PSD: the positive bins on log-log axes and the fitted power law, drawn
// through the bins of its own range (the fit gives alpha only): where the density is exactly
// a x^-alpha there, the line is that law.
TEST(ClientPlot, TheDensityPictureDrawsTheFittedPowerLawThroughItsOwnRange) {
  crush::v1::Distribution distribution;
  distribution.set_power_law_alpha(2.45);
  distribution.set_power_law_alpha_error(0.05);
  distribution.set_power_law_x_min(0.2);
  distribution.set_power_law_meaningful(true);
  distribution.set_fragments(1234);
  for (const double x : {0.05, 0.1, 0.3, 0.6, 0.9}) {
    distribution.add_bin_centres(x);
    // Below the tail the density is off the law; it must not move the line.
    distribution.add_number_density(x < 0.2 ? 1e6 : 7.0 * std::pow(x, -2.45));
  }
  EXPECT_NEAR(power_law_amplitude(distribution), 7.0, 1e-9);
  const PlotFiles files = PlotFiles::for_png("out/psd.png");
  const std::string script = density_plot_script(files, "bed", distribution);
  EXPECT_NE(script.find("set logscale xy"), std::string::npos) << script;
  EXPECT_NE(script.find("[0.2:1] " + format_number(power_law_amplitude(distribution), true) +
                        " * x**(-2.45)"),
            std::string::npos)
      << script;
  EXPECT_NE(script.find("alpha 2.45 +- 0.05"), std::string::npos) << script;
  EXPECT_EQ(script.find("not meaningful"), std::string::npos) << script;

  // Without a fit (or without a positive bin in its range) there is no line, and no claim.
  distribution.set_power_law_x_min(0.0);
  EXPECT_EQ(power_law_amplitude(distribution), 0.0);
  EXPECT_EQ(density_plot_script(files, "bed", distribution).find("x**"), std::string::npos);
  distribution.set_power_law_x_min(0.95);
  EXPECT_EQ(power_law_amplitude(distribution), 0.0);
}

// --- the command line without a server -----------------------------------------------------

struct CliRun {
  int exit_code;
  std::string out;
  std::string err;
};

CliRun run(std::vector<std::string> args) {
  args.insert(args.begin(), "crush");
  std::vector<char*> argv;
  for (std::string& arg : args)
    argv.push_back(arg.data());
  std::ostringstream out, err;
  const int code = run_cli(static_cast<int>(argv.size()), argv.data(), out, err);
  return {code, out.str(), err.str()};
}

TEST(ClientCli, HelpListsTheExitCodes) {
  const CliRun result = run({"--help"});
  EXPECT_EQ(result.exit_code, 0);
  EXPECT_NE(result.out.find("Exit codes"), std::string::npos) << result.out;
  EXPECT_NE(result.out.find("CRUSH_SERVER"), std::string::npos);
}

TEST(ClientCli, VersionAndEveryDefaultAreInTheHelp) {
  const CliRun version = run({"--version"});
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_NE(version.out.find("crush " CRUSH_TEST_VERSION), std::string::npos) << version.out;
  const CliRun help = run({"list", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("=table"), std::string::npos) << help.out;  // --format's default
  const CliRun top = run({"--help"});
  EXPECT_NE(top.out.find("=30"), std::string::npos)
      << top.out;  // --timeout: kDefaultTimeoutSeconds
}

TEST(ClientFormat, DistributionTableNamesEachSnapshotAndFlagsFitsFromFewFragments) {
  v1::Distribution d = some_distribution();
  v1::SnapshotUsed* used = d.add_snapshots();
  used->set_job("studies/s/jobs/3");
  used->set_trigger("load");
  used->set_target(20000);
  used->set_plate_height(0.0391);
  used->set_plate_force(85400);
  used->set_step(777);
  used->set_fragments(9);
  used->add_same_step_targets(30000);
  d.set_power_law_fragments(3);
  d.set_power_law_meaningful(false);
  d.set_log_normal_fragments(321);
  d.set_log_normal_meaningful(true);
  d.add_warnings("power-law tail: 3 fragments");
  std::ostringstream out;
  write_distribution(d, OutputFormat::kTable, out);
  const std::string text = out.str();
  const std::string row = text.substr(text.find("studies/s/jobs/3"));
  for (const char* cell : {"0.0391", "85400", "777", "F 30000 N"})
    EXPECT_NE(row.substr(0, row.find('\n')).find(cell), std::string::npos) << cell << "\n" << text;
  const std::string tail = text.substr(text.find("power-law tail"));
  EXPECT_NE(tail.substr(0, tail.find('\n')).find("3 fragments"), std::string::npos) << text;
  EXPECT_NE(tail.substr(0, tail.find('\n')).find("NOT MEANINGFUL"), std::string::npos) << text;
  const std::string log_normal = text.substr(text.find("log-normal fit"));
  EXPECT_EQ(log_normal.substr(0, log_normal.find('\n')).find("NOT MEANINGFUL"), std::string::npos);
  EXPECT_NE(text.find("warning: power-law tail: 3 fragments"), std::string::npos) << text;
}

TEST(ClientCli, UsageErrorsExitWithTwoOnOneLine) {
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {},
           {"submit"},
           {"nosuch"},
           {"series", "studies/a"},
           {"psd", "studies/a"},
           {"psd", "studies/a", "--height", "0.1", "--load", "10"},
           {"cancel", "studies/a/jobs/0"},
           {"list", "--state", "DONE"},
           {"show", "studies/a", "--format", "xml"},
           {"submit", "/nonexistent/scene.json"},
       }) {
    const CliRun result = run(args);
    std::string joined;
    for (const std::string& arg : args)
      joined += arg + " ";
    EXPECT_EQ(result.exit_code, 2) << joined << "\n" << result.err;
    EXPECT_EQ(result.err.rfind("crush: ", 0), 0u) << joined << "\n" << result.err;
    EXPECT_EQ(lines_of(result.err).size(), 1u) << joined << "\n" << result.err;
  }
}

TEST(ClientCli, NoServerListeningIsUnavailable) {
  const CliRun result = run({"list", "--server", "127.0.0.1:1", "--timeout", "5"});
  EXPECT_EQ(result.exit_code, 5) << result.err;
  EXPECT_EQ(result.err.rfind("crush: ", 0), 0u) << result.err;
}

TEST(ClientCli, WatchGivesUpAfterTheBoundedReconnections) {
  std::shared_ptr<grpc::Channel> channel;
  ConnectionSettings settings;
  settings.server = "127.0.0.1:1";
  ASSERT_TRUE(make_channel(settings, &channel).ok());
  Client client(channel, {});
  WatchSettings watch_settings;
  watch_settings.max_reconnects = 2;
  watch_settings.first_backoff = std::chrono::milliseconds(1);
  int events = 0;
  const grpc::Status status =
      client.watch("studies/a", watch_settings, [&](const v1::Event&) { ++events; });
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(events, 0);
}

TEST(ClientCli, ASceneMayFollowTheOverrides) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("crush_cli_scene_" + std::to_string(::getpid())))
          .string();
  std::ofstream(path) << kScene;
  const CliRun result = run({"submit", "--set", "material.nosuch=1", path});
  std::filesystem::remove(path);
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_EQ(result.err,
            "crush: --set material.nosuch: unknown field 'nosuch' in crush.v1.Material "
            "(fields: density, grainFriction, wallFriction)\n");
}

TEST(ClientCli, AnUnknownCommandIsNamed) {
  const CliRun result = run({"nosuch"});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_EQ(result.err, "crush: unknown command 'nosuch' (see crush --help)\n");
}

// --- against an in-process fake of the service ---------------------------------------------

// Pages of three, a study whose event stream breaks once with UNAVAILABLE, and a record of the
// authorization metadata and after_sequence values received.
class FakeCrushService final : public v1::CrushService::Service {
 public:
  static constexpr int kEventCount = 6;
  static constexpr int kBreakAfter = 2;  // the first stream fails after this many events

  v1::JobState final_state = v1::SUCCEEDED;
  int final_jobs_failed = 0;

  grpc::Status CreateStudy(grpc::ServerContext* context, const v1::CreateStudyRequest* request,
                           v1::Study* study) override {
    record(context);
    std::lock_guard lock(mutex_);
    last_create_ = *request;
    study->set_name("studies/fake");
    study->set_state(v1::QUEUED);
    study->set_job_count(2);
    return grpc::Status::OK;
  }

  grpc::Status GetStudy(grpc::ServerContext* context, const v1::GetStudyRequest* request,
                        v1::Study* study) override {
    record(context);
    if (request->name() != "studies/fake")
      return {grpc::StatusCode::NOT_FOUND, "study " + request->name() + " not found"};
    std::lock_guard lock(mutex_);
    study->set_name("studies/fake");
    study->set_job_count(2);
    study->set_state(stream_finished_ ? final_state : v1::RUNNING);
    study->set_jobs_failed(stream_finished_ ? final_jobs_failed : 0);
    return grpc::Status::OK;
  }

  grpc::Status ListStudies(grpc::ServerContext* context, const v1::ListStudiesRequest* request,
                           v1::ListStudiesResponse* response) override {
    record(context);
    const int page = request->page_token().empty() ? 0 : std::stoi(request->page_token());
    for (int i = 0; i < 3 && 3 * page + i < 7; ++i)
      response->add_studies()->set_name("studies/s" + std::to_string(3 * page + i));
    if (3 * (page + 1) < 7)
      response->set_next_page_token(std::to_string(page + 1));
    return grpc::Status::OK;
  }

  grpc::Status GetSeries(grpc::ServerContext* context, const v1::GetSeriesRequest* request,
                         v1::GetSeriesResponse* response) override {
    record(context);
    const int page = request->page_token().empty() ? 0 : std::stoi(request->page_token());
    for (int i = 0; i < 3 && 3 * page + i < 5; ++i) {
      v1::SeriesSample* sample = response->add_samples();
      sample->set_step(3 * page + i);
      sample->set_phase(v1::LOADING);  // loading: the plate's u_z, h and F are present
      sample->set_plate_displacement(1e-4 * (3 * page + i));
      sample->set_plate_force(1000.5 * (3 * page + i));
      sample->set_plate_force_peak(1100.5 * (3 * page + i));
    }
    if (3 * (page + 1) < 5)
      response->set_next_page_token(std::to_string(page + 1));
    return grpc::Status::OK;
  }

  grpc::Status GetDistribution(grpc::ServerContext* context,
                               const v1::GetDistributionRequest* request,
                               v1::Distribution* distribution) override {
    record(context);
    if (request->at_case() != v1::GetDistributionRequest::kPlateLoad)
      return {grpc::StatusCode::INVALID_ARGUMENT, "fake: only by load"};
    *distribution = some_distribution();
    return grpc::Status::OK;
  }

  grpc::Status WatchStudy(grpc::ServerContext* context, const v1::WatchStudyRequest* request,
                          grpc::ServerWriter<v1::Event>* writer) override {
    record(context);
    bool first_call = false;
    {
      std::lock_guard lock(mutex_);
      first_call = watch_after_.empty();
      watch_after_.push_back(request->after_sequence());
    }
    // A resumed stream repeats the last event once: the client must not show it twice.
    std::int64_t sequence = first_call ? 1 : std::max<std::int64_t>(1, request->after_sequence());
    for (; sequence <= kEventCount; ++sequence) {
      if (first_call && sequence > kBreakAfter)
        return {grpc::StatusCode::UNAVAILABLE, "connection reset"};
      v1::Event event;
      event.set_sequence(sequence);
      event.set_job("studies/fake/jobs/" + std::to_string(sequence % 2));
      if (sequence > kEventCount - 2)
        event.set_state(final_state);
      else
        event.mutable_sample()->set_plate_force(100.0 * static_cast<double>(sequence));
      writer->Write(event);
    }
    std::lock_guard lock(mutex_);
    stream_finished_ = true;
    return grpc::Status::OK;
  }

  std::vector<std::string> authorizations() {
    std::lock_guard lock(mutex_);
    return authorizations_;
  }
  std::vector<std::int64_t> watch_after() {
    std::lock_guard lock(mutex_);
    return watch_after_;
  }
  v1::CreateStudyRequest last_create() {
    std::lock_guard lock(mutex_);
    return last_create_;
  }

 private:
  void record(grpc::ServerContext* context) {
    const auto& metadata = context->client_metadata();
    const auto found = metadata.find("authorization");
    std::lock_guard lock(mutex_);
    authorizations_.push_back(found == metadata.end()
                                  ? std::string()
                                  : std::string(found->second.data(), found->second.size()));
  }

  std::mutex mutex_;
  std::vector<std::string> authorizations_;
  std::vector<std::int64_t> watch_after_;
  v1::CreateStudyRequest last_create_;
  bool stream_finished_ = false;
};

class ClientAgainstFake : public TempDir {
 protected:
  void SetUp() override {
    TempDir::SetUp();
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    ASSERT_GT(port_, 0);
  }
  void TearDown() override {
    server_->Shutdown();
    TempDir::TearDown();
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  CliRun run_here(std::vector<std::string> args) {
    args.insert(args.end(), {"--server", address(), "--token", "t0k"});
    return run(std::move(args));
  }

  FakeCrushService service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

TEST_F(ClientAgainstFake, SubmitSendsTheSceneWithOverridesAndPrintsTheStudyName) {
  const std::string path = write("scene.json", kScene);
  const CliRun result = run_here({"submit", path, "--set", "material.grainFriction=0.6",
                                  "--realizations", "4", "--seed", "9", "--request-id", "r1"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(result.out, "studies/fake\n");
  const v1::CreateStudyRequest request = service_.last_create();
  EXPECT_DOUBLE_EQ(request.scene().material().grain_friction(), 0.6);
  EXPECT_EQ(request.scene().seed(), 9u);
  EXPECT_EQ(request.realizations(), 4);
  EXPECT_EQ(request.request_id(), "r1");
  EXPECT_EQ(service_.authorizations(), std::vector<std::string>{"Bearer t0k"});
}

TEST_F(ClientAgainstFake, ListFollowsThePageTokens) {
  const CliRun result = run_here({"list", "--format", "csv"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  const auto rows = read_csv(result.out);
  ASSERT_EQ(rows.size(), 8u);  // header + 7 studies over 3 pages
  EXPECT_EQ(rows[7][0], "studies/s6");
  EXPECT_EQ(service_.authorizations().size(), 3u);
}

TEST_F(ClientAgainstFake, SeriesJoinsThePagesIntoOneResponse) {
  const CliRun result = run_here({"series", "studies/fake/jobs/0", "--format", "json"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  const auto series = parse_json<v1::GetSeriesResponse>(result.out);
  ASSERT_EQ(series.samples_size(), 5);
  EXPECT_EQ(series.samples(4).step(), 4);
  EXPECT_DOUBLE_EQ(series.samples(4).plate_force(), 4002.0);
  EXPECT_TRUE(series.next_page_token().empty());
}

bool have_gnuplot() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

TEST_F(ClientAgainstFake, PlotWritesTheDataScriptAndPng) {
  if (!have_gnuplot())
    GTEST_SKIP() << "gnuplot not installed";
  const std::string series_png = (dir_ / "series.png").string();
  CliRun result = run_here({"plot", "studies/fake/jobs/0", "--out", series_png});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  EXPECT_GT(std::filesystem::file_size(series_png), 1000u);
  EXPECT_TRUE(std::filesystem::exists(dir_ / "series.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir_ / "series.gp"));

  const std::string psd_png = (dir_ / "psd.png").string();
  result = run_here({"plot", "studies/fake", "--load", "1000", "--out", psd_png});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  EXPECT_GT(std::filesystem::file_size(psd_png), 1000u);

  result = run_here({"plot", "studies/fake", "--height", "0.01", "--out", psd_png});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_EQ(result.err, "crush: fake: only by load\n");

  const std::string density_png = (dir_ / "density.png").string();
  result = run_here({"plot", "studies/fake", "--load", "1000", "--density", "--out", density_png});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  EXPECT_GT(std::filesystem::file_size(density_png), 1000u);
  std::ifstream density_csv(dir_ / "density.csv");
  std::string header;
  std::getline(density_csv, header);
  EXPECT_EQ(header, "d_over_dmax,number_density");

  result = run_here({"plot", "studies/fake/jobs/0", "--density", "--out", density_png});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("--density needs --height M or --load N"), std::string::npos)
      << result.err;
}

TEST_F(ClientAgainstFake, NotFoundExitsWithFourAndTheServerMessage) {
  const CliRun result = run_here({"watch", "studies/nosuch"});
  EXPECT_EQ(result.exit_code, 4);
  EXPECT_EQ(result.err, "crush: study studies/nosuch not found\n");
}

TEST_F(ClientAgainstFake, WatchResumesAfterABrokenStreamWithoutRepeatingEvents) {
  const CliRun result = run_here({"watch", "studies/fake"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  const auto lines = lines_of(result.out);
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(FakeCrushService::kEventCount)) << result.out;
  for (int i = 0; i < FakeCrushService::kEventCount; ++i)
    EXPECT_EQ(lines[static_cast<std::size_t>(i)].rfind(std::to_string(i + 1) + " ", 0), 0u);
  EXPECT_EQ(service_.watch_after(), (std::vector<std::int64_t>{0, FakeCrushService::kBreakAfter}));
}

TEST_F(ClientAgainstFake, WatchExitCodeFollowsTheFinalState) {
  service_.final_state = v1::FAILED;
  service_.final_jobs_failed = 1;
  CliRun result = run_here({"watch", "fake", "--after", "2"});  // a bare id is studies/fake
  EXPECT_EQ(result.exit_code, 1) << result.err;
  EXPECT_NE(result.err.find("crush: studies/fake FAILED"), std::string::npos) << result.err;

  service_.final_state = v1::CANCELLED;
  service_.final_jobs_failed = 0;
  result = run_here({"watch", "studies/fake", "--after", "4"});
  EXPECT_EQ(result.exit_code, 3) << result.err;
}

}  // namespace
}  // namespace crush::client

// What the service suites share: the scenes they submit (protobuf JSON of crush.v1.Scene) and
// a self-signed certificate for the TLS tests.
#pragma once

#include <cstdlib>
#include <string>

namespace crush::test_scenes {

// A single grain crushed fast: well under a second of wall clock per job.
constexpr const char* kFastScene = R"({
  "grains": {"count": 1, "radius": 0.025},
  "fracture": {"minDiameter": 0.002},
  "container": {"cylinderRadius": 0.125},
  "preparation": {"deposit": false, "kineticEnergyThreshold": 1e-7, "maxTime": 0.05},
  "loading": {"displacementRate": 0.03, "stop": {"strain": 0.35}},
  "outputs": {"seriesInterval": 0.005, "psdHeights": [0.036, 0.032, 0.029]}
})";

// A 20-grain bed that runs for many seconds: for cancelling, killing mid-run and watching a
// running job.
constexpr const char* kSlowScene = R"({
  "grains": {"count": 20, "radius": 0.025},
  "material": {"grainFriction": 0.4},
  "fracture": {"generationLimit": 10, "minDiameter": 0.002},
  "container": {"cylinderRadius": 0.1},
  "preparation": {"deposit": true, "kineticEnergyThreshold": 1e-3, "maxTime": 2.0},
  "loading": {"forceRate": 20000, "plateMass": 1, "stop": {"load": 40000}},
  "outputs": {"seriesInterval": 0.01, "psdLoads": [20000, 40000]}
})";
// kSlowScene with a force ramp 40 times slower: its loading lasts 80 s of simulated time, so
// no job of it ends by itself while a test looks at it running, however the machine is shared.
constexpr const char* kLongLoadingScene = R"({
  "grains": {"count": 20, "radius": 0.025},
  "material": {"grainFriction": 0.4},
  "fracture": {"generationLimit": 10, "minDiameter": 0.002},
  "container": {"cylinderRadius": 0.1},
  "preparation": {"deposit": true, "kineticEnergyThreshold": 1e-3, "maxTime": 2.0},
  "loading": {"forceRate": 500, "plateMass": 1, "stop": {"load": 40000}},
  "outputs": {"seriesInterval": 0.01, "psdLoads": [20000, 40000]}
})";

// A 12-grain bed at seed 5: seconds of running with several checkpoints, for killing a server
// or a worker mid-job and comparing the resumed result with an uninterrupted run (about 34 000
// steps, 4 s in a release build). The load is the applied F(t): the bed first breaks near
// 6.4 kN and cascades for minutes just after, so it stops at 6 kN. (It used to stop at
// "30 kN", which the plate's landing spike after the first break reached.)
constexpr const char* kBedScene = R"({
  "seed": 5,
  "grains": {"count": 12, "radius": 0.025},
  "material": {"grainFriction": 0.4},
  "fracture": {"generationLimit": 10, "minDiameter": 0.002},
  "container": {"cylinderRadius": 0.08},
  "preparation": {"deposit": true, "kineticEnergyThreshold": 1e-3, "maxTime": 1.0},
  "loading": {"forceRate": 5000, "plateMass": 1, "stop": {"load": 6000}},
  "outputs": {"seriesInterval": 0.01, "psdLoads": [3000, 6000]}
})";

// Writes a self-signed certificate for localhost and 127.0.0.1 and its key (PEM), made with
// Debian's openssl. False if openssl failed.
inline bool make_self_signed_certificate(const std::string& certificate_file,
                                         const std::string& key_file) {
  const std::string command =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
      key_file + " -out " + certificate_file + " >/dev/null 2>&1";
  return std::system(command.c_str()) == 0;
}

}  // namespace crush::test_scenes

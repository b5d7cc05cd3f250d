// Simulation::checkpoint and Simulation::restore: the run's complete state as bytes, in one
// versioned layout walked by one field list per struct (simulation.h says what a checkpoint
// holds and guarantees).
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "crush/common/archive.h"
#include "crush/scene/simulation.h"

namespace crush::scene {
namespace {

// 2: sweep-cap step count; 3: a Progress is written field by field, with its inertial number
// and stop reason; 4: with its applied load. Version 2 and 3 checkpoints are still restored (a
// job interrupted by an older crushd resumes; their samples have no applied load).
constexpr std::uint32_t kCheckpointVersion = 4;
constexpr std::uint64_t kSeriesLimit = 100'000'000;
constexpr std::uint64_t kSnapshotLimit = 1'000'000;

// A Progress as checkpoint version 2 stored it: the struct's bytes. Never change this layout.
struct ProgressV2 {
  std::int64_t step;
  Phase phase;
  double time, plate_displacement, plate_height, plate_force, plate_force_peak, fracture_area;
  int fragments, fragments_ever;
  double kinetic_energy;
  int contacts, sweeps;
  double residual, steps_per_second;
};

Progress from_version_2(const ProgressV2& old) {
  Progress p;  // no inertial number (NaN), no stop reason: version 2 did not record them
  p.step = old.step;
  p.phase = old.phase;
  p.time = old.time;
  p.plate_displacement = old.plate_displacement;
  p.plate_height = old.plate_height;
  p.plate_force = old.plate_force;
  p.plate_force_peak = old.plate_force_peak;
  p.fracture_area = old.fracture_area;
  p.fragments = old.fragments;
  p.fragments_ever = old.fragments_ever;
  p.kinetic_energy = old.kinetic_energy;
  p.contacts = old.contacts;
  p.sweeps = old.sweeps;
  p.residual = old.residual;
  p.steps_per_second = old.steps_per_second;
  return p;
}

// The fields of a Progress in their checkpoint order (version 3; 4 adds the applied load).
template <typename Archive, typename P>
void progress_fields(Archive& ar, P& p) {
  if constexpr (Archive::kLoading) {
    if (ar.version() == 2) {
      ProgressV2 old{};
      ar(old);
      p = from_version_2(old);
      return;
    }
  }
  ar(p.step);
  ar(p.phase);
  ar(p.time);
  ar(p.plate_displacement);
  ar(p.plate_height);
  ar(p.plate_force);
  ar(p.plate_force_peak);
  ar(p.fracture_area);
  ar(p.kinetic_energy);
  ar(p.residual);
  ar(p.steps_per_second);
  ar(p.inertial_number);
  bool has_applied_load = true;  // NaN on a sample restored from version 3
  if constexpr (Archive::kLoading)
    has_applied_load = ar.version() == 0 || ar.version() >= 4;  // 0: the current layout
  if (has_applied_load)
    ar(p.applied_load);
  ar(p.fragments);
  ar(p.fragments_ever);
  ar(p.contacts);
  ar(p.sweeps);
  ar(p.stop_reason);
}

// A lower layer's refusal without its own "checkpoint: " prefix, which restore() adds.
std::string reason(const Status& status) {
  const std::string& message = status.error().message;
  const std::string prefix = "checkpoint: ";
  return message.rfind(prefix, 0) == 0 ? message.substr(prefix.size()) : message;
}

template <typename Archive, typename S>
void psd_fields(Archive& ar, S& psd) {
  ar(psd.trigger);
  ar(psd.target);
  progress_fields(ar, psd.at);
  ar(psd.diameters);
  ar(psd.volumes);
}

template <typename Archive, typename S>
void network_fields(Archive& ar, S& network) {
  ar(network.target_load);
  progress_fields(ar, network.at);
  ar(network.contacts);
  ar(network.diameters);
  ar(network.generations);
  ar(network.positions);
}

}  // namespace

template <typename Archive, typename Self>
void Simulation::checkpoint_fields(Archive& ar, Self& sim) {
  ar(sim.phase_);
  ar(sim.loading_start_time_);
  ar(sim.initial_plate_height_);
  ar(sim.plate_force_);
  ar(sim.fracture_passes_);
  ar(sim.peak_kinetic_energy_);
  ar(sim.peak_force_since_sample_);
  ar(sim.cone_solves_);
  ar(sim.sweep_cap_steps_);
  ar(sim.psd_height_done_);
  ar(sim.psd_load_done_);
  ar(sim.network_done_);
  ar(sim.stop_reason_);
  ar(sim.preparation_end_);
  std::uint8_t has_fracture = sim.fracture_ != nullptr;
  if constexpr (Archive::kLoading) {
    const OutputsSpec& outputs = sim.scene_.outputs;
    if (ar.ok() && (sim.psd_height_done_.size() != outputs.psd_heights.size() ||
                    sim.psd_load_done_.size() != outputs.psd_loads.size() ||
                    sim.network_done_.size() != outputs.network_loads.size())) {
      ar.fail("does not belong to this scene");
    }
    if (!ar.ok())
      return;
    // The phase's stepping before the world's state, so that its warm starts, saved at the
    // phase's step, are not rescaled.
    if (Status stepping = sim.apply_stepping(sim.phase_); !stepping)
      return ar.fail(reason(stepping));
    if (Status world = sim.world_->restore(ar.stream()); !world)
      return ar.fail(reason(world));
    ar(has_fracture);
    if (ar.ok() && (has_fracture != 0) != (sim.fracture_ != nullptr))
      return ar.fail("fracture stage does not match the scene");
    if (sim.fracture_ && ar.ok()) {
      if (Status fracture = sim.fracture_->restore(ar.stream()); !fracture)
        return ar.fail(reason(fracture));
    }
  } else {
    sim.world_->save(ar.stream());
    ar(has_fracture);
    if (sim.fracture_)
      sim.fracture_->save(ar.stream());
  }
  ar.sequence(sim.series_, kSeriesLimit, [&](auto& p) { progress_fields(ar, p); });
  ar.sequence(sim.psd_snapshots_, kSnapshotLimit, [&](auto& psd) { psd_fields(ar, psd); });
  ar.sequence(sim.network_snapshots_, kSnapshotLimit,
              [&](auto& network) { network_fields(ar, network); });
}

std::vector<std::uint8_t> Simulation::checkpoint() const {
  ByteWriter out;
  out.put(kCheckpointVersion);
  Saver ar(out);
  checkpoint_fields(ar, *this);
  return out.take();
}

Status Simulation::restore(const std::vector<std::uint8_t>& bytes) {
  ByteReader in(bytes);
  const auto version = in.get<std::uint32_t>();
  if (version != kCheckpointVersion && version != 3 && version != 2) {
    return Error::invalid_argument("checkpoint: unknown version " + std::to_string(version));
  }
  Status restored = restore_in_place(in, version, "", [&](auto& ar) {
    checkpoint_fields(ar, *this);
    if constexpr (std::remove_reference_t<decltype(ar)>::kLoading) {
      if (ar.ok() && !ar.stream().at_end())
        ar.fail("bytes after its end");
    }
  });
  if (restored)
    last_progress_step_ = world_->step_count();
  return restored;
}

}  // namespace crush::scene

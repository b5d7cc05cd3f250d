// Simulation::checkpoint and Simulation::restore: the run's complete state as bytes, in one
// versioned layout (simulation.h says what a checkpoint holds and guarantees).
#include <cstdint>
#include <string>
#include <vector>

#include "crush/scene/simulation.h"

namespace crush::scene {
namespace {

// 2: sweep-cap step count; 3: a Progress is written field by field, with its inertial number
// and stop reason. Version 2 checkpoints are still restored (a job interrupted by an older
// crushd resumes).
constexpr std::uint32_t kCheckpointVersion = 3;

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

// The fields of a Progress in their checkpoint order (version 3): the one list that both
// put_progress and get_progress walk.
template <typename P, typename Visit>
void progress_fields(P& p, Visit&& visit) {
  visit(p.step);
  visit(p.phase);
  visit(p.time);
  visit(p.plate_displacement);
  visit(p.plate_height);
  visit(p.plate_force);
  visit(p.plate_force_peak);
  visit(p.fracture_area);
  visit(p.kinetic_energy);
  visit(p.residual);
  visit(p.steps_per_second);
  visit(p.inertial_number);
  visit(p.fragments);
  visit(p.fragments_ever);
  visit(p.contacts);
  visit(p.sweeps);
  visit(p.stop_reason);
}

void write(ByteWriter& out, const std::string& text) { out.put_string(text); }
template <typename T>
void write(ByteWriter& out, const T& value) {
  out.put(value);
}
void read(ByteReader& in, std::string& text) { text = in.get_string(); }
template <typename T>
void read(ByteReader& in, T& value) {
  value = in.get<T>();
}

void put_progress(ByteWriter& out, const Progress& p) {
  progress_fields(p, [&](const auto& field) { write(out, field); });
}

Progress get_progress(ByteReader& in, std::uint32_t version) {
  Progress p;
  if (version == 2) {
    const auto old = in.get<ProgressV2>();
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
    return p;  // no inertial number (NaN), no stop reason: version 2 did not record them
  }
  progress_fields(p, [&](auto& field) { read(in, field); });
  return p;
}

void put_progress_vector(ByteWriter& out, const std::vector<Progress>& values) {
  out.put<std::uint64_t>(values.size());
  for (const Progress& p : values)
    put_progress(out, p);
}

std::vector<Progress> get_progress_vector(ByteReader& in, std::uint32_t version) {
  const auto count = in.get<std::uint64_t>();
  std::vector<Progress> values;
  // A corrupt count reads past the end, which stops the loop and fails the restore.
  for (std::uint64_t i = 0; in.ok() && i < count; ++i)
    values.push_back(get_progress(in, version));
  return values;
}

void put_psd(ByteWriter& out, const PsdSnapshot& psd) {
  out.put_string(psd.trigger);
  out.put(psd.target);
  put_progress(out, psd.at);
  out.put_vector(psd.diameters);
  out.put_vector(psd.volumes);
}

PsdSnapshot get_psd(ByteReader& in, std::uint32_t version) {
  PsdSnapshot psd;
  psd.trigger = in.get_string();
  psd.target = in.get<double>();
  psd.at = get_progress(in, version);
  psd.diameters = in.get_vector<double>();
  psd.volumes = in.get_vector<double>();
  return psd;
}

void put_network(ByteWriter& out, const NetworkSnapshot& network) {
  out.put(network.target_load);
  put_progress(out, network.at);
  out.put_vector(network.contacts);
  out.put_vector(network.diameters);
  out.put_vector(network.generations);
  out.put_vector(network.positions);
}

NetworkSnapshot get_network(ByteReader& in, std::uint32_t version) {
  NetworkSnapshot network;
  network.target_load = in.get<double>();
  network.at = get_progress(in, version);
  network.contacts = in.get_vector<NetworkSnapshot::Contact>();
  network.diameters = in.get_vector<double>();
  network.generations = in.get_vector<int>();
  network.positions = in.get_vector<double>();
  return network;
}

}  // namespace

std::vector<std::uint8_t> Simulation::checkpoint() const {
  ByteWriter out;
  out.put(kCheckpointVersion);
  out.put(phase_);
  out.put(loading_start_time_);
  out.put(initial_plate_height_);
  out.put(plate_force_);
  out.put(fracture_passes_);
  out.put(peak_kinetic_energy_);
  out.put(peak_force_since_sample_);
  out.put(cone_solves_);
  out.put(sweep_cap_steps_);
  out.put_vector(psd_height_done_);
  out.put_vector(psd_load_done_);
  out.put_vector(network_done_);
  out.put_string(stop_reason_);
  out.put_string(preparation_end_);
  world_->save(out);
  out.put<std::uint8_t>(fracture_ != nullptr);
  if (fracture_)
    fracture_->save(out);
  put_progress_vector(out, series_);
  out.put<std::uint64_t>(psd_snapshots_.size());
  for (const PsdSnapshot& psd : psd_snapshots_)
    put_psd(out, psd);
  out.put<std::uint64_t>(network_snapshots_.size());
  for (const NetworkSnapshot& network : network_snapshots_)
    put_network(out, network);
  return out.take();
}

Status Simulation::restore(const std::vector<std::uint8_t>& bytes) {
  ByteReader in(bytes);
  const auto version = in.get<std::uint32_t>();
  if (version != kCheckpointVersion && version != 2) {
    return Error::invalid_argument("checkpoint: unknown version " + std::to_string(version));
  }
  const auto phase = in.get<Phase>();
  const double loading_start = in.get<double>();
  const double initial_height = in.get<double>();
  const double plate_force = in.get<double>();
  const auto passes = in.get<std::int64_t>();
  const double peak_kinetic_energy = in.get<double>();
  const double peak_force = in.get<double>();
  const auto cone_solves = in.get<std::int64_t>();
  const auto sweep_cap_steps = in.get<std::int64_t>();
  auto height_done = in.get_vector<std::uint8_t>();
  auto load_done = in.get_vector<std::uint8_t>();
  auto network_done = in.get_vector<std::uint8_t>();
  std::string stop_reason = in.get_string();
  std::string preparation_end = in.get_string();
  if (!in.ok() || height_done.size() != psd_height_done_.size() ||
      load_done.size() != psd_load_done_.size() || network_done.size() != network_done_.size()) {
    return Error::invalid_argument("checkpoint: does not belong to this scene");
  }
  // The phase's stepping before the world's state, so that its warm starts, saved at the
  // phase's step, are not rescaled.
  if (Status stepping = apply_stepping(phase); !stepping)
    return stepping;
  if (Status world_ok = world_->restore(in); !world_ok)
    return world_ok;
  const bool has_fracture = in.get<std::uint8_t>() != 0;
  if (has_fracture != (fracture_ != nullptr)) {
    return Error::invalid_argument("checkpoint: fracture stage does not match the scene");
  }
  if (fracture_) {
    if (Status fracture_ok = fracture_->restore(in); !fracture_ok)
      return fracture_ok;
  }
  std::vector<Progress> series = get_progress_vector(in, version);
  const auto psd_count = in.get<std::uint64_t>();
  if (!in.ok() || psd_count > 1'000'000)
    return Error::invalid_argument("checkpoint: truncated");
  std::vector<PsdSnapshot> psds;
  for (std::uint64_t i = 0; i < psd_count; ++i)
    psds.push_back(get_psd(in, version));
  const auto network_count = in.get<std::uint64_t>();
  if (!in.ok() || network_count > 1'000'000)
    return Error::invalid_argument("checkpoint: truncated");
  std::vector<NetworkSnapshot> networks;
  for (std::uint64_t i = 0; i < network_count; ++i)
    networks.push_back(get_network(in, version));
  if (!in.ok() || !in.at_end())
    return Error::invalid_argument("checkpoint: truncated or corrupt");
  phase_ = phase;
  loading_start_time_ = loading_start;
  initial_plate_height_ = initial_height;
  plate_force_ = plate_force;
  fracture_passes_ = passes;
  peak_kinetic_energy_ = peak_kinetic_energy;
  peak_force_since_sample_ = peak_force;
  cone_solves_ = cone_solves;
  sweep_cap_steps_ = sweep_cap_steps;
  psd_height_done_ = std::move(height_done);
  psd_load_done_ = std::move(load_done);
  network_done_ = std::move(network_done);
  stop_reason_ = std::move(stop_reason);
  preparation_end_ = std::move(preparation_end);
  series_ = std::move(series);
  psd_snapshots_ = std::move(psds);
  network_snapshots_ = std::move(networks);
  last_progress_step_ = world_->step_count();
  return Status::Ok();
}

}  // namespace crush::scene

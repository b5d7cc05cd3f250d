// Store: a job's results (series, PSD and network snapshots, ParaView snapshots, fragments,
// checkpoints).
#include <limits>

#include "storage/row_codec.h"
#include "storage/store.h"
#include "storage/store_queries.h"
#include "storage/write_queue.h"

namespace crush::storage {

using namespace detail;
using sql::Connection;
using sql::Statement;

// --- Results ---

Status Store::append_series(std::vector<SeriesRow> rows) {
  if (rows.empty()) {
    return Status::Ok();
  }
  return impl_->write([&](Connection& c) -> Status {
    if (Status s = require_jobs(c, rows); !s) {
      return s;
    }
    Result<Statement> ins = c.prepare(
        std::string("INSERT OR REPLACE INTO series (") + kSeriesColumns +
        ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, "
        "?17, ?18, ?19)");
    if (!ins.ok()) {
      return ins.error();
    }
    for (const SeriesRow& r : rows) {
      bind_series(*ins, r);
      if (Status s = ins->run(); !s) {
        return s;
      }
    }
    return Status::Ok();
  });
}

Result<std::vector<SeriesRow>> Store::series(const std::string& study_id, const std::string& job_id,
                                             int64_t after_step, int limit) {
  if (Status s = check_limit(limit, "limit"); !s) {
    return s.error();
  }
  return impl_->read<std::vector<SeriesRow>>([&](Connection& c) {
    return or_missing_job(c,
                          collect<SeriesRow>(
                              c,
                              std::string("SELECT ") + kSeriesColumns +
                                  " FROM series WHERE study_id = ?1 AND job_id = ?2 AND step > ?3 "
                                  "ORDER BY step LIMIT ?4",
                              [&](Statement& s) {
                                s.bind_text(1, study_id)
                                    .bind_text(2, job_id)
                                    .bind_int(3, after_step)
                                    .bind_int(4, limit);
                              },
                              read_series),
                          study_id, job_id);
  });
}

Status Store::save_psd(PsdRow row) {
  if (row.diameters.size() != row.volumes.size()) {
    return invalid("PSD snapshot " + std::to_string(row.index) + " of " +
                   job_name(row.study_id, row.job_id) + " has " +
                   std::to_string(row.diameters.size()) + " diameters but " +
                   std::to_string(row.volumes.size()) + " volumes");
  }
  const std::string diameters = encode_doubles(row.diameters);
  const std::string volumes = encode_doubles(row.volumes);
  const std::string sql = std::string("INSERT OR REPLACE INTO psd_snapshots (") + kPsdColumns +
                          ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)";
  return impl_->write([&](Connection& c) -> Status {
    return insert_below_job(c, row.study_id, row.job_id, sql.c_str(), [&](Statement& ins) {
      ins.bind_text(1, row.study_id)
          .bind_text(2, row.job_id)
          .bind_int(3, row.index)
          .bind_text(4, row.trigger)
          .bind_real(5, row.target)
          .bind_real(6, row.plate_height)
          .bind_real(7, row.plate_force)
          .bind_blob(8, diameters)
          .bind_blob(9, volumes)
          .bind_int(10, row.step);
    });
  });
}

Result<std::vector<PsdRow>> Store::psds(const std::string& study_id, const std::string& job_id) {
  return impl_->read<std::vector<PsdRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<PsdRow>(
            c,
            std::string("SELECT ") + kPsdColumns +
                " FROM psd_snapshots WHERE study_id = ?1 AND job_id = ?2 "
                "ORDER BY snapshot",
            [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id); }, read_psd),
        study_id, job_id);
  });
}

Result<std::vector<PsdRow>> Store::study_psds(const std::string& study_id) {
  return impl_->read<std::vector<PsdRow>>([&](Connection& c) {
    return or_missing_study(
        c,
        collect<PsdRow>(
            c,
            "SELECT " + prefixed(kPsdColumns, "p.") +
                " FROM psd_snapshots p JOIN jobs j ON j.study_id = p.study_id AND "
                "j.id = p.job_id WHERE p.study_id = ?1 ORDER BY j.ordinal, p.snapshot",
            [&](Statement& s) { s.bind_text(1, study_id); }, read_psd),
        study_id);
  });
}

Status Store::save_network(NetworkRow row) {
  if (row.pairs.size() % 6 != 0 || row.diameters.size() != row.generations.size()) {
    return invalid("network snapshot " + std::to_string(row.index) + " of " +
                   job_name(row.study_id, row.job_id) +
                   " is malformed: pairs must hold 6 numbers each and every grain a diameter and "
                   "a generation");
  }
  const std::string pairs = encode_doubles(row.pairs);
  const std::string diameters = encode_doubles(row.diameters);
  const std::string generations = encode_doubles(row.generations);
  const std::string sql = std::string("INSERT OR REPLACE INTO network_snapshots (") +
                          kNetworkColumns + ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)";
  return impl_->write([&](Connection& c) -> Status {
    return insert_below_job(c, row.study_id, row.job_id, sql.c_str(), [&](Statement& ins) {
      ins.bind_text(1, row.study_id)
          .bind_text(2, row.job_id)
          .bind_int(3, row.index)
          .bind_real(4, row.target_load)
          .bind_real(5, row.plate_height)
          .bind_real(6, row.plate_force)
          .bind_int(7, row.step)
          .bind_blob(8, pairs)
          .bind_blob(9, diameters)
          .bind_blob(10, generations);
    });
  });
}

Result<std::vector<NetworkRow>> Store::networks(const std::string& study_id,
                                                const std::string& job_id) {
  return impl_->read<std::vector<NetworkRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<NetworkRow>(
            c,
            std::string("SELECT ") + kNetworkColumns +
                " FROM network_snapshots WHERE study_id = ?1 AND job_id = ?2 ORDER BY snapshot",
            [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id); }, read_network),
        study_id, job_id);
  });
}

Status Store::save_vtk_snapshot(VtkSnapshotRow row) {
  return impl_->write([&](Connection& c) -> Status {
    return insert_below_job(
        c, row.study_id, row.job_id,
        "INSERT OR REPLACE INTO vtk_snapshots (study_id, job_id, snapshot, step, time, grains, "
        "contacts) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
        [&](Statement& ins) {
          ins.bind_text(1, row.study_id)
              .bind_text(2, row.job_id)
              .bind_int(3, row.index)
              .bind_int(4, row.step)
              .bind_real(5, row.time)
              .bind_text(6, row.grains_vtp)
              .bind_text(7, row.contacts_vtp);
        });
  });
}

Result<std::vector<VtkSnapshotRow>> Store::vtk_snapshot_index(const std::string& study_id,
                                                              const std::string& job_id) {
  return impl_->read<std::vector<VtkSnapshotRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<VtkSnapshotRow>(
            c,
            "SELECT snapshot, step, time FROM vtk_snapshots WHERE study_id = ?1 AND job_id = ?2 "
            "ORDER BY snapshot",
            [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id); },
            [&](const Statement& s) {
              VtkSnapshotRow row;
              row.study_id = study_id;
              row.job_id = job_id;
              row.index = static_cast<int>(s.integer(0));
              row.step = s.integer(1);
              row.time = s.real(2);
              return row;
            }),
        study_id, job_id);
  });
}

Result<std::vector<NetworkRow>> Store::study_networks(const std::string& study_id) {
  return impl_->read<std::vector<NetworkRow>>([&](Connection& c) {
    return or_missing_study(c,
                            collect<NetworkRow>(
                                c,
                                "SELECT " + prefixed(kNetworkColumns, "n.") +
                                    " FROM network_snapshots n JOIN jobs j ON j.study_id = "
                                    "n.study_id AND j.id = n.job_id WHERE n.study_id = ?1 "
                                    "ORDER BY j.ordinal, n.snapshot",
                                [&](Statement& s) { s.bind_text(1, study_id); }, read_network),
                            study_id);
  });
}

Result<VtkSnapshotRow> Store::vtk_snapshot(const std::string& study_id, const std::string& job_id,
                                           int index) {
  return impl_->read<VtkSnapshotRow>([&](Connection& c) -> Result<VtkSnapshotRow> {
    Result<std::vector<VtkSnapshotRow>> rows = collect<VtkSnapshotRow>(
        c,
        "SELECT step, time, grains, contacts FROM vtk_snapshots WHERE study_id = ?1 AND "
        "job_id = ?2 AND snapshot = ?3",
        [&](Statement& s) { s.bind_text(1, study_id).bind_text(2, job_id).bind_int(3, index); },
        [&](const Statement& s) {
          return VtkSnapshotRow{study_id,  job_id,    index,    s.integer(0),
                                s.real(1), s.text(2), s.text(3)};
        });
    if (!rows.ok()) {
      return rows.error();
    }
    if (rows->empty()) {
      return Error{ErrorCode::kNotFound,
                   "no snapshot " + std::to_string(index) + " of " + job_name(study_id, job_id)};
    }
    return std::move(rows->front());
  });
}

Status Store::save_fragments(const std::string& study_id, const std::string& job_id,
                             std::vector<FragmentRow> rows) {
  constexpr auto kMaxId = static_cast<uint64_t>(std::numeric_limits<int64_t>::max());
  for (const FragmentRow& f : rows) {
    if (f.id > kMaxId) {
      return invalid("fragment id " + std::to_string(f.id) + " of " + job_name(study_id, job_id) +
                     " exceeds 2^63 - 1");
    }
  }
  return impl_->write([&](Connection& c) -> Status {
    if (Status s = require_job(c, study_id, job_id); !s) {
      return s;
    }
    Result<Statement> del = c.prepare("DELETE FROM fragments WHERE study_id = ?1 AND job_id = ?2");
    if (!del.ok()) {
      return del.error();
    }
    del->bind_text(1, study_id).bind_text(2, job_id);
    if (Status s = del->run(); !s) {
      return s;
    }
    Result<Statement> ins =
        c.prepare(std::string("INSERT INTO fragments (study_id, job_id, ") + kFragmentColumns +
                  ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)");
    if (!ins.ok()) {
      return ins.error();
    }
    for (const FragmentRow& f : rows) {
      bind_fragment(*ins, study_id, job_id, f);
      if (Status s = ins->run(); !s) {
        return s;
      }
    }
    return Status::Ok();
  });
}

Result<std::vector<FragmentRow>> Store::fragments(const std::string& study_id,
                                                  const std::string& job_id, uint64_t after_id,
                                                  int limit) {
  if (Status s = check_limit(limit, "limit"); !s) {
    return s.error();
  }
  constexpr auto kMaxId = static_cast<uint64_t>(std::numeric_limits<int64_t>::max());
  const int64_t after = after_id >= kMaxId ? std::numeric_limits<int64_t>::max() : to_i64(after_id);
  return impl_->read<std::vector<FragmentRow>>([&](Connection& c) {
    return or_missing_job(
        c,
        collect<FragmentRow>(
            c,
            std::string("SELECT ") + kFragmentColumns +
                " FROM fragments WHERE study_id = ?1 AND job_id = ?2 AND id > ?3 ORDER BY id "
                "LIMIT ?4",
            [&](Statement& s) {
              s.bind_text(1, study_id).bind_text(2, job_id).bind_int(3, after).bind_int(4, limit);
            },
            read_fragment),
        study_id, job_id);
  });
}

Status Store::save_checkpoint(const std::string& study_id, const std::string& job_id, int64_t step,
                              std::vector<uint8_t> bytes) {
  const int64_t now = now_ms();
  return impl_->write([&](Connection& c) -> Status {
    if (Status s = require_job(c, study_id, job_id); !s) {
      return s;
    }
    Result<Statement> ins = c.prepare(
        "INSERT OR REPLACE INTO checkpoints (study_id, job_id, step, bytes, save_time_ms) "
        "VALUES (?1, ?2, ?3, ?4, ?5)");
    if (!ins.ok()) {
      return ins.error();
    }
    ins->bind_text(1, study_id)
        .bind_text(2, job_id)
        .bind_int(3, step)
        .bind_blob(4, bytes.data(), bytes.size())
        .bind_int(5, now);
    return ins->run();
  });
}

Result<std::optional<Checkpoint>> Store::load_checkpoint(const std::string& study_id,
                                                         const std::string& job_id) {
  using Out = std::optional<Checkpoint>;
  return impl_->read<Out>([&](Connection& c) -> Result<Out> {
    if (Status s = require_job(c, study_id, job_id); !s) {
      return s.error();
    }
    Result<Statement> q =
        c.prepare("SELECT step, bytes FROM checkpoints WHERE study_id = ?1 AND job_id = ?2");
    if (!q.ok()) {
      return q.error();
    }
    q->bind_text(1, study_id).bind_text(2, job_id);
    Result<bool> row = q->step();
    if (!row.ok()) {
      return row.error();
    }
    if (!*row) {
      return Out();
    }
    Checkpoint cp;
    cp.step = q->integer(0);
    const std::string_view bytes = q->blob(1);
    cp.bytes.assign(reinterpret_cast<const uint8_t*>(bytes.data()),
                    reinterpret_cast<const uint8_t*>(bytes.data()) + bytes.size());
    return Out(std::move(cp));
  });
}
}  // namespace crush::storage

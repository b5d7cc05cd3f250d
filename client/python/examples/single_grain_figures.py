#!/usr/bin/python3
"""The single-grain figures of Iliev, Wittel & Herrmann from a finished crushd study.

For a study of the single-grain scene (scenes/paper/ or scenes/quick/single_grain.json) it
writes, into OUT_DIR:
- force_displacement.csv: u_z (m) and F (N) of every realization (the force-displacement curve);
- fracture_area.csv: u_z (m) and A (m^2), whose growth is exponential in u_z;
- psd.csv: per recorded plate height, the CVF of d / d_max aggregated over the realizations,
  and psd_fits.csv: the log-normal fit (mu, sigma) and the fragments it stands on;
- figures.png with the three panels, when matplotlib is installed (python3-matplotlib).

usage: single_grain_figures.py STUDY OUT_DIR [--server HOST:PORT] [--token TOKEN]
"""
import argparse
import csv
import json
import os

import crush


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", help="studies/{id}")
    parser.add_argument("out_dir")
    parser.add_argument("--server", help="crushd address (default $CRUSH_SERVER)")
    parser.add_argument("--token", help="bearer token (default $CRUSH_TOKEN)")
    arguments = parser.parse_args()
    os.makedirs(arguments.out_dir, exist_ok=True)

    with crush.connect(arguments.server, token=arguments.token) as client:
        study = client.study(arguments.study)
        curves = {}
        for job in client.jobs(study):
            loading = [s for s in client.series(job, frame=False) if s["plate_displacement"] is not None]
            curves[job["name"]] = loading
        heights = sorted(study["scene"]["outputs"]["psd_heights"], reverse=True)
        psds = {h: client.distribution(study, height=h, frame=False) for h in heights}

    write_rows(os.path.join(arguments.out_dir, "force_displacement.csv"),
               ["job", "plate_displacement_m", "plate_force_n"],
               [(job, s["plate_displacement"], s["plate_force"])
                for job, samples in curves.items() for s in samples])
    write_rows(os.path.join(arguments.out_dir, "fracture_area.csv"),
               ["job", "plate_displacement_m", "fracture_area_m2"],
               [(job, s["plate_displacement"], s["fracture_area"])
                for job, samples in curves.items() for s in samples])
    write_rows(os.path.join(arguments.out_dir, "psd.csv"),
               ["plate_height_m", "x", "cvf", "cvf_sd"],
               [(h, x, c, sd) for h, p in psds.items()
                for x, c, sd in zip(p["x"], p["cumulative_volume_fraction"],
                                    p["cumulative_volume_fraction_sd"])])
    write_rows(os.path.join(arguments.out_dir, "psd_fits.csv"),
               ["plate_height_m", "realizations", "log_normal_mu", "log_normal_sigma",
                "log_normal_fragments", "log_normal_meaningful"],
               [(h, p["realizations"], p["log_normal_mu"], p["log_normal_sigma"],
                 p["log_normal_fragments"], p["log_normal_meaningful"]) for h, p in psds.items()])
    plotted = plot(curves, psds, os.path.join(arguments.out_dir, "figures.png"))
    print(json.dumps({"study": study["name"], "realizations": len(curves),
                      "heights": heights, "figures": plotted}))


def write_rows(path, header, rows):
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


def plot(curves, psds, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    figure, (force, area, psd) = plt.subplots(1, 3, figsize=(15, 4.5))
    for job, samples in curves.items():
        u = [s["plate_displacement"] * 1e2 for s in samples]
        force.plot(u, [s["plate_force"] / 1e3 for s in samples], lw=1, label=job.split("/")[-1])
        area.semilogy(u, [max(s["fracture_area"], 1e-12) * 1e4 for s in samples], lw=1)
    force.set(xlabel="u_z (cm)", ylabel="F (kN)", title="force against displacement")
    area.set(xlabel="u_z (cm)", ylabel="A (cm^2)", title="fracture area")
    for h, p in psds.items():
        psd.loglog(p["x"], p["cumulative_volume_fraction"], label=f"h = {h * 1e2:.1f} cm")
    psd.set(xlabel="d / d_max", ylabel="cumulative volume fraction", ylim=(1e-4, 1.1),
            title="fragment sizes")
    psd.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    return True


if __name__ == "__main__":
    main()

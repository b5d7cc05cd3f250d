#!/usr/bin/env python3
"""The paper bed's figures and tables (issue 10, item 4), from a running crushd.

    CRUSH_SERVER=127.0.0.1:PORT python3 bench/paper_bed_figures.py \
        --crush ./build/release/client/crush --out docs/img/paper_bed \
        --tables docs/data/paper_bed studies/S1/jobs/0 studies/S2/jobs/0 ...

Everything comes through the CLI (`crush series`, `psd`, `coordination`, `anisotropy`,
`fragments`), so the figures show what any user of the service gets. Writes, into --out:
  force_area.png     F(t) and the fracture area A against u_z, each realization
  density.png        the number density of d/d_max, log-log, at each recorded load, with the
                     power law fitted above 0.2 d_max
  alpha.png          alpha(F) with its standard error, against the paper's 2.45 at 102 kN
  coordination.png   <z> against d/d_max at each network load with its exponential fit
  c_of_f.png         the fitted rate c(F), against the paper's 1.0 ... 2.1
  anisotropy.png     <f_n>*(phi) of all contacts and of grains of generation < 4, at 102 kN
  summary.json       per realization: first break, final strain, fragments, alpha(F), c(F)
and into --tables each realization's fragment table as seed_N.csv.gz.
Needs gnuplot.
"""
import argparse
import csv
import gzip
import io
import json
import math
import os
import subprocess
import sys

PAPER_C = {54000: 1.0, 66000: 1.275, 78000: 1.55, 90000: 1.825, 102000: 2.1}
PAPER_ALPHA_FINAL = 2.45


NOT_FOUND = 4  # crush's exit code: here, a load the realization has not reached


def crush(args, command, missing_ok=False):
    result = subprocess.run([args.crush] + command, capture_output=True, text=True)
    if missing_ok and result.returncode == NOT_FOUND:
        return None
    if result.returncode != 0:
        sys.exit(f"crush {' '.join(command)}: {result.stderr.strip()}")
    return result.stdout


def rows(text):
    return list(csv.DictReader(io.StringIO(text)))


def number(value):
    return float(value) if value not in ("", None) else math.nan


def gnuplot(script):
    subprocess.run(["gnuplot"], input=script, text=True, check=True)


def loading_rows(series):
    """The samples under load, with the run's last one (phase "done", at its stop)."""
    return [r for r in series if r["phase"] in ("loading", "done")]


def first_break(series):
    """The first sample with more pieces than the bed started with, and the one before it."""
    loading = loading_rows(series)
    start = int(loading[0]["fragments"])
    for before, row in zip(loading, loading[1:]):
        if int(row["fragments"]) > start:
            return before, row
    return None, None


def realization(args, job, loads):
    series = rows(crush(args, ["series", job, "--format", "csv"]))
    loading = loading_rows(series)
    h0 = number(loading[0]["h_m"]) + number(loading[0]["u_z_m"])
    last = loading[-1]
    before, broken = first_break(series)
    out = {
        "job": job,
        "final_load_N": number(last["applied_load_N"]),
        "final_u_z_m": number(last["u_z_m"]),
        "final_strain": number(last["u_z_m"]) / h0,
        "pieces": int(last["fragments"]),
        "first_break": None if broken is None else {
            "load_N": [number(before["applied_load_N"]), number(broken["applied_load_N"])],
            "u_z_m": [number(before["u_z_m"]), number(broken["u_z_m"])],
        },
        "psd": {}, "coordination": {},
    }
    for load in loads:
        text = crush(args, ["psd", job, "--load", str(load), "--format", "json"], missing_ok=True)
        if text is None:
            continue  # not reached (yet): left out of this realization's figures
        psd = json.loads(text)
        out["psd"][load] = {
            # The fit's own lower end (Distribution.power_law_x_min); servers before cedebd9
            # send 0 for it, and used the recipe's 0.2.
            "x_min": psd.get("powerLawXMin") or 0.2,
            "fragments": psd.get("fragments", 0),
            "alpha": psd.get("powerLawAlpha"), "alpha_se": psd.get("powerLawAlphaError"),
            "bins": psd.get("binCentres", []), "number_density": psd.get("numberDensity", []),
        }
        z = json.loads(crush(args, ["coordination", job, "--load", str(load), "--format", "json"]))
        out["coordination"][load] = {
            "x": z.get("xCentre", []), "z": z.get("meanCoordination", []),
            "amplitude": z.get("fitAmplitude"), "c": z.get("fitRate"),
            "c_se": z.get("fitRateError"),
        }
    reached = [load for load in loads if load in out["psd"]]
    out["anisotropy"] = json.loads(
        crush(args, ["anisotropy", job, "--load", str(reached[-1]), "--format", "json"])) \
        if reached else None
    return out, series


def data_file(path, lines):
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def terminal(out, name, title):
    return (f"set terminal pngcairo size 900,600 font ',11'\nset output '{out}/{name}'\n"
            f"set title \"{title}\"\nset grid\nset key top left\n")


def plot_force_area(args, results, all_series):
    files = []
    for i, series in enumerate(all_series):
        lines = [f"{number(r['u_z_m']) * 100} {number(r['applied_load_N']) / 1000} "
                 f"{number(r['fracture_area_m2']) * 1e4}"
                 for r in loading_rows(series)]
        files.append(data_file(f"{args.out}/force_area_{i}.dat", lines))
    plots = []
    for i, f in enumerate(files):
        plots.append(f"'{f}' u 1:2 w l lw 2 lc {i + 1} t 'F(t), {results[i]['label']}'")
        plots.append(f"'{f}' u 1:3 axes x1y2 w l dt 2 lw 2 lc {i + 1} t 'A, {results[i]['label']}'")
    gnuplot(terminal(args.out, "force_area.png", "paper bed: applied load and fracture area")
            + "set xlabel 'plate displacement u_z [cm]'\nset ylabel 'applied load F(t) [kN]'\n"
            "set y2label 'fracture area A [cm^2]'\nset y2tics\nset ytics nomirror\n"
            "set arrow from 2.6, graph 0 to 2.6, graph 1 nohead dt 3 lc 'gray'\n"
            "set label 'paper: first breaks 18 kN, 2.6 cm' at 2.65, 15 tc 'gray'\n"
            "plot " + ", ".join(plots) + "\n")


def pooled_points(results, quantity, load, xs, ys):
    """'x y' lines of every realization's positive points of one quantity at one load."""
    lines = []
    for r in results:
        entry = r[quantity].get(load)
        if entry:
            lines += [f"{x} {y}" for x, y in zip(entry[xs], entry[ys]) if y > 0]
    return lines


def plot_density(args, results, loads):
    plots, reference, x_min = [], 1.0, 0.2
    for li, load in enumerate(loads):
        lines = pooled_points(results, "psd", load, "bins", "number_density")
        if not lines:
            continue
        f = data_file(f"{args.out}/density_{load}.dat", lines)
        alphas = [r["psd"][load]["alpha"] for r in results
                  if load in r["psd"] and r["psd"][load]["alpha"]]
        label = f"{load / 1000:.0f} kN"
        if alphas:
            label += f", alpha {sum(alphas) / len(alphas):.2f}"
        plots.append(f"'{f}' u 1:2 w p pt 7 ps 0.8 lc {li + 1} t '{label}'")
        if alphas:  # the fitted slope, placed through the points of the fit's range
            alpha = sum(alphas) / len(alphas)
            x_min = next(r["psd"][load]["x_min"] for r in results if load in r["psd"])
            tail = [(float(x), float(y)) for x, y in (line.split() for line in lines)
                    if float(x) >= x_min]
            if tail:
                log_a = sum(math.log(y) + alpha * math.log(x) for x, y in tail) / len(tail)
                plots.append(f"[{x_min}:1] {math.exp(log_a)} * x**(-{alpha}) w l lc {li + 1} "
                             "notitle")
                reference = math.exp(log_a)
    gnuplot(terminal(args.out, "density.png",
                     "paper bed: number density of d/d_max at each load (each realization)")
            + "set logscale xy\nset format y '10^{%L}'\nset xlabel 'd / d_{max}'\n"
            "set ylabel 'number density'\nset key bottom left\n"
            f"set arrow from {x_min}, graph 0 to {x_min}, graph 1 nohead dt 3 lc 'gray'\n"
            f"plot [0.01:1.2] " + ", ".join(plots) +
            f", [{x_min}:1] {reference} * x**(-{PAPER_ALPHA_FINAL}) w l dt 2 lw 2 lc 'black' "
              "t 'slope -2.45 (paper, 102 kN)'\n")


def plot_alpha(args, results, loads):
    plots = []
    for i, r in enumerate(results):
        lines = [f"{load / 1000} {r['psd'][load]['alpha']} {r['psd'][load]['alpha_se']}"
                 for load in loads if load in r["psd"] and r["psd"][load]["alpha"]]
        if lines:
            f = data_file(f"{args.out}/alpha_{i}.dat", lines)
            plots.append(f"'{f}' u ($1+{i * 0.6}):2:3 w yerrorlines pt 7 lc {i + 1} t '{r['label']}'")
    gnuplot(terminal(args.out, "alpha.png", "paper bed: power-law exponent above 0.2 d_max")
            + "set xlabel 'applied load F [kN]'\nset ylabel 'alpha'\n"
            f"plot [25:110] [0:3] " + ", ".join(plots) +
            f", '-' w p pt 5 ps 1.5 lc 'black' t 'paper, 102 kN'\n102 {PAPER_ALPHA_FINAL}\ne\n")


def plot_coordination(args, results, loads):
    plots = []
    for li, load in enumerate(loads):
        lines = pooled_points(results, "coordination", load, "x", "z")
        if not lines:
            continue
        f = data_file(f"{args.out}/coordination_{load}.dat", lines)
        plots.append(f"'{f}' u 1:2 w p pt 7 lc {li + 1} t '{load / 1000:.0f} kN'")
        z = results[0]["coordination"].get(load)
        if has_fit(z):
            plots.append(f"[0.3:1] {z['amplitude']} * exp({z['c']} * x) w l lc {li + 1} "
                         f"t 'fit, c {z['c']:.2f}'")
    gnuplot(terminal(args.out, "coordination.png",
                     f"paper bed: coordination against size (fits of {results[0]['label']})")
            + "set logscale y\nset xlabel 'd / d_{max}'\nset ylabel '<z>'\n"
            "plot [0:1] [0.5:30] " + ", ".join(plots) + "\n")


def has_fit(z):
    """A coordination snapshot with an exponential fit (the service sends zeros when the bins
    under 0.5 d_max are empty and nothing was fitted)."""
    return bool(z and z["amplitude"] and z["c"] is not None)


def plot_c_of_f(args, results, loads):
    plots = []
    for i, r in enumerate(results):
        lines = [f"{load / 1000} {r['coordination'][load]['c']} "
                 f"{r['coordination'][load]['c_se'] or 0}"
                 for load in loads if has_fit(r["coordination"].get(load))]
        if lines:
            f = data_file(f"{args.out}/c_{i}.dat", lines)
            plots.append(f"'{f}' u ($1+{i * 0.6}):2:3 w yerrorlines pt 7 lc {i + 1} t '{r['label']}'")
    paper = "\n".join(f"{load / 1000} {c}" for load, c in PAPER_C.items())
    gnuplot(terminal(args.out, "c_of_f.png", "paper bed: coordination slope c(F)")
            + "set xlabel 'applied load F [kN]'\nset ylabel 'c in <z> = z_0 exp(c d/d_{max})'\n"
            "plot [25:110] " + ", ".join(plots) +
            f", '-' w lp pt 5 lc 'black' t 'paper'\n{paper}\ne\n")


def plot_anisotropy(args, results):
    plots = []
    for i, r in enumerate(results):
        a = r["anisotropy"]
        if not a:
            continue
        lines = [f"{phi} {fa} {fy}" for phi, fa, fy in
                 zip(a["phiCentre"], a["fnStarAll"], a["fnStarYoung"])]
        f = data_file(f"{args.out}/anisotropy_{i}.dat", lines)
        at = f"{a['snapshots'][0]['target'] / 1000:.0f} kN" if a.get("snapshots") else ""
        plots.append(f"'{f}' u 1:2 w lp pt 7 lc {i + 1} t 'all, {r['label']}, {at}'")
        plots.append(f"'{f}' u 1:3 w lp pt 6 dt 2 lc {i + 1} "
                     f"t 'generation < 4, {r['label']}, {at}'")
    gnuplot(terminal(args.out, "anisotropy.png",
                     "paper bed: normal-force anisotropy at the last load reached")
            + "set xlabel 'phi [deg] (0: vertical)'\nset ylabel '<f_n>* (phi)'\n"
            "set key top center\nplot [0:180] [0:1.1] " + ", ".join(plots) + "\n")


def lineages(table):
    """How the breakage is spread: how many initial grains broke, the pieces by generation and
    by how they ended, and the largest lineages with the steps their cascades took."""
    by_id = {r["id"]: r for r in table}

    def root(r):
        while int(r["generation"]) > 0:
            r = by_id[r["parent"]]
        return r["id"]

    descendants = {}
    for r in table:
        if int(r["generation"]) > 0:
            descendants.setdefault(root(r), []).append(r)
    largest = sorted(descendants.items(), key=lambda kv: -len(kv[1]))[:5]
    count = lambda key: {k: sum(1 for r in table if r[key] == k)
                         for k in sorted({r[key] for r in table}, key=lambda x: (len(x), x))}
    return {
        "initial_grains": sum(1 for r in table if int(r["generation"]) == 0),
        "initial_grains_broken": len(descendants),
        "records_by_generation": count("generation"),
        "records_by_end": count("death"),
        "largest_lineages": [{
            "root": k, "records": len(v),
            "deepest_generation": max(int(r["generation"]) for r in v),
            "birth_steps": [min(int(r["birth_step"]) for r in v),
                            max(int(r["birth_step"]) for r in v)],
        } for k, v in largest],
    }


def write_fragments(args, job, label):
    text = crush(args, ["fragments", job, "--format", "csv"])
    path = os.path.join(args.tables, f"{label}.csv.gz")
    # As `gzip -n -9` (docs/data/README.md): no name or time in the header, so equal tables
    # give equal files.
    with open(path, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=9,
                                                 mtime=0, filename="") as f:
        f.write(text.encode())
    return path, rows(text)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("jobs", nargs="+", help="studies/S/jobs/J, one per realization")
    parser.add_argument("--crush", default="crush")
    parser.add_argument("--out", required=True)
    parser.add_argument("--tables", required=True)
    parser.add_argument("--loads", default="30000,54000,66000,78000,90000,102000")
    args = parser.parse_args()
    loads = [int(x) for x in args.loads.split(",")]
    os.makedirs(args.out, exist_ok=True)
    os.makedirs(args.tables, exist_ok=True)
    results, all_series = [], []
    for job in args.jobs:
        result, series = realization(args, job, loads)
        shown = dict(line.split(None, 1) for line in crush(args, ["show", job]).splitlines()
                     if line.startswith("seed "))
        seed = shown.get("seed", "?").strip()
        result["seed"] = seed
        result["label"] = f"seed {seed}"
        path, table = write_fragments(args, job, f"seed_{seed}")
        result["fragment_table"] = {"path": path, "rows": len(table)}
        result["lineages"] = lineages(table)
        results.append(result)
        all_series.append(series)
    plot_force_area(args, results, all_series)
    plot_density(args, results, loads)
    plot_alpha(args, results, loads)
    plot_coordination(args, results, loads[1:])
    plot_c_of_f(args, results, loads[1:])
    plot_anisotropy(args, results)
    for name in os.listdir(args.out):
        if name.endswith(".dat"):
            os.remove(os.path.join(args.out, name))
    summary = [{k: v for k, v in r.items() if k not in ("anisotropy",)} for r in results]
    for r in summary:
        for p in r["psd"].values():
            p.pop("bins"), p.pop("number_density")
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()

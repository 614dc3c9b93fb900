#!/usr/bin/python3
"""Plots of an `ilcan experiment` directory (the analogues of the method paper's figures).

  /usr/bin/python3 scripts/plot_study.py ilcan-study [--setting "RefILC(L)+TrqILC(L)"]

Reads DIR/results.json and DIR/<setting>/iter_<k>/run.csv; writes PNGs into DIR:
  fig3_tcp_path.png      Y-Z TCP path of run 0: reference, tracker, KKF-EM and motor-only estimates
  fig4_tcp_rms.png       TCP RMS error per iteration, every setting
  fig5_imu_rms.png       IMU (specific force) RMS error per iteration, every setting
  fig6_tcp_error.png     TCP error over time, run 0 vs the last run, every setting
  fig7_imu_error.png     IMU error over time, run 0 vs the last run, every setting
Needs Debian's python3-matplotlib and python3-numpy (/usr/bin/python3).
"""
import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402


def load_run(directory, setting_dir, k):
    path = os.path.join(directory, setting_dir, f"iter_{k}", "run.csv")
    if not os.path.exists(path):
        return None
    return np.genfromtxt(path, delimiter=",", names=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="output directory of `ilcan experiment`")
    ap.add_argument("--setting", help="setting of the Fig. 3 path plot (default: the first)")
    a = ap.parse_args()
    try:
        with open(os.path.join(a.dir, "results.json")) as f:
            res = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"plot_study: cannot read {a.dir}/results.json: {e}")
    settings = res["settings"]
    if not settings:
        sys.exit("plot_study: results.json has no settings")
    written = []
    # The preset of the virtual robot (results.json of issue 17 on; older files have none).
    robot = f", --realism {res['realism']}" if res.get("realism") else ""
    if robot and res.get("realism_off"):
        robot += " − " + ",".join(res["realism_off"])

    # Fig. 3: the path of run 0.
    first = next((s for s in settings if s["name"] == a.setting), settings[0])
    run0 = load_run(a.dir, first["dir"], 0)
    if run0 is not None:
        fig, ax = plt.subplots(figsize=(6, 6))
        ax.plot(run0["ref_y_mm"], run0["ref_z_mm"], "k--", lw=1, label="reference")
        ax.plot(run0["tracker_y_mm"], run0["tracker_z_mm"], "C0", lw=1.2, label="tracker (ground truth)")
        ax.plot(run0["kkf_y_mm"], run0["kkf_z_mm"], "C2", lw=1, label="KKF-EM estimate")
        ax.plot(run0["motor_y_mm"], run0["motor_z_mm"], "C3", lw=1, label="motor encoders only")
        ax.set_xlabel("Y [mm]")
        ax.set_ylabel("Z [mm]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"TCP path, run 0, {first['name']}{robot}")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
        written.append(save(fig, a.dir, "fig3_tcp_path.png"))

    # Fig. 4 and 5: RMS per iteration.
    for key, name, ylabel in (("tcp_rms_mm", "fig4_tcp_rms.png", "TCP RMS error [mm]"),
                              ("imu_rms_mps2", "fig5_imu_rms.png", "IMU RMS error [m/s²]")):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for s in settings:
            it = [r["iteration"] for r in s["runs"] if r.get(key) is not None]
            v = [r[key] for r in s["runs"] if r.get(key) is not None]
            ax.plot(it, v, "o-", label=s["name"])
        ax.set_xlabel("iteration")
        ax.set_ylabel(ylabel)
        ax.set_yscale("log")
        lo, hi = ax.get_ylim()
        if hi / lo < 20:  # about a decade or less: plain ticks at round values, not powers of 10
            ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(8))
            ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            ax.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"seed {res['seed']}, mismatch {res['mismatch']}{robot}")
        written.append(save(fig, a.dir, name))

    # Fig. 6 and 7: time-domain errors, run 0 vs the last run.
    for name, ylabel, fn in (
            ("fig6_tcp_error.png", "TCP error [mm]", lambda d: d["tcp_err_mm"]),
            ("fig7_imu_error.png", "IMU error [m/s²]",
             lambda d: np.sqrt((d["imu_fx"] - d["imu_des_fx"]) ** 2 + (d["imu_fy"] - d["imu_des_fy"]) ** 2 +
                               (d["imu_fz"] - d["imu_des_fz"]) ** 2))):
        fig, axes = plt.subplots(len(settings), 1, figsize=(8, 2.2 * len(settings)), sharex=True, squeeze=False)
        for ax, s in zip(axes[:, 0], settings):
            ok = [r["iteration"] for r in s["runs"] if r.get("tcp_rms_mm") is not None]
            for k, style in ((0, "C3"), (ok[-1] if ok else 0, "C0")):
                d = load_run(a.dir, s["dir"], k)
                if d is not None:
                    ax.plot(d["t_s"], fn(d), style, lw=0.8, label=f"iteration {k}")
            ax.set_ylabel(ylabel, fontsize=8)
            ax.set_title(s["name"], fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
        axes[-1, 0].set_xlabel("t [s]")
        written.append(save(fig, a.dir, name))
    print("wrote " + ", ".join(written))


def save(fig, directory, name):
    fig.tight_layout()
    path = os.path.join(directory, name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    main()

"""Benchmark: least-squares ratio against its Cramér-Rao bound and the MRAC estimate.

Run on demand: ``python bench/bench_lsq.py [N] [--steer EVERY] [--distance M]``, or as
part ``lsq`` of ``python -m bench`` (its report, N = 40, printed before the table). Simulates N
seeded 8 m wall runs (3 mm range noise, 5 % outlier readings, fixed gains, true ratio 1.004)
and prints the RMS error of the lsq ratio, the Cramér-Rao bound with the true inlier noise
(all information and headings alone; the true noise is the spread of the measurements about
the simulator's ground truth, pooled over the runs), their ratio, the coverage of the 95 %
interval, the MRAC estimate's RMS error and the median timings. The same through the general
path (``run_data(sonar_series(...))`` and ``estimate_lsq_runs``): RMS, bound, their ratio, the
coverage and the reported ``sigma_over_crlb``; beside it the MRAC estimate's
``sigma / CRLB`` (its sigma the 95 % half-width / 1.96).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from dataclasses import replace

import numpy as np

from calib.crlb import delta_from_ratio, ratio_crlb
from calib.estimate import estimate_gains
from calib.lsq import estimate_lsq, estimate_lsq_runs, robust_sigma, run_data, wall_run_data
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from calib.sources import sonar_series
from replay.path import straight
from replay.scenarios import wall_config
from replay.sensors import WallSonarConfig
from replay.simulator import simulate
from replay.steering import SteeringConfig

RATIO = 1.004


def inlier_sigma(errors: np.ndarray) -> float:
    keep = np.abs(errors - np.median(errors)) <= 5 * robust_sigma(errors)
    return float(np.std(errors[keep]))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("n", nargs="?", type=int, default=40)
    parser.add_argument("--steer", type=float, default=None, help="steering period (s)")
    parser.add_argument("--distance", type=float, default=8.0, help="wall length (m)")
    parser.add_argument("--first-seed", type=int, default=0)
    args = parser.parse_args(argv)
    sonar = WallSonarConfig(noise_sigma=0.003, outlier_probability=0.05)
    steering = SteeringConfig(every=args.steer) if args.steer else None
    config = wall_config(RATIO, adapt=False, sonar=sonar, steering=steering)
    rows = []
    t_sim, t_lsq, t_mrac, t_general = [], [], [], []
    general = []
    for seed in range(args.first_seed, args.first_seed + args.n):
        start = time.perf_counter()
        result = simulate(config, (straight(args.distance, 0.4),), seed)
        t_sim.append(time.perf_counter() - start)
        run, robot = run_log_from_sim(result), robot_from_sim(result.config)
        start = time.perf_counter()
        data = wall_run_data(run, robot, mount_offset=sonar.mount_offset)
        est = estimate_lsq(data)
        t_lsq.append(time.perf_counter() - start)
        start = time.perf_counter()
        mounted = replace(robot, sonar=replace(robot.sonar, mount_offset=sonar.mount_offset))
        general.append(estimate_lsq_runs([run_data(run, mounted, sonar_series(run, mounted))]))
        t_general.append(time.perf_counter() - start)
        start = time.perf_counter()
        mrac = estimate_gains(run, robot)
        t_mrac.append(time.perf_counter() - start)
        theta = np.interp(data.meas_time, result.time, result.pose[:, 2])
        y = np.interp(data.meas_time, result.time, result.pose[:, 1])
        true_d = sonar.wall_offset - data.side * y - sonar.mount_offset * np.cos(theta)
        rows.append((data, est, mrac, data.theta - theta, data.distance - true_d))
    sigma_t = inlier_sigma(np.concatenate([r[3] for r in rows]))
    sigma_d = inlier_sigma(np.concatenate([r[4] for r in rows]))
    delta = delta_from_ratio(RATIO)
    bounds = [ratio_crlb(r[0], sigma_t, sigma_d, delta=delta) for r in rows]
    crlb = math.sqrt(np.mean([b.ratio_sigma**2 for b in bounds]))
    crlb_h = math.sqrt(np.mean([b.ratio_sigma_heading**2 for b in bounds]))
    err = np.array([r[1].ratio - RATIO for r in rows])
    rms = math.sqrt(float(np.mean(err**2)))
    mrac_err = np.array([r[2].ratio - RATIO for r in rows])
    mrac_rms = math.sqrt(float(np.mean(mrac_err**2)))
    covered = sum(r[1].ci95[0] <= RATIO <= r[1].ci95[1] for r in rows)
    mrac_covered = sum(r[2].ci95[0] <= RATIO <= r[2].ci95[1] for r in rows)
    est_sigma = math.sqrt(np.mean([r[1].sigma ** 2 for r in rows]))
    print(f"{args.n} runs, {args.distance:g} m, steering every {args.steer} s, ratio {RATIO}")
    print(f"true inlier noise: heading {sigma_t:.3e} rad, distance {sigma_d:.3e} m")
    print(f"lsq RMS error        {rms:.3e}   (mean error {err.mean():+.2e})")
    print(f"lsq reported sigma   {est_sigma:.3e}   (RMS over runs)")
    print(f"CRLB all information {crlb:.3e}   RMS / CRLB = {rms / crlb:.3f}")
    print(f"CRLB headings only   {crlb_h:.3e}   (x{crlb_h / crlb:.1f} the full bound)")
    print(f"lsq 95 % coverage    {covered}/{args.n}")
    print(f"MRAC RMS error       {mrac_rms:.3e}   MRAC / lsq = {mrac_rms / rms:.1f}")
    print(f"MRAC 95 % coverage   {mrac_covered}/{args.n}")
    g_err = np.array([g.ratio - RATIO for g in general])
    g_rms = math.sqrt(float(np.mean(g_err**2)))
    g_cov = sum(g.ci95[0] <= RATIO <= g.ci95[1] for g in general)
    g_soc = statistics.median(g.sigma_over_crlb for g in general)
    mrac_half = [(r[2].ci95[1] - r[2].ci95[0]) / 2 for r in rows]
    mrac_sigma = math.sqrt(np.mean([(h / 1.96) ** 2 for h in mrac_half]))
    print("general path (estimate_lsq_runs on the sonar series):")
    print(f"  ratio (mean)       {np.mean([g.ratio for g in general]):.6f}   (true {RATIO})")
    print(f"  RMS error          {g_rms:.3e}   RMS / CRLB = {g_rms / crlb:.3f}")
    print(f"  95 % coverage      {g_cov}/{args.n}   median sigma_over_crlb {g_soc:.3f}")
    print(f"  refused            {sorted({m for g in general for m in g.refused})}")
    print(
        f"MRAC sigma           {mrac_sigma:.3e}   MRAC sigma / CRLB = {mrac_sigma / crlb:.1f}"
        f"   (/ headings-only CRLB {mrac_sigma / crlb_h:.1f})"
    )
    print(
        f"median times: simulate {statistics.median(t_sim) * 1e3:.0f} ms, lsq "
        f"{statistics.median(t_lsq) * 1e3:.1f} ms (with data extraction), general "
        f"{statistics.median(t_general) * 1e3:.1f} ms, MRAC estimate "
        f"{statistics.median(t_mrac) * 1e3:.1f} ms"
    )


if __name__ == "__main__":
    main()

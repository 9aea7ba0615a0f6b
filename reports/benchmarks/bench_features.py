"""Feature extraction speed: trajectories featurised per second on one core, batched vs one at a
time, and the batched signal features vs one scipy call per signal.

Inputs are deterministic synthetic candidates (smooth random joint-space paths of 30-70
waypoints, item poses from the rigid grasp), so the figure measures the features alone, not the
planner. Everything runs in this one process, i.e. on one core.
"""

from __future__ import annotations

import numpy as np

from coactive.reports.bench import BenchResult, timeit

N_TRAJ = 80
"""Candidates per task at the paper's scale."""
TASK_ID = "e01-eggs"


def _candidates(task, arm, n: int, seed: int):
    from coactive.simulation.trajectory import Trajectory

    g = np.random.default_rng(seed)
    out = []
    for i in range(n):
        a, b = g.uniform(arm.lower, arm.upper), g.uniform(arm.lower, arm.upper)
        m = 30 + (i % 41)
        s = np.linspace(0.0, 1.0, m)[:, None]
        q = np.clip(
            a * (1 - s) + b * s + 0.2 * np.sin(np.pi * s) * g.normal(size=7), arm.lower, arm.upper
        )
        out.append(
            Trajectory(
                f"{task.task_id}/{i}",
                task.task_id,
                task.arm,
                q,
                np.linspace(0.0, 3.0 + i % 3, m),
                arm.item_poses(q, task),
                "RRT",
                seed,
            )
        )
    return out


def _signal_features_one_call_per_signal(poses: np.ndarray, vertical: np.ndarray) -> np.ndarray:
    """The baseline: the same PSD/spectrogram features, one scipy call per short signal."""
    from scipy.signal import spectrogram, welch

    from coactive.simulation.features import PSD_REF, WELCH_KWARGS, item_vertical_axes

    b, t, _ = poses.shape
    per = t // 3
    nperseg = max(4, per // 2)
    out = np.empty((b, 3 * 8 + 6))
    for i in range(b):
        axes = item_vertical_axes(poses[i, :, 3:])
        dev = np.arccos(np.clip(axes @ axes[-1], -1, 1))
        signals = [poses[i, :, 0], poses[i, :, 1], poses[i, :, 2], dev]
        col = 0
        for p in range(3):
            for sig in signals:
                _, psd = welch(
                    sig[p * per : (p + 1) * per],
                    nperseg=nperseg,
                    noverlap=nperseg // 2,
                    **WELCH_KWARGS,
                )
                nondc = psd[1:]
                half = (nondc.size + 1) // 2
                out[i, col] = np.log1p(max(nondc[:half].mean(), 0.0) / PSD_REF)
                out[i, col + 1] = np.log1p(max(nondc[half:].mean(), 0.0) / PSD_REF)
                col += 2
        _, _, sxx = spectrogram(
            vertical[i],
            fs=1.0,
            window="hann",
            nperseg=per,
            noverlap=0,
            detrend="linear",
            scaling="density",
        )
        nondc = sxx[1:]
        half = (nondc.shape[0] + 1) // 2
        cells = np.concatenate([nondc[:half].mean(axis=0), nondc[half:].mean(axis=0)])
        out[i, col:] = np.log1p(np.maximum(cells, 0.0) / PSD_REF)
    return out


def _signal_features_batched(poses: np.ndarray, vertical: np.ndarray) -> np.ndarray:
    from coactive.simulation.features import object_environment_features, object_trajectory_features

    z = np.zeros_like(vertical)
    obj = object_trajectory_features(poses)
    env = object_environment_features(vertical, z, z, z)
    bands = obj[:, :27].reshape(-1, 3, 9)[:, :, 1:].reshape(-1, 24)
    return np.concatenate([bands, env[:, 14:]], axis=1)


def run() -> list[BenchResult]:
    from coactive.simulation.catalogue import BASE_TASKS
    from coactive.simulation.features import featurize, featurize_one, resample
    from coactive.simulation.robot import BaxterArm
    from coactive.simulation.world import World

    task = next(t for t in BASE_TASKS if t.task_id == TASK_ID)
    arm = BaxterArm(task.arm)
    scene = World(task, arm).scene
    trajs = _candidates(task, arm, N_TRAJ, seed=0)
    featurize(task, trajs[:2], arm=arm, scene=scene)  # warm imports

    batched_s = timeit(lambda: featurize(task, trajs, arm=arm, scene=scene), min_time=2.0)
    single_s = timeit(
        lambda: [featurize_one(task, tr, arm=arm, scene=scene) for tr in trajs], min_time=2.0
    )
    batched_rate, single_rate = N_TRAJ / batched_s, N_TRAJ / single_s
    ratio = batched_rate / single_rate

    _, poses = resample(trajs)
    vertical = scene.vertical_clearance(poses.reshape(-1, 7)).reshape(poses.shape[0], -1)
    a, b = (
        _signal_features_batched(poses, vertical),
        _signal_features_one_call_per_signal(poses, vertical),
    )
    if not np.allclose(a, b, rtol=1e-6, atol=1e-5):
        raise RuntimeError("batched and per-signal spectral features disagree")
    sig_batched = timeit(lambda: _signal_features_batched(poses, vertical), min_time=1.0)
    sig_single = timeit(lambda: _signal_features_one_call_per_signal(poses, vertical), min_time=1.0)
    sig_ratio = sig_single / sig_batched

    per_task_s = batched_s
    return [
        BenchResult(
            "featurize, batched per task",
            batched_rate,
            "traj/s/core",
            baseline_name="one at a time",
            baseline_value=single_rate,
            ratio=ratio,
            target="batched faster than one at a time",
            met=ratio > 1.0,
            note=f"{N_TRAJ} candidates of {TASK_ID}, {1e3 * batched_s / N_TRAJ:.2f} ms/traj",
        ),
        BenchResult(
            "featurize, paper scale on one core",
            16 * per_task_s,
            "s",
            target="16 x 80 well within 30 s (features only)",
            met=16 * per_task_s < 10.0,
            note="16 tasks x 80 candidates, extrapolated from one task",
        ),
        BenchResult(
            "spectral features, one batched scipy call",
            N_TRAJ / sig_batched,
            "traj/s",
            baseline_name="one scipy call per signal",
            baseline_value=N_TRAJ / sig_single,
            ratio=sig_ratio,
            target="ratio >= 30",
            met=sig_ratio >= 30.0,
            note=f"{N_TRAJ} trajectories x (4 signals x 3 parts + 1 spectrogram)",
        ),
    ]


__all__ = ["run"]

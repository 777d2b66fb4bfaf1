"""Synthetic RobotX 2018 logs: scenes, vessel motion, lidar ray casting, log + task + truth output.

Entry point: `synthesize(scene_name, out_path, fmt=..., seed=..., duration_s=..., ins_noise=...)`.
Heavy imports (open3d, rosbags, mcap) happen inside the functions that need them.
"""

from __future__ import annotations

from eval.synth.generate import (
    LOG_START_NS,
    SynthResult,
    synthesize,
    tasks_path_for_output,
    true_motion,
)
from eval.synth.scenes import SCENES, Scene, get_scene

__all__ = [
    "LOG_START_NS",
    "SCENES",
    "Scene",
    "SynthResult",
    "get_scene",
    "synthesize",
    "tasks_path_for_output",
    "true_motion",
]

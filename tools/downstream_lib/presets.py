"""The benchmark's presets: every seed and setting a run depends on (written into results.json).

A preset is fixed before anything is trained: the same steps, schedule, batch and seeds for
every condition; nothing here is chosen after seeing a result.
"""

from __future__ import annotations

from typing import Any

# ringaug settings every database of the benchmark is built and sampled with (a TOML file under
# the run's folder): the working width of the model's input (the views are never resampled
# twice), and the object-model size floor scaled with it (200 points at 800 px ≈ 32 at 320 px).
COMMON_TOML = """
[build]
working_width_px = {width}
min_object_points = {min_points}
sparse_full_percent = {sparse_full_percent}

[export]
size = "{size}"
"""

PRESETS: dict[str, dict[str, Any]] = {
    "smoke": {
        "synth": {"scale": 0.25, "train_seeds": [7101, 7102], "train_frames": 5,
                  "val_seeds": [7201], "val_frames": 5},
        "size": "128x320",
        "sparse_full_percent": 10.0,
        "cache_epochs": {"full": 2, "pretrain": 1, "finetune": 1},
        "data_seed": 11,
        "train": {"steps": 70, "batch": 2, "lr": 3e-3, "weight_decay": 1e-4, "warmup": 10,
                  "width": 16, "threads": 2, "pretrain_share": 0.5},
        "conditions": {"full": ["B", "R"], "sparse": []},
        "seeds": [0],
        "blank": False,
        "online_samples": 8,
    },
    "full": {
        "synth": {"scale": 0.25, "train_seeds": [8101, 8102, 8103, 8104], "train_frames": 20,
                  "val_seeds": [8201, 8202], "val_frames": 20},
        "size": "128x320",
        "sparse_full_percent": 10.0,
        "cache_epochs": {"full": 10, "pretrain": 5, "finetune": 5},
        "data_seed": 11,
        "train": {"steps": 700, "batch": 4, "lr": 3e-3, "weight_decay": 1e-4, "warmup": 40,
                  "width": 16, "threads": 2, "pretrain_share": 0.5},
        "conditions": {"full": ["B", "R"], "sparse": ["B", "R", "I", "P"]},
        "seeds": [0, 1, 2],
        "blank": True,
        "online_samples": 40,
    },
}

# The baseline's image augmentations (PETR's defaults at half resolution, flip off): one resize
# ratio per ring around 1, a random crop back to the input size, a global rotation about z of
# up to 22.5 degrees and a global scale of 0.95-1.05.
PETR_AUG = {"ratio_range": (0.88, 1.12), "rot_range": 0.3925, "scale_range": (0.95, 1.05)}

# ringaug's side of each condition: which database and stage(s), and the [recompose] overrides.
#   R: as shipped (insertion, rig perturbation, raw/empty mix; the two sparse stages);
#   I: insertion only (rig off);  P: rig perturbation only (no insertion, raw scenes).
RINGAUG_CONDITIONS: dict[str, str] = {
    "R": "",
    "I": "[recompose.rig]\nenabled = false\n",
    "P": "[recompose]\nmin_objects = 0\nmax_objects = 0\nr_empty = 0.0\n",
}


def describe(name: str) -> dict[str, Any]:
    p = PRESETS[name]
    return {"preset": name, **p, "petr_aug": PETR_AUG, "ringaug_overrides": RINGAUG_CONDITIONS}

"""Regenerate ``calibration.json``: a self-calibration data set of a ROMP whose exit points are
off by up to 10 mm (seeded), 30 poses with levelled orientations, encoder changes without noise.

    python examples/data/make_calibration_data.py

It identifies well with ``known_orientations`` (the orientations are measured): every exit
point coordinate is determined, so ``cdpr calibrate ROBOT --data examples/data/calibration.json
--known-orientations --apply`` makes the next robot version.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from models.presets import preset
from solvers.estimation.calibration import DEFAULT_FIXED, parse_fixed
from solvers.estimation.calibration_sim import simulate_calibration_data

OUT = Path(__file__).with_name("calibration.json")


def main() -> None:
    base = preset("romp")
    exit_points = np.array(base.exit_points, dtype=float)
    delta = np.random.default_rng(1).uniform(-0.01, 0.01, exit_points.shape)
    delta.ravel()[list(parse_fixed(DEFAULT_FIXED, base.m))] = 0.0  # they define the frame
    true_robot = replace(base, exit_points=exit_points + delta)
    data = simulate_calibration_data("M1", robot=true_robot, seed=3).data
    assert data.exit_points_guess is not None

    def rounded(a: np.ndarray) -> list:
        return np.round(np.asarray(a, dtype=float), 9).tolist()

    body = {
        "delta_lengths": rounded(data.delta_lengths),
        "pose_guesses": rounded(data.pose_guesses),
        "initial_lengths_guess": rounded(data.initial_lengths_guess),
        "exit_points_guess": rounded(data.exit_points_guess),
    }
    OUT.write_text(json.dumps(body, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {OUT.name}: {len(body['delta_lengths'])} poses")


if __name__ == "__main__":
    main()

"""Cross-check of the PF ATE against evo's `evo_ape tum GT EST` (no alignment, translation).

The venv with evo is made by tools/evo_venv.sh; the test runner passes its path in
SATLOC_EVO_VENV. Set but broken, the test fails; unset (pytest run by hand), it skips.
The case is planar (z = 0), since evo's translation APE is 3D and ours is horizontal.
"""
import json
import math
import os
import subprocess
import zipfile

import numpy as np
import pytest

from satloc import evaluation as ev
from satloc.tum import Trajectory, read_tum, write_tum, yaw_quaternions

VENV = os.environ.get("SATLOC_EVO_VENV")


def planar_case(rng, n=800):
    """A curvy planar ground truth and a noisy estimate with jittered stamps and gaps."""
    stamps = 10.0 + np.arange(n) * 0.1
    x = np.arange(n) * 1.2
    y = 30 * np.sin(x / 90)
    yaw = np.arctan2(np.gradient(y), np.gradient(x))
    gt = Trajectory(stamps, np.column_stack([x, y, np.zeros(n)]), yaw_quaternions(yaw))
    keep = np.ones(n, bool)
    keep[rng.choice(n, 12, replace=False)] = False
    noise = rng.normal(0, 0.8, size=(n, 2)) + [0.7, -0.4]
    est = Trajectory(stamps[keep] + rng.uniform(-0.003, 0.003, keep.sum()),
                     np.column_stack([x + noise[:, 0], y + noise[:, 1], np.zeros(n)])[keep],
                     yaw_quaternions(yaw + rng.normal(0, 0.02, n))[keep])
    return gt, est


@pytest.mark.skipif(not VENV, reason="SATLOC_EVO_VENV is not set (tools/evo_venv.sh makes the venv; "
                                     "the test runner sets it)")
def test_ate_agrees_with_evo_ape(tmp_path):
    evo_ape = os.path.join(VENV, "bin", "evo_ape")
    assert os.access(evo_ape, os.X_OK), f"SATLOC_EVO_VENV={VENV} has no bin/evo_ape: run tools/evo_venv.sh"
    gt, est = planar_case(np.random.default_rng(11))
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", est)
    home = tmp_path / "home"  # evo writes its settings under $HOME/.evo
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYENV_VERSION")}
    r = subprocess.run([evo_ape, "tum", str(tmp_path / "gt.tum"), str(tmp_path / "est.tum"),
                        "--save_results", str(tmp_path / "ape.zip"), "--no_warnings"],
                       capture_output=True, text=True, env=dict(env, HOME=str(home), MPLBACKEND="Agg"),
                       timeout=300)
    assert r.returncode == 0, f"evo_ape failed:\n{r.stdout}\n{r.stderr}"
    with zipfile.ZipFile(tmp_path / "ape.zip") as z:
        stats = json.loads(z.read("stats.json"))

    ours = ev.pf_metrics(read_tum(tmp_path / "gt.tum"), read_tum(tmp_path / "est.tum"), "known")[0]
    assert ours["ate_rmse_m"] > 0.9  # the case is not trivial
    assert ours["ate_rmse_m"] == pytest.approx(stats["rmse"], rel=0.01)
    assert ours["max_error_m"] == pytest.approx(stats["max"], rel=0.01)
    # And both agree with the known noise: rmse of N(0, 0.8) plus a (0.7, -0.4) offset.
    assert ours["ate_rmse_m"] == pytest.approx(math.sqrt(2 * 0.8 ** 2 + 0.7 ** 2 + 0.4 ** 2), rel=0.05)

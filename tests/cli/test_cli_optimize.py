"""``symplatoon optimize`` with a spacing policy and an uncertainty set: the options, their refusals (one line, exit 2),
the JSON keys, the gains file's record of its constraints, and the pipeline a practitioner runs (optimize, then
``critical --gains --hdv-delay``, then an independent evaluation of the saved A, B, K)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symplatoon.cli import main


@pytest.mark.parametrize("argv, message", [
    (["--max-time-gap", "0"], "--max-time-gap must be > 0; got 0"),
    (["--max-time-gap", "-1"], "--max-time-gap must be > 0; got -1"),
    (["--max-time-gap", "wide"], "--max-time-gap must be seconds or 'none'; got 'wide'"),
    (["--max-time-gap", "nan"], "--max-time-gap must be finite; got nan"),
    (["--robust-delay", "-0.1"], "--robust-delay must be >= 0; got -0.1"),
    (["--robust", "0"], "--robust must be > 0; got 0"),
    (["--robust", "100"], "--robust must be < 100; got 100"),
    (["--cav-delay", "-1"], "--cav-delay must be >= 0; got -1"),
    (["--robust-delay", "0.1", "--robust-delay", "0.2"], "given twice"),
])
def test_bad_options_are_one_line_errors(argv, message, capsys):
    assert main(["optimize", "--topology", "MSL", "--mps", "2", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("symplatoon: error:") and message in err and err.count("\n") == 1, err


def _gap_peak(A, H, m):
    """sup_w max_i |S_i(jw)| of the saved matrices on a dense grid plus 0, refined by golden sections."""
    import scipy.optimize

    n = A.shape[0]

    def magnitude(i, w):
        return abs(np.linalg.solve(1j * w * np.eye(n) - A, H)[2 * i, 0])

    omega = np.concatenate(([0.0], np.logspace(-4, 2, 2000)))
    best = 0.0
    for i in range(m):
        values = np.array([magnitude(i, w) for w in omega])
        j = int(values.argmax())
        best = max(best, values[j])
        if 0 < j < omega.size - 1:
            found = scipy.optimize.minimize_scalar(lambda w: -magnitude(i, w), bounds=(omega[j - 1], omega[j + 1]),
                                                   method="bounded", options={"xatol": 1e-12})
            best = max(best, -found.fun)
    return best


@pytest.mark.slow
def test_optimize_with_a_time_gap_and_delays_then_critical_and_the_saved_matrices_agree(tmp_path, capsys):
    out = tmp_path / "mpf2"
    assert main(["optimize", "--topology", "MPF", "--mps", "2", "--starts", "1", "--max-time-gap", "1.2",
                 "--robust-delay", "0.2", "--out", str(out), "--json", "--no-progress"]) == 0
    payload = json.loads(capsys.readouterr().out)
    for key in ("time_gap", "max_time_gap", "robust_delay", "robust_percent", "worst_case_critical_penetration",
                "critical_penetration", "lqr_worst_case_critical_penetration", "worst_case", "delays"):
        assert key in payload, key
    assert payload["max_time_gap"] == 1.2 and payload["robust_delay"] == 0.2 and payload["robust_percent"] is None
    worst = payload["worst_case_critical_penetration"]
    assert payload["critical_penetration"] <= worst < payload["lqr_worst_case_critical_penetration"]
    for tau in ("0", "0.1", "0.2"):
        assert main(["critical", "--topology", "MPF", "--mps", "2", "--gains", str(out / "gains.json"),
                     "--hdv-delay", tau, "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["critical_penetration"] <= worst
    saved = json.loads((out / "gains.json").read_text())
    assert saved["metadata"]["max_time_gap"] == 1.2 and saved["metadata"]["robust_delay"] == 0.2
    (platoon,) = saved["platoons"]
    A, B, K = (np.array(platoon[k], dtype=float) for k in ("A", "B", "gain"))
    H = np.zeros((A.shape[0], 1))
    H[0, 0], H[1, 0] = 1.0, platoon["linearization"]["alpha3"]  # the front HDV: ds/dt = v_lead - v, a3 v_lead
    closed = A - B.reshape(-1, 1) @ K.reshape(1, -1)
    assert np.max(np.linalg.eigvals(closed).real) <= -saved["metadata"]["margin"]
    assert _gap_peak(closed, H, A.shape[0] // 2) <= 1.2
    assert payload["time_gap"]["2"] == pytest.approx(_gap_peak(closed, H, 2), rel=1e-8)


@pytest.mark.slow
def test_text_output_names_the_policy_and_the_worst_case(capsys):
    assert main(["optimize", "--topology", "MSL", "--mps", "2", "--starts", "1", "--robust-delay", "0.1",
                 "--max-time-gap", "none", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "worst case over HDV delays 0..0.1 s = 0.0" in out and "(no bound)" in out
    assert "time gaps (largest gap deviation per m/s): " in out

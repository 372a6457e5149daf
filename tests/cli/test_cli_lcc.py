"""``symplatoon lcc`` and ``symplatoon region``: JSON keys, files, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from symplatoon.cli import main

OVM_LCC = ["--hdv-param", "s_min=5", "--hdv-param", "s_max=35"]
REGION = ["region", "--ahead", "2", "--behind", "2", "--vary", "-2", "--mu-range", "-10", "10", "--k-range", "-10",
          "10", "--step", "0.5"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_lcc_json_gives_the_done_when_peak(capsys):
    code, out, err = run(capsys, "lcc", "--ahead", "2", "--behind", "2", "--gain", "-2:1:-1", *OVM_LCC, "--json")
    assert code == 0 and err == ""
    payload = json.loads(out)
    assert {"peak_magnitude", "peak_db", "peak_frequency", "magnitude_bounded", "plant_stable", "string_stable",
            "spectral_abscissa"} <= set(payload)
    assert payload["peak_magnitude"] == pytest.approx(1.051334, abs=5e-7)
    assert payload["peak_db"] == 20.0 * math.log10(payload["peak_magnitude"])
    assert payload["peak_frequency"] == pytest.approx(0.3764, abs=5e-5)
    assert payload["magnitude_bounded"] is False and payload["plant_stable"] is True
    assert payload["string_stable"] is False
    assert payload["gains"] == [{"id": -2, "mu": 1.0, "k": -1.0}]


def test_lcc_text(capsys):
    code, out, _ = run(capsys, "lcc", "--ahead", "2", "--behind", "2")
    assert code == 0 and "peak |G(jw)|      = 1.126883 at 0.4512 rad/s" in out
    assert "  magnitude bounded = False\n" in out and "  plant stable      = True (" in out
    assert "  string stable     = False (magnitude bounded and plant stable)\n" in out


def test_region_text(capsys):
    code, out, _ = run(capsys, *REGION, "--no-progress")
    assert code == 0
    assert "  magnitude bounded     0.0428\n  plant stable          1.0000\n  string stable (both)  0.0428\n" in out


def test_region_json_and_files(capsys, tmp_path):
    code, out, err = run(capsys, *REGION, "--out", str(tmp_path / "maps"), "--json", "--no-progress")
    assert code == 0 and err == ""  # no bar with --no-progress (tests/test_cli_options.py: the bar without it)
    payload = json.loads(out)
    assert {"magnitude_bounded_fraction", "plant_stable_fraction", "both_fraction", "string_stable_fraction", "points",
            "seconds"} <= set(payload)
    assert payload["points"] == 41 * 41 and payload["plant_stable_fraction"] == 1.0
    assert payload["string_stable_fraction"] == payload["both_fraction"]
    data = np.load(tmp_path / "maps" / "region.npz")
    assert data["mu"][0] == -10 and data["mu"][-1] == 10 and data["magnitude_bounded"].shape == (41, 41)
    assert data["magnitude_bounded"].mean() == pytest.approx(payload["magnitude_bounded_fraction"])
    assert data["string_stable"].mean() == pytest.approx(payload["string_stable_fraction"])
    assert (tmp_path / "maps" / "region.png").stat().st_size > 1000
    assert sorted(p.name for p in (tmp_path / "maps").iterdir()) == ["region.npz", "region.png"]  # no temporaries


@pytest.mark.parametrize("argv, message", [
    (["lcc", "--ahead", "2", "--behind", "2", "--gain", "3:1:0"], "vehicle id 3 is outside the platoon"),
    (["lcc", "--ahead", "2", "--behind", "2", "--gain", "-3:1:0"], "vehicle id -3 is outside the platoon"),
    (["lcc", "--ahead", "2", "--behind", "2", "--gain", "x:1:0"], "the vehicle id must be an integer"),
    (["lcc", "--ahead", "2", "--behind", "2", "--gain", "1:1"], "--gain expects ID:MU:K"),
    (["lcc", "--ahead", "2", "--behind", "2", "--gain", "1:a:0"], "MU must be a number"),
    (["lcc", "--ahead", "2", "--behind", "2", "--gain", "1:1:nan"], "K must be finite"),
    (["lcc", "--ahead", "2", "--behind", "2", "--gain", "1:1:0", "--gain", "1:0:0"], "vehicle 1 is given twice"),
    (["lcc", "--ahead", "0", "--behind", "0"], "--ahead + --behind must be >= 1"),
    (["lcc", "--ahead", "-1", "--behind", "2"], "--ahead must be >= 0"),
    (REGION[:6] + ["3"] + REGION[7:], "--vary 3: outside the platoon"),
    (REGION + ["--gain", "-2:1:0"], "is the varied vehicle"),
    (REGION[:8] + ["1", "1"] + REGION[10:], "--mu-range: expected LO < HI"),
    (REGION[:8] + ["1", "-1"] + REGION[10:], "--mu-range: expected LO < HI"),
    (REGION[:11] + ["5", "-5"] + REGION[13:], "--k-range: expected LO < HI"),
    (REGION[:-1] + ["0"], "the step must be > 0"),
    (REGION[:-1] + ["-0.1"], "the step must be > 0"),
    (REGION[:-1] + ["0.001"], "more than 1e+08; pass --force"),
])
def test_bad_specifications_are_one_line_and_exit_2(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("symplatoon: error:") and message in err


def test_a_bad_output_folder_fails_before_the_work(capsys, tmp_path):
    (tmp_path / "file").write_text("x")
    code, _, err = run(capsys, *REGION, "--out", str(tmp_path / "file"))
    assert code == 2 and "--out must be a folder" in err

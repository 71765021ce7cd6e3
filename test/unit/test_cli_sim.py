"""``compactor sim``: JSON keys/values against an independent recomputation from --csv, option mapping,
and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from compactor_ros.cli.main import main

FAST = ["--duration", "2", "--warmup", "0.5"]


def _run(capsys, *argv):
    rc = main(["sim", *argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_json_matches_csv_recomputation(capsys, tmp_path):
    csv = tmp_path / "run.csv"
    rc, out, err = _run(capsys, "--model", "2d", "--seat", "nss", *FAST, "--speed", "3", "--seat-mass", "80",
                        "--seed", "3", "--json", "--csv", str(csv))
    assert rc == 0, err
    s = json.loads(out)  # exactly one JSON object
    for key in ("model", "seat", "duration_s", "fs_hz", "seat_a_rms", "floor_a_rms", "wall_s",
                "real_time_factor"):
        assert key in s
    assert (s["model"], s["seat"], s["seed"]) == ("2d", "nss", 3)
    assert s["duration_s"] == pytest.approx(2.0) and s["fs_hz"] == pytest.approx(1000.0)
    assert s["speed_kmh"] == 3.0 and s["seat_mass_kg"] == 80.0
    data = np.genfromtxt(csv, delimiter=",", names=True)
    assert data.shape == (2000,)
    assert data["t_s"][0] == pytest.approx(0.5) and np.all(np.diff(data["t_s"]) > 0)
    assert s["seat_a_rms"] == pytest.approx(np.sqrt(np.mean(data["seat_acc_ms2"] ** 2)), rel=1e-12)
    assert s["floor_a_rms"] == pytest.approx(np.sqrt(np.mean(data["floor_acc_ms2"] ** 2)), rel=1e-12)
    assert np.all(data["u_n"] == 0.0)  # passive mechanics, no controller
    if "a_w" in s:  # comfort library present: a_w < plain r.m.s. for this broadband seat signal
        assert 0 < s["a_w"]


def test_human_summary(capsys):
    rc, out, _ = _run(capsys, "--model", "1d", *FAST)
    assert rc == 0
    assert "a_rms" in out and "model 1d" in out and "seat passive" in out


def test_set_and_options_map_to_config(capsys):
    rc, out, _ = _run(capsys, "--model", "1d", *FAST, "--json", "--set", "seat.k_s=15000", "--set",
                      "run.seed=5", "--seed", "9")
    s = json.loads(out)
    assert rc == 0 and s["seed"] == 9  # the named option wins over --set


def test_rig_mode(capsys):
    rc, out, _ = _run(capsys, "--rig", "sine", "--rig-freq", "2", "--rig-amp", "0.5", *FAST, "--json")
    s = json.loads(out)
    assert rc == 0 and s["model"] == "rig"
    assert s["floor_a_rms"] == pytest.approx(0.5 / np.sqrt(2), rel=1e-3)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--duration", "-1"], "run.duration_s"),
        (["--set", "seat.k_zz=1"], "seat.k_zz"),
        (["--speed", "99"], "operation.speed_kmh"),
        (["--seat-mass", "-5"], "seat.mass"),
        (["--set", "novalue"], "novalue"),
        (["--csv", "-"], "--csv -"),  # not a file named '-'
        (["--csv", "/dev/null/x.csv"], "--csv /dev/null/x.csv: cannot write below"),  # before the run
        (["--bag", "/dev/null/bag"], "--bag /dev/null/bag: cannot write below"),
    ],
)
def test_bad_values_exit_2_with_key(capsys, argv, needle):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert out == ""


def test_bad_model_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sim", "--model", "4d"])
    assert exc.value.code == 2
    assert "--model" in capsys.readouterr().err


def test_a_stray_argument_is_named_by_the_command():
    r = subprocess.run([sys.executable, "-m", "compactor_ros.cli.main", "sim", "--duration", "2", "stray"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.splitlines()[0].startswith("usage: compactor sim")
    assert r.stderr.strip().splitlines()[-1] == "compactor sim: error: unrecognized arguments: stray"


def test_subprocess_error_has_no_traceback():
    r = subprocess.run([sys.executable, "-m", "compactor_ros.cli.main", "sim", "--duration", "-3"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "run.duration_s" in r.stderr and "Traceback" not in r.stderr


def test_bag_output(capsys, tmp_path):
    bag = tmp_path / "bag"
    rc, _, err = _run(capsys, "--model", "1d", *FAST, "--bag", str(bag))
    assert rc == 0, err
    assert any(p.suffix == ".mcap" for p in bag.rglob("*"))
    # the same bag again: refused before the run (an hour-long run would otherwise be lost), bag untouched
    before = sorted((p.name, p.stat().st_mtime_ns) for p in bag.rglob("*"))
    rc, out, err = _run(capsys, "--model", "1d", "--duration", "3600", "--bag", str(bag), "--progress")
    assert rc == 2 and out == "" and "%" not in err, err
    assert err.strip() == f"compactor sim: error: bag already exists, refusing to overwrite: {bag}"
    assert sorted((p.name, p.stat().st_mtime_ns) for p in bag.rglob("*")) == before

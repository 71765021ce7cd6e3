"""Daily exposure (comfort/exposure.py, ``compactor exposure``) against hand-computed cases.

Every expected number is written out as the arithmetic of EU 2002/44/EC Annex B / the HSE calculator:
A(8) = k sqrt(sum a_w^2 T / 8 h), VDV_day = (sum (k VDV_i (T_i/t_i)^(1/4))^4)^(1/4), eVDV = 1.4 a_w T^(1/4).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from compactor_ros.cli.exposure import parse_duration_h, parse_task
from compactor_ros.cli.main import main
from compactor_ros.comfort.exposure import Task, daily_exposure, time_to_reach
from compactor_ros.errors import ConfigError

EU = {"eav": 0.5, "elv": 1.15}


def test_one_task_eight_hours_is_its_own_a8():
    day = daily_exposure([Task("all day", 8.0, {"z": 0.5})], **EU)
    assert day.a8 == pytest.approx(0.5, rel=1e-15)          # 1.0 * 0.5 * sqrt(8/8)
    assert day.dominant_a8 == "z"
    d = day.to_dict()
    assert d["eu_action_exceeded"] is False                  # 0.5 is not above 0.5
    assert d["hours_to_a8_action"] == pytest.approx(8.0)     # 8 h (0.5/0.5)^2
    assert d["hours_to_a8_limit"] == pytest.approx(8.0 * (1.15 / 0.5) ** 2)   # 42.32 h


def test_two_tasks_combine_in_energy():
    # 0.8 m/s^2 for 3 h and 0.4 m/s^2 for 4 h: A(8) = sqrt((0.64*3 + 0.16*4)/8) = sqrt(2.56/8) = 0.565685
    day = daily_exposure([Task("compaction", 3.0, {"z": 0.8}), Task("travel", 4.0, {"z": 0.4})], **EU)
    assert day.a8 == pytest.approx(math.sqrt(0.32), rel=1e-12)
    assert day.axes["z"].partial_a8["compaction"] == pytest.approx(0.8 * math.sqrt(3 / 8))   # 0.489898
    assert day.axes["z"].partial_a8["travel"] == pytest.approx(0.4 * math.sqrt(4 / 8))       # 0.282843
    d = day.to_dict()
    assert d["eu_action_exceeded"] is True and d["eu_limit_exceeded"] is False
    # the mix scaled: 7 h (0.5 / 0.565685)^2 = 7 * 0.78125 = 5.46875 h
    assert d["hours_to_a8_action"] == pytest.approx(5.46875, rel=1e-12)
    # compaction alone reaches 0.5 after 8 h (0.5/0.8)^2 = 3.125 h
    row = next(t for t in d["tasks"] if t["name"] == "compaction")
    assert row["hours_to_a8_action"] == pytest.approx(3.125)


def test_dominant_axis_with_k_factors():
    # x: 1.4 * 0.4 = 0.56 > z 0.5 (8 h each): x dominates though its a_w is smaller
    day = daily_exposure([Task("t", 8.0, {"x": 0.4, "y": 0.1, "z": 0.5})], **EU)
    assert day.dominant_a8 == "x"
    assert day.a8 == pytest.approx(0.56, rel=1e-12)
    assert day.axes["z"].a8 == pytest.approx(0.5, rel=1e-12)
    assert day.axes["y"].a8 == pytest.approx(0.14, rel=1e-12)


def test_vdv_fourth_power_rule_and_total():
    # 10 m/s^1.75 over 1 h, done 16 h a day: 10 * 16^(1/4) = 20; a second task 12 over 30 min, done 30 min: 12
    day = daily_exposure([Task("a", 16.0, {}, vdv={"z": 10.0}, measured_s=3600.0),
                          Task("b", 0.5, {}, vdv={"z": 12.0}, measured_s=1800.0)], **EU)
    assert day.axes["z"].partial_vdv["a"] == pytest.approx(20.0, rel=1e-12)
    assert day.axes["z"].partial_vdv["b"] == pytest.approx(12.0, rel=1e-12)
    assert day.vdv == pytest.approx((20.0**4 + 12.0**4) ** 0.25, rel=1e-12)   # 20.77
    d = day.to_dict()
    assert d["eu_vdv_action_exceeded"] is True and d["eu_vdv_limit_exceeded"] is False
    # the mix (16.5 h) reaches 21 after 16.5 (21/20.77)^4 h
    assert d["hours_to_vdv_limit"] == pytest.approx(16.5 * (21.0 / day.vdv) ** 4, rel=1e-12)


def test_vdv_of_a_horizontal_axis_has_its_k_factor():
    day = daily_exposure([Task("t", 1.0, {}, vdv={"x": 5.0, "z": 6.0}, measured_s=3600.0)], **EU)
    assert day.axes["x"].vdv == pytest.approx(7.0, rel=1e-12)     # 1.4 * 5
    assert day.dominant_vdv == "x"                                 # 7 > 6


def test_evdv_when_no_vdv_is_given():
    # eVDV = 1.4 * a_w * T^(1/4): 1.0 m/s^2 for 1 h: 1.4 * 3600^(1/4) = 1.4 * 7.745967 = 10.844
    day = daily_exposure([Task("t", 1.0, {"z": 1.0})], **EU)
    assert day.vdv == pytest.approx(1.4 * 3600.0**0.25, rel=1e-12)
    assert day.axes["z"].vdv_estimated
    assert any("eVDV" in n for n in day.notes)


def test_time_to_reach():
    assert time_to_reach(0.25, 0.5, 8 * 3600.0, 2.0) == pytest.approx(32 * 3600.0)   # 8 h * 2^2
    assert time_to_reach(10.0, 20.0, 60.0, 4.0) == pytest.approx(960.0)              # 60 s * 2^4
    assert time_to_reach(0.0, 0.5, 3600.0, 2.0) == math.inf


def test_missing_axes_are_said():
    day = daily_exposure([Task("t", 2.0, {"z": 0.3}), Task("u", 2.0, {"x": 0.1, "y": 0.1, "z": 0.2})], **EU)
    notes = " ".join(day.notes)
    assert "axis x: not given for task(s) t" in notes


@pytest.mark.parametrize("tasks, msg", [
    ([], "no task"),
    ([Task("a", 5.0, {"z": 1.0}), Task("a", 1.0, {"z": 1.0})], "given twice"),
    ([Task("a", 20.0, {"z": 1.0}), Task("b", 5.0, {"z": 1.0})], "more than a day"),
])
def test_day_refusals(tasks, msg):
    with pytest.raises(ConfigError, match=msg):
        daily_exposure(tasks, **EU)


@pytest.mark.parametrize("kw, msg", [
    ({"hours": 0.0, "a_w": {"z": 1.0}}, "must be > 0 h"),
    ({"hours": 25.0, "a_w": {"z": 1.0}}, "exceeds 24 h"),
    ({"hours": 1.0, "a_w": {"q": 1.0}}, "not one of x, y, z"),
    ({"hours": 1.0, "a_w": {"z": -1.0}}, "finite value >= 0"),
    ({"hours": 1.0, "a_w": {}}, "needs an a_w or a VDV"),
    ({"hours": 1.0, "a_w": {}, "vdv": {"z": 3.0}}, "measured duration"),
])
def test_task_refusals(kw, msg):
    with pytest.raises(ConfigError, match=msg):
        Task("t", **kw)


def test_parse_duration_and_task():
    assert parse_duration_h("5", "d") == 5.0
    assert parse_duration_h("90min", "d") == 1.5
    assert parse_duration_h("1800s", "d") == 0.5
    with pytest.raises(ConfigError, match="not a duration"):
        parse_duration_h("5 days", "d")
    s = parse_task(["c", "5h", "aw=0.1,0.2,0.3", "vdv=1,2,3", "measured=10min"])
    assert s["a_w"] == {"x": 0.1, "y": 0.2, "z": 0.3} and s["vdv"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    assert s["measured_s"] == pytest.approx(600.0)
    with pytest.raises(ConfigError, match="unknown item"):
        parse_task(["c", "5h", "bogus=1"])
    with pytest.raises(ConfigError, match="needs NAME DURATION SOURCE"):
        parse_task(["c", "5h"])


def test_cli_json_values(capsys):
    rc = main(["exposure", "--task", "compaction", "3h", "aw=0.8", "--task", "travel", "4h", "aw=0.4",
               "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["a8"] == pytest.approx(math.sqrt(0.32), rel=1e-12)
    assert d["dominant_axis_a8"] == "z"
    assert d["eu_action_exceeded"] is True


def test_cli_one_line_errors(capsys):
    assert main(["exposure"]) == 2
    assert "no task" in capsys.readouterr().err
    assert main(["exposure", "--task", "x", "5h", "/nonexistent/file.csv"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such file" in err[0]


def test_cli_file_task_uses_the_analyze_record(tmp_path, capsys):
    """A CSV task: its a_w and VDV are those of ``compactor analyze``, scaled by the exposure arithmetic."""
    from compactor_ros.cli.analyze import analyze_file

    fs = 400.0
    t = np.arange(0.0, 60.0, 1.0 / fs)
    z = 9.81 + 0.7 * np.sin(2 * np.pi * 5.0 * t)
    p = tmp_path / "seat.csv"
    np.savetxt(p, np.column_stack([t, z]), delimiter=",", header="t,seat_z", comments="")
    rec = analyze_file(p)
    rc = main(["exposure", "--task", "c", "6h", str(p), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["axes"]["z"]["a8"] == pytest.approx(rec["a_w"] * math.sqrt(6.0 / 8.0), rel=1e-12)
    # the VDV measured over 60 s, scaled to 6 h: VDV (21600 / 60)^(1/4)
    assert d["axes"]["z"]["vdv"] == pytest.approx(rec["vdv"] * (6 * 3600.0 / rec["duration_s"]) ** 0.25,
                                                  rel=1e-12)
    assert d["inputs"]["c"]["file"] == str(p)


def test_cli_tasks_yaml(tmp_path, capsys):
    f = tmp_path / "day.yaml"
    f.write_text("tasks:\n  - {name: compaction, hours: 3, a_w_z: 0.8}\n  - {name: travel, hours: 4h, "
                 "a_w: {z: 0.4}}\n")
    assert main(["exposure", "--tasks", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["a8"] == pytest.approx(math.sqrt(0.32), rel=1e-12)


def test_an_invalid_input_withholds_the_days_eu_verdicts(tmp_path, capsys):
    """A clipped seat channel (SATURATED, invalid for the EU verdict of its record) withholds the day's."""
    fs = 500.0
    t = np.arange(0.0, 120.0, 1.0 / fs)
    z = 9.81 + np.clip(3.0 * np.sin(2 * np.pi * 4.0 * t), -2.0, 2.0)
    p = tmp_path / "clipped.csv"
    np.savetxt(p, np.column_stack([t, z]), delimiter=",", header="t,seat_z", comments="")
    assert main(["exposure", "--task", "c", "5h", str(p), "--json", "--strict"]) == 5
    d = json.loads(capsys.readouterr().out)
    assert d["valid"] is False and "SATURATED" in d["verdicts_withheld"]["eu"]
    assert d["eu_action_exceeded"] is None and d["a8"] > 0          # the number stays, the verdict goes
    # the times to reach the action and limit values are those verdicts in hours: withheld too, day and task
    times = ("hours_to_a8_action", "hours_to_a8_limit", "hours_to_vdv_action", "hours_to_vdv_limit")
    for where in (d, d["tasks"][0]):
        assert all(str(where[k]).startswith("not evaluated: SATURATED") for k in times), where
    assert main(["exposure", "--task", "c", "5h", str(p)]) == 0
    out = capsys.readouterr().out
    assert "not evaluated: SATURATED" in out and " h (> a day)" not in out and " min" not in out


def test_given_values_get_the_checks_a_record_gets(capsys: pytest.CaptureFixture[str]) -> None:
    """aw=50 (a peak, or cm/s²): VALUE_IMPLAUSIBLE, a warning (--strict: exit 5); a VDV measured over 5 s and
    scaled to 8 h: RECORD_TOO_SHORT, the EU verdicts withheld; measured over 5 min: no finding."""
    assert main(["exposure", "--task", "drive", "8h", "aw=50", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [w["code"] for w in d["warnings"]] == ["VALUE_IMPLAUSIBLE"] and d["valid"] is True
    assert d["a8"] == pytest.approx(50.0)  # the number is shown, flagged
    assert main(["exposure", "--task", "drive", "8h", "aw=50", "--strict"]) == 5
    capsys.readouterr()
    assert main(["exposure", "--task", "drive", "8h", "aw=0.5", "vdv=8", "measured=5s", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [w["code"] for w in d["warnings"]] == ["RECORD_TOO_SHORT"] and d["valid"] is False
    assert d["eu_vdv_action_exceeded"] is None and "eu" in d["verdicts_withheld"]
    assert main(["exposure", "--task", "drive", "8h", "aw=0.5", "vdv=8", "measured=5min", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["warnings"] == [] and d["eu_vdv_action_exceeded"] is True  # 8 (8 h / 5 min)^(1/4) = 25 > 9.1
    assert d["vdv"] == pytest.approx(8.0 * (8 * 3600 / 300) ** 0.25)

"""Parameter registry and .parm files."""

from __future__ import annotations

from pathlib import Path

import pytest

from autopilot.links.mavlink.params import ParamService
from autopilot.links.parm_file import ParamFileError, load_parm, parse_parm, save_parm
from autopilot.vehicle.param_registry import GROUPS, NAME_MAX, REGISTRY, ParamError, ParamSet
from tools.param_docs import render

ROOT = Path(__file__).resolve().parents[1]


def test_schema() -> None:
    for name, d in REGISTRY.items():
        assert len(name) <= NAME_MAX
        # the prefix is a group, or a group with an instance number as ArduPilot numbers its
        # buttons, outputs and relays (BTN12_FUNCTION, SERVO7_MIN, RELAY1_PIN)
        prefix = name.split("_", 1)[0]
        assert prefix in GROUPS or (prefix.rstrip("0123456789") in GROUPS
                                    and prefix[len(d.group):].isdigit()), name
        assert d.min <= d.default <= d.max
        assert d.unit and d.description


def test_shipped_file_holds_every_parameter_at_its_default() -> None:
    # params/vtec-u-iv.parm is the paper's configuration: Table 1, section 4.1, ERRATA 8-14.
    entries = parse_parm((ROOT / "params" / "vtec-u-iv.parm").read_text(), "vtec-u-iv.parm")
    values = {name: value for _, name, value in entries}
    assert set(values) == set(REGISTRY)
    for name, value in values.items():
        assert value == REGISTRY[name].default, name


def test_paper_values() -> None:
    p = ParamSet()
    assert p["MDL_XUDOT"] == 16.8374 and p["MDL_NRR"] == -2.2897
    assert p.axes("ASMC_BETA") == (1.5, 1.5, 1.5, 1.5, 1.4, 1.4)
    assert p.axes("ASMC_KA") == (0.1, 0.1, 0.1, 2.2, 0.3, 1.7)
    assert p["THR_MAX"] == 35.0 and p["SIM_DT"] == 0.01 and p["CUR_MODEL"] == 2


def test_set_rejects_unknown_and_out_of_range() -> None:
    p = ParamSet()
    with pytest.raises(ParamError, match="unknown parameter 'NOPE'"):
        p.set("NOPE", 1)
    beta_msg = r"ASMC_BETA_X: value 2.5 is out of range \[1.001, 1.999\]"
    with pytest.raises(ParamError, match=beta_msg):
        p.set("ASMC_BETA_X", 2.5)
    with pytest.raises(ParamError, match="not a finite number"):
        p.set("SIM_DT", float("nan"))
    with pytest.raises(ParamError, match="not one of 0=off, 1=constant, 2=paper"):
        p.set("CUR_MODEL", 1.5)
    assert p["ASMC_BETA_X"] == 1.5  # unchanged by the refused sets


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("SIM_DT 0.01\nFOO_BAR 3\n", r"x.parm:2: unknown parameter 'FOO_BAR'"),
        ("# c\n\nTHR_MAX 1e6\n", r"x.parm:3: THR_MAX: value 1e\+06 is out of range"),
        ("SIM_DT abc\n", r"x.parm:1: SIM_DT: 'abc' is not a number"),
        ("SIM_DT\n", r"x.parm:1: expected 'NAME VALUE'"),
        ("SIM_DT inf\n", r"x.parm:1: SIM_DT: value inf is not a finite number"),
    ],
)
def test_bad_files_name_file_line_and_parameter(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "x.parm"
    f.write_text(text)
    with pytest.raises(ParamFileError, match=message):
        load_parm(f, ParamSet())


def test_formats_and_round_trip(tmp_path: Path) -> None:
    f = tmp_path / "a.parm"
    f.write_text("SIM_DT,0.005   # Mission Planner style\nASMC_K2_Z   0.4\n")
    p = load_parm(f, ParamSet())
    assert p["SIM_DT"] == 0.005 and p["ASMC_K2_Z"] == 0.4
    out = tmp_path / "b.parm"
    save_parm(out, p, header="saved by test")
    assert load_parm(out, ParamSet()) == p
    assert not (tmp_path / "b.parm.tmp").exists()


def test_param_reference_is_current() -> None:
    # params/README.md is generated from the registry (STYLE 3); regenerate with
    # `python -m tools.param_docs`.
    assert (ROOT / "params" / "README.md").read_text() == render()


def test_a_corrupt_user_parameter_file_falls_back_to_the_last_good_copy(tmp_path) -> None:
    user = tmp_path / "params.parm"
    svc = ParamService(ParamSet(), user, lambda p: None)
    assert svc.set("MIS_SPEED", 0.3) is None
    assert svc.set("MIS_SPEED", 0.4) is None  # the 0.3 file is now the backup
    assert "MIS_SPEED" in (tmp_path / "params.parm.bak").read_text()
    user.write_text("MIS_SPEED 0.4\nMIS_ACC")  # half-written (power cut while saving)
    again = ParamService(ParamSet(), user, lambda p: None)
    assert again.params["MIS_SPEED"] == 0.3  # the last good copy
    assert again.load_error is not None and "using the last good copy params.parm.bak" in \
        again.load_error and "params.parm:2" in again.load_error
    user.unlink()  # a crash between keeping the backup and writing the new file
    assert ParamService(ParamSet(), user, lambda p: None).params["MIS_SPEED"] == 0.3

"""Tests of the motor catalogue (SPEC §3, Table 2) and its loader."""

import csv
import dataclasses
import math

import pytest

from ascent_jax.model import Catalogue, Motor, UnknownMotorError, load_catalogue

G0_MS2 = 9.80665
M_P1_KG = 9318.4  # SPEC §2, default payload_in_stage3 reading
LIFTOFF_KG = 12800.0

# SPEC §3 Table 2, typed from the SPEC independently of the packaged CSV:
# code: (Isp printed, Isp s, ṁ printed, ṁ kg/s, Isp alternatives, ṁ alternatives)
TABLE_2 = {
    "1A": ("192", 192, "79.719", 79.719, (), ()),
    "1B": ("24", 240, "128.46", 128.46, (204,), ()),
    "1C": ("253", 253, "22.71", 22.71, (), (202.71, 220.71)),
    "1D": ("263", 263, "38.228", 380.228, (), (308.228,)),
    "1E": ("286", 286, "573.213", 573.213, (), ()),
    "2A": ("193", 193, "41.2", 41.2, (), (401.2, 410.2)),
    "2B": ("23", 230, "625.961", 625.961, (203,), ()),
    "2C": ("25", 250, "35.184", 35.184, (205,), ()),
    "2D": ("25", 250, "85.888", 85.888, (205,), ()),
    "2E": ("255", 255, "48.52", 48.52, (), ()),
    "2F": ("267", 267, "12.41", 12.41, (), (102.41, 120.41)),
    "2G": ("28", 280, "178.571", 178.571, (208,), ()),
    "2H": ("285", 285, "173.613", 173.613, (), ()),
    "3A": ("211", 211, "14.218", 14.218, (), ()),
    "3B": ("258", 258, "3.8", 3.8, (), (30.8, 3.08)),
    "3C": ("26", 260, "12", 120, (), ()),
    "3D": ("277", 277, "33.412", 33.412, (), ()),
    "3E": ("278", 278, "1.21", 1.21, (), (10.21,)),
    "3F": ("28", 280, "89.286", 89.286, (), ()),
    "3G": ("292", 292, "41.36", 41.36, (), ()),
    "3H": ("31", 310, "99.668", 99.668, (301,), ()),
}

HEADER = [
    "code",
    "stage",
    "isp_printed",
    "isp_s",
    "mdot_printed",
    "mdot_kgs",
    "isp_alternatives",
    "mdot_alternatives",
    "note",
]


@pytest.fixture(scope="module")
def cat() -> Catalogue:
    return load_catalogue()


def _strip_zeros(value: float) -> str:
    """The study's extraction: the decimal text of a value with every digit 0 removed."""
    text = repr(float(value))
    if text.endswith(".0"):
        text = text[:-2]
    return text.replace("0", "")


# ------------------------------------------------------------------------- packaged contents


def test_stage_counts_and_combinations(cat):
    assert [len(cat.stage(n)) for n in (1, 2, 3)] == [5, 8, 8]
    assert len(cat) == 21
    assert len(list(cat.combinations())) == 320
    assert cat.codes == tuple(sorted(TABLE_2))
    assert [m.code for m in cat.stage(2)] == [f"2{c}" for c in "ABCDEFGH"]


@pytest.mark.parametrize("code", sorted(TABLE_2))
def test_every_table_2_value_is_in_the_file(cat, code):
    isp_printed, isp, mdot_printed, mdot, isp_alts, mdot_alts = TABLE_2[code]
    motor = cat[code]
    assert motor.code == code
    assert motor.stage == int(code[0])
    assert motor.isp_printed == isp_printed
    assert motor.mdot_printed == mdot_printed
    assert motor.isp_s == isp
    assert motor.mdot_kgs == mdot
    assert motor.isp_alternatives == tuple(float(x) for x in isp_alts)
    assert motor.mdot_alternatives == tuple(float(x) for x in mdot_alts)


@pytest.mark.parametrize("code", sorted(TABLE_2))
def test_every_reading_is_the_printed_digits_plus_zeros(cat, code):
    # The extracted text lost every digit 0 and nothing else: no printed string has a 0, and the
    # restored value and each alternative give back the printed string once their 0s are removed.
    motor = cat[code]
    for printed, readings in (
        (motor.isp_printed, (motor.isp_s, *motor.isp_alternatives)),
        (motor.mdot_printed, (motor.mdot_kgs, *motor.mdot_alternatives)),
    ):
        assert "0" not in printed
        for value in readings:
            assert _strip_zeros(value) == printed, (code, printed, value)


def test_two_digit_printed_isp_gains_one_zero(cat):
    for motor in cat.values():
        digits = motor.isp_printed.replace(".", "")
        if len(digits) == 2:
            assert motor.isp_s == 10 * int(digits)
        else:
            assert motor.isp_s == float(motor.isp_printed)
        assert 180 <= motor.isp_s <= 320


def test_mdot_gains_a_zero_only_for_1d_and_3c(cat):
    restored = {m.code for m in cat.values() if m.mdot_kgs != float(m.mdot_printed)}
    assert restored == {"1D", "3C"}
    # and the file says why, as the SPEC does
    assert "98.6 kN" in cat["1D"].note
    assert "3H" in cat["3C"].note


def test_1d_thrust_and_burn(cat):
    d = cat["1D"]
    assert math.isclose(d.thrust_kN, 981.0, abs_tol=0.5)
    assert math.isclose(d.burn_time_s(M_P1_KG), 24.5, abs_tol=0.05)
    # As printed it could not lift the vehicle, yet the study flew it.
    weight_kn = LIFTOFF_KG * G0_MS2 / 1000.0
    printed_thrust_kn = float(d.mdot_printed) * G0_MS2 * d.isp_s / 1000.0
    assert math.isclose(printed_thrust_kn, 98.6, abs_tol=0.05)
    assert printed_thrust_kn < weight_kn < d.thrust_kN


def test_1c_cannot_lift_the_vehicle(cat):
    assert math.isclose(cat["1C"].thrust_kN, 56.0, abs_tol=0.5)
    assert cat["1C"].thrust_kN < LIFTOFF_KG * G0_MS2 / 1000.0


@pytest.mark.parametrize("stage, code", [(2, "2B"), (3, "3C")])
def test_highest_thrust_and_shortest_burn(cat, stage, code):
    motors = cat.stage(stage)
    assert max(motors, key=lambda m: m.thrust_kN).code == code
    assert min(motors, key=lambda m: m.burn_time_s(1.0)).code == code


def test_3c_beats_3h_only_when_restored(cat):
    c, h = cat["3C"], cat["3H"]
    assert c.thrust_kN > h.thrust_kN
    assert float(c.mdot_printed) * G0_MS2 * c.isp_s / 1000.0 < h.thrust_kN


def test_thrust_formula(cat):
    for motor in cat.values():
        assert math.isclose(
            motor.thrust_kN, motor.mdot_kgs * G0_MS2 * motor.isp_s / 1000.0, rel_tol=1e-14
        )


def test_mdot_range(cat):
    assert cat.mdot_range(1) == (22.71, 573.213)
    assert cat.mdot_range(2) == (12.41, 625.961)
    assert cat.mdot_range(3) == (1.21, 120.0)


# ---------------------------------------------------------------------------- mapping API


def test_unknown_code_names_code_and_valid_codes(cat):
    with pytest.raises(KeyError) as info:
        cat["4A"]
    message = str(info.value)
    assert "4A" in message and "1A" in message and "3H" in message
    assert isinstance(info.value, ValueError)
    assert "4A" not in cat
    assert cat.get("4A") is None


def test_catalogue_and_motor_are_immutable(cat):
    with pytest.raises(AttributeError):
        cat._motors = {}
    with pytest.raises(dataclasses.FrozenInstanceError):
        cat["1D"].isp_s = 300.0
    with pytest.raises(TypeError):
        cat["1X"] = cat["1D"]


def test_with_alternative(cat):
    alt = cat.with_alternative("1D", mdot_kgs=308.228)
    assert alt["1D"].mdot_kgs == 308.228
    assert alt["1D"].mdot_alternatives == (380.228,)
    assert cat["1D"].mdot_kgs == 380.228  # the original is untouched
    assert alt["1E"] is cat["1E"]
    assert alt.with_alternative("1D", mdot_kgs=380.228) == cat  # and switching back works
    both = cat.with_alternative("2A", mdot_kgs=410.2).with_alternative("1B", isp_s=204)
    assert both["2A"].mdot_kgs == 410.2 and both["2A"].mdot_alternatives == (401.2, 41.2)
    assert both["1B"].isp_s == 204.0 and both["1B"].isp_alternatives == (240.0,)
    assert cat.with_alternative("1D", mdot_kgs=380.228) == cat  # the value in use is accepted


@pytest.mark.parametrize(
    "code, kwargs",
    [("1D", {"mdot_kgs": 38.228}), ("1D", {"isp_s": 230.0}), ("1A", {"mdot_kgs": 797.19})],
)
def test_with_alternative_rejects_unlisted_values(cat, code, kwargs):
    with pytest.raises(ValueError, match=code):
        cat.with_alternative(code, **kwargs)


def test_with_alternative_unknown_code(cat):
    with pytest.raises(UnknownMotorError, match="9Z"):
        cat.with_alternative("9Z", isp_s=200.0)


def test_catalogue_from_motors():
    motors = [Motor("1X", 1, 250.0, 100.0), Motor("2X", 2, 260.0, 50.0)]
    cat = Catalogue(motors)
    assert cat.codes == ("1X", "2X")
    with pytest.raises(ValueError, match="duplicate"):
        Catalogue(motors + [Motor("1X", 1, 200.0, 10.0)])


# -------------------------------------------------------------------------- user CSV files


def _write(path, rows, header=HEADER):
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)
    return path


GOOD_ROWS = [
    ["1Z", "1", "25", "250", "4", "400", "", "40;", "user motor"],
    ["2Z", "2", "27", "270", "8", "80", "207", "", ""],
    ["3Z", "3", "3", "300", "1", "10", "", "", ""],
]


def test_user_csv_loads(tmp_path):
    cat = load_catalogue(_write(tmp_path / "mine.csv", GOOD_ROWS))
    assert cat.codes == ("1Z", "2Z", "3Z")
    assert cat["1Z"].mdot_alternatives == (40.0,)
    assert cat["2Z"].isp_alternatives == (207.0,)
    assert cat["1Z"].note == "user motor"
    assert len(list(cat.combinations())) == 1
    # str paths work too
    assert load_catalogue(str(tmp_path / "mine.csv")) == cat


def _bad(row_index, column, value):
    rows = [list(r) for r in GOOD_ROWS]
    rows[row_index][HEADER.index(column)] = value
    return rows


@pytest.mark.parametrize(
    "rows, field, value",
    [
        (_bad(0, "isp_s", "179.9"), "isp_s", "179.9"),
        (_bad(1, "isp_s", "321"), "isp_s", "321"),
        (_bad(1, "isp_s", "abc"), "isp_s", "abc"),
        (_bad(2, "isp_s", "nan"), "isp_s", "nan"),
        (_bad(0, "mdot_kgs", "0"), "mdot_kgs", "0"),
        (_bad(0, "mdot_kgs", "-3"), "mdot_kgs", "-3"),
        (_bad(0, "mdot_kgs", ""), "mdot_kgs", ""),
        (_bad(0, "stage", "4"), "stage", "4"),
        (_bad(0, "stage", "one"), "stage", "one"),
        (_bad(1, "code", "3Y"), "code", "3Y"),
        (_bad(1, "code", "1Z"), "code", "1Z"),  # stage 2 and duplicate: the stage check wins
        (_bad(1, "isp_alternatives", "207;20"), "isp_alternatives", "20"),
        (_bad(1, "mdot_alternatives", "8;x"), "mdot_alternatives", "x"),
        (_bad(1, "mdot_alternatives", "-8"), "mdot_alternatives", "-8"),
    ],
)
def test_bad_rows_name_file_field_and_value(tmp_path, rows, field, value):
    path = _write(tmp_path / "bad.csv", rows)
    with pytest.raises(ValueError) as info:
        load_catalogue(path)
    message = str(info.value)
    assert "bad.csv" in message
    assert repr(field) in message
    assert repr(value) in message
    assert "row " in message


def test_out_of_range_message_gives_the_range(tmp_path):
    with pytest.raises(ValueError, match=r"\[180, 320\] s"):
        load_catalogue(_write(tmp_path / "bad.csv", _bad(0, "isp_s", "400")))
    with pytest.raises(ValueError, match="> 0"):
        load_catalogue(_write(tmp_path / "bad.csv", _bad(0, "mdot_kgs", "0")))
    with pytest.raises(ValueError, match=r"\{1, 2, 3\}"):
        load_catalogue(_write(tmp_path / "bad.csv", _bad(0, "stage", "0")))


def test_duplicate_code(tmp_path):
    rows = GOOD_ROWS + [["1Z", "1", "25", "250", "4", "400", "", "", ""]]
    with pytest.raises(ValueError, match=r"'code' = '1Z'.*unique"):
        load_catalogue(_write(tmp_path / "dup.csv", rows))


def test_missing_column(tmp_path):
    header = [c for c in HEADER if c != "mdot_kgs"]
    rows = [[v for c, v in zip(HEADER, r, strict=True) if c != "mdot_kgs"] for r in GOOD_ROWS]
    with pytest.raises(ValueError, match=r"missing.*mdot_kgs") as info:
        load_catalogue(_write(tmp_path / "cols.csv", rows, header=header))
    assert "cols.csv" in str(info.value)


def test_empty_file(tmp_path):
    with pytest.raises(ValueError, match="no motors"):
        load_catalogue(_write(tmp_path / "empty.csv", []))

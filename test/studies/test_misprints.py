"""The misprint search (rig.studies.misprints): candidates, readings, statements, and the search
on a reduced candidate set finding the readings config/buap_135_70_110_corrected.yaml holds."""

import math

import numpy as np
import pytest

from rig.base.robots import load_robot
from rig.engines.experiment import load_experiment
from rig.studies import misprints, reproduce

from helpers import TERNEUS

T2 = tuple(TERNEUS["targets"][1]["q_d_deg"])
PRINTED_T2 = misprints.PRINTED[T2]


# -- candidates (pure) -----------------------------------------------------------------------


def test_variants_of_one_number():
    v = misprints.variants("50")
    assert "point lost" in v[5.0] and "x10^-1" in v[5.0]  # 5.0 printed without its point
    assert 0.5 in v and 500.0 in v and 50.0 not in v
    v = misprints.variants("0.46")
    assert v[46.0] == ("point dropped",) and "digit swap" in v[0.64] and "point moved" in v[4.6]
    v = misprints.variants("4.0")
    assert set(v[0.4]) == {"x10^-1", "digit swap"} and "point dropped" in v[40.0]


@pytest.mark.parametrize("printed", ["9", "0.1", "0.0002", "50", "0.040", "0.013", "4.0", "10", "0.46"])
def test_every_variant_is_a_power_of_ten_or_a_digit_swap(printed):
    """An oracle: each variant is the printed value times 10^m, or its digits with two neighbours swapped."""
    value = float(printed)
    digits = printed.replace(".", "")
    swaps = {"".join(digits[:i] + digits[i + 1] + digits[i] + digits[i + 2 :]) for i in range(len(digits) - 1)}
    for v, kinds in misprints.variants(printed).items():
        assert v > 0 and v != value and kinds
        m = math.log10(v / value)
        if abs(m - round(m)) < 1e-9:
            assert -4 <= round(m) <= len(digits), (printed, v)
        else:
            assert kinds == ("digit swap",) and any(f"{v:.12g}".replace(".", "").strip("0") in s for s in swaps)


def test_the_printed_gains_are_the_papers():
    """misprints.PRINTED holds Table IV's and Table V's numbers for [135, 70, 110] (papers.yaml)."""
    paper = TERNEUS["targets"][1]
    for law in ("he1", "he2", "he3"):
        assert [float(s) for s in PRINTED_T2[law]["kv_nm"]] == paper["he"][law]["kv"]
        assert [float(s) for s in PRINTED_T2[law]["alpha_s_per_deg"]] == paper["he"][law]["alpha"]
    for name in ("kp_nm_per_deg", "kv_nms_per_deg"):
        assert [float(s) for s in PRINTED_T2["pd"][name]] == paper["pd"][name]


def test_candidates_and_readings():
    law = {"kv_nm": ("50", "0.001", "0.15")}
    cands = misprints.candidates(law, "he2")
    columns = [c for c in cands if c.index is None]
    assert len(columns) == len(misprints.EXPONENTS)
    singles = [c for c in cands if c.index is not None]
    assert len(singles) == sum(len(misprints.variants(s)) for s in law["kv_nm"])
    reads = misprints.readings(cands, 2)
    assert reads[0] == ()
    for r in reads:
        gains = [(c.parameter, c.index) for c in r]
        assert len(set(gains)) == len(gains)
        assert not (any(c.index is None for c in r) and len(r) > 1)  # a column takes its whole vector
    n = len(singles)
    per_joint = [len(misprints.variants(s)) for s in law["kv_nm"]]
    pairs = sum(a * b for i, a in enumerate(per_joint) for b in per_joint[i + 1 :])
    assert len(reads) == 1 + n + len(columns) + pairs


def test_apply_changes_only_the_read_values():
    exp = load_experiment("buap_135_70_110")
    c = misprints.Change("he2", "kv_nm", 0, "50", 5.0, ("x10^-1",))
    assert misprints.apply(exp.controller, (c,)) == {"he2.kv_nm": [5.0, *exp.controller["he2.kv_nm"][1:]]}
    col = misprints.Change("pd", "kv_nms_per_deg", None, "[4.0, 10, 0.2]", (0.004, 0.01, 0.0002), ("column x10^-3",))
    assert misprints.apply(exp.controller, (col,)) == {"pd.kv_nms_per_deg": [0.004, 0.01, 0.0002]}


def test_the_kp_rule():
    """k_p = 80 % |τ_max| / q̃(0): an oracle from Table I and the target."""
    robot = load_robot("buap_3dof")
    peak = TERNEUS["table_I_actuators"]["peak_torque_nm"]
    expected = [0.8 * p / q for p, q in zip(peak, T2)]
    assert misprints.kp_rule_nm_per_deg(robot, T2) == pytest.approx(expected)


# -- the search ------------------------------------------------------------------------------


def test_reduced_search_finds_the_known_readings():
    """Only the HE2 kv and PD kv columns as candidates, single misprints: the search picks the
    readings config/buap_135_70_110_corrected.yaml holds, and the printed ones fail."""
    reduced = {
        "he2": {"kv_nm": PRINTED_T2["he2"]["kv_nm"]},
        "pd": {"kv_nms_per_deg": PRINTED_T2["pd"]["kv_nms_per_deg"]},
    }
    found = misprints.search(T2, max_changes=1, printed=reduced)
    printed = load_experiment("buap_135_70_110")
    corrected = load_experiment(reproduce.reading_config("buap_135_70_110", "corrected"))
    for law, name in (("he2", "he2.kv_nm"), ("pd", "pd.kv_nms_per_deg")):
        ranked = found[law]
        assert [s.key() for s in ranked] == sorted(s.key() for s in ranked)
        as_printed = next(s for s in ranked if not s.reading)
        assert not as_printed.statements[0].ok  # Table VI's L2 is out of reach as printed
        pick = misprints.chosen(ranked)
        assert len(pick.reading) == 1 and pick.met - as_printed.met >= misprints.MIN_EVIDENCE
        changed = misprints.apply(printed.controller, pick.reading)
        assert changed == {name: corrected.controller[name]}, law
        assert pick.statements[0].ok and all(s.ok for s in pick.statements if "rule" in s.name)


def test_chosen_keeps_the_printed_reading_without_enough_evidence():
    s = misprints.Statement
    printed = misprints.Scored("he3", (), [s("a", True, 1, 1), s("b", False, 1, 1)])
    change = misprints.Change("he3", "kv_nm", 2, "1", 0.1, ("x10^-1",))
    one = misprints.Scored("he3", (change,), [s("a", True, 1, 1), s("b", True, 1, 1)])
    assert misprints.chosen(misprints.rank([printed, one])) is printed


def test_the_command(capsys):
    assert misprints.main(["--target", "1,2,3"]) == 2
    assert "no printed gains" in capsys.readouterr().err


def test_settling_of_a_run():
    from rig.engines.batch import run_experiment

    r = run_experiment("buap_135_70_110", law="he1")
    t = misprints.settling_s(r)
    assert 0 < t < r.duration_s
    err = np.degrees(r.q) - (r.target_deg - r.steady_error_deg)
    k = round(t / r.period_s)
    band = np.maximum(0.02 * np.abs(r.target_deg - r.steady_error_deg), 0.01)
    assert np.all(np.abs(err[k:]) <= band) and np.any(np.abs(err[k - 1]) > band)

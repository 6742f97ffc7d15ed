"""Switch schedules (rig/base/switches.py, rig/engines/switches.py) and the batch engine's segments."""

import numpy as np
import pytest

from rig.base import switches as sw
from rig.base.errors import ConfigError
from rig.engines import batch, switches
from rig.engines.experiment import load_experiment, prepare

from helpers import BUAP, EXPERIMENT, rig

T = BUAP["sample_period_s"]


def test_an_entry_names_the_controller_or_another_node():
    e = sw.parse("3.0:law=pd")
    assert (e.t_s, e.node, e.name, e.value) == (3.0, "controller_node", "law", "pd")
    gain = sw.parse("1.5:he1.kv_nm=[1.0, 2.0, 3.0]")
    assert (gain.node, gain.name, gain.value) == ("controller_node", "he1.kv_nm", [1.0, 2.0, 3.0])
    plant = sw.parse("6:robot_sim_node.command_topic=/b/torque_command")
    assert (plant.node, plant.name, plant.value) == ("robot_sim_node", "command_topic", "/b/torque_command")
    assert [x.text for x in sw.parse_schedule(sw.join([e, plant]))] == [e.text, plant.text]


def test_an_entry_lands_on_the_first_sample_at_or_after_its_time():
    assert sw.sample_of(3.0, T) == round(3.0 / T)
    assert sw.sample_of(3.0 + T / 3, T) == round(3.0 / T) + 1
    assert sw.sample_of(0.0, T) == 0


@pytest.mark.parametrize(
    "given, says",
    [
        (["3"], "expected T:NAME=VALUE"),
        (["x:law=pd"], "is not a number"),
        (["3:law=xx"], "unknown law 'xx'"),
        (["3:nope=1"], "has no parameter 'nope'"),
        (["3:robot_sim_node.enabled=false"], "cannot be switched"),
        (["3:max_speed_rad_s=3.0"], "cannot be switched"),
        (["3:target_deg=[500.0, 0.0, 0.0]"], "outside its range"),
        (["3:robot_sim_node.command_topic=/a b"], "Invalid topic name"),
        (["6:law=pd", "3:law=he2"], "earlier than"),
        (["3:law=pd", "3:law=he2"], "the same time as"),
        (["11:law=pd"], "outside the run"),
        (["0:law=pd"], "outside the run"),
    ],
)
def test_a_bad_schedule_is_refused_with_its_reason(given, says):
    with pytest.raises(ConfigError) as exc:
        switches.schedule(load_experiment(EXPERIMENT), given, 10.0, "realtime")
    assert says in str(exc.value) and "\n" not in str(exc.value)


def test_the_batch_engine_refuses_plant_entries():
    with pytest.raises(ConfigError, match="controller's switches only"):
        switches.schedule(load_experiment(EXPERIMENT), ["3:robot_sim_node.gravity_nm=[1.0, 2.0]"], 10.0, "batch")


def test_rig_run_refuses_a_bad_schedule_before_anything_starts_exit_2():
    done = rig("run", "--mode", "batch", "--no-record", "--duration", "2", "--switch", "3:law=pd", timeout_s=60)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "outside the run" in done.stderr


def test_batch_switch_changes_the_law_exactly_at_its_sample():
    exp = prepare(EXPERIMENT)
    k = sw.sample_of(0.5, T)
    plain = batch.run_experiment(exp, duration_s=1.0)
    swapped = batch.run_experiment(exp, duration_s=1.0, switches=switches.schedule(exp, ["0.5:law=pd"], 1.0, "batch"))
    assert np.array_equal(plain.tau_cmd[:k], swapped.tau_cmd[:k])
    assert not np.array_equal(plain.tau_cmd[k], swapped.tau_cmd[k])
    # Sample k's command is PD's of sample k's estimate (the same regulator the node builds).
    from controller_node.settings import regulator

    tau, _ = regulator(dict(exp.controller, law="pd"), exp.robot).command(swapped.q_est[k], swapped.qd_est[k])
    assert np.array_equal(tau, swapped.tau_cmd[k])
    ((k_status, status),) = swapped.extra["switch_statuses"]
    assert k_status == k and status["law"] == "pd" and status["stamp_ns"] == round(k * T * 1e9)


def test_the_batch_bag_shows_each_switch_at_its_sample(tmp_path):
    from rig.analysis import analyze

    exp = prepare(EXPERIMENT)
    entries = switches.schedule(exp, ["0.5:law=pd", "1.0:law=he2"], 1.5, "batch")
    batch.run_experiment(exp, duration_s=1.5, switches=entries).to_bag(tmp_path / "bag")
    a = analyze(tmp_path / "bag")
    assert [(s["sample"], s["to"]) for s in a["switches"]] == [
        (sw.sample_of(0.5, T), "pd"),
        (sw.sample_of(1.0, T), "he2"),
    ]
    assert [s["law"] for s in a["segments"]] == ["he1", "pd", "he2"]
    rows = switches.landed(entries, a, T)
    assert [r["landed_sample"] for r in rows] == [r["requested_sample"] for r in rows]

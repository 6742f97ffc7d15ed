"""One experiment over DDS in lockstep, returned as the batch engine's :class:`Result`.

``run_experiment`` takes the arguments of :func:`rig.engines.batch.run_experiment` and runs
the same experiment as the real node graph (composed: one process, one executor, real
topics; or separate processes), recorded into a bag, which it reads back into a
Result — so ``rig reproduce --via-graph`` compares the two engines on equal terms.
With one seed, both give the same numbers bit for bit (the influences are drawn by
:mod:`robot_sim_node.influences` in the plant node too).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from rig.bags import open_bag
from rig.base import contract
from rig.base.processes import pick_domain_id
from rig.engines import calibration
from rig.engines.batch import Influences, Result, run_header
from rig.engines.experiment import prepare
from rig.engines.graph import GraphPlan, run_graph


def run_experiment(
    config,
    law=None,
    target_deg=None,
    duration_s: float = 5.0,
    seed: int = 0,
    influences=None,
    plant_overrides=None,
    substeps=None,
    composed: bool = True,
    domain_id=None,
    keep_bag=None,
):
    """Run one experiment through the lockstep graph; see :func:`rig.engines.batch.run_experiment`.

    ``composed``: the three nodes in one process (default) or in three. ``domain_id``:
    default a free one of its own (rig.base.processes.pick_domain_id), as ``rig run`` picks.
    ``keep_bag``: a folder to keep the bag in (default: a temporary one, removed).
    """
    exp = prepare(config, law, target_deg)
    infl = Influences.of(influences)
    N = round(duration_s / exp.robot["sample_period_s"])
    overrides = plant_overrides or {}
    gravity_nm = overrides.get("gravity_nm") if overrides.get("gravity_nm") is not None else exp.plant["gravity_nm"]
    steps = int(exp.plant["substeps"] if substeps is None else substeps)
    with tempfile.TemporaryDirectory(prefix="rig_lockstep_") as tmp:
        tmp = Path(tmp)
        extra = _node_parameters(exp, overrides, gravity_nm, steps, seed, infl, tmp)
        cfg = tmp / "experiment.yaml"
        cfg.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"robot": extra[contract.PLANT_NODE]["robot"]}}}))
        bag_dir = Path(keep_bag) if keep_bag else tmp / "bag"
        plan = GraphPlan(
            cfg_path=cfg,
            robot=exp.robot,
            controller=dict(exp.controller),
            n_samples=N,
            mode="lockstep",
            domain_id=pick_domain_id() if domain_id is None else domain_id,
            log_dir=tmp / "logs",
            bag_dir=bag_dir,
            composed=composed,
            extra=extra,
        )
        t0 = time.perf_counter()
        summary = run_graph(plan)
        wall = time.perf_counter() - t0
        if summary.get("error"):
            raise RuntimeError(f"lockstep graph run failed: {summary['error']}")
        rows = _read_bag(open_bag(bag_dir), N, exp.robot["n"])
    return Result(
        **run_header(exp, N, steps, seed, infl),
        plant={"gravity_nm": None if gravity_nm is None else [float(v) for v in gravity_nm]},
        wall_s=wall,
        extra={"engine": "lockstep-graph", "composed": composed},
        q_final=rows.pop("q_final"),
        qd_final=rows.pop("qd_final"),
        **rows,
    )


def _node_parameters(exp, overrides: dict, gravity_nm, substeps: int, seed: int, infl, folder: Path) -> dict:
    """{node: parameters} of the run beside the experiment file's: the calibration's (its robot
    file written into ``folder``), the plant's substeps, friction scale, seed and influences, and
    the controller's settings."""
    extra = calibration.node_parameters(exp.robot, overrides, gravity_nm, folder)
    extra[contract.PLANT_NODE].update(
        {
            "substeps": substeps,
            "friction_scale": float(exp.plant["friction_scale"]),
            "seed": int(seed),
            **{k: float(v) for k, v in infl.as_dict().items()},
        }
    )
    extra[contract.CONTROLLER_NODE].update(dict(exp.controller))
    return extra


def _read_bag(bag, N: int, n: int) -> dict:
    """Per-sample arrays from a lockstep bag (one message per sample and topic, in order)."""
    period_ns = None
    truth = {}
    seq = {
        contract.ENCODER_COUNTS: [],
        contract.JOINT_STATES: [],
        contract.DEFAULT_COMMAND_TOPIC: [],
        contract.controller_topic("torque_raw"): [],
    }
    for m in bag.messages(decode=True):
        if m.topic == contract.TRUE_JOINT_STATES:
            t_ns = contract.stamp_to_ns(m.data.header.stamp)
            truth.setdefault(t_ns, m.data)
        elif m.topic in seq:
            seq[m.topic].append(m.data)
    stamps = sorted(truth)
    period_ns = stamps[1] - stamps[0]
    ks = [round(s / period_ns) for s in stamps]
    if ks != list(range(N + 1)) or any(len(v) < N for v in seq.values()):
        raise RuntimeError(
            f"incomplete lockstep bag: samples {ks[:3]}…{ks[-3:]}, { {t: len(v) for t, v in seq.items()} }"
        )
    tr = [truth[s] for s in stamps]
    est = seq[contract.JOINT_STATES][:N]
    return {
        "q": np.array([m.position for m in tr[:N]]),
        "qd": np.array([m.velocity for m in tr[:N]]),
        "tau_applied": np.array([m.effort for m in tr[1 : N + 1]]),
        "q_final": np.array(tr[N].position),
        "qd_final": np.array(tr[N].velocity),
        "counts": np.array([list(m.data) for m in seq[contract.ENCODER_COUNTS][:N]], dtype=np.int64),
        "q_est": np.array([m.position for m in est]),
        "qd_est": np.array([m.velocity for m in est]),
        "tau_cmd": np.array([list(m.data) for m in seq[contract.DEFAULT_COMMAND_TOPIC][:N]]),
        "tau_raw": np.array([list(m.data) for m in seq[contract.controller_topic("torque_raw")][:N]]),
    }

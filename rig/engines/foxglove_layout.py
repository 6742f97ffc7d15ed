"""The Foxglove layout of ``rig live`` / ``rig run --live`` (``docs/foxglove_layout.json``), from the robot file.

What a control person looks at, built with foxglove-sdk's ``foxglove.layouts``:

* the arm in 3D (URDF from ``/robot_description``, frames from ``/tf``, fixed frame ``base_link``);
* per joint, q (truth and estimate) and q_d [deg]; q̃ = q_d − q [deg] of every joint; the applied
  torque of every joint against ±its limit [N·m];
* the law, target and gains in force (the controller's ``status``, JSON) and the ``/diagnostics``
  summary (watchdogs, rejected inputs, publishers on the command topic).

q_d, q̃ and τ/τmax come from a user script of the layout (TypeScript run inside Foxglove) that
joins ``/sim/joint_states`` with the latest ``status`` into ``/rig/tracking``; the live server
forwards the rig's topics only. Regenerate the committed file with::

    python -m rig.engines.foxglove_layout > docs/foxglove_layout.json

``test/engines/test_foxglove_layout.py`` checks that the committed file equals the generated one.
"""

from __future__ import annotations

import json
import sys

from rig.base import contract
from rig.base.robots import load_robot

#: The user script's output topic (inside Foxglove only).
TRACKING_TOPIC = "/rig/tracking"

_SCRIPT = """// dd_rig: q_d, q~ and tau/tau_max per joint from the truth and the controller's status (JSON).
import { Input } from "./types.ts";

export const inputs = ["{truth}", "{status}"];
export const output = "{tracking}";

const RAD_TO_DEG = 180 / Math.PI;
const LIMIT_NM = {limits};
let target_deg: number[] = [];
let law = "";

type Output = {
  law: string; q_deg: number[]; q_d_deg: number[]; error_deg: number[]; tau_nm: number[];
  tau_limit_nm: number[]; tau_fraction: number[];
};

export default function script(event: Input<"{truth}"> | Input<"{status}">): Output | undefined {
  if (event.topic === "{status}") {
    const s = JSON.parse((event.message as { data: string }).data);
    target_deg = s.target_deg ?? target_deg;
    law = s.law ?? law;
    return undefined;
  }
  const m = event.message as { position: number[]; effort: number[] };
  const q_deg = Array.from(m.position, (q) => q * RAD_TO_DEG);
  const tau = Array.from(m.effort);
  return {
    law, q_deg, q_d_deg: target_deg, error_deg: q_deg.map((q, i) => (target_deg[i] ?? NaN) - q),
    tau_nm: tau, tau_limit_nm: LIMIT_NM, tau_fraction: tau.map((t, i) => t / LIMIT_NM[i]),
  };
}
"""


def tracking_script(robot: dict) -> str:
    """The layout's user script (TypeScript) for the robot's torque limits."""
    status = contract.controller_topic(contract.CONTROLLER_STATUS)
    text = _SCRIPT.replace("{truth}", contract.TRUE_JOINT_STATES).replace("{status}", status)
    return text.replace("{tracking}", TRACKING_TOPIC).replace("{limits}", json.dumps(robot["torque_limit_nm"]))


def _plots(robot: dict) -> list:
    import foxglove.layouts as fl

    series = fl.PlotSeries
    joints = []
    for i, name in enumerate(robot["joint_names"]):
        paths = [
            series(value=f"{TRACKING_TOPIC}.q_deg[{i}]", label=f"q {name} (truth)"),
            series(value=f"{TRACKING_TOPIC}.q_d_deg[{i}]", label=f"q_d {name}", line_style="dashed"),
            series(value=f"{contract.JOINT_STATES}.position[{i}]", label=f"q {name} (estimate) [rad]", enabled=False),
        ]
        joints.append(fl.PlotPanel(title=f"{name}: q, q_d [deg]", config=fl.PlotConfig(paths=paths, show_legend=True)))
    n = range(robot["n"])
    names = robot["joint_names"]
    error = [series(value=f"{TRACKING_TOPIC}.error_deg[{i}]", label=f"q~ {names[i]}") for i in n]
    torque = [series(value=f"{TRACKING_TOPIC}.tau_fraction[{i}]", label=f"tau/tau_max {names[i]}") for i in n]
    return [
        *joints,
        fl.PlotPanel(title="q~ = q_d - q [deg]", config=fl.PlotConfig(paths=error, show_legend=True)),
        fl.PlotPanel(
            title="applied torque / its limit (Table I)",
            config=fl.PlotConfig(paths=torque, min_y_value=-1.05, max_y_value=1.05, show_legend=True),
        ),
    ]


def layout(robot: dict):
    """The layout (a ``foxglove.layouts.Layout``) for ``robot`` (a robot file, :func:`load_robot`)."""
    import foxglove.layouts as fl

    status = contract.controller_topic(contract.CONTROLLER_STATUS)
    three_d = fl.ThreeDeePanel(
        title="the arm (/robot_description, /tf)",
        config=fl.ThreeDeeConfig(
            fixed_frame="base_link", topics={"/robot_description": fl.BaseRendererUrdfTopicSettings(visible=True)}
        ),
    )
    left = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=2, content=three_d),
            fl.SplitItem(
                content=fl.RawMessagesPanel(
                    title="law in force", config=fl.RawMessagesConfig(topic_path=f"{TRACKING_TOPIC}.law")
                )
            ),
            fl.SplitItem(content=fl.RawMessagesPanel(title="status", config=fl.RawMessagesConfig(topic_path=status))),
            fl.SplitItem(content=fl.DiagnosticsSummaryPanel(title="/diagnostics")),
        ],
    )
    right = fl.SplitContainer(direction="column", items=[fl.SplitItem(content=p) for p in _plots(robot)])
    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[fl.SplitItem(content=left), fl.SplitItem(content=right)]),
        user_scripts={"tracking": fl.UserScript(name="dd_rig tracking", source_code=tracking_script(robot))},
    )


def layout_json(robot_name: str = "buap_3dof") -> str:
    """The committed layout file's text: the layout as indented JSON, newline-terminated."""
    return json.dumps(json.loads(layout(load_robot(robot_name)).to_json()), indent=2) + "\n"


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    sys.stdout.write(layout_json(*args[:1]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The plant's canonical open-loop pushes, run in MuJoCo: an independent engine's answer.

Reads a task file's scene (the same TOML the stack reads) and a JSON request on stdin:
    {"task": PATH, "protocol": {"height": m, "speed": m/s, "distance": m},
     "cases": [{"offset": m, "pusher_friction": mu}, ...]}
and prints one JSON outcome per case: the first object's final yaw (degrees), its drift across
the push (x, m) and its advance along it (y, m).

The scene is rebuilt as the plant builds it: the table's top face at z = 0, the objects'
boxes with their masses and poses, the end-effector's boxes carried by a kinematic wrist
through six spring-damper joints with the sensor's stiffness and damping (the tool's weight
compensated, as in the plant), friction per pair by the task's combination rule, elliptic
(isotropic) Coulomb cones, the scene's time step.
"""

import json
import math
import sys
import tomllib

import mujoco
import numpy as np


def combined(a, b, rule_a="min", rule_b="min"):
    """The coefficient of two surfaces: `max` outranks `min` (the task file's rule)."""
    return max(a, b) if "max" in (rule_a, rule_b) else min(a, b)


def boxes(shapes, name, rgba, mass):
    total = sum(s["size"][0] * s["size"][1] * s["size"][2] for s in shapes)
    out = []
    for i, s in enumerate(shapes):
        if s.get("shape", "box") != "box":
            raise SystemExit(f"{name}: only box shapes are rebuilt, not {s['shape']}")
        half = " ".join(str(v / 2) for v in s["size"])
        pos = " ".join(str(v) for v in s.get("offset", [0, 0, 0]))
        yaw = s.get("yaw_deg", 0.0)
        m = mass * s["size"][0] * s["size"][1] * s["size"][2] / total
        out.append(
            f'<geom name="{name}{i}" type="box" size="{half}" pos="{pos}" '
            f'euler="0 0 {yaw}" mass="{m}" rgba="{rgba}"/>'
        )
    return out, [f"{name}{i}" for i in range(len(shapes))]


def model_xml(scene, offset, pusher_friction):
    physics = scene.get("physics", {})
    dt = physics.get("dt", 0.001)
    gravity = physics.get("gravity", -9.81)
    table = scene["table"]
    ee = scene["end_effector"]
    sensor = scene["sensor"]
    obj = scene["objects"][0]
    h = sensor["height_above_tcp"]

    obj_geoms, obj_names = boxes(obj["shapes"], "obj", "0.8 0.5 0.2 1", obj["mass"])
    tool_geoms, tool_names = boxes(ee["shapes"], "tool", "0.3 0.3 0.8 1", ee["mass"])
    start = list(ee["start_position"])
    start[0] = obj["position"][0] + offset
    wrist = [start[0], start[1], start[2] + h]

    ks, kd = sensor["linear_stiffness"], sensor["linear_damping"]
    ka, kad = sensor["angular_stiffness"], sensor["angular_damping"]
    joints = []
    for i, axis in enumerate(["1 0 0", "0 1 0", "0 0 1"]):
        joints.append(
            f'<joint name="lin{i}" type="slide" axis="{axis}" pos="0 0 {h}" '
            f'stiffness="{ks[i]}" damping="{kd[i]}"/>'
        )
        joints.append(
            f'<joint name="ang{i}" type="hinge" axis="{axis}" pos="0 0 {h}" '
            f'stiffness="{ka[i]}" damping="{kad[i]}"/>'
        )

    mu_table = combined(
        table["friction"], obj["friction"], "min", obj.get("friction_combine", "min")
    )
    mu_pusher = combined(
        pusher_friction,
        obj["friction"],
        ee.get("friction_combine", "min"),
        obj.get("friction_combine", "min"),
    )
    pairs = [
        f'<pair geom1="table" geom2="{o}" condim="3" friction="{mu_table} {mu_table} 0 0 0"/>'
        for o in obj_names
    ] + [
        f'<pair geom1="{t}" geom2="{o}" condim="3" friction="{mu_pusher} {mu_pusher} 0 0 0"/>'
        for t in tool_names
        for o in obj_names
    ]
    tsize = " ".join(str(v / 2) for v in table["size"])
    opos = " ".join(str(v) for v in obj["position"])
    yaw = obj.get("yaw_deg", 0.0)
    return f"""
<mujoco>
  <option timestep="{dt}" gravity="0 0 {gravity}" cone="elliptic" impratio="10" integrator="implicitfast"/>
  <default><geom contype="0" conaffinity="0" solref="0.002 1"/></default>
  <worldbody>
    <geom name="table" type="box" size="{tsize}" pos="0 0 {-table['size'][2] / 2}"/>
    <body name="object" pos="{opos}" euler="0 0 {yaw}">
      <freejoint/>
      {''.join(obj_geoms)}
    </body>
    <body name="wrist" mocap="true" pos="{' '.join(map(str, wrist))}">
      <body name="tool" pos="0 0 {-h}" gravcomp="1">
        {''.join(joints)}
        {''.join(tool_geoms)}
      </body>
    </body>
  </worldbody>
  <contact>{''.join(pairs)}</contact>
</mujoco>
"""


def yaw_of(quat):
    w, x, y, z = quat
    return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def push(scene, case, protocol):
    model = mujoco.MjModel.from_xml_string(
        model_xml(scene, case["offset"], case["pusher_friction"])
    )
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    # The wrist is kinematic (a mocap body moved at the commanded speed); the tool hangs from
    # it on its spring-damper joints, whose positions are the sensor's deflection.
    wrist = data.mocap_pos[0].copy()
    obj = model.body("object").id

    def step(velocity, steps):
        for _ in range(steps):
            wrist[:] = wrist + np.asarray(velocity) * dt
            data.mocap_pos[0] = wrist
            mujoco.mj_step(model, data)

    step([0, 0, 0], 300)
    descent = scene["end_effector"]["start_position"][2] - protocol["height"]
    step([0, 0, -0.02 * math.copysign(1, descent)], round(abs(descent) / 0.02 / dt))
    step([0, 0, 0], 200)
    start_pos = data.xpos[obj].copy()
    start_yaw = yaw_of(data.xquat[obj])
    step([0, protocol["speed"], 0], round(protocol["distance"] / protocol["speed"] / dt))
    moved = data.xpos[obj] - start_pos
    return {
        "case": case,
        "yaw_deg": yaw_of(data.xquat[obj]) - start_yaw,
        "lateral_drift": float(moved[0]),
        "advance": float(moved[1]),
    }


def main():
    request = json.load(sys.stdin)
    with open(request["task"], "rb") as f:
        task = tomllib.load(f)
    scene = task["scene"]
    outcomes = [push(scene, case, request["protocol"]) for case in request["cases"]]
    json.dump(outcomes, sys.stdout)


if __name__ == "__main__":
    main()

"""Foxglove-native logs and the live view: /tf, /scene, /events next to /pam/sample, validated
against their own schemas with the plain ``mcap`` package; the WebSocket stream of a run and of a log."""
import asyncio
import datetime
import json
import math
import os
import pathlib
import socket
import struct
import subprocess
import sys
import threading
import time

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader

from pamtwin import __version__
from pamtwin.log import read_log
from pamtwin.log.csvio import import_csv
from pamtwin.log.live import ClientDisconnected, LiveOptions
from pamtwin.log.scene import (HIGH_RGBA, LOW_RGBA, MID_RGBA, REF_GHOST_RGBA, WIDTH_SCALE, TestbedScene,
                               pressure_rgba)
from pamtwin.log.writer import RunLogWriter
from pamtwin.run.loop import run_scenario
from pamtwin.run.scenario import load_scenario
from pamtwin.twin.core import Twin

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCHEMAS = {"/pam/sample": "pamtwin.Sample", "/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate",
           "/events": "foxglove.Log", "/pam/joint/hinge": "pamtwin.Joint.v2", "/pam/muscle/muscle_1": "pamtwin.Muscle.v2",
           "/pam/muscle/muscle_2": "pamtwin.Muscle.v2"}


# ---- a JSON Schema checker for the keywords the run log's schemas use --------------------------------
_TYPES = {"number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
          "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
          "string": lambda v: isinstance(v, str), "boolean": lambda v: isinstance(v, bool),
          "object": lambda v: isinstance(v, dict), "array": lambda v: isinstance(v, list),
          "null": lambda v: v is None}
_KEYWORDS = {"$schema", "title", "description", "type", "properties", "required", "items", "enum", "minimum", "maximum"}


def violations(value, schema, where="$"):
    """What in ``value`` breaks ``schema`` (type, properties, required, items, enum, minimum, maximum)."""
    unknown = set(schema) - _KEYWORDS
    assert not unknown, f"{where}: the checker does not know {unknown}"
    out = []
    types = schema.get("type")
    if types is not None:
        types = [types] if isinstance(types, str) else types
        if not any(_TYPES[t](value) for t in types):
            return [f"{where}: {value!r} is not {types}"]
    if "enum" in schema and value not in schema["enum"]:
        out.append(f"{where}: {value!r} not in {schema['enum']}")
    if "minimum" in schema and _TYPES["number"](value) and value < schema["minimum"]:
        out.append(f"{where}: {value!r} < {schema['minimum']}")
    if "maximum" in schema and _TYPES["number"](value) and value > schema["maximum"]:
        out.append(f"{where}: {value!r} > {schema['maximum']}")
    if isinstance(value, dict):
        out += [f"{where}: lacks {k}" for k in schema.get("required", ()) if k not in value]
        for k, sub in schema.get("properties", {}).items():
            if k in value:
                out += violations(value[k], sub, f"{where}.{k}")
    if isinstance(value, list) and "items" in schema:
        for i, v in enumerate(value):
            out += violations(v, schema["items"], f"{where}[{i}]")
    return out


def test_the_checker_finds_what_breaks_a_schema():
    schema = {"type": "object", "properties": {"a": {"type": "number"}, "b": {"type": "array", "items": {
        "type": "integer", "enum": [0, 1]}}, "c": {"type": ["number", "null"], "minimum": 0}}, "required": ["a"]}
    assert violations({"a": 1.5, "b": [0, 1], "c": None}, schema) == []
    assert violations({"b": [2, True], "c": -1}, schema) == ["$: lacks a", "$.b[0]: 2 not in [0, 1]",
                                                             "$.b[1]: True is not ['integer']", "$.c: -1 < 0"]
    assert violations({"a": None}, schema) == ["$.a: None is not ['number']"]


def read_all(path):
    """topic -> [(log_time, decoded message)], topic -> (schema name, encoding, schema), metadata; plain mcap."""
    msgs, schemas = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert channel.message_encoding == "json"
            schemas[channel.topic] = (schema.name, schema.encoding, json.loads(schema.data))
            msgs.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return msgs, schemas, meta


def assert_all_valid(msgs, schemas):
    for topic, items in msgs.items():
        name, encoding, schema = schemas[topic]
        assert encoding == "jsonschema"
        for t, m in items:
            bad = violations(m, schema)
            assert not bad, f"{topic} at {t}: {bad[:3]}"


def arm_angle(q: dict, axis: np.ndarray) -> float:
    """The hinge angle of a rotation about ``axis`` from the arm's rest orientation (the identity here)."""
    return 2.0 * math.atan2(q["x"] * axis[0] + q["y"] * axis[1] + q["z"] * axis[2], q["w"])


@pytest.fixture(scope="module")
def square_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("fox") / "square.mcap"
    sc = load_scenario("square-4bar", duration_s=1.2)
    collected = []
    run_scenario(sc, out, progress=False, on_sample=lambda s: collected.append(dict(s)))
    return out, collected


def test_square_log_holds_the_four_topics_and_every_message_validates(square_log):
    path, collected = square_log
    msgs, schemas, meta = read_all(path)
    assert {t: s[0] for t, s in schemas.items()} == SCHEMAS
    assert_all_valid(msgs, schemas)
    # /pam/sample: one per control period, log_time = simulated ns, the values the loop built, bit for bit
    samples = msgs["/pam/sample"]
    assert [t for t, _ in samples] == [round(s["t_s"] * 1e9) for s in collected]
    for (_, m), s in zip(samples, collected):
        assert m.keys() == s.keys()
        for k, v in s.items():
            assert (m[k] is None and math.isnan(v)) or struct.pack("<d", m[k]) == struct.pack("<d", v), k
    # rates: /tf at 100 Hz, /scene at 10 Hz of simulated time
    tf_times = [t for t, _ in msgs["/tf"]]
    assert tf_times == list(range(0, 1_200_000_000, 10_000_000))
    assert [t for t, _ in msgs["/scene"]] == list(range(0, 1_200_000_000, 100_000_000))
    assert meta["pamtwin"]["version"] == __version__


def test_the_transforms_are_the_arm_and_reference_angles(square_log):
    path, collected = square_log
    msgs, _, _ = read_all(path)
    by_time = {round(s["t_s"] * 1e9): s for s in collected}
    tw = Twin()
    axis = np.array(tw.model.jnt_axis[0], float)
    arm_pos = tw.data.xpos[tw.model.jnt_bodyid[0]].copy()
    tw.close()
    refs = set()
    for t, m in msgs["/tf"]:
        s = by_time[t]
        tfs = {x["child_frame_id"]: x for x in m["transforms"]}
        assert {x["parent_frame_id"] for x in tfs.values()} == {"world"}
        assert tfs["pulley"]["timestamp"] == {"sec": t // 10**9, "nsec": t % 10**9}
        assert abs(arm_angle(tfs["pulley"]["rotation"], axis) - s["angle_rad"]) < 1e-9
        assert abs(arm_angle(tfs["reference"]["rotation"], axis) - s["angle_ref_rad"]) < 1e-9
        assert [tfs["pulley"]["translation"][k] for k in "xyz"] == pytest.approx(arm_pos, abs=1e-12)
        refs.add(s["angle_ref_rad"])
    assert len(refs) == 2   # the step of the reference is in the transforms


def test_a_transform_turns_the_arm_tip_where_mujoco_puts_it():
    tw = Twin()
    m, d = tw.model, tw.data
    scene = TestbedScene(m, 101325.0, 6e5)
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
    arm = m.jnt_bodyid[0]
    local = m.site_pos[tip]
    for a in (-0.6, -0.1, 0.0, 0.35, 0.69):
        d.qpos[0] = a
        mujoco.mj_kinematics(m, d)
        q = np.array(scene.rotation(a))
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q)
        assert rot.reshape(3, 3) @ local + d.xpos[arm] == pytest.approx(d.site_xpos[tip], abs=1e-12)
    tw.close()


def test_the_scene_is_drawn_from_the_model_and_the_muscles_coloured_by_pressure(square_log):
    path, collected = square_log
    msgs, _, _ = read_all(path)
    tw = Twin()
    m, d = tw.model, tw.data
    atm, full = tw.params.gas.atmospheric_pa, tw.params.valve.supply_pa - tw.params.gas.atmospheric_pa
    by_time = {round(s["t_s"] * 1e9): s for s in collected}
    t, upd = msgs["/scene"][5]
    ent = {e["id"]: e for e in upd["entities"]}
    assert {e: ent[e]["frame_id"] for e in ent} == {"testbed.base": "world", "testbed.arm": "pulley",
                                                    "testbed.reference": "reference", "testbed.muscles": "world",
                                                    "testbed.payload": "pulley"}
    gid = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("link", "pulley", "base_plate", "payload")}
    link = ent["testbed.arm"]["cubes"][0]
    assert [link["size"][k] for k in "xyz"] == pytest.approx(2 * m.geom_size[gid["link"]])
    assert [link["pose"]["position"][k] for k in "xyz"] == pytest.approx(m.geom_pos[gid["link"]])
    pulley = ent["testbed.arm"]["cylinders"][0]
    assert [pulley["size"][k] for k in "xyz"] == pytest.approx([2 * m.geom_size[gid["pulley"]][0]] * 2
                                                                + [2 * m.geom_size[gid["pulley"]][1]])
    plate = ent["testbed.base"]["cubes"][0]
    assert [plate["size"][k] for k in "xyz"] == pytest.approx(2 * m.geom_size[gid["base_plate"]])
    assert ent["testbed.payload"]["spheres"] == []                 # no payload on square-4bar
    assert ent["testbed.reference"]["cubes"][0]["color"] == pytest.approx(dict(zip("rgba", REF_GHOST_RGBA)))
    # the muscles run along their tendons at the sample's angle, coloured and widened by pressure
    s = by_time[t]
    d.qpos[0] = s["angle_rad"]
    mujoco.mj_forward(m, d)
    for k, line in enumerate(ent["testbed.muscles"]["lines"]):
        tid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"muscle_{k + 1}")
        pts = d.wrap_xpos.reshape(-1, 3)[d.ten_wrapadr[tid]:d.ten_wrapadr[tid] + d.ten_wrapnum[tid]]
        assert len(pts) == 4   # anchor, the two tangent points on the pulley, the rim site
        assert np.array([[p[c] for c in "xyz"] for p in line["points"]]) == pytest.approx(pts, abs=1e-12)
        anchor = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"muscle_{k + 1}_anchor")]
        assert [line["points"][0][c] for c in "xyz"] == pytest.approx(anchor)
        x = (s[f"p{k + 1}_pa"] - atm) / full
        assert line["color"] == pytest.approx(dict(zip("rgba", pressure_rgba(s[f"p{k + 1}_pa"], atm, full))), abs=1e-6)
        assert line["thickness"] == pytest.approx(2 * m.tendon_width[tid] * (WIDTH_SCALE[0] + (WIDTH_SCALE[1] - WIDTH_SCALE[0]) * x))
    tw.close()


def test_muscle_colours_are_the_renderers():
    view = pytest.importorskip("pamtwin.render.view")
    assert np.allclose(view.LOW_RGBA, LOW_RGBA) and np.allclose(view.MID_RGBA, MID_RGBA)
    assert np.allclose(view.HIGH_RGBA, HIGH_RGBA) and tuple(view.WIDTH_SCALE) == WIDTH_SCALE
    assert tuple(view.REF_GHOST_RGBA) == REF_GHOST_RGBA
    atm, full = 1e5, 6e5
    assert pressure_rgba(atm, atm, full) == pytest.approx(LOW_RGBA)
    assert pressure_rgba(atm - 5e4, atm, full) == pytest.approx(LOW_RGBA)
    assert pressure_rgba(atm + full / 2, atm, full) == pytest.approx(MID_RGBA)
    assert pressure_rgba(atm + full, atm, full) == pytest.approx(HIGH_RGBA)
    assert pressure_rgba(atm + 0.75 * full, atm, full) == pytest.approx(
        [0.5 * (a + b) for a, b in zip(MID_RGBA, HIGH_RGBA)])


def test_events_at_the_simulated_time_start_payload_change_end(tmp_path):
    text = (ROOT / "models" / "testbed" / "scenarios" / "mass-1kg.yaml").read_text()
    text = text.replace("duration_s: 20.0", "duration_s: 0.6").replace("t_s: 10.0", "t_s: 0.3")
    (tmp_path / "short.yaml").write_text(text)
    out = tmp_path / "m.mcap"
    run_scenario(load_scenario(str(tmp_path / "short.yaml")), out, progress=False)
    msgs, schemas, meta = read_all(out)
    assert_all_valid(msgs, schemas)
    ev = msgs["/events"]
    # the change is at the first sample that holds the new payload (the twin adds it within 1 ms of 0.3 s)
    samples = msgs["/pam/sample"]
    first = next(t for t, m in samples if m["payload_kg"] == 1.0)
    assert 300_000_000 <= first <= 301_000_000
    assert [(t, m["level"], m["message"].split(":")[0].split(" ")[0]) for t, m in ev] == [
        (0, 2, "start"), (first, 2, "payload"), (600_000_000, 2, "end")]
    assert ev[1][1]["message"] == "payload 0.0 kg -> 1.0 kg"
    assert ev[1][1]["timestamp"] == {"sec": 0, "nsec": first}
    scene = dict(msgs["/scene"])
    shown = {t: len({e["id"]: e for e in u["entities"]}["testbed.payload"]["spheres"]) for t, u in scene.items()}
    assert shown == {t: int(t >= first) for t in range(0, 600_000_000, 100_000_000)}
    # metadata: the wall-clock start and the version
    start = datetime.datetime.fromisoformat(meta["pamtwin"]["start_time"])
    assert start.tzinfo is not None and abs((datetime.datetime.now(datetime.timezone.utc) - start).total_seconds()) < 600
    assert meta["pamtwin"]["version"] == __version__ and meta["pamtwin.status"]["status"] == "complete"


@pytest.mark.parametrize("status,level", [("diverged", 4), ("interrupted", 3), ("failed", 4)])
def test_the_end_event_carries_the_exit_status(tmp_path, status, level):
    out = tmp_path / "e.mcap"
    w = RunLogWriter(out, {"name": "x"}, {})
    for k in range(5):
        w.write_sample({"t_s": k * 1e-3, "angle_rad": 0.0, "payload_kg": 0.0})
    w.close(status=status, reason="why", t_end_s=0.005)
    msgs, schemas, _ = read_all(out)
    assert_all_valid({"/events": msgs["/events"]}, schemas)
    t, end = msgs["/events"][-1]
    assert (t, end["level"], end["message"]) == (5_000_000, level, f"end: {status}: why after 5 samples")


def hardware_log(tmp_path) -> pathlib.Path:
    """A CSV recording of the angle and one pressure (no valve, force or payload column) imported as a log."""
    csv = tmp_path / "rec.csv"
    rows = ["t,angle_deg,p_bar"] + [f"{k * 0.001:.3f},{math.sin(k / 50):.6f},{3 + 0.01 * k:.3f}" for k in range(400)]
    csv.write_text("\n".join(rows) + "\n")
    out = tmp_path / "rec.mcap"
    import_csv(csv, {"t": "t_s", "angle_deg": "angle_rad", "p_bar": "p1_pa"}, {"angle_deg": "deg", "p_bar": "bar"}, out)
    return out


def test_a_csv_import_with_a_missing_column_validates(tmp_path):
    out = hardware_log(tmp_path)
    msgs, schemas, _ = read_all(out)
    samples = msgs["/pam/sample"]
    assert len(samples) == 400 and samples[0][1]["u1_v"] is None and samples[0][1]["f2_n"] is None
    assert_all_valid(msgs, schemas)
    assert read_log(out).signal("u1_v") is None   # absent stays absent


# ---- live --------------------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening_addresses(port: int) -> set[str]:
    """The local addresses of the TCP sockets listening on ``port`` (Linux /proc)."""
    out = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = pathlib.Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            f = ln.split()
            addr, p = f[1].split(":")
            if int(p, 16) == port and f[3] == "0A":   # LISTEN
                out.add(socket.inet_ntoa(struct.pack("<I", int(addr, 16))) if len(addr) == 8 else addr)
    return out


SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]


async def watch(port: int, n: int, topic: str = "/pam/sample", deadline_s: float = 120.0):
    """Connect, collect the server info and the advertised channels, subscribe to ``topic``, take ``n`` messages."""
    import websockets
    t_end = time.monotonic() + deadline_s
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None)
            break
        except OSError:
            if time.monotonic() > t_end:
                raise
            await asyncio.sleep(0.05)
    info, channels = None, {}
    async with ws:
        while info is None or len(channels) < 4:
            m = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if m["op"] == "serverInfo":
                info = m
            elif m["op"] == "advertise":
                channels.update({c["topic"]: c for c in m["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels[topic]["id"]}]}))
        got = []
        while len(got) < n:
            m = await asyncio.wait_for(ws.recv(), 30)
            if isinstance(m, bytes) and m[0] == 1:
                sub, t = struct.unpack_from("<IQ", m, 1)
                assert sub == 7
                got.append((t, json.loads(m[13:])))
        return ws.subprotocol, info, channels, got


def test_a_live_run_streams_what_it_logs_on_loopback(tmp_path):
    pytest.importorskip("websockets")
    port = free_port()
    out = tmp_path / "live.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pamtwin", "run", "square-4bar", "--live", "--port", str(port),
                             "--duration", "60", "--no-progress", "-o", str(out)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        subprotocol, info, channels, got = asyncio.run(watch(port, 150))
        bound = listening_addresses(port)
        stdout, stderr = proc.communicate(timeout=60)   # the client left: the run ends, its log finalized
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert subprotocol in SUBPROTOCOLS and info["op"] == "serverInfo"
    assert {t: c["schemaName"] for t, c in channels.items()} == SCHEMAS
    assert all(c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema" for c in channels.values())
    assert not bound or bound == {"127.0.0.1"}, bound
    assert proc.returncode == 130 and "live client disconnected" in stderr, (stdout, stderr)
    log = read_log(out)
    assert log.status == "interrupted" and not log.recovered
    logged = {round(t * 1e9): k for k, t in enumerate(log.signals["t_s"])}
    assert len(got) >= 150
    for t, m in got:
        k = logged[t]
        for f, v in m.items():
            assert (v is None and math.isnan(log.signals[f][k])) or v == log.signals[f][k], (t, f)


@pytest.mark.parametrize("source", ["twin", "hardware"])
def test_play_streams_a_recorded_log(square_log, tmp_path, source):
    pytest.importorskip("websockets")
    from pamtwin.cli.play import play
    path = square_log[0] if source == "twin" else hardware_log(tmp_path)
    msgs, _, _ = read_all(path)
    collected = [m for _, m in msgs["/pam/sample"]]
    ready, result = threading.Event(), {}
    port = free_port()

    def serve():
        result.update(play(path, LiveOptions(port=port, pace=1.0), on_ready=lambda p: ready.set(),
                           wait_for_client_s=60))
    th = threading.Thread(target=serve, daemon=True)
    th.start()
    assert ready.wait(60)
    _, _, channels, got = asyncio.run(watch(port, 120))
    th.join(60)
    # a hardware import has /pam/sample only (version 1); a twin's log its joints and muscles too (version 2)
    assert set(channels) == ({t for t in SCHEMAS if not t.startswith(("/pam/joint/", "/pam/muscle/"))}
                             if source == "hardware" else set(SCHEMAS))
    assert result["status"] in ("complete", "interrupted")
    assert result["samples"] >= 120
    by_time = {round(s["t_s"] * 1e9): s for s in collected}
    assert len(got) >= 120
    for t, m in got:
        s = by_time[t]
        assert m.keys() == s.keys()
        assert m == s, t   # null where the log has null (absent)


def test_live_options_are_checked():
    from pamtwin.errors import LogError
    with pytest.raises(LogError, match="--pace = -1"):
        LiveOptions(pace=-1.0)
    with pytest.raises(LogError, match="--port = 70000"):
        LiveOptions(port=70000)
    assert issubclass(ClientDisconnected, KeyboardInterrupt)


def test_the_layout_file_is_the_builders_and_plots_contract_fields():
    from pamtwin.log import SAMPLE_FIELDS
    from pamtwin.log.live import foxglove_layout
    text = (ROOT / "docs" / "foxglove-layout.json").read_text()
    assert text == foxglove_layout(), "docs/foxglove-layout.json is stale: write foxglove_layout() to it"
    panels = []

    def walk(node):
        if node.get("type") == "panel":
            panels.append(node)
        for item in node.get("items", ()):
            walk(item["content"])
    walk(json.loads(text)["content"])
    kinds = [p["panelType"] for p in panels]
    assert kinds.count("ThreeDee") == 1 and kinds.count("Plot") == 3 and "Log" in kinds
    plotted = [s["value"].split(".")[1] for p in panels if p["panelType"] == "Plot" for s in p["config"]["paths"]]
    assert plotted == ["angle_rad", "angle_ref_rad", "p1_pa", "p1_ref_pa", "p2_pa", "p2_ref_pa", "u1_v", "u2_v"]
    assert all(f in SAMPLE_FIELDS for f in plotted)
    assert all(s["value"].startswith("/pam/sample.") for p in panels if p["panelType"] == "Plot"
               for s in p["config"]["paths"])


def test_live_command_line_errors_are_one_line(cli, square_log, tmp_path):
    path, _ = square_log
    for args, text in [(("play", path), "--live is required"),
                       (("run", "square-4bar", "--live", "--pace", "-2", "-o", tmp_path / "x.mcap"), "--pace = -2.0")]:
        proc = cli(*args)
        lines = [ln for ln in proc.stderr.splitlines() if ln]
        assert proc.returncode == 2 and len(lines) == 1 and text in lines[0], proc.stderr
    with socket.socket() as busy:               # a port in use: one line, and no log file is left
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        out = tmp_path / "busy.mcap"
        proc = cli("run", "square-4bar", "--live", "--port", busy.getsockname()[1], "-o", out, "--duration", "1")
    lines = [ln for ln in proc.stderr.splitlines() if ln]
    assert proc.returncode == 2 and len(lines) == 1 and "cannot serve there" in lines[0], proc.stderr
    assert not out.exists()


# ---- the log contract's version 2: any robot by its description -------------------------------------
def test_the_testbeds_joint_and_muscle_topics_are_its_samples_values(square_log):
    path, collected = square_log
    msgs, _, meta = read_all(path)
    joint, m1, m2 = (msgs[t] for t in ("/pam/joint/hinge", "/pam/muscle/muscle_1", "/pam/muscle/muscle_2"))
    assert len(joint) == len(m1) == len(m2) == len(collected)
    for (tj, j), (_, a), (_, b), s in zip(joint, m1, m2, collected):
        assert tj == round(s["t_s"] * 1e9) and j["t_s"] == s["t_s"]
        assert (j["q_rad"], j["qd_rad_s"], j["q_ref_rad"], j["tau_ref_nm"]) == \
            (s["angle_rad"], s["velocity_rad_s"], s["angle_ref_rad"], s["tau_ref_nm"])
        for k, mm in ((1, a), (2, b)):
            assert (mm["p_pa"], mm["p_ref_pa"], mm["u_v"], mm["f_n"], mm["s_m"]) == \
                (s[f"p{k}_pa"], s[f"p{k}_ref_pa"], s[f"u{k}_v"], s[f"f{k}_n"], s[f"s{k}_m"])
    # the bench's sensors lag and are offset: what the controller read is not the true pressure
    assert any(abs(mm["p_sensed_pa"] - mm["p_pa"]) > 100.0 for _, mm in m1)
    robot = json.loads(meta["pamtwin"]["robot"])
    assert robot["name"] == "testbed" and list(robot["muscles"]) == ["muscle_1", "muscle_2"]
    import hashlib
    assert meta["pamtwin"]["robot_hash"] == hashlib.sha256(meta["pamtwin"]["robot"].encode()).hexdigest()


@pytest.fixture(scope="module")
def delta_logs(tmp_path_factory):
    from pamtwin.robot.run import run_robot_scenario
    from pamtwin.robots.delta.scenario import load_delta_scenario
    d = tmp_path_factory.mktemp("delta")
    out = []
    for name, sets in (("a", ()), ("b", ("payload_kg=0.3",))):
        sc = load_delta_scenario("delta-pick-place", sets, duration_s=0.4)
        run_robot_scenario(sc, d / f"{name}.mcap", progress=False)
        out.append(d / f"{name}.mcap")
    return out


def test_play_streams_a_robot_log_with_its_recorded_view(delta_logs):
    """``play`` of a Delta log: its joints, muscles, plate and its own /tf and /scene, as recorded (the
    testbed's model, which play draws a testbed log's view from, is not the Delta's)."""
    pytest.importorskip("websockets")
    from pamtwin.cli.play import play
    from pamtwin.robot import load_robot
    spec = load_robot("delta")
    msgs, _, _ = read_all(delta_logs[0])
    recorded = {t: m for t, m in msgs["/tf"]}
    ready, result = threading.Event(), {}
    port = free_port()

    def serve():
        result.update(play(delta_logs[0], LiveOptions(port=port, pace=1.0), on_ready=lambda p: ready.set(),
                           wait_for_client_s=60))
    th = threading.Thread(target=serve, daemon=True)
    th.start()
    assert ready.wait(60)
    _, _, channels, got = asyncio.run(watch(port, 5, topic="/tf"))
    th.join(60)
    assert {"/tf", "/scene", "/pam/sample", "/pam/plate"} | {f"/pam/joint/{j}" for j in spec.joints} \
        | {f"/pam/muscle/{m}" for m in spec.muscles} <= set(channels)
    assert result["status"] in ("complete", "interrupted") and len(got) == 5
    for t, m in got:
        assert m == recorded[t], t          # the log's own transforms, at their times


def test_a_delta_log_has_the_view_and_every_joint_and_muscle_and_validates(delta_logs):
    from pamtwin.robot import load_robot
    spec = load_robot("delta")
    msgs, schemas, meta = read_all(delta_logs[0])
    assert_all_valid(msgs, schemas)
    topics = {t: s[0] for t, s in schemas.items()}
    assert topics["/tf"] == "foxglove.FrameTransforms" and topics["/scene"] == "foxglove.SceneUpdate"
    assert {f"/pam/joint/{j}" for j in spec.joints} | {f"/pam/muscle/{m}" for m in spec.muscles} <= set(topics)
    n = len(msgs["/pam/sample"])
    assert all(len(msgs[f"/pam/joint/{j}"]) == n for j in spec.joints)
    # /tf places each moving body where MuJoCo's kinematics puts it: the plate frame is the plate's position
    plate = msgs["/pam/plate"]
    for (t, tf) in msgs["/tf"][:5]:
        frames = {x["child_frame_id"]: x for x in tf["transforms"]}
        assert set(spec.frames) <= set(frames)
        row = next(p for tt, p in plate if tt == t)
        base_z = 0.8                                   # the base body's height in the model
        got = frames["plate"]["translation"]
        assert abs(got["x"] - row["x_m"]) < 1e-9 and abs(got["z"] - base_z - row["z_m"]) < 1e-9
    # the joints' and muscles' topics carry /pam/sample's values (axis 1 as the arm, the muscles in model order)
    for (_, jm), (_, sm) in zip(msgs["/pam/joint/axis_1"], msgs["/pam/sample"]):
        assert (jm["q_rad"], jm["q_ref_rad"]) == (sm["angle_rad"], sm["angle_ref_rad"])
    for k, mu in enumerate(spec.muscles, start=1):
        for (_, mm), (_, sm) in zip(msgs[f"/pam/muscle/{mu}"], msgs["/pam/sample"]):
            assert (mm["p_pa"], mm["f_n"]) == (sm[f"p{k}_pa"], sm[f"f{k}_n"])
    scene = msgs["/scene"][0][1]
    frames = {e["frame_id"] for e in scene["entities"]}
    assert "plate" in frames and "upper_arm_1" in frames and "world" in frames
    lines = next(e for e in scene["entities"] if e["id"] == "delta.muscles")["lines"]
    assert len(lines) == 6


def test_compare_of_logs_of_two_robots_is_a_one_line_error(delta_logs, tmp_path):
    from pamtwin.analysis.compare import CompareError, compare_logs
    from pamtwin.robot.run import load_robot_scenario, run_robot_scenario
    arm = tmp_path / "arm.mcap"
    run_robot_scenario(load_robot_scenario("arm2-square", duration_s=0.05), arm, progress=False)
    with pytest.raises(CompareError, match="no joint or muscle in common") as e:
        compare_logs(arm, delta_logs[0])
    assert "\n" not in str(e.value)


def test_compare_of_two_delta_logs_reports_every_joint_and_muscle(delta_logs, tmp_path):
    from pamtwin.analysis.compare import compare_logs
    from pamtwin.robot import load_robot
    spec = load_robot("delta")
    res = compare_logs(*delta_logs, plot_dir=tmp_path / "plots")
    names = set(res.comparison.signals)
    assert {f"{j}.q" for j in spec.joints} <= names and {f"{m}.p" for m in spec.muscles} <= names
    assert {f"{m}.u" for m in spec.muscles} <= names
    # axis 2 and 3 move (and differ with the payload), which a comparison of axis 1 alone would not show
    assert res.comparison.signals["axis_2.q"].rmse > 0
    same = compare_logs(delta_logs[0], delta_logs[0])
    assert all(s.rmse == 0 for s in same.comparison.signals.values())
    assert len(res.plots) == len(names)


def test_the_delta_runs_on_the_bench_profile_through_its_sensors(tmp_path):
    out = tmp_path / "bench.mcap"
    r = subprocess.run([sys.executable, "-m", "pamtwin", "run", "delta-pick-place", "--profile", "bench",
                        "--duration", "0.3", "-o", str(out), "-q", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert "placement_error_mm" in s or any("placement" in k for k in s)
    msgs, _, meta = read_all(out)
    params = json.loads(meta["pamtwin"]["params"])
    assert params["valve"]["model"] == "iso6358" and params["muscle"]["force_law"] == "map"
    sensed = [m["p_sensed_pa"] - m["p_pa"] for _, m in msgs["/pam/muscle/axis_1_a"]]
    assert max(abs(x) for x in sensed) > 100.0          # the sensor's lag and offset act
    r = subprocess.run([sys.executable, "-m", "pamtwin", "run", "delta-pick-place", "--profile", "wet",
                        "-o", str(tmp_path / "x.mcap")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1

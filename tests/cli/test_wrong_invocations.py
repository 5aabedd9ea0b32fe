"""A table of wrong invocations of every subcommand: each exits 2 with exactly one line
of at most MAX_LINE characters on stderr, no traceback, within a time bound, and starts
nothing (no vehicle, agent, network session or simulation).

The cases run in-process (`cli.main`), a few also as real processes. Placeholders in the
argv (`{good}`, `{file}`, ...) are paths of the files `world` makes.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli.invoke import assert_refused, invoke

REPO = Path(__file__).resolve().parents[2]
BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + k)}: &{chr(98 + k)} [{', '.join([f'*{chr(97 + k)}'] * 10)}]\n" for k in range(8)
)


def _run_dir(path: Path, metrics: str | None = None, trajectory: str | None = None,
             summary: str | None = None) -> Path:
    from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS

    path.mkdir()
    (path / "metrics.csv").write_text(
        metrics if metrics is not None
        else ",".join(METRICS_COLUMNS) + "\n" + ",".join(["0.0"] * 11) + "\n")
    (path / "trajectory.csv").write_text(
        trajectory if trajectory is not None
        else ",".join(TRAJECTORY_COLUMNS) + "\n0.0,1,0,0,10,0,0,0\n")
    (path / "summary.json").write_text(summary if summary is not None else '{"mission": "x"}')
    return path


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    d = tmp_path_factory.mktemp("wrong")
    files: dict[str, str] = {}

    def put(name: str, content: str | bytes) -> None:
        path = d / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        files[name.replace(".", "_").replace("-", "_")] = str(path)

    files["good"] = str(REPO / "mission" / "demo.yaml")
    # A grid start without a geofence (the shipped one has one: regridded to 100 000
    # agents it would start outside it, before the cost check these cases are about).
    (d / "grid.yaml").write_text((REPO / "mission" / "no-goal-planar.yaml").read_text()
                                 .split("\nflight:\n")[0] + "\n")
    files["grid"] = str(d / "grid.yaml")
    files["dir"] = str(d)
    put("file", "not a directory\n")
    put("latin1.yaml", "name: caf\xe9\n".encode("latin-1"))
    put("latin1.csv", b"1,2,\xff\n")
    put("deep.yaml", "a: " + "[" * 2000 + "]" * 2000 + "\n")
    put("deepmap.yaml", "".join("  " * k + f"k{k}:\n" for k in range(300)))
    put("bomb.yaml", BOMB)
    put("unhashable.yaml", "? [1, 2]\n: 3\n")
    put("big.yaml", "# padding\n" * 120_000)
    put("big.csv", "1,2,3\n" * 200_000)
    put("list.yaml", "- 1\n- 2\n")
    put("bigint.yaml", "swarm: {agents: " + "9" * 5000 + "}\n")
    put("badzenoh.json5", "{ mode: 'peer', listen: { endpoints: 5 } }\n")
    put("fleet41.yaml", "count: 41\n")
    put("fleetbad.yaml", "spacing: 1e308\n")
    put("neighbours.yaml", "neighbours: [[1e155, 0, 0]]\n")
    put("hz.yaml", (REPO / "mission" / "demo.yaml").read_text().replace(
        "  seed: 0\n", "  seed: 0\n  physics_hz: 999999990\n  control_hz: 30\n"))
    files["run"] = str(_run_dir(d / "run"))
    files["header"] = str(_run_dir(d / "header", metrics="a,b,c\n1,2,3\n"))
    files["columns"] = str(_run_dir(d / "columns", trajectory="t,id,x,y,z,vx,vy,vz\n0,1,2\n"))
    files["words"] = str(_run_dir(d / "words",
                                  trajectory="t,id,x,y,z,vx,vy,vz\n0,1,a,b,c,d,e,f\n"))
    files["nantime"] = str(_run_dir(d / "nantime",
                                    trajectory="t,id,x,y,z,vx,vy,vz\nnan,1,0,0,0,0,0,0\n"))
    files["summary"] = str(_run_dir(d / "summary", summary='{"steps_fired": [{"index": 1}]}'))
    files["summary2"] = str(_run_dir(d / "summary2", summary='{"steps_fired": "soon"}'))
    files["summary3"] = str(_run_dir(d / "summary3", summary="{not json"))
    files["summary4"] = str(_run_dir(d / "summary4", summary="[1, 2]"))
    pngdir = _run_dir(d / "pngdir")
    (pngdir / "metrics.png").mkdir()
    files["pngdir"] = str(pngdir)
    files["empty"] = str(d / "emptyrun")
    (d / "emptyrun").mkdir()
    return files


SIM = [
    ["sim"],
    ["sim", "{dir}/missing.yaml"],
    ["sim", "{dir}"],
    ["sim", "{latin1_yaml}"],
    ["sim", "{deep_yaml}"],
    ["sim", "{deepmap_yaml}"],
    ["sim", "{bomb_yaml}"],
    ["sim", "{unhashable_yaml}"],
    ["sim", "{big_yaml}"],
    ["sim", "{list_yaml}"],
    ["sim", "{bigint_yaml}"],
    ["sim", "{hz_yaml}"],
    ["sim", "{grid}", "--agents", "2000", "--duration", "100000"],
    ["sim", "{good}", "--bogus"],
    ["sim", "{good}", "--out", ""],
    ["sim", "{good}", "--out", "{file}"],
    ["sim", "{good}", "--out", "{file}/run"],
    ["sim", "{good}", "--out", "/proc/visswarm-run"],
    ["sim", "{good}", "--out", "/proc/self/visswarm"],
    ["sim", "{good}", "--out", "{run}"],
    ["sim", "{grid}", "--agents", "100000"],
    ["sim", "{good}", "--agents", "6"],
    *[["sim", "{good}", "--duration", v] for v in
      ("inf", "-inf", "nan", "0", "-1", "1e308", "abc", "", "2e6")],
    *[["sim", "{good}", "--agents", v] for v in ("0", "-5", "100001", "1.5", "x", "1e3")],
    *[["sim", "{good}", "--seed", v] for v in ("-1", str(2**40), "x", "0.5")],
]

SITL = [
    *[["sitl", "--count", v] for v in ("0", "-1", "41", "256", "x", "1.5")],
    *[["sitl", "--base-port", v] for v in ("80", "0", "70000", "65500", "x")],
    ["sitl", "--count", "40", "--base-port", "65490"],
    *[["sitl", "--gcs-port", v] for v in ("0", "70000", "x")],
    ["sitl", "--fleet", "{dir}/missing.yaml"],
    ["sitl", "--fleet", "{latin1_yaml}"],
    ["sitl", "--fleet", "{bomb_yaml}"],
    ["sitl", "--fleet", "{deep_yaml}"],
    ["sitl", "--fleet", "{unhashable_yaml}"],
    ["sitl", "--fleet", "{big_yaml}"],
    ["sitl", "--fleet", "{fleet41_yaml}"],
    ["sitl", "--fleet", "{fleetbad_yaml}"],
    ["sitl", "--fleet", "{list_yaml}"],
    ["sitl", "--tlog-dir", "{file}"],
    ["sitl", "--tlog-dir", "/proc/visswarm-tlogs"],
    ["sitl", "--bogus"],
]

AGENT_OK = ["--id", "1", "--connect", "udpin://127.0.0.1:14540"]
AGENT = [
    ["agent"],
    ["agent", "--id", "1"],
    ["agent", "--connect", "udpin://0.0.0.0:14540"],
    *[["agent", "--id", v, "--connect", "udpin://0.0.0.0:14540"] for v in
      ("0", "256", "-1", "x", "1.0")],
    *[["agent", "--id", "1", "--connect", v] for v in
      ("bogus://x", "x", "udpin://0.0.0.0:99999", "udpin://0.0.0.0:0", "udpin://0.0.0.0",
       "udpin://0.0.0.0:port", "tcp://", "serial://", "udpin://host name:14540", "")],
    *[[*AGENT_OK, flag, v] for flag in ("--zenoh-listen", "--zenoh-connect") for v in
      ("garbage", "tcp/127.0.0.1:99999", "tcp/127.0.0.1", "foo/bar:1", "tcp/", "/x:1",
       "tcp/127.0.0.1:0")],
    [*AGENT_OK, "--zenoh-config", "{dir}/missing.json5"],
    [*AGENT_OK, "--zenoh-config", "{badzenoh_json5}"],
    [*AGENT_OK, "--log-dir", "{file}"],
    [*AGENT_OK, "--log-dir", "/proc/visswarm-logs"],
    *[[*AGENT_OK, "--connect-timeout", v] for v in ("0", "-1", "nan", "inf", "x", "1e9")],
    [*AGENT_OK, "--swarm", "a/b"],
    [*AGENT_OK, "--swarm", ""],
    [*AGENT_OK, "--mission", "{latin1_yaml}"],
    [*AGENT_OK, "--mission", "{bomb_yaml}"],
    [*AGENT_OK, "--mission", "{dir}/missing.yaml"],
]

MISSION = [
    ["mission"],
    ["mission", "bogus"],
    ["mission", "run"],
    ["mission", "run", "{dir}/missing.yaml"],
    ["mission", "run", "{latin1_yaml}"],
    ["mission", "run", "{deep_yaml}"],
    ["mission", "run", "{unhashable_yaml}"],
    *[["mission", "run", "{good}", "--ready-timeout", v] for v in
      ("nan", "0", "-1", "inf", "x", "1e9")],
    ["mission", "run", "{good}", "--out", "{file}"],
    ["mission", "run", "{good}", "--out", "{run}"],
    ["mission", "run", "{good}", "--out", "/proc/visswarm-run"],
    ["mission", "run", "{good}", "--zenoh-listen", "garbage"],
    *[["mission", "status", "--wait", v] for v in ("inf", "nan", "0", "-1", "x", "1e6")],
    *[["mission", "status", flag, v] for flag in ("--zenoh-listen", "--zenoh-connect")
      for v in ("garbage", "tcp/127.0.0.1:99999", "udp/[::1]:123456")],
    ["mission", "status", "--zenoh-config", "{badzenoh_json5}"],
    ["mission", "status", "--zenoh-config", "{dir}/missing.json5"],
    ["mission", "status", "--swarm", "a/b"],
    ["mission", "status", "--agents", "1"],
    ["mission", "target"],
    ["mission", "target", "1", "2"],
    ["mission", "target", "1", "2", "x"],
    ["mission", "target", "1", "2", "inf"],
    ["mission", "target", "1", "2", "nan"],
    ["mission", "target", "1e308", "0", "0"],
    ["mission", "target", "1", "2", "3", "4"],
    ["mission", "target", "1", "2", "3", "--agents", "0"],
    ["mission", "release"],
    *[["mission", "release", "--agents", v] for v in ("0", "1,x", "256", "", ",", "-1")],
    *[["mission", action, "--agents", "x"] for action in ("land", "abort")],
    *[["mission", action, "--wait", "inf"] for action in ("target", "land", "abort")],
]

PLOT = [
    ["plot"],
    ["plot", "{dir}/missing"],
    ["plot", "{empty}"],
    ["plot", "{file}"],
    ["plot", "{header}"],
    ["plot", "{columns}"],
    ["plot", "{words}"],
    ["plot", "{nantime}"],
    ["plot", "{summary}"],
    ["plot", "{summary2}"],
    ["plot", "{summary3}"],
    ["plot", "{summary4}"],
    ["plot", "{pngdir}"],
]

OBS_OK = ["--neighbour", "1", "0", "0"]
OBSERVE = [
    ["observe", "-o", "{dir}/x.png"],
    ["observe", "--neighbour", "1", "2", "-o", "{dir}/x.png"],
    ["observe", "--neighbour", "x", "0", "0", "-o", "{dir}/x.png"],
    *[["observe", "--neighbour", v, "0", "0", "-o", "{dir}/x.png"] for v in
      ("nan", "inf", "1e155", "-1e300")],
    *[[*OBS_OK, "--radius", v, "-o", "{dir}/x.png"] for v in ("0", "-1", "nan", "inf", "1e308")],
    *[[*OBS_OK, "--resolution", h, w, "-o", "{dir}/x.png"] for h, w in
      (("0", "0"), ("1", "360"), (str(2**40), str(2**40)), ("x", "y"), ("-5", "10"))],
    ["observe", *OBS_OK, "-o", "{dir}/x.txt"],
    ["observe", *OBS_OK, "-o", "{dir}"],
    ["observe", *OBS_OK, "-o", "{dir}/nofolder/x.png"],
    ["observe", *OBS_OK, "-o", "/proc/x.png"],
    ["observe", *OBS_OK, "-o", "{file}/x.png"],
    *[["observe", "--file", f, "-o", "{dir}/x.png"] for f in
      ("{dir}/missing.csv", "{latin1_yaml}", "{latin1_csv}", "{deep_yaml}", "{bomb_yaml}",
       "{unhashable_yaml}", "{big_csv}", "{neighbours_yaml}", "{file}", "{list_yaml}")],
]

DEMO = [
    *[["demo", "--agents", v] for v in ("0", "41", "51", "x", "-1")],
    *[["demo", "--timeout", v] for v in ("0", "nan", "inf", "-1", "1e9")],
    ["demo", "--mission", "{dir}/missing.yaml"],
    ["demo", "--mission", "{latin1_yaml}"],
    ["demo", "--mission", "{bomb_yaml}"],
    ["demo", "--out", "{file}"],
    ["demo", "--out", "/proc/visswarm-demo"],
    ["demo", "--swarm", "a/b"],
]

TOP = [[], ["bogus"], ["--bogus"], ["sim", "{good}", "extra"]]

CASES = SIM + SITL + AGENT + MISSION + PLOT + OBSERVE + DEMO + TOP


def test_the_table_is_large() -> None:
    assert len(CASES) >= 200


@pytest.mark.timeout(300)
def test_every_wrong_invocation_is_one_line_and_exit_2(
    world: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # a case that wrongly ran would write here, not in the repo
    failures = []
    for case in CASES:
        argv = [part.format(**world) for part in case]
        outcome = invoke(argv, timeout=60.0)
        try:
            assert_refused(outcome, argv)
        except AssertionError as error:
            failures.append(f"{argv}: {error}")
    assert not failures, "\n".join(failures[:20])
    assert list(tmp_path.iterdir()) == []  # nothing ran


def test_messages_name_what_is_wrong(
    world: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    expected = [
        (["sim", "{good}", "--out", "{file}/run"], "{file}/run"),
        (["sim", "{good}", "--out", "{run}"], "--force"),
        (["sim", "{good}", "--out", ""], "--out"),
        (["sim", "{grid}", "--agents", "100000"], "set observation.range"),
        (["sim", "{hz_yaml}"], "sim.physics_hz"),
        (["sim", "{grid}", "--agents", "2000", "--duration", "100000"], "would take"),
        (["sim", "{latin1_yaml}"], "not UTF-8"),
        (["sim", "{deep_yaml}"], "nested deeper"),
        (["sim", "{bomb_yaml}"], "aliases"),
        (["sim", "{unhashable_yaml}"], "key"),
        (["sim", "{big_yaml}"], "larger than"),
        (["sitl", "--count", "41"], "--count"),
        (["agent", *AGENT_OK, "--zenoh-listen", "tcp/127.0.0.1:99999"], "port must be"),
        (["agent", "--id", "1", "--connect", "bogus://x"], "MAVSDK URL"),
        (["agent", *AGENT_OK, "--zenoh-config", "{badzenoh_json5}"], "expected list"),
        (["agent", *AGENT_OK, "--log-dir", "{file}"], "{file}"),
        (["mission", "status", "--wait", "inf"], "finite"),
        (["plot", "{header}"], "header"),
        (["plot", "{columns}"], "line 2"),
        (["plot", "{pngdir}"], "metrics.png"),
        (["plot", "{summary}"], "steps_fired[0]"),
    ]
    for case, needle in expected:
        argv = [part.format(**world) for part in case]
        line = assert_refused(invoke(argv), argv)
        assert needle.format(**world) in line, (argv, line)


@pytest.mark.timeout(240)
@pytest.mark.parametrize("case", [
    ["sim", "{bomb_yaml}"],
    ["sitl", "--count", "41"],
    ["agent", "--id", "1", "--connect", "udpin://0.0.0.0:14540", "--zenoh-listen", "garbage"],
    ["mission", "target", "1", "2"],
    ["plot", "{columns}"],
], ids=lambda case: case[0])
def test_a_few_as_real_processes(world: dict[str, str], case: list[str]) -> None:
    argv = [part.format(**world) for part in case]
    result = subprocess.run([sys.executable, "-m", "visswarm_fly.cli", *argv],
                            capture_output=True, text=True, cwd=REPO, timeout=120)
    assert result.returncode == 2, result
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and len(lines[0]) <= 300, lines


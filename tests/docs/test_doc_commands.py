"""Every `visswarm-fly ...` command line of README.md and docs/*.md works as written.

The table COVERAGE says, for each command exactly as the docs print it, how it is checked:

- RUN: run as written (in a fresh directory holding the repository's mission/ and sitl/).
- SHORT: run with a shortened variant (a `sim` for 2 s instead of minutes, its own
  `--out`); the variant keeps every other argument of the doc's line.

A `sim` run here must not warn of agents closer than 3 m: the docs show no unsafe run as
a routine example.
- PARSE: needs a live swarm, vehicles or the field's hardware (demo, sitl, agent, mission
  run and the one-shot mission commands): the real parser takes the line (a wrong flag or
  value exits 2) and `<subcommand> --help` answers; agent and mission lines must name
  `--keys DIR` or `--insecure`.

A doc that gains a command the table does not cover, or a table row no doc has any more,
fails the first test: review the new line, then add it to the table.
"""

from __future__ import annotations

import os
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.docs.doc_commands import ROOT, all_doc_commands
from visswarm_fly.cli import build_parser, main

# quickstart.md's $Z, as it defines it
Z = ("--keys runs/keys-ground --zenoh-connect tls/127.0.0.1:7448 --zenoh-connect tls/127.0.0.1:7449"
     " --zenoh-connect tls/127.0.0.1:7450")


@dataclass(frozen=True)
class Check:
    how: str  # "run", "short" or "parse"
    argv: str = ""  # the variant run or parsed ("" = the doc's line itself)


RUN, PARSE = Check("run"), Check("parse")


def short(argv: str) -> Check:
    return Check("short", argv)


def parse(argv: str) -> Check:
    return Check("parse", argv)


COVERAGE: dict[tuple[str, str], Check] = {
    ("README.md", "visswarm-fly sim mission/shared-goal.yaml --out runs/shared-goal"):
        short("sim mission/shared-goal.yaml --out runs/shared-goal --duration 2"),
    ("README.md", "visswarm-fly plot runs/shared-goal"): RUN,
    ("README.md", "visswarm-fly check mission/shared-goal.yaml"): RUN,
    ("README.md", "visswarm-fly rehearse demo --fault kill:2@20"): PARSE,
    ("docs/quickstart.md", "visswarm-fly check mission/demo.yaml"): RUN,
    # rehearsals are slow for this table: tests/rehearsal rehearses these (the kill too)
    ("docs/quickstart.md",
     "visswarm-fly rehearse mission/demo.yaml --fault kill:2@20 --out runs/demo-kill-2"): PARSE,
    ("docs/simulator.md", "visswarm-fly rehearse demo --out runs/demo-rehearsal"): PARSE,
    ("docs/simulator.md", "visswarm-fly rehearse demo --fault kill:2@20 --fault ground@50+8"):
        PARSE,
    ("docs/simulator.md", "visswarm-fly check mission/demo.yaml"): RUN,
    ("README.md", "visswarm-fly view runs/shared-goal"): RUN,
    ("README.md", "visswarm-fly animate runs/shared-goal -o runs/shared-goal.gif --speed 8"): RUN,
    ("README.md", "visswarm-fly observe --neighbour 2 0 0 --neighbour 1 3 2"): RUN,
    ("docs/agent.md",
     "visswarm-fly agent --id K --connect URL [--swarm NAME] [--mission MISSION]"):
        parse("agent --id 1 --connect udpin://0.0.0.0:14540 --swarm s"
              " --mission mission/demo.yaml --insecure"),
    ("docs/flight.md", "visswarm-fly agent --id 3 --connect serial:///dev/ttyAMA0:921600 --keys"
     " /etc/visswarm/keys --zenoh-listen tls/10.0.0.13:7447 --zenoh-connect tls/10.0.0.2:7447"
     " --zenoh-connect tls/10.0.0.11:7447 --zenoh-connect tls/10.0.0.12:7447"): PARSE,
    ("docs/flight.md", "visswarm-fly mission run mission/field.yaml --keys keys/ --zenoh-listen"
     " tls/10.0.0.2:7447 --zenoh-connect tls/10.0.0.11:7447 --zenoh-connect tls/10.0.0.12:7447"
     " --zenoh-connect tls/10.0.0.13:7447"): PARSE,
    ("docs/flight.md", "visswarm-fly agent --id 3 --connect serial:///dev/ttyAMA0:921600"
     " --zenoh-config zenoh-field.json5 --keys /etc/visswarm/keys"): PARSE,
    ("docs/flight.md",
     "visswarm-fly mission run mission/field.yaml --zenoh-config zenoh-field.json5 --keys keys/"):
        PARSE,
    ("docs/flight.md", "visswarm-fly keys init keys/ --agents 6"): RUN,
    ("docs/flight.md", "visswarm-fly keys init keys/ --ids 1,2,3 --host 10.0.0.2 --host"
     " 10.0.0.11 --host 10.0.0.12 --host 10.0.0.13"):
        short("keys init keys-hosts/ --ids 1,2,3 --host 10.0.0.2 --host 10.0.0.11"
              " --host 10.0.0.12 --host 10.0.0.13"),  # a second directory: the doc's alternative
    ("docs/flight.md", "visswarm-fly keys zenoh-config keys/ --node agent-3 --listen"
     " tls/10.0.0.13:7447 --connect tls/10.0.0.2:7447 --connect tls/10.0.0.11:7447"
     " --connect tls/10.0.0.12:7447"): RUN,
    ("docs/flight.md",
     "visswarm-fly agent --id 3 --connect serial:///dev/ttyAMA0:921600"
     " --keys /etc/visswarm/keys ..."):
        parse("agent --id 3 --connect serial:///dev/ttyAMA0:921600 --keys /etc/visswarm/keys"),
    ("docs/flight.md", "visswarm-fly mission run mission/field.yaml --keys keys-ground/ ..."):
        parse("mission run mission/field.yaml --keys keys-ground/"),
    ("docs/flight.md", "visswarm-fly mission land --keys keys-ground/ ..."):
        parse("mission land --keys keys-ground/"),
    ("docs/flight.md", "visswarm-fly keys export keys/ --node agent-3 --out keys-agent-3/"): RUN,
    ("docs/quickstart.md", "visswarm-fly demo"): PARSE,
    ("docs/quickstart.md", "visswarm-fly demo --agents 3 --out runs/demo-3"): PARSE,
    ("docs/quickstart.md", "visswarm-fly demo --dashboard"): PARSE,
    ("docs/quickstart.md", "visswarm-fly sim mission/demo.yaml --out runs/sim-demo"):
        short("sim mission/demo.yaml --out runs/sim-demo --duration 2"),
    ("docs/quickstart.md", "visswarm-fly view runs/sim-demo"): RUN,
    ("docs/quickstart.md", "visswarm-fly keys init runs/keys --agents 3"): RUN,
    ("docs/quickstart.md", "visswarm-fly keys export runs/keys --node $n --out runs/keys-$n"):
        short("keys export runs/keys --node agent-1 --out runs/keys-agent-1"),
    ("docs/quickstart.md", "visswarm-fly sitl --count 3"): PARSE,
    **{
        ("docs/quickstart.md", f"visswarm-fly agent --id {k} --connect udpin://0.0.0.0:{14539 + k}"
         f" --keys runs/keys-agent-{k} --zenoh-listen tls/127.0.0.1:{7447 + k} "
         + " ".join(f"--zenoh-connect tls/127.0.0.1:{p}" for p in (7447, 7448, 7449, 7450)
                    if p != 7447 + k)
         + " --log-dir runs/logs"): PARSE
        for k in (1, 2, 3)
    },
    ("docs/quickstart.md", "visswarm-fly mission run demo-3.yaml --out runs/by-hand --keys"
     " runs/keys-ground --zenoh-listen tls/127.0.0.1:7447 --zenoh-connect tls/127.0.0.1:7448"
     " --zenoh-connect tls/127.0.0.1:7449 --zenoh-connect tls/127.0.0.1:7450"): PARSE,
    ("docs/quickstart.md", "visswarm-fly mission status $Z"): PARSE,
    ("docs/quickstart.md", "visswarm-fly mission target 0 20 10 --agents 1,3 $Z"): PARSE,
    ("docs/quickstart.md", "visswarm-fly mission release --agents 2 $Z"): PARSE,
    ("docs/quickstart.md", "visswarm-fly mission land $Z"): PARSE,
    ("docs/quickstart.md", "visswarm-fly mission abort $Z"): PARSE,
    ("docs/quickstart.md", "visswarm-fly mission resume 2 $Z"): PARSE,
    ("docs/simulator.md", "visswarm-fly sim mission/shared-goal.yaml"):
        short("sim mission/shared-goal.yaml --duration 2"),
    ("docs/simulator.md", "visswarm-fly sim shared-goal"): short("sim shared-goal --duration 2"),
    ("docs/simulator.md",
     "visswarm-fly sim mission/large-swarm.yaml --duration 20 --out /tmp/big"):
        short("sim mission/large-swarm.yaml --duration 1 --out big"),
    # run whole (~20 s): its comment says it is safe
    ("docs/simulator.md", "visswarm-fly sim mission/large-swarm.yaml --agents 100 --seed 3"): RUN,
    ("docs/simulator.md", "visswarm-fly plot runs/shared-goal-20261212-230000"):
        short("plot {latest shared-goal-}"),  # the directory the sim above just wrote
    ("docs/simulator.md",
     "visswarm-fly sim mission/leaders-followers.yaml --seed 1 --out runs/lf-1"):
        short("sim mission/leaders-followers.yaml --seed 1 --out runs/lf-1 --duration 2"),
    ("docs/simulator.md",
     "visswarm-fly sim mission/leaders-followers.yaml --seed 2 --out runs/lf-2"):
        short("sim mission/leaders-followers.yaml --seed 2 --out runs/lf-2 --duration 2"),
    ("docs/simulator.md", "visswarm-fly compare runs/lf-1 runs/lf-2 -o runs/lf-seeds.png"): RUN,
    ("docs/simulator.md", "visswarm-fly demo --out runs/compare-demo/demo-flight"): PARSE,
    ("docs/simulator.md", "visswarm-fly sim mission/demo.yaml --out runs/compare-demo/demo-sim"):
        short("sim mission/demo.yaml --out runs/compare-demo/demo-sim --duration 12"),
    # the flight is not flown here: the sim (past its step 1 at 10 s) compared with itself
    ("docs/simulator.md", "visswarm-fly compare runs/compare-demo/demo-sim"
     " runs/compare-demo/demo-flight -o docs/img/compare-demo.png"):
        short("compare runs/compare-demo/demo-sim runs/compare-demo/demo-sim"
              " -o compare-demo.png"),
    # the sweeps: planned whole (every setting validated), not run (minutes of CPU)
    ("docs/simulator.md", "visswarm-fly sweep mission/sweeps/range-limit.yaml --plan"): RUN,
    ("docs/simulator.md",
     "visswarm-fly sweep range-limit --seeds 4 --duration 60 --out runs/range-limit-small"):
        short("sweep range-limit --seeds 4 --duration 60 --out runs/range-limit-small --plan"),
    ("docs/simulator.md", "visswarm-fly sweep range-limit --engine dask --workers 2"): PARSE,
    ("docs/simulator.md", "visswarm-fly sweep range-limit --engine dask --address"
     " tcp://HOST:8786 --out /shared/sweeps/range-limit"): PARSE,
    ("docs/sitl.md", "visswarm-fly sitl --count 5"): PARSE,
    ("docs/viewing.md", "visswarm-fly sim mission/leaders-followers.yaml --out runs/lf"):
        short("sim mission/leaders-followers.yaml --out runs/lf --duration 2"),
    ("docs/viewing.md", "visswarm-fly view runs/lf -o runs/lf.html"): RUN,
    ("docs/viewing.md", "visswarm-fly animate runs/lf -o runs/lf.gif"): RUN,
    ("docs/viewing.md", "visswarm-fly animate runs/lf -o runs/lf.mp4 --fps 25 --speed 2"): RUN,
    ("docs/viewing.md",
     "visswarm-fly mission run mission/field.yaml --keys keys-ground/ --dashboard"): PARSE,
    ("docs/viewing.md",
     "visswarm-fly mission run mission/field.yaml --keys keys-ground/ --dashboard 0.0.0.0:8080"
     " --dashboard-cert cert.pem --dashboard-key key.pem"): PARSE,
    ("docs/viewing.md", "visswarm-fly demo --dashboard 8090"): PARSE,
    ("docs/sitl.md", "visswarm-fly sitl --count 5 --base-port 24000 --fleet sitl/fleet.yaml"):
        PARSE,
    ("docs/sitl.md", "visswarm-fly sitl --count 3 --gcs-port 14550"): PARSE,
    ("docs/sitl.md", "visswarm-fly sitl --tlog-dir runs/tlogs"): PARSE,
    ("docs/sitl.md",
     "visswarm-fly sitl --count 16 --mission mission/crossing.yaml --traffic-start signal"):
        PARSE,
    ("docs/viewing.md", "visswarm-fly observe --neighbour 4 0 0 --outsider 0 5 0 1.5 --cylinder"
     " -5 0 1 -5 5 --box 2 -8 -1 4 -6 1 -o runs/semantic.png"): RUN,
}


def _argv(doc_line: str, check: Check, cwd: Path) -> list[str]:
    line = check.argv or doc_line.removeprefix("visswarm-fly ")
    words = shlex.split(line.replace("$Z", Z))
    if "{latest" in line:  # "{latest PREFIX}": the newest runs/PREFIX* directory
        prefix = line.split("{latest ")[1].rstrip("}")
        newest = max((cwd / "runs").glob(prefix + "*"), key=lambda p: p.stat().st_mtime)
        words = [w for w in words if not w.startswith("{") and not w.endswith("}")]
        words.append(str(newest.relative_to(cwd)))
    return words


def test_every_doc_command_is_in_the_table() -> None:
    in_docs = all_doc_commands()
    missing = [c for c in in_docs if c not in COVERAGE]
    assert not missing, f"doc commands the table does not cover (review, then add): {missing}"
    gone = [c for c in COVERAGE if c not in in_docs]
    assert not gone, f"table rows no doc has any more: {gone}"


def _parse_checks() -> list[tuple[str, str]]:
    return [key for key, check in COVERAGE.items() if check.how == "parse"]


@pytest.mark.parametrize(("doc", "line"), _parse_checks())
def test_live_command_parses_and_its_help_answers(
    doc: str, line: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    words = _argv(line, COVERAGE[(doc, line)], tmp_path)
    build_parser().parse_args(words)  # a wrong flag or value: SystemExit(2), the test fails
    if words[0] in ("agent", "mission"):
        assert "--keys" in words or "--insecure" in words, f"{doc}: {line}: no --keys/--insecure"
    path = words[:2] if words[0] in ("mission", "keys") else words[:1]
    with pytest.raises(SystemExit) as ended:
        main([*path, "--help"])
    assert ended.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_runnable_doc_commands_work_in_document_order(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """RUN and SHORT lines, one working directory per document, in the document's order
    (README's `plot` draws what its `sim` wrote)."""
    by_doc: dict[str, list[tuple[str, Check]]] = {}
    for (doc, line), check in COVERAGE.items():
        if check.how in ("run", "short"):
            by_doc.setdefault(doc, []).append((line, check))
    for doc, lines in by_doc.items():
        cwd = tmp_path / doc.replace("/", "_")
        cwd.mkdir()
        for name in ("mission", "sitl"):
            os.symlink(ROOT / name, cwd / name)
        monkeypatch.chdir(cwd)
        for line, check in lines:
            words = _argv(line, check, cwd)
            status = main(words)
            out = capsys.readouterr()
            assert status == 0, f"{doc}: {line} -> {words}: exit {status}\n{out.err}"
            assert "Traceback" not in out.err, f"{doc}: {line}\n{out.err}"
            # the docs show no unsafe run as a routine example
            assert "came closer than" not in out.err, f"{doc}: {line}\n{out.err}"


def test_quickstart_writes_the_mission_its_ground_station_flies(tmp_path: Path) -> None:
    """The by-hand run of quickstart.md flies demo-3.yaml, written by the `python -c`
    line just before it: that line, run as printed, writes a 3-agent mission that loads."""
    import re
    import subprocess
    import sys

    from visswarm_fly.mission.loader import load_mission

    text = (ROOT / "docs" / "quickstart.md").read_text(encoding="utf-8")
    found = re.search(r'^python -c "(.*?)" > demo-3\.yaml$', text, re.S | re.M)
    assert found, "quickstart.md no longer writes demo-3.yaml with python -c"
    written = subprocess.run(
        [sys.executable, "-c", found.group(1)], cwd=tmp_path, capture_output=True, text=True,
        check=True, timeout=120,
    )
    (tmp_path / "demo-3.yaml").write_text(written.stdout)
    mission = load_mission(tmp_path / "demo-3.yaml")
    assert mission.swarm.agents == 3
    assert "visswarm-fly mission run demo-3.yaml" in text

"""`visswarm-fly observe`: writes a PNG; bad input is one line on stderr and exit status 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from visswarm_fly.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_observe_writes_a_png_from_the_command_line(tmp_path: Path) -> None:
    out = tmp_path / "obs.png"
    argv = ["observe", "--neighbour", "2", "0", "0", "--neighbour", "1", "3", "2", "-o", str(out)]
    assert main(argv) == 0
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_observe_reads_csv_and_yaml_files(tmp_path: Path) -> None:
    csv_file = tmp_path / "positions.csv"
    csv_file.write_text("x,y,z\n2,0,0\n-1,-1,0.5\n")
    yaml_file = tmp_path / "positions.yaml"
    yaml_file.write_text("neighbours:\n  - [0.2, 0, -3]\n")
    for source in (csv_file, yaml_file):
        out = tmp_path / f"{source.stem}-{source.suffix[1:]}.png"
        argv = ["observe", "--file", str(source), "--resolution", "91", "180", "-o", str(out)]
        assert main(argv) == 0
        assert out.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([], "--neighbour"),
        (["--neighbour", "1", "0", "0", "--radius", "-1"], "--radius"),
        (["--neighbour", "1", "0", "0", "--resolution", "1", "360"], "--resolution"),
        (["--neighbour", "nan", "0", "0"], "--neighbour"),
        (["--file", "missing.csv"], "missing.csv"),
        (["--file", "BAD_CSV"], "row 2"),
        (["--file", "BAD_YAML"], "neighbours[0]"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("1,2,3\n1,2\n")
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("- [1, two, 3]\n")
    substitutions = {"BAD_CSV": str(bad_csv), "BAD_YAML": str(bad_yaml),
                     "missing.csv": str(tmp_path / "missing.csv")}
    argv = ["observe", *[substitutions.get(a, a) for a in extra], "-o", str(tmp_path / "x.png")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "x.png").exists()


def test_a_malformed_argument_is_an_argparse_error(tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["observe", "--neighbour", "1", "2", "-o", str(tmp_path / "x.png")])
    assert exit_info.value.code == 2

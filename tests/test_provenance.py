"""What produced an output: `fleetcert --version`, and the tool in every --json and results file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import analysis
from analysis.cli import main
from analysis.engines.results import read_results
from analysis.provenance import git_commit, version_line

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_version_prints_the_version_and_the_commit_of_a_checkout(capsys):
    try:
        main(["--version"])
    except SystemExit as exit_:
        assert exit_.code == 0
    out = capsys.readouterr().out.strip()
    assert out == version_line() and out.startswith(f"fleetcert {analysis.__version__}")
    commit = git_commit()
    if commit != "not a checkout":
        assert commit[:12] in out


def test_version_outside_a_checkout(tmp_path):
    assert git_commit(tmp_path) == "not a checkout"


def test_json_and_results_name_the_tool(capsys, tmp_path):
    main(["certify", str(EXAMPLES / "certified_single_uav.toml"), "--json"])
    tool = json.loads(capsys.readouterr().out)["tool"]
    assert tool == {"version": analysis.__version__, "commit": git_commit()}
    out = tmp_path / "r.npz"
    assert main(["simulate", str(EXAMPLES / "certified_single_uav.toml"), "-o", str(out),
                 "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["tool"] == tool
    attrs = read_results(out).attrs
    assert attrs["fleetcert_version"] == tool["version"]
    assert attrs["fleetcert_commit"] == tool["commit"]


def test_a_closed_pipe_is_not_a_traceback():
    # 200 configurations print about 220 kB, more than a pipe holds: the writer meets the
    # closed end
    cmd = [sys.executable, "-m", "analysis", "simulate",
           str(EXAMPLES / "simultaneous_arrival.toml"), "--configs", "200", "--json"]  # fmt: skip
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout is not None
    p.stdout.read(10)
    p.stdout.close()
    _, err = p.communicate(timeout=300)
    assert b"Traceback" not in err
    assert p.returncode == 141

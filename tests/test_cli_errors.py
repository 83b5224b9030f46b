"""How ``uavtb`` (sim/cli.py ``main``) ends on errors: a user error is one line and exit code 2; anything else is a
bug, reported in one line naming the command, its input and the exception, with the full traceback written to a
file, and exit code 1: never a bare traceback."""

from __future__ import annotations

import re
from pathlib import Path

import scenarios.loader
from sim.cli import main


def _stderr_lines(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def test_deeply_nested_yaml_is_a_user_error(tmp_path, capsys):
    p = tmp_path / "deep.yaml"
    p.write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["export", str(p), "--out", str(tmp_path / "out")]) == 2
    lines = _stderr_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith(f"uavtb: error: {p}: line 1, column ") and "nested" in lines[0]
    assert not (tmp_path / "out").exists()


def test_internal_error_is_one_line_with_the_traceback_in_a_file(tmp_path, capsys, monkeypatch):
    """A fault injected where a scenario is loaded (no input reaches a bug on purpose): the catch-all's report."""

    def broken_load(name_or_path):
        raise RuntimeError("boom\nsecond line of the message")

    monkeypatch.setattr(scenarios.loader, "load_scenario", broken_load)
    monkeypatch.setenv("UAVTB_LOG_DIR", str(tmp_path / "logs"))
    assert main(["export", "crossing_uav", "--out", str(tmp_path / "out"), "--no-progress"]) == 1
    lines = _stderr_lines(capsys)
    assert len(lines) == 1, lines
    m = re.fullmatch(r"uavtb: internal error while export crossing_uav: RuntimeError: boom\\nsecond line of the "
                     r"message \(full traceback: (.+)\)", lines[0])
    assert m, lines[0]
    log = Path(m.group(1))
    assert log.parent == tmp_path / "logs" and log.is_file()
    text = log.read_text()
    assert text.startswith("uavtb export crossing_uav --out ")
    assert "Traceback (most recent call last)" in text and "broken_load" in text and "RuntimeError: boom" in text


def test_internal_error_names_every_input_and_survives_an_unwritable_log_dir(tmp_path, capsys, monkeypatch):
    import detector.cli

    def broken(args):
        raise KeyError("frames")

    rec_a, rec_b = tmp_path / "rec_a", tmp_path / "rec_b"
    monkeypatch.setattr(detector.cli, "cmd_eval", broken)
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    monkeypatch.setenv("UAVTB_LOG_DIR", str(blocker))
    code = main(["eval", str(rec_a), str(rec_b)])
    lines = _stderr_lines(capsys)
    assert code == 1 and len(lines) == 1, lines
    assert lines[0].startswith(f"uavtb: internal error while eval {rec_a} {rec_b}: KeyError: 'frames' (")
    assert "traceback not written" in lines[0]


def test_keyboard_interrupt_exits_130(tmp_path, capsys, monkeypatch):
    def interrupted(name_or_path):
        raise KeyboardInterrupt

    monkeypatch.setattr(scenarios.loader, "load_scenario", interrupted)
    assert main(["export", "crossing_uav", "--out", str(tmp_path / "o")]) == 130
    assert _stderr_lines(capsys) == ["uavtb: interrupted"]

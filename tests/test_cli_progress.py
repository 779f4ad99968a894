"""Progress bars: drawn on stderr when it is a terminal, never in a pipe or with -q; -q and -v on every command.

The terminal is a real pseudo-terminal (``pty.openpty``) given to the command as its stderr (stdout stays a
file, so the bar is seen to go to stderr and only there). Nothing here waits on time: each command runs to its
end and the whole of what it wrote is read.
"""
import argparse
import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios

import pytest

from envlights.cli import build_parser, main
from envlights.cli._progress import Steps, progress_enabled

from hardening_helpers import ENV

#: What a tqdm bar of envlights looks like: a percentage or a count with a bar, then "[elapsed]".
BAR = re.compile(r"\d+%\|.*\| *\d+/\d+ \[\d\d:\d\d")


def _on_terminal(argv, cwd, stderr_tty=True, stdout_tty=False):
    """Run ``envlights ARGV`` with stderr a pseudo-terminal (or a pipe), stdout a file (or the same terminal);
    ``(status, stdout, stderr)`` (with ``stdout_tty``, all that reached the terminal is in the third)."""
    out_path = cwd / "stdout.txt"
    with open(out_path, "wb") as out:
        if not stderr_tty:
            r = subprocess.run([sys.executable, "-m", "envlights", *map(str, argv)], stdin=subprocess.DEVNULL,
                               stdout=out, stderr=subprocess.PIPE, cwd=cwd, env=ENV, timeout=600)
            return r.returncode, out_path.read_text(), r.stderr.decode("utf-8", "replace")
        master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 160, 0, 0))
        p = subprocess.Popen([sys.executable, "-m", "envlights", *map(str, argv)], stdin=subprocess.DEVNULL,
                             stdout=slave if stdout_tty else out, stderr=slave, cwd=cwd, env=ENV)
        os.close(slave)
        chunks = []
        try:
            while True:
                try:
                    data = os.read(master, 65536)
                except OSError:          # EIO: every writer of the terminal has closed it
                    break
                if not data:
                    break
                chunks.append(data)
        finally:
            os.close(master)
        status = p.wait(timeout=600)
    return status, out_path.read_text(), b"".join(chunks).decode("utf-8", "replace")


def _cases(small_exr):
    return {
        "sample": ["sample", small_exr, "-n", "8", "--method", "progressive", "-o", "lights.json"],
        "cuts": ["cuts", small_exr, "--pool", "200", "--cuts", "8", "--per-cut", "16", "--lut-size", "8",
                 "-o", "cuts.npz"],
        "video": ["video", "synthetic:static?frames=3&width=32", "-n", "4", "--filter", "none", "-o", "l.jsonl"],
        "batch": ["batch", small_exr, "-n", "4", "--method", "progressive", "--workers", "0", "-o", "out"],
        "bench": ["bench", "quality", small_exr, "-n", "2", "--methods", "median-cut", "--no-lights"],
        "render": ["render", "--env", small_exr, "--scene", "plane", "-n", "4", "--method", "progressive",
                   "--size", "16x12", "-o", "r.png"],
    }


@pytest.mark.parametrize("command", ["sample", "cuts", "video", "batch", "bench", "render"])
def test_a_bar_on_a_terminal_none_in_a_pipe_none_with_q(command, small_exr, tmp_path):
    argv = _cases(small_exr)[command]
    for mode in ("terminal", "pipe", "quiet"):
        cwd = tmp_path / mode
        cwd.mkdir()
        status, out, err = _on_terminal(argv + (["-q"] if mode == "quiet" else []), cwd,
                                        stderr_tty=mode != "pipe")
        assert status == 0, (mode, err[-2000:])
        if mode == "terminal":
            assert BAR.search(err), f"{command}: no progress bar on the terminal: {err[-500:]!r}"
            assert not BAR.search(out), "the bar went to stdout"
        else:
            assert not BAR.search(err) and "\r" not in err, f"{command} ({mode}): a bar: {err[-500:]!r}"
        if mode == "quiet" and command not in ("bench", "batch"):
            assert out == "", f"-q: {out!r}"                # the summary line is left out ...
        elif command not in ("bench", "batch"):
            assert out.strip(), mode                          # ... which the run without -q prints
        if command == "bench":
            assert "| median-cut |" in out                    # a benchmark's tables are its result: -q keeps them


def test_a_line_printed_while_a_bar_is_drawn_gets_a_line_of_its_own(small_exr, tmp_path):
    """stdout and stderr on one terminal: the summary line is not written into the bar's line."""
    status, _, text = _on_terminal(_cases(small_exr)["sample"], tmp_path, stdout_tty=True)
    assert status == 0 and BAR.search(text)
    lines = text.replace("\r\n", "\n").split("\n")
    summary = [line for line in lines if "lights.json: 8 lights" in line]
    assert len(summary) == 1 and summary[0].split("\r")[-1].startswith("lights.json: 8 lights"), summary


def test_v_says_each_step_with_its_time(small_exr, tmp_path, capsys):
    assert main(["sample", str(small_exr), "-n", "8", "--method", "progressive", "-o", str(tmp_path / "l.json"),
                 "-v"]) == 0
    err = capsys.readouterr().err
    for step in ("read the map", "make the lights", "write"):
        assert re.search(rf"^envlights sample: {step}: \d+\.\d\d s$", err, re.M), err
    assert main(["sample", str(small_exr), "-n", "8", "--method", "progressive", "-o", str(tmp_path / "l.json")]) == 0
    assert "envlights sample: make the lights" not in capsys.readouterr().err


def _parsers():
    out = []

    def walk(parser, prefix):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    out.append((prefix + [name], child))
                    walk(child, prefix + [name])

    walk(build_parser(), [])
    return out


@pytest.mark.parametrize("argv,parser", _parsers(), ids=lambda a: " ".join(a) if isinstance(a, list) else "")
def test_every_command_takes_q_v_and_progress(argv, parser):
    flags = {s for a in parser._actions for s in a.option_strings}
    assert {"-q", "--quiet", "-v", "--verbose", "--progress"} <= flags


def test_q_before_the_command_is_kept():
    """``envlights -q bench quality``: a sub-command's defaults do not reset an option given before it."""
    args = build_parser().parse_args(["-q", "bench", "quality"])
    assert args.quiet is True and not progress_enabled(args)
    args = build_parser().parse_args(["bench", "-v", "quality", "-v"])
    assert getattr(args, "verbose", 0) >= 1


class _Stream:
    def __init__(self, tty):
        self.tty = tty

    def isatty(self):
        return self.tty


@pytest.mark.parametrize("argv,tty,expected", [
    ([], True, True), ([], False, False), (["-q"], True, False), (["--progress", "off"], True, False),
    (["--progress", "on"], False, True), (["-q", "--progress", "on"], False, False)])
def test_the_one_rule_of_progress(argv, tty, expected):
    args = build_parser().parse_args(argv + ["sample", "m.exr", "-n", "1", "-o", "x.json"])
    assert progress_enabled(args, _Stream(tty)) is expected


def test_steps_without_a_bar_or_v_say_nothing(capsys):
    args = build_parser().parse_args(["sample", "m.exr", "-n", "1", "-o", "x.json", "--progress", "off"])
    steps = Steps(args, "envlights sample")
    steps.plan("a", "b")
    steps.step("a")
    steps.step("b")
    steps.close()
    assert capsys.readouterr().err == ""

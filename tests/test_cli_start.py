"""Commands start fast: ``envlights --help`` and every ``envlights CMD --help`` load none of the numerics.

Measured by the modules a fresh interpreter holds after the import and the help (never by time: the start-up
time itself is measured with ``/usr/bin/time`` and reported in docs/guide/commands.md).
"""
import importlib
import json
import subprocess
import sys

import pytest

from envlights.cli import build_parser
from envlights.cli._names import SOURCES
import envlights.cli._names as names

from hardening_helpers import ENV

#: Top-level packages that the parser must not load (each costs 0.05 to 1.2 s of start-up).
HEAVY = ("numpy", "scipy", "numba", "llvmlite", "cv2", "dask", "distributed", "av", "moderngl", "glcontext",
         "trimesh", "matplotlib", "OpenEXR", "mitsuba", "drjit", "tqdm", "jsonschema", "colour", "pygltflib", "pxr",
         "aiohttp", "glfw", "threadpoolctl", "importlib.metadata")

_PROBE = """
import contextlib, io, json, sys
argv = json.loads(sys.argv[1])
if argv is None:
    import envlights.cli
    envlights.cli.build_parser()
    status = 0
else:
    from envlights.cli import main
    with contextlib.redirect_stdout(io.StringIO()) as out:
        status = main(argv)
heavy = json.loads(sys.argv[2])
print(json.dumps({"status": status, "loaded": sorted(m for m in sys.modules if m in heavy or m.split('.')[0] in heavy),
                  "envlights": sorted(m for m in sys.modules if m.startswith("envlights."))}))
"""


def _probe(argv):
    r = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(HEAVY)], capture_output=True,
                       text=True, env=ENV, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _commands():
    """Every command and bench of the parser: ``[[CMD], [bench, NAME], ...]``."""
    import argparse

    out = []

    def walk(parser, prefix):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    out.append(prefix + [name])
                    walk(child, prefix + [name])

    walk(build_parser(), [])
    return out


def test_import_and_parser_load_no_numerics():
    got = _probe(None)
    assert got["loaded"] == [], f"import envlights.cli + build_parser() loaded {got['loaded']}"
    # the library's own numeric packages stay unloaded too: only the command line, io's lazy front and errors
    assert all(m.startswith(("envlights.cli", "envlights.io", "envlights.errors", "envlights._caches"))
               for m in got["envlights"]), got["envlights"]


@pytest.mark.parametrize("argv", [[]] + _commands(), ids=lambda a: " ".join(a) or "envlights")
def test_every_help_loads_no_numerics(argv):
    got = _probe(argv + ["--help"])
    assert got["status"] == 0
    assert got["loaded"] == [], f"envlights {' '.join(argv)} --help loaded {got['loaded']}"


def test_a_bad_option_is_refused_before_the_numerics_load():
    got = _probe(["sample", "m.exr", "-n", "0", "-o", "x.json"])
    assert got["status"] == 2 and got["loaded"] == []


def test_the_probe_sees_heavy_imports():
    """The probe is not blind: a command that runs loads numpy, and the test above would say so."""
    got = _probe(["export", "missing.json", "-o", "x.gltf"])
    assert got["status"] == 2 and "numpy" in got["loaded"]


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_the_parser_names_are_the_library_constants(name):
    """cli/_names.py copies the library's choices and defaults so that --help needs no numpy: they must agree."""
    module, attr = SOURCES[name]
    value = getattr(importlib.import_module(module), attr)
    mine = getattr(names, name)
    if isinstance(value, dict):
        value = tuple(value) if not isinstance(mine, dict) else {k: tuple(v) for k, v in value.items()}
    assert mine == (tuple(value) if isinstance(value, (list, tuple)) else value)


def test_every_name_has_a_source():
    copied = {k for k in vars(names) if k.isupper() and k != "SOURCES"}
    assert copied == set(SOURCES)


def test_bench_help_lists_every_bench(capsys):
    from envlights.cli import main
    from envlights.cli.bench import BENCHES

    benches = {a[1] for a in _commands() if a[0] == "bench" and len(a) == 2}
    assert benches == set(BENCHES) and {"video", "batch"} <= benches
    assert main(["bench", "--help"]) == 0
    text = capsys.readouterr().out
    assert all(f"    {b} " in text for b in benches)
    assert main(["--help"]) == 0
    words = " ".join(capsys.readouterr().out.split())
    assert f"bench benchmarks: {', '.join(BENCHES)} (default speed)" in words


@pytest.mark.parametrize("argv", [[]] + _commands(), ids=lambda a: " ".join(a) or "envlights")
def test_help_points_at_the_formats_in_the_repository(argv, capsys):
    """No --help sends a user to ../shared/CONVENTIONS.md, a file outside the repository and the package."""
    from envlights.cli import main

    assert main(argv + ["--help"]) == 0
    text = capsys.readouterr().out
    assert "CONVENTIONS" not in text
    if argv[:1] in (["sample"], ["cuts"], ["video"], []):
        assert "docs/formats.md" in " ".join(text.split())


def test_composite_env_says_what_it_is(capsys):
    from envlights.cli import main

    assert main(["composite", "--help"]) == 0
    words = " ".join(capsys.readouterr().out.split())
    assert "it is not shown (the plate is the background)" in words
    assert "it is the background)" not in words.replace("(the plate is the background)", "")


def test_version_is_looked_up_when_asked(capsys):
    from envlights import __version__
    from envlights.cli import main

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"envlights {__version__}\n"


#: What a help may load beyond a fresh interpreter that imported argparse: the signal handlers' modules (signal,
#: threading, contextlib), math (the parsers' number checks), importlib (a command's module loaded by name),
#: and what argparse's help text itself loads (gettext's locale, textwrap, errno). Not pathlib, json, shutil (with
#: zlib, bz2, lzma), subprocess or the other commands' modules, which the parsers loaded before (115 modules
#: against 77-82 now).
_HELP_EXTRA = {"__future__", "_locale", "locale", "_weakrefset", "contextlib", "errno", "importlib",
               "importlib._bootstrap", "importlib._bootstrap_external", "math", "signal", "textwrap", "threading"}

_MODULES_PROBE = """
import contextlib, io, sys
from envlights.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    status = main(sys.argv[1:])
print(repr((status, sorted(sys.modules))))
"""


def _modules(code, *argv):
    import ast

    r = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 0, r.stderr
    return ast.literal_eval(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [[]] + [c for c in _commands() if len(c) == 1] + [["bench", "render"]],
                         ids=lambda a: " ".join(a) or "envlights")
def test_a_help_loads_its_own_command_and_few_modules(argv):
    """``envlights --help`` imports no command's module (the list comes from cli/_commands.py), ``envlights CMD
    --help`` only CMD's (and export's argument helpers, which sample, video and batch share), and neither loads a
    module beyond :data:`_HELP_EXTRA` that argparse alone does not."""
    from envlights.cli._commands import MODULES

    status, loaded = _modules(_MODULES_PROBE, *argv, "--help")
    base = _modules("import argparse, sys\nprint(repr((0, sorted(sys.modules))))")[1]
    assert status == 0
    commands = {m.split(".")[2] for m in loaded
                if m.startswith("envlights.cli.") and not m.split(".")[2].startswith("_")}
    own = {MODULES[argv[0]], "export"} if argv else set()
    assert commands <= own, f"envlights {' '.join(argv)} --help loaded the modules of {sorted(commands - own)}"
    extra = {m for m in loaded if not m.startswith("envlights")} - set(base)
    assert extra <= _HELP_EXTRA, f"envlights {' '.join(argv)} --help loaded {sorted(extra - _HELP_EXTRA)}"


def test_the_help_lines_are_the_commands_own():
    """The top-level --help lists each command by the help line its own parser has (one text in _commands.py)."""
    import argparse

    from envlights.cli._commands import HELP

    full = build_parser()
    sub = next(a for a in full._actions if isinstance(a, argparse._SubParsersAction))
    listed = {c.dest: c.help for c in sub._choices_actions}
    assert listed == HELP
    lazy = next(a for a in build_parser(["--help"])._actions if isinstance(a, argparse._SubParsersAction))
    assert {c.dest: c.help for c in lazy._choices_actions} == HELP
    assert list(lazy.choices) == list(sub.choices)

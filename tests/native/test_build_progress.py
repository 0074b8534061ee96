"""The first native build reports its elapsed time while the compiler runs."""

import io
import logging
import sys
import textwrap
import time
from dataclasses import replace

import pytest

from cyclic_arm import native
from cyclic_arm.native import builder as build_mod


def test_progress_lines_count_the_seconds_until_the_block_ends():
    out = io.StringIO()
    with build_mod.compile_progress("slow.cpp", every=0.1, out=out):
        time.sleep(0.55)
    time.sleep(0.3)  # nothing more once the block has ended
    lines = out.getvalue().splitlines()
    assert 3 <= len(lines) <= 6, lines  # one line per 0.1 s of the 0.55 s block, give or take scheduling
    assert all(line.startswith("still compiling slow.cpp: ") and line.endswith(" s") for line in lines)
    seconds = [float(line.split(": ")[1][:-2]) for line in lines]
    assert seconds == sorted(seconds) and seconds[-1] <= 1


def test_a_slow_compiler_gets_progress_lines_on_stderr(tmp_path, monkeypatch, capsys, caplog):
    # a stand-in compiler: waits 1.2 s, then writes the output file named after -o
    fake = tmp_path / "slowcc.py"
    fake.write_text(textwrap.dedent("""
        import sys, time
        args = sys.argv[1:]
        if "--version" in args:
            print("slowcc 1.0"); sys.exit(0)
        time.sleep(1.2)
        open(args[args.index("-o") + 1], "wb").write(b"not a real module")
    """))
    src = tmp_path / "src" / "slow.cpp"
    src.parent.mkdir()
    src.write_text("// never compiled: the fake compiler ignores it\n")
    tools = replace(native.toolchain(), compiler=(sys.executable, str(fake)))
    monkeypatch.setattr(build_mod, "PROGRESS_EVERY", 0.25)
    root = tmp_path / "cache"
    root.mkdir(mode=0o700)
    with caplog.at_level(logging.WARNING, logger=build_mod.__name__):
        module = build_mod.build(src, root=root, tools=tools)
    (msg,) = [r.getMessage() for r in caplog.records if "compiling the native kernel" in r.getMessage()]
    # what benchmarks/compile_time.py measured for a first steps.cpp build on an idle 2-core machine
    assert "(once; under a minute)" in msg
    assert module.read_bytes() == b"not a real module"
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("still compiling slow.cpp: ")]
    assert 3 <= len(lines) <= 5, lines  # 1.2 s at one line per 0.25 s
    assert float(lines[-1].split(": ")[1][:-2]) == pytest.approx(1.0, abs=0.6)


"""thmb-harness: --help on every subcommand, exit status 0 / 1 (failed run) / 2 (bad input), one-line errors."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from thmb_host.cli import build_parser, main

SUBCOMMANDS = ("run", "campaign", "campaign-plot", "plot", "demo", "bench", "bench-campaign", "replay", "hil-run")


def call(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_subcommands_registered():
    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    assert set(SUBCOMMANDS) <= set(sub.choices)


@pytest.mark.parametrize("cmd", SUBCOMMANDS)
def test_help(cmd, capsys):
    rc, out, _ = call([cmd, "--help"], capsys)
    assert rc == 0 and "usage: thmb-harness " + cmd in out


def test_no_command(capsys):
    rc, _, err = call([], capsys)
    assert rc == 2


def bad(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_bad_scenario_key(tmp_path, capsys):
    rc, _, err = call(["run", bad(tmp_path, "[plant]\ncolour = 3\n"), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("thmb-harness: error: plant.colour: unknown key")


def test_out_of_range_value(tmp_path, capsys):
    txt = "[[faults]]\njoint = 1\nsensor = 'encoder'\nkind = 'stuck'\nonset_s = -1\n"
    rc, _, err = call(["run", bad(tmp_path, txt), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and err.strip() == "thmb-harness: error: faults[0].onset_s: must be >= 0 (got -1)"


def test_monitor_rejects_config(tmp_path, capsys):
    rc, _, err = call(["run", bad(tmp_path, "[monitor]\ndp = -0.1\n"), "--out", str(tmp_path / "o")], capsys)
    # the refusal names the key and the entry, the value, the limit and the status (thmb_init_report())
    assert rc == 2 and err.strip() == ("thmb-harness: error: monitor.dp[0]: -0.1 is out of range (limit 0; "
                                       "THMB_ERR_CFG_PARAM_RANGE)")


def test_missing_file_and_bad_option(tmp_path, capsys):
    rc, _, err = call(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path)], capsys)
    assert rc == 2 and "no such scenario file" in err
    rc, _, err = call(["run", "paper-fault-free", "--out", str(tmp_path), "--mode", "l1"], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    rc, _, err = call(["campaign", "--gains", "400", "--out", str(tmp_path)], capsys)
    assert rc == 2 and "--gains" in err
    rc, _, err = call(["campaign", "--vertices", "600", "--out", str(tmp_path)], capsys)
    assert rc == 2
    rc, _, err = call(["plot", str(tmp_path)], capsys)
    assert rc == 2 and "not a run directory" in err


def test_run_ok_then_plot(tmp_path, capsys):
    out = tmp_path / "paper"
    rc, text, err = call(["run", "paper-encoder-fault", "--out", str(out)], capsys)
    assert rc == 0, err
    assert "detected 1.301 s (cycle 1301), latency 0 cycles, isolated encoder" in text
    for f in ("report.json", "trace.csv", "fig1_tach_j1.png", "fig2_enc_j1.png"):
        assert (out / f).is_file()
    (out / "fig1_tach_j1.png").unlink()
    rc, text, _ = call(["plot", str(out), "--compare", str(tmp_path / "cmp.png")], capsys)
    assert rc == 0 and (out / "fig1_tach_j1.png").is_file() and (tmp_path / "cmp.png").is_file()


def test_failed_expectation_exits_1(tmp_path, capsys):
    txt = ("duration_s = 0.5\n[[faults]]\njoint = 1\nsensor = 'encoder'\nkind = 'stuck'\nonset_s = 0.2\n"
           "[expect]\ndetected_cycle = 5\n")
    rc, _, err = call(["run", bad(tmp_path, txt), "--out", str(tmp_path / "o"), "--no-plots"], capsys)
    assert rc == 1 and "expectation failed: detected_cycle: expected 5, got 201" in err


def test_console_script_no_traceback(tmp_path):
    exe = Path(sys.executable).with_name("thmb-harness")
    if not exe.exists():
        exe = shutil.which("thmb-harness")
    assert exe, "thmb-harness console script not installed"
    env = dict(os.environ)
    env.pop("THMB_DEBUG", None)
    p = subprocess.run([str(exe), "run", bad(tmp_path, "x = [\n"), "--out", str(tmp_path)], capture_output=True,
                       text=True, env=env, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert "TOML syntax error" in p.stderr

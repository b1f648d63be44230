"""The committed generated model equals what tools/gen_model.py produces from the table (no drift)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_generated_model_is_up_to_date():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_model.py"), "--check"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    print(r.stdout, r.stderr)
    assert r.returncode == 0, f"generated model differs from the generator's output:\n{r.stdout[-4000:]}{r.stderr}"


def _live_peak(lines):
    """The most values (const float) live at once along a straight-line body: defined and not yet last read."""
    import re
    names = [re.match(r"\s*const float (\w+) =", l) for l in lines]
    last = {}
    for i, l in enumerate(lines):
        for x in re.findall(r"\b[A-Za-z_]\w*\b", l.split("=", 1)[1]):
            last[x] = i
    live = peak = 0
    for i, m in enumerate(names):
        if m:
            live += 1
        peak = max(peak, live)
        live -= sum(1 for n in names[:i + 1] if n and last.get(n.group(1), -1) == i)
    return peak


def test_schedule_keeps_every_statement_and_its_operands_first():
    """gen_model.schedule() only reorders: the same statements, each after the values it reads, the mirrors last;
    on the shipped ur5 regressor, with every definition put ahead of the stores as SymPy emits them, it keeps under
    50 values live at once where that order keeps more."""
    import re
    sys.path.insert(0, str(ROOT / "tools"))
    from gen_model import schedule
    src = (ROOT / "robots" / "ur5" / "gen" / "thmb_robot_gen.c").read_text()
    body = re.search(r"void thmb_model_gen_regressor\([^{]*\{\n(.*?)\n\}\n", src, re.S).group(1).split("\n")
    # the committed body is already scheduled: undo it (every definition first, in name order of its kind) and redo
    defs = [l for l in body if re.match(r"\s*const float", l)]
    outs = [l for l in body if l not in defs]
    assert defs and outs
    out = schedule(defs + outs)
    assert sorted(out) == sorted(body)
    seen = set()
    for l in out:
        rhs = l.split("=", 1)[1]
        m = re.match(r"\s*const float (\w+) =", l)
        reads = {x for x in re.findall(r"\b[A-Za-z_]\w*\b", rhs)} & {re.match(r"\s*const float (\w+)", d).group(1)
                                                                      for d in defs}
        if m:
            reads.discard(m.group(1))           # `const float s2 = t->s[0];` names no value
        assert reads <= seen, f"{l.strip()} before {sorted(reads - seen)}"
        if m:
            seen.add(m.group(1))
    assert _live_peak(out) < 50 < _live_peak(defs + outs)
    mirror = ["    M[1][0] = M[0][1];"]
    assert schedule(["    const float a = x[0];", "    M[0][1] = a;"] + mirror)[-1] == mirror[0]

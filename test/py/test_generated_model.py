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

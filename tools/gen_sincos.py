#!/usr/bin/env python3
"""gen_sincos.py - derive the constants of the float sin/cos kernel of thmb_model_trig() and measure its error.

    tools/gen_sincos.py              print the constants (as C #defines), the approximation errors, and the
                                     error of a float32 simulation of the whole kernel on a sample of [-pi, pi]
    tools/gen_sincos.py --check      also compare the constants with those in firmware/core/thmb_model.c;
                                     exit 1 on any difference
    tools/gen_sincos.py --samples N  size of the random sample of the float32 simulation (default 4,000,000)

Method (docs/model.md, "Trigonometry"):
  1. Reduction: x = k pi/2 + r, k = nearest integer of x * 2/pi (|k| <= 2 for |x| <= 3.9), |r| <= pi/4 (plus a
     few ulp where x * 2/pi rounds across a half-integer). pi/2 = PIO2_1 + PIO2_2 + PIO2_3, each the float
     nearest to what the previous parts leave (72 bits in all). k * PIO2_1 and k * PIO2_2 are exact (|k| <= 2 is
     0, a power of two, or +-1), x - k * PIO2_1 is exact, and r = rh + rl with a Fast2Sum.
  2. sin r = r + r z S(z), cos r = 1 - z/2 + z^2 C(z), z = r^2: S and C are weighted minimax (Remez) polynomials
     in z on [0, (pi/4 + 2^-20)^2], the weight chosen so that the error is minimax *relative* to sin r and
     cos r (w = r^3 / sin r and z^2 / cos r). The exchange runs in mpmath at 60 digits; the coefficients are
     then rounded to float (nearest), and the error of the rounded polynomials is measured again.
  3. The coefficients are reported with 9 significant digits, which round-trips every float.

Nothing here is random except the simulation sample (fixed seed): the output is deterministic.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import mpmath as mp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
C_FILE = ROOT / "firmware" / "core" / "thmb_model.c"

mp.mp.dps = 60
R_MAX = mp.pi / 4 + mp.mpf(2) ** -20  # |r| bound with margin for the rounding of k
Z_MAX = R_MAX ** 2
DEG_SIN = 3  # S(z) = S1 + S2 z + S3 z^2: sin is a degree-7 odd polynomial in r
DEG_COS = 2  # C(z) = C1 + C2 z + C3 z^2: cos is a degree-8 even polynomial in r


def f32(x) -> float:
    """x rounded to the nearest float32 (ties to even), returned as a Python float (exact)."""
    with mp.workprec(24):
        y = +mp.mpf(x)  # unary plus rounds to the working precision (nearest)
    return float(y)


# ---- the functions the polynomials approximate (series near 0: no cancellation) --------------------------

def g_sin(z):
    """(sin r - r) / r^3, r = sqrt z."""
    if z < mp.mpf(10) ** -12:
        return -mp.mpf(1) / 6 + z / 120 - z * z / 5040
    r = mp.sqrt(z)
    return (mp.sin(r) - r) / (r * z)


def w_sin(z):
    """Weight: error of S times r^3, relative to sin r."""
    if z == 0:
        return mp.mpf(0)
    r = mp.sqrt(z)
    return r * z / mp.sin(r)


def g_cos(z):
    """(cos r - 1 + z/2) / z^2."""
    if z < mp.mpf(10) ** -12:
        return mp.mpf(1) / 24 - z / 720 + z * z / 40320
    r = mp.sqrt(z)
    return (mp.cos(r) - 1 + z / 2) / (z * z)


def w_cos(z):
    return z * z / mp.cos(mp.sqrt(z))


def horner(c, z):
    acc = mp.mpf(0)
    for a in reversed(c):
        acc = acc * z + a
    return acc


def werr(g, w, c, z):
    return w(z) * (g(z) - horner(c, z))


def remez(g, w, deg: int, a, b, iters: int = 30, grid: int = 3000):
    """Weighted minimax polynomial of degree deg for g on [a, b]: returns (coefficients, levelled error)."""
    n = deg + 2
    # initial reference: Chebyshev points of the first kind (interior: the weight vanishes at z = 0)
    ref = [a + (b - a) * (1 - mp.cos(mp.pi * (2 * i + 1) / (2 * n))) / 2 for i in range(n)]
    xs = [a + (b - a) * (1 - mp.cos(mp.pi * i / (grid - 1))) / 2 for i in range(grid)]
    gx = [g(x) for x in xs]
    wx = [w(x) for x in xs]
    c, e_lev = None, None
    for _ in range(iters):
        # w(z_i) (g(z_i) - P(z_i)) = (-1)^i E
        m = mp.matrix(n, n)
        v = mp.matrix(n, 1)
        for i, z in enumerate(ref):
            wi = w(z)
            for j in range(deg + 1):
                m[i, j] = wi * z ** j
            m[i, deg + 1] = (-1) ** i
            v[i] = wi * g(z)
        sol = mp.lu_solve(m, v)
        c = [sol[j] for j in range(deg + 1)]
        e_lev = abs(sol[deg + 1])
        err = [wx[i] * (gx[i] - horner(c, xs[i])) for i in range(grid)]
        # new reference: the largest |err| in each run of equal sign, the n largest alternating runs
        runs = []
        start = 1  # skip z = 0 (weight 0)
        for i in range(2, grid + 1):
            if i == grid or mp.sign(err[i]) != mp.sign(err[start]):
                k = max(range(start, i), key=lambda t: abs(err[t]))
                runs.append(k)
                start = i
        while len(runs) > n:  # drop the smaller end
            if abs(err[runs[0]]) < abs(err[runs[-1]]):
                runs.pop(0)
            else:
                runs.pop()
        if len(runs) < n:
            break
        new_ref = [xs[k] for k in runs]
        emax = max(abs(err[k]) for k in runs)
        ref = new_ref
        if emax - e_lev < e_lev * mp.mpf(10) ** -6:
            break
    return c, e_lev


def remez_float(g, w, deg: int, a, b):
    """Minimax with float coefficients, rounded one at a time from the lowest order up: after c_0..c_{m-1} are
    fixed (rounded), the rest is fitted again to what they leave, (g - sum_j<m c_j z^j) / z^m with weight
    w z^m, so that the rounding of each coefficient is partly absorbed by the higher ones."""
    fixed = []
    for m in range(deg + 1):
        def gm(z, m=m, fixed=tuple(fixed)):
            if z == 0:
                return mp.mpf(0)  # never used: the weight w z^m is 0 there
            return (g(z) - horner(list(fixed), z)) / z ** m

        def wm(z, m=m):
            return w(z) * z ** m

        c, _ = remez(gm, wm, deg - m, a, b)
        fixed.append(mp.mpf(f32(c[0])))
    return fixed


def max_werr(g, w, c, a, b, grid: int = 20000):
    zs = [a + (b - a) * mp.mpf(i) / (grid - 1) for i in range(1, grid)]
    return max(abs(werr(g, w, c, z)) for z in zs)


# ---- float32 simulation of the kernel (exactly the C operations, each rounded to float) ---------------------

def simulate(x: np.ndarray, k: dict) -> tuple[np.ndarray, np.ndarray]:
    F = np.float32
    x = x.astype(F)
    kf = x * F(k["TWO_OVER_PI"])
    half = np.where(kf >= F(0), F(0.5), F(-0.5)).astype(F)
    ki = np.trunc(kf + half).astype(np.int32)
    kk = ki.astype(F)
    a = x - kk * F(k["PIO2_1"])
    b = kk * F(k["PIO2_2"])
    rh = a - b
    rl = ((a - rh) - b) - kk * F(k["PIO2_3"])
    z = rh * rh
    ps = z * (F(k["S1"]) + z * (F(k["S2"]) + z * (F(k["S3"]) + z * F(k["S4"]))))
    hz = F(0.5) * z
    w = F(1) - hz
    pc = (z * z) * (F(k["C1"]) + z * (F(k["C2"]) + z * F(k["C3"])))
    cr = w + ((((F(1) - w) - hz) + pc) - rh * rl)
    sr = rh + ((rh * ps) + (rl * w))
    n = (ki.astype(np.uint32)) & np.uint32(3)
    swap = (n & np.uint32(1)) != 0
    sm = np.where(swap, cr, sr)
    cm = np.where(swap, sr, cr)
    s = np.where((n & np.uint32(2)) != 0, -sm, sm)
    c = np.where(((n + np.uint32(1)) & np.uint32(2)) != 0, -cm, cm)
    s = np.where(np.abs(x) < F(k["TINY"]), x, s)
    return s.astype(F), c.astype(F)


def ulp_err(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """|got - ref| in units of the float spacing at the exact value ref (2^-149 below the normal range)."""
    _, e = np.frexp(np.abs(ref))
    u = np.ldexp(1.0, np.maximum(e - 24, -149))
    return np.abs(got.astype(np.float64) - ref) / u


def constants() -> dict:
    hp = mp.pi / 2
    p1 = f32(hp)
    p2 = f32(hp - p1)
    p3 = f32(hp - p1 - p2)
    cs, es = remez(g_sin, w_sin, DEG_SIN, mp.mpf(0), Z_MAX)
    cc, ec = remez(g_cos, w_cos, DEG_COS, mp.mpf(0), Z_MAX)
    k = {"TWO_OVER_PI": f32(2 / mp.pi), "PIO2_1": p1, "PIO2_2": p2, "PIO2_3": p3, "TINY": 2.0 ** -12}
    for i, v in enumerate(remez_float(g_sin, w_sin, DEG_SIN, mp.mpf(0), Z_MAX)):
        k[f"S{i + 1}"] = float(v)
    for i, v in enumerate(remez_float(g_cos, w_cos, DEG_COS, mp.mpf(0), Z_MAX)):
        k[f"C{i + 1}"] = float(v)
    k["_sin_exact"], k["_sin_lev"] = cs, es
    k["_cos_exact"], k["_cos_lev"] = cc, ec
    k["_pio2_resid"] = hp - mp.mpf(p1) - mp.mpf(p2) - mp.mpf(p3)
    return k


NAMES = ["TWO_OVER_PI", "PIO2_1", "PIO2_2", "PIO2_3", "S1", "S2", "S3", "S4", "C1", "C2", "C3", "TINY"]


def c_literal(v: float) -> str:
    s = f"{v:.9g}"
    if "e" not in s and "." not in s:
        s += ".0"
    return f"({s}f)" if v < 0 else s + "f"  # a negative replacement list in parentheses (clang-tidy)


def check_c(k: dict) -> int:
    text = C_FILE.read_text()
    bad = 0
    for name in NAMES:
        m = re.search(rf"#define SC_{name}\s+\(?([-+0-9.eE]+)f\)?", text)
        if not m:
            print(f"check: SC_{name} not found in {C_FILE.relative_to(ROOT)}")
            bad += 1
            continue
        got = float(np.float32(float(m.group(1))))
        if got != k[name]:
            print(f"check: SC_{name} = {m.group(1)} in the C file, generator gives {c_literal(k[name])}")
            bad += 1
    print(f"check: {len(NAMES) - bad}/{len(NAMES)} constants of {C_FILE.relative_to(ROOT)} match")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the constants in thmb_model.c")
    ap.add_argument("--samples", type=int, default=4_000_000, help="random floats in the simulation")
    args = ap.parse_args()

    k = constants()
    print("/* generated by tools/gen_sincos.py */")
    for name in NAMES:
        print(f"#define SC_{name} {c_literal(k[name])}")
    print()
    print(f"pi/2 - (PIO2_1 + PIO2_2 + PIO2_3) = {mp.nstr(k['_pio2_resid'], 3)} rad "
          f"(times |k| <= 2: far below 2^-47, the ulp of the smallest |r| = |x - pi|, 8.7e-8, of a float x)")
    for tag, g, w, lev in (("sin", g_sin, w_sin, k["_sin_lev"]), ("cos", g_cos, w_cos, k["_cos_lev"])):
        names = [n for n in NAMES if n.startswith(tag[0].upper()) and n[1:].isdigit()]
        exact = k[f"_{tag}_exact"]
        rounded = [mp.mpf(k[n]) for n in names]
        e_exact = max_werr(g, w, exact, mp.mpf(0), Z_MAX)
        e_round = max_werr(g, w, rounded, mp.mpf(0), Z_MAX)
        print(f"{tag}: minimax coefficients before rounding " + ", ".join(mp.nstr(c, 12) for c in exact)
              + "; rounded one at a time: " + ", ".join(c_literal(k[n]) for n in names))
        print(f"{tag}: relative approximation error on |r| <= pi/4 + 2^-20: levelled {mp.nstr(lev, 3)}, "
              f"max {mp.nstr(e_exact, 3)} exact coefficients, {mp.nstr(e_round, 3)} float coefficients "
              f"(= {mp.nstr(e_round * 2 ** 24, 3)} ulp at most)")

    # float32 simulation of the kernel on [-pi, pi]
    rng = np.random.default_rng(20261213)
    pi32 = np.float32(np.pi)
    xs = [rng.uniform(-np.pi, np.pi, args.samples).astype(np.float32)]
    # every float in small neighbourhoods of the special points, and tiny values
    bits = []
    for c in (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4, np.pi):
        cb = int(np.float32(c).view(np.uint32))
        bits.append(np.arange(max(cb - 20000, 0), cb + 20000, dtype=np.int64))
    sp = np.concatenate(bits).astype(np.uint32).view(np.float32)
    sp = sp[np.abs(sp) <= pi32]
    xs += [sp, -sp, np.float32(2.0) ** -np.arange(1, 150, dtype=np.float32)]
    x = np.concatenate(xs)
    s, c = simulate(x, k)
    xd = x.astype(np.float64)
    es, ec = ulp_err(s, np.sin(xd)), ulp_err(c, np.cos(xd))
    s64, c64 = s.astype(np.float64), c.astype(np.float64)
    pyth = np.abs(s64 * s64 + c64 * c64 - 1.0) / 2.0 ** -24
    print(f"float32 simulation, {x.size} floats in [-pi, pi] (random, +-20000 floats around 0, pi/4, pi/2, "
          f"3pi/4, pi, powers of two): max error sin {es.max():.3f} ulp (x = {x[es.argmax()]!r}), "
          f"cos {ec.max():.3f} ulp (x = {x[ec.argmax()]!r}); max |s|, |c| = {np.abs(s).max()!r}, "
          f"{np.abs(c).max()!r}; max |s^2 + c^2 - 1| = {pyth.max():.2f} x 2^-24")
    print("reference: numpy's double sin/cos of the float argument; the C sweep over every float is "
          "test/unit/test_sincos.c")
    if args.check:
        return check_c(k)
    return 0


if __name__ == "__main__":
    sys.exit(main())

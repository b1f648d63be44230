"""robot.toml validation (thmb_host.robot): every refusal names the key, joint or link; a new arm needs no code
change (a made-up DH arm and a made-up URDF arm: robot.toml, one generate command, compile, proof against
Pinocchio); the shipped PUMA data agree with the harness's table and reproduce today's model."""
from __future__ import annotations

import hashlib
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from robot_oracle import GenModel, PinArm, model_errors
from thmb_host import puma
from thmb_host.robot import RobotError, load_robot, parse_robot

ROOT = Path(__file__).resolve().parents[2]
GEN = ROOT / "tools" / "gen_robot.py"


# ---------------------------------------------------------------------------------------------------- builders
def dh_arm(nlinks: int = 2) -> dict:
    """A planar arm in a vertical plane (gravity in the plane, so q1 matters), modified DH."""
    links = []
    for i in range(nlinks):
        links.append({"joint": f"j{i + 1}", "alpha_deg": 90.0 if i == 0 else 0.0, "a": 0.0 if i == 0 else 0.5,
                      "d": 0.0, "m": 2.0 - 0.5 * i, "r": [0.25, 0.01, 0.0], "Ixx": 0.01, "Iyy": 0.05, "Izz": 0.05,
                      "Ixy": 0.002, "Jm": 1e-4, "G": 50.0})
    return {"name": "planar", "model": {"gravity": [0.0, 0.0, -9.81]}, "dh": {"link": links},
            "uncertainty": {"dp_rel": 0.05}}


def urdf_text(joints: list[dict], links: list[dict]) -> str:
    out = ['<?xml version="1.0"?>', '<robot name="test">']
    for L in links:
        out.append(f'  <link name="{L["name"]}">')
        if L.get("inertial", True):
            out.append(f'    <inertial><origin xyz="{L.get("c", "0.1 0 0")}" rpy="{L.get("rpy", "0 0 0")}"/>'
                       f'<mass value="{L.get("m", "1.0")}"/>'
                       f'<inertia ixx="{L.get("ixx", "0.01")}" ixy="{L.get("ixy", "0.001")}" ixz="0" '
                       f'iyy="{L.get("iyy", "0.02")}" iyz="0" izz="{L.get("izz", "0.025")}"/></inertial>')
        out.append("  </link>")
    for J in joints:
        out.append(f'  <joint name="{J["name"]}" type="{J.get("type", "revolute")}">')
        out.append(f'    <parent link="{J["parent"]}"/><child link="{J["child"]}"/>')
        out.append(f'    <origin xyz="{J.get("xyz", "0 0 0.1")}" rpy="{J.get("rpy", "0 0 0")}"/>')
        if J.get("type", "revolute") != "fixed":
            out.append(f'    <axis xyz="{J.get("axis", "0 0 1")}"/>')
            out.append('    <limit lower="-3" upper="3" velocity="2" effort="10"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def urdf_arm():
    """Three revolute joints with general placements (rotations of 0.3 / -0.7 rad, an axis not along x/y/z), a
    fixed tool and a locked finger on the last link, a fixed, tilted mount from the world."""
    links = [{"name": "world", "inertial": False}, {"name": "base"}, {"name": "l1"}, {"name": "l2", "c": "0.2 0.05 0"},
             {"name": "l3", "c": "0.15 0 0.02", "rpy": "0.1 0.2 0.3"}, {"name": "tool", "m": "0.3", "c": "0 0 0.05"},
             {"name": "finger", "m": "0.1"}]
    joints = [{"name": "mount", "type": "fixed", "parent": "world", "child": "base", "xyz": "0 0 0.5", "rpy": "0.2 0 0"},
              {"name": "a", "parent": "base", "child": "l1", "xyz": "0 0 0.1"},
              {"name": "b", "parent": "l1", "child": "l2", "xyz": "0.05 0 0.2", "rpy": "1.5707963268 0 0.3",
               "axis": "0 0.6 0.8"},
              {"name": "c", "parent": "l2", "child": "l3", "xyz": "0.4 0.02 0", "rpy": "0 -0.7 0", "axis": "1 0 0"},
              {"name": "tool_fix", "type": "fixed", "parent": "l3", "child": "tool", "xyz": "0.1 0 0"},
              {"name": "finger_j", "parent": "l3", "child": "finger", "xyz": "0.12 0.03 0", "axis": "0 1 0"}]
    return joints, links


def write_urdf_robot(folder: Path, joints, links, chain, lock=None, extra: str = "") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    txt = urdf_text(joints, links)
    (folder / "arm.urdf").write_text(txt)
    sha = hashlib.sha256(txt.encode()).hexdigest()
    lock_txt = "".join(f"{k} = {v}\n" for k, v in (lock or {}).items())
    (folder / "robot.toml").write_text(
        f'name = "{folder.name}"\n{extra}\n[urdf]\nfile = "arm.urdf"\nsha256 = "{sha}"\n'
        f'chain = [{", ".join(repr(c).replace(chr(39), chr(34)) for c in chain)}]\narmature = [0.01, 0.02, 0.005]\n'
        f'[urdf.lock]\n{lock_txt}\n[uncertainty]\ndp = 0.001\n')
    return folder


def refuse(d: dict, pattern: str, folder: Path = ROOT):
    with pytest.raises(RobotError, match=pattern):
        parse_robot(d, folder)


# ---------------------------------------------------------------------------------------------------- refusals
def test_unknown_key_named():
    d = dh_arm()
    d["dh"]["link"][1]["mass"] = 1.0
    refuse(d, r"^dh\.link\[1\]\.mass: unknown key")
    d = dh_arm()
    d["model"]["gravty"] = [0, 0, -9.81]
    refuse(d, r"^model\.gravty: unknown key")
    d = dh_arm()
    d["colour"] = "red"
    refuse(d, r"^colour: unknown key")


def test_more_than_six_joints():
    refuse(dh_arm(7), r"^dh\.link: 7 links; thmb monitors at most 6")


def test_inertia_not_positive_definite_named():
    d = dh_arm()
    d["dh"]["link"][1]["Ixx"] = -0.01
    refuse(d, r"^dh\.link\[1\] \(joint 'j2'\): inertia about the COM is not positive definite")


def test_triangle_inequality_named():
    d = dh_arm()
    d["dh"]["link"][0].update(Ixx=0.01, Iyy=0.01, Izz=0.05, Ixy=0.0)
    refuse(d, r"^dh\.link\[0\] \(joint 'j1'\): inertia breaks the triangle inequality")
    d["dh"]["link"][0]["physical"] = True
    refuse(d, r"triangle inequality")
    d["dh"]["link"][0]["physical"] = False          # the AKB link-1 case: stated, then accepted
    assert parse_robot(d, ROOT).nj == 2


def test_uncertainty_required():
    d = dh_arm()
    del d["uncertainty"]
    refuse(d, r"^uncertainty: give dp")


def test_parameter_names_checked():
    d = dh_arm()
    d["model"]["drop"] = ["XY3"]
    refuse(d, r"^model\.drop: 'XY3' is not a full parameter of this 2-joint robot")


@pytest.mark.parametrize("kind", ["prismatic", "continuous", "floating"])
def test_joint_kind_in_chain_named(tmp_path, kind):
    joints, links = urdf_arm()
    joints[2]["type"] = kind
    f = write_urdf_robot(tmp_path / "arm", joints, links, ["a", "b", "c"], {"finger_j": 0.4})
    with pytest.raises(RobotError, match=rf"^urdf\.chain\[1\]: joint 'b' is {kind}.*only revolute joints"):
        load_robot(f)


def test_missing_inertial_named(tmp_path):
    joints, links = urdf_arm()
    links[5]["inertial"] = False                      # the fixed tool, moved by joint c
    f = write_urdf_robot(tmp_path / "arm", joints, links, ["a", "b", "c"], {"finger_j": 0.4})
    with pytest.raises(RobotError, match=r"^URDF link 'tool': no <inertial>"):
        load_robot(f)


def test_urdf_inertia_checks_named(tmp_path):
    joints, links = urdf_arm()
    links[3].update(ixx="0.01", iyy="0.01", izz="0.05", ixy="0")
    f = write_urdf_robot(tmp_path / "arm", joints, links, ["a", "b", "c"], {"finger_j": 0.4})
    with pytest.raises(RobotError, match=r"^URDF link 'l2': inertia breaks the triangle inequality"):
        load_robot(f)
    joints, links = urdf_arm()
    links[3].update(m="0")
    f = write_urdf_robot(tmp_path / "arm2", joints, links, ["a", "b", "c"], {"finger_j": 0.4})
    with pytest.raises(RobotError, match=r"^URDF link 'l2': inertia about the COM is not positive definite"):
        load_robot(f)


def test_chain_not_serial_named(tmp_path):
    joints, links = urdf_arm()
    # finger_j hangs off l3, which the locked joint c carries: a, b, finger_j is serial
    assert load_robot(write_urdf_robot(tmp_path / "arm", joints, links, ["a", "b", "finger_j"], {"c": 0.0})).nj == 3
    joints.append({"name": "d", "parent": "l1", "child": "side"})
    links.append({"name": "side"})
    f = write_urdf_robot(tmp_path / "arm2", joints, links, ["a", "b", "d"], {"c": 0.0, "finger_j": 0.4})
    with pytest.raises(RobotError, match=r"^urdf\.chain\[2\]: joint 'd' is moved by joint 'a', not by joint 'b'"):
        load_robot(f)
    f = write_urdf_robot(tmp_path / "arm3", joints, links, ["b", "a", "c"], {"d": 0.0, "finger_j": 0.4})
    with pytest.raises(RobotError, match=r"^urdf\.chain\[0\]: joint 'b' is moved by joint 'a', not by the base"):
        load_robot(f)


def test_unlocked_joint_and_more_than_six_urdf(tmp_path):
    joints, links = urdf_arm()
    f = write_urdf_robot(tmp_path / "arm", joints, links, ["a", "b", "c"])
    with pytest.raises(RobotError, match=r"^urdf\.lock: joint 'finger_j' \(revolute\) is neither in the chain"):
        load_robot(f)
    # seven revolute joints in a row
    links = [{"name": f"k{i}"} for i in range(8)]
    joints = [{"name": f"q{i}", "parent": f"k{i}", "child": f"k{i + 1}"} for i in range(7)]
    f = write_urdf_robot(tmp_path / "arm7", joints, links, [f"q{i}" for i in range(7)])
    with pytest.raises(RobotError, match=r"^urdf\.chain: 7 joints; thmb monitors at most 6"):
        load_robot(f)


def test_urdf_hash_checked(tmp_path):
    joints, links = urdf_arm()
    f = write_urdf_robot(tmp_path / "arm", joints, links, ["a", "b", "c"], {"finger_j": 0.4})
    (f / "arm.urdf").write_text((f / "arm.urdf").read_text() + "<!-- edited -->\n")
    with pytest.raises(RobotError, match=r"^urdf\.sha256: arm\.urdf has sha256"):
        load_robot(f)


# ---------------------------------------------------------------------------------------------------- new arms
def _generate(folder: Path) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, str(GEN), str(folder)], capture_output=True, text=True, timeout=600)
    print(r.stdout, r.stderr)
    assert r.returncode == 0, r.stderr
    return r


def _prove(folder: Path, tmp: Path, expect_np: int | None = None):
    robot = load_robot(folder)
    gen = robot.generated()
    cm = GenModel(robot.gen_dir(), tmp / "build")
    err = model_errors(gen, cm, PinArm(robot, gen), n=300)
    print(f"{robot.name}: NP {gen['np']}, FLOPs {gen['flops']}, errors " + ", ".join(f"{k} {v:.1e}" for k, v in err.items()))
    assert max(err.values()) <= 1e-5, err
    if expect_np is not None:
        assert gen["np"] == expect_np
    return gen


def _toml_dh(d: dict) -> str:
    lines = [f'name = "{d["name"]}"', "[model]", f"gravity = {d['model']['gravity']}", "[dh]"]
    for L in d["dh"]["link"]:
        lines.append("[[dh.link]]")
        for k, v in L.items():
            lines.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v}")
    lines += ["[uncertainty]", f"dp_rel = {d['uncertainty']['dp_rel']}"]
    return "\n".join(lines) + "\n"


def test_new_arms_need_no_code_change(tmp_path):
    """A 2-joint planar DH arm and a 3-joint URDF arm with general placements: robot.toml, one generate command,
    then the generated C (compiled alone) agrees with Pinocchio."""
    folder = tmp_path / "planar"
    folder.mkdir()
    (folder / "robot.toml").write_text(_toml_dh(dh_arm()))
    _generate(folder)
    gen = _prove(folder, tmp_path / "p")
    assert gen["qdep"] == [0, 1] and gen["derivation"] == "expanded"
    joints, links = urdf_arm()
    f = write_urdf_robot(tmp_path / "tri", joints, links, ["a", "b", "c"], {"finger_j": 0.4},
                         extra='[model]\ngravity = [0.0, 0.0, -9.81]')
    _generate(f)
    gen = _prove(f, tmp_path / "t")
    assert gen["qdep"] == [0, 1, 2]          # the tilted mount: gravity is not along axis 1
    assert gen["derivation"] == "recursive"  # "auto" with general rotations


# ---------------------------------------------------------------------------------------------------- the PUMA
def test_puma_rows_equal_the_harness_table():
    """robots/puma560 and robots/puma560-6 links 1-3 carry host/thmb_host/data/puma560_akb.toml's numbers."""
    for name in ("puma560", "puma560-6"):
        with open(ROOT / "robots" / name / "robot.toml", "rb") as f:
            rows = tomllib.load(f)["dh"]["link"]
        for i, L in enumerate(puma.LINKS):
            R = rows[i]
            for k, v in L.items():
                got = R.get(k, 0.0)
                assert got == v, f"{name} link {i + 1} {k}: {got} != {v}"


def test_puma560_reproduces_todays_model():
    """The generated PUMA-3 model is the PUMA derivation's (tools/gen_model.py, which emitted the former
    firmware/core/thmb_model_gen.c): the same 9 names and float values, the regressor/inertia/bias expressions byte
    for byte (after the thmb_trig_t field names), Ia3 the same float, the issue-14 extras (out-of-span columns, their
    |dM/dp|, |dM/dp| of the base parameters) verbatim, and the structural zeros of Y."""
    robot = load_robot("puma560")
    gen = robot.generated()
    assert gen["param_names"] == list(puma.PARAM_NAMES)
    assert np.array_equal(np.float32(gen["p_nom_f32"]), np.float32(puma.P_AKB))
    assert np.float32(gen["known_values"][0]) == np.float32(puma.IA3)
    new = (robot.gen_dir() / "thmb_robot_gen.c").read_text()
    sys.path.insert(0, str(ROOT / "tools"))
    import gen_model

    old = gen_model.generate()[gen_model.OUT_C]
    ren = {"t->s[0]": "t->s2", "t->c[0]": "t->c2", "t->s[1]": "t->s3", "t->c[1]": "t->c3", "t->sa[0]": "t->s23",
           "t->ca[0]": "t->c23"}
    for k, v in ren.items():
        new = new.replace(k, v)
    new = new.replace("p7 + 0.8624256f", "p7 + thmb_model_ia3")
    for fn in ("thmb_model_gen_regressor", "thmb_model_gen_inertia", "thmb_model_gen_bias",
               "thmb_model_gen_regressor_x", "thmb_model_gen_inertia_x", "thmb_model_gen_bias_x",
               "thmb_model_gen_inertia_dabs", "thmb_model_gen_inertia_dabs_x"):
        body = re.compile(r"\nvoid " + fn + r"\(.*?\n}\n", re.S)
        a, b = body.search(old).group(0), body.search(new).group(0)
        if fn != "thmb_model_gen_regressor":
            assert a == b, fn
            continue
        # the same statements (each scheduled by gen_model.schedule()), less the zeros below Y's row bands, which
        # gen_robot does not write
        la, lb = a.splitlines(), b.splitlines()
        gone = [x for x in la if x not in lb]
        assert all(x in la for x in lb), fn
        assert gone and all(re.fullmatch(r"    Y\[[12]\]\[\d\] = 0\.0f;", x) for x in gone), gone
    assert gen["flops"]["regressor"] <= 74 and gen["flops"]["inertia"] <= 26 and gen["flops"]["bias"] <= 60
    assert gen["y_zero"][2][:6] == [1] * 6


def test_puma_pinocchio_models_agree():
    """thmb_host.robot's Pinocchio model of robots/puma560 (drops applied) is thmb_host.puma's 9-parameter arm."""
    import pinocchio as pin

    r = load_robot("puma560")
    m1, d1 = r.pinocchio_model(drop_dropped=True)
    m2, d2 = puma.pinocchio_model(drop_products=True)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, v, a = rng.uniform(-3, 3, (3, 3))
        assert np.allclose(pin.rnea(m1, d1, q, v, a), pin.rnea(m2, d2, q, v, a), rtol=1e-12, atol=1e-12)
    delta = rng.uniform(-0.003, 0.003, 9)
    m1, d1 = r.pinocchio_model(delta=delta, drop_dropped=True)
    m2, d2 = puma.pinocchio_model(delta=delta, drop_products=True)
    q, v, a = rng.uniform(-3, 3, (3, 3))
    assert np.allclose(pin.rnea(m1, d1, q, v, a), pin.rnea(m2, d2, q, v, a), rtol=1e-12, atol=1e-12)



# ------------------------------------------------------------------------------------- arms of 4 and 5 joints
CORE_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion", "-Wconversion",
              "-Wsign-conversion", "-Wfloat-equal", "-Wshadow", "-Wundef", "-Wcast-align", "-Wstrict-prototypes",
              "-Wmissing-prototypes", "-Wswitch-enum", "-ffp-contract=off", "-fno-math-errno", "-O2"]
UR5_CHAIN = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
             "wrist_3_joint"]


@pytest.mark.parametrize("nj", [4, 5])
def test_core_for_arms_of_four_and_five_joints(tmp_path, nj):
    """The shipped arms have 3 and 6 joints; the core's loops (the LDL^T, the row blocks and bands of X = M^-1 Y)
    must hold for any NJ <= 6: ur5 cut to its first nj joints (the rest locked at 0.3 rad) by its robot.toml alone,
    generated, the whole core built for it with the core's warnings as errors, and test/unit/test_robot.c run on it
    (defaults accepted, LDL^T, the trig of one replaced joint, a fault-free closed loop, a stuck encoder isolated;
    the bounds of the undecided step's second hypothesis)."""
    src = (ROOT / "robots" / "ur5" / "robot.toml").read_text()
    chain = ", ".join(f'"{j}"' for j in UR5_CHAIN[:nj])
    lock = "{" + ", ".join(f"{j} = 0.3" for j in UR5_CHAIN[nj:]) + "}"
    toml = re.sub(r"chain = \[[^\]]*\]", f"chain = [{chain}]\nlock = {lock}", src, flags=re.S)
    toml = toml.replace('name = "ur5"', f'name = "ur5-{nj}"')
    toml = re.sub(r'known = \[[^\]]*\]', "known = [" + ", ".join(f'"Ia{i + 1}"' for i in range(nj)) + "]", toml)
    folder = tmp_path / f"ur5-{nj}"
    folder.mkdir()
    (folder / "robot.toml").write_text(toml)
    for f in (ROOT / "robots" / "ur5").glob("*.urdf"):
        (folder / f.name).write_bytes(f.read_bytes())
    _generate(folder)
    gen = folder / "gen"
    assert f"#define THMB_NJ {nj} " in (gen / "thmb_robot.h").read_text()
    objs = []
    for c in ("thmb_model", "thmb_monitor", "thmb_sizeof", "thmb_status"):
        o = tmp_path / f"{c}.o"
        subprocess.run(["gcc", *CORE_FLAGS, f"-I{ROOT / 'firmware' / 'include'}", f"-I{gen}", "-c",
                        str(ROOT / "firmware" / "core" / f"{c}.c"), "-o", str(o)], check=True, timeout=300)
        objs.append(str(o))
    exe = tmp_path / "test_robot"
    # test_robot.c includes the monitor's unit itself (its private helpers): linked with the other objects
    subprocess.run(["gcc", "-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2",
                    "-ffp-contract=off", f"-I{ROOT / 'firmware' / 'include'}", f"-I{gen}",
                    str(ROOT / "test" / "unit" / "test_robot.c"), *[o for o in objs if "thmb_monitor" not in o],
                    "-lcmocka", "-lm", "-o", str(exe)], check=True, timeout=300)
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)
    print(r.stdout, r.stderr)
    # every test of test_robot.c ran and passed, for more than three joints the second hypothesis' bounds
    # (test_share_bound) and two joints undecided at once (test_two_drifts) among them
    out = r.stdout + r.stderr
    ran = re.search(r"\[==========\] Running (\d+) test\(s\)\.", out)
    assert r.returncode == 0 and ran is not None and f"[  PASSED  ] {ran.group(1)} test(s)." in out
    assert "test_share_bound" in r.stdout and "test_two_drifts" in r.stdout

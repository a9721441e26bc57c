"""Data shared by the tests (imported by test modules and conftest; no tests here)."""

from design.physics.params import Params

# Fig. 3 (a) and (b): ζ_s = 0.02, ζ = 0.03, γ = 0.022 (paper, Section 2)
FIG3A = Params(mu=0.2, Omega0=0.2, gamma=0.022, zeta_s=0.02, zeta=0.03)
FIG3B = Params(mu=0.4, Omega0=0.2, gamma=0.022, zeta_s=0.02, zeta=0.03)

# A small catalogue: 2 containers x 3 lines x 6 stretches x 2 suspended masses = 72 designs,
# small enough to enumerate exhaustively in a test.
SMALL = """
name = "small"
[[container]]
name = "jar 65 mm"
inner_diameter = 0.065
mass = 0.018
[[container]]
name = "jar 85 mm"
inner_diameter = 0.085
mass = 0.032
[[line]]
name = "nylon 0.25 mm"
diameter = 0.25e-3
modulus = 3.0e9
breaking_load = 45.0
[[line]]
name = "nylon 0.30 mm"
diameter = 0.30e-3
modulus = 3.0e9
breaking_load = 59.0
[[line]]
name = "nylon 0.40 mm"
diameter = 0.40e-3
modulus = 3.0e9
breaking_load = 98.0
[[patch]]
name = "shim 0.05"
thickness = 0.05e-3
count = 2
[[patch]]
name = "shim 0.10"
thickness = 0.10e-3
count = 2
[[tube]]
name = "tube 8 mm"
outer_diameter = 0.008
length = 0.03
mass = 2.0e-3
[[accelerometer]]
name = "light"
mass = 0.5e-3
[[accelerometer]]
name = "heavy"
mass = 2.9e-3
# a room that does not drift (the test at assembly): the tolerance-only problem
[environment]
temperature = 0.0
humidity = 0.0
duration = 0.0
settle = 0.0
"""

# [environment] of a room that does not drift: dataclasses.replace(box, **STILL_ROOM)
STILL_ROOM = {"temperature": 0.0, "humidity": 0.0, "duration": 0.0, "settle": 0.0}

# The small catalogue with fluorocarbon lines in a room held to ±1 K and ±2 %RH over a 3 h
# test (the search over tolerances × room against brute force)
SMALL_ROOM = SMALL.split("# a room that does not drift")[0].replace(
    'name = "nylon 0.40 mm"', 'name = "fluorocarbon 0.40 mm"\nmaterial = "pvdf"').replace(
    'name = "nylon 0.30 mm"', 'name = "fluorocarbon 0.30 mm"\nmaterial = "pvdf"') + """
[environment]
temperature = 1.0
humidity = 2.0
"""


# A smaller one still (1 container x 2 lines x 3 stretches x 2 suspended masses = 12 designs)
# for the tests that run `propose` several times.
TINY = """
name = "tiny"
[[container]]
name = "jar 65 mm"
inner_diameter = 0.065
mass = 0.018
[[line]]
name = "nylon 0.25 mm"
diameter = 0.25e-3
modulus = 3.0e9
breaking_load = 45.0
[[line]]
name = "nylon 0.30 mm"
diameter = 0.30e-3
modulus = 3.0e9
breaking_load = 59.0
[[patch]]
name = "shim 0.05"
thickness = 0.05e-3
count = 2
""" + SMALL[SMALL.index("[[tube]]"):]


# ---------------------------------------------------------------- stand-ins for Drake checks
# The tests that kill and resume long studies need checks that take a known time and give
# a verdict that depends on the rig only. (The real checks are tested in the slow tests.)

def fake_verdict(rig) -> bool:
    """Deterministic in the rig: its isola margin is above 0.6 (the Table 3 rig: 0.645)."""
    from design.physics.isola import margin
    from design.physics.params import rig_params

    return bool(margin(rig_params(rig).dimensionless) > 0.6)


class SlowVerify:
    """A picklable stand-in for design.study.montecarlo.quick_verify: sleeps ``seconds``,
    then gives :func:`fake_verdict`. With ``marker_dir``, each call first writes a file
    ``started-<pid>-<n>`` there; the first call of all (the one that creates ``first``)
    sleeps ``hold`` seconds instead, long enough for a test to kill its process."""

    def __init__(self, seconds: float = 0.05, marker_dir=None, hold: float = 0.0):
        self.seconds, self.marker_dir, self.hold = seconds, marker_dir, hold

    def __repr__(self):
        return f"SlowVerify({self.seconds})"

    def __call__(self, rig) -> bool:
        import os
        import time
        import uuid
        from pathlib import Path

        wait = self.seconds
        if self.marker_dir is not None:
            d = Path(self.marker_dir)
            (d / f"started-{os.getpid()}-{uuid.uuid4().hex[:8]}").write_text(str(os.getpid()))
            try:
                fd = os.open(d / "first", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                os.write(fd, str(os.getpid()).encode())
                os.close(fd)
                wait = self.hold
            except FileExistsError:
                pass
        time.sleep(wait)
        return fake_verdict(rig)


def fake_verify_design(rig, wobble_hz, wobble_mode, quick, seconds: float = 0.05) -> dict:
    """A stand-in for design.study.verify_proposals.verify_design: the same keys; the
    verdict is: the isola margin is above 1.6 (on the TINY catalogue's proposals 1, 2, 3:
    2.11, 1.66, 1.55)."""
    import time

    from design.physics.isola import margin
    from design.physics.params import rig_params

    time.sleep(seconds)
    ok = bool(margin(rig_params(rig).dimensionless) > 1.6)
    word = "verified" if ok else "NOT verified"
    return {"rig": rig.name, "verdict": ok, "summary": f"isola {word} (stand-in)",
            "reasons": [f"stand-in verdict: margin {'>' if ok else '<='} 1.6"],
            "quick": bool(quick), "seconds": seconds, "result": {"verdict": ok},
            "modes": {"analytic_wobble_hz": wobble_hz, "analytic_wobble_mode": wobble_mode,
                      "drake_wobble_hz": None, "drake_modes": []}}


def run_cli_with_stand_ins(argv) -> int:
    """``design.cli.main(argv[1:])`` with the Drake checks replaced by the stand-ins above,
    each taking ``float(argv[0])`` seconds (serial runs only: a worker process would import
    the real ones)."""
    import design.study.montecarlo as mc
    import design.study.verify_proposals as vp
    from design.cli import main

    seconds = float(argv[0])
    mc.quick_verify = SlowVerify(seconds)
    vp.verify_design = lambda rig, hz, mode, quick: fake_verify_design(rig, hz, mode, quick, seconds)
    return main(list(argv[1:]))


def imported(names) -> list[bool]:
    """For a process-pool test: which of ``names`` were imported in the worker before this
    call (a worker started by a fork server that preloaded them has them already)."""
    import sys

    return [n in sys.modules for n in names]


def commit_all(path) -> str:
    """``git init`` at ``path`` and commit everything in it (the author set here, the user's
    git configuration not read); the commit's hash."""
    import os
    import subprocess

    env = os.environ | {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
                        "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t",
                        "GIT_CONFIG_GLOBAL": os.devnull, "GIT_CONFIG_NOSYSTEM": "1"}
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", "one"]):
        subprocess.run(["git", *args], cwd=path, env=env, check=True, capture_output=True)
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=path, env=env, check=True,
                          capture_output=True, text=True).stdout.strip()

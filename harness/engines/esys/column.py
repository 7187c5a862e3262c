"""The column in ESyS-Particle 2.3.5: ``input.json`` (``protocol``) in, ``output.txt`` out.

Run by the engine as ``mpirun -np 2 esysparticle guard.py column.py input.json output.txt``
(one worker and the master), under the system Python that ``esys.lsm`` belongs to: the
standard library and ``esys.lsm`` only, no beadcol. ``lacks`` (pure Python) is also what the
engine asks before it runs.

Bodies: the driven bead is sphere id 1 (tag 2, not dynamic), beads 1..N are ids 2..N+1
(tag 1); a wall drive is the wall ``floor``. Laws (ESyS 2.3.5, nu = 0, R_ij = R/2):
``HertzianElasticPrms``: F = E sqrt(R_ij)/2 dn^1.5 (no 4/3), so E = 2 k / sqrt(R_ij);
``HertzianViscoElasticPrms``: F = 2 E sqrt(R_ij)/3 (dn^1.5 + A sqrt(dn) dn'), clipped at
F >= 0, so E = 3 k / (2 sqrt(R_ij)), A = c / k (s/m); ``NRotElasticPrms``: F = k dn;
``HertzMindlinViscoPrms``: F = 4/3 E sqrt(R_ij) dn^1.5 + 2 sqrt(5/3) g sqrt(M_ij E) R_ij^(1/4)
dn^(1/4) dn', unclipped, g = |ln e| / sqrt(ln^2 e + 3.1415926^2), M_ij = m/2 (the driven
bead's mass is m), so E = 3 k / (4 sqrt(R_ij)) and e from g (``restitution``): any Hertz
damping with q = 1/4 (beadcol's restitution and tsuji), the friction zero on a line;
``NRotElasticWallPrms``: F = 3.141592654 R normalK dn, so normalK = k / (3.141592654 R).
Step n: record z(t_n); the driver to z0(t_{n+1}), v0(t_{n+1}) with the clock t += dt
(``moveParticleTo``, absolute, and ``setParticleVelocity``; the wall by ``moveWallBy``
increments); ``runTimeStep`` (forces at t_n, then v += F/m dt, x += v dt): beadcol's
scheme ``symplectic-euler+wall-ahead``. Writes ``run_seconds.txt``: the step loop's seconds.
"""

import json
import math
import sys
import time

PI_WALL = 3.141592654  # ESyS' EWallInteraction: k = 3.141592654 R normalK
PI_HMV = 3.1415926  # the pi of ESyS' HertzMindlinVisco damping (truncated in its source)
BASE = 1  # the driven bead's id (beads 1..N are ids 2..N+1)


def drive_at(t, amplitude, omega, phase, t_ramp):
    """Return the driver's displacement (m) and velocity (m/s) at t (s), as native's."""
    theta = omega * t + phase
    c = math.cos(theta)
    s = math.sin(theta)
    if t < t_ramp:
        x = t / t_ramp
        r = x * x * x * (10.0 + x * (6.0 * x - 15.0))
        dr = 30.0 * x * x * (1.0 - x) * (1.0 - x) / t_ramp
        return amplitude * r * c, amplitude * (dr * c - r * omega * s)
    return amplitude * c, -amplitude * omega * s


def effective(r, m):
    """Return ESyS' R_ij and M_ij of two equal spheres, as its source computes them."""
    return 1.0 / (1.0 / r + 1.0 / r), 1.0 / (1.0 / m + 1.0 / m)


def restitution(data):
    """Return HertzMindlinVisco's (E (Pa), e) for the pair law k xi^1.5 + c xi^(1/4) xi'.

    e is the coefficient whose g = |ln e| / sqrt(ln^2 e + PI_HMV^2) gives c; None when c is
    beyond every e (g >= 1).
    """
    pair, r, m = data["contact"]["pair"], data["beads"]["radius"], data["beads"]["mass"]
    r_ij, m_ij = effective(r, m)
    e_mod = 0.75 * pair["k"] / math.sqrt(r_ij)
    g = pair["c"] / (2.0 * math.sqrt(5.0 / 3.0) * math.sqrt(m_ij * e_mod) * r_ij**0.25)
    if g >= 1.0:
        return e_mod, None
    return e_mod, math.exp(-g * PI_HMV / math.sqrt(1.0 - g * g))


def lacks(data):
    """Why ESyS-Particle 2.3.5 cannot run an input ('' when it can): its laws and walls."""
    con, kind = data["contact"], data["drive"]["kind"]
    pair, drv = con["pair"], con["driver"]
    law, damped = con["law"], pair["q"] is not None or drv["q"] is not None
    if kind == "wall":
        if law != "hooke":
            return ("ESyS-Particle 2.3.5 has no Hertzian wall (NRotElasticWall is linear): "
                    'a Hertz column needs drive.kind = "bead"')  # fmt: skip
        if damped:
            return "ESyS-Particle 2.3.5's walls are undamped: a wall drive needs an undamped law"
    elif drv != pair:
        return "ESyS runs one law for every pair: the driven bead's contact must be a pair's"
    if law == "hooke" and damped:
        return ("ESyS-Particle 2.3.5 has no Hooke damping beadcol's (LinearDashpot's force is "
                "damp pi r^2 dv/dist): Hooke runs undamped")  # fmt: skip
    if law == "hertz" and damped:
        if pair["q"] not in (0.25, 0.5):
            return ("ESyS-Particle runs Hertz damping c xi^q dxi/dt with q = 1/2 "
                    "(HertzianViscoElastic) or 1/4 (HertzMindlinVisco), "
                    f"not q = {pair['q']:g}")  # fmt: skip
        if pair["q"] == 0.5 and not con["clip_attractive"]:
            return ("ESyS-Particle's HertzianViscoElastic (q = 1/2) clips attractive forces: "
                    "set column.clip_attractive = true")  # fmt: skip
        if pair["q"] == 0.25 and con["clip_attractive"]:
            return ("ESyS-Particle's HertzMindlinVisco (q = 1/4) does not clip attractive "
                    "forces: set column.clip_attractive = false")  # fmt: skip
        if pair["q"] == 0.25 and restitution(data)[1] is None:
            return "the damping is beyond every restitution coefficient of HertzMindlinVisco"
    return ""


def _record_ids(data):
    """Return the ids recorded: the top bead, and the body's below it or None."""
    n = data["beads"]["n"]
    if not data["record"]["below"]:
        return n + 1, None
    return n + 1, (n if n > 1 else BASE)


def main(argv):
    """Run ESyS on argv = [input.json, output.txt]; exit 2 on an input it cannot run."""
    from esys.lsm import (  # noqa: PLC0415 - only inside esysparticle
        GravityPrms,
        HertzianElasticPrms,
        HertzianViscoElasticPrms,
        HertzMindlinViscoPrms,
        LsmMpi,
        NRotElasticPrms,
        NRotElasticWallPrms,
        NRotSphere,
    )
    from esys.lsm.util import BoundingBox, Vec3  # noqa: PLC0415

    with open(argv[0]) as f:
        data = json.load(f)
    why = lacks(data)
    if why:
        print("esys column.py: " + why, file=sys.stderr)
        sys.exit(2)
    n, r, m = data["beads"]["n"], data["beads"]["radius"], data["beads"]["mass"]
    con, drv, times = data["contact"], data["drive"], data["time"]
    wall = drv["kind"] == "wall"
    a0, w, phase, t_ramp = drv["amplitude"], drv["omega"], drv["phase"], drv["ramp_time"]
    dt, steps, first = times["dt"], times["steps"], times["first_record"]
    u0, _ = drive_at(0.0, a0, w, phase, t_ramp)
    z = [h + u0 for h in data["rest"]["heights"]]  # driver (centre or plane), beads 1..N

    sim = LsmMpi(numWorkerProcesses=1, mpiDimList=[1, 1, 1])
    sim.initNeighbourSearch(particleType="NRotSphere", gridSpacing=2.5 * r, verletDist=0.2 * r)
    margin = 4.0 * r + 10.0 * a0 + 8.0 * (a0 * w) ** 2 / max(data["gravity"], 1e-300)
    sim.setSpatialDomain(BoundingBox(Vec3(-4.0 * r, -4.0 * r, z[0] - margin),
                                     Vec3(4.0 * r, 4.0 * r, z[-1] + margin)))  # fmt: skip
    sim.setTimeStepSize(dt)
    if wall:
        sim.createWall(name="floor", posn=Vec3(0.0, 0.0, z[0]), normal=Vec3(0.0, 0.0, 1.0))
    else:
        base = NRotSphere(id=BASE, posn=Vec3(0.0, 0.0, z[0]), radius=r, mass=m)
        base.setTag(2)
        sim.createParticle(base)
    for j in range(1, n + 1):
        bead = NRotSphere(id=j + 1, posn=Vec3(0.0, 0.0, z[j]), radius=r, mass=m)
        bead.setTag(1)
        sim.createParticle(bead)
    if not wall:
        sim.setParticleNonDynamic(2)  # by tag
    gravity = Vec3(0.0, 0.0, -data["gravity"])
    sim.createInteractionGroup(GravityPrms(name="gravity", acceleration=gravity))
    pair = con["pair"]
    r_ij = effective(r, m)[0]
    if con["law"] == "hertz" and pair["q"] is None:
        e_mod = 2.0 * pair["k"] / math.sqrt(r_ij)
        sim.createInteractionGroup(HertzianElasticPrms(name="pairs", E=e_mod, nu=0.0))
    elif con["law"] == "hertz" and pair["q"] == 0.25:
        e_mod, cor = restitution(data)
        hmv = HertzMindlinViscoPrms(name="pairs", youngsModulus=e_mod, poissonsRatio=0.0,
                                    dynamicMu=0.0, restitution=cor)  # fmt: skip
        sim.createInteractionGroup(hmv)
    elif con["law"] == "hertz":
        e_mod = 1.5 * pair["k"] / math.sqrt(r_ij)
        visco = HertzianViscoElasticPrms(name="pairs", A=pair["c"] / pair["k"], E=e_mod, nu=0.0)
        sim.createInteractionGroup(visco)
    else:
        sim.createInteractionGroup(NRotElasticPrms(name="pairs", normalK=pair["k"], scaling=False))
    if wall:
        normal_k = con["driver"]["k"] / (PI_WALL * r)
        sim.createInteractionGroup(NRotElasticWallPrms(name="floor_contact", wallName="floor",
                                                       normalK=normal_k))  # fmt: skip

    top, below = _record_ids(data)
    rows = []

    def record(step):
        if step >= first:
            zb = "" if below is None else f" {sim.getParticlePosn(below)[2]!r}"
            rows.append(f"{step} {sim.getParticlePosn(top)[2]!r}{zb}\n")

    clock, previous = 0.0, u0
    start = time.perf_counter()
    for step in range(steps):
        record(step)
        clock = clock + dt  # the code's clock, t_{n+1} = t_n + dt (native AHEAD's)
        u, v = drive_at(clock, a0, w, phase, t_ramp)
        if wall:
            sim.moveWallBy("floor", Vec3(0.0, 0.0, u - previous))
            previous = u
        else:
            sim.moveParticleTo(BASE, Vec3(0.0, 0.0, data["rest"]["heights"][0] + u))
            sim.setParticleVelocity(BASE, Vec3(0.0, 0.0, v))
        sim.runTimeStep()
    record(steps)
    loop = time.perf_counter() - start
    sim.exit()
    with open(argv[1], "w") as f:
        f.write("# code esys column.py\n# step z_top%s (m)\n" % (" z_below" if below else ""))
        f.writelines(rows)
    with open("run_seconds.txt", "w") as f:
        f.write(f"{loop!r}\n")


if __name__ == "__main__":
    main(sys.argv[1:])

"""The stability envelope: stiff and extreme scenes, each with the outcome it must have.

cases(quick) returns a list of dicts
    {"name", "group", "description", "scene", "until_time", "expect"}
where `scene` is a dict in the sph.v1.Scene JSON mapping (proto/sph/v1/scene.proto) and
`expect` is one of
    "stable"    runs to until_time; no check fails (so no fluid particle ever entered a
                wall's or an obstacle's solid particles: WALL_PENETRATION),
    "diverged"  the run stops with a diagnosis (NON_FINITE, LEFT_DOMAIN, WALL_PENETRATION,
                COMPRESSION, TIME_STEP_FLOOR) and the state at its last good step,
    "rejected"  CreateSession refuses the scene with an error that starts with the field's
                path, the case's "field" (`stability.run_case` checks it),
    "any"       stable or diverged-with-a-diagnosis are both correct (marginal cases);
never a crash, a hang or a non-finite value in the state. validation/STABILITY.md explains the
matrix and gives the measured outcomes.

Most cases are variations of one coarse 2D dam break (a 0.6 m x 0.6 m column in a 2.4 m x
1.2 m tank, dx = 0.04 m, 225 fluid particles), whose speed scale is V = sqrt(2 g H) = 3.43 m/s
(refdata README section 8).
"""

import copy
import math

G = 9.81
H = 0.6  # column height, m
DX = 0.04  # particle spacing, m
SUPPORT = 2.0  # support radius over spacing
L = 0.5 * SUPPORT * DX  # smoothing length in the time-step criteria, m
V_PEAK = math.sqrt(2 * G * H)  # dam-break speed scale, m/s


def vec(x=0.0, y=0.0, z=0.0):
    return {"x": x, "y": y, "z": z}


def box(lo, hi):
    return {"lo": vec(*lo), "hi": vec(*hi)}


SOLID = {"solid_particles": {}}  # the walls: solid particles (boundary: rest-density padding)
REFLECT = {"reflect": {}}  # the walls: the lecture's clamp-reflect-damp rule (damping 0.3)


def block(lo, hi, velocity=(0.0, 0.0), spacing=0.0):
    b = {"shape": {"box": box(lo, hi)}, "velocity": vec(*velocity)}
    if spacing:
        b["spacing"] = spacing
    return b


def tait(scene):
    """The scene's Tait equation-of-state parameters (a dict to change)."""
    return scene["fluid"]["equation_of_state"]["tait"]


def dam_break(sound_speed=10 * V_PEAK, gamma=7.0, walls=SOLID):
    """The coarse 2D dam break every sweep starts from (adaptive step, no viscosity)."""
    return {
        "dimension": 2,
        "domain": box((0, 0), (2.4, 1.2)),
        "periodic": [False, False, False],
        "particle_spacing": DX,
        "support_factor": SUPPORT,
        "kernel": "KERNEL_CUBIC_SPLINE",
        "gravity": vec(0, -G),
        "fluid": {
            "rest_density": 1000,
            "equation_of_state": {"tait": {"gamma": gamma, "sound_speed": sound_speed}},
            "viscosity": {"none": {}},
        },
        "time_step": {"adaptive": {}},
        "walls": copy.deepcopy(walls),
        "fluid_blocks": [block((0, 0), (H, H))],
    }


def case(name, group, description, scene, until_time, expect, field=None):
    """One matrix row; a "rejected" case names the `field` its error must start with."""
    assert (expect == "rejected") == (field is not None), name
    c = {
        "name": name,
        "group": group,
        "description": description,
        "scene": scene,
        "until_time": until_time,
        "expect": expect,
    }
    if field is not None:
        c["field"] = field
    return c


def sound_speed_cases(quick):
    out = []
    factors = (10, 100) if quick else (10, 30, 100, 300, 1000)
    gammas = (7.0, 1.0)
    for gamma in gammas:
        for k in factors:
            if quick and gamma == 1.0 and k != 10:
                continue
            c0 = k * V_PEAK
            # The stiffest cases take l / c0 per step; a shorter run keeps them to seconds.
            until = 0.4 if k <= 100 else (0.15 if k == 300 else 0.05)
            out.append(case(
                f"c0_{k}x_gamma{gamma:g}", "sound_speed",
                f"dam break, c0 = {k} x sqrt(2gH) = {c0:.4g} m/s, Tait gamma = {gamma:g}, "
                "adaptive step",
                dam_break(c0, gamma), until, "stable"))
    return out


def fixed_dt_cases(quick):
    out = []
    c0 = 10 * V_PEAK
    dt_limit = L / c0  # Courant number 1: the acoustic limit
    factors = (0.5, 10) if quick else (0.25, 0.5, 1, 2, 5, 10)
    expect = {0.25: "stable", 0.5: "stable", 1: "any", 2: "diverged", 5: "diverged",
              10: "diverged"}
    for k in factors:
        s = dam_break(c0)
        s["time_step"] = {"fixed": {"dt": k * dt_limit}}
        out.append(case(
            f"fixed_dt_{k:g}x", "time_step",
            f"dam break, c0 = {c0:.4g} m/s, fixed dt = {k:g} x l/c0 = {k * dt_limit:.3g} s "
            "(Courant number {k:g}; the adaptive rule takes 0.4)".replace("{k:g}", f"{k:g}"),
            s, 0.4, expect[k]))
    s = dam_break(c0)
    s["time_step"] = {"adaptive": {"cfl": 1.0, "force_factor": 1.0}}
    out.append(case("adaptive_cfl1", "time_step",
                    "dam break, adaptive step with the largest factors allowed (cfl 1, force 1)",
                    s, 0.4, "any"))
    s = dam_break(c0)
    out.append(case("adaptive_default", "time_step",
                    "dam break, adaptive step with the default factors", s, 0.4, "stable"))
    return out


def viscosity_cases(quick):
    out = []
    c0 = 10 * V_PEAK
    # The viscous criterion 0.125 l^2/nu is below the acoustic 0.4 l/c0 once nu > 0.3125 l c0
    # (0.21 m^2/s here).
    nus = (1.0,) if quick else (1e-6, 1e-2, 0.1, 1.0, 10.0)
    for nu in nus:
        s = dam_break(c0)
        s["fluid"]["viscosity"] = {"laminar": {"kinematic_viscosity": nu}}
        out.append(case(
            f"laminar_nu{nu:g}", "viscosity",
            f"dam break, laminar nu = {nu:g} m^2/s (viscous step {0.125 * L * L / nu:.3g} s "
            f"vs acoustic {0.4 * L / c0:.3g} s)",
            s, 0.2, "stable"))
    if not quick:
        s = dam_break(c0)
        s["fluid"]["viscosity"] = {"laminar": {"kinematic_viscosity": 1.0}}
        s["boundary"] = {"no_slip": True}
        out.append(case("laminar_nu1_no_slip", "viscosity",
                        "dam break, laminar nu = 1 m^2/s with no-slip walls", s, 0.2, "stable"))
        s = dam_break(c0)
        s["fluid"]["viscosity"] = {"laminar": {"kinematic_viscosity": 1.0}}
        s["time_step"] = {"fixed": {"dt": 0.4 * L / c0}}
        out.append(case("laminar_nu1_fixed_acoustic_dt", "viscosity",
                        "dam break, laminar nu = 1 m^2/s at a fixed acoustic step 0.4 l/c0, "
                        "20x the viscous limit", s, 0.2, "diverged"))
    alphas = (10.0,) if quick else (0.01, 0.1, 1.0, 10.0)
    for alpha in alphas:
        s = dam_break(c0)
        s["fluid"]["viscosity"] = {"artificial": {"alpha": alpha}}
        out.append(case(f"artificial_alpha{alpha:g}", "viscosity",
                        f"dam break, artificial viscosity alpha = {alpha:g}, beta = 0",
                        s, 0.2, "stable"))
    if not quick:
        s = dam_break(c0)
        s["fluid"]["viscosity"] = {"artificial": {"alpha": 1.0, "beta": 10.0}}
        s["fluid_blocks"][0]["velocity"] = vec(10.0, 0.0)
        out.append(case("artificial_alpha1_beta10_thrown", "viscosity",
                        "dam break thrown at 10 m/s into the wall, alpha = 1, beta = 10 (the "
                        "quadratic term in the signal speed)", s, 0.2, "stable"))
    return out


def impact_scene(speed, walls, two_blocks):
    c0 = 10 * speed
    s = dam_break(c0, walls=walls)
    s["gravity"] = vec(0, -G)
    if two_blocks:
        s["fluid_blocks"] = [block((0.3, 0.3), (0.7, 0.7), (speed, 0)),
                             block((1.7, 0.3), (2.1, 0.7), (-speed, 0))]
    else:
        s["fluid_blocks"] = [block((1.2, 0.3), (1.6, 0.7), (speed, 0))]
    return s


def impact_cases(quick):
    out = []
    speeds = (20.0,) if quick else (20.0, 50.0)
    for speed in speeds:
        for walls, tag in ((SOLID, "solid"), (REFLECT, "reflect")):
            if quick and tag == "reflect" and speed != 20.0:
                continue
            out.append(case(
                f"impact_wall_{speed:g}ms_{tag}", "impact",
                f"0.4 m block thrown at {speed:g} m/s into the right wall ({tag} walls), "
                f"c0 = 10 x {speed:g} m/s, adaptive step",
                impact_scene(speed, walls, False), 0.1, "stable"))
            if quick and tag == "reflect":
                continue
            out.append(case(
                f"impact_blocks_{speed:g}ms_{tag}", "impact",
                f"two 0.4 m blocks thrown at each other at {speed:g} m/s each ({tag} walls), "
                f"c0 = 10 x {speed:g} m/s, adaptive step",
                impact_scene(speed, walls, True), 0.1, "stable"))
    if not quick:
        s = impact_scene(50.0, SOLID, True)
        tait(s)["sound_speed"] = 100.0
        out.append(case("impact_blocks_50ms_soft", "impact",
                        "two blocks at 50 m/s each with c0 = 100 m/s (Mach 1 closing speed): "
                        "too soft; must stop with a diagnosis or survive", s, 0.1, "any"))
        s = impact_scene(50.0, SOLID, True)
        tait(s)["sound_speed"] = 150.0
        s["monitor"] = {"max_compression": 5.0}
        out.append(case("impact_blocks_50ms_soft_loose", "impact",
                        "two blocks at 50 m/s each, c0 = 150 m/s, compression bound loosened "
                        "to 500%: the step must follow the compressed sound speed", s, 0.1,
                        "any"))
        s = impact_scene(20.0, SOLID, False)
        s["boundary"] = {"model": "SOLID_MODEL_AKINCI"}
        out.append(case("impact_wall_20ms_akinci", "impact",
                        "block at 20 m/s into a single-layer Akinci wall", s, 0.1, "stable"))
        s = impact_scene(20.0, SOLID, False)
        s["obstacles"] = [{"box": box((1.9, 0.2), (2.1, 0.8))}]
        out.append(case("impact_obstacle_20ms", "impact",
                        "block at 20 m/s into a solid obstacle in the tank", s, 0.1, "stable"))
    return out


def degenerate_cases(quick):
    out = []
    c0 = 10 * V_PEAK
    s = dam_break(c0)
    s["fluid_blocks"] = [block((0, 0), (H, H)), block((0, 0), (H, H))]
    out.append(case("coincident_blocks", "degenerate",
                    "two identical overlapping blocks: every particle has a twin at the same "
                    "point, density starts at 2 rho0", s, 0.2, "diverged"))
    s = dam_break(c0)
    s["fluid_blocks"] = [block((1.0, 0.5), (1.0 + DX, 0.5 + DX)),
                         block((1.0, 0.5), (1.0 + DX, 0.5 + DX))]
    out.append(case("coincident_pair", "degenerate",
                    "two single-particle blocks at the same point, falling to the floor",
                    s, 0.5, "stable"))
    s = dam_break(c0)
    s["fluid_blocks"] = [block((1.0, 0.5), (1.0 + DX, 0.5 + DX))]
    out.append(case("one_particle", "degenerate", "a single fluid particle falling to the floor",
                    s, 0.5, "stable"))
    s = dam_break(c0, walls=REFLECT)
    s["fluid_blocks"] = [block((1.0, 0.5), (1.0 + DX, 0.5 + DX))]
    out.append(case("one_particle_reflect", "degenerate",
                    "a single fluid particle falling onto a reflect wall", s, 0.5, "stable"))
    s = dam_break(c0)
    s["gravity"] = vec(0, 0)
    out.append(case("zero_gravity", "degenerate",
                    "the dam-break column with zero gravity (no force criterion)", s, 0.4,
                    "stable"))
    s = dam_break(c0)
    s["gravity"] = vec(0, 0)
    s["fluid_blocks"][0]["velocity"] = vec(2.0, 1.0)
    out.append(case("zero_gravity_moving", "degenerate",
                    "the column thrown at (2, 1) m/s with zero gravity", s, 0.4, "stable"))
    s = dam_break(c0)
    s["fluid_blocks"] = [block((2.5, 0.1), (2.9, 0.5))]
    out.append(case("block_outside_domain", "degenerate",
                    "a block entirely outside the domain: rejected, naming "
                    "fluid_blocks[0].shape.box", s, 0.1, "rejected", "fluid_blocks[0].shape.box"))
    s = dam_break(c0)
    s["fluid_blocks"] = [{"shape": {"sphere": {"center": vec(2.39, 0.6), "radius": 0.05}}}]
    out.append(case("disc_past_wall", "degenerate",
                    "a disc poking out of the domain: rejected, naming "
                    "fluid_blocks[0].shape.sphere.radius", s, 0.1, "rejected",
                    "fluid_blocks[0].shape.sphere.radius"))
    s = dam_break(c0)
    s["fluid_blocks"] = [block((-0.5, -0.5), (3.0, 2.0))]
    out.append(case("block_larger_than_domain", "degenerate",
                    "a block larger than the domain: rejected, naming fluid_blocks[0].shape.box",
                    s, 0.1, "rejected", "fluid_blocks[0].shape.box"))
    s = dam_break(c0)
    tait(s)["sound_speed"] = "NaN"
    out.append(case("nan_sound_speed", "degenerate",
                    "sound_speed NaN: rejected, naming fluid.equation_of_state.tait.sound_speed",
                    s, 0.1, "rejected", "fluid.equation_of_state.tait.sound_speed"))
    s = dam_break(c0)
    tait(s)["sound_speed"] = 1e200
    out.append(case("overflowing_sound_speed", "degenerate",
                    "sound_speed 1e200 m/s: B = rho0 c0^2 / gamma overflows to infinity: "
                    "rejected, naming fluid.equation_of_state.tait.sound_speed", s, 0.1,
                    "rejected", "fluid.equation_of_state.tait.sound_speed"))
    s = dam_break(c0)
    del tait(s)["sound_speed"]
    tait(s)["stiffness"] = 1e308
    out.append(case("overflowing_stiffness", "degenerate",
                    "Tait stiffness 1e308 Pa (gamma B overflows, c0 = inf, a zero step): rejected, "
                    "naming fluid.equation_of_state.tait.stiffness", s, 0.1, "rejected",
                    "fluid.equation_of_state.tait.stiffness"))
    s = dam_break(c0)
    s["fluid_blocks"][0]["velocity"] = vec(1e6, 0)
    out.append(case("absurd_speed_adaptive", "degenerate",
                    "the column thrown at 1e6 m/s with the adaptive step: the step collapses",
                    s, 0.1, "diverged"))
    s = dam_break(c0)
    s["fluid_blocks"][0]["velocity"] = vec(1e6, 0)
    s["time_step"] = {"fixed": {"dt": 1e-4}}
    out.append(case("absurd_speed_fixed", "degenerate",
                    "the column thrown at 1e6 m/s with a fixed step: it jumps out of the domain",
                    s, 0.1, "diverged"))
    s = dam_break(c0)
    s["particle_spacing"] = 1e-4
    out.append(case("too_many_particles", "degenerate",
                    "dx = 1e-4 m in the dam break: 36 M particles, over the per-session limit: "
                    "rejected, naming fluid_blocks", s, 0.1, "rejected", "fluid_blocks"))
    s = dam_break(c0, walls=REFLECT)
    s["domain"] = box((0, 0), (1e5, 1e5))
    out.append(case("huge_domain", "degenerate",
                    "a 100 km box at dx = 4 cm: 1.6e12 grid cells, held sparse (the occupied "
                    "cells only): the column collapses as in its tank", s, 0.1, "stable"))
    s = dam_break(c0, walls=REFLECT)
    s["domain"] = box((0, 0), (2400, 1200))
    out.append(case("sparse_drop", "degenerate",
                    "the column in a domain 1000x the tank (2400 m x 1200 m, 4.5e8 grid cells, "
                    "sparse): it collapses along a floor with no far wall in reach", s, 0.4,
                    "stable"))
    s = dam_break(c0, walls=REFLECT)
    s["dimension"] = 3
    s["domain"] = box((0, 0, 0), (300, 300, 300))
    s["domain"]["hi"]["z"] = 300
    s["fluid_blocks"] = [block((0.1, 0.5), (0.3, 0.7), (0, -2))]
    s["fluid_blocks"][0]["shape"]["box"]["lo"]["z"] = 0.1
    s["fluid_blocks"][0]["shape"]["box"]["hi"]["z"] = 0.3
    out.append(case("sparse_drop_3d", "degenerate",
                    "a 0.2 m cube thrown down at 2 m/s from 0.5 m onto the floor of a 300 m box "
                    "(5.3e10 grid cells, sparse): it splashes", s, 0.4, "stable"))
    s = dam_break(c0)
    s["obstacles"] = [{"box": box((0, 0), (H + 0.1, H + 0.1))}]
    out.append(case("block_inside_obstacle", "degenerate",
                    "the only fluid block lies inside an obstacle: rejected, naming "
                    "fluid_blocks[0]", s, 0.1, "rejected", "fluid_blocks[0]"))
    s = dam_break(c0)
    s["gravity"] = vec(0, -1e4)
    out.append(case("huge_gravity", "degenerate",
                    "gravity 1e4 m/s^2 on a fluid with c0 = 34 m/s: hydrostatic compression "
                    "g H / c0^2 ~ 5, far past monitor.max_compression", s, 0.1, "diverged"))
    if not quick:
        s = dam_break(c0, walls=REFLECT)
        s["domain"] = box((0, 0), (60, 60))
        s["fluid_blocks"] = [block((30, 30), (30.4, 30.4), (3, 0))]
        out.append(case("sparse_big_domain", "degenerate",
                        "a 0.4 m block in a 60 m box (2.25 M grid cells for 100 particles)",
                        s, 0.05, "stable"))
        s = dam_break(c0)
        s["support_factor"] = 1.2
        out.append(case("support_1.2", "degenerate",
                        "dam break with the smallest support allowed, 1.2 dx (about 4 "
                        "neighbours)", s, 0.4, "any"))
        s = dam_break(c0)
        s["support_factor"] = 4.0
        s["kernel"] = "KERNEL_WENDLAND_C2"
        out.append(case("support_4_wendland", "degenerate",
                        "dam break with the largest support, 4 dx, Wendland C2: the slow "
                        "front sinks towards the floor (its clamped pressure is 0, so is the "
                        "mirrored wall's push) and is held on the face by the walls' contact "
                        "rule (before it, WALL_PENETRATION at t = 0.08 s); a known weakness of "
                        "these walls", s, 0.4, "stable"))
        s = dam_break(c0)
        s["periodic"] = [True, False, False]
        s["fluid_blocks"][0]["velocity"] = vec(1e4, 0)
        s["time_step"] = {"fixed": {"dt": 1e-3}}
        out.append(case("periodic_absurd_jump", "degenerate",
                        "periodic in x, block at 1e4 m/s with a fixed 1 ms step: it jumps "
                        "several periods in one step", s, 0.1, "diverged"))
        s = dam_break(c0)
        s["periodic"] = [True, False, False]
        s["fluid_blocks"][0]["velocity"] = vec(20, 0)
        out.append(case("periodic_fast_stream", "degenerate",
                        "periodic in x, the column streaming at 20 m/s (Mach 0.6) with the "
                        "adaptive step", s, 0.2, "stable"))
        s = dam_break(c0)
        s["dimension"] = 3
        s["domain"] = box((0, 0, 0), (1.6, 0.8, 0.4))
        s["particle_spacing"] = 0.05
        s["gravity"] = vec(0, -G, 0)
        s["fluid_blocks"] = [block((0, 0, 0), (0.4, 0.4, 0.4))]
        s["fluid_blocks"][0]["shape"]["box"]["lo"]["z"] = 0
        s["fluid_blocks"][0]["shape"]["box"]["hi"]["z"] = 0.4
        s["domain"]["hi"]["z"] = 0.4
        out.append(case("dam_break_3d_coarse", "degenerate",
                        "a coarse 3D dam break (512 fluid particles)", s, 0.2, "stable"))
        s = dam_break(c0)
        s["fluid"] = {"rest_density": 1000, "equation_of_state": {"linear": {"stiffness": c0 * c0}},
                      "clamp_negative_pressure": False, "viscosity": {"none": {}}}
        out.append(case("linear_eos_tension", "degenerate",
                        "linear EOS with negative pressure allowed (tensile instability at "
                        "the free surface)", s, 0.4, "any"))
    if not quick:
        # About a million fluid particles (1000 x 1000 at dx = 1 mm), a few steps only.
        s = dam_break(c0)
        s["domain"] = box((0, 0), (2.0, 1.2))
        s["particle_spacing"] = 1e-3
        s["fluid_blocks"] = [block((0, 0), (1.0, 1.0))]
        tait(s)["sound_speed"] = 10 * math.sqrt(2 * G * 1.0)
        dt0 = 0.4 * 1e-3 / tait(s)["sound_speed"]
        out.append(case("million_particles", "degenerate",
                        "1 000 000 fluid particles (1 m column at dx = 1 mm), three steps",
                        s, 3 * dt0, "stable"))
    return out


def body_cases(quick):
    """Moving bodies (docs/bodies.md): a fast kinematic paddle, a dense body dropped from height."""
    out = []
    if quick:
        return out
    paddle = dam_break()
    # A 0.4 m x 0.08 m blade spinning at 15 rad/s in the column: its tips move at 3 m/s, about
    # the dam break's own speed scale, so the acoustic step must follow the blade.
    paddle["bodies"] = [{
        "name": "paddle",
        "shape": {"box": {"size": vec(0.4, 0.08)}},
        "center": vec(0.3, 0.3),
        "motion": {"kinematic": {"angular_velocity": vec(0, 0, 15)}},
    }]
    out.append(case("body_fast_paddle", "bodies",
                    "a blade spinning at 15 rad/s (tips at 3 m/s) inside the column",
                    paddle, 0.5, "stable"))
    drop = dam_break()
    drop["fluid_blocks"] = [block((0, 0), (2.4, 0.32))]
    # A box of density 3000 released 0.6 m above a 0.32 m pool: 3.4 m/s at the surface.
    drop["bodies"] = [{
        "name": "stone",
        "shape": {"box": {"size": vec(0.16, 0.16)}},
        "center": vec(1.2, 1.0),
        "motion": {"dynamic": {"density": 3000}},
    }]
    out.append(case("body_dense_drop", "bodies",
                    "a box of density 3000 dropped 0.6 m into a 0.32 m pool, resting on the floor",
                    drop, 1.0, "stable"))
    return out


def cases(quick: bool) -> list:
    out = []
    for group in (sound_speed_cases, fixed_dt_cases, viscosity_cases, impact_cases,
                  degenerate_cases, body_cases):
        out.extend(group(quick))
    return [copy.deepcopy(c) for c in out]


if __name__ == "__main__":
    import sys
    for c in cases("--quick" in sys.argv):
        print(f'{c["group"]:12s} {c["name"]:36s} {c["expect"]:9s} until {c["until_time"]:g}')

"""The reference cases: set-ups (from refdata/README.md, the PySPH examples and Martin & Moyce),
the probes each needs, and the error metrics against the reference data in validation/refdata/.

Each case gives `runs(quick)`, a list of `Run`s (one resolution x one setting), and for a run its
scene (a dict in the sph.v1.Scene JSON mapping), probes, end time and sampling interval, and
`metrics(run, series, frame, session)` -> {metric: value}. Errors are magnitudes (>= 0) unless
the metric's description says "signed".

A case's scene starts from its example file, scenes/NAME.json (`example_scene`), and changes only
what the run varies: the particle spacing (and what scales with it), the setting's parameters,
the probes (the case's own, put in by the series source) and the end time (`t_end`). Where the
validated set-up differs from the file otherwise, the case lists the difference in its `differs`
({dotted path: value}, each with the reason) and `scene()` applies it.
"""
import copy
import csv
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from measure import FRONT, KINETIC_ENERGY, MAX_DENSITY_ERROR, PRESSURE, WALL_PRESSURE, WATER_HEIGHT, Probe

REFDATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "refdata")
SCENES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scenes")


def example_scene(name):
    """scenes/NAME.json as a dict, without its probes: a case measures its own (`probes()`)."""
    with open(os.path.join(SCENES, name + ".json")) as f:
        scene = json.load(f)
    scene.pop("probes", None)
    scene.pop("probe_every_steps", None)
    return scene


def set_path(scene, path, value):
    """scene[a][b]... = value for the dotted path "a.b..." (creating dicts on the way)."""
    *parents, last = path.split(".")
    node = scene
    for key in parents:
        node = node.setdefault(key, {})
    node[last] = copy.deepcopy(value)


def expect(scene, path, value):
    """Asserts that the example file holds `value` at the dotted `path` (a case's metrics use
    these numbers, so a file that changes them must change the case too)."""
    node = scene
    for key in path.split("."):
        node = node[int(key)] if isinstance(node, list) else node[key]
    if node != value:
        raise ValueError(f"scenes/: {path} is {node!r}; the validation case assumes {value!r}")


def read_refdata(name):
    """A refdata CSV as {column: float array}; '#' lines are its source comments."""
    with open(os.path.join(REFDATA, name)) as f:
        rows = list(csv.reader(line for line in f if not line.startswith("#")))
    cols = {}
    for i, key in enumerate(rows[0]):
        cols[key] = np.array([float(r[i]) if r[i] != "" else np.nan for r in rows[1:]])
    return cols


@dataclass
class Run:
    case: str
    resolution: str      # label, e.g. "dx=0.02" or "nx=40"
    spacing: float       # particle spacing, m
    setting: str         # label of the physics setting ("default" where a case has one)
    params: dict = field(default_factory=dict)


def rms(a):
    a = np.asarray(a)
    return float(np.sqrt(np.mean(a ** 2)))


def log_slope(spacings, errors):
    """Least-squares slope of log(error) against log(spacing): the observed convergence order."""
    s, e = np.asarray(spacings, float), np.asarray(errors, float)
    ok = np.isfinite(e) & (e > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(s[ok]), np.log(e[ok]), 1)[0])


# ---------------------------------------------------------------------------------------------


class HydrostaticTank:
    """Water at rest in a 2 x 1 m tank (Adami, Hu & Adams 2012, Sec. 6; PySPH hydrostatic_tank.py)."""
    name = "hydrostatic_tank"
    title = "Hydrostatic tank"
    H, g, rho0, Lx, Ly = 0.9, 1.0, 1000.0, 2.0, 1.0
    c0 = 10 * math.sqrt(1.0 * 0.9)
    t_end, t_settle, sample_dt = 2.0, 1.0, 0.05
    metric_info = {
        "p_l1": "mean |p - rho0 g depth| / (rho0 g H) on the probe line x = 1, time mean over t in [1, 2] s",
        "p_linf": "max |p - rho0 g depth| / (rho0 g H) on the probe line, time mean over [1, 2] s",
        "p_l1_final": "as p_l1, instantaneous at t = 2 s (includes the acoustic breathing)",
        "p_bottom_ratio": "time mean over [1, 2] s of p(x = 1, y = 0) / (rho0 g H) (exact 1 at y = 0; the "
                          "fluid's Shepard mean, which sees only the water above the floor: about "
                          "0.6 dx / H low by construction)",
        "floor_p_err": "|time mean over [1, 2] s of the floor sensor / (rho0 g H) - 1|: a wall_pressure disc "
                       "0.2 m wide on the floor at x = 1 (the pressure extrapolated to the face)",
        "floor_p_ratio": "the floor sensor's time mean over [1, 2] s / (rho0 g H) (signed; 1 exact, less "
                         "where the lattice holds less than H of water)",
        "v_rms": "spurious speed sqrt(2 KE / M) / sqrt(g H), time mean over [1, 2] s",
    }
    primary = "p_l1"
    not_errors = {"p_bottom_ratio", "floor_p_ratio"}
    floor_sensor_diameter = 0.2
    goal_check = ("p_l1", "finest", 0.02)
    goal = ("time-mean pressure profile within 2 % (L1) of rho0 g H at the finest resolution, "
            "spurious speed -> 0 (refdata §3's checks; tests/engine/hydrostatic_test allows 3 %)")
    parameters = ("tank 2 x 1 m, H = 0.9 m, rho0 = 1000, |g| = 1 m/s^2 (no ramp: hydrostatic start), "
                  "Tait gamma = 1, c0 = 10 sqrt(gH) = 9.487 m/s, artificial viscosity alpha = 0.25, "
                  "continuity density with delta-SPH diffusion 0.1, "
                  "cubic spline, support 2 dx, solid-particle walls (rest-density padding), adaptive dt, "
                  "t_end = 2 s; probe line x = 1, y = linspace(0, 0.9, 20); floor sensor 0.2 m wide at x = 1")
    refdata = ["hydrostatic_tank_pysph.csv", "pysph_case_parameters.csv"]

    def runs(self, quick):
        dxs = [0.08, 0.04, 0.02] if quick else [0.04, 0.02, 0.01]
        return [Run(self.name, f"dx={dx:g}", dx, "default") for dx in dxs]

    # Where the validated set-up is not scenes/hydrostatic_tank.json's:
    differs = {
        # The file says summation density (the lecture's); the validation has always run the
        # continuity density with delta-SPH diffusion 0.1 (as `parameters` says).
        "fluid.density": {"continuity": {"diffusion": 0.1}},
        # The file rounds c0 = 10 sqrt(gH) to 9.487 m/s; the case uses it unrounded.
        "fluid.equation_of_state.tait.sound_speed": c0,
    }

    def scene(self, run):
        s = example_scene(self.name)
        for path, value in (("domain.hi.x", self.Lx), ("domain.hi.y", self.Ly), ("gravity.y", -self.g),
                            ("fluid.rest_density", self.rho0), ("fluid_blocks.0.shape.box.hi.y", self.H),
                            ("fluid_blocks.0.hydrostatic", True)):
            expect(s, path, value)
        for path, value in self.differs.items():
            set_path(s, path, value)
        s["particle_spacing"] = run.spacing
        return s

    def probes(self, run):
        ref = read_refdata("hydrostatic_tank_pysph.csv")
        return ([Probe(f"p{i:02d}", PRESSURE, (1.0, y, 0.0)) for i, y in enumerate(ref["y_m"])]
                + [Probe("ke", KINETIC_ENERGY),
                   Probe("floor", WALL_PRESSURE, (1.0, 0.0, 0.0), diameter=self.floor_sensor_diameter)])

    def metrics(self, run, series, frame, session):
        ref = read_refdata("hydrostatic_tank_pysph.csv")
        t = np.asarray(series.times)
        p = np.array([series.values[f"p{i:02d}"] for i in range(len(ref["y_m"]))])  # (20, samples)
        scale = self.rho0 * self.g * self.H
        late = t >= self.t_settle - 1e-9
        err_mean = (p[:, late].mean(1) - ref["p_Pa"]) / scale
        err_final = (p[:, -1] - ref["p_Pa"]) / scale
        f = session.facts
        mass = 0.5 * (f.particle_mass_min + f.particle_mass_max) * f.num_fluid
        v_rms = np.sqrt(2 * np.asarray(series.values["ke"])[late] / mass) / math.sqrt(self.g * self.H)
        return {"p_l1": float(np.abs(err_mean).mean()), "p_linf": float(np.abs(err_mean).max()),
                "p_l1_final": float(np.abs(err_final).mean()),
                "p_bottom_ratio": float(p[0, late].mean() / scale), "v_rms": float(v_rms.mean()),
                "floor_p_ratio": float(np.asarray(series.values["floor"])[late].mean() / scale),
                "floor_p_err": float(abs(np.asarray(series.values["floor"])[late].mean() / scale - 1))}


class DamBreak2D:
    """Collapse of a 1 x 2 m column in a 5 m tank (Martin & Moyce 1952, n^2 = 2), in the set-up of
    the SPlisHSPlasH WCSPH comparison (Tait gamma 7, laminar viscosity 0.01, solid particles)."""
    name = "dam_break_2d"
    title = "2D dam break (Martin & Moyce 1952)"
    a, g = 1.0, 9.81
    t_end, sample_dt = 0.72, 0.01    # T = t sqrt(2g/a) = 3.19, tau = t sqrt(g/a) = 2.25
    metric_info = {
        "front_rms_T2.5": "RMS of Z_sph(T) - Z_MM over the table points with T <= 2.5 (Z = x_front / a)",
        "front_rms_T3": "the same over T <= 3",
        "height_rms": "RMS of H_sph(tau) - H_MM over the table points with tau <= 2.25 "
                      "(H = water height at the back wall / 2a)",
    }
    primary = "front_rms_T2.5"
    goal_check = ("front_rms_T2.5", "finest", 0.05)
    goal = "RMS front error (T <= 2.5) < 0.05 at the finest resolution"
    parameters = ("tank 5 x 3 m, column [0, 1] x [0, 2] m against the back wall x = 0 (a = 1 m, n^2 = 2), "
                  "rho0 = 1000, g = 9.81, Tait gamma = 7, continuity density with delta-SPH diffusion 0.1, "
                  "cubic spline, support 2 dx, solid-particle walls (rest-density padding), adaptive dt, "
                  "t_end = 0.72 s; settings 'no-slip': laminar nu = 0.01 m^2/s with no-slip walls, "
                  "'slip': artificial viscosity alpha = 0.02 with slip walls; "
                  "front = max x of the fluid (FRONT probe along +x), height = WATER_HEIGHT probe at "
                  "x = h (the support radius, -> 0 with dx); T = t sqrt(2g/a), tau = t sqrt(g/a)")
    refdata = ["dambreak2d_martin_moyce_n2-2_front_table.csv", "dambreak2d_martin_moyce_n2-2_height_table.csv"]
    # SPlisHSPlasH 2.16 WCSPH, stiffness 5e4, gamma 7 (the table): (wall s, RMS front error T <= 2.5).
    splishsplash = [(0.56, 0.130), (4.2, 0.094), (33.0, 0.072), (321.0, 0.063)]
    # SPlisHSPlasH's FluidBlock gives each particle 0.8 (2r)^d of volume, so its blocks start at
    # 0.8 rho0 and its fronts lag partly for want of a fifth of the water (issue 15).
    peer = {"metric": "front_rms_T2.5", "label": "SPlisHSPlasH WCSPH (B=5e4; blocks at 0.8 rho0)",
            "points": splishsplash, "goal": 0.05,
            "text": "SPlisHSPlasH 2.16 WCSPH (B = 5e4, gamma 7; the issue's table), RMS front error "
                    "T <= 2.5 against run time; its FluidBlock gives each particle 0.8 (2r)^d of "
                    "volume, so its column starts at 0.8 rho0 and its front lags partly for want of "
                    "a fifth of the water"}
    # Each setting: the fluid's stiffness and viscosity, and whether the walls are no-slip.
    # "no-slip": the viscosity 0.01 read as nu = 0.01 m^2/s (10^4 x water's) with
    # no-slip walls, which slows the front along the bed but holds water up on the back wall.
    # "slip": water-like (nu negligible), artificial viscosity alpha = 0.02 for the impact, slip
    # walls, as inviscid SPH set-ups (DualSPHysics' alpha = 0.01) are.
    # A setting is (the Tait stiffness or sound speed, fluid.viscosity, boundary.no_slip); it
    # replaces the file's c0 = 62.64 m/s, artificial viscosity and slip walls.
    laminar = {"laminar": {"kinematic_viscosity": 0.01}}
    artificial = {"artificial": {"alpha": 0.02}}
    settings = {"B=5e4 (c0=18.7) no-slip": ({"stiffness": 5e4}, laminar, True),
                "c0=40 no-slip": ({"sound_speed": 40.0}, laminar, True),
                "c0=80 no-slip": ({"sound_speed": 80.0}, laminar, True),
                "B=5e4 (c0=18.7) slip": ({"stiffness": 5e4}, artificial, False)}
    # Where the validated set-up is not scenes/dam_break_2d.json's, besides the settings:
    differs = {
        # The file says summation density (the lecture's); the validation has always run the
        # continuity density with delta-SPH diffusion 0.1 (as `parameters` says).
        "fluid.density": {"continuity": {"diffusion": 0.1}},
    }

    def runs(self, quick):
        """Coarse to fine across the settings, so the costly finest run (full mode only, at the
        reference stiffness) comes last."""
        dxs = [0.08, 0.04, 0.02] if quick else [0.04, 0.02, 0.01]
        out = [Run(self.name, f"dx={dx:g}", dx, label, fluid)
               for dx in dxs for label, fluid in self.settings.items()]
        if not quick:
            label = "B=5e4 (c0=18.7) no-slip"
            out.append(Run(self.name, "dx=0.005", 0.005, label, self.settings[label]))
        return out

    def scene(self, run):
        eos, viscosity, no_slip = run.params
        s = example_scene(self.name)
        for path, value in (("gravity.y", -self.g), ("fluid_blocks.0.shape.box.hi.x", self.a),
                            ("fluid_blocks.0.shape.box.hi.y", 2 * self.a),
                            ("fluid.equation_of_state.tait.gamma", 7)):
            expect(s, path, value)
        for path, value in self.differs.items():
            set_path(s, path, value)
        tait = s["fluid"]["equation_of_state"]["tait"]
        tait.pop("sound_speed", None)
        tait.pop("stiffness", None)
        tait.update(eos)
        s["fluid"]["viscosity"] = copy.deepcopy(viscosity)
        if no_slip:
            s["boundary"]["no_slip"] = True
        else:
            s["boundary"].pop("no_slip", None)
        s["particle_spacing"] = run.spacing
        return s

    def probes(self, run):
        h = 2 * run.spacing
        return [Probe("front", FRONT, direction=(1, 0, 0)),
                Probe("height", WATER_HEIGHT, point=(h, 0, 0)),
                Probe("max_density_error", MAX_DENSITY_ERROR)]

    def metrics(self, run, series, frame, session):
        t, x = series.get("front")
        _, eta = series.get("height")
        front = read_refdata("dambreak2d_martin_moyce_n2-2_front_table.csv")
        height = read_refdata("dambreak2d_martin_moyce_n2-2_height_table.csv")
        T = t * math.sqrt(2 * self.g / self.a)
        tau = t * math.sqrt(self.g / self.a)
        Z = np.interp(front["T_table"], T, x / self.a)
        Hs = np.interp(height["tau"], tau, eta / (2 * self.a))
        dZ, dH = Z - front["Z"], Hs - height["H"]
        return {"front_rms_T2.5": rms(dZ[front["T_table"] <= 2.5]),
                "front_rms_T3": rms(dZ[front["T_table"] <= 3.0]),
                "height_rms": rms(dH[height["tau"] <= tau[-1] + 1e-9])}


class EllipticalDrop:
    """A free disc stretching into an ellipse (Monaghan 1994; PySPH elliptical_drop.py)."""
    name = "elliptical_drop"
    title = "Elliptical drop (Monaghan 1994)"
    t_end, sample_dt = 0.0076, 0.0004
    b_exact = 1.94452   # refdata elliptical_drop_monaghan1994.csv at t = 0.0076 s
    metric_info = {
        "b_rel_err": "|max y - b(t)| / b(t) at t = 0.0076 s, b = 1.94452 (ODE, RK4)",
        "ke_drift": "signed (KE(t_end) - KE(0)) / KE(0) (exact invariant: 0)",
    }
    primary = "b_rel_err"
    goal_check = ("b_rel_err", "nx=40", 0.01)
    goal = "semi-axis b within 1 % at nx = 40"
    parameters = ("disc R = 1 m, u = -100 x, v = 100 y, no gravity, rho0 = 1, Tait gamma = 7, c0 = 1400 m/s, "
                  "artificial viscosity alpha = 0.1, beta = 0, continuity density with delta-SPH diffusion 0.1, cubic spline, support 2.6 dx (hdx = 1.3), "
                  "reflecting walls far away, adaptive dt, t_end = 0.0076 s; nx = 1/dx; b = max y of the "
                  "fluid (FRONT probe along +y)")
    refdata = ["elliptical_drop_monaghan1994.csv"]

    def runs(self, quick):
        return [Run(self.name, f"nx={nx}", 1.0 / nx, "default") for nx in ((10, 20, 40) if quick else (20, 40, 80))]

    differs = {}   # scenes/elliptical_drop.json as it is

    def scene(self, run):
        s = example_scene(self.name)
        for path, value in (("fluid_blocks.0.shape.sphere.radius", 1),
                            ("fluid_blocks.0.velocity_gradient", [-100, 0, 0, 0, 100, 0, 0, 0, 0])):
            expect(s, path, value)
        s["particle_spacing"] = run.spacing
        return s

    def probes(self, run):
        return [Probe("b", FRONT, direction=(0, 1, 0)), Probe("ke", KINETIC_ENERGY)]

    def metrics(self, run, series, frame, session):
        ref = read_refdata("elliptical_drop_monaghan1994.csv")
        b_ref = float(np.interp(self.t_end, ref["t_s"], ref["b_semi_major_m"]))
        _, b = series.get("b")
        _, ke = series.get("ke")
        return {"b_rel_err": abs(b[-1] - b_ref) / b_ref, "ke_drift": float((ke[-1] - ke[0]) / ke[0])}


class TaylorGreen:
    """Taylor-Green vortex at Re = 100 in a periodic unit box (PySPH taylor_green.py)."""
    name = "taylor_green"
    title = "Taylor-Green vortex, Re = 100"
    U, L, nu = 1.0, 1.0, 0.01
    b = -8 * math.pi ** 2 * 0.01
    t_end, sample_dt = 2.0, 0.05
    metric_info = {
        "decay_rel_err": "|b_fit - b| / |b|, b_fit = least-squares slope of log max|v| over t in [0, 2] s, "
                         "b = -8 pi^2 nu = -0.78957 1/s",
        "linf_t2": "|max|v| - U e^{bt}| / (U e^{bt}) at t = 2 s (PySPH linf)",
        "l1_t2": "mean | |v_i| - |v_exact(x_i)| | / mean |v_exact(x_i)| at t = 2 s (PySPH l1)",
    }
    primary = "decay_rel_err"
    goal_check = ("decay_rel_err", "nx=50", 0.05)
    goal = "decay rate of max|v| within 5 % at nx = 50"
    parameters = ("periodic [0, 1]^2, U = 1, rho0 = 1, nu = 0.01 (Re = 100), laminar viscosity, continuity density with delta-SPH diffusion 0.1, particle shifting A = 4, Tait gamma = 1, "
                  "c0 = 10 U, negative pressure allowed, no background pressure or shifting (not in the "
                  "engine), cubic spline, support 3 dx, adaptive dt, t_end = 2 s; nx = 1/dx; "
                  "max|v| from the step replies' diagnostics, l1 from the final frame")
    refdata = ["taylor_green_2d_re100.csv"]

    def runs(self, quick):
        return [Run(self.name, f"nx={nx}", 1.0 / nx, "default") for nx in ((20, 30, 50) if quick else (25, 50, 100))]

    differs = {}   # scenes/taylor_green.json as it is

    def scene(self, run):
        s = example_scene(self.name)
        for path, value in (("domain.hi.x", self.L), ("domain.hi.y", self.L),
                            ("fluid.viscosity.laminar.kinematic_viscosity", self.nu),
                            ("fluid_blocks.0.taylor_green.speed", self.U),
                            ("fluid_blocks.0.taylor_green.wavelength", self.L)):
            expect(s, path, value)
        s["particle_spacing"] = run.spacing
        return s

    def probes(self, run):
        return []   # max|v| comes with every step reply; l1 needs the velocity field (final frame)

    def metrics(self, run, series, frame, session):
        t = np.asarray(series.diag["time"])
        vmax = np.asarray(series.diag["max_speed"])
        ok = vmax > 0
        b_fit = np.polyfit(t[ok], np.log(vmax[ok]), 1)[0]
        decay = math.exp(self.b * t[-1])
        x, v = frame["position"], frame["velocity"]
        k = 2 * math.pi / self.L
        ue = -self.U * decay * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])
        ve = self.U * decay * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])
        speed_e = np.hypot(ue, ve)
        l1 = np.abs(np.linalg.norm(v, axis=1) - speed_e).mean() / speed_e.mean()
        return {"decay_rel_err": abs(b_fit - self.b) / abs(self.b),
                "linf_t2": abs(vmax[-1] - self.U * decay) / (self.U * decay), "l1_t2": float(l1)}


class Poiseuille:
    """Body-force-driven channel flow between no-slip plates (Morris, Fox & Zhu 1997; PySPH
    poiseuille.py), in scenes/poiseuille.json's scaling: nu and F x 10, so the solution is
    the refdata's with u x 10 at t / 10 (same geometry and Reynolds number)."""
    name = "poiseuille"
    title = "Poiseuille flow (Morris et al. 1997)"
    L, Lx, nu, F = 1.0, 0.4, 0.1, 1e-3
    t_end, sample_dt = 10.0, 0.5
    u_max = 1e-3 * 1.0 ** 2 / (8 * 0.1)   # F L^2 / (8 nu) = 1.25e-3 m/s
    metric_info = {
        "u_l1": "mean over particle rows of |u_sph - u_exact(y, t_end)| / u_max at t_end = 10 s "
                "(exact: Morris et al. series, 400 terms; = refdata u_t100s x 10)",
    }
    primary = "u_l1"
    goal_check = ("u_l1", "finest", None)   # None: the goal is convergence (order > 0)
    goal = "velocity-profile L1 error falls with dx (no published target)"
    parameters = ("plates y = 0 and 1 m, periodic x with Lx = 0.4 m, rho0 = 1, nu = 0.1 m^2/s, body force "
                  "F = 1e-3 m/s^2 as gravity along x (u_max = 1.25e-3 m/s, Re = 0.0125 as PySPH), Tait gamma 7, "
                  "c0 = 0.0125 m/s, laminar viscosity, no-slip solid walls, cubic spline, support 3 dx, adaptive "
                  "(viscous-limited) dt, t_end = 10 s (= PySPH's 100 s); profile from the final frame")
    refdata = ["poiseuille_pysph.csv"]

    def runs(self, quick):
        nys = (30, 40, 50) if quick else (30, 60, 90)
        return [Run(self.name, f"ny={ny}", 1.0 / ny, "default") for ny in nys]

    differs = {}   # scenes/poiseuille.json as it is

    def scene(self, run):
        s = example_scene(self.name)
        for path, value in (("domain.hi.x", self.Lx), ("domain.hi.y", self.L), ("gravity.x", self.F),
                            ("fluid.viscosity.laminar.kinematic_viscosity", self.nu),
                            ("boundary.no_slip", True)):
            expect(s, path, value)
        s["particle_spacing"] = run.spacing
        return s

    def probes(self, run):
        return []   # no velocity probe kind exists: the profile comes from the final frame

    def exact(self, y, t, terms=400):
        """Morris, Fox & Zhu (1997) start-up series (refdata §6) for this scene's nu and F."""
        L, nu, F = self.L, self.nu, self.F
        u = F / (2 * nu) * y * (L - y)
        for n in range(terms):
            k = 2 * n + 1
            u -= (4 * F * L ** 2 / (nu * math.pi ** 3 * k ** 3) * np.sin(k * math.pi * y / L)
                  * math.exp(-k ** 2 * math.pi ** 2 * nu * t / L ** 2))
        return u

    def check_exact(self):
        """The series here reproduces refdata's u_t100s x 10 at t = 10 s (scaling check)."""
        ref = read_refdata("poiseuille_pysph.csv")
        err = np.abs(self.exact(ref["y_m"], 10.0) - 10 * ref["u_t100s"]).max()
        assert err < 1e-9 * self.u_max * 1e3, f"Poiseuille series differs from refdata by {err}"

    def metrics(self, run, series, frame, session):
        self.check_exact()
        y, u = frame["position"][:, 1], frame["velocity"][:, 0]
        rows = np.floor(y / run.spacing).astype(int)
        keys = np.unique(rows)
        y_row = np.array([y[rows == k].mean() for k in keys])
        u_row = np.array([u[rows == k].mean() for k in keys])
        err = np.abs(u_row - self.exact(y_row, series.diag["time"][-1])) / self.u_max
        return {"u_l1": float(err.mean())}


class SphericTest2:
    """The MARIN 3-D dam break against a box (SPHERIC Test 2; Kleefsman et al. 2005): a 1.228 x 1 x
    0.55 m column released in a 3.22 x 1 x 1 m tank with an open roof, hitting a 0.161 m box."""
    name = "spheric_test2"
    title = "SPHERIC Test 2 (MARIN 3D dam break with a box)"
    t_end, sample_dt = 2.0, 0.02
    p1_peak, p3_peak, p1_first = 11239.4, 6563.9, 0.394   # refdata spheric_test2_marin_peaks (1 kHz record)
    metric_info = {
        "h2_rms": "RMS of H2(t) - measured, t in [0, 2] s, at the 10 ms samples (m); H2 = water_height at x = 0.992 m",
        "h4_rms": "the same for H4 at x = 2.638 m (in the reservoir)",
        "p1_first_err": "|t(P1 > 1000 Pa) - 0.394 s| (s), P1 = wall_pressure disc of 9 mm on the box's face, z = 0.021 m",
        "p1_peak_err": "|max of P1's 10 ms running mean - 11.24 kPa| / 11.24 kPa (the 1 kHz record's peak)",
        "p3_peak_err": "the same for P3 (z = 0.101 m) against 6.56 kPa",
        "p1_spike_ratio": "max raw P1 for t > 0.5 s (after the impact) / (2 x 11.24 kPa): acoustic spikes "
                          "above twice the measured peak when > 1",
        "max_density_error": "max over the run of max (rho - rho0) / rho0",
    }
    primary = "h2_rms"
    goal_check = ("h2_rms", "finest", 0.02)
    goal = ("H2 and H4 RMS < 0.02 m, P1 first above 1000 Pa within 10 ms of 0.394 s, P1's 10 ms peak "
            "within 25 % of 11.2 kPa, no spike above twice it after the impact, max density error < 3 %")
    parameters = ("tank 3.22 x 1 x 1 m, open roof, column 1.228 x 1 x 0.55 m at the far wall, box 0.161 x "
                  "0.403 x 0.161 m at x = 0.6635, rho0 = 1000, g = 9.81, Tait gamma = 7, c0 = 33 m/s "
                  "(10 sqrt(2 g H)), artificial viscosity alpha = 0.02, summation density, cubic spline, "
                  "support 2 dx, solid-particle walls with extrapolated pressure (Adami et al. 2012), "
                  "adaptive dt, t_end = 2 s (scenes/spheric_test2.json); probes P1, P3 (wall_pressure, "
                  "9 mm discs), H2, H4 (water_height standing on the floor), sampled every step")
    refdata = ["spheric_test2_marin_exp_10ms_p1_p3_h2_h4.csv", "spheric_test2_marin_peaks_p1_p3_h2_h4.csv"]
    # SPlisHSPlasH 2.16 WCSPH (Akinci walls, dx = 0.025 m, 50k fluid particles) on this machine, t = 2 s
    # (issue 15's figures): (wall s, H2 RMS in m).
    splishsplash = [(292.0, 0.018)]
    peer = {"metric": "h2_rms", "label": "SPlisHSPlasH WCSPH (dx=0.025)", "points": splishsplash,
            "goal": 0.02, "text": "SPlisHSPlasH 2.16 WCSPH (Akinci walls, dx = 0.025 m; issue 15's figures, "
                                  "same machine), H2 RMS against run time (its H4 RMS 0.013 m, P1 first above "
                                  "1000 Pa at about 0.431 s, a spiky P1 peaking at 20 kPa)"}
    # Wall seconds for one run in full mode at 1 thread reach ~25 min at the finest spacing.
    min_deadline_s = 3600.0
    differs = {}   # scenes/spheric_test2.json as it is

    def runs(self, quick):
        dxs = [0.1, 0.08, 0.065] if quick else [0.05, 0.025, 0.018]
        return [Run(self.name, f"dx={dx:g}", dx, "default") for dx in dxs]

    def scene(self, run):
        s = example_scene(self.name)
        for path, value in (("domain.hi.x", 3.22), ("gravity.z", -9.81),
                            ("fluid_blocks.0.shape.box.lo.x", 1.992),
                            ("fluid_blocks.0.shape.box.hi.z", 0.55),
                            ("obstacles.0.box.hi.x", 0.8245)):
            expect(s, path, value)
        s["particle_spacing"] = run.spacing
        return s

    def probes(self, run):
        return [Probe("P1", WALL_PRESSURE, (0.8245, 0.5, 0.021), diameter=0.009),
                Probe("P3", WALL_PRESSURE, (0.8245, 0.5, 0.101), diameter=0.009),
                Probe("H2", WATER_HEIGHT, (0.992, 0.5, 0.5)),
                Probe("H4", WATER_HEIGHT, (2.638, 0.5, 0.5)),
                Probe("max_density_error", MAX_DENSITY_ERROR)]

    @staticmethod
    def running_mean(t, p, window):
        """The mean of p over (t - window, t] at every sample (the samples are not evenly spaced)."""
        c = np.concatenate([[0.0], np.cumsum(p)])
        lo = np.searchsorted(t, t - window, side="right")
        return (c[np.arange(1, len(t) + 1)] - c[lo]) / (np.arange(1, len(t) + 1) - lo)

    def metrics(self, run, series, frame, session):
        ref = read_refdata("spheric_test2_marin_exp_10ms_p1_p3_h2_h4.csv")
        t = np.asarray(series.times)
        # A dry sensor reads NaN: no pressure on it.
        p1 = np.nan_to_num(np.asarray(series.values["P1"], float), nan=0.0)
        p3 = np.nan_to_num(np.asarray(series.values["P3"], float), nan=0.0)
        out = {}
        for key, col in (("h2_rms", "H2_x0.992_m"), ("h4_rms", "H4_x2.638_m")):
            h = np.nan_to_num(np.asarray(series.values[key[:2].upper()], float), nan=0.0)
            sel = ref["t_s"] <= t[-1] + 1e-9
            out[key] = rms(np.interp(ref["t_s"][sel], t, h) - ref[col][sel])
        above = np.nonzero(p1 > 1000)[0]
        out["p1_first_err"] = abs(float(t[above[0]]) - self.p1_first) if len(above) else float("nan")
        out["p1_peak_err"] = abs(float(self.running_mean(t, p1, 0.01).max()) - self.p1_peak) / self.p1_peak
        out["p3_peak_err"] = abs(float(self.running_mean(t, p3, 0.01).max()) - self.p3_peak) / self.p3_peak
        late = t > 0.5
        out["p1_spike_ratio"] = float(p1[late].max()) / (2 * self.p1_peak) if late.any() else float("nan")
        out["max_density_error"] = float(np.nanmax(series.values["max_density_error"]))
        return out


CASES = [HydrostaticTank(), EllipticalDrop(), TaylorGreen(), Poiseuille(), DamBreak2D(), SphericTest2()]
CASE_BY_NAME = {c.name: c for c in CASES}
METRIC_COLUMNS = [m for c in CASES for m in c.metric_info]

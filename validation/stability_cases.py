"""Stand-in stability matrix (to be replaced by the full one): one stable case, one that diverges
and one the server rejects. Interface: cases(quick) -> list of dicts with name, group,
description, scene (JSON scene format, as client/scenes/*.json), until_time (s) and expect
(stable | diverged | rejected | any)."""
import copy


def _column(spacing):
    """A 2D water column (0.5 x 1 m) in a 2 x 1.5 m tank with solid walls, c0 = 10 sqrt(2gH)."""
    return {
        "dimension": 2,
        "domain": {"lo": {"x": 0, "y": 0, "z": 0}, "hi": {"x": 2, "y": 1.5, "z": 0}},
        "particle_spacing": spacing, "support_factor": 2, "kernel": "KERNEL_CUBIC_SPLINE",
        "gravity": {"x": 0, "y": -9.81, "z": 0},
        "fluid": {"rest_density": 1000, "eos": "EQUATION_OF_STATE_TAIT", "gamma": 7, "sound_speed": 44.3,
                  "viscosity": "VISCOSITY_ARTIFICIAL", "alpha": 0.02},
        "time_step": {"mode": "TIME_STEP_MODE_ADAPTIVE"},
        "boundary": {"walls": "WALL_KIND_SOLID_PARTICLES", "solid_model": "SOLID_MODEL_REST_DENSITY"},
        "fluid_blocks": [{"shape": "FLUID_SHAPE_BOX",
                          "box": {"lo": {"x": 0, "y": 0, "z": 0}, "hi": {"x": 0.5, "y": 1, "z": 0}}}],
    }


def cases(quick: bool) -> list[dict]:
    dx = 0.04 if quick else 0.02
    stable = _column(dx)
    huge_dt = copy.deepcopy(stable)
    huge_dt["time_step"] = {"mode": "TIME_STEP_MODE_FIXED", "dt": 0.01}   # ~20x the acoustic CFL step
    outside = copy.deepcopy(stable)
    outside["fluid_blocks"][0]["box"]["hi"]["x"] = 2.5                     # past the domain's x = 2
    return [
        {"name": "column_adaptive", "group": "baseline", "scene": stable, "until_time": 0.25, "expect": "stable",
         "description": "column collapse until just before the surge reaches the far wall, adaptive dt"},
        {"name": "column_fixed_dt_0.01", "group": "time_step", "scene": huge_dt, "until_time": 0.5,
         "expect": "diverged", "description": "the same with a fixed dt = 0.01 s, far past the CFL limit"},
        {"name": "block_outside_domain", "group": "input", "scene": outside, "until_time": 0.1,
         "expect": "rejected", "description": "a fluid block reaching past the domain"},
    ]

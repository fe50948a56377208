"""Section 6 of the report: what a simulation cannot reproduce of the paper's robot experiments,
how noisy this machine's timings are, and where the choices made where the paper is silent are.
"""

from __future__ import annotations

from benchmarks.report.fmt import bullets, fmt_ratio, num
from benchmarks.report.model import Run, plant_off_nominal
from benchmarks.report.names import display_name

NOMINAL = "the nominal model (no noise, slip or lag)"
OFF_NOMINAL = "an off-nominal model (its plant parameters in section 4)"
MODEL_NOMINAL = "the controller's own model (no noise, actuator gain 1)"


def section_limitations(run: Run) -> list[str]:
    """What simulation cannot reproduce, the paper's ambiguities, this machine's noise."""
    lines = ["## 6. Known limitations", ""]
    robot = run.has_robot
    noise = _noise_items(run)
    # without the robot, the paper's times (the first noise item) compare with nothing here
    items = [_robot_item(run), *_model_items(run)] if robot else _model_items(run)
    items += noise if robot else noise[1:]
    choices = run.meta.choices
    if choices:
        items.append(
            f"Where the paper is ambiguous or silent, this run made {len(choices)} choices "
            f"({', '.join(choices)}): their values are in the folder's `run.json` (`choices`), "
            'each with its value and why in the repository\'s `docs/paper.md` ("Choices where '
            'the paper is open").'
        )
    lines += bullets(items)
    return lines


def _robot_item(run: Run) -> str:
    robot = [s for s in run.scenarios if set(run.paper_tables_of(s)) & {"3", "4"} and run.ran(s)]
    if not robot:
        return (
            "No robot scenario (Tables 3-4) ran; in any case a simulation cannot reproduce the "
            "robot's floor, slip, sensor noise and latency."
        )
    plants = {}
    for s in robot:
        settings = run.main_settings(s)
        assert settings is not None  # only scenarios that ran
        plants[s] = OFF_NOMINAL if plant_off_nominal(run.params(s, settings)) else NOMINAL
    if len(set(plants.values())) == 1:
        plant = f"{next(iter(plants.values()))} in {', '.join(robot)}"
    else:
        plant = "; ".join(f"{k}: {v}" for k, v in plants.items())
    return (
        "Tables 3 and 4 come from the physical Robotino robot: floor irregularities, wheel "
        "slip, motor PID loops, sensor noise, bias and latency, and a 70 ms real-time loop "
        "whose control lag grew with solver time. The paper's robot took speed commands "
        "through added integrators, and IP and AS had their own weights. This run's plant is "
        f"{plant}, so its RMS errors measure the controllers on an idealised robot: a "
        "simulation can only approach the experiment, and a faster solver cannot buy "
        "tracking accuracy here as a shorter control lag could on the robot."
    )


def _model_items(run: Run) -> list[str]:
    """One item per model other than the robot: whether its scenarios' plant was the
    controller's nominal model."""
    plants: dict[str, dict[str, str]] = {}
    for s in run.scenarios:
        settings = run.main_settings(s)
        view = run.view(s)
        if settings is None or view.is_robot:
            continue
        plant = OFF_NOMINAL if plant_off_nominal(run.params(s, settings)) else MODEL_NOMINAL
        plants.setdefault(view.model, {})[s] = plant
    items = []
    for model, of in plants.items():
        if len(set(of.values())) == 1:
            plant = f"{next(iter(of.values()))} in {', '.join(of)}"
        else:
            plant = "; ".join(f"{k}: {v}" for k, v in of.items())
        items.append(f"Model {model}: the simulated plant is {plant}.")
    return items


def _noise_items(run: Run) -> list[str]:
    cores = run.meta.machine["cores"]
    spreads = []
    for scenario in run.scenarios:
        settings = run.main_settings(scenario)
        if settings is None:
            continue
        for solver in run.solvers:
            row = run.row(scenario, settings, solver)
            if row is None:
                continue
            med, p95, mx = (num(row[c]) for c in ("time_median_s", "time_p95_s", "time_max_s"))
            if med and mx and p95:
                spreads.append((mx / med, p95 / med, scenario, solver))
    items = [
        "The paper's absolute times are MATLAB on its authors' computer; only the ratios taken "
        "within this run compare with its tables."
    ]
    if spreads:
        lo, hi = min(spreads), max(spreads)
        p95s = [s[1] for s in spreads]
        items.append(
            f"Timing noise on this machine ({cores if cores is not None else '?'} cores): a run's "
            f"maximum time per step is {fmt_ratio(lo[0])} to {fmt_ratio(hi[0])} times its median "
            f"(largest: {display_name(hi[3])} on {hi[2]}), its p95 {fmt_ratio(min(p95s))} to "
            f"{fmt_ratio(max(p95s))} times. A maximum is one sample, often an interruption by "
            "the operating system or the first (cold) step, so the max ratios of the verdict are "
            "far noisier than the average ones; the medians, p95 and shifted geometric means are "
            "the figures to trust, and the time-along-run figures show where the outliers fall."
        )
    return items

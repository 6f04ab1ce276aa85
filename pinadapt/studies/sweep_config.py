"""What a robustness campaign samples, and how run i's conditions follow from (seed, i) alone.

:class:`SweepConfig` holds the ranges (all uniform, per joint where a
quantity has one value per joint) and the run settings; :func:`load_config`
reads one from a TOML file, any key of which overrides the default.
:func:`sample_conditions` draws the conditions of run i from
``numpy.random.SeedSequence(seed, spawn_key=(i,))`` (the i-th child of
``SeedSequence(seed).spawn(...)``), so run i is the same whatever N, the
order in which runs finish, or how often the sweep was resumed.

Defaults (two-link arm, chosen so that the spec holds at the nominal point
and the campaign probes its edges):

========================  ====================  ==========================================
key                       default               meaning
========================  ====================  ==========================================
t_final_s                 2.0                   run length [s]; window = its second half
bound_deg                 1.0                   spec |e_i| <= bound in the window [deg]
design                    "conditioned"         the controller of `pinadapt run` (conditioned, margins,
                                                learned feedforward: pinadapt.setup(...).make_controller());
                                                "rule": the joint-space law with the ZOH rule; "paper"
rates_hz                  [1000, 2000, 5000]    control rate, one of these (sampled mode)
initial_error_rad         [-0.8, 0.8]           e_i(0) = q_i(0) - q_d,i(0) [rad]
initial_error_rate_rad_s  [-1.0, 1.0]           ė_i(0) [rad/s]
payload_fraction          [0.0, 0.5]            point mass at the tool, × last link's mass
friction_Nms_rad          [0.0, 2.0]            viscous friction D_i [N·m·s/rad]
step_torque_Nm            [-20.0, 20.0]         step disturbance per joint [N·m]
step_time_fraction        [0.5, 0.75]           its time t0 as a fraction of t_final_s
noise_q_rad               [0.0, 2e-4]           σ of white noise on q [rad]
noise_qdot_rad_s          [0.0, 2e-3]           σ of white noise on q̇ [rad/s]
plant                     "pinocchio"           the engine: "pinocchio" or "mujoco" (pinadapt.plant.engines)
integrator                "rk4"                 MuJoCo's integrator (plant = "mujoco")
armature_kgm2             [0.0, 0.0]            MuJoCo only: rotor inertia per joint [kg·m²]
damping_Nms_rad           [0.0, 0.0]            MuJoCo only: joint damping per joint [N·m·s/rad]
friction_loss_Nm          [0.0, 0.0]            MuJoCo only: Coulomb friction loss per joint [N·m]
[guard]                   π/2 rad, 100 rad/s,   the run guard (:mod:`pinadapt.sim.guard`):
                          120 s                 max_error_rad, max_velocity_rad_s, max_wall_s
========================  ====================  ==========================================

On MuJoCo the payload is a body on the last link and the viscous friction D adds
to the damping; the three MuJoCo ranges are drawn after every other quantity, so
a Pinocchio campaign's runs are the same with or without them.

bound_deg 1 or 0.5 selects the paper's case 1 or 2 as the base design; any
other bound uses case 1's constants (as ``pinadapt rates``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt._validate import BOUND_RANGE_DEG, RATE_RANGE_HZ
from pinadapt.errors import ConfigError
from pinadapt.sim.guard import DEFAULT_MAX_VELOCITY_RAD_S, DEFAULT_MAX_WALL_S, RunGuard
from pinadapt.sim.simulate import MAX_SAMPLES

Pair = tuple[float, float]

#: Ranges that must be >= 0 (a standard deviation, a mass, a friction).
NONNEGATIVE = (
    "payload_fraction",
    "friction_Nms_rad",
    "noise_q_rad",
    "noise_qdot_rad_s",
    "armature_kgm2",
    "damping_Nms_rad",
    "friction_loss_Nm",
)
#: Realism ranges of the MuJoCo plant (pinadapt.plant.mujoco_plant), per joint.
REALISM = ("armature_kgm2", "damping_Nms_rad", "friction_loss_Nm")
RANGES = (
    "initial_error_rad",
    "initial_error_rate_rad_s",
    "payload_fraction",
    "friction_Nms_rad",
    "step_torque_Nm",
    "step_time_fraction",
    "noise_q_rad",
    "noise_qdot_rad_s",
    *REALISM,
)
DESIGNS = ("conditioned", "rule", "paper")
PLANTS = ("pinocchio", "mujoco")


@dataclass(frozen=True)
class GuardConfig:
    """The run guard's limits (:class:`~pinadapt.sim.guard.RunGuard`); |e| <= π/2 rad by default in a sweep."""

    max_error_rad: float = math.pi / 2
    max_velocity_rad_s: float = DEFAULT_MAX_VELOCITY_RAD_S
    max_wall_s: float = DEFAULT_MAX_WALL_S

    def guard(self) -> RunGuard:
        return RunGuard(self.max_error_rad, self.max_velocity_rad_s, self.max_wall_s)


@dataclass(frozen=True)
class SweepConfig:
    """Ranges and settings of a campaign (module docstring for units and defaults)."""

    t_final_s: float = 2.0
    bound_deg: float = 1.0
    design: str = "conditioned"
    rates_hz: tuple[float, ...] = (1000.0, 2000.0, 5000.0)
    initial_error_rad: Pair = (-0.8, 0.8)
    initial_error_rate_rad_s: Pair = (-1.0, 1.0)
    payload_fraction: Pair = (0.0, 0.5)
    friction_Nms_rad: Pair = (0.0, 2.0)
    step_torque_Nm: Pair = (-20.0, 20.0)
    step_time_fraction: Pair = (0.5, 0.75)
    noise_q_rad: Pair = (0.0, 2e-4)
    noise_qdot_rad_s: Pair = (0.0, 2e-3)
    plant: str = "pinocchio"
    integrator: str = "rk4"
    armature_kgm2: Pair = (0.0, 0.0)
    damping_Nms_rad: Pair = (0.0, 0.0)
    friction_loss_Nm: Pair = (0.0, 0.0)
    guard: GuardConfig = field(default_factory=GuardConfig)

    def __post_init__(self) -> None:
        for name in ("t_final_s", "bound_deg"):
            _check_positive(name, getattr(self, name))
            object.__setattr__(self, name, float(getattr(self, name)))
        if self.design not in DESIGNS:
            raise ConfigError(f"sweep config: design = {self.design!r} must be one of {', '.join(DESIGNS)}")
        rates = tuple(float(_number("rates_hz", r)) for r in _as_list("rates_hz", self.rates_hz))
        if not rates:
            raise ConfigError("sweep config: rates_hz must list at least one rate [Hz]")
        for r in rates:
            _check_positive("rates_hz", r)
            if not RATE_RANGE_HZ[0] <= r <= RATE_RANGE_HZ[1]:  # pinadapt.setup's and the CLI's --rate range
                raise ConfigError(
                    f"sweep config: rates_hz = {r!r} must lie in [{RATE_RANGE_HZ[0]:g}, {RATE_RANGE_HZ[1]:g}] Hz"
                )
        lo_b, hi_b = BOUND_RANGE_DEG
        if not lo_b <= self.bound_deg <= hi_b:
            raise ConfigError(f"sweep config: bound_deg = {self.bound_deg!r} must lie in [{lo_b:g}, {hi_b:g}] deg")
        samples = self.t_final_s * max(rates)
        if not samples <= MAX_SAMPLES:  # each run records t_final · rate samples: refused here, not per row
            raise ConfigError(
                f"sweep config: t_final_s = {self.t_final_s:g} s at rates_hz up to {max(rates):g} Hz is "
                f"{samples:.3g} samples a run, more than the {MAX_SAMPLES:g} a run may record"
            )
        object.__setattr__(self, "rates_hz", rates)
        for name in RANGES:
            object.__setattr__(self, name, _pair(name, getattr(self, name)))
        if self.plant not in PLANTS:
            raise ConfigError(f"sweep config: plant = {self.plant!r} must be one of {', '.join(PLANTS)}")
        integrators = ("rk4", "implicitfast", "implicit", "euler")
        if self.integrator not in integrators:
            raise ConfigError(f"sweep config: integrator = {self.integrator!r} must be one of {', '.join(integrators)}")
        if self.plant == "pinocchio":
            for name in REALISM:
                if getattr(self, name) != (0.0, 0.0):
                    raise ConfigError(
                        f'sweep config: {name} = {list(getattr(self, name))} needs plant = "mujoco" '
                        "(the Pinocchio plant has no armature, damping or friction loss)"
                    )
        lo, hi = self.step_time_fraction
        if not (lo >= 0.0 and hi <= 1.0):
            raise ConfigError(f"sweep config: step_time_fraction = [{lo}, {hi}] must lie in [0, 1]")
        g = self.guard
        if isinstance(g, dict):
            g = _guard_from(g)
        elif not isinstance(g, GuardConfig):
            raise ConfigError(f"sweep config: [guard] must be a table, got {g!r}")
        for f in fields(GuardConfig):
            _check_positive(f"guard.{f.name}", getattr(g, f.name))
        object.__setattr__(self, "guard", g)

    @property
    def window_s(self) -> tuple[float, float]:
        """The steady-state window [s]: the second half of the run."""
        return (self.t_final_s / 2.0, self.t_final_s)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, not tuples), as a TOML file would give it."""
        out = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()}

    def replace(self, **changes: Any) -> SweepConfig:
        return SweepConfig(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})

    def to_toml(self) -> str:
        """The configuration as a TOML file that :func:`load_config` reads back."""
        lines = []
        for key, value in self.to_dict().items():
            if key != "guard":
                lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
        lines.append("[guard]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in asdict(self.guard).items()]
        return "\n".join(lines) + "\n"


def load_config(path: str | Path, base: SweepConfig | None = None) -> SweepConfig:
    """Read a TOML file; its keys override ``base`` (default: the defaults).

    Raises:
        ConfigError: unreadable file, TOML syntax error, unknown key, wrong type or bad value.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"sweep config {p}: cannot read it: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"sweep config {p}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"sweep config {p}: not valid TOML: {exc}") from None
    known = [f.name for f in fields(SweepConfig)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"sweep config {p}: unknown key(s) {', '.join(unknown)}; known: {', '.join(known)}")
    base = base or SweepConfig()
    try:
        return base.replace(**data)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (in {p})") from None


@dataclass(frozen=True)
class RunConditions:
    """The sampled conditions of one run (units in the field names)."""

    index: int
    rate_hz: float
    initial_error_rad: tuple[float, ...]
    initial_error_rate_rad_s: tuple[float, ...]
    payload_fraction: float
    payload_kg: float
    friction_Nms_rad: tuple[float, ...]
    step_time_s: float
    step_torque_Nm: tuple[float, ...]
    noise_q_rad: float
    noise_qdot_rad_s: float
    noise_seed: int
    armature_kgm2: tuple[float, ...] = ()
    damping_Nms_rad: tuple[float, ...] = ()
    friction_loss_Nm: tuple[float, ...] = ()


def run_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of run ``index``: child ``index`` of ``SeedSequence(seed)``."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


def sample_conditions(config: SweepConfig, *, seed: int, index: int, m: int, last_link_kg: float) -> RunConditions:
    """Draw run ``index``'s conditions from (seed, index) alone, in a fixed order."""
    rng = np.random.default_rng(run_seed(seed, index))

    def draw(name: str, size: int | None = None) -> Any:
        lo, hi = getattr(config, name)
        return rng.uniform(lo, hi, size)

    rate = float(config.rates_hz[int(rng.integers(len(config.rates_hz)))])
    e0 = tuple(draw("initial_error_rad", m).tolist())
    ed0 = tuple(draw("initial_error_rate_rad_s", m).tolist())
    frac = float(draw("payload_fraction"))
    friction = tuple(draw("friction_Nms_rad", m).tolist())
    t_step = float(draw("step_time_fraction")) * config.t_final_s
    step = tuple(draw("step_torque_Nm", m).tolist())
    noise = (float(draw("noise_q_rad")), float(draw("noise_qdot_rad_s")), int(rng.integers(2**62)))
    realism: dict[str, tuple[float, ...]] = {}
    if config.plant == "mujoco":  # drawn last: the draws above are those of a Pinocchio campaign
        realism = {name: tuple(draw(name, m).tolist()) for name in REALISM}
    return RunConditions(
        index=index,
        rate_hz=rate,
        initial_error_rad=e0,
        initial_error_rate_rad_s=ed0,
        payload_fraction=frac,
        payload_kg=frac * last_link_kg,
        friction_Nms_rad=friction,
        step_time_s=t_step,
        step_torque_Nm=step,
        noise_q_rad=noise[0],
        noise_qdot_rad_s=noise[1],
        noise_seed=noise[2],
        **realism,
    )


def describe_ranges(config: SweepConfig) -> list[str]:
    """One printable line per sampled quantity."""
    c = config
    rates = ", ".join(f"{r:g}" for r in c.rates_hz)
    g = c.guard
    return [
        f"control rate: one of {rates} Hz (sampled-data, ZOH; constants: {c.design} design per rate)",
        f"initial state: e_i(0) ~ U{_rng(c.initial_error_rad)} rad, ė_i(0) ~ U{_rng(c.initial_error_rate_rad_s)} rad/s "
        "(about q_d(0), q̇_d(0))",
        f"payload: point mass at the tool, U{_rng(c.payload_fraction)} × the last link's mass",
        f"joint friction: τ_f = -D q̇, D_i ~ U{_rng(c.friction_Nms_rad)} N·m·s/rad",
        f"torque disturbance: step τ_d,i ~ U{_rng(c.step_torque_Nm)} N·m at t0 ~ U{_rng(c.step_time_fraction)} "
        f"× {c.t_final_s:g} s",
        f"measurement noise: σ_q ~ U{_rng(c.noise_q_rad)} rad, σ_q̇ ~ U{_rng(c.noise_qdot_rad_s)} rad/s (white)",
        f"plant: {c.plant}"
        + (
            f" ({c.integrator}): armature U{_rng(c.armature_kgm2)} kg·m², damping U{_rng(c.damping_Nms_rad)} "
            f"N·m·s/rad, friction loss U{_rng(c.friction_loss_Nm)} N·m per joint (the design has none of them)"
            if c.plant == "mujoco"
            else ""
        ),
        f"run: {c.t_final_s:g} s, spec |e_i| <= {c.bound_deg:g}° in [{c.window_s[0]:g}, {c.window_s[1]:g}] s; "
        f"guard: |e_i| <= {g.max_error_rad:.4g} rad, |q̇_i| <= {g.max_velocity_rad_s:g} rad/s, "
        f"{g.max_wall_s:g} s wall per run",
    ]


# ---------------------------------------------------------------- checks
def _rng(pair: Pair) -> str:
    return f"[{pair[0]:g}, {pair[1]:g}]"


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"sweep config: {name} = {value!r} must be a number")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"sweep config: {name} = {value!r} must be finite")
    return v


def _check_positive(name: str, value: Any) -> None:
    if _number(name, value) <= 0.0:
        raise ConfigError(f"sweep config: {name} = {value!r} must be > 0")


def _as_list(name: str, value: Any) -> list[Any]:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"sweep config: {name} = {value!r} must be a list")
    return list(value)


def _pair(name: str, value: Any) -> Pair:
    items = _as_list(name, value)
    if len(items) != 2:
        raise ConfigError(f"sweep config: {name} = {value!r} must be [low, high]")
    lo, hi = _number(f"{name}[0]", items[0]), _number(f"{name}[1]", items[1])
    if lo > hi:
        raise ConfigError(f"sweep config: {name} = [{lo:g}, {hi:g}] must have low <= high")
    if name in NONNEGATIVE and lo < 0.0:
        raise ConfigError(f"sweep config: {name} = [{lo:g}, {hi:g}] must be >= 0")
    return (lo, hi)


def _guard_from(data: dict[str, Any]) -> GuardConfig:
    known = [f.name for f in fields(GuardConfig)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"sweep config: unknown key(s) in [guard]: {', '.join(unknown)}; known: {', '.join(known)}")
    for k, v in data.items():
        _number(f"guard.{k}", v)
    return GuardConfig(**{k: float(v) for k, v in data.items()})


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))

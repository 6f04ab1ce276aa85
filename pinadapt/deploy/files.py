"""Design once, deploy a file: an :class:`~pinadapt.deploy.controller.ArmController` as TOML + npz.

``save_controller(ctrl, "arm.toml")`` writes two files:

* ``arm.toml``, human-readable: the rate, the joint names, every design
  constant, the margin constants κ and ḡ, the scale P, the drive's limits, the
  sensing, the trajectory, the blended start, the command filter, the
  networks' layout (widths, inputs, node counts), the model's content hash
  and the design's label with its reasons;
* ``arm.npz`` (named in the TOML's ``arrays``): the networks' centres and the
  initial weights, the arrays too large to read.

``pinadapt.load_controller("arm.toml")`` builds the same controller from these files
alone (:func:`read_controller` reads them). This module imports neither Pinocchio, nor example-robot-data, nor
MuJoCo, nor any of pinadapt's model code (an import contract in CI, and a
test that loads and steps a saved controller with those modules blocked).
A file is checked as it is read: a missing or mistyped entry is one
:class:`~pinadapt.errors.ConfigError` naming it.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt._atomic import atomic_write_bytes, atomic_write_text
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import DirectMu, Networks, RBFLayer, StructuredMu
from pinadapt.control.sensing import Sensing
from pinadapt.errors import ConfigError, PinadaptError
from pinadapt.trajectories.base import Sinusoid

__all__ = ["FORMAT", "read_controller", "save_controller"]

#: The file format's name and version (the ``format`` entry).
FORMAT = "pinadapt-controller/1"


def _layer_dict(layer: RBFLayer, prefix: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    arrays[f"{prefix}_centres"] = np.asarray(layer.centres)
    return {
        "sigma": np.asarray(layer.sigma).tolist(),
        "inputs": np.asarray(layer.inputs).tolist(),
        "constant_node": bool(layer.constant),
        "gaussian_nodes": int(layer.centres.shape[0]),
        "centres": f"{prefix}_centres in the arrays file",
    }


def _plain(value: Any) -> Any:
    """TOML has no null and no NaN: drop None, write non-finite floats as strings."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value if v is not None]
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else str(f)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (bool, int, str)):
        return value
    return str(value)


def save_controller(ctrl: Any, path: str | Path) -> list[Path]:
    """Write ``ctrl`` (an :class:`~pinadapt.deploy.controller.ArmController`) to ``path`` and its arrays file.

    Returns:
        The two paths written (TOML first). Each is written under a temporary name and renamed.

    Raises:
        ConfigError: the trajectory is not a :class:`~pinadapt.trajectories.base.Sinusoid`
            (only sinusoids have a file form), or the path does not end in ``.toml``.
    """
    import tomli_w

    p = Path(path)
    if p.suffix != ".toml":
        raise ConfigError(f"controller file {str(p)!r}: expected a path ending in .toml")
    traj = ctrl.trajectory
    if not isinstance(traj, Sinusoid):
        raise ConfigError(
            f"controller file: the trajectory is a {type(traj).__name__}; only sinusoids (offset + A cos(2π f t + φ)) "
            "can be saved"
        )
    law = ctrl.law
    nets = law.networks
    arrays: dict[str, np.ndarray] = {"initial_weights": np.asarray(ctrl.digital._initial, dtype=np.float64)}
    mu: dict[str, Any] = {"kind": nets.mu.kind, "layer": _layer_dict(nets.mu.layer, "mu", arrays)}
    if isinstance(nets.mu, StructuredMu):
        mu["m"] = int(nets.mu.m)
    loop = ctrl.loop
    doc: dict[str, Any] = {
        "format": FORMAT,
        "arrays": p.with_suffix(".npz").name,
        "controller": {
            "rate_hz": 1.0 / ctrl.sample_time,
            "sample_time_s": ctrl.sample_time,
            "joint_names": list(ctrl.joint_names),
            "blend_s": ctrl.blend_s,
            "command_filter_s": loop.filter_time,
            "adaptation_while_limited": loop.adaptation,
            "feedforward": loop.feedforward,
            "kappa": ctrl.kappa,
            "gain_bound": ctrl.gain_bound if ctrl.gain_bound is not None else "measured",
            "scale_P": np.asarray(loop.scale).tolist(),
        },
        "drive": {
            "effort_Nm": _plain(loop.effort),
            "rate_Nm_per_s": _plain(loop.rate),
            "enforced": bool(loop.enforced),
        },
        "sensing": _plain({k: v for k, v in ctrl.sensing.to_dict().items() if k != "velocity"}),
        "constants": _plain(law.constants.to_dict()),
        "networks": {
            "f": _layer_dict(nets.f_layer, "f", arrays),
            "mu": mu,
            **({"tube_radius": np.asarray(nets.tube_radius).tolist()} if nets.tube_radius is not None else {}),
        },
        "trajectory": _plain(traj.describe()),
        "design": _plain(ctrl.info),
    }
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    npz = atomic_write_bytes(p.with_suffix(".npz"), buf.getvalue())
    text = "# pinadapt controller: load with pinadapt.load_controller(path); arrays in the .npz beside it\n"
    toml = atomic_write_text(p, text + tomli_w.dumps(doc))
    return [toml, npz]


def _get(doc: dict[str, Any], path: str, kind: type | tuple[type, ...]) -> Any:
    cur: Any = doc
    for key in path.split("."):
        if not isinstance(cur, dict) or key not in cur:
            raise ConfigError(f"controller file: missing entry {path!r}")
        cur = cur[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(cur, kinds) or (isinstance(cur, bool) and bool not in kinds):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise ConfigError(f"controller file: entry {path!r} must be {names}, got {type(cur).__name__}")
    return cur


def _floats(value: Any, name: str) -> list[float]:
    vals = value if isinstance(value, list) else [value]
    out = []
    for v in vals:
        if (isinstance(v, str) and v in ("inf", "-inf")) or (isinstance(v, (int, float)) and not isinstance(v, bool)):
            out.append(float(v))
        else:
            raise ConfigError(f"controller file: entry {name!r} must hold numbers, got {v!r}")
    return out


def _layer(d: dict[str, Any], arrays: Any, name: str) -> RBFLayer:
    key = f"{name}_centres"
    if key not in arrays:
        raise ConfigError(f"controller file: the arrays file has no {key!r}")
    return RBFLayer(
        centres=np.asarray(arrays[key], dtype=np.float64),
        sigma=np.asarray(_floats(d.get("sigma"), f"networks.{name}.sigma")),
        inputs=np.asarray(d.get("inputs", []), dtype=np.intp),
        constant=bool(d.get("constant_node", False)),
    )


def read_controller(path: str | Path) -> tuple[RobustAdaptiveController, dict[str, Any]]:
    """The law and the keyword arguments of :class:`~pinadapt.deploy.controller.ArmController` saved at ``path``.

    :func:`pinadapt.deploy.controller.load_controller` builds the controller from them.

    Raises:
        ConfigError: the file is missing, not TOML, of another format, or an entry is missing or mistyped.
    """
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"controller file {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"controller file {str(p)!r} cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"controller file {str(p)!r} is not TOML: {exc}") from None
    if doc.get("format") != FORMAT:
        raise ConfigError(f"controller file {str(p)!r}: format {doc.get('format')!r}, expected {FORMAT!r}")
    arrays_path = p.parent / _get(doc, "arrays", str)
    try:
        with np.load(arrays_path, allow_pickle=False) as z:
            arrays = {k: np.array(z[k]) for k in z.files}
    except (OSError, ValueError) as exc:
        raise ConfigError(f"controller file: its arrays file {str(arrays_path)!r} cannot be read: {exc}") from None
    try:
        c = _get(doc, "controller", dict)
        names = [str(n) for n in _get(doc, "controller.joint_names", list)]
        m = len(names)
        cons = dict(_get(doc, "constants", dict))
        for key in ("lambdas", "k_f"):
            if isinstance(cons.get(key), list):
                cons[key] = tuple(_floats(cons[key], f"constants.{key}"))
        constants = DesignConstants(**cons)
        nd = _get(doc, "networks", dict)
        f_layer = _layer(_get(doc, "networks.f", dict), arrays, "f")
        mud = _get(doc, "networks.mu", dict)
        mu_layer = _layer(_get(doc, "networks.mu.layer", dict), arrays, "mu")
        mu: DirectMu | StructuredMu = (
            StructuredMu(mu_layer, int(mud.get("m", m))) if mud.get("kind") == "structured" else DirectMu(mu_layer)
        )
        tube = nd.get("tube_radius")
        networks = Networks(f_layer, mu, None if tube is None else np.asarray(_floats(tube, "networks.tube_radius")))
        law = RobustAdaptiveController(constants, networks, OutputLayout.manipulator(m))
        tr = _get(doc, "trajectory", dict)
        trajectory = Sinusoid(
            amplitude=np.asarray(_floats(tr.get("amplitude_rad"), "trajectory.amplitude_rad")),
            frequency=np.asarray(_floats(tr.get("frequency_hz"), "trajectory.frequency_hz")),
            phase=np.asarray(_floats(tr.get("phase_rad"), "trajectory.phase_rad")),
            offset=np.asarray(_floats(tr.get("offset_rad"), "trajectory.offset_rad")),
        )
        sd = _get(doc, "sensing", dict)
        sensing = (
            Sensing.exact()
            if sd.get("ideal")
            else Sensing(
                int(sd.get("delay_samples", 0)),
                float(sd.get("encoder_rad", 0.0)),
                float(sd.get("noise_q_rad", 0.0)),
                float(sd.get("velocity_filter_hz", 0.0)),
            )
        )
        drive = _get(doc, "drive", dict)
        gb = c.get("gain_bound", "measured")
        weights = arrays.get("initial_weights")
        return law, dict(
            sample_time=float(_get(doc, "controller.sample_time_s", (int, float))),
            trajectory=trajectory,
            effort=np.asarray(_floats(drive.get("effort_Nm"), "drive.effort_Nm")),
            rate=np.asarray(_floats(drive.get("rate_Nm_per_s"), "drive.rate_Nm_per_s")),
            enforced=bool(drive.get("enforced", True)),
            scale=np.asarray(_get(doc, "controller.scale_P", list), dtype=np.float64),
            command_filter_s=float(c.get("command_filter_s", 0.0)),
            blend_s=float(c.get("blend_s", 0.0)),
            adaptation=str(c.get("adaptation_while_limited", "frozen")),
            feedforward=float(c.get("feedforward", 0.0)),
            sensing=sensing,
            kappa=float(_get(doc, "controller.kappa", (int, float))),
            gain_bound=None if gb == "measured" else float(gb),
            joint_names=names,
            info=dict(doc.get("design", {})),
            weights=weights,
        )
    except ConfigError:
        raise
    except PinadaptError as exc:
        raise ConfigError(f"controller file {str(p)!r}: {exc}") from None
    except (TypeError, ValueError, KeyError) as exc:
        raise ConfigError(f"controller file {str(p)!r}: an entry is malformed ({exc})") from None

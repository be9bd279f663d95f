"""Everything decided before a session starts a process: the :class:`SessionPlan`.

:func:`plan_from_args` checks every option of ``gear-sim session`` (a
:class:`~gear_sim.cli.common.UsageError` naming the option, before anything
starts); the plan then knows the three commands, their parameters, the
environment they run in and what ``scenario.yaml`` records.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Optional, Sequence

from gear_loop import REPO_ROOT
from gear_loop.paramfiles import yaml_value
from gear_loop.scenario import ScenarioFile, read_scenario, resolve_scenario
from gear_loop.session.wiring import LOCKSTEP_RECORDER_LAG, LoopWiring, loop_wiring  # noqa: F401 (re-export)
from gear_sim.cli.common import UsageError, parse_control_on
from gear_sim.ros.parameters import STATE_PUBLISH_EVERY
from gear_sim.spec import coerce

PLANT_MODULE = "gear_sim.nodes.plant"
CONTROLLER_MODULE = "gear_adrc.nodes.controller"
RECORDER_MODULE = "gear_sim.cli.record"
#: ``python -m gear_sim.cli live``: the live view (``--live``)
LIVE_VERB = ("gear_sim.cli", "live")

MCAP_NAME = "session.mcap"
#: default length of a real-time session, wall seconds
DEFAULT_REALTIME_WALL_S = 60.0


@dataclass
class SessionPlan:
    """Everything decided before a process starts."""

    scenario_name: str
    scenario: ScenarioFile
    duration: float
    control_on: float
    lockstep: bool
    rate_hz: Optional[float]
    h: float
    out: Path
    domain_id: int
    plant_overrides: dict[str, Any] = field(default_factory=dict)
    controller_overrides: dict[str, Any] = field(default_factory=dict)
    timeout_s: float = 0.0
    stop_timeout_s: float = 10.0
    stall_s: float = 20.0
    startup_timeout_s: float = 30.0
    report: bool = True
    python: str = sys.executable
    #: ``--state-every N``: both nodes publish their state rows for every N-th sample (None: every sample)
    state_every: Optional[int] = None
    #: ``--live [PORT]``: serve the loop to Foxglove on 127.0.0.1:PORT (0: a free port), None: no live view
    live_port: Optional[int] = None

    @property
    def mcap(self) -> Path:
        return self.out / MCAP_NAME

    @property
    def expected_wall_s(self) -> Optional[float]:
        if self.lockstep or not self.rate_hz:
            return None
        return self.duration / self.h / self.rate_hz

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.pop("ROS_STATIC_PEERS", None)
        env["PYTHONUNBUFFERED"] = "1"
        # the package this command runs from, first (a source checkout as well as an install)
        pkg_root = str(REPO_ROOT)
        parts = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
        if (REPO_ROOT / "gear_sim").is_dir() and pkg_root not in parts:
            env["PYTHONPATH"] = os.pathsep.join([pkg_root] + parts)
        return env

    @property
    def n_samples(self) -> int:
        """Plant samples in the session: t = 0, h, ..., duration (like closed_loop.simulate's rows)."""
        return int(round(self.duration / self.h)) + 1

    def wiring(self) -> LoopWiring:
        """The nodes' parameters and the recorder's arguments (:func:`~gear_loop.session.wiring.loop_wiring`)."""
        return loop_wiring(output=str(self.mcap), lockstep=self.lockstep, control_on=self.control_on,
                           scenario_plant=self.scenario.plant, rate_hz=self.rate_hz, max_samples=self.n_samples,
                           state_every=self.state_every,
                           live=self.live_port is not None, plant_overrides=self.plant_overrides,
                           controller_overrides=self.controller_overrides)

    def plant_params(self) -> dict[str, Any]:
        return self.wiring().plant

    def controller_params(self) -> dict[str, Any]:
        return self.wiring().controller

    def commands(self) -> dict[str, list[str]]:
        params_file = str(self.scenario.path)

        def node(module: str, params: dict[str, Any]) -> list[str]:
            argv = [self.python, "-m", module, "--ros-args", "--params-file", params_file]
            for k, v in params.items():
                argv += ["-p", f"{k}:={yaml_value(v)}"]
            return argv

        return {
            "recorder": [self.python, "-m", RECORDER_MODULE, *self.wiring().recorder],
            "controller": node(CONTROLLER_MODULE, self.controller_params()),
            "plant": node(PLANT_MODULE, self.plant_params()),
            **({"live": [self.python, "-m", *LIVE_VERB, "--port", str(self.live_port), "--status-interval", "5"]}
               if self.live_port is not None else {}),
        }

    def scenario_record(self) -> dict[str, Any]:
        """What ``scenario.yaml`` holds (read back by :mod:`gear_loop.report`)."""
        plant = dict(self.scenario.plant)
        plant.update(self.plant_params())
        plant.setdefault("h", self.h)
        controller = dict(self.scenario.controller)
        controller.update(self.controller_params())
        return {
            "format": "gear_session/1",
            "scenario": self.scenario_name,
            "source": str(self.scenario.path),
            "mode": "lockstep" if self.lockstep else "realtime",
            "rate_hz": self.rate_hz,
            "duration": self.duration,
            "control_on_time": self.control_on if math.isfinite(self.control_on) else "never",
            "domain_id": self.domain_id,
            "started": datetime.now().isoformat(timespec="seconds"),
            "plant": plant,
            "controller": controller,
            "commands": self.commands(),
        }



def default_domain_id() -> int:
    """$ROS_DOMAIN_ID if set, else 100 + pid % 100 (a free-ish id in 100..199)."""
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if env:
        try:
            return int(env)
        except ValueError:
            pass
    return 100 + os.getpid() % 100



def _yaml_value(text: str) -> Any:
    import yaml
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text



def _check_writable(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    probe = out / ".gear_session_write_test"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"--out {out}: folder is not writable ({exc.strerror})") from None
    for name in (MCAP_NAME, MCAP_NAME + ".part"):
        if (out / name).exists():
            raise UsageError(f"--out {out}: already holds {name}; choose a new folder (nothing is overwritten)")


def check_overrides(plant_sets: Sequence[tuple[str, str]], ctl_sets: Sequence[tuple[str, str]],
                    scn: ScenarioFile) -> tuple[dict[str, Any], dict[str, Any]]:
    """--plant / --set NAME=VALUE checked against the nodes' parameter specs (type, range) and, for
    the controller, as a whole configuration; returns (plant, controller) overrides typed for ROS."""
    from gear_adrc.config import PARAMETERS as CONFIG_PARAMETERS
    from gear_adrc.config import ConfigError, ControllerConfig
    from gear_adrc.nodes.params import CONTROLLER_NODE_PARAMETERS
    from gear_sim.nodes.params import PLANT_PARAMETERS

    reserved = {"plant": {"lockstep": "--lockstep/--realtime", "rate_hz": "--rate", "max_samples": "--duration"},
                "controller": {"enabled": "--control-on T|never", "enable_time": "--control-on T|never"}}

    def typed(option: str, kind: str, specs: Sequence[Any], sets: Sequence[tuple[str, str]]) -> dict[str, Any]:
        by_name = {sp.name: sp for sp in specs}
        out: dict[str, Any] = {}
        for name, text in sets:
            if name in reserved[kind]:
                raise UsageError(f"{option} {name}: set by the session; use {reserved[kind][name]}")
            sp = by_name.get(name)
            if sp is None:
                raise UsageError(f"{option} {name}: unknown {kind} parameter; known: {', '.join(sorted(by_name))}")
            value = _yaml_value(text)
            if sp.type is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if sp.type is float and isinstance(value, str):  # YAML reads 1e7 as text; Python does not
                try:
                    value = float(value.strip().lstrip(".") if value.strip().lower() in (".inf", "+.inf")
                                  else value)
                except ValueError:
                    pass
            try:
                out[name] = coerce(sp, value)
            except ValueError as exc:
                raise UsageError(f"{option} {name}={text}: {exc}") from None
        return out

    plant = typed("--plant", "plant", PLANT_PARAMETERS, plant_sets)
    ctl = typed("--set", "controller", CONTROLLER_NODE_PARAMETERS, ctl_sets)
    fields = {sp.name for sp in CONFIG_PARAMETERS}
    merged = {k: v for k, v in scn.controller.items() if k in fields}
    merged.update({k: v for k, v in ctl.items() if k in fields})
    try:
        ControllerConfig.from_mapping(merged)
    except ConfigError as exc:
        raise UsageError(f"--set / --scenario controller parameters: {exc}") from None
    return plant, ctl


def plan_from_args(args: argparse.Namespace) -> SessionPlan:
    """Validate every option before anything starts (UsageError naming the option)."""
    path = resolve_scenario(args.scenario)
    scn = read_scenario(path)
    if not scn.plant:
        raise UsageError(f"--scenario {path}: no plant section (a node section with 'plant' in its name or an "
                         f"'omega' parameter)")
    name = path.stem if not (Path(args.scenario).suffix or os.sep in args.scenario) else path.stem
    lockstep = not getattr(args, "realtime", False)  # lockstep unless --realtime
    h = float(scn.plant.get("h", scn.controller.get("h", 0.01)))
    if not (h > 0 and math.isfinite(h)):
        raise UsageError(f"--scenario {path}: h must be > 0, got {h!r}")
    rate = args.rate if args.rate is not None else scn.plant.get("rate_hz")
    if rate is not None:
        try:
            rate = float(rate)
        except (TypeError, ValueError):
            raise UsageError(f"--rate must be a number of samples per second, got {rate!r}") from None
        if not (rate > 0 and math.isfinite(rate)):
            raise UsageError(f"--rate must be a finite number > 0 samples per second, got {rate:g}")
    if not lockstep and rate is None:
        raise UsageError(f"--rate: the scenario {path} gives no rate_hz; give --rate HZ or --lockstep")
    if args.duration is None:
        duration = 300.0 if lockstep else DEFAULT_REALTIME_WALL_S * rate * h
    else:
        duration = args.duration
    if not (duration > 0 and math.isfinite(duration)):
        raise UsageError(f"--duration must be a finite simulation time > 0, got {duration:g}")
    if duration < 2 * h:
        raise UsageError(f"--duration {duration:g} is shorter than two samples (h = {h:g})")
    if args.control_on is None:
        on = duration / 3
    else:
        on = parse_control_on(args.control_on)
        if math.isfinite(on) and on > duration:
            raise UsageError(f"--control-on {on:g} is beyond --duration {duration:g}; the control would never "
                             f"switch on (use --control-on never for that)")
    domain = default_domain_id() if args.domain_id is None else args.domain_id
    if not 0 <= domain <= 232:
        raise UsageError(f"--domain-id must be in 0..232, got {domain}")
    if args.stop_timeout is None or not (args.stop_timeout > 0 and math.isfinite(args.stop_timeout)):
        raise UsageError(f"--stop-timeout must be a finite number of seconds > 0, got {args.stop_timeout}")
    expected = None if lockstep else duration / h / rate
    if args.timeout is None:
        timeout = 600.0 if lockstep else 3 * expected + 60.0
    else:
        timeout = args.timeout
        if not (timeout > 0 and math.isfinite(timeout)):
            raise UsageError(f"--timeout must be a finite number of seconds > 0, got {timeout:g}")
    out = Path(args.out) if args.out else Path("results") / datetime.now().strftime(f"session_{name}_%Y%m%d_%H%M%S")
    _check_writable(out)
    live = getattr(args, "live", None)
    if live is not None and not 0 <= live <= 65535:
        raise UsageError(f"--live must be a TCP port in 0..65535 (0: a free one), got {live}")
    plant_over, ctl_over = check_overrides(args.plant_sets, args.ctl_sets, scn)
    every = getattr(args, "state_every", None)
    if every is not None:
        try:
            every = coerce(STATE_PUBLISH_EVERY, every)  # the nodes' own range check
        except ValueError as exc:
            raise UsageError(f"--state-every {every}: {exc}") from None
    return SessionPlan(scenario_name=name, scenario=scn, duration=float(duration), control_on=float(on),
                       lockstep=lockstep, rate_hz=rate, h=h, out=out.resolve(), domain_id=domain,
                       plant_overrides=plant_over, controller_overrides=ctl_over, timeout_s=float(timeout),
                       stop_timeout_s=float(args.stop_timeout), report=not args.no_report, live_port=live,
                       state_every=every)



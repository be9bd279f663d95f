"""A physical spur gear pair: SI quantities in, the dimensionless model (docs/model.md) out, results back.

The file format (YAML or TOML, values as numbers in SI units or as unit strings read by pint) is
described in docs/units.md.  Public API::

    load_gear_pair(path) -> GearPair              # YAML (.yaml/.yml) or TOML (.toml)
    GearPair.from_mapping(mapping, source=...)     # the same from a parsed mapping
    gp.omega0, gp.natural_frequency_hz             # ω0 = sqrt(k0/me) [rad/s], ω0/2π [Hz]
    gp.equivalent_mass_kg, gp.static_force_N(torque_Nm=None)
    gp.omega_h(rpm), gp.mesh_frequency_hz(rpm)     # ωh [rad/s] and f_m = z n / 60 [Hz] at n rpm
    gp.omega_at(rpm), gp.rpm_at(omega)             # dimensionless ω = ωh/ω0 <-> pinion speed [rpm]
    gp.hz_at(omega)                                # dimensionless frequency -> Hz
    gp.fav_at(torque_Nm), gp.torque_at(fav)        # mean load <-> input torque [N m]
    gp.scales_at(rpm=None, torque_Nm=None, backlash_um=None) -> Nondimensionalisation
    gp.params_at(rpm=None, torque_Nm=None, backlash_um=None) -> GearParams
    gp.physical_of(params, backlash_um=None) -> dict   # the physical quantities of a GearParams
    gp.seconds(tau), gp.dte_um(u)                  # time [s], dynamic transmission error [µm]
    gp.mesh_force_N(u, du, tau, params=None)       # dynamic mesh force [N]
    gp.dynamic_factor(u, du, tau, params=None)     # K_v = max |F_dyn| / F_static
    gp.sampling(h, omega) -> Sampling              # a sample h of scaled time in Hz, against f_m

Unset arguments mean the file's operating point (``operating.speed``, ``operating.torque``,
``mesh.backlash``).  Backlash is the total clearance 2b along the line of action; the model's
length scale is the half backlash b.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from gear_sim.mesh.physical import TABLE_KEYS, mean_stiffness, read_physical_table, table_paths
from gear_sim.mesh.reading import MeshTable
from gear_sim.model import backlash_array
from gear_sim.params import (GearParams, Nondimensionalisation, ParameterError, check_range, equivalent_mass,
                              nondimensionalise)
from gear_sim.units import UnitSpec, read_quantity

#: what each key of a gear file holds: (unit, lower bound, lower bound open, optional)
GEAR_FILE_FIELDS: dict[str, UnitSpec] = {
    "pinion.teeth": UnitSpec("count", 1, False),
    "pinion.base_radius": UnitSpec("m", 0.0, True),
    "pinion.inertia": UnitSpec("kg*m^2", 0.0, True, optional=True),
    "gear.teeth": UnitSpec("count", 1, False, optional=True),
    "gear.base_radius": UnitSpec("m", 0.0, True, optional=True),
    "gear.inertia": UnitSpec("kg*m^2", 0.0, True, optional=True),
    "mesh.equivalent_mass": UnitSpec("kg", 0.0, True, optional=True),
    "mesh.stiffness": UnitSpec("N/m", 0.0, True),
    "mesh.stiffness_variation": UnitSpec("N/m", 0.0, False, ratio=True),
    "mesh.damping": UnitSpec("N*s/m", 0.0, False, ratio=True),
    "mesh.backlash": UnitSpec("m", 0.0, True),
    "mesh.ste_amplitude": UnitSpec("m", 0.0, False),
    "operating.torque": UnitSpec("N*m", None, False),
    "operating.speed": UnitSpec("rpm", 0.0, True),
}
#: fewer samples per mesh period than this cannot resolve the excitation (a warning says so)
MIN_SAMPLES_PER_MESH_PERIOD = 10.0
#: the keys a stiffness or an STE table replaces
REPLACED_BY_TABLE = {"stiffness": ("mesh.stiffness", "mesh.stiffness_variation"), "ste": ("mesh.ste_amplitude",)}
_POSITIVE = ("base_radius_m", "equivalent_mass_kg", "stiffness_N_per_m", "backlash_m", "speed_rpm")
_SECTIONS = ("name", "source", "pinion", "gear", "mesh", "operating")


@dataclass(frozen=True)
class GearPair:
    """A spur gear pair in SI units (the pinion drives); validated on construction.

    teeth : pinion teeth z (mesh frequency f_m = z n / 60 at n rpm of the pinion).
    base_radius_m : pinion base radius [m] (static mesh force T / r_b).
    equivalent_mass_kg : me = Ip Ig / (Ip Rg² + Ig Rp²) or given [kg].
    stiffness_N_per_m, stiffness_variation_N_per_m : k0 and the amplitude k1 [N/m].
    damping_Ns_per_m : mesh damping C [N s/m].
    backlash_m : total backlash 2b [m].  ste_amplitude_m : static transmission error amplitude em [m].
    torque_Nm : input torque [N m].  speed_rpm : pinion speed [rpm].
    teeth_gear, base_radius_gear_m, inertia_pinion_kgm2, inertia_gear_kgm2 : as given (else None).
    name, source : labels (the file's name and its source citation).
    stiffness_table : k(θ) over one mesh cycle in N/m (then k0 is its mean and k1 is 0), or None.
    ste_table : e(θ) over one mesh cycle in m (then em is 0), or None (:mod:`gear_sim.mesh.physical`).
    """

    teeth: int
    base_radius_m: float
    equivalent_mass_kg: float
    stiffness_N_per_m: float
    stiffness_variation_N_per_m: float
    damping_Ns_per_m: float
    backlash_m: float
    ste_amplitude_m: float
    torque_Nm: float
    speed_rpm: float
    teeth_gear: int | None = None
    base_radius_gear_m: float | None = None
    inertia_pinion_kgm2: float | None = None
    inertia_gear_kgm2: float | None = None
    name: str = "gear pair"
    source: str = "<arguments>"
    stiffness_table: MeshTable | None = None
    ste_table: MeshTable | None = None

    def __post_init__(self) -> None:
        for name in _POSITIVE:
            object.__setattr__(self, name, check_range(f"{self.source}: {name}", getattr(self, name), 0.0,
                                                       low_open=True))
        for name in ("stiffness_variation_N_per_m", "damping_Ns_per_m", "ste_amplitude_m"):
            object.__setattr__(self, name, check_range(f"{self.source}: {name}", getattr(self, name), 0.0))
        object.__setattr__(self, "torque_Nm", check_range(f"{self.source}: torque_Nm", self.torque_Nm))
        if int(self.teeth) != self.teeth or self.teeth < 1:
            raise ParameterError(f"{self.source}: teeth must be a whole number >= 1, got {self.teeth!r}")
        if self.stiffness_variation_N_per_m >= self.stiffness_N_per_m:
            raise ParameterError(f"{self.source}: mesh.stiffness_variation must be < mesh.stiffness = "
                                 f"{self.stiffness_N_per_m:g} N/m (the stiffness stays positive), "
                                 f"got {self.stiffness_variation_N_per_m:g} N/m")

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "<mapping>",
                     tables: Mapping[str, Path] | None = None) -> "GearPair":
        """Build from a parsed gear file (sections pinion, gear, mesh, operating); errors name the
        file, the key and the bound.  ``tables``: kind ('stiffness', 'ste') -> a table replacing the
        file's (and the keys it replaces); the file's own table paths are relative to its folder."""
        if not isinstance(data, Mapping):
            raise ParameterError(f"{source}: a gear file holds a mapping of sections {list(_SECTIONS)}")
        unknown = sorted(set(data) - set(_SECTIONS))
        if unknown:
            raise ParameterError(f"{source}: unknown section(s) {unknown}; known: {list(_SECTIONS)}")
        raw: dict[str, Any] = {}
        for section in ("pinion", "gear", "mesh", "operating"):
            body = data.get(section, {}) or {}
            if not isinstance(body, Mapping):
                raise ParameterError(f"{source}: section {section!r} must be a mapping, got {body!r}")
            for key, value in body.items():
                full = f"{section}.{key}"
                if full not in GEAR_FILE_FIELDS and full not in TABLE_KEYS:
                    ok = sorted(k for k in (*GEAR_FILE_FIELDS, *TABLE_KEYS) if k.startswith(section + "."))
                    raise ParameterError(f"{source}: unknown key {full!r}; known in {section}: {ok}")
                raw[full] = value
        paths = table_paths({k.split(".", 1)[1]: raw.pop(k) for k in TABLE_KEYS if k in raw}, Path(source).parent,
                            source)
        for kind, keys in REPLACED_BY_TABLE.items():
            clash = [k for k in keys if k in raw]
            if kind in paths and clash:
                raise ParameterError(f"{source}: give mesh.{kind}_table or {' and '.join(clash)}, not both "
                                     f"(the table {'s mean is k0' if kind == 'stiffness' else 'is the STE'})")
            if tables and kind in tables:
                paths[kind] = Path(tables[kind])
                for k in clash:
                    raw.pop(k)
        replaced = {k for kind in paths for k in REPLACED_BY_TABLE[kind]}
        missing = [k for k, spec in GEAR_FILE_FIELDS.items() if not spec.optional and k not in raw
                   and k not in replaced]
        if missing:
            raise ParameterError(f"{source}: missing {missing}")
        v = {k: read_quantity(f"{source}: {k}", raw[k], spec) for k, spec in GEAR_FILE_FIELDS.items() if k in raw}
        ip, ig, rg = v.get("pinion.inertia"), v.get("gear.inertia"), v.get("gear.base_radius")
        rp = v["pinion.base_radius"]
        if "mesh.equivalent_mass" in v:
            if ip is not None or ig is not None:
                raise ParameterError(f"{source}: give either mesh.equivalent_mass or pinion.inertia and "
                                     "gear.inertia, not both")
            me = v["mesh.equivalent_mass"]
        else:
            need = [k for k, x in (("pinion.inertia", ip), ("gear.inertia", ig), ("gear.base_radius", rg))
                    if x is None]
            if need:
                raise ParameterError(f"{source}: missing {need} (or give mesh.equivalent_mass)")
            me = equivalent_mass(ip, ig, rp, rg)
        k_tab = read_physical_table(paths["stiffness"], "stiffness") if "stiffness" in paths else None
        e_tab = read_physical_table(paths["ste"], "ste") if "ste" in paths else None
        k0 = mean_stiffness(k_tab) if k_tab is not None else v["mesh.stiffness"]
        k1 = 0.0 if k_tab is not None else _absolute(v["mesh.stiffness_variation"], k0)
        c = _absolute(v["mesh.damping"], 2.0 * math.sqrt(k0 * me))
        teeth = v["pinion.teeth"]
        gear_teeth = v.get("gear.teeth")
        name = str(data.get("name", Path(source).stem))
        return cls(teeth=int(teeth), base_radius_m=rp, equivalent_mass_kg=me, stiffness_N_per_m=k0,
                       stiffness_variation_N_per_m=k1, damping_Ns_per_m=c, backlash_m=v["mesh.backlash"],
                       ste_amplitude_m=0.0 if e_tab is not None else v["mesh.ste_amplitude"],
                       torque_Nm=v["operating.torque"],
                       speed_rpm=v["operating.speed"], teeth_gear=None if gear_teeth is None else int(gear_teeth),
                       base_radius_gear_m=rg, inertia_pinion_kgm2=ip, inertia_gear_kgm2=ig, name=name,
                   source=source, stiffness_table=k_tab, ste_table=e_tab)

    # -- scales -------------------------------------------------------------------------------
    @property
    def omega0(self) -> float:
        """Natural frequency ω0 = sqrt(k0/me) [rad/s]; dimensionless time τ = ω0 t."""
        return math.sqrt(self.stiffness_N_per_m / self.equivalent_mass_kg)

    @property
    def natural_frequency_hz(self) -> float:
        """f_n = ω0 / 2π [Hz]."""
        return self.omega0 / (2.0 * math.pi)

    @property
    def resonance_rpm(self) -> float:
        """Pinion speed [rpm] of the primary resonance, f_m = f_n (ω = 1)."""
        return self.rpm_at(1.0)

    def static_force_N(self, torque_Nm: float | None = None) -> float:
        """Static mesh force F = T / r_b,pinion [N] (the mean load Fav)."""
        return self._torque(torque_Nm) / self.base_radius_m

    def omega_h(self, rpm: float | np.ndarray | None = None) -> float | np.ndarray:
        """Mesh frequency ωh = 2π z n / 60 [rad/s] at n rpm."""
        return 2.0 * math.pi * self.mesh_frequency_hz(rpm)

    def mesh_frequency_hz(self, rpm: float | np.ndarray | None = None) -> float | np.ndarray:
        """f_m = z n / 60 [Hz] at n rpm of the pinion (default: the operating speed)."""
        return self.teeth * self._rpm(rpm) / 60.0

    def omega_at(self, rpm: float | np.ndarray | None = None) -> float | np.ndarray:
        """Dimensionless mesh frequency ω = ωh/ω0 at n rpm."""
        return self.omega_h(rpm) / self.omega0

    def rpm_at(self, omega: float | np.ndarray) -> float | np.ndarray:
        """Pinion speed [rpm] at which the dimensionless mesh frequency is ω."""
        return omega * self.omega0 * 60.0 / (2.0 * math.pi * self.teeth)

    def hz_at(self, omega: float | np.ndarray) -> float | np.ndarray:
        """A dimensionless (angular) frequency in Hz: ω ω0 / 2π."""
        return omega * self.omega0 / (2.0 * math.pi)

    def fav_at(self, torque_Nm: float | np.ndarray | None = None, backlash_um: float | None = None):
        """Dimensionless mean load fav = (T / r_b) / (b k0) at the input torque T [N m]."""
        return (self._torque(torque_Nm) / self.base_radius_m) / (self._b(backlash_um) * self.stiffness_N_per_m)

    def torque_at(self, fav: float | np.ndarray, backlash_um: float | None = None):
        """Input torque [N m] of the dimensionless mean load fav."""
        return fav * self._b(backlash_um) * self.stiffness_N_per_m * self.base_radius_m

    def scales_at(self, rpm: float | None = None, torque_Nm: float | None = None,
                  backlash_um: float | None = None) -> Nondimensionalisation:
        """The dimensionless set and the scales at an operating point (default: the file's)."""
        return nondimensionalise(me=self.equivalent_mass_kg, k0=self.stiffness_N_per_m,
                                 k1=self.stiffness_variation_N_per_m, C=self.damping_Ns_per_m,
                                 b=self._b(backlash_um), em=self.ste_amplitude_m,
                                 force=self.static_force_N(torque_Nm), omega_h=float(self.omega_h(rpm)))

    def params_at(self, rpm: float | None = None, torque_Nm: float | None = None,
                  backlash_um: float | None = None) -> GearParams:
        """The dimensionless :class:`GearParams` at an operating point (default: the file's)."""
        return self.scales_at(rpm, torque_Nm, backlash_um).params

    def physical_of(self, params: GearParams, backlash_um: float | None = None) -> dict[str, float]:
        """The physical quantities of ``params`` at this pair's mass, stiffness and backlash:
        speed_rpm, torque_Nm, stiffness_variation_N_per_m, damping_Ns_per_m, ste_amplitude_m (the
        inverse of :meth:`params_at`)."""
        b, k0 = self._b(backlash_um), self.stiffness_N_per_m
        return dict(speed_rpm=self.rpm_at(params.omega), torque_Nm=self.torque_at(params.fav, backlash_um),
                    stiffness_variation_N_per_m=params.k1 * k0,
                    damping_Ns_per_m=params.xi * 2.0 * self.equivalent_mass_kg * self.omega0,
                    ste_amplitude_m=params.fe * b)

    # -- results back -------------------------------------------------------------------------
    def seconds(self, tau: float | np.ndarray) -> float | np.ndarray:
        """Dimensionless time τ in seconds: τ / ω0."""
        return tau / self.omega0

    def dte_um(self, u: float | np.ndarray, backlash_um: float | None = None) -> float | np.ndarray:
        """Dynamic transmission error b u [µm] of the dimensionless displacement u."""
        return u * self._b(backlash_um) * 1e6

    def mesh_force_N(self, u, du, tau, params: GearParams | None = None, backlash_um: float | None = None,
                     kappa=None):
        """Dynamic mesh force k(t) f(x) + C x' [N] = b k0 :func:`mesh_force`, any shape (``kappa``: a table's
        k(θ)/k0 at the samples)."""
        p = params if params is not None else self.params_at(backlash_um=backlash_um)
        return self._b(backlash_um) * self.stiffness_N_per_m * mesh_force(u, du, tau, p, kappa)

    def dynamic_factor(self, u, du, tau, params: GearParams | None = None,
                       backlash_um: float | None = None, kappa=None) -> float:
        """K_v = max |F_dyn| / F_static over the samples, F_static = fav b k0 (= T / r_b)."""
        p = params if params is not None else self.params_at(backlash_um=backlash_um)
        static = p.fav * self._b(backlash_um) * self.stiffness_N_per_m
        if static == 0.0:
            raise ParameterError("dynamic_factor: the static mesh force is 0 (torque = 0 N m)")
        return float(np.max(np.abs(self.mesh_force_N(u, du, tau, p, backlash_um, kappa))) / abs(static))

    def sampling(self, h: float, omega: float | None = None) -> "Sampling":
        """What a sample h of scaled time is for this pair at the mesh frequency ω (default: the
        operating speed's): f_s = ω0 / h against f_m and its harmonics."""
        omega = float(self.omega_at()) if omega is None else float(omega)
        h = check_range("h", h, 0.0, low_open=True)
        fs, fm = self.omega0 / h, float(self.hz_at(omega))
        return Sampling(h, omega, fs, fm, float(self.rpm_at(omega)), tuple(fs / (k * fm) for k in (1, 2, 3)))

    def describe(self) -> dict[str, Any]:
        """The pair's quantities and derived scales (for JSON next to results)."""
        nd = self.scales_at()
        return dict(name=self.name, source=self.source, teeth=self.teeth, speed_rpm=self.speed_rpm,
                    torque_Nm=self.torque_Nm, backlash_um=self.backlash_m * 1e6,
                    equivalent_mass_kg=self.equivalent_mass_kg, stiffness_N_per_m=self.stiffness_N_per_m,
                    omega0_rad_s=self.omega0, natural_frequency_hz=self.natural_frequency_hz,
                    mesh_frequency_hz=self.mesh_frequency_hz(), resonance_rpm=self.resonance_rpm,
                    static_force_N=self.static_force_N(), params=nd.params.to_dict(),
                    stiffness_table=self.stiffness_table.path if self.stiffness_table else None,
                    ste_table=self.ste_table.path if self.ste_table else None)

    # -- defaults -----------------------------------------------------------------------------
    def _rpm(self, rpm):
        return self.speed_rpm if rpm is None else rpm

    def _torque(self, torque_Nm):
        return self.torque_Nm if torque_Nm is None else torque_Nm

    def _b(self, backlash_um: float | None) -> float:
        """Half backlash b [m]."""
        if backlash_um is None:
            return self.backlash_m / 2.0
        if not (backlash_um > 0 and math.isfinite(backlash_um)):
            raise ParameterError(f"backlash must be > 0 µm, got {backlash_um:g}")
        return backlash_um * 1e-6 / 2.0


@dataclass(frozen=True)
class Sampling:
    """A controller's sample in physical time (docs/units.md, "Sampling in physical time").

    h : the sample of scaled time; omega : the dimensionless mesh frequency.
    sample_rate_hz : f_s = ω0 / h [Hz]; mesh_frequency_hz : f_m [Hz]; speed_rpm : the pinion speed.
    ratios : f_s / (k f_m) for k = 1, 2, 3 (samples per period of the k-th mesh harmonic).
    """

    h: float
    omega: float
    sample_rate_hz: float
    mesh_frequency_hz: float
    speed_rpm: float
    ratios: tuple[float, float, float]

    @property
    def resolves(self) -> bool:
        """At least :data:`MIN_SAMPLES_PER_MESH_PERIOD` samples per mesh period."""
        return self.ratios[0] >= MIN_SAMPLES_PER_MESH_PERIOD

    def text(self) -> str:
        """One line: the sample rate, the mesh frequency and the ratios."""
        harm = ", ".join(f"f_s/{k}f_m = {r:.4g}" for k, r in zip((1, 2, 3), self.ratios))
        return (f"h = {self.h:g} at omega = {self.omega:g} ({self.speed_rpm:.6g} rpm): sample rate "
                f"{self.sample_rate_hz:.6g} Hz = {self.ratios[0]:.4g} samples per mesh period "
                f"(f_m = {self.mesh_frequency_hz:.6g} Hz; {harm})")

    def warning(self) -> str | None:
        """The warning of a rate that cannot resolve the excitation, else None."""
        if self.resolves:
            return None
        nyquist = " (below the Nyquist rate 2 f_m: the mesh excitation aliases)" if self.ratios[0] < 2 else ""
        return (f"the sample rate {self.sample_rate_hz:.6g} Hz gives {self.ratios[0]:.3g} samples per mesh period "
                f"of {self.mesh_frequency_hz:.6g} Hz, fewer than {MIN_SAMPLES_PER_MESH_PERIOD:g}{nyquist}: "
                f"it cannot resolve the excitation; use h <= {2 * math.pi / (self.omega * MIN_SAMPLES_PER_MESH_PERIOD):.3g}")


def mesh_force(u, du, tau, params: GearParams, kappa=None) -> np.ndarray:
    """The dimensionless dynamic mesh force κ f(u) + 2ξ u' (elastic and damping, in units of b k0), any
    shape: what the speed sweeps' dynamic factor takes the maximum of.  κ = 1 + k1 cos ωτ, or ``kappa``
    (a mesh table's k(θ)/k0 at the samples)."""
    u, du, tau = (np.asarray(a, dtype=np.float64) for a in (u, du, tau))
    k = 1.0 + params.k1 * np.cos(params.omega * tau) if kappa is None else np.asarray(kappa, dtype=np.float64)
    return k * backlash_array(u) + 2.0 * params.xi * du


def _absolute(value: tuple[float, bool], scale: float) -> float:
    """A (value, is_ratio) pair as an absolute quantity: ratio * scale or the value itself."""
    x, is_ratio = value
    return x * scale if is_ratio else x


def load_gear_pair(path: str | Path, tables: Mapping[str, Path] | None = None) -> GearPair:
    """Read a gear file (YAML: .yaml/.yml, TOML: .toml); ParameterError naming the file and the key.
    ``tables``: kind -> a mesh table replacing the file's (:meth:`GearPair.from_mapping`)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ParameterError(f"--gear {str(p)!r}: cannot read: {exc.strerror}") from None
    try:
        if p.suffix.lower() == ".toml":
            try:
                import tomllib
            except ImportError:  # Python 3.10
                import tomli as tomllib
            data = tomllib.loads(text)
        else:
            import yaml
            data = yaml.safe_load(text)
    except Exception as exc:  # the parsers' own errors, with line numbers
        raise ParameterError(f"{p}: not valid {'TOML' if p.suffix.lower() == '.toml' else 'YAML'}: {exc}") from None
    return GearPair.from_mapping(data or {}, source=str(p), tables=tables)

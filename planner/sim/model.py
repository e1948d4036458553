"""Load a generated model (generated/<model>/) and handle its parameters.

planner never imports sympy: everything here comes from model.json and the
serialized CasADi functions that modelgen emitted.
"""
from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

GENERATED = Path(__file__).resolve().parents[2] / "generated"


class ModelError(ValueError):
    """A problem with a model or its parameters; the message is one line."""


def available_models():
    return sorted(p.name for p in GENERATED.iterdir() if (p / "model.json").exists()) if GENERATED.exists() else []


_ANGLE_RE = re.compile(r"^\s*([-+0-9.eE]+)\s*deg\s*$")


def parse_value(name: str, text, allow_inf: bool = False) -> float:
    """'0.3' -> 0.3, '30deg' -> 0.5236 (radians); NaN and inf are rejected (+inf allowed with
    allow_inf: a parameter whose range includes it, e.g. a friction coefficient "[0, inf]")."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        v = float(text)
    else:
        m = _ANGLE_RE.match(str(text))
        try:
            v = math.radians(float(m.group(1))) if m else float(str(text).strip())
        except ValueError:
            raise ModelError(f"--set {name}: '{text}' is not a number (SI units; angles also as 30deg)") from None
    if not math.isfinite(v) and not (allow_inf and v == math.inf):
        raise ModelError(f"--set {name}: value must be finite, got {text}")
    return v


def in_range(value: float, rng: dict) -> bool:
    """Whether value lies in a model.json parameter range ({low, high, low_closed, high_closed})."""
    lo, hi = rng.get("low"), rng.get("high")
    if value == math.inf and not rng.get("infinite"):
        return False
    if lo is not None and (value < lo or (value == lo and not rng.get("low_closed"))):
        return False
    if hi is not None and (value > hi or (value == hi and not rng.get("high_closed"))):
        return False
    return True


def _admits_inf(param_desc: dict) -> bool:
    """Whether a parameter's spec range admits +inf (mu_wall's "[0, inf]": the no-slip pin)."""
    return bool((param_desc.get("range") or {}).get("infinite"))


@dataclass
class Model:
    name: str
    desc: dict
    functions: dict
    path: Path
    params: np.ndarray = field(default=None)
    # the fixed-step flow takes step_refinement times more steps per time scale (planner.sim.accuracy)
    step_refinement: int = 1

    # -- parameters -------------------------------------------------------------
    @property
    def param_names(self):
        return [p["name"] for p in self.desc["parameters"]]

    @property
    def group_names(self):
        return [g["name"] for g in self.desc["groups"]]

    def default_params(self):
        return np.array([p["default"] for p in self.desc["parameters"]], dtype=float)

    def param_index(self, name):
        return self.param_names.index(name)

    def groups(self, p=None):
        p = self.params if p is None else p
        return np.asarray(self.functions["params_to_groups"](p)).ravel()

    def with_params(self, settings: dict | None = None, base=None):
        """Parameter vector with settings applied: names of parameters or of groups.

        A group is set by changing the parameter it replaces (its 'solves'),
        keeping the other groups and the base parameters fixed.
        """
        p = (self.default_params() if base is None else np.array(base, dtype=float)).copy()
        settings = dict(settings or {})
        valid = self.param_names + [g for g in self.group_names if g not in self.param_names]
        for name in settings:
            if name not in self.param_names and name not in self.group_names:
                raise ModelError(f"unknown parameter '{name}' for model {self.name} (valid: {', '.join(valid)})")
        infinite = self.infinite_params()
        for name, val in settings.items():
            if name in self.param_names:
                p[self.param_index(name)] = parse_value(name, val, allow_inf=name in infinite)
        group_set = {n: v for n, v in settings.items() if n in self.group_names and n not in self.param_names}
        if group_set:
            g = self.groups(p)
            for name, val in group_set.items():
                g[self.group_names.index(name)] = parse_value(name, val, allow_inf=name in infinite)
            p = np.asarray(self.functions["groups_to_params"](g, p)).ravel()
        if not all(math.isfinite(v) or (v == math.inf and n in infinite) for n, v in zip(self.param_names, p)):
            bad = [n for n, v in zip(self.param_names, p) if not math.isfinite(v)]
            raise ModelError(f"parameters {', '.join(bad)} of model {self.name} are not finite")
        self.check_ranges(p, via={pname: g for g in group_set for pname in
                                  [gd["solves"] for gd in self.desc["groups"] if gd["name"] == g]})
        return p

    def infinite_params(self):
        """Names of the parameters (and of the groups equal to them) whose range admits +inf."""
        names = {pd["name"] for pd in self.desc["parameters"] if _admits_inf(pd)}
        return names | {gd["name"] for gd in self.desc["groups"] if gd.get("solves") in names
                        and gd.get("expr") == gd.get("solves")}

    def params_valid(self, p) -> bool:
        """Every parameter finite, or +inf where its range admits it (as the C engine checks)."""
        inf_ok = [_admits_inf(pd) for pd in self.desc["parameters"]]
        return all(math.isfinite(v) or (v == math.inf and ok) for v, ok in zip(np.asarray(p, float), inf_ok))

    def check_ranges(self, p, via=None):
        """Refuse a parameter vector outside the spec's admissible ranges (one line naming
        the parameter, its value and its range; `via`: parameter -> the group that set it)."""
        via = via or {}
        for pd, v in zip(self.desc["parameters"], np.asarray(p, dtype=float)):
            rng = pd.get("range")
            if rng and not in_range(float(v), rng):
                how = f" (set through group {via[pd['name']]})" if pd["name"] in via else ""
                raise ModelError(f"parameter {pd['name']} = {v:.6g}{how} is outside its admissible range "
                                 f"{rng['text']} [{pd['unit']}] of model {self.name} ({pd['description']})")

    def family(self, guard):
        """The spec guard a guard copies into a derived contact mode (modelgen.friction), else itself:
        sections and stops count every member of a family."""
        gd = self.desc["guards"].get(guard)
        return (gd.get("family") or guard) if gd is not None else guard

    def fires_at_entry(self, guard, x, p):
        """Whether guard (at_entry "fire") fires as its phase begins at x: past zero and enabled."""
        gd = self.desc["guards"][guard]
        if gd.get("at_entry") != "fire" or gd["direction"] * float(self.f(f"guard_{guard}")(x, p)) < 0:
            return False
        en = self.functions.get(f"guard_{guard}_enabled")
        return en is None or bool(np.all(np.asarray(en(x, p)) > 0))

    def never_enabled(self, guard, p):
        """Whether guard cannot fire anywhere at parameters p: one of its enabling conditions does not
        depend on the state (a reading such as touch_check, or 1/mu at mu = inf) and fails at p."""
        en = self.functions.get(f"guard_{guard}_enabled")
        if en is None:
            return False
        rows = set(en.sparsity_jac(0, 0).get_triplet()[0])   # conditions with a state derivative
        vals = np.asarray(en(np.zeros(en.size1_in(0)), p)).ravel()
        free = [i for i in range(len(vals)) if i not in rows]
        return any(not vals[i] > 0 for i in free)

    def f(self, name):
        try:
            return self.functions[name]
        except KeyError:
            raise ModelError(f"model {self.name} has no function '{name}'") from None

    def phase_state(self, phase):
        return self.desc["phases"][phase]["state"]


MODELS_ENV = "CLIMB_MODELS"     # an os.pathsep-separated list of folders of derived models


def model_search_path(models=None) -> list:
    """Where a model name is looked for, in order: the --models folders (`models`: one folder or
    a list), the CLIMB_MODELS folders, then the built-in generated/."""
    if models is None:
        dirs = []
    elif isinstance(models, (str, os.PathLike)):
        dirs = [models]
    else:
        dirs = list(models)
    dirs += [d for d in os.environ.get(MODELS_ENV, "").split(os.pathsep) if d]
    return [Path(d) for d in dirs] + [GENERATED]


def _looks_like_path(name: str) -> bool:
    seps = [os.sep] + ([os.altsep] if os.altsep else [])
    return any(c in name for c in seps) or name.startswith(".") or name.endswith(".toml")


def resolve_model(name, models=None) -> Path:
    """The folder of a derived model (the one with its model.json).

    `name` is a built-in model name, a name found in one of the `models` folders or the
    CLIMB_MODELS folders (where `climb derive SPEC --out DIR` put it: DIR/<name>/), or a path to
    the model's folder, relative or absolute. A name is looked for in model_search_path(models)
    in order, then as a folder of the working directory. The error says where it looked."""
    text = str(name)
    if not text.strip():
        raise ModelError("no model given (a built-in name, a name in --models DIR, or a path)")
    if text.endswith(".toml"):
        raise ModelError(f"{text} is a spec file: derive it first (climb derive {text} --out DIR), "
                         "then give the model as DIR/<name> or with --models DIR")
    if isinstance(name, os.PathLike) or _looks_like_path(text):
        path = Path(text).expanduser()
        if (path / "model.json").is_file():
            return path.resolve()
        why = "no such folder" if not path.exists() else "no model.json there"
        raise ModelError(f"no model at {text} ({why}; climb derive SPEC --out DIR writes DIR/<name>/)")
    searched = model_search_path(models)
    for d in searched:
        if (d / text / "model.json").is_file():
            return (d / text).resolve()
    if (Path(text) / "model.json").is_file():
        return Path(text).resolve()
    user = [str(d) for d in searched if d != GENERATED]
    where = (f"in {', '.join(user)} (--models, {MODELS_ENV}), " if user else "") + f"in the built-in models {GENERATED}"
    raise ModelError(f"unknown model '{text}': looked for {text}/model.json {where} and in the working directory "
                     f"(built-in: {', '.join(available_models()) or 'none; run climb derive --all'}; "
                     f"a derived model: --models DIR, {MODELS_ENV} or its folder's path)")


@lru_cache(maxsize=None)
def _load(path: str):
    path = Path(path)
    desc = json.loads((path / "model.json").read_text())
    order = json.loads((path / "manifest.json").read_text())["function_order"]
    des = ca.FileDeserializer(str(path / "functions.casadi"))
    funcs = {}
    for key in order:
        funcs[key] = des.unpack()
    return desc, funcs, path


def model_reference(model: Model):
    """(name, root) with which load_model(name, root=root) loads `model` again (in a worker
    process): (its name, None) for a built-in model, else its folder's name and parent."""
    if model.path.parent == GENERATED.resolve():
        return model.name, None
    return model.path.name, str(model.path.parent)


def load_model(name, root=None, models=None) -> Model:
    """A derived model: `name` as resolve_model reads it (a built-in name, a name in the `models`
    folders or CLIMB_MODELS, or a path); with `root`, the model root/name (where
    `climb derive SPEC --out ROOT` wrote it). Its name is the spec's (model.json), which the
    compiled engine's symbols carry, whatever the folder is called."""
    if root is not None:
        path = Path(root) / str(name)
        if not (path / "model.json").is_file():
            raise ModelError(f"unknown model '{name}': no {path / 'model.json'}")
        path = path.resolve()
    else:
        path = resolve_model(name, models)
    desc, funcs, path = _load(str(path))
    m = Model(desc.get("name", path.name), desc, funcs, path)
    m.params = m.default_params()
    return m


# -- parameters and values given as text (the command line's --set, --range, --guess, --section) --------
def parse_settings(items) -> dict:
    """['NAME=VALUE', ...] (repeated --set) -> {NAME: 'VALUE'}; the values are parsed by with_params."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ModelError(f"--set expects NAME=VALUE, got '{item}'")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def parse_interval(text: str, what: str, step: bool = False) -> list:
    """'A:B' (or 'A:B:STEP' with step) -> [A, B(, STEP)] in SI, angles also as 30deg; the ends
    finite and different, STEP positive. `what` names the option in the messages."""
    parts = text.split(":")
    if step and len(parts) != 3:
        raise ModelError(f"{what} expects A:B:STEP, got '{text}'")
    try:
        vals = [parse_value(what, v) for v in parts]
    except ModelError as exc:
        if "finite" in str(exc):
            raise ModelError(f"{what}: the ends must be finite and different, got '{text}'") from None
        raise ModelError(f"{what} expects A:B{':STEP' if step else ''} with numbers (angles also as 30deg), "
                         f"got '{text}'") from None
    if len(vals) != (3 if step else 2):
        raise ModelError(f"{what} expects A:B{':STEP' if step else ''}, got '{text}'")
    if vals[0] == vals[1]:
        raise ModelError(f"{what}: the ends must be finite and different, got '{text}'")
    if step and not vals[2] > 0:
        raise ModelError(f"{what}: STEP must be positive, got '{text}'")
    return vals


def parse_guesses(items):
    """['V1,V2,...', ...] (repeated --guess; commas or spaces) -> [[V1, V2, ...], ...], or None."""
    out = []
    for g in items or []:
        try:
            out.append([float(v) for v in g.replace(",", " ").split()])
        except ValueError:
            raise ModelError(f"--guess expects numbers separated by commas, got '{g}'") from None
    return out or None


def split_controls(model: Model, settings: dict):
    """NAME_L / NAME_R settings become alternating per-leap controls (odd jumps L, even R):
    (the other settings, [left, right] or None)."""
    base, left, right = {}, {}, {}
    for k, v in settings.items():
        if k not in model.param_names and k not in model.group_names and k[-2:] in ("_L", "_R") \
                and (k[:-2] in model.param_names or k[:-2] in model.group_names):
            (left if k.endswith("_L") else right)[k[:-2]] = v
        else:
            base[k] = v
    if not left and not right:
        return base, None
    return base, [left, right]


def model_with_settings(name: str, settings: dict, models=None):
    """(model, parameter vector, per-leap controls or None) of a named model with settings
    applied; the controls are checked here too, for a clear error before any run. `models`:
    further folders of derived models (resolve_model)."""
    m = load_model(name, models=models)
    base, controls = split_controls(m, settings)
    p = m.with_params(base)
    for c in controls or ():
        m.with_params(c, base=p)
    return m, p, controls


def param_value(model: Model, p, name: str) -> float:
    """The value of a parameter or nondimensional group at parameter vector p."""
    if name in model.param_names:
        return float(p[model.param_index(name)])
    if name in model.group_names:
        return float(model.groups(p)[model.group_names.index(name)])
    valid = model.param_names + [g for g in model.group_names if g not in model.param_names]
    raise ModelError(f"unknown parameter '{name}' for model {model.name} (valid: {', '.join(valid)})")


def section_name(model: Model, name: str | None = None, p=None, varies=()) -> str:
    """`name` if the model has that Poincare section, else (name None) its first section, or that
    section's sliding sibling (model.json sliding_section: release -> release_sliding) where a
    friction coefficient is finite in p or is varied (`varies`): a release may then slide."""
    secs = list(model.desc.get("section_order") or model.desc["sections"])
    if not secs:
        raise ModelError(f"model {model.name} has no Poincare section")
    if name:
        if name not in secs:
            raise ModelError(f"model {model.name} has no section '{name}' (valid: {', '.join(secs)})")
        return name
    sliding = model.desc["sections"][secs[0]].get("sliding_section")
    fric = model.desc.get("friction_parameters", ())
    if sliding and (any(v in fric for v in varies) or
                    (p is not None and any(math.isfinite(param_value(model, p, f)) for f in fric))):
        return sliding
    return secs[0]

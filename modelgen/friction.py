"""Coulomb friction as derived contact modes (issue 16; thesis Sec 7.1.1).

A pin contact that declares `friction = "mu_wall"` gets, in every phase where it is active,
the three modes of a unilateral contact with Coulomb friction:

- stick: the spec's own phase (both constraints, the thesis's no-slip pin);
- slip in +t and in -t: the derived phases `<phase>_slip_pos` / `<phase>_slip_neg`, the normal
  constraint only and the tangential force on the cone's edge against the sliding
  (lambda_t = -s mu lambda_n; the wall's force on the robot is -lambda, lambda_n < 0 pushes),
  t = (-n_y, n_x) the contact's tangent;
- free: the phase the spec's release guard goes to.

The transitions are derived guards whose enabling conditions are the complementarity
conditions at the instant (Pfeiffer-Glocker): stick -> slip where |lambda_t| reaches mu |lambda_n|
on the side the sticking force needs; slip -> stick where the tangential velocity v_t returns to
zero and the sticking forces there lie inside the cone, else the slip reverses, and where neither
is consistent (Painleve) the run ends with `no_consistent_contact_mode`; every mode keeps the
spec's release (lambda_n reaching zero). An impact into a frictional contact sticks when the
sticking impulse lies in the cone, else it slides with the impulse on the cone's edge
(`sliding` resets); a sticking impulse that would pull ends the run (`impact_impulse_pulls`).

Nothing here depends on the value of mu: mu = inf disables every slip guard (1/mu = 0 is their
enabling condition) and leaves the thesis's model exactly.
"""
from __future__ import annotations

import copy

import sympy as sp

from . import impact_law as law
from .spec import Group, Guard, Parameter, Phase, Reset, SpecError, parse_range

SIDES = {1: "pos", -1: "neg"}
BOUNCES = "_bounces_"       # in the names of the bounce copies of an impact guard
# Painleve's readings (parameter `painleve`): what a sticking contact does where rigid Coulomb
# contact has two consistent continuations (docs/friction.md)
PAINLEVE = "painleve"
READINGS = {0: "stop: the run ends with painleve_paradox where the sticking force reaches the cone and "
               "sliding has a non-positive normal compliance",
            1: "keep contact: stick until the force reaches the cone, then leave the wall (flight is the only "
               "consistent continuation there)",
            2: "leave: leave the wall as soon as flight is consistent (the free normal acceleration points away)"}
READINGS_TEXT = ("Painleve reading of a frictional contact: 0 stop with painleve_paradox, 1 keep contact until the "
                 "cone then leave, 2 leave as soon as flight is consistent (finite mu_wall only)")
# at_entry of the slip-stop guards: a slip entered from stick starts at v_t = 0 (to rounding), so
# they arm only once v_t has left zero on the sliding side
LEAVE_FIRST = "leave_first"
OUTCOMES = {
    "no_consistent_contact_mode": "no contact mode is consistent when the slip stops (Painleve: the "
                                  "sticking force lies outside the cone on the sliding side, or pulls)",
    "impact_impulse_pulls": "the sticking impulse of an impact would pull the robot into the wall",
    "painleve_paradox": "the contact force reaches the friction cone where the slip mode's normal compliance "
                        "n^T A M^-1 A^T (n - s mu t) is not positive (Painleve: the rigid Coulomb model has no "
                        "unique continuation)",
}


def S(name):
    return sp.Symbol(name, real=True)


def slip_phase_name(phase, side):
    return f"{phase}_slip_{SIDES[side]}"


def contact_symbols(c):
    """The symbols a frictional contact's derived guards use (bound by modelgen.functions)."""
    return {"lambda_n": S(f"lambda_{c}_n"), "lambda_t": S(f"lambda_{c}_t"),
            "stick_n": S(f"lambda_{c}_stick_n"), "stick_t": S(f"lambda_{c}_stick_t"),
            "v_t": S(f"v_{c}_t"), "W_pos": S(f"delassus_{c}_pos"), "W_neg": S(f"delassus_{c}_neg"), "rev_n": S(f"lambda_{c}_reverse_n"), "rev_a_t": S(f"a_{c}_reverse_t")}


def impulse_symbols(reset):
    return S(f"impulse_{reset}_n"), S(f"impulse_{reset}_t")


def impact_symbols(reset):
    """G = A M^-1 A^T in the impact's (n, t) frame and the approach velocity (bound by modelgen.functions)."""
    return tuple(S(f"impact_{reset}_{k}") for k in ("G_nn", "G_nt", "G_tt", "v_n", "v_t"))


def impact_copies(spec, gname, gd, rs, new_resets):
    """The guard copies of an impact into a frictional contact, one per outcome of the impulse process
    (modelgen.impact_law): the spec's guard sticks (the no-slip impulse: the slip stopped during the
    compression and stuck), `<guard>_slip_<s>` slides through, `<guard>_slip_<s>_reverses` stops and
    reverses (Routh), `<guard>_pulls` is the outcome at mu = inf where sticking would pull; with a
    restitution coefficient e > 0 and an approach speed above the bounce threshold the impact bounces,
    `<guard>_bounces_<branch>[_<s>]`, back into the guard's own phase (Poisson's law)."""
    cm = spec.contacts[rs.contact]
    im = 1 / cm.friction
    a, b, c, vn, vt = impact_symbols(rs.name)
    sgn = sp.sign(vt)
    base = list(gd.enabled)
    plastic, bounce = [], None
    if cm.restitution is not None:
        e, vmin = cm.restitution, cm.bounce_threshold if cm.bounce_threshold is not None else 0
        # bounce only above the threshold (ODE's bounce_vel: the approach speed), else plastic
        plastic, bounce = [sp.Max(sp.Rational(1, 2) - sp.sign(e), vn + vmin)], [e, -vn - vmin]
    out = {}
    desc = gd.description or gname

    def copy_of(name, next_phase, reset, enabled, text, outcome=None):
        g2 = copy.copy(gd)
        g2.name, g2.next, g2.reset, g2.outcome, g2.family = name, next_phase, reset, outcome, gd.family or gname
        g2.enabled, g2.description = base + enabled, text
        out[name] = g2

    def process_reset(branch, s, e):
        tag = f"{branch}_{SIDES[s]}" if s else branch
        rname = f"{rs.name}_{tag}" + ("_bounce" if e != 0 else "")
        r2 = copy.copy(rs)
        r2.name, r2.sliding, r2.process, r2.base = rname, 0, (branch, s, e), rs.name
        new_resets[rname] = r2
        return rname

    gd.enabled = base + plastic + law.conditions("stick_c", a, b, c, vn, vt, im, 0, sgn)
    gd.description = f"{desc}: the tip sticks (the slip, if any, stops during the compression)"
    for s in (1, -1):
        side = SIDES[s]
        rname = f"{rs.name}_slip_{side}"
        r2 = copy.copy(rs)
        r2.name, r2.sliding, r2.base = rname, s, rs.name
        new_resets[rname] = r2
        copy_of(f"{gname}_slip_{side}", slip_phase_name(gd.next, s), rname,
                plastic + law.conditions("slide", a, b, c, vn, vt, im, 0, s),
                f"{desc}: the tip slides along {'+' if s > 0 else '-'}t throughout the impact")
        copy_of(f"{gname}_slip_{side}_reverses", slip_phase_name(gd.next, -s), process_reset("reverse_c", s, 0),
                plastic + law.conditions("reverse_c", a, b, c, vn, vt, im, 0, s),
                f"{desc}: the slip along {'+' if s > 0 else '-'}t stops during the impact and reverses (Routh)")
    d0 = law.parts(a, b, c, vn, vt, im, 0, sgn)[3]
    copy_of(f"{gname}_pulls", None, None, plastic + [d0, sp.Rational(1, 2) - sp.sign(im)],
            OUTCOMES["impact_impulse_pulls"], "impact_impulse_pulls")
    if bounce is not None:
        e = cm.restitution
        for branch in law.BRANCHES:
            for s in ((None,) if branch.startswith("stick") else (1, -1)):
                side = sgn if s is None else s
                tag = branch if s is None else f"{branch}_{SIDES[s]}"
                copy_of(f"{gname}_bounces_{tag}", gd.phase, process_reset(branch, s or 0, e),
                        bounce + law.conditions(branch, a, b, c, vn, vt, im, e, side),
                        f"{desc}: the tip bounces (Poisson, e = {e}; impulse process {tag.replace('_', ' ')})")
    return out


def frictional_contact(spec, phase):
    """The frictional contact of a spec phase, or None (one per phase)."""
    # a massless leg's foot slides in body coordinates (modelgen.massless_slip)
    names = [c for c in spec.phases[phase].contacts if spec.contacts[c].friction is not None
             and spec.contacts[c].kind == "pin"]
    if len(names) > 1:
        raise SpecError(f"{spec.path.name}: phases.{phase}: at most one contact with friction per phase "
                        f"(has {', '.join(names)})")
    return names[0] if names else None


def release_guard(spec, phase, c):
    """The spec's release of contact c from phase: to a phase without c, identity reset (or None)."""
    for gd in spec.guards.values():
        if gd.phase == phase and gd.outcome is None and c not in spec.phases[gd.next].contacts and \
                spec.resets[gd.reset].kind == "identity":
            return gd
    return None


def free_normal_acceleration(k, inv_mu):
    """The contact point's normal acceleration without contact force (> 0: away from the wall), from the
    sticking forces: 0 = a_free_n - (G_nn lambda_n + G_nt lambda_t), G = A M^-1 A^T, with G_nn and
    mu G_nt read off the two slip compliances W_s = G_nn - s mu G_nt (finite mu only)."""
    g_nn = (k["W_pos"] + k["W_neg"]) / 2
    mu_g_nt = (k["W_neg"] - k["W_pos"]) / 2
    return g_nn * k["lambda_n"] + mu_g_nt * k["lambda_t"] * inv_mu


def painleve_parameter(spec, contact_name):
    """The reading parameter a spec with friction gets (READINGS; appended to its parameters)."""
    if not any(pp.name == PAINLEVE for pp in spec.parameters):
        mu_param = next((pp for pp in spec.parameters if pp.name == str(spec.contacts[contact_name].friction)), None)
        spec.parameters.append(Parameter(PAINLEVE, "1", mu_param.dim if mu_param else (), 0.0, READINGS_TEXT, "",
                                     parse_range("[0, 2]")))
        if spec.groups:     # a pure number is its own nondimensional group
            spec.groups.append(Group(PAINLEVE, S(PAINLEVE), PAINLEVE, "Painleve reading of the frictional contact"))
    return S(PAINLEVE)


def expand_friction(spec):
    """The spec with the derived slip modes and transitions of its frictional contacts."""
    stick_phases = {ph: c for ph in spec.phases if (c := frictional_contact(spec, ph))}
    if not stick_phases:
        return spec
    reading = painleve_parameter(spec, next(iter(stick_phases.values())))
    spec.resets.setdefault("identity", Reset("identity", "identity"))
    new_phases, new_guards, new_resets = {}, {}, {}
    for ph, c in stick_phases.items():
        mu = spec.contacts[c].friction
        k = contact_symbols(c)
        inv_mu = 1 / mu
        release = release_guard(spec, ph, c)
        for s in (1, -1):
            name = slip_phase_name(ph, s)
            new = copy.copy(spec.phases[ph])
            new.name, new.sliding, new.mode_of = name, {c: s}, ph
            new.description = f"{ph}, contact {c} sliding along {'+' if s > 0 else '-'}t (Coulomb, mu = {mu})"
            new_phases[name] = new
            # stick -> slip on side s: s lambda_t reaches mu |lambda_n| (lambda_n < 0 in contact);
            # a stick mode entered with its force already outside the cone slides at once
            new_guards[f"{name}_begins"] = Guard(
                f"{name}_begins", ph, s * k["lambda_t"] * inv_mu + k["lambda_n"], 1, name, "identity", None,
                f"the sticking force of {c} reaches the friction cone's edge: slip along {'+' if s > 0 else '-'}t",
                "fire", [inv_mu, k["W_" + SIDES[s]]])
            # where that compliance is not positive the reading decides (module doc, READINGS)
            new_guards[f"{name}_painleve"] = Guard(
                f"{name}_painleve", ph, s * k["lambda_t"] * inv_mu + k["lambda_n"], 1, None, None, "painleve_paradox",
                OUTCOMES["painleve_paradox"], "fire", [inv_mu, -k["W_" + SIDES[s]], 0.5 - reading])
            if release is not None:
                new_guards[f"{name}_painleve_leaves"] = Guard(
                    f"{name}_painleve_leaves", ph, s * k["lambda_t"] * inv_mu + k["lambda_n"], 1, release.next,
                    release.reset, None, f"the sticking force of {c} reaches the friction cone's edge where sliding "
                    "has a non-positive normal compliance: the tip leaves the wall (Painleve reading 1 or 2; flight is "
                    "the only consistent continuation there)", "fire", [inv_mu, -k["W_" + SIDES[s]], reading - 0.5],
                    release.family or release.name)
        if release is not None:
            # reading 2: leave as soon as flight is consistent, i.e. the normal acceleration the tip would
            # have without contact force points away from the wall (possible while sticking only above
            # the Painleve bound mu |W_nt| > W_nn)
            new_guards[f"{ph}_painleve_flight_consistent"] = Guard(
                f"{ph}_painleve_flight_consistent", ph, free_normal_acceleration(k, inv_mu), 1, release.next, release.reset,
                None, f"flight of {c} becomes consistent while it sticks (its free normal acceleration points away "
                "from the wall): the tip leaves (Painleve reading 2)", "fire", [inv_mu, reading - 1.5],
                release.family or release.name)
        for s in (1, -1):
            name = slip_phase_name(ph, s)
            # the spec's guards of the stick phase act in the slip modes as well (release, sections)
            for gname, gd in spec.guards.items():
                if gd.phase != ph:
                    continue
                g2 = copy.copy(gd)
                g2.name, g2.phase, g2.family = f"{gname}_{name}", name, gd.family or gname
                if gd.next == ph:
                    g2.next = name
                elif gd.outcome is None and c not in spec.phases[gd.next].contacts and \
                        spec.resets[gd.reset].kind == "identity":
                    # leaving the wall while sliding: the normal velocity is zero on the exact motion
                    # but carries the integration's rounding; a sliding impact of that size removes it
                    # (else a release with a normal velocity of -1e-16 reads as a fall back)
                    rname = f"{c}_release_slip_{SIDES[s]}"
                    new_resets[rname] = Reset(rname, "plastic_impact", contact=c, sliding=s)
                    g2.reset = rname
                new_guards[g2.name] = g2
            # the slip stops (v_t back to zero): stick, reverse, or no consistent mode
            inside = [-k["stick_n"] - k["stick_t"] * inv_mu, -k["stick_n"] + k["stick_t"] * inv_mu]
            # the reversed slip is consistent when its own normal force pushes and it accelerates
            # the tip the other way (Pfeiffer-Glocker: checked in that mode, not inferred from stick)
            reverse = [-k["rev_n"], -s * k["rev_a_t"]]
            new_guards[f"{name}_sticks"] = Guard(
                f"{name}_sticks", name, k["v_t"], -s, ph, "identity", None,
                f"the slip of {c} stops and the sticking force lies inside the cone", LEAVE_FIRST, inside)
            new_guards[f"{name}_reverses"] = Guard(
                f"{name}_reverses", name, k["v_t"], -s, slip_phase_name(ph, -s), "identity", None,
                f"the slip of {c} stops and the sticking force lies beyond the cone: the slip reverses",
                LEAVE_FIRST, reverse)
            new_guards[f"{name}_stops_inconsistently"] = Guard(
                f"{name}_stops_inconsistently", name, k["v_t"], -s, None, None, "no_consistent_contact_mode",
                OUTCOMES["no_consistent_contact_mode"], LEAVE_FIRST,
                [-sp.Min(*inside), -sp.Min(*reverse)])
    # impacts into a frictional stick phase: Routh's rule, plastic or with Poisson's restitution
    for gname, gd in list(spec.guards.items()):
        c = stick_phases.get(gd.next)
        if c is None or gd.outcome is not None or gd.phase == gd.next:
            continue
        rs = spec.resets[gd.reset]
        if rs.kind != "plastic_impact" or rs.contact != c:
            raise SpecError(f"{spec.path.name}: guards.{gname}: a guard into phase {gd.next}, whose contact {c} "
                            "has friction, must have a plastic_impact reset of that contact")
        new_guards.update(impact_copies(spec, gname, gd, rs, new_resets))
    spec.phases.update(new_phases)
    spec.guards.update(new_guards)
    spec.resets.update(new_resets)
    bounced_phases(spec)
    return spec


def bounced_phases(spec):
    """A bounce leaves the contact into the impact's own free phase; a guard from a phase to itself
    reads as a section event (the simulators do not stop there), so a bounce from the free phase F
    goes to its copy `F_bounced`, and a bounce from there to `F_rebounced` and back (the same
    dynamics and guards, mode_of F). A guard with `after_bounce` is, in those copies, an impact with
    the impulse process of every other impact (the tip's return to the wall it bounced from: the
    bounce sequence of a restitution)."""
    sources = sorted({gd.phase for gd in spec.guards.values() if BOUNCES in gd.name and gd.next == gd.phase})
    new_resets = {}
    for ph in sources:
        twins = (f"{ph}_bounced", f"{ph}_rebounced")
        originals = [gd for gd in spec.guards.values() if gd.phase == ph]
        for j, twin in enumerate(twins):
            new = copy.copy(spec.phases[ph])
            new.name, new.mode_of = twin, ph
            new.description = f"{spec.phases[ph].description} (after a bounce)"
            spec.phases[twin] = new
            for gd in originals:
                g2 = copy.copy(gd)
                g2.name, g2.phase, g2.family = f"{gd.name}_{twin}", twin, gd.family or gd.name
                if BOUNCES in gd.name and gd.next == ph:
                    g2.next = twins[1 - j]      # a bounce from a twin goes to the other one
                elif gd.next == ph:
                    g2.next = twin              # section events stay in their phase
                if gd.after_bounce:
                    return_impact(spec, g2, gd.after_bounce, j, twins, new_resets)
                spec.guards[g2.name] = g2
        for gd in originals:
            if BOUNCES in gd.name and gd.next == ph:
                gd.next = twins[0]
    for gd in list(spec.guards.values()):
        if gd.after_bounce and gd.phase not in sources and not spec.phases[gd.phase].mode_of:
            raise SpecError(f"{spec.path.name}: guards.{gd.name}.after_bounce: no impact bounces into phase "
                            f"{gd.phase} (an impact with restitution from it)")
    spec.resets.update(new_resets)


def return_impact(spec, g2, ab, j, twins, new_resets):
    """Turn g2 (a guard of the bounced phase twins[j]) into the impact `after_bounce` names, with
    its copies (the reader checked the reset: a plastic impact with restitution into ab's next)."""
    # the first twin's guard is the family of the others
    g2.name, g2.family = (ab["name"], None) if j == 0 else (f"{ab['name']}_{twins[j]}", ab["name"])
    g2.next, g2.reset, g2.outcome = ab["next"], ab["reset"], None
    # it starts on its surface (the bounce's instant) moving away, and may come back inside one step
    g2.after_bounce, g2.description, g2.at_entry = None, ab["description"] or ab["name"], LEAVE_FIRST
    copies = impact_copies(spec, g2.name, g2, spec.resets[g2.reset], new_resets)
    for name in [g2.name, *copies]:
        if name in spec.guards:
            raise SpecError(f"{spec.path.name}: after_bounce {ab['name']}: its impact's guard '{name}' "
                            "collides with a guard of the same name")
    for g3 in copies.values():
        g3.family = ab["name"]
        if g3.next == twins[j]:
            g3.next = twins[1 - j]      # a bounce of the return goes to the other twin
    spec.guards.update(copies)


def is_derived_phase(phase: Phase) -> bool:
    return phase.mode_of is not None

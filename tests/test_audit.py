"""Tests of the published-equations audit (modelgen/audit.py, issue 3)."""
import textwrap

import pytest

from climb.modelgen import audit


@pytest.fixture(scope="module")
def slip_ctx():
    return audit.ModelContext("slip_hopper")


@pytest.fixture(scope="module")
def dsac_ctx():
    return audit.ModelContext("dsac")


def _run(tmp_path, model, body, ctx):
    p = tmp_path / f"{model}_test.toml"
    p.write_text(textwrap.dedent(body))
    return {(it["ref"] + "/" + it.get("part", "")): it for it in audit.audit_model(model, p, _ctx=ctx)["items"]}


HEAD = """
[model]
name = "slip_hopper"
phase = "stance"
[symbols]
zeta0 = "l0"
"""


def test_equivalent_form_is_equal_and_injected_mistakes_are_named(tmp_path, slip_ctx):
    body = HEAD + """
    [[items]]
    ref = "ok"
    quantity = "rhs.zeta_ddot"
    printed = "zeta*psi_dot**2 - k*zeta/m + k*zeta0/m - g*sin(psi)"
    [[items]]
    ref = "sign"
    quantity = "rhs.zeta_ddot"
    printed = "zeta*psi_dot**2 + k/m*(zeta0 - zeta) + g*sin(psi)"
    [[items]]
    ref = "sincos"
    quantity = "rhs.zeta_ddot"
    printed = "zeta*psi_dot**2 + k/m*(zeta0 - zeta) - g*cos(psi)"
    [[items]]
    ref = "factor"
    quantity = "rhs.zeta_ddot"
    printed = "zeta*psi_dot**2 + k*(zeta0 - zeta) - g*sin(psi)"
    [[items]]
    ref = "argument"
    quantity = "rhs.psi_ddot"
    printed = "(-g*cos(2*psi) - 2*psi_dot*zeta_dot)/zeta"
    [[items]]
    ref = "missing"
    quantity = "rhs.zeta_ddot"
    printed = "k/m*(zeta0 - zeta) - g*sin(psi)"
    """
    r = _run(tmp_path, "slip_hopper", body, slip_ctx)
    assert r["ok/"]["status"] == "equal"
    for key in ("sign/", "sincos/", "factor/", "argument/", "missing/"):
        assert r[key]["status"] == "differs", key
        assert r[key]["counterexample"]["printed"] != r[key]["counterexample"]["derived"]
    assert r["sign/"]["changes"][0]["kind"] == "sign" and "sin(psi)" in r["sign/"]["changes"][0]["printed"]
    assert r["sincos/"]["changes"][0]["kind"] == "sin_cos" and "cos(psi)" in r["sincos/"]["detail"]
    ch = r["factor/"]["changes"][0]
    assert ch["kind"] == "factor" and "m" in ch["detail"] and "k" in ch["printed"]
    assert "cos(2*psi)" in r["argument/"]["detail"]
    assert "psi_dot" in r["missing/"]["detail"]   # the missing centrifugal term is named


def test_dsac_known_errors_and_correct_entries():
    res = audit.audit_model("dsac")
    by = {}
    for it in res["items"]:
        by.setdefault(it["ref"], {})[it.get("part", "")] = it
    om = by["Table 3.1/Omega"][""]
    assert om["status"] == "differs"
    assert any(v["variant"] == "inverse square root" for v in om["variants"])
    assert by["B.1"]["r_m2"]["status"] == "differs"
    b11 = by["B.11"][""]
    assert b11["status"] == "differs" and "denominator" in b11["detail"]
    assert "l1**2*m2" in b11["detail"] and "cos(phi" in b11["detail"]
    assert by["B.9"]["h2"]["status"] == "differs" and "sign" in by["B.9"]["h2"]["detail"]
    for ref, part in (("B.8", "M23"), ("B.8", "M33"), ("B.9", "h3"), ("B.13", ""), ("B.14", ""),
                      ("3.7", ""), ("B.12", ""), ("3.21", ""), ("B.24", "")):
        assert by[ref][part]["status"] == "equal", (ref, part, by[ref][part]["detail"])
    # determinism: the same report twice, byte-identical
    assert audit.format_report(res) == audit.format_report(audit.audit_model("dsac"))


def test_parkourbot_slip_dtar_known_errors():
    pk = {(it["ref"], it.get("part", "")): it for it in audit.audit_model("parkourbot")["items"]}
    psi = pk[("5.3", "psi")]
    assert psi["status"] == "differs" and any(c["kind"] == "sign" and "zeta_hat_dot" in c["printed"]
                                              for c in psi["changes"])
    assert pk[("5.3", "zeta")]["status"] == "equal"
    assert pk[("5.1", "")]["status"] == "equal"
    for cell in ("c_zeta_hat", "c_psi_hat"):
        it = pk[(f"Table 5.1/{cell}", "")]
        assert it["status"] == "differs" and "not dimensionless" in it["detail"]
    dh = pk[("Table 5.1/d_hat", "")]
    assert dh["status"] == "differs" and any(v["variant"] == "zeta0 replaced by l0" for v in dh["variants"])
    sh = {it["ref"]: it for it in audit.audit_model("slip_hopper")["items"]}
    assert sh["6.2"]["status"] == "differs" and sh["6.2"]["changes"][0]["kind"] == "sign"
    assert sh["6.3"]["status"] == "equal" and sh["6.4"]["status"] == "equal"
    dt = {(it["ref"], it.get("part", "")): it for it in audit.audit_model("dtar")["items"]}
    assert dt[("4.5", "")]["status"] == "equal"
    assert dt[("4.14", "")]["status"] == "equal"
    assert dt[("4.10", "")]["status"] == "differs"
    assert dt[("4.11", "")]["status"] == "not_comparable"

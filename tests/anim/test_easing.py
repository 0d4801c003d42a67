"""Penner easing as Blender evaluates it: against Blender 3.4 itself, and the easing laws.

Blender runs once for this module (``blender_reference.reference``) when it is on PATH;
otherwise the stored ``fixtures/blender_fcurves.json`` stands in. Blender evaluates in float32,
so values are compared to ``1e-6`` of the interval's scale (max of |begin|, |end|, |change|
and the elastic amplitude).
"""

from __future__ import annotations

from typing import Any

import blender_reference as ref
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.anim.curves.easing import EASINGS, FAMILIES, blender_easing, ease
from armatura.errors import ValidationError

FPS = ref.FPS
TOLERANCE = 1e-6
CASES = {c["name"]: c for c in ref.easing_cases()}


@pytest.fixture(scope="module")
def blender() -> dict[str, Any]:
    """One Blender run for the whole module (or the fixture without Blender)."""
    results, fixture, live = ref.reference("easing")
    return {"results": {r["name"]: r for r in results["results"]}, "fixture": fixture, "live": live}


def test_fixture_is_current(blender: dict[str, Any]) -> None:
    """The stored fixture has this file's cases, and equals a live Blender run."""
    ref.check_fixture(blender, list(CASES.values()), ("evaluated", "params"))


@pytest.mark.parametrize("name", CASES)
def test_matches_blender(name: str, blender: dict[str, Any]) -> None:
    case, result = CASES[name], blender["results"][name]
    (f0, f1), (v0, v1) = case["frames"], case["values"]
    back, amplitude, period = result["params"]  # Blender's float32 copies of the inputs
    frames = np.array(case["eval_frames"])
    easing = blender_easing(case["family"], case["easing"])
    fraction = ease(
        easing,
        (frames - f0) / (f1 - f0),
        back=back,
        amplitude=amplitude,
        period=period / FPS,
        change=v1 - v0,
        duration=(f1 - f0) / FPS,
    )
    scale = max(abs(v0), abs(v1), abs(v1 - v0), amplitude)
    np.testing.assert_allclose(
        v0 + (v1 - v0) * fraction, result["evaluated"], rtol=0, atol=TOLERANCE * scale
    )


def test_every_family_and_mode_was_compared() -> None:
    compared = {blender_easing(c["family"], c["easing"]) for c in CASES.values()}
    assert compared == set(EASINGS)


# --------------------------------------------------------------------------- laws
def test_easings_are_named_family_mode() -> None:
    assert len(EASINGS) == 30 and len(set(EASINGS)) == 30
    assert EASINGS[:3] == ("sine_in", "sine_out", "sine_in_out")
    np.testing.assert_array_equal(ease("sine-in", [0.3]), ease("sine_in", [0.3]))


elastic = st.fixed_dictionaries(
    {
        "amplitude": st.floats(0.0, 5.0),
        "period": st.floats(0.0, 2.0),
        "change": st.floats(-5.0, 5.0),
        "duration": st.floats(0.01, 10.0),
        "back": st.floats(0.0, 5.0),
    }
)


@settings(max_examples=40, deadline=None)
@given(elastic)
def test_endpoints_are_exact(params: dict[str, float]) -> None:
    for name in EASINGS:
        np.testing.assert_array_equal(ease(name, [0.0, 1.0], **params), [0.0, 1.0], err_msg=name)


# fractions whose complement 1 - a is exact, so the laws are not blurred by rounding
fractions = st.integers(0, 2**20).map(lambda i: i / 2**20)


@settings(max_examples=40, deadline=None)
@given(fractions, elastic)
def test_in_out_is_point_symmetric(alpha: float, params: dict[str, float]) -> None:
    """ease_in_out(1 - a) == 1 - ease_in_out(a): every Blender family is built that way."""
    for family in FAMILIES:
        name = f"{family}_in_out"
        np.testing.assert_allclose(
            ease(name, 1 - alpha, **params), 1 - ease(name, alpha, **params), atol=1e-9
        )


@settings(max_examples=40, deadline=None)
@given(fractions, elastic)
def test_out_mirrors_in(alpha: float, params: dict[str, float]) -> None:
    """ease_out(a) == 1 - ease_in(1 - a) for every family (Penner's construction)."""
    for family in FAMILIES:
        want = 1 - ease(f"{family}_in", 1 - alpha, **params)
        np.testing.assert_allclose(ease(f"{family}_out", alpha, **params), want, atol=1e-9)


def test_alpha_is_clipped_and_broadcast() -> None:
    np.testing.assert_array_equal(ease("quad_in", [-1.0, 2.0]), [0.0, 1.0])
    got = ease("elastic_out", np.linspace(0, 1, 5)[:, None], amplitude=2.0, change=[1.0, -1.0])
    assert got.shape == (5, 2)


def test_elastic_zero_amplitude_barely_wobbles() -> None:
    """Blender's amplitude 0 damps the swing to nothing past the first quarter period."""
    a = np.linspace(0.1, 0.99, 50)
    np.testing.assert_allclose(ease("elastic_out", a), 1.0, atol=1e-12)
    assert np.abs(ease("elastic_out", a, amplitude=1.0) - 1).max() > 0.01


@pytest.mark.parametrize("family", FAMILIES)
def test_blender_auto_easing(family: str) -> None:
    """fcurve_eval_keyframes: AUTO is ease-out for back, bounce, elastic, ease-in otherwise."""
    auto = "out" if family in ("back", "bounce", "elastic") else "in"
    assert blender_easing(family.upper()) == f"{family}_{auto}"
    assert blender_easing(family.upper(), "EASE_IN_OUT") == f"{family}_in_out"
    assert blender_easing(family, "ease_out") == f"{family}_out"


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        (("wobble_in", 0.5), {}, "name: expected one of sine_in, sine_out"),
        ((3, 0.5), {}, "name: expected one of sine_in"),
        (("quad_in", "half"), {}, "alpha: expected an array of numbers, got str"),
        (("quad_in", [0.1, np.nan]), {}, "alpha: expected finite numbers, got NaN or inf"),
        (("back_in", 0.5), {"back": np.inf}, "back: expected finite numbers"),
        (("elastic_in", 0.5), {"amplitude": -1.0}, "amplitude: expected >= 0 (0 is automatic)"),
        (("elastic_in", 0.5), {"period": -0.5}, "period: expected >= 0 (0 is automatic)"),
        (("elastic_in", 0.5), {"duration": 0.0}, "duration: expected > 0, got 0.0"),
        (("elastic_in", 0.5), {"change": np.nan}, "change: expected finite numbers"),
    ],
)
def test_ease_rejects(args: tuple[Any, ...], kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValidationError) as info:
        ease(*args, **kwargs)
    assert message in str(info.value)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("LINEAR",), "family: expected one of SINE, QUAD"),
        (("SINE", "EASE_SIDEWAYS"), "easing_mode: expected one of AUTO, EASE_IN, EASE_OUT"),
        ((None,), "family: expected one of"),
    ],
)
def test_blender_easing_rejects(args: tuple[Any, ...], message: str) -> None:
    with pytest.raises(ValidationError) as info:
        blender_easing(*args)
    assert message in str(info.value)

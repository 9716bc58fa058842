"""Text specifications (CLI and sweep files): disturbances, friction models and payloads, good and bad."""

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError
from pidrobust.io.spec_text import DISTURBANCE_NAMES, apply_payload, parse_disturbance, parse_friction, parse_spec
from pidrobust.plant.disturbance import ConstantDisturbance, NoDisturbance, RandomDisturbance, Sum
from pidrobust.plant.friction import Dahl, LuGre, NoFriction, Stribeck, ViscousCoulomb
from pidrobust.studies import paper

T = np.arange(2000) * 1e-3


# ---------------------------------------------------------------- grammar
def test_parse_spec_grammar():
    """NAME:ARGS splits into positional values and key=values lists; the name is case- and space-insensitive."""
    assert parse_spec("constant:-10,20") == ("constant", [-10.0, 20.0], {})
    assert parse_spec(" Random : amp=1,2, hold=0.05,seed=3 ") == (
        "random",
        [],
        {"amp": [1.0, 2.0], "hold": [0.05], "seed": [3.0]},
    )
    assert parse_spec("none") == ("none", [], {})
    assert parse_spec("constant:1e-3,-2.5E2") == ("constant", [1e-3, -250.0], {})


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("", "empty specification"),
        ("constant:-10,abc", "'abc' is not a number"),
        ("random:amp=1,amp=2", "repeated"),
        ("random:=3", "empty"),
    ],
)
def test_parse_spec_rejects_malformed_text(text, pattern):
    """Malformed specifications raise ParameterError saying what is wrong."""
    with pytest.raises(ParameterError, match=pattern):
        parse_spec(text)


# ---------------------------------------------------------------- disturbances
def test_parse_constant_is_the_paper_td():
    """'constant:-10,20' is the paper's Td."""
    d = parse_disturbance("constant:-10,20", nv=2)
    assert isinstance(d, ConstantDisturbance)
    np.testing.assert_array_equal(d.values(T), ConstantDisturbance(paper.TD).values(T))


def test_parse_sum_with_plus_or_repeated_option():
    """'a+b' and ['a', 'b'] build the same Sum; a random term without seed takes seed + its position."""
    joined = parse_disturbance("constant:-10,20+random:amp=1,2,hold=0.05", nv=2, seed=7)
    repeated = parse_disturbance(["constant:-10,20", "random:amp=1,2,hold=0.05"], nv=2, seed=7)
    assert isinstance(joined, Sum) and len(joined.terms) == 2
    np.testing.assert_array_equal(joined.values(T), repeated.values(T))
    expected = ConstantDisturbance([-10, 20]).values(T) + RandomDisturbance([1, 2], nv=2, hold=0.05, seed=8).values(T)
    np.testing.assert_array_equal(joined.values(T), expected)


def test_parse_every_disturbance_kind():
    """step, sinusoid and random (explicit seed, band-limited) parse to their models with those parameters."""
    step = parse_disturbance("step:1,2,start=0.5", nv=2).describe()
    assert step == {"type": "step", "value": [1.0, 2.0], "start": 0.5}
    sine = parse_disturbance("sinusoid:amp=1,2,freq=0.5,phase=0,1", nv=2).describe()
    assert sine == {"type": "sinusoid", "amplitude": [1.0, 2.0], "frequency": 0.5, "phase": [0.0, 1.0]}
    rand = parse_disturbance("random:amp=3,bandwidth=4,seed=12,components=5", nv=2).describe()
    assert (rand["amplitude"], rand["bandwidth"], rand["seed"], rand["components"]) == ([3.0, 3.0], 4.0, 12, 5)
    assert isinstance(parse_disturbance(None, nv=2), NoDisturbance)
    assert isinstance(parse_disturbance("none", nv=2), NoDisturbance)


@pytest.mark.parametrize("text, values", [("constant:1e+1,2", [10.0, 2.0]), ("constant:+5,-5", [5.0, -5.0])])
def test_parse_plus_signs_inside_numbers(text, values):
    """A '+' inside a number (exponent or sign) is not a sum separator."""
    np.testing.assert_array_equal(parse_disturbance(text, nv=2).values(T[:1]), [values])


@pytest.mark.parametrize(
    "text, error, pattern",
    [
        ("wind:3", ParameterError, "unknown disturbance 'wind'.*" + ", ".join(DISTURBANCE_NAMES)),
        ("constant", ParameterError, "needs one value per joint"),
        ("constant:1,2,3", ParameterError, "3 values, the robot has 2 joints"),
        ("random:amp=1,speed=3", ParameterError, r"unknown keyword\(s\) \['speed'\]"),
        ("random:amp=-1", ParameterError, "random amplitude must be >= 0"),
        ("random:amp=1,2,3", (ParameterError, DimensionError), "random amplitude"),
        ("random:amp=1,hold=0", ParameterError, "random hold must be > 0"),
        ("step:1,2,start=-1", ParameterError, "step start"),
        ("sinusoid:amp=1,freq=-2", ParameterError, "sinusoid frequency"),
        ("sinusoid:freq=2", ParameterError, "sinusoid"),
    ],
)
def test_parse_bad_disturbance(text, error, pattern):
    """Bad disturbance specs raise a clear ParameterError (unknown names list the valid ones)."""
    with pytest.raises(error, match=pattern):
        parse_disturbance(text, nv=2)


# ---------------------------------------------------------------- friction
def test_parse_friction_paper_defaults_and_overrides(paper_robot):
    """On the paper arm 'static' and 'dahl' take the paper's parameters; key=values override some of them."""
    assert isinstance(parse_friction(None, paper_robot), NoFriction)
    static = parse_friction("static", paper_robot)
    assert isinstance(static, ViscousCoulomb) and static.describe() == paper.static_friction().describe()
    dahl = parse_friction("dahl:sigma0=2,3", paper_robot)
    assert isinstance(dahl, Dahl)
    np.testing.assert_array_equal(dahl.sigma0, [2.0, 3.0])
    np.testing.assert_array_equal(dahl.coulomb, paper.FC)
    lugre = parse_friction("lugre:coulomb=1,2,breakaway=2,3,sigma2=0.5", paper_robot)
    assert isinstance(lugre, LuGre)
    np.testing.assert_array_equal(lugre.breakaway, [2.0, 3.0])
    assert isinstance(parse_friction("stribeck:coulomb=1,breakaway=1.5", paper_robot), Stribeck)


def test_parse_static_friction_elsewhere_reads_urdf(cartesian_robot):
    """On another robot 'static' reads the URDF <dynamics> values (none here: zero friction)."""
    model = parse_friction("static", cartesian_robot)
    np.testing.assert_array_equal(model.viscous, [0.0, 0.0])
    np.testing.assert_array_equal(model.coulomb, [0.0, 0.0])


@pytest.mark.parametrize(
    "text, error, pattern",
    [
        (
            "coulomb",
            ParameterError,
            "unknown friction model 'coulomb'; valid names: none, static, stribeck, dahl, lugre",
        ),
        ("dahl:1,2", ParameterError, "give parameters as key=values"),
        ("dahl:sigma9=1", ParameterError, "sigma9"),
        ("dahl:sigma0=-1", ParameterError, "sigma0 must be > 0"),
        ("static:viscous=1,2,3", DimensionError, "friction viscous has 3 entries"),
        ("lugre:coulomb=2,breakaway=1", ParameterError, "Fs .* must be >= Coulomb"),
        ("static:viscous=abc", ParameterError, "'abc' is not a number"),
    ],
)
def test_parse_bad_friction(paper_robot, text, error, pattern):
    """Bad friction specs raise a clear error naming the model, parameter or valid names."""
    with pytest.raises(error, match=pattern):
        parse_friction(text, paper_robot)


# ---------------------------------------------------------------- payloads
def test_parse_payload_forms(paper_robot):
    """LINK:+10% is Case 3's mass scale; LINK:KG and LINK:KG@x,y,z are point masses; no link means the tip."""
    q = np.array([0.3, 1.2])
    assert apply_payload(paper_robot, None) is paper_robot
    case3 = paper.perturbed_plant(paper_robot)
    for text in ("link2:+10%", "link2:10%", "+10%"):
        np.testing.assert_array_equal(apply_payload(paper_robot, text).mass_matrix(q), case3.mass_matrix(q))
    np.testing.assert_allclose(
        apply_payload(paper_robot, "link2:-10%").gravity(q)[1], 0.9 * paper_robot.gravity(q)[1], rtol=1e-12
    )
    point = apply_payload(paper_robot, "link2:2@0,0,-1")
    np.testing.assert_allclose(
        point.gravity(q), paper_robot.with_payload("link2", 2.0, com=[0, 0, -1]).gravity(q), rtol=1e-14
    )
    np.testing.assert_allclose(
        apply_payload(paper_robot, "tool:2").gravity(q), point.gravity(q), rtol=1e-12
    )  # the tool frame sits at (0, 0, -1) of link2


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("link2:abc", "write LINK:\\+10% \\(mass scale\\), LINK:KG or LINK:KG@x,y,z"),
        ("link2:1@0,0", "payload 'link2:1@0,0'"),
        ("gripper:1", "no link or frame 'gripper'; valid names"),
        ("link2:0", "payload mass must be finite and non-zero"),
        ("link2:-300%", "mass scale must be > 0"),
        ("link2:-5", "leaves a body with mass"),
    ],
)
def test_parse_bad_payload(paper_robot, text, pattern):
    """Bad payload specs raise ParameterError with the accepted forms or the valid link names."""
    with pytest.raises(ParameterError, match=pattern):
        apply_payload(paper_robot, text)

import pytest
from pydantic import ValidationError

from simulators.micro import MicroConfig
from simulators.micro.placement import patterns, summarize


def cfg(**kw):
    return MicroConfig(n_vehicles=8, **kw)


def test_pattern_is_tiled():
    assert patterns(cfg(placement="pattern", pattern="OC")) == ["OCOCOCOC"]


def test_head_tail_interleave():
    assert patterns(cfg(placement="head", share=0.25, kind="acc")) == ["AAOOOOOO"]
    assert patterns(cfg(placement="tail", share=0.25, kind="cacc")) == ["OOOOOOCC"]
    assert patterns(cfg(placement="interleave", share=0.5, kind="cacc")) == ["OCOCOCOC"]
    assert patterns(cfg(placement="interleave", share=0.25, kind="acc")) == ["OOOAOOOA"]


def test_shuffle_has_exact_count_and_random_is_seeded():
    ps = patterns(cfg(placement="shuffle", share=0.5, kind="acc", replicates=20, seed=3))
    assert all(p.count("A") == 4 for p in ps)
    assert len(set(ps)) > 5
    a = patterns(cfg(placement="random", share=0.5, replicates=5, seed=7))
    b = patterns(cfg(placement="random", share=0.5, replicates=3, seed=7))
    assert a[:3] == b  # a replicate's ordering does not depend on the batch size
    assert a != patterns(cfg(placement="random", share=0.5, replicates=5, seed=8))


def test_summarize():
    assert summarize("OOAA") == ("acc", 0.5)
    assert summarize("OCAC") == ("mixed", 0.75)
    assert summarize("OOOO") == (None, 0.0)


@pytest.mark.parametrize(
    "kw",
    [
        {"placement": "pattern", "pattern": "OXA"},
        {"placement": "pattern", "pattern": ""},
        {"placement": "pattern"},
        {"placement": "random", "pattern": "OA"},
        {"placement": "sideways"},
        {"share": 1.5},
        {"share": -0.1},
    ],
)
def test_bad_mix_is_rejected(kw):
    with pytest.raises(ValidationError):
        cfg(**kw)

"""make_policy(name, merge=...): a search policy run with another information merging."""

import pytest

from baselines import make_policy
from baselines.base import with_merge


def test_merge_replaces_only_the_required_merge():
    cs = make_policy("CS", merge="sdm")
    assert cs.required_env_kwargs == {"merge": "sdm", "comm_topology": "uav"}
    assert make_policy("CS").required_env_kwargs["merge"] == "bu"  # the class is untouched
    ddi = make_policy("DDI", theta_minus=0.5, merge="sdm")
    assert ddi.required_env_kwargs["merge"] == "sdm" and ddi.theta_minus == 0.5
    assert ddi.env_kwargs({"n_uavs": 2})["merge"] == "sdm"
    with pytest.raises(ValueError, match="merge='sdm'"):
        ddi.env_kwargs({"merge": "bu"})  # the replaced requirement is checked as any other


def test_merge_is_refused_where_there_is_none_to_replace():
    with pytest.raises(ValueError, match="no information merging"):
        make_policy("US", merge="sdm")
    with pytest.raises(ValueError, match="merge must be one of"):
        with_merge(make_policy("CS"), "none")
